"""Kelvin: a free vortex system keeps its impulse. tbem's discrete ring sheet does so only to its
spatial resolution (docs/method.md §10.4), which is why ``tbem-wake balance`` checks the loads
against the rows shed in the last period and reports the older rows' drift as a diagnosis.

The square vortex ring of ``studies/impulse_conservation.py`` (side 1 m, Gamma 1 m²/s,
Rosenhead-Moore core 0.05 m), moved under its own induction for t = 0.125 s. Measured: the change
of I_x relative to |I| is -0.421 / -0.313 / -0.113% at n = 10 / 20 / 40 panels a side (Δt 2.5 ms),
and -0.315 / -0.313 / -0.313% at Δt 5 / 2.5 / 1.25 ms (n = 20): converged in Δt, shrinking with
the panel size. The bounds below bracket those measurements by about ±1e-4 of |I| (2-9% of each
value): enough for another BLAS or compiler, while the panel-size trend they check is 3e-3.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "studies" / "impulse_conservation.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("impulse_conservation", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _change(study, n, dt, t_end=0.125):
    from tbem.kernels import VortexCore
    from tbem.wake_evaluation import evaluator_for

    evaluator = evaluator_for("off", "taichi", VortexCore(0.05, "rosenhead", 2.0))
    nodes, mu = study.square_sheet(n), np.ones(n * n)
    i0 = study.sheet_impulse(nodes, mu).sum(axis=0)
    steps = int(round(t_end / dt))
    x = study.evolve(nodes, mu, evaluator, dt, steps, every=steps)[-1]
    i1 = study.sheet_impulse(x, mu).sum(axis=0)
    return (i1 - i0) / np.linalg.norm(i0)


def test_the_sheet_impulse_is_the_ring_s_gamma_times_its_area(study):
    nodes, mu = study.square_sheet(8), np.full(64, 2.0)
    i = study.sheet_impulse(nodes, mu, density=1000.0).sum(axis=0)
    # a = A n in the wake's corner order: rows along y and strips along z give the normal +x, so
    # I = -rho mu A n = -2000 e_x (such a ring moves along -x, as the study's centroids do)
    np.testing.assert_allclose(i, [-2000.0, 0.0, 0.0], atol=1e-9)


def test_a_vortex_ring_keeps_its_impulse_to_its_spatial_resolution(study):
    coarse, medium, fine = (_change(study, n, 0.0025)[0] for n in (10, 20, 40))
    assert -0.0043 < coarse < -0.0041 and -0.0032 < medium < -0.0031 and -0.0012 < fine < -0.0011
    # In the time step it has converged: the semi-discrete sheet, not Adams-Bashforth, sets the change.
    larger, smaller = _change(study, 20, 0.005), _change(study, 20, 0.00125)
    assert abs(larger[0] - medium) < 3e-5 and abs(smaller[0] - medium) < 1e-5
    # The square's symmetry keeps the impulse along x.
    assert np.all(np.abs(larger[1:]) < 1e-12) and np.all(np.abs(smaller[1:]) < 1e-12)
