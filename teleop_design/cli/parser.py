"""The argument parser of ``teleop-design``: every subcommand, option and help text."""

from __future__ import annotations

import argparse
import textwrap
from typing import Any, NoReturn

from .. import __version__
from .names import DEFAULT_DESIGN, MANIFEST, PLOT_SUFFIXES, PROG

__all__ = ["UsageError", "build_parser"]

_EPILOG = """\
examples:
  teleop-design analyze problems/fig4a.toml
  teleop-design analyze problems/fig4a.toml --json
  teleop-design locus problems/fig4a.toml --vary Kp --to inf
  teleop-design locus problems/fig7a.toml --vary master.Kp --from 0 --to 5e4 --plot locus.png
  teleop-design locus problems/fig7a.toml --vary slave.Ke --json
  teleop-design pareto problems/design_default.toml --method grid --points 9 --plot front.png
  teleop-design design
  teleop-design design problems/design_default.toml --max-drag 120 --report design-out
  teleop-design study problems/study_delay.toml --workers 2
  teleop-design reproduce --out reproduce-out

Units are SI: gains Kp in V/m, Kf in V/N, Kd in V·s/m; poles in rad/s.
Bad input, an infeasible design problem or an unreachable --max-drag exits with status 2 and
one line on stderr: FILE: KEY: message. design exits with 1 when its gains fail verification.
"""



class UsageError(Exception):
    """An argparse error, turned into one line by :func:`main`."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")



def _command(module: str, name: str) -> Any:
    """The function ``name`` of the command module ``module``, imported when the command runs
    (building the parser, for ``--help``, imports no numerics)."""

    def run(args: argparse.Namespace, out: Any) -> int:
        import importlib

        return int(getattr(importlib.import_module(f"{__package__}.{module}"), name)(args, out))

    run.__name__ = run.__qualname__ = f"{module}.{name}"
    return run


def _wrap(text: str) -> str:
    return textwrap.fill(text, 88)


def _design_arguments(p: argparse.ArgumentParser) -> None:
    from ..synthesis.methods import METHODS

    p.add_argument("--method", choices=METHODS,
                   help="design method (default: the file's design.method)")
    p.add_argument("--points", type=_int_arg, metavar="N",
                   help="points on the front, 2 to 500 (default: the file's design.points)")
    p.add_argument("--workers", type=_int_arg, metavar="N",
                   help="evaluate candidates in N processes, 1 to 256 (default: the cores "
                   "available; the nlp method's checker; the front does not depend on it)")
    _json_option(p)


def _int_arg(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``teleop-design`` (errors raise instead of exiting)."""
    parser = _Parser(
        prog=PROG,
        description=_wrap(
            "Design and analyse the controller (Kp, Kf, Kd) of a force-reflecting "
            "teleoperator from a problem file (TOML)."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument(
        "--debug", action="store_true",
        help="on an error, print the traceback, and print the numerical libraries' warnings",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add = sub.add_parser

    def add_parser(name: str, **kw: Any) -> argparse.ArgumentParser:
        p = _add(name, **kw)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="as teleop-design --debug")
        return p

    sub.add_parser = add_parser  # type: ignore[method-assign]

    _add_analyze(sub)
    _add_locus(sub)
    _add_impedance(sub)
    _add_pareto(sub)
    _add_design(sub)
    _add_study(sub)
    _add_reproduce(sub)
    return parser


def _json_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _plot_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--plot", metavar="FILE",
        help=f"{what} to FILE ({', '.join(PLOT_SUFFIXES)}; an existing file only if "
        "teleop-design wrote it)",
    )

def _add_analyze(sub: Any) -> None:
    """The ``analyze`` subcommand."""
    p = sub.add_parser(
        "analyze",
        help="the closed loop at the file's gains: model, poles, stability",
        description=_wrap(
            "Print the closed-loop model of PROBLEM.toml at its gains (missing gains "
            "are 0), its poles in rad/s with damping ratios, its spectral abscissa and whether "
            "it is stable."
        ),
        epilog="example:\n  teleop-design analyze problems/fig4a.toml --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file")
    _json_option(p)
    p.set_defaults(func=_command("analyze", "run"))


def _add_locus(sub: Any) -> None:
    """The ``locus`` subcommand."""
    p = sub.add_parser(
        "locus",
        help="root locus along one gain or parameter, with exact stability limits",
        description=_wrap(
            "Follow the closed-loop poles of PROBLEM.toml as one gain or Table 1 "
            "parameter varies (the others fixed as in the file), and report every "
            "imaginary-axis crossing exactly, with its frequency and direction, and the stable "
            "intervals. Without --vary, the file's [locus] table says what varies and over "
            "which range; its range also applies when --vary names the same quantity. "
            "--from and --to override it."
        ),
        epilog="examples:\n"
        "  teleop-design locus problems/fig4a.toml --vary Kp --from 0 --to inf\n"
        "  teleop-design locus problems/fig7a.toml --vary master.Kp --plot fig7.png\n"
        "  teleop-design locus problems/fig7a.toml --vary slave.Ke --json\n"
        "  teleop-design locus problems/fig4a.toml --vary Kp --from=-1e4   (negative: use '=')",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file")
    p.add_argument(
        "--vary", metavar="NAME",
        help="what varies: a gain (Kp, Kf, Kd for an effector; master.Kp, slave.Kf, ... for a "
        "teleoperator, where Kp ties both sides) or a Table 1 parameter (K4, M5, slave.Ke, ...)",
    )
    p.add_argument("--from", dest="low", metavar="A", help="start of the range (default 0)")
    p.add_argument("--to", dest="high", metavar="B", help="end of the range, or 'inf' (default inf)")
    _plot_option(p, "also draw the locus")
    _json_option(p)
    p.set_defaults(func=_command("locus", "run"))


def _add_impedance(sub: Any) -> None:
    """The ``impedance`` subcommand."""
    p = sub.add_parser(
        "impedance",
        help="free-space impedance and hybrid two-port parameters over frequency",
        description=_wrap(
            "Compute the operator's free-space dynamic stiffness Z = F_h/x_h and Hannaford's "
            "hybrid parameters h11 (input impedance), h12 (force reflection), h21 (motion "
            "tracking) and h22 (output admittance) of the teleoperator in PROBLEM.toml over "
            "frequency, exact delays included, and Llewellyn's absolute-stability test; "
            "--plot draws their Bode plots beside the ideal values."
        ),
        epilog="examples:\n  teleop-design impedance problems/design_default.toml --plot impedance.png\n"
        "  teleop-design impedance problems/design_default.toml --omega 0.1 1e4 --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file (a teleoperator)")
    p.add_argument("--omega", nargs=2, metavar=("MIN", "MAX"),
                   help="frequency range in rad/s, 0 < MIN < MAX (default: the loop's own, from "
                   "a hundredth of its slowest pole to a hundred times its fastest)")
    _plot_option(p, "draw the Bode plots")
    _json_option(p)
    p.set_defaults(func=_command("impedance", "run"))


def _add_pareto(sub: Any) -> None:
    """The ``pareto`` subcommand."""
    p = sub.add_parser(
        "pareto",
        help="the Pareto front of stiffness against slew drag of a [design] problem",
        description=_wrap(
            "Compute the Pareto front of the [design] problem in PROBLEM.toml: the "
            "non-dominated designs trading intersystem stiffness (N/m) against slew drag "
            "(N·s/m), each meeting every constraint of the problem in every scenario "
            "(re-evaluated exactly), with the constraint values and which are active, and the "
            "front's hypervolume. Progress goes to stderr (never under --json): a bar on a "
            "terminal, elsewhere a line per quarter once the run has lasted 3 s. Exit status: 0 a front was found; 2 bad input, or an "
            "infeasible problem (the request cannot be met; the binding constraint is named); "
            "3 an internal error; 4 the method failed (none of the designs it proposed is "
            "feasible, which says nothing about the problem: try --method grid)."
        ),
        epilog="examples:\n"
        "  teleop-design pareto problems/design_default.toml\n"
        "  teleop-design pareto problems/design_default.toml --method grid --points 9 "
        "--csv front.csv --plot front.png\n"
        "  teleop-design pareto problems/design_default.toml --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file with a [design] table")
    _design_arguments(p)
    p.add_argument("--csv", metavar="FILE", help="also write the front as CSV: names in the first row, units in the second (an "
                   "existing file only if teleop-design wrote it)")
    _plot_option(p, "also draw the front")
    p.set_defaults(func=_command("design", "run_pareto"))


def _add_design(sub: Any) -> None:
    """The ``design`` subcommand."""
    p = sub.add_parser(
        "design",
        help="recommended gains on the Pareto front, verified independently",
        description=_wrap(
            "Design the controller: compute the Pareto front of PROBLEM.toml's [design] "
            "problem, recommend its knee (the point nearest the ideal corner where the front "
            "has no knee; or, with --max-drag, the stiffest design whose slew drag is at most "
            "B N·s/m), and verify the recommendation independently of the "
            "optimizer: exact-delay roots, every constraint, margins, contact range, and two "
            "simulations (the operator slewing the master; the slave striking a stiff wall). "
            "Where the recommendation fails that verification, the nearest front point that "
            "passes is recommended instead, and the reason the first was rejected is given. "
            "Without PROBLEM.toml the paper's teleoperator under 2 ms of channel delay is "
            "designed, and its defaults are printed. Progress goes to stderr as for pareto. "
            "--report DIR writes a Markdown report "
            "with figures; files in DIR that teleop-design did not write are never "
            "overwritten. Exit status: 0 verified; 1 recommended but not verified (the "
            "issues are listed); 2 bad input, an infeasible problem (the request cannot be "
            "met; the binding constraint is named) or a --max-drag no design on the front "
            "meets; 3 an internal error; 4 the method failed (none of the designs it proposed "
            "is feasible, which says nothing about the problem: try --method grid)."
        ),
        epilog="examples:\n"
        "  teleop-design design\n"
        "  teleop-design design problems/design_default.toml --max-drag 120\n"
        "  teleop-design design problems/design_default.toml --report design-out --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", nargs="?", default=None,
                   help=f"problem file with a [design] table (default: the packaged {DEFAULT_DESIGN})")
    p.add_argument("--max-drag", metavar="B",
                   help="recommend the stiffest design with slew drag <= B N·s/m (default: the knee)")
    _design_arguments(p)
    p.add_argument("--report", metavar="DIR",
                   help="write report.md and its figures (PNG) to DIR (created if needed)")
    p.set_defaults(func=_command("design", "run_design"))


def _add_reproduce(sub: Any) -> None:
    """The ``reproduce`` subcommand."""
    p = sub.add_parser(
        "reproduce",
        help="write the paper's figures and a report comparing its numbers",
        description=_wrap(
            "Write Figures 4, 5, 7, 8 and 9 of the paper (parts A and B, PNG) and a "
            "Markdown report setting each of the paper's numbers beside the computed one. DIR is "
            f"created if needed. Files in DIR that teleop-design did not write are never deleted "
            f"or overwritten (the run stops instead); its own earlier outputs, listed in "
            f"DIR/{MANIFEST}, are overwritten."
        ),
        epilog="example:\n  teleop-design reproduce --out reproduce-out",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", metavar="DIR", default="reproduce-out",
                   help="output directory (default: reproduce-out)")
    p.set_defaults(func=_command("reproduce", "run"))


def _add_study(sub: Any) -> None:
    """The ``study`` subcommand."""
    p = sub.add_parser(
        "study",
        help="one design problem over a grid of delays, parameters and scenario sets",
        description=_wrap(
            "Run the design problem a study file names over every combination of its "
            "[conditions] (the channel delay, any parameter of either side, scenario sets) and "
            "write the design map into the output directory: per condition the Pareto front, "
            "its knee and the stiffest design under the study's max_drag, as JSON "
            "(conditions/*.json, map.json), CSV (map.csv) and a plot of the achievable "
            "stiffness against the delay (map.png). Each finished condition is kept as it "
            "arrives: a second run of the same study computes only what is missing (resume "
            "after Ctrl-C or a crash); a directory of another study or of other files is "
            "never written into. Conditions run on --workers local processes, or on a Dask "
            "cluster with --scheduler (pip install \"teleop-design[cluster]\"); a condition "
            "whose worker dies is run again. Exit status: 0 done; 2 bad input (one line: "
            "FILE: KEY: message); 4 a condition's worker died on every try."
        ),
        epilog="examples:\n"
        "  teleop-design study problems/study_delay.toml\n"
        "  teleop-design study problems/study_delay.toml --workers 2 --out study-out\n"
        "  teleop-design study problems/study_delay.toml --scheduler tcp://10.0.0.5:8786",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("study", metavar="STUDY.toml", help="study file")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default: the study file's out, else "
                   "STUDY-out beside it)")
    p.add_argument("--workers", type=_int_arg, metavar="N",
                   help="local processes, 1 to 256 (default: the cores available)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on the Dask cluster of this scheduler (tcp://host:8786)")
    p.add_argument("--fresh", action="store_true",
                   help="recompute every condition, replacing this study's kept results")
    _json_option(p)
    p.set_defaults(func=_command("study", "run"))
