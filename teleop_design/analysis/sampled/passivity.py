"""Passivity of a digital effector's interaction port, checked over frequency.

The port is taken in impedance form: the operator imposes the port velocity ``v5`` (any
finite-energy motion), the port force ``F_ext`` is the output, and the port is passive when
``∫ F_ext v5 dt`` is bounded below for every such motion (Colgate and Schenkel, 1997). The
reference inputs ``x_d``, ``v_d`` are held at zero: the law renders a virtual wall
``u = −(Kp x + Kd v̂)`` at the origin.

**The harmonic structure.** Under a sampler and a hold the port is periodically time-varying:
a velocity ``v(t) = Σ_k V_k e^{jω_k t}``, ``ω_k = ω + k ωs`` (``ωs = 2π / Ts``), gives a force
with the same harmonics, ``F = M(ω) V``. For the devices below, with the port admittance
``1 / (m s + b)`` and the command a force ``g u`` on the same mass,
``F_ext = (m s + b) v − g u``, and::

    M(ω) = diag(j ω_k m + b) − g π ρᵀ,      ρ_k = 1 / (j ω_k),

rank one in its sampled-data part: ``ρ`` is the sampler (the sampled position is
``x(t_n) = zⁿ ρᵀ V``, ``z = e^{jωTs}``), the discrete law and the hold make the command
``u(t_n + σ) = zⁿ H_i(z) ρᵀ V`` on each piece ``[a_i, a_i + L_i)`` of the period (with a
computation delay ``τc`` the previous command holds until ``τc``), and ``π_k`` are the
harmonics of that held signal. The port is passive iff the Hermitian part of ``M(ω)`` is
positive semidefinite for every ``0 < ω <= π / Ts`` (the lifted operator is unitarily
equivalent to ``M``). The mass is lossless (``j ω_k m`` drops out) and the damping is ``b I``,
so the smallest eigenvalue is that of ``b I`` plus a rank-two Hermitian matrix::

    λ_min(ω) = b + (Re c − √(‖p‖² ‖q‖² − (Im c)²)) / 2,
    c = −g Σ_k π_k / (j ω_k) = −g Σ_i L_i H_i(z) / (z − 1),
    ‖p‖² = g² Σ_k |π_k|² = (g² / Ts) Σ_i L_i |H_i(z)|²,
    ‖q‖² = Σ_k 1 / ω_k² = Ts² / (4 sin²(ω Ts / 2)).

The alias sums are exact, not truncated: ``Σ_k π_k / (j ω_k)`` is the sample at ``t_0`` of
the integral of the held command (the ZOH discretization of ``1/s``: ``(z − 1) Y = Σ L_i H_i``),
``Σ_k |π_k|²`` is Parseval's sum of the held command's square over one period, and
``Σ_k 1 / ω_k²`` is the impulse-invariant sum of ``−1/s²`` (``Σ_k 1/(x + kπ)² = 1/sin² x``).

For one piece (no computation delay) ``‖p‖ ‖q‖ = |c|``, so
``λ_min = b − max(0, (g Ts / 2) Re{(1 − z⁻¹) H(z)} / (1 − cos ωTs))`` with ``u = −H(z) x``:
Colgate and Schenkel's condition, ``b > K Ts / 2 + |B|`` for ``H = K + B (1 − z⁻¹) / Ts``.

**Where the test is exact.** An :class:`~teleop_design.models.Effector` with a digital
controller whose device is one rigid body at the port (the port admittance ``v5 / F_ext`` is
``1 / (m s + b)``, ``m > 0``: a mass with viscous damping, a contact mass ``M6`` and damping
``B6`` included), driven by its command as a force on that body (``v5 / u = g / (m s + b)``),
whose law reads only the sampled port position (``x3 = x5``; ``Kp`` and ``Kd`` with the
``"difference"`` or ``"filtered"`` estimate, any computation delay). Refused with
:class:`~teleop_design.analysis.criteria.NotApplicable`: a teleoperator; a flexible device or
a contact spring (the port's damping then varies over the aliases and the eigenvalue problem
is no longer rank two); a measured position elsewhere than at the port; a law that also reads
a sampled velocity (``"measured"``) or force (``Kf``), whose samples of the imposed motion do
not define a bounded port operator in this form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.digital import SampledLoop
from ...models.system import Effector, Teleoperator
from ..criteria import NotApplicable

__all__ = ["PortPassivity", "port_passivity"]

Array = NDArray[np.float64]

_RIGID_TOL = 1e-6
"""Relative mismatch allowed in the rigid-body checks (the port admittance against
``1/(m s + b)``, ``x3`` against ``x5``): far above the rounding of the solves at the check
points (~1e-12 for a well-scaled model), far below any flexibility that would change the
port's damping over frequency."""

_LAW_TOL = 1e-9
"""Relative size of what the law reads besides the port position before it is refused."""

_VERDICT_TOL = 1e-9
"""The port is passive when its worst margin is at least ``−_VERDICT_TOL`` times the larger
of ``|b|`` and the largest damping demand: the rounding of the margin, so that a device on the
bound is not declared active by a last-digit error."""


@dataclass(frozen=True)
class PortPassivity:
    """Passivity of the sampled-data interaction port over frequency.

    Attributes
    ----------
    omega
        The frequencies checked, rad/s (``0 < ω <= π / Ts``).
    margin
        ``λ_min(ω)``: the smallest eigenvalue of the Hermitian part of the port impedance
        over the aliases ``ω + k ωs``, N·s/m; the port is passive iff it is ``>= 0`` at every
        frequency.
    demand
        ``b − margin``: the physical damping the sampled law needs at ``ω``, N·s/m (Colgate
        and Schenkel's ``(Ts/2) Re{(1 − e^{−jωTs}) H} / (1 − cos ωTs)`` where that is positive,
        for a law without computation delay).
    damping
        The device's damping at the port ``b``, N·s/m.
    mass
        The device's mass at the port ``m``, kg.
    command_gain
        ``g``: the force on the port per unit command (N per command unit).
    Ts
        Sample period, s.
    worst_omega
        The frequency of the smallest margin, rad/s.
    worst_margin
        The smallest margin, N·s/m.
    passive
        Whether the port is passive (the worst margin non-negative, to rounding).
    """

    omega: Array
    margin: Array
    demand: Array
    damping: float
    mass: float
    command_gain: float
    Ts: float
    worst_omega: float
    worst_margin: float
    passive: bool

    @property
    def nyquist(self) -> float:
        """The Nyquist frequency ``π / Ts``, rad/s."""
        return math.pi / self.Ts

    @property
    def required_damping(self) -> float:
        """The largest damping demand over the frequencies, N·s/m."""
        return float(np.max(self.demand))

    def describe(self) -> str:
        """One line: the verdict, the worst margin and where it is."""
        verdict = "passive" if self.passive else "not passive"
        return (f"port {verdict}: damping b = {self.damping:.6g} N·s/m, largest demand "
                f"{self.required_damping:.6g} N·s/m, worst margin {self.worst_margin:.6g} N·s/m "
                f"at {self.worst_omega:.6g} rad/s (Nyquist {self.nyquist:.6g} rad/s)")


def _responses(A: Array, B: Array, C: Array, D: Array, s: NDArray[np.complex128]
               ) -> NDArray[np.complex128]:
    """``C (sI − A)^{-1} B + D`` at each ``s`` (shape ``(len(s), rows, cols)``)."""
    n = A.shape[0]
    out = np.empty((len(s), C.shape[0], B.shape[1]), complex)
    for i, si in enumerate(s):
        out[i] = C @ np.linalg.solve(si * np.eye(n) - A, B) + D
    return out


def _rigid_port(loop: SampledLoop) -> tuple[float, float, float]:
    """``(m, b, g)`` of a rigid port driven by its command; :class:`NotApplicable` else."""
    P = loop.plant
    names = [o.name for o in P.outputs]
    rows = {k: names.index(k) for k in ("x3", "x5", "v5")}
    iF = [w.name for w in P.inputs].index("F_ext")
    A = P.A
    B = np.hstack([P.Bu, P.Bw[:, [iF]]])
    C = P.Cz[[rows["x3"], rows["x5"], rows["v5"]]]
    D = np.hstack([P.Dzu, P.Dzw[:, [iF]]])[[rows["x3"], rows["x5"], rows["v5"]]]
    if np.any(D != 0):
        raise NotApplicable(
            "the port position or velocity feeds through from the command or the port force: "
            "not a rigid body at the port", key="params")
    cv, bu, bF = C[2], B[:, 0], B[:, 1]
    inv_m = float(cv @ bF)
    if not inv_m > 0:
        raise NotApplicable(
            "the port force does not accelerate the port (no mass there): the port passivity "
            "test covers a rigid body at the port", key="params")
    m = 1.0 / inv_m
    b = -m * m * float(cv @ A @ bF)
    g = m * float(cv @ bu)
    # The checks hold as rational identities once they hold at n + 3 distinct points (each
    # difference is a rational function whose numerator has degree <= n + 2).
    n = A.shape[0]
    w0 = math.pi / loop.Ts
    s = w0 * np.geomspace(1e-3, 1e3, n + 3) * np.exp(1j * 1.3)
    R = _responses(A, B, C, np.zeros_like(D), s)
    Z = m * s + b
    X3, X5, V5 = R[:, 0, :], R[:, 1, :], R[:, 2, :]
    checks = {
        "the port admittance v5/F_ext is not 1/(m s + b) (a flexible device or a contact "
        "spring)": np.abs(V5[:, 1] * Z - 1.0),
        "the command does not act as a force on the port mass (v5/u is not g/(m s + b))":
        np.abs(V5[:, 0] * Z - g) / max(abs(g), 1e-300),
        "the position the law reads (x3) is not the port's (x5)":
        np.max(np.abs(X3 - X5), axis=1) / np.max(np.abs(X5), axis=1),
        "the port velocity v5 is not the derivative of x5":
        np.max(np.abs(s[:, None] * X5 - V5), axis=1) / np.max(np.abs(V5), axis=1),
    }
    for what, err in checks.items():
        if not np.all(np.isfinite(err)) or float(np.max(err)) > _RIGID_TOL:
            raise NotApplicable(
                f"{what}: the sampled port passivity test is exact for one rigid body at the "
                "port driven by its command, its position read at the port", key="params")
    if g == 0:
        raise NotApplicable("the command does not reach the port mass", key="params")
    return m, b, g


def _law(loop: SampledLoop, gains: Mapping[str, float]
         ) -> tuple[Array, Array, Array, Array, Array]:
    """The discrete law from the sampled port position: ``(Fmm, f, h, Um, L)`` with the
    memory ``ξc_{k+1} = Fmm ξc_k + f x_k`` and ``u = Um[i] ξc_k + h[i] x_k`` on piece ``i``
    of length ``L[i]``."""
    n = loop.n_plant
    F = loop.transition(gains)
    names = [o.name for o in loop.plant.outputs]
    c3 = loop.plant.Cz[names.index("x3")]
    cc = float(c3 @ c3)

    def split(R: Array) -> Array:
        f = R @ c3 / cc
        scale = float(np.max(np.abs(R), initial=0.0))
        if float(np.max(np.abs(R - np.outer(f, c3)), initial=0.0)) > _LAW_TOL * max(scale, 1e-300):
            raise NotApplicable(
                "the digital law reads more than the sampled port position (a measured "
                "velocity or force): the sampled port passivity test covers a law of the port "
                "position only (Kp, and Kd with a difference or filtered velocity estimate)",
                key="controller.velocity")
        return f

    f = split(F[n:, :n])
    Fmm = F[n:, n:]
    h, Um, L = [], [], []
    for seg in loop.segments:
        U = seg.U.at(gains)
        h.append(split(U[:, :n])[0])
        Um.append(U[0, n:])
        L.append(seg.end - seg.start)
    return Fmm, f, np.array(h), np.array(Um), np.array(L)


@with_single_blas_thread
def port_passivity(
    system: Effector,
    gains: Mapping[str, float] | None = None,
    *,
    omega: Array | None = None,
    points: int = 400,
) -> PortPassivity:
    """Passivity of a digital effector's interaction port (velocity in, force out) over
    frequency; the derivation and where it is exact: the module docstring.

    Parameters
    ----------
    system
        An :class:`~teleop_design.models.Effector` with a digital controller.
    gains
        ``Kp`` (command/m), ``Kd`` (command·s/m); ``Kf`` must be 0.
    omega
        The frequencies to check, rad/s, each in ``(0, π / Ts]``; default ``points`` of them
        spaced logarithmically from ``1e-4 π / Ts`` to ``π / Ts`` (a demand that rises toward
        ``ω → 0`` is taken at the low end, within ``(1e-4 π)²`` of its limit for a law of
        bounded derivative in ``z``).
    points
        Number of default frequencies (2 to 100000).

    Returns
    -------
    PortPassivity
        The margin per frequency, the worst frequency and the verdict.

    Raises
    ------
    RequestError
        Not a digital effector (``key="controller"``), a bad gain, frequency or count.
    NotApplicable
        A device or law the test does not cover (module docstring); ``key`` names the part.
    """
    if isinstance(system, Teleoperator):
        raise NotApplicable(
            "port passivity is computed for an effector's interaction port, not a "
            "teleoperator's", key="system")
    if not isinstance(system, Effector):
        raise RequestError(
            f"system must be an Effector, got {type(system).__name__}", key="system")
    if not system.digital:
        raise RequestError(
            "port_passivity is the sampled-data test: the effector needs a digital controller",
            key="controller")
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 100_000:
        raise RequestError(f"points must be an integer from 2 to 100000, got {points!r}",
                           key="points")
    g_in = dict(gains or {})
    if g_in.get("Kf", 0.0):
        raise NotApplicable(
            "Kf reads the sampled force: the sampled port passivity test covers a law of the "
            "port position only", key="Kf")
    loop = system.sampled_loop(g_in)
    gvals = loop.gains
    Ts = loop.Ts
    wN = math.pi / Ts
    if omega is None:
        w = np.geomspace(1e-4 * wN, wN, points)
        w[-1] = wN
    else:
        w = np.asarray(omega, dtype=float).ravel()
        if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0) or np.any(w > wN * (1 + 1e-12)):
            raise RequestError(
                f"omega must be frequencies in (0, π/Ts] = (0, {wN:.6g}] rad/s", key="omega")
    m, b, g = _rigid_port(loop)
    Fmm, f, h, Um, L = _law(loop, gvals)

    z = np.exp(1j * w * Ts)
    nm = Fmm.shape[0]
    # H_i(z) = Um_i (zI − Fmm)^{-1} f + h_i: the command per unit sampled position, piece i.
    Hs = np.empty((len(w), len(L)), complex)
    for j, zj in enumerate(z):
        r = np.linalg.solve(zj * np.eye(nm) - Fmm, f) if nm else np.zeros(0)
        Hs[j] = Um @ r + h
    c = -g * (Hs @ L) / (z - 1.0)
    pp = g * g * (np.abs(Hs) ** 2 @ L) / Ts
    qq = Ts * Ts / (4.0 * np.sin(w * Ts / 2.0) ** 2)
    disc = np.maximum(pp * qq - c.imag ** 2, 0.0)
    margin = b + (c.real - np.sqrt(disc)) / 2.0
    demand = b - margin
    i = int(np.argmin(margin))
    scale = max(abs(b), float(np.max(np.abs(demand))))
    return PortPassivity(
        omega=w, margin=margin, demand=demand, damping=b, mass=m, command_gain=g, Ts=Ts,
        worst_omega=float(w[i]), worst_margin=float(margin[i]),
        passive=bool(margin[i] >= -_VERDICT_TOL * scale),
    )
