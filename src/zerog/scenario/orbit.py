"""The ``[orbit]`` table: the arm's base on orbit, held fixed (the default) or a free-floating spacecraft."""

from __future__ import annotations

import math

import numpy as np

from ..errors import SpacecraftError
from ..spacecraft import Spacecraft
from .reader import _Reader

_SPACECRAFT_KEYS = ("mass", "inertia", "com", "mount", "mount_rpy_deg", "step")


def _rpy(deg) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) of (roll, pitch, yaw) in degrees."""
    r, p, y = (math.radians(float(v)) for v in deg)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def orbit_section(r: _Reader, data: dict):
    """(spacecraft or None, RK4 step s) of the scenario's ``[orbit]`` table (None: the fixed base)."""
    sec = r.table(data, "orbit", required=False)
    r.unknown(sec, "orbit", r.allowed("orbit"))
    base = r.string(sec, "orbit.base")
    if base == "fixed":
        given = [k for k in _SPACECRAFT_KEYS if k in sec]
        if given:
            raise r.bad(f"orbit.{given[0]}", sec[given[0]], 'no spacecraft keys on a fixed base',
                        hint='set orbit.base = "free-floating" to put the arm on this spacecraft')
        return None, float(r.declared("orbit.step").default)
    if "mass" not in sec:
        raise r.missing("orbit.mass", 'the spacecraft\'s mass in kg (orbit.base = "free-floating")')
    mass = r.number(sec, "orbit.mass")
    if "inertia" not in sec:
        raise r.missing("orbit.inertia", "the spacecraft's inertia: 3 or 6 numbers in kg·m²")
    inertia = r.vector_value(sec["inertia"], "orbit.inertia", None, unit="kg·m²", bound=1e6)
    if inertia.size not in (3, 6):
        raise r.bad("orbit.inertia", sec["inertia"], "3 numbers (Ixx, Iyy, Izz) or 6 (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) "
                    "in kg·m²")
    com = r.vector(sec, "orbit.com", 3, default=(0.0, 0.0, 0.0))
    pos = r.vector(sec, "orbit.mount", 3, default=(0.0, 0.0, 0.0))
    rpy = r.vector(sec, "orbit.mount_rpy_deg", 3, default=(0.0, 0.0, 0.0))
    step = r.number(sec, "orbit.step")
    T = np.eye(4)
    T[:3, :3] = _rpy(rpy)
    T[:3, 3] = pos
    try:
        sc = Spacecraft(mass=mass, inertia=tuple(inertia), com=tuple(com), mount=T, name="orbit")
    except SpacecraftError as err:
        key = "orbit.inertia" if "inertia" in str(err) else "orbit.mass"
        raise r.err(key, f"{err}") from None
    return sc, step
