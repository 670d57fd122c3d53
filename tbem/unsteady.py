"""Unsteady Morino BEM of a heaving and pitching wing with a free (or prescribed) wake.

METHOD.md §4-§6 with the review corrections. Per step n (t_n = n dt), :meth:`Simulation.step`:

1. poses the rigid body at t_n (C and B are constant in the body frame);
2. sets the sources sigma = n·(V_B - U e_x) and the right-hand side -B sigma - D_n mu_wake;
3. solves (C + W E) mu = b with one LU for the whole run: the Kutta row is a short strip of
   fixed body-frame geometry along the TE bisector, of length ``kutta_strip * U * dt`` (RC1),
   strength mu_K = mu_upperTE - mu_lowerTE (Morino's condition);
4. computes the loads: Q = grad_s mu + (U e_x - V_B)_t, unsteady Bernoulli with the body-frame
   dmu/dt (first order at step 1, BDF2 after; mu^-1 := mu^0), force and moment about the pivot;
5. convects every wake node with U e_x plus the velocity induced by the body sources and all
   doublet sheets (body, strip, wake) as vortex rings with a Vatistas core (free wake), or with
   U e_x alone (prescribed wake), by Adams-Bashforth 2;
6. sheds: the strip's far edge becomes a frozen wake row of strength mu_K^n, and a new attached
   row is placed at the strip's far edge at t_{n+1}.

Frame A (onset +U e_x) holds all geometry; SI units. Thrust T = -F_x, input power
P = -(F_y hdot + M_theta thetadot) with M_theta = -M_z the nose-up moment about the pitch axis.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from tbem.config import Case
from tbem.forces import tangential
from tbem.geometry.wing import rectangular_wing
from tbem.kernels import PanelSet, VortexCore, get_backend
from tbem.kernels.panels import FAR_FIELD_FACTOR_POTENTIAL, FAR_FIELD_FACTOR_VELOCITY
from tbem.heave import SinusoidalHeave, TabulatedHeave
from tbem.kinematics import BodyState
from tbem.morino import BodySystem
from tbem.pitch_laws import PITCH_LAWS, PitchDiverged, PitchState
from tbem.surface_gradient import gradient_operator
from tbem.wake import Wake


class SimulationDiverged(RuntimeError):
    """The time stepping produced non-finite or run-away values; the message names the step."""


@dataclass(frozen=True)
class StepResult:
    """Solution at one time step (frame A).

    Attributes
    ----------
    state : BodyState
        Kinematics at t_n.
    mu, sigma, cp : ndarray of shape (N,)
        Body doublet [m²/s], source [m/s] and pressure coefficient [-].
    mu_kutta : ndarray of shape (N_s,)
        Kutta-strip strengths (bound circulation per strip). [m²/s]
    force, moment : ndarray of shape (3,)
        Pressure force [N] and moment about the pivot [N m].
    """

    state: BodyState
    mu: np.ndarray
    sigma: np.ndarray
    cp: np.ndarray
    mu_kutta: np.ndarray
    force: np.ndarray
    moment: np.ndarray


class Simulation:
    """Time-stepping free-wake BEM of one case; the caller owns the loop (``step``) or calls ``run``.

    Parameters
    ----------
    case : Case
        The validated case.
    backend : {"taichi", "numpy"}
        Kernel backend (Taichi needs :func:`tbem.kernels.init` first).
    far_field : bool
        Use the point-source/doublet forms far from wake/body panels in the per-step
        evaluations (the body matrices are always exact).
    motion : callable or None
        ``motion(t) -> BodyState`` replacing the case's heave and pitch (e.g. an impulsive start
        at constant incidence); the time step still comes from the case's frequency and
        ``steps_per_period``.
    """

    def __init__(self, case: Case, *, backend: str = "taichi", far_field: bool = True, motion=None) -> None:
        self.case = case
        w, nm = case.wing, case.numerics
        self.wing = rectangular_wing(w.span, w.chord, w.section, num_chordwise=nm.chordwise,
                                     num_spanwise=nm.spanwise, spanwise_spacing=nm.spanwise_spacing,
                                     pitch_axis=w.pitch_axis)
        self.kernels = get_backend(backend)
        self.speed = case.flow.speed
        self.density = case.flow.density
        self.frequency = case.frequency
        self.period = 1.0 / self.frequency
        self.dt = self.period / nm.steps_per_period
        self.num_steps = nm.steps_per_period * nm.periods
        if case.heave.series is not None:
            self.heave = TabulatedHeave.from_csv(case.heave.series)
            self.heave.check_covers(self.num_steps * self.dt, self.dt)
        else:
            self.heave = SinusoidalHeave(case.heave.amplitude, self.frequency)
        self.pitch_law = PITCH_LAWS[case.pitch.law].from_case(case, self.heave)
        self.motion = motion
        self.core = VortexCore(case.core_radius, "vatistas", 2.0)
        self.free_wake = nm.wake == "free"
        self._ff_pot = FAR_FIELD_FACTOR_POTENTIAL if far_field else None
        self._ff_vel = FAR_FIELD_FACTOR_VELOCITY if far_field else None

        surface = self.wing.surface
        self.panels_body = surface.panels  # body frame
        self.upper, self.lower = self.wing.te_upper, self.wing.te_lower
        # Kutta strip along the TE bisector, fixed in the body frame (RC1).
        te = self.wing.te_nodes
        d_low = te - surface.nodes[1]
        d_up = te - surface.nodes[-2]
        bis = d_low / np.linalg.norm(d_low, axis=1)[:, None] + d_up / np.linalg.norm(d_up, axis=1)[:, None]
        bis /= np.linalg.norm(bis, axis=1)[:, None]
        self.strip_length = nm.kutta_strip * self.speed * self.dt
        self.te_body = te
        self.strip_end_body = te + self.strip_length * bis
        self.strip_corners_body = np.stack([te[:-1], te[1:], self.strip_end_body[1:], self.strip_end_body[:-1]], axis=1)

        t0 = time.perf_counter()
        self.system = BodySystem(self.panels_body, self.kernels, factor=False)
        W = self.kernels.doublet_potential_matrix(self.panels_body.centroid, PanelSet.from_corners(self.strip_corners_body))
        self._lu = self.system.kutta_factor(W, self.upper, self.lower)
        self.gradient = gradient_operator(surface)
        self.pitch_law.prepare(self.dt, self.added_inertia)
        self.pitch_state = self.pitch_law.initial(0.0)
        self.setup_seconds = time.perf_counter() - t0

        self.wake = Wake(self.num_steps + 1, self.wing.num_spanwise)
        self.wake.start(self.state_at(0.0).to_frame_a(self.strip_end_body))
        self.n = 0
        self._mu_history: list[np.ndarray] = []
        n_t, n_s = self.num_steps, self.wing.num_spanwise
        self.history = {
            "t": np.zeros(n_t), "h": np.zeros(n_t), "hdot": np.zeros(n_t), "theta": np.zeros(n_t),
            "thetadot": np.zeros(n_t), "thetaddot": np.zeros(n_t), "alpha": np.zeros(n_t), "force": np.zeros((n_t, 3)),
            "moment": np.zeros((n_t, 3)), "mu_kutta": np.zeros((n_t, n_s)),
        }
        self.step_seconds = np.zeros(n_t)
        #: Seconds spent per phase of the steps so far: wake influence on the body (D_n mu_w),
        #: the LU solve, loads, and wake roll-up (velocity evaluation and convection).
        self.phase_seconds = {"influence": 0.0, "solve": 0.0, "loads": 0.0, "rollup": 0.0}
        self.last: StepResult | None = None
        #: Callables ``f(sim)`` run each step after the solve and the loads, before the wake moves:
        #: they see the body and the wake at the same instant t_n (``sim.n`` is the step index).
        self.observers: list = []

    # ------------------------------------------------------------------------------------------
    @property
    def proceed(self) -> bool:
        """True while steps remain."""
        return self.n < self.num_steps

    def state_at(self, t: float, pitch: PitchState | None = None) -> BodyState:
        """Body state at time t [s]: the heave there with ``pitch`` (default: the current pitch
        state), or the ``motion`` override."""
        if self.motion is not None:
            return self.motion(t)
        h, hd, hdd = self.heave(t)
        p = self.pitch_state if pitch is None else pitch
        return BodyState(t, h, hd, hdd, p.theta, p.thetadot, p.thetaddot)

    def added_inertia(self) -> float:
        """BEM added inertia about the pitch axis, with the Kutta strip (RC2, RC3). [kg m²]

        sigma_theta = n·(-e_z x (x - X_p)) is the normal velocity of a unit nose-up rate,
        mu_theta = -(C + W E)^-1 B sigma_theta its potential, I_a = -rho sum mu_theta sigma_theta A.
        """
        pb = self.panels_body
        c, n = pb.centroid, pb.normal
        sigma_theta = n[:, 0] * c[:, 1] - n[:, 1] * c[:, 0]  # n·(y, -x, 0)
        mu_theta = -scipy.linalg.lu_solve(self._lu, self.system.B @ sigma_theta)
        return float(-self.density * np.sum(mu_theta * sigma_theta * pb.area))

    def body_corners(self, state: BodyState) -> np.ndarray:
        """Body panel corners in frame A at ``state``, (N, 4, 3). [m]"""
        return state.to_frame_a(self.panels_body.corners)

    def _dmu_dt(self, mu: np.ndarray) -> np.ndarray:
        hist = self._mu_history
        if len(hist) == 0:
            return np.zeros_like(mu)  # mu^-1 := mu^0: no impulsive spike at the start
        if len(hist) == 1:
            return (mu - hist[-1]) / self.dt
        return (3.0 * mu - 4.0 * hist[-1] + hist[-2]) / (2.0 * self.dt)  # BDF2

    def step(self) -> StepResult:
        """Advance one time step (solve at t_n, record, convect, shed)."""
        if not self.proceed:
            raise RuntimeError("the simulation has run all its steps")
        t_start = time.perf_counter()
        n, dt, U = self.n, self.dt, self.speed
        t = n * dt
        state = self.state_at(t)
        R, xp = state.rotation, state.pivot
        pb = self.panels_body
        c_a = pb.centroid @ R.T + xp
        n_a = pb.normal @ R.T
        a_a = pb.vector_area @ R.T
        onset = np.array([U, 0.0, 0.0]) - state.point_velocity(c_a)  # U e_x - V_B
        sigma = -np.einsum("nk,nk->n", n_a, onset)  # n·(V_B - U e_x)
        t_phase = time.perf_counter()
        rhs = -self.system.B @ sigma
        if not np.all(np.isfinite(self.wake.active_nodes)):
            raise SimulationDiverged(f"step {n} (t = {t:.6g} s): wake nodes are not finite; likely cause: a node "
                                     "ran away (raise the core radius or reduce the time step)")
        wake_corners = self.wake.panel_corners() if self.wake.num_rows else None
        wake_panels = PanelSet.from_corners(wake_corners) if wake_corners is not None else None
        if wake_panels is not None:
            rhs -= self.kernels.doublet_potential(c_a, wake_panels, self.wake.active_mu.ravel(),
                                                  far_field_factor=self._ff_pot)
        t_solve = time.perf_counter()
        mu = scipy.linalg.lu_solve(self._lu, rhs, check_finite=False)
        t_loads = time.perf_counter()
        if not np.all(np.isfinite(mu)):
            raise SimulationDiverged(f"step {n} (t = {t:.6g} s): the doublet solution is not finite; "
                                     "likely cause: a wake panel crossed the body (reduce the time step or raise the core radius)")
        mu_k = mu[self.upper] - mu[self.lower]

        # Loads (METHOD.md §6).
        grad = (self.gradient @ mu).reshape(-1, 3) @ R.T
        q = grad + tangential(onset, n_a)
        dmu_dt = self._dmu_dt(mu)
        cp = (np.einsum("nk,nk->n", onset, onset) - np.einsum("nk,nk->n", q, q) - 2.0 * dmu_dt) / U**2
        qdyn = 0.5 * self.density * U**2
        pa = -qdyn * cp[:, None] * a_a
        force = pa.sum(axis=0)
        moment = np.cross(c_a - xp, pa).sum(axis=0)
        self._mu_history = (self._mu_history + [mu])[-2:]

        hist = self.history
        hist["t"][n], hist["h"][n], hist["hdot"][n] = t, state.h, state.hdot
        hist["theta"][n], hist["thetadot"][n], hist["thetaddot"][n] = state.theta, state.thetadot, state.thetaddot
        hist["alpha"][n] = state.angle_of_attack(U)
        hist["force"][n], hist["moment"][n], hist["mu_kutta"][n] = force, moment, mu_k

        self.last = StepResult(state, mu, sigma, cp, mu_k, force, moment)
        t_roll = time.perf_counter()
        ph = self.phase_seconds
        ph["influence"] += t_solve - t_phase
        ph["solve"] += t_loads - t_solve
        ph["loads"] += t_roll - t_loads
        for observer in self.observers:
            observer(self)
        t_observed = time.perf_counter()  # output time is the observers', not the solver's

        # Convect the wake with the t_n solution, then shed the strip edge.
        nodes = self.wake.active_nodes
        if self.free_wake:
            velocity = self._wake_velocity(nodes.reshape(-1, 3), state, sigma, mu, mu_k, wake_corners)
            velocity = velocity.reshape(nodes.shape)
            self._check_velocity(velocity, n, t)
        else:
            velocity = np.broadcast_to(np.array([U, 0.0, 0.0]), nodes.shape)
        self.wake.convect(velocity, dt)
        try:
            self.pitch_state = self.pitch_law.advance(t + dt, -moment[2])  # M_theta = -M_z at t_n
        except PitchDiverged as exc:
            raise SimulationDiverged(f"step {n} (t = {t:.6g} s): {exc}") from None
        next_state = self.state_at(t + dt)
        self.wake.shed(next_state.to_frame_a(self.strip_end_body), mu_k)
        if not np.all(np.isfinite(self.wake.active_nodes)):
            raise SimulationDiverged(f"step {n} (t = {t:.6g} s): wake nodes are not finite after convection")

        now = time.perf_counter()
        ph["rollup"] += now - t_observed
        self.step_seconds[n] = now - t_start - (t_observed - t_roll)
        self.n += 1
        if self.n % self.case.numerics.steps_per_period == 0:
            self._check_periodicity()
        return self.last

    def period_thrusts(self) -> np.ndarray:
        """Mean thrust of each completed period. [N]"""
        nsp = self.case.numerics.steps_per_period
        done = self.n // nsp
        return -self.history["force"][: done * nsp, 0].reshape(done, nsp).mean(axis=1)

    def _check_periodicity(self) -> None:
        """Stop a run whose period-to-period change of mean thrust keeps growing.

        A converging run settles (the change falls period by period after the start); a change
        that grew over three consecutive periods to more than 10% means a numerical instability
        (a wake tangling with the body, a core too small), not a physical transient.
        """
        means = self.period_thrusts()
        if means.size < 4:
            return
        change = np.abs(np.diff(means)) / np.maximum(np.abs(means[1:]), 1e-300)
        if change[-1] > 0.1 and change[-1] > change[-2] > change[-3]:
            t = self.n * self.dt
            raise SimulationDiverged(
                f"step {self.n} (t = {t:.6g} s): the period-to-period change of the mean thrust grew for three "
                f"periods to {100 * change[-1]:.1f}%; likely cause: a numerical instability of the wake "
                "(raise core_radius or steps_per_period)"
            )

    def _wake_velocity(self, points, state, sigma, mu, mu_k, wake_corners):
        """U e_x + body sources + every doublet sheet (rings with the vortex core) at points;
        ``wake_corners`` are the frozen rows' corners the solve already built (None if none)."""
        body_corners = self.body_corners(state)
        body_a = PanelSet.from_corners(body_corners)
        strip_a = state.to_frame_a(self.strip_corners_body)
        parts = [body_corners, strip_a]
        strengths = [mu, mu_k]
        if wake_corners is not None:
            parts.append(wake_corners)
            strengths.append(self.wake.active_mu.ravel())
        sheets = PanelSet.from_corners(np.concatenate(parts))
        u = self.kernels.source_velocity(points, body_a, sigma, far_field_factor=self._ff_vel)
        u += self.kernels.doublet_velocity(points, sheets, np.concatenate(strengths), core=self.core,
                                           far_field_factor=self._ff_vel)
        u[:, 0] += self.speed
        return u

    def _check_velocity(self, velocity, n, t):
        scale = self.speed + 2.0 * math.pi * self.frequency * (self.case.heave.amplitude + self.wing.chord)
        umax = float(np.max(np.linalg.norm(velocity.reshape(-1, 3), axis=1))) if velocity.size else 0.0
        if not math.isfinite(umax) or umax > 20.0 * scale:
            raise SimulationDiverged(
                f"step {n} (t = {t:.6g} s): a wake node moves at {umax:.3g} m/s (> 20 x the body speed scale "
                f"{scale:.3g} m/s); likely cause: the vortex core radius ({self.core.radius:g} m) is too small "
                "for the panel size, or the time step too large"
            )

    def run(self, progress=None) -> None:
        """Run the remaining steps; ``progress(n_done, n_total)`` is called after each one."""
        while self.proceed:
            self.step()
            if progress is not None:
                progress(self.n, self.num_steps)
