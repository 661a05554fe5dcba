"""``teleop-design study``: one design problem over a grid of conditions, the design map."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, TextIO

from ..errors import ProblemFileError, RequestError
from .output import num, print_json, progress_bar

__all__ = ["run", "study_report"]

PLOT_NAME = "map.png"
"""The plot ``study`` writes into the output directory."""


def study_report(result: Any) -> dict[str, Any]:
    """The study as a JSON-ready dictionary: the map
    (:meth:`~teleop_design.synthesis.study.StudyResult.design_map`), ``out``, ``files``,
    ``computed`` and ``reused`` (condition indices)."""
    return {**result.design_map(), "out": None if result.out is None else str(result.out),
            "files": [str(f) for f in result.files], "computed": list(result.computed),
            "reused": list(result.reused)}


def _text(result: Any) -> str:
    spec = result.spec
    names = [n for n, _ in spec.axes]
    designs = ["knee"] + (["stiffest"] if spec.max_drag is not None else [])
    lines = [f"{spec.title}  ({spec.source}; problem {spec.problem.source})",
             f"{len(result.records)} conditions: {len(result.computed)} computed, "
             f"{len(result.reused)} kept from an earlier run"]
    head = [*names, "front"]
    for d in designs:
        head += [f"{d} k_is", f"{d} drag", f"{d} ok"]
    width = max(11, *(len(h) for h in head))
    lines.append("  " + "  ".join(f"{h:>{width}}" for h in head))
    for r in result.records:
        cells = [str(r["condition"][n]) for n in names]
        cells.append(f"{r['front']['status']} ({len(r['front']['points'])})")
        for d in designs:
            rec = r.get(d) or {}
            ok = rec.get("verified")
            cells += [num(rec["intersystem_stiffness"], 6) if rec.get("gains") else "-",
                      num(rec["drag"], 6) if rec.get("gains") else "-",
                      "-" if ok is None else ("yes" if ok else "NO")]
        lines.append("  " + "  ".join(f"{c:>{width}}" for c in cells))
    lines.append("k_is in N/m, drag in N·s/m" + (f"; stiffest: slew drag <= {spec.max_drag:g}"
                                               if spec.max_drag is not None else ""))
    if result.files:
        lines.append(f"map written: {', '.join(str(f) for f in result.files)}")
    return "\n".join(lines)


def run(args: argparse.Namespace, out: TextIO) -> int:
    """``teleop-design study``."""
    from ..problem_file.study_file import load_study
    from ..synthesis.study import StudyError, study
    from .design import MethodFailedError

    spec = load_study(args.study)
    src = spec.source
    out_dir = Path(args.out) if args.out is not None else spec.out
    out_key = "--out" if args.out is not None else "out"
    bar = progress_bar(args, "study")
    try:
        result = study(spec, out=out_dir, workers=args.workers, scheduler=args.scheduler,
                       fresh=args.fresh, progress=bar)
    except RequestError as exc:
        key = {"workers": "--workers", "scheduler": "--scheduler"}.get(exc.key or "", "study")
        raise ProblemFileError(src, key, str(exc)) from None
    except ProblemFileError as exc:
        if exc.key == "out":
            raise ProblemFileError(exc.path, out_key, exc.message) from None
        raise
    except StudyError as exc:
        raise MethodFailedError(src, "study", str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    files = list(result.files)
    try:
        from ..plots.study import plot_study

        plot = out_dir / PLOT_NAME
        tmp = out_dir / f".teleop-design-{PLOT_NAME}"
        plot_study(result).savefig(tmp, dpi=110)
        tmp.replace(plot)
        files.append(plot)
    except OSError as exc:
        raise ProblemFileError(str(out_dir), out_key,
                               f"cannot be written ({exc.strerror or exc})") from None
    from dataclasses import replace

    result = replace(result, files=tuple(files))
    if args.json:
        print_json(study_report(result), out)
    else:
        out.write(_text(result) + "\n")
    return 0
