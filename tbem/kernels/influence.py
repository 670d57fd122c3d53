"""Thin Taichi kernels over :mod:`tbem.kernels.elements`, with NumPy-in / NumPy-out wrappers.

Naming: ``*_matrix`` returns the (M, N) influence of unit-strength
panels at M receivers; a bare name returns the sum over panels weighted by their strengths.
The receivers are rows, the panels columns. Every wrapper has a twin of the same name and
signature in :mod:`tbem.kernels.reference` (pure NumPy), and the tests keep them in parity.

Far field: with ``far_field_factor = R`` a panel whose area centroid is farther than
``R * diameter`` from the receiver is replaced by its point source / point doublet
(:mod:`tbem.kernels.panels` defines both lengths). ``None`` (the default) keeps every
evaluation exact. Between ``R`` and ``(1 + BLEND) R`` diameters the two forms are blended by a
smoothstep, so every kernel is continuous in the receiver position. Per-panel errors at the switch distance are measured in
``tests/test_kernels_analytic.py``: below 1e-3 of the point-form magnitude for flat panels at
``FAR_FIELD_FACTOR_POTENTIAL`` = 15 (potentials) and ``FAR_FIELD_FACTOR_VELOCITY`` = 25
(velocities), see :mod:`tbem.kernels.panels` (docs/method.md §3.5).

Every kernel is a per-receiver loop (each output written by one iteration), so results are
bitwise reproducible across runs and thread counts (tested in two processes). ``ti.init`` must have been
called with ``default_fp=ti.f64`` (see :mod:`tbem.kernels.backend`); the wrappers check it.
"""


import numpy as np
import taichi as ti

from tbem.kernels import backend
from tbem.kernels.core import NO_CORE, VortexCore
from tbem.kernels.elements import (
    doublet_quad_potential,
    doublet_quad_velocity,
    point_doublet_potential,
    point_doublet_velocity,
    point_source_potential,
    point_source_velocity,
    source_quad_potential,
    source_quad_velocity,
    vortex_segment_velocity,
    vec3,
)
from tbem.kernels.panels import (
    BLEND,
    MERGE_BAND,
    ROW_AREA,
    ROW_AREA_CENTROID,
    ROW_CORNERS,
    ROW_DIAMETER,
    ROW_NORMAL,
    ROW_PROJECTED,
    PanelSet,
    as_points,
    as_strengths,
    far_field_squared,
)

nd1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)


# Rows of PanelSet.table (structure of arrays, one column per panel), defined in panels.py.
_CORNERS, _PROJECTED, _CENTROID = ROW_CORNERS, ROW_PROJECTED, ROW_AREA_CENTROID
_NORMAL, _AREA, _DIAMETER = ROW_NORMAL, ROW_AREA, ROW_DIAMETER
# First rows of each corner (true and projected), as plain compile-time constants.
_C1, _C2, _C3, _C4 = (_CORNERS + 3 * k for k in range(4))
_Q1, _Q2, _Q3, _Q4 = (_PROJECTED + 3 * k for k in range(4))


@ti.func
def _v(a: ti.template(), i):
    """Row i of an (M, 3) ndarray as a vector."""
    return vec3(a[i, 0], a[i, 1], a[i, 2])


@ti.func
def _col(t: ti.template(), row: ti.template(), j):
    """Rows row..row+2 of column j of a panel table as a vector."""
    return vec3(t[row, j], t[row + 1, j], t[row + 2, j])


@ti.func
def _far_weight(p, j, t: ti.template(), far2: ti.f64) -> ti.f64:
    """Weight of the point form: 0 inside R D, 1 beyond (1 + BLEND) R D, smoothstep between.

    A hard switch makes the induced field jump where a receiver crosses R D, so round-off
    differences between mirror-image wake nodes become O(far-field error) differences, which a
    free wake then amplifies; the blend keeps every kernel continuous in the receiver position.
    """
    r = p - _col(t, _CENTROID, j)
    x = (ti.sqrt(r.dot(r) / (far2 * t[_DIAMETER, j] * t[_DIAMETER, j])) - 1.0) / BLEND
    x = ti.min(ti.max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@ti.func
def _doublet_phi(p, j, t: ti.template(), far2: ti.f64, use_far: ti.template()) -> ti.f64:
    w = 0.0
    if ti.static(use_far):
        w = _far_weight(p, j, t, far2)
    out = 0.0
    if w > 0.0:
        out = w * point_doublet_potential(p, _col(t, _CENTROID, j), _col(t, _NORMAL, j), t[_AREA, j])
    if w < 1.0:
        out += (1.0 - w) * doublet_quad_potential(p, _col(t, _C1, j), _col(t, _C2, j), _col(t, _C3, j), _col(t, _C4, j))
    return out


@ti.func
def _source_phi(p, j, t: ti.template(), far2: ti.f64, use_far: ti.template()) -> ti.f64:
    w = 0.0
    if ti.static(use_far):
        w = _far_weight(p, j, t, far2)
    out = 0.0
    if w > 0.0:
        out = w * point_source_potential(p, _col(t, _CENTROID, j), t[_AREA, j])
    if w < 1.0:
        out += (1.0 - w) * source_quad_potential(p, _col(t, _Q1, j), _col(t, _Q2, j), _col(t, _Q3, j),
                                                 _col(t, _Q4, j), _col(t, _NORMAL, j))
    return out


@ti.func
def _doublet_u(p, j, t: ti.template(), far2: ti.f64, use_far: ti.template(), rc: ti.f64,
               model: ti.template(), expo: ti.f64) -> vec3:
    w = 0.0
    if ti.static(use_far):
        w = _far_weight(p, j, t, far2)
    out = vec3(0.0, 0.0, 0.0)
    if w > 0.0:
        out = w * point_doublet_velocity(p, _col(t, _CENTROID, j), _col(t, _NORMAL, j), t[_AREA, j])
    if w < 1.0:
        out += (1.0 - w) * doublet_quad_velocity(p, _col(t, _C1, j), _col(t, _C2, j), _col(t, _C3, j), _col(t, _C4, j),
                                                 rc, model, expo)
    return out


@ti.func
def _source_u(p, j, t: ti.template(), far2: ti.f64, use_far: ti.template(), rc: ti.f64) -> vec3:
    w = 0.0
    if ti.static(use_far):
        w = _far_weight(p, j, t, far2)
    out = vec3(0.0, 0.0, 0.0)
    if w > 0.0:
        out = w * point_source_velocity(p, _col(t, _CENTROID, j), t[_AREA, j])
    if w < 1.0:
        out += (1.0 - w) * source_quad_velocity(p, _col(t, _Q1, j), _col(t, _Q2, j), _col(t, _Q3, j),
                                                _col(t, _Q4, j), _col(t, _NORMAL, j), rc)
    return out


@ti.kernel
def _k_doublet_potential_matrix(pts: nd2, t: nd2, far2: ti.f64, use_far: ti.template(), out: nd2):
    for i, j in ti.ndrange(pts.shape[0], t.shape[1]):
        out[i, j] = _doublet_phi(_v(pts, i), j, t, far2, use_far)


@ti.kernel
def _k_source_potential_matrix(pts: nd2, t: nd2, far2: ti.f64, use_far: ti.template(), out: nd2):
    for i, j in ti.ndrange(pts.shape[0], t.shape[1]):
        out[i, j] = _source_phi(_v(pts, i), j, t, far2, use_far)


@ti.kernel
def _k_doublet_potential(pts: nd2, t: nd2, mu: nd1, far2: ti.f64, use_far: ti.template(), out: nd1):
    for i in range(pts.shape[0]):
        p = _v(pts, i)
        acc = 0.0
        for j in range(t.shape[1]):
            acc += mu[j] * _doublet_phi(p, j, t, far2, use_far)
        out[i] = acc


@ti.kernel
def _k_source_potential(pts: nd2, t: nd2, sigma: nd1, far2: ti.f64, use_far: ti.template(), out: nd1):
    for i in range(pts.shape[0]):
        p = _v(pts, i)
        acc = 0.0
        for j in range(t.shape[1]):
            acc += sigma[j] * _source_phi(p, j, t, far2, use_far)
        out[i] = acc


@ti.kernel
def _k_doublet_velocity(pts: nd2, t: nd2, mu: nd1, far2: ti.f64, use_far: ti.template(), rc: ti.f64,
                        model: ti.template(), expo: ti.f64, out: nd2):
    for i in range(pts.shape[0]):
        p = _v(pts, i)
        acc = vec3(0.0, 0.0, 0.0)
        for j in range(t.shape[1]):
            acc += mu[j] * _doublet_u(p, j, t, far2, use_far, rc, model, expo)
        for k in ti.static(range(3)):
            out[i, k] = acc[k]


@ti.kernel
def _k_source_velocity(pts: nd2, t: nd2, sigma: nd1, far2: ti.f64, use_far: ti.template(), rc: ti.f64, out: nd2):
    for i in range(pts.shape[0]):
        p = _v(pts, i)
        acc = vec3(0.0, 0.0, 0.0)
        for j in range(t.shape[1]):
            acc += sigma[j] * _source_u(p, j, t, far2, use_far, rc)
        for k in ti.static(range(3)):
            out[i, k] = acc[k]


@ti.kernel
def _k_segment_velocity(pts: nd2, seg: nd2, gamma: nd1, rc: ti.f64, model: ti.template(), expo: ti.f64,
                        out: nd2):
    for i in range(pts.shape[0]):
        p = _v(pts, i)
        acc = vec3(0.0, 0.0, 0.0)
        for s in range(seg.shape[1]):
            acc += gamma[s] * vortex_segment_velocity(p, _col(seg, 0, s), _col(seg, 3, s), rc, model, expo)
        for k in ti.static(range(3)):
            out[i, k] = acc[k]


def _far(far_field_factor: float | None) -> tuple[float, bool]:
    """(R², use_far) for the kernels; the flag compiles the far-field test out of exact runs."""
    far2 = far_field_squared(far_field_factor)
    return (0.0, False) if far2 is None else (far2, True)


def _matrix(kernel, points, panels: PanelSet, far_field_factor) -> np.ndarray:
    """Run a (receivers x panels) matrix kernel into a fresh array."""
    backend.require_initialized()
    pts = as_points(points)
    out = np.empty((pts.shape[0], panels.num_panels))
    if out.size:
        kernel(pts, panels.table, *_far(far_field_factor), out)
    return out


def _summed(kernel, points, panels: PanelSet, strengths, name: str, vector: bool, *args) -> np.ndarray:
    """Run a strength-weighted sum kernel into a fresh (M,) or (M, 3) array."""
    backend.require_initialized()
    pts = as_points(points)
    weights = as_strengths(strengths, panels.num_panels, name)
    out = np.zeros((pts.shape[0], 3) if vector else pts.shape[0])
    if out.size and weights.size:
        kernel(pts, panels.table, weights, *args, out)
    return out


def doublet_potential_matrix(points, panels: PanelSet, *, far_field_factor=None) -> np.ndarray:
    """Potential at each receiver of each unit doublet panel, ``Omega_j(p_i) / (4 pi)``.

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    panels : PanelSet
        N doublet panels.
    far_field_factor : float or None
        Point-doublet form beyond this many panel diameters; None keeps it exact.

    Returns
    -------
    ndarray of shape (M, N)
        Influence coefficients C_ij [-] (docs/method.md §3; the self-influence -1/2 is set by the solver).
    """
    return _matrix(_k_doublet_potential_matrix, points, panels, far_field_factor)


def source_potential_matrix(points, panels: PanelSet, *, far_field_factor=None) -> np.ndarray:
    """Potential at each receiver of each unit source panel, ``-(1/4 pi) int_j dS / r``.

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    panels : PanelSet
        N source panels (integrated over their projected flat quads, docs/method.md §3.4).
    far_field_factor : float or None
        Point-source form beyond this many panel diameters; None keeps it exact.

    Returns
    -------
    ndarray of shape (M, N)
        Influence coefficients B_ij. [m]
    """
    return _matrix(_k_source_potential_matrix, points, panels, far_field_factor)


def doublet_potential(points, panels: PanelSet, mu, *, far_field_factor=None) -> np.ndarray:
    """Potential at each receiver of doublet panels of strengths ``mu`` [m²/s]; shape (M,). [m²/s]"""
    return _summed(_k_doublet_potential, points, panels, mu, "mu", False, *_far(far_field_factor))


def source_potential(points, panels: PanelSet, sigma, *, far_field_factor=None) -> np.ndarray:
    """Potential at each receiver of source panels of strengths ``sigma`` [m/s]; shape (M,). [m²/s]"""
    return _summed(_k_source_potential, points, panels, sigma, "sigma", False, *_far(far_field_factor))


def doublet_velocity(points, panels: PanelSet, mu, *, core: VortexCore = NO_CORE, far_field_factor=None) -> np.ndarray:
    """Velocity at each receiver of doublet panels = vortex rings of circulation ``mu``.

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    panels : PanelSet
        N doublet panels; each ring runs over the true corners, clockwise seen from +n.
    mu : array_like of shape (N,)
        Doublet strengths = ring circulations. [m²/s]
    core : VortexCore
        Desingularisation of the segments (none by default).
    far_field_factor : float or None
        Point-doublet form beyond this many panel diameters; None keeps it exact.

    Returns
    -------
    ndarray of shape (M, 3)
        Induced velocity. [m/s]
    """
    return _summed(_k_doublet_velocity, points, panels, mu, "mu", True, *_far(far_field_factor),
                   float(core.radius), core.code, float(core.exponent))


def source_velocity(points, panels: PanelSet, sigma, *, far_field_factor=None, core: VortexCore = NO_CORE) -> np.ndarray:
    """Velocity at each receiver of flat source panels of strengths ``sigma`` [m/s]; shape (M, 3). [m/s]

    ``core.radius`` r_c > 0 regularises the edges' logarithms with the Plummer kernel
    (:func:`tbem.kernels.elements.source_quad_velocity`); the point form beyond
    ``far_field_factor`` panel diameters stays exact (the core changes a panel's field there by
    about (r_c / r)², r >= 25 D).
    """
    return _summed(_k_source_velocity, points, panels, sigma, "sigma", True, *_far(far_field_factor),
                   float(core.radius))


def segment_velocity(points, starts, ends, gamma, *, core: VortexCore = NO_CORE) -> np.ndarray:
    """Velocity at each receiver of straight vortex segments start->end of circulation ``gamma``.

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    starts, ends : array_like of shape (S, 3)
        Segment end points; the circulation turns right-handed about start->end. [m]
    gamma : array_like of shape (S,)
        Circulations. [m²/s]
    core : VortexCore
        Desingularisation (none by default).

    Returns
    -------
    ndarray of shape (M, 3)
        Induced velocity. [m/s]
    """
    backend.require_initialized()
    pts = as_points(points)
    xa = as_points(starts)
    xb = as_points(ends)
    if xa.shape != xb.shape:
        raise ValueError(f"starts {xa.shape} and ends {xb.shape} must have the same shape")
    gamma = as_strengths(gamma, xa.shape[0], "gamma")
    out = np.zeros((pts.shape[0], 3))
    if out.size and gamma.size:
        seg = np.ascontiguousarray(np.concatenate([xa.T, xb.T]))  # (6, S) structure of arrays
        _k_segment_velocity(pts, seg, gamma, float(core.radius), core.code, float(core.exponent), out)
    return out


@ti.func
def _strip_point(a: ti.template(), b: ti.template(), j, s: ti.f64) -> vec3:
    """The point at fraction s of the way from row a to row b, column j."""
    return _v(a, j) + s * (_v(b, j) - _v(a, j))


@ti.func
def _merged_strip(p, a, b, near: ti.template(), far: ti.template(), j, sg: ti.f64) -> ti.math.vec2:
    """(near, far) weights of the sub-rows from the near edge to fraction sg, merged: with Phi(s) the
    potential of the strip from 0 to s, int_0^sg s dPhi = sg Phi(sg) - int_0^sg Phi ds, the last
    integral by two-point Gauss (exact to (sg L / dist)^4 relative); the far-edge weight is s, the near 1 - s."""
    phi = doublet_quad_potential(p, a, b, _strip_point(near, far, j + 1, sg), _strip_point(near, far, j, sg))
    acc = 0.0
    for q in ti.static(range(2)):
        sq = sg * (0.5 + (q - 0.5) / ti.sqrt(3.0))
        acc += doublet_quad_potential(p, a, b, _strip_point(near, far, j + 1, sq), _strip_point(near, far, j, sq))
    first = sg * phi - 0.5 * sg * acc
    return ti.math.vec2(phi - first, first)


@ti.func
def _sub_row(p, near: ti.template(), far: ti.template(), j, s0: ti.f64, s1: ti.f64) -> ti.math.vec2:
    """(near, far) weights of the constant sub-row between fractions s0 and s1 (its mid-fraction weights)."""
    phi = doublet_quad_potential(p, _strip_point(near, far, j, s0), _strip_point(near, far, j + 1, s0),
                                 _strip_point(near, far, j + 1, s1), _strip_point(near, far, j, s1))
    sm = 0.5 * (s0 + s1)
    return ti.math.vec2((1.0 - sm) * phi, sm * phi)


@ti.kernel
def _k_linear_strip_potential(pts: nd2, near: nd2, far: nd2, edges: nd1, eta: ti.f64, w_near: nd2, w_far: nd2):
    n_edges = edges.shape[0]
    for i, j in ti.ndrange(pts.shape[0], near.shape[0] - 1):
        p = _v(pts, i)
        a, b = _v(near, j), _v(near, j + 1)
        # Distance from the near (trailing) edge segment, and the strip's length.
        ab = b - a
        t = ti.min(ti.max((p - a).dot(ab) / ti.max(ab.dot(ab), 1e-300), 0.0), 1.0)
        dist = (p - (a + t * ab)).norm()
        length = 0.5 * ((_v(far, j) - a).norm() + (_v(far, j + 1) - b).norm())
        # Sub-rows that end within eta * dist of the near edge are merged (_merged_strip). The number
        # merged, g, steps up as the receiver moves away; so that the result is smooth in the receiver
        # (the strongly coupled pitch iteration needs it: docs/method.md §4.2), the merge of g + 1 is
        # blended in over the last MERGE_BAND of the way to its threshold, x = eta dist / L from
        # (1 - MERGE_BAND) edges[g + 1] (or edges[g], if later) to edges[g + 1].
        x = eta * dist / ti.max(length, 1e-300)
        g = 0
        while g + 1 < n_edges - 1 and edges[g + 1] < x:
            g += 1
        blend = 0.0
        if eta > 0.0 and g + 1 < n_edges - 1:
            start = ti.max(edges[g], (1.0 - MERGE_BAND) * edges[g + 1])
            y = ti.min(ti.max((x - start) / (edges[g + 1] - start), 0.0), 1.0)
            blend = y * y * (3.0 - 2.0 * y)
        # The merges of g and (in the blend band) g + 1 sub-rows, each evaluated once (the blend's step
        # needs the g-merge too).
        merged_g = ti.math.vec2(0.0, 0.0)
        if g > 0:
            merged_g = _merged_strip(p, a, b, near, far, j, edges[g])
        merged_next = ti.math.vec2(0.0, 0.0)
        if blend > 0.0:
            merged_next = _merged_strip(p, a, b, near, far, j, edges[g + 1])
        w = ti.math.vec2(0.0, 0.0)
        if g > 0:
            w += merged_g
        first_sub = ti.math.vec2(0.0, 0.0)
        for m in range(g, n_edges - 1):
            v = _sub_row(p, near, far, j, edges[m], edges[m + 1])
            if m == g:
                first_sub = v
            w += v
        if blend > 0.0:
            step = merged_next - first_sub
            if g > 0:
                step -= merged_g
            w += blend * step
        w_near[i, j] = w[0]
        w_far[i, j] = w[1]


def linear_strip_potential(points, near_nodes, far_nodes, edges, *, eta: float = 0.0):
    """Potential at each receiver of a row of strips whose doublet strength is linear across them.

    Strip j is the ruled quad from the near edge (``near_nodes[j]``, ``near_nodes[j + 1]``) to the
    far edge (``far_nodes[j]``, ``far_nodes[j + 1]``), evaluated as constant sub-rows between the
    fractions ``edges`` (0 at the near edge, 1 at the far edge), each at the mean of the linear
    strength over it (docs/method.md §4.2). Sub-rows that end within ``eta`` times the receiver's
    distance from the near edge are merged into one panel, integrated in s by two-point Gauss (0:
    none); the next sub-row's merge is blended in smoothly as the receiver approaches its threshold,
    so that the weights are C¹ in the receiver's position.

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    near_nodes, far_nodes : array_like of shape (N_s + 1, 3)
        The strips' near and far edge nodes. [m]
    edges : array_like of shape (K + 1,)
        Sub-row edges, increasing from 0 to 1.
    eta : float
        Merging ratio (>= 0).

    Returns
    -------
    w_near, w_far : ndarray of shape (M, N_s)
        Potential of strip j for unit strength at its near edge and zero at its far edge, and
        the reverse. [-]
    """
    backend.require_initialized()
    pts, near, far = as_points(points), as_points(near_nodes), as_points(far_nodes)
    s = np.ascontiguousarray(edges, dtype=np.float64)
    if near.shape != far.shape or near.shape[0] < 2:
        raise ValueError(f"near_nodes {near.shape} and far_nodes {far.shape} must be the same (N_s + 1, 3), N_s >= 1")
    if s.ndim != 1 or s.size < 2 or s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise ValueError("edges must increase from 0 to 1")
    if not (np.isfinite(eta) and eta >= 0.0):
        raise ValueError(f"eta = {eta!r} is invalid: it must be >= 0")
    w_near = np.zeros((pts.shape[0], near.shape[0] - 1))
    w_far = np.zeros_like(w_near)
    if w_near.size:
        _k_linear_strip_potential(pts, near, far, s, float(eta), w_near, w_far)
    return w_near, w_far
