"""What the ``gfimu`` commands print and write: every line within 100 columns, no file without
an output option, one output option (-o/--out/--output) and one vector syntax (1 2 3 or 1,2,3)
everywhere, dashes for absent groups, "not identifiable", divergence times."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import gfimu
from _cli_cases import BASE, expand, is_vector, options, subparsers
from gfimu.cli import build_parser, main
from gfimu.cli._common import WIDTH, table, wrap

#: The options that name an output file.
OUTPUT_DESTS = {"output", "csv", "plot"}


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_narrow(text: str, what: object) -> None:
    wide = [line for line in text.splitlines() if len(line) > WIDTH]
    assert not wide, (what, [len(line) for line in wide], wide[:3])


@pytest.fixture(scope="module")
def sim_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sim") / "spin.npz"
    lay = gfimu.presets.get("son2026_fig6")
    sim = gfimu.simulate(
        lay,
        gfimu.trajectories.spin(3.0, (1, 2, 3)),
        100.0,
        2.0,
        noise=gfimu.AccelNoise.rba500(include_bias=False),
        seed=0,
    )
    sim.to_file(path)
    return path


def _strip_outputs(argv: list[str]) -> list[str]:
    """``argv`` without its output options."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in ("-o", "--out", "--output", "--plot", "--csv"):
            skip = True
        else:
            out.append(a)
    return out


def _without_outputs(path: tuple[str, ...], argv: list[str]) -> list[str]:
    """``argv`` with any optional output removed (simulate and plot require theirs)."""
    if path in {("simulate",), ("plot", "layout"), ("plot", "errors")}:
        return argv
    return _strip_outputs(argv)


@pytest.mark.parametrize("path", sorted(BASE), ids=[" ".join(p) for p in sorted(BASE)])
def test_every_command_prints_within_100_columns_and_writes_only_what_it_is_told(
    capsys, tmp_path, monkeypatch, sim_file, path
) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    argv = [*path, *_without_outputs(path, expand(BASE[path], tmp_path, sim_file))]
    code, out, err = run(capsys, argv)
    assert code == 0, (argv, err)
    assert out.strip(), argv
    assert_narrow(out, argv)
    assert_narrow(err, argv)
    assert list(cwd.iterdir()) == [], f"`gfimu {' '.join(path)}` wrote into the current directory"
    asked = [Path(a) for a in argv if a.startswith(str(tmp_path))]
    for p in asked:
        if p != sim_file and p.suffix:
            assert p.exists(), (argv, p)
    written = sorted(p.name for p in tmp_path.iterdir() if p.name != "cwd")
    assert written == sorted(p.name for p in asked if p != sim_file), argv


def test_optimize_writes_its_layout_only_when_asked(capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, ["optimize", "--n", "3", "--budget", "300"])
    assert code == 0 and list(tmp_path.iterdir()) == [] and "--out" in out
    for flag in ("-o", "--out", "--output"):
        target = tmp_path / f"best{flag.strip('-')}.toml"
        code, out, _ = run(capsys, ["optimize", "--n", "3", "--budget", "300", flag, str(target)])
        assert code == 0 and f"written to {target}" in " ".join(out.split())
        assert gfimu.Layout.from_file(target).n == 6


@pytest.mark.parametrize(
    "argv",
    [
        ["indices", "son2026_fig6", "--kf-omega", "0", "0", "10"],
        ["indices", "padgaonkar1975", "--l", "0.05"],
        ["indices", "gr_fig10"],
        ["reproduce", "table2"],
        ["reproduce", "table4"],
        ["compare", "son2026_fig6", "--duration", "2"],
        ["compare", "tan2001", "--duration", "0.5"],
        ["compare", "gr_fig10", "--duration", "0.5", "--trajectory", "coning"],
        ["sweep", "lever", "padgaonkar1975", "--steps", "3", "--executor", "serial"],
        [
            "sweep",
            "tolerance",
            "padgaonkar1975",
            "--position-sd",
            "1e-3",
            "--direction-sd",
            "1e-2",
            "--samples",
            "30",
            "--executor",
            "serial",
        ],
        ["optimize", "--n", "6", "--budget", "300", "--objective", "wdot_dop=1,f_dop=0.5"],
        *[["analyze", name] for name in gfimu.presets.names()],
        *[["indices", name] for name in gfimu.presets.names()],
    ],
    ids=lambda a: " ".join(a),
)
def test_more_outputs_fit_in_100_columns(capsys, argv) -> None:
    code, out, err = run(capsys, argv)
    assert code == 0, err
    assert_narrow(out, argv)


@pytest.mark.parametrize("method", ["ls", "algebraic", "differential"])
def test_estimate_fits_in_100_columns(capsys, sim_file, method) -> None:
    code, out, _ = run(capsys, ["estimate", str(sim_file), "--method", method])
    assert code == 0
    assert_narrow(out, method)


def test_help_of_every_command_fits_in_100_columns(capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "250")  # a wide terminal: help is still capped
    for path, _ in [((), None), *subparsers()]:
        with pytest.raises(SystemExit) as stop:
            main([*path, "--help"])
        assert stop.value.code == 0
        out = capsys.readouterr().out
        assert "usage: gfimu" in out
        assert_narrow(out, path)


def test_sweep_lever_help_describes_every_option(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["sweep", "lever", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "evenly spaced lever arms" in out
    for flag, default in [
        ("--from", "0.01"),
        ("--to", "0.2"),
        ("--steps", "20"),
        ("--gyro", "preset's own"),
        ("--executor", "process"),
        ("--workers", "number of CPUs"),
    ]:
        assert re.search(re.escape(flag) + r"\b.*?default[: ]+[^)]*" + re.escape(default), out), flag


def test_every_option_has_help(capsys) -> None:
    for path, parser in subparsers():
        for action in options(parser):
            assert action.help, (path, action.option_strings)


def test_sweep_lever_progress_bar_advances(capsys, monkeypatch) -> None:
    bars = []

    class Bar:
        def __init__(self, total: int) -> None:
            self.total, self.n, self.closed = total, 0, False
            bars.append(self)

        def update(self, k: int) -> None:
            self.n += k

        def close(self) -> None:
            self.closed = True

    monkeypatch.setattr("gfimu._executors._progress", lambda total, desc, on: Bar(total) if on else None)
    # Score the grid points by a stand-in: what is tested is how the sweep is cut into jobs.
    monkeypatch.setattr(
        "gfimu.design.sweeps._sweep_job", lambda job: [(12, [1.0] * 6 + [12.0]) for _ in job[1]]
    )
    argv = ["sweep", "lever", "edwan2011", "--executor", "serial", "--steps"]
    code, _, _ = run(capsys, [*argv, "20000"])
    assert code == 0 and len(bars) == 1
    assert 40 <= bars[0].total <= 50 and bars[0].n == bars[0].total and bars[0].closed  # one per job
    bars.clear()
    code, _, _ = run(capsys, [*argv, "1000"])
    assert code == 0 and bars[0].total == 4 and bars[0].n == 4
    bars.clear()
    code, _, _ = run(capsys, [*argv, "20"])  # a small sweep runs at once: no bar to watch
    assert code == 0 and bars == []


# -- output option aliases and vectors -------------------------------------------------------------


def _parse(argv: list[str]):
    return build_parser().parse_args(argv)


def test_every_command_that_writes_accepts_o_out_and_output(tmp_path) -> None:
    writers = 0
    for path, parser in subparsers():
        outs = [a for a in options(parser) if a.dest in OUTPUT_DESTS and a.dest != "plot"]
        if not outs:
            continue
        writers += 1
        (action,) = outs
        assert {"-o", "--out", "--output"} <= set(action.option_strings), path
        base = _strip_outputs(expand(BASE[path], tmp_path, tmp_path / "s.npz"))
        values = {
            getattr(_parse([*path, *base, flag, "f.x"]), action.dest) for flag in ("-o", "--out", "--output")
        }
        assert values == {"f.x"}, path
    assert writers == 8  # simulate, estimate, optimize, plot layout/errors, sweep lever/random/tolerance


VECTOR_COMMANDS = {
    "--kf-omega": ["indices", "tan2001"],
    "--omega": ["optimize", "--n", "3"],
    "--prior": ["estimate", "x.npz"],
    "--omega0": ["estimate", "x.npz"],
}


def test_every_vector_option_is_listed() -> None:
    flags = {a.option_strings[-1] for _, p in subparsers() for a in options(p) if is_vector(a)}
    assert flags == set(VECTOR_COMMANDS)


@pytest.mark.parametrize("flag", sorted(VECTOR_COMMANDS))
@pytest.mark.parametrize(
    ("given", "want"),
    [
        (["1", "2", "3"], (1.0, 2.0, 3.0)),
        (["1,2,3"], (1.0, 2.0, 3.0)),
        (["1, 2, 3"], (1.0, 2.0, 3.0)),
        (["1 2 3"], (1.0, 2.0, 3.0)),
        (["=1,2,3"], (1.0, 2.0, 3.0)),
        (["-1,2e-3,3"], (-1.0, 2e-3, 3.0)),
        (["-1e-3", "-2", "-.5"], (-1e-3, -2.0, -0.5)),
        (["=-1,-2,-3"], (-1.0, -2.0, -3.0)),
    ],
)
def test_vectors_as_spaces_or_commas(flag, given, want) -> None:
    base = VECTOR_COMMANDS[flag]
    argv = [*base, flag + given[0], *given[1:]] if given[0].startswith("=") else [*base, flag, *given]
    dest = flag.lstrip("-").replace("-", "_")
    assert getattr(_parse(argv), dest) == want
    # ... and in front of the positional arguments too.
    head, rest = base[0], base[1:]
    if given[0].startswith("="):
        return
    assert getattr(_parse([head, flag, *given, *rest]), dest) == want


def test_trajectory_settings_take_both_vector_forms(tmp_path) -> None:
    from gfimu.cli._simargs import trajectory_from_args

    def traj(*sets: str):
        return trajectory_from_args(
            _parse(["simulate", "tan2001", "-o", "x.npz", "--trajectory", "spin", *sets])
        )

    a = traj("--set", "axis=1,2,3", "--set", "rate=4")
    b = traj("--set", "axis=1 2 3", "--set", "rate=4")
    assert a == b and a.axis == (1.0, 2.0, 3.0)


def test_the_gyro_arw_option_names_its_unit_everywhere(capsys) -> None:
    for path, parser in subparsers():
        flags = [s for a in parser._actions for s in a.option_strings if "arw" in s]
        if not flags:
            continue
        assert "--gyro-arw-deg-sqrt-h" in flags, path
    args = _parse(["compare", "gr_fig10", "--gyro-arw", "0.2"])  # the old name still works ...
    assert args.gyro_arw_deg_sqrt_h == 0.2
    assert "deprecated" in capsys.readouterr().err  # ... and says so
    assert (
        _parse(["simulate", "gr_fig10", "-o", "x.npz", "--gyro-arw-deg-sqrt-h", "0.3"]).gyro_arw_deg_sqrt_h
        == 0.3
    )


def test_simulate_gyro_arw_in_deg_per_sqrt_hour(capsys, tmp_path) -> None:
    out = tmp_path / "g.npz"
    argv = [
        "simulate",
        "gr_fig10",
        "--duration",
        "2",
        "--fs",
        "400",
        "--noise",
        "none",
        "--gyro-arw-deg-sqrt-h",
        "6",
    ]
    assert main([*argv, "-o", str(out)]) == 0
    sim = gfimu.Simulation.from_file(out)
    want = 6.0 * np.pi / 180.0 / 60.0 * np.sqrt(400.0)  # deg/sqrt(h) -> rad/s per sample
    noise = sim.gyro[:, 1:] - sim.omega[:, 1:]
    assert np.std(noise) == pytest.approx(want, rel=0.05)


# -- what the tables say ---------------------------------------------------------------------------


def test_an_absent_group_is_a_dash_not_a_dop_of_0(capsys) -> None:
    code, out, _ = run(capsys, ["indices", "padgaonkar1975"])
    row = next(line for line in out.splitlines() if line.startswith("extended (H)"))
    assert row.split()[2:7] == ["1.7321", "1.7321", "-", "1.7321", "3.23"]
    assert "0.0000" not in row and "absent group" in out
    code, out, _ = run(capsys, ["reproduce", "table2"])
    assert code == 0 and "0 / -" in out and "0 / 0.0000" not in out
    _, out, _ = run(capsys, ["sweep", "lever", "tan2001", "--steps", "2", "--executor", "serial"])
    assert all(line.split()[3] == "-" for line in out.splitlines()[2:4])


def test_estimate_marks_what_the_layout_cannot_determine(capsys, sim_file) -> None:
    # Fig. 6 has rank 9 of 12: least squares does not determine wdot and the cross products.
    code, out, _ = run(capsys, ["estimate", str(sim_file)])
    assert code == 0
    rows = {
        line.split()[0]: line
        for line in out.splitlines()
        if line.split() and line.split()[0] in gfimu.VARIABLES
    }
    ix = gfimu.indices(gfimu.presets.get("son2026_fig6"))
    for v, ok in zip(ix.variables, ix.identifiable, strict=True):
        assert rows[v].endswith("not identifiable") != bool(ok), rows[v]
    assert sum(r.endswith("not identifiable") for r in rows.values()) == 6


def test_compare_says_when_an_estimator_diverged(capsys, tmp_path) -> None:
    import json

    code, out, _ = run(capsys, ["compare", "son2026_fig6", "--duration", "3"])
    m = re.search(r"differential only: diverged after ([0-9.]+) s", out)
    assert code == 0 and m and "inf" not in out
    code, out, _ = run(capsys, ["compare", "son2026_fig6", "--duration", "3", "--json"])
    est = json.loads(out)["estimators"]
    assert est["differential only"]["diverged_after_s"] == pytest.approx(float(m.group(1)), rel=0.01)
    assert est["EKF"]["diverged_after_s"] is None


def test_table_wraps_a_long_last_column_and_wrap_keeps_lines() -> None:
    text = table(["a", "text"], [["x", "word " * 40]], align_left=2)
    assert_narrow(text, "table")
    assert len(text.splitlines()) > 3
    assert wrap("short\n" + "long " * 40).splitlines()[0] == "short"
    assert_narrow(wrap("long " * 40), "wrap")
