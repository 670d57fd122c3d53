"""Influence kernels for constant-strength quadrilateral panels and vortex segments.

Two backends with identical functions (``*_matrix`` -> (M, N); bare names -> sums):
:mod:`tbem.kernels.influence` (Taichi, CPU or CUDA, float64) and :mod:`tbem.kernels.reference`
(pure NumPy). :func:`get_backend` picks one by name. This package imports nothing else from
tbem: kernels know panels, not wings.
"""

from tbem.kernels.backend import init, is_initialized
from tbem.kernels.core import NO_CORE, VortexCore
from tbem.kernels.panels import PanelSet

BACKENDS = ("taichi", "numpy")


def get_backend(name: str = "taichi"):
    """Return the kernel module for ``name`` ("taichi" or "numpy")."""
    if name == "taichi":
        from tbem.kernels import influence

        return influence
    if name == "numpy":
        from tbem.kernels import reference

        return reference
    raise ValueError(f"backend = {name!r} is unknown: choose one of {list(BACKENDS)}")


__all__ = ["BACKENDS", "NO_CORE", "PanelSet", "VortexCore", "get_backend", "init", "is_initialized"]
