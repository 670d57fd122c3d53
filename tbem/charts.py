"""Design charts in the paper's form (Figs 3-8): C_T against a pitch parameter, thick lines of
constant Strouhal number, thin lines of constant efficiency.

The chart is drawn from a sweep's results (an xarray Dataset with a Strouhal axis and one other
axis, e.g. K/rho or A_max):

* thick lines: C_T(x) at each St, labelled at their right end;
* thin iso-eta lines (where the case is a propulsor: C_T > 0 and 0 < eta < 1): eta is
  contoured over the sweep's own parameter plane (St, x), whose
  triangles are then drawn in the (x, C_T) plane (``matplotlib.tri``: the triangulation is taken
  from (St, x), never from (x, C_T), so a folded map cannot make wrong triangles; see
  ../shared/PLATFORM.md), labelled with their eta;
* marks: a star at the largest efficiency (among the propulsive cases), a red cross where a case failed (at the x of the case, on the lower axis), an open
  circle where a case is not periodic (period-to-period thrust change above 1%), a grey triangle
  where the caller flags the case's time step as too coarse for its pitch law (``coarse``: the
  CLI passes :func:`tbem.sweep.dataset.time_step_limited`, the active law's dwell at theta = 0
  spanning under 3 steps); a case not run yet ("missing") leaves a gap.

PNG and SVG are written side by side, atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tbem._version import __version__
from tbem.io.atomic import atomic_path

#: Names a Strouhal axis may carry (its coordinate name, or the case key in its attributes).
STROUHAL_KEYS = ("heave.strouhal", "strouhal", "St")
#: Axis labels of known case keys.
AXIS_LABELS = {"pitch.stiffness_over_density": "K/ρ [m⁵/(s² rad)]", "pitch.a_max_deg": "A_max [deg]",
               "pitch.amplitude_deg": "θ0 [deg]", "pitch.stiffness": "K [N m/rad]"}
#: Periodicity error above which a point is marked as not periodic.
PERIODIC_TOLERANCE = 0.01


def _key(ds, dim: str) -> str:
    coord = ds[dim] if dim in ds.coords else None
    return str(coord.attrs.get("key", dim)) if coord is not None else dim


def _mask(coarse, shape) -> np.ndarray:
    """``coarse`` as a boolean (St, x) array; all False when None."""
    if coarse is None:
        return np.zeros(shape, dtype=bool)
    out = np.asarray(coarse, dtype=bool)
    if out.shape != shape:
        raise ValueError(f"coarse has shape {out.shape}, the chart's points {shape}")
    return out


def chart_axes(ds) -> tuple[str, str]:
    """(Strouhal dimension, x dimension) of a two-axis results Dataset."""
    dims = [d for d in ds["C_T"].dims]
    if len(dims) != 2:
        raise ValueError(f"a design chart needs results over two axes (St and one more); C_T has dims {dims}")
    st = [d for d in dims if _key(ds, d) in STROUHAL_KEYS or d in STROUHAL_KEYS]
    if len(st) != 1:
        raise ValueError(f"a design chart needs one Strouhal axis (case key 'heave.strouhal'); axes are "
                         f"{[_key(ds, d) for d in dims]}")
    x = [d for d in dims if d != st[0]][0]
    if not np.issubdtype(np.asarray(ds[x].values).dtype, np.number):
        raise ValueError(f"a design chart needs a numeric second axis; {_key(ds, x)!r} holds "
                         f"{list(np.asarray(ds[x].values))}")
    return st[0], x


def _iso_eta_setup(st, x, ct, eta, eta_levels=None):
    """(triangulation at (x, C_T), eta at its nodes, levels): the triangles are those of the
    sweep's (St, x) plane (scaled to unit ranges, so they are well shaped), so a folded map into
    (x, C_T) cannot connect the wrong neighbours."""
    import matplotlib.tri as mtri

    S, X = np.meshgrid(st, x, indexing="ij")
    good = np.isfinite(ct) & np.isfinite(eta)
    if good.sum() < 3 or len(st) < 2 or len(x) < 2:
        return None, None, []
    plane = mtri.Triangulation(X[good] / np.ptp(x), S[good] / np.ptp(st))
    mapped = mtri.Triangulation(X[good], ct[good], triangles=plane.triangles)
    lo, hi = float(np.min(eta[good])), float(np.max(eta[good]))
    if eta_levels is None:  # a round step giving 3-8 lines over the data's range
        step = next((d for d in (0.01, 0.02, 0.05, 0.1) if (hi - lo) / d <= 8), 0.1)
        eta_levels = np.arange(np.ceil(lo / step) * step, hi, step)
    return mapped, eta[good], sorted(float(v) for v in eta_levels if lo < v < hi)


def iso_eta_lines(st, x, ct, eta, levels=None) -> list[tuple[float, np.ndarray]]:
    """The chart's thin lines: for each eta level, the (x, C_T) vertices of its contour (see
    :func:`_iso_eta_setup`; ``st`` (n_St,), ``x`` (n_x,), ``ct`` and ``eta`` (n_St, n_x))."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mapped, values, levels = _iso_eta_setup(np.asarray(st, float), np.asarray(x, float), np.asarray(ct, float),
                                            np.asarray(eta, float), levels)
    if not levels:
        return []
    fig, ax = plt.subplots()
    try:
        cs = ax.tricontour(mapped, values, levels=levels)
        return [(lv, path.vertices.copy()) for lv, path in zip(cs.levels, cs.get_paths()) if len(path.vertices)]
    finally:
        plt.close(fig)


def design_chart(ds, out, *, title: str | None = None, eta_levels=None, eta: str = "eta",
                 coarse=None) -> list[Path]:
    """Draw the chart of a results Dataset to ``out`` (.png) and the same name .svg.

    Parameters
    ----------
    ds : xarray.Dataset
        Sweep results with C_T, eta, status (and periodicity_error) over (St, x).
    out : path
        The PNG path; the SVG goes beside it.
    title : str, optional
        Chart title (default: the dataset's ``title`` attribute).
    eta_levels : sequence of float, optional
        Iso-eta levels (default: a round step, 0.01 to 0.1, giving 3-8 lines in the data's range).
    eta : {"eta", "eta_hydro", "eta_heave"}
        Which efficiency the thin lines show: the summary's (on the power the pitch law declares),
        on the hydrodynamic input power, or on the heave power alone.
    coarse : array_like of bool, shape (St, x), optional
        The points whose time step is too coarse for their pitch law, marked with a triangle.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st_dim, x_dim = chart_axes(ds)
    ct = ds["C_T"].transpose(st_dim, x_dim).values.astype(float)
    if eta not in ds:
        raise ValueError(f"eta = {eta!r}: the results have no such variable (eta, eta_hydro, eta_heave)")
    eta_name, eta = eta, ds[eta].transpose(st_dim, x_dim).values.astype(float)
    st = np.asarray(ds[st_dim].values, dtype=float)
    x = np.asarray(ds[x_dim].values, dtype=float)
    status = ds["status"].transpose(st_dim, x_dim).values if "status" in ds else np.full(ct.shape, "ok")
    periodic = (ds["periodicity_error"].transpose(st_dim, x_dim).values.astype(float)
                if "periodicity_error" in ds else np.zeros(ct.shape))
    fig, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    for i, s in enumerate(st):
        ok = np.isfinite(ct[i])
        if ok.sum() >= 1:
            ax.plot(x[ok], ct[i, ok], "-", color="black", lw=2.4)
            ax.annotate(f"St = {s:g}", (x[ok][-1], ct[i, ok][-1]), xytext=(4, 0), textcoords="offset points",
                        fontsize=8, va="center")
    S, X = np.meshgrid(st, x, indexing="ij")
    # eta is an efficiency only where the wing makes thrust and takes power: near C_T = 0 (or a
    # windmilling state) T U / P_in runs off to any value, so those cases get no iso-eta line.
    with np.errstate(invalid="ignore"):
        propulsive = (ct > 0.0) & (eta > 0.0) & (eta < 1.0)
    mapped, values, levels = _iso_eta_setup(st, x, ct, np.where(propulsive, eta, np.nan), eta_levels)
    if levels:
        cs = ax.tricontour(mapped, values, levels=levels, colors="0.35", linewidths=0.8)
        symbol = {"eta": "η", "eta_hydro": "η_hydro", "eta_heave": "η_heave"}.get(eta_name, eta_name)
        ax.clabel(cs, fmt=lambda v: f"{symbol} = {v:.2f}", fontsize=7)
    best = best_point(ct, eta, status)
    if best is not None:  # the design point a user looks for first
        i, j = best
        symbol = {"eta": "η", "eta_hydro": "η_hydro", "eta_heave": "η_heave"}.get(eta_name, eta_name)
        ax.plot([x[j]], [ct[i, j]], "*", color="tab:blue", ms=13, mec="black", mew=0.6,
                label=f"largest {symbol}: {eta[i, j]:.3f} (St {st[i]:g})", zorder=5, clip_on=False)
    failed = status == "failed"  # "missing" (not run yet) is not a failure: no mark
    if failed.any():
        ax.plot(X[failed], np.full(failed.sum(), ax.get_ylim()[0]), "x", color="red", ms=8, mew=2,
                label=f"failed ({int(failed.sum())})", clip_on=False)
    aperiodic = (~failed) & np.isfinite(periodic) & (periodic > PERIODIC_TOLERANCE)
    if aperiodic.any():
        ax.plot(X[aperiodic], ct[aperiodic], "o", mfc="none", mec="tab:orange", ms=9,
                label=f"not periodic (> {100 * PERIODIC_TOLERANCE:g}% change)")
    coarse = (~failed) & np.isfinite(ct) & _mask(coarse, ct.shape)
    if coarse.any():
        ax.plot(X[coarse], ct[coarse], "^", color="0.45", ms=6, mec="black", mew=0.4,
                label=f"time step too coarse for the pitch law ({int(coarse.sum())})", zorder=4)
    ax.set_xlim(x.min() - 0.02 * np.ptp(x), x.max() + 0.12 * np.ptp(x))  # room for the St labels
    ax.set_xlabel(AXIS_LABELS.get(_key(ds, x_dim), _key(ds, x_dim)))
    ax.set_ylabel("C_T on the swept area s·2h0")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")
    import textwrap

    ax.set_title(textwrap.fill(title or ds.attrs.get("title", ""), 95), fontsize=9)
    out = Path(out)
    paths = []
    for path in (out.with_suffix(".png"), out.with_suffix(".svg")):
        with atomic_path(path) as tmp:
            made_by = ds.attrs.get("tbem_version", "?")  # the sweep's cases; the chart is drawn by this version
            fig.savefig(tmp, dpi=120, format=path.suffix.lstrip("."),
                        metadata={"Title": title or ds.attrs.get("title", ""),
                                  "Description": f"tbem chart {__version__} from results.nc of tbem {made_by}"})
        paths.append(path)
    plt.close(fig)
    return paths


def best_point(ct, eta, status):
    """(i, j) of the largest efficiency among the cases that ran and propel (C_T > 0, 0 < eta < 1),
    or None: what the chart stars and its summary reports."""
    with np.errstate(invalid="ignore"):
        valid = (status == "ok") & (ct > 0.0) & np.isfinite(eta) & (eta > 0.0) & (eta < 1.0)
    if not valid.any():
        return None
    return np.unravel_index(np.argmax(np.where(valid, eta, -np.inf)), eta.shape)


def chart_summary(ds, *, eta: str = "eta", coarse=None) -> list[str]:
    """What a chart shows, in lines of text: the case counts, the wall time, the best efficiency
    (both definitions, where the law has two) and the C_T range at each Strouhal number.

    Parameters
    ----------
    ds : xarray.Dataset
        Sweep results with C_T, eta, status (and periodicity_error, wall_s) over (St, x).
    eta : {"eta", "eta_hydro", "eta_heave"}
        The efficiency whose maximum is located first.
    coarse : array_like of bool, shape (St, x), optional
        The points whose time step is too coarse for their pitch law (counted).
    """
    st_dim, x_dim = chart_axes(ds)
    key = _key(ds, x_dim)
    name = {"pitch.stiffness_over_density": "K/rho", "pitch.a_max_deg": "A", "pitch.amplitude_deg": "theta0"}.get(key, key)

    def grid(var):
        return ds[var].transpose(st_dim, x_dim).values

    st, x = np.asarray(ds[st_dim].values, float), np.asarray(ds[x_dim].values, float)
    ct = grid("C_T").astype(float)
    status = grid("status") if "status" in ds else np.full(ct.shape, "ok")
    periodic = grid("periodicity_error").astype(float) if "periodicity_error" in ds else np.zeros(ct.shape)
    ok = status == "ok"
    lines = [f"cases: {ct.size}: {int(ok.sum())} ok, {int((status == 'failed').sum())} failed, "
             f"{int((status == 'missing').sum())} missing; {int((ok & (periodic > PERIODIC_TOLERANCE)).sum())} "
             f"not periodic within {100 * PERIODIC_TOLERANCE:g}%"]
    coarse = ok & _mask(coarse, ct.shape)
    if coarse.any():
        lines.append(f"{int(coarse.sum())} cases with a time step too coarse for their pitch law (the active law's "
                     "dwell at theta = 0 spans under 3 steps): their C_T and eta are not converged in the time step")
    if "wall_s" in ds:
        wall = grid("wall_s").astype(float)[ok]
        if wall.size:
            lines.append(f"wall time of the cases: {wall.sum():.0f} s in all, {np.median(wall):.1f} s median a case "
                         f"({wall.min():.1f}-{wall.max():.1f} s, on one worker each)")
    for var in dict.fromkeys([eta, "eta", "eta_hydro", "eta_heave"]):
        if var not in ds:
            continue
        e = grid(var).astype(float)
        best = best_point(ct, e, status)
        if best is not None:
            i, j = best
            lines.append(f"largest {var}: {e[i, j]:.3f} at St {st[i]:g}, {name} {x[j]:g} (C_T {ct[i, j]:.3f})")
    for i, s in enumerate(st):
        row = np.where(ok[i], ct[i], np.nan)
        if np.isfinite(row).any():
            lines.append(f"St {s:g}: C_T {np.nanmin(row):.3f} to {np.nanmax(row):.3f} over {name} "
                         f"{x[np.isfinite(row)].min():g}-{x[np.isfinite(row)].max():g}")
    return lines
