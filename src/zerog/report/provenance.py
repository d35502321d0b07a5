"""Where a run's figures came from: the scenario text and its SHA-256, the code and engine versions, the machine, the date.

:func:`provenance` is the ``provenance`` section of a run's summary.json. The HTML report
(:mod:`zerog.report.html`) shows it as it was recorded when the run was made, never the
versions installed when the report is written, so a report of a folder is the same whoever
writes it, and says what made the figures.

Versions come from the installed distributions' metadata (:mod:`importlib.metadata`), so
nothing is imported to read them; zerog's commit is ``git rev-parse HEAD`` of the checkout
the package was imported from, where it is one (else "").
"""

from __future__ import annotations

import datetime
import hashlib
import os
import platform
import subprocess
import sys

import numpy as np
from importlib import metadata
from pathlib import Path
from .. import __version__

__all__ = ["provenance", "geometry", "DISTRIBUTIONS", "code_commit"]

#: The distributions whose versions a run records (the engines and the numerical libraries its figures rest on).
DISTRIBUTIONS = ("numpy", "numba", "scipy", "sympy", "mujoco", "matplotlib", "pydantic")


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def code_commit() -> dict:
    """{"commit": 40 hex digits or "", "modified": whether tracked files differ from it} of zerog's checkout."""
    here = Path(__file__).resolve().parent
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, env=env)
        if head.returncode != 0:
            return {"commit": "", "modified": False}
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--", "."],
                               capture_output=True, text=True, timeout=10, env=env)
        return {"commit": head.stdout.strip(), "modified": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "", "modified": False}


def provenance(sc, *, now: datetime.datetime | None = None) -> dict:
    """The ``provenance`` section of summary.json for scenario ``sc`` (a :class:`zerog.scenario.Scenario`).

    scenario : its source (path or ``builtin:NAME``), its TOML text as read (UTF-8) and the text's SHA-256
    zerog : version, commit, whether the checkout was modified
    python, platform, machine : the interpreter and the machine
    versions : distribution -> version (:data:`DISTRIBUTIONS`)
    date_utc : when the run was made (ISO 8601, seconds, UTC)
    """
    text = getattr(sc, "text", "") or ""
    now = now or datetime.datetime.now(datetime.timezone.utc)
    return {
        "scenario": {"source": sc.source, "text": text,
                     "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest() if text else ""},
        "zerog": {"version": __version__, **code_commit()},
        "python": f"{platform.python_implementation()} {platform.python_version()}",
        "platform": platform.platform(),
        "machine": platform.machine(),
        "executable_bits": 64 if sys.maxsize > 2 ** 32 else 32,
        "versions": {name: _version(name) for name in DISTRIBUTIONS},
        "date_utc": now.astimezone(datetime.timezone.utc).replace(microsecond=0).isoformat(),
    }


def geometry(sc) -> dict:
    """The ``geometry`` section of summary.json: what the report's 3-D view is drawn from.

    arm : convention, base (4×4, m), and per link its D-H row (a m, alpha rad, d m, theta rad), joint type,
        centre of mass (m, in its link frame) and name; the joint variable adds to theta or d
    rig (a run with a rig) : pivot (x, y of the boom's axis, m), top (world height of the carriage pulleys, m),
        psi_offset (rad), and per suspension its link (1-based), point (m, in the link's frame) and lateral
        offset of its carriage track (m) (:class:`zerog.rig.geometry.RigGeometry`); the servos' speed limits
        rotation_v_max_rad_s, linear_v_max_m_s (None: no limit)
    """
    arm = sc.arm
    out = {"arm": {"convention": arm.convention, "base": np.asarray(arm.base, dtype=float).tolist(),
                   "links": [{"a": float(lk.a), "alpha": float(lk.alpha), "d": float(lk.d), "theta": float(lk.theta),
                              "joint": lk.joint, "com": [float(c) for c in lk.com], "name": lk.name or ""}
                             for lk in arm.links]}}
    rig = getattr(sc, "rig", None)
    if rig is not None:
        from ..rig.geometry import RigGeometry  # lazy: loads numba

        q0 = np.asarray(sc.trajectory(sc.t[0])[0], dtype=float)
        g = RigGeometry(arm, rig, q0)
        lim = {k: (float(v) if v is not None and np.isfinite(float(v)) else None)
               for k, v in (("rotation_v_max_rad_s", getattr(rig.rotation, "v_max", None)),
                            ("linear_v_max_m_s", getattr(rig.linear, "v_max", None)))}
        out["rig"] = {"pivot": [float(x) for x in g.pivot], "top": float(g.top), "psi_offset": float(g.psi_offset),
                      **lim,
                      "suspensions": [{"link": int(k) + 1, "point": [float(x) for x in p], "lateral": float(y)}
                                      for k, p, y in zip(g.links, g.points, g.lateral)]}
    return out
