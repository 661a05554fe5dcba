"""The main job, ``teleop-design design`` (default problem, 25 points), against commit e40ae8d.

Both trees run the same command in child processes on this machine, one after the other and
interleaved over ``--repeats`` rounds, so a busy machine slows both alike. e40ae8d's code is a
git worktree (``--base``, default ``/tmp/base-e40``, created with ``git worktree add --detach``
when missing); each child gets its own ``PYTHONPATH`` (checked: the child prints the package
it imported). CPU time is the child's user + system time (``resource.getrusage
(RUSAGE_CHILDREN)`` before and after), imports included, as a user pays it.

Printed: each run's CPU seconds, the median of each tree and their ratio; both fronts'
hypervolume against one shared reference (the problem's reference point,
``teleop_design.synthesis.base.reference_point(spec)``, which both trees report in their
JSON) and their difference in %; whether each recommendation
was verified. Nothing is asserted about time. Run from the repository root:

    /tmp/venv/bin/python benchmarks/bench_main_job.py
    /tmp/venv/bin/python benchmarks/bench_main_job.py --repeats 3 --base /tmp/base-e40
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BASE_COMMIT = "e40ae8d"


def _ensure_base(path: Path) -> None:
    if (path / "teleop_design" / "__init__.py").exists():
        return
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), BASE_COMMIT],
                   check=True)


def _run(tree: Path) -> tuple[float, dict]:
    """One ``design --json`` in a child with ``tree`` first on its path: (CPU s, its JSON)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = ("import sys, teleop_design, teleop_design.cli as c; "
            "sys.stderr.write('PKG ' + teleop_design.__file__ + '\\n'); "
            "sys.exit(c.main(['design', '--json']))")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    # cwd=tree: "python -c" puts the working directory first on sys.path
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          cwd=str(tree))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    pkg = [ln for ln in done.stderr.splitlines() if ln.startswith("PKG ")]
    if not pkg or not pkg[0][4:].startswith(str(tree)):
        raise SystemExit(f"the child under {tree} imported {pkg or 'nothing'}:\n{done.stderr[-2000:]}")
    if done.returncode not in (0, 1):
        raise SystemExit(f"design under {tree} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return cpu, json.loads(done.stdout)


def _front_values(out: dict) -> np.ndarray:
    objs = out["front"]["objectives"]
    return np.array([[p["objectives"][o] for o in objs] for p in out["front"]["points"]], float)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=Path("/tmp/base-e40"),
                    help="a worktree of e40ae8d (created if missing)")
    ap.add_argument("--repeats", type=int, default=1, help="interleaved rounds (default 1)")
    args = ap.parse_args(argv)
    _ensure_base(args.base)
    sys.path.insert(0, str(ROOT))
    from teleop_design.synthesis.pareto import hypervolume
    from teleop_design.synthesis.spec import SENSE

    trees = {"e40ae8d": args.base.resolve(), "this tree": ROOT}
    cpu: dict[str, list[float]] = {k: [] for k in trees}
    last: dict[str, dict] = {}
    for r in range(max(args.repeats, 1)):
        for name, tree in trees.items():
            t, out = _run(tree)
            cpu[name].append(t)
            last[name] = out
            print(f"round {r + 1}: {name:10s} {t:7.2f} s CPU", flush=True)
    objs = last["this tree"]["front"]["objectives"]
    if last["e40ae8d"]["front"]["objectives"] != objs:
        raise SystemExit("the two trees' fronts have different objectives")
    senses = [SENSE[o] for o in objs]
    fronts = {k: _front_values(v) for k, v in last.items()}
    # the shared reference: the problem's own (base.reference_point(spec), the JSON's
    # front.reference), the same point for both trees when their problems agree
    ref = np.array(last["this tree"]["front"]["reference"], float)
    if not np.allclose(ref, last["e40ae8d"]["front"]["reference"], rtol=1e-12):
        print(f"note: e40ae8d's problem reference was {last['e40ae8d']['front']['reference']}; "
              "both fronts are measured against this tree's")
    hv = {k: hypervolume(v, senses, ref) for k, v in fronts.items()}
    med = {k: statistics.median(v) for k, v in cpu.items()}
    print()
    print(f"{'tree':10s} {'CPU s (median)':>15s} {'points':>7s} {'hypervolume':>14s} verified")
    for k in trees:
        print(f"{k:10s} {med[k]:15.2f} {len(fronts[k]):7d} {hv[k]:14.6g} {last[k]['verified']}")
    print(f"\nratio e40ae8d / this tree: {med['e40ae8d'] / med['this tree']:.2f}x CPU")
    print(f"hypervolume difference (this tree vs e40ae8d): "
          f"{100 * (hv['this tree'] / hv['e40ae8d'] - 1):+.3f} %  (reference {ref.tolist()})")
    print(f"recommended: e40ae8d k_is {last['e40ae8d']['intersystem_stiffness']:.5g} N/m, "
          f"drag {last['e40ae8d']['drag']:.5g}; this tree k_is "
          f"{last['this tree']['intersystem_stiffness']:.5g} N/m, drag {last['this tree']['drag']:.5g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
