"""Share of the test suite's test functions by the kind of evidence they give (issue #14's count).

    python benchmarks/evidence_share.py [--ref GIT_REF] [--list]

Each ``def test_*`` in tests/*.py (one count per function, however it is parametrised) falls in the
first class whose markers its source (docstring included) holds:

1. independent reference — MuJoCo, scipy (solve_ivp, CubicSpline, BPoly, brentq), sympy, mpmath, the
   shared references of tests/helpers.py (the printed Eq. 7-8 Euler-Lagrange, the numeric Lagrangian,
   the potential energy, the holding torque), the paper's equations retyped (eq1( ... eq8_),
   finite differences, energy conservation, numpy's polynomial roots, yourdfpy, published tables,
   a derivation written out in the docstring ("by hand", "hand derivation", "closed form", "Taylor");
2. hand-written error message — ``match=``, ``str(err) ==``, ``stderr ==``, a message table;
3. the code compared with itself — another path through the package and nothing else
   (``array_equal`` of two runs, RNEA against Lagrange, standard against modified D-H, a round trip);
4. other — file layout, exit codes, shapes, process and signal behaviour, determinism.

The markers are a heuristic, not a reading of every test: the point is the same rule on two commits
(--ref b73899d is main before issue #14). It prints the counts and shares; --list prints each test's class.
"""

from __future__ import annotations

import argparse
import ast
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CLASSES = {
    "independent reference": re.compile(
        r"\bzm\.|\bzmr\.|\bmujoco\b|_mj_inverse|mj_inverse|solve_ivp|CubicSpline|BPoly|brentq|mpmath|\bsp\.|sympy|"
        r"paper_printed_torques|_paper_reference|numeric_lagrangian_tau|_numeric_tau|numeric_lagrange|potential_energy|"
        r"\bpotential\(|_potential\(|holding_torque|\beq[1-8]\w*\(|_fd_|finite difference|central difference|"
        r"\benergy\b|np\.roots|yourdfpy|PUBLISHED|by hand|hand derivation|worked out by hand|closed form|Taylor|"
        r"_quadratic_form_matrix|zerog_kinetic|zerog_mass_matrix|dh_fk|_rot\(|\bprinted\(|by.hand|\bhand\b|"
        r"written independently|the closed forms?|np\.exp\(|math\.sqrt\(|pytest\.approx\(\s*[0-9.]+\s*[*/+-]", re.I),
    "hand-written error message": re.compile(
        r"match=|str\(err\) ==|str\(info\.value\) ==|stderr ==|stderr\.startswith|== message|CORPUS\[|\bBAD\b|"
        r"err\.key|\.message\b"),
    "code compared with itself": re.compile(
        r"array_equal|method=\"lagrange\"|compile_dynamics|puma560\(\"modified\"\)|to_modified|round_trip|round trip|"
        r"parts\.total"),
}


def classify(source: str) -> str:
    for name, rx in CLASSES.items():
        if rx.search(source):
            return name
    return "other"


def tests_in(files: dict[str, str]):
    """(file, test name, source): the test's source with that of the module-level helpers and fixtures of its
    file that it names (one level), so that a reference built in a helper counts for the test using it."""
    for fname, text in sorted(files.items()):
        tree = ast.parse(text)
        helpers = {node.name: ast.get_source_segment(text, node) or "" for node in tree.body
                   if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("test_")}
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test_"):
                src = ast.get_source_segment(text, node) or ""
                used = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | {a.arg for a in node.args.args}
                yield fname, node.name, "\n".join([src] + [helpers[h] for h in sorted(used & set(helpers))])


def files_at(ref: str | None) -> dict[str, str]:
    if ref is None:
        return {p.name: p.read_text(encoding="utf-8") for p in (ROOT / "tests").glob("test_*.py")}
    names = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", f"{ref}:tests"], check=True,
                           capture_output=True, text=True).stdout.split()
    return {n: subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:tests/{n}"], check=True, capture_output=True,
                              text=True).stdout for n in names if n.startswith("test_") and n.endswith(".py")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", help="a git commit to count instead of the working tree")
    ap.add_argument("--list", action="store_true", help="print each test function's class")
    args = ap.parse_args()
    rows = [(f, n, classify(src)) for f, n, src in tests_in(files_at(args.ref))]
    if args.list:
        for f, n, c in rows:
            print(f"{c:28s} {f}::{n}")
    total = len(rows)
    print(f"{total} test functions ({args.ref or 'working tree'})")
    for c in list(CLASSES) + ["other"]:
        k = sum(1 for *_, cc in rows if cc == c)
        print(f"  {c:28s} {k:4d}  {100 * k / total:5.1f} %")


if __name__ == "__main__":
    main()
