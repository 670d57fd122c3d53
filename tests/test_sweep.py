"""Sweeps (tbem.sweep, `tbem sweep`): strict sweep files, one atomic record per case named by the
case's hash, resume after a real SIGKILL, failures recorded, and the same results from local
worker processes and a dask LocalCluster.

Every case is tiny (N_c 6, N_s 4, 16 steps a period, 2 periods, prescribed wake: about a second
each); the failing case is a real one: the passive law's explicit coupling on the light aluminium
wing diverges at step 2-3 (added inertia about 9 x the structural one, docs/method.md §7).
"""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from tbem import __version__
from tbem.cli import main
from tbem.config import Case
from tbem.sweep import case_hash, load_sweep, read_record, record_path, run_path, run_sweep, sweep_dataset
from tbem.sweep.records import LOCK_NAME
from tbem.sweep.worker import run_point
from tbem.validation import InputError

TINY = {"chordwise": 6, "spanwise": 4, "steps_per_period": 16, "periods": 2, "wake": "prescribed"}
TINY_TOML = "[base.numerics]\nchordwise = 6\nspanwise = 4\nsteps_per_period = 16\nperiods = 2\nwake = \"prescribed\"\n"
#: Two Strouhal numbers by two couplings of the passive law: the explicit ones diverge.
PASSIVE = ('title = "tiny passive"\n' + TINY_TOML
           + "[base.pitch]\nlaw = \"passive\"\nstiffness_over_density = 4.0\n"
           + "[axes]\nheave.strouhal = [0.2, 0.3]\n\"pitch.coupling\" = [\"strong\", \"explicit\"]\n")
FIGURES = ("C_T", "C_P", "eta", "eta_hydro", "eta_heave", "C_T_chord", "theta_amplitude_deg", "max_abs_alpha_deg",
           "periodicity_error")


def _write(folder, text, name="sweep.toml"):
    path = folder / name
    path.write_text(text)
    return path


def _records(out):
    """{hash: record} of every file in OUT/cases (each must be valid JSON, named by its hash)."""
    found = {}
    for path in sorted((out / "cases").iterdir()):
        record = json.loads(path.read_text())
        assert path.name == f"{record['hash']}.json", path
        found[record["hash"]] = record
    return found


def _mtimes(out):
    return {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()}


# ---- the sweep file ---------------------------------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    (TINY_TOML + "[axes]\n\"heave.strouhl\" = [0.2]\n",
     "axis 'heave.strouhl': unknown key 'strouhl' in [heave]: allowed keys are"),
    (TINY_TOML + "[axes]\nheav.strouhal = [0.2]\n", "axis 'heav.strouhal': unknown case section 'heav'"),
    (TINY_TOML + "[axes]\nheave.strouhal = []\n", "axis 'heave.strouhal' is empty"),
    (TINY_TOML + "[axes]\nheave.strouhal = 0.2\n", "axis 'heave.strouhal' = 0.2 is invalid: expected a list"),
    (TINY_TOML + "[axes]\nheave.strouhal = [0.2, 7.0]\n",
     "axis 'heave.strouhal': heave.strouhal = 7.0 is invalid: allowed range is (0, 5] [-]"),
    (TINY_TOML + "[axes]\n\"numerics.chordwise\" = [6, 3]\n",
     "axis 'numerics.chordwise': numerics.chordwise = 3 is invalid: allowed range is [4, 100000] (integer)"),
    (TINY_TOML + "[axes]\nheave.strouhal = [0.2, 0.2]\n", "axis 'heave.strouhal' has the value 0.2 twice"),
    ("titel = \"x\"\n" + TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n",
     "unknown key(s) ['titel'] in the sweep file: allowed keys are ['axes', 'base', 'mode', 'quick', 'title']"),
    ("mode = \"list\"\n" + TINY_TOML + "[axes]\nheave.strouhal = [0.2, 0.3]\n\"numerics.periods\" = [2]\n",
     "mode = 'list' zips the axes into cases, so they must have equal lengths: 'heave.strouhal' has 2, "
     "'numerics.periods' has 1"),
    ("mode = \"zip\"\n" + TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n", "mode = 'zip' is unknown"),
    (TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n[quick.axes]\n\"heave.amplitude\" = [1.0]\n",
     "[quick.axes]: 'heave.amplitude' is not an axis of the sweep"),
    (TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n[quick.numerics]\nchordwise = 2\n",
     "[quick.numerics]: numerics.chordwise = 2 is invalid"),
    ("base = \"missing.toml\"\n[axes]\nheave.strouhal = [0.2]\n", "missing.toml' does not exist"),
])
def test_a_bad_sweep_file_is_a_named_error(tmp_path, text, expected):
    with pytest.raises(InputError) as info:
        load_sweep(_write(tmp_path, text))
    assert expected in str(info.value)


def test_base_file_overrides_axes_and_quick(tmp_path):
    """base names a case file relative to the sweep file, [base] sections override it, the axes
    override both, and --quick swaps in its numerics and axis values."""
    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "apc.toml").write_text("[pitch]\nlaw = \"active\"\na_max_deg = 7.0\n[numerics]\n"
                                                 "chordwise = 20\nspanwise = 30\n")
    path = _write(tmp_path, "[base]\nfile = \"cases/apc.toml\"\n[base.numerics]\nchordwise = 12\n"
                  "[axes]\npitch.a_max_deg = [4, 8, 12]\n\"heave.strouhal\" = [0.2, 0.3]\n"
                  "[quick]\nnumerics = { chordwise = 6 }\naxes = { \"pitch.a_max_deg\" = [8] }\n")
    sweep = load_sweep(path)
    assert sweep.shape == (3, 2) and sweep.title == "sweep"
    first = sweep.points[0].case
    assert (first.pitch.law, first.pitch.a_max_deg, first.heave.strouhal) == ("active", 4, 0.2)
    assert (first.numerics.chordwise, first.numerics.spanwise) == (12, 30)
    assert [p.values for p in sweep.points[:2]] == [{"pitch.a_max_deg": 4, "heave.strouhal": 0.2},
                                                   {"pitch.a_max_deg": 4, "heave.strouhal": 0.3}]
    quick = load_sweep(path, quick=True)
    assert quick.shape == (1, 2) and quick.quick
    assert {p.case.numerics.chordwise for p in quick.points} == {6}
    assert {p.case.pitch.a_max_deg for p in quick.points} == {8}


def test_case_hash_is_the_sha256_of_the_canonical_case():
    """Numbers hash as floats (4 and 4.0 are one case to the solver); the numerics are part of it."""
    a = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4}, "numerics": TINY})
    b = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0}, "numerics": TINY})
    c = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0},
                        "numerics": {**TINY, "chordwise": 8}})

    def floats(x):
        if isinstance(x, dict):
            return {k: floats(v) for k, v in x.items()}
        return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x

    text = json.dumps(floats(b.to_dict()), sort_keys=True, separators=(",", ":"))
    assert case_hash(a) == case_hash(b) == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert case_hash(c) != case_hash(b)
    # The near wake's default (0) and an explicit 0 are one case; a near wake on is another.
    explicit = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0},
                               "numerics": {**TINY, "near_wake_length": 0.5}})
    off = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0},
                          "numerics": {**TINY, "near_wake_length": 0.0}})
    assert case_hash(off) == case_hash(b) != case_hash(explicit)


def test_list_mode_dataset_before_any_run(tmp_path):
    """List mode: one "case" dimension with the axes as coordinates along it; cases without a
    record are "missing" with NaN figures."""
    path = _write(tmp_path, "mode = \"list\"\n" + TINY_TOML
                  + "[axes]\nheave.strouhal = [0.2, 0.3, 0.3]\n\"numerics.periods\" = [2, 2, 3]\n")
    sweep = load_sweep(path)
    ds = sweep_dataset(sweep, tmp_path / "out")
    assert ds.C_T.dims == ("case",) and ds.sizes["case"] == 3
    assert list(ds.heave__strouhal.values) == [0.2, 0.3, 0.3] and list(ds.numerics__periods.values) == [2, 2, 3]
    assert ds.heave__strouhal.attrs["key"] == "heave.strouhal"
    assert list(ds.status.values) == ["missing"] * 3 and np.all(np.isnan(ds.C_T.values))
    assert list(ds.hash.values) == [p.hash for p in sweep.points]


@pytest.mark.parametrize("args, expected", [
    (["--workers", "0"], "tbem: error: --workers = 0 is invalid: allowed range is [1, inf) (integer)"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "tbem: error: --workers = 2 is for local worker"),
    (["--quick"], "tbem: error: quick (--quick): the sweep file has no [quick] table"),
])
def test_cli_bad_input_exits_2_before_anything_runs(tmp_path, capsys, args, expected):
    path = _write(tmp_path, TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and expected in err
    assert not out.exists()


def test_cli_bad_axis_value_exits_2(tmp_path, capsys):
    path = _write(tmp_path, TINY_TOML + "[axes]\n\"pitch.amplitude_deg\" = [10, \"big\"]\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "axis 'pitch.amplitude_deg' = [10, 'big'] mixes numbers and strings" in capsys.readouterr().err


def test_a_folder_that_another_sweep_holds_is_refused(tmp_path, capsys):
    """One sweep run at a time per folder: the second gets exit 2, and the holder's lock is left alone."""
    fcntl = pytest.importorskip("fcntl")
    path = _write(tmp_path, TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n")
    out = tmp_path / "out"
    out.mkdir()
    with open(out / LOCK_NAME, "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.write(json.dumps({"token": "theirs", "pid": 12345, "host": "elsewhere"}))
        held.flush()
        assert main(["sweep", str(path), "--out", str(out)]) == 2
    assert "is in use by another tbem sweep (pid 12345 on elsewhere)" in capsys.readouterr().err
    assert json.loads((out / LOCK_NAME).read_text())["token"] == "theirs"
    assert not any((out / "cases").iterdir())


def test_a_folder_of_another_sweep_is_refused_unless_replaced(tmp_path, capsys):
    """OUT/sweep.json names the sweep a folder holds: a sweep with another title or other cases is
    refused (exit 2) before it runs or rewrites results.nc; --replace-sweep runs it there, and
    the records of both stay."""
    first = _write(tmp_path, 'title = "A"\n' + TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n", "a.toml")
    out = tmp_path / "out"
    assert main(["sweep", str(first), "--out", str(out), "--workers", "1"]) == 0
    held = json.loads((out / "sweep.json").read_text())
    assert held["title"] == "A" and held["cases"] == [p.hash for p in load_sweep(first).points]
    results = (out / "results.nc").stat().st_mtime_ns
    capsys.readouterr()
    for name, text in (("b.toml", 'title = "B"\n' + TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n"),
                       ("c.toml", 'title = "A"\n' + TINY_TOML + "[axes]\nheave.strouhal = [0.4]\n")):
        assert main(["sweep", str(_write(tmp_path, text, name)), "--out", str(out), "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert f"holds another sweep: 'A' (1 cases, from {first})" in err and "--replace-sweep" in err, err
    assert (out / "results.nc").stat().st_mtime_ns == results and len(list((out / "cases").iterdir())) == 1
    renamed = tmp_path / "b.toml"  # the same case under another title: nothing to run, results.nc rebuilt
    assert main(["sweep", str(renamed), "--out", str(out), "--workers", "1", "--replace-sweep"]) == 0
    assert json.loads((out / "sweep.json").read_text())["title"] == "B"
    with xr.open_dataset(out / "results.nc") as ds:
        assert ds.attrs["title"] == "B" and list(ds.status.values) == ["ok"]
    assert main(["sweep", str(renamed), "--out", str(out), "--workers", "1"]) == 0  # now it is the folder's sweep


def test_a_record_of_another_shape_reads_as_missing(tmp_path):
    """Valid JSON with the right hash and status but no figures (hand-edited, or another program's)
    is not a record: the case runs again instead of crashing the dataset."""
    digest = "ab6925b52ffdec50"
    (tmp_path / "cases").mkdir()
    for bad in ({"hash": digest, "status": "ok"}, {"hash": digest, "status": "ok", "figures": None, "error": None},
                {"hash": digest, "status": "failed", "figures": {}, "error": 3}):
        record_path(tmp_path, digest).write_text(json.dumps(bad))
        assert read_record(tmp_path, digest) is None
    good = {"hash": digest, "status": "ok", "figures": {}, "error": None}
    record_path(tmp_path, digest).write_text(json.dumps(good))
    assert read_record(tmp_path, digest) == good


def test_an_optional_key_set_to_its_default_is_the_same_case():
    """core_model "vatistas", fast_wake_opening_ratio 0.3 and core_radius 0.05 c are what the case
    resolves the unset keys to: one case, one hash (as near_wake_length = 0 already was)."""
    base = {"pitch": {"law": "passive", "stiffness_over_density": 4.0}, "numerics": TINY}
    plain = case_hash(Case.from_dict(base))
    for key, value in (("core_model", "vatistas"), ("fast_wake_opening_ratio", 0.3), ("core_radius", 0.05)):
        explicit = Case.from_dict({**base, "numerics": {**TINY, key: value}})
        assert case_hash(explicit) == plain, key
    for key, value in (("core_model", "rosenhead"), ("fast_wake_opening_ratio", 0.2), ("core_radius", 0.1)):
        assert case_hash(Case.from_dict({**base, "numerics": {**TINY, key: value}})) != plain, key
    wide = Case.from_dict({**base, "wing": {"chord": 2.0}, "numerics": {**TINY, "core_radius": 0.1}})
    assert case_hash(wide) == case_hash(Case.from_dict({**base, "wing": {"chord": 2.0}}))  # 0.05 c of a 2 m chord


# ---- the worker, in process -------------------------------------------------------------------------
def _task(out, case, token="t0"):
    out.mkdir(parents=True, exist_ok=True)
    return {"hash": case_hash(case), "case": case.to_dict(), "axes": {"pitch.coupling": case.pitch.coupling},
            "out": str(out), "token": token}


def test_worker_records_a_diverged_case_as_failed(tmp_path):
    out = tmp_path / "out"
    case = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0, "coupling": "explicit"},
                           "numerics": TINY})
    task = _task(out, case)
    (out / LOCK_NAME).write_text(json.dumps({"token": "t0"}))
    record = run_point(task)
    assert record["status"] == "failed" and record["error"].startswith("SimulationDiverged: step ")
    assert 'coupling = "strong"' in record["error"]
    assert read_record(out, task["hash"]) == record
    assert record["case"] == case.to_dict() and record["tbem_version"] == __version__
    assert all(record["figures"][f] is None for f in FIGURES)
    assert not run_path(out, task["hash"]).exists() and not any((out / ".sweep-tmp").iterdir())


def test_worker_of_a_sweep_run_that_lost_its_folder_writes_nothing(tmp_path):
    """A case that outlives its sweep run (another run now holds OUT) must not write."""
    out = tmp_path / "out"
    case = Case.from_dict({"numerics": TINY})
    task = _task(out, case, token="old")
    (out / LOCK_NAME).write_text(json.dumps({"token": "new"}))
    record = run_point(task)
    assert record["status"] == "ok" and record["written"] is False
    assert not record_path(out, task["hash"]).exists() and not run_path(out, task["hash"]).exists()


# ---- a real sweep: dataset, failures, resume, retry -------------------------------------------------
@pytest.fixture(scope="module")
def passive_sweep(tmp_path_factory):
    """The PASSIVE sweep run once on 2 local worker processes: (sweep file, OUT, report)."""
    folder = tmp_path_factory.mktemp("passive")
    path = _write(folder, PASSIVE)
    report = run_sweep(path, folder / "out", workers=2)
    return path, folder / "out", report


def _copy(passive_sweep, tmp_path):
    path, out, _ = passive_sweep
    shutil.copytree(out, tmp_path / "out")
    return path, tmp_path / "out"


def test_dataset_has_the_axes_as_coordinates_and_the_records_values(passive_sweep):
    path, out, report = passive_sweep
    assert (report.ran, report.ok, report.failed, report.lost, report.skipped) == (4, 2, 2, 0, 0)
    assert report.status == {"ok": 2, "failed": 2, "missing": 0} and not report.complete
    ds = xr.open_dataset(out / "results.nc", engine="h5netcdf")
    assert ds.C_T.dims == ("heave__strouhal", "pitch__coupling")
    assert list(ds.heave__strouhal.values) == [0.2, 0.3]
    assert list(ds.pitch__coupling.values) == ["strong", "explicit"]
    assert ds.heave__strouhal.attrs["key"] == "heave.strouhal" and ds.heave__strouhal.attrs["units"] == "1"
    assert ds.C_T.attrs["units"] == "1" and "swept area" in ds.C_T.attrs["long_name"]
    assert ds.theta_amplitude_deg.attrs["units"] == "deg" and ds.wall_s.attrs["units"] == "s"
    assert ds.attrs["sweep_text"] == path.read_text() and ds.attrs["tbem_version"] == __version__
    sweep = load_sweep(path)
    for point in sweep.points:
        at = ds.sel(heave__strouhal=point.values["heave.strouhal"], pitch__coupling=point.values["pitch.coupling"])
        record = read_record(out, point.hash)
        assert str(at.hash.values) == point.hash and record["case"] == point.case.to_dict()
        assert record["axes"] == point.values and str(at.status.values) == record["status"]
        assert float(at.wall_s) == record["wall_s"] and str(at.tbem_version.values) == __version__
        if point.values["pitch.coupling"] == "explicit":  # diverged: recorded with its error, no run folder
            assert record["status"] == "failed" and "SimulationDiverged" in str(at.error.values)
            assert all(np.isnan(float(at[f])) for f in FIGURES)
            assert not run_path(out, point.hash).exists()
        else:
            assert record["status"] == "ok" and str(at.error.values) == ""
            summary = json.loads((run_path(out, point.hash) / "summary.json").read_text())
            assert (run_path(out, point.hash) / "history.nc").is_file()
            assert (run_path(out, point.hash) / "wake.nc").is_file()
            assert summary["case"] == point.case.to_dict()
            for f in FIGURES:
                assert float(at[f]) == record["figures"][f]
            assert float(at.C_T) == summary["C_T"] and float(at.theta_amplitude_deg) == \
                summary["pitch"]["theta_amplitude_deg"]
    assert set(_records(out)) == {p.hash for p in sweep.points}


def test_resume_runs_only_the_cases_without_a_record(passive_sweep, tmp_path):
    path, out = _copy(passive_sweep, tmp_path)
    before = _mtimes(out)
    again = run_sweep(path, out, workers=2)
    assert (again.ran, again.skipped) == (0, 4) and _mtimes(out) == before
    sweep = load_sweep(path)
    lost = sweep.points[0]  # an ok case whose record is gone: as if its worker had been killed
    record_path(out, lost.hash).unlink()
    again = run_sweep(path, out, workers=2)
    assert (again.ran, again.ok, again.skipped) == (1, 1, 3)
    after = _mtimes(out)
    assert set(after) == set(before)
    assert [name for name in after if after[name] != before.get(name)] == [f"{lost.hash}.json"]
    assert again.other_versions == {}
    # A record another tbem version made is kept, not re-run, and reported (numbers may differ).
    old = json.loads(record_path(out, lost.hash).read_text())
    record_path(out, lost.hash).write_text(json.dumps({**old, "tbem_version": "0.1.0"}))
    again = run_sweep(path, out, workers=2)
    assert (again.ran, again.skipped) == (0, 4) and again.other_versions == {"0.1.0": 1}


def test_retry_failed_runs_the_failed_cases_again(passive_sweep, tmp_path):
    path, out = _copy(passive_sweep, tmp_path)
    before = _mtimes(out)
    again = run_sweep(path, out, workers=2, retry_failed=True)
    assert (again.ran, again.failed, again.skipped) == (2, 2, 2)
    failed = {f"{h}.json" for h, r in _records(out).items() if r["status"] == "failed"}
    after = _mtimes(out)
    assert {name for name in after if after[name] != before[name]} == failed and len(failed) == 2


# ---- kill -9 mid-sweep, then resume -----------------------------------------------------------------
def test_sigkill_mid_sweep_then_resume_gives_exactly_the_expected_records(tmp_path, capsys):
    path = _write(tmp_path, TINY_TOML + "[axes]\nheave.strouhal = [0.15, 0.2, 0.25, 0.3, 0.35, 0.4]\n")
    out = tmp_path / "out"
    expected = {p.hash for p in load_sweep(path).points}
    log = open(tmp_path / "driver.log", "w")
    driver = subprocess.Popen([sys.executable, "-m", "tbem", "sweep", str(path), "--out", str(out), "--workers", "1"],
                              stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while not (out / "cases").is_dir() or not any(p.name[0] != "." for p in (out / "cases").iterdir()):
            assert driver.poll() is None, (tmp_path / "driver.log").read_text()
            assert time.monotonic() < deadline, "no record appeared"
            time.sleep(0.02)
        os.kill(driver.pid, signal.SIGKILL)  # the driver alone: its worker must die with it
        driver.wait(10)
        deadline = time.monotonic() + 10
        while True:  # the session's processes are gone once its group is empty
            try:
                os.killpg(driver.pid, 0)
            except ProcessLookupError:
                break
            assert time.monotonic() < deadline, "the worker outlived the killed driver"
            time.sleep(0.05)
    finally:
        try:
            os.killpg(driver.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        log.close()
    done = _records(out)  # every record left is valid JSON named by its hash
    assert done and set(done) < expected, "the kill should come mid-sweep"
    assert all(r["status"] == "ok" for r in done.values())
    before = _mtimes(out)

    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert f"{len(expected) - len(done)} ran ({len(expected) - len(done)} ok, 0 failed, 0 lost), {len(done)} skipped" \
        in printed
    assert "6: 6 ok, 0 failed, 0 missing" in printed
    records = _records(out)
    assert set(records) == expected and all(r["status"] == "ok" for r in records.values())
    assert sorted(p.name for p in (out / "cases").iterdir()) == sorted(f"{h}.json" for h in expected)
    assert {name: t for name, t in _mtimes(out).items() if name in before} == before  # finished ones untouched
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(expected)
    assert all((out / "runs" / h / "summary.json").is_file() for h in expected)
    assert not any((out / ".sweep-tmp").iterdir())
    ds = xr.open_dataset(out / "results.nc", engine="h5netcdf")
    assert list(ds.status.values) == ["ok"] * 6 and np.all(np.isfinite(ds.C_T.values))
    assert list(ds.C_T.values) == [records[h]["figures"]["C_T"] for h in ds.hash.values]


# ---- dask.distributed ------------------------------------------------------------------------------
def test_dask_local_cluster_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    path = _write(tmp_path, TINY_TOML + "[axes]\nheave.strouhal = [0.2, 0.3]\n")
    local = run_sweep(path, tmp_path / "local", workers=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_sweep(path, tmp_path / "dask", client=client)
    assert local.ok == remote.ok == 2 and remote.executor.startswith("dask, scheduler tcp://")
    a = xr.open_dataset(tmp_path / "local" / "results.nc", engine="h5netcdf")
    b = xr.open_dataset(tmp_path / "dask" / "results.nc", engine="h5netcdf")
    for f in FIGURES:
        np.testing.assert_allclose(b[f].values, a[f].values, rtol=1e-12, atol=0)
    assert list(b.hash.values) == list(a.hash.values) and list(b.status.values) == ["ok", "ok"]


def test_case_hash_is_pinned():
    """A record's name must not change with an upgrade that leaves the case as it is: the hash of
    this case (the built-in default with a passive law, at tbem 0.1.0's default numerics, written
    out) is pinned. If a new case key with a default changes it, every sweep re-runs: change the pin
    on purpose and say so in the release notes. A case that leaves the numerics to the defaults
    changes hash when they change (0.2.0: N_c 192, N_s 32, 80 steps a period), as it must: it is
    another case."""
    numerics = {"chordwise": 20, "spanwise": 16, "steps_per_period": 40, "periods": 3}
    case = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0}, "numerics": numerics})
    assert case_hash(case) == "2d8aacb8e4c3ec4a"
    implicit = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0}})
    assert case_hash(implicit) != case_hash(case)


def test_a_missing_heave_series_is_named_not_hashed_by_its_path(tmp_path):
    """Hashing the path of a missing series would rename the record once the file appears."""
    from tbem.validation import InputError

    missing = tmp_path / "nowhere.csv"
    data = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0}}).to_dict()
    data["heave"] = {"series": str(missing), "period": 6.5, "amplitude": 1.0}
    with pytest.raises(InputError, match="heave.series"):
        case_hash(data)


def test_a_heave_series_enters_the_hash_by_its_content_not_its_path(tmp_path):
    """The same series in two folders is one case (a moved sweep resumes); an edited one is not."""
    text = "t,h\n" + "\n".join(f"{0.1 * k:.3f},{np.sin(0.1 * k):.12g}" for k in range(400))
    paths = []
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        paths.append(tmp_path / name / "bow.csv")
        paths[-1].write_text(text)

    def case(path):
        return Case.from_dict({"heave": {"series": str(path), "period": 6.0, "amplitude": 1.0}})

    assert case(paths[0]).to_dict() != case(paths[1]).to_dict()
    assert case_hash(case(paths[0])) == case_hash(case(paths[1]))
    paths[1].write_text(text + "\n40.000,0.5")
    assert case_hash(case(paths[0])) != case_hash(case(paths[1]))


def test_dask_workers_with_more_than_one_thread_are_refused(tmp_path):
    distributed = pytest.importorskip("distributed")
    from tbem.validation import InputError

    path = _write(tmp_path, TINY_TOML + "[axes]\nheave.strouhal = [0.2]\n")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        with pytest.raises(InputError, match="nthreads"):
            run_sweep(path, tmp_path / "dask", client=client)
    assert not list((tmp_path / "dask" / "cases").rglob("*.json"))  # refused before any case ran


def test_a_sweep_over_a_string_axis_still_ends_cleanly_without_a_chart(tmp_path, capsys):
    from tbem.cli import main

    path = _write(tmp_path, TINY_TOML + "[axes]\nheave.strouhal = [0.2, 0.3]\n\"numerics.wake\" = [\"prescribed\", \"free\"]\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "2"]) == 0
    assert "chart" not in capsys.readouterr().out
    assert not (tmp_path / "out" / "results.png").exists()


def crash_or_record(task):
    """Stand-in worker function (spawned workers import it from this module): the task named
    "crash" kills its process, the others return an ok record."""
    import os as _os
    import time as _time

    if task["hash"] == "crash":
        _time.sleep(0.2)
        _os._exit(3)
    _time.sleep(0.5)
    return {"hash": task["hash"], "status": "ok"}


def thread_environment(task):
    """Stand-in worker function: what the worker process's BLAS and OpenMP libraries read at load."""
    import os as _os

    from tbem.sweep.executors import WORKER_ENVIRONMENT

    return {"hash": task["hash"], "status": "ok", "environment": {k: _os.environ.get(k) for k in WORKER_ENVIRONMENT}}


def test_local_workers_run_single_threaded_blas(tmp_path, monkeypatch):
    """Local workers are spawned with one BLAS / OpenMP thread, as dask's nanny spawns its workers
    (a multithreaded LU differs by round-off: local and dask sweeps would disagree at 1e-12), even
    where the user's environment asks for more; the parent's environment is restored afterwards."""
    from tbem.sweep.executors import WORKER_ENVIRONMENT, run_local

    monkeypatch.setenv("OMP_NUM_THREADS", "4")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    tasks = [{"hash": "a", "case": {}, "axes": {}, "out": str(tmp_path), "token": "t"}]
    (_, record, reason), = list(run_local(tasks, 1, thread_environment))
    assert reason is None and record["environment"] == WORKER_ENVIRONMENT
    assert os.environ["OMP_NUM_THREADS"] == "4" and "OPENBLAS_NUM_THREADS" not in os.environ


def test_a_case_that_kills_its_worker_alone_is_recorded_failed_and_the_others_finish(tmp_path):
    from tbem.sweep.executors import run_local
    from tbem.sweep.records import LOCK_NAME

    (tmp_path / "cases").mkdir()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"token": "t"}))
    tasks = [{"hash": h, "case": {}, "axes": {"k": i}, "out": str(tmp_path), "token": "t"}
             for i, h in enumerate(["crash", "b", "c"])]
    results = {task["hash"]: (record, reason) for task, record, reason in run_local(tasks, 2, crash_or_record)}
    assert set(results) == {"crash", "b", "c"}
    assert results["b"][0]["status"] == "ok" and results["c"][0]["status"] == "ok"
    record, reason = results["crash"]
    assert reason is None and record["status"] == "failed" and "died 2 times" in record["error"]
    assert json.loads((tmp_path / "cases" / "crash.json").read_text())["status"] == "failed"


def test_a_sweep_with_dwell_steps_gives_each_active_point_its_own_steps(tmp_path):
    """[base.numerics] dwell_steps = 3 over St x A: the points whose dwell needs more than the base
    80 steps a period get them (256 at St 0.6, A 4 deg); the others keep the base steps and the
    hash they have without the directive, so an earlier sweep's records are reused."""
    head = ('title = "dwell"\n[base.pitch]\nlaw = "active"\na_max_deg = 7.0\n'
            "[base.numerics]\nchordwise = 6\nspanwise = 4\nsteps_per_period = 80\nperiods = 1\n")
    axes = "[axes]\nheave.strouhal = [0.3, 0.6]\n\"pitch.a_max_deg\" = [4.0, 20.0]\n"
    with_rule, without = tmp_path / "with.toml", tmp_path / "without.toml"
    with_rule.write_text(head + "dwell_steps = 3\n" + axes)
    without.write_text(head + axes)
    a, b = load_sweep(with_rule), load_sweep(without)
    steps = {tuple(p.values.values()): p.case.numerics.steps_per_period for p in a.points}
    assert steps == {(0.3, 4.0): 128, (0.3, 20.0): 80, (0.6, 4.0): 256, (0.6, 20.0): 80}
    for p, q in zip(a.points, b.points):
        assert (p.hash == q.hash) == (p.case.numerics.steps_per_period == 80)
