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
    Ctrl-C all the same. Follows ``__cause__`` and ``__context__``.
    """
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def interrupted_while_loading() -> None:
    """Ctrl-C while the modules load: end the ``teleop-design`` command with one line and
    status 130. In any other program (a library import) it returns, and the caller re-raises
    the ``KeyboardInterrupt``.

    Called from the ``except KeyboardInterrupt`` around the imports of ``teleop_design`` and
    of its command module, which load numpy and scipy for most of a second.
    """
    argv0 = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    orig = list(getattr(sys, "orig_argv", []))
    as_module = any(a == "-m" and b == "teleop_design" for a, b in zip(orig, orig[1:]))
    if argv0 == "teleop-design" or as_module:
        sys.stderr.write("teleop-design: interrupted\n")
        raise SystemExit(130) from None
