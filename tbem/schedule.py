"""The step instants of a run: uniform, or refined only around the active pitch law's dwells.

docs/method.md §5.5, §12.4. The active law holds theta = 0 while |hdot| <= U tan A, a dwell near
each heave extreme that lasts asin(tan A / (pi St)) / pi of a period (1.0% at A = 4 deg, St 0.7),
and its pitch rate jumps at both ends. The dwell, not the rest of the period, sets the step the law
needs (about three steps across it, :data:`tbem.accuracy.ACTIVE_LAW_DWELL_STEPS`). A uniform step
short enough for it costs about the square of the steps (the wake grows with them: 304 steps a
period at A = 4 deg, St 0.7), so :func:`dwell_schedule` keeps the base step ``T / steps_per_period``
everywhere else and splits by ``refinement`` = m (a power of 2) every base step that lies within
T/40 of a dwell (:data:`WINDOW`: fixed in time, so that halving the base step halves every step).
The base steps on either side of such a window are split geometrically,
(1/2, 1/4, ..., 1/m, 1/m) of a base step going in and the reverse going out, so that neighbouring
steps never differ by more than a factor 2: variable-step BDF2 (:func:`tbem.timediff.backward_derivative`)
is zero-stable only below a ratio of 1 + sqrt 2. Inside the window each switch of the law (an end
of a dwell) lies at the middle of a step of dt / m, with a step as long on either side, and the rest
of the window is split evenly into steps of about dt / m (:func:`_centred_steps`): where a switch
falls in its step otherwise changes from one rung of a ladder to the next, and so did the error it
makes (docs/method.md §12.4).

The schedule is the same in every period (the heave is periodic), so a period always holds the
same number of samples, :attr:`TimeSchedule.per_period`. The means over a period are then
trapezoid sums, weight (h_{n-1} + h_n) / 2 per sample (:attr:`TimeSchedule.weights`; the uniform
schedule keeps the plain sample mean, bitwise).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: Half-width of the refined window beyond each end of a dwell, as a fraction of the period: fixed in
#: time, so that halving the base step halves every step of the schedule (a consistent refinement, as
#: a Richardson ladder needs; a window of one base step shrank with it, and the steps just outside it
#: kept their length from one rung to the next). One base step at 40 steps a period.
WINDOW = 1.0 / 40.0

#: Steps of exactly dt / m kept on either side of the step centred on a switch (:func:`_centred_steps`).
GUARD = 1

#: The refinements numerics.dwell_refinement allows (powers of 2, so that the grading into a window
#: halves the step at every stage and ends at dt / m).
REFINEMENTS = (1, 2, 4, 8, 16)


@dataclass(frozen=True)
class TimeSchedule:
    """Sample instants t_n and forward steps h_n = t_{n+1} - t_n of a run.

    Attributes
    ----------
    times : ndarray of shape (N,)
        t_n. [s]
    steps : ndarray of shape (N,)
        h_n, the step from t_n to t_{n+1}. [s]
    base : float
        The base step T / steps_per_period. [s]
    per_period : int
        Samples per period (steps_per_period when uniform).
    refinement : int
        The split of the refined base steps (1: uniform).
    """

    times: np.ndarray
    steps: np.ndarray
    base: float
    per_period: int
    refinement: int = 1

    @cached_property
    def uniform(self) -> bool:
        """True when every step is the base step."""
        return bool(np.all(self.steps == self.base))

    @cached_property
    def weights(self) -> np.ndarray:
        """Trapezoid weights (h_{n-1} + h_n) / 2 of the samples, periodic within each period (the
        first sample of a period takes the step before it from the period's last). [s]"""
        h = self.steps.reshape(-1, self.per_period)
        return (0.5 * (np.roll(h, 1, axis=1) + h)).ravel()

    def period_mean(self, values: np.ndarray, start: int, stop: int):
        """Time mean of ``values`` (samples ``start:stop``, whole periods) along its first axis: the
        sample mean when uniform (bitwise as before), else the trapezoid sum over the time."""
        v = values[start:stop]
        if self.uniform:
            return np.mean(v, axis=0)
        w = self.weights[start:stop]
        return np.tensordot(w, v, axes=(0, 0)) / np.sum(w)


def uniform_schedule(dt: float, per_period: int, periods: int) -> TimeSchedule:
    """t_n = n dt, h_n = dt: the schedule of every run before dwell refinement (bitwise)."""
    n = per_period * periods
    return TimeSchedule(np.arange(n) * dt, np.full(n, dt), dt, per_period, 1)


def dwell_schedule(law, period: float, per_period: int, periods: int, refinement: int) -> TimeSchedule:
    """The schedule refined by ``refinement`` around the dwells of ``law`` (module docstring).

    A base step k, [k dt, (k + 1) dt], is refined when it overlaps [t_a - w, t_b + w] of a dwell
    [t_a, t_b] (:meth:`tbem.pitch_laws.PitchLaw.dwells`), w = :data:`WINDOW` T; a single unrefined
    base step between two refined ones is refined too (it could not grade down and up again). With
    no dwell (another law, or the active law at a target angle that the inflow never exceeds) or
    ``refinement`` = 1 the schedule is uniform.
    """
    if refinement not in REFINEMENTS:
        raise ValueError(f"refinement = {refinement!r} must be one of {REFINEMENTS}")
    dt = period / per_period
    windows = law.dwells(period, per_period) if refinement > 1 else []  # PitchLaw.dwells
    if not windows:
        return uniform_schedule(dt, per_period, periods)
    k = np.arange(per_period)
    marked = np.zeros(per_period, dtype=bool)
    w = WINDOW * period
    for a, b in windows:
        marked |= ((k + 1) * dt > a - w) & (k * dt < b + w)
    # Close single gaps (cyclically: the schedule repeats every period).
    gap = ~marked & np.roll(marked, 1) & np.roll(marked, -1)
    marked |= gap
    m = refinement
    fine = dt / m
    down = [2.0 ** -i for i in range(1, int(np.log2(m)) + 1)] + [1.0 / m]  # 1/2, 1/4, ..., 1/m, 1/m
    switches = sorted(t for window in windows for t in window)
    steps: list[float] = []  # the steps of one period [s], from t = 0
    starts: list[float] = []  # and their instants, each summed from its base step's boundary
    i = 0
    while i < per_period:
        if marked[i]:
            j = i  # the run of refined base steps [i dt, (j + 1) dt]
            while j + 1 < per_period and marked[j + 1]:
                j += 1
            run = _centred_steps(i * dt, (j + 1) * dt, fine, switches)
            starts += _instants(i * dt, run)
            steps += run
            i = j + 1
            continue
        if marked[(i + 1) % per_period]:
            parts = down  # grading down into the window
        elif marked[i - 1]:
            parts = down[::-1]  # and up out of it
        else:
            parts = [1.0]
        piece = [part * dt for part in parts]
        starts += _instants(i * dt, piece)
        steps += piece
        i += 1
    steps_a, starts_a = np.array(steps), np.array(starts)
    samples = steps_a.size
    # The instants are summed from the boundary of the base step each piece starts on (k dt exactly,
    # as on the uniform schedule): outside the refined runs every base step's boundary is a boundary of
    # the schedule, inside a run only its ends are, so the sums never carry round-off beyond a run.
    period_index = np.repeat(np.arange(periods), samples)
    times = (period_index * per_period * dt) + np.tile(starts_a, periods)
    return TimeSchedule(times, np.tile(steps_a, periods), dt, samples, m)


def _instants(start: float, steps: list[float]) -> list[float]:
    """The instants at which ``steps`` begin, from ``start`` [s]."""
    return list(start + np.concatenate(([0.0], np.cumsum(steps)[:-1])))


def _centred_steps(start: float, stop: float, fine: float, switches) -> list[float]:
    """Steps of about ``fine`` from ``start`` to ``stop`` [s], each switch instant inside at the middle
    of its step and that step's neighbours as long as it (docs/method.md §12.4).

    Where a pitch-rate jump falls in its step matters twice. A trapezoid mean over a jump J of the
    integrand (the pitch power -M_theta theta' jumps by about 700 W on the paper's A = 7 deg case) errs
    by J h (phi - 1/2), phi the jump's place in its step; and the BDF2 derivative of mu at the two
    samples after a switch straddles the kink and fast onset that the jump leaves in mu, with an error
    that depends on phi and on the ratios of the steps there. On a ladder of the plain dt / m steps phi
    changed from rung to rung (0.34, 0.68, 0.36, 0.72 at 40-320 base steps on that case), so neither
    error fell regularly. Here phi = 1/2 and the steps on either side of the switch's step equal it
    (GUARD), so both errors are the same fraction of a step on every rung. The rest of the run between
    those steps and its ends is split evenly into round(L / fine) steps, each within [1/2, 3/2] of
    ``fine``. A dwell shorter than 3.5 steps of ``fine`` has no room for the guards and keeps only the
    centring; one shorter than 1.5 keeps the plain steps of ``fine`` (and the solver then differences
    across its switches, tbem.unsteady.Simulation._rate_jumps).
    """
    inside = [s for s in switches if start < s < stop]
    for guard in range(GUARD, -1, -1):
        nodes = [start]
        for s in inside:
            nodes += [s - (0.5 + guard) * fine, s + (0.5 + guard) * fine]
        nodes.append(stop)
        gaps = np.diff(nodes)
        if inside and np.all(gaps[::2] >= 0.5 * fine):
            break
    else:
        return [fine] * int(round((stop - start) / fine))
    out: list[float] = []
    for k, gap in enumerate(gaps):
        if k % 2:  # a switch's step and its guards
            out += [fine] * (2 * guard + 1)
        else:
            count = max(1, int(round(gap / fine)))
            out += [gap / count] * count
    return out


def schedule_for(case, law) -> TimeSchedule:
    """The schedule of a case: uniform, or refined around the law's dwells by
    ``numerics.dwell_refinement`` (None: 1)."""
    nm = case.numerics
    period = 1.0 / case.frequency
    m = nm.dwell_refinement or 1
    if m == 1 or getattr(law, "implicit", False):
        return uniform_schedule(period / nm.steps_per_period, nm.steps_per_period, nm.periods)
    return dwell_schedule(law, period, nm.steps_per_period, nm.periods, m)
