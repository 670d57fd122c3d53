"""Architecture rules checked on the source: imports point downward, ti.init only in entry points.

Each tbem module has a layer; a module may import only from strictly lower layers (kernels know
panels, not wings; the pitch laws know the Newmark stepper, not the case file; the solver knows
the laws, not the outputs). A module missing from the map fails the test, so a new module must
be placed in it on purpose. ``diagnostics`` and ``studies`` sit above tbem and use its public API.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LAYERS = {
    0: ["tbem._version", "tbem.validation", "tbem.frames", "tbem.accuracy", "tbem.timediff", "tbem.newmark",
        "tbem.kernels.core", "tbem.kernels.panels", "tbem.kernels.elements", "tbem.kernels.backend",
        "tbem.io.atomic", "tbem.wake", "tbem.symmetry", "tbem.schedule"],
    1: ["tbem.kernels.influence", "tbem.kernels.reference", "tbem.kinematics", "tbem.heave", "tbem.resources",
        "tbem.geometry.airfoils", "tbem.geometry.mesh", "tbem.io.vtk", "tbem.kernels.tree", "tbem.charts",
        "tbem.plots"],
    2: ["tbem.kernels", "tbem.kernels.tree_moments", "tbem.kernels.treecode", "tbem.kernels.treecode_reference", "tbem.geometry.primitives", "tbem.geometry.wing", "tbem.structure",
        "tbem.surface_gradient", "tbem.morino", "tbem.records", "tbem.io.wake_output"],
    3: ["tbem.pitch_laws", "tbem.forces", "tbem.wake_evaluation"],
    4: ["tbem.config", "tbem.steady", "tbem.unsteady"],
    5: ["tbem.results", "tbem.field"],
    6: ["tbem.io.run_output", "tbem.convergence"],
    # the sweep layer: records and progress; the sweep file and the worker; the Dataset and the
    # executors; the driver; its public namespace
    7: ["tbem.sweep.records", "tbem.sweep.progress"],
    8: ["tbem.sweep.spec", "tbem.sweep.worker"],
    9: ["tbem.sweep.dataset", "tbem.sweep.executors"],
    10: ["tbem.sweep.driver"],
    11: ["tbem.sweep"],
    12: ["tbem.cli", "tbem"],
    13: ["tbem.__main__"],
}
LAYER = {name: level for level, names in LAYERS.items() for name in names}
EMPTY_PACKAGES = {"tbem.geometry", "tbem.io"}  # namespaces only, no code


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _tbem_imports(source: str):
    """Modules of tbem that ``source`` imports (``from pkg import mod`` counts as pkg.mod)."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.split(".")[0] == "tbem")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "tbem":
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                yield full if full in LAYER else node.module


def _modules(package):
    return sorted((ROOT / package).rglob("*.py"))


def _violations(name: str, source: str) -> list[str]:
    if name not in LAYER:
        return [f"{name} has no layer in tests/test_layering.py"]
    out = []
    for target in _tbem_imports(source):
        if target == name:
            continue
        level = LAYER.get(target)
        if level is None and target not in EMPTY_PACKAGES:
            out.append(f"{name} imports {target}, which has no layer")
        elif level is not None and level >= LAYER[name]:
            out.append(f"{name} (layer {LAYER[name]}) imports {target} (layer {level}): not downward")
    return out


def test_every_module_has_a_layer_and_imports_only_downward():
    problems = []
    for path in _modules("tbem"):
        name = _module_name(path)
        if name in EMPTY_PACKAGES:
            assert not path.read_text().strip(), f"{name} should stay an empty namespace"
            continue
        problems += _violations(name, path.read_text())
    assert not problems, "\n".join(problems)


def test_the_check_catches_an_upward_import():
    """The rule must be able to fail: the wake importing the solver is reported."""
    source = (ROOT / "tbem" / "wake.py").read_text() + "\nfrom tbem.unsteady import Simulation\n"
    assert _violations("tbem.wake", source) == ["tbem.wake (layer 0) imports tbem.unsteady (layer 4): not downward"]
    assert _violations("tbem.wake", (ROOT / "tbem" / "wake.py").read_text()) == []


def test_tbem_does_not_import_diagnostics_or_studies():
    for path in _modules("tbem"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            for n in names:
                assert not n.startswith(("diagnostics", "studies")), f"{path} imports {n}"


def test_no_ti_init_at_import():
    for package in ("tbem", "diagnostics", "studies", "benchmarks"):
        for path in _modules(package):
            tree = ast.parse(path.read_text())
            for node in tree.body:  # module level only
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    continue
                for call in ast.walk(node):
                    if isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) and call.func.attr == "init":
                        owner = call.func.value
                        if isinstance(owner, ast.Name) and owner.id in ("ti", "taichi"):
                            raise AssertionError(f"{path} calls {owner.id}.init at import")


def test_diagnostics_use_only_the_public_tbem_api():
    """diagnostics reads run folders and the public tbem namespace (tbem.__all__), never the
    solver's modules: ``import tbem`` and ``from tbem import <public name>`` only."""
    import tbem

    problems = []
    for path in _modules("diagnostics"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                problems += [f"{path.name}: import {a.name}" for a in node.names
                             if a.name.startswith("tbem.")]
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "tbem":
                if node.module != "tbem":
                    problems.append(f"{path.name}: from {node.module} import ...")
                else:
                    problems += [f"{path.name}: from tbem import {a.name} (not in tbem.__all__)"
                                 for a in node.names if a.name not in tbem.__all__]
    assert not problems, "\n".join(problems)
