"""What a layout can estimate: the paper's Section 2 analysis in words and as data.

With gyros on some axes (none for a GF-IMU) the outputs are ``y = A [wdot; f] + C q(w) + K wdot_gyro``
with ``q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]`` (see :mod:`gfimu` for the conventions):

* **differential equations** (a Kalman filter's process model): ``wdot_i = S_i (y - C q(w))`` for
  every angular acceleration ``A`` determines with the quadratic terms treated as known
  (the paper's Eqs. 11, 25, 34-36, 55-57, 69);
* **algebraic equations** (its measurement model): ``N^T y = N^T C q(w)``, ``N`` the left null
  space of ``A`` (Eqs. 13, 27, 37-39, 58-63, 70); only terms with an axis without a gyro count;
* **local observability** of the unknown rates from the algebraic equations: the rank of
  ``N^T C dq/dw`` at generic rates (at ``w = 0`` the Jacobian vanishes);
* a **Kalman filter** can estimate the rates when every axis without a gyro has a differential
  equation and is observed by the algebraic equations (Section 2.3).
"""

from __future__ import annotations

import re
import textwrap
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._arrays import as_layout, frozen
from gfimu._deprecation import legacy_arguments
from gfimu.layout import Layout
from gfimu.model import VARIABLES, canonical_gyro_axes

__all__ = [
    "AlgebraicEquation",
    "ArrayPlane",
    "AxisReport",
    "DifferentialEquation",
    "LayoutAnalysis",
    "analyze",
]

AXES = ("x", "y", "z")
#: Readable names of the six quadratic terms, in the order of ``q(w)``.
QUADRATIC_TERMS = ("wy*wz", "wx*wz", "wx*wy", "wx^2", "wy^2", "wz^2")
_QUADRATIC_AXES = ((1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2))
#: The 12 variables of H, the quadratic terms written as products.
_READABLE = (*VARIABLES[0:3], *QUADRATIC_TERMS, *VARIABLES[9:12])
#: Thickness over extent below which the report shows the plane of the positions: the mirror
#: image of the rate is then resolved only by the thickness.
NEARLY_PLANAR = 0.1
# Where to put a tangential / centripetal accelerometer for rotation about each axis.
_TANGENTIAL_HINT = {0: "+l e_y along e_z", 1: "+l e_z along e_x", 2: "+l e_x along e_y"}
_CENTRIPETAL_HINT = {0: "+l e_y along -e_y", 1: "+l e_z along -e_z", 2: "+l e_x along -e_x"}


def _terms(coefs: dict[str, float]) -> str:
    """'+1 y[a] - 0.5 wx^2' from name -> coefficient (zeros dropped)."""
    out = []
    for name, c in coefs.items():
        if c == 0.0:
            continue
        sign = "-" if c < 0 else "+"
        mag = f"{abs(c):.4g}"
        out.append(f"{sign} {'' if mag == '1' else mag + ' '}{name}")
    if not out:
        return "0"
    text = " ".join(out)
    return text[2:] if text.startswith("+ ") else "-" + text[1:]


@dataclass(frozen=True)
class DifferentialEquation:
    """``wdot_axis = sum_k a_k y_k + sum_j b_j q_j (+ gyro-measured wdot terms)``.

    Attributes
    ----------
    axis : str
        "x", "y" or "z".
    sensors : dict of str to float
        Output coefficients ``a_k`` by sensor name (1/m), non-zero ones only.
    quadratic : dict of str to float
        Coefficients ``b_j`` of the quadratic terms (:data:`QUADRATIC_TERMS`), non-zero only;
        terms of two gyro axes are known and named with a "(gyro)" suffix.
    known : dict of str to float
        Coefficients of gyro-measured angular accelerations, non-zero only.
    """

    axis: str
    sensors: dict[str, float]
    quadratic: dict[str, float]
    known: dict[str, float] = field(default_factory=dict)

    def __str__(self) -> str:
        rhs = {f"y[{k}]": v for k, v in self.sensors.items()}
        rhs |= self.quadratic
        rhs |= {f"{k}(gyro)": v for k, v in self.known.items()}
        return f"wdot_{self.axis} = {_terms(rhs)}"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"axis": self.axis, "sensors": self.sensors, "quadratic": self.quadratic, "known": self.known}


@dataclass(frozen=True)
class AlgebraicEquation:
    """``sum_k a_k y_k = sum_j b_j q_j (+ gyro-measured wdot terms)``, leading ``b_j`` = 1.

    Attributes
    ----------
    sensors : dict of str to float
        Output coefficients ``a_k`` by sensor name (1/m), non-zero only.
    quadratic : dict of str to float
        Coefficients of the quadratic terms, non-zero only (terms of two gyro axes are known).
    known : dict of str to float
        Coefficients of gyro-measured angular accelerations, non-zero only.
    """

    sensors: dict[str, float]
    quadratic: dict[str, float]
    known: dict[str, float] = field(default_factory=dict)

    def __str__(self) -> str:
        lhs = _terms({f"y[{k}]": v for k, v in self.sensors.items()})
        rhs = dict(self.quadratic) | {f"{k}(gyro)": v for k, v in self.known.items()}
        return f"{_terms(rhs)} = {lhs}"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"sensors": self.sensors, "quadratic": self.quadratic, "known": self.known}


@dataclass(frozen=True)
class AxisReport:
    """What one body axis gets: a gyro, a differential equation, algebraic observation."""

    axis: str
    gyro: bool
    differential: bool
    algebraic: bool

    def describe(self) -> str:
        """One line in words."""
        a = self.axis
        if self.gyro:
            return f"{a}: measured by a gyro"
        if self.differential and self.algebraic:
            return (
                f"{a}: differential equation for wdot_{a} (process model) and algebraic equations"
                f" observing w_{a} (measurement model)"
            )
        if self.differential:
            return f"{a}: only a differential equation for wdot_{a}; no algebraic equation observes w_{a}"
        if self.algebraic:
            return f"{a}: only algebraic equations observe w_{a}; no differential equation for wdot_{a}"
        return f"{a}: nothing: no differential equation for wdot_{a} and no algebraic equation observes w_{a}"


@dataclass(frozen=True)
class ArrayPlane:
    """The least-squares plane of the accelerometer positions.

    Attributes
    ----------
    normal : (3,) ndarray
        Unit normal (its largest component positive).
    thickness : float
        RMS distance of the positions from the plane, m.
    extent : float
        RMS spread of the positions along the plane's widest direction, m.
    planar : bool
        Whether the positions lie in the plane (to round-off): then the mirror image of the rate
        in the plane fits every sample as well as the rate.
    """

    normal: np.ndarray
    thickness: float
    extent: float
    planar: bool

    def describe(self) -> str:
        """One line in words."""
        n = ", ".join(f"{c:.3g}" for c in self.normal)
        if self.planar:
            return f"planar (normal [{n}], extent {self.extent:.4g} m)"
        return (
            f"{self.thickness:.3g} m RMS from the plane with normal [{n}], extent {self.extent:.4g} m"
            f" (thickness/extent {self.thickness / self.extent:.3g})"
        )


def describe_image(m: np.ndarray) -> str:
    """A rate image ``w -> M w`` in words: a sign pattern such as ``(-wx, -wy, wz)``, or ``M``."""
    m = np.asarray(m, dtype=float)
    if np.allclose(m, np.diag(np.diag(m)), atol=1e-12):
        return "(" + ", ".join(f"{'-' if m[i, i] < 0 else ''}w{AXES[i]}" for i in range(3)) + ")"
    rows = "; ".join(" ".join(f"{v:.4g}" for v in row) for row in m)
    return f"M w, M = [{rows}]"


@dataclass(frozen=True)
class LayoutAnalysis:
    """The Section 2 analysis of a layout (see the module docstring).

    ``str(report)`` is a readable report; :meth:`as_dict` the JSON form.

    Attributes
    ----------
    title : str
    n, n_rotation : int
        Accelerometers, and those that see rotation (off the origin, with a rotational term).
    gyro_axes : str
    unknowns : tuple of str
        Variables estimated from the accelerometers.
    rank : int
        Rank of H over the unknowns (snapshot least squares of the variables).
    identifiable : tuple of str
        Unknowns that least squares determines.
    linear_identifiable : tuple of str
        Angular accelerations and specific-force components determined with the quadratic terms
        treated as known.
    differential : tuple of DifferentialEquation
    algebraic : tuple of AlgebraicEquation
        A basis of the informative algebraic equations (reduced row-echelon form).
    algebraic_checks : int
        Further equations in gyro-known terms only (consistency checks).
    observable_rank : int
        Generic rank of the algebraic Jacobian with respect to the unknown rates.
    axes : tuple of AxisReport
    kalman_filter : bool
        Whether a Kalman filter can estimate every rate without a gyro.
    summary : str
        One sentence in words.
    advice : tuple of str
        What to add, if anything.
    null_directions : tuple of dict
        Combinations of the unknown variables snapshot least squares cannot see (a basis of the
        null space of H; variable name -> coefficient). Empty at full rank.
    plane : ArrayPlane or None
        The plane of the positions (``None`` when they do not span one).
    images : tuple of (3, 3) ndarray
        The maps ``w -> M w`` of the rate that one sample cannot tell from ``w`` (without gyros
        ``-w``; the sign patterns of cross products no equation sees; the mirror of a planar
        array): an estimator takes the sign from a prior or from the motion.
    redundancy : int
        Independent residuals of one sample with the rate known (a filter's): ``N - rank A``.
    detectable, isolable : tuple of str
        Sensors whose single fault leaves a residual, and those whose fault can be told from a
        fault of any other sensor (with the rate known).
    snapshot_redundancy : int
        Parity equations of a snapshot that also estimates the rate: ``N - rank H``.
    """

    title: str
    n: int
    n_rotation: int
    gyro_axes: str
    unknowns: tuple[str, ...]
    rank: int
    identifiable: tuple[str, ...]
    linear_identifiable: tuple[str, ...]
    differential: tuple[DifferentialEquation, ...]
    algebraic: tuple[AlgebraicEquation, ...]
    algebraic_checks: int
    observable_rank: int
    axes: tuple[AxisReport, ...]
    kalman_filter: bool
    summary: str
    advice: tuple[str, ...]
    null_directions: tuple[dict[str, float], ...] = ()
    plane: ArrayPlane | None = None
    images: tuple[np.ndarray, ...] = ()
    redundancy: int = 0
    detectable: tuple[str, ...] = ()
    isolable: tuple[str, ...] = ()
    snapshot_redundancy: int = 0

    @property
    def algebraic_rank(self) -> int:
        """Number of independent informative algebraic equations."""
        return len(self.algebraic)

    def axis(self, name: str) -> AxisReport:
        """The report of axis ``name`` ("x", "y" or "z")."""
        return self.axes[AXES.index(name)]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "title": self.title,
            "n": self.n,
            "n_rotation": self.n_rotation,
            "gyro_axes": self.gyro_axes,
            "unknowns": list(self.unknowns),
            "rank": self.rank,
            "identifiable": list(self.identifiable),
            "linear_identifiable": list(self.linear_identifiable),
            "differential": [d.as_dict() | {"equation": str(d)} for d in self.differential],
            "algebraic": [a.as_dict() | {"equation": str(a)} for a in self.algebraic],
            "algebraic_rank": self.algebraic_rank,
            "algebraic_checks": self.algebraic_checks,
            "observable_rank": self.observable_rank,
            "axes": {
                a.axis: {"gyro": a.gyro, "differential": a.differential, "algebraic": a.algebraic}
                for a in self.axes
            },
            "kalman_filter": self.kalman_filter,
            "summary": self.summary,
            "advice": list(self.advice),
            "null_directions": [dict(v) for v in self.null_directions],
            "plane": None
            if self.plane is None
            else {
                "normal": self.plane.normal.tolist(),
                "thickness": self.plane.thickness,
                "extent": self.plane.extent,
                "planar": self.plane.planar,
            },
            "images": [m.tolist() for m in self.images],
            "redundancy": self.redundancy,
            "detectable": list(self.detectable),
            "isolable": list(self.isolable),
            "snapshot_redundancy": self.snapshot_redundancy,
        }

    def __str__(self) -> str:
        gyro = f"gyros on {', '.join(self.gyro_axes)}" if self.gyro_axes else "no gyros (GF-IMU)"
        head = f"{self.title} - " if self.title else ""
        lines = [
            f"{head}{self.n} accelerometers ({self.n_rotation} see rotation), {gyro}",
            "",
            self.summary,
            "",
            f"Snapshot least squares (rank H = {self.rank} of {len(self.unknowns)} unknowns) determines: "
            + (", ".join(self.identifiable) or "nothing"),
            "",
            f"Differential equations ({len(self.differential)}, process model):",
        ]
        lines += [f"  {d}" for d in self.differential] or ["  none"]
        lines.append(f"Algebraic equations ({self.algebraic_rank} independent, measurement model):")
        lines += [f"  {a}" for a in self.algebraic] or ["  none"]
        if self.algebraic_checks:
            lines.append(f"  (+ {self.algebraic_checks} consistency check(s) in gyro-known terms only)")
        lines.append("Per axis:")
        lines += [f"  {a.describe()}" for a in self.axes]
        if self.null_directions:
            k = len(self.null_directions)
            lines.append(
                f"Unseen by snapshot least squares ({k} combination{'s' if k != 1 else ''}, the null space of H):"
            )
            lines += [f"  {_terms(v)}" for v in self.null_directions]
        if self.plane is not None and self.plane.thickness <= NEARLY_PLANAR * self.plane.extent:
            lines.append(f"Positions: {self.plane.describe()}")
        if self.images:
            # Each image kept on one line ("\0" is a space _fill does not break at).
            images = (describe_image(m).replace(" ", "\0") for m in self.images)
            lines.append("One sample cannot tell w from: " + ", ".join(images))
        lines.append(
            f"Faults with the rate known: redundancy {self.redundancy}; detectable "
            f"{len(self.detectable)} of {self.n}; isolable: {', '.join(self.isolable) or 'none'}"
        )
        if self.advice:
            lines.append("To improve:")
            lines += [f"  - {a}" for a in self.advice]
        return "\n".join(_fill(line) for line in lines)


def _fill(line: str, width: int = 100) -> str:
    """``line`` wrapped to ``width`` columns, continuing under its own indentation + 4."""
    if len(line) <= width:
        return line.replace("\0", " ")
    lead = " " * (len(line) - len(line.lstrip()))
    # Keep each term of an equation ("- 0.5 y[O:x]", "+ 0.2 wx*wz") on one line.
    glued = re.sub(r" ([+-]) (?=\S)", " \\1\0", line.strip())
    glued = re.sub(r"(\d) (?=y\[|w)", "\\1\0", glued)
    text = textwrap.fill(
        glued, width, initial_indent=lead, subsequent_indent=lead + "    ", break_on_hyphens=False
    )
    return text.replace("\0", " ")


def _summary(rep: _core.LayoutAnalysis, gyro: str) -> tuple[str, tuple[str, ...]]:
    axes = rep.axes
    unknown_axes = [i for i in range(3) if not axes[i][0]]
    n_rot = rep.n_rotation
    who = f"{n_rot} rotation accelerometer{'s' if n_rot != 1 else ''}"
    if gyro:
        who += f" with gyros on {', '.join(gyro)}"
    if not unknown_axes:
        return f"{who}: every rate is measured by a gyro; no Kalman filter is needed for w.", ()
    diff_axes = [i for i in unknown_axes if axes[i][1]]
    n_alg = len(rep.algebraic)
    terms = sorted(
        {
            QUADRATIC_TERMS[j]
            for e in rep.algebraic
            for j, c in enumerate(e.quadratic_coefficients)
            if c != 0.0
            and not all(a in gyro for a in (AXES[_QUADRATIC_AXES[j][0]], AXES[_QUADRATIC_AXES[j][1]]))
        },
        key=QUADRATIC_TERMS.index,
    )
    diff_text = ", ".join(f"wdot_{AXES[i]}" for i in diff_axes)
    alg_text = f"{n_alg} independent algebraic equation{'s' if n_alg != 1 else ''} (in {', '.join(terms)})"
    rates = ", ".join(f"w_{AXES[i]}" for i in unknown_axes)
    advice: list[str] = []
    for i in unknown_axes:
        if not axes[i][1]:
            advice.append(
                f"add an accelerometer with a tangential component for rotation about {AXES[i]}"
                f" (e.g. at {_TANGENTIAL_HINT[i]}, Fig. 10a) to get a differential equation for wdot_{AXES[i]}"
            )
    if n_alg == 0:
        advice.append(
            "add accelerometers with a centripetal component (Section 2.3), e.g. at "
            + "; ".join(_CENTRIPETAL_HINT[i] for i in unknown_axes)
        )
    else:
        for i in unknown_axes:
            if not axes[i][2]:
                advice.append(
                    f"add an accelerometer with a centripetal component for rotation about {AXES[i]}"
                    f" (e.g. at {_CENTRIPETAL_HINT[i]}) so that the algebraic equations observe w_{AXES[i]}"
                )
    lin = set(rep.linear_identifiable)
    for i in range(3):
        if 9 + i not in lin:
            advice.append(
                f"f_{AXES[i]} is not determined: add an accelerometer with a component along e_{AXES[i]}"
                " (e.g. at the origin)"
            )
    if rep.kalman_filter:
        text = (
            f"{who}: differential equations for {diff_text} and {alg_text}: a Kalman filter can"
            f" estimate {rates} (process model: the differential equations, measurement model: the"
            " algebraic ones)."
        )
    elif diff_axes and n_alg == 0:
        text = (
            f"{who}: only differential equations for {diff_text}, no algebraic equation:"
            f" a Kalman filter cannot estimate {rates}; integrating wdot alone drifts"
        )
    elif not diff_axes and n_alg > 0:
        text = (
            f"{who}: only {alg_text}, no differential equation: a Kalman filter cannot estimate"
            f" {rates}; the algebraic equations give the rates only up to sign, sample by sample"
        )
    elif not diff_axes:
        text = f"{who}: neither differential nor algebraic equations: {rates} cannot be estimated"
    else:
        missing = [AXES[i] for i in unknown_axes if not (axes[i][1] and axes[i][2])]
        text = (
            f"{who}: differential equations for {diff_text or 'no axis'} and {alg_text}, but not both"
            f" kinds for axis {', '.join(missing)}: a Kalman filter cannot estimate every rate"
        )
    if advice and not rep.kalman_filter:
        text += "; " + advice[0]
    if not text.endswith("."):
        text += "."
    return text, tuple(advice)


@legacy_arguments(old_order=("layout", "gyro_axes"))
def analyze(layout: Layout, *, gyro_axes: str = "") -> LayoutAnalysis:
    """Which variables a layout determines, which differential and algebraic equations it gives,
    and whether a Kalman filter can estimate the angular rate (the paper's Sections 2.1-2.3).

    Parameters
    ----------
    layout : Layout
    gyro_axes : str, default ""
        Axes measured by gyroscopes (GR-IMU), e.g. ``"yz"``.

    Returns
    -------
    LayoutAnalysis
        ``print(report)`` for words, ``report.as_dict()`` for JSON.

    Examples
    --------
    >>> import gfimu
    >>> rep = gfimu.analyze(gfimu.presets.get("son2026_fig6"))
    >>> rep.kalman_filter, len(rep.differential), rep.algebraic_rank
    (True, 3, 3)
    """
    layout = as_layout(layout)
    g = canonical_gyro_axes(gyro_axes)
    rep = _core.analyze_layout(layout.positions, layout.directions, g)
    names = layout.names

    def sensor_terms(coefs: list[float]) -> dict[str, float]:
        return {names[k]: float(c) for k, c in enumerate(coefs) if c != 0.0}

    def quad_terms(coefs: list[float]) -> dict[str, float]:
        # Terms of two gyro axes are known from the gyros: marked "(gyro)".
        out = {}
        for j, c in enumerate(coefs):
            if c != 0.0:
                a, b = _QUADRATIC_AXES[j]
                known = AXES[a] in g and AXES[b] in g
                out[QUADRATIC_TERMS[j] + ("(gyro)" if known else "")] = float(c)
        return out

    def known_terms(coefs: list[float]) -> dict[str, float]:
        return {f"wdot_{AXES[i]}": float(c) for i, c in enumerate(coefs) if c != 0.0}

    differential = tuple(
        DifferentialEquation(
            axis=AXES[d.axis],
            sensors=sensor_terms(d.sensor_coefficients),
            quadratic=quad_terms(d.quadratic_coefficients),
            known=known_terms(d.known_coefficients),
        )
        for d in rep.differential
    )
    algebraic = tuple(
        AlgebraicEquation(
            sensors=sensor_terms(a.sensor_coefficients),
            quadratic=quad_terms(a.quadratic_coefficients),
            known=known_terms(a.known_coefficients),
        )
        for a in rep.algebraic
    )
    axes = tuple(
        AxisReport(axis=AXES[i], gyro=gy, differential=df, algebraic=al)
        for i, (gy, df, al) in enumerate(rep.axes)
    )
    summary, advice = _summary(rep, g)
    plane = rep.plane
    return LayoutAnalysis(
        title=layout.title,
        n=rep.n_sensors,
        n_rotation=rep.n_rotation,
        gyro_axes=g,
        unknowns=tuple(VARIABLES[i] for i in rep.unknowns),
        rank=rep.rank,
        identifiable=tuple(VARIABLES[i] for i in rep.identifiable),
        linear_identifiable=tuple(VARIABLES[i] for i in rep.linear_identifiable),
        differential=differential,
        algebraic=algebraic,
        algebraic_checks=rep.algebraic_checks,
        observable_rank=rep.observable_rank,
        axes=axes,
        kalman_filter=rep.kalman_filter,
        summary=summary,
        advice=advice,
        null_directions=tuple(
            {_READABLE[j]: float(c) for j, c in enumerate(v) if c != 0.0} for v in rep.null_directions
        ),
        plane=None
        if plane is None
        else ArrayPlane(frozen(plane.normal), float(plane.thickness), float(plane.extent), bool(plane.exact)),
        images=tuple(frozen(m) for m in rep.images),
        redundancy=rep.redundancy,
        detectable=tuple(names[k] for k, d in enumerate(rep.detectable) if d),
        isolable=tuple(names[k] for k, i in enumerate(rep.isolable) if i),
        snapshot_redundancy=rep.snapshot_redundancy,
    )
