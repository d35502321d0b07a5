"""How zerog's modules import each other, and what a command that computes nothing loads (issue #21 Deliver 8,
issue #22 item 4).

- No import cycle between zerog's modules, counting the imports inside functions too (they hid three:
  arm <-> validate, scenario.reader <-> schema, study.analysis <-> figures). Imports of a package's
  ``__init__`` (``from .. import __version__``) are left out: the package is set up before its modules.
- Imports go to the module's top (issue #21 Deliver 8): an import inside a function is either of a heavy
  third-party package (:data:`LAZY_PACKAGES`, loaded where it is used so that a command that does not need it
  does not pay for it) or carries a comment that says why it is lazy (on its line, or on the line just above a
  run of imports), e.g. ``# lazy: loads numba`` or ``# lazy: not loaded by zerog --help``.
- ``zerog --help``, ``zerog scenarios``, ``zerog studies`` and (once its checks have passed in an earlier
  process) ``zerog check SCENARIO`` import none of the heavy engines: no numba (its import alone takes longer
  than a listing may), no sympy, matplotlib, Dask, MuJoCo, SciPy, pyarrow, pandas... A deterministic check of
  sys.modules in a subprocess; the CPU times are in benchmarks/cli.py.
"""

from __future__ import annotations

import ast
import io
import json
import os
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

import zerog
from helpers import HANG_S

SRC = Path(zerog.__file__).parent
#: Third-party packages a module may import inside the function that uses them, without a comment: each takes
#: a noticeable time to import, and a command that does not need one must not load it (issue #22 item 4).
LAZY_PACKAGES = frozenset({"mujoco", "matplotlib", "scipy", "numba", "llvmlite", "sympy", "pandas", "xarray", "cvxpy",
                           "dask", "distributed", "pyarrow", "SALib", "nptdms", "rosbags", "plotly", "jinja2",
                           "pinocchio"})
#: What help, the listings and a checked scenario's check must not load.
HEAVY = tuple(sorted(LAZY_PACKAGES))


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


def _uncommented_local_imports(source: str) -> list[tuple[int, str]]:
    """(line, statement) of each import inside a function (TYPE_CHECKING blocks aside) that names a package
    outside :data:`LAZY_PACKAGES` and has no comment on its line, nor on the line above its run of imports."""
    tree = ast.parse(source)
    comments = {tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                if tok.type == tokenize.COMMENT}
    found: list[ast.stmt] = []

    def walk(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                continue
            if in_function and isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append(child)
            walk(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    walk(tree, False)
    starts = {n.lineno: n for n in found}
    bad = []
    for n in found:
        if isinstance(n, ast.Import):
            tops = {a.name.split(".")[0] for a in n.names}
        else:
            tops = {"." if n.level else (n.module or "").split(".")[0]}
        if tops <= LAZY_PACKAGES or any(ln in comments for ln in range(n.lineno, n.end_lineno + 1)):
            continue
        first = n  # the first import of the run of consecutive imports this one is in
        while first.lineno - 1 in {m.end_lineno for m in found} and any(
                m.end_lineno == first.lineno - 1 for m in found):
            first = next(m for m in found if m.end_lineno == first.lineno - 1)
        if first.lineno - 1 in comments and first.lineno - 1 not in starts:
            continue
        bad.append((n.lineno, ast.unparse(n)))
    return bad


def test_the_local_import_rule_sees_what_it_should():
    """The rule on a made-up module: a heavy package and commented imports pass, the others are reported."""
    src = ("import os\n"
           "def f():\n"
           "    import scipy.signal\n"
           "    from mujoco import MjSpec\n"
           "    import json\n"
           "    from .errors import X  # lazy: a reason\n"
           "    # lazy: a reason for the run below\n"
           "    from .a import b\n"
           "    from .c import d\n"
           "\n"
           "    from .e import f\n"
           "    s = '# not a comment'; from .g import h\n"
           "    if TYPE_CHECKING:\n"
           "        from .i import j\n")
    assert [ln for ln, _ in _uncommented_local_imports(src)] == [5, 11, 12]


def test_imports_are_at_module_top_or_say_why_not():
    bad = []
    for p in sorted(SRC.rglob("*.py")):
        bad += [f"{p.relative_to(SRC.parent)}:{ln}: {stmt}" for ln, stmt in
                _uncommented_local_imports(p.read_text(encoding="utf-8"))]
    assert bad == [], ("imports inside functions that neither import a package of LAZY_PACKAGES nor say why they "
                       "are lazy (move them to the module's top, or add a comment):\n" + "\n".join(bad))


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


@pytest.mark.parametrize("scenario", ["paper-rig", "paper"])
def test_check_loads_no_engine_once_its_checks_passed(env, scenario):
    """The first `zerog check paper-rig` loads numba (the mass matrix along the motion) and MuJoCo (does it
    accept the rig); both verdicts are marked in the cache folder, and the second check loads neither. The same
    for the paper's own scenario (no rig: MuJoCo checks the arm and field)."""
    _modules_after(["check", scenario], env)
    assert _modules_after(["check", scenario], env) == []
    assert any(p.name.startswith("mass-") for p in Path(env["ZEROG_CACHE_DIR"], "checks").iterdir())


def test_the_listings_count_is_the_plans_rows():
    """`zerog studies` counts a plan without sampling it (zerog.study.sampling.plan_size): the same number of
    scenarios as the plan's sampled rows, for every shipped study."""
    from zerog.study.sampling import plan_size, sample_values
    from zerog.study.spec import builtin_studies, load_study

    for name in builtin_studies():
        st = load_study(name, check_base=False)
        assert plan_size(st) == len(sample_values(st)), name
