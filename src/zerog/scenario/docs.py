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
    return "\n".join(out) + "\n"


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
