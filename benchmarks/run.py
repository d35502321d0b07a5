"""`zerog run paper` and `zerog run paper-rig`: wall and CPU time, each stage beside the bare engine's cost for
its work, beside issue 22's targets (and issue 4's < 30 s for a first run).

Run:  .venv/bin/python benchmarks/run.py [--quick]

Part 1: each run is a fresh process, as a user starts it, writing into a temporary folder: wall time and the
child's CPU time (getrusage). The first runs go on empty caches (a fresh ZEROG_CACHE_DIR and NUMBA_CACHE_DIR:
every kernel derived, generated and compiled), the next ones on the caches they filled.

Part 2 (issue 22), in this process, caches warm: ``zerog.job.compute`` (no files) on ``paper`` (target ≤ 2 s
CPU) and ``paper-rig`` (≤ 5 s CPU), and every stage within 10× of the bare engine's cost for its work, measured
here: the compiled kernels on the same samples; MuJoCo's mj_inverse / mj_step in a plain loop on the same model
and the same number of steps with no callback; the compiled rig integrator's one run at the step the run
reports. Stages: zerog.job's own timings, wall and CPU (JobResult.cpu_timings); ratios from CPU.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

TARGET_FIRST_S = 30.0
TARGET_CPU_S = {"paper": 2.0, "paper-rig": 5.0}
TARGET_RATIO = 10.0


def one_run(folder: str, scenario: str, env: dict) -> tuple[float, float]:
    """(wall s, CPU s of the child) of one `zerog run SCENARIO` in a fresh process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "zerog.cli", "run", scenario, "--out", f"{folder}/out-{scenario}"],
                   cwd=folder, check=False, capture_output=True, env=env)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def _cpu(fn, repeat: int = 3) -> float:
    """The least CPU time of ``repeat`` calls of fn(), s."""
    best = np.inf
    for _ in range(repeat):
        c = time.process_time()
        fn()
        best = min(best, time.process_time() - c)
    return best


def processes(quick: bool) -> None:
    print("zerog run SCENARIO (MuJoCo cross-check, orbit and 1 g, figures, files), one process per run")
    print(f"{'scenario':<11s}{'run':<26s}{'wall s':>9s}{'CPU s':>9s}{'target CPU':>12s}")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, ZEROG_CACHE_DIR=f"{d}/zc", NUMBA_CACHE_DIR=f"{d}/nc")
        for scenario in ("paper", "paper-rig"):
            for i in range(1 if quick else 2):
                wall, cpu = one_run(d, scenario, env)
                label = "first, empty caches" if i == 0 else "again, caches filled"
                tgt = f"< {TARGET_FIRST_S:g} s wall" if i == 0 else f"≤ {TARGET_CPU_S[scenario]:g}"
                print(f"{scenario:<11s}{label:<26s}{wall:>9.2f}{cpu:>9.2f}{tgt:>12s}")
    with tempfile.TemporaryDirectory() as d:  # the user's own (warm) caches
        for scenario in ("paper", "paper-rig"):
            for i in range(1 if quick else 2):
                wall, cpu = one_run(d, scenario, dict(os.environ))
                ok = "" if cpu <= TARGET_CPU_S[scenario] else "  MISSED"
                print(f"{scenario:<11s}{'warm caches':<26s}{wall:>9.2f}{cpu:>9.2f}{'≤ %g' % TARGET_CPU_S[scenario]:>12s}{ok}")


def _bare_paper(sc, jr):
    import mujoco

    from zerog.crosscheck import mujoco as zm
    from zerog.dynamics import compile_dynamics
    from zerog.simulate import _rk4_nodes

    K, n = sc.t.size, sc.arm.n
    q, qd, qdd = sc.trajectory(sc.t)
    from zerog.errors import FieldError

    try:
        dyn = compile_dynamics(sc.arm, sc.field)
        out = {"model": (_cpu(lambda: dyn.inverse(q, qd, qdd)), f"compiled inverse, {K} samples")}
    except FieldError:  # a rig's field (reflected masses): the batched Newton–Euler kernel is the bare engine
        from zerog.dynamics import inverse_dynamics

        out = {"model": (_cpu(lambda: inverse_dynamics(sc.arm, sc.field, q, qd, qdd, method="rnea")),
                         f"batched Newton–Euler, {K} samples")}
    if jr.mujoco_tau is not None:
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

        out["mujoco_inverse"] = (_cpu(bare_mj_inverse), f"mj_inverse loop, {K} samples")
        out["mujoco_forward"] = (_cpu(bare_mj_step), f"mj_step loop, {steps} steps, no callback")
    fm = jr.forward_model
    if fm is not None and fm.step is not None and np.isfinite(fm.step) and fm.integrator == "rk4":
        C = _rk4_nodes(float(sc.t[0]), float(sc.t[-1]), 2.0 * fm.step, sc.t)
        evals = 4 * 3 * (C.size - 1)  # the final level: the fine run's 2(C − 1) steps and the coarse run's C − 1
        fd = compile_dynamics(sc.arm, sc.field)
        qe = np.ascontiguousarray(np.resize(q, (evals, n)))
        qde = np.ascontiguousarray(np.resize(qd, (evals, n)))
        te = np.ascontiguousarray(np.resize(jr.test.tau, (evals, n)))
        out["model_forward"] = (_cpu(lambda: fd.forward(qe, qde, te)), f"compiled forward dynamics, {evals} evaluations")
    return out


def _bare_rig(sc, jr):
    import mujoco

    from zerog.crosscheck import mujoco_rig as zmr
    from zerog.study import batched

    out = {}
    eng = jr.rig_engine or {}
    if eng.get("type") == "batched":
        h = eng["dt_s"]
        out["rig"] = (_cpu(lambda: batched.run_batch([sc], dt=h), 2),
                      f"compiled rig RK4, one run at {h * 1e3:g} ms (the run: step doubling, two or more)")
    if jr.rig_mujoco is not None:
        q0 = sc.trajectory(sc.t[0])[0]
        mj = zmr.build_rig(sc.arm, sc.rig, g=sc.field.g, q0=q0)
        d = mujoco.MjData(mj.model)
        steps = int(np.ceil((sc.t[-1] - sc.t[0]) / mj.model.opt.timestep))

        def bare():
            mujoco.mj_resetData(mj.model, d)
            d.qpos[mj.arm_qpos] = q0
            for _ in range(steps):
                mujoco.mj_step(mj.model, d)

        out["mujoco_rig"] = (_cpu(bare, 2), f"mj_step loop of the rig model, {steps} steps, no callback")
    return out


def stages(scenario: str) -> None:
    from zerog import job
    from zerog.scenario import load

    sc = load(scenario)
    c0 = time.process_time()
    job.compute(sc)  # loads every cache (numba machine code, kernels) into this process
    first = time.process_time() - c0
    res = {}

    def run():
        res["jr"] = job.compute(sc)

    w0 = time.perf_counter()
    cpu = _cpu(run, 1)
    wall = time.perf_counter() - w0
    jr = res["jr"]
    bare = _bare_paper(sc, jr)
    if jr.rig is not None:
        bare.update(_bare_rig(sc, jr))
    print()
    print(f"zerog.job.compute({scenario!r}): {wall:.2f} s wall, {cpu:.2f} s CPU (target ≤ {TARGET_CPU_S[scenario]:g}); "
          f"the first call in this process {first:.2f} s CPU")
    if jr.rig_engine:
        print(f"rig engine: {jr.rig_engine}")
    print(f"{'stage':<16s}{'wall s':>9s}{'CPU s':>9s}{'share':>8s}{'bare s':>9s}{'ratio':>8s}{'target':>8s}  "
          "bare engine's work (CPU s); ratio = stage CPU / bare CPU")
    ok = cpu <= TARGET_CPU_S[scenario]
    total = jr.cpu_timings.get("total", float("nan"))
    for name, s in jr.cpu_timings.items():
        if name == "total":
            continue
        b, what = bare.get(name, (float("nan"), "(none measured)"))
        ratio = s / b if b > 0 else float("inf")
        if np.isfinite(b):
            ok &= ratio <= TARGET_RATIO
        print(f"{name:<16s}{jr.timings[name]:>9.3f}{s:>9.3f}{s / total:>8.1%}{b:>9.4f}{ratio:>8.1f}{'≤ 10':>8s}  {what}")
    print(f"{'total':<16s}{jr.timings['total']:>9.3f}{total:>9.3f}")
    print("within target" if ok else "TARGET MISSED")


def main() -> None:
    quick = "--quick" in sys.argv
    processes(quick)
    for scenario in ("paper", "paper-rig"):
        stages(scenario)


if __name__ == "__main__":
    main()
