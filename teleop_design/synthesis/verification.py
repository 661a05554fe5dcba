"""The independent verification of one design, and the fallback to the nearest point that passes.

:func:`verify` checks gains with nothing an optimizer computed:

- the rightmost characteristic roots of the exact-delay system
  (:func:`~teleop_design.analysis.delay.delay_spectrum`);
- every constraint of the problem in every scenario
  (:func:`~teleop_design.synthesis.evaluate.evaluate`);
- the contact range (:func:`~teleop_design.analysis.criteria.contact_range`) and the margins
  (:func:`~teleop_design.analysis.margins.margins`);
- two time-domain simulations of the nominal system, the slew and the wall strike of
  :mod:`teleop_design.synthesis.trials`.

``verified`` is true only when every constraint held in the independent check, the roots
converged and are stable, both simulations stayed bounded and settled (a growing or sustained
oscillation fails), the slave reached the wall, and the time-domain drag and force reflection
agree with the Taylor-series values within :data:`~teleop_design.synthesis.trials.CONSISTENCY`
(5 %). Each failure is named in ``Verification.issues``.

Under a digital controller the roots are the sampled-data loop's poles (its unit-circle
decision) and the simulations run the law at ``Ts``
(:mod:`~teleop_design.synthesis.digital`: the slew, and the slave held on the wall).

:func:`nearest_verified` replaces a recommendation that failed by the nearest front point
that passes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._args import check_count, check_real
from .._threads import with_single_blas_thread
from ..analysis.criteria import (
    ContactRange,
    contact_range,
    free_space_impedance,
    static_contact,
)
from ..analysis.delay import delay_spectrum
from ..analysis.margins import Margins, margins
from ..errors import RequestError
from ..models.system import System, Teleoperator
from .evaluate import evaluate, first_scenario_analyses
from .pareto import to_minimization
from .recommend import Recommendation, RecommendationStatus, stiffness_drag
from .result import Evaluation, Front, FrontPoint
from .spec import SENSE, DesignSpec
from .trials import (
    CONSISTENCY,
    SlewResult,
    SlewSettings,
    WallResult,
    WallSettings,
    slew_trial,
    wall_trial,
)

__all__ = ["MAX_SIMULATE_S", "Verification", "verify", "nearest_verified", "FALLBACK_TRIES",
           "check_simulate_s", "point_spec"]

CArray = NDArray[np.complex128]

_DEFAULT_KW = 1e5  # N/m: wall stiffness when the problem sets no Ke_max

MAX_SIMULATE_S = 10.0
"""The longest ``simulate_s`` (s): 5e5 steps of the default 20 µs each way."""


def check_simulate_s(simulate_s: object) -> float:
    return check_real(simulate_s, "simulate_s", 0.0, MAX_SIMULATE_S, open_low=True)



@dataclass(frozen=True)
class Verification:
    """An independent check of one design (SI units).

    Attributes
    ----------
    gains
        The gains checked, keyed like ``"master.Kp"`` (V/m, V/N, V·s/m).
    evaluation
        Every objective and constraint, worst over the scenarios
        (:func:`~teleop_design.synthesis.evaluate.evaluate`).
    roots
        The rightmost characteristic roots of the nominal loop (exact delays), rad/s.
    spectral_abscissa
        Their largest real part, rad/s.
    roots_converged
        Whether the delay-root computation met its accuracy rule.
    margins
        Spectral abscissa, damping, gain margins, common gain margin, delay margin
        (``None`` when not asked for; every constraint is checked by ``evaluation`` anyway).
    contact
        The stable range of the slave's environment stiffness, N/m.
    intersystem_stiffness
        ``k_is``, N/m.
    free_stiffness, drag, mass
        ``k_fs`` (N/m), ``b_fs`` (N·s/m), ``m_fs`` (kg) of the free-space impedance.
    force_reflection_ratio
        Static force on a rigid environment over the operator's force (1).
    slew, wall
        The simulations (``None`` for an effector, or where a side's load cannot move).
    issues
        Why the design is not verified (empty when it is).
    """

    gains: Mapping[str, float]
    evaluation: Evaluation
    roots: CArray
    spectral_abscissa: float
    roots_converged: bool
    margins: Margins | None
    contact: ContactRange
    intersystem_stiffness: float
    free_stiffness: float
    drag: float
    mass: float
    force_reflection_ratio: float | None
    slew: SlewResult | None
    wall: WallResult | None
    issues: tuple[str, ...] = field(default=())

    @property
    def verified(self) -> bool:
        """True only when nothing in :attr:`issues` failed."""
        return not self.issues


def _fmt(x: float, unit: str) -> str:
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.5g} {unit}".strip()


@with_single_blas_thread
def verify(
    spec: DesignSpec,
    gains: Mapping[str, float],
    *,
    simulate_s: float | None = None,
    slew: SlewSettings | None = None,
    wall: WallSettings | None = None,
    with_margins: bool = True,
    workers: int = 1,
) -> Verification:
    """Check ``gains`` against ``spec`` by analyses and simulations independent of any optimizer.

    Parameters
    ----------
    spec
        The design problem.
    gains
        A full gain set (see :meth:`DesignSpec.gains`).
    simulate_s
        Length of each settling hold of the simulations, s (``None``: automatic, six time
        constants of the slowest mode of the coupled loop, within [0.3, 3] s). Overrides the
        ``cruise``/``hold`` of ``slew`` and the ``hold`` of ``wall``.
    slew, wall
        Simulation settings (defaults: :class:`SlewSettings`, :class:`WallSettings`).
    with_margins
        Also compute every margin (:func:`~teleop_design.analysis.margins.margins`: per-gain
        and common gain margins, delay margin). Under a long exact delay this is the slowest
        part (tens of seconds); ``verified`` does not depend on it, since the constrained
        margins are checked by :func:`~teleop_design.synthesis.evaluate.evaluate`.
    workers
        Processes (1 to 256): with two or more, the margins and the slew run in forked
        worker processes while this one computes the contact range and the wall strike (the
        same computations, so the same results; where the platform cannot fork, all run here).

    Returns
    -------
    Verification
        ``verified`` only when every check passed; the failures are listed in ``issues``.

    Raises
    ------
    RequestError
        A bad ``simulate_s`` or ``workers``, or gains the system does not have.
    """
    workers = check_count(workers, "workers", 1, 256)
    system = spec.scenarios[0].system
    g = dict(gains)
    digital = bool(system.digital)
    # checks the gain names; a digital law: the sampled-data loop (docs/digital.md)
    loop = system.sampled_loop(g) if digital else system.closed_loop(g)
    slew = SlewSettings() if slew is None else slew
    wall = WallSettings() if wall is None else wall
    if simulate_s is not None:
        simulate_s = check_simulate_s(simulate_s)
        slew = replace(slew, cruise=float(simulate_s), hold=float(simulate_s))
        wall = replace(wall, hold=float(simulate_s))
    if wall.stiffness is None:
        kw = spec.constraints.Ke_max if spec.constraints.Ke_max else _DEFAULT_KW
        wall = replace(wall, stiffness=float(kw))
    ev = evaluate(spec, g)
    issues = evaluation_issues(ev)

    known = first_scenario_analyses(spec, g)  # what evaluate() just computed on this loop
    if digital:
        from ..analysis.sampled.stability import sampled_spectrum

        sp = sampled_spectrum(loop)
        poles = np.asarray(sp.poles, complex)
        poles = poles[np.isfinite(poles)]
        root_values = poles[np.lexsort((poles.imag, -poles.real))][: loop.n_plant]
        sa, converged = float(sp.spectral_abscissa), sp.stability != "undecided"
        if not converged:
            issues.append(f"stability undecided at this conditioning: {sp.reason}")
        if not sa < 0:
            issues.append(f"unstable: the sampled-data loop's spectral radius is "
                          f"{sp.spectral_radius:.9g} (rightmost pole at {sa:.5g} rad/s)")
    else:
        roots = known["roots"] if "roots" in known else delay_spectrum(loop, count=loop.n_dynamic)
        root_values, sa, converged = roots.roots, float(roots.spectral_abscissa), roots.converged
        if not converged:
            issues.append("the characteristic roots did not converge to the required accuracy")
        if not sa < 0:
            issues.append(f"unstable: the rightmost root has real part {sa:.5g} rad/s")
    fs = free_space_impedance(system, g)
    try:
        sc = static_contact(system, g)
        k_is, ratio = sc.stiffness, sc.force_reflection_ratio
    except RequestError:
        k_is, ratio = math.nan, None
    outputs = {o.name for o in loop.outputs}
    movable = isinstance(system, Teleoperator) and not any(
        system.device(side).port_fixed for side in ("master", "slave"))
    trials = movable and {"x_h", "v_h", "x_e", "v_e"} <= outputs
    ke_top = 2.0 * max(spec.constraints.Ke_max or 0.0, float(wall.stiffness))  # type: ignore[arg-type]

    with _Pool(workers) as pool:
        # the margins and the slew need nothing of the rest: in the workers, if any
        marg_job = pool.submit(_margins_or_none, system, g) if with_margins else None
        slew_job = (pool.submit(_slew, system, g, slew, fs.stiffness, fs.drag, digital)
                    if trials else None)
        if "contact" in known and known["contact"][0] == ke_top:
            contact = known["contact"][1]
        else:
            contact = contact_range(system, g, Ke_max=ke_top)
        wall_res: WallResult | None = None
        if trials:
            r = float(ratio) if ratio is not None else math.nan
            if digital:  # the law at Ts (synthesis/digital.py)
                from .digital import wall_trial_digital

                wall_res = wall_trial_digital(system, g, wall, r, contact)
            else:
                wall_res = wall_trial(system, g, wall, fs, r, contact)  # type: ignore[arg-type]
        marg = pool.result(marg_job)
        slew_res: SlewResult | None = pool.result(slew_job)
    if slew_res is not None and wall_res is not None:
        issues += _simulation_issues(slew_res, wall_res)
    return Verification(
        g, ev, root_values, sa, bool(converged), marg, contact, float(k_is),
        fs.stiffness, fs.drag, fs.mass, ratio, slew_res, wall_res, tuple(issues),
    )


def _margins_or_none(system: System, gains: Mapping[str, float]) -> Margins | None:
    try:
        return margins(system, gains)
    except RequestError:
        # a margin the exact analyses cannot give here (a per-gain margin of a force gain on
        # a second-order side under an exact delay); the constrained margins are checked by
        # evaluate() anyway
        return None


def _slew(system: Teleoperator, gains: Mapping[str, float], settings: SlewSettings,
          k_fs: float, b_fs: float, digital: bool) -> SlewResult:
    if digital:  # the law at Ts (synthesis/digital.py)
        from .digital import slew_trial_digital

        return slew_trial_digital(system, gains, settings, k_fs, b_fs)
    return slew_trial(system, gains, settings, k_fs, b_fs)  # type: ignore[arg-type]


class _Pool:
    """Calls run in forked worker processes (``workers`` of 2 or more, where the platform
    forks), or here, at :meth:`result`, in the order they were submitted."""

    def __init__(self, workers: int) -> None:
        self.pool: Any = None
        if workers > 1:
            import multiprocessing as mp

            if "fork" in mp.get_all_start_methods():
                from concurrent.futures import ProcessPoolExecutor

                self.pool = ProcessPoolExecutor(max_workers=min(int(workers), 2),
                                                mp_context=mp.get_context("fork"))

    def __enter__(self) -> _Pool:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        if self.pool is None:
            return (fn, args)
        return self.pool.submit(fn, *args)

    def result(self, job: Any) -> Any:
        if job is None:
            return None
        if self.pool is None:
            fn, args = job
            return fn(*args)
        return job.result()


def evaluation_issues(ev: Evaluation) -> list[str]:
    """One line per constraint that fails (with its scenario), and one if an objective could
    not be computed: the verification's first issues."""
    issues = []
    for c in ev.violated:
        where = "" if c.scenario == "nominal" else f" (scenario {c.scenario!r})"
        issues.append(f"constraint {c.name} fails{where}: {_fmt(c.value, c.unit)} against "
                      f"{c.sense} {_fmt(c.limit, c.unit)}")
    if not all(math.isfinite(v) for v in ev.objectives.values()):
        issues.append("an objective could not be computed at these gains")
    return issues


def _simulation_issues(slew: SlewResult, wall: WallResult) -> list[str]:
    out = []
    if not slew.bounded:
        out.append("the slew simulation grows without bound")
    elif not slew.settled:
        out.append("the slew simulation has not settled at the end of its hold")
    elif not slew.drag_consistent:
        out.append(f"the slew drag measured in the time domain, {slew.drag_measured:.5g} N·s/m, "
                   f"differs from b_fs = {slew.drag_predicted:.5g} N·s/m by "
                   f"{100 * slew.drag_error:.3g} % (tolerance {100 * CONSISTENCY:g} %)")
    if not wall.contact:
        out.append(f"the slave did not reach the wall {wall.wall_position:g} m away under "
                   f"{wall.settings.forces[0]:g} N or {wall.settings.forces[1]:g} N")
    elif not wall.bounded:
        out.append("the wall-strike simulation grows without bound")
    elif not wall.settled:
        out.append("the wall-strike simulation has not settled at the end of its hold")
    elif not all(wall.pressed):
        lvl = " and ".join(f"{f:g} N" for f, p in zip(wall.settings.forces, wall.pressed) if not p)
        out.append(f"the slave did not stay pressed on the wall under {lvl}, so the force "
                   f"reflection cannot be measured there")
    elif not wall.ratio_consistent:
        out.append(f"the force reflection measured at the wall, {wall.incremental_ratio:.5g}, "
                   f"differs from the static ratio {wall.predicted_ratio:.5g} by "
                   f"{100 * wall.ratio_error:.3g} % (tolerance {100 * CONSISTENCY:g} %)")
    return out


# =========================================================================== fallback


FALLBACK_TRIES = 8
"""Front points verified at most, after the first choice, in search of one that passes."""


def nearest_verified(
    front: Front,
    spec: DesignSpec,
    rec: Recommendation,
    first: Verification,
    *,
    tries: int = FALLBACK_TRIES,
    simulate_s: float | None = None,
    with_margins: bool = True,
    workers: int = 1,
) -> tuple[Recommendation, Verification]:
    """Where the recommended point failed its verification, the nearest front point that
    passes.

    The other points are taken by their distance to the recommended one, both objectives
    normalised to [0, 1] over the front (under ``max_drag``, only points within it), and
    verified in turn (at most ``tries``) until one passes. It is returned with status
    ``NEAREST_VERIFIED`` and a message saying why the first choice was rejected; if none
    passes, ``rec`` and ``first`` are returned unchanged, with the points tried in
    ``rejected``.

    Parameters
    ----------
    front, spec
        The front and its problem.
    rec, first
        The recommendation and its verification.
    tries
        Most points verified after the first choice.
    simulate_s, with_margins, workers
        See :func:`verify`.
    """
    if first.verified or rec.point is None or rec.index is None or len(front.points) < 2:
        return rec, first
    values = np.array([[p.objectives[o] for o in front.objectives] for p in front.points])
    v = to_minimization(values, [SENSE[o] for o in front.objectives])
    lo, hi = v.min(axis=0), v.max(axis=0)
    u = (v - lo) / np.where(hi > lo, hi - lo, 1.0)
    dist = np.hypot(*(u - u[rec.index]).T)
    k, b = stiffness_drag(front, spec)
    order = [int(i) for i in np.argsort(dist, kind="stable") if i != rec.index
             and (rec.max_drag is None or b[i] <= rec.max_drag)]
    rejected = [(int(rec.index), tuple(first.issues))]
    for i in order[:max(int(tries), 0)]:
        ver = verify(point_spec(spec, front.points[i]), front.points[i].gains,
                     simulate_s=simulate_s, with_margins=with_margins, workers=workers)
        if ver.verified:
            why = first.issues[0] if first.issues else "not verified"
            msg = (f"{rec.message}, failed its verification ({why}); recommended instead: the "
                   f"nearest front point that passes (point {i + 1} of {len(front.points)}): "
                   f"intersystem_stiffness = {k[i]:.5g} N/m, drag = {b[i]:.5g} N·s/m")
            return (Recommendation(RecommendationStatus.NEAREST_VERIFIED, front.points[i], i,
                                   float(k[i]), float(b[i]), rec.max_drag, rec.smallest_drag, msg,
                                   tuple(rejected), rec.knee_prominence, rec.knee),
                    ver)
        rejected.append((i, tuple(ver.issues)))
    return replace(rec, rejected=tuple(rejected)), first


def point_spec(spec: DesignSpec, point: FrontPoint) -> DesignSpec:
    """The problem a front point is verified on: ``spec`` itself, or where the point carries
    its own sample period (a front over it), ``spec`` with the controller at that period
    (:func:`~teleop_design.synthesis.digital.at_sample_period`)."""
    if point.sample_period is None:
        return spec
    from .digital import at_sample_period

    return at_sample_period(spec, point.sample_period)
