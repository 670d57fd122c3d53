"""``tbem plot``: the time histories of one run on shared time axes (matplotlib, Agg).

What a user looks at first when a number surprises them: heave h and pitch theta, the angle of
attack alpha (eq. 1), thrust T, the input power P_in with its heave and pitch parts, and the
hydrodynamic centre d(t) = M_z / F_y with its F_y ~ 0 spikes masked (NaN in history.nc). The
last period, over which the summary averages, is shaded.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tbem.io.atomic import atomic_path

#: d(t) is drawn only where |F_y| >= this fraction of max |F_y| (history.nc masks below 1%; near the
#: zeros of F_y, M_z / F_y still swings far off the chord, which hides the curve).
CENTRE_PLOT_MASK = 0.1


def plot_history(history, out, *, title: str | None = None) -> Path:
    """Write the history figure (PNG, or SVG by suffix) of an xarray history Dataset, atomically.

    Parameters
    ----------
    history : xarray.Dataset
        history.nc of a run (t, h, theta, alpha, T, P_in, P_heave, P_pitch, d).
    out : path
        Figure file; its suffix picks the format.
    title : str, optional
        Default: the case's wing, heave and pitch law from the dataset's attributes.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(history["t"].values)
    case = json.loads(history.attrs.get("case", "{}"))
    # Samples a period: more than steps_per_period on a schedule refined near the active law's dwells.
    nsp = history.attrs.get("steps_a_period") or case.get("numerics", {}).get("steps_per_period")
    if title is None:
        wing, heave, pitch = case.get("wing", {}), case.get("heave", {}), case.get("pitch", {})
        title = (f"s/c = {wing.get('span', float('nan')) / wing.get('chord', 1.0):g}, "
                 f"h0 = {heave.get('amplitude', float('nan')):g} m, St = {heave.get('strouhal', float('nan'))}, "
                 f"{pitch.get('law', '?')} pitch  (tbem {history.attrs.get('tbem_version', '?')})")
    deg = np.degrees(1.0)
    panels = [  # (y label, [(variable, legend, scale)])
        ("h [m]", [("h", "heave h", 1.0)]),
        ("angle [deg]", [("theta", "pitch θ", deg), ("alpha", "angle of attack α (eq. 1)", deg)]),
        ("T [N]", [("T", "thrust T = -F_x", 1.0)]),
        ("power [W]", [("P_in", "input power P_in", 1.0), ("P_heave", "heave part -F_y dh/dt", 1.0),
                       ("P_pitch", "pitch part -M_θ dθ/dt", 1.0)]),
        ("d [m]", [("d", f"hydrodynamic centre d = M_z/F_y (masked where |F_y| < {CENTRE_PLOT_MASK:g} max|F_y|)",
                    1.0)]),
    ]
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(9, 11), constrained_layout=True)
    periods = len(t) // nsp if nsp else 0
    for ax, (ylabel, series) in zip(axes, panels):
        for name, label, scale in series:
            if name in history:
                values = np.asarray(history[name].values, dtype=float) * scale
                if name == "d" and "F_y" in history:  # the ratio is meaningless near the F_y zeros
                    fy = np.abs(np.asarray(history["F_y"].values, dtype=float))
                    values = np.where(fy >= CENTRE_PLOT_MASK * fy.max(), values, np.nan)
                ax.plot(t, values, lw=1.2, label=label)
        ax.set_ylabel(ylabel, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        if periods:
            ax.axvspan(t[(periods - 1) * nsp], t[periods * nsp - 1], color="0.9", zorder=0)
    axes[-1].set_xlabel("t [s] (shaded: the period the summary averages)")
    fig.suptitle(title, fontsize=10)
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
