"""How zerog's modules import each other, and what a command that computes nothing loads (issue #21 Deliver 8,
issue #22 item 4).

- No import cycle between zerog's modules, counting the imports inside functions too (they hid three:
  arm <-> validate, scenario.reader <-> schema, study.analysis <-> figures). Imports of a package's
  ``__init__`` (``from .. import __version__``) are left out: the package is set up before its modules.
- ``zerog --help``, ``zerog scenarios``, ``zerog studies`` and (once its checks have passed in an earlier
  process) ``zerog check SCENARIO`` import none of the heavy engines: no numba (its import alone takes longer
  than a listing may), no sympy, matplotlib, Dask, MuJoCo, SciPy or pyarrow. A deterministic check of
  sys.modules in a subprocess; the CPU times are in benchmarks/cli.py.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import zerog
from helpers import HANG_S

SRC = Path(zerog.__file__).parent
HEAVY = ("numba", "llvmlite", "sympy", "matplotlib", "dask", "distributed", "mujoco", "scipy", "pyarrow", "SALib")


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _graph() -> tuple[dict[str, set[str]], dict[str, bool]]:
    mods: dict[str, bool] = {}
    files: dict[str, Path] = {}
    for p in SRC.rglob("*.py"):
        parts = list(p.relative_to(SRC.parent).with_suffix("").parts)
        pkg = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if pkg else parts)
        mods[name], files[name] = pkg, p
    graph: dict[str, set[str]] = {}
    for m, p in files.items():
        here = m.split(".") if mods[m] else m.split(".")[:-1]
        tree = ast.parse(p.read_text(encoding="utf-8"))
        typing_only = {id(d) for n in ast.walk(tree) if isinstance(n, ast.If) and _is_type_checking(n.test)
                       for b in n.body for d in ast.walk(b)}  # never executed: annotations only
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            targets = []
            if isinstance(node, ast.ImportFrom):
                base = here[:len(here) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                if t in mods and t != m and not mods[t]:
                    graph.setdefault(m, set()).add(t)
    return graph, mods


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_between_modules():
    graph, _ = _graph()
    assert graph.get("zerog.scenario.schema") is not None  # the walk saw the imports
    assert _cycles(graph) == []


def _modules_after(args: list[str], env: dict) -> list[str]:
    code = ("import sys, json\n"
            f"sys.argv = ['zerog'] + {args!r}\n"
            "from zerog_launch import main\n"
            "try:\n    main()\nexcept SystemExit as e:\n    code = e.code\nelse:\n    code = 0\n"
            f"sys.stderr.write('\\nMODULES ' + json.dumps([code, sorted({{m.split('.')[0] for m in sys.modules}} & set({list(HEAVY)!r}))]) + '\\n')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_S, env=env)
    line = [ln for ln in r.stderr.splitlines() if ln.startswith("MODULES ")]
    assert line, r.stderr
    code, heavy = json.loads(line[-1][len("MODULES "):])
    assert code in (0, None), (args, r.stdout, r.stderr)
    return heavy


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    e = dict(os.environ)
    e["ZEROG_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    e["PYTHONPATH"] = os.pathsep.join([str(SRC.parent)] + [p for p in e.get("PYTHONPATH", "").split(os.pathsep) if p])
    return e


@pytest.mark.parametrize("args", [["--help"], ["scenarios"], ["studies"], ["arms"]])
def test_listing_and_help_load_no_engine(args, env):
    assert _modules_after(args, env) == []


def test_check_loads_no_engine_once_its_checks_passed(env):
    """The first `zerog check paper-rig` loads numba (the mass matrix along the motion) and MuJoCo (does it
    accept the rig); both verdicts are marked in the cache folder, and the second check loads neither."""
    _modules_after(["check", "paper-rig"], env)
    assert _modules_after(["check", "paper-rig"], env) == []
    assert any(p.name.startswith("mass-") for p in Path(env["ZEROG_CACHE_DIR"], "checks").iterdir())


def test_the_listings_count_is_the_plans_rows():
    """`zerog studies` counts a plan without sampling it (zerog.study.sampling.plan_size): the same number of
    scenarios as the plan's sampled rows, for every shipped study."""
    from zerog.study.sampling import plan_size, sample_values
    from zerog.study.spec import builtin_studies, load_study

    for name in builtin_studies():
        st = load_study(name, check_base=False)
        assert plan_size(st) == len(sample_values(st)), name
