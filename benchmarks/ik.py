"""Issue 19 item 5's figures, each beside its target: how often zerog.ik fails on reachable poses.

Run:  .venv/bin/python benchmarks/ik.py [--poses 1000] [--seed 0]

A reachable pose is fk(q) of q drawn uniformly inside the joint limits. For each arm, the counts of
poses solved, not found (IKNotFoundError) and called unreachable (UnreachableError), and the CPU time.
Arms: the UR5 and PUMA 560 (closed forms; target 0 refused), and random 6- and 7-joint revolute
arms (numeric solver; target at most 1 in 1,000 not found, none unreachable), one random arm per
pose, drawn by :func:`random_arm` below (the same generator as tests/test_ik.py). A pose counts
as found when fk of the answer matches the target within 1e-9 in every entry and the answer is
inside the limits ("wrong" otherwise). Exit status 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np

import zerog


def random_arm(rng: np.random.Generator, n: int) -> zerog.Arm:
    """A random n-joint revolute arm in standard D-H.

    a ∈ U(0.05, 0.5) m, d ∈ U(−0.3, 0.3) m, α ∈ U(−π, π), θ offset ∈ U(−π, π); limits
    [lo, hi] with lo ∈ U(−π, −π/2), hi ∈ U(π/2, π) (each joint turns between 180° and 360°).
    """
    links = [
        zerog.Link(a=float(rng.uniform(0.05, 0.5)), d=float(rng.uniform(-0.3, 0.3)),
                   alpha=float(rng.uniform(-math.pi, math.pi)), theta=float(rng.uniform(-math.pi, math.pi)),
                   limits=(float(rng.uniform(-math.pi, -math.pi / 2)), float(rng.uniform(math.pi / 2, math.pi))),
                   mass=1.0)
        for _ in range(n)
    ]
    return zerog.Arm(links, name=f"random-{n}R")


def solve_one(arm: zerog.Arm, T: np.ndarray) -> str:
    """'found', 'not found' or 'unreachable' for one target; a found solution is checked by fk and limits."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", zerog.SingularityWarning)
            sol = zerog.ik(arm, T)
    except zerog.IKNotFoundError:
        return "not found"
    except zerog.UnreachableError:
        return "unreachable"
    lim = arm.qlim
    ok = np.all((sol.q >= lim[:, 0]) & (sol.q <= lim[:, 1])) and np.max(np.abs(zerog.fk(arm, sol.q) - T)) < 1e-9
    return "found" if ok else "wrong"


def count(arm_of, n_poses: int, rng: np.random.Generator, *, batch: zerog.Arm | None = None) -> dict:
    counts = {"found": 0, "not found": 0, "unreachable": 0, "wrong": 0}
    if batch is not None:  # one arm: all poses in one call, then the failing ones one by one
        lim = batch.qlim
        q = rng.uniform(lim[:, 0], lim[:, 1], size=(n_poses, batch.n))
        T = zerog.fk(batch, q)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", zerog.SingularityWarning)
                sol = zerog.ik(batch, T)
            ok = (np.all((sol.q >= lim[:, 0]) & (sol.q <= lim[:, 1]), axis=-1)
                  & (np.abs(zerog.fk(batch, sol.q) - T).max(axis=(-1, -2)) < 1e-9))
            counts["found"] = int(ok.sum())
            counts["wrong"] = int((~ok).sum())
            return counts
        except zerog.IKError:
            pass
        for Ti in T:
            counts[solve_one(batch, Ti)] += 1
        return counts
    for _ in range(n_poses):
        arm = arm_of(rng)
        lim = arm.qlim
        q = rng.uniform(lim[:, 0], lim[:, 1])
        counts[solve_one(arm, zerog.fk(arm, q))] += 1
    return counts


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    n = args.poses
    print(f"zerog.ik on {n} reachable poses per arm (fk of q uniform in the limits), seed {args.seed}")
    print(f"{'arm':<22}{'found':>7}{'not found':>11}{'unreachable':>13}{'wrong':>7}{'CPU s':>8}   target")
    failed = False
    for name, kw, target in [
        ("ur5", dict(batch=zerog.ur5()), "0 refused (closed form)"),
        ("puma560", dict(batch=zerog.puma560()), "0 refused (closed form)"),
        ("puma560 (modified DH)", dict(batch=zerog.puma560("modified")), "0 refused (closed form)"),
        ("random 6R (one each)", dict(arm_of=lambda r: random_arm(r, 6)), "≤ 1/1000 not found, 0 unreachable"),
        ("random 7R (one each)", dict(arm_of=lambda r: random_arm(r, 7)), "≤ 1/1000 not found, 0 unreachable"),
    ]:
        rng = np.random.default_rng(args.seed)
        t0 = time.process_time()
        c = count(kw.get("arm_of"), n, rng, batch=kw.get("batch"))
        dt = time.process_time() - t0
        limit_nf = 0 if "closed" in target else n // 1000
        bad = c["unreachable"] > 0 or c["wrong"] > 0 or c["not found"] > limit_nf
        failed |= bad
        print(f"{name:<22}{c['found']:>7}{c['not found']:>11}{c['unreachable']:>13}{c['wrong']:>7}{dt:>8.1f}   "
              f"{target}{'   MISSED' if bad else ''}")
    raise SystemExit(1 if failed else 0)


if __name__ == "__main__":
    main()
