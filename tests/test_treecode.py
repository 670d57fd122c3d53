"""The treecode: its tree, its moments, the order of its expansions, Taichi-NumPy parity, and its
error against the exact sums on a rolled-up sheet of more than 10⁴ panels (docs/method.md §5.7)."""

import numpy as np
import pytest

from tbem.kernels import PanelSet, VortexCore
from tbem.kernels import treecode_reference as tref
from tbem.kernels.tree import (
    CORE_CLEARANCE,
    EXPANSION_BLEND,
    NODE_END,
    NODE_LEAF,
    NODE_SKIP,
    NODE_START,
    PanelTree,
    _second_area_moments,
)
from tbem.wake import sheet_corners
from tbem.wake_evaluation import DirectEvaluator, Sheet, TreeEvaluator

CORE = VortexCore(0.05, "vatistas", 2.0)


def rolled_sheet(rows, cols, length=30.0, seed=0):
    """A wake-like sheet: a heaving wave of wavelength 6.7, cosine-spaced strips, curled tips and
    a doublet strength with the square-root fall-off of a lifting line at the tips."""
    x = np.linspace(0.0, length, rows + 1)
    z = -2.0 * np.cos(np.pi * np.arange(cols + 1) / cols)
    X, Z = np.meshgrid(x, z, indexing="ij")
    Y = np.sin(2 * np.pi * X / 6.7) + 0.3 * np.sin(X) * Z**2 / 4
    Y += np.where(np.abs(Z) > 1.6, 0.2 * np.sin(5 * Z) * np.minimum(X, 3) / 3, 0.0)
    nodes = np.stack([X, Y, Z], -1)
    panels = PanelSet.from_corners(sheet_corners(nodes))
    xc, zc = X[:-1, :-1] + 0.5 * np.diff(x)[:, None], 0.5 * (Z[:-1, :-1] + Z[:-1, 1:])
    mu = (np.sin(2 * np.pi * xc / 6.7) * np.sqrt(np.maximum(0.0, 1.0 - (zc / 2.0) ** 2) + 0.01)).ravel()
    return nodes, panels, mu


def test_tree_is_a_partition_with_bounding_radii():
    _, panels, _ = rolled_sheet(13, 7)
    grids = [(7, 7), (6, 7)]  # the 91 panels read as two grids: a forest of two trees
    tree = PanelTree.build(panels, grids, leaf_size=4)
    assert np.array_equal(np.sort(tree.perm), np.arange(panels.num_panels))
    nodes = tree.nodes
    for k in range(tree.num_nodes):
        start, end, skip = nodes[NODE_START, k], nodes[NODE_END, k], nodes[NODE_SKIP, k]
        assert 0 <= start < end <= panels.num_panels
        if nodes[NODE_LEAF, k]:
            assert end - start <= 4 and skip == k + 1
        else:  # children tile the parent's range, in order
            left, right = k + 1, nodes[NODE_SKIP, k + 1]
            assert nodes[NODE_START, left] == start and nodes[NODE_END, left] == nodes[NODE_START, right]
            assert nodes[NODE_END, right] == end and nodes[NODE_SKIP, right] == skip
        corners = panels.corners[tree.perm[start:end]].reshape(-1, 3)
        reach = np.linalg.norm(corners - tree.geometry[0:3, k], axis=1).max()
        assert reach <= np.sqrt(tree.geometry[3, k]) * (1 + 1e-12)
    roots = np.nonzero(tree.parent < 0)[0]
    assert roots.tolist() == [0, nodes[NODE_SKIP, 0]] and nodes[NODE_SKIP, roots[-1]] == tree.num_nodes


def test_moments_equal_their_definitions():
    _, panels, mu = rolled_sheet(20, 6)
    tree = PanelTree.build(panels, [(20, 6)])
    dip, ch = tree.dipole_moments(mu), tree.charge_moments(mu)
    J = _second_area_moments(panels)
    for k in (0, 5, tree.num_nodes - 1):
        idx = tree.perm[tree.nodes[NODE_START, k]:tree.nodes[NODE_END, k]]
        d = panels.area_centroid[idx] - tree.geometry[0:3, k]
        m = mu[idx, None] * panels.vector_area[idx]
        S = np.einsum("nk,nl,nm->klm", m, d, d) + np.einsum("n,nk,nlm->klm", mu[idx], panels.normal[idx], J[idx])
        np.testing.assert_allclose(dip[0:3, k], m.sum(0), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(dip[3:12, k], np.einsum("nk,nl->kl", m, d).ravel(), rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(dip[12:39, k], S.ravel(), rtol=1e-10, atol=1e-13)
        q = mu[idx] * panels.area[idx]
        W = np.einsum("n,nl,nm->lm", q, d, d) + np.einsum("n,nlm->lm", mu[idx], J[idx])
        np.testing.assert_allclose(ch[0, k], q.sum(), rtol=1e-12)
        np.testing.assert_allclose(ch[4:13, k], W.ravel(), rtol=1e-10, atol=1e-13)


def test_taichi_moments_match_their_numpy_reference(kernels):
    """The Taichi climb (serial, reverse pre-order) against the NumPy levels: a forest of two
    grids with uneven leaves; only the summation order differs."""
    from tbem.kernels import tree_moments

    _, panels, mu = rolled_sheet(31, 9)
    tree = PanelTree.build(panels, [(17, 9), (14, 9)], leaf_size=5)
    for taichi_form, numpy_form in ((tree_moments.dipole_moments, tree.dipole_moments),
                                    (tree_moments.charge_moments, tree.charge_moments)):
        a, b = taichi_form(tree, mu), numpy_form(mu)
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14 * np.max(np.abs(b)))
    J = _second_area_moments(panels)
    np.testing.assert_allclose(tree_moments.second_area_moments(panels), J, rtol=1e-12, atol=1e-14 * np.abs(J).max())
    fast = PanelTree.build(panels, [(17, 9), (14, 9)], leaf_size=5, second_moments=tree_moments.second_area_moments)
    np.testing.assert_allclose(fast._J, tree._J, rtol=1e-12, atol=1e-14 * np.abs(J).max())


def test_taichi_moments_of_combined_and_moved_trees(kernels):
    """The two trees the solver does not build afresh: a forest combined from two trees (the
    sheets of one call) and a tree moved rigidly with its body. Their Taichi moments match the
    NumPy ones, and a moved tree's moments are those of a tree built on the moved panels (same
    topology, centres and second moments moved exactly)."""
    from scipy.spatial.transform import Rotation

    from tbem.kernels import tree_moments

    _, p1, mu1 = rolled_sheet(13, 7)
    _, p2, mu2 = rolled_sheet(9, 5, length=12.0)
    t1, t2 = PanelTree.build(p1, [(13, 7)], leaf_size=5), PanelTree.build(p2, [(9, 5)], leaf_size=5)
    forest, mu = PanelTree.combine([t1, t2]), np.concatenate([mu1, mu2])
    R, t = Rotation.from_euler("zyx", [0.4, -0.2, 0.3]).as_matrix(), np.array([1.5, -0.7, 0.2])
    moved = t1.moved(p1.moved(R, t), R, t)
    fresh = PanelTree.build(p1.moved(R, t), [(13, 7)], leaf_size=5)
    for tree, w in ((forest, mu), (moved, mu1)):
        for taichi_form, numpy_form in ((tree_moments.dipole_moments, tree.dipole_moments),
                                        (tree_moments.charge_moments, tree.charge_moments)):
            a, b = taichi_form(tree, w), numpy_form(w)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13 * np.max(np.abs(b)))
    for form in ("dipole_moments", "charge_moments"):
        a, b = getattr(moved, form)(mu1), getattr(fresh, form)(mu1)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * np.max(np.abs(b)))
    # the forest's moments are its trees' moments side by side
    np.testing.assert_allclose(forest.dipole_moments(mu), np.concatenate([t1.dipole_moments(mu1),
                                                                          t2.dipole_moments(mu2)], axis=1),
                               rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("leaf_size", [0, -3, 2.5, True])
def test_an_invalid_leaf_size_is_refused(leaf_size):
    """A leaf of 0 panels would bisect forever: refused by name, in the tree and the evaluator."""
    _, panels, _ = rolled_sheet(4, 3)
    with pytest.raises(ValueError, match="leaf_size"):
        PanelTree.build(panels, [(4, 3)], leaf_size=leaf_size)
    with pytest.raises(ValueError, match="leaf_size"):
        TreeEvaluator("numpy", CORE, leaf_size=leaf_size)


def test_second_area_moment_of_a_square():
    s = 0.7
    corners = np.array([[[0, 0, 0], [s, 0, 0], [s, s, 0], [0, s, 0]]], dtype=float)
    J = _second_area_moments(PanelSet.from_corners(corners))[0]
    np.testing.assert_allclose(J, np.diag([s**4 / 12, s**4 / 12, 0.0]), atol=1e-15)


@pytest.mark.parametrize("what", ["doublet_velocity", "doublet_potential", "source_velocity"])
def test_cluster_expansion_error_falls_like_distance_cubed(kernels, what):
    """One cluster of 8 warped panels seen from 3-48 radii: second-order expansions, so each
    doubling of the distance divides the error by 8 (measured 7.6-8.4)."""
    from tbem.kernels import treecode

    x, z = np.linspace(0, 1, 5), np.linspace(0, 0.6, 3)
    X, Z = np.meshgrid(x, z, indexing="ij")
    panels = PanelSet.from_corners(sheet_corners(np.stack([X, 0.1 * np.sin(3 * X) + 0.05 * Z, Z], -1)))
    strength = np.arange(1.0, 9.0)
    tree = PanelTree.build(panels, [(4, 2)], leaf_size=8)
    centre, radius = tree.geometry[0:3, 0], np.sqrt(tree.geometry[3, 0])
    direction = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])
    direct = {"doublet_velocity": kernels["taichi"].doublet_velocity, "doublet_potential":
              kernels["taichi"].doublet_potential, "source_velocity": kernels["taichi"].source_velocity}[what]
    fast = getattr(treecode, "tree_" + what)
    errors = []
    for f in (3, 6, 12, 24, 48):
        p = (centre + f * radius * direction)[None]
        exact, approx = direct(p, panels, strength), fast(p, tree, strength, theta=0.99)
        errors.append(np.linalg.norm(approx - exact) / np.linalg.norm(exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 7.0) & (ratios < 9.0)), ratios


@pytest.mark.parametrize("blend", [EXPANSION_BLEND, 0.0])
@pytest.mark.parametrize("what", ["doublet_velocity", "doublet_potential", "source_velocity"])
def test_taichi_treecode_matches_numpy_twin(kernels, what, blend):
    from tbem.kernels import treecode

    nodes, panels, mu = rolled_sheet(24, 8, length=6.0)
    tree = PanelTree.build(panels, [(24, 8)], leaf_size=4)
    rng = np.random.default_rng(3)
    points = nodes.reshape(-1, 3)[rng.choice(25 * 9, 40, replace=False)] + 0.01 * rng.standard_normal((40, 3))
    # A core of 0.3 makes the clearance (CORE_CLEARANCE r_c = 1.2) open nodes that theta alone would take.
    extra = {"core": VortexCore(0.3, "vatistas", 2.0)} if what in ("doublet_velocity", "source_velocity") else {}
    a = getattr(treecode, "tree_" + what)(points, tree, mu, theta=0.5, blend=blend, **extra)
    b = getattr(tref, "tree_" + what)(points, tree, mu, theta=0.5, blend=blend, **extra)
    np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-13 * np.max(np.abs(b)))


@pytest.mark.parametrize("blend", [-0.1, 1.0, float("nan"), True])
def test_an_invalid_blend_is_refused(kernels, blend):
    from tbem.kernels import treecode

    nodes, panels, mu = rolled_sheet(4, 4, length=2.0)
    with pytest.raises(ValueError, match="blend"):
        treecode.tree_doublet_potential(nodes.reshape(-1, 3), PanelTree.build(panels, [(4, 4)]), mu, theta=0.3,
                                        blend=blend)


def test_no_expansion_within_the_core_clearance(kernels):
    """A cluster of tiny cored rings (like the newest panel's sub-rows at the TE) one core radius
    from a receiver: theta alone would take its singular expansion there, O(1) wrong against the
    cored rings; the clearance of CORE_CLEARANCE core radii sums it exactly. Beyond the clearance
    the expansion's error is the truncation's plus the core's (r_c / h)^4 / 2."""
    from tbem.kernels import treecode

    x = np.linspace(0.0, 0.008, 5)
    X, Z = np.meshgrid(x, x, indexing="ij")
    nodes = np.stack([X, np.zeros_like(X), Z], -1)
    panels = PanelSet.from_corners(sheet_corners(nodes))
    mu = np.linspace(1.0, 2.0, 16)
    tree = PanelTree.build(panels, [(4, 4)], leaf_size=1)
    centre = np.array([0.004, 0.0, 0.004])
    # (distance, tolerance, what the singular expansion would miss there: (r_c / h)^4 / 2 = 3% at 2 r_c)
    for distance, tol, miss in ((0.05, 1e-12, 0.2), (0.1, 1e-12, 0.01), (0.6, 2e-3, 0.0)):
        p = (centre + np.array([0.0, distance, 0.0]))[None]
        assert np.sqrt(tree.geometry[3, 0]) < 0.3 * distance  # theta alone would expand the root
        exact = kernels["taichi"].doublet_velocity(p, panels, mu, core=CORE)
        fast = treecode.tree_doublet_velocity(p, tree, mu, theta=0.3, core=CORE)
        singular = kernels["taichi"].doublet_velocity(p, panels, mu)
        assert np.max(np.abs(fast - exact)) <= tol * np.max(np.abs(exact)), distance
        assert np.max(np.abs(singular - exact)) >= miss * np.max(np.abs(exact)), distance


def test_small_theta_is_the_exact_sum(kernels):
    nodes, panels, mu = rolled_sheet(30, 8, length=6.0)
    points = nodes.reshape(-1, 3)
    sheet = Sheet(panels, mu, ((30, 8),))
    exact = DirectEvaluator(core=CORE, far_field=False).velocity(points, [sheet])
    tree = TreeEvaluator(core=CORE, theta=1e-3).velocity(points, [sheet])
    np.testing.assert_allclose(tree, exact, rtol=0, atol=1e-13 * np.max(np.abs(exact)))


def test_treecode_error_on_a_rolled_up_sheet_of_12000_panels(kernels):
    """Max-norm error against the exact sums, relative to the largest value, on 12 000 panels.

    The second-order expansions are measured on this sheet (square-root tips, curled ends) at
    6.7e-5, 3.3e-4, 1.1e-3, 7.8e-3 (velocity at the nodes) and 4.8e-6, 1.9e-5, 4.9e-5, 2.7e-4
    (potential 0.05 off the sheet) for theta = 0.1, 0.15, 0.2, 0.3: at least third order in theta.
    On a rolled-up wake of the solver the velocity errors are smaller (docs/method.md §5.7).
    """
    nodes, panels, mu = rolled_sheet(400, 30)
    assert panels.num_panels >= 10_000
    sheet = Sheet(panels, mu, ((400, 30),))
    rng = np.random.default_rng(0)
    points = nodes.reshape(-1, 3)[rng.choice(401 * 31, 1500, replace=False)]
    exact = DirectEvaluator(core=CORE, far_field=False)
    ue = exact.velocity(points, [sheet])
    errors = [np.max(np.abs(TreeEvaluator(core=CORE, theta=theta).velocity(points, [sheet]) - ue)) / np.max(np.abs(ue))
              for theta in (0.15, 0.3)]
    assert errors[1] < 1.2e-2
    assert errors[0] / errors[1] < 1.0 / 6.0  # theta³ would be 1/8; measured 1/24
    off = points + np.array([0.0, 0.05, 0.0])
    phie = exact.potential(off, [sheet])
    phi = TreeEvaluator(core=CORE, theta=0.3).potential(off, [sheet])
    assert np.max(np.abs(phi - phie)) / np.max(np.abs(phie)) < 5e-4


@pytest.mark.parametrize("spanwise, periods", [
    (12, 2),  # the default suite's form: about 40 s instead of 105 s (the direct sum's run is the long one)
    pytest.param(16, 3, marks=pytest.mark.slow),
])
def test_loads_with_the_treecode_match_the_direct_sum(kernels, spanwise, periods):
    """C_T and eta of a free-wake run (default kinematics, N_c 12, 40 steps a period) with every
    wake evaluation on the treecode against the direct sum: the issue's bar is 0.05%; measured
    -0.004% / +0.006% at N_s 16 over 3 periods (docs/method.md §5.7), +0.008% / +0.004% at N_s 12
    over 2."""
    from tbem.config import Case, NumericsConfig
    from tbem.results import summary
    from tbem.unsteady import Simulation

    out = {}
    for mode in ("off", "on"):
        sim = Simulation(Case(numerics=NumericsConfig(chordwise=12, spanwise=spanwise, periods=periods,
                                                      fast_wake=mode)))
        sim.run()
        out[mode] = summary(sim)
    assert out["on"]["wake_evaluations"] == {"tree": None} and out["off"]["wake_evaluations"] == {"direct": None}
    for key in ("C_T", "eta"):
        assert abs(out["on"][key] / out["off"][key] - 1.0) < 5e-4, (key, out["on"][key], out["off"][key])


def test_the_treecode_is_smooth_in_the_receiver_position(kernels):
    """Along a line of 4001 receivers beside a sheet, the second differences of the treecode's
    potential are those of the exact potential (measured ratio 0.999): the blend of a node's
    expansion into its subtree leaves no jump where a receiver crosses rho = theta r. With a hard
    switch (blend 0) the ratio is 52. A smooth potential in the pose is what lets the
    strongly coupled pitch iteration converge to 1e-10 rad."""
    from tbem.kernels import treecode

    _, panels, mu = rolled_sheet(100, 30, length=7.5)
    tree = PanelTree.build(panels, [(100, 30)])
    s = np.linspace(0.0, 1.0, 4001)
    line = np.array([0.5, 1.6, -1.0])[None] + s[:, None] * np.array([6.0, 0.0, 2.0])[None]
    exact = np.max(np.abs(np.diff(kernels["taichi"].doublet_potential(line, panels, mu), 2)))
    smooth = np.max(np.abs(np.diff(treecode.tree_doublet_potential(line, tree, mu, theta=0.3), 2))) / exact
    hard = np.max(np.abs(np.diff(treecode.tree_doublet_potential(line, tree, mu, theta=0.3, blend=0.0), 2))) / exact
    assert smooth < 1.05
    assert hard > 10.0  # the jumps the blend removes


def test_auto_switches_by_receiver_panel_pairs():
    """``fast_wake = "auto"`` takes the treecode from its measured crossovers in receiver-panel
    pairs (AUTO_TREE_PAIRS), each evaluation kind with its own: many panels seen by few receivers
    stay on the direct sum, and the same panels seen by many receivers go to the treecode."""
    from tbem.wake_evaluation import AUTO_TREE_PAIRS, AutoEvaluator

    class Named:
        def __init__(self, name):
            self.name = name

        def potential(self, points, doublets):
            return self.name

        def velocity(self, points, doublets, sources=()):
            return self.name

    auto = AutoEvaluator(Named("direct"), Named("tree"))
    _, panels, mu = rolled_sheet(20, 30)  # 600 panels
    sheet = Sheet(panels, mu, ((20, 30),))
    for kind, call in (("potential", lambda pts: auto.potential(pts, [sheet])),
                       ("velocity", lambda pts: auto.velocity(pts, [sheet], [sheet]))):
        panels_seen = 600 if kind == "potential" else 1200
        below = -(-AUTO_TREE_PAIRS[kind] // panels_seen) - 1  # receivers just short of the crossover
        assert call(np.zeros((below, 3))) == "direct"
        assert call(np.zeros((below + 1, 3))) == "tree"
    assert auto.calls == {"direct": 2, "tree": 2}


def _segment_forest():
    """A forest of the solver's three grid kinds: a body surface, a sheet whose panel rows run
    against its node rows (as the newest panel's sub-rows do) and a rolled-up wake sheet."""
    from tbem.geometry.wing import rectangular_wing

    nodes, panels, mu = rolled_sheet(20, 30, length=2.0)
    wing = rectangular_wing(4.0, 1.0, num_chordwise=8, num_spanwise=6)
    reversed_rows = PanelSet.from_corners(sheet_corners(nodes[:6][::-1]).reshape(-1, 30, 4, 3)[::-1].reshape(-1, 4, 3))
    parts = [(wing.surface.panels, tuple(wing.surface.shape)), (reversed_rows, (5, 30)), (panels, (20, 30))]
    trees = [PanelTree.build(p, [shape]) for p, shape in parts]
    rng = np.random.default_rng(5)
    mu_all = np.concatenate([rng.standard_normal(wing.surface.num_panels), mu[:150], mu])
    return nodes, PanelTree.combine(trees), mu_all


def test_leaf_segments_are_the_rings(kernels):
    """The treecode sums a near leaf's doublet velocity as its unique segments (each shared edge
    once, with the difference of its two rings' strengths): on a body surface, a row-reversed
    sheet and a rolled-up wake, combined into one forest, it equals the ring-by-ring sum to
    round-off (1e-15 measured), on both backends; every leaf of these grids qualifies."""
    import dataclasses

    from tbem.kernels import treecode
    from tbem.kernels.tree import NEAR_SEGMENTS, NODE_LEAF

    nodes, tree, mu = _segment_forest()
    assert np.array_equal(tree.near[NEAR_SEGMENTS], tree.nodes[NODE_LEAF])
    rings = dataclasses.replace(tree, near=np.zeros_like(tree.near))
    points = nodes.reshape(-1, 3)[::11] + 0.01
    for theta in (0.3, 0.01):  # the treecode's and an all-near walk
        ring_sum = treecode.tree_doublet_velocity(points, rings, mu, theta=theta, core=CORE)
        scale = np.max(np.abs(ring_sum))
        for fast in (treecode, tref):
            segment_sum = fast.tree_doublet_velocity(points, tree, mu, theta=theta, core=CORE)
            np.testing.assert_allclose(segment_sum, ring_sum, rtol=0, atol=1e-13 * scale)


def test_leaves_that_share_no_corners_are_summed_ring_by_ring(kernels):
    """Panels that do not share their corners (here every other panel shifted) are no grid: no
    leaf takes the segment sum, and the treecode still equals the direct sum at theta -> 0."""
    from tbem.kernels import treecode
    from tbem.kernels.tree import NEAR_SEGMENTS, grid_cell_order

    nodes, panels, mu = rolled_sheet(6, 8, length=2.0)
    corners = panels.corners.copy()
    corners[::2] += np.array([0.0, 1e-3, 0.0])
    shifted = PanelSet.from_corners(corners)
    assert grid_cell_order(corners.reshape(6, 8, 4, 3)) is None
    tree = PanelTree.build(shifted, [(6, 8)])
    assert not tree.near[NEAR_SEGMENTS].any()
    points = nodes.reshape(-1, 3) + 0.02
    exact = DirectEvaluator(core=CORE, far_field=False).velocity(points, [Sheet(shifted, mu, ((6, 8),))])
    np.testing.assert_allclose(treecode.tree_doublet_velocity(points, tree, mu, theta=0.01, core=CORE), exact,
                               rtol=0, atol=1e-13 * np.max(np.abs(exact)))


def _solver_wake():
    """The last wake of the paper's passive s/c = 6 case (tbem 0.2.2, N_c 48, N_s 40, 80 steps a
    period, 4 periods, free wake frozen after a period): 12 760 rolled-up panels, stored in float32
    with its body's nodes (tests/data/rolled_wake_ppc_s6.npz)."""
    from pathlib import Path

    data = np.load(Path(__file__).parent / "data" / "rolled_wake_ppc_s6.npz")
    nodes, mu = data["wake_nodes"].astype(float), data["wake_mu"].astype(float)
    sheet = Sheet(PanelSet.from_corners(sheet_corners(nodes)), mu.ravel(), (mu.shape,))
    collocation = PanelSet.from_corners(sheet_corners(data["body_nodes"].astype(float))).centroid
    return nodes, sheet, collocation


def test_the_opening_ratio_puts_a_solver_wake_within_1e5_of_the_exact_sums(kernels):
    """``numerics.fast_wake_opening_ratio`` is the treecode's error control (docs/method.md §5.7).

    On a solver's rolled-up wake of 12 760 panels, max-norm errors against the exact sums relative
    to the largest value, measured:

    * theta = 0.06: the roll-up velocity at the nodes 4.2e-6 (at all 13 120 nodes 4.4e-6; 1.7e-3
      at the default 0.3), the potential 0.1 c beside every third node 8.9e-6;
    * theta = 0.03: the potential at the body's collocation points 4.3e-6. There 0.06 gives 7.4e-5:
      the far wake's alternating rings nearly cancel at the body, so the clusters' truncation errors,
      which add, are large against the small sum. The solver's direct sum (point forms beyond 25
      panel diameters) is 6.9e-5 off there too.
    """
    nodes, sheet, collocation = _solver_wake()
    assert sheet.panels.num_panels >= 10_000
    points = nodes.reshape(-1, 3)
    rng = np.random.default_rng(0)
    receivers = points[np.sort(rng.choice(len(points), 2000, replace=False))]
    beside = points[::3] + np.array([0.0, 0.1, 0.0])
    exact = DirectEvaluator(core=CORE, far_field=False)

    def error(fast, reference):
        return np.max(np.abs(fast - reference)) / np.max(np.abs(reference))

    fine, finer = TreeEvaluator(core=CORE, theta=0.06), TreeEvaluator(core=CORE, theta=0.03)
    assert error(fine.velocity(receivers, [sheet]), exact.velocity(receivers, [sheet])) < 1e-5
    assert error(fine.potential(beside, [sheet]), exact.potential(beside, [sheet])) < 1e-5
    assert error(finer.potential(collocation, [sheet]), exact.potential(collocation, [sheet])) < 1e-5


def test_a_case_sets_the_opening_ratio_and_its_outputs_record_it():
    """The case's fast_wake_opening_ratio reaches the treecode and auto's thresholds (scaled by
    sqrt(0.3 / theta) below 0.3), and out-of-range values are refused with the key and the range."""
    from tbem.config import Case, NumericsConfig
    from tbem.validation import InputError
    from tbem.wake_evaluation import AUTO_TREE_PAIRS, THETA, AutoEvaluator, evaluator_for

    assert Case().fast_wake_opening_ratio == THETA == 0.3
    assert "fast_wake_opening_ratio" not in Case().to_dict()["numerics"]  # case hashes stay
    case = Case(numerics=NumericsConfig(fast_wake_opening_ratio=0.075))
    assert case.fast_wake_opening_ratio == 0.075
    assert Case.from_dict(case.to_dict()).fast_wake_opening_ratio == 0.075
    auto = evaluator_for("auto", theta=case.fast_wake_opening_ratio)
    assert isinstance(auto, AutoEvaluator) and auto.tree.theta == 0.075
    assert auto.thresholds == {k: 2.0 * v for k, v in AUTO_TREE_PAIRS.items()}
    assert evaluator_for("auto", theta=0.5).thresholds == AUTO_TREE_PAIRS
    for bad in (0.0, 0.6, float("nan")):
        with pytest.raises(InputError, match="fast_wake_opening_ratio"):
            NumericsConfig(fast_wake_opening_ratio=bad)
