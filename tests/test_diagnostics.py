"""The wake diagnostics (docs/method.md §9): synthetic sheets with known answers, the impulse of a
sphere, invariances, and real runs read back from their folders (rings, balances, pictures, CLI)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from diagnostics.balance import balance
from diagnostics.cli import main as wake_main
from diagnostics.rings import find_rings, regions, sheet_impulse, vortex_lines
from diagnostics.rundir import RunFolderError, Snapshot, open_run
from tbem.cli import main as tbem_main

RHO = 1000.0


def _run(tmp_path, numerics: str, name: str = "run"):
    """Run the default case with the given [numerics] lines into tmp_path/name; its RunFolder."""
    case = tmp_path / f"{name}.toml"
    case.write_text("[numerics]\n" + numerics)
    out = tmp_path / name
    assert tbem_main(["run", str(case), "--out", str(out), "--quiet", "--vtk-every", "0"]) == 0
    return open_run(out)


def flat_sheet(mu_of, rows=60, strips=60, size=4.0):
    """A flat sheet in the x-z plane (normal +y), nodes on [-size/2, size/2]², mu from mu_of(x, z)
    at the panel centroids: a Snapshot with no body."""
    x = np.linspace(-size / 2, size / 2, rows + 1)
    z = np.linspace(-size / 2, size / 2, strips + 1)
    X, Z = np.meshgrid(x, z, indexing="ij")
    nodes = np.stack([X, np.zeros_like(X), Z], axis=-1)
    centroid = 0.25 * (nodes[1:, 1:] + nodes[1:, :-1] + nodes[:-1, 1:] + nodes[:-1, :-1])
    area = np.diff(x)[:, None] * np.diff(z)[None, :]
    vector_area = np.zeros(area.shape + (3,))
    vector_area[..., 1] = area
    mu = mu_of(centroid[..., 0], centroid[..., 2])
    return Snapshot(step=0, t=float(rows), wake_nodes=nodes, wake_mu=mu, wake_centroid=centroid,
                    wake_vector_area=vector_area, wake_shed_time=np.arange(rows, dtype=float),
                    body_nodes=np.zeros((2, 2, 3)), body_mu=np.zeros(1), body_sigma=np.zeros(1), body_cp=np.zeros(1),
                    body_normal=np.zeros((1, 3)), body_area=np.zeros(1))


def test_top_hat_disk_gives_back_its_circulation_area_normal_and_impulse():
    gamma, radius = 0.7, 1.2
    snap = flat_sheet(lambda x, z: np.where(x**2 + z**2 < radius**2, gamma, 0.0))
    (ring,) = find_rings(snap, RHO, period=1e9).rings
    inside = snap.wake_mu > 0
    area = float(snap.wake_vector_area[inside][:, 1].sum())
    assert ring.circulation == pytest.approx(gamma, rel=1e-14)
    np.testing.assert_allclose(ring.vector_area, [0.0, area, 0.0], atol=1e-14)
    assert area == pytest.approx(np.pi * radius**2, rel=0.02)  # the staircase disk of 60 x 60 panels
    np.testing.assert_allclose(ring.impulse, [0.0, -RHO * gamma * area, 0.0], rtol=1e-13, atol=1e-9)
    assert ring.coherence == pytest.approx(1.0, rel=1e-13)  # a top-hat is one ring of circulation Gamma
    assert ring.radius == pytest.approx(radius, rel=0.01)
    assert ring.jet_angle_deg == pytest.approx(90.0)  # impulse along -y: across the stream
    assert ring.tilt_deg == pytest.approx(90.0)  # the plane contains the stream
    np.testing.assert_allclose(ring.centroid, 0.0, atol=1e-12)


def test_truncated_gaussian_ring_has_the_analytic_coherence_below_one():
    """mu = Gamma0 (exp(-r²/2s²) - exp(-Rd²/2s²)) on r < Rd: kappa = int mu dA / (max mu pi Rd²)
    = [2 pi s² (1 - e) - pi Rd² e] / ((1 - e) pi Rd²), e = exp(-Rd²/2s²)."""
    g0, s, rd = 1.0, 0.5, 1.5
    e = np.exp(-rd**2 / (2 * s**2))
    snap = flat_sheet(lambda x, z: np.where(x**2 + z**2 < rd**2, g0 * (np.exp(-(x**2 + z**2) / (2 * s**2)) - e), 0.0),
                      rows=200, strips=200)
    (ring,) = find_rings(snap, RHO, period=1e9).rings
    kappa = (2 * np.pi * s**2 * (1 - e) - np.pi * rd**2 * e) / ((1 - e) * np.pi * rd**2)
    assert kappa < 0.25
    # Discretisation: the staircase disk's area (200 panels across) and the centroid peak, ~0.5%.
    assert ring.coherence == pytest.approx(kappa, rel=0.01)


def test_tip_vortex_spacing_of_an_elliptic_load_is_pi_over_four():
    """Trailing vorticity of an elliptic spanwise load mu = mu0 sqrt(1 - (2z/s)²) on a flat sheet:
    the centroids of the two halves are pi/4 s apart; the circulation of each half is mu0 (the
    sheet's rows sample sin(pi x / 2) at its crest).
    Discretisation: mu at 120 strip centroids, whose sqrt profile near the tips costs ~0.1%."""
    span, mu0 = 4.0, 0.8
    snap = flat_sheet(lambda x, z: mu0 * np.sin(np.pi * x / 2.0) * np.sqrt(np.clip(1 - (2 * z / span)**2, 0, None)),
                      rows=40, strips=120, size=span)
    analysis = find_rings(snap, RHO, period=1e9)
    assert analysis.tip_vortex_spacing / span == pytest.approx(np.pi / 4, rel=3e-3)
    crest = np.max(np.abs(np.sin(np.pi * snap.wake_centroid[:, 0, 0] / 2.0)))  # the rows' sample of the crest
    mid = np.sqrt(1 - (2 * snap.wake_centroid[0, 60, 2] / span)**2)  # the two middle strips, 1/240 s off mid-span
    assert analysis.tip_circulation == pytest.approx(mu0 * crest * mid, rel=1e-12)
    # A uniform load has all its trailing vorticity at the edges: b' = s.
    flat = find_rings(flat_sheet(lambda x, z: np.sin(np.pi * x / 2.0) + 0 * z, rows=40, strips=30, size=span),
                      RHO, period=1e9)
    assert flat.tip_vortex_spacing == pytest.approx(span, rel=1e-12)


def test_sign_regions_and_fragments():
    """Alternating bands (4 wavelengths along the rows) are separate rings; the regions at the
    first and last rows are incomplete; one flipped panel is a fragment, not a ring."""
    snap = flat_sheet(lambda x, z: np.sin(2 * np.pi * (x + 0.01)) * np.cos(np.pi * z / 4.2), rows=80, strips=20)
    analysis = find_rings(snap, RHO, period=1e9)
    assert analysis.incomplete == 2 and analysis.fragments == 0
    assert len(analysis.rings) == 6  # 8 half-wave bands at the centroids (x in [-1.975, 1.975]), less the two end ones
    signs = [r.sign for r in analysis.rings]
    assert all(a == -b for a, b in zip(signs, signs[1:]))
    mu = snap.wake_mu.copy()
    mu[44, 10] = -1e-3 * np.sign(mu[44, 10])  # mid-band: surrounded by the other sign
    again = find_rings(Snapshot(**{**snap.__dict__, "wake_mu": mu}), RHO, period=1e9)
    assert again.fragments == 1 and len(again.rings) == len(analysis.rings)
    assert len(regions(mu)) == len(regions(snap.wake_mu)) + 1


def test_vortex_lines_are_the_iso_mu_circles_of_a_gaussian():
    s = 0.5
    snap = flat_sheet(lambda x, z: np.exp(-(x**2 + z**2) / (2 * s**2)), rows=80, strips=80)
    lines = vortex_lines(snap, levels=[0.5])
    assert len(lines) == 1  # one closed circle
    for level, xyz in lines:
        r = np.hypot(xyz[:, 0], xyz[:, 2])
        expected = s * np.sqrt(2 * np.log(1 / level))
        assert np.max(np.abs(r - expected)) < 0.01  # bilinear on a 0.05 grid
        np.testing.assert_allclose(xyz[:, 1], 0.0, atol=1e-14)


def test_translating_sphere_impulse_is_half_the_displaced_mass_times_its_velocity(kernels):
    """A body at rest in U e_x is a body moving with V = -U e_x in fluid at rest: I_B = rho Vol V / 2
    (sign included), to second order in the panel size. Measured against the exact sphere:
    -0.94% / -0.23% / -0.055% at 240 / 960 / 3840 panels."""
    from tbem.geometry.primitives import sphere
    from tbem.morino import BodySystem

    U = 1.5
    expected = 0.5 * RHO * (4.0 / 3.0) * np.pi * np.array([-U, 0.0, 0.0])
    errors = []
    for n_lon, n_lat in [(20, 12), (40, 24)]:
        p = sphere(1.0, n_lon, n_lat).panels
        system = BodySystem(p, kernels["taichi"])
        mu = system.solve(-system.B @ (-p.normal @ np.array([U, 0.0, 0.0])))
        impulse = sheet_impulse(mu, p.vector_area, RHO)
        np.testing.assert_allclose(impulse[1:], 0.0, atol=1e-9 * abs(expected[0]))
        errors.append(impulse[0] / expected[0] - 1.0)
    assert abs(errors[1]) < 3e-3
    assert abs(errors[0]) / abs(errors[1]) > 3.5  # second order: 4 per halving (measured 4.2)


def _moved(snap, rotation=np.eye(3), shift=np.zeros(3)):
    """The snapshot moved by x -> R x + shift. For a reflection R the vector areas map as vectors,
    a -> R a: the sheet's normal is defined physically (towards the side continuing the upper
    surface), which the mirror image keeps, not by the (reversed) corner order."""
    def pt(a):
        return a @ rotation.T + shift

    va = snap.wake_vector_area @ rotation.T
    nodes = pt(snap.wake_nodes)
    return Snapshot(**{**snap.__dict__, "wake_nodes": nodes, "wake_centroid": pt(snap.wake_centroid),
                       "wake_vector_area": va})


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """A short real free-wake run (N_c 8, N_s 6, 40 steps a period, 3 periods, ~4 s), wake.nc every
    10 steps."""
    out = tmp_path_factory.mktemp("runs") / "small"
    case = out.parent / "small.toml"
    case.write_text("[numerics]\nchordwise = 8\nspanwise = 6\nsteps_per_period = 40\nperiods = 3\n")
    assert tbem_main(["run", str(case), "--out", str(out), "--quiet", "--vtk-every", "0", "--wake-every", "10"]) == 0
    return out


def test_metrics_are_invariant_under_translation_and_mirror_consistent(real_run):
    run = open_run(real_run)
    snap = run.snapshot()
    base = find_rings(snap, RHO, run.period)
    shifted = find_rings(_moved(snap, shift=np.array([3.0, -2.0, 5.0])), RHO, run.period)
    mirror_z = np.diag([1.0, 1.0, -1.0])
    mirrored = find_rings(_moved(snap, mirror_z), RHO, run.period)
    for name in ("tip_circulation", "tip_vortex_spacing"):
        assert getattr(shifted, name) == pytest.approx(getattr(base, name), rel=1e-12)
        assert getattr(mirrored, name) == pytest.approx(getattr(base, name), rel=1e-12)
    base, shifted, mirrored = base.rings, shifted.rings, mirrored.rings
    assert len(base) == len(shifted) == len(mirrored) >= 3
    for a, b, m in zip(base, shifted, mirrored):
        for name in ("circulation", "radius", "coherence", "jet_angle_deg", "tilt_deg", "sheet_length"):
            assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-12)
            assert getattr(m, name) == pytest.approx(getattr(a, name), rel=1e-12)
        np.testing.assert_allclose(b.impulse, a.impulse, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(b.centroid, a.centroid + [3.0, -2.0, 5.0], rtol=1e-12)
        # Reflected in the mid-span plane: I_z changes sign (it is ~0 for this symmetric wing).
        np.testing.assert_allclose(m.impulse, a.impulse * [1, 1, -1], rtol=1e-12, atol=1e-9)


def test_two_rings_per_period_on_a_real_run(real_run):
    run = open_run(real_run)
    analysis = find_rings(run.snapshot(), run.density, run.period)
    nsp = int(run.attrs["steps_per_period"])
    rings = analysis.rings
    # 3 periods: 6 half-period regions, the first touching the starting vortex and one still
    # forming at the trailing edge -> 5 complete rings.
    assert len(rings) == 5
    assert all(a.sign == -b.sign for a, b in zip(rings, rings[1:]))
    for r in rings:
        assert abs((r.rows[1] - r.rows[0] + 1) - nsp / 2) <= 2  # half a period of shed rows
    # Rings of one sign are a wavelength apart, a little more than U / f: a thrust wake's rings ride
    # its jet, faster than U (measured lambda f / U = 1.032).
    lam = analysis.wavelength * (1.0 / run.period) / run.speed
    assert 1.0 < lam < 1.07
    # every 10th step, the step one period before the last (the balances need it) and the last
    assert run.steps() == [0, 10, 20, 30, 40, 50, 60, 70, 79, 80, 90, 100, 110, 119]


def test_wake_nc_records_the_case_version_and_the_last_sheet(real_run):
    import xarray as xr

    import tbem

    with xr.open_dataset(real_run / "wake.nc", engine="h5netcdf") as ds:
        assert ds.attrs["tbem_version"] == tbem.__version__
        assert json.loads(ds.attrs["case"])["numerics"]["chordwise"] == 8
        assert ds["wake_mu"].attrs["units"] == "m2/s" and "long_name" in ds["wake_nodes"].attrs
        rows = ds["wake_rows"].values
        assert rows[-1] == 119  # 118 frozen rows + the newest panel
        assert np.all(np.isnan(ds["wake_mu"].values[0, rows[0]:]))  # padded beyond a snapshot's rows
    hist = open_run(real_run).history
    mu_k = hist["mu_kutta"].values
    last = open_run(real_run).snapshot()
    # The newest panel's strength is the mean of mu_K^n and mu_K^(n-1).
    np.testing.assert_allclose(last.wake_mu[-1], 0.5 * (mu_k[-1] + mu_k[-2]), rtol=1e-12)


def test_balances_close_on_a_short_real_run(tmp_path):
    """The built-in case (N_c 20, N_s 16, 40 steps a period, 3 periods; ~6 s). The rows shed in
    the last period carry the pressure thrust within 6% (measured -4.0%: the pressure-integrated
    thrust of N_c 20 is itself a few per cent high, docs/method.md §12.1); the slow tier checks
    the converged mesh against the issue's 3%.

    The strict route (every row) and the energy route are not asserted here: they include the
    older rows, whose wound-up state is chaotic. A 1e-13 relative change of the treecode's
    moments moved the nodes of the starting vortex by up to 0.9 m after 120 steps and took the
    strict route from +4.3% to +5.8% and the energy route from +4.5% to +8.6%, while the shed-rows
    route stayed at -3.99% and C_T moved by 3e-6 (docs/method.md §10.4). What is asserted of
    them is the bookkeeping: strict = shed rows + the older rows' drift, exactly."""
    out = tmp_path / "default"
    screening = Path(__file__).resolve().parents[1] / "studies" / "cases" / "screening.toml"  # make run's case
    assert tbem_main(["run", str(screening), "--out", str(out), "--quiet", "--vtk-every", "0"]) == 0
    b = balance(open_run(out))
    imp = b["impulse"]
    assert abs(imp["shed_relative_gap"]) < 0.06
    assert imp["thrust_impulse"] == pytest.approx(imp["thrust_shed"] + imp["older_rows_drift"], rel=1e-12)
    assert np.isfinite(b["energy"]["relative_gap"])
    # The body's impulse is periodic: its change over the period is small beside the wake's.
    assert abs(b["impulse"]["body_change"][0]) < 1e-2 * abs(b["impulse"]["wake_change"][0])


def test_picture_renders_offscreen_with_the_mu_range(real_run, tmp_path):
    from PIL import Image

    out = tmp_path / "wake.png"
    assert wake_main(["picture", str(real_run), "--out", str(out), "--window", "640", "360"]) == 0
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape == (360, 640, 3)
    assert img.std() > 10  # not blank
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    reds = np.sum((r > 150) & (r - b > 60))
    blues = np.sum((b > 150) & (b - r > 60))
    assert reds > 100 and blues > 100  # both ends of the symmetric mu colour map appear


def test_cli_rings_balance_compare_correlate(real_run, tmp_path, capsys):
    assert wake_main(["rings", str(real_run), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["rings"]) == 5 and data["last_period"]["rings_last_period"] == 2
    assert wake_main(["balance", str(real_run), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) >= {"impulse", "energy", "interval"}
    assert wake_main(["compare", str(real_run), str(real_run), "--no-picture"]) == 0
    assert "coherence" in capsys.readouterr().out
    # correlate: a folder of run folders (three copies with their C_T changed stand in for a sweep)
    sweep = tmp_path / "sweep"
    for i in range(3):
        shutil.copytree(real_run, sweep / f"case{i}")
        s = json.loads((sweep / f"case{i}" / "summary.json").read_text())
        s["C_T"] *= 1 + 0.1 * i
        (sweep / f"case{i}" / "summary.json").write_text(json.dumps(s))
    out = tmp_path / "corr"
    assert wake_main(["correlate", str(sweep), "--out", str(out)]) == 0
    assert (out / "correlations.csv").read_text().startswith("metric,performance,runs")
    assert (out / "correlations.png").stat().st_size > 10_000
    assert (out / "wake_metrics.csv").read_text().splitlines()[0].endswith(",tbem_version")
    capsys.readouterr()
    # An earlier correlate's outputs are kept unless --overwrite.
    assert wake_main(["correlate", str(sweep), "--out", str(out), "--within", "heave.strouhal"]) == 2
    assert "already holds correlations.csv, wake_metrics.csv, correlations.png: give --overwrite" in capsys.readouterr().err
    assert wake_main(["correlate", str(sweep), "--out", str(out), "--within", "heave.strouhal", "--overwrite"]) == 0
    assert "within groups of equal heave.strouhal" in capsys.readouterr().out
    assert (out / "correlations.csv").read_text().splitlines()[0].endswith(",groups")
    assert wake_main(["correlate", str(sweep), "--out", str(out), "--within", "heave.colour", "--overwrite"]) == 2
    assert "'heave.colour'" in capsys.readouterr().err
    # Each run once: the same folder three times, or a sweep with one of its own runs, is not three samples.
    assert wake_main(["correlate", str(real_run), str(real_run), str(real_run), "--out", str(tmp_path / "c2")]) == 2
    assert "needs at least 3 run folders" in capsys.readouterr().err
    assert wake_main(["correlate", str(sweep), str(sweep / "case0"), "--out", str(tmp_path / "c3"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 3


def test_a_partial_foreign_or_non_finite_run_folder_is_named(real_run, tmp_path, capsys):
    """What the commands read is checked when the folder is opened (exit 2, the file and the item
    named), not met later as a KeyError; a NaN wake is refused, not turned into 'nan' rings; a
    picture's file type is checked before anything is drawn."""
    import xarray as xr

    def broken(name, change):
        folder = tmp_path / name
        shutil.copytree(real_run, folder)
        with xr.open_dataset(folder / "wake.nc", engine="h5netcdf") as w:
            wake = w.load()
        change(wake)
        (folder / "wake.nc").unlink()
        wake.to_netcdf(folder / "wake.nc", engine="h5netcdf")
        return folder

    def nan_mu(w):
        w["wake_mu"].values[-1, 0, 0] = np.nan

    cases = [(broken("no_span", lambda w: w.attrs.pop("span")), "wake.nc is not a tbem wake file (lacks ['span'])"),
             (broken("zero_f", lambda w: w.attrs.update(frequency=0.0)), "['frequency'] must be finite numbers > 0"),
             (broken("nan_mu", nan_mu), "wake_mu of saved step 119 is not finite")]
    no_eta = tmp_path / "no_eta"
    shutil.copytree(real_run, no_eta)
    s = json.loads((no_eta / "summary.json").read_text())
    del s["eta_hydro"]
    (no_eta / "summary.json").write_text(json.dumps(s))
    cases.append((no_eta, "summary.json lacks finite values of ['eta_hydro']"))
    for folder, message in cases:
        for command in ("rings", "balance"):
            assert wake_main([command, str(folder)]) == 2
            err = capsys.readouterr().err
            assert message in err and "Traceback" not in err, (command, err)
    for out in ("p.svg", "p", "P.PNG"):
        assert wake_main(["picture", str(real_run), "--out", str(tmp_path / out)]) == 2
        assert "is written as one of .png, .jpg" in capsys.readouterr().err
    assert wake_main(["picture", str(real_run), "--animate", "--out", str(tmp_path / "a.GIF")]) == 2
    assert "an animation (a .gif" in capsys.readouterr().err
    assert not any(p.name.startswith(("p", "P", "a.")) for p in tmp_path.iterdir())


def test_cli_names_what_is_missing(tmp_path, real_run, capsys):
    assert wake_main(["rings", str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err
    partial = tmp_path / "partial"
    shutil.copytree(real_run, partial)
    (partial / "wake.nc").unlink()
    assert wake_main(["rings", str(partial)]) == 2
    assert "missing wake.nc" in capsys.readouterr().err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    for name in ("summary.json", "history.nc", "wake.nc"):
        (foreign / name).write_text("{}")
    assert wake_main(["rings", str(foreign)]) == 2
    assert "not a tbem run summary" in capsys.readouterr().err
    assert wake_main(["picture", str(real_run), "--view", "upside-down"]) == 2
    assert wake_main(["rings", str(real_run), "--step", "3"]) == 2
    assert "has no step 3" in capsys.readouterr().err
    with pytest.raises(RunFolderError):
        open_run(foreign)


def test_animation_writes_every_saved_step(real_run, tmp_path):
    from PIL import Image

    out = tmp_path / "wake.gif"
    assert wake_main(["picture", str(real_run), "--animate", "--out", str(out), "--window", "320", "180",
                      "--view", "top"]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == len(open_run(real_run).steps())
    assert wake_main(["picture", str(real_run), "--animate", "--out", str(tmp_path / "wake.avi")]) == 2


@pytest.mark.slow
def test_momentum_balance_closes_on_the_shed_rows_at_the_converged_mesh(tmp_path):
    """The default kinematics at N_c 48, N_s 30, 80 steps a period, 4 periods (about a minute).
    Measured: the rows shed in the last period carry +0.85% / +1.33% of the pressure thrust's
    impulse (two code versions whose sums differ in round-off order), +0.87% with the cored body
    sources of tbem 0.2.0 (C_T 0.21443, strict route +8.9%, energy route -5.5%). The strict route (all rows)
    is +18% / +6.2%: the older rows' impulse drifts in the discrete roll-up (+148 N / +42 N of
    855 N), and by how much depends on the chaotic state of the old wake, so it is reported, not
    asserted; the shed route is what the wing's loads are checked against."""
    run = _run(tmp_path, "chordwise = 48\nspanwise = 30\nsteps_per_period = 80\nperiods = 4\n", "converged")
    i = balance(run)["impulse"]
    assert abs(i["shed_relative_gap"]) < 0.03
    # The strict route is the shed one plus the drift (bookkeeping identity, to round-off).
    assert i["thrust_impulse"] == pytest.approx(i["thrust_shed"] + i["older_rows_drift"], rel=1e-10)


def test_correlations_of_known_monotone_and_independent_metrics():
    from diagnostics.correlate import correlations

    rng = np.random.default_rng(1)
    rows = []
    for k in range(12):
        rows.append({"label": "passive pitch", "C_T": 0.1 * k, "eta": 0.5 + 0.01 * k**2,  # monotone, not linear
                     "circulation": 2.0 * k + 1.0, "radius": float(rng.normal()), "coherence": np.nan})
    table = {(e["metric"], e["performance"]): e for e in correlations(rows)}
    assert table[("circulation", "C_T")]["spearman"] == pytest.approx(1.0)
    assert table[("circulation", "C_T")]["pearson"] == pytest.approx(1.0)
    assert table[("circulation", "eta")]["spearman"] == pytest.approx(1.0)
    assert table[("circulation", "eta")]["pearson"] < 0.99  # rank, not linear
    assert table[("circulation", "C_T")]["spearman_p"] < 1e-6
    assert table[("radius", "C_T")]["spearman_p"] > 1e-3  # noise is not a correlation
    assert table[("coherence", "C_T")]["runs"] == 0 and np.isnan(table[("coherence", "C_T")]["spearman"])


def test_correlations_within_groups_remove_what_the_groups_share():
    """Simpson's paradox: within each St group eta rises with R, but the groups with larger R
    have lower eta, so the pooled rank correlation is negative and the within-group one +1.
    The within-group Pearson r equals the partial correlation of the group-centred values, with
    n - g - 1 degrees of freedom (checked against scipy.stats.pearsonr's p for the same r)."""
    from scipy import stats

    from diagnostics.correlate import correlations

    rows = []
    for g, (r0, e0) in enumerate(((1.0, 0.9), (2.0, 0.6), (3.0, 0.3))):
        for k in range(5):
            rows.append({"label": "passive pitch", "group": 0.2 + 0.1 * g, "radius": r0 + 0.1 * k,
                         "eta": e0 + 0.01 * k + 0.002 * k**2, "C_T": 0.1 * g + 0.001 * k,
                         "coherence": 0.1 * (g + 1)})  # constant within each group
    rows.append({"label": "passive pitch", "group": 0.9, "radius": 9.0, "eta": 0.1, "C_T": 1.0})  # a lone run: left out
    pooled = {(e["metric"], e["performance"]): e for e in correlations(rows[:-1])}
    within = {(e["metric"], e["performance"]): e for e in correlations(rows, within="group")}
    assert pooled[("radius", "eta")]["spearman"] < -0.7  # -0.79 for these groups
    e = within[("radius", "eta")]
    assert e["spearman"] == pytest.approx(1.0) and e["runs"] == 15 and e["groups"] == 3
    assert 0.98 < e["pearson"] < 1.0  # the quadratic term: monotone, not linear
    assert np.isnan(within[("coherence", "eta")]["spearman"])  # nothing varies within a group
    # p of r with 15 - 3 - 1 = 11 dof is that of pearsonr on 13 points with the same r.
    x = np.arange(13.0)
    y = x + np.random.default_rng(0).normal(0, 4.0, 13)
    r13 = stats.pearsonr(x, y)
    rows = [{"label": "a", "group": 0, "radius": float(a), "eta": float(b), "C_T": 0.0} for a, b in zip(x, y)]
    e = {(t["metric"], t["performance"]): t for t in correlations(rows, within="group")}[("radius", "eta")]
    assert e["pearson"] == pytest.approx(r13.statistic, rel=1e-12)
    # one group: dof = 13 - 1 - 1 = 11 = pearsonr's n - 2
    assert e["pearson_p"] == pytest.approx(r13.pvalue, rel=1e-9)


def test_prescribed_wake_conserves_the_older_rows_impulse(tmp_path):
    """A prescribed wake translates rigidly with U and keeps its strengths: the older rows' impulse
    must not drift at all (to round-off), which pins the split's row bookkeeping."""
    run = _run(tmp_path, "chordwise = 8\nspanwise = 6\nsteps_per_period = 24\nperiods = 2\n"
               "wake = \"prescribed\"\n", "prescribed")
    a, b = run.period_snapshots()
    # the rows frozen at t_a are rows 0 .. R_a - 2 of both; row R_a - 1 was the newest panel at t_a
    assert b.wake_shed_time[a.num_rows - 1] == pytest.approx(a.t)
    i = balance(run)["impulse"]
    assert abs(i["older_rows_drift"]) < 1e-9 * abs(i["thrust_pressure"])
    assert i["thrust_impulse"] == pytest.approx(i["thrust_shed"], rel=1e-9)


@pytest.mark.slow
def test_the_reciprocal_core_gives_the_same_loads_and_shed_rows_at_the_converged_mesh(tmp_path):
    """The same converged default case with the Rosenhead-Moore core (numerics.core_model), whose
    segment interactions are reciprocal: the rows shed in the period give -0.59% (measured in two
    code versions alike) and C_T 0.21363 against Vatistas's 0.21368 (tbem 0.1.0, exact body sources;
    0.2.0 cores them and Vatistas gives 0.21443, against which the tolerance is set). Its strict route, every row,
    was +1.61% in one code version and +12.4% in the next (older-row drift +18.7 N, then +111 N):
    the old wake is chaotic (docs/method.md §10.4), so the reciprocal core alone does not close
    it, and it is reported, not asserted."""
    run = _run(tmp_path, "chordwise = 48\nspanwise = 30\nsteps_per_period = 80\nperiods = 4\n"
               "core_model = \"rosenhead\"\n", "converged_rm")
    i = balance(run)["impulse"]
    assert abs(i["shed_relative_gap"]) < 0.03
    assert run.summary["C_T"] == pytest.approx(0.21443, rel=5e-4)
