"""The nlp method's independent check: :func:`~teleop_design.synthesis.evaluate.evaluate` of
gain sets, in this process or in a pool of forked worker processes (``workers``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...errors import TeleopError
from ..evaluate import evaluate
from ..result import Evaluation
from ..spec import DesignSpec


class _Checker:
    """:func:`evaluate` of gain sets, in this process or in forked worker processes."""

    def __init__(self, spec: DesignSpec, workers: int) -> None:
        self.spec = spec
        self.pool: Any = None
        if workers > 1:
            import multiprocessing as mp

            if "fork" in mp.get_all_start_methods():
                from concurrent.futures import ProcessPoolExecutor

                self.pool = ProcessPoolExecutor(
                    max_workers=int(workers), mp_context=mp.get_context("fork"),
                    initializer=_worker_init, initargs=(spec,),
                )

    def __enter__(self) -> _Checker:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def submit(self, gains: Mapping[str, float]) -> Any:
        if self.pool is None:
            return dict(gains)
        return self.pool.submit(_worker_evaluate, dict(gains))

    def result(self, job: Any) -> Evaluation | None:
        if self.pool is None:
            return _safe_evaluate(self.spec, job)
        return job.result()


_WORKER_SPEC: list[DesignSpec] = []  # the problem a worker process checks against


def _worker_init(spec: DesignSpec) -> None:
    _WORKER_SPEC[:] = [spec]


def _worker_evaluate(gains: dict[str, float]) -> Evaluation | None:
    return _safe_evaluate(_WORKER_SPEC[0], gains)


def _safe_evaluate(spec: DesignSpec, gains: Mapping[str, float]) -> Evaluation | None:
    try:
        return evaluate(spec, gains)
    except TeleopError:
        return None


def _evaluate_cost(spec: DesignSpec) -> int:
    return len(spec.scenarios)


def _violations(ev: Evaluation | None) -> str:
    if ev is None:
        return "no independent check"
    bad = ev.violated
    if not bad:
        return "every constraint met"
    return "; ".join(f"{cv.name} {cv.sense} {cv.limit:g} {cv.unit} violated "
                     f"(value {cv.value:.6g}, scenario {cv.scenario})" for cv in bad)
