"""Every study objective on one rig scenario, against a value computed here from the run's raw time series.

The scenario is the paper-rig arm and rig on a short, faster motion (0.3 s, 31 samples, uniform
accelerations 30, −20, 40 °/s²) with the servos' acceleration limits lowered (boom 5 °/s², carriages
0.05 m/s²) so that they run at their limits and ``servo_limit_time_s`` is not zero. The study's row
comes from :func:`zerog.study.engine.run_chunk`, once per engine: ``reference`` (zerog.rig.simulate_rig,
then the objectives code) and ``auto`` (the study's default: the batched integrator, its arrays handed to
the objectives code by :func:`zerog.study.batched.simulate_batch`). The raw series come from running the
same engine on the same scenario here: simulate_rig's RigResult, or :func:`zerog.study.batched.run_batch`'s
arrays (state y = (q, q̇, ψ, ψ̇, r, ṙ), the servos' accelerations, the cables' direction cosine u_z, the
budget parts). The batched run shares the compiled kernel of tests/test_study_batched.py's scenarios
(the paper arm with hooks); compiled cold it costs ~20 s of CPU once.

Independent values, with their units:

- the reference motion from the uniform-acceleration formula, with the study's degrees converted here;
- τ_orbit by Newton–Euler in orbit along it; Δτ = τ − τ_orbit with τ the run's joint torques (N·m);
- peaks and RMS (over the samples) of Δτ, and fractions of the orbit peak (1);
- the budget parts' peaks from the run's parts; the remainder part recomputed (orbit torque of the
  motion run less that of the reference) and friction recomputed from the arm's coefficients;
- the tracking error in degrees (180/π written here);
- each cable's angle from vertical in degrees, from the geometry: carriage k at
  o + r_k·e(ψ) + y_k·f(ψ) + H·ẑ (the run's boom angle ψ and carriage radius r_k), the suspension
  point by forward kinematics of the run's q;
- the time (s) each servo spends at a limit, by the trapezoid rule over the samples, with the limits
  read from the scenario's TOML values and converted here (°/s → rad/s);
- the budget closure, max |Σ parts − Δτ|.

Tolerances: the same numbers reduced in a different order agree to a few ulps per sample; a bound of
16·K·ε of the quantity's scale (K samples) covers it. The cable angle in the code comes from
arccos(u_z), whose error is ε/sin θ: the bound adds that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

EPS = np.finfo(float).eps
DUR, SAMPLES = 0.3, 31
Q0_DEG = (-50.0, 40.0, -100.0)  # the paper-rig scenario's start posture
QDD_DEG = (30.0, -20.0, 40.0)
ROT_A_DEG, ROT_V_DEG = 5.0, 30.0  # boom servo limits, °/s² and °/s (the latter is paper-rig's)
LIN_A, LIN_V = 0.05, 0.5  # carriage limits, m/s² and m/s (the latter is paper-rig's)
BOOM_HEIGHT = 3.0
CABLE_LINKS = (2, 3)  # 1-based links of paper-rig's [[rig.suspension]]

STUDY = f'''
base = "paper-rig"
[set]
"trajectory.duration" = {DUR}
"trajectory.samples" = {SAMPLES}
"trajectory.qdd_deg_s2[1]" = {QDD_DEG[0]}
"trajectory.qdd_deg_s2[2]" = {QDD_DEG[1]}
"trajectory.qdd_deg_s2[3]" = {QDD_DEG[2]}
"rig.rotation.a_max_deg_s2" = {ROT_A_DEG}
"rig.linear.a_max" = {LIN_A}
[plan]
type = "grid"
[engine]
type = "{{engine}}"
[[parameter]]
key = "rig.suspension[1].unloading_error"
values = [-0.01]
'''


def _raw_batched(sc, dt):
    """run_batch's arrays of one scenario under RigResult's names (the state's layout: batched's docstring)."""
    from types import SimpleNamespace

    from zerog.study.batched import budget_of, run_batch

    br = run_batch([sc], dt=dt)
    n, m = br.n, br.m
    Y = br.Y[0]
    parts, _, _ = budget_of(br, 0)
    return SimpleNamespace(t=br.t, q=br.q[0], qd=br.qd[0], qdd=br.qdd[0], q_ref=br.q_ref[0], tau=br.tau[0],
                           boom=Y[:, 2 * n], boom_rate=Y[:, 2 * n + 1], boom_acc=br.acc[0, :, 0],
                           carriage=Y[:, 2 * n + 2:2 * n + 2 + m], carriage_rate=Y[:, 2 * n + 2 + m:],
                           carriage_acc=br.acc[0, :, 1:], cable_angle=np.arccos(np.clip(br.uz[0], -1.0, 1.0)),
                           parts=parts)


@pytest.fixture(scope="module", params=["reference", "auto"])
def run(request):
    from zerog.rig import simulate_rig
    from zerog.study.engine import run_chunk, scenario_of, structure
    from zerog.study.spec import loads_study

    st = loads_study(STUDY.replace("{engine}", request.param))
    sc = scenario_of(st, [-0.01])
    n, cables = structure(sc)
    row = run_chunk(st, [0], [[-0.01]], n, cables)
    assert row["status"] == ["ok"] and row["engine"] == [{"reference": "reference", "auto": "batched"}[request.param]]
    if request.param == "reference":
        raw = simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g)
    else:  # the row comes from the step its error estimate was met at (engine.dt, halved as needed)
        assert 0 < row["engine_dt_s"][0] <= st.dt
        raw = _raw_batched(sc, row["engine_dt_s"][0])
    return st, sc, {k: v[0] for k, v in row.items()}, raw


def _peak(x):
    """max_t |x_t| of a 1-D series, written out."""
    return max(abs(float(v)) for v in x)


def _rms(x):
    return math.sqrt(math.fsum(float(v) ** 2 for v in x) / len(x))


def _agree(got, want, scale, what, k=SAMPLES):
    tol = 16 * k * EPS * scale
    assert abs(got - want) <= tol, (what, got, want, tol)


def _reference(t):
    q0, a = np.radians(Q0_DEG), np.radians(QDD_DEG)
    tt = t[:, None]
    return q0 + 0.5 * a * tt**2, a * tt, np.broadcast_to(a, (t.size, 3))


def _cable_angles(arm, rr):
    """(K, m) rad: each cable's angle from vertical, from the boom angle, the carriage radii and the point."""
    from zerog.kinematics import frames

    base = np.asarray(arm.base, dtype=float)
    o = base[:2, 3]  # joint 1 turns about frame 0's z axis (standard D-H), vertical here
    assert np.allclose(base[:3, 2], [0, 0, 1])
    x1 = frames(arm, np.zeros(3))[1, :3, 0]
    psi_off = math.atan2(x1[1], x1[0])
    H = base[2, 3] + BOOM_HEIGHT
    links = [k - 1 for k in CABLE_LINKS]

    def points(q):
        F = frames(arm, q)
        return np.array([F[i + 1, :3, :3] @ np.asarray(arm.links[i].com) + F[i + 1, :3, 3] for i in links])

    q_start = np.radians(Q0_DEG)
    psi_start = q_start[0] + psi_off
    f0 = np.array([-math.sin(psi_start), math.cos(psi_start)])
    lateral = (points(q_start)[:, :2] - o) @ f0  # each carriage track's offset across the boom
    out = np.empty((rr.t.size, len(links)))
    for s in range(rr.t.size):
        P = points(rr.q[s])
        psi = rr.boom[s]
        e, f = np.array([math.cos(psi), math.sin(psi)]), np.array([-math.sin(psi), math.cos(psi)])
        for k in range(len(links)):
            c_xy = o + rr.carriage[s, k] * e + lateral[k] * f
            out[s, k] = math.atan2(math.hypot(*(c_xy - P[k, :2])), H - P[k, 2])
    return out


def _limit_time(t, rate, acc, v_max, a_max):
    """Seconds at a limit: |acc| ≥ (1 − 1e-6)·a_max or |rate| ≥ (1 − 1e-3)·v_max (objectives' stated test),
    each interval counting half for each of its ends that is at a limit (trapezoid rule)."""
    at = (np.abs(acc) >= (1 - 1e-6) * a_max) | (np.abs(rate) >= (1 - 1e-3) * v_max)
    # no sample sits so near a threshold that round-off could flip it
    ra, rv = np.abs(acc) / a_max, np.abs(rate) / v_max
    assert not np.any((ra > 1 - 1e-4) & (ra < 1 - 1e-6)) and not np.any((rv > 1 - 2e-3) & (rv < 1 - 1e-3))
    return sum((t[i + 1] - t[i]) * (int(at[i]) + int(at[i + 1])) / 2 for i in range(t.size - 1))


def test_columns_are_the_documented_ones(run):
    st, sc, row, rr = run
    joints = [f"_j{j}" for j in (1, 2, 3)]
    cables = [f"_link{k}" for k in CABLE_LINKS]
    expect = []
    for o in st.objectives:
        per = {"max_cable_angle_deg": cables, "servo_limit_time_s": ["_rotation"] + cables,
               "budget_closure_Nm": [""]}.get(o, joints)
        expect += [o + s for s in per]
    fixed = ("id", "status", "wall_time_s", "engine", "integration_error_est", "engine_dt_s", st.parameters[0].name)
    assert [c for c in row if c not in fixed] == expect
    assert {"integration_error_est", "engine_dt_s"} <= set(row)  # every row states its integration error and step
    # every objective of a rig scenario; a new one needs its independent check in this file
    assert len(st.objectives) == 19, st.objectives


def test_torque_objectives(run):
    """peak/RMS of Δτ (N·m), orbit peak (N·m), their fractions (1), the budget parts' peaks and fractions."""
    from zerog.arm import friction_torque
    from zerog.dynamics import inverse_dynamics
    from zerog.fields import Orbit

    st, sc, row, rr = run
    arm = sc.arm
    t = rr.t
    np.testing.assert_allclose(t, np.linspace(0.0, DUR, SAMPLES), rtol=0, atol=1e-15)
    q_ref, qd_ref, qdd_ref = _reference(t)
    np.testing.assert_allclose(rr.q_ref, q_ref, rtol=0, atol=8 * EPS * 2)
    tau_orbit = inverse_dynamics(arm, Orbit(), q_ref, qd_ref, qdd_ref, method="rnea")
    d = rr.tau - tau_orbit
    parts = dict(rr.budget.parts) if hasattr(rr, "budget") else dict(rr.parts)
    # two parts recomputed from the run's motion: friction (none on the paper arm) and the remainder
    np.testing.assert_array_equal(friction_torque(arm, rr.qd), 0.0)
    remainder = inverse_dynamics(arm, Orbit(), rr.q, rr.qd, rr.qdd, method="rnea") - tau_orbit
    for j in range(3):
        sc_j = _peak(rr.tau[:, j]) + _peak(tau_orbit[:, j])
        _agree(_peak(parts["remainder"][:, j]), _peak(remainder[:, j]), sc_j, "remainder")
        assert _peak(parts["friction"][:, j]) == 0.0
    for j in range(3):
        J = f"_j{j + 1}"
        op = _peak(tau_orbit[:, j])
        scale = _peak(rr.tau[:, j]) + op
        assert op > 0.05  # the motion asks for torque on every joint in orbit
        pk, rms = _peak(d[:, j]), _rms(d[:, j])
        _agree(row["orbit_peak_Nm" + J], op, scale, "orbit peak")
        _agree(row["peak_error_Nm" + J], pk, scale, "peak")
        _agree(row["rms_error_Nm" + J], rms, scale, "rms")
        _agree(row["peak_error_fraction" + J], pk / op, scale / op, "peak fraction")
        _agree(row["rms_error_fraction" + J], rms / op, scale / op, "rms fraction")
        for name, series in parts.items():
            ppk = _peak(series[:, j])
            _agree(row[f"{name}_peak_Nm{J}"], ppk, scale, name)
            _agree(row[f"{name}_peak_fraction{J}"], ppk / op, scale / op, name + " fraction")
    # the parts differ from one another, so a column filled from the wrong part would show
    peaks = {name: [_peak(s[:, j]) for j in range(3)] for name, s in parts.items() if name != "friction"}
    vals = [v for p in peaks.values() for v in p if v > 1e-6]
    assert len(set(np.round(vals, 9))) == len(vals)
    # the budget closes: Σ parts = Δτ; the objective is that closure, N·m
    closure = max(abs(float(v)) for v in (sum(parts.values()) - d).ravel())
    scale = sum(_peak(s.ravel()) for s in parts.values()) + _peak(rr.tau.ravel())
    assert closure < 1e-9 * scale
    _agree(row["budget_closure_Nm"], closure, scale, "closure", k=8)


def test_tracking_and_cable_angles_in_degrees(run):
    """max |q − q_ref| in degrees; each cable's largest angle from vertical in degrees (the geometry's)."""
    st, sc, row, rr = run
    q_ref, _, _ = _reference(rr.t)
    for j in range(3):
        e = _peak(rr.q[:, j] - q_ref[:, j]) * 180.0 / math.pi
        assert e > 1e-4  # the arm lags its reference a little
        _agree(row[f"max_tracking_error_deg_j{j + 1}"], e, (_peak(q_ref[:, j]) + 1.0) * 180 / math.pi, "tracking")
    ang = _cable_angles(sc.arm, rr)
    sin_min = np.sin(np.maximum(ang, 1e-300))
    np.testing.assert_allclose(rr.cable_angle, ang, rtol=0, atol=float(np.max(64 * EPS * (1 / sin_min + 10))))
    for k, link in enumerate(CABLE_LINKS):
        i = int(np.argmax(ang[:, k]))
        want = math.degrees(ang[i, k])
        assert 0.01 < want < 10  # the cables lean, by a fraction of a degree to a few degrees
        tol = 64 * EPS * (1 / math.sin(ang[i, k]) + 10) * 180 / math.pi
        got = row[f"max_cable_angle_deg_link{link}"]
        assert abs(got - want) <= tol, (link, got, want, tol)


def test_servo_limit_times(run):
    """Seconds each servo spends at a limit; both servos do reach theirs on this motion."""
    st, sc, row, rr = run
    t = rr.t
    rot = _limit_time(t, rr.boom_rate, rr.boom_acc, math.radians(ROT_V_DEG), math.radians(ROT_A_DEG))
    assert 0.05 < rot <= DUR
    _agree(row["servo_limit_time_s_rotation"], rot, DUR, "rotation")
    for k, link in enumerate(CABLE_LINKS):
        lin = _limit_time(t, rr.carriage_rate[:, k], rr.carriage_acc[:, k], LIN_V, LIN_A)
        assert 0.05 < lin <= DUR
        _agree(row[f"servo_limit_time_s_link{link}"], lin, DUR, f"carriage {link}")
