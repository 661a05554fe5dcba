"""``teleop-design pareto`` and ``teleop-design design``: JSON schema, files, progress bar,
the default problem, and every kind of bad input.

The problem here is the paper's teleoperator without delay and a tied Kp (a fast front).
Reference: the paper, section 4.1 — the actuator/structure poles cross when
Kp,master + Kp,slave reaches 32805 V/m, so the common gain margin of tied gains Kp is
32805 / (2 Kp), whatever the method computed.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from teleop_design import cli
from teleop_design.synthesis.study import available_cores

PAPER_SUM_LIMIT = 32805.0  # V/m, paper section 4.1

SMALL = (Path(__file__).parent / "data" / "design_small.toml").read_text(encoding="utf-8")


@pytest.fixture()
def small(tmp_path: Path) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    return p


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def run(argv, capsys, monkeypatch=None, tty: bool = False):
    if tty:
        monkeypatch.setattr("sys.stderr", _Tty())
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    if tty:
        import sys

        err = sys.stderr.getvalue()
    return rc, out, err



@pytest.fixture(autouse=True)
def _no_progress_lines(monkeypatch):
    """Off a terminal, progress lines appear once a run has lasted a few seconds (a machine's
    speed): here never, so that stderr holds only what a test asserts. The test of the lines
    sets the delay to 0."""
    monkeypatch.setattr(cli.output, "LINES_AFTER_S", float("inf"))

# --------------------------------------------------------------------------- pareto


def test_pareto_json_schema(small, capsys) -> None:
    rc, out, err = run(["pareto", small, "--json"], capsys)
    assert rc == 0 and err == ""
    r = json.loads(out)
    for key in ("points", "hypervolume", "status", "message", "method", "evaluations", "seconds",
                "units", "objectives", "reference"):
        assert key in r
    assert r["status"] == "ok" and r["method"] == "grid" and r["hypervolume"] > 0
    assert 2 <= len(r["points"]) <= 4 and r["evaluations"] > 0 and r["seconds"] >= 0
    assert r["units"]["intersystem_stiffness"] == "N/m" and r["units"]["drag"] == "N·s/m"
    assert r["units"]["gains"]["master.Kp"] == "V/m"
    stiff = [p["intersystem_stiffness"] for p in r["points"]]
    assert stiff == sorted(stiff)
    for p in r["points"]:
        assert set(p["gains"]) == {"master.Kp", "slave.Kp"}
        assert p["gains"]["master.Kp"] == p["gains"]["slave.Kp"]  # tied
        assert p["drag"] > 0
        for name, c in p["constraints"].items():
            assert set(c) >= {"value", "limit", "satisfied", "active"}
            assert c["satisfied"] is True, name
        cgm = p["constraints"]["common_gain_margin"]["value"]
        assert cgm == pytest.approx(PAPER_SUM_LIMIT / (2 * p["gains"]["master.Kp"]), rel=2e-4)


def test_pareto_text_csv_and_plot(small, tmp_path, capsys) -> None:
    csv_path, png = tmp_path / "front.csv", tmp_path / "front.png"
    rc, out, err = run(["pareto", small, "--points", "3", "--csv", csv_path, "--plot", png],
                       capsys)
    assert rc == 0 and err == ""
    # one name per quantity in text, JSON and CSV; units in a second header row
    head, units = out.splitlines()[2:4]
    assert head.split() == ["master.Kp", "slave.Kp", "intersystem_stiffness", "drag", "active"]
    assert units.split() == ["(V/m)", "(V/m)", "(N/m)", "(N·s/m)"]
    assert "k_is" not in out and "hypervolume" in out
    with csv_path.open(encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["master.Kp", "slave.Kp", "intersystem_stiffness", "drag"]
    assert rows[1][:4] == ["V/m", "V/m", "N/m", "N·s/m"]
    assert rows[0][-1] == "active" and rows[1][-1] == ""
    # the constraints: stable is the spectral abscissa (rad/s, negative), the common gain margin
    # searched to twice its requirement (evaluate's search), its bound in a column of its own
    assert rows[1][rows[0].index("stable")] == "rad/s"
    assert rows[0][rows[0].index("common_gain_margin") + 1] == "common_gain_margin.searched_to"
    body = rows[2:]
    assert len(body) == 3 and all(float(r[2]) > 0 for r in body)
    assert all(float(r[rows[0].index("stable")]) < 0 for r in body)
    assert all(float(r[rows[0].index("common_gain_margin.searched_to")]) == 3.0 for r in body)
    r = run(["pareto", small, "--points", "3", "--json"], capsys)[1]
    points = json.loads(r)["points"]
    assert [p["gains"]["master.Kp"] for p in points] == [float(x[0]) for x in body]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_progress_bar_only_on_a_terminal_and_never_under_json(small, capsys, monkeypatch) -> None:
    rc, out, err = run(["pareto", small], capsys, monkeypatch, tty=True)
    assert rc == 0 and "pareto (grid) [" in err and "100%" in err
    rc, out, err = run(["pareto", small, "--json"], capsys, monkeypatch, tty=True)
    assert rc == 0 and err == "" and json.loads(out)["status"] == "ok"
    monkeypatch.undo()
    monkeypatch.setattr(cli.output, "LINES_AFTER_S", float("inf"))
    rc, out, err = run(["pareto", small], capsys)  # stderr not a terminal, a short run
    assert rc == 0 and err == ""


def test_progress_lines_off_a_terminal_for_a_long_run(small, capsys, monkeypatch) -> None:
    # "long" is LINES_AFTER_S of wall time (3 s): 0 here, so that every run counts as long
    monkeypatch.setattr(cli.output, "LINES_AFTER_S", 0.0)
    rc, out, err = run(["pareto", small], capsys)
    lines = err.splitlines()
    assert rc == 0 and "\r" not in err and lines and err.endswith("\n")
    assert all(x.startswith("pareto (grid): ") and " after " in x for x in lines), err
    assert lines[-1].startswith("pareto (grid): 100% after ") and len(lines) <= 5
    rc, out, err = run(["design", small], capsys)
    # a line per stage of design() after the front's: the refinement, then the verification
    stages = [x for x in err.splitlines() if not x.startswith("design (grid): ") or "%" not in x]
    assert rc == 0 and [x.split(": ", 1)[1].rsplit(" (", 1)[0] for x in stages] == [
        "refining the front near the knee ...",
        "verifying the recommendation (exact roots, margins, simulations) ..."], err
    rc, out, err = run(["design", small, "--json"], capsys)  # never under --json
    assert rc == 0 and err == ""


def test_pareto_infeasible_exits_2_naming_the_constraint(tmp_path, capsys) -> None:
    p = tmp_path / "infeasible.toml"
    p.write_text(SMALL.replace("min_damping = 0.02", "min_damping = 0.5"))
    rc, out, err = run(["pareto", p, "--json"], capsys)
    assert rc == 2
    r = json.loads(out)  # what was found is still printed
    assert r["status"] == "infeasible" and r["points"] == []
    assert err.count("\n") == 1 and str(p) in err and "design.constraints.min_damping" in err
    assert "infeasible" in err


# --------------------------------------------------------------------------- design


def test_design_json(small, capsys) -> None:
    rc, out, err = run(["design", small, "--json"], capsys)
    assert rc == 0 and err == ""
    r = json.loads(out)
    for key in ("gains", "intersystem_stiffness", "drag", "verified", "recommendation",
                "constraints", "margins", "contact_range", "roots", "simulations", "front",
                "units", "issues"):
        assert key in r, key
    assert r["verified"] is True and r["issues"] == [] and r["default_problem"] is False
    assert set(r["gains"]) == {"master.Kp", "slave.Kp"}
    i = r["recommendation"]["index"]
    assert r["front"]["points"][i]["gains"] == r["gains"]
    assert r["intersystem_stiffness"] == pytest.approx(r["front"]["points"][i]["intersystem_stiffness"])
    assert r["constraints"]["common_gain_margin"]["value"] == pytest.approx(
        PAPER_SUM_LIMIT / (2 * r["gains"]["master.Kp"]), rel=2e-4)
    slew = r["simulations"]["slew"]
    assert slew["drag_measured"] == pytest.approx(r["drag"], rel=1e-2)
    assert r["simulations"]["wall"]["contact"] is True
    assert r["units"]["drag"] == "N·s/m" and r["units"]["roots"] == "rad/s"


def test_design_text_and_max_drag(small, capsys) -> None:
    rc, out, _ = run(["design", small, "--json"], capsys)
    drags = [p["drag"] for p in json.loads(out)["front"]["points"]]
    limit = 0.5 * (drags[1] + drags[2])
    rc, out, err = run(["design", small, "--max-drag", limit], capsys)
    assert rc == 0 and err == ""
    assert f"stiffest design with drag <= {limit:.5g} N·s/m" in out
    assert "V/m" in out and "N/m" in out and "VERIFIED" in out and "NOT VERIFIED" not in out
    rc, out, err = run(["design", small, "--max-drag", 0.5 * min(drags), "--json"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "--max-drag" in err and "smallest" in err
    r = json.loads(out)
    assert r["gains"] is None and r["verified"] is False
    assert r["recommendation"]["status"] == "drag_unreachable"
    assert r["recommendation"]["smallest_drag"] == pytest.approx(min(drags))


def test_design_default_problem(small, capsys, monkeypatch) -> None:
    # the packaged default problem is slow to design (an exact delay): stand the small one in
    monkeypatch.setattr(cli.problem, "default_design_path", lambda: small)
    rc, out, err = run(["design"], capsys)
    assert rc == 0
    assert "No problem file given" in out and "default problem" in out
    assert out.count(str(small)) == 1 and out.count("Small design") == 1  # title, path: once
    assert "variables: Kp in [500, 16000] V/m" in out and "common gain margin >= 1.5" in out
    rc, out, err = run(["design", "--json"], capsys)
    r = json.loads(out)
    assert r["default_problem"] is True and any("No problem file" in x for x in r["defaults"])


def test_default_problem_ships_and_parses() -> None:
    from teleop_design.problem_file import load_problem, parse_design

    p = cli.problem.default_design_path()
    assert p.is_file()
    prob = load_problem(p)
    spec = parse_design(prob.design, prob.system, prob.gains, prob.source)
    assert prob.system.to_slave.model == "delay" and prob.system.to_slave.T > 0
    assert {v.name for v in spec.variables} == {"Kp", "Kf"}


def test_design_report_never_overwrites_a_users_file(small, tmp_path, capsys) -> None:
    d = tmp_path / "rep"
    rc, out, err = run(["design", small, "--report", d], capsys)
    assert rc == 0 and "report written" in out
    names = {p.name for p in d.iterdir()}
    assert {"report.md", "front.png", "slew.png", "wall.png", "impedance.png",
            "locus_Kp.png"} <= names
    md = (d / "report.md").read_text(encoding="utf-8")
    assert "![Pareto front](front.png)" in md and "VERIFIED" in md and "N·s/m" in md
    rc, _, _ = run(["design", small, "--report", d], capsys)  # our own files: rewritten
    assert rc == 0
    (d / "report.md").unlink()
    d2 = tmp_path / "rep2"
    d2.mkdir()
    (d2 / "report.md").write_text("the user's report")
    rc, out, err = run(["design", small, "--report", d2], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "--report" in err and str(d2 / "report.md") in err
    assert (d2 / "report.md").read_text() == "the user's report"
    assert sorted(p.name for p in d2.iterdir()) == ["report.md"]


# --------------------------------------------------------------------------- bad input


def _files(tmp: Path) -> dict[str, str]:
    files = {
        "nodesign": '[system]\nkind = "teleoperator"\n',
        "badvar": SMALL.replace("Kp = {", "Kq = {"),
        "badcon": SMALL.replace("min_damping = 0.02", "min_dampin = 0.02"),
        "badbounds": SMALL.replace("low = 500.0", "low = 50000.0"),
    }
    out = {}
    for name, text in files.items():
        p = tmp / f"{name}.toml"
        p.write_text(text)
        out[name] = str(p)
    out["small"] = str(tmp / "small.toml")
    Path(out["small"]).write_text(SMALL)
    (tmp / "afile.txt").write_text("")
    out["tmp"] = str(tmp)
    return out


BAD = [
    (["pareto", "{tmp}/nope.toml"], ["nope.toml", "no such file"]),
    (["design", "{tmp}/nope.toml"], ["nope.toml", "no such file"]),
    (["pareto", "{nodesign}"], ["{nodesign}", "design", "no [design] table"]),
    (["design", "{badvar}"], ["{badvar}", "design.variables.Kq"]),
    (["design", "{badcon}"], ["{badcon}", "design.constraints.min_dampin", "did you mean"]),
    (["pareto", "{badbounds}"], ["{badbounds}", "design.variables.Kp", "low < high"]),
    (["pareto", "{small}", "--points", "0"], ["{small}", "--points", "from 2 to 500"]),
    (["design", "{small}", "--points", "1"], ["{small}", "--points", "from 2 to 500"]),
    (["pareto", "{small}", "--points", "three"], ["--points", "integer"]),
    (["pareto", "{small}", "--method", "simplex"], ["--method", "invalid choice"]),
    (["design", "{small}", "--max-drag", "-5"], ["{small}", "--max-drag", "positive"]),
    (["design", "{small}", "--max-drag", "abc"], ["{small}", "--max-drag", "number"]),
    (["design", "{small}", "--report", "{tmp}/afile.txt"], ["afile.txt", "--report", "not a directory"]),
    (["pareto", "{small}", "--csv", "{tmp}/no/dir/f.csv"], ["f.csv", "--csv", "does not exist"]),
    (["pareto", "{small}", "--plot", "{tmp}/front.jpg"], ["front.jpg", "--plot", ".png"]),
]


@pytest.mark.parametrize("argv, words", BAD, ids=[" ".join(a)[:50] for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(argv, words, capsys, tmp_path) -> None:
    names = _files(tmp_path)
    rc, out, err = run([a.format(**names) for a in argv], capsys)
    assert rc == 2 and out == ""
    assert err.startswith("teleop-design: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w.format(**names) in err, (w, err)


def test_design_exits_1_when_the_recommendation_fails_verification(small, capsys, monkeypatch) -> None:
    from dataclasses import replace as dc_replace

    import teleop_design.synthesis.verification as rec

    real = rec.verify

    def failing(spec, gains, **kw):
        return dc_replace(real(spec, gains, **kw), issues=("a check that failed",))

    monkeypatch.setattr(rec, "verify", failing)
    rc, out, err = run(["design", small], capsys)
    assert rc == 1 and err == ""
    assert "NOT VERIFIED:" in out and "a check that failed" in out
    rc, out, err = run(["design", small, "--json"], capsys)
    r = json.loads(out)
    assert rc == 1 and r["verified"] is False and r["issues"] == ["a check that failed"]


def test_design_falls_back_to_the_nearest_front_point_that_passes(small, capsys, monkeypatch) -> None:
    """The knee fails its verification (a stand-in failure at the knee's gains only): the
    nearest front point that passes is recommended, with the knee's reason, and exit 0."""
    from dataclasses import replace as dc_replace

    import teleop_design.synthesis.verification as rec

    rc, out, _ = run(["design", small, "--json"], capsys)
    first = json.loads(out)
    knee, knee_gains = first["recommendation"]["index"], first["gains"]
    real = rec.verify

    def failing_at_knee(spec, gains, **kw):
        v = real(spec, gains, **kw)
        return dc_replace(v, issues=("the knee's check failed",)) if dict(gains) == knee_gains else v

    monkeypatch.setattr(rec, "verify", failing_at_knee)
    rc, out, err = run(["design", small, "--json"], capsys)
    r = json.loads(out)
    assert rc == 0 and r["verified"] is True
    assert r["recommendation"]["status"] == "nearest_verified"
    assert r["recommendation"]["rejected"] == [{"index": knee, "issues": ["the knee's check failed"]}]
    assert "the knee's check failed" in r["recommendation"]["message"]
    i = r["recommendation"]["index"]
    assert abs(i - knee) == 1  # the front's neighbours are the nearest in normalised objectives
    assert r["front"]["points"][i]["gains"] == r["gains"]


def test_a_method_that_failed_exits_4_and_says_so(small, tmp_path, capsys) -> None:
    """A common gain margin of 50 needs tied Kp <= 32805 / 100 = 328 V/m (paper, section
    4.1), below the box [500, 16000] V/m. The grid covers the box: infeasible, exit 2. Two
    pole placements cover nothing: the method failed, exit 4 (what it found says nothing
    about the problem)."""
    p = tmp_path / "hard.toml"
    p.write_text(SMALL.replace("common_gain_margin = 1.5", "common_gain_margin = 50.0"))
    rc, out, err = run(["pareto", p, "--method", "grid", "--json"], capsys)
    assert rc == 2 and json.loads(out)["status"] == "infeasible" and "infeasible" in err
    for cmd in ("pareto", "design"):
        rc, out, err = run([cmd, p, "--method", "placement", "--points", "2", "--json"], capsys)
        assert rc == cli.EXIT_METHOD_FAILED == 4
        assert err.count("\n") == 1 and str(p) in err and "the placement method failed" in err
        r = json.loads(out)
        assert (r["front"] if cmd == "design" else r)["status"] == "failed"


# --------------------------------------------------------------------------- options, outputs


def test_workers_reach_the_library(small, capsys, monkeypatch) -> None:
    import teleop_design.synthesis.front as front

    seen, real = [], front.pareto_front

    def spy(*args, **kw):
        seen.append(kw.get("workers"))
        return real(*args, **kw)

    monkeypatch.setattr(front, "pareto_front", spy)
    rc, out, _ = run(["pareto", small, "--workers", "3", "--json"], capsys)
    assert rc == 0 and seen == [3]
    rc, _, _ = run(["design", small, "--workers", "2"], capsys)
    # the front, then the refinement's fronts near the knee: every one with the workers asked
    assert rc == 0 and seen[0] == 3 and len(seen) > 2 and set(seen[1:]) == {2}
    n = len(seen)
    rc, _, _ = run(["pareto", small], capsys)  # the default: the cores available
    assert rc == 0 and seen[n:] == [available_cores()]


@pytest.mark.parametrize("value, words", [
    ("0", "from 1 to 256"), ("257", "from 1 to 256"), ("-1", "from 1 to 256"),
    ("two", "must be an integer"), ("1.5", "must be an integer"),
])
@pytest.mark.parametrize("command", ["pareto", "design"])
def test_bad_workers_is_exit_2_naming_it(command, value, words, small, capsys) -> None:
    rc, out, err = run([command, small, "--workers", value], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "--workers" in err and words in err, err


def test_every_json_document_has_a_schema_version(small, tmp_path, capsys) -> None:
    data = Path(__file__).parent / "data"
    for argv in (["analyze", data / "teleop.toml"], ["locus", data / "teleop.toml"],
                 ["impedance", data / "teleop.toml"], ["pareto", small], ["design", small]):
        rc, out, err = run([*argv, "--json"], capsys)
        r = json.loads(out)
        assert rc == 0 and list(r)[0] == "schema_version"
        assert r["schema_version"] == cli.output.SCHEMA_VERSION == 2, argv


def test_stable_is_the_spectral_abscissa_everywhere(small, capsys) -> None:
    # one sign convention: the rightmost root's real part (rad/s, negative: stable), as the
    # text says ("rightmost root at -x rad/s"); checked against the roots themselves
    rc, out, err = run(["design", small, "--json"], capsys)
    r = json.loads(out)
    st = r["constraints"]["stable"]
    rightmost = max(re for re, _ in r["roots"])
    assert st["quantity"] == "spectral_abscissa" and st["sense"] == "<" and st["limit"] == 0.0
    assert st["value"] == r["spectral_abscissa"] == r["margins"]["spectral_abscissa"] == rightmost
    assert st["value"] < 0 and st["unit"] == "rad/s"
    for p in r["front"]["points"]:
        assert p["constraints"]["stable"]["value"] < 0
    rc, text, _ = run(["design", small], capsys)
    assert f"rightmost root at {st['value']:.5g} rad/s" in text


def test_unbounded_and_searched_are_told_apart(small, capsys) -> None:
    rc, out, err = run(["design", small, "--json"], capsys)
    r = json.loads(out)
    # delay-free: the gain margins are exact (searched_to null), the common one finite; the
    # contact range is exact over Ke >= 0 and no Ke destabilizes: unbounded
    cgm = r["margins"]["common_gain_margin"]
    assert cgm["searched_to"] is None
    assert cgm["value"] == pytest.approx(PAPER_SUM_LIMIT / (2 * r["gains"]["master.Kp"]), rel=2e-4)
    assert r["contact_range"]["critical_Ke"] == {"value": None, "searched_to": None}
    # the constraint's value is searched to twice its requirement (evaluate's search)
    c = r["constraints"]["common_gain_margin"]
    assert c["searched_to"] == 3.0 and c["value"] == pytest.approx(cgm["value"], rel=1e-6)


def test_gains_below_rounding_print_as_zero() -> None:
    from teleop_design.cli.output import format_pareto, zero_below_rounding

    # 6 significant digits of the largest, 0.00962409, are steps of 1e-8; below half a step: 0
    assert zero_below_rounding([0.00962409, 1.69778e-30, 4e-9, 6e-9]) == [
        0.00962409, 0.0, 0.0, 6e-9]
    assert zero_below_rounding([1e-30, 2e-30]) == [1e-30, 2e-30]  # tiny everywhere: kept
    assert zero_below_rounding([20000.0, 0.04, 0.06]) == [20000.0, 0.0, 0.06]  # step 0.1
    assert zero_below_rounding([0.0, 0.0]) == [0.0, 0.0]
    point = {"intersystem_stiffness": 9152.1, "drag": 138.589, "active": [], "constraints": {}}
    report = {
        "title": "t", "source": "s", "method": "placement", "status": "ok", "message": "",
        "evaluations": 10, "seconds": 1.0, "hypervolume": 1.0,
        "units": {"hypervolume": "(N/m)·(N·s/m)", "intersystem_stiffness": "N/m",
                  "drag": "N·s/m"},
        "points": [{**point, "gains": {"master.Kf": 0.00962409}},
                   {**point, "gains": {"master.Kf": 1.69778e-30}}],
    }
    rows = format_pareto(report).splitlines()[4:]
    assert rows[0].split()[0] == "0.00962409" and rows[1].split()[0] == "0"
