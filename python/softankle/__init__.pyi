# Type stubs of the package softankle (docs/python.md), for editors and type checkers. SI units unless a name says
# otherwise; "(N, k)" arrays are float64 numpy arrays with one row per pose or sample.
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike]
Source = Union[PathLike, Mapping[str, Any], None]
Overrides = Optional[Mapping[str, Any]]
ArrayLike = npt.ArrayLike
Vec = npt.NDArray[np.float64]

__all__: List[str]

class Error(ValueError):
    """Every bad input (configuration, scenario, option, override) and every file that cannot be written."""
    problems: List[Dict[str, Any]]  # file, key, value, expected, line, issue, message

ConfigError = Error

class RobotParams:
    @property
    def control_period_s(self) -> float: ...
    @property
    def platform_mass_kg(self) -> float: ...
    @property
    def nominal_length_m(self) -> float: ...
    @property
    def supply_pressure_pa(self) -> float: ...
    @property
    def valve_time_constants_s(self) -> List[float]: ...

class TruthOffsets:
    mass_scale: float
    muscle_force_scale: float
    valve_time_constant_scale: float
    com_offset_m: Vec
    muscle_spread: float
    unmodelled_effects: bool

class Subject:
    id: int
    gender: str
    age_years: int
    height_m: float
    weight_kg: float

class SubjectsConfig:
    subjects: List[Subject]

class Scenario:
    name: str
    file: str
    description: str
    duration_s: float
    seed: int
    subject_id: Optional[int]
    controller: str

class ControllerConfig:
    kind: str
    oracle: bool
    @property
    def gains(self) -> Dict[str, Vec]: ...

def config_dir() -> str: ...
def scenario_path(name: str) -> str: ...
def load_robot(source: Source = ..., overrides: Overrides = ...) -> RobotParams: ...
def load_truth(source: Source = ..., overrides: Overrides = ...) -> TruthOffsets: ...
def load_subjects(source: Source = ..., overrides: Overrides = ...) -> SubjectsConfig: ...
def load_scenario(source: Source, overrides: Overrides = ...) -> Scenario: ...
def load_controller_config(source: Source = ..., overrides: Overrides = ...) -> ControllerConfig: ...
def controller_names() -> List[str]: ...

class Pose:
    wire_length_m: Vec          # (3,) or (N, 3) [m]
    actuator_mm: Vec            # (3,) or (N, 3) [mm], + when the muscle contracts
    contraction_pct: Vec        # (3,) or (N, 3) [%]
    jacobian_m_per_rad: Vec     # (3, 2) or (N, 3, 2) [m/rad]
    tension_feasible: Any       # bool, or (N,) bool array

class FkResult:
    theta_deg: Any
    phi_deg: Any
    q_rad: Vec                  # (2,) or (N, 2)
    residual_m: Any
    iterations: Any
    converged: Any

def ik(theta_rad: ArrayLike, phi_rad: Optional[ArrayLike] = ..., robot: Optional[RobotParams] = ...) -> Pose: ...
def fk(actuator_mm: ArrayLike, robot: Optional[RobotParams] = ...) -> FkResult: ...
def wire_jacobian(q: ArrayLike, robot: Optional[RobotParams] = ...) -> Vec: ...
def mass_matrix(q: ArrayLike, robot: Optional[RobotParams] = ...) -> Vec: ...
def coriolis(q: ArrayLike, qd: ArrayLike, robot: Optional[RobotParams] = ...) -> Vec: ...
def gravity(q: ArrayLike, robot: Optional[RobotParams] = ...) -> Vec: ...
def forward_dynamics(q: ArrayLike, qd: ArrayLike, tau: ArrayLike, robot: Optional[RobotParams] = ...) -> Vec: ...
def energy(q: ArrayLike, qd: ArrayLike, robot: Optional[RobotParams] = ...) -> Vec: ...

class Measurements:
    t_s: float
    sequence: int
    angles_rad: Vec             # (2,) [theta, phi]
    actuator_m: Vec             # (3,)
    pressure_pa: Vec            # (3,)
    force_n: Vec                # (3,) moving frame
    torque_nm: Vec              # (3,) moving frame
    supply_pa: float
    def __init__(self) -> None: ...

class Reference:
    q_rad: Vec
    qd_rad_s: Vec
    qdd_rad_s2: Vec
    def __init__(self, q_rad: ArrayLike, qd_rad_s: ArrayLike = ..., qdd_rad_s2: ArrayLike = ...) -> None: ...

class ControlOutput:
    @property
    def voltage_v(self) -> Vec: ...
    @property
    def vent(self) -> bool: ...
    q_hat: Vec
    qd_hat: Vec
    e1: Vec
    s: Vec
    tau: Vec
    tau_achieved: Vec
    tau_d_hat: Vec
    beta_hat: Vec
    force_n: Vec
    pressure_cmd_pa: Vec
    flags: int

class Controller:
    @property
    def name(self) -> str: ...
    def reset(self, first: Measurements) -> None: ...
    def step(self, meas: Measurements, ref: Reference, dt_s: float) -> Tuple[ControlOutput, str]: ...

def make_controller(name: str = ..., config: Union[Source, ControllerConfig] = ...,
                    robot: Optional[RobotParams] = ..., overrides: Overrides = ...) -> Controller: ...

class SimRobot:
    def __init__(self, scenario: Union[Source, Scenario] = ..., seed: int = ..., overrides: Overrides = ...) -> None: ...
    def reset(self, seed: Optional[int] = ..., q0_rad: ArrayLike = ..., pretension_n: float = ...) -> None: ...
    def step(self, voltage_v: ArrayLike, vent: bool = ...) -> None: ...
    def measure(self) -> Measurements: ...
    def true_state(self) -> Dict[str, Any]: ...
    @property
    def period_s(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def nominal(self) -> RobotParams: ...
    @property
    def truth(self) -> RobotParams: ...

class SimulateResult:
    summary: Dict[str, Any]
    log: Dict[str, np.ndarray]
    @property
    def metrics(self) -> Dict[str, Any]: ...
    @property
    def supervisor(self) -> Dict[str, Any]: ...
    @property
    def completed(self) -> bool: ...

def simulate(scenario: Union[Source, Scenario], controller: Optional[str] = ..., seed: Optional[int] = ...,
             overrides: Overrides = ..., controller_config: Union[Source, ControllerConfig] = ...,
             out_dir: Optional[PathLike] = ..., overwrite: bool = ..., keep_log: bool = ...) -> SimulateResult: ...
def reproduce(out_dir: Optional[PathLike] = ..., controllers: Sequence[str] = ..., subjects: Iterable[int] = ...,
              experiments: Sequence[str] = ..., seed: Optional[int] = ..., frequency_hz: Optional[float] = ...,
              periods: Optional[int] = ..., jobs: int = ..., figures: bool = ..., write_logs: bool = ...,
              overwrite: bool = ..., uncertainty: Union[None, bool, PathLike] = ...,
              uncertainty_seeds: int = ...) -> Dict[str, Any]: ...

def sweep(frequencies_hz: Union[str, Sequence[float]] = ..., controllers: Sequence[str] = ...,
          seed: Optional[int] = ..., periods: Optional[int] = ..., breakdown_me_pct: float = ...,
          jobs: int = ...) -> Dict[str, Any]: ...
def study(file: PathLike, out_dir: PathLike, jobs: int = ..., overwrite: bool = ...) -> Dict[str, Any]: ...
def identify(logs: Union[PathLike, Sequence[PathLike]], validate: Sequence[PathLike] = ..., model: str = ...,
             robot: Optional[PathLike] = ..., holdout: float = ..., jobs: int = ...,
             out_dir: Optional[PathLike] = ..., overwrite: bool = ..., law: str = ...,
             mass_kg: Optional[float] = ..., com_mm: Optional[Sequence[float]] = ...) -> Dict[str, Any]: ...
def uncertain_parameters(ranges: Optional[PathLike] = ...) -> List[Dict[str, Any]]: ...
def calibrate(out_dir: Optional[PathLike] = ..., sets: int = ..., accept: float = ..., seed: int = ...,
              periods: Optional[int] = ..., ranges: Optional[PathLike] = ..., jobs: int = ...,
              overwrite: bool = ...) -> Dict[str, Any]: ...
def read_log(path: PathLike) -> Dict[str, Any]: ...  # float64 columns by the CSV's names; text columns as List[str]

from . import session as session  # patients, sessions, assessments (softankle/session.py, typed inline)
