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
    pinned = json.loads((DATA / f"{name}.json").read_text())
    problems = _compare(run(name), pinned)
    assert not problems, f"{name} moved ({len(problems)} values); re-pin on purpose if intended:\n" + "\n".join(problems[:20])


def test_the_comparison_catches_a_small_drift():
    """A 4% (or 1e-8) drift in one pinned number must fail."""
    pinned = {"C_T": 0.25, "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic"}
    assert _compare({"C_T": 0.26, "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic"}, pinned)
    assert _compare({"C_T": 0.25, "pitch": {"theta": [1.0, 2.0 + 2e-8]}, "law": "harmonic"}, pinned)
    assert _compare({"C_T": 0.25, "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic", "new": 1}, pinned)
    assert not _compare({"C_T": 0.25 * (1 + 1e-12), "pitch": {"theta": [1.0, 2.0]}, "law": "harmonic"}, pinned)
