"""Independent engines built from the same Arm and field (MuJoCo; imported on use).

Importing this package routes MuJoCo's warnings (an unstable simulation, a
value out of range) into Python's :mod:`warnings` as
:class:`~zerog.errors.MujocoWarning`, instead of MuJoCo's default of printing
them and appending them to a ``MUJOCO_LOG.TXT`` in the current folder: zerog
writes no file the user did not ask for. MuJoCo's errors already arrive as
Python exceptions.
"""

from __future__ import annotations

import warnings

from ..errors import MujocoWarning

__all__ = ["MUJOCO_WARNINGS", "mujoco_warnings_to_python"]

#: Every MuJoCo warning since the package was imported (newest last, at most 100).
MUJOCO_WARNINGS: list[str] = []


def _on_warning(message: str) -> None:
    del MUJOCO_WARNINGS[:-99]
    MUJOCO_WARNINGS.append(message)
    warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def mujoco_warnings_to_python() -> None:
    """Install the warning handler (done on import; again after other code replaced it)."""
    import mujoco

    mujoco.set_mju_user_warning(_on_warning)


mujoco_warnings_to_python()
