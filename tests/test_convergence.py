"""Richardson error bars (tbem.convergence) and the `tbem converge` command."""

import json
import math

import pytest

from tbem.cli import main
from tbem.config import Case
from tbem.convergence import converge, ladder_cases, richardson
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
    """A coarse level whose run warns of a limit the finest level does not (the active law below
    80 steps a period) is listed with its warning; a limit every level shares (a coarse chordwise
    mesh, whatever its number) is not."""
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0},
                           "numerics": {"chordwise": 16, "spanwise": 16, "steps_per_period": 80}})
    mesh_note = "chordwise = {} panels per side: screening values"

    def run(c):
        nm = c.numerics
        notes = [mesh_note.format(nm.chordwise)]
        if nm.steps_per_period < 80:
            notes.append(f"active pitch at {nm.steps_per_period} steps a period: the dwell is barely resolved")
        return {"C_T": 0.1, "C_P": 0.2, "eta": 0.5, "warnings": notes}

    out = converge(case, run=run)
    flags = out["ladders"]["time"]["under_resolved"]
    assert [f["level"] for f in flags] == [0, 1]
    assert flags[0]["warnings"] == ["active pitch at 20 steps a period: the dwell is barely resolved"]
    assert out["ladders"]["mesh"]["under_resolved"] == []
