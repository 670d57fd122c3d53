"""PanelSet geometry: the component-row arithmetic of ``PanelSet.from_corners`` is bitwise the
row-wise (N, 3) arithmetic it replaced, the cached per-grid tree layout builds the same forest
in any grid order, and a growing grid's tables are not cached.

Why bitwise: a free wake amplifies round-off (a relative change of 1e-13 in the cluster moments
moves the starting vortex's nodes by up to 0.9 m after 120 steps, docs/method.md §10.4), so a
change of summation order in the panel geometry, which is rebuilt every step, would move the
regression pins (tests/regression_cases.py, rtol 1e-9) although no number got better or worse.
"""

import numpy as np
import pytest

from panel_samples import random_panels
from tbem.kernels import PanelSet
from tbem.kernels import tree as tree_module
from tbem.kernels.tree import NODE_END, NODE_LEAF, NODE_SKIP, NODE_START, PanelTree, _grid_layout
from tbem.wake import sheet_corners

FIELDS = ("corners", "projected", "centroid", "area_centroid", "normal", "area", "diameter", "table")


def _cross(a, b):
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def rowwise_panel_set(corners):
    """tbem 0.2.8's ``PanelSet.from_corners``, on (N, 3) rows: the reference."""
    corners = np.ascontiguousarray(corners, dtype=np.float64)
    p1, p2, p3, p4 = (corners[:, k] for k in range(4))
    d13, d24 = p3 - p1, p4 - p2
    vector_area = 0.5 * _cross(d13, d24)
    area = np.linalg.norm(vector_area, axis=1)
    normal = vector_area / area[:, None]
    centroid = corners.mean(axis=1)

    def split_centroid(a, b, c, d):
        t1 = 0.5 * np.linalg.norm(_cross(b - a, c - a), axis=1)
        t2 = 0.5 * np.linalg.norm(_cross(c - a, d - a), axis=1)
        return ((a + b + c) * t1[:, None] + (a + c + d) * t2[:, None]) / (3.0 * (t1 + t2)[:, None])

    area_centroid = 0.5 * (split_centroid(p1, p2, p3, p4) + split_centroid(p2, p3, p4, p1))
    offset = np.einsum("nkc,nc->nk", corners - centroid[:, None, :], normal)
    projected = corners - offset[:, :, None] * normal[:, None, :]
    diameter = np.maximum(np.linalg.norm(d13, axis=1), np.linalg.norm(d24, axis=1))
    table = np.concatenate([corners.reshape(-1, 12).T, projected.reshape(-1, 12).T, area_centroid.T, normal.T,
                            area[None], diameter[None]])
    return dict(corners=corners, projected=projected, centroid=centroid, area_centroid=area_centroid,
                normal=normal, area=area, diameter=diameter, table=table)


def rolled_nodes(rows=37, cols=11):
    x = np.linspace(0.0, 9.0, rows + 1)
    z = -2.0 * np.cos(np.pi * np.arange(cols + 1) / cols)
    X, Z = np.meshgrid(x, z, indexing="ij")
    Y = np.sin(2 * np.pi * X / 6.7) + 0.3 * np.sin(X) * Z**2 / 4 + 0.05 * np.sin(7 * X * Z)
    return np.stack([X, Y, Z], -1)


@pytest.mark.parametrize("corners", [
    random_panels(3001, seed=11, warp=0.05),
    random_panels(7, seed=12, warp=0.0, spread=300.0),
    sheet_corners(rolled_nodes()),
    np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]]),  # a degenerate quad
], ids=["warped", "far", "rolled-sheet", "triangle"])
def test_panel_geometry_is_bitwise_the_rowwise_arithmetic(corners):
    panels, reference = PanelSet.from_corners(corners), rowwise_panel_set(corners)
    for field in FIELDS:
        got, want = getattr(panels, field), reference[field]
        assert got.shape == want.shape and got.dtype == np.float64 and got.flags.c_contiguous, field
        assert np.array_equal(got, want), field


def test_panel_geometry_of_a_unit_square():
    square = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]])
    p = PanelSet.from_corners(square)
    assert p.area[0] == 1.0 and np.array_equal(p.normal[0], [0.0, 0.0, 1.0])
    assert np.array_equal(p.centroid[0], [0.5, 0.5, 0.0]) and np.allclose(p.area_centroid[0], [0.5, 0.5, 0.0])
    assert p.diameter[0] == np.sqrt(2.0) and np.array_equal(p.projected, square)


def _check_forest(tree, num_panels):
    assert np.array_equal(np.sort(tree.perm), np.arange(num_panels))
    nodes = tree.nodes
    for k in range(tree.num_nodes):
        start, end = nodes[NODE_START, k], nodes[NODE_END, k]
        if not nodes[NODE_LEAF, k]:  # children tile the parent's range
            left, right = k + 1, nodes[NODE_SKIP, k + 1]
            assert nodes[NODE_START, left] == start and nodes[NODE_END, right] == end
        corners = tree.panels.corners[tree.perm[start:end]].reshape(-1, 3)
        assert np.linalg.norm(corners - tree.geometry[0:3, k], axis=1).max() <= np.sqrt(tree.geometry[3, k]) * (1 + 1e-12)


def test_cached_grid_layouts_build_the_same_forest_in_any_order():
    """The per-grid layouts are cached by shape (read-only) and offset per forest: two grids in
    either order give the same trees, each other's panels moved by the first grid's size."""
    nodes = rolled_nodes(13, 7)
    panels = PanelSet.from_corners(sheet_corners(nodes))
    a = PanelTree.build(panels, [(7, 7), (6, 7)], leaf_size=4)
    swapped = PanelSet.from_corners(np.concatenate([panels.corners[49:], panels.corners[:49]]))
    b = PanelTree.build(swapped, [(6, 7), (7, 7)], leaf_size=4)
    _check_forest(a, 91)
    _check_forest(b, 91)
    root_b, na = b.nodes[NODE_SKIP, 0], a.nodes[NODE_SKIP, 0]  # b's second tree is a's first
    assert np.array_equal(b.perm[42:], a.perm[:49] + 42)
    assert np.array_equal(b.nodes[NODE_START, root_b:] - 42, a.nodes[NODE_START, :na])
    # The centres are differences of prefix sums over the whole forest: equal up to round-off.
    np.testing.assert_allclose(b.geometry[:, root_b:], a.geometry[:, :na], rtol=1e-12, atol=1e-12)
    layout = _grid_layout(7, 7, 4)
    assert all(not array.flags.writeable for array in layout)
    assert _grid_layout(7, 7, 4) is layout


def _tree_arrays(t):
    return [t.perm, t.nodes, t.geometry, t.depth, t.parent, t.near, t.leaf_nodes, t.leaf_edges]


def test_a_growing_grid_leaves_nothing_in_the_shape_caches():
    """The wake's frozen grid is a row longer at every step, so its shape does not recur within a
    run: its tables are built for the one tree and not cached (0.2.9 kept up to 256 of them, O(N)
    each: 73 MiB of a 320-step run's 270 MiB peak). Nor in the next case of the same mesh in one
    process (a sweep worker), whose wake shapes were last named a whole run of builds before. A
    shape that recurs (the body, the newest panel, the near rows) is cached from its second build
    on, and the tree is the same, bitwise, either way."""
    cols, leaf = 5, 4
    tree_module._seen_shapes.clear()
    for cache in (tree_module._grid_tree, tree_module._grid_layout, tree_module._grid_segments):
        cache.cache_clear()
    steady = PanelSet.from_corners(sheet_corners(rolled_nodes(3, cols)))  # a (3 x 5) grid every "step"
    first = PanelTree.build(steady, [(3, cols)], leaf_size=leaf)
    growing = range(4, tree_module.RECURRENCE_WINDOW + 10)  # never the steady grid's 3 rows
    for case in range(2):  # two cases of one mesh in one process
        for rows in growing:  # the growing wake beside the steady grid, one row more a step
            wake = PanelSet.from_corners(sheet_corners(rolled_nodes(rows, cols)))
            PanelTree.build(PanelSet.concatenate([steady, wake]), [(3, cols), (rows, cols)], leaf_size=leaf)
    info = tree_module._grid_layout.cache_info()
    assert info.currsize == 1 and (info.hits, info.misses) == (2 * len(growing) - 1, 1)  # the steady grid, cached at its second build
    assert tree_module._grid_tree.cache_info().currsize == 1
    assert tree_module._grid_segments.cache_info().currsize == 1
    again = PanelTree.build(steady, [(3, cols)], leaf_size=leaf)  # from the caches
    for x, y in zip(_tree_arrays(first), _tree_arrays(again)):
        assert np.array_equal(x, y)
    # A shape never named before is built uncached; named again at once, it is cached: the same tree.
    rows = tree_module.RECURRENCE_WINDOW + 20
    grown = PanelSet.from_corners(sheet_corners(rolled_nodes(rows, cols)))
    fresh = PanelTree.build(grown, [(rows, cols)], leaf_size=leaf)
    assert tree_module._grid_layout.cache_info().currsize == 1
    recurring = PanelTree.build(grown, [(rows, cols)], leaf_size=leaf)
    assert tree_module._grid_layout.cache_info().currsize == 2
    for x, y in zip(_tree_arrays(fresh), _tree_arrays(recurring)):
        assert np.array_equal(x, y)
