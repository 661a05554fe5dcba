"""A 50-condition design study on 1 and 2 local workers: the wall-time ratio, and the maps equal.

The study: the default design problem's system and variables (the paper's teleoperator, tied
Kp and Kf) with the constraints common gain margin 1.5 and min damping 0.02, nlp fronts of 3
points, no verification and no refinement (the cost is the fronts'), over 10 channel delays
(0.5 to 5 ms) times 5 slave load masses (1 to 10 kg). Both runs are in this process, one after
the other, without an output directory (nothing kept, nothing resumed); the 2-worker run
includes starting its pool (the workers import the package). Nothing is asserted about time;
the maps must be equal (each condition depends on its inputs only). Run from the repository
root:

    /tmp/venv/bin/python benchmarks/bench_study.py
    /tmp/venv/bin/python benchmarks/bench_study.py --delays 4 --payloads 2   # 8 conditions
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only add overhead

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from teleop_design.synthesis.study import available_cores, study, without_timing

PROBLEM = """\
title = "benchmark study problem"
[system]
kind = "teleoperator"
[params]
preset = "paper"
[channel]
model = "delay"
T = 0.002
[design]
method = "nlp"
points = 3
[design.variables]
Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }
Kf = { low = 0.0, high = 0.08, tied = true }
[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays", type=int, default=10)
    ap.add_argument("--payloads", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2, help="the parallel run's workers")
    a = ap.parse_args()
    delays = [float(f"{x:.6g}") for x in np.linspace(0.0005, 0.005, a.delays)]
    payloads = [float(f"{x:.6g}") for x in np.geomspace(1.0, 10.0, a.payloads)]
    with tempfile.TemporaryDirectory() as d:
        Path(d, "problem.toml").write_text(PROBLEM, encoding="utf-8")
        Path(d, "study.toml").write_text(
            f'problem = "problem.toml"\nmax_drag = 150.0\nverify = false\n[conditions]\n'
            f'delay = {delays}\n"slave.M5" = {payloads}\n', encoding="utf-8")
        n = a.delays * a.payloads
        print(f"{n} conditions; {available_cores()} cores available")
        times, maps = {}, {}
        for w in (1, a.workers):
            t0, c0 = time.perf_counter(), time.process_time()
            res = study(Path(d, "study.toml"), workers=w, out=False)
            times[w] = (time.perf_counter() - t0, time.process_time() - c0,
                        sum(r["seconds"] for r in res.records))
            maps[w] = [without_timing(r) for r in res.records]
            print(f"  {w} worker(s): {times[w][0]:.1f} s wall", flush=True)
    print(f"{'workers':>8} {'wall s':>9} {'CPU s here':>11} {'CPU s conditions':>17} "
          f"{'s/condition':>12}")
    for w, (wall, cpu, inside) in times.items():
        print(f"{w:>8} {wall:>9.1f} {cpu:>11.1f} {inside:>17.1f} {wall / n:>12.2f}")
    print(f"speed-up of {a.workers} workers over 1 (wall): "
          f"{times[1][0] / times[a.workers][0]:.2f}x")
    print("maps equal:", maps[1] == maps[a.workers])


if __name__ == "__main__":
    main()
