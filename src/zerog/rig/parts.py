"""The suspension rig of the paper's Fig. 1, as frozen descriptions.

A **boom** turns about the base's vertical axis, driven by the **rotation
servo**, which follows joint 1. On the boom, one **carriage** per suspended
link rides a **linear servo** that keeps it above the link's suspension point.
From each carriage a **cable** hangs to the suspension point; its tension comes
from an **unloader**: a :class:`BalanceBeam` (counterweight on a lever) or an
ideal :class:`ConstantForce` device. A **measurement and control subsystem**
(:class:`Measurement`) samples the joint angles, computes the suspension points
by forward kinematics, and commands the servos.

Units: SI (m, kg, s, N); the boom angle and joint angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import Arm
from ..errors import RigError
from ..validate import number
from ..kinematics import joint_axes
from ..fields import Offload, weight_error

__all__ = ["RigError", "Servo", "BalanceBeam", "ConstantForce", "Suspension", "Measurement", "Rig"]


def _pos(x, what: str, *, allow_inf: bool = False, allow_zero: bool = False) -> float:
    return number(x, what, error=RigError, lo=0, lo_open=not allow_zero, allow_inf=allow_inf)


#: |δ| at most this is the rounding of T_s/((m + hook)·g) − 1 of an unloader made for δ = 0 (a few ulps): Rig.field
#: takes it as exactly 0, so that a rig built for δ = 0 is reported (zerog check, summary.json) with δ = 0
DELTA_ROUNDING = 1e-13


@dataclass(frozen=True)
class Servo:
    """A servo axis as a second-order tracking loop with saturation.

    ẍ = clip(ω²·(x_cmd − x) − 2ζω·ẋ, ±a_max), ω = 2π·bandwidth_hz, then limited
    so that |ẋ| never passes v_max (the acceleration is cut to
    (±v_max − ẋ)/τ_v near the limit, τ_v = 1 ms).

    Parameters
    ----------
    bandwidth_hz : natural frequency of the loop, Hz (> 0)
    damping : ζ (> 0)
    v_max : speed limit (m/s or rad/s), inf for none
    a_max : acceleration limit (m/s² or rad/s²), inf for none
    """

    bandwidth_hz: float = 3.0
    damping: float = 0.9
    v_max: float = math.inf
    a_max: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "bandwidth_hz", _pos(self.bandwidth_hz, "Servo bandwidth_hz (Hz)"))
        object.__setattr__(self, "damping", _pos(self.damping, "Servo damping ζ"))
        object.__setattr__(self, "v_max", _pos(self.v_max, "Servo v_max", allow_inf=True))
        object.__setattr__(self, "a_max", _pos(self.a_max, "Servo a_max", allow_inf=True))

    @property
    def omega(self) -> float:
        """ω = 2π·bandwidth, rad/s."""
        return 2.0 * math.pi * self.bandwidth_hz


@dataclass(frozen=True)
class BalanceBeam:
    """A lever on a pivot: the cable pulls at ``cable_arm`` from the pivot, a
    counterweight hangs at ``weight_arm`` on the other side; the beam itself is
    balanced about the pivot and has inertia ``beam_inertia`` about it.

    Static moment balance gives the cable tension T_s = m_cw·g·(b/a) (a =
    cable_arm, b = weight_arm). The cable wraps on a drum sector of radius a
    on the beam (and the counterweight hangs from one of radius b), so when
    the cable pays out by s the beam turns by exactly s/a and the
    counterweight rises by (b/a)·s at any angle; the beam and counterweight
    reflect the inertia M_r = m_cw·(b/a)² + J/a² along the cable:
    T = T_s + M_r·s̈ (s̈ > 0 when the cable pays out, lifting the counterweight).
    A straight lever with the cable tied at its tip matches this only for
    small beam angles φ (its reflected inertia is M_r/cos²φ).

    >>> beam = BalanceBeam(counterweight=10.0, cable_arm=0.5, weight_arm=0.3, beam_inertia=0.2)
    >>> round(beam.static_force(9.81), 6), round(beam.reflected_mass, 6)
    (58.86, 4.4)
    """

    counterweight: float
    cable_arm: float
    weight_arm: float
    beam_inertia: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "counterweight", _pos(self.counterweight, "BalanceBeam counterweight (kg)"))
        object.__setattr__(self, "cable_arm", _pos(self.cable_arm, "BalanceBeam cable_arm (m)"))
        object.__setattr__(self, "weight_arm", _pos(self.weight_arm, "BalanceBeam weight_arm (m)"))
        object.__setattr__(self, "beam_inertia", _pos(self.beam_inertia, "BalanceBeam beam_inertia (kg·m²)", allow_zero=True))

    @property
    def ratio(self) -> float:
        """b/a: counterweight arm over cable arm."""
        return self.weight_arm / self.cable_arm

    def static_force(self, g: float) -> float:
        """T_s = m_cw·g·(b/a), N."""
        return self.counterweight * g * self.ratio

    @property
    def reflected_mass(self) -> float:
        """M_r = m_cw·(b/a)² + J/a², kg, felt along the cable."""
        return self.counterweight * self.ratio**2 + self.beam_inertia / self.cable_arm**2

    @classmethod
    def matching(cls, load: float, reflected: float, *, unloading_error: float = 0.0,
                 cable_arm: float = 0.5) -> "BalanceBeam":
        """The massless-beam design that carries (1 + δ)·load·g and reflects ``reflected`` kg.

        From m_cw·r·g = (1 + δ)·load·g and m_cw·r² = reflected: r = reflected / ((1 + δ)·load),
        m_cw = (1 + δ)·load / r; weight_arm = r·cable_arm.

        >>> b = BalanceBeam.matching(3.0, 3.0, unloading_error=-0.005)
        >>> round(b.static_force(9.81) / (3.0 * 9.81), 12), round(b.reflected_mass, 12)
        (0.995, 3.0)
        """
        if not load > 0 or not reflected > 0:
            raise RigError(f"BalanceBeam.matching(load={load!r}, reflected={reflected!r}); expected both > 0 kg")
        r = reflected / ((1.0 + unloading_error) * load)
        m_cw = (1.0 + unloading_error) * load / r
        return cls(counterweight=m_cw, cable_arm=cable_arm, weight_arm=r * cable_arm)


@dataclass(frozen=True)
class ConstantForce:
    """An ideal constant-tension unloader: T = force, N, and no inertia of its own."""

    force: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _pos(self.force, "ConstantForce force (N)", allow_zero=True))

    def static_force(self, g: float) -> float:
        return self.force

    @property
    def reflected_mass(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Suspension:
    """One suspended link: where its cable attaches, what pulls it, what rides on it.

    Parameters
    ----------
    link : 0-based index of the suspended link into ``arm.links`` (``link=1`` hangs link 2);
        scenario files (``[[rig.suspension]] link = 2``), messages, reports and column names
        number links from 1
    unloader : BalanceBeam or ConstantForce
    hook_mass : kg of hook, pulley block and cable end at the point; it moves
        with the link in every direction (the paper's comoving added mass).
    point : (3,) suspension point in the link's frame, m; None: the link's centre of mass.
    lateral_offset : m, the carriage track's offset across the boom from the boom's centre line
        (perpendicular to the boom, horizontal); None: the suspension point's offset at the start
        (for the paper arm's link 3 its offset d3). The same words as the scenario key's
        (:data:`zerog.scenario.schema.LATERAL_OFFSET`); see the rig's geometry in :mod:`zerog.rig.geometry`.
    """

    link: int
    unloader: BalanceBeam | ConstantForce
    hook_mass: float = 0.0
    point: tuple[float, float, float] | None = None
    lateral_offset: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.link, bool) or not isinstance(self.link, (int, np.integer)) or self.link < 0:
            raise RigError(f"Suspension link = {self.link!r}; expected a 0-based link index (0 is link 1)")
        if not isinstance(self.unloader, (BalanceBeam, ConstantForce)):
            raise RigError(f"Suspension unloader = {self.unloader!r}; expected a BalanceBeam or ConstantForce")
        object.__setattr__(self, "hook_mass", _pos(self.hook_mass, "Suspension hook_mass (kg)", allow_zero=True))
        if self.point is not None:
            p = tuple(float(x) for x in self.point)
            if len(p) != 3 or not all(math.isfinite(x) for x in p):
                raise RigError(f"Suspension point = {self.point!r}; expected 3 finite numbers in m")
            object.__setattr__(self, "point", p)
        if self.lateral_offset is not None and not math.isfinite(float(self.lateral_offset)):
            raise RigError(f"Suspension lateral_offset = {self.lateral_offset!r}; expected a finite number in m")


@dataclass(frozen=True)
class Measurement:
    """The measure → command loop.

    Parameters
    ----------
    rate_hz : sample rate of the joint-angle measurement, Hz; None: continuous
        (the servos see the true angles at every instant, no latency, no noise).
    latency_s : delay from sampling to the servo command, s (≥ 0).
    noise_rad : standard deviation of the angle noise, rad (≥ 0); seeded by ``seed``.
    """

    rate_hz: float | None = None
    latency_s: float = 0.0
    noise_rad: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rate_hz is not None:
            object.__setattr__(self, "rate_hz", _pos(self.rate_hz, "Measurement rate_hz (Hz)"))
        object.__setattr__(self, "latency_s", _pos(self.latency_s, "Measurement latency_s (s)", allow_zero=True))
        object.__setattr__(self, "noise_rad", _pos(self.noise_rad, "Measurement noise_rad (rad)", allow_zero=True))
        if self.rate_hz is None and (self.latency_s > 0 or self.noise_rad > 0):
            raise RigError("Measurement latency_s and noise_rad need a sample rate; expected rate_hz > 0 with them")


@dataclass(frozen=True)
class Rig:
    """The whole suspension rig.

    Parameters
    ----------
    suspensions : one :class:`Suspension` per suspended link
    boom_height : height of the carriage pulleys above frame 0's origin, m
    rotation : the boom's rotation servo (rad)
    linear : the carriages' linear servos (m), one spec for all
    measurement : the measure → command loop
    ideal : infinitely fast servos: every carriage exactly above its point at every instant
    """

    suspensions: tuple[Suspension, ...]
    boom_height: float = 3.0
    rotation: Servo = Servo(bandwidth_hz=2.0, damping=0.9)
    linear: Servo = Servo(bandwidth_hz=3.0, damping=0.9)
    measurement: Measurement = Measurement()
    ideal: bool = False

    def __post_init__(self) -> None:
        s = tuple(self.suspensions)
        if not s or not all(isinstance(x, Suspension) for x in s):
            raise RigError("Rig suspensions: expected one or more Suspension(...)")
        links = [x.link for x in s]
        if len(set(links)) != len(links):
            raise RigError(f"Rig suspensions hang links {[k + 1 for k in links]}; expected each link at most once")
        object.__setattr__(self, "suspensions", s)
        object.__setattr__(self, "boom_height", _pos(self.boom_height, "Rig boom_height (m)"))

    def check(self, arm: Arm) -> None:
        """Raise RigError unless the rig fits ``arm`` (joint 1 vertical, links exist, boom above the arm)."""
        for sp in self.suspensions:
            if sp.link >= arm.n:
                raise RigError(f"a suspension hangs link {sp.link + 1} (index {sp.link}); the arm has links 1..{arm.n}")
        if not arm.links[0].revolute:
            raise RigError("the rig's boom follows joint 1, which must be revolute about the vertical")

        z0 = joint_axes(arm, np.zeros(arm.n))[0][0]
        if z0[2] < 1 - 1e-9:
            raise RigError(f"the rig's boom turns about the upward vertical; joint 1's axis points along "
                           f"{np.round(z0, 6).tolist()}, expected (0, 0, 1) (tilt the base back upright)")

    def field(self, arm: Arm, g: float, *, target_g: float = 0.0) -> "Offload":
        """The compound field this rig realises in its ideal limit, as a :class:`zerog.Offload`.

        Ideal limit: infinitely fast servos and continuous measurement, so
        every cable hangs vertically above its point at every instant. Then,
        per suspended link k (mass m, hook h, unloader static force T_s and
        reflected mass M_r, suspension point p):

        - the hook moves with the link and weighs: a comoving added mass h at p;
        - the cable pulls up with T = T_s − M_r·z̈_p: a lift T_s at p and a
          vertical-only inertia M_r that weighs nothing (the beam's pivot
          carries the counterweight): ``reflected_mass`` M_r;
        - δ_k = T_s / ((m + h)·g) − 1, so T_s = (1 + δ_k)(m + h)·g, the paper's
          form with added mass h. The net static load on the link is then
          δ_k·(m + h)·g (residual gravity −δ_k × its 1 g holding torque).

        ``unloading_error`` is one δ when all suspensions share it (to 1e-12),
        else one per link (0 on links no cable holds). g: m/s² (> 0; the
        field's gravity, and the g the unloaders' static forces are taken at). ``target_g``: m/s², the
        gravity the rig offloads to (0, orbit, by default), recorded in the field
        (:attr:`zerog.Offload.target_g`); δ_k stays against the full weight, and
        ``field.target_errors(arm)`` gives it against the target load.

        >>> import zerog
        >>> arm = zerog.paper_arm()
        >>> f = Rig.paper(arm, unloading_error=-0.005).field(arm, 9.81)
        >>> round(f.unloading_error, 12), [round(x, 12) for x in f.reflected_mass], f.suspended
        (-0.005, [0.0, 3.0, 2.0], (1, 2))
        """
        self.check(arm)
        if isinstance(g, bool) or not isinstance(g, (int, float, np.integer, np.floating)) or not (
                math.isfinite(float(g)) and float(g) > 0):
            raise RigError(f"Rig.field g = {g!r}; expected a finite number > 0 in m/s² (a rig carries weight)")
        g = float(g)
        n = arm.n
        hooks, refl, deltas = [0.0] * n, [0.0] * n, [0.0] * n
        pts: list = [None] * n
        for sp in self.suspensions:
            k = sp.link
            load = arm.links[k].mass + sp.hook_mass
            if not load > 0:
                raise RigError(f"link {k + 1} is suspended but it and its hook weigh nothing (mass 0 kg); "
                               "expected a link or hook with mass under each cable")
            ts = sp.unloader.static_force(g)
            d = ts / (load * g) - 1.0
            if abs(d) <= DELTA_ROUNDING:  # an unloader made for δ = 0 (its rounding of T_s/(load·g) − 1): exactly 0
                d = 0.0
            if not -1.0 < d < 1.0:
                raise RigError(f"the unloader of link {k + 1} carries {ts:.6g} N, (1 + δ)·(m + hook)·g with δ = {d:.6g} "
                               f"for m + hook = {load:.6g} kg at g = {g:g} m/s²; expected δ in (−1, 1)")
            hooks[k], refl[k], deltas[k], pts[k] = sp.hook_mass, sp.unloader.reflected_mass, d, sp.point
        susp = tuple(sorted(sp.link for sp in self.suspensions))
        ds = [deltas[k] for k in susp]
        delta = ds[0] if max(ds) - min(ds) <= 1e-12 else tuple(deltas)
        return Offload(added_mass=tuple(hooks), unloading_error=delta, g=g, suspended=susp,
                       points=None if all(p is None for p in pts) else tuple(pts), added_mass_model="comoving",
                       reflected_mass=tuple(refl), target_g=target_g)

    @classmethod
    def paper(cls, arm: Arm, *, unloading_error: float = -0.005, hook_fraction: float = 0.0,
              target_g: float = 0.0, g: float | None = None, **kw) -> "Rig":
        """The paper's rig on its arm: links 2..n hung at their centres of mass by balance beams whose
        counterweight reflects M_i = m_i along the cable and whose static force carries
        (1 + δ)·(m_i + hook)·g, with a hook of ``hook_fraction``·m_i at each point.

        Offloading to a target gravity ``target_g`` > 0 (m/s², e.g. 1.62 for the Moon; the test's ``g``
        must then be given), each beam carries (1 + δ)·((m_i + hook)·g − m_i·target_g): δ is the error
        against the target load (:func:`zerog.fields.weight_error`)."""
        if target_g and g is None:
            raise RigError(f"Rig.paper target_g = {target_g!r} m/s² needs the test's g; expected g in m/s² as well")
        sus = []
        for k in range(1, arm.n):
            m = arm.links[k].mass
            hook = hook_fraction * m
            dw = unloading_error if not target_g else weight_error(unloading_error, m, hook, g, target_g)
            beam = BalanceBeam.matching(m + hook, m, unloading_error=dw)
            sus.append(Suspension(link=k, unloader=beam, hook_mass=hook))
        return cls(tuple(sus), **kw)
