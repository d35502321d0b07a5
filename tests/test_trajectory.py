"""Motion profiles: derivatives, boundary conditions, limits, validation, shapes."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import zerog
from zerog.errors import JointLimitError, TrajectoryError, ZerogError
from zerog.trajectory import Cubic, MinimumJerk, Quintic, Trajectory, Trapezoidal, UniformAcceleration

EPS = np.finfo(float).eps
DEG = math.pi / 180


# ---------------------------------------------------------------------------
# a set of profiles, and where each has breakpoints (q⃛ or q̈ jumps)
# ---------------------------------------------------------------------------

_W = np.array([[0.0, 1.0, -0.5], [0.8, 0.2, -0.5], [0.3, -0.4, 0.7], [1.5, -0.1, 0.2], [1.0, 0.6, -0.3]])
_T = np.array([0.0, 0.7, 1.5, 3.0, 4.0])


def _profiles():
    return {
        "uniform": UniformAcceleration([0.1, -0.2, 0.3], np.radians([0.5, -0.5, 1.0]), [0.01, 0.0, -0.02],
                                       duration=20.0, t0=1.5),
        "trapezoidal": Trapezoidal([0.0, 1.0, -1.0, 0.3], [2.0, 0.5, -1.0, 0.25], v_max=[1.0, 0.5, 2.0, 1.0],
                                   a_max=[2.0, 1.0, 3.0, 1.0], t0=0.5),
        "triangular": Trapezoidal([0.0, 0.0], [0.1, -0.05], v_max=1.0, a_max=1.0),
        "cubic": Cubic(_T, _W, qd_start=[0.2, 0.0, -0.1], qd_end=0.0),
        "quintic": Quintic(_T + 2.0, _W),
        "quintic-given": Quintic([0.0, 1.0, 2.5], [[0.0, 1.0], [0.5, 0.0], [2.0, 0.5]],
                                 qd=[[0.0, 0.0], [1.0, -0.5], [0.0, 0.3]], qdd=[[0.0, 0.0], [0.2, 1.0], [0.0, -1.0]]),
        "minjerk": MinimumJerk([0.0, 1.0, -2.0], [1.0, 0.0, 2.0], duration=2.5, t0=1.0),
    }


PROFILES = _profiles()


def breakpoints(tr: Trajectory) -> np.ndarray:
    pts = [tr.t0, tr.t_end]
    if isinstance(tr, Trapezoidal):
        pts += list(tr.t0 + tr.blend_time) + list(tr.t_end - tr.blend_time)
    if isinstance(tr, (Cubic, Quintic)):
        pts += list(tr.times)
    return np.array(pts)


def interior_times(tr: Trajectory, rng, k=400, margin=3e-3) -> np.ndarray:
    t = rng.uniform(tr.t0, tr.t_end, 4 * k)
    far = np.min(np.abs(t[:, None] - breakpoints(tr)[None, :]), axis=1) > margin
    t = t[far][:k]
    assert t.size > 50
    return t


# ---------------------------------------------------------------------------
# derivatives against central finite differences
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(PROFILES))
def test_derivatives_match_finite_differences(name, rng):
    """q̇ ≈ [q(t+h) − q(t−h)] / 2h and q̈ ≈ the same of q̇, at interior times away from breakpoints.

    Tolerance: a central difference of f with step h errs by at most
    h²/6·max|f'''| (truncation) plus about 2·eps·max|f|/h (rounding of the two
    values; the denominator is the actual float step, so the times add no
    error). f''' is q⃛ for the q̇ check and q⁗ for the q̈ check; both are
    estimated from the analytic q̈ with a coarser step H = 1e-3 s (exact for
    the piecewise polynomials here: q̈ is at most cubic on each piece). We
    allow 10× that bound, and 1e-13 absolute for round-off in the profile's own
    evaluation.
    """
    tr = PROFILES[name]
    t = interior_times(tr, rng)
    h, H = 1e-5, 1e-3
    tp, tm = t + h, t - h
    dt = (tp - tm)[:, None]
    q, qd, qdd = tr(t)
    qp, qdp, _ = tr(tp)
    qm, qdm, _ = tr(tm)
    a_p, a_m = tr(t + H)[2], tr(t - H)[2]
    jerk = np.max(np.abs(a_p - a_m)) / (2 * H)  # max |q⃛|
    snap = np.max(np.abs(a_p - 2 * qdd + a_m)) / H**2  # max |q⁗|
    tol_qd = 10 * (h**2 / 6 * jerk + 2 * EPS * np.max(np.abs(q)) / h) + 1e-13
    tol_qdd = 10 * (h**2 / 6 * snap + 2 * EPS * np.max(np.abs(qd)) / h) + 1e-13
    assert np.max(np.abs((qp - qm) / dt - qd)) <= tol_qd
    assert np.max(np.abs((qdp - qdm) / dt - qdd)) <= tol_qdd
    # and the tolerances are not vacuous
    assert tol_qd < 1e-7 and tol_qdd < 1e-6


# ---------------------------------------------------------------------------
# boundary conditions and holding outside the span
# ---------------------------------------------------------------------------


def _start_end(tr):
    if isinstance(tr, (Trapezoidal, MinimumJerk)):
        return tr.q0, tr.q1
    if isinstance(tr, (Cubic, Quintic)):
        return tr.waypoints[0], tr.waypoints[-1]
    raise AssertionError


@pytest.mark.parametrize("name", [k for k in PROFILES if k != "uniform"])
def test_start_end_and_hold(name):
    tr = PROFILES[name]
    start, end = _start_end(tr)
    q, qd, _ = tr(tr.t0)
    assert np.allclose(q, start, rtol=0, atol=1e-14)
    q, qd, qdd = tr(tr.t_end)
    assert np.allclose(q, end, rtol=0, atol=1e-13)
    # outside the span: held at rest
    for t, pos in ((tr.t0 - 1.0, start), (tr.t0 - 1e-9, start), (tr.t_end + 1e-9, end), (tr.t_end + 7.0, end)):
        q, qd, qdd = tr(t)
        assert np.allclose(q, pos, rtol=0, atol=1e-13)
        assert np.all(qd == 0) and np.all(qdd == 0)


@pytest.mark.parametrize("name", ["trapezoidal", "triangular", "minjerk", "quintic"])
def test_rest_to_rest_velocities(name):
    tr = PROFILES[name]
    for t in (tr.t0, tr.t_end):
        assert np.allclose(tr(t)[1], 0.0, rtol=0, atol=1e-13)


def test_minimum_jerk_boundaries_and_peak():
    tr = PROFILES["minjerk"]
    d = tr.q1 - tr.q0
    for t in (tr.t0, tr.t_end):
        q, qd, qdd = tr(t)
        assert np.allclose(qd, 0, atol=1e-14) and np.allclose(qdd, 0, atol=1e-14)
    q, qd, qdd = tr(tr.t0 + tr.duration / 2)
    assert np.allclose(q, (tr.q0 + tr.q1) / 2, atol=1e-15)
    assert np.allclose(qd, 1.875 * d / tr.duration, atol=1e-14)  # the peak, 15/8 · Δ/T
    assert np.allclose(qdd, 0, atol=1e-14)
    tt = np.linspace(tr.t0, tr.t_end, 2001)
    assert np.allclose(np.max(np.abs(tr(tt)[1]), axis=0), 1.875 * np.abs(d) / tr.duration, rtol=1e-6)


def test_cubic_end_velocities_and_scipy():
    """The clamped spline is the same curve as scipy's CubicSpline with first-derivative end conditions."""
    from scipy.interpolate import CubicSpline

    tr = PROFILES["cubic"]
    assert np.allclose(tr(tr.t0)[1], [0.2, 0.0, -0.1], atol=1e-14)
    assert np.allclose(tr(tr.t_end)[1], 0.0, atol=1e-14)
    ref = CubicSpline(_T, _W, bc_type=((1, [0.2, 0.0, -0.1]), (1, [0.0, 0.0, 0.0])))
    tt = np.linspace(tr.t0, tr.t_end, 777)
    q, qd, qdd = tr(tt)
    for k, got in enumerate((q, qd, qdd)):
        assert np.max(np.abs(got - ref(tt, k))) < 1e-12


def test_cubic_and_quintic_continuity_at_knots():
    """q, q̇, q̈ are continuous at interior knots (C²): values 1e-10 s either side agree to ~2e-10·max|q⃛|."""
    eps = 1e-10
    for tr in (PROFILES["cubic"], PROFILES["quintic"], PROFILES["quintic-given"]):
        inner = tr.times[1:-1]
        for k in range(3):
            left, right = tr(inner - eps)[k], tr(inner + eps)[k]
            assert np.max(np.abs(left - right)) < 1e-7, (type(tr).__name__, k)


def test_quintic_meets_waypoint_velocities_and_accelerations():
    tr = PROFILES["quintic-given"]
    q, qd, qdd = tr(tr.times)
    assert np.allclose(q, tr.waypoints, atol=1e-14)
    assert np.allclose(qd, [[0.0, 0.0], [1.0, -0.5], [0.0, 0.3]], atol=1e-13)
    assert np.allclose(qdd, [[0.0, 0.0], [0.2, 1.0], [0.0, -1.0]], atol=1e-12)


def test_quintic_default_rule():
    """Zero at the ends; interior: mean slope if both neighbours agree in sign, else 0; q̈ = central 2nd difference."""
    times = [0.0, 1.0, 3.0, 4.0]
    w = [[0.0, 0.0], [1.0, 2.0], [3.0, 1.0], [4.0, 1.0]]
    tr = Quintic(times, w)
    s = np.array([[1.0, 2.0], [1.0, -0.5], [1.0, 0.0]])  # segment slopes
    assert tr.qd.tolist() == [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]
    expected_qdd = np.zeros((4, 2))
    expected_qdd[1] = 2 * (s[1] - s[0]) / 3.0
    expected_qdd[2] = 2 * (s[2] - s[1]) / 3.0
    assert np.allclose(tr.qdd, expected_qdd, atol=1e-15)
    q, qd, qdd = tr(np.array(times))
    assert np.allclose(qd, tr.qd, atol=1e-13) and np.allclose(qdd, tr.qdd, atol=1e-12)
    # for equally spaced points on a parabola, the rule reproduces it exactly
    tp = np.linspace(0.0, 2.0, 5)
    par = Quintic(tp, (tp**2)[:, None])
    assert np.allclose(par.qd[1:-1, 0], 2 * tp[1:-1]) and np.allclose(par.qdd[1:-1, 0], 2.0)


# ---------------------------------------------------------------------------
# Trapezoidal
# ---------------------------------------------------------------------------


def _alone(D, v, a):
    """Duration of one joint moving D alone under v, a (the closed forms, written independently)."""
    return D / v + v / a if D >= v * v / a else 2 * math.sqrt(D / a)


@pytest.mark.parametrize("name", ["trapezoidal", "triangular"])
def test_trapezoidal_limits_and_synchronised_finish(name):
    tr = PROFILES[name]
    D = np.abs(tr.q1 - tr.q0)
    T = max(_alone(d, v, a) for d, v, a in zip(D, tr.v_max, tr.a_max) if d > 0)
    assert tr.duration == pytest.approx(T, rel=1e-15)  # the slowest joint sets the duration
    tt = np.linspace(tr.t0 - 0.5, tr.t_end + 0.5, 20001)
    q, qd, qdd = tr(tt)
    assert np.all(np.max(np.abs(qd), axis=0) <= tr.v_max * (1 + 1e-12))
    assert np.all(np.max(np.abs(qdd), axis=0) <= tr.a_max)
    # every moving joint is still moving just before t_end and is at q1 at t_end
    moving = D > 0
    qd_late = tr(tr.t_end - 1e-6)[1]
    assert np.all(np.abs(qd_late[moving]) > 0)
    assert np.allclose(tr(tr.t_end)[0], tr.q1, atol=1e-14)
    # the joint that stays put never moves
    assert np.all(q[:, ~moving] == tr.q0[~moving]) and np.all(qd[:, ~moving] == 0)


def test_trapezoidal_synchronisation_rule():
    """Others keep a_max and cruise at v_j = 2D/(T + √(T² − 4D/a)); the slowest cruises at v_max."""
    tr = PROFILES["trapezoidal"]  # joint 0 is the slowest: 2/1 + 1/2 = 2.5 s
    T = tr.duration
    assert T == 2.5
    D = np.abs(tr.q1 - tr.q0)
    assert tr.cruise_velocity[0] == pytest.approx(1.0, rel=1e-15)
    for j in (1, 3):
        v = 2 * D[j] / (T + math.sqrt(T**2 - 4 * D[j] / tr.a_max[j]))
        assert tr.cruise_velocity[j] == pytest.approx(v, rel=1e-13)
        assert tr.acceleration[j] == tr.a_max[j]
        # distance covered: blends at a_max plus the cruise
        tb = tr.blend_time[j]
        assert v * tb + v * (T - 2 * tb) == pytest.approx(D[j], rel=1e-13)
        # the cruise is reached: |q̇| = v_j at mid-time
        assert abs(tr(tr.t0 + T / 2)[1][j]) == pytest.approx(v, rel=1e-13)
    assert tr.cruise_velocity[2] == 0 and tr.acceleration[2] == 0  # joint 2 stays at −1


def test_trapezoidal_triangular_case():
    tr = PROFILES["triangular"]  # D = 0.1 < v²/a = 1: never reaches v_max
    assert tr.duration == pytest.approx(2 * math.sqrt(0.1), rel=1e-15)
    peak = np.max(np.abs(tr(np.linspace(0, tr.duration, 4001))[1]), axis=0)
    assert peak[0] == pytest.approx(math.sqrt(0.1), rel=1e-6) and peak[0] < 1.0
    half = tr.duration / 2
    assert tr.blend_time[0] == pytest.approx(half, rel=1e-15)  # accelerate, then decelerate at once
    assert tr(half * 0.999)[2][0] == 1.0 and tr(half)[2][0] == -1.0 and tr(half * 1.001)[2][0] == -1.0
    assert tr(half)[0][0] == pytest.approx(0.05, rel=1e-14)
    # joint 2 (half the distance) keeps a_max and cruises: a trapezoid of the same duration
    T, D = tr.duration, 0.05
    assert tr.cruise_velocity[1] == pytest.approx(2 * D / (T + math.sqrt(T**2 - 4 * D)), rel=1e-14)
    assert tr(half)[1][1] == pytest.approx(-tr.cruise_velocity[1], rel=1e-14) and tr(half)[2][1] == 0


def test_trapezoidal_no_motion_and_scalar_limits():
    tr = Trapezoidal([0.5, -0.5], [0.5, -0.5], v_max=1.0, a_max=1.0, t0=2.0)
    assert tr.duration == 0.0 and tr.t_end == 2.0
    q, qd, qdd = tr(np.array([0.0, 2.0, 5.0]))
    assert np.all(q == [0.5, -0.5]) and np.all(qd == 0) and np.all(qdd == 0)
    tr2 = Trapezoidal([0.0, 0.0], [1.0, 1.0], v_max=[1.0, 1.0], a_max=2.0)
    assert tr2.v_max.tolist() == [1.0, 1.0] and tr2.a_max.tolist() == [2.0, 2.0]


# ---------------------------------------------------------------------------
# UniformAcceleration
# ---------------------------------------------------------------------------


def test_uniform_acceleration_closed_form(rng):
    q0, qdd, qd0, t0 = np.array([0.1, -0.2, 0.3]), np.array([0.5, -0.3, 1.2]), np.array([0.01, 0.2, -0.02]), 1.5
    tr = UniformAcceleration(q0, qdd, qd0, duration=20.0, t0=t0)
    assert tr.t_end == 21.5 and tr.n == 3
    t = rng.uniform(t0, 40.0, 500)  # also beyond t_end: the formula goes on
    tau = (t - t0)[:, None]
    q, qd, a = tr(t)
    assert np.allclose(q, q0 + qd0 * tau + 0.5 * qdd * tau**2, rtol=1e-15, atol=1e-15)
    assert np.allclose(qd, qd0 + qdd * tau, rtol=1e-15, atol=1e-15)
    assert np.all(a == qdd)
    q, qd, a = tr(t0 - 3.0)  # before the start: at rest at q0
    assert np.all(q == q0) and np.all(qd == 0) and np.all(a == 0)


def test_paper_motion_after_20_s():
    """The seed paper's uniformly accelerated joints, (0.5, −0.5, 1) °/s² from rest: Δq after 20 s."""
    tr = UniformAcceleration(np.zeros(3), np.radians([0.5, -0.5, 1.0]), duration=20.0)
    q, qd, qdd = tr(20.0)
    assert np.allclose(np.degrees(q), [100.0, -100.0, 200.0], rtol=1e-14, atol=0)
    assert np.allclose(np.degrees(qd), [10.0, -10.0, 20.0], rtol=1e-14, atol=0)
    assert np.allclose(np.degrees(qdd), [0.5, -0.5, 1.0], rtol=1e-14, atol=0)


# ---------------------------------------------------------------------------
# joint limits
# ---------------------------------------------------------------------------


def _two_joint_arm():
    return zerog.Arm([
        zerog.Link(a=0.5, limits=(-math.pi / 2, math.pi / 2), name="shoulder"),
        zerog.Link(joint="prismatic", limits=(-0.5, 0.5), name="slide"),
    ])


def test_limit_crossing_at_known_time():
    """Joint 1 accelerates from rest at (π/2)/(½·3.2²) rad/s²: it reaches its 90° limit at exactly t = 3.2 s."""
    arm = _two_joint_arm()
    qdd1 = (math.pi / 2) / (0.5 * 3.2**2)
    tr = UniformAcceleration([0.0, 0.0], [qdd1, 0.0], [0.0, 0.05], duration=5.0)
    t = np.linspace(0.0, 5.0, 41)  # every 0.125 s: 3.125 inside, 3.25 outside
    with pytest.raises(JointLimitError) as info:
        tr.check_limits(arm, t)
    err = info.value
    assert err.joint == 0
    assert err.time == pytest.approx(3.2, abs=1e-6)
    assert abs(err.time - 3.2) < 2e-9  # refined by bisection to ~1e-9 s
    assert err.time >= 3.2 - 1e-12  # the first time known to be outside
    assert err.value == pytest.approx(math.pi / 2, abs=1e-8)
    q_sample = math.degrees(0.5 * qdd1 * 3.25**2)  # 92.8345°
    assert str(err) == (
        f"joint 1 ('shoulder') leaves its limits at t = 3.2 s: q = {q_sample:.6g}° > upper limit 90° "
        "at the next sample, t = 3.25 s"
    )
    assert str(err) == (
        "joint 1 ('shoulder') leaves its limits at t = 3.2 s: q = 92.8345° > upper limit 90° at the next sample, t = 3.25 s"
    )
    assert isinstance(err, ZerogError) and isinstance(err, ValueError)


def test_prismatic_lower_limit_message():
    arm = _two_joint_arm()
    tr = MinimumJerk([0.0, 0.1], [0.0, -0.7], duration=2.0)  # crosses −0.5 m at s where 10s³−15s⁴+6s⁵ = 0.75
    with pytest.raises(JointLimitError) as info:
        tr.check_limits(arm, np.linspace(0.0, 2.0, 11))
    err = info.value
    # s* solves 10s³ − 15s⁴ + 6s⁵ = 0.75 (by numpy's polynomial roots, independently of the bisection)
    roots = np.roots([6.0, -15.0, 10.0, 0.0, 0.0, -0.75])
    s_star = min(r.real for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < 1)
    assert err.joint == 1 and err.time == pytest.approx(2.0 * s_star, abs=1e-8)
    assert err.value == pytest.approx(-0.5, abs=1e-8)
    i = int(np.ceil(2.0 * s_star / 0.2))  # first sample past the crossing
    q_sample = float(tr(np.linspace(0.0, 2.0, 11)[i])[0][1])
    assert str(err) == (
        f"joint 2 ('slide') leaves its limits at t = {2.0 * s_star:.6g} s: q = {q_sample:.6g} m < lower limit -0.5 m "
        f"at the next sample, t = {0.2 * i:.6g} s"
    )


def test_paper_motion_leaves_joint_3_limit():
    """From zero, the paper's 1 °/s² on joint 3 reaches +180° at t = √360 s, before the 20 s are up."""
    arm = zerog.paper_arm()
    tr = UniformAcceleration(np.zeros(3), np.radians([0.5, -0.5, 1.0]), duration=20.0)
    with pytest.raises(JointLimitError) as info:
        tr.check_limits(arm, np.linspace(0.0, 20.0, 201))
    err = info.value
    assert err.joint == 2 and err.time == pytest.approx(math.sqrt(360.0), abs=1e-6)
    assert str(err) == (
        "joint 3 ('arm 2') leaves its limits at t = 18.9737 s: q = 180.5° > upper limit 180° at the next sample, t = 19 s"
    )
    # started at θ3 = −90° the same motion ends at +110°: inside ±180° throughout
    UniformAcceleration(np.radians([0.0, 0.0, -90.0]), np.radians([0.5, -0.5, 1.0]), duration=20.0).check_limits(arm)
    UniformAcceleration(np.radians([0.0, 0.0, -90.0]), np.radians([0.5, -0.5, 1.0]), duration=20.0).check_limits(
        arm, np.linspace(0.0, 20.0, 57))


def test_limits_earliest_crossing_among_joints():
    """Both joints are outside at the coarse sample t = 2 s; joint 2 crossed first (1.2 s < 1.3 s)."""
    arm = zerog.Arm([zerog.Link(limits=(-1.0, 1.0), name="a"), zerog.Link(limits=(-1.0, 1.0), name="b")])
    tr = UniformAcceleration([0.0, 0.0], [0.0, 0.0], [1 / 1.3, -1 / 1.2], duration=2.0)
    with pytest.raises(JointLimitError) as info:
        tr.check_limits(arm, [2.0, 0.0])  # unsorted on purpose
    err = info.value
    assert err.joint == 1 and err.time == pytest.approx(1.2, abs=1e-8) and err.value == pytest.approx(-1.0, abs=1e-8)
    assert str(err).startswith("joint 2 ('b') leaves its limits at t = 1.2 s: q = -95.4930° < lower limit -57.2958°"
                               .replace("-95.4930", f"{math.degrees(-2 / 1.2):.6g}"))


def test_limits_outside_at_first_sample_and_inside():
    arm = _two_joint_arm()
    tr = MinimumJerk([0.0, 0.6], [0.0, 0.0], duration=1.0)
    with pytest.raises(JointLimitError) as info:
        tr.check_limits(arm, [0.0, 0.5, 1.0])
    err = info.value
    assert (err.joint, err.time, err.value) == (1, 0.0, 0.6)
    assert str(err) == "joint 2 ('slide') is outside its limits at the first sample, t = 0 s: q = 0.6 m > upper limit 0.5 m"
    # on the limit is not outside; a motion inside passes (returns None)
    assert MinimumJerk([-math.pi / 2, 0.5], [math.pi / 2, -0.5], duration=1.0).check_limits(arm) is None
    for name, tr in PROFILES.items():
        if tr.n == 3 and name != "uniform":  # "uniform" runs joint 3 past 180° (by t = 20.73 s)
            tr.check_limits(zerog.paper_arm(), np.linspace(tr.t0, tr.t_end, 301))


def test_limits_wrong_arm():
    with pytest.raises(TrajectoryError) as info:
        PROFILES["quintic-given"].check_limits(zerog.paper_arm())
    assert str(info.value) == (
        "Quintic has n = 2 joints but arm 'paper' has 3; expected a trajectory with one value per joint of the arm"
    )
    with pytest.raises(TrajectoryError, match=r"check_limits arm = 'paper'; expected a zerog.Arm"):
        PROFILES["minjerk"].check_limits("paper")


# ---------------------------------------------------------------------------
# bad inputs
# ---------------------------------------------------------------------------

BAD = [
    (lambda: Cubic([0, 2, 1], [[0], [1], [2]]),
     "Cubic times = (0.0, 2.0, 1.0) s are not increasing; expected strictly increasing times"),
    (lambda: Quintic([0, 1, 1], [[0], [1], [2]]),
     "Quintic times = (0.0, 1.0, 1.0) s are not increasing; expected strictly increasing times"),
    (lambda: Cubic([0, 1, 2], [0, 1, 2]),
     "Cubic waypoints has shape (3,); expected (3, n): one row of n ≥ 1 joint values (rad or m) for each of the 3 times"),
    (lambda: Quintic([0, 1, 2], [[0, 1], [1, 2]]),
     "Quintic waypoints has shape (2, 2); expected (3, n): one row of n ≥ 1 joint values (rad or m) for each of the 3 times"),
    (lambda: Cubic([0], [[1.0]]),
     "Cubic times has shape (1,); expected (K,) with K ≥ 2 times in s"),
    (lambda: Cubic([0, math.inf], [[0], [1]]),
     "Cubic times = (0.0, inf) s holds inf; expected finite numbers in s"),
    (lambda: MinimumJerk([0, math.nan], [1, 1], 1.0),
     "MinimumJerk q0 = (0.0, nan) rad or m holds NaN; expected finite numbers in rad or m"),
    (lambda: Quintic([0, 1], [[0], [1]], qdd=[[0], [math.nan]]),
     "Quintic qdd = ((0.0,), (nan,)) rad/s² or m/s² holds NaN; expected finite numbers in rad/s² or m/s²"),
    (lambda: Trapezoidal([0], [1], v_max=-1.0, a_max=1.0),
     "Trapezoidal v_max = -1.0 rad/s or m/s; expected a finite number > 0 rad/s or m/s"),
    (lambda: Trapezoidal([0, 0], [1, 1], v_max=[1.0, -2.0], a_max=1.0),
     "Trapezoidal v_max = (1.0, -2.0) rad/s or m/s; expected finite numbers > 0 rad/s or m/s"),
    (lambda: Trapezoidal([0, 0], [1, 1], v_max=1.0, a_max=0.0),
     "Trapezoidal a_max = 0.0 rad/s² or m/s²; expected a finite number > 0 rad/s² or m/s²"),
    (lambda: Trapezoidal([0, 0], [1, 1], v_max=[1.0, 1.0, 1.0], a_max=1.0),
     "Trapezoidal v_max has shape (3,); expected a single number or (2,) (one per joint, in rad/s or m/s)"),
    (lambda: MinimumJerk([0, 1], [1], 1.0),
     "MinimumJerk q1 has shape (1,); expected (2,), the shape of q0 (one value per joint, in rad or m)"),
    (lambda: MinimumJerk(0.0, 1.0, 1.0),
     "MinimumJerk q0 has shape (); expected (n,) with n ≥ 1 (one value per joint, in rad or m)"),
    (lambda: MinimumJerk([0.0], [1.0], -2.0),
     "MinimumJerk duration = -2.0 s; expected a finite number > 0 s"),
    (lambda: UniformAcceleration([0.0], [1.0], duration=0.0),
     "UniformAcceleration duration = 0.0 s; expected a finite number > 0 s"),
    (lambda: UniformAcceleration([0.0], [1.0], duration=1.0, t0=math.nan),
     "UniformAcceleration t0 = nan s; expected a finite number in s"),
    (lambda: UniformAcceleration([0.0], [1.0], qd0=[1.0, 2.0], duration=1.0),
     "UniformAcceleration qd0 has shape (2,); expected a single number or (1,) (one per joint, in rad/s or m/s)"),
    (lambda: Quintic([0, 1], [[0], [1]], qd=[[0], [1], [2]]),
     "Quintic qd has shape (3, 1); expected (2, n = 1), the shape of waypoints (one row per waypoint, in rad/s or m/s)"),
    (lambda: Cubic([0, 1], [[0], ["a"]]),
     "Cubic waypoints = [[0], ['a']] is not an array of real numbers; expected finite numbers in rad or m"),
    (lambda: MinimumJerk([0.0], [1.0], duration=True),
     "MinimumJerk duration = True is not a number; expected a finite number > 0 s"),
    (lambda: PROFILES["minjerk"](math.nan),
     "MinimumJerk t = nan s; expected finite numbers in s"),
    (lambda: PROFILES["cubic"].check_limits(zerog.paper_arm(), []),
     "Cubic.check_limits t is empty; expected at least one time in s"),
]


@pytest.mark.parametrize("make, message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_inputs(make, message):
    with pytest.raises(TrajectoryError) as info:
        make()
    assert str(info.value) == message
    assert isinstance(info.value, ValueError) and isinstance(info.value, ZerogError)


def test_frozen():
    tr = PROFILES["cubic"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.times = np.arange(5.0)
    with pytest.raises(ValueError):
        tr.waypoints[0, 0] = 3.0  # read-only arrays
    q, _, _ = tr(1.0)
    q[0] = 7.0  # results are fresh arrays
    assert tr(1.0)[0][0] != 7.0


# ---------------------------------------------------------------------------
# shapes
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(PROFILES))
def test_shapes(name):
    tr = PROFILES[name]
    n = tr.n
    t_ab = np.linspace(tr.t0 - 0.3, tr.t_end + 0.3, 24).reshape(4, 6)
    flat = tr(t_ab.ravel())
    for out in tr(float(t_ab[1, 2])):
        assert out.shape == (n,)
    for out in tr(np.float64(t_ab[0, 0])):
        assert out.shape == (n,)
    for out, ref in zip(tr(t_ab.ravel()), flat):
        assert out.shape == (24, n)
    for out, ref in zip(tr(t_ab), flat):
        assert out.shape == (4, 6, n)
        assert np.array_equal(out.reshape(24, n), ref)
    for out, ref in zip(tr(float(t_ab[1, 2])), flat):
        assert np.array_equal(out, ref[8])
    for out in tr([]):
        assert out.shape == (0, n)


# ---------------------------------------------------------------------------
# property: the splines are scipy's splines, over wide ranges
# ---------------------------------------------------------------------------


@st.composite
def waypoint_sets(draw):
    """2–10 waypoints of 1–3 joints: start time anywhere in ±1e4 s, gaps from 1 ms to 1000 s (neighbours
    up to 1e6 apart), values 0 or of magnitude 1e-6 to 1e3, rates 0 or 1e-6 to 1e2."""
    K = draw(st.integers(2, 10))
    n = draw(st.integers(1, 3))
    t0 = draw(st.floats(-1e4, 1e4))
    gaps = 10.0 ** np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=K - 1, max_size=K - 1)))
    times = t0 + np.concatenate([[0.0], np.cumsum(gaps)])
    assume(np.all(np.diff(times) > 0))  # a 1 ms gap on top of 1e4 s is still resolved, but say so
    def numbers(size, top):  # 0, or magnitudes from 1e-6 to top
        return np.array(draw(st.lists(st.one_of(st.just(0.0), st.floats(1e-6, top), st.floats(-top, -1e-6)),
                                      min_size=size, max_size=size)))

    vals = numbers(K * n, 1e3).reshape(K, n)
    ends = numbers(2 * n, 1e2).reshape(2, n)
    rates = numbers(2 * K * n, 1e2).reshape(2, K, n)
    u = np.array(draw(st.lists(st.floats(0.001, 0.999), min_size=4, max_size=4)))
    return times, vals, ends, rates, u


def _per_segment_error(tr, refs, times, u):
    """max over segments, joints and q, q̇, q̈ of |zerog − reference| / (that segment's max |reference|),
    inside the segments (at fractions u of each) and at the knots (scaled by both neighbours)."""
    h = np.diff(times)
    inside = times[:-1, None] + h[:, None] * u[None, :]  # (K-1, S)
    grid = times[:-1, None] + h[:, None] * np.linspace(0.0, 1.0, 11)[None, :]  # for each segment's scale
    got_in, got_knot = tr(inside), tr(times)
    errs = []
    for j, ref in enumerate(refs):
        for k in range(3):
            r_in = ref(inside, k)
            # each segment's own scale; floored at 1e-12 of its rounding scale (values, h·rates, h²·accelerations
            # at its ends, over h^k), below which the q^(k) of two codes cannot be compared relatively
            ends = [np.abs(ref.knot(i)[:, j]) * (1.0 if i == 0 else np.concatenate([h, [h[-1]]]) ** i) for i in range(3)]
            rounding = sum(np.maximum(e[:-1], e[1:]) for e in ends) / h**k
            scale = np.maximum(np.maximum(np.max(np.abs(r_in), axis=1), np.max(np.abs(ref(grid, k)), axis=1)),
                               1e-12 * rounding) + 1e-300
            errs.append(np.max(np.max(np.abs(got_in[k][..., j] - r_in), axis=1) / scale))
            around = np.maximum(np.concatenate([[0.0], scale]), np.concatenate([scale, [0.0]]))
            errs.append(np.max(np.abs(got_knot[k][:, j] - ref.knot(k)[:, j]) / around))
    return max(errs)


class _Ref:
    """One joint of a scipy piecewise polynomial, and the knot values it must meet."""

    def __init__(self, pp, knots):
        self.pp, self.knots = pp, knots

    def __call__(self, t, k):
        return self.pp(t, k)

    def knot(self, k):
        return self.knots[k]


@settings(max_examples=150, deadline=None, derandomize=True, database=None)
@given(waypoint_sets())
def test_cubic_is_scipys_clamped_cubic_spline(data):
    """Cubic(times, w, qd_start, qd_end) is scipy.interpolate.CubicSpline(times, w, bc_type=((1, qd_start),
    (1, qd_end))), in q, q̇ and q̈. Both solve the same tridiagonal system, by different code: with gaps
    1e6 apart, measured agreement 1.5e-10 of each segment's own scale (3000 random draws); tolerance 1e-8.
    At the knots q equals the waypoints and q̇, q̈ scipy's (the end velocities, the given ones)."""
    from scipy.interpolate import CubicSpline

    times, w, (v0, v1), _, u = data
    tr = Cubic(times, w, qd_start=v0, qd_end=v1)
    ref = CubicSpline(times, w, bc_type=((1, v0), (1, v1)))
    knot_qd = ref(times, 1)
    knot_qd[[0, -1]] = v0, v1
    refs = [_Ref(lambda t, k, j=j: ref(t, k)[..., j], [w, knot_qd, ref(times, 2)]) for j in range(w.shape[1])]
    assert _per_segment_error(tr, refs, times, u) < 1e-8


@settings(max_examples=150, deadline=None, derandomize=True, database=None)
@given(waypoint_sets())
def test_quintic_is_scipys_hermite_quintic(data):
    """Quintic(times, w, qd, qdd) is scipy.interpolate.BPoly.from_derivatives(times, [[q, q̇, q̈] at each
    knot]) (Bernstein form, independent code), with given rates and with the default rule's, in q, q̇, q̈;
    at the knots it meets q, q̇, q̈ exactly as given. Measured: 4e-13 of each segment's scale over 3000 random
    draws, 3.4e-10 in the worst of 3000 hypothesis draws (gaps 1e6 apart); tolerance 1e-8."""
    from scipy.interpolate import BPoly

    times, w, _, (qd, qdd), u = data
    for tr in (Quintic(times, w, qd=qd, qdd=qdd), Quintic(times, w)):
        knots = [w, tr.qd, tr.qdd]
        refs = [_Ref(BPoly.from_derivatives(times, np.stack([w[:, j], tr.qd[:, j], tr.qdd[:, j]], axis=-1)), knots)
                for j in range(w.shape[1])]
        assert _per_segment_error(tr, refs, times, u) < 1e-8
