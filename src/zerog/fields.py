"""What acts on each link besides its joints: gravity and the offload device.

Three fields (frozen descriptions, resolved against an arm by :func:`loads`):

- :class:`Orbit` — nothing: zero g.
- :class:`Ground` — plain 1 g: gravity ``-g·z0`` on every link.
- :class:`Offload` — the seed paper's *compound force field*: gravity, plus on
  each suspended link i an unloading device whose moving parts of mass M_i sit
  at the suspension point (by default the link's centre of mass) and whose
  cable pulls up with ``(1 + δ)·(m_i + M_i)·g``, vertical, at that point. δ is
  the unloading error: δ < 0 under-unloads (the paper's δ = −0.5 %). With
  δ = 0 the residual gravity vanishes and only the device's added inertia is
  left.

Two added-mass models:

- ``"comoving"`` (the paper's): the device's mass moves with the link in
  every direction, a point mass M_i fixed to the link at the suspension point.
- ``"vertical"``: a balance-beam counterweight reflects its inertia only
  along the vertical cable: kinetic energy ½·M_i·ż_p², none for horizontal
  motion of the point.

In both, M_i's weight acts at the suspension point and the unloading force
carries it. The unloading force is conservative (constant, vertical), so it
belongs to the potential energy: P_lift = −(1 + δ)(m_i + M_i)·g·z_p.

A real rig (:meth:`zerog.rig.Rig.field`) has both kinds at once: a hook that
moves with the link and weighs (``added_mass``, comoving), and a balance
beam's counterweight whose inertia is reflected along the cable but whose
weight the beam's pivot carries, not the cable (``reflected_mass``: kinetic
energy ½·R_i·ż_p², no weight, no part of the lift). δ may differ link by link
(``unloading_error`` as one value per link): each beam is set on its own.

Target environments
-------------------
A rig may offload to a fraction of g rather than to zero: a lunar or Martian
test (NASA's ARGOS offloads to 0 g, 1/6 g and 3/8 g). The *target* gravity g_t
is then what the arm should feel: an ideal unloader carries the weight the
target does not have, (m_i + M_i)·g − m_i·g_t (the device's own mass M_i does
not exist in the target, so it is carried whole), and the unloading error δ is
the error against that load:

    T_i = (1 + δ)·((m_i + M_i)·g − m_i·g_t).

With no device mass that weighs (M_i = 0: balance beams, whose counterweight's
weight the pivot carries) this is (1 + δ)(1 − g_t/g)·m_i·g. ``Offload``'s own
``unloading_error`` stays the error against the full weight (what every engine
reads, δ_w with T_i = (1 + δ_w)(m_i + M_i)·g); :func:`weight_error` and
:func:`target_error` convert, and :func:`target_field` gives the field a run is
compared with (:class:`Orbit` for g_t = 0, else :class:`Ground` at g_t).
:data:`TARGETS` names the usual ones.

SI units: kg, m, m/s².
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .arm import Arm
from .errors import FieldError
from .validate import number

__all__ = ["Orbit", "Ground", "Offload", "Field", "Loads", "loads", "FieldError", "G_STANDARD", "describe", "ground_g",
           "TARGETS", "target_gravity", "target_field", "target_name", "weight_error", "target_error"]

#: Standard gravity used when none is given, m/s² (DESIGN.md: g = 9.81 unless set).
G_STANDARD = 9.81

#: Named target environments, surface gravity in m/s²: the Moon 1.62 and Mars 3.71 (NASA's planetary fact
#: sheets, nssdc.gsfc.nasa.gov/planetary/factsheet: 1.62 and 3.71 m/s²), and orbit 0.
TARGETS = {"orbit": 0.0, "moon": 1.62, "mars": 3.71}


def _number(value, what: str, unit: str = "", *, lo: float | None = None, lo_open: bool = False, hi: float | None = None, hi_open: bool = False) -> float:
    return number(value, what, error=FieldError, unit=unit, lo=lo, lo_open=lo_open, hi=hi, hi_open=hi_open)


@dataclass(frozen=True)
class Orbit:
    """Zero g: nothing acts on the links but the joints.

    >>> Orbit().g
    0.0
    """

    @property
    def g(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Ground:
    """Plain 1 g: gravity ``-g·z0`` on every link, m/s².

    >>> Ground().g
    9.81
    """

    g: float = G_STANDARD

    def __post_init__(self) -> None:
        object.__setattr__(self, "g", _number(self.g, "Ground g", "m/s²", lo=0.0))


@dataclass(frozen=True)
class Offload:
    """The paper's compound force field: gravity + unloading force + the device's added mass.

    Parameters
    ----------
    added_mass : sequence of float, one per link
        M_i, kg, of the unloading device's moving parts on link i (0 for a
        link that carries none). Must be 0 on links that are not suspended.
    unloading_error : float, or one float per link
        δ, in (−1, 1): the cable pulls with (1 + δ)·(m_i + M_i)·g. One value
        per link (entries of unsuspended links unused) when the devices differ.
    g : float
        m/s².
    suspended : sequence of int, optional
        0-based indices of the suspended links. Default: every link. (The
        paper suspends its links 2 and 3, indices 1 and 2; suspending the
        upright changes nothing, its centre of mass stays on the vertical axis.)
    points : sequence of (3,) or None, optional
        Suspension point of each link in its link frame, m; ``None`` (or a
        ``None`` entry) means the link's centre of mass.
    added_mass_model : {"comoving", "vertical"}
        How ``added_mass`` moves (see the module docstring); it always weighs.
    reflected_mass : sequence of float, one per link, optional
        R_i, kg: inertia felt only along the vertical at the suspension point
        and carrying no weight (a balance beam's counterweight reflected
        through its lever). Must be 0 on links that are not suspended.
    target_g : float
        m/s², the gravity the offload is meant to leave (0: orbit, the default; 1.62: the Moon; see
        :data:`TARGETS`). It does not change the physics: ``unloading_error`` is always against the full
        weight. It says what the test stands for: :meth:`target_errors` gives δ against the target load, and
        a run is compared with :func:`target_field`. Build from a δ against the target with
        :meth:`to_target`.

    >>> Offload(added_mass=(0.0, 3.0, 2.0), unloading_error=-0.005, suspended=(1, 2)).unloading_error
    -0.005
    """

    added_mass: tuple[float, ...]
    unloading_error: float = 0.0
    g: float = G_STANDARD
    suspended: tuple[int, ...] | None = None
    points: tuple[tuple[float, float, float] | None, ...] | None = None
    added_mass_model: Literal["comoving", "vertical"] = "comoving"
    reflected_mass: tuple[float, ...] | None = None
    target_g: float = 0.0

    def __post_init__(self) -> None:
        try:
            M = tuple(self.added_mass)
        except TypeError:
            raise FieldError(f"Offload added_mass = {self.added_mass!r}; expected one mass in kg per link") from None
        M = tuple(_number(m, f"Offload added_mass of link {i + 1}", "kg", lo=0.0) for i, m in enumerate(M))
        object.__setattr__(self, "added_mass", M)
        d = self.unloading_error
        if isinstance(d, (list, tuple, np.ndarray)):
            d = tuple(_number(x, f"Offload unloading_error δ of link {i + 1}", lo=-1.0, lo_open=True, hi=1.0, hi_open=True)
                      for i, x in enumerate(d))
        else:
            d = _number(d, "Offload unloading_error δ", lo=-1.0, lo_open=True, hi=1.0, hi_open=True)
        object.__setattr__(self, "unloading_error", d)
        if self.reflected_mass is not None:
            try:
                R = tuple(self.reflected_mass)
            except TypeError:
                raise FieldError(f"Offload reflected_mass = {self.reflected_mass!r}; expected one mass in kg per link "
                                 "or None") from None
            object.__setattr__(self, "reflected_mass",
                               tuple(_number(r, f"Offload reflected_mass of link {i + 1}", "kg", lo=0.0) for i, r in enumerate(R)))
        object.__setattr__(self, "g", _number(self.g, "Offload g", "m/s²", lo=0.0))
        object.__setattr__(self, "target_g", _number(self.target_g, "Offload target_g", "m/s²", lo=0.0))
        if self.target_g > 0 and not self.target_g < self.g:
            raise FieldError(f"Offload target_g = {self.target_g:g} m/s² is not below g = {self.g:g} m/s²; expected a "
                             "target lighter than the test's gravity (0 for orbit)")
        if self.suspended is not None:
            s = tuple(self.suspended)
            for k in s:
                if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
                    raise FieldError(f"Offload suspended holds {k!r}; expected 0-based link indices (integers: 0 is link 1)")
            if len(set(s)) != len(s):
                raise FieldError(f"Offload suspended = {s!r} names a link twice; expected distinct link indices")
            object.__setattr__(self, "suspended", tuple(int(k) for k in s))
        if self.points is not None:
            pts = []
            for i, p in enumerate(self.points):
                if p is None:
                    pts.append(None)
                    continue
                try:
                    v = tuple(float(c) for c in p)
                except (TypeError, ValueError):
                    raise FieldError(f"Offload point of link {i + 1} = {p!r}; expected 3 numbers (x, y, z) in m or None") from None
                if len(v) != 3 or not all(math.isfinite(c) for c in v):
                    raise FieldError(f"Offload point of link {i + 1} = {p!r}; expected 3 finite numbers (x, y, z) in m or None")
                pts.append(v)
            object.__setattr__(self, "points", tuple(pts))
        if self.added_mass_model not in ("comoving", "vertical"):
            raise FieldError(
                f"Offload added_mass_model = {self.added_mass_model!r}; expected 'comoving' (the paper's) or 'vertical' (balance beam)"
            )

    def link_errors(self, n: int) -> tuple[float, ...]:
        """δ of each of ``n`` links: the one δ repeated, or the per-link values (checked for length n)."""
        d = self.unloading_error
        if isinstance(d, tuple):
            if len(d) != n:
                raise FieldError(f"Offload unloading_error has {len(d)} value(s); expected one δ per link ({n}) or one δ")
            return d
        return (d,) * n

    def target_errors(self, arm: Arm) -> tuple[float, ...]:
        """δ of each link against its target load, (m + M)·g − m·g_t (:func:`target_error`); with
        ``target_g`` = 0 the field's own δ. Entries of unsuspended links are 0.
        """
        n = arm.n
        d = self.link_errors(n)
        sus = range(n) if self.suspended is None else self.suspended
        out = [0.0] * n
        for k in sus:
            out[k] = d[k] if self.target_g == 0 else target_error(d[k], arm.links[k].mass, self.added_mass[k],
                                                                   self.g, self.target_g)
        return tuple(out)

    @classmethod
    def to_target(cls, arm: Arm, *, added_mass, unloading_error, g: float, target_g: float, **kw) -> "Offload":
        """The offload to ``target_g`` m/s² whose unloaders err by ``unloading_error`` δ against the target load:
        each suspended link's cable pulls with (1 + δ)·((m + M)·g − m·g_t) (:func:`weight_error`).

        ``unloading_error``: one δ or one per link; the rest as the class's parameters.

        >>> import zerog
        >>> f = Offload.to_target(zerog.paper_arm(), added_mass=(0.0, 0.0, 0.0), unloading_error=0.0, g=9.81,
        ...                       target_g=1.62, suspended=(1, 2))
        >>> round(f.unloading_error, 12), f.target_errors(zerog.paper_arm())
        (-0.165137614679, (0.0, 0.0, 0.0))
        """
        n = arm.n
        M = tuple(added_mass)
        if len(M) != n:
            raise FieldError(f"Offload added_mass has {len(M)} value(s); expected one per link ({n})")
        d = unloading_error
        ds = tuple(d) if isinstance(d, (list, tuple, np.ndarray)) else (d,) * n
        if len(ds) != n:
            raise FieldError(f"Offload unloading_error has {len(ds)} value(s); expected one δ per link ({n}) or one δ")
        sus = tuple(range(n)) if kw.get("suspended") is None else tuple(kw["suspended"])
        w = [0.0] * n
        for k in sus:
            if 0 <= k < n:
                w[k] = weight_error(ds[k], arm.links[k].mass, M[k], g, target_g)
        vals = [w[k] for k in sus if 0 <= k < n]
        one = bool(vals) and max(vals) - min(vals) <= 1e-15 * max(1.0, max(abs(v) for v in vals))
        return cls(added_mass=M, unloading_error=vals[0] if one else tuple(w), g=g, target_g=target_g, **kw)

    @property
    def is_paper_form(self) -> bool:
        """True when the field is the paper's form: one δ, no reflected (weightless) mass.

        The compiled Lagrange generator and some exports handle this form only.
        """
        return not isinstance(self.unloading_error, tuple) and not any(self.reflected_mass or ())

    @classmethod
    def paper(cls, arm: Arm, unloading_error: float = -0.005, g: float = G_STANDARD, **kw) -> "Offload":
        """The paper's experiment: links 2..n suspended, each device's added mass equal to its link's mass.

        ("make added mass of unloading device equal to the all levels of the
        mechanical arm's quality themselves", δ = −0.5 %.)
        """
        suspended = kw.pop("suspended", tuple(range(1, arm.n)))
        M = tuple(arm.links[i].mass if i in suspended else 0.0 for i in range(arm.n))
        return cls(added_mass=M, unloading_error=unloading_error, g=g, suspended=suspended, **kw)


Field = Orbit | Ground | Offload


def target_gravity(target) -> float:
    """g_t in m/s² of a target: a name of :data:`TARGETS` ("orbit", "moon", "mars") or a number ≥ 0.

    >>> target_gravity("moon"), target_gravity(0), target_gravity(2.5)
    (1.62, 0.0, 2.5)
    """
    if isinstance(target, str):
        if target.lower() not in TARGETS:
            raise FieldError(f"target = {target!r}; expected one of {', '.join(TARGETS)} or a gravity in m/s² (≥ 0)")
        return TARGETS[target.lower()]
    return _number(target, "target gravity", "m/s²", lo=0.0)


def target_name(g_t: float) -> str:
    """The name of a target gravity: "orbit", "moon", "mars", or the value in m/s².

    >>> target_name(0.0), target_name(1.62), target_name(2.0)
    ('orbit', 'moon', '2 m/s²')
    """
    for name, v in TARGETS.items():
        if g_t == v:
            return name
    return f"{g_t:g} m/s²"


def target_field(g_t: float) -> "Orbit | Ground":
    """The field a ground test is compared with when it offloads to ``g_t`` m/s²: :class:`Orbit` for 0,
    else :class:`Ground` at ``g_t`` (the arm in the target environment, on a fixed base).

    >>> target_field(0.0), target_field(1.62)
    (Orbit(), Ground(g=1.62))
    """
    g_t = target_gravity(g_t)
    return Orbit() if g_t == 0.0 else Ground(g_t)


def _target_share(link_mass: float, device_mass: float, g: float, g_t: float, what: str) -> float:
    """(m + M)·g − m·g_t over (m + M)·g: the share of the weight an ideal unloader to g_t carries."""
    g = _number(g, f"{what} g", "m/s²", lo=0.0, lo_open=True)
    g_t = _number(g_t, f"{what} target gravity", "m/s²", lo=0.0)
    if not g_t < g:
        raise FieldError(f"{what}: target gravity {g_t:g} m/s² is not below the test's g = {g:g} m/s²; expected a "
                         "target lighter than the ground (an offload carries weight, it never adds it)")
    load = link_mass + device_mass
    if not load > 0:
        raise FieldError(f"{what}: link and device weigh nothing (m + M = {load:g} kg); expected mass under the cable")
    return 1.0 - link_mass * g_t / (load * g)


def weight_error(delta: float, link_mass: float, device_mass: float, g: float, g_t: float) -> float:
    """δ_w against the full weight of the δ against the target load: (1 + δ_w)(m + M)g = (1 + δ)((m + M)g − m·g_t).

    ``link_mass`` m and ``device_mass`` M in kg (M: the weighing device mass at the point; 0 for a balance beam
    whose counterweight the pivot carries), g and g_t in m/s². For g_t = 0 it is δ itself.

    >>> round(weight_error(0.0, 2.0, 0.0, 9.81, 1.62), 12)  # an ideal lunar offload carries 1 − 1.62/9.81
    -0.165137614679
    """
    share = _target_share(link_mass, device_mass, g, g_t, "weight_error")
    return delta if share == 1.0 else (1.0 + delta) * share - 1.0  # orbit: δ itself, not (1 + δ) − 1


def target_error(delta_w: float, link_mass: float, device_mass: float, g: float, g_t: float) -> float:
    """δ against the target load of the δ_w against the full weight (the inverse of :func:`weight_error`).

    >>> round(target_error(weight_error(-0.005, 2.0, 2.0, 9.81, 3.71), 2.0, 2.0, 9.81, 3.71), 12)
    -0.005
    """
    share = _target_share(link_mass, device_mass, g, g_t, "target_error")
    return delta_w if share == 1.0 else (1.0 + delta_w) / share - 1.0


def describe(field: Field, arm: Arm | None = None) -> dict:
    """A field as plain data with 1-based link numbers, for reports (``summary.json``); SI units.

    With ``arm``, an offload to a target (``target_g`` > 0) also gives each link's δ against its target
    load (``unloading_error_vs_target``, one per link, 0 on unsuspended links).

    Examples
    --------
    >>> describe(Offload(added_mass=(0.0, 3.0, 2.0), unloading_error=-0.005, suspended=(1, 2)))["suspended_links"]
    [2, 3]
    """
    if isinstance(field, Orbit):
        return {"type": "orbit", "g": 0.0}
    if isinstance(field, Ground):
        return {"type": "ground", "g": field.g}
    if not isinstance(field, Offload):
        raise FieldError(f"field = {field!r}; expected zerog.Orbit(), zerog.Ground() or zerog.Offload(...)")
    n = len(field.added_mass)
    sus = list(range(n)) if field.suspended is None else sorted(field.suspended)
    d = field.unloading_error
    out = {"type": "offload", "g": field.g,
           "unloading_error": list(d) if isinstance(d, tuple) else d,
           "suspended_links": [k + 1 for k in sus],
           "added_mass_kg": list(field.added_mass), "added_mass_model": field.added_mass_model,
           "reflected_mass_kg": list(field.reflected_mass) if field.reflected_mass is not None else [0.0] * n,
           "links": "lists hold one value per link, link 1 first"}
    if field.points is not None:
        out["points_m"] = [None if p is None else list(p) for p in field.points]
    if field.target_g > 0:
        out["target_g"] = field.target_g
        out["target"] = target_name(field.target_g)
        out["unloading_error_is"] = ("against the full weight (m + M)·g; unloading_error_vs_target is against the "
                                     "target load (m + M)·g − m·g_t")
        if arm is not None:
            out["unloading_error_vs_target"] = list(field.target_errors(arm))
    return out


def ground_g(field: Field) -> float:
    """g (m/s²) of the plain-1-g comparison beside a run in ``field``.

    The field's own g where it has one (:class:`Ground`, :class:`Offload`;
    0 is a valid g there and is kept); an :class:`Orbit` has no gravity of its
    own to compare with, so the comparison is at standard gravity
    :data:`G_STANDARD`, said so in the run's outputs.

    >>> ground_g(Ground(g=1.62)), ground_g(Orbit())
    (1.62, 9.81)
    """
    return G_STANDARD if isinstance(field, Orbit) else field.g


@dataclass(frozen=True)
class Loads:
    """A field resolved against an arm: numeric arrays the dynamics engines read.

    Attributes
    ----------
    g : float
        Gravity, m/s², acting along −z of the world.
    mass : (n,) kg
        Rigid mass of each link, including a comoving device mass.
    com : (n, 3) m
        Centre of mass of that rigid mass, in link frame i.
    inertia : (n, 3, 3) kg·m²
        Its inertia about ``com``, link frame i axes.
    vmass : (n,) kg
        Vertical-only added mass of each link (the "vertical" model, and any
        reflected mass), at ``vpoint``; the engines give all of it weight.
    vpoint : (n, 3) m
        Where that mass hangs, link frame i.
    lift : (n,) N
        Constant upward force on each link (the unloading force), at ``lpoint``;
        it includes R·g for a reflected mass R, cancelling the weight the
        engines give that part of ``vmass`` (a reflected mass weighs nothing).
    lpoint : (n, 3) m
        Its point of application, link frame i.
    """

    g: float
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    vmass: np.ndarray
    vpoint: np.ndarray
    lift: np.ndarray
    lpoint: np.ndarray


def loads(arm: Arm, field: Field) -> Loads:
    """Resolve ``field`` against ``arm``: every mass, point and force, as arrays.

    A comoving added mass M at point p is merged into the link's rigid body
    (combined mass, centre of mass, and inertia by the parallel-axis theorem).
    """
    n = arm.n
    mass = np.array([lk.mass for lk in arm.links], dtype=float)
    com = np.array([lk.com for lk in arm.links], dtype=float)
    inertia = np.array([lk.inertia for lk in arm.links], dtype=float)
    zeros_n, zeros_n3 = np.zeros(n), np.zeros((n, 3))
    if isinstance(field, Orbit):
        return Loads(0.0, mass, com, inertia, zeros_n, zeros_n3.copy(), zeros_n.copy(), com.copy())
    if isinstance(field, Ground):
        return Loads(field.g, mass, com, inertia, zeros_n, zeros_n3.copy(), zeros_n.copy(), com.copy())
    if not isinstance(field, Offload):
        raise FieldError(f"field = {field!r}; expected zerog.Orbit(), zerog.Ground() or zerog.Offload(...)")

    if len(field.added_mass) != n:
        raise FieldError(
            f"Offload added_mass has {len(field.added_mass)} value(s); expected one per link ({n}) of arm {arm.name or ''}".rstrip()
        )
    suspended = tuple(range(n)) if field.suspended is None else field.suspended
    for k in suspended:
        if not 0 <= k < n:
            raise FieldError(f"Offload suspended holds link index {k} (link {k + 1}); expected indices in 0..{n - 1} "
                             f"(links 1..{n}) for this {n}-joint arm")
    for i, M in enumerate(field.added_mass):
        if M > 0 and i not in suspended:
            raise FieldError(
                f"Offload added_mass of link {i + 1} = {M:g} kg but link {i + 1} is not suspended; expected 0 there or link "
                f"{i + 1} (index {i}) in suspended"
            )
    R = np.zeros(n)
    if field.reflected_mass is not None:
        if len(field.reflected_mass) != n:
            raise FieldError(f"Offload reflected_mass has {len(field.reflected_mass)} value(s); expected one per link ({n})")
        R = np.array(field.reflected_mass, dtype=float)
        for i, r in enumerate(field.reflected_mass):
            if r > 0 and i not in suspended:
                raise FieldError(f"Offload reflected_mass of link {i + 1} = {r:g} kg but link {i + 1} is not suspended; "
                                 f"expected 0 there or link {i + 1} (index {i}) in suspended")
    deltas = field.link_errors(n)
    if field.points is not None and len(field.points) != n:
        raise FieldError(f"Offload points has {len(field.points)} entries; expected one per link ({n}), None for the centre of mass")
    pts = com.copy()
    if field.points is not None:
        for i, p in enumerate(field.points):
            if p is not None:
                pts[i] = p

    M = np.array(field.added_mass)
    lift = np.zeros(n)
    for k in suspended:
        # the unloading force, plus R·g: the engines give every vertical mass its weight, which a reflected mass
        # does not have (the beam's pivot carries it), so the lift carries it back out
        lift[k] = (1.0 + deltas[k]) * (mass[k] + M[k]) * field.g + R[k] * field.g
    if field.added_mass_model == "vertical":
        return Loads(field.g, mass, com, inertia, M + R, pts, lift, pts.copy())

    # comoving: merge the point mass M at pts into each rigid body
    total = mass + M
    new_com = com.copy()
    new_inertia = inertia.copy()
    for i in range(n):
        if M[i] == 0.0:
            continue
        c = (mass[i] * com[i] + M[i] * pts[i]) / total[i]
        new_com[i] = c
        new_inertia[i] = inertia[i] + _parallel(mass[i], com[i] - c) + _parallel(M[i], pts[i] - c)
    return Loads(field.g, total, new_com, new_inertia, R, pts.copy() if np.any(R) else zeros_n3.copy(), lift, pts.copy())


def _parallel(m: float, r: np.ndarray) -> np.ndarray:
    """Inertia of point mass m at offset r: m·(|r|²·1 − r·rᵀ)."""
    return m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
