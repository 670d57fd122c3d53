"""A cluster tree over structured panel sheets, and the sheets' multipole moments (NumPy).

docs/method.md §5.7. The fast far field of the wake evaluations is a Barnes-Hut treecode: a
receiver takes a cluster of panels as one multipole expansion when the cluster's radius is below
``theta`` times its distance, and otherwise opens it; a leaf that is still too near is summed
panel by panel with the exact kernels (vortex rings with their core, exact solid angles and
source quads).

The sheets are structured grids (wake rows x strips, sub-rows x strips, the body's section x
span), so the tree needs no geometric sort: each grid is bisected in index space, the longer
index range first, down to leaves of at most ``leaf_size`` panels. Neighbouring indices are
neighbouring panels, so the clusters are compact even on a rolled-up sheet; where roll-up brings
far-apart indices together the tree is only slower, never wrong (the acceptance test uses each
cluster's true radius). Nodes are stored in pre-order with a skip pointer to the next node
outside their subtree, so a traversal needs no stack (the same loop runs on a GPU).

Moments of a cluster about its centre C, with delta = y - C and every panel taken as the flat
dipole (or source) layer it is, its own second area moment J included:

* dipoles (doublet panels, m = mu a): M_k = sum m_k, Q_kl = sum m_k delta_l,
  S_klm = sum mu n_k (A delta_l delta_m + J_lm);
* charges (source panels, q = sigma A): q, P_l = sum q delta_l, W_lm = sum sigma (A delta_l delta_m + J_lm).

The expansions (:mod:`tbem.kernels.elements`) are exact to second order in |delta| / r, so the
truncation error of a cluster falls like theta³.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from tbem.kernels.panels import PanelSet

#: Most panels in a leaf of the tree.
LEAF_SIZE = 8
#: Width of the blend between a node's expansion and its opened subtree, in the ratio
#: x = rho / (theta r): the expansion alone for x <= 1 - EXPANSION_BLEND, the subtree alone from
#: x >= 1, a smoothstep between (both traversals use it). A hard switch would make every evaluation
#: jump, by the node's truncation error, where a receiver crosses rho = theta r: the potential would
#: not be smooth in the pose, which stalls the strongly coupled pitch iteration (measured: the
#: passive s/c = 6 case at 160 steps a period stopped at |d theta| = 2.6e-8 rad) and puts noise
#: into dmu/dt.
EXPANSION_BLEND = 0.1
#: Core radii that a receiver keeps from every point of a cluster it takes as an expansion. The
#: expansions are of the singular kernels, the near field of the cored ones: within a few core
#: radii of a small cluster (the newest panel's sub-rows, the body's TE panels) the two differ by
#: O(1), and a cored segment's field differs from the singular one by (r_c / h)^4 / 2 (Vatistas,
#: n = 2) at a distance h. Measured on the passive s/c = 4 paper case's wake (N_c 20, N_s 30, 160
#: steps a period, 2 periods: 12 510 doublet panels with the body, 5 120 receivers), the roll-up
#: velocity's max-norm error relative to its largest value is 1.06e-2 at the TE without it, 2.8e-3
#: with 4 (about 2% more time: 0.36 s a call); the older rows' 1.6e-3 is the expansions'
#: truncation (docs/method.md §5.7).
CORE_CLEARANCE = 4.0
#: Most corner nodes of a leaf whose doublet near field is summed as unique segments (a 1 x 8 or
#: 8 x 1 block of the default leaf size); a leaf with more, or one whose panels do not share their
#: corners, is summed ring by ring.
MAX_LEAF_NODES = 18

# Rows of the node tables (structure of arrays, one column per node).
NODE_START, NODE_END, NODE_SKIP, NODE_LEAF = 0, 1, 2, 3  # int table
NODE_CENTRE, NODE_RADIUS2 = 0, 3  # geometry table: centre (3 rows), squared radius
DIPOLE_M, DIPOLE_Q, DIPOLE_S, DIPOLE_U, DIPOLE_W, DIPOLE_ROWS = 0, 3, 12, 39, 42, 45
CHARGE_Q, CHARGE_P, CHARGE_W, CHARGE_TRACE, CHARGE_ROWS = 0, 1, 4, 13, 14
# Rows of the near-field table (one column per node) and of the leaves' segment tables.
NEAR_SEGMENTS, NEAR_NODE_BEGIN, NEAR_NODE_END, NEAR_EDGE_BEGIN, NEAR_EDGE_END = 0, 1, 2, 3, 4
LEAF_NODE_PANEL, LEAF_NODE_CORNER = 0, 1
EDGE_A, EDGE_B, EDGE_P, EDGE_SIGN_P, EDGE_Q, EDGE_SIGN_Q = 0, 1, 2, 3, 4, 5

#: The corners of a unit grid cell in ring order, as (row, column) offsets of its nodes.
_CELL = ((0, 0), (0, 1), (1, 1), (1, 0))
#: The eight corner orders a quad of a structured grid can have (4 starting corners x 2 senses),
#: each with its sense o: +1 for the ring (0,0) -> (0,1) -> (1,1) -> (1,0) in index space.
CELL_ORDERS = tuple((tuple(_CELL[(start + o * k) % 4] for k in range(4)), o) for o in (1, -1) for start in range(4))


def check_leaf_size(leaf_size) -> int:
    """``leaf_size`` as an int >= 1, or a ValueError naming it (a leaf of 0 panels would bisect forever)."""
    if isinstance(leaf_size, bool) or not isinstance(leaf_size, (int, np.integer)) or leaf_size < 1:
        raise ValueError(f"leaf_size = {leaf_size!r} is invalid: it must be an integer >= 1 (panels per leaf)")
    return int(leaf_size)


def _build_grid_tree(rows: int, cols: int, leaf_size: int):
    """Pre-order nodes of one (rows x cols) grid, bisected in index space.

    Returns (r0, r1, c0, c1, depth, parent) arrays in pre-order (parent -1 for the root), read-only.
    The topology depends on the shape alone (:func:`_grid_tree` caches it for shapes that recur).
    """
    lv = [dict(r0=np.array([0]), r1=np.array([rows]), c0=np.array([0]), c1=np.array([cols]),
               code=np.array([0], dtype=np.int64), parent=np.array([-1]))]
    while True:
        cur = lv[-1]
        count = (cur["r1"] - cur["r0"]) * (cur["c1"] - cur["c0"])
        idx = np.nonzero(count > leaf_size)[0]
        if idx.size == 0:
            break
        r0, r1, c0, c1 = (cur[k][idx] for k in ("r0", "r1", "c0", "c1"))
        by_rows = (r1 - r0) >= (c1 - c0)
        mr, mc = (r0 + r1) // 2, (c0 + c1) // 2
        child = dict(
            r0=np.stack([r0, np.where(by_rows, mr, r0)], 1).ravel(),
            r1=np.stack([np.where(by_rows, mr, r1), r1], 1).ravel(),
            c0=np.stack([c0, np.where(by_rows, c0, mc)], 1).ravel(),
            c1=np.stack([np.where(by_rows, c1, mc), c1], 1).ravel(),
            code=np.stack([2 * cur["code"][idx], 2 * cur["code"][idx] + 1], 1).ravel(),
            parent=np.repeat(idx, 2),
        )
        lv.append(child)
    deepest = len(lv) - 1
    keys = np.concatenate([level["code"] << (deepest - d) for d, level in enumerate(lv)])
    depth = np.concatenate([np.full(level["code"].size, d) for d, level in enumerate(lv)])
    order = np.lexsort((depth, keys))  # pre-order: by left-aligned path code, a parent before its children
    pre = np.empty(order.size, dtype=np.int64)
    pre[order] = np.arange(order.size)
    offsets = np.cumsum([0] + [level["code"].size for level in lv])
    parent_flat = np.concatenate([level["parent"] + (offsets[d - 1] if d else 0) for d, level in enumerate(lv)])
    parent = np.where(parent_flat < 0, -1, pre[np.maximum(parent_flat, 0)])
    cat = {k: np.concatenate([level[k] for level in lv]) for k in ("r0", "r1", "c0", "c1")}
    out = (cat["r0"][order], cat["r1"][order], cat["c0"][order], cat["c1"][order], depth[order], parent[order])
    for a in out:
        a.flags.writeable = False
    return out


def _build_grid_layout(topology, cols: int, leaf_size: int):
    """The node table of one grid of ``cols`` columns with grid-local indices, from its topology
    (:func:`_build_grid_tree`): (start, end, skip, leaf, depth, parent, perm), read-only.

    ``start:end`` is each node's range of ``perm``, the grid's panels (row-major index) leaf by
    leaf, each leaf block row-major; ``skip`` the next node outside its subtree. Like the topology,
    it depends on the shape alone (:func:`_grid_layout` caches it for shapes that recur).
    """
    r0, r1, c0, c1, depth, parent = topology
    count = (r1 - r0) * (c1 - c0)
    leaf = count <= leaf_size
    size = np.ones(r0.size, dtype=np.int64)
    for d in range(int(depth.max()), 0, -1):
        at = np.nonzero(depth == d)[0]
        np.add.at(size, parent[at], size[at])
    skip = np.arange(r0.size) + size
    leaf_counts = np.where(leaf, count, 0)
    start = np.concatenate([[0], np.cumsum(leaf_counts)[:-1]])
    # Panels of each leaf, block row-major.
    lf = np.nonzero(leaf)[0]
    reps = np.repeat(lf, count[lf])
    local = np.arange(reps.size) - np.repeat(start[lf], count[lf])
    width = (c1 - c0)[reps]
    perm = (r0[reps] + local // width) * cols + c0[reps] + local % width
    out = (start, start + count, skip, leaf, depth, parent, perm)
    for a in out:
        a.flags.writeable = False
    return out


def _child_levels(depth: np.ndarray, parent: np.ndarray):
    """Per depth, deepest first: the (first, second) children of the level's parents, so that an
    update of the parents from one of the two index sets never names a parent twice."""
    out = []
    for d in range(int(depth.max()), 0, -1):
        at = np.nonzero(depth == d)[0]
        first = at == parent[at] + 1  # in pre-order the first child follows its parent
        out.append((at[first], at[~first]))
    return out


def _cell_order_holds(corners: np.ndarray, order) -> bool:
    rows, cols = corners.shape[:2]
    nodes = np.empty((rows + 1, cols + 1, 3))
    for k, (di, dj) in enumerate(order):
        nodes[di:di + rows, dj:dj + cols] = corners[:, :, k]
    return all(np.array_equal(nodes[di:di + rows, dj:dj + cols], corners[:, :, k]) for k, (di, dj) in enumerate(order))


def grid_cell_order(corners: np.ndarray) -> int | None:
    """The corner order of a structured grid's panels, (rows, cols, 4, 3): the index of the entry
    of :data:`CELL_ORDERS` under which every corner is bitwise the node it names, or None where
    the panels do not share their corners that way (then no segment is shared). The candidates
    are screened on the grid's first 3 x 3 panels; only a survivor is checked on the whole grid."""
    # Always the first order that holds, in a fixed sequence: a grid of one row or one column
    # satisfies several, whose segment sums differ by round-off, so the choice must not depend on
    # anything but the grid (a sweep's worker gives the results of a local run, bitwise).
    corner = corners[:3, :3]
    flat = corner.reshape(-1, 3)
    screened = np.all(flat[None] == flat[_first_writers(*corner.shape[:2])], axis=(1, 2))  # (orders,)
    for index in np.flatnonzero(screened):
        if _cell_order_holds(corners, CELL_ORDERS[index][0]):
            return int(index)
    return None


@lru_cache(maxsize=16)
def _first_writers(rows: int, cols: int) -> np.ndarray:
    """For a (rows x cols) block and each entry of :data:`CELL_ORDERS`: the flat (panel, corner)
    index of the first corner that names the same grid node as each corner, (orders, rows*cols*4).
    A corner order holds on the block exactly when every corner equals its node's first writer
    (the screen of :func:`grid_cell_order`, all orders in one comparison)."""
    out = np.empty((len(CELL_ORDERS), rows * cols * 4), dtype=np.int64)
    for index, (order, _) in enumerate(CELL_ORDERS):
        first = {}
        for i in range(rows):
            for j in range(cols):
                for k, (di, dj) in enumerate(order):
                    flat = (i * cols + j) * 4 + k
                    out[index, flat] = first.setdefault((i + di, j + dj), flat)
    out.flags.writeable = False
    return out


@lru_cache(maxsize=64)
def _block_segments(h: int, w: int, cell: int):
    """The unique segments of an h x w block of grid panels with the corner order
    ``CELL_ORDERS[cell]`` (the block's vortex rings merged).

    Returns ``(node_panel, node_corner, edges)``: for each of the (h + 1)(w + 1) block nodes, row-major,
    the block panel (row-major index) and corner that hold it; and ``edges`` (6, E) int: the local
    nodes a -> b of each segment and the block panels P, Q (-1: none) whose rings run along it, with
    the senses (+1, -1, 0 for none) in which they do. The rings' velocity is then
    -sum_e (s_P mu_P + s_Q mu_Q) u_seg(a -> b) (:func:`tbem.kernels.elements.doublet_quad_velocity`
    is -mu sum_k u_seg(P_k -> P_k+1)).
    """
    order, sense = CELL_ORDERS[cell]
    corner_of = {offset: k for k, offset in enumerate(order)}
    node_panel, node_corner = [], []
    for a in range(h + 1):
        for b in range(w + 1):
            pa, pb = min(a, h - 1), min(b, w - 1)
            node_panel.append(pa * w + pb)
            node_corner.append(corner_of[(a - pa, b - pb)])
    edges = []
    node = lambda a, b: a * (w + 1) + b  # noqa: E731
    # A cell's ring (sense +1) runs (0,0)->(0,1) and (0,1)->(1,1) forwards, (1,0)->(1,1) and
    # (0,0)->(1,0) backwards; the senses below are those of the canonical directions.
    for a in range(h + 1):  # segments along a node row: (a, b) -> (a, b + 1)
        for b in range(w):
            P = (a * w + b, sense) if a < h else (-1, 0)
            Q = ((a - 1) * w + b, -sense) if a > 0 else (-1, 0)
            if P[0] < 0:
                P, Q = Q, P
            edges.append((node(a, b), node(a, b + 1), P[0], P[1], Q[0], Q[1]))
    for b in range(w + 1):  # segments along a node column: (a, b) -> (a + 1, b)
        for a in range(h):
            P = (a * w + b, -sense) if b < w else (-1, 0)
            Q = (a * w + b - 1, sense) if b > 0 else (-1, 0)
            if P[0] < 0:
                P, Q = Q, P
            edges.append((node(a, b), node(a + 1, b), P[0], P[1], Q[0], Q[1]))
    return np.array(node_panel), np.array(node_corner), np.array(edges, dtype=np.int64).T


def _build_grid_segments(topology, cols: int, leaf_size: int, cell: int):
    """The segment tables of one grid of ``cols`` columns, of topology ``topology``
    (:func:`_build_grid_tree`), whose panels share their corners in the order
    ``CELL_ORDERS[cell]``: ``(counts, leaf_nodes, leaf_edges)`` with panel indices local to the grid
    (row-major) and every leaf's nodes and segments consecutive, in pre-order; ``counts`` (2,
    n_nodes) holds each node's number of leaf nodes and segments (0 for a node summed ring by ring).
    They depend on the shape alone (:func:`_grid_segments` caches them for shapes that recur;
    read-only arrays)."""
    r0, r1, c0, c1, _, _ = topology
    h, w = r1 - r0, c1 - c0
    fits = (h * w <= leaf_size) & ((h + 1) * (w + 1) <= MAX_LEAF_NODES)  # the leaves that fit
    counts = np.zeros((2, r0.size), dtype=np.int64)
    groups = []
    for hh, ww in sorted(set(zip(h[fits].tolist(), w[fits].tolist()))):
        pick = np.nonzero(fits & (h == hh) & (w == ww))[0]
        node_panel, node_corner, edges = _block_segments(hh, ww, cell)
        counts[0, pick], counts[1, pick] = node_panel.size, edges.shape[1]
        groups.append((pick, node_panel, node_corner, edges, ww))
    node_at = np.cumsum(counts[0]) - counts[0]
    edge_at = np.cumsum(counts[1]) - counts[1]
    leaf_nodes = np.zeros((2, int(counts[0].sum())), dtype=np.int64)
    leaf_edges = np.zeros((6, int(counts[1].sum())), dtype=np.int64)
    for pick, node_panel, node_corner, edges, ww in groups:
        first = r0[pick] * cols + c0[pick]  # grid index of each leaf's block panel (0, 0)

        def grid_index(local):
            return first[:, None] + (local // ww)[None] * cols + (local % ww)[None]

        at = node_at[pick][:, None] + np.arange(node_panel.size)[None]
        leaf_nodes[LEAF_NODE_PANEL, at] = grid_index(node_panel)
        leaf_nodes[LEAF_NODE_CORNER, at] = node_corner[None]
        at = edge_at[pick][:, None] + np.arange(edges.shape[1])[None]
        leaf_edges[EDGE_A, at], leaf_edges[EDGE_B, at] = edges[EDGE_A][None], edges[EDGE_B][None]
        leaf_edges[EDGE_P, at], leaf_edges[EDGE_SIGN_P, at] = grid_index(edges[EDGE_P]), edges[EDGE_SIGN_P][None]
        leaf_edges[EDGE_Q, at] = np.where(edges[EDGE_Q] >= 0, grid_index(np.maximum(edges[EDGE_Q], 0)), -1)
        leaf_edges[EDGE_SIGN_Q, at] = edges[EDGE_SIGN_Q][None]
    counts, leaf_nodes, leaf_edges = (a.astype(np.int32) for a in (counts, leaf_nodes, leaf_edges))
    for a in (counts, leaf_nodes, leaf_edges):
        a.flags.writeable = False
    return counts, leaf_nodes, leaf_edges


#: Entries of each shape cache below. Only shapes that recur enter them (:class:`_GridTables`): a
#: run's body, newest panel and near rows (a few shapes with the default wake_resolution of 10,
#: about 20 at its largest, 64). Each entry is O(N) of its grid.
SHAPE_CACHE_ENTRIES = 32
#: A shape recurs when a build names it within this many tree builds of the last one that did. A
#: step builds two or three trees (the frozen wake, the newest panel; the body's moves with it),
#: so the shapes a run keeps come back within a few builds, while a growing wake shape comes back,
#: if at all, only in the next case of the same mesh in one process (a sweep worker, a ladder),
#: a whole run of builds later, and stays out of the caches there too.
RECURRENCE_WINDOW = 32
#: Grid shapes that recent builds named, with the build that last did, least recent first.
SEEN_SHAPES_ENTRIES = 4096


@lru_cache(maxsize=SHAPE_CACHE_ENTRIES)
def _grid_tree(rows: int, cols: int, leaf_size: int):
    """:func:`_build_grid_tree`, cached (read-only arrays)."""
    return _build_grid_tree(rows, cols, leaf_size)


@lru_cache(maxsize=SHAPE_CACHE_ENTRIES)
def _grid_layout(rows: int, cols: int, leaf_size: int):
    """:func:`_build_grid_layout` of the (rows x cols) grid, cached (read-only arrays)."""
    return _build_grid_layout(_grid_tree(rows, cols, leaf_size), cols, leaf_size)


@lru_cache(maxsize=SHAPE_CACHE_ENTRIES)
def _grid_segments(rows: int, cols: int, leaf_size: int, cell: int):
    """:func:`_build_grid_segments` of the (rows x cols) grid, cached (read-only arrays)."""
    return _build_grid_segments(_grid_tree(rows, cols, leaf_size), cols, leaf_size, cell)


_seen_shapes: OrderedDict = OrderedDict()
_builds = [0]  # tree builds so far in this process (PanelTree.build counts them)


class _GridTables:
    """The tables of one (rows x cols) grid that depend on its shape alone, for one tree build.

    A shape that a build named within :data:`RECURRENCE_WINDOW` builds takes them from the shape
    caches; any other computes them once for this build and leaves nothing behind. The wake's
    frozen grid is a row longer at every step, so its shape does not come back within a run:
    cached, every step's tables stayed in memory until the caches evicted them (up to 256
    topologies of the run's growing wake, tbem 0.2.9), O(N) each, for nothing. The body, the
    newest panel and the near rows keep their shapes, and hit the caches from their second build
    on. Either way the tables are the same arrays, bitwise.
    """

    def __init__(self, rows: int, cols: int, leaf_size: int) -> None:
        self.rows, self.cols, self.leaf_size = rows, cols, leaf_size
        key, build = (rows, cols, leaf_size), _builds[0]
        last = _seen_shapes.get(key)
        self.recurring = last is not None and build - last <= RECURRENCE_WINDOW
        _seen_shapes[key] = build
        _seen_shapes.move_to_end(key)
        while len(_seen_shapes) > SEEN_SHAPES_ENTRIES:
            _seen_shapes.popitem(last=False)
        self._topology = None

    def topology(self):
        """(r0, r1, c0, c1, depth, parent): :func:`_build_grid_tree`."""
        if self.recurring:
            return _grid_tree(self.rows, self.cols, self.leaf_size)
        if self._topology is None:
            self._topology = _build_grid_tree(self.rows, self.cols, self.leaf_size)
        return self._topology

    def layout(self):
        """(start, end, skip, leaf, depth, parent, perm): :func:`_build_grid_layout`."""
        if self.recurring:
            return _grid_layout(self.rows, self.cols, self.leaf_size)
        return _build_grid_layout(self.topology(), self.cols, self.leaf_size)

    def segments(self, cell: int):
        """(counts, leaf_nodes, leaf_edges): :func:`_build_grid_segments`."""
        if self.recurring:
            return _grid_segments(self.rows, self.cols, self.leaf_size, cell)
        return _build_grid_segments(self.topology(), self.cols, self.leaf_size, cell)


def _shift_segments(leaf_nodes: np.ndarray, leaf_edges: np.ndarray, base: int):
    """Copies of segment tables (int64) whose panel indices are moved by ``base`` (where their
    panels start in a larger panel set); an absent panel Q stays -1."""
    leaf_nodes, leaf_edges = leaf_nodes.astype(np.int64), leaf_edges.astype(np.int64)
    leaf_nodes[LEAF_NODE_PANEL] += base
    leaf_edges[EDGE_P] += base
    leaf_edges[EDGE_Q] = np.where(leaf_edges[EDGE_Q] >= 0, leaf_edges[EDGE_Q] + base, -1)
    return leaf_nodes, leaf_edges


def _leaf_segments(panels: PanelSet, grids, tables):
    """The near-field table and the leaves' segment tables of a forest over ``grids`` (see
    :class:`PanelTree`), from each grid's :class:`_GridTables` ``tables``: its segment tables, offset
    to the forest, where its panels share their corners; its nodes summed ring by ring where they
    do not."""
    counts, nodes, edges, base = [], [], [], 0
    for (rows, cols), table in zip(grids, tables):
        cell = grid_cell_order(panels.corners[base:base + rows * cols].reshape(rows, cols, 4, 3))
        if cell is None:
            counts.append(np.zeros((2, table.topology()[0].size), dtype=np.int64))
        else:
            c, n, e = table.segments(cell)
            counts.append(c)
            n, e = _shift_segments(n, e, base)
            nodes.append(n)
            edges.append(e)
        base += rows * cols
    counts = np.concatenate(counts, axis=1)
    near = np.zeros((5, counts.shape[1]), dtype=np.int64)
    near[NEAR_SEGMENTS] = counts[1] > 0
    near[NEAR_NODE_BEGIN] = np.cumsum(counts[0]) - counts[0]  # the leaves' ranges, in pre-order
    near[NEAR_NODE_END] = near[NEAR_NODE_BEGIN] + counts[0]
    near[NEAR_EDGE_BEGIN] = np.cumsum(counts[1]) - counts[1]
    near[NEAR_EDGE_END] = near[NEAR_EDGE_BEGIN] + counts[1]
    pad = [np.zeros((2, 1), dtype=np.int64)], [np.zeros((6, 1), dtype=np.int64)]  # never empty (Taichi)
    return (np.ascontiguousarray(near.astype(np.int32)),
            np.ascontiguousarray(np.concatenate(nodes + pad[0], axis=1).astype(np.int32)),
            np.ascontiguousarray(np.concatenate(edges + pad[1], axis=1).astype(np.int32)))


def _second_area_moments(panels: PanelSet) -> np.ndarray:
    """Central second area moment J of each flat (projected) panel about its area centroid, (N, 3, 3). [m⁴]

    Two triangles (q1, q2, q3) and (q1, q3, q4): a triangle of area A and centroid g has
    ``int (y - g)(y - g)^T dA = (A / 12) sum_i (v_i - g)(v_i - g)^T``; the parallel-axis theorem
    moves each to the panel's area centroid.
    """
    q = panels.projected
    c = panels.area_centroid
    out = np.zeros((panels.num_panels, 3, 3))
    for a, b, d in ((0, 1, 2), (0, 2, 3)):
        v = q[:, [a, b, d]]
        g = v.mean(axis=1)
        area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
        dv = v - g[:, None]
        out += (area / 12.0)[:, None, None] * np.einsum("nvi,nvj->nij", dv, dv)
        t = g - c
        out += area[:, None, None] * t[:, :, None] * t[:, None, :]
    return out


@dataclass(frozen=True)
class PanelTree:
    """A forest of cluster trees over a panel set made of structured grids.

    Attributes
    ----------
    panels : PanelSet
        The panels, in the caller's order.
    perm : ndarray of shape (N,)
        Panel indices in tree order: every node covers ``perm[start:end]``.
    nodes : ndarray of shape (4, n_nodes), int64
        Rows start, end, skip (the next node outside the subtree), leaf flag; pre-order.
    geometry : ndarray of shape (4, n_nodes)
        Rows centre (3) and squared radius: every point of the node's panels lies within the
        radius of the centre. [m], [m²]
    depth, parent : ndarray of shape (n_nodes,)
        Depth in its tree and the parent's node index (-1 for a root).
    near, leaf_nodes, leaf_edges : ndarray, int32
        The doublet near field as unique segments (docs/method.md §5.7): a leaf whose panels share
        their corners (a block of a structured grid) lists its corner nodes once, each as (panel,
        corner) of the panel table, and its segments once, each with the one or two panels whose
        rings run along it and their senses; ``near`` holds per node the flag (1: segments, 0:
        summed ring by ring) and the two ranges.
    """

    panels: PanelSet
    perm: np.ndarray
    nodes: np.ndarray
    geometry: np.ndarray
    depth: np.ndarray
    parent: np.ndarray
    _delta: np.ndarray  # (N, 3) panel area centroid - its leaf's centre, tree order
    _leaf_of: np.ndarray  # (N,) leaf node of each panel, tree order
    _J: np.ndarray  # (N, 3, 3) second area moments, tree order
    near: np.ndarray  # (5, n_nodes) int32: segments flag, leaf_nodes range, leaf_edges range
    leaf_nodes: np.ndarray  # (2, L) int32: panel (caller's order) and corner of each leaf node
    leaf_edges: np.ndarray  # (6, E) int32: local nodes a, b; panels P, Q (-1: none) and their senses

    @cached_property
    def _levels(self):
        return _child_levels(self.depth, self.parent)

    @property
    def num_nodes(self) -> int:
        """Nodes of the forest."""
        return self.nodes.shape[1]

    @classmethod
    def build(cls, panels: PanelSet, grids=None, leaf_size: int = LEAF_SIZE, *,
              second_moments=None) -> "PanelTree":
        """Build the forest of ``panels``, consecutive structured grids of (rows, cols) panels.

        Parameters
        ----------
        panels : PanelSet
            N panels, grid after grid, each grid row-major.
        grids : sequence of (int, int) or None
            The grids' shapes, summing to N; None takes the panels as one (N x 1) grid.
        leaf_size : int
            Most panels per leaf.
        second_moments : callable or None
            ``f(panels) -> (N, 3, 3)``, the panels' second area moments; None: the NumPy
            :func:`_second_area_moments` (the Taichi evaluators pass
            :func:`tbem.kernels.tree_moments.second_area_moments`).
        """
        check_leaf_size(leaf_size)
        n = panels.num_panels
        grids = [(n, 1)] if grids is None else [(int(r), int(c)) for r, c in grids if r * c > 0]
        if sum(r * c for r, c in grids) != n:
            raise ValueError(f"grids {grids} hold {sum(r * c for r, c in grids)} panels, the panel set {n}")
        parts, base, node_base = [], 0, 0
        _builds[0] += 1
        tables = [_GridTables(rows, cols, leaf_size) for rows, cols in grids]
        for (rows, cols), table in zip(grids, tables):
            start, end, skip, leaf, depth, parent, perm = table.layout()
            parts.append((start + base, end + base, skip + node_base, leaf, depth,
                          np.where(parent < 0, -1, parent + node_base), perm + base))
            base += rows * cols
            node_base += start.size
        start, end, skip, leaf, depth, parent, perm = (np.concatenate([p[k] for p in parts]) for k in range(7))
        perm = np.ascontiguousarray(perm.astype(np.int32))
        nodes = np.ascontiguousarray(np.stack([start, end, skip, leaf.astype(np.int64)]).astype(np.int32))

        # Centres: area-weighted means of the panel area centroids; radii from the panel corners.
        area = panels.area[perm]
        cen = panels.area_centroid[perm]
        cs_a = np.concatenate([[0.0], np.cumsum(area)])
        cs_ac = np.concatenate([np.zeros((1, 3)), np.cumsum(area[:, None] * cen, axis=0)])
        centre = (cs_ac[end] - cs_ac[start]) / (cs_a[end] - cs_a[start])[:, None]
        leaves = np.nonzero(leaf)[0]
        leaf_of = np.repeat(leaves, end[leaves] - start[leaves])
        corners = panels.corners[perm]
        reach = np.max(np.linalg.norm(corners - centre[leaf_of][:, None, :], axis=2), axis=1)
        radius = np.zeros(start.size)
        radius[leaves] = np.maximum.reduceat(reach, start[leaves])
        for side in _child_levels(depth, parent):
            for at in side:
                bound = np.linalg.norm(centre[at] - centre[parent[at]], axis=1) + radius[at]
                radius[parent[at]] = np.maximum(radius[parent[at]], bound)
        geometry = np.ascontiguousarray(np.concatenate([centre.T, (radius ** 2)[None]]))
        delta = cen - centre[leaf_of]
        J = (second_moments or _second_area_moments)(panels)[perm]
        return cls(panels, perm, nodes, geometry, depth, parent, delta, leaf_of, J,
                   *_leaf_segments(panels, grids, tables))

    @classmethod
    def combine(cls, trees) -> "PanelTree":
        """One forest of several trees, over the concatenation of their panel sets (nothing rebuilt)."""
        trees = list(trees)
        if len(trees) == 1:
            return trees[0]
        panel_base = np.cumsum([0] + [t.panels.num_panels for t in trees])
        node_base = np.cumsum([0] + [t.num_nodes for t in trees])
        nodes = []
        for t, pb, nb in zip(trees, panel_base, node_base):
            block = t.nodes.astype(np.int64)
            block[NODE_START] += pb
            block[NODE_END] += pb
            block[NODE_SKIP] += nb
            nodes.append(block)
        cat = np.concatenate
        node_at = np.cumsum([0] + [t.leaf_nodes.shape[1] for t in trees])
        edge_at = np.cumsum([0] + [t.leaf_edges.shape[1] for t in trees])
        near, leaf_nodes, leaf_edges = [], [], []
        for t, pb, na, ea in zip(trees, panel_base, node_at, edge_at):
            block = t.near.astype(np.int64)
            block[NEAR_NODE_BEGIN:NEAR_NODE_END + 1] += na
            block[NEAR_EDGE_BEGIN:NEAR_EDGE_END + 1] += ea
            near.append(block)
            ln, le = _shift_segments(t.leaf_nodes, t.leaf_edges, pb)
            leaf_nodes.append(ln)
            leaf_edges.append(le)
        return cls(PanelSet.concatenate([t.panels for t in trees]),
                   np.ascontiguousarray(cat([t.perm + pb for t, pb in zip(trees, panel_base)]).astype(np.int32)),
                   np.ascontiguousarray(cat(nodes, axis=1).astype(np.int32)),
                   np.ascontiguousarray(cat([t.geometry for t in trees], axis=1)),
                   cat([t.depth for t in trees]),
                   cat([np.where(t.parent < 0, -1, t.parent + nb) for t, nb in zip(trees, node_base)]),
                   cat([t._delta for t in trees]), cat([t._leaf_of + nb for t, nb in zip(trees, node_base)]),
                   cat([t._J for t in trees]),
                   *(np.ascontiguousarray(cat(x, axis=1).astype(np.int32)) for x in (near, leaf_nodes, leaf_edges)))

    def leaf_segments(self, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The leaves' segments for doublet strengths ``mu`` (N,) [m²/s], as the walk takes them:
        node positions (3, L) [m], segment end nodes (2, E) (local to their leaf) and circulations
        s_P mu_P + s_Q mu_Q (E,) [m²/s]."""
        ln, le = self.leaf_nodes, self.leaf_edges
        pos = np.ascontiguousarray(self.panels.corners[ln[LEAF_NODE_PANEL], ln[LEAF_NODE_CORNER]].T)
        mu = np.asarray(mu, dtype=float)
        gamma = le[EDGE_SIGN_P] * mu[le[EDGE_P]] + np.where(le[EDGE_Q] >= 0, le[EDGE_SIGN_Q] * mu[np.maximum(le[EDGE_Q], 0)], 0.0)
        return pos, np.ascontiguousarray(le[EDGE_A:EDGE_B + 1]), np.ascontiguousarray(gamma)

    # ---- moments ---------------------------------------------------------------------------------
    def _upward(self, leaf_moments, translate):
        """Node moments from the leaves' by the translation theorem, deepest level first."""
        n_nodes = self.num_nodes
        out = np.zeros((n_nodes,) + leaf_moments.shape[1:])
        leaves = np.nonzero(self.nodes[NODE_LEAF])[0]
        out[leaves] = leaf_moments
        centre = self.geometry[NODE_CENTRE:NODE_CENTRE + 3].T
        for side in self._levels:  # no parent twice in one side: plain +=
            for at in side:
                parent = self.parent[at]
                out[parent] += translate(out[at], centre[at] - centre[parent])
        return out

    def moved(self, panels: PanelSet, rotation: np.ndarray, translation: np.ndarray) -> "PanelTree":
        """This tree after the rigid motion x -> R x + t of its panels (``panels``: the moved set,
        e.g. ``self.panels.moved(R, t)``); the topology and the radii are kept."""
        R = np.asarray(rotation, dtype=float)
        centre = self.geometry[0:3].T @ R.T + np.asarray(translation, dtype=float)
        geometry = np.ascontiguousarray(np.concatenate([centre.T, self.geometry[3:4]]))
        J = np.einsum("ij,njk,lk->nil", R, self._J, R)
        return PanelTree(panels, self.perm, self.nodes, geometry, self.depth, self.parent, self._delta @ R.T,
                         self._leaf_of, J, self.near, self.leaf_nodes, self.leaf_edges)

    def dipole_moments(self, mu: np.ndarray) -> np.ndarray:
        """Dipole moments of every node for doublet strengths ``mu`` (N,) [m²/s]: (45, n_nodes).

        Rows: M (3), Q (9, k l), S (27, k l m), u_m = S_kkm (3), w_k = S_kll (3).
        """
        mu = np.asarray(mu, dtype=float)[self.perm]
        a = self.panels.vector_area[self.perm]
        m = mu[:, None] * a
        d = self._delta
        q = m[:, :, None] * d[:, None, :]
        s = m[:, :, None, None] * d[:, None, :, None] * d[:, None, None, :] \
            + (mu[:, None] * self.panels.normal[self.perm])[:, :, None, None] * self._J[:, None, :, :]
        start = self.nodes[NODE_START][np.nonzero(self.nodes[NODE_LEAF])[0]]
        leaf = np.concatenate([np.add.reduceat(x.reshape(len(mu), -1), start, axis=0) for x in (m, q, s)], axis=1)

        def translate(mom, t):
            M, Q, S = mom[:, 0:3], mom[:, 3:12].reshape(-1, 3, 3), mom[:, 12:39].reshape(-1, 3, 3, 3)
            Q2 = Q + M[:, :, None] * t[:, None, :]
            S2 = (S + Q[:, :, :, None] * t[:, None, None, :] + Q[:, :, None, :] * t[:, None, :, None]
                  + M[:, :, None, None] * t[:, None, :, None] * t[:, None, None, :])
            return np.concatenate([M, Q2.reshape(-1, 9), S2.reshape(-1, 27)], axis=1)

        mom = self._upward(leaf, translate)
        S = mom[:, 12:39].reshape(-1, 3, 3, 3)
        u = np.einsum("nkkm->nm", S)
        w = np.einsum("nkll->nk", S)
        return np.ascontiguousarray(np.concatenate([mom, u, w], axis=1).T)

    def charge_moments(self, sigma: np.ndarray) -> np.ndarray:
        """Charge moments of every node for source strengths ``sigma`` (N,) [m/s]: (14, n_nodes).

        Rows: q (1), P (3), W (9, l m), trace W (1).
        """
        sigma = np.asarray(sigma, dtype=float)[self.perm]
        q = sigma * self.panels.area[self.perm]
        d = self._delta
        p = q[:, None] * d
        w = q[:, None, None] * d[:, :, None] * d[:, None, :] + sigma[:, None, None] * self._J
        start = self.nodes[NODE_START][np.nonzero(self.nodes[NODE_LEAF])[0]]
        leaf = np.concatenate([np.add.reduceat(x.reshape(len(q), -1), start, axis=0) for x in (q[:, None], p, w)],
                              axis=1)

        def translate(mom, t):
            qq, P, W = mom[:, 0:1], mom[:, 1:4], mom[:, 4:13].reshape(-1, 3, 3)
            W2 = W + P[:, :, None] * t[:, None, :] + t[:, :, None] * P[:, None, :] + qq[:, :, None] * t[:, :, None] * t[:, None, :]
            return np.concatenate([qq, P + qq * t, W2.reshape(-1, 9)], axis=1)

        mom = self._upward(leaf, translate)
        trace = mom[:, 4] + mom[:, 8] + mom[:, 12]
        return np.ascontiguousarray(np.concatenate([mom, trace[:, None]], axis=1).T)
