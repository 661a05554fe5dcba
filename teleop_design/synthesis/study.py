"""Design studies: one design problem over a grid of conditions, the design map.

:func:`study` takes a study (:mod:`teleop_design.problem_file.study_file`: the problem, the
``[conditions]`` grid of delays, parameters and scenario sets, the design settings) and runs
one design per condition: the Pareto front
(:func:`~teleop_design.synthesis.front.pareto_front`, refined where the designs lie if the
study asks), its knee and, under a drag limit, its stiffest design
(:func:`~teleop_design.synthesis.recommend.recommend`), each verified
(:func:`~teleop_design.synthesis.verification.verify`, the nearest verified front point where
it fails). Each condition is computed by :func:`run_condition`, alone and from its inputs
only (a fixed generator, one worker inside), so the map does not depend on where or in which
order the conditions ran.

Where the conditions run
    ``workers=1``: in this process. ``workers=N``: a
    :class:`concurrent.futures.ProcessPoolExecutor` of N processes; a worker that dies breaks
    the pool (``BrokenProcessPool``): the conditions not finished go to a fresh pool, each
    condition at most ``retries`` more times. ``scheduler=ADDRESS`` (or a
    ``distributed.Client``): a Dask cluster (``pip install "teleop-design[cluster]"``), each
    condition a task with ``retries``; the scheduler reschedules the task of a worker that
    dies.

Resuming
    With an output directory (:mod:`~teleop_design.synthesis.study_files`) each finished
    condition is kept as one JSON file, written atomically as it arrives; a second run of the
    same study (same problem content and settings) computes only the conditions not kept
    there. The map (``map.json``, ``map.csv``) is assembled at the end.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .study_files import STUDY_SCHEMA

if TYPE_CHECKING:
    from ..problem_file.study_file import Condition, StudySpec

__all__ = ["STUDY_SCHEMA", "StudyError", "StudyResult", "available_cores", "run_condition",
           "study"]

DEFAULT_RETRIES = 2
"""How many more times a condition whose worker died is run (``retries``)."""


def available_cores() -> int:
    """The cores this process may run on, from 1 to 256: the default number of workers of
    ``pareto``, ``design`` and ``study``.

    ``os.process_cpu_count()`` (Python 3.13), else the CPU affinity mask
    (``os.sched_getaffinity``), else ``os.cpu_count()``; 1 if none is known.
    """
    count = getattr(os, "process_cpu_count", None)
    n = count() if count is not None else None
    if n is None and hasattr(os, "sched_getaffinity"):
        try:
            n = len(os.sched_getaffinity(0))
        except OSError:
            n = None
    if n is None:
        n = os.cpu_count()
    return max(1, min(256, int(n or 1)))


class StudyError(RuntimeError):
    """A condition could not be computed: its worker died more often than ``retries``
    allows, or the cluster failed."""


@dataclass(frozen=True)
class StudyResult:
    """The design map of a study.

    Attributes
    ----------
    spec
        The study run.
    records
        One JSON-ready record per condition, in grid order (:func:`run_condition`).
    computed
        The conditions computed by this run (the others were kept from an earlier run).
    out
        The output directory, ``None`` where the study ran without one.
    files
        The map's files written there (``map.json``, ``map.csv``).
    """

    spec: StudySpec
    records: tuple[Mapping[str, Any], ...]
    computed: tuple[int, ...] = ()
    out: Path | None = None
    files: tuple[Path, ...] = field(default_factory=tuple)

    @property
    def reused(self) -> tuple[int, ...]:
        """The conditions kept from an earlier run, not recomputed."""
        done = set(self.computed)
        return tuple(r["index"] for r in self.records if r["index"] not in done)

    def design_map(self) -> dict[str, Any]:
        """The map as one JSON-ready document: the study, its axes and every condition's
        record (without the seconds it took, which vary from run to run: in ``timing``)."""
        return {
            "title": self.spec.title,
            "source": self.spec.source,
            "problem": self.spec.problem.source,
            "fingerprint": self.spec.fingerprint(),
            "settings": self.spec.settings(),
            "axes": {name: list(vals) for name, vals in self.spec.axes},
            "conditions": [without_timing(r) for r in self.records],
            "timing": {"seconds": [r.get("seconds") for r in self.records],
                       "units": "s (CPU of the worker)"},
            "units": {"delay": "s", "Ts": "s", "intersystem_stiffness": "N/m", "drag": "N·s/m",
                      "max_drag": "N·s/m", "hypervolume": "(N/m)·(N·s/m)",
                      "parameters": "SI (PARAM_INFO)"},
        }

    def table(self) -> list[list[str]]:
        """The map as CSV rows: names, units, then one row per condition (each axis, the
        front's status and size, the knee's and the stiffest design's ``k_is``, drag,
        verification and gains)."""
        axes = [n for n, _ in self.spec.axes]
        gains = sorted({g for r in self.records for d in ("knee", "stiffest")
                        for g in ((r.get(d) or {}).get("gains") or {})})
        designs = ["knee"] + (["stiffest"] if self.spec.max_drag is not None else [])
        head = [*axes, "front_status", "front_points", "hypervolume"]
        units = [("s" if a in ("delay", "Ts") else "" if a == "scenarios" else _param_unit(a))
                 for a in axes] + ["", "1", "(N/m)·(N·s/m)"]
        for d in designs:
            head += [f"{d}.status", f"{d}.intersystem_stiffness", f"{d}.drag", f"{d}.verified",
                     *(f"{d}.{g}" for g in gains)]
            units += ["", "N/m", "N·s/m", "", *(_gain_unit(self.spec, g) for g in gains)]
        rows = [head, units]
        for r in self.records:
            row = [_cell(r["condition"][a]) for a in axes]
            row += [r["front"]["status"], str(len(r["front"]["points"])),
                    _cell(r["front"]["hypervolume"])]
            for d in designs:
                rec = r.get(d) or {}
                row += [str(rec.get("status", "")), _cell(rec.get("intersystem_stiffness")),
                        _cell(rec.get("drag")), _cell(rec.get("verified")),
                        *(_cell((rec.get("gains") or {}).get(g)) for g in gains)]
            rows.append(row)
        return rows


def without_timing(record: Mapping[str, Any]) -> dict[str, Any]:
    """A condition's record without what varies from run to run (``seconds``, ``attempt``):
    what two runs of a study must agree on exactly."""
    return {k: v for k, v in record.items() if k not in ("seconds", "attempt")}


def study(
    spec: str | os.PathLike[str] | StudySpec | Mapping[str, Any],
    *,
    out: str | os.PathLike[str] | None | bool = None,
    workers: int | None = None,
    scheduler: Any = None,
    fresh: bool = False,
    retries: int = DEFAULT_RETRIES,
    progress: Callable[[float], None] | None = None,
    on_condition: Callable[[Mapping[str, Any]], None] | None = None,
    _crash_once: tuple[str, int] | None = None,
) -> StudyResult:
    """Run a design study: one design per condition of its grid, and the design map.

    Parameters
    ----------
    spec
        A study file (a path), a dict with its structure (paths relative to the working
        directory) or a loaded :class:`~teleop_design.problem_file.study_file.StudySpec`.
    out
        The output directory (default: the study's ``out``); ``False`` runs without one
        (nothing kept, nothing resumed). A directory holding anything but this study's own
        files is refused.
    workers
        Local processes, 1 to 256 (default: :func:`available_cores`); 1 runs in this
        process. Ignored with ``scheduler``.
    scheduler
        The address of a Dask scheduler (``"tcp://host:8786"``) or a ``distributed.Client``:
        the conditions run on that cluster.
    fresh
        Recompute every condition, replacing this study's kept results (never another's).
    retries
        How many more times a condition is run after its worker died (0 to 10).
    progress
        Called with the fraction of the conditions done (0 to 1), kept ones included.
    on_condition
        Called with each record as it is kept (in the order the conditions finish).
    _crash_once
        Tests only: ``(marker file, condition index)``: that condition's worker dies
        (``os._exit``) on its first attempt, the marker recording that it did.

    Returns
    -------
    StudyResult
        Every condition's record in grid order; ``computed`` says which ran now.

    Raises
    ------
    RequestError
        A bad ``workers``, ``retries``, ``scheduler`` or callback.
    ProblemFileError
        A study file that does not parse; an output directory that is not this study's.
    StudyError
        A condition whose worker died more than ``retries`` times, or a cluster that failed.
    """
    from .._args import check_count
    from ..errors import RequestError
    from ..problem_file.study_file import StudySpec, load_study, study_from_dict

    if isinstance(spec, StudySpec):
        sspec = spec
    elif isinstance(spec, (str, os.PathLike)):
        sspec = load_study(spec)
    elif isinstance(spec, Mapping):
        sspec = study_from_dict(spec, "<dict>")
    else:
        raise RequestError(f"spec must be a study file path, a dict or a StudySpec, got "
                           f"{type(spec).__name__}", key="spec")
    workers = available_cores() if workers is None else workers
    check_count(workers, "workers", 1, 256)
    check_count(retries, "retries", 0, 10)
    for name, fn in (("progress", progress), ("on_condition", on_condition)):
        if fn is not None and not callable(fn):
            raise RequestError(f"{name} must be callable, got {type(fn).__name__}", key=name)
    if scheduler is not None and not isinstance(scheduler, str) \
            and not hasattr(scheduler, "submit"):
        raise RequestError(f"scheduler must be an address or a distributed.Client, got "
                           f"{type(scheduler).__name__}", key="scheduler")

    if out is not None and out is not False and not isinstance(out, (str, os.PathLike)):
        raise RequestError(f"out must be a directory path or False, got {out!r}", key="out")
    from .study_files import StudyDirectory

    where = sspec.out if out is None else (None if out is False else Path(out))  # type: ignore[arg-type]
    store = None if where is None else StudyDirectory.open(where, sspec, fresh=fresh)
    conditions = sspec.conditions
    records: dict[int, Mapping[str, Any]] = {}
    if store is not None:
        for c in conditions:
            kept = store.kept(c)
            if kept is not None:
                records[c.index] = {**kept, "index": c.index}
    todo = [c for c in conditions if c.index not in records]
    total = len(conditions)

    def tick() -> None:
        if progress is not None:
            progress(len(records) / total)

    computed: list[int] = []

    def keep(rec: Mapping[str, Any]) -> None:
        if store is not None:
            store.keep(rec)
        records[rec["index"]] = rec
        computed.append(rec["index"])
        if on_condition is not None:
            on_condition(rec)
        tick()

    tick()
    tasks = [_task(sspec, c, _crash_once) for c in todo]
    if tasks:
        if scheduler is not None:
            _run_dask(tasks, scheduler, retries, keep)
        elif workers == 1:
            for t in tasks:
                keep({**run_condition(t), "attempt": 1})
        else:
            _run_local(tasks, workers, retries, keep)
    ordered = tuple(records[c.index] for c in conditions)
    result = StudyResult(sspec, ordered, tuple(sorted(computed)), where)
    if store is not None:
        files = store.write_map(result)
        result = StudyResult(sspec, ordered, tuple(sorted(computed)), where, tuple(files))
    return result


def _task(spec: StudySpec, condition: Condition, crash: tuple[str, int] | None) -> dict[str, Any]:
    return {"spec": spec, "condition": condition,
            "crash": crash if crash is not None and crash[1] == condition.index else None}


def run_condition(task: Mapping[str, Any]) -> dict[str, Any]:
    """One condition's design, as a JSON-ready record.

    ``task`` holds ``spec`` (the :class:`StudySpec`) and ``condition``. The record:
    ``study_schema``, ``fingerprint``, ``index``, ``key``, ``condition`` (axis -> value),
    ``front`` (``status``, ``message``, ``method``, ``hypervolume``, ``reference``,
    ``points``: each ``gains``, ``intersystem_stiffness``, ``drag``), ``knee`` and, under a
    drag limit, ``stiffest`` (each ``status``, ``message``, ``gains``,
    ``intersystem_stiffness``, ``drag``, ``verified``, ``issues``; ``None`` values without a
    design), ``seconds`` (CPU) and ``attempt``. It depends on the task only.
    """
    import time

    import numpy as np

    from ..problem_file.study_file import condition_spec
    from .front import pareto_front
    from .recommend import recommend, refine_front

    crash = task.get("crash")
    if crash is not None:  # a test hook: the worker dies on the first attempt only
        marker = Path(crash[0])
        if not marker.exists():
            marker.write_text("died once\n")
            os._exit(17)
    spec: StudySpec = task["spec"]
    cond: Condition = task["condition"]
    start = time.process_time()
    dspec = condition_spec(spec, cond)
    rng = np.random.default_rng(0)
    front = pareto_front(dspec, rng=rng, workers=1)
    if spec.refine and front.points:
        front = refine_front(front, dspec, max_drag=None, rng=rng)
        if spec.max_drag is not None:
            front = refine_front(front, dspec, max_drag=spec.max_drag, rng=rng)
    record: dict[str, Any] = {
        "study_schema": STUDY_SCHEMA,
        "fingerprint": spec.fingerprint(),
        "index": cond.index,
        "key": cond.key,
        "condition": cond.as_dict(),
        "front": _front_json(front, dspec),
        "knee": _design_json(recommend(front, dspec), front, dspec, spec.verify),
    }
    if spec.max_drag is not None:
        record["stiffest"] = _design_json(recommend(front, dspec, max_drag=spec.max_drag),
                                          front, dspec, spec.verify)
    record["seconds"] = time.process_time() - start
    return record


def _front_json(front: Any, dspec: Any) -> dict[str, Any]:
    from .evaluate import stiffness_and_drag

    points = []
    for p in front.points:
        k_is, drag = stiffness_and_drag(dspec, p)
        points.append({"gains": {k: float(v) for k, v in p.gains.items()},
                       "intersystem_stiffness": _num(k_is), "drag": _num(drag)})
    return {"status": front.status.value, "message": front.message, "method": front.method,
            "hypervolume": _num(front.hypervolume),
            "reference": [_num(x) for x in front.reference], "points": points}


def _design_json(rec: Any, front: Any, dspec: Any, verify: bool) -> dict[str, Any]:
    from . import verification as _verification

    out: dict[str, Any] = {"status": rec.status.value, "message": rec.message,
                           "gains": None, "intersystem_stiffness": None, "drag": None,
                           "verified": None, "issues": []}
    if rec.point is None:
        return out
    if verify:
        ver = _verification.verify(dspec, rec.point.gains)
        if not ver.verified:
            rec, ver = _verification.nearest_verified(front, dspec, rec, ver)
        out.update(status=rec.status.value, message=rec.message, verified=bool(ver.verified),
                   issues=list(ver.issues))
    if rec.point is not None:
        out.update(gains={k: float(v) for k, v in rec.point.gains.items()},
                   intersystem_stiffness=_num(rec.intersystem_stiffness), drag=_num(rec.drag))
    return out


def _num(x: Any) -> float | None:
    import math

    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    return repr(float(x)) if isinstance(x, (int, float)) else str(x)


def _param_unit(name: str) -> str:
    from ..params import PARAM_INFO

    info = PARAM_INFO.get(name.rpartition(".")[2])
    return info[0] if info else ""


def _gain_unit(spec: StudySpec, gain: str) -> str:
    try:
        return str(spec.problem.system.gain_unit(gain))
    except Exception:  # a gain the system does not name: no unit to give
        return ""


# --------------------------------------------------------------------------- executors


def _run_local(tasks: list[dict[str, Any]], workers: int, retries: int,
               keep: Callable[[Mapping[str, Any]], None]) -> None:
    """The tasks on a pool of ``workers`` processes; a pool that breaks (a worker died) is
    replaced and the unfinished tasks resubmitted, each at most ``retries`` more times."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    attempts = {t["condition"].index: 0 for t in tasks}
    pending = list(tasks)
    while pending:
        broken = False
        pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=ctx)
        try:
            futures = {pool.submit(run_condition, t): t for t in pending}
            left = set(futures)
            while left:
                done, left = wait(left, return_when=FIRST_COMPLETED)
                for f in done:
                    try:
                        rec = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    rec["attempt"] = attempts[rec["index"]] + 1
                    keep(rec)
                    pending.remove(futures[f])
                if broken:
                    break
        except BaseException:  # Ctrl-C, or an error keeping a record: stop the workers now
            _stop(pool)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        if broken:
            for t in pending:
                i = t["condition"].index
                attempts[i] += 1
                if attempts[i] > retries:
                    raise StudyError(
                        f"condition {i} ({_describe(t['condition'])}): its worker died "
                        f"{attempts[i]} times (retries={retries})")


def _stop(pool: Any) -> None:
    """Shut ``pool`` down without waiting for the conditions it is running (they are not kept:
    a resumed run computes them)."""
    procs = list(getattr(pool, "_processes", {}).values())  # no public way before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5)


def _run_dask(tasks: list[dict[str, Any]], scheduler: Any, retries: int,
              keep: Callable[[Mapping[str, Any]], None]) -> None:
    """The tasks on a Dask cluster, each with ``retries``; kept as they finish."""
    from ..errors import RequestError

    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RequestError("a Dask scheduler needs dask.distributed: pip install "
                           "\"teleop-design[cluster]\"", key="scheduler") from None
    own = isinstance(scheduler, str)
    try:
        client = Client(scheduler, timeout=30) if own else scheduler
    except (OSError, TimeoutError, ValueError) as exc:
        raise RequestError(f"cannot reach the Dask scheduler at {scheduler}: {exc}",
                           key="scheduler") from None
    try:
        futures = [client.submit(run_condition, t, retries=retries, pure=False,
                                 key=f"teleop-design-study-{t['spec'].fingerprint()}-"
                                     f"{t['condition'].key}-{os.getpid()}")
                   for t in tasks]
        try:
            for fut in as_completed(futures):
                try:
                    rec = fut.result()
                except Exception as exc:  # KilledWorker, or a task that failed every retry
                    if type(exc).__name__ == "KilledWorker":
                        raise StudyError(
                            f"a condition's worker died on every try: {exc}") from None
                    raise
                rec["attempt"] = None
                keep(rec)
        except BaseException:  # Ctrl-C or an error: the cluster stops this study's tasks
            with contextlib.suppress(Exception):
                client.cancel(futures)
            raise
    finally:
        if own:
            client.close()


def _describe(c: Condition) -> str:
    return ", ".join(f"{k} = {v}" for k, v in c.values)
