"""Inverse kinematics never calls a reachable target unreachable (issue 19 item 5).

Reachable targets are fk(q) of q drawn inside the joint limits, so a solution exists by
construction; every solution returned is checked here by fk and against the limits. The
1,000-pose figures of the random arms are in benchmarks/ik.py.
"""

import math
import warnings

import numpy as np
import pytest

import zerog
from zerog import Arm, IKNotFoundError, Link, UnreachableError
from zerog.kinematics import _closed_form_structure

# fk entries of a solution must match the target's within this: the solver accepts |e| < 1e-12
# (m and rad); entries of a pose of a ~1 m arm then differ by no more than ~1e-12.
FK_TOL = 1e-9


def random_ik_arm(rng: np.random.Generator, n: int) -> Arm:
    """The random revolute arm of benchmarks/ik.py: a ∈ U(0.05, 0.5) m, d ∈ U(−0.3, 0.3) m,
    α, θ offset ∈ U(−π, π), limits lo ∈ U(−π, −π/2), hi ∈ U(π/2, π)."""
    links = [
        Link(a=float(rng.uniform(0.05, 0.5)), d=float(rng.uniform(-0.3, 0.3)),
             alpha=float(rng.uniform(-math.pi, math.pi)), theta=float(rng.uniform(-math.pi, math.pi)),
             limits=(float(rng.uniform(-math.pi, -math.pi / 2)), float(rng.uniform(math.pi / 2, math.pi))),
             mass=1.0)
        for _ in range(n)
    ]
    return Arm(links, name=f"random-{n}R")


def assert_solves(arm, sol, target):
    lim = arm.qlim
    assert np.all((sol.q >= lim[:, 0]) & (sol.q <= lim[:, 1]))
    assert np.max(np.abs(zerog.fk(arm, sol.q) - target)) < FK_TOL


def in_limit_q(arm, rng, size):
    lim = arm.qlim
    return rng.uniform(lim[:, 0], lim[:, 1], size=(size, arm.n))


def test_structure_is_read_from_the_table_not_the_name():
    """The UR5's joints 2-4 are parallel; the PUMA 560's wrist is spherical (in both conventions);
    the same D-H rows under another name, with other masses, a base and a tool, are recognised
    too; an arm with neither structure is not."""
    assert _closed_form_structure(zerog.ur5())[0] == "parallel"
    assert _closed_form_structure(zerog.puma560())[0] == "spherical"
    assert _closed_form_structure(zerog.puma560("modified"))[0] == "spherical"
    base = np.eye(4)
    base[:3, 3] = (0.2, -0.1, 0.5)
    tool = np.eye(4)
    tool[:3, 3] = (0.0, 0.0, 0.12)
    mine = Arm([Link(a=lk.a, alpha=lk.alpha, d=lk.d, mass=2.0, limits=lk.limits) for lk in zerog.ur5().links],
               name="my cobot", base=base, tool=tool)
    assert _closed_form_structure(mine)[0] == "parallel"
    assert _closed_form_structure(zerog.paper_arm()) is None
    assert _closed_form_structure(random_ik_arm(np.random.default_rng(1), 6)) is None


@pytest.mark.parametrize("name", ["ur5", "puma560", "puma560-mdh"])
def test_closed_form_refuses_none_of_1000_reachable_poses(name):
    arm = zerog.get_arm(name)
    rng = np.random.default_rng(19)
    target = zerog.fk(arm, in_limit_q(arm, rng, 1000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", zerog.SingularityWarning)
        sol = zerog.ik(arm, target)  # raises if any of the 1000 is refused
    assert sol.closed_form.all()
    assert_solves(arm, sol, target)


def test_closed_form_on_a_users_arm_with_base_and_tool():
    """A user's UR-type arm (its own name, a base offset and a tool) gets the closed form too."""
    base = np.eye(4)
    base[:3, 3] = (0.2, -0.1, 0.5)
    tool = np.eye(4)
    tool[:3, 3] = (0.0, 0.03, 0.12)
    arm = Arm([Link(a=lk.a, alpha=lk.alpha, d=lk.d, theta=0.3, mass=1.0, limits=lk.limits)
               for lk in zerog.ur5().links], name="my cobot", base=base, tool=tool)
    rng = np.random.default_rng(7)
    target = zerog.fk(arm, in_limit_q(arm, rng, 200))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", zerog.SingularityWarning)
        sol = zerog.ik(arm, target)
    assert sol.closed_form.all()
    assert_solves(arm, sol, target)


@pytest.mark.parametrize("name", ["ur5", "puma560"])
def test_closed_form_picks_the_branch_nearest_q0(name):
    """Started near the posture that made the target, the closed form returns that posture
    (of the up to 8 branches, the one closest to q0)."""
    arm = zerog.get_arm(name)
    rng = np.random.default_rng(3)
    q_true = in_limit_q(arm, rng, 300)
    lim = arm.qlim
    q_true = np.clip(q_true, lim[:, 0] + 0.05, lim[:, 1] - 0.05)
    q0 = q_true + rng.uniform(-0.02, 0.02, size=q_true.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", zerog.SingularityWarning)
        sol = zerog.ik(arm, zerog.fk(arm, q_true), q0)
    assert np.max(np.abs(sol.q - q_true)) < 1e-6


def test_random_6_and_7_joint_arms_found_and_never_called_unreachable():
    """100 random 6R and 100 random 7R arms, one reachable pose each: at most 1 not found,
    none called unreachable (the 1,000-pose figure: benchmarks/ik.py)."""
    rng = np.random.default_rng(2026)
    not_found = 0
    for n in (6, 7):
        for _ in range(100):
            arm = random_ik_arm(rng, n)
            target = zerog.fk(arm, in_limit_q(arm, rng, 1)[0])
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", zerog.SingularityWarning)
                    sol = zerog.ik(arm, target)
            except IKNotFoundError:
                not_found += 1
                continue
            assert_solves(arm, sol, target)
    assert not_found <= 1


def test_beyond_the_links_span_is_unreachable():
    """The tool of a revolute arm lies within Σ√(a² + d²) of frame 1's origin circle (every link
    moves the next origin by its a ⊥ d offset); a target 10 m out is beyond any random arm here
    (Σ ≤ 7·√(0.5² + 0.3²) = 4.1 m)."""
    rng = np.random.default_rng(5)
    arm = random_ik_arm(rng, 7)
    T = np.eye(4)
    T[:3, 3] = (10.0, 0.0, 0.0)
    with pytest.raises(UnreachableError, match="beyond the .* m that the links can span") as info:
        zerog.ik(arm, T)
    assert info.value.distance > 10.0 - 7 * math.hypot(0.5, 0.3)
    with pytest.raises(UnreachableError):
        zerog.ik(arm, T[:3, 3])  # position only


def test_ur5_wrist_point_too_close_to_the_base_axis_is_unreachable():
    """Joints 2-4 of the UR5 turn about z1 ⊥ z0, and the wrist point o5 sits d2 + d3 + d4 =
    d4 = 0.10915 m along z1 from joint 1's axis whatever the angles (the vendor's D-H). A target
    that puts o5 0.05 m from that axis (tool pointing down, o5 = p + d6·ẑ) has no solution,
    although it is well within the arm's span: the closed form proves it."""
    arm = zerog.ur5()
    T = np.diag([1.0, -1.0, -1.0, 1.0])  # tool z pointing down
    T[:3, 3] = (0.05, 0.0, 0.3 - 0.0823)
    with pytest.raises(UnreachableError, match="no branch of the arm's closed-form solution") as info:
        zerog.ik(arm, T)
    assert info.value.distance > 0.0


def test_puma_target_outside_narrow_limits_is_unreachable_not_missed():
    """A PUMA 560 whose joints may move only ±0.2 rad about zero; a pose made at joint values
    far outside (θ1 = 2 rad) has all its 8 branches outside those limits: unreachable, proven.
    θ1 must turn the wrist centre's (x, y) direction to within ±asin(d3 / r) of its own, r the
    centre's distance from z0 (shoulder left or right): θ1 = 2 or about 2 + π − 2·asin(d3/r),
    neither within ±0.2 rad."""
    puma = zerog.puma560()
    narrow = Arm([Link(**{**lk.__dict__, "limits": (-0.2, 0.2)}) for lk in puma.links], name="narrow")
    T = zerog.fk(puma, [2.0, 0.1, -0.1, 0.1, 0.5, 0.1])
    with pytest.raises(UnreachableError, match="closed-form"):
        zerog.ik(narrow, T, restarts=2)


@pytest.mark.parametrize("name, q", [
    ("ur5", [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),            # stretched out, θ5 = 0: wrist and elbow singular
    ("ur5", [0.3, -1.0, 1.2, 0.4, 0.0, 0.7]),           # sin θ5 = 0: θ6 left free
    ("ur5", [0.3, -1.0, 0.0, 0.4, 1.0, 0.7]),           # elbow straight
    ("puma560", [0.0, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0]),  # the toolbox's qr: arm up, wrist singular
    ("puma560", [0.3, 0.5, -0.5, 0.4, 0.0, 0.7]),       # θ5 = 0: θ4 left free
])
def test_closed_form_at_singular_postures(name, q):
    """Targets at singular postures, where some angle is not determined, are still solved."""
    arm = zerog.get_arm(name)
    target = zerog.fk(arm, np.array(q))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", zerog.SingularityWarning)
        sol = zerog.ik(arm, target)
    assert_solves(arm, sol, target)
