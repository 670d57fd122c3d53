"""The newest wake panel's influence on the collocation points (docs/method.md §4.2): its linear
strength summed over graded constant sub-rows, with the sub-rows near the trailing edge merged
for distant receivers."""

import numpy as np
import pytest

from tbem.config import Case, NumericsConfig
from tbem.unsteady import STRIP_MERGE, Simulation


@pytest.fixture(scope="module")
def newest(kernels):
    """A free-wake run of the default kinematics stopped mid-stroke: receivers, edges, grading."""
    sim = Simulation(Case(numerics=NumericsConfig(chordwise=24, spanwise=24, steps_per_period=40, periods=1)))
    for _ in range(25):
        sim.step()
    state = sim.state_at(sim.n * sim.dt)
    receivers = (sim.panels_body.centroid @ state.rotation.T + state.pivot)[sim.receivers]
    return sim, state, receivers


def test_unmerged_equals_the_sub_row_sum(kernels, newest):
    sim, state, receivers = newest
    d = kernels["taichi"].doublet_potential_matrix(receivers, sim.newest_panels(state))
    d = d.reshape(len(receivers), -1, sim.num_strips)
    W, V = np.einsum("nms,m->ns", d, sim.weight_current), np.einsum("nms,m->ns", d, sim.weight_previous)
    wn, wf = kernels["taichi"].linear_strip_potential(receivers, *sim.newest_edges(state), sim.subrow_edges)
    np.testing.assert_allclose(wn, W, rtol=0, atol=1e-13 * np.max(np.abs(W)))
    np.testing.assert_allclose(wf, V, rtol=0, atol=1e-13 * np.max(np.abs(V)))


def test_merging_moves_the_influence_by_what_was_measured(kernels, newest):
    """STRIP_MERGE = 0.1: 1.7e-6 (TE weight) and 3.2e-5 (far-edge weight) of the largest values on
    N_c 24, N_s 48; the merged part uses two-point Gauss in s, so the change is mostly the
    constant sub-rows' own error, and halving the ratio does not halve it."""
    sim, state, receivers = newest
    k = kernels["taichi"]
    exact = k.linear_strip_potential(receivers, *sim.newest_edges(state), sim.subrow_edges)
    merged = k.linear_strip_potential(receivers, *sim.newest_edges(state), sim.subrow_edges, eta=STRIP_MERGE)
    for a, b, bound in zip(merged, exact, (1e-5, 1e-4)):
        assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < bound


def test_taichi_matches_the_numpy_twin(kernels, newest):
    sim, state, receivers = newest
    args = (receivers[::37], *sim.newest_edges(state), sim.subrow_edges)
    for eta in (0.0, 0.3):
        a = kernels["taichi"].linear_strip_potential(*args, eta=eta)
        b = kernels["numpy"].linear_strip_potential(*args, eta=eta)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=1e-11, atol=1e-15)


def test_bad_edges_and_ratio_are_named(kernels):
    k = kernels["taichi"]
    near = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    far = near + np.array([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="edges must increase"):
        k.linear_strip_potential(np.zeros((1, 3)), near, far, [0.0, 0.5, 0.4, 1.0])
    with pytest.raises(ValueError, match="eta"):
        k.linear_strip_potential(np.zeros((1, 3)), near, far, [0.0, 1.0], eta=-1.0)
