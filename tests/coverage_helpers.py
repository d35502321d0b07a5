"""Interval coverage of `zerog analyse` over noise seeds, shared by the ground-test files.

Each seed adds angle noise σ_q and torque noise to a noise-free log's signals and analyses the result with
:func:`zerog.groundtest.prediction.analyse`, the call ``zerog analyse`` makes once it has read the log (the
differentiator on the noisy angles, the regressor from its q, q̇, q̈, noise-compensated least squares with bounds and
Newey–West, the rig-in-the-loop refinement where the rig has servos, the "identified" gate).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import zerog
from zerog.groundtest.excitation import FourierTrajectory, RampedExcitation
from zerog.groundtest.identification import RigDesign
from zerog.rig import BalanceBeam, simulate_rig
from zerog.scenario import load

TORQUE_NOISE = 0.002  # N·m
ANGLE_NOISE = (1e-5, 2e-5, 4e-5)  # rad
SEEDS = 100

#: the rig-in-the-loop log's joint friction, (viscous N·m·s/rad, Coulomb N·m) per joint
RIG_FRICTION = [(0.3, 0.2), (0.2, 0.1), (0.1, 0.05)]
#: `zerog excite --scenario paper-rig` (3 harmonics of 0.1 Hz, seed 0): its Fourier coefficients, rad
EXCITE_A = [[0.09623337421354763, -0.02877978968550161, 0.07575995869934506],
            [-0.01640181148051176, -0.04944484667316875, 0.01268001963690465],
            [0.16031246001037605, 0.15726928251527264, -0.01656105143795169]]
EXCITE_B = [[-0.08349064195120857, -0.04704605128920859, -0.06608106287157728],
            [-0.23804307330519534, 0.003166030742177, -0.13301253296336357],
            [-0.08751128834312777, 0.04652888367750049, -0.02073125955334972]]


def rig_in_the_loop_log(rtol=1e-10, rate_hz=100.0) -> dict:
    """paper-rig's own rig in the loop (simulate_rig) with RIG_FRICTION and δ = −1.2 % on link 2, noise-free, along
    the `zerog excite` motion (EXCITE_A/B, 10 s ramps, one 10 s period), sampled at ``rate_hz``:
    dict(arm, rig, res (RigResult), g, design (RigDesign of the truth))."""
    sc = load("paper-rig")
    arm = zerog.Arm([dataclasses.replace(lk, viscous=b, coulomb=c) for lk, (b, c) in zip(sc.arm.links, RIG_FRICTION)],
                    name=sc.arm.name)
    sus = list(sc.rig.suspensions)
    s = sus[0]
    sus[0] = dataclasses.replace(s, unloader=BalanceBeam.matching(arm.links[s.link].mass + s.hook_mass,
                                                                  s.unloader.reflected_mass, unloading_error=-0.012))
    rig = dataclasses.replace(sc.rig, suspensions=tuple(sus),
                              measurement=dataclasses.replace(sc.rig.measurement, noise_rad=0.0))
    q0 = np.asarray(sc.trajectory(sc.t[0])[0], float)
    traj = RampedExcitation(FourierTrajectory(q0, np.array(EXCITE_A), np.array(EXCITE_B), f0=0.1), ramp=10.0)
    t = np.arange(0.0, traj.t_end + 1e-9, 1.0 / rate_hz)
    res = simulate_rig(arm, rig, traj, t, g=sc.field.g, rtol=rtol, atol=rtol)
    return dict(arm=arm, rig=rig, res=res, g=sc.field.g, design=RigDesign.from_rig(arm, rig, sc.field.g))


def as_designed(sc, arm, rig, delta: float = -0.005):
    """The scenario an engineer would analyse with: ``sc`` with ``arm`` (no friction, no offsets: designs of 0) and
    ``rig``'s servos, measurement and masses, but every balance beam at the design error ``delta``."""
    sus = tuple(dataclasses.replace(s, unloader=BalanceBeam.matching(arm.links[s.link].mass + s.hook_mass,
                                                                     s.unloader.reflected_mass, unloading_error=delta))
                for s in rig.suspensions)
    return dataclasses.replace(sc, arm=arm, rig=dataclasses.replace(rig, suspensions=sus))


def coverage(t, q, tau, scenario, truth: dict, sigma_q: float, seeds: int = SEEDS, seed0: int = 0,
             torque_noise: float = TORQUE_NOISE):
    """(hits, seen, names, refined): per parameter the seeds where it was called identified (``seen``) and where its
    95 % interval held ``truth[key]`` (``hits``), and the number of seeds the rig-in-the-loop refinement ran on."""
    from zerog.groundtest.prediction import analyse
    from zerog.groundtest.readers import Log

    t, q, tau = (np.asarray(x, float) for x in (t, q, tau))
    rate = 1.0 / float(t[1] - t[0])
    hits = seen = names = None
    refined = 0
    for seed in range(seed0, seed0 + seeds):
        rng = np.random.default_rng(seed)
        log = Log(t, q + rng.normal(0.0, sigma_q, q.shape), tau + rng.normal(0.0, torque_noise, tau.shape), rate,
                  f"seed{seed}.csv", "csv", ())
        idf = analyse(log, scenario).identification
        refined += idf.refinement is not None
        if hits is None:
            names = [p.name for p in idf.parameters]
            hits, seen = np.zeros(len(names), int), np.zeros(len(names), int)
        for a, p in enumerate(idf.parameters):
            if p.identified:
                seen[a] += 1
                hits[a] += bool(p.ci95[0] <= truth[p.key] <= p.ci95[1])
    return hits, seen, names, refined


def band(N: int, lo: float = 0.90, hi: float = 0.99, k: float = 3.0) -> tuple[float, float]:
    """The issue's 90–99 % for a coverage counted over N intervals, widened by k binomial standard deviations at each
    end: [lo − k·√(lo(1 − lo)/N), hi + k·√(hi(1 − hi)/N)]. (Intervals of one seed are correlated, so the effective N
    is smaller and this band is, if anything, too narrow: a conservative acceptance.)"""
    return lo - k * math.sqrt(lo * (1 - lo) / N), hi + k * math.sqrt(hi * (1 - hi) / N)


def check(hits, seen, names, min_seen: int = 20):
    """Assert the pooled coverage within band(N pooled) and each parameter called identified on ≥ ``min_seen`` seeds
    within band(its N); returns (pooled rate, its band)."""
    N = int(seen.sum())
    rate = hits.sum() / N
    lo, hi = band(N)
    per = {nm: (int(h), int(s)) for nm, h, s in zip(names, hits, seen)}
    assert lo <= rate <= hi, (rate, (lo, hi), N, per)
    for nm, h, s in zip(names, hits, seen):
        if s >= min_seen:
            plo, phi = band(int(s))
            assert plo <= h / s <= phi, (nm, h, s, (plo, phi), per)
    return rate, (lo, hi)
