"""`teleop-design analyze` with a long exact channel delay, CPU seconds, in one run.

The problem: the paper's teleoperator (Table 1 both sides, fifth order), Kp = 50 V/m each side,
``[channel] model = "delay"`` with T = 1 s and 3 s each way (a link to orbit), written to a
temporary directory. Baseline in the same run: the same problem with ``model = "none"`` (the
command's start-up, imports and delay-free analysis). Each row is the CPU time (user + system)
of a fresh ``teleop-design analyze`` process, the best of ``--repeats`` runs. Run:

    PYTHONPATH=. /tmp/venv/bin/python benchmarks/bench_analyze.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

PROBLEM = """title = "Teleoperator, Kp = 50 V/m, channel {model} {T} s each way"
[system]
kind = "teleoperator"
master_order = 5
slave_order = 5
[params]
preset = "paper"
[gains.master]
Kp = 50.0
[gains.slave]
Kp = 50.0
[channel]
model = "{model}"
{T_line}
"""


def cpu_of(path: Path) -> tuple[float, str]:
    """CPU seconds of one ``teleop-design analyze path`` process, and its output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(
        [sys.executable, "-c", "import sys; from teleop_design.cli import main; "
         "sys.exit(main(sys.argv[1:]))", "analyze", str(path)],
        capture_output=True, text=True, check=True, env=os.environ.copy(),
    ).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        cases = [("none", None), ("delay", 1.0), ("delay", 3.0)]
        base = None
        for model, T in cases:
            f = Path(d) / f"{model}_{T}.toml"
            f.write_text(PROBLEM.format(model=model, T=T, T_line="" if T is None else f"T = {T}"))
            runs = [cpu_of(f) for _ in range(args.repeats)]
            t = min(r for r, _ in runs)
            margin = [ln.strip() for ln in runs[0][1].splitlines()
                      if "common gain margin" in ln or "critical Ke" in ln]
            if base is None:
                base = t
                print(f"no delay (baseline)   {t:6.2f} s CPU  {'; '.join(margin)}", flush=True)
            else:
                print(f"exact delay {T:g} s     {t:6.2f} s CPU  ({t / base:.2f}x the baseline, "
                      f"{t - base:.2f} s more)  {'; '.join(margin)}", flush=True)


if __name__ == "__main__":
    main()
