"""Issue 13's and issue 20's figures, each beside its target: interval coverage of the identification per parameter
and angle-noise level with the mean bias in reported σ, the excitation's condition number against the paper's
motion, and the fit time of a 10-minute 200 Hz log.

Run:  .venv/bin/python benchmarks/groundtest.py [--seeds 100] [--no-excitation] [--rig-seeds 100 | --no-rig]

One core throughout (BLAS, OpenMP and numba threads set to 1 before numpy is imported).

A ground log is made once by zerog.rig.simulate_rig (paper arm with joint friction on an ideal rig with
δ = −2 % and +1 %, hooks 0.3 and 0.2 kg, reflected masses 2.5 and 1.5 kg, torque offsets, 200 Hz, 5 s). For each
seed, angle noise σ_q (1e-5, 2e-5, 4e-5 rad) and torque noise 2 mN·m are drawn, the angles differentiated and the
rig and joints identified as ``zerog analyse`` does (noise-compensated, bounds, Newey–West), coverage counted over
the seeds where a parameter is called identified. Then the same sweep on a log of the rig in the loop
(:func:`rig_in_the_loop`: paper-rig's servos, sampled measurement and friction, along the `zerog excite`
excitation), analysed with the rig-in-the-loop refinement (zerog.groundtest.rigmodel).
"""

from __future__ import annotations

import os

# one core throughout (the fit-time target is on one core; BLAS threads fighting over a shared machine's cores cost
# a (120000 × 17)ᵀ product 15 s instead of 0.05 s)
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import dataclasses
import time

import numpy as np

import zerog
from zerog.rig import BalanceBeam, Rig, Suspension, simulate_rig
from zerog.scenario import load
from zerog.groundtest import FourierTrajectory, RigDesign, design_excitation, differentiate, identify, regressor
from zerog.groundtest.differentiation import smoothing_noise_std
from zerog.groundtest.excitation import regressor_condition

TORQUE_NOISE = 0.002
OFFSET = np.array([0.1, -0.05, 0.02])
ANGLE_NOISE = (1e-5, 2e-5, 4e-5)


def fit(arm, design, t, q, tau, compensate=True):
    d = differentiate(t, q)
    k = d.valid
    noise = (d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2]) if compensate else None
    return identify(arm, design, d.q[k], d.qd[k], d.qdd[k], tau[d.index][k], regressor_noise=noise,
                    window=d.window, torque_noise=smoothing_noise_std(tau, d.window, d.polyorder))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--no-excitation", action="store_true")
    ap.add_argument("--rig-seeds", type=int, default=100, help="seeds per noise level on the rig-in-the-loop log")
    ap.add_argument("--no-rig", action="store_true", help="skip the rig-in-the-loop sweep (a simulate_rig run and "
                                                          "one refined fit per seed and level)")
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
    print(f"{'figure':<62s}{'value':>12s}{'target':>14s}")
    ok = True
    for sq in ANGLE_NOISE:
        hits, seen, z = None, None, []
        t0 = time.perf_counter()
        for seed in range(args.seeds):
            rng = np.random.default_rng(seed)
            q = res.q + rng.normal(0.0, sq, res.q.shape)
            tau = res.tau + OFFSET + rng.normal(0.0, TORQUE_NOISE, res.tau.shape)
            idf = fit(arm, design, res.t, q, tau)
            if hits is None:
                names = [p.name for p in idf.parameters]
                hits, seen = np.zeros(len(names)), np.zeros(len(names))
            zs = np.full(len(names), np.nan)
            for a, p in enumerate(idf.parameters):
                if p.identified:
                    seen[a] += 1
                    hits[a] += p.ci95[0] <= values[p.key] <= p.ci95[1]
                    if not p.bound and p.std > 0:
                        zs[a] = (p.value - values[p.key]) / p.std
            z.append(zs)
        per = (time.perf_counter() - t0) / args.seeds
        z = np.array(z)
        rate = hits.sum() / max(seen.sum(), 1)
        print(f"σ_q = {sq:g} rad, torque noise {TORQUE_NOISE:g} N·m, {args.seeds} seeds ({1e3 * per:.0f} ms per fit)")
        label = "  pooled coverage of the parameters called identified"
        print(f"{label:<62s}{100 * rate:>11.1f}%{'90–99 %':>14s}")
        ok &= 0.90 <= rate <= 0.99
        for a, name in enumerate(names):
            if seen[a] == 0:
                print(f"  {name:<60s}{'never identified':>12s}")
                continue
            bias = float(np.nanmean(z[:, a])) if np.any(np.isfinite(z[:, a])) else float("nan")
            print(f"  {name:<60s}{100 * hits[a] / seen[a]:>10.0f}% ({int(seen[a])}) bias {bias:+.2f}σ"
                  f"   target 90–99 %, |bias| < 0.2σ")
    if not args.no_rig:
        ok &= rig_in_the_loop(args.rig_seeds)
    # fit time of a 10-minute 200 Hz log (the regressor, the noise compensation, bounds, Newey–West)
    t = np.arange(0.0, 600.0, 1 / 200.0)
    q, qd, qdd = (np.asarray(x) for x in traj(t))
    Y, keys, tau_arm = regressor(arm, design, q, qd, qdd)
    th = np.array([values[k] for k in keys])
    rng = np.random.default_rng(0)
    tau = tau_arm + Y @ th + rng.normal(0.0, TORQUE_NOISE, tau_arm.shape)
    qn = q + rng.normal(0.0, 2e-5, q.shape)
    t0 = time.perf_counter()
    fit(arm, design, t, qn, tau)
    t_fit = time.perf_counter() - t0
    print(f"{'fit of a 10-minute 200 Hz log (differentiation + identification)':<62s}{t_fit:>11.1f}s{'< 10 s':>14s}")
    ok &= t_fit < 10.0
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


#: `zerog excite --scenario paper-rig` (3 harmonics of 0.1 Hz, seed 0): its Fourier coefficients, rad
EXCITE_A = [[0.09623337421354763, -0.02877978968550161, 0.07575995869934506],
            [-0.01640181148051176, -0.04944484667316875, 0.01268001963690465],
            [0.16031246001037605, 0.15726928251527264, -0.01656105143795169]]
EXCITE_B = [[-0.08349064195120857, -0.04704605128920859, -0.06608106287157728],
            [-0.23804307330519534, 0.003166030742177, -0.13301253296336357],
            [-0.08751128834312777, 0.04652888367750049, -0.02073125955334972]]


def rig_in_the_loop(seeds: int) -> bool:
    """Issue 20's rig-in-the-loop sweep: paper-rig's rig (servos with limits, 50 Hz sampled measurement, 5 ms
    latency) with joint friction and δ = −1.2 % on link 2, along the `zerog excite` excitation (10 s ramps, one 10 s
    period), simulate_rig at 100 Hz; per seed and σ_q the log's angles and torques get noise, then the analysis as
    `zerog analyse` does it (differentiator, noise-compensated least squares, the rig-in-the-loop refinement)."""
    from zerog.groundtest.excitation import RampedExcitation
    from zerog.groundtest.rigmodel import refine

    sc = load("paper-rig")
    arm = zerog.Arm([dataclasses.replace(lk, viscous=b, coulomb=c)
                     for lk, (b, c) in zip(sc.arm.links, [(0.3, 0.2), (0.2, 0.1), (0.1, 0.05)])], name=sc.arm.name)
    sus = list(sc.rig.suspensions)
    s = sus[0]
    sus[0] = dataclasses.replace(s, unloader=BalanceBeam.matching(arm.links[s.link].mass + s.hook_mass,
                                                                  s.unloader.reflected_mass, unloading_error=-0.012))
    rig = dataclasses.replace(sc.rig, suspensions=tuple(sus),
                              measurement=dataclasses.replace(sc.rig.measurement, noise_rad=0.0))
    q0 = np.asarray(sc.trajectory(sc.t[0])[0], float)
    traj = RampedExcitation(FourierTrajectory(q0, np.array(EXCITE_A), np.array(EXCITE_B), f0=0.1), ramp=10.0)
    t = np.arange(0.0, traj.t_end + 1e-9, 0.01)
    t0 = time.perf_counter()
    res = simulate_rig(arm, rig, traj, t, g=sc.field.g)
    print(f"rig in the loop: paper-rig along the excitation, {t.size} samples, simulate_rig "
          f"{time.perf_counter() - t0:.0f} s")
    design = RigDesign.from_rig(arm, rig, sc.field.g)
    values = design.theta(arm)
    ok = True
    for sq in ANGLE_NOISE:
        hits = seen = None
        z = []
        t0 = time.perf_counter()
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            q = res.q + rng.normal(0.0, sq, res.q.shape)
            tau = res.tau + rng.normal(0.0, TORQUE_NOISE, res.tau.shape)
            d = differentiate(res.t, q)
            k = d.valid
            noise = (d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2])
            sig = smoothing_noise_std(tau, d.window, d.polyorder)
            ls = identify(arm, design, d.q[k], d.qd[k], d.qdd[k], tau[d.index][k], regressor_noise=noise,
                          window=d.window, torque_noise=sig)
            idf = refine(arm, design, res.t, q, d, tau[d.index], ls=ls, regressor_noise=noise, torque_noise=sig)
            if hits is None:
                names = [p.name for p in idf.parameters]
                hits, seen = np.zeros(len(names)), np.zeros(len(names))
            zs = np.full(len(names), np.nan)
            for a, p in enumerate(idf.parameters):
                if p.identified:
                    seen[a] += 1
                    hits[a] += p.ci95[0] <= values[p.key] <= p.ci95[1]
                    if not p.bound and p.std > 0:
                        zs[a] = (p.value - values[p.key]) / p.std
            z.append(zs)
        per = (time.perf_counter() - t0) / seeds
        z = np.array(z)
        rate = hits.sum() / max(seen.sum(), 1)
        print(f"rig in the loop, σ_q = {sq:g} rad, torque noise {TORQUE_NOISE:g} N·m, {seeds} seeds "
              f"({per:.1f} s per analysis)")
        label = "  pooled coverage of the parameters called identified"
        print(f"{label:<62s}{100 * rate:>11.1f}%{'90–99 %':>14s}")
        ok &= 0.90 <= rate <= 0.99
        for a, name in enumerate(names):
            if seen[a] == 0:
                print(f"  {name:<60s}{'never identified':>12s}")
                continue
            bias = float(np.nanmean(z[:, a])) if np.any(np.isfinite(z[:, a])) else float("nan")
            print(f"  {name:<60s}{100 * hits[a] / seen[a]:>10.0f}% ({int(seen[a])}) bias {bias:+.2f}σ"
                  f"   target 90–99 %, |bias| < 0.2σ")
    return ok


if __name__ == "__main__":
    main()
