"""Exact frequency responses and port criteria of the sampled-data loop.

The fundamental response
------------------------
Drive the loop of :class:`~teleop_design.models.digital.SampledLoop` (the continuous plant
``x' = A x + Bu u + Bw w``, ``z = Cz x + Dzu u + Dzw w``, with the command held on each
segment of the period, ``u(t_k + σ) = U_j ξ_k + Uw_j w(t_k)``) by ``w(t) = e^{st} w0``
(``s`` complex). The steady state is ``ξ_k = e^{s t_k} ξ̂`` at the samples and
``x(t) = e^{st} p(t)`` with ``p`` periodic of period ``Ts``; every output is
``z(t) = Σ_k c_k e^{(s + j k ωs) t}`` (``ωs = 2π / Ts``). ``c_0`` is the **fundamental**, what
the operator feels on average; the others are the intersample ripple. Both are exact here:

- in period ``k`` write ``x(t_k + σ) = e^{s t_k} x̃(σ)`` and ``y(σ) = e^{−sσ} x̃(σ)``,
  ``g(σ) = e^{−sσ} ũ_j`` (``ũ_j = U_j ξ̂ + Uw_j w0`` on segment ``j``). Then
  ``y' = (A − sI) y + Bu g + Bw w0``, ``g' = −s g``, a time-invariant system, and
  ``c_0(z) = (1/Ts) ∫_0^Ts (Cz y + Dzu g) dσ + Dzw w0``. Each segment is one augmented
  exponential (Van Loan) of ``[Δ; x̂; g; w0; ∫(Δ + x̂); ∫g]`` with ``Δ = y − x̂``: the
  exponential gives ``e^{(A − sI)L} − I`` without cancellation, so the plant rows stay
  accurate at small ``Ts``.
- periodicity: ``y(Ts) = x̂`` (the plant rows, ``Δ(Ts) = 0``) and, for the controller memory,
  ``e^{sTs} ξ̂_mem = (F ξ̂ + Fw w0)_mem``. These ``N`` equations fix ``ξ̂``; they are singular
  only where ``e^{sTs}`` is a discrete pole of the loop.

Port problems in impedance form
-------------------------------
As in :mod:`teleop_design.analysis.twoport`, a criterion asks for a force given a motion: some
inputs are left free (unknown amplitudes of **pure exponential** forces) and as many
outputs have their **fundamental** prescribed, a bordered linear system in ``[ξ̂; w_f]``.

Definition (the choice made here). The operator's force ``F_h`` is the loop's exogenous
input; the sampled-data port's impedance is the fundamental admittance inverted:
``Z(s) = F_h / x̄_h`` with ``F_h = e^{st}`` a pure exponential and ``x̄_h`` the fundamental of
the handle's motion (the bordered system above, exact). The alternative, imposing a pure
exponential motion ``x_h ≡ e^{st}``, needs a force with every harmonic ``s + j k ωs`` (an
infinite harmonic system, or a reduction of the plant that depends on its structure: an
order-2 master whose motor acts on the handle makes that force jump with every command);
the two differ only through the ripple the force would carry (an ``O(Ts)``-small
cross-harmonic term) and coincide at ``s = 0`` and as ``Ts → 0``. A force-driven port is also
what the time simulation checks directly (push with a known force, read the period-mean
motion) and what an engineer measures with a force gauge. Hannaford's hybrid parameters are
the same fundamental two-port rearranged (the master "clamped" is ``x̄_h = 0``).

At ``s = 0`` a constant input gives a constant steady state (``u`` equal on every segment,
the velocity estimates zero), so the static criteria equal the continuous plant's with the
controller's DC gains: ``k_is``, ``k_fs`` and the force reflection ratio are the continuous
values (a test checks it).

Taylor coefficients (``k_fs``, ``b_fs``, ``m_fs``)
-------------------------------------------------
``Z`` is analytic at ``s = 0`` (the bordered matrix is regular there where the continuous one
is). Its coefficients come from the Cauchy integral on the circle ``|s| = r``, by the
trapezoidal rule on ``N = 32`` points (conjugate symmetry halves the work):
``c_k ≈ (1/N) Σ_j Z(r e^{iθ_j}) e^{−ikθ_j} / r^k``. If ``Z`` is analytic in ``|s| < R`` and
bounded there by ``M``, the rule's error is ``Σ_{l≥1} c_{k+lN} r^{lN} ≤ (M / R^k)
(r/R)^N / (1 − (r/R)^N)`` (aliasing), and rounding adds about ``ε κ max_{|s|=r} |Z| / r^k``
(``κ`` the balanced solve's error growth). ``R`` (the nearest zero of the fundamental
admittance) is not known in advance: ``r`` starts at a quarter of the smallest nonzero pole
magnitude of the loop (its discrete poles mapped to ``s``), at most a quarter of the Nyquist frequency, and
is accepted when the coefficients at ``r`` and ``r/2`` agree to ``1e-9`` relative (plus the
rounding floor above); the ``r/2`` rule's aliasing is ``2^{−N}`` = 2e-10 of the ``r`` rule's,
so agreement bounds the error of the result by about the tolerance. Otherwise ``r`` is
halved (at most 12 times), then :class:`~teleop_design.analysis.criteria.NotApplicable`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.digital import SampledLoop
from ..criteria import _kind

__all__ = [
    "as_sampled",
    "is_sampled",
    "SampledPortProblem",
    "sampled_port_problem",
    "fundamental_response",
    "static_contact",
    "free_space_impedance",
    "hybrid_response",
    "force_bandwidth",
    "CAUCHY_POINTS",
]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

CAUCHY_POINTS = 32
"""Points of the trapezoidal rule on the Cauchy circle (aliasing ``(r/R)^32``)."""
_AGREE = 1e-9  # coefficients at r and r/2 agree to this (relative): accepted
_HALVINGS = 12
_COND_SINGULAR = 1e15


def as_sampled(system: object, gains: Mapping[str, float] | None = None) -> SampledLoop:
    """The sampled-data loop of a digital system at ``gains``, or a :class:`SampledLoop` with
    ``gains`` applied on top of its own.

    Raises
    ------
    RequestError
        ``system`` is neither a digital system nor a sampled loop, or a bad gain.
    """
    if isinstance(system, SampledLoop):
        return system.with_gains(gains) if gains else system
    if getattr(system, "digital", False):
        return system.sampled_loop(gains)  # type: ignore[attr-defined]
    raise RequestError("the sampled-data analyses need a system with a digital controller or "
                       "a SampledLoop", key="system")


def is_sampled(system: object) -> bool:
    """Whether ``system`` is a :class:`SampledLoop` or a system with a digital controller."""
    return isinstance(system, SampledLoop) or bool(getattr(system, "digital", False))


# --------------------------------------------------------------------------- the core


@dataclass(frozen=True)
class _Matrices:
    """The loop at fixed gains: everything the fundamental response needs."""

    A: Array
    Bu: Array
    Bw: Array
    Cz: Array
    Dzu: Array
    Dzw: Array
    Fmem: Array  # memory rows of [F, Fw]: (N − n) x (N + nw)
    segments: tuple[tuple[float, float, Array], ...]  # (start, end, [U, Uw])
    n: int
    N: int
    Ts: float


def _matrices(loop: SampledLoop) -> _Matrices:
    g = loop.gains
    p = loop.plant
    n, N = loop.n_plant, loop.F.shape[0]
    F, Fw = loop.F.at(g), loop.Fw.at(g)
    segs = tuple((s.start, s.end, np.hstack([s.U.at(g), s.Uw.at(g)])) for s in loop.segments)
    return _Matrices(p.A, p.Bu, p.Bw, p.Cz, p.Dzu, p.Dzw, np.hstack([F, Fw])[n:], segs, n, N,
                     loop.Ts)


def _loop_rows(M: _Matrices, s: complex) -> tuple[CArray, CArray]:
    """``R(s) v = 0`` (the ``N`` periodicity equations) and the fundamental of every output
    ``z̄ = Zb(s) v``, for ``v = [ξ̂; w0]``."""
    n, N, Ts = M.n, M.N, M.Ts
    m, nw = M.Bu.shape[1], M.Bw.shape[1]
    nv = N + nw
    # augmented state [Δ; x̂; g; w; Qy; Qg]
    sizes = (n, n, m, nw, n, m)
    off = np.cumsum((0,) + sizes)
    D_, X_, G_, W_, QY, QG = (slice(int(off[i]), int(off[i + 1])) for i in range(6))
    dim = int(off[-1])
    Aug = np.zeros((dim, dim), complex)
    As = M.A - s * np.eye(n)
    Aug[D_, D_] = As
    Aug[D_, X_] = As
    Aug[D_, G_] = M.Bu
    Aug[D_, W_] = M.Bw
    Aug[G_, G_] = -s * np.eye(m)
    Aug[QY, D_] = np.eye(n)
    Aug[QY, X_] = np.eye(n)
    Aug[QG, G_] = np.eye(m)
    Xh = np.zeros((n, nv))
    Xh[:, :n] = np.eye(n)
    Wsel = np.zeros((nw, nv))
    Wsel[:, N:] = np.eye(nw)
    Dm = np.zeros((n, nv), complex)  # Δ at the segment's start
    Qy = np.zeros((n, nv), complex)
    Qg = np.zeros((m, nv), complex)
    cache: dict[float, NDArray[np.complex128]] = {}
    for a, b, UU in M.segments:
        L = b - a
        if L not in cache:
            cache[L] = sla.expm(Aug * L)
        E = cache[L]
        Ga = np.exp(-s * a) * UU
        start = np.vstack([Dm, Xh, Ga, Wsel])  # [Δ; x̂; g; w] at the segment's start
        nxt = E[:, : start.shape[0]] @ start
        Dm, Qy, Qg = nxt[D_], Qy + nxt[QY], Qg + nxt[QG]
    R = np.zeros((N, nv), complex)
    R[:n] = Dm
    if N > n:
        R[n:, n:N] = np.eye(N - n)
        R[n:] -= np.exp(-s * Ts) * M.Fmem
    Zb = (M.Cz @ Qy + M.Dzu @ Qg) / Ts + M.Dzw @ Wsel
    return R, Zb


def _balance(K: CArray) -> tuple[CArray, Array]:
    d = np.ones(K.shape[0])
    A = np.abs(K)
    if np.all(A.any(axis=0)) and np.all(A.any(axis=1)):
        _, T = sla.matrix_balance(A, permute=False, separate=True)
        d = np.asarray(T[0], float)
    return K * d[None, :] / d[:, None], d


def _skeel(M: CArray) -> float:
    try:
        with np.errstate(all="ignore"):
            c = float(np.max(np.sum(np.abs(np.linalg.inv(M)) @ np.abs(M), axis=1)))
    except np.linalg.LinAlgError:
        return math.inf
    return c if math.isfinite(c) else math.inf


@dataclass(frozen=True)
class SampledPortProblem:
    """A port problem of the sampled-data loop on the fundamental (see the module docstring).

    Build it with :func:`sampled_port_problem`. ``names`` are the returned quantities (the
    free inputs' amplitudes, then the fundamentals of the read outputs), one column per case.
    """

    loop: SampledLoop
    names: tuple[str, ...]
    free: tuple[int, ...]
    prescribed: tuple[int, ...]
    read: tuple[int, ...]
    wd: Array  # driven inputs per case, (nw, cases)
    r: Array  # prescribed fundamentals per case, (q, cases)

    @property
    def n_cases(self) -> int:
        """Number of cases (columns)."""
        return self.wd.shape[1]

    def at(self, s: ArrayLike) -> CArray:
        """The returned quantities at complex frequencies ``s`` (rad/s), shape
        ``(len(s), len(names), n_cases)``.

        Raises
        ------
        RequestError
            The bordered system is singular at one of the ``s``.
        """
        M = _matrices(self.loop)
        ss = np.atleast_1d(np.asarray(s, complex))
        out = np.empty((ss.size, len(self.names), self.n_cases), complex)
        N = M.N
        fi, ci = list(self.free), list(self.prescribed)
        q = len(fi)
        nw = self.wd.shape[0]
        di = [i for i in range(nw) if i not in fi]
        for k, sk in enumerate(ss):
            R, Zb = _loop_rows(M, complex(sk))
            Rx, Rw = R[:, :N], R[:, N:]
            Zx, Zw = Zb[:, :N], Zb[:, N:]
            K = np.zeros((N + q, N + q), complex)
            K[:N, :N] = Rx
            K[:N, N:] = Rw[:, fi]
            K[N:, :N] = Zx[ci]
            K[N:, N:] = Zw[np.ix_(ci, fi)]
            rhs = np.zeros((N + q, self.n_cases), complex)
            rhs[:N] = -Rw[:, di] @ self.wd[di]
            rhs[N:] = self.r - Zw[np.ix_(ci, di)] @ self.wd[di]
            Kb, d = _balance(K)
            cond = _skeel(Kb)
            if not np.isfinite(cond) or cond > _COND_SINGULAR:
                raise RequestError(
                    f"the sampled-data port problem is singular at s = {complex(sk):.6g} rad/s "
                    f"(condition {cond:.2e}): a mode the port neither drives nor sees, or a "
                    "discrete pole of the constrained loop there")
            sol = np.linalg.solve(Kb, rhs / d[:, None]) * d[:, None]
            xi, wf = sol[:N], sol[N:]
            w0 = self.wd.astype(complex)
            w0[fi] = wf
            z = Zx[list(self.read)] @ xi + Zw[list(self.read)] @ w0
            out[k] = np.vstack([wf, z])
        return out

    def series(self, terms: int, radius: float | None = None) -> Array:
        """Taylor coefficients at ``s = 0`` of the returned quantities, by the Cauchy integral
        (module docstring), shape ``(terms, len(names), n_cases)``.

        Raises
        ------
        RequestError
            The coefficients do not settle as the circle shrinks (a singularity at ``s = 0``).
        """
        r = _initial_radius(self.loop) if radius is None else float(radius)
        prev = _cauchy(self, terms, r)
        for _ in range(_HALVINGS):
            r /= 2
            cur = _cauchy(self, terms, r)
            diff = np.abs(cur[0] - prev[0])
            floor = 1e3 * np.finfo(float).eps * cur[1][None, None, :] / r ** np.arange(
                terms)[:, None, None]
            if np.all(diff <= _AGREE * np.abs(cur[0]) + floor):
                return cur[0]
            prev = cur
        raise RequestError(
            "the Taylor coefficients of the sampled-data port response do not settle as the "
            "Cauchy circle shrinks: the response is singular at s = 0")


def _cauchy(prob: SampledPortProblem, terms: int, r: float) -> tuple[Array, Array]:
    """Coefficients ``c_0..c_{terms−1}`` on the circle of radius ``r``, and the largest
    ``|value|`` on it per case."""
    Np = CAUCHY_POINTS
    th = 2 * np.pi * np.arange(Np // 2 + 1) / Np
    vals = prob.at(r * np.exp(1j * th))  # upper half (real at 0 and π)
    full = np.concatenate([vals, np.conj(vals[-2:0:-1])], axis=0)
    thf = 2 * np.pi * np.arange(Np) / Np
    k = np.arange(terms)
    W = np.exp(-1j * np.outer(k, thf)) / Np  # (terms, Np)
    c = np.einsum("kj,jab->kab", W, full).real / (r ** k)[:, None, None]
    return c, np.max(np.abs(full), axis=(0, 1))


def _initial_radius(loop: SampledLoop) -> float:
    """A quarter of the smallest nonzero pole magnitude of the loop (discrete poles mapped to
    ``s``), at most a quarter of the Nyquist frequency."""
    mags = [abs(p) for p in loop.poles() if np.isfinite(p)]
    top = max(mags, default=1.0)
    mags = [v for v in mags if v > 1e-8 * top]
    nyq = math.pi / loop.Ts
    return 0.25 * min(mags + [nyq])


def sampled_port_problem(
    loop: SampledLoop,
    *,
    free: Sequence[str],
    prescribed: Sequence[str],
    cases: Sequence[Mapping[str, float]],
    read: Sequence[str] = (),
) -> SampledPortProblem:
    """A port problem on the fundamental of ``loop`` (as
    :func:`~teleop_design.analysis.twoport.port_problem`: free inputs, prescribed outputs,
    cases of driven inputs and prescribed values, outputs read).

    Raises
    ------
    RequestError
        Unknown names, or ``free`` and ``prescribed`` of different lengths.
    """
    if len(free) != len(prescribed):
        raise RequestError(
            f"a port problem needs as many free inputs as prescribed outputs, got {list(free)} "
            f"and {list(prescribed)}")
    inputs = [s.name for s in loop.inputs]
    outputs = [s.name for s in loop.outputs]
    for name in free:
        if name not in inputs:
            raise RequestError(f"the loop has no input {name!r} (inputs: {', '.join(inputs)})")
    for name in (*prescribed, *read):
        if name not in outputs:
            raise RequestError(f"the loop has no output {name!r} (outputs: {', '.join(outputs)})")
    wd = np.zeros((len(inputs), len(cases)))
    r = np.zeros((len(prescribed), len(cases)))
    for j, case in enumerate(cases):
        for name, v in case.items():
            if name in prescribed:
                r[prescribed.index(name), j] = v
            elif name in inputs and name not in free:
                wd[inputs.index(name), j] = v
            else:
                raise RequestError(f"a case sets {name!r}, which is neither a driven input nor "
                                   "prescribed")
    return SampledPortProblem(
        loop, tuple(free) + tuple(read), tuple(inputs.index(k) for k in free),
        tuple(outputs.index(k) for k in prescribed), tuple(outputs.index(k) for k in read), wd, r)


@with_single_blas_thread
def fundamental_response(
    system: object, s: ArrayLike, gains: Mapping[str, float] | None = None
) -> CArray:
    """The fundamental of every output per unit exponential input, ``G(s)``, shape
    ``(len(s), len(outputs), len(inputs))`` (the loop's units): for ``w = e^{st} e_i`` the
    component of output ``z_o`` at ``e^{st}`` is ``G[:, o, i]``.

    Raises
    ------
    RequestError
        ``e^{sTs}`` is a discrete pole of the loop (for some ``s``).
    """
    loop = as_sampled(system, gains)
    M = _matrices(loop)
    N = M.N
    ss = np.atleast_1d(np.asarray(s, complex))
    out = []
    for sk in ss:
        R, Zb = _loop_rows(M, complex(sk))
        Rb, d = _balance(R[:, :N])
        if _skeel(Rb) > _COND_SINGULAR:
            raise RequestError(f"s = {complex(sk):.6g} rad/s is at a discrete pole of the loop")
        xi = np.linalg.solve(Rb, -R[:, N:] / d[:, None]) * d[:, None]
        out.append(Zb[:, :N] @ xi + Zb[:, N:])
    return np.array(out)


# --------------------------------------------------------------------------- criteria


def _row_is_zero(loop: SampledLoop, output: str) -> bool:
    p = loop.plant
    i = [s.name for s in loop.outputs].index(output)
    return not (np.any(p.Cz[i]) or np.any(p.Dzu[i]) or np.any(p.Dzw[i]))


@with_single_blas_thread
def static_contact(system: object, gains: Mapping[str, float] | None = None):  # type: ignore[no-untyped-def]
    """Intersystem stiffness and force reflection ratio of the sampled-data loop at DC (the
    bordered fundamental problem at ``s = 0``; see
    :func:`~teleop_design.analysis.criteria.static_contact` for the definitions).

    Returns
    -------
    StaticContact
        As the continuous :func:`~teleop_design.analysis.criteria.static_contact`.
    """
    from ..criteria import NotApplicable, StaticContact

    loop = as_sampled(system, gains)
    if _kind(loop) == "effector":
        if _row_is_zero(loop, "x5"):
            raise NotApplicable("an order-3 effector's load is fixed: it has no static stiffness")
        prob = sampled_port_problem(loop, free=("F_ext",), prescribed=("x5",),
                                    cases=({"x5": 1.0},))
        return StaticContact(float(prob.at(0.0)[0, 0, 0].real), None, None)
    if _row_is_zero(loop, "x_h"):
        raise NotApplicable("an order-3 master's load (the handle) is fixed: F_h cannot move it")
    if _row_is_zero(loop, "x_e"):
        prob = sampled_port_problem(loop, free=("F_h",), prescribed=("x_h",),
                                    cases=({"x_h": 1.0},), read=("slave.F",))
        k, f_env = (float(v.real) for v in prob.at(0.0)[0, :, 0])
    else:
        prob = sampled_port_problem(loop, free=("F_h", "F_e"), prescribed=("x_h", "x_e"),
                                    cases=({"x_h": 1.0, "x_e": 0.0},))
        k, f_e = (float(v.real) for v in prob.at(0.0)[0, :, 0])
        f_env = -f_e
    return StaticContact(k, f_env, f_env / k if k != 0 else float("nan"))


def _free_space_problem(loop: SampledLoop) -> SampledPortProblem:
    from ..criteria import NotApplicable

    force, motion = ("F_ext", "x5") if _kind(loop) == "effector" else ("F_h", "x_h")
    if _row_is_zero(loop, motion):
        raise NotApplicable(
            f"the load at the port ({motion}) is fixed (order 3): it has no impedance")
    return sampled_port_problem(loop, free=(force,), prescribed=(motion,),
                                cases=({motion: 1.0},))


@with_single_blas_thread
def free_space_impedance(system: object, gains: Mapping[str, float] | None = None,
                         terms: int = 3):  # type: ignore[no-untyped-def]
    """``Z(s) = F_h / x̄_h = k_fs + b_fs s + m_fs s² + …`` of the sampled-data loop (the
    fundamental admittance inverted, module docstring), Taylor coefficients by the Cauchy
    integral.

    Returns
    -------
    FreeSpaceImpedance
        As the continuous :func:`~teleop_design.analysis.criteria.free_space_impedance`.
    """
    from ..criteria import FreeSpaceImpedance

    if isinstance(terms, bool) or not isinstance(terms, int) or terms < 3:
        raise RequestError(f"terms must be an integer of at least 3, got {terms!r}")
    loop = as_sampled(system, gains)
    c = tuple(float(v) for v in _free_space_problem(loop).series(terms)[:, 0, 0])
    return FreeSpaceImpedance(c[0], c[1], c[2], c)


def _hybrid_problem(loop: SampledLoop) -> SampledPortProblem:
    if _kind(loop) != "teleoperator":
        raise RequestError("the two-port needs a teleoperator (inputs F_h and F_e)")
    return sampled_port_problem(
        loop, free=("F_h",), prescribed=("x_h",),
        cases=({"x_h": 1.0, "F_e": 0.0}, {"x_h": 0.0, "F_e": -1.0}), read=("x_e",))


def _default_omega(system: object, loop: SampledLoop, count: int = 400) -> Array:
    """Log grid over the continuous counterpart's range, ending at the Nyquist frequency."""
    from ..twoport import frequency_range

    nyq = math.pi / loop.Ts
    mags = [abs(p) for p in loop.poles() if np.isfinite(p) and abs(p) > 0]
    lo = 1e-2 * min(mags, default=1.0)
    if not isinstance(system, SampledLoop):
        lo = min(lo, frequency_range(system.closed_loop(loop.gains))[0])  # type: ignore[attr-defined]
    lo = min(lo, 1e-3 * nyq)
    return np.geomspace(lo, nyq, count)


@with_single_blas_thread
def hybrid_response(system: object, gains: Mapping[str, float] | None = None,
                    omega: ArrayLike | None = None):  # type: ignore[no-untyped-def]
    """The fundamental free-space impedance and hybrid matrix at ``s = jω`` (module
    docstring); default 400 log-spaced points up to the Nyquist frequency ``π / Ts``.

    Returns
    -------
    HybridResponse
        As the continuous :func:`~teleop_design.analysis.twoport.hybrid_response`.
    """
    from ..phase import hybrid_delays
    from ..twoport import HybridResponse, _hybrid_from

    loop = as_sampled(system, gains)
    prob = _hybrid_problem(loop)
    if omega is None:
        w = _default_omega(system, loop)
    else:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise RequestError("omega must be a 1-D array of positive frequencies (rad/s)")
    s = 1j * w
    Z, h11, h12, h21, h22 = _hybrid_from(prob.at(s), s)
    delays = {}
    if not isinstance(system, SampledLoop):
        delays = dict(hybrid_delays(system.closed_loop(loop.gains)))  # type: ignore[attr-defined]
    return HybridResponse(w, Z, h11, h12, h21, h22, delays)


@with_single_blas_thread
def force_bandwidth(system: object, gains: Mapping[str, float] | None = None, *,
                    points_per_decade: int = 60):  # type: ignore[no-untyped-def]
    """Where the fundamental ``|h12(jω)|`` first leaves ``|h12(0)|`` by a factor ``√2``,
    searched up to the Nyquist frequency (as
    :func:`~teleop_design.analysis.criteria.force_bandwidth`).

    Returns
    -------
    ForceBandwidth
        ``omega_max`` is the Nyquist frequency.
    """
    from scipy.optimize import brentq

    from ..criteria import ForceBandwidth, NotApplicable

    loop = as_sampled(system, gains)
    if _kind(loop) != "teleoperator":
        raise NotApplicable("the force-reflection bandwidth needs a teleoperator")
    prob = _hybrid_problem(loop)
    h0 = float(prob.at(0.0)[0, 0, 1].real)
    grid = _default_omega(system, loop, 10)
    lo, hi = float(grid[0]), float(grid[-1])
    if h0 == 0 or not np.isfinite(h0):
        return ForceBandwidth(None, h0, None, hi)
    count = max(int(np.ceil(points_per_decade * np.log10(hi / lo))), 10)
    pts = list(np.geomspace(lo, hi, count))
    pts += [abs(p.imag) for p in loop.poles() if np.isfinite(p) and lo < abs(p.imag) < hi]
    w = np.unique(np.asarray(pts, float))

    def ratio(om: float | Array) -> Array:
        h12 = prob.at(1j * np.atleast_1d(om))[:, 0, 1]
        return np.abs(h12) ** 2 / h0**2

    rr = ratio(w)
    out = np.flatnonzero((rr <= 0.5) | (rr >= 2.0))
    if out.size == 0:
        return ForceBandwidth(None, h0, None, hi)
    i = int(out[0])
    side = "below" if rr[i] <= 0.5 else "above"
    if i == 0:
        return ForceBandwidth(float(w[0]), h0, side, hi)
    target = np.log(0.5 if side == "below" else 2.0)
    u = brentq(lambda v: float(np.log(ratio(np.exp(v))[0]) - target), np.log(w[i - 1]),
               np.log(w[i]), xtol=1e-14, rtol=1e-14)
    return ForceBandwidth(float(np.exp(u)), h0, side, hi)  # type: ignore[arg-type]


def kind(system: object, gains: Mapping[str, float] | None = None) -> str:
    """``"teleoperator"`` or ``"effector"``: the kind of a digital system or sampled loop."""
    return _kind(as_sampled(system, gains))
