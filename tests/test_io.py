"""Output writers: atomic, faithful, and they never mutate their inputs."""

import json

import numpy as np
import pytest
import pyvista as pv

from tbem.geometry.wing import rectangular_wing
from tbem.io.atomic import atomic_path, write_json
from tbem.io.vtk import write_surface


def test_vtk_round_trip_keeps_inputs(tmp_path):
    surface = rectangular_wing(2.0, 1.0, num_chordwise=4, num_spanwise=4).surface
    nodes = surface.nodes.copy()
    mu = np.arange(surface.num_panels, dtype=float)
    mu_before = mu.copy()
    path = write_surface(tmp_path / "wing.vtp", surface.nodes, {"mu": mu}, {"case": {"a": 1}})
    mesh = pv.read(path)
    np.testing.assert_array_equal(mesh.cell_data["mu"], mu)
    # Cell k joins nodes (i, j), (i, j+1), (i+1, j+1), (i+1, j): its centre is the panel's centroid.
    centres = mesh.points[mesh.regular_faces].mean(axis=1)
    np.testing.assert_allclose(centres, surface.panels.centroid, atol=1e-14)
    assert json.loads(str(mesh.field_data["case"][0])) == {"a": 1}
    np.testing.assert_array_equal(surface.nodes, nodes)
    np.testing.assert_array_equal(mu, mu_before)
    with pytest.raises(ValueError, match="panels"):
        write_surface(tmp_path / "bad.vtp", surface.nodes, {"mu": mu[:-1]})
    with pytest.raises(ValueError, match=".vtp"):
        write_surface(tmp_path / "bad.vtk", surface.nodes)


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    target = tmp_path / "summary.json"
    write_json(target, {"ok": 1})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert json.loads(target.read_text()) == {"ok": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
