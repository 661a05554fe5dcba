"""Pareto fronts: hypervolume and reference point, spreading, the binding constraint, the
method dispatch, the sweep methods, and the agreement of the grid and nlp fronts.

The method tests use the paper's teleoperator without a channel delay (the default problem's
variables and its stability constraints, minus the delay range), whose exact analyses are
eigenvalue problems: each front takes seconds.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from teleop_design.analysis.criteria import free_space_impedance, intersystem_stiffness
from teleop_design.errors import RequestError
from teleop_design.models.channel import Channel
from teleop_design.problem_file import load_problem, parse_design
from teleop_design.synthesis.base import (
    account,
    assemble_front,
    binding_constraint,
    fates,
    hypervolume_of,
    reference_point,
    spread,
    violations,
)
from teleop_design.synthesis.evaluate import evaluate
from teleop_design.synthesis.front import pareto_front
from teleop_design.synthesis.grid import grid_front
from teleop_design.synthesis.pareto import dominated_by, hypervolume, nondominated
from teleop_design.synthesis.result import (
    ConstraintValue,
    Evaluation,
    Front,
    FrontPoint,
    FrontStatus,
)
from teleop_design.synthesis.sample import grid_axes
from teleop_design.synthesis.spec import SENSE

DEFAULT = Path(__file__).resolve().parents[1] / "teleop_design" / "problems" / "design_default.toml"


@pytest.fixture(scope="module")
def problem():
    return load_problem(DEFAULT)


@pytest.fixture(scope="module")
def spec(problem):
    return parse_design(problem.design, problem.system, problem.gains)


@pytest.fixture(scope="module")
def free(problem):
    """The default problem's variables and stability constraints without the channel delay."""
    system = replace(problem.system, to_slave=Channel(), to_master=Channel())
    table = dict(problem.design)
    table["constraints"] = {"common_gain_margin": 1.5, "min_damping": 0.02, "Ke_max": 1e5}
    return parse_design(table, system, problem.gains)


def _point(k: float, b: float) -> FrontPoint:
    return FrontPoint({}, {"intersystem_stiffness": k, "drag": b}, (), ())


def _front(spec, pts) -> Front:
    return Front("test", tuple(spec.objectives), tuple(pts), 0.0, (0.0, 0.0), FrontStatus.OK)


# --------------------------------------------------------------------------- area, reference


def test_hypervolume_of_a_staircase_by_hand(spec):
    # (k N/m, b N·s/m) = (1000, .25), (2000, .5), (3000, 1) against (0, 2): sorted by drag the
    # rectangles add 1000·(2 − .25) + (2000 − 1000)·(2 − .5) + (3000 − 2000)·(2 − 1)
    # = 1750 + 1500 + 1000 = 4250 N/m · N·s/m.
    pts = [_point(3000, 1.0), _point(1000, 0.25), _point(2000, 0.5)]
    assert hypervolume_of(pts, spec, (0.0, 2.0)) == pytest.approx(4250.0, rel=1e-15)
    # a dominated point, and points no better than the reference, add nothing
    more = pts + [_point(1500, 0.6), _point(-5.0, 0.1), _point(4000, 2.5)]
    assert hypervolume_of(more, spec, (0.0, 2.0)) == pytest.approx(4250.0, rel=1e-15)
    # the same area with the objectives the other way round
    swapped = replace(spec, objectives=("drag", "intersystem_stiffness"))
    assert hypervolume_of(pts, swapped, (2.0, 0.0)) == pytest.approx(4250.0, rel=1e-15)
    assert hypervolume_of([], spec, (0.0, 2.0)) == 0.0
    # pareto.hypervolume, which it wraps, on the raw values
    v = np.array([[3000, 1.0], [1000, 0.25], [2000, 0.5]])
    assert hypervolume(v, ["max", "min"], np.array([0.0, 2.0])) == pytest.approx(4250.0)


def test_shared_reference_is_the_union_worst_pushed_out(spec):
    # union: stiffness 1000..3000 (range 2000), drag 0.25..1.5 (range 1.25); the worst values
    # (1000 and 1.5) moved away by 10 % of the range: 1000 − 200 = 800, 1.5 + 0.125 = 1.625
    a = _front(spec, [_point(3000, 1.0), _point(1000, 0.25)])
    b = _front(spec, [_point(2500, 1.5)])
    assert reference_point(spec, a, b) == pytest.approx((800.0, 1.625), rel=1e-15)
    assert reference_point(spec, a, b) == reference_point(spec, b, a)
    empty = _front(spec, [])
    assert reference_point(spec, empty) == reference_point(spec)


def test_problem_reference_from_the_variable_box(spec):
    """Stiffness 0 and 1.1 times the largest drag over the 9 × 9 box sample; the drag
    recomputed here one design at a time by the criteria (not the batch)."""
    kp, kf = grid_axes(spec, 9)
    drags = [free_space_impedance(spec.scenarios[0].system, spec.gains([a, b])).drag
             for a in kp for b in kf]
    k_ref, b_ref = reference_point(spec)
    assert k_ref == 0.0
    assert b_ref == pytest.approx(1.1 * max(drags), rel=1e-9)
    capped = replace(spec, constraints=replace(spec.constraints, max_drag=150.0))
    assert reference_point(capped) == (0.0, 150.0)


def test_spread_takes_both_ends_and_spaces_the_rest(spec):
    rng = np.random.default_rng(3)
    v = rng.uniform(10.0, 20.0, 200)
    idx = spread(v, 11)
    assert idx.size == 11 and np.unique(idx).size == 11
    assert v[idx].min() == v.min() and v[idx].max() == v.max()
    # each of the 11 evenly spaced targets has a pick within half a target spacing
    targets = np.linspace(v.min(), v.max(), 11)
    assert np.max(np.min(np.abs(v[idx][None, :] - targets[:, None]), axis=1)) < 0.5
    assert list(spread(v[:5], 11)) == [0, 1, 2, 3, 4]


# --------------------------------------------------------------------------- binding constraint


def _ev(*cvs: tuple[str, float, float, str]) -> Evaluation:
    out = []
    for name, value, limit, sense in cvs:
        ok = value >= limit if sense == ">=" else value <= limit
        out.append(ConstraintValue(name, value, limit, sense, ok, False, "1"))
    return Evaluation({}, {"intersystem_stiffness": 1.0, "drag": 1.0}, tuple(out), False)


def test_binding_constraint_is_the_one_violated_most():
    evs = [
        _ev(("common_gain_margin", 1.2, 1.5, ">="), ("min_damping", 0.03, 0.02, ">=")),
        _ev(("common_gain_margin", 1.4, 1.5, ">="), ("min_damping", 0.01, 0.02, ">=")),
        _ev(("common_gain_margin", 1.1, 1.5, ">="), ("min_damping", 0.05, 0.02, ">=")),
    ]
    name, msg = binding_constraint(evs)
    assert name == "common_gain_margin"
    assert "common_gain_margin >= 1.5" in msg and "3 of the 3" in msg and "1.4" in msg


def test_a_tie_goes_to_the_constraint_missed_by_the_least():
    # both violated twice; min_damping's closest miss is 0.019 against 0.02 (5 % short),
    # common_gain_margin's 1.2 against 1.5 (20 % short)
    evs = [
        _ev(("common_gain_margin", 1.2, 1.5, ">="), ("min_damping", 0.01, 0.02, ">=")),
        _ev(("common_gain_margin", 1.0, 1.5, ">="), ("min_damping", 0.019, 0.02, ">=")),
    ]
    assert binding_constraint(evs)[0] == "min_damping"


def _design(k: float, b: float, *violated: str) -> Evaluation:
    cons = tuple(ConstraintValue(n, 0.0, 1.0, ">=", False, False, "1") for n in violated)
    return Evaluation({}, {"intersystem_stiffness": k, "drag": b}, cons, not violated)


def test_fates_and_account_by_hand(spec):
    """Designs (k N/m, b N·s/m), stiffness maximised and drag minimised: (3000, 1) and
    (1000, 0.25) and (2000, 0.5) are non-dominated; (3000, 1) again is a duplicate;
    (2000, 1.5) is dominated by (3000, 1); two violate constraints. With points = 2 the
    spread keeps both ends of the drag range, (1000, .25) and (3000, 1), and leaves (2000, .5)."""
    evs = [_design(3000, 1.0), _design(2000, 1.5), _design(3000, 1.0),
           _design(500, 0.1, "min_damping", "stable"), _design(1000, 0.25), _design(2000, 0.5),
           _design(4000, 0.1, "min_damping")]
    got = fates(spec, evs, points=2)
    assert got == ("front", "dominated", "duplicate", "infeasible", "front", "not picked",
                   "infeasible")
    assert fates(spec, evs)[5] == "front"
    viol = violations(evs)
    assert viol == {"min_damping": 2, "stable": 1}
    text = account((*got, "not evaluated"), viol, 2)
    assert text == ("of the 7 designs 2 infeasible (min_damping violated at 2, stable violated "
                    "at 1), 1 dominated, 1 duplicate, 1 not picked by the spread: 2 on the "
                    "front (1 more could not be evaluated)")
    # assemble_front picks the same points
    f = assemble_front(spec, "test", evs, points=2)
    assert [(p.objectives["intersystem_stiffness"], p.objectives["drag"]) for p in f.points] \
        == [(1000, 0.25), (3000, 1.0)]


# --------------------------------------------------------------------------- dispatch, methods


def test_dispatch_rejects_unknown_methods_and_bad_counts(free):
    with pytest.raises(RequestError, match="method must be one of"):
        pareto_front(free, method="simplex")
    with pytest.raises(RequestError, match="points"):
        pareto_front(free, method="grid", points=0)


def _check_front(front, spec, method):
    assert front.method == method
    assert front.status is FrontStatus.OK, front.message
    senses = [SENSE[o] for o in spec.objectives]
    fp = np.array([[p.objectives[o] for o in spec.objectives] for p in front.points])
    assert np.all(nondominated(fp, senses))
    for p in front.points:
        ev = evaluate(spec, p.gains)
        assert ev.feasible, (method, p.gains, ev.violated)
        assert ev.objectives["drag"] == pytest.approx(p.objectives["drag"], rel=1e-12)
    assert front.hypervolume == pytest.approx(
        hypervolume_of(front.points, spec, reference_point(spec)), rel=1e-12)
    assert front.reference == reference_point(spec)


def test_grid_by_dispatch_with_the_default_resolution(free):
    seen = []
    f = pareto_front(free, method="grid", points=6, progress=seen.append)
    _check_front(f, free, "grid")
    assert len(f.points) == 6
    assert f.extra["resolution"] == (64, 16)
    assert seen and seen[-1] == 1.0 and all(a <= b for a, b in zip(seen, seen[1:]))


def _recount(front, spec) -> tuple[int, dict[str, int], dict[str, int]]:
    """What became of a sweep's designs, recounted here from ``extra["designs"]`` alone:
    each evaluated again by :func:`evaluate`, dominance by pairwise comparison
    (:func:`dominated_by`), not by the method's own accounting. Returns the number of
    designs, the counts of infeasible / dominated / duplicate / on-front ones, and how many
    infeasible designs violate each constraint; checks that the front's points are exactly
    the feasible designs no other dominates, once each."""
    designs = [g for g in front.extra["designs"] if g is not None]
    evs = [evaluate(spec, g) for g in designs]
    senses = [SENSE[o] for o in spec.objectives]
    feas = [np.array([e.objectives[o] for o in spec.objectives]) for e in evs if e.feasible]
    undominated = [a for a in feas if not any(dominated_by(a, b, senses) for b in feas)]
    unique = {tuple(a) for a in undominated}
    assert sorted(unique) == sorted(tuple(p.objectives[o] for o in spec.objectives)
                                    for p in front.points)
    viol: dict[str, int] = {}
    for e in evs:
        for name in {c.name for c in e.violated}:
            viol[name] = viol.get(name, 0) + 1
    counts = {"infeasible": len(evs) - len(feas), "dominated": len(feas) - len(undominated),
              "duplicate": len(undominated) - len(unique), "front": len(unique)}
    return len(designs), counts, viol


def _check_account(front, spec) -> None:
    """The message's counts are the independent recount's."""
    n, counts, viol = _recount(front, spec)
    assert len(front.points) == counts["front"]
    dup = counts["duplicate"]
    assert (f"of the {n} designs {counts['infeasible']} infeasible" in front.message), front.message
    assert f"{counts['dominated']} dominated, {dup} duplicate{'' if dup == 1 else 's'}: " \
           f"{counts['front']} on the front" in front.message, front.message
    for name, k in viol.items():
        assert f"{name} violated at {k}" in front.message, front.message


@pytest.fixture(scope="module")
def placement4(free):
    return pareto_front(free, method="placement", points=4)


@pytest.fixture(scope="module")
def lmi3(free):
    return pareto_front(free, method="lmi", points=3)


def test_placement_front_points_are_verified(free, placement4):
    f = placement4
    _check_front(f, free, "placement")
    assert f.extra["zeta"] == pytest.approx(0.1)  # max(0.1, 1.02 × 0.02)
    assert len(f.extra["omega_n"]) == 4


def test_placement_front_says_why_it_has_fewer_points_than_asked(free, placement4):
    """Four targets give one front point here: the message accounts for every target
    (placed exactly or by least squares, then infeasible, dominated, duplicate or on the
    front), and its counts are recounted independently."""
    f = placement4
    assert len(f.points) < 4
    placed = [r for r in f.extra["residual"] if np.isfinite(r)]
    exact = sum(r <= 1e-6 for r in placed)  # place_poles' default tolerance
    assert f"4 targets, ωn from {f.extra['omega_n'][0]:.4g} to " in f.message
    assert f"; {len(placed)} placed ({exact} exactly" in f.message
    assert len(placed) == sum(g is not None for g in f.extra["designs"])
    _check_account(f, free)


def test_lmi_front_points_are_verified(free, lmi3):
    f = lmi3
    _check_front(f, free, "lmi")
    assert f.extra["alpha"][0] == 0.0 and len(f.extra["alpha"]) == 3


def test_lmi_front_says_why_it_has_fewer_points_than_asked(free, lmi3):
    """Three decay rates: the message accounts for every design (infeasible, dominated,
    duplicate, on the front; recounted independently) and says how many distinct gain sets
    the front holds: wherever α does not bind, the design is the same H∞-optimal one. The
    distinct count is made here by clustering the front's variables at 1 % (relative)."""
    f = lmi3
    _check_account(f, free)
    assert "wherever α does not bind, the design is the same H∞-optimal one" in f.message
    values = sorted(tuple(p.gains[v.targets[0]] for v in free.variables) for p in f.points)
    groups: list[tuple[float, ...]] = []
    for x in values:
        if not any(all(abs(a - b) <= 0.01 * max(abs(a), abs(b)) + 1e-6 * (v.high - v.low)
                       for a, b, v in zip(x, g, free.variables)) for g in groups):
            groups.append(x)
    k = len(groups)
    assert f"which hold {k} gain set{'' if k == 1 else 's'} distinct by more than 1 %" in f.message
    # no α is lost silently: each gave a design or is counted as giving none
    found = sum(g is not None for g in f.extra["designs"])
    assert found == 3 or f"{3 - found} of the 3 values of α gave no design" in f.message


def test_a_sweep_without_a_feasible_design_fails_naming_the_binding_constraint(free):
    bad = replace(free, constraints=replace(free.constraints, common_gain_margin=50.0))
    f = pareto_front(bad, method="placement", points=2)
    # a sweep proposes a few designs: none feasible does not prove the problem infeasible
    assert f.status is FrontStatus.FAILED
    assert f.extra["binding"] == "common_gain_margin"
    assert "common_gain_margin >= 50" in f.message


def test_grid_and_nlp_fronts_agree(free):
    """nlp against the grid on the delay-free problem.

    - No nlp point is beaten by the grid: its stiffness is not below that of the best grid
      front point with the same or lower drag by more than 1 %, and its hypervolume not
      below the grid's by more than 1 %.
    - The grid is not far behind: its hypervolume (against the shared reference of both
      fronts) is below nlp's by at most ``δ``, the relative gain in stiffness from one grid
      step in every variable at once, the largest over the grid's front points (recomputed
      here by the criteria). nlp's points sit on the constraint boundary, the grid's up to
      one cell inside it, so their stiffness at equal drag differs by up to ``δ``.
    """
    res = (45, 45)
    grid = grid_front(free, 25, resolution=res)
    nlp = pareto_front(free, method="nlp", points=25)
    assert grid.status is FrontStatus.OK and nlp.status is FrontStatus.OK, nlp.message
    senses = [SENSE[o] for o in free.objectives]
    g = np.array([[p.objectives[o] for o in free.objectives] for p in grid.points])
    for p in nlp.points:
        k, b = p.objectives["intersystem_stiffness"], p.objectives["drag"]
        better = g[g[:, 1] <= b]
        if better.size:
            assert k >= 0.99 * better[:, 0].max(), p.gains
        # nor dominated outright (beyond rounding, 1e-9 relative in each objective)
        assert not any(dominated_by(np.array([k, b]), row, senses, rtol=1e-9) for row in g)
    ref = reference_point(free, grid, nlp)
    hg, hn = hypervolume_of(grid.points, free, ref), hypervolume_of(nlp.points, free, ref)
    assert hn >= 0.99 * hg
    kp, kf = grid_axes(free, res)
    step_kp, step_kf = kp[1] / kp[0], kf[1] - kf[0]
    system = free.scenarios[0].system
    delta = 0.0
    for p in grid.points:
        a, c = p.gains["master.Kp"], p.gains["master.Kf"]
        k0 = intersystem_stiffness(system, p.gains)
        k1 = intersystem_stiffness(system, free.gains([a * step_kp, max(c - step_kf, 0.0)]))
        delta = max(delta, abs(k1 / k0 - 1.0))
    assert delta < 0.2  # the bound is informative: a fine enough grid
    assert hg >= (1.0 - delta) * hn, (hg / hn, delta)


# --------------------------------------------------------------------------- issue 7: inputs


def test_gains_of_an_unknown_variable_name_it_and_suggest_the_nearest(spec):
    with pytest.raises(RequestError, match=r"'Kq' is not a design variable; did you mean 'Kp'") as e:
        spec.gains({"Kq": 1.0})
    assert e.value.key == "design.variables.Kq"
    with pytest.raises(RequestError, match="miss the design variables Kf"):
        spec.gains({"Kp": 1000.0})
    with pytest.raises(RequestError, match="needs 2 numbers"):
        spec.gains([1000.0])
    with pytest.raises(RequestError, match="finite number"):
        spec.gains([1000.0, float("nan")])
    assert spec.gains({"Kp": 1000.0, "Kf": 0.01}) == spec.gains([1000.0, 0.01])


@pytest.mark.parametrize("points", [0, 1, 501, 2.5, True])
def test_points_outside_2_to_500_are_refused_before_any_work(spec, points):
    # a front has two ends; one point asked the grid to march along one end of its front
    with pytest.raises(RequestError, match="from 2 to 500") as e:
        pareto_front(spec, method="grid", points=points)
    assert e.value.key == "points"


@pytest.mark.parametrize("key, value, match", [
    ("Ke_max", 1e300, r"Ke_max: is outside its range \(0 to 1e9 N/m\)"),
    ("delay_max", 1e300, r"delay_max: is outside its range \(0 to 1 s\)"),
    ("common_gain_margin", 1e300, r"common_gain_margin: is outside its range \(1 to 100\)"),
    ("min_damping", 1.5, r"min_damping: is outside its range \(0 to 1\)"),
    ("max_force_reflection", -1.0, r"max_force_reflection: is outside its range \(0 to 1000\)"),
])
def test_constraints_outside_their_documented_range_are_refused(problem, key, value, match):
    from teleop_design.errors import ProblemFileError

    table = dict(problem.design)
    table["constraints"] = {**problem.design["constraints"], key: value}
    with pytest.raises(ProblemFileError, match=match):
        parse_design(table, problem.system, problem.gains)


def test_an_unmeetable_max_drag_is_named_binding_by_every_method(free):
    """max_drag = 1e-3 N·s/m: no design of the box comes near it (the least drag of the box
    sample is tens of N·s/m), so it binds, not the common gain margin that the designs a
    method happened to try also miss."""
    bad = replace(free, constraints=replace(free.constraints, max_drag=1e-3))
    for method in ("grid", "nlp", "placement"):
        f = pareto_front(bad, method=method, points=3)
        assert f.status is FrontStatus.INFEASIBLE, (method, f.message)
        assert f.extra["binding"] == "max_drag", (method, f.message)
        assert "max_drag <= 0.001" in f.message


def test_a_method_that_finds_nothing_feasible_says_the_method_failed(free):
    bad = replace(free, constraints=replace(free.constraints, common_gain_margin=50.0))
    f = pareto_front(bad, method="placement", points=2)
    assert f.status is FrontStatus.FAILED
    assert f.message.startswith("the placement method failed") and "no design meets" not in f.message


def test_nlp_prints_nothing(free, capfd):
    """CasADi and IPOPT write to the C streams: nothing may reach them (captured at the file
    descriptors)."""
    capfd.readouterr()
    f = pareto_front(free, method="nlp", points=3)
    out, err = capfd.readouterr()
    assert f.status is FrontStatus.OK
    assert out == "" and err == ""


# --------------------------------------------------------------------------- force reflection


def test_force_reflection_range_is_met_on_every_front_point(problem):
    """A range on the static force reflection ratio (slave force on a rigid wall over the
    operator's force), with master and slave gains untied and no delay: every point of the
    grid and nlp fronts has a ratio, recomputed by ``static_contact`` (an independent
    bordered solve), within [0.5, 2] (rounding: 1e-9)."""
    from teleop_design.analysis.criteria import static_contact

    system = replace(problem.system, to_slave=Channel(), to_master=Channel())
    table = {
        "objectives": ["intersystem_stiffness", "drag"],
        "variables": {"master.Kp": {"low": 200.0, "high": 20000.0, "scale": "log"},
                      "slave.Kp": {"low": 200.0, "high": 20000.0, "scale": "log"}},
        "constraints": {"common_gain_margin": 1.5, "min_damping": 0.02,
                        "min_force_reflection": 0.5, "max_force_reflection": 2.0},
    }
    fr_spec = parse_design(table, system, problem.gains)
    for method in ("grid", "nlp"):
        f = pareto_front(fr_spec, method=method, points=5)
        assert f.status is FrontStatus.OK, f.message
        ratios = [static_contact(system, p.gains).force_reflection_ratio for p in f.points]
        assert all(0.5 - 1e-9 <= r <= 2.0 + 1e-9 for r in ratios), (method, ratios)
        names = {c.name for p in f.points for c in p.constraints}
        assert {"min_force_reflection", "max_force_reflection"} <= names
    # without the range the stiffest designs reflect far more than 2 (slave.Kp >> master.Kp)
    free_fr = parse_design({**table, "constraints": {"common_gain_margin": 1.5,
                                                     "min_damping": 0.02}}, system, problem.gains)
    f = pareto_front(free_fr, method="grid", points=5)
    ratios = [static_contact(system, p.gains).force_reflection_ratio for p in f.points]
    assert max(ratios) > 2.0 or min(ratios) < 0.5


@pytest.mark.parametrize("bad", [0, -1, 257, 1.5, True, "2"])
def test_workers_out_of_range_is_refused_naming_it(bad, spec) -> None:
    with pytest.raises(RequestError, match="workers") as err:
        pareto_front(spec, method="grid", workers=bad)
    assert err.value.key == "workers"


def test_workers_reach_the_nlp_method(monkeypatch, spec) -> None:
    import teleop_design.synthesis.nlp as nlp

    seen = {}

    def fake(spec, n, *, progress=None, rng=None, workers=1):
        seen["workers"] = workers
        raise RequestError("stop here")

    monkeypatch.setattr(nlp, "nlp_front", fake)
    with pytest.raises(RequestError, match="stop here"):
        pareto_front(spec, method="nlp", points=3, workers=3)
    assert seen == {"workers": 3}
