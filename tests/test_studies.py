"""The paper's studies (studies/sweeps/*.toml): every full sweep file is valid, and every --quick
form runs end to end on 2 cores, chart included (issue: studies)."""

from pathlib import Path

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
