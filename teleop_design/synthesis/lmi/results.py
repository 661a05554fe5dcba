"""What the ``lmi`` method returns: :class:`LmiStatus`, :class:`LmiScaling`,
:class:`StateFeedbackBound` and :class:`LmiDesign`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from ...analysis.lmi import CertStatus, OutputSpec
from ...models.closed_loop import ClosedLoop

__all__ = ["LmiStatus", "LmiScaling", "StateFeedbackBound", "LmiDesign"]

Array = NDArray[np.float64]


class LmiStatus(Enum):
    """Outcome of :func:`~teleop_design.synthesis.lmi.lmi_design`."""

    CONVERGED = "converged"
    """The bound stopped decreasing (relative decrease below ``rtol``): a stationary point."""
    MAX_ITER = "max_iter"
    """The iteration limit was reached; the gains are the last (certified) iterate."""
    INFEASIBLE_START = "infeasible_start"
    """No gains in the bounds with every pole left of ``−alpha`` were found by the search for a
    start (eigenvalues on a grid and a local search); the gains are the best found."""
    SOLVER_FAILED = "solver_failed"
    """A solve failed or returned a point failing the float64 check; see ``message``. Where an
    earlier iterate exists, the gains are that certified iterate."""


@dataclass(frozen=True)
class LmiScaling:
    """The change of variables the LMIs were posed in (every factor a power of two).

    States ``x = diag(state) z``; scaled time ``t' = omega0 t``; scaled transfer
    ``β G / output`` from ``w/β``; variables ``g_j = low_j + span_j θ_j``.
    """

    state: Array
    """Diagonal of ``T`` (each in its state's unit)."""
    omega0: float
    """Time scale, rad/s (spectral radius of the balanced matrix, rounded to 2^k)."""
    output: float
    """Scale of the transfer ``c`` (output unit per input unit) at the end: a power of two near
    the bound (rescaled during the iteration whenever the bound fell below ``c/4``)."""
    balance: float
    """``β``, the input/output balance factor."""
    variable_low: tuple[float, ...]
    variable_span: tuple[float, ...]
    """``high − low`` of each variable (gain units)."""
    condition: float
    """``max(state) / min(state)``."""


@dataclass(frozen=True)
class StateFeedbackBound:
    """The full state-feedback LMI bound (``docs/lmi_design.md``, "The state-feedback bound").

    ``gamma`` (output unit per input unit) is the LMI's optimum: no static structured gain
    can be certified below it by the same common-Lyapunov conditions. ``F`` (control units
    per state unit, ``u = F x``) is the solver's witness; ``hinf_norm`` and ``decay_rate``
    are those of ``A + Bu F`` evaluated directly (Hamiltonian, eigenvalues). ``CERTIFIED``
    when the witness meets them (decay rate ``> alpha``, norm ``≤ gamma (1 + 1e-6)``): then
    ``gamma`` is reached by state feedback; that it is the LMI's optimum rests on the solver,
    and ``riccati_gamma`` bounds it from below independently.

    Without a control weight the problem is singular: with every state measured and
    unlimited voltage the mismatch can be made as small as one likes (the infimum is 0,
    approached with unbounded ``F``), so the value then reflects the LMI margins and the
    solver, and the status is often ``INACCURATE`` or ``FAILED``. A control weight
    (``control_weight`` of :func:`~teleop_design.synthesis.lmi.lmi_design`) makes it regular.
    """

    status: CertStatus
    gamma: float
    F: Array | None
    hinf_norm: float
    decay_rate: float
    """``−max Re λ(A + Bu F)``, 1/s."""
    solve_time: float
    message: str = ""
    riccati_gamma: float | None = None
    """The exact infimum over state feedback of the H∞ norm *without* the decay constraint
    (Riccati bisection, no LMI solver), where the problem is regular (a control weight on
    every control, no feedthrough from ``w``): a lower bound on ``gamma``, so on any
    structured design; ``None`` otherwise."""


@dataclass(frozen=True)
class LmiDesign:
    """Result of :func:`~teleop_design.synthesis.lmi.lmi_design`.

    ``gamma`` is the bound the LMI certifies at ``gains`` with ``certificate``:
    ``P = certificate`` (SI, original coordinates) satisfies ``P ≻ 0``,
    ``[[AᵀP + PA, PB, Cᵀ], [BᵀP, −γI, Dᵀ], [C, D, −γI]] ≺ 0`` and ``AᵀP + PA + 2αP ≺ 0`` for the
    loop's ``(A, B, C, D)`` from ``inputs`` to ``outputs`` at ``gains`` (``loop_ports``).
    ``hinf_norm`` is computed independently of the solver (Hamiltonian bisection of
    Bruinsma and Steinbuch on the closed loop at ``gains``) and is ``≤ gamma``;
    ``decay_rate`` is ``−`` the spectral abscissa from the eigenvalues, ``> alpha``.
    """

    status: LmiStatus
    message: str
    gains: Mapping[str, float]
    """The full gain set (variables and fixed gains), keyed like ``"master.Kp"``."""
    values: Mapping[str, float]
    """Each variable's value, gain units."""
    gamma: float
    """Certified bound at ``gains``, output unit per input unit (``inf`` without a start)."""
    gamma_history: tuple[float, ...]
    """The certified bound at the start and after each accepted step: non-increasing."""
    hinf_norm: float
    """H∞ norm at ``gains``, verified directly (``inf`` if unstable)."""
    peak_frequency: float
    """Where the norm is reached, rad/s."""
    decay_rate: float
    """``−max Re s`` over the closed-loop poles at ``gains``, 1/s."""
    alpha: float
    """The requested decay rate, 1/s."""
    unit: str
    """Unit of ``gamma`` and ``hinf_norm`` (e.g. ``m/N``)."""
    state_feedback: StateFeedbackBound | None
    certificate: Array | None
    start_gains: Mapping[str, float]
    start_gamma: float
    """Certified bound at the start of the iteration (``inf`` without one)."""
    start_decay_rate: float
    """``−max Re s`` at the clipped base gains, 1/s."""
    iterations: int
    """Steps (Young SDPs) of the iteration, accepted or not."""
    start_evaluations: int
    """Eigenvalue evaluations of the search for a start; 0 when the base gains met ``alpha``."""
    solve_time: float
    """Total solver time, s."""
    wall_time: float
    """Total time of the call, s."""
    iteration_times: tuple[float, ...]
    """Solver time of each step (with its retries and extrapolation), s."""
    scaling: LmiScaling
    loop: ClosedLoop
    """The closed loop designed (pure delays replaced by their Padé approximants)."""
    inputs: tuple[str, ...]
    outputs: tuple[OutputSpec, ...]
    notes: tuple[str, ...]
    """Modelling choices made on the way (Padé replacements)."""

    @property
    def start_iterations(self) -> int:
        """Same as ``start_evaluations`` (the name :func:`~teleop_design.synthesis.lmi.lmi_front`
        uses)."""
        return self.start_evaluations
