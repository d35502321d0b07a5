"""Where the rig's parts are: suspension points on the links, the boom, the carriages, the cables.

Used by the coupled run (:mod:`zerog.rig.sim`), the sizing
(:mod:`zerog.rig.sizing`) and the MuJoCo rig (:mod:`zerog.crosscheck.mujoco_rig`),
so that all three put the same parts in the same places:

- the boom turns about joint 1's (vertical) axis through its pivot ``o``
  (joint 1's axis at the base's height); its azimuth is ψ, and the servo law
  is ψ_cmd = q1 + ψ0, ψ0 the world azimuth of frame 1's x axis at q1 = 0;
- e(ψ) = (cos ψ, sin ψ, 0) runs along the boom, f(ψ) = (−sin ψ, cos ψ, 0) across;
- carriage k sits at c_k = o + r_k·e(ψ) + y_k·f(ψ) + H·ẑ, r_k its radius, y_k
  its track's lateral offset (from the suspension, or from its point's position
  at the start), H the pulleys' world height (base height + boom height);
- the carriage command is the radius of its point along the commanded boom,
  r_cmd,k = (p_k,xy − o)·e(ψ_cmd).

Units: SI (m, rad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..arm import Arm
from ..dynamics.rnea import frame_kinematics, pack
from ..kinematics import as_joint_array, frames, joint_axes
from ..fields import Orbit, loads
from .parts import Rig

__all__ = ["RigGeometry", "point_positions", "point_heights", "points_kernel", "points_into"]


@njit(cache=True)
def points_kernel(Q, qd, dh, trig, rev, modified, base, links, points, R, Pf, Z, O, P, V, A, J):
    """Positions, velocities, J̇q̇ and Jacobians of points fixed on links (see points_kin)."""
    n = qd.shape[0]
    points_into(Q, qd, dh, trig, rev, modified, base, links, points, R, Pf, Z, O,
                np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), P, V, A, J)


@njit(cache=True)
def points_into(Q, qd, dh, trig, rev, modified, base, links, points, R, Pf, Z, O, W, AL, VO, AO, P, V, A, J):
    """:func:`points_kernel` with its workspace given (W, AL, VO, AO: (n, 3) each), for kernels that loop.

    Fills P, V, A (m, 3): position, velocity and bias acceleration J̇q̇ of point i (``points[i]`` in the
    frame of link ``links[i]``, 0-based), and J (m, 3, n) its Jacobian, zero beyond its link. Q is (1, n).
    """
    n = qd.shape[0]
    frame_kinematics(Q, 0, dh, trig, rev, modified, base, R, Pf, Z, O)
    w0 = w1 = w2 = 0.0
    l0 = l1 = l2 = 0.0
    v0 = v1 = v2 = 0.0
    a0 = a1 = a2 = 0.0
    p0 = p1 = p2 = 0.0
    for k in range(n):
        r0, r1, r2 = O[k, 0] - p0, O[k, 1] - p1, O[k, 2] - p2
        c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
        v0, v1, v2 = v0 + c0, v1 + c1, v2 + c2
        d0, d1, d2 = l1 * r2 - l2 * r1, l2 * r0 - l0 * r2, l0 * r1 - l1 * r0
        e0, e1, e2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0
        a0, a1, a2 = a0 + d0 + e0, a1 + d1 + e1, a2 + d2 + e2
        z0, z1, z2 = Z[k, 0] * qd[k], Z[k, 1] * qd[k], Z[k, 2] * qd[k]
        x0, x1, x2 = w1 * z2 - w2 * z1, w2 * z0 - w0 * z2, w0 * z1 - w1 * z0
        if rev[k]:
            l0, l1, l2 = l0 + x0, l1 + x1, l2 + x2
            w0, w1, w2 = w0 + z0, w1 + z1, w2 + z2
        else:
            a0, a1, a2 = a0 + 2.0 * x0, a1 + 2.0 * x1, a2 + 2.0 * x2
            v0, v1, v2 = v0 + z0, v1 + z1, v2 + z2
        W[k, 0], W[k, 1], W[k, 2] = w0, w1, w2
        AL[k, 0], AL[k, 1], AL[k, 2] = l0, l1, l2
        VO[k, 0], VO[k, 1], VO[k, 2] = v0, v1, v2
        AO[k, 0], AO[k, 1], AO[k, 2] = a0, a1, a2
        p0, p1, p2 = O[k, 0], O[k, 1], O[k, 2]
    for i in range(links.shape[0]):
        k = links[i]
        pt = points[i]
        for c in range(3):
            P[i, c] = R[k + 1, c, 0] * pt[0] + R[k + 1, c, 1] * pt[1] + R[k + 1, c, 2] * pt[2] + Pf[k + 1, c]
        r0, r1, r2 = P[i, 0] - O[k, 0], P[i, 1] - O[k, 1], P[i, 2] - O[k, 2]
        w0, w1, w2 = W[k, 0], W[k, 1], W[k, 2]
        l0, l1, l2 = AL[k, 0], AL[k, 1], AL[k, 2]
        c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
        V[i, 0], V[i, 1], V[i, 2] = VO[k, 0] + c0, VO[k, 1] + c1, VO[k, 2] + c2
        d0, d1, d2 = l1 * r2 - l2 * r1, l2 * r0 - l0 * r2, l0 * r1 - l1 * r0
        e0, e1, e2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0
        A[i, 0], A[i, 1], A[i, 2] = AO[k, 0] + d0 + e0, AO[k, 1] + d1 + e1, AO[k, 2] + d2 + e2
        for j in range(n):
            if j > k:
                J[i, 0, j] = J[i, 1, j] = J[i, 2, j] = 0.0
            elif rev[j]:
                s0, s1, s2 = P[i, 0] - O[j, 0], P[i, 1] - O[j, 1], P[i, 2] - O[j, 2]
                J[i, 0, j] = Z[j, 1] * s2 - Z[j, 2] * s1
                J[i, 1, j] = Z[j, 2] * s0 - Z[j, 0] * s2
                J[i, 2, j] = Z[j, 0] * s1 - Z[j, 1] * s0
            else:
                J[i, 0, j], J[i, 1, j], J[i, 2, j] = Z[j, 0], Z[j, 1], Z[j, 2]


@njit(cache=True)
def _heights(Q, dh, trig, rev, modified, base, links, points, Z_OUT):
    n = Q.shape[1]
    R, Pf = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3))
    Z, O = np.empty((n, 3)), np.empty((n, 3))
    for b in range(Q.shape[0]):
        frame_kinematics(Q, b, dh, trig, rev, modified, base, R, Pf, Z, O)
        for i in range(links.shape[0]):
            k = links[i]
            Z_OUT[b, i] = R[k + 1, 2, 0] * points[i, 0] + R[k + 1, 2, 1] * points[i, 1] + R[k + 1, 2, 2] * points[i, 2] \
                + Pf[k + 1, 2]


def point_heights(arm: Arm, q, links, points) -> np.ndarray:
    """World heights (K, m) of the points ``points`` (m, 3; link-frame coordinates, m) of links ``links`` at the
    postures q (K, n): the vertical component of :func:`point_positions`, computed sample by sample in numba."""
    pk = pack(arm, loads(arm, Orbit()))
    Q = np.ascontiguousarray(np.atleast_2d(np.asarray(q, dtype=float)))
    out = np.empty((Q.shape[0], len(links)))
    _heights(Q, pk.dh, pk.trig, pk.rev, pk.modified, pk.base, np.asarray(links, dtype=np.int64),
             np.ascontiguousarray(points, dtype=float).reshape(len(links), 3), out)
    return out


def point_positions(arm: Arm, q, links, points) -> np.ndarray:
    """World positions (m, 3) of the points ``points`` (m, 3; link-frame coordinates, m) of links ``links`` at q."""
    F = frames(arm, q)
    return np.array([F[k + 1, :3, :3] @ np.asarray(p, dtype=float) + F[k + 1, :3, 3] for k, p in zip(links, points)])


class RigGeometry:
    """The rig's geometry on one arm, set up for a start posture q0 (which fixes the carriage tracks).

    Attributes
    ----------
    links : (m,) 0-based link index of each suspension, in the rig's order
    points : (m, 3) suspension point of each, in its link's frame, m
    pivot : (2,) world x, y of the boom's axis, m
    psi_offset : ψ0, rad
    top : H, world height of the carriage pulleys, m
    lateral : (m,) y_k, m
    """

    def __init__(self, arm: Arm, rig: Rig, q0):
        rig.check(arm)
        self.arm, self.rig = arm, rig
        n = arm.n
        sus = rig.suspensions
        self.links = np.array([s.link for s in sus], dtype=np.int64)
        self.points = np.array([arm.links[s.link].com if s.point is None else s.point for s in sus], dtype=float)
        zeros = np.zeros(n)
        _, o_axes = joint_axes(arm, zeros)
        self.pivot = o_axes[0, :2].copy()
        x1 = frames(arm, zeros)[1, :3, 0]
        self.psi_offset = math.atan2(x1[1], x1[0])
        self.top = float(np.array(arm.base)[2, 3]) + rig.boom_height
        dh = np.ascontiguousarray(arm.dh())
        self._dh = dh
        self._trig = np.ascontiguousarray(np.stack([np.cos(dh[:, 1]), np.sin(dh[:, 1])], axis=-1))
        self._rev = arm.revolute.astype(np.int8)
        self._modified = arm.convention == "modified"
        self._base = np.ascontiguousarray(np.array(arm.base, dtype=float))
        self._R = np.empty((n + 1, 3, 3))
        self._P = np.empty((n + 1, 3))
        self._Z = np.empty((n, 3))
        self._O = np.empty((n, 3))
        q0 = as_joint_array(arm, q0, "q0").astype(float)
        psi0 = q0[0] + self.psi_offset
        P0 = self.point_positions(q0)
        f0 = np.array([-math.sin(psi0), math.cos(psi0)])
        self.lateral = np.array([(P0[i, :2] - self.pivot) @ f0 if s.lateral_offset is None else float(s.lateral_offset)
                                 for i, s in enumerate(sus)])

    def point_positions(self, q) -> np.ndarray:
        """World positions (m, 3) of the suspension points at posture q."""
        return point_positions(self.arm, q, self.links, self.points)

    def points_kin(self, q, qd):
        """Suspension points: p, v, a_bias (= J̇q̇) (m, 3) and Jacobians (m, 3, n), world axes."""
        m = len(self.links)
        P = np.empty((m, 3))
        V = np.empty((m, 3))
        A = np.empty((m, 3))
        J = np.zeros((m, 3, self.arm.n))
        points_kernel(np.ascontiguousarray(q, dtype=float).reshape(1, -1), np.ascontiguousarray(qd, dtype=float),
                      self._dh, self._trig, self._rev, self._modified, self._base, self.links, self.points,
                      self._R, self._P, self._Z, self._O, P, V, A, J)
        return P, V, A, J

    def commands(self, q_meas, points=None):
        """Servo commands from a (measured) posture: boom angle ψ_cmd (rad), carriage radii r_cmd (m,) in m.

        ``points``: the suspension points at ``q_meas`` (m, 3) when already known.
        """
        psi = q_meas[0] + self.psi_offset
        P = self.point_positions(q_meas) if points is None else points
        e = np.array([math.cos(psi), math.sin(psi)])
        return psi, (P[:, :2] - self.pivot) @ e

    def carriages(self, psi, psid, psidd, r, rd, rdd):
        """World position, velocity, acceleration of each carriage, (m, 3), from the boom and carriage states."""
        c, s = math.cos(psi), math.sin(psi)
        e = np.array([c, s, 0.0])
        f = np.array([-s, c, 0.0])
        y = self.lateral
        pos = r[:, None] * e + y[:, None] * f + np.array([self.pivot[0], self.pivot[1], self.top])
        vel = rd[:, None] * e + (r * psid)[:, None] * f - (y * psid)[:, None] * e
        acc = (rdd[:, None] * e + (2 * rd * psid + r * psidd)[:, None] * f - (r * psid**2)[:, None] * e
               - (y * psidd)[:, None] * e - (y * psid**2)[:, None] * f)
        return pos, vel, acc
