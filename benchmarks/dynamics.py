"""Speed of zerog's inverse dynamics beside Pinocchio and MuJoCo, on the same arms and numbers.

Run:  .venv/bin/python benchmarks/dynamics.py      (needs the `bench` extra)

It first checks that every engine gives the same torques, then prints
ns/sample, the ratio to `pin.rnea` called per sample from Python, and the
target of issue 3 beside each figure (for zerog's RNEA the target of issue 11
item 4: within 2× of the generated kernels, through the same public call
`inverse_dynamics` with method="lagrange"; its ratio to the bare kernel
`CompiledDynamics.inverse`, which skips the call's checks, is printed too). One core: numba runs single-threaded
here (NUMBA_NUM_THREADS=1) and the Python loops are serial anyway.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # (the input checks call BLAS: one core throughout)

import time  # noqa: E402

import numpy as np  # noqa: E402

import zerog  # noqa: E402
from zerog.crosscheck import mujoco as zm  # noqa: E402

N_BATCH = 1_000_000
N_LOOP = 20_000  # per-sample Python loops: extrapolated from this many samples


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def pin_loop(model, q, qd, qdd):
    import pinocchio as pin

    data = model.createData()
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        out[i] = pin.rnea(model, data, q[i], qd[i], qdd[i])
    return out


def bench_arm(label, arm, target_ns):
    import pinocchio  # noqa: F401  (fail early if the bench extra is missing)

    from _pinocchio import build as build_pin

    rng = np.random.default_rng(0)
    field = zerog.Ground()
    q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, N_BATCH, arm.n))
    pin_model = build_pin(arm, 9.81)
    mj = zm.build(arm, field)
    from zerog.dynamics.lagrange import compile_dynamics

    t0 = time.perf_counter()
    lag = compile_dynamics(arm, field)
    t_lag_setup = time.perf_counter() - t0

    # 1. same torques
    k = 2000
    ref = zerog.inverse_dynamics(arm, field, q[:k], qd[:k], qdd[:k], method="rnea")
    scale = np.max(np.abs(ref))
    checks = {
        "zerog lagrange": lag.inverse(q[:k], qd[:k], qdd[:k]),
        "pinocchio rnea": pin_loop(pin_model, q[:k], qd[:k], qdd[:k]),
        "mujoco mj_inverse": zm.inverse(mj, q[:k], qd[:k], qdd[:k]),
    }
    print(f"\n== {label} ({arm.n} joints), Ground field, {N_BATCH:,} random states ==")
    print(f"agreement with zerog rnea over {k} states (max |Δτ| / max |τ|):")
    for name, tau in checks.items():
        err = np.max(np.abs(tau - ref)) / scale
        print(f"  {name:<20s} {err:.2e}  {'ok' if err < 1e-9 else 'MISMATCH'}")
        assert err < 1e-9, name
    # MuJoCo also under the paper's offload field (Pinocchio has no unloading forces here)
    off = zerog.Offload.paper(arm)
    r2 = zerog.inverse_dynamics(arm, off, q[:k], qd[:k], qdd[:k], method="rnea")
    e2 = np.max(np.abs(zm.inverse(zm.build(arm, off), q[:k], qd[:k], qdd[:k]) - r2)) / np.max(np.abs(r2))
    l2 = np.max(np.abs(compile_dynamics(arm, off).inverse(q[:k], qd[:k], qdd[:k]) - r2)) / np.max(np.abs(r2))
    print(f"  offload field: mujoco {e2:.2e}, lagrange {l2:.2e}")

    # 2. speed
    zerog.inverse_dynamics(arm, field, q[:10], qd[:10], qdd[:10])  # compiled already; warm
    lag.inverse(q[:10], qd[:10], qdd[:10])
    # zerog's three rows interleaved, best of 5 each: this machine's speed drifts between runs, and the
    # RNEA row's target is a ratio to the lagrange row
    zfns = {"zerog rnea (numba, batched)": lambda: zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea"),
            "zerog method='auto' (compiled ready)": lambda: zerog.inverse_dynamics(arm, field, q, qd, qdd),
            "zerog method='lagrange'": lambda: zerog.inverse_dynamics(arm, field, q, qd, qdd, method="lagrange"),
            "zerog lagrange kernel (numba, batched)": lambda: lag.inverse(q, qd, qdd)}
    zbest = dict.fromkeys(zfns, float("inf"))
    for _ in range(5):
        for name, fn in zfns.items():
            zbest[name] = min(zbest[name], best_of(fn, repeat=1))
    rows = [(name, t / N_BATCH) for name, t in zbest.items()]
    t = best_of(lambda: pin_loop(pin_model, q[:N_LOOP], qd[:N_LOOP], qdd[:N_LOOP]), repeat=2)
    rows.append(("pinocchio pin.rnea, Python loop", t / N_LOOP))
    t = best_of(lambda: zm.inverse(mj, q[:N_LOOP], qd[:N_LOOP], qdd[:N_LOOP]), repeat=2)
    rows.append(("mujoco mj_inverse, Python loop", t / N_LOOP))
    pin_t = rows[4][1]
    lag_ns = rows[2][1] * 1e9  # the same public call with method="lagrange"
    print(f"{'engine':<38s}{'ns/sample':>12s}{'vs pin.rnea':>14s}{'target':>14s}")
    for name, per in rows:
        ns = per * 1e9
        extra = ""
        if name.startswith("zerog rnea"):  # issue 11 item 4: the numeric RNEA within 2x of the generated kernels
            lim, tgt = 2 * lag_ns, f"≤ {2 * lag_ns:.0f} (2×)"
            extra = f"  ({ns / lag_ns:.2f}× method='lagrange'; {ns / (rows[3][1] * 1e9):.2f}× its bare kernel)"
        elif name.startswith("zerog"):
            lim, tgt = target_ns, f"≤ {target_ns:g}"
        else:
            lim, tgt = None, ""
        miss = "  TARGET MISSED" if lim is not None and ns > lim else ""
        print(f"{name:<38s}{ns:>12.1f}{pin_t / per:>13.1f}×{tgt:>14s}{miss}{extra}")
    print(f"(lagrange set-up in this process: {t_lag_setup:.2f} s)")


def main():
    print("zerog dynamics benchmark (issue 3); one process, one core")
    bench_arm("paper arm", zerog.paper_arm(), 50)
    bench_arm("PUMA 560 (consistent variant: MuJoCo refuses the published link 1/3 inertias)",
              zerog.puma560(as_published=False), 500)


if __name__ == "__main__":
    main()
