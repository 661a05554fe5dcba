"""BLAS threads: a user script that imports numpy first, with and without the library's limit.

The script makes the README's library calls on the default problem (the paper's teleoperator
under a 2 ms delay each way): for 10 gain pairs, the rightmost roots of the exact delay system
and the criteria. numpy is imported before teleop_design with no ``OPENBLAS_NUM_THREADS``, so its
BLAS starts with one thread per core, as in a user's script.

Two ways are timed, interleaved in this one process:

- **limited** (the library's behaviour): every entry point limits the BLAS to one thread for
  the call (``teleop_design._threads``, threadpoolctl);
- **unlimited** (the baseline, the behaviour before the limit): ``TELEOP_DESIGN_BLAS_THREADS=0``
  leaves the BLAS at its thread count.

on the machine as found and beside ``--busy`` more processes (default 2) that spin on the CPU, the case
where BLAS threads wait for cores. Run from the repository root::

    python benchmarks/bench_threads.py [--repeats 3] [--busy 2]
"""

from __future__ import annotations

import os

os.environ.pop("OPENBLAS_NUM_THREADS", None)  # numpy's BLAS starts with its default threads
os.environ.pop("TELEOP_DESIGN_BLAS_THREADS", None)

import argparse  # noqa: E402
import multiprocessing as mp  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402,F401  (first, as in the user's script)
from threadpoolctl import threadpool_info  # noqa: E402

from teleop_design import Channel, Teleoperator  # noqa: E402
from teleop_design.analysis.criteria import criteria  # noqa: E402
from teleop_design.analysis.delay import delay_spectrum  # noqa: E402

GAINS = [(kp, kf) for kp in (1000.0, 1500.0, 2000.0, 2500.0, 3000.0) for kf in (0.0, 0.003)]


def user_script() -> float:
    """The README's calls, 10 designs; returns a checksum so nothing is optimised away."""
    tele = Teleoperator(to_slave=Channel("delay", 0.002), to_master=Channel("delay", 0.002))
    total = 0.0
    for kp, kf in GAINS:
        gains = {"master.Kp": kp, "slave.Kp": kp, "master.Kf": kf, "slave.Kf": kf}
        total += delay_spectrum(tele.closed_loop(gains)).spectral_abscissa
        total += criteria(tele, gains).free_space.drag
    return total


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end:
        x += 1


def _timed(limited: bool) -> tuple[float, float]:
    if limited:
        os.environ.pop("TELEOP_DESIGN_BLAS_THREADS", None)
    else:
        os.environ["TELEOP_DESIGN_BLAS_THREADS"] = "0"
    t0 = time.perf_counter()
    value = user_script()
    return time.perf_counter() - t0, value


def measure(repeats: int, busy: int, budget: float) -> dict[str, list[float]]:
    """Interleaved timings; ``busy`` spinning processes beside (each stops by itself)."""
    procs = [mp.Process(target=_spin, args=(budget,), daemon=True) for _ in range(busy)]
    for p in procs:
        p.start()
    try:
        out: dict[str, list[float]] = {"limited": [], "unlimited": []}
        values = set()
        for _ in range(repeats):
            for name, limited in (("limited", True), ("unlimited", False)):
                t, v = _timed(limited)
                out[name].append(t)
                values.add(round(v, 6))
        if len(values) != 1:
            print(f"  warning: the two ways disagree: {sorted(values)}")
        return out
    finally:
        for p in procs:
            p.terminate()
            p.join()
        os.environ.pop("TELEOP_DESIGN_BLAS_THREADS", None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--busy", type=int, default=2, help="spinning processes beside (loaded case)")
    ap.add_argument("--budget", type=float, default=900.0, help="s; the spinners stop by then")
    args = ap.parse_args()
    blas = {(i["internal_api"], i["num_threads"], i.get("architecture")) for i in threadpool_info()
            if i["user_api"] == "blas"}
    print(f"cores: {os.cpu_count()}; BLAS libraries (api, threads, kernel): {sorted(blas)}")
    user_script()  # warm-up: imports, first calls
    print("| machine | limited (1 thread), s | unlimited, s | ratio (median of paired) |")
    print("| --- | --- | --- | --- |")
    for label, busy in (("as found", 0), (f"+{args.busy} busy processes", args.busy)):
        t = measure(args.repeats, busy, args.budget)
        ratio = statistics.median(u / lim for u, lim in zip(t["unlimited"], t["limited"]))
        print(f"| {label} | {min(t['limited']):.2f}–{max(t['limited']):.2f} | "
              f"{min(t['unlimited']):.2f}–{max(t['unlimited']):.2f} | {ratio:.1f}x |")


if __name__ == "__main__":
    main()
