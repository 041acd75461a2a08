"""Where a batch's heads run. Every engine has one interface, ``run(jobs, settings)``: it takes a
stream of :class:`~blendcore.batch.manifest.HeadJob`, keeps at most ``max_in_flight`` of them
submitted at once (the rest of the stream is not read yet: memory stays bounded), and yields
each head's row as it finishes, in the order they finish. The function each head runs is
:func:`blendcore.batch.worker.run_head`, which never raises.

* :class:`InlineEngine` (``workers=0``): in this process, one head after another (debugging,
  dry runs).
* :class:`LocalEngine` (the default): a ``concurrent.futures.ProcessPoolExecutor`` over the
  machine's cores; no server, no extra install. A worker that dies (killed, out of memory)
  breaks the pool: the pool is rebuilt and the heads that were in flight are run again, one at
  a time, so the head that kills its worker is the one charged with it; it is given up after
  ``retries`` more tries, and the heads that ran beside it are not.
* :class:`DaskEngine` (``scheduler="tcp://HOST:PORT"`` or ``"local:N"``): Dask distributed
  (``pip install blendcore[dask]``), the same code on a LocalCluster, on SLURM/PBS through
  dask-jobqueue, or on Kubernetes. A worker that dies is the scheduler's to handle: it runs the
  head again elsewhere (``distributed.scheduler.allowed-failures``, 3 by default).
"""

from __future__ import annotations

import collections
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Deque, Dict, Iterable, Iterator, Optional, Tuple

from .manifest import HeadJob
from .settings import BatchSettings
from .worker import failed_row, run_head

Row = Dict[str, Any]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (macOS, Windows)
        return max(1, os.cpu_count() or 1)


class InlineEngine:
    """Every head in this process, in turn."""

    workers = 0
    description = "this process (inline)"

    def run(self, jobs: Iterable[HeadJob], settings: BatchSettings) -> Iterator[Row]:
        for job in jobs:
            yield run_head(job, settings)

    def close(self) -> None:
        pass


def one_thread_per_head() -> None:
    """A worker's numerics on one thread (BLENDCORE_THREADS=1, unless the environment says
    otherwise): a batch runs one head per core, which scales better than every head's threads
    competing for the same cores. Results do not depend on the thread count."""
    os.environ.setdefault("BLENDCORE_THREADS", "1")


class LocalEngine:
    """A process pool on this machine (see the module's docstring).

    Args:
        workers: worker processes (default: the cores).
        max_in_flight: heads submitted at once (default 2 x workers).
        retries: how many more times a head whose worker died is tried.
    """

    def __init__(self, workers: Optional[int] = None, max_in_flight: Optional[int] = None, retries: int = 2) -> None:
        self.workers = int(workers or default_workers())
        if self.workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.max_in_flight = int(max_in_flight or 2 * self.workers)
        if self.max_in_flight < 1:
            raise ValueError(f"max_in_flight must be at least 1, got {max_in_flight}")
        self.retries = int(retries)
        self.description = f"a local process pool of {self.workers} worker{'s' if self.workers != 1 else ''}"
        self.restarts = 0
        self._pool: Optional[ProcessPoolExecutor] = None

    def _new_pool(self) -> ProcessPoolExecutor:
        import multiprocessing

        # spawn: a fresh interpreter per worker (no threads or locks inherited from the driver);
        # each worker's numerics single-threaded: the heads are what runs in parallel
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=one_thread_per_head)

    def run(self, jobs: Iterable[HeadJob], settings: BatchSettings) -> Iterator[Row]:
        stream = iter(jobs)
        # heads that were in flight when a worker died: run again one at a time, so the one that
        # kills its worker is found and charged, and the others are not
        suspects: Deque[Tuple[HeadJob, int]] = collections.deque()
        pending: Dict[Any, Tuple[HeadJob, int]] = {}
        exhausted = False
        self._pool = self._new_pool()
        try:
            while True:
                broken = False
                while not broken:
                    if suspects:
                        if pending:
                            break
                        job, attempt = suspects.popleft()
                    elif len(pending) >= self.max_in_flight or exhausted:
                        break
                    else:
                        job = next(stream, None)
                        if job is None:
                            exhausted = True
                            continue
                        attempt = 1
                    try:
                        pending[self._pool.submit(run_head, job, settings, attempt)] = (job, attempt)
                    except BrokenProcessPool:
                        suspects.appendleft((job, attempt))
                        broken = True
                if not pending and not broken:
                    return
                lost = []
                if pending:
                    done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                    for future in done:
                        job, attempt = pending.pop(future)
                        try:
                            yield future.result()
                        except BrokenProcessPool:
                            broken = True
                            lost.append((job, attempt))
                        except Exception as err:  # noqa: BLE001 (a job that could not be sent or returned)
                            yield failed_row(job, settings, f"{job.head}: the worker could not run it ({err})", attempt)
                if broken:
                    # the pool is gone with every head in it; those that finished first keep their rows
                    for future, (job, attempt) in list(pending.items()):
                        if future.done() and not future.cancelled() and future.exception() is None:
                            yield future.result()
                        else:
                            lost.append((job, attempt))
                    pending.clear()
                    if len(lost) == 1:  # alone in the pool: this head killed its worker
                        job, attempt = lost[0]
                        if attempt > self.retries:
                            yield failed_row(job, settings, f"{job.head}: its worker process died {attempt} times "
                                                            "while doing it (out of memory? a crash in the core?)",
                                             attempt)
                        else:
                            suspects.append((job, attempt + 1))
                    else:  # one of them did: each runs alone next, uncharged
                        suspects.extend(lost)
                    self._pool.shutdown(wait=True, cancel_futures=True)
                    self.restarts += 1
                    self._pool = self._new_pool()
        finally:
            self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskEngine:
    """Dask distributed (see the module's docstring).

    Args:
        scheduler: ``"tcp://HOST:PORT"`` (a running scheduler: dask-jobqueue's, a Kubernetes
            one, ``dask scheduler``'s), ``"local:N"`` (a LocalCluster of N worker processes,
            one thread each), or a ``distributed.Client``.
        max_in_flight: heads submitted at once (default 2 x the workers, at least 4).
        retries: Dask's retries of a head whose function raised (``run_head`` does not; a
            head whose worker died is rescheduled by the scheduler itself).
        log: where the dashboard's address is said.
    """

    def __init__(self, scheduler: Any, max_in_flight: Optional[int] = None, retries: int = 2,
                 log: Optional[Callable[[str], None]] = None) -> None:
        try:
            import distributed
        except ImportError as err:
            raise ImportError("the Dask engine needs dask[distributed]: pip install 'blendcore[dask]'") from err
        say = log or (lambda line: None)
        self._cluster = None
        if isinstance(scheduler, distributed.Client):
            self.client = scheduler
            self._own_client = False
        else:
            text = str(scheduler)
            if text.startswith("local:"):
                try:
                    n = int(text.split(":", 1)[1])
                except ValueError:
                    raise ValueError(f"scheduler: local:N names a LocalCluster of N workers, got {text!r}") from None
                if n < 1:
                    raise ValueError(f"scheduler: local:N needs N >= 1, got {text!r}")
                import logging

                import dask

                # Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which hands freed
                # memory back to the system at once: a head's large arrays are then paged in again
                # and again (its transfer measured 1.9x slower than in the pool). Keep glibc's default.
                environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()
                           if k != "MALLOC_TRIM_THRESHOLD_"}
                # And the workers' statistical profiler (a thread sampling every 10 ms) stays off:
                # on a machine whose cores all run heads it takes its share from them (Dask's
                # overhead at 2 workers on 2 cores measured +13.5 % with it). So do the other
                # timers that wake a worker's event loop, which then takes the GIL from the head
                # running in its task thread: the event-loop tick (every 20 ms), the system and
                # memory monitors (500 ms, 100 ms), the GIL monitor (1 ms, where gilknocker is
                # installed) and work stealing (heads are submitted a few at a time anyway).
                with dask.config.set({"distributed.nanny.pre-spawn-environ": environ,
                                      "distributed.worker.profile.enabled": False,
                                      "distributed.admin.tick.interval": "500ms",
                                      "distributed.admin.system-monitor.interval": "2s",
                                      "distributed.admin.system-monitor.gil.enabled": False,
                                      "distributed.worker.memory.monitor-interval": "1s",
                                      "distributed.scheduler.work-stealing": False}):
                    self._cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                             dashboard_address=_dashboard_address(),
                                                             silence_logs=logging.ERROR)
                self.client = distributed.Client(self._cluster)
            else:
                self.client = distributed.Client(text, timeout="30s")
            self._own_client = True
        info = self.client.scheduler_info()
        self.workers = len(info.get("workers", {}))
        self.client.run(one_thread_per_head)  # (a cluster's later workers: set BLENDCORE_THREADS=1 in their environment)
        self.max_in_flight = int(max_in_flight or max(4, 2 * max(self.workers, 1)))
        self.retries = int(retries)
        where = "a Dask LocalCluster" if self._cluster is not None else f"Dask at {info.get('address', scheduler)}"
        self.description = f"{where} of {self.workers} worker{'s' if self.workers != 1 else ''}"
        link = getattr(self.client, "dashboard_link", None) if _dashboard_address() is not None else None
        if link:
            say(f"Dask dashboard: {link}")

    def run(self, jobs: Iterable[HeadJob], settings: BatchSettings) -> Iterator[Row]:
        import uuid

        from distributed import as_completed

        stream = iter(jobs)
        token = uuid.uuid4().hex[:8]
        settings_future = self.client.scatter(settings, broadcast=True)
        which: Dict[str, HeadJob] = {}
        completed = as_completed()

        def submit() -> bool:
            job = next(stream, None)
            if job is None:
                return False
            future = self.client.submit(run_head, job, settings_future, 1, key=f"head-{token}-{job.index}",
                                        pure=False, retries=self.retries)
            which[future.key] = job
            completed.add(future)
            return True

        for _ in range(self.max_in_flight):
            if not submit():
                break
        for future in completed:
            job = which.pop(future.key)
            try:
                row = future.result()
            except Exception as err:  # noqa: BLE001 (KilledWorker: the scheduler gave up on it)
                row = failed_row(job, settings, f"{job.head}: {type(err).__name__}: {' '.join(str(err).split())}")
            future.release()
            yield row
            submit()

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._own_client = False
        self._cluster = None


def _dashboard_address() -> Optional[str]:
    """":0" (any free port) when the dashboard can be served (bokeh is installed), else None."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return None
    return ":0"


def make_engine(scheduler: Any = None, workers: Optional[int] = None, max_in_flight: Optional[int] = None,
                retries: int = 2, log: Optional[Callable[[str], None]] = None):
    """The engine a batch asks for: Dask when ``scheduler`` is given, else in this process for
    ``workers=0``, else the local process pool."""
    if scheduler is not None:
        if workers is not None:
            raise ValueError("workers: a Dask scheduler has its own workers (local:N for a LocalCluster of N)")
        return DaskEngine(scheduler, max_in_flight=max_in_flight, retries=retries, log=log)
    if workers == 0:
        return InlineEngine()
    return LocalEngine(workers, max_in_flight=max_in_flight, retries=retries)
