"""Command-line interface: ``tbem steady ...`` and ``tbem run [CASE.toml] --out DIR``.

``main(argv)`` returns the exit status: 0 on success, 2 for invalid input (argparse's own
convention, kept for values it cannot check such as a negative span), 1 for a failed run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from tbem._version import __version__
from tbem.validation import InputError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def _add_backend_options(p) -> None:
    p.add_argument("--backend", default="taichi", choices=["taichi", "numpy"], help="kernel backend")
    p.add_argument("--threads", type=int, default=None, help="CPU threads for taichi (default: all)")


def _init_backend(args) -> None:
    if args.backend == "taichi":
        from tbem.kernels import init

        init(threads=args.threads)


def _add_steady(sub) -> None:
    p = sub.add_parser(
        "steady",
        help="steady lift, induced drag and moment of a rectangular wing at incidence",
        description="Steady Morino solution of a closed rectangular wing with a flat wake (METHOD.md §4). "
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
    p.set_defaults(handler=_run_steady)


def _run_steady(args) -> int:
    from tbem.geometry.wing import rectangular_wing
    from tbem.steady import SteadySolver
    from tbem.validation import require_int, require_positive, require_real

    span_over_chord = require_positive("--span-over-chord", args.span_over_chord)
    alpha_deg = require_real("--alpha-deg", args.alpha_deg, minimum=-89.0, maximum=89.0, unit="deg")
    chord = require_positive("--chord", args.chord, unit="m")
    require_int("--chordwise", args.chordwise, minimum=4)
    if args.spanwise is not None:
        require_int("--spanwise", args.spanwise, minimum=4)
    wing = rectangular_wing(
        span_over_chord * chord, chord, args.section, num_chordwise=args.chordwise,
        num_spanwise=args.spanwise, spanwise_spacing=args.spanwise_spacing, pitch_axis=args.pitch_axis,
    )
    _init_backend(args)
    t0 = time.perf_counter()
    solver = SteadySolver(wing, speed=args.speed, density=args.density, backend=args.backend)
    result = solver.solve(np.radians(alpha_deg))
    seconds = time.perf_counter() - t0
    case = {
        "span_over_chord": span_over_chord, "alpha_deg": alpha_deg, "chord": chord, "section": wing.section.name,
        "chordwise": wing.num_chordwise, "spanwise": wing.num_spanwise, "spanwise_spacing": args.spanwise_spacing,
        "pitch_axis": args.pitch_axis, "speed": solver.speed, "density": solver.density, "backend": args.backend,
    }
    summary = {"tbem_version": __version__, "case": case, **result.coefficients(), "seconds": round(seconds, 3)}
    written = []
    if args.out is not None:
        from tbem.io.atomic import write_json
        from tbem.io.vtk import write_surface

        meta = {"tbem_version": __version__, "case": json.dumps(case)}
        written.append(write_surface(args.out / "body.vtp", result.surface.nodes,
                                     {"mu": result.mu, "sigma": result.sigma, "Cp": result.cp}, meta))
        written.append(write_json(args.out / "summary.json", summary))
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"tbem {__version__} steady: {wing.section.name}, s/c = {span_over_chord:g}, alpha = {alpha_deg:g} deg, "
              f"{result.mu.size} panels ({wing.num_chordwise} per side x {wing.num_spanwise} spanwise), {seconds:.2f} s")
        print(f"  CL     = {result.CL: .5f}   (pressure; Kutta-Joukowski {result.CL_kutta_joukowski: .5f})")
        print(f"  CDi    = {result.CDi: .6f}  (Trefftz plane; pressure-integrated {result.CD_pressure: .6f})")
        print(f"  CM     = {result.CM: .5f}   (nose-up, about the pitch axis at {args.pitch_axis:g} c)")
        for path in written:
            print(f"  wrote {path}")
    return EXIT_OK


def _add_run(sub) -> None:
    p = sub.add_parser(
        "run",
        help="unsteady free-wake run of a heaving and pitching wing",
        description="Time-stepping BEM of a flapping wing (METHOD.md §4-§6). Without CASE, runs the built-in "
        "default: s/c = 4, h0 = c, St = 0.3, harmonic pitch 30 deg leading heave by 90 deg.",
    )
    p.add_argument("case", nargs="?", type=Path, default=None, help="TOML case file (default: built-in case)")
    p.add_argument("--out", type=Path, default=Path("runs/default"), help="output folder (default runs/default)")
    p.add_argument("--vtk-every", type=int, default=None,
                   help="VTK snapshot every N steps (default: 20 a period; 0 for none)")
    _add_backend_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run_unsteady)


def _run_unsteady(args) -> int:
    from tbem.config import default_case, load_case
    from tbem.io.run_output import RunWriter
    from tbem.results import summary as make_summary
    from tbem.unsteady import Simulation, SimulationDiverged
    from tbem.validation import require_int

    case = default_case() if args.case is None else load_case(args.case)
    nsp = case.numerics.steps_per_period
    vtk_every = max(1, nsp // 20) if args.vtk_every is None else require_int("--vtk-every", args.vtk_every, minimum=0)
    _init_backend(args)
    sim = Simulation(case, backend=args.backend)
    writer = RunWriter(args.out, vtk_every=vtk_every, num_steps=sim.num_steps, case=case.to_dict())
    sim.observers.append(writer)
    print(f"tbem {__version__} run: {case.wing.section}, s/c = {case.wing.span / case.wing.chord:g}, "
          f"h0/c = {case.heave.amplitude / case.wing.chord:g}, St = {case.strouhal:.4g}, k = {case.reduced_frequency:.4g}, "
          f"{sim.panels_body.num_panels} panels, {sim.num_steps} steps ({case.numerics.periods} periods), "
          f"{case.numerics.wake} wake", flush=True)
    try:
        if args.quiet:
            sim.run()
        else:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            columns = (TextColumn("step {task.completed}/{task.total}"), BarColumn(), TimeElapsedColumn(),
                       TimeRemainingColumn())
            with Progress(*columns, transient=True) as bar:
                task = bar.add_task("steps", total=sim.num_steps)
                sim.run(progress=lambda done, total: bar.update(task, completed=done))
    except SimulationDiverged as exc:
        print(f"tbem: run diverged: {exc}", file=sys.stderr)
        print(f"tbem: no summary was written; the partial VTK snapshots in {args.out} are not a result",
              file=sys.stderr)
        return EXIT_FAILED
    summary = make_summary(sim)
    paths = writer.finish(sim, summary)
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
    print(f"  wrote {paths['summary']}, {paths['history']}")
    if "series" in paths:
        print(f"  ParaView: {paths['series']} (body and wake; also vtk/body.pvd, vtk/wake.pvd)")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (subcommands registered here)."""
    parser = argparse.ArgumentParser(prog="tbem", description="Unsteady BEM for flapping-wing propulsors.")
    parser.add_argument("--version", action="version", version=f"tbem {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_steady(sub)
    _add_run(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 on --help
        return int(exc.code or 0)
    try:
        return args.handler(args)
    except InputError as exc:
        print(f"tbem: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
