"""Scenario files: TOML in, validated frozen objects out.

A scenario names an arm (from the catalogue, with overrides, or link by link),
a field, a trajectory and the run options. Degrees are accepted only in keys
ending in ``_deg`` (and ``_deg_s`` / ``_deg_s2`` for rates), converted once
here; everything else is SI. Link numbers in files are 1-based, as in the
paper ("links 2 and 3 are suspended"). File paths in a scenario (``run.out``)
are relative to the scenario file's folder.

Nothing from a file is ever evaluated: values are read as TOML data
(:mod:`tomllib`) and checked against what each key expects; a string is only
ever compared with a list of names or used as text. Every key is checked for
type, range, unit and consistency with the others; an unknown key is an
error with a did-you-mean suggestion. Each error is a
:class:`~zerog.errors.ScenarioError` (or, for an arm whose mass matrix is
singular along the motion, a :class:`~zerog.errors.SingularMassMatrixError`)
whose message is one line::

    scenarios/x.toml:12: field.unloading_error = 1.5: expected a number > -1 and < 1 (the unloading error δ ...)

naming the file, the line (where it can be found), the dotted key
(``arm.links[2].mass``: indices are 1-based), the value found and what was
expected. The exception carries ``file``, ``line`` and ``key``.

The default scenario, ``paper``, ships inside the package
(``zerog/scenarios/paper.toml``) so ``zerog run`` works from any folder.
"""

from __future__ import annotations

import datetime
import difflib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field as dc_field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .arm import WAIVABLE_CHECKS, Arm, Link
from .arms import CATALOGUE, PAPER_DEFAULTS, get_arm, paper_arm
from .errors import JointLimitError, ScenarioError, SingularMassMatrixError, ZerogError
from .fields import Field, Ground, Offload, Orbit

__all__ = [
    "Scenario",
    "ScenarioError",
    "load",
    "loads_text",
    "from_data",
    "builtin_scenarios",
    "builtin_path",
    "describe",
    "preflight",
    "key_lines",
    "show_value",
]

DEG = math.pi / 180.0

#: A scenario file larger than this is refused unread (bytes).
MAX_FILE_BYTES = 4 * 1024 * 1024
#: Most sample times a scenario may ask for.
MAX_SAMPLES = 1_000_001
#: Plausibility bounds, |value| ≤ bound in the key's own unit: beyond them a value is taken for a
#: typo (and would overflow the arithmetic), not for an arm zerog should model.
BOUNDS = {
    "m": 1e3, "kg": 1e6, "kg·m²": 1e6, "s": 1e6, "m/s²": 1e3,
    "pos": 1e3, "pos_deg": 1e5, "vel": 1e3, "vel_deg": 1e5, "acc": 1e4, "acc_deg": 1e6,
}


class _Required:
    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return "<required>"


_REQUIRED = _Required()


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, description : str
    arm : Arm
    field : the field of the test (Orbit, Ground or Offload)
    trajectory : a :mod:`zerog.trajectory` profile
    t : (K,) sample times, s
    method : "rnea" or "lagrange"
    compare : fields run beside it for comparison ("orbit", "ground")
    crosscheck : run MuJoCo beside the model
    source : where it came from (a path or "builtin:NAME")
    out : output folder from ``run.out`` (relative to the scenario file), or None
    notes : remarks on values that are valid but look like slips (printed by the CLI)
    kind : the trajectory type as written in the file ("uniform-acceleration", ...)
    lines : dotted key -> 1-based line in the file (for messages after loading)
    rig : the suspension rig of a ``[rig]`` section (:mod:`zerog.rig.config`), or None
    """

    name: str
    description: str
    arm: Arm
    field: Field
    trajectory: Any
    t: np.ndarray
    method: str
    compare: tuple[str, ...]
    crosscheck: bool
    source: str
    out: Path | None = None
    notes: tuple[str, ...] = ()
    kind: str = ""
    lines: dict = dc_field(default_factory=dict, repr=False)
    rig: Any = None


# ---------------------------------------------------------------------------
# showing values as they are written in TOML
# ---------------------------------------------------------------------------


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def _toml(v, budget: int) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        s = str(v)
        return s if len(s) <= 30 else s[:12] + "…" + s[-6:]
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v if len(v) <= budget else v[:budget] + "…", ensure_ascii=False)
    if isinstance(v, (list, dict)):
        items = v.items() if isinstance(v, dict) else ((None, x) for x in v)
        parts, used = [], 0
        for k, x in items:
            if used > budget:
                parts.append("…")
                break
            s = _toml(x, max(budget - used, 8))
            s = s if k is None else f"{_toml_key(k)} = {s}"
            parts.append(s)
            used += len(s) + 2
        if isinstance(v, dict):
            return "{ " + ", ".join(parts) + " }" if parts else "{}"
        return "[" + ", ".join(parts) + "]"
    if hasattr(v, "isoformat"):
        return v.isoformat()
    return repr(v)  # pragma: no cover - tomllib produces nothing else


def show_value(v, width: int = 60) -> str:
    """A value as TOML would write it (``true``, ``"text"``, ``[1.0, 2.0]``, ``nan``), shortened to about ``width``."""
    s = _toml(v, width)
    return s if len(s) <= width + 20 else s[: width + 19] + "…"


def _fmt(x: float) -> str:
    """A bound for a message: 1000000 rather than 1e+06, 0.5 rather than 0.500000."""
    x = float(x)
    if x.is_integer() and abs(x) < 1e7:
        return str(int(x))
    return f"{x:g}"


# ---------------------------------------------------------------------------
# where each key sits in the file
# ---------------------------------------------------------------------------

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_SCALAR = re.compile(r"[^,\]\}\n#]*")


class _Locator:
    """Scan TOML text (already accepted by tomllib) for the line of every table, key and array element.

    Paths use the loader's notation: ``arm.links[2].mass`` for the second
    ``[[arm.links]]`` table, ``trajectory.waypoints_deg[3][1]`` inside arrays
    (1-based). Anything it cannot follow ends the scan; what was found stays.
    """

    def __init__(self, text: str):
        self.s = text
        self.i = 0
        self.ln = 1
        self.lines: dict[str, int] = {}
        self.aot: dict[str, int] = {}

    def scan(self) -> dict[str, int]:
        try:
            self._document()
        except Exception:  # noqa: BLE001 - best effort: a line number is a courtesy, never a failure
            pass
        return self.lines

    # -- low level ----------------------------------------------------------
    def _ws(self, newlines: bool = False) -> None:
        s, n = self.s, len(self.s)
        while self.i < n:
            c = s[self.i]
            if c in " \t\r":
                self.i += 1
            elif c == "\n" and newlines:
                self.i += 1
                self.ln += 1
            elif c == "#":
                j = s.find("\n", self.i)
                self.i = n if j < 0 else j
            else:
                return

    def _basic(self) -> str:
        s = self.s
        j = self.i + 1
        while s[j] != '"':
            if s[j] == "\n":
                raise ValueError("newline in a basic string")
            j += 2 if s[j] == "\\" else 1
        raw = s[self.i: j + 1]
        self.i = j + 1
        try:
            return tomllib.loads("k = " + raw)["k"]
        except tomllib.TOMLDecodeError:  # pragma: no cover - the file parsed, so this one does
            return raw[1:-1]

    def _literal(self) -> str:
        j = self.s.index("'", self.i + 1)
        v = self.s[self.i + 1: j]
        self.i = j + 1
        return v

    def _multiline(self) -> None:
        s = self.s
        q = s[self.i]
        j = self.i + 3
        while not s.startswith(q * 3, j):
            if q == '"' and s[j] == "\\":
                j += 1
            if s[j] == "\n":
                self.ln += 1
            j += 1
        j += 3
        while j < len(s) and s[j] == q:  # up to two quotes may close the content
            j += 1
        self.i = j

    def _key(self) -> list[str]:
        parts = []
        while True:
            self._ws()
            c = self.s[self.i]
            if c == '"':
                parts.append(self._basic())
            elif c == "'":
                parts.append(self._literal())
            else:
                m = _BARE.match(self.s, self.i)
                if m is None:
                    raise ValueError("not a key")
                parts.append(m.group())
                self.i = m.end()
            self._ws()
            if self.s.startswith(".", self.i):
                self.i += 1
                continue
            return parts

    def _expect(self, tok: str) -> None:
        self._ws()
        if not self.s.startswith(tok, self.i):
            raise ValueError(f"expected {tok!r}")
        self.i += len(tok)

    @staticmethod
    def _join(prefix: str, key: str) -> str:
        return f"{prefix}.{key}" if prefix else key

    def _resolve(self, keys: list[str]) -> str:
        """A header's path, each prefix naming an array of tables meaning its latest element."""
        p = ""
        for k in keys:
            p = self._join(p, k)
            if p in self.aot:
                p = f"{p}[{self.aot[p]}]"
            self.lines.setdefault(p, self.ln)
        return p

    # -- grammar --------------------------------------------------------------
    def _document(self) -> None:
        cur = ""
        while True:
            self._ws(newlines=True)
            if self.i >= len(self.s):
                return
            start = self.i
            if self.s.startswith("[[", self.i):
                self.i += 2
                keys = self._key()
                self._expect("]]")
                base = self._resolve(keys[:-1])
                base = self._join(base, keys[-1])
                k = self.aot.get(base, 0) + 1
                self.aot[base] = k
                self.lines.setdefault(base, self.ln)
                cur = f"{base}[{k}]"
                self.lines[cur] = self.ln
            elif self.s[self.i] == "[":
                self.i += 1
                keys = self._key()
                self._expect("]")
                cur = self._resolve(keys)
            else:
                self._pair(cur)
            self._ws()
            if self.i == start:
                raise ValueError("no progress")

    def _pair(self, prefix: str) -> None:
        keys = self._key()
        self._expect("=")
        p = prefix
        for k in keys:
            p = self._join(p, k)
            self.lines.setdefault(p, self.ln)
        self.lines[p] = self.ln
        self._ws()
        self._value(p)

    def _value(self, path: str) -> None:
        s = self.s
        if s.startswith('"""', self.i) or s.startswith("'''", self.i):
            self._multiline()
        elif s[self.i] == '"':
            self._basic()
        elif s[self.i] == "'":
            self._literal()
        elif s[self.i] in "[{":
            closing = "]" if s[self.i] == "[" else "}"
            self.i += 1
            k = 0
            while True:
                self._ws(newlines=True)
                if s[self.i] == closing:
                    self.i += 1
                    return
                start = self.i
                if closing == "]":
                    k += 1
                    p = f"{path}[{k}]"
                    self.lines[p] = self.ln
                    self._value(p)
                else:
                    self._pair(path)
                self._ws(newlines=True)
                if s[self.i] == ",":
                    self.i += 1
                elif self.i == start:
                    raise ValueError("no progress")
        else:
            self.i = _SCALAR.match(s, self.i).end()


def key_lines(text: str) -> dict[str, int]:
    """Dotted key -> 1-based line, for TOML ``text`` that tomllib accepts (best effort).

    >>> key_lines("[arm]\\ncatalogue = 'paper'\\n[[arm.links]]\\nmass = 1.0\\n")["arm.links[1].mass"]
    4
    """
    return _Locator(text).scan()


# ---------------------------------------------------------------------------
# small typed readers; each error names file, line, dotted key, value and expectation
# ---------------------------------------------------------------------------

#: What a key means, added to its messages (keys as in files, indices as []).
_HINTS = {
    "name": "it names the output folder",
    "field.unloading_error": "the unloading error δ as a fraction: -0.005 for -0.5 %",
    "field.g": "gravity in m/s², 9.81 on Earth",
    "field.added_mass": 'write "match" for M_i = m_i on the suspended links, or one mass per link in kg',
    "trajectory.samples": "how many sample times, e.g. 2001",
    "trajectory.duration": "the length of the motion in s, e.g. 20.0",
    "trajectory.times": "one time per waypoint in s, strictly increasing",
    "arm.links[].alpha": "the link twist in rad; write alpha_deg for degrees",
    "arm.links[].theta": "the joint angle offset in rad; write theta_deg for degrees",
    "arm.links[].alpha_deg": "the link twist in degrees",
    "arm.links[].theta_deg": "the joint angle offset in degrees",
    "run.out": "the output folder, relative to this file",
}

#: Names people use for the accepted values.
_SYNONYMS = {
    "arm.convention": {"craig": "modified", "mdh": "modified", "proximal": "modified", "dh": "standard",
                       "sdh": "standard", "classic": "standard", "classical": "standard", "distal": "standard",
                       "denavit-hartenberg": "standard"},
    "field.type": {"zero-g": "orbit", "zerog": "orbit", "0g": "orbit", "space": "orbit", "microgravity": "orbit",
                   "1g": "ground", "gravity": "ground", "earth": "ground", "suspension": "offload",
                   "rig": "offload", "compound": "offload", "unloading": "offload"},
    "trajectory.type": {"uniform": "uniform-acceleration", "constant-acceleration": "uniform-acceleration",
                        "trapezoid": "trapezoidal", "trapezoidal-velocity": "trapezoidal", "min-jerk": "minimum-jerk",
                        "minjerk": "minimum-jerk", "spline": "cubic", "cubic-spline": "cubic",
                        "quintic-spline": "quintic"},
    "run.method": {"newton-euler": "rnea", "ne": "rnea", "recursive-newton-euler": "rnea", "lagrangian": "lagrange",
                   "euler-lagrange": "lagrange"},
}


def _generic(key: str) -> str:
    return re.sub(r"\[\d+\]", "[]", key)


def _parent(key: str) -> str:
    if key.endswith("]"):
        return key[: key.rindex("[")]
    i = key.rfind(".")
    return key[:i] if i > 0 else ""


def _leaf(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def _choices_text(choices: Iterable[str]) -> str:
    """'"a"', '"a" or "b"', 'one of "a", "b" or "c"'."""
    c = [json.dumps(x) for x in sorted(choices)]
    if len(c) == 1:
        return c[0]
    return ("" if len(c) == 2 else "one of ") + ", ".join(c[:-1]) + " or " + c[-1]


def _and(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _suggest(word: str, choices: Iterable[str], synonyms: dict | None = None) -> str | None:
    choices = sorted(choices)
    norm = lambda s: re.sub(r"[\s_]+", "-", s.strip().lower())  # noqa: E731
    w = norm(word)
    for c in choices:
        if norm(c) == w:
            return c
    if synonyms and w in synonyms and synonyms[w] in choices:
        return synonyms[w]
    close = difflib.get_close_matches(w, [norm(c) for c in choices], n=1, cutoff=0.6)
    if close:
        return choices[[norm(c) for c in choices].index(close[0])]
    return None


def _type_hint(v, leaf: str, kind: str = "number") -> str:
    """A hint for a value of the wrong type, e.g. a number in quotes."""
    if isinstance(v, str):
        tok = v.strip().split()
        if kind == "boolean" and v.strip().lower() in ("true", "false", "yes", "no", "on", "off", "1", "0"):
            word = "true" if v.strip().lower() in ("true", "yes", "on", "1") else "false"
            return f"write {leaf} = {word}, without quotes"
        if kind in ("number", "integer") and tok:
            try:
                x = float(tok[0].replace(",", "."))
            except ValueError:
                return ""
            if math.isfinite(x):
                unit = " and without the unit" if len(tok) > 1 else ""
                return f"write the number without quotes{unit}: {leaf} = {_fmt(x)}"
    if kind == "integer" and isinstance(v, float) and math.isfinite(v) and v.is_integer():
        return f"write {leaf} = {int(v)}, without a decimal point"
    if isinstance(v, list) and kind in ("number", "integer"):
        return "a single value, not a list"
    if isinstance(v, dict) and kind != "table":
        return "a value, not a table"
    return ""


class _Reader:
    def __init__(self, file: str, lines: dict[str, int]):
        self.file = file
        self.lines = lines
        self.notes: list[str] = []
        self.limit_keys: dict[int, str] = {}  # 0-based joint -> the key its limits come from
        self.joints_text = ""  # where the joint count comes from, for per-joint length errors

    # -- messages -----------------------------------------------------------------
    def line_of(self, key: str) -> int | None:
        k = key
        while k:
            if k in self.lines:
                return self.lines[k]
            k = _parent(k)
        return None

    def where(self, key: str) -> str:
        ln = self.line_of(key) if key else None
        return f"{self.file}:{ln}: " if ln else f"{self.file}: "

    def make(self, text: str, key: str, cls=ScenarioError):
        line = self.line_of(key) if key else None
        if cls is ScenarioError:
            return ScenarioError(text, file=self.file, key=key, line=line)
        e = cls(text)
        e.file, e.key, e.line = self.file, key, line
        return e

    def err(self, key: str, msg: str, cls=ScenarioError):
        """``FILE:LINE: KEY: msg``."""
        text = f"{self.where(key)}{key}: {msg}" if key else f"{self.file}: {msg}"
        return self.make(text, key, cls)

    def bad(self, key: str, value, expected: str, hint: str = "", cls=ScenarioError):
        """``FILE:LINE: KEY = VALUE: expected EXPECTED (hint)``."""
        h = hint or _HINTS.get(_generic(key), "")
        text = f"{self.where(key)}{key} = {show_value(value)}: expected {expected}" + (f" ({h})" if h else "")
        return self.make(text, key, cls)

    def missing(self, key: str, expected: str):
        """``FILE:LINE: KEY is missing: expected EXPECTED``, the line being that of its table."""
        h = _HINTS.get(_generic(key), "")
        text = f"{self.where(key)}{key} is missing: expected {expected}" + (f" ({h})" if h else "")
        return self.make(text, key)

    def note(self, key: str, text: str) -> None:
        self.notes.append(f"{self.where(key)}{key}: {text}")

    # -- tables and keys -------------------------------------------------------------
    def table(self, data: dict, key: str, *, required: bool = True, what: str = "") -> dict:
        leaf = _leaf(key)
        if leaf not in data:
            if required:
                raise self.missing(key, what or f"a [{key}] table")
            return {}
        v = data[leaf]
        if not isinstance(v, dict):
            hint = ""
            if key == "arm" and isinstance(v, str):
                hint = f'write [arm] and, on the next line, catalogue = {json.dumps(v)}'
            raise self.bad(key, v, what or f"a [{key}] table", hint=hint)
        return v

    def unknown(self, data: dict, prefix: str, allowed: Iterable[str], *, elsewhere: dict[str, str] | None = None) -> None:
        """Refuse keys not in ``allowed``; ``elsewhere`` maps keys valid in other variants to where they belong."""
        allowed = set(allowed)
        for k in data:
            if k in allowed:
                continue
            key = f"{prefix}.{k}" if prefix else k
            listing = ", ".join(sorted(allowed))
            if elsewhere and k in elsewhere:
                raise self.err(key, f"{elsewhere[k]}; expected one of: {listing}")
            close = _suggest(k, allowed)
            hint = f" (did you mean {close}?)" if close else ""
            raise self.err(key, f"unknown key{hint}; expected one of: {listing}")

    def number(self, data: dict, key: str, *, default=_REQUIRED, lo=None, hi=None, lo_open=False, hi_open=False,
               unit: str = "", bound: float | None = None) -> float:
        leaf = _leaf(key)
        if leaf not in data:
            if default is _REQUIRED:
                raise self.missing(key, _number_text(lo, hi, lo_open, hi_open, unit, bound))
            return float(default)
        return self.number_value(data[leaf], key, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, unit=unit,
                                 bound=bound)

    def number_value(self, v, key: str, *, lo=None, hi=None, lo_open=False, hi_open=False, unit: str = "",
                     bound: float | None = None) -> float:
        expected = _number_text(lo, hi, lo_open, hi_open, unit, bound)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.bad(key, v, expected, hint=_type_hint(v, _leaf(key)))
        try:
            x = float(v)
        except OverflowError:  # an integer beyond any float
            raise self.bad(key, v, expected) from None
        bad = not math.isfinite(x)
        if lo is not None:
            bad = bad or (x <= lo if lo_open else x < lo)
        if hi is not None:
            bad = bad or (x >= hi if hi_open else x > hi)
        if bound is not None and hi is None:
            bad = bad or abs(x) > bound
        if bad:
            raise self.bad(key, v, expected)
        return x

    def integer(self, data: dict, key: str, *, default=_REQUIRED, lo: int | None = None, hi: int | None = None) -> int:
        leaf = _leaf(key)
        rng = " and ".join(s for s in (f"≥ {lo}" if lo is not None else "", f"≤ {hi}" if hi is not None else "") if s)
        expected = f"a whole number{(' ' + rng) if rng else ''}"
        if leaf not in data:
            if default is _REQUIRED:
                raise self.missing(key, expected)
            return int(default)
        v = data[leaf]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.bad(key, v, expected, hint=_type_hint(v, leaf, "integer"))
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise self.bad(key, v, expected)
        return v

    def string(self, data: dict, key: str, *, default=_REQUIRED, choices: Iterable[str] | None = None) -> str:
        leaf = _leaf(key)
        expected = _choices_text(choices) if choices is not None else "a text in quotes"
        if leaf not in data:
            if default is _REQUIRED:
                raise self.missing(key, expected)
            return default
        v = data[leaf]
        return self.string_value(v, key, choices=choices)

    def string_value(self, v, key: str, *, choices: Iterable[str] | None = None) -> str:
        expected = _choices_text(choices) if choices is not None else "a text in quotes"
        if not isinstance(v, str):
            raise self.bad(key, v, expected, hint=_type_hint(v, _leaf(key), "string"))
        if choices is not None and v not in choices:
            close = _suggest(v, choices, _SYNONYMS.get(_generic(key)))
            hint = f"did you mean {json.dumps(close)}?" if close else ""
            if close and _generic(key) == "arm.convention" and v.strip().lower() in ("craig", "mdh", "proximal"):
                hint += " Craig's convention is called \"modified\" here"
            raise self.bad(key, v, expected, hint=hint)
        return v

    def boolean(self, data: dict, key: str, *, default: bool) -> bool:
        leaf = _leaf(key)
        v = data.get(leaf, default)
        if not isinstance(v, bool):
            raise self.bad(key, v, "true or false", hint=_type_hint(v, leaf, "boolean"))
        return v

    def vector(self, data: dict, key: str, n: int | None, *, unit: str = "", default=_REQUIRED, lo=None,
               lo_open=False, bound: float | None = None, per: str = "") -> np.ndarray:
        leaf = _leaf(key)
        if leaf not in data:
            if default is _REQUIRED:
                raise self.missing(key, _vector_text(n, unit, per))
            return np.asarray(default, dtype=float)
        return self.vector_value(data[leaf], key, n, unit=unit, lo=lo, lo_open=lo_open, bound=bound, per=per)

    def vector_value(self, v, key: str, n: int | None, *, unit: str = "", lo=None, lo_open=False,
                     bound: float | None = None, per: str = "", min_len: int = 1) -> np.ndarray:
        expected = _vector_text(n, unit, per)
        if not isinstance(v, list):
            hint = f"write a list in brackets, e.g. {_leaf(key)} = [{', '.join(['0.0'] * (n or 2))}]"
            raise self.bad(key, v, expected, hint=hint)
        if n is not None and len(v) != n:
            src = f"; {self.joints_text}" if self.joints_text and per in ("(one per joint)", "(one per link)") else ""
            raise self.bad(key, v, expected, hint=f"found {len(v)}{src}")
        if n is None and len(v) < min_len:
            raise self.bad(key, v, expected, hint=f"at least {min_len}")
        out = np.empty(len(v))
        for i, x in enumerate(v):
            out[i] = self.number_value(x, f"{key}[{i + 1}]", lo=lo, lo_open=lo_open, unit=unit, bound=bound)
        return out


def _number_text(lo, hi, lo_open, hi_open, unit, bound) -> str:
    parts = []
    if lo is not None:
        parts.append(("> " if lo_open else "≥ ") + _fmt(lo))
    if hi is not None:
        parts.append(("< " if hi_open else "≤ ") + _fmt(hi))
    elif bound is not None:
        if lo is None:
            parts = [f"from -{_fmt(bound)} to {_fmt(bound)}"]
        else:
            parts.append("≤ " + _fmt(bound))
    text = "a number" + ((" " + " and ".join(parts)) if parts else "")
    return text + (f", in {unit}" if unit else "")


def _vector_text(n, unit, per) -> str:
    count = (f"{n} number" if n == 1 else f"{n} numbers") if n else "numbers"
    return f"a list of {count}{(' ' + per) if per else ''}{(', in ' + unit) if unit else ''}"


# ---------------------------------------------------------------------------
# joint vectors (degrees at the edge)
# ---------------------------------------------------------------------------

_JOINT_UNITS = {"pos": ("rad", "degrees", "m"), "vel": ("rad/s", "°/s", "m/s"), "acc": ("rad/s²", "°/s²", "m/s²")}
_RATE_SUFFIX = {"pos": "", "vel": "_s", "acc": "_s2"}


def _joint_unit(arm: Arm, kind: str, deg: bool) -> str:
    si, dg, pr = _JOINT_UNITS[kind]
    rev = dg if deg else si
    if all(arm.revolute):
        return rev
    if not any(arm.revolute):
        return pr
    return f"{rev} ({pr} for prismatic joints)"


def _joint_key(sec: dict, base: str, kind: str) -> str:
    """Which of ``base`` / ``base_deg...`` the section uses (the SI name if neither)."""
    deg_key = f"{base}_deg{_RATE_SUFFIX[kind]}"
    return deg_key if deg_key in sec else base


def _joint_vector(r: _Reader, sec: dict, prefix: str, base: str, arm: Arm, kind: str, *, default=None,
                  positive: bool = False) -> np.ndarray:
    """Read ``base`` (SI) or ``base_deg`` (degrees for revolute joints, SI for prismatic), not both."""
    deg_key = f"{base}_deg{_RATE_SUFFIX[kind]}"
    si, dg = base in sec, deg_key in sec
    if si and dg:
        raise r.err(f"{prefix}.{base}", f"is given twice, as {base} and as {deg_key}; expected only one of them")
    lo = 0.0 if positive else None
    per = "(one per joint)"
    if dg:
        v = r.vector(sec, f"{prefix}.{deg_key}", arm.n, unit=_joint_unit(arm, kind, True), lo=lo, lo_open=positive,
                     bound=BOUNDS[f"{kind}_deg"], per=per)
        return np.where(arm.revolute, v * DEG, v)
    if default is not None and not si:
        return np.asarray(default, dtype=float)
    if not si:
        raise r.missing(f"{prefix}.{deg_key}", f"{_vector_text(arm.n, _joint_unit(arm, kind, True), per)} "
                                               f"(or {base} in {_joint_unit(arm, kind, False)})")
    return r.vector(sec, f"{prefix}.{base}", arm.n, unit=_joint_unit(arm, kind, False), lo=lo, lo_open=positive,
                    bound=BOUNDS[kind], per=per)


# ---------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------

_TOP_KEYS = {"name", "description", "arm", "field", "trajectory", "run", "rig"}
_ARM_KEYS = {"catalogue", "parameters", "convention", "links", "name"}
_LINK_KEYS = {"a", "alpha", "alpha_deg", "d", "theta", "theta_deg", "joint", "mass", "com", "inertia", "limits",
              "limits_deg", "name", "waive"}
_ANGLE_RAD_MAX = 2 * math.pi


def _strip_who(msg: str, name: str) -> str:
    for who in (f"link ({name!r}): ", "link (unnamed): "):
        if msg.startswith(who):
            msg = msg[len(who):]
    return (msg.replace("waive={'triangle'}", 'waive = ["triangle"]')
               .replace("waive={'massless-inertia'}", 'waive = ["massless-inertia"]'))


def _arm(r: _Reader, data: dict) -> Arm:
    sec = r.table(data, "arm", what='an [arm] table with catalogue = NAME or [[arm.links]] tables')
    r.unknown(sec, "arm", _ARM_KEYS)
    if "catalogue" in sec and "links" in sec:
        raise r.err("arm", "has both catalogue and [[arm.links]]; expected one of them: a catalogue arm, "
                           "or links of your own")
    if "catalogue" in sec:
        return _catalogue_arm(r, sec)
    if "links" not in sec:
        raise r.err("arm", 'has neither catalogue nor links; expected arm.catalogue = NAME (one of '
                           f'{_choices_text(CATALOGUE)}) or [[arm.links]] tables')
    if "parameters" in sec:
        raise r.err("arm.parameters", "applies to a catalogue arm only; expected no [arm.parameters] with [[arm.links]]")
    links_data = sec["links"]
    if not isinstance(links_data, list) or not links_data:
        raise r.bad("arm.links", links_data, "one or more [[arm.links]] tables, one per link from the base")
    for k, x in enumerate(links_data, start=1):
        if not isinstance(x, dict):
            raise r.bad(f"arm.links[{k}]", x, "a table of the link's D-H row and mass ([[arm.links]])")
    convention = r.string(sec, "arm.convention", default="standard", choices={"standard", "modified"})
    links = []
    for i, ld in enumerate(links_data, start=1):
        links.append(_link(r, ld, i))
    name = r.string(sec, "arm.name", default="custom")
    try:
        return Arm(links, convention=convention, name=name)
    except ZerogError as e:
        raise r.err("arm", str(e)) from None


def _catalogue_arm(r: _Reader, sec: dict) -> Arm:
    name = r.string(sec, "arm.catalogue", choices=set(CATALOGUE))
    if "convention" in sec:
        hint = ' (for the PUMA 560 in modified D-H: catalogue = "puma560-mdh")' if name.startswith("puma") else ""
        raise r.err("arm.convention", f"applies to [[arm.links]] only: the catalogue arm {name!r} comes with its own "
                                      f"convention; expected no arm.convention here{hint}")
    params = r.table(sec, "arm.parameters", required=False)
    if params and name != "paper":
        raise r.err("arm.parameters", f"overrides apply to the 'paper' arm only; expected no [arm.parameters] for {name!r}")
    if name == "paper":
        r.unknown(params, "arm.parameters", set(PAPER_DEFAULTS))
        kw = {}
        for k in PAPER_DEFAULTS:
            if k not in params:
                continue
            key = f"arm.parameters.{k}"
            if k == "d3":
                kw[k] = r.number(params, key, unit="m", bound=BOUNDS["m"])
            elif k[0] in "lR":
                kw[k] = r.number(params, key, lo=0.0, lo_open=True, unit="m", bound=BOUNDS["m"])
            else:
                kw[k] = r.number(params, key, lo=0.0, unit="kg", bound=BOUNDS["kg"])
        try:
            arm = paper_arm(**kw)
        except ZerogError as e:
            raise r.err("arm.parameters", str(e)) from None
    else:
        arm = get_arm(name)
    if "name" in sec:
        arm = replace(arm, name=r.string(sec, "arm.name"))
    return arm


def _link(r: _Reader, ld: dict, i: int) -> Link:
    p = f"arm.links[{i}]"
    r.unknown(ld, p, _LINK_KEYS)
    joint = r.string(ld, f"{p}.joint", default="revolute", choices={"revolute", "prismatic"})
    name = r.string(ld, f"{p}.name", default=f"link {i}")
    kw: dict[str, Any] = {"joint": joint, "name": name}
    for k in ("a", "d"):
        kw[k] = r.number(ld, f"{p}.{k}", default=0.0, unit="m", bound=BOUNDS["m"])
    for k in ("alpha", "theta"):
        if k in ld and f"{k}_deg" in ld:
            raise r.err(f"{p}.{k}", f"is given twice, as {k} and as {k}_deg; expected only one of them")
        if f"{k}_deg" in ld:
            key = f"{p}.{k}_deg"
            x = r.number(ld, key, unit="degrees", bound=360.0)
            for rad, shown in ((math.pi / 2, "π/2"), (math.pi, "π"), (math.pi / 4, "π/4")):
                if abs(abs(x) - rad) < 1e-3:
                    r.note(key, f"{x:g}° looks like {'-' if x < 0 else ''}{shown} in radians; if you meant "
                                f"{'-' if x < 0 else ''}{shown} rad, write {k} = {x:g} (or {k}_deg = {math.degrees(x):g})")
            kw[k] = x * DEG
        elif k in ld:
            v = ld[k]
            key = f"{p}.{k}"
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and abs(v) > _ANGLE_RAD_MAX:
                raise r.bad(key, v, _number_text(None, None, False, False, "rad", _ANGLE_RAD_MAX),
                            hint=f"{v:g} looks like degrees: write {k}_deg = {v:g}")
            kw[k] = r.number(ld, key, unit="rad", bound=_ANGLE_RAD_MAX)
        else:
            kw[k] = 0.0
    kw["mass"] = r.number(ld, f"{p}.mass", default=0.0, lo=0.0, unit="kg", bound=BOUNDS["kg"])
    kw["com"] = tuple(r.vector(ld, f"{p}.com", 3, unit="m", default=(0.0, 0.0, 0.0), bound=BOUNDS["m"],
                               per="(x, y, z in link frame i)"))
    if "inertia" in ld:
        iv = ld["inertia"]
        key = f"{p}.inertia"
        what = "a 3×3 matrix, 6 numbers (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or 3 (Ixx, Iyy, Izz), in kg·m²"
        if isinstance(iv, list) and any(isinstance(row, list) for row in iv):  # a matrix, row by row
            if len(iv) != 3:
                raise r.bad(key, iv, what, hint=f"found {len(iv)} rows")
            kw["inertia"] = np.array([r.vector_value(row, f"{key}[{k + 1}]", 3, unit="kg·m²", bound=BOUNDS["kg·m²"])
                                      for k, row in enumerate(iv)])
        else:
            if not isinstance(iv, list) or len(iv) not in (3, 6):
                raise r.bad(key, iv, what)
            kw["inertia"] = r.vector_value(iv, key, None, unit="kg·m²", bound=BOUNDS["kg·m²"])
    lim_key = None
    if "limits" in ld and "limits_deg" in ld:
        raise r.err(f"{p}.limits", "is given twice, as limits and as limits_deg; expected only one of them")
    if "limits_deg" in ld or "limits" in ld:
        deg = "limits_deg" in ld
        lim_key = f"{p}.limits_deg" if deg else f"{p}.limits"
        unit = ("degrees" if deg else "rad") if joint == "revolute" else "m"
        raw = ld["limits_deg" if deg else "limits"]
        if isinstance(raw, list) and any(isinstance(x, float) and math.isinf(x) for x in raw):
            raise r.bad(lim_key, raw, f"[lower, upper], two finite numbers in {unit}",
                        hint="leave the limits out for a joint without limits")
        lim = r.vector_value(raw, lim_key, 2, unit=unit, bound=BOUNDS["pos_deg" if deg else "pos"],
                             per="[lower, upper]")
        if not lim[0] < lim[1]:
            raise r.bad(lim_key, raw, f"[lower, upper] with lower < upper, in {unit}",
                        hint="swap them" if lim[0] > lim[1] else "a joint that does not move is not a joint")
        kw["limits"] = tuple(lim * DEG) if (deg and joint == "revolute") else tuple(lim)
        r.limit_keys[i - 1] = lim_key
    if "waive" in ld:
        w = ld["waive"]
        key = f"{p}.waive"
        if not isinstance(w, list):
            raise r.bad(key, w, f"a list of check names from {_choices_text(WAIVABLE_CHECKS)}")
        for k, x in enumerate(w, start=1):
            r.string_value(x, f"{key}[{k}]", choices=WAIVABLE_CHECKS)
        kw["waive"] = frozenset(w)
    try:
        return Link(**kw)
    except ZerogError as e:
        fname = getattr(e, "field", "") or ""
        src = {"alpha": "alpha_deg" if "alpha_deg" in ld else "alpha",
               "theta": "theta_deg" if "theta_deg" in ld else "theta",
               "limits": (lim_key or f"{p}.limits").rsplit(".", 1)[-1]}.get(fname, fname)
        key = f"{p}.{src}" if src else p
        msg = _strip_who(str(e), name)
        if "but mass = 0" in msg:  # a consistency error: name the other key too
            msg = msg.replace("but mass = 0", f"but {p}.mass = 0" if "mass" in ld else f"but {p}.mass is 0 (not given)")
        if src and src in ld:
            raise r.make(f"{r.where(key)}{key} = {show_value(ld[src])}: {msg}", key) from None
        raise r.err(key, msg) from None


_FIELD_KEYS = {
    "orbit": {"type"},
    "ground": {"type", "g"},
    "offload": {"type", "g", "unloading_error", "added_mass", "suspended_links", "added_mass_model"},
}


def _field(r: _Reader, data: dict, arm: Arm) -> Field:
    sec = r.table(data, "field", what='a [field] table with type = "orbit", "ground" or "offload"')
    kind = r.string(sec, "field.type", choices=set(_FIELD_KEYS))
    elsewhere = {k: (f"{'an' if kind == 'orbit' else 'a'} {kind} field has no {k} (only an offload field does)" if k != "g" else
                     "an orbit field has no g (there is no gravity in orbit)")
                 for k in _FIELD_KEYS["offload"] - _FIELD_KEYS[kind]}
    r.unknown(sec, "field", _FIELD_KEYS[kind], elsewhere=elsewhere)
    if kind == "orbit":
        return Orbit()
    g = r.number(sec, "field.g", default=9.81, lo=0.0, unit="m/s²", bound=BOUNDS["m/s²"])
    if kind == "ground":
        return Ground(g)
    raw = sec.get("unloading_error")
    if (isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw)
            and 1 <= abs(raw) < 100):
        raise r.bad("field.unloading_error", raw, "a number > -1 and < 1",
                    hint=f"δ is a fraction, not a percentage: for {raw:g} % write {raw / 100:g}")
    delta = r.number(sec, "field.unloading_error", lo=-1.0, hi=1.0, lo_open=True, hi_open=True)
    if abs(delta) >= 0.1:
        r.note("field.unloading_error", f"δ = {delta:g} means {delta * 100:g} % (a fraction, not a percentage); "
                                        f"for {delta:g} % write {delta / 100:g}")
    key = "field.suspended_links"
    if key.split(".")[1] in sec:
        s = sec["suspended_links"]
        expected = f"a list of distinct link numbers from 1 to {arm.n}"
        if not isinstance(s, list):
            raise r.bad(key, s, expected, hint="1-based link numbers, e.g. [2, 3]")
        for k, x in enumerate(s, start=1):
            if isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= arm.n:
                raise r.bad(f"{key}[{k}]", x, f"a link number from 1 to {arm.n}",
                            hint=_type_hint(x, "suspended_links", "integer") or r.joints_text)
        if len(set(s)) != len(s):
            dup = next(x for x in s if s.count(x) > 1)
            raise r.bad(key, s, expected, hint=f"link {dup} is listed twice")
        suspended = tuple(k - 1 for k in s)
    else:
        suspended = tuple(range(arm.n))
    am = sec.get("added_mass", "match")
    if am == "match":
        M = tuple(arm.links[i].mass if i in suspended else 0.0 for i in range(arm.n))
    elif isinstance(am, list):
        M = tuple(r.vector(sec, "field.added_mass", arm.n, unit="kg", lo=0.0, bound=BOUNDS["kg"],
                           per="(one per link)"))
        for i, m in enumerate(M):
            if m > 0 and i not in suspended:
                raise r.bad(f"field.added_mass[{i + 1}]", am[i], "0: link {} is not in suspended_links".format(i + 1),
                            hint="add the link to field.suspended_links or set its added mass to 0")
    else:
        raise r.bad("field.added_mass", am, f'"match" or a list of {arm.n} masses in kg')
    model = r.string(sec, "field.added_mass_model", default="comoving", choices={"comoving", "vertical"})
    try:
        return Offload(added_mass=M, unloading_error=delta, g=g, suspended=suspended, added_mass_model=model)
    except ZerogError as e:  # pragma: no cover - every value is checked above
        raise r.err("field", str(e)) from None


_TRAJ_KEYS = {
    "uniform-acceleration": {"q0", "q0_deg", "qd0", "qd0_deg_s", "qdd", "qdd_deg_s2", "duration"},
    "trapezoidal": {"q0", "q0_deg", "q1", "q1_deg", "v_max", "v_max_deg_s", "a_max", "a_max_deg_s2", "duration"},
    "minimum-jerk": {"q0", "q0_deg", "q1", "q1_deg", "duration"},
    "cubic": {"times", "waypoints", "waypoints_deg"},
    "quintic": {"times", "waypoints", "waypoints_deg"},
}


def _trajectory(r: _Reader, data: dict, arm: Arm):
    from . import trajectory as T

    sec = r.table(data, "trajectory", what=f"a [trajectory] table with type = {_choices_text(_TRAJ_KEYS)}")
    kind = r.string(sec, "trajectory.type", choices=set(_TRAJ_KEYS))
    allowed = _TRAJ_KEYS[kind] | {"type", "samples"}
    elsewhere = {}
    for other, keys in _TRAJ_KEYS.items():
        for k in keys - allowed:
            elsewhere.setdefault(k, []).append(other)
    elsewhere = {k: f"a {kind} trajectory has no {k} (only {_and(v)} ones do)" for k, v in elsewhere.items()}
    r.unknown(sec, "trajectory", allowed, elsewhere=elsewhere)
    n = arm.n
    samples = r.integer(sec, "trajectory.samples", default=2001, lo=2, hi=MAX_SAMPLES)
    if kind in ("cubic", "quintic"):
        times = r.vector(sec, "trajectory.times", None, unit="s", bound=BOUNDS["s"], per="(one per waypoint)")
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                raise r.bad(f"trajectory.times[{k + 1}]", sec["times"][k],
                            f"a time after trajectory.times[{k}] = {show_value(sec['times'][k - 1])}, in s",
                            hint="times must increase strictly")
        if "waypoints" in sec and "waypoints_deg" in sec:
            raise r.err("trajectory.waypoints", "is given twice, as waypoints and as waypoints_deg; expected only one")
        deg = "waypoints_deg" in sec
        wkey = "waypoints_deg" if deg else "waypoints"
        expected = f"a list of at least 2 postures, each a list of {n} numbers, in {_joint_unit(arm, 'pos', deg)}"
        if wkey not in sec:
            raise r.missing(f"trajectory.{wkey}", expected)
        wp = sec[wkey]
        if not isinstance(wp, list) or len(wp) < 2:
            raise r.bad(f"trajectory.{wkey}", wp, expected)
        W = np.array([r.vector_value(w, f"trajectory.{wkey}[{i + 1}]", n, unit=_joint_unit(arm, "pos", deg),
                                     bound=BOUNDS["pos_deg" if deg else "pos"], per="(one per joint)")
                      for i, w in enumerate(wp)])
        if deg:
            W = np.where(arm.revolute, W * DEG, W)
        if len(times) != len(W):
            raise r.bad("trajectory.times", sec["times"], f"{len(W)} times, one per waypoint, in s",
                        hint=f"found {len(times)} for {len(W)} waypoints")
        cls = T.Cubic if kind == "cubic" else T.Quintic
        try:
            traj = cls(times, W)
        except ZerogError as e:  # pragma: no cover - every value is checked above
            raise r.err("trajectory", str(e)) from None
        t0, t_end = float(times[0]), float(times[-1])
    else:
        q0 = _joint_vector(r, sec, "trajectory", "q0", arm, "pos")
        if kind == "trapezoidal":
            q1 = _joint_vector(r, sec, "trajectory", "q1", arm, "pos")
            v = _joint_vector(r, sec, "trajectory", "v_max", arm, "vel", positive=True)
            a = _joint_vector(r, sec, "trajectory", "a_max", arm, "acc", positive=True)
            try:
                traj = T.Trapezoidal(q0=q0, q1=q1, v_max=v, a_max=a)
            except ZerogError as e:  # pragma: no cover - every value is checked above
                raise r.err("trajectory", str(e)) from None
            duration = r.number(sec, "trajectory.duration", default=max(traj.t_end, 1e-3), lo=0.0, lo_open=True,
                                unit="s", bound=BOUNDS["s"])
            t0, t_end = 0.0, max(duration, traj.t_end)
        else:
            duration = r.number(sec, "trajectory.duration", lo=0.0, lo_open=True, unit="s", bound=BOUNDS["s"])
            t0, t_end = 0.0, duration
            try:
                if kind == "uniform-acceleration":
                    qd0 = _joint_vector(r, sec, "trajectory", "qd0", arm, "vel", default=np.zeros(n))
                    qdd = _joint_vector(r, sec, "trajectory", "qdd", arm, "acc")
                    traj = T.UniformAcceleration(q0=q0, qdd=qdd, qd0=qd0, duration=duration)
                else:
                    q1 = _joint_vector(r, sec, "trajectory", "q1", arm, "pos")
                    traj = T.MinimumJerk(q0=q0, q1=q1, duration=duration)
            except ScenarioError:
                raise
            except ZerogError as e:  # pragma: no cover - every value is checked above
                raise r.err("trajectory", str(e)) from None
    t = np.linspace(t0, t_end, samples)
    if not np.all(np.diff(t) > 0):
        raise r.bad("trajectory.samples", samples, f"fewer samples: {samples} times over {t_end - t0:g} s are not "
                                                   "distinct in double precision")
    try:
        traj.check_limits(arm, t)
    except JointLimitError as e:
        raise _limit_error(r, sec, kind, arm, e) from None
    return traj, t, kind


def _limit_error(r: _Reader, sec: dict, kind: str, arm: Arm, e: JointLimitError) -> ScenarioError:
    j = e.joint
    lk = arm.links[j]
    lo, hi = lk.limits
    show = (lambda x: f"{math.degrees(x):g}°") if lk.revolute else (lambda x: f"{x:g} m")  # noqa: E731
    src = r.limit_keys.get(j)
    lim = f"{show(lo)} … {show(hi)} for joint {j + 1}" + (f" ({src})" if src else "")
    first = "first sample" in str(e)
    q0k = _joint_key(sec, "q0", "pos")
    if kind in ("cubic", "quintic"):
        wk = "waypoints_deg" if "waypoints_deg" in sec else "waypoints"
        if first:
            key = f"trajectory.{wk}[1][{j + 1}]"
            return r.make(f"{r.where(key)}{key} = {show_value(sec[wk][0][j])}: {e}; expected a start inside "
                          f"the limits, {lim}", key)
        fix = (f"keep trajectory.{wk}[…][{j + 1}] inside them, or add waypoints where the "
               f"{kind} spline overshoots")
    elif first:
        key = f"trajectory.{q0k}[{j + 1}]"
        return r.make(f"{r.where(key)}{key} = {show_value(sec[q0k][j])}: {e}; expected a start inside the limits, "
                      f"{lim}", key)
    elif kind == "uniform-acceleration":
        fix = f"shorten trajectory.duration or lower trajectory.{_joint_key(sec, 'qdd', 'acc')}[{j + 1}]"
    else:
        fix = f"keep trajectory.{_joint_key(sec, 'q1', 'pos')}[{j + 1}] inside them"
    return r.err("trajectory", f"{e}; expected a motion within the joint limits, {lim} ({fix})")


def _run_section(r: _Reader, data: dict, base: Path | None):
    run = r.table(data, "run", required=False)
    r.unknown(run, "run", {"method", "compare", "crosscheck", "out"})
    method = r.string(run, "run.method", default="rnea", choices={"rnea", "lagrange"})
    compare = run.get("compare", ["orbit", "ground"])
    if not isinstance(compare, list):
        raise r.bad("run.compare", compare, 'a list drawn from "ground" and "orbit", e.g. ["orbit", "ground"]')
    for k, c in enumerate(compare, start=1):
        r.string_value(c, f"run.compare[{k}]", choices={"orbit", "ground"})
    if len(set(compare)) != len(compare):
        raise r.bad("run.compare", compare, "each field at most once")
    crosscheck = r.boolean(run, "run.crosscheck", default=True)
    out = None
    if "out" in run:
        o = r.string(run, "run.out")
        if not o.strip() or "\x00" in o or any(ord(c) < 32 for c in o):
            raise r.bad("run.out", o, "a folder name or path")
        out = Path(o).expanduser()
        if not out.is_absolute() and base is not None:
            out = base / out
    return method, tuple(compare), crosscheck, out


def _check_mass_matrix(r: _Reader, arm: Arm, field: Field, traj, t: np.ndarray, data: dict) -> None:
    """The forward runs need M(q) positive definite along the motion: check it at (up to 2001 of) the samples."""
    from .dynamics import forward_dynamics, mass_matrix, singular_joint

    ts = t if t.size <= 2001 else np.unique(np.concatenate([t[:: max(1, t.size // 2000)], t[-1:]]))
    q = traj(ts)[0]
    z = np.zeros_like(q)
    try:
        forward_dynamics(arm, field, q, z, z)
        return
    except SingularMassMatrixError:
        pass
    s = singular_joint(mass_matrix(arm, field, q))  # the first joint with (almost) nothing to move
    k, j, pivot = (s.sample[0], s.joint, s.pivot) if s is not None else (0, arm.n - 1, 0.0)
    arm_sec = data.get("arm", {}) if isinstance(data.get("arm"), dict) else {}
    if "links" in arm_sec:
        key = f"arm.links[{j + 1}].mass"
        present = isinstance(arm_sec["links"], list) and "mass" in arm_sec["links"][j]
        value = arm_sec["links"][j].get("mass") if present else None
    elif "parameters" in arm_sec and isinstance(arm_sec["parameters"], dict) and f"m{j + 1}" in arm_sec["parameters"]:
        key, present, value = f"arm.parameters.m{j + 1}", True, arm_sec["parameters"][f"m{j + 1}"]
    else:
        key, present, value = "arm", False, None
    unit = "kg·m²" if arm.links[j].revolute else "kg"
    problem = (f"the mass matrix is singular at t = {ts[k]:g} s: joint {j + 1} moves (almost) no mass or inertia "
               f"(pivot {pivot:.3g} {unit}); expected mass or inertia on link {j + 1} or beyond"
               + (f", away from the joint {j + 1} axis" if arm.links[j].revolute else ""))
    head = f"{key} = {show_value(value)}" if present else (f"{key} (not given, so 0)" if key != "arm" else key)
    raise r.make(f"{r.where(key)}{head}: {problem}", key, cls=SingularMassMatrixError)


def loads_text(text: str, *, file: str = "<text>", base: str | Path | None = None) -> Scenario:
    """Parse and validate scenario TOML ``text``.

    ``file`` names it in messages; ``base`` is the folder relative paths in it
    are resolved against (the scenario file's folder; default: the current one).
    The text is parsed with :mod:`tomllib`, then validated by :func:`from_data`
    with the line of every key.
    """
    if "\x00" in text:
        raise ScenarioError(f"{file}: holds binary data (NUL bytes), not TOML text; expected a TOML scenario file",
                            file=file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise _toml_error(text, file, e) from None
    except RecursionError:
        raise ScenarioError(f"{file}: invalid TOML: arrays or tables nested too deeply", file=file) from None
    return from_data(data, file=file, base=base, lines=key_lines(text))


#: Deepest nesting of tables and lists :func:`from_data` accepts (a scenario needs 4).
MAX_DEPTH = 32
_SCALARS = (bool, int, float, str, datetime.date, datetime.time)  # datetime.datetime is a date


def _plain(v, key: str, file: str, depth: int = 0):
    """A copy of ``v`` holding TOML's types only: tuples become lists, NumPy scalars Python numbers."""
    if depth > MAX_DEPTH:
        raise ScenarioError(f"{file}: {key or 'the scenario'}: nested more than {MAX_DEPTH} deep; expected a "
                            "scenario's tables and lists", file=file, key=key)
    if isinstance(v, _SCALARS):
        return v
    if isinstance(v, np.generic) and isinstance(v.item(), (bool, int, float)):
        return v.item()
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if not isinstance(k, str):
                raise ScenarioError(f"{file}: {key or 'the scenario'}: has the key {k!r}, which is not text; "
                                    "expected text keys, as in TOML", file=file, key=key)
            out[k] = _plain(x, f"{key}.{k}" if key else k, file, depth + 1)
        return out
    if isinstance(v, (list, tuple)):
        return [_plain(x, f"{key}[{i}]", file, depth + 1) for i, x in enumerate(v, start=1)]
    raise ScenarioError(f"{file}: {key or 'the scenario'} = {type(v).__name__}: expected a TOML value (a number, "
                        "a text, true or false, a date, a list or a table)", file=file, key=key)


def from_data(data: dict, *, file: str = "<data>", base: str | Path | None = None,
              lines: dict[str, int] | None = None) -> Scenario:
    """Validate an already-parsed scenario (the dict :func:`tomllib.loads` returns).

    The same checks and messages as :func:`loads_text`; ``file`` names the
    scenario in them, ``base`` is the folder relative paths (``run.out``) are
    resolved against, and ``lines`` maps dotted keys to 1-based lines (as
    :func:`key_lines` gives) so messages can say ``FILE:LINE:``. A study
    varies keys on the dict and calls this for each variant; ``data`` is not
    modified. Besides TOML's own types, tuples (as lists) and NumPy scalars
    (as Python numbers) are accepted.

    >>> import tomllib
    >>> d = tomllib.loads(builtin_path("paper").read_text())
    >>> d["field"]["unloading_error"] = -0.01
    >>> from_data(d).field.unloading_error
    -0.01
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{file}: is a {type(data).__name__}; expected a table of scenario keys (a dict)",
                            file=file)
    data = _plain(data, "", file)
    r = _Reader(file, dict(lines) if lines else {})
    if not data:
        where = builtin_path("paper")
        raise ScenarioError(f"{file}: holds no settings; expected a scenario with [arm], [field] and [trajectory] "
                            f"tables (an example: {where})", file=file)
    r.unknown(data, "", _TOP_KEYS)
    if file.startswith("builtin:"):
        default_name = file.split(":", 1)[1]
    else:
        default_name = "scenario" if file in ("<text>", "<data>") else Path(file).stem
    name = r.string(data, "name", default=default_name)
    if (not name.strip() or any(c in name for c in "/\\:") or name in (".", "..") or len(name) > 100
            or any(ord(c) < 32 for c in name)):
        raise r.bad("name", name, "a plain name of at most 100 characters, without / \\ : or control characters")
    description = r.string(data, "description", default="")
    arm = _arm(r, data)
    if isinstance(data["arm"], dict) and "links" in data["arm"]:
        r.joints_text = f"arm.links gives {arm.n} link{'s' if arm.n != 1 else ''}"
    else:
        r.joints_text = f"the {arm.name} arm has {arm.n} joint{'s' if arm.n != 1 else ''}"
    field = _field(r, data, arm)
    rig = None
    if "rig" in data:  # the suspension rig's own reader, with this reader's messages
        from .rig.config import parse_rig

        rig = parse_rig(r, data, arm, getattr(field, "g", 9.81) or 9.81)
    traj, t, kind = _trajectory(r, data, arm)
    method, compare, crosscheck, out = _run_section(r, data, Path(base) if base is not None else None)
    _check_mass_matrix(r, arm, field, traj, t, data)
    return Scenario(name, description, arm, field, traj, t, method, compare, crosscheck, file, out,
                    tuple(r.notes), kind, r.lines, rig)


_TOML_HINTS = [
    (re.compile(r"^Invalid value"), "a text value needs quotes, e.g. type = \"offload\""),
    (re.compile(r"^Cannot overwrite a value|^Cannot declare"), "a key or table is given twice"),
    (re.compile(r"^Invalid statement"), "expected key = value, a [table] header or a # comment"),
    (re.compile(r"^Illegal character"), "the file holds characters TOML does not allow (binary data?)"),
    (re.compile(r"^Unclosed array|^Expected ']'"), "a bracket [ is not closed"),
]


def _toml_error(text: str, file: str, e: tomllib.TOMLDecodeError) -> ScenarioError:
    msg = str(e)
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg)
    hint = next((h for rx, h in _TOML_HINTS if rx.search(msg)), "")
    if m:
        line, col = int(m.group(1)), int(m.group(2))
        body = msg[: m.start()]
        if body.startswith("Invalid value"):
            lines = text.splitlines()
            frag = lines[line - 1][col - 1:] if line <= len(lines) else ""
            if not re.match(r"[A-Za-z_]", frag) or re.match(r"(true|false|inf|nan)\b", frag):
                hint = ""
        return ScenarioError(f"{file}:{line}:{col}: invalid TOML: {body}" + (f" ({hint})" if hint else ""),
                             file=file, line=line)
    body = re.sub(r"\s*\(at end of document\)$", "", msg)
    if "end of document" in msg:
        return ScenarioError(f"{file}: invalid TOML: {body} at the end of the file (is a bracket or quote not "
                             "closed?)", file=file)
    return ScenarioError(f"{file}: invalid TOML: {body}", file=file)  # pragma: no cover


def builtin_path(name: str):
    """The packaged scenario file ``name`` (a Traversable)."""
    return resources.files("zerog").joinpath("scenarios", f"{name}.toml")


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    return sorted(p.name[:-5] for p in resources.files("zerog").joinpath("scenarios").iterdir() if p.name.endswith(".toml"))


def load(path_or_name: str | Path) -> Scenario:
    """Load a scenario file, or a packaged scenario by name (``"paper"``).

    Raises
    ------
    ScenarioError
        The file cannot be read, is not TOML, or holds a bad value.
    SingularMassMatrixError
        The arm's mass matrix is singular somewhere along the motion (a joint
        that moves no mass); it carries ``file``, ``line`` and ``key`` too.
    """
    p = Path(path_or_name)
    if not p.suffix and not p.exists() and str(path_or_name) in builtin_scenarios():
        text = builtin_path(str(path_or_name)).read_text(encoding="utf-8")
        return loads_text(text, file=f"builtin:{path_or_name}")
    try:
        if p.is_dir():
            raise ScenarioError(f"{p}: is a folder; expected a scenario .toml file", file=str(p))
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(f"{p}: is {size / 1e6:.1f} MB, too large for a scenario; expected a TOML file of at "
                                f"most {MAX_FILE_BYTES // (1024 * 1024)} MB", file=str(p))
        raw = p.read_bytes()
    except FileNotFoundError:
        names = builtin_scenarios()
        close = difflib.get_close_matches(p.stem, names, n=1)
        hint = f" (did you mean the built-in {close[0]!r}?)" if close and str(p) != close[0] else ""
        raise ScenarioError(f"{p}: no such file{hint}; expected a scenario .toml file or a built-in name "
                            f"({', '.join(names)})", file=str(p)) from None
    except OSError as e:
        raise ScenarioError(f"{p}: cannot read it: {e.strerror or e}", file=str(p)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise ScenarioError(f"{p}:{line}: not a text file (byte {e.start} is not UTF-8); expected a TOML scenario "
                            "saved as UTF-8", file=str(p), line=line) from None
    if text.startswith("\ufeff"):  # a byte-order mark, as some editors write
        text = text[1:]
    return loads_text(text, file=str(p), base=p.parent)


# ---------------------------------------------------------------------------
# after loading: a one-line description, and checks that need the engines
# ---------------------------------------------------------------------------

_FIELD_NAMES = {Orbit: "orbit", Ground: "ground", Offload: "offload"}


def describe(sc: Scenario) -> str:
    """One line: ``paper — paper arm (3 joints), offload field (δ = -0.5 %, links 2, 3 suspended), ...``."""
    arm = sc.arm
    conv = ", modified D-H" if arm.convention == "modified" else ""
    a = f"{arm.name or 'custom'} arm ({arm.n} joint{'s' if arm.n != 1 else ''}{conv})"
    f = sc.field
    if isinstance(f, Orbit):
        fd = "orbit field (0 g)"
    elif isinstance(f, Ground):
        fd = f"ground field (g = {f.g:g} m/s²)"
    else:
        s = f.suspended if f.suspended is not None else tuple(range(arm.n))
        links = ("no link suspended" if not s else
                 f"link{'s' if len(s) > 1 else ''} {', '.join(str(k + 1) for k in s)} suspended")
        extra = ", vertical added mass" if f.added_mass_model == "vertical" else ""
        fd = f"offload field (δ = {f.unloading_error * 100:.4g} %, {links}{extra})"
    span = float(sc.t[-1] - sc.t[0])
    rig = ""
    if sc.rig is not None:
        links = ", ".join(str(s.link + 1) for s in sc.rig.suspensions)
        many = "s" if len(sc.rig.suspensions) > 1 else ""
        rig = f", on the suspension rig (cable{many} to link{many} {links})"
    return f"{sc.name} — {a}, {fd}{rig}, {sc.kind or 'trajectory'} over {span:g} s, {sc.t.size} samples"


def preflight(sc: Scenario, *, crosscheck: bool | None = None) -> None:
    """Checks that need an engine, done before anything is computed: MuJoCo must accept the arm.

    Raises
    ------
    ScenarioError
        At ``run.crosscheck`` when the cross-check is on and MuJoCo cannot
        model the arm (an inertia it refuses, the 'vertical' added mass).
    """
    crosscheck = sc.crosscheck if crosscheck is None else crosscheck
    if not crosscheck:
        return
    from .crosscheck import mujoco as zm

    try:
        zm.build(sc.arm, sc.field)
    except ZerogError as e:
        r = _Reader(sc.source, sc.lines)
        given = "run" in sc.lines and "run.crosscheck" in sc.lines
        head = "run.crosscheck = true" if given else "run.crosscheck (on by default)"
        raise r.make(f"{r.where('run.crosscheck')}{head}: MuJoCo cannot model this scenario: {e}; expected an arm "
                     "MuJoCo accepts, or run.crosscheck = false (or --no-crosscheck) to run without it",
                     "run.crosscheck") from None
