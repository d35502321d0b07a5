"""Hard dependencies are imported, never skipped: a missing or broken one fails the suite."""

import ast
import importlib
import tomllib
from pathlib import Path

import pytest

HERE = Path(__file__).parent
PYPROJECT = HERE.parent / "pyproject.toml"

#: distribution name -> import name, where they differ
IMPORT_NAMES = {"pyyaml": "yaml", "pydantic-settings": "pydantic_settings", "nptdms": "nptdms", "salib": "SALib",
                "pin": "pinocchio", "pytest-xdist": "xdist"}


def _requirements(extra: str | None = None) -> list[str]:
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]
    reqs = project["dependencies"] if extra is None else project["optional-dependencies"][extra]
    names = []
    for r in reqs:
        name = r.split(";")[0].strip()
        for sep in "<>=!~[ ":
            name = name.split(sep)[0]
        names.append(name.lower())
    return names


HARD = _requirements() + _requirements("test")


@pytest.mark.parametrize("dist", HARD)
def test_every_declared_dependency_imports(dist):
    """Everything pyproject.toml requires for the package and its tests is installed and imports."""
    importlib.import_module(IMPORT_NAMES.get(dist, dist.replace("-", "_")))


def test_no_test_skips_on_a_hard_dependency():
    """pytest.importorskip on a dependency the package requires would turn a broken install into skipped
    tests: every test module imports them plainly instead."""
    hard = {IMPORT_NAMES.get(d, d.replace("-", "_")) for d in HARD}
    found = []
    for path in sorted(HERE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "importorskip"
                    and node.args and isinstance(node.args[0], ast.Constant) and node.args[0].value in hard):
                found.append(f"{path.name}:{node.lineno}: importorskip({node.args[0].value!r})")
    assert not found, "\n".join(found)
