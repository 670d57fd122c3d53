"""Checkpoints of the time loop: a run restored from one continues bitwise as the uninterrupted run.

The checks are exact (``assert_array_equal``): every kernel sum is deterministic (one loop per
receiver, docs/method.md §5.7), so a restored run that took the same state gives the same bits;
any state the checkpoint misses shows up as a difference.
"""

import io
import pickle

import numpy as np
import pytest

from tbem.config import Case, HeaveConfig, NumericsConfig, PitchConfig, WingConfig
from tbem.unsteady import CheckpointMismatch, Simulation


def _case(pitch=None, **numerics):
    nm = dict(chordwise=6, spanwise=6, steps_per_period=12, periods=2, wake="free")
    nm.update(numerics)
    return Case(wing=WingConfig(span=3.0, chord=1.0), heave=HeaveConfig(amplitude=1.0, strouhal=0.3),
                pitch=PitchConfig(**(pitch or {"amplitude_deg": 30.0, "phase_deg": 90.0})),
                numerics=NumericsConfig(**nm))


def _assert_same_run(a: Simulation, b: Simulation) -> None:
    assert a.n == b.n == a.num_steps
    for key, value in a.history.items():
        np.testing.assert_array_equal(b.history[key], value, err_msg=key)
    np.testing.assert_array_equal(b.wake.active_nodes, a.wake.active_nodes)
    np.testing.assert_array_equal(b.wake.active_mu, a.wake.active_mu)
    np.testing.assert_array_equal(b.last.mu, a.last.mu)
    assert getattr(b.wake_evaluator, "calls", None) == getattr(a.wake_evaluator, "calls", None)


PITCH_LAWS = {
    "harmonic": None,
    # the paper's PPC wing, strongly coupled (the secant slope and Newmark's state carry over)
    "passive": {"law": "passive", "stiffness_over_density": 4.0, "damping_ratio": 1.0, "shell_thickness": 0.01},
    # the APC law: its switches fall inside steps (rate jumps, mu_K's shed steps)
    "active": {"law": "active", "a_max_deg": 7.0},
}
#: Numerics per law beyond _case's (the active law also on a schedule refined near its dwells).
NUMERICS = {"active, refined": {"dwell_refinement": 4}}
PITCH_LAWS["active, refined"] = PITCH_LAWS["active"]


@pytest.mark.parametrize("law", sorted(PITCH_LAWS))
def test_restored_run_continues_bitwise(law):
    """Stopped mid-period (step 17 of 24), checkpointed, restored into a fresh Simulation of the
    same case and run to the end: every history series, the wake and the body's mu are the
    uninterrupted run's, to the bit; the free wake rolls up with the treecode ("on")."""
    case = _case(PITCH_LAWS[law], fast_wake="on" if law == "harmonic" else "auto", **NUMERICS.get(law, {}))
    straight = Simulation(case)
    straight.run()
    first = Simulation(case)
    for _ in range(17):
        first.step()
    data = first.checkpoint()
    resumed = Simulation(case)
    resumed.restore(data)
    assert resumed.n == 17
    resumed.run()
    _assert_same_run(straight, resumed)


def test_checkpoint_between_a_restart_and_the_step_that_finishes_it():
    """On a refined schedule the differencing restarts at a switch (step k) and the step after it still
    uses the restart (tbem.unsteady.Simulation._rate_jumps, _solve); a checkpoint taken between the two
    carries it, and the resumed run is the uninterrupted one to the bit."""
    case = _case(PITCH_LAWS["active, refined"], **NUMERICS["active, refined"])
    probe = Simulation(case)
    while probe._mu_restart is None:
        probe.step()
    k = probe._mu_restart[0]
    assert 2 <= k < probe.num_steps - 1
    straight = Simulation(case)
    straight.run()
    first = Simulation(case)
    for _ in range(k + 1):
        first.step()
    assert first._mu_restart == (k, probe._mu_restart[1])  # pending for step k + 1
    resumed = Simulation(case)
    resumed.restore(first.checkpoint())
    resumed.run()
    _assert_same_run(straight, resumed)


def test_checkpoint_at_a_period_boundary_and_of_a_prescribed_wake():
    case = _case(wake="prescribed")
    straight = Simulation(case)
    straight.run()
    first = Simulation(case)
    for _ in range(12):
        first.step()
    resumed = Simulation(case)
    resumed.restore(first.checkpoint())
    resumed.run()
    _assert_same_run(straight, resumed)


def test_checkpoint_refuses_another_simulation():
    """A checkpoint restores only into the case (and tbem version) that wrote it; damaged bytes and a
    simulation that already stepped are refused, each with a message that says why."""
    sim = Simulation(_case())
    sim.step()
    data = sim.checkpoint()
    other = Simulation(_case(steps_per_period=16))
    with pytest.raises(CheckpointMismatch, match="case"):
        other.restore(data)
    assert other.n == 0
    with pytest.raises(CheckpointMismatch, match="not a tbem checkpoint"):
        Simulation(_case()).restore(b"garbage" + data)
    with pytest.raises(RuntimeError, match="has not stepped yet"):
        sim.restore(data)
    stream = io.BytesIO(data)
    fingerprint = pickle.load(stream)
    fingerprint["tbem_version"] = "0.0.1"
    with pytest.raises(CheckpointMismatch, match="tbem_version"):
        Simulation(_case()).restore(pickle.dumps(fingerprint) + stream.read())
    with pytest.raises(CheckpointMismatch, match="damaged"):  # a good fingerprint, a damaged state
        Simulation(_case()).restore(data[: len(data) - 100])


def test_checkpoint_refuses_another_body_or_heave_series(tmp_path):
    """The same case dict with another body (a custom geometry) or an edited heave series file is
    another simulation: the fingerprint holds the body's corners and the series' samples."""
    from tbem.geometry.wing import wing_from_case

    case = _case()
    sim = Simulation(case)
    sim.step()
    thicker = Case.from_dict({**case.to_dict(), "wing": {**case.to_dict()["wing"], "section": "NACA0015"}})
    with pytest.raises(CheckpointMismatch, match="body_sha256"):
        Simulation(case, body=wing_from_case(thicker)).restore(sim.checkpoint())
    series = tmp_path / "heave.csv"
    t = np.linspace(0.0, 30.0, 601)

    def heave_case(scale):
        series.write_text("t,h\n" + "".join(f"{a},{scale * np.sin(0.9 * a)}\n" for a in t))
        return Case.from_dict({**case.to_dict(), "heave": {"series": str(series), "period": 7.0, "amplitude": 1.0}})

    first = Simulation(heave_case(1.0))
    first.step()
    data = first.checkpoint()
    with pytest.raises(CheckpointMismatch, match="heave_sha256"):
        Simulation(heave_case(1.1)).restore(data)


# ---- run folders (tbem.run_case) and sweeps ------------------------------------------------------------
class _Killed(Exception):
    """Stands for a kill: the run stops between two steps, as SIGKILL would stop it."""


def _kill_at(step):
    def progress(done, total):
        if done == step:
            raise _Killed

    return progress


def test_run_case_resumes_a_killed_run_from_its_checkpoint(tmp_path):
    """A run killed at step 19 of 24 (checkpoint at step 12, one period) continues from step 12: the
    summary's figures and history.nc are the uninterrupted run's, to the bit, the wake.nc
    snapshots too, and the checkpoint is gone once the run has finished."""
    import xarray as xr

    from tbem.io.run_output import run_case

    case = _case()
    straight = run_case(case, tmp_path / "straight", wake_every=6)
    ckpt = tmp_path / "resumed" / ".checkpoint"
    with pytest.raises(_Killed):
        run_case(case, tmp_path / "resumed", wake_every=6, checkpoint=ckpt, progress=_kill_at(19))
    assert ckpt.is_file() and not (tmp_path / "resumed" / "summary.json").exists()
    resumed = run_case(case, tmp_path / "resumed", wake_every=6, checkpoint=ckpt)
    assert straight["resumed_from_step"] is None and resumed["resumed_from_step"] == 12
    for key in ("C_T", "C_P", "eta", "thrust_mean", "power_mean", "eta_hydro", "pitch", "period_mean_thrust"):
        assert resumed[key] == straight[key], key
    assert not ckpt.exists()
    for name in ("history.nc", "wake.nc"):
        a = xr.open_dataset(tmp_path / "straight" / name, engine="h5netcdf")
        b = xr.open_dataset(tmp_path / "resumed" / name, engine="h5netcdf")
        xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_run_case_ignores_a_checkpoint_of_another_case_with_a_warning(tmp_path):
    from tbem.io.run_output import run_case

    ckpt = tmp_path / "out" / ".checkpoint"
    with pytest.raises(_Killed):
        run_case(_case(), tmp_path / "out", checkpoint=ckpt, progress=_kill_at(14))
    other = _case(periods=1)
    with pytest.warns(UserWarning, match="is not this run's"):
        summary = run_case(other, tmp_path / "out", checkpoint=ckpt)
    assert summary["resumed_from_step"] is None and not ckpt.exists()
    ckpt.write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="is damaged"):
        assert run_case(other, tmp_path / "out", checkpoint=ckpt)["resumed_from_step"] is None
    with pytest.raises(_Killed):  # the same case with other output settings: a mixed wake.nc otherwise
        run_case(_case(), tmp_path / "out", wake_every=6, checkpoint=ckpt, progress=_kill_at(14))
    with pytest.warns(UserWarning, match="does not fit this run's outputs"):
        assert run_case(_case(), tmp_path / "out", wake_every=4, checkpoint=ckpt)["resumed_from_step"] is None
    with pytest.raises(ValueError, match="checkpoint_periods"):
        run_case(_case(), tmp_path / "out", checkpoint=ckpt, checkpoint_periods=0)


def test_a_sweep_case_continues_from_its_checkpoint(tmp_path):
    """The worker finds the case's checkpoint in OUT/.sweep-checkpoints/ (left by a killed worker),
    continues from it, records the uninterrupted run's figures and removes it; the driver's clean-up
    removes a checkpoint whose case has a record and keeps the others."""
    from tbem.io.run_output import run_case
    from tbem.sweep import case_hash, read_record
    from tbem.sweep.driver import _clean_tmp
    from tbem.sweep.records import LOCK_NAME, checkpoint_path
    from tbem.sweep.worker import run_point

    case = _case(wake="prescribed")
    out = tmp_path / "out"
    (out / ".sweep-tmp").mkdir(parents=True)
    (out / "cases").mkdir()
    (out / LOCK_NAME).write_text('{"token": "t0"}')
    digest = case_hash(case)
    ckpt = checkpoint_path(out, digest)
    with pytest.raises(_Killed):
        run_case(case, out / ".sweep-tmp" / "killed", checkpoint=ckpt, progress=_kill_at(15))
    _clean_tmp(out)  # what the next sweep run does first: the checkpoint of a case in flight stays
    assert ckpt.is_file() and not any((out / ".sweep-tmp").iterdir())
    record = run_point({"hash": digest, "case": case.to_dict(), "axes": {}, "out": str(out), "token": "t0"})
    straight = run_case(case, tmp_path / "straight")
    assert record["status"] == "ok" and read_record(out, digest) == record
    assert record["figures"]["C_T"] == straight["C_T"] and record["figures"]["eta"] == straight["eta"]
    import json

    assert json.loads((out / "runs" / digest / "summary.json").read_text())["resumed_from_step"] == 12
    assert not ckpt.exists()
    import os

    stale, other = checkpoint_path(out, digest), checkpoint_path(out, "0" * 16)
    stale.write_bytes(b"x")  # newer than the case's record: a retried case's (--retry-failed), kept
    other.write_bytes(b"y")
    _clean_tmp(out)
    assert stale.exists() and other.exists()
    record_time = (out / "cases" / f"{digest}.json").stat().st_mtime
    os.utime(stale, (record_time - 10, record_time - 10))  # older than the record: the case ended after it
    _clean_tmp(out)
    assert not stale.exists() and other.exists()  # the driver removes the other sweeps' after planning


def test_a_sweep_run_says_which_cases_continue(tmp_path):
    """The sweep driver counts the cases in flight that continue from a checkpoint, and says so."""
    import io
    import json

    from tbem.io.run_output import run_case
    from tbem.sweep import load_sweep, run_sweep
    from tbem.sweep.progress import PlainProgress
    from tbem.sweep.records import checkpoint_path

    path = tmp_path / "sweep.toml"
    path.write_text('title = "two"\n[base.numerics]\nchordwise = 6\nspanwise = 4\nsteps_per_period = 12\nperiods = 2\n'
                    'wake = "prescribed"\n[axes]\n"heave.strouhal" = [0.2, 0.3]\n')
    out = tmp_path / "out"
    point = load_sweep(path).points[0]
    with pytest.raises(_Killed):
        run_case(point.case, tmp_path / "killed", checkpoint=checkpoint_path(out, point.hash), progress=_kill_at(13))
    log = io.StringIO()
    report = run_sweep(path, out, workers=1, progress=PlainProgress(log))
    assert "2 cases to run (0 already done, 1 from its checkpoint)" in log.getvalue()
    assert report.resuming == 1 and report.ok == 2
    resumed = {h.name: json.loads((h / "summary.json").read_text())["resumed_from_step"] for h in (out / "runs").iterdir()}
    assert resumed == {point.hash: 12, load_sweep(path).points[1].hash: None}
    assert not any((out / ".sweep-checkpoints").iterdir())
    stray = checkpoint_path(out, "0" * 16)  # not a case of this sweep (a replaced one's)
    stray.write_bytes(b"y")
    run_sweep(path, out, workers=1)
    assert not stray.exists()


def test_run_case_does_not_take_snapshots_another_run_rewrote(tmp_path):
    """The VTK snapshots a checkpoint lists must be the ones its run wrote (by size): one rewritten by
    another run under the same name makes the checkpoint good for nothing, and the run starts over."""
    from tbem.io.run_output import run_case

    ckpt = tmp_path / "out" / ".checkpoint"
    with pytest.raises(_Killed):
        run_case(_case(), tmp_path / "out", vtk_every=6, checkpoint=ckpt, progress=_kill_at(19))
    (tmp_path / "out" / "vtk" / "body_000006.vtp").write_bytes(b"another run's")
    with pytest.warns(UserWarning, match="gone or changed"):
        summary = run_case(_case(), tmp_path / "out", vtk_every=6, checkpoint=ckpt)
    assert summary["resumed_from_step"] is None and not ckpt.exists()
    assert (tmp_path / "out" / "vtk" / "body_000006.vtp").stat().st_size > 100  # rewritten by the run
