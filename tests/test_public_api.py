"""The public API: what `import zerog` offers, and what it keeps out (test aids, internals, private arguments)."""

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import zerog
from helpers import HANG_S

SRC = Path(zerog.__file__).parent


def test_simulate_and_point_motion_come_with_import_zerog():
    """`import zerog` alone gives zerog.simulate.inverse/forward, zerog.Result and zerog.point_motion."""
    code = ("import zerog\n"
            "print(callable(zerog.simulate.inverse), callable(zerog.simulate.forward), callable(zerog.point_motion),\n"
            "      zerog.Result is zerog.simulate.Result)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True"] * 4
    for name in ("simulate", "Result", "point_motion"):
        assert name in zerog.__all__
    assert zerog.point_motion is zerog.kinematics.point_motion


def test_test_aids_and_internals_are_not_in_the_top_level_api():
    """The paper's printed equations and fields.loads stay importable from their modules, not from zerog."""
    for name in ("paper_eq1_3", "paper_eq5", "loads"):
        assert name not in zerog.__all__ and not hasattr(zerog, name), name
    from zerog.arms.paper import paper_eq1_3, paper_eq5, paper_torques  # noqa: F401
    from zerog.fields import loads  # noqa: F401


def test_every_name_in_all_exists():
    for name in zerog.__all__:
        assert hasattr(zerog, name), name


def test_public_functions_take_no_private_arguments():
    """No parameter of a function in zerog.__all__ starts with an underscore (joint_axes took `_frames`)."""
    found = []
    for name in zerog.__all__:
        obj = getattr(zerog, name)
        if inspect.isfunction(obj):
            found += [f"{name}({p})" for p in inspect.signature(obj).parameters if p.startswith("_")]
    assert not found, found


def test_no_package_function_is_named_like_a_test():
    """A function called test_* in the package reads as a test to every reader and tool."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test"):
                found.append(f"{path.relative_to(SRC)}:{node.lineno}: {node.name}")
    assert not found, found


def test_the_paper_module_has_no_unused_parameters():
    """Every parameter of every function in zerog/arms/paper.py is used in its body."""
    tree = ast.parse((SRC / "arms" / "paper.py").read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            used = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
            args = node.args.args + node.args.kwonlyargs + node.args.posonlyargs
            found += [f"{node.name}({a.arg})" for a in args if a.arg not in used and a.arg not in ("self", "cls")]
    assert not found, found
