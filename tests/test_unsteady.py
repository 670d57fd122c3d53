"""Unsteady solver mechanics: frozen wake strengths (Kelvin), symmetry, outputs, failure modes."""

import json

import numpy as np
import pytest
import xarray as xr

from tbem.cli import main
from tbem.config import Case, NumericsConfig
from tbem.results import summary
from tbem.unsteady import Simulation, SimulationDiverged


def small_case(wake="free", **numerics):
    opts = dict(chordwise=6, spanwise=8, steps_per_period=20, periods=2, wake=wake)
    opts.update(numerics)
    return Case(numerics=NumericsConfig(**opts))


@pytest.fixture(scope="module")
def free_run():
    sim = Simulation(small_case("free"))
    frozen = None
    while sim.proceed:
        sim.step()
        if sim.n == 10:
            frozen = (sim.wake.active_mu.copy(), sim.wake.active_nodes.copy())
    return sim, frozen


def test_wake_rows_are_frozen_kutta_strengths(free_run):
    """Helmholtz/Kelvin: each shed row keeps the Kutta strength of its step, so per strip the
    shed circulation plus the bound circulation (the strip's mu_K) telescopes to zero."""
    sim, (mu_at_10, nodes_at_10) = free_run
    np.testing.assert_array_equal(sim.wake.active_mu, sim.history["mu_kutta"])
    np.testing.assert_array_equal(sim.wake.active_mu[:10], mu_at_10)
    assert not np.array_equal(sim.wake.active_nodes[:10], nodes_at_10[:10])  # ... while the nodes moved
    # Segment circulations of one strip: oldest edge mu_0, then mu_k - mu_{k-1}, then the strip's
    # edge mu_K - mu_last; with the TE segment -mu_K (the body's mu_u - mu_l) the sum vanishes.
    mu = np.vstack([sim.wake.active_mu, sim.last.mu_kutta[None]])
    segments = np.vstack([mu[:1], np.diff(mu, axis=0), -sim.last.mu_kutta[None]])
    np.testing.assert_allclose(segments.sum(axis=0), 0.0, atol=1e-14 * np.abs(mu).max())


def test_free_wake_keeps_mirror_symmetry(free_run):
    sim, _ = free_run
    mu = sim.wing.surface.grid(sim.last.mu)
    assert np.max(np.abs(mu - mu[:, ::-1])) < 1e-9 * np.max(np.abs(mu))
    nodes = sim.wake.active_nodes
    mirrored = nodes[:, ::-1] * np.array([1.0, 1.0, -1.0])
    assert np.max(np.abs(nodes - mirrored)) < 1e-9
    s = summary(sim)
    assert abs(s["side_force_mean"]) < 1e-9 * abs(s["thrust_mean"])


def test_half_period_antisymmetry_prescribed_wake():
    """F_y(t + T/2) = -F_y(t) and T(t + T/2) = T(t) once periodic (3rd period of 3)."""
    sim = Simulation(small_case("prescribed", periods=3))
    sim.run()
    nsp = sim.case.numerics.steps_per_period
    fy = sim.history["force"][:, 1]
    fx = sim.history["force"][:, 0]
    a, b = slice(2 * nsp, 2 * nsp + nsp // 2), slice(2 * nsp + nsp // 2, 3 * nsp)
    scale = np.max(np.abs(fy[2 * nsp:]))
    assert np.max(np.abs(fy[a] + fy[b])) < 0.01 * scale
    assert np.max(np.abs(fx[a] - fx[b])) < 0.01 * np.max(np.abs(fx[2 * nsp:]))
    s = summary(sim)
    assert s["periodicity_error"] < 0.01 and s["eta"] > 0
    # N_c = 6 is far too coarse for the pressure thrust (RC8): the summary says so.
    assert any("chordwise" in w for w in s["warnings"])


def test_divergence_is_reported_with_step_and_time():
    sim = Simulation(small_case("free"))
    for _ in range(3):
        sim.step()
    sim.wake.nodes[1, 2] = np.nan  # a run-away node
    with pytest.raises(SimulationDiverged, match=r"step 3 \(t = "):
        sim.step()


def test_cli_run_writes_everything(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text("[numerics]\nchordwise = 5\nspanwise = 6\nsteps_per_period = 16\nperiods = 2\n")
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet", "--vtk-every", "4"]) == 0
    text = capsys.readouterr().out
    assert "C_T" in text and "eta" in text and str(out / "summary.json") in text
    s = json.loads((out / "summary.json").read_text())
    for key in ("C_T", "C_P", "eta", "C_T_chord", "lift_mean", "side_force_mean", "periods_averaged",
                "periodicity_error", "tbem_version", "case"):
        assert key in s
    assert s["case"]["numerics"]["chordwise"] == 5
    ds = xr.open_dataset(out / "history.nc", engine="h5netcdf")
    assert ds.sizes["t"] == 32 and ds["T"].attrs["units"] == "N" and "long_name" in ds["d"].attrs
    assert json.loads(ds.attrs["case"])["numerics"]["spanwise"] == 6
    ds.close()
    pvd = (out / "vtk" / "body.pvd").read_text()
    assert pvd.count("<DataSet") == 9  # steps 0, 4, ..., 28 and the last (31)
    import pyvista as pv

    wake = pv.read(out / "vtk" / "wake_000031.vtp")
    assert "mu" in wake.cell_data and wake.n_cells == 6 * 32  # 31 frozen rows + the strip
    reader = pv.get_reader(out / "vtk" / "run.pvd")  # body and wake as one time series
    assert len(reader.time_values) == 9
    reader.set_active_time_value(reader.time_values[-1])
    both = reader.read()
    assert both.n_blocks == 2 and both[1].n_cells == wake.n_cells


def test_cli_run_bad_case(tmp_path, capsys):
    case = tmp_path / "bad.toml"
    case.write_text("[heave]\nstrouhal = -0.3\n")
    assert main(["run", str(case), "--out", str(tmp_path / "o")]) == 2
    assert "heave.strouhal" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2


def test_growing_periodicity_error_stops_the_run():
    sim = Simulation(small_case("prescribed", periods=6, steps_per_period=8))
    for _ in range(3 * 8):
        sim.step()
    # Simulate a run-away: scale the recorded thrust of later periods as it is written.
    original = sim.step

    def growing():
        r = original()
        p = (sim.n - 1) // 8
        sim.history["force"][sim.n - 1, 0] *= 1.0 + 0.5 * max(0, p - 2) ** 2
        return r

    sim.step = growing
    with pytest.raises(SimulationDiverged, match="period-to-period change"):
        while sim.proceed:
            sim.step()
