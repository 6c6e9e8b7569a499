"""The README's tour runs as written and prints what the README shows (so the README stays true)."""

import contextlib
import io
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
SHOWN = "It prints:\n\n```text\n"


def _block(text: str, opening: str) -> str:
    start = text.index(opening) + len(opening)
    return text[start : text.index("```", start)]


def test_the_python_tour_runs_and_prints_what_the_readme_shows(tmp_path, monkeypatch) -> None:
    text = README.read_text(encoding="utf-8")
    code = _block(text, "```python")
    monkeypatch.chdir(tmp_path)  # it writes mine.toml
    namespace: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), namespace)
    assert (tmp_path / "mine.toml").exists()
    assert namespace["w_hat"].shape == (5000, 3)
    assert namespace["best"].indices.rank == 9
    assert namespace["ix"].wdot_dop == pytest.approx(1.2247449 / 0.05, rel=1e-6)  # Table 2 d, 1/l
    printed = out.getvalue()
    assert printed == _block(text, SHOWN), "the tour now prints:\n" + printed
    assert max(len(line) for line in printed.splitlines()) <= 100
    assert "np.float64" not in printed and "array(" not in printed
