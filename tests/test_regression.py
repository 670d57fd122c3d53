"""Pinned regression tier: every scalar of five small reference runs at 1e-9 relative.

The physics tests bound the method's error; these pin its present answer, so that a change
anywhere (kernels, solver, loads, pitch laws, outputs) that moves a number shows, however small.
A deliberate change is re-pinned with ``python tests/regression_cases.py`` and explained in its
commit (see tests/regression_cases.py).
"""

import json
import math

import pytest

from regression_cases import CASES, DATA, run

RTOL = 1e-9
#: Results that vanish by the mid-span symmetry: their pinned digits are round-off, so they are
#: checked to be round-off (below 1e-10 of the force scale), not compared. The steady wing's side
#: force coefficient CY is one of them: its pinned 9.1e-18 read 9.5e-18 with numpy 2.4.6's wheels.
ZERO_BY_SYMMETRY = ("side_force_mean", ("final_force", 2), "CY")


def _split_symmetry_zeros(result: dict) -> tuple[dict, list[float]]:
    out = json.loads(json.dumps(result))
    zeros = []
    for key in ZERO_BY_SYMMETRY:
        if isinstance(key, tuple):
            if key[0] in out:
                zeros.append(out[key[0]][key[1]])
                out[key[0]][key[1]] = 0.0
        elif key in out:
            zeros.append(out.pop(key))
    return out, zeros


def _compare(actual, pinned, path="") -> list[str]:
    if isinstance(pinned, dict):
        out = []
        if set(actual) != set(pinned):
            out.append(f"{path}: keys differ: added {sorted(set(actual) - set(pinned))}, "
                       f"removed {sorted(set(pinned) - set(actual))}")
        for key in set(actual) & set(pinned):
            out += _compare(actual[key], pinned[key], f"{path}.{key}")
        return out
    if isinstance(pinned, list):
        if len(actual) != len(pinned):
            return [f"{path}: length {len(actual)} != pinned {len(pinned)}"]
        return [e for i, (a, p) in enumerate(zip(actual, pinned)) for e in _compare(a, p, f"{path}[{i}]")]
    if isinstance(pinned, float) or isinstance(actual, float):
        if pinned is None or actual is None:
            return [] if actual is pinned else [f"{path}: {actual!r} != pinned {pinned!r}"]
        if math.isnan(pinned) and math.isnan(actual):
            return []
        if abs(actual - pinned) > RTOL * max(abs(pinned), 1e-300):
            return [f"{path}: {actual!r} != pinned {pinned!r} (rel {abs(actual - pinned) / max(abs(pinned), 1e-300):.2e})"]
        return []
    return [] if actual == pinned else [f"{path}: {actual!r} != pinned {pinned!r}"]


@pytest.mark.parametrize("name", sorted(CASES))
def test_pinned_results(name):
    pinned, _ = _split_symmetry_zeros(json.loads((DATA / f"{name}.json").read_text()))
    result = run(name)
    actual, zeros = _split_symmetry_zeros(result)
    scale = max(abs(x) for x in result.get("final_force", [1.0]))
    assert all(abs(z) <= 1e-10 * scale for z in zeros), f"{name}: a result zero by symmetry is {zeros}"
    problems = _compare(actual, pinned)
    assert not problems, f"{name} moved ({len(problems)} values); re-pin on purpose if intended:\n" + "\n".join(problems[:20])


def test_the_comparison_catches_a_small_drift():
    """A 4% (or 1e-8) drift in one pinned number must fail."""
    pinned = {"C_T": 0.25, "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic"}
    assert _compare({"C_T": 0.26, "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic"}, pinned)
    assert _compare({"C_T": 0.25, "pitch": {"theta": [1.0, 2.0 + 2e-8]}, "law": "harmonic"}, pinned)
    assert _compare({"C_T": 0.25, "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic", "new": 1}, pinned)
    assert not _compare({"C_T": 0.25 * (1 + 1e-12), "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic"}, pinned)
