"""The `gfimu` command line: output and exit status."""

import json

import pytest

from gfimu.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_reproduce_table2_prints_paper_and_ours(capsys) -> None:
    code, out, _ = run(capsys, "reproduce", "table2")
    assert code == 0
    assert "1.2247 / 1.2247" in out and "4.22 / 4.22" in out and "inf / inf" in out
    assert "All 20 published entries reproduced" in out
    assert "Hanson" in out and "Section 5" in out


def test_presets_lists_everything(capsys) -> None:
    code, out, _ = run(capsys, "presets")
    assert code == 0 and "edwan2011" in out and "gr_fig10" in out
    code, out, _ = run(capsys, "presets", "--json")
    assert {p["name"] for p in json.loads(out)} >= {"tan2001", "planar2d"}


def test_indices_text_and_json(capsys, tmp_path) -> None:
    code, out, _ = run(capsys, "indices", "son2026_fig6", "--l", "0.05")
    assert code == 0 and "extended (H)" in out and "Hanson (J)" in out and "wz2" in out
    # wdot_dop scales as 1/l: 1.2247 / 0.05.
    assert "24.4949" in out
    code, out, _ = run(capsys, "indices", "gr_fig10", "--json")
    data = json.loads(out)
    assert data["indices"]["gyro_axes"] == "yz" and data["indices"]["sq1_dop"] is None
    code, out, _ = run(capsys, "indices", "gr_fig10", "--gyro", "", "--json")
    assert json.loads(out)["indices"]["gyro_axes"] == ""
    path = tmp_path / "lay.toml"
    from gfimu import presets

    presets.get("padgaonkar1975").to_file(path)
    code, out, _ = run(capsys, "indices", str(path), "--json")
    assert code == 0 and json.loads(out)["indices"]["rank"] == 9


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["indices", "nope"], "neither a preset"),
        (["indices", "tan2001", "--l", "-1"], "--l: must be positive"),
        (["indices", "tan2001", "--gyro", "xw"], "gyro_axes"),
        (["indices", "missing.json"], "cannot read"),
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, argv, message) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2 and message in err and err.startswith("gfimu: error:")


def test_file_with_l_is_refused(capsys, tmp_path) -> None:
    path = tmp_path / "lay.json"
    from gfimu import presets

    presets.get("tan2001").to_file(path)
    code, _, err = run(capsys, "indices", str(path), "--l", "2")
    assert code == 2 and "--l applies to presets only" in err
