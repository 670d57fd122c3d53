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
    """STRIP_MERGE = 0.1: 2.39e-6 (TE weight) and 2.83e-5 (far-edge weight) of the largest values on
    this fixture (N_c 24, N_s 24, step 25) with the blended merge of tbem 0.2.6 (1.7e-6 and 3.2e-5
    with the hard switch before); the merged part uses two-point Gauss in s, so the change is mostly
    the constant sub-rows' own error, and halving the ratio does not halve it (1.5e-6 / 1.8e-5 at
    0.05). The bounds are 1.6x the measured values: the run is deterministic."""
    sim, state, receivers = newest
    k = kernels["taichi"]
    exact = k.linear_strip_potential(receivers, *sim.newest_edges(state), sim.subrow_edges)
    merged = k.linear_strip_potential(receivers, *sim.newest_edges(state), sim.subrow_edges, eta=STRIP_MERGE)
    for a, b, bound in zip(merged, exact, (4e-6, 4.5e-5)):
        assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < bound


@pytest.mark.parametrize("backend", ["taichi", "numpy"])
def test_merging_is_continuous_in_the_receiver(kernels, backend):
    """The number of merged sub-rows steps up with the receiver's distance; the next merge is
    blended in before each step, so the weights at three receivers 1e-7 apart across a threshold
    have a second difference at round-off. A hard switch jumped there by the merge's own change
    (about 1e-6 of the largest weight), which stalled the strongly coupled pitch iteration at
    |d theta| = 1e-10 rad
    (the passive s/c 4 case at St 0.7, K/rho 1, N_c 96; docs/method.md §4.2)."""
    from tbem.unsteady import newest_panel_grading

    edges = newest_panel_grading(1e-3, 16)
    near = np.array([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]])
    far = near + np.array([1.0, 0.0, 0.0])
    eta = 0.1
    k = kernels[backend]
    # Receivers behind the TE (x < 0) at the distances of the thresholds x = eta dist / L = edges[g].
    thresholds = edges[1:-1] / eta
    thresholds = thresholds[(thresholds > 0.05) & (thresholds < 5.0)][:6]
    assert thresholds.size >= 3
    sides = np.array([1.0 - 1e-7, 1.0, 1.0 + 1e-7])
    points = np.array([[-d * f, 0.3 * d * f, 0.1] for d in thresholds for f in sides])
    points[:, :2] *= 1.0 / np.hypot(1.0, 0.3)  # distance d from the TE segment exactly
    wn, wf = k.linear_strip_potential(points, near, far, edges, eta=eta)
    for w in (wn, wf):
        w3 = w.reshape(-1, 3)
        second = w3[:, 2] - 2.0 * w3[:, 1] + w3[:, 0]
        assert np.max(np.abs(second)) < 1e-10 * np.max(np.abs(w))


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
