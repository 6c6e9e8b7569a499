"""Type stubs of the native module ``gfimu._core`` (thin bindings of the Rust core).

Users should call the public API in :mod:`gfimu`; these are its building blocks.
"""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
VARIABLES: list[str]

class GfimuError(ValueError):
    """Invalid input to gfimu; the message names the argument and the problem."""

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
