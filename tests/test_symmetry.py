"""Mid-span symmetry: the half solve equals the full one, and anything not symmetric falls back
to the full solve (docs/method.md §5.6)."""

import dataclasses

import numpy as np
import pytest

from tbem.config import Case, NumericsConfig
from tbem.geometry.wing import rectangular_wing
from tbem.morino import BodySystem, MirrorBodySystem
from tbem.symmetry import MidSpanMirror
from tbem.unsteady import Simulation


@pytest.mark.parametrize("n_s", [6, 7])
def test_index_maps(n_s):
    m = MidSpanMirror.of_shape(4, n_s)
    assert np.array_equal(m.panel_image[m.panel_image], np.arange(4 * n_s))
    assert m.num_half == 4 * ((n_s + 1) // 2)
    full = m.expand(np.arange(m.num_half, dtype=float))
    assert np.array_equal(full, full[m.panel_image])
    u = np.random.default_rng(0).standard_normal((3, m.column_representatives.size, 3))
    v = m.mirror_columns(u)
    assert np.array_equal(v[:, m.column_image, :2], v[:, :, :2])
    assert np.array_equal(v[:, m.column_image, 2], -v[:, :, 2])
    if n_s % 2 == 0:  # the node column on the plane moves in it
        assert np.all(v[:, n_s // 2, 2] == 0.0)


def test_mirror_body_system_equals_the_full_one(kernels):
    wing = rectangular_wing(4.0, num_chordwise=6, num_spanwise=7)
    mirror = MidSpanMirror.of_nodes(wing.surface.nodes)
    assert mirror is not None
    full = BodySystem(wing.surface.panels, kernels["taichi"])
    half = MirrorBodySystem(wing.surface.panels, kernels["taichi"], mirror)
    rng = np.random.default_rng(1)
    sigma = mirror.expand(rng.standard_normal(mirror.num_half))
    W = rng.standard_normal((wing.surface.num_panels, wing.num_strips))
    W = 0.5 * (W + W[mirror.panel_image][:, mirror.strip_image])  # a symmetric Kutta-row influence
    rhs = -full.source_potential(sigma)
    mu, mu_k = full.solve_kutta(rhs, W, wing.te_upper, wing.te_lower)
    mu_h, mu_kh = half.solve_kutta(-half.source_potential(sigma), W[half.receivers], wing.te_upper, wing.te_lower)
    np.testing.assert_allclose(mu_h, mu, rtol=0, atol=1e-12 * np.max(np.abs(mu)))
    np.testing.assert_allclose(mu_kh, mu_k, rtol=0, atol=1e-12 * np.max(np.abs(mu_k)))


def _run(n_s, mode, wake="free", steps=40, pitch=None):
    from tbem.config import PitchConfig

    case = Case(pitch=PitchConfig(**(pitch or {})),
                numerics=NumericsConfig(chordwise=10, spanwise=n_s, steps_per_period=steps, periods=1, wake=wake,
                                        mid_span_symmetry=mode, fast_wake="off"))
    sim = Simulation(case)
    sim.run()
    return sim


@pytest.mark.parametrize("n_s", [16, 9])
def test_half_and_full_solves_agree_to_round_off(kernels, n_s):
    """The default kinematics with a free wake for a period: mu and the forces of the half solve
    equal the full solve's to 1e-10 of their largest values at every step (measured 1e-13)."""
    full, half = _run(n_s, "off"), _run(n_s, "auto")
    assert half.symmetric and not full.symmetric
    assert half.system.C.shape[0] == full.system.C.shape[0] * ((n_s + 1) // 2) // n_s
    np.testing.assert_allclose(half.last.mu, full.last.mu, rtol=0, atol=1e-10 * np.max(np.abs(full.last.mu)))
    for key in ("force", "moment", "mu_kutta"):
        a, b = half.history[key], full.history[key]
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.max(np.abs(b)))
    np.testing.assert_allclose(half.wake.active_nodes, full.wake.active_nodes, rtol=0, atol=1e-10)
    # the half solve is symmetric by construction: no side force, mirror-image wake
    assert np.all(half.history["force"][:, 2] == 0.0) or np.max(np.abs(half.history["force"][:, 2])) < 1e-12 * np.max(
        np.abs(half.history["force"]))
    nodes = half.wake.active_nodes
    assert np.array_equal(nodes[:, ::-1] * np.array([1.0, 1.0, -1.0]), nodes)


def test_half_and_full_solves_agree_through_the_active_laws_switches(kernels):
    """The active law's four switches a period (impulses, and jumps of mu_K shed as steps,
    docs/method.md §8.2) with a free wake: the half solve equals the full one to 1e-10."""
    pitch = {"law": "active", "a_max_deg": 7.0}
    full, half = _run(9, "off", pitch=pitch), _run(9, "auto", pitch=pitch)
    assert half.symmetric and half.history["rate_jumps"].sum() == 4 == len(half.wake.steps)
    for key in ("force", "moment", "mu_kutta", "impulse_force"):
        a, b = half.history[key], full.history[key]
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.max(np.abs(b)))
    np.testing.assert_allclose(half.wake.active_mu, full.wake.active_mu, rtol=0, atol=1e-10 * np.max(np.abs(full.wake.active_mu)))
    # The wake nodes: to within the full solve's own mirror asymmetry, round-off that the roll-up
    # amplifies where the sheet is wound up (measured 1.5e-9 in rows 6-8, 1e-12 elsewhere; the
    # half solve is symmetric exactly), or 1e-10.
    nodes = full.wake.active_nodes
    asymmetry = np.max(np.abs(nodes[:, ::-1] * np.array([1.0, 1.0, -1.0]) - nodes))
    assert np.max(np.abs(half.wake.active_nodes - nodes)) <= max(1e-10, 2.0 * asymmetry)
    assert asymmetry < 1e-8


def test_asymmetric_input_falls_back_to_the_full_solve(kernels):
    case = Case(numerics=NumericsConfig(chordwise=6, spanwise=6, steps_per_period=16, periods=1))
    wing = rectangular_wing(4.0, num_chordwise=6, num_spanwise=6)
    shifted = dataclasses.replace(wing, surface=type(wing.surface)(wing.surface.nodes + np.array([0.0, 0.0, 0.1])))
    assert not Simulation(case, body=shifted).symmetric
    assert Simulation(case, body=wing).symmetric
    off = dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, mid_span_symmetry="off"))
    assert not Simulation(off).symmetric


def test_unknown_symmetry_mode_is_a_named_error():
    from tbem.validation import InputError

    with pytest.raises(InputError, match="mid_span_symmetry"):
        NumericsConfig(mid_span_symmetry="half")
    with pytest.raises(InputError, match="fast_wake"):
        NumericsConfig(fast_wake="yes")
