"""``Front.to_numpy()`` and ``Front.to_records()``: the front as arrays and as records.

References: a hand-made front whose every value is written here, so the arrays and records
are checked entry by entry against numbers the code under test did not produce.
"""

from __future__ import annotations

import numpy as np

from teleop_design.synthesis.result import Front, FrontArrays, FrontPoint, FrontStatus

OBJ = ("intersystem_stiffness", "drag")
GAINS = [
    {"master.Kp": 1000.0, "master.Kf": 0.01, "slave.Kp": 1000.0, "slave.Kf": 0.01},
    {"master.Kp": 2000.0, "master.Kf": 0.005, "slave.Kp": 2000.0, "slave.Kf": 0.005},
    {"master.Kp": 3000.0, "master.Kf": 0.0, "slave.Kp": 3000.0},  # slave.Kf missing: 0
]
VALUES = [(5000.0, 100.0), (9000.0, 120.0), (12000.0, 150.0)]


def _front() -> Front:
    pts = tuple(FrontPoint(g, dict(zip(OBJ, v)), (), ("min_damping",) if i else ())
                for i, (g, v) in enumerate(zip(GAINS, VALUES)))
    return Front("grid", OBJ, pts, 1.0, (0.0, 200.0), FrontStatus.OK)


def test_to_numpy_shapes_values_and_units() -> None:
    a = _front().to_numpy()
    assert isinstance(a, FrontArrays)
    assert a.names == ("master.Kp", "master.Kf", "slave.Kp", "slave.Kf")
    assert a.objective_names == OBJ
    assert a.gains.shape == (3, 4) and a.objectives.shape == (3, 2)
    assert a.gains.dtype == np.float64 and a.objectives.dtype == np.float64
    assert a.gains[1].tolist() == [2000.0, 0.005, 2000.0, 0.005]
    assert a.gains[2, 3] == 0.0  # a gain the point lacks is 0
    assert a.objectives.tolist() == [list(v) for v in VALUES]
    assert a.units == {"master.Kp": "V/m", "master.Kf": "V/N", "slave.Kp": "V/m",
                       "slave.Kf": "V/N", "intersystem_stiffness": "N/m", "drag": "N·s/m"}


def test_to_records_one_flat_dict_per_point() -> None:
    f = _front()
    recs = f.to_records()
    assert len(recs) == 3
    keys = ["master.Kp", "master.Kf", "slave.Kp", "slave.Kf", "intersystem_stiffness", "drag",
            "active"]
    for r, g, v in zip(recs, GAINS, VALUES):
        assert list(r) == keys  # the same columns, in the same order, for every row
        assert all(type(r[k]) is float for k in keys[:-1])
        assert r["intersystem_stiffness"] == v[0] and r["drag"] == v[1]
        assert r["master.Kp"] == g["master.Kp"]
    assert recs[0]["active"] == () and recs[1]["active"] == ("min_damping",)
    # every numeric column has a unit
    assert set(f.units) == set(keys[:-1])


def test_an_empty_front_gives_empty_arrays() -> None:
    f = Front("nlp", OBJ, (), 0.0, (0.0, 1.0), FrontStatus.INFEASIBLE, "nothing")
    a = f.to_numpy()
    assert a.gains.shape == (0, 0) and a.objectives.shape == (0, 2) and a.names == ()
    assert f.to_records() == []
