"""Time-step ladders of the default case and the paper's four wake cases (docs/method.md §12.2).

Each case runs at 40, 80, 160 and 320 steps a period (its mesh as given), one run per process
(spawned, so each has its own Taichi runtime). Every finished run is written at once, atomically,
to ``OUT/<case>_<steps>.json`` (its summary, the case and the tbem version), and a re-run skips
the runs already there, so an interrupted study resumes where it stopped. At the end it prints,
per case and figure, the values, the successive changes, their ratios, the observed order and the
Richardson value of the last three rungs.

Usage::

    python studies/time_ladders.py [--out runs/time_ladders] [--steps 40 80 160 320] [--cases default ppc_s4_st03_k4 ...]
"""

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CASES = ["default", "ppc_s4_st03_k4", "ppc_s6_st03_k6", "apc_s4_st03_a7", "apc_s6_st03_a7"]
FIGURES = ("C_T", "eta", "eta_heave", "eta_hydro", "C_P")


def _case(name: str, steps: int):
    from tbem.config import Case, load_case

    case = Case() if name == "default" else load_case(HERE / "cases" / f"{name}.toml")
    if name == "default":  # the default kinematics at the resolution its mesh ladder starts from
        case = dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, chordwise=24))
    return dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, steps_per_period=steps))


def _run(name: str, steps: int, path: str) -> None:
    from tbem.io.atomic import write_json
    from tbem.kernels import init

    init()
    from tbem.results import summary
    from tbem.unsteady import Simulation

    sim = Simulation(_case(name, steps))
    t0 = time.perf_counter()
    sim.run()
    record = summary(sim)
    record["wall_s"] = time.perf_counter() - t0
    write_json(path, record)


def _analyse(values):
    """Changes, their ratios, the order and the Richardson value of the last three rungs."""
    d = [b - a for a, b in zip(values, values[1:])]
    ratios = [d[k + 1] / d[k] if d[k] else math.nan for k in range(len(d) - 1)]
    order = limit = None
    if len(values) >= 3 and d[-2] and d[-1] / d[-2] > 0 and abs(d[-1] / d[-2]) < 1:
        order = math.log(abs(d[-2] / d[-1]), 2)
        limit = values[-1] + d[-1] / (2**order - 1)
    return d, ratios, order, limit


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/time_ladders"))
    parser.add_argument("--steps", type=int, nargs="+", default=[40, 80, 160, 320])
    parser.add_argument("--cases", nargs="+", default=CASES, choices=CASES)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    ctx = mp.get_context("spawn")
    for name in args.cases:
        for steps in args.steps:
            path = args.out / f"{name}_{steps}.json"
            if path.exists():
                continue
            print(f"running {name} at {steps} steps a period", flush=True)
            p = ctx.Process(target=_run, args=(name, steps, str(path)))
            p.start()
            p.join()
            if p.exitcode != 0:
                print(f"  {name} at {steps} failed (exit {p.exitcode})", flush=True)
    for name in args.cases:
        rows = [json.loads((args.out / f"{name}_{s}.json").read_text()) for s in args.steps
                if (args.out / f"{name}_{s}.json").exists()]
        if not rows:
            continue
        print(f"{name} (N_c {rows[0]['case']['numerics']['chordwise']}, N_s {rows[0]['case']['numerics']['spanwise']}): "
              f"steps {[r['steps'] // r['periods_run'] for r in rows]}, wall s {[round(r['wall_s']) for r in rows]}")
        for f in FIGURES:
            vals = [r[f] for r in rows if r.get(f) is not None]
            if len(vals) != len(rows):
                continue
            d, ratios, order, limit = _analyse(vals)
            extra = "" if order is None else (f", order {order:.2f}, Richardson {limit:.5f}, first rung "
                                              f"{100 * (vals[0] / limit - 1):+.2f}%")
            print(f"  {f}: {' / '.join(f'{v:.5f}' for v in vals)}; ratios {[round(x, 2) for x in ratios]}{extra}")
        pitch = [r["C_P_hydro"] - r["C_P_heave"] for r in rows]  # the pitch actuator's share of C_P
        d, ratios, order, limit = _analyse(pitch)
        print(f"  C_P pitch part: {' / '.join(f'{v:.5f}' for v in pitch)}; ratios {[round(x, 2) for x in ratios]}")


if __name__ == "__main__":
    sys.exit(main())
