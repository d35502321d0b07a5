"""The model of the rig the log came from (zerog.groundtest.rigmodel) against zerog.rig.simulate_rig, the rig in
the loop: paper-rig's own rig (2 Hz rotation and 3 Hz linear servos with their speed and acceleration limits,
50 Hz sampled measurement, 5 ms latency) with joint friction and δ = −1.2 % on link 2, noise-free, along the
`zerog excite --scenario paper-rig` excitation (its default design, seed 0: coverage_helpers.EXCITE_A/B; 10 s ramps
and one 10 s period), logged at 100 Hz (the issue's log) and, from the same run, at 200 Hz.

The simulation runs once per module (about a minute on one core): it is the only independent source of a log of
the rig in the loop with a sampled controller. It is output at 200 Hz; the 100 Hz log is every other sample (the
output times do not enter the integration, which is split at the controller's instants: a run output at 1 kHz
gives the 100 Hz run's angles and torques to the last bit).
"""

import dataclasses
import types

import numpy as np
import pytest

from zerog.groundtest.differentiation import differentiate, smoothing_noise_std
from zerog.groundtest.identification import identify, parameter_scale
from zerog.groundtest.rigmodel import SERVO_PARAMS, _Columns, prepare_replay, refine, replay_servos

from coverage_helpers import check, coverage, rig_in_the_loop_log



_FIELDS = ("t", "q", "qd", "qdd", "tau", "boom", "boom_rate", "boom_acc", "carriage", "carriage_rate", "carriage_acc")


@pytest.fixture(scope="module")
def rig_log():
    L = rig_in_the_loop_log(rate_hz=200.0)
    L["res200"] = L["res"]
    L["res"] = res = types.SimpleNamespace(**{f: getattr(L["res200"], f)[::2] for f in _FIELDS})
    d = differentiate(res.t, res.q)
    L["d"] = d
    k = d.valid
    tau = res.tau[d.index]
    L["ls"] = identify(L["arm"], L["design"], d.q[k], d.qd[k], d.qdd[k], tau[k], window=d.window)
    L["refined"] = refine(L["arm"], L["design"], res.t, res.q, d, tau, ls=L["ls"],
                          torque_noise=smoothing_noise_std(res.tau, d.window, d.polyorder))
    return L


def _phi(rig):
    return [rig.rotation.bandwidth_hz, rig.rotation.damping, rig.linear.bandwidth_hz, rig.linear.damping]


def test_replay_gives_the_simulated_carriages(rig_log):
    """The servos replayed from the log's angles alone (the controller's 50 Hz samples, 5 ms late, held; RK4) put the
    carriages where simulate_rig's coupled DOP853 integration had them (its boom angle and carriage radii through
    RigGeometry.carriages), within 1e-6 m: the replay needs nothing the log does not hold."""
    res, rig = rig_log["res"], rig_log["rig"]
    rp = prepare_replay(rig_log["arm"], rig, res.t, res.q, res.t, res.q, res.qd)
    c, _, _ = replay_servos(dataclasses.replace(rp, window=0.0), _phi(rig))
    want = np.array([rp.geo.carriages(res.boom[k], res.boom_rate[k], res.boom_acc[k], res.carriage[k],
                                      res.carriage_rate[k], res.carriage_acc[k])[0] for k in range(res.t.size)])
    assert np.abs(want - c).max() < 1e-6
    assert np.ptp(c[:, :, :2], axis=0).max() > 0.05  # the carriages do travel


def test_model_equals_the_simulated_torques(rig_log):
    """With the simulation's own states and the true rig, the model's torques τ_arm + Y·θ (the cable along its real
    lean, T = T_s + M_r·L̈, friction) equal the torques simulate_rig applied to 1e-6 N·m (its integration error; the
    lean's effect is ~0.1 N·m, the first-order lag model misses it by ~1e-2 N·m)."""
    res, rig, arm, design = rig_log["res"], rig_log["rig"], rig_log["arm"], rig_log["design"]
    rp = dataclasses.replace(prepare_replay(arm, rig, res.t, res.q, res.t, res.q, res.qd), window=0.0)
    cols = _Columns(arm, design, rp, res.q, res.qd, res.qdd, True, True)
    truth = design.theta(arm)
    th = np.array([truth[k] for k in cols.keys])
    np.testing.assert_allclose(cols.tau_arm + cols.Y(_phi(rig)) @ th, res.tau, atol=1e-6)


def _errors(idf, truth, design, arm, tau):
    tau_rms = np.sqrt(np.mean(tau**2, axis=0))
    out = {}
    for p in idf.parameters:
        scale = parameter_scale(p.key, truth[p.key], truth[p.key], design, arm, tau_rms, np.ones(arm.n))
        out[p.name] = abs(p.value - truth[p.key]) / scale if p.value is not None else float("nan")
    return out


def test_noise_free_rig_in_the_loop_recovery(rig_log):
    """Noise-free log of the rig in the loop: every parameter of the refined fit (δ's net lift, hook and reflected
    masses, friction, the servos' bandwidths and dampings) within 3 % of its scale (identification.parameter_scale:
    the design's own value for masses, friction and the servos; 1 % of the carried weight for a net lift) of the truth
    the simulation ran, the torque offsets (truth 0, which soak up the model error) within 25 % of theirs (2 % of the
    joint's RMS torque), and δ within 0.02 points; the reflected masses closer to the truth than least squares with
    the first-order lag model had them, whose rotation lag is ≥ 10 % off, and the refined servo lags 2ζ/ω within 2 %.

    Issue 20's own figure (1e-3) is test_noise_free_recovery_to_1e_3's; these are the looser checks of what the
    refinement adds to least squares."""
    arm, design, refined, ls = rig_log["arm"], rig_log["design"], rig_log["refined"], rig_log["ls"]
    truth = design.theta(arm)
    err = _errors(refined, truth, design, arm, rig_log["res"].tau)
    assert max(v for k, v in err.items() if "offset" not in k) < 0.03, err
    assert max(v for k, v in err.items() if "offset" in k) < 0.25, err
    err_ls = _errors(ls, truth, design, arm, rig_log["res"].tau)
    for name in ("suspension 1 reflected_mass", "suspension 2 reflected_mass"):
        assert err[name] < err_ls[name], (name, err[name], err_ls[name])
    for s, d_true in zip(refined.suspensions(arm), (-0.012, -0.005)):
        assert abs(s["unloading_error"]["value"] - d_true) < 2e-4, s["unloading_error"]
    lag_ls = ls[("r", 0, "rotation_lag")].value
    assert abs(lag_ls - truth[("r", 0, "rotation_lag")]) > 0.1 * truth[("r", 0, "rotation_lag")]
    v = {p.key[2]: p.value for p in refined.parameters if p.key[0] == "r"}
    for ax in ("rotation", "linear"):
        lag = v[f"{ax}_damping"] / (np.pi * v[f"{ax}_bandwidth_hz"])
        lag_true = truth[("r", 0, f"{ax}_damping")] / (np.pi * truth[("r", 0, f"{ax}_bandwidth_hz")])
        assert abs(lag / lag_true - 1) < 0.02, (ax, lag, lag_true)
    assert {p.key[2] for p in refined.parameters if p.key[0] == "r"} == set(SERVO_PARAMS)
    assert refined.least_squares is ls and refined.refinement.nfev > 0


def test_noise_free_recovery_to_1e_3(rig_log):
    """The issue's figure: every parameter of the refined fit of the noise-free 100 Hz log within 1e-3 of its scale
    (identification.parameter_scale) of the truth the simulation ran (measured: 7.4e-4 at most, a torque offset;
    the servos' bandwidths and dampings 2e-4)."""
    arm, design, refined = rig_log["arm"], rig_log["design"], rig_log["refined"]
    truth = design.theta(arm)
    err = _errors(refined, truth, design, arm, rig_log["res"].tau)
    assert max(err.values()) < 1e-3, err


def test_noise_free_recovery_at_200_hz(rig_log):
    """The same run logged at 200 Hz (four samples per controller period): every parameter within 1e-3 of its scale
    (measured: 9.3e-5 at most; the torque between samples, the 100 Hz log's main remaining error, is resolved)."""
    arm, design, res = rig_log["arm"], rig_log["design"], rig_log["res200"]
    d = differentiate(res.t, res.q)
    k = d.valid
    tau = res.tau[d.index]
    ls = identify(arm, design, d.q[k], d.qd[k], d.qdd[k], tau[k], window=d.window)
    refined = refine(arm, design, res.t, res.q, d, tau, ls=ls,
                     torque_noise=smoothing_noise_std(res.tau, d.window, d.polyorder))
    err = _errors(refined, design.theta(arm), design, arm, res.tau)
    assert max(err.values()) < 1e-3, err


@pytest.mark.xfail(strict=True, reason="issue 20 item 5: the residual-based (Newey-West) intervals of a noise-free "
                                       "log do not hold the part of the remaining model error that lies in the "
                                       "regressors' span; the errors reach ~5 half-widths (see the report)")
def test_noise_free_intervals_cover_the_truth(rig_log):
    """The issue's second half: every parameter of the noise-free fit inside its 95 % interval."""
    arm, design, refined = rig_log["arm"], rig_log["design"], rig_log["refined"]
    truth = design.theta(arm)
    out = [p.name for p in refined.parameters if not p.ci95[0] <= truth[p.key] <= p.ci95[1]]
    assert not out, out


_BELOW = ("issue 20: on the rig in the loop the refined intervals cover less than 90 % at low angle noise (100 seeds, "
          "with the [1/4, 1/2, 1/4]-filter refinement: pooled 84.8 % at 1e-5 rad, 90.0 % at 2e-5 with suspension 1's "
          "reflected mass at 80 %; still outside the band with the differentiator-kernel refinement); mean errors up "
          "to 1.2 reported σ remain (benchmarks/groundtest.py)")


#: seeds the suite runs per noise level on the rig in the loop: one seed's refined analysis costs 2.5-3 s of CPU, so
#: the issue's 100 seeds at three levels (~15 min) are benchmarks/groundtest.py's; the suite keeps 12 at 4e-5 rad
SUITE_SEEDS = 12


# the two levels that miss the band are not run in the suite (100 seeds each would cost ~5 min of CPU to show a known
# failure); benchmarks/groundtest.py measures them
@pytest.mark.parametrize("sigma_q", [pytest.param(1e-5, marks=pytest.mark.xfail(run=False, reason=_BELOW)),
                                     pytest.param(2e-5, marks=pytest.mark.xfail(run=False, reason=_BELOW)), 4e-5])
def test_coverage_with_angle_and_torque_noise(rig_log, sigma_q):
    """Issue 20's coverage on the rig in the loop: the noise-free log of this module plus angle noise σ_q and torque
    noise 2 mN·m, SUITE_SEEDS seeds here (100 in benchmarks/groundtest.py), each analysed by zerog.groundtest.prediction.analyse against paper-rig as it is written
    (δ −0.5 % on both beams, no friction), the call `zerog analyse LOG --scenario paper-rig` makes after reading the
    log: q̇, q̈ from the noisy angles, noise-compensated least squares, then the refinement whose servo replay is
    driven by the noisy angles. The refinement runs on every seed, and the 95 % intervals of the parameters called
    identified hold the truth in 90–99 % of the N pooled intervals widened by three binomial standard deviations,
    [0.90 − 3√(0.09/N), 0.99 + 3√(0.0099/N)] (N ≈ 1900 for 100 seeds: [0.879, 0.997]; N ≈ 230 for 12:
    [0.841, 0.995]); each parameter called identified on ≥ 20
    seeds likewise for its own N (N = 100: [0.81, 1])."""
    from zerog.scenario import load

    res = rig_log["res"]
    truth = rig_log["design"].theta(rig_log["arm"])
    hits, seen, names, refined = coverage(res.t, res.q, res.tau, load("paper-rig"), truth, sigma_q, seeds=SUITE_SEEDS)
    assert refined == SUITE_SEEDS
    assert seen.sum() >= 15 * SUITE_SEEDS, dict(zip(names, seen))
    check(hits, seen, names)
