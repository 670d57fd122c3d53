"""``tbem-wake``: the wake of a run folder in numbers and pictures (docs/method.md §10).

Subcommands::

    tbem-wake rings RUN_DIR [--step N] [--json]        the vortex rings of a saved step
    tbem-wake balance RUN_DIR [--json]                 impulse and energy closures, last period
    tbem-wake picture RUN_DIR [--out wake.png] [--view V] [--step N] [--window W H] [--animate]
    tbem-wake compare RUN_A RUN_B [--out compare.png] [--json]
    tbem-wake correlate SWEEP_DIR_OR_RUN_DIRS... [--out DIR] [--within KEY[,KEY]] [--json]

A folder that is not a complete run folder, or a bad option, is a named error with exit status 2;
every file is written atomically.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from diagnostics.rundir import RunFolderError, open_run

EXIT_OK, EXIT_USAGE = 0, 2


def _fmt(v, spec=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, spec)


def _jsonable(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def _print_json(data) -> None:
    print(json.dumps(_jsonable(data), indent=2))


# ---- rings ----------------------------------------------------------------------------------------

def _rings(args) -> int:
    from diagnostics.metrics import run_metrics
    from diagnostics.rings import find_rings

    run = open_run(args.run)
    snap = run.snapshot(args.step)
    U, c = run.speed, run.chord
    analysis = find_rings(snap, run.density, run.period)
    if args.json:
        _print_json({"run": str(run.path), "case": run.label, "step": snap.step, "t": snap.t,
                     "rings": [r.to_dict() for r in analysis.rings], "incomplete_regions": analysis.incomplete,
                     "fragments": analysis.fragments, "tip_circulation": analysis.tip_circulation,
                     "tip_vortex_spacing": analysis.tip_vortex_spacing,
                     "wavelength": analysis.wavelength, "spacings": analysis.spacings,
                     "last_period": run_metrics(run) if args.step in (None, -1) else None,
                     "tbem_version": run.summary.get("tbem_version")})
        return EXIT_OK
    print(f"{run.label}: rings of step {snap.step} (t = {snap.t:.4g} s), {snap.num_rows} wake rows")
    head = (f"{'#':>3} {'sign':>4} {'rows':>9} {'Gamma/Uc':>9} {'R/c':>6} {'I_x [N s]':>10} {'I_y [N s]':>10} "
            f"{'jet':>6} {'tilt':>6} {'kappa':>6} {'x/c':>7} {'L/D':>5}")
    print(head)
    for i, r in enumerate(analysis.rings):
        print(f"{i:>3} {r.sign:>+4d} {f'{r.rows[0]}-{r.rows[1]}':>9} {r.circulation / (U * c):>9.4f} "
              f"{r.radius / c:>6.3f} {r.impulse[0]:>10.4g} {r.impulse[1]:>10.4g} {r.jet_angle_deg:>6.1f} "
              f"{r.tilt_deg:>6.1f} {r.coherence:>6.3f} {r.centroid[0] / c:>7.2f} {r.formation_number:>5.2f}")
    lam = analysis.wavelength
    f = 1.0 / run.period
    print(f"  {len(analysis.rings)} rings, {analysis.incomplete} incomplete regions (at the trailing edge or the "
          f"starting vortex), {analysis.fragments} fragments")
    print(f"  wavelength lambda/c = {_fmt(lam / c if lam else None)}, lambda f/U = {_fmt(lam * f / U if lam else None)}; "
          f"tip-vortex circulation Gamma_tip/(Uc) = {analysis.tip_circulation / (U * c):.4f}")
    print(f"  tip-vortex spacing b'/s = {analysis.tip_vortex_spacing / run.span:.4f} (centroids of the half spans' "
          "trailing vorticity; pi/4 = 0.785 for an elliptic load on a flat sheet)")
    print("  angles in deg; jet: of the impulse from +x (0 = straight downstream); tilt: of the ring plane "
          "from the cross-stream plane; kappa = |I| / (rho Gamma |A|)")
    return EXIT_OK


# ---- balance --------------------------------------------------------------------------------------

def _balance(args) -> int:
    import tbem

    from diagnostics.balance import balance

    run = open_run(args.run)
    tbem.init()
    b = balance(run, fast_wake=args.fast_wake)
    if args.json:
        _print_json({"run": str(run.path), "case": run.label, **b, "tbem_version": run.summary.get("tbem_version")})
        return EXIT_OK
    i, e, t = b["impulse"], b["energy"], b["interval"]
    print(f"{run.label}: balances over t = {t['t_start']:.4g} .. {t['t_end']:.4g} s (steps {t['step_start']}-{t['step_end']})")
    print(f"  momentum: <T> pressure {i['thrust_pressure']:.5g} N, impulse route {i['thrust_impulse']:.5g} N: "
          f"gap {100 * i['relative_gap']:+.2f}% ({i['verdict']}, tolerance {100 * i['tolerance']:g}%)")
    print(f"            of which the rows shed in the period {i['thrust_shed']:.5g} N (gap "
          f"{100 * i['shed_relative_gap']:+.2f}%) and the older rows' drift {i['older_rows_drift']:+.5g} N "
          f"(0 if the roll-up conserved their impulse; the first period's rows, the starting vortex: "
          f"{i['starting_rows_drift']:+.5g} N)")
    print(f"  energy:   <P_in> - <T>U = {e['power_left_in_fluid']:.5g} W, dE/dt = {e['energy_rate']:.5g} W: "
          f"gap {100 * e['relative_gap']:+.2f}% of <P_in> = {e['power_in']:.5g} W ({e['verdict']}, tolerance "
          f"{100 * e['tolerance']:g}%)")
    print(f"  eta from the wake 1 - (dE/dt)/<P_in> = {_fmt(e['eta_from_wake'], '.4f')} against eta_hydro "
          f"{run.summary.get('eta_hydro', float('nan')):.4f}")
    if i["verdict"] == "gap" and abs(i["shed_relative_gap"]) <= i["tolerance"]:
        print("  diagnosis: the wing's momentum balance closes on the rows it shed this period; the older rows' "
              "impulse, which Kelvin's theorem conserves, drifts in the discrete roll-up (a wake-model error, "
              "not a load error)")
    if "gap" in (i["verdict"], e["verdict"]):
        print("  a gap is a diagnosis, not a failure: a coarse chordwise mesh over-predicts the pressure thrust "
              "(docs/method.md §12.1), a wake not yet periodic or a coarse step moves both routes; see tbem converge")
    return EXIT_OK


# ---- picture --------------------------------------------------------------------------------------

#: The picture formats pyvista's screenshot writes (it reads the suffix, in lower case only).
PICTURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def _picture_out(out, suffixes=PICTURE_SUFFIXES, what="a picture") -> Path:
    """``out`` if its suffix is one the renderer writes (checked before anything is rendered)."""
    out = Path(out)
    if out.suffix not in suffixes:
        raise RunFolderError(f"--out {str(out)!r}: {what} is written as one of {', '.join(suffixes)} (lower case)")
    if out.is_dir():
        raise RunFolderError(f"--out {str(out)!r} is a folder: give a file name")
    return out


def _picture(args) -> int:
    from diagnostics.picture import VIEWS, animate, render

    run = open_run(args.run)
    if args.view not in VIEWS:
        raise RunFolderError(f"--view {args.view!r} is unknown: choose one of {sorted(VIEWS)}")
    if any(w < 16 or w > 8192 for w in args.window):
        raise RunFolderError(f"--window {args.window[0]} {args.window[1]}: width and height must be in [16, 8192] pixels")
    if args.animate:
        out = _picture_out(args.out or run.path / "wake.gif", (".gif", ".mp4"),
                           "an animation (a .gif, or an .mp4 with imageio-ffmpeg)")
        if args.step is not None:
            raise RunFolderError("--step chooses one saved step: it does not combine with --animate (every step)")
        if Path(out).suffix.lower() == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise RunFolderError(f"--out {str(out)!r}: an .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                                     "write a .gif instead") from None
        animate(run, out, view=args.view, window=args.window)
    else:
        out = _picture_out(args.out or run.path / "wake.png")
        render(run, out, step=args.step, view=args.view, window=args.window)
    print(f"wrote {out}")
    return EXIT_OK


# ---- compare --------------------------------------------------------------------------------------

def _compare(args) -> int:
    from diagnostics.metrics import EXTRA_METRICS, RING_METRICS, run_metrics
    from diagnostics.picture import render_pair

    runs = [open_run(args.run_a), open_run(args.run_b)]
    out = args.out or Path("compare.png")
    if not args.no_picture:
        _picture_out(out)
    rows = [run_metrics(r) for r in runs]
    if not args.no_picture:
        render_pair(runs, out)
    if args.json:
        _print_json({"runs": rows, "picture": None if args.no_picture else str(out)})
        return EXIT_OK
    width = 30
    print(f"{'':<{width}} {'A':>14} {'B':>14}   B/A")
    print(f"{'case':<{width}} {rows[0]['label'][:40]}  |  {rows[1]['label'][:40]}")
    for key in ("C_T", "eta", *RING_METRICS, *EXTRA_METRICS, "rings"):
        a, b = rows[0].get(key), rows[1].get(key)
        ratio = (b / a) if isinstance(a, (int, float)) and isinstance(b, (int, float)) and a else float("nan")
        print(f"{key:<{width}} {_fmt(a):>14} {_fmt(b):>14}   {_fmt(ratio, '.3f')}")
    if not args.no_picture:
        print(f"wrote {out}")
    return EXIT_OK


# ---- correlate ------------------------------------------------------------------------------------

def _correlate(args) -> int:
    import tbem

    from diagnostics.correlate import correlations, csv_text, expand_run_folders, metrics_csv_text, scatter_matrix
    from diagnostics.metrics import run_metrics

    folders = expand_run_folders(args.paths)
    if len(folders) < 3:
        raise RunFolderError(f"correlate needs at least 3 run folders; {args.paths} hold {len(folders)}")
    out = args.out
    names = ("correlations.csv", "wake_metrics.csv", "correlations.png")
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out {str(out)!r} is a file: correlate writes a folder")
    held = [n for n in names if (out / n).exists()]
    if held and not args.overwrite:
        raise RunFolderError(f"--out {str(out)!r} already holds {', '.join(held)}: give --overwrite to replace them, "
                             "or choose another --out")
    runs = [open_run(f) for f in folders]
    rows = [run_metrics(run) for run in runs]
    within = " and ".join(args.within) if args.within else None
    if args.within:
        for run, row in zip(runs, rows):
            # Floats by their 12 significant digits: 0.3 and 0.30000000000000004 are one St.
            row["group"] = tuple(f"{v:.12g}" if isinstance(v, float) else str(v)
                                 for v in (run.case_value(key) for key in args.within))
    table = correlations(rows, within="group" if args.within else None)
    tbem.write_text(out / "correlations.csv", csv_text(table))
    tbem.write_text(out / "wake_metrics.csv", metrics_csv_text(rows))
    scatter_matrix(rows, table, out / "correlations.png", within=within)
    if args.json:
        _print_json({"runs": len(rows), "within": args.within or None, "correlations": table, "outputs": [str(out / n) for n in
                     ("correlations.csv", "wake_metrics.csv", "correlations.png")]})
        return EXIT_OK
    scope = f", within groups of equal {within} (each centred on its mean)" if within else ""
    print(f"{len(rows)} runs; Spearman rho (p) and Pearson r (p) of each ring metric{scope}")
    print(f"{'metric':<18} {'vs':<4} {'n':>3} {'Spearman':>9} {'p':>8} {'Pearson':>8} {'p':>8}")
    for e in table:
        print(f"{e['metric']:<18} {e['performance']:<4} {e['runs']:>3} {_fmt(e['spearman'], '+.3f'):>9} "
              f"{_fmt(e['spearman_p'], '.2g'):>8} {_fmt(e['pearson'], '+.3f'):>8} {_fmt(e['pearson_p'], '.2g'):>8}")
    print(f"wrote {out / 'correlations.csv'}, {out / 'wake_metrics.csv'}, {out / 'correlations.png'}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from diagnostics import __version__

    parser = argparse.ArgumentParser(prog="tbem-wake", description="The wake as a performance qualifier: vortex "
                                     "rings, balances, pictures and correlations from tbem run folders.")
    parser.add_argument("--version", action="version", version=f"tbem-wake {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("rings", help="the vortex rings of a saved step")
    p.add_argument("run", type=Path, help="run folder (tbem run --out)")
    p.add_argument("--step", type=int, default=None, help="saved step (default: the last)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    p.set_defaults(handler=_rings)

    p = sub.add_parser("balance", help="impulse and energy closures over the last period")
    p.add_argument("run", type=Path)
    p.add_argument("--fast-wake", default="auto", choices=["auto", "on", "off"],
                   help="wake velocity evaluation for the energy (as numerics.fast_wake)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=_balance)

    p = sub.add_parser("picture", help="PNG (or an animation) of body and wake coloured by mu, with vortex lines")
    p.add_argument("run", type=Path)
    p.add_argument("--out", type=Path, default=None, help="file (default RUN_DIR/wake.png, or wake.gif with --animate)")
    p.add_argument("--view", default="paper", help="paper (default), top, side, front, iso")
    p.add_argument("--step", type=int, default=None, help="saved step (default: the last)")
    p.add_argument("--window", type=int, nargs=2, default=[1600, 900], metavar=("W", "H"), help="pixels")
    p.add_argument("--animate", action="store_true", help="every saved step into a .gif (or .mp4 with imageio-ffmpeg)")
    p.set_defaults(handler=_picture)

    p = sub.add_parser("compare", help="two runs' rings and performance side by side, and one picture")
    p.add_argument("run_a", type=Path)
    p.add_argument("run_b", type=Path)
    p.add_argument("--out", type=Path, default=None, help="picture (default compare.png)")
    p.add_argument("--no-picture", action="store_true", help="the table only")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=_compare)

    p = sub.add_parser("correlate", help="Spearman and Pearson coefficients of ring metrics against C_T and eta")
    p.add_argument("paths", type=Path, nargs="+", help="run folders, or folders holding run folders (a sweep)")
    p.add_argument("--out", type=Path, default=Path("wake_correlations"), help="output folder")
    p.add_argument("--within", default=None, type=lambda text: [k for k in text.split(",") if k], metavar="KEY[,KEY]",
                   help="correlate within groups of equal case keys, e.g. heave.strouhal (at equal St) or "
                   "heave.strouhal,wing.span")
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier correlate in --out")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=_correlate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except RunFolderError as exc:  # a missing or foreign folder, a bad option value
        print(f"tbem-wake: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output that cannot be written (a read-only --out, a full disk)
        print(f"tbem-wake: cannot write {getattr(exc, 'filename', None) or 'the output'}: {exc.strerror or exc}",
              file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
