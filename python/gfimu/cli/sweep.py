"""``gfimu sweep``: indices over lever arms, random layouts, or mounting tolerances."""

from __future__ import annotations

import argparse
import math

import numpy as np

from gfimu.cli._common import (
    ABSENT_NOTE,
    add_layout_arguments,
    add_output_argument,
    check_output,
    count,
    fmt,
    fmt_dop,
    load_layout,
    nonnegative,
    positive,
    print_json,
    resolve_gyro,
    say,
    seed,
    table,
)
from gfimu.design import CONSTRAINTS, INDEX_NAMES, random_sweep, sweep, tolerance

_DOPS = ("wdot_dop", "sq1_dop", "sq2_dop", "f_dop")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="indices over lever arms, random layouts or mounting tolerances (process pool or Dask)",
        description="Index sweeps evaluated in the Rust core, in parallel on a process pool or a Dask cluster.",
    )
    modes = p.add_subparsers(dest="mode", required=True, metavar="MODE")
    lever = modes.add_parser(
        "lever",
        help="a preset over a range of lever arms",
        description="The indices of a preset at evenly spaced lever arms from --from to --to (the DOPs "
        "of the rotational groups scale as 1/l).",
    )
    lever.add_argument("preset", help="preset name (see `gfimu presets`)")
    lever.add_argument(
        "--from",
        dest="l_from",
        type=positive,
        default=0.01,
        metavar="M",
        help="first lever arm, m (default 0.01)",
    )
    lever.add_argument(
        "--to", dest="l_to", type=positive, default=0.2, metavar="M", help="last lever arm, m (default 0.2)"
    )
    lever.add_argument(
        "--steps", type=count, default=20, help="number of lever arms, --from and --to included (default 20)"
    )
    lever.add_argument(
        "--gyro",
        default=None,
        metavar="AXES",
        help="gyro axes, e.g. yz ('' for none; default: the preset's own)",
    )
    rnd = modes.add_parser(
        "random",
        help="random layouts on a surface",
        description="The distribution of the indices of uniformly random layouts (positions on the "
        "surface, directions on the unit sphere), generated and scored in the Rust core.",
    )
    rnd.add_argument("--n", type=count, required=True, help="free accelerometers per layout")
    rnd.add_argument("--l", type=positive, default=1.0, metavar="M", help="radius / half-side, m (default 1)")
    rnd.add_argument(
        "--constraint", default="sphere", choices=CONSTRAINTS, help="mounting surface (default sphere)"
    )
    rnd.add_argument("--count", type=count, default=100_000, help="layouts (default 100000)")
    rnd.add_argument("--no-triad", action="store_true", help="do not include the origin triad")
    rnd.add_argument("--gyro", default="", metavar="AXES", help="gyro axes, e.g. yz (default none)")
    rnd.add_argument("--seed", type=seed, default=0, help="seed (default 0)")
    tol = modes.add_parser(
        "tolerance",
        help="a layout under random mounting errors",
        description="The distribution of the indices of a layout whose sensors are mounted with random "
        "position and direction errors.",
    )
    add_layout_arguments(tol)
    tol.add_argument(
        "--position-sd", type=nonnegative, required=True, metavar="M", help="position error std per axis (m)"
    )
    tol.add_argument(
        "--direction-sd", type=nonnegative, required=True, metavar="RAD", help="tilt std per axis (rad)"
    )
    tol.add_argument("--samples", type=count, default=10_000, help="mountings to draw (default 10000)")
    tol.add_argument("--seed", type=seed, default=0, help="seed (default 0)")
    for sp in (lever, rnd, tol):
        sp.add_argument(
            "--executor",
            default="process",
            choices=("process", "serial", "dask"),
            help="where to run: a local process pool, this process, or a Dask cluster (default process)",
        )
        sp.add_argument(
            "--workers",
            type=count,
            default=None,
            help="pool size / Dask LocalCluster workers (default: the number of CPUs; 2 for Dask)",
        )
        sp.add_argument(
            "--address", default=None, help="Dask scheduler address (default: start a LocalCluster)"
        )
        sp.add_argument("--csv", default=None, metavar="FILE", help=argparse.SUPPRESS)
        add_output_argument(sp, dest="csv", help="write every row to this CSV file (default: do not write)")
        sp.add_argument("--json", action="store_true", help="print JSON")
        sp.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.csv:
        check_output(args.csv, "--out", (".csv",))
    common = {"executor": args.executor, "workers": args.workers, "address": args.address}
    names = [n for n in INDEX_NAMES if n != "rank"]
    if args.mode == "lever":
        ls = np.linspace(args.l_from, args.l_to, args.steps)
        # Jobs of at least 256 lever arms (a small sweep runs at once, in this process), at most
        # about 50 of them, so the progress bar of a large sweep advances as it goes.
        chunk = max(256, math.ceil(args.steps / 50))
        jobs = math.ceil(args.steps / chunk)
        res = sweep(
            args.preset,
            {"l": list(ls)},
            gyro_axes=args.gyro,
            chunk_size=chunk,
            progress=jobs > 1,
            **common,
        )
        if args.csv:
            res.to_csv(args.csv)
        arrays = res.as_arrays()
        if args.json:
            print_json({k: v.tolist() for k, v in arrays.items()})
            return 0
        cell = {n: fmt_dop if n in _DOPS else fmt for n in names}
        rows = [
            [fmt(float(arrays["l"][i]), 4), *(cell[n](float(arrays[n][i])) for n in names)]
            for i in range(len(res))
        ]
        print(table(["l (m)", *names], rows, align_left=0))
        if any("-" in r for r in rows):
            print(ABSENT_NOTE)
        return 0
    if args.mode == "random":
        samples = random_sweep(
            args.n,
            args.l,
            constraint=args.constraint,
            n_layouts=args.count,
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
        say(
            f"{len(samples)} random layouts ({args.n} accelerometers on the {args.constraint}, l = {args.l:g} m)"
        )
        rows = [[n, *((fmt_dop if n in _DOPS else fmt)(float(v)) for v in pct[n])] for n in names]
        print(table(["index", "p5", "p50", "p95"], rows))
        if any("-" in r for r in rows):
            print(ABSENT_NOTE)
        say("rank counts: " + ", ".join(f"{r}: {c}" for r, c in enumerate(ranks) if c))
        return 0
    lay = load_layout(args.layout, args.l)
    tol = tolerance(
        lay,
        args.position_sd,
        args.direction_sd,
        n_samples=args.samples,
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
    say(
        f"{args.layout}: {args.samples} mountings with position sd {args.position_sd:g} m, "
        f"direction sd {args.direction_sd:g} rad"
    )
    rows = []
    for r in summary:
        name = str(r["index"])
        f = fmt_dop if name in _DOPS else fmt
        absent = f(r["nominal"]) == "-"
        ratio = "-" if absent else fmt(r["p95_over_nominal"], 3)
        rows.append([name, f(r["nominal"]), f(r["p50"]), f(r["p95"]), ratio])
    print(table(["index", "nominal", "median", "p95", "p95/nominal"], rows))
    if any(r[1] == "-" for r in rows):
        print(ABSENT_NOTE)
    return 0
