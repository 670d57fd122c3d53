"""VTK output of panel surfaces for ParaView (copies the inputs, never mutates them).

Surfaces are written as PolyData (``.vtp``): one quad cell per panel, in tbem's panel order,
with per-panel arrays as cell data (e.g. ``mu``, ``sigma``, ``Cp``) and the tbem version and the
case as field data, so every file says what produced it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from tbem.io.atomic import atomic_path


def panel_polydata(nodes: np.ndarray, cell_data: dict | None = None, field_data: dict | None = None):
    """PolyData of the structured panel grid ``nodes`` (n_i + 1, n_j + 1, 3).

    Cell k = i * n_j + j joins nodes (i, j), (i, j+1), (i+1, j+1), (i+1, j), matching
    :class:`tbem.geometry.mesh.StructuredSurface`.
    """
    import pyvista as pv

    nodes = np.array(nodes, dtype=float, copy=True)
    ni, nj = nodes.shape[0] - 1, nodes.shape[1] - 1
    idx = np.arange((ni + 1) * (nj + 1)).reshape(ni + 1, nj + 1)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
    faces = np.hstack([np.full((quads.shape[0], 1), 4), quads]).ravel()
    mesh = pv.PolyData(nodes.reshape(-1, 3), faces)
    for name, values in (cell_data or {}).items():
        arr = np.array(values, copy=True)
        if arr.shape[0] != quads.shape[0]:
            raise ValueError(f"cell array {name!r} has {arr.shape[0]} values for {quads.shape[0]} panels")
        mesh.cell_data[name] = arr
    for name, value in (field_data or {}).items():
        mesh.field_data[name] = [value if isinstance(value, str) else json.dumps(value)]
    return mesh


def write_surface(path: str | os.PathLike, nodes: np.ndarray, cell_data: dict | None = None,
                  field_data: dict | None = None) -> Path:
    """Write a panel surface to a ``.vtp`` file atomically and return its path."""
    path = Path(path)
    if path.suffix != ".vtp":
        raise ValueError(f"surface files are VTK PolyData: expected a '.vtp' path, got {str(path)!r}")
    mesh = panel_polydata(nodes, cell_data, field_data)
    with atomic_path(path) as tmp:
        mesh.save(tmp, binary=True)
    return path
