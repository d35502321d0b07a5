"""A scenario's motion on a free-floating spacecraft: what the base, the end effector and the torques do.

:func:`run` takes the arm, the spacecraft (:class:`zerog.spacecraft.Spacecraft`) and the planned joint motion,
and returns, at the scenario's sample times (frames and conventions of :mod:`zerog.spacecraft`: body pose
scalar-first quaternion body → world, twist (v_o world, ω body)):

1. the base's motion while the joints follow the plan, from momentum conservation (zero momentum at the start;
   RK4 at a step that splits the samples' spacing into whole steps), and the joint torques of the free-floating
   arm along it (:func:`zerog.spacecraft.free_floating_response`) and the reaction wrench on the base;
2. the evidence, from a second, independent use of the dynamics: a torque-driven forward run (RK4, the
   free-floating torques held over each step) from the same start, whose linear and angular momentum
   (about the system's centre of mass, world axes) must stay at zero, relative to the momentum the
   spacecraft itself carries, and whose kinetic energy must grow by the work of the joint torques. With a
   torque held over a step the work over that step is exactly τ_k·(q_(k+1) − q_k), so the energy balance
   measures the integration alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import spacecraft as S
from .arm import Arm
from .kinematics import fk

__all__ = ["FloatingOrbit", "run", "summary", "TOLERANCES"]

#: The stated tolerances of the free-floating run's evidence (relative; see the module's docstring).
TOLERANCES = {"momentum_linear": 1e-10, "momentum_angular": 1e-10, "energy_balance": 1e-8}


@dataclass(frozen=True, eq=False)
class FloatingOrbit:
    """The free-floating run at the scenario's K sample times (SI; frames of :mod:`zerog.spacecraft`)."""

    t: np.ndarray  # (K,) s
    pose: np.ndarray  # (K, 7) base pose: body origin world m, quaternion (w, x, y, z) body → world
    twist: np.ndarray  # (K, 6) v_o world m/s, ω body rad/s
    attitude_deg: np.ndarray  # (K,) rotation of the base from its start, degrees
    translation_m: np.ndarray  # (K,) distance of the body origin from its start, m
    com_drift_m: float  # largest distance of the system's centre of mass from its start, m (0 in theory)
    ee_free: np.ndarray  # (K, 3) end-effector position, world, m
    ee_fixed: np.ndarray  # (K, 3) the fixed-base arm's end-effector path, world, m
    tau: np.ndarray  # (K, n) free-floating joint torques, N·m (N)
    reaction_force: np.ndarray  # (K, 3) the arm's force on the spacecraft, body axes, N
    reaction_torque: np.ndarray  # (K, 3) its moment about the spacecraft's centre of mass, body axes, N·m
    step_s: float
    momentum_linear_rel: float  # max |P(t) − P(0)| / peak |m_b·v_c| of the forward run
    momentum_angular_rel: float  # max |L(t) − L(0)| / the spacecraft's peak angular momentum about the system CoM
    energy_balance_rel: float  # max |T(t) − T(0) − W(t)| / peak T of the forward run
    forward_joint_deviation: float  # max |q_forward − q_planned|, rad (m)
    min_pivot: float


def _angle(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    w = np.sum(qa * qb, axis=-1)
    v = qa[..., :1] * qb[..., 1:] - qb[..., :1] * qa[..., 1:] - np.cross(qa[..., 1:], qb[..., 1:])
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def run(arm: Arm, sc: S.Spacecraft, trajectory, t: np.ndarray, step: float, *, evidence: bool = True) -> FloatingOrbit:
    """The free-floating run of ``trajectory`` at the evenly spaced sample times ``t`` (K,), RK4 at ≤ ``step`` s.

    ``evidence=False`` skips the torque-driven forward run (2. of the module's docstring; a study's rows): its
    momentum, energy and joint-deviation figures are then NaN."""
    t = np.asarray(t, dtype=float)
    t0 = float(t[0])
    K = t.size
    spacing = (float(t[-1]) - t0) / (K - 1)
    m = max(1, math.ceil(spacing / step - 1e-9))
    dt = spacing / m

    def shifted(tt):
        return trajectory(np.asarray(tt) + t0)

    pr = S.prescribed_run(arm, sc, shifted, float(t[-1]) - t0, dt)
    qdd_f = shifted(pr.t)[2]
    acc_f, tau_f = S.free_floating_response(arm, sc, pr.pose, pr.twist, pr.q, pr.qd, qdd_f)
    idx = np.arange(K) * m
    pose, twist = pr.pose[idx], pr.twist[idx]
    q, qd, qdd = pr.q[idx], pr.qd[idx], qdd_f[idx]
    F, N = S.reaction_wrench(arm, sc, pose, twist, q, qd, acc_f[idx], qdd)
    ee_free = S.end_effector(arm, sc, pose, q)[:, :3, 3]
    ee_fixed = fk(arm, q)[:, :3, 3]
    com = S.system_com(arm, sc, pose, q)

    pose_att = np.degrees(_angle(pose[:, 3:], pose[:1, 3:]))
    if not evidence:
        nan = float("nan")
        return FloatingOrbit(
            t=t, pose=pose, twist=twist, attitude_deg=pose_att, translation_m=np.linalg.norm(pose[:, :3] - pose[0, :3], axis=1),
            com_drift_m=float(np.max(np.linalg.norm(com - com[0], axis=1))), ee_free=ee_free, ee_fixed=ee_fixed,
            tau=tau_f[idx], reaction_force=F, reaction_torque=N, step_s=dt, momentum_linear_rel=nan,
            momentum_angular_rel=nan, energy_balance_rel=nan, forward_joint_deviation=nan, min_pivot=pr.min_pivot)
    # evidence: the torque-driven forward run under the free-floating torques
    fw = S.forward_run(arm, sc, tau_f[:-1], dt, pose0=pr.pose[0], twist0=pr.twist[0], q0=pr.q[0], qd0=pr.qd[0])
    fp, ft, fq, fqd = fw.pose[idx], fw.twist[idx], fw.q[idx], fw.qd[idx]
    P, L = S.momentum(arm, sc, fp, ft, fq, fqd)
    R = S.quat_to_matrix(fp[:, 3:])
    c_b = np.array(sc.com)
    cb = fp[:, :3] + np.einsum("kij,j->ki", R, c_b)
    vcb = ft[:, :3] + np.einsum("kij,kj->ki", R, np.cross(ft[:, 3:], c_b))
    csys = S.system_com(arm, sc, fp, fq)
    scale_P = float(np.max(sc.mass * np.linalg.norm(vcb, axis=1)))
    Lb = np.einsum("kij,jl,kl->ki", R, np.array(sc.inertia), ft[:, 3:]) + sc.mass * np.cross(cb - csys, vcb)
    scale_L = float(np.max(np.linalg.norm(Lb, axis=1)))
    lin = float(np.max(np.linalg.norm(P - P[0], axis=1)) / scale_P) if scale_P > 0 else 0.0
    ang = float(np.max(np.linalg.norm(L - L[0], axis=1)) / scale_L) if scale_L > 0 else 0.0
    H = S.mass_matrix(arm, sc, fw.pose, fw.q)
    nu = np.concatenate([fw.twist, fw.qd], 1)
    T = 0.5 * np.einsum("ki,kij,kj->k", nu, H, nu)
    W = np.concatenate([[0.0], np.cumsum(np.einsum("ki,ki->k", tau_f[:-1], np.diff(fw.q, axis=0)))])
    peak_T = float(np.max(np.abs(T)))
    energy = float(np.max(np.abs(T - T[0] - W)) / peak_T) if peak_T > 0 else 0.0
    return FloatingOrbit(
        t=t, pose=pose, twist=twist, attitude_deg=pose_att,
        translation_m=np.linalg.norm(pose[:, :3] - pose[0, :3], axis=1),
        com_drift_m=float(np.max(np.linalg.norm(com - com[0], axis=1))), ee_free=ee_free, ee_fixed=ee_fixed,
        tau=tau_f[idx], reaction_force=F, reaction_torque=N, step_s=dt, momentum_linear_rel=lin,
        momentum_angular_rel=ang, energy_balance_rel=energy,
        forward_joint_deviation=float(np.max(np.abs(fw.q - pr.q))), min_pivot=min(pr.min_pivot, fw.min_pivot))


def summary(fo: FloatingOrbit, tau_fixed: np.ndarray, tau_ground: np.ndarray | None, sc: S.Spacecraft) -> dict:
    """The ``free_floating`` section of summary.json (SI, with the units in the key names)."""
    lst = lambda a: [float(x) for x in np.asarray(a).ravel()]  # noqa: E731
    ee_dev = np.linalg.norm(fo.ee_free - fo.ee_fixed, axis=1)
    out = {
        "spacecraft": {"mass_kg": sc.mass, "inertia_kgm2": [list(r) for r in sc.inertia], "com_m": list(sc.com),
                       "mount": [list(r) for r in sc.mount]},
        "frames": "pose: body origin in the world + unit quaternion (w, x, y, z) scalar first, body → world; "
                  "twist: origin velocity world axes, angular velocity body axes; reaction wrench: the arm's "
                  "force on the spacecraft and its moment about the spacecraft's centre of mass, body axes",
        "rk4_step_s": fo.step_s,
        "attitude_drift_deg": float(fo.attitude_deg[-1]),
        "max_attitude_drift_deg": float(np.max(fo.attitude_deg)),
        "base_translation_mm": float(1e3 * fo.translation_m[-1]),
        "max_base_translation_mm": float(1e3 * np.max(fo.translation_m)),
        "system_com_drift_mm": 1e3 * fo.com_drift_m,
        "ee_deviation_from_fixed_base_mm": float(1e3 * ee_dev[-1]),
        "max_ee_deviation_from_fixed_base_mm": float(1e3 * np.max(ee_dev)),
        "peak_reaction_force_N": float(np.max(np.linalg.norm(fo.reaction_force, axis=1))),
        "peak_reaction_torque_Nm": float(np.max(np.linalg.norm(fo.reaction_torque, axis=1))),
        "peak_torque_Nm": {"fixed_base_orbit": lst(np.max(np.abs(tau_fixed), axis=0)),
                           "free_floating_orbit": lst(np.max(np.abs(fo.tau), axis=0))},
        "max_abs_diff_free_floating_vs_fixed_Nm": lst(np.max(np.abs(fo.tau - tau_fixed), axis=0)),
        "evidence": {
            "forward_run": "RK4 under the free-floating torques held over each step, from the same start",
            "momentum_linear_rel_error": [fo.momentum_linear_rel],
            "momentum_angular_rel_error": [fo.momentum_angular_rel],
            "energy_balance_rel_error": [fo.energy_balance_rel],
            "relative_to": "momentum: the spacecraft's own peak momentum (|m_b·v_c|; |I_b·ω + m_b·(c_b − c)×v_c|); "
                           "energy: the peak kinetic energy",
            "forward_max_joint_deviation_rad": fo.forward_joint_deviation,
            "tolerance": dict(TOLERANCES),
        },
    }
    if tau_ground is not None:
        out["peak_torque_Nm"]["ground_test"] = lst(np.max(np.abs(tau_ground), axis=0))
    return out
