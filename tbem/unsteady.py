"""Unsteady Morino BEM of a heaving and pitching body with a free (or prescribed) wake.

docs/method.md §4-§6. :meth:`Simulation.step` runs one time step as named phases, at the instants
of :attr:`Simulation.schedule` (t_n = n dt; or, with ``numerics.dwell_refinement``, steps shortened
near the active law's dwells, :mod:`tbem.schedule`, with the variable-step BDF2 and AB2 of §5.5):

1. **pose** the rigid body at t_n (C and B are constant in the body frame) and set the sources
   sigma = n·(V_B - U e_x);
2. **solve** (C + W_n E) mu = -B sigma - D mu_wake - V_n mu_K^(n-1) with the one LU of C and a
   Woodbury update: the newest wake panel runs from the trailing edge at t_n to the previous
   trailing edge, convected (the newest free node row), and its doublet strength is linear, from
   mu_K^n = mu_upperTE - mu_lowerTE at the trailing edge (Morino's condition) to mu_K^(n-1) at
   its far edge. It is evaluated as constant sub-rows graded geometrically from about a quarter of
   the TE panel at the trailing edge (:func:`newest_panel_grading`, docs/method.md §4.2),
   whose weights build W_n (on mu_K^n) and V_n (on mu_K^(n-1));
3. **loads** from :class:`tbem.forces.PressureLoads` (unsteady Bernoulli with the body-frame
   dmu/dt, :func:`tbem.timediff.backward_derivative`); for a strongly coupled pitch law, phases
   1-3 repeat on trial pitch states until the motion and the moment agree. A jump of the pitch
   rate in the step (the active law's switches) is taken out of the differenced mu first, and
   its impulse counted at its instant (:meth:`Simulation._rate_jumps`, docs/method.md §8.2);
4. **record** the step and hand the observers a :class:`tbem.records.StepRecord`;
5. **convect** every free wake node with U e_x plus the velocity induced by the body sources and
   all doublet sheets (vortex rings with a Vatistas core; free wake), or with U e_x alone
   (prescribed wake), by Adams-Bashforth 2 (:class:`tbem.wake.Wake`); the trailing-edge nodes
   leave with the fluid velocity half-way along the newest panel (a midpoint rule for their
   first step: at a finite-angle trailing edge the fluid itself is at rest relative to the body);
6. **advance** the pitch law to t_{n+1} with the moment M_theta(t_n);
7. **release** the newest panel into the sheet as a frozen row at its mean strength
   (mu_K^n + mu_K^(n-1)) / 2, so that the shed circulation stays where the linear panel put it.

The wake enters only through a :class:`tbem.wake_evaluation.WakeEvaluator`. Frame A (onset
+U e_x) holds all geometry; SI units.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import pickle
import time
from dataclasses import dataclass

import numpy as np

from tbem.forces import Loads, PressureLoads, nose_up_moment, step_thrust
from tbem.heave import heave_from_case
from tbem.kernels import PanelSet, VortexCore, get_backend
from tbem.kernels.tree import PanelTree
from tbem.kinematics import BodyState
from tbem.morino import BodySystem, MirrorBodySystem
from tbem.pitch_laws import PITCH_LAWS, PitchDiverged, PitchState
from tbem.records import StepRecord
from tbem.resources import largest_panel_count, require_memory, simulation_memory
from tbem.schedule import schedule_for, uniform_schedule
from tbem.symmetry import MidSpanMirror
from tbem.timediff import backward_derivative, extrapolate
from tbem.wake import Wake, sheet_corners, step_profile
from tbem.wake_evaluation import Sheet, evaluator_for


def newest_panel_grading(te_panel: float, resolution: int) -> np.ndarray:
    """Sub-row edges s_i of the newest wake panel, from 0 (the TE) to 1 (its far edge).

    Geometric, ratio q = 1 + 1/R, from s_1 = ``te_panel`` / 4 (the shortest TE panel in units of the
    newest panel's length) to 1, so every sub-row is at most about 1/R of its distance from the TE,
    down to a quarter of the TE panel (docs/method.md §4.2).
    """
    q = 1.0 + 1.0 / resolution
    first = min(max(0.25 * te_panel, 1e-9), 1.0 / (resolution + 1))
    count = int(np.ceil(np.log(1.0 / first) / np.log(q)))
    edges = first * q ** np.arange(count + 1)
    edges = edges[edges < 1.0 - 0.5 * (q - 1.0) * edges]  # merge a sliver next to the far edge
    return np.concatenate([[0.0], edges, [1.0]])


def case_schedule(case):
    """The step schedule of ``case`` (:mod:`tbem.schedule`), as :class:`Simulation` builds it: the
    heave, the pitch law, then the uniform or dwell-refined instants (what the memory estimates of a
    run or a sweep count before anything is allocated)."""
    nm = case.numerics
    dt = (1.0 / case.frequency) / nm.steps_per_period
    heave = heave_from_case(case, nm.steps_per_period * nm.periods * dt, dt)
    return schedule_for(case, PITCH_LAWS[case.pitch.law].from_case(case, heave))


class SimulationDiverged(RuntimeError):
    """The time stepping produced non-finite or run-away values; the message names the step."""


class CheckpointMismatch(ValueError):
    """A checkpoint that does not belong to this simulation (another case, body, tbem version or
    format); the message names what differs."""


#: Format tag and version of :meth:`Simulation.checkpoint`'s bytes.
CHECKPOINT_FORMAT = ("tbem-checkpoint", 1)


def checkpoint_fingerprint(data: bytes) -> dict:
    """The fingerprint at the head of a checkpoint (:meth:`Simulation.checkpoint`): the tbem version,
    the case (canonical JSON), the step count, ... without reading the state behind it.

    Raises
    ------
    CheckpointMismatch
        If ``data`` does not start with a tbem checkpoint's fingerprint.
    """
    try:
        saved = pickle.load(io.BytesIO(data))
        if not isinstance(saved, dict) or saved.get("format", [None])[0] != CHECKPOINT_FORMAT[0]:
            raise ValueError("no tbem checkpoint fingerprint")
    except Exception as exc:
        raise CheckpointMismatch(f"not a tbem checkpoint ({type(exc).__name__}: {exc})") from None
    return saved

#: The attributes of a Simulation that the time loop changes: what a checkpoint holds besides the
#: wake, the pitch law's state and the evaluator's call counts. Everything else is built from the
#: case by the constructor, bitwise the same in every process (the body matrices, its tree, the
#: grading), and is not stored. ``_frozen`` (the released wake's sheet of the current step) is
#: rebuilt by the next step.
_STEP_STATE = ("n", "history", "step_seconds", "phase_seconds", "last", "pitch_state", "_mu_history",
               "_mu_restart", "_mu_kutta_previous", "_coupling_slope", "_added_inertia", "_mu_theta")


#: Merging ratio of the newest panel's sub-rows in the solve (linear_strip_potential's eta): the
#: potential of W_n and V_n moves by 2.4e-6 and 2.8e-5 of their largest values (N_c 24, N_s 48; with
#: the blended merge, docs/method.md §4.2) and the influence costs about a ninth of the sub-row-by-sub-row sum.
STRIP_MERGE = 0.1

#: Most trial solves per step of a strongly coupled pitch law before the step is declared diverged.
MAX_COUPLING_ITERATIONS = 30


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
        mu_K^n = mu_upperTE - mu_lowerTE, the bound circulation per strip. [m²/s]
    mu_kutta_previous : ndarray of shape (N_s,)
        mu_K^(n-1), the strength at the newest panel's far edge (0 at step 0: a start from rest). [m²/s]
    force, moment : ndarray of shape (3,)
        Pressure force [N] and moment about the pivot [N m].
    loads : Loads
        Everything the loads path computed (surface velocity, per-panel forces, M_theta).
    """

    state: BodyState
    mu: np.ndarray
    sigma: np.ndarray
    cp: np.ndarray
    mu_kutta: np.ndarray
    mu_kutta_previous: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    loads: Loads


class Simulation:
    """Time-stepping free-wake BEM of one case; the caller owns the loop (``step``) or calls ``run``.

    Parameters
    ----------
    case : Case
        The validated case (flow, heave, pitch law, numerics; and the wing, unless ``body`` is given).
    body : WingGeometry, NonLiftingBody or None
        The rigid body in its body frame (origin on the pitch axis): its ``surface``, trailing-edge
        panels ``te_upper`` / ``te_lower`` / ``te_nodes``, ``num_strips`` and
        ``reference_length``. None builds the case's rectangular wing
        (:func:`tbem.geometry.wing.wing_from_case`).
    backend : {"taichi", "numpy"}
        Kernel backend (Taichi needs :func:`tbem.kernels.init` first).
    far_field : bool
        Use the point-source/doublet forms far from wake/body panels in the per-step
        evaluations (the body matrices are always exact).
    motion : callable or None
        ``motion(t) -> BodyState`` replacing the case's heave and pitch (e.g. an impulsive start
        at constant incidence); the time step still comes from the case's frequency and
        ``steps_per_period``.
    wake_evaluator : WakeEvaluator or None
        How the sheets' potential and velocity are evaluated (None: as ``numerics.fast_wake``
        says, :func:`tbem.wake_evaluation.evaluator_for`, with ``backend``).
    """

    def __init__(self, case, *, body=None, backend: str = "taichi", far_field: bool = True, motion=None,
                 wake_evaluator=None) -> None:
        from tbem.geometry.wing import wing_from_case

        self.case = case
        nm = case.numerics
        self.frequency = case.frequency
        self.period = 1.0 / self.frequency
        #: The base step T / steps_per_period [s]; the largest step of a refined schedule.
        self.dt = self.period / nm.steps_per_period
        self.speed = case.flow.speed
        self.density = case.flow.density
        num_panels = 2 * nm.chordwise * nm.spanwise if body is None else body.surface.num_panels
        num_strips = nm.spanwise if body is None else body.num_strips
        most = largest_panel_count()

        def check_memory(steps):
            require_memory(simulation_memory(num_panels, num_strips, steps, 10 * nm.wake_resolution),
                           f"a run of {num_panels} body panels and {steps} steps",
                           f"fewer panels (at most about {most} = 2 x chordwise x spanwise for the body matrices "
                           f"alone; at spanwise = {max(num_strips, 1)} that is chordwise <= "
                           f"{most // (2 * max(num_strips, 1))}) or fewer steps (steps_per_period x periods, more "
                           "with dwell_refinement)")

        check_memory(nm.steps_per_period * nm.periods)  # before the schedule's arrays: a typo'd step count fails fast
        self.heave = heave_from_case(case, nm.steps_per_period * nm.periods * self.dt, self.dt)
        self.pitch_law = PITCH_LAWS[case.pitch.law].from_case(case, self.heave)
        #: The step instants: uniform, or refined around the active law's dwells (tbem.schedule).
        self.schedule = (uniform_schedule(self.dt, nm.steps_per_period, nm.periods) if motion is not None
                         else schedule_for(case, self.pitch_law))
        self.num_steps = self.schedule.times.size
        #: Samples a period (steps_per_period on a uniform schedule).
        self.steps_per_period = self.schedule.per_period
        if not self.schedule.uniform:
            check_memory(self.num_steps)
        self.body = wing_from_case(case) if body is None else body
        self.kernels = get_backend(backend)
        self.motion = motion
        self.core = VortexCore(case.core_radius, case.core_model, 2.0)  # the order 2 is Vatistas's only
        self.free_wake = nm.wake == "free"
        self.wake_evaluator = wake_evaluator or evaluator_for(nm.fast_wake, backend, self.core, far_field=far_field,
                                                              theta=case.fast_wake_opening_ratio)
        # The newest panel's sub-rows seen from a collocation point are merged where they end within
        # STRIP_MERGE times its distance from the TE (exact: 0 with far_field=False; docs/method.md §4.2).
        self.strip_merge = STRIP_MERGE if far_field else 0.0

        surface = self.body.surface
        self.panels_body = surface.panels  # body frame
        self.upper, self.lower = self.body.te_upper, self.body.te_lower
        self.num_strips = self.body.num_strips
        self.te_body = self.body.te_nodes
        # The sheet's strength is linear between node rows. Constant sub-rows resolve it where the
        # body is near: sub-rows no longer than 1/R of their distance from the trailing edge
        # (R = numerics.wake_resolution; docs/method.md §4-§5). The newest panel: edges graded
        # geometrically by q = 1 + 1/R from s_1 = h_TE / (4 U dt) (a quarter of the shortest
        # trailing-edge panel, closer to the TE than any collocation point) to the newest free row
        # (s = 1); a sub-row carries the mean of the linear strength over it, the value at its
        # mid-s: (1 - s_mid) mu_K^n + s_mid mu_K^(n-1). The k-th released row behind it (k = 1, 2,
        # ...) gets ceil(R / k) equal sub-rows, and rows from k = R on are single panels at their mean.
        self.wake_resolution = nm.wake_resolution
        # Rows younger than this many base steps of travel convect with U e_x (numerics.near_wake_length; §5.3).
        self.near_wake_steps = int(round(case.near_wake_length / (self.speed * self.dt)))
        # Rows that have travelled this many base steps stop rolling up and convect with U e_x
        # (numerics.free_wake_length; 0: never): a frozen far wake, not evaluated as receivers.
        fw = case.free_wake_length
        self.free_wake_steps = 0 if math.isinf(fw) else max(1, int(round(fw / (self.speed * self.dt))))
        self.subrow_edges = newest_panel_grading(
            self.body.te_panel_length() / (self.speed * self.dt) if self.body.num_strips else 1.0, nm.wake_resolution)
        mid = 0.5 * (self.subrow_edges[1:] + self.subrow_edges[:-1])
        self.weight_current, self.weight_previous = 1.0 - mid, mid

        t0 = time.perf_counter()
        #: The mid-span mirror when the case is solved on half the wing (docs/method.md §5.6), else None.
        self.mirror = self._find_mirror(nm.mid_span_symmetry)
        if self.mirror is not None:
            self.system = MirrorBodySystem(self.panels_body, self.kernels, self.mirror)
        else:
            self.system = BodySystem(self.panels_body, self.kernels)
        self.receivers = self.system.receivers  # collocation points the right-hand side is built at
        self.loads = PressureLoads(surface)
        # The body's cluster tree in its own frame: it moves rigidly with it (docs/method.md §5.7).
        self._body_tree = PanelTree.build(self.panels_body, [tuple(surface.shape)]) if self.num_strips else None
        self._added_inertia = None
        self._mu_theta = None
        # The jumps of mu_K in this step, (d (N_s,), fraction of the step): shed as steps (_rate_jumps).
        self._shed_steps: list[tuple[np.ndarray, float]] = []
        self.pitch_law.prepare(self.dt, self.added_inertia)
        self.pitch_state = self.pitch_law.initial(0.0)
        self.setup_seconds = time.perf_counter() - t0

        self.wake = Wake(self.num_steps, self.num_strips)
        self._mu_kutta_previous = None  # mu_K^(n-1); none before the start (zero circulation)
        self._frozen = (-1, None)  # (step, sheet): the released wake is fixed within a step
        self._coupling_slope = None  # dg/dtheta of the strong coupling's residual at the last step
        self.n = 0
        self._mu_history: list[np.ndarray] = []
        self._mu_restart: tuple[int, float] | None = None  # (step, t_s) of the last restart at a switch
        n_t = self.num_steps
        self.history = {
            "t": np.zeros(n_t), "h": np.zeros(n_t), "hdot": np.zeros(n_t), "theta": np.zeros(n_t),
            "thetadot": np.zeros(n_t), "thetaddot": np.zeros(n_t), "alpha": np.zeros(n_t), "force": np.zeros((n_t, 3)),
            "moment": np.zeros((n_t, 3)), "pitch_moment": np.zeros(n_t), "mu_kutta": np.zeros((n_t, self.num_strips)),
            "coupling_iterations": np.zeros(n_t, dtype=np.int64),
            # The impulses of the pitch rate's jumps in (t_{n-1}, t_n], divided by dt (_rate_jumps).
            "impulse_force": np.zeros((n_t, 3)), "impulse_pitch_moment": np.zeros(n_t),
            "impulse_heave_power": np.zeros(n_t), "impulse_pitch_power": np.zeros(n_t),
            "rate_jumps": np.zeros(n_t, dtype=np.int64),
        }
        self.step_seconds = np.zeros(n_t)
        #: Seconds spent per phase of the steps so far: wake influence on the body (D_n mu_w),
        #: the LU solve, loads, and wake roll-up (velocity evaluation and convection).
        self.phase_seconds = {"influence": 0.0, "solve": 0.0, "loads": 0.0, "rollup": 0.0}
        self.last: StepResult | None = None
        #: The step :meth:`restore` continued from (None: the run started at step 0).
        self.resumed_from_step: int | None = None
        #: Callables ``f(record)`` run each step after the solve and the loads, before the wake
        #: moves: a :class:`tbem.records.StepRecord` of the body and the wake at the same instant.
        self.observers: list = []

    # ---- queries ---------------------------------------------------------------------------------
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

    @property
    def symmetric(self) -> bool:
        """Whether the run solves half of a mirror-symmetric wing."""
        return self.mirror is not None

    def _find_mirror(self, mode: str):
        """The body's mid-span mirror if ``mode`` is "auto" and the case is symmetric: a structured
        wing that is bitwise its own image about z = 0 (heave, pitch and onset lie in that plane
        for every motion tbem models). Anything else falls back to the full solve."""
        if mode == "off" or not self.body.num_strips:
            return None
        nodes = getattr(self.body.surface, "nodes", None)
        mirror = MidSpanMirror.of_nodes(nodes) if nodes is not None else None
        if mirror is None or mirror.num_spanwise != self.body.num_strips:
            return None
        strips = np.arange(self.body.num_strips)
        if not (np.array_equal(self.body.te_lower, strips)
                and np.array_equal(self.body.te_upper, (mirror.num_rows - 1) * mirror.num_spanwise + strips)):
            return None
        return mirror

    def added_inertia(self) -> float:
        """BEM added inertia of the body about the pitch axis, without wake (docs/method.md §7). [kg m²]

        sigma_theta = n·(-e_z x (x - X_p)) is the normal velocity of a unit nose-up rate,
        mu_theta = -C^-1 B sigma_theta its potential, I_a = -rho sum mu_theta sigma_theta A.
        """
        if self._added_inertia is None:
            sigma_theta = self._unit_rate_sources()
            self._added_inertia = float(-self.density * np.sum(self.unit_rate_potential() * sigma_theta
                                                                 * self.panels_body.area))
        return self._added_inertia

    def _unit_rate_sources(self) -> np.ndarray:
        """sigma_theta = n·(-e_z x (x - X_p)) = n·(y, -x, 0): the normal velocity of a unit nose-up
        rate in the body frame (pivot at the origin). [m/s per rad/s]"""
        c, n = self.panels_body.centroid, self.panels_body.normal
        return n[:, 0] * c[:, 1] - n[:, 1] * c[:, 0]

    def unit_rate_potential(self) -> np.ndarray:
        """mu_theta = -C^-1 B sigma_theta: the body's potential per unit nose-up pitch rate, without
        wake, in the body frame (constant for a rigid body). [m²/s per rad/s]"""
        if self._mu_theta is None:
            self._mu_theta = -self.system.solve(self.system.source_potential(self._unit_rate_sources()))
        return self._mu_theta

    def _rate_jumps(self) -> None:
        """The pitch rate's jumps since the last step (prescribed laws with a discontinuous rate,
        the active law's switches): their impulsive loads are counted exactly, not differenced.

        A jump of thetadot by d at t_s in (t_{n-1}, t_n] makes mu jump by mu_theta d there. BDF2
        across it would turn that into spikes of dmu/dt whose work uses thetadot after the jump,
        not the mean across it, an error of I_a d² / 2 a switch that does not shrink with the step
        (docs/method.md §8.2, §12.4). So the jump is taken out of the differenced history (the
        stored mu gain mu_theta d, as if it had happened before them) and its impulse -rho mu_theta d
        of pressure is integrated at the pose of t_s: a force and a moment impulse, whose work on
        the heave is -J_y hdot(t_s) and on the pitch -J_theta (thetadot(t_s-) + thetadot(t_s+)) / 2,
        spread over the step in the history's impulse_* series.

        The jump also changes mu_K by d E mu_theta at t_s. That part of the shed circulation is a
        step of the newest panel's strength where the fluid that left the TE at t_s lies, a
        fraction 1 - (t_s - t_{n-1}) / dt of its length from the TE, not a share of its linear ramp
        (self._shed_steps; the solve, the roll-up and the released row follow it, step_profile).
        Spread over the ramp, the jump's vortex sat up to U dt from where it was shed, and C_T and
        eta depended on where the switch fell in the step (docs/method.md §8.2, §12.4).

        On a refined schedule (numerics.dwell_refinement, tbem.schedule), which centres each switch
        in its step, the differencing also restarts at t_s (the comment below; self._mu_restart).
        """
        n, hist = self.n, self.history
        self._shed_steps = []
        if n == 0 or self.motion is not None or self.pitch_law.implicit:
            return
        times, steps = self.schedule.times, self.schedule.steps
        jumps = self.pitch_law.rate_jumps(times[n - 1], times[n])
        if not jumps:
            return
        mu_theta = self.unit_rate_potential()
        pb = self.panels_body
        weight = self.schedule.weights[n]  # the sample's share of the time means (dt when uniform)
        for jump in jumps:
            self._mu_history = [mu + mu_theta * jump.size for mu in self._mu_history]
            pose = self.state_at(jump.t, self.pitch_law.at(jump.t))
            R = pose.rotation
            panel = (self.density * jump.size * mu_theta * pb.area)[:, None] * (pb.normal @ R.T)
            impulse = panel.sum(axis=0)
            moment = np.cross(pb.centroid @ R.T, panel).sum(axis=0)  # about the pivot
            j_theta = nose_up_moment(moment)
            hist["impulse_force"][n] += impulse / weight
            hist["impulse_pitch_moment"][n] += j_theta / weight
            hist["impulse_heave_power"][n] += -impulse[1] * pose.hdot / weight
            hist["impulse_pitch_power"][n] += -j_theta * jump.mean_rate / weight
            hist["rate_jumps"][n] += 1
            if self.num_strips:
                kutta_jump = (mu_theta[self.upper] - mu_theta[self.lower]) * jump.size
                self._shed_steps.append((kutta_jump, (jump.t - times[n - 1]) / steps[n - 1]))
        centred = len(jumps) == 1 and abs((jumps[0].t - times[n - 1]) / steps[n - 1] - 0.5) < 1e-6
        settled = self._mu_restart is None or self._mu_restart[0] < n - 1  # two samples since the last
        if centred and settled and len(self._mu_history) == 2 and not self.schedule.uniform:
            # Restart the differencing at the switch: mu keeps a kink there (its rate jumps with
            # theta', and the shed step's potential starts like l log l as it leaves the TE), and
            # BDF2 across it errs at the next two samples by amounts that depend on where the
            # switch falls and grow like log(1/dt) (docs/method.md §12.4). The history becomes mu at
            # t_s, extrapolated from the two samples before it (second order on that side); the
            # step's derivative is the one-sided difference from t_s, the next step's the
            # variable-step BDF2 through t_s (self._mu_restart, _solve). Only where the switch
            # is centred in its step, as a refined schedule puts it (tbem.schedule; not where a
            # dwell too short for that kept the plain steps): the restart wants t_n - t_s half
            # the step and a ratio of 2 after it. Where the switch falls anywhere in its step it
            # measured worse (docs/method.md §12.4), and uniform runs keep BDF2 across it, as before.
            t_s = jumps[0].t
            self._mu_history = [extrapolate(self._mu_history, steps[n - 2], t_s - times[n - 1])]
            self._mu_restart = (n, t_s)

    def _shed_step_potential(self, receivers, te: np.ndarray, far: np.ndarray, V: np.ndarray, jump: np.ndarray,
                             fraction: float) -> np.ndarray:
        """Potential at ``receivers`` of a jump ``jump`` (N_s,) of mu_K at ``fraction`` of the step,
        as it lies on the newest panel: the panel's node strengths carry it (mu_K^n after the
        jump), so it is taken out of their linear ramp (-V jump: V is the far edge's weight s, s
        the fraction from the TE) and put back as a constant -jump over the part shed before it,
        from s = 1 - fraction to the far edge (exact: a constant-strength panel per strip). ``te`` and
        ``far`` are the newest panel's edges (:meth:`newest_edges`)."""
        start = te + (1.0 - fraction) * (far - te)
        near_w, far_w = self.kernels.linear_strip_potential(receivers, start, far, np.array([0.0, 1.0]))
        return V @ jump - (near_w + far_w) @ jump

    def body_corners(self, state: BodyState) -> np.ndarray:
        """Body panel corners in frame A at ``state``, (N, 4, 3). [m]"""
        return state.to_frame_a(self.panels_body.corners)

    def frozen_sheet(self) -> Sheet | None:
        """The released wake as one doublet sheet: the rows nearest the trailing edge split into
        sub-rows that follow the linear strength between their node rows (and the steps of the
        jumps shed inside their step, Wake.steps), the rest at their means. A row gets sub-rows no
        longer than 1/R of its distance from the trailing edge (R = numerics.wake_resolution),
        lengths and distances by travel (Wake.travel), so that rows shed over short steps
        (tbem.schedule) are split by where they are, not by their count."""
        wake, R = self.wake, self.wake_resolution
        rows = wake.num_rows
        if rows == 0 or self.num_strips == 0:
            return None
        nodes, node_mu = wake.active_nodes, wake.active_node_mu
        if self.schedule.uniform:
            # Row k from the newest lies about k U dt from the TE and is U dt long.
            near = min(rows, R - 1)
            splits = [-(-R // k) for k in range(near, 0, -1)]
        else:
            # Rows of unequal length (tbem.schedule): a row travelled[r] - travelled[r + 1] long (in
            # base steps) whose younger edge has travelled travelled[r + 1] gets ceil(R length / distance)
            # sub-rows; the near part reaches back to the oldest row that needs more than one.
            travel = wake.travel[: rows + 1]
            need = np.ceil(R * (travel[:-1] - travel[1:]) / travel[1:]).astype(int)
            split = np.flatnonzero(need > 1)
            near = rows - int(split[0]) if split.size else 0
            splits = [max(int(m), 1) for m in need[rows - near:]]
        corners = [sheet_corners(nodes[: rows - near + 1])] if rows > near else []
        mu = [wake.active_mu[: rows - near].ravel()] if rows > near else []
        grids = [(rows - near, self.num_strips)] if rows > near else []
        for k, m in zip(range(near, 0, -1), splits):  # oldest near row first (row index rows - k)
            r = rows - k
            t = np.arange(m + 1) / m
            sub = nodes[r][None] + t[:, None, None] * (nodes[r + 1] - nodes[r])[None]
            corners.append(sheet_corners(sub))
            t_mid = 0.5 * (t[1:] + t[:-1])
            strength = node_mu[r][None] + t_mid[:, None] * (node_mu[r + 1] - node_mu[r])[None]
            for jump, fraction in wake.steps.get(r, ()):  # a jump of mu_K shed inside the row's step
                strength = strength + np.outer(step_profile(t[:-1], t[1:], fraction), jump)
            mu.append(strength.ravel())
            grids.append((m, self.num_strips))
        return Sheet(PanelSet.from_corners(np.concatenate(corners)), np.concatenate(mu), tuple(grids))

    def newest_edges(self, state: BodyState) -> tuple[np.ndarray, np.ndarray]:
        """The newest panel's edges at ``state``: the trailing-edge nodes and the newest free wake
        row, each (N_s + 1, 3) [m]; at the start, a row h_0 (U e_x - V_B) downstream of the TE."""
        te = state.to_frame_a(self.te_body)
        far = self.wake.newest_nodes
        if far is None:
            far = te + self.schedule.steps[0] * (np.array([self.speed, 0.0, 0.0]) - state.point_velocity(te))
        return te, far

    def newest_panels(self, state: BodyState) -> PanelSet:
        """Sub-rows of the newest panel at ``state``, from the trailing edge to the newest free wake
        row: M * N_s panels, sub-row-major (the one at the trailing edge first). At the start, when
        no row is free yet, the starting panel reaches dt (U e_x - V_B) downstream of the TE."""
        te, far = self.newest_edges(state)
        rows = te[None] + self.subrow_edges[:, None, None] * (far - te)[None]  # (M + 1, N_s + 1, 3), TE first
        corners = sheet_corners(rows[::-1]).reshape(-1, self.num_strips, 4, 3)[::-1]  # back to TE first
        return PanelSet.from_corners(corners.reshape(-1, 4, 3))

    # ---- phases ----------------------------------------------------------------------------------
    def _solve(self, state: BodyState):
        """Phases 1-3 at ``state``: pose, sources, Morino solve, loads. Returns (StepResult, frozen):
        the released wake's sheet of this step, which the roll-up re-uses (see :meth:`_convect`)."""
        n, t = self.n, state.t
        R, xp = state.rotation, state.pivot
        pb = self.panels_body
        c_a = pb.centroid @ R.T + xp
        n_a = pb.normal @ R.T
        onset = np.array([self.speed, 0.0, 0.0]) - state.point_velocity(c_a)  # U e_x - V_B
        sigma = -np.einsum("nk,nk->n", n_a, onset)  # n·(V_B - U e_x)
        t_phase = time.perf_counter()
        if not np.all(np.isfinite(self.wake.active_nodes)):
            raise SimulationDiverged(f"step {n} (t = {t:.6g} s): wake nodes are not finite; likely cause: a node "
                                     "ran away (raise the core radius or reduce the time step)")
        rhs = -self.system.source_potential(sigma)  # at the receivers (all panels, or half of a mirror)
        receivers = c_a[self.receivers]
        frozen = None
        if self.num_strips:
            if self._frozen[0] != n:  # built once a step, not once per strong-coupling trial
                self._frozen = (n, self.frozen_sheet())
            frozen = self._frozen[1]
            if frozen is not None:
                rhs -= self.wake_evaluator.potential(receivers, [frozen])
            # Influence of the newest panel's sub-rows, per strip: W_n on mu_K^n, V_n on mu_K^(n-1).
            te, far = self.newest_edges(state)
            W, V = self.kernels.linear_strip_potential(receivers, te, far, self.subrow_edges, eta=self.strip_merge)
            if self._mu_kutta_previous is not None:  # at the start the far edge carries no circulation
                rhs -= V @ self._mu_kutta_previous
            for jump, fraction in self._shed_steps:  # a jump of mu_K shed at its instant (_rate_jumps)
                rhs -= self._shed_step_potential(receivers, te, far, V, jump, fraction)
        t_solve = time.perf_counter()
        if self.num_strips:
            mu, mu_k = self.system.solve_kutta(rhs, W, self.upper, self.lower)
        else:
            mu, mu_k = self.system.solve(rhs), np.zeros(0)
        t_loads = time.perf_counter()
        if not np.all(np.isfinite(mu)):
            raise SimulationDiverged(f"step {n} (t = {t:.6g} s): the doublet solution is not finite; likely "
                                     "cause: a wake panel crossed the body (reduce the time step or raise the core radius)")
        steps = self.schedule.steps  # h_{n-1} = t_n - t_{n-1} and h_{n-2} for BDF2
        back, before = (steps[n - 1] if n else self.dt), (steps[n - 2] if n > 1 else None)
        if self._mu_restart is not None:  # the history restarted at a switch t_s (_rate_jumps)
            k, t_s = self._mu_restart
            if k == n:
                back, before = self.schedule.times[n] - t_s, None
            elif k == n - 1:
                before = self.schedule.times[n - 1] - t_s
        loads = self.loads(mu, onset, speed=self.speed, density=self.density, rotation=R, pivot=xp,
                           dmu_dt=backward_derivative(mu, self._mu_history, back, before))
        ph = self.phase_seconds
        ph["influence"] += t_solve - t_phase
        ph["solve"] += t_loads - t_solve
        ph["loads"] += time.perf_counter() - t_loads
        previous = np.zeros_like(mu_k) if self._mu_kutta_previous is None else self._mu_kutta_previous
        result = StepResult(state, mu, sigma, loads.cp, mu_k, previous, loads.force, loads.moment, loads)
        return result, frozen

    def _solve_coupled(self, t: float):
        """Phases 1-3 for an implicit pitch law: secant iteration on theta_n until the Newmark
        response to the moment M_theta(theta_n) reproduces theta_n (|d theta| below the law's
        tolerance). Each trial re-poses the body and re-solves with the same LU; the wake is fixed."""
        law = self.pitch_law
        tol = law.STRONG_TOLERANCE
        x0 = self.pitch_state.theta
        trial = law.trial(x0)
        result, sheet = self._solve(self.state_at(t, trial))
        g0 = law.response(result.loads.pitch_moment) - x0
        # The residual's slope changes little from step to step (it is set by the added inertia
        # over the structural one, -1 - I_a/I'), so the last step's secant slope makes the first
        # correction a Newton step: 3 trial solves a step instead of 5 on the light PPC wing.
        slope = self._coupling_slope
        # Physically the slope is at most about -1 (the added inertia only lowers it); a secant
        # taken from a near-tolerance pair could be noise, so anything else falls back to a
        # fixed-point step rather than a wild first trial.
        usable = slope is not None and math.isfinite(slope) and slope < -0.5
        x1, iterations = (x0 - g0 / slope if usable else x0 + g0), 1
        while abs(g0) >= tol:
            if iterations >= MAX_COUPLING_ITERATIONS:
                raise SimulationDiverged(
                    f"step {self.n} (t = {t:.6g} s): the strong pitch coupling did not converge in "
                    f"{MAX_COUPLING_ITERATIONS} trial solves (last |d theta| = {abs(g0):.3g} rad); likely cause: "
                    "a pitch response too fast for the time step (raise steps_per_period)")
            trial = law.trial(x1)
            result, sheet = self._solve(self.state_at(t, trial))
            g1 = law.response(result.loads.pitch_moment) - x1
            iterations += 1
            if abs(g1) < tol:
                g0 = g1
                break
            # Secant on the residual g(x) = N(M(x)) - x, nearly linear in x (docs/method.md §7).
            if g1 != g0 and x1 != x0:
                slope = (g1 - g0) / (x1 - x0)
                self._coupling_slope = slope
                x_next = x1 - g1 / slope
            else:
                x_next = x1 + g1
            x0, g0, x1 = x1, g1, x_next
        self.pitch_state = trial
        return result, sheet, iterations

    def _record(self, result: StepResult, iterations: int) -> None:
        """Phase 4: store the step in the history (the loads path is the only source of F, M)."""
        n, state, hist = self.n, result.state, self.history
        hist["t"][n], hist["h"][n], hist["hdot"][n] = state.t, state.h, state.hdot
        hist["theta"][n], hist["thetadot"][n], hist["thetaddot"][n] = state.theta, state.thetadot, state.thetaddot
        hist["alpha"][n] = state.angle_of_attack(self.speed)
        hist["force"][n], hist["moment"][n] = result.force, result.moment
        hist["pitch_moment"][n], hist["mu_kutta"][n] = result.loads.pitch_moment, result.mu_kutta
        hist["coupling_iterations"][n] = iterations
        self._mu_history = (self._mu_history + [result.mu])[-2:]
        self._mu_kutta_previous = result.mu_kutta
        self.last = result

    def record(self) -> StepRecord:
        """The public record of the last solved step (the wake as it was at its solve)."""
        r = self.last
        state = r.state
        R = state.rotation
        wake = self.wake
        return StepRecord(
            n=self.n, t=state.t, dt=float(self.schedule.steps[self.n]), state=state, body_nodes=state.to_frame_a(self.body.surface.nodes),
            mu=r.mu, sigma=r.sigma, cp=r.cp, normal=self.panels_body.normal @ R.T, area=self.panels_body.area,
            panel_force=r.loads.panel_force, force=r.force, moment=r.moment, pitch_moment=r.loads.pitch_moment,
            mu_kutta=r.mu_kutta, mu_kutta_previous=r.mu_kutta_previous, te_nodes=state.to_frame_a(self.te_body),
            wake_nodes=wake.active_nodes,
            wake_mu=wake.active_mu, wake_shed_time=wake.shed_time[: wake.num_rows],
        )

    def _convect(self, result: StepResult, frozen) -> np.ndarray:
        """Phase 5: move the free wake nodes with the t_n solution; return the trailing-edge nodes'
        velocity (their first move happens at the release)."""
        if not self.num_strips:
            return np.zeros((0, 3))
        nodes = self.wake.active_nodes
        if self.free_wake:
            state = result.state
            newest = self.newest_panels(state)  # the roll-up's sources only: built once, not per trial solve
            body = self.panels_body.moved(state.rotation, state.pivot)
            body_tree = self._body_tree.moved(body, state.rotation, state.pivot)
            newest_mu = (np.outer(self.weight_current, result.mu_kutta)
                         + np.outer(self.weight_previous, result.mu_kutta_previous))
            edges = self.subrow_edges  # s from the TE; the step profile's t = 1 - s runs from the far edge
            for jump, fraction in self._shed_steps:
                newest_mu = newest_mu + np.outer(step_profile(1.0 - edges[1:], 1.0 - edges[:-1], fraction), jump)
            newest_mu = newest_mu.ravel()
            shape = tuple(self.body.surface.shape)
            doublets = ([Sheet(body, result.mu, (shape,), body_tree),
                         Sheet(newest, newest_mu, ((len(self.weight_current), self.num_strips),))]
                        + ([frozen] if frozen is not None else []))
            # The TE nodes leave with the fluid velocity half-way along the newest panel (midpoint
            # rule for their first step), evaluated with the other free nodes in one call.
            te, far = self.newest_edges(state)
            points = np.concatenate([nodes, (0.5 * (te + far))[None]])  # (rows + 1, N_s + 1, 3)
            # The far wake's rows (oldest first) that no longer roll up are not receivers.
            frozen_rows = (int(np.count_nonzero(self.wake.travel[: nodes.shape[0]] >= self.free_wake_steps))
                           if self.free_wake_steps else 0)
            points = points[frozen_rows:]
            if self.mirror is not None:  # half the columns; the others are their images
                points = points[:, self.mirror.column_representatives]
            velocity = self.wake_evaluator.velocity(points.reshape(-1, 3), doublets, [Sheet(body, result.sigma, (shape,), body_tree)])
            velocity = velocity.reshape(points.shape)
            if self.mirror is not None:
                velocity = self.mirror.mirror_columns(velocity)
            if frozen_rows:
                velocity = np.concatenate([np.zeros((frozen_rows,) + velocity.shape[1:]), velocity])
            velocity[..., 0] += self.speed
            te_velocity = velocity[-1]
            velocity = velocity[:-1]
            if self.near_wake_steps:
                # The young sheet near the TE moves with the onset: its roll-up there is resolved
                # only down to U dt, and C_T drifted with ln dt while it was free (§5.3, §12.2).
                onset = np.array([self.speed, 0.0, 0.0])
                velocity[self.wake.travel[: velocity.shape[0]] < self.near_wake_steps] = onset
                te_velocity = np.broadcast_to(onset, te_velocity.shape).copy()
            self._check_velocity(np.concatenate([velocity.reshape(-1, 3), te_velocity]))
        else:
            velocity = np.broadcast_to(np.array([self.speed, 0.0, 0.0]), nodes.shape)
            te_velocity = np.broadcast_to(np.array([self.speed, 0.0, 0.0]), (self.num_strips + 1, 3))
        n, steps = self.n, self.schedule.steps
        self.wake.convect(velocity, steps[n], steps[n - 1] if n else None, steps[n] / self.dt)
        return te_velocity

    def _advance(self, result: StepResult, te_velocity: np.ndarray) -> None:
        """Phases 6-7: the pitch law to t_{n+1} with M_theta(t_n), then release the newest panel."""
        t, h = result.state.t, self.schedule.steps[self.n]
        try:
            self.pitch_state = self.pitch_law.advance(t + h, result.loads.pitch_moment)
        except PitchDiverged as exc:
            raise SimulationDiverged(f"step {self.n} (t = {t:.6g} s): {exc}") from None
        if self.num_strips:
            te = result.state.to_frame_a(self.te_body)
            self.wake.release(te + h * te_velocity, te_velocity, result.mu_kutta, t, steps=self._shed_steps,
                              travel=h / self.dt)
        if not np.all(np.isfinite(self.wake.active_nodes)):
            raise SimulationDiverged(f"step {self.n} (t = {t:.6g} s): wake nodes are not finite after convection")

    def step(self) -> StepResult:
        """Advance one time step (solve at t_n, record, observe, convect, advance, shed)."""
        if not self.proceed:
            raise RuntimeError("the simulation has run all its steps")
        t_start = time.perf_counter()
        t = self.schedule.times[self.n]
        self._rate_jumps()
        if self.pitch_law.implicit and self.n > 0 and self.motion is None:
            result, sheet, iterations = self._solve_coupled(t)
        else:
            (result, sheet), iterations = self._solve(self.state_at(t)), 1
        self._record(result, iterations)
        t_observe = time.perf_counter()
        if self.observers:
            record = self.record()
            for observer in self.observers:
                observer(record)
        t_roll = time.perf_counter()  # output time is the observers', not the solver's
        te_velocity = self._convect(result, sheet)
        self._advance(result, te_velocity)
        now = time.perf_counter()
        self.phase_seconds["rollup"] += now - t_roll
        self.step_seconds[self.n] = now - t_start - (t_roll - t_observe)
        self.n += 1
        if self.n % self.steps_per_period == 0:
            self._check_periodicity()
        return self.last

    def run(self, progress=None) -> None:
        """Run the remaining steps; ``progress(n_done, n_total)`` is called after each one."""
        while self.proceed:
            self.step()
            if progress is not None:
                progress(self.n, self.num_steps)

    # ---- checkpoints -----------------------------------------------------------------------------
    def _fingerprint(self) -> dict:
        """What a checkpoint must match: the format, the tbem version, the case, the body's panels,
        the heave samples, the step count, the kernels and the wake evaluation (a checkpoint
        restores only into a simulation that would take the same steps). A ``motion`` override is
        a callable: only whether there is one is checked."""
        from tbem._version import __version__
        from tbem.kernels.backend import current_arch

        def digest(*arrays) -> str:
            h = hashlib.sha256()
            for a in arrays:
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
            return h.hexdigest()

        heave = self.heave
        samples = (heave.times, heave.heights) if hasattr(heave, "times") else ()
        evaluator = self.wake_evaluator
        return {"format": list(CHECKPOINT_FORMAT), "tbem_version": __version__,
                "case": json.dumps(self.case.to_dict(), sort_keys=True),
                "body_sha256": digest(self.panels_body.corners), "heave_sha256": digest(*samples),
                "num_steps": int(self.num_steps), "motion": self.motion is not None,
                "kernels": f"{self.kernels.__name__} {current_arch() or 'numpy'}",
                "wake_evaluation": f"{type(evaluator).__name__} {getattr(evaluator, 'name', '')} "
                                   f"strip_merge={self.strip_merge!r}"}

    def checkpoint(self) -> bytes:
        """The state of the time loop between two steps, as bytes: two pickles, the fingerprint
        (:func:`checkpoint_fingerprint`) and then the state (write them with
        :func:`tbem.io.atomic.atomic_path`).

        :meth:`restore` on a fresh Simulation of the same case (and body) continues from it, and
        the steps that follow are bitwise those of the uninterrupted run (tests/test_checkpoint.py).
        The observers are not included: their owner saves theirs (:func:`tbem.io.run_output.run_case`).
        """
        state = {
            "attributes": {name: getattr(self, name) for name in _STEP_STATE},
            "wake": dict(vars(self.wake)),
            "pitch_law": {k: v for k, v in vars(self.pitch_law).items() if k != "heave"},
            "evaluator_calls": dict(getattr(self.wake_evaluator, "calls", None) or {}),
        }
        return (pickle.dumps(self._fingerprint(), protocol=pickle.HIGHEST_PROTOCOL)
                + pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))

    def check_checkpoint(self, data: bytes) -> None:
        """Raise :class:`CheckpointMismatch`, naming what differs, unless ``data`` is a checkpoint
        of this simulation (only its fingerprint is read)."""
        saved = checkpoint_fingerprint(data)
        mine = self._fingerprint()
        differ = [key for key in mine if saved.get(key) != mine[key]]
        if differ:
            raise CheckpointMismatch("the checkpoint belongs to another simulation: its "
                                     + ", ".join(f"{key} ({saved.get(key)!r}, here {mine[key]!r})"
                                                 if key in ("tbem_version", "num_steps", "format", "kernels",
                                                            "wake_evaluation") else key
                                                 for key in differ) + " differ")

    def restore(self, data: bytes) -> None:
        """Continue from :meth:`checkpoint`'s ``data``, on a Simulation that has not stepped yet.

        Raises
        ------
        CheckpointMismatch
            If ``data`` is not a checkpoint of this simulation (:meth:`check_checkpoint`), or is
            damaged; nothing is changed then.

        Notes
        -----
        The bytes are unpickled: read checkpoints only from the run folders you wrote.
        """
        if self.n != 0:
            raise RuntimeError(f"restore needs a simulation that has not stepped yet (this one is at step {self.n})")
        self.check_checkpoint(data)
        stream = io.BytesIO(data)
        try:
            pickle.load(stream)
            state = pickle.load(stream)
            attributes, wake, law, calls = (state["attributes"], state["wake"], state["pitch_law"],
                                            state["evaluator_calls"])
        except Exception as exc:  # a damaged payload behind a good fingerprint
            raise CheckpointMismatch(f"a damaged tbem checkpoint ({type(exc).__name__}: {exc})") from None
        for name, value in attributes.items():
            setattr(self, name, value)
        vars(self.wake).update(wake)
        vars(self.pitch_law).update(law)
        live = getattr(self.wake_evaluator, "calls", None)
        if live is not None:
            live.clear()
            live.update(calls)
        self._frozen = (-1, None)
        self.resumed_from_step = self.n

    # ---- checks ----------------------------------------------------------------------------------
    def period_thrusts(self) -> np.ndarray:
        """Mean thrust of each completed period (time means, :meth:`tbem.schedule.TimeSchedule.period_mean`). [N]"""
        nsp = self.steps_per_period
        done = self.n // nsp
        thrust = step_thrust(self.history)
        if self.schedule.uniform:
            return thrust[: done * nsp].reshape(done, nsp).mean(axis=1)
        return np.array([self.schedule.period_mean(thrust, p * nsp, (p + 1) * nsp) for p in range(done)])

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
            t = self.n // self.steps_per_period * self.period
            raise SimulationDiverged(
                f"step {self.n} (t = {t:.6g} s): the period-to-period change of the mean thrust grew for three "
                f"periods to {100 * change[-1]:.1f}%; likely cause: a numerical instability of the wake "
                "(raise core_radius or steps_per_period)"
            )

    def _check_velocity(self, velocity) -> None:
        n, t = self.n, float(self.schedule.times[self.n])
        scale = self.speed + 2.0 * math.pi * self.frequency * (self.case.heave.amplitude + self.body.reference_length)
        umax = float(np.max(np.linalg.norm(velocity.reshape(-1, 3), axis=1))) if velocity.size else 0.0
        if not math.isfinite(umax) or umax > 20.0 * scale:
            raise SimulationDiverged(
                f"step {n} (t = {t:.6g} s): a wake node moves at {umax:.3g} m/s (> 20 x the body speed scale "
                f"{scale:.3g} m/s); likely cause: the vortex core radius ({self.core.radius:g} m) is too small "
                "for the panel size, or the time step too large"
            )
