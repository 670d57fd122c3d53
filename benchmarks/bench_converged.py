"""The converged default case, as fast as tbem runs it, against the same case summed directly.

Case: the default kinematics (s/c = 4, h0 = c, St = 0.3, pitch 30 deg at +90 deg) at the mesh and
step that converge it (N_c = 48 per side, N_s = 30, 80 steps a period, 4 periods, free wake).
It prints the Taichi start-up and the kernel compilation separately (the offline cache makes the
second process's compilation cheap), then for each setting the wall time, the time per period,
the peak RSS, C_T and eta, and the memory against the wake's size: the resident set at the end of
each period against the wake panels then, with the growth per wake panel fitted over the periods
(the far field's memory is O(N): a constant number of bytes per panel); with ``--direct`` also the
same case with ``fast_wake = "off"`` and the ratio. Each setting runs in its own process (spawned),
so the peak memory is its own.

Usage::

    python benchmarks/bench_converged.py [--direct] [--chordwise 48 --spanwise 30 --steps 80 --periods 4]
"""

import argparse
import json
import multiprocessing as mp
import resource
import sys
import time


def _run(queue, nc, ns, nsp, periods, fast_wake, symmetry):
    t0 = time.perf_counter()
    from tbem.kernels import init

    init()
    t_init = time.perf_counter() - t0
    from tbem.config import Case, NumericsConfig
    from tbem.results import summary
    from tbem.unsteady import Simulation

    t0 = time.perf_counter()  # compile every kernel the run uses on a tiny case
    Simulation(Case(numerics=NumericsConfig(chordwise=6, spanwise=6, steps_per_period=8, periods=1,
                                            fast_wake=fast_wake, mid_span_symmetry=symmetry))).run()
    t_compile = time.perf_counter() - t0
    case = Case(numerics=NumericsConfig(chordwise=nc, spanwise=ns, steps_per_period=nsp, periods=periods,
                                        fast_wake=fast_wake, mid_span_symmetry=symmetry))
    sim = Simulation(case)
    memory = []  # (wake panels, resident MiB, peak MiB) at the end of each period
    t0 = time.perf_counter()
    for _ in range(periods):
        for _ in range(nsp):
            sim.step()
        memory.append((sim.wake.num_rows * sim.num_strips, _resident_mib(),
                       resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024))
    wall = time.perf_counter() - t0 + sim.setup_seconds
    s = summary(sim)
    queue.put({"fast_wake": fast_wake, "symmetry": symmetry, "init_s": t_init, "compile_s": t_compile,
               "wall_s": wall, "setup_s": sim.setup_seconds,
               "period_s": [float(sim.step_seconds[p * nsp:(p + 1) * nsp].sum()) for p in range(periods)],
               "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "C_T": s["C_T"],
               "eta": s["eta"], "wake_panels": s["wake_panels"], "phases_s": sim.phase_seconds, "memory": memory})


def _resident_mib() -> float:
    """The process's resident set now (VmRSS), MiB; NaN where /proc is not there."""
    try:
        with open("/proc/self/status") as f:
            return next(float(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS:"))
    except (OSError, StopIteration):
        return float("nan")


def run(nc, ns, nsp, periods, fast_wake="auto", symmetry="auto"):
    ctx = mp.get_context("spawn")  # a fresh process: its own Taichi runtime and peak memory
    queue = ctx.Queue()
    p = ctx.Process(target=_run, args=(queue, nc, ns, nsp, periods, fast_wake, symmetry))
    p.start()
    out = queue.get()
    p.join()
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chordwise", type=int, default=48)
    parser.add_argument("--spanwise", type=int, default=30)
    parser.add_argument("--steps", type=int, default=80)
    parser.add_argument("--periods", type=int, default=4)
    parser.add_argument("--direct", action="store_true", help="also run it with fast_wake = off (slow)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    settings = [("auto", "auto")] + ([("off", "auto")] if args.direct else [])
    results = []
    for fast_wake, symmetry in settings:
        r = run(args.chordwise, args.spanwise, args.steps, args.periods, fast_wake, symmetry)
        results.append(r)
        print(f"fast_wake = {fast_wake}, mid_span_symmetry = {symmetry}: N_c {args.chordwise}, N_s {args.spanwise}, "
              f"{args.steps} steps x {args.periods} periods, {r['wake_panels']} wake panels at the end")
        print(f"  taichi start-up {r['init_s']:.2f} s, kernel compilation {r['compile_s']:.2f} s (not in the wall time)")
        print(f"  wall {r['wall_s']:.1f} s (setup {r['setup_s']:.1f} s), per period "
              f"{', '.join(f'{x:.1f}' for x in r['period_s'])} s, peak RSS {r['peak_rss_mib']:.0f} MiB")
        print(f"  phases [s]: {', '.join(f'{k} {v:.1f}' for k, v in r['phases_s'].items())}")
        print(f"  C_T = {r['C_T']:.5f}, eta = {r['eta']:.5f}")
        rows = r["memory"]
        print("  memory against the wake: " + "; ".join(f"{n} panels {rss:.0f} MiB (peak {peak:.0f})"
                                                         for n, rss, peak in rows))
        if len(rows) >= 2:
            import numpy as np

            n, rss = np.array([x[0] for x in rows], float), np.array([x[1] for x in rows])
            slope, base = np.polyfit(n, rss, 1)
            print(f"  fit over the periods: {base:.0f} MiB + {slope * 1024:.2f} KiB a wake panel", flush=True)
    if len(results) == 2:
        a, b = results
        print(f"ratio direct / fast: {b['wall_s'] / a['wall_s']:.2f} (wall); C_T {a['C_T'] / b['C_T'] - 1:+.4%}, "
              f"eta {a['eta'] / b['eta'] - 1:+.4%}")
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    sys.exit(main())
