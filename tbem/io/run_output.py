"""Everything a flapping run writes: VTK series, history.nc and summary.json (all atomic).

Layout of the output folder::

    summary.json    C_T, C_P, eta, ... the case and the tbem version (written last, on success)
    history.nc      time histories with units and long names (xarray / NetCDF4 via h5netcdf)
    wake.nc         the wake sheet and the body on their grids, for tbem-wake (tbem.io.wake_output)
    vtk/run.pvd     ParaView time series of body (part 0) and wake (part 1) together
    vtk/body.pvd    the body alone (cell data mu, sigma, Cp)
    vtk/wake.pvd    the wake sheet incl. the Kutta strip alone (cell data mu)
    vtk/*.vtp       the snapshots those series list

A run that stops early never leaves a summary: an old ``summary.json`` is removed when a new run
starts in the same folder, and the new one is written only after the last step. The files a run
owns are :data:`RUN_OUTPUTS`; :func:`existing_outputs` finds those of an earlier run (the CLI
refuses to mix runs in one folder unless told to remove them first, ``--overwrite``).
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import socket
import tempfile
import time
import uuid
import warnings
from pathlib import Path
from xml.sax.saxutils import quoteattr

from tbem._version import __version__
from tbem.io.atomic import atomic_path, write_json, write_text
from tbem.io.vtk import write_surface
from tbem.io.wake_output import WakeRecorder, write_wake


#: The files a flapping run owns: names in the output folder, and patterns in its ``vtk/``. The
#: pictures of ``tbem plot`` and ``tbem-wake picture`` are drawn from a run: they go with it.
RUN_OUTPUTS = (("summary.json", "history.nc", "wake.nc", "history.png", "wake.png", "wake.gif"), ("*.vtp", "*.pvd"))
#: Prefix of the hidden folder in which ``tbem run`` writes a run before it replaces the old one.
STAGE_PREFIX = ".tbem-run-"
#: The files ``tbem steady --out`` owns.
STEADY_OUTPUTS = (("body.vtp", "summary.json"), ())


def existing_outputs(out_dir, owned=RUN_OUTPUTS) -> list[Path]:
    """The files of ``owned`` (names, vtk/ patterns) that exist in ``out_dir`` now; nothing else."""
    out_dir = Path(out_dir)
    names, patterns = owned
    found = [out_dir / name for name in names if (out_dir / name).is_file()]
    vtk = out_dir / "vtk"
    if vtk.is_dir():
        found += sorted(p for pattern in patterns for p in vtk.glob(pattern) if p.is_file())
    return found


def remove_outputs(paths) -> None:
    """Remove the given files (as found by :func:`existing_outputs`); folders are left in place."""
    for path in paths:
        Path(path).unlink(missing_ok=True)


#: The file in a stage folder that names the process writing it (host, PID, version: JSON). The
#: process holds an exclusive ``flock`` on it for as long as it runs, so the kernel itself tells
#: a live stage from a dead one (the lock goes with the process, SIGKILL included, in any PID
#: namespace), not a PID that may have been reused.
STAGE_OWNER = ".owner.json"
#: The owner files this process holds locked, by stage folder (closed by :func:`discard_stage`).
_stage_locks: dict = {}


def _try_lock(path):
    """``path`` opened and exclusively locked without waiting, or None where another process holds
    it (or where the platform has no ``flock``: nothing is then ever taken for dead)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    handle = open(path, "r+")  # never creates it: a missing owner file is a stage being removed, not a dead one
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle


def stale_stages(out_dir) -> list[Path]:
    """The stage folders in ``out_dir`` whose run is dead: their owner file is not locked (a
    ``tbem run`` killed with SIGKILL, or a machine that lost power, leaves its stage behind). A
    stage whose owner file is locked belongs to a live run; one without an owner file (tbem 0.2.9
    wrote none) is never listed."""
    out = []
    for stage in sorted(Path(out_dir).glob(STAGE_PREFIX + "*")):
        owner = stage / STAGE_OWNER
        if str(stage) in _stage_locks or not stage.is_dir() or not owner.is_file():
            continue
        try:
            handle = _try_lock(owner)
        except OSError:
            continue
        if handle is not None:
            handle.close()  # dead: nobody held it
            out.append(stage)
    return out


def _owner_record() -> str:

    return json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "tbem_version": __version__})


def _claim(stage: Path, name: str):
    """Take a dead run's stage: lock its owner file, then rename the stage to ``name`` in the same
    folder while holding the lock. Returns (new path, the locked handle), or None where the stage
    is live, gone, or taken by another process first. Holding the lock across the rename is what
    makes it safe: two processes cannot both lock the file, and one that listed the stage as
    dead earlier finds it locked or renamed, so a claimed stage is never deleted or claimed
    twice."""
    try:
        handle = _try_lock(stage / STAGE_OWNER) if (stage / STAGE_OWNER).is_file() else None
    except OSError:
        return None
    if handle is None:
        return None
    target = stage.parent / name
    try:
        os.rename(stage, target)
    except OSError:
        handle.close()
        return None
    return target, handle


#: Prefix of a dead stage being removed (not a stage name: never listed or published).
TRASH_PREFIX = ".tbem-trash-"
#: Prefix of a stage being created, until its owner file is locked (not a stage name either).
NEW_PREFIX = ".tbem-new-"


def _remove_dead(stage: Path) -> None:
    """Remove a dead run's stage, claimed first (:func:`_claim`) so that a stage another process
    has just taken over is left alone."""

    claimed = _claim(stage, TRASH_PREFIX + uuid.uuid4().hex[:12])
    if claimed is not None:

        shutil.rmtree(claimed[0], ignore_errors=True)
        claimed[1].close()


def stage_folder(out_dir, *, keep_checkpoints: bool = True) -> Path:
    """A fresh hidden folder inside ``out_dir`` (created) in which a run writes its outputs until
    :func:`publish` moves them into ``out_dir``: an interrupted run leaves the old outputs whole.

    The stage's owner file is locked by this process until :func:`discard_stage` (or the process's
    end), and the stage gets its name only once that file is locked, so a stage is never seen
    unlocked while its run lives. The stages that dead runs left in ``out_dir`` are removed first (:func:`stale_stages`),
    but for those that hold a checkpoint (:data:`STAGE_CHECKPOINT`) unless ``keep_checkpoints``
    is False: another case's run in the folder does not throw a killed run's progress away."""

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in stale_stages(out_dir):
        if not (keep_checkpoints and (stale / STAGE_CHECKPOINT).is_file()):
            _remove_dead(stale)
    for trash in out_dir.glob(TRASH_PREFIX + "*"):  # a removal cut short
        shutil.rmtree(trash, ignore_errors=True)
    for new in out_dir.glob(NEW_PREFIX + "*"):  # a stage whose run died before it was named
        if (new / STAGE_OWNER).is_file():
            _remove_dead(new)
    # Built under another name with its owner file locked, then named: a stage name always has
    # an owner file, locked while its run lives.
    new = Path(tempfile.mkdtemp(prefix=NEW_PREFIX, dir=out_dir))
    unnamed = new / ".owner.tmp"  # named the owner file only once locked: a clean-up never takes it
    unnamed.touch()
    handle = _try_lock(unnamed)
    if handle is not None:
        handle.write(_owner_record())
        handle.flush()
    os.rename(unnamed, new / STAGE_OWNER)
    stage = out_dir / (STAGE_PREFIX + uuid.uuid4().hex[:12])
    os.rename(new, stage)
    if handle is not None:
        _stage_locks[str(stage)] = handle
    return stage


#: The checkpoint of a ``tbem run --checkpoint-every`` in its stage (never published): a run
#: killed with it leaves its stage for the next ``tbem run`` of the case to continue.
STAGE_CHECKPOINT = ".checkpoint.pkl"


def checkpoint_stages(out_dir) -> list[Path]:
    """The dead runs' stages in ``out_dir`` that hold a checkpoint, the most recent first."""
    found = []
    for stage in stale_stages(out_dir):
        try:
            found.append(((stage / STAGE_CHECKPOINT).stat().st_mtime, stage))
        except OSError:  # none, or the stage was just claimed or removed by another run
            continue
    return [stage for _, stage in sorted(found, reverse=True)]


def claim_stage(stage) -> Path | None:
    """Take over a dead run's stage (:func:`checkpoint_stages`) for this process: it is renamed
    to a fresh stage name under its owner file's lock (:func:`_claim`), the owner record is
    rewritten, and the stage is this process's until :func:`publish`, :func:`release_stage` or
    :func:`discard_stage`. None where another process took it first."""


    stage = Path(stage)
    for _ in range(20):  # another run's probe (stale_stages) holds the lock for an instant
        claimed = _claim(stage, STAGE_PREFIX + uuid.uuid4().hex[:12])
        if claimed is not None or not stage.exists():
            break
        time.sleep(0.025)
    if claimed is None:
        return None
    target, handle = claimed
    handle.seek(0)
    handle.truncate()
    handle.write(_owner_record())
    handle.flush()
    _stage_locks[str(target)] = handle
    return target


def publish(stage, out_dir, old=(), *, paths=None) -> dict:
    """Replace the outputs ``old`` of an earlier run in ``out_dir`` by what ``stage`` holds, then
    remove ``stage``; summary.json moves last, so a summary always means a complete run folder.
    Returns ``paths`` ({name: path in stage}) mapped into ``out_dir``."""
    stage, out_dir = Path(stage), Path(out_dir)
    remove_outputs(old)
    hidden = {Path(STAGE_OWNER), Path(STAGE_CHECKPOINT)}

    def published(p: Path) -> bool:  # not the stage's own files, nor an atomic write a kill cut short
        return p.is_file() and p.relative_to(stage) not in hidden and ".tmp-" not in p.name

    staged = sorted((p for p in stage.rglob("*") if published(p)), key=lambda p: p.name == "summary.json")
    for path in staged:
        target = out_dir / path.relative_to(stage)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, target)
    discard_stage(stage)
    return {k: out_dir / Path(v).relative_to(stage) for k, v in (paths or {}).items()}


def release_stage(stage) -> None:
    """Give up this process's ownership of ``stage`` and leave it in place (a run interrupted with
    a checkpoint: the next run takes it over, :func:`resumable_stage`)."""
    handle = _stage_locks.pop(str(stage), None)
    if handle is not None:
        handle.close()


def discard_stage(stage) -> None:
    """Remove a stage folder and whatever it holds (an interrupted run's outputs), releasing its
    owner lock if this process holds it."""


    stage = Path(stage)
    handle = _stage_locks.pop(str(stage), None)
    if handle is not None:  # moved out of the stages' names under the lock: never seen dead with its checkpoint
        trash = stage.parent / (TRASH_PREFIX + uuid.uuid4().hex[:12])
        try:
            os.rename(stage, trash)
            stage = trash
        except OSError:
            pass
    shutil.rmtree(stage, ignore_errors=True)
    if handle is not None:
        handle.close()


def pvd_text(entries: list[tuple[float, str]] | list[tuple[float, str, int]]) -> str:
    """A ParaView collection (.pvd) of (time [s], relative file name[, part]) entries; entries
    with the same time and different parts open as one multi-block data set per time."""
    rows = "\n".join(
        f'    <DataSet timestep="{e[0]:.12g}" group="" part="{e[2] if len(e) > 2 else 0}" file={quoteattr(e[1])}/>'
        for e in entries)
    # The index records its writer; the case and the version are in each .vtp's field data.
    return (f'<?xml version="1.0"?>\n<!-- written by tbem {__version__}; the case is in each data set -->\n'
            '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
            f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")


class RunWriter:
    """Observer of a :class:`tbem.unsteady.Simulation` that writes its outputs.

    It sees each step through its :class:`tbem.records.StepRecord` only.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    vtk_every : int
        Write body and wake snapshots every this many steps (0: none); the last step always.
    num_steps : int
        Steps of the run (the last one is always written).
    case : dict
        The case, recorded in every file with the tbem version.
    wake_every : int or None
        Keep a wake.nc snapshot every this many steps (0: the last step and the one a period
        before it only); None writes no wake.nc.
    steps_per_period : int
        Steps a period (which step is one period before the last).
    wake_attrs : dict, optional
        Extra attributes of wake.nc (density, speed, core radius, ...).
    """

    def __init__(self, out_dir, vtk_every: int = 1, *, num_steps: int, case: dict, wake_every: int | None = None,
                 steps_per_period: int = 1, wake_attrs: dict | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.vtk_dir = self.out_dir / "vtk"
        self.vtk_every = int(vtk_every)
        self.num_steps = int(num_steps)
        self.meta = {"tbem_version": __version__, "case": json.dumps(case)}
        self.out_dir.mkdir(parents=True, exist_ok=True)  # vtk/ only once a snapshot is written
        (self.out_dir / "summary.json").unlink(missing_ok=True)
        self.body_entries: list[tuple[float, str]] = []
        self.wake_entries: list[tuple[float, str]] = []
        self.case = case
        self.wake_attrs = dict(wake_attrs or {})
        self.wake = (None if wake_every is None else
                     WakeRecorder(wake_every, num_steps=num_steps, steps_per_period=steps_per_period))

    def snapshot(self, record) -> None:
        """Write the body and the wake of a :class:`tbem.records.StepRecord` (the solve instant t_n)."""
        n, t = record.n, record.t
        name = f"body_{n:06d}.vtp"
        write_surface(self.vtk_dir / name, record.body_nodes,
                      {"mu": record.mu, "sigma": record.sigma, "Cp": record.cp}, self.meta)
        self.body_entries.append((t, name))
        nodes, mu = record.wake_sheet  # the frozen rows (oldest first), then the Kutta strip to the TE
        if nodes.shape[0] >= 2:
            name = f"wake_{n:06d}.vtp"
            write_surface(self.vtk_dir / name, nodes, {"mu": mu.reshape(-1)}, self.meta)
            self.wake_entries.append((t, name))

    def __call__(self, record) -> None:
        """Per-step observer (see :attr:`tbem.unsteady.Simulation.observers`)."""
        n = record.n
        if self.wake is not None:
            self.wake(record)
        if self.vtk_every and (n % self.vtk_every == 0 or n == self.num_steps - 1):
            self.snapshot(record)

    def state(self) -> dict:
        """What the writer has gathered so far (series entries, wake snapshots) and its settings:
        for a checkpoint."""
        names = [name for _, name in self.body_entries + self.wake_entries]
        return {"settings": self._settings(), "body_entries": list(self.body_entries),
                "wake_entries": list(self.wake_entries),
                "wake_snapshots": None if self.wake is None else list(self.wake.snapshots),
                "snapshot_sizes": {name: (self.vtk_dir / name).stat().st_size for name in names}}

    def _settings(self) -> dict:
        return {"vtk_every": self.vtk_every, "wake_every": None if self.wake is None else self.wake.every,
                "num_steps": self.num_steps}

    def unrestorable(self, state: dict) -> str | None:
        """Why :meth:`restore` cannot take ``state`` (other settings, VTK snapshots no longer on
        disk), or None."""
        if state.get("settings") != self._settings():
            return f"it was written with other output settings ({state.get('settings')}, here {self._settings()})"
        sizes = state["snapshot_sizes"]

        def same(name):  # the file the checkpoint's run wrote, not another run's of the same name
            path = self.vtk_dir / name
            return path.is_file() and path.stat().st_size == sizes.get(name)

        missing = [name for _, name in state["body_entries"] + state["wake_entries"] if not same(name)]
        if missing:
            return f"{len(missing)} of the VTK snapshots it lists are gone or changed ({missing[0]}, ...)"
        return None

    def restore(self, state: dict) -> None:
        """Take back :meth:`state` (check :meth:`unrestorable` first); the VTK snapshots in the
        folder that it does not list (a killed run's beyond its checkpoint, atomic writes cut short)
        are removed."""
        reason = self.unrestorable(state)
        if reason is not None:
            raise ValueError(reason)
        self.body_entries, self.wake_entries = list(state["body_entries"]), list(state["wake_entries"])
        if self.wake is not None:
            self.wake.snapshots = list(state["wake_snapshots"])
        listed = {name for _, name in self.body_entries + self.wake_entries}
        if self.vtk_dir.is_dir():
            for path in self.vtk_dir.iterdir():
                ours = path.suffix in (".vtp", ".pvd") or ".tmp-" in path.name
                if ours and path.is_file() and path.name not in listed:
                    path.unlink(missing_ok=True)

    def finish(self, sim, summary: dict) -> dict:
        """Write the series files, history.nc, wake.nc and (last) summary.json; return the paths."""
        from tbem.results import history_dataset

        paths = {}
        if self.body_entries:
            paths["body_series"] = write_text(self.vtk_dir / "body.pvd", pvd_text(self.body_entries))
        if self.wake_entries:
            paths["wake_series"] = write_text(self.vtk_dir / "wake.pvd", pvd_text(self.wake_entries))
        if self.body_entries:
            wake_at = dict(self.wake_entries)
            both = []
            for t, name in self.body_entries:
                both.append((t, name, 0))
                if t in wake_at:
                    both.append((t, wake_at[t], 1))
            paths["series"] = write_text(self.vtk_dir / "run.pvd", pvd_text(both))
        ds = history_dataset(sim)
        with atomic_path(self.out_dir / "history.nc") as tmp:
            ds.to_netcdf(tmp, engine="h5netcdf")
        paths["history"] = self.out_dir / "history.nc"
        if self.wake is not None and self.wake.snapshots:
            paths["wake"] = write_wake(self.out_dir / "wake.nc", self.wake.snapshots, case=self.case,
                                       attrs=self.wake_attrs)
        paths["summary"] = write_json(self.out_dir / "summary.json", summary)
        return paths


def write_checkpoint(path, sim, writer) -> None:
    """Write the state of ``sim`` (:meth:`tbem.unsteady.Simulation.checkpoint`: its fingerprint
    first) and then of its :class:`RunWriter` to ``path``, atomically."""
    data = sim.checkpoint() + pickle.dumps(writer.state(), protocol=pickle.HIGHEST_PROTOCOL)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


#: Verdicts of :func:`resume_from_checkpoint` that leave the checkpoint usable by the run it belongs to.
NOT_THIS_RUN = "not this run's"


def resume_from_checkpoint(path, sim, writer) -> str | None:
    """Restore a fresh ``sim`` and its ``writer`` from the checkpoint file ``path``. Returns None
    when they continue from it; otherwise, with a warning that says why and nothing changed,
    :data:`NOT_THIS_RUN` (another case, body or tbem version, other output settings: the
    checkpoint is good for its own run) or "damaged" (unreadable, or VTK snapshots it lists are
    gone: it is good for nothing)."""
    import io

    from tbem.unsteady import CheckpointMismatch, checkpoint_fingerprint

    path = Path(path)

    def refuse(verdict, why):
        warnings.warn(f"checkpoint {path} {why}; the run starts from step 0", stacklevel=3)
        return verdict

    try:
        data = path.read_bytes()
        checkpoint_fingerprint(data)
    except (OSError, CheckpointMismatch) as exc:
        return refuse("damaged", f"is damaged ({exc})")
    try:
        sim.check_checkpoint(data)
    except CheckpointMismatch as exc:
        return refuse(NOT_THIS_RUN, f"is not this run's ({exc})")
    try:
        stream = io.BytesIO(data)
        for _ in range(2):
            pickle.load(stream)  # the simulation's fingerprint and state
        writer_state = pickle.load(stream)
        reason = writer.unrestorable(writer_state)
    except Exception as exc:
        return refuse("damaged", f"is damaged ({type(exc).__name__}: {exc})")
    if reason is not None:
        gone = "VTK snapshots" in reason  # good for nothing then
        return refuse("damaged" if gone else NOT_THIS_RUN, f"does not fit this run's outputs: {reason}")
    try:
        sim.restore(data)  # checks its payload before it changes anything
    except CheckpointMismatch as exc:
        return refuse("damaged", f"is damaged ({exc})")
    writer.restore(writer_state)
    return None


def checkpointing(progress, sim, writer, path, every: int):
    """A progress callback ``f(done, total)`` that calls ``progress`` (if any) and writes a
    checkpoint to ``path`` after every ``every`` steps but the last (0: never)."""

    def step_done(done, total):
        if progress is not None:
            progress(done, total)
        if every > 0 and done % every == 0 and done < total:
            write_checkpoint(path, sim, writer)

    return step_done


def run_case(case, out_dir, *, vtk_every: int = 0, wake_every: int = 0, backend: str = "taichi", progress=None,
             checkpoint=None, checkpoint_periods: int = 1, remove_checkpoint: bool = True) -> dict:
    """Run ``case`` (a :class:`tbem.config.Case`) and write its run folder, as ``tbem run`` does:
    summary.json (last, on success), history.nc, wake.nc and the VTK series. Returns the summary.

    For scripts and sweeps; needs :func:`tbem.init`. An earlier run's outputs in ``out_dir`` are
    removed first (an interrupted run therefore never leaves a summary beside newer files).
    ``SimulationDiverged`` propagates, with no summary written.

    With ``checkpoint`` (a file path), the state of the run is written there, atomically, every
    ``checkpoint_periods`` periods (:meth:`tbem.unsteady.Simulation.checkpoint`), and a run that
    finds a checkpoint of the same case (and tbem version) there continues from it instead of
    starting over: a killed run loses at most that many periods, and its results are bitwise
    those of an uninterrupted run. The file is removed when the run ends, whether it finished
    or diverged (on success only if ``remove_checkpoint``: a sweep's worker removes it once the
    case's record is written). A run of one period writes none. A checkpoint that does not fit (another case, a damaged file, VTK snapshots that
    are gone) is ignored with a warning. ``summary["resumed_from_step"]`` says where the run
    resumed (None: it ran from the start); its ``seconds_steps`` include the killed part's.
    """
    from tbem.results import summary as make_summary
    from tbem.results import wake_attributes
    from tbem.unsteady import Simulation, SimulationDiverged

    out_dir = Path(out_dir)
    sim = Simulation(case, backend=backend)
    writer_args = dict(vtk_every=vtk_every, num_steps=sim.num_steps, case=case.to_dict(), wake_every=wake_every,
                       steps_per_period=sim.steps_per_period, wake_attrs=wake_attributes(sim))
    from tbem.validation import require_int

    checkpoint = None if checkpoint is None else Path(checkpoint)
    every = require_int("checkpoint_periods", checkpoint_periods, minimum=1) * sim.steps_per_period
    resumed = None
    if checkpoint is not None and checkpoint.is_file():
        writer = RunWriter(out_dir, **writer_args)  # removes an old summary only: VTK snapshots stay for it
        if resume_from_checkpoint(checkpoint, sim, writer) is None:
            resumed = sim.n
            # The killed run's outputs beyond its checkpoint go (the writer removed its unlisted snapshots).
            remove_outputs(p for p in existing_outputs(out_dir) if p.parent != writer.vtk_dir)
    if resumed is None:
        remove_outputs(existing_outputs(out_dir))
        writer = RunWriter(out_dir, **writer_args)
    sim.observers.append(writer)
    try:
        sim.run(progress=progress if checkpoint is None else checkpointing(progress, sim, writer, checkpoint, every))
    except SimulationDiverged:
        if checkpoint is not None:
            checkpoint.unlink(missing_ok=True)  # deterministic: a resumed run would diverge again
        raise
    result = make_summary(sim)
    writer.finish(sim, result)
    if checkpoint is not None and remove_checkpoint:
        checkpoint.unlink(missing_ok=True)
    return result
