"""The pinned regression tier: small, fast reference runs whose every scalar is pinned.

Each case is a function returning a JSON-ready dict of results. ``tests/test_regression.py``
compares every number at 1e-9 relative against ``tests/data/regression/<name>.json``; the runs
are bitwise deterministic (per-receiver kernels, fixed thread-independent order), so any drift
is a change of the method, and must be re-pinned on purpose:

    python tests/regression_cases.py            # rewrites tests/data/regression/*.json

with the reason in the commit message. Keys that are not results (timings, the version, file
paths) are left out.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "regression"
SKIP = ("seconds", "tbem_version", "source", "series")
SMALL = {"chordwise": 6, "spanwise": 6, "steps_per_period": 16, "periods": 2}


def _clean(value):
    """Drop non-result keys; NumPy scalars and arrays to plain JSON values."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items() if not any(k.startswith(s) for s in SKIP)}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _flapping(numerics, pitch=None, heave=None):
    from tbem.config import Case
    from tbem.results import summary
    from tbem.unsteady import Simulation

    data = {"numerics": {**SMALL, **numerics}}
    if pitch:
        data["pitch"] = pitch
    if heave:
        data["heave"] = heave
    sim = Simulation(Case.from_dict(data))
    sim.run()
    out = summary(sim)
    out["final_mu_kutta"] = sim.history["mu_kutta"][-1]
    out["final_force"] = sim.history["force"][-1]
    return out


def steady():
    from tbem.geometry.wing import rectangular_wing
    from tbem.steady import SteadySolver

    result = SteadySolver(rectangular_wing(4.0, 1.0, num_chordwise=8, num_spanwise=8)).solve(math.radians(5.0))
    return {**result.coefficients(), "mu_wake": result.mu_wake}


def harmonic_free_wake():
    return _flapping({"wake": "free"})


def passive_strong():
    return _flapping({"wake": "prescribed", "steps_per_period": 24}, {"law": "passive", "stiffness_over_density": 4.0})


def active_seed():
    return _flapping({"wake": "prescribed"}, {"law": "active", "a_max_deg": 7.0})


def active_dwell_refined():
    """The active law on a schedule refined 4x near its dwells, free wake (variable-step BDF2 and AB2)."""
    return _flapping({"wake": "free", "dwell_refinement": 4}, {"law": "active", "a_max_deg": 7.0})


def heave_series():
    """The heave of tests/data/bow_motion.csv (two incommensurate sinusoids), harmonic pitch."""
    period = 1.0 / 0.15  # the default case's period (St 0.3, h0 = c, U = 1)
    return _flapping({"wake": "prescribed"}, heave={"series": str(DATA.parent / "bow_motion.csv"), "period": period,
                                                    "amplitude": 1.0})


CASES = {f.__name__: f for f in (steady, harmonic_free_wake, passive_strong, active_seed, active_dwell_refined,
                                                heave_series)}


def run(name: str) -> dict:
    """Run one case and return its cleaned results."""
    return _clean(CASES[name]())


def write_bow_motion() -> None:
    """The heave series input (a file so that the CSV reader is part of the pinned path)."""
    period = 1.0 / 0.15
    t = np.linspace(0.0, 2.2 * period, 600)
    h = 0.7 * np.sin(2 * np.pi * t / period) + 0.3 * np.sin(2 * np.pi * 1.37 * t / period + 0.4)
    (DATA.parent / "bow_motion.csv").write_text("t,h\n" + "\n".join(f"{a:.17g},{b:.17g}" for a, b in zip(t, h)) + "\n")


if __name__ == "__main__":
    import tbem

    tbem.init()
    DATA.mkdir(parents=True, exist_ok=True)
    if not (DATA.parent / "bow_motion.csv").exists():
        write_bow_motion()
    for name in sys.argv[1:] or CASES:
        (DATA / f"{name}.json").write_text(json.dumps(run(name), indent=1, sort_keys=True) + "\n")
        print(f"pinned {name}")
