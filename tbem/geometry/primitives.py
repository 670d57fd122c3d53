"""Closed verification bodies with analytic potential-flow solutions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbem.geometry.mesh import StructuredSurface
from tbem.validation import require_int, require_positive


def sphere(radius: float, num_longitude: int, num_latitude: int) -> StructuredSurface:
    """Latitude-longitude sphere, poles on the z axis, nodes on the exact surface.

    The flow tests use an onset along x, so the flow is not axisymmetric about the grid's polar
    axis and the surface gradient is exercised in both grid directions. The pole rows are quads
    with one collapsed edge (triangles), which the kernels accept.

    Parameters
    ----------
    radius : float
        Sphere radius a. [m]
    num_longitude : int
        Panels around (periodic direction i), >= 4.
    num_latitude : int
        Panels from pole to pole (direction j), >= 3.
    """
    radius = require_positive("radius", radius, unit="m")
    n_lon = require_int("num_longitude", num_longitude, minimum=4)
    n_lat = require_int("num_latitude", num_latitude, minimum=3)
    lon = 2.0 * np.pi * np.arange(n_lon + 1) / n_lon
    lon[-1] = 0.0  # close the ring exactly
    polar = np.pi * np.arange(n_lat + 1)[::-1] / n_lat  # j = 0 at the south pole
    lo, po = np.meshgrid(lon, polar, indexing="ij")
    nodes = radius * np.stack([np.sin(po) * np.cos(lo), np.sin(po) * np.sin(lo), np.cos(po)], axis=-1)
    nodes[:, 0] = [0.0, 0.0, -radius]
    nodes[:, -1] = [0.0, 0.0, radius]
    return StructuredSurface(nodes, periodic_i=True)


@dataclass(frozen=True)
class NonLiftingBody:
    """A closed body with no trailing edge: no Kutta condition and no wake (verification cases).

    It offers what :class:`tbem.unsteady.Simulation` asks of a body: the surface in the body frame
    (origin on the pitch axis), the trailing-edge bookkeeping (empty here) and a length scale.

    Attributes
    ----------
    surface : StructuredSurface
        The body, outward normals. [m]
    reference_length : float
        Length scale of the body (e.g. the diameter). [m]
    """

    surface: StructuredSurface
    reference_length: float

    num_strips = 0

    @property
    def te_lower(self) -> np.ndarray:
        """No trailing-edge panels."""
        return np.zeros(0, dtype=int)

    te_upper = te_lower

    @property
    def te_nodes(self) -> np.ndarray:
        """No trailing-edge nodes, shape (0, 3)."""
        return np.zeros((0, 3))

    def te_bisector(self) -> np.ndarray:
        """No trailing edge, shape (0, 3)."""
        return np.zeros((0, 3))


def sphere_body(radius: float, num_longitude: int, num_latitude: int) -> NonLiftingBody:
    """A :func:`sphere` as a body the unsteady solver can move (centre on the pitch axis)."""
    return NonLiftingBody(sphere(radius, num_longitude, num_latitude), 2.0 * radius)
