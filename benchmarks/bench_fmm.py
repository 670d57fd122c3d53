"""fmm3dpy (the Flatiron Laplace FMM) against tbem's treecode on a solver's rolled-up wake.

The fast-wake issue names two routes to a fast far field: a library FMM, or a hierarchical scheme
over the wake's structured grid. tbem ships the second (docs/method.md §5.7). This script measures
the first on the same data, so the choice rests on numbers: the last wake of the passive s/c 6 paper
case (tests/data/rolled_wake_ppc_s6.npz, 12 760 rolled-up panels, 13 120 nodes; the body's 3 840
collocation points), the two evaluations a step needs:

* the roll-up velocity of the doublet sheet at its nodes (vortex rings, Vatistas core 0.05 c);
* the sheet's potential at the body's collocation points.

The reference is the exact sum over every pair (``DirectEvaluator(far_field=False)``). The FMM
route is the one the issue sketches: each constant-strength panel as q x q point dipoles (mu n dA
at its Gauss points; the panel's exact vector area for q >= 2), summed by ``fmm3dpy.lfmm3d``, and
for the near pairs (within R panel diameters, or within 6 core radii, where the core and the
panel's shape matter) the FMM's share replaced by the exact cored panel. Each row prints the
seconds of the FMM call, the near pairs and what they cost at the exact sum's own pair rate (the
cheapest a near field can be: the same kernel on fewer pairs), and the max-norm error relative to
the largest value. The near field is evaluated here block by block for the error only; its time
is not the estimate's.

Needs ``pip install fmm3dpy`` (``pip install -e ".[fmm]"``); not a dependency of tbem.

Usage::

    python benchmarks/bench_fmm.py [--eps 1e-6] [--threads 2]
"""

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "rolled_wake_ppc_s6.npz"
CORE_RADIUS = 0.05  # m: the paper cases' Vatistas core (c = 1 m)
CORE_REACH = 6  # core radii within which a pair is near: there the Vatistas core still changes a pair by 4e-4


def gauss_dipoles(corners, mu, q):
    """Point dipoles mu (x_u x x_v) w at the q x q Gauss points of each bilinear panel: (N, q², 3) x2."""
    x, w = np.polynomial.legendre.leggauss(q)
    u, w = (x + 1) / 2, w / 2
    c0, c1, c2, c3 = (corners[:, i] for i in range(4))
    points, moments = [], []
    for a, wa in zip(u, w):
        for b, wb in zip(u, w):
            points.append((1 - a) * (1 - b) * c0 + a * (1 - b) * c1 + a * b * c2 + (1 - a) * b * c3)
            xu = (1 - b) * (c1 - c0) + b * (c2 - c3)
            xv = (1 - a) * (c3 - c0) + a * (c2 - c1)
            moments.append(np.cross(xu, xv) * (wa * wb * mu)[:, None])
    return np.stack(points, 1), np.stack(moments, 1)


def point_dipoles(targets, points, moments, gradient):
    """The dipoles' potential m.r / (4 pi r³), or its gradient, summed at the targets (NumPy)."""
    r = targets[:, None, :] - points[None]
    r2 = np.einsum("ijk,ijk->ij", r, r)
    r3 = r2**1.5
    mr = np.einsum("ijk,jk->ij", r, moments)
    if not gradient:
        return (mr / r3).sum(1) / (4 * np.pi)
    return (moments[None] / r3[..., None] - 3 * (mr / (r3 * r2))[..., None] * r).sum(1) / (4 * np.pi)


def near_lists(targets, centroids, diameters, radius, core_radius, block=64):
    """Blocks of targets and, for each, the panels within radius * diameter or 4 core radii of one of them."""
    classes = np.floor(np.log2(diameters)).astype(int)
    trees = []
    for k in np.unique(classes):
        members = np.flatnonzero(classes == k)
        trees.append((cKDTree(centroids[members]), members, max(radius * 2.0 ** (k + 1), CORE_REACH * core_radius)))
    order = np.lexsort((targets[:, 2], targets[:, 0]))
    for chunk in np.array_split(order, max(1, len(targets) // block)):
        tp = targets[chunk]
        centre = tp.mean(0)
        spread = np.max(np.linalg.norm(tp - centre, axis=1))
        cand = np.concatenate([m[np.array(t.query_ball_point(centre, spread + reach), dtype=int)]
                               for t, m, reach in trees])
        if cand.size:
            dist = np.min(np.linalg.norm(tp[:, None] - centroids[cand][None], axis=2), axis=0)
            cand = cand[(dist < radius * diameters[cand]) | (dist < CORE_REACH * core_radius)]
        yield chunk, cand


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eps", type=float, default=1e-6, help="fmm3dpy's requested precision")
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    try:
        import fmm3dpy
    except ImportError:
        raise SystemExit("bench_fmm.py needs fmm3dpy: pip install fmm3dpy (or pip install -e '.[fmm]')")
    from tbem.kernels import PanelSet, VortexCore, get_backend, init
    from tbem.wake import sheet_corners
    from tbem.wake_evaluation import DirectEvaluator, Sheet, TreeEvaluator

    init("cpu", threads=args.threads)
    core = VortexCore(CORE_RADIUS, "vatistas", 2.0)
    data = np.load(DATA)
    nodes, mu = data["wake_nodes"].astype(float), data["wake_mu"].astype(float)
    corners = sheet_corners(nodes)
    panels = PanelSet.from_corners(corners)
    sheet = Sheet(panels, mu.ravel(), (mu.shape,))
    mu = mu.ravel()
    collocation = PanelSet.from_corners(sheet_corners(data["body_nodes"].astype(float))).centroid
    diameters = np.maximum(np.linalg.norm(corners[:, 2] - corners[:, 0], axis=1),
                           np.linalg.norm(corners[:, 3] - corners[:, 1], axis=1))
    kernels = get_backend("taichi")
    exact = DirectEvaluator(core=core, far_field=False)
    tasks = {"velocity at the nodes": (nodes.reshape(-1, 3), True),
             "potential at the body": (collocation, False)}
    for tg, grad in tasks.values():  # compile outside the timings
        (exact.velocity if grad else exact.potential)(tg[:4], [sheet])
        (TreeEvaluator(core=core).velocity if grad else TreeEvaluator(core=core).potential)(tg[:4], [sheet])
    print(f"{panels.num_panels} wake panels; fmm3dpy {getattr(fmm3dpy, '__version__', '?')}, eps {args.eps:g}")
    for name, (targets, grad) in tasks.items():
        t0 = time.perf_counter()
        ref = exact.velocity(targets, [sheet]) if grad else exact.potential(targets, [sheet])
        t_exact = time.perf_counter() - t0
        rate = len(targets) * panels.num_panels / t_exact
        scale = np.max(np.abs(ref))
        print(f"\n{name}: {len(targets)} targets; exact direct sum {t_exact:.2f} s "
              f"({rate / 1e6:.0f} M pairs/s)")
        print(f"  {'scheme':<34} {'far s':>7} {'near M pairs':>12} {'near s (est.)':>13} {'total s':>8} {'error':>9}")
        for theta in (0.3, 0.06, 0.03):
            tree = TreeEvaluator(core=core, theta=theta)
            t0 = time.perf_counter()
            val = tree.velocity(targets, [sheet]) if grad else tree.potential(targets, [sheet])
            dt = time.perf_counter() - t0
            print(f"  {f'treecode theta {theta} (with its build)':<34} {dt:7.2f} {'':>12} {'':>13} {dt:8.2f} "
                  f"{np.max(np.abs(val - ref)) / scale:9.2e}")
        for q, radius in ((1, 8), (1, 16), (2, 3), (2, 6)):
            points, moments = gauss_dipoles(corners, mu, q)
            t0 = time.perf_counter()
            out = fmm3dpy.lfmm3d(eps=args.eps, sources=points.reshape(-1, 3).T.copy(),
                                 dipvec=moments.reshape(-1, 3).T.copy(), targets=targets.T.copy(),
                                 pgt=2 if grad else 1)
            t_fmm = time.perf_counter() - t0
            val = out.gradtarg.T.copy() if grad else out.pottarg.copy()
            pairs = 0
            for chunk, near in near_lists(targets, panels.centroid, diameters, radius, CORE_RADIUS):
                if not near.size:
                    continue
                pairs += near.size * len(chunk)
                val[chunk] -= point_dipoles(targets[chunk], points[near].reshape(-1, 3),
                                            moments[near].reshape(-1, 3), grad)
                sub = PanelSet.from_corners(corners[near])
                val[chunk] += (kernels.doublet_velocity(targets[chunk], sub, mu[near], core=core,
                                                        far_field_factor=None) if grad
                               else kernels.doublet_potential(targets[chunk], sub, mu[near], far_field_factor=None))
            t_near = pairs / rate
            label = f"fmm3dpy, {q}x{q} dipoles a panel, R {radius}"
            print(f"  {label:<34} {t_fmm:7.2f} {pairs / 1e6:12.1f} {t_near:13.2f} {t_fmm + t_near:8.2f} "
                  f"{np.max(np.abs(val - ref)) / scale:9.2e}", flush=True)


if __name__ == "__main__":
    main()
