"""The scenarios shipped inside the package (``zerog/scenarios/*.toml``), found and described without loading them.

Kept apart from :mod:`.loading` so that ``zerog scenarios`` reads the files' names and descriptions with
:mod:`tomllib` alone, without the schema (pydantic), the dynamics or the engines a full load needs; every
packaged file is loaded and checked in full by the test suite.
"""

from __future__ import annotations

import tomllib
from importlib import resources

__all__ = ["builtin_path", "builtin_scenarios", "builtin_descriptions"]


def builtin_path(name: str):
    """The packaged scenario file ``name`` (a Traversable)."""
    return resources.files("zerog").joinpath("scenarios", f"{name}.toml")


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    return sorted(p.name[:-5] for p in resources.files("zerog").joinpath("scenarios").iterdir() if p.name.endswith(".toml"))


def builtin_descriptions() -> list[tuple[str, str, bool]]:
    """(name, its ``description``, True) of every packaged scenario; (name, why it cannot be read, False) for a
    broken one."""
    out = []
    for name in builtin_scenarios():
        try:
            data = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
            text = data.get("description", "")
            out.append((name, text if isinstance(text, str) else repr(text), True))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            out.append((name, f"{type(e).__name__}: {e}", False))
    return out
