"""Child processes a test stops with Ctrl-C."""

from __future__ import annotations

import signal


def interruptible() -> None:
    """``preexec_fn`` of a child process a test stops with Ctrl-C (SIGINT): a test run started in the
    background inherits SIGINT ignored, and a Python started with it ignored never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
