"""Rule-based placement of the paper's Section 2.2 (Fig. 1)."""

from __future__ import annotations

from gfimu import _core
from gfimu._arrays import as_bool, as_count, as_positive, as_seed, named_as_passed
from gfimu._deprecation import legacy_arguments
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = ["rule_based"]

_PLANE = {0: "yz", 1: "zx", 2: "xy"}


@legacy_arguments(old_order=("n_rot", "l", "seed", "gyro_axes"), renamed={"n_rot": "n_accel"})
def rule_based(
    n_accel: int, l: float, *, seed: int = 0, gyro_axes: str = "", include_origin_triad: bool = True
) -> Layout:
    """A random draw of the rule-based placement of Section 2.2 (Fig. 1).

    Every plane normal to an axis without a gyro (xy for z, yz for x, zx for y: all three for a
    GF-IMU, the Fig. 1 row of that axis for a GR-IMU) gets ``n_accel / (number of such axes)``
    accelerometers on its circle of radius ``l``: the 1st anywhere with any direction, the 2nd
    anywhere with a different direction, the 3rd with the direction normal to the plane. With the
    origin triad a GF-IMU draw has rank ``3 + n_accel`` and (with probability one) 3 differential
    equations and 0, 3 or 6 algebraic ones for ``n_accel`` = 3, 6, 9.

    Parameters
    ----------
    n_accel : int
        Accelerometers on the circles, besides the origin triad (the rotation accelerometers, as
        in :func:`optimize`): 3, 6 or 9 for a GF-IMU; k, 2k or 3k with gyros on 3 - k axes.
    l : float
        Circle radius, m.
    seed : int, default 0
        Seed of the draw (the same seed gives the same layout).
    gyro_axes : str, default ""
        Axes with gyros.
    include_origin_triad : bool, default True
        Start with three accelerometers at the origin along e_x, e_y, e_z.

    Returns
    -------
    Layout
        Sensors named ``O:x..`` (triad) and ``<plane>#<k>`` (k-th of that plane's circle).

    Raises
    ------
    GfimuError
        For an ``n_accel`` the rule does not define (the message lists the valid ones), a
        non-positive ``l``, or gyros on all three axes.
    """
    n = as_count(n_accel, "n_accel")
    g = canonical_gyro_axes(gyro_axes)
    arm = as_positive(l, "l")
    include_origin_triad = as_bool(include_origin_triad, "include_origin_triad")
    with named_as_passed(n_rot="n_accel"):
        p, d = _core.rule_based(n, arm, as_seed(seed), g, include_origin_triad)
    axes = [i for i in range(3) if "xyz"[i] not in g]
    names = ["O:x", "O:y", "O:z"] if include_origin_triad else []
    per_plane = n // len(axes)
    for k in range(per_plane):
        names += [f"{_PLANE[a]}#{k + 1}" for a in axes]
    title = f"rule-based (Section 2.2), {n} rotation accelerometers, l = {arm:g} m, seed {seed}"
    return Layout(p, d, names, title=title, gyro_axes=g)
