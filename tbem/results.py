"""Performance figures and time histories of a flapping run (paper eq. 3; METHOD.md §6).

Definitions (SI; forces on the wing by the fluid, frame A):

* thrust T = -F_x; input power P_in = -(F_y hdot + M_theta thetadot), M_theta = -M_z;
* means <.> over whole periods: the last period, once periodic; the periodicity error is the
  relative change of <T> between the last two periods;
* C_T = <T> / (rho U² S / 2) and C_P = <P_in> / (rho U³ S / 2) on the swept area S = s 2 h0
  (paper eq. 3), eta = <T> U / <P_in> = C_T / C_P; chord-based C_T,c = <T> / (rho U² s c / 2);
* hydrodynamic centre d(t) = M_z / F_y, chordwise, relative to the pitch axis (paper Fig. 2).
"""

from __future__ import annotations

import json

import numpy as np

from tbem import __version__


def thrust_and_power(history: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-step thrust T [N], hydrodynamic input power -(F_y hdot + M_theta thetadot) [W] and the
    heave-actuator power -F_y hdot [W] from a Simulation history."""
    force, moment = history["force"], history["moment"]
    thrust = -force[:, 0]
    heave_power = -force[:, 1] * history["hdot"]
    power = heave_power - (-moment[:, 2]) * history["thetadot"]
    return thrust, power, heave_power


def uses_heave_power(case) -> bool:
    """Whether the summary's eta is on the heave power alone: passive pitch is not actuated, so the
    machine supplies -F_y hdot only (METHOD O5, the system view); otherwise both motions are driven."""
    return case.pitch.law == "passive"


def period_mean(values: np.ndarray, steps_per_period: int, period: int) -> float:
    """Mean of a per-step series over period ``period`` (0-based; negative counts from the end)."""
    n_periods = values.shape[0] // steps_per_period
    p = period % n_periods
    return float(np.mean(values[p * steps_per_period:(p + 1) * steps_per_period], axis=0))


def summary(sim) -> dict:
    """Performance summary of a finished :class:`tbem.unsteady.Simulation` (JSON-ready)."""
    case = sim.case
    nsp = case.numerics.steps_per_period
    periods = sim.n // nsp
    if periods < 1:
        raise ValueError("a summary needs at least one whole period")
    hist = {k: v[: periods * nsp] for k, v in sim.history.items()}
    thrust, power_hydro, power_heave = thrust_and_power(hist)
    power = power_heave if uses_heave_power(case) else power_hydro
    U, rho = case.flow.speed, case.flow.density
    s, c, h0 = case.wing.span, case.wing.chord, case.heave.amplitude
    swept = s * 2.0 * h0
    t_mean = period_mean(thrust, nsp, -1)
    p_mean = period_mean(power, nsp, -1)
    last = slice((periods - 1) * nsp, periods * nsp)
    f_mean = hist["force"][last].mean(axis=0)
    periodicity = None
    if periods >= 2:
        t_prev = period_mean(thrust, nsp, -2)
        periodicity = abs(t_mean - t_prev) / max(abs(t_mean), 1e-300)
    qs = 0.5 * rho * U**2
    ph_mean = period_mean(power_hydro, nsp, -1)
    pv_mean = period_mean(power_heave, nsp, -1)
    extra = _pitch_summary(sim, hist, nsp)
    return {
        "tbem_version": __version__,
        "case": case.to_dict(),
        "C_T": t_mean / (qs * swept),
        "C_P": p_mean / (qs * U * swept),
        "eta": t_mean * U / p_mean if p_mean != 0 else float("nan"),
        "C_T_chord": t_mean / (qs * s * c),
        "C_P_chord": p_mean / (qs * U * s * c),
        "thrust_mean": t_mean,
        "power_mean": p_mean,
        "eta_definition": "heave power -F_y hdot (passive pitch is not actuated)" if uses_heave_power(case)
        else "hydrodynamic power -(F_y hdot + M_theta thetadot)",
        "C_P_hydro": ph_mean / (qs * U * swept),
        "eta_hydro": t_mean * U / ph_mean if ph_mean != 0 else float("nan"),
        "C_P_heave": pv_mean / (qs * U * swept),
        "eta_heave": t_mean * U / pv_mean if pv_mean != 0 else float("nan"),
        "pitch": extra,
        "lift_mean": float(f_mean[1]),
        "side_force_mean": float(f_mean[2]),
        "C_L_mean": float(f_mean[1]) / (qs * s * c),
        "periods_run": periods,
        "periods_averaged": [periods],
        "periodicity_error": periodicity,
        "period_mean_thrust": [float(x) for x in sim.period_thrusts()],
        "core_radius": case.core_radius,
        "kutta_strip_length": sim.strip_length,
        "strouhal": case.strouhal,
        "reduced_frequency": case.reduced_frequency,
        "frequency": case.frequency,
        "swept_area": swept,
        "panels": sim.panels_body.num_panels,
        "wake_panels": sim.wake.num_rows * sim.wing.num_spanwise,
        "steps": sim.n,
        "seconds_setup": sim.setup_seconds,
        "seconds_steps": float(np.sum(sim.step_seconds[: sim.n])),
        "seconds_per_step_last_period": float(np.mean(sim.step_seconds[last])),
        "warnings": _warnings(case),
        "notes": {
            "eta": "T U / P_in, means over the last period; P_in per eta_definition",
            "C_T": "on the swept area S = s * 2 h0 (paper eq. 3)",
        },
    }


def _pitch_summary(sim, hist, nsp) -> dict:
    """What the pitch law did: its parameters, and for the passive law the structure and powers."""
    law = sim.pitch_law
    out = dict(law.describe())
    last = slice(hist["t"].size - nsp, hist["t"].size)
    theta = hist["theta"][last]
    out["theta_amplitude_deg"] = float(np.degrees(0.5 * (theta.max() - theta.min())))
    if law.name == "passive":
        case, w = sim.case, sim.case.wing
        rho, U = case.flow.density, case.flow.speed
        thd = hist["thetadot"][last]
        inertia_a = sim.added_inertia()
        out.update({
            "spring_power_mean": float(np.mean(law.stiffness * theta * thd)),
            "damper_power_mean": float(np.mean(law.damping * thd**2)),
            "pitch_power_mean": float(np.mean(-hist["moment"][last, 2] * thd)),
            "added_inertia_bem": inertia_a,
            "K_star": law.stiffness / (rho * U**2 * w.chord**2 * w.span),
            "I_star": law.inertia / (rho * w.chord**4 * w.span),
            "omega_n_over_omega": float(np.sqrt(law.stiffness / (law.inertia + inertia_a)) / (2 * np.pi * case.frequency)),
            "damping_ratio_in_water": float(law.damping / (2 * np.sqrt((law.inertia + inertia_a) * law.stiffness))),
        })
        _, shell = type(law).structure(case)
        if shell is not None:
            out.update({"shell_mass": shell.mass, "shell_centre_of_mass": shell.centre_of_mass})
    return out


def _warnings(case) -> list[str]:
    """Known accuracy limits of this discretisation, stated next to the numbers they affect."""
    out = []
    nc = case.numerics.chordwise
    if nc < 20:
        out.append(f"chordwise = {nc} panels per side: the pressure-integrated thrust is over-predicted on coarse "
                   "chordwise meshes (METHOD RC8; tens of % below 16), so C_T and eta are far from converged")
    elif nc < 48:
        out.append(f"chordwise = {nc} panels per side: C_T and eta still change by more than 2% under chordwise "
                   "refinement (measured: -5.3% / -3.2% from 24 to 48 on the default case, -13% / -11% from 20 to 40 "
                   "on the passive s/c = 4 paper case); use >= 48 for converged figures")
    if case.pitch.law == "active" and case.numerics.steps_per_period < 80:
        out.append("active pitch: thetadot jumps where the inflow angle crosses A, so C_T and eta converge slowly in "
                   "the time step (measured +6.5% / +9.5% from 40 to 80 steps a period, s/c = 4, A = 7 deg)")
    return out


def history_dataset(sim):
    """Time histories as an xarray.Dataset with units and long names (written to history.nc)."""
    import xarray as xr

    n = sim.n
    hist = {k: v[:n] for k, v in sim.history.items()}
    thrust, power, heave_power = thrust_and_power(hist)
    force, moment = hist["force"], hist["moment"]
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(np.abs(force[:, 1]) > 0, moment[:, 2] / force[:, 1], np.nan)
    z_mid = 0.5 * (sim.te_body[1:, 2] + sim.te_body[:-1, 2])

    def var(values, units, long_name, dims=("t",)):
        return xr.Variable(dims, values, {"units": units, "long_name": long_name})

    ds = xr.Dataset(
        {
            "h": var(hist["h"], "m", "heave"),
            "hdot": var(hist["hdot"], "m/s", "heave velocity"),
            "theta": var(hist["theta"], "rad", "pitch angle, nose up"),
            "thetadot": var(hist["thetadot"], "rad/s", "pitch rate"),
            "alpha": var(hist["alpha"], "rad", "angle of attack at the pivot, theta - atan(hdot/U) (eq. 1)"),
            "F_x": var(force[:, 0], "N", "force x (streamwise)"),
            "F_y": var(force[:, 1], "N", "force y (heave direction, lift)"),
            "F_z": var(force[:, 2], "N", "force z (spanwise, side force)"),
            "M_x": var(moment[:, 0], "N m", "moment x about the pivot"),
            "M_y": var(moment[:, 1], "N m", "moment y about the pivot"),
            "M_z": var(moment[:, 2], "N m", "moment z about the pivot"),
            "M_theta": var(-moment[:, 2], "N m", "pitch moment about the pitch axis, nose up"),
            "T": var(thrust, "N", "thrust, -F_x"),
            "P_in": var(power, "W", "hydrodynamic input power, -(F_y hdot + M_theta thetadot)"),
            "P_heave": var(heave_power, "W", "heave actuator power, -F_y hdot"),
            "thetaddot": var(hist["thetaddot"], "rad/s2", "pitch acceleration"),
            "d": var(d, "m", "hydrodynamic centre M_z / F_y, aft of the pitch axis"),
            "mu_kutta": var(hist["mu_kutta"], "m2/s", "bound circulation per strip (Kutta strip doublet)", ("t", "z")),
        },
        coords={"t": ("t", hist["t"], {"units": "s", "long_name": "time"}),
                "z": ("z", z_mid, {"units": "m", "long_name": "strip mid-span position"})},
        attrs={"tbem_version": __version__, "case": json.dumps(sim.case.to_dict())},
    )
    law = sim.pitch_law
    if law.name == "passive":
        ds["P_spring"] = var(law.stiffness * hist["theta"] * hist["thetadot"], "W", "spring power K theta thetadot")
        ds["P_damper"] = var(law.damping * hist["thetadot"] ** 2, "W", "damper power C thetadot^2 (dissipated)")
    return ds
