"""Newmark-beta integration of one degree of freedom, I x'' + C x' + K x = R(t).

Average-acceleration constants beta = 1/4, gamma = 1/2 by default (unconditionally stable,
second order, no numerical damping) [Newmark 1959; constants as in Bathe, *Finite Element
Procedures*]:

    a0 = 1/(beta dt²), a1 = gamma/(beta dt), a2 = 1/(beta dt), a3 = 1/(2 beta) - 1,
    a4 = gamma/beta - 1, a5 = dt (gamma/(2 beta) - 1),
    K^ = K + a0 I + a1 C,
    R^ = R_{n+1} + I (a0 x_n + a2 v_n + a3 a_n) + C (a1 x_n + a4 v_n + a5 a_n),
    x_{n+1} = R^ / K^,  a_{n+1} = a0 (x_{n+1} - x_n) - a2 v_n - a3 a_n,
    v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1}).

It knows nothing of hydrodynamics: the pitch laws feed it the moment.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OscillatorState:
    """Displacement, velocity and acceleration of the degree of freedom."""

    x: float
    v: float
    a: float


@dataclass(frozen=True)
class Newmark:
    """Newmark-beta stepper for I x'' + C x' + K x = R.

    Parameters
    ----------
    inertia, damping, stiffness : float
        I (> 0), C (>= 0), K (>= 0) in consistent units (e.g. kg m², N m s/rad, N m/rad).
    dt : float
        Time step (> 0). [s]
    beta, gamma : float
        Newmark parameters (default average acceleration, 1/4 and 1/2).
    """

    inertia: float
    damping: float
    stiffness: float
    dt: float
    beta: float = 0.25
    gamma: float = 0.5

    def __post_init__(self):
        if not self.inertia > 0 or self.damping < 0 or self.stiffness < 0 or not self.dt > 0:
            raise ValueError(f"Newmark needs I > 0, C >= 0, K >= 0, dt > 0; got I = {self.inertia}, "
                             f"C = {self.damping}, K = {self.stiffness}, dt = {self.dt}")

    def initial(self, x0: float, v0: float, r0: float) -> OscillatorState:
        """State at t0 with the acceleration from the equation of motion, a0 = (R0 - K x0 - C v0)/I."""
        return OscillatorState(x0, v0, (r0 - self.stiffness * x0 - self.damping * v0) / self.inertia)

    def step(self, state: OscillatorState, r_next: float) -> OscillatorState:
        """Advance one step under the load R_{n+1} = ``r_next``."""
        b, g, dt = self.beta, self.gamma, self.dt
        a0 = 1.0 / (b * dt * dt)
        a1 = g / (b * dt)
        a2 = 1.0 / (b * dt)
        a3 = 1.0 / (2.0 * b) - 1.0
        a4 = g / b - 1.0
        a5 = dt * (g / (2.0 * b) - 1.0)
        k_hat = self.stiffness + a0 * self.inertia + a1 * self.damping
        r_hat = (r_next + self.inertia * (a0 * state.x + a2 * state.v + a3 * state.a)
                 + self.damping * (a1 * state.x + a4 * state.v + a5 * state.a))
        x = r_hat / k_hat
        a = a0 * (x - state.x) - a2 * state.v - a3 * state.a
        v = state.v + dt * ((1.0 - g) * state.a + g * a)
        return OscillatorState(x, v, a)
