"""Digital controllers against cited closed forms and independent discrete-time models
(issue 10, item 4: the Colgate–Schenkel part).

The device is one mass ``m`` with viscous damping ``b`` as a user device (command = force on
the mass, ``F_ext`` on the same mass, position and velocity ports), under a virtual wall
``Kp = K``, ``Kd = B`` run by ``DigitalController(Ts, velocity="difference")``. References,
none computed by the code under test:

- Colgate, J. E. and Schenkel, G. G., "Passivity of a class of sampled-data systems:
  application to haptic interfaces", J. Robotic Systems 14(1), 1997: the port is passive iff
  ``b > (T/2) Re{(1 − e^{−jωT}) H(e^{jωT})} / (1 − cos ωT)`` for ``0 <= ω <= π/T``; for the
  wall ``H(z) = K + B (1 − z⁻¹) / T`` this is ``b > K T / 2 + |B|``;
- a truncated harmonic-balance matrix of the port, built here from the hold's harmonics
  written by hand (converging to the exact operator as the number of aliases grows);
- the stability limit in ``K`` of a discrete-time model built here: ``control.c2d`` (ZOH) of
  the mass–damper, the backward-difference wall (and a computation delay's held command) as
  augmented states by hand, bisection on the spectral radius.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from teleop_design import Effector, StateSpaceDevice, Teleoperator
from teleop_design.analysis.criteria import NotApplicable
from teleop_design.analysis.sampled.passivity import port_passivity
from teleop_design.errors import RequestError
from teleop_design.models.digital import DigitalController

PORTS = {"command": "f", "position": "x", "velocity": "v", "interaction_force": "F_hand",
         "interaction_position": "x", "interaction_velocity": "v"}


def mass_damper(m: float, b: float) -> StateSpaceDevice:
    """``m v' = f + F_hand − b v``, ``x' = v``: the command is a force on the port mass."""
    A = np.array([[0.0, 1.0], [0.0, -b / m]])
    B = np.array([[0.0, 0.0], [1.0 / m, 1.0 / m]])
    return StateSpaceDevice(A, B, np.eye(2), None, inputs=("f", "F_hand"), outputs=("x", "v"),
                            units={"f": "N"}, ports=PORTS)


def effector(m: float, b: float, Ts: float, tc: float = 0.0) -> Effector:
    return Effector(mass_damper(m, b), controller=DigitalController(Ts, compute_delay=tc))


def colgate_bound(b: float, B: float, Ts: float) -> float:
    """The largest passive wall stiffness, Colgate & Schenkel (1997): ``K = 2 (b − |B|) / T``."""
    return 2.0 * (b - abs(B)) / Ts


# (m kg, b N·s/m, B N·s/m, Ts s): B = 0, B > 0, B < 0; illustrative haptic-device values
CASES = [(0.5, 2.0, 0.0, 1e-3), (0.5, 2.0, 0.5, 1e-3), (0.2, 1.0, -0.3, 1e-4),
         (2.0, 10.0, 4.0, 5e-4)]


@pytest.mark.parametrize("m, b, B, Ts", CASES)
@pytest.mark.parametrize("ratio", [0.98, 1.02])
def test_colgate_schenkel_bound(m: float, b: float, B: float, Ts: float, ratio: float) -> None:
    """The verdict on each side of ``b > K T/2 + |B|``, and the damping demand over frequency
    equal to Colgate and Schenkel's function of ω (where it is positive)."""
    K = ratio * colgate_bound(b, B, Ts)
    res = port_passivity(effector(m, b, Ts), {"Kp": K, "Kd": B})
    assert res.passive == (b > K * Ts / 2 + abs(B))
    assert res.mass == pytest.approx(m, rel=1e-12) and res.damping == pytest.approx(b, rel=1e-12)
    th = res.omega * Ts
    H = K + B * (1 - np.exp(-1j * th)) / Ts
    colgate = (Ts / 2) * np.real((1 - np.exp(-1j * th)) * H) / (1 - np.cos(th))
    # 1e-6 of b: the library's margin takes a square root of a difference that cancels as
    # ω -> 0 (|Im c| / |Re c| ~ cot(ωT/2) <= 7e3 on the grid, so ~(7e3)² · 1e-16 relative
    # ~ 1e-8); the closed form is exact.
    np.testing.assert_allclose(res.demand, np.maximum(colgate, 0.0), rtol=0, atol=1e-6 * b)
    # the margin at the worst frequency is b − (K T/2 + |B|) = (1 − ratio)(b − |B|), up to
    # how close the grid gets to ω -> 0 for B < 0 (1 − cos(1e-4 π) ~ 5e-8 of |B|)
    assert res.worst_margin == pytest.approx((1 - ratio) * (b - abs(B)), abs=1e-6 * b)


def harmonic_margin(m: float, b: float, K: float, B: float, Ts: float, tc: float, w: float,
                    N: int) -> float:
    """λ_min of the Hermitian part of the port's harmonic matrix over ``2N + 1`` aliases,
    written from the hold's harmonics (an independent, truncated computation)."""
    k = np.arange(-N, N + 1)
    wk = w + k * 2 * math.pi / Ts
    z = np.exp(1j * w * Ts)
    Hz = -(K + B * (1 - 1 / z) / Ts)  # u_k = H x_k (backward difference)
    # pieces of the period: [0, tc) holds the previous command z⁻¹ H, [tc, Ts) the new H
    pieces = [(0.0, tc, Hz / z), (tc, Ts, Hz)] if tc > 0 else [(0.0, Ts, Hz)]
    pi_k = sum(Hi * (np.exp(-1j * wk * a) - np.exp(-1j * wk * e)) / (1j * wk)
               for a, e, Hi in pieces) / Ts
    M = np.diag(1j * wk * m + b) - np.outer(pi_k, 1 / (1j * wk))  # F = (ms+b)v − u, g = 1
    return float(np.linalg.eigvalsh((M + M.conj().T) / 2)[0])


@pytest.mark.parametrize("tc_frac", [0.0, 0.5, 1.0])
def test_margin_against_truncated_harmonic_matrix(tc_frac: float) -> None:
    """The exact alias sums against the harmonic-balance matrix truncated at N aliases, with
    and without a computation delay (which the closed form of Colgate–Schenkel does not
    cover)."""
    m, b, K, B, Ts = 0.5, 2.0, 2500.0, 0.4, 1e-3
    tc = tc_frac * Ts
    w = np.array([0.05, 0.3, 0.7, 1.0]) * math.pi / Ts
    res = port_passivity(effector(m, b, Ts, tc), {"Kp": K, "Kd": B}, omega=w)
    for wi, exact in zip(w, res.margin):
        m1 = harmonic_margin(m, b, K, B, Ts, tc, wi, 150)
        m2 = harmonic_margin(m, b, K, B, Ts, tc, wi, 300)
        # truncation error O(1/N) (the tail of Σ 1/ω_k²): Richardson's extrapolation
        # 2 m(2N) − m(N) is good to O(1/N²); 2 % of the change between N and 2N bounds it
        extrap = 2 * m2 - m1
        assert exact == pytest.approx(extrap, abs=0.02 * abs(m2 - m1) + 1e-9 * b)


def test_delay_makes_the_port_less_passive() -> None:
    """A computation delay of half a sample raises the damping demand (a lag in the wall)."""
    m, b, B, Ts = 0.5, 2.0, 0.0, 1e-3
    K = 0.9 * colgate_bound(b, B, Ts)
    assert port_passivity(effector(m, b, Ts), {"Kp": K, "Kd": B}).passive
    assert not port_passivity(effector(m, b, Ts, 0.5 * Ts), {"Kp": K, "Kd": B}).passive


# -- the stability limit in K: the library's sampled loop against c2d by hand --------------

def _bisect(stable, lo: float, hi: float, rel: float = 1e-10) -> float:
    assert stable(lo) and not stable(hi)
    while hi - lo > rel * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def _upper(stable) -> float:
    hi = 1.0
    while stable(hi):
        hi *= 2.0
    return hi


def reference_transition(m: float, b: float, K: float, B: float, Ts: float, tc: float
                         ) -> np.ndarray:
    """The closed loop's transition matrix built by hand from ``control.c2d`` pieces.

    State ``[x, v, x_{k−1}]`` (and ``u_{k−1}`` with a computation delay); the law
    ``u_k = −K x_k − B (x_k − x_{k−1}) / Ts`` computed at ``t_k``, applied from ``t_k + tc``.
    """
    plant = control.ss([[0.0, 1.0], [0.0, -b / m]], [[0.0], [1.0 / m]], [[1.0, 0.0]], [[0.0]])
    lawx = np.array([-(K + B / Ts), 0.0])  # u_k on [x_k, v_k]
    lawp = B / Ts  # u_k on x_{k−1}
    if tc == 0.0:
        d = control.c2d(plant, Ts, method="zoh")
        Ad, Bd = np.asarray(d.A), np.asarray(d.B)[:, 0]
        F = np.zeros((3, 3))
        F[:2, :2] = Ad + np.outer(Bd, lawx)
        F[:2, 2] = Bd * lawp
        F[2, 0] = 1.0
        return F
    d1 = control.c2d(plant, tc, method="zoh")  # [t_k, t_k + tc): u_{k−1}
    d2 = control.c2d(plant, Ts - tc, method="zoh")  # [t_k + tc, t_{k+1}): u_k
    A1, B1 = np.asarray(d1.A), np.asarray(d1.B)[:, 0]
    A2, B2 = np.asarray(d2.A), np.asarray(d2.B)[:, 0]
    Ad, Gold, Gnew = A2 @ A1, A2 @ B1, B2
    F = np.zeros((4, 4))  # [x, v, x_{k−1}, u_{k−1}]
    F[:2, :2] = Ad + np.outer(Gnew, lawx)
    F[:2, 2] = Gnew * lawp
    F[:2, 3] = Gold
    F[2, 0] = 1.0
    F[3, :2] = lawx
    F[3, 2] = lawp
    return F


@pytest.mark.parametrize("tc_frac", [0.0, 0.5])
@pytest.mark.parametrize("m, b, B, Ts", CASES)
def test_stability_limit_against_c2d(m: float, b: float, B: float, Ts: float,
                                     tc_frac: float) -> None:
    """The largest stable K of the library's sampled loop equals that of the c2d model."""
    tc = tc_frac * Ts
    loop = effector(m, b, Ts, tc).sampled_loop({"Kp": 0.0, "Kd": B})

    def lib(K: float) -> bool:
        return float(np.max(np.abs(loop.poles_z({"Kp": K, "Kd": B})))) < 1.0

    def ref(K: float) -> bool:
        return float(np.max(np.abs(np.linalg.eigvals(
            reference_transition(m, b, K, B, Ts, tc))))) < 1.0

    lo = 1e-6 * colgate_bound(b, B, Ts)
    K_lib = _bisect(lib, lo, _upper(lib))
    K_ref = _bisect(ref, lo, _upper(ref))
    # both bisected to 1e-10 relative; the two transition matrices agree to rounding
    # (~1e-15 relative), which moves a transversal crossing of |z| = 1 by far less
    assert K_lib == pytest.approx(K_ref, rel=3e-10)
    if tc == 0.0:
        # the passivity bound lies inside the stable range (a passive port left free is
        # stable: Colgate & Schenkel 1997); with a delay their bound no longer applies
        assert K_lib > colgate_bound(b, B, Ts)


# -- what the test does not cover is refused ----------------------------------------------

def test_refusals() -> None:
    m, b, Ts = 0.5, 2.0, 1e-3
    with pytest.raises(NotApplicable) as e:
        port_passivity(effector(m, b, Ts).in_contact(1e3), {"Kp": 100.0})
    assert "admittance" in str(e.value)
    measured = Effector(mass_damper(m, b),
                        controller=DigitalController(Ts, velocity="measured"))
    with pytest.raises(NotApplicable, match="reads more than"):
        port_passivity(measured, {"Kp": 100.0, "Kd": 0.5})
    assert port_passivity(measured, {"Kp": 100.0}).passive  # Kd = 0 reads no velocity
    with pytest.raises(NotApplicable):
        port_passivity(Teleoperator(controller=DigitalController(Ts)), {})
    with pytest.raises(RequestError, match="digital controller"):
        port_passivity(Effector(mass_damper(m, b)), {"Kp": 1.0})
    with pytest.raises(RequestError) as e:
        port_passivity(effector(m, b, Ts), {"Kp": 1.0}, omega=np.array([2 * math.pi / Ts]))
    assert e.value.key == "omega"


@pytest.mark.parametrize("m, B, Ts", [(0.5, 2.0, 1e-3), (0.1, 5.0, 1e-3), (2.0, 0.3, 1e-4)])
def test_undamped_mass_stability_limit_closed_form(m: float, B: float, Ts: float) -> None:
    """``b = 0``: the largest stable K of the library's loop against Jury's test by hand.

    ZOH of ``1/(m s²)`` is ``T² (z + 1) / (2m (z − 1)²)``; with the wall
    ``u = −(K + B (1 − z⁻¹)/T) x`` the characteristic polynomial is
    ``z³ + (αK + β − 2) z² + (1 + αK) z − β``, ``α = T²/(2m)``, ``β = B T/(2m)``. Jury's
    conditions for a cubic (Jury's criterion: Åström and Wittenmark, Computer-Controlled Systems,
    3rd ed., chapter 3) reduce, for ``0 < β < 1`` and ``K > 0``, to ``1 − a0² > a1 − a0 a2``:
    ``K < (2B/T) (1 − β)/(1 + β)``. No passivity for any K (``b = 0 < K T/2 + |B|``), yet a
    stable range.
    """
    beta = B * Ts / (2 * m)
    K_jury = (2 * B / Ts) * (1 - beta) / (1 + beta)
    e = effector(m, 0.0, Ts)
    loop = e.sampled_loop({"Kp": 0.0, "Kd": B})

    def lib(K: float) -> bool:
        return float(np.max(np.abs(loop.poles_z({"Kp": K, "Kd": B})))) < 1.0

    # bisection to 1e-10 relative; the closed form is exact
    assert _bisect(lib, 1e-6 * K_jury, 2 * K_jury) == pytest.approx(K_jury, rel=3e-10)
    assert not port_passivity(e, {"Kp": 0.5 * K_jury, "Kd": B}).passive
