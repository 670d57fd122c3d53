"""Independent reference solutions used by the tests (written here, sharing no code with tbem).

* :func:`vlm_lift_slope`: a planar vortex-lattice (horseshoe) solution for a thin flat
  rectangular wing, the lifting-surface lift slope [Katz & Plotkin 2001 §12.3].
* :func:`hess_smith_lift_slope`: a 2-D Hess-Smith panel method (constant sources per panel plus
  one uniform vortex sheet, Kutta condition by equal TE tangential speeds) for a NACA 4-digit
  section [Hess & Smith 1967; Katz & Plotkin §11.3 program].
* :func:`theodorsen`-style closed forms live with the unsteady tests.
"""

from __future__ import annotations

import numpy as np


def _horseshoe_velocity(points, xa, xb, trailing_length):
    """Velocity at points (M, 3) of unit horseshoes (far -> xa -> xb -> far), far = +x trailing_length."""

    def segment(a, b):
        r1 = points[:, None, :] - a[None]
        r2 = points[:, None, :] - b[None]
        cr = np.cross(r1, r2)
        c2 = np.sum(cr * cr, axis=-1)
        l1 = np.linalg.norm(r1, axis=-1)
        l2 = np.linalg.norm(r2, axis=-1)
        k = np.einsum("nk,mnk->mn", b - a, r1 / l1[..., None] - r2 / l2[..., None]) / (4 * np.pi * c2)
        return k[..., None] * cr

    far = np.array([trailing_length, 0.0, 0.0])
    return segment(xa + far, xa) + segment(xa, xb) + segment(xb, xb + far)


def vlm_lift_slope(aspect_ratio: float, num_chordwise: int = 16, num_spanwise: int = 60) -> float:
    """Lift slope dC_L/dalpha [1/rad] of a flat rectangular wing by the vortex-lattice method.

    Uniform chordwise panels with the bound vortex at each panel's quarter chord and the
    control point at its three-quarter chord; cosine spanwise spacing; trailing legs to
    infinity along x in the wing plane (linear theory). Lift by Kutta-Joukowski on the bound
    segments.
    """
    c, s = 1.0, float(aspect_ratio)
    xe = np.linspace(0.0, c, num_chordwise + 1)
    ze = -0.5 * s * np.cos(np.pi * np.arange(num_spanwise + 1) / num_spanwise)
    dx = np.diff(xe)
    xb = xe[:-1] + 0.25 * dx
    xc = xe[:-1] + 0.75 * dx
    # Control points at the cosine midpoints phi_j+1/2 (not the z midpoints): with full-cosine
    # spacing this removes the O(1/N_s) tip error of midpoint control points.
    zc = -0.5 * s * np.cos(np.pi * (np.arange(num_spanwise) + 0.5) / num_spanwise)
    XA = np.array([[x, 0.0, ze[j]] for x in xb for j in range(num_spanwise)])
    XB = np.array([[x, 0.0, ze[j + 1]] for x in xb for j in range(num_spanwise)])
    P = np.array([[x, 0.0, z] for x in xc for z in zc])
    # Normal velocity (y) at control points per unit circulation; onset U = 1 at alpha: v_y = -alpha.
    A = _horseshoe_velocity(P, XA, XB, 1e4 * s)[..., 1]
    gamma = np.linalg.solve(A, -np.ones(P.shape[0]))  # per unit alpha (boundary condition v = -U alpha)
    dz = (XB - XA)[:, 2]
    # KJ: F = rho U x Gamma with Gamma along the bound segment a->b (+z): F_y = -rho U Gamma dz.
    lift = -np.sum(gamma * dz)
    return float(2.0 * lift / (s * c))


def hess_smith_lift_slope(thickness: float, num_panels: int = 400, alpha_deg: float = 2.0) -> float:
    """2-D lift slope dC_l/dalpha [1/rad] of a symmetric NACA 00xx section by Hess-Smith panels.

    Formulation of Moran (1984), *An Introduction to Theoretical and Computational
    Aerodynamics*, §4.10: panels ordered clockwise from the lower TE; constant source q_j per
    panel plus one vortex density gamma on all panels; Kutta condition V_t,1 = -V_t,N; C_l from
    the circulation gamma * perimeter.
    """
    n = num_panels // 2
    x = 0.5 * (1 - np.cos(np.linspace(0.0, np.pi, n + 1)))
    yt = 5 * thickness * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4)
    xs = np.concatenate([x[::-1], x[1:]])
    ys = np.concatenate([-yt[::-1], yt[1:]])
    alpha = np.radians(alpha_deg)
    xm, ym = 0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1])
    th = np.arctan2(np.diff(ys), np.diff(xs))
    length = np.hypot(np.diff(xs), np.diff(ys))
    ax, ay = xs[None, :-1] - xm[:, None], ys[None, :-1] - ym[:, None]
    bx, by = xs[None, 1:] - xm[:, None], ys[None, 1:] - ym[:, None]
    beta = np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
    np.fill_diagonal(beta, np.pi)
    lg = np.log(np.hypot(bx, by) / np.hypot(ax, ay))
    np.fill_diagonal(lg, 0.0)
    d = th[:, None] - th[None, :]
    src_n = (np.sin(d) * lg + np.cos(d) * beta) / (2 * np.pi)
    src_t = (np.sin(d) * beta - np.cos(d) * lg) / (2 * np.pi)
    vor_n = -src_t  # a uniform vortex panel is the source panel rotated by 90 degrees
    vor_t = src_n
    npan = th.size
    A = np.zeros((npan + 1, npan + 1))
    rhs = np.zeros(npan + 1)
    A[:npan, :npan] = src_n
    A[:npan, npan] = vor_n.sum(axis=1)
    rhs[:npan] = np.sin(th - alpha)
    A[npan, :npan] = src_t[0] + src_t[-1]
    A[npan, npan] = vor_t[0].sum() + vor_t[-1].sum()
    rhs[npan] = -np.cos(th[0] - alpha) - np.cos(th[-1] - alpha)
    gamma = np.linalg.solve(A, rhs)[-1]
    return float(2.0 * gamma * np.sum(length) / alpha)
