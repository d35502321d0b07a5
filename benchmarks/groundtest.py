"""Issue 13's and issue 20's figures, each beside its target: interval coverage of the identification per parameter
and angle-noise level with the mean bias in reported σ, the excitation's condition number against the paper's
motion, and the fit time of a 10-minute 200 Hz log.

Run:  .venv/bin/python benchmarks/groundtest.py [--seeds 100] [--logs exact,rig,mujoco] [--no-excitation]

One core throughout (BLAS, OpenMP and numba threads set to 1 before numpy is imported).

Three noise-free logs, each made once:

- ``exact``: zerog.rig.simulate_rig of the paper arm with joint friction on an ideal rig (δ = −2 % and +1 %, hooks
  0.3 and 0.2 kg, reflected masses 2.5 and 1.5 kg, torque offsets), 200 Hz, 5 s: the identification's own model;
- ``rig``: simulate_rig of paper-rig's rig in the loop (2 and 3 Hz servos with their limits, 50 Hz sampled
  measurement, 5 ms latency) with joint friction and δ = −1.2 % on link 2, along the `zerog excite` excitation
  (10 s ramps, one 10 s period), 100 Hz;
- ``mujoco``: MuJoCo's rig (zerog.crosscheck.mujoco_rig: 50 Hz servos, leaning cables, viscous friction; none of
  zerog's rig dynamics) with the ``exact`` log's suspensions, 200 Hz, 5 s.

For each seed and angle noise σ_q (1e-5, 2e-5, 4e-5 rad), angle noise and 2 mN·m of torque noise are added to the
logged signals and the log analysed exactly as ``zerog analyse`` does after reading it
(:func:`zerog.groundtest.prediction.analyse`: differentiator, noise-compensated least squares with bounds and
Newey–West, and where the rig has servos the rig-in-the-loop refinement), against a scenario that states the rig
as designed (δ −0.5 %, no friction: what the engineer knows before the test). Coverage is counted over the seeds
where a parameter is called identified; the bias is the mean of (estimate − truth)/reported σ over the seeds where
it is identified off its bounds.
"""

from __future__ import annotations

import os

# one core throughout (the fit-time target is on one core; BLAS threads fighting over a shared machine's cores cost
# a (120000 × 17)ᵀ product 15 s instead of 0.05 s)
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

import zerog
from zerog.rig import BalanceBeam, Rig, Servo, Suspension, simulate_rig
from zerog.scenario import load
from zerog.groundtest import FourierTrajectory, RigDesign, design_excitation, regressor
from zerog.groundtest.excitation import regressor_condition
from zerog.groundtest.identification import BOUNDS
from zerog.groundtest.prediction import analyse
from zerog.groundtest.readers import Log

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from coverage_helpers import ANGLE_NOISE, TORQUE_NOISE, as_designed, rig_in_the_loop_log  # noqa: E402

OFFSET = np.array([0.1, -0.05, 0.02])
#: the exact-model and MuJoCo logs' suspensions, link (0-based): (δ, hook kg, reflected kg)
TRUE = {1: (-0.02, 0.3, 2.5), 2: (0.01, 0.2, 1.5)}
FOURIER = dict(q0=np.radians([0.0, 60.0, -90.0]), a=[[0.5, 0.1], [0.6, -0.15], [-0.7, 0.2]],
               b=[[0.1, 0.1], [-0.2, 0.1], [0.2, -0.1]], f0=0.2)


def _with_friction(arm, friction):
    return zerog.Arm([dataclasses.replace(lk, viscous=b, coulomb=c) for lk, (b, c) in zip(arm.links, friction)],
                     name=arm.name)


def exact_log():
    base = zerog.paper_arm()
    arm = _with_friction(base, [(0.8, 0.5), (0.6, 0.4), (0.3, 0.2)])
    rig = Rig(tuple(Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + h, M, unloading_error=d),
                               hook_mass=h) for k, (d, h, M) in TRUE.items()), ideal=True)
    traj = FourierTrajectory(FOURIER["q0"], FOURIER["a"], FOURIER["b"], f0=FOURIER["f0"])
    res = simulate_rig(arm, rig, traj, np.arange(0.0, 5.0, 1 / 200.0), g=9.81, rtol=1e-9, atol=1e-10)
    truth = RigDesign.from_rig(arm, rig, 9.81).theta(arm)
    for j, o in enumerate(OFFSET):
        truth[("j", j, "offset")] = float(o)
    return res.t, res.q, res.tau + OFFSET, as_designed(load("paper-rig"), base, rig), truth


def rig_log():
    """The rig-in-the-loop log of tests/test_groundtest_rigmodel.py (coverage_helpers.rig_in_the_loop_log), 100 Hz."""
    L = rig_in_the_loop_log(rate_hz=100.0)
    res = L["res"]
    return res.t, res.q, res.tau, load("paper-rig"), L["design"].theta(L["arm"])


def mujoco_log():
    from zerog.crosscheck import mujoco_rig as zmr

    base = zerog.paper_arm()
    arm = zerog.Arm([dataclasses.replace(lk, viscous=b) for lk, b in zip(base.links, (0.8, 0.6, 0.3))], name=base.name)
    rig = Rig(tuple(Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + h, M, unloading_error=d),
                               hook_mass=h) for k, (d, h, M) in TRUE.items()),
              rotation=Servo(50.0, 0.7), linear=Servo(50.0, 0.7))
    traj = FourierTrajectory(FOURIER["q0"], FOURIER["a"], FOURIER["b"], f0=FOURIER["f0"])
    o = zmr.run_rig(arm, rig, traj, np.arange(0.0, 5.0, 1 / 200.0), g=9.81)
    return o["t"], o["q"], o["tau"], as_designed(load("paper-rig"), base, rig), RigDesign.from_rig(arm, rig, 9.81).theta(arm)


LOGS = {"exact": ("exact-model log (ideal rig, simulate_rig)", exact_log),
        "rig": ("rig in the loop (paper-rig's servos, simulate_rig, excitation)", rig_log),
        "mujoco": ("MuJoCo's rig (50 Hz servos)", mujoco_log)}


def sweep(label: str, t, q, tau, sc, truth, seeds: int) -> bool:
    """Coverage and bias per parameter and angle-noise level, each beside its target; True when all within."""
    ok = True
    rate_hz = 1.0 / float(t[1] - t[0])
    for sq in ANGLE_NOISE:
        hits = seen = names = None
        on_bound: set = set()
        z = []
        refined = 0
        t0 = time.process_time()
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            log = Log(t, q + rng.normal(0.0, sq, q.shape), tau + rng.normal(0.0, TORQUE_NOISE, tau.shape), rate_hz,
                      f"seed{seed}.csv", "csv", ())
            idf = analyse(log, sc).identification
            refined += idf.refinement is not None
            if hits is None:
                names = [p.name for p in idf.parameters]
                hits, seen = np.zeros(len(names)), np.zeros(len(names))
            zs = np.full(len(names), np.nan)
            for a, p in enumerate(idf.parameters):
                if p.identified:
                    seen[a] += 1
                    hits[a] += p.ci95[0] <= truth[p.key] <= p.ci95[1]
                    if not p.bound and p.std > 0:
                        zs[a] = (p.value - truth[p.key]) / p.std
            if not on_bound:
                on_bound = {p.name for p in idf.parameters
                            if truth[p.key] == BOUNDS.get(p.key[2], (-np.inf, np.inf))[0]}
            z.append(zs)
        per = (time.process_time() - t0) / seeds
        z = np.array(z)
        rate = hits.sum() / max(seen.sum(), 1)
        print(f"{label}, σ_q = {sq:g} rad, torque noise {TORQUE_NOISE:g} N·m, {seeds} seeds, refined on {refined} "
              f"({per:.2f} s CPU per analysis)")
        lab = f"  pooled coverage ({int(seen.sum())} intervals)"
        print(f"{lab:<62s}{100 * rate:>11.1f}%{'90–99 %':>14s}")
        ok &= 0.90 <= rate <= 0.99
        for a, name in enumerate(names):
            if seen[a] == 0:
                print(f"  {name:<60s}{'never identified':>12s}")
                continue
            if name in on_bound:  # estimates on the bound are left out of the mean: it would be biased by the cut
                print(f"  {name:<60s}{100 * hits[a] / seen[a]:>10.0f}% ({int(seen[a])}) truth on its bound"
                      f"   target 90–99 %")
                continue
            bias = float(np.nanmean(z[:, a])) if np.any(np.isfinite(z[:, a])) else float("nan")
            print(f"  {name:<60s}{100 * hits[a] / seen[a]:>10.0f}% ({int(seen[a])}) bias {bias:+.2f}σ"
                  f"   target 90–99 %, |bias| < 0.2σ")
            ok &= bool(np.isnan(bias) or abs(bias) < 0.2)
    return ok


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--logs", default="exact,rig,mujoco", help="which logs to sweep (comma-separated: "
                                                               + ", ".join(LOGS) + ")")
    ap.add_argument("--no-excitation", action="store_true")
    args = ap.parse_args()
    print(f"{'figure':<62s}{'value':>12s}{'target':>14s}")
    ok = True
    for key in [k for k in args.logs.split(",") if k]:
        label, make = LOGS[key]
        t0 = time.process_time()
        t, q, tau, sc, truth = make()
        print(f"{label}: {t.size} samples, made in {time.process_time() - t0:.0f} s CPU")
        ok &= sweep(label, t, q, tau, sc, truth, args.seeds)
    # fit time of a 10-minute 200 Hz log: zerog analyse's library path after reading the log (differentiator,
    # regressor, noise compensation, bounds, Newey–West, diagnostics, orbit band), the ideal rig's torques
    arm = _with_friction(zerog.paper_arm(), [(0.8, 0.5), (0.6, 0.4), (0.3, 0.2)])
    rig = Rig(tuple(Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + h, M, unloading_error=d),
                               hook_mass=h) for k, (d, h, M) in TRUE.items()), ideal=True)
    design = RigDesign.from_rig(arm, rig, 9.81)
    values = design.theta(arm)
    traj = FourierTrajectory(FOURIER["q0"], FOURIER["a"], FOURIER["b"], f0=FOURIER["f0"])
    t = np.arange(0.0, 600.0, 1 / 200.0)
    q, qd, qdd = (np.asarray(x) for x in traj(t))
    Y, keys, tau_arm = regressor(arm, design, q, qd, qdd)
    th = np.array([values[k] for k in keys])
    rng = np.random.default_rng(0)
    tau = tau_arm + Y @ th + rng.normal(0.0, TORQUE_NOISE, tau_arm.shape)
    log = Log(t, q + rng.normal(0.0, 2e-5, q.shape), tau, 200.0, "long.csv", "csv", ())
    sc = as_designed(load("paper-rig"), zerog.paper_arm(), rig)
    t0, c0 = time.perf_counter(), time.process_time()
    analyse(log, sc)
    t_fit, c_fit = time.perf_counter() - t0, time.process_time() - c0
    print(f"{'analysis of a 10-minute 200 Hz log (ideal rig), CPU time':<62s}{c_fit:>11.1f}s{'< 10 s':>14s}")
    print(f"{'  its wall time (a shared machine: the CPU time is the one-core figure)':<62s}{t_fit:>11.1f}s{'':>14s}")
    ok &= c_fit < 10.0
    if not args.no_excitation:
        sc = load("paper-rig")
        t0 = time.perf_counter()
        ex = design_excitation(sc)
        t_ex = time.perf_counter() - t0
        q, qd, qdd = sc.trajectory(sc.t)
        c_paper = regressor_condition(regressor(sc.arm, RigDesign.from_scenario(sc), q, qd, qdd, with_arm=False)[0])
        print(f"{'excitation condition number (paper-rig, 3 harmonics, 10 s)':<62s}{ex.condition:>12.4g}"
              f"{'< ' + format(c_paper, '.4g'):>14s}")
        print(f"{'  every limit holds':<62s}{str(ex.within_limits):>12s}{'True':>14s}")
        print(f"{'  design wall time':<62s}{t_ex:>11.1f}s{'':>14s}")
        ok &= ex.condition < c_paper and ex.within_limits
    print("within target" if ok else "TARGET MISSED")


if __name__ == "__main__":
    main()
