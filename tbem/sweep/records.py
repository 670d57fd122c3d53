"""One record file per finished case of a sweep, named by the hash of its canonical case.

Layout of a sweep's output folder ``OUT``::

    cases/<hash>.json   the record of a finished case: status "ok" or "failed", the error, the
                        figures, the wall time, the axis values, the tbem version and the case
    runs/<hash>/        the run folder of an ok case (summary.json, history.nc, wake.nc)
    .sweep-tmp/         run folders being written (moved into runs/ whole when complete)
    .sweep-checkpoints/ <hash>.ckpt: the state of a case in flight, once a period (a killed case
                        resumes from it: tbem.io.run_output.run_case); removed when the case ends
    results.nc          the sweep's Dataset, rebuilt from the records (tbem.sweep.dataset)

A record is written atomically and only after its run folder is complete, so a record always
means a finished case and a killed run leaves no record: resuming a sweep is "run every case that
has no record". The hash is of the case alone (the numerics included), so two sweeps that share
a case share its record.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
import socket
import time
from pathlib import Path

from tbem._version import __version__
from tbem.config import Case
from tbem.wake_evaluation import THETA
from tbem.io.atomic import write_json
from tbem.validation import InputError

#: Record statuses: the case ran to its summary, or it raised (diverged, bad input, anything).
STATUSES = ("ok", "failed")
#: The figures a record keeps: (name, where in the run summary, long name, units).
FIGURES = (
    ("C_T", ("C_T",), "thrust coefficient <T> / (rho U^2 S / 2) on the swept area S = s 2 h0 (paper eq. 3)", "1"),
    ("C_P", ("C_P",), "input-power coefficient <P_in> / (rho U^3 S / 2), P_in as eta_definition says", "1"),
    ("eta", ("eta",), "propulsive efficiency <T> U / <P_in> on the power of the pitch law (eta_definition)", "1"),
    ("eta_hydro", ("eta_hydro",), "efficiency on the hydrodynamic power -(F_y hdot + M_theta thetadot)", "1"),
    ("eta_heave", ("eta_heave",), "efficiency on the heave power -F_y hdot", "1"),
    ("C_T_chord", ("C_T_chord",), "thrust coefficient on the planform area s c", "1"),
    ("theta_amplitude_deg", ("pitch", "theta_amplitude_deg"),
     "pitch amplitude: half the peak-to-peak theta over the last period", "deg"),
    ("max_abs_alpha_deg", ("max_abs_alpha_deg",), "largest |angle of attack| over the last period", "deg"),
    ("periodicity_error", ("periodicity_error",),
     "relative change of the mean thrust between the last two periods (NaN for one period)", "1"),
)
FIGURE_NAMES = tuple(f[0] for f in FIGURES)
#: Hex digits of the sha256 that name a case: 64 bits, no collision in any realistic sweep.
HASH_LENGTH = 16
#: The lock file a running sweep holds in its output folder (``fcntl.flock``); it names the
#: sweep run's token, which a worker checks before it writes (see :func:`owns`).
LOCK_NAME = ".sweep.lock"


def _canonical(value):
    """Numbers as floats (so ``4`` and ``4.0``, the same case to the solver, hash alike)."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    return value


def canonical_json(case_dict: dict) -> str:
    """The canonical text of a case (``Case.to_dict()``): sorted keys, numbers as floats, no spaces."""
    return json.dumps(_canonical(case_dict), sort_keys=True, separators=(",", ":"), allow_nan=False)


def case_hash(case) -> str:
    """The name of a case's record: the first 16 hex digits of the sha256 of its canonical JSON.

    Parameters
    ----------
    case : tbem.config.Case or dict
        The case, or its ``to_dict()`` (every key, defaults filled in and the numerics included,
        so the same physics on another mesh is another case). A ``heave.series`` file is hashed
        by its content.
    """
    resolved = Case.from_dict(case) if isinstance(case, dict) else case
    data = resolved.to_dict()
    # The near wake enters resolved where it is on (an explicit 0 is the default, the same case).
    data["numerics"].pop("near_wake_length", None)
    if resolved.near_wake_length:
        data["numerics"]["near_wake_length"] = resolved.near_wake_length
    # An optional key set to the value the case resolves it to when unset is the same case (the
    # defaults of Case.core_model, Case.fast_wake_opening_ratio and Case.core_radius).
    for key, default in (("core_model", "vatistas"), ("fast_wake_opening_ratio", THETA),
                         ("core_radius", 0.05 * resolved.wing.chord)):
        if key in data["numerics"] and data["numerics"][key] == default:
            del data["numerics"][key]
    series = data.get("heave", {}).get("series")
    if series is not None and not Path(series).is_file():
        # Hashing the path instead would make the record's name change once the file appears.
        raise InputError(f"heave.series = {series!r} is not a file: a sweep names a case with a measured "
                         "heave by the series' content, so the file must exist")
    if series is not None:
        # A measured heave series enters by its content, not its path: the sweep folder may move
        # (the path is absolute) and an edited file is another case.
        content = hashlib.sha256(Path(series).read_bytes()).hexdigest()
        data = {**data, "heave": {**data["heave"], "series": f"sha256:{content}"}}
    return hashlib.sha256(canonical_json(data).encode("utf-8")).hexdigest()[:HASH_LENGTH]


def record_path(out, digest: str) -> Path:
    """``OUT/cases/<hash>.json``."""
    return Path(out) / "cases" / f"{digest}.json"


def checkpoint_path(out, digest: str) -> Path:
    """``OUT/.sweep-checkpoints/<hash>.ckpt``: the checkpoint of a case in flight."""
    return Path(out) / ".sweep-checkpoints" / f"{digest}.ckpt"


def run_path(out, digest: str) -> Path:
    """``OUT/runs/<hash>``: the run folder of an ok case."""
    return Path(out) / "runs" / digest


def read_record(out, digest: str) -> dict | None:
    """The record of case ``digest`` in ``out``, or None if there is none.

    A file that is not a record of this hash (unreadable, not JSON, another hash or status) also
    reads as None, so the case is run again and its record replaced; atomic writes mean a tbem
    sweep itself never leaves such a file.
    """
    path = record_path(out, digest)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("hash") != digest or record.get("status") not in STATUSES:
        return None
    if not isinstance(record.get("figures"), dict) or not isinstance(record.get("error"), (str, type(None))):
        return None  # valid JSON of another shape (hand-edited, or of another program): not a record
    return record


def figures_of(summary: dict) -> dict:
    """The record's figures from a run summary (:func:`tbem.results.summary`); None where absent."""
    out = {}
    for name, where, _, _ in FIGURES:
        value = summary
        for key in where:
            value = value.get(key) if isinstance(value, dict) else None
        out[name] = None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)
    return out


def make_record(digest: str, case_dict: dict, axes: dict, *, wall_s: float, summary: dict | None = None,
                error: str | None = None) -> dict:
    """A record: ok with the figures of ``summary``, or failed with ``error``.

    Parameters
    ----------
    digest : str
        The case's hash (:func:`case_hash`).
    case_dict : dict
        The full case (``Case.to_dict()``).
    axes : dict
        The sweep's axis values of this case, by dotted key.
    wall_s : float
        Wall time of the case, run and outputs. [s]
    summary : dict, optional
        The run summary of an ok case.
    error : str, optional
        The error message of a failed case.
    """
    ok = error is None
    return {
        "hash": digest,
        "status": "ok" if ok else "failed",
        "error": error,
        "axes": axes,
        "figures": figures_of(summary) if ok else {name: None for name in FIGURE_NAMES},
        "eta_definition": summary.get("eta_definition") if ok else None,
        "warnings": list(summary.get("warnings", [])) if ok else [],
        "run": f"runs/{digest}" if ok else None,
        "wall_s": float(wall_s),
        "tbem_version": __version__,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "case": case_dict,
    }


def write_record(out, record: dict) -> Path:
    """Write ``record`` to ``OUT/cases/<hash>.json`` atomically (replacing an earlier one)."""
    return write_json(record_path(out, record["hash"]), record)


def lock_token(out) -> str | None:
    """The token of the sweep run that holds ``OUT``'s lock now (None if there is none)."""
    try:
        return json.loads((Path(out) / LOCK_NAME).read_text(encoding="utf-8")).get("token")
    except (OSError, ValueError, AttributeError):
        return None


def owns(out, token: str) -> bool:
    """Whether the sweep run ``token`` still owns ``OUT``: a case that outlived its sweep run (a
    dask task whose driver was killed and restarted) must not write over the new run's files."""
    return lock_token(out) == token
