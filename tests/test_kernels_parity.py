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
             VortexCore(0.05, exponent=3.5), VortexCore(0.05, "rankine"), VortexCore(0.05, "rosenhead")]
)
@pytest.mark.parametrize("far", [None, 3.0])
@pytest.mark.parametrize("name", ["doublet_velocity", "source_velocity"])
def test_cored_velocity_parity(kernels, sample, core, far, name):
    """Vortex rings with each core; source panels with the core's radius on their edges (the body
    sources at the wake nodes, docs/method.md §5.4)."""
    panels, points, strengths = sample
    a = getattr(kernels["taichi"], name)(points, panels, strengths, core=core, far_field_factor=far)
    b = getattr(kernels["numpy"], name)(points, panels, strengths, core=core, far_field_factor=far)
    assert_parity(a, b)


@pytest.mark.parametrize("core", [VortexCore(0.0, "none"), VortexCore(0.1), VortexCore(0.1, "rankine"),
                                  VortexCore(0.1, "rosenhead")])
def test_segment_velocity_parity(kernels, sample, core):
    panels, points, strengths = sample
    starts, ends = panels.corners[:, 0], panels.corners[:, 2]
    a = kernels["taichi"].segment_velocity(points, starts, ends, strengths, core=core)
    b = kernels["numpy"].segment_velocity(points, starts, ends, strengths, core=core)
    assert_parity(a, b)


_DIGEST_SCRIPT = """
import hashlib, sys
sys.path.insert(0, {tests!r})
import numpy as np
from panel_samples import near_points, random_panels, random_points
import tbem.kernels as k
k.init(threads=int(sys.argv[1]))
from tbem.kernels import PanelSet, VortexCore, get_backend
ti = get_backend("taichi")
panels = PanelSet.from_corners(random_panels(300, seed=21))
points = np.vstack([random_points(400, seed=22), near_points(panels, seed=23)])
mu = np.random.default_rng(24).normal(size=panels.num_panels)
h = hashlib.sha256()
for a in (ti.doublet_velocity(points, panels, mu, core=VortexCore(0.05), far_field_factor=3.0),
          ti.doublet_potential_matrix(points, panels), ti.source_velocity(points, panels, mu)):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def test_taichi_results_are_bitwise_identical_across_thread_counts(tmp_path):
    """Every kernel writes each output from one loop iteration (no reductions across threads), so
    a result must not depend on how many threads ran it: two processes, 1 and 2 threads, compare
    SHA-256 digests of their outputs. The pinned regression tier relies on this."""
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "digest.py"
    script.write_text(_DIGEST_SCRIPT.format(tests=str(Path(__file__).parent)))
    digests = [subprocess.run([sys.executable, str(script), str(n)], capture_output=True, text=True, check=True,
                              timeout=300).stdout.strip() for n in (1, 2)]
    assert len(digests[0]) == 64 and digests[0] == digests[1]


def test_empty_inputs(kernels, sample):
    panels, _, _ = sample
    for k in kernels.values():
        assert k.doublet_potential_matrix(np.zeros((0, 3)), panels).shape == (0, panels.num_panels)
        assert k.segment_velocity(np.zeros((2, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)).shape == (2, 3)
