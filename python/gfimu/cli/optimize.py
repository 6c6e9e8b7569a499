"""``gfimu optimize``: search a layout, write it, compare it with the best preset of its size."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from gfimu import presets
from gfimu.cli._common import fmt, print_json, table
from gfimu.design import CONSTRAINTS, OBJECTIVES, REQUIREMENTS, draw_layouts, objective_value, optimize
from gfimu.indices import indices


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimize",
        help="optimise accelerometer positions and directions for an index",
        description="Multi-start random search + local refinement of a layout (scored in the Rust core). "
        "Writes the layout file, prints it beside the best preset with the same sensor count, and draws both.",
    )
    p.add_argument("--n", type=int, required=True, help="free accelerometers to place")
    p.add_argument("--l", type=float, default=1.0, metavar="M", help="radius / half-side in m (default 1)")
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
    p.add_argument("--gyro", default="", metavar="AXES", help="gyro axes, e.g. yz")
    p.add_argument(
        "--omega",
        type=float,
        nargs=3,
        default=None,
        metavar=("WX", "WY", "WZ"),
        help="nominal rate of the crb and kf objectives, rad/s (default 10 rad/s about (1,1,1))",
    )
    p.add_argument(
        "--accel-sigma",
        type=float,
        default=1.0,
        metavar="M_S2",
        help="accelerometer noise of crb/kf (default 1)",
    )
    p.add_argument("--fs", type=float, default=1000.0, metavar="HZ", help="sample rate of kf (default 1000)")
    p.add_argument("--no-triad", action="store_true", help="do not include the origin triad")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budget", type=int, default=100_000, help="candidate layouts to score (default 100000)")
    p.add_argument("--out", default="optimized.toml", help="layout file to write (.toml or .json)")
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


def _noise(args: argparse.Namespace) -> dict[str, Any]:
    return {"nominal_omega": args.omega, "accel_sigma": args.accel_sigma, "fs": args.fs}


def run(args: argparse.Namespace) -> int:
    require = _require(args.require)
    res = optimize(
        args.n,
        args.l,
        args.objective,
        args.constraint,
        gyro_axes=args.gyro,
        include_origin_triad=not args.no_triad,
        require=require,
        seed=args.seed,
        budget=args.budget,
        **_noise(args),
    )
    res.layout.to_file(Path(args.out))
    # The best preset with the same sensor count on the same objective (feasible ones first).
    best_name, best_val = None, math.inf
    for name in presets.names():
        lay = presets.get(name, l=args.l)
        if lay.n != res.layout.n:
            continue
        v = objective_value(lay, res.objective, gyro_axes=args.gyro, require=require, **_noise(args))
        if v < best_val or best_name is None:
            best_name, best_val = name, v
    rows = [["optimized", _value(res.value), *_index_cells(res.layout, args.gyro)]]
    if best_name is not None:
        rows.append([best_name, _value(best_val), *_index_cells(presets.get(best_name, l=args.l), args.gyro)])
    if args.json:
        print_json(
            {**res.as_dict(), "out": args.out, "best_preset": best_name, "best_preset_value": best_val}
        )
    else:
        print(res.layout.title)
        print(f"{res.evaluations} candidates scored; layout written to {args.out}\n")
        print(table(["layout", "objective", "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "cond", "rank"], rows))
        if best_name is None:
            print("\n(no preset has the same number of sensors)")
        print("\nsensor  position (m)                      direction")
        for name, p, d in zip(res.layout.names, res.layout.positions, res.layout.directions, strict=True):
            print(f"{name:6}  {fmt(p[0])} {fmt(p[1])} {fmt(p[2])}   {fmt(d[0])} {fmt(d[1])} {fmt(d[2])}")
    if args.plot:
        lays = [res.layout] + ([presets.get(best_name, l=args.l)] if best_name else [])
        titles = [f"optimized ({_value(res.value)})"] + (
            [f"{best_name} ({_value(best_val)})"] if best_name else []
        )
        out = draw_layouts(lays, args.plot, titles=titles)
        if not args.json:
            print(f"\ndrawing written to {out}")
    return 0


def _index_cells(layout, gyro: str) -> list[str]:
    ix = indices(layout, gyro)
    return [fmt(ix.wdot_dop), fmt(ix.sq1_dop), fmt(ix.sq2_dop), fmt(ix.f_dop), fmt(ix.cond, 2), str(ix.rank)]
