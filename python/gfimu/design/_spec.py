"""Parsing of objective, constraint and requirement arguments (names checked, valid ones listed)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._arrays import as_positive, as_real, as_vector3, shown
from gfimu._core import GfimuError
from gfimu.cramer_rao import gyro_sds
from gfimu.model import GROUPS, VARIABLES

#: Objective metric names: the group DOPs, the total DOP sqrt(trace P), cond, and the CRB of w.
OBJECTIVES: tuple[str, ...] = tuple(_core.METRIC_NAMES)
#: Where free accelerometers may go: on the sphere of radius l, in the cube of half-side l, or on
#: the three circles of radius l in the xy, yz and zx planes (the paper's Fig. 1).
CONSTRAINTS: tuple[str, ...] = tuple(_core.SURFACE_NAMES)
#: Named requirements (besides a list of variables or groups that must be identifiable).
REQUIREMENTS: tuple[str, ...] = ("full_rank", "all", "none")


def parse_objective(objective: object) -> dict[str, float]:
    """``"gdop"``, ``"wdot_dop+f_dop"``, ``"wdot_dop=1,f_dop=0.5"`` or ``{"wdot_dop": 1}`` -> weights."""
    if isinstance(objective, str):
        weights: dict[str, float] = {}
        parts = [p.strip() for p in objective.replace("+", ",").split(",") if p.strip()]
        if not parts:
            raise GfimuError(f"objective must name a metric; valid: {', '.join(OBJECTIVES)}")
        for part in parts:
            name, _, w = part.partition("=")
            try:
                weight = float(w) if w else 1.0
            except ValueError:
                raise GfimuError(f"objective: weight {shown(w)} of {shown(name)} is not a number") from None
            weights[name.strip()] = weights.get(name.strip(), 0.0) + weight
    elif isinstance(objective, Mapping):
        weights = {}
        for k, v in objective.items():
            if not isinstance(k, str):
                raise GfimuError(f"objective keys must be metric names, got {shown(k)}")
            weights[k] = as_real(v, f"objective: weight of {k!r}")
    else:
        raise GfimuError(
            f"objective must be a metric name or a mapping of names to weights; valid names: {', '.join(OBJECTIVES)}"
        )
    for name, weight in weights.items():
        if name not in OBJECTIVES:
            raise GfimuError(f"objective {shown(name)} is unknown; valid: {', '.join(OBJECTIVES)}")
        if not (np.isfinite(weight) and weight >= 0):
            raise GfimuError(
                f"objective: weight of {shown(name)} must be finite and non-negative, got {shown(weight)}"
            )
    if not any(w > 0 for w in weights.values()):
        raise GfimuError("objective: give at least one metric a positive weight")
    return weights


def parse_constraint(constraint: object) -> str:
    """A surface name."""
    if not isinstance(constraint, str) or constraint not in CONSTRAINTS:
        raise GfimuError(f"constraint {shown(constraint)} is unknown; valid: {', '.join(CONSTRAINTS)}")
    return constraint


def parse_requirement(require: object) -> tuple[str, list[int]]:
    """``"full_rank"``, ``"all"``, ``"none"``, variables/groups, or a list mixing them ->
    (comma-separated kinds, variable indices)."""
    if isinstance(require, str):
        items: list[Any] = [require]
    elif isinstance(require, Iterable):
        items = list(require)
    else:
        raise GfimuError(f"require must be one of {', '.join(REQUIREMENTS)} or a list of variables/groups")
    if not items:
        raise GfimuError("require: the list is empty (use 'none' for no requirement)")
    kinds: list[str] = []
    out: set[int] = set()
    for item in items:
        if item in REQUIREMENTS:
            kinds.append(item)
        elif item in GROUPS:
            out |= {VARIABLES.index(v) for v in GROUPS[item]}
        elif item in VARIABLES:
            out.add(VARIABLES.index(item))
        else:
            raise GfimuError(
                f"require: {shown(item)} is neither {', '.join(REQUIREMENTS)}, a group ({', '.join(GROUPS)})"
                f" nor a variable ({', '.join(VARIABLES)})"
            )
    return ",".join(kinds) or "none", sorted(out)


def crb_settings(
    omega: object, accel_sd: object, gyro_axes: str, gyro_sd: object
) -> tuple[list[float], float, float]:
    """Nominal rate (rad/s), accelerometer and gyro noise sds for the ``crb`` and ``kf`` objectives."""
    if omega is None:
        c = 10.0 / np.sqrt(3.0)
        w = [c, c, c]
    else:
        w = [float(v) for v in as_vector3(omega, "omega", unit="rad/s")]
    a = as_positive(accel_sd, "accel_sd")
    if gyro_axes:
        gs = gyro_sds(gyro_axes, 1.0 if gyro_sd is None else gyro_sd)
        g = float(gs[gs > 0].min())
    else:
        g = 1.0
    return w, a, g


#: The deprecated keywords of the design functions: noise sds are ``_sd``, the nominal rate of
#: the crb and kf objectives is ``omega`` (as in :func:`gfimu.crb` and :func:`gfimu.kf_index`).
RENAMED = {"accel_sigma": "accel_sd", "gyro_sigma": "gyro_sd", "nominal_omega": "omega"}
