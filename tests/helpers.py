"""Helpers shared by the test files: generators and independent references, each written once.

- :func:`random_q`, :func:`random_arm`, :func:`random_rotation`: draws;
- :func:`paper_printed_torques`: τ from the seed paper's *printed* Eq. 7 (K_a) and
  Eq. 8 (P_a), retyped here and put through a sympy Euler–Lagrange of this module's
  own — the reference for every check of the paper arm's dynamics;
- :func:`numeric_lagrangian_tau`, :func:`potential_energy`: a Lagrangian built from
  zerog's kinematics only (frames and Jacobians, themselves checked against the
  paper's printed matrices and finite differences) and from the field's own
  parameters (δ, g, M_k, suspension points), never from ``zerog.fields.loads`` or
  the dynamics engines;
- :func:`mj_inverse`: MuJoCo's inverse dynamics of a model loaded by MuJoCo itself.

Nothing here takes a reference value from the code under test.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import tomllib
from functools import lru_cache

import numpy as np

import zerog
from zerog import Arm, Ground, Link, Offload, Orbit
from zerog.scenario import builtin_path, from_data

# ---------------------------------------------------------------------------
# draws
# ---------------------------------------------------------------------------

#: The timeout of a subprocess a test starts, s: a guard against a hang, never a speed limit. Sized for a
#: 2-core machine at load 8, where a first numba compilation alone can take minutes (issue 19 item 7).
HANG_S = 1800


def random_q(arm, rng, shape=()):
    """Joint values drawn uniformly inside the limits (±π where a joint has none)."""
    lim = arm.qlim
    lo = np.where(np.isfinite(lim[:, 0]), lim[:, 0], -np.pi)
    hi = np.where(np.isfinite(lim[:, 1]), lim[:, 1], np.pi)
    return rng.uniform(lo, hi, size=tuple(shape) + (arm.n,))


def random_rotation(rng) -> np.ndarray:
    """A rotation matrix drawn uniformly (QR of a Gaussian matrix, signs fixed, det = +1)."""
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def _inertia(rng, full: bool):
    principal = rng.uniform(1.0, 2.0, size=3) * rng.uniform(0.01, 0.1)  # ratio ≤ 2: triangle-safe
    if not full:
        return tuple(principal)
    R = random_rotation(rng)
    return R @ np.diag(principal) @ R.T


def random_arm(rng, n: int, convention: str = "standard", *, prismatic=None, dense: bool = True, tilt: bool = False,
               alphas=None, full_inertia: bool = True) -> Arm:
    """A random arm of n links.

    rng : a numpy Generator or an int seed. prismatic : the 0-based indices of prismatic joints
    (default: the middle one, n // 2). dense : generic twists, θ offsets, d offsets and centres
    of mass; else the zero pattern of catalogue arms (twists 0 or ±90°, few offsets). alphas :
    fixes the twists. tilt : a random base pose. full_inertia : a rotated (non-diagonal) inertia.
    """
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    prismatic = {n // 2} if prismatic is None else set(prismatic)
    links = []
    for i in range(n):
        joint = "prismatic" if i in prismatic else "revolute"
        if dense:
            alpha = float(rng.choice([0.0, math.pi / 2, -math.pi / 2, rng.uniform(-math.pi, math.pi)]))
            com = tuple(rng.uniform(-0.3, 0.3, size=3))
            theta, d = float(rng.uniform(-1, 1)), float(rng.uniform(-0.4, 0.4))
            a = float(rng.uniform(-0.6, 0.6))
        else:
            alpha = float(rng.choice([0.0, math.pi / 2, -math.pi / 2]))
            com = (float(rng.uniform(-0.2, 0.2)), 0.0, float(rng.choice([0.0, 0.05])))
            theta, d = 0.0, float(rng.choice([0.0, 0.15]))
            a = float(rng.uniform(0.1, 0.5))
        if alphas is not None:
            alpha = alphas[i]
        links.append(Link(a=a, alpha=alpha, d=d, theta=theta, joint=joint, mass=float(rng.uniform(0.5, 4.0)), com=com,
                          inertia=_inertia(rng, dense and full_inertia),
                          limits=(-1.0, 1.0) if joint == "prismatic" else (-math.pi, math.pi), name=f"r{i + 1}"))
    base = np.eye(4)
    if tilt:
        base[:3, :3] = random_rotation(rng)
        base[:3, 3] = rng.uniform(-1, 1, size=3)
    return Arm(links, convention=convention, base=base)


def random_fields(rng, arm) -> dict:
    """Every kind of field on a random arm: orbit, ground (g = 9.5), and offloads with random added masses
    at random points, comoving and vertical-only."""
    n = arm.n
    M = tuple(rng.uniform(0, 2, n))
    pts = tuple(tuple(rng.uniform(-0.2, 0.2, 3)) for _ in range(n))
    return {
        "orbit": Orbit(),
        "ground": Ground(9.5),
        "comoving": Offload(added_mass=M, unloading_error=-0.02, points=pts),
        "vertical": Offload(added_mass=M, unloading_error=0.03, points=pts, added_mass_model="vertical"),
    }


# ---------------------------------------------------------------------------
# the paper's printed equations, by Euler–Lagrange
# ---------------------------------------------------------------------------


@lru_cache(maxsize=32)
def _printed_lambda(l1, l2, l3, R1, m1, m2, m3, M2, M3, a):
    import sympy as sp

    th = sp.symbols("th1:4")
    thd = sp.symbols("thd1:4")
    thdd = sp.symbols("thdd1:4")
    t1, t2, t3 = th
    d1, d2, d3 = thd
    half, quarter, eighth = sp.Rational(1, 2), sp.Rational(1, 4), sp.Rational(1, 8)
    K = (quarter * m1 * R1**2 * d1**2
         + eighth * (m2 + M2) * l2**2 * sp.sin(t2) ** 2 * d1**2
         + eighth * (m2 + M2) * l2**2 * d2**2
         + half * (m3 + M3) * (l2 * sp.sin(t2) + half * l3 * sp.sin(t2 + t3)) ** 2 * d1**2
         + half * (m3 + M3) * l2**2 * d2**2
         + eighth * (m3 + M3) * l3**2 * (d2 + d3) ** 2
         + half * (m3 + M3) * l2 * l3 * sp.cos(t3) * (d2**2 + d2 * d3))
    P = (half * m1 * a * l1
         + (m2 + M2) * a * (l1 - half * l2 * sp.cos(t2))
         + (m3 + M3) * a * l1
         - (m3 + M3) * a * l2 * sp.cos(t2)
         - half * (m3 + M3) * a * l3 * sp.cos(t2 + t3))
    L = K - P
    tau = []
    for i in range(3):
        p_i = sp.diff(L, thd[i])
        ddt = sum(sp.diff(p_i, thd[j]) * thdd[j] + sp.diff(p_i, th[j]) * thd[j] for j in range(3))
        tau.append(ddt - sp.diff(L, th[i]))
    return sp.lambdify([th, thd, thdd], tau, "numpy")


def paper_printed_torques(q_dh, qd, qdd, *, M2: float, M3: float, a: float, **over) -> np.ndarray:
    """τ (..., 3) of the paper arm from its printed energies, at D-H angles ``q_dh``.

    Eq. 7: K_a = ¼ m1 R1² θ̇1² + ⅛ (m2+M2) l2² sin²θ2 θ̇1² + ⅛ (m2+M2) l2² θ̇2²
                 + ½ (m3+M3) [l2 sinθ2 + ½ l3 sin(θ2+θ3)]² θ̇1² + ½ (m3+M3) l2² θ̇2²
                 + ⅛ (m3+M3) l3² (θ̇2+θ̇3)² + ½ (m3+M3) l2 l3 cosθ3 (θ̇2² + θ̇2 θ̇3)
    Eq. 8: P_a = ½ m1 a l1 + (m2+M2) a (l1 − ½ l2 cosθ2) + (m3+M3) a l1
                 − (m3+M3) a l2 cosθ2 − ½ (m3+M3) a l3 cos(θ2+θ3)
    τ_i = d/dt ∂L/∂θ̇_i − ∂L/∂θ_i with L = K_a − P_a (Eq. 10–12). θ here is the paper's
    (θ2 from the downward vertical): θ2 = θ2_DH + π/2, written out below rather than taken
    from zerog. Eq. 8's undefined ``a`` is the field's residual acceleration (−δ·g under an
    offload, g on the ground, 0 in orbit). Lengths and masses default to zerog's
    PAPER_DEFAULTS (the paper prints none); ``over`` replaces any of l1, l2, l3, R1, m1, m2, m3.
    """
    p = {**zerog.arms.PAPER_DEFAULTS, **over}
    f = _printed_lambda(*(float(p[k]) for k in ("l1", "l2", "l3", "R1", "m1", "m2", "m3")),
                        float(M2), float(M3), float(a))
    q, qd, qdd = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (q_dh, qd, qdd)))
    qp = q.copy()
    qp[..., 1] = qp[..., 1] + math.pi / 2
    out = f(qp.T, qd.T, qdd.T)
    return np.stack([np.broadcast_to(np.asarray(o, dtype=float), q.shape[:-1]) for o in out], axis=-1)


# ---------------------------------------------------------------------------
# a numeric Lagrangian from the kinematics and the field's own parameters
# ---------------------------------------------------------------------------


def _g(field) -> float:
    return 0.0 if isinstance(field, Orbit) else float(field.g)


def _suspensions(arm, field):
    """(k, point in link frame k, M_k) of each suspended link, straight from the Offload's attributes."""
    if not isinstance(field, Offload):
        return []
    ks = range(arm.n) if field.suspended is None else field.suspended
    out = []
    for k in ks:
        given = None if field.points is None else field.points[k]
        out.append((k, np.array(arm.links[k].com if given is None else given, dtype=float), field.added_mass[k]))
    return out


def potential_energy(arm, field, q) -> np.ndarray:
    """P(q) (...,): Σ m_k·g·z_k + over suspended links M_k·g·z_p − (1 + δ)(m_k + M_k)·g·z_p.

    The unloading force (1 + δ)(m + M)·g is constant and vertical, so it has the potential
    −F·z_p at its point p (DESIGN.md's compound field)."""
    g = _g(field)
    P = g * np.sum(arm.masses * zerog.com_positions(arm, q)[..., 2], axis=-1)
    if isinstance(field, Offload):
        F = zerog.frames(arm, q)
        for k, pt, Mk in _suspensions(arm, field):
            zp = (F[..., k + 1, :3, :3] @ pt + F[..., k + 1, :3, 3])[..., 2]
            P = P + Mk * g * zp - (1 + field.unloading_error) * (arm.links[k].mass + Mk) * g * zp
    return P


def numeric_mass_matrix(arm, field, q) -> np.ndarray:
    """M(q) at one posture: Σ m·JvᵀJv + Jωᵀ(R I Rᵀ)Jω over the links, plus each device's point mass M_k:
    M_k·JpᵀJp ('comoving') or M_k·Jp,zᵀJp,z ('vertical', inertia only along the cable)."""
    n = arm.n
    F = zerog.frames(arm, q)
    J = zerog.com_jacobians(arm, q)
    M = np.zeros((n, n))
    for k, lk in enumerate(arm.links):
        R = F[k + 1, :3, :3]
        Jv, Jw = J[k, :3], J[k, 3:]
        M += lk.mass * Jv.T @ Jv + Jw.T @ (R @ lk.I @ R.T) @ Jw
    for k, pt, Mk in _suspensions(arm, field):
        Jp = zerog.jacobian(arm, q, link=k, point=pt)[:3]
        M += Mk * (Jp.T @ Jp if field.added_mass_model == "comoving" else np.outer(Jp[2], Jp[2]))
    return M


def numeric_lagrangian_tau(arm, field, q, qd, qdd, eps: float = 1e-5) -> np.ndarray:
    """τ = M q̈ + Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q + ∂P/∂q at one state, the derivatives by central differences
    (error O(eps²) ≈ 1e-10 of the terms, plus rounding ≈ 1e-16/eps)."""
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    n = arm.n
    M = numeric_mass_matrix(arm, field, q)
    Mdot = (numeric_mass_matrix(arm, field, q + eps * qd) - numeric_mass_matrix(arm, field, q - eps * qd)) / (2 * eps)
    dK = np.zeros(n)
    G = np.zeros(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        dK[i] = qd @ (numeric_mass_matrix(arm, field, q + e) - numeric_mass_matrix(arm, field, q - e)) @ qd / (2 * eps)
        G[i] = (potential_energy(arm, field, q + e) - potential_energy(arm, field, q - e)) / (2 * eps)
    return M @ qdd + Mdot @ qd - 0.5 * dK + G


def holding_torque(arm, masses, q, g: float = zerog.fields.G_STANDARD) -> np.ndarray:
    """1 g torque holding point masses ``masses`` at each link's centre of mass: Σ_k m_k·g·∂z_k/∂q."""
    Jc = zerog.com_jacobians(arm, q)  # (..., n, 6, n)
    return np.einsum("k,...kj->...j", np.asarray(masses) * g, Jc[..., :, 2, :])


# ---------------------------------------------------------------------------
# MuJoCo
# ---------------------------------------------------------------------------


def mj_inverse(model, q, qd, qdd) -> np.ndarray:
    """MuJoCo's qfrc_inverse (mj_inverse), sample by sample, for a model MuJoCo loaded itself."""
    import mujoco

    d = mujoco.MjData(model)
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[i], qd[i], qdd[i]
        mujoco.mj_inverse(model, d)
        out[i] = d.qfrc_inverse
    return out


# ---------------------------------------------------------------------------
# scenarios
# ---------------------------------------------------------------------------


def paper_rig_variant(changes: dict, *, duration: float, samples: int, file: str, crosscheck: bool | None = None):
    """The shipped paper-rig scenario with ``changes`` applied: {"a__b__0__c": value} sets a.b[0].c
    (a digit is a 0-based list index). The [field] keys the rig derives are dropped, so changes to the
    rig's unloaders are not contradicted; ``crosscheck`` sets run.crosscheck where given."""
    d = copy.deepcopy(tomllib.loads(builtin_path("paper-rig").read_text(encoding="utf-8")))
    for k in ("unloading_error", "suspended_links", "added_mass", "added_mass_model"):  # the rig's field
        d.get("field", {}).pop(k, None)
    if crosscheck is not None:
        d["run"]["crosscheck"] = crosscheck
    d["trajectory"]["duration"], d["trajectory"]["samples"] = duration, samples
    for path, v in changes.items():
        node = d
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
        node[keys[-1]] = v
    return from_data(d, file=file)


def csv_module_text(header, rows) -> bytes:
    """The reference for zerog's CSV files: Python's csv writer, each number as repr(float) (what
    zerog.report.files.csv_bytes documents)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([repr(float(x)) for x in row])
    return buf.getvalue().encode("utf-8")
