"""Time-domain simulation of the closed loop, exact delays included.

The loop ``dx/dt = A x(t) + Σ A_τ x(t − τ) + B w(t)`` is stepped with the matrix exponential:
over a step ``h`` the state moves by ``Φ = e^{A h}`` and the inputs and delayed states,
held at their value at the start of the step (zero-order hold, first order in ``h``), enter
through ``Γ = ∫₀ʰ e^{A s} ds``. The exponential keeps the fast electrical and structural
modes stable at any step; ``h`` only sets how well the hold follows the inputs and the
delayed history, which is read by linear interpolation between stored samples.

The exogenous inputs may depend on the outputs (an operator's hand as a spring–damper, a
wall that pushes only when touched): ``inputs(t, z) -> w`` is called once per step with the
outputs at the start of the step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.closed_loop import ClosedLoop
from ..models.system import System, as_loop

__all__ = ["Simulation", "simulate"]

Array = NDArray[np.float64]
InputLaw = Callable[[float, Array], Array]


@dataclass(frozen=True)
class Simulation:
    """A simulated response.

    Attributes
    ----------
    t
        Sample times, s, shape ``(K,)``.
    x
        States, shape ``(K, n)``, in the loop's state units.
    z
        Outputs (``ClosedLoop.outputs``), shape ``(K, p)``.
    w
        Inputs applied (``ClosedLoop.inputs``), shape ``(K, m)``.
    output_names, input_names
        Names of the columns of ``z`` and ``w``.
    step
        The integration step, s.
    """

    t: Array
    x: Array
    z: Array
    w: Array
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    step: float

    def output(self, name: str) -> Array:
        """The column of ``z`` called ``name``."""
        return self.z[:, self.output_names.index(name)]

    def input(self, name: str) -> Array:
        """The column of ``w`` called ``name``."""
        return self.w[:, self.input_names.index(name)]


@with_single_blas_thread
def simulate(
    system: System | ClosedLoop,
    inputs: InputLaw,
    duration: float,
    *,
    step: float = 2e-5,
    gains: Mapping[str, float] | None = None,
    x0: Array | None = None,
) -> Simulation:
    """Simulate the loop from rest (or ``x0``) for ``duration`` seconds.

    Parameters
    ----------
    system
        An :class:`Effector` or :class:`Teleoperator` (closed with ``gains``), or a
        :class:`ClosedLoop` (delays exact); see :func:`~teleop_design.models.as_loop`.
    inputs
        ``inputs(t, z) -> w``: the exogenous inputs at time ``t`` given the outputs ``z``.
    duration
        Length of the run, s.
    step
        Integration step, s. The default resolves the 1 kHz structural mode with margin.
    gains
        Gain values (a system's missing gains are 0, a loop's keep their nominal values).
    x0
        Initial state (default: zero; the history before ``t = 0`` equals ``x0``).

    Raises
    ------
    RequestError
        A non-positive duration or step, or a step longer than the shortest delay.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise RequestError(f"duration must be positive (s), got {duration!r}")
    if not (np.isfinite(step) and step > 0):
        raise RequestError(f"step must be positive (s), got {step!r}")
    loop = as_loop(system, gains)
    r = loop.realize()
    n, m = r.A.shape[0], r.B.shape[1]
    taus = [tau for tau, _ in r.delayed]
    if taus and step > min(taus):
        raise RequestError(f"step {step} s is longer than the shortest delay {min(taus)} s")
    K = int(np.ceil(duration / step)) + 1
    # Φ and Γ from one exponential of the augmented matrix [[A, I], [0, 0]] h.
    aug = np.zeros((2 * n, 2 * n))
    aug[:n, :n] = r.A * step
    aug[:n, n:] = np.eye(n) * step
    Ex = sla.expm(aug)
    Phi, Gam = Ex[:n, :n], Ex[:n, n:]
    GB = Gam @ r.B
    GAd = [Gam @ Ad for _, Ad in r.delayed]
    lags = [tau / step for tau in taus]

    t = np.arange(K) * step
    x = np.zeros((K, n))
    z = np.zeros((K, r.C.shape[0]))
    w = np.zeros((K, m))
    x[0] = np.zeros(n) if x0 is None else np.asarray(x0, float)
    for k in range(K):
        zk_free = r.C @ x[k]
        wk = np.asarray(inputs(t[k], zk_free + r.D @ w[k - 1] if k else zk_free), float)
        if wk.shape != (m,):
            raise RequestError(f"inputs() must return {m} values, got shape {wk.shape}")
        w[k] = wk
        z[k] = zk_free + r.D @ wk
        if k + 1 == K:
            break
        nxt = Phi @ x[k] + GB @ wk
        for G, lag in zip(GAd, lags):
            pos = k - lag
            if pos <= 0:
                past = x[0]
            else:
                i = int(np.floor(pos))
                f = pos - i
                past = x[i] if f == 0 else (1 - f) * x[i] + f * x[min(i + 1, k)]
            nxt += G @ past
        x[k + 1] = nxt
    return Simulation(
        t, x, z, w,
        tuple(s.name for s in loop.outputs), tuple(s.name for s in loop.inputs), step,
    )
