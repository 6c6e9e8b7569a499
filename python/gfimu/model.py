"""The 12 motion variables and the gyro-axis sets (the measurement model lives in the Rust core)."""

from __future__ import annotations

from gfimu import _core

#: The 12 variables of the measurement model, in the order used everywhere (the columns of H, Eq. 73).
VARIABLES: tuple[str, ...] = tuple(_core.VARIABLES)

#: The four groups whose DOPs the paper defines (Eqs. 77-80), with their variables.
GROUPS: dict[str, tuple[str, ...]] = {
    "wdot": VARIABLES[0:3],
    "sq1": VARIABLES[3:6],
    "sq2": VARIABLES[6:9],
    "f": VARIABLES[9:12],
}


def canonical_gyro_axes(gyro_axes: str) -> str:
    """Return ``gyro_axes`` in canonical order ("zy" -> "yz").

    Raises
    ------
    GfimuError
        For an unknown or repeated axis, or a value that is not a string.
    """
    if not isinstance(gyro_axes, str):
        raise _core.GfimuError(f"gyro_axes must be a string such as 'yz', got {type(gyro_axes).__name__}")
    return _core.canonical_gyro_axes(gyro_axes)
