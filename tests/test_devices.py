"""User devices (:class:`StateSpaceDevice`) against independent computations (issue 9).

Every reference here is computed without the code under test: the paper's published limits,
the hand-built reference effector of ``conftest.ref_effector`` (written from
``docs/model.md`` section 1 with python-control, nothing of teleop_design but the values of a
``Params``), closed loops built by hand here with ``control.ss`` / ``control.feedback``,
Routh's criterion, the residues of a transfer function, numpy eigenvalues and bisection.
What is compared is named in each test; each tolerance is justified beside it.

Devices Table 1 cannot express (illustrative parameters, not from a source):

- ``LINK``: a geared motor driving a link with two structural modes, three masses and two
  springs, position, velocity and force (first spring) measured at the drive, the
  interaction port at the tip;
- ``HANDLE``: a direct-drive haptic handle, a mass-damper under a current amplifier of
  bandwidth ``1/TAU_A``, its velocity measured (a tachometer or an encoder's velocity
  output), no force sensor.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as ssig

from teleop_design.analysis.criteria import (
    contact_range,
    criteria,
    free_space_impedance,
    static_contact,
)
from teleop_design.analysis.crossings import crossings, stability_limits
from teleop_design.analysis.delay import delay_margin, delay_spectrum
from teleop_design.analysis.lmi.loops import loop_decay_rate, loop_hinf_norm
from teleop_design.analysis.margins import gain_margin, margins
from teleop_design.analysis.path import path_along
from teleop_design.analysis.poles import spectrum
from teleop_design.analysis.twoport import hybrid_response, llewellyn
from teleop_design.errors import ModelError, ParameterError, RequestError
from teleop_design.models import Channel, Effector, StateSpaceDevice, Teleoperator
from teleop_design.models.effector import effector_plant
from teleop_design.params import Params

P0 = Params()
PAPER_EFFECTOR = 32805.690  # V/m: the paper's 32805 (section 4.1), as this model computes it
PAPER_TELEOP = 22805.690  # V/m at Kp,slave = 1e4 V/m (section 4.1 says 22806, see test_crossings)

SIGNALS_OUT = ("x3", "v3", "F", "x5", "v5")
TABLE1_PORTS = dict(command="u", position="x3", velocity="v3", force="F",
                    interaction_force="F_ext", interaction_position="x5",
                    interaction_velocity="v5")


def raw(A, B, C, D, **kw) -> StateSpaceDevice:
    """A Table 1 port block entered as a user's state space."""
    return StateSpaceDevice(A, B, C, D, inputs=("u", "F_ext"), outputs=SIGNALS_OUT,
                            ports=TABLE1_PORTS, **kw)


def raw_library(order: int) -> StateSpaceDevice:
    """The library's own Table 1 matrices (``effector_plant``) as a raw state space."""
    P = effector_plant(P0, order)
    return raw(P.A, P.B, P.C, P.D)


def raw_by_hand(ref, order: int) -> StateSpaceDevice:
    """The hand-written model.md equations (``conftest.ref_effector``) as a raw state space."""
    s = ref.effector(P0, order)
    return raw(s.A, s.B, s.C, s.D)


def _first_loss(ref, A_of_k, lo: float, hi: float) -> float:
    """First loss of stability in ``(lo, hi)`` by bisection on numpy eigenvalues (1e-13)."""
    return ref.bisect(lambda k: ref.spectral_abscissa(A_of_k(k)) > 0, lo, hi, rtol=1e-13)


# --------------------------------------------------------------------------- 1. the paper


@pytest.mark.parametrize("source", ["library", "hand"])
def test_raw_paper_effector_reproduces_the_effector_limit(ref, source) -> None:
    dev = raw_library(5) if source == "library" else raw_by_hand(ref, 5)
    (c,) = crossings(path_along(Effector(dev), {}, "Kp"))
    (t1,) = crossings(path_along(Effector(P0, 5), {}, "Kp"))
    # Same model, two routes to the same matrices up to rounding (the hand one divides by
    # the masses in another order): the exact crossings agree to far below 1e-9.
    assert c.gain == pytest.approx(t1.gain, rel=1e-9)
    assert c.omega == pytest.approx(t1.omega, rel=1e-9)
    assert round(c.gain, 3) == PAPER_EFFECTOR
    # Independent of every analysis: bisection of numpy eigenvalues of the hand-built loop
    # (conftest.ref_effector_loop), to 1e-13; the pencil method is exact to rounding, 1e-9.
    bis = _first_loss(ref, lambda k: ref.effector_loop(P0, 5, {"Kp": k}).A, 1e3, 1e6)
    assert c.gain == pytest.approx(bis, rel=1e-9)


@pytest.mark.parametrize("source", ["library", "hand"])
def test_raw_order3_effector_limit_and_poles(ref, source) -> None:
    # Order 3: the load held still; x5, v5 are zero rows of the port block.
    dev = raw_library(3) if source == "library" else raw_by_hand(ref, 3)
    (c,) = crossings(path_along(Effector(dev), {}, "Kp"))
    (t1,) = crossings(path_along(Effector(P0, 3), {}, "Kp"))
    assert c.gain == pytest.approx(t1.gain, rel=1e-9)  # exact crossings of the same model
    bis = _first_loss(ref, lambda k: ref.effector_loop(P0, 3, {"Kp": k}).A, 1e3, 1e6)
    assert c.gain == pytest.approx(bis, rel=1e-9)  # bisection to 1e-13, exact to rounding


@pytest.mark.parametrize("source", ["library", "hand"])
def test_raw_order2_force_feedthrough_takes_the_descriptor_path(ref, source) -> None:
    # Order 2 measures F = ML dv/dt + BL v + KL x: D is nonzero from u and F_ext, so Kf closes
    # an algebraic loop; the closed loop is a descriptor pencil (E = 1 + a Kf ML).
    dev = raw_library(2) if source == "library" else raw_by_hand(ref, 2)
    assert np.any(dev.D[2] != 0)
    g = {"Kp": 1.2e4, "Kf": 0.05, "Kd": 3.0}
    loop = Effector(dev).closed_loop(g)
    assert loop.descriptor
    want = np.linalg.eigvals(ref.effector_loop(P0, 2, g).A)  # control.feedback solves it
    # Two poles, well conditioned (|kappa| ~ 1): 1e-10 relative is 1e6 eps.
    assert ref.pole_error(spectrum(Effector(dev), g).poles, want) < 1e-10
    # Along Kf over the whole line: a pole through infinity where 1 + a Kf ML = 0, at the
    # closed form Kf = -Mt / (a ML) with a = Km G / R (model.md 3.2, Mt = Jm G² + M3 + M5).
    a = P0.Km * P0.G / P0.R
    Mt = P0.Jm * P0.G**2 + P0.M3 + P0.M5
    got = crossings(path_along(Effector(dev), {"Kp": 1e4}, "Kf"), -np.inf, np.inf)
    inf = [c.gain for c in got if c.omega == np.inf]
    assert inf == pytest.approx([-Mt / (a * P0.M5)], rel=1e-12)  # a rational closed form
    t1 = crossings(path_along(Effector(P0, 2), {"Kp": 1e4}, "Kf"), -np.inf, np.inf)
    assert [c.gain for c in got] == pytest.approx([c.gain for c in t1], rel=1e-9)


def test_raw_teleoperator_reproduces_the_teleoperator_limit(ref) -> None:
    # tests/test_crossings.test_paper_teleoperator_limit: Kp,slave = 1e4 V/m, Kf = 0.
    d = raw_library(5)
    (c,) = crossings(path_along(Teleoperator(d, raw_by_hand(ref, 5)), {"slave.Kp": 1e4},
                                "master.Kp"))
    (t1,) = crossings(path_along(Teleoperator(), {"slave.Kp": 1e4}, "master.Kp"))
    assert c.gain == pytest.approx(t1.gain, rel=1e-9)  # exact crossings, same model
    assert round(c.gain, 3) == PAPER_TELEOP
    bis = _first_loss(
        ref, lambda k: ref.teleop_loop(P0, P0, (5, 5), {"master.Kp": k, "slave.Kp": 1e4}).A,
        1e3, 1e6)
    assert c.gain == pytest.approx(bis, rel=1e-9)  # numpy bisection to 1e-13


GT = {"master.Kp": 5e3, "slave.Kp": 5e3, "master.Kd": 2.0, "slave.Kd": 2.0}


@pytest.mark.parametrize("spec", [("lag", 2e-4), ("pade", 1e-3, 3)], ids=["lag", "pade"])
def test_raw_teleoperator_with_a_rational_channel(ref, spec) -> None:
    ch = Channel(spec[0], spec[1], *(spec[2:]))
    d = raw_library(5)
    tele = Teleoperator(d, d, to_slave=ch, to_master=ch)
    t1 = Teleoperator(to_slave=ch, to_master=ch)
    # poles against python-control's interconnection of the hand-built sides and channels
    want = np.linalg.eigvals(ref.teleop_loop(P0, P0, (5, 5), GT, spec, spec).A)
    assert ref.poles_agree(spectrum(tele, GT).poles, ref.teleop_loop(
        P0, P0, (5, 5), GT, spec, spec).A)
    assert want.size == spectrum(t1, GT).poles.size
    # the master's Kp limit, exact, against Table 1's (same model: 1e-9) and bisection
    (c,) = crossings(path_along(tele, GT, "master.Kp"), 0, 1e6)[:1]
    (c1,) = crossings(path_along(t1, GT, "master.Kp"), 0, 1e6)[:1]
    assert c.gain == pytest.approx(c1.gain, rel=1e-9)
    bis = _first_loss(ref, lambda k: ref.teleop_loop(
        P0, P0, (5, 5), {**GT, "master.Kp": k}, spec, spec).A, GT["master.Kp"], 1e6)
    # the bracket starts stable at the nominal gain; bisection to 1e-13, crossings exact
    assert c.gain == pytest.approx(bis, rel=1e-9)


def test_raw_teleoperator_with_an_exact_delay() -> None:
    ch = Channel("delay", 1e-3)
    d = raw_library(5)
    tele = Teleoperator(d, d, to_slave=ch, to_master=ch)
    t1 = Teleoperator(to_slave=ch, to_master=ch)
    m, m1 = delay_margin(tele, GT), delay_margin(t1, GT)
    # The same delay system from two routes: the margin (a Kronecker eigenproblem, refined
    # by Newton to rounding) agrees to 1e-9.
    assert m.margin == pytest.approx(m1.margin, rel=1e-9)
    assert m.omega == pytest.approx(m1.omega, rel=1e-9)
    r, r1 = delay_spectrum(tele.closed_loop(GT), count=4), delay_spectrum(t1.closed_loop(GT),
                                                                          count=4)
    # rightmost roots, Newton-refined to a relative residual of ~1e-14 on both
    assert np.sort_complex(r.roots) == pytest.approx(np.sort_complex(r1.roots), rel=1e-9)
    # Independent check of the margin: at the total delay the rightmost pair sits on the axis
    at = tele.with_delay(m.total_delay)
    sa = delay_spectrum(at.closed_loop(GT), count=2).spectral_abscissa
    assert abs(sa) < 1e-6 * m.omega  # the crossing found to ~1e-10: Re s on the axis


# --------------------------------------------------------------------------- 2. new devices

# LINK (illustrative): L di/dt = u − R i − kt v1; m1 dv1 = kt i − b0 v1 − F1;
# m2 dv2 = F1 − F2; m3 dv3 = F2 + F_p; F1 = k1 (x1 − x2) + b1 (v1 − v2), F2 likewise.
LK = dict(L=1e-3, R=1.0, kt=5.0, m1=0.5, m2=0.3, m3=0.8, k1=2e4, k2=5e4, b0=2.0, b1=5.0,
          b2=3.0)


def link_matrices(clamped: bool = False, Ke: float = 0.0, B6: float = 0.0):
    """``(A, B, C, D)`` of LINK by hand: states i, x1, v1, x2, v2 [, x3, v3]; inputs u, F_p;
    outputs x1, v1, F1, x_p, v_p [, F2]. ``clamped``: the tip held (x3 ≡ 0), the last output
    the force F2 the link puts on the clamp. ``Ke``, ``B6``: a spring and damper to ground at
    the tip (m3 dv3 = F2 − Ke x3 − B6 v3 + F_p)."""
    p = LK
    n = 5 if clamped else 7
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    F1 = np.zeros(n)
    F1[[1, 2, 3, 4]] = p["k1"], p["b1"], -p["k1"], -p["b1"]
    F2 = np.zeros(n)
    F2[[3, 4]] = p["k2"], p["b2"]
    if not clamped:
        F2[[5, 6]] = -p["k2"], -p["b2"]
    A[0, 0], A[0, 2], B[0, 0] = -p["R"] / p["L"], -p["kt"] / p["L"], 1.0 / p["L"]
    A[1, 2] = 1.0
    A[2] = -F1 / p["m1"]
    A[2, 0] += p["kt"] / p["m1"]
    A[2, 2] -= p["b0"] / p["m1"]
    A[3, 4] = 1.0
    A[4] = (F1 - F2) / p["m2"]
    C = np.zeros((5 + clamped, n))
    C[0, 1], C[1, 2], C[2] = 1.0, 1.0, F1
    if not clamped:
        A[5, 6] = 1.0
        A[6] = F2 / p["m3"]
        A[6, 5] -= Ke / p["m3"]
        A[6, 6] -= B6 / p["m3"]
        B[6, 1] = 1.0 / p["m3"]
        C[3, 5], C[4, 6] = 1.0, 1.0
    else:
        C[5] = F2
    return A, B, C, np.zeros((C.shape[0], 2))


LINK_OUT = ("x1", "v1", "F1", "xp", "vp")
LINK_PORTS = dict(command="u", position="x1", velocity="v1", force="F1",
                  interaction_force="Fp", interaction_position="xp", interaction_velocity="vp")


def link(velocity: bool = True, **load) -> StateSpaceDevice:
    A, B, C, D = link_matrices()
    ports = dict(LINK_PORTS)
    if not velocity:
        del ports["velocity"], ports["interaction_velocity"]
    return StateSpaceDevice(A, B, C, D, inputs=("u", "Fp"), outputs=LINK_OUT, ports=ports,
                            **load)


# HANDLE (illustrative): TAU_A di/dt = u − i (u: current command, A); m dv = kt i − b v + F_h.
HD = dict(tau=1e-3, m=0.2, b=0.5, kt=2.0)


def handle_matrices():
    p = HD
    A = np.array([[-1 / p["tau"], 0, 0], [0, 0, 1], [p["kt"] / p["m"], 0, -p["b"] / p["m"]]])
    B = np.array([[1 / p["tau"], 0], [0, 0], [0, 1 / p["m"]]])
    C = np.array([[0, 1.0, 0], [0, 0, 1.0]])
    return A, B, C, np.zeros((2, 2))


HANDLE_PORTS = dict(command="i_cmd", position="x", velocity="v", interaction_force="Fh",
                    interaction_position="x", interaction_velocity="v")


def handle(velocity: bool = True) -> StateSpaceDevice:
    A, B, C, D = handle_matrices()
    ports = dict(HANDLE_PORTS)
    if not velocity:
        del ports["velocity"], ports["interaction_velocity"]
    return StateSpaceDevice(A, B, C, D, inputs=("i_cmd", "Fh"), outputs=("x", "v"),
                            ports=ports, units={"i_cmd": "A"})


def effector_by_hand(A, B, C, D, gains, force_row: int | None = 2) -> control.StateSpace:
    """python-control: the plant (inputs u, F_p; outputs x, v, F, ...) closed with
    u = −Kp x − Kd v − Kf F (x_d = v_d = 0) by ``control.feedback``; input F_p kept."""
    P = control.ss(A, B, C, D)
    K = np.zeros((2, C.shape[0]))
    K[0, 0], K[0, 1] = gains.get("Kp", 0.0), gains.get("Kd", 0.0)
    if force_row is not None:
        K[0, force_row] = gains.get("Kf", 0.0)
    return control.feedback(P, control.ss([], [], [], K), sign=-1)


def teleop_by_hand(master, slave, gains) -> control.StateSpace:
    """python-control: master and slave plants (each inputs u, F_port; outputs x, v, F or
    none, ...) under u_m = Kp_m (x_s − x_m) + Kd_m (v_s − v_m) − Kf_m F_m and the slave's
    mirror image, closed by ``control.feedback`` (sign +1, u = K y)."""
    (Am, Bm, Cm, Dm), (As, Bs, Cs, Ds) = master, slave
    P = control.append(control.ss(Am, Bm, Cm, Dm), control.ss(As, Bs, Cs, Ds))
    pm = Cm.shape[0]
    K = np.zeros((4, P.noutputs))
    for r, side, own, other, has_f in ((0, "master", 0, pm, pm > 2),
                                       (2, "slave", pm, 0, Cs.shape[0] > 2)):
        kp, kd, kf = (gains.get(f"{side}.{g}", 0.0) for g in ("Kp", "Kd", "Kf"))
        K[r, other], K[r, own] = kp, -kp
        K[r, other + 1] += kd
        K[r, own + 1] -= kd
        if has_f:
            K[r, own + 2] -= kf
    return control.feedback(P, control.ss([], [], [], K), sign=1)


GL = {"Kp": 800.0, "Kd": 4.0, "Kf": 0.02}  # V/m, V·s/m, V/N on LINK
GH = {"Kp": 300.0, "Kd": 1.0}  # A/m, A·s/m on HANDLE


@pytest.mark.parametrize("which", ["link", "handle"])
def test_new_device_closed_loop_poles_match_python_control(ref, which) -> None:
    dev, mats, g = ((link(), link_matrices(), GL) if which == "link"
                    else (handle(), handle_matrices(), GH))
    cl = effector_by_hand(*mats, g, 2 if which == "link" else None)
    # each pole to 1e-10 relative or 1e3 eps kappa ‖A‖ (conftest.poles_agree)
    assert ref.poles_agree(spectrum(Effector(dev), g).poles, cl.A)


def test_handle_kp_limit_is_routh(ref) -> None:
    # Routh on tau m s³ + (m + tau b) s² + (b + kt Kd) s + kt Kp: unstable beyond
    # Kp = (m + tau b)(b + kt Kd) / (tau m kt), at ω² = (b + kt Kd) / (tau m).
    p, kd = HD, GH["Kd"]
    kp = (p["m"] + p["tau"] * p["b"]) * (p["b"] + p["kt"] * kd) / (p["tau"] * p["m"] * p["kt"])
    w = math.sqrt((p["b"] + p["kt"] * kd) / (p["tau"] * p["m"]))
    lim = stability_limits(path_along(Effector(handle()), GH, "Kp"), 0, np.inf)
    assert lim.stable_intervals[0][1] == pytest.approx(kp, rel=1e-10)  # closed form: rounding
    assert lim.crossings[0].omega == pytest.approx(w, rel=1e-10)
    gm = gain_margin(Effector(handle()), GH, "Kp")
    assert gm.upper_ratio * GH["Kp"] == pytest.approx(kp, rel=1e-10)
    # python-control's margin of the loop broken at Kp (Kd closed by hand)
    A, B, C, D = handle_matrices()
    inner = effector_by_hand(A, B, C, D, {"Kd": kd}, None)
    L = ref.siso(control.ss(inner.A, inner.B, inner.C, inner.D), "u[0]", "y[0]")
    (k_pc, w_pc), = [kw for kw in ref.gain_margins(L) if kw[1] > 1]
    # python-control's polynomial margins (normalised, conftest.gain_margins): 1e-8
    assert k_pc == pytest.approx(kp, rel=1e-8)
    assert w_pc == pytest.approx(w, rel=1e-8)


def test_link_gain_margins_match_python_control_and_bisection(ref) -> None:
    dev = link()
    mats = link_matrices()
    for name in ("Kp", "Kf"):
        gm = gain_margin(Effector(dev), GL, name)
        top = gm.upper_ratio * GL[name]
        others = {k: v for k, v in GL.items() if k != name}
        # bisection of numpy eigenvalues of the hand-built loop from the nominal gain up
        bis = _first_loss(ref, lambda k, others=others, name=name: effector_by_hand(*mats, {**others, name: k}).A,
                          GL[name], 1e3 * GL[name])
        assert top == pytest.approx(bis, rel=1e-9)  # bisection to 1e-13, crossing exact
        # python-control's stability_margins on the loop broken at that gain
        inner = effector_by_hand(*mats, others)
        row = 0 if name == "Kp" else 2
        L = ref.siso(control.ss(inner.A, inner.B, inner.C, inner.D), "u[0]", f"y[{row}]")
        ks = [k for k, _ in ref.gain_margins(L, omega_scale=1e3) if k > GL[name]]
        # normalised polynomial margins are good to ~1e-10 (conftest.gain_margins): 1e-8
        assert min(ks) == pytest.approx(top, rel=1e-8)


def test_differentiated_velocity_gives_the_same_closed_loop() -> None:
    # Without a velocity port the controller differentiates x: v = c_x (A x + B w). For
    # LINK and HANDLE c_x A is exactly the velocity row (products of 1.0 and 0.0), so the
    # closed loops are identical, bit for bit.
    for measured, diff, g in ((link(), link(velocity=False), GL),
                              (handle(), handle(velocity=False), GH)):
        assert measured.velocity_source == "measured"
        assert diff.velocity_source == "differentiated"
        a, b = Effector(measured).closed_loop(g).realize(), Effector(diff).closed_loop(g).realize()
        for m1, m2 in ((a.A, b.A), (a.B, b.B), (a.C, b.C), (a.D, b.D)):
            np.testing.assert_array_equal(m1, m2)


def test_link_static_stiffness_is_the_dc_gain(ref) -> None:
    # Effector: F_ext / x5 at DC with x_d = 0 (criteria.static_contact) against 1 / the DC
    # gain x_p / F_p of python-control's closed loop (a 7x7 solve: 1e-10 relative).
    cl = effector_by_hand(*link_matrices(), GL)
    want = 1.0 / control.dcgain(ref.siso(cl, "u[1]", "y[3]"))
    assert static_contact(Effector(link()), GL).stiffness == pytest.approx(want, rel=1e-10)


GHL = {"master.Kp": 300.0, "master.Kd": 1.0, "slave.Kp": 800.0, "slave.Kd": 4.0,
       "slave.Kf": 0.02}


def test_handle_link_teleoperator_against_python_control(ref) -> None:
    tele = Teleoperator(handle(), link())
    cl = teleop_by_hand(handle_matrices(), link_matrices(), GHL)
    assert ref.poles_agree(spectrum(tele, GHL).poles, cl.A)
    # gain units follow each side's command unit
    assert tele.gain_unit("master.Kp") == "A/m" and tele.gain_unit("slave.Kf") == "V/N"
    # Intersystem stiffness: the slave's tip clamped (LINK without its tip, by hand),
    # k_is = 1 / (x_h / F_h at DC); the force on the clamp F2 over F_h is the force
    # reflection ratio. A 8x8 solve: 1e-10.
    clamped = teleop_by_hand(handle_matrices(), link_matrices(clamped=True), GHL)
    xh = control.dcgain(ref.siso(clamped, "u[1]", "y[0]"))
    f2 = control.dcgain(ref.siso(clamped, "u[1]", "y[7]"))
    sc = static_contact(tele, GHL)
    assert sc.stiffness == pytest.approx(1.0 / xh, rel=1e-10)
    assert sc.force_reflection_ratio == pytest.approx(f2, rel=1e-10)
    # Free space: everything floats (no spring to ground), so Z(0) = 0 and the slew drag is
    # 1 / the residue of x_h / F_h at its simple pole s = 0: (c v)(wᵀ b) / (wᵀ v) with v, w
    # the right and left null vectors of the hand-built closed loop's A.
    v = sla.null_space(cl.A, rcond=1e-12)
    w = sla.null_space(cl.A.T, rcond=1e-12)
    assert v.shape[1] == w.shape[1] == 1
    b, c = cl.B[:, 1], cl.C[0]
    residue = float((c @ v[:, 0]) * (w[:, 0] @ b) / (w[:, 0] @ v[:, 0]))
    fs = free_space_impedance(tele, GHL)
    assert abs(fs.stiffness) < 1e-9 * abs(sc.stiffness)  # Z(0) = 0 to rounding
    # the null vectors of an 10x10 matrix with ‖A‖ ~ 1e5, conditioned ~1e3: 1e-8
    assert fs.drag == pytest.approx(1.0 / residue, rel=1e-8)


# --------------------------------------------------------------------------- 3. transfer functions


def _tf_at(G: control.TransferFunction, s: complex) -> np.ndarray:
    """G(s) entry by entry from the coefficients (numpy polyval), independent of python-control
    evaluation and of the realization."""
    return np.array([[np.polyval(G.num[i][j], s) / np.polyval(G.den[i][j], s)
                      for j in range(G.ninputs)] for i in range(G.noutputs)])


def _realized_at(dev: StateSpaceDevice, s: complex) -> np.ndarray:
    n = dev.A.shape[0]
    return dev.C @ np.linalg.solve(s * np.eye(n) - dev.A, dev.B) + dev.D


TF_PORTS = dict(command="u", position="x", interaction_force="Fp", interaction_position="xp")
POINTS = [0.3j, 2.0 + 5j, 40j, -0.7 + 100j, 1e3j]

# (transfer function, McMillan degree from the residues): for distinct simple poles the
# degree is the sum over the poles of the rank of the residue matrix.
_m, _b = 0.5, 2.0
TFS = {
    # SISO mass-damper with a stiff mount: degree 2
    "siso": (control.tf([[[3.0]]], [[[_m, _b, 40.0]]]), 2),
    # 1 x 2, shared denominator (s + 1)(s + 4): residues [1, 2]/3 at −1 and −[1, 2]/3 at −4,
    # rank 1 each: degree 2 (not 4, the sum of the entries' orders)
    "row": (control.tf([[[1.0], [2.0]]], [[[1, 5, 4], [1, 5, 4]]]), 2),
    # 2 x 2: residues at −1 [[1, 1], [1, 2]] (rank 2) and at −2 [[0, −1], [0, 0]] (rank 1): 3
    "square": (control.tf([[[1.0], [1.0]], [[1.0], [2.0]]],
                          [[[1, 1], [1, 3, 2]], [[1, 1], [1, 1]]]), 3),
    # 2 x 2 rank-one: [x; v] = [1; s] / (m s² + b s + k) [1, 1]: degree 2
    "rank1": (control.tf([[[1.0], [1.0]], [[1.0, 0.0], [1.0, 0.0]]],
                         [[[_m, _b, 40.0]] * 2] * 2), 2),
}


@pytest.mark.parametrize("name", list(TFS))
def test_transfer_function_realized_at_its_mcmillan_degree(name) -> None:
    G, degree = TFS[name]
    p, m = G.noutputs, G.ninputs
    ins = ["u", "Fp"][:m] if m == 2 else ["u"]
    outs = ["x", "xp"][:p] if p == 2 else ["x"]
    G = control.tf(G.num, G.den, inputs=ins, outputs=outs)
    ports = dict(TF_PORTS)
    if m == 1:
        ins = ["u", "Fp"]  # a SISO device has no port input: add one that does nothing
        G = control.tf([[G.num[0][0], [0.0]]], [[G.den[0][0], [1.0]]], inputs=ins,
                       outputs=outs)
    if p == 1:
        ports["interaction_position"] = "x"
    dev = StateSpaceDevice.from_control(G, ports)
    assert dev.A.shape == (degree, degree)
    for s in POINTS:
        want = _tf_at(G, s)
        got = _realized_at(dev, s)
        # a realization of degree <= 3 with coefficients O(1): 1e-10 relative is 1e5 eps
        assert np.max(np.abs(got - want)) <= 1e-10 * np.max(np.abs(want))


def test_table1_transfer_function_gives_the_paper_limit() -> None:
    # The paper's effector as a user would identify it: 10 transfer functions of the 5 x 2
    # port block (scipy's ss2tf, per input), realized back at the McMillan degree 5.
    P = effector_plant(P0, 5)
    nums = [[None, None] for _ in range(5)]
    dens = [[None, None] for _ in range(5)]
    for j in range(2):
        num, den = ssig.ss2tf(P.A, P.B, P.C, P.D, input=j)
        for i in range(5):
            nums[i][j], dens[i][j] = num[i], den
    G = control.tf(nums, dens, inputs=["u", "F_ext"], outputs=list(SIGNALS_OUT))
    dev = StateSpaceDevice.from_control(G, TABLE1_PORTS)
    assert dev.A.shape == (5, 5)
    (c,) = crossings(path_along(Effector(dev), {}, "Kp"))
    # ss2tf's coefficients carry rounding noise of ~1e-12 of the largest (1e11): the limit
    # moves by ~1e-10 relative; 1e-8 is the bound that noise allows.
    assert c.gain == pytest.approx(PAPER_EFFECTOR, abs=1e-3)
    (t1,) = crossings(path_along(Effector(P0, 5), {}, "Kp"))
    assert c.gain == pytest.approx(t1.gain, rel=1e-8)


def test_transfer_function_errors() -> None:
    siso = dict(command="u[0]", position="y[0]", interaction_force="u[1]",
                interaction_position="y[0]")

    def two(num, den, dt=0):
        return control.tf([[num, [1.0]]], [[den, [1.0, 1.0]]], dt)

    with pytest.raises(ModelError, match="improper") as e:
        StateSpaceDevice.from_control(two([1.0, 0, 0], [1.0, 1.0]), siso)
    assert e.value.key == "model"
    with pytest.raises(ModelError, match=r"share the factor \(s \+ 2\)"):
        StateSpaceDevice.from_control(two([1.0, 2.0], [1.0, 5.0, 6.0]), siso)
    # a complex pair is named by its quadratic (s² + 2 s + 5 for −1 ± 2j)
    with pytest.raises(ModelError, match=r"s² \+ 2 s \+ 5"):
        StateSpaceDevice.from_control(two([1.0, 2.0, 5.0], [1.0, 3.0, 7.0, 5.0]), siso)
    with pytest.raises(ModelError, match="discrete-time"):
        StateSpaceDevice.from_control(two([1.0], [1.0, -0.5], dt=0.01), siso)
    with pytest.raises(ModelError, match="from_control") as e:
        Teleoperator(master=control.ss(*handle_matrices()))
    assert e.value.key == "master"
    with pytest.raises(ModelError, match="from_control"):
        Effector(control.tf([1.0], [1.0, 1.0]))


# --------------------------------------------------------------------------- 4. contact


CONTACT = dict(Ke=2e4, B6=15.0, M6=0.4)


def test_contact_load_on_a_raw_slave_equals_table1(ref) -> None:
    d = raw_by_hand(ref, 5)
    g = {"master.Kp": 8e3, "slave.Kp": 8e3, "slave.Kf": 0.02, "master.Kd": 3.0}
    raw_t = Teleoperator(P0, d).in_contact(**CONTACT)
    t1 = Teleoperator().in_contact(**CONTACT)
    want = np.linalg.eigvals(t1.closed_loop(g).realize().A)
    # ten poles, kappa below ~1e3: 1e-9 relative
    assert ref.pole_error(spectrum(raw_t, g).poles, want) < 1e-9
    # and the hand-built reference (Ke, B6, M6 enter Params there: model.md section 1)
    hand = ref.teleop_loop(P0, P0.replace(CONTACT), (5, 5), g).A
    assert ref.poles_agree(spectrum(raw_t, g).poles, hand)
    # The contact range along Ke (B6, M6 kept; the touch-mass case of test_criteria),
    # exact crossings on both: 1e-9.
    g2 = {"master.Kp": 22790.0, "slave.Kp": 1e4}
    cr = contact_range(Teleoperator(P0, d).in_contact(0.0, 3.0, 0.5), g2)
    cr1 = contact_range(Teleoperator().in_contact(0.0, 3.0, 0.5), g2)
    assert cr.crossings and len(cr.crossings) == len(cr1.crossings)
    assert [c.gain for c in cr.crossings] == pytest.approx([c.gain for c in cr1.crossings],
                                                           rel=1e-9)
    assert np.array(cr.stable_intervals) == pytest.approx(np.array(cr1.stable_intervals),
                                                          rel=1e-9)
    # independent: numpy eigenvalues of the hand-built loop change sides at each crossing
    for c in cr.crossings:
        below, above = (ref.spectral_abscissa(ref.teleop_loop(
            P0, P0.replace({"Ke": c.gain * f, "B6": 3.0, "M6": 0.5}), (5, 5), g2).A) > 0
            for f in (1 - 1e-6, 1 + 1e-6))
        assert below != above


def test_contact_mass_on_a_port_the_port_force_does_not_accelerate() -> None:
    # A motion-source device: the command sets the port velocity (T dv/dt = u − v) and the
    # port force moves nothing; a tip force sensor reads the port force. A contact mass M6
    # leaves the motion alone and adds its inertial force to the reading:
    # F = F_e − Ke x − B6 v − M6 dv/dt (class docstring), dv/dt = (u − v)/T, by hand.
    T = 0.01
    A = np.array([[0.0, 1.0], [0.0, -1 / T]])
    B = np.array([[0.0, 0.0], [1 / T, 0.0]])
    C = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    D = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    ports = dict(command="u", position="x", velocity="v", force="F", interaction_force="Fp",
                 interaction_position="x", interaction_velocity="v")
    Ke, B6, M6 = 100.0, 2.0, 0.5
    dev = StateSpaceDevice(A, B, C, D, inputs=("u", "Fp"), outputs=("x", "v", "F"),
                           ports=ports, Ke=Ke, B6=B6, M6=M6)
    P = dev.plant()
    np.testing.assert_array_equal(P.A, A)  # the motion is the model's
    # the F row: x, v and (u, F_e) coefficients of F_e − Ke x − B6 v − M6 (u − v)/T
    np.testing.assert_allclose(P.C[2], [-Ke, -B6 + M6 / T], rtol=1e-15)
    np.testing.assert_allclose(P.D[2], [-M6 / T, 1.0], rtol=1e-15)
    # a port force that decelerates the port (negative mass: the force input's sign is
    # wrong) makes 1 + M6 c_v b_F vanish: refused, naming M6
    Bn = np.array([[0.0, 0.0], [1 / T, -1.0]])
    with pytest.raises(ModelError, match="decelerates") as e:
        StateSpaceDevice(A, Bn, C, D, inputs=("u", "Fp"), outputs=("x", "v", "F"),
                         ports=ports, M6=1.0)
    assert e.value.key == "M6"


# --------------------------------------------------------------------------- 5. bad models


def _link_kw(**over):
    A, B, C, D = link_matrices()
    kw = dict(A=A, B=B, C=C, D=D, inputs=("u", "Fp"), outputs=LINK_OUT, ports=LINK_PORTS)
    kw.update(over)
    return kw


BAD = [
    ("A not square", dict(A=np.ones((7, 6))), "A", "square"),
    ("B rows", dict(B=np.ones((6, 2))), "B", "7 x 2"),
    ("C columns", dict(C=np.ones((5, 6))), "C", "5 x 7"),
    ("D shape", dict(D=np.ones((5, 3))), "D", "5 x 2"),
    ("nan", dict(A=np.full((7, 7), np.nan)), "A", "finite"),
    ("inf in B", dict(B=np.array([[np.inf, 0]] + [[0, 0]] * 6)), "B", "finite"),
    ("no such signal", dict(ports={**LINK_PORTS, "position": "x9"}), "ports.position",
     "no signal"),
    ("output as command", dict(ports={**LINK_PORTS, "command": "x1"}), "ports.command",
     "must be an input"),
    ("input as position", dict(ports={**LINK_PORTS, "position": "u"}), "ports.position",
     "must be an output"),
    ("unknown port", dict(ports={**LINK_PORTS, "torque": "u"}), "ports.torque", "unknown port"),
    ("missing port", dict(ports={k: v for k, v in LINK_PORTS.items() if k != "position"}),
     "ports.position", "position port"),
    ("wrong unit", dict(units={"x1": "mm"}), "units.x1", "in m"),
    ("duplicate", dict(outputs=("x1", "v1", "F1", "xp", "x1")), "outputs", "twice"),
    ("in and out", dict(outputs=("x1", "v1", "F1", "xp", "u")), "outputs", "both"),
]


@pytest.mark.parametrize("kw,key,match", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_models_are_named(kw, key, match) -> None:
    with pytest.raises(ModelError, match=match) as e:
        StateSpaceDevice(**_link_kw(**kw))
    assert e.value.key == key


def test_position_feeding_through_needs_a_velocity_port() -> None:
    A, B, C, D = handle_matrices()
    D = D.copy()
    D[0, 0] = 1e-3  # x feeds through from u: dx/dt would need du/dt
    ports = {k: v for k, v in HANDLE_PORTS.items() if k != "velocity"}
    with pytest.raises(ModelError, match="feeds through") as e:
        StateSpaceDevice(A, B, C, D, inputs=("i_cmd", "Fh"), outputs=("x", "v"), ports=ports)
    assert e.value.key == "ports.velocity"


def test_unseen_unstable_mode_is_reported_and_analysed() -> None:
    # LINK plus a state that grows (dz/dt = z) and that no measurement sees: no gain can
    # move it. unseen_modes reports it; spectrum still runs and says unstable.
    A, B, C, D = link_matrices()
    A = sla.block_diag(A, [[1.0]])
    A[2, 7] = 1.0  # it drives the drive mass, but the controller never sees it
    B = np.vstack([B, [[0.0, 0.0]]])
    C = np.hstack([C, np.zeros((5, 1))])
    dev = StateSpaceDevice(A, B, C, D, inputs=("u", "Fp"), outputs=LINK_OUT, ports=LINK_PORTS)
    assert dev.unseen_modes() == pytest.approx([1.0], rel=1e-12)  # an exact eigenvalue
    # LINK's own drift mode (s = 0: no spring to ground) is seen and moved, in any state
    # units: current in mA and positions in mm (a similarity T) change no decision
    assert link().unseen_modes() == ()
    T = np.diag([1e3, 1e3, 1e3, 1e3, 1e3, 1e3, 1e3, 1.0])
    Ti = np.linalg.inv(T)
    scaled = StateSpaceDevice(T @ A @ Ti, T @ B, C @ Ti, D, inputs=("u", "Fp"),
                              outputs=LINK_OUT, ports=LINK_PORTS)
    assert scaled.unseen_modes() == pytest.approx([1.0], rel=1e-12)
    sp = spectrum(Effector(dev), GL)
    assert sp.stability == "unstable"
    assert np.max(sp.poles.real) == pytest.approx(1.0, rel=1e-9)


def test_kf_without_a_force_sensor_is_a_request_error() -> None:
    with pytest.raises(RequestError, match="force sensor") as e:
        Effector(handle()).closed_loop({"Kp": 1.0, "Kf": 0.1})
    assert e.value.key == "Kf"
    with pytest.raises(RequestError, match="force sensor") as e:
        Teleoperator(link(), handle()).closed_loop({"slave.Kf": 0.1})
    assert e.value.key == "slave.Kf"


def test_unknown_device_parameter_names_itself() -> None:
    with pytest.raises(ParameterError) as e:
        link().with_parameters({"K5": 1.0})
    assert e.value.key == "K5"


# --------------------------------------------------------------------------- 6. every analysis


TELE = Teleoperator(handle(), link())


def test_every_criterion_runs_on_user_devices(ref) -> None:
    c = criteria(TELE, GHL)
    d = c.as_dict()
    assert d  # every criterion either computed or stated not applicable
    sc = static_contact(TELE, GHL)
    assert c.intersystem_stiffness == pytest.approx(sc.stiffness, rel=1e-12)  # same solve
    # h11 = F_h / v_h = Z / s = b_fs + m_fs s + O(s²) where Z(0) = 0: at ω = 1e-3 rad/s the
    # next term is ~1e-6 of the first (the loop's poles are above 1 rad/s)
    fs = free_space_impedance(TELE, GHL)
    w = 1e-3
    h = hybrid_response(TELE, GHL, omega=[w, 10.0])
    assert h.H.shape == (2, 2, 2)
    assert complex(h.h11[0]) == pytest.approx(fs.drag + 1j * w * fs.mass, rel=1e-5)
    # Z is h11 times s, exactly
    assert h.Z == pytest.approx(h.h11 * 1j * h.omega, rel=1e-12)
    ll = llewellyn(TELE, GHL)
    assert ll is not None
    # margins in contact: in free space this pair floats (no spring to ground: a pole at
    # s = 0, which spectrum calls undecided); grounded, each gain margin's upper end against a bisection of numpy eigenvalues of the hand-built loop
    touch = TELE.in_contact(3e3, 10.0)
    m = margins(touch, GHL)
    assert m.stable and set(m.gain_margins) == {k for k, v in GHL.items() if v}
    up = m.gain_margins["slave.Kp"].upper_ratio * GHL["slave.Kp"]
    bis = _first_loss(ref, lambda k: teleop_by_hand(
        handle_matrices(), link_matrices(Ke=3e3, B6=10.0), {**GHL, "slave.Kp": k}).A,
        GHL["slave.Kp"], 1e3 * GHL["slave.Kp"])
    assert up == pytest.approx(bis, rel=1e-9)  # bisection to 1e-13, crossing exact


def test_delay_margin_on_user_devices() -> None:
    touch = TELE.in_contact(3e3, 10.0)
    tele = touch.with_channels(Channel("delay", 1e-4))
    dm = delay_margin(tele, GHL)
    assert dm.margin is not None and dm.margin > 0
    # at the total delay the rightmost pair is on the imaginary axis, at ω
    at = touch.with_delay(dm.total_delay)
    r = delay_spectrum(at.closed_loop(GHL), count=2)
    assert abs(r.spectral_abscissa) < 1e-6 * dm.omega  # Newton-refined crossing
    assert abs(abs(r.roots[0].imag) - dm.omega) < 1e-6 * dm.omega


def test_lmi_certificates_on_user_devices() -> None:
    # In contact (Ke, B6 at the slave's tip) the loop is grounded: no pole at s = 0, so a
    # decay rate and an H-infinity norm exist.
    tele = TELE.in_contact(3e3, 10.0)
    dr = loop_decay_rate(tele, GHL)
    exact = -spectrum(tele, GHL).spectral_abscissa
    assert 0 < dr.alpha <= exact * (1 + 1e-12)
    assert dr.alpha == pytest.approx(exact, rel=1e-4)  # the certified rate's stated rtol
    hn = loop_hinf_norm(tele, ("F_h",), ("x_h",), GHL)
    # independent lower bound: the peak of |x_h/F_h(jω)| on a grid, python-control's own
    # frequency response of the hand-built loop (input F_h is u[1], x_h is y[0])
    cl = teleop_by_hand(handle_matrices(), link_matrices(Ke=3e3, B6=10.0), GHL)
    G = control.ss(cl.A, cl.B[:, [1]], cl.C[[0]], cl.D[[0]][:, [1]])
    peak = max(abs(complex(G(1j * w))) for w in np.logspace(-2, 4, 600))
    assert peak <= hn.gamma * (1 + 1e-6)  # an upper bound, certified
    assert hn.gamma <= peak * 1.05  # a 600-point grid finds the peak to a few percent


def test_transfer_function_position_is_differentiated_without_rounding_feedthrough():
    """A slave read from transfer functions (two masses m1, m2 joined by a spring k, m1 damped
    by b to ground; u pushes m1, the port force pushes m2, x = x2) and no velocity port: the
    minimal realization's C B is rounding (1e-20) where the model's is exactly 0, and must not
    count as feedthrough. In contact with Ke the port-block poles are the roots of
    den + Ke (m1 s² + b s + k), den = (m1 s² + b s) m2 s² + k (m1 + m2) s² + k b s: a closed form
    independent of the realization (np.roots of a quartic with these well-separated roots is
    accurate to ~1e-12 relative; 1e-9 allows the realization's rounding)."""
    m1, m2, k, b, Ke = 2.0, 0.5, 2e4, 5.0, 1e3
    den = np.polyadd(np.polymul([m1, b, 0.0], [m2, 0.0, 0.0]), [0.0, 0.0, k * (m1 + m2), k * b, 0.0])
    G = control.tf([[[k], [m1, b, k]]], [[den, den]], inputs=["u", "F"], outputs=["x"])
    dev = StateSpaceDevice.from_control(G, ports=dict(
        command="u", position="x", interaction_force="F", interaction_position="x"))
    assert dev.A.shape == (4, 4)
    assert not np.any(dev.plant().D)  # the derivatives do not feed through
    poles = np.sort_complex(np.linalg.eigvals(dev.in_contact(Ke).plant().A))
    ref = np.sort_complex(np.roots(np.polyadd(den, Ke * np.array([0, 0, m1, b, k]))))
    assert np.allclose(poles, ref, rtol=1e-9, atol=0)
    # an exact delay needs the differentiated velocity to be a function of the state: it is
    tel = Teleoperator(slave=dev).with_delay(2e-3)
    assert tel.closed_loop({"master.Kp": 100.0, "slave.Kp": 100.0}).has_delay


def test_a_pair_with_no_spring_to_ground_has_one_named_drift_mode():
    """Table 1 sides with K5 = 0: displacing master and slave together (every position state 1,
    currents and velocities 0: r = (0, 1, 0, 1, 0) per side, states i, x3, v3, x5, v5) meets no
    force for any gains, so A r = 0 exactly and a pole stays at s = 0. drift_modes finds that
    one direction; spectrum says why it cannot call the loop stable; a spring to ground at the
    master's port (the operator's grasp) removes it."""
    from teleop_design.analysis.poles import spectrum

    p = Params().replace({"K5": 0.0})
    tel = Teleoperator(master=p, slave=p)
    gains = {"master.Kp": 1000.0, "slave.Kp": 1000.0}
    loop = tel.closed_loop(gains)
    R = loop.drift_modes()
    assert R.shape[1] == 1
    r = np.array([0, 1, 0, 1, 0, 0, 1, 0, 1, 0], float) / np.sqrt(4.0)
    assert abs(abs(R[:, 0] @ r) - 1.0) < 1e-12  # the same direction (unit vectors)
    sp = spectrum(loop)
    assert sp.drift == 1 and sp.stability == "undecided" and not sp.stable
    assert "spring to ground" in sp.reason
    held = tel.with_port_load("master", 200.0, 5.0)
    assert held.closed_loop(gains).drift_modes().shape[1] == 0
    assert spectrum(held, gains).stability == "stable"


@pytest.mark.parametrize("channel", [Channel("pade", 1e-3, 10), Channel("delay", 2e-3),
                                     Channel("lag", 1e-2)], ids=["pade10", "delay", "lag"])
def test_drift_is_found_through_every_channel_and_never_invented(channel):
    """The common displacement of a K5 = 0 pair stays a drift through any channel (at s = 0 a
    delay factor is 1 and a Padé or lag channel passes a constant unchanged), and the paper's
    pair (K5 = 113.2 N/m to ground on both sides) has none: a [10/10] Padé channel of 1 ms, whose
    coefficients span tens of decades, once showed eight false drift directions."""
    gains = {"master.Kp": 1000.0, "slave.Kp": 1000.0}
    p = Params().replace({"K5": 0.0})
    assert Teleoperator(master=p, slave=p).with_channels(channel).closed_loop(
        gains).drift_modes().shape[1] == 1
    assert Teleoperator().with_channels(channel).closed_loop(gains).drift_modes().shape[1] == 0
