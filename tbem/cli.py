"""Command-line interface: ``tbem steady ...``, ``tbem run [CASE.toml] --out DIR``,
``tbem check [CASE.toml]``, ``tbem converge [CASE.toml]`` and ``tbem sweep SWEEP.toml --out DIR``.

``main(argv)`` returns the exit status and never ends in a traceback:

* 0 on success;
* 2 for invalid input: a bad option or case value (the message names it as typed, with its value
  and the allowed range), an unreadable case file, an output folder that cannot be used, or a
  problem too large for the memory (argparse's own convention for usage errors);
* 1 for a failed run (a diverged simulation, an output that could not be written, an internal
  error; ``TBEM_TRACEBACK=1`` shows the traceback of the last);
* 130 when interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from tbem._version import __version__
from tbem.kernels import BACKENDS
from tbem.kernels.backend import ARCHES
from tbem.validation import InputError, require_int, require_real, show

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Range of the dimensional scales of ``tbem steady`` (--chord [m], --speed [m/s], --density
#: [kg/m^3], and the most --span-over-chord): wide, and clear of floating-point over/underflow.
_SCALE = (1e-6, 1e6)


# ---- shared checks ---------------------------------------------------------------------------------
def _add_backend_options(p) -> None:
    p.add_argument("--backend", default=BACKENDS[0], choices=list(BACKENDS), help="kernel backend")
    p.add_argument("--threads", type=int, default=None, help="CPU threads for taichi (>= 1; default: all)")
    p.add_argument("--arch", default="cpu", choices=list(ARCHES),
                   help="taichi backend: the same kernels on the CPU (default, the tested one) or a GPU")


def _check_backend_options(args) -> None:
    if args.threads is not None:
        require_int("--threads", args.threads, minimum=1)


def _init_backend(args) -> None:
    if args.backend == "taichi":
        from tbem.kernels import init
        from tbem.kernels.backend import ArchUnavailable

        try:
            init(args.arch, threads=args.threads)
        except ArchUnavailable as exc:
            raise InputError(f"--arch = {args.arch!r} is not available here: {exc}") from None


def _check_out_dir(out: Path, owned, overwrite: bool) -> list[Path]:
    """Check, before any work, that ``--out`` can take the outputs; return the old outputs
    there that ``--overwrite`` will remove (none without it: old outputs are an error)."""
    from tbem.io.run_output import existing_outputs

    name = f"--out = {str(out)!r}"
    if out.exists() and not out.is_dir():
        raise InputError(f"{name} is invalid: it is an existing file, not a folder")
    if out.is_dir():
        if not os.access(out, os.W_OK | os.X_OK):
            raise InputError(f"{name} is invalid: the folder is not writable")
        # Something else under an output's name would fail only at the end of the run, with the run lost.
        names, patterns = owned
        blocked = [n for n in names if (out / n).exists() and not (out / n).is_file()]
        if patterns and (out / "vtk").exists() and not (out / "vtk").is_dir():
            blocked.append("vtk (a file; the run writes the folder vtk/)")
        if blocked:
            raise InputError(f"{name} is invalid: {', '.join(blocked)} in it would be an output of the run but "
                             "is not a plain file: remove it, or choose another --out")
        old = existing_outputs(out, owned)
        if old and not overwrite:
            shown = ", ".join(str(p.relative_to(out)) for p in old[:3]) + (f" and {len(old) - 3} more"
                                                                           if len(old) > 3 else "")
            raise InputError(f"{name} already holds the outputs of an earlier run ({shown}): give --overwrite to "
                             "remove them first, or choose another --out")
        return old
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{name} cannot be created: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{name} cannot be created: the folder {str(parent)!r} is not writable")
    return []


def _prepare_out_dir(out: Path, old: list[Path]) -> None:
    """Remove an earlier run's outputs (``--overwrite``) and create the folder."""
    from tbem.io.run_output import remove_outputs

    try:
        remove_outputs(old)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out = {str(out)!r} cannot be used: {exc.strerror or exc}") from None


def _load_case(path: Path | None):
    """The case of ``path`` (None: the built-in default); an empty file is noted on stderr."""
    from tbem.config import Case, default_case, read_case_file

    if path is None:
        return default_case()
    data = read_case_file(path)
    if not data:
        print(f"tbem: note: case file {str(path)} is empty: running the built-in default case", file=sys.stderr)
    return Case.from_dict(data)


# ---- tbem steady -----------------------------------------------------------------------------------
def _add_steady(sub) -> None:
    p = sub.add_parser(
        "steady",
        help="steady lift, induced drag and moment of a rectangular wing at incidence",
        description="Steady Morino solution of a closed rectangular wing with a flat wake (docs/method.md §4). "
        "Coefficients use the planform area s*c; the moment is nose-up about the pitch axis.",
    )
    p.add_argument("--span-over-chord", type=float, default=4.0, help="aspect ratio s/c (default 4)")
    p.add_argument("--alpha-deg", type=float, default=5.0, help="incidence, nose up [deg] (default 5)")
    p.add_argument("--chord", type=float, default=1.0, help="chord c [m] (default 1)")
    p.add_argument("--section", default="NACA0012", help="NACA 4-digit section (default NACA0012)")
    p.add_argument("--chordwise", type=int, default=40, help="panels per side N_c (default 40)")
    p.add_argument("--spanwise", type=int, default=None, help="spanwise panels N_s (default 5 s/c + 10)")
    p.add_argument("--spanwise-spacing", default="cosine", choices=["cosine", "uniform"])
    p.add_argument("--pitch-axis", type=float, default=0.25, help="pitch axis aft of the LE [chord] (default 0.25)")
    p.add_argument("--speed", type=float, default=1.0, help="onset speed U [m/s] (default 1)")
    p.add_argument("--density", type=float, default=1000.0, help="fluid density [kg/m^3] (default 1000)")
    _add_backend_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--out", type=Path, default=None, help="folder for body.vtp (mu, sigma, Cp) and summary.json")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the body.vtp and summary.json of an earlier run in --out")
    p.set_defaults(handler=_run_steady)


def _run_steady(args) -> int:
    from tbem.config import MESH_MAXIMUM
    from tbem.geometry.airfoils import Naca4
    from tbem.geometry.wing import default_num_spanwise
    from tbem.io.run_output import STEADY_OUTPUTS
    from tbem.resources import body_memory, largest_panel_count, require_memory

    # Every option is checked, under the name typed, before anything is built or allocated.
    _check_backend_options(args)
    try:
        profile = Naca4.from_code(args.section)
    except InputError as exc:
        text = str(exc)
        raise InputError("--" + text if text.startswith("section = ") else f"--section = {args.section!r}: {text}") \
            from None
    section = profile.name
    try:  # the rounded tips (radius t/2) need s >= t
        span_over_chord = require_real("--span-over-chord", args.span_over_chord, minimum=profile.thickness,
                                       maximum=_SCALE[1])
    except InputError as exc:
        raise InputError(f"{exc} (the rounded tips of {section} need s/c >= its thickness t/c = "
                         f"{profile.thickness:g})" if np.isfinite(args.span_over_chord) else str(exc)) from None
    alpha_deg = require_real("--alpha-deg", args.alpha_deg, minimum=-89.0, maximum=89.0, unit="deg")
    # Scales: the coefficients do not depend on them; outside this range the floats over- or underflow.
    chord = require_real("--chord", args.chord, minimum=_SCALE[0], maximum=_SCALE[1], unit="m")
    speed = require_real("--speed", args.speed, minimum=_SCALE[0], maximum=_SCALE[1], unit="m/s")
    density = require_real("--density", args.density, minimum=_SCALE[0], maximum=_SCALE[1], unit="kg/m^3")
    pitch_axis = require_real("--pitch-axis", args.pitch_axis, minimum=0.0, maximum=1.0, unit="chord")
    chordwise = require_int("--chordwise", args.chordwise, minimum=4, maximum=MESH_MAXIMUM)
    if args.spanwise is None:
        spanwise, spanwise_note = default_num_spanwise(span_over_chord), f" (the default for s/c = {span_over_chord:g})"
    else:
        spanwise, spanwise_note = require_int("--spanwise", args.spanwise, minimum=4, maximum=MESH_MAXIMUM), ""
    n = 2 * chordwise * spanwise
    most = largest_panel_count()
    if most // (2 * spanwise) >= 4:
        advice = f"(at --spanwise {spanwise}, --chordwise <= {most // (2 * spanwise)})"
    else:
        advice = f"(at the least --chordwise 4, --spanwise <= {most // 8})"
    require_memory(body_memory(n), f"--chordwise {chordwise} x --spanwise {spanwise}{spanwise_note}: a steady solve "
                   f"of {n} body panels (2 x chordwise x spanwise)",
                   f"a smaller --chordwise or --spanwise: 2 x chordwise x spanwise <= about {most} {advice}")
    old = [] if args.out is None else _check_out_dir(args.out, STEADY_OUTPUTS, args.overwrite)

    try:
        return _solve_steady(args, span_over_chord, alpha_deg, chord, section, chordwise, spanwise, pitch_axis,
                             speed, density, old)
    except KeyboardInterrupt:
        print("tbem: interrupted during the steady solve; no summary written", file=sys.stderr)
        return EXIT_INTERRUPTED


def _solve_steady(args, span_over_chord, alpha_deg, chord, section, chordwise, spanwise, pitch_axis, speed,
                  density, old) -> int:
    from tbem.geometry.wing import rectangular_wing
    from tbem.steady import SteadySolver

    wing = rectangular_wing(
        span_over_chord * chord, chord, section, num_chordwise=chordwise,
        num_spanwise=spanwise, spanwise_spacing=args.spanwise_spacing, pitch_axis=pitch_axis,
    )
    _init_backend(args)
    t0 = time.perf_counter()
    solver = SteadySolver(wing, speed=speed, density=density, backend=args.backend)
    result = solver.solve(np.radians(alpha_deg))
    seconds = time.perf_counter() - t0
    case = {
        "span_over_chord": span_over_chord, "alpha_deg": alpha_deg, "chord": chord, "section": wing.section.name,
        "chordwise": wing.num_chordwise, "spanwise": wing.num_spanwise, "spanwise_spacing": args.spanwise_spacing,
        "pitch_axis": pitch_axis, "speed": solver.speed, "density": solver.density, "backend": args.backend,
    }
    summary = {"tbem_version": __version__, "case": case, **result.coefficients(), "seconds": round(seconds, 3)}
    written = {}
    if args.out is not None:
        from tbem.io.atomic import write_json
        from tbem.io.vtk import write_surface

        _prepare_out_dir(args.out, old)
        meta = {"tbem_version": __version__, "case": json.dumps(case)}
        written["body"] = write_surface(args.out / "body.vtp", result.surface.nodes,
                                        {"mu": result.mu, "sigma": result.sigma, "Cp": result.cp}, meta)
        written["summary"] = write_json(args.out / "summary.json", summary)
    if args.json:
        print(json.dumps({**summary, "outputs": {k: str(v) for k, v in written.items()}}))
    else:
        print(f"tbem {__version__} steady: {wing.section.name}, s/c = {span_over_chord:g}, alpha = {alpha_deg:g} deg, "
              f"{result.mu.size} panels ({wing.num_chordwise} per side x {wing.num_spanwise} spanwise), {seconds:.2f} s")
        print(f"  CL     = {result.CL: .5f}   (pressure; Kutta-Joukowski {result.CL_kutta_joukowski: .5f})")
        print(f"  CDi    = {result.CDi: .6f}  (Trefftz plane; pressure-integrated {result.CD_pressure: .6f})")
        print(f"  CM     = {result.CM: .5f}   (nose-up, about the pitch axis at {pitch_axis:g} c)")
        for path in written.values():
            print(f"  wrote {path}")
    return EXIT_OK


# ---- tbem run --------------------------------------------------------------------------------------
def _add_run(sub) -> None:
    p = sub.add_parser(
        "run",
        help="unsteady free-wake run of a heaving and pitching wing",
        description="Time-stepping BEM of a flapping wing (docs/method.md §4-§6). Without CASE, runs the built-in "
        "default: s/c = 4, h0 = c, St = 0.3, harmonic pitch 30 deg leading heave by 90 deg.",
    )
    p.add_argument("case", nargs="?", type=Path, default=None, help="TOML case file (default: built-in case)")
    p.add_argument("--out", type=Path, default=Path("runs/default"), help="output folder (default runs/default)")
    p.add_argument("--overwrite", action="store_true",
                   help="remove the outputs of an earlier run in --out (summary.json, history.nc, vtk/*.vtp, "
                   "vtk/*.pvd) first; without it such a folder is refused")
    p.add_argument("--vtk-every", type=int, default=None,
                   help="VTK snapshot every N steps (default: 20 a period; 0 for none)")
    p.add_argument("--wake-every", type=int, default=0,
                   help="wake.nc snapshot every K steps (default 0: the last step and the step one period "
                   "before it, which the wake balances need)")
    p.add_argument("--checkpoint-every", type=int, default=0, metavar="P",
                   help="save the run's state every P periods (default 0: never); a run killed or interrupted "
                   "after one continues from it when the same command runs again, with the same results")
    _add_backend_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.add_argument("--json", action="store_true",
                   help="print the summary (and the output paths) as one JSON object on stdout, nothing else")
    p.set_defaults(handler=_run_unsteady)


def _require_run_memory(case) -> int:
    """The memory estimate of a run of ``case`` [bytes]; InputError naming the case's mesh and step
    keys, with what would fit, if it exceeds the memory available (before anything is allocated)."""
    from tbem.resources import available_memory, largest_panel_count, require_memory, simulation_memory
    from tbem.unsteady import case_schedule

    nm = case.numerics
    n, strips, steps = 2 * nm.chordwise * nm.spanwise, nm.spanwise, nm.steps_per_period * nm.periods
    avail = available_memory()
    if nm.dwell_refinement and simulation_memory(n, strips, steps) <= avail:
        steps = case_schedule(case).times.size  # the refined steps (built only once the base ones could fit)
    needed = simulation_memory(n, strips, steps)
    base, per_step = simulation_memory(n, strips, 0), simulation_memory(n, strips, 1) - simulation_memory(n, strips, 0)
    most_steps = int((0.8 * avail - base) // per_step)
    advice = f"2 x chordwise x spanwise <= about {largest_panel_count(avail)}"
    if most_steps >= 1:
        most_steps = int(float(f"{most_steps:.3g}"))  # 3 significant digits
        advice = (f"steps_per_period x periods <= about {most_steps} at this mesh (fewer with dwell_refinement), "
                  f"or fewer panels ({advice})")
    else:
        advice = f"fewer panels ({advice}, for the body matrices alone)"
    require_memory(needed, f"[numerics] chordwise = {nm.chordwise}, spanwise = {nm.spanwise}, steps_per_period = "
                   f"{nm.steps_per_period}, periods = {nm.periods}: a run of {n} body panels and {steps} steps",
                   advice, available=avail)
    return needed


class _PlainProgress:
    """Progress for logs (stdout not a terminal): one line to stderr every 10% of the steps."""

    def __init__(self, stream=None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self.tenths = 0

    def __call__(self, done: int, total: int) -> None:
        tenths = (10 * done) // max(total, 1)
        if tenths > self.tenths:
            self.tenths = tenths
            print(f"  step {done}/{total} ({100 * done // max(total, 1)}%), "
                  f"{time.perf_counter() - self.t0:.1f} s elapsed", file=self.stream, flush=True)


def _resume(out: Path, sim, writer_args: dict, *, overwrite: bool):
    """(stage, writer, resumed step or None): the most recent dead run's stage in ``out`` whose
    checkpoint is this run's, taken over and continued; else a fresh stage. Checkpoints of other
    runs stay where they are (removed with ``overwrite``), each named in a note on stderr, as is
    any reason a checkpoint of this run could not be taken."""
    import warnings

    from tbem.io.run_output import (NOT_THIS_RUN, STAGE_CHECKPOINT, RunWriter, checkpoint_stages, claim_stage,
                                    discard_stage, release_stage, resume_from_checkpoint, stage_folder)
    from tbem.unsteady import CheckpointMismatch

    for candidate in checkpoint_stages(out):
        try:
            data = (candidate / STAGE_CHECKPOINT).read_bytes()
        except OSError:  # taken or removed by another run meanwhile
            continue
        try:
            sim.check_checkpoint(data)
        except CheckpointMismatch as exc:
            if not overwrite:
                print(f"tbem: note: {candidate.name} in --out holds a killed run's checkpoint that is not this run's "
                      f"({exc}); kept (--overwrite removes it)", file=sys.stderr)
            continue
        stage = claim_stage(candidate)
        if stage is None:  # another run took it first
            continue
        writer = RunWriter(stage, **writer_args)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            verdict = resume_from_checkpoint(stage / STAGE_CHECKPOINT, sim, writer)
        for w in caught:
            print(f"tbem: note: {w.message}", file=sys.stderr)
        if verdict is None:
            return stage, writer, sim.n
        if verdict == NOT_THIS_RUN and not overwrite:  # e.g. the same case with other output options: kept
            release_stage(stage)
            print(f"tbem: note: {stage.name} keeps that checkpoint for the command that wrote it (--overwrite "
                  "removes it)", file=sys.stderr)
        else:
            discard_stage(stage)
    stage = stage_folder(out, keep_checkpoints=not overwrite)
    return stage, RunWriter(stage, **writer_args), None


def _run_unsteady(args) -> int:
    from tbem.io.run_output import RUN_OUTPUTS, STAGE_CHECKPOINT, checkpointing, discard_stage, publish, release_stage
    from tbem.results import summary as make_summary
    from tbem.results import wake_attributes
    from tbem.unsteady import Simulation, SimulationDiverged

    _check_backend_options(args)
    if args.vtk_every is not None:
        require_int("--vtk-every", args.vtk_every, minimum=0)
    require_int("--wake-every", args.wake_every, minimum=0)
    require_int("--checkpoint-every", args.checkpoint_every, minimum=0)
    case = _load_case(args.case)
    old = _check_out_dir(args.out, RUN_OUTPUTS, args.overwrite)
    _require_run_memory(case)  # Simulation checks again, in its own terms
    _init_backend(args)
    sim = Simulation(case, backend=args.backend)
    nsp = sim.steps_per_period  # samples a period (more than steps_per_period with dwell refinement)
    vtk_every = max(1, nsp // 20) if args.vtk_every is None else args.vtk_every
    _prepare_out_dir(args.out, [])
    # The run is written into a hidden stage inside --out and moved in when it ends: an interrupted
    # run leaves the old outputs (--overwrite) whole, and never a mix of old and new files. A dead
    # run's stage with a checkpoint of this case is continued instead (--checkpoint-every).
    stage, writer, resumed = _resume(args.out, sim, dict(
        vtk_every=vtk_every, num_steps=sim.num_steps, case=case.to_dict(), wake_every=args.wake_every,
        steps_per_period=nsp, wake_attrs=wake_attributes(sim)), overwrite=args.overwrite)
    sim.observers.append(writer)
    checkpoint = stage / STAGE_CHECKPOINT
    info = sys.stderr if args.json else sys.stdout
    print(f"tbem {__version__} run: {case.wing.section}, s/c = {case.wing.span / case.wing.chord:g}, "
          f"h0/c = {case.heave.amplitude / case.wing.chord:g}, St = {case.strouhal:.4g}, k = {case.reduced_frequency:.4g}, "
          f"{sim.panels_body.num_panels} panels, {sim.num_steps} steps ({case.numerics.periods} periods"
          + ("" if sim.schedule.uniform else f"; dt / {sim.schedule.refinement} near the active law's dwells") + "), "
          f"{case.numerics.wake} wake", file=info, flush=True)
    if resumed is not None:
        print(f"  continuing a killed run from its checkpoint at step {resumed} of {sim.num_steps}", file=info,
              flush=True)
    if args.checkpoint_every and args.checkpoint_every >= case.numerics.periods:
        print(f"tbem: note: --checkpoint-every {args.checkpoint_every} saves nothing in a run of "
              f"{case.numerics.periods} period(s): a checkpoint is written after every {args.checkpoint_every} periods, "
              "not at the end", file=sys.stderr)

    def saving(progress=None):
        return checkpointing(progress, sim, writer, checkpoint, args.checkpoint_every * nsp)

    try:
        if args.quiet:
            sim.run(progress=saving())
        elif args.json or not sys.stdout.isatty():
            sim.run(progress=saving(_PlainProgress()))
        else:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            columns = (TextColumn("step {task.completed}/{task.total}"), BarColumn(), TimeElapsedColumn(),
                       TimeRemainingColumn())
            with Progress(*columns, transient=True) as bar:
                task = bar.add_task("steps", total=sim.num_steps, completed=sim.n)
                sim.run(progress=saving(lambda done, total: bar.update(task, completed=done)))
    except KeyboardInterrupt:
        kept = "; the earlier run's outputs are untouched" if old else ""
        if checkpoint.is_file():  # the stage stays, for the same command to continue
            release_stage(stage)
            print(f"tbem: interrupted at step {sim.n} of {sim.num_steps}; no summary written{kept}; the same command "
                  f"continues from the checkpoint", file=sys.stderr)
        else:
            discard_stage(stage)
            print(f"tbem: interrupted at step {sim.n} of {sim.num_steps}; no summary written{kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SimulationDiverged as exc:
        publish(stage, args.out, old)  # the partial snapshots, for a look at what went wrong (not the checkpoint)
        print(f"tbem: run diverged: {exc}", file=sys.stderr)
        print(f"tbem: no summary was written; the partial VTK snapshots in {args.out} are not a result",
              file=sys.stderr)
        return EXIT_FAILED
    except BaseException:
        if checkpoint.is_file():  # an error of this process (a full disk, ...): the checkpoint stays for a retry
            release_stage(stage)
        else:
            discard_stage(stage)
        raise
    summary = make_summary(sim)
    try:
        paths = publish(stage, args.out, old, paths=writer.finish(sim, summary))
    except BaseException:
        if checkpoint.is_file():  # e.g. a full disk at the end: the checkpoint stays for a retry
            release_stage(stage)
        else:
            discard_stage(stage)
        raise
    if args.json:
        print(json.dumps({**summary, "outputs": {k: str(v) for k, v in paths.items()}}))
        return EXIT_OK
    per = summary["periodicity_error"]
    print(f"  C_T = {summary['C_T']:.4f} (swept area s*2h0)   C_P = {summary['C_P']:.4f}   eta = {summary['eta']:.4f}"
          f"   C_T,chord = {summary['C_T_chord']:.4f}")
    print(f"  eta is on the {summary['eta_definition']}; eta_hydro = {summary['eta_hydro']:.4f}, "
          f"eta_heave = {summary['eta_heave']:.4f}")
    pitch = summary["pitch"]
    print(f"  pitch law {pitch['law']}: theta amplitude {pitch['theta_amplitude_deg']:.2f} deg"
          + (f", K* = {pitch['K_star']:.4g}, I* = {pitch['I_star']:.4g}, omega_n/omega = {pitch['omega_n_over_omega']:.3g}, "
             f"in-water damping ratio {pitch['damping_ratio_in_water']:.3g}" if "K_star" in pitch else ""))
    print(f"  means over period {summary['periods_run']}; period-to-period change of thrust "
          + (f"{100 * per:.2f}%" if per is not None else "n/a (one period)")
          + f"; {summary['seconds_per_step_last_period']:.3f} s/step in the last period")
    for warning in summary["warnings"]:
        print(f"  warning: {warning}")
    print(f"  wrote {paths['summary']}, {paths['history']}" + (f", {paths['wake']}" if "wake" in paths else ""))
    if "series" in paths:
        print(f"  ParaView: {paths['series']} (body and wake; also vtk/body.pvd, vtk/wake.pvd)")
    return EXIT_OK


# ---- tbem check ------------------------------------------------------------------------------------
def _add_check(sub) -> None:
    p = sub.add_parser(
        "check",
        help="validate a case without running it: the resolved case and its derived numbers",
        description="Read and check CASE (default: the built-in case) as `tbem run` would, and print it with every "
        "default filled in, its frequency, Strouhal and reduced frequencies, time step, mesh and wake sizes and the "
        "memory estimate of the run. Exit 0 if `tbem run` would start, 2 (with the error) if not.",
    )
    p.add_argument("case", nargs="?", type=Path, default=None, help="TOML case file (default: built-in case)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of TOML-like lines")
    p.set_defaults(handler=_run_check)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, float):
        return repr(value) if np.isfinite(value) else ("nan" if np.isnan(value) else ("inf" if value > 0 else "-inf"))
    return show(value)


def _run_check(args) -> int:
    from tbem.resources import available_memory
    from tbem.unsteady import case_schedule

    case = _load_case(args.case)
    nm = case.numerics
    dt = 1.0 / (case.frequency * nm.steps_per_period)
    body_panels = 2 * nm.chordwise * nm.spanwise
    # The checks `tbem run` makes before it allocates: memory, the heave series, the pitch law.
    memory = _require_run_memory(case)  # first: an absurd step count fails before any schedule is built
    schedule = case_schedule(case)
    steps = schedule.times.size
    derived = {
        "frequency_Hz": case.frequency, "strouhal": case.strouhal, "reduced_frequency": case.reduced_frequency,
        "dt_s": dt, "dt_min_s": float(schedule.steps.min()), "steps": steps,
        "steps_a_period": schedule.per_period, "core_radius_m": case.core_radius,
        "fast_wake_opening_ratio": case.fast_wake_opening_ratio, "body_panels": body_panels,
        "wake_panels_end": steps * nm.spanwise, "memory_MiB": round(memory / 2**20, 1),
        "memory_available_MiB": round(available_memory() / 2**20, 1),
    }
    source = "built-in default case" if args.case is None else str(args.case)
    if args.json:
        print(json.dumps({"tbem_version": __version__, "source": source, "case": case.to_dict(), **derived}))
        return EXIT_OK
    print(f"# tbem {__version__} check: {source} is valid; resolved case (defaults filled in):")
    for section, values in case.to_dict().items():
        print(f"\n[{section}]")
        for key, value in values.items():
            print(f"{key} = {_toml_value(value)}")
        part = getattr(case, section)
        if section != "pitch" and dataclasses.is_dataclass(part):  # the pitch law's unset keys are other laws'
            unset = [f.name for f in dataclasses.fields(part) if getattr(part, f.name) is None]
            if unset:
                print(f"# optional, not set (their defaults are derived or off; README, case files): {', '.join(unset)}")
    print("\n# derived:")
    rows = [
        ("frequency f", f"{case.frequency:.6g} Hz"),
        ("Strouhal St = f 2 h0 / U", f"{case.strouhal:.6g}"),
        ("reduced frequency k = omega c / (2 U)", f"{case.reduced_frequency:.6g}"),
        ("time step dt", f"{dt:.6g} s ({nm.steps_per_period} steps per period)" + (
            "" if schedule.uniform else f"; dt / {schedule.refinement} near the active law's dwells, "
                                        f"{schedule.per_period} steps a period in all")),
        ("steps", f"{steps} ({nm.periods} periods)"),
        ("vortex core radius r_c", f"{case.core_radius:.6g} m"),
        ("wake far field", f"fast_wake = {nm.fast_wake}, treecode opening ratio theta = {case.fast_wake_opening_ratio:g}"),
        ("body panels", f"{body_panels} (2 x {nm.chordwise} chordwise x {nm.spanwise} spanwise)"),
        ("wake panels at the end", f"{steps * nm.spanwise} ({steps} steps x {nm.spanwise} spanwise)"),
        ("memory estimate", f"{memory / 2**20:.1f} MiB (of {available_memory() / 2**20:.0f} MiB available)"),
    ]
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"#   {label:<{width}} = {value}")
    return EXIT_OK


# ---- tbem converge ---------------------------------------------------------------------------------
CONVERGE_OUTPUTS = (("convergence.json",), ())  # (names, vtk/ patterns) as in tbem.io.run_output


def _add_converge(sub) -> None:
    p = sub.add_parser(
        "converge",
        help="error bars on C_T, C_P and eta: the case on ladders of three time steps and meshes",
        description="Run CASE (default: the built-in case) at three time steps and three meshes refined by 2 (by "
        "default the case is the finest level and the ladders coarsen it, so the extra cost is under the case's own; an "
        "active-law time ladder starts at the law's 80 steps a period instead, and refines from there), "
        "and print for C_T, C_P and eta the values, the observed order, the Richardson-extrapolated value and an "
        "error estimate (docs/method.md §12).",
    )
    p.add_argument("case", nargs="?", type=Path, default=None, help="TOML case file (default: built-in case)")
    p.add_argument("--knob", choices=["time", "mesh", "both"], default="both", help="which ladders (default both)")
    p.add_argument("--refine", action="store_true", help="refine the case twice instead of coarsening it")
    p.add_argument("--ensemble", type=int, default=1, metavar="K",
                   help="run K members a level, member k at U (1 + k 1e-12), and analyse their means against the "
                   "free wake's noise (default 1: no ensemble; docs/method.md §12.7)")
    p.add_argument("--out", type=Path, default=None, help="folder for convergence.json")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier convergence.json in --out")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    _add_backend_options(p)
    p.set_defaults(handler=_run_converge)


def _run_converge(args) -> int:
    from tbem.convergence import FIGURES, KNOBS, check_ensemble, converge, ladder_cases

    _check_backend_options(args)
    check_ensemble(args.ensemble)
    case = _load_case(args.case)
    knobs = KNOBS if args.knob == "both" else (args.knob,)
    for knob in knobs:  # every case of every ladder is checked before anything runs
        for c in ladder_cases(case, knob, args.refine):
            _require_run_memory(c)
    old = _check_out_dir(args.out, CONVERGE_OUTPUTS, args.overwrite) if args.out is not None else []
    _init_backend(args)

    def progress(knob, level, c, member=None):
        nm = c.numerics
        who = "" if member is None else f", member {member + 1}/{args.ensemble}"
        print(f"  {knob} ladder, level {level + 1}/3{who}: chordwise {nm.chordwise}, spanwise {nm.spanwise}, "
              f"{nm.steps_per_period} steps a period", file=sys.stderr, flush=True)

    def run(c):
        from tbem.results import summary
        from tbem.unsteady import Simulation

        sim = Simulation(c, backend=args.backend)
        sim.run()
        return summary(sim)

    result = converge(case, knobs=knobs, refine=args.refine, run=run, progress=progress, ensemble=args.ensemble)
    record = {"tbem_version": __version__, "case": case.to_dict(), **result}
    if args.out is not None:
        from tbem.io.atomic import write_json

        _prepare_out_dir(args.out, old)
        record["outputs"] = {"convergence": str(write_json(args.out / "convergence.json", record))}
    if args.json:
        print(json.dumps(record))
        return EXIT_OK
    shifted = not args.refine and any(result["ladders"][k]["levels"][-1] > 0 for k in knobs)
    print(f"tbem {__version__} converge: ladders of 3 by a factor {result['ratio']} ({result['direction']} the case"
          f"{', except where noted' if shifted else ''})")
    if args.ensemble > 1:
        print(f"  each level the mean of {args.ensemble} runs at U x (1 + k 1e-12), k = 0..{args.ensemble - 1}; "
              "noise: one run's spread at the finest level; a change within twice its standard error is not resolved")
    for knob in knobs:
        ladder = result["ladders"][knob]
        levels = ", ".join(f"{n['chordwise']}x{n['spanwise']}/{n['steps_per_period']}" for n in ladder["numerics"])
        print(f"  {knob} ladder (chordwise x spanwise / steps a period: {levels}):")
        if not args.refine and ladder["levels"][-1] > 0:
            print(f"    note: the pitch law is under-resolved below {ladder['numerics'][0]['steps_per_period']} steps a "
                  "period, so this ladder starts there and refines the case instead of coarsening it "
                  "(docs/method.md §12.4)")
        for f in FIGURES:
            e = ladder["figures"][f]
            values = " -> ".join("not finite" if v is None else f"{v:.5g}" for v in e["values"])
            if e["error"] is None:
                print(f"    {f:<4} {values}   no estimate: a level's value is not finite")
                continue
            unresolved = [i + 1 for i, ok in enumerate(e.get("resolved", (True, True))) if not ok]
            if e["order"] is None and e["extrapolated"] is not None:  # an infinite order, written as null
                tail = "no change along the ladder"
            elif e["order"] is None and unresolved:
                which = "both changes" if len(unresolved) == 2 else f"change {unresolved[0]}"
                tail = f"{which} within the noise: no order; error from the changes with the noise band added"
            elif e["order"] is None:
                tail = "not monotone: no order; error <= largest change"
            else:
                tail = f"order {e['order']:.2f}, extrapolated {e['extrapolated']:.5g}"
            relative = "" if e["relative_error"] is None else f" ({100 * e['relative_error']:.2f}%)"
            noise = "" if "spread" not in e or e["spread"][-1] is None else f"; noise {e['spread'][-1]:.2g}"
            print(f"    {f:<4} {values}   {tail}; error {e['error']:.2g}{relative}{noise}")
        for w in ladder["finest_warnings"]:
            if w.startswith("active pitch at"):  # the finest level itself is under-resolved in time
                print(f"    note: the finest level is under-resolved itself, so no ladder from it converges: {w}")
        for flag in ladder["under_resolved"]:
            n = ladder["numerics"][flag["level"]]
            print(f"    note: level {flag['level'] + 1} ({n['chordwise']}x{n['spanwise']}/{n['steps_per_period']}) is "
                  f"under-resolved where the finest level is not, so this ladder's estimate rests on it "
                  f"(--refine ladders upwards): {flag['warnings'][0]}")
    print("  error estimate of the finest run (sum over the ladders): " + ", ".join(
        f"{f} none" if result['figures'][f]['relative_error_estimate'] is None else
        f"{f} {100 * result['figures'][f]['relative_error_estimate']:.2f}%" for f in FIGURES))
    if args.out is not None:
        print(f"  wrote {record['outputs']['convergence']}")
    return EXIT_OK


# ---- tbem sweep ------------------------------------------------------------------------------------
def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="the cases of a sweep file (a base case and axes), resumable, locally or on dask; results.nc",
        description="Run every case of SWEEP (a TOML sweep file: a base case and axes over its keys) that has no "
        "record in --out yet, each in a worker process (spawned, one Taichi thread each) or on a dask.distributed "
        "cluster, and write OUT/results.nc (xarray, the axes as coordinates). Each finished case is one file, "
        "OUT/cases/<hash>.json, so an interrupted or killed sweep resumes where it stopped. Exit 0 when every case "
        "of the sweep is ok, 1 when some failed (they are recorded with their error).",
    )
    p.add_argument("sweep", type=Path, help="TOML sweep file")
    p.add_argument("--out", type=Path, required=True,
                   help="output folder: cases/<hash>.json, runs/<hash>/ and results.nc (created; reused to resume)")
    p.add_argument("--workers", type=int, default=None,
                   help=f"local worker processes (default: the cores, here {os.cpu_count()})")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the dask.distributed scheduler at ADDRESS (tcp://HOST:PORT); its workers need tbem "
                   "and must see --out at the same path")
    p.add_argument("--quick", action="store_true", help="apply the sweep file's [quick] table (coarse, few cases)")
    p.add_argument("--retry-failed", action="store_true", help="also run again the cases recorded as failed")
    p.add_argument("--replace-sweep", action="store_true",
                   help="run SWEEP in --out although --out holds another sweep (other title or cases, e.g. an edited "
                   "axis): results.nc is rebuilt for SWEEP; the records of both stay in cases/")
    p.set_defaults(handler=_run_sweep)


def _run_sweep(args) -> int:
    import contextlib

    from tbem.sweep import PlainProgress, RichProgress, load_sweep, run_sweep
    from tbem.sweep.executors import connect

    if args.workers is not None:
        require_int("--workers", args.workers, minimum=1)
        if args.scheduler is not None:
            raise InputError(f"--workers = {args.workers} is for local worker processes: with --scheduler, the "
                             "cluster's workers run the cases (dask worker ADDRESS --nthreads 1 --nworkers N)")
    sweep = load_sweep(args.sweep, quick=args.quick)
    _check_out_dir(args.out, ((), ()), True)  # a folder of an earlier run of the sweep is expected: it resumes
    client = connect(args.scheduler, name="--scheduler") if args.scheduler is not None else None
    print(f"tbem {__version__} sweep: {sweep.title} ({args.sweep}{', quick' if sweep.quick else ''}): "
          f"{sweep.layout}", flush=True)
    bar = RichProgress() if sys.stdout.isatty() else None
    try:
        with bar if bar is not None else contextlib.nullcontext():
            report = run_sweep(sweep, args.out, workers=args.workers, client=client, retry_failed=args.retry_failed,
                               replace_sweep=args.replace_sweep, progress=bar if bar is not None else PlainProgress())
    except KeyboardInterrupt:
        print(f"tbem: sweep interrupted; the finished cases are recorded in {args.out / 'cases'} and "
              f"{args.out / 'results.nc'} holds them; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if client is not None:
            client.close()
    status = report.status
    rows = [
        ("cases", f"{len(sweep.points)}: {status['ok']} ok, {status['failed']} failed, {status['missing']} missing"),
        ("this run", f"{report.ran} ran ({report.ok} ok, {report.failed} failed, {report.lost} lost), "
                     f"{report.skipped} skipped (already recorded)"
                     + (f"; {report.resuming} continued from a killed run's checkpoint" if report.resuming else "")),
        ("wall time", f"{report.wall_s:.1f} s ({report.executor})"),
        ("results", f"{args.out / 'results.nc'} (records in {args.out / 'cases'}, run folders in {args.out / 'runs'})"),
    ]
    if report.other_versions:
        made = ", ".join(f"{n} by tbem {v}" for v, n in sorted(report.other_versions.items()))
        rows.append(("versions", f"warning: of the skipped cases {made}, not by this tbem {__version__}: their numbers "
                                 "may differ (results.nc's tbem_version says which); delete their records "
                                 "(cases/<hash>.json) to run them again"))
    for label, items in (("failed", report.failures), ("lost", report.lost_cases)):
        for k, (case, error) in enumerate(items[:5]):
            rows.append((label if k == 0 else "", f"{case}: {error}"))
        if len(items) > 5:
            rows.append(("", f"... and {len(items) - 5} more (the error variable of results.nc)"))
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"  {label:<{width}}  {value}")
    chart = _sweep_chart(args.out / "results.nc")
    if chart:
        paths, lines = chart
        print(f"  chart      {paths[0]} (and .svg; redraw with tbem chart)")
        for line in lines:
            print(f"             {line}")
    if status["failed"]:
        print("  --retry-failed runs the failed cases again")
    if status["missing"]:
        print("  the same command again runs the missing cases")
    return EXIT_OK if report.complete else EXIT_FAILED


def _sweep_chart(results: Path):
    """The design chart beside a sweep's results.nc and its summary lines, when its axes are St and
    one more (else None)."""
    import xarray as xr

    from tbem.charts import chart_axes, chart_summary, design_chart
    from tbem.sweep.dataset import time_step_limited

    if not results.is_file():
        return None
    with xr.open_dataset(results, engine="h5netcdf") as ds:
        ds = ds.load()
    if not np.any(ds["status"].values == "ok"):
        return None
    try:
        chart_axes(ds)
        coarse = time_step_limited(ds)
        return design_chart(ds, results.with_suffix(".png"), coarse=coarse), chart_summary(ds, coarse=coarse)
    except ValueError:  # axes that make no chart (not St and one numeric axis): the results stand alone
        return None


# ---- tbem chart, tbem plot -------------------------------------------------------------------------
def _add_chart(sub) -> None:
    p = sub.add_parser("chart", help="redraw a sweep's design chart (C_T against x, St and eta lines) from results.nc",
                       description="The paper's chart form (Figs 3-8) from a sweep's results.nc: C_T on the swept "
                       "area against the sweep's other axis, thick lines of constant St, thin iso-eta lines "
                       "(contoured over the (St, x) plane), crosses where a case failed, rings where it is not "
                       "periodic. Writes FIG.png and FIG.svg.")
    p.add_argument("results", type=Path, help="results.nc of a tbem sweep (axes: heave.strouhal and one more)")
    p.add_argument("--out", type=Path, default=None, help="figure (default: beside RESULTS, .png and .svg)")
    p.add_argument("--title", default=None, help="chart title (default: the sweep's title)")
    p.add_argument("--eta", default="eta", choices=["eta", "eta_hydro", "eta_heave"],
                   help="the thin lines' efficiency: the summary's (default; on the power the pitch law declares), "
                   "on the hydrodynamic input power, or on the heave power alone")
    p.set_defaults(handler=_run_chart)


def _run_chart(args) -> int:
    import xarray as xr

    from tbem.charts import chart_summary, design_chart
    from tbem.sweep.dataset import time_step_limited

    if not args.results.is_file():
        raise InputError(f"RESULTS = {str(args.results)!r} is not a file: give the results.nc of a tbem sweep")
    try:
        with xr.open_dataset(args.results, engine="h5netcdf") as ds:
            ds = ds.load()
    except (OSError, ValueError) as exc:
        raise InputError(f"RESULTS = {str(args.results)!r} is not a readable NetCDF file: {exc}") from None
    if "C_T" not in ds or "eta" not in ds:
        raise InputError(f"RESULTS = {str(args.results)!r} has no C_T and eta: not the results.nc of a tbem sweep")
    ok = (ds["status"] == "ok").values if "status" in ds else np.ones(ds["C_T"].shape, dtype=bool)
    if not np.any(ok & np.isfinite(ds["C_T"].values)):
        raise InputError(f"RESULTS = {str(args.results)!r} has no case with a finite C_T (status ok): nothing to draw; "
                         "run or resume its sweep first")
    try:
        coarse = time_step_limited(ds)
        paths = design_chart(ds, args.out or args.results.with_suffix(".png"), title=args.title, eta=args.eta,
                             coarse=coarse)
    except ValueError as exc:
        raise InputError(f"RESULTS = {str(args.results)!r}: {exc}") from None
    print(f"wrote {paths[0]} and {paths[1]}")
    for line in chart_summary(ds, eta=args.eta, coarse=coarse):
        print(f"  {line}")
    return EXIT_OK


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help="the time histories of one run (h, theta, alpha, T, P_in and its parts, d)",
                       description="h, theta, alpha, thrust, input power (heave and pitch parts) and the "
                       "hydrodynamic centre d(t) (F_y ~ 0 spikes masked) of a run folder on shared time axes; the "
                       "period the summary averages is shaded.")
    p.add_argument("run", type=Path, help="run folder (tbem run --out)")
    p.add_argument("--out", type=Path, default=None, help="figure (default RUN/history.png; .svg by suffix)")
    p.set_defaults(handler=_run_plot)


def _run_plot(args) -> int:
    import xarray as xr

    from tbem.plots import plot_history

    history = args.run / "history.nc"
    if not history.is_file():
        raise InputError(f"RUN = {str(args.run)!r} has no history.nc: give a folder written by tbem run --out")
    try:
        with xr.open_dataset(history, engine="h5netcdf") as ds:
            ds = ds.load()
    except (OSError, ValueError) as exc:
        raise InputError(f"{history} is not a readable NetCDF file: {exc}") from None
    lacking = [v for v in ("t", "h", "theta", "T", "P_in") if v not in ds] + (
        ["the tbem_version attribute"] if "tbem_version" not in ds.attrs else [])
    if lacking:
        raise InputError(f"{history} is not a tbem history file: it lacks {', '.join(lacking)}")
    out = args.out or args.run / "history.png"
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    if out.suffix.lstrip(".") not in formats:
        raise InputError(f"--out = {str(out)!r}: the figure's suffix picks its format, one of "
                         f"{', '.join('.' + f for f in sorted(formats))}")
    if out.is_dir():
        raise InputError(f"--out = {str(out)!r} is a folder: give a file name")
    out = plot_history(ds, out)
    print(f"wrote {out}")
    return EXIT_OK


# ---- entry point -----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argument parser (subcommands registered here)."""
    parser = argparse.ArgumentParser(prog="tbem", description="Unsteady BEM for flapping-wing propulsors.")
    parser.add_argument("--version", action="version", version=f"tbem {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_steady(sub)
    _add_run(sub)
    _add_check(sub)
    _add_converge(sub)
    _add_sweep(sub)
    _add_chart(sub)
    _add_plot(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit status (0, 1, 2 or 130; see the module docstring)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 on --help
        return exc.code if isinstance(exc.code, int) else (EXIT_OK if exc.code is None else EXIT_USAGE)
    try:
        return args.handler(args)
    except InputError as exc:
        print(f"tbem: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("tbem: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # an output that could not be written (disk full, folder removed, ...)
        if os.environ.get("TBEM_TRACEBACK"):
            raise
        print(f"tbem: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # a bug: say what happened, in one line
        if os.environ.get("TBEM_TRACEBACK"):
            raise
        print(f"tbem: internal error: {type(exc).__name__}: {exc} (a bug; TBEM_TRACEBACK=1 shows where)",
              file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
