"""Ground tests with known truth: logs made by zerog.rig.simulate_rig (an ideal rig: carriages above the points,
vertical cables) with known unloading errors, hook and reflected masses, joint friction, sensor offsets, torque
noise and sampling; the identification must find them within its intervals, its 95 % intervals must hold the
truth in 90-99 % of 100 noise seeds, and the orbit torques predicted from the ground log must equal the
simulated orbit torques within their band.

The simulation runs once per session (about 10-20 s); the noise is added afterwards.
"""

import dataclasses

import numpy as np
import pytest

import zerog
from zerog.kinematics import jacobian
from zerog.rig import BalanceBeam, Rig, Suspension, simulate_rig
from zerog.groundtest.differentiation import differentiate
from zerog.groundtest.excitation import FourierTrajectory
from zerog.groundtest.identification import RigDesign, identify, regressor

G = 9.81
RATE = 200.0
FRICTION = [(0.8, 0.5), (0.6, 0.4), (0.3, 0.2)]  # (viscous N·m·s/rad, Coulomb N·m) per joint
OFFSET = np.array([0.1, -0.05, 0.02])  # torque-sensor offsets, N·m
TRUE = {1: (-0.02, 0.3, 2.5), 2: (0.01, 0.2, 1.5)}  # link (0-based): (δ, hook kg, reflected kg)
NOISE = 0.02  # N·m, torque measurement noise std


@pytest.fixture(scope="module")
def truth():
    """One coupled arm + rig run; the design stated to the analysis is the truth (the rig as built)."""
    base = zerog.paper_arm()
    arm = zerog.Arm([dataclasses.replace(lk, viscous=b, coulomb=c) for lk, (b, c) in zip(base.links, FRICTION)],
                    name=base.name)
    sus = [Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + h, Mr, unloading_error=d), hook_mass=h)
           for k, (d, h, Mr) in TRUE.items()]
    rig = Rig(tuple(sus), ideal=True)
    traj = FourierTrajectory(np.radians([0.0, 60.0, -90.0]), [[0.5, 0.1], [0.6, -0.15], [-0.7, 0.2]],
                             [[0.1, 0.1], [-0.2, 0.1], [0.2, -0.1]], f0=0.2)
    t = np.arange(0.0, 5.0, 1.0 / RATE)
    res = simulate_rig(arm, rig, traj, t, g=G, rtol=1e-9, atol=1e-10)
    design = RigDesign.from_rig(arm, rig, G)
    d = differentiate(res.t, res.q)
    keep = d.valid
    i = d.index[keep]
    model = regressor(arm, design, d.q[keep], d.qd[keep], d.qdd[keep])
    values = design.theta(arm)
    for j, o in enumerate(OFFSET):
        values[("j", j, "offset")] = float(o)
    return dict(arm=arm, rig=rig, res=res, design=design, d=d, i=i, keep=keep, model=model, values=values)


def test_design_matches_the_rig(truth):
    """δ by hand: T_s/((m + hook)·g) − 1 with T_s = (1 + δ)(m + hook)·g from BalanceBeam.matching."""
    design = truth["design"]
    np.testing.assert_allclose(design.delta, [-0.02, 0.01], atol=1e-12)
    np.testing.assert_allclose(design.hook_mass, [0.3, 0.2])
    np.testing.assert_allclose(design.reflected_mass, [2.5, 1.5], rtol=1e-12)


def test_regressor_reproduces_the_simulated_torques(truth):
    """With the exact states of the simulation, τ_arm + Y·θ_true equals the torques simulate_rig applied
    (a separate code path: the rig's coupled equations with cable tensions) to 1e-8 N·m."""
    res, arm, design = truth["res"], truth["arm"], truth["design"]
    Y, keys, tau_arm = regressor(arm, design, res.q, res.qd, res.qdd)
    theta = np.array([truth["values"][k] if k[2] != "offset" else 0.0 for k in keys])
    np.testing.assert_allclose(tau_arm + Y @ theta, res.tau, atol=1e-8)


def test_net_lift_column_is_minus_the_vertical_jacobian(truth):
    """The unit-lift column is −J_zᵀ of the suspension point (zerog.kinematics.jacobian)."""
    arm, design, res = truth["arm"], truth["design"], truth["res"]
    Y, keys, _ = regressor(arm, design, res.q[::97], res.qd[::97], res.qdd[::97])
    for k, (link, p) in enumerate(zip(design.links, design.points)):
        col = Y[..., keys.index(("s", k, "net_lift"))]
        Jz = np.array([jacobian(arm, q, link=link, point=p)[2] for q in res.q[::97]])
        np.testing.assert_allclose(col, -Jz, atol=1e-12)


def measured(truth, seed, noise=NOISE):
    rng = np.random.default_rng(seed)
    tau = truth["res"].tau + OFFSET + rng.normal(0.0, noise, truth["res"].tau.shape)
    return tau[truth["i"]]


def test_identified_values_equal_the_truth(truth):
    """One noise seed. The plain fit (no gate, no bounds, iid covariance): every parameter within t·3.3 σ (99.9 %) of
    the truth. The default fit: every parameter it calls identified within t·3.3 σ of the truth, and each δ it
    gives within its interval widened by half its width."""
    idf = identify(truth["arm"], truth["design"], None, None, None, measured(truth, 1), model=truth["model"],
                   gate=False, bounded=False, hac=False)
    assert all(p.identified for p in idf.parameters)
    for p in idf.parameters:
        z = (p.value - truth["values"][p.key]) / p.std
        assert abs(z) < 3.3, (p.name, p.value, truth["values"][p.key], p.std)
    np.testing.assert_allclose(idf.sigma_tau, NOISE, rtol=0.15)
    assert idf.condition < 1e3
    idf = identify(truth["arm"], truth["design"], None, None, None, measured(truth, 1), model=truth["model"])
    ok = [p for p in idf.parameters if p.identified]
    assert len(ok) >= 12
    for p in ok:
        assert p.ci95[0] - 2 * p.std <= truth["values"][p.key] <= p.ci95[1] + 2 * p.std, (p.name, p.value, p.ci95)
    for s, (d, _, _) in zip(idf.suspensions(truth["arm"]), TRUE.values()):
        assert s["unloading_error_design"] == pytest.approx(d)
        if s["unloading_error"]["identified"]:
            lo, hi = s["unloading_error"]["ci95"]
            assert lo - 0.5 * (hi - lo) <= d <= hi + 0.5 * (hi - lo)
        else:
            assert "half-width" in s["unloading_error"]["reason"]


def test_coverage_over_100_noise_seeds(truth):
    """The 95 % intervals of the parameters the fit calls identified hold the truth in 90-99 % of 100 seeds (pooled),
    each parameter identified in at least 20 seeds ≥ 85 %.

    (The ideal rig has no servo lag: the two lag times' truth is 0, on their physical bound; a bound that is active
    gives the interval clipped to it.)"""
    hits, seen = np.zeros(17), np.zeros(17)
    for seed in range(100):
        idf = identify(truth["arm"], truth["design"], None, None, None, measured(truth, 1000 + seed),
                       model=truth["model"])
        for a, p in enumerate(idf.parameters):
            if p.identified:
                seen[a] += 1
                hits[a] += p.ci95[0] <= truth["values"][p.key] <= p.ci95[1]
    rate = hits.sum() / seen.sum()
    assert 0.90 <= rate <= 0.99, rate
    often = seen >= 20
    assert often.sum() >= 12
    assert (hits[often] / seen[often]).min() >= 0.85, dict(zip([p.name for p in idf.parameters], hits / seen))


def test_unidentifiable_parameters_are_named(truth):
    """Joint 3 held still: its viscous and Coulomb columns are zero; with joints 1-2 at constant speed sign,
    Coulomb equals a constant, the same column as the offset: each is named, none returned as a value."""
    arm, design = truth["arm"], truth["design"]
    t = np.linspace(0, 4, 400)
    q = np.column_stack([0.2 * t + 0.05 * t**2, 0.3 + 0.1 * t, np.full_like(t, -1.0)])
    qd = np.column_stack([0.2 + 0.1 * t, np.full_like(t, 0.1), np.zeros_like(t)])
    qdd = np.column_stack([np.full_like(t, 0.1), np.zeros_like(t), np.zeros_like(t)])
    tau = regressor(arm, design, q, qd, qdd)[2] + np.random.default_rng(0).normal(0, NOISE, q.shape)
    idf = identify(arm, design, q, qd, qdd, tau)
    bad = {p.name: p for p in idf.parameters if not p.identified}
    assert "joint 3 viscous" in bad and "joint 3 coulomb" in bad
    assert "column is zero" in bad["joint 3 viscous"].reason
    rank_bad = {k for k, p in bad.items() if "QR rank test" in p.reason or "column is zero" in p.reason}
    assert ("joint 1 coulomb" in rank_bad) != ("joint 1 offset" in rank_bad)  # one of the pair by the rank test
    assert all(p.value is None and p.std is None for p in bad.values())
    assert idf.rank == len(idf.parameters) - len(rank_bad)


def test_orbit_prediction_equals_the_simulated_orbit_torques(truth):
    """τ_orbit from the noisy ground log against the orbit torques of the motion the simulation ran (its reference
    motion's orbit torque plus the tracking remainder of its own budget): inside the 95 % band on ≥ 93 % of the
    valid samples of every joint, and not a vacuous band (mean half-width under 4 σ of the noise)."""
    from zerog.groundtest.prediction import predict_orbit

    res, d = truth["res"], truth["d"]
    rng = np.random.default_rng(5)
    tau_all = res.tau + OFFSET + rng.normal(0.0, NOISE, res.tau.shape)
    keep = truth["keep"]
    idf = identify(truth["arm"], truth["design"], None, None, None, tau_all[truth["i"]], model=truth["model"])
    o = predict_orbit(truth["arm"], idf, d, tau_all[d.index])
    ref = (res.tau_orbit + res.budget.parts["remainder"])[d.index]
    inside = (np.abs(o.tau_orbit - ref) <= o.band)[keep].mean(axis=0)
    assert np.all(inside >= 0.93), inside
    assert np.all(o.band[keep].mean(axis=0) < 4 * NOISE)
    # the ground log carries gravity, the rig and friction, ten bands and more away: the prediction removed them
    assert np.all(np.abs(res.tau[d.index] - ref).max(axis=0) > 10 * o.band.mean(axis=0))
    assert np.all(o.inside() >= 0.93)  # zerog's model of the same motion agrees (the arm is as designed)


RIG_TOML = """
name = "analyse-test"
description = "paper arm on an ideal rig, as designed: delta -0.5 %, hooks 0.1 kg"
[arm]
catalogue = "paper"
[field]
type = "offload"
unloading_error = -0.005
suspended_links = [2, 3]
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 20.0
samples = 201
[run]
crosscheck = false
[rig]
ideal = true
[[rig.suspension]]
link = 2
unloader = "balance-beam"
hook_mass = 0.1
reflected_mass = 3.0
unloading_error = -0.005
[[rig.suspension]]
link = 3
unloader = "balance-beam"
hook_mass = 0.1
reflected_mass = 2.0
unloading_error = -0.005
"""


def test_analyse_command_writes_the_report(truth, tmp_path):
    """zerog analyse on a CSV of the synthetic log against a scenario whose rig is the design (δ = −0.5 %):
    summary.json holds the actual δ of each suspension (the simulated −2 % and +1 %) within its interval, beside
    the designed −0.5 %, every parameter with std and interval, and the ground and orbit comparisons."""
    import json

    from typer.testing import CliRunner

    from zerog.cli import app
    from zerog.groundtest import write_csv

    res = truth["res"]
    rng = np.random.default_rng(11)
    noise = 0.1 * NOISE  # a 5 s log at 0.02 N·m does not give δ to ±0.5 points (see the next test)
    tau = res.tau + OFFSET + rng.normal(0.0, noise, res.tau.shape)
    log = tmp_path / "ground.csv"
    write_csv(log, res.t, res.q, tau, header_note="synthetic ground test (zerog.rig.simulate_rig, ideal rig)")
    sc = tmp_path / "rig.toml"
    sc.write_text(RIG_TOML)
    out = tmp_path / "report"
    r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", str(sc), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "δ identified" in r.output
    s = json.loads((out / "summary.json").read_text())
    for name in ("parameters.csv", "ground_torques.csv", "orbit_torques.csv", "ground_torques.png", "orbit_torques.png"):
        assert (out / name).stat().st_size > 0 and name in s["files"]
    sus = s["identification"]["suspensions"]
    for entry, (d, h, Mr), Mr_design in zip(sus, TRUE.values(), (3.0, 2.0)):
        assert entry["unloading_error_design"] == pytest.approx(-0.005)
        lo, hi = entry["unloading_error"]["ci95"]
        w = hi - lo
        assert lo - w <= d <= hi + w, (entry["unloading_error"], d)
        assert entry["reflected_mass_design_kg"] == pytest.approx(Mr_design)
        assert entry["reflected_mass_kg"]["std"] > 0
    joints = s["identification"]["joints"]
    for j, (b, c) in enumerate(FRICTION):
        v = joints[j]["viscous"]
        assert abs(v["value"] - b) < 4 * v["std"] + 1e-9 and v["design"] == 0.0
    assert s["differentiator"]["cutoff_hz"] > 0 and s["differentiator"]["window_samples"] > 5
    g = s["ground_torques"]["joints"]
    assert all(x["rms_identified_Nm"] < 2 * noise < x["rms_designed_Nm"] for x in g[1:])  # the design was wrong
    assert s["orbit"]["model_agrees"] is True
    header = (out / "orbit_torques.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,tau1_orbit_Nm") and header.endswith("valid")


def test_analyse_exits_4_when_delta_is_not_identifiable(truth, tmp_path):
    """The same 5 s log at 0.02 N·m of torque noise: the plain fit's 95 % half-width of δ is above 0.5 points for
    both suspensions (checked here from the ungated fit), so zerog analyse must not call δ identified: it writes the
    files, names why, points to `zerog excite`, and exits 4."""
    import json

    from typer.testing import CliRunner

    from zerog.cli import app
    from zerog.groundtest import write_csv

    res = truth["res"]
    tau = res.tau + OFFSET + np.random.default_rng(11).normal(0.0, NOISE, res.tau.shape)
    plain = identify(truth["arm"], truth["design"], None, None, None, tau[truth["i"]], model=truth["model"],
                     gate=False, bounded=False)
    for s in plain.suspensions(truth["arm"]):
        lo, hi = s["unloading_error"]["ci95"]
        assert (hi - lo) / 2 > 0.005
    log = tmp_path / "ground.csv"
    write_csv(log, res.t, res.q, tau)
    sc = tmp_path / "rig.toml"
    sc.write_text(RIG_TOML)
    out = tmp_path / "report"
    r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", str(sc), "--out", str(out)])
    assert r.exit_code == 4, r.output
    assert "zerog excite" in r.output and "unloading error δ cannot be given" in r.output
    s = json.loads((out / "summary.json").read_text())
    for entry in s["identification"]["suspensions"]:
        assert entry["unloading_error"]["identified"] is False
        assert "half-width" in entry["unloading_error"]["reason"]


def test_analyse_command_bad_log(tmp_path):
    from typer.testing import CliRunner

    from zerog.cli import app

    log = tmp_path / "bad.csv"
    log.write_text("t_s,q1_rad,q2_rad,tau1_Nm,tau2_Nm,tau3_Nm\n0,0,0,0,0,0\n")
    r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", "paper-rig", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "missing column(s) 'q3_rad' (joint 3's angle)" in r.output
    assert not (tmp_path / "o").exists()


def test_inertial_parameters_reduced_to_the_base_set(truth):
    """With the links' 30 standard parameters added, the QR rank test keeps a base set (rank < 47), names the rest,
    and each kept value estimates its stated combination (θ_i + Σ c·θ_j of the true values) within t·3.3 σ;
    the fit's residual std stays at the noise."""
    arm, design, d, keep = truth["arm"], truth["design"], truth["d"], truth["keep"]
    model = regressor(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], inertial=True)
    assert len(model[1]) == 47 and np.all(model[2] == 0.0)  # 6 suspension, 2 servo lags, 9 joint, 30 link parameters
    idf = identify(arm, design, None, None, None, measured(truth, 3), model=model)
    bad = [p for p in idf.parameters if not p.identified]
    rank_bad = [p for p in bad if "QR rank test" in p.reason or "column is zero" in p.reason]
    assert 0 < len(rank_bad) and idf.rank == 47 - len(rank_bad) and np.isfinite(idf.condition)
    assert any(p.name == "link 1 M" for p in bad)  # link 1 turns about the vertical through its frame: mass unseen
    truth_values = truth["values"]
    for p in idf.parameters:
        if not p.identified:
            continue
        beta = truth_values[p.key] + sum(c * truth_values[k] for k, c in p.combination)
        assert abs(p.value - beta) < 3.3 * idf.t95 / 1.96 * p.std + 1e-9 * max(1.0, abs(beta)), (p.combination_text(),
                                                                                               p.value, beta, p.std)
    np.testing.assert_allclose(idf.sigma_tau, NOISE, rtol=0.15)


@pytest.fixture(scope="module")
def mujoco_log():
    """The independent source: the same arm (viscous friction only: MuJoCo's damping) on a real rig with 50 Hz
    servos and drum balance beams, integrated by MuJoCo (zerog.crosscheck.mujoco_rig, none of zerog's rig dynamics);
    its cables lean by up to ~2 mrad from the servos' lag."""
    from zerog.crosscheck import mujoco_rig as zmr
    from zerog.rig import Servo

    base = zerog.paper_arm()
    arm = zerog.Arm([dataclasses.replace(lk, viscous=b) for lk, (b, _) in zip(base.links, FRICTION)], name=base.name)
    sus = tuple(Suspension(link=k, unloader=BalanceBeam.matching(arm.links[k].mass + h, Mr, unloading_error=d),
                           hook_mass=h) for k, (d, h, Mr) in TRUE.items())
    rig = Rig(sus, rotation=Servo(50.0, 0.7), linear=Servo(50.0, 0.7))
    traj = FourierTrajectory(np.radians([0.0, 60.0, -90.0]), [[0.5, 0.1], [0.6, -0.15], [-0.7, 0.2]],
                             [[0.1, 0.1], [-0.2, 0.1], [0.2, -0.1]], f0=0.2)
    o = zmr.run_rig(arm, rig, traj, np.arange(0.0, 5.0, 1.0 / RATE), g=G)
    return arm, rig, o


def test_identification_of_a_mujoco_log(mujoco_log):
    """Every parameter within t·3.3 σ of the truth (δ, hook and reflected masses of the beams as built, viscous
    friction, zero Coulomb and offset, the servos' lag 2ζ/ω), from MuJoCo's joint angles and torques plus noise."""
    arm, rig, o = mujoco_log
    assert 1e-4 < o["cable_angle"].max() < 5e-3  # a real, slightly lagging rig
    design = RigDesign.from_rig(arm, rig, G)
    np.testing.assert_allclose(design.boom[3], 2 * 0.7 / (2 * np.pi * 50.0))
    d = differentiate(o["t"], o["q"])
    keep = d.valid
    tau = o["tau"] + np.random.default_rng(2).normal(0.0, NOISE, o["tau"].shape)
    idf = identify(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], tau[d.index[keep]])
    values = design.theta(arm)
    ok = [p for p in idf.parameters if p.identified]
    assert len(ok) >= 10
    for p in ok:
        assert p.ci95[0] - 2 * p.std <= values[p.key] <= p.ci95[1] + 2 * p.std, (p.name, p.value, values[p.key], p.std)
    for s, (dl, _, _) in zip(idf.suspensions(arm), TRUE.values()):
        if s["unloading_error"]["identified"]:
            lo, hi = s["unloading_error"]["ci95"]
            assert lo <= dl <= hi


def test_band_variance_is_noise_plus_parameter_covariance(truth):
    """On a short (0.75 s), ill-conditioned piece of the log the orbit band's variance is, per sample and joint,
    σ_j² + (Y Σ_θ Yᵀ)_jj, summed here term by term in plain loops from the identification's σ and Σ, to 1e-9
    relative; both terms are large enough (each ≥ 1e-6 of the total on every sample, the parameters' term ≥ 10 % on
    some) that dropping either breaks the equality."""
    from zerog.groundtest.prediction import predict_orbit

    res = truth["res"]
    K = 150
    d = differentiate(res.t[:K], res.q[:K])
    tau = (res.tau + OFFSET + np.random.default_rng(4).normal(0.0, NOISE, res.tau.shape))[:K][d.index]
    idf = identify(truth["arm"], truth["design"], d.q, d.qd, d.qdd, tau, gate=False, bounded=False)
    assert idf.condition_all > 1e2
    o = predict_orbit(truth["arm"], idf, d, tau)
    Y, _, _ = regressor(truth["arm"], truth["design"], d.q, d.qd, d.qdd)
    noise = np.empty(o.std.shape)
    param = np.empty(o.std.shape)
    for k in range(Y.shape[0]):
        for j in range(Y.shape[1]):
            noise[k, j] = idf.sigma_tau[j] ** 2
            param[k, j] = sum(Y[k, j, a] * idf.cov[a, b] * Y[k, j, b] for a in range(Y.shape[2])
                              for b in range(Y.shape[2]))
    total = noise + param
    np.testing.assert_allclose(o.std**2, total, rtol=1e-9)
    assert np.all(noise >= 1e-6 * total) and np.all(param >= 1e-6 * total) and np.max(param / total) > 0.1
    np.testing.assert_allclose(o.band, idf.t95 * o.std, rtol=1e-12)


def test_servo_lag_with_sampled_measurement():
    """servo_lag against a direct simulation: a second-order loop ẍ = ω²(c − x) − 2ζωẋ following a ramp v·t that
    is sampled at 50 Hz, delayed 5 ms and held (the rig's measurement → command loop). Averaged over whole sample
    periods once settled, the position lags the ramp by 2ζ/ω + T/2 + latency (staircase average), within 5e-4 s
    (the integrator's own O(h) lag, ~1.5h at h = 1e-4 s, is below it; the sampled terms T/2 = 10 ms and the 5 ms
    latency are far above it); with continuous measurement by 2ζ/ω alone."""
    from zerog.rig import Measurement, Servo
    from zerog.groundtest.identification import servo_lag

    servo = Servo(bandwidth_hz=2.0, damping=0.9)
    w, z = 2 * np.pi * 2.0, 0.9
    for meas in (Measurement(rate_hz=50.0, latency_s=0.005), Measurement()):
        h, v, T_end = 1e-4, 0.3, 4.0
        steps = int(round(T_end / h))
        ts = np.arange(steps) * h
        if meas.rate_hz:
            T = 1.0 / meas.rate_hz
            cmd = v * (np.floor(ts / T) * T - meas.latency_s)  # sample at t_i = iT, command v·(t_i − latency) held
        else:
            cmd = v * ts
        x, xd = 0.0, 0.0
        xs = np.empty(steps)
        for i in range(steps):  # semi-implicit Euler, h·ω ≈ 1e-3
            xd += h * (w * w * (cmd[i] - x) - 2 * z * w * xd)
            x += h * xd
            xs[i] = x
        sel = ts >= 2.0  # 2 s = 4 time constants 1/(ζω) and 100 whole sample periods
        lag = float(np.mean(v * ts[sel] - xs[sel]) / v)
        assert abs(lag - servo_lag(servo, meas)) < 5e-4, (meas, lag, servo_lag(servo, meas))


def test_time_column_in_milliseconds_is_refused(truth, tmp_path):
    """A log whose time column is in ms (a 200 Hz log reads as 0.2 Hz): zerog analyse refuses it (exit 2), names
    the step and the fix, writes nothing."""
    from typer.testing import CliRunner

    from zerog.cli import app
    from zerog.groundtest import write_csv

    res = truth["res"]
    log = tmp_path / "ms.csv"
    write_csv(log, res.t * 1e3, res.q, res.tau)
    sc = tmp_path / "rig.toml"
    sc.write_text(RIG_TOML)
    r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", str(sc), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert "milliseconds" in r.output and "t=time[ms]" in r.output
    assert not (tmp_path / "o").exists()


def test_residual_diagnostics_flag_a_wrong_arm(truth):
    """Verdicts both ways. The log with angle noise 2e-5 rad and torque noise 2 mN·m analysed with the arm as built:
    the model explains it (residual RMS within 1.5× the noise the log implies, white beyond the differentiator's
    window). Analysed with link 3's centre of mass 5 cm further out than built (a mass distribution no hook or lift
    at the suspension point can stand in for): flagged, and the model error stated is above the noise."""
    from zerog.groundtest.differentiation import smoothing_noise_std

    res, arm = truth["res"], truth["arm"]
    rng = np.random.default_rng(8)
    q = res.q + rng.normal(0.0, 2e-5, res.q.shape)
    tau = res.tau + OFFSET + rng.normal(0.0, 0.002, res.tau.shape)
    d = differentiate(res.t, q)
    k = d.valid
    noise = (d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2])
    sig = smoothing_noise_std(tau, d.window, d.polyorder)
    lk = arm.links[2]
    wrong = zerog.Arm(list(arm.links[:2]) + [dataclasses.replace(lk, com=(lk.com[0] + 0.05, lk.com[1], lk.com[2]))],
                      name=arm.name)
    verdicts = {}
    for name, a in (("built", arm), ("wrong", wrong)):
        design = RigDesign.from_rig(a, truth["rig"], G)
        idf = identify(a, design, d.q[k], d.qd[k], d.qdd[k], tau[d.index][k], regressor_noise=noise,
                       torque_noise=sig, window=d.window)
        verdicts[name] = idf.diagnostics
    assert verdicts["built"].explains, verdicts["built"].describe()
    assert not verdicts["wrong"].explains, verdicts["wrong"].describe()
    assert verdicts["wrong"].model_error.max() > verdicts["built"].implied.max()


def test_residual_diagnostics_flag_an_unmodelled_cable_stiffness(truth):
    """A rig the model cannot explain: suspension 1's cable is elastic, its tension falling by k = 10 N/m per metre its
    point rises from where it started (T = T_s − k·(z − z₀): a spring in the load path that the scenario's balance
    beam does not have; the point travels 0.25 m, so the tension swings by 2.5 N). The log: the simulated motion, and
    the torques the joints then apply, τ + k·(z − z₀)·J_zᵀ (the net-lift column's −J_zᵀ per newton of upward pull,
    hand-derived from zerog.kinematics.point_motion and jacobian of the point, no identification code), angle noise
    2e-5 rad, torque noise 2 mN·m. The same log without the spring is explained (residual RMS within 1.5× the noise
    the log implies, white beyond the differentiator's window); with it, the residual diagnostics say the model does
    not explain the log, and the model error they state is above the noise the log implies on joint 2, which carries
    the spring's torque (suspension 1 hangs link 2; joint 1's axis is vertical, J_z has no part in it).

    (Measured on this two-harmonic motion: a spring of 2–5 N/m is not flagged: along a motion of few frequencies
    k·(z − z₀) is nearly −(k/ω²)·z̈, a smaller reflected mass, which the fit reports instead: 1.87 and 0.90 kg for
    the 2.5 kg built. From 10 N/m the residual RMS is 3.3× the implied noise on joint 2.)"""
    from zerog.groundtest.differentiation import smoothing_noise_std
    from zerog.kinematics import point_motion

    res, arm, design = truth["res"], truth["arm"], truth["design"]
    link, pt = design.links[0], design.points[0]
    z = point_motion(arm, res.q, res.qd, res.qdd, link=link, point=pt)[0][:, 2]
    Jz = jacobian(arm, res.q, link=link, point=pt)[:, 2, :]  # (K, n)
    k_cable = 10.0
    spring = (k_cable * (z - z[0]))[:, None] * Jz
    assert np.abs(spring[:, 1]).max() > 0.5  # N·m, 250 times the torque noise
    np.testing.assert_allclose(spring[:, [0, 2]], 0.0, atol=1e-12)
    rng = np.random.default_rng(9)
    q = res.q + rng.normal(0.0, 2e-5, res.q.shape)
    noise_tau = rng.normal(0.0, 0.002, res.tau.shape)
    d = differentiate(res.t, q)
    k = d.valid
    verdicts = {}
    for name, extra in (("as built", 0.0), ("elastic cable", spring)):
        tau = res.tau + OFFSET + extra + noise_tau
        idf = identify(arm, design, d.q[k], d.qd[k], d.qdd[k], tau[d.index][k],
                       regressor_noise=(d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2]),
                       torque_noise=smoothing_noise_std(tau, d.window, d.polyorder), window=d.window)
        verdicts[name] = idf.diagnostics
    assert verdicts["as built"].explains, verdicts["as built"].describe()
    dg = verdicts["elastic cable"]
    assert not dg.explains, dg.describe()
    assert dg.model_error[1] > dg.implied[1], dg.describe()


@pytest.fixture(scope="module")
def paper_motion_log():
    """The paper's uniformly accelerated motion (paper-rig: 20 s, 100 Hz) on paper-rig's own rig in the loop (2 and
    3 Hz servos, 50 Hz sampled measurement with 5 ms latency) but both balance beams at δ = −1 % (the scenario says
    −0.5 %), integrated by MuJoCo (zerog.crosscheck.mujoco_rig: none of zerog's rig dynamics)."""
    from zerog.crosscheck import mujoco_rig as zmr
    from zerog.scenario import load

    sc = load("paper-rig")
    arm, rig = sc.arm, sc.rig
    sus = tuple(dataclasses.replace(s, unloader=BalanceBeam.matching(arm.links[s.link].mass + s.hook_mass,
                                                                     s.unloader.reflected_mass, unloading_error=-0.01))
                for s in rig.suspensions)
    o = zmr.run_rig(arm, dataclasses.replace(rig, suspensions=sus), sc.trajectory, sc.t, g=sc.field.g)
    return sc, o


def test_paper_motion_never_confidently_wrong(paper_motion_log, tmp_path):
    """Issue 20's case: angle noise 0.001°, torque noise 2 mN·m, default CSV columns, `zerog analyse --scenario
    paper-rig`, 4 noise seeds. Every δ the summary calls identified holds the truth −1 % in its interval; no
    parameter called identified lies outside its physical bounds (masses, lags, friction ≥ 0); where a δ is not
    given, or the residuals refuse the orbit prediction, the command exits 4 and says why (for δ: which motion
    would give it)."""
    import json

    from typer.testing import CliRunner

    from zerog.cli import app
    from zerog.groundtest import write_csv
    from zerog.groundtest.identification import BOUNDS

    sc, o = paper_motion_log
    given = 0
    for seed in range(4):
        rng = np.random.default_rng(100 + seed)
        q = o["q"] + rng.normal(0.0, np.radians(0.001), o["q"].shape)
        tau = o["tau"] + rng.normal(0.0, 0.002, o["tau"].shape)
        log = tmp_path / f"paper{seed}.csv"
        write_csv(log, o["t"], q, tau)
        out = tmp_path / f"out{seed}"
        r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", "paper-rig", "--out", str(out)])
        assert r.exit_code in (0, 4), r.output
        s = json.loads((out / "summary.json").read_text())
        missing = False
        for entry in s["identification"]["suspensions"]:
            e = entry["unloading_error"]
            if e["identified"]:
                given += 1
                assert e["ci95"][0] <= -0.01 <= e["ci95"][1], (seed, entry["suspension"], e)
            else:
                missing = True
            for name in ("hook_mass_kg", "reflected_mass_kg"):
                if entry[name]["identified"]:
                    assert entry[name]["value"] >= 0.0, entry
        for p in s["identification"]["parameters_all"]:
            if p["identified"]:
                lo, hi = BOUNDS.get(p["name"].split()[-1], (-np.inf, np.inf))
                assert lo <= p["value"] <= hi, p
        refused = bool(s["orbit"]["refused"])
        assert (r.exit_code == 4) == (missing or refused)
        if refused:
            dg = s["identification"]["residual_diagnostics"]
            assert not dg["model_explains_data"] and max(dg["rms_over_implied"]) > 3
            assert "orbit prediction refused" in r.output
        if missing:
            assert "zerog excite --scenario paper-rig" in r.output
    assert given >= 1  # not a vacuous pass: the log does give a δ on some seed


def _fit_noisy(arm, design, t, q, tau, compensate=True):
    d = differentiate(t, q)
    k = d.valid
    noise = (d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2]) if compensate else None
    return identify(arm, design, d.q[k], d.qd[k], d.qdd[k], tau[d.index][k], regressor_noise=noise, window=d.window,
                    gate=compensate, bounded=compensate)


def test_angle_noise_bias_is_compensated(truth):
    """Angle noise 4e-5 rad (and 2 mN·m of torque noise) on the exact-model log, 20 seeds, q̇ and q̈ from the noisy
    angles as zerog analyse does. Plain least squares is biased by the differentiated noise in the regressor: some
    parameter's mean error exceeds 1 reported σ (this is what makes the test able to fail). With the compensation
    every parameter called identified has a mean error below 0.65 σ (the standard error of a 20-seed mean of unit
    errors is 0.22; 0.65 is 3 of them), its truth off its bound."""
    res, arm, design, values = truth["res"], truth["arm"], truth["design"], truth["values"]
    z = {True: [], False: []}
    for seed in range(20):
        rng = np.random.default_rng(300 + seed)
        q = res.q + rng.normal(0.0, 4e-5, res.q.shape)
        tau = res.tau + OFFSET + rng.normal(0.0, 0.002, res.tau.shape)
        for comp in (True, False):
            idf = _fit_noisy(arm, design, res.t, q, tau, comp)
            z[comp].append([(p.value - values[p.key]) / p.std if p.identified and not p.bound else np.nan
                            for p in idf.parameters])
    names = [p.name for p in idf.parameters]
    plain = np.nanmean(np.array(z[False]), axis=0)
    assert np.nanmax(np.abs(plain)) > 1.0, dict(zip(names, plain))
    comp = np.array(z[True])
    off_bound = [a for a, nm in enumerate(names) if "lag" not in nm]  # the ideal rig's lags are 0, on their bound
    for a in off_bound:
        col = comp[:, a]
        if np.sum(np.isfinite(col)) >= 10:
            assert abs(np.nanmean(col)) < 0.65, (names[a], np.nanmean(col), plain[a])


@pytest.mark.parametrize("sigma_q", [1e-5, 2e-5, 4e-5])
def test_coverage_with_angle_noise_on_the_mujoco_rig(mujoco_log, sigma_q):
    """Issue 20's coverage on MuJoCo's rig in the loop (50 Hz servos lagging, cables leaning, viscous friction; none
    of zerog's rig dynamics), angle noise σ_q and torque noise 2 mN·m, 100 seeds, each log analysed by
    zerog.groundtest.prediction.analyse, the call `zerog analyse` makes after reading the log (q̇, q̈ from the noisy
    angles, noise-compensated least squares with bounds and Newey–West; the servos' 50 Hz is above the
    differentiator's cut-off, so no rig-in-the-loop refinement), against a scenario that states the rig as designed
    (both beams at δ = −0.5 %, no friction). The 95 % intervals of the parameters called identified hold the truth in
    90–99 % of the N pooled intervals widened by three binomial standard deviations, [0.90 − 3√(0.09/N),
    0.99 + 3√(0.0099/N)] (N ≈ 1500: [0.877, 0.997]); each parameter called identified on ≥ 20 seeds likewise for its
    own N (N = 100: [0.81, 1])."""
    from coverage_helpers import as_designed, check, coverage

    from zerog.scenario import load

    arm, rig, o = mujoco_log
    truth = RigDesign.from_rig(arm, rig, G).theta(arm)
    sc = as_designed(load("paper-rig"), zerog.paper_arm(), rig)
    hits, seen, names, refined = coverage(o["t"], o["q"], o["tau"], sc, truth, sigma_q)
    assert refined == 0
    assert seen.sum() >= 1000 and (seen >= 20).sum() >= 12, dict(zip(names, seen))
    check(hits, seen, names)


def test_noise_free_rig_in_the_loop_states_its_model_error(mujoco_log):
    """A noise-free log of MuJoCo's rig in the loop (servo lags, leaning cables, viscous friction): the first-order
    lag model leaves a small model error. Every parameter called identified holds its truth in its interval (the
    Newey–West covariance of that model error's residual); the diagnostics state the model error (RMS above the
    log's implied noise, so 'does not explain' it), but it is far below 2 % of the torques, so the orbit
    prediction is given with a band that carries it. (Issue 20 asks for 1e-3 relative here; the rotation and linear
    lags come back about 4 % off, see the report: the rig's servo model in full is not done.)"""
    from zerog.groundtest.differentiation import smoothing_noise_std
    from zerog.groundtest.prediction import predict_orbit

    arm, rig, o = mujoco_log
    design = RigDesign.from_rig(arm, rig, G)
    values = design.theta(arm)
    d = differentiate(o["t"], o["q"])
    k = d.valid
    idf = identify(arm, design, d.q[k], d.qd[k], d.qdd[k], o["tau"][d.index][k], window=d.window,
                   regressor_noise=(d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2]),
                   torque_noise=smoothing_noise_std(o["tau"], d.window, d.polyorder))
    ok = [p for p in idf.parameters if p.identified]
    assert len(ok) >= 10
    for p in ok:
        assert p.ci95[0] <= values[p.key] <= p.ci95[1], (p.name, p.value, p.ci95, values[p.key])
    dg = idf.diagnostics
    assert not dg.explains and np.all(dg.model_error > 0) and not dg.refuse
    o_ = predict_orbit(arm, idf, d, o["tau"][d.index])
    assert not o_.refused and np.all(np.isfinite(o_.band))
    np.testing.assert_allclose(idf.sigma_tau, dg.rms, rtol=0.05)  # the band's noise term is the residual, model error in


def test_pseudo_inertia_constrained_fit_is_physically_consistent(truth):
    """With the links' 30 standard parameters free, plain least squares on a noisy log (0.02 N·m) gives links 2 and 3
    (the paper's point masses: a rank-1 pseudo-inertia, on the PSD cone's boundary) a pseudo-inertia with a negative
    eigenvalue, an impossible mass distribution (Wensing, Kim & Slotine 2017); the SDP fit (cvxpy) gives every link a
    pseudo-inertia whose smallest eigenvalue is ≥ −1e-7 of its largest (the solver's tolerance), names each link whose
    constraint is active with the unconstrained eigenvalue, and costs little fit: the weighted residual sum of squares
    grows by less than 1 % (the true parameters satisfy the constraint, so the constrained optimum cannot be far)."""
    from zerog.groundtest.consistency import physical_fit, pseudo_inertia

    arm, design, d, keep = truth["arm"], truth["design"], truth["d"], truth["keep"]
    model = regressor(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], inertial=True)
    tau = measured(truth, 3)
    idf = identify(arm, design, None, None, None, tau, model=model)
    pf = physical_fit(arm, design, model, tau, weights=1.0 / idf.sigma_tau, theta_unconstrained=idf.theta)
    # the unconstrained estimate's pseudo-inertias, assembled here from its values (not from the fit's report)
    keys = list(idf.keys)
    names = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
    eig_u = [np.linalg.eigvalsh(pseudo_inertia({nm: idf.theta[keys.index(("l", j, nm))] for nm in names}))
             for j in range(3)]
    assert min(e[0] for e in eig_u[1:]) < 0, eig_u  # not physically consistent
    np.testing.assert_allclose(pf.min_eig_unconstrained, [e[0] for e in eig_u], rtol=1e-12, atol=1e-15)
    for j in range(3):
        e = np.linalg.eigvalsh(pseudo_inertia(pf.values(j)))
        assert e[0] >= -1e-7 * e[-1], (j, e)
    for j in (1, 2):
        if eig_u[j][0] < 0:
            assert any(a.startswith(f"link {j + 1} pseudo-inertia") and "not physically consistent" in a
                       for a in pf.active), pf.active
    assert 0 <= pf.rss_increase < 0.01
    assert pf.describe()["active_constraints"] == list(pf.active)
