"""Fig 2 of the paper: the hydrodynamic centre d(t) over the last period of several prescribed
(harmonic) motions, pitch axis at 0.3c.

Runs ``studies/sweeps/fig2_centre.toml`` through :func:`tbem.sweep.run_sweep` (resumable: finished
cases are skipped), then draws d/c against t/T from each case's history.nc, masked where
|F_y| < 10% of its largest value (there M_z / F_y swings off the chord: the paper's "peaks ...
to be disregarded"). Negative d is ahead of the axis, as in the paper.

Usage::

    python studies/fig2_centre.py [--quick] [--out runs/fig2_centre] [--figure docs/figures/fig2_centre.png]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: Where |F_y| is below this fraction of its largest value, d(t) is not drawn.
MASK = 0.1


def centre_figure(out: Path, figure: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    import tbem

    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    means = []
    for record in sorted((out / "cases").glob("*.json")):
        rec = json.loads(record.read_text())
        if rec.get("status") != "ok":
            continue
        run = out / "runs" / record.stem
        with xr.open_dataset(run / "history.nc", engine="h5netcdf") as h:
            t, fy, mz = h["t"].values, h["F_y"].values, h["M_z"].values
        case = json.loads((run / "summary.json").read_text())["case"]
        nsp, c = case["numerics"]["steps_per_period"], case["wing"]["chord"]
        last = slice(len(t) - nsp, len(t))
        T = t[last] - t[last][0]
        ok = np.abs(fy[last]) >= MASK * np.abs(fy).max()
        d = np.where(ok, mz[last] / np.where(ok, fy[last], 1.0), np.nan) / c
        label = f"St = {case['heave']['strouhal']:g}, θ0 = {case['pitch']['amplitude_deg']:g}°"
        ax.plot(T / (nsp * (t[1] - t[0])), d, lw=1.3, label=label)
        means.append((label, float(np.nanmedian(d))))
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel("t / T over the last period")
    ax.set_ylabel("d / c, aft of the pitch axis at 0.3c (negative: ahead)")
    ax.set_title(f"hydrodynamic centre d = M_z / F_y (masked where |F_y| < {MASK:g} max), tbem {tbem.__version__}",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    with tbem.atomic_path(figure) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    for label, m in means:
        print(f"  {label}: median d/c = {m:+.4f} (hydrodynamic centre at {0.3 + m:.3f} c from the LE)")
    return figure


def main(argv=None) -> int:
    import tbem
    from tbem.sweep import run_sweep

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the sweep file's [quick] form")
    parser.add_argument("--out", type=Path, default=None, help="sweep folder (default runs/fig2_centre[_quick])")
    parser.add_argument("--figure", type=Path, default=None, help="figure (default OUT/fig2_centre.png)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    out = args.out or Path("runs") / ("fig2_centre_quick" if args.quick else "fig2_centre")
    report = run_sweep(HERE / "sweeps" / "fig2_centre.toml", out, workers=args.workers, quick=args.quick)
    print(f"{report.ok} ok, {report.failed} failed, {report.skipped} skipped, {report.wall_s:.0f} s ({report.executor})")
    figure = centre_figure(out, args.figure or out / "fig2_centre.png")
    print(f"wrote {figure}")
    return 0 if report.complete else 1


if __name__ == "__main__":
    sys.exit(main())
