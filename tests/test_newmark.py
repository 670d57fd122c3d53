"""Newmark-beta on the damped oscillator against its exact solutions (docs/method.md §11.5)."""

import math

import numpy as np
import pytest

from tbem.newmark import Newmark


def run(osc, x0, v0, load, steps):
    s = osc.initial(x0, v0, load(0.0))
    xs = [s.x]
    for n in range(steps):
        s = osc.step(s, load((n + 1) * osc.dt))
        xs.append(s.x)
    return np.array(xs)


def test_critically_damped_free_decay_converges_second_order():
    """zeta = 1: x(t) = (x0 + (v0 + wn x0) t) e^(-wn t)."""
    inertia, k = 2.0, 50.0
    wn = math.sqrt(k / inertia)
    c = 2 * math.sqrt(inertia * k)
    t_end = 3.0
    errors = []
    for steps in (100, 200, 400):
        osc = Newmark(inertia, c, k, t_end / steps)
        x = run(osc, 0.3, -1.0, lambda t: 0.0, steps)
        t = np.linspace(0, t_end, steps + 1)
        exact = (0.3 + (-1.0 + wn * 0.3) * t) * np.exp(-wn * t)
        errors.append(np.max(np.abs(x - exact)))
    assert errors[-1] < 1e-4
    assert np.log2(errors[0] / errors[1]) > 1.9 and np.log2(errors[1] / errors[2]) > 1.9


def test_undamped_energy_is_conserved():
    osc = Newmark(1.0, 0.0, 4.0, 0.05)
    s = osc.initial(1.0, 0.0, 0.0)
    energies = []
    for _ in range(2000):
        s = osc.step(s, 0.0)
        energies.append(0.5 * s.v**2 + 0.5 * 4.0 * s.x**2)
    assert np.ptp(energies) < 1e-12  # average acceleration: no numerical damping


def test_harmonic_forcing_steady_amplitude():
    """Steady amplitude F0 / sqrt((K - I w²)² + (C w)²) and its phase, after the transient."""
    inertia, c, k, f0, w = 1.5, 0.8, 30.0, 2.0, 3.0
    dt = 2 * math.pi / w / 400
    steps = 400 * 40
    osc = Newmark(inertia, c, k, dt)
    x = run(osc, 0.0, 0.0, lambda t: f0 * math.sin(w * t), steps)
    t = np.arange(steps + 1) * dt
    tail = slice(steps - 400, steps + 1)
    amp = f0 / math.hypot(k - inertia * w**2, c * w)
    phase = math.atan2(c * w, k - inertia * w**2)
    exact = amp * np.sin(w * t[tail] - phase)
    assert np.max(np.abs(x[tail] - exact)) < 1e-3 * amp  # period error O((w dt)²) over 40 cycles


def test_bad_parameters():
    with pytest.raises(ValueError, match="I > 0"):
        Newmark(0.0, 1.0, 1.0, 0.1)
