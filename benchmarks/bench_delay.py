"""Exact delay analysis against a dense Padé model of equal accuracy, in one run.

Rightmost roots: ``delay_spectrum`` (Chebyshev collocation of the generator + Newton) on the
teleoperator with a pure delay ``T`` each way, against the eigenvalues of the rational model
with Padé channels. The Padé order is raised until its rightmost roots agree with the exact
ones to the issue's promise (1e-8 relative); the best it can do (its rounding floor) is shown
too. Delay margin: ``delay_margin`` (unit-circle eigenvalue problem) against bisection on the
spectral abscissa of the Padé model of the extra delay, of the lowest order that agrees with
the exact margin to the promise.

Times are the best of several repeats, in one process; ratios are exact method / Padé. Run:

    /work/venv/bin/python benchmarks/bench_delay.py

(Dense LAPACK timings vary with BLAS threading on a loaded machine; set
``OPENBLAS_NUM_THREADS=1`` for steady figures.)
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from teleop_design.analysis.delay import characteristic_roots, delay_margin, delay_spectrum
from teleop_design.models import Channel, Teleoperator
from teleop_design.params import preset

GAINS = {"master.Kp": 5e3, "slave.Kp": 5e3}  # V/m
COUNT = 6  # rightmost roots compared
PROMISE = 1e-8


def best_time(f: Callable[[], object], repeats: int = 7) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def tele(channel: Channel) -> Teleoperator:
    p = preset("paper")
    return Teleoperator(p, p).with_channels(channel)


def _realized(loop) -> tuple[np.ndarray, tuple]:
    r = loop.realize()
    return r.A, r.delayed


def rel_err(poles: np.ndarray, roots: np.ndarray) -> float:
    return float(max(np.min(np.abs(poles - s)) / abs(s) for s in roots))


def roots_row(T: float) -> list[str]:
    loop = tele(Channel("delay", T)).closed_loop(GAINS)
    exact = delay_spectrum(loop, count=COUNT)
    ref = characteristic_roots(
        *_realized(loop), count=COUNT, min_nodes=2 * exact.n_nodes, max_nodes=400
    )
    own_err = rel_err(ref.roots, exact.roots)
    from teleop_design.analysis.delay.roots import _CACHE

    def fresh():  # each repeat computes (characteristic_roots keeps its last results)
        _CACHE.clear()
        return delay_spectrum(loop, count=COUNT)

    t_exact = best_time(fresh)
    errs = {}
    mats = {}
    for n in range(1, 11):
        A = tele(Channel("pade", T, n)).closed_loop(GAINS).realize().A
        mats[n] = A
        errs[n] = rel_err(np.linalg.eigvals(A), exact.roots)
    n_match = next((n for n in errs if errs[n] <= PROMISE), None)
    reached = n_match is not None
    n_match = n_match or 10
    n_floor = min(errs, key=errs.get)
    t_match = best_time(lambda: np.linalg.eigvals(mats[n_match]), 50)
    t_floor = best_time(lambda: np.linalg.eigvals(mats[n_floor]), 50)
    return [
        f"{T * 1e3:.1f}", f"{exact.n_nodes}", f"{own_err:.1e}", f"{t_exact * 1e3:.2f}",
        f"{n_match}{'' if reached else ' (not reached)'} ({errs[n_match]:.1e})",
        f"{t_match * 1e3:.3f}", f"{t_exact / t_match:.0f}",
        f"{n_floor} ({errs[n_floor]:.1e})", f"{t_floor * 1e3:.3f}",
    ]


def margin_row(direction: str) -> list[str]:
    system = tele(Channel("none", 0.0))
    m = delay_margin(system, GAINS, directions=direction)
    t_exact = best_time(lambda: delay_margin(system, GAINS, directions=direction), 5)
    chans = ("to_slave", "to_master") if direction == "both" else (direction,)

    def bisect(order: int) -> float:
        def pade_abscissa(d: float) -> float:
            s = system.with_channels(**{c: Channel("pade", d, order) for c in chans})
            return float(np.max(np.linalg.eigvals(s.closed_loop(GAINS).realize().A).real))

        lo, hi = 0.0, 1e-4
        while pade_abscissa(hi) < 0:
            lo, hi = hi, 2 * hi
        while hi - lo > 0.1 * PROMISE * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if pade_abscissa(mid) < 0 else (lo, mid)
        return 0.5 * (lo + hi)

    # the lowest Padé order whose margin agrees with the exact one to the promise
    order, d_pade = 10, bisect(10)
    for n in range(2, 11):
        d = bisect(n)
        if abs(d - m.margin) <= PROMISE * m.margin:
            order, d_pade = n, d
            break
    t_pade = best_time(lambda: bisect(order), 3)
    return [
        direction, f"{m.margin * 1e3:.9f}", m.method, f"{t_exact * 1e3:.1f}",
        f"{order}", f"{d_pade * 1e3:.9f}", f"{abs(d_pade - m.margin) / m.margin:.1e}",
        f"{t_pade * 1e3:.1f}", f"{t_exact / t_pade:.2f}",
    ]


def table(head: list[str], rows: list[list[str]]) -> str:
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    line = lambda r: "| " + " | ".join(c.rjust(k) for c, k in zip(r, w)) + " |"  # noqa: E731
    return "\n".join([line(head), "|" + "|".join("-" * (k + 2) for k in w) + "|"]
                     + [line(r) for r in rows])


def main() -> None:
    print(f"Teleoperator, Table 1, gains {GAINS} (V/m), pure delay T each way.\n")
    print(f"Rightmost {COUNT} roots: exact (collocation + Newton) vs Padé-model eigenvalues")
    rows = [roots_row(T) for T in (1e-3, 3e-3, 1e-2)]
    print(table(
        ["T (ms)", "nodes", "exact err", "exact (ms)", f"Padé order at {PROMISE:g}",
         "Padé eig (ms)", "ratio", "Padé best order", "eig (ms)"],
        rows,
    ))
    print("\n'exact err': change of the refined roots with twice the nodes.")
    print("'Padé best order': the order of smallest error (the rational model's rounding floor).")
    print("'ratio': exact time / Padé eig time of the model matching the promise.\n")
    print("Delay margin (extra delay in series): exact vs bisection on a Padé model")
    mrows = [margin_row(d) for d in ("both", "to_slave")]
    print(table(
        ["directions", "margin (ms)", "method", "time (ms)", f"Padé order at {PROMISE:g}",
         "bisection margin (ms)", "rel. diff", "bisection time (ms)", "ratio"],
        mrows,
    ))


if __name__ == "__main__":
    main()
