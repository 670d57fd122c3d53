"""The command line's front door: every bad input ends in one clear line and exit 2 (never a
traceback), interrupted and failed runs say so, and the outputs are honest (permissions, no
stale files from an earlier run, JSON on stdout only)."""

import argparse
import json
import math
import os
import stat

import numpy as np
import pytest

import tbem.geometry.wing
import tbem.resources
import tbem.steady
import tbem.unsteady
from tbem import __version__
from tbem.cli import build_parser, main
from tbem.config import load_case
from tbem.kernels import BACKENDS
from tbem.validation import InputError

TINY = "[numerics]\nchordwise = 5\nspanwise = 6\nsteps_per_period = 16\nperiods = 1\n"
STEADY = ["steady", "--chordwise", "5", "--spanwise", "6"]
GIB = 2**30


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture
def no_build(monkeypatch):
    """Fail the test if the CLI builds a wing (checks must come first)."""
    def refuse(*args, **kwargs):
        raise AssertionError("the wing was built before the options were checked")

    monkeypatch.setattr(tbem.geometry.wing, "rectangular_wing", refuse)


@pytest.fixture
def memory_8gib(monkeypatch):
    """8 GiB available, whatever the machine: the size checks are deterministic and nothing big is allocated."""
    monkeypatch.setattr(tbem.resources, "available_memory", lambda: 8 * GIB)


def _error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("tbem:")]
    assert len(lines) == 1, err
    return lines[0]


# 1 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["0", "-2"])
@pytest.mark.parametrize("command", [["run", "missing.toml"], ["steady"]])
def test_threads_below_one_is_refused_first(command, value, capsys, no_build):
    assert main([*command, "--threads", value]) == 2
    assert _error(capsys) == f"tbem: error: --threads = {value} is invalid: allowed range is [1, inf) (integer)"


# 2 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["run", "steady"])
def test_out_that_is_a_file_or_under_a_file(command, tmp_path, tiny, capsys, monkeypatch):
    monkeypatch.setattr(tbem.steady.SteadySolver, "solve", lambda *a: pytest.fail("solved before --out was checked"))
    monkeypatch.setattr(tbem.unsteady.Simulation, "run", lambda *a, **k: pytest.fail("ran before --out was checked"))
    a_file = tmp_path / "a_file"
    a_file.write_text("keep")
    args = ["run", str(tiny)] if command == "run" else STEADY
    assert main([*args, "--out", str(a_file)]) == 2
    assert _error(capsys) == f"tbem: error: --out = {str(a_file)!r} is invalid: it is an existing file, not a folder"
    below = a_file / "sub" / "dir"
    assert main([*args, "--out", str(below)]) == 2
    err = _error(capsys)
    assert f"--out = {str(below)!r} cannot be created" in err and str(a_file) in err and "is a file" in err
    assert a_file.read_text() == "keep"


def test_a_folder_under_an_outputs_name_is_refused_before_the_run(tmp_path, tiny, capsys, monkeypatch):
    """A folder named history.nc (or a file named vtk) would fail only when the finished run is
    written, with the run lost: it is refused before anything runs."""
    monkeypatch.setattr(tbem.unsteady.Simulation, "run", lambda *a, **k: pytest.fail("ran before --out was checked"))
    for name, make in (("history.nc", lambda p: p.mkdir()), ("vtk", lambda p: p.write_text(""))):
        out = tmp_path / name.replace(".", "_")
        out.mkdir()
        make(out / name)
        assert main(["run", str(tiny), "--out", str(out)]) == 2
        err = _error(capsys)
        assert err.startswith(f"tbem: error: --out = {str(out)!r} is invalid: {name}") and "not a plain file" in err


# 3 ------------------------------------------------------------------------------------------------
def test_case_path_that_is_a_folder_or_binary(tmp_path, capsys):
    assert main(["run", str(tmp_path)]) == 2
    assert _error(capsys) == f"tbem: error: case file {str(tmp_path)!r} is a folder, not a file"
    binary = tmp_path / "image.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe")
    assert main(["run", str(binary)]) == 2
    assert "is not UTF-8 text" in _error(capsys)
    nul = tmp_path / "nul.toml"
    nul.write_bytes(b"[wing]\x00\x00")
    assert main(["check", str(nul)]) == 2
    assert "NUL" in _error(capsys)


def test_load_case_turns_every_read_failure_into_input_error(tmp_path, monkeypatch):
    with pytest.raises(InputError, match="is a folder"):
        load_case(tmp_path)
    case = tmp_path / "case.toml"
    case.write_bytes(b"\xff\xfe[wing]")
    with pytest.raises(InputError, match="not UTF-8"):
        load_case(case)
    case.write_text(TINY)

    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(type(case), "read_bytes", denied)  # root reads anything: simulate it
    with pytest.raises(InputError, match="permission denied"):
        load_case(case)


def test_heave_series_that_is_a_folder(tmp_path, capsys):
    (tmp_path / "series.csv").mkdir()
    case = tmp_path / "case.toml"
    case.write_text('[heave]\nseries = "series.csv"\nperiod = 1.0\n')
    assert main(["check", str(case)]) == 2
    assert "heave series" in _error(capsys)


# 4 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text,name,value", [('[pitch]\nlaw = ["harmonic"]\n', "pitch.law", "['harmonic']"),
                                             ("[heave]\nseries = 5\nperiod = 1.0\n", "heave.series", "5")])
def test_values_of_the_wrong_type(text, name, value, tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(text)
    for argv in (["run", str(case), "--out", str(tmp_path / "o")], ["check", str(case)]):
        assert main(argv) == 2
        assert f"{name} = {value} is invalid: expected a string" in _error(capsys)
    assert not (tmp_path / "o").exists()


# 5 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args,panels", [(["--chordwise", "5000"], 2 * 5000 * 30),
                                         (["--spanwise", "100000"], 2 * 40 * 100000)])
def test_absurd_steady_mesh_is_refused_before_the_wing_is_built(args, panels, capsys, no_build, memory_8gib):
    assert main(["steady", *args]) == 2
    err = _error(capsys)
    assert f"{args[0]} {args[1]}" in err and f"{panels} body panels" in err and "GiB of memory" in err
    assert "8 GiB is available" in err and "2 x chordwise x spanwise <= about" in err


def test_absurd_step_count_fails_fast_with_the_estimate(tmp_path, capsys, memory_8gib, monkeypatch):
    case = tmp_path / "huge.toml"
    case.write_text(TINY.replace("steps_per_period = 16", "steps_per_period = 100000000"))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out)]) == 2
    err = _error(capsys)
    assert "steps_per_period = 100000000" in err and "100000000 steps needs about" in err
    assert "steps_per_period x periods <= about" in err
    assert not out.exists()
    assert main(["check", str(case)]) == 2
    assert "100000000 steps needs about" in _error(capsys)
    # The Simulation's own estimate (its constructor raises InputError) is caught the same way.
    monkeypatch.setattr("tbem.cli._require_run_memory", lambda case: 0)
    assert main(["run", str(case), "--out", str(out)]) == 2
    assert "100000000 steps needs about" in _error(capsys)
    assert not out.exists()


# 6 ------------------------------------------------------------------------------------------------
def _interrupt_at(monkeypatch, n):
    step = tbem.unsteady.Simulation.step

    def interrupted(self):
        if self.n == n:
            raise KeyboardInterrupt
        return step(self)

    monkeypatch.setattr(tbem.unsteady.Simulation, "step", interrupted)


def test_ctrl_c_during_run(tiny, tmp_path, capsys, monkeypatch):
    _interrupt_at(monkeypatch, 3)
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--out", str(out), "--quiet"]) == 130
    assert _error(capsys) == "tbem: interrupted at step 3 of 16; no summary written"
    assert not (out / "summary.json").exists()


def test_ctrl_c_during_an_overwriting_run_leaves_the_earlier_run_whole(tiny, tmp_path, capsys, monkeypatch):
    """--overwrite replaces the earlier run only when the new one has finished: the run is written
    into a hidden stage inside --out and moved in at the end, so Ctrl-C leaves the old files, all of
    them, and no stage behind; the pictures drawn from a run go with it."""
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--out", str(out), "--quiet", "--vtk-every", "4"]) == 0
    (out / "history.png").write_bytes(b"drawn from the earlier run")
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    _interrupt_at(monkeypatch, 3)
    assert main(["run", str(tiny), "--out", str(out), "--quiet", "--overwrite", "--vtk-every", "1"]) == 130
    assert _error(capsys).endswith("no summary written; the earlier run's outputs are untouched")
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    monkeypatch.undo()
    assert main(["run", str(tiny), "--out", str(out), "--quiet", "--overwrite", "--vtk-every", "0"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["history.nc", "summary.json", "vtk", "wake.nc"]


def test_a_killed_run_s_stage_is_removed_by_the_next_run_and_a_live_one_is_not(tiny, tmp_path):
    """A run killed with SIGKILL cannot remove its stage; the next run in the folder does. A run
    holds a lock on its stage's owner file while it lives, so an unlocked owner file means a dead
    run (whatever its PID now names); a locked one, and a stage without one (tbem 0.2.9), are kept."""
    from tbem.io.run_output import STAGE_OWNER, STAGE_PREFIX, discard_stage, stage_folder

    out = tmp_path / "out"
    out.mkdir()
    dead, ownerless = out / f"{STAGE_PREFIX}dead", out / f"{STAGE_PREFIX}ownerless"
    for stage in (dead, ownerless):
        (stage / "vtk").mkdir(parents=True)
        (stage / "history.nc").write_bytes(b"partial")
    (dead / STAGE_OWNER).write_text(json.dumps({"host": "here", "pid": os.getpid()}))  # a live PID, no lock
    live = stage_folder(out)  # this process holds its lock, as a running tbem run does
    assert json.loads((live / STAGE_OWNER).read_text())["pid"] == os.getpid()
    try:
        assert main(["run", str(tiny), "--out", str(out), "--quiet", "--vtk-every", "0"]) == 0
        assert not dead.exists()
        assert sorted(p.name for p in out.iterdir()) == sorted(
            ["history.nc", "summary.json", "wake.nc", live.name, ownerless.name])  # the owner file is not published
    finally:
        discard_stage(live)
    assert not live.exists()


def test_a_stage_left_by_a_real_sigkill_is_removed_by_the_next_run(tiny, tmp_path):
    """End to end: a `tbem run` process killed with SIGKILL while it writes leaves its stage; the
    kernel drops its lock with the process, and the next run removes the stage."""
    import signal
    import subprocess
    import sys
    import time

    from tbem.io.run_output import STAGE_PREFIX

    out = tmp_path / "out"
    long_case = tmp_path / "long.toml"
    long_case.write_text(TINY.replace("periods = 1", "periods = 100"))  # minutes: it is killed long before
    child = subprocess.Popen([sys.executable, "-m", "tbem", "run", str(long_case), "--out", str(out), "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob(STAGE_PREFIX + "*")) and time.monotonic() < deadline and child.poll() is None:
            time.sleep(0.1)
        time.sleep(0.5)
        assert child.poll() is None, "the run ended before it could be killed"
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait()
    left = list(out.glob(STAGE_PREFIX + "*"))
    assert len(left) == 1 and not (out / "summary.json").exists()
    assert main(["run", str(tiny), "--out", str(out), "--quiet", "--vtk-every", "0"]) == 0
    assert not left[0].exists() and [p.name for p in out.iterdir() if p.name.startswith(".")] == []


def test_ctrl_c_during_steady(capsys, monkeypatch):
    def interrupted(self, alpha):
        raise KeyboardInterrupt

    monkeypatch.setattr(tbem.steady.SteadySolver, "solve", interrupted)
    assert main(STEADY) == 130
    assert _error(capsys) == "tbem: interrupted during the steady solve; no summary written"


def test_unexpected_errors_are_one_line_not_a_traceback(capsys, monkeypatch):
    def broken(self, alpha):
        raise RuntimeError("boom")

    monkeypatch.setattr(tbem.steady.SteadySolver, "solve", broken)
    monkeypatch.delenv("TBEM_TRACEBACK", raising=False)
    assert main(STEADY) == 1
    assert _error(capsys).startswith("tbem: internal error: RuntimeError: boom")


# 7 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("option,value,message", [
    ("--speed", "0", "--speed = 0.0 is invalid: allowed range is [1e-06, 1e+06] [m/s]"),
    ("--speed", "1e300", "--speed = 1e+300 is invalid: allowed range is [1e-06, 1e+06] [m/s]"),
    ("--density", "-1", "--density = -1.0 is invalid: allowed range is [1e-06, 1e+06] [kg/m^3]"),
    ("--chord", "1e-300", "--chord = 1e-300 is invalid: allowed range is [1e-06, 1e+06] [m]"),
    ("--span-over-chord", "0.1", "--span-over-chord = 0.1 is invalid: allowed range is [0.12, 1e+06] [-] "
                                 "(the rounded tips of NACA0012 need s/c >= its thickness t/c = 0.12)"),
    ("--span-over-chord", "inf", "--span-over-chord = inf is invalid: it must be finite"),
    ("--pitch-axis", "1.5", "--pitch-axis = 1.5 is invalid: allowed range is [0, 1] [chord]"),
    ("--pitch-axis", "nan", "--pitch-axis = nan is invalid: it must be finite; allowed range is [0, 1] [chord]"),
    ("--section", "NACA23012", "--section = 'NACA23012' is not a NACA 4-digit code"),
    ("--section", "0000", "--section = '0000' has zero thickness"),
])
def test_steady_options_are_named_as_typed(option, value, message, capsys, no_build):
    assert main([*STEADY, option, value]) == 2
    assert _error(capsys).startswith(f"tbem: error: {message}")


# 8 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o027, 0o640)])
def test_outputs_honour_the_umask(umask, mode, tiny, tmp_path, capsys):
    old = os.umask(umask)
    try:
        assert main(["run", str(tiny), "--out", str(tmp_path / "run"), "--quiet", "--vtk-every", "8"]) == 0
        assert main([*STEADY, "--out", str(tmp_path / "steady")]) == 0
    finally:
        os.umask(old)
    for name in ["run/summary.json", "run/history.nc", "run/vtk/run.pvd", "run/vtk/body_000008.vtp",
                 "steady/body.vtp", "steady/summary.json"]:
        path = tmp_path / name
        assert stat.S_IMODE(path.stat().st_mode) == mode, path


# 9 ------------------------------------------------------------------------------------------------
def test_run_refuses_an_old_run_folder_unless_overwrite(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--out", str(out), "--quiet", "--vtk-every", "4"]) == 0
    assert (out / "vtk" / "run.pvd").exists() and (out / "vtk" / "body_000004.vtp").exists()
    before = json.loads((out / "summary.json").read_text())
    (out / "notes.txt").write_text("mine")
    (out / "vtk" / "camera.pvsm").write_text("mine")
    capsys.readouterr()
    assert main(["run", str(tiny), "--out", str(out), "--quiet"]) == 2
    err = _error(capsys)
    assert f"--out = {str(out)!r} already holds the outputs of an earlier run" in err and "--overwrite" in err
    assert json.loads((out / "summary.json").read_text()) == before  # untouched
    # With --overwrite and no snapshots this time, no stale series or snapshot survives beside the summary.
    assert main(["run", str(tiny), "--out", str(out), "--quiet", "--overwrite", "--vtk-every", "0"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["history.nc", "notes.txt", "summary.json", "vtk", "wake.nc"]
    assert sorted(p.name for p in (out / "vtk").iterdir()) == ["camera.pvsm"]
    assert (out / "notes.txt").read_text() == "mine"
    fresh = tmp_path / "fresh"
    assert main(["run", str(tiny), "--out", str(fresh), "--quiet", "--vtk-every", "0"]) == 0
    assert sorted(p.name for p in fresh.iterdir()) == ["history.nc", "summary.json", "wake.nc"]  # no empty vtk/
    # History files and summaries alone also count as an earlier run's.
    (out / "vtk" / "camera.pvsm").unlink()
    (out / "summary.json").unlink()
    assert main(["run", str(tiny), "--out", str(out), "--quiet"]) == 2
    assert "history.nc" in _error(capsys)


def test_steady_refuses_an_old_output_folder_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "steady"
    assert main([*STEADY, "--out", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    assert main([*STEADY, "--out", str(out)]) == 2
    assert "body.vtp, summary.json" in _error(capsys)
    assert main([*STEADY, "--out", str(out), "--overwrite", "--alpha-deg", "3"]) == 0
    assert json.loads((out / "summary.json").read_text())["case"]["alpha_deg"] == 3.0
    assert sorted(p.name for p in out.iterdir()) == ["body.vtp", "notes.txt", "summary.json"]


# 10 -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", ["", "# nothing but a comment\n\n"])
def test_empty_case_file_is_noted(text, tmp_path, capsys):
    case = tmp_path / "empty.toml"
    case.write_text(text)
    note = f"tbem: note: case file {case} is empty: running the built-in default case"
    assert main(["check", str(case)]) == 0
    captured = capsys.readouterr()
    assert note in captured.err and "chordwise = 192" in captured.out


def test_check_prints_a_case_file_of_the_resolved_case(tmp_path, capsys):
    """``tbem check`` prints the resolved case as a case file: it loads back to the same case, and
    the optional keys left unset are named (a comment), not dropped silently."""
    from tbem.config import load_case

    case = tmp_path / "c.toml"
    case.write_text("[heave]\nstrouhal = 0.4\n[numerics]\nchordwise = 12\nspanwise = 6\nfree_wake_length = 7.0\n")
    assert main(["check", str(case)]) == 0
    printed = capsys.readouterr().out
    again = tmp_path / "again.toml"
    again.write_text(printed)
    assert load_case(again).to_dict() == load_case(case).to_dict()
    unset = [line for line in printed.splitlines() if line.startswith("# optional, not set")]
    assert "series" in unset[0]  # [heave]
    assert "core_radius" in unset[-1] and "dwell_steps" in unset[-1] and "free_wake_length" not in unset[-1]


def test_empty_case_file_runs_the_default_case(tmp_path, capsys, monkeypatch):
    """``tbem run`` on an empty file builds the default case (its setup alone is about 18 s on 2
    cores, so one of the two empty forms above is run, not both)."""
    case = tmp_path / "empty.toml"
    case.write_text("")
    note = f"tbem: note: case file {case} is empty: running the built-in default case"
    _interrupt_at(monkeypatch, 0)  # the default case, stopped before its first step
    assert main(["run", str(case), "--out", str(tmp_path / "o"), "--quiet"]) == 130
    captured = capsys.readouterr()
    assert note in captured.err and "12288 panels, 240 steps" in captured.out


# 11 -----------------------------------------------------------------------------------------------
def test_plain_progress_when_stdout_is_not_a_terminal(tiny, tmp_path, capsys):
    assert main(["run", str(tiny), "--out", str(tmp_path / "a"), "--vtk-every", "0"]) == 0
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.startswith("  step ")]
    assert len(lines) == 10 and lines[-1].startswith("  step 16/16 (100%), ") and lines[-1].endswith(" s elapsed")
    assert lines[0].startswith("  step 2/16 (12%), ")
    assert "  step " not in captured.out
    assert main(["run", str(tiny), "--out", str(tmp_path / "b"), "--vtk-every", "0", "--quiet"]) == 0
    assert "  step " not in capsys.readouterr().err


# 12 -----------------------------------------------------------------------------------------------
def test_run_json_is_the_only_thing_on_stdout(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(tiny), "--out", str(out), "--json", "--vtk-every", "8"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert captured.out.count("\n") == 1
    for key in ("C_T", "eta", "tbem_version", "case", "outputs"):
        assert key in data
    assert data["tbem_version"] == __version__ and data["case"]["numerics"]["chordwise"] == 5
    assert data["outputs"]["summary"] == str(out / "summary.json")
    assert data["outputs"]["history"] == str(out / "history.nc")
    assert json.loads((out / "summary.json").read_text())["C_T"] == data["C_T"]
    steady = ["steady", "--chordwise", "5", "--spanwise", "6", "--json", "--out", str(tmp_path / "s")]
    assert main(steady) == 0
    assert json.loads(capsys.readouterr().out)["outputs"]["body"] == str(tmp_path / "s" / "body.vtp")


# 13 -----------------------------------------------------------------------------------------------
def test_check_prints_the_resolved_case_and_derived_numbers(tiny, capsys):
    assert main(["check", str(tiny)]) == 0
    text = capsys.readouterr().out
    for line in ("[wing]", "span = 4.0", 'section = "NACA0012"', "[pitch]", 'law = "harmonic"', "amplitude_deg = 30.0",
                 "[numerics]", "chordwise = 5", "steps_per_period = 16", 'wake = "free"'):
        assert line in text.splitlines(), line
    for words in ("frequency f", "0.15 Hz", "Strouhal", "reduced frequency k", "0.471239", "time step dt",
                  "0.416667 s", "body panels", "= 60 ", "wake panels at the end", "= 96 ", "MiB"):
        assert words in text, words


def test_check_json_and_default(tiny, capsys):
    assert main(["check", str(tiny), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["case"]["numerics"]["chordwise"] == 5 and data["case"]["heave"]["strouhal"] == 0.3
    assert data["body_panels"] == 60 and data["steps"] == 16 and data["wake_panels_end"] == 96
    assert data["frequency_Hz"] == pytest.approx(0.15) and data["dt_s"] == pytest.approx(1 / (0.15 * 16))
    assert data["reduced_frequency"] == pytest.approx(0.15 * math.pi) and data["strouhal"] == pytest.approx(0.3)
    expected = tbem.resources.simulation_memory(60, 6, 16) / 2**20
    assert data["memory_MiB"] == pytest.approx(expected, abs=0.06)
    assert main(["check", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["source"] == "built-in default case" and data["body_panels"] == 12288 and data["steps"] == 240


def test_check_bad_case_exits_2(tmp_path, capsys):
    case = tmp_path / "bad.toml"
    case.write_text("[heave]\nstrouhal = -0.3\n")
    assert main(["check", str(case), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "heave.strouhal = -0.3 is invalid" in captured.err


# 14 -----------------------------------------------------------------------------------------------
def test_backend_choices_come_from_the_registry(capsys):
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("steady", "run"):
        action = next(a for a in sub.choices[command]._actions if a.dest == "backend")
        assert list(action.choices) == list(BACKENDS) and action.default == BACKENDS[0]
    assert main(["steady", "--backend", "fortran"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'fortran'" in err and all(repr(name) in err for name in BACKENDS)


def test_arch_choices_and_an_unavailable_gpu(tiny, tmp_path, capsys):
    """--arch takes the Taichi backends; asking for a GPU where Taichi runs on the CPU is a named
    error (exit 2, nothing written), never a silent CPU run."""
    from tbem.kernels.backend import ARCHES, current_arch

    assert main(["run", str(tiny), "--arch", "tpu"]) == 2
    assert "invalid choice: 'tpu'" in capsys.readouterr().err
    if current_arch() not in ("x64", "arm64"):
        pytest.skip("the session runs on a GPU backend")
    out = tmp_path / "gpu"
    assert main(["run", str(tiny), "--arch", "cuda", "--out", str(out)]) == 2
    assert "--arch = 'cuda' is not available here" in _error(capsys)
    assert not out.exists() and "cuda" in ARCHES


# existing behaviour -------------------------------------------------------------------------------
def test_diverged_run_exits_1_with_the_message(tiny, tmp_path, capsys, monkeypatch):
    step = tbem.unsteady.Simulation.step

    def diverging(self):
        if self.n == 2:
            raise tbem.unsteady.SimulationDiverged("step 2 (t = 0.8 s): wake nodes are not finite after convection")
        return step(self)

    monkeypatch.setattr(tbem.unsteady.Simulation, "step", diverging)
    assert main(["run", str(tiny), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "tbem: run diverged: step 2 (t = 0.8 s)" in err and "no summary was written" in err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_taichi_front_end_reads_each_function_source_once(kernels, monkeypatch):
    """tbem's init makes Taichi read a ti.func's source once a process, not at each of its call
    sites (about a third of the kernel loading of a run), and the kernel computes the same."""
    import taichi as ti
    from taichi.lang import kernel_impl

    from tbem.kernels.backend import _cached_function_sources

    assert _cached_function_sources()
    reads = []
    original = kernel_impl.getsourcelines
    monkeypatch.setattr(kernel_impl, "getsourcelines", lambda f: reads.append(f.__name__) or original(f))

    @ti.func
    def cube(v):
        return v * v * v

    @ti.kernel
    def three_sites(x: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            x[i] = cube(x[i]) + cube(2.0) - cube(1.0)

    x = np.array([0.5, -2.0])
    three_sites(x)
    assert x.tolist() == [0.125 + 7.0, -8.0 + 7.0]
    assert reads.count("cube") == 1 and reads.count("three_sites") == 1


def test_taichi_front_end_keeps_a_short_source_position(kernels):
    """tbem's init replaces the source excerpt Taichi formats for every kernel statement (2 s a
    process) with its file and line: a compile error still names where it is."""
    import taichi as ti

    from tbem.kernels.backend import _short_source_positions

    assert _short_source_positions()

    @ti.kernel
    def broken(x: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            x[i] = undefined_name  # noqa: F821

    with pytest.raises(Exception, match=r"test_front_door\.py.*line \d+"):
        broken(np.zeros(3))


# ---- checkpoints (tbem run --checkpoint-every) --------------------------------------------------------
def _checkpointed(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(TINY.replace("periods = 1", "periods = 3"))
    return path


def test_ctrl_c_with_a_checkpoint_keeps_the_stage_and_the_same_command_continues(tmp_path, capsys, monkeypatch):
    """Interrupted at step 37 of 48 (--checkpoint-every 1 of 16-step periods saved steps 16 and 32),
    the stage stays; the same command continues from step 32 and gives the uninterrupted run's
    figures and VTK series, and neither the checkpoint nor a stage is left in --out. Without
    --checkpoint-every nothing is kept, as before."""
    case = _checkpointed(tmp_path)
    assert main(["run", str(case), "--out", str(tmp_path / "straight"), "--quiet", "--vtk-every", "8"]) == 0
    capsys.readouterr()
    out = tmp_path / "out"
    args = ["run", str(case), "--out", str(out), "--checkpoint-every", "1", "--vtk-every", "8"]
    _interrupt_at(monkeypatch, 37)
    assert main(args + ["--quiet"]) == 130
    assert _error(capsys).endswith("no summary written; the same command continues from the checkpoint")
    stages = [p for p in out.iterdir() if p.name.startswith(".tbem-run-")]
    assert len(stages) == 1 and (stages[0] / ".checkpoint.pkl").is_file()
    monkeypatch.undo()
    assert main(args + ["--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert "continuing a killed run from its checkpoint at step 32 of 48" in captured.err
    straight = json.loads((tmp_path / "straight" / "summary.json").read_text())
    assert summary["resumed_from_step"] == 32 and straight["resumed_from_step"] is None
    for key in ("C_T", "C_P", "eta", "thrust_mean", "period_mean_thrust", "pitch"):
        assert summary[key] == straight[key], key
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    assert sorted(p.name for p in (out / "vtk").iterdir()) == sorted(p.name for p in (tmp_path / "straight" / "vtk").iterdir())
    _interrupt_at(monkeypatch, 37)
    assert main(["run", str(case), "--out", str(tmp_path / "plain"), "--quiet"]) == 130
    assert [p.name for p in (tmp_path / "plain").iterdir() if p.name.startswith(".")] == []


def test_a_run_killed_with_sigkill_continues_from_its_checkpoint(tmp_path, capsys):
    """End to end: a `tbem run --checkpoint-every 1` process killed with SIGKILL once its first
    checkpoint is on disk; the next run of the same case, in this process, continues from that
    checkpoint and gives the figures of an uninterrupted run to the bit, with no stage left."""
    import pickle
    import signal
    import subprocess
    import sys
    import time

    from tbem.io.run_output import STAGE_CHECKPOINT, STAGE_PREFIX

    out = tmp_path / "out"
    case = tmp_path / "long.toml"
    case.write_text(TINY.replace("periods = 1", "periods = 8"))
    args = ["run", str(case), "--out", str(out), "--quiet", "--vtk-every", "0", "--checkpoint-every", "1"]
    child = subprocess.Popen([sys.executable, "-m", "tbem"] + args, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while (not list(out.glob(STAGE_PREFIX + "*/" + STAGE_CHECKPOINT)) and time.monotonic() < deadline
               and child.poll() is None):
            time.sleep(0.01)
        assert child.poll() is None, "the run ended before it could be killed"
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait()
    (stage,) = out.glob(STAGE_PREFIX + "*")
    import io

    stream = io.BytesIO((stage / STAGE_CHECKPOINT).read_bytes())
    pickle.load(stream)
    at = pickle.load(stream)["attributes"]["n"]
    assert at > 0 and at % 16 == 0
    assert main(args[:-1] + ["0", "--json"]) == 0  # continues; writes no checkpoints of its own
    resumed = json.loads(capsys.readouterr().out)
    assert main(["run", str(case), "--out", str(tmp_path / "straight"), "--vtk-every", "0", "--json"]) == 0
    straight = json.loads(capsys.readouterr().out)
    assert resumed["resumed_from_step"] == at and straight["resumed_from_step"] is None
    for key in ("C_T", "C_P", "eta", "period_mean_thrust", "pitch", "wake_evaluations"):
        assert resumed[key] == straight[key], key
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("other, note", [
    ("tiny", "holds a killed run's checkpoint that is not this run's"),  # another case
    ("vtk", "other output settings"),  # the same case with other --vtk-every: a mixed series otherwise
])
def test_another_run_in_the_folder_keeps_the_checkpoint(tiny, tmp_path, capsys, monkeypatch, other, note):
    """A run of another case in the folder, or of the same case with other output options, starts
    over and leaves a killed run's checkpoint where it is (with a note); the killed run's own
    command then continues from it, and --overwrite removes a checkpoint that is not the run's."""
    out = tmp_path / "out"
    case = _checkpointed(tmp_path)
    _interrupt_at(monkeypatch, 20)
    assert main(["run", str(case), "--out", str(out), "--quiet", "--checkpoint-every", "1"]) == 130
    monkeypatch.undo()
    capsys.readouterr()
    args = [str(tiny), "--vtk-every", "0"] if other == "tiny" else [str(case), "--vtk-every", "3"]
    assert main(["run"] + args + ["--out", str(out), "--quiet", "--json"]) == 0
    captured = capsys.readouterr()
    assert note in captured.err and "(--overwrite removes it)" in captured.err
    assert json.loads(captured.out)["resumed_from_step"] is None
    assert len([p for p in out.iterdir() if p.name.startswith(".tbem-run-")]) == 1
    assert main(["run", str(case), "--out", str(out), "--quiet", "--overwrite", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["resumed_from_step"] == 16
    _interrupt_at(monkeypatch, 20)
    assert main(["run", str(case), "--out", str(out), "--quiet", "--overwrite", "--checkpoint-every", "1"]) == 130
    monkeypatch.undo()
    assert main(["run"] + args + ["--out", str(out), "--quiet", "--overwrite"]) == 0
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


def test_a_claimed_stage_is_never_removed_by_a_run_that_saw_it_dead(tiny, tmp_path, capsys, monkeypatch):
    """The race of two runs in one folder: one lists a killed run's stage as dead, the other takes it
    over (renamed under the owner file's lock); the first one's removal then finds nothing to
    remove, and a second claim fails."""
    from tbem.io.run_output import _remove_dead, checkpoint_stages, claim_stage, discard_stage, stale_stages

    out = tmp_path / "out"
    _interrupt_at(monkeypatch, 20)
    assert main(["run", str(_checkpointed(tmp_path)), "--out", str(out), "--quiet", "--checkpoint-every", "1"]) == 130
    (dead,) = stale_stages(out)
    assert checkpoint_stages(out) == [dead]
    taken = claim_stage(dead)
    assert taken is not None and taken != dead and not dead.exists()
    _remove_dead(dead)  # what the other run does with its stale list
    assert claim_stage(dead) is None and claim_stage(taken) is None  # live: its lock is held
    assert (taken / ".checkpoint.pkl").is_file() and stale_stages(out) == []
    discard_stage(taken)


def test_a_stage_cut_short_before_it_was_named_is_removed(tmp_path):
    """A run killed while it created its stage leaves a `.tbem-new-*` folder: the next run removes it
    once its owner file is there and unlocked; one still being made (no owner file yet) stays."""
    from tbem.io.run_output import NEW_PREFIX, STAGE_OWNER, discard_stage, stage_folder

    out = tmp_path / "out"
    dead, making = out / (NEW_PREFIX + "dead"), out / (NEW_PREFIX + "making")
    dead.mkdir(parents=True)
    (dead / STAGE_OWNER).write_text("{}")
    making.mkdir()
    (making / ".owner.tmp").write_text("")
    stage = stage_folder(out)
    assert not dead.exists() and making.exists() and (stage / STAGE_OWNER).is_file()
    discard_stage(stage)
    assert sorted(p.name for p in out.iterdir()) == [making.name]
