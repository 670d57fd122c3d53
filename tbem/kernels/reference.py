"""Pure-NumPy reference of :mod:`tbem.kernels.influence`: same names, same signatures.

Slow but transparent: every formula is written as in METHOD.md §3 on broadcast arrays of
receiver-panel pairs, processed in chunks to bound memory. It is used for the parity tests,
for debugging, and as the ``backend="numpy"`` solver path where Taichi is not wanted.
"""

from __future__ import annotations

import numpy as np

from tbem.kernels.core import NO_CORE, VortexCore
from tbem.kernels.panels import PanelSet, as_points, as_strengths

INV_4PI = 1.0 / (4.0 * np.pi)
_CHUNK_PAIRS = 1 << 18  # receiver-panel pairs per chunk (~ a few MB per temporary)


def _dot(a, b):
    """Dot product over the last axis (explicit components: faster than einsum for 3-vectors)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a, b):
    """Cross product over the last axis."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def _norm(a):
    return np.sqrt(_dot(a, a))


def _chunks(num_points: int, num_elements: int):
    rows = max(1, _CHUNK_PAIRS // max(1, num_elements))
    for start in range(0, num_points, rows):
        yield slice(start, min(num_points, start + rows))


def _far2(far_field_factor):
    if far_field_factor is None:
        return 0.0
    if not (np.isfinite(far_field_factor) and far_field_factor > 1.0):
        raise ValueError(f"far_field_factor = {far_field_factor!r} is invalid: it must be None or a finite number > 1")
    return float(far_field_factor) ** 2


def _is_far(p, panels: PanelSet, far2: float):
    """Boolean (m, n) mask of the pairs evaluated by the point forms."""
    r = p - panels.area_centroid[None, :, :]
    if far2 == 0.0:
        return np.zeros(r.shape[:2], dtype=bool)
    return _dot(r, r) > far2 * panels.diameter[None, :] ** 2


def _triangle_terms(r1, r2, r3, l1, l2, l3):
    num = _dot(r1, _cross(r2, r3))
    den = l1 * l2 * l3 + _dot(r1, r2) * l3 + _dot(r1, r3) * l2 + _dot(r2, r3) * l1
    return num, den


def _quad_solid_angle(p, x):
    """Signed solid angle of quads ``x`` (…, 4, 3) seen from ``p`` (…, 3), split (1,2,3)+(1,3,4)."""
    r = [p - x[..., k, :] for k in range(4)]
    lengths = [_norm(rk) for rk in r]
    n1, d1 = _triangle_terms(r[0], r[1], r[2], lengths[0], lengths[1], lengths[2])
    n2, d2 = _triangle_terms(r[0], r[2], r[3], lengths[0], lengths[2], lengths[3])
    half = np.arctan2(n1 * d2 + n2 * d1, d1 * d2 - n1 * n2)
    half = np.where((n1 > 0) & (n2 > 0) & (half < 0), half + 2 * np.pi, half)
    half = np.where((n1 < 0) & (n2 < 0) & (half > 0), half - 2 * np.pi, half)
    return 2.0 * half


def _edge_logs(p, q):
    """``L_e`` and edge vectors / lengths for the four edges of quads q (…, 4, 3)."""
    out = []
    for e in range(4):
        qa, qb = q[..., e, :], q[..., (e + 1) % 4, :]
        edge = qb - qa
        d = _norm(edge)
        ra, rb = _norm(p - qa), _norm(p - qb)
        ok = (d > 1e-300) & (ra + rb - d > 1e-14 * d)
        with np.errstate(divide="ignore", invalid="ignore"):
            log = np.where(ok, np.log(np.where(ok, (ra + rb + d) / (ra + rb - d), 1.0)), 0.0)
        out.append((qa, edge, d, log))
    return out


def _source_integral(p, q, n):
    z = _dot(p - q[..., 0, :], n)
    acc = np.zeros(np.broadcast_shapes(p.shape[:-1], q.shape[:-2]))
    for qa, edge, d, log in _edge_logs(p, q):
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(d > 1e-300, _dot(_cross(edge, p - qa), n) / np.where(d > 1e-300, d, 1.0), 0.0)
        acc = acc + s * log
    return acc - z * _quad_solid_angle(p, q)


def _source_velocity_unit(p, q, n):
    acc = np.zeros(np.broadcast_shapes(p.shape, q.shape[:-2] + (3,)))
    for _qa, edge, d, log in _edge_logs(p, q):
        with np.errstate(divide="ignore", invalid="ignore"):
            nu = np.where((d > 1e-300)[..., None], _cross(edge, n) / np.where(d > 1e-300, d, 1.0)[..., None], 0.0)
        acc = acc + log[..., None] * nu
    return INV_4PI * (acc + _quad_solid_angle(p, q)[..., None] * n)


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
    return cross2


def _inv(length):
    return 1.0 / np.maximum(length, 1e-300)


def _segment_rel(ra, rb, ia, ib, core: VortexCore):
    """Unit-circulation Biot-Savart velocity from r_a = p - x_a, r_b and inverse lengths."""
    cr = _cross(ra, rb)
    cross2 = _dot(cr, cr)
    r0 = ra - rb
    r02 = _dot(r0, r0)
    den = _core_denominator(cross2, r02, core)
    ok = den > 1e-24 * r02 * r02
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(ok, INV_4PI * _dot(r0, ra * ia[..., None] - rb * ib[..., None]) / np.where(ok, den, 1.0), 0.0)
    return scale[..., None] * cr


def _segment_unit(p, xa, xb, core: VortexCore):
    """Unit-circulation Biot-Savart velocity of segments a->b at p (broadcast), with core."""
    ra, rb = p - xa, p - xb
    return _segment_rel(ra, rb, _inv(_norm(ra)), _inv(_norm(rb)), core)


def _ring_unit(p, x, core: VortexCore):
    r = [p - x[..., k, :] for k in range(4)]
    inv = [_inv(_norm(rk)) for rk in r]
    u = 0.0
    for e in range(4):
        u = u + _segment_rel(r[e], r[(e + 1) % 4], inv[e], inv[(e + 1) % 4], core)
    return -u


def _point_doublet_phi(p, panels):
    r = p - panels.area_centroid[None]
    rn = _norm(r)
    return INV_4PI * panels.area[None] * _dot(panels.normal[None], r) / rn**3


def _point_source_phi(p, panels):
    return -INV_4PI * panels.area[None] / _norm(p - panels.area_centroid[None])


def _point_doublet_u(p, panels):
    r = p - panels.area_centroid[None]
    r2 = _dot(r, r)
    n = panels.normal[None]
    return (INV_4PI * panels.area[None] / (r2 * np.sqrt(r2)))[..., None] * (n - (3.0 * _dot(n, r) / r2)[..., None] * r)


def _point_source_u(p, panels):
    r = p - panels.area_centroid[None]
    rn = _norm(r)
    return (INV_4PI * panels.area[None] / rn**3)[..., None] * r


def _doublet_phi_block(p, panels, far2):
    far = _is_far(p, panels, far2)
    exact = INV_4PI * _quad_solid_angle(p, panels.corners[None])
    if far.any():
        exact = np.where(far, _point_doublet_phi(p, panels), exact)
    return exact


def _source_phi_block(p, panels, far2):
    far = _is_far(p, panels, far2)
    exact = -INV_4PI * _source_integral(p, panels.projected[None], panels.normal[None])
    if far.any():
        exact = np.where(far, _point_source_phi(p, panels), exact)
    return exact


def _doublet_u_block(p, panels, far2, core):
    far = _is_far(p, panels, far2)
    exact = _ring_unit(p, panels.corners[None], core)
    if far.any():
        exact = np.where(far[..., None], _point_doublet_u(p, panels), exact)
    return exact


def _source_u_block(p, panels, far2):
    far = _is_far(p, panels, far2)
    exact = _source_velocity_unit(p, panels.projected[None], panels.normal[None])
    if far.any():
        exact = np.where(far[..., None], _point_source_u(p, panels), exact)
    return exact


def _matrix(block, points, panels, *args):
    pts = as_points(points)
    out = np.empty((pts.shape[0], panels.num_panels))
    for sl in _chunks(pts.shape[0], panels.num_panels):
        out[sl] = block(pts[sl, None, :], panels, *args)
    return out


def _summed(block, points, panels, weights, ncomp, *args):
    pts = as_points(points)
    out = np.zeros((pts.shape[0],) + ((ncomp,) if ncomp else ()))
    if weights.size == 0:
        return out
    for sl in _chunks(pts.shape[0], panels.num_panels):
        vals = block(pts[sl, None, :], panels, *args)
        out[sl] = np.einsum("mn...,n->m...", vals, weights)
    return out


def doublet_potential_matrix(points, panels: PanelSet, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.doublet_potential_matrix`."""
    return _matrix(_doublet_phi_block, points, panels, _far2(far_field_factor))


def source_potential_matrix(points, panels: PanelSet, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.source_potential_matrix`."""
    return _matrix(_source_phi_block, points, panels, _far2(far_field_factor))


def doublet_potential(points, panels: PanelSet, mu, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.doublet_potential`."""
    mu = as_strengths(mu, panels.num_panels, "mu")
    return _summed(_doublet_phi_block, points, panels, mu, 0, _far2(far_field_factor))


def source_potential(points, panels: PanelSet, sigma, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.source_potential`."""
    sigma = as_strengths(sigma, panels.num_panels, "sigma")
    return _summed(_source_phi_block, points, panels, sigma, 0, _far2(far_field_factor))


def doublet_velocity(points, panels: PanelSet, mu, *, core: VortexCore = NO_CORE, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.doublet_velocity`."""
    mu = as_strengths(mu, panels.num_panels, "mu")
    return _summed(_doublet_u_block, points, panels, mu, 3, _far2(far_field_factor), core)


def source_velocity(points, panels: PanelSet, sigma, *, far_field_factor=None) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.source_velocity`."""
    sigma = as_strengths(sigma, panels.num_panels, "sigma")
    return _summed(_source_u_block, points, panels, sigma, 3, _far2(far_field_factor))


def segment_velocity(points, starts, ends, gamma, *, core: VortexCore = NO_CORE) -> np.ndarray:
    """NumPy twin of :func:`tbem.kernels.influence.segment_velocity`."""
    pts = as_points(points)
    xa = as_points(starts)
    xb = as_points(ends)
    if xa.shape != xb.shape:
        raise ValueError(f"starts {xa.shape} and ends {xb.shape} must have the same shape")
    gamma = as_strengths(gamma, xa.shape[0], "gamma")
    out = np.zeros((pts.shape[0], 3))
    for sl in _chunks(pts.shape[0], max(1, xa.shape[0])):
        u = _segment_unit(pts[sl, None, :], xa[None], xb[None], core)
        out[sl] = np.einsum("msk,s->mk", u, gamma)
    return out
