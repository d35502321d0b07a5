"""World kinematics of the suspension points of one structure, as nodes of the Newton–Euler program.

For an offload field each suspended link k carries one point p_k (its own
point or its centre of mass, in the joint frame B_k of
:mod:`zerog.dynamics._ne_model`). A rig needs, per point and per sample, in
world coordinates: its position P, velocity V, bias acceleration A = J̇ q̇
(the acceleration at q̈ = 0, no gravity) and Jacobian J (3 × n, zero beyond
its link). Built from the same joint transforms as the dynamics (every
constant twist, offset and the base folded), so the operation count grows
linearly with the joints:

    R_k = R_(k−1) · Rx(α′) Rz(φ_k),   o_k = o_(k−1) + R_(k−1) P_k   (R_(−1), o_(−1): the base)
    z_k = R_k ẑ;  P = R_k p_k + o_k;  J_j = z_j × (P − o_j) (revolute) or z_j (prismatic), j ≤ k

and the velocity and J̇ q̇ of the origins o_k propagate as in a rigid chain
(ω_k = ω_(k−1) + z_k q̇_k for revolute joints; a prismatic joint adds z_k q̇_k
to the velocity and 2 ω × z_k q̇_k to the acceleration):

    v_k = v_(k−1) + ω_(k−1) × r,  a_k = a_(k−1) + α_(k−1) × r + ω_(k−1) × (ω_(k−1) × r),  r = o_k − o_(k−1)
    α_k = α_(k−1) + ω_(k−1) × z_k q̇_k (revolute)

with the point's velocity and acceleration transported from o_k the same way.
"""

from __future__ import annotations

from ._ne_model import NEModel, _snap

__all__ = ["point_outputs"]


def point_outputs(mdl: NEModel) -> list:
    """Values, per suspended link in increasing link order: P (3), V (3), A (3), then J row-major (3 × n)."""
    E, st, n = mdl.E, mdl.st, mdl.n
    pts = [k for k in range(n) if mdl._points[k][3] is not None]
    if not pts:
        return []
    Rb = [[_snap(st.base[r][c]) for c in range(3)] for r in range(3)]
    ob = [_snap(st.base[r][3]) for r in range(3)]

    def mat_vec(Rm, x):
        return [E.dot(Rm[r], x) for r in range(3)]

    R, o = Rb, ob
    Rs, Os, Zs = [], [], []
    for k in range(n):
        o = E.vadd(o, mat_vec(R, mdl.joint[k][4]))
        cols = [mat_vec(R, mdl.rot(k, e)) for e in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])]
        R = [[cols[c][r] for c in range(3)] for r in range(3)]
        Rs.append(R)
        Os.append(o)
        Zs.append(cols[2])
    v = mdl.v
    w = [0.0] * 3  # angular velocity
    al = [0.0] * 3  # J̇q̇ of the angular velocity
    vo = [0.0] * 3  # velocity of the current origin
    ao = [0.0] * 3  # J̇q̇ of the current origin
    prev = ob
    W, AL, VO, AO = [], [], [], []
    for k in range(n):
        r = E.vsub(Os[k], prev)
        c = E.cross(w, r)
        vo = E.vadd(vo, c)
        ao = E.vadd(ao, E.vadd(E.cross(al, r), E.cross(w, c)))
        zq = E.scale(v[k], Zs[k])
        x = E.cross(w, zq)
        if mdl.rev[k]:
            al = E.vadd(al, x)
            w = E.vadd(w, zq)
        else:
            ao = E.vadd(ao, E.scale(2.0, x))
            vo = E.vadd(vo, zq)
        W.append(w)
        AL.append(al)
        VO.append(vo)
        AO.append(ao)
        prev = Os[k]
    out = []
    for k in pts:
        P = E.vadd(mat_vec(Rs[k], mdl._points[k][3]), Os[k])
        r = E.vsub(P, Os[k])
        c = E.cross(W[k], r)
        V = E.vadd(VO[k], c)
        A = E.vadd(AO[k], E.vadd(E.cross(AL[k], r), E.cross(W[k], c)))
        J = [[0.0] * n for _ in range(3)]
        for j in range(k + 1):
            col = E.cross(Zs[j], E.vsub(P, Os[j])) if mdl.rev[j] else Zs[j]
            for rr in range(3):
                J[rr][j] = col[rr]
        out += P + V + A + [J[rr][j] for rr in range(3) for j in range(n)]
    return out
