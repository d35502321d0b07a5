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

The package, one concept a module: :mod:`.text` (TOML text: values shown as
written, the line of each key, parse errors), :mod:`.reader` (typed readers
and the wording of every message), :mod:`.sections` ([arm], [field]),
:mod:`.motion` ([trajectory], [run], checks along the motion) and
:mod:`.loading` (files in, :class:`Scenario` out).
"""

from __future__ import annotations

from .._lazy import lazy_names

from ..errors import ScenarioError
from .builtin import builtin_descriptions, builtin_path, builtin_scenarios

#: Where each name lives; loaded on first use (PEP 562): the schema (pydantic) and the checks along the motion
#: load only when a scenario is read, not for ``zerog scenarios``.
_LAZY = {**{n: ".loading" for n in ("MAX_DEPTH", "Scenario", "describe", "from_data", "load", "loads_text",
                                    "preflight")},
         "MAX_FILE_BYTES": ".reader", "MAX_SAMPLES": ".schema", "key_lines": ".text", "show_value": ".text"}

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__all__ = [
    "Scenario",
    "ScenarioError",
    "load",
    "loads_text",
    "from_data",
    "builtin_scenarios",
    "builtin_path",
    "builtin_descriptions",
    "describe",
    "preflight",
    "key_lines",
    "show_value",
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_SAMPLES",
]
