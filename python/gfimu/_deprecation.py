"""Deprecated spellings of the public API, accepted for one release with a DeprecationWarning.

Three kinds: a keyword argument under its old name (:func:`legacy_arguments`, ``renamed``), an
option passed by position where the signature now makes it keyword-only (``old_order``), and an
attribute or module name under its old name (:func:`renamed_property`, :func:`module_getattr`).
Each old spelling gives the same result as the new one.
"""

from __future__ import annotations

import functools
import inspect
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ParamSpec, TypeVar

from gfimu._core import GfimuError

P = ParamSpec("P")
R = TypeVar("R")

_POSITIONAL = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)


def warn(message: str, stacklevel: int = 3) -> None:
    """A DeprecationWarning pointing at the caller of the public function."""
    warnings.warn(message, DeprecationWarning, stacklevel)


def _title(fn: Callable[..., Any]) -> str:
    name = fn.__qualname__
    return name.removesuffix(".__init__")


def _signature_text(sig: inspect.Signature) -> str:
    """``(layout, y, gyro=None, *, gyro_axes='')``: the signature without annotations or ``self``."""
    params = [p.replace(annotation=p.empty) for p in sig.parameters.values() if p.name != "self"]
    return str(sig.replace(parameters=params, return_annotation=sig.empty))


#: Noise inputs are ``_sd`` (standard deviations) everywhere; the old ``_sigma`` keywords.
SD_RENAMED = {"accel_sigma": "accel_sd", "gyro_sigma": "gyro_sd"}


def legacy_arguments(
    *,
    old_order: Sequence[str] = (),
    renamed: Mapping[str, str] | None = None,
    notes: Mapping[str, str] | None = None,
) -> Callable[[Callable[P, R]], Callable[P, R]]:
    """Accept calls written for the previous signature of the decorated function.

    Parameters
    ----------
    old_order : sequence of str
        The positional parameters of the previous signature, in order (old names; ``self``
        included for a method). Arguments passed by position beyond the new positional
        parameters are taken as these. Where the new signature puts a data argument at a place
        that held ``gyro_axes`` (the only option that moved), a string there marks an old call.
    renamed : mapping of str to str
        Old keyword name -> new name.
    notes : mapping of str to str
        Old keyword name -> a few words for the warning (e.g. a change of meaning elsewhere).
    """
    renames = dict(renamed or {})
    extra = dict(notes or {})

    def decorate(fn: Callable[P, R]) -> Callable[P, R]:
        sig = inspect.signature(fn)
        positional = [p.name for p in sig.parameters.values() if p.kind in _POSITIONAL]
        old = [renames.get(n, n) for n in old_order]
        start = next(
            (k for k, (a, b) in enumerate(zip(old, positional, strict=False)) if a != b),
            min(len(old), len(positional)),
        )
        title = _title(fn)
        shown = _signature_text(sig)

        @functools.wraps(fn)
        def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
            legacy = (
                len(old) > start
                and start < len(args) <= len(old)
                and (start == len(positional) or isinstance(args[start], str))
            )
            if legacy:
                moved = old[start : len(args)]
                for name, value in zip(moved, args[start:], strict=True):
                    if name in kwargs:
                        raise TypeError(f"{title}() got multiple values for argument {name!r}")
                    kwargs[name] = value
                args = args[:start]  # type: ignore[assignment]
                them = "it" if len(moved) == 1 else "them"
                warn(
                    f"{title}: passing {', '.join(moved)} by position is deprecated; pass {them} by keyword: {title}{shown}"
                )
            for old_name, new_name in renames.items():
                if old_name in kwargs:
                    if new_name in kwargs:
                        raise GfimuError(f"{old_name} is the old name of {new_name}: give only {new_name}")
                    kwargs[new_name] = kwargs.pop(old_name)
                    note = f" ({extra[old_name]})" if old_name in extra else ""
                    warn(f"{title}: {old_name} is deprecated, use {new_name}{note}")
            return fn(*args, **kwargs)

        return wrapper

    return decorate


def renamed_property(new: str, old: str, *, note: str = "") -> property:
    """A read-only property ``old`` that returns attribute ``new`` with a DeprecationWarning."""

    def get(self: object) -> Any:
        warn(f"{type(self).__name__}.{old} is deprecated, use .{new}{f' ({note})' if note else ''}")
        return getattr(self, new)

    get.__doc__ = f"Deprecated name of :attr:`{new}`."
    return property(get)


def module_getattr(module: str, moved: Mapping[str, tuple[str, object]]) -> Callable[[str], object]:
    """A module ``__getattr__`` that serves old names: ``moved`` maps an old name to
    (the new spelling for the warning, the object)."""

    def __getattr__(name: str) -> object:
        if name in moved:
            spelling, obj = moved[name]
            warn(f"{module}.{name} is deprecated, use {spelling}")
            return obj
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__
