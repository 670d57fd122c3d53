"""Refinement ladders of the default case and the paper's four wake cases (docs/method.md §12).

One numerical knob at a time (``--knob steps``: steps a period; ``chordwise``; ``spanwise``) runs
over the given values, each run in its own spawned process (its own Taichi runtime). Every
finished run is written at once, atomically, to ``OUT/<case>_<knob><value>.json`` (its summary,
with the case and the tbem version), and a re-run skips the runs already there, so an interrupted
study resumes where it stopped. At the end it prints, per case and figure, the values, the ratios
of successive changes, and, where the last three rungs converge monotonically, the observed order,
the Richardson value and how far the first rung lies from it.

``--ensemble K`` also runs members k = 1 .. K-1 of every rung, the case at U (1 + k 1e-12)
(``tbem.convergence.ensemble_member``), as ``OUT/<case>_<knob><value>_m<k>.json``; member 0 is the
plain run. The report then analyses the members' means, with each rung's spread (one run's noise)
and, for the last three rungs, ``tbem.convergence.ensemble_richardson``: which changes stand above
the noise, and the error estimate (docs/method.md §12.7).

Usage::

    python studies/ladders.py --knob steps --values 40 80 160 320 [--cases default ppc_s4_st03_k4 ...]
    python studies/ladders.py --knob chordwise --values 24 48 96 --base steps_per_period=80 spanwise=30
    python studies/ladders.py --knob steps --values 80 160 320 --cases ppc_s4_st03_k4 --ensemble 3
    python studies/ladders.py --report ...    # the tables of what has run, nothing started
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
KNOBS = {"steps": "steps_per_period", "chordwise": "chordwise", "spanwise": "spanwise"}
FIGURES = ("C_T", "eta", "eta_heave", "eta_hydro", "C_P")


def _case(name: str, base: dict, knob: str, value: int, member: int = 0):
    import tbem
    from tbem.convergence import ensemble_member

    case = tbem.Case() if name == "default" else tbem.load_case(HERE / "cases" / f"{name}.toml")
    numerics = dataclasses.replace(case.numerics, **base, **{KNOBS[knob]: value})
    return ensemble_member(dataclasses.replace(case, numerics=numerics), member)


def _run(name: str, base: dict, knob: str, value: int, path: str, member: int = 0) -> None:
    import tbem

    tbem.init()
    sim = tbem.Simulation(_case(name, base, knob, value, member))
    t0 = time.perf_counter()
    sim.run()
    record = tbem.summary(sim)
    record["wall_s"] = time.perf_counter() - t0
    record["ensemble_member"] = member
    tbem.write_json(path, record)  # atomic: a killed run leaves no file, and is re-run


def analyse(values, ratio: float = 2.0):
    """Successive changes, their ratios, and (order, Richardson value) of the last three rungs
    when they converge monotonically (else None, None)."""
    d = [b - a for a, b in zip(values, values[1:])]
    ratios = [d[k + 1] / d[k] if d[k] else math.nan for k in range(len(d) - 1)]
    if len(values) >= 3 and d[-2] and 0 < d[-1] / d[-2] < 1:
        order = math.log(d[-2] / d[-1], ratio)
        return d, ratios, order, values[-1] + d[-1] / (ratio**order - 1)
    return d, ratios, None, None


def _parse_base(items):
    """KEY=VALUE items as numerics keys: integers, then floats (core_radius=0.025), else strings."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        for kind in (int, float):
            try:
                out[key] = kind(value)
                break
            except ValueError:
                continue
        else:
            out[key] = value
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--knob", choices=sorted(KNOBS), default="steps")
    parser.add_argument("--values", type=int, nargs="+", default=[40, 80, 160, 320])
    parser.add_argument("--cases", nargs="+", default=CASES, choices=CASES)
    parser.add_argument("--base", nargs="*", default=[], help="numerics keys for every run, e.g. spanwise=30")
    parser.add_argument("--out", type=Path, default=Path("runs/ladders"))
    parser.add_argument("--ensemble", type=int, default=1, metavar="K",
                        help="members a rung, member k at U (1 + k 1e-12); the report analyses their means")
    parser.add_argument("--report", action="store_true", help="only print the analysis of the runs already there")
    args = parser.parse_args(argv)
    from tbem.convergence import check_ensemble
    from tbem.validation import InputError

    try:
        check_ensemble(args.ensemble)
    except InputError as err:
        parser.error(str(err))  # exit 2, with the usage
    base = _parse_base(args.base)
    args.out.mkdir(parents=True, exist_ok=True)
    ctx = mp.get_context("spawn")

    def path(name, value, member=0):
        return args.out / f"{name}_{args.knob}{value}{f'_m{member}' if member else ''}.json"

    for name in [] if args.report else args.cases:
        for value in args.values:
            for member in range(args.ensemble):
                if path(name, value, member).exists():
                    continue
                who = f", member {member}" if member else ""
                print(f"running {name} at {args.knob} = {value}{who}", flush=True)
                p = ctx.Process(target=_run, args=(name, base, args.knob, value, str(path(name, value, member)), member))
                p.start()
                p.join()
                if p.exitcode != 0:
                    print(f"  {name} at {args.knob} = {value}{who} failed (exit {p.exitcode})", flush=True)
    for name in args.cases:
        rows = [json.loads(path(name, v).read_text()) for v in args.values if path(name, v).exists()]
        if not rows:
            continue
        nm = rows[0]["case"]["numerics"]
        fixed = {k: nm[k] for k in ("chordwise", "spanwise", "steps_per_period", "periods") if k != KNOBS[args.knob]}
        print(f"{name} ({fixed}): {args.knob} {[r['case']['numerics'][KNOBS[args.knob]] for r in rows]}, "
              f"wall s {[round(r['wall_s']) for r in rows]}")
        for f in FIGURES:
            vals = [r[f] for r in rows if r.get(f) is not None]
            if len(vals) != len(rows):
                continue
            _, ratios, order, limit = analyse(vals)
            extra = "" if order is None else (f"; order {order:.2f}, Richardson {limit:.5f}, first rung "
                                              f"{100 * (vals[0] / limit - 1):+.2f}%, last {100 * (vals[-1] / limit - 1):+.2f}%")
            print(f"  {f}: {' / '.join(f'{v:.5f}' for v in vals)}; change ratios {[round(x, 2) for x in ratios]}{extra}")
        if args.ensemble > 1:
            _report_ensemble(name, args, path)
        pitch = [r["C_P_hydro"] - r["C_P_heave"] for r in rows]  # the pitch actuator's share of C_P
        if any(abs(x) > 1e-12 for x in pitch):
            _, ratios, order, limit = analyse(pitch)
            print(f"  C_P of the pitch actuator: {' / '.join(f'{v:.5f}' for v in pitch)}; "
                  f"change ratios {[round(x, 2) for x in ratios]}")


def _report_ensemble(name, args, path):
    """The members' means and spreads at every rung whose members have all run, and the ensemble
    analysis of the last three such rungs."""
    from tbem.convergence import ensemble_richardson, mean_and_spread

    complete = [v for v in args.values if all(path(name, v, m).exists() for m in range(args.ensemble))]
    if not complete:
        print(f"  ensemble of {args.ensemble}: no rung has all its members yet")
        return
    members = {v: [json.loads(path(name, v, m).read_text()) for m in range(args.ensemble)] for v in complete}
    print(f"  ensemble of {args.ensemble} (U x (1 + k 1e-12)), complete at {args.knob} {complete}:")
    for f in FIGURES:
        levels = [[r[f] for r in members[v]] for v in complete]
        if any(x is None for level in levels for x in level):
            continue
        cells = [f"{mean:.5f} ± {spread:.1e}" for mean, spread in map(mean_and_spread, levels)]
        line = f"    {f} mean ± one run's spread: {' / '.join(cells)}"
        if len(levels) >= 3:
            e = ensemble_richardson(levels[-3:])
            d1, d2 = e.values[1] - e.values[0], e.values[2] - e.values[1]
            flags = ", ".join(f"{d:+.1e} ({'resolved' if ok else 'within the noise'})" for d, ok in zip((d1, d2), e.resolved))
            verdict = (f"order {e.order:.2f}, Richardson {e.extrapolated:.5f}" if e.order is not None else
                       f"no order, changes {flags}")
            line += f"; last three rungs: {verdict}, error {e.error:.1e} ({100 * e.relative_error:.3f}%)"
        print(line)


if __name__ == "__main__":
    sys.exit(main())
