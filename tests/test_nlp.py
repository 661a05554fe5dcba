"""The ``nlp`` design method: ε-constraint sweeps of IPOPT solves on tracked characteristic roots.

Independent routes: every point is re-evaluated by :func:`teleop_design.synthesis.evaluate.evaluate`
(exact crossings, exact delay margins and the collocation spectrum of the delay system; no part
of the NLP); the known optimum comes from the paper (section 4.1) and from the exact crossings
of :func:`teleop_design.analysis.margins.common_gain_margin` with the stiffness of
:func:`teleop_design.analysis.criteria.intersystem_stiffness` (LAPACK solves of the bordered
static problem), not from the NLP's own formulas.

Tolerances: IPOPT's tolerance is 1e-8 and the root constraints are backed off by 1e-6 of each
root's modulus, so a bound found by the NLP sits within about 1e-4 (relative) of the exact one;
two solves of one level agree to 1e-5 in the objectives, 1e-4 in the gains.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from teleop_design.analysis.criteria import intersystem_stiffness
from teleop_design.analysis.margins import common_gain_margin
from teleop_design.errors import RequestError
from teleop_design.models import Effector, Teleoperator
from teleop_design.problem_file import load_problem, parse_design, parse_problem
from teleop_design.synthesis.evaluate import evaluate
from teleop_design.synthesis.nlp import NlpSettings, NlpStatus, nlp_front, nlp_point
from teleop_design.synthesis.nlp.active import augment
from teleop_design.synthesis.nlp.formulation import _Formulation
from teleop_design.synthesis.pareto import nondominated
from teleop_design.synthesis.result import FrontStatus
from teleop_design.synthesis.spec import SENSE, DesignSpec

DEFAULT = Path(__file__).resolve().parents[1] / "teleop_design" / "problems" / "design_default.toml"

PAPER_EFFECTOR_LIMIT = 32805.0  # V/m, paper section 4.1: the effector's actuator/structure poles
# cross at Kp = 32805 V/m, and "the sum of the position gains of the master and slave is
# identical to the value for the effector": tied master = slave gains cross at 32805/2 V/m each.
REL_BOUND = 1e-4  # an optimum on a stability bound, against the exact bound
REL_SAME = 1e-5  # two solves of one level (objectives)
REL_GAINS = 1e-4  # two solves of one level (gains)


def _spec(path: Path = DEFAULT, text_edits: tuple[tuple[str, str], ...] = ()) -> DesignSpec:
    if text_edits:
        text = path.read_text(encoding="utf-8")
        for old, new in text_edits:
            assert old in text
            text = text.replace(old, new)
        prob = parse_problem(text)
    else:
        prob = load_problem(path)
    assert prob.design is not None
    return parse_design(prob.design, prob.system, prob.gains)


@pytest.fixture(scope="module")
def default_spec() -> DesignSpec:
    return _spec()


@pytest.fixture(scope="module")
def default_front(default_spec: DesignSpec):
    return nlp_front(default_spec, 6)


def _tied_kp_spec(low: float, high: float) -> DesignSpec:
    """No channel, tied Kp the only gain, only the common gain margin constrained."""
    table = {
        "objectives": ["intersystem_stiffness", "drag"],
        "variables": {"Kp": {"low": low, "high": high, "scale": "log", "tied": True}},
        "constraints": {"common_gain_margin": 1.5},
    }
    return parse_design(table, Teleoperator(), {})


# --------------------------------------------------------------------------- the front


def test_front_points_meet_their_constraints_when_reevaluated(default_spec, default_front):
    fr = default_front
    assert fr.status is FrontStatus.OK, fr.message
    assert fr.method == "nlp"
    assert 2 <= len(fr.points) <= 6
    for p in fr.points:
        ev = evaluate(default_spec, p.gains)
        assert ev.feasible, [c for c in ev.constraints if not c.satisfied]
        for name in default_spec.objectives:
            assert ev.objectives[name] == pytest.approx(p.objectives[name], rel=1e-12)
        # what the point reports is the independent check, with the NLP's active names added
        by_name = {c.name: c for c in ev.constraints}
        for c in p.constraints:
            assert c.satisfied
            assert c.value == pytest.approx(by_name[c.name].value, rel=1e-9)
        assert set(p.active) == {c.name for c in p.constraints if c.active}
    assert fr.evaluations > 0 and fr.seconds > 0
    assert fr.hypervolume > 0


def test_front_is_nondominated_sorted_and_a_trade_off(default_spec, default_front):
    names = default_spec.objectives
    v = np.array([[p.objectives[n] for n in names] for p in default_front.points])
    assert np.all(nondominated(v, [SENSE[n] for n in names]))
    assert np.all(np.diff(v[:, 0]) > 0)  # sorted by stiffness
    assert np.all(np.diff(v[:, 1]) > 0)  # and drag rises with it: a trade-off
    # every interior point binds something (otherwise it could be improved for free)
    for p in default_front.points:
        assert p.active


def test_eps_constraint_is_active_or_the_point_is_the_unconstrained_optimum(default_spec):
    top = nlp_point(default_spec, None)
    assert top.status is NlpStatus.OPTIMAL, top.message
    assert top.bound is None and not top.bound_active
    k_top, b_top = top.objectives["intersystem_stiffness"], top.objectives["drag"]
    # a bound above the optimum's drag does not bind: the point is the unconstrained optimum
    loose = nlp_point(default_spec, 1.1 * b_top, top)
    assert loose.verified and not loose.bound_active
    assert loose.objectives["intersystem_stiffness"] == pytest.approx(k_top, rel=REL_SAME)
    # bounds below it bind: drag on the bound, less stiffness
    prev = top
    for eps in (0.95 * b_top, 0.85 * b_top):
        pt = nlp_point(default_spec, eps, prev)
        assert pt.verified, pt.message
        assert pt.bound == eps and pt.bound_active
        assert pt.objectives["drag"] == pytest.approx(eps, rel=1e-6)
        assert pt.objectives["intersystem_stiffness"] < k_top
        prev = pt


def test_warm_started_levels_equal_cold_starts(default_spec):
    top = nlp_point(default_spec, None)
    b_top = top.objectives["drag"]
    prev = top
    for eps in (0.9 * b_top, 0.75 * b_top):
        warm = nlp_point(default_spec, eps, prev)
        cold = nlp_point(default_spec, eps)  # from the base gains, roots found afresh
        assert warm.verified and cold.verified
        for n in default_spec.objectives:
            assert warm.objectives[n] == pytest.approx(cold.objectives[n], rel=REL_SAME)
        for n, x in warm.values.items():
            assert x == pytest.approx(cold.values[n], rel=REL_GAINS, abs=1e-7)
        prev = warm


def test_a_warm_level_of_the_front_equals_a_multistart_sweep_within_the_drag(default_spec):
    """The knee's refinement adds a level as one more ε-level of the front's own sweep, warm
    from the front's points either side (nlp_level); the reference is a sweep of its own:
    the stiffer end of a two-point multistart front of the problem with max_drag = L. The
    same design to REL_SAME (two solves of one level; max_drag's back-off of 1e-7 is far
    inside it)."""
    from teleop_design.synthesis.front import pareto_front
    from teleop_design.synthesis.nlp import nlp_level

    front = nlp_front(default_spec, 4)
    drags = sorted(p.objectives["drag"] for p in front.points)
    level = 0.5 * (drags[1] + drags[2])
    got = nlp_level(default_spec, level, front.points)
    assert got is not None
    warm, count = got
    assert warm.status is FrontStatus.OK and len(warm.points) == 1 and count > 0
    c = replace(default_spec.constraints, max_drag=level)
    ref = pareto_front(replace(default_spec, constraints=c), method="nlp", points=2)
    best = max(ref.points, key=lambda p: p.objectives["intersystem_stiffness"])
    for n in default_spec.objectives:
        assert warm.points[0].objectives[n] == pytest.approx(best.objectives[n], rel=REL_SAME)
    # within the level to IPOPT's constraint tolerance (1e-9 on the scaled bound, the exact
    # drag against the NLP's own formula adding rounding): 1e-8 relative
    assert warm.points[0].objectives["drag"] <= level * (1 + 1e-8)
    # a front none of whose points the sweep computed has nothing to start from
    assert nlp_level(default_spec, level, ref.points) is None


def test_no_feasible_neighbour_dominates_a_front_point(default_spec, default_front):
    """Local optimality, checked by evaluate alone: around an interior front point, no
    design a little way off in the variables is feasible and better in both objectives."""
    p = default_front.points[len(default_front.points) // 2]
    names = default_spec.objectives
    kp, kf = p.gains["master.Kp"], p.gains["master.Kf"]
    for ang in np.linspace(0, 2 * np.pi, 6, endpoint=False):
        cand = default_spec.gains([kp * math.exp(0.02 * math.cos(ang)),
                                   max(kf + 0.002 * math.sin(ang), 0.0)])
        ev = evaluate(default_spec, cand)
        better = (ev.objectives[names[0]] > p.objectives[names[0]] * (1 + 1e-6)
                  and ev.objectives[names[1]] < p.objectives[names[1]] * (1 - 1e-6))
        assert not (ev.feasible and better), cand


# --------------------------------------------------------------------------- known answers


def test_optimum_on_the_common_gain_margin_matches_the_exact_limit():
    """Delay-free paper teleoperator, tied Kp the only gain, common gain margin >= 1.5.

    The tied path is stable from 0 to its first crossing Kp_lim (paper section 4.1: the
    position gains add, so 2 Kp_lim = 32805 V/m), and the margin 1.5 asks that 1.5 Kp stay
    below it: the feasible set is Kp <= Kp_lim / 1.5. The stiffness k_is grows with Kp
    (checked below on the box), so the maximum is at Kp* = Kp_lim / 1.5.
    """
    sysm = Teleoperator()
    lim = 1e4 * common_gain_margin(sysm, {"master.Kp": 1e4, "slave.Kp": 1e4}).upper_ratio
    assert abs(2 * lim - PAPER_EFFECTOR_LIMIT) < 1.0  # the paper prints it to the volt
    kp_star = lim / 1.5
    ks = [intersystem_stiffness(sysm, {"master.Kp": k, "slave.Kp": k})
          for k in np.geomspace(1e3, 3e4, 25)]
    assert np.all(np.diff(ks) > 0)
    pt = nlp_point(_tied_kp_spec(1e3, 3e4), None)
    assert pt.status is NlpStatus.OPTIMAL, pt.message
    assert pt.values["Kp"] == pytest.approx(kp_star, rel=REL_BOUND)
    k_star = intersystem_stiffness(sysm, {"master.Kp": kp_star, "slave.Kp": kp_star})
    assert pt.objectives["intersystem_stiffness"] == pytest.approx(k_star, rel=REL_BOUND)
    assert pt.values["Kp"] <= kp_star  # on the safe side of the bound
    assert "common_gain_margin" in pt.active


def test_infeasible_problem_is_reported_naming_the_constraint():
    # Kp >= 15000 V/m but Kp_lim / 1.5 = 10935 V/m: the margin cannot be met; the best
    # design, Kp = 15000 V/m, has margin Kp_lim / 15000 = 1.0935.
    fr = nlp_front(_tied_kp_spec(1.5e4, 2e4), 3)
    assert fr.status is FrontStatus.INFEASIBLE
    assert fr.points == () and fr.hypervolume == 0.0
    assert "common_gain_margin" in fr.message
    assert fr.extra["binding"] == "common_gain_margin"
    assert "1.09" in fr.message  # the closest design's margin (16402.8 / 15000)


def test_infeasible_damping_under_delay_is_reported():
    # min_damping 0.05 under 2 ms delay: the least damped complex roots of the box stay below
    # 0.041 (collocation spectrum on a 16 x 17 grid of the box, Kp = 200 V/m, Kf = 0 best).
    spec = _spec(text_edits=(("min_damping = 0.02", "min_damping = 0.05"),))
    fr = nlp_front(spec, 3, settings=NlpSettings(starts=2))
    assert fr.status is FrontStatus.INFEASIBLE
    assert fr.extra["binding"] == "min_damping"
    assert "min_damping" in fr.message


# --------------------------------------------------------------------------- the active set


def test_verification_adds_untracked_roots_until_the_point_holds(default_spec):
    """Tracking only the rightmost root of each case and only the longest delay, the first
    solve misses the constraints of other roots; the check finds them, they are tracked, and
    the level is solved again to the same optimum as with the full tracked set."""
    ref = nlp_point(default_spec, None)
    pt = nlp_point(default_spec, None, settings=NlpSettings(track=1, delay_fractions=(1.0,)))
    assert pt.status is NlpStatus.OPTIMAL, pt.message
    assert pt.solves > 1
    assert evaluate(default_spec, pt.gains).feasible
    for n in default_spec.objectives:
        assert pt.objectives[n] == pytest.approx(ref.objectives[n], rel=REL_SAME)


def test_scenarios_and_smooth_limits_hold_on_every_point():
    spec = _spec(text_edits=(
        ("Ke_max = 1.0e5", "Ke_max = 1.0e5\nmax_drag = 150.0"),
        ("Ke_max = 1.0e5\nmax_drag = 150.0",
         "Ke_max = 1.0e5\nmax_drag = 150.0\n\n[[design.scenarios]]\nname = \"payload 1 kg\"\n"
         "params.slave = { M6 = 1.0 }"),
    ))
    assert [s.name for s in spec.scenarios] == ["nominal", "payload 1 kg"]
    fr = nlp_front(spec, 3)
    assert fr.status is FrontStatus.OK, fr.message
    for p in fr.points:
        ev = evaluate(spec, p.gains)
        assert ev.feasible
        assert p.objectives["drag"] <= 150.0
    top = max(fr.points, key=lambda p: p.objectives["intersystem_stiffness"])
    assert top.objectives["drag"] == pytest.approx(150.0, rel=1e-6)
    assert "max_drag" in top.active


# --------------------------------------------------------------------------- errors


def test_requests_the_nlp_cannot_take():
    table = {
        "objectives": ["intersystem_stiffness", "force_bandwidth"],
        "variables": {"Kp": {"low": 1e3, "high": 3e4, "scale": "log", "tied": True}},
    }
    spec = parse_design(table, Teleoperator(), {})
    with pytest.raises(RequestError, match="force_bandwidth"):
        nlp_front(spec, 3)
    good = _tied_kp_spec(1e3, 3e4)
    with pytest.raises(RequestError, match="points"):
        nlp_front(good, 1)
    with pytest.raises(RequestError, match="1 values"):
        nlp_point(good, None, [1e3, 2e3])
    with pytest.raises(RequestError, match="optimize"):
        nlp_point(good, None, optimize=2)  # type: ignore[arg-type]


def test_a_single_objective_optimum_that_is_not_unique_becomes_the_nondominated_one():
    """Effector (order 5): the static stiffness F_ext/x5 does not depend on Kd (at s = 0 the
    velocity feedback carries nothing), so the stiffest designs are a whole segment of Kd at
    Kp = 3e4 V/m; of those, the largest Kd has the least apparent mass (checked below by
    evaluate). The front's stiff end must be that one, not any point of the segment."""
    table = {
        "objectives": ["intersystem_stiffness", "mass"],
        "variables": {"Kp": {"low": 1e3, "high": 3e4, "scale": "log"},
                      "Kd": {"low": 0.0, "high": 50.0}},
        "constraints": {"common_gain_margin": 1.5, "min_damping": 0.05, "Ke_max": 1e5},
    }
    spec = parse_design(table, Effector(), {"Kp": 5e3})
    ends = [evaluate(spec, {"Kp": 3e4, "Kd": kd}) for kd in (40.0, 45.0, 50.0)]
    assert all(e.feasible for e in ends)
    k = [e.objectives["intersystem_stiffness"] for e in ends]
    m = [e.objectives["mass"] for e in ends]
    assert max(k) - min(k) <= 1e-9 * k[0] and m[0] > m[1] > m[2]
    fr = nlp_front(spec, 4)
    assert fr.status is FrontStatus.OK, fr.message
    top = fr.points[-1]
    assert top.gains["Kp"] == pytest.approx(3e4, rel=1e-6)
    assert top.gains["Kd"] == pytest.approx(50.0, rel=1e-5)
    v = np.array([[p.objectives[n] for n in spec.objectives] for p in fr.points])
    assert len(fr.points) == 4 and np.all(nondominated(v, ["max", "min"]))
    for p in fr.points:
        assert evaluate(spec, p.gains).feasible


def test_checks_in_worker_processes_give_the_same_front(default_spec, default_front):
    seen: list[float] = []
    fr = nlp_front(default_spec, 6, workers=2, progress=seen.append)
    assert fr.status is FrontStatus.OK
    assert seen and seen[-1] == 1.0 and all(0 <= x <= 1 for x in seen)
    assert all(b >= a for a, b in zip(seen, seen[1:]))
    assert len(fr.points) == len(default_front.points)
    for p, q in zip(fr.points, default_front.points):
        assert p.gains == q.gains
        assert p.objectives == q.objectives
    with pytest.raises(RequestError, match="workers"):
        nlp_front(default_spec, 3, workers=0)


# --------------------------------------------------------------------------- issue 7, deliverable 4

DATA = Path(__file__).resolve().parent / "data"
DOMINATED = 0.01  # an nlp point may trail an independently verified design by 1 % at most:
# IPOPT's tolerance and the 1e-6 back-off of the root constraints move a bound by about
# 1e-4 (module docstring), so 1 % is only exceeded by a point on another, worse local front.


def _file_spec(name: str) -> DesignSpec:
    prob = load_problem(DATA / name)
    assert prob.design is not None
    return parse_design(prob.design, prob.system, prob.gains)


def _not_dominated(spec: DesignSpec, front, refs: list[tuple[float, float]]) -> None:
    """No reference is at least as good as a front point in both objectives and better by
    more than :data:`DOMINATED` (relative) in one."""
    from teleop_design.synthesis.pareto import to_minimization

    senses = [SENSE[o] for o in spec.objectives]
    r = to_minimization(np.array(refs, float), senses)
    for p in front.points:
        v = to_minimization(np.array([[p.objectives[o] for o in spec.objectives]]), senses)[0]
        slack = DOMINATED * np.abs(v)
        bad = r[np.all(r <= v, axis=1) & np.any(r < v - slack, axis=1)]
        assert not bad.size, (dict(p.gains), v, bad)


def test_a_case_added_by_another_levels_check_is_seeded_before_tracking():
    """The levels are solved before any is checked; a check may add a loop case (a gain
    scale inside the failing interval), so a later level's state has no root list for it.
    Tracking what that level's check finds must seed the case, not index past the list (the
    IndexError of the light-master problem)."""
    from teleop_design.synthesis.result import ConstraintValue, Evaluation

    spec = _file_spec("design_light_master_kd.toml")
    form = _Formulation(spec)
    state = form.initial_state(np.full(len(spec.variables), 0.5))
    phi = form.phi(state.t)
    system = spec.scenarios[0].system
    form._add_case("common_gain_margin", "nominal", 1.25, system, 1.25, phi)
    assert len(state.roots) == len(form.cases) - 1
    cv = ConstraintValue("common_gain_margin", 1.2, 1.5, ">=", False, False, "1")
    ev = Evaluation(form.gains(state.t), {}, (cv,), False)
    augment(form, state, ev)
    assert len(state.roots) == len(form.cases)


@pytest.mark.slow
def test_light_stiff_master_with_kd_designed_is_not_beaten_by_the_grid():
    """A 1 kg master, K4 = 1e6 N/m on both sides, 2 ms each way, Kd a third tied variable in
    [0, 20] V·s/m: the nlp front (which once raised IndexError) against the grid method's
    front at its default resolution (24 × 6 × 6, every point verified by evaluate)."""
    from teleop_design.synthesis.grid import grid_front

    spec = _file_spec("design_light_master_kd.toml")
    fr = nlp_front(spec, 9)
    assert fr.status is FrontStatus.OK, fr.message
    assert len(fr.points) >= 5
    grid = grid_front(spec, 25)
    assert grid.status is FrontStatus.OK
    refs = [(q.objectives["intersystem_stiffness"], q.objectives["drag"]) for q in grid.points]
    _not_dominated(spec, fr, refs)


UNTIED_REFERENCES = [
    # (gains, where they come from): designs of the 1 ms untied problem on the better of its
    # two local fronts (master.Kf > 0, slave.Kf = 0), found by random IPOPT starts at
    # eps = 308.5 and 188.3 N·s/m (12 and 8 starts). They are reference designs only: the
    # test re-checks each with evaluate (feasibility and objectives), not with the NLP.
    {"master.Kp": 6407.267028425273, "slave.Kp": 1619.3461692345263,
     "master.Kf": 0.007390211303309381, "slave.Kf": 0.0},
    {"master.Kp": 4440.776363525193, "slave.Kp": 2195.382593096596,
     "master.Kf": 0.015190683457088362, "slave.Kf": 0.0},
]


@pytest.mark.slow
def test_untied_front_finds_the_better_local_front():
    """Master and slave Kp and Kf untied, 1 ms each way, delay_max 1.5 ms: half the front
    used to lie on the worse local front (slave.Kf > 0), dominated by up to 28 % in both
    objectives. Against the grid front (16 × 4 × 4 × 4) and the reference designs (each
    verified here by evaluate): no nlp point is dominated by more than 1 %, and the
    references add under 1 % to the front's hypervolume (shared reference of both)."""
    from teleop_design.synthesis.base import hypervolume_of
    from teleop_design.synthesis.grid import grid_front
    from teleop_design.synthesis.result import FrontPoint

    spec = _file_spec("design_untied_1ms.toml")
    fr = nlp_front(spec, 25)
    assert fr.status is FrontStatus.OK, fr.message
    refs = []
    ref_points = []
    for v in UNTIED_REFERENCES:
        ev = evaluate(spec, v)
        assert ev.feasible, ev.violated
        refs.append((ev.objectives["intersystem_stiffness"], ev.objectives["drag"]))
        ref_points.append(FrontPoint(dict(v), dict(ev.objectives), ev.constraints, ()))
    grid = grid_front(spec, 25)
    refs += [(q.objectives["intersystem_stiffness"], q.objectives["drag"]) for q in grid.points]
    _not_dominated(spec, fr, refs)
    from teleop_design.synthesis.base import reference_point

    union = replace(fr, points=fr.points + tuple(ref_points) + grid.points)
    ref = reference_point(spec, union)
    hv_nlp = hypervolume_of(fr.points, spec, ref)
    hv_all = hypervolume_of(union.points, spec, ref)
    assert hv_nlp >= (1 - DOMINATED) * hv_all, hv_nlp / hv_all


@pytest.mark.slow
def test_an_order_2_slave_under_an_exact_delay_is_designed():
    """The design once refused this valid problem ("the solver produced no point to check"):
    the exact crossings of the common gain scale and of Ke do not apply to a loop whose
    algebraic part moves with them, so evaluate samples them; every point is feasible."""
    spec = _file_spec("design_order2_delay.toml")
    fr = nlp_front(spec, 3)
    assert fr.status is FrontStatus.OK, fr.message
    for p in fr.points:
        assert evaluate(spec, p.gains).feasible


@pytest.mark.parametrize("kw", [{"rounds": 0}, {"starts": 1.5}, {"track": True},
                                {"delay_fractions": (0.0,)}, {"probe_levels": (1.5,)},
                                {"relevant": float("nan")}, {"improve_rel": -1e-6}])
def test_bad_settings_are_refused_naming_the_field(kw):
    (name,) = kw
    with pytest.raises(RequestError, match=f"NlpSettings.{name}") as err:
        NlpSettings(**kw)
    assert err.value.key == name


def test_settings_of_another_type_are_refused(default_spec):
    with pytest.raises(RequestError, match="NlpSettings") as err:
        nlp_front(default_spec, 3, settings={"starts": 2})  # type: ignore[arg-type]
    assert err.value.key == "settings"


# --------------------------------------------------------------------------- the root memo


def test_remembered_starting_roots_are_bitwise_those_of_a_fresh_computation(default_spec):
    """The starting roots are remembered by the loop's matrices (formulation._cached_roots):
    a second formulation of the same spec (the knee's refinement) finds them without a new
    root computation, and they are bitwise those of characteristic_roots called afresh on the
    same loop (the reference: the delay package's own call, no memo)."""
    from teleop_design.analysis.delay import characteristic_roots
    from teleop_design.synthesis.nlp import formulation as fm

    t = np.full(len(default_spec.variables), 0.5)
    fm.clear_root_cache()
    cold = _Formulation(default_spec).initial_state(t)
    size = len(fm._ROOT_CACHE)
    assert size > 0
    warm = _Formulation(default_spec).initial_state(t)
    assert len(fm._ROOT_CACHE) == size  # nothing computed again
    for a, b in zip(cold.roots, warm.roots, strict=True):
        assert [r.s for r in a] == [r.s for r in b]
        for ra, rb in zip(a, b):
            assert np.array_equal(ra.v, rb.v)
    form = _Formulation(default_spec)
    phi = form.phi(t)
    case = form.cases[0]
    got = form.exact_roots(case, phi, form.settings.track, form.settings.seed_nodes)
    got[...] = 0.0  # a caller changing its copy does not change the memo
    again = form.exact_roots(case, phi, form.settings.track, form.settings.seed_nodes)
    r = case.loop.realize({k: case.gain_scale * v for k, v in default_spec.gains(list(phi)).items()})
    fresh = characteristic_roots(r.A, r.delayed, count=form.settings.track,
                                 max_nodes=form.settings.seed_nodes).roots
    assert np.array_equal(again, fresh[fresh.imag >= 0])


def test_a_front_is_the_same_with_the_root_memo_cleared(default_spec):
    """A front computed after clearing the memo equals one computed with it full of the
    same loops' roots: gains, objectives and the evaluation count (a remembered root still
    counts, so the count does not depend on what ran before)."""
    from teleop_design.synthesis.nlp import formulation as fm

    fm.clear_root_cache()
    cold = nlp_front(default_spec, 3, rng=np.random.default_rng(3))
    warm = nlp_front(default_spec, 3, rng=np.random.default_rng(3))
    assert cold.status is FrontStatus.OK
    assert [p.gains for p in cold.points] == [p.gains for p in warm.points]
    assert [p.objectives for p in cold.points] == [p.objectives for p in warm.points]
    assert cold.evaluations == warm.evaluations
