"""Vortex-core models that desingularise the Biot-Savart law of a straight segment.

docs/method.md §5.4: the segment kernel ``K = (r1 x r2) r0·(r1/|r1| - r2/|r2|) / |r1 x r2|²`` is
regularised as

* Vatistas (order n): ``|r1 x r2|²`` -> ``(|r1 x r2|^{2n} + (r_c |r0|)^{2n})^{1/n}``
  [Vatistas, Kozel & Mih 1991]; ``n = 1`` is the Scully core, ``n = 2`` the default, and
  ``n -> inf`` tends to the Rankine core;
* Rankine: ``|r1 x r2|²`` -> ``max(|r1 x r2|², (r_c |r0|)²)``, solid-body rotation inside r_c;
* Rosenhead-Moore: ``|r1 x r2|²`` -> ``|r1 x r2|² + (r_c |r0|)²`` and ``|r_i|`` ->
  ``sqrt(|r_i|² + r_c²)``: the exact integral along the segment of the radial kernel
  ``(|x - y|² + r_c²)^(-3/2)`` [Rosenhead 1930; Moore 1972], so two segments' mutual velocities
  depend on their separations only and a closed vortex system exerts no net force on itself
  (the perpendicular-distance cores above break that symmetry);
* none: the singular law (a point on the segment line gets zero velocity).

``|r1 x r2| / |r0|`` is the distance of the point from the segment line, so ``r_c`` is a
core radius in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

CORE_MODELS = {"none": 0, "vatistas": 1, "rankine": 2, "rosenhead": 3}


@dataclass(frozen=True)
class VortexCore:
    """Desingularisation of the segment Biot-Savart law.

    Parameters
    ----------
    radius : float
        Core radius r_c; 0 gives the singular law whatever the model. [m]
    model : {"vatistas", "rankine", "rosenhead", "none"}
        Core profile, default "vatistas".
    exponent : float
        Vatistas order n >= 1, default 2. Ignored by the other models. [-]
    """

    radius: float = 0.0
    model: str = "vatistas"
    exponent: float = 2.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius >= 0.0):
            raise ValueError(f"core radius = {self.radius!r} is invalid: it must be finite and >= 0 [m]")
        if self.model not in CORE_MODELS:
            raise ValueError(f"core model = {self.model!r} is unknown: choose one of {sorted(CORE_MODELS)}")
        if not (math.isfinite(self.exponent) and self.exponent >= 1.0):
            raise ValueError(f"Vatistas exponent = {self.exponent!r} is invalid: it must be finite and >= 1")

    @property
    def code(self) -> int:
        """Integer code passed to the kernels (0 none, 1 Vatistas, 2 Rankine, 3 Rosenhead-Moore)."""
        return 0 if self.radius == 0.0 else CORE_MODELS[self.model]


NO_CORE = VortexCore(0.0, "none")
