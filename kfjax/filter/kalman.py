"""The paper's 12-state two-position calibration Kalman filter (eqs. 4-12, Algorithm 2 loop 1).

State (paper eq. 7; PSINS ``alignvn``)::

    x = [phi_E phi_N phi_U, dv_E dv_N dv_U, eps_x eps_y eps_z, nab_x nab_y nab_z]

``phi`` (rad) is the misalignment of the computed navigation frame, ``C_bn_est = (I - [phi x]) C_bn``
(so the feedback is ``C_bn <- exp([phi x]) C_bn_est``); ``dv`` (m/s) is computed minus true ENU
velocity; ``eps`` (rad/s) and ``nab`` (m/s^2) are the *remaining* gyro and accelerometer biases in
body axes (measured minus true, after the running compensation is subtracted).

Error dynamics (paper eqs. 4 and 8, ``G`` of eq. 9)::

    phi' = -(w_ie^n x) phi - C_bn eps + w_g           F = [ -(w_ie x)  0  -C_bn   0    ]
    dv'  =  (f^n x) phi + C_bn nab + w_a                  [  (f^n x)   0    0    C_bn  ]
    eps' = w_eps,  nab' = w_nab                           [            0_{6x12}        ]

Measurement: zero velocity, ``z = v^n_est = H x + v``, ``H = [0 I 0 0]`` (eq. 10).  With
``measurements="velocity+earth-rate"``, in every KF step inside a static segment (``hold``) also
the step's mean gyro output against the known Earth rate, as the analytic two-position method uses
it: with the estimated attitude ``C_bn_est = (I - [phi x]) C_bn``,

    z_w = mean(w~) - b_g - C_bn_est^T w_ie^n = eps + C_bn^T [w_ie^n x] phi + v_w,
    H_w = [C_bn^T (w_ie x), 0, I, 0],  R_w = diag(max(arw^2 / T_kf, scatter of the static step means))

(the same gyro white noise drives ``phi``: over a step ``dphi = -C_bn n T`` with ``n`` the mean
gyro noise in ``z_w``, so ``cov(phi, v_w) = -C_bn arw^2``, modelled in the update by the
correlated-noise gain ``K = (P H^T + C)(H P H^T + H C + C^T H^T + R)^-1``;
``KalmanConfig(earth_rate_correlation=False)`` drops it).  It makes the
vertical gyro of each static position observable, so an x-up / x-down pair resolves the x gyro as
the analytic method does.  It relies on the site's latitude and on the gyro scale factor (a 1000
ppm scale error reads as 0.015 deg/h).  It is not the default: through ``C^T (w_ie x) phi`` it
also reads the tilt at the gyro-bias level, and on a turn about a horizontal axis the filter then
calls the rotation axis's accelerometer bias resolved at 0.38 of its prior with a 400 micro-g
error (``benchmarks/bench_earth_rate.py``).

**Where F is built.**  ``linearise="nominal"`` (default) latches ``C_bn`` at the first KF step of
every static segment and holds it, with ``f^n = -g^n``, for the rest of that segment; during
rotations (and where the log says nothing about segments) the mechanised ``C_bn`` and measured
``f^n`` are used.  ``"estimated"`` always uses the mechanised attitude; on one static position that
lets tiny noise-driven attitude corrections pose as attitude *changes* and gives false
observability (``tests/test_kalman.py``: one position leaves eps_x, eps_z, nab_x, nab_y at their
prior with "nominal").  The latch has a cost on noise-free data with a KF told of almost no noise:
a heading the filter corrects after the latch stays in ``F``, and a turn about x leaves eps_z
5e-4 deg/h off (sigma 2e-4) in one pass where "estimated" gets 1.4e-5; turning the latch with the
fed-back corrections fixes that but gives the false observability again (nab_x at 0.22 of its
prior).  One relinearisation (below) removes it: 7e-6 deg/h with the latch.

**Mechanisation between updates** is exact whatever the KF rate: a KF step of one IMU sample is a
one-sample strapdown update; a step of ``kf_decimation`` samples uses the samples preintegrated once
(:mod:`kfjax.nav.preintegrate`: rotation and velocity increment in the body frame at the step's start,
the running bias applied through their Jacobians), so the body may turn between two updates about
any axis.  The specific force in ``F`` is the step's mean, ``C_bn(start) dV / T_kf``.

**Discretisation** per KF step of length ``T_kf = kf_decimation * dt``: ``Phi = I + F T_kf`` (first
order) or ``I + F T + (F T)^2 / 2`` (second order, default).

**Noise in density form** (so the posterior does not depend on the KF rate)::

    Q_k = diag(arw^2 I3, vrw^2 I3, q_eps^2 I3, q_nab^2 I3) * T_kf      (G Q G^T with C orthogonal)
    R_k = r^2 / T_kf * I3

with ``arw`` the gyro angle random walk (rad/sqrt(s)), ``vrw`` the accelerometer velocity random
walk (m/s/sqrt(s)), optional bias random walks, and ``r`` the zero-velocity measurement noise
density (m/s * sqrt(s)).  A "0.01 m/s per update at 100 Hz" measurement noise (PSINS) is
``r = 0.01 * sqrt(0.01 s) = 1e-3``; with ``R`` fixed per update instead, halving the KF rate would
halve the information and the posterior sigma would grow with the KF period.

**Update**: the gain uses the structure of ``H`` (it selects the velocity block) and a closed-form
symmetric 3x3 inverse (no LU: batched LU can deadlock on this jaxlib); the covariance update is the
Joseph form ``(I-KH) P (I-KH)^T + K R K^T``, symmetrised.  It is valid for any gain, which is how the
bias states are *held* (a Schmidt "consider" filter: bias rows of ``K`` zeroed, their covariance kept)
for fine alignment.

**Feedback** (closed loop, the paper): after every update a fraction ``feedback`` (1.0 = full, PSINS
style partial factors such as 0.91 allowed, 0.0 = open loop) of the estimate is applied -- attitude by
``exp([phi x])``, velocity subtracted, biases added to the running compensation -- and removed from
the state.  The calibrated bias is always ``compensation + remaining bias states``.

**Relinearisation** (``KalmanConfig(relinearisations=n)``; ``calibrate`` uses 1, F's calibration
pass and the paper 0).  One pass linearises the mechanisation at its running estimate, which starts
at the prior mean: until the biases are learnt, the attitude and velocity corrections it feeds
back answer the biases' own drift, and the filter is linearised about an attitude that is off by
them.  What that leaves is second order in the bias (halving the biases divides it by 4.4) and
grows with the KF step: on a noise-free turn about y, eps_z is 7.7e-4 deg/h off at a 1 Hz KF
(sigma 3e-4), 9e-6 at 10 Hz, with a zero-velocity noise ten times lower still 2.9e-3 (30 sigma);
an initial attitude prior of 1e-3 deg instead of 0.5 deg removes it.  A second pass started from
the first pass's estimate ``b1`` (as compensation and prior mean) runs linearised near the truth;
as the estimate of a linear-Gaussian filter moves with its prior mean by ``P_post P0^-1`` (the
bias states are constant and their prior independent of the attitude's), the pass's estimate
less ``P_post P0^-1 (b1 - b0)`` is the estimate with the given prior mean ``b0``: a component the
data resolve keeps the data's value, one they do not returns to its prior (exact for a linear
model without bias random walk, the default; with one, the biases are not constant and the
correction is approximate).  Noise-free, every
turn axis and KF rate from 1 Hz to the IMU rate: within 2e-5 deg/h and 3e-4 micro-g after one
relinearisation (``benchmarks/bench_turn_matrix.py``).

Everything runs in one ``lax.scan`` (with :func:`kfjax.core.scan.checkpointed_scan`), float64, and is
differentiable with respect to the initial bias compensation and the noise parameters.
"""

from __future__ import annotations

import math
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError, NumericalError
from kfjax.core.rotation import dcm_from_rotvec, skew
from kfjax.core.scan import checkpointed_scan
from kfjax.core.units import DEG, DEG_PER_H, DEG_PER_SQRT_H, UG, UG_PER_SQRT_HZ
from kfjax.nav.preintegrate import Preintegrated, increments_at, preintegrate
from kfjax.nav.strapdown import (
    NavState,
    StrapdownConfig,
    _mm,
    _mm3,
    _rodrigues,
    accumulate_increments,
    require_float64,
    static_state,
    strapdown_update,
)

N_STATES = 12
#: The measurement sets of the filter.
MEASUREMENTS = ("velocity", "velocity+earth-rate")
#: Slices of the state vector.
PHI, DV, EPS, NAB = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
#: The filter's state names, in order (the slices above).
STATE_NAMES = ("phi_E", "phi_N", "phi_U", "dv_E", "dv_N", "dv_U",
               "eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")
#: The six biases as every result, JSON key and optimiser component names them: gyro x y z
#: (``eps``), accelerometer x y z (``nab``), body axes.
BIAS_NAMES = STATE_NAMES[EPS.start:]


# --------------------------------------------------------------------------------------------
# configuration, noise, data


class KalmanConfig(eqx.Module):
    """Static options of the calibration filter (changing one recompiles).

    - ``kf_decimation``: IMU samples per KF step (``T_kf = kf_decimation * dt``).
    - ``feedback``: fraction of the estimate fed back per step (1 closed loop, 0 open loop).
    - ``discretisation``: ``"first-order"`` or ``"second-order"`` transition matrix.
    - ``linearise``: ``"nominal"`` or ``"estimated"`` (see the module docstring).
    - ``estimate_biases``: False holds the bias states (Schmidt consider filter; fine alignment).
    - ``attitude_update``, ``coning_sculling``: the mechanisation (as :class:`StrapdownConfig`);
      the calibration pass runs the vertical channel free (the zero-velocity update observes it).
    - ``store_history``: also return per-step estimates and sigmas (memory: 30 floats a step).
    - ``record_gains``: also return the per-step gains (:class:`KalmanGains`, memory: 36 floats a
      step, 108 with partial feedback).
    - ``checkpoint``, ``unroll``: see :func:`kfjax.core.scan.checkpointed_scan`.
    - ``measurements``: ``"velocity"`` (the paper's zero-velocity update) or
      ``"velocity+earth-rate"`` (also the static gyro output against the known Earth rate, in the
      steps inside a static segment; see the module docstring).
    - ``earth_rate_correlation``: model that the Earth-rate measurement's gyro noise is the noise
      that drove ``phi`` over the same step (True, the default; False treats them as independent,
      which counts the gyro's information twice).
    - ``relinearisations``: further passes over the data, each linearised at the bias estimate of
      the pass before (an iterated filter; 0, the default, is the single pass of the paper and
      of F; ``calibrate`` uses 1).  See "Relinearisation" in the module docstring.
    """

    kf_decimation: int = eqx.field(static=True, default=1)
    feedback: float = eqx.field(static=True, default=1.0)
    discretisation: Literal["first-order", "second-order"] = eqx.field(
        static=True, default="second-order"
    )
    linearise: Literal["nominal", "estimated"] = eqx.field(static=True, default="nominal")
    estimate_biases: bool = eqx.field(static=True, default=True)
    attitude_update: Literal["exact", "first-order"] = eqx.field(static=True, default="exact")
    coning_sculling: bool = eqx.field(static=True, default=True)
    store_history: bool = eqx.field(static=True, default=False)
    record_gains: bool = eqx.field(static=True, default=False)
    checkpoint: int | str | None = eqx.field(static=True, default="auto")
    unroll: int = eqx.field(static=True, default=1)
    measurements: Literal["velocity", "velocity+earth-rate"] = eqx.field(static=True,
                                                                       default="velocity")
    earth_rate_correlation: bool = eqx.field(static=True, default=True)
    relinearisations: int = eqx.field(static=True, default=0)

    def __check_init__(self):
        if not (isinstance(self.kf_decimation, int) and self.kf_decimation >= 1):
            raise ConfigError(f"kf_decimation must be a positive int, got {self.kf_decimation!r}")
        if not (0.0 <= float(self.feedback) <= 1.0):
            raise ConfigError(f"feedback must be in [0, 1], got {self.feedback!r}")
        if self.discretisation not in ("first-order", "second-order"):
            raise ConfigError(f"unknown discretisation {self.discretisation!r}")
        if self.linearise not in ("nominal", "estimated"):
            raise ConfigError(f"linearise must be 'nominal' or 'estimated', got {self.linearise!r}")
        if not (isinstance(self.relinearisations, int) and self.relinearisations >= 0):
            raise ConfigError("relinearisations must be a non-negative int, got "
                              f"{self.relinearisations!r}")
        if self.measurements not in MEASUREMENTS:
            raise ConfigError(f"measurements must be one of {', '.join(MEASUREMENTS)}, got "
                              f"{self.measurements!r}")

    def strapdown(self) -> StrapdownConfig:
        return StrapdownConfig(
            attitude_update=self.attitude_update,
            coning_sculling=self.coning_sculling,
            vertical_channel="free",
            decimation=self.kf_decimation,
            checkpoint=None,
        )


def _f64(v) -> jax.Array:
    """``v`` as a float64 array whatever ``jax_enable_x64`` says."""
    with jax.enable_x64(True):
        return jnp.asarray(np.asarray(v, np.float64))


class KalmanNoise(eqx.Module):
    """Noise densities and prior sigmas of the filter, SI, as arrays (differentiable, batchable).

    ``arw`` gyro angle random walk (rad/sqrt(s)); ``vrw`` velocity random walk (m/s/sqrt(s));
    ``gyro_bias_rw`` (rad/s/sqrt(s)) and ``accel_bias_rw`` (m/s^2/sqrt(s)) bias random walks;
    ``vel_meas_density`` zero-velocity measurement noise density ``r`` (m/s * sqrt(s)) and
    ``vel_meas_vrw_fraction`` ``f`` (dimensionless): the zero-velocity measurement variance per
    axis of a KF step of ``T_kf`` s is ``R = r^2 / T_kf + (f vrw)^2 T_kf`` (:meth:`vel_meas_var`):
    a fixed tolerance (``f = 0``, PSINS' form) or a fraction of the velocity noise the VRW puts
    into one step (``r = 0``, ``--vel-noise auto``), which holds at every KF rate;
    ``phi0_sigma_rad`` (3,), ``dv0_sigma_m_per_s`` (3,), ``gyro_bias0_sigma_rad_per_s`` (3,),
    ``accel_bias0_sigma_m_per_s2`` (3,): prior 1-sigma.
    Build it in human units with :meth:`from_human`.
    """

    arw: jax.Array
    vrw: jax.Array
    gyro_bias_rw: jax.Array
    accel_bias_rw: jax.Array
    vel_meas_density: jax.Array
    phi0_sigma_rad: jax.Array
    dv0_sigma_m_per_s: jax.Array
    gyro_bias0_sigma_rad_per_s: jax.Array
    accel_bias0_sigma_m_per_s2: jax.Array
    vel_meas_vrw_fraction: jax.Array = eqx.field(default_factory=lambda: _f64(0.0))

    @classmethod
    def from_human(
        cls,
        arw_deg_per_sqrt_h: float = 1e-4,
        vrw_ug_per_sqrt_hz: float = 1.0,
        gyro_bias_rw_deg_per_h_per_sqrt_h: float = 0.0,
        accel_bias_rw_ug_per_sqrt_s: float = 0.0,
        vel_noise_m_per_s: float = 0.01,
        vel_noise_rate_hz: float = 100.0,
        vel_noise_vrw_fraction: float = 0.0,
        phi0_sigma_deg=(0.1, 0.1, 0.5),
        dv0_sigma_m_per_s=(0.1, 0.1, 0.1),
        gyro_bias0_sigma_deg_per_h=(0.1, 0.1, 0.1),
        accel_bias0_sigma_ug=(1000.0, 1000.0, 1000.0),
    ) -> KalmanNoise:
        """Noise from human units.  Defaults: the PSINS two-position demo (ARW 1e-4 deg/sqrt(h),
        VRW 1 micro-g/sqrt(Hz), velocity measurement 0.01 m/s at 100 Hz, initial attitude error
        [0.1, 0.1, 0.5] deg) with bias priors 0.1 deg/h and 1000 micro-g (10x a navigation-grade
        IMU).  ``vel_noise_m_per_s`` at ``vel_noise_rate_hz`` becomes the density
        ``r = vel_noise_m_per_s / sqrt(vel_noise_rate_hz)``; ``vel_noise_vrw_fraction`` is ``f``
        of :meth:`vel_meas_var` (give ``vel_noise_m_per_s=0`` for the VRW rule alone).  The arrays
        are float64 whatever ``jax_enable_x64`` says (the calibration runs in float64 inside
        ``jax.enable_x64``)."""
        from kfjax.core.units import DEG_PER_H_PER_SQRT_H, UG_PER_SQRT_S

        f = _f64
        return cls(
            arw=f(arw_deg_per_sqrt_h * DEG_PER_SQRT_H),
            vrw=f(vrw_ug_per_sqrt_hz * UG_PER_SQRT_HZ),
            gyro_bias_rw=f(gyro_bias_rw_deg_per_h_per_sqrt_h * DEG_PER_H_PER_SQRT_H),
            accel_bias_rw=f(accel_bias_rw_ug_per_sqrt_s * UG_PER_SQRT_S),
            vel_meas_density=f(vel_noise_m_per_s / math.sqrt(vel_noise_rate_hz)),
            phi0_sigma_rad=f(np.broadcast_to(phi0_sigma_deg, 3) * DEG),
            dv0_sigma_m_per_s=f(np.broadcast_to(dv0_sigma_m_per_s, 3)),
            gyro_bias0_sigma_rad_per_s=f(np.broadcast_to(gyro_bias0_sigma_deg_per_h, 3) * DEG_PER_H),
            accel_bias0_sigma_m_per_s2=f(np.broadcast_to(accel_bias0_sigma_ug, 3) * UG),
            vel_meas_vrw_fraction=f(vel_noise_vrw_fraction),
        )

    def vel_meas_var(self, T) -> jax.Array:
        """Zero-velocity measurement variance per axis ((m/s)^2) of a KF step of ``T`` s:
        ``r^2 / T + (f vrw)^2 T`` (the class docstring)."""
        return self.vel_meas_density**2 / T + (self.vel_meas_vrw_fraction * self.vrw) ** 2 * T

    def initial_covariance(self) -> jax.Array:
        sig = jnp.concatenate(
            [
                self.phi0_sigma_rad,
                self.dv0_sigma_m_per_s,
                self.gyro_bias0_sigma_rad_per_s,
                self.accel_bias0_sigma_m_per_s2,
            ]
        )
        return jnp.diag(sig**2)

    def process_density(self) -> jax.Array:
        """Diagonal of the continuous-time ``G Qc G^T`` (12,), per second."""
        one = jnp.ones(3)
        return jnp.concatenate(
            [one * self.arw**2, one * self.vrw**2, one * self.gyro_bias_rw**2,
             one * self.accel_bias_rw**2]
        )


class CalData(eqx.Module):
    """Calibration data as arrays (a pytree: batchable with ``vmap``, differentiable).

    - ``dtheta_rad``, ``dv_m_per_s``: increments (N, 3), N a multiple of the KF decimation.
    - ``dt_s``: IMU sample interval (s); ``lat_rad``, ``lon_rad``, ``height_m``: the site.
    - ``C_bn0``: initial attitude estimate (3, 3).
    - ``hold``: (n_kf,) 1.0 where the KF step lies inside a static segment after its first step (the
      linearisation attitude is held there), 0.0 elsewhere.
    - ``jump``: (n_kf, 3, 3) body rotation applied before the step (identity, except at the first step
      of a separate static log: the nominal relative rotation ``C_b1b2``, ``C_bn2 = C_bn1 C_b1b2``).
    - ``jump_phi_var_rad2``: (n_kf,) attitude variance added at a jump (its uncertainty).
    """

    dtheta_rad: jax.Array
    dv_m_per_s: jax.Array
    dt_s: jax.Array
    lat_rad: jax.Array
    lon_rad: jax.Array
    height_m: jax.Array
    C_bn0: jax.Array
    hold: jax.Array
    jump: jax.Array
    jump_phi_var_rad2: jax.Array

    @property
    def n_kf(self) -> int:
        return int(self.hold.shape[-1])


class KalmanGains(eqx.Module):
    """The gains one run of :func:`kalman_filter` used (``KalmanConfig(record_gains=True)``): what
    a replay of the filter without its covariance recursion needs (``benchmarks/bench_gain_schedule.py``
    measures how far such a gain-scheduled F is from the exact one).

    ``K`` (n_kf, 12, 3): the gain of every update (bias rows zero where the biases are held);
    ``L`` (n_kf, 6, 12): the nonzero rows of ``Phi - I`` of every predict (only recorded with
    partial feedback, where the state is not zero before the predict; else None); ``P`` (12, 12):
    the final covariance (the sigmas a replay reports).
    """

    K: jax.Array
    P: jax.Array
    L: jax.Array | None = None


class KalmanResult(eqx.Module):
    """Output of :func:`kalman_filter` (SI units, body axes).

    ``gyro_bias_rad_per_s``/``accel_bias_m_per_s2``: calibrated biases (compensation + remaining
    states); ``*_sigma_*``: their 1-sigma from the covariance; ``P``: final covariance (12, 12);
    ``x``: remaining (not fed back) state; ``C_bn``: final attitude with the remaining ``phi``
    applied; ``vel_enu_m_per_s``: final velocity; ``bad_step``: first KF step (0-based) with a
    non-finite state or covariance, -1 if none; ``history``: dict of per-step arrays or None
    (``t_s``, ``bias`` (n, 6) SI, ``sigma`` (n, 12), ``vel_enu_m_per_s`` (n, 3), ``nis`` (n,));
    ``nis_sum``: the sum over the updates of the normalised innovation squared ``y^T S^-1 y``
    (3 degrees of freedom each; a consistent filter has a mean near 3) and ``n_updates`` their
    number (:mod:`kfjax.filter.consistency` turns them into a verdict); with the Earth-rate
    measurement, ``earth_rate_nis_sum`` and ``n_earth_rate_updates`` the same of its updates.
    """

    gyro_bias_rad_per_s: jax.Array
    accel_bias_m_per_s2: jax.Array
    gyro_bias_sigma_rad_per_s: jax.Array
    accel_bias_sigma_m_per_s2: jax.Array
    P: jax.Array
    x: jax.Array
    C_bn: jax.Array
    vel_enu_m_per_s: jax.Array
    bad_step: jax.Array
    history: dict | None
    nis_sum: jax.Array = None
    n_updates: jax.Array = None
    gains: KalmanGains | None = None
    earth_rate_nis_sum: jax.Array | None = None
    n_earth_rate_updates: jax.Array | None = None


# --------------------------------------------------------------------------------------------
# the linear-algebra pieces (pure, tested alone)


def error_dynamics(C_bn, f_n, w_ie_n) -> jax.Array:
    """The continuous-time error-state matrix ``F`` (12, 12) of paper eq. 8."""
    F = jnp.zeros((N_STATES, N_STATES), C_bn.dtype)
    F = F.at[PHI, PHI].set(-skew(w_ie_n))
    F = F.at[PHI, EPS].set(-C_bn)
    F = F.at[DV, PHI].set(skew(f_n))
    F = F.at[DV, NAB].set(C_bn)
    return F


def transition_matrix(F, T, order: str = "second-order") -> jax.Array:
    """``Phi = I + F T`` (first order) or ``I + F T + (F T)^2 / 2`` (second order)."""
    FT = F * T
    Phi = jnp.eye(F.shape[0], dtype=F.dtype) + FT
    if order == "second-order":
        Phi = Phi + 0.5 * FT @ FT
    return Phi


def inv3_sym(S) -> jax.Array:
    """Closed-form inverse of a symmetric positive-definite 3x3 matrix (adjugate / determinant)."""
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e = S[1, 1], S[1, 2]
    f = S[2, 2]
    A = d * f - e * e
    B = c * e - b * f
    C = b * e - c * d
    D = a * f - c * c
    E = b * c - a * e
    Fm = a * d - b * b
    det = a * A + b * B + c * C
    adj = jnp.array([[A, B, C], [B, D, E], [C, E, Fm]])
    return adj / det


def kf_predict(x, P, Phi, Qk):
    """``x <- Phi x``, ``P <- Phi P Phi^T + Q_k``."""
    return Phi @ x, Phi @ P @ Phi.T + Qk


def kf_update_velocity(x, P, z, R, gain_mask=None):
    """Measurement update for ``z = x[3:6] + v``, ``cov(v) = R`` (3, 3), Joseph form, symmetrised.

    ``gain_mask`` (12,) multiplies the rows of the gain (0 holds a state: Schmidt consider filter).
    Returns ``(x, P, innovation, S)``.
    """
    PHt = P[:, DV]
    S = P[DV, DV] + R
    S = 0.5 * (S + S.T)
    K = PHt @ inv3_sym(S)
    if gain_mask is not None:
        K = K * gain_mask[:, None]
    y = z - x[DV]
    x = x + K @ y
    # Joseph form with H selecting the velocity block:
    # (I-KH) P (I-KH)^T + K R K^T = P - K P[DV,:] - P[:,DV] K^T + K S K^T
    KP = K @ P[DV, :]
    P = P - KP - KP.T + K @ S @ K.T
    P = 0.5 * (P + P.T)
    return x, P, y, S


def linear_filter(Phis, Qks, zs, Rs, x0, P0, gain_mask=None):
    """A plain linear KF over given ``Phi_k``, ``Q_k``, ``z_k``, ``R_k`` with ``H = [0 I 0 0]``
    (predict, then update, per step) -- the filter core on a linear model, for reference checks.
    Returns per-step ``(x_k, P_k)``."""

    def step(carry, inp):
        x, P = carry
        Phi, Qk, z, R = inp
        # kf_predict and kf_update_velocity with the products fused (_mm): 2x faster on the CPU
        x, P = _mm(Phi, x), _mm(_mm(Phi, P), Phi.T) + Qk
        x, P, _, _, _, _ = _update_velocity_fast(x, P, z, R, gain_mask)
        return (x, P), (x, P)

    _, (xs, Ps) = jax.lax.scan(step, (x0, P0), (Phis, Qks, zs, Rs))
    return xs, Ps


def transition_rows(C_bn, f_n, w_ie_n, T, order: str = "second-order", turning=None) -> jax.Array:
    """The first six rows of ``Phi - I`` (6, 12), built from the 3x3 blocks of paper eq. 8.

    ``F T`` is ``[[a, 0, b, 0], [c, 0, 0, d], 0, 0]`` with ``a = -(w_ie x) T``, ``b = -C T``,
    ``c = (f x) T``, ``d = C T``; its eps/nab rows are zero, so ``Phi = I + L`` with
    ``L = (F T)[:6]`` (first order) or ``(F T)[:6] + (F T)[:6, :3] (F T)[:3] / 2`` (second order).
    Equal to ``transition_matrix(error_dynamics(...))[:6] - I[:6]`` up to rounding.

    ``turning``: ``(use, (b, d, e))`` with ``use`` a 0/1 scalar: where 1, the bias blocks ``b``
    and ``d`` and the dv/eps block are those of :func:`turning_blocks` (a preintegrated step, exact
    while the body turns) instead of ``-C T``, ``C T`` and the second-order ``c b / 2``.
    """
    z3 = jnp.zeros((3, 3), C_bn.dtype)
    b, d = -C_bn * T, C_bn * T
    if turning is not None:
        use, (bt, dt_, et) = turning
        b = jnp.where(use > 0.5, bt, b)
        d = jnp.where(use > 0.5, dt_, d)
    top = jnp.concatenate([-skew(w_ie_n) * T, z3, b, z3], axis=1)
    mid = jnp.concatenate([skew(f_n) * T, z3, z3, d], axis=1)
    L = jnp.concatenate([top, mid], axis=0)
    if order == "second-order":
        L = L + 0.5 * _mm(L[:, :3], top)
    if turning is not None:
        e = L[3:6, 6:9]
        L = L.at[3:6, 6:9].set(jnp.where(use > 0.5, et, e))
    return L


def sandwich_rows(L, P) -> jax.Array:
    """``Phi P Phi^T`` for ``Phi = I + [L; 0]`` (``L`` (6, 12)): two small products, not four."""
    M = _mm(L, P)  # (6, 12)
    N = _mm(M, L.T)  # (6, 6)
    z = jnp.zeros((6, 12), P.dtype)
    Mp = jnp.concatenate([M, z], axis=0)
    Np = jnp.pad(N, ((0, 6), (0, 6)))
    return P + Mp + Mp.T + Np


def _update_velocity_fast(x, P, z, R, gain_mask=None):
    """:func:`kf_update_velocity` returning also ``S^-1`` (for the NIS, not recomputed) and the
    gain ``K``."""
    PHt = P[:, DV]
    S = P[DV, DV] + R
    S = 0.5 * (S + S.T)
    S_inv = inv3_sym(S)
    K = _mm(PHt, S_inv)
    if gain_mask is not None:
        K = K * gain_mask[:, None]
    y = z - x[DV]
    x = x + _mm(K, y)
    KP = _mm(K, P[DV, :])
    P = P - KP - KP.T + _mm(K, _mm(S, K.T))
    P = 0.5 * (P + P.T)
    return x, P, y, S, S_inv, K


#: The median of a chi-square variable with one degree of freedom: ``median(z^2) / this`` is a
#: variance estimate of ``z`` robust to a few outliers.
CHI2_1_MEDIAN = 0.454936423119572


def earth_rate_noise_var(gyro_mean, hold, arw, T):
    """The variance (3,) (rad/s)^2 per axis of the Earth-rate measurement's noise: the larger of
    the white gyro noise over a step, ``arw^2 / T``, and the scatter of the static steps' mean
    gyro rate in the data, ``median((w_k - w_{k-1})^2) / (2 CHI2_1_MEDIAN)`` over consecutive
    static steps (robust to the few pairs that straddle a turn or a change of log).  A base that
    is not at rest (sway, vibration: the shipped PSINS laser-gyro log's 10 Hz step means scatter
    by 5e-4 rad/s against 1e-7 from its gyro noise) then makes the measurement weak instead of
    wrong; on a base at rest both agree."""
    pair = (hold[1:] > 0.5) & (hold[:-1] > 0.5)
    d2 = jnp.square(gyro_mean[1:] - gyro_mean[:-1])
    d2 = jnp.where(pair[:, None], d2, jnp.nan)
    scatter = jnp.nanmedian(d2, axis=0) / (2.0 * CHI2_1_MEDIAN)
    scatter = jnp.where(jnp.isfinite(scatter), scatter, 0.0)
    return jnp.maximum(jnp.broadcast_to(arw**2 / T, (3,)), scatter)


def _update_rows(x, P, y, H, R, use, gain_mask=None, C=None):
    """A Joseph-form update with a 3-row measurement ``H`` (3, 12), innovation ``y`` (3,) (before
    subtracting ``H x``), noise ``R`` (3, 3); ``use`` 0/1 scales the gain (0: no update, ``P``
    unchanged).  ``C`` (12, 3): the covariance of the state error with the measurement noise
    (``None``: uncorrelated), ``S = H P H^T + H C + C^T H^T + R``, ``K = (P H^T + C) S^-1``.
    Returns ``(x, P, nis)`` (``nis`` 0 where not used)."""
    PHt = _mm(P, H.T)
    S = _mm(H, PHt) + R
    if C is not None:
        HC = _mm(H, C)
        S = S + HC + HC.T
        PHt = PHt + C
    S = 0.5 * (S + S.T)
    S_inv = inv3_sym(S)
    K = _mm(PHt, S_inv) * use
    if gain_mask is not None:
        K = K * gain_mask[:, None]
    innov = y - _mm(H, x)
    x = x + _mm(K, innov)
    A = jnp.eye(N_STATES, dtype=P.dtype) - _mm(K, H)
    P = _mm(A, _mm(P, A.T)) + _mm(K, _mm(R, K.T))
    if C is not None:
        ACKt = _mm(A, _mm(C, K.T))
        P = P - ACKt - ACKt.T
    P = 0.5 * (P + P.T)
    return x, P, use * jnp.sum(innov * _mm(S_inv, innov))


# --------------------------------------------------------------------------------------------
# the filter


def _rotated_body(nav: NavState, jump) -> NavState:
    """``nav`` with the body rotated by ``jump`` (3, 3): ``C_bn <- C_bn jump``."""
    return NavState(_mm3(nav.C_bn, jump), nav.vel_enu_m_per_s, nav.lat0_rad, nav.lon0_rad,
                    nav.dlat_rad, nav.dlon_rad, nav.height_m)


def mechanise_step(nav: NavState, prev, bias, dtheta, dv, jump, dt, T, sd: StrapdownConfig,
                   coning_sculling: bool):
    """The strapdown part of one KF step of one IMU sample: the sample's increments
    ``dtheta``/``dv`` (1, 3) compensated by the running ``bias`` (6,) (rad/s, m/s^2), the body
    rotation ``jump`` (3, 3) of a new static log applied, the two-sample coning/sculling terms
    (``prev``: the previous step's compensated increments), the navigation update over ``T``.
    Returns ``(nav, f_n, new_prev)``: the updated :class:`NavState`, the mean specific force over
    the step in the navigation frame (m/s^2) and this step's compensated increments."""
    dtheta = dtheta - bias[:3] * dt
    dv = dv - bias[3:] * dt
    nav = _rotated_body(nav, jump)
    phi_inc, dv_sf = accumulate_increments(dtheta, dv, prev[0], prev[1], coning_sculling)
    f_n = _mm3(nav.C_bn, dv_sf) / T
    nav = strapdown_update(nav, phi_inc, dv_sf, T, sd)
    return nav, f_n, (dtheta[-1], dv[-1])


def mechanise_preintegrated_step(nav: NavState, bias, pre_k: Preintegrated, jump, T,
                                 sd: StrapdownConfig):
    """The strapdown part of one KF step of several IMU samples, exactly: the step's preintegrated
    increments ``pre_k`` (:mod:`kfjax.nav.preintegrate`) at the running ``bias`` (6,), the body
    rotation ``jump`` applied, the navigation update over ``T``.  Returns ``(nav, f_n)`` as
    :func:`mechanise_step`, and the attitude ``C_start`` at the step's start (after the jump)."""
    rot, dv_sf = increments_at(pre_k, bias)
    nav = _rotated_body(nav, jump)
    C_start = nav.C_bn
    f_n = _mm3(C_start, dv_sf) / T
    nav = strapdown_update(nav, None, dv_sf, T, sd, body_rotation=rot)
    return nav, f_n, C_start


def turning_blocks(pre_k: Preintegrated, C_start, C_end):
    """The bias blocks of ``Phi - I`` over a preintegrated step, exact while the body turns (from
    the increments' Jacobians, instead of a single attitude held over the step)::

        phi/eps = C_end J_R  (= -int C_bn dt),  dv/nab = -C_start J_va  (= int C_bn dt),
        dv/eps  = -C_start J_vg  (the attitude error the gyro bias builds inside the step, acting
                                  on the specific force)

    Returns ``(b, d, e)`` (3, 3) each."""
    return (_mm3(C_end, pre_k.rot_jac_gyro_s), -_mm3(C_start, pre_k.dv_jac_accel_s),
            -_mm3(C_start, pre_k.dv_jac_gyro_m))


def feed_back(nav: NavState, bias, u):
    """Apply the correction ``u`` (12,) of the error state: the attitude by ``exp([phi x])``, the
    velocity error subtracted, the bias errors added to the running compensation ``bias`` (6,).
    Returns ``(nav, bias)``."""
    C_new = _mm3(_rodrigues(u[PHI]), nav.C_bn)
    nav = NavState(C_new, nav.vel_enu_m_per_s - u[DV], nav.lat0_rad, nav.lon0_rad,
                   nav.dlat_rad, nav.dlon_rad, nav.height_m)
    return nav, bias + u[6:]


def _finite_all(*trees):
    """True when every element of the arrays is finite: one sum per array (a NaN or an infinity
    anywhere makes it non-finite), not an all-reduction of a boolean array, which is several
    times slower in a scan step on the CPU (measured: 1.4 us a KF step)."""
    total = jnp.zeros((), jnp.float64)
    for t in trees:
        for leaf in jax.tree_util.tree_leaves(t):
            total = total + jnp.sum(leaf)
    return jnp.isfinite(total)


def kalman_filter(
    data: CalData,
    noise: KalmanNoise,
    config: KalmanConfig = KalmanConfig(),
    gyro_bias0_rad_per_s=None,
    accel_bias0_m_per_s2=None,
) -> KalmanResult:
    """Run the closed-loop two-position calibration filter over ``data`` (pure; jit/grad/vmap-able).

    **Arguments:**

    - ``data``: :class:`CalData` (increments, site, initial attitude, segment flags).
    - ``noise``: :class:`KalmanNoise` (densities and priors, SI).
    - ``config``: :class:`KalmanConfig` (static).
    - ``gyro_bias0_rad_per_s``, ``accel_bias0_m_per_s2``: the initial bias compensation x (3,) each
      (the prior mean of the biases); default zero.

    **Returns:** :class:`KalmanResult`.  Non-finite values do not raise here (this function is traced);
    ``bad_step`` says where; :func:`check_finite` raises :class:`NumericalError`.

    With ``config.relinearisations = n`` the filter runs ``1 + n`` passes; each after the first
    starts from the previous pass's bias estimate and removes the prior's pull towards it (module
    docstring, Relinearisation), so the prior stays the given one.
    """
    require_float64(data.dtheta_rad, data.dv_m_per_s, data.C_bn0, what="calibration data")
    zeros = jnp.zeros(3, jnp.float64)
    bg0 = zeros if gyro_bias0_rad_per_s is None else jnp.asarray(gyro_bias0_rad_per_s, jnp.float64)
    ba0 = zeros if accel_bias0_m_per_s2 is None else jnp.asarray(accel_bias0_m_per_s2, jnp.float64)
    bias0 = jnp.concatenate([bg0, ba0])
    res = _kalman_pass(data, noise, config, bias0)
    if config.relinearisations:
        # the prior's weight on the estimate, P_post P0^-1 over the bias states (their prior is
        # independent of the attitude/velocity prior, and they are constant): a pass from the
        # prior mean ``at`` instead of ``bias0`` moves the estimate by exactly this times the shift
        prior_var = jnp.concatenate([noise.gyro_bias0_sigma_rad_per_s,
                                     noise.accel_bias0_sigma_m_per_s2]) ** 2
    for _ in range(config.relinearisations):
        at = jnp.concatenate([res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2])
        first_bad = res.bad_step
        res = _kalman_pass(data, noise, config, at)
        # a pass that went non-finite names its step; the next one, started from its NaN, would
        # name step 0
        res = eqx.tree_at(lambda r: r.bad_step, res,
                          jnp.where(first_bad >= 0, first_bad, res.bad_step))
        weight = res.P[EPS.start:, EPS.start:] / prior_var[None, :]
        est = jnp.concatenate([res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2])
        est = est - _mm(weight, at - bias0)
        res = eqx.tree_at(lambda r: (r.gyro_bias_rad_per_s, r.accel_bias_m_per_s2), res,
                          (est[:3], est[3:]))
    return res


def _kalman_pass(data: CalData, noise: KalmanNoise, config: KalmanConfig, bias0):
    """One closed-loop pass of :func:`kalman_filter` from the prior mean (and initial bias
    compensation) ``bias0`` (6,) (rad/s, m/s^2)."""
    d = config.kf_decimation
    n_kf = data.hold.shape[0]
    dt = data.dt_s
    T = dt * d
    sd = config.strapdown()
    bg0, ba0 = bias0[:3], bias0[3:]

    nav0 = static_state(data.C_bn0, data.lat_rad, data.lon_rad, data.height_m)
    P0 = noise.initial_covariance()
    qdiag = noise.process_density()
    R = jnp.eye(3) * noise.vel_meas_var(T)
    gain_mask = None
    if not config.estimate_biases:
        gain_mask = jnp.concatenate([jnp.ones(6), jnp.zeros(6)])
    fb = float(config.feedback)
    if d > 1:
        # several samples a KF step: preintegrated exactly once (data only), the running bias
        # applied through the increments' Jacobians (kfjax.nav.preintegrate)
        steps = preintegrate(data.dtheta_rad, data.dv_m_per_s, dt, d,
                             coning_sculling=config.coning_sculling)
        prev0 = ()
    else:
        steps = (data.dtheta_rad.reshape(n_kf, 1, 3), data.dv_m_per_s.reshape(n_kf, 1, 3))
        prev0 = (data.dtheta_rad[0] - bg0 * dt, data.dv_m_per_s[0] - ba0 * dt)
    phi_var_mask = jnp.concatenate([jnp.ones(3), jnp.zeros(9)])
    earth_rate = config.measurements == "velocity+earth-rate"
    if earth_rate:
        # the mean raw gyro rate of each KF step (rad/s) and the Earth-rate measurement noise
        gyro_mean = data.dtheta_rad.reshape(n_kf, d, 3).sum(axis=1) / T
        R_w = jnp.diag(earth_rate_noise_var(gyro_mean, data.hold, noise.arw, T))
    else:
        gyro_mean = jnp.zeros((n_kf, 0), jnp.float64)

    record_L = config.record_gains and fb < 1.0

    def step(carry, inp):
        nav, prev, x, P, bias, C_lin, k, bad, nis_sum, nis_w = carry
        inc, hold, jump, jvar, w_mean = inp
        if d > 1:
            nav, f_meas, C_start = mechanise_preintegrated_step(nav, bias, inc, jump, T, sd)
            new_prev = prev
        else:
            nav, f_meas, new_prev = mechanise_step(nav, prev, bias, inc[0], inc[1], jump, dt, T,
                                                   sd, config.coning_sculling)

        lat = nav.lat_rad
        w_ie = earth.earth_rate_n(lat)
        if config.linearise == "nominal":
            held = hold > 0.5
            C_lin = jnp.where(held, C_lin, nav.C_bn)
            f_nom = -earth.gravity_n(lat, nav.height_m)
            f_n = jnp.where(held, f_nom, f_meas)
        else:
            C_lin = nav.C_bn
            f_n = f_meas
        # block-structured predict (Phi = I + L with L nonzero in its first 6 rows only; the
        # eps/nab rows of Phi are the identity), see :func:`transition_rows`
        turning = None
        if d > 1:
            # a step of several samples: where the attitude is not held, the exact blocks of the
            # turn (the body may rotate by tens of degrees between two updates at a low KF rate)
            use = (1.0 - hold) if config.linearise == "nominal" else jnp.ones_like(hold)
            turning = (use, turning_blocks(inc, C_start, nav.C_bn))
        L = transition_rows(C_lin, f_n, w_ie, T, config.discretisation, turning)
        P = P + jnp.diag(phi_var_mask * jvar)
        if config.discretisation == "second-order":
            # Phi P Phi^T + T/2 (Phi Qc Phi^T + Qc) = Phi (P + T/2 Qc) Phi^T + T/2 Qc
            half_q = jnp.diag(0.5 * T * qdiag)
            P = sandwich_rows(L, P + half_q) + half_q
        else:
            P = sandwich_rows(L, P) + jnp.diag(qdiag * T)
        x = x + jnp.concatenate([_mm(L, x), jnp.zeros(6, x.dtype)])
        x, P, innov, S, S_inv, K = _update_velocity_fast(x, P, nav.vel_enu_m_per_s, R, gain_mask)
        nis = jnp.sum(innov * _mm(S_inv, innov))
        if earth_rate:
            # static steps: the gyro output against the known Earth rate (module docstring)
            z3 = jnp.zeros((3, 3), x.dtype)
            Hw = jnp.concatenate([_mm(C_lin.T, skew(w_ie)), z3, jnp.eye(3), z3], axis=1)
            zw = w_mean - bias[:3] - _mm(nav.C_bn.T, w_ie)
            # the step's mean gyro noise n drives phi too (dphi = -C_bn n T): cov(phi, n) =
            # -C_bn arw^2, the correlation of the state error with this measurement's noise
            Cw = jnp.concatenate([-nav.C_bn * noise.arw**2, jnp.zeros((9, 3), x.dtype)], axis=0)
            x, P, nis_k = _update_rows(x, P, zw, Hw, R_w, (hold > 0.5).astype(x.dtype),
                                       gain_mask, Cw if config.earth_rate_correlation else None)
            nis_w = nis_w + nis_k

        # feedback
        if fb > 0.0:
            u = fb * x
            nav, bias = feed_back(nav, bias, u)
            x = x - u
        ok = _finite_all(x, P)
        bad = jnp.where((bad < 0) & ~ok, k, bad)
        carry = (nav, new_prev, x, P, bias, C_lin, k + 1, bad, nis_sum + nis, nis_w)
        if config.store_history:
            out = dict(
                bias=bias + x[6:],
                sigma=jnp.sqrt(jnp.abs(jnp.diagonal(P))),
                vel_enu_m_per_s=nav.vel_enu_m_per_s,
                nis=nis,
            )
        else:
            out = {}
        if config.record_gains:
            out["K"] = K
            if record_L:
                out["L"] = L
        return carry, (out or None)

    carry0 = (nav0, prev0, jnp.zeros(N_STATES), P0, bias0, nav0.C_bn,
              jnp.asarray(0), jnp.asarray(-1), jnp.zeros((), jnp.float64),
              jnp.zeros((), jnp.float64))
    xs = (steps, data.hold, data.jump, data.jump_phi_var_rad2, gyro_mean)
    carry, hist = checkpointed_scan(step, carry0, xs, chunk=config.checkpoint,
                                    unroll=config.unroll)
    nav, _, x, P, bias, _, _, bad, nis_sum, nis_w = carry
    # P is exactly symmetric (symmetrised every step; IEEE addition commutes), so P.T is P bit for
    # bit; returning it transposed lets XLA keep the loop's P column-major, the layout its body
    # runs fastest in: the loop step 8.0 -> 3.7 us when P is an output (measured, quick W1, CPU)
    P = P.T
    total = bias + x[6:]
    sig = jnp.sqrt(jnp.abs(jnp.diagonal(P)))
    C_final = dcm_from_rotvec(x[PHI]) @ nav.C_bn
    gains = None
    if hist is not None:
        hist = dict(hist)
        if config.record_gains:
            gains = KalmanGains(K=hist.pop("K"), P=P, L=hist.pop("L", None))
        if config.store_history:
            hist["t_s"] = T * jnp.arange(1, n_kf + 1, dtype=jnp.float64)
        else:
            hist = None
    return KalmanResult(
        gyro_bias_rad_per_s=total[:3],
        accel_bias_m_per_s2=total[3:],
        gyro_bias_sigma_rad_per_s=sig[EPS],
        accel_bias_sigma_m_per_s2=sig[NAB],
        P=P,
        x=x,
        C_bn=C_final,
        vel_enu_m_per_s=nav.vel_enu_m_per_s - x[DV],
        bad_step=bad,
        history=hist,
        nis_sum=nis_sum,
        n_updates=jnp.asarray(n_kf),
        gains=gains,
        earth_rate_nis_sum=nis_w if earth_rate else None,
        n_earth_rate_updates=jnp.sum(data.hold > 0.5) if earth_rate else None,
    )


kalman_filter_jit = eqx.filter_jit(kalman_filter)


def check_finite(result: KalmanResult, data: CalData, config: KalmanConfig, where: str = "") -> None:
    """Raise :class:`NumericalError` naming the KF step and time if the filter went non-finite."""
    bad = np.asarray(result.bad_step)
    if bad.ndim == 0:
        bad = bad[None]
    for i, b in enumerate(bad):
        if b >= 0:
            t = (int(b) + 1) * config.kf_decimation * float(np.ravel(np.asarray(data.dt_s))[0])
            batch = f" (batch item {i})" if bad.size > 1 else ""
            raise NumericalError(
                f"{where or 'calibration Kalman filter'}{batch}: state or covariance became "
                f"non-finite at KF step {int(b)} (t = {t:.3f} s after the start); check the input "
                "for NaN/Inf or huge values and the noise parameters"
            )
