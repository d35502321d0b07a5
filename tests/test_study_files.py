"""Study files: bad input is one clean exit-2 message naming file, line, key, value and expectation."""

import subprocess
import sys

import numpy as np
import pytest

from zerog.errors import StudyError, ZerogError
from zerog.study import loads_study
from zerog.study.sampling import sample_values
from helpers import HANG_S

HEAD = 'base = "paper-rig"\n[set]\n"trajectory.duration" = 1.0\n"trajectory.samples" = 11\n'
DELTA = ('[[parameter]]\nname = "delta"\nkeys = ["rig.suspension[1].unloading_error", '
         '"rig.suspension[2].unloading_error"]\n')


def _err(text):
    with pytest.raises(StudyError) as e:
        loads_study(text, file="s.toml")
    assert isinstance(e.value, ZerogError) and isinstance(e.value, ValueError)
    return str(e.value)


def test_unknown_top_key_with_did_you_mean():
    msg = _err("paramter = 1\n" + HEAD + DELTA + "values = [0.0]\n")
    assert msg.startswith("s.toml:1: paramter: unknown key (did you mean parameter?)"), msg


def test_varied_key_not_in_base_scenario():
    msg = _err(HEAD + '[[parameter]]\nkey = "rig.linear.bandwdith_hz"\nvalues = [1.0]\n')
    assert "s.toml:6: parameter[1].key = \"rig.linear.bandwdith_hz\"" in msg
    assert "does not set 'bandwdith_hz'" in msg and "did you mean rig.linear.bandwidth_hz?" in msg


def test_index_beyond_the_base_list_is_1_based():
    msg = _err(HEAD + '[[parameter]]\nkey = "rig.suspension[3].unloading_error"\nvalues = [0.0]\n')
    assert "rig.suspension has 2 elements" in msg and "expected an index from 1 to 2" in msg


def test_empty_range_and_empty_list():
    msg = _err(HEAD + DELTA + "range = { from = -0.01, to = -0.01, n = 5 }\n")
    assert "parameter[1].range.to = -0.01: expected a number other than from" in msg and "empty" in msg
    msg = _err(HEAD + DELTA + "values = []\n")
    assert "parameter[1].values = []" in msg and "empty" in msg


def test_negative_spread():
    msg = _err(HEAD + '[plan]\ntype = "random"\nsamples = 4\n' + DELTA
               + 'distribution = { type = "normal", mean = 0.0, std = -0.001 }\n')
    assert "parameter[1].distribution.std = -0.001: expected a spread > 0" in msg


def test_distribution_in_a_grid_and_unknown_plan():
    msg = _err(HEAD + DELTA + 'distribution = { type = "uniform", low = -0.01, high = 0.0 }\n')
    assert "a grid needs values or a range" in msg
    msg = _err(HEAD + '[plan]\ntype = "sobl"\n' + DELTA + "values = [0.0]\n")
    assert 'plan.type = "sobl": expected one of' in msg and 'did you mean "sobol"?' in msg


def test_requirement_is_parsed_not_evaluated():
    msg = _err('requirements = ["__import__(\'os\') <= 1"]\n' + HEAD + DELTA + "values = [0.0]\n")
    assert "requirements[1]" in msg and "OBJECTIVE OP NUMBER" in msg
    msg = _err('requirements = ["peak_eror_fraction <= 0.01"]\n' + HEAD + DELTA + "values = [0.0]\n")
    assert "did you mean peak_error_fraction?" in msg


def test_grid_and_plans_sample_in_the_file_units():
    st = loads_study(HEAD + DELTA + "values = [-0.01, 0.0]\n[[parameter]]\nkey = \"rig.linear.bandwidth_hz\"\n"
                     "range = { from = 1.0, to = 100.0, n = 3, spacing = \"log\" }\n", file="s.toml")
    v = sample_values(st)
    # the first parameter varies slowest; log spacing 1, 10, 100 (hand)
    assert np.allclose(v, [[-0.01, 1], [-0.01, 10], [-0.01, 100], [0, 1], [0, 10], [0, 100]])
    data = st.scenario_data(v[1])
    assert data["rig"]["suspension"][1]["unloading_error"] == -0.01 and data["rig"]["linear"]["bandwidth_hz"] == 10
    st = loads_study(HEAD + '[plan]\ntype = "saltelli"\nsamples = 8\n' + DELTA
                     + 'distribution = { type = "truncated-normal", mean = 0.0, std = 0.01, low = -0.005, high = 0.005 }\n',
                     file="s.toml")
    v = sample_values(st)
    assert v.shape == (8 * 3, 1) and v.min() >= -0.005 and v.max() <= 0.005  # N (D + 2) rows, within the truncation


def test_cli_check_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(HEAD + '[[parameter]]\nkey = "trajectory.duraton"\nvalues = [0.0]\n')
    r = subprocess.run([sys.executable, "-m", "zerog.cli", "study", "check", str(p)], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert f"{p}:6: parameter[1].key" in r.stderr and "did you mean trajectory.duration?" in r.stderr
    assert "Traceback" not in r.stderr


def test_an_invalid_sample_is_refused_by_check_and_a_row_of_a_run(tmp_path):
    """One of two bandwidths is out of its bounds (> 0 Hz): `zerog study check` exits 2 naming that
    scenario; `zerog study` validates the first before it starts and runs the study, the invalid sample
    a row whose status gives the scenario reader's message, the valid one a row that is ok."""
    import csv

    p = tmp_path / "s.toml"
    p.write_text(HEAD.replace("1.0", "0.2").replace("11", "21")
                 + '[[parameter]]\nkey = "rig.linear.bandwidth_hz"\nvalues = [3.0, -1.0]\n')
    base = [sys.executable, "-m", "zerog.cli", "study"]
    r = subprocess.run(base + ["check", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and "scenario 1 (rig.linear.bandwidth_hz = -1) is invalid" in r.stderr, r.stderr
    out = tmp_path / "out"
    r = subprocess.run(base + [str(p), "--out", str(out), "--workers", "1"], capture_output=True, text=True,
                       timeout=HANG_S)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "results.csv").open(encoding="utf-8")))
    assert [x["status"] for x in rows][0] == "ok"
    assert rows[1]["status"].startswith("invalid scenario: ") and "rig.linear.bandwidth_hz = -1.0" in rows[1]["status"]
    assert "expected a number > 0" in rows[1]["status"]
    # with the invalid sample first, the run is refused before it starts
    p.write_text(p.read_text().replace("[3.0, -1.0]", "[-1.0, 3.0]"))
    r = subprocess.run(base + [str(p), "--out", str(tmp_path / "out2"), "--workers", "1"], capture_output=True,
                       text=True, timeout=HANG_S)
    assert r.returncode == 2 and "scenario 0" in r.stderr and not (tmp_path / "out2").exists(), r.stderr
