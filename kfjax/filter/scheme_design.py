"""Rotation schemes designed by gradient: the systematic-calibration KF's
posterior covariance as a differentiable JAX function of a scheme's continuous parameters, and
a scheme that minimises a cost of it.

**The predicted covariance.**  The covariance recursion of the systematic-calibration filter
(:func:`kfjax.filter.systematic.systematic_filter`) does not need the data, only the trajectory
(attitude, body rate and specific force at every sample), the step lengths and the noise: the KF's
gain and covariance are those of the linear system along the nominal trajectory.
:func:`predicted_covariance` runs that recursion on the scheme's nominal trajectory, built in JAX
from the scheme's parameters (:class:`SchemeParams`: the dwell times, the turn angles and the turn
times; the axes and the initial attitude are the fixed structure, :class:`SchemeLayout`):

- a static dwell of attitude ``C`` has ``w_b = C^T w_ie^n``, ``f_b = C^T f^n``, ``f^n = -g^n``;
- a turn of angle ``A`` in ``tau`` about the unit body axis ``a`` (a NAV axis is ``C_k^T a_n``)
  follows the simulator's profile :func:`kfjax.sim.smooth_rotation_angle`,
  ``C(t) = C_k exp(theta(t) [a x])``: each sample has the attitude at its start, the interval
  mean body rate ``(theta(t1) - theta(t0)) / dt a + mean(C(t)^T) w_ie^n`` and
  ``f_b = mean(C(t)^T) f^n`` (6-node Gauss-Legendre, as the simulator), and the filter's
  navigation-frame specific force ``C dv_sf / dt`` from the sample's compensated increment;
- each KF step is the filter's: the product of the per-sample second-order transitions
  ``I + F dt + (F dt)^2 / 2`` (:func:`~kfjax.filter.systematic.error_rows`), the predict
  ``P <- Phi (P + Q/2) Phi^T + Q/2`` with ``Q = diag(q) T``, and the zero-velocity update with
  ``R = r^2 / T I`` (density form), from the prior ``diag(sigma_0^2)``.

Two grids (``grid``): ``"kf"`` (default) is the filter's own: steps of ``1 / kf_rate_hz`` s, each of
``imu_rate_hz / kf_rate_hz`` samples, so every dwell and turn must last a whole number of KF steps;
it equals the KF's final covariance on a log of the scheme (``tests/test_scheme_design.py``:
every sigma to 1e-4 relative on a noise-free six-position log at 50 Hz, measured 1.3e-5; 1.8e-3 at
10 Hz, where the hand-held 90 deg/s turns make the filter's and this per-sample quadrature
differ; over 10 seeds of nineteen-position at 10 Hz the filter's sigma equal these to 1e-4).
The trajectory of this grid is built in NumPy (the step counts follow the durations).  A tuple
``(steps_per_dwell, steps_per_turn, samples_per_step)`` fixes the number of steps of every piece
instead, each ``tau / steps`` long, built in JAX (a ``lax.scan`` over the steps), so the
covariance is a smooth function of the durations and angles too (the density-form noise keeps
the information of a dwell nearly independent of its step count: on the grid ``(10, 6, 6)`` the
sigma are within 3 to 7 percent of the KF grid's on six-position and turntable-3axis).

**The design** (:func:`design_scheme`): from a starting scheme (its axes, frames and number of
positions kept) and a total time ``budget_s``, every turn at the largest rate
(``tau = 2 |A| / max_rate``, the smooth profile's peak rate is ``2 A / tau``), the turn angles
free and the time left shared among the dwells by a softmax above their minimum
(:func:`design_params`).  The cost (:func:`design_cost`) is the smooth maximum over the
scale-factor and misalignment states of ``log(sigma_i / target_i)`` (the target: another
scheme's predicted sigma, e.g. the literature ``nineteen-position``), or without a target the
sum of their posterior variances normalised by their priors.  It is minimised by ``optax.adam``
on the exact gradient (``jax.value_and_grad`` through the recursion), then refined against the
filter's grid (the design grid's few-percent error is divided out of the target).  The result is
a :class:`~kfjax.sim.RotationScheme` (durations rounded up to ``round_s``), exported with
``json.dump(scheme.to_dict(), f)`` and simulated with ``kfjax simulate multi-position --set
scheme_file=PATH``.  ``benchmarks/bench_scheme_design.py`` compares a designed scheme with
``nineteen-position`` and checks both by simulation over seeds.

Units: seconds, radians inside (degrees in the scheme), SI covariance (rad, m/s, rad/s, m/s^2,
dimensionless ``K``), states in :func:`kfjax.filter.systematic.state_names` order.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError
from kfjax.core.units import DEG
from kfjax.filter.kalman import KalmanNoise
from kfjax.filter.systematic import (
    ANALYSIS_MODELS,
    SystematicPrior,
    error_rows,
    n_states,
    state_names,
)
from kfjax.sim import PSINS_SITE, RotationScheme, RotationStep

#: The design grid's default ``(steps_per_dwell, steps_per_turn, samples_per_step)``.
DESIGN_GRID = (10, 6, 6)
#: The default largest peak turn rate (deg/s): the built-in turntable schemes' (90 deg in 9 s).
MAX_RATE_DEG_S = 20.0


def _check_model(model: str) -> str:
    if model not in ANALYSIS_MODELS or model == "biases":
        raise ConfigError(f"model must be accel, full or full30, got {model!r}")
    return model


# --------------------------------------------------------------------------------------------
# a scheme as fixed structure + continuous parameters


@dataclasses.dataclass(frozen=True)
class SchemeLayout:
    """The fixed structure of a scheme: ``name``, ``C0`` (3, 3) the initial ``C_bn``, ``axes``
    (S, 3) the unit axis of every step in its ``frames`` (``"body"`` or ``"nav"``), and
    ``description``."""

    name: str
    C0: np.ndarray
    axes: np.ndarray
    frames: tuple[str, ...]
    initial_attitude_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    description: str = ""

    @property
    def n_steps(self) -> int:
        return len(self.frames)


class SchemeParams(eqx.Module):
    """The continuous parameters of a scheme (a pytree, differentiable): ``initial_dwell_s`` (),
    ``angle_rad`` (S,) each turn's angle (rad), ``turn_s`` (S,) its duration (s), ``dwell_s`` (S,)
    the dwell after it (s)."""

    initial_dwell_s: jax.Array
    angle_rad: jax.Array
    turn_s: jax.Array
    dwell_s: jax.Array

    def total_s(self):
        """The scheme's duration (s)."""
        return self.initial_dwell_s + jnp.sum(self.turn_s) + jnp.sum(self.dwell_s)


def scheme_params(scheme: RotationScheme) -> tuple[SchemeLayout, SchemeParams]:
    """Split a :class:`~kfjax.sim.RotationScheme` into its layout and its parameters."""
    if not isinstance(scheme, RotationScheme):
        raise ConfigError(f"scheme: expected a RotationScheme, got {type(scheme).__name__}")
    C0 = scheme.attitudes()[0]
    axes = np.array([s.axis_vector for s in scheme.steps], np.float64)
    layout = SchemeLayout(scheme.name, C0, axes, tuple(s.frame for s in scheme.steps),
                          tuple(scheme.initial_attitude_deg), scheme.description)
    f = lambda v: jnp.asarray(np.asarray(v, np.float64))  # noqa: E731
    params = SchemeParams(
        initial_dwell_s=f(scheme.initial_dwell_s),
        angle_rad=f([s.angle_deg * DEG for s in scheme.steps]),
        turn_s=f([s.turn_s for s in scheme.steps]),
        dwell_s=f([s.dwell_s for s in scheme.steps]))
    return layout, params


def to_scheme(layout: SchemeLayout, params: SchemeParams, name: str | None = None,
              round_s: float = 0.1, description: str | None = None) -> RotationScheme:
    """The :class:`~kfjax.sim.RotationScheme` of ``params``: angles in degrees (rounded to
    1e-6 deg), every duration rounded *up* to a multiple of ``round_s`` (s; a multiple of the
    simulated sample interval and of the KF step, so it simulates and the ``"kf"`` grid takes it;
    longer dwells only lower the sigma)."""
    if not round_s > 0:
        raise ConfigError(f"round_s must be > 0 s, got {round_s!r}")

    def up(v):
        k = math.ceil(float(v) / round_s - 1e-9)
        return round(k * round_s, 9)

    ang = np.asarray(params.angle_rad, np.float64) / DEG
    turn = np.asarray(params.turn_s, np.float64)
    dwell = np.asarray(params.dwell_s, np.float64)
    steps = []
    for i in range(layout.n_steps):
        ax = layout.axes[i]
        j = int(np.argmax(np.abs(ax)))
        axis = (("-" if ax[j] < 0 else "") + "xyz"[j]) if abs(abs(ax[j]) - 1.0) < 1e-12 \
            else tuple(float(v) for v in ax)
        steps.append(RotationStep(axis=axis, angle_deg=round(float(ang[i]), 6),
                                  frame=layout.frames[i], turn_s=max(up(turn[i]), round_s),
                                  dwell_s=up(dwell[i])))
    return RotationScheme(
        name=name or layout.name, initial_attitude_deg=layout.initial_attitude_deg,
        initial_dwell_s=up(np.asarray(params.initial_dwell_s)), steps=tuple(steps),
        description=layout.description if description is None else description)


# --------------------------------------------------------------------------------------------
# the nominal trajectory and the covariance recursion


def _profile(t, tau, angle, xp=jnp):
    """:func:`kfjax.sim.smooth_rotation_angle` in JAX or NumPy (t within [0, tau])."""
    u = t / tau
    return angle * (u - xp.sin(2.0 * np.pi * u) / (2.0 * np.pi))


_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


def _rodrigues_xp(xp, a, theta):
    K = xp.stack([xp.stack([0.0 * a[0], -a[2], a[1]]), xp.stack([a[2], 0.0 * a[0], -a[0]]),
                  xp.stack([-a[1], a[0], 0.0 * a[0]])])
    c = xp.cos(theta)[..., None, None]
    s = xp.sin(theta)[..., None, None]
    return c * xp.eye(3) + s * K + (1.0 - c) * (a[:, None] * a[None, :])


def _turn_samples(xp, C, a, tau, ang, ns, w_ie, f_n):
    """``(C_start (ns, 3, 3), w_b (ns, 3), f_b (ns, 3), C_end)`` of a turn of ``ang`` (rad) in
    ``tau`` (s) about the unit body axis ``a`` from ``C``, in ``ns`` samples."""
    hs = tau / ns
    t0 = xp.arange(ns) * hs
    th0 = _profile(t0, tau, ang, xp)
    th1 = _profile(t0 + hs, tau, ang, xp)
    nodes = t0[:, None] + 0.5 * hs * (1.0 + _GL_X)[None, :]
    R = _rodrigues_xp(xp, a, _profile(nodes, tau, ang, xp))      # (ns, 6, 3, 3)
    wq = 0.5 * _GL_W
    u_g, u_a = C.T @ w_ie, C.T @ f_n
    wb = ((th1 - th0) / hs)[:, None] * a[None, :] + xp.einsum("q,kqji,j->ki", wq, R, u_g)
    fb = xp.einsum("q,kqji,j->ki", wq, R, u_a)
    return C @ _rodrigues_xp(xp, a, th0), wb, fb, C @ _rodrigues_xp(xp, a, ang)


def _dwell_samples(xp, C, n, w_ie, f_n):
    return (xp.broadcast_to(C, (n, 3, 3)), xp.broadcast_to(C.T @ w_ie, (n, 3)),
            xp.broadcast_to(C.T @ f_n, (n, 3)))


def _body_axis(xp, a, nav, C):
    if nav:
        a = C.T @ a
        a = a / xp.linalg.norm(a)
    return a


def _finish(C, wb, fb, dt, turn, Ts, m, f_n):
    """Append the filter's navigation-frame specific force and group by KF step (see
    :func:`_trajectory`)."""
    from kfjax.nav.preintegrate import two_sample_terms

    C, wb, fb, dt = (jnp.asarray(x, jnp.float64) for x in (C, wb, fb, dt))
    th, v = wb * dt[:, None], fb * dt[:, None]
    prev_th = jnp.concatenate([th[:1], th[:-1]])
    prev_v = jnp.concatenate([v[:1], v[:-1]])
    _, u = two_sample_terms(th, v, prev_th, prev_v)
    fn = jnp.where(jnp.asarray(turn)[:, None], jnp.einsum("kij,kj->ki", C, u) / dt[:, None],
                   f_n)
    n_kf = C.shape[0] // m
    return (C.reshape(n_kf, m, 3, 3), wb.reshape(n_kf, m, 3), fb.reshape(n_kf, m, 3),
            fn.reshape(n_kf, m, 3), jnp.asarray(Ts, jnp.float64))


def _trajectory_np(layout: SchemeLayout, params: SchemeParams, counts, m: int, w_ie, f_n):
    """The trajectory (:func:`_trajectory`) with any step counts, in NumPy (the ``"kf"``
    grid: not differentiable in the durations, whose step counts it fixes)."""
    w_ie, f_n = np.asarray(w_ie, np.float64), np.asarray(f_n, np.float64)
    p = jax.tree_util.tree_map(lambda x: np.asarray(x, np.float64), params)
    Cs, ws, fs, dts, turn, Ts = [], [], [], [], [], []
    C = np.asarray(layout.C0, np.float64)

    def dwell(C, tau, k):
        if k:
            for lst, x in zip((Cs, ws, fs), _dwell_samples(np, C, k * m, w_ie, f_n),
                              strict=True):
                lst.append(x)
            dts.append(np.full(k * m, tau / (k * m)))
            turn.append(np.zeros(k * m, bool))
            Ts.append(np.full(k, tau / k))

    dwell(C, float(p.initial_dwell_s), counts[0])
    for i in range(layout.n_steps):
        a = _body_axis(np, np.asarray(layout.axes[i], np.float64), layout.frames[i] == "nav", C)
        tau, k = float(p.turn_s[i]), counts[1 + 2 * i]
        Cst, wb, fb, C = _turn_samples(np, C, a, tau, float(p.angle_rad[i]), k * m, w_ie, f_n)
        Cs.append(Cst)
        ws.append(wb)
        fs.append(fb)
        dts.append(np.full(k * m, tau / (k * m)))
        turn.append(np.ones(k * m, bool))
        Ts.append(np.full(k, tau / k))
        dwell(C, float(p.dwell_s[i]), counts[2 + 2 * i])
    return _finish(*(np.concatenate(x) for x in (Cs, ws, fs, dts, turn, Ts)), m, f_n)


def _trajectory(layout: SchemeLayout, params: SchemeParams, grid, w_ie, f_n):
    """Per-KF-step arrays along the nominal trajectory on a design grid ``(nd, nt, m)`` (every
    dwell ``nd`` steps, every turn ``nt``, ``m`` samples a step; JAX, differentiable):
    ``C`` (n_kf, m, 3, 3) the attitude at each sample's start, ``w_b`` and ``f_b``
    (n_kf, m, 3) the interval-mean body rate and specific force (6-node Gauss-Legendre, as the
    simulator), ``f_n`` (n_kf, m, 3) the navigation-frame specific force the filter uses
    (``-g^n`` in a dwell; in a turn the sample's rotation- and sculling-compensated increment,
    :func:`kfjax.nav.preintegrate.two_sample_terms`, rotated by ``C``, as the filter computes
    it from the data), ``T`` (n_kf,) the step lengths (s).  A ``lax.scan`` over the steps."""
    nd, nt, m = grid
    f64 = jnp.float64
    C0 = jnp.asarray(layout.C0, f64)
    axes = jnp.asarray(layout.axes, f64)
    nav = np.array([f == "nav" for f in layout.frames])
    any_nav = bool(nav.any())

    def one(C, inp):
        a, is_nav, tau, ang, dw = inp
        if any_nav:
            a = jnp.where(is_nav, _body_axis(jnp, a, True, C), a)
        Cst, wb, fb, C1 = _turn_samples(jnp, C, a, tau, ang, nt * m, w_ie, f_n)
        Cd, wd, fd = _dwell_samples(jnp, C1, nd * m, w_ie, f_n)
        out = (jnp.concatenate([Cst, Cd]), jnp.concatenate([wb, wd]), jnp.concatenate([fb, fd]),
               jnp.concatenate([jnp.full(nt * m, tau / (nt * m)), jnp.full(nd * m, dw / (nd * m))]),
               jnp.concatenate([jnp.full(nt, tau / nt), jnp.full(nd, dw / nd)]))
        return C1, out

    _, (Cs, ws, fs, dts, Ts) = jax.lax.scan(
        one, C0, (axes, jnp.asarray(nav), params.turn_s, params.angle_rad, params.dwell_s))
    C_i, w_i, f_i = _dwell_samples(jnp, C0, nd * m, w_ie, f_n)
    tau0 = params.initial_dwell_s
    C = jnp.concatenate([C_i, Cs.reshape(-1, 3, 3)])
    wb = jnp.concatenate([w_i, ws.reshape(-1, 3)])
    fb = jnp.concatenate([f_i, fs.reshape(-1, 3)])
    dt = jnp.concatenate([jnp.full(nd * m, tau0 / (nd * m)), dts.reshape(-1)])
    T = jnp.concatenate([jnp.full(nd, tau0 / nd), Ts.reshape(-1)])
    turn = np.concatenate([np.zeros(nd * m, bool)] + [np.r_[np.ones(nt * m, bool),
                                                             np.zeros(nd * m, bool)]]
                          * layout.n_steps)
    return _finish(C, wb, fb, dt, turn, T, m, f_n)


def _recursion(model, traj, noise: KalmanNoise, prior_sigma, w_ie, f_n, m: int):
    """The filter's covariance recursion (:func:`kfjax.filter.systematic.systematic_filter`)
    along ``traj``; the final covariance (n, n)."""
    f64 = jnp.float64
    n = n_states(model)
    sig0 = jnp.concatenate([noise.phi0_sigma_rad, noise.dv0_sigma_m_per_s,
                            noise.gyro_bias0_sigma_rad_per_s, noise.accel_bias0_sigma_m_per_s2,
                            jnp.asarray(prior_sigma, f64).reshape(n - 12)])
    P0 = jnp.diag(sig0**2)
    qdiag = jnp.concatenate([noise.process_density(), jnp.zeros(n - 12, f64)])
    eye6 = jnp.eye(6, dtype=f64)
    lower = jnp.concatenate([jnp.zeros((n - 6, 6), f64), jnp.eye(n - 6, dtype=f64)], axis=1)

    def step(P, inp):
        C, wb, fb, fn, T = inp
        dt = T / m

        def sample(c, s):
            A, B = c
            F11, F12 = error_rows(model, s[0], s[3], w_ie, s[1], s[2])
            a = F11 * dt
            Ai = eye6 + a + 0.5 * (a @ a)
            Bi = F12 * dt + 0.5 * (a @ (F12 * dt))
            return (Ai @ A, Ai @ B + Bi), None

        (A, B), _ = jax.lax.scan(sample, (eye6, jnp.zeros((6, n - 6), f64)), (C, wb, fb, fn))
        Phi = jnp.concatenate([jnp.concatenate([A, B], axis=1), lower], axis=0)
        half_q = jnp.diag(0.5 * T * qdiag)
        P = Phi @ (P + half_q) @ Phi.T + half_q
        S = P[3:6, 3:6] + jnp.eye(3, dtype=f64) * noise.vel_meas_var(T)
        S = 0.5 * (S + S.T)
        PHt = P[:, 3:6]
        K = jnp.linalg.solve(S, PHt.T).T
        KP = K @ P[3:6, :]
        P = P - KP - KP.T + K @ S @ K.T
        return 0.5 * (P + P.T), None

    P, _ = jax.lax.scan(step, P0, traj)
    return P


_recursion_jit = eqx.filter_jit(_recursion)


def _counts(layout: SchemeLayout, params: SchemeParams, grid, kf_rate_hz: float):
    """Static KF-step counts of every piece, and the samples per step."""
    if grid == "kf" or (isinstance(grid, tuple) and len(grid) == 1):
        T = 1.0 / kf_rate_hz
        out = []
        durations = [("initial_dwell_s", params.initial_dwell_s)]
        for i in range(layout.n_steps):
            durations += [(f"steps[{i}].turn_s", params.turn_s[i]),
                          (f"steps[{i}].dwell_s", params.dwell_s[i])]
        for where, v in durations:
            x = float(np.asarray(v)) / T
            k = int(round(x))
            if abs(x - k) > 1e-6 * max(1.0, x):
                raise ConfigError(f"{where} = {float(np.asarray(v))} s is not a whole number of "
                                  f"KF steps of {T} s (grid 'kf'); round it or use a design grid")
            if k == 0 and "turn_s" in where:
                raise ConfigError(f"{where}: a turn needs at least one KF step")
            out.append(k)
        return tuple(out)
    nd, nt, _ = grid
    return tuple([nd] + [nt, nd] * layout.n_steps)


def _grid(grid, kf_rate_hz, imu_rate_hz):
    if grid == "kf":
        d = imu_rate_hz / kf_rate_hz
        if abs(d - round(d)) > 1e-9 or round(d) < 1:
            raise ConfigError(f"imu_rate_hz {imu_rate_hz} must be a whole multiple of kf_rate_hz "
                              f"{kf_rate_hz}")
        return "kf", int(round(d))
    try:
        nd, nt, m = (int(v) for v in grid)
    except (TypeError, ValueError):
        raise ConfigError(f"grid: expected 'kf' or (steps_per_dwell, steps_per_turn, "
                          f"samples_per_step), got {grid!r}") from None
    if min(nd, nt, m) < 1:
        raise ConfigError(f"grid: every count must be >= 1, got {grid!r}")
    return (nd, nt, m), m


def predicted_covariance_params(layout: SchemeLayout, params: SchemeParams, model: str,
                                noise: KalmanNoise, prior_sigma, *, grid=DESIGN_GRID,
                                kf_rate_hz: float = 10.0, imu_rate_hz: float | None = None,
                                latitude_deg: float = PSINS_SITE[0],
                                height_m: float = PSINS_SITE[2]):
    """:func:`predicted_covariance` as a pure function of ``params`` (:class:`SchemeParams`;
    differentiable, jit-able with ``layout``, ``model``, ``grid`` static).  ``prior_sigma``
    (n - 12,) the new states' prior 1-sigma, dimensionless
    (:meth:`~kfjax.filter.systematic.SystematicPrior.state_sigma`).  Returns ``P`` (n, n), SI."""
    _check_model(model)
    g, m = _grid(grid, kf_rate_hz, imu_rate_hz or kf_rate_hz)
    lat = jnp.asarray(float(latitude_deg) * DEG, jnp.float64)
    h = jnp.asarray(float(height_m), jnp.float64)
    w_ie, f_n = earth.earth_rate_n(lat), -earth.gravity_n(lat, h)
    if g == "kf":
        traj = _trajectory_np(layout, params, _counts(layout, params, g, kf_rate_hz), m, w_ie,
                              f_n)
    else:
        traj = _trajectory(layout, params, g, w_ie, f_n)
    return _recursion_jit(model, traj, noise, jnp.asarray(prior_sigma, jnp.float64), w_ie, f_n,
                          m)


def default_noise() -> KalmanNoise:
    """The design's default noise: the systematic benchmark's IMU (ARW 1e-3 deg/sqrt(h), VRW
    10 micro-g/sqrt(Hz)), the zero-velocity measurement 0.01 m/s at 100 Hz, the attitude,
    velocity and bias priors of :meth:`KalmanNoise.from_human`."""
    return KalmanNoise.from_human(arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=10.0)


def predicted_covariance(scheme: RotationScheme | str, model: str = "full",
                         noise: KalmanNoise | None = None, prior: SystematicPrior | None = None,
                         *, grid="kf", kf_rate_hz: float = 10.0, imu_rate_hz: float | None = None,
                         latitude_deg: float = PSINS_SITE[0],
                         height_m: float = PSINS_SITE[2]) -> jax.Array:
    """The systematic-calibration KF's final covariance (n, n) on ``scheme``'s nominal trajectory
    (module docstring): ``model`` (``accel``, ``full``, ``full30``), ``noise``
    (:class:`~kfjax.filter.kalman.KalmanNoise`, default :func:`default_noise`), ``prior``
    (:class:`~kfjax.filter.systematic.SystematicPrior`), ``grid`` (``"kf"``: the filter's steps of
    ``1 / kf_rate_hz`` s with ``imu_rate_hz / kf_rate_hz`` samples each, ``imu_rate_hz`` default
    ``kf_rate_hz``; or ``(steps_per_dwell, steps_per_turn, samples_per_step)``), the site (deg,
    m; default PSINS'). SI units, states :func:`~kfjax.filter.systematic.state_names` ``(model)``.
    """
    from kfjax.sim import scheme as builtin

    sch = builtin(scheme) if isinstance(scheme, str) else scheme
    _check_model(model)
    noise = default_noise() if noise is None else noise
    prior = SystematicPrior() if prior is None else prior
    layout, params = scheme_params(sch)
    with jax.enable_x64(True):
        return predicted_covariance_params(
            layout, params, model, noise, jnp.asarray(prior.state_sigma(model)), grid=grid,
            kf_rate_hz=kf_rate_hz, imu_rate_hz=imu_rate_hz, latitude_deg=latitude_deg,
            height_m=height_m)


def predicted_sigma(scheme, model: str = "full", noise=None, prior=None, **kw) -> dict:
    """``{state name: 1-sigma}`` of :func:`predicted_covariance` in human units: deg (phi), m/s,
    deg/h, micro-g, ppm (scale factors), arcsec (misalignments)."""
    from kfjax.core.units import ARCSEC, DEG_PER_H, UG

    P = np.asarray(predicted_covariance(scheme, model, noise, prior, **kw))
    return _human_sigma(np.sqrt(np.abs(np.diag(P))), model, DEG_PER_H, UG, ARCSEC)


def _human_sigma(sig, model, DEG_PER_H, UG, ARCSEC):
    out = {}
    for k, (nm, s) in enumerate(zip(state_names(model), sig, strict=True)):
        unit = (DEG if k < 3 else 1.0 if k < 6 else DEG_PER_H if k < 9 else UG if k < 12
                else 1e-6 if "scale" in nm else ARCSEC)
        out[nm] = float(s / unit)
    return out


# --------------------------------------------------------------------------------------------
# the design


class _Bounds(eqx.Module):
    budget_s: float = eqx.field(static=True)
    min_dwell_s: float = eqx.field(static=True)
    min_initial_dwell_s: float = eqx.field(static=True)
    min_turn_s: float = eqx.field(static=True)
    max_rate: float = eqx.field(static=True)
    design_angles: bool = eqx.field(static=True)


def design_params(u: dict, fixed_angles, b: _Bounds) -> SchemeParams:
    """The scheme of the unconstrained design variables ``u`` (``"angle"`` (S,) rad, ``"share"``
    (S + 1,)): every turn at the largest rate (``max(2 |A| / max_rate, min_turn_s)``), the time
    left of the budget shared among the dwells by a softmax of ``share`` above their minimum."""
    ang = u["angle"] if b.design_angles else fixed_angles
    turn = jnp.maximum(2.0 * jnp.abs(ang) / b.max_rate, b.min_turn_s)
    mins = jnp.concatenate([jnp.array([b.min_initial_dwell_s]),
                            jnp.full(ang.shape, b.min_dwell_s)])
    free = b.budget_s - jnp.sum(turn) - jnp.sum(mins)
    dw = mins + jnp.maximum(free, 0.0) * jax.nn.softmax(u["share"])
    return SchemeParams(initial_dwell_s=dw[0], angle_rad=ang, turn_s=turn, dwell_s=dw[1:])


def design_cost(params: SchemeParams, layout: SchemeLayout, model: str, noise: KalmanNoise,
                prior_sigma, target_sigma=None, *, sharpness: float = 20.0, grid=DESIGN_GRID,
                kf_rate_hz: float = 10.0, latitude_deg: float = PSINS_SITE[0],
                height_m: float = PSINS_SITE[2]):
    """The design cost (scalar, differentiable in ``params``) of the scale-factor and
    misalignment states: with ``target_sigma`` (n - 12,) dimensionless, the smooth maximum over
    them of ``log(sigma_i / target_i)`` (``logsumexp(sharpness * log r) / sharpness``: below 0
    when every component beats its target); without, ``mean(sigma_i^2 / prior_i^2)``."""
    P = predicted_covariance_params(layout, params, model, noise, prior_sigma, grid=grid,
                                    kf_rate_hz=kf_rate_hz, latitude_deg=latitude_deg,
                                    height_m=height_m)
    var = jnp.diagonal(P)[12:]
    if target_sigma is None:
        return jnp.mean(var / jnp.asarray(prior_sigma) ** 2)
    logr = 0.5 * jnp.log(var) - jnp.log(jnp.asarray(target_sigma))
    return jax.scipy.special.logsumexp(sharpness * logr) / sharpness


@dataclasses.dataclass(frozen=True)
class DesignResult:
    """Output of :func:`design_scheme`: ``scheme`` (the designed :class:`~kfjax.sim.RotationScheme`,
    durations rounded up to ``round_s``), ``params`` (its unrounded :class:`SchemeParams`),
    ``start`` (the starting scheme), ``budget_s``, ``cost_history`` (per iteration, of the last
    round), ``target_sigma`` (n - 12,) or None, ``predicted_sigma`` (n,) of the designed scheme on
    the ``"kf"`` grid (SI), ``ratio`` (n - 12,) its scale/misalignment sigma over the target (or
    the prior), ``steps`` (iterations run, all rounds), ``wall_s``."""

    scheme: RotationScheme
    params: SchemeParams
    start: RotationScheme
    budget_s: float
    cost_history: np.ndarray
    target_sigma: np.ndarray | None
    predicted_sigma: np.ndarray
    ratio: np.ndarray
    steps: int
    wall_s: float


def design_scheme(start: RotationScheme | str, model: str = "full",
                  noise: KalmanNoise | None = None, prior: SystematicPrior | None = None, *,
                  budget_s: float | None = None, target_sigma=None,
                  target_scheme: RotationScheme | str | None = None,
                  target_fraction: float = 1.0, design_angles: bool = True,
                  max_rate_deg_s: float = MAX_RATE_DEG_S, min_dwell_s: float = 2.0,
                  min_turn_s: float = 1.0, steps: int = 150, learning_rate: float = 0.05,
                  refine: int = 1, sharpness: float = 20.0, grid=DESIGN_GRID,
                  kf_rate_hz: float = 10.0, latitude_deg: float = PSINS_SITE[0],
                  height_m: float = PSINS_SITE[2], round_s: float = 0.1,
                  name: str | None = None) -> DesignResult:
    """Design a scheme by gradient from ``start``: its axes, frames and number of positions kept,
    its total duration ``budget_s`` (s, default the start's), every turn at the largest rate
    (``max_rate_deg_s`` peak; at least ``min_turn_s``), the turn angles (with ``design_angles``)
    and the dwells' shares of the time left (each at least ``min_dwell_s``, the first at least
    ``max(min_dwell_s, 10 s)``) chosen to minimise :func:`design_cost` against ``target_sigma``
    (n - 12,) dimensionless, or the ``"kf"``-grid predicted sigma of ``target_scheme`` (e.g.
    ``"nineteen-position"``) times ``target_fraction`` (a margin), or with neither the
    normalised posterior variances.

    ``optax.adam(learning_rate)`` for ``steps`` iterations of the exact gradient on the design
    ``grid``; then ``refine`` rounds that evaluate the rounded scheme on the filter's ``"kf"``
    grid, scale the target by the design grid's error there (``sigma_grid / sigma_kf`` per
    component) and continue.  Returns :class:`DesignResult` (the best iterate of the last round,
    durations rounded up to ``round_s`` s)."""
    import time

    import optax

    from kfjax.sim import scheme as builtin

    t0 = time.perf_counter()
    start_s = builtin(start) if isinstance(start, str) else start
    _check_model(model)
    if not (isinstance(steps, int) and steps >= 0 and isinstance(refine, int) and refine >= 0):
        raise ConfigError(f"steps and refine must be ints >= 0, got {steps!r}, {refine!r}")
    for nm, v in (("max_rate_deg_s", max_rate_deg_s), ("learning_rate", learning_rate),
                  ("min_dwell_s", min_dwell_s), ("sharpness", sharpness),
                  ("target_fraction", target_fraction)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{nm} must be > 0, got {v!r}")
    noise = default_noise() if noise is None else noise
    prior = SystematicPrior() if prior is None else prior
    g, _ = _grid(grid, kf_rate_hz, kf_rate_hz)
    if g == "kf":
        raise ConfigError("design_scheme needs a design grid (steps_per_dwell, steps_per_turn, "
                          "samples_per_step): on the 'kf' grid the step counts change with the "
                          "durations")
    kw = dict(kf_rate_hz=kf_rate_hz, latitude_deg=latitude_deg, height_m=height_m)
    with jax.enable_x64(True):
        psig = jnp.asarray(prior.state_sigma(model))
        if target_sigma is None and target_scheme is not None:
            P = predicted_covariance(target_scheme, model, noise, prior, grid="kf", **kw)
            target_sigma = np.sqrt(np.diag(np.asarray(P)))[12:] * target_fraction
        tgt = None if target_sigma is None else np.asarray(target_sigma, np.float64)
        if tgt is not None and tgt.shape != psig.shape:
            raise ConfigError(f"target_sigma: expected {psig.shape[0]} values, got {tgt.shape}")
        layout, p0 = scheme_params(start_s)
        budget = float(start_s.duration_s) if budget_s is None else float(budget_s)
        b = _Bounds(budget_s=budget, min_dwell_s=float(min_dwell_s),
                    min_initial_dwell_s=float(max(min_dwell_s, 10.0)),
                    min_turn_s=float(min_turn_s), max_rate=float(max_rate_deg_s) * DEG,
                    design_angles=bool(design_angles))
        fixed = p0.angle_rad
        tmin = np.maximum(2 * np.abs(np.asarray(fixed)) / b.max_rate, b.min_turn_s)
        need = float(np.sum(tmin)) + b.min_initial_dwell_s + b.min_dwell_s * layout.n_steps
        if budget <= need:
            raise ConfigError(f"budget_s {budget} s is shorter than the start's turns at "
                              f"{max_rate_deg_s} deg/s and the minimum dwells ({need:.1f} s)")
        d0 = np.concatenate([[float(p0.initial_dwell_s)], np.asarray(p0.dwell_s)])
        mins = np.r_[b.min_initial_dwell_s, np.full(layout.n_steps, b.min_dwell_s)]
        u = {"angle": jnp.asarray(fixed), "share": jnp.asarray(np.log(np.maximum(d0 - mins, 0.0)
                                                                      + 1e-3))}

        def ratio_of(P, target):
            s = np.sqrt(np.diag(np.asarray(P)))[12:]
            return s / (np.asarray(psig) if target is None else target)

        opt = optax.adam(learning_rate)
        total = 0
        work_tgt = tgt
        for rnd in range(refine + 1):
            t_j = None if work_tgt is None else jnp.asarray(work_tgt)
            vg = _value_and_grad(u, fixed, layout.C0, layout.axes, layout.frames, b, model, noise,
                                 psig, t_j, sharpness, g, kf_rate_hz, latitude_deg, height_m)
            state = opt.init(u)
            hist, best = [], (np.inf, u)
            for it in range(steps + 1):
                c, gr = vg(u)
                c = float(c)
                hist.append(c)
                if c < best[0]:
                    best = (c, u)
                if it == steps:
                    break
                upd, state = opt.update(gr, state, u)
                u = optax.apply_updates(u, upd)
            total += steps
            u = best[1]
            params = jax.tree_util.tree_map(np.asarray, design_params(u, fixed, b))
            designed = to_scheme(layout, params, name=name or f"{start_s.name}-designed",
                                 round_s=round_s, description=(
                                     f"Designed by kfjax.filter.scheme_design.design_scheme from "
                                     f"{start_s.name} (model {model}, {budget:.0f} s: dwells"
                                     f"{' and turn angles' if design_angles else ''} by "
                                     f"gradient, turns at {max_rate_deg_s:g} deg/s peak)"))
            P_kf = predicted_covariance(designed, model, noise, prior, grid="kf", **kw)
            if rnd < refine and tgt is not None:
                lay_d, par_d = scheme_params(designed)
                P_g = predicted_covariance_params(lay_d, par_d, model, noise, psig, grid=g, **kw)
                s_g = np.sqrt(np.diag(np.asarray(P_g)))[12:]
                s_k = np.sqrt(np.diag(np.asarray(P_kf)))[12:]
                work_tgt = work_tgt * s_g / s_k
    return DesignResult(scheme=designed, params=params, start=start_s, budget_s=budget,
                        cost_history=np.asarray(hist), target_sigma=tgt,
                        predicted_sigma=np.sqrt(np.diag(np.asarray(P_kf))),
                        ratio=ratio_of(P_kf, tgt), steps=total,
                        wall_s=time.perf_counter() - t0)


def _free_cost(u, fixed, C0, axes, frames, b, model, noise, psig, tgt, sharpness, grid,
               kf_rate_hz, latitude_deg, height_m):
    layout = SchemeLayout("", C0, axes, frames)
    return design_cost(design_params(u, fixed, b), layout, model, noise, psig, tgt,
                       sharpness=sharpness, grid=grid, kf_rate_hz=kf_rate_hz,
                       latitude_deg=latitude_deg, height_m=height_m)


_free_value_and_grad = eqx.filter_jit(eqx.filter_value_and_grad(_free_cost))


def _value_and_grad(u, fixed, C0, axes, frames, b, model, noise, psig, tgt, sharpness, grid,
                    kf_rate_hz, latitude_deg, height_m):
    """``u -> (cost, d cost / d u)`` of :func:`design_cost` on the design variables (one
    compiled function for every call with the same structure)."""
    C0 = jnp.asarray(C0, jnp.float64)
    axes = jnp.asarray(axes, jnp.float64)
    return lambda u: _free_value_and_grad(u, fixed, C0, axes, frames, b, model, noise, psig,
                                          tgt, sharpness, grid, kf_rate_hz, latitude_deg,
                                          height_m)
