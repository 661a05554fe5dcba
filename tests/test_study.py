"""Design studies (synthesis/study.py, problem_file/study_file.py, cli/study.py).

The reference for the map is each condition designed one by one, by hand: the problem file
edited with the condition's delay and load mass written into its TOML (not through the study
machinery or the system's verbs), loaded, and pareto_front + recommend called on it. Every
comparison is exact: a condition's design depends on its inputs only (a fixed generator, one
worker inside), so equality is bitwise whatever ran it.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from teleop_design import cli
from teleop_design.synthesis.study import available_cores, study, without_timing

PROBLEM = """\
title = "small study problem"
[system]
kind = "teleoperator"
[params]
preset = "paper"
[params.slave]
M5 = {M5}
[channel]
model = "delay"
T = {T}
[design]
method = "nlp"
points = 3
[design.variables]
Kp = {{ low = 200.0, high = 20000.0, scale = "log", tied = true }}
Kf = {{ low = 0.0, high = 0.08, tied = true }}
[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
"""

STUDY = """\
problem = "problem.toml"
max_drag = 150.0
verify = false
[conditions]
delay = [0.001, 0.002]
"slave.M5" = [2.65, 5.0]
"""
DELAYS, PAYLOADS = (0.001, 0.002), (2.65, 5.0)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("study")
    (d / "problem.toml").write_text(PROBLEM.format(M5=2.65, T=0.002), encoding="utf-8")
    (d / "study.toml").write_text(STUDY, encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def one_by_one(files) -> list[tuple[float, float]]:
    """(k_is, drag) of the knee and of the stiffest design under 150 N·s/m, condition by
    condition in grid order (delay slowest), each from its own problem file."""
    from teleop_design.problem_file import load_problem, parse_design
    from teleop_design.synthesis.front import pareto_front
    from teleop_design.synthesis.recommend import recommend

    out = []
    for T in DELAYS:
        for M5 in PAYLOADS:
            p = files / f"p_{T}_{M5}.toml"
            p.write_text(PROBLEM.format(M5=M5, T=T), encoding="utf-8")
            prob = load_problem(p)
            spec = parse_design(prob.design, prob.system, prob.gains, str(p))
            front = pareto_front(spec, workers=1)
            knee, stiff = recommend(front, spec), recommend(front, spec, max_drag=150.0)
            out.append((knee.intersystem_stiffness, knee.drag, stiff.intersystem_stiffness,
                        stiff.drag))
    return out


@pytest.fixture(scope="module")
def serial(files, tmp_path_factory):
    """The study on one worker (this process), kept in an output directory."""
    return study(files / "study.toml", workers=1, out=tmp_path_factory.mktemp("o") / "out")


def _map(result) -> list[dict]:
    return [without_timing(r) for r in result.records]


def test_the_map_equals_the_designs_run_one_by_one(serial, one_by_one) -> None:
    got = [(r["knee"]["intersystem_stiffness"], r["knee"]["drag"],
            r["stiffest"]["intersystem_stiffness"], r["stiffest"]["drag"])
           for r in serial.records]
    assert got == one_by_one  # exact: the same computation on the same inputs
    assert [r["condition"] for r in serial.records] == [
        {"delay": T, "slave.M5": M5} for T in DELAYS for M5 in PAYLOADS]
    # the drag limit holds, and the study says something: the stiffness falls with the delay
    assert all(r["stiffest"]["drag"] <= 150.0 for r in serial.records)
    k = {(r["condition"]["delay"], r["condition"]["slave.M5"]):
         r["stiffest"]["intersystem_stiffness"] for r in serial.records}
    assert all(k[(0.002, m)] < k[(0.001, m)] for m in PAYLOADS)


def test_two_workers_and_a_worker_that_dies_give_the_same_map(files, serial, tmp_path) -> None:
    """Two local processes; the worker of condition 1 dies (os._exit) on its first attempt:
    the broken pool is replaced and the unfinished conditions run again."""
    marker = tmp_path / "died"
    two = study(files / "study.toml", workers=2, out=tmp_path / "out",
                _crash_once=(str(marker), 1))
    assert marker.exists()  # the worker did die
    assert _map(two) == _map(serial)
    assert two.records[1]["attempt"] >= 2
    assert (tmp_path / "out" / "map.csv").read_text() == (serial.out / "map.csv").read_text()


@pytest.mark.slow  # about 30 s on 2 busy cores: two worker processes start, one is restarted
def test_a_local_dask_cluster_gives_the_same_map(files, serial, tmp_path) -> None:
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (pip install "
        "'teleop-design[cluster]'); .ci/run installs it")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        marker = tmp_path / "died"
        res = study(files / "study.toml", scheduler=client, out=False,
                    _crash_once=(str(marker), 2))
        assert marker.exists()  # a worker died on condition 2: the scheduler ran it again
    assert _map(res) == _map(serial)


def test_a_second_run_computes_nothing_and_an_interrupted_one_resumes(files, serial,
                                                                       tmp_path) -> None:
    again = study(files / "study.toml", workers=1, out=serial.out)
    assert again.computed == () and again.reused == (0, 1, 2, 3)
    assert _map(again) == _map(serial)
    # an interrupted run: two conditions kept, no map yet (each file is written atomically)
    out = tmp_path / "out"
    shutil.copytree(serial.out, out)
    for r in serial.records[1:3]:
        (out / "conditions" / f"{r['key']}.json").unlink()
    for n in ("map.json", "map.csv"):
        (out / n).unlink()
    seen = []
    resumed = study(files / "study.toml", workers=1, out=out, on_condition=seen.append)
    assert resumed.computed == (1, 2) and [r["index"] for r in seen] == [1, 2]
    assert _map(resumed) == _map(serial)
    assert json.loads((out / "map.json").read_text())["conditions"] == _map(serial)


def test_a_study_stopped_after_one_condition_resumes(files, serial, tmp_path) -> None:
    """Ctrl-C (KeyboardInterrupt) as the first condition is kept, two workers running: the
    study stops at once with that condition kept and no map; the next run computes the rest."""
    out = tmp_path / "out"

    def stop(rec) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study(files / "study.toml", workers=2, out=out, on_condition=stop)
    kept = sorted(p.name for p in (out / "conditions").iterdir())
    assert len(kept) == 1 and not (out / "map.json").exists()
    resumed = study(files / "study.toml", workers=2, out=out)
    assert len(resumed.computed) == 3 and len(resumed.reused) == 1
    assert _map(resumed) == _map(serial)


def test_nothing_of_another_study_or_the_users_is_overwritten(files, serial, tmp_path) -> None:
    from teleop_design.errors import ProblemFileError

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(ProblemFileError, match="holds no study"):
        study(files / "study.toml", workers=1, out=mine)
    other = files / "other.toml"
    other.write_text(STUDY.replace("max_drag = 150.0", "max_drag = 140.0"))
    with pytest.raises(ProblemFileError, match="another study"):
        study(other, workers=1, out=serial.out)
    assert (mine / "notes.txt").read_text() == "mine" and sorted(p.name for p in mine.iterdir()) \
        == ["notes.txt"]


def test_the_command_writes_the_map_and_resumes(files, serial, capsys) -> None:
    rc = cli.main(["study", str(files / "study.toml"), "--out", str(serial.out), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0 and err == "", err
    doc = json.loads(out)
    assert doc["schema_version"] and doc["computed"] == [] and doc["reused"] == [0, 1, 2, 3]
    assert doc["conditions"] == _map(serial)
    assert (serial.out / "map.png").stat().st_size > 0


@pytest.mark.parametrize("edit, key", [
    ({"": "colour = 1\n"}, "colour"),
    ({"problem = \"problem.toml\"": "problem = \"nope.toml\""}, "problem"),
    ({"max_drag = 150.0": "max_drag = -1.0"}, "max_drag"),
    ({"verify = false": "verify = 1"}, "verify"),
    ({"delay = [0.001, 0.002]": "delay = []"}, "conditions.delay"),
    ({"delay = [0.001, 0.002]": "delay = [0.001, 0.001]"}, "conditions.delay"),
    ({"delay = [0.001, 0.002]": "delay = [0.001, -0.002]"}, "conditions.delay[1]"),
    ({"\"slave.M5\" = [2.65, 5.0]": "\"slave.M5\" = [2.65, -5.0]"}, 'conditions."slave.M5"[1]'),
    ({"\"slave.M5\" = [2.65, 5.0]": "\"slave.M55\" = [2.65]"}, 'conditions."slave.M55"[0]'),
    ({"\"slave.M5\" = [2.65, 5.0]": "scenarios = [\"heavy\"]"}, "conditions.scenarios[0]"),
    ({"[conditions]": "points = 1\n[conditions]"}, "points"),
    ({"[conditions]": "method = \"newton\"\n[conditions]"}, "method"),
    ({"max_drag": "max_drag = = 2\n#"}, None),
])
def test_a_bad_study_file_is_one_line_and_exit_2(files, tmp_path, capsys, edit, key) -> None:
    text = STUDY
    for old, new in edit.items():
        text = new + text if old == "" else text.replace(old, new, 1)
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    shutil.copy(files / "problem.toml", tmp_path / "problem.toml")
    rc = cli.main(["study", str(p), "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1, err
    assert str(p) in err and (key is None or f": {key}: " in err), err
    assert not (tmp_path / "o").exists()  # refused before anything is written


def test_bad_workers_is_exit_2_naming_it(files, tmp_path, capsys) -> None:
    rc = cli.main(["study", str(files / "study.toml"), "--workers", "0",
                   "--out", str(tmp_path / "o")])
    _, err = capsys.readouterr()
    assert rc == 2 and "--workers" in err and err.count("\n") == 1, err


def test_workers_default_to_the_cores_and_do_not_change_a_front(files) -> None:
    """pareto_front with 1 and 2 workers (the nlp method's checker in forked processes):
    the same points, bitwise."""
    from teleop_design.problem_file import load_problem, parse_design
    from teleop_design.synthesis.front import pareto_front

    assert available_cores() == len(os.sched_getaffinity(0))  # Linux: the affinity mask
    prob = load_problem(files / "problem.toml")
    spec = parse_design(prob.design, prob.system, prob.gains)
    a, b = (pareto_front(spec, workers=w) for w in (1, 2))
    assert [p.gains for p in a.points] == [p.gains for p in b.points]
    assert [p.objectives for p in a.points] == [p.objectives for p in b.points]
