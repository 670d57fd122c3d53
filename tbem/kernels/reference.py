"""Pure-NumPy reference of :mod:`tbem.kernels.influence`: same names, same signatures.

Every formula is written as in docs/method.md §3 and :mod:`tbem.kernels.elements`, on blocks of
receiver x panel pairs. Vectors are tuples of three (m, n) component arrays, which is about
2.5x faster in NumPy than stacked (m, n, 3) arrays (no cross-product temporaries) and keeps the
code close to the Taichi elements. It serves the parity tests, debugging, the benchmark
baseline, and the ``backend="numpy"`` solver path.
"""

from __future__ import annotations

import numpy as np

from tbem.kernels.core import NO_CORE, VortexCore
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

INV_4PI = 1.0 / (4.0 * np.pi)
_ROWS = 16  # receivers per block: (16, N) temporaries stay in cache (measured best of 4-64)


# ---- vector algebra on component tuples ---------------------------------------------------------
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


def _inv(length):
    return 1.0 / np.maximum(length, 1e-300)


def _rel(p, table, row):
    """r = p - x for the corner stored at rows row..row+2 of the panel table: (m, n) components."""
    return (p[0] - table[row], p[1] - table[row + 1], p[2] - table[row + 2])


# ---- elements (twins of tbem.kernels.elements) ----------------------------------------------------
def _quad_solid_angle(r, lengths):
    """Solid angle from corner offsets r[k] = p - x_k and their lengths (van Oosterom-Strackee)."""

    def terms(a, b, c):
        num = _dot(r[a], _cross(r[b], r[c]))
        den = (lengths[a] * lengths[b] * lengths[c] + _dot(r[a], r[b]) * lengths[c]
               + _dot(r[a], r[c]) * lengths[b] + _dot(r[b], r[c]) * lengths[a])
        return num, den

    n1, d1 = terms(0, 1, 2)
    n2, d2 = terms(0, 2, 3)
    half = np.arctan2(n1 * d2 + n2 * d1, d1 * d2 - n1 * n2)
    half = np.where((n1 > 0) & (n2 > 0) & (half < 0), half + 2 * np.pi, half)
    half = np.where((n1 < 0) & (n2 < 0) & (half > 0), half - 2 * np.pi, half)
    return 2.0 * half


def _edge_log(la, lb, d):
    ok = (d > 1e-300) & (la + lb - d > 1e-14 * d)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, np.log(np.where(ok, (la + lb + d) / (la + lb - d), 1.0)), 0.0)


def _corner_offsets(p, table, first_row):
    r = [_rel(p, table, first_row + 3 * k) for k in range(4)]
    return r, [np.sqrt(_dot(rk, rk)) for rk in r]


def _normal(table):
    return (table[ROW_NORMAL], table[ROW_NORMAL + 1], table[ROW_NORMAL + 2])


def _doublet_phi(p, table):
    r, lengths = _corner_offsets(p, table, ROW_CORNERS)
    return INV_4PI * _quad_solid_angle(r, lengths)


def _source_phi(p, table):
    r, lengths = _corner_offsets(p, table, ROW_PROJECTED)
    n = _normal(table)
    acc = 0.0
    for e in range(4):
        ra, rb = r[e], r[(e + 1) % 4]
        edge = _sub(ra, rb)
        d = np.sqrt(_dot(edge, edge))
        acc = acc + _dot(_cross(edge, ra), n) * _inv(d) * _edge_log(lengths[e], lengths[(e + 1) % 4], d)
    z = _dot(r[0], n)
    return -INV_4PI * (acc - z * _quad_solid_angle(r, lengths))


def _edge_log_cored(la, lb, d, core_radius):
    if core_radius <= 0.0:
        return _edge_log(la, lb, d)
    a, b = np.sqrt(la * la + core_radius**2), np.sqrt(lb * lb + core_radius**2)
    ok = d > 1e-300
    return np.where(ok, np.log(np.where(ok, (a + b + d) / (a + b - d), 1.0)), 0.0)


def _source_u(p, table, core_radius=0.0):
    r, lengths = _corner_offsets(p, table, ROW_PROJECTED)
    n = _normal(table)
    u = _scale(_quad_solid_angle(r, lengths), n)
    for e in range(4):
        ra, rb = r[e], r[(e + 1) % 4]
        edge = _sub(ra, rb)
        d = np.sqrt(_dot(edge, edge))
        w = _edge_log_cored(lengths[e], lengths[(e + 1) % 4], d, core_radius) * _inv(d)
        c = _cross(edge, n)
        u = (u[0] + w * c[0], u[1] + w * c[1], u[2] + w * c[2])
    return _scale(INV_4PI, u)


def _core_denominator(cross2, r02, core: VortexCore):
    c2 = core.radius**2 * r02
    code = core.code
    if code == 1:
        nexp = core.exponent
        if nexp == 2.0:
            return np.sqrt(cross2 * cross2 + c2 * c2)
        if nexp == 1.0:
            return cross2 + c2
        big = np.maximum(cross2, c2)
        small = np.minimum(cross2, c2)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(big > 0.0, big * (1.0 + (small / np.where(big > 0, big, 1.0)) ** nexp) ** (1.0 / nexp), 0.0)
    if code == 2:
        return np.maximum(cross2, c2)
    if code == 3:
        return cross2 + c2
    return cross2


def _inv_core(r2, core: VortexCore):
    """1/|r|, or 1/sqrt(|r|² + r_c²) for the Rosenhead-Moore core (twin of elements._inv_core)."""
    if core.code == 3:
        return 1.0 / np.sqrt(r2 + core.radius**2)
    return _inv(np.sqrt(r2))


def _segment_rel(ra, rb, ia, ib, core: VortexCore):
    """Unit-circulation Biot-Savart velocity from r_a = p - x_a, r_b and inverse lengths."""
    cr = _cross(ra, rb)
    cross2 = _dot(cr, cr)
    r0 = _sub(ra, rb)
    r02 = _dot(r0, r0)
    den = _core_denominator(cross2, r02, core)
    floor = 1e-24 * r02 * r02
    t = (r0[0] * (ra[0] * ia - rb[0] * ib) + r0[1] * (ra[1] * ia - rb[1] * ib) + r0[2] * (ra[2] * ia - rb[2] * ib))
    scale = np.where(den > floor, INV_4PI * t / np.maximum(den, floor + 1e-300), 0.0)
    return _scale(scale, cr)


def _doublet_u(p, table, core: VortexCore):
    r, lengths = _corner_offsets(p, table, ROW_CORNERS)
    inv = [_inv_core(length * length, core) for length in lengths]
    u = (0.0, 0.0, 0.0)
    for e in range(4):
        s = _segment_rel(r[e], r[(e + 1) % 4], inv[e], inv[(e + 1) % 4], core)
        u = (u[0] - s[0], u[1] - s[1], u[2] - s[2])
    return u




def _far_weight(p, table, far2):
    """Smoothstep weight of the point form (0 inside R D, 1 beyond (1 + BLEND) R D); None if all 0."""
    if far2 == 0.0:
        return None
    r = _rel(p, table, ROW_AREA_CENTROID)
    x = np.clip((np.sqrt(_dot(r, r) / (far2 * table[ROW_DIAMETER] ** 2)) - 1.0) / BLEND, 0.0, 1.0)
    w = x * x * (3.0 - 2.0 * x)
    return w if w.any() else None


def _point_doublet_phi(p, table):
    r = _rel(p, table, ROW_AREA_CENTROID)
    rn = np.sqrt(_dot(r, r))
    return INV_4PI * table[ROW_AREA] * _dot(_normal(table), r) / rn**3


def _point_source_phi(p, table):
    r = _rel(p, table, ROW_AREA_CENTROID)
    return -INV_4PI * table[ROW_AREA] / np.sqrt(_dot(r, r))


def _point_doublet_u(p, table):
    r = _rel(p, table, ROW_AREA_CENTROID)
    r2 = _dot(r, r)
    n = _normal(table)
    a = INV_4PI * table[ROW_AREA] / (r2 * np.sqrt(r2))
    b = 3.0 * _dot(n, r) / r2
    return tuple(a * (n[k] - b * r[k]) for k in range(3))


def _point_source_u(p, table):
    r = _rel(p, table, ROW_AREA_CENTROID)
    rn = np.sqrt(_dot(r, r))
    return _scale(INV_4PI * table[ROW_AREA] / rn**3, r)


def _with_far(exact, point, p, table, far2):
    w = _far_weight(p, table, far2)
    if w is None:
        return exact
    far = point(p, table)
    if isinstance(exact, tuple):
        return tuple(np.where(w > 0, w * f, 0.0) + (1.0 - w) * e for e, f in zip(exact, far))
    return np.where(w > 0, w * far, 0.0) + (1.0 - w) * exact


# ---- drivers -----------------------------------------------------------------------------------
def _far2(far_field_factor):
    far2 = far_field_squared(far_field_factor)
    return 0.0 if far2 is None else far2


def _blocks(points):
    pts = as_points(points)
    for start in range(0, pts.shape[0], _ROWS):
        block = pts[start:start + _ROWS]
        yield slice(start, start + block.shape[0]), (block[:, 0:1], block[:, 1:2], block[:, 2:3])


def _matrix(element, point_form, points, panels, far2):
    pts = as_points(points)
    out = np.empty((pts.shape[0], panels.num_panels))
    if out.size:
        for sl, p in _blocks(pts):
            out[sl] = _with_far(element(p, panels.table), point_form, p, panels.table, far2)
    return out


def _summed(evaluate, points, weights, vector):
    pts = as_points(points)
    out = np.zeros((pts.shape[0], 3) if vector else pts.shape[0])
    if pts.shape[0] == 0 or weights.size == 0:
        return out
    for sl, p in _blocks(pts):
        vals = evaluate(p)
        out[sl] = np.stack([v @ weights for v in vals], axis=-1) if vector else vals @ weights
    return out


def doublet_potential_matrix(points, panels: PanelSet, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.doublet_potential_matrix`."""
    return _matrix(_doublet_phi, _point_doublet_phi, points, panels, _far2(far_field_factor))


def source_potential_matrix(points, panels: PanelSet, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.source_potential_matrix`."""
    return _matrix(_source_phi, _point_source_phi, points, panels, _far2(far_field_factor))


def doublet_potential(points, panels: PanelSet, mu, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.doublet_potential`."""
    mu = as_strengths(mu, panels.num_panels, "mu")
    far2, t = _far2(far_field_factor), panels.table
    return _summed(lambda p: _with_far(_doublet_phi(p, t), _point_doublet_phi, p, t, far2), points, mu, False)


def source_potential(points, panels: PanelSet, sigma, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.source_potential`."""
    sigma = as_strengths(sigma, panels.num_panels, "sigma")
    far2, t = _far2(far_field_factor), panels.table
    return _summed(lambda p: _with_far(_source_phi(p, t), _point_source_phi, p, t, far2), points, sigma, False)


def doublet_velocity(points, panels: PanelSet, mu, *, core: VortexCore = NO_CORE, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.doublet_velocity`."""
    mu = as_strengths(mu, panels.num_panels, "mu")
    far2, t = _far2(far_field_factor), panels.table
    return _summed(lambda p: _with_far(_doublet_u(p, t, core), _point_doublet_u, p, t, far2), points, mu, True)


def source_velocity(points, panels: PanelSet, sigma, *, far_field_factor=None, core: VortexCore = NO_CORE) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.source_velocity`."""
    sigma = as_strengths(sigma, panels.num_panels, "sigma")
    far2, t, rc = _far2(far_field_factor), panels.table, float(core.radius)
    return _summed(lambda p: _with_far(_source_u(p, t, rc), _point_source_u, p, t, far2), points, sigma, True)


def segment_velocity(points, starts, ends, gamma, *, core: VortexCore = NO_CORE) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.segment_velocity`."""
    xa = as_points(starts)
    xb = as_points(ends)
    if xa.shape != xb.shape:
        raise ValueError(f"starts {xa.shape} and ends {xb.shape} must have the same shape")
    gamma = as_strengths(gamma, xa.shape[0], "gamma")
    seg = np.concatenate([xa.T, xb.T])

    def evaluate(p):
        ra, rb = _rel(p, seg, 0), _rel(p, seg, 3)
        return _segment_rel(ra, rb, _inv_core(_dot(ra, ra), core), _inv_core(_dot(rb, rb), core), core)

    return _summed(evaluate, points, gamma, True)


def linear_strip_potential(points, near_nodes, far_nodes, edges, *, eta: float = 0.0):
    """NumPy twin of :func:`tbem.kernels.influence.linear_strip_potential` (per receiver)."""
    pts, near, far = as_points(points), as_points(near_nodes), as_points(far_nodes)
    s = np.asarray(edges, dtype=float)
    n_s = near.shape[0] - 1
    w_near = np.zeros((pts.shape[0], n_s))
    w_far = np.zeros_like(w_near)

    def quad_phi(p, corners):
        table = PanelSet.from_corners(np.asarray(corners)[None]).table
        col = tuple(np.array([[c]]) for c in p)
        return float(_doublet_phi(col, table)[0, 0])

    for i, p in enumerate(pts):
        for j in range(n_s):
            a, b = near[j], near[j + 1]
            ab = b - a
            t = np.clip((p - a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
            dist = np.linalg.norm(p - (a + t * ab))
            length = 0.5 * (np.linalg.norm(far[j] - a) + np.linalg.norm(far[j + 1] - b))
            point = lambda col, f: near[col] + f * (far[col] - near[col])  # noqa: E731

            def merged(sg):  # the sub-rows up to sg merged, as in the Taichi kernel (two-point Gauss in s)
                phi = quad_phi(p, [a, b, point(j + 1, sg), point(j, sg)])
                gauss = [quad_phi(p, [a, b, point(j + 1, sq), point(j, sq)])
                         for sq in (sg * (0.5 - 0.5 / np.sqrt(3.0)), sg * (0.5 + 0.5 / np.sqrt(3.0)))]
                first = sg * phi - 0.5 * sg * sum(gauss)
                return np.array([phi - first, first])

            def sub_row(m):
                phi = quad_phi(p, [point(j, s[m]), point(j + 1, s[m]), point(j + 1, s[m + 1]), point(j, s[m + 1])])
                sm = 0.5 * (s[m] + s[m + 1])
                return np.array([(1.0 - sm) * phi, sm * phi])

            x = eta * dist / max(length, 1e-300)
            g = 0
            while g + 1 < s.size - 1 and s[g + 1] < x:
                g += 1
            w = merged(s[g]) if g > 0 else np.zeros(2)
            for m in range(g, s.size - 1):
                w = w + sub_row(m)
            if eta > 0.0 and g + 1 < s.size - 1:  # the next merge blended in (C¹ in the receiver)
                start = max(s[g], (1.0 - MERGE_BAND) * s[g + 1])
                y = min(max((x - start) / (s[g + 1] - start), 0.0), 1.0)
                blend = y * y * (3.0 - 2.0 * y)
                if blend > 0.0:
                    w = w + blend * (merged(s[g + 1]) - sub_row(g) - (merged(s[g]) if g > 0 else 0.0))
            w_near[i, j] += w[0]
            w_far[i, j] += w[1]
    return w_near, w_far
