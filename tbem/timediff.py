"""Backward time differences shared by the solver and the pitch laws.

The BEM's body-frame dmu/dt and the passive law's added-inertia acceleration estimate must use
the *same* differencing: the stability of the added-inertia coupling rests on the estimate
cancelling the BEM's own added-inertia term step by step (docs/method.md §7). Both call
:func:`backward_derivative`.
"""

from __future__ import annotations

from collections.abc import Sequence


def backward_derivative(current, previous: Sequence, dt: float):
    """Derivative at t_n from the value at t_n and up to two earlier values.

    Second-order BDF2, (3 f_n - 4 f_{n-1} + f_{n-2}) / (2 dt), once two earlier values exist;
    first order (f_n - f_{n-1}) / dt with one; zero with none (a start from rest: f_{-1} := f_0,
    so that the first step carries no impulsive spike).

    Parameters
    ----------
    current : float or ndarray
        f_n.
    previous : sequence
        Earlier values, oldest first; only the last two are used (f_{n-2}, f_{n-1}).
    dt : float
        Time step. [s]

    Returns
    -------
    float or ndarray
        df/dt at t_n, in the units of f per second.
    """
    if len(previous) == 0:
        return 0.0 * current
    if len(previous) == 1:
        return (current - previous[-1]) / dt
    return (3.0 * current - 4.0 * previous[-1] + previous[-2]) / (2.0 * dt)
