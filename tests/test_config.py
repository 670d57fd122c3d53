"""Case files: defaults, round trip, and errors that name the bad key or value."""

import dataclasses

import pytest

from tbem.config import Case, default_case, load_case
from tbem.validation import InputError

GOOD = """
[wing]
span = 6.0
chord = 1.0
[flow]
speed = 2.0
[heave]
amplitude = 1.0
strouhal = 0.4
[pitch]
amplitude_deg = 20
[numerics]
chordwise = 8
spanwise = 8
steps_per_period = 20
periods = 2
wake = "prescribed"
"""


def test_load_and_round_trip(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(GOOD)
    case = load_case(path)
    assert case.wing.span == 6.0 and case.flow.density == 1000.0 and case.numerics.wake == "prescribed"
    assert case.strouhal == pytest.approx(0.4)
    assert case.frequency == pytest.approx(0.4 * 2.0 / 2.0)  # St = f 2 h0 / U
    assert case.core_radius == pytest.approx(0.05)
    assert Case.from_dict(case.to_dict()) == case


def test_frequency_instead_of_strouhal():
    case = Case.from_dict({"heave": {"amplitude": 0.5, "frequency": 0.2}})
    assert case.strouhal == pytest.approx(0.2 * 1.0 / 1.0)


def test_default_case_is_the_brief():
    case = default_case()
    assert case.wing.span / case.wing.chord == 4 and case.heave.amplitude == case.wing.chord
    assert case.strouhal == pytest.approx(0.3) and case.pitch.phase_deg == 90


@pytest.mark.parametrize(
    "data,needle",
    [({"wing": {"spam": 1}}, "spam"), ({"wings": {}}, "wings"), ({"wing": {"span": -1}}, "wing.span"),
     ({"heave": {"strouhal": 0}}, "heave.strouhal"), ({"heave": {"strouhal": float("nan")}}, "heave.strouhal"),
     ({"heave": {"strouhal": 0.3, "frequency": 1.0}}, "exactly one"), ({"pitch": {"law": "magic"}}, "pitch.law"),
     ({"numerics": {"wake": "frozen"}}, "numerics.wake"), ({"numerics": {"chordwise": 2}}, "numerics.chordwise"),
     ({"wing": {"section": "NACA123"}}, "section"),
     # TOML integers have no bound: beyond the float range they are not finite, beyond any memory too large.
     ({"wing": {"span": 10**400}}, r"wing.span = 1.000e\+400 \(an integer of 401 digits\) is invalid: it must be finite"),
     ({"numerics": {"chordwise": 10**400}}, r"numerics.chordwise = 1.000e\+400 .* allowed range is \[4, 100000\]"),
     ({"numerics": {"steps_per_period": 10**10}}, r"numerics.steps_per_period = 10000000000 is invalid"),
     ({"numerics": {"periods": 2.5}}, r"numerics.periods = 2.5 is invalid: expected an integer"),
     # Each key in range, their combination not: f = St U / (2 h0) overflows, or the time step underflows.
     ({"heave": {"amplitude": 1e-320}}, r"flapping frequency f = inf Hz .* heave.strouhal, heave.amplitude and flow.speed"),
     # (f prints as 9.99989e-321, or 0e-321 once ti.init has set the CPU to flush subnormals)
     ({"heave": {"frequency": 1e-320}}, r"flapping frequency f = \S+ Hz \(time step inf s .* heave.frequency"),
     ({"heave": {"frequency": 1e307}}, r"flapping frequency f = 1e\+307 Hz \(time step 0 s")],
)
def test_bad_cases(data, needle):
    with pytest.raises(InputError, match=needle):
        Case.from_dict(data)


def test_whole_number_floats_are_stored_as_integers_and_sections_by_their_name():
    """periods = 3.0 is the case periods = 3 (the mesh and time loop need ints; a float slipped
    through to the mesh builder before 0.2.9); "naca0012" and "0012" are NACA0012, one case."""
    case = Case.from_dict({"numerics": {"chordwise": 8.0, "spanwise": 6.0, "steps_per_period": 16.0, "periods": 3.0,
                                        "wake_resolution": 8.0, "dwell_steps": 3.0}})
    nm = case.numerics
    assert all(type(v) is int for v in (nm.chordwise, nm.spanwise, nm.steps_per_period, nm.periods, nm.wake_resolution))
    assert (nm.chordwise, nm.periods) == (8, 3)
    assert {Case.from_dict({"wing": {"section": s}}).wing.section for s in ("naca0012", "0012", "NACA0012")} == {"NACA0012"}


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_case(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[wing\nspan = ")
    with pytest.raises(InputError, match="not valid TOML"):
        load_case(bad)


def test_paper_cases_load():
    """studies/cases: the four wake cases of the paper (PPC K/rho 4 and 6, APC A = 7 deg), and the
    screening case that make run runs: the default case at N_c 20, N_s 16, 40 steps a period. The
    passive cases take a vortex core of 0.1 c, above half the wake's row spacing U dt at 40 steps a period."""
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "studies" / "cases"
    cases = {p.stem: load_case(p) for p in sorted(folder.glob("*.toml"))}
    assert set(cases) == {"ppc_s4_st03_k4", "ppc_s6_st03_k6", "apc_s4_st03_a7", "apc_s6_st03_a7", "screening"}
    screening = cases.pop("screening")
    default = default_case()
    assert dataclasses.replace(screening, numerics=default.numerics) == default
    assert (screening.numerics.chordwise, screening.numerics.spanwise, screening.numerics.steps_per_period) == (20, 16, 40)
    for case in cases.values():
        assert case.strouhal == pytest.approx(0.3) and case.heave.amplitude == case.wing.chord
    assert cases["ppc_s6_st03_k6"].pitch.stiffness_over_density == 6.0
    assert cases["apc_s4_st03_a7"].pitch.a_max_deg == 7.0
    for name, case in cases.items():  # the active law: 80 base steps, refined near its dwells (docs/method.md §12.4)
        assert case.numerics.steps_per_period == (80 if name.startswith("apc") else 40)
        assert case.numerics.dwell_refinement == (2 if name.startswith("apc") else None)
        assert case.free_wake_length == pytest.approx(case.flow.speed / case.frequency, rel=1e-3)  # one period
        # The passive cases: a core that holds U dt / 2 at the 40-step rung, from which their free wake's time
        # ladder is regular; the active ones keep the default, at which theirs is (docs/method.md §12.5).
        if name.startswith("ppc"):
            assert case.core_radius == pytest.approx(0.1 * case.wing.chord)
            assert case.core_radius > 0.5 * case.flow.speed / (case.frequency * 40)
        else:
            assert case.numerics.core_radius is None and case.core_radius == pytest.approx(0.05 * case.wing.chord)


def test_dwell_steps_raises_the_steps_where_the_active_laws_dwell_needs_them():
    """numerics.dwell_steps is a directive: the case resolves it to the steps a period that give the
    active law's dwell at theta = 0 that many steps (a multiple of 8, never fewer than given), and
    keeps only the steps, so a point that needs no more keeps its hash; other laws ignore it."""
    from tbem.pitch_laws import ActivePitchLaw

    def case(st, a, steps=80, dwell=3):
        return Case.from_dict({"heave": {"strouhal": st}, "pitch": {"law": "active", "a_max_deg": a},
                               "numerics": {"steps_per_period": steps, "dwell_steps": dwell}})

    slow, fast = case(0.3, 7.0), case(0.6, 4.0)
    assert slow.numerics.steps_per_period == 80 and slow == case(0.3, 7.0, dwell=None)
    assert fast.numerics.steps_per_period == 256 and fast.numerics.dwell_steps is None
    assert ActivePitchLaw.dwell_fraction(fast) * 256 >= 3 > ActivePitchLaw.dwell_fraction(fast) * 248
    assert ActivePitchLaw.warnings(fast) == [] and ActivePitchLaw.warnings(case(0.6, 4.0, dwell=None))
    assert "dwell_steps" not in fast.to_dict()["numerics"] and Case.from_dict(fast.to_dict()) == fast
    assert case(0.6, 4.0, steps=400).numerics.steps_per_period == 400
    assert Case.from_dict({"numerics": {"dwell_steps": 3}}).numerics.steps_per_period == 80  # harmonic: no dwell
    with pytest.raises(InputError, match="numerics.dwell_steps"):
        case(0.3, 7.0, dwell=0)
