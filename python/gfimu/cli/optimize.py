"""``gfimu optimize``: search a layout, compare it with the best preset of its size, and (when
asked) write it and draw both."""

from __future__ import annotations

import argparse
import math
from typing import Any

from gfimu import presets
from gfimu.cli._common import (
    add_old_spelling,
    add_output_argument,
    add_vector_argument,
    check_output,
    check_picture,
    count,
    fmt,
    fmt_dop,
    positive,
    print_json,
    say,
    seed,
    table,
)
from gfimu.design import CONSTRAINTS, OBJECTIVES, REQUIREMENTS, draw_layouts, objective_value, optimize
from gfimu.design._spec import parse_objective
from gfimu.indices import indices
from gfimu.layout import Layout

#: Unit of each objective metric. The DOPs are per m/s^2 of accelerometer noise (so 1/m for the
#: rotational groups); crb and kf are rate stds at the given noise.
OBJECTIVE_UNITS = {
    "wdot_dop": "(rad/s^2)/(m/s^2)",
    "sq1_dop": "(rad^2/s^2)/(m/s^2)",
    "sq2_dop": "(rad^2/s^2)/(m/s^2)",
    "f_dop": "",
    "gdop": "",
    "cond": "",
    "crb": "rad/s",
    "kf": "rad/s",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimize",
        help="optimise accelerometer positions and directions for an index",
        description="Multi-start random search + local refinement of a layout (scored in the Rust core). "
        "Prints it beside the best preset with the same sensor count; writes the layout file with "
        "--out and draws both with --plot.",
    )
    p.add_argument("--n", type=count, required=True, help="free accelerometers to place")
    p.add_argument("--l", type=positive, default=1.0, metavar="M", help="radius / half-side in m (default 1)")
    p.add_argument(
        "--objective",
        default="gdop",
        help=f"a metric ({', '.join(OBJECTIVES)}) or a weighted sum like wdot_dop=1,f_dop=0.5 (default gdop)",
    )
    p.add_argument(
        "--constraint", default="sphere", choices=CONSTRAINTS, help="mounting surface (default sphere)"
    )
    p.add_argument(
        "--require",
        default="full_rank",
        help=f"{', '.join(REQUIREMENTS)}, or comma-separated variables/groups (default full_rank)",
    )
    p.add_argument("--gyro", default="", metavar="AXES", help="gyro axes, e.g. yz (default none)")
    add_vector_argument(
        p,
        "--omega",
        default=None,
        metavar=("WX", "WY", "WZ"),
        help="nominal rate of the crb and kf objectives, rad/s (default 10 rad/s about (1,1,1))",
    )
    p.add_argument(
        "--accel-sd",
        type=positive,
        default=1.0,
        metavar="M_S2",
        help="accelerometer noise sd of crb/kf, m/s^2 (default 1)",
    )
    add_old_spelling(p, "--accel-sigma", "--accel-sd")
    p.add_argument(
        "--fs", type=positive, default=1000.0, metavar="HZ", help="sample rate of kf (default 1000)"
    )
    p.add_argument("--no-triad", action="store_true", help="do not include the origin triad")
    p.add_argument("--seed", type=seed, default=0, help="search seed (default 0)")
    p.add_argument(
        "--budget", type=count, default=100_000, help="candidate layouts to score (default 100000)"
    )
    add_output_argument(p, help="write the layout to this file (.toml or .json; default: do not write)")
    p.add_argument(
        "--plot", default=None, metavar="IMAGE", help="draw the result and the best preset (e.g. out.png)"
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _require(text: str) -> object:
    return text if text in REQUIREMENTS else [t.strip() for t in text.split(",") if t.strip()]


def _value(v: float) -> str:
    """An objective value with four significant digits (the kf index is often ~1e-5)."""
    return "inf" if math.isinf(v) else f"{v:.4g}"


def evaluation_point(weights: dict[str, float], args: argparse.Namespace) -> str:
    """Where the ``crb`` and ``kf`` objectives are evaluated: the nominal rate and the noise
    ("" when neither is in ``weights``)."""
    if "crb" not in weights and "kf" not in weights:
        return ""
    if args.omega is None:
        rate = "w = 10 rad/s about (1, 1, 1)"
    else:
        rate = "w = (" + ", ".join(f"{v:g}" for v in args.omega) + ") rad/s"
    note = f"evaluated at {rate}, accelerometer noise {args.accel_sd:g} m/s^2 per sample"
    if args.gyro:
        note += ", gyro noise 1 rad/s"
    return note + (f", {args.fs:g} Hz" if "kf" in weights else "")


def _name_unit_note(weights: dict[str, float], args: argparse.Namespace) -> tuple[str, str, str]:
    note = evaluation_point(weights, args)
    if len(weights) != 1:  # a sum of different units has none
        return " + ".join(f"{w:g} {k}" if w != 1 else k for k, w in weights.items()), "", note
    ((name, w),) = weights.items()
    return ("" if w == 1 else f"{w:g} ") + name, OBJECTIVE_UNITS.get(name, ""), note


def objective_label(weights: dict[str, float], args: argparse.Namespace) -> str:
    """The objective's name, unit and noise, e.g. ``"crb in rad/s, at 1 m/s^2 accelerometer noise"``."""
    name, unit, note = _name_unit_note(weights, args)
    if unit:
        name += f" in {unit}"
    else:
        name += " (dimensionless)" if name in ("f_dop", "cond") else " (mixed units)"
    return ", ".join(p for p in (name, note) if p)


def objective_text(weights: dict[str, float], value: float, args: argparse.Namespace) -> str:
    """``"crb = 0.3531 rad/s"``."""
    name, unit, _ = _name_unit_note(weights, args)
    return f"{name} = {_value(value)}" + (f" {unit}" if unit else "")


def _noise(args: argparse.Namespace) -> dict[str, Any]:
    return {"omega": args.omega, "accel_sd": args.accel_sd, "fs": args.fs}


def run(args: argparse.Namespace) -> int:
    if args.output:
        check_output(args.output, "--out", (".toml", ".json"))
    if args.plot:
        check_picture(args.plot, "--plot")
    require = _require(args.require)
    parse_objective(args.objective)  # refuse a bad objective before the search
    res = optimize(
        args.n,
        args.l,
        objective=args.objective,
        constraint=args.constraint,
        gyro_axes=args.gyro,
        include_origin_triad=not args.no_triad,
        require=require,
        seed=args.seed,
        budget=args.budget,
        **_noise(args),
    )
    if args.output:
        res.layout.to_file(args.output)
    # The best preset with the same sensor count on the same objective (feasible ones first).
    best_name, best_val = None, math.inf
    for name in presets.names():
        lay = presets.get(name, l=args.l)
        if lay.n != res.layout.n:
            continue
        v = objective_value(
            lay, objective=res.objective, gyro_axes=args.gyro, require=require, **_noise(args)
        )
        if v < best_val or best_name is None:
            best_name, best_val = name, v
    label = objective_label(res.objective, args)
    rows = [["optimized", _value(res.value), *_index_cells(res.layout, args.gyro)]]
    if best_name is not None:
        rows.append([best_name, _value(best_val), *_index_cells(presets.get(best_name, l=args.l), args.gyro)])
    if args.json:
        print_json(
            {**res.as_dict(), "out": args.output, "best_preset": best_name, "best_preset_value": best_val}
        )
    else:
        say(res.layout.title)
        written = f"; layout written to {args.output}" if args.output else " (write it with --out FILE)"
        say(f"{res.evaluations} candidates scored{written}")
        say(f"objective: {label}\n")
        headers = ["layout", "objective", "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "cond", "rank"]
        print(table(headers, rows))
        if any("-" in r[2:6] for r in rows):
            print("-: an absent group (no sensor sees it, or the gyros measure it)")
        if best_name is None:
            print("\n(no preset has the same number of sensors)")
        print()
        sensors = [
            [name, *(f"{v:.4f}" for v in p), *(f"{v:.4f}" for v in d)]
            for name, p, d in zip(res.layout.names, res.layout.positions, res.layout.directions, strict=True)
        ]
        print(table(["sensor", "x (m)", "y (m)", "z (m)", "d_x", "d_y", "d_z"], sensors))
    if args.plot:
        lays: list[Layout] = [res.layout]
        titles = [f"optimized\n{objective_text(res.objective, res.value, args)}"]
        if best_name is not None:
            lays.append(presets.get(best_name, l=args.l))
            titles.append(f"best preset: {best_name}\n{objective_text(res.objective, best_val, args)}")
        out = draw_layouts(lays, args.plot, titles=titles)
        if not args.json:
            print(f"\ndrawing written to {out}")
    return 0


def _index_cells(layout: Layout, gyro: str) -> list[str]:
    ix = indices(layout, gyro_axes=gyro)
    dops = [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop]
    return [*(fmt_dop(v) for v in dops), fmt(ix.cond, 2), str(ix.rank)]
