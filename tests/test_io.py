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


def test_atomic_write_flushes_the_data_before_the_rename(tmp_path, monkeypatch):
    """fsync of the temporary file, then os.replace, then fsync of the folder (a machine crash
    after the rename must not leave an empty file under the target's name)."""
    import os

    events = []
    real_fsync, real_replace, real_open = os.fsync, os.replace, os.open
    opened = {}

    def fake_open(path, flags, *args):
        fd = real_open(path, flags, *args)
        opened[fd] = str(path)
        return fd

    monkeypatch.setattr(os, "open", fake_open)
    monkeypatch.setattr(os, "fsync", lambda fd: (events.append(("fsync", opened.get(fd))), real_fsync(fd)))
    monkeypatch.setattr(os, "replace", lambda a, b: (events.append(("replace", str(b))), real_replace(a, b)))
    target = tmp_path / "summary.json"
    write_json(target, {"C_T": 0.2})
    kinds = [k for k, _ in events]
    assert kinds == ["fsync", "replace", "fsync"]
    assert events[0][1] != str(target) and events[0][1].endswith(".json")  # the temporary file
    assert events[2][1] == str(tmp_path)
    assert json.loads(target.read_text()) == {"C_T": 0.2}
