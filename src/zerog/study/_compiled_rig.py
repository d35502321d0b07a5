"""The batched integrator's per-structure module: the rig's right-hand side on the arm's generated code.

One generated module per arm structure (joint types, twists, base, suspended links, which parameters
are exact zeros) and cable order: :func:`rhs_source` writes the right-hand side as straight-line
scalar code, unrolled over joints and cables: first the arm's mass matrix M_p(q) (the arm with its
comoving hooks) and the suspension points' world position, velocity, J̇q̇ and Jacobian, inline from
:meth:`zerog.dynamics.CompiledDynamics.kernel_inline` (shared subexpressions, one sin/cos per
joint); then the servos, the carriages, the cables and the solve for q̈, the model of
:mod:`zerog.rig.sim` term for term. :data:`INTEGRATE` is the RK4 loop over the batch (with
``points_one`` for the sampled measurement's commands), :data:`RECORD` evaluates ``rhs_record`` (the
same right-hand side, plus τ, the plant's gravity and inertial torques, the tensions and the cables'
Jacobians) at the output samples. The module lives in zerog's
kernel cache folder (:func:`zerog.dynamics.generated_module`: hash-checked, compiled by numba once
and cached on disk).

Two identities keep the right-hand side short (exact in exact arithmetic, so the result equals the
Newton–Euler form to rounding):

- the controller's model is the plant's arm (same masses and hooks) plus, at each suspension point,
  a lift T_s + M_r g and a vertical mass M_r that weighs. So its computed torque is
  τ_c = M_p v + h_p + Σ_i J_z,iᵀ [M_r,i (J_z,i v + (J̇q̇)_z,i) − T_s,i];
- the plant is M_p q̈ + h_p = τ_c − τ_f + Σ_i J_u,iᵀ T_i with T_i = T_0,i + M_r,i (u C J)_i q̈, so
  h_p cancels: (M_p − Σ M_r,i J_u,i (u C J)_iᵀ) q̈ = M_p v + Σ_i J_z,iᵀ [...] − τ_f + Σ_i J_u,iᵀ T_0,i.

The right-hand side therefore needs M_p(q) and the points' kinematics only, instead of n + 2
Newton–Euler passes.
"""

from __future__ import annotations

import hashlib
import re
import threading
from ..arm import COULOMB_SMOOTHING
from ..dynamics.lagrange import BIG_ANGLE_SINCOS, SINCOS_SOURCE, cache_dir
from ..dynamics import generated_module

__all__ = ["rig_module", "TEMPLATE_VERSION"]

TEMPLATE_VERSION = "2"

_LOADED: dict = {}  # (cache folder, stem) -> module, for this process
_LOCK = threading.Lock()


INTEGRATE = """
@njit(cache=_CACHE, error_model="numpy")
def integrate(y0, dt, nsteps, qr, qdr, qddr, traj_of, out_steps, nsub, latency, noise, sampled, KP, geo,
              servo, sus, gains, Y, CMD):
    \"\"\"RK4 with fixed step dt over every scenario; states at the output steps into Y (B, K, ny).

    qr, qdr, qddr (NT, 2·nsteps + 1, n): each trajectory on the half-step grid; traj_of (B,) picks one.
    Sampled measurement (sampled[b]): a measurement interval is nsub[b] steps; at its start the
    commands come from q(t − latency[b]) (cubic Hermite over the step holding that instant, from the
    states and rates at its ends: an error of order dt⁴, where zerog.rig.sim reads its DOP853 dense
    output) plus noise[b, interval]; they hold to its end.
    CMD (B, K, 1 + m): the commands in force at each output step.
    \"\"\"
    B, ny = y0.shape
    n = N_JOINTS
    m = N_CABLES
    K = out_steps.shape[0]
    KS = np.empty((4, ny))
    yt = np.empty(ny)
    cr = np.empty(m)
    qm = np.empty(n)
    zq = np.zeros(n)
    Pm, Vm, Am, Jm = np.empty((NROW, 3)), np.empty((NROW, 3)), np.empty((NROW, 3)), np.zeros((NROW, 3, n))
    for b in range(B):
        y = y0[b].copy()
        kb, gb, sb, ub, hb = KP[b], geo[b], servo[b], sus[b], gains[b]
        tr = traj_of[b]
        ns = nsub[b]
        hist = np.empty((nsteps + 1 if sampled[b] else 1, 2 * n))  # q, q̇ at every step (sampled runs)
        cpsi = 0.0
        ko = 0
        cont = not sampled[b]
        for s in range(nsteps + 1):
            if not cont:
                for j in range(2 * n):
                    hist[s, j] = y[j]
            if not cont and s % ns == 0 and s < nsteps:
                it = s // ns
                tq = s * dt - latency[b]
                if tq <= 0.0:
                    for j in range(n):
                        qm[j] = y0[b, j]
                else:
                    ia = int(tq / dt)
                    if ia > s - 1:
                        ia = s - 1
                    if ia < 0:
                        ia = 0
                    sa = (tq - ia * dt) / dt
                    if sa > 1.0:
                        sa = 1.0
                    h00, h10 = 2 * sa ** 3 - 3 * sa ** 2 + 1, sa ** 3 - 2 * sa ** 2 + sa
                    h01, h11 = -2 * sa ** 3 + 3 * sa ** 2, sa ** 3 - sa ** 2
                    for j in range(n):
                        qm[j] = (h00 * hist[ia, j] + h10 * dt * hist[ia, n + j] + h01 * hist[ia + 1, j]
                                 + h11 * dt * hist[ia + 1, n + j])
                for j in range(n):
                    qm[j] += noise[b, it, j]
                cpsi = qm[0] + gb[4]
                points_one(qm, zq, kb, Pm, Vm, Am, Jm)
                ce, se = math.cos(cpsi), math.sin(cpsi)
                for i in range(m):
                    cr[i] = (Pm[PROW[i], 0] - gb[2]) * ce + (Pm[PROW[i], 1] - gb[3]) * se
            # the four RK4 stages through one call site (one inlined copy of the right-hand side); after
            # stage 0 (at y itself, which also gives the continuous commands) the output step is recorded
            for stg in range(4):
                if stg == 0:
                    src = y
                    ih = 2 * s
                else:
                    h = dt if stg == 3 else 0.5 * dt
                    for j in range(ny):
                        yt[j] = y[j] + h * KS[stg - 1, j]
                    src = yt
                    ih = 2 * s + (2 if stg == 3 else 1)
                rhs(src, qr, qdr, qddr, tr, ih, cpsi, cr, cont, kb, gb, sb, ub, hb, KS[stg])
                if stg == 0:
                    if ko < K and out_steps[ko] == s:
                        Y[b, ko] = y
                        CMD[b, ko, 0] = y[0] + gb[4] if cont else cpsi
                        for i in range(m):
                            CMD[b, ko, 1 + i] = cr[i]
                        ko += 1
                    if s == nsteps:
                        break
            if s == nsteps:
                break
            for j in range(ny):
                y[j] += dt / 6.0 * (KS[0, j] + 2.0 * KS[1, j] + 2.0 * KS[2, j] + KS[3, j])
            if not np.isfinite(y[0]):
                for kk in range(ko, K):
                    for j in range(ny):
                        Y[b, kk, j] = np.nan
                break
"""

RECORD = """
@njit(cache=_CACHE, error_model="numpy")
def record(Y, CMD, sampled, qr_o, qdr_o, qddr_o, traj_of, KP, geo, servo, sus, gains, QDD, TAU, TAUF, G, MH,
           TEN, UZ, JU, JZ, ACC):
    \"\"\"Everything at the output samples (B, K, ...) from the states Y and commands CMD: q̈, τ, τ_f, the
    plant's G and M q̈ + C q̇ without gravity, tensions, u_z, J_u and J_z (B, K, m, n), and the servo
    accelerations ACC (B, K, 1 + m). Rows whose state is not finite are left as they are.\"\"\"
    B, K, ny = Y.shape
    n = N_JOINTS
    m = N_CABLES
    dy = np.empty(ny)
    cr = np.empty(m)
    for b in range(B):
        kb, gb, sb, ub, hb = KP[b], geo[b], servo[b], sus[b], gains[b]
        tr = traj_of[b]
        cont = not sampled[b]
        for k in range(K):
            y = Y[b, k]
            if not np.isfinite(y[0]):
                continue
            for i in range(m):
                cr[i] = CMD[b, k, 1 + i]
            rhs_record(y, qr_o, qdr_o, qddr_o, tr, k, CMD[b, k, 0], cr, cont, kb, gb, sb, ub, hb, dy, TAU[b, k],
                       TAUF[b, k], G[b, k], MH[b, k], TEN[b, k], UZ[b, k], JU[b, k], JZ[b, k])
            for j in range(n):
                QDD[b, k, j] = dy[n + j]
            ACC[b, k, 0] = dy[2 * n + 1]
            for i in range(m):
                ACC[b, k, 1 + i] = dy[2 * n + 2 + m + i]
"""

SINCOS = """
@njit(cache=_CACHE, error_model="numpy", inline="always")
def sincos(x):
    \"\"\"(sin x, cos x): the generated kernels' ≤ 1 ulp kernel, math.sin/cos beyond BIG_ANGLE or for NaN.\"\"\"
    if abs(x) < BIG_ANGLE:
        return _sincos(x)
    return math.sin(x), math.cos(x)
"""

SERVO = """
@njit(cache=_CACHE, error_model="numpy", inline="always")
def servo_accel(w, z, vmax, amax, x, xd, cmd):
    \"\"\"A saturating second-order servo loop's acceleration (as zerog.rig.sim; speed limit through TAU_V).\"\"\"
    a = w * w * (cmd - x) - 2.0 * z * w * xd
    if a > amax:
        a = amax
    elif a < -amax:
        a = -amax
    if vmax < math.inf:
        lo, hi = (-vmax - xd) * INV_TAU_V, (vmax - xd) * INV_TAU_V
        if a < lo:
            a = lo
        elif a > hi:
            a = hi
    return a
"""


class _Lin:
    """Names of scalars, with known zeros folded out of the sums written with them."""

    def __init__(self):
        self.zero: set = set()

    def term(self, *factors) -> str | None:
        if any(f in self.zero or f == "0.0" for f in factors):
            return None
        return " * ".join(factors)

    def sum(self, terms, empty="0.0") -> str:
        ts = [t for t in terms if t is not None]
        return " + ".join(ts) if ts else empty


def _inline(lines, n, qdd=None):
    """Inline lines with the joint arrays read from the state y (and q̈ from the names ``qdd``)."""
    out = []
    for x in lines:
        if qdd is not None:
            x = re.sub(r"\bqdd\[(\d+)\]", lambda mt: qdd[int(mt.group(1))], x)
        x = re.sub(r"\bqd\[(\d+)\]", lambda mt: f"y[{n + int(mt.group(1))}]", x)
        out.append(re.sub(r"\bq\[(\d+)\]", lambda mt: f"y[{mt.group(1)}]", x))
    return out


def rhs_source(dyn, links, *, record: bool = False) -> str:
    """The rig's right-hand side for this structure, unrolled over joints and cables (scalars only).

    ``record``: ``rhs_record``, which also writes, at that state, the controller's torque τ, the friction
    τ_f, the plant's G(q) and M q̈ + C q̇ without gravity (kernel parameters with δ = −1: no lift), the
    cable tensions T, u_z, and J_u, J_z (m, n) of each cable."""
    n, m = dyn.n, len(links)
    rows = {k: r for r, k in enumerate(sorted(links))}
    lines, outs = dyn.kernel_inline("mass", "points", sincos="sincos")
    Z = _Lin()
    L: list[str] = []

    def put(name, expr):
        if expr in ("0.0", "(-0.0)", "-0.0"):
            Z.zero.add(name)
        L.append(f"{name} = {expr}")

    L += _inline(lines, n)
    for r, e in enumerate(outs["mass"]):
        put(f"M{r // n}_{r % n}", e)
    per = 9 + 3 * n
    for r in range(len(outs["points"]) // per):
        o = outs["points"][r * per:(r + 1) * per]
        for c in range(3):
            put(f"P{r}_{c}", o[c])
            put(f"V{r}_{c}", o[3 + c])
            put(f"A{r}_{c}", o[6 + c])
        for x in range(3 * n):
            put(f"J{r}_{x // n}_{x % n}", o[9 + x])
    L += ["top, pvx, pvy, psi0, ideal = geo[1], geo[2], geo[3], geo[4], geo[5] > 0.5",
          f"psi, psid = y[{2 * n}], y[{2 * n + 1}]",
          "if continuous:", "    cpsi = y[0] + psi0", "    cf, ce = sincos(cpsi)"]
    L += [f"    cmd_r[{i}] = (P{rows[k]}_0 - pvx) * ce + (P{rows[k]}_1 - pvy) * cf" for i, k in enumerate(links)]
    L += ["    cmd_psi_v = cpsi", "else:", "    cmd_psi_v = cmd_psi",
          "psidd = servo_accel(servo[0], servo[1], servo[2], servo[3], psi, psid, cmd_psi_v)",
          f"dy[{2 * n}] = psid", f"dy[{2 * n + 1}] = psidd", "se, ce = sincos(psi)"]
    for i, k in enumerate(links):
        r = rows[k]
        ir, ird = 2 * n + 2 + i, 2 * n + 2 + m + i
        L += [f"r{i} = y[{ir}]", f"rd{i} = y[{ird}]",
              f"rdd{i} = servo_accel(servo[4], servo[5], servo[6], servo[7], r{i}, rd{i}, cmd_r[{i}])",
              f"dy[{ir}] = rd{i}", f"dy[{ird}] = rdd{i}",
              "if ideal:",
              f"    cx{i}, cy{i}, cz{i} = P{r}_0, P{r}_1, top",
              f"    cdx{i}, cdy{i} = V{r}_0, V{r}_1",
              f"    cax{i}, cay{i} = A{r}_0, A{r}_1",
              "else:",
              f"    yl = sus[{i}, 5]",
              f"    cx{i} = r{i} * ce - yl * se + pvx",
              f"    cy{i} = r{i} * se + yl * ce + pvy",
              f"    cz{i} = top",
              f"    va, vf = rd{i} - yl * psid, r{i} * psid",
              f"    cdx{i}, cdy{i} = va * ce - vf * se, va * se + vf * ce",
              f"    aa = rdd{i} - r{i} * psid * psid - yl * psidd",
              f"    af = 2.0 * rd{i} * psid + r{i} * psidd - yl * psid * psid",
              f"    cax{i}, cay{i} = aa * ce - af * se, aa * se + af * ce",
              f"d0, d1, d2 = cx{i} - P{r}_0, cy{i} - P{r}_1, cz{i} - P{r}_2",
              "Li = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)",
              "iL = 1.0 / Li",
              f"u{i}_0, u{i}_1, u{i}_2 = d0 * iL, d1 * iL, d2 * iL",
              f"dv0, dv1, dv2 = cdx{i} - V{r}_0, cdy{i} - V{r}_1, -V{r}_2",
              f"Ld = u{i}_0 * dv0 + u{i}_1 * dv1 + u{i}_2 * dv2",
              "vp2 = dv0 * dv0 + dv1 * dv1 + dv2 * dv2 - Ld * Ld",
              f"ua = u{i}_0 * (cax{i} - A{r}_0) + u{i}_1 * (cay{i} - A{r}_1) - u{i}_2 * A{r}_2",
              f"T0{i} = sus[{i}, 3] + sus[{i}, 4] * (ua + vp2 * iL)"]
        for j in range(n):
            put(f"Ju{i}_{j}", Z.sum([Z.term(f"J{r}_{c}_{j}", f"u{i}_{c}") for c in range(3)]))
            if f"J{r}_2_{j}" in Z.zero:
                put(f"uCJ{i}_{j}", f"0.0 if ideal else -Ju{i}_{j}")
                Z.zero.discard(f"uCJ{i}_{j}")
            else:
                put(f"uCJ{i}_{j}", f"-u{i}_2 * J{r}_2_{j} if ideal else -Ju{i}_{j}")
    # controller v = q̈_ref + Kd·ė + Kp·e; right-hand side M_p v + Σ J_zᵀ[M_r (J_z v + A_z) − T_s] − τ_f + Σ J_uᵀ T_0
    for j in range(n):
        L.append(f"vc{j} = qddr[tr, ih, {j}] + gains[{j}, 1] * (qdr[tr, ih, {j}] - y[{n + j}]) "
                 f"+ gains[{j}, 0] * (qr[tr, ih, {j}] - y[{j}])")
    for i, k in enumerate(links):
        r = rows[k]
        s = Z.sum([f"A{r}_2" if f"A{r}_2" not in Z.zero else None]
                  + [Z.term(f"J{r}_2_{j}", f"vc{j}") for j in range(n)])
        L.append(f"az{i} = sus[{i}, 4] * ({s}) - sus[{i}, 3]")
    for j in range(n):
        terms = [Z.term(f"M{j}_{c}", f"vc{c}") for c in range(n)]
        for i, k in enumerate(links):
            terms += [Z.term(f"J{rows[k]}_2_{j}", f"az{i}"), Z.term(f"Ju{i}_{j}", f"T0{i}")]
        L += [f"tf{j} = gains[{j}, 2] * y[{n + j}]", f"if gains[{j}, 3] != 0.0:",
              f"    tf{j} += gains[{j}, 3] * math.tanh(y[{n + j}] / EPS_C)", f"b{j} = {Z.sum(terms)} - tf{j}"]
    # (M_p − Σ M_r J_u (uCJ)ᵀ) q̈ = b, by LU without pivoting (the matrix is M_p plus a positive
    # semi-definite M_r J_u J_uᵀ-like term: symmetric positive definite for vertical cables)
    for i in range(n):
        for j in range(n):
            t = [Z.term(f"sus[{c}, 4]", f"Ju{c}_{i}", f"uCJ{c}_{j}") for c in range(m)]
            L.append(f"a{i}_{j} = M{i}_{j} - ({Z.sum(t)})")
    for col in range(n):
        L.append(f"ip{col} = 1.0 / a{col}_{col}")
        for i in range(col + 1, n):
            L.append(f"f = a{i}_{col} * ip{col}")
            L += [f"a{i}_{j} -= f * a{col}_{j}" for j in range(col + 1, n)]
            L.append(f"b{i} -= f * b{col}")
    for i in range(n - 1, -1, -1):
        t = " - ".join([f"b{i}"] + [f"a{i}_{j} * qa{j}" for j in range(i + 1, n)])
        L.append(f"qa{i} = ({t}) * ip{i}")
    L += [f"dy[{n + j}] = qa{j}" for j in range(n)] + [f"dy[{j}] = y[{n + j}]" for j in range(n)]
    name, extra = "rhs", ""
    if record:
        name, extra = "rhs_record", ", TAU, TAUF, G, MH, TEN, UZ, JU, JZ"
        lines2, outs2 = dyn.kernel_inline("inverse", "gravity", sincos="sincos")
        L += _inline(lines2, n, qdd=[f"qa{j}" for j in range(n)])
        for i, k in enumerate(links):
            t = [Z.term(f"uCJ{i}_{j}", f"qa{j}") for j in range(n)]
            L += [f"T{i} = T0{i} + sus[{i}, 4] * ({Z.sum(t)})", f"TEN[{i}] = T{i}", f"UZ[{i}] = u{i}_2"]
            L += [f"JU[{i}, {j}] = Ju{i}_{j}" for j in range(n)]
            L += [f"JZ[{i}, {j}] = J{rows[k]}_2_{j}" for j in range(n)]
        for j in range(n):
            t = [Z.term(f"Ju{i}_{j}", f"T{i}") for i in range(m)]
            L += [f"inv{j} = {outs2['inverse'][j]}", f"G[{j}] = {outs2['gravity'][j]}",
                  f"MH[{j}] = inv{j} - G[{j}]", f"TAUF[{j}] = tf{j}", f"TAU[{j}] = inv{j} + tf{j} - ({Z.sum(t)})"]
    head = ['@njit(cache=_CACHE, error_model="numpy", inline="always")',
            f"def {name}(y, qr, qdr, qddr, tr, ih, cmd_psi, cmd_r, continuous, k, geo, servo, sus, gains, dy{extra}):",
            '    """ẏ at y (one scenario: k its kernel parameters, geo, servo, sus, gains its rig); reference',
            "    qr[tr, ih] (and rates); commands cmd_psi, cmd_r unless ``continuous`` (then cmd_r is written).\"\"\""]
    return "\n".join(head + ["    " + x for x in L]) + "\n"


def rig_source(dyn, links) -> str:
    """The whole generated module's source for the compiled dynamics ``dyn`` and cables on ``links``."""
    from ..rig.sim import SPEED_LIMIT_TAU  # lazy: loads numba

    rows = tuple(sorted(links).index(k) for k in links)
    head = ['"""zerog batched rig integrator — generated by zerog.study._compiled_rig; do not edit."""',
            "import math", "", "import numpy as np", "from numba import njit", "",
            f"INV_TAU_V = {1.0 / SPEED_LIMIT_TAU!r}  # 1 / zerog.rig.sim.SPEED_LIMIT_TAU",
            f"EPS_C = {COULOMB_SMOOTHING!r}  # zerog.arm.COULOMB_SMOOTHING",
            f"BIG_ANGLE = {BIG_ANGLE_SINCOS!r}", "",
            "_CACHE = True  # numba's on-disk cache (False when zerog compiles this module in memory)",
            f"STRUCTURE_KEY = {dyn.structure_key!r}", f"TEMPLATE_VERSION = {TEMPLATE_VERSION!r}",
            f"LINKS = {tuple(links)!r}", f"N_JOINTS = {dyn.n}", f"N_CABLES = {len(links)}",
            f"NROW = {len(links)}", f"PROW = {rows!r}", ""]
    parts = [dyn.kernel_source("points"), SINCOS_SOURCE, SINCOS, SERVO, rhs_source(dyn, links),
             rhs_source(dyn, links, record=True), INTEGRATE, RECORD]
    return "\n".join(head) + "\n" + "\n\n".join(parts)


def rig_module(dyn, links):
    """The generated module (``integrate``, ``record``) for the compiled dynamics ``dyn`` of an arm with its
    hooks and cables on ``links`` (0-based, in the rig's order); named by the hash of its source, so any
    change to the generator makes a new module."""
    links = tuple(int(k) for k in links)
    key0 = (str(cache_dir()), dyn.structure_key, links)
    with _LOCK:
        mod = _LOADED.get(key0)
        if mod is not None:
            return mod
        src = rig_source(dyn, list(links))
        stem = f"rigbatch_{hashlib.sha256(src.encode()).hexdigest()[:24]}"

        def check(m) -> bool:
            return getattr(m, "STRUCTURE_KEY", None) == dyn.structure_key and getattr(m, "LINKS", None) == links

        mod, _ = generated_module(stem, lambda: src, check=check)
        _LOADED[key0] = mod
    return mod
