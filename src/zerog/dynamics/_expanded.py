"""The expanded symbolic derivation of :func:`zerog.dynamics.lagrange.derive` (``form="expanded"``).

Every entry of M, G and P as an explicit sum of monomials in the sines and
cosines of the joint angles: the form of the paper's Eq. 9–12, good to read
for small arms whose twists are right angles. It grows exponentially with
the joints for general twists, so the compiled kernels never use it (they
come from :mod:`zerog.dynamics._ne_codegen`) and ``derive`` picks it only
for small right-angle arms. Imports sympy.

How the derivation works
------------------------
Every geometric quantity of the arm is a polynomial in

- ``c_i = cos(θ_i + q_i)``, ``s_i = sin(θ_i + q_i)`` for each revolute joint,
- ``q_i`` itself for each prismatic joint (it adds to d_i),
- the live physical parameters (a_i, d_i, m_i, centres of mass, inertias,
  g, δ, M_i, suspension points),

with exact rational coefficients (twists α are exact where they are a
multiple of π/2, otherwise the exact binary value of cos α / sin α). The
polynomials live in a sparse sympy ring and are kept *reduced* modulo
``s_i² + c_i² − 1`` (every ``s_i²`` is rewritten as ``1 − c_i²``), a canonical
form: two expressions that are equal as functions of q are equal as
polynomials, so identities such as ``c² + s² = 1`` cancel exactly and no
angle-sum function ever appears (nothing is trig-simplified).

- Link k's centre-of-mass Jacobian and angular-velocity Jacobian are built in
  link frame k (the frame its transform ends in) from the D-H products of the
  links before it; M = Σ_k m_k J_vᵀ J_v + J_ωᵀ I_k J_ω (+ the devices' point
  masses), i.e. the Hessian of K = ½ q̇ᵀ M q̇.
- ∂/∂q_i acts on a reduced polynomial as ``−s_i ∂/∂c_i + c_i ∂/∂s_i``
  (revolute) or ``∂/∂q_i`` (prismatic), followed by reduction.
- G = ∂P/∂q from the potential P built from the world heights of the points.
- C by Christoffel symbols (symbolic model); the compiled kernels evaluate the
  same C·q̇ as Σ_i q̇_i (∂M/∂q_i q̇) − ½ ∂(q̇ᵀ M q̇)/∂q, which is the Christoffel
  sum rearranged (Γ_kij q̇_i q̇_j with the symmetric pair summed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp
from sympy import QQ
from sympy.polys.rings import ring

from .structure import link_param_names

__all__ = ["Derivation", "derive_polys", "to_model_exprs"]


# ---------------------------------------------------------------------------
# exact numbers
# ---------------------------------------------------------------------------


def qq(x: float):
    """A float as an exact rational (its binary value); integers within 1e-15 snap."""
    k = round(x)
    if abs(x - k) <= 1e-15:
        return QQ(int(k))
    num, den = float(x).as_integer_ratio()
    return QQ(num, den)


def exact_cos_sin(angle: float):
    """(cos, sin) of an angle as exact rationals: 0/±1 when within 1e-15 of k·π/2, else the floats' values."""
    k = round(angle / (math.pi / 2))
    if abs(angle - k * math.pi / 2) <= 1e-15:
        return [(QQ(1), QQ(0)), (QQ(0), QQ(1)), (QQ(-1), QQ(0)), (QQ(0), QQ(-1))][k % 4]
    return qq(math.cos(angle)), qq(math.sin(angle))


def sympy_angle(angle: float):
    """θ offset as a sympy number: exact k·π/2 when within 1e-15 of it, else a Float."""
    k = round(angle / (math.pi / 2))
    if abs(angle - k * math.pi / 2) <= 1e-15:
        return sp.Rational(k, 2) * sp.pi
    return sp.Float(angle)


def sympy_number(c) -> sp.Expr:
    """An exact ring coefficient as sympy: a Rational if its denominator is small, else a Float."""
    num, den = int(c.numerator), int(c.denominator)
    if den <= 1 << 20 and abs(num) <= 1 << 60:
        return sp.Rational(num, den)
    return sp.Float(num / den)


# ---------------------------------------------------------------------------
# the derivation
# ---------------------------------------------------------------------------


@dataclass
class Derivation:
    """Reduced polynomials of one arm structure (see the module docstring)."""

    struct: object
    trig_names: list[str] = field(default_factory=list)  # ring generators for the joints
    joint_gens: list[tuple] = field(default_factory=list)  # per joint: (c_idx, s_idx) or (q_idx,)
    R: object = None
    gens: dict = field(default_factory=dict)
    M: dict = field(default_factory=dict)  # (i, j), i <= j -> poly
    dM: dict = field(default_factory=dict)  # (l, i, j), i <= j -> poly (nonzero only)
    G: list = field(default_factory=list)
    P: object = None

    # -- ring helpers ------------------------------------------------------
    def v(self, name: str):
        return self.gens[name] if name in self.gens else self.R.zero

    def reduce(self, p):
        """Rewrite every s_i² as 1 − c_i² (canonical form modulo s_i² + c_i² = 1)."""
        pairs = [jg for jg in self.joint_gens if len(jg) == 2]
        if not pairs or not p:
            return p
        terms = dict(p)
        for ci, si in pairs:
            if not any(mon[si] >= 2 for mon in terms):
                continue
            out: dict = {}
            for mon, co in terms.items():
                e = mon[si]
                if e < 2:
                    out[mon] = out.get(mon, 0) + co
                    continue
                h, rem = divmod(e, 2)
                base = list(mon)
                base[si] = rem
                for k in range(h + 1):
                    m2 = list(base)
                    m2[ci] += 2 * k
                    m2 = tuple(m2)
                    out[m2] = out.get(m2, 0) + co * (math.comb(h, k) * (-1) ** k)
            terms = {m: c for m, c in out.items() if c}
        return self.R.from_dict(terms) if terms else self.R.zero

    def d(self, p, j: int):
        """∂p/∂q_j of a reduced polynomial, reduced."""
        jg = self.joint_gens[j]
        if len(jg) == 2:
            c, s = self.R.gens[jg[0]], self.R.gens[jg[1]]
            return self.reduce(-s * p.diff(c) + c * p.diff(s))
        return p.diff(self.R.gens[jg[0]])

    # -- small linear algebra on lists of polys ----------------------------
    def rot_mul(self, A, B):
        return [[self.reduce(sum((A[i][k] * B[k][j] for k in range(3)), self.R.zero)) for j in range(3)] for i in range(3)]

    def hom_mul(self, A, B):
        """(R_A, t_A)·(R_B, t_B) = (R_A R_B, R_A t_B + t_A)."""
        RA, tA = A
        RB, tB = B
        Rm = self.rot_mul(RA, RB)
        t = [self.reduce(sum((RA[i][k] * tB[k] for k in range(3)), self.R.zero) + tA[i]) for i in range(3)]
        return Rm, t

    def cross(self, a, b):
        r = self.reduce
        return [r(a[1] * b[2] - a[2] * b[1]), r(a[2] * b[0] - a[0] * b[2]), r(a[0] * b[1] - a[1] * b[0])]

    def dot(self, a, b):
        return self.reduce(sum((x * y for x, y in zip(a, b)), self.R.zero))


def derive_polys(struct) -> Derivation:
    """All reduced polynomials (M, ∂M/∂q, G, P) of an arm structure."""
    n = struct.n
    D = Derivation(struct)
    names: list[str] = []
    for i, jt in enumerate(struct.joints):
        if jt == "revolute":
            D.joint_gens.append((len(names), len(names) + 1))
            names += [f"_c{i}", f"_s{i}"]
        else:
            D.joint_gens.append((len(names),))
            names += [f"_q{i}"]
    D.trig_names = list(names)
    live = list(struct.live)
    R, *gens = ring(names + live, QQ)
    D.R = R
    D.gens = dict(zip(live, gens[len(names):]))
    zero, one = R.zero, R.one
    v = D.v
    red = D.reduce

    # ---- link transforms (R, t) as polynomials ---------------------------
    A = []
    for i in range(n):
        nm = link_param_names(i)
        a, d = v(nm["a"]), v(nm["d"])
        ca, sa = (R(x) for x in exact_cos_sin(struct.alpha[i]))
        if struct.joints[i] == "revolute":
            ct, st = R.gens[D.joint_gens[i][0]], R.gens[D.joint_gens[i][1]]
        else:
            ct, st = (R(x) for x in exact_cos_sin(struct.theta[i]))
            d = d + R.gens[D.joint_gens[i][0]]
        if struct.convention == "standard":  # Rz(θ) Tz(d) Tx(a) Rx(α)
            Rm = [[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [zero, sa, ca]]
            t = [a * ct, a * st, d]
        else:  # Rx(α) Tx(a) Rz(θ) Tz(d)
            Rm = [[ct, -st, zero], [st * ca, ct * ca, -sa], [st * sa, ct * sa, ca]]
            t = [a, -sa * d, ca * d]
        A.append(([[red(x) for x in row] for row in Rm], [red(x) for x in t]))

    # ---- world heights: z_world(point p of frame k) = w_k · p + h_k ------
    base = struct.base
    w = [R(qq(base[2][c])) for c in range(3)]
    h = R(qq(base[2][3]))
    W, H = [w], [h]
    for i in range(n):
        Rm, t = A[i]
        h = red(h + sum((w[r] * t[r] for r in range(3)), zero))
        w = [red(sum((w[r] * Rm[r][c] for r in range(3)), zero)) for c in range(3)]
        W.append(w)
        H.append(h)

    def height(k, p):  # world height of point p (link-frame coords) of link k
        return red(sum((W[k + 1][c] * p[c] for c in range(3)), zero) + H[k + 1])

    offload = struct.field_kind == "offload"
    susp = set(struct.suspended) if offload else set()
    g = v("g")
    delta = v("delta")

    # ---- potential energy ------------------------------------------------
    P = zero
    for k in range(n):
        nm = link_param_names(k)
        com = [v(x) for x in nm["c"]]
        m = v(nm["m"])
        if struct.field_kind != "orbit":
            P += m * g * height(k, com)
        if k in susp:
            pt = [v(x) for x in nm["p"]] if struct.own_point[k] else com
            zp = height(k, pt)
            Mk = v(nm["M"])
            P += Mk * g * zp - (1 + delta) * (m + Mk) * g * zp
    D.P = red(P)
    D.G = [D.d(D.P, j) for j in range(n)]

    # ---- mass matrix: Jacobians in link frame k ---------------------------
    std = struct.convention == "standard"
    ident = ([[one, zero, zero], [zero, one, zero], [zero, zero, one]], [zero, zero, zero])
    Mm = {(i, j): zero for i in range(n) for j in range(i, n)}
    loc = [ident]  # loc[f] = transform of frame k+1 in frame f, f = 0..k+1
    for k in range(n):
        loc = [D.hom_mul(T, A[k]) for T in loc] + [ident]
        nm = link_param_names(k)
        m = v(nm["m"])
        com = [v(x) for x in nm["c"]]
        I = [[zero] * 3 for _ in range(3)]
        for (r, c), x in nm["I"].items():
            I[r][c] = I[c][r] = v(x)
        bodies = []  # (mass, point) point masses on this link, plus the rigid body's rotation
        if m:
            bodies.append((m, com))
        device = k in susp and bool(v(nm["M"]))
        pt = ([v(x) for x in nm["p"]] if struct.own_point[k] else com) if device else None
        if device and struct.model == "comoving":
            bodies.append((v(nm["M"]), pt))
        has_rot = any(I[r][c] for r in range(3) for c in range(3))
        if not bodies and not has_rot and not (device and struct.model == "vertical"):
            continue
        # joint axes and origins in frame k+1
        axes = []
        for j in range(k + 1):
            Rf, tf = loc[j] if std else loc[j + 1]
            z = [Rf[2][c] for c in range(3)]
            o = [red(-sum((Rf[r][c] * tf[r] for r in range(3)), zero)) for c in range(3)]
            axes.append((z, o))
        for mass, p in bodies:
            Jv = []
            for j in range(k + 1):
                z, o = axes[j]
                if struct.joints[j] == "revolute":
                    Jv.append(D.cross(z, [red(p[c] - o[c]) for c in range(3)]))
                else:
                    Jv.append(z)
            for i in range(k + 1):
                for j in range(i, k + 1):
                    Mm[i, j] += mass * D.dot(Jv[i], Jv[j])
        if has_rot:
            Jw = [axes[j][0] if struct.joints[j] == "revolute" else None for j in range(k + 1)]
            for i in range(k + 1):
                if Jw[i] is None:
                    continue
                Iw = [red(sum((I[r][c] * Jw[i][c] for c in range(3)), zero)) for r in range(3)]
                for j in range(i, k + 1):
                    if Jw[j] is not None:
                        Mm[i, j] += D.dot(Iw, Jw[j])
        if device and struct.model == "vertical":
            zp = height(k, pt)
            grad = [D.d(zp, j) for j in range(n)]
            Mk = v(nm["M"])
            for i in range(n):
                for j in range(i, n):
                    if grad[i] and grad[j]:
                        Mm[i, j] += Mk * grad[i] * grad[j]
    D.M = {key: red(p) for key, p in Mm.items()}
    for l in range(n):
        for (i, j), p in D.M.items():
            dp = D.d(p, l)
            if dp:
                D.dM[l, i, j] = dp
    return D


# ---------------------------------------------------------------------------
# sympy expressions for the LagrangeModel
# ---------------------------------------------------------------------------


def to_model_exprs(D: Derivation, *, symbolic: bool, values: dict):
    """sympy M, C, G, K, P (and the symbols) from the reduced polynomials.

    Returns a dict with q, qd, qdd, params (tuple of Symbols), M, C, G, K, P.
    With ``symbolic=False`` the parameters are replaced by their numbers.
    """
    st = D.struct
    n = st.n
    q = tuple(sp.Symbol(f"q_{i + 1}", real=True) for i in range(n))
    qd = tuple(sp.Symbol(f"qd_{i + 1}", real=True) for i in range(n))
    qdd = tuple(sp.Symbol(f"qdd_{i + 1}", real=True) for i in range(n))
    live = list(st.live)
    psyms = tuple(sp.Symbol(name, real=True) for name in live)
    nt = len(D.trig_names)
    base_vals = []
    for i in range(n):
        if st.joints[i] == "revolute":
            ang = q[i] + sympy_angle(st.theta[i])
            base_vals += [sp.cos(ang), sp.sin(ang)]
        else:
            base_vals.append(q[i])
    pvals = list(psyms) if symbolic else [sp.Float(values[name]) for name in live]
    cache: dict = {}

    def expr(p) -> sp.Expr:
        groups: dict = {}
        for mon, co in p.items():
            tm, pm = mon[:nt], mon[nt:]
            c = sympy_number(co)
            for x, e in zip(pvals, pm):
                if e:
                    c = c * x**e
            groups[tm] = groups.get(tm, 0) + c
        out = []
        for tm, c in groups.items():
            if c == 0:
                continue
            trig = sp.Integer(1)
            for x, e in zip(base_vals, tm):
                if e:
                    trig = trig * x**e
            out.append(c * trig)
        return sp.Add(*out)

    def msym(i, j):
        key = (min(i, j), max(i, j))
        if key not in cache:
            cache[key] = expr(D.M[key])
        return cache[key]

    M = sp.Matrix(n, n, lambda i, j: msym(i, j))
    zero = D.R.zero

    def dM(l, i, j):
        return D.dM.get((l, min(i, j), max(i, j)), zero)

    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            terms = []
            for i in range(n):
                gam = (dM(i, k, j) + dM(j, k, i) - dM(k, i, j)) * QQ(1, 2)
                if gam:
                    terms.append(expr(gam) * qd[i])
            C[k, j] = sp.Add(*terms)
    G = sp.Matrix(n, 1, [expr(p) for p in D.G])
    qdv = sp.Matrix(qd)
    K = sp.Rational(1, 2) * (qdv.T * M * qdv)[0, 0]
    P = expr(D.P)
    return dict(q=q, qd=qd, qdd=qdd, params=psyms if symbolic else (), M=M, C=C, G=G, K=K, P=P)
