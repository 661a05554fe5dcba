"""``lmi_design``: structured static gains minimising an H∞ norm under a decay rate, by the
monotone LMI iteration of ``docs/lmi_design.md``; and its settings, :class:`LmiSettings`."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..._threads import with_single_blas_thread
from ...analysis.lmi import OutputSpec, SolverOptions
from ...analysis.poles import eigvals_scaled
from ...errors import RequestError
from ...models.closed_loop import LoopPlant
from ...models.system import Effector, Teleoperator
from ..spec import Variable
from .iteration import Run, decay_start, iterate, start_certificate
from .problem import Problem, hinf, scaled_problem, theta
from .results import LmiDesign, LmiScaling, LmiStatus, StateFeedbackBound
from .setup import Request, ThetaData, check_alpha, prepare, theta_data
from .state_feedback import state_feedback_bound

__all__ = ["LmiSettings", "lmi_design"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LmiSettings:
    """How :func:`lmi_design` computes (what it designs, the decay rate, the transfer and the
    gains, are its arguments).

    Parameters
    ----------
    pade_order
        Order of the Padé approximant replacing a pure delay (1 to 10).
    max_iter
        Step limit of the iteration (``>= 1``).
    start_points
        Most grid points the search for a start meeting the decay rate evaluates (when the
        base gains do not; ``>= 1``).
    rtol
        The iteration has converged when a step lowers ``γ`` by less than ``rtol``
        (relative) twice in a row; in (0, 0.01).
    margin
        ``ε``, the strictness margin (scaled units): ``M ⪯ −ε diag(P, I, I)``, ``Λ ⪯ −ε P``;
        in (0, 0.01).
    state_feedback
        Also compute :func:`~teleop_design.synthesis.lmi.state_feedback_bound`.
    options
        Clarabel settings (default ``SolverOptions(tol=1e-9)``).

    Raises
    ------
    RequestError
        A value out of its range, with ``key`` the field's name.
    """

    pade_order: int = 3
    max_iter: int = 100
    start_points: int = 4096
    rtol: float = 1e-4
    margin: float = 1e-7
    state_feedback: bool = True
    options: SolverOptions | None = None

    def __post_init__(self) -> None:
        for name, lo in (("max_iter", 1), ("start_points", 1), ("pade_order", 1)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int) or val < lo:
                raise RequestError(f"{name} must be an integer >= {lo}, got {val!r}", key=name)
        if self.pade_order > 10:
            raise RequestError(f"pade_order must be at most 10, got {self.pade_order}",
                               key="pade_order")
        for name in ("rtol", "margin"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not 0 < val < 1e-2:
                raise RequestError(f"{name} must be a number in (0, 0.01), got {val!r}", key=name)
        if not isinstance(self.state_feedback, bool):
            raise RequestError(f"state_feedback must be true or false, got "
                               f"{self.state_feedback!r}", key="state_feedback")
        if self.options is not None and not isinstance(self.options, SolverOptions):
            raise RequestError(f"options must be a SolverOptions, got {self.options!r}",
                               key="options")

    @property
    def solver(self) -> SolverOptions:
        """The Clarabel settings used."""
        return self.options or SolverOptions(tol=1e-9)


@with_single_blas_thread
def lmi_design(
    system: Teleoperator | Effector | LoopPlant,
    base_gains: Mapping[str, float],
    variables: Sequence[Variable],
    *,
    alpha: float = 1.0,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[OutputSpec] | None = None,
    force_reflection: float | None = None,
    control_weight: float | Sequence[float] = 0.0,
    settings: LmiSettings | None = None,
) -> LmiDesign:
    """Structured static gains minimising the H∞ norm from ``inputs`` to ``outputs`` with
    every pole left of ``−alpha``, by the monotone LMI iteration of ``docs/lmi_design.md``.

    Parameters
    ----------
    system
        A teleoperator (default objective: ``F_h`` to ``x_h − x_e``, m/N), an effector, or a
        bare :class:`~teleop_design.models.closed_loop.LoopPlant`. Channels ``none``,
        ``lag`` and ``pade`` are used as they are; a pure delay (``delay``, or an
        ``extra_delay`` on a ``none``/``pade`` channel) is replaced by a Padé approximant
        (noted in the result).
    base_gains
        Gains not chosen keep these values; a variable starts from its first target's value,
        clipped into its bounds. Keyed like ``"master.Kp"`` (V/m, V/N, V·s/m).
    variables
        The gains to choose, with bounds (``scale`` is not used: the LMIs are affine in the
        gains, which are normalised by their bounds). Tied targets share one value.
    alpha
        Decay rate, 1/s (``≥ 0``): every closed-loop pole must have ``Re s < −alpha``.
    inputs, outputs
        The transfer whose H∞ norm is minimised: input names and output names or
        combinations ``{name: weight}``. Default for a teleoperator ``("F_h",)`` and
        ``(MISMATCH,)``; required otherwise.
    force_reflection
        If given, ``slave.Kp = force_reflection · master.Kp`` throughout.
    control_weight
        ``ρ`` (output unit per control unit, e.g. m/V; one number or one per control): adds
        the outputs ``ρ u`` to the transfer, in this design and in the state-feedback bound.
        Default 0 (the objective as stated); a small weight makes the state-feedback
        problem regular (see :class:`~teleop_design.synthesis.lmi.StateFeedbackBound`).
    settings
        How to compute (:class:`LmiSettings`; default ``LmiSettings()``).

    Returns
    -------
    LmiDesign
        With a :class:`~teleop_design.synthesis.lmi.LmiStatus`; solver trouble and
        infeasibility are outcomes.

    Raises
    ------
    RequestError
        Bad arguments, unknown names, or a loop the method cannot take (a feedthrough from
        the controls to the measurements, i.e. a second-order effector; a lag in series with
        an exact delay).
    """
    t_wall = time.perf_counter()
    check_alpha(alpha)
    s = LmiSettings() if settings is None else settings
    if not isinstance(s, LmiSettings):
        raise RequestError(f"settings must be an LmiSettings, got {settings!r}", key="settings")
    opts = s.solver
    req = prepare(system, base_gains, variables, inputs, outputs, force_reflection,
                  control_weight, s.pade_order)
    data = theta_data(req, variables, base_gains)
    pr, scaling = scaled_problem(data, float(alpha), s.margin, opts)
    total_solve = 0.0
    sf = None
    if s.state_feedback:
        # With a control weight the problem is regular and posed in this design's output
        # scale (or below); without one it is singular and left to its own scaling.
        sf = state_feedback_bound(req.plant, float(alpha), inputs=req.inputs,
                                  outputs=req.outputs, control_weight=control_weight,
                                  output_scale=scaling.output if np.any(req.rho) else None,
                                  margin=s.margin, options=opts)
        total_solve += sf.solve_time
    ctx = _Context(req, data, variables, scaling, float(alpha), sf,
                   _decay(pr, data.th0, scaling.omega0), t_wall)

    # ---------------------------------------------------------------- phase 1: decay rate
    th, n_eval, found = decay_start(pr, data.th0, s.start_points)
    if not found:
        return _finish(ctx, LmiStatus.INFEASIBLE_START,
                       f"no gains in the bounds found with every pole left of −{alpha:g} 1/s; "
                       f"the best decay rate found is {_decay(pr, th, scaling.omega0):.6g} 1/s "
                       f"({n_eval} eigenvalue evaluations on a grid and a local search: not a "
                       "proof)", Run(pr, scaling.output, None, th, math.inf, solve=total_solve),
                       math.inf, n_eval)

    # ---------------------------------------------------------------- phase 2: γ
    P, g, state, msg, ts = start_certificate(pr, th)
    total_solve += ts
    c = scaling.output
    if state != "ok":
        return _finish(ctx, LmiStatus.SOLVER_FAILED, f"start certificate: {msg}",
                       Run(pr, c, None, th, math.inf, solve=total_solve), math.inf, n_eval)
    run = Run(pr, c, P, th, g, hist=[g * c], solve=total_solve)
    status, message = iterate(run, s.max_iter, s.rtol)
    return _finish(ctx, status, message, run, g * c, n_eval)


@dataclass(frozen=True)
class _Context:
    """What the result needs besides the outcome of the iteration."""

    req: Request
    data: ThetaData
    variables: Sequence[Variable]
    scaling: LmiScaling
    alpha: float
    sf: StateFeedbackBound | None
    start_decay: float
    t_wall: float


def _decay(pr: Problem, th: Array, w0: float) -> float:
    """``−max Re s`` of the closed loop at ``θ``, 1/s."""
    return -float(np.max(eigvals_scaled(pr.A.at(theta(th))).real)) * w0


def _finish(ctx: _Context, status: LmiStatus, msg: str, run: Run, g_start: float,
            n_eval: int) -> LmiDesign:
    """The :class:`LmiDesign` at ``run``'s point (``run.P is None``: no certificate), in its
    final problem and output scale."""
    sc, data, gm = ctx.scaling, ctx.data, ctx.req.gm
    pr, c, th, P, g, w0 = run.pr, run.c, run.th, run.P, run.g, sc.omega0
    Ah, Bh, Ch, Dh = pr.matrices(th)
    nrm, wp = hinf(Ah, Bh, Ch, Dh)
    gains = gm.gains(data.v_of(th))
    cert = None
    if P is not None:
        Ti = 1.0 / sc.state
        cert = P * (c / (w0 * sc.balance**2)) * Ti[:, None] * Ti[None, :]
    values = {v.name: float(x) for v, x in zip(ctx.variables, data.v_of(th))}
    req = ctx.req
    return LmiDesign(
        status, msg, gains, values, g * c, tuple(run.hist),
        nrm * c, wp * w0, _decay(pr, th, w0), ctx.alpha, req.unit, ctx.sf, cert,
        gm.gains(data.v_of(data.th0)), g_start, ctx.start_decay, run.iters, n_eval,
        run.solve, time.perf_counter() - ctx.t_wall, tuple(run.times), replace(sc, output=c),
        req.loop, req.inputs, req.outputs, req.notes,
    )
