"""Port responses of the closed loop, Hannaford's hybrid matrix and Llewellyn's test.

Port responses in impedance form
--------------------------------
A port criterion asks for a force given a motion (``F_h`` for a prescribed handle position,
the force that holds the slave's load still, ...). Instead of inverting an admittance, the
motion is imposed and the force is an unknown of a bordered linear system: with the loop
``dx/dt = A x(t) + Σ_τ A_τ x(t − τ) + B w`` and outputs ``z = C x + D w``, split ``w`` into
free inputs ``w_f`` (unknowns) and driven inputs ``w_d`` (given), and prescribe as many
outputs ``z_c = C_c x + D_c w``::

    K(s) [X; W_f] = r,   K(s) = [[s I − A − Σ_τ A_τ e^{−sτ}, −B_f], [C_c, D_cf]],
                         r = [B_d w_d; z_c − D_cd w_d]

``det K(s) = det(s I − A(s)) · det(C_c (s I − A(s))⁻¹ B_f + D_cf)``: ``K(0)`` stays regular
where the admittance has a pole at ``s = 0`` (no spring to ground), so the same system gives
``Z(0) = 0`` exactly. Exact delays are kept: ``e^{−sτ}`` is evaluated, or expanded in its
Taylor series for the moments at ``s = 0``::

    K(s) = Σ_j s^j K_j,  K_0 = K(0),  K_1 = [[I + Σ τ A_τ, 0], [0, 0]],
    K_j = [[−Σ_τ (−τ)^j / j! A_τ, 0], [0, 0]]  (j ≥ 2)

(the matrices built once for every low-frequency consumer by
:mod:`teleop_design.analysis.lowfreq`), and the Taylor coefficients of the solution follow from
``K_0 ξ_0 = r``, ``K_0 ξ_k = −Σ_{j≥1} K_j ξ_{k−j}`` with one LU factorisation. Every solve is
done on the diagonally balanced matrix ``D⁻¹ K D``, balanced afresh at each ``s`` (the states
span amperes to micrometres and 1 to ~10⁶ s⁻¹), and its condition number is checked. At
``s = jω ≠ 0`` the bordered matrix's condition grows like ``ω³`` (its Schur complement is a
compliance, ``~1/(M s²)``), so there the resolvent ``(s I − A(s))⁻¹`` is applied first and the
small Schur complement solved after, each column solved a second time with its unknowns scaled
by their magnitudes so that small components (a position seen through the other side's
controller) keep their relative digits; measured against exact rational arithmetic, 1e-16
relative where a single solve lost 1e-8.

The two-port (Hannaford)
------------------------
Ports: the master's handle (``F_h`` the operator's force on it, ``v_h`` its velocity) and the
slave's load (``v_e`` its velocity, ``F_env`` the force the slave applies to the
environment). Hannaford's hybrid matrix is::

    [F_h, −v_e]ᵀ = H(s) [v_h, F_env]ᵀ,   ideal H = [[0, 1], [−1, 0]]

The loop's input ``F_e`` is the external force *on* the slave's load, the reaction of the
environment, so ``F_env = −F_e``. Power flows into the two-port as ``F_h v_h`` at port 1 and
``F_env (−v_e)`` at port 2, which is what makes ``(effort, flow) = (F_h, v_h), (F_env, −v_e)``
and Llewellyn's conditions apply. The entries come from two impedance-form solves (the handle
position ``x_h`` prescribed, ``F_h`` free; ``v_h = s x_h``)::

    h11 = F_h / v_h |F_env=0 = Z(s)/s        (free-space input impedance, N·s/m)
    h21 = −v_e / v_h |F_env=0 = −x_e / x_h   (motion tracking, 1)
    h12 = F_h / F_env |v_h=0                 (force reflection, 1)
    h22 = −v_e / F_env |v_h=0 = −s x_e/F_env (output admittance, master clamped, m/(N·s))

A touch load ``M6, B6, Ke`` on the slave, if the system has one, is inside the two-port (the
system is used as given); the free-space two-port has ``M6 = B6 = Ke = 0`` on the slave.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.affine import Affine
from ..models.closed_loop import ClosedLoop
from ..models.system import System, as_loop
from ._dispatch import digital as _digital
from ._dispatch import is_digital as _is_digital
from .lowfreq import Bordered, bordered_matrices
from .phase import hybrid_delays
from .poles import finite_eigvals, spectrum

__all__ = [
    "LLEWELLYN_BORDERLINE",
    "PortProblem",
    "port_problem",
    "HybridResponse",
    "hybrid_response",
    "Llewellyn",
    "ConditionMinimum",
    "llewellyn",
    "frequency_range",
]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

_COND_MAX = 1e13  # largest condition number of the balanced K(0) for the moments
_COND_SINGULAR = 1e16  # K(s) at s ≠ 0: numerically singular (the bordered form grows as |s|³)


@dataclass(frozen=True)
class PortProblem:
    """A bordered (impedance-form) port problem of a closed loop; see the module docstring.

    Build it with :func:`port_problem`. ``names`` are the quantities it returns: the free
    inputs followed by the requested outputs, in the loop's units. Each column of the
    right-hand side is one *case* (one set of driven inputs and prescribed outputs).
    """

    names: tuple[str, ...]
    n_cases: int
    K0: Array
    """``K(0)`` without the delayed terms, unbalanced."""
    K1: Array
    """``dK/ds`` without the delayed terms: ``[[I, 0], [0, 0]]``."""
    delayed: tuple[tuple[float, Array], ...]
    """``(τ, A_τ)`` bordered to the size of ``K``: ``K(s) = K0 + s K1 − Σ e^{−sτ} A_τ``."""
    rhs: Array
    """Right-hand side, one column per case."""
    read: Array
    """Rows reading each returned quantity from the solution ``[X; W_f]``."""
    read_const: Array
    """Constant part of each returned quantity per case (``D`` times the driven inputs)."""

    def bordered(self) -> Bordered:
        """``K(s)`` as the low-frequency builder's :class:`~teleop_design.analysis.lowfreq.Bordered`
        (constant matrices: the loop at its gains)."""
        return Bordered(Affine(self.K0), Affine(self.K1),
                        tuple((tau, Affine(Ad)) for tau, Ad in self.delayed), self.n_states)

    @property
    def has_delay(self) -> bool:
        """Whether exact delays enter ``K(s)``."""
        return bool(self.delayed)

    def matrix(self, s: complex) -> NDArray[np.complex128]:
        """``K(s)`` (unbalanced)."""
        K = self.K0 + s * self.K1
        for tau, Ad in self.delayed:
            K = K - np.exp(-s * tau) * Ad
        return K

    def _balanced(self, K: NDArray[Any]) -> tuple[NDArray[Any], Array]:
        """``D⁻¹ K D`` with the diagonal ``D`` that balances ``|K|`` (identity where ``K`` has a
        zero row or column: singular anyway, reported by the solve)."""
        d = np.ones(K.shape[0])
        M = np.abs(K)
        if np.all(M.any(axis=0)) and np.all(M.any(axis=1)):
            _, T = sla.matrix_balance(M, permute=False, separate=True)
            d = np.asarray(T[0], float)
        return K * d[None, :] / d[:, None], d

    def _solve(
        self, K: NDArray[Any], rhs: NDArray[Any], where: str, limit: float = _COND_SINGULAR
    ) -> NDArray[Any]:
        Kb, d = self._balanced(K)
        cond = _skeel(Kb)
        if not np.isfinite(cond) or cond > limit:
            raise RequestError(
                f"the port problem is singular at {where} (condition {cond:.2e}): the loop has a "
                "mode there that the port neither drives nor sees (for instance a side with "
                "Kp = 0 and no spring to ground, K5 = 0), or a prescribed output that does not "
                "move (the load of an order-3 effector)"
            )
        return _solve_scaled(Kb, rhs / d[:, None]) * d[:, None]

    @property
    def n_states(self) -> int:
        """Number of loop states (the rest of ``K`` are the free inputs)."""
        return int(np.count_nonzero(np.diag(self.K1)))

    def _solve_schur(self, K: NDArray[Any], rhs: NDArray[Any]) -> NDArray[Any] | None:
        """Solve through the state resolvent and the small Schur complement, or ``None``.

        At ``|s|`` above the loop's poles the bordered matrix grows like ``|s|³`` in condition
        (its Schur complement, a compliance, falls as ``1/s²``) while ``s I − A(s)`` stays well
        conditioned: this route keeps full accuracy there.
        """
        n = self.n_states
        M = K[:n, :n]
        Mb, d = self._balanced(M)
        cond = np.linalg.cond(Mb)
        if not np.isfinite(cond) or cond > 1e12:
            return None
        cols = np.hstack([-K[:n, n:], rhs[:n]])  # s X = A X + B_f W_f + B_d w_d
        Xs = _solve_scaled(Mb, cols / d[:, None]) * d[:, None]
        q = K.shape[0] - n
        Xb, Xd = Xs[:, :q], Xs[:, q:]
        S = K[n:, :n] @ Xb + K[n:, n:]
        if q and (not np.all(np.isfinite(S)) or np.linalg.cond(S) > 1e12):
            return None
        W = np.linalg.solve(S, rhs[n:] - K[n:, :n] @ Xd) if q else np.zeros((0, rhs.shape[1]))
        return np.vstack([Xd + Xb @ W, W])

    def at(self, s: ArrayLike) -> NDArray[np.complex128]:
        """The returned quantities at complex frequencies ``s`` (rad/s).

        Each ``s`` is solved through the resolvent ``(s I − A(s))⁻¹`` and the Schur complement
        of the border where both are well conditioned, else by the balanced bordered system.

        Returns
        -------
        ndarray
            Shape ``(len(s), len(names), n_cases)``.

        Raises
        ------
        RequestError
            ``K(s)`` is singular at one of the ``s`` (a pole of the constrained system).
        """
        ss = np.atleast_1d(np.asarray(s, dtype=complex))
        out = np.empty((ss.size, len(self.names), self.n_cases), complex)
        rhs = self.rhs.astype(complex)
        for i, si in enumerate(ss):
            K = self.matrix(si)
            xi = self._solve_schur(K, rhs) if si != 0 else None
            if xi is None:
                xi = self._solve(K, rhs, f"s = {si:.6g} rad/s")
            out[i] = self.read @ xi + self.read_const
        return out

    def series(self, terms: int) -> Array:
        """Taylor coefficients at ``s = 0`` of the returned quantities, exact delays included.

        Returns
        -------
        ndarray
            Shape ``(terms, len(names), n_cases)``; coefficient ``k`` multiplies ``s^k`` and
            has the quantity's unit times ``s^k``.

        Raises
        ------
        RequestError
            ``K(0)`` is singular.
        """
        Ks = [K.const for K in self.bordered().series(terms)]
        Kb0, d0 = self._balanced(Ks[0])
        cond = _skeel(Kb0)
        if not np.isfinite(cond) or cond > _COND_MAX:
            self._solve(Ks[0], self.rhs, "s = 0", _COND_MAX)  # raises with the explanation
        lu = sla.lu_factor(Kb0)
        d = d0[:, None]
        xis: list[Array] = []
        out = np.empty((terms, len(self.names), self.n_cases))
        for k in range(terms):
            rhs = self.rhs.copy() if k == 0 else np.zeros_like(self.rhs)
            for j in range(1, min(k, len(Ks) - 1) + 1):
                rhs = rhs - Ks[j] @ xis[k - j]
            xi = sla.lu_solve(lu, rhs / d) * d
            xis.append(xi)
            out[k] = self.read @ xi + (self.read_const if k == 0 else 0.0)
        return out

    def poles(self) -> CArray | None:
        """Finite poles of the constrained system (``det K(s) = 0``), rad/s; ``None`` with delays."""
        if self.has_delay:
            return None
        Kb0, _ = self._balanced(self.K0)
        # K1 is singular (the border): the pencil's infinite eigenvalues are dropped by their
        # β (some BLAS kernels return them finite, at 6e17 rad/s), see finite_eigvals.
        z = finite_eigvals(Kb0, -self.K1)  # K1 is diagonal: unchanged by the scaling
        return z[np.lexsort((z.imag, z.real))]


def _skeel(M: NDArray[Any]) -> float:
    """Skeel's condition number ``‖ |M⁻¹| |M| ‖∞`` (``inf`` for a singular ``M``).

    It bounds the relative error of each solution component from a componentwise small
    backward error (what the scaled solves give), and unlike ``‖M‖ ‖M⁻¹‖`` it is unchanged by
    row scaling: a very stiff contact (``Ke = 1e9`` N/m) makes one row of ``K(0)`` large
    without making the solution less accurate (normwise 2e13, Skeel 8e6 at ``Ke = 1e9``).
    """
    if M.size == 0:
        return 1.0
    try:
        with np.errstate(all="ignore"):
            Mi = np.linalg.inv(M)
            c = float(np.max(np.sum(np.abs(Mi) @ np.abs(M), axis=1)))
    except np.linalg.LinAlgError:
        return math.inf
    return c if math.isfinite(c) else math.inf


def _solve_scaled(M: NDArray[Any], B: NDArray[Any]) -> NDArray[Any]:
    """``M⁻¹ B`` with componentwise accuracy for small components of the solution.

    A first solve gives the magnitudes ``|x|`` of each column's solution; the column is then
    solved again with the unknowns scaled by them and the rows equilibrated, so a component
    that is 1e-5 of the largest (a position coupled through a controller, seen at high
    frequency) keeps its relative digits instead of an error of ``eps·‖x‖``.
    """
    X = np.linalg.solve(M, B)
    out = np.empty_like(X)
    for j in range(X.shape[1]):
        mag = np.abs(X[:, j])
        top = float(np.max(mag)) if mag.size else 0.0
        if top == 0 or not np.isfinite(top):
            out[:, j] = X[:, j]
            continue
        dcol = np.maximum(mag, 1e-16 * top)
        MD = M * dcol[None, :]
        row = np.max(np.abs(MD), axis=1)
        row = np.where(row > 0, row, 1.0)
        out[:, j] = dcol * np.linalg.solve(MD / row[:, None], B[:, j] / row)
    return out


@with_single_blas_thread
def port_problem(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    free: Sequence[str],
    prescribed: Sequence[str],
    cases: Sequence[Mapping[str, float]],
    read: Sequence[str] = (),
) -> PortProblem:
    """Set up a bordered port problem on ``loop`` (see the module docstring).

    Parameters
    ----------
    system
        A :class:`System` (then ``gains`` are its gains) or a :class:`ClosedLoop` (then
        ``gains``, if given, are applied on top of its own); see :func:`as_loop`.
    gains
        Gain values (missing gains are 0).
    free
        Inputs left as unknowns (forces found from imposed motions).
    prescribed
        Outputs imposed, as many as ``free``.
    cases
        For each case, values of driven inputs and prescribed outputs (missing ones are 0).
    read
        Outputs to return besides the free inputs.

    Raises
    ------
    RequestError
        Unknown names, or ``free`` and ``prescribed`` of different lengths.
    """
    if len(free) != len(prescribed):
        raise RequestError(
            f"a port problem needs as many free inputs as prescribed outputs, got {list(free)} "
            f"and {list(prescribed)}"
        )
    loop = as_loop(system, gains)
    inputs = [s.name for s in loop.inputs]
    outputs = [s.name for s in loop.outputs]
    for name in free:
        if name not in inputs:
            raise RequestError(f"the loop has no input {name!r} (inputs: {', '.join(inputs)})")
    for name in (*prescribed, *read):
        if name not in outputs:
            raise RequestError(f"the loop has no output {name!r} (outputs: {', '.join(outputs)})")
    for case in cases:
        for name in case:
            if name not in inputs and name not in prescribed:
                raise RequestError(f"a case sets {name!r}, which is neither an input nor prescribed")
            if name in free:
                raise RequestError(f"a case sets the free input {name!r}")
    r = loop.realize()
    n = r.A.shape[0]
    fi = [inputs.index(k) for k in free]
    di = [i for i in range(len(inputs)) if i not in fi]
    ci = [outputs.index(k) for k in prescribed]
    q = len(fi)
    N = n + q
    bl = bordered_matrices(
        np.eye(n), Affine(r.A), Affine(r.B), Affine(r.C), Affine(r.D),
        [(tau, Affine(Ad)) for tau, Ad in r.delayed], fi, ci,
    )
    K0, K1 = bl.K0.const, bl.K1.const
    delayed = [(tau, M.const) for tau, M in bl.delayed]
    rhs = np.zeros((N, len(cases)))
    wd_all = np.zeros((len(inputs), len(cases)))
    for j, case in enumerate(cases):
        wd = np.zeros(len(inputs))
        for i in di:
            wd[i] = case.get(inputs[i], 0.0)
        wd_all[:, j] = wd
        rhs[:n, j] = r.B @ wd
        rhs[n:, j] = np.array([case.get(k, 0.0) for k in prescribed]) - r.D[ci] @ wd
    names = tuple(free) + tuple(read)
    rows = np.zeros((len(names), N))
    const = np.zeros((len(names), len(cases)))
    for i in range(q):
        rows[i, n + i] = 1.0
    for i, name in enumerate(read):
        o = outputs.index(name)
        rows[q + i, :n] = r.C[o]
        rows[q + i, n:] = r.D[o, fi]
        const[q + i] = r.D[o] @ wd_all
    return PortProblem(
        names, len(cases), K0, K1, tuple(delayed), rhs, rows, const
    )


# --------------------------------------------------------------------------- hybrid matrix


def _teleop_loop(system: System | ClosedLoop, gains: Mapping[str, float] | None) -> ClosedLoop:
    loop = as_loop(system, gains)
    inputs = {s.name for s in loop.inputs}
    if not {"F_h", "F_e"} <= inputs:
        raise RequestError("the two-port needs a teleoperator (inputs F_h and F_e)")
    return loop


def _hybrid_problem(loop: ClosedLoop) -> PortProblem:
    # Case 0: handle position x_h = 1 imposed, F_env = 0.  Case 1: handle clamped, F_env = 1,
    # that is F_e = −1 (F_e is the force on the slave's load).
    return port_problem(
        loop, free=("F_h",), prescribed=("x_h",),
        cases=({"x_h": 1.0, "F_e": 0.0}, {"x_h": 0.0, "F_e": -1.0}), read=("x_e",),
    )


def _hybrid_from(sol: CArray, s: CArray) -> tuple[CArray, CArray, CArray, CArray, CArray]:
    Z = sol[:, 0, 0]  # F_h per x_h
    T = sol[:, 1, 0]  # x_e per x_h
    with np.errstate(divide="ignore", invalid="ignore"):
        h11 = Z / s
    h21 = -T
    h12 = sol[:, 0, 1]
    h22 = -s * sol[:, 1, 1]
    return Z, h11, h12, h21, h22


@dataclass(frozen=True)
class HybridResponse:
    """Free-space impedance and Hannaford's hybrid parameters over frequency.

    Attributes
    ----------
    omega
        Frequencies, rad/s.
    Z
        Dynamic stiffness ``F_h / x_h`` with the slave's port free (N/m).
    h11
        Input impedance ``F_h / v_h`` (N·s/m); ideal 0.
    h12
        Force reflection ``F_h / F_env`` with the master clamped (1); ideal 1.
    h21
        Motion tracking ``−v_e / v_h`` (1); ideal −1.
    h22
        Output admittance ``−v_e / F_env`` with the master clamped (m/(N·s)); ideal 0.
    delays
        The exact delay (s) each response carries as a factor ``e^{−jωT}`` (keys ``"Z"``,
        ``"h11"``, ...; :func:`~teleop_design.analysis.phase.hybrid_delays`), for unwrapping
        its phase without aliasing.
    """

    omega: Array
    Z: CArray
    h11: CArray
    h12: CArray
    h21: CArray
    h22: CArray
    delays: Mapping[str, float] = field(default_factory=dict)

    @property
    def H(self) -> CArray:
        """The hybrid matrix at each frequency, shape ``(len(omega), 2, 2)``."""
        return np.stack(
            [np.stack([self.h11, self.h12], -1), np.stack([self.h21, self.h22], -1)], -2
        )



def frequency_range(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    extra: Sequence[complex] = (),
) -> tuple[float, float]:
    """A frequency range (rad/s) covering the dynamics of the loop of ``system`` at ``gains``
    (:func:`as_loop`).

    From a hundredth of the smallest nonzero pole magnitude to a hundred times the largest
    (the delay-free poles, with ``1/τ`` for each exact delay ``τ`` and the ``extra`` poles).
    A pole below 1e-8 of the largest magnitude counts as a pole at ``s = 0`` (a free drift).
    """
    loop = as_loop(system, gains)
    mags = list(np.abs(spectrum(loop).poles)) + [abs(p) for p in extra]
    mags += [1.0 / tau for tau, _ in loop.delayed if tau > 0]
    mags = [m for m in mags if np.isfinite(m)]
    top = max(mags, default=0.0)
    mags = [m for m in mags if m > 1e-8 * top]
    if not mags:
        return 1e-2, 1e2
    return 1e-2 * min(mags), 1e2 * max(mags)


@with_single_blas_thread
def hybrid_response(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    omega: ArrayLike | None = None,
) -> HybridResponse:
    """Free-space impedance and hybrid matrix at ``s = jω``, exact delays included.

    Parameters
    ----------
    system
        A :class:`Teleoperator` (or its closed loop), used as given: a touch load on the slave
        is inside the two-port.
    gains
        Gain values (missing gains are 0; default for a loop: its own).
    omega
        Frequencies (rad/s, positive); default 400 log-spaced points over
        :func:`frequency_range`.

    Raises
    ------
    RequestError
        Not a teleoperator, non-positive frequencies, or a frequency at a pole of the
        clamped-master system.
    """
    if _is_digital(system):  # a digital controller: the fundamental, to Nyquist
        return _digital("hybrid_response")(system, gains, omega)
    loop = _teleop_loop(system, gains)
    prob = _hybrid_problem(loop)
    if omega is None:
        lo, hi = frequency_range(loop, extra=prob.poles() if prob.poles() is not None else ())
        w = np.geomspace(lo, hi, 400)
    else:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise RequestError("omega must be a 1-D array of positive frequencies (rad/s)")
    s = 1j * w
    Z, h11, h12, h21, h22 = _hybrid_from(prob.at(s), s)
    return HybridResponse(w, Z, h11, h12, h21, h22, hybrid_delays(loop))


# --------------------------------------------------------------------------- Llewellyn


@dataclass(frozen=True)
class ConditionMinimum:
    """The smallest value of one of Llewellyn's conditions and where it occurs.

    ``value`` has the condition's unit (N·s/m for Re h11, m/(N·s) for Re h22, 1 for the
    product condition); ``omega`` is in rad/s.
    """

    value: float
    omega: float


@dataclass(frozen=True)
class Llewellyn:
    """Llewellyn's absolute-stability test of the hybrid matrix over frequency.

    The two-port is absolutely stable (stable with every passive operator and environment)
    when its own poles are stable (``clamped_stable``: the system with the master clamped,
    ``v_h = 0``, and the slave's port free, ``F_env = 0``; ``h11 = Z/s`` may keep a simple pole
    at ``s = 0`` from a spring to ground, which is passive) and, at every ``ω``::

        Re h11 >= 0,   Re h22 >= 0,
        2 Re h11 Re h22 − Re(h12 h21) − |h12 h21| >= 0

    The last condition is ``η >= 1`` for Llewellyn's stability parameter
    ``η = (2 Re h11 Re h22 − Re(h12 h21)) / |h12 h21|`` where ``h12 h21 ≠ 0``.

    Attributes
    ----------
    holds
        All three conditions hold on the tested range, each within 1e-9 of the magnitude it
        is formed from (``|h11|``, ``|h22|``, ``2 |Re h11 Re h22| + |h12 h21|``), and
        ``clamped_stable`` is not ``False``.
    worst_omega, worst_value
        Where ``η`` is smallest on the range (rad/s) and its value (1; absolute stability
        needs ``>= 1``); where ``h12 h21 = 0`` on the whole range, the product condition's.
    re_h11, re_h22, product, eta
        The minimum of each condition (and of ``η``, ``None`` if ``h12 h21 ≡ 0``) with its
        frequency.
    clamped_stable
        Whether the poles of the clamped-master system are in the open left half-plane
        (``None`` with exact delays: not decided here).
    clamped_abscissa
        Largest real part of those poles, rad/s (``None`` with exact delays).
    omega_range
        The tested range, rad/s.
    borderline
        Why the verdict is borderline, one sentence each; empty when it is clear. A verdict
        is borderline where the smallest ``η`` (or, without ``η``, the product condition
        relative to its magnitude) is within :data:`LLEWELLYN_BORDERLINE` of its bound, or
        where that minimum sits at an end of the tested range (the conditions may go lower
        outside it).
    """

    holds: bool
    worst_omega: float
    worst_value: float
    re_h11: ConditionMinimum
    re_h22: ConditionMinimum
    product: ConditionMinimum
    eta: ConditionMinimum | None
    clamped_stable: bool | None
    clamped_abscissa: float | None
    omega_range: tuple[float, float]
    borderline: tuple[str, ...] = ()


LLEWELLYN_BORDERLINE = 1e-6
"""Relative distance of the smallest ``η`` from 1 (or of the product condition from 0) below
which :func:`llewellyn` calls its verdict borderline. The conditions are computed to about
1e-9 of their magnitudes (the test's own tolerance); Table 1 gives the parameters to 3 or 4
significant digits, so a margin below 1e-6 is decided by digits the model does not have."""


def _borderline(worst: ConditionMinimum, is_eta: bool, against: float, product_ok: bool,
                lo: float, hi: float) -> tuple[str, ...]:
    """The reasons the verdict at ``worst`` is borderline (see :attr:`Llewellyn.borderline`)."""
    why = []
    if is_eta:
        gap, what = worst.value - 1.0, f"the smallest eta, {worst.value:.12g}, is"
    else:
        gap, what = worst.value / max(against, 1e-300), "the product condition is"
    if np.isfinite(gap) and abs(gap) <= LLEWELLYN_BORDERLINE:
        bound = "1" if is_eta else "0"
        why.append(f"{what} within {LLEWELLYN_BORDERLINE:g} (relative) of {bound}")
    elif is_eta and gap < 0 and product_ok:
        why.append(f"{what} below 1 where |h12 h21| is negligible: the product condition holds "
                   "there only within its tolerance (1e-9 of its magnitude)")
    for end, name in ((lo, "lowest"), (hi, "highest")):
        if abs(worst.omega - end) <= 1e-6 * end:
            side = "below" if name == "lowest" else "above"
            why.append(f"its minimum sits at the {name} tested frequency, {end:.6g} rad/s: "
                       f"it may be smaller {side} the range")
    return tuple(why)


def _conditions(prob: PortProblem, w: Array) -> Array:
    """Rows: Re h11, Re h22, the product condition, η (``inf`` where ``h12 h21 = 0``), and the
    magnitudes the first three are measured against (``|h11|``, ``|h22|``,
    ``2 |Re h11 Re h22| + |h12 h21|``), at the frequencies ``w``."""
    s = 1j * np.asarray(w, float)
    _, h11, h12, h21, h22 = _hybrid_from(prob.at(s), s)
    p = h12 * h21
    mag = np.abs(p)
    # |p| + Re p without cancellation where Re p < 0 (the usual case: h12 > 0, h21 < 0).
    with np.errstate(divide="ignore", invalid="ignore"):
        plus = np.where(p.real >= 0, mag + p.real, p.imag**2 / (mag - p.real))
    plus = np.where(mag == 0, 0.0, plus)
    a, b = h11.real, h22.real
    prod = 2 * a * b - plus
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(mag > 0, 1.0 + prod / mag, np.inf)
    return np.array([a, b, prod, eta, np.abs(h11), np.abs(h22), 2 * np.abs(a * b) + mag])


@with_single_blas_thread
def llewellyn(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    omega_range: tuple[float, float] | None = None,
    points_per_decade: int = 60,
) -> Llewellyn:
    """Llewellyn's absolute-stability test of Hannaford's hybrid matrix.

    Each condition is evaluated exactly at a log-spaced grid of frequencies (with the
    frequencies of the loop's and the clamped system's poles added), and its smallest grid
    value is refined by a bounded scalar minimisation (in ``log ω``) between the neighbouring
    grid points.

    Parameters
    ----------
    system
        A :class:`Teleoperator` (or its closed loop), as given (a touch load on the slave is
        inside the two-port).
    gains
        Gain values.
    omega_range
        ``(low, high)`` in rad/s; default :func:`frequency_range` (under a digital controller:
        up to the Nyquist frequency, on the fundamental two-port; the clamped system's
        stability is then not checked, ``clamped_stable`` ``None``).
    points_per_decade
        Grid density.

    Raises
    ------
    RequestError
        Not a teleoperator, or a bad range.
    """
    if _is_digital(system):
        # the fundamental two-port of the sampled-data loop, up to the Nyquist frequency; the
        # clamped system's poles are not formed (its stability is not part of the verdict)
        sloop = _digital("as_sampled")(system, gains)
        prob = _digital("hybrid_problem")(sloop)
        poles = None
        marks_loop = [p for p in sloop.poles() if np.isfinite(p)]
        if omega_range is None:
            grid0 = _digital("default_omega")(system, sloop)
            omega_range = (float(grid0[0]), float(grid0[-1]))
    else:
        loop = _teleop_loop(system, gains)
        prob = _hybrid_problem(loop)
        poles = prob.poles()
        marks_loop = list(spectrum(loop).poles)
    if omega_range is None:
        lo, hi = frequency_range(loop, extra=poles if poles is not None else ())
    else:
        lo, hi = (float(v) for v in omega_range)
        if not (0 < lo < hi < np.inf):
            raise RequestError(f"omega_range must satisfy 0 < low < high < inf, got {omega_range}")
    if points_per_decade < 2:
        raise RequestError(f"points_per_decade must be at least 2, got {points_per_decade}")
    count = max(int(np.ceil(points_per_decade * np.log10(hi / lo))), 10)
    grid = list(np.geomspace(lo, hi, count))
    marks = marks_loop + (list(poles) if poles is not None else [])
    grid += [abs(p.imag) for p in marks if lo < abs(p.imag) < hi]
    grid += [abs(p) for p in marks if lo < abs(p) < hi]
    w = np.unique(np.asarray(grid, float))
    values = _conditions(prob, w)

    def refine(k: int) -> tuple[ConditionMinimum, float]:
        """Refined minimum of row ``k`` and the magnitude it is measured against there."""
        i = int(np.argmin(values[k]))
        best = (float(values[k, i]), float(w[i]))
        left, right = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
        if right > left and np.isfinite(best[0]):

            def f(u: float) -> float:
                return float(_conditions(prob, np.array([np.exp(u)]))[k, 0])

            res = minimize_scalar(
                f, bounds=(np.log(left), np.log(right)), method="bounded",
                options={"xatol": 1e-10},
            )
            if res.success and res.fun < best[0]:
                best = (float(res.fun), float(np.exp(res.x)))
        against = float(_conditions(prob, np.array([best[1]]))[min(k + 4, 6), 0])
        return ConditionMinimum(*best), against

    (m11, s11), (m22, s22), (mp, sp) = refine(0), refine(1), refine(2)
    ok = m11.value >= -1e-9 * s11 and m22.value >= -1e-9 * s22 and mp.value >= -1e-9 * sp
    me = refine(3)[0] if np.any(np.isfinite(values[3])) else None
    worst = me if me is not None else mp
    borderline = _borderline(worst, me is not None, sp, mp.value >= -1e-9 * sp, float(lo),
                             float(hi))
    if poles is None:
        cs, ca = None, None
    else:
        # h11 = Z/s adds no pole of K; the poles of K are those of the clamped system.
        ca = float(np.max(poles.real)) if poles.size else -np.inf
        tol_p = 1e-12 * max(1.0, float(np.max(np.abs(poles)))) if poles.size else 0.0
        cs = bool(ca < -tol_p)
    holds = bool(ok and cs is not False)
    return Llewellyn(
        holds, worst.omega, worst.value, m11, m22, mp, me, cs, ca, (float(lo), float(hi)),
        borderline,
    )

