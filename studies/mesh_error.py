"""The chordwise mesh error of a design chart's points, from a sweep over ``numerics.chordwise``.

Reads the ``results.nc`` of a sweep whose last axis is ``numerics.chordwise`` with three values
refined by 2 (``studies/error_bars/fig4.toml``, ``fig7.toml``: the corner points
of a chart at N_c = 24 / 48 / 96) and prints, for every other point and for C_T and eta, the three
values, the observed order, the Richardson limit (``tbem.convergence.richardson``) and how far the
chart's own level (N_c = 48 unless ``--level``) lies above it. Points whose runs are not all
finished are listed as such.

Usage::

    python studies/mesh_error.py runs/mesh_error_fig4 [--level 48] [--json]
"""

import argparse
import itertools
import json
import sys
from pathlib import Path

AXIS = "numerics__chordwise"
FIGURES = ("C_T", "eta")


def table(results: Path, level: int = 48) -> list[dict]:
    """One row per chart point: its coordinates and, per figure, the ladder's analysis."""
    import xarray as xr

    from tbem.convergence import richardson

    with xr.open_dataset(results) as ds:
        ds = ds.load()
    if AXIS not in ds.dims or ds.sizes[AXIS] != 3:
        raise SystemExit(f"{results}: expected a sweep with three values of numerics.chordwise as an axis")
    levels = [int(v) for v in ds[AXIS].values]
    if levels[1] != 2 * levels[0] or levels[2] != 2 * levels[1] or level not in levels:
        raise SystemExit(f"{results}: numerics.chordwise = {levels}: expected three values refined by 2, "
                         f"including --level {level}")
    others = [d for d in ds["C_T"].dims if d != AXIS]
    rows = []
    for values in itertools.product(*(ds[d].values.tolist() for d in others)):
        point = dict(zip(others, values))
        sel = ds.sel(point)
        row = {d.replace("__", "."): v for d, v in point.items()}
        if not all(str(s) == "ok" for s in sel["status"].values):
            row["status"] = "incomplete"
            rows.append(row)
            continue
        row["status"] = "ok"
        for f in FIGURES:
            est = richardson([float(x) for x in sel[f].values])
            at = float(sel[f].sel({AXIS: level}))
            row[f] = {"values": list(est.values), "order": est.order, "extrapolated": est.extrapolated,
                      "level_above_limit": (at / est.extrapolated - 1.0) if est.extrapolated else None,
                      "error_of_finest": est.relative_error}
        rows.append(row)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="a sweep's --out folder (or its results.nc)")
    parser.add_argument("--level", type=int, default=48, help="the chart's own chordwise panels (default 48)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    results = args.sweep if args.sweep.suffix == ".nc" else args.sweep / "results.nc"
    if not results.is_file():
        print(f"error: {results} does not exist (run the sweep first)", file=sys.stderr)
        return 2
    rows = table(results, args.level)
    if args.json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        where = ", ".join(f"{k} {v}" for k, v in row.items() if k not in FIGURES + ("status",))
        if row["status"] != "ok":
            print(f"{where}: not all three runs finished")
            continue
        parts = []
        for f in FIGURES:
            e = row[f]
            vals = " / ".join(f"{v:.5g}" for v in e["values"])
            if e["order"] is None:
                parts.append(f"{f} {vals} (not monotone)")
            else:
                parts.append(f"{f} {vals}, order {e['order']:.2f}, limit {e['extrapolated']:.5g}, "
                             f"N_c {args.level} {100 * e['level_above_limit']:+.1f}%")
        print(f"{where}: " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
