"""Every scenario key, declared once: type, unit, bounds, default and one line of doc.

The declaration is a set of pydantic v2 models, one per TOML table (one per
variant where ``type`` chooses the keys: the field and the trajectory). From
it come

- the bounds, units, defaults, choices and allowed keys the scenario reader
  checks (:func:`spec`, :func:`allowed`): its messages stay its own
  (``FILE:LINE: KEY = VALUE: expected ...``, with did-you-mean);
- the reference page ``docs/scenario-reference.md`` (:mod:`zerog.scenario.docs`);
- a JSON Schema for editors (:func:`json_schema`, ``docs/scenario.schema.json``).

Bounds are plausibility bounds: beyond them a value is taken for a slip (and
would overflow the arithmetic), not for an arm or rig zerog should model. Bounds
that depend on the arm (a link number ≤ the number of links, one value per
joint) are stated in the doc line and checked by the reader.

pydantic is imported by this module only: loading a scenario needs it,
``zerog --help`` does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal, Union

import annotated_types as at
from pydantic import BaseModel, ConfigDict, Field
from typing_extensions import Annotated

from ..arm import WAIVABLE_CHECKS
from ..errors import NameLookupError
from ..fields import G_STANDARD
from ..arms import CATALOGUE, PAPER_DEFAULTS

__all__ = ["ScenarioFile", "KeySpec", "spec", "allowed", "variants", "tables", "json_schema", "MAX_SAMPLES"]

#: Most sample times a scenario may ask for.
MAX_SAMPLES = 1_000_001

# plausibility bounds, |value| ≤ bound in the key's own unit
M, KG, INERTIA, S, ACC_G = 1e3, 1e6, 1e6, 1e6, 1e3
FRICTION = 1e6  # N·m, N·m·s/rad
POS, POS_DEG, VEL, VEL_DEG, ACC, ACC_DEG = 1e3, 1e5, 1e3, 1e5, 1e4, 1e6
ANGLE_RAD = 2 * math.pi


def _num(doc: str, unit: str = "", default: Any = ..., **bounds) -> Any:
    return Field(default, description=doc, json_schema_extra={"x-unit": unit} if unit else None, **bounds)


def _vec(doc: str, unit: str, bound: float | None = None, *, positive: bool = False, default: Any = ...,
         length: int | None = None) -> Any:
    """A list of numbers (the item bounds are in the annotation, ``list[_item(bound)]``)."""
    return Field(default, description=doc, json_schema_extra={"x-unit": unit} if unit else None,
                 **({"min_length": length, "max_length": length} if length else {}))


def _item(bound: float, positive: bool = False):
    return Annotated[float, Field(gt=0, le=bound)] if positive else Annotated[float, Field(ge=-bound, le=bound)]


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid")


# ---------------------------------------------------------------------------
# [arm]
# ---------------------------------------------------------------------------


class PaperParameters(_Table):
    """Overrides of the paper arm's dimensions and masses (the 'paper' catalogue arm only)."""

    l1: float = _num("height of joint 2 above the base (link 1's length)", "m", PAPER_DEFAULTS["l1"], gt=0, le=M)
    l2: float = _num("length of link 2 (upper arm)", "m", PAPER_DEFAULTS["l2"], gt=0, le=M)
    l3: float = _num("length of link 3 (forearm)", "m", PAPER_DEFAULTS["l3"], gt=0, le=M)
    d3: float = _num("offset of link 3 along joint 3's axis (the printed equations take it 0)", "m",
                     PAPER_DEFAULTS["d3"], ge=-M, le=M)
    R1: float = _num("radius of link 1, a solid cylinder turning about its own axis", "m", PAPER_DEFAULTS["R1"],
                     gt=0, le=M)
    m1: float = _num("mass of link 1", "kg", PAPER_DEFAULTS["m1"], ge=0, le=KG)
    m2: float = _num("mass of link 2, a point mass at mid-length", "kg", PAPER_DEFAULTS["m2"], ge=0, le=KG)
    m3: float = _num("mass of link 3, a point mass at mid-length", "kg", PAPER_DEFAULTS["m3"], ge=0, le=KG)


class LinkTable(_Table):
    """One [[arm.links]] table per link from the base: its D-H row, mass, inertia and limits."""

    a: float = _num("D-H link length", "m", 0.0, ge=-M, le=M)
    alpha: float = _num("D-H link twist (or alpha_deg)", "rad", 0.0, ge=-ANGLE_RAD, le=ANGLE_RAD)
    alpha_deg: float = _num("D-H link twist in degrees (or alpha)", "degrees", 0.0, ge=-360, le=360)
    d: float = _num("D-H link offset", "m", 0.0, ge=-M, le=M)
    theta: float = _num("D-H joint angle offset, to which q adds for a revolute joint (or theta_deg)", "rad", 0.0,
                        ge=-ANGLE_RAD, le=ANGLE_RAD)
    theta_deg: float = _num("D-H joint angle offset in degrees (or theta)", "degrees", 0.0, ge=-360, le=360)
    joint: Literal["revolute", "prismatic"] = Field("revolute", description="the joint's kind: q adds to theta "
                                                    "(revolute) or to d (prismatic)")
    mass: float = _num("the link's mass", "kg", 0.0, ge=0, le=KG)
    com: list[_item(M)] = _vec("centre of mass (x, y, z) in link frame i", "m", M, default=[0.0, 0.0, 0.0], length=3)
    inertia: list[Union[_item(INERTIA), list[_item(INERTIA)]]] = Field(
        [0.0, 0.0, 0.0], description="inertia about the centre of mass in link frame i: a 3×3 matrix, 6 numbers "
        "(Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or 3 (Ixx, Iyy, Izz)", json_schema_extra={"x-unit": "kg·m²"})
    limits: list[_item(POS)] = _vec("joint limits [lower, upper] (or limits_deg); rad, m for a prismatic joint; "
                                    "default none", "rad", POS, default=None, length=2)
    limits_deg: list[_item(POS_DEG)] = _vec("joint limits [lower, upper] in degrees (or limits); m for a prismatic "
                                            "joint; default none", "degrees", POS_DEG, default=None, length=2)
    name: str = Field("link i", description="the link's name in messages and outputs")
    viscous: float = _num("the joint's viscous friction b: its drive supplies b·q̇ (N·s/m for a prismatic joint)",
                          "N·m·s/rad", 0.0, ge=0, le=FRICTION)
    coulomb: float = _num("the joint's Coulomb friction τc: its drive supplies τc·tanh(q̇/ε), ε = 1e-3 rad/s "
                          "(N for a prismatic joint)", "N·m", 0.0, ge=0, le=FRICTION)
    torque_offset: float = _num("the joint torque's constant offset o, added to every torque reported (a sensor "
                                "bias or a constant load; N for a prismatic joint)", "N·m", 0.0, ge=-FRICTION,
                                le=FRICTION)
    velocity_limit: float = _num("the joint's speed limit (|q̇|; m/s for a prismatic joint); default none "
                                 "(zerog excite then takes --max-joint-speed)", "rad/s", None, gt=0, le=VEL)
    acceleration_limit: float = _num("the joint's acceleration limit (|q̈|; m/s² for a prismatic joint); default "
                                     "none (zerog excite then takes --max-joint-acc)", "rad/s²", None, gt=0, le=ACC)
    waive: list[Literal[tuple(sorted(WAIVABLE_CHECKS))]] = Field(
        [], description="physical checks to skip for published data kept as is")


class ArmTable(_Table):
    """The arm: either a catalogue arm (`catalogue`, with [arm.parameters] for 'paper' and per-joint lists such as
    `viscous`) or [[arm.links]] of your own, one table per link from the base; never both (a file with both is
    refused: to change a catalogue arm's link, write all its links out, as `zerog show ARM` prints them)."""

    catalogue: Literal[tuple(sorted(CATALOGUE))] = Field(None, description="a catalogue arm; not with [[arm.links]]")
    parameters: PaperParameters = Field(None, description="overrides of the paper arm's dimensions and masses")
    convention: Literal["standard", "modified"] = Field("standard", description="the D-H convention of "
                                                        "[[arm.links]]: standard, or modified (Craig)")
    links: list[LinkTable] = Field(None, description="one [[arm.links]] table per link from the base, "
                                   "the whole arm; not with catalogue", min_length=1)
    name: str = Field("custom", description="the arm's name in messages and outputs (default: the catalogue "
                      "name, or custom)")
    viscous: list[Annotated[float, Field(ge=0, le=FRICTION)]] = Field(
        None, description="a catalogue arm's joint viscous friction b, one per joint (with [[arm.links]]: "
        "arm.links[].viscous)", json_schema_extra={"x-unit": "N·m·s/rad"})
    coulomb: list[Annotated[float, Field(ge=0, le=FRICTION)]] = Field(
        None, description="a catalogue arm's joint Coulomb friction τc, one per joint (with [[arm.links]]: "
        "arm.links[].coulomb)", json_schema_extra={"x-unit": "N·m"})
    torque_offset: list[Annotated[float, Field(ge=-FRICTION, le=FRICTION)]] = Field(
        None, description="a catalogue arm's joint torque offsets o, one per joint (with [[arm.links]]: "
        "arm.links[].torque_offset)", json_schema_extra={"x-unit": "N·m"})
    velocity_limit: list[Annotated[float, Field(gt=0, le=VEL)]] = Field(
        None, description="a catalogue arm's joint speed limits, one per joint (with [[arm.links]]: "
        "arm.links[].velocity_limit); default none", json_schema_extra={"x-unit": "rad/s"})
    acceleration_limit: list[Annotated[float, Field(gt=0, le=ACC)]] = Field(
        None, description="a catalogue arm's joint acceleration limits, one per joint (with [[arm.links]]: "
        "arm.links[].acceleration_limit); default none", json_schema_extra={"x-unit": "rad/s²"})


# ---------------------------------------------------------------------------
# [field]
# ---------------------------------------------------------------------------


class OrbitField(_Table):
    """On orbit: no gravity."""

    type: Literal["orbit"] = Field(description="what acts on the links: orbit, ground or offload")


class GroundField(_Table):
    """Plain ground: gravity −g·z0."""

    type: Literal["ground"] = Field(description="what acts on the links: orbit, ground or offload")
    g: float = _num("gravity", "m/s²", G_STANDARD, ge=0, le=ACC_G)


class OffloadField(_Table):
    """The paper's compound force field: gravity, the unloading force (1 + δ)(m + M)·g up, the added mass M."""

    type: Literal["offload"] = Field(description="what acts on the links: orbit, ground or offload")
    g: float = _num("gravity", "m/s²", G_STANDARD, ge=0, le=ACC_G)
    unloading_error: float = _num("the unloading error δ as a fraction (-0.005 for -0.5 %); with a [rig], "
                                  "derived from it", "", gt=-1, lt=1)
    large_unloading_error: bool = Field(False, description="true to mean a |unloading_error| above 0.1 (10 %); "
                                        "refused otherwise, as the likelier slip is a percentage written as a fraction")
    added_mass: Union[Literal["match"], list[Annotated[float, Field(ge=0, le=KG)]]] = Field(
        "match", description='added mass of each link\'s unloading device: "match" (M_i = m_i on the suspended '
        'links) or one mass per link', json_schema_extra={"x-unit": "kg"})
    suspended_links: list[Annotated[int, Field(ge=1)]] = Field(
        None, description="the suspended links, 1-based, each at most once (from 1 to the number of links); "
        "default all")
    added_mass_model: Literal["comoving", "vertical"] = Field(
        "comoving", description="the added mass moves with the link (comoving) or only along the cable (vertical)")


FieldTable = Annotated[Union[OrbitField, GroundField, OffloadField], Field(discriminator="type")]


# ---------------------------------------------------------------------------
# [trajectory]
# ---------------------------------------------------------------------------

_PER_JOINT = "one per joint"
_SAMPLES = dict(default=2001, ge=2, le=MAX_SAMPLES)


def _samples():
    return Field(description="how many sample times, evenly spaced over the motion", **_SAMPLES)


def _pos(base: str, doc: str, deg: bool, default: Any = ...):
    if deg:
        return _vec(f"{doc}, {_PER_JOINT}, in degrees (m for a prismatic joint; or {base})", "degrees", POS_DEG,
                    default=default)
    return _vec(f"{doc}, {_PER_JOINT} (or {base}_deg)", "rad", POS, default=default)


def _rate(base: str, doc: str, deg: bool, kind: str, *, positive: bool = False, default: Any = ...):
    si, dg, b, bd = {"vel": ("rad/s", "degrees/s", VEL, VEL_DEG), "acc": ("rad/s²", "degrees/s²", ACC, ACC_DEG)}[kind]
    suffix = "_deg_s" if kind == "vel" else "_deg_s2"
    if deg:
        return _vec(f"{doc}, {_PER_JOINT}, in {dg} ({si.replace('rad', 'm')} for a prismatic joint; or {base})",
                    dg, bd, positive=positive, default=default)
    return _vec(f"{doc}, {_PER_JOINT} (or {base}{suffix})", si, b, positive=positive, default=default)


def _type(kind: str):
    return Field(description=f"the motion profile: {kind}, or another of uniform-acceleration, trapezoidal, "
                 "minimum-jerk, cubic, quintic, table")


_Pos = list[_item(POS)]
_PosDeg = list[_item(POS_DEG)]


class UniformAcceleration(_Table):
    """Each joint at a constant acceleration from q0 (the paper's experiment)."""

    type: Literal["uniform-acceleration"] = _type("uniform-acceleration")
    q0: _Pos = _pos("q0", "start posture", False, None)
    q0_deg: _PosDeg = _pos("q0", "start posture", True, None)
    qd0: list[_item(VEL)] = _rate("qd0", "start velocity; default 0", False, "vel", default=None)
    qd0_deg_s: list[_item(VEL_DEG)] = _rate("qd0", "start velocity; default 0", True, "vel", default=None)
    qdd: list[_item(ACC)] = _rate("qdd", "the constant acceleration", False, "acc", default=None)
    qdd_deg_s2: list[_item(ACC_DEG)] = _rate("qdd", "the constant acceleration", True, "acc", default=None)
    duration: float = _num("the length of the motion", "s", ..., gt=0, le=S)
    samples: int = _samples()


class Trapezoidal(_Table):
    """Each joint from q0 to q1 with a trapezoidal velocity profile, all joints arriving together."""

    type: Literal["trapezoidal"] = _type("trapezoidal")
    q0: _Pos = _pos("q0", "start posture", False, None)
    q0_deg: _PosDeg = _pos("q0", "start posture", True, None)
    q1: _Pos = _pos("q1", "end posture", False, None)
    q1_deg: _PosDeg = _pos("q1", "end posture", True, None)
    v_max: list[_item(VEL, True)] = _rate("v_max", "speed limit", False, "vel", positive=True, default=None)
    v_max_deg_s: list[_item(VEL_DEG, True)] = _rate("v_max", "speed limit", True, "vel", positive=True, default=None)
    a_max: list[_item(ACC, True)] = _rate("a_max", "acceleration limit", False, "acc", positive=True, default=None)
    a_max_deg_s2: list[_item(ACC_DEG, True)] = _rate("a_max", "acceleration limit", True, "acc", positive=True,
                                                     default=None)
    duration: float = _num("the length of the run, at least the profile's own (default: the profile's)", "s", None,
                           gt=0, le=S)
    samples: int = _samples()


class MinimumJerk(_Table):
    """Each joint from q0 to q1 along a minimum-jerk (quintic, rest to rest) profile."""

    type: Literal["minimum-jerk"] = _type("minimum-jerk")
    q0: _Pos = _pos("q0", "start posture", False, None)
    q0_deg: _PosDeg = _pos("q0", "start posture", True, None)
    q1: _Pos = _pos("q1", "end posture", False, None)
    q1_deg: _PosDeg = _pos("q1", "end posture", True, None)
    duration: float = _num("the length of the motion", "s", ..., gt=0, le=S)
    samples: int = _samples()


def _spline(kind: str, doc: str):
    class Spline(_Table):
        type: Literal[kind] = _type(kind)
        times: list[_item(S)] = _vec("one time per waypoint, strictly increasing", "s", S)
        waypoints: list[_Pos] = Field(None, description="at least 2 postures, each one value per joint, in rad "
                                      "(m for a prismatic joint; or waypoints_deg)", min_length=2,
                                      json_schema_extra={"x-unit": "rad"})
        waypoints_deg: list[_PosDeg] = Field(None, description="at least 2 postures, each one value per joint, in "
                                             "degrees (m for a prismatic joint; or waypoints)", min_length=2,
                                             json_schema_extra={"x-unit": "degrees"})
        samples: int = _samples()

    Spline.__name__ = Spline.__qualname__ = kind.capitalize()
    Spline.__doc__ = doc
    return Spline


Cubic = _spline("cubic", "A cubic spline through waypoints, at rest at both ends.")
Quintic = _spline("quintic", "A quintic spline through waypoints, at rest and without acceleration at both ends.")


class TableMotion(_Table):
    """A motion read from a CSV file (``trajectory.csv`` of ``zerog excite``, ``timeseries.csv`` of ``zerog run``,
    a measured motion): columns t_s, q<k>_rad (q<k>_m, q<k>_deg) and optionally qd<k>_rad_s and qdd<k>_rad_s2
    (both or neither); other columns are ignored. With q only, a not-a-knot cubic spline
    (scipy CubicSpline); with q, q̇ and q̈, the piecewise quintic meeting all three at every row."""

    type: Literal["table"] = _type("table")
    file: str = Field(description="the CSV file, relative to this file's folder and inside it")
    samples: int = Field(None, description="how many sample times, evenly spaced over the table's span (default: "
                         "the table's own times)", ge=2, le=MAX_SAMPLES)


TrajectoryTable = Annotated[Union[UniformAcceleration, Trapezoidal, MinimumJerk, Cubic, Quintic, TableMotion],
                            Field(discriminator="type")]


# ---------------------------------------------------------------------------
# [run]
# ---------------------------------------------------------------------------


class RunTable(_Table):
    """How to run it."""

    method: Literal["rnea", "lagrange"] = Field("rnea", description="the dynamics: rnea (numeric Newton-Euler) or "
                                                "lagrange (the paper's symbolic method, compiled)")
    compare: list[Literal["orbit", "ground"]] = Field(["orbit", "ground"], description="fields run beside the "
                                                      "scenario's for comparison, each at most once")
    crosscheck: bool = Field(True, description="run MuJoCo beside the model (the independent engine)")
    out: str = Field(None, description="the output folder, relative to this file (default: zerog-out/NAME)")


# ---------------------------------------------------------------------------
# [engine]
# ---------------------------------------------------------------------------

#: The engines of a rig run: auto and batched (the compiled fixed-step integrator), reference (simulate_rig).
RIG_ENGINES = ("auto", "batched", "reference")


class EngineTable(_Table):
    """The engine of the rig-in-the-loop run (a scenario with a [rig]; without one it has no effect)."""

    type: Literal["auto", "batched", "reference"] = Field(
        "auto", description="auto or batched: the compiled RK4 integrator with step doubling "
        "(zerog.study.batched; auto falls back to reference, saying why, where it does not apply); reference: "
        "zerog.rig.simulate_rig (adaptive DOP853)")
    dt: float = _num("the compiled integrator's step; each run also goes at dt/2, and again at half the step "
                     "while its error estimate is over tolerance", "s", 1e-3, gt=0, le=0.1)
    tolerance: float = _num("the compiled run's largest estimated integration error, a fraction of each joint's "
                            "peak torque; beyond it the run's engine check fails", "", 1e-6, gt=0, le=1)
# [orbit]
# ---------------------------------------------------------------------------


class OrbitTable(_Table):
    """The arm's base on orbit: held fixed (today's orbit), or a free-floating spacecraft (zerog.spacecraft)."""

    base: Literal["fixed", "free-floating"] = Field("fixed", description="fixed (the arm on a held base) or "
                                                    "free-floating (the spacecraft below moves as the arm reacts)")
    mass: float = _num("free-floating: the spacecraft's mass", "kg", None, gt=0, le=KG)
    inertia: list[_item(INERTIA)] = _vec("free-floating: the spacecraft's inertia about its centre of mass, body axes: "
                                         "(Ixx, Iyy, Izz) or (Ixx, Iyy, Izz, Ixy, Iyz, Ixz)", "kg·m²", INERTIA,
                                         default=None)
    com: list[_item(M)] = _vec("free-floating: the spacecraft's centre of mass in its body frame; default the "
                               "origin", "m", M, default=None, length=3)
    mount: list[_item(M)] = _vec("free-floating: the position of the arm's frame 0 in the body frame; default the "
                                 "origin", "m", M, default=None, length=3)
    mount_rpy_deg: list[_item(360)] = _vec("free-floating: the orientation of frame 0 in the body frame, roll, pitch, "
                                           "yaw about fixed x, y, z (R = Rz·Ry·Rx); default none", "degrees", 360,
                                           default=None, length=3)
    step: float = _num("free-floating: the RK4 step of the base's run (the samples' spacing is split into whole "
                       "steps of at most this)", "s", 1e-3, gt=0, le=10)


# ---------------------------------------------------------------------------
# [rig]
# ---------------------------------------------------------------------------

#: Fastest servo loop and sample rate zerog models, Hz (beyond them the time step is a slip's).
MAX_BANDWIDTH_HZ = 1e3
MAX_RATE_HZ = 1e5


class RotationServo(_Table):
    """The boom's rotation servo (it follows joint 1)."""

    bandwidth_hz: float = _num("natural frequency of the servo loop", "Hz", 2.0, gt=0, le=MAX_BANDWIDTH_HZ)
    damping: float = _num("damping ratio ζ of the servo loop", "", 0.9, gt=0, le=100)
    v_max: float = _num("speed limit (or v_max_deg_s); default none", "rad/s", None, gt=0, le=VEL)
    a_max: float = _num("acceleration limit (or a_max_deg_s2); default none", "rad/s²", None, gt=0, le=ACC)
    v_max_deg_s: float = _num("speed limit in degrees/s (or v_max); default none", "degrees/s", None, gt=0,
                              le=VEL_DEG)
    a_max_deg_s2: float = _num("acceleration limit in degrees/s² (or a_max); default none", "degrees/s²", None,
                               gt=0, le=ACC_DEG)


class LinearServo(_Table):
    """The carriages' linear servos (one spec for all)."""

    bandwidth_hz: float = _num("natural frequency of the servo loop", "Hz", 3.0, gt=0, le=MAX_BANDWIDTH_HZ)
    damping: float = _num("damping ratio ζ of the servo loop", "", 0.9, gt=0, le=100)
    v_max: float = _num("speed limit; default none", "m/s", None, gt=0, le=VEL)
    a_max: float = _num("acceleration limit; default none", "m/s²", None, gt=0, le=ACC)


class MeasurementTable(_Table):
    """The measure → command loop; without it, continuous measurement."""

    rate_hz: float = _num("sample rate of the joint measurement; default continuous", "Hz", None, gt=0,
                          le=MAX_RATE_HZ)
    latency_s: float = _num("delay from measurement to command (needs rate_hz when > 0)", "s", 0.0, ge=0, le=10)
    noise_rad: float = _num("standard deviation of the joint measurement noise (or noise_deg)", "rad", 0.0, ge=0,
                            le=1)
    noise_deg: float = _num("standard deviation of the joint measurement noise in degrees (or noise_rad)",
                            "degrees", 0.0, ge=0, le=57.3)
    seed: int = Field(0, description="seed of the noise sequence", ge=0, le=2**63 - 1)


#: the one description of a suspension's lateral_offset (the same words in zerog.rig.Suspension)
LATERAL_OFFSET = ("the carriage track's offset across the boom from the boom's centre line (perpendicular to the boom, "
                  "horizontal); default: the suspension point's offset at the start (for the paper arm's link 3 its "
                  "offset d3)")


class SuspensionTable(_Table):
    """One [[rig.suspension]] table per suspended link: its cable and unloader."""

    link: int = Field(description="the suspended link, 1-based (from 1 to the number of links), each at most once",
                      ge=1)
    unloader: Literal["balance-beam", "constant-force"] = Field(description="the unloader on the cable")
    hook_mass: float = _num("mass at the suspension point that moves with the link", "kg", 0.0, ge=0, le=KG)
    point: list[_item(M)] = _vec("suspension point (x, y, z) in link frame i; default the link's centre of mass",
                                 "m", M, default=None, length=3)
    lateral_offset: float = _num(LATERAL_OFFSET, "m",
                                 None, ge=-M, le=M)
    reflected_mass: float = _num("balance beam: mass its counterweight reflects along the cable; default the "
                                 "link's mass", "kg", None, gt=0, le=KG)
    unloading_error: float = _num("δ of the unloader's static force (1 + δ)(m + hook)·g; default 0", "", 0.0,
                                  gt=-1, lt=1)
    large_unloading_error: bool = Field(False, description="true to mean a |unloading_error| above 0.1 (10 %); "
                                        "refused otherwise, as the likelier slip is a percentage written as a fraction")
    counterweight: float = _num("balance beam given as a beam: the counterweight (with cable_arm, weight_arm)",
                                "kg", None, gt=0, le=KG)
    cable_arm: float = _num("balance beam: the cable's lever arm about the pivot", "m", None, gt=0, le=M)
    weight_arm: float = _num("balance beam: the counterweight's lever arm about the pivot", "m", None, gt=0, le=M)
    beam_inertia: float = _num("balance beam: the beam's own inertia about the pivot", "kg·m²", 0.0, ge=0,
                               le=INERTIA)
    force: float = _num("constant-force unloader: its tension (or unloading_error)", "N", None, ge=0, le=1e8)


class RigTable(_Table):
    """The suspension test rig (the paper's Fig. 1), simulated in the loop with the arm."""

    boom_height: float = _num("height of the carriage pulleys above frame 0, above every suspension point along "
                              "the motion", "m", 3.0, gt=0, le=100)
    ideal: bool = Field(False, description="infinitely fast servos: every cable vertical at every instant")
    rotation: RotationServo = Field(None, description="the boom's rotation servo")
    linear: LinearServo = Field(None, description="the carriages' linear servos")
    measurement: MeasurementTable = Field(None, description="the measure → command loop")
    suspension: list[SuspensionTable] = Field(description="one [[rig.suspension]] per suspended link", min_length=1)


# ---------------------------------------------------------------------------
# [log]
# ---------------------------------------------------------------------------


class LogTable(_Table):
    """How ``zerog analyse`` reads a ground-test log of this rig (its --columns option overrides it)."""

    columns: dict[str, str] = Field(None, description='the column map: t = "CHANNEL[UNIT]", q1 … qn, tau1 … taun '
                                    '(as many as joints), topic, group, each "CHANNEL" or "CHANNEL[UNIT]" (the units '
                                    'zerog analyse --columns takes; the SI one if left out); default t_s, q<k>_rad, '
                                    'tau<k>_Nm')


class TargetTable(_Table):
    """The environment the test stands for: what the ground test is compared with, and what an offload leaves."""

    gravity: Union[Literal["orbit", "moon", "mars"], Annotated[float, Field(ge=0, le=ACC_G)]] = Field(
        "orbit", description='the target gravity: "orbit" (0, the default), "moon" (1.62 m/s²), "mars" (3.71 m/s²) '
        "or a number in m/s²; an offload (or a rig) then carries the weight the target does not have, "
        "(m + M)·g − m·g_t, and its unloading_error δ is against that load",
        json_schema_extra={"x-unit": "m/s²"})


# ---------------------------------------------------------------------------
# the file
# ---------------------------------------------------------------------------


class ScenarioFile(_Table):
    """A zerog scenario: an arm, a field, a motion, how to run it, and optionally the rig."""

    name: str = Field(None, description="names the output folder: at most 100 characters, without / \\ : or "
                      "control characters (default: the file's name)", max_length=100)
    description: str = Field("", description="one line about the scenario")
    arm: ArmTable = Field(description="the arm")
    field: FieldTable = Field(description="the field of the test")
    trajectory: TrajectoryTable = Field(description="the motion")
    run: RunTable = Field(None, description="how to run it")
    orbit: OrbitTable = Field(None, description="the base on orbit: fixed (default) or a free-floating spacecraft")
    rig: RigTable = Field(None, description="the suspension test rig; with it, the compound field is derived from "
                          "the rig")
    engine: EngineTable = Field(None, description="the engine of the rig-in-the-loop run")
    log: LogTable = Field(None, description="how zerog analyse reads a log of this rig")
    target: TargetTable = Field(None, description="the target environment (default orbit, zero g)")
    pedigree: dict[str, str] = Field(None, description='where values of this file come from, for the report\'s input '
                                     'pedigree: dotted key = "published", "measured" or "assumed", optionally with '
                                     'its source after a colon, e.g. "field.unloading_error" = "published: seed paper, '
                                     'Results"; keys not named are shown as not stated')


# ---------------------------------------------------------------------------
# the declaration as the reader and the docs use it
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class KeySpec:
    """One declared key: ``key`` as in messages (``arm.links[].mass``), its type, unit, bounds, default and doc."""

    key: str
    type: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    default: Any = None
    required: bool = False
    doc: str = ""
    choices: tuple[str, ...] | None = None
    item: tuple | None = None  # bounds of each number of a list: (lo, hi, lo_open, hi_open)


#: Tables: path (``trajectory``, ``arm.links[]``) -> {variant or "": model}.
_TABLES: dict[str, dict[str, type[BaseModel]]] = {
    "": {"": ScenarioFile},
    "arm": {"": ArmTable},
    "arm.parameters": {"": PaperParameters},
    "arm.links[]": {"": LinkTable},
    "field": {m.model_fields["type"].annotation.__args__[0]: m for m in (OrbitField, GroundField, OffloadField)},
    "trajectory": {m.model_fields["type"].annotation.__args__[0]: m
                   for m in (UniformAcceleration, Trapezoidal, MinimumJerk, Cubic, Quintic, TableMotion)},
    "run": {"": RunTable},
    "orbit": {"": OrbitTable},
    "rig": {"": RigTable},
    "engine": {"": EngineTable},
    "rig.rotation": {"": RotationServo},
    "rig.linear": {"": LinearServo},
    "rig.measurement": {"": MeasurementTable},
    "rig.suspension[]": {"": SuspensionTable},
    "log": {"": LogTable},
    "target": {"": TargetTable},
}


def tables() -> dict[str, dict[str, type[BaseModel]]]:
    """Every declared table: path -> {variant ('' if none): pydantic model}."""
    return {k: dict(v) for k, v in _TABLES.items()}


def variants(table: str) -> list[str]:
    """The variants of ``table`` chosen by its ``type`` key (``field``: orbit, ground, offload), [] if none."""
    return [v for v in _TABLES[table] if v]


def _type_name(ann) -> tuple[str, tuple[str, ...] | None]:
    origin = getattr(ann, "__origin__", None)
    if ann is float:
        return "number", None
    if ann is int:
        return "integer", None
    if ann is bool:
        return "boolean", None
    if ann is str:
        return "text", None
    if origin is Literal:
        return "text", tuple(ann.__args__)
    if origin is list:
        (arg,) = ann.__args__
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return "tables", None
        if getattr(arg, "__origin__", None) is Literal:
            return "list", tuple(arg.__args__)
        return "list", None
    if origin is Union:
        if all(isinstance(a, type) and issubclass(a, BaseModel) for a in ann.__args__):
            return "table", None
        return "text or list", None
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return "table", None
    return "table", None


def _bounds(metadata) -> tuple:
    lo = hi = None
    lo_open = hi_open = False
    for m in metadata:
        if isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Le):
            hi = m.le
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
    return lo, hi, lo_open, hi_open


def _item_bounds(ann) -> tuple | None:
    """The bounds of the numbers inside a list annotation (nested lists and unions searched)."""
    if getattr(ann, "__metadata__", None) is not None and getattr(ann, "__origin__", None) in (float, int):
        meta = [m for fi in ann.__metadata__ for m in getattr(fi, "metadata", [fi])]
        return _bounds(meta)
    for a in getattr(ann, "__args__", ()) or ():
        b = _item_bounds(a)
        if b is not None:
            return b
    return None


@lru_cache(maxsize=None)
def _specs() -> dict[tuple[str, str], KeySpec]:
    out = {}
    for path, variants in _TABLES.items():
        for variant, model in variants.items():
            for name, f in model.model_fields.items():
                key = f"{path}.{name}" if path else name
                typ, choices = _type_name(f.annotation)
                lo, hi, lo_open, hi_open = _bounds(f.metadata)
                extra = f.json_schema_extra or {}
                out[(key, variant)] = KeySpec(
                    key=key, type=typ, unit=extra.get("x-unit", ""), lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open,
                    default=None if f.is_required() else f.default, required=f.is_required(),
                    doc=f.description or "", choices=choices,
                    item=_item_bounds(f.annotation) if typ in ("list", "text or list") else None)
    return out


def spec(key: str, variant: str = "") -> KeySpec:
    """The declaration of ``key`` (generic form, ``arm.links[].mass``) in ``variant`` of its table.

    >>> s = spec("field.unloading_error", "offload")
    >>> (s.lo, s.lo_open, s.hi, s.hi_open, s.required)
    (-1, True, 1, True, True)
    """
    specs = _specs()
    if (key, variant) in specs:
        return specs[(key, variant)]
    for (k, _v), s in specs.items():  # a key the same in every variant
        if k == key:
            return s
    raise NameLookupError(f"no scenario key {key!r}")


def allowed(table: str, variant: str = "") -> set[str]:
    """The keys table ``table`` (``field``, ``arm.links[]``) allows in ``variant``."""
    models = _TABLES[table]
    return set(models[variant if variant in models else next(iter(models))].model_fields)


def json_schema() -> dict:
    """The JSON Schema (draft-07, as taplo / Even Better TOML read it) of a scenario file."""
    s = ScenarioFile.model_json_schema(ref_template="#/definitions/{model}")
    s["definitions"] = s.pop("$defs", {})

    def clean(x):  # "default": null marks an optional key without a value: say nothing
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items() if not (k == "default" and v is None)}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x

    s = clean(s)
    out = {"$schema": "http://json-schema.org/draft-07/schema#",
           "$id": "https://zerog.invalid/scenario.schema.json"}
    out.update(s)
    out["title"] = "zerog scenario"
    return out
