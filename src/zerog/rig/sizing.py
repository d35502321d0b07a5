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
−δ × the 1 g holding torque of the suspended links and their hooks (offloading to a
target gravity g_t, of their target load (m + hook)·g − m·g_t, against the target's
peak torques); keeping it
under a fraction f of the orbit peak torque of every joint the motion loads by
gravity needs |δ| ≤ min_j f·peak|τ_orbit,j| / max_t |τ_hold,j(t)|. A link no
cable holds keeps its full weight: the gravity torque it puts on a joint is not
scaled by any δ, so it is reported (:attr:`Sizing.unloaded`) and the joints it
loads beyond the fraction are left out of the δ bound (no δ fixes them).

Measurement noise: the sizing works from the noise-free commands. A noisy
sampled measurement (σ per sample) makes each command jump at every sample by
the difference of two draws; a second-order servo answers a step Δ with an
initial acceleration ω²·Δ, so the run's servo accelerations reach about
ω²·3·√2·σ_cmd (3σ; σ_cmd = σ·|∂cmd/∂q| at the start), up to a_max
(:attr:`ServoNeed.noise_accel`): far above the motion's own for a fine sample
rate, and not something a slower servo would have to follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import Arm
from ..dynamics import inverse_dynamics
from ..fields import target_field, target_gravity
from ..kinematics import com_jacobians
from ..errors import ScenarioError
from .geometry import RigGeometry
from .parts import Rig, RigError

__all__ = ["ServoNeed", "Sizing", "Unloaded", "size_rig", "size_scenario"]


@dataclass(frozen=True)
class ServoNeed:
    name: str  # "rotation" or "linear k" (k: the 1-based link number)
    unit: str  # "rad" or "m"
    max_speed: float
    max_accel: float  # of the noise-free commands
    noise_accel: float = 0.0  # about what the measurement noise adds (ω²·3√2·σ_cmd, up to a_max); 0 without noise


@dataclass(frozen=True)
class Unloaded:
    """Gravity a link that no cable holds puts on a joint: no δ scales it."""

    joint: int  # 0-based joint
    link: int  # 0-based link
    peak_torque: float  # max_t |m·g·∂z_c/∂q_j|, N·m (N)
    fraction_of_orbit_peak: float  # peak_torque / the joint's orbit peak torque (inf for a joint idle in orbit)


@dataclass(frozen=True)
class Sizing:
    max_cable_angle_deg: float
    damping: float
    bandwidth_hz: float  # the common servo bandwidth the estimate needs
    servos: tuple[ServoNeed, ...]
    max_abs_delta: float  # unloading accuracy |δ| that keeps residual gravity under the fraction
    torque_fraction: float
    limiting_joint: int  # 0-based joint that sets |δ| (−1: no joint carries suspended weight)
    unloaded: tuple[Unloaded, ...] = ()  # gravity of unsuspended links, per (joint, link) that carries any
    unfixable_joints: tuple[int, ...] = ()  # 0-based joints whose unloaded gravity alone passes the fraction

    def messages(self, arm: Arm) -> list[str]:
        """Sentences for the engineer (1-based joint and link numbers)."""
        out = []
        for u in self.unloaded:
            lk = arm.links[u.link]
            bad = u.joint in self.unfixable_joints
            out.append(f"joint {u.joint + 1} carries up to {u.peak_torque:.3g} N·m of gravity from link {u.link + 1}"
                       f"{f' ({lk.name})' if lk.name else ''}, which no cable holds"
                       + (f" ({u.fraction_of_orbit_peak:.3g}× its orbit peak torque, above the "
                          f"{self.torque_fraction:g} allowed): no unloading accuracy δ fixes that; suspend link "
                          f"{u.link + 1}" if bad else ""))
        return out


def _derivs(x: np.ndarray, t: np.ndarray):
    v = np.gradient(x, t, axis=0, edge_order=2)
    a = np.gradient(v, t, axis=0, edge_order=2)
    return v, a


def size_rig(arm: Arm, rig: Rig, trajectory, t, *, max_cable_angle_deg: float, g: float,
             torque_fraction: float = 0.01, damping: float | None = None, target_g: float = 0.0) -> Sizing:
    """Servo bandwidth, speed and acceleration, and unloading accuracy, for ``trajectory`` at times t.

    Parameters
    ----------
    max_cable_angle_deg : the largest cable angle from vertical allowed, degrees (> 0, < 90)
    g : gravity, m/s² (no default: the scenario field's g)
    torque_fraction : residual gravity allowed, as a fraction of each joint's orbit peak torque
    damping : ζ of the servo loops (default: the rig's rotation servo's)
    target_g : the gravity the rig offloads to, m/s² (0: orbit). The residual gravity is then −δ × the
        holding torque of the target load, (m + hook)·g − m·g_t per suspended link, against a fraction of
        each joint's peak torque in the target environment; a link no cable holds keeps g − g_t too much.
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
    meas = rig.measurement
    sigma = meas.noise_rad if meas.rate_hz is not None else 0.0
    # noise of each command per sample: σ·|∂cmd/∂q| at the start (finite differences of the command law)
    dcmd = np.zeros((1 + len(rig.suspensions), arm.n))
    if sigma > 0:
        base = np.concatenate([[psi[0]], r[0]])
        for j in range(arm.n):
            dq = np.zeros(arm.n)
            dq[j] = 1e-6
            p1, r1 = geo.commands(q[0] + dq)
            dcmd[:, j] = (np.concatenate([[p1], r1]) - base) / 1e-6
    sig_cmd = sigma * np.linalg.norm(dcmd, axis=1)
    servos = [rig.rotation] + [rig.linear] * len(rig.suspensions)
    noise_acc = [min(sv.omega**2 * 3.0 * math.sqrt(2.0) * sc, sv.a_max) for sv, sc in zip(servos, sig_cmd)]
    needs = [ServoNeed("rotation", "rad", float(np.max(np.abs(psid))), float(np.max(np.abs(psidd))), noise_acc[0])]
    for i, s in enumerate(rig.suspensions):
        needs.append(ServoNeed(f"linear {s.link + 1}", "m", float(np.max(np.abs(rd[:, i]))),
                               float(np.max(np.abs(rdd[:, i]))), noise_acc[1 + i]))

    # unloading accuracy: the suspended links (and hooks) hold under δ; the others keep their whole weight
    tau_orbit = inverse_dynamics(arm, target_field(target_g), q, qd, qdd)  # orbit, or the target's
    peak_orbit = np.max(np.abs(tau_orbit), axis=0)
    suspended = {s.link for s in rig.suspensions}
    Jz = com_jacobians(arm, q)[..., :, 2, :]  # (K, n links, n joints): d z_ck / dq
    masses = np.zeros(arm.n)
    free = arm.masses.astype(float).copy()
    for s in rig.suspensions:
        masses[s.link] = arm.links[s.link].mass + s.hook_mass
        free[s.link] = 0.0
    g_t = target_gravity(target_g)
    target_load = masses * g - np.where(masses > 0, arm.masses, 0.0) * g_t  # N: what each cable must carry
    hold = np.einsum("k,tkj->tj", target_load, Jz)
    excess = g - g_t  # a link no cable holds weighs this much more than in the target
    per_link = np.abs(free[None, :, None] * excess * Jz).max(axis=0)  # (n links, n joints)
    scale = max(1.0, float(np.max(np.abs(np.einsum("k,tkj->tj", arm.masses * g, Jz)))))
    unloaded, unfixable = [], set()
    for k in range(arm.n):
        if k in suspended:
            continue
        for j in range(arm.n):
            pk = float(per_link[k, j])
            if pk <= 1e-12 * scale:
                continue
            frac = pk / peak_orbit[j] if peak_orbit[j] > 0 else math.inf
            unloaded.append(Unloaded(j, k, pk, frac))
    free_hold = np.einsum("k,tkj->tj", free * excess, Jz)
    for j in range(arm.n):
        if np.max(np.abs(free_hold[:, j])) > torque_fraction * peak_orbit[j] + 1e-12 * scale:
            unfixable.add(j)
    best, joint = math.inf, -1
    for j in range(arm.n):
        if j in unfixable:
            continue
        h = np.max(np.abs(hold[:, j]))
        if h <= 1e-12 * max(1.0, np.max(np.abs(hold))):
            continue
        d = torque_fraction * peak_orbit[j] / h
        if d < best:
            best, joint = d, j
    return Sizing(max_cable_angle_deg, zeta, hi / (2 * math.pi), tuple(needs), best, torque_fraction, joint,
                  tuple(unloaded), tuple(sorted(unfixable)))


def size_scenario(sc, *, max_cable_angle_deg: float, torque_fraction: float) -> "Sizing":
    """:func:`size_rig` for a scenario (``zerog rig size``): its ``[rig]``, or, without one, the paper's rig on its
    arm (:meth:`zerog.rig.Rig.paper`: links 2..n on balance beams), against the scenario's own gravity.

    Raises
    ------
    ScenarioError
        The scenario's field has no gravity (an orbit): a gravity-offload rig is sized against gravity.
    """
    rig = sc.rig or Rig.paper(sc.arm)
    g = sc.field.g  # the scenario's own gravity, never a default
    if not g > 0:
        raise ScenarioError(f"{sc.source}: the scenario's field has g = {g:g} m/s² ({type(sc.field).__name__}); a "
                            "gravity-offload rig is sized against gravity: expected a scenario with a ground or "
                            "offload field and g > 0", file=str(sc.source))
    return size_rig(sc.arm, rig, sc.trajectory, sc.t, max_cable_angle_deg=max_cable_angle_deg, g=g,
                    torque_fraction=torque_fraction, target_g=sc.target_g)

