"""Cases: validated, frozen configuration loaded from TOML files (docs/method.md §1, §13).

A case file has the sections ``[wing]``, ``[flow]``, ``[heave]``, ``[pitch]`` and
``[numerics]``; every key is checked, an unknown key or section is an error that names it and
lists the allowed ones, and every value is range-checked with its unit. SI units throughout;
angles are given in degrees in the file (``*_deg``) and held in radians.

Example (the built-in default, :func:`default_case`)::

    [wing]
    span = 4.0            # s [m]
    chord = 1.0           # c [m]
    section = "NACA0012"
    pitch_axis = 0.25     # fraction of chord from the LE

    [flow]
    speed = 1.0           # U [m/s]
    density = 1000.0      # rho [kg/m^3]

    [heave]
    amplitude = 1.0       # h0 [m]; the paper's heave height is h = 2 h0
    strouhal = 0.3        # St = f 2 h0 / U (paper eq. 2), or give frequency [Hz]

    [pitch]
    law = "harmonic"
    amplitude_deg = 30.0
    phase_deg = 90.0      # pitch leads heave by 90 deg (feathering)

    [numerics]
    chordwise = 192       # panels per side (the defaults: within 2% of converged, docs/method.md §13.1)
    spanwise = 32
    steps_per_period = 80
    periods = 3
    wake = "free"         # or "prescribed" (convected with U)
    core_radius = 0.05    # vortex core r_c [m]
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from tbem.accuracy import ACTIVE_LAW_DWELL_STEPS
from tbem.geometry.airfoils import Naca4
from tbem.pitch_laws import PITCH_LAWS
from tbem.schedule import REFINEMENTS
from tbem.validation import InputError, require_choice, require_int, require_positive, require_real, require_text
from tbem.wake_evaluation import THETA

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

WAKE_MODELS = ("free", "prescribed")
#: numerics.mid_span_symmetry: "auto" solves half a mirror-symmetric wing, "off" the whole one.
SYMMETRY_MODES = ("auto", "off")
#: numerics.fast_wake: the hierarchical far field of the wake evaluations (docs/method.md §5.7).
FAST_WAKE_MODES = ("auto", "on", "off")
#: numerics.fast_wake_opening_ratio: the range a case may set for the treecode's opening ratio
#: theta (default tbem.wake_evaluation.THETA, 0.3). Measured max-norm errors relative to the largest value, on rolled-up
#: sheets of 10⁴ panels (docs/method.md §5.7): about 1e-3 to 4e-3 at 0.3, below 1e-5 at 0.06;
#: beyond 0.5 a cluster's expansion is taken at twice its radius, where its truncation is ~1e-1.
FAST_WAKE_OPENING_RANGE = (0.01, 0.5)
#: Largest numerics.chordwise and numerics.spanwise, and numerics.steps_per_period: far beyond what
#: any machine's memory holds (the memory check refuses such runs long before), so that every size
#: estimate stays a finite number.
MESH_MAXIMUM = 100_000
STEPS_MAXIMUM = 1_000_000_000
#: numerics.core_model: the vortex core of the roll-up (tbem.kernels.core; docs/method.md §5.4).
CORE_MODEL_CHOICES = ("vatistas", "rosenhead")


@dataclass(frozen=True)
class WingConfig:
    """Rectangular wing. span, chord [m]; pitch_axis [chord from the LE]."""

    span: float = 4.0
    chord: float = 1.0
    section: str = "NACA0012"
    pitch_axis: float = 0.25

    def __post_init__(self):
        require_positive("wing.span", self.span, unit="m")
        require_positive("wing.chord", self.chord, unit="m")
        require_text("wing.section", self.section)
        # Stored by its canonical name ("naca0012" and "0012" are NACA0012): one case, one hash.
        object.__setattr__(self, "section", Naca4.from_code(self.section).name)
        require_real("wing.pitch_axis", self.pitch_axis, minimum=0.0, maximum=1.0, unit="chord")


@dataclass(frozen=True)
class FlowConfig:
    """Onset. speed U [m/s], density rho [kg/m³]."""

    speed: float = 1.0
    density: float = 1000.0

    def __post_init__(self):
        require_positive("flow.speed", self.speed, unit="m/s")
        require_positive("flow.density", self.density, unit="kg/m^3")


@dataclass(frozen=True)
class HeaveConfig:
    """Heave. Sinusoid h = h0 sin(2 pi f t): ``amplitude`` h0 [m] and one of ``strouhal``
    (St = f 2 h0 / U, paper eq. 2) or ``frequency`` [Hz]. Or a measured series: ``series`` (CSV of
    t [s], h [m]; relative to the case file), its reference ``period`` [s] (time steps and means
    are per period) and ``amplitude`` as the reference h0 of the swept area S = s 2 h0."""

    amplitude: float = 1.0
    strouhal: float | None = None
    frequency: float | None = None
    series: str | None = None
    period: float | None = None

    def __post_init__(self):
        require_positive("heave.amplitude", self.amplitude, unit="m")
        if self.series is not None:
            require_text("heave.series", self.series)
            if self.strouhal is not None or self.frequency is not None:
                raise InputError("[heave] with 'series' takes 'period' (and 'amplitude'), not 'strouhal' or 'frequency'")
            if self.period is None:
                raise InputError("[heave] with 'series' needs 'period' [s]: the reference period of steps and means")
            require_positive("heave.period", self.period, unit="s")
            return
        if self.period is not None:
            raise InputError("[heave] 'period' goes with 'series'; a sinusoid takes 'strouhal' or 'frequency'")
        if self.strouhal is None and self.frequency is None:
            object.__setattr__(self, "strouhal", 0.3)
        if (self.strouhal is None) == (self.frequency is None):
            raise InputError("[heave] needs exactly one of 'strouhal' (St = f 2 h0 / U) and 'frequency' [Hz]")
        if self.strouhal is not None:
            require_real("heave.strouhal", self.strouhal, minimum=0.0, maximum=5.0, include_minimum=False)
        if self.frequency is not None:
            require_positive("heave.frequency", self.frequency, unit="Hz")

    def frequency_for(self, speed: float) -> float:
        """f [Hz]: given, from St = f 2 h0 / U (paper eq. 2), or 1 / period for a series."""
        if self.series is not None:
            return 1.0 / self.period
        return self.frequency if self.frequency is not None else self.strouhal * speed / (2.0 * self.amplitude)


def pitch_keys() -> list[str]:
    """Every key a registered pitch law takes (the keys a ``[pitch]`` table may hold, with ``law``)."""
    return sorted({"law"} | {key for law in PITCH_LAWS.values() for key in law.config_keys})


class PitchConfig:
    """Pitch law and its parameters, ``law`` = a name in :data:`tbem.pitch_laws.PITCH_LAWS`.

    The keys, their checks and their defaults belong to the law (``config_keys``, ``resolve``), so a
    new law is one class in :mod:`tbem.pitch_laws`; this config only holds the values, defaults
    filled in, and reads them as attributes (None for a key of another law). Frozen and hashable.

    harmonic: ``amplitude_deg`` (30), ``phase_deg`` (90). active (paper eqs. 6-8): ``a_max_deg`` A in
    (0, 90), ``variant`` "seed" (default) or "exact", ``switch_width_deg`` delta in [0, A/2) (0: the
    literal switch; > 0: smoothed so that thetadot is C¹). passive (paper eq. 4): ``stiffness`` K
    [N m/rad] or ``stiffness_over_density`` K/rho [m⁵/(s² rad)]; ``damping_ratio`` zeta (1);
    ``inertia`` I [kg m²] or an aluminium shell ``shell_thickness`` t_sh [m] (0.01 c) and
    ``shell_density`` (2700 kg/m³); ``coupling`` "strong" (default), "added-inertia" or "explicit".
    """

    __slots__ = ("law", "_values")

    def __init__(self, law: str = "harmonic", **values) -> None:
        require_text("pitch.law", law)
        require_choice("pitch.law", law, PITCH_LAWS)
        klass = PITCH_LAWS[law]
        given = {k: v for k, v in values.items() if v is not None}
        stray = sorted(set(given) - set(klass.config_keys))
        if stray:
            unknown = sorted(set(stray) - set(pitch_keys()))
            if unknown:
                raise InputError(f"unknown key(s) {unknown} in [pitch]: allowed keys are {pitch_keys()}")
            raise InputError(f"key(s) {stray} do not apply to pitch law {law!r}: its keys are "
                             f"{sorted(klass.config_keys)}")
        for key in ("variant", "coupling"):
            if key in given:
                require_text(f"pitch.{key}", given[key])
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "_values", dict(given))
        # The law checks its keys and names its defaults; the config records them.
        self._values.update(klass.resolve(self))

    def __getattr__(self, name):
        if name.startswith("_") or name not in pitch_keys():
            raise AttributeError(f"PitchConfig has no attribute {name!r}")
        return self._values.get(name)

    def __setattr__(self, name, value):
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def as_dict(self) -> dict:
        """{"law": ..., key: value} with the defaults the law filled in."""
        return {"law": self.law, **self._values}

    def __eq__(self, other) -> bool:
        return isinstance(other, PitchConfig) and self.as_dict() == other.as_dict()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.as_dict().items())))

    def __repr__(self) -> str:
        return "PitchConfig(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"


@dataclass(frozen=True)
class NumericsConfig:
    """Discretisation: panels per side, spanwise panels, steps per period, periods, wake model,
    vortex core radius r_c [m] (None: 0.05 chord; it also regularises the body sources at the wake
    nodes, docs/method.md §5.4), and the wake resolution R: near the trailing
    edge the wake's linear strength is resolved by constant sub-rows no longer than 1/R of their
    distance from the trailing edge (docs/method.md §4). ``mid_span_symmetry`` ("auto" | "off")
    solves half of a mirror-symmetric case (§5.6); ``fast_wake`` ("auto" | "on" | "off") evaluates
    the wake's far field with the treecode (§5.7; "auto": above a measured size); ``core_model``
    ("vatistas", the default, or "rosenhead") regularises the roll-up's vortex segments (§5.4);
    ``near_wake_length`` [m] (None: 0, the whole free wake rolls up) is the length of travel at U
    over which the youngest wake rows convect with the onset instead of rolling up (§5.3: the first
    cure of a dt drift that the cored sources now remove; its near sheet does not move with the fluid);
    ``free_wake_length`` [m] (None: unlimited) is the length of travel at U after which a wake row stops
    rolling up and convects with the onset, a frozen far wake that still induces (§5.3)."""

    # The cheapest measured setting within 2% of converged in C_T and eta on the default case (C_T
    # +1.8%, eta +0.3% of the extrapolated values; docs/method.md §13.1). About 94 s and 2 GiB on 2
    # cores; studies/cases/screening.toml is the quick screening run (N_c 20, N_s 16, 40 steps).
    chordwise: int = 192
    spanwise: int = 32
    steps_per_period: int = 80
    periods: int = 3
    wake: str = "free"
    core_radius: float | None = None
    wake_resolution: int = 10
    spanwise_spacing: str = "cosine"
    mid_span_symmetry: str = "auto"
    fast_wake: str = "auto"
    fast_wake_opening_ratio: float | None = None  # None: 0.3 (kept out of to_dict, so case hashes stay)
    core_model: str | None = None  # None: "vatistas" (kept out of to_dict, so case hashes stay)
    near_wake_length: float | None = None  # None: 0, the whole sheet rolls up (Case.near_wake_length)
    free_wake_length: float | None = None  # None: unlimited, every row rolls up (Case.free_wake_length)
    # A directive, not a parameter: raise steps_per_period so that the pitch law's short features
    # (the active law's dwell at theta = 0) span this many steps; the Case resolves it and keeps the
    # steps it resolved to (so a point that needs no more steps keeps its hash).
    dwell_steps: int | None = None
    # Split the base steps within T/40 of the active law's dwells into this many (a power
    # of 2; None: 1, a uniform step), so the dwell spans that many times more steps at the cost of a
    # few more steps a period (tbem.schedule; docs/method.md §12.4). Kept out of to_dict when None.
    # "auto", a directive like dwell_steps: the smallest that puts ACTIVE_LAW_DWELL_STEPS steps
    # across the dwell, resolved by the Case (None where the uniform step already does).
    dwell_refinement: int | str | None = None

    def __post_init__(self):
        # The integer keys are stored as ints: 8.0 is accepted as 8, and the mesh builders need ints.
        integer = {"chordwise": (4, MESH_MAXIMUM), "spanwise": (4, MESH_MAXIMUM),
                   "steps_per_period": (8, STEPS_MAXIMUM), "periods": (1, 200), "wake_resolution": (2, 64)}
        if self.dwell_steps is not None:
            integer["dwell_steps"] = (1, 64)
        if self.dwell_refinement is not None and self.dwell_refinement != "auto":
            integer["dwell_refinement"] = (1, max(REFINEMENTS))
        for key, (lo, hi) in integer.items():
            object.__setattr__(self, key, require_int(f"numerics.{key}", getattr(self, key), minimum=lo, maximum=hi))
        if self.dwell_refinement == 1:  # a uniform step: the hash of a case that does not name it
            object.__setattr__(self, "dwell_refinement", None)
        if self.dwell_refinement not in (None, "auto", *REFINEMENTS):
            raise InputError(f"numerics.dwell_refinement = {self.dwell_refinement} is not allowed: it must be a "
                             f"power of 2, one of {list(REFINEMENTS)}, or \"auto\"")
        require_text("numerics.wake", self.wake)
        require_choice("numerics.wake", self.wake, WAKE_MODELS)
        if self.core_radius is not None:
            require_real("numerics.core_radius", self.core_radius, minimum=0.0, unit="m")
        require_text("numerics.spanwise_spacing", self.spanwise_spacing)
        require_choice("numerics.spanwise_spacing", self.spanwise_spacing, ("cosine", "uniform"))
        require_text("numerics.mid_span_symmetry", self.mid_span_symmetry)
        require_choice("numerics.mid_span_symmetry", self.mid_span_symmetry, SYMMETRY_MODES)
        require_text("numerics.fast_wake", self.fast_wake)
        require_choice("numerics.fast_wake", self.fast_wake, FAST_WAKE_MODES)
        if self.fast_wake_opening_ratio is not None:
            lo, hi = FAST_WAKE_OPENING_RANGE
            require_real("numerics.fast_wake_opening_ratio", self.fast_wake_opening_ratio, minimum=lo, maximum=hi)
        if self.core_model is not None:
            require_text("numerics.core_model", self.core_model)
            require_choice("numerics.core_model", self.core_model, CORE_MODEL_CHOICES)
        if self.near_wake_length is not None:
            require_real("numerics.near_wake_length", self.near_wake_length, minimum=0.0, unit="m")
        if self.free_wake_length is not None:
            require_positive("numerics.free_wake_length", self.free_wake_length, unit="m")


@dataclass(frozen=True)
class Case:
    """A complete flapping-wing case."""

    wing: WingConfig = field(default_factory=WingConfig)
    flow: FlowConfig = field(default_factory=FlowConfig)
    heave: HeaveConfig = field(default_factory=HeaveConfig)
    pitch: PitchConfig = field(default_factory=PitchConfig)
    numerics: NumericsConfig = field(default_factory=NumericsConfig)

    def __post_init__(self):
        law = PITCH_LAWS[self.pitch.law]
        # Each key can be in range while their combination over- or underflows (h0 = 1e-320): the
        # frequency and the time step must be finite and positive before anything uses them.
        self._check_frequency(self.numerics.steps_per_period)
        if self.numerics.dwell_steps is not None:  # resolve the directive (NumericsConfig.dwell_steps)
            needed = law.steps_for_dwell(self, self.numerics.dwell_steps)
            steps = max(self.numerics.steps_per_period, needed or 0)
            object.__setattr__(self, "numerics", dataclasses.replace(self.numerics, dwell_steps=None,
                                                                     steps_per_period=steps))
            self._check_frequency(steps)
        if self.numerics.dwell_refinement == "auto":  # resolve the directive (NumericsConfig.dwell_refinement)
            m = law.refinement_for_dwell(self, ACTIVE_LAW_DWELL_STEPS)
            object.__setattr__(self, "numerics", dataclasses.replace(self.numerics, dwell_refinement=m if m and m > 1
                                                                     else None))
        if (self.numerics.dwell_refinement or 1) > 1 and self.heave.series is not None:
            raise InputError(f"numerics.dwell_refinement = {self.numerics.dwell_refinement} needs the sinusoidal heave "
                             f"(its dwells repeat every period); a heave series ({self.heave.series!r}) runs on a "
                             "uniform step: leave dwell_refinement out or set it to 1")
        law.validate_case(self)

    def _check_frequency(self, steps_per_period: int) -> None:
        # Guarded divisions: after ti.init the CPU flushes subnormals to zero (Taichi sets FTZ/DAZ),
        # so 2 h0 or f N of a subnormal is 0 there.
        try:
            f = self.frequency
        except ZeroDivisionError:
            f = math.inf
        per_step = f * steps_per_period
        dt = 1.0 / per_step if per_step > 0.0 else math.inf
        if not (math.isfinite(f) and f > 0.0 and math.isfinite(dt) and dt > 0.0):
            given = ("heave.period" if self.heave.series is not None else
                     "heave.frequency" if self.heave.frequency is not None else
                     "heave.strouhal, heave.amplitude and flow.speed (f = St U / (2 h0))")
            raise InputError(f"the flapping frequency f = {f:g} Hz (time step {dt:g} s at {steps_per_period} steps a "
                             f"period) is not a finite positive number: it comes from {given}; choose values whose "
                             "f and time step are finite")

    @property
    def frequency(self) -> float:
        """Flapping frequency f [Hz]."""
        return self.heave.frequency_for(self.flow.speed)

    @property
    def strouhal(self) -> float:
        """St = f 2 h0 / U (paper eq. 2). [-]"""
        return self.frequency * 2.0 * self.heave.amplitude / self.flow.speed

    @property
    def reduced_frequency(self) -> float:
        """k = omega c / (2 U). [-]"""
        return math.pi * self.frequency * self.wing.chord / self.flow.speed

    @property
    def core_model(self) -> str:
        """The roll-up's vortex core model (default "vatistas", order 2; docs/method.md §5.4)."""
        return self.numerics.core_model or "vatistas"

    @property
    def fast_wake_opening_ratio(self) -> float:
        """The treecode's opening ratio theta (default 0.3; docs/method.md §5.7). [-]"""
        theta = self.numerics.fast_wake_opening_ratio
        return THETA if theta is None else float(theta)

    @property
    def near_wake_length(self) -> float:
        """Length of travel at U over which the young wake convects with the onset [m] (default 0:
        the whole free sheet rolls up; docs/method.md §5.3)."""
        nw = self.numerics.near_wake_length
        return 0.0 if nw is None else float(nw)

    @property
    def free_wake_length(self) -> float:
        """Length of travel at U over which a wake row rolls up; older rows convect with the onset
        [m] (default inf: the whole sheet rolls up; docs/method.md §5.3)."""
        fw = self.numerics.free_wake_length
        return math.inf if fw is None else float(fw)

    @property
    def core_radius(self) -> float:
        """Vortex core radius r_c [m] (default 0.05 c, docs/method.md §13)."""
        return 0.05 * self.wing.chord if self.numerics.core_radius is None else self.numerics.core_radius

    def to_dict(self) -> dict:
        """Nested plain dict (round-trips through :meth:`from_dict`; stored in every output)."""
        def table(part):
            values = part.as_dict() if isinstance(part, PitchConfig) else dataclasses.asdict(part)
            return {k: v for k, v in values.items() if v is not None}

        return {s.name: table(getattr(self, s.name)) for s in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> "Case":
        """Build a case from nested dicts; unknown sections or keys are errors that name them."""
        if not isinstance(data, dict):
            raise InputError(f"a case must be a table of sections, got {type(data).__name__}")
        sections = {f.name: f.type for f in dataclasses.fields(cls)}
        classes = {"wing": WingConfig, "flow": FlowConfig, "heave": HeaveConfig, "pitch": PitchConfig,
                   "numerics": NumericsConfig}
        unknown = sorted(set(data) - set(sections))
        if unknown:
            raise InputError(f"unknown case section(s) {unknown}: allowed sections are {sorted(sections)}")
        parts = {}
        for name, klass in classes.items():
            values = data.get(name, {})
            if not isinstance(values, dict):
                raise InputError(f"[{name}] must be a table of keys, got {values!r}")
            allowed = set(pitch_keys()) if klass is PitchConfig else {f.name for f in dataclasses.fields(klass)}
            bad = sorted(set(values) - allowed)
            if bad:
                raise InputError(f"unknown key(s) {bad} in [{name}]: allowed keys are {sorted(allowed)}")
            parts[name] = klass(**values)
        return cls(**parts)


def _read_text(path: Path, what: str) -> str:
    """The UTF-8 text of a user's input file; every way it can fail is an InputError naming it."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{what} {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} {str(path)!r} is a folder, not a file") from None
    except PermissionError:
        raise InputError(f"{what} {str(path)!r} cannot be read: permission denied") from None
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x}): "
                         "is it a binary file?") from None


def read_case_file(path: str | Path) -> dict:
    """The tables of a TOML case file, unvalidated, with a relative ``[heave] series`` resolved
    against the case file's folder; ``{}`` for an empty file (or one of comments only)."""
    path = Path(path)
    text = _read_text(path, "case file")
    if "\x00" in text:
        raise InputError(f"case file {str(path)!r} is not valid TOML: it contains NUL bytes (is it a binary file?)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"case file {str(path)!r} is not valid TOML: {exc}") from None
    heave = data.get("heave")
    if isinstance(heave, dict) and isinstance(heave.get("series"), str):
        series = Path(heave["series"])
        if not series.is_absolute():
            series = (path.parent / series).resolve()
        if series.exists():
            _read_text(series, "heave series")  # a folder or a binary file fails here, named
        data = {**data, "heave": {**heave, "series": str(series)}}
    return data


def load_case(path: str | Path) -> Case:
    """Read and validate a TOML case file.

    Raises
    ------
    InputError
        If the file is missing, a folder, unreadable, not UTF-8, not TOML, or any value is invalid.
    """
    return Case.from_dict(read_case_file(path))


def default_case() -> Case:
    """The built-in default: s/c = 4, h0 = c (h/c = 2), St = 0.3, harmonic pitch 30 deg at +90 deg,
    at the default numerics (within 2% of converged; about 95 s on 2 cores)."""
    return Case()
