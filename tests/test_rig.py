"""The suspension rig: servos, unloaders, cables, the coupled run and its error budget."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import zerog
from helpers import HANG_S, holding_torque
from zerog.rig import (BalanceBeam, ConstantForce, Measurement, Rig, RigError, Servo, Suspension,
                       servo_acceleration, simulate_rig)

G = 9.81
ARM = zerog.paper_arm()
TRAJ = zerog.UniformAcceleration(q0=np.radians([-50.0, 40.0, -100.0]), qdd=np.radians([0.5, -0.5, 1.0]), duration=20.0)
T_SHORT = np.linspace(0.0, 3.0, 31)


def _servo_run(servo, step, t_end):
    sol = solve_ivp(lambda t, y: [y[1], float(servo_acceleration(servo, y[0], y[1], step))], (0, t_end), [0.0, 0.0],
                    method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True, max_step=5e-3)
    return sol


def test_servo_step_matches_the_second_order_response():
    """Unsaturated step of size A from rest, ζ < 1:
    x(t) = A·(1 − e^(−ζωt)·(cos ω_d t + ζ/√(1−ζ²)·sin ω_d t)), ω_d = ω·√(1−ζ²)."""
    servo = Servo(bandwidth_hz=2.0, damping=0.6)
    w, z, A = servo.omega, servo.damping, 0.05
    sol = _servo_run(servo, A, 3.0)
    t = np.linspace(0, 3, 301)
    wd = w * math.sqrt(1 - z * z)
    x = A * (1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t)))
    assert np.max(np.abs(sol.sol(t)[0] - x)) < 1e-9


def test_servo_saturation_engages_at_the_limits():
    servo = Servo(bandwidth_hz=5.0, damping=0.9, v_max=0.2, a_max=0.5)
    sol = _servo_run(servo, 2.0, 12.0)
    t = np.linspace(0, 12, 12001)
    x, v = sol.sol(t)
    a = np.array([servo_acceleration(servo, xi, vi, 2.0) for xi, vi in zip(x, v)])
    assert np.max(np.abs(a)) <= 0.5 + 1e-12
    assert np.max(np.abs(v)) <= 0.2 * (1 + 1e-9)
    # both limits are really reached: the move is limited, not the loop
    assert np.max(np.abs(a)) == pytest.approx(0.5) and np.max(v) > 0.2 * (1 - 1e-3)
    # and the carriage gets there: 2 m at ≤ 0.2 m/s takes ≥ 10 s
    assert abs(x[-1] - 2.0) < 1e-3 and x[np.searchsorted(t, 9.0)] < 1.9


def test_balance_beam_by_hand():
    """Counterweight 10 kg at 0.3 m, cable at 0.5 m, beam inertia 0.2 kg·m² about the pivot.
    Static: T·0.5 = 10·g·0.3 → T = 6·g = 58.86 N. Dynamics: (J + m·b²)·φ̈ = m·g·b − T·a with the
    cable end s = a·φ, so T = T_s − (J + m·b²)/a²·s̈_in; the inertia felt along the cable is
    (0.2 + 10·0.09)/0.25 = 4.4 kg."""
    beam = BalanceBeam(counterweight=10.0, cable_arm=0.5, weight_arm=0.3, beam_inertia=0.2)
    assert beam.static_force(G) == pytest.approx(10.0 * 0.6 * G, rel=1e-15)
    assert beam.reflected_mass == pytest.approx(4.4, rel=1e-15)
    b = BalanceBeam.matching(3.0, 2.0, unloading_error=-0.01)
    assert b.static_force(G) == pytest.approx(0.99 * 3.0 * G) and b.reflected_mass == pytest.approx(2.0)


def test_arm_at_rest_on_the_rig_feels_the_static_tensions():
    rig = Rig.paper(ARM)
    hold = zerog.UniformAcceleration(q0=TRAJ.q0, qdd=np.zeros(3), duration=2.0)
    r = simulate_rig(ARM, rig, hold, np.linspace(0, 1, 11), rtol=1e-13, atol=1e-13, g=G)
    Ts = [s.unloader.static_force(G) for s in rig.suspensions]
    assert np.allclose(r.tension, Ts, rtol=1e-12)
    assert np.max(np.degrees(r.cable_angle)) < 1e-9
    # residual gravity alone, −δ·(1 g holding torque of the links), δ = −0.5 %. The arm is held by the
    # computed-torque controller v = q̈_r + kd·ė + kp·e, τ = M(q)·v + ...: the integrator's own error in
    # the state (e, ė ~ its atol) comes back as ‖M‖·(kp·|e| + kd·|ė|), with M at most the arm's inertia
    # plus the unloaders' reflected masses at the farthest point (below), and the subtraction of 42 N·m
    # of lift from 42 N·m of weight rounds at ~eps of those 42 N·m.
    hold_1g = zerog.gravity_torque(ARM, zerog.Ground(), r.q)
    reach = sum(abs(link.a) + abs(link.d) for link in ARM.links)
    m_bound = np.max(np.abs(zerog.mass_matrix(ARM, zerog.Orbit(), r.q))) + sum(s.unloader.reflected_mass for s in rig.suspensions) * reach**2
    loop = m_bound * (400.0 * np.max(np.abs(r.q - TRAJ.q0)) + 40.0 * np.max(np.abs(r.qd)))
    tol = 3 * loop + 64 * np.finfo(float).eps * np.max(np.abs(hold_1g))
    assert np.max(np.abs(r.tau[:, 1:] - 0.005 * hold_1g[:, 1:])) <= tol
    assert tol < 1e-6 * np.max(np.abs(0.005 * hold_1g))  # and that bound still pins the residual to 1e-6 of itself


def test_ideal_rig_equals_orbit():
    """Infinitely fast servos, unloaders exactly carrying each link (δ = 0), no device mass, no friction."""
    rig = Rig((Suspension(1, ConstantForce(3.0 * G)), Suspension(2, ConstantForce(2.0 * G))), ideal=True)
    r = simulate_rig(ARM, rig, TRAJ, T_SHORT, rtol=1e-12, atol=1e-12, g=G)
    assert np.max(np.abs(r.tau - r.tau_orbit)) < 1e-9
    assert np.max(np.abs(r.q - r.q_ref)) < 1e-10


def test_paper_ideal_force_model_is_the_fast_servo_limit():
    """ConstantForce (1 + δ)(m + M)·g and a hook of mass M = m at each centre of mass: as the servos
    get faster, the ground-test torques tend to the paper's model (Offload, comoving M).

    Tolerance: a second-order loop tracking a point moving at speed v lags by e ≈ 2ζv/ω (ramp
    error) + a/ω²; the cable then pulls sideways by T·e/L, which costs at most
    Σ_k |J_k,xy|·T_k·e_k/L_k at the joints. We bound with the run's own v, a, T, L, J."""
    delta = -0.005
    sus = tuple(Suspension(k, ConstantForce((1 + delta) * 2 * ARM.links[k].mass * G), hook_mass=ARM.links[k].mass)
                for k in (1, 2))
    paper = zerog.Offload.paper(ARM, unloading_error=delta)
    ref = zerog.inverse_dynamics(ARM, paper, *TRAJ(T_SHORT))
    errs = []
    for bw in (4.0, 8.0):
        servo = Servo(bandwidth_hz=bw, damping=0.9)
        rig = Rig(sus, rotation=servo, linear=servo)
        r = simulate_rig(ARM, rig, TRAJ, T_SHORT, g=G)
        err = np.max(np.abs(r.tau - ref))
        w = servo.omega
        bound = 0.0
        for i, s in enumerate(sus):
            _, v, a = zerog.kinematics.point_motion(ARM, r.q, r.qd, r.qdd, link=s.link, point=ARM.links[s.link].com)
            e = 2 * 0.9 * np.linalg.norm(v[:, :2], axis=1) / w + np.linalg.norm(a[:, :2], axis=1) / w**2
            Jxy = np.linalg.norm(zerog.jacobian(ARM, r.q, link=s.link, point=ARM.links[s.link].com)[:, :2, :], axis=1)
            bound = max(bound, 0.0) + np.max(r.tension[:, i] * e / r.cable_length[:, i] * Jxy.max(axis=1))
        assert err <= bound, (bw, err, bound)
        errs.append(err)
    assert 0.35 < errs[1] / errs[0] < 0.65  # the error halves as the bandwidth doubles: a 1/ω lag


def test_small_lag_pulls_sideways_by_F_e_over_L():
    rig = Rig.paper(ARM, rotation=Servo(bandwidth_hz=1.0, damping=0.7), linear=Servo(bandwidth_hz=1.0, damping=0.7))
    r = simulate_rig(ARM, rig, TRAJ, np.linspace(0, 10, 51), g=G)
    drop = rig.boom_height - np.array([zerog.kinematics.point_motion(ARM, r.q, r.qd, r.qdd, link=s.link,
                                                                     point=ARM.links[s.link].com)[0][:, 2]
                                       for s in rig.suspensions]).T
    approx = r.tension * r.offset / drop
    moving = r.offset > 1e-4
    assert np.any(moving)
    assert np.all(np.abs(r.horizontal_force[moving] - approx[moving]) <= 0.01 * approx[moving])
    assert np.max(np.degrees(r.cable_angle)) < 5.0  # small angles, where F·e/L holds


def test_budget_closes_with_sampled_measurement_and_friction():
    arm = ARM.with_link(1, viscous=0.05, coulomb=0.02)
    rig = Rig.paper(arm, measurement=Measurement(rate_hz=50.0, latency_s=0.01, noise_rad=1e-4, seed=1))
    r = simulate_rig(arm, rig, TRAJ, np.linspace(0, 2.0, 41), g=G)
    assert r.budget.closure_error <= 1e-9
    parts = r.budget.parts
    assert set(parts) == {"residual_gravity", "added_inertia", "cable_angle", "friction", "remainder"}
    assert np.max(np.abs(parts["friction"][:, 1])) > 0.01  # the friction part is there
    assert np.max(np.abs(parts["cable_angle"])) > 0  # lag from sampling and latency tilts the cables
    # reproducible: the noise is seeded
    r2 = simulate_rig(arm, rig, TRAJ, np.linspace(0, 2.0, 41), g=G)
    assert np.array_equal(r.tau, r2.tau)


def test_rig_errors():
    with pytest.raises(RigError, match=r"Servo bandwidth_hz \(Hz\) = -1.0; expected a finite number > 0"):
        Servo(bandwidth_hz=-1.0)
    with pytest.raises(RigError, match="hang links \\[2, 2\\]"):
        Rig((Suspension(1, ConstantForce(1.0)), Suspension(1, ConstantForce(1.0))))
    with pytest.raises(RigError, match=r"hangs link 6 \(index 5\); the arm has links 1..3"):
        Rig((Suspension(5, ConstantForce(1.0)),)).check(ARM)
    with pytest.raises(RigError, match="need a sample rate"):
        Measurement(latency_s=0.01)


def _bandwidth_from_the_error_series(rig, t, max_angle_deg):
    """The servo bandwidth (Hz) at which the loop's error series, e ≈ 2ζ|ẋ|/ω + |1 − 4ζ²|·|ẍ|/ω², just keeps
    the steepest cable at the angle, for the paper arm on TRAJ, written out by hand with exact derivatives.

    The boom follows θ1 (e_ψ from θ̇1, θ̈1); carriage k rides at the in-plane reach ρ_k of its arm's centre of
    mass (D-H angles): ρ2 = ½ l2 c2, ρ3 = l2 c2 + ½ l3 c23, at the lateral offsets 0 and −d3, below the boom
    by H − z_k, z2 = l1 + ½ l2 s2, z3 = l1 + l2 s2 + ½ l3 s23. A boom lag e_ψ moves carriage k by |y_k|·e_ψ
    along the boom and |ρ_k|·e_ψ across it: tan(angle) = hypot(e_ρ + |y|·e_ψ, |ρ|·e_ψ)/(H − z). ω by brentq.
    (size_rig differentiates the commands numerically on t: it agrees to ~2e-5 here.)"""
    from scipy.optimize import brentq

    p = zerog.arms.PAPER_DEFAULTS
    l1, l2, l3, d3 = p["l1"], p["l2"], p["l3"], p["d3"]
    q, qd, qdd = TRAJ(t)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
    w2, a2, w23, a23 = qd[:, 1], qdd[:, 1], qd[:, 1] + qd[:, 2], qdd[:, 1] + qdd[:, 2]
    rho = np.stack([0.5 * l2 * c2, l2 * c2 + 0.5 * l3 * c23], -1)
    rho_d = np.stack([-0.5 * l2 * s2 * w2, -l2 * s2 * w2 - 0.5 * l3 * s23 * w23], -1)
    rho_dd = np.stack([-0.5 * l2 * (c2 * w2**2 + s2 * a2),
                       -l2 * (c2 * w2**2 + s2 * a2) - 0.5 * l3 * (c23 * w23**2 + s23 * a23)], -1)
    drop = rig.boom_height - np.stack([l1 + 0.5 * l2 * s2, l1 + l2 * s2 + 0.5 * l3 * s23], -1)
    lateral = np.array([0.0, d3])
    zeta = rig.rotation.damping

    def tan_angle(w):
        k = abs(1 - 4 * zeta**2)
        e_psi = (2 * zeta * np.abs(qd[:, 0]) / w + k * np.abs(qdd[:, 0]) / w**2)[:, None]
        e_rho = 2 * zeta * np.abs(rho_d) / w + k * np.abs(rho_dd) / w**2
        return np.max(np.hypot(e_rho + lateral * e_psi, np.abs(rho) * e_psi) / drop)

    w = brentq(lambda w: tan_angle(w) - math.tan(math.radians(max_angle_deg)), 1e-2, 1e4, xtol=1e-12, rtol=1e-14)
    return w / (2 * math.pi)


def test_sizing_keeps_cables_within_the_angle_and_delta_bound():
    """The sized bandwidth, checked by the coupled run; the |δ| bound, checked with the field:
    at δ = the bound, the residual gravity equals the fraction of the orbit peak on the limiting joint."""
    from zerog.rig.sizing import size_rig

    t = np.linspace(0, 6, 121)
    s = size_rig(ARM, Rig.paper(ARM), TRAJ, t, max_cable_angle_deg=0.05, torque_fraction=0.01, g=G)
    assert s.bandwidth_hz == pytest.approx(_bandwidth_from_the_error_series(Rig.paper(ARM), t, 0.05), rel=1e-4)
    assert [n.name for n in s.servos] == ["rotation", "linear 2", "linear 3"]
    assert s.servos[0].max_speed == pytest.approx(math.radians(0.5) * 6, rel=1e-6)  # q̇1 peaks at 3°/s
    servo = Servo(bandwidth_hz=s.bandwidth_hz, damping=s.damping)
    t_run = np.linspace(0, 6, 31)
    r = simulate_rig(ARM, Rig.paper(ARM, rotation=servo, linear=servo), TRAJ, t_run, rtol=1e-8, atol=1e-10, g=G)
    assert np.degrees(r.cable_angle).max() <= 0.05
    # a bandwidth half as high breaks the limit: the estimate is not wildly conservative
    slow = Servo(bandwidth_hz=s.bandwidth_hz / 2, damping=s.damping)
    r2 = simulate_rig(ARM, Rig.paper(ARM, rotation=slow, linear=slow), TRAJ, t_run, rtol=1e-8, atol=1e-10, g=G)
    assert np.degrees(r2.cable_angle).max() > 0.05
    j = s.limiting_joint
    field = zerog.Offload(added_mass=(0.0, 0.0, 0.0), unloading_error=-s.max_abs_delta)
    q, qd, qdd = TRAJ(t)
    resid = zerog.gravity_torque(ARM, field, q)
    orbit = zerog.inverse_dynamics(ARM, zerog.Orbit(), q, qd, qdd)
    assert np.max(np.abs(resid[:, j])) == pytest.approx(0.01 * np.max(np.abs(orbit[:, j])), rel=1e-9)


def test_rig_follows_a_moved_and_turned_base():
    """The boom pivots on joint 1's axis wherever the base stands: moving the base 0.5 m and turning
    it by 90° about the vertical changes nothing in the joint torques or the cable angles."""
    c, s = 0.0, 1.0
    base = np.array([[c, -s, 0, 0.5], [s, c, 0, -0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]])
    moved = zerog.Arm(ARM.links, convention=ARM.convention, base=base, name="moved")
    servo = Servo(bandwidth_hz=20.0, damping=0.9)
    t = np.linspace(0, 2, 11)
    a = simulate_rig(ARM, Rig.paper(ARM, rotation=servo, linear=servo), TRAJ, t, g=G)
    b = simulate_rig(moved, Rig.paper(moved, rotation=servo, linear=servo), TRAJ, t, g=G)
    assert np.allclose(a.tau, b.tau, atol=1e-9) and np.allclose(a.cable_angle, b.cable_angle, atol=1e-10)
    down = zerog.Arm(ARM.links, base=np.diag([1.0, -1.0, -1.0, 1.0]))
    with pytest.raises(RigError, match=r"joint 1's axis points along \[0.0, 0.0, -1.0\], expected \(0, 0, 1\)"):
        Rig.paper(down).check(down)


def test_paper_rig_scenario_end_to_end(paper_rig_run):
    """`zerog run paper-rig` as shipped (conftest's ``paper_rig_run``, shared with test_report.py), its MuJoCo
    cross-check on: the budget closes to ≤ 1e-9 N·m, the rig run
    agrees with the same rig in MuJoCo within the stated tolerances (1e-6 of each joint's torque scale and of its own
    peak torque, 1e-6 rad of cable angle;
    zerog.crosscheck.mujoco_rig.TOLERANCES), summary.json carries the budget, rig and crosscheck keys, the rig
    figures are written."""
    import json

    from zerog.scenario import load

    sc = load("paper-rig")
    assert sc.rig is not None and len(sc.rig.suspensions) == 2 and sc.crosscheck
    out, stdout = paper_rig_run
    files = {p.name for p in out.iterdir()}
    assert {"budget_joint1.png", "budget_joint2.png", "budget_joint3.png", "cable_angles.png", "servos.png",
            "joint1_crosscheck.png", "ground_test_vs_orbit.png", "fields.png"} <= files
    s = json.loads((out / "summary.json").read_text())
    b = s["budget"]
    assert b["closure_error_Nm"] <= 1e-9
    assert set(b["parts"]) == {"residual_gravity", "added_inertia", "cable_angle", "friction", "remainder"}
    assert all(len(v) == 3 for v in b["parts"].values()) and len(b["total_peak_Nm"]) == 3
    rig = s["rig"]
    assert len(rig["max_cable_angle_deg"]) == 2 and len(rig["max_servo_speed"]) == 3 and len(rig["max_servo_accel"]) == 3
    # the servos respect the scenario's limits: 30 °/s on the boom, 0.5 m/s on the carriages
    assert rig["max_servo_speed"][0] <= math.radians(30) * (1 + 1e-9) and max(rig["max_servo_speed"][1:]) <= 0.5
    # residual gravity = −δ × the 1 g holding torque of link and hook along the rig's own motion, δ = −0.5 %
    # (the scenario's beams carry (1 + δ)(m + hook)·g; cables from the centres of mass): exact, not a band
    import csv

    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    col = {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}
    q_rig = np.column_stack([col[f"q{j + 1}_rig_rad"] for j in range(3)])
    carried = np.zeros(ARM.n)  # m + hook on each suspended link
    for sus in sc.rig.suspensions:
        carried[sus.link] = ARM.links[sus.link].mass + sus.hook_mass
    hold = holding_torque(ARM, carried, q_rig, g=G)
    assert b["parts"]["residual_gravity"] == pytest.approx(np.max(np.abs(0.005 * hold), axis=0), rel=1e-9, abs=1e-12)
    assert b["parts"]["residual_gravity"][1] > 0.1  # and it is there: 0.5 % of ≈ 42 N·m
    cc = s["crosscheck"]
    assert cc["passed"] and cc["tolerance"] == {"torque_rel": 1e-6, "cable_angle_rad": 1e-6}
    assert max(cc["max_torque_rel_diff"]) <= 1e-6 and max(cc["max_cable_angle_diff_rad"]) <= 1e-6
    assert max(cc["max_torque_rel_diff_of_own_peak"]) <= 1e-6  # the stricter figure holds too
    # the scale is at least each joint's peak (MuJoCo's, within 1e-6 of zerog's) and the 1 g torque where larger
    assert np.all(np.array(cc["torque_scale_Nm"]) >= np.array(s["ground_test"]["peak_torque_Nm"]) * (1 - 1e-6))
    assert cc["torque_scale_Nm"][1] > 100 * s["ground_test"]["peak_torque_Nm"][1]  # joint 2: ≈ 1/δ × its rig torque
    assert "within tolerance" in " ".join(stdout.split())


def test_cli_rig_size():
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "zerog.cli", "rig", "size", "paper-rig", "--max-cable-angle-deg", "0.1"],
                          capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stderr
    assert "bandwidth" in proc.stdout and "unloading accuracy: |δ| ≤" in proc.stdout
