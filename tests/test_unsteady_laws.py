"""The solver driven by the other pitch laws and by a heave series (small, fast cases)."""

import math

import numpy as np
import pytest

from tbem.config import Case, load_case
from tbem.pitch_laws import PITCH_LAWS
from tbem.results import summary
from tbem.unsteady import Simulation

NUMERICS = {"chordwise": 6, "spanwise": 6, "steps_per_period": 24, "periods": 2, "wake": "prescribed"}


def test_active_law_in_the_solver():
    """The solver poses the body with the law's state at every step (the law's own properties are
    tested in test_pitch_laws.py), and eta is on the whole hydrodynamic power, the switches'
    impulses included."""
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0}, "numerics": NUMERICS})
    sim = Simulation(case)
    sim.run()
    states = [sim.pitch_law.at(t) for t in sim.history["t"]]
    # to round-off: the solver reaches t_n+1 as t_n + dt
    np.testing.assert_allclose(sim.history["theta"], [p.theta for p in states], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.history["thetadot"], [p.thetadot for p in states], rtol=0, atol=1e-12)
    s = summary(sim)
    # The actively driven pitch: eta on the whole hydrodynamic power, written out here from the
    # raw force and moment histories (paper eq. 3; M_theta = -M_z nose up) and the impulses.
    last = slice(24, 48)
    f, m, h = sim.history["force"][last], sim.history["moment"][last], sim.history
    power = (-(f[:, 1] * h["hdot"][last] + (-m[:, 2]) * h["thetadot"][last])
             + h["impulse_heave_power"][last] + h["impulse_pitch_power"][last])
    thrust = -f[:, 0] - h["impulse_force"][last, 0]
    assert s["eta"] == pytest.approx(np.mean(thrust) * case.flow.speed / np.mean(power), rel=1e-12)
    assert s["eta_definition"].startswith("hydrodynamic")
    # Four switches a period, each counted once, in the step whose interval holds it.
    assert h["rate_jumps"][last].sum() == 4 and h["rate_jumps"].sum() == 8


def test_switch_impulses_are_the_added_inertia_and_do_no_net_pitch_work():
    """At a switch (theta = 0) the moment impulse is -I_a d theta' (I_a the BEM added inertia,
    docs/method.md §7), the thrust impulse vanishes by the section's symmetry, and the pitch work of
    a switch on and the next switch off cancel: I_a [theta'²] / 2 each, of opposite signs."""
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0}, "numerics": NUMERICS})
    sim = Simulation(case)
    sim.run()
    h, dt = sim.history, sim.dt
    steps = np.flatnonzero(h["rate_jumps"])
    jumps = [j for n in steps for j in sim.pitch_law.rate_jumps((n - 1) * dt, n * dt)]
    sizes = np.array([j.size for j in jumps])
    np.testing.assert_allclose(h["impulse_pitch_moment"][steps] * dt, -sim.added_inertia() * sizes, rtol=1e-12)
    assert np.max(np.abs(h["impulse_force"][steps, 0])) < 1e-9 * np.max(np.abs(h["impulse_force"][steps, 1]))
    work = h["impulse_pitch_power"][steps] * dt
    np.testing.assert_allclose(work, [0.5 * sim.added_inertia() * (j.after**2 - j.before**2) for j in jumps], rtol=1e-12)
    assert abs(work.sum()) < 1e-12 * np.abs(work).sum()


def passive_summary(steps_per_period, periods=3):
    case = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0},
                           "numerics": {**NUMERICS, "steps_per_period": steps_per_period, "periods": periods}})
    sim = Simulation(case)
    sim.run()
    return {**summary(sim), "_sim": sim}


def test_passive_summary_reports_both_powers_and_the_structure():
    s = passive_summary(40)
    # Only the heave is actuated: eta on -F_y hdot alone, written out from the raw histories.
    sim = s["_sim"]
    last = slice(80, 120)
    f, h = sim.history["force"][last], sim.history
    assert s["eta"] == pytest.approx(np.mean(-f[:, 0]) * sim.speed / np.mean(-f[:, 1] * h["hdot"][last]), rel=1e-12)
    assert s["eta_definition"].startswith("heave power") and s["eta"] != s["eta_hydro"]
    p = s["pitch"]
    # The structure from the case's own numbers: K = (K/rho) rho, the aluminium shell of t_sh = 0.01 c,
    # critical damping on the structural inertia (paper eq. 5), the BEM added inertia.
    from tbem.structure import shell_properties

    case = sim.case
    rho, U, c, span = case.flow.density, case.flow.speed, case.wing.chord, case.wing.span
    K = 4.0 * rho
    shell = shell_properties(case.wing.section, c, span, 0.01 * c, case.wing.pitch_axis)
    I, I_a = shell.inertia, sim.added_inertia()
    assert p["added_inertia_bem"] == pytest.approx(I_a, rel=1e-12)
    assert p["shell_mass"] == pytest.approx(shell.mass, rel=1e-12)
    assert p["K_star"] == pytest.approx(K / (rho * U**2 * c**2 * span), rel=1e-12)
    assert p["I_star"] == pytest.approx(I / (rho * c**4 * span), rel=1e-12)
    assert p["omega_n_over_omega"] == pytest.approx(np.sqrt(K / (I + I_a)) / (2 * np.pi * case.frequency), rel=1e-12)
    # Critically damped in air (zeta = 1 on I), underdamped in water: zeta_water = sqrt(I / (I + I_a)).
    assert p["damping_ratio_in_water"] == pytest.approx(np.sqrt(I / (I + I_a)), rel=1e-12)
    assert abs(p["spring_power_mean"]) < 1e-3 * p["damper_power_mean"]  # periodic: <K theta thetadot> = 0
    # The pitch-energy balance of the strong coupling, <M_theta thetadot> = <C thetadot²> + <K theta thetadot>
    # (the inertia's mean work vanishes over a period): measured 1.5e-5 relative at 40 steps.
    assert p["pitch_power_mean"] == pytest.approx(p["damper_power_mean"] + p["spring_power_mean"], rel=1e-4)


def test_heave_series_reproduces_the_sinusoid(tmp_path):
    base = Case.from_dict({"numerics": NUMERICS})
    f = base.frequency
    t = np.linspace(0.0, 2.2 / f, 800)
    (tmp_path / "heave.csv").write_text("t,h\n" + "\n".join(f"{a:.15g},{math.sin(2 * math.pi * f * a):.15g}" for a in t))
    (tmp_path / "case.toml").write_text(
        f'[heave]\nseries = "heave.csv"\nperiod = {1 / f!r}\namplitude = 1.0\n'
        "[numerics]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in NUMERICS.items()))
    series_case = load_case(tmp_path / "case.toml")
    a, b = Simulation(base), Simulation(series_case)
    a.run()
    b.run()
    np.testing.assert_allclose(b.history["force"], a.history["force"], rtol=0, atol=1e-6 * np.abs(a.history["force"]).max())


@pytest.mark.parametrize("pitch", [{"law": "active", "a_max_deg": 7.0},
                                   {"law": "passive", "stiffness_over_density": 4.0}])
def test_active_and_passive_laws_run_on_a_heave_series(tmp_path, pitch):
    """An irregular 'bow motion' (two incommensurate sinusoids) drives both dynamic laws unchanged."""
    period = 1.0 / Case().frequency
    t = np.linspace(0.0, 2.2 * period, 1200)
    h = 0.7 * np.sin(2 * np.pi * t / period) + 0.3 * np.sin(2 * np.pi * 1.37 * t / period + 0.4)
    (tmp_path / "bow.csv").write_text("t,h\n" + "\n".join(f"{a:.17g},{b:.17g}" for a, b in zip(t, h)))
    case = Case.from_dict({"heave": {"series": str(tmp_path / "bow.csv"), "period": period, "amplitude": 1.0},
                           "pitch": pitch, "numerics": {**NUMERICS, "steps_per_period": 40}})
    sim = Simulation(case)
    sim.run()
    np.testing.assert_allclose(sim.history["h"], np.interp(sim.history["t"], t, h), atol=1e-4)
    s = summary(sim)
    if pitch["law"] == "active":  # the law follows the series' own heave rate
        np.testing.assert_allclose(sim.history["theta"], [sim.pitch_law.at(t).theta for t in sim.history["t"]],
                                   rtol=0, atol=1e-12)
        assert s["C_P_hydro"] > s["C_P_heave"]  # the driven pitch works against the quarter-chord damping
    else:  # strong coupling under an irregular heave: the equation of motion holds at every step
        law, h = sim.pitch_law, sim.history
        residual = law.inertia * h["thetaddot"] + law.damping * h["thetadot"] + law.stiffness * h["theta"] - h["pitch_moment"]
        assert np.max(np.abs(residual[1:])) < 1e-6 * np.max(np.abs(h["pitch_moment"]))


@pytest.mark.parametrize("name", sorted(PITCH_LAWS))
def test_every_registered_law_runs_and_declares_its_outputs(name):
    """The registry drives the solver and the outputs alike: each law's example runs, and the
    summary's eta is on the power the law declares, with the law's own fields and history series."""
    from tbem.results import history_dataset

    law = PITCH_LAWS[name]
    sim = Simulation(Case.from_dict({"pitch": law.example, "numerics": NUMERICS}))
    sim.run()
    s = summary(sim)
    assert s["pitch"]["law"] == name and s["eta_definition"] == sim.pitch_law.power_definition
    expected = s["eta_hydro"] if law.actuated else s["eta_heave"]
    assert s["eta"] == expected
    ds = history_dataset(sim)
    for variable in sim.pitch_law.history_variables(sim.history):
        assert variable in ds and ds[variable].attrs["units"]


def test_a_new_law_is_one_class():
    """Adding a pitch law touches one file: a registered class with its keys, checks and motion
    is enough for case files, the solver and the outputs (here a fixed incidence, as a test law)."""
    from tbem.pitch_laws import PitchLaw, PitchState, register
    from tbem.validation import require_real

    @register
    class FixedPitchLaw(PitchLaw):
        name = "fixed-for-test"
        config_keys = ("angle_deg",)
        example = {"law": "fixed-for-test", "angle_deg": 3.0}

        @classmethod
        def resolve(cls, config):
            require_real("pitch.angle_deg", 0.0 if config.angle_deg is None else config.angle_deg,
                         minimum=-45.0, maximum=45.0, unit="deg")
            return {} if config.angle_deg is not None else {"angle_deg": 0.0}

        @classmethod
        def from_case(cls, case, heave):
            law = cls()
            law.angle = math.radians(case.pitch.angle_deg)
            return law

        def at(self, t):
            return PitchState(self.angle, 0.0, 0.0)

    try:
        case = Case.from_dict({"pitch": {"law": "fixed-for-test", "angle_deg": 3.0}, "numerics": NUMERICS})
        assert case.pitch.angle_deg == 3.0 and Case.from_dict(case.to_dict()) == case
        with pytest.raises(Exception, match="angle_deg"):
            Case.from_dict({"pitch": {"law": "harmonic", "angle_deg": 3.0}})
        sim = Simulation(case)
        sim.run()
        s = summary(sim)
        assert s["pitch"]["law"] == "fixed-for-test" and s["eta"] == s["eta_hydro"]
        np.testing.assert_allclose(sim.history["theta"], math.radians(3.0))
    finally:
        PITCH_LAWS.pop("fixed-for-test")


def active_pitch_power(steps_per_period, periods=2, **pitch):
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0, **pitch},
                           "numerics": {**NUMERICS, "chordwise": 8, "spanwise": 4,
                                        "steps_per_period": steps_per_period, "periods": periods}})
    sim = Simulation(case)
    sim.run()
    s = summary(sim)
    return s["power_mean"] * (1.0 - s["C_P_heave"] / s["C_P_hydro"]), s


def test_active_law_converges_in_the_time_step():
    """With the switch impulses counted and the jumps of mu_K shed at their instants, the literal
    law's C_T, eta and pitch power converge in the step: each change at most 0.6 of the one before.

    Measured on this case (N_c 8, N_s 4, prescribed wake, 2 periods) at 40 / 80 / 160 steps a period:
    C_T 0.269889 / 0.270534 / 0.270783 (ratio 0.39), eta_hydro 1.18099 / 1.18419 / 1.18415 (-0.01),
    pitch power 166.7 / 171.8 / 172.9 W (0.22). With the jumps of mu_K spread over their step's
    linear ramp (tbem 0.2.3) C_T read 0.266405 / 0.269649 / 0.271471, eta 1.17872 / 1.18233 /
    1.18667 (ratio 1.2) and the pitch power 168.6 / 172.4 / 171.0 W (no order): the shed vortex of
    a jump sat up to U dt from where it was shed, by where the switch fell in the step. Differenced
    (tbem <= 0.2.2) the pitch power was 273.0 / 241.4 / 239.4 W, converging to a value 40% too high
    (docs/method.md §8.2, §12.4). eta is above 1 on this mesh: N_c 8 over-predicts the thrust.
    """
    ladder = [active_pitch_power(n) for n in (40, 80, 160)]
    for name, values in (("C_T", [s["C_T"] for _, s in ladder]), ("eta_hydro", [s["eta_hydro"] for _, s in ladder]),
                         ("pitch power", [p for p, _ in ladder])):
        d1, d2 = values[1] - values[0], values[2] - values[1]
        assert abs(d2) <= 0.6 * abs(d1), (name, values)


def test_a_jump_of_the_bound_circulation_is_shed_as_a_step():
    """step_profile: the strength a unit jump of mu_K adds to its panel row is zero at both node
    rows, steps by +1 where the jump was shed, and its means over sub-rows add up to the row's
    mean 1/2 - fraction; in the solver each switch leaves one such row, whose mean is the node
    rows' mean plus d (1/2 - fraction)."""
    from tbem.wake import step_profile

    for fraction in (0.0, 0.17, 0.5, 0.83, 1.0):
        assert step_profile(0.0, 1.0, fraction) == pytest.approx(0.5 - fraction, abs=1e-15)
        edges = np.linspace(0.0, 1.0, 401)
        parts = step_profile(edges[:-1], edges[1:], fraction)
        assert np.sum(parts * np.diff(edges)) == pytest.approx(0.5 - fraction, abs=1e-14)
        mid = 0.5 * (edges[1:] + edges[:-1])
        exact = (1.0 - mid) - (mid < fraction)
        away = np.abs(mid - fraction) > 0.01
        np.testing.assert_allclose(parts[away], exact[away], rtol=0, atol=1e-12)
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0}, "numerics": NUMERICS})
    sim = Simulation(case)
    sim.run()
    wake = sim.wake
    assert len(wake.steps) == 8 == sim.history["rate_jumps"].sum()  # one row a switch, 4 a period
    mu_theta = sim.unit_rate_potential()
    for row, steps in wake.steps.items():
        (jump, fraction), = steps
        # Row k is released by step k + 1 (step 0 only places the first node row): its jump lies in (t_k, t_k+1].
        (law_jump,) = sim.pitch_law.rate_jumps(row * sim.dt, (row + 1) * sim.dt)
        assert fraction == pytest.approx((law_jump.t - row * sim.dt) / sim.dt, abs=1e-12)
        np.testing.assert_allclose(jump, (mu_theta[sim.upper] - mu_theta[sim.lower]) * law_jump.size, rtol=1e-12)
        mean = 0.5 * (wake.node_mu[row] + wake.node_mu[row + 1]) + jump * (0.5 - fraction)
        np.testing.assert_allclose(wake.mu[row], mean, rtol=1e-12)


@pytest.mark.slow
def test_smoothed_switch_tends_to_the_counted_literal_law():
    """The smoothed switch (no impulse at all, theta' C¹) converges, as its width delta falls, to the
    literal law with its switch impulses counted (docs/method.md §12.4).

    Measured on this case: literal 172.9 W (160 steps a period; 171.0 W before the jumps of mu_K
    were shed at their instants); delta = 2° at 640 steps 164.3 W, delta = 1° at 1280 steps 168.5 W
    (each step fine enough to resolve its ramp, 2 delta / beta', several times over). The smoothed
    values fall at first order in delta: extrapolated to delta = 0, 2 x 168.5 - 164.3 = 172.7 W, 0.1%
    from the literal law. The differenced literal law gave 239.4 W, 40% above.
    """
    literal, _ = active_pitch_power(160)
    wide, _ = active_pitch_power(640, switch_width_deg=2.0)
    narrow, _ = active_pitch_power(1280, switch_width_deg=1.0)
    assert abs(wide - literal) < 0.06 * literal
    assert abs(narrow - literal) < abs(wide - literal)  # converging as delta falls
    assert abs((2.0 * narrow - wide) - literal) < 0.01 * literal  # first order in delta, to the literal law
