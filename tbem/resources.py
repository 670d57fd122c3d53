"""Memory a run needs, estimated before anything is allocated.

A mesh or a step count typed by mistake (``--chordwise 5000``, ``steps_per_period = 1e8``) must
not end in NumPy's "Unable to allocate 671 GiB" after minutes of work: every solver estimates
its dense matrices and wake buffers first and refuses, with the estimate and what would fit,
when they exceed the memory available.
"""

from __future__ import annotations

import os

from tbem.validation import InputError

_DOUBLE = 8
#: Dense N x N arrays alive at once while a body system is built and factored: C, B, the Kutta
#: system C + W E and its LU factors (scipy keeps a copy), plus one kernel output buffer.
_DENSE_MATRICES = 5
#: Doubles a wake panel costs per step: its corners, the PanelSet arrays (projected corners,
#: centroids, normals, table of 32 rows) for the potential and again in the merged roll-up set.
_PER_WAKE_PANEL = 2 * (12 + 12 + 3 + 3 + 3 + 1 + 1 + 32)
#: Doubles a wake node keeps for the whole run: position, previous velocity, new velocity.
_PER_WAKE_NODE = 9


def available_memory() -> int:
    """Memory available to this process now, in bytes (Linux MemAvailable; else physical memory)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not Linux or macOS
        return 1 << 62


def body_memory(num_panels: int) -> int:
    """Bytes of the dense body matrices of ``num_panels`` panels."""
    return _DENSE_MATRICES * _DOUBLE * num_panels * num_panels


def simulation_memory(num_panels: int, num_strips: int, num_steps: int, newest_subrows: int = 32) -> int:
    """Bytes a flapping run of N body panels, N_s strips and ``num_steps`` steps needs at its peak
    (with M = ``newest_subrows``: the newest panel's N x M N_s influence matrix is built each step)."""
    rows = num_steps + 1
    wake_panels = rows * num_strips
    wake_nodes = (rows + 1) * (num_strips + 1)
    history = num_steps * (16 + num_strips) * _DOUBLE
    return (body_memory(num_panels) + 3 * num_panels * num_strips * newest_subrows * _DOUBLE + wake_panels * _PER_WAKE_PANEL * _DOUBLE
            + wake_nodes * _PER_WAKE_NODE * _DOUBLE + history)


def _gib(n: int) -> str:
    return f"{n / 2**30:.3g} GiB"


def require_memory(needed: int, what: str, advice: str, *, available: int | None = None) -> None:
    """Raise InputError if ``needed`` bytes exceed 80% of the available memory.

    Parameters
    ----------
    needed : int
        Estimated peak bytes.
    what : str
        What needs them ("a run of 4000 body panels and 120 steps").
    advice : str
        What to reduce, in the user's terms.
    available : int or None
        Bytes available (None: :func:`available_memory`).
    """
    avail = available_memory() if available is None else available
    if needed > 0.8 * avail:
        raise InputError(f"{what} needs about {_gib(needed)} of memory, but {_gib(avail)} is available "
                         f"(80% of it may be used): choose {advice}")


def largest_panel_count(available: int | None = None) -> int:
    """The most body panels whose dense matrices fit in 80% of the available memory."""
    avail = available_memory() if available is None else available
    return int((0.8 * avail / (_DENSE_MATRICES * _DOUBLE)) ** 0.5)
