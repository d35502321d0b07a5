"""Rig sizing: what the servos and unloaders must do for a given motion.

Along the reference motion the rig's commands are known in advance: the boom
angle ψ_cmd(t) = q1(t) + ψ0 and each carriage's radius r_cmd,k(t) (the radial
coordinate of its suspension point). A servo must reach their peak speed and
acceleration; and a second-order loop of natural frequency ω, damping ζ
lags a moving command by about

    e(t) ≈ 2ζ·|ẋ_cmd|/ω + |1 − 4ζ²|·|ẍ_cmd|/ω²

(the first two terms of the loop's error series: the error transfer
(s² + 2ζωs)/(s² + 2ζωs + ω²) = 2ζ·s/ω + (1 − 4ζ²)·s²/ω² + O(s³)). A carriage
at (r, y) on the boom (radius, lateral offset) then lags its point by e_r along
the boom, and the boom's lag e_ψ turns it by |y|·e_ψ along and |r|·e_ψ across
the boom, tilting cable k by at most atan(√((e_r + |y|·e_ψ)² + (r·e_ψ)²)/h_k),
h_k the cable's drop. The
smallest common bandwidth that keeps every cable within the allowed angle is
found by bisection on that estimate (verify with :func:`zerog.rig.simulate_rig`).

Unloading accuracy: with vertical cables the residual gravity torque is
−δ × the 1 g holding torque of link and hook; keeping it under a fraction f of
the orbit peak torque of every joint the motion loads by gravity needs
|δ| ≤ min_j f·peak|τ_orbit,j| / max_t |τ_hold,j(t)|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import Arm
from ..dynamics import inverse_dynamics
from ..fields import Orbit
from ..kinematics import com_jacobians
from .geometry import RigGeometry
from .parts import Rig, RigError

__all__ = ["ServoNeed", "Sizing", "size_rig"]


@dataclass(frozen=True)
class ServoNeed:
    name: str  # "rotation" or "linear k"
    unit: str  # "rad" or "m"
    max_speed: float
    max_accel: float


@dataclass(frozen=True)
class Sizing:
    max_cable_angle_deg: float
    damping: float
    bandwidth_hz: float  # the common servo bandwidth the estimate needs
    servos: tuple[ServoNeed, ...]
    max_abs_delta: float  # unloading accuracy |δ| that keeps residual gravity under the fraction
    torque_fraction: float
    limiting_joint: int  # 0-based joint that sets |δ|


def _derivs(x: np.ndarray, t: np.ndarray):
    v = np.gradient(x, t, axis=0, edge_order=2)
    a = np.gradient(v, t, axis=0, edge_order=2)
    return v, a


def size_rig(arm: Arm, rig: Rig, trajectory, t, *, max_cable_angle_deg: float, g: float,
             torque_fraction: float = 0.01, damping: float | None = None) -> Sizing:
    """Servo bandwidth, speed and acceleration, and unloading accuracy, for ``trajectory`` at times t.

    Parameters
    ----------
    max_cable_angle_deg : the largest cable angle from vertical allowed, degrees (> 0, < 90)
    g : gravity, m/s² (no default: the scenario field's g)
    torque_fraction : residual gravity allowed, as a fraction of each joint's orbit peak torque
    damping : ζ of the servo loops (default: the rig's rotation servo's)
    """
    if not 0 < max_cable_angle_deg < 90:
        raise RigError(f"max cable angle = {max_cable_angle_deg!r}°; expected a number > 0 and < 90")
    if not 0 < torque_fraction:
        raise RigError(f"torque fraction = {torque_fraction!r}; expected a number > 0")
    t = np.asarray(t, dtype=float)
    if t.size < 5:
        raise RigError("sizing needs at least 5 samples of the motion")
    zeta = rig.rotation.damping if damping is None else float(damping)
    q, qd, qdd = trajectory(t)
    geo = RigGeometry(arm, rig, q[0])
    cmds = [geo.commands(qi) for qi in q]
    psi = np.array([c[0] for c in cmds])
    r = np.array([c[1] for c in cmds])  # (K, m)
    psid, psidd = _derivs(psi, t)
    rd, rdd = _derivs(r, t)
    pts = np.array([geo.point_positions(qi) for qi in q])  # (K, m, 3)
    lateral = geo.lateral
    drop = geo.top - pts[:, :, 2]
    if np.any(drop <= 0):
        raise RigError(f"a suspension point rises to the boom (height {rig.boom_height} m); raise boom_height")
    limit = math.tan(math.radians(max_cable_angle_deg))

    def worst_tan(omega):
        c2 = abs(1.0 - 4.0 * zeta**2)
        e_psi = 2 * zeta * np.abs(psid) / omega + c2 * np.abs(psidd) / omega**2
        e_r = 2 * zeta * np.abs(rd) / omega + c2 * np.abs(rdd) / omega**2
        # the boom's lag turns the carriage (r, y) about the axis: a displacement |y|·e_ψ along the
        # boom (which may add to the radial lag) and |r|·e_ψ across it
        e = np.hypot(e_r + np.abs(lateral) * e_psi[:, None], np.abs(r) * e_psi[:, None])
        return float(np.max(e / drop))

    lo, hi = 1e-3, 1.0
    while worst_tan(hi) > limit:
        hi *= 2.0
        if hi > 1e7:
            raise RigError("no servo bandwidth below 1e7 rad/s keeps the cables within the angle")
    for _ in range(80):
        mid = math.sqrt(lo * hi)
        if worst_tan(mid) > limit:
            lo = mid
        else:
            hi = mid
    needs = [ServoNeed("rotation", "rad", float(np.max(np.abs(psid))), float(np.max(np.abs(psidd))))]
    for i, s in enumerate(rig.suspensions):
        needs.append(ServoNeed(f"linear {s.link + 1}", "m", float(np.max(np.abs(rd[:, i]))), float(np.max(np.abs(rdd[:, i])))))

    # unloading accuracy
    tau_orbit = inverse_dynamics(arm, Orbit(), q, qd, qdd)
    masses = arm.masses.copy()
    for s in rig.suspensions:
        masses[s.link] += s.hook_mass
    Jz = com_jacobians(arm, q)[..., :, 2, :]  # (K, n, n): d z_ck / dq
    hold = np.einsum("k,tkj->tj", masses * g, Jz)
    best, joint = math.inf, -1
    for j in range(arm.n):
        h = np.max(np.abs(hold[:, j]))
        if h <= 1e-12 * max(1.0, np.max(np.abs(hold))):
            continue
        d = torque_fraction * np.max(np.abs(tau_orbit[:, j])) / h
        if d < best:
            best, joint = d, j
    return Sizing(max_cable_angle_deg, zeta, hi / (2 * math.pi), tuple(needs), best, torque_fraction, joint)
