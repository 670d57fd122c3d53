"""The wake's two evaluations behind one interface (docs/method.md §5).

A step needs the doublet sheets twice:

* their **potential** at the body's collocation points (the wake term of the Morino right-hand
  side, D mu_w);
* their **velocity** at the wake nodes (the roll-up), together with the body's sources: every
  doublet panel as a vortex ring with a regularising core, the sources exactly.

The time loop talks only to a :class:`WakeEvaluator`. :class:`DirectEvaluator` sums every pair
with a kernel backend (Taichi or the NumPy reference), using the point forms beyond the far-field
factors; :class:`TreeEvaluator` is the Barnes-Hut treecode over the sheets' structured grids
(docs/method.md §5.7). Both are registered in :data:`WAKE_EVALUATORS`.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tbem.kernels import NO_CORE, PanelSet, VortexCore, get_backend
from tbem.kernels.panels import FAR_FIELD_FACTOR_POTENTIAL, FAR_FIELD_FACTOR_VELOCITY
from tbem.kernels.tree import LEAF_SIZE, PanelTree, check_leaf_size


@dataclass(frozen=True)
class Sheet:
    """Constant-strength panels: doublet strengths mu [m²/s] or source strengths sigma [m/s].

    Attributes
    ----------
    panels : PanelSet
        The panels, frame A. [m]
    strength : ndarray of shape (panels.num_panels,)
        mu (doublet sheets) or sigma (source sheets).
    grids : tuple of (int, int) or None
        The panels as consecutive structured grids of (rows, cols), each row-major (what the
        treecode bisects); None: one column in the given order.
    tree : PanelTree or None
        Their cluster tree, if already built (a rigid body's tree moves with it); None: built
        when the treecode needs it.
    """

    panels: PanelSet
    strength: np.ndarray
    grids: tuple | None = None
    tree: PanelTree | None = None  # the panels' cluster tree, if the caller already has it

    def grid_shapes(self) -> list:
        """The grids, or the whole sheet as one (N, 1) column."""
        return list(self.grids) if self.grids is not None else [(self.panels.num_panels, 1)]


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
    return Sheet(PanelSet.concatenate([s.panels for s in live]), np.concatenate([s.strength for s in live]),
                 tuple(g for s in live for g in s.grid_shapes()))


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
                u += self.kernels.source_velocity(points, s.panels, s.strength, far_field_factor=self.far_velocity,
                                                  core=self.core)
        sheet = _merged(doublets)
        if sheet is not None:
            u += self.kernels.doublet_velocity(points, sheet.panels, sheet.strength, core=self.core,
                                               far_field_factor=self.far_velocity)
        return u


#: Opening ratio of the treecode: a cluster of radius rho is expanded beyond rho / THETA.
THETA = 0.3
#: Trees and moments a TreeEvaluator keeps (a step of the solver uses about 8).
TREE_CACHE_ENTRIES = 12


class TreeEvaluator(WakeEvaluator):
    """Barnes-Hut treecode over the sheets' structured grids (docs/method.md §5.7).

    Each sheet's cluster tree and moments are built once, O(N), and re-used while the sheet is
    (a sheet may bring its own tree); a call walks the forest of its sheets from every receiver:
    O(M log N) instead of O(M N). The near field is exact (rings with the
    core, solid angles, source quads); the far field is the clusters' second-order expansions.

    Parameters
    ----------
    backend : {"taichi", "numpy"}
        Kernel backend of the traversal.
    core : VortexCore
        Regularisation of the rings summed exactly.
    theta : float
        Opening ratio in (0, 1); the truncation error of a cluster falls like theta³.
    leaf_size : int
        Most panels per leaf.
    """

    name = "tree"

    def __init__(self, backend: str = "taichi", core: VortexCore = NO_CORE, *, theta: float = THETA,
                 leaf_size: int = LEAF_SIZE) -> None:
        if backend == "taichi":
            from tbem.kernels import tree_moments as moments
            from tbem.kernels import treecode as kernels
        elif backend == "numpy":
            from tbem.kernels import treecode_reference as kernels
            moments = kernels
        else:
            get_backend(backend)  # raises the named error
        self.kernels = kernels
        self.moments = moments  # cluster and second area moments, on the same backend
        self.core = core
        self.theta = float(theta)
        self.leaf_size = check_leaf_size(leaf_size)
        # The last calls' trees and moments, by the identity of panels and strengths, least recently
        # used first: a step's calls hold about 10 entries (the frozen wake's tree, built for the
        # potential at the collocation points, comes back in the roll-up).
        self._trees: OrderedDict = OrderedDict()

    def _forest(self, sheets, kind: str) -> list[tuple[PanelTree, np.ndarray, np.ndarray]]:
        """(tree, strengths, moments) of each sheet. Each sheet's tree and moments are computed
        once and re-used while its panel set and strengths are (the frozen wake between the
        solve's trial calls and the roll-up; the body for its doublets and its sources). The
        sheets are walked one by one, not combined into one forest: a walk over a forest is the
        sum of its trees' walks, and combining copied every sheet's tables once a call."""
        out = []
        for s in sheets:
            if not s.panels.num_panels:
                continue
            key = (id(s.panels), id(s.strength), kind)
            hit = self._trees.get(key)
            if hit is None or hit[0] is not s.panels or hit[1] is not s.strength:
                tree = s.tree or self._trees.get(("tree", id(s.panels)), (None, None, None))[2]
                if tree is None or tree.panels is not s.panels:
                    tree = PanelTree.build(s.panels, s.grid_shapes(), self.leaf_size,
                                           second_moments=self.moments.second_area_moments)
                mom = (self.moments.charge_moments(tree, s.strength) if kind == "charge"
                       else self.moments.dipole_moments(tree, s.strength))
                hit = (s.panels, s.strength, tree, mom)
            for k, v in ((key, hit), (("tree", id(s.panels)), (s.panels, None, hit[2]))):
                self._trees[k] = v
                self._trees.move_to_end(k)
            out.append((hit[2], np.asarray(s.strength, dtype=float), hit[3]))
        while len(self._trees) > TREE_CACHE_ENTRIES:  # least recently used first (the entries hold them alive)
            self._trees.popitem(last=False)
        return out

    def potential(self, points, doublets):
        phi = np.zeros(np.asarray(points).shape[0])
        for tree, mu, mom in self._forest(doublets, "dipole"):
            phi += self.kernels.tree_doublet_potential(points, tree, mu, theta=self.theta, moments=mom)
        return phi

    def velocity(self, points, doublets, sources=()):
        u = np.zeros((np.asarray(points).shape[0], 3))
        for tree, sigma, mom in self._forest(sources, "charge"):
            u += self.kernels.tree_source_velocity(points, tree, sigma, theta=self.theta, core=self.core, moments=mom)
        for tree, mu, mom in self._forest(doublets, "dipole"):
            u += self.kernels.tree_doublet_velocity(points, tree, mu, theta=self.theta, core=self.core, moments=mom)
        return u


#: Receiver-panel pairs of one call (receivers x the panels of its sheets, doublets and sources
#: together) from which ``fast_wake = "auto"`` uses the treecode, for the potential at the
#: collocation points and for the roll-up velocity. The crossovers measured on the solver's own
#: calls (the 16 x 32 benchmark case and meshes of 4 x 8 and 8 x 16, the tree built inside the
#: timing, docs/method.md §5.7): the potential's direct sum is as fast as the treecode at about
#: 6e4 pairs (4.4 against 3.9 ms for 128 receivers x 512 panels), twice as slow at 1.6e5; the
#: velocity's at about 1.5e5 (15.4 against 16.7 ms for 99 x 1520; 7.0 against 10.3 ms at 7.1e4
#: pairs, 43.8 against 22.5 at 3.2e5). Below them the direct sum is the cheaper and the more accurate (3e-5 of the largest
#: value, against the treecode's 2e-3), so "auto" is never slower than either.
AUTO_TREE_PAIRS = {"potential": 60_000, "velocity": 150_000}


class AutoEvaluator(WakeEvaluator):
    """The direct sum for small calls, the treecode from ``thresholds`` receiver-panel pairs on
    (``fast_wake = "auto"``).

    ``calls`` counts the evaluations each one did (recorded in the run's summary).
    """

    name = "auto"

    def __init__(self, direct: WakeEvaluator, tree: WakeEvaluator, thresholds: dict | None = None) -> None:
        self.direct, self.tree = direct, tree
        self.thresholds = dict(AUTO_TREE_PAIRS if thresholds is None else thresholds)
        self.calls = {"direct": 0, "tree": 0}

    def _pick(self, kind: str, points, sheets) -> WakeEvaluator:
        pairs = np.asarray(points).shape[0] * sum(s.panels.num_panels for s in sheets)
        name = "tree" if pairs >= self.thresholds[kind] else "direct"
        self.calls[name] += 1
        return self.tree if name == "tree" else self.direct

    def potential(self, points, doublets):
        return self._pick("potential", points, doublets).potential(points, doublets)

    def velocity(self, points, doublets, sources=()):
        return self._pick("velocity", points, list(doublets) + list(sources)).velocity(points, doublets, sources)


def auto_thresholds(theta: float = THETA) -> dict:
    """The receiver-panel pairs from which "auto" takes the treecode of opening ratio ``theta``.

    AUTO_TREE_PAIRS were measured at THETA. A smaller theta opens more nodes, so the treecode's
    crossover with the direct sum moves up; the thresholds are scaled by sqrt(THETA / theta), which
    is conservative on the measurement (benchmarks/bench_wake.py on its rolled sheet at theta =
    0.06, velocity at the nodes plus potential beside them: the treecode took 0.019 / 0.082 / 0.569 s
    against the direct sum's 0.021 / 0.115 / 0.783 s at 300 / 990 / 3000 panels, so it is already
    as fast at 1e5 pairs a call, where the scaled thresholds still pick the direct sum). A larger
    theta keeps the thresholds.
    """
    scale = max(1.0, (THETA / float(theta)) ** 0.5)
    return {kind: pairs * scale for kind, pairs in AUTO_TREE_PAIRS.items()}


def evaluator_for(fast_wake: str, backend: str = "taichi", core: VortexCore = NO_CORE, *,
                  far_field: bool = True, theta: float = THETA) -> WakeEvaluator:
    """The evaluator of a ``numerics.fast_wake`` setting: "off" direct, "on" treecode, "auto" both
    (the direct sum alone on the NumPy backend, whose treecode is a parity reference); ``theta`` is
    the treecode's opening ratio (``numerics.fast_wake_opening_ratio``)."""
    direct = DirectEvaluator(backend, core, far_field=far_field)
    if fast_wake == "off" or (fast_wake == "auto" and backend == "numpy"):
        # The NumPy treecode walks every receiver in Python: a parity reference, not a fast path.
        return direct
    tree = TreeEvaluator(backend, core, theta=theta)
    if fast_wake == "on":
        return tree
    if fast_wake == "auto":
        return AutoEvaluator(direct, tree, auto_thresholds(theta))
    raise ValueError(f"fast_wake = {fast_wake!r} is unknown: choose one of ['auto', 'on', 'off']")


#: Wake evaluators by name.
WAKE_EVALUATORS: dict[str, type] = {DirectEvaluator.name: DirectEvaluator, TreeEvaluator.name: TreeEvaluator,
                                    AutoEvaluator.name: AutoEvaluator}
