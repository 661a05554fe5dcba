"""Pareto fronts of the default design problem: nlp against grid and against pymoo's NSGA-II.

The problem is ``teleop_design/problems/design_default.toml``: the paper's teleoperator with
a 2 ms pure delay each way, tied Kp (200 to 2e4 V/m, log) and tied Kf (0 to 0.08 V/N), the
constraints common gain margin 1.5, min damping 0.02, stable for every channel delay up to
3 ms and every contact stiffness up to 1e5 N/m. Fronts of 25 points, maximise intersystem
stiffness (N/m) against slew drag (N·s/m).

- **nlp**: ``pareto_front(spec, method="nlp", points=25)`` (when ``teleop_design.synthesis.nlp``
  is importable).
- **grid**: ``grid_front`` at rising resolution (``--resolutions``), until its hypervolume is
  within 1 % of nlp's or a run takes longer than ``--grid-budget`` seconds: the model
  evaluations and time the grid needs for the same front quality.
- **NSGA-II** (pymoo, the benchmark-only ``bench`` extra) with the same exact evaluation as
  its black box (``evaluate``: objectives and every constraint as ``g <= 0``, normalised by
  the bound), stopped at the same wall time as nlp (designs asked for after the time is up
  are not evaluated, so the last generation does not overrun) (and, with ``--nsga-factor``, at that
  many times it too). Its front is the feasible non-dominated set of every design it
  evaluated (its whole archive, not only the last population), spread to 25 points as the
  others are.

Every hypervolume in the table is against one shared reference: the union rule of
``teleop_design.synthesis.base.reference_point`` over every front of the run. Times are wall
times in this process; nothing is asserted about them. Run from the repository root:

    /work/venv/bin/python benchmarks/bench_design.py
    /work/venv/bin/python benchmarks/bench_design.py --resolutions 16x4,32x8 --grid-budget 60
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only add overhead

import argparse
import importlib.util
import time
from pathlib import Path

import numpy as np

from teleop_design.problem_file import load_problem, parse_design
from teleop_design.synthesis.base import assemble_front, hypervolume_of, reference_point
from teleop_design.synthesis.evaluate import evaluate
from teleop_design.synthesis.front import pareto_front
from teleop_design.synthesis.grid import grid_front
from teleop_design.synthesis.result import Evaluation, Front
from teleop_design.synthesis.spec import SENSE, DesignSpec

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "teleop_design" / "problems" / "design_default.toml"
POINTS = 25


def load_spec() -> DesignSpec:
    p = load_problem(PROBLEM)
    return parse_design(p.design, p.system, p.gains)


def nsga2_front(spec: DesignSpec, seconds: float, *, pop_size: int, seed: int) -> Front:
    """NSGA-II on the exact evaluation, stopped after ``seconds`` of wall time."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize
    from pymoo.termination.max_time import TimeBasedTermination

    t0 = time.perf_counter()
    names = [c.name for c in evaluate(spec, spec.gains([_value(v, 0.5) for v in spec.variables])).constraints]
    archive: list[Evaluation] = []
    sign = np.array([-1.0 if SENSE[o] == "max" else 1.0 for o in spec.objectives])

    class Design(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=len(spec.variables), n_obj=2, n_ieq_constr=len(names),
                             xl=0.0, xu=1.0)

        def _evaluate(self, X, out, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003
            F = np.zeros((X.shape[0], 2))
            G = np.zeros((X.shape[0], len(names)))
            for r, x in enumerate(X):
                if time.perf_counter() - t0 > seconds:  # out of time: end this generation now
                    F[r], G[r] = 1e30, 1.0
                    continue
                g = spec.gains([_value(v, t) for v, t in zip(spec.variables, x)])
                try:
                    ev = evaluate(spec, g)
                except ValueError:  # an analysis that cannot be made: count it as infeasible
                    F[r], G[r] = 1e30, 1.0
                    continue
                archive.append(ev)
                F[r] = [sign[j] * ev.objectives[o] for j, o in enumerate(spec.objectives)]
                by = {c.name: c for c in ev.constraints}
                for j, n in enumerate(names):
                    c = by[n]
                    scale = max(abs(c.limit), 1.0)
                    miss = (c.limit - c.value) if c.sense == ">=" else (c.value - c.limit)
                    G[r, j] = miss / scale  # an unbounded margin (inf) is -inf: met
            F[~np.isfinite(F)] = 1e30
            out["F"], out["G"] = F, np.nan_to_num(G, nan=1.0, posinf=1.0, neginf=-1.0)

    minimize(Design(), NSGA2(pop_size=pop_size), TimeBasedTermination(seconds), seed=seed,
             verbose=False)
    return assemble_front(spec, "nsga2", archive, points=POINTS,
                          count=len(archive) * len(spec.scenarios),
                          seconds=time.perf_counter() - t0,
                          extra={"designs": len(archive), "pop_size": pop_size})


def _value(var, t: float) -> float:  # noqa: ANN001
    t = float(np.clip(t, 0.0, 1.0))
    if var.scale == "log":
        return float(var.low * (var.high / var.low) ** t)
    return float(var.low + t * (var.high - var.low))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolutions", default="16x4,32x8,64x16,128x32,256x64",
                    help="grid resolutions to try, in order (Kp x Kf)")
    ap.add_argument("--grid-budget", type=float, default=600.0,
                    help="stop raising the grid resolution after a run longer than this (s)")
    ap.add_argument("--nsga-factor", type=float, default=4.0,
                    help="also run NSGA-II for this many times nlp's time (0: not)")
    ap.add_argument("--pop-size", type=int, default=20, help="NSGA-II population")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    spec = load_spec()
    rows: list[tuple[str, Front]] = []

    have_nlp = importlib.util.find_spec("teleop_design.synthesis.nlp") is not None
    nlp = None
    if have_nlp:
        nlp = pareto_front(spec, method="nlp", points=POINTS, rng=np.random.default_rng(0))
        rows.append(("nlp", nlp))
        print(f"nlp: {nlp.status.value}, {len(nlp.points)} points, {nlp.seconds:.1f} s", flush=True)
    else:
        print("nlp: teleop_design.synthesis.nlp is not importable; grid and NSGA-II only")

    # grid at rising resolution until within 1 % of nlp's hypervolume (or the budget)
    for text in args.resolutions.split(","):
        res = tuple(int(x) for x in text.lower().split("x"))
        g = grid_front(spec, POINTS, resolution=res)
        rows.append((f"grid {text}", g))
        line = f"grid {text}: {g.status.value}, {len(g.points)} points, {g.seconds:.1f} s"
        if nlp is not None and nlp.points:
            ref = reference_point(spec, g, nlp)
            ratio = hypervolume_of(g.points, spec, ref) / hypervolume_of(nlp.points, spec, ref)
            line += f", hypervolume / nlp's = {ratio:.4f}"
            print(line, flush=True)
            if ratio >= 0.99:
                break
        else:
            print(line, flush=True)
        if g.seconds > args.grid_budget:
            break

    budget = nlp.seconds if nlp is not None else rows[-1][1].seconds
    factors = [1.0] + ([args.nsga_factor] if args.nsga_factor > 0 else [])
    if importlib.util.find_spec("pymoo") is None:
        print("pymoo is not installed (pip install teleop-design[bench]); NSGA-II skipped")
    else:
        for f in factors:
            n = nsga2_front(spec, f * budget, pop_size=args.pop_size, seed=args.seed)
            rows.append((f"NSGA-II {f:g}x time", n))
            print(f"NSGA-II at {f:g}x: {n.status.value}, {len(n.points)} points, "
                  f"{n.extra.get('designs')} designs, {n.seconds:.1f} s", flush=True)

    ref = reference_point(spec, *[fr for _, fr in rows])
    base = next((fr for name, fr in rows if name == "nlp"), None)
    hv0 = hypervolume_of(base.points, spec, ref) if base is not None else None
    print()
    print("Default design problem (2 ms delay each way), 25-point fronts; hypervolume against "
          f"the shared reference ({ref[0]:.6g} N/m, {ref[1]:.6g} N·s/m), in N/m · N·s/m.")
    print()
    head = ("method", "status", "points", "hypervolume", "HV / nlp", "model evals", "evals / nlp",
            "time (s)", "time / nlp")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, fr in rows:
        hv = hypervolume_of(fr.points, spec, ref)
        cells = [
            name, fr.status.value, str(len(fr.points)), f"{hv:.5g}",
            f"{hv / hv0:.4f}" if hv0 else "-", str(fr.evaluations),
            f"{fr.evaluations / base.evaluations:.3g}" if base is not None and base.evaluations else "-",
            f"{fr.seconds:.1f}",
            f"{fr.seconds / base.seconds:.3g}" if base is not None else "-",
        ]
        print("| " + " | ".join(cells) + " |")
    print()
    print("Model evaluations: one closed loop at one gain set (nlp: per NLP function call and "
          "loop case; grid: per batch row, line search, point check and evaluate; NSGA-II: per "
          "evaluate). The counts follow each method's own rule (see its module), so their "
          "ratio is indicative; the times are directly comparable.")


if __name__ == "__main__":
    main()
