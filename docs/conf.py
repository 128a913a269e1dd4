"""Sphinx configuration of the ibtree documentation (``make docs``).

The build is offline: the theme's assets and MathJax (``sphinx-mathjax-offline``) are copied
into ``_build/html``, so no page loads anything from the network. The gallery's examples run
during the build and draw their figures from data in the repository (``tests/data``) or data
they generate.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import ibtree

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# The gallery's examples find the repository's test maps through this variable.
os.environ.setdefault("IBTREE_REPO", str(ROOT))
# Figures are drawn without a display.
os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(HERE))

project = "ibtree"
author = "the ibtree authors"
copyright = "the ibtree authors"
release = ibtree.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    # Serves MathJax from the build's own _static (no CDN).
    "sphinx-mathjax-offline",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip",
                    "**.md5", "**.codeobj.json"]
templates_path = ["_templates"]

# MyST: $...$ and $$...$$ math, anchors on headings for cross-page links.
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# The API reference: one page per public name of ibtree.__all__ (api.rst lists them).
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "pydata_sphinx_theme"
html_title = f"ibtree {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
# Pages without sub-pages get no left sidebar (it would be empty).
html_sidebars = {name: [] for name in ("index", "getting_started", "method", "architecture", "benchmarks",
                                         "contributing", "changelog")}
html_show_sourcelink = False

sphinx_gallery_conf = {
    "examples_dirs": ["examples"],
    # "Examples using X" on each API page.
    "doc_module": ("ibtree",),
    "backreferences_dir": "api/generated/backreferences",
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    # An example that raises fails the build (with -W).
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    # The execution-times pages load DataTables from a CDN: not written (the site is offline).
    "write_computation_times": False,
    "plot_gallery": "True",
}


def _check_api_pages() -> None:
    """Fail the build when a name of ``ibtree.__all__`` has no page in api.rst, or api.rst
    lists a name that is not public (the reference must be the API, not a list kept by hand
    that drifts from it)."""
    listed = set()
    in_summary = False
    for line in (HERE / "api.rst").read_text().splitlines():
        if line.startswith(".. autosummary::"):
            in_summary = True
        elif in_summary and line.startswith("   ") and not line.strip().startswith(":"):
            listed.add(line.strip())
        elif in_summary and line and not line.startswith(" "):
            in_summary = False
    listed.discard("")
    public = set(ibtree.__all__)
    missing, extra = sorted(public - listed), sorted(listed - public)
    if missing or extra:
        raise RuntimeError(f"docs/api.rst: names of ibtree.__all__ without a page {missing}; "
                           f"names listed that ibtree.__all__ lacks {extra}")


_check_api_pages()


def _check_dotted_names() -> None:
    """Fail the build when a page names ``ibtree.x.y`` in code that does not resolve, so the
    pages follow the code when modules move (format names such as ``ibtree.path/1`` are not
    Python names and are skipped)."""
    import importlib
    import re

    pattern = re.compile(r"`(ibtree(?:\.[A-Za-z_]\w*)+)(?![\w/])")
    wrong = []
    pages = [*HERE.rglob("*.md"), ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "CHANGELOG.md"]
    for page in pages:
        if "_build" in page.parts or page.name == "CHANGELOG.md":  # the changelog names old paths
            continue
        for name in sorted(set(pattern.findall(page.read_text()))):
            parts = name.split(".")
            for cut in range(len(parts), 0, -1):
                try:
                    target = importlib.import_module(".".join(parts[:cut]))
                except ImportError:
                    continue
                try:
                    for attribute in parts[cut:]:
                        target = getattr(target, attribute)
                except AttributeError:
                    wrong.append(f"{page.relative_to(ROOT)}: {name}")
                break
            else:
                wrong.append(f"{page.relative_to(ROOT)}: {name}")
    if wrong:
        raise RuntimeError("names in the docs that do not resolve: " + "; ".join(wrong))


_check_dotted_names()
