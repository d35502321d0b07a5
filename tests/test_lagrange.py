"""Symbolic Lagrange dynamics (zerog.dynamics.lagrange), compiled and cached, against independent references.

References here never come from the code under test:

- the paper arm: torques from the paper's *printed* energies, Eq. 7 (K_a) and
  Eq. 8 (P_a), retyped in ``tests/helpers.py`` and put through a small sympy
  Euler–Lagrange there (Eq. 8's undefined ``a`` = the residual acceleration −δ·g);
- random arms: the numeric Lagrangian of ``tests/helpers.py``, built from
  ``zerog.frames``, ``zerog.com_jacobians`` and ``zerog.jacobian`` and the
  field's own parameters (M = Σ m JᵀJ + …, P from the world heights),
  differentiated by central differences;
- ∂τ/∂δ: the holding torque of the paper arm worked out by hand
  (:func:`test_symbolic_dtau_ddelta`);
- energy: K + P conserved by forward integration with solve_ivp, with P
  from ``zerog.com_positions`` / ``zerog.frames`` (``helpers.potential_energy``).

Every structure is derived and JIT-compiled once per session (the compiled
modules go to a temporary ZEROG_CACHE_DIR; later uses hit the in-memory cache).
"""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest

import zerog
from zerog.fields import Ground, Offload, Orbit

import sympy as sp
from helpers import HANG_S, numeric_lagrangian_tau, paper_printed_torques, potential_energy, random_arm

from zerog.dynamics.lagrange import (
    StructureMismatchError,
    compile_dynamics,
    derive,
)

DEG = math.pi / 180.0


@pytest.fixture(scope="module", autouse=True)
def cache_dir(tmp_path_factory):
    """A fresh cache directory for the compiled modules of this test module."""
    path = tmp_path_factory.mktemp("zerog_cache")
    old = os.environ.get("ZEROG_CACHE_DIR")
    os.environ["ZEROG_CACHE_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("ZEROG_CACHE_DIR", None)
    else:
        os.environ["ZEROG_CACHE_DIR"] = old


def _rel_err(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ---------------------------------------------------------------------------
# The paper arm against Eq. 7 / Eq. 8 as printed
# ---------------------------------------------------------------------------

P = zerog.arms.PAPER_DEFAULTS  # l1, l2, l3, R1, m1, m2, m3 (d3 is set to 0 below)


def _paper_cases():
    arm = zerog.paper_arm(d3=0.0)
    g = 9.81
    m2, m3 = arm.links[1].mass, arm.links[2].mass
    return arm, {
        # name: (field, M2, M3, a)
        "paper": (Offload.paper(arm, unloading_error=-0.005), m2, m3, 0.005 * g),
        "delta0": (Offload.paper(arm, unloading_error=0.0), m2, m3, 0.0),
        "ground": (Ground(), 0.0, 0.0, g),
        "orbit": (Orbit(), 0.0, 0.0, 0.0),
    }


def _states(rng, n, count, *, scale=1.0):
    q = rng.uniform(-math.pi, math.pi, size=(count, n))
    qd = rng.uniform(-scale, scale, size=(count, n))
    qdd = rng.uniform(-scale, scale, size=(count, n))
    return q, qd, qdd


def _uniform_acceleration(q0, T=60.0, count=121):
    """The paper's experiment: θ̈ = (0.5, −0.5, 1)°/s² from rest (D-H angles)."""
    acc = np.array([0.5, -0.5, 1.0]) * DEG
    t = np.linspace(0.0, T, count)[:, None]
    return q0 + 0.5 * acc * t**2, acc * t, np.broadcast_to(acc, (count, 3))


@pytest.mark.parametrize("case", ["paper", "delta0", "ground", "orbit"])
def test_paper_arm_matches_printed_eq7_eq8(case):
    """τ of the general model = τ from the printed K_a, P_a, at random states and along the paper's motion."""
    arm, cases = _paper_cases()
    field, M2, M3, a = cases[case]
    ref = functools.partial(paper_printed_torques, M2=M2, M3=M3, a=a)
    dyn = compile_dynamics(arm, field)
    rng = np.random.default_rng(7)
    q, qd, qdd = _states(rng, 3, 400)
    assert _rel_err(dyn.inverse(q, qd, qdd), ref(q, qd, qdd)) < 1e-10
    q, qd, qdd = _uniform_acceleration(np.array([0.2, -0.6, 0.9]))
    tau = dyn.inverse(q, qd, qdd)
    assert _rel_err(tau, ref(q, qd, qdd)) < 1e-10
    # at rest in orbit only M q̈ is left; on the ground gravity dominates
    if case == "orbit":
        assert np.all(np.abs(tau[0]) > 0)


def test_paper_parameters_as_inputs_shared_and_batched():
    """One compiled structure serves other numbers: p for δ = 0, and per-sample p for other arms."""
    arm, cases = _paper_cases()
    dyn = compile_dynamics(arm, cases["paper"][0])
    rng = np.random.default_rng(11)
    q, qd, qdd = _states(rng, 3, 50)
    # a shared parameter vector: δ = 0 through the δ = −0.005 code
    p0 = dyn.params(arm, cases["delta0"][0])
    assert p0[dyn.param_index("delta")] == 0.0
    ref0 = paper_printed_torques(q, qd, qdd, M2=arm.links[1].mass, M3=arm.links[2].mass, a=0.0)
    assert _rel_err(dyn.inverse(q, qd, qdd, p0), ref0) < 1e-10
    # per-sample parameters: the paper's arm and a longer, heavier arm 1, one row each
    arm_b = zerog.paper_arm(d3=0.0, l2=1.3, m2=4.5)
    field_b = Offload.paper(arm_b, unloading_error=-0.02)
    pb = np.stack([dyn.params(arm, cases["paper"][0]), dyn.params(arm_b, field_b)])  # (2, P)
    tau = dyn.inverse(q[:, None, :], qd[:, None, :], qdd[:, None, :], pb)  # (50, 2, 3)
    assert tau.shape == (50, 2, 3)
    ref_a = paper_printed_torques(q, qd, qdd, M2=arm.links[1].mass, M3=arm.links[2].mass, a=0.005 * 9.81)
    ref_b = paper_printed_torques(q, qd, qdd, M2=4.5, M3=arm.links[2].mass, a=0.02 * 9.81, l2=1.3, m2=4.5)
    assert _rel_err(tau[:, 0], ref_a) < 1e-10
    assert _rel_err(tau[:, 1], ref_b) < 1e-10
    # the same through the shared kernel
    assert _rel_err(dyn.inverse(q, qd, qdd, pb[1]), tau[:, 1]) < 1e-14


def test_params_reject_another_structure():
    arm, cases = _paper_cases()
    dyn = compile_dynamics(arm, cases["paper"][0])
    with pytest.raises(StructureMismatchError, match="field"):
        dyn.params(arm, Ground())
    with pytest.raises(StructureMismatchError, match="exact zeros"):
        dyn.params(zerog.paper_arm(d3=0.1), cases["paper"][0])  # d_3 was compiled as 0
    with pytest.raises(zerog.ShapeError):
        dyn.inverse(np.zeros(2), np.zeros(3), np.zeros(3))
    with pytest.raises(zerog.ShapeError):
        dyn.inverse(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(4))


# ---------------------------------------------------------------------------
# Structure of M, C, G
# ---------------------------------------------------------------------------


def test_mass_matrix_bias_gravity_consistent():
    """M symmetric positive definite; G = τ(q, 0, 0); C q̇ = τ(q, q̇, 0) − G; M e_j = τ(q, 0, e_j) − G."""
    arm, cases = _paper_cases()
    dyn = compile_dynamics(arm, cases["paper"][0])
    rng = np.random.default_rng(3)
    q, qd, _ = _states(rng, arm.n, 200)
    z = np.zeros_like(q)
    M = dyn.mass_matrix(q)
    assert M.shape == (200, arm.n, arm.n)
    assert np.array_equal(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
    G = dyn.gravity(q)
    assert _rel_err(G, dyn.inverse(q, z, z)) < 1e-13
    assert _rel_err(dyn.bias(q, qd), dyn.inverse(q, qd, z) - G) < 1e-12
    for j in range(arm.n):
        e = np.zeros(arm.n)
        e[j] = 1.0
        assert _rel_err(M[:, :, j], dyn.inverse(q, z, e) - G) < 1e-12
    # broadcasting: one state against many accelerations, a single sample as (n,), an empty batch
    tau = dyn.inverse(q[0], qd[0], np.eye(arm.n))
    assert tau.shape == (arm.n, arm.n)
    assert dyn.inverse(q[0], qd[0], z[0]).shape == (arm.n,)
    assert dyn.inverse(np.zeros((0, 3)), z[0], z[0]).shape == (0, 3)


def _skew_cases():
    arm, cases = _paper_cases()
    return {"paper": (arm, cases["paper"][0]), "random3": _random_arm_cases()["n3-standard-prismatic"],
            "random2-vertical": _random_arm_cases()["n2-modified-prismatic"]}


@pytest.mark.parametrize("name", ["paper", "random3", "random2-vertical"])
def test_mdot_minus_2c_is_skew(name):
    """Ṁ − 2C is skew-symmetric (M, C from derive(), C by Christoffel symbols; Ṁ by central differences);
    M is positive definite there, and the model's C q̇ and M are the compiled ones."""
    arm, field = _skew_cases()[name]
    dyn = compile_dynamics(arm, field)
    model = derive(arm, field)
    Mf = sp.lambdify([model.q], model.M, "numpy")
    Cf = sp.lambdify([model.q, model.qd], model.C, "numpy")
    rng = np.random.default_rng(5)
    q, qd, _ = _states(rng, arm.n, 20)
    q = np.clip(q, arm.qlim[:, 0], arm.qlim[:, 1])
    eps = 1e-6
    z = np.zeros(arm.n)
    for qi, qdi in zip(q, qd):
        M = np.array(Mf(qi), dtype=float)
        assert np.linalg.eigvalsh(M)[0] > 0
        Mdot = (np.array(Mf(qi + eps * qdi), dtype=float) - np.array(Mf(qi - eps * qdi), dtype=float)) / (2 * eps)
        C = np.array(Cf(qi, qdi), dtype=float)
        N = Mdot - 2 * C
        assert np.max(np.abs(N + N.T)) < 1e-7 * max(1.0, np.max(np.abs(Mdot)))
        G = dyn.inverse(qi, z, z)
        assert _rel_err(C @ qdi, dyn.inverse(qi, qdi, z) - G) < 1e-10
        assert _rel_err(M, (dyn.inverse(qi, z, np.eye(arm.n)) - G).T) < 1e-12


def test_model_tau_is_m_qdd_c_qd_g_and_latex():
    arm, cases = _paper_cases()
    model = derive(arm, cases["paper"][0])
    assert model.params == ()
    assert len(model.q) == len(model.qd) == len(model.qdd) == 3
    diff = sp.expand(model.tau - (model.M * sp.Matrix(model.qdd) + model.C * sp.Matrix(model.qd) + model.G))
    assert diff == sp.zeros(3, 1)
    # K = ½ q̇ᵀ M q̇, and G = ∂P/∂q
    qd = sp.Matrix(model.qd)
    assert sp.expand(model.K - (qd.T * model.M * qd)[0, 0] / 2) == 0
    for i in range(3):
        assert sp.simplify(sp.diff(model.P, model.q[i]) - model.G[i]) == 0
    tex = model.latex()
    assert set(tex) == {"M", "C", "G", "tau"}
    assert r"\dot{q}_{1}" in tex["C"] and r"\ddot{q}_{1}" in tex["tau"]
    with pytest.raises(KeyError, match="symbolic=True"):
        model.symbol("delta")


def test_symbolic_dtau_ddelta():
    """∂τ/∂δ of the paper arm equals minus the 1 g holding torque of the masses m + M.

    By hand (D-H angles, d3 = 0, links 2 and 3 point masses at mid-length, both
    suspended with M_k = m_k; the upright's mass sits on the vertical axis).
    With every moving link suspended, P = Σ_k (m_k + M_k) g z_k − (1 + δ)(m_k + M_k) g z_k
    = −δ Σ_k (m_k + M_k) g z_k, so at rest τ = ∂P/∂q = −δ · H(q), where H is the
    torque that holds the masses m + M in 1 g. The heights:

        z_2 = l1 + ½ l2 sin θ2,   z_3 = l1 + l2 sin θ2 + ½ l3 sin(θ2 + θ3)

    so H = g·(0,
              (m2 + M2) ½ l2 cos θ2 + (m3 + M3)(l2 cos θ2 + ½ l3 cos(θ2 + θ3)),
              (m3 + M3) ½ l3 cos(θ2 + θ3))
    and ∂τ/∂δ = −H(q), whatever q̇ and q̈ (δ enters P only).
    """
    arm, cases = _paper_cases()
    field = cases["paper"][0]
    model = derive(arm, field, symbolic=True)
    delta = model.symbol("delta")
    dtau = sp.diff(model.tau, delta)
    assert not (dtau.free_symbols & set(model.qd + model.qdd))
    # the numbers of this arm/field for every parameter symbol
    dyn = compile_dynamics(arm, field)
    values = dict(zip(dyn.param_names, dyn.p0))
    subs = {model.symbol(nm): values[nm] for nm in (s.name for s in model.params)}
    f = sp.lambdify([model.q], dtau.subs(subs), "numpy")
    g, l2, l3 = 9.81, P["l2"], P["l3"]
    m2 = M2 = P["m2"]
    m3 = M3 = P["m3"]
    rng = np.random.default_rng(9)
    for q in rng.uniform(-math.pi, math.pi, size=(25, 3)):
        c2, c23 = math.cos(q[1]), math.cos(q[1] + q[2])
        H = g * np.array([0.0,
                          (m2 + M2) * l2 / 2 * c2 + (m3 + M3) * (l2 * c2 + l3 / 2 * c23),
                          (m3 + M3) * l3 / 2 * c23])
        got = np.array(f(q), dtype=float).ravel()
        assert np.allclose(got, -H, rtol=1e-12, atol=1e-12)
    # and the compiled code agrees: τ(δ) at rest is linear in δ with that slope
    q = rng.uniform(-1, 1, size=(10, 3))
    z = np.zeros_like(q)
    p = dyn.p0.copy()
    i = dyn.param_index("delta")
    p[i] = 0.01
    t1 = dyn.inverse(q, z, z, p)
    p[i] = -0.03
    t2 = dyn.inverse(q, z, z, p)
    slope = (t1 - t2) / 0.04
    want = np.array([np.array(f(qi), dtype=float).ravel() for qi in q])
    assert _rel_err(slope, want) < 1e-9


# ---------------------------------------------------------------------------
# Random arms against a numeric Lagrangian from zerog's kinematics
# ---------------------------------------------------------------------------


def _random_arm_cases():
    h = math.pi / 2
    a2 = random_arm(21, 2, "modified", prismatic={1}, tilt=True, alphas=(0.7, -h))
    a3 = random_arm(22, 3, "standard", prismatic={0}, tilt=True, alphas=(-h, 1.1, 0.0))
    a4 = random_arm(23, 4, "modified", prismatic=set(), alphas=(h, 0.0, 0.0, h), full_inertia=False)
    a5 = random_arm(24, 5, "standard", prismatic={2}, dense=False, alphas=(0.0, h, 0.0, 0.0, h))
    a6 = random_arm(25, 6, "modified", prismatic={2}, dense=False, alphas=(h, 0.0, 0.0, -h, h, 0.0))
    return {
        "n2-modified-prismatic": (a2, Offload(added_mass=(0.7, 1.1), unloading_error=0.03, g=9.7,
                                              points=(None, (0.05, -0.1, 0.02)), added_mass_model="vertical")),
        "n3-standard-prismatic": (a3, Ground(g=9.81)),
        "n4-modified": (a4, Offload(added_mass=(0.0, 0.8, 0.0, 0.4), unloading_error=-0.01, suspended=(1, 3),
                                    points=(None, None, None, (0.1, 0.0, -0.05)))),
        "n5-standard-prismatic": (a5, Orbit()),
        "n6-modified-prismatic": (a6, Offload(added_mass=(0.0, 0.5, 0.0, 0.0, 0.1, 0.05), unloading_error=-0.005,
                                              suspended=(1, 4, 5))),
    }


@pytest.mark.parametrize("name", list(_random_arm_cases()))
def test_random_arm_against_numeric_lagrangian(name):
    arm, field = _random_arm_cases()[name]
    dyn = compile_dynamics(arm, field)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    q, qd, qdd = _states(rng, arm.n, 6)
    lo, hi = arm.qlim[:, 0], arm.qlim[:, 1]
    q = np.clip(q, lo, hi)
    tau = dyn.inverse(q, qd, qdd)
    ref = np.array([numeric_lagrangian_tau(arm, field, *s) for s in zip(q, qd, qdd)])
    assert _rel_err(tau, ref) < 1e-7
    # gravity alone, velocity alone
    z = np.zeros(arm.n)
    ref_g = numeric_lagrangian_tau(arm, field, q[0], z, z)
    if np.any(ref_g):
        assert _rel_err(dyn.inverse(q[0], z, z), ref_g) < 1e-7
    ref_v = numeric_lagrangian_tau(arm, field, q[1], qd[1], z) - numeric_lagrangian_tau(arm, field, q[1], z, z)
    assert _rel_err(dyn.inverse(q[1], qd[1], z) - dyn.inverse(q[1], z, z), ref_v) < 1e-7


def test_structure_key_ignores_values_but_not_zero_pattern():
    from zerog.dynamics.lagrange import structure_key

    arm, cases = _paper_cases()
    f = cases["paper"][0]
    assert structure_key(arm, f) == structure_key(zerog.paper_arm(d3=0.0, m2=7.0, l3=0.3),
                                                  Offload.paper(zerog.paper_arm(d3=0.0, m2=7.0), unloading_error=0.1))
    assert structure_key(arm, f) != structure_key(zerog.paper_arm(d3=0.1), f)
    assert structure_key(arm, f) != structure_key(arm, Offload.paper(arm, added_mass_model="vertical"))
    assert structure_key(arm, Ground()) == structure_key(arm, Ground(g=0.0))  # g is always an input


# ---------------------------------------------------------------------------
# Energy conservation with τ = 0
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["orbit", "ground", "offload-comoving", "offload-vertical"])
def test_energy_conserved_without_torque(case):
    from scipy.integrate import solve_ivp

    arm = zerog.paper_arm(d3=0.0)
    field = {
        "orbit": Orbit(),
        "ground": Ground(),
        "offload-comoving": Offload.paper(arm, unloading_error=-0.05),
        "offload-vertical": Offload.paper(arm, unloading_error=-0.05, added_mass_model="vertical"),
    }[case]
    dyn = compile_dynamics(arm, field)
    n = arm.n
    eye = np.eye(n)

    def parts(q, qd):
        # one call: rows (q, 0, 0) -> G, (q, q̇, 0) -> G + h, (q, 0, e_j) -> G + M e_j
        Q = np.broadcast_to(q, (n + 2, n))
        QD = np.zeros((n + 2, n))
        QD[1] = qd
        QDD = np.zeros((n + 2, n))
        QDD[2:] = eye
        T = dyn.inverse(Q, QD, QDD)
        G = T[0]
        return (T[2:] - G).T, T[1] - G, G

    def rhs(t, y):
        q, qd = y[:n], y[n:]
        M, h, G = parts(q, qd)
        return np.concatenate([qd, np.linalg.solve(M, -(h + G))])

    y0 = np.array([0.3, -0.4, 0.8, 0.6, -0.5, 0.9])
    sol = solve_ivp(rhs, (0.0, 10.0), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False,
                    t_eval=np.linspace(0, 10, 101))
    assert sol.success
    q, qd = sol.y[:n].T, sol.y[n:].T
    K = np.array([0.5 * v @ parts(x, v)[0] @ v for x, v in zip(q, qd)])
    Pot = potential_energy(arm, field, q)
    E = K + Pot
    scale = np.max(K) + np.max(np.abs(Pot))
    assert np.max(np.abs(E - E[0])) < 1e-8 * scale
    assert np.ptp(K) > 1e-6 * scale or case == "orbit"  # it really moved energy around


# ---------------------------------------------------------------------------
# The disk cache
# ---------------------------------------------------------------------------


def test_second_process_imports_the_cached_module_without_sympy(cache_dir):
    arm, cases = _paper_cases()
    dyn = compile_dynamics(arm, cases["ground"][0])
    want = dyn.inverse([0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9])
    assert dyn.source.parent == cache_dir and dyn.source.exists()
    assert not list(cache_dir.glob("*.tmp"))
    code = textwrap.dedent(
        """
        import json, sys
        import zerog
        from zerog.dynamics.lagrange import compile_dynamics
        had_sympy = "sympy" in sys.modules
        dyn = compile_dynamics(zerog.paper_arm(d3=0.0), zerog.Ground())
        tau = dyn.inverse([0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9])
        print(json.dumps(tau.tolist()), had_sympy or "sympy" not in sys.modules)
        """
    )
    env = dict(os.environ, ZEROG_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=HANG_S, check=True)
    tau_s, no_sympy = out.stdout.rsplit(maxsplit=1)
    assert np.array_equal(np.array(json.loads(tau_s)), want)
    assert no_sympy == "True", "a cache hit must not import sympy"  # (its time: benchmarks/derivation.py)


@pytest.mark.parametrize("name", sorted(_random_arm_cases()))
def test_lagrange_equals_newton_euler_on_random_arms(name):
    """The two engines, derived independently (energies and sympy vs the Newton–Euler recursion),
    agree to 1e-10 on random arms: 2–6 joints, both conventions, prismatic joints, full random
    inertias, tilted bases, own suspension points; Orbit, Ground and both Offload models among them."""
    arm, field = _random_arm_cases()[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()) + 1)
    q, qd, qdd = _states(rng, arm.n, 50)
    q = np.clip(q, arm.qlim[:, 0], arm.qlim[:, 1])
    lag = compile_dynamics(arm, field).inverse(q, qd, qdd)
    ne = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    assert _rel_err(lag, ne) < 1e-10
    assert np.array_equal(zerog.inverse_dynamics(arm, field, q, qd, qdd, method="lagrange"), lag)
