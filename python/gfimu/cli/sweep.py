"""``gfimu sweep``: indices over lever arms, random layouts, or mounting tolerances."""

from __future__ import annotations

import argparse

import numpy as np

from gfimu.cli._common import add_layout_arguments, fmt, load_layout, print_json, resolve_gyro, table
from gfimu.design import CONSTRAINTS, INDEX_NAMES, random_sweep, sweep, tolerance


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="indices over lever arms, random layouts or mounting tolerances (process pool or Dask)",
        description="Index sweeps evaluated in the Rust core, in parallel on a process pool or a Dask cluster.",
    )
    modes = p.add_subparsers(dest="mode", required=True, metavar="MODE")
    lever = modes.add_parser("lever", help="a preset over a range of lever arms")
    lever.add_argument("preset", help="preset name")
    lever.add_argument("--from", dest="l_from", type=float, default=0.01, metavar="M")
    lever.add_argument("--to", dest="l_to", type=float, default=0.2, metavar="M")
    lever.add_argument("--steps", type=int, default=20)
    lever.add_argument("--gyro", default=None, metavar="AXES")
    rnd = modes.add_parser("random", help="random layouts on a surface")
    rnd.add_argument("--n", type=int, required=True, help="free accelerometers per layout")
    rnd.add_argument("--l", type=float, default=1.0, metavar="M")
    rnd.add_argument("--constraint", default="sphere", choices=CONSTRAINTS)
    rnd.add_argument("--count", type=int, default=100_000, help="layouts (default 100000)")
    rnd.add_argument("--no-triad", action="store_true")
    rnd.add_argument("--gyro", default="", metavar="AXES")
    rnd.add_argument("--seed", type=int, default=0)
    tol = modes.add_parser("tolerance", help="a layout under random mounting errors")
    add_layout_arguments(tol)
    tol.add_argument(
        "--position-sd", type=float, required=True, metavar="M", help="position error std per axis (m)"
    )
    tol.add_argument(
        "--direction-sd", type=float, required=True, metavar="RAD", help="tilt std per axis (rad)"
    )
    tol.add_argument("--samples", type=int, default=10_000)
    tol.add_argument("--seed", type=int, default=0)
    for sp in (lever, rnd, tol):
        sp.add_argument("--executor", default="process", choices=("process", "serial", "dask"))
        sp.add_argument("--workers", type=int, default=None)
        sp.add_argument("--address", default=None, help="Dask scheduler address")
        sp.add_argument("--csv", default=None, metavar="FILE", help="write every row to a CSV file")
        sp.add_argument("--json", action="store_true", help="print JSON")
        sp.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    common = {"executor": args.executor, "workers": args.workers, "address": args.address}
    names = [n for n in INDEX_NAMES if n != "rank"]
    if args.mode == "lever":
        ls = np.linspace(args.l_from, args.l_to, args.steps)
        res = sweep(args.preset, {"l": list(ls)}, gyro_axes=args.gyro, **common)
        if args.csv:
            res.to_csv(args.csv)
        arrays = res.as_arrays()
        if args.json:
            print_json({k: v.tolist() for k, v in arrays.items()})
            return 0
        rows = [
            [fmt(float(arrays["l"][i]), 4), *(fmt(float(arrays[n][i])) for n in names)]
            for i in range(len(res))
        ]
        print(table(["l (m)", *names], rows, align_left=0))
        return 0
    if args.mode == "random":
        samples = random_sweep(
            args.n,
            args.l,
            args.constraint,
            args.count,
            include_origin_triad=not args.no_triad,
            gyro_axes=args.gyro,
            seed=args.seed,
            **common,
        )
        if args.csv:
            samples.to_csv(args.csv)
        pct = samples.percentiles([5, 50, 95])
        ranks = np.bincount(samples.rank.astype(int))
        if args.json:
            print_json(
                {"percentiles": {k: v.tolist() for k, v in pct.items()}, "rank_counts": ranks.tolist()}
            )
            return 0
        print(
            f"{len(samples)} random layouts ({args.n} accelerometers on the {args.constraint}, l = {args.l} m)"
        )
        rows = [[n, *(fmt(float(v)) for v in pct[n])] for n in names]
        print(table(["index", "p5", "p50", "p95"], rows))
        print("rank counts: " + ", ".join(f"{r}: {c}" for r, c in enumerate(ranks) if c))
        return 0
    lay = load_layout(args.layout, args.l)
    tol = tolerance(
        lay,
        args.position_sd,
        args.direction_sd,
        args.samples,
        gyro_axes=resolve_gyro(args.gyro, lay),
        seed=args.seed,
        **common,
    )
    if args.csv:
        tol.to_csv(args.csv)
    summary = tol.summary()
    if args.json:
        print_json({"nominal": tol.nominal, "summary": summary})
        return 0
    print(
        f"{args.layout}: {args.samples} mountings with position sd {args.position_sd} m, "
        f"direction sd {args.direction_sd} rad"
    )
    rows = [
        [r["index"], fmt(r["nominal"]), fmt(r["p50"]), fmt(r["p95"]), fmt(r["p95_over_nominal"], 3)]
        for r in summary
    ]
    print(table(["index", "nominal", "median", "p95", "p95/nominal"], rows))
    return 0
