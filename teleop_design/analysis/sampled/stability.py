"""Stability of the sampled-data loop: spectrum, paths, unit-circle crossings and loci.

The loop under a digital controller is ``ξ_{k+1} = F ξ_k`` (:mod:`teleop_design.models.digital`)
with ``F`` affine in the gains; it is stable when every eigenvalue ``z`` of ``F`` lies inside
the unit circle. Everything here is the unit-circle counterpart of the continuous analyses
(:mod:`teleop_design.analysis.poles`, :mod:`~teleop_design.analysis.crossings`), and reports
the poles mapped back to ``s = ln z / Ts`` (rad/s, ``|Im s| <= π / Ts``) so that a pole is
unstable exactly when ``Re s > 0``.

- **Spectrum.** The eigenvalues of the balanced ``F_b`` are exact for ``F_b + E`` with
  ``‖E‖₂ ≤ δ = 10 N ε ‖F_b‖₂``. The count of eigenvalues outside the circle is the same for
  every matrix within ``δ`` of ``F_b`` when its distance to a matrix with an eigenvalue on the
  circle, ``β = min_θ σ_min(F_b − e^{jθ} I)``, exceeds ``δ``; the decision is made where
  ``β > 2δ`` and is ``"undecided"`` otherwise. Drift modes (``F r = r`` for every gain) are
  reported as the continuous spectrum reports them.
- **Crossings along a gain, rank one.** ``F(k) = F0 + k b cᵀ`` gives ``det(zI − F(k)) =
  det(zI − F0)(1 − k G(z))``, ``G(z) = cᵀ(zI − F0)⁻¹ b``. On ``|z| = 1``, ``z̄ = 1/z`` and a
  real ``k`` needs ``G(z) = G(1/z)``: the crossings are the unit-circle zeros of
  ``G(z) − G(1/z)``, the finite eigenvalues of a pencil of size ``2N + 1`` (:func:`_circle_pencil`),
  refined by Newton's method on ``Im G(e^{jθ}) = 0``; ``z = 1`` and ``z = −1`` (where
  ``G(z) − G(1/z)`` vanishes for every loop) are checked directly. ``k = 1 / Re G``.
- **Higher rank** ``r`` (a gain that acts through a delayed command part as well as the
  local one, tied gains, the common scale; ``r`` is at most the number of command parts
  times controls): with ``F1 = U Vᵀ``, a crossing at ``e^{jθ}`` and real ``k`` is a real
  eigenvalue ``1/k`` shared by ``G(z) = Vᵀ(zI − F0)⁻¹U`` and ``G(1/z) = conj G(z)``: the
  unit-circle zeros of ``det(G(z) ⊗ I − I ⊗ G(1/z)ᵀ)``, a pencil of size ``2Nr + r²``
  (:func:`_low_rank_pencil`), each refined by Newton's method on ``Im μ(θ) = 0`` and then on
  ``|z(k)| = 1``. The Stein counterpart of the continuous Kronecker sum (``F(k)`` has
  eigenvalues ``z, 1/z`` exactly when ``F(k) ⊗ F(k) − I`` is singular: a quadratic
  eigenvalue problem in ``k`` of size ``N²``) is kept for ``N <= 12`` as an independent
  method; a pencil beyond :data:`LOW_RANK_MAX`, and physical parameters (which enter ``F``
  through matrix exponentials: not affinely), go by continuation on a fine grid with each
  change of the unstable count bracketed to 1e-12 relative.

Each crossing's ``omega`` is ``θ / Ts`` (rad/s, at most the Nyquist frequency ``π / Ts``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from ..._args import check_count, check_instance, check_mapping, check_real
from ..._threads import with_single_blas_thread
from ...errors import ParameterError, RequestError
from ...models.digital import SampledLoop, sample_loop
from ...models.system import GAINS, Effector, Teleoperator
from ...params import PARAM_INFO, POSITIVE, suggest
from ..crossings import Crossing, StabilityLimits, _check_range, _dedupe, _interior, _rank_one
from ..locus import MAX_POINTS, RootLocus, _initial_grid, explicit_gains, sort_branches
from ..path import Path, _parameter_sides, _parameter_value, _with_parameter, vary_names
from ..poles import Spectrum, deflated, finite_eigvals

__all__ = [
    "SampledPath", "as_sampled", "sampled_spectrum", "sampled_path", "sampled_crossings",
    "sampled_limits", "sampled_root_locus", "sampled_locus_poles", "sampled_locus_zeros",
    "scale_path_sampled", "exact_over_the_line", "distance_to_circle", "log_poles", "KRONECKER_MAX",
]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

_EPS = float(np.finfo(float).eps)
_REL = 1e-12  # relative width of a bracketed crossing (the promise is 1e-9)
KRONECKER_MAX = 12
"""Largest loop order (states of ``ξ``) for the Stein/Kronecker method: its linearized
quadratic eigenvalue problem has size ``2 N²`` (288 at ``N = 12``); beyond, continuation."""
LOW_RANK_MAX = 800
"""Largest pencil (``2 N r + r²``, ``r`` the rank of ``F1``) for the low-rank unit-circle
method; beyond, the Stein method (``N <= KRONECKER_MAX``) or continuation."""
_GRID = 400  # points per decade-spanning side of a continuation grid (as the continuous code)


# --------------------------------------------------------------------------- the loop


def as_sampled(system: object, gains: Mapping[str, float] | None = None) -> SampledLoop:
    """The sampled-data loop of a digital system closed with ``gains`` (missing ones 0), or a
    :class:`SampledLoop` with ``gains`` changed.

    Raises
    ------
    RequestError
        Neither a digital :class:`Effector`/:class:`Teleoperator` nor a sampled loop
        (``key="system"``), or a bad gain.
    """
    check_mapping(gains, "gains")
    if isinstance(system, SampledLoop):
        return system.with_gains(gains) if gains else system
    if isinstance(system, (Effector, Teleoperator)) and system.digital:
        return system.sampled_loop(gains or {})
    raise RequestError(
        f"system must be an Effector or Teleoperator with a digital controller, or a "
        f"SampledLoop, got {type(system).__name__}", key="system")


def log_poles(z: CArray, Ts: float) -> CArray:
    """``s = ln z / Ts`` elementwise (no sorting); ``z = 0`` is ``−inf``."""
    z = np.asarray(z, complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z == 0, complex(-np.inf, 0.0), np.log(np.where(z == 0, 1.0, z)) / Ts)


def _sorted_s(z: CArray, Ts: float) -> CArray:
    s = log_poles(z, Ts)
    return s[np.lexsort((s.imag, s.real))]


def distance_to_circle(F: Array, poles_z: CArray) -> float:
    """``β = min_{0 <= θ <= π} σ_min(F − e^{jθ} I)`` (dimensionless): the smallest
    perturbation (2-norm) that puts an eigenvalue of the real ``F`` on the unit circle.

    ``σ_min`` is evaluated at ``θ = 0``, ``π``, at ``|arg z|`` of every eigenvalue (where its
    dips lie: the exact minimum for a normal matrix) and on a uniform grid of 257 angles, and
    the four smallest local minima are refined by bounded Brent.
    """
    n = F.shape[0]
    if n == 0:
        return math.inf
    eye = np.eye(n)

    def smin(t: float) -> float:
        return float(np.linalg.svd(F - np.exp(1j * t) * eye, compute_uv=False)[-1])

    grid = np.unique(np.r_[np.linspace(0.0, np.pi, 257), np.abs(np.angle(poles_z))])
    vals = np.array([smin(t) for t in grid])
    best = float(np.min(vals))
    for i in np.argsort(vals)[:4]:
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        if hi > lo:
            r = minimize_scalar(smin, bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-13})
            best = min(best, float(r.fun))
    return best


# --------------------------------------------------------------------------- spectrum


@with_single_blas_thread
def sampled_spectrum(system: object, gains: Mapping[str, float] | None = None) -> Spectrum:
    """The discrete poles, their map to ``s`` and the unit-circle stability decision.

    Parameters
    ----------
    system
        A digital :class:`Effector` or :class:`Teleoperator`, or a :class:`SampledLoop`.
    gains
        Gain values.

    Returns
    -------
    Spectrum
        ``poles`` are ``ln z / Ts`` (rad/s, sorted by real part; a pole at ``z = 0`` is
        ``−inf``), ``spectral_abscissa = ln ρ / Ts``, ``poles_z`` the eigenvalues of ``F``,
        ``spectral_radius`` ``ρ``, ``sample_period`` ``Ts``. ``tol`` and ``distance`` are
        ``δ / Ts`` and ``β / Ts`` (the z-plane values as rad/s near the unit circle, where
        ``ds = dz / (z Ts)``); ``tol_z``, ``distance_z`` the z-plane values themselves.
    """
    loop = as_sampled(system, gains)
    Ts = loop.Ts
    F = loop.transition()
    N = F.shape[0]
    R = loop.drift_modes()
    drift = R.shape[1]
    if N == 0:
        return Spectrum(np.zeros(0, complex), -math.inf, True, 0.0, 1.0, sample_period=Ts,
                        poles_z=np.zeros(0, complex), spectral_radius=0.0)
    Fb, _ = sla.matrix_balance(F, permute=False)
    z, vl, vr = sla.eig(Fb, left=True, right=True)
    s = log_poles(z, Ts)
    order = np.lexsort((s.imag, s.real))
    z, s, vl, vr = z[order], s[order], vl[:, order], vr[:, order]
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    kappa = num / np.maximum(den, 1e-300)
    delta = 10 * N * _EPS * float(np.linalg.norm(Fb, 2))
    rho = float(np.max(np.abs(z)))
    beta = distance_to_circle(Fb, z)
    verdict: Literal["stable", "unstable", "undecided"]
    if drift:
        verdict = "unstable" if _rest_unstable(F, R) else "undecided"
    elif beta > 2 * delta:
        verdict = "stable" if rho < 1 else "unstable"
    else:
        verdict = "undecided"
    sa = float(np.max(s.real))
    zsorted = z[np.lexsort((z.imag, np.abs(z)))]
    with np.errstate(divide="ignore", over="ignore"):
        bounds = kappa * delta / (np.maximum(np.abs(z), 1e-300) * Ts)
    return Spectrum(
        s, sa, verdict == "stable", delta / Ts, float(np.max(kappa)), bounds=bounds,
        distance=beta / Ts, stability=verdict, drift=drift, sample_period=Ts,
        poles_z=zsorted, spectral_radius=rho, tol_z=delta, distance_z=beta,
    )


def _rest_unstable(F: Array, R: Array) -> bool:
    """Whether the eigenvalues of ``F`` other than its drift (``F R = R``) include one clearly
    outside the unit circle (:func:`~teleop_design.analysis.poles.deflated`)."""
    rest = deflated(F, R)
    if rest is None:
        return False
    Fb, z, delta = rest
    return bool(np.max(np.abs(z)) > 1 + 2 * delta and distance_to_circle(Fb, z) > 2 * delta)


# --------------------------------------------------------------------------- paths


@dataclass(frozen=True)
class SampledPath(Path):
    """A :class:`~teleop_design.analysis.path.Path` of a sampled-data loop: ``matrix(k)`` is
    the transition ``F(k)`` (``A0 + k A1`` along a gain; rebuilt at each ``k`` for a
    parameter), and :meth:`poles` are its eigenvalues mapped to ``s = ln z / Ts`` (rad/s), so
    that ``Re s > 0`` is ``|z| > 1`` and the continuous counts and loci apply unchanged.

    Attributes
    ----------
    Ts
        Sample period, s.
    """

    Ts: float = 1.0

    @property
    def sampled(self) -> bool:
        """``True``: a sampled-data loop's path."""
        return True

    def poles_z(self, k: float) -> CArray:
        """Eigenvalues of ``F(k)``, balanced (NaN where ``F(k)`` leaves float64's range)."""
        with np.errstate(over="ignore", invalid="ignore"):
            try:
                F = self.matrix(k)
            except (RequestError, ParameterError, np.linalg.LinAlgError, ValueError):
                F = np.full((self.n_dynamic, self.n_dynamic), np.nan)
        if not np.all(np.isfinite(F)) or np.max(np.abs(F), initial=0.0) > 1e100:
            return np.full(self.n_dynamic, complex(np.nan, np.nan))
        Fb, _ = sla.matrix_balance(F, permute=False)
        return np.linalg.eigvals(Fb)

    def poles(self, k: float) -> CArray:
        """The discrete poles at ``k`` as ``s = ln z / Ts`` (rad/s), sorted by real part; a
        pole at ``z = 0`` is ``−inf``, and NaN where ``F(k)`` cannot be computed."""
        z = self.poles_z(k)
        if np.any(np.isnan(z)):
            return z
        return _sorted_s(z, self.Ts)


def sampled_path(system: object, gains: Mapping[str, float] | None, vary: str) -> SampledPath:
    """:func:`~teleop_design.analysis.path.path_along` for a digital system or a sampled loop.

    A gain (``"Kp"``, ``"slave.Kp"``; ``"Kp"`` ties both sides of a teleoperator) gives the
    affine ``F(k) = A0 + k A1``; a physical parameter (``"slave.Ke"``, ``"M5"``) rebuilds the
    sampled loop at each value (``A0 = A1 = None``).

    Raises
    ------
    RequestError
        ``vary`` names nothing this system has (a parameter of a :class:`SampledLoop`: it
        needs the system).
    """
    check_mapping(gains, "gains")
    check_instance(vary, str, "vary", "the name of a gain or a parameter")
    loop = as_sampled(system, gains)
    known = loop.gain_names
    tied = [f"master.{vary}", f"slave.{vary}"]
    if vary in known:
        return _gain_path(loop, vary, [vary])
    if all(n in known for n in tied):
        return _gain_path(loop, vary, tied)
    if isinstance(system, SampledLoop):
        raise RequestError(
            f"cannot vary {vary!r}{suggest(vary, known)} on a sampled loop: name one of its "
            f"gains ({', '.join(known)}); a parameter is varied on the system", key="vary")
    assert isinstance(system, (Effector, Teleoperator))
    side, _, base = vary.rpartition(".")
    if base in GAINS or (vary not in vary_names(system) and base not in PARAM_INFO):
        raise RequestError(
            f"cannot vary {vary!r}{suggest(vary, vary_names(system))}: name a gain or a "
            "parameter", key="vary")
    sides, base = _parameter_sides(system, vary)
    g = dict(gains or {})

    def rebuild(k: float) -> Array:
        return _with_parameter(system, sides, base, k).sampled_loop(g).transition()

    build = _plant_affine_build(system, sides, base, g, loop) or rebuild

    nominal = _parameter_value(system, sides, base)
    F_nom = build(nominal)
    n = F_nom.shape[0]
    lower = 0.0 if base not in POSITIVE else 1e-9 * (nominal if nominal > 0 else 1.0)
    try:
        keeps_order = build(0.0).shape == F_nom.shape
    except (ParameterError, RequestError, ValueError):
        keeps_order = False
    if not keeps_order:  # a parameter whose zero changes the model's order (a mass)
        lower = max(lower, 1e-6 * (nominal if nominal > 0 else 1.0))
    return SampledPath(vary, PARAM_INFO[base][0], nominal, np.eye(n), None, None, build, n,
                       lower, Ts=loop.Ts)


_PLANT_FIELDS = ("A", "Bu", "Bw", "Cy", "Dyu", "Dyw", "Cz", "Dzu", "Dzw")


def _plant_affine_build(system: Any, sides: list[str], base: str, gains: Mapping[str, float],
                        loop: SampledLoop) -> Callable[[float], Array] | None:
    """``k -> F(k)`` from the continuous plant's matrices where they are affine in the
    parameter (a contact stiffness or damping: checked at three points to 1e-11 of their
    size), so that each value re-discretizes the plant without rebuilding the devices; ``None``
    where they are not (a mass, a reducer ratio), and the path rebuilds the system."""
    def plant(k: float) -> Any:
        return _with_parameter(system, sides, base, k).loop_plant()

    try:
        nominal = _parameter_value(system, sides, base)
        h = nominal if nominal > 0 else 1.0
        pa, pb, pc = plant(h), plant(2 * h), plant(3 * h)
    except (ParameterError, RequestError, ValueError):
        return None
    fits: dict[str, tuple[Array, Array]] = {}
    for name in _PLANT_FIELDS:
        Ma, Mb, Mc = (np.asarray(getattr(p, name), float) for p in (pa, pb, pc))
        if Ma.shape != Mb.shape or Ma.shape != Mc.shape:
            return None
        M1 = (Mb - Ma) / h
        scale = max(float(np.max(np.abs(Ma), initial=0.0)),
                    float(np.max(np.abs(Mc), initial=0.0)), 1e-300)
        if np.max(np.abs(Mc - Ma - 2 * h * M1), initial=0.0) > 1e-11 * scale:
            return None
        fits[name] = (Ma - h * M1, M1)
    for da, db, dc in zip(pa.Cy_delayed, pb.Cy_delayed, pc.Cy_delayed):
        if not (np.array_equal(da.matrix, db.matrix) and np.array_equal(da.matrix, dc.matrix)):
            return None
    controller = loop.controller
    # the law at these gains as one structure matrix: F is then built with one term
    law = sum((float(gains.get(n, 0.0)) * K for n, K in pa.structure.items()),
              np.zeros_like(next(iter(pa.structure.values()))))
    one = {"law": law}

    def build(k: float) -> Array:
        at = replace(pa, structure=one, **{n: M0 + k * M1 for n, (M0, M1) in fits.items()})
        return sample_loop(at, controller, {"law": 1.0}).transition()

    return build


def _gain_path(loop: SampledLoop, vary: str, names: list[str]) -> SampledPath:
    F1 = sum((loop.F.terms[n] for n in names), np.zeros_like(loop.F.const))
    fixed = dict(loop.gains)
    nominal = fixed[names[0]]
    for n in names:
        fixed[n] = 0.0
    F0 = loop.F.at(fixed)
    N = F0.shape[0]
    return SampledPath(vary, loop.gain_unit(names[0]), nominal, np.eye(N), F0, F1,
                       lambda k: F0 + k * F1, N, -np.inf, Ts=loop.Ts)


def scale_path_sampled(loop: SampledLoop) -> SampledPath:
    """``F(α) = F_0 + α Σ_i g_i F_i`` (name ``"scale"``, unit ``"1"``, ``α >= 0``)."""
    sl = loop.along(loop.gains, origin={}, name="scale", nominal=1.0)
    F0, F1 = sl.F.const, sl.F.terms["scale"]
    return SampledPath("scale", "1", 1.0, np.eye(F0.shape[0]), F0, F1,
                       lambda k: F0 + k * F1, F0.shape[0], 0.0, Ts=loop.Ts)


# --------------------------------------------------------------------------- crossings


def exact_over_the_line(path: SampledPath) -> bool:
    """Whether :func:`sampled_crossings` (``method="auto"``) finds every crossing of an
    unbounded range (a pencil method), rather than following a grid (continuation)."""
    if path.A0 is None or path.A1 is None:
        return False
    N, r = path.A0.shape[0], _rank(path.A1)
    return r <= 1 or 2 * N * r + r * r <= LOW_RANK_MAX or N <= KRONECKER_MAX


def _count(path: SampledPath, k: float) -> int:
    """Number of eigenvalues of ``F(k)`` outside the unit circle (``|z| > 1``); NaN poles
    (``F(k)`` not computable) count as unstable."""
    z = path.poles_z(k)
    return int(np.sum(~(np.abs(z) <= 1.0)))


@with_single_blas_thread
def sampled_crossings(path: SampledPath, low: float = 0.0, high: float = np.inf, *,
                      method: Literal["auto", "stein", "continuation"] = "auto",
                      ) -> tuple[Crossing, ...]:
    """Every unit-circle crossing along ``path`` with ``low <= k <= high``, sorted by value.

    ``omega`` is ``|arg z| / Ts`` (rad/s, at most ``π / Ts``); ``method`` of each crossing is
    ``"exact"`` (the rank-one or low-rank pencil), ``"kronecker"`` (the Stein problem) or
    ``"continuation"``.

    Parameters
    ----------
    path
        A :class:`SampledPath`.
    low, high
        The range.
    method
        ``"auto"``: rank one, else the low-rank pencil where its size ``2 N r + r²`` is at
        most :data:`LOW_RANK_MAX`, else Stein (``N <= KRONECKER_MAX``), else continuation
        (and always for a parameter path). ``"stein"`` (``N <= KRONECKER_MAX``) and
        ``"continuation"`` force those methods (independent checks).

    Raises
    ------
    RequestError
        ``low >= high`` or a bound is not a number, an unknown method, or ``"stein"`` on a
        path it does not apply to.
    """
    _check_range(low, high)
    if method not in ("auto", "stein", "continuation"):
        raise RequestError(f"method must be 'auto', 'stein' or 'continuation', got {method!r}",
                           key="method")
    low = max(low, path.lower)
    if path.A0 is None or path.A1 is None or method == "continuation":
        return _continuation(path, low, high)
    if method == "stein":
        if path.A0.shape[0] > KRONECKER_MAX:
            raise RequestError(f"the Stein method needs at most {KRONECKER_MAX} states, the "
                               f"loop has {path.A0.shape[0]}", key="method")
        found = _stein(path.A0, path.A1, path.Ts)
        kept = sorted((c for c in found if low <= c.gain <= high),
                      key=lambda c: (c.gain, c.omega))
        return tuple(_dedupe(kept))
    rank, b, c = _rank_one(path.A1)
    if rank == 0:
        found: list[Crossing] = []
    elif rank == 1:
        found = _exact_rank_one(path.A0, b, c, path.Ts)
    else:
        N, r = path.A0.shape[0], _rank(path.A1)
        if 2 * N * r + r * r <= LOW_RANK_MAX:
            found = _low_rank(path.A0, path.A1, r, path.Ts)
        elif N <= KRONECKER_MAX:
            found = _stein(path.A0, path.A1, path.Ts)
        else:
            return _continuation(path, low, high)
    kept = sorted((c for c in found if low <= c.gain <= high), key=lambda c: (c.gain, c.omega))
    return tuple(_dedupe(kept))


@with_single_blas_thread
def sampled_limits(path: SampledPath, low: float = 0.0, high: float = np.inf) -> StabilityLimits:
    """:func:`~teleop_design.analysis.crossings.stability_limits` of a sampled path: the
    crossings, and the intervals between them where every ``|z| < 1`` at an interior point."""
    cs = sampled_crossings(path, low, high)
    low = max(low, path.lower)
    bounds = sorted({low, high, *(c.gain for c in cs)})
    intervals: list[tuple[float, float]] = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        z = path.poles_z(_interior(a, b))
        if z.size == 0 or np.max(np.abs(z)) < 1.0:
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    return StabilityLimits(path.name, path.unit, low, high, cs, tuple(intervals))


def _balance(A0: Array, b: Array, c: Array) -> tuple[Array, Array, Array]:
    M = np.abs(A0) + np.abs(np.outer(b, c))
    _, T = sla.matrix_balance(M, permute=False, separate=True)
    d = T[0]
    return A0 * d[None, :] / d[:, None], b / d, c * d


def _circle_pencil(F0: Array, b: Array, c: Array) -> tuple[Array, Array]:
    """``(M, N)`` whose finite eigenvalues ``z`` are the zeros of ``G(z) − G(1/z)``.

    With ``(zI − F0) x = b t`` and ``(I − z F0) y = z b t`` (so ``cᵀx = G(z) t`` and
    ``cᵀy = G(1/z) t``)::

        [F0  0  b] [x]     [I   0   0] [x]
        [0   I  0] [y] = z [0   F0  b] [y]
        [cᵀ −cᵀ 0] [t]     [0   0   0] [t]
    """
    n = F0.shape[0]
    Z = np.zeros((n, n))
    zc = np.zeros((n, 1))
    M = np.block([[F0, Z, b[:, None]], [Z, np.eye(n), zc], [c[None, :], -c[None, :],
                                                            np.zeros((1, 1))]])
    N = np.block([[np.eye(n), Z, zc], [Z, F0, b[:, None]], [np.zeros((1, 2 * n + 1))]])
    return M, N


def _G(F0: Array, b: Array, c: Array, z: CArray) -> tuple[CArray, CArray]:
    """``G(z) = cᵀ(zI − F0)⁻¹ b`` and ``G'(z) = −cᵀ(zI − F0)⁻² b`` at every ``z``, batched."""
    n, P = F0.shape[0], z.size
    M = z[:, None, None] * np.eye(n)[None] - F0[None]
    both = np.concatenate([M, np.swapaxes(M, 1, 2)])
    rhs = np.concatenate([np.broadcast_to(b, (P, n)), np.broadcast_to(c, (P, n))]).astype(complex)
    sol = np.linalg.solve(both, rhs[..., None])[..., 0]
    x, y = sol[:P], sol[P:]
    return x @ c, -np.einsum("pi,pi->p", y, x)


def _exact_rank_one(F0: Array, b: Array, c: Array, Ts: float) -> list[Crossing]:
    F0, b, c = _balance(F0, b, c)
    M, N = _circle_pencil(F0, b, c)
    z = finite_eigvals(M, N)
    near_end = np.minimum(np.abs(z - 1.0), np.abs(z + 1.0)) <= 1e-2  # seeds (see _low_rank)
    near = np.abs(np.abs(z) - 1.0) <= np.where(near_end, 1e-4, 1e-5)
    theta = np.abs(np.angle(z[near]))
    theta = np.sort(theta[(theta > 1e-12) & (theta < np.pi - 1e-12)])
    if theta.size:
        theta = theta[np.r_[True, np.diff(theta) > 1e-9 * theta[1:]]]
    cand = theta.copy()
    # Newton on Im G(e^{jθ}) = 0: d/dθ G(e^{jθ}) = j z G'(z), so d/dθ Im G = Re(z G'(z)).
    t = cand.copy()
    active = np.ones(t.size, dtype=bool)
    last = np.full(t.size, np.inf)
    g = np.zeros(t.size, complex)
    dg = np.zeros(t.size, complex)
    for _ in range(8):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        zz = np.exp(1j * t[idx])
        try:
            g[idx], dg[idx] = _G(F0, b, c, zz)
        except np.linalg.LinAlgError:
            active[idx] = False
            t[idx] = np.nan
            break
        slope = (zz * dg[idx]).real
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(slope != 0, g[idx].imag / slope, 0.0)
        last[idx] = np.abs(step)
        # θ is resolved to about ε (z = e^{jθ} in float64): stop there or at 1e-12 relative
        done = np.abs(step) <= np.maximum(1e-12 * np.abs(t[idx]), 4 * _EPS)
        t[idx[~done]] -= step[~done]
        active[idx[done]] = False
    # a step still above that after 8 (rounding in Im G near a cluster at z = 1) is accepted
    # at 1e-9 relative: the crossing's k comes from G there and is checked below
    conv = ~active | (last <= 1e-9 * np.abs(t))
    ok = (conv & np.isfinite(t) & (t > 1e-9) & (t < np.pi - 1e-9)
          & (np.abs(t - cand) <= 0.5 * np.maximum(cand, 1e-3)))
    # z = ±1: G(z) = G(1/z) there for every loop; a real pole crosses where k = 1 / G(±1).
    ends = []
    for t0 in (0.0, np.pi):
        try:
            g0, dg0 = _G(F0, b, c, np.array([np.exp(1j * t0)]))
            ends.append((t0, g0[0], dg0[0]))
        except np.linalg.LinAlgError:
            pass  # an eigenvalue at ±1 that no value of this gain moves: not a crossing
    pts = [(float(ti), gi, dgi) for ti, gi, dgi in zip(t[ok], g[ok], dg[ok])] + ends
    norm0 = np.linalg.norm(F0)
    bc = np.linalg.norm(b) * np.linalg.norm(c)
    out: list[Crossing] = []
    for ti, gi, dgi in pts:
        if not (np.isfinite(gi) and np.isfinite(dgi)) or gi.real == 0 or dgi == 0:
            continue
        if abs(gi.imag) > 1e-7 * abs(gi):
            continue
        k = 1.0 / gi.real
        if abs(k) * bc > 1e8 * max(norm0, 1.0):
            continue  # far beyond every pole: numerically meaningless
        zi = np.exp(1j * ti)
        dz = -1.0 / (k * k * dgi)  # 1 − k G(z) = 0: dz/dk = −1 / (k² G'(z))
        outward = (np.conj(zi) * dz).real > 0
        out.append(Crossing(float(k), ti / Ts, "unstable" if outward else "stable", "exact"))
    return out


def _rank(F1: Array) -> int:
    sv = np.linalg.svd(F1, compute_uv=False)
    return int(np.sum(sv > 1e-12 * sv[0])) if sv.size and sv[0] > 0 else 0


def _low_rank_pencil(F0: Array, U: Array, V: Array) -> tuple[Array, Array]:
    """``(M, N)`` whose finite eigenvalues ``z`` make ``G(z) ⊗ I − I ⊗ G(1/z)ᵀ`` singular,
    ``G(z) = Vᵀ(zI − F0)⁻¹ U`` (``r × r``): where ``G(z)`` and ``G(1/z)`` share an
    eigenvalue. On ``|z| = 1`` (``G(1/z) = conj G(z)``) a shared real eigenvalue ``μ`` is a
    crossing at ``k = 1/μ``. The realizations ``(F0 ⊗ I, U ⊗ I, Vᵀ ⊗ I)`` and
    ``(I ⊗ F0ᵀ, I ⊗ V, I ⊗ Uᵀ)`` go in the pencil of :func:`_circle_pencil` (size
    ``2 N r + r²``); for ``r = 1`` it is that pencil."""
    n, r = U.shape
    I_r = np.eye(r)
    A1, B1, C1 = np.kron(F0, I_r), np.kron(U, I_r), np.kron(V.T, I_r)
    A2, B2, C2 = np.kron(I_r, F0.T), np.kron(I_r, V), np.kron(I_r, U.T)
    m, q = n * r, r * r
    Z, Zq = np.zeros((m, m)), np.zeros((m, q))
    M = np.block([[A1, Z, B1], [Z, np.eye(m), Zq], [C1, -C2, np.zeros((q, q))]])
    N = np.block([[np.eye(m), Z, Zq], [Z, A2, B2], [np.zeros((q, 2 * m + q))]])
    return M, N


def _low_rank(F0: Array, F1: Array, r: int, Ts: float) -> list[Crossing]:
    """Crossings of ``F0 + k F1`` with ``F1 = U Vᵀ`` of rank ``r``: the unit-circle
    eigenvalues of :func:`_low_rank_pencil` give ``θ``; the real eigenvalues ``μ`` of
    ``G(e^{jθ})`` give ``k = 1/μ``, refined by Newton's method on ``|z(k)| = 1``."""
    d = np.abs(F0) + np.abs(F1)
    _, T = sla.matrix_balance(d, permute=False, separate=True)
    sc = T[0]
    F0 = F0 * sc[None, :] / sc[:, None]
    F1 = F1 * sc[None, :] / sc[:, None]
    Us, sv, Vt = np.linalg.svd(F1)
    U, V = Us[:, :r] * sv[:r], Vt[:r].T
    M, N = _low_rank_pencil(F0, U, V)
    z = finite_eigvals(M, N)
    # beside the trivial zero of multiplicity r at z = ±1 the pencil's eigenvalues are
    # accurate only to about ε^(1/r): seeds there are taken off the circle by up to 1e-2
    near_end = np.minimum(np.abs(z - 1.0), np.abs(z + 1.0)) <= 1e-2
    on = np.abs(np.abs(z) - 1.0) <= np.where(near_end, 1e-2, 1e-5)
    theta = np.abs(np.angle(z[on]))
    theta = np.sort(theta[(theta > 1e-12) & (theta < np.pi - 1e-12)])
    if theta.size:
        theta = theta[np.r_[True, np.diff(theta) > 1e-9 * theta[1:]]]
    n = F0.shape[0]
    norm0, norm1 = np.linalg.norm(F0), np.linalg.norm(F1)
    out: list[Crossing] = []
    eye = np.eye(n)

    def G(t: float) -> tuple[CArray, CArray]:
        """``G(e^{jθ})`` and ``dG/dθ = −j z Vᵀ(zI − F0)⁻² U``."""
        z0 = np.exp(1j * t)
        X = np.linalg.solve(z0 * eye - F0, U)
        return V.T @ X, -1j * z0 * (V.T @ np.linalg.solve(z0 * eye - F0, X))

    for t0 in np.r_[0.0, np.pi, theta]:
        try:
            Gz, _ = G(t0)
        except np.linalg.LinAlgError:
            continue  # an eigenvalue of F0 at e^{jθ} that no k moves
        for mu0 in np.linalg.eigvals(Gz):
            if mu0 == 0 or abs(mu0.imag) > 0.1 * abs(mu0):
                continue
            t, mu = float(t0), mu0
            if 0.0 < t0 < np.pi:
                # Newton on Im μ(θ) = 0 (the pencil's θ is accurate only to ~1e-4 beside
                # the multiple trivial zero at z = ±1): dμ/dθ = wᴴ G' v / wᴴ v
                for _ in range(10):
                    try:
                        Gz, dG = G(t)
                    except np.linalg.LinAlgError:
                        break
                    lam, wl, vr = sla.eig(Gz, left=True, right=True)
                    j = int(np.argmin(np.abs(lam - mu)))
                    mu = lam[j]
                    dmu = (wl[:, j].conj() @ dG @ vr[:, j]) / (wl[:, j].conj() @ vr[:, j])
                    if dmu.imag == 0:
                        break
                    step = mu.imag / dmu.imag
                    t = min(max(t - step, 1e-15), np.pi - 1e-15)
                    if abs(step) <= 1e-14 * max(t, 1e-6):
                        break
            if mu == 0:
                continue
            k = 1.0 / mu.real
            z0 = np.exp(1j * t)
            if abs(k) * norm1 > 1e8 * max(norm0, 1.0):
                continue
            c = _refine_modulus(F0, F1, k, z0, Ts)
            if c is not None:
                out.append(c)
    return out


def _refine_modulus(F0: Array, F1: Array, k: float, target: complex, Ts: float,
                    method: str = "exact") -> Crossing | None:
    """Newton's method on ``|z(k)| = 1`` for the eigenvalue of ``F0 + k F1`` nearest
    ``target``; the crossing, or ``None`` where it does not reach the circle or no
    eigenvalue crosses it."""
    dr = 0.0
    lam_i = target
    for _ in range(30):
        lam, vl, vr = sla.eig(F0 + k * F1, left=True, right=True)
        i = int(np.argmin(np.abs(lam - lam_i)))
        lam_i = lam[i]
        dz = (vl[:, i].conj() @ F1 @ vr[:, i]) / (vl[:, i].conj() @ vr[:, i])
        dr = float((np.conj(lam_i) * dz).real / max(abs(lam_i), 1e-300))
        if dr == 0 or not np.isfinite(dr):
            return None
        step = (abs(lam_i) - 1.0) / dr
        k -= step
        if abs(step) <= 1e-15 * max(abs(k), 1e-300):
            break
    lam = np.linalg.eigvals(F0 + k * F1)
    i = int(np.argmin(np.abs(lam - lam_i)))
    if abs(abs(lam[i]) - 1.0) > 1e-8:
        return None
    return Crossing(float(k), float(abs(np.angle(lam[i]))) / Ts,
                    "unstable" if dr > 0 else "stable", method)


def _stein(F0: Array, F1: Array, Ts: float) -> list[Crossing]:
    """Crossings of a higher-rank path from ``det(F(k) ⊗ F(k) − I) = 0``."""
    n = F0.shape[0]
    d = np.abs(F0) + np.abs(F1)
    _, T = sla.matrix_balance(d, permute=False, separate=True)
    sc = T[0]
    F0 = F0 * sc[None, :] / sc[:, None]
    F1 = F1 * sc[None, :] / sc[:, None]
    m = n * n
    Q0 = np.kron(F0, F0) - np.eye(m)
    Q1 = np.kron(F0, F1) + np.kron(F1, F0)
    Q2 = np.kron(F1, F1)
    # (Q0 + k Q1 + k² Q2) v = 0 linearized: [0 I; −Q0 −Q1] [v; kv] = k [I 0; 0 Q2] [v; kv]
    L0 = np.block([[np.zeros((m, m)), np.eye(m)], [-Q0, -Q1]])
    L1 = sla.block_diag(np.eye(m), Q2)
    ks = finite_eigvals(L0, L1)
    norm0, norm1 = np.linalg.norm(F0), np.linalg.norm(F1)
    out: list[Crossing] = []
    for k0 in ks:
        if abs(k0.imag) > 1e-6 * max(abs(k0), 1.0):
            continue
        k = float(k0.real)
        if abs(k) * norm1 > 1e8 * max(norm0, 1.0):
            continue
        # Newton on |z(k)| = 1 for the eigenvalue nearest the circle
        for _ in range(30):
            lam, vl, vr = sla.eig(F0 + k * F1, left=True, right=True)
            i = int(np.argmin(np.abs(np.abs(lam) - 1.0)))
            dz = (vl[:, i].conj() @ F1 @ vr[:, i]) / (vl[:, i].conj() @ vr[:, i])
            dr = (np.conj(lam[i]) * dz).real / max(abs(lam[i]), 1e-300)
            if dr == 0:
                break
            step = (abs(lam[i]) - 1.0) / dr
            k -= step
            if abs(step) <= 1e-15 * max(abs(k), 1e-300):
                break
        lam = np.linalg.eigvals(F0 + k * F1)
        i = int(np.argmin(np.abs(np.abs(lam) - 1.0)))
        if abs(abs(lam[i]) - 1.0) > 1e-8:
            continue  # a reciprocal pair off the circle (z, 1/z real), not a crossing
        h = 1e-6 * abs(k) if k else 1e-12
        below = int(np.sum(np.abs(np.linalg.eigvals(F0 + (k - h) * F1)) > 1.0))
        above = int(np.sum(np.abs(np.linalg.eigvals(F0 + (k + h) * F1)) > 1.0))
        if below == above:
            continue
        out.append(Crossing(k, float(abs(np.angle(lam[i]))) / Ts,
                            "unstable" if above > below else "stable", "kronecker"))
    return out


def _bracket(count: Callable[[float], int], a: float, b: float, ca: int) -> float:
    while b - a > _REL * max(abs(a), abs(b), 1e-300):
        m = 0.5 * (a + b)
        if count(m) == ca:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def _continuation(path: SampledPath, low: float, high: float) -> tuple[Crossing, ...]:
    """Count changes on a fine grid (400 logarithmic points per side of zero, from 1e-6 to
    1e3 times the path's nominal value, or up to ``high``), each bracketed to 1e-12."""
    kc = abs(path.nominal)
    if kc == 0 and path.A0 is not None and path.A1 is not None and np.any(path.A1):
        kc = float(np.linalg.norm(path.A0) / np.linalg.norm(path.A1))
    kc = kc or 1.0
    top = 1e3 * kc
    hi = high if np.isfinite(high) else max(top, 10 * abs(low) if np.isfinite(low) else top)
    lo = low if np.isfinite(low) else -hi
    pts: list[float] = [lo, hi]
    if hi > 0:
        start = max(lo, 0.0)
        pts += list(np.geomspace(max(start, 1e-6 * kc), hi, _GRID))
    if lo < 0:
        stop = min(hi, 0.0)
        pts += list(-np.geomspace(max(-stop, 1e-6 * kc), -lo, _GRID))
    if lo <= 0 <= hi:
        pts.append(0.0)
    ks = np.unique(np.clip(np.asarray(pts, float), lo, hi))
    counts = [_count(path, k) for k in ks]
    out: list[Crossing] = []
    for a, b, ca, cb in zip(ks[:-1], ks[1:], counts[:-1], counts[1:]):
        if ca == cb:
            continue
        k = _bracket(lambda x: _count(path, x), float(a), float(b), ca)
        z = path.poles_z(k)
        w = float(abs(np.angle(z[np.argmin(np.abs(np.abs(z) - 1.0))]))) / path.Ts
        out.append(Crossing(k, w, "unstable" if cb > ca else "stable", "continuation"))
    return tuple(out)


# --------------------------------------------------------------------------- loci


def sampled_locus_poles(path: SampledPath, gains: Array) -> CArray:
    """The discrete poles ``z`` at each value (unsorted within a row), shape ``(K, N)``."""
    gains = np.asarray(gains, dtype=float)
    if path.A0 is not None and path.A1 is not None:
        stack = path.A0[None] + gains[:, None, None] * path.A1[None]
        return np.linalg.eigvals(stack)
    return np.stack([path.poles_z(k) for k in gains])


def sampled_locus_zeros(path: SampledPath) -> CArray | None:
    """Where the branches of a rank-one sampled path end: the zeros of ``cᵀ(zI − F0)⁻¹ b``
    mapped to ``s`` (rad/s; a zero at ``z = 0`` dropped)."""
    if path.A0 is None or path.A1 is None:
        return None
    rank, b, c = _rank_one(path.A1)
    if rank != 1:
        return None
    M = np.block([[path.A0, b[:, None]], [c[None, :], np.zeros((1, 1))]])
    N = sla.block_diag(path.E, np.zeros((1, 1)))
    z = finite_eigvals(M, N)
    z = z[(np.abs(z) < 1e12) & (np.abs(z) > 0)]
    return _sorted_s(z, path.Ts)


_Z_FLOOR = 1e-16
"""A locus draws a pole at ``|z| < 1e-16`` (a sample of pure delay: ``z = 0``) at
``|z| = 1e-16``, i.e. ``Re s = ln(1e-16) / Ts ≈ −36.8 / Ts``, to keep its branches finite."""


@with_single_blas_thread
def sampled_root_locus(
    path: SampledPath,
    low: float = 0.0,
    high: float = np.inf,
    *,
    gains: Array | None = None,
    max_points: int = 3000,
    max_step: float = 0.03,
) -> RootLocus:
    """:func:`~teleop_design.analysis.locus.root_locus` of a sampled path.

    The branches are followed and matched in the z-plane (where a branch through the
    Nyquist frequency is continuous) and then mapped to ``s = ln z / Ts`` (rad/s); a pole
    at ``z = 0`` is drawn at ``|z| = 1e-16`` (:data:`_Z_FLOOR`). Arguments as the continuous
    function's; ``max_step`` bounds the move of a branch in ``z`` relative to ``|z|`` (floor
    1e-3 of the spectral radius).
    """
    max_points = check_count(max_points, "max_points", 2, MAX_POINTS)
    max_step = check_real(max_step, "max_step", 0.0, 1.0, open_low=True)
    limits = sampled_limits(path, low, high)
    low = limits.low
    if gains is not None:
        ks = np.sort(explicit_gains(gains))
        raw = sampled_locus_poles(path, ks)
    else:
        ks = _initial_grid(path, low, high, limits)
        raw = sampled_locus_poles(path, ks)
        for _ in range(12):
            if ks.size >= max_points:
                break
            srt = sort_branches(raw)
            floor = 1e-3 * max(float(np.nanmax(np.abs(srt))), 1e-300)
            move = np.abs(np.diff(srt, axis=0)) / (np.abs(srt[:-1]) + floor)
            bad = np.flatnonzero(np.max(move, axis=1) > max_step)[: max_points - ks.size]
            if bad.size == 0:
                break
            a, b = ks[bad], ks[bad + 1]
            mids = np.where((a > 0) & (b / np.maximum(a, 1e-300) > 4), np.sqrt(np.abs(a * b)),
                            0.5 * (a + b))
            ks = np.concatenate([ks, mids])
            raw = np.concatenate([raw, sampled_locus_poles(path, mids)])
            order = np.argsort(ks, kind="stable")
            ks, raw = ks[order], raw[order]
    zp = sort_branches(raw)
    tiny = np.abs(zp) < _Z_FLOOR
    zp = np.where(tiny, _Z_FLOOR * np.exp(1j * np.angle(zp)), zp)
    poles = log_poles(zp, path.Ts)
    return RootLocus(path.name, path.unit, ks, poles, poles[0].copy(),
                     sampled_locus_zeros(path), limits)
