"""Public names of a package imported on first use (PEP 562), so that importing it is light.

``import ibtree`` then costs the package's ``__init__`` alone, and a program that plans
imports the planner's modules, not the readers, writers, report and chunked solvers beside
them. Each name still lives in one module and is imported from there once, on first access
(``ibtree.Planner``, ``from ibtree import Planner``), then kept in the package's namespace.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, tuple[str, ...]]) -> tuple[Callable, Callable]:
    """The module ``__getattr__`` and ``__dir__`` of a package whose public names load lazily.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to tuple of str
        Relative module name (``".core.levels"``) to the names it gives the package.

    Returns
    -------
    (getattr, dir) : tuple of two callables
        Bind them to the package's ``__getattr__`` and ``__dir__``.

    Notes
    -----
    A name the table lacks that is a submodule of the package is imported and returned (the
    package's submodules stay reachable as attributes, as when ``__init__`` imported them);
    any other name raises :class:`AttributeError`.

    Examples
    --------
    >>> get, names = lazy_exports("ibtree", {".errors": ("InputError",)})
    >>> get("InputError").__name__, "InputError" in names()
    ('InputError', True)
    >>> get("errors").__name__
    'ibtree.errors'
    """
    module_of = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str):
        module = module_of.get(name)
        if module is None:
            # A submodule not imported yet (``ibtree.io.rasters`` after ``import ibtree``),
            # as when the package imported them all; importing it binds it in the package.
            if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
                return importlib.import_module(f"{package}.{name}")
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)  # later look-ups skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(module_of))

    return __getattr__, __dir__
