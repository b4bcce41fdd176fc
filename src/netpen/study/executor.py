"""One executor for the many-run drivers: ``sweep``, ``envelope`` and ``tune``.

An executor maps a picklable function over jobs (tuples of its positional
arguments) and yields the results as they finish, each with the index of its
job. Three engines run the jobs, chosen by name:

``"process"``
    A local pool of worker processes, started with ``spawn`` (clean workers: no
    threads or numba state inherited from the parent). The workers ignore Ctrl-C;
    the parent ends them at once when it is interrupted, so an interrupt never
    waits for the simulations in flight.
``"dask"``
    A Dask ``distributed`` cluster: the one at ``address`` (``tcp://host:8786``),
    or, without one, a local cluster of ``workers`` single-threaded processes
    started for this executor and closed with it (the ``dask`` extra).
``"ray"``
    A Ray cluster at ``address``, or a local one with ``workers`` CPUs
    (the ``ray`` extra).

Every worker runs with ``NUMBA_NUM_THREADS=1`` unless the environment sets it
(one simulation per core; see :func:`prepare_worker`). Use an executor as a
context manager: a clean exit waits for nothing (every job has been yielded),
an exception ends the workers at once::

    from netpen.study.executor import make_executor

    with make_executor("process", workers=2) as ex:
        for i, result in ex.map_unordered(pow, [(2, 3), (3, 2)]):
            print(i, result)            # 0 8 and 1 9, in the order they finish
        ex.map(pow, [(2, 3), (3, 2)])    # [8, 9], in job order

One executor serves any number of ``map`` calls (``tune`` runs its batches of
trials on one pool). If a ``map_unordered`` is interrupted or left early, the
executor ends its workers and is closed: a later call raises ``RuntimeError``.
"""

from __future__ import annotations

import logging
import os
import signal
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, ClassVar, Literal

from netpen._extras import missing_extra_message
from netpen.scenario import ScenarioError

Engine = Literal["process", "dask", "ray"]
ENGINES: tuple[str, ...] = ("process", "dask", "ray")

Job = Sequence[Any]  # a job: the positional arguments of one call


class EngineError(ScenarioError):
    """An engine that cannot run here: an unknown name, or its package is not installed.

    A :class:`~netpen.scenario.ScenarioError`, so the command line reports it as
    one line, like a bad study file.
    """


def resolve_workers(workers: int | None) -> int:
    """The number of worker processes to start.

    Parameters
    ----------
    workers : int or None
        Worker processes asked for; ``0`` or ``None`` means one per core.

    Returns
    -------
    int
        ``workers``, or ``os.cpu_count()`` (at least 1) for ``0``/``None``.
    """
    return workers or os.cpu_count() or 1


def prepare_worker() -> None:
    """Set up a worker process: single-threaded numba (unless the environment says otherwise).

    The one place where ``NUMBA_NUM_THREADS=1`` is set; numba reads it when it first
    compiles or starts its threads, which happens in the job, after this. Every
    engine calls it in the worker before each job (the process pool also when a
    worker starts).
    """
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def _in_worker(fn: Callable[..., Any], args: Job) -> Any:
    prepare_worker()
    return fn(*args)


def _start_process_worker() -> None:
    """Process-pool initializer: workers leave Ctrl-C to the parent, which ends them
    (no traceback from every worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    prepare_worker()


class Executor:
    """Runs jobs somewhere and yields their results as they finish (the base class).

    Parameters
    ----------
    workers : int, optional
        Worker processes (``0``: one per core). With an ``address`` the cluster's own
        workers run the jobs and this only sets :attr:`slots` when it is not 0.
    address : str, optional
        A cluster to join (Dask scheduler or Ray head); empty: start a local one.
        The process and serial engines ignore it.

    Attributes
    ----------
    kind : str
        The engine's name: ``"serial"``, ``"process"``, ``"dask"`` or ``"ray"``.
    workers : int
        Worker processes asked for, ``0`` resolved to the number of cores.
    address : str
        The cluster address, or ``""``.
    """

    kind: ClassVar[str] = ""

    def __init__(self, workers: int = 0, address: str = "") -> None:
        self.workers = resolve_workers(workers)
        self._workers_asked = workers
        self.address = address
        self._closed = False

    # -- what an engine implements ------------------------------------------------------
    def _start(self) -> None:
        """Start the engine's workers (or connect), if not started yet."""

    def _run(self, fn: Callable[..., Any], jobs: list[Job]) -> Iterator[tuple[int, Any]]:
        raise NotImplementedError

    def _stop(self, wait: bool) -> None:
        """Release the workers; ``wait=False``: end them now, running jobs or not."""

    # -- the interface -----------------------------------------------------------------------
    @property
    def slots(self) -> int:
        """int: How many jobs run at once (the workers, or the joined cluster's cores)."""
        return self.workers

    def map_unordered(self, fn: Callable[..., Any], jobs: Iterable[Job]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(*job)`` for every job; yield ``(index, result)`` as each finishes.

        Parameters
        ----------
        fn : callable
            A module-level (picklable) function; the process engine imports it by name
            in each worker.
        jobs : iterable of sequence
            The positional arguments of each call; every argument must pickle.

        Yields
        ------
        index : int
            The job's position in ``jobs`` (from 0).
        result : object
            What ``fn`` returned for it.

        Raises
        ------
        Exception
            The first exception a job raised (the executor is then closed).
        RuntimeError
            The executor is closed.

        Notes
        -----
        An exception in a job, an interrupt (Ctrl-C) or the consumer leaving the
        loop early ends the workers at once, without waiting for the jobs in flight,
        and closes the executor.
        """
        if self._closed:
            raise RuntimeError(f"the {self.kind} executor is closed")
        todo = [tuple(j) for j in jobs]
        if not todo:
            return
        self._start()
        try:
            yield from self._run(fn, todo)
        except BaseException:
            self.close(wait=False)
            raise

    def map(self, fn: Callable[..., Any], jobs: Iterable[Job]) -> list[Any]:
        """Run ``fn(*job)`` for every job and return the results in job order.

        Parameters
        ----------
        fn : callable
            A module-level (picklable) function.
        jobs : iterable of sequence
            The positional arguments of each call.

        Returns
        -------
        list
            ``[fn(*job) for job in jobs]``, computed by the workers.
        """
        todo = [tuple(j) for j in jobs]
        out: list[Any] = [None] * len(todo)
        for i, result in self.map_unordered(fn, todo):
            out[i] = result
        return out

    def close(self, wait: bool = True) -> None:
        """Release the workers (a local cluster is shut down).

        Parameters
        ----------
        wait : bool, optional
            ``True``: let the workers finish cleanly (every yielded job is done, so
            this is quick). ``False``: end them at once, jobs in flight or not.
        """
        if self._closed:
            return
        self._closed = True
        self._stop(wait)

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(wait=exc_type is None)

    def __repr__(self) -> str:
        addr = f", address={self.address!r}" if self.address else ""
        return f"{type(self).__name__}(workers={self.workers}{addr})"


class SerialExecutor(Executor):
    """Runs the jobs one after another in this process (one worker, no pool to start).

    For a single worker where starting a pool would only cost time, and for
    debugging (breakpoints and tracebacks in the job itself). Ctrl-C interrupts the
    job in flight like any Python code.

    Parameters
    ----------
    workers : int, optional
        Ignored (always 1).
    address : str, optional
        Ignored.
    """

    kind = "serial"

    def __init__(self, workers: int = 1, address: str = "") -> None:
        super().__init__(1, "")

    def _run(self, fn, jobs):
        for i, args in enumerate(jobs):
            yield i, fn(*args)


class ProcessExecutor(Executor):
    """A local pool of ``spawn`` worker processes that ignore Ctrl-C.

    Parameters
    ----------
    workers : int, optional
        Worker processes (``0``: one per core).
    address : str, optional
        Ignored (the pool is local).
    """

    kind = "process"

    def __init__(self, workers: int = 0, address: str = "") -> None:
        super().__init__(workers, "")
        self._pool = None

    def _start(self) -> None:
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # spawn: workers start clean (no inherited threads or numba state from the parent)
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=mp.get_context("spawn"),
                initializer=_start_process_worker,
            )

    def _run(self, fn, jobs):
        from concurrent.futures import as_completed

        index = {self._pool.submit(fn, *args): i for i, args in enumerate(jobs)}
        for fut in as_completed(index):
            yield index[fut], fut.result()

    def _stop(self, wait: bool) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if wait:
            pool.shutdown()
            return
        # Ctrl-C (or an error, or the consumer stopping): a clean shutdown would wait for
        # every running job to finish. Nothing has been done with their results yet, so
        # nothing is lost by ending them now (a campaign re-run resumes with exactly those
        # runs). The executor has no public way to end its workers, hence _processes.
        for proc in list((pool._processes or {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)


class DaskExecutor(Executor):
    """A Dask ``distributed`` cluster: joined at ``address``, or a local one started here.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster (``0``: one per core), each with one
        thread. With an ``address``: the batch size :attr:`slots` (``0``: the
        cluster's threads).
    address : str, optional
        The scheduler to join (``tcp://host:8786``); empty: start a local cluster,
        closed with the executor.

    Raises
    ------
    EngineError
        ``distributed`` is not installed (raised when the engine starts).
    """

    kind = "dask"

    def __init__(self, workers: int = 0, address: str = "") -> None:
        super().__init__(workers, address)
        self._client = None
        self._cluster = None

    def _start(self) -> None:
        if self._client is not None:
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise EngineError(missing_extra_message("engine 'dask'", "dask", "distributed")) from exc
        if not self.address:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                silence_logs=logging.WARNING,
            )
        self._client = Client(self.address or self._cluster)

    @property
    def slots(self) -> int:
        """int: The local cluster's workers, or the joined cluster's threads."""
        if not self.address or self._workers_asked:
            return self.workers
        self._start()
        return max(1, sum(self._client.nthreads().values()))

    def _run(self, fn, jobs):
        from distributed import as_completed

        name = getattr(fn, "__name__", "job")
        tag = uuid.uuid4().hex[:8]
        futures = {
            self._client.submit(_in_worker, fn, args, key=f"{name}-{tag}-{i}", pure=False): i
            for i, args in enumerate(jobs)
        }
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            self._client.cancel(list(futures))
            raise

    def _stop(self, wait: bool) -> None:
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


class RayExecutor(Executor):
    """A Ray cluster: joined at ``address``, or a local one with ``workers`` CPUs.

    Parameters
    ----------
    workers : int, optional
        CPUs of the local Ray instance (``0``: every core). With an ``address``: the
        batch size :attr:`slots` (``0``: the cluster's CPUs).
    address : str, optional
        The Ray cluster to join (``ray://host:10001`` or ``auto``); empty: start a
        local one. Ray is shut down with the executor.

    Raises
    ------
    EngineError
        Ray is not installed (raised when the engine starts).
    """

    kind = "ray"

    def __init__(self, workers: int = 0, address: str = "") -> None:
        super().__init__(workers, address)
        self._ray = None
        self._remote = None

    def _start(self) -> None:
        if self._ray is not None:
            return
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise EngineError(missing_extra_message("engine 'ray'", "ray", "ray")) from exc
        ray.init(
            address=self.address or None,
            num_cpus=None if self.address else self.workers,
            ignore_reinit_error=True,
        )
        self._ray = ray
        self._remote = ray.remote(num_cpus=1)(_in_worker)

    @property
    def slots(self) -> int:  # pragma: no cover - needs Ray
        """int: The local CPUs, or the joined cluster's."""
        if not self.address or self._workers_asked:
            return self.workers
        self._start()
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def _run(self, fn, jobs):  # pragma: no cover - needs Ray
        ray = self._ray
        index = {self._remote.remote(fn, args): i for i, args in enumerate(jobs)}
        pending = list(index)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                yield index[ready[0]], ray.get(ready[0])
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise

    def _stop(self, wait: bool) -> None:
        if self._ray is not None:
            self._ray.shutdown()
        self._ray = self._remote = None


_ENGINES: dict[str, type[Executor]] = {
    "process": ProcessExecutor,
    "dask": DaskExecutor,
    "ray": RayExecutor,
    "serial": SerialExecutor,
}


def make_executor(engine: str = "process", workers: int = 0, address: str = "") -> Executor:
    """The executor for an engine name.

    Parameters
    ----------
    engine : {"process", "dask", "ray", "serial"}, optional
        Where the jobs run (see the module docstring); ``"serial"`` runs them in this
        process, one after another.
    workers : int, optional
        Worker processes (``0``: one per core).
    address : str, optional
        A Dask scheduler or Ray cluster to join; empty: start a local one.
        Ignored by ``"process"`` and ``"serial"``.

    Returns
    -------
    Executor
        Not started yet: the workers start with the first job.

    Raises
    ------
    EngineError
        ``engine`` is not one of the names above.
    """
    try:
        cls = _ENGINES[engine]
    except KeyError:
        raise EngineError(f"engine: {engine!r} is not one of {', '.join(ENGINES)}") from None
    return cls(workers, address or "")
