"""Progress of a sweep over its cases: a rich bar on a terminal, plain lines in a log.

:func:`tbem.sweep.driver.run_sweep` calls its ``progress`` with a :class:`SweepProgress` once
before the first case (``last`` None) and after each case.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class SweepProgress:
    """Where a sweep run stands.

    Attributes
    ----------
    done, total : int
        Cases finished in this run (ok, failed or lost) and cases this run has to run.
    ok, failed, lost : int
        Of ``done``: ran to a summary; raised (recorded with its error); no record (its worker died).
    skipped : int
        Cases of the sweep that already had a record and were not run.
    resuming : int
        Of ``total``: cases that continue from a killed run's checkpoint.
    elapsed : float
        Wall time since the first case was handed out. [s]
    last : str or None
        The case that just finished, by its axis values.
    last_status : str or None
        "ok", "failed" or "lost".
    last_detail : str or None
        The error of a failed case, the reason of a lost one.
    """

    done: int
    total: int
    ok: int
    failed: int
    lost: int
    skipped: int
    elapsed: float
    resuming: int = 0
    last: str | None = None
    last_status: str | None = None
    last_detail: str | None = None

    @property
    def eta(self) -> float | None:
        """Estimated wall time left, from the mean time per case so far [s] (None before the first)."""
        return None if not self.done else self.elapsed / self.done * (self.total - self.done)


class PlainProgress:
    """One line per finished case on ``stream`` (stderr by default), for logs."""

    def __init__(self, stream=None) -> None:
        self.stream = sys.stderr if stream is None else stream

    def __call__(self, p: SweepProgress) -> None:
        if p.last is None:
            again = f", {p.resuming} from its checkpoint" if p.resuming == 1 else (
                f", {p.resuming} from their checkpoints" if p.resuming else "")
            print(f"  {p.total} cases to run ({p.skipped} already done{again})", file=self.stream, flush=True)
            return
        eta = "" if p.eta is None or p.done == p.total else f", about {p.eta:.0f} s left"
        detail = f": {p.last_detail}" if p.last_detail else ""
        print(f"  case {p.done}/{p.total} {p.last_status} ({p.last}){detail}; {p.failed} failed, "
              f"{p.elapsed:.1f} s elapsed{eta}", file=self.stream, flush=True)


class RichProgress:
    """A rich progress bar over the cases (count, bar, failed count, elapsed, ETA); each failed or
    lost case is also printed above the bar. Use as a context manager around the sweep."""

    def __init__(self) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("cases {task.completed}/{task.total}"), BarColumn(),
                            TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(), TextColumn("ETA"),
                            TimeRemainingColumn(), transient=True)
        self.task = None

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        return self.bar.__exit__(*exc)

    def __call__(self, p: SweepProgress) -> None:
        if self.task is None:
            self.task = self.bar.add_task("cases", total=p.total, failed=0)
        if p.last is not None and p.last_status != "ok":
            self.bar.console.print(f"  {p.last_status}: {p.last}: {p.last_detail}", markup=False, highlight=False)
        self.bar.update(self.task, completed=p.done, failed=p.failed + p.lost)
