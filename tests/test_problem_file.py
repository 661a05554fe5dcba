"""Problem files: every key, its defaults, and every error a user can make in one.

The reference values are the problem files' own contents (what was written must be what is
built) and Table 1 of the paper (``docs/model.md``, section 1) for the preset.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from teleop_design.analysis.locus import root_locus
from teleop_design.analysis.path import path_along
from teleop_design.errors import ProblemFileError
from teleop_design.models import effector_plant
from teleop_design.models.channel import Channel
from teleop_design.models.device import StateSpaceDevice
from teleop_design.models.system import Effector, Teleoperator
from teleop_design.params import PARAM_INFO, Params
from teleop_design.problem_file import (
    LocusRequest,
    Problem,
    load_problem,
    parse_problem,
    problem_from_dict,
)

EFFECTOR = '[system]\nkind = "effector"\n'
TELEOP = '[system]\nkind = "teleoperator"\n'

# Table 1 of the paper, as corrected in model.md section 1 (Km is 51.9e-3 N·m/A).
TABLE1 = {
    "Km": 51.9e-3, "R": 0.955, "Jm": 38.1e-6, "Bm": 17e-6, "L": 0.188e-3, "tau_amp": 0.0,
    "G": 108.7, "B3": 3.46, "M3": 0.0, "B4": 3.464, "K4": 2.83e5, "M5": 2.65, "B5": 17.32,
    "K5": 113.2, "M6": 0.0, "B6": 0.0, "Ke": 0.0, "Sp": 1.0, "Sf": 1.0,
}


def _new_value(name: str) -> float:
    """A valid value different from Table 1's, for each parameter."""
    v = TABLE1[name]
    return v * 1.5 if v else {"tau_amp": 1e-3, "M3": 0.1, "M6": 0.5, "B6": 2.0, "Ke": 1e3}[name]


def _error(text: str) -> ProblemFileError:
    with pytest.raises(ProblemFileError) as info:
        parse_problem(text, "p.toml")
    return info.value


# --------------------------------------------------------------------------- valid files


def test_minimal_effector_defaults() -> None:
    pb = parse_problem(EFFECTOR, "p.toml", default_title="p")
    assert isinstance(pb, Problem)
    assert isinstance(pb.system, Effector)
    assert pb.system.order == 5
    assert pb.system.params.as_dict() == pytest.approx(TABLE1, rel=0, abs=0)
    assert dict(pb.gains) == {}
    assert pb.locus is None and pb.design is None
    assert pb.title == "p" and pb.source == "p.toml"


def test_missing_gains_are_zero_effector() -> None:
    # A file without [gains] builds the same loop as one with every gain written as 0.
    bare = parse_problem(EFFECTOR)
    zero = parse_problem(EFFECTOR + "[gains]\nKp = 0\nKf = 0\nKd = 0\n")
    loop = bare.system.closed_loop(bare.gains)
    assert dict(loop.gains) == {"Kp": 0.0, "Kf": 0.0, "Kd": 0.0}
    np.testing.assert_array_equal(loop.realize().A, zero.system.closed_loop(zero.gains).realize().A)


def test_missing_gains_are_zero_teleoperator() -> None:
    pb = parse_problem(TELEOP + "[gains.master]\nKp = 1e4\n")
    assert dict(pb.gains) == {"master.Kp": 1e4}
    loop = pb.system.closed_loop(pb.gains)
    assert dict(loop.gains) == {
        "master.Kp": 1e4, "master.Kf": 0.0, "master.Kd": 0.0,
        "slave.Kp": 0.0, "slave.Kf": 0.0, "slave.Kd": 0.0,
    }


def test_every_top_level_key() -> None:
    text = (
        'title = "Figure 7(A)"\ndescription = "the teleoperator locus"\n'
        + TELEOP
        + "master_order = 3\nslave_order = 2\n"
        + '[params]\npreset = "paper"\nK4 = 1e5\n'
        + "[params.master]\nM5 = 3.0\n[params.slave]\nKe = 500.0\n"
        + "[gains.master]\nKp = 1e4\nKf = 0.1\nKd = 5.0\n[gains.slave]\nKp = 2e4\nKf = 0.2\nKd = 6.0\n"
        + '[channel]\nmodel = "pade"\nT = 0.002\norder = 4\n'
        + '[locus]\nvary = "slave.Ke"\nfrom = 10.0\nto = 1e6\n'
        + '[design]\nmethod = "grid"\n[design.variables]\nKp = { low = 1e3, high = 2e4 }\n'
    )
    pb = parse_problem(text, "f.toml")
    s = pb.system
    assert isinstance(s, Teleoperator)
    assert pb.title == "Figure 7(A)"
    assert (s.master_order, s.slave_order) == (3, 2)
    assert (s.master.K4, s.slave.K4) == (1e5, 1e5)
    assert (s.master.M5, s.slave.M5) == (3.0, TABLE1["M5"])
    assert (s.master.Ke, s.slave.Ke) == (0.0, 500.0)
    assert dict(pb.gains) == {
        "master.Kp": 1e4, "master.Kf": 0.1, "master.Kd": 5.0,
        "slave.Kp": 2e4, "slave.Kf": 0.2, "slave.Kd": 6.0,
    }
    assert s.to_slave == Channel("pade", 0.002, 4) and s.to_master == Channel("pade", 0.002, 4)
    assert pb.locus == LocusRequest("slave.Ke", 10.0, 1e6)
    assert dict(pb.design or {}) == {"method": "grid", "variables": {"Kp": {"low": 1e3, "high": 2e4}}}


@pytest.mark.parametrize("order", [5, 3, 2])
def test_effector_orders_and_gains(order: int) -> None:
    pb = parse_problem(EFFECTOR + f"order = {order}\n[gains]\nKp = 1.5e4\nKf = 0.3\nKd = 12\n")
    assert pb.system.order == order
    assert dict(pb.gains) == {"Kp": 1.5e4, "Kf": 0.3, "Kd": 12.0}


@pytest.mark.parametrize("name", sorted(PARAM_INFO))
def test_every_parameter_overrides_effector(name: str) -> None:
    value = _new_value(name)
    pb = parse_problem(EFFECTOR + f"[params]\n{name} = {value!r}\n")
    got = pb.system.params.as_dict()
    assert got[name] == value
    assert {k: v for k, v in got.items() if k != name} == {k: v for k, v in TABLE1.items() if k != name}


@pytest.mark.parametrize("name", sorted(PARAM_INFO))
def test_every_parameter_per_side(name: str) -> None:
    value = _new_value(name)
    pb = parse_problem(TELEOP + f"[params.slave]\n{name} = {value!r}\n")
    assert getattr(pb.system.slave, name) == value
    assert pb.system.master.as_dict() == TABLE1


def test_side_override_wins_over_shared_value() -> None:
    pb = parse_problem(TELEOP + "[params]\nK4 = 1e5\nM5 = 2.0\n[params.master]\nK4 = 2e5\n")
    assert (pb.system.master.K4, pb.system.slave.K4) == (2e5, 1e5)
    assert (pb.system.master.M5, pb.system.slave.M5) == (2.0, 2.0)


def test_channel_per_direction_T() -> None:
    pb = parse_problem(TELEOP + '[channel]\nmodel = "lag"\nT = 0.001\nT_to_master = 0.003\n')
    assert pb.system.to_slave == Channel("lag", 0.001)
    assert pb.system.to_master == Channel("lag", 0.003)
    pb = parse_problem(TELEOP + '[channel]\nmodel = "lag"\nT_to_slave = 0.002\nT_to_master = 0.0\n')
    assert (pb.system.to_slave.T, pb.system.to_master.T) == (0.002, 0.0)


@pytest.mark.parametrize("model", ["none", "lag", "pade", "delay"])
def test_channel_models(model: str) -> None:
    T = "" if model == "none" else "T = 0.004\n"
    pb = parse_problem(TELEOP + f'[channel]\nmodel = "{model}"\n{T}')
    assert pb.system.to_slave.model == model and pb.system.to_master.model == model
    assert pb.system.to_slave.T == (0.0 if model == "none" else 0.004)


def test_no_channel_table_is_direct() -> None:
    pb = parse_problem(TELEOP)
    assert pb.system.to_slave == Channel() and pb.system.to_master == Channel()


def test_locus_defaults_and_infinite_end() -> None:
    assert parse_problem(EFFECTOR + '[locus]\nvary = "Kp"\n').locus == LocusRequest("Kp", 0.0, math.inf)
    pb = parse_problem(EFFECTOR + '[locus]\nvary = "K4"\nfrom = 1.0\nto = inf\n')
    assert pb.locus == LocusRequest("K4", 1.0, math.inf)
    pb = parse_problem(TELEOP + '[locus]\nvary = "Kp"\n')  # ties master and slave
    assert pb.locus is not None and pb.locus.vary == "Kp"


def test_load_problem_reads_file_and_bom(tmp_path) -> None:
    f = tmp_path / "fig4.toml"
    f.write_bytes(("\ufeff" + EFFECTOR).encode("utf-8"))  # as some editors write
    pb = load_problem(f)
    assert pb.title == "fig4" and pb.source == str(f)


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "text, key, words",
    [
        ('sytem = 1\n' + EFFECTOR, "sytem", "did you mean 'system'"),
        ('[system]\nkind = "effector"\nordr = 5\n', "system.ordr", "did you mean 'order'"),
        ('[system]\nkind = "efector"\n', "system.kind", "did you mean 'effector'"),
        ("[system]\norder = 5\n", "system.kind", "missing"),
        ('[system]\nkind = ["effector"]\n', "system.kind", "must be"),
        (EFFECTOR + "order = 4\n", "system.order", "5, 3 or 2"),
        (EFFECTOR + "order = true\n", "system.order", "5, 3 or 2"),
        (TELEOP + "master_order = 1\n", "system.master_order", "5, 3 or 2"),
        (TELEOP + "order = 5\n", "system.order", "unknown key"),
        ("title = 3\n" + EFFECTOR, "title", "string"),
        ("description = 3\n" + EFFECTOR, "description", "string"),
        ("[gains]\nKp = 1\n", "system", "missing"),
        ("system = 5\n", "system", "table"),
        (EFFECTOR + '[params]\npreset = "papr"\n', "params.preset", "did you mean 'paper'"),
        (EFFECTOR + "[params]\nK44 = 1.0\n", "params.K44", "did you mean 'K4'"),
        (EFFECTOR + "[params]\nM5 = -1.0\n", "params.M5", "non-negative"),
        (EFFECTOR + "[params]\nR = 0.0\n", "params.R", "positive"),
        (EFFECTOR + '[params]\nK4 = "stiff"\n', "params.K4", "must be a number"),
        (EFFECTOR + "[params]\nK4 = nan\n", "params.K4", "finite"),
        (EFFECTOR + "[params]\nK4 = inf\n", "params.K4", "finite"),
        (EFFECTOR + "[params]\nK4 = true\n", "params.K4", "must be a number"),
        (EFFECTOR + "[params.master]\nM5 = 3.0\n", "params.master", "unknown key"),
        (TELEOP + "[params.master]\nM55 = 3.0\n", "params.master.M55", "did you mean 'M5'"),
        (TELEOP + "[params.slave]\nKe = -5.0\n", "params.slave.Ke", "non-negative"),
        (TELEOP + "[params]\nmaster = 3\n", "params.master", "table"),
        # The load mass and every damper at it zero: the load's equation is improper.
        (EFFECTOR + "[params]\nM5 = 0.0\nB4 = 0.0\nB5 = 0.0\n", "params.M5", "improper"),
        (EFFECTOR + "[gains]\nKq = 1.0\n", "gains.Kq", "unknown key"),
        (EFFECTOR + "[gains]\nkp = 1.0\n", "gains.kp", "did you mean 'Kp'"),
        (EFFECTOR + "[gains]\nKp = true\n", "gains.Kp", "must be a number"),
        (EFFECTOR + '[gains]\nKp = "1e4"\n', "gains.Kp", "must be a number"),
        (EFFECTOR + "[gains]\nKp = inf\n", "gains.Kp", "finite"),
        (EFFECTOR + "[gains.master]\nKp = 1.0\n", "gains.master", "[gains]"),
        ("gains = 5\n" + EFFECTOR, "gains", "table"),
        (TELEOP + "[gains]\nKp = 1.0\n", "gains.Kp", "[gains.master]"),
        (TELEOP + "[gains.master]\nKpp = 1.0\n", "gains.master.Kpp", "did you mean 'Kp'"),
        (TELEOP + "[gains.side]\nKp = 1.0\n", "gains.side", "unknown key"),
        (EFFECTOR + '[channel]\nmodel = "lag"\nT = 0.001\n', "channel", "effector has no channel"),
        (EFFECTOR + "[channel]\n", "channel", "effector has no channel"),
        (TELEOP + '[channel]\nmodel = "lagg"\nT = 0.001\n', "channel.model", "did you mean 'lag'"),
        (TELEOP + "[channel]\nT = 0.001\n", "channel.model", "missing"),
        (TELEOP + '[channel]\nmodel = "lag"\n', "channel.T", "needs T"),
        (TELEOP + '[channel]\nmodel = "lag"\nT_to_slave = 0.001\n', "channel.T", "T_to_master"),
        (TELEOP + '[channel]\nmodel = "lag"\nT = -0.001\n', "channel.T", "non-negative"),
        (TELEOP + '[channel]\nmodel = "lag"\nT = 1e-3\nT_to_master = -1.0\n', "channel.T_to_master", "non-negative"),
        (TELEOP + '[channel]\nmodel = "lag"\nT = inf\n', "channel.T", "finite"),
        (TELEOP + '[channel]\nmodel = "pade"\nT = 1e-3\norder = 0\n', "channel.order", "1 to 10"),
        (TELEOP + '[channel]\nmodel = "pade"\nT = 1e-3\norder = 2.5\n', "channel.order", "integer"),
        (TELEOP + '[channel]\nmodel = "lag"\nTT = 1e-3\n', "channel.TT", "did you mean 'T'"),
        (EFFECTOR + '[locus]\nvary = "Kq"\n', "locus.vary", "cannot vary"),
        (EFFECTOR + '[locus]\nvary = "master.Kp"\n', "locus.vary", "no master or slave side; use 'Kp'"),
        (TELEOP + '[locus]\nvary = "master.Kq"\n', "locus.vary", "did you mean 'master.Kp'"),
        (EFFECTOR + "[locus]\nvary = 3\n", "locus.vary", "must name"),
        (EFFECTOR + "[locus]\nfrom = 1.0\n", "locus.vary", "must name"),
        (EFFECTOR + '[locus]\nvary = "Kp"\nfrom = 5.0\nto = 1.0\n', "locus", "from < to"),
        (EFFECTOR + '[locus]\nvary = "Kp"\nto = "big"\n', "locus.to", "must be a number"),
        (EFFECTOR + '[locus]\nvary = "Kp"\nform = 1.0\n', "locus.form", "did you mean 'from'"),
        ("design = 3\n" + EFFECTOR, "design", "table"),
    ],
)
def test_errors_name_the_key(text: str, key: str, words: str) -> None:
    err = _error(text)
    assert err.path == "p.toml"
    assert err.key == key
    assert words in err.message
    assert str(err).startswith(f"p.toml: {key}: ")
    assert "\n" not in str(err)


def test_malformed_toml_names_file_and_line() -> None:
    err = _error("[system\nkind = 1\n")
    assert err.path == "p.toml" and err.key is None
    assert "not valid TOML" in err.message and "line 1" in err.message


def test_load_errors(tmp_path) -> None:
    cases = {
        tmp_path / "missing.toml": "no such file",
        tmp_path: "is a directory",
    }
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'title = "M\xfcller"\n' + EFFECTOR.encode())
    cases[bad] = "not UTF-8"
    for path, words in cases.items():
        with pytest.raises(ProblemFileError) as info:
            load_problem(path)
        assert info.value.path == str(path) and info.value.key is None
        assert words in info.value.message


def test_errors_are_value_errors() -> None:
    # Callers may catch the built-in type (style.md).
    with pytest.raises(ValueError):
        parse_problem(EFFECTOR + "[params]\nK4 = -1.0\n")


# --------------------------------------------------------------------------- ranges and files


DESIGN_VARS = "[design.variables]\nKp = { low = 1.0, high = 1e4 }\n"


@pytest.mark.parametrize("text, key, words", [
    (EFFECTOR + "[params]\nG = 1e-300\n", "params.G", "outside its range (0.1 to 1e7 rad/m)"),
    (EFFECTOR + "[params]\nKm = 51.9e3\n", "params.Km", "1e-5 to 1e4 N·m/A"),
    (EFFECTOR + "[params]\ntau_amp = 1e-300\n", "params.tau_amp", "0, or 1e-9 to 10 s"),
    (TELEOP + "[params.slave]\nSf = 1e15\n", "params.slave.Sf", "0.0001 to 1e4"),
    (TELEOP + "[params.master]\nB5 = 1e300\n", "params.master.B5", "0 to 1e7 N·s/m"),
    (TELEOP + "[params]\nK4 = " + "9" * 400 + "\n", "params.K4", "400 digits"),
    (TELEOP + "[gains.master]\nKp = -1e300\n", "gains.master.Kp", "-1e10 to 1e10 V/m"),
    (EFFECTOR + "[gains]\nKf = 1e300\n", "gains.Kf", "V/N"),
    (TELEOP + '[channel]\nmodel = "delay"\nT = 1e6\n', "channel.T", "0, or 1e-9 to 1e4 s"),
    (TELEOP + '[channel]\nmodel = "pade"\nT = 1e-3\nT_to_master = 1e300\n', "channel.T_to_master",
     "1e4 s"),
    (EFFECTOR + '[locus]\nvary = "Kp"\nto = 1e300\n', "locus.to", "use inf"),
    # (a [design] table needs its variables: given, so that the constraint is what is wrong)
    (TELEOP + DESIGN_VARS + '[design.constraints]\ncommon_gain_margin = 1e300\n',
     "design.constraints.common_gain_margin", "1 to 100"),
    (TELEOP + DESIGN_VARS + '[design.constraints]\ndelay_max = 1e300\n',
     "design.constraints.delay_max", "0 to 1 s"),
    (TELEOP + DESIGN_VARS + '[design.constraints]\nKe_max = 1e300\n',
     "design.constraints.Ke_max", "0 to 1e9 N/m"),
    (TELEOP + '[design.variables]\nKp = { low = 1.0, high = 1e300 }\n', "design.variables.Kp.high",
     "1e10 V/m"),
    # integers too large for a float (an OverflowError, once an internal error)
    (TELEOP + '[design.variables]\nKp = { low = ' + "9" * 400 + ', high = 1e4 }\n',
     "design.variables.Kp.low", "400 digits"),
    (TELEOP + DESIGN_VARS + '[design.constraints]\nKe_max = ' + "9" * 400 + "\n",
     "design.constraints.Ke_max", "400 digits"),
    (TELEOP + "[gains.master]\nKp = [[[1.0]]]\n", "gains.master.Kp", "must be a number"),
    (TELEOP + "[design]\npoints = 1\n", "design.points", "2 to 500"),  # the design parser's
])
def test_values_outside_their_range_name_the_key_and_the_range(text, key, words) -> None:
    err = _error(text)
    assert err.key == key, str(err)
    assert words in err.message, err.message


def test_every_range_bound_is_accepted_from_a_file() -> None:
    from teleop_design.ranges import PARAM_RANGES

    for name, rng in PARAM_RANGES.items():
        for x in (rng.low, rng.high):
            if x > 0 or rng.zero:
                pb = parse_problem(EFFECTOR + f"[params]\n{name} = {x!r}\n")
                assert getattr(pb.system.params, name) == x


def test_file_key_maps_library_names_to_the_key_that_set_them() -> None:
    pb = parse_problem(TELEOP + "[params]\nKm = 0.06\n[params.slave]\nR = 1.0\n"
                       '[channel]\nmodel = "lag"\nT = 1e-3\nT_to_master = 2e-3\n')
    assert pb.file_key("slave.Km") == "params.Km"  # shared by both sides in the file
    assert pb.file_key("slave.R") == "params.slave.R"
    assert pb.file_key("master.R") == "params.master.R"  # Table 1's value: where to set it
    assert pb.file_key("master.Kp") == "gains.master.Kp"
    assert pb.file_key("to_master.T") == "channel.T_to_master"
    assert pb.file_key("channel.T_to_slave") == "channel.T"
    assert pb.file_key("design.constraints.max_drag") == "design.constraints.max_drag"
    assert pb.file_key("count") is None and pb.file_key(None) is None
    eff = parse_problem(EFFECTOR)
    assert eff.file_key("Km") == "params.Km" and eff.file_key("Kp") == "gains.Kp"


def test_only_a_regular_file_of_bounded_size_is_read(tmp_path) -> None:
    import os

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # opening it for reading would block until a writer came
    big = tmp_path / "big.toml"
    big.write_bytes(b"# comment\n" * 200_000)
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'title = "caf\xe9"\n')
    for path, words in ((fifo, "is a FIFO"), ("/dev/null", "is a device"), (tmp_path, "directory"),
                        (big, "larger than a problem file"), (bad, "byte 0xe9 at offset 12")):
        with pytest.raises(ProblemFileError, match=words):
            load_problem(path)


@pytest.mark.parametrize("bad", [None, 3, b"p.toml", ""])
def test_load_problem_of_a_non_path_names_the_argument(bad) -> None:
    with pytest.raises(ProblemFileError) as info:
        load_problem(bad)  # type: ignore[arg-type]
    assert info.value.key == "path"


def test_deep_nesting_and_huge_integers_are_file_errors_naming_the_key() -> None:
    # tomllib reports neither with a position: the key is found from the text
    for text, key, words in (
        (EFFECTOR + "[gains]\nKp = " + "[" * 3000 + "]" * 3000 + "\n", "gains.Kp", "nest"),
        (EFFECTOR + "[gains]\nKp = " + "9" * 5000 + "\n", "gains.Kp", "4300 digits"),
        (TELEOP + '[params."slave"]\nM5 = ' + "9" * 5000 + "  # heavy\n", "params.slave.M5", "digits"),
        ("gains = { master = { Kd = " + "9" * 5000 + " } }\n" + TELEOP, "gains", "digits"),
    ):
        err = _error(text)
        assert err.key == key and words in err.message, (err.key, err.message)


# --------------------------------------------------------------------------- device tables

PROBLEMS = Path(__file__).resolve().parent.parent / "teleop_design" / "problems"

# A mass-damper slave commanded in A, without a velocity or force sensor (the shared table).
SLAVE_SS = (Path(__file__).resolve().parent / "data" / "statespace_slave.toml").read_text()
SS_TELEOP = TELEOP + SLAVE_SS + "[gains.slave]\nKp = 100.0\n"
SS_EFFECTOR = EFFECTOR + SLAVE_SS.replace("system.slave", "system.device") + "[gains]\nKp = 100.0\n"


def _slave_device(**load: float) -> StateSpaceDevice:
    return StateSpaceDevice(
        [[0.0, 1.0], [0.0, -2.0]], [[0.0, 0.0], [3.0, 0.5]],
        [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]], None,
        inputs=("u", "F_port"), outputs=("x", "v", "x_port", "v_port"),
        ports={"command": "u", "position": "x", "interaction_force": "F_port",
               "interaction_position": "x_port", "interaction_velocity": "v_port"},
        units={"u": "A"}, **load)


def test_statespace_side_equals_the_python_built_device() -> None:
    pr = parse_problem(SS_TELEOP + "[params.slave]\nKe = 1000.0\nB6 = 2.0\n")
    tel = pr.system
    assert isinstance(tel, Teleoperator)
    assert tel.master == Params() and tel.master_order == 5  # Table 1 stays the default
    assert tel.slave == _slave_device(Ke=1000.0, B6=2.0)
    assert tel.gain_unit("slave.Kp") == "A/m" and tel.gain_unit("master.Kp") == "V/m"
    assert pr.file_key("slave.Ke") == "params.slave.Ke"
    assert pr.file_key("slave.B") == "system.slave.B"
    assert pr.file_key("slave.ports.force") == "system.slave.ports.force"
    assert pr.file_key("slave.units.x") == "system.slave.units.x"


def test_statespace_effector_and_shared_contact_load() -> None:
    pr = parse_problem(SS_EFFECTOR + "[params]\nKe = 500.0\n")
    assert isinstance(pr.system, Effector)
    assert pr.system.device == _slave_device(Ke=500.0)
    assert pr.gains == {"Kp": 100.0}
    assert pr.file_key("Ke") == "params.Ke" and pr.file_key("A") == "system.device.A"
    # the shared [params] contact load applies to both sides of a teleoperator
    tel = parse_problem(SS_TELEOP + "[params]\nKe = 500.0\n").system
    assert tel.slave.Ke == 500.0 and tel.master.Ke == 500.0


def test_table1_device_table_and_orders() -> None:
    tel = parse_problem(TELEOP + '[system.master]\nmodel = "table1"\norder = 3\n').system
    assert tel.master_order == 3 and tel.slave_order == 5
    # the same order in [system] and in the device table is accepted
    tel = parse_problem(TELEOP.replace('"\n', '"\nmaster_order = 2\n', 1)
                        + "[system.master]\norder = 2\n").system
    assert tel.master_order == 2
    assert parse_problem(EFFECTOR + "[system.device]\norder = 3\n").system.order == 3


def test_docstring_example_device_table_parses() -> None:
    import teleop_design.problem_file as pf

    doc = pf.__doc__ or ""
    start = doc.index("    [system.slave]\n    model")
    block = doc[start:doc.index("\n\n", start)]
    table = "\n".join(line[4:] for line in block.splitlines())
    dev = parse_problem(TELEOP + table + "\n").system.slave
    assert isinstance(dev, StateSpaceDevice) and dev.command_unit == "A"
    assert dev.velocity_source == "measured" and dev.has_force_sensor


@pytest.mark.parametrize("name", ["statespace_effector", "statespace_teleoperator"])
def test_shipped_raw_state_spaces_are_table1_to_every_digit(name: str) -> None:
    # The files' matrices are written with repr(): they read back exactly as the Table 1
    # plant the library builds from Params() (model.md section 1).
    system = load_problem(PROBLEMS / f"{name}.toml").system
    ref = effector_plant(Params(), 5)
    devices = [system.device] if isinstance(system, Effector) else [
        system.device("master"), system.device("slave")]
    for dev in devices:
        assert isinstance(dev, StateSpaceDevice)
        assert np.array_equal(dev.A, ref.A) and np.array_equal(dev.B, ref.B)
        assert np.array_equal(dev.C, ref.C) and np.array_equal(dev.D, ref.D)
        assert dev.plant().C.tolist() == ref.C.tolist()


@pytest.mark.parametrize(("name", "table1", "paper"), [
    ("statespace_effector", "fig4a", 32805.690),
    ("statespace_teleoperator", "fig7a", 22805.690),
])
def test_shipped_raw_state_spaces_give_the_table1_stability_limits(name, table1, paper) -> None:
    limits = []
    for file in (name, table1):
        pr = load_problem(PROBLEMS / f"{file}.toml")
        path = path_along(pr.system, pr.gains, pr.locus.vary)
        limits.append([c.gain for c in root_locus(path, 1e3, 5e4).limits.crossings])
    ss, t1 = limits
    assert len(ss) == len(t1) == 1
    # The paper (section 4.1) gives the limits to 1e-3 V/m (32805.690, 22805.690).
    assert ss[0] == pytest.approx(paper, abs=5e-4)
    # The same matrices by another route: equal to the crossings' precision (1e-9 relative,
    # the exact crossing's bisection tolerance, far above rounding at this conditioning).
    assert ss[0] == pytest.approx(t1[0], rel=1e-9)


_NO_PORT = SS_TELEOP.replace('position = "x"\n', "")


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        (SS_TELEOP.replace("A = [[0.0, 1.0], [0.0, -2.0]]", "A = [[0.0, 1.0]]"),
         "system.slave.A", "square"),
        (SS_TELEOP.replace("B = [[0.0, 0.0], [3.0, 0.5]]", "B = [[0.0, 0.0]]"),
         "system.slave.B", "B must be 2 x 2"),
        (SS_TELEOP.replace("C = [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]",
                           "C = [[1.0], [0.0], [1.0], [0.0]]"), "system.slave.C", "C must be 4 x 2"),
        (SS_TELEOP.replace("inputs =", "D = [[0.0]]\ninputs ="), "system.slave.D", "D must be 4 x 2"),
        (SS_TELEOP.replace("-2.0", "nan"), "system.slave.A", "finite"),
        (SS_TELEOP.replace("-2.0", "-inf"), "system.slave.A", "finite"),
        (SS_TELEOP.replace("-2.0", '"fast"'), "system.slave.A", "real numbers"),
        (SS_TELEOP.replace("-2.0", "true"), "system.slave.A", "real numbers"),
        (SS_TELEOP.replace("[0.0, -2.0]", "[[0.0], [-2.0]]"), "system.slave.A", "real numbers"),
        (SS_TELEOP.replace("[3.0, 0.5]", "[[[3.0]], 0.5]"), "system.slave.B", "real numbers"),
        (SS_TELEOP.replace("[0.0, -2.0]", "[0.0]"), "system.slave.A", "rows of equal length"),
        (SS_TELEOP.replace("-2.0", "1" + "0" * 400), "system.slave.A", "beyond float64"),
        (SS_TELEOP.replace('position = "x"', 'position = "y"'), "system.slave.ports.position",
         "no signal of the model"),
        (SS_TELEOP.replace('command = "u"', 'command = "x"'), "system.slave.ports.command",
         "must be an input; it is an output"),
        (SS_TELEOP.replace('units = { u = "A" }', 'units = { u = "A", x = "mm" }'),
         "system.slave.units.x", "position in m"),
        (SS_TELEOP.replace('units = { u = "A" }', 'units = { u = "A", z = "m" }'),
         "system.slave.units.z", "no signal"),
        (SS_TELEOP.replace('command = "u"', 'command = "u"\ntorque = "u"'),
         "system.slave.ports.torque", "unknown port"),
        (_NO_PORT, "system.slave.ports.position", "must declare its position port"),
        (SS_TELEOP.replace('[system.slave.ports]\ncommand = "u"\nposition = "x"\n'
                           'interaction_force = "F_port"\ninteraction_position = "x_port"\n'
                           'interaction_velocity = "v_port"\n', ""),
         "system.slave.ports", "is missing"),
        (SS_TELEOP.replace("A = [[0.0, 1.0], [0.0, -2.0]]\n", ""), "system.slave.A", "is missing"),
        (SS_TELEOP.replace('inputs = ["u", "F_port"]', 'inputs = "u"'), "system.slave.inputs",
         "list of signal names"),
        (SS_TELEOP.replace('"statespace"', '"statespac"'), "system.slave.model",
         "did you mean 'statespace'"),
        (SS_TELEOP.replace('"statespace"', '"statespace"\norder = 2'), "system.slave.order",
         "Table 1 device"),
        (SS_TELEOP.replace('"statespace"', '"statespace"\nAA = 1'), "system.slave.AA",
         "unknown key"),
        (SS_TELEOP.replace('kind = "teleoperator"', 'kind = "teleoperator"\nslave_order = 3'),
         "system.slave_order", "statespace device"),
        (TELEOP.replace('"\n', '"\nmaster_order = 2\n', 1) + "[system.master]\norder = 3\n",
         "system.master.order", "give the order once"),
        (SS_TELEOP + "[params.slave]\nK4 = 1.0\n", "params.slave.K4",
         "the slave is a statespace device; its parameters are Ke, B6, M6"),
        (SS_TELEOP + "[params]\nK4 = 1.0\n", "params.K4", "put it in [params.master]"),
        (SS_EFFECTOR + "[params]\nR = 1.0\n", "params.R", "the device is a statespace device"),
        (SS_TELEOP + "[params.slave]\nKe = -1.0\n", "params.slave.Ke", "non-negative"),
        (SS_TELEOP + "Kf = 0.5\n", "gains.slave.Kf", "needs a force sensor"),
        (SS_EFFECTOR + "Kf = 0.5\n", "gains.Kf", "needs a force sensor"),
        (SS_TELEOP + '[locus]\nvary = "slave.K4"\n', "locus.vary",
         "the slave is a statespace device; its parameters are Ke, B6, M6"),
        (SS_EFFECTOR + '[locus]\nvary = "K4"\n', "locus.vary", "the device is a statespace"),
    ],
)
def test_bad_models_name_the_file_key(text: str, key: str, words: str) -> None:
    err = _error(text)
    assert err.key == key, str(err)
    assert words in err.message, str(err)
    assert str(err).startswith(f"p.toml: {key}: ") and "\n" not in str(err)


def test_kf_zero_without_force_sensor_is_accepted() -> None:
    assert parse_problem(SS_TELEOP + "Kf = 0.0\n").gains["slave.Kf"] == 0.0


def test_problem_from_dict_takes_numpy_matrices() -> None:
    data = {
        "system": {"kind": "effector", "device": {
            "model": "statespace", "A": np.array([[0.0, 1.0], [0.0, -2.0]]),
            "B": np.array([[0.0, 0.0], [3.0, 0.5]]), "C": np.eye(4, 2) + np.eye(4, 2, -2),
            "inputs": ["u", "F_port"], "outputs": ["x", "v", "x_port", "v_port"],
            "units": {"u": "A"},
            "ports": {"command": "u", "position": "x", "interaction_force": "F_port",
                      "interaction_position": "x_port", "interaction_velocity": "v_port"}}},
    }
    assert problem_from_dict(data).system.device == _slave_device()


_DESIGN = '''[design]
method = "nlp"
objectives = ["intersystem_stiffness", "drag"]
[design.variables]
Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }
[[design.scenarios]]
name = "contact"
'''


def test_design_scenarios_of_a_state_space_side() -> None:
    from teleop_design.problem_file import parse_design

    pr = parse_problem(SS_TELEOP + _DESIGN + "params = { master = { M5 = 3.0 }, slave = { Ke = 100.0 } }\n")
    spec = parse_design(pr.design, pr.system, pr.gains, "p.toml")
    tel = spec.scenarios[1].system
    assert tel.slave == _slave_device(Ke=100.0) and tel.master == Params().replace({"M5": 3.0})
    for params, key, words in [
        ("{ M5 = 3.0 }", "design.scenarios[0].params.M5", "the slave is a statespace device"),
        ("{ slave = { K4 = 1.0 } }", "design.scenarios[0].params.slave.K4",
         "its parameters are Ke, B6, M6"),
        ("{ slave = { Ke = -1.0 } }", "design.scenarios[0].params.slave.Ke", "non-negative"),
    ]:
        err = _error(SS_TELEOP + _DESIGN + f"params = {params}\n")
        assert err.key == key and words in err.message, str(err)


def test_a_force_gain_design_variable_without_a_force_sensor_names_its_file_key():
    """A design variable Kf on a side whose device declares no force port is refused where the
    [design] table is read, naming the variable's key (tied: the plain name)."""
    side = """
[system]
kind = "teleoperator"
[system.master]
model = "statespace"
A = [[0.0, 1.0], [0.0, -10.0]]
B = [[0.0, 0.0], [50.0, 5.0]]
C = [[1.0, 0.0]]
inputs = ["i", "F_hand"]
outputs = ["x"]
units = { i = "A" }
[system.master.ports]
command = "i"
position = "x"
interaction_force = "F_hand"
interaction_position = "x"
[design]
method = "nlp"
points = 3
objectives = ["intersystem_stiffness", "drag"]
[design.variables]
"""
    exc = _error(side + '"master.Kf" = { low = 0.001, high = 0.1 }\n')
    assert exc.key == "design.variables.master.Kf" and "force sensor" in str(exc)
    exc = _error(side + "Kf = { low = 0.001, high = 0.1, tied = true }\n")
    assert exc.key == "design.variables.Kf"
    # the slave (Table 1) has one: its own Kf is a valid variable
    parse_problem(side + '"slave.Kf" = { low = 0.001, high = 0.1 }\n', "p.toml")
