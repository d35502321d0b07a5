"""Scenario keys as a study names them, and setting them on a parsed scenario.

A key is the dotted path of a value in the scenario's TOML, with 1-based
indices in brackets, as every scenario message writes it:
``rig.linear.bandwidth_hz``, ``rig.suspension[2].unloading_error`` (the second
``[[rig.suspension]]`` table), ``arm.links[3].mass``,
``trajectory.qdd_deg_s2[2]`` (the second element of that list). A study may
only vary a value the base scenario writes: a key the base does not hold is
an error with a did-you-mean among the keys it does hold at that level. A
named value that stands for a number varies as that number:
``target.gravity = "moon"`` is 1.62 m/s² (:data:`zerog.fields.TARGETS`).
"""

from __future__ import annotations

import copy
import difflib
import re

from ..errors import StudyError
from ..fields import TARGETS
from ..scenario import show_value

__all__ = ["parse_key", "get_value", "set_value", "applied", "KeyProblem"]

_PART = re.compile(r"([A-Za-z0-9_-]+)((?:\[\d+\])*)$")


#: A key that cannot be followed in the base scenario; the study reader adds file, line and key.
KeyProblem = StudyError


def parse_key(key: str) -> list[str | int]:
    """``"rig.suspension[2].unloading_error"`` → ``["rig", "suspension", 1, "unloading_error"]`` (0-based ints).

    >>> parse_key("trajectory.qdd_deg_s2[2]")
    ['trajectory', 'qdd_deg_s2', 1]
    """
    if not isinstance(key, str) or not key:
        raise KeyProblem("expected a dotted scenario key in quotes, e.g. \"rig.linear.bandwidth_hz\"")
    out: list[str | int] = []
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if not m:
            raise KeyProblem(f"{part!r} is not a key name or name[index]; expected a dotted key such as "
                             "\"rig.suspension[2].unloading_error\" (indices 1-based)")
        out.append(m.group(1))
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            i = int(idx)
            if i < 1:
                raise KeyProblem(f"index [{i}] in {key!r}: indices are 1-based; expected [1] or more")
            out.append(i - 1)
    return out


def _walk(data, path: list[str | int], key: str):
    """The container holding the last element of ``path``, and that element."""
    node = data
    done = ""
    for j, p in enumerate(path):
        last = j == len(path) - 1
        if isinstance(p, int):
            if not isinstance(node, list):
                raise KeyProblem(f"{done or 'the scenario'} is not a list in the base scenario, so [{p + 1}] cannot "
                                 "index it")
            if p >= len(node):
                raise KeyProblem(f"{done} has {len(node)} element{'s' if len(node) != 1 else ''} in the base "
                                 f"scenario; expected an index from 1 to {len(node)}")
            here = f"{done}[{p + 1}]"
        else:
            if not isinstance(node, dict):
                raise KeyProblem(f"{done} is a value, not a table, in the base scenario")
            if p not in node:
                close = difflib.get_close_matches(p, [str(k) for k in node], n=1, cutoff=0.6)
                hint = f" (did you mean {(done + '.' if done else '') + close[0]}?)" if close else ""
                where = f"[{done}]" if done else "its top level"
                have = ", ".join(sorted(str(k) for k in node))
                raise KeyProblem(f"the base scenario does not set {p!r} in {where}{hint}; expected a key it sets "
                                 f"({have}) — write the key in the base scenario to vary its default")
            here = f"{done}.{p}" if done else p
        if last:
            return node, p
        node = node[p]
        done = here
    raise KeyProblem("empty key")  # pragma: no cover


def _named_number(key: str, value):
    """The number a named value stands for at ``key`` (``target.gravity = "moon"`` → 1.62 m/s²), else None.

    Such a key varies like a number: the study reads the name's value and writes numbers."""
    if key == "target.gravity" and isinstance(value, str):
        return TARGETS.get(value.strip().lower())
    return None


def get_value(data: dict, key: str):
    """The value at ``key`` in the parsed scenario ``data``; KeyProblem if the base does not hold it. A named value
    that stands for a number (``target.gravity = "moon"``) is that number."""
    node, p = _walk(data, parse_key(key), key)
    named = _named_number(key, node[p])
    return node[p] if named is None else named


def set_value(data: dict, key: str, value) -> None:
    """Set ``key`` in ``data`` (in place) to ``value``; the key must already be there with a number."""
    node, p = _walk(data, parse_key(key), key)
    old = node[p]
    named = _named_number(key, old)
    if named is not None:
        old = named
    if isinstance(old, bool) or not isinstance(old, (int, float)):
        raise KeyProblem(f"holds {show_value(old)} in the base scenario, not a number; expected a key whose value "
                         "is a number (vary list elements one by one, e.g. key[2])")
    v = float(value)
    node[p] = int(v) if isinstance(old, int) and v.is_integer() else v


def applied(data: dict, values: dict[str, float]) -> dict:
    """A deep copy of ``data`` with every ``key: value`` of ``values`` set."""
    out = copy.deepcopy(data)
    for k, v in values.items():
        set_value(out, k, v)
    return out
