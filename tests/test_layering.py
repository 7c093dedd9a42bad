"""The layering of the package, from its own imports (an AST walk; nothing is imported).

Floors, from the ground up (``trajopt/__init__.py`` states the same):

0. ground floor — errors, checks, progress, verdict, geometry, parallel, jit;
1. models — flows, vehicles, control, kernels, estimation, simulate;
2. observability;
3. sciences — adaptive, wake, shear, lateral_line, guidance, levelset;
4. plotting;
5. studies (``trajopt.problems.<study>`` with ``spec``, ``registry``, ``files``) and back-ends
   (``trajopt.solvers``), meeting only through ``trajopt.solvers.protocols`` and
   ``trajopt.solvers.result``;
6. the registry of studies (``trajopt.problems`` itself), which imports every study;
7. the application (``trajopt.app``, the lazy API of ``trajopt/__init__``, ``__main__``).

Every import (at module level or inside a function) points to a floor below, or to a sibling
on the floors where siblings may lean on each other (ground, models, studies) without a cycle.
No import cycle between modules or sections; no import of another package's private module
or name.
"""

from __future__ import annotations

import ast
import importlib.util
import tomllib
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

GROUND = ("errors", "checks", "progress", "verdict", "geometry", "parallel", "jit")
MODELS = ("flows", "vehicles", "control", "kernels", "estimation", "simulate")
SCIENCES = ("adaptive", "wake", "shear", "lateral_line", "guidance", "levelset")
#: floors whose sections may import each other (acyclic): ground, models, studies, application
SIBLINGS_ALLOWED = (0, 1, 5, 7)
#: what a study may import of the back-ends
STUDY_MAY_IMPORT = ("trajopt.solvers.protocols", "trajopt.solvers.result")


def package_roots() -> dict[str, Path]:
    """Import name -> folder of the three installed roots, without importing the studies."""
    roots = {}
    for name in ("trajopt", "trajopt.problems", "trajopt.solvers"):
        spec = importlib.util.find_spec(name)
        roots[name] = Path(next(iter(spec.submodule_search_locations)))
    return roots


def modules(roots: dict[str, Path]) -> dict[str, Path]:
    """Every module of the package by its dotted name."""
    out: dict[str, Path] = {}
    for name, base in roots.items():
        for f in sorted(base.rglob("*.py")):
            parts = list(f.relative_to(base).with_suffix("").parts)
            if name == "trajopt" and parts and parts[0] in ("problems", "solvers"):
                continue  # an installed copy holds them inside trajopt/; they come from their own root
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([name, *parts])] = f
    return out


def section(module: str) -> str:
    """The section a module belongs to: ``trajopt.flows``, ``trajopt.problems.sensor``, ..."""
    parts = module.split(".")
    if module in ("trajopt", "trajopt.__main__", "trajopt.problems"):
        return module
    if parts[1] == "problems":
        return ".".join(parts[:3])
    return ".".join(parts[:2])


def floor(module: str) -> int:
    """The floor of a module (see the module docstring)."""
    parts = module.split(".")
    if module in ("trajopt", "trajopt.__main__") or parts[1] == "app":
        return 7
    if module == "trajopt.problems":
        return 6
    if parts[1] in ("problems", "solvers"):
        return 5
    if parts[1] == "plotting":
        return 4
    if parts[1] in SCIENCES:
        return 3
    if parts[1] == "observability":
        return 2
    if parts[1] in MODELS:
        return 1
    if parts[1] in GROUND:
        return 0
    raise AssertionError(f"{module} is on no floor: add it to tests/test_layering.py and trajopt/__init__.py")


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def imports(mods: dict[str, Path]) -> list[tuple[str, str, str | None, int]]:
    """``(importer, imported module, imported name or None, line)`` for every import of trajopt."""
    edges = []
    for mod, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [(a.name, None) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    pkg = mod if _is_package(path) else mod.rsplit(".", 1)[0]
                    for _ in range(node.level - 1):
                        pkg = pkg.rsplit(".", 1)[0]
                    base = f"{pkg}.{base}" if base else pkg
                targets = [(f"{base}.{a.name}", None) if f"{base}.{a.name}" in mods else (base, a.name)
                           for a in node.names]
            else:
                continue
            for target, name in targets:
                if target.split(".")[0] != "trajopt":
                    continue
                while target not in mods and "." in target:
                    target = target.rsplit(".", 1)[0]
                edges.append((mod, target, name, node.lineno))
    return edges


def _owner(module: str, mods: dict[str, Path]) -> str:
    """The package a module lives in (a package is its own owner)."""
    return module if _is_package(mods[module]) else module.rsplit(".", 1)[0]


def violations(edges, mods: dict[str, Path]) -> list[str]:
    """Every import that breaks a rule of the layering, as one line each."""
    found = []
    for a, b, name, line in edges:
        if a == b:
            continue
        where = f"{a}:{line} imports {b}" + (f".{name}" if name else "")
        fa, fb = floor(a), floor(b)
        sa, sb = section(a), section(b)
        if fb > fa:
            found.append(f"{where}: upward (floor {fa} -> {fb})")
        elif fb == fa and sa != sb and fa not in SIBLINGS_ALLOWED:
            found.append(f"{where}: a sibling section on floor {fa}")
        if sa.startswith("trajopt.problems") and sb == "trajopt.solvers" and b not in STUDY_MAY_IMPORT:
            found.append(f"{where}: a study uses a back-end beyond {', '.join(STUDY_MAY_IMPORT)}")
        if sa == "trajopt.solvers" and sb.startswith("trajopt.problems"):
            found.append(f"{where}: a back-end imports a study")
        private_module = any(p.startswith("_") and not p.startswith("__") for p in b.split("."))
        private_name = name is not None and name.startswith("_") and not name.startswith("__")
        home = _owner(b, mods) if private_name and not private_module else \
            ".".join(p for p in b.split(".")[: next(i for i, p in enumerate(b.split(".")) if p.startswith("_") and
                                                    not p.startswith("__"))]) if private_module else None
        if home is not None and not (a == home or a.startswith(home + ".")):
            found.append(f"{where}: a private module or name of another package")
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def tree():
    mods = modules(package_roots())
    return mods, imports(mods)


def test_every_import_points_down(tree):
    mods, edges = tree
    assert violations(edges, mods) == []


def test_no_import_cycle_between_modules_or_sections(tree):
    mods, edges = tree
    by_module, by_section = defaultdict(set), defaultdict(set)
    for a, b, _, _ in edges:
        if a != b and not b.startswith(a + "."):  # a package importing its own submodules is no cycle
            by_module[a].add(b)
        if section(a) != section(b):
            by_section[section(a)].add(section(b))
    assert cycles(by_module) == []
    assert cycles(by_section) == []


def test_the_rules_catch_what_they_are_for(tree):
    """Each rule refuses a made-up import that breaks it (the checker can fail)."""
    mods, _ = tree
    made_up = {
        "upward": ("trajopt.flows.rankine", "trajopt.app.cli", None),
        "a sibling section": ("trajopt.wake.estimation", "trajopt.adaptive.mission", None),
        "a study uses a back-end": ("trajopt.problems.formation.problem", "trajopt.solvers.grid", None),
        "a back-end imports a study": ("trajopt.solvers.grid", "trajopt.problems.formation.problem", None),
        "private": ("trajopt.levelset.field", "trajopt.estimation._kernels", None),
    }
    for rule, (a, b, name) in made_up.items():
        assert any(rule in v for v in violations([(a, b, name, 1)], mods)), rule
    assert violations([("trajopt.estimation.grid_filter", "trajopt.estimation._kernels", None, 1)], mods) == []
    assert violations([("trajopt.problems.sensor.problem", "trajopt.solvers.protocols", None, 1)], mods) == []
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


def test_the_install_lists_every_package():
    """``pyproject.toml`` names every package of the three folders (a new one is not left out)."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = set()
    for name, folder in config["package-dir"].items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base).parts
            if name == "trajopt" and rel and rel[0] in ("problems", "solvers"):
                continue
            found.add(".".join([name, *rel]))
    assert listed == found
