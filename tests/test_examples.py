"""Every design script in ``examples/`` runs in its quick mode and states its outcome.

Each script is run as a user would run it (a subprocess, from the repository root) with
``TELEOP_QUICK=1`` (``delay_1ms.py`` with ``--quick`` instead); it must exit with status 0 and print a
recommendation whose verification verdict is stated, or the outcome that replaced it.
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
            "unequal_sides.py"} <= names


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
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

