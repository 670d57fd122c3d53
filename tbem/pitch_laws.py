"""Pitch laws: how theta(t) is decided, step by step (paper §2.1-§2.3; METHOD.md §7-§8).

Every law is an object with one interface, so the solver never needs to know which one runs:

* ``prepare(dt, added_inertia)``: called once by the solver with the time step and a callable
  returning the BEM added inertia about the pitch axis (only laws that need it call it);
* ``initial(t0) -> PitchState``: theta, thetadot, thetaddot at the start;
* ``advance(t_next, moment) -> PitchState``: the state at t_{n+1} from the law's own state
  and the hydrodynamic nose-up moment M_theta at t_n (prescribed laws ignore it);
* ``describe() -> dict``: what the outputs record about the law.

Laws register themselves in :data:`PITCH_LAWS` by name and build themselves from a case with
``PITCH_LAWS[case.pitch.law].from_case(case, heave)``. Angles in radians, moments in N m, SI throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tbem.newmark import Newmark, OscillatorState
from tbem.validation import InputError, require_choice, require_positive, require_real

PITCH_LAWS: dict[str, type] = {}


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


class PitchDiverged(RuntimeError):
    """The pitch response ran away."""


class PitchLaw:
    """Base class: prescribed laws override :meth:`at`; dynamic ones override :meth:`advance`.

    A law also declares the case-file keys it takes (``config_keys``), checks them
    (``validate(config)``) and builds itself from a case (``from_case(case, heave)``).
    """

    name = "base"
    config_keys: tuple[str, ...] = ()

    @classmethod
    def validate(cls, config) -> None:
        """Check the law's keys of a PitchConfig (raise InputError naming the bad one) and fill in
        the defaults, so that every output records the values actually used."""

    @staticmethod
    def _default(config, key, value) -> None:
        if getattr(config, key) is None:
            object.__setattr__(config, key, value)

    @classmethod
    def validate_case(cls, case) -> None:
        """Checks that need the whole case (e.g. a shell thinner than the section)."""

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
        """State at t_next; ``moment`` is M_theta(t_n), unused by prescribed laws."""
        return self.at(t_next)

    def describe(self) -> dict:
        """Parameters recorded in the outputs."""
        return {"law": self.name}


@register
class HarmonicPitchLaw(PitchLaw):
    """theta = theta0 sin(omega t + psi) (paper §2.1); psi = +90 deg leads the heave (feathering)."""

    name = "harmonic"
    config_keys = ("amplitude_deg", "phase_deg")

    @classmethod
    def validate(cls, config) -> None:
        cls._default(config, "amplitude_deg", 30.0)
        cls._default(config, "phase_deg", 90.0)
        require_real("pitch.amplitude_deg", config.amplitude_deg, minimum=0.0, maximum=80.0, unit="deg")
        require_real("pitch.phase_deg", config.phase_deg, minimum=-360.0, maximum=360.0, unit="deg")

    @classmethod
    def from_case(cls, case, heave) -> "HarmonicPitchLaw":
        return cls(case.pitch.amplitude, case.pitch.phase, case.frequency)

    def __init__(self, amplitude: float, phase: float, frequency: float) -> None:
        self.amplitude, self.phase, self.omega = amplitude, phase, 2.0 * math.pi * frequency

    def at(self, t: float) -> PitchState:
        a = self.omega * t + self.phase
        w = self.omega
        return PitchState(self.amplitude * math.sin(a), self.amplitude * w * math.cos(a),
                          -self.amplitude * w * w * math.sin(a))

    def describe(self) -> dict:
        return {"law": self.name, "amplitude_rad": self.amplitude, "phase_rad": self.phase}


@register
class ActivePitchLaw(PitchLaw):
    """Active pitch control, paper eqs. 6-8 (METHOD.md §8).

    ``variant="seed"`` (default, the paper literally): theta = atan(w hdot / U) with the smallest
    w in [0, 1] such that A >= (1 - w) atan(|hdot| / U); so theta = 0 while the inflow angle
    beta = atan(|hdot|/U) <= A, and w = 1 - A / beta above. Because eq. 7 is the small-angle
    form, |alpha| = A is reached only at the switching instants and dips below A mid-stroke.
    ``variant="exact"`` holds |alpha| = A whenever beta > A: theta = sgn(hdot) (beta - A).

    Rates are analytic (x = hdot/U): beta' = s x'/(1 + x²), beta'' = s [x''/(1 + x²) - 2 x x'²/(1 + x²)²]
    with s = sgn(x); for the seed law g = w x, theta = atan(g), w' = A beta'/beta²,
    w'' = A (beta''/beta² - 2 beta'²/beta³). theta is continuous at the switch; thetadot jumps.
    """

    name = "active"
    VARIANTS = ("seed", "exact")
    config_keys = ("a_max_deg", "variant")

    @classmethod
    def validate(cls, config) -> None:
        if config.a_max_deg is None:
            raise InputError("pitch law 'active' needs 'a_max_deg', the target angle of attack A in (0, 90) deg")
        require_real("pitch.a_max_deg", config.a_max_deg, minimum=0.0, maximum=90.0, include_minimum=False,
                     include_maximum=False, unit="deg")
        cls._default(config, "variant", "seed")
        require_choice("pitch.variant", config.variant, cls.VARIANTS)

    @classmethod
    def from_case(cls, case, heave) -> "ActivePitchLaw":
        return cls(math.radians(case.pitch.a_max_deg), heave, case.flow.speed, case.pitch.variant)

    def __init__(self, a_max: float, heave, speed: float, variant: str = "seed") -> None:
        if variant not in self.VARIANTS:
            raise ValueError(f"variant = {variant!r} is unknown: choose one of {list(self.VARIANTS)}")
        self.a_max, self.heave, self.speed, self.variant = a_max, heave, speed, variant

    def at(self, t: float) -> PitchState:
        _, hd, hdd, hddd = self.heave.derivatives(t)
        U, A = self.speed, self.a_max
        x, xd, xdd = hd / U, hdd / U, hddd / U
        beta = math.atan(abs(x))
        if beta <= A:
            return PitchState(0.0, 0.0, 0.0)
        s = 1.0 if x > 0 else -1.0
        q = 1.0 + x * x
        bd = s * xd / q
        bdd = s * (xdd / q - 2.0 * x * xd * xd / (q * q))
        if self.variant == "exact":
            return PitchState(s * (beta - A), s * bd, s * bdd)
        w = 1.0 - A / beta
        wd = A * bd / beta**2
        wdd = A * (bdd / beta**2 - 2.0 * bd * bd / beta**3)
        g = w * x
        gd = wd * x + w * xd
        gdd = wdd * x + 2.0 * wd * xd + w * xdd
        r = 1.0 + g * g
        return PitchState(math.atan(g), gd / r, gdd / r - 2.0 * g * gd * gd / (r * r))

    def gain(self, t: float) -> float:
        """w(t) of eq. 8 (seed variant). [-]"""
        beta = math.atan(abs(self.heave.derivatives(t)[1] / self.speed))
        return 0.0 if beta <= self.a_max else 1.0 - self.a_max / beta

    def describe(self) -> dict:
        return {"law": self.name, "a_max_rad": self.a_max, "variant": self.variant}


@register
class PassivePitchLaw(PitchLaw):
    """Spring-damper pitch about the pitch axis, I theta'' + C theta' + K theta = M_theta (paper eq. 4).

    Newmark-beta (1/4, 1/2). Coupling (METHOD.md §7, review corrections RC2-RC3):

    * ``"added-inertia"`` (default, stable for light wings): I' = I + I_a^, and the load
      R_{n+1} = M_n + I_a^ theta''*_n with theta''*_n the BDF2 derivative of thetadot, the same
      differencing as the BEM's dmu/dt; I_a^ is the BEM's own added inertia (with the Kutta strip);
    * ``"explicit"`` (the paper's staggered scheme): I' = I, R_{n+1} = M_n. Its parasitic mode is
      unstable once the added inertia exceeds (sqrt(5) - 1) I = 1.236 I: for any realistic
      aluminium shell in water.

    A response beyond 90 deg raises :class:`PitchDiverged`, naming the stable option.
    """

    name = "passive"
    COUPLINGS = ("added-inertia", "explicit")
    config_keys = ("stiffness", "stiffness_over_density", "damping_ratio", "inertia", "shell_thickness",
                   "shell_density", "coupling")

    @classmethod
    def validate(cls, config) -> None:
        if (config.stiffness is None) == (config.stiffness_over_density is None):
            raise InputError("pitch law 'passive' needs exactly one of 'stiffness' K [N m/rad] and "
                             "'stiffness_over_density' K/rho [m^5/(s^2 rad)]")
        if config.stiffness is not None:
            require_positive("pitch.stiffness", config.stiffness, unit="N m/rad")
        else:
            require_positive("pitch.stiffness_over_density", config.stiffness_over_density, unit="m^5/(s^2 rad)")
        cls._default(config, "damping_ratio", 1.0)
        require_real("pitch.damping_ratio", config.damping_ratio, minimum=0.0, unit="-")
        if config.inertia is not None and (config.shell_thickness is not None or config.shell_density is not None):
            raise InputError("pitch law 'passive' takes 'inertia' or a shell ('shell_thickness', 'shell_density'), not both")
        if config.inertia is not None:
            require_positive("pitch.inertia", config.inertia, unit="kg m^2")
        if config.shell_thickness is not None:
            require_positive("pitch.shell_thickness", config.shell_thickness, unit="m")
        if config.shell_density is not None:
            require_positive("pitch.shell_density", config.shell_density, unit="kg/m^3")
        cls._default(config, "coupling", "added-inertia")
        require_choice("pitch.coupling", config.coupling, cls.COUPLINGS)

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
        inertia, _ = cls.structure(case)
        damping = 2.0 * p.damping_ratio * math.sqrt(inertia * stiffness)  # paper eq. 5, structural inertia
        return cls(stiffness, damping, inertia, p.coupling)

    def __init__(self, stiffness: float, damping: float, inertia: float, coupling: str = "added-inertia") -> None:
        if coupling not in self.COUPLINGS:
            raise ValueError(f"coupling = {coupling!r} is unknown: choose one of {list(self.COUPLINGS)}")
        self.stiffness, self.damping, self.inertia, self.coupling = stiffness, damping, inertia, coupling
        self.added_inertia_estimate = 0.0
        self._thetadots: list[float] = []

    def prepare(self, dt: float, added_inertia) -> None:
        self.dt = dt
        if self.coupling == "added-inertia":
            self.added_inertia_estimate = float(added_inertia())
        self.newmark = Newmark(self.inertia + self.added_inertia_estimate, self.damping, self.stiffness, dt)

    def initial(self, t0: float) -> PitchState:
        self.state = OscillatorState(0.0, 0.0, 0.0)  # theta(0) = thetadot(0) = 0; a_0 follows the first moment
        self._started = False
        self._thetadots = [0.0]
        return PitchState(0.0, 0.0, 0.0)

    def _acceleration_estimate(self) -> float:
        v = self._thetadots
        if len(v) < 2:
            return 0.0
        if len(v) == 2:
            return (v[-1] - v[-2]) / self.dt
        return (3.0 * v[-1] - 4.0 * v[-2] + v[-3]) / (2.0 * self.dt)

    def advance(self, t_next: float, moment: float) -> PitchState:
        load = moment + self.added_inertia_estimate * self._acceleration_estimate()
        if not self._started:  # a_0 from the equation of motion with the first moment
            self.state = self.newmark.initial(self.state.x, self.state.v, load)
            self._started = True
        self.state = self.newmark.step(self.state, load)
        theta = self.state.x
        if not np.isfinite(theta) or abs(theta) > math.pi / 2:
            hint = (" The explicit coupling is unstable when the added inertia exceeds 1.24 x the structural "
                    "inertia: use coupling = \"added-inertia\" (the default)." if self.coupling == "explicit" else "")
            raise PitchDiverged(f"the passive pitch response diverged at t = {t_next:.6g} s (theta = {theta:.3g} rad)." + hint)
        self._thetadots = (self._thetadots + [self.state.v])[-3:]
        return PitchState(self.state.x, self.state.v, self.state.a)

    def describe(self) -> dict:
        return {"law": self.name, "stiffness": self.stiffness, "damping": self.damping, "inertia": self.inertia,
                "coupling": self.coupling, "added_inertia_estimate": self.added_inertia_estimate}
