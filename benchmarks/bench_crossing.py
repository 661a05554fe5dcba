"""Exact crossing query against bisection on eigenvalues, at equal accuracy.

Three paths: the fifth-order effector along Kp (paper section 4.1, 32805 V/m), the
tenth-order teleoperator along Kp,master at Kp,slave = 1e4 V/m (22806 V/m) and the
twelfth-order one with a 0.5 ms lag each way (paper section 5; three crossings).

- exact: ``teleop_design.analysis.crossings.crossings(path)``, every crossing in [0, ∞)
  with its frequency and direction (relative error ~1e-12 on the gain);
- bisection, first limit: the best case for bisection, the first loss of stability only.
  The bracket is found by doubling from 1 (the unit of the gain), then the sign of the
  spectral abscissa (numpy eigvals of ``A0 + k A1``) is bisected to a relative width of
  1e-9, the issue's accuracy;
- scan + bisection, all crossings: the number of right-half-plane eigenvalues on a
  geometric grid of 200 points over [1e-2, 1e8] (batched eigvals), each change bisected to
  1e-9. (A grid cannot promise to see two crossings closer than its spacing; the exact
  method can.)

Every method's answer is checked against the exact one (1e-9 relative) before it is timed.
Times are medians of 31 repeats in this process, the three methods interleaved repeat by
repeat (so that a busy machine slows all alike).

Run: ``/work/venv/bin/python benchmarks/bench_crossing.py``. Prints a table; asserts nothing.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from teleop_design.analysis.crossings import crossings
from teleop_design.analysis.path import path_along
from teleop_design.models import Channel, Effector, Teleoperator

REL = 1e-9
REPEATS = 31


def cases():
    lag = Channel("lag", 0.5e-3)
    return [
        ("effector 5, Kp", path_along(Effector(), {}, "Kp")),
        ("teleop 5+5, master.Kp", path_along(Teleoperator(), {"slave.Kp": 1e4}, "master.Kp")),
        ("teleop 5+5 lag, master.Kp",
         path_along(Teleoperator().with_channels(lag), {"slave.Kp": 1e4}, "master.Kp")),
    ]


def bisect_first(A0: np.ndarray, A1: np.ndarray) -> float:
    """First loss of stability: doubling bracket, then bisection of the spectral abscissa."""
    def unstable(k: float) -> bool:
        return bool(np.max(np.linalg.eigvals(A0 + k * A1).real) > 0)

    lo, hi = 0.0, 1.0
    while not unstable(hi):
        lo, hi = hi, 2.0 * hi
    while hi - lo > REL * hi:
        mid = 0.5 * (lo + hi)
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def scan_all(A0: np.ndarray, A1: np.ndarray) -> list[float]:
    """Every change of the RHP count on a 200-point grid, each bisected to ``REL``."""
    grid = np.geomspace(1e-2, 1e8, 200)
    counts = np.sum(np.linalg.eigvals(A0[None] + grid[:, None, None] * A1[None]).real > 0, axis=1)

    def count(k: float) -> int:
        return int(np.sum(np.linalg.eigvals(A0 + k * A1).real > 0))

    out = []
    for i in np.flatnonzero(np.diff(counts)):
        lo, hi, c_lo = grid[i], grid[i + 1], counts[i]
        while hi - lo > REL * hi:
            mid = 0.5 * (lo + hi)
            if count(mid) == c_lo:
                lo = mid
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return out


def paired_times(fns) -> list[float]:
    """Median wall time of each function, the repeats interleaved so all see the same load."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(REPEATS):
        for fn, out in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]


def main() -> None:
    print(f"Crossing query at relative accuracy {REL:g}, median of {REPEATS} (times in ms)")
    head = (f"{'path':<27} {'n':>3} {'#':>2} {'exact':>7} {'bisect 1st':>10} {'ratio':>6} "
            f"{'scan+bisect':>11} {'ratio':>6}")
    print(head)
    for name, path in cases():
        A0, A1 = path.A0, path.A1
        exact = [c.gain for c in crossings(path)]
        first = bisect_first(A0, A1)
        every = scan_all(A0, A1)
        ok_first = abs(first - exact[0]) <= REL * exact[0]
        ok_all = len(every) == len(exact) and all(
            abs(a - b) <= REL * b for a, b in zip(every, exact))
        t_exact, t_first, t_all = paired_times([
            lambda path=path: crossings(path),
            lambda A0=A0, A1=A1: bisect_first(A0, A1),
            lambda A0=A0, A1=A1: scan_all(A0, A1),
        ])
        flag = "" if ok_first and ok_all else "  (disagreement!)"
        print(f"{name:<27} {path.n_dynamic:>3} {len(exact):>2} {1e3 * t_exact:>7.2f} "
              f"{1e3 * t_first:>10.2f} {t_first / t_exact:>6.2f} {1e3 * t_all:>11.2f} "
              f"{t_all / t_exact:>6.2f}{flag}")
    print("ratio = bisection time / exact time (aim >= 20x)")


if __name__ == "__main__":
    main()
