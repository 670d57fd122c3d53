"""Heave histories: the sinusoid and measured series (CSV), with their input checks."""

import math

import numpy as np
import pytest

from tbem.heave import SinusoidalHeave, TabulatedHeave
from tbem.structure import shell_properties
from tbem.validation import InputError


def test_series_reproduces_a_sampled_sinusoid(tmp_path):
    sine = SinusoidalHeave(1.0, 0.15)
    t = np.linspace(0.0, 25.0, 501)
    path = tmp_path / "bow.csv"
    path.write_text("t,h\n" + "\n".join(f"{a:.12g},{sine(a)[0]:.12g}" for a in t))
    series = TabulatedHeave.from_csv(path)
    series.check_covers(20.0, 0.05)
    for ti in (1.0, 7.3, 15.2):
        exact = sine.derivatives(ti)
        got = series.derivatives(ti)
        for order, tol in enumerate((1e-9, 1e-7, 5e-6, 2e-4)):  # spline error grows with the order
            assert got[order] == pytest.approx(exact[order], abs=tol)


@pytest.mark.parametrize(
    "times,heights,needle",
    [([0, 1, 2, 2, 3, 4, 5], [0] * 7, "increase strictly"), ([0, 1, 2, 3, 4, 5], [0, 1, math.nan, 0, 1, 0], "not finite"),
     ([0, 1, 2], [0, 1, 2], ">= 6 rows")],
)
def test_bad_series(times, heights, needle):
    with pytest.raises(InputError, match=needle):
        TabulatedHeave(times, heights, "test")


def test_coarse_or_short_series():
    series = TabulatedHeave(np.arange(0, 10.0, 0.5), np.sin(np.arange(0, 10.0, 0.5)), "test")
    with pytest.raises(InputError, match="too coarse"):
        series.check_covers(5.0, 0.1)
    with pytest.raises(InputError, match="spans"):
        series.check_covers(20.0, 0.5)


def test_bad_csv(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,h\n0,0\n1,2,3\n")
    with pytest.raises(InputError, match="columns"):
        TabulatedHeave.from_csv(path)
    with pytest.raises(InputError, match="does not exist"):
        TabulatedHeave.from_csv(tmp_path / "none.csv")


def test_shell_properties_of_naca0012():
    """Aluminium shell: perimeter 2.040 c, x_cg 0.493 c, I_p = rho t s 0.2994 c³ (docs/method.md §7)."""
    p = shell_properties("NACA0012", chord=2.0, span=3.0, thickness=0.01, pitch_axis=0.25)
    assert p.perimeter == pytest.approx(2.040 * 2.0, rel=1e-3)
    assert p.centre_of_mass == pytest.approx(0.493 * 2.0, rel=1e-3)
    assert p.inertia == pytest.approx(2700 * 0.01 * 3.0 * 0.2994 * 2.0**3, rel=1e-3)
    assert p.mass == pytest.approx(2700 * 0.01 * 3.0 * 2.040 * 2.0, rel=1e-3)
    with pytest.raises(InputError, match="shell_thickness"):
        shell_properties("NACA0012", 1.0, 1.0, 0.06)
