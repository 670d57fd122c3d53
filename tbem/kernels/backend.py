"""The one place that initialises Taichi.

``init`` is called by entry points (the CLI, benchmarks, study scripts) and by the test
fixtures, never at import (Taichi allows one ``ti.init`` per process; a second one resets the
runtime). Library code only calls :func:`require_initialized`, which refuses to run a kernel in a
runtime that Taichi would otherwise auto-initialise in float32.

Worker processes (sweeps) must be started with the *spawn* method and each call ``init`` with
``threads=1``: forking after ``ti.init`` hangs the child, and two Python threads in one Taichi
process crash it.
"""

from __future__ import annotations

import ast
import contextlib
import os
import sys
import textwrap

# Taichi prints a banner to stdout at import; tbem's stdout carries results (``--json``), so the
# banner is off unless the user asks for it.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

import taichi as ti  # noqa: E402
from taichi.lang import impl

#: ``--arch`` names and their Taichi backends (CPU is the tested default; the kernels are the same).
ARCHES = {"cpu": "cpu", "cuda": "cuda", "vulkan": "vulkan", "metal": "metal", "gpu": "gpu"}
CPU_ARCHES = ("x64", "arm64")


class ArchUnavailable(RuntimeError):
    """A GPU backend was asked for and Taichi found none (it would silently run on the CPU)."""


def is_initialized() -> bool:
    """Whether Taichi has a live runtime in this process."""
    return impl.get_runtime().prog is not None


def _front_end_left_alone() -> bool:
    """Whether tbem leaves Taichi's front end as shipped: under ``TBEM_TAICHI_SOURCE_HINTS=1``, or
    with a Taichi other than the 1.7 (1.7.4) that the two shortcuts below were written for."""
    return (os.environ.get("TBEM_TAICHI_SOURCE_HINTS", "0") not in ("", "0")
            or tuple(ti.__version__)[:2] != (1, 7))


def _patch(owner, name: str, replacement) -> bool:
    """Put ``replacement`` in place of Taichi's ``owner.name`` (once: a second call finds it there);
    False, and Taichi left alone, where ``owner`` has no such attribute."""
    original = getattr(owner, name, None)
    if original is None:
        return False
    if not getattr(original, "_tbem", False):
        replacement._tbem = True
        setattr(owner, name, replacement)
    return True


def _short_source_positions() -> bool:
    """Make Taichi's front end record a kernel statement's position as one line (file, line,
    function) instead of the source excerpt with a caret line that it formats with ``textwrap``
    for every AST node, whether or not an error ever needs it. Measured on tbem's kernels: 2.0 s
    of the 5.4 s that a process spends bringing its kernels in from the offline cache (the cache
    keys do not change). Set ``TBEM_TAICHI_SOURCE_HINTS=1`` to keep Taichi's full messages (a
    Taichi compile error then shows the offending source). Returns whether the shortcut is on;
    it is skipped, and Taichi left alone, where its front end is not the one it was written for."""
    if _front_end_left_alone():
        return False
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:  # pragma: no cover - another Taichi layout
        return False

    def get_pos_info(self, node):
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}\n'

    return _patch(ASTTransformerContext, "get_pos_info", get_pos_info)


def _cached_function_sources() -> bool:
    """Make Taichi's front end read each kernel's and ``ti.func``'s source once a process.

    Taichi 1.7 inlines a ``ti.func`` at every call site, and for every one it reads the function's
    source again (``inspect.getsourcelines``, which tokenises the whole module up to it), re-wraps
    every line with ``textwrap`` and parses it: 1261 reads for the kernels of one flapping run.
    Here the source text is read once per function and only parsed per call site (the parser
    gives a fresh tree each time, which the transformer is free to annotate), so the IR, and the
    offline cache's keys, are the same. Measured with one thread beside three sweep workers on the
    project's 2-core machine, alternating: the two 4 x 4 warm-up runs of
    ``benchmarks/bench_flapping.py`` loaded their kernels in 5.7-6.8 s instead of 7.3-9.9 s (three
    runs each). Off, with Taichi left alone, under ``TBEM_TAICHI_SOURCE_HINTS=1`` and where Taichi
    is not the 1.7 it was written for.
    """
    if _front_end_left_alone():
        return False
    try:
        from taichi.lang import kernel_impl
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:  # pragma: no cover - another Taichi layout
        return False
    if not hasattr(kernel_impl, "_get_global_vars"):  # pragma: no cover - another Taichi layout
        return False
    sources = {}

    def source(func):
        hit = sources.get(func)
        if hit is None:  # what Taichi's _get_tree_and_ctx reads, once
            file = kernel_impl.getsourcefile(func)
            lines, start_lineno = kernel_impl.getsourcelines(func)
            lines = [textwrap.fill(line, tabsize=4, width=9999) for line in lines]
            hit = sources[func] = (file, tuple(lines), start_lineno, textwrap.dedent("\n".join(lines)))
        return hit

    def _get_tree_and_ctx(self, excluded_parameters=(), is_kernel=True, arg_features=None, args=None,
                          ast_builder=None, is_real_function=False):
        # Taichi 1.7.4's function of the same name, with the source read through the cache.
        file, lines, start_lineno, text = source(self.func)
        tree = ast.parse(text)
        tree.body[0].decorator_list = []
        global_vars = kernel_impl._get_global_vars(self.func)
        if is_kernel or is_real_function:
            for i in self.template_slot_locations:  # inject the template arguments into the globals
                global_vars[self.arguments[i].name] = args[i]
        return tree, ASTTransformerContext(
            excluded_parameters=excluded_parameters, is_kernel=is_kernel, func=self, arg_features=arg_features,
            global_vars=global_vars, argument_data=args, src=list(lines), start_lineno=start_lineno, file=file,
            ast_builder=ast_builder, is_real_function=is_real_function)

    return _patch(kernel_impl, "_get_tree_and_ctx", _get_tree_and_ctx)


def init(arch: str = "cpu", threads: int | None = None, *, offline_cache: bool = True) -> None:
    """Initialise Taichi in float64 for tbem's kernels (idempotent within a process).

    Parameters
    ----------
    arch : {"cpu", "cuda", "vulkan", "metal", "gpu"}
        Taichi backend; the same kernels run on each ("gpu": whichever GPU backend Taichi finds).
        float64 needs a backend with f64 support (CUDA and CPU; Vulkan and Metal usually lack it).
    threads : int or None
        CPU threads (``cpu_max_num_threads``); None uses all cores, or ``TBEM_THREADS`` if set.
    offline_cache : bool
        Keep compiled kernels on disk between processes (Taichi's front end still runs: about
        3.5 s a process for the kernels of a flapping run, with the short source positions of
        :func:`_short_source_positions`).
    """
    if arch not in ARCHES:
        raise ValueError(f"arch = {arch!r} is unknown: choose one of {sorted(ARCHES)}")
    if is_initialized():
        if impl.get_runtime().default_fp != ti.f64:
            raise RuntimeError("Taichi was initialised elsewhere without default_fp=ti.f64; tbem needs float64")
        if arch != "cpu" and current_arch() in CPU_ARCHES:
            raise ArchUnavailable(f"arch = {arch!r} was asked for, but Taichi already runs on the CPU in this process")
        return
    if threads is None and os.environ.get("TBEM_THREADS"):
        threads = int(os.environ["TBEM_THREADS"])
    kwargs = {"default_fp": ti.f64, "offline_cache": offline_cache, "log_level": ti.WARN}
    if threads is not None:
        if threads < 1:
            raise ValueError(f"threads = {threads} is invalid: it must be >= 1")
        kwargs["cpu_max_num_threads"] = int(threads)
    _short_source_positions()
    _cached_function_sources()
    with contextlib.redirect_stdout(sys.stderr):  # "[Taichi] Starting on arch=..." is a log line
        ti.init(arch=getattr(ti, ARCHES[arch]), **kwargs)
    running = current_arch()
    if arch != "cpu" and running in CPU_ARCHES:
        raise ArchUnavailable(f"arch = {arch!r} is not available on this machine (Taichi fell back to the CPU, "
                              f"{running}); use arch = 'cpu' or a machine with that GPU backend")


def current_arch() -> str | None:
    """The running Taichi backend ("x64", "cuda", ...), or None before :func:`init`."""
    if not is_initialized():
        return None
    return str(impl.current_cfg().arch).split(".")[-1]


def require_initialized() -> None:
    """Raise a clear error unless Taichi runs in float64 (see :func:`init`)."""
    if not is_initialized():
        raise RuntimeError(
            "Taichi is not initialised: call tbem.kernels.init() once in your entry point "
            "(or use the NumPy reference backend)"
        )
    if impl.get_runtime().default_fp != ti.f64:
        raise RuntimeError("Taichi runs with default_fp != f64; call tbem.kernels.init() before any other ti.init")
