"""Flapping-wing reference case of ../shared/bench/ with tbem, optionally beside PteraSoftware.

Case: s/c = 4, c = 1 m, NACA0012, U = 1 m/s, h0 = c, pitch 30 deg at +90 deg about 0.25c,
St = 0.3, 40 steps a period, 3 periods, whole wake kept, free wake. tbem meshes 8 x 16 and
16 x 32 (panels per side x spanwise: a thick body of twice the peer's thin-surface panels).

It prints, per mesh: seconds per step over the last period, total seconds, peak memory, C_T,
and where a step's time goes (wake influence on the body, solve, loads, roll-up). With
``--peer PYTHON`` (an environment with pterasoftware==5.1.0) it runs the peer script in the
same invocation, alternating tbem / peer / tbem / peer, and prints the step-time ratio.

Usage::

    python benchmarks/bench_flapping.py [--meshes 8x16 16x32] [--peer ../ptera-venv/bin/python]
"""

import argparse
import json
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
            "s_per_step_by_period": [round(g, 4) for g in growth]}


def run_peer(python, nc, ns):
    out = subprocess.run([python, str(PEER_SCRIPT), "--nc", str(nc), "--ns", str(ns), "--wake", "free"],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", nargs="+", default=["8x16", "16x32"])
    parser.add_argument("--peer", default=None, help="python of an environment with pterasoftware")
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    from tbem.kernels import init

    init(threads=args.threads)
    run_tbem(4, 4, 8, 1)  # compile the kernels outside the timings
    for mesh in args.meshes:
        nc, ns = (int(x) for x in mesh.split("x"))
        a = run_tbem(nc, ns)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"tbem {a['mesh']}: {a['body_panels']} body panels, {a['wake_panels']} wake panels, "
              f"{a['s_per_step_last_period']:.3f} s/step (last period), {a['total_s']:.1f} s total "
              f"(setup {a['setup_s']:.2f} s), peak RSS {peak:.0f} MiB, C_T = {a['C_T']:.4f}, eta = {a['eta']:.4f}")
        print(f"    phases [s]: {a['phase_s']}; s/step by period: {a['s_per_step_by_period']}", flush=True)
        if args.peer:
            b = run_peer(args.peer, nc, ns)
            a2 = run_tbem(nc, ns)
            b2 = run_peer(args.peer, nc, ns)
            key = "step_last_cycle_mean_s"  # the peer's mean step time over the last cycle
            print(f"peer {mesh}: {b['body_panels']} body panels, {b['wake_panels_final']} wake panels, "
                  f"{b[key]:.3f} s/step (last cycle), run {b['run_s']:.1f} s, C_T = {b['CT_swept_area']:.4f}")
            print(f"A B A B s/step: tbem {a['s_per_step_last_period']:.3f}, peer {b[key]:.3f}, "
                  f"tbem {a2['s_per_step_last_period']:.3f}, peer {b2[key]:.3f}")
            tb = 0.5 * (a["s_per_step_last_period"] + a2["s_per_step_last_period"])
            tp = 0.5 * (b[key] + b2[key])
            print(f"ratio tbem / peer s/step (means of the A B A B runs): {tb / tp:.2f}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
