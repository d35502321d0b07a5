"""Compiled dynamics of any arm (issue 11): build time, cached time, source size and speed, beside targets.

Run:  .venv/bin/python benchmarks/codegen.py [--quick]

For each arm — random general-twist arms (α drawn in (−3, 3) rad, θ offsets,
dense centres of mass and inertias, under the paper's kind of offload field)
of 3, 4, 5, 6, 7 and 12 joints, the paper arm and the PUMA 560 — in fresh
processes, as a user would meet them:

1. *first*: an empty cache folder: ``compile_dynamics`` (generate + write)
   plus the first ``inverse`` call (numba's JIT);
2. *cached*: a new process on that folder: the same two steps (import of
   the module, numba's cached machine code);
3. *speed*: ns/sample of ``inverse`` over 10⁶ random states (best of 7, one
   core) in that process, beside zerog's RNEA on the same states (the two
   interleaved);

and, where benchmarks/dynamics.py already compares engines (paper arm,
PUMA 560, Ground field), ``pin.rnea`` and ``mj_inverse`` called per sample
from Python (reusing its functions; skipped if Pinocchio is not installed).
``--quick`` runs 10⁴ samples and only the small arms: a check that it works,
not figures.

Targets (issue 11): 6 joints < 20 s first and < 1 s cached; 12 joints < 60 s
first; source size at most linear in n; inverse dynamics ≤ 150 ns/sample for
a general 6-joint arm, ≤ 20 ns for the paper arm, ≤ 300 ns for 12 joints;
the numeric RNEA within 2× of the generated kernel on every arm, both through the same public call
(``inverse_dynamics`` with ``method="rnea"`` and ``method="lagrange"``; the ratio to the bare kernel
``CompiledDynamics.inverse``, which skips the call's checks, is printed too).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

ARM_CODE = textwrap.dedent(
    """
    import math
    import numpy as np
    import zerog

    def general_arm(seed, n):
        rng = np.random.default_rng(seed)
        links = []
        for i in range(n):
            Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
            I = Q @ np.diag(rng.uniform(1, 2, 3) * rng.uniform(0.01, 0.1)) @ Q.T
            links.append(zerog.Link(a=float(rng.uniform(0.1, 0.5)), alpha=float(rng.uniform(-3, 3)),
                                    d=float(rng.uniform(-0.3, 0.3)), theta=float(rng.uniform(-1, 1)),
                                    mass=float(rng.uniform(0.5, 4)), com=tuple(rng.uniform(-0.2, 0.2, 3)), inertia=I))
        return zerog.Arm(links)

    def case(name):
        if name == "paper":
            arm = zerog.paper_arm(d3=0.0)
            return arm, zerog.Offload.paper(arm, unloading_error=-0.005)
        if name == "puma560":
            arm = zerog.puma560()
            return arm, zerog.Offload(added_mass=tuple(arm.masses), unloading_error=-0.005)
        n = int(name.split("-")[1])
        arm = general_arm(1000 + n, n)
        return arm, zerog.Offload(added_mass=tuple(0.5 * arm.masses), unloading_error=-0.005)
    """
)

CHILD = ARM_CODE + textwrap.dedent(
    """
    import json, sys, time
    from zerog.dynamics.lagrange import compile_dynamics
    name, speed, N = sys.argv[1], sys.argv[2] == "1", int(sys.argv[3])
    arm, field = case(name)
    t0 = time.perf_counter()
    dyn = compile_dynamics(arm, field)
    t_build = time.perf_counter() - t0
    z = np.zeros(arm.n)
    t1 = time.perf_counter()
    dyn.inverse(z, z, z)
    t_jit = time.perf_counter() - t1
    out = dict(build_s=t_build, jit_s=t_jit, source_bytes=dyn.source.stat().st_size, n=arm.n,
               stats=dyn._mod.STATS, sympy="sympy" in sys.modules)
    if speed:
        rng = np.random.default_rng(0)
        q, qd, qdd = (rng.uniform(-np.pi, np.pi, size=(N, arm.n)) for _ in range(3))
        ref = zerog.inverse_dynamics(arm, field, q[:2000], qd[:2000], qdd[:2000], method="rnea")
        err = float(np.max(np.abs(dyn.inverse(q[:2000], qd[:2000], qdd[:2000]) - ref)) / np.max(np.abs(ref)))
        fns = {"ns": lambda: dyn.inverse(q, qd, qdd),
               "lagrange_call_ns": lambda: zerog.inverse_dynamics(arm, field, q, qd, qdd, method="lagrange"),
               "rnea_ns": lambda: zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")}
        b = dict.fromkeys(fns, float("inf"))
        for _ in range(7):  # the two interleaved, best of 7 each: the machine's speed drifts between runs
            for k, f in fns.items():
                t = time.perf_counter()
                f()
                b[k] = min(b[k], time.perf_counter() - t)
        out.update({k: v / N * 1e9 for k, v in b.items()})
        out["rel_err_vs_rnea"] = err
    print(json.dumps(out))
    """
)

TARGET_NS = {"paper": 20.0, "general-6": 150.0, "general-12": 300.0}
TARGET_FIRST = {"general-6": 20.0, "general-12": 60.0}
TARGET_CACHED = {"general-6": 1.0}
RNEA_RATIO = 2.0  # item 4: inverse_dynamics(method="rnea") within 2× of the same call with method="lagrange"


def child(name: str, cache: str, speed: bool, n: int) -> dict:
    env = dict(os.environ, ZEROG_CACHE_DIR=cache, NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", CHILD, name, "1" if speed else "0", str(n)], env=env,
                         capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"{name}: child failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def per_call_engines(n_loop: int) -> list[str]:
    """pin.rnea and mj_inverse per sample from Python on the arms benchmarks/dynamics.py compares."""
    try:
        import pinocchio  # noqa: F401
    except ImportError:
        return ["(pinocchio not installed: pip install -e '.[bench]' for pin.rnea and mj_inverse per call)"]
    import numpy as np

    import zerog
    from zerog.crosscheck import mujoco as zm

    sys.path.insert(0, str(HERE))
    from _pinocchio import build as build_pin
    from dynamics import best_of, pin_loop

    lines = []
    for label, arm in (("paper arm", zerog.paper_arm()), ("PUMA 560 (consistent)", zerog.puma560(as_published=False))):
        rng = np.random.default_rng(0)
        q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, n_loop, arm.n))
        pm = build_pin(arm, 9.81)
        mj = zm.build(arm, zerog.Ground())
        t_pin = best_of(lambda: pin_loop(pm, q, qd, qdd), repeat=2) / n_loop * 1e9
        t_mj = best_of(lambda: zm.inverse(mj, q, qd, qdd), repeat=2) / n_loop * 1e9
        lines.append(f"  {label:<24s} pin.rnea per call {t_pin:8.0f} ns   mj_inverse per call {t_mj:8.0f} ns")
    try:
        import roboticstoolbox  # noqa: F401

        lines.append("  (roboticstoolbox installed but not compared here)")
    except ImportError:
        lines.append("  (roboticstoolbox not installed: no RTB rne figure)")
    return lines


def main() -> int:
    quick = "--quick" in sys.argv
    names = ["general-3", "general-4", "paper"] if quick else \
        ["general-3", "general-4", "general-5", "general-6", "general-7", "general-12", "paper", "puma560"]
    N = 10_000 if quick else 1_000_000
    print("Compiled dynamics (issue 11), one core; first = empty cache (generate + JIT), cached = new process")
    hdr = (f"{'arm':<12s}{'n':>3s}{'first s':>9s}{'target':>8s}{'cached s':>10s}{'target':>8s}{'source kB':>11s}"
           f"{'kB/joint':>9s}{'ns/sample':>11s}{'target':>8s}{'RNEA ns':>9s}{'RNEA/lagrange':>15s}")
    print(hdr)
    ok = True
    for name in names:
        with tempfile.TemporaryDirectory(prefix="zerog-bench-") as cache:
            t0 = time.perf_counter()
            first = child(name, cache, False, N)
            wall = time.perf_counter() - t0
            cached = child(name, cache, True, N)
        t_first = first["build_s"] + first["jit_s"]
        t_cached = cached["build_s"] + cached["jit_s"]
        kb = first["source_bytes"] / 1e3
        tf, tc, tn = TARGET_FIRST.get(name), TARGET_CACHED.get(name), TARGET_NS.get(name)
        ok &= (tf is None or t_first < tf) and (tc is None or t_cached < tc) and (tn is None or cached["ns"] <= tn)
        ok &= cached["rel_err_vs_rnea"] < 1e-12 and not cached["sympy"]
        ratio = cached["rnea_ns"] / cached["lagrange_call_ns"]  # the same public call, two methods
        ok &= ratio <= RNEA_RATIO
        fmt = lambda t, pre: f"{pre} {t:g}" if t is not None else "—"  # noqa: E731
        print(f"{name:<12s}{first['n']:>3d}{t_first:>9.2f}{fmt(tf, '<'):>8s}{t_cached:>10.3f}{fmt(tc, '<'):>8s}"
              f"{kb:>11.0f}{kb / first['n']:>9.0f}{cached['ns']:>11.1f}{fmt(tn, '≤'):>8s}{cached['rnea_ns']:>9.1f}"
              f"{ratio:>6.2f}× (≤ {RNEA_RATIO:g}×){'' if ratio <= RNEA_RATIO else '  MISSED'}")
        print(f"{'':<15s}(first: generate {first['build_s']:.2f} s + JIT {first['jit_s']:.2f} s, process {wall:.1f} s; "
              f"per-sample ops of τ {first['stats']['ops_inverse']}, of M {first['stats']['ops_mass']}; "
              f"|Δτ|/|τ| vs RNEA {cached['rel_err_vs_rnea']:.1e}; sympy imported on a cache hit: {cached['sympy']}; "
              f"inverse_dynamics(method='lagrange') {cached['lagrange_call_ns']:.1f} ns, RNEA "
              f"{cached['rnea_ns'] / cached['ns']:.2f}× the bare kernel)")
    print("engines per call from Python (same states, Ground field):")
    for line in per_call_engines(2_000 if quick else 20_000):
        print(line)
    print("all within target" if ok else "TARGET MISSED (see the rows above)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
