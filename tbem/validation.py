"""Input checks with messages that name the parameter, its value and the allowed range.

Every user-facing entry point (functions, case files, the CLI) validates through these helpers,
so a bad value fails early with one consistent kind of message, e.g.::

    span = -1.0 is invalid: allowed range is (0, inf) [m]

The CLI turns :class:`InputError` into exit code 2.
"""

from __future__ import annotations

import math
import numbers


class InputError(ValueError):
    """An input parameter is missing, of the wrong type, or outside its allowed range."""


def show(value) -> str:
    """A value as the user typed it: NumPy scalars print as plain numbers (2.0, not np.float64(2.0))."""
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:
        value = value.item()
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**30:
        digits = str(abs(value))  # a TOML integer can have any length: not all of it in a message
        return f"{'-' if value < 0 else ''}{digits[0]}.{digits[1:4]}e+{len(digits) - 1} (an integer of {len(digits)} digits)"
    return repr(value)


def _fmt(value: float) -> str:
    return "inf" if value == math.inf else ("-inf" if value == -math.inf else f"{value:g}")


def require_real(name: str, value, *, minimum: float = -math.inf, maximum: float = math.inf,
                 include_minimum: bool = True, include_maximum: bool = True, unit: str = "-") -> float:
    """Return ``value`` as a float after checking that it is finite and in range.

    Parameters
    ----------
    name : str
        Parameter name as the user types it (e.g. ``"span"``).
    value : object
        The value to check.
    minimum, maximum : float
        Range bounds.
    include_minimum, include_maximum : bool
        Whether the bounds themselves are allowed.
    unit : str
        Unit shown in the message.

    Raises
    ------
    InputError
        If the value is not a real number, is NaN or infinite, or is out of range.
    """
    lo = "[" if include_minimum and math.isfinite(minimum) else "("
    hi = "]" if include_maximum and math.isfinite(maximum) else ")"
    allowed = f"allowed range is {lo}{_fmt(minimum)}, {_fmt(maximum)}{hi} [{unit}]"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} = {show(value)} is invalid: expected a real number; {allowed}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range (TOML integers have no bound)
        x = math.inf if value > 0 else -math.inf
    if not math.isfinite(x):
        raise InputError(f"{name} = {show(value)} is invalid: it must be finite; {allowed}")
    below = x < minimum or (x == minimum and not include_minimum)
    above = x > maximum or (x == maximum and not include_maximum)
    if below or above:
        raise InputError(f"{name} = {show(value)} is invalid: {allowed}")
    return x


def require_positive(name: str, value, *, unit: str = "-") -> float:
    """Return ``value`` as a float after checking that it is finite and > 0."""
    return require_real(name, value, minimum=0.0, include_minimum=False, unit=unit)


def require_int(name: str, value, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as an int after checking its type and range."""
    lo = "-inf" if minimum is None else str(minimum)
    hi = "inf" if maximum is None else str(maximum)
    allowed = f"allowed range is [{lo}, {hi}{']' if maximum is not None else ')'} (integer)"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer():
            value = int(value)
        else:
            raise InputError(f"{name} = {show(value)} is invalid: expected an integer; {allowed}")
    v = int(value)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise InputError(f"{name} = {show(value)} is invalid: {allowed}")
    return v


def require_text(name: str, value) -> str:
    """Return ``value`` after checking that it is a string."""
    if not isinstance(value, str):
        raise InputError(f"{name} = {show(value)} is invalid: expected a string (in quotes), got {type(value).__name__}")
    return value


def require_choice(name: str, value, choices) -> str:
    """Return ``value`` after checking that it is one of ``choices`` (strings)."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{name} = {show(value)} is unknown: choose one of {sorted(choices)}")
    return value
