"""The Unimation PUMA 560, in standard and in modified D-H.

Kinematic and inertial parameters: P. Corke and B. Armstrong-Hélouvry, "A
search for consensus among model parameters reported for the PUMA 560 robot",
Proc. IEEE ICRA 1994, pp. 1608–1613, as tabulated in Corke's Robotics Toolbox
(MATLAB ``mdl_puma560.m``; Python ``roboticstoolbox/models/DH/Puma560.py``):
link lengths, masses, centres of mass (link frame i) and inertias about the
centre of mass. Joint limits: Wang & Chen, IEEE Trans. Robotics and
Automation 7(4), 1991, as quoted in ``mdl_puma560.m``. Frame 0 sits at the
shoulder (the toolbox's MATLAB model, d1 = 0: no pedestal). All SI units.

Values accepted as published (the only two links that fail zerog's strict
checks; nothing was adjusted):

- link 1: mass 0 with Iyy = 0.35 kg·m² (Armstrong found no mass for link 1,
  which does not enter τ1 once its inertia is about the joint axis); waives
  ``"massless-inertia"`` and ``"triangle"`` (Ixx + Izz = 0 < Iyy).
- link 3: Ixx + Izz = 0.0785 < Iyy = 0.086 kg·m², waives ``"triangle"``.

``puma560(as_published=False)`` gives a physically consistent variant for
tools that refuse such data (MuJoCo does): link 1 gets Ixx = Izz = 0.175 kg·m²
(= Iyy/2, so Iyy = Ixx + Izz) and a mass of 1e-9 kg at its frame origin, on
joint 1's axis — neither changes any joint torque, since link 1 only turns
about y1 = z0 and its centre of mass stays on that axis; link 3's Iyy is
lowered to Ixx + Izz = 0.0785 kg·m² (from 0.086), which does change torques.

Motor inertias, gear ratios and friction of the same tables are not part of
the rigid-body model here.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..arm import Arm, Link
from ..errors import OptionError

__all__ = ["puma560", "PUMA560_POSTURES"]

_deg = math.pi / 180.0

#: Named postures of the toolbox (rad): zero, ready (arm up), stretched, nominal.
PUMA560_POSTURES = {
    "qz": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "qr": (0.0, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0),
    "qs": (0.0, 0.0, -math.pi / 2, 0.0, 0.0, 0.0),
    "qn": (0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0),
}

# (d, a, alpha, mass, com, (Ixx, Iyy, Izz, Ixy, Iyz, Ixz), limits in deg, waive)
_TABLE = (
    (0.0, 0.0, math.pi / 2, 0.0, (0.0, 0.0, 0.0), (0, 0.35, 0, 0, 0, 0), (-160, 160), {"massless-inertia", "triangle"}),
    (0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539, 0, 0, 0), (-45, 225), set()),
    (0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125, 0, 0, 0), (-225, 45), {"triangle"}),
    (0.4318, 0.0, math.pi / 2, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0), (-110, 170), set()),
    (0.0, 0.0, -math.pi / 2, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0), (-100, 100), set()),
    (0.0, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0), (-266, 266), set()),
)


_CONSISTENT = (
    (0.0, 0.0, math.pi / 2, 1e-9, (0.0, 0.0, 0.0), (0.175, 0.35, 0.175, 0, 0, 0), (-160, 160), set()),
    _TABLE[1],
    (0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.0785, 0.0125, 0, 0, 0), (-225, 45), set()),
) + _TABLE[3:]


def puma560(convention: str = "standard", *, as_published: bool = True) -> Arm:
    """The PUMA 560 of Corke & Armstrong-Hélouvry (1994).

    ``as_published=False``: the physically consistent variant described in
    the module docstring (link 1 completed, link 3's Iyy lowered to 0.0785).

    ``convention="modified"`` gives the same physical arm in Craig's modified
    D-H (built by :meth:`Arm.to_modified`: each link takes the previous
    link's a and alpha, centres of mass and inertias are re-expressed in the
    new frames); both give the same poses and torques.

    >>> puma560().n, puma560("modified").convention
    (6, 'modified')
    """
    table = _TABLE if as_published else _CONSISTENT
    links = tuple(
        Link(d=d, a=a, alpha=alpha, mass=m, com=com, inertia=I,
             limits=(lo * _deg, hi * _deg), name=f"link {i + 1}", waive=frozenset(w))
        for i, (d, a, alpha, m, com, I, (lo, hi), w) in enumerate(table)
    )
    arm = Arm(links, convention="standard", name="puma560" if as_published else "puma560-consistent")
    if convention == "standard":
        return arm
    if convention == "modified":
        return replace(arm.to_modified(), name=arm.name.replace("puma560", "puma560-mdh"))
    raise OptionError(f"convention = {convention!r}; expected 'standard' or 'modified'")
