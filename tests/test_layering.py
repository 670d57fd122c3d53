"""Architecture rules checked on the source (CONVENTIONS.md §2.1).

* ``tbem.kernels`` imports nothing else from tbem: kernels know panels, not wings;
* ``tbem`` never imports ``diagnostics`` or ``studies``;
* no module calls ``ti.init`` at import time (only ``tbem.kernels.backend.init`` may call it,
  inside a function).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _modules(package):
    return sorted((ROOT / package).rglob("*.py"))


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_kernels_import_only_kernels():
    for path in _modules("tbem/kernels"):
        for name in _imports(path):
            if name.startswith("tbem"):
                assert name.startswith("tbem.kernels"), f"{path.name} imports {name}"


def test_tbem_does_not_import_diagnostics_or_studies():
    for path in _modules("tbem"):
        for name in _imports(path):
            assert not name.startswith(("diagnostics", "studies")), f"{path} imports {name}"


def test_no_ti_init_at_import():
    for package in ("tbem", "diagnostics", "studies", "benchmarks"):
        for path in _modules(package):
            tree = ast.parse(path.read_text())
            for node in tree.body:  # module level only
                for call in ast.walk(node) if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) else []:
                    if isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) and call.func.attr == "init":
                        owner = call.func.value
                        if isinstance(owner, ast.Name) and owner.id in ("ti", "taichi"):
                            raise AssertionError(f"{path} calls {owner.id}.init at import")


def test_diagnostics_is_importable():
    import diagnostics  # noqa: F401
