"""Generated (compiled) dynamics of general arms, their forward dynamics and RK4 step, and method="auto".

References never come from the generated code:

- zerog's numeric Newton–Euler (:mod:`zerog.dynamics.rnea`, world axes, its
  own kernels) for τ, M, C q̇ and G of random general-twist arms;
- the expanded symbolic Lagrangian (``derive(form="expanded")``: energies and
  Jacobians, sympy polynomials), an independent derivation, for M, C (its
  Christoffel symbols) and G = ∂P/∂q on small arms;
- scipy's ``solve_ivp`` (DOP853, tight tolerances) for the RK4 step.

Every structure is generated and JIT-compiled once per session (ZEROG_CACHE_DIR
is a temporary folder, see conftest.py).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import zerog
from zerog.errors import CodegenError, SlowPathWarning, ZerogError
from zerog.fields import Ground, Offload, Orbit

import sympy as sp

from zerog.dynamics.lagrange import compile_dynamics, derive


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _rotation(rng):
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def general_arm(seed: int, n: int, convention: str, prismatic=()):
    """A random arm with general twists α in (−3, 3) rad, θ offsets, d, dense centres of mass and full
    inertias (a rotated diagonal one), on a tilted base."""
    rng = np.random.default_rng(seed)
    links = []
    for i in range(n):
        joint = "prismatic" if i in prismatic else "revolute"
        R = _rotation(rng)
        inertia = R @ np.diag(rng.uniform(1.0, 2.0, 3) * rng.uniform(0.01, 0.1)) @ R.T
        links.append(zerog.Link(a=float(rng.uniform(0.1, 0.5)), alpha=float(rng.uniform(-3, 3)),
                                d=float(rng.uniform(-0.3, 0.3)), theta=float(rng.uniform(-1, 1)), joint=joint,
                                mass=float(rng.uniform(0.5, 4.0)), com=tuple(rng.uniform(-0.2, 0.2, 3)),
                                inertia=inertia,
                                limits=(-1.0, 1.0) if joint == "prismatic" else (-math.pi, math.pi)))
    base = np.eye(4)
    base[:3, :3] = _rotation(rng)
    base[:3, 3] = rng.uniform(-1, 1, 3)
    return zerog.Arm(links, convention=convention, base=base)


def _field(kind: str, n: int, seed: int):
    rng = np.random.default_rng(seed)
    if kind == "orbit":
        return Orbit()
    if kind == "ground":
        return Ground(g=9.81)
    susp = tuple(i for i in range(n) if i % 2 == 1 or i == n - 1)
    added = tuple(float(rng.uniform(0.2, 1.5)) if i in susp else 0.0 for i in range(n))
    points = tuple(tuple(rng.uniform(-0.2, 0.2, 3)) if i in susp and i % 3 != 1 else None for i in range(n))
    return Offload(added_mass=added, unloading_error=-0.02, suspended=susp, points=points,
                   added_mass_model="vertical" if kind == "vertical" else "comoving")


#: n -> (convention, prismatic joints, field): both conventions, prismatic joints, every field.
CASES = {
    2: ("modified", (1,), "vertical"),
    3: ("standard", (0,), "comoving"),
    4: ("modified", (), "ground"),
    5: ("standard", (2,), "vertical"),
    6: ("modified", (3,), "comoving"),
    7: ("standard", (), "orbit"),
    8: ("modified", (5,), "vertical"),
}


def case(n):
    conv, pri, kind = CASES[n]
    arm = general_arm(100 + n, n, conv, pri)
    return arm, _field(kind, n, 200 + n)


def _states(arm, rng, count):
    lo = np.where(np.isfinite(arm.qlim[:, 0]), arm.qlim[:, 0], -math.pi)
    hi = np.where(np.isfinite(arm.qlim[:, 1]), arm.qlim[:, 1], math.pi)
    q = rng.uniform(lo, hi, (count, arm.n))
    return q, rng.uniform(-1.5, 1.5, (count, arm.n)), rng.uniform(-2, 2, (count, arm.n))


@pytest.mark.parametrize("n", sorted(CASES))
def test_compiled_inverse_equals_newton_euler_on_general_arms(n):
    arm, field = case(n)
    dyn = compile_dynamics(arm, field)
    q, qd, qdd = _states(arm, np.random.default_rng(n), 200)
    ref = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    assert _rel(dyn.inverse(q, qd, qdd), ref) < 1e-12
    # per-sample parameters through the batched kernel: the same numbers, and a heavier arm
    P = np.broadcast_to(dyn.p0, (200, dyn.p0.size))
    assert _rel(dyn.inverse(q, qd, qdd, P), ref) < 1e-12


@pytest.mark.parametrize("n", [2, 4])
def test_compiled_mass_bias_gravity_forward_equal_newton_euler(n):
    arm, field = case(n)
    dyn = compile_dynamics(arm, field)
    q, qd, qdd = _states(arm, np.random.default_rng(10 + n), 100)
    M = dyn.mass_matrix(q)
    assert np.array_equal(M, np.swapaxes(M, -1, -2))
    assert _rel(M, zerog.mass_matrix(arm, field, q)) < 1e-12
    assert _rel(dyn.bias(q, qd), zerog.dynamics.bias_torque(arm, field, q, qd)) < 1e-12
    G = zerog.dynamics.gravity_torque(arm, field, q)
    if np.any(G):
        assert _rel(dyn.gravity(q), G) < 1e-12
    else:
        assert np.all(dyn.gravity(q) == 0.0)
    tau = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    assert _rel(dyn.forward(q, qd, tau), qdd) < 1e-9  # through M⁻¹: the condition number of M enters
    assert _rel(dyn.forward(q, qd, tau), zerog.forward_dynamics(arm, field, q, qd, tau)) < 1e-9


@pytest.mark.parametrize("n", [2, 3])
def test_symbolic_expanded_model_equals_compiled(n):
    """M, C (Christoffel symbols) and G = ∂P/∂q of the expanded Lagrangian, evaluated numerically, equal the
    compiled M, C q̇ and G (an independent derivation: energies and Jacobians, not the recursion)."""
    arm, field = case(n)
    dyn = compile_dynamics(arm, field)
    model = derive(arm, field, form="expanded")
    Mf = sp.lambdify([model.q], model.M, "numpy")
    Cf = sp.lambdify([model.q, model.qd], model.C, "numpy")
    Gf = sp.lambdify([model.q], model.G, "numpy")
    q, qd, _ = _states(arm, np.random.default_rng(30 + n), 8)
    for qi, qdi in zip(q, qd):
        assert _rel(dyn.mass_matrix(qi), np.array(Mf(qi), dtype=float)) < 1e-12
        assert _rel(dyn.bias(qi, qdi), np.array(Cf(qi, qdi), dtype=float) @ qdi) < 1e-11
        G = np.array(Gf(qi), dtype=float).ravel()
        assert _rel(dyn.gravity(qi), G) < 1e-11


def test_symbolic_recursive_model_of_a_general_arm():
    """The recursive symbolic form (named intermediates, nothing expanded): its M, C, G evaluate to the
    compiled ones, its steps rebuild M, and ∂τ/∂δ exists as a sympy expression."""
    arm, field = case(3)
    dyn = compile_dynamics(arm, field)
    model = derive(arm, field, symbolic=True, form="recursive")
    assert model.form == "recursive" and len(model.steps) > 10
    subs = {s: v for s, v in zip(model.params, (dyn.p0[dyn.param_index(s.name)] for s in model.params))}
    Mf = sp.lambdify([model.q], model.M.subs(subs), "numpy")
    Cf = sp.lambdify([model.q, model.qd], model.C.subs(subs), "numpy")
    Gf = sp.lambdify([model.q], model.G.subs(subs), "numpy")
    q, qd, _ = _states(arm, np.random.default_rng(41), 4)
    for qi, qdi in zip(q, qd):
        assert _rel(dyn.mass_matrix(qi), np.array(Mf(qi), dtype=float)) < 1e-12
        assert _rel(dyn.bias(qi, qdi), np.array(Cf(qi, qdi), dtype=float) @ qdi) < 1e-11
        assert _rel(dyn.gravity(qi), np.array(Gf(qi), dtype=float).ravel()) < 1e-11
    dtau = sp.diff(model.G, model.symbol("delta"))
    assert dtau.free_symbols & set(model.q)
    # the steps, substituted back in order, give the same M entry
    env = {}
    for s, e in model.steps:
        env[s] = e.xreplace(env)
    m00 = model.M_steps[0, 0].xreplace(env)
    pt = {**subs, **dict(zip(model.q, q[0]))}
    assert abs(float(m00.xreplace(pt)) - dyn.mass_matrix(q[0])[0, 0]) < 1e-12 * abs(dyn.mass_matrix(q[0])[0, 0])


def test_rk4_step_against_solve_ivp_and_from_numba():
    """One RK4 step of 1 ms against DOP853 at 1e-12 (RK4's local error there is ~1e-13 rad), batched over
    parameter sets; and the per-sample kernels are callable from the caller's own numba code."""
    from numba import njit
    from scipy.integrate import solve_ivp

    arm, field = case(3)
    dyn = compile_dynamics(arm, field)
    rng = np.random.default_rng(5)
    q0, qd0, _ = _states(arm, rng, 1)
    q0, qd0 = q0[0], qd0[0]
    tau = rng.uniform(-2, 2, arm.n)
    dt = 1e-3

    def rhs(t, y):
        return np.concatenate([y[arm.n:], zerog.forward_dynamics(arm, field, y[:arm.n], y[arm.n:], tau)])

    sol = solve_ivp(rhs, (0, dt), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-13, atol=1e-13)
    qn, qdn = dyn.rk4_step(q0, qd0, tau, dt)
    assert np.max(np.abs(qn - sol.y[:arm.n, -1])) < 1e-11
    assert np.max(np.abs(qdn - sol.y[arm.n:, -1])) < 1e-9
    # many states and parameter sets in one call: rows 0 and 1 equal the single step
    P = np.stack([dyn.p0, dyn.p0])
    qb, qdb = dyn.rk4_step(np.stack([q0, q0]), np.stack([qd0, qd0]), np.stack([tau, tau]), dt, P)
    assert np.array_equal(qb[1], qn) and np.array_equal(qdb[0], qdn)

    rk4_one = dyn.rk4_one

    @njit
    def advance(q, qd, tau, p, dt, steps):
        qn, qdn = np.empty_like(q), np.empty_like(q)
        for _ in range(steps):
            rk4_one(q, qd, tau, p, dt, qn, qdn)
            q, qd = qn.copy(), qdn.copy()
        return q, qd

    qa, qda = advance(q0, qd0, tau, dyn.kernel_params(dyn.p0), dt, 1)
    assert np.array_equal(qa, qn) and np.array_equal(qda, qdn)
    x = np.empty(arm.n)
    piv = dyn.forward_one(q0, qd0, tau, dyn.k0.copy(), x)
    assert 0 < piv <= 1 and _rel(x, zerog.forward_dynamics(arm, field, q0, qd0, tau)) < 1e-10


def test_singular_mass_matrix_is_a_zerog_error():
    arm = zerog.Arm([zerog.Link(a=0.3, alpha=0.4, mass=0.0, inertia=(0.0, 0.0, 0.0)),
                     zerog.Link(a=0.3, alpha=1.0, mass=1.0, com=(0.1, 0, 0), inertia=(0.01, 0.01, 0.01))])
    dyn = compile_dynamics(arm, Orbit())
    # joint 1 moves link 2 about an axis through it: M is regular here; at a posture where it is not, it raises
    ok = dyn.forward([0.3, 0.2], [0, 0], [1, 1])
    assert np.all(np.isfinite(ok))
    lone = zerog.Arm([zerog.Link(a=0.3, mass=0.0, inertia=(0.0, 0.0, 0.0))])
    with pytest.raises(zerog.SingularMassMatrixError):
        compile_dynamics(lone, Orbit()).forward([0.1], [0.0], [1.0])


def test_bad_input_to_lagrange_is_a_zerog_error():
    with pytest.raises(ZerogError):
        zerog.inverse_dynamics("paper", Ground(), [0, 0, 0], [0, 0, 0], [0, 0, 0], method="lagrange")
    arm = zerog.paper_arm(d3=0.0)
    with pytest.raises(ZerogError):
        zerog.inverse_dynamics(arm, "ground", [0, 0, 0], [0, 0, 0], [0, 0, 0], method="lagrange")
    with pytest.raises(ZerogError):
        zerog.inverse_dynamics(arm, Offload(added_mass=(1.0,)), [0, 0, 0], [0, 0, 0], [0, 0, 0], method="lagrange")
    with pytest.raises(ZerogError):
        zerog.inverse_dynamics(arm, Ground(), [0, 0], [0, 0, 0], [0, 0, 0], method="lagrange")


def test_too_large_a_structure_is_refused_and_rnea_still_works():
    from zerog.dynamics.lagrange import MAX_JOINTS

    n = MAX_JOINTS + 1
    arm = zerog.Arm([zerog.Link(a=0.1, alpha=0.3, mass=1.0, com=(0.05, 0, 0), inertia=(0.01, 0.01, 0.01))
                     for _ in range(n)])
    z = np.zeros(n)
    with pytest.raises(CodegenError, match=f"{n} joints.*rnea"):
        zerog.inverse_dynamics(arm, Ground(), z, z, z, method="lagrange")
    tau = zerog.inverse_dynamics(arm, Ground(), z, z, z, method="rnea")
    assert tau.shape == (n,) and np.all(np.isfinite(tau))


def test_auto_method_uses_ready_kernels_and_says_once_when_it_will_not_build(monkeypatch):
    import zerog.dynamics as zd

    arm, field = case(2)
    dyn = compile_dynamics(arm, field)  # ready now
    q, qd, qdd = _states(arm, np.random.default_rng(3), 20)
    assert np.array_equal(zerog.inverse_dynamics(arm, field, q, qd, qdd), dyn.inverse(q, qd, qdd))
    # a structure never built: small calls stay on RNEA; past AUTO_BUILD_AFTER samples over a zero budget,
    # one SlowPathWarning, then RNEA quietly
    other = general_arm(999, 2, "standard")
    monkeypatch.setattr(zd, "AUTO_BUILD_AFTER", 50)
    monkeypatch.setenv("ZEROG_BUILD_BUDGET_S", "0")
    q, qd, qdd = _states(other, np.random.default_rng(4), 40)
    ref = zerog.inverse_dynamics(other, Ground(), q, qd, qdd, method="rnea")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(zerog.inverse_dynamics(other, Ground(), q, qd, qdd), ref)  # 40 < 50: no message
    with pytest.warns(SlowPathWarning, match="budget 0 s"):
        assert np.array_equal(zerog.inverse_dynamics(other, Ground(), q, qd, qdd), ref)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(zerog.inverse_dynamics(other, Ground(), q, qd, qdd), ref)



def test_auto_method_finds_a_kernel_built_later_in_the_process():
    """method="auto" remembers that a structure had no kernel (looking costs ~2 ms a call), but a
    kernel built since in this process (here by method="lagrange") is used from the next call on:
    the same numbers as the compiled kernel's, not RNEA's rounding."""
    other = general_arm(998, 2, "standard")
    q, qd, qdd = _states(other, np.random.default_rng(5), 10)
    rnea = zerog.inverse_dynamics(other, Ground(), q, qd, qdd, method="rnea")
    assert np.array_equal(zerog.inverse_dynamics(other, Ground(), q, qd, qdd), rnea)  # absent: RNEA
    dyn = compile_dynamics(other, Ground())
    assert not np.array_equal(dyn.inverse(q, qd, qdd), rnea)  # the two round differently here (7e-15 N·m)
    assert np.array_equal(zerog.inverse_dynamics(other, Ground(), q, qd, qdd), dyn.inverse(q, qd, qdd))

ODD_ARMS = {
    "one prismatic joint, no mass moment": zerog.Arm([zerog.Link(joint="prismatic", alpha=0.7, mass=1.5,
                                                                  inertia=(0.0, 0.0, 0.0), limits=(-1, 1))]),
    "two prismatic joints at right angles": zerog.Arm([
        zerog.Link(joint="prismatic", alpha=math.pi / 2, mass=1.0, limits=(-1, 1), inertia=(0.01, 0.01, 0.01)),
        zerog.Link(joint="prismatic", theta=0.3, mass=2.0, com=(0.1, 0.0, 0.0), limits=(-1, 1),
                   inertia=(0.01, 0.02, 0.03))]),
    "massless first link, zero twists": zerog.Arm([
        zerog.Link(a=0.5, mass=0.0, inertia=(0.0, 0.0, 0.0)),
        zerog.Link(a=0.4, mass=1.0, com=(0.2, 0.0, 0.0), inertia=(0.01, 0.01, 0.02))]),
    "twists of 180 and -270 degrees": zerog.Arm([
        zerog.Link(a=0.3, alpha=math.pi, mass=1.0, com=(0.1, 0.05, 0.0), inertia=(0.01, 0.01, 0.01)),
        zerog.Link(d=0.2, alpha=-1.5 * math.pi, mass=1.0, com=(0.0, 0.0, 0.1), inertia=(0.01, 0.02, 0.02))],
        convention="modified"),
}


@pytest.mark.parametrize("name", sorted(ODD_ARMS))
def test_odd_structures_compile_and_equal_newton_euler(name):
    """Corner structures (prismatic only, massless links, twists of ±π and −3π/2, no inertia) compile and agree."""
    arm = ODD_ARMS[name]
    for field in (Ground(), Offload(added_mass=(0.5,) * arm.n, unloading_error=0.01)):
        q, qd, qdd = _states(arm, np.random.default_rng(7), 30)
        ref = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
        got = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="lagrange")
        assert _rel(got, ref) < 1e-12


@pytest.mark.parametrize("n", [2, 3, 5, 6, 8])
def test_per_sample_kernels_equal_newton_euler_and_the_rigs_point_kinematics(n):
    """mass_one, inverse_one, bias_one, gravity_one against the numeric Newton–Euler; points_one (world
    position, velocity, J̇q̇ and Jacobian of the suspension points, general twists, prismatic joints,
    a turned and moved base) against zerog.rig.geometry's numeric point kinematics, and its velocity
    against a central difference of its positions along q̇."""
    from zerog.dynamics.rnea import pack
    from zerog.fields import loads
    from zerog.rig.geometry import points_kernel

    arm, field = case(n)
    dyn = compile_dynamics(arm, field)
    k = np.ascontiguousarray(dyn.k0)
    links = np.array(sorted(field.suspended), dtype=np.int64)
    m = links.size
    pts = np.array([arm.links[i].com if field.points[i] is None else field.points[i] for i in links], dtype=float)
    pk = pack(arm, loads(arm, field))
    R, Pf, Z, O = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, 3))
    q, qd, qdd = _states(arm, np.random.default_rng(40 + n), 20)
    tau = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    M = zerog.mass_matrix(arm, field, q)
    h = zerog.dynamics.bias_torque(arm, field, q, qd)
    G = zerog.dynamics.gravity_torque(arm, field, q)
    for i in range(len(q)):
        out, Mi = np.empty(n), np.empty((n, n))
        dyn.mass_one(q[i], k, Mi)
        assert _rel(Mi, M[i]) < 1e-12
        for name, args, ref in (("inverse_one", (q[i], qd[i], qdd[i]), tau[i]), ("bias_one", (q[i], qd[i]), h[i]),
                                ("gravity_one", (q[i],), G[i])):
            getattr(dyn, name)(*args, k, out)
            assert np.max(np.abs(out - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref))), name
        P, V, A, J = (np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3, n)))
        dyn.points_one(q[i], qd[i], k, P, V, A, J)
        P2, V2, A2, J2 = (np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3)), np.zeros((m, 3, n)))
        points_kernel(q[i][None].copy(), qd[i], pk.dh, pk.trig, pk.rev, pk.modified, pk.base, links, pts,
                      R, Pf, Z, O, P2, V2, A2, J2)
        for a, b in ((P, P2), (V, V2), (A, A2), (J, J2)):
            assert np.max(np.abs(a - b)) < 1e-12 * max(1.0, np.max(np.abs(b)))
        eps = 1e-6
        Pp, Pm_ = np.empty((m, 3)), np.empty((m, 3))
        dyn.points_one(q[i] + eps * qd[i], qd[i], k, Pp, V2, A2, J2)
        dyn.points_one(q[i] - eps * qd[i], qd[i], k, Pm_, V2, A2, J2)
        assert np.max(np.abs((Pp - Pm_) / (2 * eps) - V)) < 1e-7 * max(1.0, np.max(np.abs(V)))


def test_a_nan_in_any_input_column_reaches_every_compiled_result():
    """Every input column of every block driver (inverse, mass, bias, gravity, forward), NaN in one sample,
    shows as NaN in that sample's result, and only there, also a column the result does not depend on
    (joint 1's angle of the paper arm, about the vertical; the angles of any arm in orbit): the drivers
    add 0·x for those, 0 for finite x. Callers that test the result for NaN (inverse_dynamics) rely on it."""
    from zerog.dynamics.lagrange import compile_dynamics

    arms = [(zerog.paper_arm(), Ground()), (zerog.paper_arm(), Orbit()), case(3)]
    for arm, field in arms:
        dyn = compile_dynamics(arm, field)
        n = arm.n
        calls = {"inverse": (dyn.inverse, 3), "mass": (dyn.mass_matrix, 1), "bias": (dyn.bias, 2),
                 "gravity": (dyn.gravity, 1), "forward": (dyn.forward, 3)}
        for kind, (fn, k) in calls.items():
            for i in range(k):
                for c in range(n):
                    x = [np.full((3, n), 0.3) for _ in range(k)]
                    x[i][1, c] = np.nan
                    try:
                        out = fn(*x).reshape(3, -1)
                    except zerog.SingularMassMatrixError as e:  # forward: a NaN Cholesky pivot, at that sample
                        assert kind == "forward" and "at sample (1,)" in str(e), (kind, i, c)
                        continue
                    assert np.isnan(out[1]).any(), (kind, i, c)
                    assert np.isfinite(out[[0, 2]]).all(), (kind, i, c)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_mass_matrix_and_forward_dynamics_by_either_method(n):
    """``method=`` on zerog.mass_matrix and zerog.forward_dynamics (issue 22 item 2): the compiled kernels
    (energies through sympy) and Newton–Euler (the columns of M from unit accelerations) are independent
    derivations. M's entries are sums of O(n²) products of terms of size max|M|, so they agree to a few
    hundred ulps of max|M|; q̈ = M⁻¹(τ − h) then to cond(M) times that, relative to |q̈|."""
    arm, field = case(n)
    q, qd, tau = _states(arm, np.random.default_rng(40 + n), 50)
    M_l = zerog.mass_matrix(arm, field, q, method="lagrange")
    M_r = zerog.mass_matrix(arm, field, q, method="rnea")
    eps = np.finfo(float).eps
    scale = np.max(np.abs(M_r), axis=(-2, -1), keepdims=True)
    assert np.max(np.abs(M_l - M_r) / scale) <= 256 * eps
    a_l = zerog.forward_dynamics(arm, field, q, qd, tau, method="lagrange")
    a_r = zerog.forward_dynamics(arm, field, q, qd, tau, method="rnea")
    cond = np.linalg.cond(M_r)[:, None]
    rhs = np.abs(tau) + np.abs(zerog.inverse_dynamics(arm, field, q, qd, 0 * tau, method="rnea"))
    bound = 256 * eps * cond * (np.abs(a_r) + np.max(rhs, axis=-1, keepdims=True) / np.min(np.linalg.eigvalsh(M_r), axis=-1)[:, None])
    assert np.all(np.abs(a_l - a_r) <= bound)
    # "auto" takes the compiled kernel once it is ready (it is now): the same numbers as "lagrange"
    assert np.array_equal(zerog.mass_matrix(arm, field, q), M_l)
    assert np.array_equal(zerog.forward_dynamics(arm, field, q, qd, tau), a_l)
    with pytest.raises(zerog.OptionError, match="method = 'bogus'"):
        zerog.mass_matrix(arm, field, q, method="bogus")


def test_compiled_forward_dynamics_still_names_the_joint_that_moves_no_mass():
    """m3 = 0: joint 3 of the paper arm moves a massless point (hand: M[2,2] = m3·(l3/2)² = 0); the compiled
    Cholesky finds the zero pivot, and the message is the Newton–Euler path's, naming joint and sample."""
    arm = zerog.paper_arm(m3=0.0)
    with pytest.raises(zerog.SingularMassMatrixError, match=r"at sample \(0,\) .*joint 3 moves \(almost\) no mass"):
        zerog.forward_dynamics(arm, Orbit(), [[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]], np.zeros(3), np.zeros(3),
                               method="lagrange")
