"""Step schedules refined around the active law's dwells (tbem.schedule), and the variable-step
forms of BDF2 and AB2 they need: their exactness on polynomials, the schedule's structure, and
that refining only near the dwells recovers the fine uniform step's answer."""

import math
from pathlib import Path

import numpy as np
import pytest

from tbem.config import Case, HeaveConfig, NumericsConfig, PitchConfig, WingConfig
from tbem.heave import SinusoidalHeave
from tbem.pitch_laws import ActivePitchLaw
from tbem.schedule import GUARD, dwell_schedule, uniform_schedule
from tbem.timediff import backward_derivative
from tbem.validation import InputError
from tbem.wake import Wake


@pytest.mark.parametrize("ratio", [0.5, 1.0, 2.0, 0.25])
def test_variable_step_bdf2_is_exact_on_quadratics(ratio):
    """f = 1 + 3 t - 2 t²: BDF2 on steps h_1 = t_n - t_{n-1}, h_2 = ratio-scaled, is exact (second
    order), for the uniform formula and the variable-step one alike."""
    h1 = 0.1
    h2 = h1 / ratio
    t = np.array([0.7 - h1 - h2, 0.7 - h1, 0.7])
    f = 1.0 + 3.0 * t - 2.0 * t * t
    exact = 3.0 - 4.0 * t[-1]
    got = backward_derivative(f[2], [f[0], f[1]], h1, h2)
    assert got == pytest.approx(exact, rel=1e-12, abs=1e-12)


def test_variable_step_ab2_is_exact_for_a_velocity_linear_in_time():
    """A node moving with u(t) = a + b t: AB2 extrapolates u linearly over the step, so on any
    sequence of steps (ratios 1/2 and 2 included) it lands where the integral puts it."""
    a, b = np.array([1.0, -0.5, 0.2]), np.array([0.3, 2.0, -1.0])
    steps = [0.2, 0.2, 0.1, 0.05, 0.05, 0.1, 0.2]
    wake = Wake(4, 1)
    # A row at x(0) = 0 whose last move, over h = 0.2, started at t = -0.2.
    wake.release(np.zeros((2, 3)), np.broadcast_to(a - 0.2 * b, (2, 3)), np.zeros(1), 0.0)
    t, previous = 0.0, 0.2
    for h in steps:
        wake.convect(np.broadcast_to(a + b * t, (1, 2, 3)).copy(), h, previous)
        t, previous = t + h, h
    exact = a * t + 0.5 * b * t * t
    np.testing.assert_allclose(wake.nodes[0, 0], exact, rtol=1e-13, atol=1e-14)


def test_the_differencing_restarted_at_a_kink_is_exact_for_a_broken_line():
    """A slope that jumps from -1 to 3 at t_s = 0.5 inside a step (samples at 0, +-1, ... around it,
    the switch centred: tbem.schedule): BDF2 across the kink errs by -b/4 and +b/4 at the next two
    samples (b = 4 the slope's jump), which is what made the refined ladders' pitch power depend on
    the step (docs/method.md §12.4). Restarted from f(t_s), extrapolated from the two samples before
    it (timediff.extrapolate), both derivatives are exact: f is linear on either side."""
    from tbem.timediff import extrapolate

    def f(t):
        return -t if t <= 0.5 else -0.5 + 3.0 * (t - 0.5)

    h = 1.0
    across = [backward_derivative(f(t), [f(t - 2 * h), f(t - h)], h) for t in (1.0, 2.0)]
    assert across == pytest.approx([3.0 - 1.0, 3.0 + 1.0])
    f_s = extrapolate([f(-1.0), f(0.0)], h, 0.5)
    assert f_s == pytest.approx(f(0.5), abs=1e-15)
    assert backward_derivative(f(1.0), [f_s], 0.5) == pytest.approx(3.0, abs=1e-14)
    assert backward_derivative(f(2.0), [f_s, f(1.0)], h, 0.5) == pytest.approx(3.0, abs=1e-14)


def test_uniform_schedule_is_the_old_one_bitwise():
    dt = 1.0 / (0.15 * 40)
    s = uniform_schedule(dt, 40, 3)
    n = np.arange(120)
    assert s.uniform and s.per_period == 40
    assert all(s.times[k] == k * dt for k in n)  # t_n = n dt as the loop used to form it
    assert np.all(s.steps == dt) and np.all(s.weights == dt)


def _law(a_deg=7.0, st=0.3):
    U, h0 = 1.0, 1.0
    f = st * U / (2.0 * h0)
    return ActivePitchLaw(math.radians(a_deg), SinusoidalHeave(h0, f), U), 1.0 / f


@pytest.mark.parametrize("m", [2, 4, 8])
def test_dwell_schedule_structure(m):
    """A = 7 deg, St 0.3 at 40 base steps (the dwell spans 1.7 of them): the period is kept, neighbouring
    steps differ by at most a factor 2 (cyclically), every period repeats the first, each dwell and a
    base step on either side of it are covered by steps within [1/2, 3/2] of dt / m, each switch lies
    at the middle of a step of exactly dt / m whose neighbours are as long (tbem.schedule.GUARD), and
    the rest is the base step or the dyadic grading into the window."""
    law, period = _law()
    s = dwell_schedule(law, period, 40, 3, m)
    dt = period / 40
    assert not s.uniform and s.refinement == m and s.times.size == 3 * s.per_period
    one = s.steps[: s.per_period]
    assert math.isclose(one.sum(), period, rel_tol=1e-14)
    ratio = one / np.roll(one, 1)
    assert ratio.max() <= 2.0 and ratio.min() >= 0.5
    np.testing.assert_allclose(s.times[s.per_period:2 * s.per_period] - period, s.times[: s.per_period],
                               rtol=0, atol=1e-12 * period)
    assert np.all(np.diff(s.times) > 0)
    np.testing.assert_allclose(np.diff(s.times), s.steps[:-1], rtol=1e-12)
    windows = law.dwells(period, 40)
    assert len(windows) == 2  # one at each heave extreme
    t = s.times[: s.per_period]
    for a, b in windows:
        assert (b - a) / dt == pytest.approx(ActivePitchLaw.dwell_fraction(_case(dwell_refinement=m)) * 40, rel=1e-9)
        near = (t >= a - dt) & (t < b + dt)
        assert np.all((one[near] >= 0.5 * dt / m) & (one[near] <= 1.5 * dt / m))
        for switch in (a, b):
            k = int(np.searchsorted(t, switch)) - 1
            assert (switch - t[k]) / one[k] == pytest.approx(0.5, abs=1e-9)
            # The guards fit where the dwell leaves half a step between them (m >= 4 here; at m = 2
            # the dwell spans 3.4 steps of dt / 2, and only the centring is kept).
            guarded = (b - a) / (dt / m) >= 2 * GUARD + 1.5
            assert guarded == (m >= 4)
            assert np.all(one[k - GUARD * guarded:k + 1 + GUARD * guarded] == dt / m)
    window = (t >= windows[0][0] - period / 40 - dt) & (t < windows[0][1] + period / 40 + dt)
    window |= (t >= windows[1][0] - period / 40 - dt) & (t < windows[1][1] + period / 40 + dt)
    assert set(np.unique(one[~window])) <= {dt / 2 ** k for k in range(int(math.log2(m)) + 1)}
    # The window is fixed in time (tbem.schedule.WINDOW, T/40): at 80 base steps it covers the same
    # stretch, refined at dt / (2 m), so halving the base step halves every step near the dwell too.
    fine = dwell_schedule(law, period, 80, 1, m)
    t80, h80 = fine.times, fine.steps
    for a, b in windows:
        near = (t80 >= a - period / 40) & (t80 < b + period / 40)
        assert np.all((h80[near] >= 0.25 * dt / m) & (h80[near] <= 0.75 * dt / m))
    assert np.count_nonzero(one == dt) >= 40 - 16  # the refinement stays local
    # The trapezoid weights integrate a smooth periodic function to round-off.
    w = s.weights[: s.per_period]
    mean = np.sum(w * np.cos(2 * np.pi * t / period) ** 2) / period
    assert mean == pytest.approx(0.5, abs=2e-3)


def _case(pitch=None, **numerics):
    nm = dict(chordwise=6, spanwise=6, steps_per_period=40, periods=2, wake="prescribed")
    nm.update(numerics)
    return Case(wing=WingConfig(span=4.0, chord=1.0), heave=HeaveConfig(amplitude=1.0, strouhal=0.3),
                pitch=PitchConfig(**(pitch or {"law": "active", "a_max_deg": 7.0})), numerics=NumericsConfig(**nm))


def test_dwell_refinement_input():
    with pytest.raises(InputError, match=r"numerics.dwell_refinement = 3 is not allowed.*power of 2"):
        _case(dwell_refinement=3)
    with pytest.raises(InputError, match="numerics.dwell_refinement"):
        _case(dwell_refinement=32)
    assert "dwell_refinement" not in _case().to_dict()["numerics"]  # old case hashes stay
    assert _case(dwell_refinement=4).to_dict()["numerics"]["dwell_refinement"] == 4


def test_dwell_refinement_needs_a_sinusoidal_heave(tmp_path):
    series = tmp_path / "heave.csv"
    series.write_text("t,h\n" + "".join(f"{a},{np.sin(0.9 * a)}\n" for a in np.linspace(0, 40, 801)))
    data = _case(dwell_refinement=2).to_dict()
    data["heave"] = {"series": str(series), "period": 7.0, "amplitude": 1.0}
    with pytest.raises(InputError, match="dwell_refinement = 2 needs the sinusoidal heave"):
        Case.from_dict(data)


def test_refined_simulation_uses_the_schedule():
    """The solver steps on the schedule's instants, records them, and sheds a row a step; the harmonic
    law (no dwell) keeps the uniform step whatever the refinement."""
    from tbem.unsteady import Simulation

    sim = Simulation(_case(dwell_refinement=4))
    assert sim.num_steps == sim.schedule.times.size > 80 and sim.steps_per_period == sim.schedule.per_period
    sim.run()
    np.testing.assert_array_equal(sim.history["t"], sim.schedule.times)
    assert sim.wake.num_rows == sim.num_steps - 1
    assert np.all(sim.history["rate_jumps"].reshape(2, -1).sum(axis=1) == 4)  # four switches a period
    harmonic = Simulation(_case({"amplitude_deg": 30.0, "phase_deg": 90.0}, dwell_refinement=4))
    assert harmonic.schedule.uniform and harmonic.num_steps == 80


def test_dwell_refinement_auto_resolves_to_the_split_the_dwell_needs():
    """"auto" is a directive: the resolved case holds the smallest power of 2 that puts three steps
    across the dwell (A = 7 deg, St 0.3: 1.7 base steps at 40 a period, so 2; none at 80), and a case
    that needs none keeps the hash of a case without the key."""
    assert _case(dwell_refinement="auto").numerics.dwell_refinement == 2
    at80 = _case(dwell_refinement="auto", steps_per_period=80)
    assert at80.numerics.dwell_refinement is None and at80.to_dict() == _case(steps_per_period=80).to_dict()
    short = _case({"law": "active", "a_max_deg": 4.0}, dwell_refinement="auto", steps_per_period=80)
    assert short.numerics.dwell_refinement == 2  # A = 4 deg: a dwell of 2.4% of a period, 1.9 base steps
    with pytest.raises(InputError, match="numerics.dwell_refinement"):
        _case(dwell_refinement="fine")


def _short_dwell(steps, refinement=None):
    from tbem.results import summary
    from tbem.unsteady import Simulation

    nm = {"chordwise": 8, "spanwise": 4, "steps_per_period": steps, "periods": 2, "wake": "prescribed"}
    if refinement:
        nm["dwell_refinement"] = refinement
    case = Case.from_dict({"wing": {"span": 2.0}, "heave": {"strouhal": 0.6},
                           "pitch": {"law": "active", "a_max_deg": 4.0}, "numerics": nm})
    sim = Simulation(case)
    sim.run()
    return sim, summary(sim)


def test_refining_only_the_dwell_recovers_the_fine_step():
    """St 0.6, A = 4 deg, s/c 2 (a dwell of 1.2% of a period, 0.9 steps at 80 a period; N_c 8, N_s 4,
    prescribed wake, 2 periods). Measured (tbem 0.2.13), C_T / eta: uniform 80 steps 0.27360 / 0.23212,
    9.4% and 12.4% above uniform 320 (0.25002 / 0.20658); 80 base steps with dwell_refinement 4 (126
    steps a period, the dwell 3.8 steps of dt / 4) 0.25454 / 0.21237, 1.8% and 2.8% above. So the
    refinement takes out about four fifths of the uniform step's error for 1.6 times its steps; the
    rest converges with the base step at first order (160 / 320 base steps: 0.25104 / 0.20860, 0.24913
    / 0.20664; docs/method.md §12.4), so 0.3 of the uniform error is the bound, not a tolerance."""
    _, coarse = _short_dwell(80)
    sim, refined = _short_dwell(80, 4)
    _, fine = _short_dwell(320)
    assert sim.steps_per_period == 126
    for key in ("C_T", "eta"):
        assert abs(coarse[key] / fine[key] - 1) > 0.05, key  # the uniform 80 steps miss the dwell
        assert abs(refined[key] - fine[key]) < 0.3 * abs(coarse[key] - fine[key]), (key, refined[key], fine[key])


def test_check_reports_the_refined_schedule(tmp_path, capsys):
    """``tbem check`` counts the refined schedule's steps (memory, wake size) and says where they
    are shorter; "auto" is printed resolved."""
    import json

    from tbem.cli import main

    case = tmp_path / "c.toml"
    case.write_text('[pitch]\nlaw = "active"\na_max_deg = 4.0\n[heave]\nstrouhal = 0.7\n'
                    '[numerics]\nchordwise = 8\nspanwise = 4\nsteps_per_period = 80\nperiods = 2\n'
                    'dwell_refinement = "auto"\n')
    assert main(["check", str(case), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["case"]["numerics"]["dwell_refinement"] == 4
    assert data["steps_a_period"] == 124 and data["steps"] == 248
    # The window's steps are dt / 4, stretched by at most 3/2 or shrunk by at most 1/2 where the
    # switches are centred in theirs (tbem.schedule._centred_steps).
    assert data["dt_s"] / 8 <= data["dt_min_s"] <= data["dt_s"] / 4
    assert main(["check", str(case)]) == 0
    assert "dt / 4 near the active law's dwells, 124 steps a period in all" in capsys.readouterr().out


def test_the_time_ladder_keeps_the_refinement():
    """`tbem converge`'s time ladder halves the base step with the split fixed (a consistent
    refinement of one non-uniform schedule); refined near the dwell, as its file ships it, the paper's
    APC case at 80 base steps a period needs no shift above its floor but the one to 40 (the dwell
    1.7 x 2 steps there), where uniform it refines to 80 / 160 / 320."""
    import dataclasses

    import tbem
    from tbem.convergence import ladder_cases, ladder_levels

    refined = tbem.load_case(Path(__file__).resolve().parents[1] / "studies" / "cases" / "apc_s4_st03_a7.toml")
    assert refined.numerics.dwell_refinement == 2
    uniform = dataclasses.replace(refined, numerics=dataclasses.replace(refined.numerics, dwell_refinement=None))
    assert ladder_levels(uniform, "time") == (0, 1, 2)
    assert ladder_levels(refined, "time") == (-1, 0, 1)
    rungs = ladder_cases(refined, "time")
    assert [c.numerics.steps_per_period for c in rungs] == [40, 80, 160]
    assert all(c.numerics.dwell_refinement == 2 for c in rungs)


def test_a_smoothed_switch_is_refined_too():
    """With switch_width_deg > 0 the law has no rate jumps, but its dwell (and the ramps where theta
    changes fastest, beta <= A + delta) is refined all the same: the schedule is not uniform, and
    its windows are wider than the literal law's by the ramps."""
    from tbem.heave import heave_from_case
    from tbem.schedule import schedule_for

    def schedule(pitch):
        case = _case(pitch, dwell_refinement=4)
        law = ActivePitchLaw.from_case(case, heave_from_case(case, 2 / case.frequency, 1 / (40 * case.frequency)))
        return schedule_for(case, law), law

    literal, law = schedule({"law": "active", "a_max_deg": 7.0})
    smooth, slaw = schedule({"law": "active", "a_max_deg": 7.0, "switch_width_deg": 1.0})
    assert not smooth.uniform and smooth.per_period >= literal.per_period
    period = 1 / _case().frequency
    for (a, b), (c, d) in zip(law.dwells(period, 40), slaw.dwells(period, 40)):
        assert c < a < b < d


@pytest.mark.slow
def test_the_refined_ladder_converges_at_ratios_below_the_issues_bound():
    """The paper's APC s/c 4 case (A = 7 deg, St 0.3) on a prescribed wake at N_c 12, N_s 10, 3 periods,
    dwell_refinement 2 at 40 / 80 / 160 / 320 base steps (52 / 100 / 196 / 384 a period). Measured with
    tbem 0.2.13: C_T 0.13810 / 0.13699 / 0.13655 / 0.13649 (change ratios 0.40, 0.14), eta 0.71304 /
    0.71022 / 0.70867 / 0.70816 (0.55, 0.33). With the switches where the plain dt / m steps put them
    (0.2.12) eta's ratios were -0.14 and 2.5; centred without the restart of the differencing, 0.70
    and 0.80 (docs/method.md §12.4). The bounds are the convergence issue's: each change at most 0.6
    of the one before, and 40 base steps within 2% of the Richardson limit of the finest three."""
    import dataclasses

    from tbem.config import load_case
    from tbem.convergence import richardson
    from tbem.results import summary
    from tbem.unsteady import Simulation

    case = load_case(Path(__file__).resolve().parents[1] / "studies" / "cases" / "apc_s4_st03_a7.toml")
    figures = {"C_T": [], "eta": []}
    for steps in (40, 80, 160, 320):
        numerics = dataclasses.replace(case.numerics, chordwise=12, spanwise=10, periods=3, wake="prescribed",
                                       dwell_refinement=2, steps_per_period=steps)
        sim = Simulation(dataclasses.replace(case, numerics=numerics))
        sim.run()
        s = summary(sim)
        for key in figures:
            figures[key].append(s[key])
    for key, values in figures.items():
        d = [b - a for a, b in zip(values, values[1:])]
        assert all(d[k + 1] * d[k] > 0 and abs(d[k + 1]) <= 0.6 * abs(d[k]) for k in range(2)), (key, values)
        limit = richardson(values[1:]).extrapolated
        assert abs(values[0] / limit - 1) < 0.02, (key, values, limit)
