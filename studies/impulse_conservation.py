"""How well does tbem's discrete vortex-ring sheet conserve its hydrodynamic impulse on its own?

docs/method.md §10.4. A free vortex system in unbounded fluid keeps its impulse
I = -rho sum mu a (Kelvin; for rings, rho Gamma times the vector area). The wake balance of
``tbem-wake balance`` relies on it for the older rows, and measured drifts of 17-34% of the
thrust over a period on rolled-up wakes. This script moves sheets under their own induced
velocity, with the solver's own pieces (ring panels with the vortex core, the wake evaluators,
Adams-Bashforth 2 as in :class:`tbem.wake.Wake`), and prints the change of I:

* ``ring``: a square sheet of n x n panels of uniform mu (a square vortex ring, side 1 m,
  Gamma 1 m²/s, core 0.05 m), for several n and time steps: does the change converge in Δt
  and in the panel size?
* ``wake``: the stored rolled-up wake of the passive s/c = 6 paper case
  (``tests/data/rolled_wake_ppc_s6.npz``, 12 760 panels, 80 steps a period, U = 1 m/s, f = 0.15 Hz)
  alone, for 16 steps, at Δt, Δt/2, Δt/4, with Runge-Kutta 2 instead of AB2, with the
  Rosenhead-Moore core, with the direct sums instead of the treecode, with every panel split
  2 x 2 (the same vorticity on four times the nodes), and with the rows older than one period
  held still, as the case's ``free_wake_length`` of one period of travel holds them in the solver
  (here every other variant lets all rows roll up: a test of the sheet's own conservation, not a
  re-run of the case; the body is absent in all of them).

Usage::

    python studies/impulse_conservation.py ring     # about a minute
    python studies/impulse_conservation.py wake     # about 15 minutes on one core
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "rolled_wake_ppc_s6.npz"


def square_sheet(n: int) -> np.ndarray:
    """Nodes (n + 1, n + 1, 3) of a flat square sheet of side 1 m in the y-z plane. [m]"""
    g = np.linspace(-0.5, 0.5, n + 1)
    nodes = np.zeros((n + 1, n + 1, 3))
    nodes[..., 1], nodes[..., 2] = g[:, None], g[None, :]
    return nodes


def sheet_impulse(nodes: np.ndarray, mu: np.ndarray, density: float = 1.0) -> np.ndarray:
    """I = -rho sum mu a of a structured sheet (rows + 1, cols + 1, 3), per panel row (rows, 3). [N s]"""
    from tbem.wake import sheet_corners

    c = sheet_corners(nodes)
    a = 0.5 * np.cross(c[:, 2] - c[:, 0], c[:, 3] - c[:, 1])
    rows, cols = nodes.shape[0] - 1, nodes.shape[1] - 1
    return (-density * mu[:, None] * a).reshape(rows, cols, 3).sum(axis=1)


def refined(nodes, mu, k: int):
    """The sheet with every panel split into k x k bilinear sub-panels of its strength: the same
    vortex rings (the inner edges cancel) on more nodes. Returns (nodes, mu)."""
    rows, cols = nodes.shape[0] - 1, nodes.shape[1] - 1
    s = np.arange(k) / k
    r = np.concatenate([i + s for i in range(rows)] + [[float(rows)]])
    c = np.concatenate([j + s for j in range(cols)] + [[float(cols)]])
    i0, j0 = np.minimum(r.astype(int), rows - 1), np.minimum(c.astype(int), cols - 1)
    fi, fj = (r - i0)[:, None, None], (c - j0)[None, :, None]
    a, b = nodes[i0][:, j0], nodes[i0][:, j0 + 1]
    d, e = nodes[i0 + 1][:, j0], nodes[i0 + 1][:, j0 + 1]
    fine = (1 - fi) * (1 - fj) * a + (1 - fi) * fj * b + fi * (1 - fj) * d + fi * fj * e
    return fine, np.repeat(np.repeat(mu.reshape(rows, cols), k, axis=0), k, axis=1).ravel()


def evolve(nodes, mu, evaluator, dt: float, steps: int, scheme: str = "ab2", every: int = 1, still_rows: int = 0):
    """Move the sheet's nodes with its own induced velocity; the node positions after every
    ``every`` steps (Euler first, then AB2; or Heun's RK2). The first ``still_rows`` node rows do
    not move (a frozen far wake: the solver convects them with U e_x alone, which leaves their
    impulse as it is)."""
    from tbem.kernels import PanelSet
    from tbem.wake import sheet_corners
    from tbem.wake_evaluation import Sheet

    grid = ((nodes.shape[0] - 1, nodes.shape[1] - 1),)

    def velocity(x):
        sheet = Sheet(PanelSet.from_corners(sheet_corners(x)), mu, grid)
        u = evaluator.velocity(x[still_rows:].reshape(-1, 3), [sheet]).reshape(x[still_rows:].shape)
        return np.concatenate([np.zeros_like(x[:still_rows]), u])

    x, previous, out = nodes.copy(), None, []
    for k in range(steps):
        u = velocity(x)
        if scheme == "rk2":
            x = x + 0.5 * dt * (u + velocity(x + dt * u))
        else:
            x = x + dt * (u if previous is None else 1.5 * u - 0.5 * previous)
            previous = u
        if (k + 1) % every == 0:
            out.append(x)
    return out


def ring_study() -> None:
    from tbem.kernels import VortexCore
    from tbem.wake_evaluation import evaluator_for

    evaluator = evaluator_for("off", "taichi", VortexCore(0.05, "rosenhead", 2.0))
    print("square vortex ring, side 1 m, Gamma 1 m^2/s, Rosenhead-Moore core 0.05 m: "
          "(I_x(t) - I_x(0)) / |I(0)| [%] at t = 0.125 / 0.25 / 0.375 / 0.5 s")
    for n, dt in ((10, 0.0025), (20, 0.0025), (40, 0.0025), (80, 0.0025), (20, 0.005), (20, 0.00125)):
        nodes, mu = square_sheet(n), np.ones(n * n)
        i0 = sheet_impulse(nodes, mu).sum(axis=0)
        steps = int(round(0.5 / dt))
        snaps = evolve(nodes, mu, evaluator, dt, steps, every=steps // 4)
        change = [100 * (sheet_impulse(x, mu).sum(axis=0)[0] - i0[0]) / np.linalg.norm(i0) for x in snaps]
        print(f"  n = {n:3d}, dt = {dt:.5f} s: " + " / ".join(f"{c:+.3f}" for c in change), flush=True)


def wake_study() -> None:
    from tbem.kernels import VortexCore
    from tbem.wake_evaluation import evaluator_for

    data = np.load(DATA)
    nodes, mu = data["wake_nodes"].astype(float), data["wake_mu"].astype(float).ravel()
    density, period = 1000.0, 1.0 / 0.15
    dt = period / 80
    groups = [(0, 80), (80, 160), (160, 240), (240, nodes.shape[0] - 1)]  # the rows shed in periods 1-4
    i0 = sheet_impulse(nodes, mu, density)
    print(f"stored wake alone: I_x = {i0[:, 0].sum():.0f} N s; change of I_x [N s] after 16 steps of {dt:.4f} s "
          "(all rows; the rows of periods 1 / 2 / 3 / 4)")
    for label, mode, model, substeps, scheme, k, still in (
            ("treecode, Vatistas, AB2, dt", "on", "vatistas", 1, "ab2", 1, 0),
            ("dt / 2", "on", "vatistas", 2, "ab2", 1, 0),
            ("dt / 4", "on", "vatistas", 4, "ab2", 1, 0),
            ("RK2", "on", "vatistas", 1, "rk2", 1, 0),
            ("Rosenhead-Moore", "on", "rosenhead", 1, "ab2", 1, 0),
            ("direct sums", "off", "vatistas", 1, "ab2", 1, 0),
            ("panels split 2 x 2", "on", "vatistas", 1, "ab2", 2, 0),
            ("rows older than a period still", "on", "vatistas", 1, "ab2", 1, 240)):
        t0 = time.perf_counter()
        evaluator = evaluator_for(mode, "taichi", VortexCore(0.05, model, 2.0))
        x0, m = refined(nodes, mu, k) if k > 1 else (nodes, mu)
        x = evolve(x0, m, evaluator, dt / substeps, 16 * substeps, scheme, every=16 * substeps, still_rows=still * k)[-1]
        per_row = sheet_impulse(x, m, density)[:, 0] - sheet_impulse(x0, m, density)[:, 0]
        change = per_row.reshape(-1, k).sum(axis=1)  # back to the stored rows
        parts = " / ".join(f"{change[a:b].sum():+.0f}" for a, b in groups)
        print(f"  {label:32s} {change.sum():+8.0f}   ({parts})   {time.perf_counter() - t0:.0f} s", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", choices=("ring", "wake"))
    args = parser.parse_args(argv)
    import tbem

    tbem.init()
    ring_study() if args.study == "ring" else wake_study()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
