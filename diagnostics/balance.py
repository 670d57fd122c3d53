"""Momentum and energy balances that tie the wake to the loads (docs/method.md §10).

**Impulse route.** The hydrodynamic impulse of body and wake, I = I_B + I_W with
I = -rho sum mu a (doublet sheets, our signs), changes at the rate of the force the fluid takes
from the wing: F_wing = -dI/dt (Lamb 1932 Ch. VI; Saffman 1992 Ch. 3). Thrust T = -F_x, so
over one period

    <T>_impulse = [I_x(t_b) - I_x(t_a)] / (t_b - t_a),

against the pressure-integrated thrust averaged over the same interval (trapezoid on the
history). The body's impulse is periodic; the wake's grows by the two rings shed each period.

**Energy route.** The kinetic energy of the perturbation flow,
E = -(rho/2) [sum_B mu sigma A + sum_W mu_w (u . n_W) A] (u the perturbation velocity at the
wake centroids, with the run's vortex core; U e_x + u would add a spurious U I_W,x / 2), grows at the rate the wing's
hydrodynamic power leaves in the fluid, net of the useful work:

    <P_in> - <T> U = [E(t_b) - E(t_a)] / (t_b - t_a),

P_in the hydrodynamic input power -(F_y hdot + M_theta thetadot) (for a free pitch the pitch
part is the damper's loss). A gap is a diagnosis (a coarse mesh, a wake not yet periodic, the
core's energy), not an error: the report says which route closes and by how much.
"""

from __future__ import annotations

import numpy as np

from diagnostics.rings import sheet_impulse

#: Closures the diagnostics call good (the issue's targets on a converged default case).
IMPULSE_TOLERANCE = 0.03
ENERGY_TOLERANCE = 0.05


def impulses(snapshot, density: float) -> tuple[np.ndarray, np.ndarray]:
    """(I_B, I_W) of a snapshot [kg m/s]: body doublets (mu n A) and wake sheet (mu_w a)."""
    body = sheet_impulse(snapshot.body_mu, snapshot.body_normal * snapshot.body_area[:, None], density)
    wake = sheet_impulse(snapshot.wake_mu, snapshot.wake_vector_area, density)
    return body, wake


def kinetic_energy(snapshot, density: float, core_radius: float, *, core_model: str = "vatistas",
                   fast_wake: str = "auto") -> dict:
    """E = E_B + E_W of a snapshot [J] (module docstring); needs :func:`tbem.init`."""
    import tbem

    body = -0.5 * density * float(np.sum(snapshot.body_mu * snapshot.body_sigma * snapshot.body_area))
    if snapshot.num_rows == 0:
        return {"body": body, "wake": 0.0, "total": body}
    points = snapshot.wake_centroid.reshape(-1, 3)
    u = tbem.perturbation_velocity(points, body_nodes=snapshot.body_nodes, body_mu=snapshot.body_mu,
                                   body_sigma=snapshot.body_sigma, wake_nodes=snapshot.wake_nodes,
                                   wake_mu=snapshot.wake_mu, core_radius=core_radius, core_model=core_model,
                                   fast_wake=fast_wake)
    un = np.einsum("nk,nk->n", u, snapshot.wake_vector_area.reshape(-1, 3))  # (u . n_W) A
    wake = -0.5 * density * float(np.sum(snapshot.wake_mu.reshape(-1) * un))
    return {"body": body, "wake": wake, "total": body + wake}


def _interval_mean(history, name: str, t_a: float, t_b: float) -> float:
    t = np.asarray(history["t"].values)
    v = np.asarray(history[name].values)
    inside = (t >= t_a - 1e-12) & (t <= t_b + 1e-12)
    from scipy.integrate import trapezoid

    return float(trapezoid(v[inside], t[inside]) / (t_b - t_a))


def balance(run, *, fast_wake: str = "auto") -> dict:
    """Both closures over the last period of a :class:`diagnostics.rundir.RunFolder` (JSON-ready).

    Returns a dict with the interval, <T> by pressure and by impulse and their relative gap,
    <P_in> - <T> U against dE/dt and their relative gap (on <P_in>), the parts of each, and a
    verdict per route ("closes" within IMPULSE_TOLERANCE / ENERGY_TOLERANCE, or "gap").
    """
    a, b = run.period_snapshots()
    rho, U = run.density, run.speed
    dt = b.t - a.t  # the interval: one period
    ib_a, iw_a = impulses(a, rho)
    ib_b, iw_b = impulses(b, rho)
    d_impulse = (ib_b + iw_b) - (ib_a + iw_a)
    thrust_impulse = float(d_impulse[0] / dt)
    # The split: the rows frozen at t_a are the same material rows at t_b (wake.nc aligns them).
    # Kelvin: once shed and away from the body their impulse is conserved, so what they gain over
    # the period ("drift") measures the discrete roll-up's non-conservation, and the impulse the
    # period shed (its rows at t_b, less the newest panel at t_a) is the thrust's own share.
    old = max(a.num_rows - 1, 0)
    drift = sheet_impulse(b.wake_mu[:old], b.wake_vector_area[:old], rho) - \
        sheet_impulse(a.wake_mu[:old], a.wake_vector_area[:old], rho)
    shed = sheet_impulse(b.wake_mu[old:], b.wake_vector_area[old:], rho) - \
        sheet_impulse(a.wake_mu[old:], a.wake_vector_area[old:], rho)
    thrust_shed = float((shed[0] + ib_b[0] - ib_a[0]) / dt)
    # Of the drift, the part in the first period's rows: the starting vortex, the most wound-up.
    half_step = 0.5 * float(run.attrs["dt"])  # a margin: round-off in the shedding times moves no row
    first = int(np.searchsorted(b.wake_shed_time, b.wake_shed_time[0] + run.period - half_step)) if b.num_rows else 0
    first = min(first, old)
    start_drift = sheet_impulse(b.wake_mu[:first], b.wake_vector_area[:first], rho) - \
        sheet_impulse(a.wake_mu[:first], a.wake_vector_area[:first], rho)
    thrust_pressure = _interval_mean(run.history, "T", a.t, b.t)
    power = _interval_mean(run.history, "P_in", a.t, b.t)
    core = float(run.attrs["core_radius"])
    model = str(run.attrs.get("core_model", "vatistas"))  # runs written before the key: Vatistas
    e_a = kinetic_energy(a, rho, core, core_model=model, fast_wake=fast_wake)
    e_b = kinetic_energy(b, rho, core, core_model=model, fast_wake=fast_wake)
    e_rate = (e_b["total"] - e_a["total"]) / dt
    left = power - thrust_pressure * U
    impulse_gap = (thrust_impulse - thrust_pressure) / max(abs(thrust_pressure), 1e-300)
    energy_gap = (e_rate - left) / max(abs(power), 1e-300)
    return {
        "interval": {"t_start": a.t, "t_end": b.t, "step_start": a.step, "step_end": b.step},
        "impulse": {
            "thrust_pressure": thrust_pressure, "thrust_impulse": thrust_impulse, "relative_gap": impulse_gap,
            "thrust_shed": thrust_shed,
            "shed_relative_gap": (thrust_shed - thrust_pressure) / max(abs(thrust_pressure), 1e-300),
            "older_rows_drift": float(drift[0] / dt),
            "starting_rows_drift": float(start_drift[0] / dt),
            "body_change": (ib_b - ib_a).tolist(), "wake_change": (iw_b - iw_a).tolist(),
            "wake_impulse_end": iw_b.tolist(),
            "verdict": "closes" if abs(impulse_gap) <= IMPULSE_TOLERANCE else "gap",
            "tolerance": IMPULSE_TOLERANCE,
        },
        "energy": {
            "power_in": power, "useful_power": thrust_pressure * U, "power_left_in_fluid": left,
            "energy_rate": e_rate, "relative_gap": energy_gap,
            "energy_start": e_a, "energy_end": e_b,
            "eta_from_wake": 1.0 - e_rate / power if power else None,
            "verdict": "closes" if abs(energy_gap) <= ENERGY_TOLERANCE else "gap",
            "tolerance": ENERGY_TOLERANCE,
        },
        "units": "N, W, J, kg m/s, s",
    }
