"""The ``teleop-design`` command: outputs checked against independent computations, and every
kind of bad input.

The independent route: the closed-loop matrices below are written by hand from the equations
of ``docs/model.md`` (sections 1 and 2) with Table 1's values, without the library's
models, and their eigenvalues taken by numpy. The paper's numbers (section 4.1): the effector's
actuator/structure poles cross at Kp = 32805 V/m; the teleoperator's at Kp,master = 22806 V/m
with Kp,slave = 10000 V/m, and the position gains add.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import teleop_design
from teleop_design import cli
from teleop_design.errors import ProblemFileError

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parent.parent
SCRIPT = Path(sys.executable).parent / "teleop-design"

# Table 1 (model.md section 1; Km = 51.9e-3 N·m/A).
TABLE1 = {
    "Km": 51.9e-3, "R": 0.955, "Jm": 38.1e-6, "Bm": 17e-6, "L": 0.188e-3, "G": 108.7,
    "M3": 0.0, "B4": 3.464, "K4": 2.83e5, "M5": 2.65, "B5": 17.32, "K5": 113.2,
    "M6": 0.0, "B6": 0.0, "Ke": 0.0, "Sp": 1.0, "Sf": 1.0,
}
PAPER_EFFECTOR_LIMIT = 32805.0  # V/m, paper section 4.1 (Figure 4)
PAPER_TELEOP_LIMIT = 22806.0  # V/m, paper section 4.1 (Figure 7), Kp,slave = 10000 V/m



@pytest.fixture(autouse=True)
def _no_progress_lines(monkeypatch):
    """Off a terminal, progress lines appear once a run has lasted a few seconds (a machine's
    speed): here never, so that stderr holds only what a test asserts. The test of the lines
    sets the delay to 0."""
    monkeypatch.setattr(cli.output, "LINES_AFTER_S", float("inf"))

# --------------------------------------------------------------------------- independent models


def _side_rows(p: dict, n: int, o: int, g: dict, xd: np.ndarray, vd: np.ndarray) -> dict[int, np.ndarray]:
    """Rows of one fifth-order effector (states i, x3, v3, x5, v5 at offset o) under
    u = Kp (xd − Sp x3) + Kd (vd − Sp v3) − Kf Sf F (model.md section 1)."""
    e = np.eye(n)
    kt, Md, Bd = p["Km"] * p["G"], p["Jm"] * p["G"] ** 2 + p["M3"], p["Bm"] * p["G"] ** 2
    ML, BL, KL = p["M5"] + p["M6"], p["B5"] + p["B6"], p["K5"] + p["Ke"]
    i, x3, v3, x5, v5 = (e[o + k] for k in range(5))
    F = p["K4"] * (x3 - x5) + p["B4"] * (v3 - v5)
    u = g.get("Kp", 0.0) * (xd - p["Sp"] * x3) + g.get("Kd", 0.0) * (vd - p["Sp"] * v3) - g.get("Kf", 0.0) * p["Sf"] * F
    return {
        o: (u - p["R"] * i - kt * v3) / p["L"],
        o + 1: v3,
        o + 2: (kt * i - Bd * v3 - F) / Md,
        o + 3: v5,
        o + 4: (F - BL * v5 - KL * x5) / ML,
    }


def effector5(gains: dict, **over: float) -> np.ndarray:
    """Closed-loop A of the fifth-order effector with x_d = v_d = 0."""
    p = {**TABLE1, **over}
    z = np.zeros(5)
    rows = _side_rows(p, 5, 0, gains, z, z)
    return np.array([rows[k] for k in range(5)])


def effector2(gains: dict, **over: float) -> np.ndarray:
    """Closed-loop A of the second-order effector (model.md section 1, "Reduced effectors"):
    one mass Mt = Md + M5 with damping Bd + B5 + (Km G)²/R, stiffness K5, and the force sensor
    reading F = M5 dv/dt + B5 v + K5 x, which feeds through from u; solved for u here."""
    p = {**TABLE1, **over}
    kt = p["Km"] * p["G"]
    Mt = p["Jm"] * p["G"] ** 2 + p["M3"] + p["M5"]
    Bt = p["Bm"] * p["G"] ** 2 + p["B5"] + kt**2 / p["R"]
    K5, M5, B5 = p["K5"], p["M5"], p["B5"]
    Kp, Kf, Kd = (gains.get(k, 0.0) for k in ("Kp", "Kf", "Kd"))
    # u = −Kp x − Kd v − Kf (M5 a + B5 v + K5 x),  a = (kt/R u − Bt v − K5 x)/Mt
    den = 1.0 + Kf * M5 * kt / (p["R"] * Mt)
    ux = (-Kp - Kf * K5 + Kf * M5 * K5 / Mt) / den
    uv = (-Kd - Kf * B5 + Kf * M5 * Bt / Mt) / den
    return np.array([[0.0, 1.0], [(kt / p["R"] * ux - K5) / Mt, (kt / p["R"] * uv - Bt) / Mt]])


def teleop5(gm: dict, gs: dict, master: dict | None = None, slave: dict | None = None,
            T_to_slave: float = 0.0, T_to_master: float = 0.0) -> np.ndarray:
    """Closed-loop A of two fifth-order effectors under position–position control (model.md
    section 2), each direction a first-order lag T dy/dt = x − y when T > 0. States: master
    i, x3, v3, x5, v5; slave likewise; then the lag outputs (to slave, to master)."""
    pm, ps = {**TABLE1, **(master or {})}, {**TABLE1, **(slave or {})}
    n = 10 + (T_to_slave > 0) + (T_to_master > 0)
    e = np.eye(n)
    rows: dict[int, np.ndarray] = {}
    zi = 10
    sent = {}
    for name, p_o, o_o, T in (("to_slave", pm, 0, T_to_slave), ("to_master", ps, 5, T_to_master)):
        x_o, v_o = p_o["Sp"] * e[o_o + 1], p_o["Sp"] * e[o_o + 2]
        if T > 0:
            rows[zi] = (x_o - e[zi]) / T
            sent[name] = (e[zi], rows[zi])
            zi += 1
        else:
            sent[name] = (x_o, v_o)
    rows.update(_side_rows(pm, n, 0, gm, *sent["to_master"]))
    rows.update(_side_rows(ps, n, 5, gs, *sent["to_slave"]))
    return np.array([rows[k] for k in range(n)])


def assert_same_poles(got: list, want: np.ndarray, rtol: float = 1e-9) -> None:
    """Each wanted pole matched to a distinct computed one within rtol·max(|s|, 1) rad/s."""
    g = [complex(re, im) for re, im in got]
    assert len(g) == len(want)
    scale = max(1.0, float(np.max(np.abs(want))))
    for w in want:
        j = int(np.argmin([abs(x - w) for x in g]))
        assert abs(g[j] - w) <= rtol * scale, (w, g[j])
        g.pop(j)


def unstable(A: np.ndarray) -> int:
    return int(np.sum(np.linalg.eigvals(A).real > 0))


# --------------------------------------------------------------------------- running


def run(argv: list[str], capsys: pytest.CaptureFixture[str], *, warnings_ok: bool = False
        ) -> tuple[int, str, str]:
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    # main() captures the libraries' warnings (the user never sees them): here they stay
    # errors, as everywhere in the tests (pytest.ini)
    assert warnings_ok or cli.LAST_CAPTURED == [], cli.LAST_CAPTURED
    return rc, out, err


def run_json(argv: list, capsys) -> dict:
    rc, out, err = run([*argv, "--json"], capsys)
    assert rc == 0, err
    assert err == ""
    return json.loads(out)  # exactly one JSON document on stdout


# --------------------------------------------------------------------------- analyze


def test_analyze_effector_json_matches_hand_built_loop(capsys) -> None:
    r = run_json(["analyze", DATA / "effector_gains.toml"], capsys)
    gains = {"Kp": 15000.0, "Kf": 0.5, "Kd": 40.0}
    A = effector5(gains, M5=3.0, B5=20.0)
    want = np.linalg.eigvals(A)
    assert r["order"] == 5
    assert_same_poles(r["poles"], want)
    assert r["spectral_abscissa"] == pytest.approx(float(np.max(want.real)), rel=1e-9)
    assert r["stable"] is bool(np.max(want.real) < 0)
    mags = sorted(abs(complex(*p)) for p in r["poles"])
    assert sorted(r["natural_frequency"]) == pytest.approx(mags, rel=1e-12)
    for (re, im), z in zip(r["poles"], r["damping"]):
        assert z == pytest.approx(-re / math.hypot(re, im), rel=1e-12)
    assert r["gains"] == gains
    assert r["units"]["gains"] == {"Kp": "V/m", "Kf": "V/N", "Kd": "V·s/m"}
    assert r["units"]["poles"] == "rad/s" and r["units"]["spectral_abscissa"] == "rad/s"
    assert r["system"]["kind"] == "effector" and r["system"]["order"] == 5
    assert r["system"]["params_changed"] == {"M5": 3.0, "B5": 20.0}
    # model.md section 1: states i, x3, v3, x5, v5
    assert r["states"] == [
        {"name": "i", "unit": "A"}, {"name": "x3", "unit": "m"}, {"name": "v3", "unit": "m/s"},
        {"name": "x5", "unit": "m"}, {"name": "v5", "unit": "m/s"},
    ]
    assert r["algebraic"] == []


def test_analyze_second_order_descriptor(capsys) -> None:
    r = run_json(["analyze", DATA / "effector2.toml"], capsys)
    want = np.linalg.eigvals(effector2({"Kp": 5000.0, "Kf": 0.2, "Kd": 20.0}))
    assert r["order"] == 2
    assert_same_poles(r["poles"], want)
    assert r["stable"] is bool(np.max(want.real) < 0)
    assert [s["name"] for s in r["states"]] == ["x", "v"]
    assert r["algebraic"] == [{"name": "u", "unit": "V"}]


def test_analyze_teleoperator_with_lags(capsys) -> None:
    r = run_json(["analyze", DATA / "teleop_lag.toml"], capsys)
    A = teleop5({"Kp": 5000.0, "Kd": 10.0}, {"Kp": 5000.0, "Kf": 0.1}, master={"M5": 3.0},
                T_to_slave=0.002, T_to_master=0.001)
    want = np.linalg.eigvals(A)
    assert r["order"] == 12  # paper section 5: "each delay adds another order", 10 -> 12
    assert_same_poles(r["poles"], want)
    assert r["stable"] is bool(np.max(want.real) < 0)
    assert r["spectral_abscissa"] == pytest.approx(float(np.max(want.real)), rel=1e-9)
    ch = r["system"]["channel"]
    assert ch["to_slave"] == {"model": "lag", "T": 0.002}
    assert ch["to_master"] == {"model": "lag", "T": 0.001}
    assert r["system"]["params_changed"] == {"master": {"M5": 3.0}, "slave": {}}
    assert r["gains"]["slave.Kd"] == 0.0  # missing gains are 0


def test_analyze_text_has_units(capsys) -> None:
    rc, out, err = run(["analyze", DATA / "effector_gains.toml"], capsys)
    assert rc == 0 and err == ""
    assert "Kp = 15000 V/m" in out and "Kf = 0.5 V/N" in out and "Kd = 40 V·s/m" in out
    assert "M5 = 3 kg" in out
    assert "spectral abscissa:" in out and "rad/s" in out
    assert "stable:      yes" in out
    # one table row per pole
    rows = [ln for ln in out.splitlines() if ln.strip() and ln.split()[0].lstrip("-")[:1].isdigit()]
    assert len(rows) == 5


# --------------------------------------------------------------------------- locus


def test_locus_effector_paper_limit(capsys) -> None:
    r = run_json(["locus", DATA / "effector5.toml"], capsys)  # [locus] vary = "Kp"
    assert r["vary"] == "Kp" and r["unit"] == "V/m"
    assert r["range"] == [0.0, None]
    assert len(r["crossings"]) == 1
    c = r["crossings"][0]
    # The paper's 32805 V/m is given to the volt per metre.
    assert c["gain"] == pytest.approx(PAPER_EFFECTOR_LIMIT, abs=1.0)
    assert c["direction"] == "unstable" and c["method"] == "exact"
    k, w = c["gain"], c["omega"]
    # Independent: the hand-built loop is stable just below and unstable just above,
    # with a pole at j·omega at the crossing.
    assert unstable(effector5({"Kp": k * (1 - 1e-8)})) == 0
    assert unstable(effector5({"Kp": k * (1 + 1e-8)})) == 2
    ev = np.linalg.eigvals(effector5({"Kp": k}))
    assert np.min(np.abs(ev - 1j * w)) <= 1e-6 * w
    assert r["stable_intervals"] == [[0.0, k]]
    assert isinstance(r["n_points"], int) and r["n_points"] > 10
    assert r["fixed_gains"] == {"Kf": 0.0, "Kd": 0.0}


def test_locus_teleoperator_paper_limit_and_sum_rule(capsys) -> None:
    eff = run_json(["locus", DATA / "effector5.toml"], capsys)["crossings"][0]["gain"]
    r = run_json(["locus", DATA / "teleop.toml", "--vary", "master.Kp"], capsys)
    assert r["vary"] == "master.Kp"
    (c,) = r["crossings"]
    assert c["gain"] == pytest.approx(PAPER_TELEOP_LIMIT, abs=1.0)
    # "the position gains add": Kp,master + Kp,slave at the limit equals the effector's limit.
    assert c["gain"] + 10000.0 == pytest.approx(eff, rel=1e-9)
    k = c["gain"]
    assert unstable(teleop5({"Kp": k * (1 - 1e-8)}, {"Kp": 1e4})) == 0
    assert unstable(teleop5({"Kp": k * (1 + 1e-8)}, {"Kp": 1e4})) == 2
    assert r["fixed_gains"]["slave.Kp"] == 1e4 and "master.Kp" not in r["fixed_gains"]


def test_locus_tied_gain(capsys) -> None:
    # 'Kp' on a teleoperator ties master and slave: by the sum rule the limit is half the
    # effector's; checked on the hand-built loop with both gains equal.
    r = run_json(["locus", DATA / "teleop.toml", "--vary", "Kp"], capsys)
    k = r["crossings"][0]["gain"]
    assert unstable(teleop5({"Kp": k * (1 - 1e-8)}, {"Kp": k * (1 - 1e-8)})) == 0
    assert unstable(teleop5({"Kp": k * (1 + 1e-8)}, {"Kp": k * (1 + 1e-8)})) == 2
    assert "master.Kp" not in r["fixed_gains"] and "slave.Kp" not in r["fixed_gains"]


def test_locus_parameter_crossings_directions(capsys) -> None:
    r = run_json(["locus", DATA / "teleop_lag.toml", "--vary", "slave.Ke", "--to", "1e7"], capsys)
    assert r["unit"] == "N/m" and r["range"] == [0.0, 1e7]
    assert r["crossings"], "the lagged loop is unstable at Ke = 0 and must cross somewhere"

    def count(ke: float) -> int:
        return unstable(teleop5({"Kp": 5000.0, "Kd": 10.0}, {"Kp": 5000.0, "Kf": 0.1},
                                master={"M5": 3.0}, slave={"Ke": ke},
                                T_to_slave=0.002, T_to_master=0.001))

    for c in r["crossings"]:
        k = c["gain"]
        before, after = count(k * (1 - 1e-7)), count(k * (1 + 1e-7))
        assert (after > before) == (c["direction"] == "unstable"), c
        assert abs(after - before) == 2 if c["omega"] else 1
    for lo, hi in r["stable_intervals"]:
        mid = math.sqrt(lo * hi) if lo > 0 else hi / 2
        assert count(mid) == 0


def test_locus_range_options(capsys, tmp_path) -> None:
    r = run_json(["locus", DATA / "effector5.toml", "--to", "2e4"], capsys)
    assert r["range"] == [0.0, 2e4] and r["crossings"] == [] and r["stable_intervals"] == [[0.0, 2e4]]
    r = run_json(["locus", DATA / "effector5.toml", "--vary", "Kp", "--from", "1e3", "--to", "inf"], capsys)
    assert r["range"] == [1e3, None] and len(r["crossings"]) == 1
    # The file's range applies when --vary names the same quantity, not another one.
    f = tmp_path / "ranged.toml"
    f.write_text('[system]\nkind = "effector"\n[locus]\nvary = "Kp"\nfrom = 100.0\nto = 2e4\n')
    assert run_json(["locus", f, "--vary", "Kp"], capsys)["range"] == [100.0, 2e4]
    assert run_json(["locus", f, "--vary", "Kd"], capsys)["range"] == [0.0, None]
    assert run_json(["locus", f, "--to", "3e4"], capsys)["range"] == [100.0, 3e4]


def test_locus_text_output(capsys) -> None:
    rc, out, err = run(["locus", DATA / "effector5.toml"], capsys)
    assert rc == 0 and err == ""
    assert "Kp = 32805.69" in out and "V/m" in out
    assert "rad/s" in out and "becomes unstable" in out
    assert "stable for Kp in:" in out and "[0, 32805.69" in out
    rc, out, _ = run(["locus", DATA / "effector5.toml", "--to", "2e4"], capsys)
    assert "none in the range" in out


def test_locus_json_schema(capsys) -> None:
    r = run_json(["locus", DATA / "teleop.toml"], capsys)
    for key in ("vary", "unit", "crossings", "stable_intervals", "n_points", "range", "zeros"):
        assert key in r
    for c in r["crossings"]:
        assert set(c) == {"gain", "omega", "direction", "method"}
        assert c["direction"] in ("unstable", "stable")
        assert isinstance(c["gain"], float) and (c["omega"] is None or isinstance(c["omega"], float))
    for iv in r["stable_intervals"]:
        assert len(iv) == 2 and isinstance(iv[0], float) and (iv[1] is None or iv[1] > iv[0])


def test_locus_json_carries_the_branches_to_replot(capsys) -> None:
    # every branch point is a pole of the hand-written tenth-order model (model.md section 2)
    # at that value of master.Kp: eigenvalues of a matrix with entries up to ~1e8 and poles up
    # to ~1e4 rad/s, so 1e-7 relative to the largest pole covers LAPACK's backward error
    r = run_json(["locus", DATA / "teleop.toml", "--to", "4e4"], capsys)
    values, branches = r["values"], r["branches"]
    assert len(values) == r["n_points"] and values == sorted(values)
    assert len(branches) == 10 and all(len(b) == len(values) for b in branches)
    assert r["units"]["values"] == "V/m" and r["units"]["branches"] == "rad/s"
    for k in range(0, len(values), max(1, len(values) // 7)):
        want = np.linalg.eigvals(teleop5({"Kp": values[k]}, {"Kp": 1e4}))
        assert_same_poles([b[k] for b in branches], want, rtol=1e-7)
    assert [b[0] for b in branches] == r["start_poles"]


def test_tied_gains_read_as_tied_with_and_without_an_exact_delay(tmp_path, capsys) -> None:
    # a bare Kp of a teleoperator sets master.Kp = slave.Kp: labelled so, never as a sum
    delay = _write(tmp_path, "delay.toml", TELEOP_KP.replace("10000.0", "3000.0")
                   + '[channel]\nmodel = "delay"\nT = 0.002\n')
    for f, argv in ((DATA / "teleop.toml", []), (delay, ["--from", "100", "--to", "1e4"])):
        r = run_json(["locus", f, "--vary", "Kp", *argv], capsys)
        assert r["vary"] == "Kp" and r["tied"] == ["master.Kp", "slave.Kp"], f
        assert r["crossings"] and "master.Kp" not in r["fixed_gains"]
        rc, out, err = run(["locus", f, "--vary", "Kp", *argv], capsys)
        assert rc == 0 and "Kp+" not in out and "tied: master.Kp = slave.Kp" in out
        assert "\n  Kp = " in out
    r = run_json(["locus", DATA / "teleop.toml"], capsys)  # one gain: nothing tied
    assert r["vary"] == "master.Kp" and r["tied"] is None


# --------------------------------------------------------------------------- reproduce


def _fake_report(monkeypatch) -> list[str]:
    calls: list[str] = []

    def write_reproduction(out_dir: Path) -> list[Path]:
        calls.append(str(out_dir))
        (out_dir / "figs").mkdir()
        a, b = out_dir / "figs" / "fig4A.png", out_dir / "report.md"
        a.write_bytes(b"png")
        b.write_text(f"run {len(calls)}\n")
        return [a, b]

    mod = types.ModuleType("teleop_design.paper.report")
    mod.write_reproduction = write_reproduction  # type: ignore[attr-defined]
    mod.reproduction_files = lambda: ("figs/fig4A.png", "report.md")  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "teleop_design.paper.report", mod)
    return calls


def _leftovers(d: Path) -> list[Path]:
    return [p for p in d.iterdir() if p.name.startswith(".teleop-design-") and p.is_dir()]


def test_reproduce_writes_and_rewrites_its_outputs(capsys, monkeypatch, tmp_path) -> None:
    calls = _fake_report(monkeypatch)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "reproduce-out").mkdir()
    (tmp_path / "reproduce-out" / "notes.txt").write_text("mine")
    rc, out, err = run(["reproduce"], capsys)  # default --out reproduce-out
    assert rc == 0 and err == ""
    d = tmp_path / "reproduce-out"
    assert (d / "figs" / "fig4A.png").read_bytes() == b"png"
    assert (d / "report.md").read_text() == "run 1\n"
    assert str(Path("reproduce-out") / "report.md") in out
    rc, out, err = run(["reproduce", "--out", "reproduce-out"], capsys)
    assert rc == 0 and (d / "report.md").read_text() == "run 2\n"  # our own output overwritten
    assert (d / "notes.txt").read_text() == "mine"  # the user's file untouched
    assert _leftovers(d) == [] and len(calls) == 2


def test_reproduce_never_overwrites_a_users_file(capsys, monkeypatch, tmp_path) -> None:
    calls = _fake_report(monkeypatch)
    d = tmp_path / "out"
    d.mkdir()
    (d / "report.md").write_text("the user's report")
    rc, out, err = run(["reproduce", "--out", d], capsys)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and str(d / "report.md") in err and "--out" in err
    assert (d / "report.md").read_text() == "the user's report"
    assert not (d / "figs").exists() and _leftovers(d) == []
    assert calls == []  # refused before computing anything

# --------------------------------------------------------------------------- bad input


def _bad_files(tmp: Path) -> dict[str, Path]:
    files = {
        "latin1": b'title = "M\xfcller"\n[system]\nkind = "effector"\n',
        "malformed": b"[system\nkind = 1\n",
        "unknown": b'[system]\nkind = "effector"\n[params]\nK44 = 1.0\n',
        "invalid": b'[system]\nkind = "effector"\n[params]\nM5 = -2.0\n',
        "chan": b'[system]\nkind = "effector"\n[channel]\nmodel = "lag"\nT = 0.001\n',
        "novary": b'[system]\nkind = "effector"\n',
        "badvary": b'[system]\nkind = "effector"\n[locus]\nvary = "Kq"\n',
        "delay": b'[system]\nkind = "teleoperator"\n[channel]\nmodel = "delay"\nT = 0.001\n',
    }
    out = {}
    for name, data in files.items():
        p = tmp / f"{name}.toml"
        p.write_bytes(data)
        out[name] = p
    (tmp / "plotfile.txt").write_text("")
    return out


E5 = DATA / "effector5.toml"
TELE = DATA / "teleop.toml"

# (argv with {tmp} and {name} placeholders, substrings the one stderr line must hold)
BAD = [
    (["analyze", "{tmp}/nope.toml"], ["{tmp}/nope.toml", "no such file"]),
    (["analyze", "{tmp}"], ["{tmp}", "is a directory"]),
    (["analyze", "{latin1}"], ["{latin1}", "not UTF-8"]),
    (["analyze", "{malformed}"], ["{malformed}", "not valid TOML", "line 1"]),
    (["analyze", "{unknown}"], ["{unknown}", "params.K44", "did you mean 'K4'"]),
    (["analyze", "{invalid}"], ["{invalid}", "params.M5", "non-negative"]),
    (["analyze", "{chan}"], ["{chan}", ": channel:", "no channel"]),
    # an exact delay has endless crossings as a gain grows: the range must be finite
    (["locus", "{delay}", "--vary", "master.Kp"], ["{delay}", "--to", "finite"]),
    (["locus", "{tmp}/nope.toml", "--vary", "Kp"], ["nope.toml", "no such file"]),
    (["locus", "{unknown}", "--vary", "Kp"], ["{unknown}", "params.K44"]),
    (["locus", E5, "--vary", "Kq"], [E5, "--vary", "cannot vary 'Kq'"]),
    (["locus", E5, "--vary", "kp"], [E5, "--vary", "did you mean 'Kp'"]),
    (["locus", E5, "--vary", "master.Kp"], [E5, "--vary", "no master or slave side"]),
    (["locus", TELE, "--vary", "mastr.Kp"], [TELE, "--vary", "did you mean 'master.Kp'"]),
    (["locus", "{novary}"], ["{novary}", "--vary", "[locus]"]),
    (["locus", "{badvary}"], ["{badvary}", "locus.vary", "cannot vary"]),
    (["locus", E5, "--from", "5", "--to", "1"], [E5, "--to", "from < to"]),
    (["locus", E5, "--from", "inf"], [E5, "--from", "from < to"]),
    (["locus", E5, "--from", "abc"], [E5, "--from", "must be a number"]),
    (["locus", E5, "--to", "nan"], [E5, "--to", "must be a number"]),
    (["locus", E5, "--to", "1e4x"], [E5, "--to", "'1e4x'"]),
    (["locus", E5, "--vary", "K4", "--from", "-1"], [E5, "--from", "cannot be negative"]),
    (["locus", E5, "--plot", "{tmp}/missing/dir/locus.png"], ["locus.png", "--plot", "does not exist"]),
    (["locus", E5, "--plot", "{tmp}/locus.jpg"], ["locus.jpg", "--plot", ".png"]),
    (["locus", E5, "--plot", "{tmp}/locus"], ["--plot", "suffix"]),
    (["reproduce", "--out", "{tmp}/plotfile.txt"], ["plotfile.txt", "--out", "not a directory"]),
    (["analyze"], ["PROBLEM.toml", "required"]),
    (["analyze", E5, "--jsn"], ["unrecognized arguments", "--jsn"]),
    (["locus", E5, "--from"], ["--from", "expected one argument"]),
    (["frobnicate"], ["invalid choice", "frobnicate"]),
    ([], ["required", "COMMAND"]),
]


@pytest.mark.parametrize("argv, words", BAD, ids=[" ".join(map(str, a))[:60] for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(argv, words, capsys, tmp_path) -> None:
    names = {k: str(v) for k, v in _bad_files(tmp_path).items()}
    names["tmp"] = str(tmp_path)

    def fill(x) -> str:
        return str(x).format(**names)

    rc, out, err = run([fill(a) for a in argv], capsys)
    assert rc == 2
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith("teleop-design: error: ")
    assert "Traceback" not in err
    for w in words:
        assert fill(w) in err, (w, err)


def test_unexpected_exception_is_an_internal_error_with_status_3(monkeypatch, capsys) -> None:
    def broken(problem):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli.analyze, "analyze_report", broken)
    rc, out, err = run(["analyze", E5], capsys)
    assert (rc, out) == (3, "")  # never 1: that is "recommended but not verified"
    assert err == ("teleop-design: internal error: ZeroDivisionError: a bug "
                   "(run with --debug for the traceback)\n")
    for argv in (["--debug", "analyze", E5], ["analyze", E5, "--debug"]):
        rc, out, err = run(argv, capsys)
        assert rc == 3 and "Traceback" in err and "in broken" in err
        assert err.splitlines()[-1] == "teleop-design: internal error: ZeroDivisionError: a bug"


def test_keyboard_interrupt_exits_130_saying_so(monkeypatch, capsys) -> None:
    def interrupted(path):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.problem, "load_problem", interrupted)
    rc, out, err = run(["analyze", E5], capsys)
    assert (rc, out, err) == (130, "", "teleop-design: interrupted\n")


def test_a_ctrl_c_that_a_solver_swallowed_still_ends_the_command(monkeypatch, capsys) -> None:
    # a compiled solver (CasADi) catches the KeyboardInterrupt raised inside it and goes on:
    # the command still ends as interrupted, with none of its output
    import os
    import signal

    real = cli.analyze.analyze_report
    delivered = []

    def swallowed(problem):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            signal.pthread_sigmask(signal.SIG_BLOCK, [])  # a call: the handler runs here
        except KeyboardInterrupt:
            delivered.append(True)  # and is swallowed, as CasADi does
        return real(problem)

    monkeypatch.setattr(cli.analyze, "analyze_report", swallowed)
    rc, out, err = run(["analyze", E5], capsys)
    assert delivered == [True]
    assert (rc, out, err) == (130, "", "teleop-design: interrupted\n")


def test_interrupted_late_import_is_an_interruption_not_an_internal_error(monkeypatch,
                                                                          capsys) -> None:
    # a module imported inside a command (CasADi for design) whose initialisation Ctrl-C cuts:
    # pybind11 raises ImportError from the KeyboardInterrupt
    def late_import(path):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli.problem, "load_problem", late_import)
    rc, out, err = run(["analyze", E5], capsys)
    assert (rc, out, err) == (130, "", "teleop-design: interrupted\n")

    def unrelated(path):  # an ImportError of its own stays an internal error
        raise ImportError("No module named 'casadi'")

    monkeypatch.setattr(cli.problem, "load_problem", unrelated)
    rc, out, err = run(["analyze", E5], capsys)
    assert rc == 3 and "ImportError" in err


_PATCHED_IMPORT = """
import builtins, runpy, sys
real = builtins.__import__
def fake(name, *args, **kw):
    if name == {name!r}:
        if {as_import_error!r}:
            # what pybind11 raises when Ctrl-C lands in an extension module's initialisation
            # (scipy.optimize._highspy._core): seen on a CI machine
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as exc:
                raise ImportError("initialization failed") from exc
        raise KeyboardInterrupt
    return real(name, *args, **kw)
builtins.__import__ = fake
sys.argv = ["teleop-design", "analyze", {problem!r}]
runpy.run_module("teleop_design", run_name="__main__")
"""


@pytest.mark.parametrize("as_import_error", [False, True], ids=["KeyboardInterrupt", "ImportError"])
@pytest.mark.parametrize("module", ["dataclasses", "numpy", "scipy.linalg", "scipy.optimize"])
def test_interrupt_while_the_command_loads(module, as_import_error) -> None:
    # Ctrl-C during the first second lands in the imports of numpy and scipy (cli.py's)
    code = _PATCHED_IMPORT.format(name=module, problem=str(E5), as_import_error=as_import_error)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert (res.returncode, res.stdout, res.stderr) == (130, "", "teleop-design: interrupted\n")


_SIGNAL_AFTER = """
import os, signal, sys
sys.argv = ["teleop-design", "design", "--points", "5"]
# a SIGINT (Ctrl-C) after {delay} s of this process's CPU time (CPU time, so that a loaded
# machine does not move where it lands), handled by whatever SIGINT handler is in place then
signal.signal(signal.SIGVTALRM, lambda *_: os.kill(os.getpid(), signal.SIGINT))
signal.setitimer(signal.ITIMER_VIRTUAL, {delay})
from teleop_design.cli import main  # as the installed script does
sys.exit(main())
"""


@pytest.mark.parametrize("delay", [0.1, 0.2, 0.4, 0.8, 1.5, 3.0])
def test_ctrl_c_at_any_moment_is_an_interruption(delay) -> None:
    # Wherever the interrupt lands (in the imports, in the analysis, inside IPOPT, where CasADi
    # swallows it: kept by _interrupt.kept_interrupt), the outcome is the same line and status; the imports take about 0.5 s of CPU, the design (CasADi/IPOPT) tens of
    # seconds. (Not covered: the interpreter's start-up, the script's own lines and Python's
    # lookup of the module teleop_design.cli before its first line runs: the first ~0.05 s.)
    code = _SIGNAL_AFTER.format(delay=delay)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    # a run past LINES_AFTER_S of wall time (a loaded machine) has written its progress lines
    # to stderr before the interrupt: they are the run's, not the interrupt's
    err = "".join(line for line in res.stderr.splitlines(keepends=True)
                  if not line.startswith("design (nlp): "))
    assert (res.returncode, res.stdout, err) == (130, "", "teleop-design: interrupted\n"), \
        res.stderr[-2000:]


def test_warnings_never_precede_the_error_line(monkeypatch, capsys) -> None:
    import warnings

    def noisy(problem):
        warnings.warn("overflow encountered in matmul", RuntimeWarning, stacklevel=1)
        sys.stderr.write('CasADi - WARNING("nlp_g failed: NaN detected")\n')
        raise ProblemFileError(problem.source, "gains", "cannot be analysed")

    monkeypatch.setattr(cli.analyze, "analyze_report", noisy)
    rc, out, err = run(["analyze", E5], capsys, warnings_ok=True)
    assert rc == 2 and err == f"teleop-design: error: {E5}: gains: cannot be analysed\n"
    assert any("overflow" in w for w in cli.LAST_CAPTURED)
    assert any("CasADi" in w for w in cli.LAST_CAPTURED)
    rc, out, err = run(["--debug", "analyze", E5], capsys, warnings_ok=True)  # --debug shows them
    assert rc == 2 and "CasADi" in err and "overflow" in err


@pytest.mark.parametrize("exc_key, file_text, want", [
    ("slave.Km", "", "params.slave.Km"),
    ("slave.Km", "[params.slave]\nKm = 0.06\n", "params.slave.Km"),
    ("slave.Km", "[params]\nKm = 0.06\n", "params.Km"),  # the file sets it for both sides
    ("master.Kp", "", "gains.master.Kp"),
    ("channel.T", "", "channel.T"),
])
def test_an_error_inside_the_analyses_names_the_file_key(exc_key, file_text, want, monkeypatch,
                                                         capsys, tmp_path) -> None:
    from teleop_design.errors import ModelError, RequestError

    f = tmp_path / "p.toml"
    f.write_text('[system]\nkind = "teleoperator"\n' + file_text, encoding="utf-8")
    for cls in (ModelError, RequestError):
        def failing(system, gains, cls=cls):
            raise cls("is singular at these values", key=exc_key)

        monkeypatch.setattr(cli.analyze, "criteria", failing)
        rc, out, err = run(["analyze", f], capsys)
        assert rc == 2 and out == ""
        assert err == f"teleop-design: error: {f}: {want}: is singular at these values\n", cls


def test_a_fifo_device_or_huge_file_is_refused_without_blocking(tmp_path) -> None:
    import os

    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (2 << 20))
    for f, words in ((fifo, "FIFO"), ("/dev/zero", "device"), (big, "larger")):
        res = subprocess.run([sys.executable, "-m", "teleop_design", "analyze", str(f)],
                             capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert res.returncode == 2 and res.stdout == ""
        assert res.stderr.count("\n") == 1 and str(f) in res.stderr and words in res.stderr


# --------------------------------------------------------------------------- help and version


def test_help_and_version(capsys) -> None:
    rc, out, _ = run(["--help"], capsys)
    assert rc == 0
    for word in ("analyze", "locus", "reproduce", "examples:", "V/m"):
        assert word in out
    rc, out, _ = run(["locus", "--help"], capsys)
    assert rc == 0 and "--vary" in out and "--plot" in out and "example" in out
    rc, out, _ = run(["--version"], capsys)
    assert rc == 0 and out.strip() == f"teleop-design {teleop_design.__version__}"


# --------------------------------------------------------------------------- installed command


def _script(*args: str) -> subprocess.CompletedProcess[str]:
    assert SCRIPT.exists(), f"the console script is not installed next to {sys.executable}"
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=60)


def test_installed_script_analyze_json() -> None:
    res = _script("analyze", str(DATA / "effector_gains.toml"), "--json")
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout)
    want = np.linalg.eigvals(effector5({"Kp": 15000.0, "Kf": 0.5, "Kd": 40.0}, M5=3.0, B5=20.0))
    assert_same_poles(r["poles"], want)


def test_installed_script_bad_input() -> None:
    res = _script("locus", str(E5), "--vary", "Kq")
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "--vary" in res.stderr and "Traceback" not in res.stderr


def test_python_dash_m() -> None:
    res = subprocess.run(
        [sys.executable, "-m", "teleop_design", "--version"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and teleop_design.__version__ in res.stdout


# --------------------------------------------------------------------------- plots


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG\r\n\x1a\n"), (".svg", b"<?xml")])
def test_locus_plot_writes_file(suffix, magic, capsys, tmp_path) -> None:
    f = tmp_path / f"locus{suffix}"
    f.write_bytes(b"old")  # not written by teleop-design: never overwritten
    rc, out, err = run(["locus", E5, "--plot", f], capsys)
    assert rc == 2 and "--plot" in err and "not written by teleop-design" in err
    assert f.read_bytes() == b"old"
    f.unlink()
    r = run_json(["locus", E5, "--plot", f], capsys)
    assert r["plot"] == str(f)
    assert f.read_bytes().startswith(magic)
    rc, out, err = run(["locus", E5, "--plot", f], capsys)  # its own output: rewritten
    assert rc == 0 and f"plot written: {f}" in out
    assert f.name in (tmp_path / cli.files.MANIFEST).read_text()


def test_outputs_never_overwrite_the_input_or_a_link(monkeypatch, capsys, tmp_path) -> None:
    import shutil

    import teleop_design.synthesis.front as front

    def never(*args, **kw):
        raise AssertionError("computed before checking the output names")

    monkeypatch.setattr(front, "pareto_front", never)
    p = tmp_path / "P.toml"
    shutil.copy(ROOT / "problems" / "design_default.toml", p)
    before = p.read_bytes()
    rc, out, err = run(["pareto", p, "--csv", p], capsys)
    assert rc == 2 and "problem file" in err and "--csv" in err and p.read_bytes() == before
    (tmp_path / cli.files.MANIFEST).write_text("P.toml\n")  # even when listed as an output
    rc, out, err = run(["pareto", p, "--csv", tmp_path / "." / "P.toml"], capsys)
    assert rc == 2 and p.read_bytes() == before
    # a dangling symbolic link named like an output is the user's: refused, not replaced
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "report.md").symlink_to(tmp_path / "nowhere")
    rc, out, err = run(["reproduce", "--out", tmp_path / "out"], capsys)
    assert rc == 2 and "symbolic link" in err
    assert (tmp_path / "out" / "report.md").is_symlink()
    # design --report checks every name it may write (a locus per variable) before computing
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "locus_Kp.png").write_bytes(b"mine")
    rc, out, err = run(["design", p, "--report", tmp_path / "rep"], capsys)
    assert rc == 2 and "locus_Kp.png" in err and "--report" in err


# --------------------------------------------------------------------------- criteria, delays


def _write(tmp_path, name: str, text: str):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


TELEOP_KP = '[system]\nkind = "teleoperator"\n[gains.master]\nKp = 10000.0\n[gains.slave]\nKp = 10000.0\n'


def test_analyze_metrics_and_margins(capsys) -> None:
    r = run_json(["analyze", DATA / "teleop.toml"], capsys)
    # Closed form (model.md section 3; derived in the reproduction report): at zero frequency
    # with equal gains the path handle -> fixed slave load is K4, c·Kp and K4 in series, in
    # parallel with the master's load spring K5; c = Km·G/R is the servo's force per volt.
    Km, G, R, K4, K5 = 51.9e-3, 108.7, 0.955, 2.83e5, 113.2  # Table 1
    c = Km * G / R
    k_is = K5 + 1.0 / (2.0 / K4 + 1.0 / (c * 1e4))
    assert r["metrics"]["intersystem_stiffness"] == pytest.approx(k_is, rel=1e-9)
    assert set(r["metrics"]["free_space"]) == {"stiffness", "drag", "mass"}
    # null with no search bound: no Ke destabilizes (exact over Ke >= 0)
    assert r["metrics"]["critical_Ke"] == {"value": None, "searched_to": None}
    m = r["margins"]
    # paper section 4.1: master.Kp limit 22806 V/m at slave.Kp = 10000 V/m (margin 2.2806)
    assert m["gain_margins"]["master.Kp"]["value"] == pytest.approx(2.2806, abs=1e-4)
    assert m["gain_margins"]["master.Kp"]["searched_to"] is None  # delay-free: exact
    # the sum rule: all gains scaled together reach the effector's 32805.69 V/m in sum
    assert m["common_gain_margin"]["value"] == pytest.approx(32805.69 / 2e4, rel=1e-6)
    assert m["delay_margin"]["value"] > 0 and m["delay_margin"]["searched_to"] is None
    assert r["units"]["metrics"]["intersystem_stiffness"] == "N/m"
    assert r["units"]["margins"]["delay_margin"] == "s"


def test_analyze_tells_unbounded_from_none_found_up_to_the_search(tmp_path, capsys) -> None:
    # Under 2 ms of delay each way the tied Kp loses stability at 4018.59 V/m per side (the
    # delay locus of test_tied_gains...): at Kp = 500 V/m, four times is 2000 V/m, so no
    # crossing lies in the searched range: "none found up to 4x" (not "unbounded"), and the
    # locus along master.Kp over that range agrees (no crossing).
    f = _write(tmp_path, "d.toml", TELEOP_KP.replace("10000.0", "500.0")
               + '[channel]\nmodel = "delay"\nT = 0.002\n')
    r = run_json(["analyze", f], capsys)
    gm = r["margins"]["gain_margins"]
    assert gm["master.Kp"] == {"value": None, "searched_to": 4.0}
    assert r["margins"]["delay_margin"]["searched_to"] is None  # the delay margin is exact
    loc = run_json(["locus", f, "--vary", "master.Kp", "--from", "0", "--to", "2000"], capsys)
    assert loc["crossings"] == []
    rc, out, err = run(["analyze", f], capsys)
    assert rc == 0 and "gain margin master.Kp  none found up to 4× (searched)" in out
    # delay-free: exact, so the same wording never appears
    rc, out, err = run(["analyze", DATA / "teleop.toml"], capsys)
    assert rc == 0 and "searched" not in out


def test_analyze_exact_delay_matches_high_order_pade(tmp_path, capsys) -> None:
    delay = _write(tmp_path, "delay.toml", TELEOP_KP.replace("10000.0", "3000.0")
                   + '[channel]\nmodel = "delay"\nT = 0.001\n')
    pade = _write(tmp_path, "pade.toml", TELEOP_KP.replace("10000.0", "3000.0")
                  + '[channel]\nmodel = "pade"\nT = 0.001\norder = 10\n')
    rd = run_json(["analyze", delay], capsys)
    rp = run_json(["analyze", pade], capsys)
    assert rd["delay"] is True and rp["delay"] is False
    assert rd["order"] == 10
    # A [10/10] Padé model of a 1 ms delay is accurate to ~1e-10 at these frequencies: the
    # rightmost roots of the exact delay system must be its rightmost poles.
    assert rd["spectral_abscissa"] == pytest.approx(rp["spectral_abscissa"], rel=1e-6)
    assert rd["stable"] == rp["stable"]


def test_locus_exact_delay_crossing_matches_pade(tmp_path, capsys) -> None:
    body = TELEOP_KP + "[channel]\nT = 0.001\n"
    delay = _write(tmp_path, "delay.toml", body + 'model = "delay"\n')
    pade = _write(tmp_path, "pade.toml", body + 'model = "pade"\norder = 10\n')
    rd = run_json(["locus", delay, "--vary", "Kp", "--from", "100", "--to", "3e4"], capsys)
    rp = run_json(["locus", pade, "--vary", "Kp", "--from", "100", "--to", "3e4"], capsys)
    first_d = rd["crossings"][0]
    first_p = rp["crossings"][0]
    assert first_d["direction"] == first_p["direction"] == "unstable"
    assert first_d["gain"] == pytest.approx(first_p["gain"], rel=1e-6)
    assert first_d["omega"] == pytest.approx(first_p["omega"], rel=1e-6)


def test_impedance_json_and_plot(tmp_path, capsys) -> None:
    plot = tmp_path / "imp.png"
    r = run_json(["impedance", DATA / "teleop.toml", "--plot", plot], capsys)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert r["units"]["Z"] == "N/m" and r["units"]["h22"] == "m/(N·s)"
    assert r["ideal"] == {"h11": 0.0, "h12": 1.0, "h21": -1.0, "h22": 0.0}
    # the lowest frequency's |Z| approaches the free-space spring k_fs of `analyze`
    a = run_json(["analyze", DATA / "teleop.toml"], capsys)
    z0 = abs(complex(*r["Z"][0]))
    assert z0 == pytest.approx(a["metrics"]["free_space"]["stiffness"], rel=1e-2)
    assert isinstance(r["llewellyn"]["holds"], bool)


def _eta(r: dict) -> np.ndarray:
    """Llewellyn's eta from the JSON's own hybrid parameters (not from llewellyn())."""
    h = {k: np.array([complex(*x) for x in r[k]]) for k in ("h11", "h12", "h21", "h22")}
    p = h["h12"] * h["h21"]
    return (2 * h["h11"].real * h["h22"].real - p.real) / np.abs(p)


def test_impedance_over_a_frequency_range(capsys) -> None:
    r = run_json(["impedance", DATA / "teleop.toml", "--omega", "10", "1e3"], capsys)
    w = np.array(r["omega"])
    assert w[0] == pytest.approx(10.0, rel=1e-12) and w[-1] == pytest.approx(1e3, rel=1e-12)
    assert np.all(np.diff(w) > 0) and r["llewellyn"]["omega_range"] == [10.0, 1000.0]
    # the verdict's minimum is the hybrid parameters' minimum over the grid, or below it (a
    # refined minimum): the grid of 400 points resolves eta to ~1e-3 relative
    eta = _eta(r)
    assert r["llewellyn"]["worst_value"] <= eta.min() * (1 + 1e-9)
    assert r["llewellyn"]["worst_value"] == pytest.approx(eta.min(), rel=1e-3)
    rc, out, err = run(["impedance", DATA / "teleop.toml", "--omega", "10", "1e3"], capsys)
    assert rc == 0 and "over [10, 1000] rad/s" in out


@pytest.mark.parametrize("lo, hi, words", [
    ("1e3", "10", "0 < MIN < MAX"), ("0", "10", "0 < MIN < MAX"), ("-1", "10", "0 < MIN"),
    ("1", "inf", "< inf"), ("1", "ten", "must be a number"),
])
def test_impedance_bad_omega_is_exit_2_naming_it(lo, hi, words, capsys) -> None:
    rc, out, err = run(["impedance", DATA / "teleop.toml", "--omega", lo, hi], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "--omega" in err and words in err, err


def test_llewellyn_borderline_is_said(capsys) -> None:
    # the paper's gains: eta -> 1 from above as omega -> 0 (test_twoport's statement, seen here
    # in the JSON's own hybrid parameters: eta - 1 is ~1e-9 at the lowest frequency, growing
    # from there), so the verdict "holds" is borderline on two counts
    r = run_json(["impedance", DATA / "teleop.toml"], capsys)
    eta = _eta(r)
    assert 0 <= eta[0] - 1 < 1e-6 and eta[1] > eta[0] and int(np.argmin(eta)) == 0
    ll = r["llewellyn"]
    assert ll["holds"] is True and ll["worst_condition"] == "eta" and ll["borderline"] is True
    reasons = " ".join(ll["borderline_reasons"])
    assert "within 1e-06" in reasons and "lowest tested frequency" in reasons
    rc, out, err = run(["impedance", DATA / "teleop.toml"], capsys)
    assert "holds, borderline" in out and "borderline: its minimum sits at the lowest" in out


def test_llewellyn_clear_failure_is_not_borderline() -> None:
    # test_twoport's "fails-Re-h11" case (a stable loop, Re h11 < 0 near the actuator/load
    # mode): eta's minimum is far below 1 and inside the range
    from teleop_design import Teleoperator
    from teleop_design.analysis.twoport import llewellyn

    g = {"master.Kp": 1e3, "slave.Kp": 2.7e3, "slave.Kf": 0.02, "master.Kd": 30.0}
    res = llewellyn(Teleoperator(), g)
    lo, hi = res.omega_range
    assert not res.holds and res.worst_value < 0.95 and lo * 1.01 < res.worst_omega < hi / 1.01
    assert res.borderline == ()


def test_impedance_refuses_an_effector(capsys) -> None:
    rc, out, err = run(["impedance", DATA / "effector5.toml"], capsys)
    assert rc == 2 and out == "" and "teleoperator" in err and err.count("\n") == 1


@pytest.mark.parametrize("vary", ["G", "L", "Jm", "tau_amp"])
def test_a_locus_along_a_parameter_may_sweep_beyond_its_range(vary, capsys) -> None:
    # the file's values are in range; the locus goes down to 1e-6 of the nominal and to inf
    r = run_json(["locus", E5, "--vary", vary], capsys)
    assert r["vary"] == vary and r["n_points"] > 10


def test_design_scenario_parameters_are_range_checked_on_loading(tmp_path, capsys) -> None:
    text = (ROOT / "problems" / "design_default.toml").read_text(encoding="utf-8")
    f = tmp_path / "p.toml"
    f.write_text(text + '\n[[design.scenarios]]\nname = "bad"\nparams.slave = { Km = 1e-300 }\n',
                 encoding="utf-8")
    for cmd in ("analyze", "design"):
        rc, out, err = run([cmd, f], capsys)
        assert rc == 2 and err.count("\n") == 1, err
        assert "design.scenarios[0].params" in err and "Km" in err and "1e-5 to 1e4 N·m/A" in err


def test_max_drag_outside_its_range_is_refused_before_computing(monkeypatch, capsys) -> None:
    import teleop_design.synthesis.front as front

    monkeypatch.setattr(front, "pareto_front", lambda *a, **k: pytest.fail("computed"))
    rc, out, err = run(["design", "--max-drag", "1e300"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "--max-drag" in err and "0 to 1e8 N·s/m" in err


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (Linux)")
def test_a_full_disk_is_one_line_and_status_2() -> None:
    # /dev/full fails every write with ENOSPC: the user's disk, not a bug of ours (status 3).
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [sys.executable, "-m", "teleop_design", "analyze", str(ROOT / "problems" / "fig4a.toml")],
            stdout=full, stderr=subprocess.PIPE, text=True, timeout=300, cwd=ROOT,
        )
    assert r.returncode == 2, r.stderr
    assert r.stderr == "teleop-design: error: cannot write the output: No space left on device\n"


# --------------------------------------------------------------------------- user devices

PROBLEMS = ROOT / "teleop_design" / "problems"

# A mass-damper slave (dx/dt = v, dv/dt = -2 v + 3 u + 0.5 F_port), commanded in A, without
# a velocity or force sensor (tests/data/statespace_slave.toml, shared with the file tests).
SS_SLAVE = ('[system]\nkind = "teleoperator"\n'
            + (Path(__file__).resolve().parent / "data" / "statespace_slave.toml").read_text()
            + "[gains.slave]\nKp = 100.0\n")


def _write_problem(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_analyze_raw_state_space_effector_matches_hand_built_loop(capsys, tmp_path) -> None:
    text = (PROBLEMS / "statespace_effector.toml").read_text().replace(
        "[gains]\nKf = 0.0\n", "[gains]\nKp = 15000.0\nKf = 0.5\nKd = 40.0\n")
    r = run_json(["analyze", _write_problem(tmp_path, text)], capsys)
    gains = {"Kp": 15000.0, "Kf": 0.5, "Kd": 40.0}
    want = np.linalg.eigvals(effector5(gains))  # model.md section 1 by hand, Table 1 values
    assert_same_poles(r["poles"], want)
    assert r["units"]["gains"] == {"Kp": "V/m", "Kf": "V/N", "Kd": "V·s/m"}
    dev = r["system"]["device"]
    assert dev["model"] == "statespace" and dev["states"] == 5 and dev["force_sensor"] is True
    assert dev["ports"]["command"] == "u" and dev["velocity"] == "measured"
    assert r["system"]["params"] == {"Ke": 0.0, "B6": 0.0, "M6": 0.0}
    assert r["notes"] == []


@pytest.mark.parametrize(("name", "table1", "paper"), [
    ("statespace_effector", DATA / "effector5.toml", PAPER_EFFECTOR_LIMIT),
    ("statespace_teleoperator", DATA / "teleop.toml", PAPER_TELEOP_LIMIT),
])
def test_locus_of_the_raw_state_space_files_gives_the_paper_limits(name, table1, paper,
                                                                  capsys) -> None:
    extra = ["--vary", "master.Kp"] if "teleop" in name else []
    (c,) = run_json(["locus", PROBLEMS / f"{name}.toml", *extra], capsys)["crossings"]
    (ref,) = run_json(["locus", table1, *extra], capsys)["crossings"]
    assert c["gain"] == pytest.approx(paper, abs=1.0)  # the paper gives them to 1 V/m
    # The same matrices as the Table 1 plant: equal to the exact crossing's tolerance (1e-9).
    assert c["gain"] == pytest.approx(ref["gain"], rel=1e-9)
    assert c["method"] == "exact" and c["direction"] == "unstable"
    k = c["gain"]
    if "teleop" in name:  # independent: the hand-built loop changes stability at k
        assert unstable(teleop5({"Kp": k * (1 - 1e-8)}, {"Kp": 1e4})) == 0
        assert unstable(teleop5({"Kp": k * (1 + 1e-8)}, {"Kp": 1e4})) == 2
    else:
        assert unstable(effector5({"Kp": k * (1 - 1e-8)})) == 0
        assert unstable(effector5({"Kp": k * (1 + 1e-8)})) == 2


def test_analyze_describes_a_state_space_side_and_its_gain_units(capsys, tmp_path) -> None:
    p = _write_problem(tmp_path, SS_SLAVE)
    rc, out, err = run(["analyze", p], capsys)
    assert rc == 0 and err == ""
    assert "system:      teleoperator, master order 5, slave state space" in out
    assert ("device:      slave: state space, 2 states, command u (A), velocity "
            "differentiated, no force sensor; contact load none") in out
    assert "parameters:  master: Table 1 (paper preset)" in out
    assert "slave.Kp = 100 A/m" in out and "master.Kp = 0 V/m" in out
    r = run_json(["analyze", p], capsys)
    assert r["units"]["gains"]["slave.Kd"] == "A·s/m"
    assert r["units"]["gains"]["master.Kf"] == "V/N"
    assert r["system"]["devices"]["slave"]["ports"] == {
        "command": "u", "position": "x", "interaction_force": "F_port",
        "interaction_position": "x_port", "interaction_velocity": "v_port"}
    assert r["system"]["devices"]["master"]["model"] == "table1"
    assert r["system"]["slave_order"] == 2 and r["system"]["master_order"] == 5


def test_analyze_notes_a_mode_no_gain_can_move_and_still_analyses(capsys, tmp_path) -> None:
    # A third state dz/dt = z, driven by nothing and read by nothing: a mode at s = 1 rad/s
    # (by construction) that every gain leaves where it is.
    text = SS_SLAVE.replace("A = [[0.0, 1.0], [0.0, -2.0]]",
                            "A = [[0.0, 1.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 1.0]]").replace(
        "B = [[0.0, 0.0], [3.0, 0.5]]", "B = [[0.0, 0.0], [3.0, 0.5], [0.0, 0.0]]").replace(
        "C = [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]",
        "C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]")
    p = _write_problem(tmp_path, text)
    rc, out, err = run(["analyze", p], capsys)
    assert rc == 0 and err == ""
    assert ("note: slave: open-loop mode at s = 1 rad/s is not seen by the controller "
            "(unobservable from position/velocity/force) or not moved by the command: no gain "
            "can stabilize it") in out
    assert "stable:      no" in out
    r = run_json(["analyze", p], capsys)
    assert len(r["notes"]) == 1 and r["stable"] is False
    assert any(abs(complex(*z) - 1.0) < 1e-9 for z in r["poles"])  # the mode stays at 1


_SS_PORTS = ('[system.slave.ports]\ncommand = "u"\nposition = "x"\ninteraction_force = "F_port"\n'
             'interaction_position = "x_port"\ninteraction_velocity = "v_port"\n')
BAD_MODELS = [
    ("A = [[0.0, 1.0], [0.0, -2.0]]", "A = [[0.0, 1.0]]", "system.slave.A", "square"),
    ("B = [[0.0, 0.0], [3.0, 0.5]]", "B = [[0.0, 0.0]]", "system.slave.B", "B must be 2 x 2"),
    ("C = [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]", "C = [[1.0], [0.0], [1.0], [0.0]]",
     "system.slave.C", "C must be 4 x 2"),
    ("inputs =", "D = [[0.0, 0.0]]\ninputs =", "system.slave.D", "D must be 4 x 2"),
    ("-2.0", "nan", "system.slave.A", "finite"),
    ("-2.0", "inf", "system.slave.A", "finite"),
    ("-2.0", '"x"', "system.slave.A", "real numbers"),
    ("[0.0, -2.0]", "[[0.0], [-2.0]]", "system.slave.A", "real numbers"),
    ('position = "x"', 'position = "y"', "system.slave.ports.position", "no signal"),
    ('command = "u"', 'command = "x"', "system.slave.ports.command", "must be an input"),
    ('units = { u = "A" }', 'units = { u = "A", x = "mm" }', "system.slave.units.x",
     "position in m"),
    ('command = "u"', 'command = "u"\ngrip = "u"', "system.slave.ports.grip", "unknown port"),
    ('position = "x"\n', "", "system.slave.ports.position", "position port"),
    (_SS_PORTS, "", "system.slave.ports", "is missing"),
    ("[gains.slave]", "[params.slave]\nK4 = 1.0\n[gains.slave]", "params.slave.K4",
     "the slave is a statespace device; its parameters are Ke, B6, M6"),
    ("Kp = 100.0", "Kp = 100.0\nKf = 0.5", "gains.slave.Kf", "needs a force sensor"),
]


@pytest.mark.parametrize(("old", "new", "key", "words"), BAD_MODELS,
                         ids=[f"{k}:{w}"[:50] for _, _, k, w in BAD_MODELS])
def test_a_bad_model_is_one_line_naming_the_key_exit_2(old, new, key, words, capsys,
                                                      tmp_path) -> None:
    assert old in SS_SLAVE
    p = _write_problem(tmp_path, SS_SLAVE.replace(old, new, 1))
    for command in ("analyze", "locus"):
        rc, out, err = run([command, p, "--vary", "slave.Kp"][: 2 if command == "analyze" else 4],
                           capsys)
        assert rc == 2 and out == ""
        assert err.startswith(f"teleop-design: error: {p}: {key}: ") and err.count("\n") == 1, err
        assert words in err and "Traceback" not in err


def test_vary_a_parameter_the_device_lacks_is_one_line(capsys, tmp_path) -> None:
    p = _write_problem(tmp_path, SS_SLAVE)
    rc, out, err = run(["locus", p, "--vary", "slave.K4"], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert err == (f"teleop-design: error: {p}: --vary: cannot vary 'slave.K4': the slave is a "
                   "statespace device; its parameters are Ke, B6, M6\n")
    rc, out, err = run(["locus", p, "--vary", "slave.Ke", "--to", "1e4", "--json"], capsys)
    assert rc == 0, err
    # the fixed gains in the units of each side's command
    units = json.loads(out)["units"]["fixed_gains"]
    assert units["slave.Kd"] == "A·s/m" and units["master.Kd"] == "V·s/m"
