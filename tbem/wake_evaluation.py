"""The wake's two evaluations behind one interface (docs/method.md §5).

A step needs the doublet sheets twice:

* their **potential** at the body's collocation points (the wake term of the Morino right-hand
  side, D mu_w);
* their **velocity** at the wake nodes (the roll-up), together with the body's sources: every
  doublet panel as a vortex ring with a regularising core, the sources exactly.

The time loop talks only to a :class:`WakeEvaluator`. :class:`DirectEvaluator` sums every pair
with a kernel backend (Taichi or the NumPy reference), using the point forms beyond the far-field
factors; a fast far-field scheme plugs in as another evaluator with the same two methods and is
registered in :data:`WAKE_EVALUATORS`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tbem.kernels import NO_CORE, PanelSet, VortexCore, get_backend
from tbem.kernels.panels import FAR_FIELD_FACTOR_POTENTIAL, FAR_FIELD_FACTOR_VELOCITY


@dataclass(frozen=True)
class Sheet:
    """Constant-strength panels: doublet strengths mu [m²/s] or source strengths sigma [m/s].

    Attributes
    ----------
    panels : PanelSet
        The panels, frame A. [m]
    strength : ndarray of shape (panels.num_panels,)
        mu (doublet sheets) or sigma (source sheets).
    """

    panels: PanelSet
    strength: np.ndarray


class WakeEvaluator:
    """Interface of the wake evaluations; subclasses implement both methods.

    ``potential(points, doublets)`` returns (M,) [m²/s]; ``velocity(points, doublets, sources)``
    returns the perturbation velocity (M, 3) [m/s] (the onset U e_x is not included).
    """

    name = "base"

    def potential(self, points: np.ndarray, doublets: Sequence[Sheet]) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def velocity(self, points: np.ndarray, doublets: Sequence[Sheet], sources: Sequence[Sheet] = ()) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


def _merged(sheets: Sequence[Sheet]) -> Sheet | None:
    """One sheet of all non-empty sheets (one kernel launch instead of several)."""
    live = [s for s in sheets if s.panels.num_panels]
    if not live:
        return None
    if len(live) == 1:
        return live[0]
    return Sheet(PanelSet.concatenate([s.panels for s in live]), np.concatenate([s.strength for s in live]))


class DirectEvaluator(WakeEvaluator):
    """Every receiver-panel pair, with the point forms beyond the far-field factors.

    Parameters
    ----------
    backend : {"taichi", "numpy"}
        Kernel backend.
    core : VortexCore
        Regularisation of the doublet rings in the roll-up velocity.
    far_field : bool
        Use the point source / point doublet beyond ``FAR_FIELD_FACTOR_POTENTIAL`` (potential)
        and ``FAR_FIELD_FACTOR_VELOCITY`` (velocity) panel diameters; False is exact everywhere.
    """

    name = "direct"

    def __init__(self, backend: str = "taichi", core: VortexCore = NO_CORE, *, far_field: bool = True) -> None:
        self.kernels = get_backend(backend)
        self.core = core
        self.far_potential = FAR_FIELD_FACTOR_POTENTIAL if far_field else None
        self.far_velocity = FAR_FIELD_FACTOR_VELOCITY if far_field else None

    def potential(self, points, doublets):
        sheet = _merged(doublets)
        if sheet is None:
            return np.zeros(np.asarray(points).shape[0])
        return self.kernels.doublet_potential(points, sheet.panels, sheet.strength, far_field_factor=self.far_potential)

    def velocity(self, points, doublets, sources=()):
        u = np.zeros((np.asarray(points).shape[0], 3))
        for s in sources:
            if s.panels.num_panels:
                u += self.kernels.source_velocity(points, s.panels, s.strength, far_field_factor=self.far_velocity)
        sheet = _merged(doublets)
        if sheet is not None:
            u += self.kernels.doublet_velocity(points, sheet.panels, sheet.strength, core=self.core,
                                               far_field_factor=self.far_velocity)
        return u


#: Wake evaluators by name (``numerics.wake_evaluator`` later; "direct" today).
WAKE_EVALUATORS: dict[str, type] = {DirectEvaluator.name: DirectEvaluator}
