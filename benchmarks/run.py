"""Wall time of `zerog run` (the default paper scenario) beside issue 4's target of < 30 s, and the CPU time of
each stage of ``zerog.job.compute`` on ``paper`` beside issue 22's targets.

Run:  .venv/bin/python benchmarks/run.py

Part 1: each run is a fresh process, as a user starts it, writing into a temporary folder. The first
run after installing also fills numba's on-disk cache; later runs reuse it. Both are printed.

Part 2 (issue 22): ``paper`` at most 2 s of CPU in all, and every stage within 10× of the bare
engine's cost for its work: beside each stage, the same work done by the bare engine (the compiled
kernels on the same samples; MuJoCo's mj_inverse / mj_step in a plain loop; the compiled forward
dynamics for as many evaluations as the forward check's RK4 runs made).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time

import numpy as np

TARGET_S = 30.0
TARGET_CPU_S = 2.0
TARGET_RATIO = 10.0


def one_run(folder: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "zerog.cli", "run", "--out", f"{folder}/out"], cwd=folder, check=True,
                   capture_output=True)
    return time.perf_counter() - t0


def _cpu(fn, repeat: int = 3) -> float:
    """The least CPU time of ``repeat`` calls of fn(), s."""
    best = np.inf
    for _ in range(repeat):
        c = time.process_time()
        fn()
        best = min(best, time.process_time() - c)
    return best


def stages() -> None:
    import mujoco

    from zerog import job
    from zerog.crosscheck import mujoco as zm
    from zerog.dynamics import compile_dynamics
    from zerog.scenario import load
    from zerog.simulate import _rk4_nodes

    sc = load("paper")
    c0 = time.process_time()
    job.compute(sc)  # loads every cache (numba machine code, kernels)
    first = time.process_time() - c0
    timings = {}

    def run():
        timings.update(job.compute(sc).timings)

    cpu = _cpu(run, 1)
    jr = job.compute(sc)
    K, n = sc.t.size, sc.arm.n
    q, qd, qdd = sc.trajectory(sc.t)
    dyn = compile_dynamics(sc.arm, sc.field)
    mj = zm.build(sc.arm, sc.field)
    d = mujoco.MjData(mj.model)

    def bare_mj_inverse():
        for k in range(K):
            d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
            mujoco.mj_inverse(mj.model, d)

    steps = int(round((sc.t[-1] - sc.t[0]) / mj.model.opt.timestep))

    def bare_mj_step():
        d.qpos[:], d.qvel[:] = q[0], qd[0]
        for _ in range(steps):
            mujoco.mj_step(mj.model, d)

    fm = jr.forward_model
    C = _rk4_nodes(float(sc.t[0]), float(sc.t[-1]), 2.0 * fm.step, sc.t)
    evals = 4 * 3 * (C.size - 1)  # the final level: the fine run's 2(C − 1) steps and the coarse run's C − 1
    qe = np.ascontiguousarray(np.resize(q, (evals, n)))
    qde = np.ascontiguousarray(np.resize(qd, (evals, n)))
    te = np.ascontiguousarray(np.resize(jr.test.tau, (evals, n)))
    bare = {
        "model": (_cpu(lambda: dyn.inverse(q, qd, qdd)), f"compiled inverse, {K} samples"),
        "mujoco_inverse": (_cpu(bare_mj_inverse), f"mj_inverse loop, {K} samples"),
        "mujoco_forward": (_cpu(bare_mj_step), f"mj_step loop, {steps} steps, no callback"),
        "model_forward": (_cpu(lambda: dyn.forward(qe, qde, te)), f"compiled forward dynamics, {evals} evaluations"),
    }
    print()
    print(f"zerog.job.compute('paper'), CPU seconds per stage (timings are wall; this process alone, warm caches; "
          f"the first call in the process took {first:.2f} s CPU)")
    print(f"{'stage':<18s}{'stage s':>10s}{'bare s':>10s}{'ratio':>8s}{'target':>8s}  bare engine's work")
    ok = cpu <= TARGET_CPU_S
    for name, (b, what) in bare.items():
        s = timings.get(name, float("nan"))
        ratio = s / b if b > 0 else float("inf")
        ok &= ratio <= TARGET_RATIO
        print(f"{name:<18s}{s:>10.4f}{b:>10.4f}{ratio:>8.1f}{'≤ 10':>8s}  {what}")
    print(f"{'total (CPU)':<18s}{cpu:>10.3f}{'':>10s}{'':>8s}{'≤ 2':>8s}")
    print("within target" if ok else "TARGET MISSED")


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        times = [one_run(d) for _ in range(3)]
    print("zerog run (paper scenario, MuJoCo cross-check, orbit and 1 g, figures), wall time per process")
    print(f"{'run':<28s}{'seconds':>10s}{'target':>10s}")
    for i, t in enumerate(times):
        label = "first (as the caches were)" if i == 0 else f"again ({i})"
        print(f"{label:<28s}{t:>10.2f}{'< 30':>10s}")
    print("within target" if max(times) < TARGET_S else "TARGET MISSED")
    stages()


if __name__ == "__main__":
    main()
