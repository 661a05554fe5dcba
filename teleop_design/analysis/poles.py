"""Closed-loop poles, computed with scaling and a conditioning check."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ..models.closed_loop import ClosedLoop

__all__ = ["Spectrum", "spectrum", "eigvals_scaled", "damping", "finite_eigvals"]


_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Spectrum:
    """The closed-loop poles at fixed gains (no delay), rad/s.

    Stability is decided pole by pole from an error bound. The eigenvalues come from a
    backward-stable QR iteration on the balanced matrix ``A_b``: they are exact for
    ``A_b + E`` with ``‖E‖₂ ≤ δ = 10 n ε ‖A_b‖₂``, so each computed pole lies within
    ``κ_i δ`` (to first order) of a true one, ``κ_i`` its eigenvalue condition number. A pole
    with ``Re s < −κ_i δ`` is certainly stable, one with ``Re s > κ_i δ`` certainly unstable;
    one within its bound of the axis is *undecided* at this conditioning, and so is the loop
    (``stability == "undecided"``, ``stable`` False).
    """

    poles: NDArray[np.complex128]
    spectral_abscissa: float
    stable: bool
    tol: float
    """The largest error bound ``κ_i δ`` among the poles, rad/s."""
    condition: float
    """Largest eigenvalue condition number of the balanced matrix (sensitivity of a pole)."""
    bounds: NDArray[np.float64] | None = None
    """Error bound ``κ_i δ`` of each pole, rad/s."""
    stability: Literal["stable", "unstable", "undecided"] = "stable"
    """The decision: ``"undecided"`` where a pole is within its error bound of the axis."""

    @property
    def reason(self) -> str | None:
        """Why the decision is ``"undecided"`` (``None`` otherwise)."""
        if self.stability != "undecided" or self.bounds is None:
            return None
        i = int(np.argmax(np.where(np.abs(self.poles.real) <= self.bounds, self.bounds, -1.0)))
        return (
            f"the pole at {self.poles[i].real:.6g}{self.poles[i].imag:+.6g}j rad/s lies within "
            f"its error bound ({self.bounds[i]:.3g} rad/s, from its eigenvalue condition "
            "number) of the imaginary axis"
        )


def finite_eigvals(M: NDArray[np.float64], N: NDArray[np.float64]) -> NDArray[np.complex128]:
    """The finite eigenvalues of the pencil ``M − λ N`` (``N`` may be singular).

    QZ gives ``λ = α/β`` with ``|α| ≤ ‖M‖``, ``|β| ≤ ‖N‖`` and a backward error of about
    ``n ε ‖N‖`` in the triangular ``β``; an eigenvalue at infinity comes out with a ``β`` of
    that size, which some BLAS kernels leave nonzero (a "pole" at 6e17 rad/s with OpenBLAS's
    Sandybridge kernel, exactly infinite with Haswell). An eigenvalue is kept as finite only
    if ``|β| > 100 n ε ‖N‖₂``.
    """
    n = M.shape[0]
    if n == 0:
        return np.zeros(0, complex)
    ab = sla.eigvals(M, N, homogeneous_eigvals=True, check_finite=False)
    alpha, beta = ab[0], ab[1]
    tol = 100 * n * _EPS * float(np.linalg.norm(N, 2))
    keep = np.abs(beta) > tol
    return alpha[keep] / beta[keep]


def eigvals_scaled(A: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Eigenvalues of ``A`` after diagonal balancing, sorted by real part then imaginary part."""
    if A.shape[0] == 0:
        return np.zeros(0, complex)
    Ab, _ = sla.matrix_balance(A, permute=False)
    ev = np.linalg.eigvals(Ab)
    return ev[np.lexsort((ev.imag, ev.real))]


def spectrum(loop: ClosedLoop, gains: Mapping[str, float] | None = None) -> Spectrum:
    """Poles, spectral abscissa and stability of the loop without delay.

    Parameters
    ----------
    loop
        The closed loop. Its exact delays, if any, are set to zero here; see
        :mod:`teleop_design.analysis.delay` for the delay system.
    gains
        Gain values (default: the loop's nominal gains).
    """
    r = loop.realize(gains)
    A = r.A + sum((M for _, M in r.delayed), np.zeros_like(r.A))
    Ab, _ = sla.matrix_balance(A, permute=False)
    w, vl, vr = sla.eig(Ab, left=True, right=True)
    order = np.lexsort((w.imag, w.real))
    w, vl, vr = w[order], vl[:, order], vr[:, order]
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    kappa = num / np.maximum(den, 1e-300)
    cond = float(np.max(kappa)) if w.size else 1.0
    delta = 10 * w.size * _EPS * (float(np.linalg.norm(Ab, 2)) if w.size else 0.0)
    bounds = kappa * delta
    tol = float(np.max(bounds)) if w.size else 0.0
    sa = float(np.max(w.real)) if w.size else -np.inf
    if np.any(w.real > bounds):
        verdict: Literal["stable", "unstable", "undecided"] = "unstable"
    elif np.all(w.real < -bounds):
        verdict = "stable"
    else:
        verdict = "undecided"
    return Spectrum(w, sa, verdict == "stable", tol, cond, bounds, verdict)


def damping(poles: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Damping ratio ``−Re s / |s|`` of each pole (1 for a pole at the origin)."""
    mag = np.abs(poles)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(mag > 0, -poles.real / mag, 1.0)
    return z
