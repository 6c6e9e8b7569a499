"""Accelerometer layouts from the paper and the literature it reviews.

Every preset takes the lever arm ``l`` (m) and includes the origin triad (three accelerometers at
r = 0 along e_x, e_y, e_z) where the paper's figure does. ``names()`` lists them; ``info(name)``
gives the source; ``get(name, l=...)`` builds the :class:`~gfimu.Layout`.

Sensor names say where a sensor is and which way it measures: ``"+x:y"`` sits at ``+l e_x`` and
measures along ``e_y``; ``"O:x"`` is the origin sensor along ``e_x``; ``"+x:yz"`` measures along
``(e_y + e_z)/sqrt(2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

from gfimu import _core
from gfimu._arrays import as_positive, shown
from gfimu._core import GfimuError
from gfimu.layout import Layout

__all__ = ["PresetInfo", "get", "info", "names"]


@dataclass(frozen=True)
class PresetInfo:
    """Where a preset comes from."""

    name: str
    title: str
    source: str
    figure: str
    n: int
    gyro_axes: str
    description: str


def _p(name: str, title: str, source: str, figure: str, description: str) -> PresetInfo:
    """The source of a preset; its geometry and gyro axes are the core's (``_core.preset_layout``)."""
    core = _core.preset_layout(name, 1.0)
    return PresetInfo(name, title, source, figure, len(core.sensor_names), core.gyro_axes, description)


_PRESETS: dict[str, PresetInfo] = {
    p.name: p
    for p in [
        _p(
            "tan2001",
            "Tan et al. 2001 (Chen et al. 1994 cube), origin triad + 6",
            "Tan, Park, Mostov & Varaiya 2001; Chen, Lee & DeBra 1994",
            "Fig. 11a / Fig. 8b",
            "Six accelerometers at the centres of the faces of a cube of half-side l, measuring at 45 deg"
            " in the face plane (Fig. 11a).",
        ),
        _p(
            "vaknin2016",
            "Vaknin & Klein 2016, origin triad + 6",
            "Vaknin & Klein 2016, Coarse leveling of gyro-free INS",
            "Fig. 11b / Fig. 8c",
            "Tangential pairs on opposite sides of each axis: only tangential accelerations, so H has"
            " rank 6 and the angular accelerations cannot be told from the cross products.",
        ),
        _p(
            "padgaonkar1975",
            "Padgaonkar et al. 1975 (9 accelerometers), origin triad + 6",
            "Padgaonkar, Krieger & King 1975",
            "Fig. 11c / Fig. 8d",
            "Two tangential accelerometers at +l on each axis.",
        ),
        _p(
            "son2026_fig6",
            "Son, Han & Hwang 2026 Fig. 6, origin triad + 6",
            "Son, Han & Hwang 2026 (this paper), Section 3.2",
            "Fig. 11d / Fig. 6",
            "A centripetal and a tangential accelerometer at +l on each axis: both differential"
            " (Eqs. 34-36) and algebraic (Eqs. 37-39) equations, so a Kalman filter can estimate w.",
        ),
        _p(
            "edwan2011",
            "Edwan et al. 2011, origin triad + three triads at +l",
            "Edwan, Knedlik & Loffeld 2011, Constrained angular motion estimation in a GF-IMU",
            "Fig. 7 / Fig. 8e",
            "Triads at +l on each axis: 12 accelerometers, H of full rank 12 (Eqs. 46-66).",
        ),
        _p(
            "tangential3",
            "Schuler et al. 1967 type, origin triad + 3 tangential",
            "Schuler, Grammatikos & Fegley 1967; the paper's Fig. 5",
            "Fig. 8a / Fig. 5",
            "One tangential accelerometer per plane: only differential equations (Eq. 25), so no"
            " Kalman filter (Section 2.3).",
        ),
        _p(
            "planar2d",
            "Planar GF-IMU of Fig. 3: two at the origin, tangential + centripetal at +l e_x",
            "Son, Han & Hwang 2026, Section 3.1",
            "Fig. 3",
            "Motion in the xy plane about z (use gyro_axes='xy' to state w_x = w_y = 0): Eq. (11)"
            " is the process model, Eq. (13) the measurement model. f_z is not observed.",
        ),
        _p(
            "gr_fig9",
            "GR-IMU of Fig. 9: origin triad with gyros on y and z",
            "Son, Han & Hwang 2026, Section 3.3",
            "Fig. 9",
            "The linear-motion triad of a GR-IMU whose y and z rates come from gyroscopes; x rotation"
            " needs the accelerometers of Fig. 10.",
        ),
        _p(
            "gr_fig10a",
            "GR-IMU of Fig. 10a: gyros y, z; tangential accelerometer at +l e_y along e_z",
            "Son, Han & Hwang 2026, Eq. (67)",
            "Fig. 10a",
            "y = f_z + l wdot_x + l wy wz (Eq. 67 as corrected): the differential equation Eq. (69).",
        ),
        _p(
            "gr_fig10b",
            "GR-IMU of Fig. 10b: gyros y, z; centripetal accelerometer at +l e_y along e_y",
            "Son, Han & Hwang 2026, Eq. (68)",
            "Fig. 10b",
            "y = f_y - l wz^2 - l wx^2 (Eq. 68): the algebraic equation Eq. (70).",
        ),
        _p(
            "gr_fig10",
            "GR-IMU of Fig. 10a + 10b: gyros y, z; both accelerometers at +l e_y",
            "Son, Han & Hwang 2026, Eqs. (67)-(70)",
            "Figs. 10a-b",
            "Both kinds of equation for the x rate, so a Kalman filter can estimate it.",
        ),
    ]
}

#: The four layouts of the paper's Fig. 11, in Table 2 order.
FIG11: tuple[str, ...] = ("tan2001", "vaknin2016", "padgaonkar1975", "son2026_fig6")


def names() -> list[str]:
    """Names of all presets."""
    return list(_PRESETS)


def _lookup(name: str) -> PresetInfo:
    if not isinstance(name, str) or name not in _PRESETS:
        raise GfimuError(f"name: unknown preset {shown(name)}; presets are: {', '.join(_PRESETS)}")
    return _PRESETS[name]


def info(name: str) -> PresetInfo:
    """Source and description of preset ``name``."""
    return _lookup(name)


def get(name: str, l: float = 1.0) -> Layout:
    """Build preset ``name`` with lever arm ``l`` (m, > 0).

    Raises
    ------
    GfimuError
        For an unknown name (the message lists the valid ones) or a non-positive ``l``.
    """
    p = _lookup(name)
    arm = as_positive(l, "l")
    try:
        c = _core.preset_layout(name, arm)
        return Layout(c.positions, c.directions, list(c.sensor_names), title=p.title, gyro_axes=c.gyro_axes)
    except GfimuError as exc:
        raise GfimuError(f"l = {shown(arm)}: {exc}") from None
