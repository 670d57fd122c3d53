"""Sweep files: a base case and axes over its keys, read into a validated list of cases.

A sweep file (TOML)::

    title = "PPC, s/c = 4: C_T against K/rho"
    base = "cases/ppc_s4_st03_k4.toml"     # a case file, relative to this file (or absolute)
    mode = "product"                       # every combination of the axes; "list" zips them

    [axes]                                 # dotted case keys -> non-empty lists of values
    "heave.strouhal" = [0.2, 0.3, 0.4]
    "pitch.stiffness_over_density" = [1, 2, 4, 8]

    [quick]                                # what --quick changes: a coarse mesh, fewer values
    numerics = { chordwise = 8, spanwise = 6, steps_per_period = 24, periods = 2 }
    axes = { "heave.strouhal" = [0.3] }

``base`` is either a case file name or a table of case sections that override the case file
named by its ``file`` key (or the built-in default case without one)::

    [base]
    file = "cases/ppc_s4_st03_k4.toml"
    [base.numerics]
    chordwise = 20

Axis keys may be written quoted (``"heave.strouhal"``) or as TOML dotted keys (``heave.strouhal``,
which TOML reads as a nested table). Validation is as strict as for a case file, and all of it
happens here, before anything runs: unknown top-level, ``[base]``, ``[quick]`` or axis keys, an
empty axis, repeated values, unequal lengths in list mode, and every case of the sweep built with
:meth:`tbem.config.Case.from_dict`, so a bad axis value fails with the case's own message
prefixed by the axis. Each error is an :class:`tbem.validation.InputError`.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import numbers
from dataclasses import dataclass
from pathlib import Path

from tbem.config import (Case, FlowConfig, HeaveConfig, NumericsConfig, WingConfig, _read_text, pitch_keys,
                         read_case_file)
from tbem.heave import heave_from_case
from tbem.sweep.records import case_hash
from tbem.validation import InputError, require_choice, require_text, show

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: The keys a sweep file may hold at its top level, in [quick], and which modes it may use.
TOP_KEYS = ("axes", "base", "mode", "quick", "title")
QUICK_KEYS = ("axes", "numerics")
MODES = ("product", "list")


def case_keys() -> dict[str, set[str]]:
    """{section: keys} that a case accepts (what :meth:`Case.from_dict` allows)."""
    keys = {name: {f.name for f in dataclasses.fields(klass)}
            for name, klass in (("wing", WingConfig), ("flow", FlowConfig), ("heave", HeaveConfig),
                                ("numerics", NumericsConfig))}
    keys["pitch"] = set(pitch_keys())
    return keys


def axis_dim(key: str) -> str:
    """The Dataset dimension (or, in list mode, coordinate) of axis ``key``: "heave.strouhal" ->
    "heave__strouhal" (a valid identifier; the dotted key is kept in the coordinate's attrs)."""
    return key.replace(".", "__")


def describe(values: dict) -> str:
    """'heave.strouhal = 0.2, pitch.a_max_deg = 10': a case by its axis values."""
    return ", ".join(f"{k} = {show(v)}" for k, v in values.items())


@dataclass(frozen=True)
class SweepPoint:
    """One case of a sweep.

    Attributes
    ----------
    index : tuple of int
        Position in the results: one index per axis (product mode) or ``(k,)`` (list mode).
    values : dict
        The axis values of this case, by dotted key.
    case : tbem.config.Case
        The validated case.
    hash : str
        :func:`tbem.sweep.records.case_hash` of the case: the name of its record.
    """

    index: tuple
    values: dict
    case: Case
    hash: str

    @property
    def label(self) -> str:
        return describe(self.values)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its cases and what the results Dataset records of it.

    Attributes
    ----------
    title : str
        The sweep's title (default: the file's stem).
    mode : {"product", "list"}
        Every combination of the axes, or the axes zipped into a list of cases.
    axes : dict
        Dotted case key -> tuple of values, in the file's order (after ``--quick``).
    base : dict
        The base case as a dict (before the axis values; overrides and ``--quick`` applied).
    points : tuple of SweepPoint
        Every case, product in C order (the last axis fastest) or list order.
    text : str
        The sweep file's text (recorded in the results).
    path : Path or None
        The sweep file.
    quick : bool
        Whether the ``[quick]`` table was applied.
    """

    title: str
    mode: str
    axes: dict
    base: dict
    points: tuple
    text: str = ""
    path: Path | None = None
    quick: bool = False

    @property
    def shape(self) -> tuple:
        """Shape of the results: one length per axis (product) or (number of cases,) (list)."""
        if self.mode == "list":
            return (len(self.points),)
        return tuple(len(v) for v in self.axes.values())

    @property
    def layout(self) -> str:
        """'3 x 4 = 12 cases (heave.strouhal x pitch.stiffness_over_density)' or '5 cases (list of ...)'."""
        keys = " x ".join(self.axes) if self.mode == "product" else ", ".join(self.axes)
        if self.mode == "product" and len(self.axes) > 1:
            return f"{' x '.join(str(n) for n in self.shape)} = {len(self.points)} cases ({keys})"
        return f"{len(self.points)} cases ({'list of ' if self.mode == 'list' else ''}{keys})"


# ---- reading ----------------------------------------------------------------------------------------
def _flatten_axes(table, where: str) -> dict:
    """Axis keys from [axes]: quoted "section.key" or TOML dotted keys (nested tables), in order."""
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table of axes, e.g. \"heave.strouhal\" = [0.2, 0.3]; got {show(table)}")
    out = {}

    def walk(prefix, node):
        for key, value in node.items():
            full = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(value, dict):
                walk(full, value)
            elif full in out:
                raise InputError(f"{where}: axis {full!r} is given twice")
            else:
                out[full] = value

    walk("", table)
    return out


def _check_axis(key: str, values, where: str, keys: dict, *, distinct: bool) -> tuple:
    """An axis key that names a case key, and its values: a non-empty list of plain values of one
    kind, each value once if ``distinct`` (a product's coordinate; a list may repeat a value)."""
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise InputError(f"{where}: axis {key!r} is invalid: write a case key as \"section.key\", e.g. "
                         "\"heave.strouhal\"")
    section, name = parts
    if section not in keys:
        raise InputError(f"{where}: axis {key!r}: unknown case section {section!r}: allowed sections are "
                         f"{sorted(keys)}")
    if name not in keys[section]:
        raise InputError(f"{where}: axis {key!r}: unknown key {name!r} in [{section}]: allowed keys are "
                         f"{sorted(keys[section])}")
    if not isinstance(values, list):
        raise InputError(f"{where}: axis {key!r} = {show(values)} is invalid: expected a list of values, e.g. "
                         "[0.2, 0.3]")
    if not values:
        raise InputError(f"{where}: axis {key!r} is empty: give it at least one value")

    def kind(v):
        if isinstance(v, bool):
            return "bool"
        if isinstance(v, numbers.Real):
            return "number"
        if isinstance(v, str):
            return "string"
        raise InputError(f"{where}: axis {key!r} value {show(v)} is invalid: expected a number, a string or a "
                         "boolean")

    kinds = {kind(v) for v in values}
    if len(kinds) > 1:
        raise InputError(f"{where}: axis {key!r} = {show(values)} mixes {'s and '.join(sorted(kinds))}s: the values "
                         "of an axis must be of one kind")
    for i, v in enumerate(values if distinct else ()):
        if v in values[:i]:
            raise InputError(f"{where}: axis {key!r} has the value {show(v)} twice: the values of an axis must "
                             "differ")
    return tuple(values)


def _resolve_series(value, root: Path):
    """A relative ``heave.series`` written in the sweep file is relative to the sweep file."""
    if isinstance(value, str) and not Path(value).is_absolute():
        return str((root / value).resolve())
    return value


def _base_case(spec, root: Path) -> dict:
    """The base case dict: the case file (or the built-in default), its sections overridden by [base]."""
    if spec is None:
        return {}
    name = "base"
    if isinstance(spec, str):
        spec = {"file": spec}
    elif isinstance(spec, dict):
        name = "base.file"
    else:
        raise InputError(f"base = {show(spec)} is invalid: give a case file name (base = \"case.toml\") or a [base] "
                         "table of case sections (with an optional file = \"case.toml\")")
    keys = case_keys()
    unknown = sorted(set(spec) - set(keys) - {"file"})
    if unknown:
        raise InputError(f"unknown key(s) {unknown} in [base]: allowed keys are {sorted(['file', *keys])} (the case "
                         "file, and case sections that override it)")
    data = {}
    if "file" in spec:
        file = Path(require_text(name, spec["file"]))
        data = read_case_file(file if file.is_absolute() else root / file)
    merged = {section: dict(values) if isinstance(values, dict) else values for section, values in data.items()}
    for section, values in spec.items():
        if section == "file":
            continue
        if not isinstance(values, dict):
            raise InputError(f"[base.{section}] must be a table of case keys, got {show(values)}")
        if section == "heave" and "series" in values:
            values = {**values, "series": _resolve_series(values["series"], root)}
        current = merged.get(section, {})
        merged[section] = {**(current if isinstance(current, dict) else {}), **values}
    return merged


def _with(base: dict, values: dict) -> dict:
    """``base`` with the axis values set (copies; ``base`` is left as it is)."""
    data = {section: dict(v) if isinstance(v, dict) else v for section, v in base.items()}
    for key, value in values.items():
        section, name = key.split(".")
        table = data.setdefault(section, {})
        if not isinstance(table, dict):
            raise InputError(f"[{section}] must be a table of keys, got {show(table)}")
        table[name] = value
    return data


def _check_runnable(case: Case) -> None:
    """What only a run would find: a heave series that is missing or too short for the run."""
    if case.heave.series is not None:
        nm = case.numerics
        dt = 1.0 / (case.frequency * nm.steps_per_period)
        heave_from_case(case, nm.steps_per_period * nm.periods * dt, dt)


def _build(base: dict, values: dict) -> Case:
    """The case of one combination of axis values; an error names the axis it came from."""
    try:
        case = Case.from_dict(_with(base, values))
        _check_runnable(case)
        return case
    except InputError as exc:
        message = str(exc)
        blamed = [k for k in values if message.startswith(f"{k} = ") or f" {k} = " in message]
        if len(blamed) == 1:
            raise InputError(f"axis {blamed[0]!r}: {message}") from None
        raise InputError(f"the case with {describe(values)}: {message}") from None


def sweep_from_dict(data: dict, *, root=None, text: str = "", path=None, quick: bool = False) -> Sweep:
    """Validate the tables of a sweep file and build every case.

    Parameters
    ----------
    data : dict
        The sweep file's tables (as :mod:`tomllib` reads them).
    root : path, optional
        Folder that relative paths (``base``, ``heave.series``) are relative to (default: the
        current folder).
    text : str
        The sweep file's text, kept for the results (default: ``data`` as JSON).
    path : path, optional
        The sweep file (its stem is the default title).
    quick : bool
        Apply the ``[quick]`` table: its numerics over the base case and its axes in place of
        the sweep's.

    Raises
    ------
    InputError
        For anything that is not a valid sweep, before anything runs.
    """
    if not isinstance(data, dict):
        raise InputError(f"a sweep must be a table of keys, got {type(data).__name__}")
    root = Path.cwd() if root is None else Path(root)
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise InputError(f"unknown key(s) {unknown} in the sweep file: allowed keys are {sorted(TOP_KEYS)}")
    title = require_text("title", data.get("title", Path(path).stem if path is not None else "sweep"))
    mode = data.get("mode", "product")
    require_text("mode", mode)
    require_choice("mode", mode, MODES)
    keys = case_keys()
    distinct = mode == "product"
    if "axes" not in data:
        raise InputError("the sweep file has no [axes]: give at least one, e.g. \"heave.strouhal\" = [0.2, 0.3]")
    raw_axes = _flatten_axes(data["axes"], "[axes]")
    if not raw_axes:
        raise InputError("[axes] is empty: give at least one axis, e.g. \"heave.strouhal\" = [0.2, 0.3]")
    axes = {key: _check_axis(key, values, "[axes]", keys, distinct=distinct) for key, values in raw_axes.items()}

    quick_table = data.get("quick")
    quick_numerics, quick_axes = {}, {}
    if quick_table is not None:
        if not isinstance(quick_table, dict):
            raise InputError(f"quick = {show(quick_table)} is invalid: [quick] must be a table with 'numerics' "
                             "and/or 'axes'")
        unknown = sorted(set(quick_table) - set(QUICK_KEYS))
        if unknown:
            raise InputError(f"unknown key(s) {unknown} in [quick]: allowed keys are {sorted(QUICK_KEYS)}")
        quick_numerics = quick_table.get("numerics", {})
        if not isinstance(quick_numerics, dict):
            raise InputError(f"[quick] numerics = {show(quick_numerics)} is invalid: expected a table of "
                             "[numerics] keys")
        bad = sorted(set(quick_numerics) - keys["numerics"])
        if bad:
            raise InputError(f"unknown key(s) {bad} in [quick.numerics]: allowed keys are {sorted(keys['numerics'])}")
        try:  # their values too, with or without --quick: a bad [quick] fails when the file is read
            NumericsConfig(**quick_numerics)
        except InputError as exc:
            raise InputError(f"[quick.numerics]: {exc}") from None
        for key, values in _flatten_axes(quick_table.get("axes", {}), "[quick.axes]").items():
            if key not in axes:
                raise InputError(f"[quick.axes]: {key!r} is not an axis of the sweep: its axes are {list(axes)}")
            quick_axes[key] = _check_axis(key, values, "[quick.axes]", keys, distinct=distinct)
    if quick:
        if quick_table is None:
            raise InputError("quick (--quick): the sweep file has no [quick] table: give one with the numerics and axis "
                             "values of a quick run")
        axes = {key: quick_axes.get(key, values) for key, values in axes.items()}

    if "heave.series" in axes:
        axes["heave.series"] = tuple(_resolve_series(v, root) for v in axes["heave.series"])
    base = _base_case(data.get("base"), root)
    if quick and quick_numerics:
        numerics = base.get("numerics", {})
        base = {**base, "numerics": {**(numerics if isinstance(numerics, dict) else {}), **quick_numerics}}

    if mode == "list":
        lengths = {key: len(values) for key, values in axes.items()}
        if len(set(lengths.values())) > 1:
            shown = ", ".join(f"{k!r} has {n}" for k, n in lengths.items())
            raise InputError(f"mode = 'list' zips the axes into cases, so they must have equal lengths: {shown}")
        combos = [((k,), dict(zip(axes, row))) for k, row in enumerate(zip(*axes.values()))]
    else:
        ranges = [range(len(v)) for v in axes.values()]
        combos = [(index, {key: axes[key][i] for key, i in zip(axes, index)}) for index in itertools.product(*ranges)]

    points, seen = [], {}
    for index, values in combos:
        case = _build(base, values)
        digest = case_hash(case)
        if digest in seen:
            raise InputError(f"the cases ({describe(seen[digest])}) and ({describe(values)}) are the same case: each "
                             "case of a sweep must differ")
        seen[digest] = values
        points.append(SweepPoint(index=index, values=values, case=case, hash=digest))
    return Sweep(title=title, mode=mode, axes=axes, base=base, points=tuple(points),
                 text=text or json.dumps(data, indent=2, default=str), path=None if path is None else Path(path),
                 quick=bool(quick))


def load_sweep(path, *, quick: bool = False) -> Sweep:
    """Read and validate a sweep file (TOML); relative paths in it are relative to its folder.

    Parameters
    ----------
    path : path
        The sweep file.
    quick : bool
        Apply its ``[quick]`` table (an error if it has none).

    Raises
    ------
    InputError
        If the file is missing, unreadable, not TOML, or not a valid sweep (see the module docstring).
    """
    path = Path(path)
    text = _read_text(path, "sweep file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"sweep file {str(path)!r} is not valid TOML: {exc}") from None
    return sweep_from_dict(data, root=path.resolve().parent, text=text, path=path, quick=quick)
