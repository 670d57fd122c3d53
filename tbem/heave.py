"""Heave histories: the paper's sinusoid, or a measured time series (e.g. a ship's bow motion).

Both give ``derivatives(t) -> (h, hdot, hddot, hdddot)`` in m, m/s, m/s², m/s³ (the third
derivative feeds the analytic pitch acceleration of the active law). A series is read from a
CSV file of (t [s], h [m]) rows and interpolated by a quintic spline (C⁴, so hddot and hdddot
are continuous); it must be finite, strictly increasing in time, cover the run, and be sampled
at least as finely as twice the simulation time step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tbem.validation import InputError, show


@dataclass(frozen=True)
class SinusoidalHeave:
    """h(t) = h0 sin(omega t). amplitude h0 [m], frequency f [Hz]."""

    amplitude: float
    frequency: float

    @property
    def omega(self) -> float:
        """Circular frequency 2 pi f. [rad/s]"""
        return 2.0 * math.pi * self.frequency

    def derivatives(self, t: float) -> tuple[float, float, float, float]:
        """(h, hdot, hddot, hdddot) at t [s]."""
        w, a = self.omega, self.amplitude
        s, c = math.sin(w * t), math.cos(w * t)
        return a * s, a * w * c, -a * w * w * s, -a * w**3 * c

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(h, hdot, hddot) at t [s]."""
        return self.derivatives(t)[:3]

    def describe(self) -> dict:
        return {"heave": "sinusoidal", "amplitude": self.amplitude, "frequency": self.frequency}


class TabulatedHeave:
    """Heave from samples (t_k, h_k), interpolated by a quintic spline.

    Parameters
    ----------
    times, heights : array_like of shape (K,)
        Samples; times strictly increasing. [s], [m]
    source : str
        Where the samples came from (recorded in the outputs).
    """

    def __init__(self, times, heights, source: str = "array") -> None:
        from scipy.interpolate import make_interp_spline

        t = np.asarray(times, dtype=float)
        h = np.asarray(heights, dtype=float)
        if t.ndim != 1 or t.shape != h.shape or t.size < 6:
            raise InputError(f"heave series {source!r}: need two equal-length columns (t, h) with >= 6 rows, "
                             f"got shapes {t.shape} and {h.shape}")
        bad = ~(np.isfinite(t) & np.isfinite(h))
        if bad.any():
            raise InputError(f"heave series {source!r}: row {int(np.argmax(bad)) + 1} is not finite "
                             f"(t = {show(t[bad][0])}, h = {show(h[bad][0])})")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise InputError(f"heave series {source!r}: time must increase strictly, but row {k + 2} has "
                             f"t = {show(t[k + 1])} after t = {show(t[k])}")
        self.times, self.heights, self.source = t, h, source
        self._spline = make_interp_spline(t, h, k=5)
        self._derivs = [self._spline.derivative(n) for n in (1, 2, 3)]

    @classmethod
    def from_csv(cls, path: str | Path) -> "TabulatedHeave":
        """Read a CSV of (t, h) rows; a non-numeric first row is taken as a header."""
        path = Path(path)
        if not path.exists():
            raise InputError(f"heave series {str(path)!r} does not exist")
        rows = []
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            cells = [c.strip() for c in line.split(",")]
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            try:
                values = [float(c) for c in cells]
            except ValueError:
                if rows or number > 1:
                    raise InputError(f"heave series {str(path)!r}: line {number} is not two numbers: {line!r}") from None
                continue  # header
            if len(values) != 2:
                raise InputError(f"heave series {str(path)!r}: line {number} has {len(values)} columns, expected 2 (t, h)")
            rows.append(values)
        data = np.array(rows, dtype=float).reshape(-1, 2)
        return cls(data[:, 0], data[:, 1], source=str(path))

    def check_covers(self, duration: float, dt: float) -> None:
        """Raise InputError unless the series spans [0, duration] sampled at least every 2 dt."""
        if self.times[0] > 0.0 or self.times[-1] < duration:
            raise InputError(f"heave series {self.source!r} spans [{self.times[0]:g}, {self.times[-1]:g}] s but the run "
                             f"needs [0, {duration:g}] s")
        spacing = float(np.max(np.diff(self.times)))
        if spacing > 2.0 * dt:
            raise InputError(f"heave series {self.source!r} is too coarse for the time step: samples up to "
                             f"{spacing:g} s apart, allowed <= 2 dt = {2 * dt:g} s")

    def derivatives(self, t: float) -> tuple[float, float, float, float]:
        """(h, hdot, hddot, hdddot) at t [s]."""
        return (float(self._spline(t)),) + tuple(float(d(t)) for d in self._derivs)

    def __call__(self, t: float) -> tuple[float, float, float]:
        return self.derivatives(t)[:3]

    def describe(self) -> dict:
        return {"heave": "series", "source": self.source, "samples": int(self.times.size)}


def heave_from_case(case, duration: float, dt: float):
    """The heave history a case describes: its measured series (checked to cover ``duration`` [s]
    at the time step ``dt`` [s]) or the sinusoid h0 sin(2 pi f t)."""
    if case.heave.series is not None:
        heave = TabulatedHeave.from_csv(case.heave.series)
        heave.check_covers(duration, dt)
        return heave
    return SinusoidalHeave(case.heave.amplitude, case.frequency)
