"""tbem: unsteady free-wake boundary element method for flapping-wing marine propulsors.

The front door::

    import tbem
    tbem.init()                                   # Taichi in float64, once per process
    case = tbem.load_case("studies/cases/ppc_s4_st03_k4.toml")
    sim = tbem.Simulation(case)
    sim.run()
    print(tbem.summary(sim)["C_T"])

SI units throughout; angles in radians inside, degrees only in case files and the CLI.
"""

from tbem._version import __version__
from tbem.config import Case, default_case, load_case  # noqa: E402
from tbem.field import perturbation_potential, perturbation_velocity  # noqa: E402
from tbem.geometry.wing import rectangular_wing, wing_from_case  # noqa: E402
from tbem.io.atomic import atomic_path, write_json, write_text  # noqa: E402
from tbem.io.run_output import run_case  # noqa: E402
from tbem.io.vtk import panel_polydata  # noqa: E402
from tbem.kernels import init  # noqa: E402
from tbem.results import history_dataset, summary  # noqa: E402
from tbem.steady import SteadySolver  # noqa: E402
from tbem.records import StepRecord  # noqa: E402
from tbem.unsteady import Simulation, SimulationDiverged  # noqa: E402
from tbem.validation import InputError  # noqa: E402

__all__ = ["Case", "atomic_path", "InputError", "Simulation", "SimulationDiverged", "StepRecord", "SteadySolver", "__version__", "default_case",
           "history_dataset", "init", "load_case", "panel_polydata", "perturbation_potential", "perturbation_velocity", "run_case", "rectangular_wing", "summary", "wing_from_case", "write_json", "write_text"]
