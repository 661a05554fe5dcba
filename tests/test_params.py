"""Parameters: Table 1, validation, and the zero values a model accepts or rejects.

Table 1 of the paper (section 3.1) as corrected in model.md section 1 (Km = 51.9e-3 N·m/A).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from teleop_design.analysis.poles import spectrum
from teleop_design.errors import ModelError, ParameterError, TeleopError
from teleop_design.models import Effector, Teleoperator
from teleop_design.params import PARAM_INFO, Params, preset
from teleop_design.ranges import PARAM_RANGES, beyond_ranges

P = preset()

# Table 1 (paper section 3.1; model.md section 1), SI units.
TABLE_1 = {
    "Km": 51.9e-3, "R": 0.955, "Jm": 38.1e-6, "Bm": 17e-6, "L": 0.188e-3, "tau_amp": 0.0,
    "G": 108.7, "B3": 3.46, "M3": 0.0, "B4": 3.464, "K4": 2.83e5, "M5": 2.65, "B5": 17.32,
    "K5": 113.2, "M6": 0.0, "B6": 0.0, "Ke": 0.0, "Sp": 1.0, "Sf": 1.0,
}
FIELDS = [f.name for f in dataclasses.fields(Params)]


def test_paper_preset_is_table_1() -> None:
    assert P.as_dict() == TABLE_1
    assert set(PARAM_INFO) == set(FIELDS)
    assert all(isinstance(v, float) for v in P.as_dict().values())


def test_derived_quantities() -> None:
    # model.md section 1: Md = Jm G² + M3, Bd = Bm G², force constant Km G.
    assert P.drive_mass == pytest.approx(38.1e-6 * 108.7**2, rel=1e-15)
    assert P.drive_damping == pytest.approx(17e-6 * 108.7**2, rel=1e-15)
    assert P.force_constant == pytest.approx(51.9e-3 * 108.7, rel=1e-15)
    assert P.replace(M3=0.2).drive_mass == pytest.approx(38.1e-6 * 108.7**2 + 0.2, rel=1e-15)


def test_replace_overrides_and_keeps_the_rest() -> None:
    q = P.replace({"K4": 1e5}, M5=3)
    assert q.K4 == 1e5 and q.M5 == 3.0 and isinstance(q.M5, float)
    assert {k: v for k, v in q.as_dict().items() if k not in ("K4", "M5")} == {
        k: v for k, v in TABLE_1.items() if k not in ("K4", "M5")
    }
    assert P.K4 == 2.83e5  # the preset is untouched
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.K4 = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "typo, meant",
    [("k4", "K4"), ("tau_ampl", "tau_amp"), ("Jmm", "Jm"), ("KE", "Ke"), ("Jn", "Jm")],
)
def test_unknown_name_is_named_and_a_close_match_suggested(typo: str, meant: str) -> None:
    with pytest.raises(ParameterError) as info:
        P.replace({typo: 1.0})
    msg = str(info.value)
    assert repr(typo) in msg
    assert f"did you mean {meant!r}" in msg


def test_unknown_name_far_from_any_is_named_without_a_guess() -> None:
    with pytest.raises(ParameterError, match="'temperature'") as info:
        P.replace(temperature=300.0)
    assert "did you mean" not in str(info.value)


def test_unknown_preset() -> None:
    with pytest.raises(ParameterError, match="'papr'.*did you mean 'paper'"):
        preset("papr")


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_is_an_error_naming_the_parameter(name: str, bad: float) -> None:
    with pytest.raises(ParameterError, match=f"parameter {name} must be finite"):
        P.replace({name: bad})


@pytest.mark.parametrize("name", FIELDS)
def test_negative_is_an_error_naming_the_parameter(name: str) -> None:
    with pytest.raises(ParameterError, match=f"parameter {name} must be non-negative"):
        P.replace({name: -1e-3})


@pytest.mark.parametrize("name", ["R", "Km", "G", "Sp", "Sf"])
def test_zero_where_the_equations_need_a_positive_value(name: str) -> None:
    # R = 0: i = (V − kt v)/R undefined; Km = 0 or G = 0: no force from the motor and no
    # reflected drive; Sp = 0 or Sf = 0: a sensor that reads nothing.
    with pytest.raises(ParameterError, match=f"parameter {name} must be positive"):
        P.replace({name: 0.0})


@pytest.mark.parametrize("bad", ["1.0", None, True, [1.0], 1j])
def test_non_numbers_are_errors(bad) -> None:
    with pytest.raises(ParameterError, match="parameter K4 must be a number"):
        P.replace(K4=bad)


def test_errors_are_teleop_and_value_errors() -> None:
    with pytest.raises(TeleopError):
        P.replace(K4=-1.0)
    with pytest.raises(ValueError):
        P.replace(K4=-1.0)


# --------------------------------------------------------------------------- improper zeros


@pytest.mark.parametrize(
    "order, zeros, culprit",
    [
        # Md = Jm G² + M3 = 0 with no damping on the drive (Bm = 0, B4 = 0): the drive equation
        # 0·dv3/dt = kt i − K4 (x3 − x5) has no term in v3, so v3 is not determined (index 2).
        (5, {"Jm": 0, "M3": 0, "Bm": 0, "B4": 0}, "Jm"),
        (3, {"Jm": 0, "M3": 0, "Bm": 0, "B4": 0}, "Jm"),
        # ML = M5 + M6 = 0 with no damping on the load (B5 = B6 = B4 = 0): v5 undetermined.
        (5, {"M5": 0, "M6": 0, "B5": 0, "B4": 0}, "M5"),
    ],
)
def test_improper_zeros_are_rejected(order: int, zeros: dict, culprit: str) -> None:
    with pytest.raises(ParameterError, match=f"improper.*{culprit}"):
        Effector(P.replace(zeros), order)
    with pytest.raises(ParameterError, match=f"improper.*{culprit}"):
        Teleoperator(slave=P.replace(zeros), slave_order=order)


@pytest.mark.parametrize(
    "order, zeros, states",
    [
        # M3 = 0 is Table 1 itself (Jm > 0 keeps the drive mass).
        (5, {"M3": 0.0}, ["i", "x3", "v3", "x5", "v5"]),
        # Zero drive mass but a damper holding it: v3 is algebraic (index 1), order drops.
        (5, {"Jm": 0.0, "M3": 0.0}, ["i", "x3", "x5", "v5"]),
        # Zero load mass with load damping: v5 is algebraic.
        (5, {"M5": 0.0}, ["i", "x3", "v3", "x5"]),
    ],
)
def test_zeros_that_keep_the_equations_proper(order: int, zeros: dict, states: list) -> None:
    loop = Effector(P.replace(zeros), order).closed_loop({"Kp": 1e4})
    assert [s.name for s in loop.states] == states
    assert np.all(np.isfinite(spectrum(loop).poles))


def test_zero_mass_is_the_limit_of_a_small_mass() -> None:
    # An algebraic v3 (Md = 0) must be the limit Md -> 0 of the dynamic model: the finite
    # poles converge (one pole runs off to −∞ like −(Bd + B4)/Md). The shift of a finite pole
    # λ is of first order, ~ Md·|λ|/(Bd + B4): 3.4e-8 for the fastest (1.25e5 rad/s) at
    # Md = 1e-12 kg.
    # 1e-12 kg is below the physical range (from 1e-6 kg): a limit probed on purpose.
    p0 = P.replace(Jm=0.0, M3=0.0)
    w0 = np.sort_complex(spectrum(Effector(p0, 5).closed_loop({"Kp": 1e4})).poles)
    with beyond_ranges():
        small = p0.replace(M3=1e-12)
    w = spectrum(Effector(small, 5).closed_loop({"Kp": 1e4})).poles
    w = np.sort_complex(w[np.abs(w) < 1e9])
    np.testing.assert_allclose(w, w0, rtol=1e-7)


def test_tau_amp_adds_the_amplifier_pole() -> None:
    # tau_amp dV/dt = u − V in series (model.md section 1): at zero gains the loop is open,
    # so the poles are the effector's and −1/tau_amp.
    tau = 2e-3
    base = spectrum(Effector(P, 5).closed_loop()).poles
    amp = spectrum(Effector(P.replace(tau_amp=tau), 5).closed_loop()).poles
    assert amp.size == base.size + 1
    want = np.sort_complex(np.r_[base, -1.0 / tau])
    np.testing.assert_allclose(np.sort_complex(amp), want, rtol=1e-10)
    # and under feedback it is one more closed-loop state, changing the poles
    fb = spectrum(Effector(P.replace(tau_amp=tau), 5).closed_loop({"Kp": 1e4})).poles
    assert fb.size == 6


@pytest.mark.parametrize("order", [5, 3])
def test_L_zero_removes_the_current_and_is_the_small_L_limit(order: int) -> None:
    gains = {"Kp": 1e4, "Kf": 0.02}
    w0 = spectrum(Effector(P.replace(L=0.0), order).closed_loop(gains)).poles
    assert w0.size == order - 1
    # As L -> 0 the electrical pole runs to −R/L and the rest converge to the L = 0 model.
    with beyond_ranges():  # 1e-10 H is below the physical range (from 1e-8 H): a limit
        small = P.replace(L=1e-10)
    w = spectrum(Effector(small, order).closed_loop(gains)).poles
    assert np.min(w.real) < -0.5 * P.R / 1e-10
    w = np.sort_complex(w[np.abs(w) < 1e8])
    np.testing.assert_allclose(w, np.sort_complex(w0), rtol=1e-6)


def test_order_and_model_errors() -> None:
    for bad in (4, 1, True, "5"):
        with pytest.raises(ModelError, match="order"):
            Effector(P, bad)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- ranges


def test_ranges_cover_every_parameter_in_its_unit() -> None:
    assert set(PARAM_RANGES) == set(PARAM_INFO)
    for name, rng in PARAM_RANGES.items():
        assert rng.unit == PARAM_INFO[name][0], name
        assert getattr(P, name) in rng, name  # Table 1 itself is inside every range


@pytest.mark.parametrize("name", list(PARAM_INFO))
def test_values_outside_the_physical_range_are_refused_naming_it(name: str) -> None:
    rng = PARAM_RANGES[name]
    outside = [rng.high * 10, 1e300, 10**400]
    if rng.low > 0:
        outside += [rng.low / 10, 1e-300]
    for bad in outside:
        with pytest.raises(ParameterError) as info:
            P.replace({name: bad})
        assert info.value.key == name
        assert name in str(info.value) and rng.describe() in str(info.value), str(info.value)
        with pytest.raises(ParameterError):  # direct construction too
            Params(**{name: bad})
    for good in (rng.low, rng.high):
        if good > 0 or rng.zero:
            assert getattr(P.replace({name: good}), name) == good


def test_the_papers_misprinted_Km_is_outside_its_range() -> None:
    # Table 1 prints Km = 51.9e3 N·m/A; the value meant is 51.9e-3 (model.md, section 1)
    with pytest.raises(ParameterError, match=r"Km .*outside its range .*N·m/A"):
        P.replace(Km=51.9e3)


def test_beyond_ranges_is_for_sweeps_and_still_needs_valid_numbers() -> None:
    with beyond_ranges():
        assert P.replace(K4=1e15).K4 == 1e15
        with pytest.raises(ParameterError):
            P.replace(K4=-1.0)
        with pytest.raises(ParameterError):
            P.replace(K4=math.inf)
    with pytest.raises(ParameterError):  # and only inside the block
        P.replace(K4=1e15)


@pytest.mark.parametrize("bad", [None, 3, ["paper"]])
def test_preset_of_a_non_name_is_a_parameter_error(bad) -> None:
    with pytest.raises(ParameterError, match="preset") as info:
        preset(bad)  # type: ignore[arg-type]
    assert info.value.key == "preset"


def test_replace_with_a_non_mapping_is_a_parameter_error() -> None:
    with pytest.raises(ParameterError, match="mapping"):
        P.replace([("K4", 1.0)])  # type: ignore[arg-type]
