"""Pitch laws: how theta(t) is decided, step by step (paper §2.1-§2.3; docs/method.md §7-§8).

Every law is one class with one interface, so neither the solver nor the outputs need to know
which one runs. A law declares:

* its case-file keys (``config_keys``), their checks and defaults (``resolve(config) -> dict``:
  the defaults to fill, so that outputs record the values used; it never mutates the config);
* ``actuated``: whether a machine drives the pitch (True: the input power is the hydrodynamic
  -(F_y hdot + M_theta thetadot)) or the pitch is free (False: only the heave is actuated, and
  the input power is -F_y hdot);
* the time stepping: ``prepare(dt, added_inertia)``, ``initial(t0)`` and
  ``advance(t_next, M_theta(t_n))``; a law whose state at t_n depends on the moment at t_n
  (``implicit = True``, the strongly coupled passive law) also gives ``trial(theta)`` and
  ``response(moment)``, and the solver iterates the two to convergence within the step;
* the jumps of its rate, if it has any: ``rate_jumps(t_start, t_end)`` (:class:`RateJump`; the
  solver counts their impulses instead of differencing them, docs/method.md §8.2);
* its outputs: ``describe()``, ``summary_fields(...)``, ``history_variables(...)`` and
  ``warnings(case)``.

Laws register themselves in :data:`PITCH_LAWS` by name. This module sits below
:mod:`tbem.config` (it never imports it; a case reaches it only through ``from_case``).
Angles in radians, moments in N m, SI throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tbem.accuracy import ACTIVE_LAW_TIME_STEP
from tbem.newmark import Newmark, OscillatorState
from tbem.schedule import REFINEMENTS
from tbem.timediff import backward_derivative
from tbem.validation import InputError, require_choice, require_positive, require_real

PITCH_LAWS: dict[str, type] = {}
#: Samples of a step's interval in which the active law looks for its switches.
JUMP_SAMPLES = 8


def register(cls):
    """Class decorator adding a law to :data:`PITCH_LAWS` under ``cls.name``."""
    PITCH_LAWS[cls.name] = cls
    return cls


@dataclass(frozen=True)
class PitchState:
    """theta [rad] (nose up), thetadot [rad/s], thetaddot [rad/s²]."""

    theta: float
    thetadot: float
    thetaddot: float


@dataclass(frozen=True)
class RateJump:
    """A jump of the pitch rate at time t [s]: thetadot goes from ``before`` to ``after`` [rad/s]."""

    t: float
    before: float
    after: float

    @property
    def size(self) -> float:
        """thetadot(t+) - thetadot(t-). [rad/s]"""
        return self.after - self.before

    @property
    def mean_rate(self) -> float:
        """(thetadot(t-) + thetadot(t+)) / 2, the rate an impulsive moment works against: the limit
        of a smoothed jump, since the work of -I theta'' over it is I [thetadot²] / 2. [rad/s]"""
        return 0.5 * (self.after + self.before)


class PitchDiverged(RuntimeError):
    """The pitch response ran away."""


class PitchLaw:
    """Base class: prescribed laws override :meth:`at`; dynamic ones override :meth:`advance`."""

    name = "base"
    config_keys: tuple[str, ...] = ()
    #: A minimal ``[pitch]`` table that runs this law (documentation and the registry's tests).
    example: dict = {}
    actuated = True
    implicit = False

    @classmethod
    def resolve(cls, config) -> dict:
        """Check the law's keys of a PitchConfig (raise InputError naming the bad one) and return
        the defaults of the keys that were not given, {key: value}."""
        return {}

    @classmethod
    def validate_case(cls, case) -> None:
        """Checks that need the whole case (e.g. a shell thinner than the section)."""

    @classmethod
    def steps_for_dwell(cls, case, steps: int) -> int | None:
        """Steps a period that give the law's shortest feature ``steps`` steps
        (``numerics.dwell_steps``); None: the law has none."""
        return None

    @classmethod
    def refinement_for_dwell(cls, case, steps: int) -> int | None:
        """The numerics.dwell_refinement that gives the law's shortest feature ``steps`` steps at the
        case's steps a period (tbem.schedule); None: the law has none."""
        return None

    @classmethod
    def from_case(cls, case, heave) -> "PitchLaw":  # pragma: no cover - abstract
        raise NotImplementedError

    def prepare(self, dt: float, added_inertia) -> None:
        """Receive the time step [s] and a callable giving the BEM added inertia [kg m²]."""
        self.dt = dt

    def at(self, t: float) -> PitchState:  # pragma: no cover - abstract
        raise NotImplementedError

    def initial(self, t0: float) -> PitchState:
        """State at the start."""
        return self.at(t0)

    def advance(self, t_next: float, moment: float) -> PitchState:
        """State at t_next (a predictor for implicit laws); ``moment`` is M_theta(t_n)."""
        return self.at(t_next)

    def rate_jumps(self, t_start: float, t_end: float) -> list[RateJump]:
        """The jumps of thetadot in (t_start, t_end] [s], oldest first; none for a law whose rate is
        continuous. The solver counts their impulsive loads exactly instead of differencing them
        (docs/method.md §8.2)."""
        return []

    def dwells(self, period: float, per_period: int) -> list[tuple[float, float]]:
        """The short features of the law in [0, period) [s] around which numerics.dwell_refinement
        shortens the steps (tbem.schedule); none by default."""
        return []

    # ---- outputs -------------------------------------------------------------------------------
    @property
    def power_definition(self) -> str:
        """What the summary's eta is on."""
        if self.actuated:
            return "hydrodynamic power -(F_y hdot + M_theta thetadot)"
        return f"heave power -F_y hdot (pitch law {self.name!r} is not actuated)"

    def describe(self) -> dict:
        """Parameters recorded in the outputs."""
        return {"law": self.name}

    def summary_fields(self, history: dict, last: slice, *, case, added_inertia: float) -> dict:
        """Law-specific figures over the averaged period ``last`` of the history."""
        return {}

    def history_variables(self, history: dict) -> dict:
        """Extra time series for history.nc: {name: (values, units, long name)}."""
        return {}

    @classmethod
    def warnings(cls, case) -> list[str]:
        """Known accuracy limits of this law at the case's numerics."""
        return []


@register
class HarmonicPitchLaw(PitchLaw):
    """theta = theta0 sin(omega t + psi) (paper §2.1); psi = +90 deg leads the heave (feathering)."""

    name = "harmonic"
    config_keys = ("amplitude_deg", "phase_deg")
    example = {"law": "harmonic", "amplitude_deg": 30.0, "phase_deg": 90.0}

    @classmethod
    def resolve(cls, config) -> dict:
        amplitude = 30.0 if config.amplitude_deg is None else config.amplitude_deg
        phase = 90.0 if config.phase_deg is None else config.phase_deg
        require_real("pitch.amplitude_deg", amplitude, minimum=0.0, maximum=80.0, unit="deg")
        require_real("pitch.phase_deg", phase, minimum=-360.0, maximum=360.0, unit="deg")
        return {"amplitude_deg": amplitude, "phase_deg": phase}

    @classmethod
    def from_case(cls, case, heave) -> "HarmonicPitchLaw":
        p = case.pitch
        return cls(math.radians(p.amplitude_deg), math.radians(p.phase_deg), case.frequency)

    def __init__(self, amplitude: float, phase: float, frequency: float) -> None:
        self.amplitude, self.phase, self.omega = amplitude, phase, 2.0 * math.pi * frequency

    def at(self, t: float) -> PitchState:
        a = self.omega * t + self.phase
        w = self.omega
        return PitchState(self.amplitude * math.sin(a), self.amplitude * w * math.cos(a),
                          -self.amplitude * w * w * math.sin(a))

    def describe(self) -> dict:
        return {"law": self.name, "amplitude_rad": self.amplitude, "phase_rad": self.phase}


def smooth_ramp(u: float, width: float) -> tuple[float, float, float]:
    """max(0, u) smoothed over |u| < width, with its first two derivatives (docs/method.md §8.2).

    S(u) = 0 for u <= -width and u for u >= width; in between S'' is the bump
    (15 / 16 width) (1 - (u / width)²)², so S is C² (its third derivative is continuous too),
    S >= max(0, u), S(u) - S(-u) = u and S(0) = 5 width / 32. width = 0 gives max(0, u) itself.

    Returns
    -------
    (S, S', S'') : tuple of float
        In the units of u, 1 and 1 / (units of u).
    """
    if width <= 0.0 or u >= width:
        return (u, 1.0, 0.0) if u > 0.0 else (0.0, 0.0, 0.0)
    if u <= -width:
        return 0.0, 0.0, 0.0
    v = u / width
    v2 = v * v
    value = width * (0.5 * (v + 1.0) + 15.0 / 16.0 * (v2 / 2.0 - v2 * v2 / 6.0 + v2**3 / 30.0 - 11.0 / 30.0))
    slope = 0.5 + 15.0 / 16.0 * v * (1.0 - 2.0 * v2 / 3.0 + v2 * v2 / 5.0)
    curvature = 15.0 / (16.0 * width) * (1.0 - v2) ** 2
    return value, slope, curvature


@register
class ActivePitchLaw(PitchLaw):
    """Active pitch control, paper eqs. 6-8 (docs/method.md §8).

    ``variant="seed"`` (default, the paper literally): theta = atan(w hdot / U) with the smallest
    w in [0, 1] such that A >= (1 - w) atan(|hdot| / U); so theta = 0 while the inflow angle
    beta = atan(|hdot|/U) <= A, and w = 1 - A / beta above. Because eq. 7 is the small-angle
    form, |alpha| = A is reached only at the switching instants and dips below A mid-stroke.
    ``variant="exact"`` holds |alpha| = A whenever beta > A: theta = sgn(hdot) (beta - A).

    Both are written with the ramp max(0, beta - A): w = max(0, beta - A) / beta (seed) and
    theta = sgn(hdot) max(0, beta - A) (exact). ``switch_width`` delta > 0 replaces the ramp by
    :func:`smooth_ramp` over |beta - A| < delta, so that thetadot is C¹ instead of jumping at the
    switch (the pitch moment then has no impulse there, §8.2, §12.4); |alpha| <= A still holds and
    delta = 0 (the default) is the literal law.

    Rates are analytic (x = hdot/U): beta' = s x'/(1 + x²), beta'' = s [x''/(1 + x²) - 2 x x'²/(1 + x²)²]
    with s = sgn(x); with the ramp S(u), u = beta - A, the seed law has w = S/beta,
    w' = beta' (S'/beta - S/beta²), w'' = beta'' (S'/beta - S/beta²) + beta'² (S''/beta - 2 S'/beta² + 2 S/beta³),
    g = w x and theta = atan(g). With delta = 0, theta is continuous at the switch and thetadot jumps.
    """

    name = "active"
    VARIANTS = ("seed", "exact")
    config_keys = ("a_max_deg", "variant", "switch_width_deg")
    example = {"law": "active", "a_max_deg": 7.0}

    @classmethod
    def resolve(cls, config) -> dict:
        if config.a_max_deg is None:
            raise InputError("pitch law 'active' needs 'a_max_deg', the target angle of attack A in (0, 90) deg")
        require_real("pitch.a_max_deg", config.a_max_deg, minimum=0.0, maximum=90.0, include_minimum=False,
                     include_maximum=False, unit="deg")
        variant = "seed" if config.variant is None else config.variant
        require_choice("pitch.variant", variant, cls.VARIANTS)
        width = 0.0 if config.switch_width_deg is None else config.switch_width_deg
        # The ramp starts at beta = A - delta: delta < A / 2 keeps it clear of beta = 0 (where sgn(hdot)
        # flips) and keeps w <= 1.
        require_real("pitch.switch_width_deg", width, minimum=0.0, maximum=0.5 * config.a_max_deg,
                     include_maximum=False, unit="deg")
        return {"variant": variant, "switch_width_deg": width}

    @classmethod
    def from_case(cls, case, heave) -> "ActivePitchLaw":
        p = case.pitch
        return cls(math.radians(p.a_max_deg), heave, case.flow.speed, p.variant,
                   math.radians(p.switch_width_deg or 0.0))

    def __init__(self, a_max: float, heave, speed: float, variant: str = "seed", switch_width: float = 0.0) -> None:
        if variant not in self.VARIANTS:
            raise ValueError(f"variant = {variant!r} is unknown: choose one of {list(self.VARIANTS)}")
        if not 0.0 <= switch_width < 0.5 * a_max:
            raise ValueError(f"switch_width = {switch_width!r} rad must lie in [0, a_max / 2 = {0.5 * a_max!r})")
        self.a_max, self.heave, self.speed, self.variant = a_max, heave, speed, variant
        self.switch_width = switch_width

    def at(self, t: float) -> PitchState:
        _, hd, hdd, hddd = self.heave.derivatives(t)
        U, A = self.speed, self.a_max
        x, xd, xdd = hd / U, hdd / U, hddd / U
        beta = math.atan(abs(x))
        ramp, ramp_d, ramp_dd = smooth_ramp(beta - A, self.switch_width)
        if ramp == 0.0 and ramp_d == 0.0:
            return PitchState(0.0, 0.0, 0.0)
        s = 1.0 if x > 0 else -1.0
        q = 1.0 + x * x
        bd = s * xd / q
        bdd = s * (xdd / q - 2.0 * x * xd * xd / (q * q))
        if self.variant == "exact":
            return PitchState(s * ramp, s * ramp_d * bd, s * (ramp_dd * bd * bd + ramp_d * bdd))
        first = ramp_d / beta - ramp / beta**2
        w = ramp / beta
        wd = bd * first
        wdd = bdd * first + bd * bd * (ramp_dd / beta - 2.0 * ramp_d / beta**2 + 2.0 * ramp / beta**3)
        g = w * x
        gd = wd * x + w * xd
        gdd = wdd * x + 2.0 * wd * xd + w * xdd
        r = 1.0 + g * g
        return PitchState(math.atan(g), gd / r, gdd / r - 2.0 * g * gd * gd / (r * r))

    def rate_jumps(self, t_start: float, t_end: float) -> list[RateJump]:
        """The switches in (t_start, t_end] [s] where beta crosses A, with thetadot on either side;
        none with a smoothed switch (``switch_width`` > 0), whose rate is C¹."""
        if self.switch_width > 0.0 or t_end <= t_start:
            return []
        eps = 1e-9 * (t_end - t_start)
        jumps = [RateJump(t_s, self.at(t_s - eps).thetadot, self.at(t_s + eps).thetadot)
                 for t_s in self._crossings(t_start, t_end, self.speed * math.tan(self.a_max))]
        return [j for j in jumps if j.size != 0.0]

    def _crossings(self, t_start: float, t_end: float, level: float) -> list[float]:
        """The instants in (t_start, t_end] [s] where |hdot| crosses ``level`` [m/s]."""
        # beta - A changes sign at a switch: |hdot| - U tan A, sampled finely enough that two
        # switches (the dwell near a heave extreme can be shorter than a step) are not missed.
        def f(t):
            return abs(self.heave.derivatives(t)[1]) - level

        times = np.linspace(t_start, t_end, JUMP_SAMPLES + 1)
        values = [f(t) for t in times]
        out = []
        for a, b, fa, fb in zip(times[:-1], times[1:], values[:-1], values[1:]):
            if fb == 0.0 or (fa > 0.0) != (fb > 0.0) and fa != 0.0:
                from scipy.optimize import brentq  # here, not at import: scipy.optimize costs 0.35 s a process

                out.append(b if fb == 0.0 else brentq(f, a, b, xtol=1e-14 * max(1.0, abs(b)),
                                                      rtol=4 * np.finfo(float).eps))
        return out

    def dwells(self, period: float, per_period: int) -> list[tuple[float, float]]:
        """The intervals in [0, period) [s] where beta <= A + delta: the dwell at theta = 0 and, with
        a smoothed switch, its ramps (where theta changes fastest). Searched base step by base step
        (``period / per_period``), as the solver searches for its switches."""
        dt = period / per_period
        level = self.speed * math.tan(self.a_max + self.switch_width)
        times = [t for k in range(per_period) for t in self._crossings(k * dt, (k + 1) * dt, level)]
        return [(a, b) for a, b in zip(times[:-1], times[1:])
                if abs(self.heave.derivatives(0.5 * (a + b))[1]) < level]

    def describe(self) -> dict:
        return {"law": self.name, "a_max_rad": self.a_max, "variant": self.variant,
                "switch_width_rad": self.switch_width}

    @classmethod
    def dwell_fraction(cls, case) -> float | None:
        """Fraction of a period that the law holds theta = 0 at each heave extreme, where
        |hdot| <= U tan A: for h = h0 sin(2 pi f t), asin(U tan A / (2 pi f h0)) / pi, which is
        asin(tan A / (pi St)) / pi (0.5 where |hdot| never exceeds U tan A). None for a heave
        series, whose dwells the case alone does not give."""
        h = case.heave
        if h.series is not None:
            return None
        ratio = (case.flow.speed * math.tan(math.radians(case.pitch.a_max_deg))
                 / (2.0 * math.pi * h.frequency_for(case.flow.speed) * h.amplitude))
        return math.asin(min(ratio, 1.0)) / math.pi

    @classmethod
    def steps_for_dwell(cls, case, steps: int) -> int | None:
        """The steps a period, a multiple of 8, across whose dwell at theta = 0 (:meth:`dwell_fraction`)
        fall ``steps`` steps; None for a heave series or a law that never leaves the dwell."""
        dwell = cls.dwell_fraction(case)
        if dwell is None or dwell >= 0.5 or dwell <= 0.0:
            return None
        return 8 * math.ceil(steps / dwell / 8)

    @classmethod
    def refinement_for_dwell(cls, case, steps: int) -> int | None:
        """The smallest numerics.dwell_refinement (a power of 2) across whose dwell, at the case's
        steps a period, fall ``steps`` steps (the largest, 16, where none is enough); None for a heave
        series or a law that never leaves the dwell."""
        dwell = cls.dwell_fraction(case)
        if dwell is None or dwell >= 0.5 or dwell <= 0.0:
            return None
        base = dwell * case.numerics.steps_per_period
        return next((m for m in REFINEMENTS if base * m >= steps), REFINEMENTS[-1])

    @classmethod
    def warnings(cls, case) -> list[str]:
        from tbem.accuracy import ACTIVE_LAW_DWELL_STEPS, ACTIVE_LAW_SHORT_DWELL, ACTIVE_LAW_STEPS

        steps = case.numerics.steps_per_period
        dwell = cls.dwell_fraction(case)
        if dwell is None:  # a heave series: the rule of the paper's case
            if steps >= ACTIVE_LAW_STEPS:
                return []
            return [f"active pitch at {steps} steps a period: the law's short dwell at theta = 0 near the heave "
                    f"extremes (4% of a period at A = 7 deg, St 0.3) is barely resolved, so C_T and eta are not yet "
                    f"converged in the time step (measured {ACTIVE_LAW_TIME_STEP.quote()}); use >= "
                    f"{ACTIVE_LAW_STEPS} steps a period"]
        refinement = case.numerics.dwell_refinement or 1  # the dwell's steps are this much shorter (tbem.schedule)
        across = dwell * steps * refinement
        if across >= ACTIVE_LAW_DWELL_STEPS or dwell >= 0.5:
            return []
        needed = cls.steps_for_dwell(case, ACTIVE_LAW_DWELL_STEPS)
        split = cls.refinement_for_dwell(case, ACTIVE_LAW_DWELL_STEPS)
        where = f"{steps} steps a period" + (f" (dwell_refinement {refinement})" if refinement > 1 else "")
        advice = f"use >= {needed} steps a period (or numerics.dwell_steps = {ACTIVE_LAW_DWELL_STEPS})"
        if split is not None and split > refinement:
            advice += f", or numerics.dwell_refinement = {split}, which shortens the steps only near the dwells"
        return [f"active pitch at {where}: the law's dwell at theta = 0 near each heave extreme "
                f"lasts {100 * dwell:.2g}% of a period here (asin(tan A / (pi St)) / pi), {across:.2g} steps, and C_T "
                f"and eta converge in the time step only once it spans about {ACTIVE_LAW_DWELL_STEPS} (measured "
                f"{ACTIVE_LAW_TIME_STEP.quote()}, and {ACTIVE_LAW_SHORT_DWELL.quote()}); {advice}"]


def strip_pitch_damping(density: float, speed: float, chord: float, span: float, pitch_axis: float) -> float:
    """Quasi-steady 2-D pitch damping of a thin section, times the span. [N m s/rad]

    Theodorsen's moment about the axis at x_p = (1 + a) b from the leading edge (b = c/2), with
    C(k) = 1, holds the rate term -c_a thetadot with

        c_a = pi rho b³ U (1/2 - a) (-2a) s,

    the non-circulatory -pi rho b³ U (1/2 - a) plus the circulatory 2 pi rho U b³ (a + 1/2)(1/2 - a)
    [Theodorsen 1935; Bisplinghoff, Ashley & Halfman 1955, §5-6]. At the quarter chord (a = -1/2)
    it is pi rho b³ U s, the damping that §11.3 checks against the BEM. Axes aft of mid-chord give
    a negative quasi-steady value; the estimate is then 0.

    Parameters
    ----------
    density, speed : float
        rho [kg/m³] and U [m/s].
    chord, span : float
        c and s [m].
    pitch_axis : float
        x_p / c from the leading edge [-].
    """
    b = 0.5 * chord
    a = 2.0 * pitch_axis - 1.0
    return max(0.0, math.pi * density * b**3 * speed * (0.5 - a) * (-2.0 * a) * span)


@register
class PassivePitchLaw(PitchLaw):
    """Spring-damper pitch about the pitch axis, I theta'' + C theta' + K theta = M_theta (paper eq. 4).

    Newmark-beta (1/4, 1/2); theta(0) = thetadot(0) = 0. Couplings with the BEM (docs/method.md §7):

    * ``"strong"`` (default): within each step the solver iterates theta_{n+1} (secant on the
      residual of the Newmark update under the moment M_{n+1}(theta_{n+1})) until
      |d theta| < ``STRONG_TOLERANCE``; the moment and the motion are then consistent in time,
      so the response converges at the order of the BEM's own time differences;
    * ``"added-inertia"``: staggered (remedy A), I' = I + I_a^, C' = C + C_a^ and the load
      L_n = M_n + I_a^ theta''*_n + C_a^ thetadot_n, extrapolated to R_{n+1} = 2 L_n - L_{n-1};
      theta''*_n is differenced like the BEM's dmu/dt (:func:`tbem.timediff.backward_derivative`),
      C_a^ is the strip-theory pitch damping (:func:`strip_pitch_damping`). Moving the added
      inertia and damping to the structural side leaves a load that hardly depends on theta, so
      its extrapolation is stable and the scheme second order in dt (docs/method.md §7.4);
    * ``"explicit"`` (the paper's staggered scheme): I' = I, R_{n+1} = M_n. Its parasitic mode is
      unstable once the added inertia exceeds (sqrt(5) - 1) I = 1.236 I: for any realistic
      aluminium shell in water.

    A response beyond 90 deg raises :class:`PitchDiverged`, naming the stable option.
    """

    name = "passive"
    actuated = False
    COUPLINGS = ("strong", "added-inertia", "explicit")
    #: Convergence of the strong coupling's iteration on theta_{n+1}. [rad]
    STRONG_TOLERANCE = 1e-10
    config_keys = ("stiffness", "stiffness_over_density", "damping_ratio", "inertia", "shell_thickness",
                   "shell_density", "coupling")
    example = {"law": "passive", "stiffness_over_density": 4.0}

    @classmethod
    def resolve(cls, config) -> dict:
        if (config.stiffness is None) == (config.stiffness_over_density is None):
            raise InputError("pitch law 'passive' needs exactly one of 'stiffness' K [N m/rad] and "
                             "'stiffness_over_density' K/rho [m^5/(s^2 rad)]")
        if config.stiffness is not None:
            require_positive("pitch.stiffness", config.stiffness, unit="N m/rad")
        else:
            require_positive("pitch.stiffness_over_density", config.stiffness_over_density, unit="m^5/(s^2 rad)")
        damping_ratio = 1.0 if config.damping_ratio is None else config.damping_ratio
        require_real("pitch.damping_ratio", damping_ratio, minimum=0.0, unit="-")
        if config.inertia is not None and (config.shell_thickness is not None or config.shell_density is not None):
            raise InputError("pitch law 'passive' takes 'inertia' or a shell ('shell_thickness', 'shell_density'), not both")
        if config.inertia is not None:
            require_positive("pitch.inertia", config.inertia, unit="kg m^2")
        if config.shell_thickness is not None:
            require_positive("pitch.shell_thickness", config.shell_thickness, unit="m")
        if config.shell_density is not None:
            require_positive("pitch.shell_density", config.shell_density, unit="kg/m^3")
        coupling = "strong" if config.coupling is None else config.coupling
        require_choice("pitch.coupling", coupling, cls.COUPLINGS)
        return {"damping_ratio": damping_ratio, "coupling": coupling}

    @classmethod
    def validate_case(cls, case) -> None:
        cls.structure(case)  # a shell of t_sh >= half the section thickness is an InputError

    @staticmethod
    def structure(case):
        """(I [kg m²], shell properties or None) of a case: the given inertia or the shell's."""
        from tbem.structure import ALUMINIUM_DENSITY, shell_properties

        p, w = case.pitch, case.wing
        if p.inertia is not None:
            return p.inertia, None
        thickness = 0.01 * w.chord if p.shell_thickness is None else p.shell_thickness
        shell = shell_properties(w.section, w.chord, w.span, thickness, w.pitch_axis,
                                 ALUMINIUM_DENSITY if p.shell_density is None else p.shell_density)
        return shell.inertia, shell

    @classmethod
    def from_case(cls, case, heave) -> "PassivePitchLaw":
        p = case.pitch
        stiffness = p.stiffness if p.stiffness is not None else p.stiffness_over_density * case.flow.density
        inertia, shell = cls.structure(case)
        damping = 2.0 * p.damping_ratio * math.sqrt(inertia * stiffness)  # paper eq. 5, structural inertia
        law = cls(stiffness, damping, inertia, p.coupling,
                  added_damping=strip_pitch_damping(case.flow.density, case.flow.speed, case.wing.chord,
                                                    case.wing.span, case.wing.pitch_axis))
        law.shell = shell
        law.reference = {"density": case.flow.density, "speed": case.flow.speed, "chord": case.wing.chord,
                         "span": case.wing.span, "frequency": case.frequency}
        return law

    def __init__(self, stiffness: float, damping: float, inertia: float, coupling: str = "strong",
                 added_damping: float = 0.0) -> None:
        if coupling not in self.COUPLINGS:
            raise ValueError(f"coupling = {coupling!r} is unknown: choose one of {list(self.COUPLINGS)}")
        if not (np.isfinite(added_damping) and added_damping >= 0.0):
            raise ValueError(f"added_damping = {added_damping!r} must be finite and >= 0 [N m s/rad]")
        self.stiffness, self.damping, self.inertia, self.coupling = stiffness, damping, inertia, coupling
        self.implicit = coupling == "strong"
        self.added_inertia_estimate = 0.0
        # C_a^: used only by the added-inertia coupling, which moves it to the structural side.
        self.added_damping_estimate = float(added_damping) if coupling == "added-inertia" else 0.0
        self.shell = None
        self.reference = None
        self.iterations: list[int] = []  # strong coupling: iterations per step
        self._thetadots: list[float] = []

    def prepare(self, dt: float, added_inertia) -> None:
        self.dt = dt
        if self.coupling == "added-inertia":
            self.added_inertia_estimate = float(added_inertia())
        self.newmark = Newmark(self.inertia + self.added_inertia_estimate,
                               self.damping + self.added_damping_estimate, self.stiffness, dt)
        # The first moment carries no added-mass reaction (the BEM starts with dmu/dt = 0), so the
        # initial acceleration of the strong coupling is taken with the fluid's added inertia.
        self._start = Newmark(self.inertia + float(added_inertia()), self.damping, self.stiffness, dt) \
            if self.coupling == "strong" else self.newmark

    def initial(self, t0: float) -> PitchState:
        self.state = OscillatorState(0.0, 0.0, 0.0)  # theta(0) = thetadot(0) = 0; a_0 follows the first moment
        self._started = False
        self._thetadots = [0.0]
        self._last_load = None  # the added-inertia coupling's L_{n-1}
        self._committed: list[float] = []  # the strong coupling's last committed thetas, oldest first
        return PitchState(0.0, 0.0, 0.0)

    def _check(self, theta: float, t: float) -> None:
        if not np.isfinite(theta) or abs(theta) > math.pi / 2:
            hint = (" The explicit coupling is unstable when the added inertia exceeds 1.24 x the structural "
                    "inertia: use coupling = \"strong\" (the default)." if self.coupling == "explicit" else "")
            raise PitchDiverged(f"the passive pitch response diverged at t = {t:.6g} s (theta = {theta:.3g} rad)." + hint)

    def advance(self, t_next: float, moment: float) -> PitchState:
        if self.implicit:
            return self._commit_and_predict(t_next, moment)
        load = (moment + self.added_inertia_estimate * backward_derivative(self._thetadots[-1], self._thetadots[:-1],
                                                                           self.dt)
                + self.added_damping_estimate * self._thetadots[-1])
        if not self._started:  # a_0 from the equation of motion with the first moment
            self.state = self.newmark.initial(self.state.x, self.state.v, load)
            self._started = True
        drive = load
        if self.coupling == "added-inertia" and self._last_load is not None:
            # R_{n+1} = 2 L_n - L_{n-1}: the lag of L becomes second order in dt. Extrapolating the
            # plain M_n + I_a^ theta''*_n instead diverged at 40 steps a period on the light wing:
            # that load still holds the pitch damping, which the extrapolation destabilises.
            drive = 2.0 * load - self._last_load
        self._last_load = load
        self.state = self.newmark.step(self.state, drive)
        self._check(self.state.x, t_next)
        self._thetadots = (self._thetadots + [self.state.v])[-3:]
        return PitchState(self.state.x, self.state.v, self.state.a)

    # ---- strong coupling: the solver iterates trial() and response() within a step ---------------
    def _commit_and_predict(self, t_next: float, moment: float) -> PitchState:
        """Accept step n under its converged moment M_n, then predict step n+1 (Taylor)."""
        if not self._started:  # step 0: theta = thetadot = 0 given; a_0 from the first moment
            self.state = self._start.initial(0.0, 0.0, moment)
            self._started = True
        else:
            self.state = self.newmark.step(self.state, moment)
        s, dt = self.state, self.dt
        self._check(s.x, t_next - dt)
        self._committed = (self._committed + [s.x])[-3:]
        if len(self._committed) == 3:
            # Quadratic extrapolation of the committed thetas: average-acceleration Newmark keeps a
            # step-to-step sawtooth in theta'', which makes the Taylor predictor 10-100x worse
            # (measured on the PPC s/c 4 wing). Only the number of trial solves depends on it.
            t2, t1, t0 = self._committed
            return self.trial(3.0 * t0 - 3.0 * t1 + t2)
        return self.trial(s.x + dt * s.v + 0.5 * dt * dt * s.a)

    def trial(self, theta: float) -> PitchState:
        """The state at t_{n+1} with theta_{n+1} = theta, by the Newmark relations from step n."""
        nm, s = self.newmark, self.state
        b, g, dt = nm.beta, nm.gamma, nm.dt
        a = (theta - s.x - dt * s.v) / (b * dt * dt) - (0.5 / b - 1.0) * s.a
        v = s.v + dt * ((1.0 - g) * s.a + g * a)
        return PitchState(theta, v, a)

    def response(self, moment: float) -> float:
        """theta_{n+1} that the Newmark update gives under the load M_{n+1} = ``moment``. [rad]"""
        return self.newmark.step(self.state, moment).x

    # ---- outputs -------------------------------------------------------------------------------
    def describe(self) -> dict:
        out = {"law": self.name, "stiffness": self.stiffness, "damping": self.damping, "inertia": self.inertia,
               "coupling": self.coupling}
        if self.coupling == "added-inertia":
            out["added_inertia_estimate"] = self.added_inertia_estimate
            out["added_damping_estimate"] = self.added_damping_estimate
        return out

    def summary_fields(self, history: dict, last: slice, *, case, added_inertia: float) -> dict:
        theta, thd = history["theta"][last], history["thetadot"][last]
        ref = self.reference
        rho, U, c, s = ref["density"], ref["speed"], ref["chord"], ref["span"]
        out = {
            "spring_power_mean": float(np.mean(self.stiffness * theta * thd)),
            "damper_power_mean": float(np.mean(self.damping * thd**2)),
            "pitch_power_mean": float(np.mean(history["pitch_moment"][last] * thd)),
            "added_inertia_bem": added_inertia,
            "K_star": self.stiffness / (rho * U**2 * c**2 * s),
            "I_star": self.inertia / (rho * c**4 * s),
            "omega_n_over_omega": float(np.sqrt(self.stiffness / (self.inertia + added_inertia))
                                        / (2 * np.pi * ref["frequency"])),
            "damping_ratio_in_water": float(self.damping / (2 * np.sqrt((self.inertia + added_inertia) * self.stiffness))),
        }
        if self.iterations:
            out["coupling_iterations_mean"] = float(np.mean(self.iterations))
            out["coupling_iterations_max"] = int(np.max(self.iterations))
        if self.shell is not None:
            out.update({"shell_mass": self.shell.mass, "shell_centre_of_mass": self.shell.centre_of_mass})
        return out

    def history_variables(self, history: dict) -> dict:
        theta, thd = history["theta"], history["thetadot"]
        return {"P_spring": (self.stiffness * theta * thd, "W", "spring power K theta thetadot"),
                "P_damper": (self.damping * thd**2, "W", "damper power C thetadot^2 (dissipated)")}
