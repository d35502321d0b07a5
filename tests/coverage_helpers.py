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

from zerog.rig import BalanceBeam

TORQUE_NOISE = 0.002  # N·m
ANGLE_NOISE = (1e-5, 2e-5, 4e-5)  # rad
SEEDS = 100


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
