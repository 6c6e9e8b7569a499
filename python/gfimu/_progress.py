"""What a long call shows while it works, on stderr: a tqdm bar for work in counted steps
(sweeps, Monte Carlo, the MIMU4444 evaluation), a one-line status with the time elapsed for one
long call into the native module (a calibration, the rate of a long recording).

``progress=True`` (the default of every such call) shows it when stderr is a terminal or in a
Jupyter kernel, so logs, pipes and the tests stay clean; ``progress=False`` never shows it. The
environment variable ``GFIMU_PROGRESS=1`` shows it everywhere, ``GFIMU_PROGRESS=0`` nowhere.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any, TextIO, TypeVar

from gfimu._arrays import as_bool

T = TypeVar("T")

#: A status line appears only for a call that takes longer than this, s.
STATUS_DELAY = 2.0


def wanted(progress: object, name: str = "progress") -> bool:
    """Whether to show progress: ``progress`` (a bool), the terminal and ``GFIMU_PROGRESS``."""
    on = as_bool(progress, name)
    env = os.environ.get("GFIMU_PROGRESS", "").strip()
    if not on or env == "0":
        return False
    if env == "1":
        return True
    return _interactive(sys.stderr)


def _interactive(stream: TextIO | None) -> bool:
    if "ipykernel" in sys.modules:
        return True
    try:
        return bool(stream is not None and stream.isatty())
    except (AttributeError, ValueError):  # a closed or replaced stream
        return False


def bar(total: int, desc: str, on: bool, *, unit: str = "it") -> Any:
    """A tqdm bar of ``total`` steps (``None`` when ``on`` is false or tqdm is not installed)."""
    if not on:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=False)


class Status:
    """A one-line status with the time elapsed, ``"calibrate: fitting 37,500 samples ... 4 s"``,
    shown once the work has taken :data:`STATUS_DELAY` s, updated twice a second from a thread
    (the native calls run without the GIL) and erased at the end.

    Examples
    --------
    >>> from gfimu._progress import Status
    >>> with Status("working", on=False):
    ...     pass
    """

    def __init__(self, text: str, on: bool, *, delay: float | None = None, stream: TextIO | None = None):
        self._text = text
        self._on = on
        self._delay = STATUS_DELAY if delay is None else delay
        self._stream = stream
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._start = 0.0
        #: Whether the line was ever written (for tests).
        self.shown = False

    def __enter__(self) -> Status:
        self._start = time.monotonic()
        self._done = threading.Event()
        if self._on:
            self._thread = threading.Thread(target=self._run, name="gfimu-status", daemon=True)
            self._thread.start()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join()

    def run(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(*args, **kwargs)`` with the status shown while it runs."""
        with self:
            return fn(*args, **kwargs)

    def _run(self) -> None:
        # With no delay the first line is written at once (so that even a short call shows it).
        if self._delay > 0 and self._done.wait(self._delay):
            return
        stream = self._stream if self._stream is not None else sys.stderr
        width = 0
        try:
            while True:
                line = f"{self._text} ... {time.monotonic() - self._start:.0f} s"
                stream.write("\r" + line.ljust(width))
                stream.flush()
                width, self.shown = len(line), True
                if self._done.wait(0.5):
                    break
            stream.write("\r" + " " * width + "\r")
            stream.flush()
        except (OSError, ValueError):  # the stream went away: nothing more to show
            pass
