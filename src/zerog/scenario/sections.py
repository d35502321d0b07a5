"""The [arm] and [field] sections, and joint vectors with degrees at the edge."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache
from typing import Any

import numpy as np

from ..arm import Arm, Link
from ..arms import CATALOGUE, get_arm, paper_arm
from ..errors import ZerogError
from ..fields import TARGETS, Field, Ground, Offload, Orbit
from .reader import DEG, _choices_text, _number_text, _Reader, _type_hint, _vector_text
from .schema import ACC_G, allowed, variants
from .text import show_value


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
    per = "(one per joint)"
    if dg:  # bounds as declared; "positive" ones are declared > 0
        v = r.vector(sec, f"{prefix}.{deg_key}", arm.n, unit=_joint_unit(arm, kind, True), per=per)
        return np.where(arm.revolute, v * DEG, v)
    if default is not None and not si:
        return np.asarray(default, dtype=float)
    if not si:
        raise r.missing(f"{prefix}.{deg_key}", f"{_vector_text(arm.n, _joint_unit(arm, kind, True), per)} "
                                               f"(or {base} in {_joint_unit(arm, kind, False)})")
    return r.vector(sec, f"{prefix}.{base}", arm.n, unit=_joint_unit(arm, kind, False), per=per)


# ---------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------



def _strip_who(msg: str, name: str) -> str:
    for who in (f"link ({name!r}): ", "link (unnamed): "):
        if msg.startswith(who):
            msg = msg[len(who):]
    return (msg.replace("waive={'triangle'}", 'waive = ["triangle"]')
               .replace("waive={'massless-inertia'}", 'waive = ["massless-inertia"]'))


def _arm(r: _Reader, data: dict) -> Arm:
    sec = r.table(data, "arm", what='an [arm] table with catalogue = NAME or [[arm.links]] tables')
    r.unknown(sec, "arm", r.allowed("arm"))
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
    for k in JOINT_KEYS:
        if k in sec:
            raise r.err(f"arm.{k}", f"applies to a catalogue arm only; expected arm.links[k].{k} in each "
                                    "[[arm.links]] table instead")
    links_data = sec["links"]
    if not isinstance(links_data, list) or not links_data:
        raise r.bad("arm.links", links_data, "one or more [[arm.links]] tables, one per link from the base")
    for k, x in enumerate(links_data, start=1):
        if not isinstance(x, dict):
            raise r.bad(f"arm.links[{k}]", x, "a table of the link's D-H row and mass ([[arm.links]])")
    convention = r.string(sec, "arm.convention")
    links = []
    for i, ld in enumerate(links_data, start=1):
        links.append(_link(r, ld, i))
    name = r.string(sec, "arm.name", default="custom")
    try:
        return Arm(links, convention=convention, name=name)
    except ZerogError as e:
        raise r.err("arm", str(e)) from None


@lru_cache(maxsize=256)
def _paper_arm(kw: tuple) -> Arm:
    """paper_arm(**kw), built once per set of overrides (an Arm is immutable; a study builds many scenarios)."""
    return paper_arm(**dict(kw))


def _catalogue_arm(r: _Reader, sec: dict) -> Arm:
    name = r.string(sec, "arm.catalogue")
    if "convention" in sec:
        hint = ' (for the PUMA 560 in modified D-H: catalogue = "puma560-mdh")' if name.startswith("puma") else ""
        raise r.err("arm.convention", f"applies to [[arm.links]] only: the catalogue arm {name!r} comes with its own "
                                      f"convention; expected no arm.convention here{hint}")
    params = r.table(sec, "arm.parameters", required=False)
    if params and name != "paper":
        raise r.err("arm.parameters", f"overrides apply to the 'paper' arm only; expected no [arm.parameters] for {name!r}")
    if name == "paper":
        r.unknown(params, "arm.parameters", r.allowed("arm.parameters"))
        kw = {}
        for k in r.allowed("arm.parameters"):
            if k not in params:
                continue
            kw[k] = r.number(params, f"arm.parameters.{k}")
        try:
            arm = _paper_arm(tuple(sorted(kw.items())))
        except ZerogError as e:
            raise r.err("arm.parameters", str(e)) from None
    else:
        arm = get_arm(name)
    if "name" in sec:
        arm = replace(arm, name=r.string(sec, "arm.name"))
    per_joint = {k: r.vector(sec, f"arm.{k}", arm.n, per="(one per joint)") for k in JOINT_KEYS if k in sec}
    if per_joint:
        links = tuple(replace(lk, **{k: float(v[j]) for k, v in per_joint.items()}) for j, lk in enumerate(arm.links))
        arm = replace(arm, links=links)
    return arm


#: Per-joint keys of a link (``arm.links[k].KEY``), or of a catalogue arm as lists (``arm.KEY``): friction, the torque
#: offset, speed and acceleration limits (:class:`zerog.arm.Link`'s fields of the same names).
JOINT_KEYS = ("viscous", "coulomb", "torque_offset", "velocity_limit", "acceleration_limit")


def _link(r: _Reader, ld: dict, i: int) -> Link:
    p = f"arm.links[{i}]"
    r.unknown(ld, p, r.allowed("arm.links[]"))
    joint = r.string(ld, f"{p}.joint")
    name = r.string(ld, f"{p}.name", default=f"link {i}")
    kw: dict[str, Any] = {"joint": joint, "name": name}
    for k in ("a", "d"):
        kw[k] = r.number(ld, f"{p}.{k}")
    for k in ("alpha", "theta"):
        if k in ld and f"{k}_deg" in ld:
            raise r.err(f"{p}.{k}", f"is given twice, as {k} and as {k}_deg; expected only one of them")
        if f"{k}_deg" in ld:
            key = f"{p}.{k}_deg"
            x = r.number(ld, key)
            for rad, shown in ((math.pi / 2, "π/2"), (math.pi, "π"), (math.pi / 4, "π/4")):
                if abs(abs(x) - rad) < 1e-3:
                    r.note(key, f"{x:g}° looks like {'-' if x < 0 else ''}{shown} in radians; if you meant "
                                f"{'-' if x < 0 else ''}{shown} rad, write {k} = {x:g} (or {k}_deg = {math.degrees(x):g})")
            kw[k] = x * DEG
        elif k in ld:
            v = ld[k]
            key = f"{p}.{k}"
            top = r.declared(key).hi
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and abs(v) > top:
                raise r.bad(key, v, _number_text(None, None, False, False, "rad", top),
                            hint=f"{v:g} looks like degrees: write {k}_deg = {v:g}")
            kw[k] = r.number(ld, key)
        else:
            kw[k] = 0.0
    kw["mass"] = r.number(ld, f"{p}.mass")
    for k in JOINT_KEYS:
        if k in ld:
            kw[k] = r.number(ld, f"{p}.{k}")
    kw["com"] = tuple(r.vector(ld, f"{p}.com", 3, per="(x, y, z in link frame i)"))
    if "inertia" in ld:
        iv = ld["inertia"]
        key = f"{p}.inertia"
        what = "a 3×3 matrix, 6 numbers (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or 3 (Ixx, Iyy, Izz), in kg·m²"
        ib = r.item_bounds(key)
        if isinstance(iv, list) and any(isinstance(row, list) for row in iv):  # a matrix, row by row
            if len(iv) != 3:
                raise r.bad(key, iv, what, hint=f"found {len(iv)} rows")
            kw["inertia"] = np.array([r.vector_value(row, f"{key}[{k + 1}]", 3, unit="kg·m²", **ib)
                                      for k, row in enumerate(iv)])
        else:
            if not isinstance(iv, list) or len(iv) not in (3, 6):
                raise r.bad(key, iv, what)
            kw["inertia"] = r.vector_value(iv, key, None, unit="kg·m²", **ib)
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
        lim = r.vector_value(raw, lim_key, 2, unit=unit, per="[lower, upper]", **r.item_bounds(lim_key))
        if not lim[0] < lim[1]:
            raise r.bad(lim_key, raw, f"[lower, upper] with lower < upper, in {unit}",
                        hint="swap them" if lim[0] > lim[1] else "a joint that does not move is not a joint")
        kw["limits"] = tuple(lim * DEG) if (deg and joint == "revolute") else tuple(lim)
        r.limit_keys[i - 1] = lim_key
    if "waive" in ld:
        w = ld["waive"]
        key = f"{p}.waive"
        names = r.declared(key).choices
        if not isinstance(w, list):
            raise r.bad(key, w, f"a list of check names from {_choices_text(names)}")
        for k, x in enumerate(w, start=1):
            r.string_value(x, f"{key}[{k}]", choices=names)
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


def _field(r: _Reader, data: dict, arm: Arm) -> Field:
    sec = r.table(data, "field", what='a [field] table with type = "orbit", "ground" or "offload"')
    kinds = variants("field")
    kind = r.string(sec, "field.type", choices=set(kinds))
    r.variants["field"] = kind
    keys = {k: allowed("field", k) for k in kinds}
    elsewhere = {k: (f"{'an' if kind == 'orbit' else 'a'} {kind} field has no {k} (only an offload field does)" if k != "g" else
                     "an orbit field has no g (there is no gravity in orbit)")
                 for k in keys["offload"] - keys[kind]}
    r.unknown(sec, "field", keys[kind], elsewhere=elsewhere)
    if kind == "orbit":
        return Orbit()
    g = r.number(sec, "field.g")
    if kind == "ground":
        return Ground(g)
    delta = r.unloading_error(sec, "field")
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
        M = tuple(r.vector(sec, "field.added_mass", arm.n, per="(one per link)"))
        for i, m in enumerate(M):
            if m > 0 and i not in suspended:
                raise r.bad(f"field.added_mass[{i + 1}]", am[i], "0: link {} is not in suspended_links".format(i + 1),
                            hint="add the link to field.suspended_links or set its added mass to 0")
    else:
        raise r.bad("field.added_mass", am, f'"match" or a list of {arm.n} masses in kg')
    model = r.string(sec, "field.added_mass_model")
    g_t = r.target_g
    if g_t > 0 and not g_t < g:
        raise r.bad("field.g", g, f"a gravity above the target's {g_t:g} m/s² ([target] gravity): an offload carries "
                                  "the weight the target does not have")
    try:
        if g_t > 0:  # δ in the file is against the target load, (m + M)·g − m·g_t (zerog.fields.weight_error)
            return Offload.to_target(arm, added_mass=M, unloading_error=delta, g=g, target_g=g_t,
                                     suspended=suspended, added_mass_model=model)
        return Offload(added_mass=M, unloading_error=delta, g=g, suspended=suspended, added_mass_model=model)
    except ZerogError as e:  # pragma: no cover - every value is checked above
        raise r.err("field", str(e)) from None


def target_section(r: _Reader, data: dict) -> float:
    """g_t in m/s² of the ``[target]`` table (0, orbit, when it is absent): a name or a number."""
    sec = r.table(data, "target", required=False)
    r.unknown(sec, "target", r.allowed("target"))
    if "gravity" not in sec:
        return 0.0
    v = sec["gravity"]
    if isinstance(v, str):
        return TARGETS[r.string_value(v, "target.gravity", choices=tuple(TARGETS))]
    return r.number_value(v, "target.gravity", lo=0.0, hi=ACC_G, unit="m/s²")
