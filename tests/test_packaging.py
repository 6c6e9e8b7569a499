"""The package's structure and metadata: what the installed distribution tells pip, and the
dependencies between the subpackages."""

from __future__ import annotations

import ast
import importlib.metadata
from pathlib import Path

import gfimu

PACKAGE = Path(gfimu.__file__).parent


def _imported_modules(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_metadata_has_the_licence_and_home_page_older_pips_show():
    # pip 23 prints `License:` and `Home-page:` only (not License-Expression or Project-URL).
    md = importlib.metadata.metadata("gfimu")
    assert md["License"] == "MIT OR Apache-2.0"
    assert md["Home-page"] == "https://github.com/gfimu/gfimu"
    urls = dict(u.split(", ", 1) for u in md.get_all("Project-URL") or [])
    assert urls["Homepage"] == md["Home-page"]
    classifiers = md.get_all("Classifier") or []
    assert "License :: OSI Approved :: MIT License" in classifiers
    assert "License :: OSI Approved :: Apache Software License" in classifiers


def test_the_readers_do_not_depend_on_the_calibration():
    io_files = sorted((PACKAGE / "io").glob("*.py"))
    assert io_files
    for path in io_files:
        bad = {
            m
            for m in _imported_modules(path)
            if m == "gfimu.calibration" or m.startswith("gfimu.calibration.")
        }
        assert not bad, f"{path.name} imports {sorted(bad)}"
    # ... and the calibration keeps offering the phases of a recording under its own name.
    assert gfimu.calibration.dynamic_phase is gfimu.io.phases.dynamic_phase
    assert gfimu.calibration.static_intervals is gfimu.io.phases.static_intervals
