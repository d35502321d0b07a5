"""From the ground test to the orbit: what the rig added, taken out, with its uncertainty.

The measured torques are (:mod:`zerog.groundtest.identification`)

    τ_meas = τ_orbit(q, q̇, q̈) + G(q) + Y(q, q̇, q̈)·θ + ε,

G the arm's own gravity torque (designed masses), Y·θ the rig (net lift,
hook and reflected masses), the joints' friction and the sensors' offsets.
The orbit torques of the motion run are then

    τ̂_orbit = τ_meas − G(q) − Y·θ̂,

the rigid-body torques the same motion needs with no gravity and no rig —
zerog's convention for "orbit" (joint friction is reported beside them as
``tau_friction``: the drives still overcome it in orbit, if the friction does
not change in vacuum). Their 95 % band per sample and joint is
±t·√(σ_j² + (Y Σ_θ Yᵀ)_jj): the measurement noise σ_j of joint j (the
identification's residual std) and the parameters' covariance Σ_θ. The band
is for samples where q̈ is valid (away from velocity reversals, see
:mod:`zerog.groundtest.differentiation`); elsewhere the friction model's step
is not resolved and the band is marked not valid.

zerog's own model of the same motion in orbit, τ_model = rnea(arm, Orbit, q, q̇, q̈)
(designed masses and inertias), is compared with τ̂_orbit: the fraction of
valid samples inside the band, and the RMS of the difference. Where the arm's
inertias are as designed, the two agree within the band.

The target environment. Where the scenario's ``[target]`` is the Moon, Mars or another gravity g_t > 0
(the rig offloads to it, :mod:`zerog.fields`), the torques the same motion needs there are the orbit
torques plus the arm's own weight at g_t:

    τ̂_target = τ̂_orbit + G_t(q),   G_t(q) = (g_t / g)·G(q),

G_t the holding torque of the arm's designed masses at g_t (gravity torques scale with g). The band is
τ̂_orbit's: G_t is computed from the design, not estimated, so it adds no variance. zerog's model beside
it is rnea(arm, Ground(g_t), q, q̇, q̈). With g_t = 0 (orbit) both are the orbit's.

Ground torques: measured against the model of the rig as designed
(τ_arm + Y·θ_design) and as identified (τ_arm + Y·θ̂); per joint the residual,
its RMS and the normalised RMS (RMS / range of the measured torque).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arm import Arm
from ..errors import IdentificationError, LogError
from ..dynamics.rnea import rnea
from ..fields import Ground, Orbit, loads
from ..linalg import guarded
from ..tables import dataset, frame, html_summary, html_table
from ..scenario import load
from .differentiation import Derivatives, differentiate, smoothing_noise_std
from .identification import Identification, RATIO_REFUSE, RigDesign, identify, regressor, regressor_noise_gram
from .readers import PLAUSIBLE_RATE_HZ, Log
from .consistency import physical_fit

__all__ = ["OrbitPrediction", "GroundComparison", "Analysis", "predict_orbit", "compare_ground", "analyse"]


@dataclass(frozen=True, eq=False)
class OrbitPrediction:
    """τ̂_orbit (K, n) with its 95 % half-band and std, zerog's model beside it, per sample of ``t``."""

    t: np.ndarray
    tau_orbit: np.ndarray
    std: np.ndarray
    band: np.ndarray
    tau_model: np.ndarray
    tau_friction: np.ndarray
    valid: np.ndarray
    #: the residual diagnostics say the model error is too large for a band (the band is then NaN): the reason
    refused: str = ""
    #: m/s², the target environment's gravity (the scenario's ``[target]``; 0: orbit)
    target_g: float = 0.0
    #: (K, n) τ̂_target = τ̂_orbit + G_t(q), the target environment's torques from the test (band: ``band``);
    #: the orbit's when target_g = 0
    tau_target: np.ndarray | None = None
    #: (K, n) zerog's model of the motion in the target environment, rnea(arm, Ground(g_t), q, q̇, q̈)
    tau_target_model: np.ndarray | None = None

    def inside(self) -> np.ndarray:
        """(n,) fraction of valid samples where the model lies inside the band (NaN when refused)."""
        if self.refused:
            return np.full(self.tau_orbit.shape[1], np.nan)
        ok = np.abs(self.tau_model - self.tau_orbit) <= self.band
        return ok[self.valid].mean(axis=0)

    def rms_difference(self) -> np.ndarray:
        """(n,) RMS of τ_model − τ̂_orbit over the valid samples, N·m."""
        return np.sqrt(np.mean((self.tau_model - self.tau_orbit)[self.valid] ** 2, axis=0))


@dataclass(frozen=True, eq=False)
class GroundComparison:
    """Measured ground torques beside the model of the rig as designed and as identified, (K, n) each.

    The statistics are over the ``valid`` samples (away from velocity reversals, where the smoothed q̈ and the
    friction model's step are not resolved).
    """

    t: np.ndarray
    measured: np.ndarray
    designed: np.ndarray
    identified: np.ndarray
    valid: np.ndarray

    @staticmethod
    def _stats(res, meas) -> dict:
        rms = np.sqrt(np.mean(res**2, axis=0))
        span = meas.max(axis=0) - meas.min(axis=0)
        return {"rms": rms, "nrms": np.where(span > 0, rms / np.where(span > 0, span, 1.0), np.nan),
                "max_abs": np.max(np.abs(res), axis=0)}

    def stats(self) -> dict:
        """{"designed": {...}, "identified": {...}}, each rms (N·m), nrms (RMS / range of the measurement), max_abs."""
        v = self.valid
        return {"designed": self._stats((self.measured - self.designed)[v], self.measured[v]),
                "identified": self._stats((self.measured - self.identified)[v], self.measured[v])}


def predict_orbit(arm: Arm, idf: Identification, d: Derivatives, tau, *, target_g: float = 0.0) -> OrbitPrediction:
    """τ̂_orbit and its band at the samples of ``d`` (tau: the measured torques there, (K, n)); with ``target_g``
    (m/s², > 0: the Moon, Mars…) also the target environment's τ̂_target = τ̂_orbit + G_t(q) (module docstring)."""
    tau = np.asarray(tau, float)
    if idf.model_at is not None:  # the rig-in-the-loop model (zerog.groundtest.rigmodel), linearised at its estimate
        Y, keys, tau_arm = idf.model_at(d)
    else:
        Y, keys, tau_arm = regressor(arm, idf.design, d.q, d.qd, d.qdd)
    if tuple(keys) != tuple(idf.keys):
        raise IdentificationError("predict_orbit: the identification was made with other parameters (friction/offset "
                                  "options); expected the same regressor")
    z = np.zeros_like(d.q)
    grav = rnea(arm, loads(arm, Ground(g=idf.design.g)), d.q, z, z)
    # τ_arm − ID_1g(q, q̇, q̈): zero for the least-squares regressor, −D·φ̂ for the linearised rig-in-the-loop model
    shift = tau_arm - rnea(arm, loads(arm, Ground(g=idf.design.g)), d.q, d.qd, d.qdd)
    tau_orbit = tau - grav - Y @ idf.theta - shift
    var = idf.sigma_tau**2 + np.einsum("knp,pr,knr->kn", Y, idf.cov, Y)
    std = np.sqrt(var)
    fric = np.zeros_like(tau)
    for i, k in enumerate(keys):
        if k[0] == "j" and k[2] in ("viscous", "coulomb"):
            fric += Y[..., i] * idf.theta[i]
    model = rnea(arm, loads(arm, Orbit()), d.q, d.qd, d.qdd)
    refused = ""
    dg = idf.diagnostics
    if dg is not None and dg.refuse:
        refused = (f"the residual RMS is {dg.ratio.max():.3g} times the noise the log implies (limit "
                   f"{RATIO_REFUSE:g}) and the model error {dg.model_error.max():.3g} N·m is not small against the "
                   f"torques: the model does not explain this log, so no band is given")
        std = np.full_like(std, np.nan)
    g_t = float(target_g)
    if g_t > 0.0:
        tau_target = tau_orbit + rnea(arm, loads(arm, Ground(g=g_t)), d.q, z, z)
        model_target = rnea(arm, loads(arm, Ground(g=g_t)), d.q, d.qd, d.qdd)
    else:
        g_t, tau_target, model_target = 0.0, tau_orbit, model
    return OrbitPrediction(d.t, tau_orbit, std, idf.t95 * std, model, fric, d.valid.copy(), refused, g_t, tau_target,
                           model_target)


def compare_ground(arm: Arm, idf: Identification, d: Derivatives, tau) -> GroundComparison:
    """The ground torques the models predict for the motion measured, beside the measurement."""
    if idf.model_at is not None:
        Y, keys, tau_arm = idf.model_at(d)
    else:
        Y, keys, tau_arm = regressor(arm, idf.design, d.q, d.qd, d.qdd)
    prior = idf.design.theta(arm)
    th_d = np.array([prior[k] for k in keys])
    return GroundComparison(d.t, np.asarray(tau, float), tau_arm + Y @ th_d, tau_arm + Y @ idf.theta, d.valid.copy())


@dataclass(frozen=True, eq=False)
class Analysis:
    """A ground test analysed: the log, the differentiator, the identification, the ground and orbit comparisons."""

    log: Log
    scenario_name: str
    arm: Arm
    design: RigDesign
    derivatives: Derivatives
    identification: Identification
    ground: GroundComparison
    orbit: OrbitPrediction
    used_samples: int
    notes: tuple[str, ...]
    inertial: Identification | None = None
    #: the least-squares identification when ``identification`` is the rig-in-the-loop refinement, else None
    least_squares: Identification | None = None
    #: with ``inertial``: the physically consistent fit (:func:`zerog.groundtest.consistency.physical_fit`)
    physical: object = None

    def _columns(self):
        """t_s, the differentiated motion, then the columns of ground_torques.csv and orbit_torques.csv."""
        n = self.arm.n
        d, g, o = self.derivatives, self.ground, self.orbit
        rev = self.arm.revolute
        qu = ["rad" if r else "m" for r in rev]
        header = (["t_s"] + [f"q{j + 1}_{qu[j]}" for j in range(n)] + [f"qd{j + 1}_{qu[j]}_s" for j in range(n)]
                  + [f"qdd{j + 1}_{qu[j]}_s2" for j in range(n)]
                  + [f"tau{j}_{kind}_Nm" for kind in ("measured", "designed", "identified") for j in range(1, n + 1)]
                  + [f"tau{j}_orbit_Nm" for j in range(1, n + 1)] + [f"tau{j}_orbit_lo95_Nm" for j in range(1, n + 1)]
                  + [f"tau{j}_orbit_hi95_Nm" for j in range(1, n + 1)] + [f"tau{j}_model_Nm" for j in range(1, n + 1)]
                  + [f"tau{j}_friction_Nm" for j in range(1, n + 1)] + ["valid"])
        table = np.column_stack([d.t, d.q, d.qd, d.qdd, g.measured, g.designed, g.identified, o.tau_orbit,
                                 o.tau_orbit - o.band, o.tau_orbit + o.band, o.tau_model, o.tau_friction,
                                 o.valid.astype(float)])
        return header, table

    def to_dataframe(self, form: str = "wide"):
        """The analysis per sample as a pandas DataFrame indexed by ``t_s``: the differentiated motion (``q1_rad``,
        ``qd1_rad_s``, ``qdd1_rad_s2``…), the columns of ground_torques.csv (``tau1_measured_Nm``,
        ``tau1_designed_Nm``, ``tau1_identified_Nm``…) and orbit_torques.csv (``tau1_orbit_Nm`` with its 95 % band
        ``tau1_orbit_lo95_Nm``/``…_hi95_Nm``, ``tau1_model_Nm``, ``tau1_friction_Nm``…, ``valid`` 1/0);
        ``form="long"``: one row per sample and series. The parameters: :meth:`parameters_dataframe`."""
        return frame(*self._columns(), form=form)

    def to_xarray(self):
        """The analysis per sample as an xarray Dataset over ``time`` and ``joint``, units as attributes."""
        return dataset(*self._columns(), attrs={"scenario": self.scenario_name, "log": self.log.file})

    def parameters_dataframe(self):
        """parameters.csv as a DataFrame: every parameter's name, unit, design, value, std, 95 % interval, whether
        it is identified, and why not."""
        import pandas as pd

        return pd.DataFrame([{"name": p.name, "unit": p.unit, "design": p.design, "value": p.value, "std": p.std,
                              "ci95_low": None if p.ci95 is None else p.ci95[0],
                              "ci95_high": None if p.ci95 is None else p.ci95[1], "identified": p.identified,
                              "reason": p.reason} for p in self.identification.parameters])

    def _repr_html_(self) -> str:
        o = self.orbit
        inside = o.inside()
        lines = [f"{self.log.file}: {self.log.t.size} samples at {self.log.rate_hz:g} Hz against {self.scenario_name}",
                 f"{sum(p.identified for p in self.identification.parameters)} of "
                 f"{len(self.identification.parameters)} parameters identified; condition number "
                 f"{self.identification.condition:.3g}"]
        lines.append(f"orbit prediction refused: {o.refused}" if o.refused else
                     "zerog's orbit model lies inside the 95 % band on "
                     + ", ".join(f"{100 * x:.1f} %" for x in inside) + " of the valid samples (joints 1…n)")
        rows = [[p.name, p.unit, p.design, "" if p.value is None else p.value,
                 "" if p.ci95 is None else f"[{p.ci95[0]:.4g}, {p.ci95[1]:.4g}]",
                 "yes" if p.identified else f"no: {p.reason}"] for p in self.identification.parameters]
        return html_summary("zerog Analysis", lines, [html_table(rows, ["parameter", "unit", "design", "value",
                                                                        "95 % interval", "identified"],
                                                                 caption="evidence: the parameters")])




def check_time_base(log: Log) -> None:
    """Refuse a log whose time step is implausible for seconds (a time column in ms reads as a 0.1 Hz log): the
    sample rate must lie within PLAUSIBLE_RATE_HZ. Raises LogError naming the step and the fix."""
    lo, hi = PLAUSIBLE_RATE_HZ
    if not lo <= log.rate_hz <= hi:
        step = 1.0 / log.rate_hz
        guess = " (a time column in milliseconds?)" if log.rate_hz < lo else " (a time column in minutes or hours?)"
        raise LogError(f"{log.file}: the median time step is {step:.6g} s, a sample rate of {log.rate_hz:.6g} Hz"
                       f"{guess}; expected a ground test sampled at {lo:g} Hz to {hi:g} Hz: declare the time "
                       f"column's unit in the column map (e.g. --columns 't=time[ms], ...')",
                       file=log.file)


@guarded("the analysis of the log (zerog.groundtest.analyse)")
def analyse(log: Log, scenario, *, cutoff_hz: float | None = None, friction: bool = True, offset: bool = True,
            rank_tol: float = 1e-6, inertial: bool = False, compensate: bool = True,
            rig_model: bool = True) -> Analysis:
    """Analyse a ground-test log against a scenario (a :class:`zerog.scenario.Scenario`, or a name/path to load).

    The scenario gives the arm and the rig as designed (its ``[rig]``, else its offload field).
    ``inertial``: also identify the links' inertial parameters with the rig's and joints' (reduced to the base
    set by the QR rank test; reported as ``Analysis.inertial``). The orbit prediction keeps the designed links.
    ``compensate``: remove the bias the differentiated angles' noise puts into least squares (the noise estimated
    by the differentiator; :func:`zerog.groundtest.identification.regressor_noise_gram`).
    ``rig_model``: where the scenario's rig has servos (not ideal), refine the least-squares estimate with the model
    of the rig the log came from (:func:`zerog.groundtest.rigmodel.refine`: the servos replayed from the log's
    angles, their bandwidths and dampings fitted); the least-squares result is kept (``Analysis.least_squares``).
    With ``inertial``, the links' parameters are also fitted physically consistent (every pseudo-inertia PSD, an
    SDP: ``Analysis.physical``), each active constraint named.
    Raises LogError when the log's time base is implausible for a time in seconds (:func:`check_time_base`).
    """
    if isinstance(scenario, (str,)) or hasattr(scenario, "__fspath__"):
        scenario = load(scenario)
    arm = scenario.arm
    if log.n != arm.n:
        raise LogError(f"{log.file}: the log has {log.n} joint(s), the scenario's arm {arm.n}; expected one angle and "
                       f"one torque per joint", file=log.file)
    check_time_base(log)
    design = RigDesign.from_scenario(scenario)
    d = differentiate(log.t, log.q, cutoff_hz=cutoff_hz)
    tau = log.tau[d.index]
    keep = d.valid
    notes = list(log.notes)
    if keep.sum() < 0.2 * keep.size:
        notes.append(f"only {int(keep.sum())} of {keep.size} samples are away from velocity reversals; all samples used")
        keep = np.ones_like(keep)
    noise = (d.sigma_q * d.noise_gain[1], d.sigma_q * d.noise_gain[2])
    sig_tau = smoothing_noise_std(log.tau, d.window, d.polyorder)
    kw = dict(friction=friction, offset=offset, rank_tol=rank_tol, regressor_noise=noise if compensate else None,
              window=d.window, torque_noise=sig_tau)
    idf = identify(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], tau[keep], **kw)
    ls = None
    lags_seen = all(p.identified for p in idf.parameters if p.key[0] == "r")
    # a servo whose loop is faster than the band the differentiator resolves follows the logged motion as a pure lag
    # (its second-order terms are (f_motion/f_servo)² smaller): the log determines 2ζ/ω, not ω and ζ apart, and a
    # fit of both moves along that ridge with a linearised interval that does not hold (MuJoCo's 50 Hz servos: 0 %
    # coverage of bandwidth and damping)
    fast = [] if design.rig is None or design.rig.ideal else [
        f"{name} {s.bandwidth_hz:g} Hz" for name, s in (("rotation", design.rig.rotation), ("linear", design.rig.linear))
        if s.bandwidth_hz > d.cutoff_hz]
    if rig_model and fast:
        notes.append(f"the rig-in-the-loop refinement was not run: the servos' designed bandwidths ({', '.join(fast)}) "
                     f"are above the differentiator's cut-off {d.cutoff_hz:.3g} Hz, so the log gives each servo's lag "
                     f"2ζ/ω but not its bandwidth and damping apart; the least-squares result with the first-order lag "
                     f"model is reported")
    elif rig_model and design.rig is not None and not design.rig.ideal and not lags_seen:
        notes.append("the rig-in-the-loop refinement was not run: least squares does not identify the servos' lags "
                     "from this motion, so it cannot determine their bandwidths and dampings (a motion that does: "
                     "`zerog excite`); the least-squares result with the first-order lag model is reported")
    elif rig_model and design.rig is not None and not design.rig.ideal:
        from .rigmodel import refine  # lazy: loads numba

        try:
            idf = refine(arm, design, log.t, log.q, d, tau, ls=idf, friction=friction, offset=offset,
                         rank_tol=rank_tol, regressor_noise=noise if compensate else None, torque_noise=sig_tau)
            ls = idf.least_squares
        except (IdentificationError, np.linalg.LinAlgError) as e:
            notes.append(f"the rig-in-the-loop refinement failed ({e}); the least-squares result with the first-order "
                         f"lag model is reported")
    full = physical = None
    if inertial:
        full = identify(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], tau[keep], inertial=True, **kw)
        model = regressor(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], friction=friction, offset=offset,
                          inertial=True)
        Cn = regressor_noise_gram(arm, design, d.q[keep], model[1], *noise, inertial=True)[0] if compensate else None
        physical = physical_fit(arm, design, model, tau[keep], weights=1.0 / np.maximum(full.sigma_tau, 1e-300),
                                noise_gram=Cn, theta_unconstrained=full.theta)
    return Analysis(log=log, scenario_name=scenario.name, arm=arm, design=design, derivatives=d, identification=idf,
                    ground=compare_ground(arm, idf, d, tau),
                    orbit=predict_orbit(arm, idf, d, tau, target_g=float(getattr(scenario, "target_g", 0.0) or 0.0)),
                    used_samples=int(keep.sum()), notes=tuple(notes), inertial=full, least_squares=ls,
                    physical=physical)
