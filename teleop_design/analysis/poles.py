"""Closed-loop poles, computed with scaling and a conditioning check."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from .._threads import with_single_blas_thread
from ..models.closed_loop import ClosedLoop
from ..models.digital import SampledLoop
from ..models.system import System, as_loop
from ._dispatch import digital as _digital

__all__ = ["Spectrum", "spectrum", "eigvals_scaled", "damping", "finite_eigvals", "distance_to_axis"]


_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Spectrum:
    """The closed-loop poles at fixed gains (no delay), rad/s.

    Stability is decided from the backward error of the eigenvalues. They come from a
    backward-stable QR iteration on the balanced matrix ``A_b``: exact for ``A_b + E`` with
    ``‖E‖₂ ≤ δ = 10 n ε ‖A_b‖₂`` (``tol``). The count of poles right of the imaginary axis is
    the same for every matrix within ``δ`` of ``A_b`` when its distance to the axis,
    ``β = min_ω σ_min(A_b − jωI)``, exceeds ``δ``; the decision is made where ``β > 2δ`` (the
    second ``δ`` for the rounding in ``σ_min`` itself), and is ``"undecided"`` otherwise,
    ``stable`` then False. Unlike a first-order bound ``κ_i δ`` per pole, this holds for a
    (nearly) defective double pole, whose condition number ``κ_i`` (5e10 to above 1e12 for
    fig9a's two identical lags) changes with the BLAS kernel.
    """

    poles: NDArray[np.complex128]
    spectral_abscissa: float
    stable: bool
    tol: float
    """``δ``, the backward error of the eigenvalues, rad/s."""
    condition: float
    """Largest eigenvalue condition number of the balanced matrix (sensitivity of a pole)."""
    bounds: NDArray[np.float64] | None = None
    """First-order error estimate ``κ_i δ`` of each pole, rad/s (information only)."""
    distance: float = math.inf
    """``β``, the distance of ``A_b`` to a matrix with a pole on the imaginary axis, rad/s."""
    stability: Literal["stable", "unstable", "undecided"] = "stable"
    """The decision: ``"undecided"`` where ``β ≤ 2δ`` (a pole within rounding of the axis)."""
    drift: int = 0
    """Number of free drift modes (:meth:`~teleop_design.models.ClosedLoop.drift_modes`):
    poles at ``s = 0`` that no gain moves. The loop is then not asymptotically stable for any
    gains (``"undecided"`` where the rest is stable, ``"unstable"`` where it is not)."""
    sample_period: float | None = None
    """``Ts`` (s) of a digital controller's loop (:mod:`teleop_design.analysis.sampled`), else
    ``None``. Its ``poles`` are then the discrete poles mapped to ``s = ln z / Ts``, ``tol``
    and ``distance`` the z-plane ``δ`` and ``β`` (to the unit circle) divided by ``Ts``."""
    poles_z: NDArray[np.complex128] | None = None
    """The discrete poles ``z`` (eigenvalues of the transition ``F``), sorted by modulus, of a
    digital loop; ``None`` for a continuous one."""
    spectral_radius: float | None = None
    """``ρ = max |z|`` of a digital loop (stable: ``ρ < 1``); ``None`` for a continuous one."""
    tol_z: float | None = None
    """``δ`` in the z-plane (dimensionless) of a digital loop."""
    distance_z: float | None = None
    """``β = min_θ σ_min(F_b − e^{jθ} I)`` (dimensionless) of a digital loop."""

    @property
    def reason(self) -> str | None:
        """Why the decision is ``"undecided"`` (``None`` otherwise)."""
        if self.stability != "undecided" or self.bounds is None:
            return None
        if self.drift:
            return (
                f"{self.drift} pole{'s' if self.drift > 1 else ''} at s = 0 that no gain moves "
                "(a free drift: no spring to ground at either side's port, so master and slave "
                "displaced together meet no force); give a port a spring to ground, such as the "
                "operator's grasp on the master (Teleoperator.with_port_load)"
            )
        i = int(np.argmax(self.poles.real))
        if self.sample_period is not None:
            return (
                f"a change of {self.distance_z:.3g} in the transition matrix, below twice the "
                f"eigenvalues' backward error {self.tol_z:.3g}, puts a discrete pole on the "
                f"unit circle (the largest |z| is {self.spectral_radius:.9g})"
            )
        return (
            f"a change of {self.distance:.3g} rad/s, below twice the eigenvalues' backward "
            f"error {self.tol:.3g} rad/s, puts a pole on the imaginary axis (the rightmost is "
            f"at {self.poles[i].real:.6g}{self.poles[i].imag:+.6g}j rad/s)"
        )


def distance_to_axis(A: NDArray[np.float64], poles: NDArray[np.complex128]) -> float:
    """``β = min_{ω ≥ 0} σ_min(A − jωI)`` (rad/s), the smallest perturbation (2-norm) that
    puts an eigenvalue of ``A`` on the imaginary axis (``A`` real: ``ω ≥ 0`` suffices).

    ``σ_min`` is evaluated at ``ω = 0``, at ``|Im λ|`` of every pole (where its dips lie: the
    exact minimum for a normal matrix) and on a logarithmic grid up to ten times the largest
    pole, and each local minimum is refined by bounded Brent.
    """
    n = A.shape[0]
    if n == 0:
        return math.inf
    eye = np.eye(n)

    def smin(w: float) -> float:
        return float(np.linalg.svd(A - 1j * w * eye, compute_uv=False)[-1])

    top = 10.0 * max(float(np.max(np.abs(poles))), 1.0)
    grid = np.unique(np.r_[0.0, np.abs(poles.imag), np.geomspace(top * 1e-8, top, 60)])
    vals = np.array([smin(w) for w in grid])
    best = float(np.min(vals))
    for i in np.argsort(vals)[:4]:
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        if hi > lo:
            r = minimize_scalar(smin, bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-12 * max(hi, 1.0)})
            best = min(best, float(r.fun))
    return best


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


@with_single_blas_thread
def spectrum(system: System | ClosedLoop | SampledLoop,
             gains: Mapping[str, float] | None = None) -> Spectrum:
    """Poles, spectral abscissa and stability of the loop without delay.

    A system with a digital controller, or a :class:`~teleop_design.models.SampledLoop`, gives
    its sampled-data spectrum (:func:`teleop_design.analysis.sampled.stability.sampled_spectrum`:
    the discrete poles mapped to ``s``, stability on the unit circle).

    Parameters
    ----------
    system
        An :class:`Effector` or :class:`Teleoperator` (closed with ``gains``), or a
        :class:`ClosedLoop` (``gains`` change its nominal gains); see
        :func:`~teleop_design.models.as_loop`. Exact delays, if any, are set to zero here;
        see :mod:`teleop_design.analysis.delay` for the delay system.
    gains
        Gain values.
    """
    if isinstance(system, SampledLoop) or getattr(system, "digital", False):
        sampled_spectrum = _digital("sampled_spectrum")

        return sampled_spectrum(system, gains)
    loop = as_loop(system, gains)
    r = loop.realize()
    A = r.A + sum((M for _, M in r.delayed), np.zeros_like(r.A))
    drift = loop.drift_modes().shape[1]
    Ab, _ = sla.matrix_balance(A, permute=False)
    w, vl, vr = sla.eig(Ab, left=True, right=True)
    order = np.lexsort((w.imag, w.real))
    w, vl, vr = w[order], vl[:, order], vr[:, order]
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    kappa = num / np.maximum(den, 1e-300)
    cond = float(np.max(kappa)) if w.size else 1.0
    delta = 10 * w.size * _EPS * (float(np.linalg.norm(Ab, 2)) if w.size else 0.0)
    sa = float(np.max(w.real)) if w.size else -np.inf
    beta = distance_to_axis(Ab, w)
    verdict: Literal["stable", "unstable", "undecided"]
    if drift:
        verdict = "unstable" if _rest_unstable(A, loop.drift_modes()) else "undecided"
    elif beta > 2 * delta:
        verdict = "stable" if sa < 0 else "unstable"
    else:
        verdict = "undecided"
    return Spectrum(w, sa, verdict == "stable", delta, cond, bounds=kappa * delta,
                    distance=beta, stability=verdict, drift=drift)


def deflated(A: NDArray[np.float64], R: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], NDArray[np.complex128], float] | None:
    """``A`` without its drift ``R`` (orthonormal columns): the balanced ``Qᵀ A Q`` on the
    complement ``Q`` of ``R``, its eigenvalues and their backward error ``10 n ε ‖·‖₂``;
    ``None`` where nothing is left."""
    n = A.shape[0]
    full, _ = np.linalg.qr(np.hstack([R, np.eye(n)]))
    Q = full[:, R.shape[1]:n]
    Ar = Q.T @ A @ Q
    if Ar.size == 0:
        return None
    Ab, _ = sla.matrix_balance(Ar, permute=False)
    w = np.linalg.eigvals(Ab)
    return Ab, w, 10 * w.size * _EPS * float(np.linalg.norm(Ab, 2))


def _rest_unstable(A: NDArray[np.float64], R: NDArray[np.float64]) -> bool:
    """Whether the loop's poles other than its drift (``A R = 0``) include one clearly right of
    the axis (:func:`deflated`)."""
    rest = deflated(A, R)
    if rest is None:
        return False
    Ab, w, delta = rest
    return bool(np.max(w.real) > 2 * delta and distance_to_axis(Ab, w) > 2 * delta)


def damping(poles: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Damping ratio ``−Re s / |s|`` of each pole (1 for a pole at the origin)."""
    mag = np.abs(poles)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(mag > 0, -poles.real / mag, 1.0)
    return z
