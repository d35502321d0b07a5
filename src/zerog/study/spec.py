"""Study files: TOML in, a validated :class:`Study` out.

::

    name = "delta-sweep"
    description = "how accurate must the unloading be"
    base = "paper-rig"               # a built-in scenario, or a path relative to this file
    objectives = ["peak_error_fraction", "max_cable_angle_deg"]   # default: all the engine gives
    requirements = ["peak_error_fraction <= 0.01"]

    [set]                            # fixed changes to the base, for every scenario
    "trajectory.duration" = 5.0

    [plan]
    type = "grid"                    # grid | random | latin-hypercube | sobol | saltelli
    samples = 64                     # random, latin-hypercube, sobol: scenarios; saltelli: base samples N
    seed = 0
    chunk = 8                        # scenarios per task (default: about 4 tasks per worker)

    [[parameter]]                    # one per varied parameter
    key = "rig.linear.bandwidth_hz"  # the scenario key (1-based indices)
    range = { from = 1.0, to = 8.0, n = 8, spacing = "log" }

    [[parameter]]
    name = "delta"                   # a column name for several keys set together
    keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
    values = [-0.02, -0.01, -0.005, 0.0]

    [[parameter]]
    key = "rig.suspension[1].reflected_mass"
    scale = true                     # the values multiply the base's value
    distribution = { type = "truncated-normal", mean = 1.0, std = 0.1, low = 0.5, high = 1.5 }

    [engine]
    type = "auto"                    # auto | reference | batched
    dt = 0.001                       # s, the batched integrator's step (each row also runs at dt/2)
    tolerance = 1e-6                 # a row's estimated integration error, fraction of each joint's peak torque

    [analysis]
    tolerance = 1e-5                 # bisection tolerance on the one varied parameter, in its unit
    bisect = true

With a ``[rig]`` in the base, the field is the rig's: the base's ``[field]`` keys
the rig derives (unloading_error, suspended_links, added_mass, added_mass_model)
are dropped, so varying the rig varies the field with it.

A parameter is given by exactly one of ``values`` (a list), ``range`` (from, to, n,
spacing "linear" or "log") or ``distribution`` (``uniform``: low, high; ``normal``:
mean, std; ``truncated-normal``: mean, std, low, high). A grid crosses every
parameter's values (distributions are not allowed there); the other plans draw
points of the unit cube (numpy, scipy.stats.qmc or SALib, seeded by
``plan.seed``) and map them through each parameter: a range uniformly (log-uniformly
for spacing "log"), a list by index, a distribution by its inverse CDF.

Every error is a :class:`~zerog.errors.StudyError` naming the file, line, dotted
key, value and what was expected, as scenario messages do.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field as dc_field
from importlib import resources
from pathlib import Path
import numpy as np

from ..errors import ArgumentError, StudyError
from ..safeio import read_regular
from ..scenario import builtin_path as scenario_path, builtin_scenarios, key_lines, show_value
from .keys import KeyProblem, applied, get_value, set_value
from .objectives import FREE_FLOATING, OBJECTIVES, Requirement, columns, parse_requirement
from .batched import TOLERANCE

__all__ = ["Study", "Parameter", "Distribution", "load_study", "loads_study", "builtin_studies", "PLANS"]

PLANS = ("grid", "random", "latin-hypercube", "sobol", "saltelli")
ENGINES = ("auto", "reference", "batched")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                 "truncated-normal": ("mean", "std", "low", "high")}
_TOP = {"name", "description", "base", "objectives", "requirements", "set", "plan", "parameter", "engine", "analysis"}
MAX_SCENARIOS = 1_000_000
#: the largest study file (and base scenario file) read, bytes (README "Limits"; the built-ins are about 2 KiB)
MAX_STUDY_BYTES = 1024 * 1024
#: [field] keys a scenario with a [rig] derives from the rig (zerog.scenario.rigfield)
RIG_DERIVED_FIELD_KEYS = ("unloading_error", "suspended_links", "added_mass", "added_mass_model")


@dataclass(frozen=True)
class Distribution:
    kind: str  # uniform | normal | truncated-normal
    params: dict


@dataclass(frozen=True)
class Parameter:
    """A varied parameter: its column name, the scenario keys it sets, and how its values come."""

    name: str
    keys: tuple[str, ...]
    scale: bool = False
    values: tuple[float, ...] | None = None  # values, or the range's points
    spacing: str | None = None  # "linear" | "log" for a range
    bounds: tuple[float, float] | None = None  # a range's ends
    distribution: Distribution | None = None
    base_values: tuple[float, ...] = ()  # the base scenario's value of each key


@dataclass(frozen=True, eq=False)
class Study:
    name: str
    description: str
    file: str
    text: str
    sha256: str
    base: str  # as written
    base_file: str  # for messages
    base_dir: str | None
    base_data: dict  # the base scenario's TOML, with [set] applied
    parameters: tuple[Parameter, ...]
    plan: str
    samples: int | None
    seed: int
    chunk: int | None
    objectives: tuple[str, ...]
    requirements: tuple[Requirement, ...]
    engine: str
    dt: float
    tolerance: float | None
    bisect: bool
    lines: dict = dc_field(default_factory=dict, repr=False)
    engine_tolerance: float = 1e-6  # engine.tolerance: a batched row's estimated error, fraction of peak torque

    @property
    def has_rig(self) -> bool:
        return "rig" in self.base_data

    def scenario_data(self, values) -> dict:
        """The base scenario's TOML with one sample's parameter ``values`` (study units) set."""
        kv = {}
        for p, v in zip(self.parameters, values):
            for k, b in zip(p.keys, p.base_values):
                kv[k] = float(v) * b if p.scale else float(v)
        return applied(self.base_data, kv)

    def record(self) -> dict:
        """What study.json holds about the study itself."""
        return {"name": self.name, "file": self.file, "sha256": self.sha256, "text": self.text, "seed": self.seed,
                "plan": self.plan, "base": self.base, "parameters": [p.name for p in self.parameters]}


class _R:
    """Typed reads with the scenario messages' form."""

    def __init__(self, file: str, lines: dict):
        self.file, self.lines = file, lines

    def line(self, key):
        k = key
        while k:
            if k in self.lines:
                return self.lines[k]
            if k.endswith("]"):
                k = k[: k.rindex("[")]
            else:
                k = k.rsplit(".", 1)[0] if "." in k else ""
        return None

    def err(self, key: str, msg: str) -> StudyError:
        ln = self.line(key)
        where = f"{self.file}:{ln}: " if ln else f"{self.file}: "
        return StudyError(f"{where}{key}: {msg}" if key else f"{where}{msg}", file=self.file, key=key, line=ln)

    def bad(self, key: str, v, expected: str, hint: str = "") -> StudyError:
        ln = self.line(key)
        where = f"{self.file}:{ln}: " if ln else f"{self.file}: "
        return StudyError(f"{where}{key} = {show_value(v)}: expected {expected}" + (f" ({hint})" if hint else ""),
                          file=self.file, key=key, line=ln)

    def unknown(self, d: dict, prefix: str, allowed) -> None:
        for k in d:
            if k not in allowed:
                key = f"{prefix}.{k}" if prefix else k
                close = difflib.get_close_matches(k, sorted(allowed), n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise self.err(key, f"unknown key{hint}; expected one of: {', '.join(sorted(allowed))}")

    def number(self, d: dict, key: str, *, default=None, lo=None, lo_open=False, required=True, what="a number"):
        leaf = key.rsplit(".", 1)[-1]
        if leaf not in d:
            if default is None and required:
                ln = self.line(key)
                where = f"{self.file}:{ln}: " if ln else f"{self.file}: "
                raise StudyError(f"{where}{key} is missing: expected {what}", file=self.file, key=key, line=ln)
            return default
        v = d[leaf]
        ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(float(v))
        if ok and lo is not None:
            ok = float(v) > lo if lo_open else float(v) >= lo
        if not ok:
            raise self.bad(key, v, what, hint="a number without quotes" if isinstance(v, str) else "")
        return float(v)

    def integer(self, d: dict, key: str, *, default=None, lo=None, what="a whole number"):
        leaf = key.rsplit(".", 1)[-1]
        if leaf not in d:
            if default is None:
                raise self.err(key, f"is missing: expected {what}")
            return default
        v = d[leaf]
        if isinstance(v, bool) or not isinstance(v, int) or (lo is not None and v < lo):
            raise self.bad(key, v, what)
        return int(v)

    def string(self, d: dict, key: str, *, default=None, choices=None):
        leaf = key.rsplit(".", 1)[-1]
        if leaf not in d:
            if default is None:
                raise self.err(key, "is missing: expected " + (" or ".join(f'"{c}"' for c in choices) if choices
                                                               else "a text in quotes"))
            return default
        v = d[leaf]
        if not isinstance(v, str) or (choices is not None and v not in choices):
            close = difflib.get_close_matches(v, list(choices), n=1, cutoff=0.5) if isinstance(v, str) and choices else []
            exp = ("one of " + ", ".join(f'"{c}"' for c in choices)) if choices else "a text in quotes"
            raise self.bad(key, v, exp, hint=f'did you mean "{close[0]}"?' if close else "")
        return v

    def table(self, d: dict, key: str) -> dict:
        leaf = key.rsplit(".", 1)[-1]
        v = d.get(leaf, {})
        if not isinstance(v, dict):
            raise self.bad(key, v, f"a [{key}] table")
        return v


def _base(r: _R, data: dict, base_dir: Path | None, allow_outside: bool = False):
    """The base scenario's TOML (dict), its name in messages and its folder.

    As for a scenario's ``run.out``, a study reaches only into its own folder: a ``base`` path that is absolute,
    starts with ~ or climbs out with .. (symbolic links followed) is refused unless ``allow_outside``."""
    name = r.string(data, "base")
    if not name.strip() or any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise r.bad("base", name, "a built-in scenario name or a scenario file's path, without control characters")
    p = Path(name)
    if not p.suffix and name in builtin_scenarios():
        text = scenario_path(name).read_text(encoding="utf-8")
        return tomllib.loads(text), f"builtin:{name}", None
    folder = base_dir if base_dir is not None else Path.cwd()
    px = p.expanduser()
    path = px if px.is_absolute() else folder / px
    if not allow_outside:
        real, top = Path(os.path.realpath(path)), Path(os.path.realpath(folder))
        if top not in real.parents:
            raise r.bad("base", name, f"a built-in scenario or a scenario file inside the study's folder {top}",
                        hint=f"it leads to {real}; copy the scenario into the study's folder")
    if not path.exists():
        close = difflib.get_close_matches(name, builtin_scenarios(), n=1)
        hint = f'did you mean the built-in "{close[0]}"?' if close else ""
        raise r.bad("base", name, f"a built-in scenario ({', '.join(builtin_scenarios())}) or a scenario file "
                                  "(relative to the study file)", hint=hint or f"{path} does not exist")
    try:
        raw = read_regular(path, max_bytes=MAX_STUDY_BYTES, error=StudyError, expected="a scenario .toml file")
    except StudyError as e:
        raise r.bad("base", name, "a readable TOML scenario file", hint=str(e)) from None
    try:
        return tomllib.loads(raw.decode("utf-8")), str(path), str(path.parent)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise r.bad("base", name, "a readable TOML scenario file", hint=str(e)) from None


def _values_list(r: _R, v, key: str) -> tuple[float, ...]:
    if not isinstance(v, list):
        raise r.bad(key, v, "a list of numbers in brackets, e.g. [1.0, 2.0, 4.0]")
    if not v:
        raise r.bad(key, v, "a list of one or more numbers", hint="the list is empty: nothing to vary")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
            raise r.bad(f"{key}[{i + 1}]", x, "a finite number")
        out.append(float(x))
    return tuple(out)


def _range(r: _R, v, key: str):
    if not isinstance(v, dict):
        raise r.bad(key, v, "a table { from = A, to = B, n = N, spacing = \"linear\" | \"log\" }")
    r.unknown(v, key, {"from", "to", "n", "spacing"})
    a = r.number(v, f"{key}.from")
    b = r.number(v, f"{key}.to")
    n = r.integer(v, f"{key}.n", lo=1, what="a whole number of points ≥ 1")
    if n > MAX_SCENARIOS:  # before any point is made
        raise r.bad(f"{key}.n", n, f"a whole number of points ≤ {MAX_SCENARIOS} (a study makes at most "
                                   f"{MAX_SCENARIOS} scenarios)")
    if not math.isfinite(b - a):
        raise r.bad(f"{key}.to", v["to"], f"an end whose distance from from = {a:g} is a finite number",
                    hint="the range's span overflows the floating-point range")
    spacing = r.string(v, f"{key}.spacing", default="linear", choices=("linear", "log"))
    if a == b and n > 1:
        raise r.bad(f"{key}.to", v["to"], f"a number other than from = {a:g}",
                    hint=f"the range is empty: {n} points between {a:g} and {a:g}")
    if spacing == "log" and (a <= 0 or b <= 0):
        raise r.bad(f"{key}.from" if a <= 0 else f"{key}.to", a if a <= 0 else b, "a number > 0 for a log range")

    with np.errstate(all="ignore"):
        pts = np.geomspace(a, b, n) if spacing == "log" else np.linspace(a, b, n)
    if not np.isfinite(pts).all():
        raise r.bad(key, v, "a range whose points are finite numbers", hint="its points overflow the floating-point range")
    return tuple(float(x) for x in pts), spacing, (a, b)


def _distribution(r: _R, v, key: str) -> Distribution:
    if not isinstance(v, dict):
        raise r.bad(key, v, 'a table { type = "normal", mean = M, std = S } (or uniform, truncated-normal)')
    kind = r.string(v, f"{key}.type", choices=tuple(DISTRIBUTIONS))
    r.unknown(v, key, {"type", *DISTRIBUTIONS[kind]})
    ps = {p: r.number(v, f"{key}.{p}") for p in DISTRIBUTIONS[kind]}
    if "std" in ps and not ps["std"] > 0:
        raise r.bad(f"{key}.std", v["std"], "a spread > 0 (the standard deviation)",
                    hint="a negative or zero spread is no distribution")
    if "low" in ps and not ps["high"] > ps["low"]:
        raise r.bad(f"{key}.high", v["high"], f"a number > low = {ps['low']:g}", hint="the interval is empty")
    if "low" in ps and not math.isfinite(ps["high"] - ps["low"]):
        raise r.bad(f"{key}.high", v["high"], f"a number whose distance from low = {ps['low']:g} is finite",
                    hint="the interval's width overflows the floating-point range")
    if "std" in ps and not (math.isfinite(ps["mean"] + 10 * ps["std"]) and math.isfinite(ps["mean"] - 10 * ps["std"])):
        raise r.bad(f"{key}.std", v["std"], "a spread whose draws stay finite numbers",
                    hint="mean ± 10 std overflows the floating-point range")
    if kind == "truncated-normal" and not ps["low"] <= ps["mean"] <= ps["high"]:
        raise r.bad(f"{key}.mean", v["mean"], f"a mean within [low, high] = [{ps['low']:g}, {ps['high']:g}]")
    return Distribution(kind, ps)


def _parameter(r: _R, pd, i: int, base: dict, base_file: str, used: set) -> Parameter:
    key = f"parameter[{i}]"
    if not isinstance(pd, dict):
        raise r.bad(key, pd, "a [[parameter]] table")
    r.unknown(pd, key, {"key", "keys", "name", "scale", "values", "range", "distribution"})
    if ("key" in pd) == ("keys" in pd):
        raise r.err(key, "expected exactly one of key = \"...\" (one scenario key) or keys = [...] (several set "
                         "together)" + (", not both" if "key" in pd else ""))
    if "key" in pd:
        keys = (r.string(pd, f"{key}.key"),)
        kkey = [f"{key}.key"]
    else:
        ks = pd["keys"]
        if not isinstance(ks, list) or not ks or not all(isinstance(x, str) for x in ks):
            raise r.bad(f"{key}.keys", ks, "a list of one or more scenario keys in quotes")
        keys = tuple(ks)
        kkey = [f"{key}.keys[{j + 1}]" for j in range(len(ks))]
    base_values = []
    for k, kk in zip(keys, kkey):
        try:
            v = get_value(base, k)
            probe = copy.deepcopy(base)
            set_value(probe, k, 0.0 if not isinstance(v, bool) and isinstance(v, (int, float)) else v)
        except KeyProblem as e:
            raise r.bad(kk, k, f"a key of the base scenario {base_file}", hint=str(e)) from None
        if k in used:
            raise r.bad(kk, k, "a key no other parameter (or [set]) changes")
        used.add(k)
        base_values.append(float(v))
    name = r.string(pd, f"{key}.name", default=keys[0] if len(keys) == 1 else "")
    if not name:
        raise r.err(f"{key}.name", "is missing: expected a column name for the keys set together, e.g. name = \"delta\"")
    scale = pd.get("scale", False)
    if not isinstance(scale, bool):
        raise r.bad(f"{key}.scale", scale, "true or false")
    given = [k for k in ("values", "range", "distribution") if k in pd]
    if len(given) != 1:
        raise r.err(key, "expected exactly one of values = [...], range = {...} or distribution = {...}"
                    + (f"; found {', '.join(given)}" if given else ""))
    if "values" in pd:
        return Parameter(name, keys, scale, _values_list(r, pd["values"], f"{key}.values"), base_values=tuple(base_values))
    if "range" in pd:
        pts, spacing, bounds = _range(r, pd["range"], f"{key}.range")
        return Parameter(name, keys, scale, pts, spacing, bounds, base_values=tuple(base_values))
    return Parameter(name, keys, scale, distribution=_distribution(r, pd["distribution"], f"{key}.distribution"),
                     base_values=tuple(base_values))


def loads_study(text: str, *, file: str = "<text>", base_dir: str | Path | None = None,
                allow_outside: bool = False, check_base: bool = True) -> Study:
    """Parse and validate study TOML ``text`` (``file`` names it in messages; ``base_dir`` resolves ``base``, which
    must lie inside that folder, or the current one, unless ``allow_outside``).

    ``check_base=False`` leaves out the one check that loads the base scenario in full (the schema, the checks
    along its motion) and the requirements' columns, which depend on it: for listing the shipped studies."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", str(e))
        if m:
            ln = int(m.group(1))
            raise StudyError(f"{file}:{ln}:{m.group(2)}: invalid TOML: {str(e)[: m.start()]}", file=file,
                             line=ln) from None
        raise StudyError(f"{file}: invalid TOML: {e}", file=file) from None
    r = _R(file, key_lines(text))
    if not data:
        raise StudyError(f"{file}: holds no settings; expected base = \"SCENARIO\", a [plan] and one or more "
                         "[[parameter]] tables", file=file)
    r.unknown(data, "", _TOP)
    default_name = "study" if file.startswith("<") else Path(file.split(":", 1)[-1]).stem
    name = r.string(data, "name", default=default_name)
    if not name.strip() or any(c in name for c in "/\\:") or name in (".", "..") or len(name) > 100 or any(
            ord(c) < 32 or 127 <= ord(c) < 160 for c in name):
        raise r.bad("name", name, "a plain name of at most 100 characters, without / \\ or : or control characters "
                                  "(NUL, escape, new line, ...)")
    description = r.string(data, "description", default="")
    bdir = Path(base_dir) if base_dir is not None else None
    base, base_file, base_folder = _base(r, data, bdir, allow_outside)
    if "rig" in base and isinstance(base.get("field"), dict):
        # with a [rig] the field is the rig's (zerog.scenario.rigfield): the derived keys the base repeats
        # would disagree with a varied rig, so they are left to the rig
        for k in RIG_DERIVED_FIELD_KEYS:
            base["field"].pop(k, None)
    used: set = set()
    fixed = r.table(data, "set")
    for k, v in fixed.items():
        kk = f'set."{k}"'
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise r.bad(kk, v, "a number")
        try:
            set_value(base, k, v)
        except KeyProblem as e:
            raise r.bad(kk, v, f"a number for a key of the base scenario {base_file}", hint=str(e)) from None
        used.add(k)
    raw = data.get("parameter")
    if raw is None:
        raise r.err("parameter", "is missing: expected one or more [[parameter]] tables (key and values, range or "
                                 "distribution)")
    if not isinstance(raw, list) or not raw:
        raise r.bad("parameter", raw, "one or more [[parameter]] tables")
    params = tuple(_parameter(r, pd, i, base, base_file, used) for i, pd in enumerate(raw, start=1))
    names = [p.name for p in params]
    for i, nm in enumerate(names):
        if nm in names[:i]:
            raise r.bad(f"parameter[{i + 1}].name", nm, "a column name no other parameter has")
        if _reserved(nm):
            raise r.bad(f"parameter[{i + 1}].{'name' if 'name' in raw[i] else 'key'}", nm,
                        "a column name the results do not use already",
                        hint=f"{', '.join(RESERVED_COLUMNS)} and the objectives' columns are the study's own; "
                             "choose another name = \"...\"")
    plan_t = r.table(data, "plan")
    r.unknown(plan_t, "plan", {"type", "samples", "seed", "chunk"})
    plan = r.string(plan_t, "plan.type", default="grid", choices=PLANS)
    seed = r.integer(plan_t, "plan.seed", default=0, lo=0, what="a whole number ≥ 0")
    chunk = r.integer(plan_t, "plan.chunk", default=0, lo=1, what="a whole number of scenarios ≥ 1") if "chunk" in plan_t else None
    samples = None
    if plan == "grid":
        if "samples" in plan_t:
            raise r.err("plan.samples", "a grid crosses every parameter's values; expected no samples with "
                                        "type = \"grid\" (or another plan type)")
        for i, p in enumerate(params, start=1):
            if p.distribution is not None:
                raise r.err(f"parameter[{i}].distribution", "a grid needs values or a range for every parameter; "
                                                           "expected values = [...] or range = {...}, or a random, "
                                                           "latin-hypercube, sobol or saltelli plan")
        total = math.prod(len(p.values) for p in params)
    else:
        samples = r.integer(plan_t, "plan.samples", lo=1, what="a whole number of samples ≥ 1")
        if plan == "saltelli" and len(params) < 1:
            raise r.err("parameter", "expected at least one parameter for a Saltelli plan")
        total = samples * (len(params) + 2) if plan == "saltelli" else samples
    if total > MAX_SCENARIOS:
        raise r.err("plan", f"asks for {total} scenarios; expected at most {MAX_SCENARIOS}")
    objectives = data.get("objectives")
    orbit_t = base.get("orbit")
    floating = isinstance(orbit_t, dict) and orbit_t.get("base") == "free-floating"
    if objectives is None:
        objectives = tuple(o for o, (_, _, rig_only) in OBJECTIVES.items()
                           if ("rig" in base or not rig_only) and (floating or o not in FREE_FLOATING))
    else:
        if not isinstance(objectives, list) or not objectives:
            raise r.bad("objectives", objectives, "a list of objective names, e.g. [\"peak_error_fraction\"]")
        for i, o in enumerate(objectives, start=1):
            if o not in OBJECTIVES:
                close = difflib.get_close_matches(str(o), list(OBJECTIVES), n=1, cutoff=0.5)
                raise r.bad(f"objectives[{i}]", o, "one of: " + ", ".join(OBJECTIVES),
                            hint=f'did you mean "{close[0]}"?' if close else "")
            if OBJECTIVES[o][2] and "rig" not in base:
                raise r.bad(f"objectives[{i}]", o, "an objective of a scenario without a rig",
                            hint=f"the base {base_file} has no [rig] section")
            if o in FREE_FLOATING and not floating:
                raise r.bad(f"objectives[{i}]", o, "an objective of a scenario on a fixed base",
                            hint=f'the base {base_file} has no [orbit] base = "free-floating"')
        objectives = tuple(dict.fromkeys(objectives))
    reqs = []
    rq = data.get("requirements", [])
    if not isinstance(rq, list):
        raise r.bad("requirements", rq, 'a list of texts, e.g. ["peak_error_fraction <= 0.01"]')
    for i, t in enumerate(rq, start=1):
        try:
            req = parse_requirement(t)
        except ValueError as e:
            raise r.bad(f"requirements[{i}]", t, str(e).removeprefix("expected ")) from None
        if req.objective not in objectives:
            raise r.bad(f"requirements[{i}]", t, f"a requirement on an objective the study computes ({', '.join(objectives)})",
                        hint=f"add \"{req.objective}\" to objectives")
        reqs.append(req)
    eng = r.table(data, "engine")
    r.unknown(eng, "engine", {"type", "dt", "tolerance"})
    engine = r.string(eng, "engine.type", default="auto", choices=ENGINES)
    dt = r.number(eng, "engine.dt", default=1e-3, lo=0.0, lo_open=True, what="a step > 0 in s")
    if dt > 0.1:
        raise r.bad("engine.dt", dt, "a step of at most 0.1 s")

    etol = r.number(eng, "engine.tolerance", default=TOLERANCE, lo=0.0, lo_open=True,
                    what="a fraction of each joint's peak torque > 0, e.g. 1e-6")
    an = r.table(data, "analysis")
    r.unknown(an, "analysis", {"tolerance", "bisect"})
    tol = r.number(an, "analysis.tolerance", default=None, required=False, lo=0.0, lo_open=True,
                   what="a tolerance > 0 in the parameter's unit")
    bisect = an.get("bisect", True)
    if not isinstance(bisect, bool):
        raise r.bad("analysis.bisect", bisect, "true or false")
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    st = Study(name, description, file, text, sha, data["base"], base_file, base_folder, base, params, plan, samples,
               seed, chunk, objectives, tuple(reqs), engine, dt, tol, bisect, r.lines, engine_tolerance=etol)
    if not check_base:
        return st
    # the base scenario itself (with [set]) must be valid
    from ..errors import ZerogError
    from ..scenario import from_data  # lazy: kept out of zerog studies

    try:
        sc = from_data(copy.deepcopy(base), file=base_file, base=base_folder)
    except ZerogError as e:
        raise StudyError(f"{file}: the base scenario (with [set] applied) is invalid: {e}", file=file) from None
    _check_requirement_columns(r, st, sc)
    return st


#: columns every study's results have besides the parameters and objectives (zerog.study.engine, .execute)
RESERVED_COLUMNS = ("id", "status", "wall_time_s", "engine", "origin", "integration_error_est", "engine_dt_s")


def _reserved(name: str) -> bool:
    """Whether a parameter's column ``name`` is one the results use already: a fixed column, an objective or
    one of an objective's columns (``NAME_jJ``, ``NAME_linkK``, ``NAME_rotation``)."""
    if name in RESERVED_COLUMNS or name in OBJECTIVES:
        return True
    m = re.fullmatch(r"(.+)_(j\d+|link\d+|rotation)", name)
    return bool(m) and m.group(1) in OBJECTIVES


def _check_requirement_columns(r: _R, st: Study, sc) -> None:
    """A requirement naming one column (``peak_error_fraction_j9``) must name a column the study makes."""
    n = sc.arm.n
    cables = tuple(s.link for s in sc.rig.suspensions) if sc.rig is not None else ()
    for i, req in enumerate(st.requirements, start=1):
        if req.column is None:
            continue
        have = columns(req.objective, n, cables)
        if req.column not in have:
            raise r.bad(f"requirements[{i}]", req.text,
                        f"a requirement on a column the study makes ({', '.join(have)})",
                        hint=f"the base {st.base_file} has {n} joints and "
                             f"{len(cables)} cable(s); {req.column} is not among them")


def builtin_path(name: str):
    return resources.files("zerog.study").joinpath("builtin", f"{name}.toml")


def builtin_studies() -> list[str]:
    """Names of the studies shipped inside the package."""
    d = resources.files("zerog.study").joinpath("builtin")
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml"))


def load_study(path_or_name: str | Path, *, allow_outside: bool = False, check_base: bool = True) -> Study:
    """Load a study file, or a built-in study by name (``"paper-rig-requirements"``); ``check_base`` as
    :func:`loads_study`'s.

    Only a regular file of at most :data:`MAX_STUDY_BYTES` is read (a FIFO, a device or a larger file is refused
    before it is read); its ``base`` must lie inside its folder unless ``allow_outside``."""
    if isinstance(path_or_name, bytes) or not isinstance(path_or_name, (str, os.PathLike)):
        raise ArgumentError(f"study {path_or_name!r} ({type(path_or_name).__name__}); expected a str or pathlib.Path")
    p = Path(path_or_name)
    if not p.suffix and not p.exists() and str(path_or_name) in builtin_studies():
        return loads_study(builtin_path(str(path_or_name)).read_text(encoding="utf-8"), file=f"builtin:{path_or_name}",
                           check_base=check_base)
    if not p.exists():
        close = difflib.get_close_matches(p.stem, builtin_studies(), n=1)
        hint = f" (did you mean the built-in {close[0]!r}?)" if close else ""
        raise StudyError(f"{p}: no such file{hint}; expected a study .toml file or a built-in name "
                         f"({', '.join(builtin_studies())})", file=str(p))
    raw = read_regular(p, max_bytes=MAX_STUDY_BYTES, error=StudyError, expected="a study .toml file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise StudyError(f"{p}: byte {e.start} is not UTF-8 text; expected a study .toml file", file=str(p)) from None
    return loads_study(text.removeprefix("\ufeff"), file=str(p), base_dir=p.parent, allow_outside=allow_outside,
                       check_base=check_base)


def dumps_record(st: Study) -> str:
    return json.dumps(st.record(), indent=2)
