"""The public API: every name in __all__ resolves, and import stays light."""

from __future__ import annotations

import importlib
import importlib.resources
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import ibtree

#: The packages whose public names are imported on first use (PEP 562 ``__getattr__``).
LAZY_PACKAGES = ("ibtree", "ibtree.cli", "ibtree.io", "ibtree.planning", "ibtree.scale")


def _fresh(code: str) -> str:
    """What ``code`` prints in a fresh interpreter (the names not yet imported)."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("package", LAZY_PACKAGES + ("ibtree.live", "ibtree.export", "ibtree.core", "ibtree.report"))
def test_every_name_in_all_resolves(package):
    module = importlib.import_module(package)
    names = getattr(module, "__all__", [])
    assert len(set(names)) == len(names)
    for name in names:
        assert getattr(module, name) is not None, name
        assert name in dir(module), name
    if names:  # a star import gives __all__, lazy names included
        namespace = {}
        exec(f"from {package} import *", namespace)
        assert sorted(set(namespace) - {"__builtins__"}) == sorted(names)


def test_import_is_light_planning_loads_what_it_uses_and_lazy_names_resolve():
    """In one fresh interpreter: ``import ibtree`` imports no third-party package and none of
    its own modules; the names of the issue's planning sequence (read a map, the levels, the
    best tree, the planner) bring numpy, not scipy, click, Numba, matplotlib or the readers'
    extras, nor the report, export, live, scale or CLI layers; then every lazy package lists
    its names in ``dir`` before their first use, reaches a submodule not imported yet as an
    attribute, and raises the usual AttributeError for any other name."""
    code = (
        "import sys, json, importlib\n"
        "before = set(sys.modules)\n"
        "import ibtree\n"
        "bare = sorted(set(sys.modules) - before)\n"
        "from ibtree.io import read_map\n"
        "for name in ('Problem', 'compute_levels', 'best_tree', 'Planner', 'traversable_cells'):\n"
        "    getattr(ibtree, name)\n"
        "planning = sorted(sys.modules)\n"
        f"lazy = {{}}\nfor package in {list(LAZY_PACKAGES)!r}:\n"
        "    module = importlib.import_module(package)\n"
        "    listed = all(name in dir(module) for name in module.__all__)\n"
        "    try:\n"
        "        module.no_such_name\n"
        "        message = None\n"
        "    except AttributeError as error:\n"
        "        message = str(error)\n"
        "    lazy[package] = [listed, message]\n"
        "submodules = [ibtree.io.rasters.__name__, ibtree.export.encoding.__name__, ibtree.core.jit.__name__]\n"
        "print(json.dumps([bare, planning, lazy, submodules]))\n"
    )
    bare, planning, lazy, submodules = json.loads(_fresh(code))
    assert [m for m in bare if m.startswith("ibtree")] == ["ibtree", "ibtree.lazy"]
    assert {m.split(".")[0] for m in bare} - set(sys.stdlib_module_names) == {"ibtree"}
    assert "numpy" in planning
    heavy = ("scipy", "click", "matplotlib", "numba", "rich", "zarr", "dask", "rosbags", "yaml")
    assert [m for m in planning if m.split(".")[0] in heavy] == []
    layers = ("ibtree.report", "ibtree.export", "ibtree.live", "ibtree.scale", "ibtree.cli")
    assert [m for m in planning if m.startswith(layers)] == []
    for package, (listed, message) in lazy.items():
        assert listed, package
        assert message == f"module {package!r} has no attribute 'no_such_name'"
    # As when the packages imported all their submodules.
    assert submodules == ["ibtree.io.rasters", "ibtree.export.encoding", "ibtree.core.jit"]


#: ``ibtree.__all__`` before the package was split into subpackages: every name still imports.
NAMES_BEFORE_THE_SUBPACKAGES = (
    "Abstraction",
    "BetaPath",
    "Frame",
    "BudgetResult",
    "ChunkedSolution",
    "InputError",
    "Levels",
    "Problem",
    "Sweep",
    "beta_path",
    "best_tree",
    "compute_levels",
    "default_map",
    "gaussian_prior",
    "greedy_search",
    "load",
    "log_beta_grid",
    "q_tree_search",
    "solve_chunked",
    "sweep_betas",
    "uniform_prior",
    "write_sweep_csv",
    "GridGraph",
    "PlanResult",
    "Planner",
    "ScenarioSet",
    "plan",
    "read_scenarios",
    "traversable_cells",
)


def test_names_of_the_flat_layout_still_import():
    assert set(NAMES_BEFORE_THE_SUBPACKAGES) <= set(ibtree.__all__)
    for name in NAMES_BEFORE_THE_SUBPACKAGES:
        exec(f"from ibtree import {name}", {})


def test_no_module_imports_a_private_name_of_another():
    """Only public names cross modules: no ``from .x import _y`` anywhere in the package or
    the tests (read as text, so lazy imports count)."""
    import pathlib

    root = pathlib.Path(ibtree.__file__).parent
    pattern = re.compile(r"^\s*from\s+[.\w]+\s+import\s+\(?[^#\n]*\b_[A-Za-z]\w*", re.M)
    files = list(root.rglob("*.py")) + list(pathlib.Path(__file__).parent.rglob("*.py"))
    offenders = [str(path) for path in files if pattern.search(path.read_text(encoding="utf-8"))]
    assert offenders == []


ROOT = Path(__file__).resolve().parents[1]


def test_package_metadata_spdx_licence_and_py_typed():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "BSD-3-Clause"  # an SPDX expression, not a TOML table
    assert (importlib.resources.files("ibtree") / "py.typed").is_file()
