"""The ``grid`` front: verified points, non-domination, infeasibility, the batch objectives.

The front is checked against an independent model: the reference teleoperator of
``conftest.py`` (built by hand with python-control) with Padé channels of order 10 standing in
for the pure delay. At the default problem's gains (T = 2 ms) its ten rightmost poles agree
with the exact characteristic roots to about 1e-7 relative already at order 6 (measured
while writing this test, against ``characteristic_roots``; the Padé error falls like
``(ωT)^(2n+1)`` and ``ωT ≤ 7`` for the roots and delays used here), so its eigenvalues decide
stability, damping and each margin's bracket with room to spare.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from teleop_design.analysis.criteria import free_space_impedance, intersystem_stiffness
from teleop_design.errors import RequestError
from teleop_design.problem_file import load_problem, parse_design
from teleop_design.synthesis.evaluate import evaluate
from teleop_design.synthesis.grid import STAGES, grid_front
from teleop_design.synthesis.pareto import dominated_by, nondominated
from teleop_design.synthesis.result import FrontStatus
from teleop_design.synthesis.sample import grid_axes, grid_objectives
from teleop_design.synthesis.spec import SENSE, Constraints

DEFAULT = Path(__file__).resolve().parents[1] / "teleop_design" / "problems" / "design_default.toml"
RESOLUTION = (12, 5)  # 60 points: coarse, so the file stays well under a minute
PADE = 10
N_POLES = 10  # the model order: the rightmost roots the damping is taken over


@pytest.fixture(scope="module")
def spec():
    p = load_problem(DEFAULT)
    return parse_design(p.design, p.system, p.gains)


@pytest.fixture(scope="module")
def front(spec):
    return grid_front(spec, 8, resolution=RESOLUTION)


def _ref_poles(ref, spec, gains, *, T=None, Ke=0.0, scale=1.0):
    """Poles of the independent Padé reference model, rightmost first."""
    system = spec.scenarios[0].system
    T = system.to_slave.T if T is None else T
    ch = ("pade", T, PADE) if T > 0 else ("none",)
    slave = system.slave.replace(Ke=Ke) if Ke else system.slave
    g = {k: scale * v for k, v in gains.items()}
    s = ref.teleop_loop(system.master, slave, gains=g, to_slave=ch, to_master=ch)
    w = np.linalg.eigvals(s.A)
    return w[np.argsort(-w.real)]


def _stable(ref, spec, gains, **kw) -> bool:
    return bool(np.max(_ref_poles(ref, spec, gains, **kw).real) < 0)


def _cv(point, name):
    return next(c for c in point.constraints if c.name == name)


def test_axes_follow_the_stated_rule(spec):
    kp, kf = grid_axes(spec)
    assert (kp.size, kf.size) == (64, 16)  # 4 r × r with r = floor(256^(1/2)) = 16
    assert kp[0] == pytest.approx(200.0, rel=1e-15) and kp[-1] == pytest.approx(2e4, rel=1e-15)
    assert np.allclose(np.diff(np.log(kp)), np.log(100.0) / 63, rtol=1e-12)  # log scale
    assert np.allclose(np.diff(kf), 0.08 / 15, rtol=1e-12)  # linear scale
    assert [a.size for a in grid_axes(spec, (5, 3))] == [5, 3]
    with pytest.raises(RequestError, match="at least 2"):
        grid_axes(spec, 1)
    with pytest.raises(RequestError, match="one count per variable"):
        grid_axes(spec, (4, 4, 4))


def test_front_is_found_and_sorted(front, spec):
    assert front.status is FrontStatus.OK, front.message
    assert front.method == "grid"
    assert 4 <= len(front.points) <= 8
    k = [p.objectives["intersystem_stiffness"] for p in front.points]
    assert k == sorted(k)
    assert front.extra["resolution"] == RESOLUTION
    assert front.extra["disagreements"] == 0
    # every model evaluation is counted: the 60 batch rows, one per line, one per point check
    # and one per re-verification (a single scenario)
    ex = front.extra
    assert front.evaluations == 60 + ex["line_searches"] + ex["point_checks"] + ex["verified"]
    assert front.hypervolume > 0


def test_front_points_meet_their_constraints_when_reevaluated(front, spec):
    """Re-evaluated by evaluate(): the same verdict and values (no mix-up of gains and data)."""
    for p in front.points:
        ev = evaluate(spec, p.gains)
        assert ev.feasible
        for c in p.constraints:
            assert _cv(ev, c.name).value == pytest.approx(c.value, rel=1e-9)
            assert c.satisfied
        for o, x in p.objectives.items():
            assert ev.objectives[o] == pytest.approx(x, rel=1e-12)


@pytest.fixture(scope="module")
def checked(front, spec, ref):
    """For each front point, the independent checks by the Padé reference (computed once).

    ``*_range``: stability sampled over the constraint's own range (common scale in
    [1, 1.5], channel delay in [0, 3 ms], Ke in [0, 1e5] N/m). ``*_below``: sampled from the
    start of the range to 0.1 % short of the reported margin (to the top of evaluate()'s
    search where it reports none: scale 3, Ke 2e5 N/m; delays only to 2 T_max = 6 ms, where
    ``ωT ≤ 7`` keeps the Padé model accurate). ``*_beyond``: stability 0.1 % past a finite
    reported margin (``None`` if there is none).
    """
    c = spec.constraints
    out = []
    for p in front.points:
        w = _ref_poles(ref, spec, p.gains)[:N_POLES]
        cplx = w[np.abs(w.imag) > 1e-9 * np.abs(w)]
        gm = _cv(p, "common_gain_margin").value
        dm = _cv(p, "delay_max").value
        ke = _cv(p, "Ke_max").value
        top_gm = gm * (1 - 1e-3) if np.isfinite(gm) else 3.0
        top_dm = min(dm * (1 - 1e-3), 2 * c.delay_max)
        top_ke = ke * (1 - 1e-3) if np.isfinite(ke) else 2 * c.Ke_max

        def beyond(value, gains=p.gains, **kw):
            return None if not np.isfinite(value) else _stable(ref, spec, gains, **kw)

        out.append({
            "sa": float(np.max(w.real)),
            "zeta": float(np.min(-cplx.real / np.abs(cplx))),
            "scale_range": [_stable(ref, spec, p.gains, scale=a)
                            for a in np.linspace(1.0, c.common_gain_margin, 6)],
            "delay_range": [_stable(ref, spec, p.gains, T=T)
                            for T in np.linspace(0.0, c.delay_max, 7)],
            "ke_range": [_stable(ref, spec, p.gains, Ke=k)
                         for k in np.r_[0.0, np.geomspace(1.0, c.Ke_max, 11)]],
            "scale_below": [_stable(ref, spec, p.gains, scale=a)
                            for a in np.linspace(1.0, top_gm, 9)],
            "delay_below": [_stable(ref, spec, p.gains, T=T) for T in np.linspace(0.0, top_dm, 9)],
            "ke_below": [_stable(ref, spec, p.gains, Ke=k)
                         for k in np.r_[0.0, np.geomspace(1.0, top_ke, 9)]],
            "scale_beyond": beyond(gm, scale=gm * (1 + 1e-3)),
            "delay_beyond": None if dm > 2 * c.delay_max else beyond(dm, T=dm * (1 + 1e-3)),
            "ke_beyond": beyond(ke, Ke=ke * (1 + 1e-3)),
        })
    return out


def test_front_points_are_feasible_in_the_independent_model(front, spec, checked):
    c = spec.constraints
    for p, chk in zip(front.points, checked):
        # the reported spectral abscissa and damping are the reference model's to 1e-5
        assert chk["sa"] == pytest.approx(-_cv(p, "stable").value, abs=1e-5)
        assert chk["sa"] < 0
        assert chk["zeta"] == pytest.approx(_cv(p, "min_damping").value, abs=1e-6)
        assert chk["zeta"] >= c.min_damping
        # every common scale in [1, 1.5], channel delay in [0, 3 ms], Ke in [0, 1e5] N/m is stable
        assert all(chk["scale_range"]), p.gains
        assert all(chk["delay_range"]), p.gains
        assert all(chk["ke_range"]), p.gains


@pytest.mark.parametrize("kind", ["scale", "delay", "ke"])
def test_reported_margins_are_where_the_reference_loses_stability(front, checked, kind):
    """Each front point's reported margin (common gain margin, delay range, critical Ke) is
    right: the reference is stable up to 0.1 % short of it (sampled) and, where it is
    finite, unstable 0.1 % past it."""
    for p, chk in zip(front.points, checked):
        assert all(chk[f"{kind}_below"]), p.gains
        assert chk[f"{kind}_beyond"] in (None, False), p.gains
    if kind != "ke":  # no finite critical Ke on this front: its "none up to 2e5" is checked
        assert any(chk[f"{kind}_beyond"] is not None for chk in checked)


def test_no_front_point_is_dominated_by_a_feasible_grid_point(front, spec):
    """Every grid point that dominates a front point (objectives recomputed by the criteria,
    beyond 1e-9 relative) is infeasible when evaluated in full."""
    senses = [SENSE[o] for o in spec.objectives]
    values = front.extra["grid_values"]
    gains = [spec.gains(list(row)) for row in values]
    system = spec.scenarios[0].system
    obj = np.array([[intersystem_stiffness(system, g), free_space_impedance(system, g).drag]
                    for g in gains])
    fp = np.array([[p.objectives[o] for o in spec.objectives] for p in front.points])
    dominating = [i for i in range(len(gains))
                  if any(dominated_by(f, obj[i], senses, rtol=1e-9) for f in fp)]
    assert dominating, "the test needs grid points that dominate the front"
    for i in dominating:
        assert not evaluate(spec, gains[i]).feasible, values[i]


def test_front_points_do_not_dominate_each_other(front, spec):
    senses = [SENSE[o] for o in spec.objectives]
    fp = np.array([[p.objectives[o] for o in spec.objectives] for p in front.points])
    assert np.all(nondominated(fp, senses))
    for i in range(len(fp)):
        for j in range(len(fp)):
            assert not dominated_by(fp[i], fp[j], senses)


def test_line_stability_agrees_with_the_reference_model(front, spec, ref):
    """Points rejected by the crossings along their Kp line are unstable in the reference
    model; points it let through (and that were checked) are stable."""
    state = front.extra["grid_state"]
    failure = front.extra["grid_failure"]
    values = front.extra["grid_values"]
    line = STAGES.index("stable (line)")
    rejected = np.flatnonzero(failure == line)
    passed = np.flatnonzero((failure > line) | (state > 0))
    assert rejected.size >= 5 and passed.size >= 5
    for i in rejected[:: max(1, rejected.size // 6)]:
        assert not _stable(ref, spec, spec.gains(list(values[i]))), values[i]
    for i in passed[:: max(1, passed.size // 6)]:
        assert _stable(ref, spec, spec.gains(list(values[i]))), values[i]


def test_an_infeasible_problem_names_the_common_gain_margin(spec):
    bad = replace(spec, constraints=replace(spec.constraints, common_gain_margin=50.0))
    f = grid_front(bad, 5, resolution=(6, 3))
    assert f.status is FrontStatus.INFEASIBLE
    assert f.points == () and f.hypervolume == 0.0
    assert f.extra["binding"] == "common_gain_margin"
    assert "common_gain_margin >= 50" in f.message


def test_only_stability_binds_when_nothing_is_stable(spec):
    # Kp from 8e3 to 2e4 V/m with no force feedback: beyond the tied-Kp limit (about
    # 4.0e3 V/m at Kf = 0 under the 2 ms delay, from the crossings), so nothing is stable.
    v = replace(spec.variables[0], low=8e3, high=2e4)
    w = replace(spec.variables[1], low=0.0, high=0.001)
    bad = replace(spec, variables=(v, w), constraints=Constraints())
    f = grid_front(bad, 5, resolution=(4, 2))
    assert f.status is FrontStatus.INFEASIBLE
    assert f.extra["binding"] == "stable"
    assert f.extra["first_failure"]["stable (line)"] == 8


def test_points_must_be_positive(spec):
    with pytest.raises(RequestError, match="positive integer"):
        grid_front(spec, 0, resolution=(3, 2))


@pytest.mark.parametrize("seed", [0, 1])
def test_batch_objectives_agree_with_the_criteria(seed):
    """BatchEvaluator (stacked series at s = 0) against criteria (the port problems, one design
    at a time): two routes to k_is, b_fs and m_fs, to 1e-9 relative, on random untied gains
    (Kd included) with the 2 ms delay."""
    p = load_problem(DEFAULT)
    table = {
        "objectives": ["intersystem_stiffness", "drag"],
        "variables": {g: {"low": 0.0, "high": 1.0} for g in (
            "master.Kp", "slave.Kp", "master.Kf", "slave.Kf", "master.Kd", "slave.Kd")},
    }
    s1 = parse_design(table, p.system, p.gains)
    s2 = parse_design({**table, "objectives": ["mass", "drag"]}, p.system, p.gains)
    rng = np.random.default_rng(seed)
    gains = [
        {
            "master.Kp": float(np.exp(rng.uniform(np.log(200), np.log(2e4)))),
            "slave.Kp": float(np.exp(rng.uniform(np.log(200), np.log(2e4)))),
            "master.Kf": float(rng.uniform(0, 0.08)), "slave.Kf": float(rng.uniform(0, 0.08)),
            "master.Kd": float(rng.uniform(0, 20)), "slave.Kd": float(rng.uniform(0, 20)),
        }
        for _ in range(12)
    ]
    got1 = grid_objectives(s1, gains)
    got2 = grid_objectives(s2, gains)
    for g, (k, b), (m, b2) in zip(gains, got1, got2):
        z = free_space_impedance(p.system, g)
        assert k == pytest.approx(intersystem_stiffness(p.system, g), rel=1e-9)
        assert b == pytest.approx(z.drag, rel=1e-9)
        assert b2 == pytest.approx(z.drag, rel=1e-9)
        assert m == pytest.approx(z.mass, rel=1e-9)
