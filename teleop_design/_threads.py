"""One BLAS thread while teleop-design computes, whatever loaded numpy first.

Every matrix here is small (at most a few hundred rows). A multithreaded BLAS only adds
synchronisation to such calls, and on a machine busy with other work its threads wait for
cores: small eigenvalue problems then run tens of times slower (``benchmarks/bench_threads.py``
measures it). Setting ``OPENBLAS_NUM_THREADS`` helps only when it is set before the BLAS library
is loaded, which a user script that imports numpy first has already done. So the library's
entry points run under :func:`single_blas_thread`, which limits every loaded BLAS (OpenBLAS,
MKL, BLIS, through threadpoolctl) to one thread for the duration of the call and restores the
user's setting afterwards.

The limit is taken once, at the outermost call: nested entry points only count their depth
(thread-local), so the cost is one ``threadpoolctl`` limit (about 10 µs) per user call.
``TELEOP_DESIGN_BLAS_THREADS`` set to a positive integer changes the limit; ``0`` leaves the
BLAS alone.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = ["blas_thread_limit", "single_blas_thread", "with_single_blas_thread"]

F = TypeVar("F", bound=Callable[..., Any])

_ENV = "TELEOP_DESIGN_BLAS_THREADS"
_state = threading.local()
_lock = threading.Lock()
_controller: Any = None
_known: frozenset[str] = frozenset()


def blas_thread_limit() -> int | None:
    """The number of BLAS threads the library computes with (``None``: left as it is).

    ``TELEOP_DESIGN_BLAS_THREADS`` (a non-negative integer; ``0`` means leave the BLAS alone),
    else 1. A value that is not a non-negative integer is ignored (the default holds).
    """
    text = os.environ.get(_ENV, "").strip()
    if text.isdigit():
        n = int(text)
        return None if n == 0 else n
    return 1


_BLAS_MODULES = ("numpy", "scipy.linalg", "casadi", "clarabel")
"""Modules that load a BLAS of their own when imported (numpy and scipy ship separate ones)."""


def _loaded_blas() -> frozenset[str]:
    """Which of :data:`_BLAS_MODULES` are imported now (a dictionary look-up each)."""
    import sys

    return frozenset(name for name in _BLAS_MODULES if name in sys.modules)


def _get_controller() -> Any:
    """A threadpoolctl controller over the BLAS libraries loaded now, made anew when a module
    that brings its own BLAS has been imported since the last one."""
    global _controller, _known
    known = _loaded_blas()
    if _controller is None or known != _known:
        with _lock:
            from threadpoolctl import ThreadpoolController

            _controller, _known = ThreadpoolController(), known
    return _controller


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with every loaded BLAS limited to :func:`blas_thread_limit` threads.

    Re-entrant: only the outermost use in a thread sets the limit, and it restores the
    previous thread counts when it exits (also on an exception).
    """
    depth = getattr(_state, "depth", 0)
    limit = blas_thread_limit() if depth == 0 else None
    _state.depth = depth + 1
    try:
        if limit is None:
            yield
        else:
            with _get_controller().limit(limits=limit, user_api="blas"):
                yield
    finally:
        _state.depth = depth


def with_single_blas_thread(fn: F) -> F:
    """Decorate a computing entry point so that it runs under :func:`single_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
