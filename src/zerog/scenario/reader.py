"""Typed readers of scenario values; each error names file, line, dotted key, value and expectation."""

from __future__ import annotations

import difflib
import json
import math
import re
from typing import Iterable

import numpy as np

from ..errors import ScenarioError
from .schema import MAX_SAMPLES, allowed as _schema_allowed, spec as _schema_spec
from .text import _fmt, show_value

DEG = math.pi / 180.0

#: A scenario file larger than this is refused unread (bytes).
MAX_FILE_BYTES = 4 * 1024 * 1024
#: Most sample times a scenario may ask for: ``MAX_SAMPLES``, declared in :mod:`.schema` (re-exported here).

#: The largest |δ| (unloading error, a fraction) a scenario may state without saying it means it
#: (``large_unloading_error = true``): a real unloader is set within a few per cent, while −0.5 typed for
#: −0.5 % would be −50 % (issue 19 item 7).
PLAUSIBLE_DELTA = 0.1


class _Required:
    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return "<required>"


_REQUIRED = _Required()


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
        self.variants: dict[str, str] = {}  # table -> its variant ("field" -> "offload"), for the declaration
        self.target_g = 0.0  # m/s², the [target] gravity (read before the field: an offload's δ is against it)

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

    # -- the declaration (zerog.scenario.schema) --------------------------------------
    def declared(self, key: str):
        """The declared :class:`~zerog.scenario.schema.KeySpec` of ``key``, in the variant its table has."""
        g = _generic(key)
        return _schema_spec(g, self.variants.get(g.split(".", 1)[0], ""))

    def allowed(self, table: str) -> set[str]:
        """The keys declared for ``table`` (``field``, ``arm.links[]``) in the variant it has."""
        return _schema_allowed(table, self.variants.get(table.split(".", 1)[0], ""))

    @staticmethod
    def _range(lo, hi, lo_open, hi_open) -> dict:
        """Declared bounds as the readers take them: a symmetric closed range is a ``bound``."""
        if lo is not None and hi is not None and lo == -hi and not lo_open and not hi_open:
            return {"lo": None, "hi": None, "lo_open": False, "hi_open": False, "bound": hi}
        return {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "bound": None}

    def _fill(self, key: str, kw: dict, *, item: bool = False) -> dict:
        """``kw`` with what it leaves out taken from the declaration of ``key``."""
        s = self.declared(key)
        out = {"default": _REQUIRED if s.required or s.default is None else s.default, "unit": s.unit}
        if item:
            out.update(self.item_bounds(key))
        else:
            out.update(self._range(s.lo, s.hi, s.lo_open, s.hi_open))
        out.update(kw)
        return out

    def item_bounds(self, key: str) -> dict:
        """``lo``, ``lo_open`` and ``bound`` of each number in the declared list ``key``."""
        item = self.declared(key).item
        if item is None:
            return {"lo": None, "lo_open": False, "bound": None}
        lo, hi, lo_open, _ = item
        symmetric = lo is not None and hi is not None and lo == -hi and not lo_open
        return {"lo": None if symmetric else lo, "lo_open": lo_open, "bound": hi}

    def number(self, data: dict, key: str, **kw) -> float:
        """A number; bounds, unit and default as declared for ``key`` unless given."""
        kw = self._fill(key, kw)
        return self._number(data, key, **kw)

    def _number(self, data: dict, key: str, *, default=_REQUIRED, lo=None, hi=None, lo_open=False, hi_open=False,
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

    def integer(self, data: dict, key: str, **kw) -> int:
        """A whole number; bounds and default as declared for ``key`` unless given."""
        s = self.declared(key)
        full = {"default": _REQUIRED if s.required or s.default is None else s.default, "lo": s.lo, "hi": s.hi}
        full.update(kw)
        return self._integer(data, key, **full)

    def _integer(self, data: dict, key: str, *, default=_REQUIRED, lo: int | None = None,
                 hi: int | None = None) -> int:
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

    def string(self, data: dict, key: str, **kw) -> str:
        """A text; choices and default as declared for ``key`` unless given."""
        s = self.declared(key)
        full = {"default": _REQUIRED if s.required or s.default is None else s.default, "choices": s.choices}
        full.update(kw)
        return self._string(data, key, **full)

    def _string(self, data: dict, key: str, *, default=_REQUIRED, choices: Iterable[str] | None = None) -> str:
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

    def unloading_error(self, sec: dict, prefix: str) -> float:
        """``{prefix}.unloading_error`` (default as declared), refused where it reads as a percentage.

        |δ| ≥ 1 cannot be a fraction (said with the fraction it likely means); PLAUSIBLE_DELTA < |δ| < 1
        is refused unless ``{prefix}.large_unloading_error = true`` says it is meant.
        """
        key = f"{prefix}.unloading_error"
        raw = sec.get("unloading_error")
        if (isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw)
                and 1 <= abs(raw) < 100):
            raise self.bad(key, raw, "a number > -1 and < 1",
                           hint=f"δ is a fraction, not a percentage: for {raw:g} % write {raw / 100:g}")
        delta = self.number(sec, key)
        meant = self.boolean(sec, f"{prefix}.large_unloading_error", default=False)
        if abs(delta) > PLAUSIBLE_DELTA and not meant:
            raise self.bad(key, raw, f"a fraction within ±{PLAUSIBLE_DELTA:g} (±{PLAUSIBLE_DELTA * 100:g} %)",
                           hint=f"δ is a fraction, not a percentage: {delta:g} means {delta * 100:g} %; for "
                                f"{delta:g} % write {delta / 100:g}, or set {prefix}.large_unloading_error = true "
                                f"if you mean {delta * 100:g} %")
        return delta

    def boolean(self, data: dict, key: str, *, default: bool | None = None) -> bool:
        """true or false; the default as declared for ``key`` unless given."""
        default = self.declared(key).default if default is None else default
        leaf = _leaf(key)
        v = data.get(leaf, default)
        if not isinstance(v, bool):
            raise self.bad(key, v, "true or false", hint=_type_hint(v, leaf, "boolean"))
        return v

    def vector(self, data: dict, key: str, n: int | None, **kw) -> np.ndarray:
        """A list of ``n`` numbers; item bounds, unit and default as declared for ``key`` unless given."""
        kw = self._fill(key, kw, item=True)
        return self._vector(data, key, n, **kw)

    def _vector(self, data: dict, key: str, n: int | None, *, unit: str = "", default=_REQUIRED, lo=None,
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
