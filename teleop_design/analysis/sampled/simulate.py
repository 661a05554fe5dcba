"""Exact time simulation of the sampled-data loop: the continuous plant, the controller at Ts.

The continuous plant ``x' = A x + Bu u + Bw w`` is stepped exactly between the points of a
fine grid inside each sample period: the grid holds every segment boundary of the period
(where the held command changes, :attr:`SampledLoop.segments`) and ``points`` nearly equal
steps per period. On a step of length ``h`` inside segment ``j`` the command is constant,
``u = U_j ξ_k + Uw_j w(t_k)``, and the exogenous input is taken linear between the step's
ends (first-order hold on the fine grid; ``hold="zero"`` holds it at the step's start), so one
augmented exponential ``expm([[A, Bu, Bw, 0], [0, 0, 0, 0], [0, 0, 0, I], [0, 0, 0, 0]] h)``
gives the exact step: the simulation is exact for inputs that are piecewise linear (or
piecewise constant) with their breaks on the grid, and second order in ``h`` otherwise. The
outputs ``z = Cz x + Dzu u + Dzw w`` are read on the grid, so the intersample ripple is
visible. At each sample the controller memory is updated,
``ξ_{k+1, mem} = (F ξ_k + Fw w(t_k))_mem``, the plant part of ``ξ_{k+1}`` being the state the
steps reached.

The period is the same map every time: the grid states of period ``k`` are
``X_k = Mξ ξ_k + Mw ŵ_k`` (``ŵ_k`` the inputs on the period's grid) and
``ξ_{k+1} = F ξ_k + W ŵ_k``; the input terms of every period are one matrix product, the
recurrence over the samples a short loop, and the grid states one more product.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ..simulate import Simulation
from .response import as_sampled

__all__ = ["SampledSimulation", "simulate_sampled"]

Array = NDArray[np.float64]
InputSignal = Callable[[Array], ArrayLike]


@dataclass(frozen=True)
class SampledSimulation(Simulation):
    """A simulated response of the sampled-data loop (a :class:`Simulation`, on the fine grid).

    Attributes
    ----------
    Ts
        The sample period, s.
    samples
        ``ξ_k`` at the sample times ``k Ts`` (plant states, then the controller memory),
        shape ``(K + 1, N)``.
    u
        The held command on the grid (the plant's controls, their units), shape ``(len(t), m)``.
    """

    Ts: float = 0.0
    samples: Array | None = None
    u: Array | None = None


def _grid(loop_segments: tuple[tuple[float, float], ...], Ts: float, points: int) -> Array:
    cuts = {0.0, Ts}
    for a, b in loop_segments:
        cuts |= {a, b}
    edges = sorted(cuts)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        k = max(1, int(round(points * (b - a) / Ts)))
        out.extend(a + (b - a) * np.arange(k) / k)
    return np.array(out + [Ts])


@with_single_blas_thread
def simulate_sampled(
    system: object,
    inputs: InputSignal | ArrayLike,
    duration: float,
    *,
    gains: Mapping[str, float] | None = None,
    points: int = 8,
    hold: Literal["linear", "zero"] = "linear",
    x0: ArrayLike | None = None,
) -> SampledSimulation:
    """Simulate the continuous plant with the controller running at ``Ts``, from rest (or
    ``x0``), for the whole sample periods covering ``duration``.

    Parameters
    ----------
    system
        A system with a digital controller (closed with ``gains``) or a :class:`SampledLoop`.
    inputs
        ``inputs(t) -> w``: the exogenous inputs at the times ``t`` (an array, s), shape
        ``(len(t), m)`` (a ``(m,)`` result is broadcast); or a constant ``(m,)`` vector.
    duration
        Length of the run, s (rounded up to whole sample periods).
    gains
        Gain values (a system's missing gains are 0; a loop's keep their nominal values).
    points
        Steps per sample period (at least 1) besides the segment boundaries.
    hold
        ``"linear"``: the inputs linear between grid points; ``"zero"``: held at each step's
        start.
    x0
        Initial state: the plant's (length ``n``, controller memory zero) or the whole
        ``ξ_0`` (length ``N``).

    Returns
    -------
    SampledSimulation
        ``t`` the grid times (``points`` plus the segment boundaries per period, and the end),
        ``x`` the plant states, ``z`` the outputs, ``w`` the inputs there; ``step`` is
        ``Ts / points``.

    Raises
    ------
    RequestError
        A non-positive duration, a bad ``points`` or ``hold``, inputs of the wrong shape.
    """
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        raise RequestError(f"duration must be positive (s), got {duration!r}")
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise RequestError(f"points must be a positive integer, got {points!r}")
    if hold not in ("linear", "zero"):
        raise RequestError(f"hold must be 'linear' or 'zero', got {hold!r}")
    loop = as_sampled(system, gains)
    g = loop.gains
    p = loop.plant
    A, Bu, Bw = p.A, p.Bu, p.Bw
    n, N = loop.n_plant, loop.F.shape[0]
    m, nw = Bu.shape[1], Bw.shape[1]
    Ts = loop.Ts
    K = int(np.ceil(duration / Ts - 1e-9))
    segs = [(s.start, s.end, s.U.at(g), s.Uw.at(g)) for s in loop.segments]
    sig = _grid(tuple((a, b) for a, b, _, _ in segs), Ts, points)
    P = sig.size - 1  # steps per period
    seg_of = np.array([next(j for j, (a, b, _, _) in enumerate(segs) if a <= s < b)
                       for s in sig[:-1]])

    # one period as linear maps of ξ_k and the inputs on its grid ŵ_k (P + 1 points)
    nv = N + (P + 1) * nw
    Xmap = np.zeros((P + 1, n, nv))
    Xmap[0, :, :n] = np.eye(n)
    Umap = np.zeros((P, m, nv))
    cache: dict[float, tuple[Array, Array, Array, Array]] = {}
    for i in range(P):
        h = float(sig[i + 1] - sig[i])
        if h not in cache:
            d = n + m + 2 * nw
            M = np.zeros((d, d))
            M[:n, :n], M[:n, n:n + m], M[:n, n + m:n + m + nw] = A * h, Bu * h, Bw * h
            M[n + m:n + m + nw, n + m + nw:] = np.eye(nw)
            E = sla.expm(M)
            cache[h] = (E[:n, :n], E[:n, n:n + m], E[:n, n + m:n + m + nw], E[:n, n + m + nw:])
        Phi, Gu, G0, G1 = cache[h]
        _, _, U, Uw = segs[seg_of[i]]
        Ui = np.zeros((m, nv))
        Ui[:, :N] = U
        Ui[:, N:N + nw] = Uw  # w(t_k): the first grid point
        Umap[i] = Ui
        wi = np.zeros((nw, nv))
        wi[:, N + i * nw:N + (i + 1) * nw] = np.eye(nw)
        wj = np.zeros((nw, nv))
        wj[:, N + (i + 1) * nw:N + (i + 2) * nw] = np.eye(nw)
        slope = (wj - wi) if hold == "linear" else 0.0
        Xmap[i + 1] = Phi @ Xmap[i] + Gu @ Ui + G0 @ wi + G1 @ slope
    F, Fw = loop.F.at(g), loop.Fw.at(g)
    step_map = np.zeros((N, nv))
    step_map[:n] = Xmap[P]
    step_map[n:, :N] = F[n:]
    step_map[n:, N:N + nw] = Fw[n:]

    # the inputs on every period's grid
    tt = (np.arange(K)[:, None] * Ts + sig[None, :])  # (K, P + 1)
    if callable(inputs):
        wv = np.asarray(inputs(tt.ravel()), float)
        if wv.shape == (nw,):
            wv = np.broadcast_to(wv, (tt.size, nw))
    else:
        c = np.asarray(inputs, float)
        if c.shape != (nw,):
            raise RequestError(f"constant inputs must have {nw} values, got shape {c.shape}")
        wv = np.broadcast_to(c, (tt.size, nw))
    if wv.shape != (tt.size, nw) or not np.all(np.isfinite(wv)):
        raise RequestError(f"inputs(t) must return finite values of shape (len(t), {nw}), got "
                           f"shape {wv.shape}")
    W = wv.reshape(K, (P + 1) * nw)

    xi = np.zeros((K + 1, N))
    if x0 is not None:
        v0 = np.asarray(x0, float).ravel()
        if v0.size not in (n, N):
            raise RequestError(f"x0 must have {n} (plant) or {N} (loop) values, got {v0.size}")
        xi[0, :v0.size] = v0
    Fk, Wk = step_map[:, :N], step_map[:, N:]
    drive = W @ Wk.T  # (K, N)
    for k in range(K):
        xi[k + 1] = Fk @ xi[k] + drive[k]

    V = np.hstack([xi[:K], W])  # (K, nv)
    X = np.einsum("pnv,kv->kpn", Xmap[:P], V)  # (K, P, n)
    Uo = np.einsum("pmv,kv->kpm", Umap, V)
    Wo = W.reshape(K, P + 1, nw)[:, :P]
    Z = X @ p.Cz.T + Uo @ p.Dzu.T + Wo @ p.Dzw.T
    # the end point: the last period's end state, its command still held
    x_end = xi[K, :n]
    u_end = Uo[-1, -1]
    w_end = W[-1, -nw:]
    t = np.concatenate([tt[:, :P].ravel(), [K * Ts]])
    x = np.vstack([X.reshape(K * P, n), x_end])
    u = np.vstack([Uo.reshape(K * P, m), u_end])
    w = np.vstack([Wo.reshape(K * P, nw), w_end])
    z = np.vstack([Z.reshape(K * P, -1), p.Cz @ x_end + p.Dzu @ u_end + p.Dzw @ w_end])
    return SampledSimulation(
        t, x, z, w, tuple(s.name for s in loop.outputs), tuple(s.name for s in loop.inputs),
        Ts / points, Ts, xi, u)
