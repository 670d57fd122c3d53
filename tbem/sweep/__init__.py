"""Sweeps: a base case and axes over its keys, run resumably, locally or on dask.distributed.

The Python API::

    from tbem.sweep import load_sweep, run_sweep, sweep_dataset

    sweep = load_sweep("studies/fig4.toml")             # validated: every case built, nothing run
    report = run_sweep(sweep, "runs/fig4", workers=2)   # runs the cases without a record
    ds = sweep_dataset(sweep, "runs/fig4")              # xarray, the axes as coordinates

``run_sweep`` writes one record per case (``OUT/cases/<hash>.json``, the hash of the canonical
case), each ok case's run folder (``OUT/runs/<hash>/``) and ``OUT/results.nc``. The file format is
in :mod:`tbem.sweep.spec`, the guarantees of a resumed or killed run in :mod:`tbem.sweep.driver`,
the executors in :mod:`tbem.sweep.executors`.
"""

from tbem.sweep.dataset import sweep_dataset, write_results
from tbem.sweep.driver import SweepReport, plan, run_sweep
from tbem.sweep.progress import PlainProgress, RichProgress, SweepProgress
from tbem.sweep.records import case_hash, read_record, record_path, run_path
from tbem.sweep.spec import Sweep, SweepPoint, axis_dim, load_sweep, sweep_from_dict

__all__ = ["PlainProgress", "RichProgress", "Sweep", "SweepPoint", "SweepProgress", "SweepReport", "axis_dim",
           "case_hash", "load_sweep", "plan", "read_record", "record_path", "run_path", "run_sweep",
           "sweep_dataset", "sweep_from_dict", "write_results"]
