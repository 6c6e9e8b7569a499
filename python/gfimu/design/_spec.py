"""Parsing of objective, constraint and requirement arguments (names checked, valid ones listed)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._arrays import as_count, as_float_array, as_positive, as_real, as_seed, shown
from gfimu._core import GfimuError
from gfimu.cramer_rao import gyro_sigmas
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
    nominal_omega: object, accel_sigma: object, gyro_axes: str, gyro_sigma: object
) -> tuple[list[float], float, float]:
    """Nominal rate (rad/s), accelerometer and gyro noise for the ``crb`` objective."""
    if nominal_omega is None:
        c = 10.0 / np.sqrt(3.0)
        w = [c, c, c]
    else:
        arr = as_float_array(nominal_omega, "nominal_omega")
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise GfimuError(f"nominal_omega must be 3 finite numbers (rad/s), got {shown(arr.tolist())}")
        w = [float(v) for v in arr]
    a = as_positive(accel_sigma, "accel_sigma")
    if gyro_axes:
        gs = gyro_sigmas(gyro_axes, 1.0 if gyro_sigma is None else gyro_sigma)
        g = float(gs[gs > 0].min())
    else:
        g = 1.0
    return w, a, g


def positive_int(value: object, name: str) -> int:
    """A positive integer argument (below 2**63)."""
    return as_count(value, name)


def seed_value(value: object) -> int:
    """A seed: an integer in [0, 2**64)."""
    return as_seed(value)
