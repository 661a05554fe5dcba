"""The sample period as a design variable and the constraint Ts_min (synthesis/rate.py).

The front's points are re-checked at their own sample period with a discretization built here
by hand, independent of ``models/digital.py``: python-control's ``c2d`` (zero-order hold) of the
continuous plant and the law with a backward-difference velocity added as matrices, for a
controller with no computation delay and no channel delay (as in test_digital_design.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

# the hand-built discretization (c2d and the law added as matrices), shared with the fixed-rate
# design's tests
from test_digital_design import _transition_by_hand

from teleop_design import (
    Constraints,
    DesignSpec,
    DigitalController,
    Scenario,
    Teleoperator,
    Variable,
    cli,
    design,
    evaluate,
    pareto_front,
)
from teleop_design.synthesis.rate import sample_periods
from teleop_design.synthesis.spec import SamplePeriod

PROBLEMS = Path(__file__).resolve().parents[1] / "teleop_design" / "problems"
LOW, HIGH, TS_MIN = 2e-4, 2e-3, 3e-4  # s: Ts_min cuts the designed range from below
MARGIN = 1.5


def _spec(points: int = 3, ts_min: float | None = TS_MIN) -> DesignSpec:
    tele = Teleoperator().with_controller(DigitalController(1e-3, 0.0))
    return DesignSpec(
        method="nlp", points=points, objectives=("intersystem_stiffness", "sample_rate"),
        variables=(Variable("Kp", ("master.Kp", "slave.Kp"), 200.0, 20000.0, "log"),),
        constraints=Constraints(common_gain_margin=MARGIN, Ts_min=ts_min),
        scenarios=(Scenario("nominal", tele),), base_gains={},
        sample_period=SamplePeriod(LOW, HIGH))


@pytest.fixture(scope="module")
def spec() -> DesignSpec:
    return _spec()


@pytest.fixture(scope="module")
def front(spec):
    return pareto_front(spec)


def _rho(Ts: float, kp: float) -> float:
    """Spectral radius of the hand-built loop at ``Ts`` with both Kp at ``kp``."""
    F = _transition_by_hand(Teleoperator(), {"master.Kp": kp, "slave.Kp": kp}, Ts)
    return float(np.max(np.abs(np.linalg.eigvals(F))))


def _kp_limit(Ts: float) -> float:
    """The largest stable Kp (both sides) at ``Ts`` by bisection on the hand-built loop, to
    1e-4 relative: the independent stiffness limit along the designs' ray."""
    lo, hi = 1.0, 1e6
    assert _rho(Ts, lo) < 1 and _rho(Ts, hi) > 1
    while hi / lo > 1 + 1e-4:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if _rho(Ts, mid) < 1 else (lo, mid)
    return lo


# --------------------------------------------------------------------------- the problem file

BASE = """
[system]
kind = "teleoperator"
[gains.master]
Kp = 1000.0
[gains.slave]
Kp = 1000.0
"""
CONTROLLER = "[controller]\nTs = 1e-3\ncompute_delay = 5e-4\n"


def _file(tmp_path, controller: str, objectives: str, variables: str, constraints: str = ""):
    p = tmp_path / "rate.toml"
    p.write_text(BASE + controller + f"[design]\npoints = 3\nobjectives = {objectives}\n"
                 "[design.variables]\n" + variables
                 + 'Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }\n'
                 + "[design.constraints]\ncommon_gain_margin = 1.5\n" + constraints)
    return p


RATE = '["intersystem_stiffness", "sample_rate"]'
DRAG = '["intersystem_stiffness", "drag"]'
TS = "Ts = { low = 1e-4, high = 2e-3 }\n"


@pytest.mark.parametrize("controller, objectives, variables, constraints, key", [
    ("", RATE, TS, "", "design.variables.Ts"),  # no controller: no sample period
    (CONTROLLER, DRAG, TS, "", "design.variables.Ts"),  # Ts designed against drag
    (CONTROLLER, RATE, "Ts = { low = 1e-4, high = 2e-3, tied = true }\n", "",
     "design.variables.Ts.tied"),
    (CONTROLLER, RATE, "Ts = { low = 1e-4, high = 2e-3, scale = 'linear' }\n", "",
     "design.variables.Ts.scale"),
    (CONTROLLER, RATE, "Ts = { low = 1e-4, high = 2e-3, step = 1e-4 }\n", "",
     "design.variables.Ts.step"),
    (CONTROLLER, RATE, "Ts = { low = 0.0, high = 2e-3 }\n", "", "design.variables.Ts.low"),
    (CONTROLLER, RATE, "Ts = { low = 1e-4, high = 5.0 }\n", "", "design.variables.Ts.high"),
    (CONTROLLER, RATE, "Ts = { low = 2e-3, high = 1e-4 }\n", "", "design.variables.Ts"),
    (CONTROLLER, RATE, "", "", "design.objectives"),  # sample_rate without Ts designed
    (CONTROLLER, DRAG, "", "Ts_min = 2e-3\n", "design.constraints.Ts_min"),  # fixed Ts too short
    ("", DRAG, "", "Ts_min = 1e-4\n", "design.constraints.Ts_min"),  # no sample period at all
    (CONTROLLER, RATE, TS, "Ts_min = 5e-3\n", "design.constraints.Ts_min"),  # above Ts.high
    (CONTROLLER, RATE, TS, "Ts_min = 2.0\n", "design.constraints.Ts_min"),  # outside its range
])
def test_a_bad_sample_period_request_is_one_line_naming_its_key(
        tmp_path, capsys, monkeypatch, controller, objectives, variables, constraints, key):
    def never(*args, **kwargs):
        raise AssertionError("the front was computed before the request was refused")

    monkeypatch.setattr("teleop_design.synthesis.front.pareto_front", never)
    p = _file(tmp_path, controller, objectives, variables, constraints)
    rc = cli.main(["pareto", str(p)])
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and key + ":" in lines[0], err


def test_a_fixed_sample_period_meeting_ts_min_reports_it(tmp_path):
    """At a fixed Ts the bound is a constraint of every evaluation: the value is the
    controller's Ts, met, and active only where Ts sits on it."""
    tele = Teleoperator().with_controller(DigitalController(4e-4))
    for ts_min, active in ((2e-4, False), (4e-4, True)):
        spec = DesignSpec(
            method="nlp", points=3, objectives=("intersystem_stiffness", "drag"),
            variables=(Variable("Kp", ("master.Kp", "slave.Kp"), 200.0, 20000.0, "log"),),
            constraints=Constraints(Ts_min=ts_min), scenarios=(Scenario("nominal", tele),),
            base_gains={})
        c = {cv.name: cv for cv in evaluate(spec, spec.gains([1000.0])).constraints}["Ts_min"]
        assert (c.value, c.limit, c.satisfied, c.active, c.unit) == (4e-4, ts_min, True, active,
                                                                      "s")


def test_sample_periods_are_log_spaced_from_ts_min():
    # closed form of a geometric sequence from max(low, Ts_min) to high; 1e-12 relative is
    # the rounding of a power
    n = 5
    got = sample_periods(_spec(points=n), n)
    want = [TS_MIN * (HIGH / TS_MIN) ** (i / (n - 1)) for i in range(n)]
    assert got == pytest.approx(want, rel=1e-12)
    assert sample_periods(_spec(points=n, ts_min=None), n)[0] == LOW


# --------------------------------------------------------------------------- the front


def test_each_point_is_feasible_at_its_own_sample_period_in_an_independent_model(spec, front):
    assert front.points, front.message
    for p in front.points:
        Ts = p.sample_period
        assert TS_MIN <= Ts <= HIGH
        assert p.objectives["sample_rate"] == pytest.approx(1.0 / Ts, rel=1e-15)
        kp = p.gains["master.Kp"]
        # common gain margin >= 1.5: every common scale in [1, 1.5] stable; spectral radius
        # below 1 by more than the eigenvalues' rounding (1e-9 for a matrix of norm ~1e3)
        for a in np.linspace(1.0, MARGIN, 11):
            assert _rho(Ts, a * kp) < 1.0 - 1e-9, (Ts, kp, a)
        # the point's own constraint values are the sampled loop's at its Ts
        cons = {c.name: c for c in p.constraints}
        assert cons["common_gain_margin"].value >= MARGIN * (1 - 1e-9)
        assert cons["Ts_min"].value == Ts
    # the verification's problem runs the law at the point's period
    from teleop_design.synthesis.verification import point_spec

    at = point_spec(spec, front.points[0])
    assert at.scenarios[0].system.controller.Ts == front.points[0].sample_period


def test_the_independent_stiffness_limit_bounds_each_point_and_falls_with_ts(front):
    """At each point's Ts the largest stable Kp along the ray, Kp*, found by bisection on the
    hand-built loop, bounds the point: Kp <= Kp* / 1.5; where the gain margin is active the
    point sits on that bound within the pull-back's 0.1 % (plus the bisection's 1e-4)."""
    limits = []
    for p in front.points:
        kp_star = _kp_limit(p.sample_period)
        limits.append((p.sample_period, kp_star))
        kp = p.gains["master.Kp"]
        assert kp <= kp_star / MARGIN * (1 + 1e-4), (p.sample_period, kp, kp_star)
        if "common_gain_margin" in p.active:
            assert kp >= kp_star / MARGIN * (1 - 6e-3), (p.sample_period, kp, kp_star)
    # slower sampling, lower limit (the physics: a longer hold lags more), and the front
    # follows it: every level kept, each faster one stiffer
    limits.sort()
    assert all(a[1] > b[1] for a, b in zip(limits, limits[1:])), limits
    # every level kept: the three asked and those the refinement added around the knee
    assert len(front.extra["sample_periods"]) == 3
    assert len(front.points) == 3 + front.extra["refined_periods"]
    assert set(front.extra["sample_periods"]) <= {p.sample_period for p in front.points}
    k = [p.objectives["intersystem_stiffness"] for p in
         sorted(front.points, key=lambda q: q.sample_period)]
    assert all(a > b for a, b in zip(k, k[1:])), k


def test_ts_min_cutting_the_range_is_active_at_the_fastest_point(front):
    fastest = min(front.points, key=lambda p: p.sample_period)
    assert fastest.sample_period == TS_MIN
    assert "Ts_min" in fastest.active
    assert all("Ts_min" not in p.active for p in front.points if p is not fastest)


def test_records_and_command_report_carry_each_points_period(spec, front):
    from teleop_design.cli.design import pareto_report
    from teleop_design.cli.output import csv_table, format_pareto
    from teleop_design.problem_file import Problem

    recs = front.to_records()
    assert [r["sample_period"] for r in recs] == [p.sample_period for p in front.points]
    assert front.units["sample_period"] == "s" and front.units["sample_rate"] == "Hz"
    problem = Problem("<test>", "rate", spec.scenarios[0].system, {})
    report = pareto_report(problem, spec, front)
    assert [q["sample_period"] for q in report["points"]] == [p.sample_period for p in front.points]
    assert [q["sample_rate"] for q in report["points"]] == pytest.approx(
        [1.0 / p.sample_period for p in front.points], rel=1e-15)
    assert report["units"]["sample_period"] == "s" and report["units"]["sample_rate"] == "Hz"
    rows = csv_table(report)
    assert rows[0][2:4] == ["sample_period", "sample_rate"] and rows[1][2:4] == ["s", "Hz"]
    assert "sample_period" in format_pareto(report)


def test_the_design_is_verified_at_its_own_sample_period(spec, front):
    result = design(spec, refine=False)
    rec, v = result.recommendation, result.verification
    assert rec.point is not None and result.sample_period == rec.point.sample_period
    assert "Ts = " in rec.message and "Hz)" in rec.message
    assert result.verified, v.issues
    # the slew ran the controller at the point's Ts: the simulation's grid holds its sample
    # instants (to rounding, 1e-12 s)
    Ts = result.sample_period
    t = v.slew.simulation.t
    assert np.min(np.abs(t[:, None] - Ts * np.arange(1, 30)[None, :]), axis=0).max() < 1e-12
    assert result.verified_spec.scenarios[0].system.controller.Ts == Ts


def test_a_study_of_a_problem_designing_the_sample_period_is_refused(tmp_path):
    from teleop_design.errors import ProblemFileError
    from teleop_design.problem_file.study_file import study_from_dict

    p = _file(tmp_path, CONTROLLER, RATE, TS)
    with pytest.raises(ProblemFileError) as info:
        study_from_dict({"problem": str(p), "conditions": {"delay": [0.0, 1e-3]}},
                        base=tmp_path)
    assert info.value.key == "problem" and "design.variables.Ts" in str(info.value)


@pytest.mark.slow
def test_the_recommended_rate_hardly_moves_with_the_points():
    """The shipped rate problem with 3 and 6 periods: unrefined, its knee sat at 2.24 kHz and
    1.66 kHz (and 862 Hz with 12), moving with the front's fast end, the first sampled period
    on the plateau. Refined (periods added around the knee and the plateau's start until the
    knee stays put or neighbours are within 1 %), the two recommendations' rates agree within
    10 %: the knee of this smooth front (prominence about 0.1) is itself only that sharp, the
    refinement's 1 % brackets being finer than that."""
    rates = []
    for n in (3, 6):
        r = design(PROBLEMS / "digital_rate.toml", points=n)
        assert r.verified
        rates.append(r.sample_rate)
    assert abs(math.log(rates[0] / rates[1])) < math.log(1.10), rates
