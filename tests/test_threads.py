"""BLAS threads: the library computes on one thread, whatever loaded numpy first.

threadpoolctl reads the thread count back from each loaded BLAS library itself, so these
tests observe the libraries' real state, not the library's bookkeeping.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from teleop_design._threads import single_blas_thread, with_single_blas_thread


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_limit_inside_and_restored_after() -> None:
    assert _blas_threads(), "numpy and scipy each load a BLAS"
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with single_blas_thread():
            assert set(_blas_threads()) == {1}
            with single_blas_thread():  # nested: still one, and the inner exit keeps it
                assert set(_blas_threads()) == {1}
            assert set(_blas_threads()) == {1}
        assert _blas_threads() == before


def test_restored_after_an_exception() -> None:
    @with_single_blas_thread
    def fails() -> None:
        assert set(_blas_threads()) == {1}
        raise RuntimeError("boom")

    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with pytest.raises(RuntimeError, match="boom"):
            fails()
        assert _blas_threads() == before


def test_environment_variable_zero_leaves_blas_alone(monkeypatch) -> None:
    monkeypatch.setenv("TELEOP_DESIGN_BLAS_THREADS", "0")
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with single_blas_thread():
            assert _blas_threads() == before


def test_user_script_that_imports_numpy_first() -> None:
    # The case of the issue: numpy is loaded (with its threads) before teleop_design, so the
    # environment variable teleop_design sets at import comes too late. The library's entry
    # point must still run single-threaded; the script's own BLAS setting is kept after it.
    script = textwrap.dedent(
        """
        import numpy
        from threadpoolctl import threadpool_info, threadpool_limits
        threadpool_limits(limits=2, user_api="blas")
        import scipy.linalg as sla
        import teleop_design.analysis.poles as poles
        from teleop_design import Teleoperator
        seen = []
        real = sla.eig
        def spy(*a, **k):
            seen.append(sorted({l["num_threads"] for l in threadpool_info() if l["user_api"] == "blas"}))
            return real(*a, **k)
        sla.eig = spy  # the eigensolve spectrum() makes
        poles.spectrum(Teleoperator().closed_loop({"master.Kp": 1e3, "slave.Kp": 1e3}))
        after = sorted({l["num_threads"] for l in threadpool_info() if l["user_api"] == "blas"})
        print(seen[0], after)
        """
    )
    env = {k: v for k, v in os.environ.items() if k != "TELEOP_DESIGN_BLAS_THREADS"}
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300,
        check=True,
    ).stdout.strip()
    assert out == "[1] [2]", out


def test_a_swallowed_ctrl_c_is_kept_and_raised_after_the_call() -> None:
    # what CasADi does with a KeyboardInterrupt raised inside IPOPT: catch it and go on
    import os
    import signal

    from teleop_design._interrupt import kept_interrupt

    def swallowing_solver() -> str:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            signal.pthread_sigmask(signal.SIG_BLOCK, [])  # a call: the handler runs here
        except KeyboardInterrupt:
            return "swallowed"
        return "not delivered"

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with kept_interrupt():
            assert swallowing_solver() == "swallowed"
    assert signal.getsignal(signal.SIGINT) is before  # restored
    with kept_interrupt():  # no Ctrl-C: nothing raised
        pass
