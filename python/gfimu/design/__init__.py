"""Placement design: rule-based layouts (Section 2.2), an optimiser, batch scoring, sweeps and
mounting-tolerance analysis.

Scoring happens in the Rust core, many candidate layouts per call, without the GIL. A candidate
is scored by an objective (a metric or weighted sum of :data:`OBJECTIVES`: the group DOPs, the
total DOP ``gdop = sqrt(trace pinv(H^T H))``, ``cond``, ``crb = sqrt(trace CRB(w))`` at a nominal
rate, or ``kf = sqrt(trace P)`` of the Kalman filter's steady-state posterior at that rate,
:attr:`gfimu.KfIndex.value`) subject to a requirement on what least squares must determine
(:data:`REQUIREMENTS` or a list of variables/groups). Every sweep returns a
:class:`gfimu.IndicesBatch`.

The optimiser (:func:`optimize`) is a multi-start random search with local refinement:

1. a quarter of the budget scores uniformly random layouts on the constraint surface
   (:data:`CONSTRAINTS`: sphere of radius l, cube of half-side l, or the three circles of
   radius l of Fig. 1), directions uniform on the unit sphere;
2. the best ``starts`` candidates each run a (1+16) evolution strategy that perturbs one or two
   sensors per offspring (Gaussian steps on the surface and on the direction; on the circles a
   sensor may jump to another plane), keeps improvements, and adapts its step size;
3. candidates that miss the requirement rank below every feasible one (by how much they miss
   it), so the search climbs toward feasibility; if none is feasible in the budget, a
   :class:`gfimu.GfimuError` says so.
"""

from gfimu._deprecation import module_getattr
from gfimu.design._spec import CONSTRAINTS, OBJECTIVES, REQUIREMENTS
from gfimu.design.optimizer import OptimizeResult, objective_value, optimize, score
from gfimu.design.plot import draw_layouts
from gfimu.design.rule import rule_based
from gfimu.design.sweeps import SweepResult, ToleranceResult, random_sweep, sweep, tolerance
from gfimu.indices import INDEX_NAMES, IndicesBatch

__all__ = [
    "CONSTRAINTS",
    "INDEX_NAMES",
    "OBJECTIVES",
    "REQUIREMENTS",
    "IndicesBatch",
    "OptimizeResult",
    "SweepResult",
    "ToleranceResult",
    "draw_layouts",
    "objective_value",
    "optimize",
    "random_sweep",
    "rule_based",
    "score",
    "sweep",
    "tolerance",
]

#: ``IndexSamples`` was the sweeps' result class; the sweeps now return :class:`gfimu.IndicesBatch`.
__getattr__ = module_getattr(__name__, {"IndexSamples": ("gfimu.IndicesBatch", IndicesBatch)})
