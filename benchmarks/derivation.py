"""Derivation + compile time and speed of the compiled Lagrange dynamics, beside their targets.

Run:  .venv/bin/python benchmarks/derivation.py

For each arm it runs, each in a fresh process (as a user would):

1. *first*: an empty cache folder (a new temporary ZEROG_CACHE_DIR, so no
   generated module and no numba cache): time of ``compile_dynamics`` (code
   generation + write) plus the first ``inverse`` call
   (numba's JIT compile of the kernel);
2. *cached*: the same in a new process on the now filled folder: the generated
   module is imported (no sympy) and numba loads its cached machine code;
3. *speed*: ns/sample of ``inverse`` on 10^6 random samples (best of 5, one
   core, parameters of the arm itself) in that warm process.

Targets (one core): paper arm ≤ 50 ns/sample, 6 joints ≤ 500 ns/sample;
first derivation + compile < 60 s, cached < 1 s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap

N_SAMPLES = 1_000_000

CASES = {
    # name: (arm expression, field expression, ns/sample target)
    "paper arm, compound field": ("zerog.paper_arm(d3=0.0)", "Offload.paper(arm, unloading_error=-0.005)", 50.0),
    "PUMA 560, compound field": (
        "zerog.puma560()",
        "Offload(added_mass=tuple(arm.masses), unloading_error=-0.005)",  # every link suspended, M = m
        500.0,
    ),
    "PUMA 560, 1 g": ("zerog.puma560()", "Ground()", 500.0),
}

CHILD = textwrap.dedent(
    """
    import json, os, sys, time
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    t_start = time.perf_counter()
    import numpy as np
    import zerog
    from zerog.fields import Ground, Offload, Orbit
    from zerog.dynamics.lagrange import compile_dynamics
    t_import = time.perf_counter() - t_start
    arm = {arm}
    field = {field}
    t0 = time.perf_counter()
    dyn = compile_dynamics(arm, field)
    t_build = time.perf_counter() - t0
    z = np.zeros(arm.n)
    t1 = time.perf_counter()
    dyn.inverse(z, z, z)
    t_jit = time.perf_counter() - t1
    out = dict(import_s=t_import, build_s=t_build, first_call_s=t_jit, sympy="sympy" in sys.modules)
    if {speed}:
        rng = np.random.default_rng(0)
        q, qd, qdd = (rng.uniform(-np.pi, np.pi, size=({n}, arm.n)) for _ in range(3))
        best = float("inf")
        for _ in range(5):
            t = time.perf_counter()
            dyn.inverse(q, qd, qdd)
            best = min(best, time.perf_counter() - t)
        out["ns_per_sample"] = best / {n} * 1e9
    out["stats"] = dyn._mod.STATS
    print(json.dumps(out))
    """
)


def child(arm: str, field: str, cache: str, speed: bool) -> dict:
    code = CHILD.format(arm=arm, field=field, speed=speed, n=N_SAMPLES)
    env = dict(os.environ, ZEROG_CACHE_DIR=cache, NUMBA_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    rows = []
    for name, (arm, field, target_ns) in CASES.items():
        with tempfile.TemporaryDirectory(prefix="zerog-bench-") as cache:
            first = child(arm, field, cache, speed=False)
            cached = child(arm, field, cache, speed=True)
        rows.append((name, first, cached, target_ns))

    print("Compiled Lagrange dynamics: derivation + compile, and inverse-dynamics speed (one core)")
    print("  first  = compile_dynamics() with an empty cache (codegen) + first inverse() call (numba JIT)")
    print("  cached = the same in a fresh process on the filled cache (import of the generated module, numba cache)")
    hdr = f"{'case':<28s}{'first s':>9s}{'target':>8s}{'cached s':>10s}{'target':>8s}{'ns/sample':>11s}{'target':>8s}  ops τ/M"
    print(hdr)
    ok = True
    for name, first, cached, target_ns in rows:
        t_first = first["build_s"] + first["first_call_s"]
        t_cached = cached["build_s"] + cached["first_call_s"]
        ns = cached["ns_per_sample"]
        st = cached["stats"]
        ok &= t_first < 60.0 and t_cached < 1.0 and ns <= target_ns and not cached["sympy"]
        print(f"{name:<28s}{t_first:>9.2f}{'< 60':>8s}{t_cached:>10.3f}{'< 1':>8s}{ns:>11.1f}{'≤ ' + format(target_ns, 'g'):>8s}"
              f"  {st['ops_inverse']}/{st['ops_mass']}")
        print(f"{'':<28s}  (first: derivation+codegen {first['build_s']:.2f} s, JIT {first['first_call_s']:.2f} s; "
              f"cached: load {cached['build_s']:.3f} s, first call {cached['first_call_s']:.3f} s, "
              f"`import zerog` {cached['import_s']:.2f} s, sympy imported: {cached['sympy']})")
    print("all within target" if ok else "TARGET MISSED")


if __name__ == "__main__":
    main()
