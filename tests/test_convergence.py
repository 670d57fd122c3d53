"""Richardson error bars (tbem.convergence) and the `tbem converge` command."""

import json
import math

import pytest

from tbem.cli import main
from tbem.config import Case
from tbem.convergence import (ENSEMBLE_PERTURBATION, MAX_ENSEMBLE, converge, ensemble_richardson, ladder_cases,
                              ladder_levels, richardson, under_resolved)
from tbem.validation import InputError


@pytest.mark.parametrize("order", [1.0, 2.0, 1.5])
def test_richardson_recovers_order_and_limit_of_a_power_law(order):
    """f(h) = f0 + a h^p sampled at h = 4, 2, 1 (coarse to fine): p and f0 come back exactly."""
    f0, a = 0.25, 0.013
    values = [f0 + a * h**order for h in (4.0, 2.0, 1.0)]
    e = richardson(values)
    assert e.order == pytest.approx(order, rel=1e-12)
    assert e.extrapolated == pytest.approx(f0, rel=1e-12)
    assert e.error == pytest.approx(a, rel=1e-9)


def test_richardson_claims_no_order_when_the_ladder_does_not_converge():
    e = richardson([0.30, 0.31, 0.33])  # the changes grow
    assert e.order is None and e.extrapolated is None and e.error == pytest.approx(0.02)
    e = richardson([0.30, 0.31, 0.305])  # a sign change
    assert e.order is None and e.error == pytest.approx(0.01)
    e = richardson([0.30, 0.31, 0.31])  # a change, then a stall: not monotone, the change is the error
    assert e.order is None and e.extrapolated is None and e.error == pytest.approx(0.01)


def test_richardson_of_exact_and_non_finite_ladders_and_their_strict_json():
    """A ladder that never changes is exact (order inf, error 0); one with a NaN value has no
    estimate (it is not "converged"); to_dict writes non-finite numbers as null (strict JSON)."""
    exact = richardson([0.3, 0.3, 0.3])
    assert exact.order == math.inf and exact.extrapolated == 0.3 and exact.error == 0.0
    assert exact.to_dict()["order"] is None and exact.to_dict()["extrapolated"] == 0.3
    for values in ([math.nan, 0.3, 0.3], [0.3, math.inf, 0.3], [0.3, 0.3, math.nan]):
        e = richardson(values)
        assert e.order is None and e.extrapolated is None and math.isnan(e.error)
        json.dumps(e.to_dict(), allow_nan=False)  # no NaN or Infinity in it
    zero = richardson([0.5, 0.25, 0.0])  # an error on a zero finest value: relative error inf -> null
    assert zero.relative_error == math.inf and zero.to_dict()["relative_error"] is None
    json.dumps(zero.to_dict(), allow_nan=False)


def test_ladders_coarsen_the_case_and_refuse_what_cannot_be_coarsened():
    case = Case.from_dict({"numerics": {"chordwise": 16, "spanwise": 16, "steps_per_period": 40}})
    assert [c.numerics.steps_per_period for c in ladder_cases(case, "time")] == [10, 20, 40]
    assert [(c.numerics.chordwise, c.numerics.spanwise) for c in ladder_cases(case, "mesh")] == [(4, 4), (8, 8), (16, 16)]
    assert [c.numerics.steps_per_period for c in ladder_cases(case, "time", refine=True)] == [40, 80, 160]
    with pytest.raises(InputError, match="steps_per_period = 20 cannot be coarsened"):
        ladder_cases(Case.from_dict({"numerics": {"steps_per_period": 20}}), "time")
    with pytest.raises(InputError, match="knob"):
        ladder_cases(case, "core")


def test_converge_combines_the_ladders():
    """With a stand-in run whose C_T is first order in dt and second order in the mesh, the error
    estimates are the known remainders."""
    case = Case.from_dict({"numerics": {"chordwise": 16, "spanwise": 16, "steps_per_period": 40}})

    def run(c):
        h_t, h_m = 40 / c.numerics.steps_per_period, 16 / c.numerics.chordwise
        return {"C_T": 0.2 + 0.01 * h_t + 0.004 * h_m**2, "C_P": 0.3, "eta": 0.7}

    out = converge(case, run=run)
    t, m = out["ladders"]["time"]["figures"]["C_T"], out["ladders"]["mesh"]["figures"]["C_T"]
    assert t["order"] == pytest.approx(1.0) and t["error"] == pytest.approx(0.01)
    assert m["order"] == pytest.approx(2.0) and m["error"] == pytest.approx(0.004)
    assert out["figures"]["C_T"]["error_estimate"] == pytest.approx(0.014)
    assert out["figures"]["C_P"]["error_estimate"] == 0.0


def test_cli_converge_writes_convergence_json(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text("[numerics]\nchordwise = 6\nspanwise = 6\nsteps_per_period = 32\nperiods = 1\n"
                    "wake = \"prescribed\"\n")
    out = tmp_path / "conv"
    assert main(["converge", str(case), "--knob", "time", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    stored = json.loads((out / "convergence.json").read_text())
    assert stored["ladders"]["time"]["figures"]["C_T"]["values"] == printed["ladders"]["time"]["figures"]["C_T"]["values"]
    assert [n["steps_per_period"] for n in stored["ladders"]["time"]["numerics"]] == [8, 16, 32]
    assert stored["case"]["numerics"]["chordwise"] == 6 and stored["tbem_version"]
    assert all(math.isfinite(v) for v in stored["ladders"]["time"]["figures"]["eta"]["values"])
    # A second run into the same folder needs --overwrite; a case that cannot be coarsened is exit 2.
    assert main(["converge", str(case), "--knob", "time", "--out", str(out)]) == 2
    case.write_text("[numerics]\nsteps_per_period = 20\n")
    assert main(["converge", str(case), "--knob", "time"]) == 2
    assert "cannot be coarsened" in capsys.readouterr().err


def test_converge_names_the_levels_below_a_resolved_range():
    """A coarse level whose run warns of a limit the finest level does not is listed with its
    warning; a limit every level shares (a coarse chordwise mesh, whatever its number) is not."""
    mesh_note = "chordwise = {} panels per side: screening values"
    dwell = "active pitch at {} steps a period: the dwell is barely resolved"
    summaries = [{"warnings": [mesh_note.format(n)] + ([dwell.format(s)] if s < 80 else [])}
                 for n, s in ((4, 20), (8, 40), (16, 80))]
    flags = under_resolved(summaries)
    assert [f["level"] for f in flags] == [0, 1]
    assert flags[0]["warnings"] == [dwell.format(20)]
    assert under_resolved(summaries[1:]) == [{"level": 0, "warnings": [dwell.format(40)]}]


def test_an_active_time_ladder_starts_at_the_laws_floor_and_refines():
    """Coarsened below 80 steps a period the active law's dwell is under two steps (docs/method.md
    §12.4), so its time ladder starts at 80 and refines; from a finer case it coarsens only down to
    80. The mesh ladder and the other laws coarsen as before, and --refine refines."""
    def active(steps):
        return Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0},
                               "numerics": {"chordwise": 16, "spanwise": 16, "steps_per_period": steps}})

    def steps(c, **kw):
        return [x.numerics.steps_per_period for x in ladder_cases(c, "time", **kw)]

    assert steps(active(80)) == [80, 160, 320] and ladder_levels(active(80), "time") == (0, 1, 2)
    assert steps(active(160)) == [80, 160, 320] and ladder_levels(active(160), "time") == (-1, 0, 1)
    assert steps(active(320)) == [80, 160, 320] and steps(active(640)) == [160, 320, 640]
    assert steps(active(40)) == [10, 20, 40]  # the case itself is below the floor: nothing to gain
    assert steps(active(80), refine=True) == [80, 160, 320]
    assert [x.numerics.chordwise for x in ladder_cases(active(80), "mesh")] == [4, 8, 16]
    assert steps(Case.from_dict({"numerics": {"steps_per_period": 80}})) == [20, 40, 80]

    def run(c):
        return {"C_T": 0.1 + 1.0 / c.numerics.steps_per_period, "C_P": 0.2, "eta": 0.5,
                "warnings": [f"active pitch at {c.numerics.steps_per_period} steps a period: dwell"]
                if c.numerics.steps_per_period < 80 else []}

    out = converge(active(80), knobs=("time",), run=run)
    ladder = out["ladders"]["time"]
    assert ladder["levels"] == [0, 1, 2] and ladder["under_resolved"] == []
    assert [n["steps_per_period"] for n in ladder["numerics"]] == [80, 160, 320]
    assert ladder["figures"]["C_T"]["extrapolated"] == pytest.approx(0.1)


def test_an_ensemble_of_one_member_is_the_plain_analysis():
    values = [0.30, 0.29, 0.2875]
    assert ensemble_richardson([[v] for v in values]) == richardson(values)
    with pytest.raises(ValueError, match="three levels of the same number"):
        ensemble_richardson([[0.3, 0.3], [0.3], [0.3, 0.3]])


@pytest.mark.parametrize("slope, resolved", [(0.01, True), (1e-6, False)])
def test_an_ensemble_orders_a_ladder_above_its_noise_and_not_within_it(slope, resolved):
    """Members f0 + a h + (-eps, 0, +eps) in a different order at each level: the means are
    f0 + a h exactly, each level's spread is eps, the standard error of a mean eps/sqrt(3), the
    band of a change b = 2 sqrt(2/3) eps, and every error carries the finest mean's 2 eps/sqrt(3).
    With changes far above b the order (1) and the limit (f0) come back, and the error is
    Richardson's a h plus that; with changes far within it no order is claimed and the error is
    the finest change plus its band."""
    f0, eps = 0.25, 1e-4
    patterns = [(-eps, 0.0, eps), (eps, -eps, 0.0), (0.0, eps, -eps)]
    members = [[f0 + slope * h + p for p in pattern] for h, pattern in zip((4.0, 2.0, 1.0), patterns)]
    e = ensemble_richardson(members)
    assert e.members == 3 and e.spread == pytest.approx((eps,) * 3, rel=1e-9)
    assert e.values == pytest.approx([f0 + slope * h for h in (4.0, 2.0, 1.0)], rel=1e-12)
    band, floor = 2.0 * math.sqrt(2.0 / 3.0) * eps, 2.0 * eps / math.sqrt(3.0)
    if resolved:
        assert e.resolved == (True, True)
        assert e.order == pytest.approx(1.0, rel=1e-9) and e.extrapolated == pytest.approx(f0, rel=1e-9)
        assert e.error == pytest.approx(slope + floor, rel=1e-9)
    else:
        assert e.resolved == (False, False) and e.order is None and e.extrapolated is None
        assert e.error == pytest.approx(slope + band + floor, rel=1e-9)
    d = e.to_dict()
    assert d["members"] == 3 and d["resolved"] == list(e.resolved)
    json.dumps(d, allow_nan=False)


def test_an_ensemble_whose_finest_change_is_within_the_noise_bounds_the_tail():
    """A resolved first change d_1 = -0.05 and a finest change of 0 within its band b: the changes
    shrink at most at q = b / 0.05, so the tail after the finest level is b q / (1 - q); no order is
    claimed. A finest change whose band reaches the first change's size falls back to the largest
    change, |d_2| + b."""
    eps = 1e-4
    noise = (-eps, 0.0, eps)
    band, floor = 2.0 * math.sqrt(2.0 / 3.0) * eps, 2.0 * eps / math.sqrt(3.0)
    e = ensemble_richardson([[0.30 + n for n in noise], [0.25 + n for n in noise], [0.25 + n for n in noise]])
    q = band / 0.05
    assert e.resolved == (True, False) and e.order is None
    assert e.error == pytest.approx(band * q / (1.0 - q) + floor, rel=1e-9)
    d2, d1 = 0.9 * band, 1.5 * band  # the first resolved, the finest not, and q_max = 1.9 / 1.5 > 1
    e = ensemble_richardson([[0.25 + d2 + d1 + n for n in noise], [0.25 + d2 + n for n in noise], [0.25 + n for n in noise]])
    assert e.resolved == (True, False) and e.error == pytest.approx(d2 + band + floor, rel=1e-9)


def test_converge_runs_each_level_at_the_members_speeds_and_analyses_their_means():
    """Member k runs at U (1 + k 1e-12); the ladder's values are the members' means; the members'
    seconds add up; the ensemble is recorded; a bad member count is an InputError naming it."""
    case = Case.from_dict({"flow": {"speed": 2.0}, "numerics": {"chordwise": 16, "spanwise": 16, "steps_per_period": 40}})
    speeds = []

    def run(c):
        speeds.append((c.numerics.steps_per_period, c.flow.speed))
        k = round((c.flow.speed / 2.0 - 1.0) / ENSEMBLE_PERTURBATION)
        noise = (-1e-5, 0.0, 1e-5)[k]
        return {"C_T": 0.2 + 0.4 / c.numerics.steps_per_period + noise, "C_P": 0.3, "eta": 0.7, "seconds_steps": 1.0}

    out = converge(case, knobs=("time",), run=run, ensemble=3)
    assert sorted(speeds) == sorted((n, 2.0 * (1.0 + k * ENSEMBLE_PERTURBATION)) for n in (10, 20, 40) for k in range(3))
    assert out["ensemble"]["members"] == 3
    ladder = out["ladders"]["time"]
    assert ladder["seconds"] == [3.0, 3.0, 3.0]
    assert ladder["figures"]["C_T"]["values"] == pytest.approx([0.24, 0.22, 0.21], rel=1e-12)
    # Richardson's 0.01 plus twice the finest mean's standard error, 2 (1e-5) / sqrt(3)
    assert ladder["figures"]["C_T"]["order"] == pytest.approx(1.0)
    assert ladder["figures"]["C_T"]["error"] == pytest.approx(0.01 + 2e-5 / math.sqrt(3.0), rel=1e-9)
    assert ladder["figures"]["C_P"]["error"] == 0.0 and "ensemble" not in converge(case, knobs=("time",), run=run)
    for bad in (0, MAX_ENSEMBLE + 1, 2.5, True):
        with pytest.raises(InputError, match="ensemble"):
            converge(case, run=run, ensemble=bad)


def test_cli_converge_with_an_ensemble(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text("[numerics]\nchordwise = 6\nspanwise = 6\nsteps_per_period = 32\nperiods = 1\n"
                    "wake = \"prescribed\"\n")
    assert main(["converge", str(case), "--knob", "time", "--ensemble", "2"]) == 0
    printed = capsys.readouterr().out
    assert "the mean of 2 runs" in printed and "noise" in printed
    assert main(["converge", str(case), "--knob", "time", "--ensemble", "0"]) == 2
    assert "ensemble = 0 is out of range" in capsys.readouterr().err


@pytest.mark.parametrize("wake, lowest, highest", [("free", 1e-9, 1e-4), ("prescribed", 0.0, 1e-11)])
def test_an_ensemble_member_parts_from_the_case_only_through_a_free_wake(wake, lowest, highest):
    """The premise of ensembles (docs/method.md §12.7): member 1 changes U by one part in 1e12,
    and C_T, which is dimensionless, by about as little through a prescribed wake (measured
    2e-15 relative, N_c 8, N_s 8, 40 steps x 3 periods) but by orders of magnitude more through
    a free wake, which amplifies it as it rolls up (measured 8e-8), though still far below any
    accuracy the runs claim."""
    from tbem.convergence import ensemble_member
    from tbem.results import summary
    from tbem.unsteady import Simulation

    case = Case.from_dict({"numerics": {"chordwise": 8, "spanwise": 8, "steps_per_period": 40, "periods": 3,
                                        "wake": wake}})
    c_t = []
    for k in (0, 1):
        sim = Simulation(ensemble_member(case, k))
        sim.run()
        c_t.append(summary(sim)["C_T"])
    change = abs(c_t[1] / c_t[0] - 1.0)
    assert lowest <= change < highest, change
