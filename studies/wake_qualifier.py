"""The paper's §3.3 claim, measured: is the wake a qualifier of the propulsor's performance?

Two parts (issue: diagnostics), each a set of run folders under ``--out``:

* ``paper``: the four wake cases of Figs 9-10 (``studies/cases/``, PPC K/rho 4 and 6 against APC
  A = 7 deg at s/c 4 and 6, St 0.3), then ``tbem-wake compare`` PPC against APC per aspect ratio;
* ``sweep``: a screening sweep of both laws (s/c 4, St 0.2 / 0.3; PPC K/rho 2-32, APC A 5-20 deg;
  a screening mesh, N_c 24, N_s 16, 40 steps a period, 3 periods), then ``tbem-wake correlate``.

Each case runs in its own spawned process with one Taichi thread (``--workers`` at a time) and
writes its run folder through :func:`tbem.run_case`; a folder that already holds a summary.json
and a wake.nc is skipped, so an interrupted study resumes. ``--numerics k=v`` overrides the
numerics of every case (e.g. ``chordwise=40`` for the paper part at a finer mesh).

Usage::

    python studies/wake_qualifier.py paper [--out runs/wake] [--numerics chordwise=40]
    python studies/wake_qualifier.py sweep [--out runs/wake]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import multiprocessing as mp
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PAPER = ["ppc_s4_st03_k4", "apc_s4_st03_a7", "ppc_s6_st03_k6", "apc_s6_st03_a7"]
# The screening sweep as measured for the README (tbem 0.2.2 / 0.2.4): the case files' core and uniform step
# then (since 0.2.14 the passive files take r_c = 0.1 c and the active ones dwell_refinement = 2: docs/method.md
# §12.4-§12.5).
SWEEP_NUMERICS = {"chordwise": 24, "spanwise": 16, "steps_per_period": 40, "periods": 3, "core_radius": 0.05,
                  "dwell_refinement": 1}
STROUHAL = [0.2, 0.3]
STIFFNESS = [2.0, 4.0, 8.0, 16.0, 32.0]  # K/rho [m^5/(s^2 rad)]
TARGET_ANGLE = [5.0, 7.0, 10.0, 15.0, 20.0]  # A [deg]


def _numerics(items) -> dict:
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = int(value) if value.lstrip("-").isdigit() else value
    return out


def paper_cases(numerics: dict) -> dict:
    """{name: Case} of the four Fig 9-10 cases."""
    import tbem

    cases = {}
    for name in PAPER:
        case = tbem.load_case(HERE / "cases" / f"{name}.toml")
        cases[name] = dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, **numerics))
    return cases


def sweep_cases(numerics: dict) -> dict:
    """{name: Case} of the screening sweep: 10 passive and 10 active cases."""
    import tbem

    base = {"ppc": tbem.load_case(HERE / "cases" / "ppc_s4_st03_k4.toml").to_dict(),
            "apc": tbem.load_case(HERE / "cases" / "apc_s4_st03_a7.toml").to_dict()}
    cases = {}
    for law, values, key in (("ppc", STIFFNESS, "stiffness_over_density"), ("apc", TARGET_ANGLE, "a_max_deg")):
        for st, v in itertools.product(STROUHAL, values):
            d = {k: dict(s) if isinstance(s, dict) else s for k, s in base[law].items()}
            d["heave"]["strouhal"] = st
            d["pitch"][key] = v
            d["numerics"].update({**SWEEP_NUMERICS, **numerics})
            cases[f"{law}_s4_st{st:g}_{'k' if law == 'ppc' else 'a'}{v:g}"] = tbem.Case.from_dict(d)
    return cases


def _run(name: str, case_dict: dict, out: str) -> tuple[str, float, str]:
    import tbem

    tbem.init(threads=1)
    t0 = time.perf_counter()
    try:
        tbem.run_case(tbem.Case.from_dict(case_dict), out)
        return name, time.perf_counter() - t0, "ok"
    except tbem.SimulationDiverged as exc:
        return name, time.perf_counter() - t0, f"diverged: {exc}"


def run_all(cases: dict, out: Path, workers: int) -> None:
    todo = {n: c for n, c in cases.items() if not ((out / n / "summary.json").is_file() and (out / n / "wake.nc").is_file())}
    print(f"{len(cases)} cases, {len(cases) - len(todo)} already done, {len(todo)} to run", flush=True)
    if not todo:
        return
    ctx = mp.get_context("spawn")  # never fork after ti.init
    with ctx.Pool(workers, maxtasksperchild=1) as pool:
        jobs = [pool.apply_async(_run, (n, c.to_dict(), str(out / n))) for n, c in todo.items()]
        for job in jobs:
            name, seconds, status = job.get()
            print(f"  {name}: {status} ({seconds:.0f} s)", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=["paper", "sweep"])
    parser.add_argument("--out", type=Path, default=Path("runs/wake"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--numerics", nargs="*", default=[], help="numerics keys for every case, e.g. chordwise=40")
    args = parser.parse_args(argv)
    numerics = _numerics(args.numerics)
    if args.part == "paper":
        out = args.out / "paper"
        run_all(paper_cases(numerics), out, args.workers)
        for s in ("s4", "s6"):
            ppc = next(out / n for n in PAPER if n.startswith(f"ppc_{s}"))
            apc = next(out / n for n in PAPER if n.startswith(f"apc_{s}"))
            print(f"\n== tbem-wake compare {ppc.name} {apc.name}", flush=True)
            subprocess.run([sys.executable, "-m", "diagnostics.cli", "compare", str(ppc), str(apc),
                            "--out", str(out / f"compare_{s}.png")], check=True)
            for run in (ppc, apc):
                print(f"\n== tbem-wake balance {run.name}", flush=True)
                subprocess.run([sys.executable, "-m", "diagnostics.cli", "balance", str(run)], check=True)
    else:
        out = args.out / "sweep"
        run_all(sweep_cases(numerics), out, args.workers)
        print("\n== tbem-wake correlate", flush=True)
        subprocess.run([sys.executable, "-m", "diagnostics.cli", "correlate", str(out), "--out",
                        str(args.out / "correlations")], check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
