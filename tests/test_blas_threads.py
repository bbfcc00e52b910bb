"""The entry points compute with one BLAS thread and give the user's back after."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import scipy.linalg  # noqa: F401 - scipy's OpenBLAS loaded, as in any run
from threadpoolctl import threadpool_info, threadpool_limits

import flexjoint
from flexjoint._blas import one_blas_thread
from flexjoint.sim import dispatch


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def two_blas_threads():
    if not _blas_threads():
        pytest.skip("no BLAS library that threadpoolctl can limit")
    with threadpool_limits(limits=2, user_api="blas"):
        yield


@pytest.mark.usefixtures("two_blas_threads")
def test_one_thread_inside_and_the_users_setting_after() -> None:
    before = _blas_threads()
    with one_blas_thread():
        assert _blas_threads() == [1] * len(before)
        with one_blas_thread():  # nested: still one, and not restored by the inner exit
            pass
        assert _blas_threads() == [1] * len(before)
    assert _blas_threads() == before


@pytest.mark.usefixtures("two_blas_threads")
def test_a_second_thread_leaving_first_does_not_restore() -> None:
    # the limit is process-wide and counted: only the last caller to leave restores it
    before = _blas_threads()
    seen: list[list[int]] = []

    def second_caller() -> None:
        with one_blas_thread():
            seen.append(_blas_threads())

    with one_blas_thread():
        worker = threading.Thread(target=second_caller)
        worker.start()
        worker.join(10)
        assert seen == [[1] * len(before)]
        assert _blas_threads() == [1] * len(before)  # the worker's exit left it limited
    assert _blas_threads() == before


@pytest.mark.usefixtures("two_blas_threads")
def test_simulate_runs_with_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[list[int]] = []
    engine = dispatch.run_continuous

    def spy(*args, **kwargs):
        seen.append(_blas_threads())
        return engine(*args, **kwargs)

    monkeypatch.setattr(dispatch, "run_continuous", spy)
    before = _blas_threads()
    result = flexjoint.simulate(flexjoint.load_scenario("paper-position"))
    assert np.isfinite(result.q).all()
    assert seen == [[1] * len(before)]
    assert _blas_threads() == before
