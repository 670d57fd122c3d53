"""Treecode (Barnes-Hut) evaluations of panel sheets on Taichi (docs/method.md §5.7).

Every receiver walks the pre-order node list of a :class:`tbem.kernels.tree.PanelTree` without a
stack: a node whose radius is below ``theta`` times its distance is taken as its multipole
expansion (:mod:`tbem.kernels.elements`) and skipped over; a leaf that is too near is summed
with the exact panel kernels (the doublet velocity of a grid block as its unique segments);
any other node is opened (the next node is its first child).

One loop per receiver, each output written by one iteration: the results are bitwise
reproducible across runs and thread counts, as the direct kernels are. The NumPy twins are in
:mod:`tbem.kernels.treecode_reference`.
"""

import numpy as np
import taichi as ti

from tbem.kernels import backend
from tbem.kernels.core import NO_CORE, VortexCore
from tbem.kernels.elements import (
    _inv_core,
    charge_cluster_potential,
    charge_cluster_velocity,
    dipole_cluster_potential,
    dipole_cluster_velocity,
    doublet_quad_potential,
    doublet_quad_velocity,
    segment_velocity_rel,
    source_quad_velocity,
    vec3,
)
from tbem.kernels.influence import _col, _v, nd1, nd2
from tbem.kernels.panels import ROW_CORNERS, ROW_NORMAL, ROW_PROJECTED, as_points, as_strengths
from tbem.kernels.tree import CORE_CLEARANCE, MAX_LEAF_NODES
from tbem.kernels.tree import EXPANSION_BLEND as BLEND
from tbem.kernels.tree import PanelTree

ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)

_C1, _C2, _C3, _C4 = (ROW_CORNERS + 3 * k for k in range(4))
_Q1, _Q2, _Q3, _Q4 = (ROW_PROJECTED + 3 * k for k in range(4))


@ti.func
def _mat(t: ti.template(), row: ti.template(), j) -> ti.math.mat3:
    """Rows row..row+8 of column j as the 3 x 3 matrix A[a, b] = t[row + 3 a + b, j]."""
    return ti.math.mat3([[t[row, j], t[row + 1, j], t[row + 2, j]],
                         [t[row + 3, j], t[row + 4, j], t[row + 5, j]],
                         [t[row + 6, j], t[row + 7, j], t[row + 8, j]]])


# What a traversal sums (compile-time): the element near, the cluster expansion far. The potential
# is accumulated in the first component of the vector.
DOUBLET_VELOCITY, DOUBLET_POTENTIAL, SOURCE_VELOCITY = 0, 1, 2


@ti.func
def _cluster(r, mom: ti.template(), k, kind: ti.template()) -> vec3:
    out = vec3(0.0, 0.0, 0.0)
    if ti.static(kind == SOURCE_VELOCITY):
        out = charge_cluster_velocity(r, mom[0, k], _col(mom, 1, k), _mat(mom, 4, k), mom[13, k])
    else:
        M, Q, u, w = _col(mom, 0, k), _mat(mom, 3, k), _col(mom, 39, k), _col(mom, 42, k)
        S0, S1, S2 = _mat(mom, 12, k), _mat(mom, 21, k), _mat(mom, 30, k)
        if ti.static(kind == DOUBLET_VELOCITY):
            out = dipole_cluster_velocity(r, M, Q, S0, S1, S2, u, w)
        else:
            out[0] = dipole_cluster_potential(r, M, Q, S0, S1, S2, u, w)
    return out


@ti.func
def _panel(p, t: ti.template(), j, kind: ti.template(), rc: ti.f64, model: ti.template(), expo: ti.f64) -> vec3:
    out = vec3(0.0, 0.0, 0.0)
    if ti.static(kind == DOUBLET_VELOCITY):
        out = doublet_quad_velocity(p, _col(t, _C1, j), _col(t, _C2, j), _col(t, _C3, j), _col(t, _C4, j),
                                    rc, model, expo)
    elif ti.static(kind == DOUBLET_POTENTIAL):
        out[0] = doublet_quad_potential(p, _col(t, _C1, j), _col(t, _C2, j), _col(t, _C3, j), _col(t, _C4, j))
    else:
        out = source_quad_velocity(p, _col(t, _Q1, j), _col(t, _Q2, j), _col(t, _Q3, j), _col(t, _Q4, j),
                                   _col(t, ROW_NORMAL, j), rc)
    return out


MAX_DEPTH = 64  # of the blend stack: deeper than any tree (about log2(N / 8) a grid)


@ti.func
def _leaf_segments_velocity(p, near: ti.template(), lpos: ti.template(), ledges: ti.template(),
                            lgamma: ti.template(), k, rc: ti.f64, model: ti.template(), expo: ti.f64) -> vec3:
    """The vortex rings of leaf k as its unique segments (docs/method.md §5.7): each corner node's
    offset and inverse distance once, each segment once with the strength s_P mu_P + s_Q mu_Q of
    the one or two rings that run along it. A 2 x 4 leaf: 15 nodes and 22 segments against 32 of
    each ring by ring."""
    r = ti.Matrix.zero(ti.f64, MAX_LEAF_NODES, 3)
    inv = ti.Vector.zero(ti.f64, MAX_LEAF_NODES)
    nb = near[1, k]
    for a in range(near[2, k] - nb):
        d = p - _col(lpos, 0, nb + a)
        for m in ti.static(range(3)):
            r[a, m] = d[m]
        inv[a] = _inv_core(d.dot(d), rc, model)
    u = vec3(0.0, 0.0, 0.0)
    for e in range(near[3, k], near[4, k]):
        a, b = ledges[0, e], ledges[1, e]
        ra = vec3(r[a, 0], r[a, 1], r[a, 2])
        rb = vec3(r[b, 0], r[b, 1], r[b, 2])
        u += lgamma[e] * segment_velocity_rel(ra, rb, inv[a], inv[b], rc, model, expo)
    return -u


@ti.func
def _expansion_weight(rho2: ti.f64, r2: ti.f64, theta: ti.f64, clear: ti.f64, blend: ti.f64) -> ti.f64:
    """With the node's reach a = max(rho / theta, rho + clear) and x = a / r: the expansion alone
    for x <= 1 - blend, the subtree alone from x >= 1, a smoothstep between (blend 0: a hard
    switch). One square root a visited node; the second only in the blend band."""
    w = 0.0
    rho = ti.sqrt(rho2)
    reach = ti.max(rho / theta, rho + clear)
    if reach * reach < r2:
        w = 1.0
        if blend > 0.0:
            y = ti.min(ti.max((1.0 - reach / ti.sqrt(r2)) / blend, 0.0), 1.0)
            w = y * y * (3.0 - 2.0 * y)
    return w


@ti.kernel
def _k_tree(pts: nd2, t: nd2, strength: nd1, perm: ni1, nodes: ni2, geo: nd2, mom: nd2, near: ni2, lpos: nd2,
            ledges: ni2, lgamma: nd1, theta: ti.f64, clear: ti.f64, blend: ti.f64, kind: ti.template(), rc: ti.f64,
            model: ti.template(), expo: ti.f64, out: nd2):
    """The walk: expand a far node and skip its subtree, sum a near leaf exactly, open any other
    node (its first child is the next node); a node in the blend band is both, with weights w and
    1 - w, the subtree's weight kept on a small stack until the walk leaves it."""
    n_nodes = nodes.shape[1]
    for i in range(pts.shape[0]):
        p = _v(pts, i)
        acc = vec3(0.0, 0.0, 0.0)
        ends = ti.Vector([0] * MAX_DEPTH)
        saved = ti.Vector([0.0] * MAX_DEPTH)
        top = 0
        scale = 1.0
        k = 0
        while k < n_nodes:
            while top > 0 and k >= ends[top - 1]:
                top -= 1
                scale = saved[top]
            r = p - _col(geo, 0, k)
            w = _expansion_weight(geo[3, k], r.dot(r), theta, clear, blend)
            if w > 0.0:
                acc += (scale * w) * _cluster(r, mom, k, kind)
            if w >= 1.0:
                k = nodes[2, k]
            else:
                if w > 0.0:
                    ends[top] = nodes[2, k]
                    saved[top] = scale
                    top += 1
                    scale *= 1.0 - w
                if nodes[3, k] == 1:
                    part = vec3(0.0, 0.0, 0.0)
                    segments = False
                    if ti.static(kind == DOUBLET_VELOCITY):
                        segments = near[0, k] == 1
                        # Inside the static branch: the other kinds' kernels do not carry (and
                        # Taichi's front end does not parse) the segment sum.
                        if segments:
                            part = _leaf_segments_velocity(p, near, lpos, ledges, lgamma, k, rc, model, expo)
                    if not segments:
                        for q in range(nodes[0, k], nodes[1, k]):
                            j = perm[q]
                            part += strength[j] * _panel(p, t, j, kind, rc, model, expo)
                    acc += scale * part
                    k = nodes[2, k]
                else:
                    k += 1
        for c in ti.static(range(3)):
            out[i, c] = acc[c]


def _check_theta(theta: float) -> float:
    if not (np.isfinite(theta) and 0.0 < theta < 1.0):
        raise ValueError(f"theta = {theta!r} is invalid: the opening ratio must lie in (0, 1)")
    return float(theta)


def _check_blend(blend: float) -> float:
    """``blend`` as a float in [0, 1), or a ValueError naming it (0 is the hard switch)."""
    if isinstance(blend, bool) or not (np.isfinite(blend) and 0.0 <= blend < 1.0):
        raise ValueError(f"blend = {blend!r} is invalid: the blend width must lie in [0, 1) (0: a hard switch)")
    return float(blend)


def _walk(kind, points, tree: PanelTree, strengths, name, theta, core, moments, blend):
    backend.require_initialized()
    pts = as_points(points)
    weights = as_strengths(strengths, tree.panels.num_panels, name)
    theta = _check_theta(theta)
    blend = _check_blend(blend)
    out = np.zeros((pts.shape[0], 3))
    if out.size and weights.size:
        if moments is None:
            moments = tree.charge_moments(weights) if kind == SOURCE_VELOCITY else tree.dipole_moments(weights)
        if kind == DOUBLET_VELOCITY:
            lpos, ledges, lgamma = tree.leaf_segments(weights)
        else:  # unused by the other kinds
            lpos, ledges, lgamma = np.zeros((3, 1)), np.zeros((2, 1), dtype=np.int32), np.zeros(1)
        _k_tree(pts, tree.panels.table, weights, tree.perm, tree.nodes, tree.geometry, moments, tree.near,
                lpos, ledges, lgamma, theta, CORE_CLEARANCE * float(core.radius), blend, kind,
                float(core.radius), core.code, float(core.exponent), out)
    return out


def tree_doublet_velocity(points, tree: PanelTree, mu, *, theta: float, core: VortexCore = NO_CORE,
                          moments=None, blend: float = BLEND) -> np.ndarray:
    """Velocity at each receiver of the doublet panels of ``tree`` (vortex rings near, clusters far).

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    tree : PanelTree
        The panels and their cluster tree.
    mu : array_like of shape (N,)
        Doublet strengths, in the panel set's order. [m²/s]
    theta : float
        Opening ratio: a cluster of radius rho is expanded where rho < theta r.
    core : VortexCore
        Regularisation of the rings summed exactly.
    moments : ndarray or None
        ``tree.dipole_moments(mu)``, if already computed.
    blend : float
        Width of the blend between a node's expansion and its subtree, in rho / (theta r)
        (:data:`tbem.kernels.tree.EXPANSION_BLEND`); 0 is a hard switch, not smooth in the receiver.

    Returns
    -------
    ndarray of shape (M, 3)
        Induced velocity. [m/s]
    """
    return _walk(DOUBLET_VELOCITY, points, tree, mu, "mu", theta, core, moments, blend)


def tree_doublet_potential(points, tree: PanelTree, mu, *, theta: float, moments=None,
                           blend: float = BLEND) -> np.ndarray:
    """Potential at each receiver of the doublet panels of ``tree``; shape (M,). [m²/s]"""
    return _walk(DOUBLET_POTENTIAL, points, tree, mu, "mu", theta, NO_CORE, moments, blend)[:, 0].copy()


def tree_source_velocity(points, tree: PanelTree, sigma, *, theta: float, core: VortexCore = NO_CORE,
                         moments=None, blend: float = BLEND) -> np.ndarray:
    """Velocity at each receiver of the source panels of ``tree``; shape (M, 3). [m/s]

    ``core.radius`` regularises the panels summed exactly (the Plummer edge law of
    :func:`tbem.kernels.elements.source_quad_velocity`); the expansions stay exact."""
    return _walk(SOURCE_VELOCITY, points, tree, sigma, "sigma", theta, core, moments, blend)
