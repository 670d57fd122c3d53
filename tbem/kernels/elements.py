"""Taichi building blocks: one ``@ti.func`` per physical element, float64, written once.

Every function here takes the receiver point ``p`` and the element's geometry as ``ti.math``
vectors and returns the influence of a **unit** strength element. Conventions (docs/method.md §3):

* quad corners ``x1..x4`` counter-clockwise about the unit normal ``n`` (into the fluid);
* doublet potential ``phi = mu Omega / (4 pi)`` with the signed solid angle ``Omega > 0`` on the
  ``+n`` side (so a closed outward-normal surface gives ``sum = -1`` at an interior point);
* source potential ``phi = -(sigma / 4 pi) int dS / r``;
* a doublet panel equals a vortex ring of circulation ``mu`` on its edges, turning clockwise
  seen from ``+n``: ``u = -mu sum_edges K(a -> b)`` with ``K`` the unit segment law below.

No fields, no ``ti.init``, no imports from the rest of tbem (kernels know panels, not wings).
The pure-NumPy twin of every function lives in :mod:`tbem.kernels.reference`.
"""


import math  # no "from __future__ import annotations": taichi reads annotations at definition

import taichi as ti

INV_4PI = 1.0 / (4.0 * math.pi)
vec3 = ti.math.vec3


@ti.func
def _inv(length: ti.f64) -> ti.f64:
    """1/length, finite at 0 (the vector it scales is then the zero vector)."""
    return 1.0 / ti.max(length, 1e-300)


@ti.func
def triangle_solid_angle_terms(r1: vec3, r2: vec3, r3: vec3, l1: ti.f64, l2: ti.f64, l3: ti.f64) -> ti.math.vec2:
    """Numerator and denominator of tan(Omega/2) of a triangle seen from p, ``r_k = p - x_k``.

    van Oosterom & Strackee (1983), IEEE Trans. BME 30:125:
    ``N = r1·(r2 x r3)``, ``D = l1 l2 l3 + (r1·r2) l3 + (r1·r3) l2 + (r2·r3) l1``, and
    ``Omega = 2 atan2(N, D)`` for vertices counter-clockwise about the normal.
    """
    num = r1.dot(r2.cross(r3))
    den = l1 * l2 * l3 + r1.dot(r2) * l3 + r1.dot(r3) * l2 + r2.dot(r3) * l1
    return ti.math.vec2(num, den)


@ti.func
def quad_solid_angle_rel(r1: vec3, r2: vec3, r3: vec3, r4: vec3, l1: ti.f64, l2: ti.f64, l3: ti.f64,
                         l4: ti.f64) -> ti.f64:
    """Signed solid angle [sr] of a quad from the corner offsets ``r_k = p - x_k`` and ``l_k = |r_k|``.

    The quad is split into (x1,x2,x3) + (x1,x3,x4). The two half-angles are added as one complex
    product, ``atan2(n1 d2 + n2 d1, d1 d2 - n1 n2)``, which saves one ``atan2`` (the kernel's
    bottleneck, measured in benchmarks/bench_kernels.py); the branch is restored from the signs of the two numerators, so
    the result equals the sum of the two triangle solid angles everywhere off the panel (on the
    panel itself the solver sets the self-influence).
    """
    a = triangle_solid_angle_terms(r1, r2, r3, l1, l2, l3)
    b = triangle_solid_angle_terms(r1, r3, r4, l1, l3, l4)
    half = ti.atan2(a[0] * b[1] + b[0] * a[1], a[1] * b[1] - a[0] * b[0])
    # The product form returns the sum of the half-angles modulo 2 pi. The sum leaves (-pi, pi]
    # only when both half-angles have the same sign (a point inside the fold of a warped quad).
    if a[0] > 0.0 and b[0] > 0.0 and half < 0.0:
        half += 2.0 * math.pi
    elif a[0] < 0.0 and b[0] < 0.0 and half > 0.0:
        half -= 2.0 * math.pi
    return 2.0 * half


@ti.func
def quad_solid_angle(p: vec3, x1: vec3, x2: vec3, x3: vec3, x4: vec3) -> ti.f64:
    """Signed solid angle [sr] of the quad (x1, x2, x3, x4) seen from p (> 0 on the +n side)."""
    r1 = p - x1
    r2 = p - x2
    r3 = p - x3
    r4 = p - x4
    return quad_solid_angle_rel(r1, r2, r3, r4, r1.norm(), r2.norm(), r3.norm(), r4.norm())


@ti.func
def doublet_quad_potential(p: vec3, x1: vec3, x2: vec3, x3: vec3, x4: vec3) -> ti.f64:
    """Potential at p of a unit doublet quad, ``Omega / (4 pi)`` (exact, true corners). [-]"""
    return INV_4PI * quad_solid_angle(p, x1, x2, x3, x4)


@ti.func
def _edge_log(la: ti.f64, lb: ti.f64, d: ti.f64) -> ti.f64:
    """``L_e = ln((r_a + r_b + d)/(r_a + r_b - d))``; 0 for a degenerate edge or a point on it.

    On the edge segment itself the logarithm diverges but its weight (s_e in the potential, the
    in-plane normal in the velocity) makes the finite limit 0 the right value to return.
    """
    out = 0.0
    if d > 1e-300 and la + lb - d > 1e-14 * d:
        out = ti.log((la + lb + d) / (la + lb - d))
    return out


@ti.func
def source_quad_terms(p: vec3, q1: vec3, q2: vec3, q3: vec3, q4: vec3, n: vec3) -> ti.math.vec4:
    """Parts of the flat source quad potential: ``(sum_e s_e L_e, Omega', z, 0)``.

    The four corner distances are computed once and shared by the edge logarithms and the solid
    angle; see :func:`source_quad_integral` for the formulas.
    """
    r1 = p - q1
    r2 = p - q2
    r3 = p - q3
    r4 = p - q4
    l1, l2, l3, l4 = r1.norm(), r2.norm(), r3.norm(), r4.norm()
    omega = quad_solid_angle_rel(r1, r2, r3, r4, l1, l2, l3, l4)
    acc = 0.0
    rs = ti.Matrix.rows([r1, r2, r3, r4])
    ls = ti.Vector([l1, l2, l3, l4])
    for e in ti.static(range(4)):
        ra = vec3(rs[e, 0], rs[e, 1], rs[e, 2])
        rb = vec3(rs[(e + 1) % 4, 0], rs[(e + 1) % 4, 1], rs[(e + 1) % 4, 2])
        edge = ra - rb  # q_b - q_a
        d = edge.norm()
        acc += edge.cross(ra).dot(n) * _inv(d) * _edge_log(ls[e], ls[(e + 1) % 4], d)
    return ti.math.vec4(acc, omega, r1.dot(n), 0.0)


@ti.func
def source_quad_integral(p: vec3, q1: vec3, q2: vec3, q3: vec3, q4: vec3, n: vec3) -> ti.f64:
    """``int dS / r`` over the flat quad q1..q4 (projected corners) with unit normal n. [m]

    Katz & Plotkin (2001) eq. 10.89 written orientation-free (docs/method.md §3):
    ``sum_e s_e L_e - z Omega'``, with ``s_e = ((q_b - q_a) x (p - q_a))·n / d_e`` the signed
    in-plane distance (> 0 inside), ``z = (p - q1)·n`` and ``Omega'`` the solid angle of the
    flat panel (docs/method.md §3.4: not of the true corners).
    """
    t = source_quad_terms(p, q1, q2, q3, q4, n)
    return t[0] - t[2] * t[1]


@ti.func
def source_quad_potential(p: vec3, q1: vec3, q2: vec3, q3: vec3, q4: vec3, n: vec3) -> ti.f64:
    """Potential at p of a unit source on the flat quad q1..q4, ``-(1/4 pi) int dS/r``. [m]"""
    return -INV_4PI * source_quad_integral(p, q1, q2, q3, q4, n)


@ti.func
def _edge_log_cored(la: ti.f64, lb: ti.f64, d: ti.f64, core_radius: ti.f64) -> ti.f64:
    """``L_e`` with the corner distances ``sqrt(l² + r_c²)``: the edge integral of the Plummer
    (Rosenhead-Moore) kernel ``1/sqrt(|x - y|² + r_c²)``, finite on the edge; ``r_c = 0`` is exact."""
    out = 0.0
    if core_radius > 0.0:
        c2 = core_radius * core_radius
        a = ti.sqrt(la * la + c2)
        b = ti.sqrt(lb * lb + c2)
        if d > 1e-300:
            out = ti.log((a + b + d) / (a + b - d))  # a + b > d for r_c > 0
    else:
        out = _edge_log(la, lb, d)
    return out


@ti.func
def source_quad_velocity(p: vec3, q1: vec3, q2: vec3, q3: vec3, q4: vec3, n: vec3, core_radius: ti.f64) -> vec3:
    """Velocity at p of a unit source on the flat quad, ``(1/4 pi)[sum_e L_e nu_e + Omega' n]``. [-]

    ``nu_e = (q_b - q_a) x n / d_e`` is the outward in-plane normal of edge e [KP §10.4.1].

    ``core_radius`` r_c > 0 regularises the in-plane part, the only one that is singular (like
    ln of the distance) on the panel's edges: ``L_e`` is then the edge integral of the Plummer
    kernel ``(|x - y|² + r_c²)^(-1/2)``, i.e. the in-plane velocity of the panel under that
    kernel, exactly. The normal part ``Omega' n`` (bounded: the jump sigma/2 across the sheet)
    stays exact. The roll-up uses it at the wake nodes with the vortex core's radius (docs/method.md
    §5.4): near a finite-angle TE the exact source velocity carries the weak stagnation's ln(1/r),
    r the distance from the TE, which released rows sampled at ~U dt. ``r_c = 0`` is the exact law.
    """
    r1 = p - q1
    r2 = p - q2
    r3 = p - q3
    r4 = p - q4
    l1, l2, l3, l4 = r1.norm(), r2.norm(), r3.norm(), r4.norm()
    acc = quad_solid_angle_rel(r1, r2, r3, r4, l1, l2, l3, l4) * n
    rs = ti.Matrix.rows([r1, r2, r3, r4])
    ls = ti.Vector([l1, l2, l3, l4])
    for e in ti.static(range(4)):
        ra = vec3(rs[e, 0], rs[e, 1], rs[e, 2])
        rb = vec3(rs[(e + 1) % 4, 0], rs[(e + 1) % 4, 1], rs[(e + 1) % 4, 2])
        edge = ra - rb
        d = edge.norm()
        acc += (_edge_log_cored(ls[e], ls[(e + 1) % 4], d, core_radius) * _inv(d)) * edge.cross(n)
    return INV_4PI * acc


@ti.func
def _inv_core(r2: ti.f64, core_radius: ti.f64, core_model: ti.template()) -> ti.f64:
    """1/|r| of a corner, or 1/sqrt(|r|² + r_c²) for the Rosenhead-Moore core (model 3), whose
    segment law is then the exact integral of the radial kernel (|x - y|² + r_c²)^(-3/2)."""
    inv = _inv(ti.sqrt(r2))
    if ti.static(core_model == 3):
        inv = 1.0 / ti.sqrt(r2 + core_radius * core_radius)
    return inv


@ti.func
def _core_denominator(cross2: ti.f64, r02: ti.f64, core_radius: ti.f64, core_model: ti.template(),
                      core_exponent: ti.f64) -> ti.f64:
    """``|r1 x r2|²`` regularised by the core model (compile-time choice; docs/method.md §5.4)."""
    den = cross2
    if ti.static(core_model == 1):  # Vatistas of order n
        c2 = core_radius * core_radius * r02
        if core_exponent == 2.0:
            den = ti.sqrt(cross2 * cross2 + c2 * c2)
        elif core_exponent == 1.0:
            den = cross2 + c2
        else:
            # (a^n + b^n)^(1/n) = max (1 + (min/max)^n)^(1/n): no overflow for large n.
            big = ti.max(cross2, c2)
            if big > 0.0:
                den = big * ti.pow(1.0 + ti.pow(ti.min(cross2, c2) / big, core_exponent), 1.0 / core_exponent)
    elif ti.static(core_model == 2):  # Rankine
        den = ti.max(cross2, core_radius * core_radius * r02)
    elif ti.static(core_model == 3):  # Rosenhead-Moore (with the regularised corner distances)
        den = cross2 + core_radius * core_radius * r02
    return den


@ti.func
def segment_velocity_rel(ra: vec3, rb: vec3, ia: ti.f64, ib: ti.f64, core_radius: ti.f64,
                         core_model: ti.template(), core_exponent: ti.f64) -> vec3:
    """Unit-circulation Biot-Savart velocity of segment a->b from ``r_a = p - x_a``, ``r_b``, and
    the inverse lengths ``ia = 1/|r_a|``, ``ib = 1/|r_b|`` (shared by the edges of a ring). [1/m]

    ``u = (1/4 pi) (r_a x r_b) r0·(r_a/|r_a| - r_b/|r_b|) / |r_a x r_b|²`` with r0 = x_b - x_a
    [KP eq. 2.72], the denominator regularised by the core model.
    """
    cr = ra.cross(rb)
    cross2 = cr.dot(cr)
    r0 = ra - rb
    r02 = r0.dot(r0)
    den = _core_denominator(cross2, r02, core_radius, core_model, core_exponent)
    # Singular law on the segment line (and a zero-length segment): the principal value is 0.
    # Branch-free: both sides are computed and selected, which keeps the inner loop straight.
    floor = 1e-24 * r02 * r02
    scale = INV_4PI * r0.dot(ra * ia - rb * ib) / ti.max(den, floor + 1e-300)
    return ti.select(den > floor, scale, 0.0) * cr


@ti.func
def vortex_segment_velocity(p: vec3, xa: vec3, xb: vec3, core_radius: ti.f64, core_model: ti.template(),
                            core_exponent: ti.f64) -> vec3:
    """Velocity at p of a straight vortex segment a->b of unit circulation (Biot-Savart). [1/m]

    Core models (:mod:`tbem.kernels.core`): 0 none, 1 Vatistas of order ``core_exponent``,
    2 Rankine, 3 Rosenhead-Moore.
    """
    ra = p - xa
    rb = p - xb
    return segment_velocity_rel(ra, rb, _inv_core(ra.dot(ra), core_radius, core_model),
                                _inv_core(rb.dot(rb), core_radius, core_model), core_radius, core_model, core_exponent)


@ti.func
def doublet_quad_velocity(p: vec3, x1: vec3, x2: vec3, x3: vec3, x4: vec3, core_radius: ti.f64,
                          core_model: ti.template(), core_exponent: ti.f64) -> vec3:
    """Velocity at p of a unit doublet quad = its vortex ring, clockwise seen from +n. [1/m]

    The ring runs over the true corners, so it is the exact gradient of
    :func:`doublet_quad_potential` when the core is off. The four corner distances are shared
    by the edges: 4 square roots and 8 divisions a pair.
    """
    r1 = p - x1
    r2 = p - x2
    r3 = p - x3
    r4 = p - x4
    i1 = _inv_core(r1.dot(r1), core_radius, core_model)
    i2 = _inv_core(r2.dot(r2), core_radius, core_model)
    i3 = _inv_core(r3.dot(r3), core_radius, core_model)
    i4 = _inv_core(r4.dot(r4), core_radius, core_model)
    u = segment_velocity_rel(r1, r2, i1, i2, core_radius, core_model, core_exponent)
    u += segment_velocity_rel(r2, r3, i2, i3, core_radius, core_model, core_exponent)
    u += segment_velocity_rel(r3, r4, i3, i4, core_radius, core_model, core_exponent)
    u += segment_velocity_rel(r4, r1, i4, i1, core_radius, core_model, core_exponent)
    return -u


@ti.func
def point_source_potential(p: vec3, c: vec3, area: ti.f64) -> ti.f64:
    """Far-field potential of a unit source panel of area A at c: ``-A / (4 pi r)``. [m]"""
    return -INV_4PI * area / (p - c).norm()


@ti.func
def point_source_velocity(p: vec3, c: vec3, area: ti.f64) -> vec3:
    """Far-field velocity of a unit source panel: ``A r / (4 pi r³)``. [-]"""
    r = p - c
    rn = r.norm()
    return (INV_4PI * area / (rn * rn * rn)) * r


@ti.func
def point_doublet_potential(p: vec3, c: vec3, n: vec3, area: ti.f64) -> ti.f64:
    """Far-field potential of a unit doublet panel: ``A n·r / (4 pi r³)``. [-]"""
    r = p - c
    rn = r.norm()
    return INV_4PI * area * n.dot(r) / (rn * rn * rn)


@ti.func
def point_doublet_velocity(p: vec3, c: vec3, n: vec3, area: ti.f64) -> vec3:
    """Far-field velocity of a unit doublet panel: ``(A/4 pi)[n/r³ - 3 (n·r) r / r⁵]``. [1/m]"""
    r = p - c
    r2 = r.dot(r)
    inv3 = 1.0 / (r2 * ti.sqrt(r2))
    return (INV_4PI * area * inv3) * (n - (3.0 * n.dot(r) / r2) * r)


# ---- multipole clusters (the treecode's far field, docs/method.md §5.7) ----------------------------
# Expansions about a cluster centre C of its moments (tbem.kernels.tree), r = p - C. They are the
# Taylor series of the point forms above to second order in the offsets of the panels from C,
# with each panel's own second area moment included, so a single flat panel's expansion is
# exact to second order too. D_n are the Cartesian derivatives of 1/r.


@ti.func
def dipole_cluster_potential(r: vec3, M: vec3, Q: ti.math.mat3, S0: ti.math.mat3, S1: ti.math.mat3,
                             S2: ti.math.mat3, u: vec3, w: vec3) -> ti.f64:
    """Potential of a dipole cluster: ``-(1/4 pi)[M_k D1_k - Q_kl D2_kl + S_klm D3_klm / 2]``. [m²/s]

    ``S_k`` is the matrix S_klm for fixed k; ``u_m = S_kkm``, ``w_k = S_kll``.
    """
    ir2 = 1.0 / r.dot(r)
    ir = ti.sqrt(ir2)
    ir3 = ir * ir2
    ir5 = ir3 * ir2
    ir7 = ir5 * ir2
    s = vec3(r.dot(S0 @ r), r.dot(S1 @ r), r.dot(S2 @ r))
    trq = Q[0, 0] + Q[1, 1] + Q[2, 2]
    d1 = -M.dot(r) * ir3
    d2 = 3.0 * r.dot(Q @ r) * ir5 - trq * ir3
    d3 = -15.0 * r.dot(s) * ir7 + 3.0 * (2.0 * u.dot(r) + w.dot(r)) * ir5
    return -INV_4PI * (d1 - d2 + 0.5 * d3)


@ti.func
def dipole_cluster_velocity(r: vec3, M: vec3, Q: ti.math.mat3, S0: ti.math.mat3, S1: ti.math.mat3,
                            S2: ti.math.mat3, u: vec3, w: vec3) -> vec3:
    """Velocity of a dipole cluster: ``-(1/4 pi)[M_k D2_jk - Q_kl D3_jkl + S_klm D4_jklm / 2]``. [m/s]"""
    ir2 = 1.0 / r.dot(r)
    ir = ti.sqrt(ir2)
    ir3 = ir * ir2
    ir5 = ir3 * ir2
    ir7 = ir5 * ir2
    ir9 = ir7 * ir2
    t0 = (3.0 * M.dot(r) * ir5) * r - ir3 * M
    qr = Q @ r
    qtr = Q.transpose() @ r
    trq = Q[0, 0] + Q[1, 1] + Q[2, 2]
    t1 = (-15.0 * r.dot(qr) * ir7 + 3.0 * trq * ir5) * r + (3.0 * ir5) * (qr + qtr)
    s = vec3(r.dot(S0 @ r), r.dot(S1 @ r), r.dot(S2 @ r))
    t2v = r[0] * (S0 @ r) + r[1] * (S1 @ r) + r[2] * (S2 @ r)  # S_kjm r_k r_m
    t2 = ((105.0 * r.dot(s) * ir9 - 15.0 * (2.0 * u.dot(r) + w.dot(r)) * ir7) * r
          - (15.0 * ir7) * (s + 2.0 * t2v) + (3.0 * ir5) * (w + 2.0 * u))
    return -INV_4PI * (t0 - t1 + 0.5 * t2)


@ti.func
def charge_cluster_potential(r: vec3, q: ti.f64, P: vec3, W: ti.math.mat3, trw: ti.f64) -> ti.f64:
    """Potential of a source cluster: ``-(1/4 pi)[q/r + P·r/r³ + (3 r·W·r/r⁵ - tr W/r³)/2]``. [m²/s]"""
    ir2 = 1.0 / r.dot(r)
    ir = ti.sqrt(ir2)
    ir3 = ir * ir2
    ir5 = ir3 * ir2
    return -INV_4PI * (q * ir + P.dot(r) * ir3 + 0.5 * (3.0 * r.dot(W @ r) * ir5 - trw * ir3))


@ti.func
def charge_cluster_velocity(r: vec3, q: ti.f64, P: vec3, W: ti.math.mat3, trw: ti.f64) -> vec3:
    """Velocity of a source cluster: ``-(1/4 pi)[q D1_j - P_l D2_jl + W_lm D3_jlm / 2]``. [m/s]"""
    ir2 = 1.0 / r.dot(r)
    ir = ti.sqrt(ir2)
    ir3 = ir * ir2
    ir5 = ir3 * ir2
    ir7 = ir5 * ir2
    wr = W @ r
    t0 = -q * ir3 * r
    t1 = (3.0 * P.dot(r) * ir5) * r - ir3 * P
    t2 = (-15.0 * r.dot(wr) * ir7 + 3.0 * trw * ir5) * r + (6.0 * ir5) * wr
    return -INV_4PI * (t0 - t1 + 0.5 * t2)
