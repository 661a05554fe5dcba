"""Closed-loop poles, computed with scaling and a conditioning check."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..models.closed_loop import ClosedLoop

__all__ = ["Spectrum", "spectrum", "eigvals_scaled", "damping"]


@dataclass(frozen=True)
class Spectrum:
    """The closed-loop poles at fixed gains (no delay), rad/s.

    ``stable`` is decided with the tolerance ``tol`` (rad/s) on the real parts: a pole with
    ``|Re s| <= tol`` counts as on the axis, so not stable.
    """

    poles: NDArray[np.complex128]
    spectral_abscissa: float
    stable: bool
    tol: float
    condition: float
    """Largest eigenvalue condition number of the balanced matrix (sensitivity of a pole)."""


def eigvals_scaled(A: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Eigenvalues of ``A`` after diagonal balancing, sorted by real part then imaginary part."""
    if A.shape[0] == 0:
        return np.zeros(0, complex)
    Ab, _ = sla.matrix_balance(A, permute=False)
    ev = np.linalg.eigvals(Ab)
    return ev[np.lexsort((ev.imag, ev.real))]


@with_single_blas_thread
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
    cond = float(np.max(num / np.maximum(den, 1e-300))) if w.size else 1.0
    scale = max(1.0, float(np.max(np.abs(w)))) if w.size else 1.0
    tol = 1e-12 * scale * cond
    sa = float(np.max(w.real)) if w.size else -np.inf
    return Spectrum(w, sa, bool(sa < -tol), tol, cond)


def damping(poles: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Damping ratio ``−Re s / |s|`` of each pole (1 for a pole at the origin)."""
    mag = np.abs(poles)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(mag > 0, -poles.real / mag, 1.0)
    return z
