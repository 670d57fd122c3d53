"""Performance figures and time histories of a flapping run (paper eq. 3; docs/method.md §9).

Definitions (SI; forces on the wing by the fluid, frame A):

* thrust T = -F_x; hydrodynamic input power P_in = -(F_y hdot + M_theta thetadot), M_theta the
  nose-up moment about the pitch axis; heave power -F_y hdot;
* the summary's eta is on the power the pitch law declares (:attr:`PitchLaw.power_definition`:
  the hydrodynamic power when the pitch is driven, the heave power when it is free);
* means <.> over whole periods: the last period; the periodicity error is the relative change
  of <T> between the last two periods;
* C_T = <T> / (rho U² S / 2) and C_P = <P_in> / (rho U³ S / 2) on the swept area S = s 2 h0
  (paper eq. 3), eta = <T> U / <P_in> = C_T / C_P; chord-based C_T,c = <T> / (rho U² s c / 2);
* hydrodynamic centre d(t) = M_z / F_y, chordwise, relative to the pitch axis (paper Fig. 2),
  masked where |F_y| is below 1% of its largest value (there the ratio is meaningless).
"""

from __future__ import annotations

import json
import math

import numpy as np

from tbem._version import __version__
from tbem.accuracy import (
    CHORDWISE_DEFAULT_CASE,
    CHORDWISE_LIMIT_DISTANCE,
    CHORDWISE_PASSIVE_CASE,
    COARSE_CHORDWISE,
    CONVERGED_CHORDWISE,
    DEFAULT_CHORDWISE,
)
from tbem.forces import step_thrust
from tbem.kernels.backend import current_arch

#: Where |F_y| is below this fraction of max |F_y|, d(t) = M_z / F_y is masked (NaN).
CENTRE_MASK_FRACTION = 0.01
#: Period-to-period change of <T> above which a summary warns that the run is not periodic.
PERIODICITY_TOLERANCE = 0.01


def thrust_and_power(history: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-step thrust T [N], hydrodynamic input power -(F_y hdot + M_theta thetadot) [W] and the
    heave-actuator power -F_y hdot [W] from a Simulation history, each with the impulses of the
    pitch rate's jumps in the step spread over it (``impulse_*``; docs/method.md §8.2)."""
    force = history["force"]
    thrust = step_thrust(history)
    heave_power = -force[:, 1] * history["hdot"] + history["impulse_heave_power"]
    power = heave_power - history["pitch_moment"] * history["thetadot"] + history["impulse_pitch_power"]
    return thrust, power, heave_power


def hydrodynamic_centre(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """d(t) = M_z / F_y [m], NaN where |F_y| < CENTRE_MASK_FRACTION max |F_y| (paper Fig. 2)."""
    fy = force[:, 1]
    scale = np.max(np.abs(fy)) if fy.size else 0.0
    ok = np.abs(fy) > CENTRE_MASK_FRACTION * scale
    d = np.full(fy.shape, np.nan)
    d[ok] = moment[ok, 2] / fy[ok]
    return d


def period_mean(values: np.ndarray, steps_per_period: int, period: int, schedule=None) -> float:
    """Mean of a per-step series over period ``period`` (0-based; negative counts from the end):
    the sample mean, or with a non-uniform ``schedule`` (:class:`tbem.schedule.TimeSchedule`) the
    time mean."""
    n_periods = values.shape[0] // steps_per_period
    p = period % n_periods
    if schedule is not None and not schedule.uniform:
        return float(schedule.period_mean(values, p * steps_per_period, (p + 1) * steps_per_period))
    return float(np.mean(values[p * steps_per_period:(p + 1) * steps_per_period], axis=0))


def _ratio(a: float, b: float) -> float:
    return a / b if b != 0 else float("nan")


def wake_evaluations(evaluator) -> dict:
    """Which wake evaluator ran how often: {"direct": n, "tree": m} for "auto", else {name: None}."""
    calls = getattr(evaluator, "calls", None)
    return dict(calls) if calls is not None else {evaluator.name: None}


def summary(sim) -> dict:
    """Performance summary of a finished :class:`tbem.unsteady.Simulation` (JSON-ready)."""
    case, law = sim.case, sim.pitch_law
    nsp = sim.steps_per_period  # samples a period (more than steps_per_period with dwell refinement)
    schedule = sim.schedule
    periods = sim.n // nsp
    if periods < 1:
        raise ValueError("a summary needs at least one whole period")
    hist = {k: v[: periods * nsp] for k, v in sim.history.items()}
    thrust, power_hydro, power_heave = thrust_and_power(hist)
    power = power_hydro if law.actuated else power_heave
    U, rho = case.flow.speed, case.flow.density
    s, c, h0 = case.wing.span, case.wing.chord, case.heave.amplitude
    swept = s * 2.0 * h0
    t_mean = period_mean(thrust, nsp, -1, schedule)
    p_mean = period_mean(power, nsp, -1, schedule)
    last = slice((periods - 1) * nsp, periods * nsp)
    if schedule.uniform:
        f_mean = (hist["force"] + hist["impulse_force"])[last].mean(axis=0)  # the switch impulses included
    else:
        f_mean = schedule.period_mean(hist["force"] + hist["impulse_force"], last.start, last.stop)
    periodicity = None
    if periods >= 2:
        t_prev = period_mean(thrust, nsp, -2, schedule)
        periodicity = abs(t_mean - t_prev) / max(abs(t_mean), 1e-300)
    qs = 0.5 * rho * U**2
    ph_mean = period_mean(power_hydro, nsp, -1, schedule)
    pv_mean = period_mean(power_heave, nsp, -1, schedule)
    theta = hist["theta"][last]
    pitch = {**law.describe(), "theta_amplitude_deg": float(np.degrees(0.5 * (theta.max() - theta.min()))),
             **law.summary_fields(hist, last, case=case, added_inertia=sim.added_inertia())}
    if law.implicit:
        iterations = hist["coupling_iterations"][nsp:] if periods > 1 else hist["coupling_iterations"][1:]
        pitch["coupling_iterations_mean"] = float(np.mean(iterations)) if iterations.size else 1.0
        pitch["coupling_iterations_max"] = int(np.max(iterations)) if iterations.size else 1
    out = {
        "tbem_version": __version__,
        "case": case.to_dict(),
        "heave": sim.heave.describe(),
        "C_T": t_mean / (qs * swept),
        "C_P": p_mean / (qs * U * swept),
        "eta": _ratio(t_mean * U, p_mean),
        "C_T_chord": t_mean / (qs * s * c),
        "C_P_chord": p_mean / (qs * U * s * c),
        "thrust_mean": t_mean,
        "power_mean": p_mean,
        "eta_definition": law.power_definition,
        "C_P_hydro": ph_mean / (qs * U * swept),
        "eta_hydro": _ratio(t_mean * U, ph_mean),
        "C_P_heave": pv_mean / (qs * U * swept),
        "eta_heave": _ratio(t_mean * U, pv_mean),
        "pitch": pitch,
        "max_abs_alpha_deg": float(np.degrees(np.max(np.abs(hist["alpha"][last])))),
        "lift_mean": float(f_mean[1]),
        "side_force_mean": float(f_mean[2]),
        "C_L_mean": float(f_mean[1]) / (qs * s * c),
        "periods_run": periods,
        "periods_averaged": [periods],
        "periodicity_error": periodicity,
        "period_mean_thrust": [float(x) for x in sim.period_thrusts()],
        "core_radius": case.core_radius,
        "core_model": case.core_model,
        "near_wake_length": case.near_wake_length,
        "near_wake_steps": sim.near_wake_steps,
        "free_wake_length": None if math.isinf(case.free_wake_length) else case.free_wake_length,
        "free_wake_steps": sim.free_wake_steps,
        "wake_resolution": case.numerics.wake_resolution,
        "mid_span_symmetry": case.numerics.mid_span_symmetry,
        "solved_half_span": sim.symmetric,
        "fast_wake": case.numerics.fast_wake,
        "fast_wake_opening_ratio": case.fast_wake_opening_ratio,
        "arch": current_arch() if sim.kernels.__name__.endswith("influence") else "numpy",
        "wake_evaluations": wake_evaluations(sim.wake_evaluator),
        "strouhal": case.strouhal,
        "reduced_frequency": case.reduced_frequency,
        "frequency": case.frequency,
        "swept_area": swept,
        "panels": sim.panels_body.num_panels,
        "wake_panels": sim.wake.num_rows * sim.num_strips,
        "steps": sim.n,
        "steps_a_period": sim.steps_per_period,  # the samples a period: more than steps_per_period when refined
        "seconds_setup": sim.setup_seconds,
        "seconds_steps": float(np.sum(sim.step_seconds[: sim.n])),
        # The step a checkpoint restored the run at (its seconds_steps include the first part's), or None.
        "resumed_from_step": getattr(sim, "resumed_from_step", None),
        "seconds_per_step_last_period": float(np.mean(sim.step_seconds[last])),
        "notes": {
            "eta": "T U / P_in, means over the last period; P_in per eta_definition",
            "C_T": "on the swept area S = s * 2 h0 (paper eq. 3)",
        },
    }
    out["warnings"] = accuracy_warnings(case, law) + physical_warnings(out)
    return out


def accuracy_warnings(case, law) -> list[str]:
    """Known accuracy limits of this discretisation, stated next to the numbers they affect; the
    measured figures come from :mod:`tbem.accuracy`."""
    out = []
    nc = case.numerics.chordwise
    defaults = (f"the default numerics (chordwise {DEFAULT_CHORDWISE}, spanwise 32, 80 steps a period) are within "
                "2% of converged on the default case")
    if nc <= COARSE_CHORDWISE:
        out.append(f"chordwise = {nc} panels per side: the pressure-integrated thrust is over-predicted on coarse "
                   f"chordwise meshes (measured {CHORDWISE_PASSIVE_CASE.quote()}), so C_T and eta are screening "
                   f"values; {defaults}, and `tbem converge` gives an error bar")
    elif nc < CONVERGED_CHORDWISE:
        out.append(f"chordwise = {nc} panels per side: C_T and eta still change by more than 2% under chordwise "
                   f"refinement (measured {CHORDWISE_DEFAULT_CASE.quote()}); {defaults}, and `tbem converge` gives "
                   "an error bar")
    elif nc < DEFAULT_CHORDWISE:
        rung = max(k for k in CHORDWISE_LIMIT_DISTANCE if k <= nc)
        d_thrust, d_eta = CHORDWISE_LIMIT_DISTANCE[rung]
        out.append(f"chordwise = {nc} panels per side: on the default case C_T and eta at {rung} per side are "
                   f"{100 * d_thrust:.1f}% and {100 * d_eta:.1f}% above their chordwise limit (the chordwise "
                   f"error is first order); {defaults}")
    return out + law.warnings(case)


def physical_warnings(summary: dict) -> list[str]:
    """Results that no propulsor can deliver, or that are not yet periodic, said plainly."""
    out = []
    if not summary["power_mean"] > 0:
        out.append(f"the mean input power is {summary['power_mean']:.4g} W (not positive): the wing extracts energy "
                   "from the flow in this motion, so eta is not a propulsive efficiency")
    elif summary["eta"] > 1:
        out.append(f"eta = {summary['eta']:.4g} > 1 is not physical: the run is not converged (mesh, time step or "
                   "periodicity), or the power definition leaves out work done on the wing")
    per = summary["periodicity_error"]
    if per is None:
        out.append("one period only: periodicity cannot be checked, and the first period carries the start-up "
                   "transient; run >= 3 periods")
    elif per > PERIODICITY_TOLERANCE:
        out.append(f"the mean thrust still changes by {100 * per:.2f}% between the last two periods (> "
                   f"{100 * PERIODICITY_TOLERANCE:g}%): not periodic yet, run more periods")
    return out


def wake_attributes(sim) -> dict:
    """The scalars wake.nc carries beside its arrays, so that the wake diagnostics need no case
    parsing: density, speed, chord, span, heave amplitude, frequency, step, core radius."""
    case = sim.case
    return {"density": float(case.flow.density), "speed": float(case.flow.speed), "chord": float(case.wing.chord),
            "span": float(case.wing.span), "heave_amplitude": float(case.heave.amplitude),
            # dt: the shortest step, steps_per_period: the samples a period (the base step and
            # numerics.steps_per_period on a uniform schedule; tbem.schedule).
            "frequency": float(case.frequency), "dt": float(np.min(sim.schedule.steps)),
            "steps_per_period": int(sim.steps_per_period), "core_radius": float(case.core_radius),
            "core_model": case.core_model, "near_wake_length": float(case.near_wake_length),
            "free_wake_length": float(case.free_wake_length),
            "fast_wake": case.numerics.fast_wake, "fast_wake_opening_ratio": case.fast_wake_opening_ratio,
            "wake": case.numerics.wake, "pitch_law": case.pitch.law,
            "units": "SI: density kg/m3, speed m/s, chord span heave_amplitude core_radius near_wake_length free_wake_length m (inf: unlimited), frequency Hz, dt s"}


def history_dataset(sim):
    """Time histories as an xarray.Dataset with units and long names (written to history.nc)."""
    import xarray as xr

    n = sim.n
    hist = {k: v[:n] for k, v in sim.history.items()}
    thrust, power, heave_power = thrust_and_power(hist)
    force, moment = hist["force"], hist["moment"]
    z_mid = 0.5 * (sim.te_body[1:, 2] + sim.te_body[:-1, 2])

    def var(values, units, long_name, dims=("t",)):
        return xr.Variable(dims, values, {"units": units, "long_name": long_name})

    ds = xr.Dataset(
        {
            "h": var(hist["h"], "m", "heave"),
            "hdot": var(hist["hdot"], "m/s", "heave velocity"),
            "theta": var(hist["theta"], "rad", "pitch angle, nose up"),
            "thetadot": var(hist["thetadot"], "rad/s", "pitch rate"),
            "thetaddot": var(hist["thetaddot"], "rad/s2", "pitch acceleration"),
            "alpha": var(hist["alpha"], "rad", "angle of attack at the pivot, theta - atan(hdot/U) (eq. 1)"),
            "F_x": var(force[:, 0], "N", "force x (streamwise)"),
            "F_y": var(force[:, 1], "N", "force y (heave direction, lift)"),
            "F_z": var(force[:, 2], "N", "force z (spanwise, side force)"),
            "M_x": var(moment[:, 0], "N m", "moment x about the pivot"),
            "M_y": var(moment[:, 1], "N m", "moment y about the pivot"),
            "M_z": var(moment[:, 2], "N m", "moment z about the pivot"),
            "M_theta": var(hist["pitch_moment"], "N m", "pitch moment about the pitch axis, nose up"),
            "T": var(thrust, "N", "thrust, -F_x (plus impulse_F_x)"),
            "P_in": var(power, "W", "hydrodynamic input power, -(F_y hdot + M_theta thetadot) (plus the impulses' powers)"),
            "P_heave": var(heave_power, "W", "heave actuator power, -F_y hdot (plus impulse_P_heave)"),
            "P_pitch": var(power - heave_power, "W", "pitch actuator power, -M_theta thetadot (plus impulse_P_pitch)"),
            # The impulsive loads of the pitch rate's jumps (the active law's switches), counted
            # exactly and spread over the step that holds them (docs/method.md §8.2); zero elsewhere.
            "impulse_F_x": var(hist["impulse_force"][:, 0], "N", "force impulse x of the pitch-rate jumps in the step, / the sample's time weight (dt when uniform)"),
            "impulse_F_y": var(hist["impulse_force"][:, 1], "N", "force impulse y of the pitch-rate jumps in the step, / the sample's time weight (dt when uniform)"),
            "impulse_M_theta": var(hist["impulse_pitch_moment"], "N m",
                                   "nose-up moment impulse of the pitch-rate jumps in the step, / the sample's time weight (dt when uniform)"),
            "impulse_P_heave": var(hist["impulse_heave_power"], "W", "heave work of those impulses, -J_y hdot, / the sample's time weight"),
            "impulse_P_pitch": var(hist["impulse_pitch_power"], "W",
                                   "pitch work of those impulses, -J_theta (thetadot- + thetadot+) / 2, / the sample's time weight"),
            "rate_jumps": var(hist["rate_jumps"], "1", "pitch-rate jumps in (t - dt, t]"),
            "d": var(hydrodynamic_centre(force, moment), "m",
                     f"hydrodynamic centre M_z / F_y, aft of the pitch axis (NaN where |F_y| < "
                     f"{CENTRE_MASK_FRACTION:g} max |F_y|)"),
            "mu_kutta": var(hist["mu_kutta"], "m2/s", "bound circulation per strip, mu_K = mu_upperTE - mu_lowerTE", ("t", "z")),
            # A refined schedule's samples are not equally spaced: its means over a period weigh
            # each by this (tbem.schedule); on a uniform one it is dt for every sample.
            "time_weight": var(sim.schedule.weights[:n], "s",
                               "the sample's weight in the time means over a period, (h_(n-1) + h_n) / 2"),
        },
        coords={"t": ("t", hist["t"], {"units": "s", "long_name": "time"}),
                "z": ("z", z_mid, {"units": "m", "long_name": "strip mid-span position"})},
        attrs={"tbem_version": __version__, "case": json.dumps(sim.case.to_dict()),
               "heave": json.dumps(sim.heave.describe()), "eta_definition": sim.pitch_law.power_definition,
               "steps_a_period": int(sim.steps_per_period)},
    )
    for name, (values, units, long_name) in sim.pitch_law.history_variables(hist).items():
        ds[name] = var(values, units, long_name)
    return ds
