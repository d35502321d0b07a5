"""Every scenario key declared once (zerog.scenario.schema): the reader's bounds, the reference page and the
JSON Schema all come from it; the rig's keys are bounded and cross-checked; with a [rig] the field is the rig's.

Reference values: the bounds and messages are stated here by hand (what a user must read); the derived field is
compared with Rig.field (the rig engineer's derivation, tested against its own hand derivation in test_rig_field).
"""

from __future__ import annotations

import copy
import json
import re
import tomllib
from pathlib import Path

import pytest

import zerog
from zerog.errors import ScenarioError
from zerog.scenario import builtin_path, from_data, key_lines, load, loads_text
from zerog.scenario import docs, schema
from helpers import HANG_S

ROOT = Path(__file__).resolve().parents[1]
RIG_TEXT = builtin_path("paper-rig").read_text(encoding="utf-8")
PAPER_TEXT = builtin_path("paper").read_text(encoding="utf-8")


#: Declared keys whose value is a table of the user's own keys (dict[str, str]): leaves, not tables of declared keys.
FREE_FORM = {"pedigree", "log.columns"}


def _leaves(d, prefix=""):
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and key not in FREE_FORM:
            yield from _leaves(v, key)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for x in v:
                yield from _leaves(x, key + "[]")
        else:
            yield key


# ---------------------------------------------------------------------------
# the files generated from the declaration are up to date
# ---------------------------------------------------------------------------


def test_reference_page_and_json_schema_match_the_declaration():
    """docs/ holds what `python -m zerog.scenario.docs` writes now (regenerate it after changing schema.py)."""
    assert (ROOT / "docs" / "scenario-reference.md").read_text(encoding="utf-8") == docs.reference()
    assert (ROOT / "docs" / "scenario.schema.json").read_text(encoding="utf-8") == docs.schema_text()
    assert docs.main(["--check", str(ROOT / "docs")]) == 0


def test_reference_page_lists_every_declared_key_with_its_unit_and_bounds():
    page = docs.reference()
    for path, variants in schema.tables().items():
        for variant, model in variants.items():
            for name in model.model_fields:
                assert f"| `{name}` |" in page, name
    assert "| `boom_height` | number | m | > 0, ≤ 100 | `3` |" in page
    assert '`[trajectory]` with `type = "cubic"`' in page and "`[[rig.suspension]]`" in page
    assert "| `unloading_error` | number |  | > -1, < 1 | **required** |" in page
    assert "One ground test, one field." in page  # the rule for [field] beside [rig]


def test_json_schema_is_draft7_with_resolvable_refs_and_declared_bounds():
    s = json.loads(docs.schema_text())
    assert s["$schema"] == "http://json-schema.org/draft-07/schema#"
    refs = re.findall(r'"\$ref": "#/definitions/([^"]+)"', docs.schema_text())
    assert refs and all(r in s["definitions"] for r in refs)
    susp = s["definitions"]["SuspensionTable"]["properties"]
    assert susp["reflected_mass"]["exclusiveMinimum"] == 0 and susp["reflected_mass"]["maximum"] == 1e6
    assert s["definitions"]["SuspensionTable"]["additionalProperties"] is False
    # the field and the trajectory are chosen by their type
    assert set(s["properties"]["field"]["discriminator"]["mapping"]) == {"orbit", "ground", "offload"}


@pytest.mark.parametrize("name", ["paper", "paper-rig"])
def test_shipped_scenarios_use_declared_keys_only_and_the_declaration_accepts_them(name):
    data = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
    variants = {"field": data["field"]["type"], "trajectory": data["trajectory"]["type"]}
    for key in _leaves(data):
        schema.spec(key, variants.get(key.split(".")[0], ""))  # KeyError if undeclared
    schema.ScenarioFile.model_validate(data)  # the pydantic models take the shipped files as they are


def test_the_reader_takes_its_bounds_and_keys_from_the_declaration():
    """A bad value's expectation is the declared range; an unknown key lists the declared keys."""
    data = tomllib.loads(RIG_TEXT)
    data["rig"]["rotation"]["damping"] = 1e308
    with pytest.raises(ScenarioError) as e:
        from_data(data)
    s = schema.spec("rig.rotation.damping")
    assert (s.lo, s.lo_open, s.hi) == (0, True, 100)
    assert str(e.value) == "<data>: rig.rotation.damping = 1e+308: expected a number > 0 and ≤ 100"
    data = tomllib.loads(RIG_TEXT)
    data["rig"]["suspension"][0]["hook_mas"] = 0.1
    with pytest.raises(ScenarioError) as e:
        from_data(data)
    listing = ", ".join(sorted(schema.allowed("rig.suspension[]")))
    assert str(e.value) == (f"<data>: rig.suspension[1].hook_mas: unknown key (did you mean hook_mass?); expected one "
                            f"of: {listing}")


def test_zerog_help_does_not_import_pydantic():
    import subprocess
    import sys

    code = ("import sys; from typer.testing import CliRunner; from zerog.cli import app; "
            "CliRunner().invoke(app, ['--help']); print('pydantic' in sys.modules, 'zerog.scenario.schema' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_S, check=True)
    assert out.stdout.split()[-1] == "False"


# ---------------------------------------------------------------------------
# [rig]: bounds and cross-checks (issue #10 items 8 and 12)
# ---------------------------------------------------------------------------


def _rig_error(edit, text=RIG_TEXT) -> ScenarioError:
    data = tomllib.loads(text)
    edit(data)
    with pytest.raises(ScenarioError) as e:
        from_data(data, file="r.toml", lines=key_lines(text))
    assert "\n" not in str(e.value) and str(e.value).count("r.toml") == 1  # one line, one file:line prefix
    return e.value


def test_rig_values_that_overflowed_are_reported_as_themselves():
    def s(**kw):
        return lambda d: d["rig"]["suspension"][0].update(kw)

    assert str(_rig_error(s(reflected_mass=1e308))) == (
        "r.toml:64: rig.suspension[1].reflected_mass = 1e+308: expected a number > 0 and ≤ 1000000, in kg")
    assert str(_rig_error(s(hook_mass=1e308))) == (
        "r.toml:63: rig.suspension[1].hook_mass = 1e+308: expected a number ≥ 0 and ≤ 1000000, in kg")
    e = _rig_error(lambda d: d["rig"]["linear"].update(damping=1e308))
    assert str(e) == "r.toml:50: rig.linear.damping = 1e+308: expected a number > 0 and ≤ 100"


def test_rig_seed_and_duplicate_link_messages():
    e = _rig_error(lambda d: d["rig"]["measurement"].update(seed=-1))
    assert str(e) == "r.toml:58: rig.measurement.seed = -1: expected a whole number ≥ 0 and ≤ 9223372036854775807"
    e = _rig_error(lambda d: d["rig"]["suspension"][1].update(link=2))
    assert str(e) == ("r.toml:68: rig.suspension[2].link = 2: expected each link hung by one cable at most "
                      "(rig.suspension[1] hangs link 2 already)")
    assert e.key == "rig.suspension[2].link"


def test_boom_must_stay_above_every_suspension_point_along_the_motion():
    """boom_height = 0.01 put the pulleys below the points (pushing cables, 180° angles): refused by check.

    Hand check: the paper arm's link 2 centre of mass is l1 + (l2/2)·sin(q2) high, 0.5 + 0.5·sin(40°) = 0.82 m at
    the start, above pulleys at 0.01 m.
    """
    e = _rig_error(lambda d: d["rig"].update(boom_height=0.01))
    m = re.fullmatch(r"r\.toml:40: rig\.boom_height = 0\.01: expected the carriage pulleys above every suspension "
                     r"point along the motion: the point of link (\d) \(rig\.suspension\[\d\]\) reaches ([\d.]+) m at "
                     r"t = ([\d.]+) s, the pulleys are at 0\.01 m \(raise the boom\)", str(e))
    assert m, str(e)
    assert float(m.group(2)) >= 0.82 - 1e-3
    assert str(_rig_error(lambda d: d["rig"].update(boom_height=1e308))).startswith(
        "r.toml:40: rig.boom_height = 1e+308: expected a number > 0 and ≤ 100, in m")


def test_a_cable_that_would_go_slack_is_refused():
    """A balance beam pulls with T = T_s − M_r·z̈: a point accelerating up faster than T_s/M_r slackens the cable.

    Hand estimate: link 2's centre of mass sits 0.5 m from joint 2; q̈2 = 5000°/s² = 87 rad/s² accelerates it at
    ~44 m/s² along its circle, far above T_s/M_r ≈ (0.995·3.1·9.81)/3 ≈ 10 m/s² when the motion points up.
    A constant-force unloader of 0 N does not pull at all.
    """
    def fast(d):
        d["trajectory"].update(qdd_deg_s2=[0.0, 5000.0, 0.0], duration=0.2)

    e = _rig_error(fast)
    assert str(e).startswith("r.toml:60: rig.suspension[1]: the cable of link 2 goes slack: its tension")
    assert "expected a tension > 0 along the motion" in str(e)

    def zero(d):
        d["rig"]["suspension"][0] = {"link": 2, "unloader": "constant-force", "force": 0.0}

    assert str(_rig_error(zero)).startswith("r.toml:60: rig.suspension[1]: the unloader of link 2 carries 0 N")


# ---------------------------------------------------------------------------
# one ground test, one field (issue #9 deliver 1, the scenario side)
# ---------------------------------------------------------------------------


def test_a_rig_scenario_has_the_rigs_field():
    sc = load("paper-rig")
    expected = sc.rig.field(sc.arm, 9.81)
    assert sc.field == expected
    assert sc.field.suspended == (1, 2)
    assert sc.field.unloading_error == pytest.approx(-0.005, abs=1e-12)
    text = zerog.scenario.describe(sc)
    assert ("offload field derived from the rig (link 2: δ = -0.5 %, hook 0.1 kg, reflected mass 3 kg; link 3: "
            "δ = -0.5 %, hook 0.1 kg, reflected mass 2 kg)") in text
    # without a [field] table, the same field
    no_field = RIG_TEXT[: RIG_TEXT.index("[field]")] + RIG_TEXT[RIG_TEXT.index("[trajectory]"):]
    assert loads_text(no_field).field == expected


def test_a_field_that_disagrees_with_the_rig_names_both_keys_and_values():
    text = RIG_TEXT.replace("unloading_error = -0.005     #", "unloading_error = -0.01     #")
    with pytest.raises(ScenarioError) as e:
        loads_text(text, file="r.toml")
    assert str(e.value) == (
        "r.toml:26: field.unloading_error = -0.01: expected what the rig derives, δ = -0.005 for link 2 "
        "(rig.suspension[1].unloading_error = -0.005); with a [rig] the field comes from the rig: leave "
        "field.unloading_error out or make the two agree (the unloading error δ as a fraction: -0.005 for -0.5 %)")
    text = RIG_TEXT.replace("suspended_links = [2, 3]", "suspended_links = [2]")
    with pytest.raises(ScenarioError, match=r"field.suspended_links = \[2\]: expected what the rig derives, links "
                                            r"\[2, 3\] \(rig.suspension\[\].link = 2, 3\)"):
        loads_text(text, file="r.toml")
    text = RIG_TEXT.replace('type = "offload"\n', 'type = "offload"\nadded_mass = "match"\nadded_mass_model = "vertical"\n', 1)
    with pytest.raises(ScenarioError, match=r"field.added_mass = \"match\": expected what the rig derives, hook masses "
                                            r"\[0, 0.1, 0.1\] kg moving with the links and reflected masses \[0, 3, 2\]"):
        loads_text(text, file="r.toml")
    text = RIG_TEXT.replace('type = "offload"\n', 'type = "orbit"\n', 1)
    with pytest.raises(ScenarioError, match=r'field.type = "orbit": expected "offload"'):
        loads_text(text, file="r.toml")


# ---------------------------------------------------------------------------
# item 12: values that reached an internal error or blamed the wrong key
# ---------------------------------------------------------------------------


def test_a_mass_below_mujocos_minimum_is_reported_by_check(tmp_path):
    """m2 = 1e-300 loads (the mass matrix is fine: joint 2 moves link 3) but MuJoCo refuses bodies below its
    mjMINVAL (1e-15): `zerog check` says so at the key, exit 2, not an internal error."""
    from typer.testing import CliRunner

    from zerog.cli import app

    p = tmp_path / "m.toml"
    p.write_text(PAPER_TEXT.replace("m2 = 3.0", "m2 = 1e-300"), encoding="utf-8")
    line = PAPER_TEXT.splitlines().index("m2 = 3.0") + 1
    res = CliRunner().invoke(app, ["check", str(p)])
    assert res.exit_code == 2, res.output
    assert res.stderr == (f"error: {p}:{line}: arm.parameters.m2 = 1e-300: MuJoCo cannot model a body this light "
                          "(link 2); expected a mass of 0 or ≥ 1e-15 kg (MuJoCo's mjMINVAL), or run.crosscheck = "
                          "false (or --no-crosscheck) to run without it\n")
    assert CliRunner().invoke(app, ["check", str(p), "--no-crosscheck"]).exit_code == 0


def test_a_vanishing_length_is_blamed_not_the_next_mass():
    """l2 = 1e-308 puts joints 2 and 3 on one axis (link 2 has no length): the message names l2, not m3."""
    text = PAPER_TEXT.replace("l2 = 1.0", "l2 = 1e-308")
    with pytest.raises(zerog.SingularMassMatrixError) as e:
        loads_text(text, file="l.toml")
    line = PAPER_TEXT.splitlines().index("l2 = 1.0") + 1
    assert str(e.value).startswith(f"l.toml:{line}: arm.parameters.l2 = 1e-308: the mass matrix is singular")
    assert e.value.key == "arm.parameters.l2"
    assert "expected a length of at least 1e-09 of the arm's size" in str(e.value)


@pytest.mark.parametrize("name", ["paper", "paper-rig"])
def test_an_independent_json_schema_validator_accepts_the_shipped_files_and_refuses_bad_ones(name):
    """What an editor does with docs/scenario.schema.json (jsonschema's Draft 7 validator, not pydantic)."""
    import jsonschema

    s = json.loads((ROOT / "docs" / "scenario.schema.json").read_text(encoding="utf-8"))
    v = jsonschema.Draft7Validator(s)
    data = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
    assert list(v.iter_errors(data)) == []
    bad = copy.deepcopy(data)
    bad["field"]["unloading_eror"] = 0.1  # a typo
    bad["trajectory"]["duration"] = -1.0  # out of bounds
    bad["arm"]["catalogue"] = "pumaa"  # not a catalogue arm
    paths = sorted(".".join(str(p) for p in e.absolute_path) for e in v.iter_errors(bad))
    assert any(p.startswith("field") for p in paths) and "arm.catalogue" in paths
    assert any(p.startswith("trajectory") for p in paths), paths


def test_zerog_schema_prints_the_checked_in_files():
    from typer.testing import CliRunner

    from zerog.cli import app

    res = CliRunner().invoke(app, ["schema"])
    assert res.exit_code == 0 and res.stdout == (ROOT / "docs" / "scenario.schema.json").read_text(encoding="utf-8")
    res = CliRunner().invoke(app, ["schema", "--reference"])
    assert res.stdout == (ROOT / "docs" / "scenario-reference.md").read_text(encoding="utf-8")

