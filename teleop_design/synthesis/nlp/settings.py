"""The nlp method's settings (:class:`NlpSettings`) and its fixed numerical constants."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import RequestError

__all__ = ["NlpSettings"]


@dataclass(frozen=True)
class NlpSettings:
    """How the nlp method searches (the defaults are the method's; every front and test is
    computed with them).

    Attributes
    ----------
    rounds
        Verification rounds per level: solve, check exactly, add what failed, solve again.
    starts
        Starts of each single-objective solve: the given start and ``starts − 1`` random ones.
    delay_fractions
        Delays (fractions of ``delay_max``) at which stability is imposed from the start.
    track
        Rightmost roots (conjugates counted) of each case considered for tracking at the start.
    seed_nodes
        Chebyshev nodes at most for the roots tracked from the start: they resolve every root
        with ``|s| τ <= 42`` (2100 rad/s at 20 ms), where the roots that can bind are; a long
        delay otherwise asks for hundreds of nodes for roots far to the left (the check finds
        any root the seeds miss, with the full rule).
    relevant
        Roots tracked from the start: the rightmost, and those with ``Re s > −relevant ω_r``.
    probe_levels
        Where the probes of a problem of three or more variables sit: the ε of the level at
        these fractions of the levels sorted by ε (the levels are spread evenly along the
        front).
    probe_starts
        Random starts at each probe level.
    improve_rel
        A re-solved level replaces its point when its first objective is better by more than
        this (relative) and it passes the check.
    """

    rounds: int = 4
    starts: int = 3
    delay_fractions: tuple[float, ...] = (0.5, 1.0)
    track: int = 6
    seed_nodes: int = 60
    relevant: float = 0.5
    probe_levels: tuple[float, ...] = (0.25, 0.5, 0.75)
    probe_starts: int = 4
    improve_rel: float = 1e-6

    def __post_init__(self) -> None:
        def bad(name: str, what: str) -> RequestError:
            return RequestError(f"NlpSettings.{name} must be {what}, got "
                                f"{getattr(self, name)!r}", key=name)

        for name, low in (("rounds", 1), ("starts", 1), ("track", 1), ("seed_nodes", 2),
                          ("probe_starts", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise bad(name, f"an integer of at least {low}")
        for name, lo, hi, closed in (("delay_fractions", 0.0, 1.0, False),
                                     ("probe_levels", 0.0, 1.0, True)):
            v = getattr(self, name)
            if not isinstance(v, tuple) or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    and (lo <= x if closed else lo < x) and x <= hi for x in v):
                raise bad(name, f"a tuple of numbers in {'[' if closed else '('}{lo:g}, {hi:g}]")
        for name in ("relevant", "improve_rel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):
                raise bad(name, "a finite number >= 0")


DEFAULT = NlpSettings()

MARGIN = 1e-6  # back-off on the scaled roots: Re z <= −1e-6 (|s| ≈ ω_r)
SMOOTH_BACKOFF = 1e-7  # relative back-off of max_drag, max_mass
FLOOR = 1e-3  # ω_r >= FLOOR · ‖A‖
BRANCH = 1e-6  # |wᴴ M'(s) v| <= BRANCH ‖M'(s)‖: a double root
SLOTS = 4  # root slots of a case at least
PULL = 1.0  # a multiplier above this on a far root's equations: it held the solution
APART = 1e-2  # tracked roots of one case keep |s_i − s_j| >= APART · mean ω_r
IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "show_eval_warnings": False,  # a NaN evaluation is IPOPT's Invalid_Number_Detected, reported
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-6,
    "ipopt.constr_viol_tol": 1e-9,
    "ipopt.acceptable_constr_viol_tol": 1e-9,
    "ipopt.max_iter": 100,
    "ipopt.mu_strategy": "adaptive",
}
OK_STATUS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
