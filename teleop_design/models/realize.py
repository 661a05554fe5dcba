"""python-control systems as matrices: a transfer function realized minimally.

python-control converts a MIMO transfer function to state space only with Slycot; this module
does it with numpy alone. Each entry is realized in controllable canonical form, the entries
are stacked, and the stack is cut to its controllable and observable part by orthogonal
staircase steps (Van Dooren, "The generalized eigenstructure problem in linear system
theory", 1981): the result is minimal, its order the McMillan degree.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelError

__all__ = ["realize_control", "minimal_realization", "tf_entry_realization"]

Array = NDArray[np.float64]

_RANK_TOL = 1e-10
"""Relative singular-value threshold of the staircase's rank decisions (of the balanced
model's norm): a direction whose weight falls below it is uncontrollable or unobservable."""
_COMMON_TOL = 1e-8
"""A root of the denominator where the numerator is below this fraction of its size there is
a common factor (a cancelled pole)."""


def realize_control(
    system: Any,
) -> tuple[Array, Array, Array, Array, tuple[str, ...], tuple[str, ...], tuple[str, ...] | None]:
    """``(A, B, C, D, inputs, outputs, states)`` of a continuous-time python-control system.

    A ``StateSpace`` is taken as it is (its state labels kept); a ``TransferFunction`` is
    realized minimally (:func:`minimal_realization`), its states named ``x1 … xn``.

    Raises
    ------
    ModelError
        Not a python-control ``StateSpace`` or ``TransferFunction``, a discrete-time system,
        or an improper or non-minimal entry (``key="model"``).
    """
    import control

    if not isinstance(system, (control.StateSpace, control.TransferFunction)):
        raise ModelError(
            f"expected a control.StateSpace or control.TransferFunction, got "
            f"{type(system).__name__}", key="model")
    if system.dt not in (0, None):
        raise ModelError(
            f"the device model is discrete-time (dt = {system.dt}): give the continuous plant",
            key="model")
    inputs = tuple(system.input_labels)
    outputs = tuple(system.output_labels)
    if isinstance(system, control.StateSpace):
        return (np.asarray(system.A, float), np.asarray(system.B, float),
                np.asarray(system.C, float), np.asarray(system.D, float),
                inputs, outputs, tuple(system.state_labels))
    p, m = system.noutputs, system.ninputs
    blocks = []
    for i in range(p):
        for j in range(m):
            where = f"{outputs[i]}/{inputs[j]}"
            a, b, c, d = tf_entry_realization(system.num[i][j], system.den[i][j], where)
            blocks.append((i, j, a, b, c, d))
    n = sum(blk[2].shape[0] for blk in blocks)
    A = np.zeros((n, n))
    B = np.zeros((n, m))
    C = np.zeros((p, n))
    D = np.zeros((p, m))
    k = 0
    for i, j, a, b, c, d in blocks:
        r = a.shape[0]
        A[k:k + r, k:k + r] = a
        B[k:k + r, j] = b[:, 0]
        C[i, k:k + r] = c[0]
        D[i, j] = d
        k += r
    A, B, C = minimal_realization(A, B, C)
    return A, B, C, D, inputs, outputs, None


def tf_entry_realization(
    num: Any, den: Any, where: str = "the transfer function"
) -> tuple[Array, Array, Array, float]:
    """Controllable canonical form ``(a, b, c, d)`` of one proper SISO entry ``num/den``.

    Raises
    ------
    ModelError
        Non-finite coefficients, a zero denominator, an improper entry, or a common factor of
        numerator and denominator (``key="model"``).
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ModelError(f"{where}: the coefficients must be finite", key="model")
    if den.size == 0:
        raise ModelError(f"{where}: the denominator is zero", key="model")
    if num.size == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 0.0
    if num.size > den.size:
        raise ModelError(
            f"{where} is improper (numerator degree {num.size - 1} above denominator degree "
            f"{den.size - 1}): a physical device's response is proper", key="model")
    num, den = num / den[0], den / den[0]
    for r in np.roots(den):
        powers = np.abs(r) ** np.arange(num.size - 1, -1, -1)
        size = float(np.abs(num) @ powers)
        if size > 0 and abs(np.polyval(num, r)) <= _COMMON_TOL * size:
            raise ModelError(
                f"{where} is not minimal: numerator and denominator share the factor "
                f"{_factor(r)}; cancel it, or give the state space if the hidden mode is "
                "meant", key="model")
    nd = den.size - 1
    numf = np.concatenate([np.zeros(den.size - num.size), num])
    d = float(numf[0])
    rest = numf[1:] - d * den[1:]
    if nd == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), d
    a = np.zeros((nd, nd))
    a[0] = -den[1:]
    a[1:, :-1] = np.eye(nd - 1)
    b = np.zeros((nd, 1))
    b[0, 0] = 1.0
    c = rest[None, :]
    return a, b, c, d


def _factor(r: complex) -> str:
    """The real factor of a root: ``(s + 2)``, ``s`` at the origin, ``(s² + 2 s + 5)`` for
    a complex pair ``−1 ± 2j``."""
    def term(c: float, power: str) -> str:
        return f" {'-' if c < 0 else '+'} {abs(c):.6g}{power}"

    if abs(r.imag) <= 1e-12 * max(abs(r), 1.0):
        x = float(r.real)
        return "s" if x == 0 else f"(s{term(-x, '')})"
    b, c = -2.0 * float(r.real), float(abs(r)) ** 2
    return f"(s²{term(b, ' s') if b else ''}{term(c, '')})"


def minimal_realization(A: Array, B: Array, C: Array) -> tuple[Array, Array, Array]:
    """The controllable and observable part of ``(A, B, C)`` (the same transfer function).

    Balanced first (a diagonal similarity), then two orthogonal staircase reductions; rank
    decisions at :data:`_RANK_TOL` of the balanced model's norm.
    """
    from scipy.linalg import matrix_balance

    if A.shape[0] == 0:
        return A, B, C
    Ab, T = matrix_balance(A, permute=False, separate=True)
    s = T[0] if isinstance(T, tuple) else np.diag(T)
    Bb, Cb = B / s[:, None], C * s[None, :]
    Q = _reachable_basis(Ab, Bb)
    Ab, Bb, Cb = Q.T @ Ab @ Q, Q.T @ Bb, Cb @ Q
    Q = _reachable_basis(Ab.T, Cb.T)
    return Q.T @ Ab @ Q, Q.T @ Bb, Cb @ Q


def _reachable_basis(A: Array, B: Array) -> Array:
    """An orthonormal basis of the reachable subspace of ``(A, B)``."""
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1e-300)
    tol = _RANK_TOL * scale
    Q = np.zeros((n, 0))
    X = B
    while Q.shape[1] < n:
        for _ in range(2):  # orthogonalise twice (Gram–Schmidt loses orthogonality once)
            X = X - Q @ (Q.T @ X)
        if X.size == 0:
            break
        U, sv, _ = np.linalg.svd(X, full_matrices=False)
        r = int(np.sum(sv > tol))
        if r == 0:
            break
        Q = np.hstack([Q, U[:, :r]])
        X = A @ U[:, :r]
    return Q
