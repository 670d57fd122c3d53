"""A sweep's results as an xarray Dataset with the axes as coordinates (cf. Capytaine's fill_dataset).

Built from the record files alone (:mod:`tbem.sweep.records`), so it can be rebuilt at any time
and always says what is on disk. Product mode: one dimension per axis, named by the dotted key
with "." -> "__" (``heave__strouhal``; the dotted key in the coordinate's ``key`` attribute).
List mode: one dimension ``case``, the axes as coordinates along it.

Variables (NaN, or "" for strings, where a case has no figure): the figures of
:data:`tbem.sweep.records.FIGURES` (C_T, C_P, eta, eta_hydro, eta_heave, C_T_chord,
theta_amplitude_deg, max_abs_alpha_deg, periodicity_error), ``eta_definition``, ``status``
("ok", "failed", or "missing" for a case without a record yet), ``error``, ``wall_s`` [s],
``tbem_version`` (of the run) and ``hash`` (the record's name).
"""

from __future__ import annotations

import json

import numpy as np

from tbem._version import __version__
from tbem.io.atomic import atomic_path
from tbem.sweep.records import FIGURES, read_record
from tbem.sweep.spec import axis_dim

#: Long names and units of the axes a study is likely to sweep (others get their key and "").
AXIS_ATTRS = {
    "heave.strouhal": ("Strouhal number St = f 2 h0 / U (paper eq. 2)", "1"),
    "heave.amplitude": ("heave amplitude h0", "m"),
    "heave.frequency": ("heave frequency f", "Hz"),
    "pitch.stiffness_over_density": ("spring stiffness over fluid density K/rho", "m^5/(s^2 rad)"),
    "pitch.stiffness": ("spring stiffness K", "N m/rad"),
    "pitch.damping_ratio": ("damping ratio zeta", "1"),
    "pitch.a_max_deg": ("largest angle of attack A_max of the active law", "deg"),
    "pitch.amplitude_deg": ("pitch amplitude theta0", "deg"),
    "pitch.phase_deg": ("pitch phase lead psi over the heave", "deg"),
    "pitch.shell_thickness": ("shell thickness t_sh", "m"),
    "wing.span": ("span s", "m"),
    "wing.chord": ("chord c", "m"),
    "wing.pitch_axis": ("pitch axis aft of the leading edge", "chord"),
    "flow.speed": ("speed of advance U", "m/s"),
    "flow.density": ("fluid density rho", "kg/m^3"),
    "numerics.chordwise": ("panels per side N_c", "1"),
    "numerics.spanwise": ("spanwise panels N_s", "1"),
    "numerics.steps_per_period": ("time steps a period", "1"),
    "numerics.periods": ("periods run", "1"),
}
#: String variables: (name, record key, long name).
TEXTS = (
    ("status", "status", "ok: ran to its summary; failed: raised (see error); missing: no record yet"),
    ("error", "error", "the error of a failed case"),
    ("eta_definition", "eta_definition", "the input power that eta is on"),
    ("tbem_version", "tbem_version", "tbem version that ran the case"),
    ("hash", None, "the case's hash: its record is cases/<hash>.json, its run folder runs/<hash>"),
)


def _coordinate(key: str, values) -> tuple:
    long_name, units = AXIS_ATTRS.get(key, (key, ""))
    data = np.array([str(v) for v in values]) if isinstance(values[0], str) else np.asarray(values)
    return data, {"key": key, "long_name": long_name, "units": units}


def sweep_dataset(sweep, out):
    """The results of ``sweep`` as they stand in ``out`` (its records), as an xarray Dataset.

    Parameters
    ----------
    sweep : tbem.sweep.spec.Sweep
        The sweep (its axes and cases).
    out : path
        The sweep's output folder (``cases/<hash>.json``).

    Returns
    -------
    xarray.Dataset
        Coordinates: the axes (see the module docstring); variables: the figures with units and
        long names, status, error, wall_s, tbem_version, hash; attrs: the sweep file's text, the
        title, mode, axes and base case (JSON), and the tbem version that built it.
    """
    import xarray as xr

    shape = sweep.shape
    figures = {name: np.full(shape, np.nan) for name, *_ in FIGURES}
    wall = np.full(shape, np.nan)
    texts = {name: np.full(shape, "", dtype=object) for name, *_ in TEXTS}
    for point in sweep.points:
        record = read_record(out, point.hash)
        texts["hash"][point.index] = point.hash
        if record is None:
            texts["status"][point.index] = "missing"
            continue
        for name, value in record["figures"].items():
            if name in figures and value is not None:
                figures[name][point.index] = value
        wall[point.index] = record.get("wall_s", np.nan)
        for name, key, _ in TEXTS:
            if key is not None:
                texts[name][point.index] = record.get(key) or ""

    if sweep.mode == "list":
        dims = ("case",)
        coords = {"case": ("case", np.arange(len(sweep.points)), {"long_name": "case of the list"})}
        for key, values in sweep.axes.items():
            data, attrs = _coordinate(key, values)
            coords[axis_dim(key)] = ("case", data, attrs)
    else:
        dims = tuple(axis_dim(key) for key in sweep.axes)
        coords = {}
        for key, values in sweep.axes.items():
            data, attrs = _coordinate(key, values)
            coords[axis_dim(key)] = (axis_dim(key), data, attrs)
    variables = {name: (dims, figures[name], {"long_name": long_name, "units": units})
                 for name, _, long_name, units in FIGURES}
    variables["wall_s"] = (dims, wall, {"long_name": "wall time of the case: run and outputs", "units": "s"})
    for name, _, long_name in TEXTS:
        variables[name] = (dims, texts[name].astype(str), {"long_name": long_name})
    attrs = {
        "title": sweep.title,
        "mode": sweep.mode,
        "axes": json.dumps(list(sweep.axes)),
        "sweep_file": "" if sweep.path is None else str(sweep.path),
        "sweep_text": sweep.text,
        "quick": int(sweep.quick),
        "base_case": json.dumps(sweep.base),
        "cases": len(sweep.points),
        "tbem_version": __version__,
    }
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def write_results(sweep, out, path=None):
    """Build :func:`sweep_dataset` and write it as NetCDF (h5netcdf) atomically to ``path``
    (default ``OUT/results.nc``); return the path."""
    from pathlib import Path

    path = Path(out) / "results.nc" if path is None else Path(path)
    ds = sweep_dataset(sweep, out)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return path


def time_step_limited(ds) -> np.ndarray:
    """(St, x) grid of the chart points whose case carries an accuracy warning of its pitch law (the
    active law: its dwell at theta = 0 spans under ACTIVE_LAW_DWELL_STEPS steps, so C_T and eta are
    not converged in the time step). The cases are rebuilt from the dataset's ``base_case`` and the
    two axes; all False where that is not possible (no base case, a point the case file refuses)."""
    from tbem.charts import _key, chart_axes
    from tbem.config import Case
    from tbem.pitch_laws import PITCH_LAWS
    from tbem.validation import InputError

    st_dim, x_dim = chart_axes(ds)
    st, x = ds[st_dim].values, ds[x_dim].values
    out = np.zeros((st.size, x.size), dtype=bool)
    try:
        base = json.loads(ds.attrs["base_case"])
    except (KeyError, TypeError, ValueError):
        return out
    keys = [_key(ds, st_dim), _key(ds, x_dim)]
    if not all(k.count(".") == 1 for k in keys):
        return out
    for i, a in enumerate(st):
        for j, b in enumerate(x):
            d = json.loads(json.dumps(base))
            for key, value in zip(keys, (a, b)):
                section, name = key.split(".")
                d.setdefault(section, {})[name] = value.item() if hasattr(value, "item") else value
            try:
                case = Case.from_dict(d)
                out[i, j] = bool(PITCH_LAWS[case.pitch.law].warnings(case))
            except (InputError, KeyError, TypeError, ValueError):
                continue
    return out
