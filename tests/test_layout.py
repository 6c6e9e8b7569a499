"""Layout construction, validation, transformations and files."""

import json

import numpy as np
import pytest

import gfimu
from gfimu import Layout


def test_directions_are_normalised_and_inputs_untouched() -> None:
    pos = np.array([[0.0, 0, 0], [0.05, 0, 0]])
    dirs = np.array([[2.0, 0, 0], [0, 3.0, 4.0]])
    before = (pos.copy(), dirs.copy())
    lay = Layout(pos, dirs)
    np.testing.assert_allclose(lay.directions, [[1, 0, 0], [0, 0.6, 0.8]])
    np.testing.assert_array_equal(pos, before[0])
    np.testing.assert_array_equal(dirs, before[1])
    pos[0, 0] = 99.0  # the layout keeps its own copy
    assert lay.positions[0, 0] == 0.0
    with pytest.raises(ValueError):
        lay.positions[0, 0] = 1.0  # read-only
    assert lay.n == len(lay) == 2 and lay.names == ("a0", "a1")


@pytest.mark.parametrize(
    ("positions", "directions", "message"),
    [
        ([[0, 0, np.nan]], [[1, 0, 0]], "positions is not finite"),
        ([[0, 0, 0]], [[np.inf, 0, 0]], "directions is not finite"),
        ([[0, 0, 0]], [[0, 0, 0]], "directions: sensor 0 has a direction of norm"),
        ([[0, 0, 0]], [[1e-12, 0, 0]], "norm"),
        ([[0, 0]], [[1, 0, 0]], r"positions must have shape \(N, 3\)"),
        ([[0, 0, 0], [1, 0, 0]], [[1, 0, 0]], "one row per position"),
        (np.zeros((0, 3)), np.zeros((0, 3)), "at least one sensor"),
        ([["a", "b", "c"]], [[1, 0, 0]], "real numbers"),
        ([[0, 0, 0]], [[1, 0, 0j]], "real numbers"),
        ([[0, 0, 0], [1, 2]], [[1, 0, 0]], "cannot be read as an array"),
        ([[2e9, 0, 0]], [[1, 0, 0]], "beyond"),
    ],
)
def test_bad_geometry_is_refused_with_the_argument_named(positions, directions, message) -> None:
    with pytest.raises(gfimu.GfimuError, match=message):
        Layout(positions, directions)


def test_gfimu_error_is_a_value_error() -> None:
    assert issubclass(gfimu.GfimuError, ValueError)


def test_names_are_validated() -> None:
    with pytest.raises(gfimu.GfimuError, match="one entry per sensor"):
        Layout([[0, 0, 0]], [[1, 0, 0]], names=["a", "b"])
    with pytest.raises(gfimu.GfimuError, match="distinct"):
        Layout([[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [0, 1, 0]], names=["a", "a"])
    with pytest.raises(gfimu.GfimuError, match="sequence of strings"):
        Layout([[0, 0, 0]], [[1, 0, 0]], names="a")
    with pytest.raises(gfimu.GfimuError, match=r"names\[0\]"):
        Layout([[0, 0, 0]], [[1, 0, 0]], names=[""])


def test_rotation_scaling_selection_and_concatenation() -> None:
    lay = gfimu.presets.get("son2026_fig6", l=0.5)
    rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    turned = lay.rotated(rz)
    np.testing.assert_allclose(turned.positions, lay.positions @ rz.T)
    np.testing.assert_allclose(turned.directions, lay.directions @ rz.T)
    with pytest.raises(gfimu.GfimuError, match="proper rotation"):
        lay.rotated(np.diag([1.0, 1.0, -1.0]))
    np.testing.assert_allclose(lay.scaled(2.0).positions, 2 * lay.positions)
    with pytest.raises(gfimu.GfimuError, match="factor"):
        lay.scaled(-1)
    sub = lay.select(["O:x", 4])
    assert sub.names == ("O:x", lay.names[4])
    with pytest.raises(gfimu.GfimuError, match="no sensor named"):
        lay.select(["nope"])
    with pytest.raises(gfimu.GfimuError, match="once"):
        lay.select([1, 1])
    both = sub.concat(Layout([[0, 0, 1.0]], [[1, 0, 0]], names=["extra"]))
    assert both.n == 3 and both.names[-1] == "extra"


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_files_round_trip(tmp_path, suffix) -> None:
    lay = Layout(
        [[0, 0, 0], [0.05, 0, 0.01]],
        [[1, 0, 0], [0, 1, 1]],
        names=["O:x", "tip"],
        title="demo",
        gyro_axes="zy",
    )
    path = tmp_path / f"lay{suffix}"
    lay.to_file(path)
    back = Layout.from_file(path)
    assert back == lay and back.gyro_axes == "yz" and back.title == "demo"


def test_length_units_in_files() -> None:
    text = 'length_unit = "mm"\n[[sensors]]\nposition = [50, 0, 0]\ndirection = [0, 1, 0]\n'
    lay = Layout.from_toml(text)
    np.testing.assert_allclose(lay.positions, [[0.05, 0, 0]])


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"sensors": []}, "sensors must be a non-empty list"),
        (
            {"sensors": [{"position": [0, 0], "direction": [1, 0, 0]}]},
            r"sensors\[0\]\.position: expected a list of 3 numbers",
        ),
        ({"sensors": [{"position": [0, 0, 0], "direction": [1, 0, "x"]}]}, r"sensors\[0\]\.direction"),
        ({"sensors": [{"position": [0, 0, 0], "direction": [0, 0, 0]}]}, "norm"),
        ({"sensors": [{"position": [0, 0, 0], "direction": [1, 0, 0], "gain": 2}]}, "unknown field"),
        ({"version": 7, "sensors": [{"position": [0, 0, 0], "direction": [1, 0, 0]}]}, "version"),
        ({"length_unit": "in", "sensors": [{"position": [0, 0, 0], "direction": [1, 0, 0]}]}, "length_unit"),
        ({"lever": 1, "sensors": [{"position": [0, 0, 0], "direction": [1, 0, 0]}]}, "unknown field"),
    ],
)
def test_malformed_files_say_which_field(data, message) -> None:
    with pytest.raises(gfimu.GfimuError, match=message):
        Layout.from_json(json.dumps(data), source="lay.json")


def test_unreadable_files(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("sensors = [", encoding="utf-8")
    with pytest.raises(gfimu.GfimuError, match=r"bad\.toml: not valid TOML"):
        Layout.from_file(bad)
    with pytest.raises(gfimu.GfimuError, match="cannot read"):
        Layout.from_file(tmp_path / "missing.json")
    with pytest.raises(gfimu.GfimuError, match=r"\.toml or \.json"):
        Layout.from_file(tmp_path / "layout.yaml")


def test_pickles_and_copies_keep_the_arrays_read_only_and_the_values_exact() -> None:
    import copy
    import pickle

    rng = np.random.default_rng(11)
    lay = gfimu.Layout(
        rng.normal(size=(7, 3)),
        rng.normal(size=(7, 3)),
        [f"s{k}" for k in range(7)],
        title="t",
        gyro_axes="zy",
    )
    copies = {
        "pickle": pickle.loads(pickle.dumps(lay)),
        "pickle protocol 2": pickle.loads(pickle.dumps(lay, protocol=2)),
        "deepcopy": copy.deepcopy(lay),
        "copy": copy.copy(lay),
    }
    for how, c in copies.items():
        assert isinstance(c, gfimu.Layout) and c == lay, how
        assert c.names == lay.names and c.title == "t" and c.gyro_axes == "yz", how
        for arr in (c.positions, c.directions):
            assert not arr.flags.writeable, how
            with pytest.raises(ValueError):
                arr[0, 0] = 1.0
            with pytest.raises(ValueError):
                arr.setflags(write=True)  # a view of a read-only array cannot be made writeable
        # Bit for bit: the directions are not normalised a second time.
        np.testing.assert_array_equal(c.directions, lay.directions)
    assert copies["deepcopy"] is not lay
    assert not np.shares_memory(copies["deepcopy"].positions, lay.positions)
    # Containers of layouts deep-copy too.
    both = copy.deepcopy([lay, lay])
    assert both[0] is both[1] and both[0] == lay


def test_a_tampered_pickle_is_refused() -> None:
    import pickle

    lay = gfimu.presets.get("tan2001")
    state = lay.__getstate__()
    state["names"] = ("only one",)
    other = gfimu.Layout.__new__(gfimu.Layout)
    with pytest.raises(gfimu.GfimuError, match="pickled Layout"):
        other.__setstate__(state)
    assert pickle.loads(pickle.dumps(lay)) == lay
