"""Geometry: NACA sections, closed rectangular wings, their normals and volumes (docs/method.md §2)."""

import numpy as np
import pytest

from tbem.geometry.airfoils import Naca4, cosine_spacing, section_ring
from tbem.geometry.primitives import sphere
from tbem.geometry.wing import default_num_spanwise, rectangular_wing
from tbem.kernels import get_backend
from tbem.validation import InputError


def test_naca0012_section():
    naca = Naca4.from_code("NACA0012")
    assert (naca.max_camber, naca.camber_position, naca.thickness) == (0.0, 0.0, 0.12)
    x = np.linspace(0, 1, 20001)
    yt = naca.half_thickness(x)
    assert 2 * yt.max() == pytest.approx(0.12, rel=2e-4)  # 4-digit law: t at x = 0.30
    assert x[np.argmax(yt)] == pytest.approx(0.30, abs=5e-3)
    assert abs(naca.half_thickness(1.0)) < 1e-15  # closed trailing edge
    # Closed-TE law: A = 10 t (2/3 a0 - a1/2 - a2/3 + a3/4 - a4/5) = 0.68088 t c².
    exact = 10 * 0.12 * (2 / 3 * 0.2969 - 0.1260 / 2 - 0.3516 / 3 + 0.2843 / 4 - 0.1036 / 5)
    assert naca.area() == pytest.approx(exact, rel=1e-6)
    ring = section_ring(naca, 10)
    assert ring.shape == (21, 2)
    np.testing.assert_array_equal(ring[0], ring[-1])
    np.testing.assert_allclose(ring[10], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(ring[1:10, 1], -ring[19:10:-1, 1], atol=1e-15)  # symmetric section


def test_cambered_section_and_codes():
    naca = Naca4.from_code("2412")
    assert naca.name == "NACA2412"
    yc, _ = naca.camber_line(np.array([0.4]))
    assert yc[0] == pytest.approx(0.02)
    for bad in ["NACA23012", "NACA00", "0000", "NACA2012", "wing"]:
        with pytest.raises(InputError, match="section"):
            Naca4.from_code(bad)


def test_cosine_spacing():
    x = cosine_spacing(8)
    assert x[0] == 0 and x[-1] == 1 and np.all(np.diff(x) > 0)
    np.testing.assert_allclose(x + x[::-1], 1.0, atol=1e-15)


@pytest.mark.parametrize("span,nc,ns,spacing", [(2.0, 8, 6, "cosine"), (4.0, 20, 30, "cosine"), (6.0, 10, 12, "uniform")])
def test_wing_is_closed_with_outward_normals(span, nc, ns, spacing):
    wing = rectangular_wing(span, 1.0, num_chordwise=nc, num_spanwise=ns, spanwise_spacing=spacing)
    surface = wing.surface
    p = surface.panels
    assert surface.shape == (2 * nc, ns)
    # Closed surface: the vector areas sum to zero (exact for this quad split).
    assert np.max(np.abs(p.vector_area.sum(axis=0))) < 1e-14 * p.area.sum()
    # Normals point into the fluid: away from the mid-section point of each section station.
    c = surface.grid(p.centroid)
    inner = 0.5 * (c + c[::-1])  # mean of each panel and its mirror on the other side
    outward = np.einsum("ijk,ijk->ij", surface.grid(p.normal), c - inner)
    assert np.all(outward > 0)
    # ... and those points are inside the closed surface (exact solid angles). The tip rows are
    # left out: there the upper and lower panels meet on the zero-thickness end station, and
    # the mid-point lies on that collapsed surface itself.
    rows = get_backend("taichi").doublet_potential_matrix(inner[:, 1:-1].reshape(-1, 3)[::3], p).sum(axis=1)
    np.testing.assert_allclose(rows, -1.0, atol=1e-10)
    # TE bookkeeping: the upper TE panels face +y, the lower -y; TE nodes at x_B = 0.75 c.
    assert np.all(p.normal[wing.te_upper, 1] > 0) and np.all(p.normal[wing.te_lower, 1] < 0)
    np.testing.assert_allclose(wing.te_nodes[:, :2], [[0.75, 0.0]] * (ns + 1), atol=1e-15)


def test_wing_volume_matches_section_area_times_span():
    """Volume -> A_section * (s - 2r + 2 (pi/4) r) (rounded tips), with an error that falls
    under refinement (inscribed polygons: O(h²))."""
    errors = []
    for nc, ns in [(10, 10), (20, 20), (40, 40)]:
        wing = rectangular_wing(4.0, 1.0, num_chordwise=nc, num_spanwise=ns)
        r = wing.tip_radius
        expected = wing.section.area() * (wing.span - 2 * r + 2 * np.pi / 4 * r)
        volume = wing.surface.volume()
        assert volume > 0
        errors.append(abs(volume / expected - 1))
    # Measured: 3.4e-2, 8.5e-3, 2.0e-3: second order (ratio 4 per halving).
    assert errors[-1] < 3e-3
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5


def test_default_spanwise_and_tip():
    assert [default_num_spanwise(a) for a in (2, 4, 6)] == [20, 30, 40]
    wing = rectangular_wing(8.0, 2.0)
    assert wing.num_spanwise == 30 and wing.num_chordwise == 40
    assert wing.tip_radius == pytest.approx(0.12)  # half the max thickness
    tip = wing.surface.nodes[:, -1]
    np.testing.assert_allclose(tip[:, 1], 0.0, atol=1e-15)  # zero-thickness end station


def test_sphere_mesh():
    s = sphere(2.0, 32, 18)
    p = s.panels
    np.testing.assert_allclose(np.linalg.norm(s.nodes, axis=-1), 2.0)
    assert np.all(np.einsum("nk,nk->n", p.normal, p.centroid) > 0)
    assert s.volume() == pytest.approx(4 / 3 * np.pi * 8, rel=0.02)  # inscribed: 1.4% low


@pytest.mark.parametrize(
    "kwargs,name",
    [({"span": -1.0}, "span"), ({"span": 0.0}, "span"), ({"span": float("nan")}, "span"),
     ({"span": 4.0, "chord": -2.0}, "chord"), ({"span": 4.0, "num_chordwise": 3}, "num_chordwise"),
     ({"span": 4.0, "num_spanwise": 2}, "num_spanwise"), ({"span": 4.0, "section": "NACA23012"}, "section"),
     ({"span": 4.0, "pitch_axis": 1.5}, "pitch_axis"), ({"span": 4.0, "spanwise_spacing": "random"}, "spanwise_spacing"),
     ({"span": 4.0, "num_chordwise": 10.5}, "num_chordwise")],
)
def test_bad_wing_input(kwargs, name):
    with pytest.raises(InputError, match=name) as info:
        rectangular_wing(**kwargs)
    assert "allowed" in str(info.value) or "choose" in str(info.value) or "NACA" in str(info.value)
