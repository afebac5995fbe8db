"""The paper's Table 3 study, in sample and held out (its Section 4).

- :func:`table3_study`: on one calibration + navigation data set, the in-sample loss F after 0, 10,
  100, 200, 1000, 2000 and 5000 iterations of gradient descent, line search, AdaGrad-FD and
  AdaGrad-autodiff (the paper's numbers beside), then the iterations and wall time every solver
  needs to reach AdaGrad-FD's final loss.
- :func:`holdout_study`: over seeds, each method's error against the true biases (per axis) and the
  RMSE of a second, independent navigation log of the same IMU compensated by its calibrated
  biases, for a quiet (PSINS-class) and the paper's IMU.

Both return plain dicts (JSON-ready); ``scale`` names the data durations and rates used, so a
reduced-scale run says so.
"""

from __future__ import annotations

import dataclasses
import time

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.kf_noise import kalman_noise_for
from kfjax.filter.two_position import calibrate_analytic
from kfjax.objective.loss import build_loss_data, loss_jit
from kfjax.optimise import METHODS, minimise_loss
from kfjax.optimise._minimise import calibrated_x
from kfjax.sim import (
    PAPER_ACCEL_BIAS_SIGMA_UG,
    PAPER_GYRO_BIAS_SIGMA_DEG_PER_H,
    PSINS_ACCEL_BIAS_SIGMA_UG,
    PSINS_GYRO_BIAS_SIGMA_DEG_PER_H,
    paper_error_model,
    psins_error_model,
    simulate_paper,
)

#: The paper's Table 3 (position RMSE, m, after k iterations; x0 = 0).
PAPER_TABLE3 = {
    "iterations": [0, 10, 100, 200, 1000, 2000, 5000],
    "gd": [214.2765, 150.2434, 135.7649, 133.2765, 132.2653, 132.2653, 132.2652],
    "line-search": [214.2765, 145.7865, 108.9873, 87.9087, 76.9876, 72.8974, 70.7477],
    "adagrad-fd": [214.2765, 134.9809, 90.091, 78.9007, 22.1107, 22.1098, 22.1097],
}
#: The methods of the Table 3 study: the paper's three and AdaGrad on the exact gradient.
TABLE3_METHODS = ("gd", "line-search", "adagrad-fd", "adagrad")
#: The paper scale (20 min two-position calibration, 1 h navigation, KF/navigation at 10 Hz).
FULL_SCALE = dict(rate_hz=10.0, static1_s=591.0, rotation_s=18.0, static2_s=591.0,
                  navigation_duration_s=3600.0, kf_rate_hz=10.0)
#: The quick scale (5 min calibration, 10 min navigation, KF/navigation at 2 Hz).
QUICK_SCALE = dict(rate_hz=10.0, static1_s=141.0, rotation_s=18.0, static2_s=141.0,
                   navigation_duration_s=600.0, kf_rate_hz=2.0)
def irregular_error_model(seed: int = 0):
    """The paper's IMU with the noise its premise is about (its Abstract: "IMU sensors noise is
    irregular"): Student-t white noise (nu = 4) and a first-order Gauss-Markov bias (0.005 deg/h,
    20 micro-g, correlation time 300 s) on top of the turn-on biases, ARW and VRW."""
    return dataclasses.replace(paper_error_model(seed), heavy_tail_dof=4.0,
                               gyro_gm_sigma_deg_per_h=0.005, accel_gm_sigma_ug=20.0,
                               gm_correlation_time_s=300.0)


IMUS = {"paper": paper_error_model, "psins": psins_error_model,
        "irregular": irregular_error_model}
#: Turn-on bias 1-sigma of each IMU (deg/h, micro-g): the calibration KF's bias prior in the study.
IMU_BIAS_SIGMA = {"paper": (PAPER_GYRO_BIAS_SIGMA_DEG_PER_H, PAPER_ACCEL_BIAS_SIGMA_UG),
                  "psins": (PSINS_GYRO_BIAS_SIGMA_DEG_PER_H, PSINS_ACCEL_BIAS_SIGMA_UG),
                  "irregular": (PAPER_GYRO_BIAS_SIGMA_DEG_PER_H, PAPER_ACCEL_BIAS_SIGMA_UG)}


def study_noise(cal, imu: str, bias_prior: str = "spec", vel_noise_m_per_s=0.01):
    """The calibration KF's noise for a study log: the log's true white noise
    (:func:`kfjax.kalman_noise_for`) and, with ``bias_prior="spec"``, bias priors at the IMU's
    turn-on sigma (the KF's own default, ``"default"``, is 10x a navigation-grade IMU); the
    zero-velocity noise ``vel_noise_m_per_s`` (m/s at 100 Hz, default PSINS' 0.01 as F's
    calibration pass, or ``"auto"``, the calibration KF's default:
    :func:`kfjax.filter.kf_noise.with_vel_noise`)."""
    noise = kalman_noise_for(cal, vel_noise_m_per_s=vel_noise_m_per_s)
    if bias_prior == "default":
        return noise
    g, a = IMU_BIAS_SIGMA[imu]
    return eqx.tree_at(lambda n: (n.gyro_bias0_sigma_rad_per_s, n.accel_bias0_sigma_m_per_s2),
                       noise, (jnp.full(3, g * DEG_PER_H), jnp.full(3, a * UG)))


def _loss_at(history, k):
    h = np.asarray(history)
    return float(h[min(k, len(h) - 1)])


#: Attitude of the held-out navigation log, (roll, pitch, heading) deg: another geometry than the
#: fitted log's level (0, 0, 0).  Rolled 90 deg the body x axis points up and z lies level, so the
#: biases the fitted log cannot see (the vertical accelerometer, the up gyro) act on it: a bias set
#: that only mimics the fitted log's error signature does not pass as right.  (A turn in heading
#: alone changes little: a horizontal position error's size is nearly heading-invariant.)
HOLDOUT_ATTITUDE_DEG = (90.0, 0.0, 0.0)


def simulate_study_data(seed: int, imu: str = "paper", scale: dict | None = None,
                        holdout: bool = True, holdout_attitude_deg=HOLDOUT_ATTITUDE_DEG):
    """``(cal, nav, nav2, x_true)``: the paper's geometry at ``scale`` with the ``imu`` error model
    (biases drawn from ``seed``), and a second navigation log with the same biases, independent
    noise and the body at ``holdout_attitude_deg`` (roll, pitch, heading; ``None`` unless
    ``holdout``; ``(0, 0, 0)`` is the fitted log's own geometry).  ``x_true`` in scaled units
    (deg/h, micro-g)."""
    scale = dict(QUICK_SCALE if scale is None else scale)
    scale.pop("kf_rate_hz", None)
    errors = IMUS[imu](seed)
    cal, nav = simulate_paper(seed, errors=errors, **scale)
    nav2 = None
    if holdout:
        r, p, h = holdout_attitude_deg
        nav2 = simulate_paper(seed + 100_003, errors=errors, navigation_roll_deg=r,
                              navigation_pitch_deg=p, navigation_heading_deg=h, **scale)[1]
    x_true = np.concatenate([np.asarray(nav.truth.gyro_bias_rad_per_s) / DEG_PER_H,
                             np.asarray(nav.truth.accel_bias_m_per_s2) / UG])
    return cal, nav, nav2, x_true


def table3_study(data, config, *, methods=TABLE3_METHODS, reach_methods=None,
                 max_steps: int = 5000, checkpoints=None, fd: str = "vmap",
                 progress=None, ls_max_steps: int = 50, done=None, on_run=None) -> dict:
    """Table 3 on ``(data, config)`` (see the module docstring).

    Resumable by method: ``done`` maps a method to its run dict from an earlier call (``runs``
    of its result, or what ``on_run`` was given), which is used as it is instead of running the
    method again; ``on_run(method, run)`` is called after each method that ran, so a long study
    can save its progress (``benchmarks/bench_table3.py`` does).

    **Returns:** ``{"table": {method: [F after each checkpoint]}, "checkpoints", "paper",
    "target_m" (AdaGrad-FD's final loss), "reach": {method: {"iterations", "wall_time_s",
    "reached"}}, "runs": {method: run dict}}``; a run dict is the result's ``to_dict()`` with
    ``wall_time_s`` (the run's, compilation included) and ``calibrated_x``; ``reach`` wall times
    are the run's wall time pro rata to the iterations needed.
    """
    checkpoints = list(PAPER_TABLE3["iterations"] if checkpoints is None else checkpoints)
    checkpoints = [k for k in checkpoints if k <= max_steps]
    if reach_methods is None:
        reach_methods = ("bfgs", "gauss-newton", "levenberg-marquardt")
    done = dict(done or {})
    runs = {}
    for m in dict.fromkeys([*methods, *reach_methods]):
        if m in done:
            runs[m] = done[m]
            continue
        steps = max_steps if m in TABLE3_METHODS else ls_max_steps
        r = minimise_loss(data, config, m, max_steps=steps, fd=fd, progress=progress,
                          diagnose=False)
        runs[m] = {**r.to_dict(), "wall_time_s": r.wall_time_s,
                   "calibrated_x": r.extra["calibrated_x"]}
        if on_run is not None:
            on_run(m, runs[m])
    target = runs["adagrad-fd"]["loss_m"] if "adagrad-fd" in runs else None
    reach = {}
    if target is not None:
        for m, r in runs.items():
            h = np.asarray(r["loss_history_m"])
            hit = np.nonzero(h <= target * (1 + 1e-9))[0]
            k = int(hit[0]) if hit.size else None
            reach[m] = {
                "iterations": k,
                "reached": k is not None,
                "wall_time_s": None if k is None else r["wall_time_s"] * (k + 1) / len(h),
            }
    return {
        "checkpoints": checkpoints,
        "table": {m: [_loss_at(runs[m]["loss_history_m"], k) for k in checkpoints]
                  for m in methods},
        "paper": PAPER_TABLE3,
        "target_m": target,
        "reach": reach,
        "runs": runs,
    }


class _Seed:
    """One seed of a held-out study: the fitted problem, the logs as direct-mode data (in sample and
    held out) and the truth."""

    def __init__(self, seed, imu, scale, bias_prior="spec",
                 holdout_attitude_deg=HOLDOUT_ATTITUDE_DEG, vel_noise_m_per_s=0.01):
        kf_rate = scale.get("kf_rate_hz", 10.0)
        self.cal, nav, nav2, self.x_true = simulate_study_data(
            seed, imu, scale, holdout_attitude_deg=holdout_attitude_deg)
        kw = dict(init="truth", kf_rate_hz=kf_rate, nav_rate_hz=kf_rate,
                  noise=study_noise(self.cal, imu, bias_prior, vel_noise_m_per_s))
        self.data, self.cfg = build_loss_data(self.cal, nav, **kw)
        # the logs navigated with given calibrated biases (F's direct mode)
        self.in_sample = (self.data, dataclasses.replace(self.cfg, direct=True))
        self.held_out = build_loss_data(self.cal, nav2, direct=True, **kw)

    def score(self, row: dict, b) -> None:
        """Append the error against the truth and the in-sample and held-out RMSE of ``b``."""
        b = np.asarray(b)
        row["error"].append((b - self.x_true).tolist())
        row["in_sample_m"].append(float(loss_jit(jnp.asarray(b), *self.in_sample)))
        row["holdout_m"].append(float(loss_jit(jnp.asarray(b), *self.held_out)))


def _summary(rows: dict) -> dict:
    return {m: {"rms_error": np.sqrt(np.mean(np.asarray(r["error"]) ** 2, axis=0)).tolist(),
                "mean_in_sample_m": float(np.mean(r["in_sample_m"])),
                "mean_holdout_m": float(np.mean(r["holdout_m"])),
                "median_holdout_m": float(np.median(r["holdout_m"]))} for m, r in rows.items()}


def holdout_study(seeds, *, imu: str = "paper", scale: dict | None = None,
                  methods=("kf", "two-position-analytic", "adagrad-fd", "gauss-newton",
                           "levenberg-marquardt", "map"),
                  max_steps: int = 200, ls_max_steps: int = 30, bias_prior: str = "spec",
                  holdout_attitude_deg=HOLDOUT_ATTITUDE_DEG, progress=None,
                  vel_noise_m_per_s=0.01) -> dict:
    """Over ``seeds``: per method, the calibrated biases' error against the truth (scaled units,
    per axis), the in-sample F and the held-out RMSE (the second log navigated with the calibrated
    biases).  ``kf`` is the calibration KF alone (F's calibration pass from x = 0);
    ``two-position-analytic`` the classical method; the others minimise F from x = 0
    (``max_steps`` for the first-order ones, ``ls_max_steps`` for the rest).  The KF's noise is
    the log's true white noise with bias priors by ``bias_prior`` (:func:`study_noise`).  The
    held-out log's body attitude is ``holdout_attitude_deg`` (roll, pitch, heading deg; ``(0, 0,
    0)``: the fitted log's own attitude); ``vel_noise_m_per_s`` the KF's zero-velocity noise
    (:func:`study_noise`: default F's 0.01 m/s; ``"auto"`` the calibration KF's).  Per seed
    (``per_seed``) each method also keeps its calibrated biases (``biases``, scaled units)."""
    scale = dict(QUICK_SCALE if scale is None else scale)
    rows = {m: {"error": [], "in_sample_m": [], "holdout_m": [], "wall_time_s": [], "biases": []}
            for m in methods}
    for seed in seeds:
        sd = _Seed(seed, imu, scale, bias_prior, holdout_attitude_deg, vel_noise_m_per_s)
        for m in methods:
            t0 = time.perf_counter()
            if m == "kf":
                b = calibrated_x(jnp.zeros(6), sd.data, sd.cfg)
            elif m == "two-position-analytic":
                b = calibrate_analytic([sd.cal]).x_scaled
            elif m in METHODS:
                steps = max_steps if m in TABLE3_METHODS else ls_max_steps
                r = minimise_loss(sd.data, sd.cfg, m, max_steps=steps, progress=progress,
                                  diagnose=False)
                b = r.extra["calibrated_x"]
            else:
                raise ValueError(f"unknown method {m!r}")
            rows[m]["wall_time_s"].append(time.perf_counter() - t0)
            rows[m]["biases"].append(np.asarray(b, float).tolist())
            sd.score(rows[m], b)
    summary = _summary(rows)
    return {"imu": imu, "seeds": list(map(int, seeds)), "scale": scale, "methods": list(methods),
            "bias_prior": bias_prior, "vel_noise_m_per_s": vel_noise_m_per_s,
            "holdout_attitude_deg": list(map(float, holdout_attitude_deg)),
            "per_seed": rows, "summary": summary,
            "units": "error: deg/h (gyro x, y, z), micro-g (accelerometer x, y, z); RMSE: m"}


def noise_learning_study(seeds, *, imu: str = "irregular", scale: dict | None = None,
                         method: str = "levenberg-marquardt", max_steps: int = 30,
                         progress=None) -> dict:
    """Does learning the KF's noise through F help on held-out data?  Over ``seeds``, on an IMU
    whose noise the KF's white model does not describe (default :func:`irregular_error_model`):
    the KF alone with the nominal (white-noise) Q, ``method`` over the six biases, and ``method``
    over the biases plus log ARW and VRW (``learn_noise``); each judged in sample, on a second
    log and against the truth, as :func:`holdout_study`.  Reported either way."""
    scale = dict(QUICK_SCALE if scale is None else scale)
    variants = ("kf", method, f"{method}+noise")
    rows = {v: {"error": [], "in_sample_m": [], "holdout_m": [], "learned_log_noise": []}
            for v in variants}
    for seed in seeds:
        sd = _Seed(seed, imu, scale)
        for v in variants:
            if v == "kf":
                b, learned = calibrated_x(jnp.zeros(6), sd.data, sd.cfg), None
            else:
                r = minimise_loss(sd.data, sd.cfg, method, max_steps=max_steps,
                                  progress=progress, learn_noise=v.endswith("+noise"),
                                  diagnose=False)
                b, learned = r.extra["calibrated_x"], r.to_dict().get("learned_log_noise")
            sd.score(rows[v], b)
            rows[v]["learned_log_noise"].append(learned)
    summary = _summary(rows)
    nominal = {k: float(np.log(getattr(sd.data.noise, k))) for k in ("arw", "vrw")}
    return {"imu": imu, "seeds": list(map(int, seeds)), "scale": scale, "method": method,
            "nominal_log_noise": nominal, "per_seed": rows, "summary": summary}
