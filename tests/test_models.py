"""The models: signal names and units, python-control conversion, agreement with the
independent reference of ``conftest.py`` (model.md sections 1 and 2), invariances, and full
against reduced order at low gain (model.md section 1, paper section 3.2)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from teleop_design.analysis.crossings import crossings
from teleop_design.analysis.path import path_along
from teleop_design.analysis.poles import eigvals_scaled, spectrum
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import preset

P = preset()
T_LAG = 0.5e-3  # s


def _sig(signals) -> list[tuple[str, str]]:
    return [(s.name, s.unit) for s in signals]


# --------------------------------------------------------------------------- names and units


@pytest.mark.parametrize(
    "order, overrides, states",
    [
        # model.md section 1: states i, x3, v3, x5, v5 (A, m, m/s, m, m/s)
        (5, {}, [("i", "A"), ("x3", "m"), ("v3", "m/s"), ("x5", "m"), ("v5", "m/s")]),
        (3, {}, [("i", "A"), ("x3", "m"), ("v3", "m/s")]),
        # order 2 with its force sensor: the control u (V) stays as an algebraic variable
        (2, {}, [("x", "m"), ("v", "m/s"), ("u", "V")]),
        # tau_amp > 0 adds the amplifier voltage V; L = 0 removes the current
        (5, {"tau_amp": 1e-3}, [("V", "V"), ("i", "A"), ("x3", "m"), ("v3", "m/s"),
                                ("x5", "m"), ("v5", "m/s")]),
        (5, {"L": 0.0}, [("x3", "m"), ("v3", "m/s"), ("x5", "m"), ("v5", "m/s")]),
        (3, {"L": 0.0, "tau_amp": 2e-3}, [("V", "V"), ("x3", "m"), ("v3", "m/s")]),
    ],
)
def test_effector_signals(order: int, overrides: dict, states: list) -> None:
    loop = Effector(P.replace(overrides), order).closed_loop({"Kp": 1e4})
    assert _sig(loop.states) == states
    assert loop.n_dynamic == len([s for s in states if s[0] != "u"])
    assert _sig(loop.inputs) == [("x_d", "m"), ("v_d", "m/s"), ("F_ext", "N")]
    assert _sig(loop.outputs) == [("x3", "m"), ("v3", "m/s"), ("F", "N"), ("x5", "m"),
                                  ("v5", "m/s")]


def test_teleoperator_signals() -> None:
    t = Teleoperator(master_order=5, slave_order=3,
                     to_slave=Channel("lag", T_LAG), to_master=Channel("pade", T_LAG, 2))
    loop = t.closed_loop({"master.Kp": 1e4})
    names = [s.name for s in loop.states]
    assert names == (
        ["master." + n for n in ("i", "x3", "v3", "x5", "v5")]
        + ["slave." + n for n in ("i", "x3", "v3")]
        + ["to_slave.z1", "to_master.z1", "to_master.z2"]
    )
    assert _sig(loop.inputs) == [("F_h", "N"), ("F_e", "N")]
    assert _sig(loop.outputs) == [
        ("x_h", "m"), ("v_h", "m/s"), ("x_e", "m"), ("v_e", "m/s"), ("master.x3", "m"),
        ("slave.x3", "m"), ("master.F", "N"), ("slave.F", "N"),
    ]
    assert set(loop.gain_names) == {f"{s}.{g}" for s in ("master", "slave")
                                    for g in ("Kp", "Kf", "Kd")}


# --------------------------------------------------------------------------- python-control


SYSTEMS = [
    ("eff5", Effector(P, 5), {"Kp": 2e4, "Kf": 0.02, "Kd": 15.0}),
    ("eff3", Effector(P, 3), {"Kp": 2e4, "Kf": 0.02}),
    ("eff2-descriptor", Effector(P, 2), {"Kp": 2e4, "Kf": 0.3, "Kd": 5.0}),
    ("eff5-amp-L0", Effector(P.replace(tau_amp=1e-3, L=0.0), 5), {"Kp": 1e4}),
    ("tele55", Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1.5e4, "master.Kf": 0.01}),
    ("tele-lag", Teleoperator(to_slave=Channel("lag", T_LAG), to_master=Channel("lag", T_LAG)),
     {"master.Kp": 1e4, "slave.Kp": 1e4, "slave.Kd": 10.0}),
    ("tele23", Teleoperator(master_order=2, slave_order=3),
     {"master.Kp": 1e4, "slave.Kp": 1e4, "master.Kf": 0.05}),
]


@pytest.mark.parametrize("name, system, gains", SYSTEMS, ids=[s[0] for s in SYSTEMS])
def test_statespace_poles_equal_spectrum(name, system, gains, ref) -> None:
    loop = system.closed_loop(gains)
    ss = loop.to_statespace()
    sp = spectrum(loop)
    assert ss.nstates == loop.n_dynamic == sp.poles.size
    # python-control computes its own eigenvalues of the state-space A (rtol 1e-10: the
    # condition numbers of these poles are below 1e3)
    assert ref.pole_error(ss.poles(), sp.poles) < 1e-10
    # python-control reserves '.' in signal names and turns it into '_'
    assert ss.input_labels == [s.name.replace(".", "_") for s in loop.inputs]
    assert ss.output_labels == [s.name.replace(".", "_") for s in loop.outputs]
    assert ss.state_labels == [s.name.replace(".", "_") for s in loop.states[: loop.n_dynamic]]


def test_statespace_refuses_an_exact_delay() -> None:
    loop = Teleoperator(to_slave=Channel("delay", 1e-3)).closed_loop({"master.Kp": 1e4})
    with pytest.raises(RequestError, match="delay"):
        loop.to_statespace()


# --------------------------------------------------------------------------- the reference


EFF_CASES = [
    (order, over, gains)
    for order in (5, 3, 2)
    for over in ({}, {"Sp": 2.0, "Sf": 0.5}, {"M6": 1.0, "B6": 30.0, "Ke": 5e4},
                 {"tau_amp": 5e-4})
    for gains in ({}, {"Kp": 1e4}, {"Kp": 2e4, "Kf": 0.03, "Kd": 20.0})
] + [(5, {"L": 0.0}, {"Kp": 1e4, "Kf": 0.02}), (3, {"L": 0.0}, {"Kp": 1e4, "Kd": 5.0})]


@pytest.mark.parametrize("order, over, gains", EFF_CASES)
def test_effector_matches_reference(order, over, gains, ref) -> None:
    p = P.replace(over)
    loop = Effector(p, order).closed_loop(gains)
    r = ref.effector_loop(p, order, gains)
    assert ref.pole_error(spectrum(loop).poles, r.poles()) < 1e-9
    # Same transfer functions (checks B, C, D too): x_d, v_d, F_ext to x3, v3, F, x5, v5.
    ss = loop.to_statespace()
    ins = [r.input_labels.index(n) for n in ("e_xd", "e_vd", "F_ext")]
    outs = [r.output_labels.index(f"e_{n}") for n in ("x3", "v3", "F", "x5", "v5")]
    for w in (0.3, 30.0, 1e3, 1e4):
        H = ss(1j * w)
        Hr = r(1j * w)[np.ix_(outs, ins)]
        np.testing.assert_allclose(H, Hr, rtol=1e-8, atol=1e-10 * np.max(np.abs(Hr)))


TELE_CASES = [
    ((5, 5), ("none",), {"master.Kp": 1e4, "slave.Kp": 1.5e4, "master.Kf": 0.01,
                         "slave.Kd": 20.0}),
    ((5, 5), ("lag", T_LAG), {"master.Kp": 1e4, "slave.Kp": 1e4, "master.Kd": 10.0}),
    ((5, 5), ("pade", T_LAG, 3), {"master.Kp": 8e3, "slave.Kp": 1e4}),
    ((2, 3), ("none",), {"master.Kp": 1e4, "slave.Kp": 1e4, "master.Kf": 0.05,
                         "slave.Kf": 0.02}),
    ((3, 2), ("lag", 2e-3), {"master.Kp": 5e3, "slave.Kp": 1e4, "slave.Kf": 0.1}),
]


@pytest.mark.parametrize("orders, ch, gains", TELE_CASES)
def test_teleoperator_matches_reference(orders, ch, gains, ref) -> None:
    master, slave = P, P.replace(Ke=2e4, B6=10.0, K4=2.5e5)
    chan = Channel(ch[0], *ch[1:])
    t = Teleoperator(master, slave, orders[0], orders[1], chan, chan)
    loop = t.closed_loop(gains)
    r = ref.teleop_loop(master, slave, orders, gains, ch, ch)
    assert ref.pole_error(spectrum(loop).poles, r.poles()) < 1e-9
    ss = loop.to_statespace()
    ins = [r.input_labels.index(n) for n in ("F_h", "F_e")]
    outs = [r.output_labels.index(n) for n in
            ("m_x5", "m_v5", "s_x5", "s_v5", "m_x3", "s_x3", "m_F", "s_F")]
    for w in (0.3, 30.0, 1e3):
        Hr = r(1j * w)[np.ix_(outs, ins)]
        np.testing.assert_allclose(ss(1j * w), Hr, rtol=1e-8, atol=1e-10 * np.max(np.abs(Hr)))


@pytest.mark.parametrize("kp_m, kp_s, kf", [(1e4, 1e4, 0.0), (5e3, 2e4, 0.0), (1e4, 3e3, 0.03)])
def test_teleoperator_splits_into_effector_modes(kp_m, kp_s, kf, ref) -> None:
    # Identical sides, no channel, Kd = 0, equal local Kf: with P(s) the effector (under its
    # Kf) from u to x3, d = x3m − x3s obeys (1 + (Kpm + Kps) P) d = 0 and Kps x3m + Kpm x3s
    # sees no position feedback (derivation in test_crossings.test_sum_rule_...). So the ten
    # poles are the effector's at Kp = Kpm + Kps together with its poles at Kp = 0.
    g = {"master.Kp": kp_m, "slave.Kp": kp_s, "master.Kf": kf, "slave.Kf": kf}
    tele = spectrum(Teleoperator().closed_loop(g)).poles
    eff = np.concatenate([
        spectrum(Effector(P, 5).closed_loop({"Kp": kp_m + kp_s, "Kf": kf})).poles,
        spectrum(Effector(P, 5).closed_loop({"Kf": kf})).poles,
    ])
    assert ref.pole_error(tele, eff) < 1e-9


# --------------------------------------------------------------------------- invariances


def test_state_unit_change_leaves_poles_unchanged(ref) -> None:
    # Expressing the states in other units (current in mA, positions in µm, velocities in
    # mm/s, the lag state in µm) is the similarity D A D⁻¹ with D diagonal: the poles are
    # unchanged, and the balanced eigensolver must see that to 1e-11 although D spans 1e6.
    t = Teleoperator(to_slave=Channel("lag", T_LAG), to_master=Channel("lag", T_LAG))
    A = t.closed_loop({"master.Kp": 1e4, "slave.Kp": 1e4}).realize().A
    factor = {"A": 1e3, "m": 1e6, "m/s": 1e3}
    loop = t.closed_loop()
    d = np.array([factor[s.unit] for s in loop.states])
    A_units = d[:, None] * A / d[None, :]
    assert ref.pole_error(eigvals_scaled(A_units), eigvals_scaled(A)) < 1e-11
    # and the same through python-control's similarity transform of the converted model
    ss = t.closed_loop({"master.Kp": 1e4, "slave.Kp": 1e4}).to_statespace()
    assert ref.pole_error(control.similarity_transform(ss, np.diag(d)).poles(), eigvals_scaled(A)) < 1e-11


def impedance_scaled(p, alpha: float):
    """Params with every mechanical impedance divided by ``alpha`` and R, L multiplied by it.

    With i = α i': L' = α L, R' = α R keep the winding equation, kt = Km G fixed keeps the
    back-EMF, and the mechanical equation divided by α (Jm, Bm, M3, B4, K4, M5, B5, K5, M6,
    B6, Ke all / α) keeps the force balance. The force sensor then reads F/α, so the force
    gain becomes α Kf; Kp and Kd (in V per m, V·s/m) are unchanged. The poles are the same.
    """
    mech = ("Jm", "Bm", "M3", "B3", "B4", "K4", "M5", "B5", "K5", "M6", "B6", "Ke")
    return p.replace({**{n: getattr(p, n) / alpha for n in mech},
                      "R": p.R * alpha, "L": p.L * alpha})


def reducer_scaled(p, gamma: float):
    """Params with G × γ, Km / γ, Jm / γ², Bm / γ²: kt = Km G, Md = Jm G², Bd = Bm G² unchanged."""
    return p.replace(G=p.G * gamma, Km=p.Km / gamma, Jm=p.Jm / gamma**2, Bm=p.Bm / gamma**2)


@pytest.mark.parametrize("order", [5, 3, 2])
@pytest.mark.parametrize("alpha", [1e-3, 0.37, 40.0])
def test_impedance_scaling_leaves_poles_unchanged(order, alpha, ref) -> None:
    g = {"Kp": 2e4, "Kf": 0.03, "Kd": 10.0}
    base = spectrum(Effector(P, order).closed_loop(g)).poles
    scaled = spectrum(Effector(impedance_scaled(P, alpha), order).closed_loop(
        {**g, "Kf": alpha * g["Kf"]})).poles
    assert ref.pole_error(scaled, base) < 1e-10


@pytest.mark.parametrize("gamma", [0.01, 3.0, 250.0])
def test_reducer_scaling_leaves_poles_unchanged(gamma, ref) -> None:
    g = {"master.Kp": 1e4, "slave.Kp": 1.2e4, "slave.Kf": 0.02}
    t0 = Teleoperator()
    t1 = Teleoperator(reducer_scaled(P, gamma), reducer_scaled(P, gamma))
    assert ref.pole_error(spectrum(t1.closed_loop(g)).poles,
                          spectrum(t0.closed_loop(g)).poles) < 1e-10


def test_impedance_scaling_changes_poles_if_Kf_is_not_scaled(ref) -> None:
    # The converse: the invariance above is not a tautology of the check.
    g = {"Kp": 2e4, "Kf": 0.03}
    base = spectrum(Effector(P, 5).closed_loop(g)).poles
    other = spectrum(Effector(impedance_scaled(P, 4.0), 5).closed_loop(g)).poles
    assert ref.pole_error(other, base) > 1e-3


# --------------------------------------------------------------------------- reduced orders


def _slow(poles: np.ndarray, n: int) -> np.ndarray:
    return poles[np.argsort(np.abs(poles))][:n]


@pytest.mark.parametrize("kp", [0.0, 10.0, 100.0, 1e3, 1e4])
def test_order2_matches_the_slow_poles_of_order5(kp, ref) -> None:
    # Paper section 3.2 ("rigid structure, moving load, no motor inductance"): the order-2
    # model keeps the actuator/load poles and drops the electrical pole (R/L ≈ 5.1e3 rad/s)
    # and the actuator/structure pair (≈ 860 rad/s). The relative error of the slow poles is
    # of first order in |λ|·L/R and of second order in |λ|/ω_s (perturbation of a neglected
    # fast lag and a neglected stiff spring); measured 0.16 %..7 % for Kp = 0..1e4 V/m,
    # within twice that estimate.
    w5 = spectrum(Effector(P, 5).closed_loop({"Kp": kp})).poles
    w2 = spectrum(Effector(P, 2).closed_loop({"Kp": kp})).poles
    lam = np.max(np.abs(w2))
    w_s = np.abs(_slow(w5, 4)[2:]).min()  # the actuator/structure pair
    estimate = lam * P.L / P.R + (lam / w_s) ** 2
    assert ref.pole_error(_slow(w5, 2), w2) <= 2 * estimate


def test_order2_converges_to_order5_as_neglected_dynamics_vanish(ref) -> None:
    # Shrinking L by 10 and stiffening K4 by 100 (the structure's frequency × 10) divides
    # both neglected time scales by 10, so the slow-pole error drops about tenfold each step.
    errors = []
    for m in range(4):
        p = P.replace(L=P.L / 10**m, K4=P.K4 * 100**m)
        w5 = spectrum(Effector(p, 5).closed_loop({"Kp": 1e3})).poles
        w2 = spectrum(Effector(p, 2).closed_loop({"Kp": 1e3})).poles
        errors.append(ref.pole_error(_slow(w5, 2), w2))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 5) & (ratios < 20)), errors
    assert errors[-1] < 2e-5


@pytest.mark.parametrize("kp", [0.0, 100.0, 1e3])
def test_order3_matches_the_structure_pair_of_order5(kp, ref) -> None:
    # Paper section 3.2 ("compliant structure with a slow load"): order 3 holds the load
    # still. Above the actuator/load frequencies the load of order 5 does move with the
    # structure: at the actuator/structure frequency the spring K4 sees the drive and the
    # load in series, ω² ≈ K4 (1/Md + 1/M5), against K4/Md with the load held. So with
    # Table 1 (Md = Jm G² = 0.45 kg, M5 = 2.65 kg) the pair is sqrt(1 + Md/M5) = 1.082
    # times faster in order 5; measured 1.077..1.080 (control and damping shift it by
    # < 0.5 %). The electrical pole agrees to 1e-4 (it is set by R/L).
    w5 = _slow(spectrum(Effector(P, 5).closed_loop({"Kp": kp})).poles, 5)
    w3 = _slow(spectrum(Effector(P, 3).closed_loop({"Kp": kp})).poles, 3)
    ratio = np.abs(w5[2]) / np.abs(w3[0])
    assert ratio == pytest.approx(np.sqrt(1 + P.drive_mass / P.M5), rel=5e-3)
    assert ref.pole_error(w5[4:], w3[2:]) < 1e-4


def test_order3_converges_to_order5_as_the_load_grows(ref) -> None:
    # With M5 → ∞ the load is still and order 5 reduces to order 3: the error of the
    # actuator/structure pair and the electrical pole is proportional to Md/M5
    # (measured 0.49·Md/M5).
    errors = []
    for M5 in (10.0, 100.0, 1e3, 1e4):
        p = P.replace(M5=M5)
        w5 = _slow(spectrum(Effector(p, 5).closed_loop({"Kp": 100.0})).poles, 5)[2:]
        w3 = spectrum(Effector(p, 3).closed_loop({"Kp": 100.0})).poles
        errors.append(ref.pole_error(w5, w3) / (p.drive_mass / M5))
    assert np.all((np.array(errors) > 0.3) & (np.array(errors) < 0.7)), errors


def test_reduced_order2_misses_the_jitter_mode() -> None:
    # The paper's point of the full model (section 4.1): the actuator/structure "jitter"
    # limits Kp. Order 5 loses stability at a finite Kp; order 2 (a second-order polynomial
    # with positive coefficients for every Kp >= 0) never does, and order 3 keeps the mode.
    assert len(crossings(path_along(Effector(P, 5), {}, "Kp"))) == 1
    assert len(crossings(path_along(Effector(P, 3), {}, "Kp"))) == 1
    assert crossings(path_along(Effector(P, 2), {}, "Kp")) == ()


# --------------------------------------------------------------------------- bad input (issue 7)


def test_gains_are_validated_in_one_place_for_every_route():
    """Unknown names (with a suggestion) and non-finite values are refused, naming the gain,
    whether the gains come to closed_loop, with_gains or realize."""
    from teleop_design.errors import RequestError

    t = Teleoperator()
    with pytest.raises(RequestError, match="did you mean 'slave.Kp'") as e:
        t.closed_loop({"slave.kp": 1.0})
    assert e.value.key == "slave.kp"
    loop = t.closed_loop({"master.Kp": 1e4})
    with pytest.raises(RequestError) as e:
        loop.realize({"bogus": 1.0})  # used to compute with every gain zero
    assert e.value.key == "bogus"
    for bad in (math.nan, math.inf, -math.inf, "1e4", None):
        with pytest.raises(RequestError) as e:
            loop.with_gains({"master.Kp": bad})
        assert e.value.key == "master.Kp"
        with pytest.raises(RequestError) as e:
            t.closed_loop({"slave.Kf": bad})
        assert e.value.key == "slave.Kf"
    with pytest.raises(RequestError) as e:
        Effector().closed_loop({"Kp": math.nan})
    assert e.value.key == "Kp"


def test_systems_refuse_what_is_not_a_parameter_set():
    from teleop_design.errors import ModelError

    for kw, key in (({"master": None}, "master"), ({"slave": "paper"}, "slave"),
                    ({"to_slave": None}, "to_slave")):
        with pytest.raises(ModelError) as e:
            Teleoperator(**kw)
        assert e.value.key == key
    with pytest.raises(ModelError) as e:
        Effector(params=None)
    assert e.value.key == "params"
    with pytest.raises(ModelError) as e:
        Teleoperator(slave_order=4)
    assert e.value.key == "slave_order"


@pytest.mark.parametrize(
    "name, value",
    [("G", 1e-300), ("Km", 1e-300), ("Sp", 1e-300), ("B5", 1e300), ("Ke", 1e300),
     ("tau_amp", 1e-300), ("K4", 1e300), ("Jm", 1e300)],
)
def test_parameters_float64_cannot_compute_with_are_named(name, value):
    """G = 1e-300 makes Jm·G² underflow to 0 (the drive mass vanishes); Ke = 1e300 puts
    Ke/M5 near 4e299, which the eigenvalue solvers overflow on. Both used to reach the user
    as LinAlgError or "array must not contain infs or NaNs"; now a ParameterError names the
    parameter, prefixed with its side in a teleoperator. These values are outside the
    physical ranges (teleop_design.ranges), which refuse them where a user gives them; the
    model's own check is for what sweeps build beyond the ranges, so it is tested there."""
    from teleop_design.errors import ParameterError
    from teleop_design.ranges import beyond_ranges

    with pytest.raises(ParameterError):
        P.replace({name: value})  # the range refuses it first
    with beyond_ranges():
        extreme = P.replace({name: value})
    with pytest.raises(ParameterError) as e:
        Teleoperator(slave=extreme)
    assert e.value.key == f"slave.{name}"
    with pytest.raises(ParameterError) as e:
        Effector(extreme)
    assert e.value.key == name


def test_wide_but_representable_parameters_are_accepted():
    """A stiff contact (1e9 N/m), a tiny inductance and a 100x reducer stay in range."""
    for over in ({"Ke": 1e9}, {"L": 1e-8}, {"G": 1e4}, {"K4": 1e9}):
        spectrum(Teleoperator(slave=P.replace(over)).closed_loop({"slave.Kp": 1e4}))


def test_huge_gains_are_refused_naming_the_gain():
    from teleop_design.errors import RequestError

    t = Teleoperator()
    for g in (1e300, -1e300, 1e120):
        with pytest.raises(RequestError) as e:
            t.closed_loop({"master.Kp": 1e4, "slave.Kp": g}).realize()
        assert e.value.key == "slave.Kp"
        with pytest.raises(RequestError) as e:
            spectrum(t.closed_loop({"master.Kf": g}))
        assert e.value.key == "master.Kf"
    spectrum(t.closed_loop({"slave.Kp": 1e8}))  # large, but computable


def test_channel_coefficients_out_of_range_name_the_channel_time():
    from teleop_design.errors import ModelError
    from teleop_design.ranges import beyond_ranges

    for model, T in (("pade", 1e300), ("lag", 1e-300)):
        with pytest.raises(ModelError) as e:  # outside the accepted range (ranges.py)
            Channel(model, T)
        assert e.value.key == "channel.T"
        with beyond_ranges():  # the model's own coefficient check, past the range
            ch = Channel(model, T)
            with pytest.raises(ModelError) as e:
                Teleoperator(to_slave=ch)
        assert e.value.key == "channel.T"
    with pytest.raises(ModelError) as e:
        Channel("delay", math.nan)
    assert e.value.key == "channel.T"


# --------------------------------------------------------------------------- the model's verbs

GAINS_T = {"master.Kp": 2e3, "slave.Kp": 2e3, "master.Kd": 5.0, "slave.Kd": 5.0,
           "slave.Kf": 1e-3}


def _same_loop(a, b) -> None:
    """Two closed loops with the same matrices, term by term (exactly: the same numbers go
    through the same operations), and the same delays."""
    for x, y in ((a.A, b.A), (a.B, b.B), (a.C, b.C), (a.D, b.D)):
        np.testing.assert_array_equal(x.const, y.const)
        assert list(x.terms) == list(y.terms)
        for k in x.terms:
            np.testing.assert_array_equal(x.terms[k], y.terms[k])
    assert [d.tau for d in a.delayed] == [d.tau for d in b.delayed]
    for (_, x), (_, y) in zip(a.delayed, b.delayed):
        for k in x.terms:
            np.testing.assert_array_equal(x.terms[k], y.terms[k])
    assert a.gains == b.gains


def test_with_delay_is_both_channels_at_T():
    T = 0.004
    built = Teleoperator(P, P, to_slave=Channel("delay", T), to_master=Channel("delay", T))
    for start in (Teleoperator(P, P), Teleoperator(P, P, to_slave=Channel("delay", 0.01),
                                                    to_master=Channel("delay", 0.02,
                                                                      extra_delay=0.001))):
        t = start.with_delay(T)
        assert t == built
        _same_loop(t.closed_loop(GAINS_T), built.closed_loop(GAINS_T))
    # a lag or Padé channel keeps its model and order, T its time constant
    lag = Teleoperator(P, P, to_slave=Channel("pade", 0.01, 4), to_master=Channel("lag", 0.01))
    assert lag.with_delay(T) == Teleoperator(P, P, to_slave=Channel("pade", T, 4),
                                             to_master=Channel("lag", T))
    assert Teleoperator(P, P).with_delay(0.0).closed_loop(GAINS_T).delayed == ()


def test_with_channels_replaces_both_or_one():
    ch = Channel("lag", T_LAG)
    t = Teleoperator(P, P)
    assert t.with_channels(ch) == Teleoperator(P, P, to_slave=ch, to_master=ch)
    assert t.with_channels(to_master=ch) == Teleoperator(P, P, to_master=ch)
    assert t.with_channels(to_slave=ch).to_master == Channel()
    from teleop_design.errors import ModelError

    with pytest.raises(ModelError):
        t.with_channels(ch, to_slave=ch)
    with pytest.raises(ModelError) as e:
        t.with_channels(to_slave="lag")
    assert e.value.key == "to_slave"


def test_in_contact_replaces_the_environment_only():
    t = Teleoperator(P, P)
    assert t.in_contact(5e3) == Teleoperator(P, P.replace(Ke=5e3))
    assert t.in_contact(5e3, B6=20.0) == Teleoperator(P, P.replace(Ke=5e3, B6=20.0))
    assert Effector(P, 3).in_contact(1e3) == Effector(P.replace(Ke=1e3), 3)
    _same_loop(t.in_contact(5e3).closed_loop(GAINS_T),
               Teleoperator(P, P.replace(Ke=5e3)).closed_loop(GAINS_T))
    from teleop_design.errors import ParameterError

    with pytest.raises(ParameterError) as e:
        t.in_contact(-1.0)
    assert e.value.key == "Ke"


def _rows(M: np.ndarray) -> set[int]:
    return set(np.flatnonzero(np.any(M != 0, axis=1)).tolist())


def test_delayed_terms_carry_their_channel():
    n = 5  # each order-5 effector's states come first: master 0-4, slave 5-9
    master, slave = set(range(n)), set(range(n, 2 * n))
    T = 0.004
    one = {
        "to_slave": Teleoperator(P, P, to_slave=Channel("delay", T)),
        "to_master": Teleoperator(P, P, to_master=Channel("delay", T)),
    }
    for name, t in one.items():
        (term,) = t.closed_loop(GAINS_T).realize().delayed
        assert term.channels == (name,)
        # what the slave receives acts on the slave's states, and the other way round
        assert _rows(term.matrix) <= (slave if name == "to_slave" else master)
        assert _rows(term.matrix)
        tau, M = term  # unpacks as (tau, matrix), indexes likewise
        assert tau == term[0] == T and M is term[1]
    both = Teleoperator(P, P, to_slave=Channel("delay", T), to_master=Channel("delay", T))
    (term,) = both.closed_loop(GAINS_T).delayed  # equal delays share one term
    assert term.channels == ("to_slave", "to_master")
    apart = Teleoperator(P, P, to_slave=Channel("delay", T), to_master=Channel("delay", 2 * T))
    terms = apart.closed_loop(GAINS_T).realize().delayed
    assert [(d.tau, d.channels) for d in terms] == [(T, ("to_slave",)), (2 * T, ("to_master",))]
    # delay_terms: the chosen channels as terms of their own, even at zero delay
    own = Teleoperator(P, P).closed_loop(GAINS_T, delay_terms=("to_master",)).realize()
    assert [(d.tau, d.channels) for d in own.delayed] == [(0.0, ("to_master",))]
    plain = Teleoperator(P, P).closed_loop(GAINS_T).realize()
    # the same products summed in two parts: round-off of the largest entry
    scale = float(np.max(np.abs(plain.A)))
    np.testing.assert_allclose(own.A + own.delayed[0].matrix, plain.A, rtol=0,
                               atol=1e-14 * scale)
    with pytest.raises(RequestError):
        Teleoperator(P, P).closed_loop(GAINS_T, delay_terms=("sideways",))


def test_along_a_direction_is_the_line_of_gains():
    loop = Teleoperator(P, P, to_slave=Channel("delay", 0.004),
                        to_master=Channel("delay", 0.004)).closed_loop(GAINS_T)
    d = {"master.Kp": 1.0, "slave.Kp": 0.5, "master.Kd": -0.01}
    line = loop.along(d, name="k")
    assert line.gain_names == ("k",) and line.gains == {"k": 0.0}
    for k in (0.0, 300.0, -150.0):
        g = {n: v + k * d.get(n, 0.0) for n, v in GAINS_T.items()}
        want = loop.with_gains(g).realize()
        got = line.realize({"k": k})
        # the same sums in another order: round-off of the largest entry
        scale = float(np.max(np.abs(want.A)))
        np.testing.assert_allclose(got.A, want.A, rtol=0, atol=1e-13 * scale)
        for (_, x), (_, y) in zip(got.delayed, want.delayed):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-13 * scale)
        assert [t.channels for t in got.delayed] == [t.channels for t in want.delayed]
    scaled = loop.along(loop.gains, origin={}, name="scale", nominal=1.0)
    for a in (1.0, 2.5):
        want = loop.with_gains({n: a * v for n, v in loop.gains.items()}).realize()
        got = scaled.realize({"scale": a})
        np.testing.assert_allclose(got.A, want.A, rtol=0, atol=1e-13 * np.max(np.abs(want.A)))
    with pytest.raises(RequestError) as e:
        loop.along({"master.Kq": 1.0})
    assert e.value.key == "master.Kq"
    with pytest.raises(RequestError) as e:
        loop.along({"master.Kp": math.inf})
    assert e.value.key == "master.Kp"


def test_as_loop_is_the_one_normaliser():
    from teleop_design.models import ClosedLoop, as_loop

    t = Teleoperator(P, P)
    _same_loop(as_loop(t, GAINS_T), t.closed_loop(GAINS_T))
    loop = t.closed_loop(GAINS_T)
    assert as_loop(loop) is loop
    assert as_loop(loop, {"master.Kp": 1.0}).gains == {**loop.gains, "master.Kp": 1.0}
    for bad in (None, "teleoperator", P):
        with pytest.raises(RequestError) as e:
            as_loop(bad)
        assert e.value.key == "system"
    with pytest.raises(RequestError) as e:
        as_loop(loop, {"bogus": 1.0})
    assert e.value.key == "bogus"
    # a loop built with plain (tau, matrix) pairs gets terms without channels
    plain = ClosedLoop(loop.E, loop.A, loop.B, loop.C, loop.D,
                       tuple((d.tau, d.matrix) for d in loop.delayed), loop.gains,
                       loop.states, loop.inputs, loop.outputs, loop.n_dynamic)
    assert all(d.channels == () for d in plain.delayed)


def test_a_remembered_plant_is_shared_read_only() -> None:
    # effector_plant remembers plants by their parameters: a second equal Params (built
    # apart) gets equal matrices, and they cannot be changed in place (which would change
    # every loop built from them)
    from teleop_design.models.effector import effector_plant
    from teleop_design.params import preset

    a = effector_plant(preset().replace(M6=0.5), 5)
    b = effector_plant(preset().replace(M6=0.5), 5)
    for x, y in zip((a.E, a.A, a.B, a.C, a.D), (b.E, b.A, b.B, b.C, b.D)):
        assert np.array_equal(x, y)
        with pytest.raises(ValueError):
            x[0, 0] = 1.0
