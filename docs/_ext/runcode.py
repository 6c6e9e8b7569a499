"""``.. runcode::``: Python code that runs while the docs are built, shown with what it prints.

The code is the directive's content, or the ``python`` block of a section of a Markdown file
(``:markdown: ../README.md`` and ``:section: A tour``), so a page and the README cannot drift
apart. All blocks of one page share a namespace and run in order, in a scratch directory where
``data/`` is the repository's (the code may write files). An exception fails the build with the
page, the block and the traceback.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.errors import ExtensionError
from sphinx.util.docutils import SphinxDirective

ROOT = Path(__file__).resolve().parents[2]


def markdown_block(path: Path, section: str) -> str:
    """The first fenced ``python`` block under the heading ``section`` of a Markdown file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    heads = [
        i for i, line in enumerate(lines) if line.lstrip("#").strip() == section and line.startswith("#")
    ]
    if not heads:
        raise ExtensionError(f"runcode: no section {section!r} in {path}")
    body = lines[heads[0] + 1 :]
    try:
        start = next(i for i, line in enumerate(body) if line.strip() == "```python")
        stop = next(i for i in range(start + 1, len(body)) if body[i].strip() == "```")
    except StopIteration:
        raise ExtensionError(f"runcode: no python block in section {section!r} of {path}") from None
    if any(line.startswith("## ") for line in body[:start]):
        raise ExtensionError(f"runcode: section {section!r} of {path} has no python block of its own")
    return "\n".join(body[start + 1 : stop]) + "\n"


class RunCode(SphinxDirective):
    has_content = True
    option_spec: ClassVar[dict[str, Callable[[str], object]]] = {
        "markdown": directives.unchanged,
        "section": directives.unchanged,
        "hide-output": directives.flag,
    }

    def run(self) -> list[nodes.Node]:
        if "markdown" in self.options:
            rel, path = self.env.relfn2path(self.options["markdown"])
            self.env.note_dependency(rel)
            code = markdown_block(Path(path), self.options.get("section", ""))
        else:
            code = "\n".join(self.content) + "\n"
        # temp_data lives while one page is read: its blocks share this namespace.
        namespace = self.env.temp_data.setdefault("runcode_namespace", {"__name__": "__docs__"})
        out = io.StringIO()
        where = f"{self.env.docname}, line {self.lineno}"
        with tempfile.TemporaryDirectory(prefix="gfimu-docs-") as scratch:
            (Path(scratch) / "data").symlink_to(ROOT / "data")
            cwd = os.getcwd()
            os.chdir(scratch)
            try:
                with contextlib.redirect_stdout(out):
                    exec(compile(code, f"<{where}>", "exec"), namespace)
            except Exception:
                raise ExtensionError(
                    f"runcode: the code at {where} failed:\n{traceback.format_exc()}"
                ) from None
            finally:
                os.chdir(cwd)
        result: list[nodes.Node] = [nodes.literal_block(code, code, language="python")]
        printed = out.getvalue()
        if printed and "hide-output" not in self.options:
            block = nodes.literal_block(printed, printed, language="text")
            result += [nodes.paragraph(text="It prints:"), block]
        return result


def setup(app: Sphinx) -> dict[str, object]:
    app.add_directive("runcode", RunCode)
    return {"version": "1", "parallel_read_safe": False, "parallel_write_safe": True}
