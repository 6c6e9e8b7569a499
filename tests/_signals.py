"""Children started as a terminal starts them."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """``preexec_fn`` for a child that Ctrl-C must reach: SIGINT at its default disposition.

    A shell that runs the tests as a background job starts them with SIGINT ignored, and a
    child inherits that; Python then installs no KeyboardInterrupt handler and SIGINT does
    nothing.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
