"""Commands that compute nothing answer at once (issue #22 item 4): CPU time of each, beside its target.

Run:  .venv/bin/python benchmarks/cli.py [--repeat N]

Each command runs in a fresh process through the console script's entry point (``zerog_launch.main``, what
``zerog`` runs), ``--repeat`` times (default 5); the figure is the median CPU time (user + system) of the
process as the OS counts it (``resource.getrusage(RUSAGE_CHILDREN)``), so it does not depend on the machine's
load the way wall time does. ``zerog check paper-rig`` is run once beforehand so its checks' marks are in the
cache folder (a warm install, as the targets are stated); the first check's time is printed too. Beside each,
the heavy packages the process loaded (there should be none) and the time of a bare ``python -c pass`` and
of importing only typer, rich and pydantic (typer 0.2x builds its parameters with pydantic), the floor under
every command.

Targets: ≤ 0.5 s CPU for help and the listings, ≤ 1 s for ``zerog check``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
HEAVY = ("numba", "llvmlite", "sympy", "matplotlib", "dask", "distributed", "mujoco", "scipy", "pyarrow", "SALib")

COMMANDS = [(["--help"], 0.5), (["scenarios"], 0.5), (["studies"], 0.5), (["arms"], 0.5),
            (["check", "paper-rig"], 1.0), (["check", "paper"], 1.0)]


def _code(args: list[str]) -> str:
    return ("import sys, json\n"
            f"sys.argv = ['zerog'] + {args!r}\n"
            "from zerog_launch import main\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            f"sys.stderr.write('\\nMODULES ' + json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & "
            f"set({list(HEAVY)!r}))) + '\\n')\n")


def cpu_of(code: str, env: dict) -> tuple[float, list[str]]:
    """CPU seconds (user + system) of one ``python -c code`` process, and the heavy modules it reported."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    heavy = []
    for line in r.stderr.splitlines():
        if line.startswith("MODULES "):
            heavy = json.loads(line[len("MODULES "):])
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), heavy


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--src", default=str(SRC), help="the src folder of the zerog to measure (default: this one)")
    opt = ap.parse_args()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([opt.src] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env.setdefault("ZEROG_CACHE_DIR", tempfile.mkdtemp(prefix="zerog-bench-cli-"))
    floor = statistics.median(cpu_of("pass", env)[0] for _ in range(opt.repeat))
    libs = statistics.median(cpu_of("import typer, rich.console, rich.table, pydantic", env)[0]
                             for _ in range(opt.repeat))
    first, _ = cpu_of(_code(["check", "paper-rig"]), env)  # fills the marks if the cache folder was empty
    print(f"python -c pass: {floor:.2f} s CPU; typer + rich + pydantic: {libs:.2f} s CPU; "
          f"first `zerog check paper-rig` in this cache folder: {first:.2f} s CPU")
    print(f"{'command':<28}{'CPU s (median)':>16}{'target':>9}  heavy modules loaded")
    for args, target in COMMANDS:
        runs = [cpu_of(_code(args), env) for _ in range(opt.repeat)]
        t = statistics.median(r[0] for r in runs)
        heavy = sorted({m for r in runs for m in r[1]})
        mark = "ok" if t <= target else "OVER"
        print(f"{'zerog ' + ' '.join(args):<28}{t:>16.2f}{'≤ ' + format(target, 'g'):>9}  "
              f"{', '.join(heavy) or 'none'} ({mark})")


if __name__ == "__main__":
    main()
