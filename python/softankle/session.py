"""The session layer from Python (docs/python.md, "Sessions"; docs/sessions.md): patients and their records in the
SQLite file of a data folder, training sessions and assessments, always on the simulated robot and patient and on
simulated time (`softankle session run --fast`). The records are those `softankle patient`, `session`, `assess` and
the console read and write; the dicts are what their --json and the console's API print.

    >>> from softankle import session
    >>> session.add_patient("P-001", data_dir="clinic", side="right", mass_kg=70, height_m=1.75)
    >>> out = session.run("passive-rom", "P-001", data_dir="clinic")
    >>> out["status"], out["metrics"]["rms_error_deg"]
"""
from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional

from . import _softankle as _c

__all__ = ["data_dir", "add_patient", "edit_patient", "patients", "patient", "run", "assess_rom", "assess_stiffness"]

PathLike = Optional[os.PathLike]


def _dir(data_dir) -> str:
    return "" if data_dir is None else os.fspath(data_dir)


def data_dir(data_dir: PathLike = None) -> str:
    """The data folder a call with `data_dir` uses: it, or $XDG_DATA_HOME/softankle, else ~/.local/share/softankle."""
    return _c.resolve_data_dir(_dir(data_dir))


def add_patient(code: str, data_dir: PathLike = None, **fields: Any) -> Dict[str, Any]:
    """Stores a new patient. `fields` are the console's (and `patient add`'s options): side ("right", "left"),
    mass_kg, height_m, foot_length_m, rom_<direction>_deg and limit_<direction>_deg for dorsiflexion,
    plantarflexion, inversion, eversion, peak_speed_deg_s, peak_assistance_nm, peak_interaction_nm, notes. Returns
    the patient as stored; raises softankle.Error naming every bad field."""
    return json.loads(_c.add_patient(_dir(data_dir), json.dumps(dict(fields, code=code))))


def edit_patient(code: str, data_dir: PathLike = None, **fields: Any) -> Dict[str, Any]:
    """Changes the given fields of a stored patient (as add_patient's); returns the patient as stored."""
    return json.loads(_c.edit_patient(_dir(data_dir), code, json.dumps(fields)))


def patients(data_dir: PathLike = None, search: str = "") -> List[Dict[str, Any]]:
    """Every patient, by code; `search` keeps those whose code or notes contain it."""
    return [json.loads(p) for p in _c.list_patients(_dir(data_dir), search)]


def patient(code: str, data_dir: PathLike = None) -> Dict[str, Any]:
    """A patient's record: {"patient": ..., "sessions": [...], "assessments": [...]}, as the console's
    GET /api/patients/CODE."""
    return json.loads(_c.patient_record(_dir(data_dir), code))


def run(protocol: str, patient: str, data_dir: PathLike = None, subject: int = 1,
        simulated_strength: Optional[float] = None, range_fraction: Optional[float] = None,
        speed_deg_s: Optional[float] = None, repetitions: Optional[int] = None,
        assistance_level: Optional[float] = None) -> Dict[str, Any]:
    """A training session (`softankle session run PROTOCOL --patient CODE --fast --json`): `protocol` a shipped
    name ("passive-rom", "assist-as-needed", ...) or a file; the simulated patient is subjects.yaml's `subject` with
    its voluntary strength `simulated_strength` (0..1, default the file's); range_fraction, speed_deg_s,
    repetitions and assistance_level change the protocol within its ranges. The session is recorded; the dict has
    its status (completed, stopped, aborted with the supervisor's rule), metrics, directory and log. Releases the
    GIL."""
    return json.loads(_c.run_session(_dir(data_dir), patient, os.fspath(protocol), int(subject), simulated_strength,
                                     range_fraction, speed_deg_s, repetitions, assistance_level))


def _assess(kind, patient, data_dir, subject, simulated_strength, threshold_nm, speed_deg_s, sweeps, controller,
            update_patient):
    return json.loads(_c.assess(kind, _dir(data_dir), patient, int(subject), simulated_strength, float(threshold_nm),
                                float(speed_deg_s), int(sweeps), controller, bool(update_patient)))


def assess_rom(patient: str, data_dir: PathLike = None, subject: int = 1, simulated_strength: Optional[float] = None,
               threshold_nm: float = 2.0, speed_deg_s: float = 5.0, controller: str = "",
               update_patient: bool = False) -> Dict[str, Any]:
    """The range of motion per direction (`softankle assess rom --fast --json`): outward at `speed_deg_s` until the
    resistance reaches `threshold_nm` or the therapist's limit; `update_patient` stores it as the patient's ROM."""
    return _assess("rom", patient, data_dir, subject, simulated_strength, threshold_nm, speed_deg_s, 2, controller,
                   update_patient)


def assess_stiffness(patient: str, data_dir: PathLike = None, subject: int = 1,
                     simulated_strength: Optional[float] = None, speed_deg_s: float = 5.0, sweeps: int = 2,
                     controller: str = "") -> Dict[str, Any]:
    """The passive stiffness per axis with its 95 % interval (`softankle assess stiffness --fast --json`)."""
    return _assess("stiffness", patient, data_dir, subject, simulated_strength, 2.0, speed_deg_s, sweeps, controller,
                   False)
