"""The public API: every name in __all__ resolves, and import stays light."""

from __future__ import annotations

import importlib.resources
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import ibtree


def test_every_name_in_all_resolves():
    for name in ibtree.__all__:
        assert getattr(ibtree, name) is not None, name
    assert len(set(ibtree.__all__)) == len(ibtree.__all__)


def test_import_does_not_load_matplotlib():
    code = "import sys, ibtree; print('matplotlib' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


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
