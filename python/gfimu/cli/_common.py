"""Helpers shared by the sub-commands: the argument parser, option types, loading layouts,
formatting numbers, tables and text (all output fits in :data:`WIDTH` columns)."""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from gfimu import presets
from gfimu._core import GfimuError
from gfimu.layout import Layout

#: Widest line any command prints.
WIDTH = 100

#: Largest count an option accepts (the range of a signed 64-bit integer).
MAX_COUNT = 2**63 - 1


class UsageError(Exception):
    """The command line itself is wrong (unknown option, missing or malformed value): exit 2."""


# -- the parser ----------------------------------------------------------------------------------

#: A token that is a negative number (or a comma-separated list starting with one), not an
#: option: ``-1``, ``-.5``, ``-1e-3``, ``-1,0,0``.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,.*)?$")


class HelpFormatter(argparse.HelpFormatter):
    """Help wrapped to at most :data:`WIDTH` columns."""

    def __init__(self, prog: str, **kwargs: Any) -> None:
        import shutil

        kwargs.setdefault("width", min(WIDTH, shutil.get_terminal_size((WIDTH, 24)).columns) - 2)
        super().__init__(prog, **kwargs)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with gfimu's conventions.

    * A usage error raises :class:`UsageError` (the top-level handler prints one line, exit 2).
    * ``-1e-3`` and ``-1,0,0`` are values, not options.
    * A vector option (:func:`add_vector_argument`) takes ``X Y Z`` or ``X,Y,Z``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        # argparse's own pattern (``^-\d+$|^-\d*\.\d+$``) takes ``-1e-3`` for an option.
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        m = re.match(r"argument (\S+?)(?:/\S+)?: expected 3 arguments$", message)
        if m and any(isinstance(a, VectorAction) and m.group(1) in a.option_strings for a in self._actions):
            message = f"argument {m.group(1)}: give three numbers, as X Y Z or X,Y,Z"
        raise UsageError(f"{message} (see `{self.prog} --help`)")

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: Any = None
    ) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(self._split_vectors(argv), namespace)

    def _split_vectors(self, argv: list[str]) -> list[str]:
        """``--opt 1,2,3`` and ``--opt=1,2,3`` -> ``--opt 1 2 3`` for the vector options."""
        vector_opts = {s for a in self._actions if isinstance(a, VectorAction) for s in a.option_strings}
        if not vector_opts:
            return argv
        out: list[str] = []
        i = 0
        while i < len(argv):
            tok = argv[i]
            if tok == "--":
                out.extend(argv[i:])
                break
            head, eq, value = tok.partition("=")
            if eq and head in vector_opts:
                out.append(head)
                out.extend(_vector_tokens(value))
            elif tok in vector_opts and i + 1 < len(argv) and ("," in argv[i + 1] or " " in argv[i + 1]):
                out.append(tok)
                out.extend(_vector_tokens(argv[i + 1]))
                i += 1
            else:
                out.append(tok)
            i += 1
        return out


def _vector_tokens(text: str) -> list[str]:
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    return parts or [text]


class VectorAction(argparse.Action):
    """Three finite numbers given as ``X Y Z`` or ``X,Y,Z``; stored as a tuple of floats."""

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: Any, values: Any, option: Any = None
    ) -> None:
        vals = []
        for text in values:
            try:
                v = float(text)
            except ValueError:
                raise argparse.ArgumentError(
                    self, f"{text!r} is not a number (give three numbers: 1 2 3 or 1,2,3)"
                ) from None
            if not math.isfinite(v):
                raise argparse.ArgumentError(self, f"must be finite, got {text!r}")
            vals.append(v)
        setattr(namespace, self.dest, tuple(vals))


def add_vector_argument(
    parser: argparse.ArgumentParser | Any, *flags: str, metavar: tuple[str, str, str], help: str, **kw: Any
) -> None:
    """An option taking three numbers, ``X Y Z`` or ``X,Y,Z``."""
    parser.add_argument(
        *flags,
        nargs=3,
        action=VectorAction,
        metavar=metavar,
        help=f"{help}; also as {','.join(metavar)}",
        **kw,
    )


class _OldSpelling(argparse.Action):
    """The previous spelling of an option: works as the new one, with a warning naming it."""

    def __init__(self, *args: Any, new: str, **kwargs: Any) -> None:
        self.new = new
        super().__init__(*args, **kwargs)

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: object, values: object, option: object = None
    ) -> None:
        print(f"gfimu: warning: {option} is deprecated; use {self.new} (the same meaning)", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_old_spelling(parser: argparse.ArgumentParser | Any, old: str, new: str) -> None:
    """Accept ``old`` for the option ``new`` (added before), hidden from the help."""
    action = next(a for a in parser._actions if new in a.option_strings)
    typed: dict[str, Any] = {} if action.type is None else {"type": action.type}
    parser.add_argument(
        old,
        dest=action.dest,
        **typed,
        metavar=action.metavar,
        default=argparse.SUPPRESS,
        action=_OldSpelling,
        new=new,
        help=argparse.SUPPRESS,
    )


# -- option types (each refuses non-finite and out-of-range values) -------------------------------


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def real(text: str) -> float:
    """A finite number."""
    return _number(text)


def positive(text: str) -> float:
    """A finite number > 0."""
    v = _number(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    v = _number(text)
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def _integer(text: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        pass
    try:  # 1e5, 2.0
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not (math.isfinite(v) and v == int(v)):
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer")
    return int(v)


def count(text: str) -> int:
    """An integer in [1, 2**63)."""
    v = _integer(text)
    if not 1 <= v <= MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be a positive integer below 2**63, got {text!r}")
    return v


def seed(text: str) -> int:
    """A seed: an integer in [0, 2**64)."""
    v = _integer(text)
    if not 0 <= v < 2**64:
        raise argparse.ArgumentTypeError(f"a seed is an integer in [0, 2**64), got {text!r}")
    return v


# -- output files -------------------------------------------------------------------------------


def add_output_argument(
    parser: argparse.ArgumentParser, *, help: str, required: bool = False, dest: str = "output"
) -> None:
    """``-o/--out/--output FILE`` (every command that writes a file accepts all three)."""
    parser.add_argument(
        "-o", "--out", "--output", dest=dest, required=required, default=None, metavar="FILE", help=help
    )


def check_output(path: str, option: str, suffixes: Sequence[str] | None = None) -> Path:
    """Refuse, before any work is done, an output whose directory is missing or whose suffix is
    not one of ``suffixes``."""
    p = Path(path)
    if p.name == "" or p.is_dir():
        raise GfimuError(f"{option}: {path!r} is a directory, not a file name")
    parent = p.parent
    if not parent.is_dir():
        raise GfimuError(f"{option}: directory {str(parent)!r} does not exist (for {path!r})")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise GfimuError(f"{option}: {p.name!r} must end in {', '.join(suffixes)}")
    return p


def check_picture(path: str, option: str) -> Path:
    """An output picture: existing directory and a format matplotlib writes."""
    p = check_output(path, option)
    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError:
        raise GfimuError(f"{option} needs matplotlib: pip install 'gfimu[plot]'") from None
    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    ext = p.suffix.lower().lstrip(".")
    if ext not in formats:
        raise GfimuError(
            f"{option}: cannot draw {p.name!r}; the name must end in one of "
            f"{', '.join('.' + f for f in formats)}"
        )
    return p


# -- layouts ------------------------------------------------------------------------------------


def add_layout_arguments(parser: argparse.ArgumentParser) -> None:
    """``LAYOUT`` (preset name or file), ``--l`` and ``--gyro``."""
    parser.add_argument(
        "layout",
        metavar="PRESET_OR_FILE",
        help="a preset name (see `gfimu presets`) or a .toml/.json layout file",
    )
    parser.add_argument(
        "--l",
        type=positive,
        default=None,
        metavar="M",
        help="lever arm of a preset in m (default 1.0)",
    )
    parser.add_argument(
        "--gyro",
        default=None,
        metavar="AXES",
        help="axes measured by gyroscopes, e.g. yz ('' for none; default: the layout's own hint)",
    )


def read_file_safely(read: Callable[[], Any], path: Path, what: str) -> Any:
    """``read()``, turning whatever a malformed file raises into a :class:`GfimuError`."""
    try:
        return read()
    except GfimuError:
        raise
    except OSError as exc:
        raise GfimuError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except MemoryError:
        raise GfimuError(f"{path}: too large to read as {what}") from None
    except RecursionError:
        raise GfimuError(f"{path}: not a valid {what} (nested too deeply)") from None
    except Exception as exc:  # UnicodeDecodeError, BadZipFile, OverflowError, TypeError, ...
        raise GfimuError(f"{path}: not a valid {what} ({type(exc).__name__}: {exc})") from None


def load_layout(spec: str, l: float | None) -> Layout:
    """A preset (with lever arm ``l``) or a layout file."""
    if spec in presets.names():
        return presets.get(spec, l=1.0 if l is None else l)
    path = Path(spec)
    if path.suffix.lower() in (".toml", ".json"):
        if l is not None:
            raise GfimuError("--l applies to presets only; a layout file gives its own positions")
        lay: Layout = read_file_safely(lambda: Layout.from_file(path), path, "layout file")
        return lay
    raise GfimuError(
        f"{spec!r} is neither a preset ({', '.join(presets.names())}) nor a .toml/.json layout file"
    )


def resolve_gyro(gyro: str | None, layout: Layout) -> str:
    """The ``--gyro`` value, or the layout's hint when not given."""
    return layout.gyro_axes if gyro is None else gyro


# -- numbers, tables, text ----------------------------------------------------------------------


def fmt(value: float | None, places: int = 4) -> str:
    """A number for a table: fixed decimals, "inf", or "-" for an absent value."""
    if value is None:
        return "-"
    if math.isinf(value):
        return "inf"
    if math.isnan(value):
        return "nan"
    return f"{value:.{places}f}"


def fmt_dop(value: float | None, places: int = 4) -> str:
    """A group DOP: "-" for a group that is absent, i.e. ``None`` (the gyros measure every
    member), NaN, or exactly 0 (no sensor sees any member: every column of the group in H is
    zero, so least squares does not estimate it; a DOP of an estimated group is positive)."""
    if value is None or math.isnan(float(value)) or float(value) == 0.0:
        return "-"
    return fmt(float(value), places)


#: The legend line for a table that uses :func:`fmt_dop`.
ABSENT_NOTE = "-: an absent group (no sensor sees it, or the gyros measure it); not a DOP of 0."


def table(
    headers: Sequence[str],
    rows: Sequence[Sequence[str]],
    *,
    align_left: int = 1,
    width: int = WIDTH,
) -> str:
    """A plain-text table; the first ``align_left`` columns are left-aligned, the rest right.

    When the table would be wider than ``width`` and its last column is left-aligned text, that
    column wraps onto continuation lines.
    """
    heads = [str(h) for h in headers]
    body = [[str(c) for c in r] for r in rows]
    widths = [max(len(c) for c in col) for col in zip(heads, *body, strict=True)]
    last_left = len(widths) - 1 < align_left
    lead = sum(widths[:-1]) + 2 * (len(widths) - 1)
    if last_left and lead + widths[-1] > width and width - lead >= 12:
        widths[-1] = max(len(heads[-1]), width - lead)

    def line(cells: Sequence[str]) -> list[str]:
        parts = [
            c.ljust(w) if i < align_left else c.rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        last = cells[-1]
        if not last_left or len(last) <= widths[-1]:
            return ["  ".join(parts).rstrip()]
        pieces = _wrap_lines(last, widths[-1])
        parts[-1] = pieces[0]
        return ["  ".join(parts).rstrip(), *((" " * lead + p).rstrip() for p in pieces[1:])]

    rule = "  ".join("-" * w for w in widths)
    lines = [*line(heads), rule]
    for r in body:
        lines.extend(line(r))
    return "\n".join(lines)


def _wrap_lines(text: str, width: int, lead: str = "", indent: str = "") -> list[str]:
    """textwrap, keeping a sign with the term after it ("+ 6", "- 0.5 y[O:x]")."""
    glued = re.sub(r" ([+-]) (?=\S)", " \\1\0", text.strip())
    lines = textwrap.wrap(
        glued, width, initial_indent=lead, subsequent_indent=lead + indent, break_on_hyphens=False
    )
    return [line.replace("\0", " ") for line in lines] or [""]


def wrap(text: str, width: int = WIDTH, indent: str = "") -> str:
    """``text`` wrapped to ``width`` columns, paragraph by paragraph (lines kept apart by "\\n"
    stay apart; a wrapped line continues under its own indentation plus ``indent``)."""
    out = []
    for para in text.split("\n"):
        if len(para) <= width:
            out.append(para)
            continue
        lead = para[: len(para) - len(para.lstrip())]
        out.extend(_wrap_lines(para, width, lead, indent))
    return "\n".join(out)


def say(text: str = "", indent: str = "") -> None:
    """Print ``text`` wrapped to :data:`WIDTH` columns."""
    print(wrap(text, indent=indent))


def print_json(data: Any) -> None:
    """JSON to stdout (non-finite floats as strings)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    print(json.dumps(clean(data), indent=2))
