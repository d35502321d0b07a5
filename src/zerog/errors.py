"""The errors zerog raises on purpose.

Every error zerog raises deliberately derives from :class:`ZerogError`, so a
caller can catch all of them in one place. :class:`ZerogError` is itself a
``ValueError`` (bad input is the usual cause), and some classes also derive
from the builtin a Python user would expect there (``ArithmeticError`` for the
dynamics, ``OSError`` for output files, ``TypeError`` for an argument of the
wrong kind, ``KeyError`` for an unknown name), so ``except ValueError`` and
those keep working.

This module is the one home of zerog's error classes; the modules that raised
some of them first re-export them (``zerog.fields.FieldError``,
``zerog.rig.RigError``, ``zerog.crosscheck.mujoco.CrosscheckError``,
``zerog.export.ExportError``, ``zerog.dynamics.lagrange.StructureMismatchError``),
so older imports keep working. A new error class goes here, deriving from
:class:`ZerogError`.
"""

from __future__ import annotations

__all__ = [
    "ZerogError",
    "ArgumentError",
    "OptionError",
    "NameLookupError",
    "ArmError",
    "FieldError",
    "StructureMismatchError",
    "RigError",
    "CrosscheckError",
    "CrosscheckFailure",
    "ExportError",
    "ShapeError",
    "IKError",
    "UnreachableError",
    "IKNotFoundError",
    "SingularTargetError",
    "SingularityWarning",
    "MujocoWarning",
    "DynamicsError",
    "SingularMassMatrixError",
    "IntegrationError",
    "SimulationError",
    "NonFiniteError",
    "TrajectoryError",
    "JointLimitError",
    "ScenarioError",
    "OutputError",
    "ReportError",
    "StudyError",
    "StudyWarning",
    "CodegenError",
    "CacheWarning",
    "SlowPathWarning",
    "LogError",
    "IdentificationError",
    "SpacecraftError",
]


class ZerogError(ValueError):
    """Base of every error zerog raises on purpose (a ``ValueError``)."""


class ArgumentError(ZerogError, TypeError):
    """An argument of the wrong kind: a string where a :class:`zerog.Arm` is needed, an unknown keyword, ...

    Also a ``TypeError``, as Python raises for an unexpected keyword argument.
    """


class OptionError(ZerogError):
    """An option names no choice the function knows (``method='bogus'``, ``convention='dh'``, ...)."""


class NameLookupError(ZerogError, KeyError):
    """A name (a parameter, a symbol) that the object does not have.

    Also a ``KeyError``; unlike a plain ``KeyError``, ``str(err)`` is the
    message itself, without quotes.
    """

    def __str__(self) -> str:
        return ZerogError.__str__(self)


class ArmError(ZerogError, ValueError):
    """A link or arm description is invalid (bad number, unphysical inertia, ...).

    Attributes
    ----------
    link : int | None
        0-based index of the offending link in the arm, when known.
    name : str
        The link's name ('' if it has none).
    field : str
        The offending field (``"a"``, ``"mass"``, ``"inertia"``, ...).
    """

    def __init__(self, message: str, *, link: int | None = None, name: str = "", field: str = ""):
        super().__init__(message)
        self.link = link
        self.name = name
        self.field = field


class ShapeError(ZerogError, ValueError):
    """An array argument has the wrong shape (for example q with the wrong joint count)."""


class IKError(ZerogError, ValueError):
    """Inverse kinematics could not produce a solution."""


class UnreachableError(IKError):
    """The target is proven to lie outside the arm's workspace (or its joint limits).

    Raised only with a proof: the target is beyond a bound on the arm's reach,
    or no branch of the arm's closed form exists within the limits. A search
    that merely failed raises :class:`IKNotFoundError` instead.

    Attributes
    ----------
    distance : float
        The smallest position error the numeric solver reached, in metres (an
        upper bound on how far the target lies out of reach).
    """

    def __init__(self, message: str, *, distance: float):
        super().__init__(message)
        self.distance = distance


class IKNotFoundError(IKError):
    """The inverse-kinematics search found no solution, but the target is not proven unreachable.

    Every start of the numeric solver ended in a local minimum or against a
    joint limit; another initial guess or more restarts may still succeed.

    Attributes
    ----------
    distance : float
        The smallest position error reached, in metres.
    """

    def __init__(self, message: str, *, distance: float):
        super().__init__(message)
        self.distance = distance


class SingularTargetError(IKError):
    """The target sits at a singularity where the joint angles are not determined."""


class SingularityWarning(UserWarning):
    """A solution exists but sits at (or very near) a kinematic singularity."""


class MujocoWarning(UserWarning):
    """A warning of the MuJoCo engine (an unstable simulation, ...), routed here instead of MUJOCO_LOG.TXT."""


class DynamicsError(ZerogError, ArithmeticError):
    """The dynamics cannot be solved (for example a singular mass matrix)."""


class IntegrationError(DynamicsError):
    """A forward run failed or blew up.

    Attributes
    ----------
    partial : zerog.simulate.Result | None
        The run up to the last good sample (time and state reached), or None
        if nothing was computed.
    """

    def __init__(self, message: str, *, partial=None):
        super().__init__(message)
        self.partial = partial


class SimulationError(ZerogError, ValueError):
    """A simulation's own arguments are invalid: sample times, time span, t_eval, gains, integrator method."""


class NonFiniteError(ZerogError, ValueError):
    """An input array holds NaN or inf where finite numbers are needed, or finite inputs gave NaN or inf.

    The second case is an overflow: finite but huge inputs (q̇ = 1e200) whose
    torques or accelerations exceed the floating-point range.
    """


class SingularMassMatrixError(DynamicsError):
    """The joint-space mass matrix is singular or not positive definite.

    Typical cause: a chain whose distal links carry no mass or inertia, so some
    joint has nothing to accelerate.
    """


class TrajectoryError(ZerogError, ValueError):
    """A trajectory description is invalid (times not increasing, wrong sizes, ...)."""


class JointLimitError(ZerogError, ValueError):
    """A motion leaves the arm's joint limits.

    Attributes
    ----------
    joint : int
        0-based joint index.
    time : float
        First time (s) at which the limit is exceeded.
    value : float
        The joint value there (rad or m).
    """

    def __init__(self, message: str, *, joint: int, time: float, value: float):
        super().__init__(message)
        self.joint = joint
        self.time = time
        self.value = value


class ScenarioError(ZerogError, ValueError):
    """A scenario file is unreadable, is not TOML, or holds a bad value.

    The message is one or two lines that say where and what to fix, in the
    form ``FILE:LINE: KEY = VALUE: expected WHAT (hint)``; the line is left
    out where it is not known (a key that is missing from a table that is
    missing too). Invalid TOML reads ``FILE:LINE:COLUMN: invalid TOML: ...``.

    Attributes
    ----------
    file : str
        The scenario's path as given (``builtin:NAME`` for a packaged one,
        ``<text>`` for a string).
    key : str
        The dotted key, with 1-based indices in brackets
        (``arm.links[2].mass``, ``trajectory.waypoints_deg[3]``); ``""`` for
        the whole file.
    line : int | None
        1-based line of the key (or of its table) in the file, when known.
    """

    def __init__(self, message: str, *, file: str = "", key: str = "", line: int | None = None):
        super().__init__(message)
        self.file = file
        self.key = key
        self.line = line


class OutputError(ZerogError, OSError):
    """An output file or folder cannot be written (not a folder, no permission, disk full, ...).

    Raised before any computation when ``zerog run --out DIR`` names a place
    that cannot be written, and by :mod:`zerog.report.files` when a write
    fails (the earlier version of the file, if any, is then left intact).

    Attributes
    ----------
    path : str
        The file or folder concerned.
    """

    def __init__(self, message: str, *, path: str = ""):
        super().__init__(message)
        self.path = path


class ReportError(ZerogError):
    """A report cannot be made from a folder, or a report cannot be read (:mod:`zerog.report.html`).

    The folder is not a complete zerog output (no manifest), a file it lists is missing or was
    changed since zerog wrote it, or a file given as a report holds no zerog report data.

    Attributes
    ----------
    path : str
        The folder or file concerned.
    """

    def __init__(self, message: str, *, path: str = ""):
        super().__init__(message)
        self.path = path


class FieldError(ZerogError, ValueError):
    """A field description is invalid, or does not fit the arm it is used with."""


class StructureMismatchError(FieldError):
    """Parameters were asked of a CompiledDynamics for an arm/field of another structure."""


class RigError(ZerogError, ValueError):
    """A rig description is invalid or does not fit the arm."""


class SpacecraftError(ZerogError, ValueError):
    """A spacecraft (free-floating base) description or a floating-base argument is invalid."""


class CrosscheckError(ZerogError, ValueError):
    """The arm or field cannot be represented in the independent engine."""


class NativeCallbackRefused(CrosscheckError):
    """The MuJoCo rig twin's compiled callback met a stage it does not handle (a stage time off its grid,
    constraint rows out of their order); run_rig repeats the run with the Python callback."""


class CrosscheckFailure(ZerogError, ArithmeticError):
    """A cross-check disagreed beyond its stated tolerance: the result is not to be trusted.

    Attributes
    ----------
    checks : tuple of str
        The names of the failed checks (as in ``summary.json``'s ``checks``).
    """

    def __init__(self, message: str, *, checks: tuple = ()):
        super().__init__(message)
        self.checks = tuple(checks)


class ExportError(ZerogError, ValueError):
    """The arm cannot be written in the requested format, or the format is unknown."""


class StudyError(ZerogError, ValueError):
    """A study file is unreadable, is not TOML, or holds a bad value (:mod:`zerog.study`).

    Same message form as :class:`ScenarioError`: ``FILE:LINE: KEY = VALUE: expected WHAT (hint)``.

    Attributes
    ----------
    file, key, line : as for :class:`ScenarioError` (``key`` is the study file's dotted key,
        e.g. ``parameter[2].range.n``).
    """

    def __init__(self, message: str, *, file: str = "", key: str = "", line: int | None = None):
        super().__init__(message)
        self.file = file
        self.key = key
        self.line = line


class StudyWarning(UserWarning):
    """A study folder held something that was not used: a chunk file that does not match the study's ledger
    (edited, replaced or truncated since it was written) and is therefore recomputed."""


class CodegenError(ZerogError):
    """An arm structure cannot be compiled into generated dynamics kernels (``method="lagrange"``).

    The numeric Newton–Euler path (``method="rnea"``) computes the same torques for every arm.
    """


class CacheWarning(UserWarning):
    """The kernel cache folder or a file in it was not used (unsafe, damaged, read-only); the message names it."""


class SlowPathWarning(UserWarning):
    """zerog took a slower path than it could have (RNEA, because compiled kernels would take too long to build)."""


class LogError(ZerogError, ValueError):
    """A measured test log is unreadable or its data cannot be trusted as given.

    The message names the file and the channel (column, TDMS channel, ROS
    joint name) and, where it applies, the 1-based data row (CSV: the line in
    the file) and what was expected: a missing joint, time that runs
    backwards, a run of NaNs, angles whose magnitude says degrees in a column
    declared radians, a gap in the samples.

    Attributes
    ----------
    file : str
        The log's path as given.
    channel : str
        The column or channel concerned ('' for the whole file).
    row : int | None
        1-based row (CSV: line number in the file; other formats: sample number), when known.
    """

    def __init__(self, message: str, *, file: str = "", channel: str = "", row: int | None = None):
        super().__init__(message)
        self.file = file
        self.channel = channel
        self.row = row


class IdentificationError(ZerogError, ValueError):
    """Rig or friction parameters cannot be identified from the data given (too few samples, no motion, bad options)."""
