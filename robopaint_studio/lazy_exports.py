"""A package namespace that imports a submodule only when one of its names is first used.

``render``, ``sample``, ``export`` and ``review`` re-export many names from heavy submodules (MuJoCo's GL,
the retargeting, h5py); importing one light submodule, or spawning a worker, must not load them all. Each
such package keeps a table of its public names and the submodule that defines each one, and gets its
module-level ``__getattr__`` from :func:`lazy_getattr`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping

__all__ = ["lazy_getattr", "module_of_names"]


def module_of_names(names_by_module: Mapping[str, Iterable[str]]) -> dict[str, str]:
    """``{name: module}`` from ``{module: names}`` (modules relative to the package, e.g. ``".store"``)."""
    return {name: module for module, names in names_by_module.items() for name in names}


def lazy_getattr(package: str, module_of: Mapping[str, str]) -> Callable[[str], object]:
    """A module-level ``__getattr__`` for ``package``: ``module_of`` maps each public name to the submodule
    (relative, e.g. ``".store"``) that defines it, imported the first time the name is looked up."""

    def __getattr__(name: str) -> object:
        module = module_of.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module, package), name)

    return __getattr__
