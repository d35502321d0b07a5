"""TOML text: values shown as TOML writes them, the line of every key, parse errors in plain words."""

from __future__ import annotations

import json
import math
import re
import tomllib

from ..errors import ScenarioError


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
                raise ScenarioError("newline in a basic string")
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
                    raise ScenarioError("not a key")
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
            raise ScenarioError(f"expected {tok!r}")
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
                raise ScenarioError("no progress")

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
                    raise ScenarioError("no progress")
        else:
            self.i = _SCALAR.match(s, self.i).end()


def key_lines(text: str) -> dict[str, int]:
    """Dotted key -> 1-based line, for TOML ``text`` that tomllib accepts (best effort).

    >>> key_lines("[arm]\\ncatalogue = 'paper'\\n[[arm.links]]\\nmass = 1.0\\n")["arm.links[1].mass"]
    4
    """
    return _Locator(text).scan()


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


# ---------------------------------------------------------------------------
# bounds on the text before it is parsed
# ---------------------------------------------------------------------------

#: Longest line a scenario may hold (characters); a waypoint table of 2000 postures fits on one.
MAX_LINE_CHARS = 65536
#: Most parts of a dotted key (``rig.rotation.bandwidth_hz`` has 3; a scenario needs at most 4).
MAX_KEY_PARTS = 16
#: Deepest nesting of brackets and braces (``[[arm.links]]`` is 2, a waypoint list 2).
MAX_NESTING = 32

# the tokens that matter outside strings and comments
_TOKENS = re.compile(r'"""|\'\'\'|["\'#\[\]{}=,.\n]')
_STRING_END = {
    '"': re.compile(r'(?:[^"\\\n]|\\.)*"'),
    "'": re.compile(r"[^'\n]*'"),
    '"""': re.compile(r'(?:[^"\\]|\\.|"(?!""))*""""{0,2}', re.S),
    "'''": re.compile(r"(?:[^']|'(?!''))*''''{0,2}", re.S),
}


def check_structure(text: str, file: str) -> None:
    """Refuse text whose shape would make the TOML parser work without bound, before it is parsed.

    Bounds (each a clean :class:`~zerog.errors.ScenarioError`, ``FILE:LINE: ...``):
    line length :data:`MAX_LINE_CHARS`, dotted-key length :data:`MAX_KEY_PARTS`
    and bracket nesting :data:`MAX_NESTING`. A 100 KB key of 50,000 dotted parts
    would otherwise make :mod:`tomllib` take gigabytes. The scan is linear and
    never rejects a scenario the bounds allow; anything it does not follow
    (an unclosed string) is left to the parser, which reports it.
    """
    for ln, line in enumerate(text.split("\n"), start=1):
        if len(line) > MAX_LINE_CHARS:
            raise ScenarioError(f"{file}:{ln}: a line of {len(line)} characters; expected lines of at most "
                                f"{MAX_LINE_CHARS} characters (a scenario needs far fewer)", file=file, line=ln)
    i, n, ln, dots, depth = 0, len(text), 1, 0, 0
    while True:
        m = _TOKENS.search(text, i)
        if m is None:
            return
        tok, i = m.group(), m.end()
        if tok in _STRING_END:
            e = _STRING_END[tok].match(text, i)
            if e is None:
                return  # an unclosed string: the parser says where
            ln += text.count("\n", i, e.end())
            i = e.end()
        elif tok == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif tok == ".":
            dots += 1
            if dots >= MAX_KEY_PARTS:
                raise ScenarioError(f"{file}:{ln}: a dotted key of more than {MAX_KEY_PARTS} parts; expected keys "
                                    f"of at most {MAX_KEY_PARTS} parts (a scenario's have at most 4, e.g. "
                                    "rig.rotation.bandwidth_hz)", file=file, line=ln)
        else:
            dots = 0
            if tok == "\n":
                ln += 1
            elif tok in "[{":
                depth += 1
                if depth > MAX_NESTING:
                    raise ScenarioError(f"{file}:{ln}: brackets nested more than {MAX_NESTING} deep; expected "
                                        f"tables and lists nested at most {MAX_NESTING} deep (a scenario needs 2)",
                                        file=file, line=ln)
            elif tok in "]}":
                depth = max(depth - 1, 0)
