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
    """A free-wake run; at step 30 an observer keeps a copy of the record (body and wake at t_30)."""
    sim = Simulation(small_case("free"))
    kept = {}

    def keep(record):
        if record.n == 10:
            kept["mu_10"], kept["nodes_10"] = record.wake_mu.copy(), record.wake_nodes.copy()
        if record.n == 30:
            nodes, mu = record.wake_sheet
            kept["record"] = record
            kept["body"], kept["mu"], kept["sigma"] = record.body_nodes.copy(), record.mu.copy(), record.sigma.copy()
            kept["sheet_nodes"], kept["sheet_mu"] = nodes, mu
    sim.observers.append(keep)
    sim.run()
    return sim, kept


def test_wake_rows_are_frozen_kutta_strengths(free_run):
    """Helmholtz: each node row keeps the bound circulation of the step it left the trailing edge,
    each panel row the mean of its two node rows, while the nodes move."""
    sim, kept = free_run
    mu_k = sim.history["mu_kutta"]
    np.testing.assert_array_equal(sim.wake.active_node_mu, mu_k)
    np.testing.assert_array_equal(sim.wake.active_mu, 0.5 * (mu_k[:-1] + mu_k[1:]))
    np.testing.assert_array_equal(sim.wake.active_mu[:9], kept["mu_10"][:9])
    assert not np.array_equal(sim.wake.active_nodes[:10], kept["nodes_10"][:10])  # ... while the nodes moved


def _sheet_corners(nodes):
    """Panel corners of a (rows + 1, N_s + 1, 3) wake grid, in the wake's own corner order."""
    return np.stack([nodes[1:, :-1], nodes[1:, 1:], nodes[:-1, 1:], nodes[:-1, :-1]], axis=2).reshape(-1, 4, 3)


def test_kelvin_potential_jump_across_the_rolled_up_wake(free_run, kernels):
    """Kelvin's theorem, in the field: a loop that goes around the wing section and through the
    wake sheet where it was shed at t encloses the bound and shed vorticity since t, and its
    circulation is the jump of the field potential across the sheet there. Kelvin says it is the
    bound circulation at t, mu_K(t) from the solves, and stays so while the sheet rolls up. A row
    left the trailing edge between steps k and k + 1, and its centre carries
    (mu_K(t_k) + mu_K(t_k+1)) / 2. The field is the whole solution at t_30 (body doublets and sources, Kutta strip,
    free wake), evaluated exactly with the NumPy kernels at c +- d n. A rolled-up panel is warped,
    so d must exceed its warp for the two points to lie on opposite sides; then
    phi(c + d n) - phi(c - d n) = [phi] + 2 d u_n + O(d²) (u_n is continuous across the sheet),
    and the Richardson pair 2 J(d) - J(2 d) leaves [phi] + O(d²). Measured: 7e-5 of max |mu_K| on
    the oldest row probed (start vortex, warp 0.013 m, d = 0.039 m), below 1e-6 on the others.
    Probes stay off the tip strips, where the sheet rolls up into the tip vortex and its layers lie
    closer together than d."""
    from tbem.geometry.mesh import StructuredSurface
    from tbem.kernels import PanelSet

    sim, kept = free_run
    k = kernels["numpy"]
    body = StructuredSurface(kept["body"]).panels
    sheet = PanelSet.from_corners(_sheet_corners(kept["sheet_nodes"]))
    sheet_mu = kept["sheet_mu"].ravel()

    def phi(points):
        return (k.doublet_potential(points, body, kept["mu"]) + k.source_potential(points, body, kept["sigma"])
                + k.doublet_potential(points, sheet, sheet_mu))

    rows, ns = kept["sheet_mu"].shape
    picks = [(r, j) for r in (2, 12, 25, rows - 1) for j in (ns // 2 - 1, ns // 2)]  # old rows to the Kutta strip
    idx = np.array([r * ns + j for r, j in picks])
    c, n = sheet.centroid[idx], sheet.normal[idx]
    warp = sheet.non_planarity()[idx] * np.sqrt(sheet.area[idx])
    d = np.maximum(3.0 * warp, 1e-5)[:, None]

    def jump(at, dist):
        return 2.0 * (phi(at + dist * n) - phi(at - dist * n)) - (phi(at + 2 * dist * n) - phi(at - 2 * dist * n))

    mu_k = sim.history["mu_kutta"]
    bound_then = np.array([0.5 * (mu_k[r, j] + mu_k[r + 1, j]) for r, j in picks])
    scale = np.abs(sim.history["mu_kutta"]).max()
    np.testing.assert_allclose(jump(c, d), bound_then, atol=3e-4 * scale)
    # Beyond the tips, where no sheet is, the potential is continuous: no jump.
    off = c.copy()
    off[:, 2] = 0.5 * sim.body.span + 0.5
    assert np.max(np.abs(jump(off, 1e-3))) < 1e-6 * scale


def test_free_wake_keeps_mirror_symmetry():
    """The full solve (mid_span_symmetry off: no mirror imposed) stays mirror-symmetric about mid-span
    through a free-wake run. Only round-off breaks it, grown by the roll-up: measured 1.5e-8 of
    max |mu| and 4.7e-6 m in the wake nodes after 40 steps here, 1.2e-10 in side force over thrust
    (2.2e-5 at 24 x 48, docs/method.md §11.4). A kernel or a convection that is not mirror-equivariant
    breaks it at the level of the physics, 1e-3 and more. (The default half solve mirrors its
    unknowns by construction, so it could not fail this test.)"""
    sim = Simulation(small_case("free", mid_span_symmetry="off"))
    assert sim.mirror is None
    sim.run()
    mu = sim.body.surface.grid(sim.last.mu)
    assert np.max(np.abs(mu - mu[:, ::-1])) < 1e-6 * np.max(np.abs(mu))
    nodes = sim.wake.active_nodes
    mirrored = nodes[:, ::-1] * np.array([1.0, 1.0, -1.0])
    assert np.max(np.abs(nodes - mirrored)) < 1e-4 * sim.body.span
    s = summary(sim)
    assert abs(s["side_force_mean"]) < 1e-8 * abs(s["thrust_mean"])


def test_half_period_antisymmetry_prescribed_wake():
    """F_y(t + T/2) = -F_y(t) and T(t + T/2) = T(t) once periodic. What breaks it is the start: the
    starting vortex's influence, which decays as it convects away, so the residual must fall from
    period 2 to period 3. Measured (N_c 6, N_s 8, 20 steps): F_y 3.8e-4 then 1.1e-4 of max |F_y|,
    T 3.0e-3 then 6.7e-4 of max |T|; the mean thrust's period-to-period change 1.4e-3."""
    sim = Simulation(small_case("prescribed", periods=3))
    sim.run()
    nsp = sim.case.numerics.steps_per_period
    fy = sim.history["force"][:, 1]
    fx = sim.history["force"][:, 0]

    def residuals(p):
        a, b = slice(p * nsp, p * nsp + nsp // 2), slice(p * nsp + nsp // 2, (p + 1) * nsp)
        return (np.max(np.abs(fy[a] + fy[b])) / np.max(np.abs(fy[p * nsp:(p + 1) * nsp])),
                np.max(np.abs(fx[a] - fx[b])) / np.max(np.abs(fx[p * nsp:(p + 1) * nsp])))

    (fy2, fx2), (fy3, fx3) = residuals(1), residuals(2)
    assert fy3 < 3e-4 and fx3 < 2e-3
    assert fy3 < 0.5 * fy2 and fx3 < 0.5 * fx2  # the start's trace decays
    s = summary(sim)
    assert s["periodicity_error"] < 3e-3
    # N_c = 6 is far too coarse for the pressure thrust (docs/method.md §12.1): the summary says so.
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
    assert "mu" in wake.cell_data and wake.n_cells == 6 * 31  # 30 released rows + the newest panel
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


def test_the_wake_evaluator_is_a_seam():
    """The time loop sees the wake only through its WakeEvaluator: an evaluator on the NumPy
    reference kernels, passed in, reproduces the Taichi run to round-off (free wake, whole run)."""
    from tbem.kernels import VortexCore
    from tbem.wake_evaluation import DirectEvaluator, WakeEvaluator

    class Counting(WakeEvaluator):
        def __init__(self, inner):
            self.inner, self.calls = inner, {"potential": 0, "velocity": 0}

        def potential(self, points, doublets):
            self.calls["potential"] += 1
            return self.inner.potential(points, doublets)

        def velocity(self, points, doublets, sources=()):
            self.calls["velocity"] += 1
            return self.inner.velocity(points, doublets, sources)

    case = small_case("free", steps_per_period=12, periods=1)
    a = Simulation(case)
    a.run()
    evaluator = Counting(DirectEvaluator("numpy", VortexCore(case.core_radius, "vatistas", 2.0)))
    b = Simulation(case, wake_evaluator=evaluator)
    b.run()
    np.testing.assert_allclose(b.history["force"], a.history["force"], rtol=1e-9, atol=1e-9 * np.abs(a.history["force"]).max())
    # steps 0 and 1 have no released panel row yet (the first one is frozen at the end of step 1)
    assert evaluator.calls["velocity"] == 12 and evaluator.calls["potential"] == 10


def test_the_young_wake_follows_the_trailing_edge_path_and_the_rest_rolls_up():
    """numerics.near_wake_length: node rows younger than L / (U dt) steps convect with the onset
    U e_x (docs/method.md §5.3). Their positions then depend on the TE's path alone, so they are
    those of a prescribed-wake run of the same kinematics (to round-off), while the older rows of
    the free run have rolled up away from them."""
    numerics = dict(chordwise=6, spanwise=6, steps_per_period=16, periods=1, near_wake_length=2.0)
    free = Simulation(Case(numerics=NumericsConfig(**numerics, wake="free")))
    fixed = Simulation(Case(numerics=NumericsConfig(**numerics, wake="prescribed")))
    free.run()
    fixed.run()
    # U dt = 1 m * (6.67 s / 16) = 0.417 m: 2 m of travel is 5 steps
    assert free.near_wake_steps == 5 and summary(free)["near_wake_length"] == 2.0
    young = free.wake.moves[: free.wake.num_node_rows] < free.near_wake_steps
    assert young.sum() == 4  # the rows released in the last 4 steps (the release is the first move)
    a, b = free.wake.active_nodes, fixed.wake.active_nodes
    np.testing.assert_allclose(a[young], b[young], rtol=0, atol=1e-12)
    assert np.max(np.abs(a[~young] - b[~young])) > 1e-3  # the older rows rolled up


def test_the_far_wake_beyond_the_free_wake_length_convects_with_the_onset():
    """numerics.free_wake_length: node rows that have made L / (U dt) moves stop rolling up and
    move with U e_x (docs/method.md §5.3); the younger ones still roll up, and the frozen rows
    still induce (the loads differ from a run whose old rows are gone)."""
    numerics = dict(chordwise=6, spanwise=6, steps_per_period=16, periods=1, free_wake_length=2.0)
    sim = Simulation(Case(numerics=NumericsConfig(**numerics)))
    assert sim.free_wake_steps == 5  # U dt = 0.417 m
    for _ in range(12):
        sim.step()
    before = sim.wake.active_nodes.copy()
    moves = sim.wake.moves[: sim.wake.num_node_rows]
    old = moves > sim.free_wake_steps  # frozen a step ago: Adams-Bashforth's history is the onset too
    assert 0 < old.sum() < old.size
    sim.step()
    after = sim.wake.active_nodes[: before.shape[0]]
    shift = np.array([sim.speed * sim.dt, 0.0, 0.0])
    np.testing.assert_allclose(after[old], before[old] + shift, rtol=0, atol=1e-12)
    young = moves < sim.free_wake_steps
    assert np.min(np.linalg.norm(after[young] - before[young] - shift, axis=-1)) > 1e-6  # these still roll up
    sim.run()
    s = summary(sim)
    assert s["free_wake_length"] == 2.0 and s["free_wake_steps"] == 5
    assert Simulation(Case(numerics=NumericsConfig(**{**numerics, "free_wake_length": None}))).free_wake_steps == 0


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_a_free_wake_length_that_is_not_positive_is_refused_by_name(value):
    from tbem.validation import InputError

    with pytest.raises(InputError, match="free_wake_length"):
        NumericsConfig(free_wake_length=value)


def test_a_negative_near_wake_length_is_refused_by_name():
    from tbem.validation import InputError

    with pytest.raises(InputError, match="near_wake_length"):
        NumericsConfig(near_wake_length=-0.1)
