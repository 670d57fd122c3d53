"""Shared fixtures: one float64 Taichi runtime per test session (Taichi's own pattern)."""

import os

import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


@pytest.fixture(scope="session", autouse=True)
def ti_cpu():
    """Initialise Taichi once in float64, on the CPU unless ``TBEM_TEST_ARCH`` names another
    backend (benchmarks/device_check.sh runs the parity tests under CUDA); no test module calls
    ti.init itself."""
    from tbem.kernels import backend

    backend.init(arch=os.environ.get("TBEM_TEST_ARCH", "cpu"))
    yield
    import taichi as ti

    ti.reset()


@pytest.fixture(scope="session")
def kernels():
    """Both kernel backends, keyed by name."""
    from tbem.kernels import get_backend

    return {"taichi": get_backend("taichi"), "numpy": get_backend("numpy")}
