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
    """

    values: tuple
    order: float | None
    extrapolated: float | None
    error: float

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

        return {"values": [plain(v) for v in self.values], "order": plain(self.order),
                "extrapolated": plain(self.extrapolated), "error": plain(self.error),
                "relative_error": plain(self.relative_error)}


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


def converge(case, *, knobs=KNOBS, refine: bool = False, run=None, progress=None) -> dict:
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
        ``progress(knob, level, case)`` before each run.
    """
    if run is None:
        run = _run_case
    ladders = {knob: ladder_cases(case, knob, refine) for knob in knobs}  # all checks before any run
    out = {"ratio": RATIO, "direction": "refine" if refine else "coarsen", "ladders": {}}
    for knob, cases in ladders.items():
        summaries = []
        for level, c in enumerate(cases):
            if progress is not None:
                progress(knob, level, c)
            summaries.append(run(c))
        out["ladders"][knob] = {
            "levels": list(ladder_levels(case, knob, refine)),
            "numerics": [dataclasses.asdict(c.numerics) for c in cases],
            "seconds": [s.get("seconds_steps", 0.0) + s.get("seconds_setup", 0.0) for s in summaries],
            "figures": {f: richardson([s[f] for s in summaries]).to_dict() for f in FIGURES},
            "under_resolved": under_resolved(summaries),
            "finest_warnings": list(summaries[-1].get("warnings", [])),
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
