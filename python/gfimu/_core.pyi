"""Type stubs of the native module ``gfimu._core`` (thin bindings of the Rust core).

Users should call the public API in :mod:`gfimu`; these are its building blocks.
"""

from typing import ClassVar, final

import numpy as np
import numpy.typing as npt

# The runtime module lists every name it defines in ``__all__``; stubtest checks that this list
# (kept sorted: `ruff check --fix` sorts it) and the definitions below match it.
__all__ = [
    "ACCEL_ERROR_FIELDS",
    "CRB_PARAMETERS",
    "EKF_DROPPED",
    "EKF_FAULT_DETECTED",
    "EKF_GATED",
    "EKF_GYRO_MISSING",
    "EKF_HELD",
    "EKF_INPUT_HELD",
    "EKF_ISOLATED",
    "EKF_REINIT",
    "EKF_USED",
    "GYRO_ERROR_FIELDS",
    "METRIC_NAMES",
    "STANDARD_GRAVITY",
    "SURFACE_NAMES",
    "TRACK_DROPPED",
    "TRACK_GYRO",
    "TRACK_HELD",
    "TRACK_USED",
    "VARIABLES",
    "AlgebraicEquation",
    "BatchIndices",
    "ClockFitResult",
    "CramerRaoBounds",
    "DifferentialEquation",
    "Ekf",
    "EkfDefaults",
    "EkfInfo",
    "EkfRun",
    "GfimuError",
    "HansonIndices",
    "KfIndex",
    "LayoutAnalysis",
    "LayoutIndices",
    "LsInfo",
    "MlEstimates",
    "MlEstimator",
    "Navigation",
    "OptimizedLayout",
    "Plane",
    "PresetLayout",
    "RateSeries",
    "SelfCalibration",
    "SimulatedRun",
    "TrajectoryMotion",
    "__version__",
    "_internal_panic",
    "analyze_layout",
    "attitude_errors",
    "batch_indices",
    "canonical_gyro_axes",
    "clock_ages",
    "clock_at_record_time",
    "clock_residuals",
    "cramer_rao",
    "ekf_default_options",
    "estimate_ls",
    "fit_clocks",
    "h_matrix",
    "integrate_differential",
    "j_matrix",
    "kf_index",
    "layout_hanson_indices",
    "layout_indices",
    "ls_info",
    "memory_limit",
    "normalized_directions",
    "optimize",
    "preset_layout",
    "preset_names",
    "random_indices",
    "recover_omega",
    "rotational_rate_of_change",
    "rule_based",
    "score_batch",
    "self_calibrate",
    "set_memory_limit",
    "simulate",
    "snapshot_rates",
    "static_intervals",
    "strapdown",
    "tolerance_indices",
    "track_clocks",
    "track_rates",
    "trajectory_motion",
]

__version__: str
VARIABLES: list[str]

# The results of the functions below are frozen classes of the module: ``@final`` (pyo3 classes
# cannot be subclassed), attributes read-only.

class GfimuError(ValueError):
    """Invalid input to gfimu; the message names the argument and the problem."""

# -- shared guards (gfimu-py/src/guard.rs) -----------------------------------------------------
def set_memory_limit(limit: int) -> None: ...
def memory_limit() -> int: ...
def _internal_panic(message: str) -> None: ...

# -- layouts (gfimu-py/src/layout.rs) -----------------------------------------------------------
def normalized_directions(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def canonical_gyro_axes(gyro_axes: str) -> str: ...

# -- H and J (gfimu-py/src/model.rs) --------------------------------------------------------------
def h_matrix(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def j_matrix(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...

# -- placement indices (gfimu-py/src/indices.rs) ------------------------------------------------
@final
class LayoutIndices:
    @property
    def wdot_dop(self) -> float | None: ...
    @property
    def sq1_dop(self) -> float | None: ...
    @property
    def sq2_dop(self) -> float | None: ...
    @property
    def f_dop(self) -> float: ...
    @property
    def cond(self) -> float: ...
    @property
    def rank(self) -> int: ...
    @property
    def unknowns(self) -> list[int]: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def identifiable(self) -> npt.NDArray[np.bool_]: ...

@final
class HansonIndices:
    @property
    def wdot_dop(self) -> float: ...
    @property
    def f_dop(self) -> float: ...
    @property
    def cond(self) -> float: ...
    @property
    def rank(self) -> int: ...

@final
class BatchIndices:
    @property
    def dops(self) -> npt.NDArray[np.float64]: ...
    @property
    def cond(self) -> npt.NDArray[np.float64]: ...
    @property
    def rank(self) -> npt.NDArray[np.int64]: ...
    @property
    def gdop(self) -> npt.NDArray[np.float64]: ...
    @property
    def variances(self) -> npt.NDArray[np.float64]: ...
    @property
    def identifiable(self) -> npt.NDArray[np.bool_]: ...
    @property
    def unknowns(self) -> list[int]: ...

def layout_indices(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], gyro_axes: str = ""
) -> LayoutIndices: ...
def layout_hanson_indices(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> HansonIndices: ...
def batch_indices(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], gyro_axes: str = ""
) -> BatchIndices: ...

# -- what a layout can estimate (gfimu-py/src/analysis.rs) --------------------------------------
@final
class DifferentialEquation:
    @property
    def axis(self) -> int: ...
    @property
    def sensor_coefficients(self) -> list[float]: ...
    @property
    def quadratic_coefficients(self) -> list[float]: ...
    @property
    def known_coefficients(self) -> list[float]: ...

@final
class AlgebraicEquation:
    @property
    def sensor_coefficients(self) -> list[float]: ...
    @property
    def quadratic_coefficients(self) -> list[float]: ...
    @property
    def known_coefficients(self) -> list[float]: ...

@final
class LayoutAnalysis:
    @property
    def gyro_axes(self) -> str: ...
    @property
    def n_sensors(self) -> int: ...
    @property
    def n_rotation(self) -> int: ...
    @property
    def unknowns(self) -> list[int]: ...
    @property
    def rank(self) -> int: ...
    @property
    def identifiable(self) -> list[int]: ...
    @property
    def linear_rank(self) -> int: ...
    @property
    def linear_identifiable(self) -> list[int]: ...
    @property
    def differential(self) -> list[DifferentialEquation]: ...
    @property
    def algebraic(self) -> list[AlgebraicEquation]: ...
    @property
    def algebraic_checks(self) -> int: ...
    @property
    def observable_rank(self) -> int: ...
    @property
    def axes(self) -> list[tuple[bool, bool, bool]]: ...
    @property
    def kalman_filter(self) -> bool: ...
    @property
    def null_directions(self) -> list[list[float]]: ...
    @property
    def plane(self) -> Plane | None: ...
    @property
    def images(self) -> list[list[list[float]]]: ...
    @property
    def redundancy(self) -> int: ...
    @property
    def detectable(self) -> list[bool]: ...
    @property
    def isolable(self) -> list[bool]: ...
    @property
    def snapshot_redundancy(self) -> int: ...

@final
class Plane:
    @property
    def normal(self) -> list[float]: ...
    @property
    def thickness(self) -> float: ...
    @property
    def extent(self) -> float: ...
    @property
    def exact(self) -> bool: ...

def analyze_layout(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], gyro_axes: str = ""
) -> LayoutAnalysis: ...

# -- Cramér-Rao bound (gfimu-py/src/crb.rs) ------------------------------------------------------
CRB_PARAMETERS: list[str]

@final
class CramerRaoBounds:
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def estimable(self) -> npt.NDArray[np.bool_]: ...

def cramer_rao(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    omega: npt.NDArray[np.float64],
    accel_sigma: npt.NDArray[np.float64],
    gyro_axes: str,
    gyro_sigma: npt.NDArray[np.float64],
    gyro_range: float,
) -> CramerRaoBounds: ...

# -- maximum-likelihood snapshot estimates (gfimu-py/src/ml.rs) ----------------------------------
@final
class MlEstimates:
    @property
    def omega(self) -> npt.NDArray[np.float64]: ...
    @property
    def omega_dot(self) -> npt.NDArray[np.float64]: ...
    @property
    def f(self) -> npt.NDArray[np.float64]: ...
    @property
    def f_dot(self) -> npt.NDArray[np.float64]: ...
    @property
    def converged(self) -> npt.NDArray[np.bool_]: ...
    @property
    def iterations(self) -> npt.NDArray[np.uint32]: ...
    @property
    def determined(self) -> npt.NDArray[np.bool_]: ...
    @property
    def gyros_used(self) -> npt.NDArray[np.bool_]: ...

@final
class MlEstimator:
    def __new__(
        cls,
        positions: npt.NDArray[np.float64],
        directions: npt.NDArray[np.float64],
        accel_sigma: npt.NDArray[np.float64],
        gyro_axes: str,
        gyro_sigma: npt.NDArray[np.float64],
        max_iterations: int,
        step_tol: float,
        gyro_range: float,
    ) -> MlEstimator: ...
    def estimate(
        self,
        y: npt.NDArray[np.float64],
        gyro: npt.NDArray[np.float64],
        omega_prior: npt.NDArray[np.float64],
        carry_sign: bool,
        ages: npt.NDArray[np.float64] | None = None,
        clock: npt.NDArray[np.int64] | None = None,
    ) -> MlEstimates: ...

# -- placement design (gfimu-py/src/design.rs) --------------------------------------------------
METRIC_NAMES: list[str]
SURFACE_NAMES: list[str]

@final
class OptimizedLayout:
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def directions(self) -> npt.NDArray[np.float64]: ...
    @property
    def value(self) -> float: ...
    @property
    def evaluations(self) -> int: ...
    @property
    def history(self) -> npt.NDArray[np.float64]: ...

def rule_based(
    n_rot: int, l: float, seed: int, gyro_axes: str, include_origin_triad: bool
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def optimize(
    n_accel: int,
    l: float,
    surface: str,
    metrics: list[str],
    weights: list[float],
    nominal_omega: list[float],
    accel_sigma: float,
    gyro_sigma: float,
    require_kind: str,
    require_variables: list[int],
    gyro_axes: str,
    include_origin_triad: bool,
    seed: int,
    budget: int,
    starts: int,
    fs: float = 1000.0,
) -> OptimizedLayout: ...
def score_batch(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    metrics: list[str],
    weights: list[float],
    nominal_omega: list[float],
    accel_sigma: float,
    gyro_sigma: float,
    require_kind: str,
    require_variables: list[int],
    gyro_axes: str,
    fs: float = 1000.0,
) -> npt.NDArray[np.float64]: ...
def random_indices(
    n_accel: int,
    l: float,
    surface: str,
    include_origin_triad: bool,
    seed: int,
    stream: int,
    count: int,
    gyro_axes: str,
) -> BatchIndices: ...
def tolerance_indices(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    position_sd: float,
    direction_sd: float,
    seed: int,
    stream: int,
    count: int,
    gyro_axes: str,
) -> BatchIndices: ...

# -- Kalman filter and KF index (gfimu-py/src/ekf.rs) -----------------------------------------
EKF_USED: int
EKF_DROPPED: int
EKF_HELD: int
EKF_REINIT: int
EKF_GYRO_MISSING: int
EKF_GATED: int
EKF_ISOLATED: int
EKF_INPUT_HELD: int
EKF_FAULT_DETECTED: int

@final
class EkfDefaults:
    NAMES: ClassVar[list[str]]
    @property
    def q_scale(self) -> float: ...
    @property
    def hold_q_factor(self) -> float: ...
    @property
    def integration(self) -> str: ...
    @property
    def second_order(self) -> bool: ...
    @property
    def reinit_after(self) -> int: ...
    @property
    def nis_gate_z(self) -> float: ...
    @property
    def channel_gate_z(self) -> float: ...
    @property
    def huber_k(self) -> float: ...
    @property
    def reject_nis_factor(self) -> float: ...
    @property
    def isolate_after(self) -> int: ...
    @property
    def isolate_window(self) -> int: ...
    @property
    def monitor_every(self) -> int: ...
    @property
    def readmit_after(self) -> int: ...
    @property
    def branch_evidence(self) -> float: ...

@final
class EkfRun:
    @property
    def omega(self) -> npt.NDArray[np.float64]: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def nis(self) -> npt.NDArray[np.float64]: ...
    @property
    def dof(self) -> npt.NDArray[np.int64]: ...
    @property
    def flags(self) -> npt.NDArray[np.uint16]: ...
    @property
    def excluded(self) -> npt.NDArray[np.bool_]: ...

@final
class EkfInfo:
    @property
    def n_sensors(self) -> int: ...
    @property
    def dof(self) -> int: ...
    @property
    def rank_a(self) -> int: ...
    @property
    def algebraic_rank(self) -> int: ...
    @property
    def gyro_axes(self) -> str: ...

@final
class KfIndex:
    @property
    def std(self) -> npt.NDArray[np.float64]: ...
    @property
    def posterior(self) -> npt.NDArray[np.float64]: ...
    @property
    def prior(self) -> npt.NDArray[np.float64]: ...
    @property
    def converged(self) -> bool: ...
    @property
    def iterations(self) -> int: ...

def ekf_default_options() -> EkfDefaults: ...

# A pyo3 class: built by ``__new__`` and not subclassable.
@final
class Ekf:
    def __new__(
        cls,
        positions: npt.NDArray[np.float64],
        directions: npt.NDArray[np.float64],
        fs: float,
        accel_sigma: npt.NDArray[np.float64],
        omega0: npt.NDArray[np.float64],
        p0: npt.NDArray[np.float64],
        *,
        gyro_axes: str = "",
        gyro_sigma: npt.NDArray[np.float64] | None = None,
        accel_range: npt.NDArray[np.float64] | None = None,
        q_scale: float | None = None,
        hold_q_factor: float | None = None,
        integration: str | None = None,
        second_order: bool | None = None,
        reinit_after: int | None = None,
        nis_gate_z: float | None = None,
        channel_gate_z: float | None = None,
        huber_k: float | None = None,
        reject_nis_factor: float | None = None,
        isolate_after: int | None = None,
        isolate_window: int | None = None,
        monitor_every: int | None = None,
        readmit_after: int | None = None,
        branch_evidence: float | None = None,
    ) -> Ekf: ...
    def run(self, y: npt.NDArray[np.float64], gyro: npt.NDArray[np.float64] | None = None) -> EkfRun: ...
    def step(
        self, y: npt.NDArray[np.float64], gyro: npt.NDArray[np.float64] | None = None
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float, int, int, npt.NDArray[np.bool_]]: ...
    def state(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def set_state(self, omega: npt.NDArray[np.float64], covariance: npt.NDArray[np.float64]) -> None: ...
    def reset(self) -> None: ...
    def info(self) -> EkfInfo: ...
    def copy(self) -> Ekf: ...
    def export_state(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def restore(self, state: npt.NDArray[np.float64], workspace: npt.NDArray[np.float64]) -> None: ...

def kf_index(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    fs: float,
    accel_sigma: npt.NDArray[np.float64],
    omega: npt.NDArray[np.float64],
    *,
    gyro_axes: str = "",
    gyro_sigma: npt.NDArray[np.float64] | None = None,
    q_scale: float = 1.0,
    integration: str = "trapezoid",
    max_iterations: int = 1_000_000,
) -> KfIndex: ...

# -- strapdown navigation (gfimu-py/src/nav.rs) ---------------------------------------------
STANDARD_GRAVITY: float

@final
class Navigation:
    @property
    def q(self) -> npt.NDArray[np.float64]: ...
    @property
    def v(self) -> npt.NDArray[np.float64]: ...
    @property
    def p(self) -> npt.NDArray[np.float64]: ...

def strapdown(
    t: npt.NDArray[np.float64],
    omega: npt.NDArray[np.float64],
    f: npt.NDArray[np.float64],
    q0: npt.NDArray[np.float64],
    v0: npt.NDArray[np.float64],
    p0: npt.NDArray[np.float64],
    gravity: npt.NDArray[np.float64],
) -> Navigation: ...
def attitude_errors(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

# -- trajectories and simulation (gfimu-py/src/sim.rs) ---------------------------------------
ACCEL_ERROR_FIELDS: list[str]
GYRO_ERROR_FIELDS: list[str]

@final
class TrajectoryMotion:
    @property
    def omega(self) -> npt.NDArray[np.float64]: ...
    @property
    def omega_dot(self) -> npt.NDArray[np.float64]: ...
    @property
    def f(self) -> npt.NDArray[np.float64]: ...
    @property
    def start(self) -> float: ...
    @property
    def end(self) -> float: ...

@final
class SimulatedRun:
    @property
    def t(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def truth(self) -> npt.NDArray[np.float64]: ...
    @property
    def omega(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def directions(self) -> npt.NDArray[np.float64]: ...
    @property
    def bias(self) -> npt.NDArray[np.float64]: ...
    @property
    def scale_factor(self) -> npt.NDArray[np.float64]: ...
    @property
    def white_sd(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_bias(self) -> npt.NDArray[np.float64]: ...

def trajectory_motion(
    kind: str,
    params: list[float],
    t: npt.NDArray[np.float64],
    samples: tuple[npt.NDArray[np.float64], ...] | None = None,
) -> TrajectoryMotion: ...
def simulate(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    kind: str,
    params: list[float],
    samples: tuple[npt.NDArray[np.float64], ...] | None,
    fs: float,
    n_samples: int,
    seed: int,
    accel: npt.NDArray[np.float64] | None = None,
    gyro_axes: str = "",
    gyro: npt.NDArray[np.float64] | None = None,
) -> SimulatedRun: ...

# -- snapshot estimators (gfimu-py/src/estimators.rs) -------------------------------------------
@final
class LsInfo:
    @property
    def rank(self) -> int: ...
    @property
    def unknowns(self) -> list[int]: ...
    @property
    def identifiable(self) -> list[int]: ...
    @property
    def known_columns(self) -> list[int]: ...
    @property
    def needs_gyro_dot(self) -> bool: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64] | None: ...

def estimate_ls(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    gyro_axes: str = "",
    gyro: npt.NDArray[np.float64] | None = None,
    gyro_dot: npt.NDArray[np.float64] | None = None,
    accel_sigma: npt.NDArray[np.float64] | None = None,
    threads: int = 1,
) -> npt.NDArray[np.float64]: ...
def ls_info(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    gyro_axes: str = "",
    accel_sigma: npt.NDArray[np.float64] | None = None,
    noise_sigma: npt.NDArray[np.float64] | None = None,
) -> LsInfo: ...
def recover_omega(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    omega_prior: npt.NDArray[np.float64],
    gyro_axes: str = "",
    gyro: npt.NDArray[np.float64] | None = None,
    gyro_dot: npt.NDArray[np.float64] | None = None,
    accel_sigma: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]: ...
def integrate_differential(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    fs: float,
    omega0: list[float],
    gyro_axes: str = "",
    gyro: npt.NDArray[np.float64] | None = None,
    gyro_dot: npt.NDArray[np.float64] | None = None,
    accel_sigma: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]: ...

# -- the rate of a recorded array (gfimu-py/src/tracking.rs) ---------------------------------
TRACK_USED: int
TRACK_DROPPED: int
TRACK_HELD: int
TRACK_GYRO: int

@final
class RateSeries:
    @property
    def omega(self) -> npt.NDArray[np.float64]: ...
    @property
    def omega_dot(self) -> npt.NDArray[np.float64]: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def residual(self) -> npt.NDArray[np.float64]: ...
    @property
    def gamma(self) -> npt.NDArray[np.float64]: ...
    @property
    def flags(self) -> npt.NDArray[np.uint8]: ...
    @property
    def images(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def image(self) -> npt.NDArray[np.uint8] | None: ...
    @property
    def image_posterior(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def image_rates(self) -> npt.NDArray[np.float64] | None: ...

def track_rates(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    accel_sd: npt.NDArray[np.float64],
    accel: npt.NDArray[np.float64],
    fs: float,
    x0: npt.NDArray[np.float64],
    p0: npt.NDArray[np.float64],
    *,
    gyro: npt.NDArray[np.float64] | None = None,
    gyro_directions: npt.NDArray[np.float64] | None = None,
    gyro_sd: npt.NDArray[np.float64] | None = None,
    gyro_range: float = ...,
    jerk_psd: float,
    rate_noise: float,
    wdot_noise: float,
    noise: str,
    noise_gain: float,
    noise_floor: float,
    noise_per_rate: float,
    iterations: int,
    smooth: bool,
    images: bool = False,
    image_lag: int | None = None,
    switch_probability: float = 0.001,
    image_iterations: int = 3,
    planar_ratio: float = 0.2,
    accel_clock: npt.NDArray[np.int64] | None = None,
    gyro_clock: npt.NDArray[np.int64] | None = None,
    sample_age: npt.NDArray[np.float64] | None = None,
) -> RateSeries: ...
def snapshot_rates(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    accel_sd: npt.NDArray[np.float64],
    accel: npt.NDArray[np.float64],
    fs: float,
    omega0: npt.NDArray[np.float64],
    *,
    gyro: npt.NDArray[np.float64] | None = None,
    gyro_directions: npt.NDArray[np.float64] | None = None,
    gyro_sd: npt.NDArray[np.float64] | None = None,
    gyro_range: float = ...,
    guide: npt.NDArray[np.float64] | None = None,
    iterations: int = 20,
    accel_clock: npt.NDArray[np.int64] | None = None,
    gyro_clock: npt.NDArray[np.int64] | None = None,
    sample_age: npt.NDArray[np.float64] | None = None,
) -> RateSeries: ...

# -- calibration from recordings (gfimu-py/src/calibration.rs) -------------------------------
@final
class SelfCalibration:
    @property
    def accel_vector(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_bias(self) -> npt.NDArray[np.float64]: ...
    @property
    def position(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_vector(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_bias(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_delay(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_gain(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_gain_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_direction(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_direction_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_vector_status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def accel_bias_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_bias_status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def position_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def position_status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def gyro_gain(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_gain_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_direction(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_direction_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_vector_status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def gyro_bias_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_bias_status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def gyro_delay_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_delay_status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def index_accel_vector(self) -> npt.NDArray[np.int64]: ...
    @property
    def index_accel_bias(self) -> npt.NDArray[np.int64]: ...
    @property
    def index_position(self) -> npt.NDArray[np.int64]: ...
    @property
    def index_gyro_vector(self) -> npt.NDArray[np.int64]: ...
    @property
    def index_gyro_bias(self) -> npt.NDArray[np.int64]: ...
    @property
    def index_gyro_delay(self) -> npt.NDArray[np.int64]: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def identifiable(self) -> npt.NDArray[np.bool_]: ...
    @property
    def null_directions(self) -> int: ...
    @property
    def accel_static_sd(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_static_sd(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_dynamic_sd(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_dynamic_sd(self) -> npt.NDArray[np.float64]: ...
    @property
    def static_rms(self) -> float: ...
    @property
    def static_gyro_rms(self) -> float: ...
    @property
    def dynamic_rms(self) -> float: ...
    @property
    def dynamic_gyro_rms(self) -> float: ...
    @property
    def static_variance_factor(self) -> float: ...
    @property
    def accel_static_factor(self) -> npt.NDArray[np.float64]: ...
    @property
    def accel_static_rms(self) -> npt.NDArray[np.float64]: ...
    @property
    def static_forces(self) -> npt.NDArray[np.float64]: ...
    @property
    def dynamic_samples(self) -> npt.NDArray[np.int64]: ...
    @property
    def dynamic_omega(self) -> npt.NDArray[np.float64]: ...
    @property
    def dynamic_omega_dot(self) -> npt.NDArray[np.float64]: ...
    @property
    def dynamic_specific_force(self) -> npt.NDArray[np.float64]: ...
    @property
    def gauge_rotation(self) -> bool: ...
    @property
    def gauge_translation(self) -> bool: ...
    @property
    def gauge_scale(self) -> str: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def cost(self) -> float: ...

def static_intervals(
    accel: npt.NDArray[np.float64],
    accel_range: float,
    gyro: npt.NDArray[np.float64] | None,
    gyro_range: float,
    *,
    window: int,
    threshold: float,
    floor_quantile: float,
    min_length: int,
    margin: int,
) -> npt.NDArray[np.int64]: ...
def self_calibrate(
    accel: npt.NDArray[np.float64],
    accel_range: float,
    gyro: npt.NDArray[np.float64] | None,
    gyro_range: float,
    intervals: npt.NDArray[np.int64],
    accel_group: npt.NDArray[np.int64],
    gyro_delay_group: npt.NDArray[np.int64],
    accel_vector: npt.NDArray[np.float64],
    accel_bias: npt.NDArray[np.float64],
    position: npt.NDArray[np.float64],
    gyro_vector: npt.NDArray[np.float64],
    gyro_bias: npt.NDArray[np.float64],
    gyro_delay: npt.NDArray[np.float64],
    reference_directions: npt.NDArray[np.float64],
    reference_positions: npt.NDArray[np.float64],
    reference_gyro_vectors: npt.NDArray[np.float64],
    position_class: npt.NDArray[np.int64],
    *,
    estimate_accel_vector: bool,
    estimate_position: bool,
    estimate_gyro_vector: bool,
    estimate_gyro_delay: bool,
    dynamic: bool,
    min_rich_samples: int,
    scale_gauge: str,
    gravity: float,
    max_iterations: int,
    tolerance: float,
    variance_rounds: int,
) -> SelfCalibration: ...

# -- the paper's layouts (gfimu-py/src/presets.rs) -----------------------------------------------
@final
class PresetLayout:
    @property
    def name(self) -> str: ...
    @property
    def gyro_axes(self) -> str: ...
    @property
    def sensor_names(self) -> list[str]: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def directions(self) -> npt.NDArray[np.float64]: ...

def preset_names() -> list[str]: ...
def preset_layout(name: str, l: float) -> PresetLayout: ...

# -- sample timing (gfimu-py/src/timing.rs) ----------------------------------------------------
@final
class ClockFitResult:
    @property
    def period(self) -> float: ...
    @property
    def t0(self) -> float: ...
    @property
    def rate(self) -> npt.NDArray[np.float64]: ...
    @property
    def phase(self) -> npt.NDArray[np.float64]: ...
    @property
    def drift_t(self) -> npt.NDArray[np.float64]: ...
    @property
    def drift(self) -> npt.NDArray[np.float64]: ...
    @property
    def rate_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def phase_std(self) -> npt.NDArray[np.float64]: ...
    @property
    def window_t(self) -> npt.NDArray[np.float64]: ...
    @property
    def window_phase(self) -> npt.NDArray[np.float64]: ...
    @property
    def residual(self) -> float: ...
    @property
    def residual_without(self) -> float: ...
    @property
    def records(self) -> int: ...

def fit_clocks(
    t: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    valid: npt.NDArray[np.bool_],
    common: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    clock: npt.NDArray[np.int64],
    start_from: int,
    ridge: float,
    period: float,
    rate_min: float,
    rate_max: float,
    rate_step: float,
    window: float,
    rounds: int,
) -> ClockFitResult: ...
def track_clocks(
    t: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    valid: npt.NDArray[np.bool_],
    common: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    clock: npt.NDArray[np.int64],
    ridge: float,
    offsets: npt.NDArray[np.float64],
    common_rate: float,
    period: float,
    window: float,
    common_rate_span: float,
) -> ClockFitResult: ...
def clock_residuals(
    t: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    valid: npt.NDArray[np.bool_],
    common: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    clock: npt.NDArray[np.int64],
    start_from: int,
    ridge: float,
    ages: npt.NDArray[np.float64],
) -> tuple[float, float]: ...
def clock_at_record_time(
    t: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    valid: npt.NDArray[np.bool_],
    common: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    clock: npt.NDArray[np.int64],
    start_from: int,
    ridge: float,
    ages: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]: ...
def rotational_rate_of_change(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    omega: npt.NDArray[np.float64],
    omega_dot: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]: ...
def clock_ages(
    t: npt.NDArray[np.float64],
    period: float,
    t0: float,
    rate: npt.NDArray[np.float64],
    phase: npt.NDArray[np.float64],
    drift_t: npt.NDArray[np.float64],
    drift: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]: ...
