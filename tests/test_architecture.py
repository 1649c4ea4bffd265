"""The packages' layering: no module imports a layer above its own, and the core never loads pydrake.

Layers, lowest first (drake_grasp/__init__.py explains them):

(a) core, pydrake-free: drake_grasp/__init__, paths, rig, camera_view, dataset/*, pool, modalities, storage, locking,
    stats, variants, adjustments
(b) training/*                                   may import (a)
(c) the simulation: every other drake_grasp module except commands and cli
                                                 may import (a); never training or studies
(d) studies/*                                    may import (a), (b), (c)
(e) drake_grasp/commands/*, drake_grasp/cli      may import anything

Every import of every module counts, including those inside functions: a function-level import
is a dependency all the same. Imports of third-party packages are not constrained here, except
that (a) and (b) import no pydrake (checked in the source and, transitively, in a fresh process).

Within drake_grasp the imports also form no cycle, at each level of packages: among its top-level
modules and subpackages (each subpackage one unit, e.g. drake_grasp.objects), and among the
modules and subpackages inside each subpackage (e.g. objects.library and objects.user). A cycle
means neither side can be read, tested or changed without the other.
"""

import ast
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("drake_grasp", "training", "studies")
CORE = {"drake_grasp", "drake_grasp.paths", "drake_grasp.rig", "drake_grasp.camera_view", "drake_grasp.pool",
        "drake_grasp.modalities", "drake_grasp.sensor_models", "drake_grasp.storage", "drake_grasp.locking",
        "drake_grasp.stats", "drake_grasp.variants", "drake_grasp.adjustments"}
CORE_PACKAGES = ("drake_grasp.dataset",)  # and everything in them
ALLOWED = {"a": {"a"}, "b": {"a", "b"}, "c": {"a", "c"}, "d": {"a", "b", "c", "d"}, "e": {"a", "b", "c", "d", "e"}}
NAMES = {"a": "(a) core", "b": "(b) training", "c": "(c) simulation", "d": "(d) studies", "e": "(e) commands"}


def layer_of(module: str) -> str:
    """'a' .. 'e' for a project module's dotted name."""
    if module in CORE or any(module == p or module.startswith(p + ".") for p in CORE_PACKAGES):
        return "a"
    top = module.split(".")[0]
    if top == "training":
        return "b"
    if top == "studies":
        return "d"
    if module == "drake_grasp.cli" or module == "drake_grasp.commands" or module.startswith("drake_grasp.commands."):
        return "e"
    return "c"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules() -> dict:
    """Dotted name -> path of every .py file of the three packages."""
    return {module_name(path): path for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))}


def imported_modules(module: str, source: str, known: set) -> list:
    """(line, dotted name) of every module `source` imports, anywhere in it. `from X import Y`
    counts as X.Y when that is a module of the project (`from drake_grasp import rig`), else X."""
    package = module if module in known and _is_package(module) else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolved against the importing module's package
                anchor = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                found.append((node.lineno, candidate if candidate in known else base))
    return found


def _is_package(module: str) -> bool:
    return (ROOT / Path(*module.split(".")) / "__init__.py").is_file()


def violations(module: str, source: str, known: set) -> list:
    """'module (layer) line N imports target (layer)' for every import of a layer it may not use."""
    mine = layer_of(module)
    bad = []
    for line, target in imported_modules(module, source, known):
        top = target.split(".")[0]
        if top in PACKAGES:
            theirs = layer_of(target)
            if theirs not in ALLOWED[mine]:
                bad.append(f"{module} {NAMES[mine]} line {line} imports {target} {NAMES[theirs]}")
        elif top in ("pydrake", "drake") and mine in ("a", "b"):
            bad.append(f"{module} {NAMES[mine]} line {line} imports {target}: (a) and (b) never load pydrake")
    return bad


def test_the_layers_are_known_for_the_modules_that_define_them():
    assert layer_of("drake_grasp") == layer_of("drake_grasp.rig") == layer_of("drake_grasp.dataset.schema") == "a"
    assert layer_of("training.scorer") == "b" and layer_of("studies.reproduction.pipeline") == "d"
    assert layer_of("drake_grasp.selection.runner") == layer_of("drake_grasp.scenario") == "c"
    assert layer_of("drake_grasp.commands.train") == layer_of("drake_grasp.cli") == "e"


def test_the_checker_sees_imports_inside_functions_and_from_imports():
    known = set(project_modules())
    source = ("import numpy\nfrom drake_grasp import rig\n\n"
              "def load():\n    from training.train import CHECKPOINT\n    import studies.reproduction.scales\n")
    found = violations("drake_grasp.selection.runner", source, known)
    assert found == [
        "drake_grasp.selection.runner (c) simulation line 5 imports training.train (b) training",
        "drake_grasp.selection.runner (c) simulation line 6 imports studies.reproduction.scales (d) studies"]
    assert violations("drake_grasp.rig", "def f():\n    from pydrake.math import RigidTransform\n", known)
    assert violations("drake_grasp.commands.study", source, known) == []


def test_no_module_imports_a_layer_above_its_own():
    modules = project_modules()
    known = set(modules)
    bad = [line for module, path in modules.items() for line in violations(module, path.read_text(), known)]
    assert not bad, "imports across the layers (tests/test_architecture.py):\n" + "\n".join(bad)


def test_the_core_and_training_load_no_pydrake():
    """Transitively, in a fresh process: importing every module of (a) and (b) loads no pydrake."""
    names = sorted(module for module in project_modules() if layer_of(module) in ("a", "b"))
    assert "drake_grasp.dataset.reader" in names and "training.scorer" in names and "drake_grasp.rig" in names
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            "loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('pydrake', 'drake'))\n"
            "assert not loaded, loaded[:5]\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.parametrize("package", ["training", "studies"])
def test_commands_live_in_the_commands_package(package):
    """Every `register(subparsers)` of the command line is in drake_grasp/commands/."""
    modules = {m: p for m, p in project_modules().items() if m.split(".")[0] == package}

    def registers(path):
        body = ast.parse(path.read_text()).body
        return any(isinstance(node, ast.FunctionDef) and node.name == "register" for node in body)

    assert [module for module, path in modules.items() if registers(path)] == []


# ---- no import cycles inside drake_grasp ------------------------------------------------------

def import_edges(sources: dict, known: set) -> list:
    """(module, line, target) for every import, anywhere in a module of `sources` {dotted name:
    source}, of another module of drake_grasp."""
    return sorted({(module, line, target) for module, source in sources.items()
                   for line, target in imported_modules(module, source, known)
                   if target in known and target.split(".")[0] == "drake_grasp" and target != module})


def unit_in(package: str, module: str) -> str | None:
    """The unit of `package` that holds `module`: the package itself (its __init__), or the child
    module or subpackage `module` is or lies in; None outside `package`."""
    if module == package:
        return package
    if not module.startswith(package + "."):
        return None
    return f"{package}.{module[len(package) + 1:].split('.')[0]}"


def import_cycles(package: str, edges) -> list:
    """The import cycles among `package`'s units: each a sorted list of units that all reach one
    another (a strongly connected component of two or more), with the imports that join them."""
    graph, why = defaultdict(set), defaultdict(list)
    for module, line, target in edges:
        a, b = unit_in(package, module), unit_in(package, target)
        if a is not None and b is not None and a != b:
            graph[a].add(b)
            why[a, b].append(f"{module} line {line} imports {target}")
    found = []
    for component in _strongly_connected(graph):
        if len(component) > 1:
            members = sorted(component)
            found.append((members, [f"{a} -> {b}: {reason}" for a in members for b in members
                                    for reason in why.get((a, b), [])]))
    return sorted(found)


def _strongly_connected(graph) -> list:
    """Tarjan's strongly connected components of {node: set of successors}."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph.get(node, ())):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = set()
            while node not in component:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
            components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def drake_grasp_packages(modules) -> list:
    """drake_grasp and every subpackage of it, at any depth."""
    return sorted(m for m, path in modules.items() if m.split(".")[0] == "drake_grasp" and path.name == "__init__.py")


def test_the_cycle_checker_finds_cycles_through_function_level_imports():
    known = {"drake_grasp", "drake_grasp.station", "drake_grasp.scenario", "drake_grasp.objects",
             "drake_grasp.objects.check", "drake_grasp.objects.library", "drake_grasp.objects.user"}
    sources = {
        "drake_grasp.station": "def add():\n    from drake_grasp.objects import library\n",
        "drake_grasp.objects.check": "from drake_grasp.station import build_station\n",
        "drake_grasp.objects.library": "from drake_grasp.objects.user import user_info\nimport drake_grasp.scenario\n",
        "drake_grasp.objects.user": "def add():\n    from drake_grasp.objects.library import build_model\n",
    }
    edges = import_edges(sources, known)
    assert import_cycles("drake_grasp", edges) == [(
        ["drake_grasp.objects", "drake_grasp.station"],
        ["drake_grasp.objects -> drake_grasp.station: drake_grasp.objects.check line 1 imports drake_grasp.station",
         "drake_grasp.station -> drake_grasp.objects: drake_grasp.station line 2 imports drake_grasp.objects.library"])]
    assert import_cycles("drake_grasp.objects", edges) == [(
        ["drake_grasp.objects.library", "drake_grasp.objects.user"],
        ["drake_grasp.objects.library -> drake_grasp.objects.user: drake_grasp.objects.library line 1 imports "
         "drake_grasp.objects.user",
         "drake_grasp.objects.user -> drake_grasp.objects.library: drake_grasp.objects.user line 2 imports "
         "drake_grasp.objects.library"])]
    del sources["drake_grasp.objects.check"], sources["drake_grasp.objects.user"]
    edges = import_edges(sources, known)
    assert import_cycles("drake_grasp", edges) == import_cycles("drake_grasp.objects", edges) == []


def test_drake_grasp_has_no_import_cycles():
    """Between its top-level modules and subpackages, and between the modules of each subpackage."""
    modules = project_modules()
    known = set(modules)
    edges = import_edges({m: path.read_text() for m, path in modules.items() if m.split(".")[0] == "drake_grasp"},
                         known)
    packages = drake_grasp_packages(modules)
    assert {"drake_grasp", "drake_grasp.objects", "drake_grasp.gelsight"} <= set(packages)
    bad = [f"in {package}: {' <-> '.join(members)}\n    " + "\n    ".join(reasons)
           for package in packages for members, reasons in import_cycles(package, edges)]
    assert not bad, "import cycles (tests/test_architecture.py):\n" + "\n".join(bad)
