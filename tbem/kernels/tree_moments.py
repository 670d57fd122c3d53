"""Cluster moments of a :class:`tbem.kernels.tree.PanelTree` on Taichi (docs/method.md §5.7), and
the panels' second area moments the tree is built with.

The same moments as :meth:`PanelTree.dipole_moments` and :meth:`PanelTree.charge_moments`, their
NumPy references: each leaf sums its panels' moments about its centre, then the tree is climbed
by the translation theorem, children before parents. The climb runs serially in reverse
pre-order (a node's children follow it in pre-order; every inner node has two, the first right
after it and the second at the first one's skip pointer): it is a few operations per node, while
the NumPy climb is a Python loop over levels with many small array operations, the larger part of
a step's overhead on small meshes. The loops over the three components are run-time loops, not
unrolled ones: Taichi's front end parses each unrolled copy in every process (with Taichi's full
source hints, TBEM_TAICHI_SOURCE_HINTS=1, the unrolled dipole kernel took 0.8 s of it, the loops
0.1 s; with tbem's short source positions, the default, both are a few hundredths).
"""

import numpy as np
import taichi as ti

from tbem.kernels import backend
from tbem.kernels.influence import _col, nd1, nd2
from tbem.kernels.panels import ROW_AREA_CENTROID, ROW_PROJECTED, PanelSet, as_strengths
from tbem.kernels.tree import CHARGE_ROWS, DIPOLE_ROWS, PanelTree

ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)


@ti.func
def _child(nodes: ti.template(), k, side: ti.template()):
    """Child ``side`` (0, 1) of inner node k: the next node in pre-order, then the first one's skip."""
    ch = k + 1
    if ti.static(side == 1):
        ch = nodes[2, k + 1]
    return ch


@ti.func
def _offset(geo: ti.template(), ch, k) -> ti.math.vec3:
    """t = centre(child) - centre(parent), the translation of the child's moments. [m]"""
    return ti.math.vec3(geo[0, ch] - geo[0, k], geo[1, ch] - geo[1, k], geo[2, ch] - geo[2, k])


@ti.kernel
def _k_dipole_moments(mu: nd1, area: nd2, normal: nd2, perm: ni1, nodes: ni2, geo: nd2, delta: nd2, J: nd3,
                      mom: nd2):
    """mom (45, n_nodes): M (3), Q (9, k l), S (27, k l m), u_m = S_kkm, w_k = S_kll."""
    n_nodes = nodes.shape[1]
    for k in range(n_nodes):  # the leaves, in parallel
        if nodes[3, k] == 1:
            for r in range(39):
                mom[r, k] = 0.0
            for q in range(nodes[0, k], nodes[1, k]):
                j = perm[q]
                for a in range(3):
                    m = mu[j] * area[j, a]
                    mom[a, k] += m
                    for b in range(3):
                        mom[3 + 3 * a + b, k] += m * delta[q, b]
                        for c in range(3):
                            mom[12 + 9 * a + 3 * b + c, k] += (m * delta[q, b] * delta[q, c]
                                                               + mu[j] * normal[j, a] * J[q, b, c])
    ti.loop_config(serialize=True)
    for i in range(n_nodes):  # the climb: reverse pre-order, children before their parent
        k = n_nodes - 1 - i
        if nodes[3, k] == 0:
            for r in range(39):
                mom[r, k] = 0.0
            for side in ti.static(range(2)):
                ch = _child(nodes, k, side)
                t = _offset(geo, ch, k)
                for a in range(3):
                    M = mom[a, ch]
                    mom[a, k] += M
                    for b in range(3):
                        mom[3 + 3 * a + b, k] += mom[3 + 3 * a + b, ch] + M * t[b]
                        for c in range(3):
                            mom[12 + 9 * a + 3 * b + c, k] += (mom[12 + 9 * a + 3 * b + c, ch]
                                                               + mom[3 + 3 * a + b, ch] * t[c]
                                                               + mom[3 + 3 * a + c, ch] * t[b]
                                                               + M * t[b] * t[c])
    for k in range(n_nodes):
        for a in range(3):
            mom[39 + a, k] = mom[12 + 0 + 0 + a, k] + mom[12 + 9 + 3 + a, k] + mom[12 + 18 + 6 + a, k]  # S_kka
            mom[42 + a, k] = mom[12 + 9 * a + 0, k] + mom[12 + 9 * a + 4, k] + mom[12 + 9 * a + 8, k]  # S_all


@ti.kernel
def _k_charge_moments(sigma: nd1, area: nd1, perm: ni1, nodes: ni2, geo: nd2, delta: nd2, J: nd3, mom: nd2):
    """mom (14, n_nodes): q (1), P (3), W (9, l m), trace W (1)."""
    n_nodes = nodes.shape[1]
    for k in range(n_nodes):
        if nodes[3, k] == 1:
            for r in range(13):
                mom[r, k] = 0.0
            for q in range(nodes[0, k], nodes[1, k]):
                j = perm[q]
                s = sigma[j] * area[j]
                mom[0, k] += s
                for a in range(3):
                    mom[1 + a, k] += s * delta[q, a]
                    for b in range(3):
                        mom[4 + 3 * a + b, k] += s * delta[q, a] * delta[q, b] + sigma[j] * J[q, a, b]
    ti.loop_config(serialize=True)
    for i in range(n_nodes):
        k = n_nodes - 1 - i
        if nodes[3, k] == 0:
            for r in range(13):
                mom[r, k] = 0.0
            for side in ti.static(range(2)):
                ch = _child(nodes, k, side)
                t = _offset(geo, ch, k)
                qq = mom[0, ch]
                mom[0, k] += qq
                for a in range(3):
                    mom[1 + a, k] += mom[1 + a, ch] + qq * t[a]
                    for b in range(3):
                        mom[4 + 3 * a + b, k] += (mom[4 + 3 * a + b, ch] + mom[1 + a, ch] * t[b]
                                                  + t[a] * mom[1 + b, ch] + qq * t[a] * t[b])
    for k in range(n_nodes):
        mom[13, k] = mom[4, k] + mom[8, k] + mom[12, k]


@ti.func
def _triangle_second_moment(v0, v1, v2, about) -> ti.math.mat3:
    """int (y - about)(y - about)^T dA over the triangle (v0, v1, v2) [m⁴]: (A/12) sum_i (v_i - g)(v_i - g)^T
    about its centroid g, moved to ``about`` by the parallel-axis theorem."""
    g = (v0 + v1 + v2) / 3.0
    area = 0.5 * (v1 - v0).cross(v2 - v0).norm()
    d0, d1, d2, t = v0 - g, v1 - g, v2 - g, g - about
    return (area / 12.0) * (d0.outer_product(d0) + d1.outer_product(d1) + d2.outer_product(d2)) \
        + area * t.outer_product(t)


@ti.kernel
def _k_second_area_moments(t: nd2, out: nd3):
    for j in range(t.shape[1]):
        c = _col(t, ROW_AREA_CENTROID, j)
        q0, q1 = _col(t, ROW_PROJECTED, j), _col(t, ROW_PROJECTED + 3, j)
        q2, q3 = _col(t, ROW_PROJECTED + 6, j), _col(t, ROW_PROJECTED + 9, j)
        J = _triangle_second_moment(q0, q1, q2, c) + _triangle_second_moment(q0, q2, q3, c)
        for a, b in ti.static(ti.ndrange(3, 3)):
            out[j, a, b] = J[a, b]


def second_area_moments(panels: PanelSet) -> np.ndarray:
    """:func:`tbem.kernels.tree._second_area_moments` on Taichi: (N, 3, 3) about each flat panel's
    area centroid [m⁴] (two triangles, as the NumPy reference)."""
    backend.require_initialized()
    out = np.zeros((panels.num_panels, 3, 3))
    if panels.num_panels:
        _k_second_area_moments(panels.table, out)
    return out


def dipole_moments(tree: PanelTree, mu) -> np.ndarray:
    """:meth:`PanelTree.dipole_moments` on Taichi: (45, n_nodes) for doublet strengths mu (N,) [m²/s]."""
    backend.require_initialized()
    weights = as_strengths(mu, tree.panels.num_panels, "mu")
    mom = np.zeros((DIPOLE_ROWS, tree.num_nodes))
    p = tree.panels
    _k_dipole_moments(weights, np.ascontiguousarray(p.vector_area), np.ascontiguousarray(p.normal), tree.perm,
                      tree.nodes, tree.geometry, np.ascontiguousarray(tree._delta), np.ascontiguousarray(tree._J), mom)
    return mom


def charge_moments(tree: PanelTree, sigma) -> np.ndarray:
    """:meth:`PanelTree.charge_moments` on Taichi: (14, n_nodes) for source strengths sigma (N,) [m/s]."""
    backend.require_initialized()
    weights = as_strengths(sigma, tree.panels.num_panels, "sigma")
    mom = np.zeros((CHARGE_ROWS, tree.num_nodes))
    _k_charge_moments(weights, np.ascontiguousarray(tree.panels.area), tree.perm, tree.nodes, tree.geometry,
                      np.ascontiguousarray(tree._delta), np.ascontiguousarray(tree._J), mom)
    return mom
