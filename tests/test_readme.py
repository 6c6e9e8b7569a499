"""The README's tour runs as written (so the README stays true)."""

from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def test_the_python_tour_runs(tmp_path, monkeypatch) -> None:
    text = README.read_text(encoding="utf-8")
    start = text.index("```python") + len("```python")
    code = text[start : text.index("```", start)]
    monkeypatch.chdir(tmp_path)  # it writes mine.toml
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    assert (tmp_path / "mine.toml").exists()
    assert namespace["w_hat"].shape == (5000, 3)
    assert namespace["best"].indices.rank == 9
    assert namespace["ix"].wdot_dop == pytest.approx(1.2247449 / 0.05, rel=1e-6)  # Table 2 d, 1/l
