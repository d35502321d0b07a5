"""What a scenario will cost to run, estimated before anything is computed, and the documented limits.

``zerog check`` and ``zerog run`` refuse (exit 2, naming the key to change) a
scenario whose estimate passes a limit, unless ``--allow-large`` is given.
The estimates follow how ``zerog run`` computes (:mod:`zerog.job`):

- every output series holds one row per sample: memory ≈ K·(20·n·f + 100)·8
  bytes for K samples, n joints and f fields computed (the test field, each
  comparison, MuJoCo's): torques, parts, states, figures (measured: 2.4 GB
  resident for the paper scenario at K = 10⁶);
- MuJoCo's forward check steps at 5 ms over the motion: duration / 5e-3 steps,
  each storing 2n + 1 numbers;
- zerog's forward check (solve_ivp, rtol 1e-12) and the coupled rig run
  integrate over the whole duration; the rig's sampled loop restarts the
  integrator at every sample instant (duration × rate_hz intervals), and its
  servos need steps of a fraction of their period (duration × bandwidth);
- the symbolic Lagrange derivation grows steeply with the joint count (the
  paper's 3 joints take seconds, 6 minutes; 12 did not finish in 150 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .reader import _Reader

__all__ = ["Estimate", "estimate", "check_limits", "LIMITS"]

#: The documented limits (README "Limits"); ``--allow-large`` lifts them.
LIMITS = {
    "samples": 200_001,  # sample times: each is a row of every series, figure and MuJoCo call
    "memory_bytes": 2 * 1024**3,  # output series in memory
    "mujoco_steps": 2_000_000,  # MuJoCo forward-check steps (5 ms each: 10^4 s of motion)
    "forward_seconds": 1e4,  # simulated seconds of motion for the forward checks and the rig run
    "rig_intervals": 20_000,  # sample intervals of the rig's measure → command loop (paper-rig: 1000)
    "rig_servo_periods": 5_000,  # servo periods the coupled rig run resolves (paper-rig: 60)
    "lagrange_joints": 6,  # joints the symbolic Lagrange derivation is run for
}

_MJ_STEP = 5e-3


@dataclass(frozen=True)
class Estimate:
    """What running a scenario costs: samples, memory (bytes), forward-check steps, rig intervals, joints."""

    samples: int
    memory_bytes: float
    duration_s: float
    mujoco_steps: float
    rig_intervals: float
    rig_servo_periods: float
    joints: int
    method: str


def estimate(sc, *, crosscheck: bool | None = None) -> Estimate:
    """The :class:`Estimate` of ``zerog run`` on scenario ``sc`` (cross-check as the scenario says unless given)."""
    crosscheck = sc.crosscheck if crosscheck is None else crosscheck
    K, n = int(sc.t.size), sc.arm.n
    duration = float(sc.t[-1] - sc.t[0])
    fields = 1 + len(sc.compare) + (1 if crosscheck else 0)
    memory = K * (20 * n * fields + 100) * 8.0  # measured: 2.4 GB at K = 10⁶, n = 3, 4 fields
    mj_steps = duration / _MJ_STEP if crosscheck else 0.0
    intervals = periods = 0.0
    if sc.rig is not None:
        rig = sc.rig
        if rig.measurement.rate_hz is not None and not rig.ideal:
            intervals = duration * rig.measurement.rate_hz
        periods = duration * max(rig.rotation.bandwidth_hz, rig.linear.bandwidth_hz)
        memory += K * (12 * n + 10 * len(rig.suspensions)) * 8.0
    return Estimate(K, memory, duration, mj_steps, intervals, periods, n, sc.method)


def _gib(x: float) -> str:
    return f"{x / 1024**3:.3g} GiB"


def check_limits(sc, *, crosscheck: bool | None = None, allow_large: bool = False) -> Estimate:
    """Raise :class:`~zerog.errors.ScenarioError` at the key to change if ``sc`` would pass a limit of :data:`LIMITS`.

    ``allow_large`` skips the refusal (the estimate is still returned).
    """
    e = estimate(sc, crosscheck=crosscheck)
    if allow_large:
        return e
    r = _Reader(sc.source, sc.lines)
    over = " (or --allow-large to run it anyway)"
    dur = "trajectory.duration" if "trajectory.duration" in sc.lines else "trajectory"
    if sc.method == "lagrange" and e.joints > LIMITS["lagrange_joints"]:
        raise r.err("run.method", f'"lagrange" on {e.joints} joints: the symbolic derivation grows steeply with the '
                                  f"joint count (beyond {LIMITS['lagrange_joints']} joints it runs for minutes to "
                                  f'hours); expected method = "rnea" (the same dynamics, numerically){over}')
    if e.samples > LIMITS["samples"]:
        raise r.err("trajectory.samples", f"{e.samples} samples: every one is a row of each series, a point of each "
                                          f"figure and a MuJoCo call; expected at most {LIMITS['samples']}{over}")
    if e.memory_bytes > LIMITS["memory_bytes"]:
        raise r.err("trajectory.samples", f"{e.samples} samples of {e.joints} joints hold about "
                                          f"{_gib(e.memory_bytes)} of output series; expected at most "
                                          f"{_gib(LIMITS['memory_bytes'])} (fewer samples){over}")
    if e.duration_s > LIMITS["forward_seconds"]:
        raise r.err(dur, f"a motion of {e.duration_s:g} s: the forward checks and the rig run integrate all of it "
                         f"(MuJoCo alone {e.mujoco_steps:.3g} steps); expected at most "
                         f"{LIMITS['forward_seconds']:g} s (a shorter trajectory.duration){over}")
    if e.mujoco_steps > LIMITS["mujoco_steps"]:  # pragma: no cover - implied by forward_seconds at 5 ms
        raise r.err(dur, f"needs {e.mujoco_steps:.3g} MuJoCo steps; expected at most {LIMITS['mujoco_steps']:g}{over}")
    if e.rig_intervals > LIMITS["rig_intervals"]:
        key = "rig.measurement.rate_hz"
        raise r.err(key, f"{sc.rig.measurement.rate_hz:g} Hz over {e.duration_s:g} s: {e.rig_intervals:.3g} sample "
                         f"intervals of the measure → command loop, each a restart of the integrator; expected at "
                         f"most {LIMITS['rig_intervals']:g} (a lower rate or a shorter motion){over}")
    if e.rig_servo_periods > LIMITS["rig_servo_periods"]:
        key = ("rig.rotation.bandwidth_hz" if sc.rig.rotation.bandwidth_hz >= sc.rig.linear.bandwidth_hz
               else "rig.linear.bandwidth_hz")
        raise r.err(key, f"{e.rig_servo_periods:.3g} servo periods over {e.duration_s:g} s for the coupled run to "
                         f"resolve; expected at most {LIMITS['rig_servo_periods']:g} (a lower bandwidth, "
                         f"rig.ideal = true, or a shorter motion){over}")
    if not math.isfinite(e.memory_bytes):  # pragma: no cover - every input is bounded
        raise r.err("trajectory", f"cannot estimate its cost; expected a bounded scenario{over}")
    return e
