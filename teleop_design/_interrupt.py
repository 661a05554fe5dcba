"""Ctrl-C that a compiled solver swallows is kept and passed on after the call.

A SIGINT arriving while CasADi runs IPOPT reaches Python's handler from inside the solver
(CasADi checks for signals while it evaluates the problem's functions); the
``KeyboardInterrupt`` raised there is caught by CasADi and the solve goes on or stops with some
status, so the user's Ctrl-C would be lost. :func:`kept_interrupt` wraps the SIGINT handler for
the duration of such a call, records that it ran, and raises ``KeyboardInterrupt`` when the
call returns.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["kept_interrupt"]


@contextmanager
def kept_interrupt() -> Iterator[None]:
    """Run the body with Ctrl-C recorded; raise ``KeyboardInterrupt`` after it if one came.

    Only in the main thread (where Python runs signal handlers); elsewhere, and where SIGINT
    is ignored, the body runs as it is. The previous handler still runs at the signal (the
    default one raises ``KeyboardInterrupt`` into the body), and is restored after.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN or previous is None:
        yield
        return
    hit: list[bool] = []

    def handler(signum: int, frame: Any) -> None:
        hit.append(True)
        if callable(previous):
            previous(signum, frame)
        else:  # SIG_DFL: what Python's own handler does
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:
        raise KeyboardInterrupt
