"""The ``[rig]`` section of a scenario file → a :class:`~zerog.rig.Rig`.

::

    [rig]
    boom_height = 3.0              # m, carriage pulleys above frame 0
    ideal = false                  # true: infinitely fast servos, vertical cables

    [rig.rotation]                 # the boom's servo; rad, or *_deg keys in degrees
    bandwidth_hz = 2.0
    damping = 0.9
    v_max_deg_s = 30.0             # optional, default: no limit
    a_max_deg_s2 = 60.0

    [rig.linear]                   # the carriages' servos; m
    bandwidth_hz = 3.0
    damping = 0.9
    v_max = 0.5                    # m/s
    a_max = 2.0                    # m/s²

    [rig.measurement]              # optional; default continuous
    rate_hz = 100.0
    latency_s = 0.005
    noise_deg = 0.001
    seed = 0

    [[rig.suspension]]             # one per suspended link (1-based link numbers)
    link = 2
    unloader = "balance-beam"      # or "constant-force"
    hook_mass = 0.1                # kg at the point, moves with the link
    reflected_mass = 3.0           # kg the beam reflects along the cable ...
    unloading_error = -0.005       # ... and δ of its static force, (1 + δ)(m + hook)·g
    # or the beam itself: counterweight, cable_arm, weight_arm, beam_inertia
    # constant-force: force = N, or unloading_error = δ

Defaults are those of :class:`~zerog.rig.parts.Rig` and
:class:`~zerog.rig.parts.Servo`.
"""

from __future__ import annotations

import math

import numpy as np

from ..arm import Arm
from ..errors import ScenarioError, ZerogError
from ..fields import weight_error
from ..kinematics import frames
from .parts import BalanceBeam, ConstantForce, Measurement, Rig, Servo, Suspension

__all__ = ["parse_rig", "check_rig_along"]

DEG = math.pi / 180.0


def _servo(r, sec: dict, prefix: str, angular: bool, default: Servo) -> Servo:
    r.unknown(sec, prefix, r.allowed(prefix))
    kw = {"bandwidth_hz": r.number(sec, f"{prefix}.bandwidth_hz", default=default.bandwidth_hz),
          "damping": r.number(sec, f"{prefix}.damping", default=default.damping)}
    for key, deg_key in (("v_max", "v_max_deg_s"), ("a_max", "a_max_deg_s2")):
        if key in sec and deg_key in sec:
            raise r.err(f"{prefix}.{key}", f"given both as {key} and {deg_key}; expected only one")
        if angular and deg_key in sec:
            kw[key] = r.number(sec, f"{prefix}.{deg_key}") * DEG
        elif key in sec:
            kw[key] = r.number(sec, f"{prefix}.{key}")
    return Servo(**kw)


def _keyed(e: ZerogError) -> bool:
    """An error that already names its key (and carries the file:line prefix)."""
    return bool(getattr(e, "key", None)) or isinstance(e, ScenarioError)


def _weight_error(r, sd: dict, p: str, link_mass: float, hook: float, g: float) -> float:
    """``{p}.unloading_error``, against the target load (:attr:`r.target_g`), as δ against the full weight."""
    delta = r.unloading_error(sd, p)
    if not r.target_g:
        return delta
    if not r.target_g < g:
        raise r.bad("field.g", g, f"a gravity above the target's {r.target_g:g} m/s² ([target] gravity): a rig "
                                  "carries the weight the target does not have")
    return weight_error(delta, link_mass, hook, g, r.target_g)


def parse_rig(r, data: dict, arm: Arm, g: float) -> Rig | None:
    """Read ``data['rig']`` with the scenario reader ``r``; None if the file has no [rig].

    Bounds, units and defaults are those declared in :mod:`zerog.scenario.schema`;
    link numbers are 1-based in the file and in every message.
    """
    if "rig" not in data:
        return None
    sec = r.table(data, "rig")
    r.unknown(sec, "rig", r.allowed("rig"))
    rotation = (_servo(r, r.table(sec, "rig.rotation"), "rig.rotation", True, Rig.rotation) if "rotation" in sec
                else Rig.rotation)
    linear = (_servo(r, r.table(sec, "rig.linear"), "rig.linear", False, Rig.linear) if "linear" in sec
              else Rig.linear)
    measurement = Measurement()
    if "measurement" in sec:
        m = r.table(sec, "rig.measurement")
        r.unknown(m, "rig.measurement", r.allowed("rig.measurement"))
        if "noise_rad" in m and "noise_deg" in m:
            raise r.err("rig.measurement.noise_rad", "given both as noise_rad and noise_deg; expected only one")
        noise = (r.number(m, "rig.measurement.noise_deg") * DEG if "noise_deg" in m
                 else r.number(m, "rig.measurement.noise_rad"))
        rate = r.number(m, "rig.measurement.rate_hz") if "rate_hz" in m else None
        latency = r.number(m, "rig.measurement.latency_s")
        seed = r.integer(m, "rig.measurement.seed")
        try:
            measurement = Measurement(rate_hz=rate, latency_s=latency, noise_rad=noise, seed=seed)
        except ZerogError as e:
            if _keyed(e):
                raise
            raise r.err("rig.measurement", str(e)) from None
    raw = sec.get("suspension")
    if not isinstance(raw, list) or not raw or not all(isinstance(x, dict) for x in raw):
        raise r.err("rig.suspension", "expected one or more [[rig.suspension]] tables, one per suspended link")
    suspensions = []
    first: dict[int, int] = {}  # link -> the suspension table that hangs it
    for i, sd in enumerate(raw, start=1):
        p = f"rig.suspension[{i}]"
        r.unknown(sd, p, r.allowed("rig.suspension[]"))
        link = r.integer(sd, f"{p}.link", hi=arm.n)
        if link in first:
            raise r.bad(f"{p}.link", link, f"each link hung by one cable at most (rig.suspension[{first[link]}] "
                                           f"hangs link {link} already)")
        first[link] = i
        k = link - 1
        kind = r.string(sd, f"{p}.unloader")
        hook = r.number(sd, f"{p}.hook_mass")
        load = arm.links[k].mass + hook
        if kind == "constant-force":
            if "force" in sd and "unloading_error" in sd:
                raise r.err(f"{p}.force", "given both force and unloading_error; expected only one")
            if "force" in sd:
                force = r.number(sd, f"{p}.force")
            else:  # δ against the target load (the full weight in orbit; zerog.fields.weight_error)
                delta = _weight_error(r, sd, p, arm.links[k].mass, hook, g)
                force = (1.0 + delta) * load * g
            unloader = ConstantForce(force)
        else:
            beam_keys = {"counterweight", "cable_arm", "weight_arm"}
            if beam_keys & set(sd) and ({"reflected_mass", "unloading_error"} & set(sd)):
                raise r.err(p, "gives both the beam (counterweight, arms) and reflected_mass/unloading_error; "
                               "expected one way")
            try:
                if beam_keys & set(sd):
                    unloader = BalanceBeam(counterweight=r.number(sd, f"{p}.counterweight"),
                                           cable_arm=r.number(sd, f"{p}.cable_arm"),
                                           weight_arm=r.number(sd, f"{p}.weight_arm"),
                                           beam_inertia=r.number(sd, f"{p}.beam_inertia"))
                else:
                    refl = r.number(sd, f"{p}.reflected_mass", default=arm.links[k].mass)
                    if load <= 0:
                        raise r.bad(f"{p}.link", link, "a link with mass to suspend (this one carries none)")
                    delta = _weight_error(r, sd, p, arm.links[k].mass, hook, g)
                    if "reflected_mass" not in sd and not refl > 0:
                        raise r.missing(f"{p}.reflected_mass", "a number > 0, in kg (the link has no mass to "
                                                               "default it to)")
                    unloader = BalanceBeam.matching(load, refl, unloading_error=delta)
            except ZerogError as e:
                if _keyed(e):
                    raise
                raise r.err(p, str(e)) from None
        point = tuple(r.vector(sd, f"{p}.point", 3)) if "point" in sd else None
        lateral = r.number(sd, f"{p}.lateral_offset") if "lateral_offset" in sd else None
        suspensions.append(Suspension(link=k, unloader=unloader, hook_mass=hook, point=point, lateral_offset=lateral))
    boom = r.number(sec, "rig.boom_height")
    ideal = r.boolean(sec, "rig.ideal")
    try:
        rig = Rig(tuple(suspensions), boom_height=boom, rotation=rotation, linear=linear, measurement=measurement,
                  ideal=ideal)
        rig.check(arm)
    except ZerogError as e:
        if _keyed(e):
            raise
        raise r.err("rig", str(e)) from None
    return rig


def check_rig_along(r, rig: Rig, arm: Arm, q: np.ndarray, t: np.ndarray, g: float) -> None:
    """The rig along the motion: every suspension point below the carriage pulleys, every cable pulling.

    ``q`` (K, n) are the joint values at the sample times ``t`` (K,). In the
    ideal limit (cables vertical) cable k pulls with T = T_s − M_r·z̈_p (its
    unloader's static force less its reflected mass times the point's
    vertical acceleration, from the sampled motion); T ≤ 0 means a slack or
    pushing cable, a rig that cannot follow the motion.
    """
    top = float(np.array(arm.base)[2, 3]) + rig.boom_height
    links = [sp.link for sp in rig.suspensions]
    points = [np.asarray(arm.links[k].com if sp.point is None else sp.point, dtype=float)
              for k, sp in zip(links, rig.suspensions)]
    # the points' heights by the numpy kinematics (zerog.rig.geometry.point_heights is the same in numba, whose
    # import alone costs more than `zerog check` may take)
    F = frames(arm, np.atleast_2d(np.asarray(q, dtype=float)))  # (K, n + 1, 4, 4)
    Zs = np.stack([F[:, k + 1, 2, :3] @ p + F[:, k + 1, 2, 3] for k, p in zip(links, points)], axis=1)
    for i, sp in enumerate(rig.suspensions, start=1):
        k = sp.link
        z = Zs[:, i - 1]
        j = int(np.argmax(z))
        if not z[j] < top:
            raise r.bad("rig.boom_height", rig.boom_height,
                        f"the carriage pulleys above every suspension point along the motion: the point of link "
                        f"{k + 1} (rig.suspension[{i}]) reaches {z[j]:.4g} m at t = {t[j]:g} s, the pulleys are at "
                        f"{top:.4g} m", hint="raise the boom")
        if t.size >= 3:
            zdd = np.gradient(np.gradient(z, t), t)
            T = sp.unloader.static_force(g) - sp.unloader.reflected_mass * zdd
            j = int(np.argmin(T))
            if not T[j] > 0:
                key = f"rig.suspension[{i}]"
                raise r.err(key, f"the cable of link {k + 1} goes slack: its tension T = T_s − M_r·z̈ falls to "
                                 f"{T[j]:.4g} N at t = {t[j]:g} s (static force {sp.unloader.static_force(g):.4g} N, "
                                 f"reflected mass {sp.unloader.reflected_mass:.4g} kg, point accelerating "
                                 f"{zdd[j]:.4g} m/s² up); expected a tension > 0 along the motion (a slower motion "
                                 "or a lighter beam)")
