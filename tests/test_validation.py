"""Input checks: every message names the parameter, its value and the allowed range."""

import math

import pytest

from tbem.kernels import VortexCore
from tbem.validation import InputError, require_choice, require_int, require_positive, require_real


def test_messages_name_value_and_range():
    with pytest.raises(InputError, match=r"span = -1.0 is invalid: allowed range is \(0, inf\) \[m\]"):
        require_positive("span", -1.0, unit="m")
    with pytest.raises(InputError, match="must be finite"):
        require_real("alpha", math.nan)
    with pytest.raises(InputError, match="expected a real number"):
        require_real("alpha", "5")
    with pytest.raises(InputError, match=r"\[4, inf\)"):
        require_int("num_chordwise", 3, minimum=4)
    with pytest.raises(InputError, match="expected an integer"):
        require_int("num_chordwise", 4.5, minimum=4)
    with pytest.raises(InputError, match="choose one of"):
        require_choice("law", "magic", {"harmonic", "passive"})
    assert require_int("n", 5.0, minimum=4) == 5
    assert require_real("x", 1, minimum=0, maximum=1) == 1.0
    with pytest.raises(InputError):
        require_real("x", 1, minimum=0, maximum=1, include_maximum=False)
    with pytest.raises(InputError):
        require_real("flag", True)


def test_core_validation():
    with pytest.raises(ValueError, match="core radius"):
        VortexCore(-0.1)
    with pytest.raises(ValueError, match="unknown"):
        VortexCore(0.1, "lamb")
    with pytest.raises(ValueError, match="exponent"):
        VortexCore(0.1, exponent=0.5)
    assert VortexCore(0.0).code == 0 and VortexCore(0.1).code == 1 and VortexCore(0.1, "rankine").code == 2
