"""Backward time differences shared by the solver and the pitch laws.

The BEM's body-frame dmu/dt and the passive law's added-inertia acceleration estimate must use
the *same* differencing: the stability of the added-inertia coupling rests on the estimate
cancelling the BEM's own added-inertia term step by step (docs/method.md §7). Both call
:func:`backward_derivative`.
"""

from __future__ import annotations

from collections.abc import Sequence


def backward_derivative(current, previous: Sequence, dt: float, previous_dt: float | None = None):
    """Derivative at t_n from the value at t_n and up to two earlier values.

    Second-order BDF2, (3 f_n - 4 f_{n-1} + f_{n-2}) / (2 dt), once two earlier values exist;
    first order (f_n - f_{n-1}) / dt with one; zero with none (a start from rest: f_{-1} := f_0,
    so that the first step carries no impulsive spike). With a different earlier step
    h_2 = ``previous_dt`` (a schedule refined around the active law's dwells, :mod:`tbem.schedule`),
    the variable-step BDF2 with omega = dt / h_2:
    [(1 + 2 omega) / (1 + omega) f_n - (1 + omega) f_{n-1} + omega² / (1 + omega) f_{n-2}] / dt,
    second order and zero-stable for omega < 1 + sqrt 2 (the schedules keep omega <= 2).

    Parameters
    ----------
    current : float or ndarray
        f_n.
    previous : sequence
        Earlier values, oldest first; only the last two are used (f_{n-2}, f_{n-1}).
    dt : float
        Time step t_n - t_{n-1}. [s]
    previous_dt : float or None
        t_{n-1} - t_{n-2} (None: ``dt``, the uniform step). [s]

    Returns
    -------
    float or ndarray
        df/dt at t_n, in the units of f per second.
    """
    if len(previous) == 0:
        return 0.0 * current
    if len(previous) == 1:
        return (current - previous[-1]) / dt
    if previous_dt is None or previous_dt == dt:
        return (3.0 * current - 4.0 * previous[-1] + previous[-2]) / (2.0 * dt)
    w = dt / previous_dt
    return ((1.0 + 2.0 * w) / (1.0 + w) * current - (1.0 + w) * previous[-1]
            + (w * w / (1.0 + w)) * previous[-2]) / dt


def extrapolate(previous: Sequence, step: float, ahead: float):
    """f at t_{n-1} + ``ahead`` from its last two values, f_{n-2} and f_{n-1}, ``step`` apart
    (linear: exact for a linear f, second order otherwise).

    Used to restart the differencing at an instant t_s inside the step after t_{n-1}, where f's
    slope jumps (the active law's switches on a refined schedule: tbem.unsteady, docs/method.md
    §12.4). The samples after t_s are then differenced from f(t_s) instead of across the kink:
    :func:`backward_derivative` with ``[f(t_s)]`` and dt = t_n - t_s is first order at t_n, and
    with ``[f(t_s), f_n]`` and previous_dt = t_n - t_s the variable-step BDF2 at t_{n+1}.
    """
    older, newer = previous[-2], previous[-1]
    return newer + (ahead / step) * (newer - older)
