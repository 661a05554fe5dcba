"""The ``teleop-design`` command: parse the command line, call the library, print the result.

Subcommands::

    teleop-design analyze PROBLEM.toml [--json]
    teleop-design locus PROBLEM.toml [--vary NAME] [--from A] [--to B] [--plot FILE] [--json]
    teleop-design impedance PROBLEM.toml [--omega MIN MAX] [--plot FILE] [--json]
    teleop-design pareto PROBLEM.toml [--method M] [--points N] [--workers N] [--json]
                         [--csv FILE] [--plot FILE]
    teleop-design design [PROBLEM.toml] [--max-drag B] [--method M] [--points N] [--workers N]
                         [--json] [--report DIR]
    teleop-design study STUDY.toml [--out DIR] [--workers N] [--scheduler ADDRESS] [--fresh]
                        [--json]
    teleop-design reproduce [--out DIR]

The package: :mod:`~teleop_design.cli.parser` (the options), one module per command or family
(:mod:`~teleop_design.cli.analyze`, :mod:`~teleop_design.cli.locus`,
:mod:`~teleop_design.cli.impedance`, :mod:`~teleop_design.cli.design`,
:mod:`~teleop_design.cli.reproduce`: each calls the library and builds a JSON-ready report),
:mod:`~teleop_design.cli.output` (text, JSON and CSV; files written safely) and
:mod:`~teleop_design.cli.problem` (the problem file read, errors named by their file key).
The numbers all come from the library.

Exit status: 0 on success, 2 for bad input (a missing or malformed file, an unknown key, an
invalid value or one outside its range, an impossible request), reported as one line on
stderr::

    teleop-design: error: FILE: KEY: message

where KEY is the problem-file key at fault (``params.slave.Km``, ``gains.master.Kp``,
``channel.T``) or the option (``--workers``) also when the analysis finds the fault. A design
request that cannot be met is bad input too: an infeasible problem (``pareto``, ``design``;
the message names the binding constraint) and a ``--max-drag`` below every drag on the front
exit with status 2, after printing what was found (the JSON object under ``--json``); a
failed method exits with 4. ``design`` exits with status 1 when it recommends gains that fail
the independent verification (the output lists why). 130 when interrupted (Ctrl-C, at any
moment: ``teleop-design: interrupted``). Any other exception is a bug: one line
``teleop-design: internal error: TYPE: message`` and status 3; ``--debug`` shows its
traceback. Warnings of the numerical libraries (numpy, scipy, CasADi) are captured and not
printed (``--debug`` prints them).
"""

from __future__ import annotations

try:  # the imports take most of a second (numpy, scipy): Ctrl-C then is an interruption
    import contextlib
    import errno
    import io
    import os
    import sys
    import traceback
    import warnings
    from collections.abc import Iterator, Sequence

    from .._interrupt import kept_interrupt
    from .._threads import single_blas_thread
    from ..errors import ProblemFileError, TeleopError, is_interrupt
    from ..ranges import beyond_ranges
    from .names import EXIT_METHOD_FAILED, PROG
    from .parser import UsageError, build_parser
except (KeyboardInterrupt, ImportError) as _exc:  # ImportError: an interrupted module init
    from ..errors import interrupted_while_loading, is_interrupt

    if is_interrupt(_exc):
        interrupted_while_loading()
    raise

__all__ = ["EXIT_METHOD_FAILED", "EXIT_STATUS", "LAST_CAPTURED", "main"]

EXIT_STATUS = {
    "done": 0, "not_verified": 1, "bad_input": 2, "internal_error": 3,
    "method_failed": EXIT_METHOD_FAILED,
    "interrupted": 130,
}
"""The exit statuses of ``teleop-design`` (see the module docstring)."""


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _error_line(exc: TeleopError) -> str:
    """The one line a :class:`TeleopError` is reported as (its file key where a problem file
    was loaded)."""
    from .problem import blame, loaded

    problem = loaded().get()
    if problem is not None and not isinstance(exc, ProblemFileError):
        exc = blame(problem, exc, None)
    return f"{PROG}: error: {_one_line(str(exc))}"


@contextlib.contextmanager
def _quiet(debug: bool) -> Iterator[list[str]]:
    """Capture the warnings and the stray stderr output (CasADi's) of a command.

    Yields the list the captured text goes to; under ``debug`` it is printed on stderr at the
    end (before any error), otherwise dropped.
    """
    captured: list[str] = []
    stream, buffer = sys.stderr, io.StringIO()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sys.stderr = buffer
        try:
            yield captured
        finally:
            sys.stderr = stream
            captured.extend(f"{w.category.__name__}: {w.message}" for w in caught)
            captured.extend(line for line in buffer.getvalue().splitlines() if line.strip())
            LAST_CAPTURED[:] = captured
            if debug:
                for line in captured:
                    stream.write(f"{PROG}: captured: {line}\n")


LAST_CAPTURED: list[str] = []
"""The warnings and stray library output the last :func:`main` captured (for tests)."""


def _wants_debug(argv: Sequence[str]) -> bool:
    args = list(argv)
    if "--" in args:
        args = args[: args.index("--")]
    return "--debug" in args


def _internal_error(exc: BaseException, debug: bool) -> int:
    """Report a bug in one line (the traceback under ``--debug``); exit status 3."""
    text = _one_line(str(exc))
    text = text if len(text) <= 300 else text[:297] + "..."
    if debug:
        traceback.print_exception(exc)
    hint = "" if debug else " (run with --debug for the traceback)"
    print(f"{PROG}: internal error: {type(exc).__name__}: {text}{hint}", file=sys.stderr)
    return EXIT_STATUS["internal_error"]


def _emit(buffer: io.StringIO) -> None:
    sys.stdout.write(buffer.getvalue())
    sys.stdout.flush()  # a full disk or a closed pipe shows here, not at exit


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``teleop-design`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    0 on success (and for ``--help``/``--version``), 1 when ``design`` recommends gains that
    fail verification, 2 for bad input (one line on stderr), 3 for an internal error (one
    line; the traceback with ``--debug``), 130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = _wants_debug(argv)
    stderr = sys.stderr
    LAST_CAPTURED.clear()
    token = None
    try:
        parser = build_parser()  # imports no numerics: --help and --version stay fast
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return exc.code if isinstance(exc.code, int) else 0
        from .problem import loaded

        token = loaded().set(None)
        args.stderr = stderr
        # every value from the user is checked as it is loaded (_load); what the analyses
        # build from it (a locus along a parameter to infinity) may leave the ranges
        # the command writes to a buffer: a Ctrl-C that a compiled solver swallowed (kept by
        # kept_interrupt, raised when the command returns) ends it with no output
        buffer = io.StringIO()
        try:
            with _quiet(debug), beyond_ranges(), single_blas_thread(), kept_interrupt():
                status = int(args.func(args, buffer))
        except KeyboardInterrupt:
            raise
        except BaseException:
            _emit(buffer)  # what it wrote before an error (a front before "infeasible")
            raise
        _emit(buffer)
        return status
    except UsageError as exc:
        print(f"{PROG}: error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_STATUS["bad_input"]
    except TeleopError as exc:
        if debug:
            traceback.print_exc()
        print(_error_line(exc), file=sys.stderr)
        return int(getattr(exc, "exit_status", EXIT_STATUS["bad_input"]))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_STATUS["interrupted"]
    except BrokenPipeError:  # the reader went away (``| head``): not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG):
            return _internal_error(exc, debug)
        # the output could not be written (a full disk, a quota): the user's to mend; what is
        # left in the buffer goes nowhere, so that the exit does not fail on it again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        print(f"{PROG}: error: cannot write the output: {exc.strerror}", file=sys.stderr)
        return EXIT_STATUS["bad_input"]
    except Exception as exc:  # a bug: one line, never status 1 (that is "not verified")
        if is_interrupt(exc):  # a module loaded late (CasADi) whose initialisation Ctrl-C cut
            print(f"{PROG}: interrupted", file=sys.stderr)
            return EXIT_STATUS["interrupted"]
        return _internal_error(exc, debug)
    finally:
        if token is not None:
            from .problem import loaded

            loaded().reset(token)





def __getattr__(name: str) -> object:
    """The command modules (``cli.design``, ``cli.output``, ...) on first use: importing the
    package for ``--help`` loads none of them."""
    if name in ("analyze", "design", "files", "impedance", "locus", "output", "problem",
                "reproduce"):
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
