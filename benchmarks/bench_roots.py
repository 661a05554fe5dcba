"""Rightmost exact-delay roots against tdcpy and a Padé model, side by side in one process.

The loop: the default problem's teleoperator (problems/design_default.toml: the paper's
Table 1 on both sides, Kp = 2000 V/m tied) with ``Channel("delay", T)`` both ways, at
T = 0.5 / 2 / 10 / 100 / 1000 ms. For each delay:

- this library: ``characteristic_roots(A, delayed, count=n)`` (the rightmost rule);
- tdcpy (``tdcpy.roots(RDDE, r=α)``, every root right of ``Re s = α``, α the count line
  left of this library's roots), in the same process;
- Padé: the eigenvalues of the rational model with ``Channel("pade", T, order)`` for the
  order 6 (a typical design model).

Accuracy is against a reference: each root Newton-refined on the exact characteristic
matrix (``_newton``, a backward error of about 1e-16). "missed" counts the roots right of α
that one method has and the other lacks. The two are timed alternately, ``--repeats`` times
(default 7 below 50 ms of delay, 3 above); the times shown are medians and the ratio
tdcpy / this library is the median of the repeats' ratios (on a shared machine a run's load
changes within seconds). Run:

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. /tmp/venv/bin/python benchmarks/bench_roots.py [--repeats R] [T_ms ...]
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from teleop_design.analysis.delay import characteristic_roots
from teleop_design.analysis.delay.roots import _CACHE, _balance, _newton, _null_vector
from teleop_design.models import Channel, Teleoperator
from teleop_design.params import preset

GAINS = {"master.Kp": 2000.0, "slave.Kp": 2000.0}  # V/m, problems/design_default.toml
DELAYS = (0.5e-3, 2e-3, 10e-3, 100e-3, 1.0)


def timed(f: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def best(f: Callable[[], object], repeats: int) -> tuple[float, object]:
    out, t = None, []
    for _ in range(repeats):
        dt, out = timed(f)
        t.append(dt)
    return min(t), out


def refined(A, terms, s) -> complex:
    z, _, ok = _newton(A, terms, complex(s), _null_vector(A, terms, complex(s)))
    return z if ok else complex("nan")


def missing(a: np.ndarray, b: np.ndarray, alpha: float) -> int:
    """Roots of ``b`` right of α with no root of ``a`` within 1e-8 relative."""
    b = b[b.real > alpha]
    return int(sum(not np.any(np.abs(a - z) <= 1e-8 * max(abs(z), 1.0)) for z in b))


def row(T: float, repeats: int | None = None) -> str:
    import tdcpy

    p = preset("paper")
    loop = Teleoperator(p, p).with_channels(Channel("delay", T)).closed_loop(GAINS)
    r = loop.realize()
    n = r.A.shape[0]
    reps = repeats or (7 if T < 0.05 else 3)

    def own_roots():  # each repeat computes (characteristic_roots keeps its last results)
        _CACHE.clear()
        return characteristic_roots(r.A, r.delayed, count=n)

    own_roots()  # first call: imports and caches of scipy
    t_own, own = timed(own_roots)
    A0, terms, _ = _balance(r.A, [(t, M) for t, M in r.delayed])
    lo = float(np.min(own.roots.real))
    alpha = lo - 1e-3 * max(1.0, abs(lo))
    mats = np.stack([r.A] + [M for _, M in r.delayed], axis=2)
    tds = tdcpy.RDDE(A=mats, hA=np.array([0.0] + [t for t, _ in r.delayed]))
    try:
        own_t, tdc_t = [], []
        for _ in range(reps):  # alternately, so both see the same load
            own_t.append(timed(own_roots)[0])
            dt, (tdc, _) = timed(lambda: tdcpy.roots(tds, r=alpha))
            tdc_t.append(dt)
        ratio = float(np.median(np.array(tdc_t) / np.array(own_t)))
        t_own, t_tdc = float(np.median(own_t)), float(np.median(tdc_t))
        tdc = np.asarray(tdc, complex)
        tdc = np.r_[tdc, tdc[tdc.imag > 0].conj()]
        spread = np.array(tdc_t) / np.array(own_t)
        tdc_txt = (f"{t_tdc * 1e3:9.1f} ms ({ratio:6.2f}x, {spread.min():.2f}–{spread.max():.2f}"
                   f" over {reps})")
    except Exception as e:  # noqa: BLE001 - a benchmark row says what tdcpy did
        tdc, t_tdc = np.zeros(0, complex), float("nan")
        tdc_txt = f"failed: {type(e).__name__}"
    ref = np.array([refined(A0, terms, s) for s in own.roots])
    err = float(np.max(np.abs(ref - own.roots) / np.abs(ref)))
    pade = Teleoperator(p, p).with_channels(Channel("pade", T, 6)).closed_loop(GAINS).realize().A
    t_pade, w = best(lambda: np.linalg.eigvals(pade), 20)
    perr = float(max(np.min(np.abs(w - s)) / abs(s) for s in ref))
    return (
        f"{T * 1e3:7.1f} ms | N={own.n_nodes:4d} {own.check:6s} {t_own * 1e3:9.1f} ms  err {err:.0e}"
        f" | tdcpy {tdc_txt}  missed by tdcpy {missing(tdc, own.roots, alpha)}, by us "
        f"{missing(own.roots, tdc, alpha)} | Padé-6 {t_pade * 1e3:.2f} ms err {perr:.0e}"
    )


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("delays_ms", nargs="*", type=float)
    ap.add_argument("--repeats", type=int, default=None)
    args = ap.parse_args()
    for T in [a * 1e-3 for a in args.delays_ms] or DELAYS:
        print(row(T, args.repeats), flush=True)
