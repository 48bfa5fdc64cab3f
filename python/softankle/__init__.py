"""softankle: the compliant ankle rehabilitation robot of Ai et al. (Sensors 2018) in Python.

The C++ library's calls with numpy arrays in and out (docs/python.md): configuration, the model (kinematics and
rigid-body dynamics, one pose or an (N, 2) array of poses), the simulated robot, the controllers, whole runs
(``simulate``) and the paper's reproduction (``reproduce``). SI units unless a name says otherwise (``_deg``,
``_mm``, ``_pct``). Long calls release the GIL, so a thread pool over seeds uses every core. Every bad input raises
``softankle.Error`` (also ``softankle.ConfigError``) with the C++ message and ``.problems``, one dict per problem.

    >>> import softankle
    >>> softankle.ik(0.1, 0.0).actuator_mm
    array([...])
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _softankle as _c

__all__ = [
    "Error", "ConfigError", "config_dir", "scenario_path", "load_robot", "load_truth", "load_subjects",
    "load_scenario", "load_controller_config", "controller_names", "ik", "fk", "wire_jacobian", "mass_matrix",
    "coriolis", "gravity", "forward_dynamics", "energy", "Pose", "FkResult", "Measurements", "Reference",
    "ControlOutput", "Controller", "make_controller", "SimRobot", "simulate", "SimulateResult", "reproduce",
    "RobotParams", "TruthOffsets", "SubjectsConfig", "Scenario", "ControllerConfig", "read_log", "session", "sweep", "study",
    "identify", "calibrate", "uncertain_parameters",
]

Error = _c.Error
ConfigError = _c.Error  # the one error type: bad configuration, bad input, a file that cannot be written
RobotParams = _c.RobotParams
TruthOffsets = _c.TruthOffsets
SubjectsConfig = _c.SubjectsConfig
Scenario = _c.Scenario
ControllerConfig = _c.ControllerConfig
Measurements = _c.Measurements
Reference = _c.Reference
ControlOutput = _c.ControlOutput
Controller = _c.Controller

PathLike = Union[str, os.PathLike]
Source = Union[PathLike, Mapping[str, Any], None]
Overrides = Optional[Mapping[str, Any]]


# ---- where the shipped files are --------------------------------------------------------------------------------
def _installed_share() -> Optional[Path]:
    # <prefix>/lib/python3.X/dist-packages/softankle/__init__.py -> <prefix>/share/softankle
    here = Path(__file__).resolve().parent
    share = here.parents[3] / "share" / "softankle" if len(here.parents) > 3 else None
    return share if share is not None and (share / "config").is_dir() else None


if not os.environ.get("SOFTANKLE_CONFIG_DIR") and not Path(_c.default_config_dir()).is_dir():
    _share = _installed_share()
    if _share is not None:
        os.environ["SOFTANKLE_CONFIG_DIR"] = str(_share / "config")


def config_dir() -> str:
    """The directory of the shipped configuration ($SOFTANKLE_CONFIG_DIR, the checkout's config/, or the
    installed share/softankle/config)."""
    return _c.default_config_dir()


def scenario_path(name: str) -> str:
    """The shipped scenario `name` ("sine-no-subject", "step", ...): scenarios/<name>.yaml beside config/."""
    path = Path(config_dir()).parent / "scenarios" / f"{name}.yaml"
    if not path.is_file():
        shipped = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise Error(f"{name}: not a shipped scenario (one of {', '.join(shipped)}) nor a file")
    return str(path)


# ---- configuration ----------------------------------------------------------------------------------------------
def _yaml_value(value: Any) -> str:
    """A Python value as YAML text: JSON is YAML (numbers, strings, lists, dicts, booleans)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    return json.dumps(value)


def _override_pairs(overrides: Overrides) -> list:
    if overrides is None:
        return []
    if not isinstance(overrides, Mapping):
        raise TypeError("overrides must be a dict of 'document.key.path': value")
    return [(str(k), _yaml_value(v)) for k, v in overrides.items()]


def _load(kind: str, source: Source, default_path: Optional[str], overrides: Overrides):
    pairs = _override_pairs(overrides)
    if isinstance(source, Mapping):
        return getattr(_c, f"load_{kind}_text")(json.dumps(source), f"<{kind} dict>", pairs)
    if source is None:
        source = default_path
    return getattr(_c, f"load_{kind}")(os.fspath(source), pairs)


def load_robot(source: Source = None, overrides: Overrides = None) -> RobotParams:
    """A robot file (config/robot.yaml by default), a path or a dict of its content, validated; `overrides` are its
    own keys ({"valve.supply_pressure_bar": 6.5}). Raises Error listing every problem."""
    return _load("robot", source, os.path.join(config_dir(), "robot.yaml"), overrides)


def load_truth(source: Source = None, overrides: Overrides = None) -> TruthOffsets:
    """How the simulated robot differs from the nominal one (config/truth.yaml by default)."""
    return _load("truth", source, os.path.join(config_dir(), "truth.yaml"), overrides)


def load_subjects(source: Source = None, overrides: Overrides = None) -> SubjectsConfig:
    """The subjects and their impedance ranges (config/subjects.yaml by default)."""
    return _load("subjects", source, os.path.join(config_dir(), "subjects.yaml"), overrides)


def _scenario_source(source: Source) -> Source:
    if isinstance(source, str) and os.sep not in source and not source.endswith((".yaml", ".yml")) \
            and not os.path.exists(source):
        return scenario_path(source)
    return source


def load_scenario(source: Source, overrides: Overrides = None) -> Scenario:
    """A scenario: a path, the name of a shipped one ("sine-no-subject") or a dict of its content (relative file
    names in a dict are taken from the working directory)."""
    return _load("scenario", _scenario_source(source), None, overrides)


def load_controller_config(source: Source = "abs-smc", overrides: Overrides = None) -> ControllerConfig:
    """A controller's configuration: a name (its shipped file, config/controllers/<name>.yaml), a path or a dict.
    Loading checks the gains (the paper's eq. 47 and the rest)."""
    pairs = _override_pairs(overrides)
    if isinstance(source, str) and source in _c.controller_names():
        return _c.load_named_controller_config(source, pairs)
    return _load("controller_config", source, None, overrides)


def controller_names() -> list:
    """Every controller name: bs-smc, abs-smc and their variants, pid, actuator-pid, the oracles."""
    return list(_c.controller_names())


_default_robot: Optional[RobotParams] = None


def _robot(robot: Optional[RobotParams]) -> RobotParams:
    global _default_robot
    if robot is not None:
        return robot
    if _default_robot is None:
        _default_robot = load_robot()
    return _default_robot


# ---- the model --------------------------------------------------------------------------------------------------
def _rows(x: Any, k: int, name: str) -> Tuple[np.ndarray, bool]:
    """x as a C-contiguous float64 (N, k) array, and whether it was one row ((k,) in, (k,)-shaped results out)."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape == (k,):
        return a.reshape(1, k), True
    if a.ndim == 2 and a.shape[1] == k:
        return a, False
    raise ValueError(f"{name} must have shape ({k},) or (N, {k}); it has shape {a.shape}")


def _poses(theta_rad: Any, phi_rad: Any = None) -> Tuple[np.ndarray, bool]:
    if phi_rad is None:
        return _rows(theta_rad, 2, "q")
    t = np.asarray(theta_rad, dtype=np.float64)
    p = np.asarray(phi_rad, dtype=np.float64)
    if t.ndim == 0 and p.ndim == 0:
        return np.array([[float(t), float(p)]]), True
    t, p = np.broadcast_arrays(t, p)
    if t.ndim != 1:
        raise ValueError(f"theta_rad and phi_rad must be numbers or 1-D arrays; they have shape {t.shape}")
    return np.ascontiguousarray(np.stack([t, p], axis=1)), False


def _one(d: Dict[str, np.ndarray], single: bool) -> Dict[str, Any]:
    if not single:
        return d
    return {k: (v[0].item() if v.ndim == 1 else v[0]) for k, v in d.items()}


@dataclass(frozen=True)
class Pose:
    """Inverse kinematics of one pose or of N poses (the keys of `softankle ik --json`): arrays of shape (3,) and
    (3, 2) for one pose, (N, 3) and (N, 3, 2) for N."""
    wire_length_m: np.ndarray
    actuator_mm: np.ndarray
    contraction_pct: np.ndarray
    jacobian_m_per_rad: np.ndarray
    tension_feasible: Any


def ik(theta_rad: Any, phi_rad: Any = None, robot: Optional[RobotParams] = None) -> Pose:
    """Inverse kinematics: ik(theta_rad, phi_rad) with numbers or 1-D arrays, or ik(q) with q of shape (2,) or
    (N, 2) [rad] (theta inversion +, phi plantarflexion +)."""
    q, single = _poses(theta_rad, phi_rad)
    return Pose(**_one(_c.ik(_robot(robot), q), single))


@dataclass(frozen=True)
class FkResult:
    """Forward kinematics (the keys of `softankle fk --json`, and q_rad): numbers for one pose, arrays for N."""
    theta_deg: Any
    phi_deg: Any
    q_rad: np.ndarray
    residual_m: Any
    iterations: Any
    converged: Any


def fk(actuator_mm: Any, robot: Optional[RobotParams] = None) -> FkResult:
    """Forward kinematics from the three actuator positions [mm] (shape (3,) or (N, 3)), as `softankle fk`.
    A position the platform cannot reach gives converged False (the command line refuses it)."""
    x, single = _rows(actuator_mm, 3, "actuator_mm")
    d = _c.fk(_robot(robot), x)
    deg = np.degrees(d["q_rad"])
    d = dict(d, theta_deg=deg[:, 0], phi_deg=deg[:, 1])
    return FkResult(**_one(d, single))


def _model(fn, single: bool, *arrays) -> np.ndarray:
    out = fn(*arrays)
    return out[0] if single else out


def wire_jacobian(q: Any, robot: Optional[RobotParams] = None) -> np.ndarray:
    """dl_i/dq_j [m/rad]: (3, 2) for q of shape (2,), (N, 3, 2) for (N, 2)."""
    a, single = _rows(q, 2, "q")
    return _model(_c.wire_jacobian, single, _robot(robot), a)


def mass_matrix(q: Any, robot: Optional[RobotParams] = None) -> np.ndarray:
    """M(q) of the platform without a foot [kg m^2]: (2, 2) or (N, 2, 2)."""
    a, single = _rows(q, 2, "q")
    return _model(_c.mass_matrix, single, _robot(robot), a)


def _same_rows(q: Any, *others: Tuple[Any, str]) -> Tuple[bool, list]:
    a, single = _rows(q, 2, "q")
    rest = []
    for x, name in others:
        b, s = _rows(x, 2, name)
        if s != single or b.shape[0] != a.shape[0]:
            raise ValueError(f"{name} must have the shape of q {np.shape(q)}; it has shape {np.shape(x)}")
        rest.append(b)
    return single, [a] + rest


def coriolis(q: Any, qd: Any, robot: Optional[RobotParams] = None) -> np.ndarray:
    """C(q, qd) [kg m^2/s], with M qdd + C qd + G = tau: (2, 2) or (N, 2, 2)."""
    single, arrays = _same_rows(q, (qd, "qd"))
    return _model(_c.coriolis, single, _robot(robot), *arrays)


def gravity(q: Any, robot: Optional[RobotParams] = None) -> np.ndarray:
    """G(q) [N m]: (2,) or (N, 2)."""
    a, single = _rows(q, 2, "q")
    return _model(_c.gravity, single, _robot(robot), a)


def forward_dynamics(q: Any, qd: Any, tau: Any, robot: Optional[RobotParams] = None) -> np.ndarray:
    """qdd = M^-1 (tau - C qd - G) [rad/s^2]: (2,) or (N, 2)."""
    single, arrays = _same_rows(q, (qd, "qd"), (tau, "tau"))
    return _model(_c.forward_dynamics, single, _robot(robot), *arrays)


def energy(q: Any, qd: Any, robot: Optional[RobotParams] = None) -> np.ndarray:
    """[kinetic, potential] energy [J]: (2,) or (N, 2)."""
    single, arrays = _same_rows(q, (qd, "qd"))
    return _model(_c.energy, single, _robot(robot), *arrays)


# ---- controllers and the simulated robot ------------------------------------------------------------------------
def make_controller(name: str = "abs-smc", config: Source = None, robot: Optional[RobotParams] = None,
                    overrides: Overrides = None) -> Controller:
    """A controller by name, with its shipped configuration (or `config`: a name, path, dict or ControllerConfig),
    handed `robot` (the nominal robot of config/robot.yaml by default). Then reset(first_measurement) and
    step(measurements, Reference(q_rad, qd_rad_s, qdd_rad_s2), dt_s) -> (ControlOutput, status)."""
    if not isinstance(config, ControllerConfig):
        config = load_controller_config(name if config is None else config, overrides)
    if robot is None:
        robot = SimRobot().nominal
    return _c.make_controller(name, config, robot)


class SimRobot:
    """The simulated robot: the true robot of a scenario's setup (config/truth.yaml's offsets from the nominal robot,
    the scenario's subject strapped on), at rest at the scenario's pose. step() advances one control period with
    the valve command held; measure() reads every sensor (with their noise); true_state() the plant's own state."""

    def __init__(self, scenario: Source = None, seed: int = 1, overrides: Overrides = None):
        """`scenario` (a path, a shipped name, a dict or a Scenario) gives the robot, truth and subject files and
        the initial pose; by default the shipped robot and truth, no subject, at home. `overrides` as simulate's."""
        if scenario is None:
            sc = _c.bare_scenario()
        elif isinstance(scenario, Scenario):
            sc = scenario
        else:
            sc = load_scenario(scenario, _doc_pairs_dict(overrides, "scenario"))
        self._robot = _c.SimRobot(sc, _override_pairs(overrides), int(seed))

    def reset(self, seed: Optional[int] = None, q0_rad: Any = (0.0, 0.0), pretension_n: float = 60.0) -> None:
        """At rest at q0_rad with `pretension_n` in each wire; a new seed redraws the noise streams."""
        self._robot.reset(None if seed is None else int(seed), np.asarray(q0_rad, dtype=np.float64),
                          float(pretension_n))

    def step(self, voltage_v: Any, vent: bool = False) -> None:
        """One control period with the valve command [V] (3,) held; vent=True exhausts every valve."""
        self._robot.step(np.asarray(voltage_v, dtype=np.float64), bool(vent))

    def measure(self) -> Measurements:
        return self._robot.measure()

    def true_state(self) -> Dict[str, Any]:
        """t_s, q_rad, qd_rad_s, pressure_pa, muscle_force_n, wire_tension_n, human_torque_nm,
        voluntary_torque_nm, mechanical_energy_j."""
        return self._robot.true_state()

    @property
    def period_s(self) -> float:
        return self._robot.period_s

    @property
    def seed(self) -> int:
        return self._robot.seed

    @property
    def nominal(self) -> RobotParams:
        """The robot the controllers are handed."""
        return self._robot.nominal

    @property
    def truth(self) -> RobotParams:
        """The robot the plant runs."""
        return self._robot.truth


def _doc_pairs_dict(overrides: Overrides, document: str) -> Optional[Dict[str, Any]]:
    if not overrides:
        return None
    prefix = document + "."
    return {k[len(prefix):]: v for k, v in overrides.items() if k.startswith(prefix)}


# ---- runs -------------------------------------------------------------------------------------------------------
@dataclass
class SimulateResult:
    """One run: `summary` is what `softankle simulate --json` prints; `metrics` its "metrics" (computed over
    summary["evaluated_window_s"], and only while the controller drove the robot); `log` the records, one numpy
    column per field, SI units in the names (empty with keep_log=False). The log runs on past the duration through
    the protective stop (its ramp and vent, ~0.3 s): the column "controlled" is True for the rows before it."""
    summary: Dict[str, Any]
    log: Dict[str, np.ndarray] = field(repr=False)

    @property
    def metrics(self) -> Dict[str, Any]:
        return self.summary.get("metrics", {})

    @property
    def supervisor(self) -> Dict[str, Any]:
        return self.summary["supervisor"]

    @property
    def completed(self) -> bool:
        """True when the run reached its duration (the supervisor did not stop it)."""
        return bool(self.summary["completed"])


def simulate(scenario: Source, controller: Optional[str] = None, seed: Optional[int] = None,
             overrides: Overrides = None, controller_config: Source = None, out_dir: Optional[PathLike] = None,
             overwrite: bool = False, keep_log: bool = True) -> SimulateResult:
    """`softankle simulate` from Python, with the same result for the same inputs: `scenario` a path, a shipped
    name or a dict; `controller` the scenario's own by default; `seed` the scenario's by default; `overrides` a
    dict of "document.key.path": value over scenario, robot, truth, subjects and controller
    ({"truth.mass_scale": 1.3, "controller.gains.k1": [8, 8]}, as --set); `controller_config` a ControllerConfig,
    dict or path instead of the shipped file; `out_dir` also writes log.csv and summary.json there. Releases the GIL."""
    pairs = _override_pairs(overrides)
    controller_file = ""
    config_object = None
    if isinstance(controller_config, ControllerConfig):
        config_object = controller_config
    elif isinstance(controller_config, Mapping):
        config_object = load_controller_config(controller_config, _doc_pairs_dict(overrides, "controller"))
    elif controller_config is not None:
        controller_file = os.fspath(controller_config)
    path, loaded = None, None
    source = _scenario_source(scenario)
    if isinstance(source, Scenario):
        loaded = source
    elif isinstance(source, Mapping):
        loaded = load_scenario(source, _doc_pairs_dict(overrides, "scenario"))
    else:
        path = os.fspath(source)
    summary_json, log = _c.simulate(path, loaded, controller or "", controller_file, config_object,
                                    None if seed is None else int(seed), pairs,
                                    "" if out_dir is None else os.fspath(out_dir), bool(overwrite), bool(keep_log))
    return SimulateResult(summary=json.loads(summary_json), log=dict(log))


def reproduce(out_dir: Optional[PathLike] = None, controllers: Sequence[str] = ("bs-smc", "abs-smc"),
              subjects: Iterable[int] = (1, 2, 3, 4, 5),
              experiments: Sequence[str] = ("step", "sine-no-subject", "sine-subject", "disturbance"),
              seed: Optional[int] = None, frequency_hz: Optional[float] = None, periods: Optional[int] = None,
              jobs: int = 0, figures: bool = False, write_logs: bool = False, overwrite: bool = False,
              uncertainty: Union[None, bool, PathLike] = None, uncertainty_seeds: int = 1) -> Dict[str, Any]:
    """`softankle reproduce` from Python: returns the content of summary.json. Without `out_dir` it works in a
    temporary directory that is removed afterwards (figures and logs are then not kept). `uncertainty`: True for the
    shipped calibrated sample, or a `softankle calibrate` output folder: also the experiments over its robots
    (`uncertainty_seeds` seeds each), Table 7 with "<figure>_interval" {"median", "p05", "p95"} beside each figure
    (docs/calibration.md). Releases the GIL."""
    if uncertainty is True:
        udir = _c.shipped_calibration_dir()
    elif uncertainty is None or uncertainty is False:
        udir = ""
    else:
        udir = os.fspath(uncertainty)
    args = (list(controllers), [int(s) for s in subjects], list(experiments), seed, frequency_hz, periods, int(jobs),
            bool(figures), bool(write_logs), udir, int(uncertainty_seeds))
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="softankle-reproduce-") as tmp:
            path = _c.reproduce(os.path.join(tmp, "results"), False, *args)
            with open(path, encoding="utf-8") as f:
                return json.load(f)
    path = _c.reproduce(os.fspath(out_dir), bool(overwrite), *args)
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def uncertain_parameters(ranges: Optional[PathLike] = None) -> list:
    """The robot's uncertain parameters and their ranges (config/uncertainty.yaml, or the file `ranges`): a list of
    {"key", "from", "to", "scale" ("uniform" or "log"), "repeat", "unit", "source"}, the ranges `calibrate` and the
    robustness study draw from (docs/calibration.md)."""
    return list(_c.uncertain_parameters("" if ranges is None else os.fspath(ranges)))


def calibrate(out_dir: Optional[PathLike] = None, sets: int = 400, accept: float = 0.1, seed: int = 1,
              periods: Optional[int] = None, ranges: Optional[PathLike] = None, jobs: int = 0,
              overwrite: bool = False) -> Dict[str, Any]:
    """`softankle calibrate --target paper-bs-smc` (docs/calibration.md): `sets` robots drawn by a Latin hypercube over
    the uncertain parameters' ranges (`ranges`: another uncertainty file), each run through the paper's experiments
    with BS-SMC (`periods`: fewer sine periods, for a quick look), the closest `accept` fraction kept. Returns
    calibration.json's content (every robot, its discrepancy and figures, the accepted ones) with "sample" (sample.json's
    content: what `reproduce(uncertainty=DIR)` runs) and "report" (report.md's path, None without `out_dir`). Without
    `out_dir` it works in a temporary directory that is removed afterwards. Releases the GIL."""
    args = (int(sets), float(accept), int(seed), periods, "" if ranges is None else os.fspath(ranges), int(jobs))

    def result(text: str, report: str, sample: str, keep: bool) -> Dict[str, Any]:
        out = json.loads(text)
        with open(sample, encoding="utf-8") as f:
            out["sample"] = json.load(f)
        out["report"] = report if keep else None
        return out
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="softankle-calibrate-") as tmp:
            return result(*_c.calibrate(os.path.join(tmp, "calibration"), False, *args), keep=False)
    return result(*_c.calibrate(os.fspath(out_dir), bool(overwrite), *args), keep=True)


def sweep(frequencies_hz: Union[str, Sequence[float]] = "0.05:0.5:10",
          controllers: Sequence[str] = ("bs-smc", "abs-smc"), seed: Optional[int] = None,
          periods: Optional[int] = None, breakdown_me_pct: float = 25.0, jobs: int = 0) -> Dict[str, Any]:
    """`softankle sweep`: the sine without subject at each frequency [Hz] (a list, or "FROM:TO:COUNT" / "F1,F2")
    with each controller; returns sweep.json's content (points with their metrics, amplitude ratio and phase lag, and
    the frequency at which each controller's worst-axis ME % first exceeds breakdown_me_pct). Releases the GIL."""
    if isinstance(frequencies_hz, str):
        frequencies_hz = _c.parse_frequency_list(frequencies_hz)
    return json.loads(_c.sweep([float(f) for f in frequencies_hz], list(controllers), seed, periods,
                               float(breakdown_me_pct), int(jobs)))


def study(file: PathLike, out_dir: PathLike, jobs: int = 0, overwrite: bool = False) -> Dict[str, Any]:
    """`softankle study run FILE --out DIR` (docs/studies.md): the study's tasks not yet in out_dir, on `jobs`
    threads (0: every core); returns the outcome (tasks, ran, skipped, failed, stopped, paths, wall_s) and
    "table": results.csv as columns (float64 numpy arrays for the numbers, lists of str for the rest). Releases
    the GIL."""
    import csv
    out = dict(_c.run_study(os.fspath(file), os.fspath(out_dir), int(jobs), bool(overwrite)))
    with open(out["results"], newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    table: Dict[str, Any] = {}
    for i, name in enumerate(header):
        cells = [r[i] for r in body]
        try:
            table[name] = np.array([float(c) if c else np.nan for c in cells], dtype=np.float64)
        except ValueError:
            table[name] = cells
    out["table"] = table
    return out


def identify(logs: Union[PathLike, Sequence[PathLike]], validate: Sequence[PathLike] = (), model: str = "valve",
             robot: Optional[PathLike] = None, holdout: float = 0.3, jobs: int = 0,
             out_dir: Optional[PathLike] = None, overwrite: bool = False, law: str = "",
             mass_kg: Optional[float] = None, com_mm: Optional[Sequence[float]] = None) -> Dict[str, Any]:
    """`softankle identify` (docs/identification.md): the model fitted to logs of the identification protocols:
    model "valve" (the valves, from the pressures), "muscle", "hysteresis", "friction" or a comma list of these three
    (the platform, from the angles; `law` "", "sarosi", "tondu-lopez", "chou-hannaford" or "compare", and the
    weighed platform's `mass_kg` and `com_mm` [X, Y, Z]), or "all". Returns identification.json's content
    ({"parameters": {NAME: {"value", "stderr", "ci95", "identifiable", "truth"?, ...}}, "validation": {...},
    "fit": {...}, "laws"?: [...], "warnings": [...]}). With `out_dir` the files (report.md, robot.yaml, truth.yaml,
    valve.png, platform.png) are written there too. Releases the GIL."""
    if isinstance(logs, (str, os.PathLike)):
        logs = [logs]
    return json.loads(_c.identify([os.fspath(p) for p in logs], [os.fspath(p) for p in validate], model,
                                  "" if robot is None else os.fspath(robot), float(holdout), int(jobs),
                                  "" if out_dir is None else os.fspath(out_dir), bool(overwrite), str(law),
                                  float("nan") if mass_kg is None else float(mass_kg),
                                  [] if com_mm is None else [float(x) for x in com_mm]))


# ---- logs -------------------------------------------------------------------------------------------------------
def read_log(path: PathLike) -> Dict[str, Any]:
    """A run's CSV log (the one format of `simulate`, `run` and sessions: docs/runtime.md, "Records"): one float64
    numpy column per CSV column, named as in its header (units in the names: theta_deg, x1_mm, p1_bar, ...; an empty
    cell, as the truth columns of a real robot's log, is NaN), and the text columns (hw_state, safety_state, fault)
    as lists of str. A last line cut short by a crash is left out."""
    return dict(_c.read_log(os.fspath(path)))


from . import session  # noqa: E402  (the session layer: patients, sessions, assessments)
