"""wake.nc: the doublet sheet behind the wing and the body, on their structured grids.

What the wake diagnostics (``tbem-wake``, docs/method.md §10) read back. Each snapshot is one
solved step t_n; it holds

* the wake sheet as rows (shedding time, oldest first) x strips (span): node positions, mu per
  panel, panel centroids and vector areas, and when each row left the trailing edge. The last
  row is the newest panel, from the newest free node row to the trailing edge, at its mean
  strength (mu_K^n + mu_K^(n-1)) / 2 (its strength is linear between the two, so its impulse
  -rho mu a is exact for a flat panel);
* the body: node grid, mu, sigma, Cp, unit normals and areas per panel (row-major on the grid);
* the pose: heave h, pitch theta, their rates, the pivot.

Rows are aligned across snapshots: wake row k is the same material row in every snapshot that has
it (rows shed later are NaN in earlier snapshots; ``wake_rows`` says how many are live).

Which steps are kept: the last step, the step one period before it (the balances of §10.2 need
both ends of the last period), and every ``every`` steps if ``every`` > 0.
"""

from __future__ import annotations

import json

import numpy as np

from tbem._version import __version__
from tbem.io.atomic import atomic_path
from tbem.kernels.panels import PanelSet
from tbem.wake import sheet_corners

#: Long names and units of the wake.nc variables (the dataset attributes repeat them).
WAKE_VARIABLES = {
    "step": ("1", "time step index n (t = n dt)"),
    "h": ("m", "heave"),
    "hdot": ("m/s", "heave velocity"),
    "theta": ("rad", "pitch angle, nose up"),
    "thetadot": ("rad/s", "pitch rate"),
    "pivot": ("m", "pitch-axis position at mid-span"),
    "wake_rows": ("1", "live wake panel rows in this snapshot, the newest panel included"),
    "wake_nodes": ("m", "wake node positions, node rows oldest first, the last row the trailing edge"),
    "wake_mu": ("m2/s", "wake doublet strength per panel = potential jump [phi] = phi_upper - phi_lower"),
    "wake_centroid": ("m", "wake panel centroid (mean of the four corners)"),
    "wake_vector_area": ("m2", "wake panel vector area a = A n_W, n_W towards the side continuing the upper surface"),
    "wake_shed_time": ("s", "time at which the panel row left the trailing edge (the newest panel: t)"),
    "body_nodes": ("m", "body node grid, posed"),
    "body_mu": ("m2/s", "body doublet strength per panel = perturbation potential phi"),
    "body_sigma": ("m/s", "body source strength per panel = dphi/dn = n.(V_B - U e_x)"),
    "body_cp": ("1", "pressure coefficient"),
    "body_normal": ("1", "unit normal into the fluid"),
    "body_area": ("m2", "panel area"),
}


def wake_snapshot(record) -> dict:
    """The arrays of one :class:`tbem.records.StepRecord` that wake.nc keeps (new arrays)."""
    nodes, mu = record.wake_sheet  # frozen rows, then the newest panel to the TE
    rows = mu.shape[0] if nodes.shape[0] >= 2 else 0
    if rows:
        panels = PanelSet.from_corners(sheet_corners(nodes))
        centroid = panels.centroid.reshape(rows, -1, 3)
        vector_area = panels.vector_area.reshape(rows, -1, 3)
    else:
        centroid = vector_area = np.zeros((0, mu.shape[1] if mu.ndim == 2 else 0, 3))
    shed = np.concatenate([np.asarray(record.wake_shed_time, dtype=float), [record.t]])[:rows]
    s = record.state
    return {
        "step": int(record.n), "t": float(record.t), "h": float(s.h), "hdot": float(s.hdot),
        "theta": float(s.theta), "thetadot": float(s.thetadot), "pivot": np.array(s.pivot, dtype=float),
        "wake_nodes": np.array(nodes, dtype=float), "wake_mu": np.array(mu, dtype=float),
        "wake_centroid": centroid, "wake_vector_area": vector_area, "wake_shed_time": shed,
        "body_nodes": np.array(record.body_nodes, dtype=float), "body_mu": np.array(record.mu, dtype=float),
        "body_sigma": np.array(record.sigma, dtype=float), "body_cp": np.array(record.cp, dtype=float),
        "body_normal": np.array(record.normal, dtype=float), "body_area": np.array(record.area, dtype=float),
    }


def _padded(arrays: list[np.ndarray], leading: int) -> np.ndarray:
    """Stack arrays whose first axis varies, NaN beyond each one's length: (S, leading, ...)."""
    tail = next((a.shape[1:] for a in arrays if a.ndim > 1 and a.shape[0]), arrays[0].shape[1:])
    out = np.full((len(arrays), leading) + tuple(tail), np.nan)
    for i, a in enumerate(arrays):
        if a.shape[0]:
            out[i, : a.shape[0]] = a
    return out


def wake_dataset(snapshots: list[dict], *, case: dict, attrs: dict | None = None):
    """The xarray.Dataset of wake.nc from :func:`wake_snapshot` dicts (oldest first)."""
    import xarray as xr

    if not snapshots:
        raise ValueError("wake_dataset needs at least one snapshot")
    rows = [s["wake_mu"].shape[0] if s["wake_nodes"].shape[0] >= 2 else 0 for s in snapshots]
    most = max(rows)
    strips = snapshots[-1]["wake_mu"].shape[1] if most else 0
    fix = [dict(s) for s in snapshots]
    for s, r in zip(fix, rows):  # a snapshot before the first release has no sheet
        if not r:
            s["wake_nodes"] = np.zeros((0, strips + 1, 3))
            s["wake_mu"] = np.zeros((0, strips))
            s["wake_centroid"] = s["wake_vector_area"] = np.zeros((0, strips, 3))
            s["wake_shed_time"] = np.zeros(0)

    def var(name, values, dims):
        units, long_name = WAKE_VARIABLES[name]
        return xr.Variable(dims, values, {"units": units, "long_name": long_name})

    S = ("snapshot",)
    data = {
        "step": var("step", np.array([s["step"] for s in fix], dtype=np.int64), S),
        "h": var("h", np.array([s["h"] for s in fix]), S),
        "hdot": var("hdot", np.array([s["hdot"] for s in fix]), S),
        "theta": var("theta", np.array([s["theta"] for s in fix]), S),
        "thetadot": var("thetadot", np.array([s["thetadot"] for s in fix]), S),
        "pivot": var("pivot", np.stack([s["pivot"] for s in fix]), S + ("xyz",)),
        "wake_rows": var("wake_rows", np.array(rows, dtype=np.int64), S),
        "wake_nodes": var("wake_nodes", _padded([s["wake_nodes"] for s in fix], most + 1),
                          S + ("wake_node_row", "wake_node_column", "xyz")),
        "wake_mu": var("wake_mu", _padded([s["wake_mu"] for s in fix], most), S + ("wake_row", "strip")),
        "wake_centroid": var("wake_centroid", _padded([s["wake_centroid"] for s in fix], most),
                             S + ("wake_row", "strip", "xyz")),
        "wake_vector_area": var("wake_vector_area", _padded([s["wake_vector_area"] for s in fix], most),
                                S + ("wake_row", "strip", "xyz")),
        "wake_shed_time": var("wake_shed_time", _padded([s["wake_shed_time"] for s in fix], most), S + ("wake_row",)),
        "body_nodes": var("body_nodes", np.stack([s["body_nodes"] for s in fix]),
                          S + ("body_node_i", "body_node_j", "xyz")),
        "body_mu": var("body_mu", np.stack([s["body_mu"] for s in fix]), S + ("panel",)),
        "body_sigma": var("body_sigma", np.stack([s["body_sigma"] for s in fix]), S + ("panel",)),
        "body_cp": var("body_cp", np.stack([s["body_cp"] for s in fix]), S + ("panel",)),
        "body_normal": var("body_normal", np.stack([s["body_normal"] for s in fix]), S + ("panel", "xyz")),
        "body_area": var("body_area", np.stack([s["body_area"] for s in fix]), S + ("panel",)),
    }
    coords = {"t": ("snapshot", np.array([s["t"] for s in fix]), {"units": "s", "long_name": "time t_n"}),
              "xyz": ("xyz", ["x", "y", "z"], {"long_name": "frame A axes: x streamwise, y heave, z span"})}
    ds = xr.Dataset(data, coords=coords,
                    attrs={"tbem_version": __version__, "case": json.dumps(case),
                           "title": "tbem wake sheet and body (docs/method.md §10)", **(attrs or {})})
    return ds


def write_wake(path, snapshots: list[dict], *, case: dict, attrs: dict | None = None):
    """Write wake.nc atomically (NetCDF4 via h5netcdf, the node and strength arrays compressed)."""
    ds = wake_dataset(snapshots, case=case, attrs=attrs)
    encoding = {name: {"zlib": True, "complevel": 4} for name in ds.data_vars if ds[name].ndim >= 2}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding)
    return path


class WakeRecorder:
    """Observer that keeps the wake snapshots of a run for wake.nc.

    Parameters
    ----------
    every : int
        Keep every this many steps (0: only the last step and the step one period before it).
    num_steps, steps_per_period : int
        The run's length and its steps a period.
    """

    def __init__(self, every: int, *, num_steps: int, steps_per_period: int) -> None:
        if int(every) < 0:
            raise ValueError(f"wake every = {every!r} is invalid: it must be an integer >= 0 (0: the last step only)")
        self.every = int(every)
        self.last = int(num_steps) - 1
        self.period_before = self.last - int(steps_per_period)
        self.snapshots: list[dict] = []

    def wants(self, n: int) -> bool:
        """Whether step ``n`` is kept."""
        return n == self.last or n == self.period_before or (self.every > 0 and n % self.every == 0)

    def __call__(self, record) -> None:
        if self.wants(record.n):
            self.snapshots.append(wake_snapshot(record))
