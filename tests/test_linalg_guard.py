"""Issue #21 item 10: a torque of 1e300 N·m or a singular regressor anywhere in the identification and fitting gives
a zerog error that names the data and what they must be, never numpy's LinAlgError (zerog.linalg)."""

import numpy as np
import pytest
import scipy.linalg

import zerog
from zerog.errors import IdentificationError, ZerogError
from zerog.groundtest import consistency, excitation, prediction, rigmodel
from zerog.groundtest.identification import RigDesign, identify, regressor
from zerog.linalg import guarded, solving
from zerog.rig import BalanceBeam, Rig, Suspension

G = 9.81


@pytest.fixture(scope="module")
def motion():
    """The paper arm on a two-suspension rig, a smooth 4 s motion and the torques of the design (no noise)."""
    arm = zerog.paper_arm()
    sus = [Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + 0.3, 2.0, unloading_error=-0.01),
                      hook_mass=0.3) for k in (1, 2)]
    design = RigDesign.from_rig(arm, Rig(tuple(sus), ideal=True), G)
    t = np.linspace(0.0, 4.0, 400)
    q = np.column_stack([0.3 * np.sin(t), 0.3 + 0.2 * np.sin(1.3 * t), -1.0 + 0.2 * np.cos(0.7 * t)])
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    Y, keys, tau_arm = regressor(arm, design, q, qd, qdd)  # τ = τ_arm + Y·θ (identify's model), θ the design's
    prior = design.theta(arm)
    return arm, design, q, qd, qdd, tau_arm + Y @ np.array([prior[k] for k in keys])


@pytest.mark.parametrize("bad", [1e300, np.inf, np.nan])
def test_an_absurd_torque_is_named(motion, bad):
    """τ[50, joint 2] = 1e300 made the normal equations inf: "Eigenvalues did not converge" (LinAlgError)."""
    arm, design, q, qd, qdd, tau = motion
    tau = tau.copy()
    tau[50, 1] = bad
    with pytest.raises(IdentificationError, match=r"tau at sample 50 \(from 0\), joint 2 is (1e\+300|inf|nan) N·m"):
        identify(arm, design, q, qd, qdd, tau)


def test_an_absurd_acceleration_is_named(motion):
    arm, design, q, qd, qdd, tau = motion
    qdd = qdd.copy()
    qdd[7, 2] = -1e300
    with pytest.raises(IdentificationError, match=r"q̈ at sample 7 \(from 0\), joint 3 is -1e\+300 rad/s²"):
        identify(arm, design, q, qd, qdd, tau)


def test_the_clean_motion_still_identifies(motion):
    """The same data without the bad sample, with 0.02 N·m of torque noise (seeded): identified, and the
    designed δ = −0.01 (the torques are the design's own) inside each suspension's 95 % interval."""
    arm, design, q, qd, qdd, tau = motion
    tau = tau + np.random.default_rng(5).normal(0.0, 0.02, tau.shape)
    idf = identify(arm, design, q, qd, qdd, tau)
    ests = [s["unloading_error"] for s in idf.suspensions(arm)]
    assert any(e["identified"] for e in ests)
    for e in ests:
        if e["identified"]:
            lo, hi = e["ci95"]
            assert lo <= -0.01 <= hi, e


def test_solving_turns_linear_algebra_failures_into_the_given_error():
    """A singular solve (numpy) and a NaN into SciPy's QR (check_finite): the zerog error, naming what failed; the
    original kept as the cause for --debug. Any other ValueError passes unchanged."""
    with pytest.raises(IdentificationError, match=r"the test fit: the linear algebra on the data failed "
                                                  r"\(LinAlgError: Singular matrix\)") as e:
        with solving("the test fit"):
            np.linalg.solve(np.ones((2, 2)), np.ones(2))
    assert isinstance(e.value.__cause__, np.linalg.LinAlgError)
    with pytest.raises(ZerogError, match=r"infs or NaNs"):
        with solving("a QR"):
            scipy.linalg.qr(np.array([[1.0, np.nan], [0.0, 1.0]]))

    @guarded("f")
    def f(x):
        raise ValueError(x)

    with pytest.raises(ValueError, match="^other$") as e:
        f("other")
    assert not isinstance(e.value, ZerogError)


def test_every_user_facing_fit_is_guarded():
    """The entry points a user (or zerog analyse / excite) calls into the fitting all run inside the guard."""
    for fn in (identify, rigmodel.refine, consistency.physical_fit, prediction.analyse, excitation.design_excitation):
        assert getattr(fn, "__wrapped__", None) is not None, fn.__qualname__
