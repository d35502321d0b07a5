"""One ground test, one field: with a [rig], the compound field is the rig's (``Rig.field(arm, g)``).

Rule (stated in docs/scenario-reference.md): beside a ``[rig]`` the ``[field]``
table may be left out or hold ``type = "offload"`` and ``g``; any of
``unloading_error``, ``suspended_links``, ``added_mass``, ``added_mass_model``
given there must equal what the rig derives (to 1e-12), else the file is
refused naming both keys and both values. The derived field is the scenario's
field everywhere (model, MuJoCo, orbit and 1 g comparisons).
"""

from __future__ import annotations

import re

import numpy as np

from ..arm import Arm
from ..errors import ZerogError
from ..fields import Offload
from .reader import _Reader
from .text import show_value

TOL = 1e-12


def _list(x) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in x) + "]"


def rig_field(r: _Reader, data: dict, arm: Arm) -> tuple[Offload, object]:
    """The rig (``zerog.rig.Rig``) of ``data['rig']`` and the field it derives, checked against ``[field]``."""
    from ..rig.config import parse_rig  # lazy: not loaded by zerog check, run paper

    sec = r.table(data, "field", required=False)
    if sec:
        kind = r.string(sec, "field.type", choices={"offload"}, default="offload")
        r.variants["field"] = kind
        r.unknown(sec, "field", r.allowed("field"))
    r.variants["field"] = "offload"
    g = r.number(sec, "field.g") if sec else r.declared("field.g").default
    if not g > 0:
        raise r.bad("field.g", sec.get("g"), "a number > 0, in m/s² (a rig carries weight)")
    rig = parse_rig(r, data, arm, g)
    by_link = {sp.link: i for i, sp in enumerate(rig.suspensions, start=1)}  # 0-based link -> table number
    try:
        f = rig.field(arm, g, target_g=r.target_g)
    except ZerogError as e:  # name the suspension of the link it is about
        m = re.search(r"link (\d+)", str(e))
        i = by_link.get(int(m.group(1)) - 1) if m else None
        raise r.err(f"rig.suspension[{i}]" if i else "rig", str(e)) from None

    def disagree(key: str, value, derived: str, source: str):
        return r.bad(key, value, f"what the rig derives, {derived} ({source}); with a [rig] the field comes from "
                                 f"the rig: leave {key} out or make the two agree", hint="")

    if "unloading_error" in sec:
        given = r.unloading_error(sec, "field")
        ds = list(f.target_errors(arm))  # against the target load, as the file's δ are
        for k in f.suspended:
            if abs(ds[k] - given) > TOL:
                i = by_link[k]
                src = (f"rig.suspension[{i}].unloading_error = {show_value(data['rig']['suspension'][i - 1].get('unloading_error', 0.0))}"
                       if "unloading_error" in data["rig"]["suspension"][i - 1] else f"rig.suspension[{i}]'s unloader")
                raise disagree("field.unloading_error", sec["unloading_error"],
                               f"δ = {ds[k]:.6g} for link {k + 1}", src)
    if "suspended_links" in sec:
        s = sec["suspended_links"]
        rig_links = sorted(k + 1 for k in f.suspended)
        if isinstance(s, list):
            for k, x in enumerate(s, start=1):
                if isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= arm.n:
                    raise r.bad(f"field.suspended_links[{k}]", x, f"a link number from 1 to {arm.n}")
        if not isinstance(s, list) or sorted(s) != rig_links:
            raise disagree("field.suspended_links", s, f"links {rig_links}",
                           f"rig.suspension[].link = {', '.join(str(k) for k in rig_links)}")
    if "added_mass" in sec or "added_mass_model" in sec:
        model = r.string(sec, "field.added_mass_model")
        am = sec.get("added_mass", "match")
        if am == "match":
            M = np.array([arm.links[k].mass if k in f.suspended else 0.0 for k in range(arm.n)])
        else:
            M = r.vector(sec, "field.added_mass", arm.n, per="(one per link)")
        hooks, refl = np.asarray(f.added_mass), np.asarray(f.reflected_mass if f.reflected_mass is not None else
                                                          np.zeros(arm.n))
        want_hooks, want_refl = (M, np.zeros(arm.n)) if model == "comoving" else (np.zeros(arm.n), M)
        key = "field.added_mass" if "added_mass" in sec else "field.added_mass_model"
        if np.max(np.abs(hooks - want_hooks)) > TOL or np.max(np.abs(refl - want_refl)) > TOL:
            raise disagree(key, sec.get("added_mass", sec.get("added_mass_model")),
                           f"hook masses {_list(hooks)} kg moving with the links and reflected masses {_list(refl)} kg "
                           f"along the cables",
                           "rig.suspension[].hook_mass and reflected_mass")
    return f, rig
