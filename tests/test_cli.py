"""The command line, run in-process: results, files, and exit code 2 on bad input."""

import json

import numpy as np
import pytest
import pyvista as pv

from tbem import __version__
from tbem.cli import main


def test_steady_json(capsys):
    assert main(["steady", "--span-over-chord", "4", "--alpha-deg", "5", "--chordwise", "8", "--spanwise", "8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("CL", "CDi", "CM", "panels"):
        assert key in out
    assert out["panels"] == 2 * 8 * 8
    assert out["tbem_version"] == __version__
    assert out["case"]["span_over_chord"] == 4.0
    # The command's numbers are the solver's: the regression pin of the same wing (tests/regression_cases.py
    # steady(), SteadySolver on rectangular_wing(4, 1, 8, 8) at 5 deg), to the pins' 1e-9.
    from pathlib import Path

    pin = json.loads((Path(__file__).parent / "data" / "regression" / "steady.json").read_text())
    for key in ("CL", "CDi", "CM"):
        assert out[key] == pytest.approx(pin[key], rel=1e-9), key


def test_steady_table_and_vtk(tmp_path, capsys):
    out_dir = tmp_path / "steady"
    assert main(["steady", "--chordwise", "6", "--spanwise", "6", "--out", str(out_dir)]) == 0
    text = capsys.readouterr().out
    assert "CL" in text and "CDi" in text and "CM" in text and str(out_dir / "body.vtp") in text
    mesh = pv.read(out_dir / "body.vtp")
    assert mesh.n_cells == 72
    for name in ("mu", "sigma", "Cp"):
        assert name in mesh.cell_data and np.all(np.isfinite(mesh.cell_data[name]))
    assert str(mesh.field_data["tbem_version"][0]) == __version__
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["case"]["chordwise"] == 6 and summary["tbem_version"] == __version__
    assert not list(out_dir.glob(".*tmp-*"))  # atomic writes leave no temporaries


@pytest.mark.parametrize(
    "args,name",
    [(["--span-over-chord", "-4"], "--span-over-chord"), (["--span-over-chord", "nan"], "--span-over-chord"),
     (["--chordwise", "3"], "--chordwise"), (["--spanwise", "2"], "--spanwise"), (["--section", "NACA23012"], "section"),
     (["--alpha-deg", "95"], "--alpha-deg"), (["--speed", "0"], "speed"), (["--chord", "0"], "--chord")],
)
def test_bad_input_exits_2_and_names_the_parameter(args, name, capsys):
    assert main(["steady", *args]) == 2
    err = capsys.readouterr().err
    assert name in err and "error" in err


def test_usage_errors_exit_2(capsys):
    assert main(["steady", "--chordwise", "ten"]) == 2
    assert main(["nonsense"]) == 2
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out
