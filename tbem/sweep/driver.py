"""Run a sweep: the cases that have no record yet, on an executor, then the results Dataset.

Nothing lost, nothing done twice:

* a case's record (``OUT/cases/<hash>.json``) is written atomically by its worker, after its run
  folder, so a record means a finished case; a re-run runs exactly the cases without a record
  (and, with ``retry_failed``, those whose record says "failed");
* kill -9 of the driver or of a worker loses only the cases in flight: their run folders are
  still under ``OUT/.sweep-tmp/``, which the next run removes, and they have no record;
* one sweep run at a time holds ``OUT`` (an ``flock`` on ``OUT/.sweep.lock``, released by the
  kernel when the driver dies), so two drivers never run the same case into the same folder;
* ``OUT/results.nc`` is rebuilt from the records at the end of every run, also when cases failed
  or the run was interrupted;
* ``OUT/sweep.json`` names the sweep the folder holds (its title and case hashes): a different
  sweep is refused, unless the caller asks to replace it, so one sweep's results.nc is never
  silently rebuilt for another's cases.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from tbem._version import __version__
from tbem.resources import require_memory, simulation_memory
from tbem.io.atomic import write_json
from tbem.sweep.dataset import write_results
from tbem.sweep.executors import connect, run_dask, run_local
from tbem.sweep.progress import SweepProgress
from tbem.sweep.records import LOCK_NAME, checkpoint_path, read_record
from tbem.sweep.spec import Sweep, load_sweep
from tbem.validation import InputError, require_int

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock, the rest holds
    fcntl = None


@dataclass
class SweepReport:
    """What a sweep run did.

    Attributes
    ----------
    sweep : tbem.sweep.spec.Sweep
        The sweep.
    out : Path
        Its output folder.
    results : Path
        ``OUT/results.nc``.
    ran, ok, failed, lost, skipped : int
        Cases handed out in this run; of them ok, failed (recorded with their error) and lost
        (their worker died; no record); cases skipped because their record was there.
    wall_s : float
        Wall time of the run. [s]
    executor : str
        What ran the cases ("local, 2 worker processes" or "dask, tcp://...").
    failures, lost_cases : list of (str, str)
        (case by its axis values, error or reason) of this run's failed and lost cases.
    other_versions : dict
        {tbem version: count} of the skipped records that another tbem version made (their
        numbers may differ from this version's; results.nc's ``tbem_version`` says which is which).
    status : dict
        {"ok": n, "failed": n, "missing": n} over the whole sweep, from the records.
    resuming : int
        Of ``ran``: cases that continued from the checkpoint a killed run left
        (``OUT/.sweep-checkpoints/``).
    """

    sweep: Sweep
    out: Path
    results: Path
    ran: int = 0
    ok: int = 0
    failed: int = 0
    lost: int = 0
    skipped: int = 0
    wall_s: float = 0.0
    executor: str = ""
    failures: list = field(default_factory=list)
    lost_cases: list = field(default_factory=list)
    status: dict = field(default_factory=dict)
    other_versions: dict = field(default_factory=dict)
    resuming: int = 0

    @property
    def complete(self) -> bool:
        """Whether every case of the sweep has an ok record."""
        return self.status.get("ok", 0) == len(self.sweep.points)


def _check_out(out) -> Path:
    """``out`` as a folder a sweep can write to (created); InputError naming it if it cannot be."""
    out = Path(out)
    name = f"out = {str(out)!r}"
    if out.exists() and not out.is_dir():
        raise InputError(f"{name} is invalid: it is an existing file, not a folder")
    try:
        for sub in ("cases", "runs", ".sweep-tmp"):
            (out / sub).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{name} cannot be used: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"{name} is invalid: the folder is not writable")
    return out.resolve()


@contextlib.contextmanager
def _hold(out: Path):
    """Hold ``OUT``'s lock for one sweep run; yield the run's token (which its workers check)."""
    token = uuid.uuid4().hex
    path = out / LOCK_NAME
    handle = open(path, "a+", encoding="utf-8")
    held = False
    try:
        if fcntl is not None:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                try:
                    holder = json.loads(handle.read())
                    who = f" (pid {holder.get('pid')} on {holder.get('host')})"
                except ValueError:
                    who = ""
                raise InputError(f"out = {str(out)!r} is in use by another tbem sweep{who}: wait for it, or "
                                 "choose another folder") from None
        held = True
        handle.seek(0)
        handle.truncate()
        handle.write(json.dumps({"token": token, "pid": os.getpid(), "host": socket.gethostname()}))
        handle.flush()
        yield token
    finally:
        # No token, no writes: a dask task that outlives this run (cancelled, still running) drops
        # its result instead of writing it. Then the leftovers of killed cases go, and the lock.
        if held:
            handle.seek(0)
            handle.truncate()
            handle.flush()
            with contextlib.suppress(OSError):
                _clean_tmp(out)
        handle.close()


def _clean_tmp(out: Path) -> None:
    """Remove what killed runs left: run folders under .sweep-tmp/ (the sweep's own folder, so a
    user's tmp/ in OUT is never touched), atomic-write leftovers in cases/ and .sweep-checkpoints/,
    and the checkpoints of cases that have a record (a worker killed between the two). The other
    checkpoints stay: the cases they belong to continue from them."""
    for path in (out / ".sweep-tmp").iterdir():
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
    for path in (out / "cases").glob(".*.tmp-*"):
        path.unlink(missing_ok=True)
    checkpoints = out / ".sweep-checkpoints"
    if checkpoints.is_dir():
        for path in checkpoints.iterdir():
            record = out / "cases" / f"{path.stem}.json"
            try:  # a record written after the checkpoint ends it (an older one: a failed case being retried)
                done = record.stat().st_mtime >= path.stat().st_mtime
            except OSError:
                done = False
            if path.name.startswith(".") or done:
                path.unlink(missing_ok=True)


def _checkpoints(sweep: Sweep, out: Path, todo) -> int:
    """Remove the checkpoints in ``OUT/.sweep-checkpoints/`` of cases that are not the sweep's (a
    replaced sweep's); return how many of the cases to run have one that this tbem wrote for
    them (the others start over: the worker's run says why)."""
    from tbem.unsteady import CheckpointMismatch, checkpoint_fingerprint

    folder = out / ".sweep-checkpoints"
    if not folder.is_dir():
        return 0
    mine = {p.hash for p in sweep.points}
    for path in folder.iterdir():
        if path.stem not in mine:
            path.unlink(missing_ok=True)
    count = 0
    for point in todo:
        path = checkpoint_path(out, point.hash)
        try:
            with open(path, "rb") as f:
                saved = checkpoint_fingerprint(f.read())
        except (OSError, CheckpointMismatch):
            continue
        count += (saved.get("tbem_version") == __version__
                  and saved.get("case") == json.dumps(point.case.to_dict(), sort_keys=True))
    return count


#: The file that names the sweep an output folder holds.
SWEEP_FILE = "sweep.json"


def _check_same_sweep(sweep: Sweep, out: Path, replace: bool) -> None:
    """Refuse a sweep other than the one ``OUT`` holds (``OUT/sweep.json``: same title, same cases),
    unless ``replace``; then (or on a folder's first run) record this one. A folder of a tbem
    before 0.2.9 has no sweep.json and takes the sweep it is given."""
    path = out / SWEEP_FILE
    hashes = sorted(point.hash for point in sweep.points)
    try:
        held = json.loads(path.read_text(encoding="utf-8"))
        held = held if isinstance(held, dict) and isinstance(held.get("cases"), list) else None
    except (OSError, ValueError):
        held = None
    same = held is not None and held.get("title") == sweep.title and sorted(held["cases"]) == hashes
    if held is not None and not same and not replace:
        shared = len(set(held["cases"]) & set(hashes))
        raise InputError(
            f"out = {str(out)!r} holds another sweep: {held.get('title')!r} ({len(held['cases'])} cases, from "
            f"{held.get('file')}), while this one is {sweep.title!r} ({len(hashes)} cases{', quick' if sweep.quick else ''}, "
            f"{shared} of them in common). Choose another folder, or replace it (tbem sweep --replace-sweep): "
            "results.nc is then rebuilt for this sweep, and the records of both stay in cases/")
    if not same:
        write_json(path, {"title": sweep.title, "file": str(sweep.path) if sweep.path else None,
                          "quick": sweep.quick, "tbem_version": __version__, "cases": hashes})


def _check_memory(sweep: Sweep, workers: int) -> None:
    """Refuse, before anything runs, a sweep whose largest case, on every local worker at once,
    would not fit in this machine's memory."""
    def steps(case):  # more than steps_per_period x periods with dwell_refinement
        nm = case.numerics
        if not nm.dwell_refinement:
            return nm.steps_per_period * nm.periods
        from tbem.unsteady import case_schedule  # only then: the solver's imports are not the driver's

        return case_schedule(case).times.size

    def need(case):
        nm = case.numerics
        return simulation_memory(2 * nm.chordwise * nm.spanwise, nm.spanwise, steps(case), 10 * nm.wake_resolution)

    largest = max(sweep.points, key=lambda p: need(p.case))
    at_once = min(workers, len(sweep.points))
    nm = largest.case.numerics
    require_memory(at_once * need(largest.case),
                   f"the sweep's largest case ({largest.label}: chordwise {nm.chordwise}, spanwise {nm.spanwise}, "
                   f"{steps(largest.case)} steps) on {at_once} worker(s) at once",
                   "fewer workers or a smaller mesh / fewer steps in the sweep's [base.numerics]")


def _address(client) -> str:
    """The scheduler address of a dask client (for the report)."""
    try:
        return client.scheduler.address
    except AttributeError:  # pragma: no cover - a client of another shape
        return "of the given client"


def plan(sweep: Sweep, out, *, retry_failed: bool = False) -> tuple[list, list]:
    """(points to run, (point, record) pairs skipped): a point without a record runs; one with a
    record is skipped, unless ``retry_failed`` and its record says "failed"."""
    todo, skipped = [], []
    for point in sweep.points:
        record = read_record(out, point.hash)
        if record is None or (retry_failed and record["status"] == "failed"):
            todo.append(point)
        else:
            skipped.append((point, record))
    return todo, skipped


def run_sweep(sweep, out, *, workers: int | None = None, scheduler: str | None = None, client=None,
              retry_failed: bool = False, quick: bool = False, replace_sweep: bool = False,
              progress=None) -> SweepReport:
    """Run the cases of a sweep that have no record yet and write ``OUT/results.nc``.

    Parameters
    ----------
    sweep : tbem.sweep.spec.Sweep or path
        A sweep (:func:`tbem.sweep.spec.load_sweep`) or a sweep file.
    out : path
        Output folder: ``cases/<hash>.json``, ``runs/<hash>/``, ``results.nc`` (created).
    workers : int, optional
        Local worker processes (default: ``os.cpu_count()``); not with a scheduler.
    scheduler : str, optional
        Address of a dask.distributed scheduler (``tcp://HOST:8786``): its workers run the cases,
        and they must see ``out`` at the same path (and have tbem installed).
    client : distributed.Client, optional
        An open client to run on instead of ``scheduler`` (e.g. of a ``LocalCluster``).
    retry_failed : bool
        Also run the cases whose record says "failed".
    quick : bool
        With a sweep file: apply its ``[quick]`` table.
    replace_sweep : bool
        Run the sweep in ``out`` although ``out`` holds another one (``OUT/sweep.json``): results.nc
        is rebuilt for this sweep; the other's records stay. Without it, that is an InputError.
    progress : callable, optional
        Called with a :class:`tbem.sweep.progress.SweepProgress` before the first case and after
        each one.

    Returns
    -------
    SweepReport

    Raises
    ------
    InputError
        For an invalid sweep, ``out``, ``workers`` or ``scheduler``, or an ``out`` that holds another
        sweep, before any case runs.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep, quick=quick)
    if scheduler is not None and client is not None:
        raise InputError("give a dask scheduler address or a client, not both")
    remote = scheduler is not None or client is not None
    if workers is not None and remote:
        raise InputError(f"workers = {workers!r} is for local worker processes: with a dask scheduler, its workers "
                         "run the cases (dask worker --nworkers N)")
    workers = require_int("workers", (os.cpu_count() or 1) if workers is None else workers, minimum=1)
    if not remote:
        _check_memory(sweep, workers)
    own_client = scheduler is not None
    if own_client:
        client = connect(scheduler)
    try:
        out = _check_out(out)
    except InputError:
        if own_client:
            client.close()
        raise
    report = SweepReport(sweep=sweep, out=out, results=out / "results.nc")
    try:
        with _hold(out) as token:
            _clean_tmp(out)  # what killed runs left (this run holds OUT: no one else writes there now)
            _check_same_sweep(sweep, out, replace_sweep)
            todo, skipped = plan(sweep, out, retry_failed=retry_failed)
            report.skipped, report.ran = len(skipped), len(todo)
            for _, record in skipped:  # a resumed sweep may mix solver versions: say so (its records keep theirs)
                version = record.get("tbem_version")
                if version != __version__:
                    report.other_versions[str(version)] = report.other_versions.get(str(version), 0) + 1
            report.executor = (f"local, {min(workers, max(len(todo), 1))} worker process(es)" if not remote else
                               f"dask, scheduler {scheduler or _address(client)}")
            points = {point.hash: point for point in todo}
            report.resuming = _checkpoints(sweep, out, todo)
            tasks = [{"hash": p.hash, "case": p.case.to_dict(), "axes": p.values, "out": str(out), "token": token}
                     for p in todo]
            t0 = time.perf_counter()

            def tell(last=None, status=None, detail=None):
                if progress is not None:
                    progress(SweepProgress(done=report.ok + report.failed + report.lost, total=len(todo), ok=report.ok,
                                           failed=report.failed, lost=report.lost, skipped=report.skipped,
                                           resuming=report.resuming, elapsed=time.perf_counter() - t0, last=last, last_status=status,
                                           last_detail=detail))

            try:
                tell()
                if tasks:
                    results = run_local(tasks, workers) if not remote else run_dask(tasks, client)
                    for task, record, reason in results:
                        point = points[task["hash"]]
                        if record is not None and record.get("written") is False:
                            record, reason = None, f"its record was not written: {LOCK_NAME} changed while it ran"
                        if record is None:
                            report.lost += 1
                            report.lost_cases.append((point.label, reason))
                            tell(point.label, "lost", reason)
                        elif record["status"] == "ok":
                            report.ok += 1
                            tell(point.label, "ok")
                        else:
                            report.failed += 1
                            report.failures.append((point.label, record["error"]))
                            tell(point.label, "failed", record["error"])
            finally:
                report.wall_s = time.perf_counter() - t0
                report.results = write_results(sweep, out)
                status = {"ok": 0, "failed": 0, "missing": 0}
                for point in sweep.points:
                    record = read_record(out, point.hash)
                    status["missing" if record is None else record["status"]] += 1
                report.status = status
    finally:
        if own_client:
            client.close()
    return report
