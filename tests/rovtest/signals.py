"""Children that take Ctrl+C as a terminal's foreground job would.

A test run started in the background (``cmd &`` in a script) inherits SIGINT ignored, and a
child keeps that through exec: Python then never raises KeyboardInterrupt in it, and a test of
Ctrl+C would see the child ignore the signal.  Pass :func:`default_sigint` as ``preexec_fn``.
"""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """In the child, before exec: SIGINT back to its default, so Python handles it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def new_session_with_default_sigint() -> None:
    """:func:`default_sigint` in a session (and process group) of the child's own, so that
    ``os.killpg`` reaches it and its workers as a terminal's Ctrl+C does."""
    import os

    os.setsid()
    default_sigint()
