"""Run folders as the diagnostics see them: summary.json, history.nc and wake.nc, read back.

A run folder is what ``tbem run --out DIR`` writes. The diagnostics read only these files (and
the public :mod:`tbem` API), never the solver: a folder from another machine, or an older run,
is analysed the same way.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class RunFolderError(Exception):
    """A folder is not a (complete) tbem run folder; the message names what is missing."""


#: The files a complete run folder has, and what writes each.
REQUIRED = {"summary.json": "written last by a finished `tbem run`",
            "history.nc": "time histories, written by `tbem run`",
            "wake.nc": "the wake sheet, written by `tbem run` (tbem >= 0.1 with wake output)"}


@dataclass(frozen=True)
class Snapshot:
    """One saved step of wake.nc: the live wake rows and the body (new arrays, SI units).

    Attributes
    ----------
    step : int
        Step index n.
    t : float
        Time t_n. [s]
    wake_nodes : ndarray (R + 1, N_s + 1, 3)
        Wake node rows, oldest first; the last row is the trailing edge. [m]
    wake_mu : ndarray (R, N_s)
        Doublet strength per wake panel. [m²/s]
    wake_centroid, wake_vector_area : ndarray (R, N_s, 3)
        Panel centroids [m] and vector areas a = A n_W [m²].
    wake_shed_time : ndarray (R,)
        When each row left the trailing edge. [s]
    body_nodes : ndarray (n_i + 1, n_j + 1, 3)
        The posed body grid. [m]
    body_mu, body_sigma, body_cp, body_area : ndarray (N,)
        Body doublet [m²/s], source [m/s], Cp [-] and panel area [m²].
    body_normal : ndarray (N, 3)
        Unit normals into the fluid.
    pose : dict
        h [m], hdot [m/s], theta [rad], thetadot [rad/s].
    """

    step: int
    t: float
    wake_nodes: np.ndarray
    wake_mu: np.ndarray
    wake_centroid: np.ndarray
    wake_vector_area: np.ndarray
    wake_shed_time: np.ndarray
    body_nodes: np.ndarray
    body_mu: np.ndarray
    body_sigma: np.ndarray
    body_cp: np.ndarray
    body_normal: np.ndarray
    body_area: np.ndarray
    pose: dict = field(default_factory=dict)

    @property
    def num_rows(self) -> int:
        """Live wake panel rows R."""
        return self.wake_mu.shape[0]


@dataclass(frozen=True)
class RunFolder:
    """A finished run, read back.

    Attributes
    ----------
    path : Path
        The folder.
    summary : dict
        summary.json (C_T, eta, the case, the tbem version, ...).
    history : xarray.Dataset
        history.nc, loaded into memory.
    wake : xarray.Dataset
        wake.nc, loaded into memory.
    """

    path: Path
    summary: dict
    history: object
    wake: object

    @property
    def attrs(self) -> dict:
        """The run's scalars from wake.nc: density, speed, chord, span, frequency, dt, ..."""
        return dict(self.wake.attrs)

    @property
    def density(self) -> float:
        return float(self.wake.attrs["density"])

    @property
    def speed(self) -> float:
        return float(self.wake.attrs["speed"])

    @property
    def chord(self) -> float:
        return float(self.wake.attrs["chord"])

    def case_value(self, key: str):
        """The value of a dotted case key (``heave.strouhal``) in the run's recorded case."""
        value = self.summary.get("case", {})
        for part in key.split("."):
            if not isinstance(value, dict) or part not in value:
                raise RunFolderError(f"--within = {key!r}: {self.path} records no such case key")
            value = value[part]
        return value

    @property
    def span(self) -> float:
        """s. [m]"""
        return float(self.wake.attrs["span"])

    @property
    def period(self) -> float:
        """T_p = 1/f. [s]"""
        return 1.0 / float(self.wake.attrs["frequency"])

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def label(self) -> str:
        """A short description of the case for titles: law, s/c, St and the law's parameter."""
        case = self.summary.get("case", {})
        wing, pitch = case.get("wing", {}), case.get("pitch", {})
        law = pitch.get("law", "?")
        extra = {"passive": lambda: f", K/rho = {pitch.get('stiffness_over_density', '?'):g}",
                 "active": lambda: f", A = {pitch.get('a_max_deg', '?'):g} deg",
                 "harmonic": lambda: f", theta0 = {pitch.get('amplitude_deg', '?'):g} deg"}.get(law, lambda: "")
        try:
            tail = extra()
        except (TypeError, ValueError):
            tail = ""
        span = wing.get("span", float("nan")) / wing.get("chord", 1.0)
        return f"{law} pitch, s/c = {span:g}, St = {self.summary.get('strouhal', float('nan')):.3g}{tail}"

    def steps(self) -> list[int]:
        """The steps saved in wake.nc, oldest first."""
        return [int(s) for s in self.wake["step"].values]

    def snapshot(self, step: int | None = None) -> Snapshot:
        """The saved step ``step`` (None or -1: the last one)."""
        steps = self.steps()
        if step is None or step == -1:
            i = len(steps) - 1
        elif step in steps:
            i = steps.index(step)
        else:
            raise RunFolderError(f"{self.path}/wake.nc has no step {step}: it holds steps {steps} "
                                 "(run with --wake-every K for more)")
        w = self.wake.isel(snapshot=i)
        rows = int(w["wake_rows"].values)
        return Snapshot(
            step=steps[i], t=float(w["t"].values),
            wake_nodes=np.array(w["wake_nodes"].values[: rows + 1] if rows else np.zeros((0, 0, 3))),
            wake_mu=np.array(w["wake_mu"].values[:rows]),
            wake_centroid=np.array(w["wake_centroid"].values[:rows]),
            wake_vector_area=np.array(w["wake_vector_area"].values[:rows]),
            wake_shed_time=np.array(w["wake_shed_time"].values[:rows]),
            body_nodes=np.array(w["body_nodes"].values), body_mu=np.array(w["body_mu"].values),
            body_sigma=np.array(w["body_sigma"].values), body_cp=np.array(w["body_cp"].values),
            body_normal=np.array(w["body_normal"].values), body_area=np.array(w["body_area"].values),
            pose={k: float(w[k].values) for k in ("h", "hdot", "theta", "thetadot")})

    def period_snapshots(self) -> tuple[Snapshot, Snapshot]:
        """The saved steps at the start and the end of the last period (what the balances need)."""
        steps = self.steps()
        nsp = int(self.wake.attrs["steps_per_period"])
        last = steps[-1]
        if last - nsp not in steps:
            raise RunFolderError(f"{self.path}/wake.nc has no snapshot one period ({nsp} steps) before its last "
                                 f"step {last}: it holds {steps}; the run needs at least two periods")
        return self.snapshot(last - nsp), self.snapshot(last)


def open_run(path) -> RunFolder:
    """Read a run folder; :class:`RunFolderError` names each missing file and what writes it."""
    import xarray as xr

    path = Path(path)
    if not path.is_dir():
        raise RunFolderError(f"run folder {str(path)!r} does not exist (or is not a folder)")
    missing = [f"{name} ({why})" for name, why in REQUIRED.items() if not (path / name).is_file()]
    if missing:
        raise RunFolderError(f"{path} is not a complete tbem run folder: missing " + "; ".join(missing))
    try:
        summary = json.loads((path / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}/summary.json is not readable JSON: {exc}") from None
    if not isinstance(summary, dict) or "tbem_version" not in summary or "C_T" not in summary:
        raise RunFolderError(f"{path}/summary.json is not a tbem run summary (no tbem_version / C_T): a foreign folder?")
    bad = [k for k in SUMMARY_NUMBERS if not _finite_number(summary.get(k))]
    if bad:
        raise RunFolderError(f"{path}/summary.json lacks finite values of {bad}: not a finished tbem run (a diverged "
                             "or foreign one?)")
    try:
        with xr.open_dataset(path / "history.nc", engine="h5netcdf") as h:
            history = h.load()
        with xr.open_dataset(path / "wake.nc", engine="h5netcdf") as w:
            wake = w.load()
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: history.nc or wake.nc is not a readable NetCDF file: {exc}") from None
    # Everything the commands read, checked here: a partial or foreign file is named, not a KeyError later.
    lacking = [k for k in WAKE_ATTRIBUTES if k not in wake.attrs]
    lacking += [v for v in WAKE_VARIABLES if v not in wake]
    if lacking:
        raise RunFolderError(f"{path}/wake.nc is not a tbem wake file (lacks {lacking})")
    not_positive = [k for k in WAKE_ATTRIBUTES if not (_finite_number(wake.attrs[k]) and float(wake.attrs[k]) > 0.0)]
    if not_positive:
        raise RunFolderError(f"{path}/wake.nc: {not_positive} must be finite numbers > 0, got "
                             f"{[wake.attrs[k] for k in not_positive]}")
    if wake.sizes.get("snapshot", 0) == 0:
        raise RunFolderError(f"{path}/wake.nc holds no saved step (an interrupted run?)")
    rows = wake["wake_rows"].values.astype(int)
    for name in ("wake_mu", "wake_nodes", "body_mu", "body_nodes"):
        for i, values in enumerate(wake[name].values):
            # The live part, as snapshot() reads it (rows + 1 node rows once a row is shed; NaN padding after).
            live = (values[: rows[i] + 1] if rows[i] else values[:0]) if name == "wake_nodes" else \
                values[: rows[i]] if name == "wake_mu" else values
            if not np.all(np.isfinite(live)):
                raise RunFolderError(f"{path}/wake.nc: {name} of saved step {int(wake['step'].values[i])} is not "
                                     "finite (a diverged run?)")
    missing = [v for v in HISTORY_VARIABLES if v not in history]
    if missing:
        raise RunFolderError(f"{path}/history.nc is not a tbem history file (lacks {missing})")
    return RunFolder(path=path, summary=summary, history=history, wake=wake)


#: What the diagnostics read from a run folder (checked by :func:`open_run`).
SUMMARY_NUMBERS = ("C_T", "eta", "eta_hydro")
WAKE_ATTRIBUTES = ("density", "speed", "chord", "span", "frequency", "steps_per_period", "core_radius", "dt")
WAKE_VARIABLES = ("step", "t", "wake_rows", "wake_nodes", "wake_mu", "wake_centroid", "wake_vector_area",
                  "wake_shed_time", "body_nodes", "body_mu", "body_sigma", "body_cp", "body_normal", "body_area",
                  "h", "hdot", "theta", "thetadot")
HISTORY_VARIABLES = ("t", "T", "P_in")


def _finite_number(value) -> bool:
    return isinstance(value, (int, float, np.number)) and not isinstance(value, bool) and bool(np.isfinite(value))
