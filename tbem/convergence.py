"""Error bars by refinement: a case on a ladder of three time steps and three meshes.

docs/method.md §12. For each numerical knob (the time step; the panel mesh) the case runs at
three levels refined by a factor r = 2 (steps per period x2; chordwise and spanwise panels x2),
and for each figure f (C_T, C_P, eta) with values f_1, f_2, f_3 (coarse to fine):

    d_1 = f_2 - f_1,  d_2 = f_3 - f_2,
    observed order p = log_r(d_1 / d_2)  (when d_1 / d_2 > 1: monotone, converging),
    Richardson limit f_inf = f_3 + d_2 / (r^p - 1),  error estimate |f_inf - f_3|.

When the ladder does not converge monotonically (d_1 / d_2 <= 1, or a sign change) no order is
claimed and the error estimate is the largest change on the ladder, |d_1| or |d_2|. A level whose
run warns of an accuracy limit that the finest level does not (the active law's dwell below 80
steps a period, a coarse chordwise mesh) is listed in the ladder's ``under_resolved`` with those
warnings: its values still enter the analysis, and the estimate is then only as good as that rung. By default
the ladder *coarsens* the case as given (the case is the finest level, the others cost 1/2 and
1/4 of it in time, 1/16 and 1/256 of its matrix work in the mesh), so it is cheap enough to run on
any case; ``refine=True`` refines it instead.

**Ensembles** (docs/method.md §12.7). A free, rolled-up wake amplifies round-off: a run whose onset
speed differs by one part in 1e12 moves C_T and eta by 0.001-0.09% on the paper's cases, and a ladder
whose changes are of that size orders nothing. With ``ensemble=K`` every level runs K members, member k
at U (1 + k 1e-12) (:func:`ensemble_member`), and the analysis is made on the members' means m_i, with
s_i their sample standard deviation (a single run's noise) and e_i = s_i / sqrt(K) the standard error
of the mean. A change d_i is *resolved* when |d_i| > b_i = 2 sqrt(e_i² + e_(i+1)²). The order and
the Richardson limit are claimed only when both changes are resolved. Where only the first is, the
finest change is known to within its band: the changes shrink at most at q_max = (|d_2| + b_2)/|d_1|,
and when q_max < 1 the error is the geometric tail (|d_2| + b_2) q_max / (1 - q_max) (Richardson's
|d_2| q / (1 - q) with the band added); otherwise, and where the first change is not resolved, it is
max(|d_1|, |d_2| + b_2). Every estimate adds 2 e_3, the uncertainty of the finest mean itself. K = 1
is the plain analysis above.

One exception: where the case's pitch law names a time-step floor (its ``warnings`` for a level
that the case itself does not raise: the active law where its dwell at theta = 0 spans under 3
steps, below 80 steps a period on the paper's case), the time ladder starts at the floor instead of below it and
refines from there (an active case at 80 steps: 80 / 160 / 320, about 7x the case's time instead of
0.75x). Coarsened below the floor, that ladder measured the dwell's resolution, not the case's error:
on the paper's APC s/c 4 case eta changes by +1.9% from 40 to 80 steps and by +0.06% from 160 to 320
(README, the paper-case ladders). The mesh ladder never shifts up (refining a mesh twice costs 256x
its matrix work); its coarse levels are only flagged.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

from tbem.validation import InputError

FIGURES = ("C_T", "C_P", "eta")
KNOBS = ("time", "mesh")
RATIO = 2
#: Relative change of the onset speed from one ensemble member to the next: far below any physical
#: effect (C_T and eta scale with U smoothly, so 1e-12 moves them by about 1e-12), far above the
#: machine epsilon, so that the members' rolled-up wakes part as the round-off of one run would.
ENSEMBLE_PERTURBATION = 1e-12
#: A change along a ladder counts as resolved above this many standard errors of the difference of
#: two levels' ensemble means (about 95% two-sided for normal noise).
RESOLVED_SIGMAS = 2.0
#: Most members of an ensemble (each costs a whole ladder).
MAX_ENSEMBLE = 20


@dataclass(frozen=True)
class Estimate:
    """The Richardson analysis of one figure along one ladder.

    Attributes
    ----------
    values : tuple of float
        f_1, f_2, f_3, coarse to fine.
    order : float or None
        Observed order p (None when the ladder is not monotone).
    extrapolated : float or None
        f_inf (None when the ladder is not monotone).
    error : float
        Estimated error of the finest value, |f_inf - f_3| or the largest change. [same as f]
    members : int
        Runs per level (1: no ensemble; the values are then the runs' own).
    spread : tuple of float or None
        Sample standard deviation of the members at each level, a single run's noise (None for
        one member). [same as f]
    resolved : tuple of bool or None
        Whether d_1 and d_2 exceed their noise band (None for one member).
    """

    values: tuple
    order: float | None
    extrapolated: float | None
    error: float
    members: int = 1
    spread: tuple | None = None
    resolved: tuple | None = None

    @property
    def relative_error(self) -> float:
        """error / |f_3| (NaN where the error is; inf for an error on a zero finest value)."""
        if self.values[-1]:
            return self.error / abs(self.values[-1])
        return 0.0 if self.error == 0.0 else math.inf if math.isfinite(self.error) else math.nan

    def to_dict(self) -> dict:
        """Plain values for JSON: a non-finite number (a NaN figure, an exact ladder's infinite
        order, a relative error on a zero value) is written as null, which strict readers accept."""
        def plain(x):
            return x if x is None or math.isfinite(x) else None

        out = {"values": [plain(v) for v in self.values], "order": plain(self.order),
               "extrapolated": plain(self.extrapolated), "error": plain(self.error),
               "relative_error": plain(self.relative_error)}
        if self.members > 1:
            out.update(members=self.members, spread=[plain(v) for v in self.spread], resolved=list(self.resolved))
        return out


def richardson(values, ratio: float = RATIO) -> Estimate:
    """Observed order, Richardson limit and error estimate of three values, coarse to fine.

    A ladder with a non-finite value has no estimate (order and limit None, error NaN); one that
    did not change at all is exact (order inf, error 0); one that changed and then stopped is not
    monotone, and its error is the change (a stall may be a coincidence of the finest two)."""
    f1, f2, f3 = (float(v) for v in values)
    if not all(math.isfinite(f) for f in (f1, f2, f3)):
        return Estimate((f1, f2, f3), None, None, math.nan)
    d1, d2 = f2 - f1, f3 - f2
    if d2 == 0.0:
        return Estimate((f1, f2, f3), math.inf, f3, 0.0) if d1 == 0.0 else Estimate((f1, f2, f3), None, None, abs(d1))
    q = d1 / d2
    if q > 1.0:
        p = math.log(q) / math.log(ratio)
        limit = f3 + d2 / (ratio**p - 1.0)
        return Estimate((f1, f2, f3), p, limit, abs(limit - f3))
    return Estimate((f1, f2, f3), None, None, max(abs(d1), abs(d2)))


def mean_and_spread(values) -> tuple[float, float]:
    """The mean of an ensemble's values and their sample standard deviation (0 for one value)."""
    values = [float(v) for v in values]
    mean = math.fsum(values) / len(values)
    if len(values) == 1:
        return mean, 0.0
    return mean, math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (len(values) - 1))


def ensemble_richardson(members, ratio: float = RATIO) -> Estimate:
    """The analysis of one figure over an ensemble: ``members`` holds, for each of the three
    levels (coarse to fine), the values of its K members (module docstring). One member per level
    is :func:`richardson` itself."""
    levels = [[float(v) for v in level] for level in members]
    if len(levels) != 3 or len({len(level) for level in levels}) != 1 or not levels[0]:
        raise ValueError(f"an ensemble needs three levels of the same number (>= 1) of members, got "
                         f"{[len(level) for level in levels]}")
    k = len(levels[0])
    means, spread = (list(x) for x in zip(*(mean_and_spread(level) for level in levels)))
    if k == 1:
        return richardson(means, ratio)
    if not all(math.isfinite(v) for level in levels for v in level):
        return Estimate(tuple(means), None, None, math.nan, k, (math.nan,) * 3, (False, False))
    spread = tuple(spread)
    se = [s / math.sqrt(k) for s in spread]
    bands = [RESOLVED_SIGMAS * math.hypot(se[i], se[i + 1]) for i in range(2)]
    changes = [means[1] - means[0], means[2] - means[1]]
    resolved = tuple(abs(d) > b for d, b in zip(changes, bands))
    floor = RESOLVED_SIGMAS * se[2]  # the finest mean's own uncertainty, added to every estimate
    if all(resolved):
        e = richardson(means, ratio)
        return Estimate(e.values, e.order, e.extrapolated, e.error + floor, k, spread, resolved)
    largest = max(abs(changes[0]), abs(changes[1]) + bands[1])
    if resolved[0]:
        # The finest change is within the noise, so its sign and size are known only to within
        # the band: the changes shrink at most at q_max, and what is left of a geometric tail
        # after the finest level is at most (|d_2| + band_2) q_max / (1 - q_max), Richardson's
        # |d_2| q / (1 - q) with the band added.
        q_max = (abs(changes[1]) + bands[1]) / abs(changes[0])
        if q_max < 1.0:
            tail = (abs(changes[1]) + bands[1]) * q_max / (1.0 - q_max)
            return Estimate(tuple(means), None, None, tail + floor, k, spread, resolved)
    return Estimate(tuple(means), None, None, largest + floor, k, spread, resolved)


def ensemble_member(case, k: int, relative: float = ENSEMBLE_PERTURBATION):
    """Member k of a case's ensemble: the onset speed times (1 + k relative); member 0 is the case."""
    if k == 0:
        return case
    flow = dataclasses.replace(case.flow, speed=case.flow.speed * (1.0 + k * relative))
    return dataclasses.replace(case, flow=flow)


def check_ensemble(ensemble) -> int:
    """The number of members, checked: an integer from 1 to MAX_ENSEMBLE."""
    if isinstance(ensemble, bool) or not isinstance(ensemble, int) or not 1 <= ensemble <= MAX_ENSEMBLE:
        raise InputError(f"ensemble = {ensemble!r} is out of range: give an integer from 1 (no ensemble) to "
                         f"{MAX_ENSEMBLE} members a level (3 put the noise band of eta near 0.02% on the paper's active s/c 6 case)")
    return ensemble


def ladder_levels(case, knob: str, refine: bool = False) -> tuple:
    """The ladder's levels as powers of the ratio applied to the case, coarse to fine: (-2, -1, 0)
    when coarsening, (0, 1, 2) when refining, and for a time ladder that would coarsen below the
    pitch law's floor, shifted up until its coarsest level is at the floor (module docstring)."""
    if knob not in KNOBS:
        raise InputError(f"knob = {knob!r} is unknown: choose one of {list(KNOBS)}")
    if refine:
        return (0, 1, 2)
    if knob != "time":
        return (-2, -1, 0)
    from tbem.pitch_laws import PITCH_LAWS

    law = PITCH_LAWS[case.pitch.law]
    own = set(_limit_keys(law.warnings(case)))
    nm = case.numerics
    for shift in range(3):
        spp = nm.steps_per_period * float(RATIO) ** (shift - 2)
        if spp < 8 or spp != int(spp):
            return (-2, -1, 0)  # cannot be coarsened that far: ladder_cases says so
        coarsest = dataclasses.replace(case, numerics=dataclasses.replace(nm, steps_per_period=int(spp)))
        if set(_limit_keys(law.warnings(coarsest))) <= own:
            return (shift - 2, shift - 1, shift)
    return (0, 1, 2)


def ladder_cases(case, knob: str, refine: bool = False) -> list:
    """The three cases of one ladder, coarse to fine (:func:`ladder_levels`: the given case is the
    finest, unless refine or the pitch law's time-step floor move the ladder up)."""
    levels = ladder_levels(case, knob, refine)
    nm = case.numerics
    out = []
    for level in levels:
        f = float(RATIO) ** level
        if knob == "time":
            spp = nm.steps_per_period * f
            if spp < 8 or spp != int(spp):
                raise InputError(f"numerics.steps_per_period = {nm.steps_per_period} cannot be coarsened twice by "
                                 f"{RATIO} (needs a multiple of {RATIO**2} and >= {8 * RATIO**2}); give more steps or "
                                 "refine instead")
            changes = {"steps_per_period": int(spp)}
        else:
            nc, ns = nm.chordwise * f, nm.spanwise * f
            if nc < 4 or ns < 4 or nc != int(nc) or ns != int(ns):
                raise InputError(f"numerics.chordwise = {nm.chordwise}, spanwise = {nm.spanwise} cannot be coarsened "
                                 f"twice by {RATIO} (needs multiples of {RATIO**2} and >= {4 * RATIO**2}); refine instead")
            changes = {"chordwise": int(nc), "spanwise": int(ns)}
        out.append(dataclasses.replace(case, numerics=dataclasses.replace(nm, **changes)))
    return out


def converge(case, *, knobs=KNOBS, refine: bool = False, run=None, progress=None, ensemble: int = 1) -> dict:
    """Run the ladders of ``case`` and return the analysis as a JSON-ready dict.

    Parameters
    ----------
    case : Case
        The case (the finest level unless ``refine``).
    knobs : sequence of {"time", "mesh"}
        Which ladders to run.
    refine : bool
        Refine the case twice instead of coarsening it twice.
    run : callable or None
        ``run(case) -> summary dict`` (default: a tbem.unsteady.Simulation and tbem.results.summary).
    progress : callable or None
        ``progress(knob, level, case)`` before each run (``progress(knob, level, case, member)``
        when ``ensemble`` > 1).
    ensemble : int
        Members a level (1 to MAX_ENSEMBLE): each runs :func:`ensemble_member` k of the level's case,
        and the figures are analysed by :func:`ensemble_richardson` (the module docstring).
    """
    if run is None:
        run = _run_case
    ensemble = check_ensemble(ensemble)
    ladders = {knob: ladder_cases(case, knob, refine) for knob in knobs}  # all checks before any run
    out = {"ratio": RATIO, "direction": "refine" if refine else "coarsen", "ladders": {}}
    if ensemble > 1:
        out["ensemble"] = {"members": ensemble, "speed_factors": [1.0 + k * ENSEMBLE_PERTURBATION for k in range(ensemble)]}
    for knob, cases in ladders.items():
        summaries = []  # per level, its members' summaries
        for level, c in enumerate(cases):
            members = []
            for k in range(ensemble):
                if progress is not None and ensemble == 1:
                    progress(knob, level, c)
                elif progress is not None:
                    progress(knob, level, c, k)
                members.append(run(ensemble_member(c, k)))
            summaries.append(members)
        out["ladders"][knob] = {
            "levels": list(ladder_levels(case, knob, refine)),
            "numerics": [dataclasses.asdict(c.numerics) for c in cases],
            "seconds": [math.fsum(s.get("seconds_steps", 0.0) + s.get("seconds_setup", 0.0) for s in members)
                        for members in summaries],
            "figures": {f: ensemble_richardson([[s[f] for s in members] for members in summaries]).to_dict()
                        for f in FIGURES},
            "under_resolved": under_resolved([members[0] for members in summaries]),
            "finest_warnings": list(summaries[-1][0].get("warnings", [])),
        }
    out["figures"] = {}
    for f in FIGURES:
        finest = [out["ladders"][k]["figures"][f] for k in knobs]
        def total(key):  # None (no estimate) if any ladder has none
            parts = [e[key] for e in finest]
            return None if any(x is None for x in parts) else sum(parts)

        out["figures"][f] = {"error_estimate": total("error"), "relative_error_estimate": total("relative_error")}
    return out


def under_resolved(summaries) -> list[dict]:
    """The levels (0-based, coarse to fine) whose summaries warn of an accuracy limit that the
    finest level's does not, each as {"level": k, "warnings": [...]} (the summaries' ``warnings``; a
    warning's first clause names the limit, so that is what is compared, its numbers left out:
    "chordwise = 12 panels per side" and "chordwise = 48 ..." are the same limit)."""
    def limits(s):
        return dict(zip(_limit_keys(s.get("warnings", [])), s.get("warnings", [])))

    finest = set(limits(summaries[-1]))
    out = []
    for level, s in enumerate(summaries[:-1]):
        extra = [w for key, w in limits(s).items() if key not in finest]
        if extra:
            out.append({"level": level, "warnings": extra})
    return out


def _limit_keys(warnings) -> list[str]:
    """What each warning is about: its first clause with the numbers left out."""
    return [re.sub(r"[0-9.]+", "#", w.split(":")[0]) for w in warnings]


def _run_case(case) -> dict:
    from tbem.results import summary
    from tbem.unsteady import Simulation

    sim = Simulation(case)
    sim.run()
    return summary(sim)
