"""The [controller] table of a problem file: a digital controller, every bad value one line
naming its key, exit status 2."""

from __future__ import annotations

import pytest

from teleop_design import DigitalController, load_problem
from teleop_design.errors import ProblemFileError

BASE = """
[system]
kind = "teleoperator"
[gains.master]
Kp = 10000
[gains.slave]
Kp = 10000
[channel]
model = "delay"
T = 0.002
"""


def _write(tmp_path, controller: str):
    p = tmp_path / "p.toml"
    p.write_text(BASE + "[controller]\n" + controller + "\n")
    return p


def test_controller_table_gives_the_digital_controller(tmp_path):
    prob = load_problem(_write(tmp_path, 'Ts = 1e-3\ncompute_delay_samples = 0.5\n'
                                         'velocity = "filtered"\nvelocity_cutoff = 600.0'))
    assert prob.system.controller == DigitalController(1e-3, 5e-4, "filtered", 600.0)


def test_no_controller_table_keeps_the_continuous_controller(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(BASE)
    assert load_problem(p).system.controller is None


@pytest.mark.parametrize("text, key", [
    ("compute_delay = 0.0", "controller.Ts"),
    ("Ts = 0", "controller.Ts"),
    ("Ts = 'fast'", "controller.Ts"),
    ("Ts = 1e-3\ncompute_delay = 2e-3", "controller.compute_delay"),
    ("Ts = 1e-3\ncompute_delay_samples = 1.5", "controller.compute_delay_samples"),
    ("Ts = 1e-3\ncompute_delay = 1e-4\ncompute_delay_samples = 0.1",
     "controller.compute_delay_samples"),
    ("Ts = 1e-3\nvelocity = 'tacho'", "controller.velocity"),
    ("Ts = 1e-3\nvelocity = 'filtered'", "controller.velocity_cutoff"),
    ("Ts = 1e-3\nvelocity_cutoff = 100.0", "controller.velocity_cutoff"),
    ("Ts = 1e-3\nvelocity = 'filtered'\nvelocity_cutoff = -1.0", "controller.velocity_cutoff"),
    ("Ts = 1e-3\nrate = 1000", "controller.rate"),
])
def test_bad_controller_value_names_its_key(tmp_path, text, key):
    with pytest.raises(ProblemFileError) as info:
        load_problem(_write(tmp_path, text))
    assert info.value.key == key


def test_a_study_over_the_sample_period_keeps_the_controllers_settings(tmp_path):
    from teleop_design.problem_file.study_file import Condition, condition_spec, study_from_dict

    problem = tmp_path / "p.toml"
    problem.write_text(BASE + """
[controller]
Ts = 1e-3
compute_delay = 5e-4
velocity = "filtered"
velocity_cutoff = 300.0
[design]
points = 3
objectives = ["intersystem_stiffness", "drag"]
[design.variables]
Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }
""")
    spec = study_from_dict({"problem": str(problem), "conditions": {"Ts": [1e-3, 2e-4]}},
                           base=tmp_path)
    for i, Ts in enumerate((1e-3, 2e-4)):
        c = condition_spec(spec, Condition(i, (("Ts", Ts),))).scenarios[0].system.controller
        # the period set, the computation delay the same half period, the filter kept
        assert c == DigitalController(Ts, 0.5 * Ts, "filtered", 300.0)


def test_a_study_over_the_sample_period_of_a_continuous_problem_adds_a_plain_controller(tmp_path):
    from teleop_design.problem_file.study_file import Condition, condition_spec, study_from_dict

    problem = tmp_path / "p.toml"
    problem.write_text(BASE + """
[design]
points = 3
objectives = ["intersystem_stiffness", "drag"]
[design.variables]
Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }
""")
    spec = study_from_dict({"problem": str(problem), "conditions": {"Ts": [5e-4]}}, base=tmp_path)
    c = condition_spec(spec, Condition(0, (("Ts", 5e-4),))).scenarios[0].system.controller
    assert c == DigitalController(5e-4)


def test_a_bad_sample_period_in_a_study_names_its_value(tmp_path):
    from teleop_design.problem_file.study_file import study_from_dict

    problem = tmp_path / "p.toml"
    problem.write_text(BASE + """
[design]
points = 3
objectives = ["intersystem_stiffness", "drag"]
[design.variables]
Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }
""")
    with pytest.raises(ProblemFileError) as info:
        study_from_dict({"problem": str(problem), "conditions": {"Ts": [1e-3, 0.0]}},
                        base=tmp_path)
    assert info.value.key == "conditions.Ts[1]"


def test_impedance_of_the_shipped_digital_problem_ends_at_nyquist():
    import json
    import math
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "teleop_design", "impedance",
                          "problems/digital_teleoperator.toml", "--json"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    d = json.loads(res.stdout)
    assert d["nyquist"] == pytest.approx(math.pi / 2e-4, rel=1e-15)
    assert d["omega"][-1] == pytest.approx(d["nyquist"], rel=1e-12)
    # Llewellyn's test ran on the fundamental two-port over the same range
    assert d["llewellyn"]["omega_range"][1] == pytest.approx(d["nyquist"], rel=1e-12)
