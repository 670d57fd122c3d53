"""Wake evaluation cost against size: direct sum against the treecode, one invocation.

A wake-like rolled-up doublet sheet (rows x 30 strips, tests/test_treecode.py:rolled_sheet) of
10³ to 10⁵ panels; the receivers are its nodes (the roll-up velocity) and points 0.05 off it
(the potential). For each size it prints the seconds of the direct sum (Taichi, point forms beyond
25 panel diameters, as the solver runs it) and of the treecode (theta = 0.3), their ratio, the
treecode's max-norm error relative to the largest value (against the direct sum), and the peak
RSS; then the fitted exponents of time against N (direct ~ N², treecode ~ N log N).

Usage::

    python benchmarks/bench_wake.py [--sizes 1000 3000 10000 30000 100000] [--direct-max 30000]
"""

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", type=int, default=[1000, 3000, 10000, 30000, 100000])
    parser.add_argument("--direct-max", type=int, default=30000, help="largest size timed brute force")
    parser.add_argument("--theta", type=float, default=0.3)
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    from tbem.kernels import VortexCore, init

    init(args.arch, threads=args.threads)
    from test_treecode import rolled_sheet

    from tbem.wake_evaluation import DirectEvaluator, Sheet, TreeEvaluator

    core = VortexCore(0.05, "vatistas", 2.0)
    direct, tree = DirectEvaluator(core=core), TreeEvaluator(core=core, theta=args.theta)
    warm = rolled_sheet(20, 30)
    for ev in (direct, tree):  # compile outside the timings
        s = Sheet(warm[1], warm[2], ((20, 30),))
        ev.velocity(warm[0].reshape(-1, 3)[:5], [s])
        ev.potential(warm[0].reshape(-1, 3)[:5], [s])
    rows_out = []
    print(f"{'panels':>8} {'direct s':>9} {'tree s':>8} {'ratio':>6} {'err u':>9} {'err phi':>9} {'RSS MiB':>8}")
    for n in args.sizes:
        rows = max(2, n // 30)
        nodes, panels, mu = rolled_sheet(rows, 30, length=30.0 * rows / 400)
        sheet = Sheet(panels, mu, ((rows, 30),))
        pts = nodes.reshape(-1, 3)
        off = pts + np.array([0.0, 0.05, 0.0])
        t0 = time.perf_counter()
        ut, pt = tree.velocity(pts, [sheet]), tree.potential(off, [sheet])
        tt = time.perf_counter() - t0
        td = err_u = err_p = float("nan")
        if panels.num_panels <= args.direct_max:
            t0 = time.perf_counter()
            ud, pd = direct.velocity(pts, [sheet]), direct.potential(off, [sheet])
            td = time.perf_counter() - t0
            err_u = np.max(np.abs(ut - ud)) / np.max(np.abs(ud))
            err_p = np.max(np.abs(pt - pd)) / np.max(np.abs(pd))
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        rows_out.append((panels.num_panels, td, tt))
        print(f"{panels.num_panels:8d} {td:9.3f} {tt:8.3f} {td / tt:6.1f} {err_u:9.2e} {err_p:9.2e} {rss:8.0f}", flush=True)
    data = np.array(rows_out)
    for label, col in (("direct", 1), ("tree", 2)):
        ok = np.isfinite(data[:, col])
        if ok.sum() >= 2:
            slope = np.polyfit(np.log(data[ok, 0]), np.log(data[ok, col]), 1)[0]
            print(f"fitted exponent, time ~ N^p: {label} p = {slope:.2f} (N = {int(data[ok, 0].min())}-{int(data[ok, 0].max())})")


if __name__ == "__main__":
    sys.exit(main())
