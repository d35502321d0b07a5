"""What the rig check against MuJoCo is judged by: its stated tolerances and the torque scale.

Apart from :mod:`zerog.crosscheck.mujoco_rig` (which builds and runs the MuJoCo rig) so that the reports
(:mod:`zerog.report.rig`) can state the check without importing the engine or the rig simulation.
"""

from __future__ import annotations

import numpy as np

from ..arm import Arm
from ..compare import TORQUE_FLOOR
from ..dynamics.rnea import pack, rnea
from ..fields import Offload, loads
from ..rig.parts import Rig

__all__ = ["TOLERANCES", "TOLERANCE_BASIS", "torque_scale"]

#: Stated agreement of a rig run with MuJoCo's: the largest torque difference relative to each joint's torque
#: scale (:func:`torque_scale`: the larger of its peak torque and the peak 1 g torque of the same motion), and
#: the largest cable-angle difference (rad). Beyond either, the cross-check fails. Measured to hold relative to
#: each joint's own peak (the stricter figure) against a reference at rtol 1e-12: see :data:`TOLERANCE_BASIS`.
TOLERANCES = {"torque_rel": 1e-6, "cable_angle_rad": 1e-6}
#: What :data:`TOLERANCES` was measured on (written beside it in summary.json).
TOLERANCE_BASIS = (
    "measured with MuJoCo 4.2 (RK4 0.5 ms) against zerog.rig.simulate_rig(rtol=atol=1e-12), relative to each "
    "joint's own peak torque: the shipped paper-rig (20 s) 9.9e-8, 1.0e-8, 6.3e-9; a seeded family of 20 rigs "
    "(tests/test_rig_family.py: saturating servos, speed limits, latency, noise, both unloaders) at most 4.5e-7, "
    "cable angles within 1.4e-8 rad; "
    "user arms of 4 and 5 joints with trapezoidal, quintic and minimum-jerk motions pass; "
    "simulate_rig's default rtol 1e-10 is within 8.9e-9 of peak of the 1e-12 run on the paper-rig")


def torque_scale(arm: Arm, rig: Rig, q, qd, qdd, tau, *, g: float) -> np.ndarray:
    """The physical scale a rig run's torque difference is judged against, per joint (n,), N·m (N prismatic).

    scale_j = max(peak_t |τ_j|, peak_t |τ_1g,j|, ``zerog.compare.TORQUE_FLOOR``): the joint's own peak torque
    on the rig, or the torque the same motion needs in 1 g with the hooks and no cables,
    τ_1g = M(q)·q̈ + h(q, q̇) + G(q) of arm plus hooks, whichever is larger. Why: the rig torque is what
    remains of loads that cancel (gravity against the cables' static tension, to δ), and an engine's error,
    like a model error of a given relative size, is a fraction of those loads, not of the remainder. A
    joint the rig offloads almost exactly (a small peak, e.g. 3 mN·m of a wrist) is then judged on the loads
    its engines did compute, and a joint whose own peak is the larger keeps its peak.

    q, qd, qdd, tau : (K, n) the motion run and its joint torques; g : gravity, m/s².
    """
    n = arm.n
    hooks, pts = [0.0] * n, [None] * n
    for sp in rig.suspensions:
        hooks[sp.link] = sp.hook_mass
        pts[sp.link] = tuple(arm.links[sp.link].com if sp.point is None else sp.point)
    field = Offload(added_mass=tuple(hooks), unloading_error=0.0, g=g, suspended=tuple(sp.link for sp in rig.suspensions),
                    points=tuple(pts))
    one_g = rnea(arm, pack(arm, loads(arm, field)), np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float),
                 lift=False)
    return np.maximum.reduce([np.max(np.abs(np.asarray(tau, float)), axis=0), np.max(np.abs(one_g), axis=0),
                              np.full(n, TORQUE_FLOOR)])
