"""Where a sweep's cases run: local spawned worker processes, or a dask.distributed cluster.

Both executors run :func:`tbem.sweep.worker.run_point` on each task and yield, in the order the
cases finish, ``(task, record, None)`` for a case that ran (ok or failed: the worker wrote its
record) or ``(task, None, reason)`` for a case whose worker was lost (killed, out of memory,
crashed); a lost case has no record and the next sweep run runs it again.

* :func:`run_local`: ``workers`` processes of the multiprocessing *spawn* context (never fork a
  process that may hold a Taichi runtime), one Taichi thread each, reused from case to case. No
  more cases are handed out than there are workers, so the cases in flight are exactly the ones
  running. When a worker dies, the pool is broken and the cases in flight are lost: each is
  given one more try in a fresh pool, alone (the other worker's case may have died only because
  the pool did). A case whose worker dies again while it runs alone is the cause: it is recorded
  as failed (the driver writes its record), so a resume does not run it forever.
* :func:`run_dask`: every task is submitted to a dask.distributed ``Client`` at once (``pure=False``:
  each is run, never taken from a cache); the scheduler spreads them over its workers and
  re-runs the task of a worker that died (``distributed.scheduler.allowed-failures`` times).
"""

from __future__ import annotations

import collections
import contextlib
import os
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
import multiprocessing

from pathlib import Path

from tbem.sweep.records import make_record, owns, write_record
from tbem.sweep.worker import init_worker, run_point
from tbem.validation import InputError, require_int

#: Tries of a case whose local worker process died (the second death leaves it lost).
LOCAL_TRIES = 2
#: The environment of a local worker process: its BLAS and OpenMP libraries read these when they
#: load, before any initialiser runs, so they are set for the spawn itself. One thread each, as
#: dask's nanny sets them for its workers (``distributed.nanny.pre-spawn-environ``): tbem runs one
#: thread per worker process, and a multithreaded LU differs from a single-threaded one by
#: round-off (measured with numpy 2.4.6's OpenBLAS: a sweep's periodicity_error 1.7e-12 apart
#: between a local and a dask worker), so a sweep gives the same results, bitwise, on either.
WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _worker_environment():
    """Set :data:`WORKER_ENVIRONMENT` while local workers are spawned; restore it afterwards."""
    saved = {key: os.environ.get(key) for key in WORKER_ENVIRONMENT}
    os.environ.update(WORKER_ENVIRONMENT)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what has not started and kill the workers (their cases are lost)."""
    processes = list(getattr(pool, "_processes", {}).values())  # concurrent.futures has no public kill
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(5)


def run_local(tasks, workers: int, function=run_point):
    """Run ``tasks`` on ``workers`` local worker processes; yield ``(task, record, lost_reason)``.

    ``function`` is what each worker runs on a task (:func:`run_point`; tests pass a stand-in,
    importable by the spawned workers)."""
    workers = require_int("workers", workers, minimum=1)
    with _worker_environment():
        yield from _run_local(tasks, workers, function)


def _run_local(tasks, workers: int, function):
    """The body of :func:`run_local` (its workers spawned inside :func:`_worker_environment`)."""
    context = multiprocessing.get_context("spawn")
    pending = collections.deque(tasks)
    tries = collections.Counter()
    suspects: set = set()  # cases in flight when a worker died: their next try runs alone
    in_flight: dict = {}
    pool = None
    try:
        while pending or in_flight:
            if pool is None:
                pool = ProcessPoolExecutor(max_workers=min(workers, len(pending) + len(in_flight)),
                                           mp_context=context, initializer=init_worker, initargs=(os.getpid(),))
            broken = False
            while pending and len(in_flight) < workers:
                if pending[0]["hash"] in suspects and in_flight:
                    break  # a suspect runs alone: then a second death names it
                task = pending.popleft()
                try:  # the pool may have broken since the last wait (a worker died meanwhile)
                    future = pool.submit(function, task)
                except BrokenProcessPool:
                    pending.appendleft(task)
                    broken = True
                    break
                tries[task["hash"]] += 1
                in_flight[future] = task
                if task["hash"] in suspects:
                    break
            if not broken:
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:
                    task = in_flight.pop(future)
                    try:
                        yield task, future.result(), None
                    except BrokenProcessPool:
                        broken = True
                        in_flight[future] = task  # handled with the others in flight below
                    except Exception as exc:  # the worker could not even report (e.g. its record write failed)
                        yield task, None, f"{type(exc).__name__}: {exc}"
            if broken:
                # Cases that finished before the pool broke are results (their records are written),
                # not losses: CPython marks a pool broken before it fails the pending futures.
                for future in [f for f in in_flight if f.done() and not f.cancelled()]:
                    if future.exception() is None:
                        yield in_flight.pop(future), future.result(), None
                # A worker died: the pool kills the others, so every case in flight is lost with it.
                lost = list(in_flight.values())
                in_flight.clear()
                _stop(pool)
                pool = None
                alone = len(lost) == 1
                for task in reversed(lost):
                    if tries[task["hash"]] < LOCAL_TRIES:
                        pending.appendleft(task)
                        suspects.add(task["hash"])
                    elif alone:  # it ran alone and its worker died again: the case is the cause
                        reason = (f"its worker process died {LOCAL_TRIES} times while running it, the last time "
                                  "alone (killed, out of memory, or a crash in the case)")
                        record = make_record(task["hash"], task["case"], task["axes"], wall_s=0.0,
                                             error=reason)
                        if owns(Path(task["out"]), task["token"]):
                            write_record(task["out"], record)
                            yield task, record, None
                        else:
                            yield task, None, reason
                    else:
                        yield task, None, (f"its worker process died {LOCAL_TRIES} times while running it (killed, "
                                           "out of memory, or a crash)")
        if pool is not None:  # all done: let the idle workers exit on their own
            pool.shutdown(wait=True)
            pool = None
    finally:
        if pool is not None:
            _stop(pool)


def connect(address: str, *, name: str = "scheduler", timeout: float = 10.0):
    """A ``distributed.Client`` of the scheduler at ``address``; InputError naming ``name`` if
    dask.distributed is not installed or the scheduler cannot be reached."""
    if not isinstance(address, str) or not address.strip():
        raise InputError(f"{name} = {address!r} is invalid: give the scheduler's address, e.g. tcp://HOST:8786")
    try:
        from distributed import Client
    except ImportError:
        raise InputError(f"{name} = {address!r} needs dask.distributed: pip install 'tbem[distributed]'") from None
    try:
        return Client(address, timeout=timeout)
    except (OSError, ValueError, TypeError) as exc:
        raise InputError(f"{name} = {address!r}: no dask scheduler could be reached there ({type(exc).__name__}: "
                         f"{exc})") from None


def run_dask(tasks, client):
    """Run ``tasks`` on the workers of a dask.distributed ``client``; yield ``(task, record, lost_reason)``."""
    from distributed import as_completed

    # One Taichi runtime per process, driven by one thread: a worker with more threads would run
    # two cases' ti.init and kernels at once in one process.
    threads = {address: w.get("nthreads", 1) for address, w in client.scheduler_info().get("workers", {}).items()}
    many = {a: n for a, n in threads.items() if n != 1}
    if many:
        raise InputError(f"dask workers {sorted(many)} have nthreads = {sorted(set(many.values()))}: tbem needs one "
                         "thread per worker process (dask worker ADDRESS --nthreads 1 --nworkers N)")
    run = uuid.uuid4().hex[:8]
    futures = {client.submit(run_point, task, pure=False, key=f"tbem-sweep-{task['hash']}-{run}"): task
               for task in tasks}
    try:
        for future in as_completed(futures):
            task = futures[future]
            try:
                yield task, future.result(), None
            except Exception as exc:  # KilledWorker (it died on allowed-failures workers), a lost connection, ...
                yield task, None, f"{type(exc).__name__}: {exc}"
    finally:
        client.cancel(list(futures))
