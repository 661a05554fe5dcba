"""Exceptions raised for input a user can get wrong.

Each subclasses the built-in type it refines, so callers may catch either the
specific class or the built-in one.
"""

from __future__ import annotations

import os
import sys

__all__ = ["TeleopError", "ParameterError", "ModelError", "ProblemFileError", "RequestError"]


class TeleopError(Exception):
    """Base class of every error teleop-design raises on purpose.

    Parameters
    ----------
    *args
        The message (as for any exception).
    key
        The input at fault, where the raiser knows it, in the library's dotted names: a
        parameter (``"slave.Km"``, ``"Km"`` for an effector), a gain (``"master.Kp"``), a
        channel setting (``"channel.T"``), a design entry (``"design.constraints.max_drag"``)
        or a keyword argument (``"count"``). ``None`` when the error concerns no single input.
        The command maps it to the problem-file key it names.
    """

    def __init__(self, *args: object, key: str | None = None) -> None:
        super().__init__(*args)
        self.key = key


class ParameterError(TeleopError, ValueError):
    """A physical parameter is unknown, non-finite, negative or makes the model improper."""


class ModelError(TeleopError, ValueError):
    """A model cannot be built from the requested structure (order, channel, gains)."""


class RequestError(TeleopError, ValueError):
    """An analysis request cannot be met (unknown gain, empty range, ...)."""


class ProblemFileError(TeleopError, ValueError):
    """A problem file is missing, malformed, or names an unknown key or a bad value.

    Parameters
    ----------
    path
        The file the problem was found in.
    key
        The dotted key at fault (``"params.master.K4"``), or ``None`` for file-level errors.
    message
        What is wrong.
    """

    def __init__(self, path: str, key: str | None, message: str) -> None:
        self.path = path
        self.message = message
        where = f"{path}: {key}" if key else path
        super().__init__(f"{where}: {message}", key=key)



def is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is Ctrl-C, or was raised because of it.

    An extension module whose initialisation is interrupted (scipy's pybind11 modules) raises
    ``ImportError: initialization failed`` from the ``KeyboardInterrupt``: the user pressed
    Ctrl-C all the same. Follows ``__cause__`` and ``__context__``. Some lose the interrupt
    altogether (numpy's C core, interrupted while it imports ``datetime``, raises
    ``ImportError: PyCapsule_Import could not import module "datetime"`` with no cause): for
    the command, a SIGINT recorded while it loads (:func:`watch_interrupts_while_loading`)
    counts too.
    """
    if _SIGINT_SEEN:
        return True
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


_SIGINT_SEEN: list[bool] = []


def _running_as_command() -> bool:
    argv0 = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    orig = list(getattr(sys, "orig_argv", []))
    as_module = any(a == "-m" and b == "teleop_design" for a, b in zip(orig, orig[1:]))
    return argv0 == "teleop-design" or as_module


def watch_interrupts_while_loading() -> None:
    """For the ``teleop-design`` command only (never a user's program): record every SIGINT
    (then raise ``KeyboardInterrupt`` as Python's own handler does), so that an interrupt an
    extension module's initialisation turns into an unrelated ``ImportError`` is still known
    (:func:`is_interrupt`). Installed where the package starts loading, before numpy, in the
    main thread, and only over Python's default handler."""
    import signal
    import threading

    if not _running_as_command() or threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return

    def record(signum: int, frame: object) -> None:
        _SIGINT_SEEN.append(True)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, record)


def interrupted_while_loading() -> None:
    """Ctrl-C while the modules load: end the ``teleop-design`` command with one line and
    status 130. In any other program (a library import) it returns, and the caller re-raises
    the ``KeyboardInterrupt``.

    Called from the ``except KeyboardInterrupt`` around the imports of ``teleop_design`` and
    of its command module, which load numpy and scipy for most of a second.
    """
    if _running_as_command():
        sys.stderr.write("teleop-design: interrupted\n")
        raise SystemExit(130) from None


watch_interrupts_while_loading()
