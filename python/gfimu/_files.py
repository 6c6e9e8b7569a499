"""Text files of the library's documents (layouts, calibrations): the suffix picks the format
(``.toml`` or ``.json``), and every way reading or writing can fail is a :class:`GfimuError`
naming the file."""

from __future__ import annotations

import contextlib
import json
import os
import tomllib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

from gfimu._arrays import as_path, shown
from gfimu._core import GfimuError

#: The suffixes of document files, and the names of their formats.
FORMATS = {".toml": "TOML", ".json": "JSON"}


def _path(path: str | os.PathLike[str], what: str) -> Path:
    p = Path(as_path(path, "path"))
    if p.suffix.lower() not in FORMATS:
        raise GfimuError(f"path: {what} files end in .toml or .json, got {shown(p.name)}")
    return p


def checked_path(path: object, name: str = "path") -> Path:
    """``path`` as a :class:`~pathlib.Path` (see :func:`gfimu._arrays.as_path`)."""
    return Path(as_path(path, name))


class WriteError(GfimuError):
    """A file could not be written (a missing folder, no permission, a full disk): the run
    failed, the arguments may be fine (the command line exits with 1 for it, not 2)."""


@contextlib.contextmanager
def writing(path: Path, name: str = "path") -> Iterator[None]:
    """Errors of the operating system inside become :class:`WriteError`
    ``"{name}: cannot write {path} (reason)"``."""
    try:
        yield
    except OSError as exc:
        raise WriteError(f"{name}: cannot write {path} ({exc.strerror or exc})") from None


def write_document(path: str | os.PathLike[str], what: str, texts: Mapping[str, Callable[[], str]]) -> None:
    """Write the text ``texts[suffix]()`` of a ``what`` (e.g. "layout") to ``path``."""
    p = _path(path, what)
    with writing(p):
        p.write_text(texts[p.suffix.lower()](), encoding="utf-8")


def parse_document(text: str, fmt: str, source: str, what: str) -> object:
    """The data of ``text`` in ``fmt`` ("TOML" or "JSON"); ``source`` names it in errors."""
    try:
        return tomllib.loads(text) if fmt == "TOML" else json.loads(text)
    except RecursionError:
        raise GfimuError(f"{source}: not a {what} (nested too deeply to read)") from None
    except ValueError as exc:  # the decode errors, and e.g. an integer of more than 4300 digits
        raise GfimuError(f"{source}: not valid {fmt} ({exc})") from None


def read_document(path: str | os.PathLike[str], what: str) -> tuple[object, str]:
    """The data of the ``what`` file at ``path``, and the file's name (for later errors)."""
    p = _path(path, what)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise GfimuError(f"path: cannot read {p} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise GfimuError(f"{p.name}: not a text file in UTF-8 ({exc.reason} at byte {exc.start})") from None
    return parse_document(text, FORMATS[p.suffix.lower()], p.name, what), p.name
