"""Every design script in ``examples/`` runs in its quick mode and states its outcome.

Each script is run as a user would run it (a subprocess, from the repository root) with
``TELEOP_QUICK=1`` (``delay_1ms.py`` with ``--quick`` instead); it must exit with status 0 and print a
recommendation whose verification verdict is stated, or the outcome that replaced it. The
user-device examples (their own state space or transfer function) print each gain in the unit
of its side's command, which the test checks gain by gain.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


FLAG = "delay_1ms.py"  # run with --quick instead of TELEOP_QUICK=1

USER_DEVICES = {
    # script: the unit each recommended gain must print with (the master of haptic_handle.py
    # is current-commanded, A; every other side takes a voltage, V)
    "haptic_handle.py": {"master.Kp": "A/m", "master.Kd": "A·s/m", "slave.Kp": "V/m",
                         "slave.Kf": "V/N"},
    "tf_device.py": {"master.Kp": "V/m", "slave.Kp": "V/m", "master.Kf": "V/N"},
}


def _run(script: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "TELEOP_QUICK"}
    env.update(OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    args: tuple[str, ...] = ()
    if script.name == FLAG:
        args = ("--quick",)
    else:
        env["TELEOP_QUICK"] = "1"
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=1800)


def test_every_issue_example_is_present() -> None:
    names = {p.name for p in EXAMPLES}
    assert {"delay_1ms.py", "delay_5ms.py", "delay_20ms.py", "heavy_payload.py",
            "unequal_sides.py", *USER_DEVICES} <= names


TABLE1 = [p for p in EXAMPLES if p.name not in USER_DEVICES]


@pytest.mark.parametrize("script", TABLE1, ids=[p.name for p in TABLE1])
def test_example_runs_quick_and_states_its_outcome(script: Path) -> None:
    res = _run(script)
    assert res.returncode == 0, res.stderr[-3000:]
    out = res.stdout
    assert "quick mode" in out
    assert "recommendation:" in out and "front: method" in out
    verdict = [line for line in out.splitlines() if "VERIFIED" in line]
    outcome = "no design to recommend" in out or "no design on the front" in out
    assert verdict or outcome, out[-2000:]
    if verdict:
        # the verdict is followed by its reasons when the design failed a check
        assert verdict[-1].startswith(("VERIFIED:", "NOT VERIFIED:"))
        assert "gains:" in out and "V/m" in out and "N·s/m" in out



@pytest.mark.parametrize("script", sorted(USER_DEVICES))
def test_user_device_example_prints_its_gains_in_their_units(script: str) -> None:
    res = _run(ROOT / "examples" / script)
    assert res.returncode == 0, res.stderr[-3000:]
    out = res.stdout
    assert "quick mode" in out and "front: method nlp" in out and "recommendation:" in out
    assert "no design to recommend" not in out, out[-2000:]
    lines = out.splitlines()
    start = lines.index("gains:") + 1
    rows = lines[start:start + next(i for i, g in enumerate(lines[start:]) if g[:2] != "  ")]
    printed = {}
    for row in rows:
        name, _, rest = row.partition("=")
        value, _, unit = rest.strip().partition(" ")
        assert float(value) >= 0, row
        printed[name.strip()] = unit
    # exactly the gains each side has: no master.Kf on the handle, no slave.Kf on the
    # identified slave (neither has a force sensor)
    assert printed == USER_DEVICES[script], out[-2000:]
    assert any(g.startswith("intersystem_stiffness = ") and g.endswith(" N/m") for g in lines)
    assert any(g.startswith("drag = ") and " N·s/m" in g for g in lines)
    # quick mode does not simulate; the full run prints VERIFIED: or NOT VERIFIED:
    assert "verification: not run (quick mode)" in lines
