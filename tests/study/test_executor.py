"""The executor shared by sweep, envelope and tune: order, errors, early exit, worker setup."""

import math
import os
import time

import pytest

from netpen.scenario import ScenarioError
from netpen.study.executor import EngineError, make_executor

JOBS = [(2, 10), (3, 3), (5, 2), (7, 1)]
EXPECTED = [pow(*j) for j in JOBS]


@pytest.mark.parametrize("engine", ["serial", "process", "dask"])
def test_map_keeps_job_order_and_unordered_gives_every_index_once(engine, request):
    address = request.getfixturevalue("dask_address") if engine == "dask" else ""
    with make_executor(engine, workers=2, address=address) as ex:
        assert ex.map(pow, JOBS) == EXPECTED
        got = dict(ex.map_unordered(pow, JOBS))  # the same executor serves several calls
        assert got == dict(enumerate(EXPECTED))
        assert list(ex.map_unordered(pow, [])) == []


@pytest.mark.parametrize("engine", ["process", "dask"])
def test_workers_run_numba_single_threaded(engine, request):
    address = request.getfixturevalue("dask_address") if engine == "dask" else ""
    expected = os.environ.get("NUMBA_NUM_THREADS", "1")
    with make_executor(engine, workers=1, address=address) as ex:
        assert ex.map(os.getenv, [("NUMBA_NUM_THREADS",)]) == [expected]


def test_a_failing_job_raises_and_closes_the_executor():
    ex = make_executor("process", workers=2)
    with pytest.raises(ValueError, match="math domain error"):
        ex.map(math.sqrt, [(4.0,), (-1.0,)])
    with pytest.raises(RuntimeError, match="closed"):
        ex.map(math.sqrt, [(4.0,)])


def test_leaving_early_ends_the_jobs_in_flight_at_once():
    ex = make_executor("process", workers=2)
    results = ex.map_unordered(time.sleep, [(0.0,), (60.0,)])
    assert next(results) == (0, None)
    t0 = time.monotonic()
    results.close()  # the consumer stops: the 60 s job is ended, not waited for
    assert time.monotonic() - t0 < 5.0
    with pytest.raises(RuntimeError, match="closed"):
        next(ex.map_unordered(time.sleep, [(0.0,)]))


def test_an_unknown_engine_is_named():
    with pytest.raises(EngineError, match="'spark' is not one of process, dask, ray"):
        make_executor("spark")
    assert issubclass(EngineError, ScenarioError)  # the CLI reports it as one line


def test_ray_without_ray_says_how_to_install_it():
    try:
        import ray  # noqa: F401
    except ImportError:
        with pytest.raises(
            EngineError,
            match=r"engine 'ray': needs the 'ray' extra \(ray is not installed\): "
            r"pip install -c constraints.txt -e '\.\[ray\]'",
        ):
            make_executor("ray").map(pow, [(2, 2)])
    else:  # pragma: no cover - Ray installed
        pytest.skip("Ray is installed")
