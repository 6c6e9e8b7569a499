"""Placement optimisation and batch scoring of candidate layouts (numerics in the Rust core)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_bool, as_count, as_float_array, as_layout, as_positive, as_seed, named_as_passed
from gfimu._deprecation import legacy_arguments
from gfimu.design._spec import RENAMED, crb_settings, parse_constraint, parse_objective, parse_requirement
from gfimu.indices import Indices, indices
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = ["OptimizeResult", "objective_value", "optimize", "score"]


#: Units of the objectives that have one (the DOPs per m/s^2 of accelerometer noise; crb and kf
#: at the given noise).
_OBJECTIVE_UNITS = {
    "wdot_dop": "rad/s^2 per m/s^2",
    "sq1_dop": "rad^2/s^2 per m/s^2",
    "sq2_dop": "rad^2/s^2 per m/s^2",
    "crb": "rad/s",
    "kf": "rad/s",
}


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`optimize` found.

    Attributes
    ----------
    layout : Layout
        The best layout (origin triad first when included).
    value : float
        Its objective value.
    objective : dict of str to float
        The metric weights.
    constraint : str
    require : str or tuple of str
    evaluations : int
        Candidate layouts scored.
    history : ndarray
        Best objective value after each local-refinement generation.
    indices : Indices
        The layout's indices (for its gyro axes).
    seed : int
    """

    layout: Layout
    value: float
    objective: dict[str, float]
    constraint: str
    require: Any
    evaluations: int
    history: np.ndarray = field(repr=False)
    indices: Indices = field(repr=False)
    seed: int = 0

    def __str__(self) -> str:
        objective = " + ".join(f"{w:g} {k}" if w != 1 else k for k, w in self.objective.items())
        unit = _OBJECTIVE_UNITS.get(next(iter(self.objective)), "") if len(self.objective) == 1 else ""
        ix = self.indices
        dops = "  ".join(
            f"{g}_dop {'-' if ix.dop(g) is None or ix.dop(g) == 0 else _display.num(ix.dop(g))}"
            for g in ("wdot", "sq1", "sq2", "f")
        )
        return "\n".join(
            [
                f"{self.layout.title}",
                f"  {objective} = {_display.num(self.value)}{' ' + unit if unit else ''} after "
                f"{self.evaluations} candidates (requirement: {self._require_text()})",
                f"  {dops}  cond {_display.num(ix.cond)}  rank {ix.rank}",
                _display.sensor_table(
                    self.layout.positions, self.layout.directions, self.layout.names, unit="m"
                ),
            ]
        )

    def _require_text(self) -> str:
        return self.require if isinstance(self.require, str) else ", ".join(map(str, self.require))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the layout in the file format of :meth:`Layout.as_dict`)."""
        return {
            "value": self.value,
            "objective": self.objective,
            "constraint": self.constraint,
            "require": self.require if isinstance(self.require, str) else list(self.require),
            "evaluations": self.evaluations,
            "seed": self.seed,
            "indices": self.indices.as_dict(),
            "layout": self.layout.as_dict(),
        }


@legacy_arguments(old_order=("n_accel", "l", "objective", "constraint"), renamed=RENAMED)
def optimize(
    n_accel: int,
    l: float,
    *,
    objective: object = "gdop",
    constraint: str = "sphere",
    gyro_axes: str = "",
    include_origin_triad: bool = True,
    require: object = "full_rank",
    seed: int = 0,
    budget: int = 100_000,
    starts: int = 8,
    omega: object = None,
    accel_sd: float = 1.0,
    gyro_sd: object = None,
    fs: float = 1000.0,
) -> OptimizeResult:
    """Search positions and directions of ``n_accel`` accelerometers that minimise ``objective``.

    Multi-start random search plus local refinement in the Rust core (see
    :mod:`gfimu.design`): a quarter of ``budget`` scores uniformly random layouts, then the best
    ``starts`` candidates are refined by a (1+16) evolution strategy with step-size adaptation.
    Seeded and reproducible.

    Parameters
    ----------
    n_accel : int
        Free accelerometers to place (the origin triad, when included, comes on top).
    l : float
        Radius of the sphere or circles, or half-side of the cube, m.
    objective : str or mapping, default "gdop"
        A metric of :data:`OBJECTIVES` (``wdot_dop, sq1_dop, sq2_dop, f_dop, gdop, cond, crb,
        kf``), a weighted sum as ``{"wdot_dop": 1, "f_dop": 0.5}`` or ``"wdot_dop=1,f_dop=0.5"``.
        ``gdop`` is ``sqrt(trace pinv(H^T H))``; ``crb`` is ``sqrt(trace CRB(w))`` at ``omega``;
        ``kf`` is the Kalman-filter index :attr:`gfimu.KfIndex.value`: the steady-state posterior
        ``sqrt(trace P)`` of the EKF at ``omega`` with noise ``accel_sd`` per sample at ``fs``
        (``inf`` where the filter cannot work). ``kf`` runs the filter's Riccati recursion per
        candidate (about a millisecond): give it a budget of thousands, not millions.
    constraint : str, default "sphere"
        ``"sphere"`` (radius l), ``"cube"`` (inside [-l, l]^3) or ``"circles"`` (the three
        circles of radius l in the xy, yz, zx planes, Fig. 1).
    gyro_axes : str, default ""
    include_origin_triad : bool, default True
    require : str or sequence of str, default "full_rank"
        ``"full_rank"`` (rank H = min(N, unknowns)), ``"all"`` (every unknown identifiable),
        ``"none"``, or variables/groups that must be identifiable (e.g. ``["wdot", "f"]``).
    seed : int, default 0
    budget : int, default 100000
        Candidate layouts to score in total.
    starts : int, default 8
        Local-refinement starts.
    omega : (3,) array_like, optional
        Nominal rate of the ``crb`` and ``kf`` objectives, rad/s (default 10 rad/s about
        (1, 1, 1)/sqrt(3)).
    accel_sd, gyro_sd : float, optional
        Noise sds for the ``crb`` and ``kf`` objectives (m/s^2, rad/s; per sample for ``kf``).
        ``gyro_sd`` may give one value per gyro axis; the smallest is used.
    fs : float, default 1000.0
        Sample rate for the ``kf`` objective, Hz.

    Returns
    -------
    OptimizeResult

    Raises
    ------
    GfimuError
        For unknown objective/constraint/requirement names (the valid ones are listed),
        non-positive ``l``/``budget``/``n_accel``, a requirement that more variables be
        identifiable than there are sensors, and when no candidate meets the requirement.
    """
    n = as_count(n_accel, "n_accel")
    arm = as_positive(l, "l")
    triad = as_bool(include_origin_triad, "include_origin_triad")
    weights = parse_objective(objective)
    surface = parse_constraint(constraint)
    kind, req_vars = parse_requirement(require)
    g = canonical_gyro_axes(gyro_axes)
    b = as_count(budget, "budget")
    st = as_count(starts, "starts")
    sd = as_seed(seed)
    w, a, gs = crb_settings(omega, accel_sd, gyro_axes.lower(), gyro_sd)
    with named_as_passed(**RENAMED):
        r = _core.optimize(
            n,
            arm,
            surface,
            list(weights),
            list(weights.values()),
            w,
            a,
            gs,
            kind,
            req_vars,
            g,
            triad,
            sd,
            b,
            st,
            as_positive(fs, "fs"),
        )
    names = (["O:x", "O:y", "O:z"] if triad else []) + [f"s{k}" for k in range(n)]
    desc = "+".join(weights) if len(weights) == 1 else ",".join(f"{k}={v:g}" for k, v in weights.items())
    lay = Layout(
        r.positions,
        r.directions,
        names,
        title=f"gfimu optimize: {n} accelerometers on the {surface} (l = {arm:g} m), {desc}, seed {sd}",
        gyro_axes=g,
    )
    return OptimizeResult(
        layout=lay,
        value=float(r.value),
        objective=weights,
        constraint=surface,
        # parse_requirement has checked that a non-string requirement is a sequence of names
        require=require if isinstance(require, str) else tuple(cast(Iterable[str], require)),
        evaluations=int(r.evaluations),
        history=r.history,
        indices=indices(lay, gyro_axes=g),
        seed=sd,
    )


@legacy_arguments(old_order=("positions", "directions", "objective"), renamed=RENAMED)
def score(
    positions: object,
    directions: object,
    *,
    objective: object = "gdop",
    gyro_axes: str = "",
    require: object = "full_rank",
    omega: object = None,
    accel_sd: float = 1.0,
    gyro_sd: object = None,
    fs: float = 1000.0,
) -> np.ndarray:
    """Objective values of B candidate layouts, scored in the Rust core without the GIL.

    Parameters
    ----------
    positions, directions : (B, N, 3) array_like
        Sensor positions (m) and directions of B layouts.
    objective, gyro_axes, require, omega, accel_sd, gyro_sd, fs
        As in :func:`optimize`.

    Returns
    -------
    (B,) ndarray
        Objective values; ``inf`` for layouts that miss the requirement.
    """
    p = as_float_array(positions, "positions", ndim=3)
    d = as_float_array(directions, "directions", ndim=3)
    weights = parse_objective(objective)
    kind, req_vars = parse_requirement(require)
    g = canonical_gyro_axes(gyro_axes)
    w, a, gs = crb_settings(omega, accel_sd, gyro_axes.lower(), gyro_sd)
    with named_as_passed(**RENAMED):
        return _core.score_batch(
            p, d, list(weights), list(weights.values()), w, a, gs, kind, req_vars, g, as_positive(fs, "fs")
        )


@legacy_arguments(old_order=("layout", "objective"), renamed=RENAMED)
def objective_value(layout: Layout, *, objective: object = "gdop", **options: Any) -> float:
    """The objective of one layout (``inf`` if it misses ``require``).

    Parameters
    ----------
    layout : Layout
    objective : str or mapping, default "gdop"
    **options
        ``gyro_axes``, ``require``, ``omega``, ``accel_sd``, ``gyro_sd``, ``fs``, as in
        :func:`optimize`.

    Returns
    -------
    float
    """
    lay = as_layout(layout)
    return float(score(lay.positions[None], lay.directions[None], objective=objective, **options)[0])
