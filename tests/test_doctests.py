"""Every ``>>>`` example in the installed package runs and prints what it says.

The modules are found by walking the installed package: ``trajopt``, and ``trajopt.problems``
and ``trajopt.solvers`` on their own paths (an editable install maps them to the repository's
``problems/`` and ``solvers/`` folders, outside ``trajopt.__path__``); a module whose source holds
no ``>>>`` is not imported. Each docstring with examples is one test case, run in a temporary folder (an example
that writes files writes them there) with ``ELLIPSIS`` and ``NORMALIZE_WHITESPACE``.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import pkgutil

import pytest

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


PACKAGES = ("trajopt", "trajopt.problems", "trajopt.solvers")


def _walk():
    for package in PACKAGES:
        yield package
        for info in pkgutil.walk_packages(importlib.import_module(package).__path__, package + "."):
            yield info.name


def _modules_with_examples() -> list[str]:
    names = []
    for name in sorted(set(_walk())):
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            continue
        with open(spec.origin, encoding="utf-8") as f:
            if ">>>" in f.read():
                names.append(name)
    return names


def _cases() -> list[tuple[str, str]]:
    """(module, docstring name) for every docstring with at least one example."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    cases = []
    for name in _modules_with_examples():
        module = importlib.import_module(name)
        for test in finder.find(module, name):
            if test.examples:
                cases.append((name, test.name))
    return sorted(set(cases))


CASES = _cases()


def test_the_package_has_examples():
    modules = {module for module, _ in CASES}
    assert "trajopt" in modules and "trajopt.app.api" in modules
    assert any(m.startswith("trajopt.problems.") for m in modules)
    assert any(m.startswith("trajopt.solvers.") for m in modules)


@pytest.mark.parametrize(("module", "name"), CASES, ids=[name for _, name in CASES])
def test_docstring_examples(module, name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    finder = doctest.DocTestFinder(exclude_empty=True)
    (test,) = [t for t in finder.find(importlib.import_module(module), module) if t.name == name]
    lines: list[str] = []
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    outcome = runner.run(test, out=lines.append, clear_globs=True)
    assert outcome.failed == 0, f"{outcome.failed} of {outcome.attempted} examples of {name} failed:\n" + "".join(lines)
