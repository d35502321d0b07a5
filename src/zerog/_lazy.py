"""Names a package loads on first use (PEP 562), for the packages whose heavy parts a command may not need."""

from __future__ import annotations

import importlib

__all__ = ["lazy_names"]


def lazy_names(package: str, lazy: dict[str, str], namespace: dict):
    """``(__getattr__, __dir__)`` for ``package``: each name of ``lazy`` (name -> ".submodule") is imported from its
    submodule the first time it is asked for, then kept in the package's ``namespace`` (its globals())."""

    def __getattr__(name: str):
        try:
            module = lazy[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module, package), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(lazy))

    return __getattr__, __dir__
