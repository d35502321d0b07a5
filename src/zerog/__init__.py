"""zerog: space manipulators on orbit, on a gravity-offload suspension rig, and in 1 g.

The public API, re-exported from the modules that hold each concept::

    import zerog
    arm = zerog.paper_arm()               # the seed paper's 3-joint arm
    T = zerog.fk(arm, [0.1, 0.2, 0.3])    # (4, 4) end-effector pose, frame 0

All quantities are SI (m, rad, kg, s, N·m); joint arrays have shape (..., n).
Importing zerog loads only numpy. ``zerog.simulate`` holds ``inverse`` and
``forward`` (one :class:`Result`); the paper's equations as printed are in
``zerog.arms.paper`` (``paper_eq1_3``, ``paper_eq5``, ``paper_torques``) and a
field resolved against an arm in ``zerog.fields.loads``.
"""

from .arm import WAIVABLE_CHECKS, Arm, Link, arm_from_rows
from .arms import CATALOGUE, get_arm, paper_angles, dh_angles, paper_arm, paper_ik, puma560, ur5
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
)
from .dynamics import (
    ExternalWrench,
    TorqueParts,
    bias_torque,
    decompose,
    forward_dynamics,
    gravity_torque,
    inverse_dynamics,
    mass_matrix,
)
from .fields import FieldError, Ground, Offload, Orbit
from .trajectory import Cubic, MinimumJerk, Quintic, Trajectory, Trapezoidal, UniformAcceleration
from .kinematics import (IKResult, com_jacobians, com_positions, fk, frames, ik, jacobian, joint_axes, link_transforms,
                         point_motion)
from . import simulate
from .simulate import Result

__version__ = "0.1.0"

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
]
