"""The work of one sweep case, in a worker process: run it, write its run folder, then its record.

This is the function both executors submit (:mod:`tbem.sweep.executors`): a local spawned
process or a dask.distributed worker. It is an entry point: it initialises Taichi itself, with
one thread (two Python threads in one Taichi process crash it; a sweep's parallelism is its
processes). Taichi holds no state between runs here (the kernels take NumPy arrays), so one
process runs case after case.

Order of the writes, each atomic, so that a kill at any moment leaves no half-finished result:

1. the run folder is written under ``OUT/.sweep-tmp/`` (:func:`tbem.run_case`), with a checkpoint of
   the case in ``OUT/.sweep-checkpoints/<hash>.ckpt`` once a period;
2. it is renamed to ``OUT/runs/<hash>`` whole;
3. the record ``OUT/cases/<hash>.json`` is written (:func:`tbem.sweep.records.write_record`).

A killed worker leaves at most a folder under ``OUT/.sweep-tmp/``, which the next sweep run removes, and
the case's last checkpoint, from which the next sweep run continues it (bitwise as if it had not been
killed): a killed sweep loses at most a period of each case in flight.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import sys
import time
import traceback
import uuid
from pathlib import Path

from tbem.config import Case
from tbem.io.run_output import run_case
from tbem.kernels import init
from tbem.sweep.records import checkpoint_path, make_record, owns, run_path, write_record
from tbem.unsteady import SimulationDiverged
from tbem.validation import InputError

#: Linux prctl option: the signal a process gets when its parent dies.
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel kill this worker when the driver dies (kill -9 included), so that no
    orphan goes on running a case that the next sweep run will also run."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the token check still guards
            pass
    if os.getppid() != parent_pid:  # the driver died before prctl took effect
        os._exit(1)


def init_worker(parent_pid: int) -> None:
    """Initialiser of a local worker process: die with the driver, leave Ctrl-C to the driver
    (which stops the workers itself, without a traceback from each), Taichi with one thread."""
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    init(threads=1)


def run_point(task: dict) -> dict:
    """Run one case of a sweep and write its run folder and record; return the record.

    Parameters
    ----------
    task : dict
        ``hash`` (the case's hash), ``case`` (``Case.to_dict()``), ``axes`` (its axis values),
        ``out`` (the sweep's output folder, absolute) and ``token`` (the sweep run's lock token).

    Returns
    -------
    dict
        The record (:func:`tbem.sweep.records.make_record`): status "ok", or "failed" with the
        error of any exception the case raised (a diverged run, a case the run refuses, ...).
        If the sweep run no longer owns ``out`` (it was killed and another one started), nothing
        is written and the record comes back with ``"written": False``.
    """
    init(threads=1)  # the local pool's initialiser did it already; a dask worker does it here, once
    out = Path(task["out"])
    digest = task["hash"]
    tmp = out / ".sweep-tmp" / f"{digest}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    t0 = time.perf_counter()
    summary, error = None, None
    try:
        # The checkpoint goes only once the record is written (below): a kill in between must not lose the case.
        summary = run_case(Case.from_dict(task["case"]), tmp, checkpoint=checkpoint_path(out, digest),
                           remove_checkpoint=False)
    except (SimulationDiverged, InputError) as exc:  # the case's own failure: its message says it all
        error = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # anything else may be a tbem bug: keep the traceback in the record
        error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"
    record = make_record(digest, task["case"], task["axes"], wall_s=time.perf_counter() - t0, summary=summary,
                         error=error)
    if not owns(out, task["token"]):
        shutil.rmtree(tmp, ignore_errors=True)
        return {**record, "written": False}
    final = run_path(out, digest)
    shutil.rmtree(final, ignore_errors=True)  # an earlier run of this case (--retry-failed, a lost record)
    if summary is not None:
        final.parent.mkdir(parents=True, exist_ok=True)
        os.rename(tmp, final)
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    write_record(out, record)
    checkpoint_path(out, digest).unlink(missing_ok=True)
    return record
