"""Bad input gets a clear answer: scenario validation, `zerog check`, a fuzzer, and no code from data.

- a corpus of hand-made bad files (tests/bad_scenarios/), each with its exact message;
- where each key sits in the file (the line numbers of the messages);
- a property-based fuzzer over the shipped scenarios (and a few more shapes of
  scenario): every leaf replaced by NaN, ±inf, a negative, zero or huge number, a
  wrong type, an empty table or list, removed, plus unknown keys. Each mutant
  either loads or raises a documented ZerogError naming the mutated key (or a
  table holding it); never another exception;
- `zerog check` and `zerog run`'s checks before computing;
- scenario text and command lines are never evaluated.
"""

from __future__ import annotations

import copy
import io
import json
import math
import os
import re
import tokenize
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import zerog
from zerog.cli import app
from zerog.errors import OutputError, ScenarioError, SingularMassMatrixError, ZerogError
from zerog.scenario import builtin_path, builtin_scenarios, describe, key_lines, load, loads_text
from helpers import HANG_S

HERE = Path(__file__).parent
BAD = HERE / "bad_scenarios"
SRC = Path(zerog.__file__).parent
runner = CliRunner()

# ---------------------------------------------------------------------------
# the corpus: exact messages
# ---------------------------------------------------------------------------

EXAMPLE = str(builtin_path("paper"))

CORPUS = {
    "invalid_toml.toml": (ScenarioError, "{f}:2:5: invalid TOML: Expected ']' at the end of a table declaration "
                                         "(a bracket [ is not closed)"),
    "unquoted_text.toml": (ScenarioError, '{f}:5:8: invalid TOML: Invalid value (a text value needs quotes, '
                                          'e.g. type = "offload")'),
    "duplicate_key.toml": (ScenarioError, "{f}:7:24: invalid TOML: Cannot overwrite a value "
                                          "(a key or table is given twice)"),
    "binary_junk.toml": (ScenarioError, "{f}:1: not a text file (byte 0 is not UTF-8); expected a TOML scenario "
                                        "saved as UTF-8"),
    "nul_bytes.toml": (ScenarioError, "{f}: holds binary data (NUL bytes), not TOML text; expected a TOML "
                                      "scenario file"),
    "empty.toml": (ScenarioError, "{f}: holds no settings; expected a scenario with [arm], [field] and "
                                  "[trajectory] tables (an example: {example})"),
    "comments_only.toml": (ScenarioError, "{f}: holds no settings; expected a scenario with [arm], [field] and "
                                          "[trajectory] tables (an example: {example})"),
    "wrong_convention.toml": (ScenarioError, '{f}:5: arm.convention = "craig": expected "modified" or "standard" '
                                             '(did you mean "modified"? Craig\'s convention is called "modified" here)'),
    "reversed_limits.toml": (ScenarioError, "{f}:14: arm.links[2].limits_deg = [135.0, -135.0]: expected "
                                            "[lower, upper] with lower < upper, in degrees (swap them)"),
    "leaves_limits_at_3_2_s.toml": (
        ScenarioError,
        "{f}:11: trajectory: joint 3 ('arm 2') leaves its limits at t = 3.2 s: q = 181.206° > upper limit 180° at "
        "the next sample, t = 3.2107 s; expected a motion within the joint limits, -180° … 180° for joint 3 "
        "(shorten trajectory.duration or lower trajectory.qdd_deg_s2[3])"),
    "start_outside_limits.toml": (
        ScenarioError,
        "{f}:9: trajectory.q0_deg[3] = 190.0: joint 3 ('arm 2') is outside its limits at the first sample, "
        "t = 0 s: q = 190° > upper limit 180°; expected a start inside the limits, -180° … 180° for joint 3"),
    "unknown_key.toml": (ScenarioError, "{f}:6: field.unloading_eror: unknown key (did you mean unloading_error?); "
                                        "expected one of: added_mass, added_mass_model, g, large_unloading_error, suspended_links, type, "
                                        "unloading_error"),
    "delta_as_percent.toml": (ScenarioError, "{f}:6: field.unloading_error = 1.5: expected a number > -1 and < 1 "
                                             "(δ is a fraction, not a percentage: for 1.5 % write 0.015)"),
    "nan_mass.toml": (ScenarioError, "{f}:5: arm.parameters.m2 = nan: expected a number ≥ 0 and ≤ 1000000, in kg"),
    "negative_length.toml": (ScenarioError, "{f}:5: arm.parameters.l2 = -1.0: expected a number > 0 and ≤ 1000, "
                                            "in m"),
    "massless_distal.toml": (
        SingularMassMatrixError,
        "{f}:6: arm.parameters.m3 = 0.0: the mass matrix is singular at t = 0 s: joint 3 moves (almost) no mass or "
        "inertia (pivot 0 kg·m²); expected mass or inertia on link 3 or beyond, away from the joint 3 axis"),
    "massless_links.toml": (
        SingularMassMatrixError,
        "{f}:7: arm.links[2].mass (not given, so 0): the mass matrix is singular at t = 0 s: joint 2 moves "
        "(almost) no mass or inertia (pivot 0 kg·m²); expected mass or inertia on link 2 or beyond, away from the "
        "joint 2 axis"),
    "number_in_quotes.toml": (ScenarioError, '{f}:11: trajectory.duration = "20 s": expected a number > 0 and '
                                             '≤ 1000000, in s (write the number without quotes and without the '
                                             'unit: duration = 20)'),
    "times_not_increasing.toml": (ScenarioError, "{f}:9: trajectory.times[3] = 1.5: expected a time after "
                                                 "trajectory.times[2] = 2.0, in s (times must increase strictly)"),
    "degrees_in_radians.toml": (ScenarioError, "{f}:5: arm.links[1].alpha = 90: expected a number from -6.28319 "
                                               "to 6.28319, in rad (90 looks like degrees: write alpha_deg = 90)"),
    "wrong_joint_count.toml": (ScenarioError, "{f}:9: trajectory.q0_deg = [0.0, 30.0]: expected a list of 3 numbers "
                                              "(one per joint), in degrees (found 2; the paper arm has 3 joints)"),
    "inertia_triangle.toml": (
        ScenarioError,
        "{f}:5: arm.links[1].inertia = [0.01, 0.01, 0.05]: inertia breaks the triangle inequality: principal moment "
        "0.05 kg·m² exceeds the sum of the other two (0.02 kg·m²); expected each principal moment ≤ the sum of the "
        'other two, as for any real body (pass waive = ["triangle"] to keep published data as is)'),
    "suspended_out_of_range.toml": (ScenarioError, "{f}:7: field.suspended_links[2] = 4: expected a link number "
                                                   "from 1 to 3 (the paper arm has 3 joints)"),
    "arm_not_a_table.toml": (ScenarioError, '{f}:2: arm = "paper": expected an [arm] table with catalogue = NAME or '
                                            '[[arm.links]] tables (write [arm] and, on the next line, '
                                            'catalogue = "paper")'),
    "key_of_other_field.toml": (ScenarioError, "{f}:6: field.unloading_error: a ground field has no unloading_error "
                                               "(only an offload field does); expected one of: g, type"),
    "infinite_limits.toml": (ScenarioError, "{f}:5: arm.links[1].limits = [-inf, inf]: expected [lower, upper], two "
                                            "finite numbers in rad (leave the limits out for a joint without limits)"),
    "code_strings.toml": (ScenarioError, "{f}:2: name = \"__import__('os').system('touch /tmp/zerog-pwned')\": "
                                         "expected a plain name of at most 100 characters, without / \\ : or control "
                                         "characters (it names the output folder)"),
}


def test_the_corpus_is_complete():
    assert sorted(CORPUS) == sorted(p.name for p in BAD.glob("*.toml"))


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_corpus_exact_message(name):
    cls, template = CORPUS[name]
    path = BAD / name
    with pytest.raises(ZerogError) as info:
        load(path)
    err = info.value
    assert type(err) is cls
    assert str(err) == template.format(f=path, example=EXAMPLE)
    assert "\n" not in str(err)  # one line
    assert err.file == str(path)
    m = re.match(re.escape(str(path)) + r":(\d+)", str(err))
    assert err.line == (int(m.group(1)) if m else None)
    if err.key:  # the message names the key
        assert err.key in str(err)


def test_cli_check_prints_the_corpus_messages_without_traceback():
    """`zerog check` exits 2 with the same message on stderr, one line, and no traceback unless --debug."""
    for name in ("wrong_convention.toml", "leaves_limits_at_3_2_s.toml", "binary_junk.toml", "massless_distal.toml"):
        path = BAD / name
        res = runner.invoke(app, ["check", str(path)])
        expected = CORPUS[name][1].format(f=path, example=EXAMPLE)
        assert res.exit_code == 2, res.output
        assert res.stdout == ""
        assert res.stderr == f"error: {expected}\n"
    res = runner.invoke(app, ["check", str(BAD / "wrong_convention.toml"), "--debug"])
    assert res.exit_code == 2 and "Traceback (most recent call last)" in res.stderr
    assert res.stderr.rstrip().endswith(CORPUS["wrong_convention.toml"][1].format(f=BAD / "wrong_convention.toml"))


def test_cli_check_ok_line():
    res = runner.invoke(app, ["check", "paper"])
    assert res.exit_code == 0, res.output
    assert res.stdout == ("ok: paper — paper arm (3 joints), offload field (δ = -0.5 %, links 2, 3 suspended), "
                          "uniform-acceleration over 20 s, 2001 samples\n")
    for name in builtin_scenarios():
        res = runner.invoke(app, ["check", name, "--no-crosscheck"])
        assert res.exit_code == 0 and res.stdout.startswith(f"ok: {name} — "), res.output


def test_cli_check_missing_file_and_folder(tmp_path):
    res = runner.invoke(app, ["check", str(tmp_path / "papr.toml")])
    assert res.exit_code == 2
    assert res.stderr == (f"error: {tmp_path / 'papr.toml'}: no such file (did you mean the built-in 'paper'?); "
                          f"expected a scenario .toml file or a built-in name ({', '.join(builtin_scenarios())})\n")
    res = runner.invoke(app, ["check", str(tmp_path)])
    assert res.exit_code == 2 and res.stderr == f"error: {tmp_path}: is a folder; expected a scenario .toml file\n"


def test_cli_check_names_a_mujoco_refusal_and_the_way_out(tmp_path):
    f = tmp_path / "puma.toml"
    f.write_text("[arm]\ncatalogue = 'puma560'\n[field]\ntype = 'ground'\n[trajectory]\ntype = 'minimum-jerk'\n"
                 "q0_deg = [0, 0, 0, 0, 0, 0]\nq1_deg = [10, 10, 10, 10, 10, 10]\nduration = 2.0\n")
    res = runner.invoke(app, ["check", str(f)])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"error: {f}: run.crosscheck (on by default): MuJoCo cannot model this scenario: ")
    assert res.stderr.rstrip().endswith("expected an arm MuJoCo accepts, or run.crosscheck = false "
                                        "(or --no-crosscheck) to run without it")
    assert runner.invoke(app, ["check", str(f), "--no-crosscheck"]).exit_code == 0


def test_a_delta_that_reads_as_a_percentage_is_refused_unless_meant(tmp_path):
    """δ = −0.5 typed for −0.5 % is −50 %: refused with the fraction it likely means (issue 19 item 7);
    ``large_unloading_error = true`` says −50 % is meant, and −0.05 (−5 %) is plausible as it is."""
    text = builtin_path("paper").read_text().replace("unloading_error = -0.005", "unloading_error = -0.5")
    f = tmp_path / "half.toml"
    f.write_text(text)
    res = runner.invoke(app, ["check", str(f), "--no-crosscheck"])
    line = text.splitlines().index("unloading_error = -0.5") + 1
    assert res.exit_code == 2
    assert res.stderr == (f"error: {f}:{line}: field.unloading_error = -0.5: expected a fraction within ±0.1 (±10 %) "
                          "(δ is a fraction, not a percentage: -0.5 means -50 %; for -0.5 % write -0.005, or set "
                          "field.large_unloading_error = true if you mean -50 %)\n")
    f.write_text(text.replace("unloading_error = -0.5", "unloading_error = -0.5\nlarge_unloading_error = true"))
    res = runner.invoke(app, ["check", str(f), "--no-crosscheck"])
    assert res.exit_code == 0 and "δ = -50 %" in res.stdout, res.output
    f.write_text(text.replace("unloading_error = -0.5", "unloading_error = -0.05"))
    assert runner.invoke(app, ["check", str(f), "--no-crosscheck"]).exit_code == 0


def test_a_rig_suspensions_delta_follows_the_same_rule(tmp_path):
    text = builtin_path("paper-rig").read_text()
    bad = text.replace("unloading_error = -0.005\n\n[[rig.suspension]]", "unloading_error = -0.3\n\n[[rig.suspension]]")
    assert bad != text
    f = tmp_path / "rig.toml"
    f.write_text(bad)
    res = runner.invoke(app, ["check", str(f), "--no-crosscheck"])
    assert res.exit_code == 2 and "rig.suspension[1].unloading_error = -0.3: expected a fraction within ±0.1" in res.stderr
    assert "rig.suspension[1].large_unloading_error = true" in res.stderr


# ---------------------------------------------------------------------------
# more exact messages, in memory
# ---------------------------------------------------------------------------

ARM = "[arm]\ncatalogue = 'paper'\n"
FIELD = "[field]\ntype = 'offload'\nunloading_error = -0.005\nsuspended_links = [2, 3]\n"
TRAJ = ("[trajectory]\ntype = 'uniform-acceleration'\nq0_deg = [-50, 40, -100]\nqdd_deg_s2 = [0.5, -0.5, 1]\n"
        "duration = 20.0\n")


@pytest.mark.parametrize("text,message", [
    ("name = 'x'\n[arm]\ncatalogue = 'puma'\n",
     'x.toml:3: arm.catalogue = "puma": expected one of "paper", "puma560", "puma560-consistent", "puma560-mdh" or '
     '"ur5" (did you mean "puma560"?)'),
    (ARM + FIELD + TRAJ.replace("20.0", "inf"),
     "x.toml:11: trajectory.duration = inf: expected a number > 0 and ≤ 1000000, in s (the length of the motion in s, "
     "e.g. 20.0)"),
    (ARM + FIELD + TRAJ.replace("-100]", "nan]"),
     "x.toml:9: trajectory.q0_deg[3] = nan: expected a number from -100000 to 100000, in degrees"),
    (ARM + FIELD + TRAJ + "samples = 2001.0\n",
     "x.toml:12: trajectory.samples = 2001.0: expected a whole number ≥ 2 and ≤ 1000001 (write samples = 2001, "
     "without a decimal point)"),
    (ARM + FIELD.replace("offload", "vacuum") + TRAJ,
     'x.toml:4: field.type = "vacuum": expected one of "ground", "offload" or "orbit"'),
    (ARM + FIELD.replace("offload", "zero-g") + TRAJ,
     'x.toml:4: field.type = "zero-g": expected one of "ground", "offload" or "orbit" (did you mean "orbit"?)'),
    (ARM + "convention = 'modified'\n" + FIELD + TRAJ,
     "x.toml:3: arm.convention: applies to [[arm.links]] only: the catalogue arm 'paper' comes with its own "
     "convention; expected no arm.convention here"),
    (ARM + "[arm.parameters]\nm33 = 1\n" + FIELD + TRAJ,
     "x.toml:4: arm.parameters.m33: unknown key (did you mean m3?); expected one of: R1, d3, l1, l2, l3, m1, m2, m3"),
    (ARM + "[arm.parameters]\nl2 = 1e300\n" + FIELD + TRAJ,
     "x.toml:4: arm.parameters.l2 = 1e+300: expected a number > 0 and ≤ 1000, in m"),
    (ARM + FIELD.replace("[2, 3]", "[2, 2]") + TRAJ,
     "x.toml:6: field.suspended_links = [2, 2]: expected a list of distinct link numbers from 1 to 3 "
     "(link 2 is listed twice)"),
    (ARM + FIELD + TRAJ.replace("uniform-acceleration", "cubic"),
     "x.toml:9: trajectory.q0_deg: a cubic trajectory has no q0_deg (only uniform-acceleration, trapezoidal and "
     "minimum-jerk ones do); expected one of: samples, times, type, waypoints, waypoints_deg"),
    (ARM + FIELD + TRAJ.replace("q0_deg = [-50, 40, -100]\n", ""),
     "x.toml:7: trajectory.q0_deg is missing: expected a list of 3 numbers (one per joint), in degrees "
     "(or q0 in rad)"),
    (ARM + FIELD + TRAJ + "[run]\ncompare = ['orbit', 'orbi']\n",
     'x.toml:13: run.compare[2] = "orbi": expected "ground" or "orbit" (did you mean "orbit"?)'),
    (ARM + FIELD + TRAJ + "[run]\ncrosscheck = 'yes'\n",
     'x.toml:13: run.crosscheck = "yes": expected true or false (write crosscheck = true, without quotes)'),
    (ARM + FIELD + TRAJ + "[run]\nmethod = 'newton-euler'\n",
     'x.toml:13: run.method = "newton-euler": expected "lagrange" or "rnea" (did you mean "rnea"?)'),
    (ARM + FIELD.replace("unloading_error = -0.005\n", "") + TRAJ,
     "x.toml:3: field.unloading_error is missing: expected a number > -1 and < 1 (the unloading error δ as a "
     "fraction: -0.005 for -0.5 %)"),
    (ARM, "x.toml: field is missing: expected a [field] table with type = \"orbit\", \"ground\" or \"offload\""),
    (ARM + FIELD + "[trajectory]\ntype = 'trapezoidal'\nq0 = [0, 0, 0]\nq1 = [1, 1, 1]\nv_max = [1, 0, 1]\n"
                   "a_max = [1, 1, 1]\n",
     "x.toml:11: trajectory.v_max[2] = 0: expected a number > 0 and ≤ 1000, in rad/s"),
    ("[arm]\n[[arm.links]]\na = 1\nmass = 1\nwaive = ['triangles']\n",
     'x.toml:5: arm.links[1].waive[1] = "triangles": expected "massless-inertia" or "triangle" '
     '(did you mean "triangle"?)'),
    ("[arm]\n[[arm.links]]\na = 1\nmass = 1\nalpha_deg = 90\nalpha = 1.5\n",
     "x.toml:6: arm.links[1].alpha: is given twice, as alpha and as alpha_deg; expected only one of them"),
    ("a = 1\n[arm\n", "x.toml:2:5: invalid TOML: Expected ']' at the end of a table declaration "
                      "(a bracket [ is not closed)"),
    ("x = [1, 2\n", "x.toml: invalid TOML: Unclosed array at the end of the file (is a bracket or quote not closed?)"),
])
def test_exact_messages(text, message):
    with pytest.raises(ZerogError) as info:
        loads_text(text, file="x.toml")
    assert str(info.value) == message


def test_strings_that_are_code_are_refused_or_kept_as_text(tmp_path):
    """No value of a scenario is evaluated: code in strings is refused where a name or number is
    expected and kept verbatim where text is; nothing runs either way."""
    marker = tmp_path / "pwned"
    payloads = [f"__import__('os').system('touch {marker}')", f"exec(\"open('{marker}', 'w')\")",
                f"sympy.sympify('open(\"{marker}\", \"w\")')", "Symbol('q1')**2 + sin(t)"]
    base = builtin_path("paper").read_text()
    for code in payloads:
        sc = loads_text(base.replace('description = "', f'description = {json.dumps(code)} #'), file="x.toml")
        assert sc.description == code  # plain text
        for old in ('catalogue = "paper"', 'type = "offload"', "unloading_error = -0.005", "duration = 20.0",
                    "samples = 2001", 'method = "rnea"', "crosscheck = true"):
            key = old.split(" = ")[0]
            with pytest.raises(ScenarioError) as info:
                loads_text(base.replace(old, f"{key} = {json.dumps(code)}"), file="x.toml")
            assert key in info.value.key
        try:  # a name with / or : is refused; any other is just a folder name
            assert loads_text(base.replace('name = "paper"', f"name = {json.dumps(code)}"), file="x.toml").name == code
        except ScenarioError as err:
            assert err.key == "name"
    res = runner.invoke(app, ["show", "paper", "--q-deg", f"__import__('os').system('touch {marker}')"])
    assert res.exit_code == 2 and "is not a list of numbers" in res.stderr
    assert not marker.exists()


def test_the_package_never_evaluates_text():
    """No eval, exec, compile, pickle, marshal, sympify or parse_expr in zerog's source (words in
    comments and docstrings do not count): nothing read from a file or a command line can run.

    One module is the exception, and only it: the kernel cache (``dynamics/_cache.py``) runs the modules
    zerog generated, and numba's pickled machine code for them, from bytes whose hash line (over the file's
    name and content), owner and mode it checked first (tests/test_kernel_cache.py: forged, copied,
    foreign-owned and group-writable files are refused). Before, importlib and numba ran the same files
    unchecked, out of this test's sight."""
    banned_calls = {"eval", "exec", "compile", "__import__"}
    banned_names = {"pickle", "cPickle", "dill", "marshal", "shelve", "sympify", "parse_expr"}
    runs_checked_code = {"dynamics/_cache.py"}
    found = []
    for path in sorted(SRC.rglob("*.py")):
        if str(path.relative_to(SRC)) in runs_checked_code:
            continue
        toks = list(tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline))
        for k, tok in enumerate(toks):
            if tok.type != tokenize.NAME:
                continue
            prev = toks[k - 1].string if k else ""
            nxt = toks[k + 1].string if k + 1 < len(toks) else ""
            if tok.string in banned_calls and prev != "." and nxt == "(":
                found.append(f"{path.relative_to(SRC)}:{tok.start[0]}: {tok.string}(")
            elif tok.string in banned_names:
                found.append(f"{path.relative_to(SRC)}:{tok.start[0]}: {tok.string}")
    assert not found, "code from text:\n" + "\n".join(found)


# ---------------------------------------------------------------------------
# line numbers
# ---------------------------------------------------------------------------


def test_key_lines_follow_tables_arrays_and_inline_values():
    text = """\
name = "a # not a comment [x]"   # a comment with [brackets] and = signs
description = '''
multi-line "quoted" text
with [brackets]
'''
[arm]
convention = "standard"
[[arm.links]]
a = 0.5
com = [
  0.1,   # x
  0.0,
  0.0,
]
[arm.links.extra]
deep = 1
[[arm.links]]
inertia = [[1, 0, 0],
           [0, 1, 0],
           [0, 0, 1]]
"quoted.key" = 2
[field]
type = "orbit"
point = { x = 1, y = [2, 3] }
trajectory.type = "cubic"
trajectory.times = [0.0, 1.0]
"""
    assert tomllib.loads(text)  # valid TOML
    lines = key_lines(text)
    assert lines["name"] == 1 and lines["description"] == 2
    assert lines["arm"] == 6 and lines["arm.convention"] == 7
    assert lines["arm.links"] == 8 and lines["arm.links[1]"] == 8 and lines["arm.links[1].a"] == 9
    assert lines["arm.links[1].com"] == 10 and lines["arm.links[1].com[2]"] == 12 and lines["arm.links[1].com[3]"] == 13
    assert lines["arm.links[1].extra"] == 15 and lines["arm.links[1].extra.deep"] == 16
    assert lines["arm.links[2]"] == 17 and lines["arm.links[2].inertia[3]"] == 20
    assert lines["arm.links[2].inertia[3][2]"] == 20 and lines["arm.links[2].quoted.key"] == 21
    assert lines["field.type"] == 23 and lines["field.point.x"] == 24 and lines["field.point.y[2]"] == 24
    assert lines["field.trajectory.type"] == 25 and lines["field.trajectory.times[2]"] == 26


def test_key_lines_never_fail():
    for text in ("", "a = 1", "[x]\n", "k = \"\"\"\n\"\"\"\"\n", "x = [[], [[]]]\n", "t = 1979-05-27 07:32:00Z\n"):
        assert isinstance(key_lines(text), dict)
    assert isinstance(key_lines("x = " + "[" * 3000 + "]" * 3000), dict)  # too deep: partial, no error


def test_deeply_nested_or_huge_files(tmp_path):
    with pytest.raises(ScenarioError, match="x.toml"):
        loads_text("x = " + "[" * 5000 + "]" * 5000, file="x.toml")
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * (5 * 1024 * 1024))
    with pytest.raises(ScenarioError, match=r"big.toml: is 5.2 MB, too large for a scenario"):
        load(big)


# ---------------------------------------------------------------------------
# relative paths and the output folder
# ---------------------------------------------------------------------------


def test_paths_in_a_scenario_are_relative_to_its_file(tmp_path, monkeypatch):
    sub = tmp_path / "studies"
    sub.mkdir()
    f = sub / "s.toml"
    f.write_text(builtin_path("paper").read_text() + 'out = "results/paper"\n')
    monkeypatch.chdir(tmp_path)
    assert load("studies/s.toml").out == Path("studies/results/paper")
    monkeypatch.chdir(sub)
    assert load("s.toml").out == Path("results/paper")
    assert load(f).out == sub / "results" / "paper"


def test_run_refuses_an_unwritable_output_folder_before_computing(tmp_path, monkeypatch):
    import zerog.job as job

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("computed before checking the output folder")

    monkeypatch.setattr(job, "compute", boom)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = runner.invoke(app, ["run", "paper", "--out", str(blocker)])
    assert res.exit_code == 2
    assert res.stderr == (f"error: output folder {blocker} exists and is not a folder; expected a folder, or a path "
                          "that does not exist yet (choose another with --out DIR)\n")
    res = runner.invoke(app, ["run", "paper", "--out", str(blocker / "sub")])
    assert res.exit_code == 2
    assert res.stderr == (f"error: output folder {blocker / 'sub'} cannot be created: {blocker} is a file, not a "
                          "folder (choose another with --out DIR)\n")
    res = runner.invoke(app, ["run", str(BAD / "unknown_key.toml"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.stderr.startswith("error: ") and not (tmp_path / "o").exists()


def test_atomic_writes(tmp_path):
    from zerog.report import files

    target = tmp_path / "a" / "b.txt"
    with files.journal() as done:
        files.write_text(target, "one")
        files.write_text(target, "two")
    assert target.read_text() == "two" and done == [target, target]
    assert (target.stat().st_mode & 0o777) == files._new_file_mode()  # 0666 less the umask, not mkstemp's 0600
    os.chmod(target, 0o640)
    files.write_text(target, "three")
    assert (target.stat().st_mode & 0o777) == 0o640  # a replaced file keeps its permissions
    (tmp_path / "d.txt").mkdir()  # a folder where the file should go: refused before anything is written
    with pytest.raises(OutputError, match="d.txt exists and is a folder; expected a regular file"):
        files.write_text(tmp_path / "d.txt", "x")
    assert not list(tmp_path.rglob("*.part"))
    with pytest.raises(OutputError, match="cannot create the folder"):
        files.write_text(target / "c.txt", "x")


def test_a_signal_during_a_write_waits_until_the_file_is_in_place(tmp_path, monkeypatch):
    """SIGTERM in the middle of writing a file is held back until the file is whole and in place."""
    import signal

    from zerog.report import files

    class Stop(Exception):
        pass

    def handler(signum, frame):
        raise Stop

    real_fsync = os.fsync

    def fsync_and_signal(fd):
        real_fsync(fd)
        os.kill(os.getpid(), signal.SIGTERM)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        monkeypatch.setattr(files.os, "fsync", fsync_and_signal)
        target = tmp_path / "x.bin"
        with pytest.raises(Stop):
            files.write_bytes(target, b"payload" * 1000)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert target.read_bytes() == b"payload" * 1000
    assert not list(tmp_path.glob("*.part")) and not list(tmp_path.glob(".*.part"))


# ---------------------------------------------------------------------------
# the fuzzer
# ---------------------------------------------------------------------------

EXTRA_SEEDS = {
    "links": """
name = "two-link"
description = "a planar arm given link by link, modified D-H"
[arm]
convention = "modified"
name = "planar"
[[arm.links]]
a = 0.0
alpha_deg = 0.0
mass = 2.0
com = [0.2, 0.0, 0.0]
inertia = [0.01, 0.02, 0.02]
limits_deg = [-170.0, 170.0]
[[arm.links]]
a = 0.4
alpha = 0.0
mass = 1.0
com = [0.15, 0.0, 0.0]
inertia = [[0.005, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]
limits = [-2.5, 2.5]
[field]
type = "ground"
g = 9.81
[trajectory]
type = "quintic"
times = [0.0, 1.0, 2.0]
waypoints_deg = [[0.0, 0.0], [20.0, -10.0], [40.0, 10.0]]
samples = 201
[run]
method = "rnea"
compare = ["orbit"]
crosscheck = false
""",
    "prismatic": """
[arm]
[[arm.links]]
joint = "prismatic"
theta = 0.0
mass = 3.0
limits = [0.0, 1.0]
waive = ["triangle"]
[[arm.links]]
a = 0.3
mass = 1.0
[field]
type = "offload"
unloading_error = 0.01
added_mass = [0.0, 1.0]
suspended_links = [2]
added_mass_model = "vertical"
[trajectory]
type = "trapezoidal"
q0 = [0.1, 0.0]
q1 = [0.5, 1.0]
v_max_deg_s = [0.5, 30.0]
a_max = [1.0, 2.0]
samples = 101
[run]
crosscheck = false
""",
    "orbit": """
[arm]
catalogue = "ur5"
[field]
type = "orbit"
[trajectory]
type = "minimum-jerk"
q0 = [0, -1, 1, 0, 1, 0]
q1_deg = [10, -50, 60, 10, 50, 10]
duration = 3
samples = 101
""",
}

SEEDS = {name: builtin_path(name).read_text(encoding="utf-8") for name in builtin_scenarios()} | EXTRA_SEEDS
SEED_DATA = {name: tomllib.loads(text) for name, text in SEEDS.items()}


def test_the_seeds_load():
    for name, text in SEEDS.items():
        assert describe(loads_text(text, file=f"{name}.toml"))


# -- a small TOML writer (the standard library reads TOML but does not write it) --

def _tkey(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _tval(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_tval(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_tkey(k)} = {_tval(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)  # pragma: no cover


def _aot(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dump_toml(d: dict, prefix: tuple = ()) -> str:
    out = [f"{_tkey(k)} = {_tval(v)}" for k, v in d.items() if not isinstance(v, dict) and not _aot(v)]
    for k, v in d.items():
        path = ".".join(_tkey(p) for p in prefix + (k,))
        if isinstance(v, dict):
            out.append(f"[{path}]")
            out.append(dump_toml(v, prefix + (k,)))
        elif _aot(v):
            for item in v:
                out.append(f"[[{path}]]")
                out.append(dump_toml(item, prefix + (k,)))
    return "\n".join(x for x in out if x) + "\n"


def test_the_writer_round_trips():
    for data in SEED_DATA.values():
        assert tomllib.loads(dump_toml(data)) == data


# -- mutations --

def _paths(node, prefix=()):
    """Every key and element under ``node``, as tuples of keys (str) and list indices (int)."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        p = prefix + (k,)
        yield p
        if isinstance(v, (dict, list)):
            yield from _paths(v, p)


def _dotted(path) -> str:
    s = ""
    for k in path:
        s = s + f"[{k + 1}]" if isinstance(k, int) else (f"{s}.{k}" if s else k)
    return s


def _get(data, path):
    for k in path:
        data = data[k]
    return data


def _related(a: str, b: str) -> bool:
    """One key names the other or a table (or list) that holds it."""
    def within(x, y):
        return x == y or x.startswith(y + ".") or x.startswith(y + "[")
    return within(a, b) or within(b, a)


def _ancestors(key: str):
    """``arm.links[2].limits[1]`` -> itself, ``arm.links[2].limits``, ``arm.links[2]``, ``arm.links`` (not ``arm``)."""
    while "." in key or "[" in key:
        yield key
        key = key[: key.rindex("[")] if key.endswith("]") else key.rsplit(".", 1)[0]


def names_the_key(err, mutated: list[str]) -> bool:
    """The error is about a mutated key, a table holding it, or (a consistency error) names it in its text."""
    msg = str(err)
    return any(_related(err.key, m) or any(a in msg for a in _ancestors(m)) for m in mutated)


OPS = ["nan", "inf", "-inf", "negative", "zero", "huge", "number", "wrong-type", "empty-table", "empty-list",
       "remove", "unknown-key"]
WRONG_TYPES = ["text", "1.5 kg", True, [1, 2], {"x": 1}, "__import__('os').system('true')", 7, 0.5]


@st.composite
def mutants(draw):
    name = draw(st.sampled_from(sorted(SEED_DATA)))
    data = copy.deepcopy(SEED_DATA[name])
    done = []
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(data))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(OPS))
        parent = _get(data, path[:-1])
        leaf = path[-1]
        old = parent[leaf]
        if op == "unknown-key":
            table_path = path if isinstance(old, dict) else path[:-1]
            table = _get(data, table_path)
            if not isinstance(table, dict):
                continue
            near = [k + "s" for k in table] + [k.upper() for k in table] + [k[:-1] for k in table if len(k) > 1]
            new = draw(st.one_of(st.sampled_from(near or ["x"]), st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True)))
            if new in table:
                continue
            table[new] = draw(st.sampled_from([1.0, "x", [1], {}]))
            done.append(_dotted(table_path + (new,)))
            continue
        if op == "remove":
            del parent[leaf]
        else:
            num = old if isinstance(old, (int, float)) and not isinstance(old, bool) else 1.0
            parent[leaf] = {
                "nan": math.nan, "inf": math.inf, "-inf": -math.inf,
                "negative": -abs(num) if num else -1.0, "zero": 0 if isinstance(num, int) else 0.0,
                "huge": 10 ** 18 if isinstance(num, int) else 1e300,
                "number": draw(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                         st.integers(-(2 ** 63), 2 ** 63 - 1))),
                "wrong-type": draw(st.sampled_from(WRONG_TYPES)),
                "empty-table": {}, "empty-list": [],
            }[op]
        done.append(_dotted(path))
    return name, data, done


DOCUMENTED = (ScenarioError, SingularMassMatrixError)


def _check_mutant(name: str, data: dict, mutated: list[str]) -> None:
    text = dump_toml(data)
    try:
        sc = loads_text(text, file=f"{name}.toml")
    except DOCUMENTED as err:
        msg = str(err)
        assert err.file == f"{name}.toml" and msg.startswith(f"{name}.toml")
        assert err.key, msg
        assert err.key in msg, msg
        assert names_the_key(err, mutated), (mutated, msg)
        assert "\n" not in msg and len(msg) < 600, msg
        if err.line is not None:
            lines = text.splitlines()
            assert 1 <= err.line <= len(lines), msg
            words = {p for p in re.split(r"[.\[\]]+", err.key) if p and not p.isdigit()}
            assert any(w in lines[err.line - 1] for w in words), (msg, lines[err.line - 1])
        return
    assert describe(sc)


@settings(max_examples=1000, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutants())
def test_fuzz_mutated_scenarios_load_or_name_the_key(case):
    name, data, mutated = case
    _check_mutant(name, data, mutated)


def test_every_single_mutation_of_the_paper_scenario():
    """Exhaustively: each key and element of paper.toml, each mutation (≈ 500 cases)."""
    count = 0
    base = SEED_DATA["paper"]
    for path in list(_paths(base)):
        for op, value in [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("negative", -1.0),
                          ("zero", 0), ("huge", 1e300), ("text", "text"), ("list", [1, 2]), ("table", {}),
                          ("bool", True), ("remove", None)]:
            data = copy.deepcopy(base)
            parent = _get(data, path[:-1])
            if op == "remove":
                del parent[path[-1]]
            else:
                parent[path[-1]] = value
            _check_mutant("paper", data, [_dotted(path)])
            count += 1
    assert count >= 400


# ---------------------------------------------------------------------------
# from_data: an already-parsed scenario, the same checks and messages
# ---------------------------------------------------------------------------


def test_from_data_equals_loads_text_and_keeps_its_messages():
    """from_data on tomllib's dict gives the scenario loads_text gives, and the same message for a bad value."""
    from zerog.scenario import from_data

    text = builtin_path("paper").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    a, b = loads_text(text, file="p.toml"), from_data(data, file="p.toml")
    assert (a.arm.n, a.field, a.method, a.compare, a.crosscheck) == (b.arm.n, b.field, b.method, b.compare, b.crosscheck)
    assert (a.t == b.t).all()
    bad = copy.deepcopy(data)
    bad["field"]["unloading_error"] = 1.5
    with pytest.raises(ScenarioError) as e1:
        loads_text(text.replace("unloading_error = -0.005", "unloading_error = 1.5"), file="p.toml")
    with pytest.raises(ScenarioError) as e2:
        from_data(bad, file="p.toml", lines=key_lines(text))
    assert str(e1.value) == str(e2.value)
    assert str(e2.value).startswith("p.toml:")  # the line is there when lines are given
    with pytest.raises(ScenarioError) as e3:
        from_data(bad, file="p.toml")
    assert str(e3.value).startswith("p.toml: field.unloading_error = 1.5: expected a number > -1 and < 1")
    assert data["field"]["unloading_error"] == -0.005  # the caller's dict is not modified


def test_from_data_accepts_numpy_scalars_and_tuples_and_refuses_other_objects():
    import numpy as np

    from zerog.scenario import from_data

    data = tomllib.loads(builtin_path("paper").read_text(encoding="utf-8"))
    data["field"]["unloading_error"] = np.float64(-0.01)
    data["trajectory"]["samples"] = np.int64(101)
    data["trajectory"]["q0_deg"] = (-50.0, 40.0, -100.0)
    sc = from_data(data)
    assert sc.field.unloading_error == -0.01 and sc.t.size == 101
    data["field"]["unloading_error"] = object()
    with pytest.raises(ScenarioError, match=r"^<data>: field.unloading_error = object: expected a TOML value"):
        from_data(data)
    with pytest.raises(ScenarioError, match="expected a table of scenario keys"):
        from_data([1, 2])


# ---------------------------------------------------------------------------
# bounded input (issue #10 items 5 and 7)
# ---------------------------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")
def test_a_fifo_is_refused_without_hanging(tmp_path):
    """A named pipe nobody writes to would block a plain read forever: `zerog check` exits 2 at once."""
    import subprocess
    import sys

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError) as e:
        load(fifo)
    assert str(e.value) == f"{fifo}: is a named pipe (FIFO), not a regular file; expected a scenario .toml file"
    res = subprocess.run([sys.executable, "-m", "zerog.cli", "check", str(fifo)], capture_output=True, text=True,
                         timeout=HANG_S, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("error: ") and "named pipe" in res.stderr and "Traceback" not in res.stderr


def test_a_device_is_refused_unread(tmp_path):
    """The zero device reports size 0 and never ends: it is refused as a device, through a symlink too."""
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero here")
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    for p in (Path("/dev/zero"), link):
        with pytest.raises(ScenarioError, match=r": is a character device, not a regular file; expected a scenario"):
            load(p)
    with pytest.raises(ScenarioError, match=r"is a folder; expected a scenario .toml file"):
        load(tmp_path)


def test_the_read_is_bounded_whatever_size_is_reported(tmp_path, monkeypatch):
    """A file that grows past the cap after its size was taken is still read at most cap + 1 bytes."""
    import importlib

    load_mod = importlib.import_module("zerog.scenario.loading")

    f = tmp_path / "grow.toml"
    f.write_bytes(b"# " + b"x" * 5000)
    monkeypatch.setattr(load_mod, "MAX_FILE_BYTES", 1000)
    with pytest.raises(ScenarioError, match=r"grow.toml: is 0.0 MB, too large|grow.toml: holds more than"):
        load(f)
    real_stat = os.stat

    class Small:  # the size a growing file reported a moment earlier
        def __init__(self, st):
            self.st_mode, self.st_size = st.st_mode, 10

    monkeypatch.setattr(load_mod.os, "stat", lambda p: Small(real_stat(p)))
    with pytest.raises(ScenarioError) as e:
        load(f)
    assert str(e.value) == f"{f}: holds more than 0 MB, too large for a scenario; expected a TOML file of at most 0 MB"


def test_the_structure_is_bounded_before_parsing():
    """50,000 dotted parts in 100 KB made tomllib take 5.9 GB; the bounds refuse it with a line number, cheaply."""
    import tracemalloc

    from zerog.scenario.text import MAX_KEY_PARTS, MAX_LINE_CHARS, MAX_NESTING

    key = ".".join(["a"] * 50_000)  # ~100 KB
    tracemalloc.start()
    with pytest.raises(ScenarioError) as e:
        loads_text(f"name = 'x'\n{key} = 1\n", file="k.toml")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert str(e.value) == (f"k.toml:2: a line of {len(key) + 4} characters; expected lines of at most "
                            f"{MAX_LINE_CHARS} characters (a scenario needs far fewer)")
    assert peak < 20e6, peak  # a few copies of the text, not gigabytes
    with pytest.raises(ScenarioError) as e:
        loads_text("[arm]\ncatalogue = 'paper'\n" + ".".join(["a"] * 40) + " = 1\n", file="k.toml")
    assert str(e.value) == (f"k.toml:3: a dotted key of more than {MAX_KEY_PARTS} parts; expected keys of at most "
                            f"{MAX_KEY_PARTS} parts (a scenario's have at most 4, e.g. rig.rotation.bandwidth_hz)")
    assert e.value.line == 3
    with pytest.raises(ScenarioError, match=rf"^k.toml:2: brackets nested more than {MAX_NESTING} deep"):
        loads_text("name = 'x'\nx = " + "[" * 40 + "]" * 40, file="k.toml")
    # what the bounds allow still parses: dots in strings, comments, numbers and dates are not key parts
    ok = ('description = "' + "." * 100 + '"  # ' + "." * 100 + "\n" + "t = 1979-05-27T07:32:00.999\n"
          + "x = [" + ", ".join(["1.5"] * 1000) + "]\nm = '''\n" + "a.b." * 100 + "\n'''\n")
    with pytest.raises(ScenarioError, match=r"^k.toml:2: t: unknown key"):
        loads_text(ok, file="k.toml")


# ---------------------------------------------------------------------------
# NaN, inf and negative numbers: refused on every physical key, except where reviewed as legal
# ---------------------------------------------------------------------------

#: More seeds, so that every numeric key the schema declares appears in some seed (checked below).
FUZZ_SEEDS = {
    "rig-beams": """
[arm]
catalogue = "paper"
[field]
type = "offload"
[trajectory]
type = "uniform-acceleration"
q0 = [-0.8, 0.7, -1.7]
qd0 = [0.01, 0.0, -0.01]
qdd = [0.008, -0.008, 0.017]
duration = 2.0
samples = 21
[run]
crosscheck = false
[rig]
boom_height = 3.0
[rig.rotation]
v_max = 0.5
a_max = 1.0
[rig.measurement]
rate_hz = 50.0
noise_rad = 1e-5
[[rig.suspension]]
link = 2
unloader = "balance-beam"
counterweight = 5.0
cable_arm = 0.5
weight_arm = 0.3
beam_inertia = 0.1
point = [-0.5, 0.0, 0.0]
[[rig.suspension]]
link = 3
unloader = "constant-force"
force = 19.5
lateral_offset = 0.01
""",
    "links-trapezoidal": """
[arm]
[[arm.links]]
a = 0.4
d = 0.1
theta_deg = 10.0
mass = 2.0
com = [-0.2, 0.0, 0.0]
[[arm.links]]
a = 0.3
mass = 1.0
com = [-0.15, 0.0, 0.0]
viscous = 0.2
coulomb = 0.1
torque_offset = -0.05
velocity_limit = 2.0
acceleration_limit = 5.0
[field]
type = "ground"
[trajectory]
type = "trapezoidal"
q0 = [0.0, 0.1]
q1 = [0.5, -0.4]
v_max = [0.5, 0.8]
a_max_deg_s2 = [60.0, 90.0]
samples = 51
[run]
crosscheck = false
""",
    "quintic-rad": """
[arm]
catalogue = "paper"
[field]
type = "orbit"
[trajectory]
type = "quintic"
times = [0.0, 1.0, 2.5]
waypoints = [[0.0, 0.2, -0.5], [0.3, 0.4, -0.2], [0.5, 0.1, 0.3]]
samples = 51
""",
    "uniform-deg": """
[arm]
catalogue = "paper"
viscous = [0.1, 0.2, 0.3]
coulomb = [0.05, 0.0, 0.1]
torque_offset = [0.01, -0.02, 0.0]
velocity_limit = [1.0, 1.0, 2.0]
acceleration_limit = [2.0, 2.0, 4.0]
[field]
type = "orbit"
[trajectory]
type = "uniform-acceleration"
q0_deg = [0.0, 10.0, -20.0]
qd0_deg_s = [1.0, -1.0, 2.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 2.0
samples = 21
""",
    "engine": """
[arm]
catalogue = "paper"
[field]
type = "offload"
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 1.0
samples = 11
[run]
crosscheck = false
[engine]
type = "batched"
dt = 0.001
tolerance = 1e-6
[rig]
boom_height = 3.0
[[rig.suspension]]
link = 2
unloader = "balance-beam"
reflected_mass = 3.0
unloading_error = -0.005
""",
    "target-number": """
[arm]
catalogue = "paper"
[target]
gravity = 2.5
[field]
type = "offload"
g = 9.81
unloading_error = -0.005
[trajectory]
type = "uniform-acceleration"
q0_deg = [0.0, 10.0, -20.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 2.0
samples = 21
""",
}

#: Reviewed: the keys (generic form, list elements as []) where a negative number is a legal value.
#: Signed quantities only: D-H lengths, offsets and angles, centres of mass and suspension points,
#: lower joint limits, unloading errors (δ < 0 under-unloads), postures, rates, accelerations and times.
NEGATIVE_IS_LEGAL = frozenset({
    "arm.parameters.d3",
    "arm.links[].a", "arm.links[].d", "arm.links[].alpha", "arm.links[].alpha_deg", "arm.links[].theta",
    "arm.links[].theta_deg", "arm.links[].com[]", "arm.links[].limits[]", "arm.links[].limits_deg[]",
    "field.unloading_error", "rig.suspension[].unloading_error",
    "rig.suspension[].point[]", "rig.suspension[].lateral_offset",
    "trajectory.q0[]", "trajectory.q0_deg[]", "trajectory.q1[]", "trajectory.q1_deg[]",
    "trajectory.qd0[]", "trajectory.qd0_deg_s[]", "trajectory.qdd[]", "trajectory.qdd_deg_s2[]",
    "trajectory.times[]", "trajectory.waypoints[][]", "trajectory.waypoints_deg[][]",
    "arm.links[].torque_offset", "arm.torque_offset[]",
    "orbit.com[]", "orbit.mount[]", "orbit.mount_rpy_deg[]",
})
#: Reviewed: the keys where NaN or ±inf is a legal value. None: an unbounded joint leaves its limits out.
NONFINITE_IS_LEGAL = frozenset()

ALL_SEEDS = SEED_DATA | {name: tomllib.loads(text) for name, text in FUZZ_SEEDS.items()}


def _generic(path) -> str:
    """('arm', 'links', 1, 'com', 0) -> 'arm.links[].com[]'."""
    s = ""
    for k in path:
        s = s + "[]" if isinstance(k, int) else (f"{s}.{k}" if s else k)
    return s


def _numeric_leaves():
    for name, data in ALL_SEEDS.items():
        for path in _paths(data):
            v = _get(data, path)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                yield name, data, path, v


def _declared_numeric_keys() -> set[str]:
    from zerog.scenario import schema

    keys = set()
    for table, models in schema.tables().items():
        for variant, model in models.items():
            for field_name in model.model_fields:
                key = f"{table}.{field_name}" if table else field_name
                sp = schema.spec(key, variant)
                if sp.type in ("number", "integer") or (sp.type in ("list", "text or list") and sp.item is not None):
                    keys.add(key)
    return keys


def test_the_seeds_cover_every_numeric_key_and_the_reviewed_lists_are_current():
    """Every numeric key the schema declares has a value in some seed (so the test below mutates it), and
    every key of the reviewed lists exists there too (no stale entry)."""
    seen = {_generic(path) for _, _, path, _ in _numeric_leaves()}
    declared_form = {re.sub(r"(\[\])+$", "", k) for k in seen}  # 'arm.links[].com[]' -> 'arm.links[].com'
    assert _declared_numeric_keys() <= declared_form, sorted(_declared_numeric_keys() - declared_form)
    assert NEGATIVE_IS_LEGAL <= seen, sorted(NEGATIVE_IS_LEGAL - seen)
    assert NONFINITE_IS_LEGAL <= seen
    for name, text in FUZZ_SEEDS.items():
        assert describe(loads_text(text, file=f"{name}.toml"))


def test_nan_inf_and_negative_numbers_are_refused_naming_the_key():
    """Each numeric value of every seed replaced, one at a time, by NaN, +inf, −inf and a negative number
    (−|x|, or −1 for 0): unless the key is on a reviewed list above, the scenario must be refused with a
    documented error naming that key — a removed validator fails here instead of loading silently."""
    count = 0
    for name, data, path, v in _numeric_leaves():
        key = _generic(path)
        for op, new in (("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("negative", -abs(v) or -1.0)):
            mutant = copy.deepcopy(data)
            _get(mutant, path[:-1])[path[-1]] = new
            legal = key in (NEGATIVE_IS_LEGAL if op == "negative" else NONFINITE_IS_LEGAL)
            if legal:
                _check_mutant(name, mutant, [_dotted(path)])  # loads, or a documented error naming the key
                continue
            with pytest.raises(DOCUMENTED) as info:
                loads_text(dump_toml(mutant), file=f"{name}.toml")
            assert names_the_key(info.value, [_dotted(path)]), (name, key, op, str(info.value))
            count += 1
    assert count > 450
