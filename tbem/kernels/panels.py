"""Panel sets: the per-panel geometry that every influence kernel consumes.

A panel is a quadrilateral given by four corners ``P1..P4`` ordered counter-clockwise about its
unit normal ``n`` (right-hand rule), so that the vector area ``a = 1/2 (P3 - P1) x (P4 - P2)``
points along ``n``. Degenerate quads (two coincident corners, e.g. at the poles of a sphere)
are allowed. Lengths are in metres; nothing here knows about wings.

Definitions used by the kernels (docs/method.md §2-§3):

* ``centroid``: the mean of the four corners, the collocation point [Hess & Smith 1967].
* ``area_centroid``: the area-weighted centroid of the two triangles of a diagonal split, averaged
  over the two splits.
  The far-field expansions are taken about it: about the 4-node mean the far-field error
  falls only like 1/R instead of 1/R² (docs/method.md §3.5).
* ``projected``: the corners projected onto the plane through ``centroid`` normal to ``n``;
  the source kernel integrates over this flat panel (docs/method.md §3.4).
* ``diameter``: the longer of the two diagonals, ``max(|P3 - P1|, |P4 - P2|)``. The far-field
  switch distance is ``far_field_factor * diameter``, measured from ``area_centroid``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Far-field switch factors (in panel diameters) at which the point forms are within 1e-3 of the
#: exact panel influence, relative to the point-form magnitude, for flat panels of aspect ratio
#: up to ~3 (measured in tests/test_kernels_analytic.py; docs/method.md §3.5). The error falls
#: like 1/R² for flat panels and like 1/R for warped ones.
FAR_FIELD_FACTOR_POTENTIAL = 15.0
FAR_FIELD_FACTOR_VELOCITY = 25.0

#: Width of the blend from the exact to the point form, as a fraction of the switch distance:
#: between R and (1 + BLEND) R diameters a smoothstep blends the two, so every kernel is
#: continuous in the receiver position (both backends use this one value).
BLEND = 0.2
#: Width of the blend of the newest panel's next sub-row merge (linear_strip_potential), as a
#: fraction of the way to its threshold: within it the merged sub-rows reach up to
#: 1 / (1 - MERGE_BAND) times eta * dist.
MERGE_BAND = 0.2

# Rows of PanelSet.table (structure of arrays, one column per panel); both backends index by these.
ROW_CORNERS = 0  # 12 rows: corner k, component c at 3 k + c
ROW_PROJECTED = 12  # 12 rows, the same for the projected corners
ROW_AREA_CENTROID = 24  # 3 rows
ROW_NORMAL = 27  # 3 rows
ROW_AREA = 30
ROW_DIAMETER = 31
TABLE_ROWS = 32


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of (3, N) component rows (each component as np.cross computes it, bitwise)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _norm_rows(a: np.ndarray) -> np.ndarray:
    """|a| of (3, N) component rows: ``np.linalg.norm(a.T, axis=1)``, bitwise (its sum runs x + y + z in order)."""
    return np.sqrt((a[0] * a[0] + a[1] * a[1]) + a[2] * a[2])


def far_field_squared(far_field_factor: float | None) -> float | None:
    """Check a far-field factor and return its square (None: every evaluation exact).

    Raises
    ------
    ValueError
        Unless ``far_field_factor`` is None or a finite number > 1 (panel diameters).
    """
    if far_field_factor is None:
        return None
    if not (np.isfinite(far_field_factor) and far_field_factor > 1.0):
        raise ValueError(f"far_field_factor = {far_field_factor!r} is invalid: it must be None or a finite number > 1")
    return float(far_field_factor) ** 2


@dataclass(frozen=True)
class PanelSet:
    """Geometry of ``N`` quadrilateral panels, all arrays C-contiguous float64.

    Attributes
    ----------
    corners : ndarray of shape (N, 4, 3)
        True corners, counter-clockwise about ``normal``. [m]
    projected : ndarray of shape (N, 4, 3)
        Corners projected onto the mean plane of the panel. [m]
    centroid : ndarray of shape (N, 3)
        Mean of the four corners (collocation point). [m]
    area_centroid : ndarray of shape (N, 3)
        Area-weighted centroid, centre of the far-field expansions. [m]
    normal : ndarray of shape (N, 3)
        Unit normal along the vector area. [-]
    area : ndarray of shape (N,)
        ``|a|`` with ``a = 1/2 (P3 - P1) x (P4 - P2)``. [m²]
    diameter : ndarray of shape (N,)
        Longer diagonal, the length scale of the far-field switch. [m]
    table : ndarray of shape (32, N)
        Everything above packed structure-of-arrays for the kernels (unit-stride loads over
        panels, about 35% faster than (N, 4, 3) here): rows 0-11 corners (3 k + xyz),
        12-23 projected corners, 24-26 area centroid, 27-29 normal, 30 area, 31 diameter.
    """

    corners: np.ndarray
    projected: np.ndarray
    centroid: np.ndarray
    area_centroid: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    diameter: np.ndarray
    table: np.ndarray

    @property
    def num_panels(self) -> int:
        """Number of panels ``N``."""
        return self.corners.shape[0]

    @property
    def vector_area(self) -> np.ndarray:
        """Vector areas ``a = A n``, ndarray of shape (N, 3). [m²]"""
        return self.normal * self.area[:, None]

    @classmethod
    def from_corners(cls, corners: np.ndarray) -> "PanelSet":
        """Build the panel geometry from an (N, 4, 3) array of corners.

        Parameters
        ----------
        corners : array_like of shape (N, 4, 3)
            Corners P1..P4 of each panel, counter-clockwise about the intended normal. [m]

        Raises
        ------
        ValueError
            If the shape is wrong, a coordinate is not finite, or a panel has zero area.
        """
        corners = np.ascontiguousarray(corners, dtype=np.float64)
        if corners.ndim != 3 or corners.shape[1:] != (4, 3):
            raise ValueError(f"corners must have shape (N, 4, 3), got {corners.shape}")
        if not np.all(np.isfinite(corners)):
            raise ValueError("corners contain NaN or infinite coordinates")
        # The arithmetic runs on (3, N) component rows, the layout of ``table``, instead of strided
        # views of the (N, 4, 3) corners: a wake sheet is built every step (measured A/B in one
        # process beside two sweep workers: 4.7 against 3.2 ms for 2944 panels). The sums are
        # written in the order NumPy's (N, 3) reductions take, so every field is bitwise what the
        # row-wise form gave (tests/test_panelset.py; the regression pins of a free wake hang on it).
        ct = np.ascontiguousarray(corners.transpose(1, 2, 0))  # (4, 3, N): corner k, component c
        p1, p2, p3, p4 = ct
        d13 = p3 - p1
        d24 = p4 - p2
        vector_area = 0.5 * _cross_rows(d13, d24)
        area = _norm_rows(vector_area)
        if corners.shape[0] and np.min(area) <= 0.0:
            bad = int(np.argmin(area))
            raise ValueError(f"panel {bad} has zero area (corners {corners[bad].tolist()})")
        normal = vector_area / area
        centroid = (((p1 + p2) + p3) + p4) / 4.0  # corners.mean(axis=1), bitwise
        # Area-weighted centroid, averaged over both diagonal splits: a warped quad's centroid then
        # does not depend on which corner is called P1, so mirror-image panels have mirror-image
        # centroids (exact symmetry of the far-field forms; the solid angle off the panel does
        # not depend on the split at all).
        def split_centroid(a, b, c, d):
            t1 = 0.5 * _norm_rows(_cross_rows(b - a, c - a))
            t2 = 0.5 * _norm_rows(_cross_rows(c - a, d - a))
            return ((a + b + c) * t1 + (a + c + d) * t2) / (3.0 * (t1 + t2))

        area_centroid = 0.5 * (split_centroid(p1, p2, p3, p4) + split_centroid(p2, p3, p4, p1))
        centroid, normal = np.ascontiguousarray(centroid.T), np.ascontiguousarray(normal.T)  # (N, 3)
        # The projection's dot product stays the (N, 4, 3) einsum: its summation order is the
        # einsum's own (SIMD), which plain sums do not reproduce bitwise.
        offset = np.einsum("nkc,nc->nk", corners - centroid[:, None, :], normal)
        projected = corners - offset[:, :, None] * normal[:, None, :]
        diameter = np.maximum(_norm_rows(d13), _norm_rows(d24))
        table = np.empty((TABLE_ROWS, corners.shape[0]))  # the row order of ROW_* above
        table[ROW_CORNERS:ROW_CORNERS + 12] = ct.reshape(12, -1)
        table[ROW_PROJECTED:ROW_PROJECTED + 12] = projected.reshape(-1, 12).T
        table[ROW_AREA_CENTROID:ROW_AREA_CENTROID + 3] = area_centroid
        table[ROW_NORMAL:ROW_NORMAL + 3] = normal.T
        table[ROW_AREA] = area
        table[ROW_DIAMETER] = diameter
        return cls(
            corners=corners,
            projected=projected,
            centroid=centroid,
            area_centroid=np.ascontiguousarray(area_centroid.T),
            normal=normal,
            area=area,
            diameter=diameter,
            table=table,
        )

    def moved(self, rotation: np.ndarray, translation: np.ndarray) -> "PanelSet":
        """The panels after the rigid motion x -> R x + t (nothing recomputed: areas and diameters
        are invariant, points and normals move). [m]"""
        R = np.asarray(rotation, dtype=np.float64)
        t = np.asarray(translation, dtype=np.float64)

        def point(x):
            return np.ascontiguousarray(x @ R.T + t)

        corners, projected = point(self.corners), point(self.projected)
        area_centroid, normal = point(self.area_centroid), np.ascontiguousarray(self.normal @ R.T)
        table = np.concatenate([corners.reshape(-1, 12).T, projected.reshape(-1, 12).T, area_centroid.T, normal.T,
                                self.area[None], self.diameter[None]])
        return PanelSet(corners=corners, projected=projected, centroid=point(self.centroid),
                        area_centroid=area_centroid, normal=normal, area=self.area, diameter=self.diameter,
                        table=np.ascontiguousarray(table))

    @classmethod
    def concatenate(cls, sets) -> "PanelSet":
        """One PanelSet of several, in order (no geometry is recomputed)."""
        sets = list(sets)
        fields = ("corners", "projected", "centroid", "area_centroid", "normal", "area", "diameter")
        parts = {f: np.ascontiguousarray(np.concatenate([getattr(s, f) for s in sets])) for f in fields}
        return cls(**parts, table=np.ascontiguousarray(np.concatenate([s.table for s in sets], axis=1)))

    def non_planarity(self) -> np.ndarray:
        """Warp of each panel, ``max_k |(P_k - c)·n| / sqrt(A)``, ndarray of shape (N,). [-]"""
        offset = np.einsum("nkc,nc->nk", self.corners - self.centroid[:, None, :], self.normal)
        return np.max(np.abs(offset), axis=1) / np.sqrt(self.area)


def as_points(points: np.ndarray) -> np.ndarray:
    """Return ``points`` as a C-contiguous float64 array of shape (M, 3), or raise ValueError."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (M, 3), got {pts.shape}")
    return pts


def as_strengths(values: np.ndarray, num: int, name: str) -> np.ndarray:
    """Return per-element strengths as a contiguous float64 (num,) array, or raise ValueError."""
    arr = np.ascontiguousarray(values, dtype=np.float64)
    if arr.shape != (num,):
        raise ValueError(f"{name} must have shape ({num},), got {arr.shape}")
    return arr
