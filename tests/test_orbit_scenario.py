"""The [orbit] table and the main job's free-floating run (zerog.floating_orbit) on the paper-orbit scenario."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from zerog import job
from zerog.crosscheck.mujoco_floating import build_floating
from zerog.errors import ScenarioError
from zerog.scenario import builtin_path, from_data, load


def _data(**orbit):
    d = tomllib.loads(builtin_path("paper-orbit").read_text(encoding="utf-8"))
    d["trajectory"]["duration"] = 4.0
    d["trajectory"]["samples"] = 41
    d["orbit"].update(orbit)
    return d


@pytest.fixture(scope="module")
def short_job():
    sc = from_data(_data(), file="<paper-orbit, 4 s>")
    return job.compute(sc, crosscheck=False, forward_check=False)


def test_paper_orbit_loads_its_spacecraft_and_paper_keeps_the_fixed_base():
    """The shipped paper-orbit scenario carries the documented 100 kg, 1 m cube (m·a²/6 about each axis); the
    paper scenario has no [orbit] table, so its base stays fixed."""
    sc = load("paper-orbit")
    assert sc.spacecraft.mass == 100.0
    assert np.allclose(np.diag(sc.spacecraft.inertia), 100.0 * 1.0**2 / 6, rtol=1e-5)
    assert np.array(sc.spacecraft.mount)[2, 3] == 0.5
    assert load("paper").spacecraft is None


@pytest.mark.parametrize("change, key", [
    ({"base": "fixed"}, "orbit.mass"),  # spacecraft keys on a fixed base
    ({"mass": -1.0}, "orbit.mass"),
    ({"inertia": [1.0, 2.0]}, "orbit.inertia"),
    ({"inertia": [1.0, 1.0, 5.0]}, "orbit.inertia"),
    ({"base": "tumbling"}, "orbit.base"),
])
def test_bad_orbit_tables_name_the_key(change, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        from_data(_data(**change))


def test_free_floating_summary_reports_the_base_and_its_evidence(short_job):
    """summary.json's free_floating section: drift, translation, end-effector deviation, reaction wrench, the
    three torque sets, and the momentum and energy checks judged like every other check (all passed)."""
    s = job.summary(short_job)
    ff = s["free_floating"]
    for k in ("attitude_drift_deg", "base_translation_mm", "ee_deviation_from_fixed_base_mm",
              "peak_reaction_force_N", "peak_reaction_torque_Nm"):
        assert ff[k] > 0.0
    assert set(ff["peak_torque_Nm"]) == {"fixed_base_orbit", "free_floating_orbit", "ground_test"}
    names = {c["name"]: c for c in s["checks"]["items"]}
    for name in ("free_floating_momentum_linear", "free_floating_momentum_angular", "free_floating_energy_balance"):
        assert names[name]["passed"], names[name]
    # the system's centre of mass does not move (zero momentum): 1e-9 mm is rounding of metre-scale positions
    assert ff["system_com_drift_mm"] < 1e-9


def test_free_floating_base_motion_has_zero_momentum_in_mujoco(short_job):
    """At every sample, MuJoCo's free-joint model in the job's state (base pose and twist, planned joints) has zero
    linear and angular momentum (mj_subtreeVel of the spacecraft's subtree, the whole system), to 1e-12 of the
    momentum the spacecraft itself carries, while that momentum is not small: the job's base motion is the one
    momentum conservation gives, by another engine's numbers."""
    import mujoco

    sc, fo = short_job.scenario, short_job.floating
    q, qd, _ = sc.trajectory(sc.t)
    model = build_floating(sc.arm, sc.spacecraft)
    d = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "spacecraft")
    worst = scale = 0.0
    for k in range(sc.t.size):
        d.qpos[:] = np.concatenate([fo.pose[k], q[k]])
        d.qvel[:] = np.concatenate([fo.twist[k], qd[k]])
        mujoco.mj_forward(model, d)
        mujoco.mj_subtreeVel(model, d)
        P = model.body_subtreemass[body] * d.subtree_linvel[body]
        worst = max(worst, np.abs(P).max(), np.abs(d.subtree_angmom[body]).max())
        scale = max(scale, sc.spacecraft.mass * np.abs(fo.twist[k, :3]).max(),
                    np.abs(np.array(sc.spacecraft.inertia) @ fo.twist[k, 3:]).max())
    assert scale > 1e-4
    assert worst <= 1e-12 * scale


def test_a_heavy_spacecraft_turns_in_proportion_to_one_over_its_inertia():
    """The base's attitude drift is O(1/M): with 10⁵ and 10⁶ kg (inertia scaled alike, the cube's shape kept) it
    falls tenfold, to within the next-order term's share, m_arm/M ≤ 1e-4 (kept to 1e-3 here)."""
    drift = []
    for mass in (1e5, 1e6):
        sc = from_data(_data(mass=mass, inertia=[mass / 6.0] * 3))
        drift.append(job.compute(sc, crosscheck=False, forward_check=False).floating.attitude_deg[-1])
    assert drift[1] > 0.0
    assert abs(drift[0] / drift[1] / 10.0 - 1.0) < 1e-3


def test_run_prints_the_free_floating_table_and_the_three_torques(short_job, monkeypatch, tmp_path):
    """`zerog run`'s terminal output of a free-floating scenario: base attitude drift (deg), base translation (mm),
    end-effector deviation (mm), peak reaction force and torque, the momentum and energy evidence, and per joint
    the torques of the fixed-base orbit, the free-floating orbit and the ground test; each figure as summary.json
    has it (4 significant digits)."""
    from rich.console import Console

    from zerog import cli_run

    s = job.summary(short_job)
    rec = Console(record=True, width=220, color_system=None)
    monkeypatch.setattr(cli_run, "console", rec)
    cli_run._print_run(short_job.scenario, s, tmp_path, [], 0.0)
    text = rec.export_text()
    ff = s["free_floating"]
    lines = {ln.split("│")[1].strip(): ln for ln in text.splitlines() if ln.count("│") >= 3}
    for label, key in (("base attitude drift [deg]", "attitude_drift_deg"),
                       ("base translation [mm]", "base_translation_mm"),
                       ("end-effector deviation from the fixed-base path [mm]", "ee_deviation_from_fixed_base_mm"),
                       ("reaction force on the base [N]", "peak_reaction_force_N"),
                       ("reaction torque on the base, about its CoM [N·m]", "peak_reaction_torque_Nm")):
        assert f"{ff[key]:.4g}" in lines[label], (label, lines.get(label))
    assert "linear momentum, rel. error (tolerance 1e-10)" in text and "FAILED" not in text
    pk = ff["peak_torque_Nm"]
    for j, lk in enumerate(short_job.scenario.arm.links):
        row = [ln for ln in text.splitlines() if ln.startswith(f"│ {j + 1} {lk.name}")][-1]
        cells = [c.strip() for c in row.split("│")[2:-1]]
        assert cells[:3] == [f"{pk['fixed_base_orbit'][j]:.4g}", f"{pk['free_floating_orbit'][j]:.4g}",
                             f"{pk['ground_test'][j]:.4g}"]


STUDY_FLOATING = '''
base = "BASE"
objectives = ["peak_error_Nm", "orbit_peak_Nm", "attitude_drift_deg", "base_translation_mm", "ee_deviation_mm",
              "reaction_force_peak_N", "reaction_torque_peak_Nm", "free_floating_peak_Nm", "free_floating_vs_fixed_Nm"]
[plan]
type = "grid"
[[parameter]]
name = "spacecraft_scale"
keys = ["orbit.mass", "orbit.inertia[1]", "orbit.inertia[2]", "orbit.inertia[3]"]
scale = true
values = [0.5, 4.0]
[[parameter]]
key = "target.gravity"
values = [1.62, 3.71]
'''


def test_a_study_varies_the_spacecraft_and_the_target_like_any_key(tmp_path):
    """A study over the spacecraft's mass and inertia (scaled together) and the target gravity (the base says
    "moon"; the study writes m/s²) gives, row by row, the numbers a direct `zerog run` of that scenario gives in
    summary.json (free_floating and ground_vs_target; the same dynamics by another path, to 1e-12 of each
    figure), and the rows differ as the physics says: a spacecraft 8× heavier turns less, but by less than 8×: the
    base's rate is −H_bb⁻¹·H_bm·q̇ with H_bb = s·(spacecraft) + (arm), so from s = 0.5 to 4 the drift falls by
    (4a + b)/(0.5a + b) ∈ (1, 8) in a scalar picture (measured 3.7: the 10 kg arm is not small beside 50 kg); and
    Mars' target leaves the free-floating figures unchanged."""
    import itertools
    import tomllib

    from zerog.study.engine import run_chunk, scenario_of, structure
    from zerog.study.spec import loads_study

    text = builtin_path("paper-orbit").read_text(encoding="utf-8")
    for old, new in (("duration = 20.0", "duration = 4.0"), ("samples = 2001", "samples = 41")):
        assert old in text
        text = text.replace(old, new)
    base = tmp_path / "orbit-moon.toml"
    base.write_text(text + '\n[target]\ngravity = "moon"\n', encoding="utf-8")
    st = loads_study(STUDY_FLOATING.replace("BASE", base.name), base_dir=tmp_path)
    values = [list(v) for v in itertools.product([0.5, 4.0], [1.62, 3.71])]
    sc0 = scenario_of(st, values[0])
    n, cables = structure(sc0)
    rows = run_chunk(st, list(range(len(values))), values, n, cables)
    assert rows["status"] == ["ok"] * len(values), rows["status"]
    raw = tomllib.loads(base.read_text())
    for r, (s, g_t) in enumerate(values):
        dd = tomllib.loads(base.read_text())
        dd["orbit"]["mass"] = raw["orbit"]["mass"] * s
        dd["orbit"]["inertia"] = [x * s for x in raw["orbit"]["inertia"]]
        dd["target"]["gravity"] = g_t
        summ = job.summary(job.compute(from_data(dd), crosscheck=False, forward_check=False))
        ff, gt = summ["free_floating"], summ["ground_vs_target"]
        assert summ["scenario"]["target_g_m_s2"] == g_t
        pairs = [("attitude_drift_deg", ff["max_attitude_drift_deg"]), ("base_translation_mm", ff["max_base_translation_mm"]),
                 ("ee_deviation_mm", ff["max_ee_deviation_from_fixed_base_mm"]),
                 ("reaction_force_peak_N", ff["peak_reaction_force_N"]),
                 ("reaction_torque_peak_Nm", ff["peak_reaction_torque_Nm"])]
        for j in range(n):
            pairs += [(f"free_floating_peak_Nm_j{j + 1}", ff["peak_torque_Nm"]["free_floating_orbit"][j]),
                      (f"free_floating_vs_fixed_Nm_j{j + 1}", ff["max_abs_diff_free_floating_vs_fixed_Nm"][j]),
                      (f"peak_error_Nm_j{j + 1}", gt["max_abs_diff_Nm"][j]),
                      (f"orbit_peak_Nm_j{j + 1}", summ["target"]["peak_torque_Nm"][j])]
        for col, want in pairs:
            assert rows[col][r] == pytest.approx(want, rel=1e-12, abs=1e-300), (r, col)
    drift = {(s, g): rows["attitude_drift_deg"][i] for i, (s, g) in enumerate(values)}
    assert 1.5 < drift[(0.5, 1.62)] / drift[(4.0, 1.62)] < 8.0
    assert drift[(0.5, 1.62)] == drift[(0.5, 3.71)]
    assert rows["peak_error_Nm_j2"][1] != rows["peak_error_Nm_j2"][0]  # the target changes the ground test


def test_free_floating_objectives_need_a_free_floating_base():
    """A study of a fixed-base scenario cannot ask for the free-floating objectives: StudyError naming the objective."""
    from zerog.errors import StudyError
    from zerog.study.spec import loads_study

    text = 'base = "paper"\nobjectives = ["attitude_drift_deg"]\n[plan]\ntype = "grid"\n[[parameter]]\n' \
           'key = "field.unloading_error"\nvalues = [-0.01]\n'
    with pytest.raises(StudyError, match=r"objectives\[1\].*fixed base"):
        loads_study(text)
