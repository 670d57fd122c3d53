"""diagnostics: the wake as a performance qualifier (docs/method.md §10), from tbem run folders.

It reads what ``tbem run`` writes (summary.json, history.nc, wake.nc) and the public :mod:`tbem`
API, never the solver's internals::

    from diagnostics import open_run, find_rings, balance
    run = open_run("runs/default")
    rings = find_rings(run.snapshot(), run.density, run.period).last_period()
    print(balance(run)["impulse"]["relative_gap"])       # needs tbem.init() (the energy route)

The console script is ``tbem-wake`` (:mod:`diagnostics.cli`).
"""

from tbem import __version__
from diagnostics.balance import balance, impulses, kinetic_energy
from diagnostics.metrics import RING_METRICS, run_metrics
from diagnostics.rings import Ring, RingAnalysis, find_rings, sheet_impulse, vortex_lines
from diagnostics.rundir import RunFolder, RunFolderError, Snapshot, open_run

__all__ = ["RING_METRICS", "Ring", "RingAnalysis", "RunFolder", "RunFolderError", "Snapshot", "__version__", "balance",
           "find_rings", "impulses", "kinetic_energy", "open_run", "run_metrics", "sheet_impulse", "vortex_lines"]
