"""Root locus of the twelfth-order model: teleop-design against python-control.

The model: the paper's teleoperator (two fifth-order effectors, Table 1) with a first-order
lag channel of T = 0.5 ms each way (paper section 5, "each delay adds another order"),
Kp,slave = 1e4 V/m, Kf = Kd = 0, varying Kp,master over the same 2000 gains (geomspace
1 V/m .. 1e6 V/m) with

- ``teleop_design.analysis.locus.root_locus(path, gains=...)`` (the whole call: exact
  crossings and stable intervals, batched eigenvalues, branch sorting, zeros), and
- ``control.root_locus_map(L, gains)`` on the same loop: along the gain the closed-loop
  matrix is ``A0 + k b cᵀ``, so ``det(sI − A0 − k b cᵀ) = det(sI − A0) (1 + k L(s))`` with
  ``L(s) = −cᵀ (sI − A0)⁻¹ b``, given to python-control as a state space.

Times are medians of 11 repeats, both methods in this process, interleaved repeat by repeat
(so that a busy machine slows both alike); the speed-up is the median of the paired ratios. Accuracy: largest
relative pole error (poles matched one to one) against numpy eigenvalues of the closed-loop
matrix rebuilt from the model at every gain.

Run: ``/work/venv/bin/python benchmarks/bench_locus.py``. Prints a table; asserts nothing.
"""

from __future__ import annotations

import statistics
import time

import control
import numpy as np
from scipy.optimize import linear_sum_assignment

from teleop_design.analysis.locus import root_locus
from teleop_design.analysis.path import path_along
from teleop_design.models import Channel, Teleoperator

T_LAG = 0.5e-3  # s, each way
GAINS = {"slave.Kp": 1e4}  # V/m
N_GAINS = 2000
REPEATS = 11


def model() -> tuple[Teleoperator, object]:
    system = Teleoperator().with_channels(Channel("lag", T_LAG))
    return system, path_along(system, GAINS, "master.Kp")


def siso_loop(path) -> control.StateSpace:
    """``L(s) = −cᵀ (sI − A0)⁻¹ b`` with ``A1 = b cᵀ`` (rank one, from the SVD)."""
    U, s, Vt = np.linalg.svd(path.A1)
    if s[1] > 1e-12 * s[0]:
        raise RuntimeError("the varied gain does not enter with rank one")
    b, c = U[:, :1] * s[0], Vt[:1]
    return control.ss(path.A0, b, -c, np.zeros((1, 1)))


def paired_times(fns, repeats: int = REPEATS) -> list[list[float]]:
    """Wall times of each function, interleaved repeat by repeat so both see the same load."""
    for fn in fns:
        fn()  # warm-up
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, out in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
    return times


def max_relative_error(poles: np.ndarray, reference: np.ndarray) -> float:
    worst = 0.0
    for got, want in zip(poles, reference):
        cost = np.abs(got[:, None] - want[None, :]) / np.abs(want)[None, :]
        r, c = linear_sum_assignment(cost)
        worst = max(worst, float(np.max(cost[r, c])))
    return worst


def main() -> None:
    system, path = model()
    ks = np.geomspace(1.0, 1e6, N_GAINS)
    L = siso_loop(path)

    ours = root_locus(path, gains=ks)
    theirs = control.root_locus_map(L, ks)
    t_o, t_t = paired_times([lambda: root_locus(path, gains=ks),
                             lambda: control.root_locus_map(L, ks)])
    t_ours, t_theirs = statistics.median(t_o), statistics.median(t_t)
    ratio = statistics.median(b / a for a, b in zip(t_o, t_t))

    reference = np.array([
        np.linalg.eigvals(system.closed_loop({**GAINS, "master.Kp": k}).realize().A) for k in ks
    ])
    e_ours = max_relative_error(ours.poles, reference)
    e_theirs = max_relative_error(np.asarray(theirs.loci), reference)

    n = path.n_dynamic
    print(f"Root locus, order {n}, {N_GAINS} gains (master.Kp 1 .. 1e6 V/m), "
          f"median of {REPEATS}")
    print(f"{'method':<38} {'time [ms]':>10} {'max rel. pole error':>20}")
    print(f"{'teleop_design root_locus(gains=...)':<38} {1e3 * t_ours:>10.1f} {e_ours:>20.1e}")
    print(f"{'python-control root_locus_map':<38} {1e3 * t_theirs:>10.1f} {e_theirs:>20.1e}")
    print(f"speed-up (python-control / teleop_design), median of paired ratios: {ratio:.1f}x"
          "  (aim >= 4x)")


if __name__ == "__main__":
    main()
