"""Catalogue of arms with published parameters, and the seed paper's arm.

Each entry cites its source in its module docstring. :data:`CATALOGUE` maps
the names used by scenario files and the command line to the factories.
"""

from __future__ import annotations

from typing import Callable

from ..arm import Arm
from ..errors import ArmError
from .paper import (
    PAPER_DEFAULTS,
    dh_angles,
    paper_angles,
    paper_arm,
    paper_eq1_3,
    paper_eq5,
    paper_ik,
    paper_torques,
)
from .puma560 import PUMA560_POSTURES, puma560
from .ur5 import ur5

__all__ = [
    "CATALOGUE",
    "get_arm",
    "paper_arm",
    "paper_angles",
    "dh_angles",
    "paper_eq1_3",
    "paper_eq5",
    "paper_ik",
    "PAPER_DEFAULTS",
    "paper_torques",
    "puma560",
    "PUMA560_POSTURES",
    "ur5",
]

#: name -> (factory, one-line description)
CATALOGUE: dict[str, tuple[Callable[[], Arm], str]] = {
    "paper": (paper_arm, "the seed paper's 3-joint arm (Table 1), simplified mass model, zerog's default numbers"),
    "puma560": (lambda: puma560("standard"), "PUMA 560, standard D-H (Corke & Armstrong-Hélouvry 1994)"),
    "puma560-mdh": (lambda: puma560("modified"), "PUMA 560, modified (Craig) D-H, same physical arm"),
    "puma560-consistent": (lambda: puma560(as_published=False),
                           "PUMA 560 with link 1 completed and link 3's Iyy lowered to obey the triangle inequality"),
    "ur5": (ur5, "Universal Robots UR5 (CB3), vendor D-H and masses, cylinder inertias"),
}


def get_arm(name: str) -> Arm:
    """The catalogue arm called ``name`` (see :data:`CATALOGUE`)."""
    try:
        factory, _ = CATALOGUE[name]
    except KeyError:
        raise ArmError(f"no arm called {name!r} in the catalogue; expected one of {sorted(CATALOGUE)}", field="arm") from None
    return factory()
