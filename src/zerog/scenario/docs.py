"""The scenario key reference and JSON Schema, generated from the one declaration (:mod:`.schema`).

Regenerate both files in a checkout with::

    python -m zerog.scenario.docs            # writes docs/scenario-reference.md, docs/scenario.schema.json
    python -m zerog.scenario.docs --check    # exit 1 if either is out of date

A test checks that the files in the repository match the declaration.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .reader import _fmt
from .schema import KeySpec, _specs, json_schema, tables
from ..study.batched import TOLERANCE
from ..study.objectives import FREE_FLOATING, OBJECTIVES
from ..study.spec import DISTRIBUTIONS, ENGINES, PLANS

__all__ = ["reference", "schema_text", "main"]

_INTRO = """\
# Scenario file reference

<!-- Generated from src/zerog/scenario/schema.py by `python -m zerog.scenario.docs`; do not edit by hand. -->

A scenario is a TOML file: an `[arm]`, a `[field]`, a `[trajectory]`, optionally `[run]` and a
suspension `[rig]`. Every key below is declared once (`zerog.scenario.schema`); the same
declaration drives `zerog check`'s validation, this page and the JSON Schema
[`scenario.schema.json`](scenario.schema.json) for editors.

Conventions:

- SI units everywhere; degrees only in keys ending in `_deg` (`_deg_s`, `_deg_s2` for rates),
  converted once on reading. A key and its `_deg` twin are alternatives: give one of them.
- Link and joint numbers are 1-based, as in the paper (`suspended_links = [2, 3]`,
  `[[rig.suspension]] link = 2`); keys in messages too (`arm.links[2].mass`).
  In Python the objects these make hold 0-based indices instead: `Suspension(link=1)` and
  `Offload(suspended=(1, 2))` are links 2 and 3; reports and `to_dataframe()` columns are 1-based again.
- Per-joint lists hold one value per joint of the arm; a value for a prismatic joint is in m
  (m/s, m/s²) even in a `_deg` key.
- Bounds are plausibility bounds: a value beyond them is taken for a slip. Bounds that depend
  on the arm (a link number up to the number of links) are stated in the description.
- A table whose keys depend on its `type` (`[field]`, `[trajectory]`) is listed once per type.

**One ground test, one field.** In a scenario with a `[rig]`, the compound field is derived from
the rig (`Rig.field(arm, g)`: per suspended link its effective δ on (m + hook), the hook as a
comoving added mass, the beam's reflected mass along the cable, the suspension point) and used
wherever the scenario's field is used; `zerog check` prints it. Beside a `[rig]` the `[field]`
table may be left out, or hold `type = "offload"` and `g`; any of `unloading_error`,
`suspended_links`, `added_mass`, `added_mass_model` given there must equal what the rig
derives, else the file is refused with both keys and both values.

**Editor support.** With [taplo](https://taplo.tamasfe.dev/) or Even Better TOML, put
`#:schema ./scenario.schema.json` (a path or URL to the file in `docs/`) as the scenario's
first line, or map `*.toml` scenario files to it in `.taplo.toml`, to get completion, hover
docs and checks of types and bounds while editing.
"""


def _bounds(s: KeySpec) -> str:
    def rng(lo, hi, lo_open, hi_open) -> str:
        if lo is not None and hi is not None and lo == -hi and not lo_open and not hi_open:
            return f"−{_fmt(hi)} … {_fmt(hi)}"
        parts = []
        if lo is not None:
            parts.append(("> " if lo_open else "≥ ") + _fmt(lo))
        if hi is not None:
            parts.append(("< " if hi_open else "≤ ") + _fmt(hi))
        return ", ".join(parts)

    if s.choices:
        return " \\| ".join(f'`"{c}"`' for c in s.choices)
    if s.item:
        r = rng(*s.item)
        return f"each {r}" if r else ""
    return rng(s.lo, s.hi, s.lo_open, s.hi_open)


def _default(s: KeySpec) -> str:
    if s.required:
        return "**required**"
    if s.default is None:
        return "—"
    if isinstance(s.default, bool):
        return f"`{'true' if s.default else 'false'}`"
    if isinstance(s.default, str):
        return f'`"{s.default}"`'
    if isinstance(s.default, float):
        return f"`{_fmt(s.default)}`"
    return f"`{json.dumps(s.default)}`"


def _title(path: str, variant: str) -> str:
    if not path:
        return "Top level"
    head = f"[[{path[:-2]}]]" if path.endswith("[]") else f"[{path}]"
    return f"`{head}` with `type = \"{variant}\"`" if variant else f"`{head}`"


def reference() -> str:
    """The Markdown reference page of every declared key."""
    specs = _specs()
    out = [_INTRO]
    for path, variants in tables().items():
        for variant, model in variants.items():
            out.append(f"\n## {_title(path, variant)}\n\n{(model.__doc__ or '').strip()}\n")
            out.append("| key | type | unit | bounds | default | description |\n|---|---|---|---|---|---|")
            for name in model.model_fields:
                s = specs[(f"{path}.{name}" if path else name, variant)]
                doc = s.doc.replace("|", "\\|")
                out.append(f"| `{name}` | {s.type} | {s.unit or ''} | {_bounds(s)} | {_default(s)} | {doc} |")
    out.append(study_reference())
    return "\n".join(out) + "\n"


def study_reference() -> str:
    """The study file's keys (:mod:`zerog.study.spec`; a study file is not a scenario: its ``[engine]`` and
    ``[analysis]`` say how its scenarios are run and analysed)."""
    plans = " \\| ".join(f'`"{p}"`' for p in PLANS)
    engines = " \\| ".join(f'`"{e}"`' for e in ENGINES)
    dists = "; ".join(f"`{k}`: {', '.join(v)}" for k, v in DISTRIBUTIONS.items())
    objs = ", ".join(f"`{o}` ({OBJECTIVES[o][1]}, per {OBJECTIVES[o][0]}{', rig only' if OBJECTIVES[o][2] else ''}"
                     f"{', free-floating base only' if o in FREE_FLOATING else ''})" for o in OBJECTIVES)
    rows = [
        ("## Study files", None),
        ("A study file (TOML) runs many variants of one scenario (`zerog study FILE`, `zerog.study.run`). Its keys are "
         "read by `zerog.study.spec` (whose docstring shows a whole file); `zerog study check FILE` validates it and "
         "every scenario it makes. Indices in scenario keys are 1-based positions: `arm.links[3]` is link 3, "
         "`rig.suspension[1]` the first `[[rig.suspension]]` table (whatever link it holds), "
         "`trajectory.qdd_deg_s2[2]` joint 2's value.", None),
        ("### Top level", ["| key | type | default | description |", "|---|---|---|---|",
                            "| `name` | text | **required** | the study's name (its output folder) |",
                            "| `description` | text | `\"\"` | one line |",
                            "| `base` | text | **required** | the base scenario: a built-in name or a path relative to "
                            "the study file |",
                            "| `objectives` | list | every objective the base allows | what each scenario reports, "
                            f"from: {objs} |",
                            "| `requirements` | list | `[]` | texts `\"OBJECTIVE <= LIMIT\"` (or `>=`, `<`, `>`), "
                            "parsed, never evaluated; a requirement on one joint: `\"peak_error_fraction_j2 <= "
                            "0.01\"` |",
                            "| `set` | table | — | fixed changes to the base, dotted scenario key = value, for every "
                            "scenario |"]),
        ("### `[plan]`", ["| key | type | default | description |", "|---|---|---|---|",
                           f"| `type` | text | `\"grid\"` | {plans} |",
                           "| `samples` | integer | — | random, latin-hypercube, sobol: scenarios; saltelli: base "
                           "samples N |",
                           "| `seed` | integer | `0` | seed of the sampling plan |",
                           "| `chunk` | integer | about 4 tasks per worker | scenarios per task (one Parquet file "
                           "each) |"]),
        ("### `[[parameter]]`", ["One table per varied parameter.", "",
                                  "| key | type | default | description |", "|---|---|---|---|",
                                  "| `key` | text | — | the scenario key it sets (or `keys`) |",
                                  "| `keys` | list | — | several keys set together to each value (with `name`) |",
                                  "| `name` | text | `key` | the parameter's column name in the results |",
                                  "| `values` | list | — | the values (or `range`, or `distribution`) |",
                                  "| `range` | table | — | `{ from, to, n, spacing = \"linear\" \\| \"log\" }` |",
                                  f"| `distribution` | table | — | `{{ type, ... }}`: {dists}; not in a grid |",
                                  "| `scale` | boolean | `false` | the values multiply the base's value |"]),
        ("### `[engine]`", ["How a study's scenarios are computed (a study-file table: a scenario file has no "
                            "`[engine]`).", "",
                            "| key | type | unit | default | description |", "|---|---|---|---|---|",
                            f"| `type` | text | | `\"auto\"` | {engines}: `batched` (the default for a base "
                            "with a `[rig]`, `auto`) is zerog's fixed-step RK4 arm + rig integrator "
                            "(`zerog.study.batched`); `reference` runs `zerog.rig.simulate_rig` itself, row by row; "
                            "a base without a rig runs batched inverse dynamics whatever the type |",
                            "| `dt` | number | s | `0.001` | the batched integrator's step (at most 0.1 s); each row "
                            "also runs at dt/2 for its error estimate |",
                            f"| `tolerance` | number | 1 | `{TOLERANCE:g}` | a row's estimated integration error, as a "
                            "fraction of each joint's peak torque; a row over it is re-run at half the step, up to "
                            "dt/16 |"]),
        ("### `[analysis]`", ["| key | type | default | description |", "|---|---|---|---|",
                              "| `tolerance` | number | — | bisection tolerance on the one varied parameter, in its "
                              "unit |",
                              "| `bisect` | boolean | `true` | with one varied parameter and a requirement, refine the "
                              "grid's threshold by bisection (extra runs) |"]),
    ]
    out = []
    for head, body in rows:
        out.append(f"\n{head}\n")
        if body:
            out.append("\n".join(body))
    return "\n".join(out)


def schema_text() -> str:
    """The JSON Schema, as written to ``docs/scenario.schema.json``."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False, sort_keys=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    check = "--check" in argv
    rest = [a for a in argv if a != "--check"]
    docs = Path(rest[0]) if rest else Path(__file__).resolve().parents[3] / "docs"
    stale = []
    for name, text in (("scenario-reference.md", reference()), ("scenario.schema.json", schema_text())):
        p = docs / name
        if check:
            if not p.is_file() or p.read_text(encoding="utf-8") != text:
                stale.append(str(p))
        else:
            docs.mkdir(parents=True, exist_ok=True)
            p.write_text(text, encoding="utf-8")
            print(f"wrote {p}")
    if stale:
        print("out of date (run python -m zerog.scenario.docs): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
