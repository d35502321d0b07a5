"""Physically consistent inertial parameters: each link's pseudo-inertia matrix positive semidefinite.

P. M. Wensing, S. Kim & J.-J. E. Slotine, "Linear matrix inequalities for physically consistent inertial parameter
identification: a statistical perspective on the mass distribution", IEEE Robotics and Automation Letters 3(1),
2018 (arXiv 2017): a link's ten standard parameters (mass m, first moment h = m·c, inertia Ī about the frame's
origin) come from a real, non-negative mass distribution ρ only if its pseudo-inertia

    J = ∫ [x; 1][x; 1]ᵀ dρ = [[Σ, h], [hᵀ, m]],   Σ = ½·tr(Ī)·1 − Ī  (the second moments ∫ x xᵀ dρ),

is positive semidefinite. J is linear in the parameters, so least squares under J ⪰ 0 for every link is a
semidefinite programme; here it is solved with cvxpy (CLARABEL, the default conic solver) over every parameter of
the inertial regressor (links, rig, joints), the rig's and joints' physical bounds (``BOUNDS``) as box constraints.

The objective is the identification's weighted least squares (the same noise-compensated normal equations as
:func:`zerog.groundtest.identification.identify`, columns scaled to unit norm) plus a small ridge
``RIDGE`` × (largest scaled normal-matrix eigenvalue) × ‖θ − θ_design‖² in scaled units, which fixes the directions
the motion does not determine (the standard parameters outside the base set) at their designs instead of leaving the
solver to pick any point of that null space; its effect on the identified directions is of order ``RIDGE`` × the
condition number squared (reported).

A constraint is *active* when the constrained solution's pseudo-inertia has an eigenvalue within ``ACTIVE_TOL`` of
its largest (it rests on the PSD cone's boundary); the result names each such link, and each active box bound,
with the unconstrained estimate's smallest eigenvalue beside it: never silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..linalg import guarded
from .identification import BOUNDS, label

__all__ = ["pseudo_inertia", "PhysicalFit", "physical_fit", "RIDGE", "ACTIVE_TOL"]

#: relative weight of the ridge that pins the undetermined directions to the design (see the module docstring)
RIDGE = 1e-6
#: a pseudo-inertia eigenvalue below ACTIVE_TOL × its largest (or a bound within it, relative to the scale) is active
ACTIVE_TOL = 1e-6

_ORDER = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")


def pseudo_inertia(v: dict) -> np.ndarray:
    """The 4×4 pseudo-inertia of a link from its standard parameters ``v`` (keys XX…ZZ, MX, MY, MZ, M; inertia about
    the link frame's origin, kg·m²; first moments kg·m; mass kg). Shape (4, 4), SI."""
    I = np.array([[v["XX"], v["XY"], v["XZ"]], [v["XY"], v["YY"], v["YZ"]], [v["XZ"], v["YZ"], v["ZZ"]]], float)
    S = 0.5 * np.trace(I) * np.eye(3) - I
    h = np.array([v["MX"], v["MY"], v["MZ"]], float)
    J = np.zeros((4, 4))
    J[:3, :3], J[:3, 3], J[3, :3], J[3, 3] = S, h, h, v["M"]
    return J


@dataclass(frozen=True, eq=False)
class PhysicalFit:
    """The physically consistent fit.

    theta : (p,) every parameter, in ``keys``' order (SI);  keys : the inertial regressor's keys
    links : the 0-based links with inertial parameters
    min_eig_unconstrained, min_eig : (len(links),) the smallest eigenvalue of each link's pseudo-inertia, for the
        unconstrained estimate given and for this fit (kg·m² scale units mixed as J's entries are)
    active : text per active constraint ("link 2 pseudo-inertia: …", "suspension 1 hook_mass lower bound 0 kg")
    rss_increase : relative increase of the weighted residual sum of squares over the unconstrained fit
    status : the solver's status
    """

    theta: np.ndarray
    keys: tuple
    links: tuple[int, ...]
    min_eig_unconstrained: np.ndarray
    min_eig: np.ndarray
    active: tuple[str, ...]
    rss_increase: float
    status: str

    def values(self, link: int) -> dict:
        return {name: float(self.theta[self.keys.index(("l", link, name))]) for name in _ORDER}

    def describe(self) -> dict:
        return {"method": "least squares with every link's pseudo-inertia positive semidefinite (Wensing, Kim & "
                          "Slotine 2017), an SDP solved by cvxpy; rig and joint parameters within their physical "
                          f"bounds; ridge {RIDGE:g} toward the design in the undetermined directions",
                "solver_status": self.status,
                "links": [{"link": j + 1, "pseudo_inertia_min_eigenvalue_unconstrained": float(a),
                           "pseudo_inertia_min_eigenvalue": float(b),
                           "physically_consistent_unconstrained": bool(a >= 0),
                           **{name: self.values(j)[name] for name in _ORDER}}
                          for j, a, b in zip(self.links, self.min_eig_unconstrained, self.min_eig)],
                "active_constraints": list(self.active),
                "rss_increase_over_unconstrained": self.rss_increase,
                "parameters": {label(k): float(v) for k, v in zip(self.keys, self.theta)}}


def _min_eigs(theta, keys, links):
    out = []
    for j in links:
        v = {name: theta[keys.index(("l", j, name))] for name in _ORDER}
        out.append(float(np.linalg.eigvalsh(pseudo_inertia(v))[0]))
    return np.array(out)


@guarded("the physically consistent fit (zerog.groundtest.consistency.physical_fit)")
def physical_fit(arm, design, model, tau, *, weights=None, noise_gram=None, theta_unconstrained=None) -> PhysicalFit:
    """Least squares of the inertial regressor ``model`` = (Y (K, n, p), keys, τ_arm) of
    :func:`zerog.groundtest.identification.regressor` (``inertial=True``) against ``tau`` (K, n), every link's
    pseudo-inertia PSD and the rig's and joints' parameters within BOUNDS (module docstring).

    weights : (n,) per-joint row weights (1/σ_j; default 1);  noise_gram : (n, p+1, p+1) the regressor noise's Gram
    matrices to remove (bias compensation), or None;  theta_unconstrained : (p,) the unconstrained estimate whose
    pseudo-inertias are reported beside (default: the plain least-squares solution, minimum norm).
    """
    import cvxpy as cp

    Y, keys, tau_arm = model
    keys = tuple(keys)
    K, n, p = Y.shape
    links = tuple(sorted({k[1] for k in keys if k[0] == "l"}))
    if not links:
        raise IdentificationError("physical_fit: the model has no link inertial parameters; expected the regressor "
                                  "built with inertial=True")
    w = np.ones(n) if weights is None else np.asarray(weights, float)
    y = np.asarray(tau, float) - tau_arm
    Z = np.concatenate([Y, y[..., None]], axis=-1)
    G = np.einsum("i,kia,kib->ab", w**2, Z, Z)
    if noise_gram is not None:
        G = G - np.einsum("i,iab->ab", w**2, np.asarray(noise_gram, float))
    A, b = G[:p, :p], G[:p, p]
    sc = np.sqrt(np.abs(np.diag(A)))
    sc = np.where(sc > 1e-300, sc, 1.0)
    As = A / np.outer(sc, sc)
    bs = b / sc
    lam, V = np.linalg.eigh(0.5 * (As + As.T))
    lam = np.clip(lam, 0.0, None)
    prior = design.theta(arm)
    th0 = np.array([prior[k] for k in keys])
    if theta_unconstrained is None:
        theta_unconstrained = (np.linalg.pinv(As, rcond=1e-12) @ bs) / sc
    rho = RIDGE * float(lam[-1])
    # ‖R x − r‖² = xᵀAs x − 2 bsᵀx + const, R = diag(√λ)Vᵀ, r = diag(1/√λ)Vᵀbs where λ > 0
    pos = lam > 1e-14 * lam[-1]
    R = (np.sqrt(lam[pos])[:, None] * V[:, pos].T)
    r = (V[:, pos].T @ bs) / np.sqrt(lam[pos])
    # in physical units (the PSD entries are then kg·m², kg·m, kg), the objective divided by its largest curvature
    scale = 1.0 / float(lam[-1])
    theta = cp.Variable(p)
    Rs = R * sc[None, :] * np.sqrt(scale)
    obj = cp.sum_squares(Rs @ theta - r * np.sqrt(scale)) + rho * scale * cp.sum_squares(cp.multiply(sc, theta - th0))
    cons = []
    for j in links:
        e = {name: theta[keys.index(("l", j, name))] for name in _ORDER}
        tr = 0.5 * (e["XX"] + e["YY"] + e["ZZ"])
        J = cp.bmat([[tr - e["XX"], -e["XY"], -e["XZ"], e["MX"]],
                     [-e["XY"], tr - e["YY"], -e["YZ"], e["MY"]],
                     [-e["XZ"], -e["YZ"], tr - e["ZZ"], e["MZ"]],
                     [e["MX"], e["MY"], e["MZ"], e["M"]]])
        cons.append(0.5 * (J + J.T) >> 0)
    boxes = []
    for i, k in enumerate(keys):
        if k[0] == "l":
            continue
        lo, hi = BOUNDS.get(k[2], (-np.inf, np.inf))
        if np.isfinite(lo):
            cons.append(theta[i] >= lo)
            boxes.append((i, lo, "lower"))
        if np.isfinite(hi):
            cons.append(theta[i] <= hi)
            boxes.append((i, hi, "upper"))
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver="CLARABEL")
    if theta.value is None:
        raise IdentificationError(f"physical_fit: the SDP solver ended with status {prob.status!r}; expected an "
                                  f"optimal solution")
    th = np.asarray(theta.value, float)
    me_u = _min_eigs(np.asarray(theta_unconstrained, float), list(keys), links)
    me = _min_eigs(th, list(keys), links)
    active = []
    for j, a, m_ in zip(links, me_u, me):
        v = {name: th[keys.index(("l", j, name))] for name in _ORDER}
        big = float(np.linalg.eigvalsh(pseudo_inertia(v))[-1])
        if m_ <= ACTIVE_TOL * max(big, 1e-300):
            active.append(f"link {j + 1} pseudo-inertia ⪰ 0 active: its smallest eigenvalue is {m_:.3g} (largest "
                          f"{big:.3g}); the unconstrained estimate's is {a:.3g}"
                          + (" (not physically consistent)" if a < 0 else ""))
    tu = np.asarray(theta_unconstrained, float)
    for i, bound, side in boxes:
        s_ = max(abs(th0[i]), abs(th[i]), 1.0 / sc[i])
        if abs(th[i] - bound) <= ACTIVE_TOL * s_ * 10:
            active.append(f"{label(keys[i])} {side} bound {bound:g} active (unconstrained estimate {tu[i]:.4g})")

    def rss(t):
        z = np.append(t, -1.0)
        return float(z @ G @ z)

    r0 = rss(tu)
    return PhysicalFit(th, keys, links, me_u, me, tuple(active), (rss(th) - r0) / max(abs(r0), 1e-300),
                       str(prob.status))
