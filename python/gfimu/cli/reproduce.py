"""``gfimu reproduce``: the paper's tables next to gfimu's numbers, and the rate of the real
MIMU4444 recordings against their gyros."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gfimu import paper, presets
from gfimu._core import GfimuError
from gfimu.cli._common import UsageError, check_picture, fmt, fmt_dop, say, table, wrap
from gfimu.cli.table4 import table4
from gfimu.indices import hanson_indices, indices

if TYPE_CHECKING:
    from gfimu.realdata import Evaluation


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="print one of the paper's tables beside gfimu's result",
        description=(
            "Reproduce a table of Son, Han & Hwang (2026); exit status 1 if an entry differs. "
            "`mimu4444 [DIR]` scores the rate estimators on the MIMU4444 recordings "
            "(exp_*.bin in DIR; default $GFIMU_MIMU4444_DIR, else the recording in the "
            "repository's data/mimu4444) against their gyros."
        ),
    )
    p.add_argument("table", choices=[*sorted(TABLES), "mimu4444"], help="which table")
    p.add_argument("dir", nargs="?", default=None, metavar="DIR", help="mimu4444: folder of exp_*.bin")
    p.add_argument(
        "--plot",
        default=None,
        metavar="IMAGE",
        help="mimu4444: draw w(t) against the gyros over a window with a saturated stretch",
    )
    p.add_argument(
        "--plot-timing",
        default=None,
        metavar="IMAGE",
        help="mimu4444: draw each chip's fitted sample age (sawtooth) and the phases' drift",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.table == "mimu4444":
        return mimu4444(args.dir, args.plot, args.plot_timing)
    if args.dir is not None or args.plot is not None or args.plot_timing is not None:
        raise UsageError(
            f"reproduce {args.table} takes no DIR, --plot or --plot-timing (see `gfimu reproduce --help`)"
        )
    return TABLES[args.table]()


def _recordings(folder: str | None) -> list[Path]:
    """The exp_*.bin files of ``folder`` (or of the default folder), exp_1 first."""
    from gfimu.realdata import data_dir

    if folder is None:
        env = os.environ.get("GFIMU_MIMU4444_DIR")
        found = Path(env) if env else data_dir()
        if found is None:
            raise GfimuError(
                "reproduce mimu4444: no recordings found; give DIR, the folder of the MIMU4444 "
                "exp_*.bin files (https://github.com/hcarlsso/MIMU4444-datasets), or set "
                "GFIMU_MIMU4444_DIR"
            )
        folder_path = found
    else:
        folder_path = Path(folder)
    if not folder_path.is_dir():
        raise GfimuError(f"reproduce mimu4444: DIR {str(folder_path)!r} is not a folder")
    paths = sorted(folder_path.glob("exp_*.bin"), key=lambda p: (len(p.stem), p.stem))
    if not paths:
        raise GfimuError(f"reproduce mimu4444: no exp_*.bin in {str(folder_path)!r}")
    return paths


def mimu4444(folder: str | None, plot: str | None, plot_timing: str | None = None) -> int:
    """The rate estimators on the MIMU4444 recordings against their gyros."""
    from gfimu.realdata import calibration_summary, evaluate_mimu4444

    paths = _recordings(folder)
    picture = check_picture(plot, "--plot") if plot else None
    timing_picture = check_picture(plot_timing, "--plot-timing") if plot_timing else None
    say(
        f"MIMU4444 board (8 MPU-9150 IMUs: 24 accelerometer and 24 gyro channels, 62.5 Hz), "
        f"{len(paths)} recording{'s' if len(paths) > 1 else ''} in {paths[0].parent}"
    )
    if len(paths) > 1:
        say(
            f"Calibrated on {paths[0].stem} (static phase, then the dynamic phase with its gyros). Each "
            "other recording is seen with its dynamic-phase gyros hidden: its static phase re-estimates "
            "the biases, the rest comes from that calibration."
        )
    else:
        say(
            f"One recording: calibrated and scored on {paths[0].stem} itself (in sample; give DIR with "
            "the six recordings for the out-of-sample scores)."
        )
    ev = evaluate_mimu4444(paths, keep=picture is not None)
    scores = ev.scores
    cals = [(f"the board, on {ev.calibrated_on}", ev.calibration)]
    if len(paths) > 1:
        cals += [(f"{sc.name}, with the board's as the prior", sc.calibration) for sc in scores]
    for title, cal in cals:
        print(f"\ncalibration of {title}:")
        for line in calibration_summary(cal):
            say("  " + line, indent="  ")
    print()
    print(results_text(ev))
    if timing_picture is not None:
        from gfimu.io import read_mimu4444
        from gfimu.plots import plot_clock_ages

        fit = ev.calibration.clocks
        if fit is None:
            raise GfimuError(f"--plot-timing: the calibration on {ev.calibrated_on} found no chip clocks")
        rec = read_mimu4444(paths[0])
        plot_clock_ages(
            fit,
            rec.t,
            title=f"{ev.calibrated_on}: each chip's sample age from its gyros (1 ms sawtooth) and the drift",
            path=timing_picture,
        )
    if picture is not None:
        from gfimu.io.mimu4444 import GYRO_RANGE
        from gfimu.plots import plot_rates
        from gfimu.realdata import saturated_window

        sc = scores[0]
        fs = 1.0 / float(np.median(np.diff(sc.t)))
        window = saturated_window(sc.scored | sc.saturated, sc.saturated, fs)
        plot_rates(
            sc.t - sc.t[0],
            sc.reference,
            {
                "accelerometers only, smoother": sc.estimates["smoother"].omega,
                "accelerometers only, tracker": sc.estimates["tracker"].omega,
                f"fused, gyros clipped at {ev.clip:g} rad/s, tracker": sc.estimates["fused_tracker"].omega,
            },
            shade=sc.saturated,
            window=window,
            title=f"{sc.name}: angular rate against the gyros (shaded: a gyro saturated at {GYRO_RANGE:.1f} rad/s)",
            path=picture,
        )
        print(f"\nfigure: {picture}")
    return 0


def table2() -> int:
    """Table 2 (DOPs and condition numbers of the Fig. 11 layouts, l = 1 m) with Hanson's indices."""
    say("Table 2 of Son, Han & Hwang (2026): DOP and condition number of the Fig. 11 layouts (l = 1 m)")
    print("Each cell: published / gfimu.\n")
    headers = ["layout", "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "cond"]
    rows, hanson_rows, bad = [], [], []
    absent = False
    for name in presets.FIG11:
        ix = indices(presets.get(name, l=1.0))
        hx = hanson_indices(presets.get(name, l=1.0))
        ours = [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop, ix.cond]
        cells = []
        for col, printed, value in zip(headers[1:], paper.TABLE2[name], ours, strict=True):
            places = paper.decimals(printed)
            digits = 4 if places is None or printed == "0" else max(places, 2 if col == "cond" else 4)
            shown = fmt(value, digits) if col == "cond" else fmt_dop(value, digits)
            absent |= shown == "-"
            mark = "" if paper.matches(printed, value) else " !"
            if mark:
                bad.append(f"Fig. 11{paper.FIG11_PANEL[name]} {col}: paper {printed}, gfimu {shown}")
            cells.append(f"{printed} / {shown}{mark}")
        label = f"11{paper.FIG11_PANEL[name]} {name}"
        rows.append([label, *cells])
        hanson_rows.append(
            [label, str(ix.rank), fmt_dop(hx.wdot_dop), fmt_dop(hx.f_dop), fmt(hx.cond, 2), str(hx.rank)]
        )
    print(table(headers, rows))
    if absent:
        say(
            "-: no sensor sees the group (its columns of H are zero, so least squares does not estimate "
            "it), which the paper prints as 0.",
            indent="    ",
        )
    print("\nRank of H, and Hanson's indices (on J only, which ignore the quadratic terms):\n")
    print(table(["layout", "rank H", "Hanson wdot_dop", "f_dop", "cond", "rank J"], hanson_rows))
    a, b = (hanson_indices(presets.get(n)) for n in ("tan2001", "vaknin2016"))
    print()
    say(
        "Section 5: Hanson's index rates Figs. 11a and 11b alike "
        f"(wdot {fmt(a.wdot_dop)} vs {fmt(b.wdot_dop)}, cond {fmt(a.cond, 2)} vs {fmt(b.cond, 2)}), "
        "while the extended index shows that 11b's H has rank 6, not 9 (cond inf): its angular "
        "accelerations cannot be separated from the cross products."
    )
    if bad:
        print("\nMISMATCH:\n  " + "\n  ".join(bad))
        return 1
    print(f"\nAll {5 * len(presets.FIG11)} published entries reproduced to the printed digits.")
    return 0


#: Reproducible tables by name.
TABLES: dict[str, Callable[[], int]] = {"table2": table2, "table4": table4}


def results_text(ev: Evaluation) -> str:
    """The scores of :func:`gfimu.realdata.evaluate_mimu4444` and the error budget, as printed."""
    from gfimu.realdata import MIN_RATE

    scores = ev.scores
    out = [
        wrap(
            "Relative RMS error |e|/|w| against the reference (the mean of the 8 gyros less their "
            f"static bias), over the dynamic samples where no gyro saturated and |w| > {MIN_RATE:g} rad/s. "
            f"Accelerometers only: gyros never read. Fused: gyros clipped at +-{ev.clip:g} rad/s, scored where a "
            "gyro clipped and on the other samples; gyros: the calibrated gyros themselves on those other "
            "samples. n: samples scored. CRB: the same ratio for an efficient snapshot "
            "estimator, with the accelerometers' noise in motion."
        ),
        "",
    ]
    heads = ["recording", "n", "ml", "tracker", "smoother", "trk clip", "smth clip", "trk other"]
    heads += ["smth other", "gyros", "CRB"]
    rows = []
    for sc in scores:
        rows.append(
            [
                sc.name,
                str(sc.n_scored),
                *(fmt(sc.accel_only[m], 3) for m in ("ml", "tracker", "smoother")),
                fmt(sc.fused_clipped["tracker"], 3),
                fmt(sc.fused_clipped["smoother"], 3),
                fmt(sc.fused_other["tracker"], 3),
                fmt(sc.fused_other["smoother"], 3),
                fmt(sc.gyros_other, 3),
                fmt(sc.crb, 3),
            ]
        )
    out += [
        table(heads, rows),
        "",
        wrap(
            "The same errors against the calibrated gyros (gains, directions, and the ~1.5 ms by "
            "which they lead the accelerometers), which the raw reference lacks:"
        ),
        "",
    ]
    rows = [
        [
            sc.name,
            *(fmt(sc.aligned[m], 3) for m in ("ml", "tracker", "smoother")),
            fmt(sc.aligned["fused_tracker_other"], 3),
            fmt(sc.aligned["fused_smoother_other"], 3),
        ]
        for sc in scores
    ]
    out.append(table(["recording", "ml", "tracker", "smoother", "trk other", "smth other"], rows))
    out += [
        "",
        wrap(
            "The chips' sample ages (tracked from the accelerometers) and the image of the rate (w, "
            "-w, the board's mirror (wx, wy, -wz) and its negative), accelerometers only, smoother: "
            "both used (the default, as above), without the ages, with the image carried from the "
            "start, with each chip given another chip's ages (a control), the image picked nearest "
            "the reference on every sample (an oracle: it reads the reference), and the choices "
            "shifted by half the record (a control); undecided: the share of samples whose image "
            "has a posterior below 0.9."
        ),
        "",
    ]
    rows = [
        [
            sc.name,
            *(
                fmt(sc.images[m], 3)
                for m in ("chosen", "no_ages", "carried", "wrong_ages", "oracle", "shifted")
            ),
            f"{100 * sc.images['undecided']:.1f} %",
        ]
        for sc in scores
    ]
    heads = ["recording", "default", "no ages", "carried", "wrong ages", "oracle", "shifted", "undecided"]
    out.append(table(heads, rows))
    bud = ev.budget
    ps = bud.pair_sd
    out += ["", f"Error budget, on {ev.calibrated_on} with the board's calibration:"]
    for line in (
        f"accelerometers: {bud.pairs} pairs of co-located channels (one direction, < 3 mm apart) "
        f"disagree by {ps['rest']:.3f} m/s^2 (sd per channel) at rest, and in motion by "
        f"{ps['<10']:.2f} (|w| < 10 rad/s), {ps['10-30']:.2f} (10-30) and {ps['>=30']:.2f} (>= 30): "
        "the sensors' own errors in motion, left after the calibration of positions, gains, "
        "directions and the gyro delay; the CRB column is the bound at that noise",
        f"reference: the calibrated gyro triads disagree by {bud.gyro_spread['rest']:.4f} rad/s RMS "
        f"at rest and {bud.gyro_spread['motion']:.3f} in motion; gyro gains are "
        f"{bud.gyro_gain_percent[0]:+.2f} to {bud.gyro_gain_percent[1]:+.2f} % off and the gyros lead "
        f"by {bud.gyro_lead_ms:.2f} ms, so the raw reference is {bud.raw_vs_calibrated:.3f} (relative "
        f"RMS) from the calibrated, time-aligned one",
        f"bandwidth: {100 * bud.above_20_hz:.1f} % of the reference's signal in motion lies above 20 Hz "
        "(the Nyquist frequency is 31 Hz), where the quadratic centripetal terms alias",
    ):
        out.append(wrap("  " + line, indent="  "))
    fo = bud.folded
    if fo is not None:
        line = (
            f"folded content: assuming the motion's spectrum continues past the Nyquist frequency as its "
            f"roll-off over {fo.rolloff.band[0]:g}-{fo.rolloff.band[1]:g} Hz (f^-{fo.rolloff.exponent:.1f}) "
            f"up to {fo.f_max:g} Hz, {100 * fo.above_nyquist:.1f} % of the rate's signal lies above 31 Hz; "
            f"the layout simulated with that motion and the chips' ages, the ml estimate's error is "
            f"{fo.error_with:.3f} with that content and {fo.error_without:.3f} without: the folded "
            f"content would explain {fo.folded:.3f} (relative RMS)"
        )
        measured = max((sc.accel_only["ml"] for sc in scores), default=float("nan"))
        if fo.folded > measured:
            line += (
                f", more than the whole measured ml error (at most {measured:.3f}): the content above "
                "31 Hz falls off faster than that, and the line bounds the assumption, not the board"
            )
        out.append(wrap("  " + line, indent="  "))
    return "\n".join(out)
