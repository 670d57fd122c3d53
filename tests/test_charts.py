"""Design charts (tbem chart) and run histories (tbem plot): geometry of the iso-eta mapping and the
front door."""

import numpy as np
import pytest
import xarray as xr

from tbem.charts import chart_axes, chart_summary, design_chart, iso_eta_lines
from tbem.cli import main


def synthetic(st=(0.2, 0.3, 0.4, 0.5), x=(1.0, 2.0, 4.0, 8.0, 16.0)):
    """eta linear in St (iso-eta lines are lines St = const) and C_T linear in St and x: linear on
    every triangle edge, so the mapped line is exactly C_T(St*, x) = 2 St* + 0.05 x."""
    st, x = np.asarray(st), np.asarray(x)
    S, X = np.meshgrid(st, x, indexing="ij")
    eta = 0.9 - 0.5 * S
    ct = 2.0 * S + 0.05 * X
    return st, x, ct, eta


def test_iso_eta_lines_lie_on_the_constant_st_curve_they_stand_for():
    st, x, ct, eta = synthetic()
    lines = iso_eta_lines(st, x, ct, eta, levels=[0.73, 0.68])
    assert [lv for lv, _ in lines] == [0.68, 0.73]  # sorted
    for level, xy in lines:
        st_star = (0.9 - level) / 0.5  # 0.34, 0.44
        expected = 2.0 * st_star + 0.05 * xy[:, 0]
        np.testing.assert_allclose(xy[:, 1], expected, rtol=1e-10)
        assert xy[:, 0].min() == pytest.approx(1.0) and xy[:, 0].max() == pytest.approx(16.0)


def _dataset(st, x, ct, eta):
    status = np.full(ct.shape, "ok", dtype=object)
    status[-1, 0] = "failed"
    ct = ct.copy()
    ct[-1, 0] = np.nan
    per = np.zeros(ct.shape)
    per[0, -1] = 0.05
    return xr.Dataset({"C_T": (("heave__strouhal", "pitch__k"), ct), "eta": (("heave__strouhal", "pitch__k"), eta),
                       "status": (("heave__strouhal", "pitch__k"), status.astype(str)),
                       "periodicity_error": (("heave__strouhal", "pitch__k"), per)},
                      coords={"heave__strouhal": ("heave__strouhal", st, {"key": "heave.strouhal"}),
                              "pitch__k": ("pitch__k", x, {"key": "pitch.stiffness_over_density"})},
                      attrs={"title": "synthetic"})


def test_chart_writes_png_and_svg_and_marks_failed_and_aperiodic_points(tmp_path):
    ds = _dataset(*synthetic())
    assert chart_axes(ds) == ("heave__strouhal", "pitch__k")
    paths = design_chart(ds, tmp_path / "chart.png")
    assert [p.suffix for p in paths] == [".png", ".svg"]
    svg = paths[1].read_text()
    assert "failed (1)" in svg and "not periodic" in svg and "St = 0.5" in svg and "η = " in svg
    assert "largest η: 0.800 (St 0.2)" in svg


def test_chart_summary_counts_the_cases_and_locates_the_best_efficiency():
    """eta = 0.9 - 0.5 St peaks at the lowest St; the failed case (St 0.5, K/rho 1) has no C_T and
    the St 0.2 row's last case is not periodic."""
    ds = _dataset(*synthetic())
    ds["wall_s"] = (("heave__strouhal", "pitch__k"), np.full(ds["C_T"].shape, 10.0))
    lines = chart_summary(ds)
    assert lines[0] == "cases: 20: 19 ok, 1 failed, 0 missing; 1 not periodic within 1%"
    assert lines[1].startswith("wall time of the cases: 190 s in all, 10.0 s median a case")
    assert lines[2] == "largest eta: 0.800 at St 0.2, K/rho 1 (C_T 0.450)"
    assert lines[3] == "St 0.2: C_T 0.450 to 1.200 over K/rho 1-16"
    assert lines[-1] == "St 0.5: C_T 1.100 to 1.800 over K/rho 2-16"  # the failed K/rho 1 is left out


def test_chart_needs_a_strouhal_axis_and_one_more(tmp_path):
    ds = _dataset(*synthetic()).rename({"heave__strouhal": "wing__span"})
    ds["wing__span"].attrs["key"] = "wing.span"
    with pytest.raises(ValueError, match="Strouhal"):
        chart_axes(ds)
    path = tmp_path / "bad.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    assert main(["chart", str(path)]) == 2
    assert main(["chart", str(tmp_path / "missing.nc")]) == 2


def test_cli_chart_redraws_from_results_nc(tmp_path, capsys):
    path = tmp_path / "results.nc"
    _dataset(*synthetic()).to_netcdf(path, engine="h5netcdf")
    assert main(["chart", str(path), "--out", str(tmp_path / "fig.png")]) == 0
    assert (tmp_path / "fig.png").stat().st_size > 10_000 and (tmp_path / "fig.svg").is_file()
    assert "largest eta: 0.800 at St 0.2, K/rho 1" in capsys.readouterr().out


def test_cli_plot_draws_the_histories_of_a_run(tmp_path):
    case = tmp_path / "tiny.toml"
    case.write_text("[numerics]\nchordwise = 6\nspanwise = 4\nsteps_per_period = 16\nperiods = 2\nwake = \"prescribed\"\n")
    out = tmp_path / "run"
    assert main(["run", str(case), "--out", str(out), "--quiet", "--vtk-every", "0"]) == 0
    assert main(["plot", str(out)]) == 0
    assert (out / "history.png").stat().st_size > 20_000
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    # Checked before drawing: the suffix (it picks the format), a folder as --out, a foreign history.nc.
    for bad in (tmp_path / "h.txt", tmp_path):
        assert main(["plot", str(out), "--out", str(bad)]) == 2
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    xr.Dataset({"x": ("t", np.zeros(3))}).to_netcdf(foreign / "history.nc", engine="h5netcdf")
    assert main(["plot", str(foreign)]) == 2
    assert not (foreign / "history.png").exists() and not (tmp_path / "h.txt").exists()


def test_chart_marks_the_points_whose_time_step_the_pitch_law_flags(tmp_path):
    """An active-law chart at 80 steps a period: the points whose dwell at theta = 0 spans under 3
    steps (low A, high St: asin(tan A / (pi St)) / pi x 80 < 3) are marked, counted in the summary,
    and are exactly those whose case gets the law's warning; a passive chart has none."""
    import json

    from tbem.config import Case
    from tbem.pitch_laws import ActivePitchLaw

    st, a = np.array([0.2, 0.4, 0.6]), np.array([4.0, 8.0, 12.0, 20.0])
    S, A = np.meshgrid(st, a, indexing="ij")
    base = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0},
                           "numerics": {"steps_per_period": 80}}).to_dict()
    ds = xr.Dataset({"C_T": (("heave__strouhal", "pitch__a_max_deg"), S + 0.01 * A),
                     "eta": (("heave__strouhal", "pitch__a_max_deg"), 0.8 - 0.5 * S),
                     "status": (("heave__strouhal", "pitch__a_max_deg"), np.full(S.shape, "ok"))},
                    coords={"heave__strouhal": ("heave__strouhal", st, {"key": "heave.strouhal"}),
                            "pitch__a_max_deg": ("pitch__a_max_deg", a, {"key": "pitch.a_max_deg"})},
                    attrs={"title": "active", "base_case": json.dumps(base)})
    from tbem.sweep.dataset import time_step_limited

    flagged = time_step_limited(ds)
    dwell = np.arcsin(np.tan(np.radians(A)) / (np.pi * S)) / np.pi
    np.testing.assert_array_equal(flagged, dwell * 80 < 3)
    assert flagged.any() and not flagged.all()
    for i, j in np.ndindex(S.shape):
        c = Case.from_dict({**base, "heave": {**base["heave"], "strouhal": float(S[i, j])},
                            "pitch": {**base["pitch"], "a_max_deg": float(A[i, j])}})
        assert bool(ActivePitchLaw.warnings(c)) == flagged[i, j]
    svg = design_chart(ds, tmp_path / "active.png", coarse=flagged)[1].read_text()
    assert f"time step too coarse for the pitch law ({int(flagged.sum())})" in svg
    assert any(f"{int(flagged.sum())} cases with a time step too coarse" in line
               for line in chart_summary(ds, coarse=flagged))
    assert not any("too coarse" in line for line in chart_summary(ds))  # nothing marked unless asked
    passive = _dataset(*synthetic())
    passive.attrs["base_case"] = json.dumps(Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0}}).to_dict())
    assert not time_step_limited(passive).any()


def test_chart_of_results_with_no_finite_point_is_refused(tmp_path, capsys):
    """A results.nc whose cases are all NaN (or none ok) has nothing to draw: exit 2, no empty chart."""
    S, A = np.meshgrid([0.2, 0.4], [4.0, 8.0], indexing="ij")
    ds = xr.Dataset({"C_T": (("heave__strouhal", "pitch__a_max_deg"), np.full(S.shape, np.nan)),
                     "eta": (("heave__strouhal", "pitch__a_max_deg"), np.full(S.shape, np.nan)),
                     "status": (("heave__strouhal", "pitch__a_max_deg"), np.full(S.shape, "ok"))},
                    coords={"heave__strouhal": [0.2, 0.4], "pitch__a_max_deg": [4.0, 8.0]})
    path = tmp_path / "results.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    assert main(["chart", str(path)]) == 2
    assert "has no case with a finite C_T (status ok)" in capsys.readouterr().err
    assert not (tmp_path / "results.png").exists()
