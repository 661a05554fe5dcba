"""The recommendation on a front and its verification independent of the optimizer.

References, none from the code under test:

- the paper, section 4.1: the teleoperator's actuator/structure poles cross when
  Kp,master + Kp,slave reaches the single effector's limit, 32805 V/m ("the position gains
  add"; Figure 7: 22806 + 10000). So with Kf = 0, no delay and tied gains, Kp = 17000 V/m
  each (sum 34000) is unstable, and Kp = 16000 V/m (sum 32000) is stable with a common gain
  margin of 32805/32000 = 1.0252;
- the slew drag ``b_fs`` of :func:`~teleop_design.synthesis.evaluate.evaluate` (Taylor series
  of the impedance at s = 0) against the time domain: at constant speed the steady response
  of Z(s) = k_fs + b_fs s + m_fs s² + … is F_h = k_fs x_h + b_fs v, which the simulation
  measures;
- the force reflection at a wall against (a) the static ratio of
  :func:`~teleop_design.analysis.criteria.force_reflection_ratio` (rigid environment) and
  (b) a DC solve written here: the linear loop with the wall as a spring Kw on the slave,
  ``x = −(A + Σ A_τ)⁻¹ b_h F_h``, so ΔF_wall/ΔF_h = Kw x_e / F_h;
- knee and drag-limited choices on hand-made fronts whose answer is obvious by construction.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from teleop_design import Channel, RequestError, Teleoperator
from teleop_design.analysis.criteria import force_reflection_ratio
from teleop_design.problem_file import parse_design
from teleop_design.synthesis.api import DesignResult, design
from teleop_design.synthesis.batch import BatchEvaluator
from teleop_design.synthesis.evaluate import evaluate
from teleop_design.synthesis.recommend import RecommendationStatus, recommend
from teleop_design.synthesis.result import ConstraintValue, Front, FrontPoint, FrontStatus
from teleop_design.synthesis.trials import SlewSettings, WallSettings
from teleop_design.synthesis.verification import verify

DEFAULT_PROBLEM = Path(__file__).resolve().parent.parent / "teleop_design" / "problems" / "design_default.toml"
PAPER_SUM_LIMIT = 32805.0  # V/m, paper section 4.1: Kp,master + Kp,slave at the crossing
OBJ = ("intersystem_stiffness", "drag")


def _spec(channel: Channel, variables: dict, constraints: dict, **extra):
    system = Teleoperator(to_slave=channel, to_master=channel)
    return parse_design({"variables": variables, "constraints": constraints, **extra}, system, {})


def _front(points: list[tuple[float, float]], objectives=OBJ, gains=None) -> Front:
    fps = tuple(
        FrontPoint(dict(gains[i]) if gains else {"master.Kp": float(i), "slave.Kp": float(i)},
                   {objectives[0]: k, objectives[1]: b}, (), ())
        for i, (k, b) in enumerate(points)
    )
    return Front("test", objectives, fps, 1.0, (0.0, 1e3), FrontStatus.OK)


@pytest.fixture(scope="module")
def free_spec():
    """Delay-free paper teleoperator, tied Kp, common gain margin 1.5."""
    return _spec(Channel(), {"Kp": {"low": 500.0, "high": 16000.0, "scale": "log"}},
                 {"common_gain_margin": 1.5, "min_damping": 0.02})


# --------------------------------------------------------------------------- recommend


def test_knee_by_default(free_spec) -> None:
    # (k_is N/m, drag N·s/m): the middle point buys 8x the stiffness for 20 % more drag, the
    # last adds 10 % for 2.5x the drag: the knee is obviously the middle one
    front = _front([(1000.0, 10.0), (8000.0, 12.0), (8800.0, 30.0)])
    rec = recommend(front, free_spec)
    assert rec.status is RecommendationStatus.KNEE and rec.index == 1
    assert rec.point is front.points[1] and rec.gains == front.points[1].gains
    assert (rec.intersystem_stiffness, rec.drag, rec.smallest_drag) == (8000.0, 12.0, 10.0)
    assert "knee" in rec.message and "N/m" in rec.message and "N·s/m" in rec.message


def test_front_without_knee_falls_back_to_nearest_ideal(free_spec) -> None:
    # bends away from the ideal corner (top left in drag–stiffness): no knee; the nearest
    # point to the ideal corner in normalised objectives is (3000, 15): u = (0.8, 0.5) → 0.94,
    # against 1 for either end
    front = _front([(1000.0, 10.0), (3000.0, 15.0), (11000.0, 20.0)])
    rec = recommend(front, free_spec)
    assert rec.status is RecommendationStatus.COMPROMISE and rec.index == 1
    assert "no knee" in rec.message
    # a tie between the two ends (every interior point farther) goes to the stiffer one
    front = _front([(1000.0, 10.0), (1500.0, 19.0), (11000.0, 20.0)])
    assert recommend(front, free_spec).index == 2


def test_stiffest_under_max_drag(free_spec) -> None:
    front = _front([(1000.0, 10.0), (8000.0, 12.0), (8800.0, 30.0)])
    rec = recommend(front, free_spec, max_drag=12.0)  # the bound itself is allowed
    assert rec.status is RecommendationStatus.MAX_DRAG and rec.index == 1 and rec.max_drag == 12.0
    assert recommend(front, free_spec, max_drag=11.99).index == 0
    assert recommend(front, free_spec, max_drag=1e3).index == 2


def test_max_drag_below_the_front_is_an_outcome(free_spec) -> None:
    front = _front([(1000.0, 10.0), (8000.0, 12.0)])
    rec = recommend(front, free_spec, max_drag=5.0)
    assert rec.status is RecommendationStatus.DRAG_UNREACHABLE and not rec.found
    assert rec.point is None and rec.gains is None and rec.smallest_drag == 10.0
    assert "5" in rec.message and "10" in rec.message and "N·s/m" in rec.message


def test_empty_front_is_an_outcome(free_spec) -> None:
    front = Front("grid", OBJ, (), 0.0, (0.0, 1.0), FrontStatus.INFEASIBLE,
                  "no design meets every constraint: min_damping >= 0.5 is violated")
    rec = recommend(front, free_spec)
    assert rec.status is RecommendationStatus.NO_DESIGN and rec.point is None
    assert "min_damping" in rec.message


@pytest.mark.parametrize("bad", [0.0, -3.0, math.nan, math.inf, True, "100"])
def test_bad_max_drag_raises(free_spec, bad) -> None:
    with pytest.raises(RequestError, match="max_drag"):
        recommend(_front([(1.0, 1.0)]), free_spec, max_drag=bad)


def test_max_drag_on_a_front_of_other_objectives(free_spec) -> None:
    """A front of stiffness against apparent mass: the drags come from the nominal system.

    Reference drags: the batched low-frequency series of
    :class:`~teleop_design.synthesis.batch.BatchEvaluator` (a separate implementation of the
    impedance series from the one :func:`recommend` calls).
    """
    kps = [600.0, 2000.0, 9000.0]
    gains = [{"master.Kp": k, "slave.Kp": k} for k in kps]
    front = _front([(float(i), 5.0 - i) for i in range(3)], ("intersystem_stiffness", "mass"),
                   gains)
    loop = free_spec.scenarios[0].system.closed_loop(gains[0])
    batch = BatchEvaluator(loop, ["master.Kp", "slave.Kp"]).evaluate(
        np.array([[k, k] for k in kps]))
    drags = np.asarray(batch.drag)
    limit = float(0.5 * (drags[1] + drags[2]))  # between the second and third drag
    assert drags[0] < drags[1] < limit < drags[2]
    rec = recommend(front, free_spec, max_drag=limit)
    assert rec.index == 1
    assert rec.drag == pytest.approx(drags[1], rel=1e-9)


# --------------------------------------------------------------------------- verify


@pytest.fixture(scope="module")
def delay_case():
    """Paper teleoperator, exact 2 ms delay each way, Kp = 1000 V/m, Kf = 0.01 V/N tied."""
    spec = _spec(Channel("delay", 0.002),
                 {"Kp": {"low": 100.0, "high": 5000.0, "scale": "log"},
                  "Kf": {"low": 0.0, "high": 0.05}},
                 {"common_gain_margin": 1.5, "min_damping": 0.02})
    gains = spec.gains([1000.0, 0.01])
    return spec, gains, verify(spec, gains)


def test_verified_design(delay_case) -> None:
    spec, gains, v = delay_case
    assert v.verified and v.issues == ()
    assert v.spectral_abscissa < 0 and v.roots_converged
    assert all(c.satisfied for c in v.evaluation.constraints)
    assert v.margins is not None and v.margins.stable
    assert v.margins.common_gain_margin is not None and v.margins.common_gain_margin > 1.5
    assert v.slew.bounded and v.slew.settled and v.wall.bounded and v.wall.settled
    assert v.wall.contact and v.wall.in_contact_range
    assert v.wall.settings.stiffness == 1e5  # no Ke_max in the problem: the default wall
    # every value a user reads is finite and in range
    assert v.slew.peak_force > 0 and v.wall.peak_force >= v.wall.steady_wall_force[1] > 0
    assert 0 < v.slew.peak_tracking_error < 0.05  # m


def _same(a: object, b: object) -> bool:
    """Bit for bit: dataclasses field by field, arrays element by element (NaN equal)."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))  # type: ignore[arg-type]
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)  # type: ignore[union-attr,index]
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def test_verification_in_worker_processes_is_the_same(delay_case) -> None:
    """With two workers the margins and the slew run in forked processes beside the contact
    range and the wall strike: the same computations, so the same verification bit for bit
    (the reference is the one-process run)."""
    spec, gains, v = delay_case
    assert _same(verify(spec, gains, workers=2), v)


@pytest.mark.parametrize("bad", [0, 257, 1.5, True, "2"])
def test_verify_refuses_bad_workers(free_spec, bad) -> None:
    with pytest.raises(RequestError, match="workers") as err:
        verify(free_spec, free_spec.gains([1000.0]), workers=bad)
    assert err.value.key == "workers"


def test_slew_drag_matches_the_series(delay_case) -> None:
    """Time domain against Taylor series: (F_h − k_fs x_h)/v_h at cruise equals b_fs.

    Tolerance 1 %: the zero-order hold of the simulation adds about step/2 = 10 µs to each
    channel delay (the drag grows by roughly 25 N·s/m per ms of delay here, so ~0.25 N·s/m,
    0.2 %), and the transient left after six time constants is below 0.3 %.
    """
    spec, gains, v = delay_case
    b_fs = evaluate(spec, gains).objectives["drag"]
    assert v.slew.drag_measured == pytest.approx(b_fs, rel=1e-2)
    assert v.slew.drag_predicted == pytest.approx(b_fs, rel=1e-12)
    # the cruise was at the commanded speed less the hand spring's share of the K5 springs
    assert 0.8 * v.slew.settings.speed < v.slew.cruise_speed < v.slew.settings.speed


def test_wall_force_reflection(delay_case) -> None:
    """ΔF_wall/ΔF_h at the wall against the static ratio and a DC solve of the wall loop.

    Against the rigid-environment ratio of analysis.criteria: within 1 % (the wall's finite
    stiffness, 1e5 N/m, lets the slave's K5 spring take a few tenths of a percent). Against the
    DC solve with the wall as a linear spring: within 0.5 % (what settling leaves).
    """
    spec, gains, v = delay_case
    system = spec.scenarios[0].system
    ratio = force_reflection_ratio(system, gains)
    assert v.wall.incremental_ratio == pytest.approx(ratio, rel=1e-2)
    kw = v.wall.settings.stiffness
    loop = replace(system, slave=system.slave.replace(Ke=kw)).closed_loop(gains)
    r = loop.realize()
    a_dc = r.A + sum(M for _, M in r.delayed)
    ih = [s.name for s in loop.inputs].index("F_h")
    ie = [s.name for s in loop.outputs].index("x_e")
    x_e = r.C[ie] @ np.linalg.solve(a_dc, -r.B[:, ih])  # m per N of operator force
    assert v.wall.incremental_ratio == pytest.approx(kw * x_e, rel=5e-3)


def test_verify_catches_a_violated_margin(free_spec) -> None:
    """Kp = 16000 V/m each: stable (sum 32000 < 32805, paper 4.1) but the gains can only grow
    by 32805/32000 = 1.0252, below the required 1.5."""
    v = verify(free_spec, {"master.Kp": 16000.0, "slave.Kp": 16000.0}, with_margins=False,
               simulate_s=0.4, slew=SlewSettings(step=5e-5), wall=WallSettings(step=5e-5))
    assert not v.verified
    cgm = {c.name: c for c in v.evaluation.constraints}["common_gain_margin"]
    assert not cgm.satisfied
    assert cgm.value == pytest.approx(PAPER_SUM_LIMIT / 32000.0, rel=2e-4)
    assert any("common_gain_margin" in i for i in v.issues)
    assert v.spectral_abscissa < 0


def test_verify_catches_an_unstable_design(free_spec) -> None:
    """Kp = 17000 V/m each: the sum 34000 V/m is past the 32805 V/m limit (paper 4.1)."""
    v = verify(free_spec, {"master.Kp": 17000.0, "slave.Kp": 17000.0}, with_margins=False,
               slew=SlewSettings(step=5e-5), wall=WallSettings(step=5e-5))
    assert not v.verified and v.spectral_abscissa > 0
    assert not {c.name: c for c in v.evaluation.constraints}["stable"].satisfied
    assert not v.slew.bounded  # the simulation shows the growth
    assert any("unstable" in i for i in v.issues)


def test_verify_rejects_bad_settings(free_spec) -> None:
    g = {"master.Kp": 1000.0, "slave.Kp": 1000.0}
    with pytest.raises(RequestError, match="simulate_s"):
        verify(free_spec, g, simulate_s=-1.0)
    with pytest.raises(RequestError, match="speed"):
        SlewSettings(speed=0.0)
    with pytest.raises(RequestError, match="forces"):
        WallSettings(forces=(20.0, 10.0))
    with pytest.raises(RequestError):
        verify(free_spec, {"master.Kq": 1.0})


# --------------------------------------------------------------------------- design


def test_design_recommends_and_verifies(free_spec) -> None:
    res = design(free_spec, method="grid", points=4)
    assert isinstance(res, DesignResult) and res.front.status is FrontStatus.OK
    again = recommend(res.front, free_spec)
    assert res.recommendation.index == again.index and res.recommendation.point is not None
    assert res.verification is not None and res.verified
    assert dict(res.verification.gains) == dict(res.recommendation.point.gains)
    # every front point meets its constraints when re-evaluated independently
    for p in res.front.points:
        assert evaluate(free_spec, p.gains).feasible


def test_design_infeasible_is_an_outcome(free_spec) -> None:
    spec = replace(free_spec, constraints=replace(free_spec.constraints, min_damping=0.5))
    res = design(spec, method="grid", points=3)
    assert res.front.status is FrontStatus.INFEASIBLE
    assert res.recommendation.status is RecommendationStatus.NO_DESIGN
    assert res.verification is None and not res.verified
    assert "min_damping" in res.recommendation.message


def test_design_checks_max_drag_first(free_spec) -> None:
    with pytest.raises(RequestError, match="max_drag"):
        design(free_spec, max_drag=-1.0)


def test_constraint_value_type_is_shared() -> None:
    # the verification reports the shared ConstraintValue type of result.py
    cv = ConstraintValue("max_drag", 1.0, 2.0, "<=", True)
    assert cv.scenario == "nominal" and cv.active is False


# --------------------------------------------------------------------------- issue 7: the wall


def _data_spec(name: str):
    from pathlib import Path

    from teleop_design.problem_file import load_problem

    prob = load_problem(Path(__file__).resolve().parent / "data" / name)
    return parse_design(prob.design, prob.system, prob.gains)


def _free_travel_per_newton(system, gains) -> float:
    """Static slave displacement per newton of operator force in free space (m/N): a DC
    solve written here, ``x = −(A + Σ A_τ)⁻¹ b_h``."""
    loop = system.closed_loop(gains)
    r = loop.realize()
    a_dc = r.A + sum(M for _, M in r.delayed)
    ih = [s.name for s in loop.inputs].index("F_h")
    ie = [s.name for s in loop.outputs].index("x_e")
    return float(abs(r.C[ie] @ np.linalg.solve(a_dc, -r.B[:, ih])))


def test_the_wall_is_pressed_at_both_force_levels() -> None:
    """A design whose slave travels 7 mm under the first force (10 N) and 14 mm under the
    second (20 N), against a wall 10 mm away: the ratio of the changes was once taken
    between free space and contact. The wall comes in to half the 10 N travel; both levels
    press on it, and the ratio agrees with the rigid-environment ratio within 1 % (the
    tolerance of test_wall_force_reflection)."""
    spec = _data_spec("design_untied_1ms.toml")
    system = spec.scenarios[0].system
    g = spec.gains({"master.Kp": 6793.18407, "slave.Kp": 704.52627, "master.Kf": 0.0,
                    "slave.Kf": 0.03492})
    per_n = _free_travel_per_newton(system, g)
    assert 10.0 * per_n < 0.01 < 20.0 * per_n  # the case the check once failed
    v = verify(spec, g, with_margins=False)
    assert v.wall.pressed == (True, True)
    assert v.wall.settings.gap == pytest.approx(0.5 * 10.0 * per_n, rel=1e-9)
    assert v.wall.incremental_ratio == pytest.approx(force_reflection_ratio(system, g), rel=1e-2)
    assert not any("wall" in i for i in v.issues), v.issues


def test_a_wall_the_operator_cannot_push_the_slave_to_is_still_rejected() -> None:
    """The knee of the default problem with untied gains (a high master.Kp against a low
    slave.Kp: force reflection 0.06, drag 1160 N·s/m): 20 N moves the slave less than the
    10 mm to the wall, so the check rejects it (the slave does not reach the wall)."""
    spec = _data_spec("design_untied_default.toml")
    system = spec.scenarios[0].system
    g = spec.gains({"master.Kp": 13656.09731, "slave.Kp": 847.48936, "master.Kf": 0.0,
                    "slave.Kf": 0.01812})
    assert 20.0 * _free_travel_per_newton(system, g) < 0.01
    v = verify(spec, g, with_margins=False)
    assert not v.verified
    assert any("did not reach the wall 0.01 m away under 10 N or 20 N" in i for i in v.issues), v.issues


# --------------------------------------------------------------------------- issue 8: the knee


def _curve_front(f, drags, method="nlp") -> Front:
    """A front sampled from the curve ``k(b)``: the point at drag ``b`` has k_is
    ``1000 + 9000 f(u)`` N/m at drag ``50 + 100 u`` N·s/m, ``u`` in [0, 1]."""
    pts = tuple(FrontPoint({"master.Kp": float(u), "slave.Kp": float(u)},
                           {"intersystem_stiffness": 1000.0 + 9000.0 * f(u), "drag": 50.0 + 100.0 * u},
                           (), ()) for u in sorted(drags))
    pts = tuple(sorted(pts, key=lambda p: p.objectives["intersystem_stiffness"]))
    return Front(method, OBJ, pts, 1.0, (0.0, 1e3), FrontStatus.OK)


def _stand_in_method(monkeypatch, f) -> list[float]:
    """pareto_front replaced by the exact curve: at a drag limit L the stiffest design is the
    curve's point at drag L (the curve rises with the drag). Returns the levels asked for."""
    import teleop_design.synthesis.front as front_module

    asked: list[float] = []

    def exact(spec, *, method=None, points=None, progress=None, rng=None, workers=1):
        level = spec.constraints.max_drag
        asked.append(level)
        u = min(max((level - 50.0) / 100.0, 0.0), 1.0)
        return _curve_front(f, [0.0, u], method)

    monkeypatch.setattr(front_module, "pareto_front", exact)
    return asked


def _cubic(u):
    return 1.0 - (1.0 - u) ** 3


def _weak(u):
    return u + 0.01 * u * (1.0 - u) ** 2


# The knee of each curve, in closed form: the point where the tangent is parallel to the chord
# (slope 1 in normalised objectives, the ends being (0, 0) and (1, 1)).
# cubic: 3 (1 − u)² = 1, u = 1 − 1/√3; weak: 1 + 0.01 (1 − u)(1 − 3u) = 1, u = 1/3.
KNEES = [(_cubic, 1.0 - 1.0 / math.sqrt(3.0)), (_weak, 1.0 / 3.0)]


@pytest.mark.parametrize("f, u_knee", KNEES, ids=["pronounced", "nearly-straight"])
@pytest.mark.parametrize("n", [3, 5, 9, 15])
def test_the_refined_knee_does_not_depend_on_the_points(free_spec, monkeypatch, f, u_knee, n) -> None:
    """Sampled at n evenly spaced drags, the knee lands on a sample: up to half a spacing
    (1/(2(n − 1)) of the range) from the curve's knee. Refined, it is within the stated
    tolerance of it whatever n: KNEE_TOLERANCE of the drag range for the parabola's vertex,
    and as much again for the sample nearest it (the stopping rule: the vertex within the
    tolerance of the best sample) — so 2 KNEE_TOLERANCE, 2 N·s/m · 0.5 = 1 N·s/m here."""
    from teleop_design.synthesis.recommend import KNEE_TOLERANCE, refine_front

    asked = _stand_in_method(monkeypatch, f)
    front = _curve_front(f, np.linspace(0.0, 1.0, n))
    refined = refine_front(front, free_spec)
    rec = recommend(refined, free_spec)
    assert rec.status is RecommendationStatus.KNEE
    assert rec.drag == pytest.approx(50.0 + 100.0 * u_knee, abs=2 * KNEE_TOLERANCE * 100.0)
    assert len(refined.points) == n + len(asked) and refined.extra["refined"]["added"] == len(asked)
    assert len(asked) <= 10  # MAX_LEVELS (none where a sample is already close enough)


def test_knee_prominence_in_words(free_spec) -> None:
    """Prominence on hand-made fronts (normalised objectives, the chord from (0, 0) to (1, 1)
    of length √2): an L-shaped front's corner lies 1/√2 off it (0.5 of its length); a point
    0.02 above the chord's middle lies 0.02/√2 off it (0.01 of its length)."""
    corner = _front([(1000.0, 10.0), (9999.0, 10.001), (10000.0, 20.0)])
    rec = recommend(corner, free_spec)
    assert rec.knee_prominence == pytest.approx(0.5, abs=1e-3) and rec.knee == "pronounced"
    assert "prominence" in rec.message
    straight = _front([(1000.0, 10.0), (5500.0 + 9000.0 * 0.002, 15.0), (10000.0, 20.0)])
    rec = recommend(straight, free_spec)
    assert rec.knee_prominence == pytest.approx(0.001, rel=1e-6)
    assert rec.knee == "none: the front is nearly straight" and rec.status is RecommendationStatus.KNEE
    bent = _front([(1000.0, 10.0), (1500.0, 19.0), (10000.0, 20.0)])
    rec = recommend(bent, free_spec)
    assert rec.knee_prominence < -0.01 and rec.knee.startswith("none: the front bends away")
    assert recommend(_front([(1.0, 1.0), (2.0, 2.0)]), free_spec).knee_prominence is None


def test_refinement_leaves_other_fronts_alone(free_spec, monkeypatch) -> None:
    from teleop_design.synthesis.recommend import refine_front

    asked = _stand_in_method(monkeypatch, _cubic)
    for method in ("placement", "lmi"):
        front = _curve_front(_cubic, np.linspace(0.0, 1.0, 3), method)
        assert refine_front(front, free_spec) is front
    assert asked == []


def test_max_drag_is_refined_at_the_limit(free_spec, monkeypatch) -> None:
    """With max_drag the one level added is max_drag itself: the stiffest design within it."""
    from teleop_design.synthesis.recommend import refine_front

    asked = _stand_in_method(monkeypatch, _cubic)
    front = _curve_front(_cubic, np.linspace(0.0, 1.0, 3))
    rec = recommend(refine_front(front, free_spec, max_drag=80.0), free_spec, max_drag=80.0)
    assert asked == [80.0] and rec.drag == pytest.approx(80.0)
    assert rec.intersystem_stiffness == pytest.approx(1000.0 + 9000.0 * _cubic(0.3))


@pytest.mark.slow
def test_the_default_designs_knee_does_not_depend_on_the_points() -> None:
    """Issue 8: the default problem once recommended k_is 7210 N/m at 121 N·s/m with 3 or 5
    points, 12270 at 151 with 9, 13076 at 156 with 15 or more: its front is nearly straight
    (knee prominence 3e-4) and the knee fell next to whichever sample lay nearest. Refined,
    every count gives the same knee within the stated tolerance: each run within
    KNEE_TOLERANCE of the drag range of the vertex, so two runs within 2 KNEE_TOLERANCE of
    the range apart in drag; at the knee the front's tangent is parallel to the chord (slope
    1 in normalised objectives), so as much of the stiffness range in k_is."""
    from teleop_design.synthesis.api import design_spec
    from teleop_design.synthesis.front import pareto_front
    from teleop_design.synthesis.recommend import KNEE_TOLERANCE, refine_front
    spec, _ = design_spec(DEFAULT_PROBLEM)
    found = []
    for n in (3, 5, 9, 15):
        front = refine_front(pareto_front(spec, points=n), spec)
        rec = recommend(front, spec)
        assert rec.status is RecommendationStatus.KNEE
        assert rec.knee == "none: the front is nearly straight"
        k = [p.objectives["intersystem_stiffness"] for p in front.points]
        b = [p.objectives["drag"] for p in front.points]
        found.append((rec.intersystem_stiffness, rec.drag, max(k) - min(k), max(b) - min(b)))
    for k, b, k_range, b_range in found[1:]:
        assert abs(b - found[0][1]) <= 2 * KNEE_TOLERANCE * b_range
        assert abs(k - found[0][0]) <= 2 * KNEE_TOLERANCE * k_range


# --------------------------------------------------------------------------- issue 8: design()

SMALL = {
    "title": "Small design",
    "system": {"kind": "teleoperator"},
    "params": {"preset": "paper"},
    "channel": {"model": "none"},
    "design": {
        "method": "grid", "points": 4,
        "variables": {"Kp": {"low": 500.0, "high": 16000.0, "scale": "log", "tied": True}},
        "constraints": {"common_gain_margin": 1.5, "min_damping": 0.02},
    },
}
SMALL_TOML = (Path(__file__).parent / "data" / "design_small.toml").read_text(encoding="utf-8")


def test_design_takes_a_path_a_problem_a_dict_or_a_spec(tmp_path) -> None:
    """The same problem four ways: the same recommendation, and the result's summary fields
    are those of its verification (what the command's --json prints)."""
    from teleop_design.problem_file import load_problem

    path = tmp_path / "small.toml"
    path.write_text(SMALL_TOML)
    stages: list[str] = []
    by_path = design(path, with_margins=False, on_stage=stages.append)
    assert stages == ["front", "refine", "recommend", "verify"]
    assert by_path.problem is not None and by_path.problem.title == "Small design"
    assert by_path.verified and set(by_path.gains) == {"master.Kp", "slave.Kp"}
    v = by_path.verification
    assert by_path.gains == dict(v.gains)
    assert by_path.intersystem_stiffness == v.intersystem_stiffness and by_path.drag == v.drag
    # common gain margin of tied Kp: 32805 / (2 Kp) (paper 4.1), at least the 1.5 asked for
    assert PAPER_SUM_LIMIT / (2 * by_path.gains["master.Kp"]) >= 1.5 * (1 - 2e-4)
    for other in (str(path), load_problem(path), SMALL, by_path.spec):
        res = design(other, with_margins=False)
        assert res.gains == by_path.gains, type(other)
    assert design(SMALL, with_margins=False).problem.source == "<dict>"


def test_design_refuses_what_it_cannot_take(tmp_path) -> None:
    from teleop_design.errors import ProblemFileError

    for bad in (3.0, None, b"small.toml", ["design"]):
        with pytest.raises(RequestError, match="problem") as err:
            design(bad)
        assert err.value.key == "problem"
    with pytest.raises(ProblemFileError, match="Kp") as err:  # the dict is checked as the TOML
        design({**SMALL, "design": {**SMALL["design"], "variables": {"Kp": {"low": -1.0}}}})
    assert "design.variables.Kp" in str(err.value.key)
    with pytest.raises(ProblemFileError) as err:
        design({k: v for k, v in SMALL.items() if k != "design"})
    assert err.value.key == "design"
    with pytest.raises(ProblemFileError, match="title") as err:  # the key at fault named
        design({**SMALL, "title": object()})
    assert err.value.key == "title" and err.value.path == "<dict>"
    with pytest.raises(RequestError) as err:
        design(SMALL, on_stage="front")
    assert err.value.key == "on_stage"


def test_the_report_draws_what_report_data_computed(tmp_path) -> None:
    """report_data computes the loci and the hybrid response; write_design_report only draws
    and writes them (and refuses to write a recommended design's report without them)."""
    from teleop_design.synthesis.figures import report_data
    from teleop_design.synthesis.report import REPORT_NAME, write_design_report

    res = design(SMALL, with_margins=False)
    data = report_data(res, res.spec)
    assert [vl.variable for vl in data.loci] == ["Kp"] and data.hybrid is not None
    assert data.loci[0].value == res.gains["master.Kp"]
    with pytest.raises(RequestError, match="data"):
        write_design_report(res, res.spec, tmp_path, title="t", source="s")
    written = write_design_report(res, res.spec, tmp_path, title="t", source="s", data=data)
    names = {p.name for p in written}
    assert {"front.png", "locus_Kp.png", "impedance.png", "slew.png", "wall.png",
            REPORT_NAME} == names
    assert "locus_Kp.png" in (tmp_path / REPORT_NAME).read_text(encoding="utf-8")


def test_a_dict_is_read_as_its_toml() -> None:
    """A dict from tomllib of a problem with scenarios (an array of tables) and dotted keys
    gives the same DesignSpec as the text itself."""
    import tomllib

    from teleop_design.problem_file import parse_problem
    from teleop_design.synthesis.api import design_spec

    text = SMALL_TOML + '\n[[design.scenarios]]\nname = "light slave"\nparams.slave = { M6 = 0.0 }\n'
    from_text, _ = design_spec(parse_problem(text, "<dict>"))
    from_dict, prob = design_spec(tomllib.loads(text))
    assert from_dict == from_text and prob.source == "<dict>"
    assert [s.name for s in from_dict.scenarios] == ["nominal", "light slave"]


# --------------------------------------------------------------------------- the memo


def test_evaluation_memo_gives_the_same_results() -> None:
    # evaluate() remembers its last evaluations and verify() reads the first scenario's roots
    # and contact range from there: with the memo cleared before each call the results must
    # be the same, value for value (every quantity a deterministic function of spec and gains;
    # compared exactly).
    from teleop_design.synthesis import evaluate as ev_mod

    spec = _spec(Channel("delay", 0.002),
                 {"Kp": {"low": 200.0, "high": 2e4, "scale": "log"}, "Kf": {"low": 0.0, "high": 0.08}},
                 {"common_gain_margin": 1.5, "min_damping": 0.02, "Ke_max": 1e5})
    gains = spec.gains([2000.0, 0.01])
    ev_mod.clear_memo()
    cold = verify(spec, gains, simulate_s=0.3, with_margins=False)
    assert ev_mod.first_scenario_analyses(spec, gains)  # remembered now
    warm = verify(spec, gains, simulate_s=0.3, with_margins=False)  # roots, contact, evaluation reused
    assert warm.evaluation == cold.evaluation
    assert np.array_equal(warm.roots, cold.roots) and warm.contact == cold.contact
    assert warm.issues == cold.issues
    ev_mod.clear_memo()
    again = evaluate(spec, gains)
    assert again == cold.evaluation and again is not cold.evaluation
    # a different problem object with the same content is not confused with this one
    other = _spec(Channel("delay", 0.002),
                  {"Kp": {"low": 200.0, "high": 2e4, "scale": "log"}, "Kf": {"low": 0.0, "high": 0.08}},
                  {"common_gain_margin": 1.5, "min_damping": 0.02, "Ke_max": 1e5})
    assert ev_mod.first_scenario_analyses(other, gains) == {}
