"""The paper's studies (studies/sweeps/*.toml): every full sweep file is valid, and every --quick
form runs end to end on 2 cores, chart included (issue: studies)."""

from pathlib import Path

import numpy as np
import pytest

from tbem.cli import main
from tbem.sweep import load_sweep

STUDIES = sorted((Path(__file__).resolve().parents[1] / "studies" / "sweeps").glob("*.toml"))


def test_the_paper_studies_are_all_there():
    names = {p.stem for p in STUDIES}
    assert {"fig2_centre", "fig3_ppc_s2", "fig4_ppc_s4", "fig5_ppc_s6", "fig6_apc_s2", "fig7_apc_s4",
            "fig8_apc_s6", "harmonic_theta0_s4"} <= names


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.stem)
def test_full_study_is_valid_at_the_chart_resolution(path):
    sweep = load_sweep(path)
    assert len(sweep.points) >= (9 if path.stem == "fig2_centre" else 35)
    assert all(p.case.numerics.chordwise == 48 for p in sweep.points)


@pytest.mark.parametrize("path", STUDIES + sorted(STUDIES[0].parents[1].glob("error_bars/*.toml")), ids=lambda p: p.stem)
def test_the_charts_keep_the_core_and_the_step_they_were_computed_with(path):
    """Since tbem 0.2.14 the passive case files take r_c = 0.1 c and the active ones refine their
    dwells (docs/method.md §12.5); the charts, computed before with r_c = 0.05 c on a uniform step,
    name both, so that every point keeps its hash and its record (a full chart is hours of CPU)."""
    for point in load_sweep(path).points:
        assert point.case.core_radius == pytest.approx(0.05 * point.case.wing.chord), point.label
        assert point.case.numerics.dwell_refinement is None, point.label


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.stem)
def test_quick_study_runs_and_draws_its_chart(path, tmp_path):
    out = tmp_path / path.stem
    assert main(["sweep", str(path), "--out", str(out), "--quick", "--workers", "2"]) == 0
    assert (out / "results.nc").is_file()
    assert (out / "results.png").stat().st_size > 10_000 and (out / "results.svg").is_file()


def test_fig2_script_runs_its_quick_sweep_and_draws_d_of_t(tmp_path):
    import subprocess
    import sys

    script = STUDIES[0].parents[1] / "fig2_centre.py"
    out = tmp_path / "fig2"
    done = subprocess.run([sys.executable, str(script), "--quick", "--out", str(out), "--workers", "2"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "median d/c" in done.stdout
    assert (out / "fig2_centre.png").stat().st_size > 10_000


@pytest.mark.parametrize("name", ["fig4", "fig7"])
def test_a_charts_mesh_error_sweep_runs_and_is_read_as_error_bars(name, tmp_path):
    """studies/error_bars/*.toml: the corner points of a chart on three chordwise meshes, refined by
    2; studies/mesh_error.py gives each point's order, Richardson limit and the chart level's
    distance from it (here the quick form: one point at N_c 6 / 12 / 24)."""
    import json
    import subprocess
    import sys

    studies = STUDIES[0].parents[1]
    sweep = load_sweep(studies / "error_bars" / f"{name}.toml")
    assert len(sweep.points) >= 12 and {p.case.numerics.chordwise for p in sweep.points} == {24, 48, 96}
    out = tmp_path / name
    assert main(["sweep", str(studies / "error_bars" / f"{name}.toml"), "--out", str(out), "--quick",
                 "--workers", "2"]) == 0
    done = subprocess.run([sys.executable, str(studies / "mesh_error.py"), str(out), "--level", "12", "--json"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    (row,) = json.loads(done.stdout)
    assert row["status"] == "ok" and len(row["C_T"]["values"]) == 3
    e = row["C_T"]
    v = e["values"]
    if e["order"] is not None:  # the limit and the level's distance follow from the three values
        assert e["order"] == pytest.approx(np.log((v[1] - v[0]) / (v[2] - v[1])) / np.log(2))
        assert e["extrapolated"] == pytest.approx(v[2] + (v[2] - v[1]) / (2 ** e["order"] - 1))
        assert e["level_above_limit"] == pytest.approx(v[1] / e["extrapolated"] - 1)
    else:  # not monotone: no limit, and the error is the largest change
        assert e["extrapolated"] is None and e["level_above_limit"] is None
        assert e["error_of_finest"] == pytest.approx(max(abs(v[1] - v[0]), abs(v[2] - v[1])) / abs(v[2]))
    missing = subprocess.run([sys.executable, str(studies / "mesh_error.py"), str(tmp_path / "none")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "does not exist" in missing.stderr


def test_the_ladder_script_reports_an_ensemble_from_its_members_files(tmp_path, capsys):
    """studies/ladders.py --ensemble K --report reads member k of a rung from
    <case>_<knob><value>_m<k>.json (member 0 is the plain file) and prints the members' means, each
    rung's spread and the ensemble analysis of the last three rungs, here with changes far above
    the noise (order 1, Richardson limit 0.25)."""
    import importlib.util
    import json

    spec = importlib.util.spec_from_file_location("ladders", STUDIES[0].parents[1] / "ladders.py")
    ladders = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ladders)
    for steps in (40, 80, 160):
        for k, noise in enumerate((-1e-5, 0.0, 1e-5)):
            value = 0.25 + 1.0 / steps + noise
            record = {"case": {"numerics": {"chordwise": 8, "spanwise": 8, "steps_per_period": steps, "periods": 2}},
                      "wall_s": 1.0, "C_T": value, "eta": 0.7, "eta_heave": 0.7, "eta_hydro": 0.7, "C_P": 0.3,
                      "C_P_hydro": 0.3, "C_P_heave": 0.3}
            name = f"default_steps{steps}{f'_m{k}' if k else ''}.json"
            (tmp_path / name).write_text(json.dumps(record))
    ladders.main(["--report", "--ensemble", "3", "--cases", "default", "--values", "40", "80", "160",
                  "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert "ensemble of 3 (U x (1 + k 1e-12)), complete at steps [40, 80, 160]" in out
    line = next(x for x in out.splitlines() if x.strip().startswith("C_T mean"))
    assert "0.27500 ± 1.0e-05 / 0.26250 ± 1.0e-05 / 0.25625 ± 1.0e-05" in line
    assert "order 1.00, Richardson 0.25000" in line
