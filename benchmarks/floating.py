"""Speed of the free-floating spacecraft + arm (zerog.spacecraft) beside the fixed-base RNEA and Pinocchio.

Run:  .venv/bin/python benchmarks/floating.py      (Pinocchio: the `test` or `bench` extra)

Prints, for the paper arm and a 7-joint arm (an iiwa-like D-H table, masses of our choice) on a 100 kg
spacecraft:
- free-floating inverse dynamics (base wrench + joint torques) per sample, through the public call
  ``zerog.spacecraft.inverse_dynamics`` on a batch, beside the fixed-base RNEA through
  ``zerog.inverse_dynamics`` (orbit field, ``method="rnea"``: the default may pick a compiled kernel) on the same batch, and beside Pinocchio's free-flyer ``rnea`` per call
  from Python, and beside the fixed-base generated kernel (``method="lagrange"``, the structure's compiled
  module; why the free-floating path has none: zerog.dynamics._floating_kernels); target (issue 24):
  free-floating ≤ 2× fixed-base;
- a 20 s forward run at 1 ms steps (``forward_run``, RK4, torques held per step); target < 0.5 s.
It first checks that zerog and Pinocchio give the same generalized forces. One core (NUMBA_NUM_THREADS=1);
times are the process's CPU time (``time.process_time``, best of 3), which a shared machine's other load
inflates far less than wall time does.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import zerog  # noqa: E402
from zerog import spacecraft as S  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import floating_refs as FR  # noqa: E402

N_BATCH = 200_000
N_LOOP = 20_000


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return min(times)


def seven_joint_arm() -> zerog.Arm:
    """A 7-joint arm with the KUKA LBR iiwa's D-H layout (d = 0.34, 0.4, 0.4, 0.126 m; twists ±90°); masses,
    centres of mass and inertias are our round numbers (solid links of 1–4 kg)."""
    h = math.pi / 2
    rows = [(0.34, -h, 4.0), (0.0, h, 4.0), (0.4, h, 3.0), (0.0, -h, 2.7), (0.4, -h, 1.7), (0.0, h, 1.8),
            (0.126, 0.0, 0.3)]
    links = [zerog.Link(d=d, alpha=al, mass=m, com=(0.0, -0.03, 0.05), inertia=(0.02 * m, 0.02 * m, 0.01 * m))
             for d, al, m in rows]
    return zerog.Arm(links, name="iiwa-like")


def main() -> None:
    import pinocchio as pin

    rng = np.random.default_rng(0)
    mount = np.eye(4)
    mount[:3, 3] = (0.0, 0.0, 0.5)
    sc = S.Spacecraft(mass=100.0, inertia=(16.7, 16.7, 16.7), mount=mount)
    print(f"{'arm':<12}{'free-floating':>15}{'fixed-base':>12}{'ratio':>8}{'generated fb':>14}{'pin ff rnea':>13}"
          "   target")
    for arm in (zerog.paper_arm(), seven_joint_arm()):
        n = arm.n
        quat = rng.normal(size=(N_BATCH, 4))
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        pose = np.concatenate([rng.normal(size=(N_BATCH, 3)), quat], 1)
        tw, acc = rng.normal(size=(N_BATCH, 6)), rng.normal(size=(N_BATCH, 6))
        q, qd, qdd = (rng.uniform(-1, 1, (N_BATCH, n)) for _ in range(3))
        w, tau = S.inverse_dynamics(arm, sc, pose[:10], tw[:10], q[:10], qd[:10], acc[:10], qdd[:10])
        model, _ = FR.build(arm, sc)
        data = model.createData()
        for i in range(10):
            ref = FR.force_to_zerog(pose[i], pin.rnea(model, data, *FR.to_pin(pose[i], tw[i], q[i], qd[i], acc[i],
                                                                                qdd[i])))
            assert np.abs(np.concatenate([w[i], tau[i]]) - ref).max() <= 1e-11 * np.abs(ref).max()
        t_ff = best_of(lambda: S.inverse_dynamics(arm, sc, pose, tw, q, qd, acc, qdd)) / N_BATCH
        ma = S.mounted_arm(arm, sc)
        zerog.inverse_dynamics(ma, zerog.Orbit(), q[:10], qd[:10], qdd[:10], method="rnea")
        t_fb = best_of(lambda: zerog.inverse_dynamics(ma, zerog.Orbit(), q, qd, qdd, method="rnea")) / N_BATCH
        zerog.inverse_dynamics(ma, zerog.Orbit(), q[:10], qd[:10], qdd[:10], method="lagrange")
        t_gen = best_of(lambda: zerog.inverse_dynamics(ma, zerog.Orbit(), q, qd, qdd, method="lagrange")) / N_BATCH
        args = [FR.to_pin(pose[i], tw[i], q[i], qd[i], acc[i], qdd[i]) for i in range(N_LOOP)]

        def pin_loop():
            for a in args:
                pin.rnea(model, data, *a)

        t_pin = best_of(pin_loop) / N_LOOP
        print(f"{arm.name:<12}{t_ff * 1e9:>12.0f} ns{t_fb * 1e9:>9.0f} ns{t_ff / t_fb:>8.2f}{t_gen * 1e9:>11.0f} ns"
              f"{t_pin * 1e9:>10.0f} ns"
              f"   free-floating ≤ 2× fixed-base: {'met' if t_ff <= 2 * t_fb else 'NOT met'}")

    arm = zerog.paper_arm()
    traj = zerog.UniformAcceleration(np.radians([-50.0, 40.0, -100.0]), np.radians([0.5, -0.5, 1.0]), duration=20.0)
    t = np.arange(20_000) * 1e-3
    tau = zerog.inverse_dynamics(S.mounted_arm(arm, sc), zerog.Orbit(), *traj(t))
    S.forward_run(arm, sc, tau[:10], 1e-3, q0=traj.q0)
    t_run = best_of(lambda: S.forward_run(arm, sc, tau, 1e-3, q0=traj.q0))
    print(f"20 s forward run at 1 ms (paper arm, RK4): {t_run:.3f} s   target < 0.5 s: "
          f"{'met' if t_run < 0.5 else 'NOT met'}")
    print(f"load average while measuring: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
