"""Pure-NumPy twin of :mod:`tbem.kernels.treecode`: same names, same signatures, same traversal.

Each receiver walks the pre-order node list in Python; the accepted clusters' expansions and the
near leaves' exact panels are then evaluated vectorised (the panel elements of
:mod:`tbem.kernels.reference`). Slow, and meant to be: it is the parity reference of the Taichi
treecode, written from the formulas of docs/method.md §5.7 without sharing code with it.
"""

from __future__ import annotations

import numpy as np

from tbem.kernels import reference as ref
from tbem.kernels.core import NO_CORE, VortexCore
from tbem.kernels.panels import as_points, as_strengths
from tbem.kernels.tree import CORE_CLEARANCE
from tbem.kernels.tree import EXPANSION_BLEND as BLEND
from tbem.kernels.tree import (
    NEAR_EDGE_BEGIN,
    NEAR_EDGE_END,
    NEAR_NODE_BEGIN,
    NEAR_SEGMENTS,
    NODE_END,
    NODE_LEAF,
    NODE_RADIUS2,
    NODE_SKIP,
    NODE_START,
    PanelTree,
)

INV_4PI = 1.0 / (4.0 * np.pi)


def _weight(rho2, r2, theta2, clear, blend):
    """The expansion's weight: 1 far, 0 near, a smoothstep over the band of width blend (0: a step)
    in x = a / r, with the node's reach a = max(rho / theta, rho + clear)."""
    rho = np.sqrt(rho2)
    reach = max(rho / np.sqrt(theta2), rho + clear)
    if not reach * reach < r2:
        return 0.0
    if blend == 0.0:
        return 1.0
    y = min(max((1.0 - reach / np.sqrt(r2)) / blend, 0.0), 1.0)
    return y * y * (3.0 - 2.0 * y)


def _walk(p, tree: PanelTree, theta2: float, blend: float, clear: float = 0.0, segments: bool = False):
    """(node indices, their weights), (near panel indices, their weights) for receiver p; with
    ``segments``, the near leaves that the tree sums as unique segments are left out of the near
    panels and returned third, as (leaf node indices, their weights)."""
    nodes, geo = tree.nodes, tree.geometry
    accepted, weights, near, near_w, leaves, leaves_w = [], [], [], [], [], []
    stack = []  # (end of a blended subtree, the scale outside it)
    scale, k, n = 1.0, 0, tree.num_nodes
    while k < n:
        while stack and k >= stack[-1][0]:
            scale = stack.pop()[1]
        r = p - geo[0:3, k]
        w = _weight(geo[NODE_RADIUS2, k], float(r @ r), theta2, clear, blend)
        if w > 0.0:
            accepted.append(k)
            weights.append(scale * w)
        if w >= 1.0:
            k = nodes[NODE_SKIP, k]
            continue
        if w > 0.0:
            stack.append((nodes[NODE_SKIP, k], scale))
            scale *= 1.0 - w
        if nodes[NODE_LEAF, k]:
            if segments and tree.near[NEAR_SEGMENTS, k]:
                leaves.append(k)
                leaves_w.append(scale)
            else:
                idx = tree.perm[nodes[NODE_START, k]:nodes[NODE_END, k]].tolist()
                near.extend(idx)
                near_w.extend([scale] * len(idx))
            k = nodes[NODE_SKIP, k]
        else:
            k += 1
    out = (np.array(accepted, dtype=int), np.array(weights)), (np.array(near, dtype=int), np.array(near_w))
    return out + ((np.array(leaves, dtype=int), np.array(leaves_w)),) if segments else out


def _radial(r):
    r2 = np.einsum("ni,ni->n", r, r)
    ir = 1.0 / np.sqrt(r2)
    return ir, ir**3, ir**5, ir**7, ir**9


def _dipole_terms(r, mom):
    """Potential (n,) and velocity (n, 3) of dipole clusters at offsets r (n, 3); mom (45, n)."""
    M = mom[0:3].T
    Q = mom[3:12].T.reshape(-1, 3, 3)
    S = mom[12:39].T.reshape(-1, 3, 3, 3)
    u, w = mom[39:42].T, mom[42:45].T
    ir, ir3, ir5, ir7, ir9 = _radial(r)
    rQr = np.einsum("ni,nij,nj->n", r, Q, r)
    trq = np.einsum("nii->n", Q)
    s = np.einsum("nklm,nl,nm->nk", S, r, r)  # S_klm r_l r_m
    srrr = np.einsum("nk,nk->n", s, r)
    ur, wr = np.einsum("ni,ni->n", u, r), np.einsum("ni,ni->n", w, r)
    phi = -INV_4PI * (-np.einsum("ni,ni->n", M, r) * ir3 - (3 * rQr * ir5 - trq * ir3)
                      + 0.5 * (-15 * srrr * ir7 + 3 * (2 * ur + wr) * ir5))
    t0 = (3 * np.einsum("ni,ni->n", M, r) * ir5)[:, None] * r - ir3[:, None] * M
    qr = np.einsum("njl,nl->nj", Q, r)
    qtr = np.einsum("nkj,nk->nj", Q, r)
    t1 = (-15 * rQr * ir7 + 3 * trq * ir5)[:, None] * r + (3 * ir5)[:, None] * (qr + qtr)
    t2v = np.einsum("nkjm,nk,nm->nj", S, r, r)
    t2 = ((105 * srrr * ir9 - 15 * (2 * ur + wr) * ir7)[:, None] * r
          - (15 * ir7)[:, None] * (s + 2 * t2v) + (3 * ir5)[:, None] * (w + 2 * u))
    return phi, -INV_4PI * (t0 - t1 + 0.5 * t2)


def _charge_velocity(r, mom):
    q, P, W, trw = mom[0], mom[1:4].T, mom[4:13].T.reshape(-1, 3, 3), mom[13]
    ir, ir3, ir5, ir7, _ = _radial(r)
    wr = np.einsum("nlm,nm->nl", W, r)
    rwr = np.einsum("nl,nl->n", r, wr)
    t0 = (-q * ir3)[:, None] * r
    t1 = (3 * np.einsum("ni,ni->n", P, r) * ir5)[:, None] * r - ir3[:, None] * P
    t2 = (-15 * rwr * ir7 + 3 * trw * ir5)[:, None] * r + (6 * ir5)[:, None] * wr
    return -INV_4PI * (t0 - t1 + 0.5 * t2)


def _subset(panels, idx):
    """The panel table restricted to idx (columns), as the reference elements take it."""
    return panels.table[:, idx]


def _near(element, p, tree, near, weights):
    """Exact sum of the near panels (indices, walk weights) with a reference element: scalar or (3,)."""
    idx, scale = near
    col = tuple(np.array([[c]]) for c in p)
    v = element(col, _subset(tree.panels, idx))
    w = weights[idx] * scale
    if isinstance(v, tuple):
        return np.array([(v[k] @ w)[0] for k in range(3)])
    return float((v @ w)[0])


def _tree_sum(points, tree, weights, mom, theta, far, element, vector, blend, clear=0.0, segments=None):
    """Per receiver: the walk, then far(r, moments) of the weighted nodes plus the near panels
    (clusters nearer than ``clear`` to the receiver are opened); ``segments(p, leaves)`` sums the
    leaves that the tree holds as unique segments, where given."""
    theta2 = float(theta) ** 2
    blend = float(blend)
    pts = as_points(points)
    out = np.zeros((pts.shape[0], 3) if vector else pts.shape[0])
    for i, p in enumerate(pts):
        (nodes, w), near, *leaves = _walk(p, tree, theta2, blend, clear, segments is not None)
        if nodes.size:
            out[i] += w @ far(p - tree.geometry[0:3, nodes].T, mom[:, nodes])
        if near[0].size:
            out[i] += _near(element, p, tree, near, weights)
        if leaves and leaves[0][0].size:
            out[i] += segments(p, leaves[0])
    return out


def tree_doublet_velocity(points, tree: PanelTree, mu, *, theta: float, core: VortexCore = NO_CORE,
                          moments=None, blend: float = BLEND) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.treecode.tree_doublet_velocity`."""
    mu = as_strengths(mu, tree.panels.num_panels, "mu")
    mom = tree.dipole_moments(mu) if moments is None else moments
    pos, ends, gamma = tree.leaf_segments(mu)

    def segments(p, leaves):
        """The near leaves' unique segments, each leaf's circulations times its walk weight; the
        rings' velocity is minus the segments' (u_ring = -mu sum_k u_seg(P_k -> P_k+1))."""
        a, b, g = [], [], []
        for k, w in zip(*leaves):
            nb, e0, e1 = tree.near[NEAR_NODE_BEGIN, k], tree.near[NEAR_EDGE_BEGIN, k], tree.near[NEAR_EDGE_END, k]
            a.append(nb + ends[0, e0:e1])
            b.append(nb + ends[1, e0:e1])
            g.append(-w * gamma[e0:e1])
        a, b = np.concatenate(a), np.concatenate(b)
        return ref.segment_velocity(p[None], pos[:, a].T, pos[:, b].T, np.concatenate(g), core=core)[0]

    return _tree_sum(points, tree, mu, mom, theta, lambda r, m: _dipole_terms(r, m)[1],
                     lambda q, t: ref._doublet_u(q, t, core), True, blend, CORE_CLEARANCE * float(core.radius),
                     segments)


def tree_doublet_potential(points, tree: PanelTree, mu, *, theta: float, moments=None,
                           blend: float = BLEND) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.treecode.tree_doublet_potential`."""
    mu = as_strengths(mu, tree.panels.num_panels, "mu")
    mom = tree.dipole_moments(mu) if moments is None else moments
    return _tree_sum(points, tree, mu, mom, theta, lambda r, m: _dipole_terms(r, m)[0], ref._doublet_phi, False,
                     blend)


def tree_source_velocity(points, tree: PanelTree, sigma, *, theta: float, core: VortexCore = NO_CORE,
                         moments=None, blend: float = BLEND) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.treecode.tree_source_velocity`."""
    sigma = as_strengths(sigma, tree.panels.num_panels, "sigma")
    mom = tree.charge_moments(sigma) if moments is None else moments
    rc = float(core.radius)
    return _tree_sum(points, tree, sigma, mom, theta, _charge_velocity, lambda q, t: ref._source_u(q, t, rc), True,
                     blend, CORE_CLEARANCE * rc)


def dipole_moments(tree: PanelTree, mu) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.tree_moments.dipole_moments` (the tree's own moments)."""
    return tree.dipole_moments(mu)


def charge_moments(tree: PanelTree, sigma) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.tree_moments.charge_moments` (the tree's own moments)."""
    return tree.charge_moments(sigma)


def second_area_moments(panels) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.tree_moments.second_area_moments`."""
    from tbem.kernels.tree import _second_area_moments

    return _second_area_moments(panels)
