"""One run's wake in numbers: the last period's rings, nondimensional, beside C_T and eta.

What ``tbem-wake compare`` tabulates and ``tbem-wake correlate`` correlates (docs/method.md §10,
"qualifier study"). Lengths are on the chord c, circulations on U c, and the ring impulse on
what the thrust needs: two rings a period carry 2 f I_x = <T> if the rings alone hold the
wake's momentum (the impulse route of :mod:`diagnostics.balance`).
"""

from __future__ import annotations

import numpy as np

from diagnostics.rings import find_rings

#: Ring metrics (name: (description, unit)) in the order the tables print them.
RING_METRICS = {
    "circulation": ("ring circulation Gamma / (U c)", "-"),
    "radius": ("ring size R / c, R = sqrt(|A| / pi)", "-"),
    "coherence": ("coherence kappa = |I| / (rho Gamma |A|)", "-"),
    "jet_angle_deg": ("jet angle of the ring impulse from the stream", "deg"),
    "tilt_deg": ("tilt of the ring plane from the cross-stream plane", "deg"),
    "formation_number": ("formation-time analogue L / D", "-"),
    "impulse_share": ("2 f I_x / <T>, the rings' share of the thrust", "-"),
    "wavelength": ("wake wavelength lambda f / U (1: rings convect at U)", "-"),
    "tip_vortex_spacing": ("tip-vortex spacing b'/s, centroids of the half spans' trailing vorticity", "-"),
}
#: Reported beside the ring metrics but not correlated: for rings that span the whole sheet the
#: tip vortices carry the mid-span circulation (Kelvin), so Gamma_tip equals Gamma to round-off;
#: where the tip vortices sit is the distinct tip number, b'/s (a ring metric above).
EXTRA_METRICS = {"tip_circulation": ("tip-vortex circulation Gamma_tip / (U c)", "-")}
#: Performance figures the metrics are compared with. eta is on the hydrodynamic input power for
#: every law (the summary's eta is on the heave power for a free, passive pitch), so that runs of
#: both laws are compared on one definition.
PERFORMANCE = ("C_T", "eta")


def run_metrics(run) -> dict:
    """The last period's ring metrics of a :class:`diagnostics.rundir.RunFolder` (means over its
    two youngest complete rings), C_T and eta, and the ring count; NaN where no ring was found."""
    U, c, rho = run.speed, run.chord, run.density
    f = 1.0 / run.period
    analysis = find_rings(run.snapshot(), rho, run.period)
    last = analysis.last_period(2)
    thrust = float(run.summary.get("thrust_mean", np.nan))
    out = {"run": str(run.path), "label": run.label, "C_T": float(run.summary["C_T"]),
           "eta": float(run.summary["eta_hydro"]), "eta_summary": float(run.summary["eta"]),
           "rings": len(analysis.rings), "rings_last_period": len(last), "incomplete_regions": analysis.incomplete,
           "fragments": analysis.fragments, "tbem_version": str(run.summary["tbem_version"])}
    if last:
        out.update({
            "circulation": float(np.mean([r.circulation for r in last])) / (U * c),
            "radius": float(np.mean([r.radius for r in last])) / c,
            "coherence": float(np.mean([r.coherence for r in last])),
            "jet_angle_deg": float(np.mean([r.jet_angle_deg for r in last])),
            "tilt_deg": float(np.mean([r.tilt_deg for r in last])),
            "formation_number": float(np.mean([r.formation_number for r in last])),
            "impulse_share": 2.0 * f * float(np.mean([r.impulse[0] for r in last])) / thrust if thrust else np.nan,
        })
    else:
        out.update({k: np.nan for k in ("circulation", "radius", "coherence", "jet_angle_deg", "tilt_deg",
                                        "formation_number", "impulse_share")})
    out["wavelength"] = analysis.wavelength * f / U if analysis.wavelength else np.nan
    out["tip_circulation"] = analysis.tip_circulation / (U * c)
    out["tip_vortex_spacing"] = analysis.tip_vortex_spacing / run.span
    return out
