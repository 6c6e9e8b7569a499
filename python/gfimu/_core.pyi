"""Type stubs of the native module ``gfimu._core`` (thin bindings of the Rust core).

Users should call the public API in :mod:`gfimu`; these are its building blocks.
"""

from typing import Any, final

import numpy as np
import numpy.typing as npt

# The runtime module lists every name it defines in ``__all__``; stubtest checks that this list
# (kept sorted: `ruff check --fix` sorts it) and the definitions below match it.
__all__ = [
    "ACCEL_ERROR_FIELDS",
    "CRB_PARAMETERS",
    "DESIGN_METRICS",
    "DESIGN_SURFACES",
    "EKF_DROPPED",
    "EKF_GATED",
    "EKF_GYRO_MISSING",
    "EKF_HELD",
    "EKF_INPUT_HELD",
    "EKF_ISOLATED",
    "EKF_REINIT",
    "EKF_USED",
    "GYRO_ERROR_FIELDS",
    "STANDARD_GRAVITY",
    "TRACK_DROPPED",
    "TRACK_GYRO",
    "TRACK_HELD",
    "TRACK_USED",
    "VARIABLES",
    "Ekf",
    "GfimuError",
    "__version__",
    "_internal_panic",
    "analyze_layout",
    "attitude_errors",
    "batch_indices",
    "canonical_gyro_axes",
    "cramer_rao",
    "ekf_default_options",
    "estimate_ls",
    "estimate_ml",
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
    "plane_mirror_of",
    "random_indices",
    "recover_omega",
    "rule_based",
    "score_batch",
    "self_calibrate",
    "set_memory_limit",
    "simulate",
    "snapshot_rates",
    "static_intervals",
    "strapdown",
    "tolerance_indices",
    "track_rates",
    "trajectory_motion",
]

__version__: str
VARIABLES: list[str]

class GfimuError(ValueError):
    """Invalid input to gfimu; the message names the argument and the problem."""

# -- shared guards (gfimu-py/src/guard.rs) -----------------------------------------------------
def set_memory_limit(limit: int) -> None: ...
def memory_limit() -> int: ...
def _internal_panic(message: str) -> None: ...

# -- layout and indices (gfimu-py/src/layout.rs) ---------------------------------------------
def normalized_directions(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def h_matrix(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def j_matrix(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def layout_indices(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], gyro_axes: str = ""
) -> dict[str, Any]: ...
def layout_hanson_indices(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64]
) -> dict[str, Any]: ...
def batch_indices(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], gyro_axes: str = ""
) -> dict[str, Any]: ...
def canonical_gyro_axes(gyro_axes: str) -> str: ...

# -- placement design (gfimu-py/src/design.rs) --------------------------------------------------
DESIGN_METRICS: list[str]
DESIGN_SURFACES: list[str]
CRB_PARAMETERS: list[str]

def analyze_layout(
    positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], gyro_axes: str = ""
) -> dict[str, Any]: ...
def cramer_rao(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    omega: npt.NDArray[np.float64],
    accel_sigma: npt.NDArray[np.float64],
    gyro_axes: str,
    gyro_sigma: npt.NDArray[np.float64],
) -> dict[str, Any]: ...
def estimate_ml(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    omega_prior: npt.NDArray[np.float64],
    accel_sigma: npt.NDArray[np.float64],
    gyro_axes: str,
    gyro: npt.NDArray[np.float64],
    gyro_sigma: npt.NDArray[np.float64],
) -> dict[str, Any]: ...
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
) -> dict[str, Any]: ...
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
) -> dict[str, Any]: ...
def tolerance_indices(
    positions: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
    position_sd: float,
    direction_sd: float,
    seed: int,
    stream: int,
    count: int,
    gyro_axes: str,
) -> dict[str, Any]: ...

# -- Kalman filter and KF index (gfimu-py/src/ekf.rs) -----------------------------------------
EKF_USED: int
EKF_DROPPED: int
EKF_HELD: int
EKF_REINIT: int
EKF_GYRO_MISSING: int
EKF_GATED: int
EKF_ISOLATED: int
EKF_INPUT_HELD: int

def ekf_default_options() -> dict[str, Any]: ...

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
    def run(
        self, y: npt.NDArray[np.float64], gyro: npt.NDArray[np.float64] | None = None
    ) -> dict[str, Any]: ...
    def step(
        self, y: npt.NDArray[np.float64], gyro: npt.NDArray[np.float64] | None = None
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float, int, int, npt.NDArray[np.bool_]]: ...
    def state(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def set_state(self, omega: npt.NDArray[np.float64], covariance: npt.NDArray[np.float64]) -> None: ...
    def reset(self) -> None: ...
    def info(self) -> dict[str, Any]: ...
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
) -> dict[str, Any]: ...

# -- strapdown navigation (gfimu-py/src/nav.rs) ---------------------------------------------
STANDARD_GRAVITY: float

def strapdown(
    t: npt.NDArray[np.float64],
    omega: npt.NDArray[np.float64],
    f: npt.NDArray[np.float64],
    q0: npt.NDArray[np.float64],
    v0: npt.NDArray[np.float64],
    p0: npt.NDArray[np.float64],
    gravity: npt.NDArray[np.float64],
) -> dict[str, npt.NDArray[np.float64]]: ...
def attitude_errors(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

# -- trajectories and simulation (gfimu-py/src/sim.rs) ---------------------------------------
ACCEL_ERROR_FIELDS: list[str]
GYRO_ERROR_FIELDS: list[str]

def trajectory_motion(
    kind: str,
    params: list[float],
    t: npt.NDArray[np.float64],
    samples: tuple[npt.NDArray[np.float64], ...] | None = None,
) -> dict[str, Any]: ...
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
) -> dict[str, Any]: ...

# -- snapshot estimators (gfimu-py/src/ls.rs) ------------------------------------------------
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
) -> dict[str, Any]: ...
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
) -> dict[str, Any]: ...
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
) -> dict[str, Any]: ...
def plane_mirror_of(positions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | None: ...

# -- calibration from recordings (gfimu-py/src/calibration.rs) -------------------------------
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
) -> dict[str, Any]: ...
