"""Studies: the 1,000-scenario paper-rig study, its cost per scenario-step, and how it scales.

Run:  .venv/bin/python benchmarks/study.py            (the full set: takes minutes)
      .venv/bin/python benchmarks/study.py --quick    (a small version, to see it works)

1. The study of issue #12: paper-rig, 10 δ × 10 reflected-mass scales × 10 linear-servo bandwidths,
   20 s each at 1 ms steps, sampled measurement (50 Hz, 5 ms latency, noise), on a LocalCluster of
   2 workers, after compilation (one warm-up study first fills numba's cache in the workers).
   Target: < 15 s wall time.
2. Cost per scenario-step, measured in this process: the batched integrator (one worker's work:
   a chunk of scenarios), zerog.rig.simulate_rig (adaptive DOP853, per scenario, divided by the
   same 20,000 steps of 1 ms), and MuJoCo stepping zerog's MuJoCo rig model
   (zerog.crosscheck.mujoco_rig.build_rig, RK4 at 1 ms, mj_step with no control callback: the
   engine alone, MuJoCo's most favourable case; the model needs continuous measurement and no
   speed limits, so it is built for that variant of the rig). Target: batched ≥ 10× faster than
   MuJoCo per scenario-step.
3. Scaling: 100, 1,000, 10,000 scenarios on 1 and 2 workers: time per scenario and overhead per
   chunk (wall time less the work the chunks report, per chunk).
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

STUDY = '''
name = "bench-{tag}"
base = "paper-rig"
objectives = ["peak_error_fraction", "peak_error_Nm", "max_cable_angle_deg", "servo_limit_time_s"]
[set]
"trajectory.duration" = {duration}
"trajectory.samples" = {samples}
[plan]
type = "grid"
{chunk}
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
range = {{ from = -0.01, to = 0.0, n = {n1} }}
[[parameter]]
name = "reflected_mass_scale"
keys = ["rig.suspension[1].reflected_mass", "rig.suspension[2].reflected_mass"]
scale = true
range = {{ from = 0.5, to = 1.5, n = {n2} }}
[[parameter]]
key = "rig.linear.bandwidth_hz"
range = {{ from = 1.5, to = 6.0, n = {n3} }}
'''


def _study_file(folder: Path, tag: str, n1: int, n2: int, n3: int, duration: float, chunk: int | None = None) -> Path:
    p = folder / f"{tag}.toml"
    p.write_text(STUDY.format(tag=tag, n1=n1, n2=n2, n3=n3, duration=duration, samples=int(duration * 100) + 1,
                              chunk=f"chunk = {chunk}" if chunk else ""))
    return p


def _timed_study(path: Path, out: Path, workers: int):
    from zerog.study import run

    t0 = time.perf_counter()
    table = run(path, out, workers=workers, analyse=False)
    wall = time.perf_counter() - t0
    ok = sum(s == "ok" for s in table.column("status").to_pylist())
    work = float(np.sum(table.column("wall_time_s").to_numpy()))
    return wall, table.num_rows, ok, work


def per_step_costs(duration: float, batch: int):
    """Seconds per scenario-step: batched, simulate_rig, MuJoCo mj_step (RK4)."""
    from zerog.rig import Measurement, Servo, simulate_rig
    from zerog.scenario import builtin_path, from_data
    from zerog.study.batched import run_batch

    base = tomllib.loads(builtin_path("paper-rig").read_text(encoding="utf-8"))
    base["trajectory"]["duration"], base["trajectory"]["samples"] = duration, int(duration * 100) + 1
    for k in ("unloading_error", "suspended_links", "added_mass", "added_mass_model"):  # the rig's own field
        base.get("field", {}).pop(k, None)
    scs = []
    for i in range(batch):
        d = copy.deepcopy(base)
        for s in d["rig"]["suspension"]:
            s["unloading_error"] = -0.01 * i / max(1, batch - 1)
        scs.append(from_data(d, file="bench"))
    steps = int(round(duration / 1e-3))
    run_batch(scs[:1])  # compiled (or loaded from the cache) outside the timing
    t0 = time.perf_counter()
    run_batch(scs)
    batched = (time.perf_counter() - t0) / (batch * steps)
    sc = scs[0]
    t0 = time.perf_counter()
    simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g)
    reference = (time.perf_counter() - t0) / steps
    import mujoco

    from zerog.crosscheck.mujoco_rig import build_rig
    from dataclasses import replace

    rig = replace(sc.rig, measurement=Measurement(), rotation=replace(sc.rig.rotation, v_max=np.inf),
                  linear=replace(sc.rig.linear, v_max=np.inf))
    q0 = sc.trajectory(sc.t[0])[0]
    mj = build_rig(sc.arm, rig, g=sc.field.g, q0=q0, timestep=1e-3)
    data = mujoco.MjData(mj.model)
    mujoco.mj_forward(mj.model, data)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(mj.model, data)
    mjc = (time.perf_counter() - t0) / steps
    return batched, reference, mjc, steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a small version (3×3×3 scenarios of 2 s)")
    a = ap.parse_args()
    quick = a.quick
    duration = 2.0 if quick else 20.0
    n = 3 if quick else 10
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        # warm-up: fills numba's on-disk cache in the workers
        _timed_study(_study_file(d, "warm", 2, 1, 1, 0.1), d / "warm", 2)
        wall, rows, ok, work = _timed_study(_study_file(d, "main", n, n, n, duration), d / "main", 2)
        print(f"paper-rig study, {rows} scenarios ({n} δ × {n} reflected masses × {n} bandwidths), {duration:g} s "
              f"each, 1 ms steps, 50 Hz sampled measurement, 2 workers")
        print(f"{'':<34s}{'measured':>14s}{'target':>12s}")
        print(f"{'wall time after compilation':<34s}{wall:>12.2f} s{'< 15 s':>12s}"
              + ("" if quick else ("  within target" if wall < 15 else "  TARGET MISSED")))
        print(f"{'scenarios ok':<34s}{ok:>14d}{rows:>12d}")
        b, r, m, steps = per_step_costs(duration, 8 if quick else 50)
        print(f"\ncost per scenario-step ({steps} steps of 1 ms per scenario), this process, one core")
        print(f"{'batched integrator (RK4)':<34s}{b * 1e6:>11.2f} µs")
        print(f"{'simulate_rig (DOP853, per step)':<34s}{r * 1e6:>11.2f} µs{'':>4s}({r / b:.1f}× the batched)")
        print(f"{'MuJoCo mj_step, RK4 rig model':<34s}{m * 1e6:>11.2f} µs{'':>4s}({m / b:.2f}× the batched; "
              f"target ≥ 10×){'' if m / b >= 10 else '  TARGET MISSED'}")
        print("\nscaling (20 s scenarios unless --quick)")
        print(f"{'scenarios':>10s}{'workers':>9s}{'wall s':>10s}{'s/scenario':>12s}{'chunks':>8s}{'overhead/chunk s':>18s}")
        sizes = (27, 54) if quick else (100, 1000, 10000)
        for N in sizes:
            n1 = 10 if N >= 100 else 3
            n2 = N // (n1 * (10 if N >= 100 else 3))
            for w in (1, 2):
                chunk = max(1, min(64, -(-N // (4 * w))))
                path = _study_file(d, f"s{N}w{w}", n1, n2, 10 if N >= 100 else 3, duration, chunk)
                wall, rows, ok, work = _timed_study(path, d / f"s{N}w{w}", w)
                nch = -(-rows // chunk)
                over = (wall - work / w) / nch
                print(f"{rows:>10d}{w:>9d}{wall:>10.2f}{wall / rows:>12.4f}{nch:>8d}{over:>18.4f}")


if __name__ == "__main__":
    main()
