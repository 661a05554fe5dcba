"""Fuzz tests: mutated problem files through the command, and the library's public calls with
bad arguments (issue 7, deliverables 3 and 5).

A mutation drops a key, adds an unknown one, or replaces a value by a wrong type, NaN, ±inf,
±1e300, 1e-300, 0, -1, a 400-digit integer, a nested array, a table or a string, for the keys
of ``problems/*.toml`` (and the Table 1 parameters and gains a file may add). The mutated file
goes through :func:`teleop_design.cli.main` in this process. Every run must end with either a
result (status 0, nothing on stderr) or status 2 and one line ``teleop-design: error: FILE:
KEY: message``; a value that is invalid whatever the rest of the file says (NaN, a huge
integer, a table or an array where a number is, a number outside its range, an unknown key)
must be status 2 naming its key (or the table holding it). Never a traceback, status 1 or 3.

Hypothesis runs a fixed budget with ``derandomize=True`` and no example database, so the
examples are the same on every run and in every order. Each example runs under a watchdog
(``signal.alarm``, 60 s, generous for a loaded CI machine): a hang fails the test instead of
blocking it; no test asserts a duration.
"""

from __future__ import annotations

import math
import re
import signal
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teleop_design import cli
from teleop_design.errors import TeleopError
from teleop_design.params import PARAM_INFO
from teleop_design.ranges import CHANNEL_RANGES, DESIGN_RANGES, GAIN_RANGES, PARAM_RANGES

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
LIMIT_S = 60
"""Per-example watchdog (s): a hang, not a slow machine."""

SETTINGS = dict(derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


class Raw:
    """TOML text written as is (a value no Python object serialises to)."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return f"Raw({self.text[:20]}...)"


HUGE_INT = Raw("9" * 5000)  # tomllib refuses integers of more than 4300 digits
DEEP = Raw("[" * 3000 + "]" * 3000)  # deeper than Python's recursion limit


@contextmanager
def watchdog(seconds: int = LIMIT_S) -> Iterator[None]:
    """Fail (raise) if the block runs longer than ``seconds`` of wall time."""

    def expire(signum: int, frame: object) -> None:
        raise TimeoutError(f"ran past the {seconds} s watchdog: a hang")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# --------------------------------------------------------------------------- TOML writer


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else '"' + k.replace('"', '\\"') + '"'


def _value(v: Any) -> str:
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def dumps(doc: dict[str, Any]) -> str:
    """``doc`` as TOML: one line per top-level key, tables inline."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in doc.items())


def test_writer_round_trips_every_problem_file() -> None:
    for f in sorted(PROBLEMS.glob("*.toml")):
        doc = tomllib.loads(f.read_text(encoding="utf-8"))
        assert tomllib.loads(dumps(doc)) == doc, f


# --------------------------------------------------------------------------- mutations


def _leaves(doc: Any, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((*prefix, k))
            out.extend(_leaves(v, (*prefix, k)))
    return out


def _additions(doc: dict[str, Any]) -> list[tuple[str, ...]]:
    """Keys a file may add: any parameter (shared or per side), any gain."""
    tele = doc["system"]["kind"] == "teleoperator"
    sides = ("master", "slave") if tele else ()
    keys = [("params", p) for p in PARAM_INFO]
    keys += [("params", s, p) for s in sides for p in PARAM_INFO]
    keys += [("gains", s, g) for s in sides for g in GAIN_RANGES] if tele else [
        ("gains", g) for g in GAIN_RANGES]
    if tele and "channel" in doc:
        keys += [("channel", "T_to_slave"), ("channel", "T_to_master")]
    return keys


VALUES: list[Any] = [
    "x", True, [1.0, 2.0], {"a": 1.0}, math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300,
    0, -1, 10**400, HUGE_INT, DEEP, 0.5, 3,
]


def _range_of(path: tuple[str, ...]) -> Any:
    """The accepted range of a numeric key, or ``None``."""
    name = path[-1]
    if path[0] == "params" and name in PARAM_RANGES:
        return PARAM_RANGES[name]
    if path[0] == "gains" and name in GAIN_RANGES:
        return GAIN_RANGES[name]
    if path[0] == "channel" and name in ("T", "T_to_slave", "T_to_master"):
        return CHANNEL_RANGES["T"]
    if path[:2] == ("design", "constraints") and name in DESIGN_RANGES:
        return DESIGN_RANGES[name]
    return None


def _get(doc: dict[str, Any], path: tuple[str, ...]) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def _set(doc: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    for k in path[:-1]:
        doc = doc.setdefault(k, {})
        if not isinstance(doc, dict):
            raise KeyError(k)
    doc[path[-1]] = value


def must_fail(path: tuple[str, ...], old: Any, value: Any) -> bool:
    """Whether setting ``path`` to ``value`` is invalid whatever the rest of the file says."""
    if isinstance(value, Raw):
        return True
    if isinstance(old, dict):  # a table replaced by a scalar or an array
        return not isinstance(value, dict)
    rng = _range_of(path)
    if rng is not None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return True
        if isinstance(value, float) and not math.isfinite(value):
            return True
        return value not in rng
    if isinstance(old, (int, float)) and not isinstance(old, bool):  # locus.from, points, ...
        if isinstance(value, (list, dict, str)) or isinstance(value, bool):
            return True
        return isinstance(value, float) and math.isnan(value)
    if isinstance(old, str) and not isinstance(value, str):
        return True
    return False


@st.composite
def mutations(draw, names: tuple[str, ...]) -> tuple[str, dict[str, Any], str, tuple[str, ...], bool]:
    name = draw(st.sampled_from(names))
    doc = tomllib.loads((PROBLEMS / f"{name}.toml").read_text(encoding="utf-8"))
    kind = draw(st.sampled_from(["drop", "unknown", "set", "add"]))
    if kind == "drop":
        path = draw(st.sampled_from(_leaves(doc)))
        parent = _get(doc, path[:-1])
        del parent[path[-1]]
        return name, doc, kind, path, False
    if kind == "unknown":
        tables = [()] + [p for p in _leaves(doc) if isinstance(_get(doc, p), dict)]
        where = draw(st.sampled_from(tables))
        path = (*where, "zzz_unknown")
        _get(doc, where)[path[-1]] = 1.0
        return name, doc, kind, path, True
    if kind == "set":
        path = draw(st.sampled_from(_leaves(doc)))
    else:
        path = draw(st.sampled_from(_additions(doc)))
    old = _get(doc, path) if kind == "set" else 0.0
    value = draw(st.sampled_from(VALUES))
    _set(doc, path, value)
    return name, doc, kind, path, must_fail(path, old, value)


def _check_run(argv: list[str], file: Path, path: tuple[str, ...], fail: bool, capsys) -> None:
    with watchdog():
        rc = cli.main(argv)
    out, err = capsys.readouterr()
    assert rc in (0, 2), (rc, err)  # never 1 ("not verified") or 3 (a bug)
    assert "Traceback" not in err
    if rc == 0:
        assert err == "" and out, err
        assert not fail, f"accepted an invalid {'.'.join(path)}"
        return
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"teleop-design: error: {file}"), err
    if fail and path:
        dotted = [".".join(path[:i]) for i in range(1, len(path) + 1)]
        assert any(f": {k}:" in err for k in dotted) or "digits" in err or "nest" in err, \
            (".".join(path), err)


FAST = ("fig4a", "fig5b", "fig7a", "fig8a", "fig9a", "fig9b")
"""Problems that analyse in well under a second (design_default, with its exact delay, takes
about one)."""


def _run_mutated(command: str, case, tmp_path_factory, capsys) -> None:
    """Write the mutated document and run ``command`` on it through the command's entry."""
    name, doc, kind, path, fail = case
    f = tmp_path_factory.mktemp("fuzz") / f"{name}.toml"
    f.write_text(dumps(doc), encoding="utf-8")
    if command == "locus" and (not isinstance(doc.get("locus"), dict) or "vary" not in doc["locus"]):
        fail = fail and path[0] != "locus"  # then the missing vary is what is reported
    _check_run([command, str(f)], f, path, fail, capsys)


@settings(max_examples=120, **SETTINGS)
@given(case=mutations(FAST))
def test_mutated_problem_files_analyze_cleanly(case, tmp_path_factory, capsys) -> None:
    _run_mutated("analyze", case, tmp_path_factory, capsys)


@settings(max_examples=12, **SETTINGS)
@given(case=mutations(("design_default",)))
def test_mutated_design_problem_analyzes_cleanly(case, tmp_path_factory, capsys) -> None:
    _run_mutated("analyze", case, tmp_path_factory, capsys)


@settings(max_examples=25, **SETTINGS)
@given(case=mutations(("fig4a", "fig7a", "fig8a", "fig9a")))
def test_mutated_problem_files_locus_cleanly(case, tmp_path_factory, capsys) -> None:
    _run_mutated("locus", case, tmp_path_factory, capsys)


@settings(max_examples=25, **SETTINGS)
@given(case=mutations(("statespace_effector",)))
def test_mutated_state_space_device_analyzes_cleanly(case, tmp_path_factory, capsys) -> None:
    # the device table's matrices, signal names, units and ports mutated as any other key
    _run_mutated("analyze", case, tmp_path_factory, capsys)


def test_huge_integer_and_deep_nesting_name_the_file(tmp_path, capsys) -> None:
    for raw, words in ((HUGE_INT, "digits"), (DEEP, "nest")):
        f = tmp_path / "p.toml"
        f.write_text(f'title = "t"\n[system]\nkind = "effector"\n[gains]\nKp = {raw.text}\n')
        with watchdog():
            rc = cli.main(["analyze", str(f)])
        out, err = capsys.readouterr()
        assert rc == 2 and err.count("\n") == 1 and str(f) in err and words in err, err


# --------------------------------------------------------------------------- option values


_OPTION_VALUES = st.one_of(
    st.sampled_from(["0", "-1", "1", "2", "257", "1e300", "-1e300", "1e-300", "nan", "inf",
                     "-inf", "", " ", "x", "1.5", "0x10", "1_0", "9" * 400, "１"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**6, max_value=10**6).map(str),
)
_SMALL_DESIGN = """title = "Small design"
[system]
kind = "teleoperator"
[channel]
model = "none"
[design]
method = "grid"
points = 3
[design.variables]
Kp = { low = 500.0, high = 16000.0, scale = "log", tied = true }
[design.constraints]
common_gain_margin = 1.5
"""


@settings(max_examples=40, **SETTINGS)
@given(option=st.sampled_from(["--workers", "--omega", "--points", "--max-drag", "--from",
                               "--to"]),
       values=st.lists(_OPTION_VALUES, min_size=2, max_size=2))
def test_option_values_are_a_result_or_one_line_naming_the_option(option, values,
                                                                  tmp_path_factory, capsys):
    """Every numeric option, given any text: status 0, or 2 and one line naming the option
    (argparse's own message for a non-integer says ``argument --workers``)."""
    teleop = ROOT / "tests" / "data" / "teleop.toml"
    if option in ("--workers", "--points", "--max-drag"):
        f = tmp_path_factory.mktemp("opt") / "small.toml"
        f.write_text(_SMALL_DESIGN, encoding="utf-8")
        cmd = "design" if option == "--max-drag" else "pareto"
        argv = [cmd, str(f), f"{option}={values[0]}"]
    elif option == "--omega":
        f = teleop
        argv = ["impedance", str(f), "--omega", *values]
    else:
        f = teleop
        argv = ["locus", str(f), f"{option}={values[0]}"]
    lines_after, cli.output.LINES_AFTER_S = cli.output.LINES_AFTER_S, math.inf  # no progress
    try:
        with watchdog():
            rc = cli.main(argv)
    finally:
        cli.output.LINES_AFTER_S = lines_after
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if option == "--max-drag" and rc == 2 and "smallest" in err:
        assert out  # a --max-drag below every drag: the design is printed, then the line
    if rc == 0:
        assert err == "" and out
        return
    assert rc == 2, (argv, rc, err)
    assert err.startswith("teleop-design: error: ") and err.count("\n") == 1, err
    assert option in err, (argv, err)


# --------------------------------------------------------------------------- library calls


def _teleop():
    from teleop_design import Teleoperator

    return Teleoperator()


def _loop():
    return _teleop().closed_loop({"master.Kp": 1e4, "slave.Kp": 1e4})


def _delay_loop():
    from teleop_design import Channel, Teleoperator

    ch = Channel("delay", 0.002)
    return Teleoperator(to_slave=ch, to_master=ch).closed_loop({"master.Kp": 2e3, "slave.Kp": 2e3})


def _spec():
    from teleop_design.problem_file import load_problem

    p = load_problem(PROBLEMS / "design_default.toml")
    from teleop_design.problem_file import parse_design

    return parse_design(p.design, p.system, p.gains, p.source)


def _call(name: str):
    """The bad call ``name`` of the issue, and the argument it must name."""
    from teleop_design import Params, Teleoperator, preset
    from teleop_design.analysis.poles import spectrum
    from teleop_design.models.closed_loop import check_gains
    from teleop_design.problem_file import load_problem

    calls = {
        "load_problem(None)": (lambda: load_problem(None), "path"),
        "preset(None)": (lambda: preset(None), "preset"),
        "Params(Km=None)": (lambda: Params(Km=None), "Km"),
        "Params(G=1e-300)": (lambda: Params(G=1e-300), "G"),
        "Params(Sf=1e15)": (lambda: Params(Sf=1e15), "Sf"),
        "check_gains(nan)": (lambda: check_gains({"master.Kp": math.nan}, _teleop().gain_names),
                             "master.Kp"),
        "check_gains(bogus)": (lambda: check_gains({"bogus": 1.0}, _teleop().gain_names), "bogus"),
        "Teleoperator(master=None)": (lambda: Teleoperator(master=None), "master"),
        "closed_loop(nan)": (lambda: _teleop().closed_loop({"master.Kp": math.nan}), "master.Kp"),
        "closed_loop(1e300)": (lambda: _teleop().closed_loop({"slave.Kf": 1e300}), "slave.Kf"),
        "realize(nan)": (lambda: _loop().realize({"master.Kp": math.nan}), "master.Kp"),
        "spectrum(nan)": (lambda: spectrum(_loop(), {"slave.Kd": math.nan}), "slave.Kd"),
        "delay_spectrum(bogus)": (lambda: _delay_spectrum(_delay_loop(), {"bogus": 1.0}), "bogus"),
        "delay_spectrum(count=10**6)": (lambda: _delay_spectrum(_delay_loop(), count=10**6), "count"),
        "spec.gains(Kq)": (lambda: _spec().gains({"Kq": 1.0}), "Kq"),
        **_more_calls(),
    }
    return calls[name]


def _more_calls() -> dict:
    """Calls found by an independent campaign: each once raised AttributeError, TypeError or
    OverflowError, named no argument, or ran for minutes on a huge count."""
    from teleop_design import Channel, Effector, Teleoperator
    from teleop_design.analysis.criteria import criteria
    from teleop_design.analysis.crossings import stability_limits
    from teleop_design.analysis.delay import delay_margin, delay_spectrum
    from teleop_design.analysis.locus import root_locus
    from teleop_design.analysis.margins import margins
    from teleop_design.analysis.path import path_along
    from teleop_design.analysis.poles import spectrum
    from teleop_design.synthesis.api import design
    from teleop_design.synthesis.evaluate import evaluate
    from teleop_design.synthesis.front import pareto_front

    def path():
        return path_along(_teleop(), {"slave.Kp": 1e4}, "master.Kp")

    return {
        "Teleoperator(master_order=5.0)": (lambda: Teleoperator(master_order=5.0), "master_order"),
        "Channel(T=1e300)": (lambda: Channel("delay", 1e300), "channel.T"),
        "Channel(T=10**400)": (lambda: Channel("delay", 10**400), "channel.T"),
        "path_along(None)": (lambda: path_along(None, {}, "Kp"), "system"),
        "path_along(vary=None)": (lambda: path_along(_teleop(), {}, None), "vary"),
        "stability_limits(None)": (lambda: stability_limits(None), "path"),
        "stability_limits(high=None)": (lambda: stability_limits(path(), 0.0, None), "high"),
        "stability_limits(low='x')": (lambda: stability_limits(path(), "x", 1.0), "low"),
        "root_locus(None)": (lambda: root_locus(None), "path"),
        "root_locus(max_points=10**9)": (lambda: root_locus(path(), max_points=10**9), "max_points"),
        "root_locus(max_step=nan)": (lambda: root_locus(path(), max_step=math.nan), "max_step"),
        "root_locus(10**7 gains)": (lambda: root_locus(path(), gains=[1.0] * 10**7), "gains"),
        "criteria(None)": (lambda: criteria(None), "system"),
        "margins(None)": (lambda: margins(None), "system"),
        "margins(delay_search=nan)": (lambda: margins(_teleop(), {"master.Kp": 1e3},
                                                      delay_search=math.nan), "delay_search"),
        "delay_spectrum(max_nodes=10**7)": (lambda: delay_spectrum(_delay_loop(), max_nodes=10**7),
                                            "max_nodes"),
        "delay_margin(None)": (lambda: delay_margin(None, {}), "system"),
        "delay_margin(Effector)": (lambda: delay_margin(Effector(), {}), "system"),
        "spectrum(None)": (lambda: spectrum(None), "system"),
        "pareto_front(None)": (lambda: pareto_front(None), "spec"),
        "pareto_front(rng=3)": (lambda: pareto_front(_spec(), rng=3), "rng"),
        "pareto_front(progress=3)": (lambda: pareto_front(_spec(), progress=3), "progress"),
        "design(None)": (lambda: design(None), "problem"),
        "design(simulate_s=nan)": (lambda: design(_spec(), simulate_s=math.nan), "simulate_s"),
        "design(simulate_s=1e300)": (lambda: design(_spec(), simulate_s=1e300), "simulate_s"),
        "evaluate(None)": (lambda: evaluate(None, {}), "spec"),
        "evaluate(gains=None)": (lambda: evaluate(_spec(), None), "gains"),
    }


def _delay_spectrum(*args, **kw):
    from teleop_design.analysis.delay import delay_spectrum

    return delay_spectrum(*args, **kw)


LIBRARY_CALLS = [
    "load_problem(None)", "preset(None)", "Params(Km=None)", "Params(G=1e-300)",
    "Params(Sf=1e15)", "check_gains(nan)", "check_gains(bogus)", "Teleoperator(master=None)",
    "closed_loop(nan)", "closed_loop(1e300)", "realize(nan)", "spectrum(nan)",
    "delay_spectrum(bogus)", "delay_spectrum(count=10**6)", "spec.gains(Kq)",
    "Teleoperator(master_order=5.0)", "Channel(T=1e300)", "Channel(T=10**400)",
    "path_along(None)", "path_along(vary=None)", "stability_limits(None)",
    "stability_limits(high=None)", "stability_limits(low='x')", "root_locus(None)",
    "root_locus(max_points=10**9)", "root_locus(max_step=nan)", "root_locus(10**7 gains)",
    "criteria(None)", "margins(None)", "margins(delay_search=nan)",
    "delay_spectrum(max_nodes=10**7)", "delay_margin(None)", "delay_margin(Effector)",
    "spectrum(None)", "pareto_front(None)", "pareto_front(rng=3)", "pareto_front(progress=3)",
    "design(None)", "design(simulate_s=nan)", "design(simulate_s=1e300)", "evaluate(None)",
    "evaluate(gains=None)",
]


@pytest.mark.parametrize("name", LIBRARY_CALLS)
def test_library_calls_with_bad_arguments_raise_a_teleop_error_naming_it(name) -> None:
    call, key = _call(name)
    with watchdog(), pytest.raises(TeleopError) as info:
        call()
    assert info.value.key == key or key in str(info.value), (info.value.key, str(info.value))
