"""Kernel throughput: Taichi vs the NumPy reference, measured in the same run.

For each kernel at M = N = 1000 and 4000 (receivers x panels) it prints the pair evaluations
per second of both backends and their ratio, then how far the Taichi kernel sits from the
machine's own divide / square-root / atan2 throughput (these kernels are bound by those
operations, not by FMAs). The bound is measured here, in this process, by Taichi kernels of
independent divisions, square roots and atan2 calls.

Usage::

    python benchmarks/bench_kernels.py [--sizes 1000 4000] [--threads N] [--repeat 3]
"""


import argparse  # no "from __future__ import annotations": taichi reads annotations
import os
import platform
import time

import numpy as np


def _panels(n, seed):
    from tbem.kernels import PanelSet

    rng = np.random.default_rng(seed)
    square = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]])
    corners = square[None] * rng.uniform(0.02, 0.1, (n, 1, 1)) + rng.normal(0, 0.001, (n, 4, 3))
    return PanelSet.from_corners(corners + rng.uniform(-1, 1, (n, 1, 3)))


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _machine_rates(threads):
    """Independent div, sqrt and atan2 per second on all threads (Taichi, float64)."""
    import taichi as ti

    n_items, n_iter, chains = 1 << 14, 256, 16  # 16 independent chains: throughput, not latency

    @ti.kernel
    def k_div(x: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            a = ti.Vector([1.0 + i * 1e-9 + k * 0.1 for k in ti.static(range(chains))])
            for _ in range(n_iter):
                for k in ti.static(range(chains)):
                    a[k] = 1.000001 / a[k] + 0.5
            x[i] = a.sum()

    @ti.kernel
    def k_sqrt(x: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            a = ti.Vector([1.0 + i * 1e-9 + k * 0.1 for k in ti.static(range(chains))])
            for _ in range(n_iter):
                for k in ti.static(range(chains)):
                    a[k] = ti.sqrt(a[k]) + 0.5
            x[i] = a.sum()

    @ti.kernel
    def k_atan2(x: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            a = ti.Vector([1.0 + i * 1e-9 + k * 0.1 for k in ti.static(range(chains))])
            for _ in range(n_iter):
                for k in ti.static(range(chains)):
                    a[k] = ti.atan2(a[k], 1.3) + 0.5
            x[i] = a.sum()

    x = np.zeros(n_items)
    rates = {}
    for name, kernel in (("div", k_div), ("sqrt", k_sqrt), ("atan2", k_atan2)):
        kernel(x)
        rates[name] = chains * n_items * n_iter / _best(lambda: kernel(x), 3)
    return rates


# Per-pair operation counts of the Taichi elements (see tbem/kernels/elements.py).
OPS = {
    "doublet_potential_matrix": {"atan2": 1, "sqrt": 4, "div": 0},
    "source_potential_matrix": {"atan2": 1, "sqrt": 8, "div": 8},  # + 4 log, not counted
    "doublet_velocity": {"atan2": 0, "sqrt": 4, "div": 8},
    "source_velocity": {"atan2": 1, "sqrt": 8, "div": 8},  # + 4 log, not counted
    "segment_velocity": {"atan2": 0, "sqrt": 2, "div": 3},
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000])
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    from tbem.kernels import get_backend, init

    init(threads=args.threads)
    tk, nk = get_backend("taichi"), get_backend("numpy")
    threads = args.threads or os.cpu_count()
    print(f"# tbem kernel benchmark: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"taichi threads = {threads}, float64")
    rates = _machine_rates(args.threads)
    print("# machine (taichi, all threads): " + ", ".join(f"{k} {v / 1e6:.0f} M/s" for k, v in rates.items()))
    print(f"{'kernel':<26}{'M=N':>6}{'taichi Mpair/s':>16}{'numpy Mpair/s':>15}{'ratio':>8}{'of op bound':>13}")
    for size in args.sizes:
        panels = _panels(size, 1)
        pts = np.random.default_rng(2).uniform(-1, 1, (size, 3))
        strengths = np.random.default_rng(3).normal(size=size)
        calls = {
            "doublet_potential_matrix": lambda k: k.doublet_potential_matrix(pts, panels),
            "source_potential_matrix": lambda k: k.source_potential_matrix(pts, panels),
            "doublet_velocity": lambda k: k.doublet_velocity(pts, panels, strengths),
            "source_velocity": lambda k: k.source_velocity(pts, panels, strengths),
            "segment_velocity": lambda k: k.segment_velocity(pts, panels.corners[:, 0], panels.corners[:, 2], strengths),
        }
        for name, call in calls.items():
            call(tk)  # compile
            t_ti = _best(lambda: call(tk), args.repeat)
            t_np = _best(lambda: call(nk), 1 if size > 2000 else 2)
            pairs = size * size
            ops = OPS[name]
            bound = 1.0 / sum(n / rates[op] for op, n in ops.items() if n)  # pairs/s if only those ops ran
            print(f"{name:<26}{size:>6}{pairs / t_ti / 1e6:>16.1f}{pairs / t_np / 1e6:>15.2f}"
                  f"{t_np / t_ti:>7.1f}x{(pairs / t_ti) / bound:>12.0%}")


if __name__ == "__main__":
    main()
