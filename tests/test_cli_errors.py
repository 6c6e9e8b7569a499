"""Fuzzing every ``gfimu`` sub-command with bad input: malformed files, missing directories, bad
numbers. Whatever goes wrong, the command exits with 1 or 2 and prints one line,
``gfimu: error: ...``, and no traceback."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

import gfimu
from _cli_cases import BASE, expand, is_vector, options, subparsers
from _signals import default_sigint
from gfimu.cli import main
from gfimu.cli._common import count, nonnegative, positive, real, seed

#: Values each option type must refuse.
BAD_VALUES = {
    real: ["nan", "inf", "-inf", "1e400", "abc", ""],
    positive: ["nan", "inf", "-inf", "1e400", "abc", "", "0", "-5", "-1e-3"],
    nonnegative: ["nan", "inf", "1e400", "abc", "-5", "-1e-3"],
    count: ["nan", "inf", "abc", "0", "-1", "2.5", str(2**63), "1e400"],
    seed: ["nan", "abc", "-1", "2.5", str(2**64), str(2**70)],
}
BAD_VECTORS = [
    ["nan", "0", "0"],
    ["1", "inf", "0"],
    ["1,2"],
    ["1", "2"],
    ["a,b,c"],
    ["1,2,3,4"],
    ["1e400,0,0"],
]


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_clean_error(
    code: int, out: str, err: str, argv: list[str], codes: tuple[int, ...] = (1, 2)
) -> None:
    assert code in codes, (argv, code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gfimu: error: "), (argv, err)
    assert "Traceback" not in err + out, argv


@pytest.fixture(scope="module")
def sim_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sim") / "s.npz"
    lay = gfimu.presets.get("tan2001")
    gfimu.simulate(lay, gfimu.trajectories.stationary(), 100.0, 0.5, noise=None, seed=0).to_file(path)
    return path


def test_every_sub_command_has_a_base_case_and_checked_option_types() -> None:
    known = {real, positive, nonnegative, count, seed}
    for path, parser in subparsers():
        assert path in BASE, f"no test invocation for `gfimu {' '.join(path)}`"
        for action in options(parser):
            # Numbers go through a checked type (or a vector action): no plain float/int, which
            # would let nan, inf or a negative count through.
            assert action.type not in (float, int), (path, action.dest)
            if action.type is not None:
                assert action.type in known, (path, action.dest, action.type)


def _numeric_cases() -> list[tuple[tuple[str, ...], str, list[str]]]:
    cases = []
    for path, parser in subparsers():
        for action in options(parser):
            flag = action.option_strings[-1]
            if is_vector(action):
                cases += [(path, flag, bad) for bad in BAD_VECTORS]
            elif action.type in BAD_VALUES:
                cases += [(path, flag, [bad]) for bad in BAD_VALUES[action.type]]
    return cases


NUMERIC_CASES = _numeric_cases()


@pytest.mark.parametrize(
    ("path", "flag", "bad"),
    NUMERIC_CASES,
    ids=[f"{' '.join(p)} {f} {' '.join(b)}" for p, f, b in NUMERIC_CASES],
)
def test_bad_numbers_are_refused_on_one_line(capsys, tmp_path, sim_file, path, flag, bad) -> None:
    given = [f"{flag}="] if bad == [""] else [flag, *bad]
    argv = [*path, *expand(BASE[path], tmp_path, sim_file), *given]
    code, out, err = run(capsys, argv)
    assert_clean_error(code, out, err, argv, codes=(2,))
    assert list(tmp_path.iterdir()) == [], "a refused command wrote a file"


def test_the_numeric_fuzz_covers_every_sub_command_with_numbers() -> None:
    covered = {p for p, _, _ in NUMERIC_CASES}
    assert covered >= set(BASE) - {("presets",), ("reproduce",), ("analyze",)}
    assert len(NUMERIC_CASES) > 300


# -- malformed files ------------------------------------------------------------------------------

_SENSOR = '{"name": "a", "position": [0, 0, 0], "direction": [1, 0, 0]}'


def _layout_json(sensors: str) -> str:
    return f'{{"format": "gfimu-layout", "version": 1, "sensors": {sensors}}}'


BAD_LAYOUTS: dict[str, bytes] = {
    "latin1.toml": b'\xff\xfe format = "gfimu-layout"\n\xe9\n',
    "latin1.json": b'{"format": "gfimu-layout\xff\xfe"}',
    "empty.toml": b"",
    "empty.json": b"",
    "binary.json": bytes(range(256)),
    "deep.json": b"[" * 100_000,
    "deep.toml": b"x = " + b"[" * 100_000,
    "overflow.json": _layout_json(
        '[{"name": "a", "position": [1e999, 0, 0], "direction": [1, 0, 0]}]'
    ).encode(),
    "bigint.toml": b'format = "gfimu-layout"\nversion = 1\n[[sensors]]\nname = "a"\n'
    b"position = [" + b"9" * 400 + b", 0, 0]\ndirection = [1, 0, 0]\n",
    "bigint.json": _layout_json(
        '[{"name": "a", "position": [' + "9" * 400 + ', 0, 0], "direction": [1, 0, 0]}]'
    ).encode(),
    "sensors_int.json": _layout_json("5").encode(),
    "sensors_str.json": _layout_json('"abc"').encode(),
    "position_str.json": _layout_json('[{"name": "a", "position": "abc", "direction": [1, 0, 0]}]').encode(),
    "position_dict.json": _layout_json(
        '[{"name": "a", "position": {"x": 1}, "direction": [1, 0, 0]}]'
    ).encode(),
    "name_int.json": _layout_json('[{"name": 5, "position": [0, 0, 0], "direction": [1, 0, 0]}]').encode(),
    "nested.json": _layout_json('[{"name": "a", "position": [[0, 0, 0]], "direction": [1, 0, 0]}]').encode(),
    "version.json": b'{"format": "gfimu-layout", "version": [1], "sensors": [' + _SENSOR.encode() + b"]}",
    "list.json": b"[1, 2, 3]",
    "nul.toml": b"\x00\x00\x00",
    "gyro.json": b'{"format": "gfimu-layout", "version": 1, "gyro_axes": 5, "sensors": ['
    + _SENSOR.encode()
    + b"]}",
}

#: Sub-commands that read a layout, with the arguments around it.
LAYOUT_READERS = {
    "indices": ["indices", "{layout}"],
    "analyze": ["analyze", "{layout}"],
    "compare": ["compare", "{layout}", "--duration", "0.2"],
    "simulate": ["simulate", "{layout}", "-o", "{tmp}/s.npz"],
    "plot layout": ["plot", "layout", "{layout}", "-o", "{tmp}/l.png"],
    "plot errors": ["plot", "errors", "{layout}", "-o", "{tmp}/e.png"],
    "sweep tolerance": ["sweep", "tolerance", "{layout}", "--position-sd", "0", "--direction-sd", "0"],
    "estimate --layout": ["estimate", "{sim}", "--layout", "{layout}"],
}


@pytest.mark.parametrize("name", sorted(BAD_LAYOUTS))
@pytest.mark.parametrize("reader", sorted(LAYOUT_READERS))
def test_malformed_layout_files(capsys, tmp_path, sim_file, name, reader) -> None:
    bad = tmp_path / "in" / name
    bad.parent.mkdir()
    bad.write_bytes(BAD_LAYOUTS[name])
    argv = [a.replace("{layout}", str(bad)) for a in expand(LAYOUT_READERS[reader], tmp_path, sim_file)]
    code, out, err = run(capsys, argv)
    assert_clean_error(code, out, err, argv, codes=(2,))
    assert str(name) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_missing_and_unreadable_layout_files(capsys, tmp_path) -> None:
    (tmp_path / "dir.toml").mkdir()
    for spec in (str(tmp_path / "missing.json"), str(tmp_path / "dir.toml"), str(tmp_path / "x.yaml")):
        code, out, err = run(capsys, ["indices", spec])
        assert_clean_error(code, out, err, [spec], codes=(2,))


def _garbage_npz(tmp: Path) -> dict[str, Path]:
    files = {}
    (tmp / "garbage.npz").write_bytes(b"this is not a zip file")
    files["garbage"] = tmp / "garbage.npz"
    (tmp / "empty.npz").write_bytes(b"")
    files["empty"] = tmp / "empty.npz"
    np.savez(tmp / "no_y.npz", x=np.zeros(3))
    files["no_y"] = tmp / "no_y.npz"
    np.savez(tmp / "objects.npz", y=np.array([{"a": 1}], dtype=object))
    files["objects"] = tmp / "objects.npz"
    np.savez(tmp / "meta.npz", meta=np.array("{not json"), t=np.zeros(3))
    files["bad_meta"] = tmp / "meta.npz"
    np.savez(tmp / "meta2.npz", meta=np.array('{"format": "gfimu-simulation", "version": 1}'))
    files["meta_without_arrays"] = tmp / "meta2.npz"
    np.savez(tmp / "strings.npz", y=np.array([["a", "b"]]))
    files["strings"] = tmp / "strings.npz"
    good = tmp / "good.npz"
    np.savez(good, y=np.zeros((5, 9)))
    data = good.read_bytes()
    (tmp / "truncated.npz").write_bytes(data[: len(data) // 2])
    files["truncated"] = tmp / "truncated.npz"
    with zipfile.ZipFile(tmp / "badmember.npz", "w") as z:
        z.writestr("y.npy", b"\x93NUMPY garbage")
    files["bad_member"] = tmp / "badmember.npz"
    (tmp / "garbage.csv").write_bytes(b"\xff\xfe,,\nx,y\n")
    files["garbage_csv"] = tmp / "garbage.csv"
    (tmp / "ragged.csv").write_text("1,2,3\n1,2\n")
    files["ragged_csv"] = tmp / "ragged.csv"
    (tmp / "header.csv").write_text('# {"format": "gfimu-simulation", "version": 1}\n1,2\n')
    files["bad_sim_csv"] = tmp / "header.csv"
    return files


@pytest.mark.parametrize("layout", [None, "tan2001"])
def test_malformed_data_files_for_estimate(capsys, tmp_path, layout) -> None:
    for name, path in _garbage_npz(tmp_path).items():
        argv = ["estimate", str(path), *(["--layout", layout] if layout else [])]
        code, out, err = run(capsys, argv)
        assert_clean_error(code, out, err, [name, *argv], codes=(2,))


def test_missing_data_file(capsys, tmp_path) -> None:
    for argv in (
        ["estimate", str(tmp_path / "none.npz")],
        ["estimate", str(tmp_path / "none.csv"), "--layout", "tan2001"],
    ):
        code, out, err = run(capsys, argv)
        assert_clean_error(code, out, err, argv, codes=(2,))


# -- outputs --------------------------------------------------------------------------------------

#: Every option that writes a file, with a base invocation around it.
WRITERS = {
    "simulate -o": (["simulate", "tan2001", "--duration", "0.2", "-o"], ".npz"),
    "estimate -o": (["estimate", "{sim}", "-o"], ".csv"),
    "optimize --out": (["optimize", "--n", "3", "--budget", "200", "--out"], ".toml"),
    "optimize --plot": (["optimize", "--n", "3", "--budget", "200", "--plot"], ".png"),
    "compare --plot": (["compare", "son2026_fig6", "--duration", "0.2", "--plot"], ".png"),
    "plot layout -o": (["plot", "layout", "tan2001", "-o"], ".png"),
    "plot errors -o": (["plot", "errors", "tan2001", "--duration", "0.2", "-o"], ".png"),
    "sweep lever -o": (["sweep", "lever", "tan2001", "--steps", "2", "--executor", "serial", "-o"], ".csv"),
    "sweep random --csv": (
        ["sweep", "random", "--n", "3", "--count", "10", "--executor", "serial", "--csv"],
        ".csv",
    ),
    "sweep tolerance -o": (
        [
            "sweep",
            "tolerance",
            "tan2001",
            "--position-sd",
            "0",
            "--direction-sd",
            "0",
            "--samples",
            "5",
            "-o",
        ],
        ".csv",
    ),
}


@pytest.mark.parametrize("writer", sorted(WRITERS))
@pytest.mark.parametrize("target", ["missing_dir", "bad_suffix", "a_directory"])
def test_unwritable_outputs_are_refused_before_any_work(capsys, tmp_path, sim_file, writer, target) -> None:
    argv, suffix = WRITERS[writer]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    name = {
        "missing_dir": str(out_dir / "no" / "such" / f"f{suffix}"),
        "bad_suffix": str(out_dir / "f.jpg2"),
        "a_directory": str(out_dir),
    }[target]
    full = [*expand(argv, tmp_path, sim_file), name]
    code, out, err = run(capsys, full)
    assert_clean_error(code, out, err, full, codes=(2,))
    assert list(out_dir.iterdir()) == []
    assert out == "", "the command ran before refusing its output"


def test_a_failing_write_exits_1(capsys, tmp_path, monkeypatch) -> None:
    # The run fails while writing (here: a read-only directory or a disk error): exit 1.
    def fail(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "s.npz"))

    monkeypatch.setattr(gfimu.Simulation, "to_file", fail)
    argv = ["simulate", "tan2001", "--duration", "0.2", "-o", str(tmp_path / "s.npz")]
    code, out, err = run(capsys, argv)
    assert_clean_error(code, out, err, argv, codes=(1,))
    assert "Permission denied" in err


def test_an_internal_error_exits_1_and_debug_shows_the_traceback(capsys, monkeypatch) -> None:
    def boom(*args, **kwargs):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr("gfimu.cli.indices.indices", boom)
    code, out, err = run(capsys, ["indices", "tan2001"])
    assert_clean_error(code, out, err, ["indices"], codes=(1,))
    assert "internal error: RuntimeError: boom second line" in err and "--debug" in err
    code, _, err = run(capsys, ["indices", "tan2001", "--debug"])
    assert code == 1 and "Traceback" in err and err.strip().splitlines()[-1].startswith("gfimu: error:")
    code, _, err = run(capsys, ["--debug", "indices", "tan2001"])
    assert code == 1 and "Traceback" in err


def test_a_base_exception_from_the_core_is_reported(capsys, monkeypatch) -> None:
    class PanicLike(BaseException):  # pyo3's PanicException derives from BaseException
        pass

    def panic(*args, **kwargs):
        raise PanicLike("capacity overflow")

    monkeypatch.setattr("gfimu.cli.indices.indices", panic)
    code, out, err = run(capsys, ["indices", "tan2001"])
    assert_clean_error(code, out, err, ["indices"], codes=(1,))
    assert "capacity overflow" in err


# -- usage errors and the cases of the robustness report -------------------------------------------

USAGE = [
    [],
    ["nope"],
    ["indices"],
    ["indices", "tan2001", "--bogus"],
    ["indices", "tan2001", "--kf-omega"],
    ["indices", "tan2001", "--kf-omega", "nan", "0", "0"],
    ["indices", "tan2001", "--kf-omega", "1", "0", "0", "--fs", "-5"],
    ["indices", "tan2001", "--kf-omega", "1", "0", "0", "--accel-sd", "nan"],
    ["indices", "tan2001", "--l", "nan"],
    ["reproduce", "table9"],
    ["simulate", "tan2001"],
    ["simulate", "tan2001", "-o", "x.npz", "--seed", str(2**64)],
    ["simulate", "tan2001", "-o", "x.npz", "--set", "rate=nan", "--trajectory", "spin"],
    ["simulate", "tan2001", "-o", "x.npz", "--set", "axis=1,b,0", "--trajectory", "spin"],
    ["simulate", "tan2001", "-o", "x.npz", "--noise-set", "vrw=inf"],
    ["simulate", "tan2001", "-o", "x.npz", "--trajectory", "warp"],
    ["optimize", "--n", "3", "--seed", str(2**64)],
    ["optimize", "--n", str(2**63)],
    ["optimize", "--n", "3", "--objective", "nope"],
    ["optimize", "--n", "3", "--omega", "1", "nan", "0", "--objective", "crb"],
    ["sweep", "lever", "tan2001", "--steps", "-1"],
    ["sweep", "lever", "nope"],
    ["sweep", "random", "--n", "3", "--seed", str(2**64)],
    ["sweep"],
    ["plot", "layout", "tan2001", "-o", "x.jpg2"],
    ["plot", "layout", "tan2001"],
    ["plot", "errors", "tan2001", "-o", "x.png", "--fs", "-5"],
    ["compare", "tan2001", "--rate", "nan"],
    ["compare", "tangential3", "--duration", "0.2"],
    ["estimate", "x.npz", "--prior", "1,2"],
]


@pytest.mark.parametrize("argv", USAGE, ids=[" ".join(a) or "(none)" for a in USAGE])
def test_usage_errors_exit_2_on_one_line(capsys, tmp_path, monkeypatch, argv) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, argv)
    assert_clean_error(code, out, err, argv, codes=(2,))
    assert list(tmp_path.iterdir()) == []


def _gfimu(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gfimu.cli", *argv], capture_output=True, text=True, cwd=cwd, timeout=120
    )


def test_the_process_exit_status_and_stderr(tmp_path) -> None:
    (tmp_path / "bad.json").write_bytes(b"[" * 100_000)
    for argv, status in [
        (["indices", "tan2001", "--kf-omega", "nan", "0", "0"], 2),
        (["indices", "bad.json"], 2),
        (["plot", "layout", "tan2001", "-o", "x.jpg2"], 2),
        (["simulate", "tan2001", "-o", "no/dir/x.npz"], 2),
    ]:
        proc = _gfimu(*argv, cwd=tmp_path)
        assert proc.returncode == status, (argv, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("gfimu: error: "), proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]
    proc = _gfimu("presets", cwd=tmp_path)
    assert proc.returncode == 0 and "tan2001" in proc.stdout and proc.stderr == ""


def test_parser_walk_finds_every_command() -> None:
    found = {p for p, _ in subparsers()}
    assert found == set(BASE)
    assert all(isinstance(p, argparse.ArgumentParser) for _, p in subparsers())


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (a device that is always full)")
@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_an_output_that_cannot_be_written_at_run_time_exits_1(capsys, tmp_path, sim_file, writer) -> None:
    # A name every check accepts, whose writing fails (a full disk): a run-time error, exit 1,
    # whichever command writes it.
    argv, suffix = WRITERS[writer]
    target = tmp_path / f"full{suffix}"
    target.symlink_to("/dev/full")
    full = [*expand(argv, tmp_path, sim_file), str(target)]
    code, out, err = run(capsys, full)
    # The run started (a progress bar may have been drawn): the last line is the error.
    assert code == 1, (full, code, err)
    assert err.strip().splitlines()[-1].startswith("gfimu: error: "), err
    assert "No space left on device" in err and "Traceback" not in err + out, err


def test_a_huge_initial_error_of_compare_is_refused_by_name(capsys) -> None:
    argv = ["compare", "tan2001", "--duration", "0.2", "--omega0-error", "1e308"]
    code, out, err = run(capsys, argv)
    assert_clean_error(code, out, err, argv, codes=(2,))
    assert "--omega0-error" in err and "internal error" not in err


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and SIGINT are POSIX")
@pytest.mark.latency  # the workers must be up and busy 4 s after the start
def test_ctrl_c_on_a_process_pool_sweep_prints_one_line() -> None:
    argv = [sys.executable, "-m", "gfimu.cli", "sweep", "random", "--n", "6", "--count", "10000000"]
    argv += ["--executor", "process", "--workers", "2"]
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    try:
        time.sleep(4.0)  # the workers are up and busy
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and "concurrent.futures" not in err, err[-2000:]
    assert err.strip().splitlines()[-1] == "gfimu: error: interrupted", err[-2000:]
