"""Issue 13's figures, each beside its target: interval coverage of the identification, the excitation's
condition number against the paper's motion, and the wall time of one analysis.

Run:  .venv/bin/python benchmarks/testdata.py [--seeds 500]

A ground log is made once by zerog.rig.simulate_rig (paper arm with joint friction on an ideal rig with
δ = −2 % and +1 %, hooks 0.3 and 0.2 kg, reflected masses 2.5 and 1.5 kg, torque offsets, 200 Hz, 5 s);
torque noise of 0.02 N·m is then drawn for each seed and the rig and joints identified again.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import zerog
from zerog.rig import BalanceBeam, Rig, Suspension, simulate_rig
from zerog.scenario import load
from zerog.testdata import FourierTrajectory, RigDesign, design_excitation, differentiate, identify, regressor
from zerog.testdata.excitation import regressor_condition

NOISE = 0.02
OFFSET = np.array([0.1, -0.05, 0.02])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=500)
    args = ap.parse_args()
    base = zerog.paper_arm()
    arm = zerog.Arm([dataclasses.replace(lk, viscous=b, coulomb=c)
                     for lk, (b, c) in zip(base.links, [(0.8, 0.5), (0.6, 0.4), (0.3, 0.2)])], name=base.name)
    truth = {1: (-0.02, 0.3, 2.5), 2: (0.01, 0.2, 1.5)}
    rig = Rig(tuple(Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + h, M, unloading_error=d),
                               hook_mass=h) for k, (d, h, M) in truth.items()), ideal=True)
    traj = FourierTrajectory(np.radians([0.0, 60.0, -90.0]), [[0.5, 0.1], [0.6, -0.15], [-0.7, 0.2]],
                             [[0.1, 0.1], [-0.2, 0.1], [0.2, -0.1]], f0=0.2)
    res = simulate_rig(arm, rig, traj, np.arange(0.0, 5.0, 1 / 200.0), g=9.81, rtol=1e-9, atol=1e-10)
    design = RigDesign.from_rig(arm, rig, 9.81)
    values = design.theta(arm)
    for j, o in enumerate(OFFSET):
        values[("j", j, "offset")] = float(o)
    d = differentiate(res.t, res.q)
    keep = d.valid
    model = regressor(arm, design, d.q[keep], d.qd[keep], d.qdd[keep])
    idx = d.index[keep]
    hits = []
    t0 = time.perf_counter()
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed)
        tau = (res.tau + OFFSET + rng.normal(0.0, NOISE, res.tau.shape))[idx]
        idf = identify(arm, design, None, None, None, tau, model=model)
        hits.append([p.ci95[0] <= values[p.key] <= p.ci95[1] for p in idf.parameters])
    per_fit = (time.perf_counter() - t0) / args.seeds
    hits = np.array(hits)
    print(f"{'figure':<58s}{'value':>12s}{'target':>14s}")
    label = f"95 % intervals holding the truth, {args.seeds} seeds × {hits.shape[1]} parameters"
    print(f"{label:<58s}"
          f"{100 * hits.mean():>11.1f}%{'90–99 %':>14s}")
    print(f"{'  lowest single parameter':<58s}{100 * hits.mean(axis=0).min():>11.1f}%{'':>14s}")
    print(f"{'weighted least-squares fit, per seed (regressor reused)':<58s}{1e3 * per_fit:>10.1f}ms{'':>14s}")

    sc = load("paper-rig")
    t0 = time.perf_counter()
    ex = design_excitation(sc)
    t_ex = time.perf_counter() - t0
    q, qd, qdd = sc.trajectory(sc.t)
    c_paper = regressor_condition(regressor(sc.arm, RigDesign.from_scenario(sc), q, qd, qdd, with_arm=False)[0])
    print(f"{'excitation condition number (paper-rig, 3 harmonics, 10 s)':<58s}{ex.condition:>12.4g}"
          f"{'< ' + format(c_paper, '.4g'):>14s}")
    print(f"{'  every limit holds':<58s}{str(ex.within_limits):>12s}{'True':>14s}")
    print(f"{'  design wall time':<58s}{t_ex:>11.1f}s{'':>14s}")
    ok = 0.90 <= hits.mean() <= 0.99 and ex.condition < c_paper and ex.within_limits
    print("within target" if ok else "TARGET MISSED")


if __name__ == "__main__":
    main()
