"""zerog: space manipulators on orbit, on a gravity-offload suspension rig, and in 1 g.

The public API, re-exported from the modules that hold each concept::

    import zerog
    arm = zerog.paper_arm()               # the seed paper's 3-joint arm
    T = zerog.fk(arm, [0.1, 0.2, 0.3])    # (4, 4) end-effector pose, frame 0

All quantities are SI (m, rad, kg, s, N·m); joint arrays have shape (..., n).
Importing zerog loads nothing but its error classes: every other name is
imported from its module the first time it is used (PEP 562 ``__getattr__``),
so a command that needs none of them (``zerog --help``) pays for none. ``zerog.simulate`` holds ``inverse`` and
``forward`` (one :class:`Result`); the paper's equations as printed are in
``zerog.arms.paper`` (``paper_eq1_3``, ``paper_eq5``, ``paper_torques``) and a
field resolved against an arm in ``zerog.fields.loads``.
"""

import importlib as _importlib

from .errors import (
    ArgumentError,
    ArmError,
    CrosscheckError,
    CrosscheckFailure,
    ExportError,
    NameLookupError,
    OptionError,
    RigError,
    SimulationError,
    StructureMismatchError,
    DynamicsError,
    IntegrationError,
    JointLimitError,
    NonFiniteError,
    OutputError,
    ScenarioError,
    TrajectoryError,
    IKError,
    IKNotFoundError,
    SingularMassMatrixError,
    ShapeError,
    SingularityWarning,
    SingularTargetError,
    UnreachableError,
    ZerogError,
    LogError,
    IdentificationError,
    FieldError,
    StudyError,
    CodegenError,
    ReportError,
    SpacecraftError,
    CacheWarning,
    MujocoWarning,
    SlowPathWarning,
    StudyWarning,
)

__version__ = "0.1.0"

#: Where each public name lives (module, attribute; attribute None: the module itself). Loaded on first use.
_LAZY = {
    **{n: (".arm", n) for n in ("WAIVABLE_CHECKS", "Arm", "Link", "arm_from_rows")},
    **{n: (".arms", n) for n in ("CATALOGUE", "get_arm", "paper_angles", "dh_angles", "paper_arm", "paper_ik",
                                 "puma560", "ur5")},
    **{n: (".dynamics", n) for n in ("ExternalWrench", "TorqueParts", "bias_torque", "decompose", "forward_dynamics",
                                     "gravity_torque", "inverse_dynamics", "mass_matrix")},
    **{n: (".fields", n) for n in ("Ground", "Offload", "Orbit")},
    **{n: (".trajectory", n) for n in ("Cubic", "MinimumJerk", "Quintic", "Trajectory", "Trapezoidal",
                                       "UniformAcceleration")},
    **{n: (".kinematics", n) for n in ("IKResult", "com_jacobians", "com_positions", "fk", "frames", "ik",
                                       "jacobian", "joint_axes", "link_transforms", "point_motion")},
    "simulate": (".simulate", None),
    "Result": (".simulate", "Result"),
}


def __getattr__(name: str):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'zerog' has no attribute {name!r}") from None
    mod = _importlib.import_module(module, __name__)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "Arm",
    "Link",
    "arm_from_rows",
    "WAIVABLE_CHECKS",
    "CATALOGUE",
    "get_arm",
    "paper_arm",
    "paper_angles",
    "dh_angles",
    "paper_ik",
    "puma560",
    "ur5",
    "fk",
    "frames",
    "link_transforms",
    "com_positions",
    "joint_axes",
    "point_motion",
    "jacobian",
    "com_jacobians",
    "ik",
    "IKResult",
    "Orbit",
    "Ground",
    "Offload",
    "inverse_dynamics",
    "forward_dynamics",
    "mass_matrix",
    "bias_torque",
    "gravity_torque",
    "decompose",
    "simulate",
    "Result",
    "TorqueParts",
    "ExternalWrench",
    "Trajectory",
    "UniformAcceleration",
    "Trapezoidal",
    "Cubic",
    "Quintic",
    "MinimumJerk",
    "JointLimitError",
    "TrajectoryError",
    "IntegrationError",
    "NonFiniteError",
    "OutputError",
    "ScenarioError",
    "ZerogError",
    "FieldError",
    "DynamicsError",
    "SingularMassMatrixError",
    "ArmError",
    "ShapeError",
    "IKError",
    "UnreachableError",
    "IKNotFoundError",
    "SingularTargetError",
    "SingularityWarning",
    "ArgumentError",
    "OptionError",
    "NameLookupError",
    "SimulationError",
    "RigError",
    "CrosscheckError",
    "CrosscheckFailure",
    "ExportError",
    "StructureMismatchError",
    "LogError",
    "IdentificationError",
    "StudyError",
    "CodegenError",
    "ReportError",
    "SpacecraftError",
    "CacheWarning",
    "MujocoWarning",
    "SlowPathWarning",
    "StudyWarning",
]
