"""Taichi kernels against the pure-NumPy reference on seeded random panels (rtol 1e-10).

Both backends evaluate the same formulas in float64, so they agree to round-off (measured
~1e-15 relative); 1e-10 leaves room for the reordering of floating-point operations by the
compiler (fast-math) near cancellations, not for any difference in the physics.
"""

import numpy as np
import pytest

from panel_samples import near_points, random_panels, random_points
from tbem.kernels import PanelSet, VortexCore

RTOL = 1e-10


def assert_parity(a, b):
    scale = np.max(np.abs(b))
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale)


@pytest.fixture(scope="module")
def sample():
    panels = PanelSet.from_corners(random_panels(60, seed=11))
    points = np.vstack([random_points(50, seed=12), near_points(panels, seed=13)[::7]])
    strengths = np.random.default_rng(14).normal(size=panels.num_panels)
    return panels, points, strengths


@pytest.mark.parametrize("name", ["doublet_potential_matrix", "source_potential_matrix"])
@pytest.mark.parametrize("far", [None, 3.0])
def test_matrix_parity(kernels, sample, name, far):
    panels, points, _ = sample
    a = getattr(kernels["taichi"], name)(points, panels, far_field_factor=far)
    b = getattr(kernels["numpy"], name)(points, panels, far_field_factor=far)
    assert a.shape == (points.shape[0], panels.num_panels)
    assert_parity(a, b)


@pytest.mark.parametrize("name", ["doublet_potential", "source_potential", "source_velocity"])
@pytest.mark.parametrize("far", [None, 3.0])
def test_sum_parity(kernels, sample, name, far):
    panels, points, strengths = sample
    a = getattr(kernels["taichi"], name)(points, panels, strengths, far_field_factor=far)
    b = getattr(kernels["numpy"], name)(points, panels, strengths, far_field_factor=far)
    assert_parity(a, b)


@pytest.mark.parametrize(
    "core", [VortexCore(0.0, "none"), VortexCore(0.05), VortexCore(0.05, exponent=1.0),
             VortexCore(0.05, exponent=3.5), VortexCore(0.05, "rankine")]
)
@pytest.mark.parametrize("far", [None, 3.0])
def test_ring_velocity_parity(kernels, sample, core, far):
    panels, points, strengths = sample
    a = kernels["taichi"].doublet_velocity(points, panels, strengths, core=core, far_field_factor=far)
    b = kernels["numpy"].doublet_velocity(points, panels, strengths, core=core, far_field_factor=far)
    assert_parity(a, b)


@pytest.mark.parametrize("core", [VortexCore(0.0, "none"), VortexCore(0.1), VortexCore(0.1, "rankine")])
def test_segment_velocity_parity(kernels, sample, core):
    panels, points, strengths = sample
    starts, ends = panels.corners[:, 0], panels.corners[:, 2]
    a = kernels["taichi"].segment_velocity(points, starts, ends, strengths, core=core)
    b = kernels["numpy"].segment_velocity(points, starts, ends, strengths, core=core)
    assert_parity(a, b)


def test_taichi_results_are_reproducible(kernels, sample):
    panels, points, strengths = sample
    first = kernels["taichi"].doublet_velocity(points, panels, strengths)
    second = kernels["taichi"].doublet_velocity(points, panels, strengths)
    assert np.array_equal(first, second)


def test_empty_inputs(kernels, sample):
    panels, _, _ = sample
    for k in kernels.values():
        assert k.doublet_potential_matrix(np.zeros((0, 3)), panels).shape == (0, panels.num_panels)
        assert k.segment_velocity(np.zeros((2, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)).shape == (2, 3)
