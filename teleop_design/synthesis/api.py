"""The design in one call: the front, the recommended design on it, and its verification.

:func:`design` takes a problem file, a loaded :class:`~teleop_design.problem_file.Problem`, a
plain dict with the structure of the TOML, or a :class:`~teleop_design.synthesis.spec.DesignSpec`,
and runs the stages the command runs: the Pareto front
(:func:`~teleop_design.synthesis.front.pareto_front`), its refinement where the recommendation
lies (:func:`~teleop_design.synthesis.recommend.refine_front`), the recommendation
(:func:`~teleop_design.synthesis.recommend.recommend`) and its independent verification
(:func:`~teleop_design.synthesis.verification.verify`, then
:func:`~teleop_design.synthesis.verification.nearest_verified` where it fails).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._args import check_instance
from .._threads import with_single_blas_thread
from ..errors import ProblemFileError, RequestError
from . import verification as _verification
from .recommend import Recommendation, check_drag, recommend, refine_front
from .result import Front
from .spec import DesignSpec
from .verification import Verification, check_simulate_s

if TYPE_CHECKING:
    from ..problem_file import Problem
    from .base import Progress

__all__ = ["DesignResult", "design", "STAGES", "design_spec"]

STAGES = ("front", "refine", "recommend", "verify", "nearest")
"""The stages of :func:`design`, in order, as ``on_stage`` names them (``"nearest"`` only
where the recommendation failed its verification)."""


@dataclass(frozen=True)
class DesignResult:
    """A front, the design recommended on it, and that design's independent verification.

    ``verification`` is ``None`` when nothing was recommended (see ``recommendation.status``).
    ``spec`` is the problem designed; ``problem`` the problem file it came from (``None`` when
    :func:`design` was given a :class:`~teleop_design.synthesis.spec.DesignSpec`).
    """

    front: Front
    recommendation: Recommendation
    verification: Verification | None
    spec: DesignSpec | None = None
    problem: Problem | None = None

    @property
    def sample_period(self) -> float | None:
        """The recommended design's sample period, s, on a front over the sample period
        (the design is verified with the controller at it); ``None`` otherwise."""
        p = self.recommendation.point
        return None if p is None else p.sample_period

    @property
    def sample_rate(self) -> float | None:
        """The recommended design's sample rate ``1 / sample_period``, Hz, on a front over the
        sample period; ``None`` otherwise."""
        Ts = self.sample_period
        return None if Ts is None else 1.0 / Ts

    @property
    def verified_spec(self) -> DesignSpec | None:
        """The problem the recommendation was verified on: :attr:`spec`, or on a front over
        the sample period, :attr:`spec` with the controller at the recommended period."""
        p = self.recommendation.point
        if self.spec is None or p is None:
            return self.spec
        return _verification.point_spec(self.spec, p)

    @property
    def verified(self) -> bool:
        """Whether a design was recommended and passed every check."""
        return self.verification is not None and self.verification.verified

    @property
    def gains(self) -> dict[str, float] | None:
        """The recommended gains keyed like ``"master.Kp"`` (V/m, V/N, V·s/m), ``None``
        without a recommendation."""
        v = self.verification
        return None if v is None else {k: float(x) for k, x in v.gains.items()}

    @property
    def intersystem_stiffness(self) -> float | None:
        """``k_is`` of the recommended design, N/m (``None`` without one)."""
        v = self.verification
        return None if v is None else float(v.intersystem_stiffness)

    @property
    def drag(self) -> float | None:
        """Slew drag ``b_fs`` of the recommended design, N·s/m (``None`` without one)."""
        v = self.verification
        return None if v is None else float(v.drag)


@with_single_blas_thread
def design(
    problem: str | os.PathLike[str] | Problem | Mapping[str, Any] | DesignSpec,
    *,
    method: str | None = None,
    points: int | None = None,
    max_drag: float | None = None,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
    simulate_s: float | None = None,
    with_margins: bool = True,
    workers: int = 1,
    refine: bool = True,
    on_stage: Callable[[str], None] | None = None,
) -> DesignResult:
    """The Pareto front of a problem, the recommended design on it, and its verification.

    Where the problem's sample period is a design variable the front is stiffness against
    sample rate (:mod:`~teleop_design.synthesis.rate`) and the recommendation is verified with
    the controller at its own period (:attr:`DesignResult.sample_period`).

    Where the first choice fails its verification, the nearest front point that passes is
    recommended instead (:func:`~teleop_design.synthesis.verification.nearest_verified`, status
    ``NEAREST_VERIFIED``).

    Parameters
    ----------
    problem
        A problem file (a path), a :class:`~teleop_design.problem_file.Problem`, a dict with
        the structure of the TOML (``{"system": {...}, "channel": {...}, "design": {...}}``),
        or a :class:`~teleop_design.synthesis.spec.DesignSpec`.
    method, points
        Override the problem's ``design.method`` and ``design.points``.
    max_drag
        Recommend the stiffest design with a slew drag of at most this, N·s/m (default: the
        knee).
    progress
        Called with the fraction done of the front (0 to 1).
    rng
        Random generator for methods that draw starting points.
    simulate_s, with_margins
        See :func:`~teleop_design.synthesis.verification.verify`.
    workers
        Processes (1 to 256): the front's method (:func:`~teleop_design.synthesis.front.pareto_front`)
        and the verification (:func:`~teleop_design.synthesis.verification.verify`: the
        margins and the slew beside the contact range and the wall strike) use them.
    refine
        Add front points where the recommendation lies until it stops moving
        (:func:`~teleop_design.synthesis.recommend.refine_front`), so that it does not depend on
        ``points`` (not on a front over the sample period, whose points are its periods).
    on_stage
        Called with each stage's name as it starts (:data:`STAGES`).

    Returns
    -------
    DesignResult
        An infeasible problem or a failed method is an outcome: ``front.status`` says which,
        ``recommendation.status`` is ``NO_DESIGN`` and ``verification`` is ``None``.

    Raises
    ------
    RequestError
        ``problem`` of another type, a bad ``max_drag``, ``method``, ``points``, ``workers``,
        ``simulate_s`` or ``on_stage``.
    ProblemFileError
        A problem file or dict that does not parse, or has no ``[design]`` table.
    """
    from .front import pareto_front  # the sweep and its methods are loaded on first use

    spec, prob = design_spec(problem)
    max_drag = check_drag(max_drag)  # before the (slow) front
    if simulate_s is not None:
        check_simulate_s(simulate_s)
    if on_stage is not None and not callable(on_stage):
        raise RequestError(f"on_stage must be callable, got {type(on_stage).__name__}",
                           key="on_stage")

    def stage(name: str) -> None:
        if on_stage is not None:
            on_stage(name)

    stage("front")
    front = pareto_front(spec, method=method, points=points, progress=progress, rng=rng,
                         workers=workers)
    if refine and spec.sample_period is None:  # a front over Ts has no drag levels to add
        stage("refine")
        front = refine_front(front, spec, max_drag=max_drag, rng=rng, workers=workers)
    stage("recommend")
    rec = recommend(front, spec, max_drag=max_drag)
    ver = None
    if rec.point is not None:
        stage("verify")
        ver = _verification.verify(_verification.point_spec(spec, rec.point), rec.point.gains,
                                   simulate_s=simulate_s, with_margins=with_margins,
                                   workers=workers)
        if not ver.verified:
            stage("nearest")
            rec, ver = _verification.nearest_verified(front, spec, rec, ver,
                                                      simulate_s=simulate_s,
                                                      with_margins=with_margins,
                                                      workers=workers)
    return DesignResult(front, rec, ver, spec, prob)


def design_spec(problem: object) -> tuple[DesignSpec, Problem | None]:
    """The design problem of what :func:`design` accepts, and the problem file it came from.

    Raises
    ------
    RequestError
        ``problem`` is none of a path, a Problem, a dict or a DesignSpec (key ``"problem"``).
    ProblemFileError
        It does not parse, or has no ``[design]`` table.
    """
    from ..problem_file import Problem, load_problem, parse_design, problem_from_dict

    if isinstance(problem, DesignSpec):
        return problem, None
    if isinstance(problem, (str, os.PathLike)):
        prob = load_problem(problem)
    elif isinstance(problem, Mapping):
        prob = problem_from_dict(problem, "<dict>")
    else:
        check_instance(problem, Problem, "problem",
                       "a problem file path, a Problem, a dict or a DesignSpec")
        prob = problem  # type: ignore[assignment]
    if prob.design is None:
        raise ProblemFileError(prob.source, "design",
                               "has no [design] table (variables, constraints, ...)")
    return parse_design(prob.design, prob.system, prob.gains, prob.source), prob
