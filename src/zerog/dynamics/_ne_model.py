"""The customised symbolic Newton–Euler recursion of one arm structure, as a straight-line program.

In the style of Khalil and Kleinfinger's customised symbolic Newton–Euler
(as in SYMORO): the recursion is unrolled link by link at generation time
over the nodes of a :class:`zerog.dynamics._expr.Program`, with every
constant of the structure (twists α, θ offsets of prismatic joints, the base
orientation, parameters that are exactly zero) folded in as a number, so
zeros, ones and right angles vanish from the code while the operation count
grows linearly with the number of joints. The physical parameters stay
inputs.

Frames. Both D-H conventions become one chain of *joint frames* B_k in which
joint k turns about (or slides along) z through the origin:

    B_k = B_(k−1) · Rx(α′) Tx(a′) · Rz(θ_k [+ q_k]) Tz(d_k [+ q_k])

with (α′, a′) = (α_k, a_k) in the modified convention (B_k is link frame k)
and (α_(k−1), a_(k−1)) in the standard one (B_k = frame k−1 · Rz Tz; link
k's data, given in frame k = B_k · Tx(a_k) Rx(α_k), are moved into B_k once
per parameter vector). B_0 is frame 0; gravity enters as the base
accelerating at +g along the world vertical, whose components in B_0 are the
third row of the base rotation.

Per link (all vectors in B_k): inertial parameters about the origin of B_k,
m, MS = m·c, J = I_c + m(|c|²1 − c cᵀ); a comoving device mass M at p adds
(M, M·p, M(|p|²1 − p pᵀ)). Forward pass (revolute; prismatic: ω and ω̇ pass
through and the origin gains q̈ ẑ + 2 ω × q̇ ẑ):

    ω_k = Rᵀ ω_(k−1) + q̇_k ẑ
    ω̇_k = Rᵀ ω̇_(k−1) + q̈_k ẑ + (Rᵀ ω_(k−1)) × q̇_k ẑ
    a_k = Rᵀ (a_(k−1) + ω̇_(k−1) × P_k + ω_(k−1) × (ω_(k−1) × P_k))

Backward pass: F_k = m a_k + ω̇ × MS + ω × (ω × MS), N_k = J ω̇ + ω × Jω + MS × a_k
(moments about the origin of B_k); a vertical-only device adds the force
M (u·a_p) u at p (u: the world vertical in B_k, a_p including gravity), the
unloading force (1 + δ)(m + M) g u at p is subtracted; f_k = F_k + R f_(k+1),
n_k = N_k + R n_(k+1) + P_(k+1) × R f_(k+1), τ_k = n_k·ẑ (revolute) or f_k·ẑ.

M(q) column by column (q̇ = 0, q̈ = e_j, no gravity or lift; only rows ≥ j,
the rest by symmetry: the zeros of e_j fold most of each pass away), the
bias C(q, q̇)q̇ with q̈ = 0 and no gravity, G(q) with q̇ = q̈ = 0.
"""

from __future__ import annotations

from ._expr import Program, is_const
from .structure import Structure, exact_cos_sin, link_param_names

__all__ = ["NEModel"]


def _snap(x: float) -> float:
    for c in (0.0, 1.0, -1.0):
        if abs(x - c) <= 1e-15:
            return c
    return float(x)


class NEModel:
    """The Newton–Euler program of one structure (see the module docstring).

    Inputs of the program: ``p<i>`` (the live parameters, in the order of
    ``struct.live``), ``c<j>``/``s<j>`` (cos and sin of θ_j + q_j, revolute
    joints), ``x<j>`` (q_j, prismatic), ``v<j>`` (q̇_j), ``w<j>`` (q̈_j),
    ``t<j>`` (τ_j, forward dynamics).
    """

    def __init__(self, st: Structure):
        self.st = st
        n = self.n = st.n
        E = self.E = Program()
        pin = {nm: E.input(f"p{i}", sample=False) for i, nm in enumerate(st.live)}
        self.param = lambda name: pin.get(name, 0.0)  # dead parameters are exact zeros
        par = self.param
        self.rev = [jt == "revolute" for jt in st.joints]
        self.v = [E.input(f"v{j}", sample=True) for j in range(n)]
        self.w = [E.input(f"w{j}", sample=True) for j in range(n)]
        self.t = [E.input(f"t{j}", sample=True) for j in range(n)]
        std = st.convention == "standard"
        # joint k's transform from B_(k-1): fixed Rx(α′)Tx(a′), then Rz(φ)Tz(d)
        self.joint = []
        for k in range(n):
            nm = link_param_names(k)
            if std:
                ca, sa = exact_cos_sin(st.alpha[k - 1]) if k else (1.0, 0.0)
                ap = par(link_param_names(k - 1)["a"]) if k else 0.0
            else:
                ca, sa = exact_cos_sin(st.alpha[k])
                ap = par(nm["a"])
            if self.rev[k]:
                cp, sp_ = E.input(f"c{k}", sample=True), E.input(f"s{k}", sample=True)
                d = par(nm["d"])
            else:
                cp, sp_ = exact_cos_sin(st.theta[k])
                d = E.add(par(nm["d"]), E.input(f"x{k}", sample=True))
            P = [ap, E.mul(-sa, d), E.mul(ca, d)]
            self.joint.append((ca, sa, cp, sp_, P))
        # link bodies in B_k
        self._points = {}
        self.body = [self._body(k, std) for k in range(n)]
        self._u = None

    # -- rotations -----------------------------------------------------------
    def rot_t(self, k, x):
        """R_kᵀ x: a vector of B_(k−1) in B_k (Rx(α′)ᵀ then Rz(φ)ᵀ)."""
        E = self.E
        ca, sa, cp, sp_, _ = self.joint[k]
        y0 = x[0]
        y1 = E.add(E.mul(ca, x[1]), E.mul(sa, x[2]))
        y2 = E.sub(E.mul(ca, x[2]), E.mul(sa, x[1]))
        return [E.add(E.mul(cp, y0), E.mul(sp_, y1)), E.sub(E.mul(cp, y1), E.mul(sp_, y0)), y2]

    def rot(self, k, x):
        """R_k x: a vector of B_k in B_(k−1) (Rz(φ) then Rx(α′))."""
        E = self.E
        ca, sa, cp, sp_, _ = self.joint[k]
        y0 = E.sub(E.mul(cp, x[0]), E.mul(sp_, x[1]))
        y1 = E.add(E.mul(sp_, x[0]), E.mul(cp, x[1]))
        y2 = x[2]
        return [y0, E.sub(E.mul(ca, y1), E.mul(sa, y2)), E.add(E.mul(sa, y1), E.mul(ca, y2))]

    def _body(self, k, std):
        """Link k's inertial parameters, device and lift, in B_k (parameter-only nodes)."""
        E, par, st = self.E, self.param, self.st
        nm = link_param_names(k)
        if std:
            ca, sa = exact_cos_sin(st.alpha[k])
            a = par(nm["a"])

            def to_b(p):  # frame k -> B_k: Tx(a) Rx(α)
                return [E.add(a, p[0]), E.sub(E.mul(ca, p[1]), E.mul(sa, p[2])), E.add(E.mul(sa, p[1]), E.mul(ca, p[2]))]

            def rot_i(Im):  # Rx I Rxᵀ
                Rx = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
                A = [[E.sum(E.mul(Rx[r][i], Im[i][c]) for i in range(3)) for c in range(3)] for r in range(3)]
                return [[E.sum(E.mul(A[r][i], Rx[c][i]) for i in range(3)) for c in range(3)] for r in range(3)]
        else:
            def to_b(p):
                return list(p)

            def rot_i(Im):
                return Im
        m = par(nm["m"])
        com = to_b([par(x) for x in nm["c"]])
        Ic = [[0.0] * 3 for _ in range(3)]
        for (r, c), x in nm["I"].items():
            Ic[r][c] = Ic[c][r] = par(x)
        Ic = rot_i(Ic)

        def shift(mass, p):  # mass·(|p|²1 − p pᵀ)
            sq = E.dot(p, p)
            return [[E.mul(mass, E.sub(sq if r == c else 0.0, E.mul(p[r], p[c]))) for c in range(3)] for r in range(3)]

        mt, MS = m, E.scale(m, com)
        J = [[E.add(Ic[r][c], x) for c, x in enumerate(row)] for r, row in enumerate(shift(m, com))]
        dev = lift = None
        if st.field_kind == "offload" and k in st.suspended:
            M = par(nm["M"])
            pt = to_b([par(x) for x in nm["p"]]) if st.own_point[k] else com
            if st.model == "comoving":
                mt = E.add(m, M)
                MS = E.vadd(MS, E.scale(M, pt))
                J = [[E.add(J[r][c], x) for c, x in enumerate(row)] for r, row in enumerate(shift(M, pt))]
            elif not is_const(M) or M != 0.0:
                dev = (M, pt)
            L = E.mul(E.mul(E.add(1.0, par("delta")), E.add(m, M)), par("g"))
            lift = (L, pt)
            self._points[k] = (m, com, M, pt)
        else:
            self._points[k] = (m, com, 0.0, None)
        return mt, MS, J, dev, lift

    def vertical(self):
        """The world vertical in each B_k (k = 0..n−1): u_k = R_kᵀ u_(k−1), u in B_0 from the base."""
        if self._u is None:
            u = [_snap(self.st.base[2][c]) for c in range(3)]
            us = []
            for k in range(self.n):
                u = self.rot_t(k, u)
                us.append(u)
            self._u = us
        return self._u

    def potential(self):
        """P(q) (a value): Σ m g z_c + Σ_suspended [M g z_p − (1 + δ)(m + M) g z_p], z the world height."""
        E, st = self.E, self.st
        if st.field_kind == "orbit":
            return 0.0
        u = [_snap(st.base[2][c]) for c in range(3)]
        h = _snap(st.base[2][3])
        us = self.vertical()
        g = self.param("g")
        P = 0.0
        for k in range(self.n):
            h = E.add(h, E.dot(u, self.joint[k][4]))  # origin of B_k
            u = us[k]
            m, com, M, pt = self._points[k]
            P = E.add(P, E.mul(E.mul(m, g), E.add(h, E.dot(u, com))))
            if pt is not None:
                zp = E.add(h, E.dot(u, pt))
                f = E.sub(M, E.mul(E.add(1.0, self.param("delta")), E.add(m, M)))
                P = E.add(P, E.mul(E.mul(f, g), zp))
        return P

    # -- the recursion -------------------------------------------------------
    def rnea(self, v, w, *, gravity: bool, lift: bool, rows=None):
        """τ (values) for joint rates v and accelerations w (lists of values); rows: which τ_k are wanted."""
        E, n = self.E, self.n
        st = self.st
        om, omd = [0.0] * 3, [0.0] * 3
        u0 = [_snap(st.base[2][c]) for c in range(3)]
        acc = E.scale(self.param("g"), u0) if gravity else [0.0] * 3
        W, WD, A = [], [], []
        for k in range(n):
            P = self.joint[k][4]
            a_prev = E.vadd(acc, E.vadd(E.cross(omd, P), E.cross(om, E.cross(om, P))))
            omp, omdp = self.rot_t(k, om), self.rot_t(k, omd)
            acc = self.rot_t(k, a_prev)
            if self.rev[k]:
                om = [omp[0], omp[1], E.add(omp[2], v[k])]
                # (Rᵀω) × q̇ ẑ = (ω1 q̇, −ω0 q̇, 0)
                omd = [E.add(omdp[0], E.mul(omp[1], v[k])), E.sub(omdp[1], E.mul(omp[0], v[k])), E.add(omdp[2], w[k])]
            else:
                om, omd = omp, omdp
                two_v = E.mul(2.0, v[k])
                acc = [E.add(acc[0], E.mul(om[1], two_v)), E.sub(acc[1], E.mul(om[0], two_v)), E.add(acc[2], w[k])]
            W.append(om)
            WD.append(omd)
            A.append(acc)
        lo = 0 if rows is None else min(rows)
        tau = [0.0] * n
        f, nn = None, None
        for k in range(n - 1, lo - 1, -1):
            om, omd, acc = W[k], WD[k], A[k]
            m, MS, J, dev, lf = self.body[k]
            F = E.vadd(E.scale(m, acc), E.vadd(E.cross(omd, MS), E.cross(om, E.cross(om, MS))))
            Jw = [E.dot(J[r], om) for r in range(3)]
            Jwd = [E.dot(J[r], omd) for r in range(3)]
            N = E.vadd(Jwd, E.vadd(E.cross(om, Jw), E.cross(MS, acc)))
            if dev is not None:
                M, p = dev
                ap = E.vadd(acc, E.vadd(E.cross(omd, p), E.cross(om, E.cross(om, p))))
                u = self.vertical()[k]
                s = E.mul(M, E.dot(u, ap))
                Fd = E.scale(s, u)
                F = E.vadd(F, Fd)
                N = E.vadd(N, E.cross(p, Fd))
            if lift and lf is not None:
                L, p = lf
                Fl = E.scale(L, self.vertical()[k])
                F = E.vsub(F, Fl)
                N = E.vsub(N, E.cross(p, Fl))
            if f is not None:
                fc = self.rot(k + 1, f)
                nc = E.vadd(self.rot(k + 1, nn), E.cross(self.joint[k + 1][4], fc))
                F, N = E.vadd(F, fc), E.vadd(N, nc)
            f, nn = F, N
            tau[k] = nn[2] if self.rev[k] else f[2]
        return tau

    # -- the outputs ---------------------------------------------------------
    def inverse(self):
        return self.rnea(self.v, self.w, gravity=True, lift=True)

    def bias(self):
        return self.rnea(self.v, [0.0] * self.n, gravity=False, lift=False)

    def gravity(self):
        z = [0.0] * self.n
        return self.rnea(z, z, gravity=True, lift=True)

    def mass_lower(self):
        """{(i, j): M_ij} for i ≥ j."""
        n = self.n
        out = {}
        z = [0.0] * n
        for j in range(n):
            e = [1.0 if i == j else 0.0 for i in range(n)]
            col = self.rnea(z, e, gravity=False, lift=False, rows=range(j, n))
            for i in range(j, n):
                out[i, j] = col[i]
        return out

    def mass_full(self):
        """M as a row-major list of n² values (upper triangle mirrored from the lower)."""
        L = self.mass_lower()
        n = self.n
        return [L[max(r, c), min(r, c)] for r in range(n) for c in range(n)]

    def h(self):
        """τ at q̈ = 0: bias + gravity − lift (the right-hand side of forward dynamics is τ − h)."""
        return self.rnea(self.v, [0.0] * self.n, gravity=True, lift=True)
