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

Where the inputs are a known sequence plus an affine law of the outputs, chosen among a few
modes by the outputs (:class:`PiecewiseAffineInputs`: a hand spring–damper, a unilateral
wall), the same recurrence is advanced in blocks: within ``L ≤ τ/h`` steps every delayed
state the block reads was computed before it, so the block's states follow from its first
state and those known values by one matrix product (the recurrence unrolled,
``x_{k+j} = Φ_m^j x_k + Σ_i Φ_m^{j−1−i} (Γ B r_{k+i} + Γ A_τ x_{k+i−τ/h})``), with ``Φ_m`` the
step with the mode's law closed. A step whose outputs call for another mode ends the block
there. This is the step-by-step recurrence rearranged (the same samples to rounding), about
a hundred times fewer Python steps.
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

__all__ = ["Simulation", "simulate", "PiecewiseAffineInputs", "BLOCK_STEPS"]

Array = NDArray[np.float64]
InputLaw = Callable[[float, Array], Array]

BLOCK_STEPS = 64
"""Most steps advanced by one block (fewer where the shortest delay is shorter): the delayed
inputs of a block are read from the history at its start, so a block is at most the shortest
delay long; the Python overhead per step falls as ``1/L``."""
SUB_STEPS = 16
"""Steps of one sub-block product within a block: a sub-block costs ``(S n)·(S q)``
multiply-adds for its inputs and ``(S n)·n`` for its start, so 16 keeps the matrices in cache
at ``n = 10`` while a 64-step block takes four of them."""


@dataclass(frozen=True)
class PiecewiseAffineInputs:
    """Inputs ``w_k = reference[k] + gains[m] @ z_k + offsets[m]`` in the mode ``m = mode(z_k)``.

    ``z_k`` is the outputs at the start of step ``k`` as :func:`simulate` gives them to a
    callable law (the states' part ``C x_k`` plus ``D w_{k−1}``).

    Attributes
    ----------
    reference
        The known part of the inputs at every sample, shape ``(K, m)`` with ``K =
        ceil(duration / step) + 1``.
    gains
        One ``(m, p)`` matrix per mode: the inputs' dependence on the outputs.
    offsets
        One ``(m,)`` vector per mode.
    mode
        ``mode(Z) -> modes``: the mode at each row of the outputs ``Z`` (shape ``(j, p)``),
        integers indexing ``gains`` (``None``: one mode).
    """

    reference: Array
    gains: tuple[Array, ...]
    offsets: tuple[Array, ...]
    mode: Callable[[Array], NDArray[np.int_]] | None = None

    def at(self, k: int, z: Array) -> Array:
        """The inputs at step ``k`` given the outputs ``z`` (the step-by-step law)."""
        m = 0 if self.mode is None else int(self.mode(z[None, :])[0])
        return self.reference[k] + self.gains[m] @ z + self.offsets[m]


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
    inputs: InputLaw | PiecewiseAffineInputs,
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
        ``inputs(t, z) -> w``: the exogenous inputs at time ``t`` given the outputs ``z``,
        called once per step; or a :class:`PiecewiseAffineInputs`, stepped in blocks (the
        same recurrence).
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
    if isinstance(inputs, PiecewiseAffineInputs):
        law = inputs
        _check_law(law, K, m, r.C.shape[0])
        if not np.any(r.D):  # (a feedthrough: the outputs a law reads lag its inputs a step)
            _blocks(law, Phi, GB, Gam, r, lags, x, z, w)
            return Simulation(
                t, x, z, w,
                tuple(s.name for s in loop.outputs), tuple(s.name for s in loop.inputs), step,
            )
        inputs = lambda tk, zk: law.at(min(int(tk / step + 0.5), K - 1), zk)  # noqa: E731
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


def _check_law(law: PiecewiseAffineInputs, K: int, m: int, p: int) -> None:
    if np.shape(law.reference) != (K, m):
        raise RequestError(f"the reference must have shape ({K}, {m}), got {np.shape(law.reference)}")
    if not law.gains or len(law.gains) != len(law.offsets):
        raise RequestError("one gain matrix and one offset per mode are needed")
    for F, c in zip(law.gains, law.offsets):
        if np.shape(F) != (m, p) or np.shape(c) != (m,):
            raise RequestError(f"each mode needs an ({m}, {p}) gain and an ({m},) offset")


def _blocks(law: PiecewiseAffineInputs, Phi: Array, GB: Array, Gam: Array, r,  # type: ignore[no-untyped-def]
            lags: list[float], x: Array, z: Array, w: Array) -> None:
    """Fill ``x``, ``z``, ``w`` (``x[0]`` set) by blocks of the recurrence of :func:`simulate`.

    The delayed terms enter through their column space: ``Γ A_τ = U_τ V_τᵀ`` (rank ``r_τ``,
    singular values below ``1e-14`` of the largest dropped), so a block is driven by
    ``q = m + Σ r_τ`` known values per step.
    """
    K, n = x.shape
    C = r.C
    cols, rows = [GB], []
    for (_, Ad) in r.delayed:
        U, S, Vt = np.linalg.svd(Gam @ Ad)
        k = int(np.sum(S > 1e-14 * S[0])) if S.size and S[0] > 0 else 0
        cols.append(U[:, :k] * S[:k])
        rows.append(Vt[:k])
    Bu = np.hstack(cols)
    q, mdim = Bu.shape[1], GB.shape[1]
    L = max(1, min(BLOCK_STEPS, min((int(np.floor(lag)) for lag in lags), default=BLOCK_STEPS), K - 1))
    # history of each delayed term's projection V_τᵀ x, read by linear interpolation
    hist = [x @ V.T for V in rows]  # filled as the blocks advance
    mats: dict[int, tuple[Array, Array]] = {}

    # A block of L steps is advanced in sub-blocks of S: the inputs' part of every sub-block
    # in one product (their inputs are all known at the block's start), then the sub-blocks
    # in turn from the state each ends at. The same recurrence as one (L n)·(L q) product,
    # with a Toeplitz matrix S/L the size (and no L-wide matrix read per block).
    S = min(SUB_STEPS, L)
    nsub_max = -(-L // S)

    def block_mats(mode: int) -> tuple[Array, Array]:
        if mode not in mats:
            Pm = Phi + GB @ law.gains[mode] @ C
            P = np.empty((S, n, n))
            H = np.empty((S, n, q))
            Pk, Hk = np.eye(n), Bu
            for j in range(S):
                H[j] = Hk
                Pk = Pm @ Pk
                P[j] = Pk
                Hk = Pm @ Hk
            T = np.zeros((S, n, S, q))
            for j in range(S):
                for i in range(j + 1):
                    T[j, :, i, :] = H[j - i]
            mats[mode] = (P.reshape(S * n, n), T.reshape(S * n, S * q))
        return mats[mode]

    steps = np.arange(L)
    # a whole number of steps of delay reads the history at a sample (no interpolation)
    whole = [float(lag).is_integer() for lag in lags]
    v = np.zeros((nsub_max * S, q))  # the block's known inputs; rows past j are zero
    Xbuf = np.empty((nsub_max * S, n))
    k0 = 0
    while True:
        if law.mode is None:
            mode = 0
        else:
            mode = int(law.mode((C @ x[k0])[None, :])[0])
        j = min(L, K - 1 - k0)
        if j == 0:
            zk = C @ x[k0]
            w[k0] = law.reference[k0] + law.gains[mode] @ zk + law.offsets[mode]
            z[k0] = zk
            return
        ks = k0 + steps[:j]
        vj = v[:j]
        vj[:, :mdim] = law.reference[k0:k0 + j] + law.offsets[mode]
        col = mdim
        for lag, h, exact in zip(lags, hist, whole):
            if exact:
                past = h[np.maximum(ks - int(lag), 0)]
            else:
                pos = ks - lag
                i = np.floor(np.maximum(pos, 0.0)).astype(int)
                f = np.where(pos <= 0, 0.0, pos - i)
                past = (1.0 - f)[:, None] * h[i] + f[:, None] * h[np.minimum(i + 1, ks)]
            vj[:, col:col + h.shape[1]] = past
            col += h.shape[1]
        P, T = block_mats(mode)
        nsub = -(-j // S)
        v[j:nsub * S] = 0.0  # (a causal block: zero inputs past j change no state up to j)
        forced = T @ v[:nsub * S].reshape(nsub, S * q).T  # (S n, nsub)
        xc = x[k0]
        for b in range(nsub):
            Xbuf[b * S:(b + 1) * S] = (P @ xc + forced[:, b]).reshape(S, n)
            xc = Xbuf[(b + 1) * S - 1]
        X = Xbuf[:j]
        # the states at the block's steps are x[k0] and X[:-1]: written in place (a row past
        # a mode change is overwritten by the next block, which starts there)
        x[k0 + 1:k0 + j + 1] = X
        zs = x[k0:k0 + j] @ C.T
        if law.mode is not None and j > 1:
            # the law's mode at each step of the block, its outputs computed as above
            wrong = np.flatnonzero(law.mode(zs[1:]) != mode)
            if wrong.size:
                j = int(wrong[0]) + 1  # steps k0..k0+j-1 keep the mode; restart at k0+j
                X, zs = X[:j], zs[:j]
        w[k0:k0 + j] = law.reference[k0:k0 + j] + zs @ law.gains[mode].T + law.offsets[mode]
        z[k0:k0 + j] = zs
        for V, h in zip(rows, hist):
            h[k0 + 1:k0 + j + 1] = X @ V.T
        k0 += j
