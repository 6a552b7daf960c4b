"""numba's cache cannot go stale across files: every numba function of core is defined in the
kernel file core/edge_kernels.py (the polygon's edges: the band, Force-Angle and ZMP), importing
nothing but numpy, numba and math (numba's on-disk cache keys a kernel on its own file only, so a
helper inlined from another file could change without the caller being recompiled).  The kernels
that walk the tree are C (core/native/, tests/core/test_engine.py)."""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import numba.core.dispatcher
import pytest

import tipover.core

CORE = Path(tipover.core.__file__).parent
KERNEL_FILES = ("edge_kernels.py",)
KERNELS = {f"tipover.core.{name.removesuffix('.py')}" for name in KERNEL_FILES}


def _core_modules() -> list[str]:
    """Every module of tipover.core but the ``__main__`` scripts (importing one runs it)."""
    modules = pkgutil.walk_packages(tipover.core.__path__, "tipover.core.")
    return [m.name for m in modules if not m.name.endswith(".__main__")]


def test_every_numba_dispatcher_of_core_is_defined_in_a_kernel_file():
    found, elsewhere = 0, []
    for name in _core_modules():
        module = importlib.import_module(name)
        for attr, value in vars(module).items():
            if isinstance(value, numba.core.dispatcher.Dispatcher):
                found += 1
                if value.py_func.__module__ not in KERNELS:
                    elsewhere.append(f"{name}.{attr} defined in {value.py_func.__module__}")
    assert found >= 5, "the walk found no kernels: is tipover.core importable?"
    assert elsewhere == []


INSPECTS_NUMBA = {"cli/warmup.py"}
"""Files that import numba only to look at the kernels' dispatchers (``tipover warm-up`` lists what
it compiled); they define no compiled function, which the test checks."""
COMPILERS = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil", "generated_jit"}


def test_no_other_core_file_uses_numba():
    """Also catches a compiled function defined inside a function or a module no one imports."""
    bad = []
    for path in CORE.rglob("*.py"):
        if path.parent == CORE and path.name in KERNEL_FILES:
            continue
        tree = ast.parse(path.read_text())
        if str(path.relative_to(CORE)) in INSPECTS_NUMBA:
            used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
            used |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
            assert not used & COMPILERS, f"{path.relative_to(CORE)} compiles: {used & COMPILERS}"
            continue
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            bad += [f"{path.relative_to(CORE)}:{node.lineno}" for n in names if n.split(".")[0] == "numba"]
    assert bad == []


@pytest.mark.parametrize("name", KERNEL_FILES)
def test_kernel_files_import_only_numpy_numba_and_math(name: str) -> None:
    tree = ast.parse((CORE / name).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0 and node.module, "no relative imports"
            imported.add(node.module.split(".")[0])
    assert imported <= {"__future__", "math", "numba", "numpy"}


@pytest.mark.parametrize("name", KERNEL_FILES)
def test_every_kernel_is_cached_on_disk(name: str) -> None:
    """cache=True on every compiled function (else each process compiles them, ~40 s)."""
    tree = ast.parse((CORE / name).read_text())
    functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
    uncached = []
    for fn in functions:
        for deco in fn.decorator_list:
            assert isinstance(deco, ast.Call), f"{fn.name}: numba.njit(...) with its options"
            options = {k.arg: k.value for k in deco.keywords}
            if not (isinstance(options.get("cache"), ast.Constant) and options["cache"].value is True):
                uncached.append(fn.name)
    assert len(functions) >= 5
    assert uncached == []
