"""Does the wake qualify the propulsor? Rank and linear correlations of ring metrics with C_T, eta.

For every ring metric of :data:`diagnostics.metrics.RING_METRICS` against C_T and eta:
Spearman's rho and Pearson's r with their two-sided p-values (``scipy.stats``), over the runs
that have the metric (NaN-free pairs; at least 3). Optionally within groups of equal value of a
case key (``--within heave.strouhal``: at equal St, as the paper compares its wings), where each
group is centred on its own mean before pooling. Written as a CSV and as a PNG scatter matrix
with the coefficients printed on each panel.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from diagnostics.metrics import PERFORMANCE, RING_METRICS
from tbem import __version__

#: Fewest runs with a metric for its coefficients to be computed.
MIN_RUNS = 3


def expand_run_folders(paths) -> list[Path]:
    """Run folders from arguments that are run folders or folders of run folders (a sweep's
    results: any depth below, each holding a summary.json and a wake.nc)."""
    out = []
    for p in map(Path, paths):
        if (p / "summary.json").is_file():
            out.append(p)
        elif p.is_dir():
            found = sorted({q.parent for q in p.rglob("summary.json") if (q.parent / "wake.nc").is_file()})
            out += found
        else:
            out.append(p)  # open_run names what is missing
    # Each run once: a folder given twice, or a sweep together with one of its own runs, is one sample.
    seen, unique = set(), []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def _centred(values: np.ndarray, groups: np.ndarray, ranks: bool) -> np.ndarray:
    """Each group's values (or their ranks, scaled by the group size) less the group's mean."""
    from scipy import stats

    out = np.empty_like(values)
    for g in np.unique(groups):
        at = groups == g
        v = stats.rankdata(values[at]) / at.sum() if ranks else values[at]
        out[at] = v - v.mean()
    return out


def _within(x: np.ndarray, y: np.ndarray, groups: np.ndarray, ranks: bool) -> tuple[float, float]:
    """The correlation of x and y within groups (each centred on its own mean, ranks if asked),
    and its two-sided p-value with n - g - 1 degrees of freedom (n pairs, g groups): exact for the
    Pearson partial correlation, the usual t approximation for the rank form."""
    from scipy import stats

    xc, yc = _centred(x, groups, ranks), _centred(y, groups, ranks)
    # Constant within every group (up to the round-off of the centring): no coefficient.
    for c, v in ((xc, x), (yc, y)):
        if np.sum(c**2) <= (1e-12 * max(np.max(np.abs(v)), 1e-300)) ** 2 * c.size:
            return np.nan, np.nan
    r = float(np.clip(np.sum(xc * yc) / np.sqrt(np.sum(xc**2) * np.sum(yc**2)), -1.0, 1.0))
    dof = x.size - np.unique(groups).size - 1
    if dof < 1:
        return r, np.nan
    t = r * np.sqrt(dof / max(1.0 - r * r, 1e-300))
    return r, float(2.0 * stats.t.sf(abs(t), dof))


def correlations(rows: list[dict], within: str | None = None) -> list[dict]:
    """Coefficients of every ring metric against every performance figure over ``rows``
    (:func:`diagnostics.metrics.run_metrics` dicts).

    With ``within`` (a row key, e.g. ``"group"`` holding each run's St), the coefficients are
    taken within groups of equal value: each group's values (Spearman: their ranks) are centred on
    the group's mean before they are pooled, so that what the groups share (St sets thrust and
    efficiency together) does not enter. Groups with fewer than 3 runs are left out.
    """
    from scipy import stats

    out = []
    labels = np.array([str(r.get(within)) for r in rows]) if within else None
    for metric in RING_METRICS:
        for perf in PERFORMANCE:
            x = np.array([r.get(metric, np.nan) for r in rows], dtype=float)
            y = np.array([r.get(perf, np.nan) for r in rows], dtype=float)
            ok = np.isfinite(x) & np.isfinite(y)
            if labels is not None:
                for g in np.unique(labels[ok]):
                    if np.sum(ok & (labels == g)) < MIN_RUNS:
                        ok &= labels != g
            entry = {"metric": metric, "performance": perf, "runs": int(ok.sum())}
            if labels is not None:
                entry["groups"] = int(np.unique(labels[ok]).size)
            if ok.sum() >= MIN_RUNS and np.ptp(x[ok]) > 0 and np.ptp(y[ok]) > 0:
                if labels is None:
                    s = stats.spearmanr(x[ok], y[ok])
                    p = stats.pearsonr(x[ok], y[ok])
                    entry.update(spearman=float(s.statistic), spearman_p=float(s.pvalue),
                                 pearson=float(p.statistic), pearson_p=float(p.pvalue))
                else:
                    (rs, ps), (rp, pp) = (_within(x[ok], y[ok], labels[ok], ranks) for ranks in (True, False))
                    entry.update(spearman=rs, spearman_p=ps, pearson=rp, pearson_p=pp)
            else:
                entry.update(spearman=np.nan, spearman_p=np.nan, pearson=np.nan, pearson_p=np.nan)
            out.append(entry)
    return out


def csv_text(table: list[dict]) -> str:
    """The coefficient table as CSV text."""
    buf = io.StringIO()
    fields = ["metric", "performance", "runs", "spearman", "spearman_p", "pearson", "pearson_p", "tbem_version"]
    table = [{**row, "tbem_version": __version__} for row in table]  # the version that computed them
    if any("groups" in row for row in table):
        fields.append("groups")  # within-group coefficients: how many groups were pooled
    writer = csv.DictWriter(buf, fieldnames=fields)
    writer.writeheader()
    for row in table:
        writer.writerow({k: (f"{row[k]:.6g}" if isinstance(row.get(k), float) else row.get(k, "")) for k in fields})
    return buf.getvalue()


def metrics_csv_text(rows: list[dict]) -> str:
    """The per-run metrics as CSV text (one row a run)."""
    buf = io.StringIO()
    fields = ["run", "label", *PERFORMANCE, *RING_METRICS, "rings", "rings_last_period", "tbem_version"]
    writer = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{row[k]:.6g}" if isinstance(row.get(k), float) else row.get(k)) for k in fields})
    return buf.getvalue()


def scatter_matrix(rows: list[dict], table: list[dict], out, within: str | None = None) -> Path:
    """PNG: one panel per (metric, performance) pair, the coefficients printed on it (and, with
    ``within``, that they are taken within groups of that key); atomic."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import tbem

    coeff = {(e["metric"], e["performance"]): e for e in table}
    metrics = list(RING_METRICS)
    fig, axes = plt.subplots(len(metrics), len(PERFORMANCE), figsize=(4.2 * len(PERFORMANCE), 2.3 * len(metrics)),
                             squeeze=False, constrained_layout=True)
    laws = sorted({r["label"].split(" pitch")[0] for r in rows})
    markers = dict(zip(laws, "os^Dv<>"))
    for i, metric in enumerate(metrics):
        for j, perf in enumerate(PERFORMANCE):
            ax = axes[i, j]
            for law in laws:
                pts = [(r.get(metric, np.nan), r[perf]) for r in rows if r["label"].startswith(law)]
                x, y = np.array(pts, dtype=float).T if pts else (np.array([]), np.array([]))
                ax.scatter(x, y, s=18, marker=markers[law], label=law)
            e = coeff[(metric, perf)]
            scope = f"within equal {within}: " if within else ""
            ax.text(0.02, 0.97, f"{scope}Spearman {e['spearman']:.2f} (p {e['spearman_p']:.2g})\n"
                    f"Pearson {e['pearson']:.2f} (p {e['pearson_p']:.2g}), n = {e['runs']}",
                    transform=ax.transAxes, va="top", fontsize=7,
                    bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
            ax.set_xlabel(f"{metric} [{RING_METRICS[metric][1]}]", fontsize=8)
            ax.set_ylabel(perf, fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"wake ring metrics against C_T and eta ({len(rows)} runs"
                 + (f"; coefficients within groups of equal {within})" if within else ")"))
    out = Path(out)
    with tbem.atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png",
                    metadata={"Software": f"tbem-wake {__version__}", "Title": f"tbem-wake correlate, {len(rows)} runs"})
    plt.close(fig)
    return out
