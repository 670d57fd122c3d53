"""Flapping-wing reference case of ../shared/bench/ with tbem, optionally beside PteraSoftware.

Case: s/c = 4, c = 1 m, NACA0012, U = 1 m/s, h0 = c, pitch 30 deg at +90 deg about 0.25c,
St = 0.3, 40 steps a period, 3 periods, whole wake kept, free wake. tbem meshes 16 x 32 and
24 x 48 (panels per side x spanwise: a thick body of twice the peer's thin-surface panels), with
its defaults (half-span solve, treecode far field).

Every run is its own process. Per mesh it prints: seconds per step over the last period, the
run's seconds (setup + steps), the whole process's wall time (start-up, imports and Taichi's
kernel loading included; the peer's numba compilation is excluded by its script, and tbem's
kernels come from the offline cache after the first run), peak memory, C_T, and where a step's
time goes. With ``--peer PYTHON`` (an environment with pterasoftware==5.1.0, run with
NUMBA_NUM_THREADS=1, its fastest here) it alternates tbem / peer / tbem / peer and prints the
ratios of the means.

Usage::

    python benchmarks/bench_flapping.py [--meshes 16x32 24x48] [--peer ../ptera-venv/bin/python]
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

PEER_SCRIPT = Path(__file__).resolve().parents[1].parent / "shared" / "bench" / "peer_pterasoftware.py"


def run_tbem(nc, ns, steps_per_period=40, periods=3):
    from tbem.config import Case, HeaveConfig, NumericsConfig, PitchConfig, WingConfig
    from tbem.results import summary
    from tbem.unsteady import Simulation

    case = Case(wing=WingConfig(span=4.0, chord=1.0), heave=HeaveConfig(amplitude=1.0, strouhal=0.3),
                pitch=PitchConfig(amplitude_deg=30.0, phase_deg=90.0),
                numerics=NumericsConfig(chordwise=nc, spanwise=ns, steps_per_period=steps_per_period,
                                        periods=periods, wake="free"))
    t0 = time.perf_counter()
    sim = Simulation(case)
    sim.run()
    total = time.perf_counter() - t0
    s = summary(sim)
    steps = sim.step_seconds
    nsp = steps_per_period
    growth = [float(steps[p * nsp:(p + 1) * nsp].mean()) for p in range(periods)]
    return {"mesh": f"{nc}x{ns}", "body_panels": sim.panels_body.num_panels, "wake_panels": s["wake_panels"],
            "s_per_step_last_period": s["seconds_per_step_last_period"], "total_s": total,
            "setup_s": sim.setup_seconds, "C_T": s["C_T"], "eta": s["eta"],
            "phase_s": {k: round(v, 3) for k, v in sim.phase_seconds.items()},
            "s_per_step_by_period": [round(g, 4) for g in growth],
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _process(cmd, env=None):
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["process_s"] = time.perf_counter() - t0
    return result


def run_tbem_process(nc, ns, threads):
    cmd = [sys.executable, __file__, "--child", f"{nc}x{ns}"] + (["--threads", str(threads)] if threads else [])
    return _process(cmd)


def run_peer(python, nc, ns):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    return _process([python, str(PEER_SCRIPT), "--nc", str(nc), "--ns", str(ns), "--wake", "free"], env)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", nargs="+", default=["16x32", "24x48"])
    parser.add_argument("--peer", default=None, help="python of an environment with pterasoftware")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)  # one tbem run, JSON on stdout
    args = parser.parse_args(argv)
    if args.child:
        t0 = time.perf_counter()
        from tbem.kernels import init

        init(threads=args.threads)
        nc, ns = (int(x) for x in args.child.split("x"))
        from tbem.config import Case, NumericsConfig
        from tbem.unsteady import Simulation

        t1 = time.perf_counter()
        # Load every kernel the run uses (from the offline cache, or compile it) before the timing,
        # the treecode's and the direct sums' ("auto" takes the direct sums for the first, small
        # calls); the process time still counts it. Most of it is Taichi's front end, which turns
        # each kernel's Python into IR in every process, even when the compiled kernel comes from
        # the offline cache.
        for fast_wake in ("on", "off"):
            Simulation(Case(numerics=NumericsConfig(chordwise=4, spanwise=4, steps_per_period=8, periods=1,
                                                    fast_wake=fast_wake))).run()
        t2 = time.perf_counter()
        result = run_tbem(nc, ns)
        result["startup_s"] = {"imports_and_init": round(t1 - t0, 3), "kernel_loading": round(t2 - t1, 3)}
        print(json.dumps(result))
        return 0
    run_tbem_process(4, 4, args.threads)  # fill the offline kernel cache outside the timings
    for mesh in args.meshes:
        nc, ns = (int(x) for x in mesh.split("x"))
        runs = [run_tbem_process(nc, ns, args.threads)]
        peers = []
        if args.peer:
            peers.append(run_peer(args.peer, nc, ns))
            runs.append(run_tbem_process(nc, ns, args.threads))
            peers.append(run_peer(args.peer, nc, ns))
        for a in runs:
            print(f"tbem {a['mesh']}: {a['body_panels']} body panels, {a['wake_panels']} wake panels, "
                  f"{a['s_per_step_last_period']:.4f} s/step (last period), run {a['total_s']:.2f} s, process "
                  f"{a['process_s']:.2f} s, peak RSS {a['peak_rss_mib']:.0f} MiB, C_T = {a['C_T']:.4f}, eta = {a['eta']:.4f}")
        print(f"    phases [s]: {runs[-1]['phase_s']}; s/step by period: {runs[-1]['s_per_step_by_period']}")
        for a in runs:
            st = a["startup_s"]
            print(f"    start-up [s]: imports + ti.init {st['imports_and_init']:.2f}, kernel loading (front end + "
                  f"offline cache, two 4 x 4 warm-up runs) {st['kernel_loading']:.2f}; the rest of the process "
                  f"{a['process_s'] - a['total_s'] - st['imports_and_init'] - st['kernel_loading']:.2f}")
        if peers:
            key = "step_last_cycle_mean_s"  # the peer's mean step time over the last cycle
            for b in peers:
                print(f"peer {mesh}: {b['body_panels']} body panels, {b['wake_panels_final']} wake panels, "
                      f"{b[key]:.4f} s/step (last cycle), run {b['setup_s'] + b['run_s']:.1f} s, process "
                      f"{b['process_s']:.1f} s, C_T = {b['CT_swept_area']:.4f}")
            mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
            step = mean([b[key] for b in peers]) / mean([a["s_per_step_last_period"] for a in runs])
            whole = mean([b["setup_s"] + b["run_s"] for b in peers]) / mean([a["total_s"] for a in runs])
            proc = mean([b["process_s"] for b in peers]) / mean([a["process_s"] for a in runs])
            print(f"A B A B, peer / tbem: {step:.1f}x per step (last period), {whole:.1f}x per run, "
                  f"{proc:.1f}x per process", flush=True)


if __name__ == "__main__":
    sys.exit(main())
