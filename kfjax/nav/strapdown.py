"""Strapdown inertial navigation in ``jax.lax.scan`` (ENU navigation frame, RFU body frame).

The mechanisation (Savage, *Strapdown Analytics*, ch. 7):

* **Increments**: one sample at a time with the two-sample (current + previous sample) coning and
  sculling terms, ``phi = dtheta + dtheta_prev x dtheta / 12`` and
  ``dv_sf = dv + 1/2 dtheta x dv + 1/6 dtheta x (dtheta x dv) + (dtheta_prev x dv + dv_prev x
  dtheta) / 12``; a navigation step of ``N = decimation`` samples uses the samples preintegrated
  exactly (the same per-sample terms composed in the body frame, :mod:`kfjax.nav.preintegrate`), so
  decimation changes the step rate, not the mechanisation, also while the body turns.  Rate input
  is turned into increments by ``rate * dt``.
* **Attitude**: ``C_bn <- exp(-[zeta x]) C_bn exp([phi x])`` with ``zeta = w_in^n T`` (Earth plus
  transport rate over the interval), Rodrigues' exponential with a grad-safe small-angle branch,
  one orthonormalisation step per update.  ``attitude_update="first-order"`` is the paper's
  ``C_bn <- C_bn (I + [(phi - C_bn^T zeta) x])`` (Algorithm 2, line 2), not orthonormalised.
* **Velocity**: ``v <- v + (I - [zeta x] / 2 + [zeta x]^2 / 12) C_bn dv_sf + (g^n - (2 w_ie^n +
  w_en^n) x v_half) T``, with WGS-84 normal gravity at the current latitude and height; the
  transport rate ``w_en`` (in ``zeta`` too) and the Coriolis term at the mid-step velocity
  ``v_half``, predicted from the start.  The ``[zeta x]^2 / 12`` term makes the rotation of the
  navigation frame over the step exact for a constant specific force in that frame (static, or
  turning in place): without it a step of ``T`` leaves ``[zeta x]^2 f^n T / 12`` per step, which a
  decimated static navigation shows (100 Hz data in 1 s steps: 5.9e-7 m/s after 300 s, against
  1e-14 with it; at the sample rate it is below rounding).
* **Position**: trapezoidal ``lat += T v_N / (R_M + h)``, ``lon += T v_E / ((R_N + h) cos lat)``.
* **Vertical channel**: pure-inertial height diverges (the 1 / (2 g / R) instability), so by default
  it is *held*: ``v_U`` is set to 0 and ``h`` kept at its initial value after every update
  (``vertical_channel="hold"``).  ``"free"`` integrates ``h`` from ``v_U`` (for short moving runs).

Everything is a pure function of arrays: ``jax.jit``, ``jax.grad``/``jax.jacfwd`` (with respect to
the bias compensation and the initial state) and ``jax.vmap`` over batches all apply.  Long scans
use nested ``sqrt(T)`` checkpointing (:mod:`kfjax.core.scan`) so reverse-mode memory stays bounded.
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError, PrecisionError
from kfjax.core.rotation import dcm_first_order, rodrigues, rotvec_from_dcm, small_matmul
from kfjax.core.scan import checkpointed_scan
from kfjax.nav.preintegrate import cross, increments_at, preintegrate, two_sample_terms

_mm = _mm3 = small_matmul
_rodrigues = rodrigues


class NavState(eqx.Module):
    """Navigation state: attitude ``C_bn`` (3x3), ENU velocity (m/s), position, height (m).

    Position is carried as a reference point ``(lat0_rad, lon0_rad)`` (fixed) plus the offsets
    ``dlat_rad``/``dlon_rad`` from it: at 200 Hz a static navigation moves the position by far less
    than one float64 ulp of an absolute latitude per step (~1e-16 rad = 0.7 nm), so accumulating on
    the absolute value would silently drop the drift.  :attr:`lat_rad`/:attr:`lon_rad` give the
    absolute values.
    """

    C_bn: jax.Array
    vel_enu_m_per_s: jax.Array
    lat0_rad: jax.Array
    lon0_rad: jax.Array
    dlat_rad: jax.Array
    dlon_rad: jax.Array
    height_m: jax.Array

    @property
    def lat_rad(self):
        return self.lat0_rad + self.dlat_rad

    @property
    def lon_rad(self):
        return self.lon0_rad + self.dlon_rad

    def offset_en_m(self):
        """Horizontal offset ``[east, north]`` (m) from the reference point (local radii at lat0)."""
        r_m, r_n = earth.radii(self.lat0_rad)
        east = self.dlon_rad * (r_n + self.height_m) * jnp.cos(self.lat0_rad)
        north = self.dlat_rad * (r_m + self.height_m)
        return jnp.stack([east, north])


class StrapdownConfig(eqx.Module):
    """Options of the mechanisation (all static: changing one recompiles).

    - ``attitude_update``: ``"exact"`` (rotation-vector exponential, default) or ``"first-order"``
      (the paper's ``I + T w x``).
    - ``coning_sculling``: two-sample coning/sculling and the velocity rotation term (default True);
      False uses the plain sums of the increments (the paper's rectangular rule).
    - ``vertical_channel``: ``"hold"`` (default; ``v_U = 0``, ``h`` fixed) or ``"free"``.
    - ``decimation``: IMU samples summed into one navigation update (default 1 = full rate).
    - ``checkpoint``: ``"auto"``, an int chunk length, or None (see :func:`checkpointed_scan`).
    - ``unroll``: scan unroll (keep <= 4 on the CPU).
    - ``record_attitude``: also return ``C_bn`` after every update in the history (memory: 72
      bytes per update).
    """

    attitude_update: Literal["exact", "first-order"] = eqx.field(static=True, default="exact")
    coning_sculling: bool = eqx.field(static=True, default=True)
    vertical_channel: Literal["hold", "free"] = eqx.field(static=True, default="hold")
    decimation: int = eqx.field(static=True, default=1)
    checkpoint: int | str | None = eqx.field(static=True, default="auto")
    unroll: int = eqx.field(static=True, default=1)
    record_attitude: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        if self.attitude_update not in ("exact", "first-order"):
            raise ConfigError(
                f"attitude_update must be 'exact' or 'first-order', got {self.attitude_update!r}"
            )
        if self.vertical_channel not in ("hold", "free"):
            raise ConfigError(
                f"vertical_channel must be 'hold' or 'free', got {self.vertical_channel!r}"
            )
        if not (isinstance(self.decimation, int) and self.decimation >= 1):
            raise ConfigError(f"decimation must be a positive int, got {self.decimation!r}")


class NavHistory(eqx.Module):
    """Per-update outputs: ``t_s`` (time since start, s), horizontal position offset from the start
    ``pos_en_m`` ([east, north], m), ``vel_enu_m_per_s``, and ``C_bn`` (only with
    ``record_attitude``, else None)."""

    t_s: jax.Array
    pos_en_m: jax.Array
    vel_enu_m_per_s: jax.Array
    C_bn: jax.Array | None = None


def require_float64(*arrays, what: str = "navigation input") -> None:
    """Raise :class:`PrecisionError` unless every array is float64 (kfjax never navigates in f32)."""
    if not jax.config.jax_enable_x64:
        raise PrecisionError(
            f"{what}: kfjax navigates in float64 but jax_enable_x64 is off; call "
            "jax.config.update('jax_enable_x64', True) before creating arrays"
        )
    for a in arrays:
        dt = getattr(a, "dtype", None)
        if dt is not None and jnp.issubdtype(dt, jnp.floating) and dt != jnp.float64:
            raise PrecisionError(
                f"{what}: got {dt} arrays; kfjax navigates in float64 (float32 rounding alone "
                "rivals a 0.01 deg/h gyro bias over an hour): pass float64 arrays"
            )


def static_state(C_bn, lat_rad, lon_rad, height_m, vel_enu_m_per_s=None) -> NavState:
    """A :class:`NavState` at rest (or with the given velocity) at a site."""
    C_bn = jnp.asarray(C_bn, dtype=jnp.float64)
    vel = jnp.zeros(3) if vel_enu_m_per_s is None else jnp.asarray(vel_enu_m_per_s, jnp.float64)
    zero = jnp.zeros((), jnp.float64)
    return NavState(
        C_bn=C_bn,
        vel_enu_m_per_s=vel,
        lat0_rad=jnp.asarray(lat_rad, jnp.float64),
        lon0_rad=jnp.asarray(lon_rad, jnp.float64),
        dlat_rad=zero,
        dlon_rad=zero,
        height_m=jnp.asarray(height_m, jnp.float64),
    )


def accumulate_increments(dtheta, dv, prev_dtheta, prev_dv, coning_sculling: bool = True):
    """One sample's increments (shape (1, 3)) with the two-sample coning and sculling terms
    (:func:`kfjax.nav.preintegrate.two_sample_terms`; ``prev_*``: the sample before it).

    **Returns:** ``(phi, dv_sf)``: the body rotation vector (rad) and the rotation- and
    sculling-compensated velocity increment in the body frame at the start of the sample (m/s).
    Steps of several samples are preintegrated instead (:func:`kfjax.nav.preintegrate.preintegrate`).
    """
    if dtheta.shape[0] != 1:
        raise ConfigError(f"accumulate_increments takes one sample, got {dtheta.shape[0]}; "
                          "preintegrate steps of several samples (kfjax.nav.preintegrate)")
    return two_sample_terms(dtheta[0], dv[0], prev_dtheta, prev_dv, coning_sculling)


def _site_terms(lat, h):
    """``(sin L, cos L, R_M, R_N, gamma)`` at latitude ``lat`` and height ``h`` from one sine and
    one cosine (the formulas of :mod:`kfjax.core.earth`)."""
    sl, cl = jnp.sin(lat), jnp.cos(lat)
    s2 = sl * sl
    w = 1.0 - earth.E2 * s2
    sw = jnp.sqrt(w)
    r_n = earth.A_M / sw
    r_m = earth.A_M * (1.0 - earth.E2) / (w * sw)
    g0 = earth.GAMMA_E_M_PER_S2 * (1.0 + earth.SOMIGLIANA_K * s2) / sw
    gamma = g0 * (1.0 - 2.0 / earth.A_M * (1.0 + earth.FLATTENING + earth._M_RATIO
                                           - 2.0 * earth.FLATTENING * s2) * h
                  + 3.0 * h**2 / earth.A_M**2)
    return sl, cl, r_m, r_n, gamma


def strapdown_update(state: NavState, phi, dv_sf, interval_s, config: StrapdownConfig,
                     body_rotation=None) -> NavState:
    """One navigation update over ``interval_s`` from the accumulated ``phi`` (rad) and
    ``dv_sf`` (m/s, body frame at the start of the interval); see the module docstring for the
    equations.  ``body_rotation`` (3, 3), when given, is the body rotation over the interval as a
    DCM (a preintegrated step, :mod:`kfjax.nav.preintegrate`) and ``phi`` may be None.

    Written for few operations per scan step (a step costs about its kernel count): the site
    terms from one sine/cosine, the 3x3 products as fused elementwise sums, Rodrigues without a
    matrix product.  Equal to the landed
    version (``strapdown_update_ref`` of the tests' yardstick, ``tests/_landed.py``) up to
    rounding (reassociated sums)."""
    T = interval_s
    C, v = state.C_bn, state.vel_enu_m_per_s
    lat, h = state.lat_rad, state.height_m
    sl, cl, r_m, r_n, gamma = _site_terms(lat, h)
    zero = jnp.zeros_like(lat)
    w_ie = jnp.stack([zero, earth.OMEGA_IE_RAD_PER_S * cl, earth.OMEGA_IE_RAD_PER_S * sl])

    def transport(u):
        return jnp.stack([-u[1] / (r_m + h), u[0] / (r_n + h), u[0] * (sl / cl) / (r_n + h)])

    # velocity; the transport rate and Coriolis at the step's mid-point velocity (predicted from
    # the start's): at the start's alone they leave T/2 dv/R of attitude per velocity change dv,
    # the same at every step of an acceleration (a 15 m/s drive at 10 Hz: 1.2e-7 rad, 0.1 m)
    w_en0 = transport(v)
    dv_n = _mm3(C, dv_sf)
    if config.coning_sculling:
        # the navigation frame's rotation over the step, to second order (exact for a constant
        # f^n: (I - Z/2 + Z^2/12) inverts (exp(Z) - I) / Z, Z = [zeta x])
        z0 = (w_ie + w_en0) * T
        z_dv = cross(z0, dv_n)
        dv_n = dv_n - 0.5 * z_dv + cross(z0, z_dv) / 12.0
    g_n = jnp.stack([zero, zero, -gamma])
    v_pred = v + dv_n + (g_n - cross(2.0 * w_ie + w_en0, v)) * T
    if config.vertical_channel == "hold":
        v_pred = v_pred.at[2].set(0.0)
    v_half = 0.5 * (v + v_pred)
    w_en = transport(v_half)
    zeta = (w_ie + w_en) * T
    v_new = v + dv_n + (g_n - cross(2.0 * w_ie + w_en, v_half)) * T
    if config.vertical_channel == "hold":
        v_new = v_new.at[2].set(0.0)

    # attitude
    if config.attitude_update == "exact":
        rot = _rodrigues(phi) if body_rotation is None else body_rotation
        C_new = _mm3(_mm3(_rodrigues(-zeta), C), rot)
        C_new = 0.5 * _mm3(C_new, 3.0 * jnp.eye(3, dtype=C.dtype) - _mm3(C_new.T, C_new))
    else:
        if body_rotation is not None:
            phi = rotvec_from_dcm(body_rotation)
        C_new = C @ dcm_first_order(phi - C.T @ zeta)

    # position (trapezoidal)
    v_mid = 0.5 * (v + v_new)
    dlat = T * v_mid[1] / (r_m + h)
    lat_mid = lat + 0.5 * dlat
    s_mid = jnp.sin(lat_mid)
    r_n_mid = earth.A_M / jnp.sqrt(1.0 - earth.E2 * s_mid * s_mid)
    dlon = T * v_mid[0] / ((r_n_mid + h) * jnp.cos(lat_mid))
    h_new = h if config.vertical_channel == "hold" else h + T * v_mid[2]
    return NavState(
        C_new, v_new, state.lat0_rad, state.lon0_rad,
        state.dlat_rad + dlat, state.dlon_rad + dlon, h_new,
    )


def _check_inputs(dtheta, dv, decimation):
    dtheta = jnp.asarray(dtheta)
    dv = jnp.asarray(dv)
    require_float64(dtheta, dv)
    if dtheta.ndim != 2 or dtheta.shape[-1] != 3 or dtheta.shape != dv.shape:
        raise ConfigError(
            f"increments must both have shape (N, 3), got {dtheta.shape} and {dv.shape}"
        )
    n = dtheta.shape[0] // decimation
    if n < 1:
        raise ConfigError(
            f"{dtheta.shape[0]} samples are fewer than one navigation update of {decimation}"
        )
    return dtheta, dv, n


def navigate(
    dtheta_rad,
    dv_m_per_s,
    dt_s: float,
    initial: NavState,
    gyro_bias_rad_per_s=None,
    accel_bias_m_per_s2=None,
    config: StrapdownConfig = StrapdownConfig(),
    prev_increments=None,
) -> tuple[NavState, NavHistory]:
    """Pure-inertial navigation over a log of increments.

    **Arguments:**

    - ``dtheta_rad``, ``dv_m_per_s``: per-sample angle and velocity increments, shape (N, 3), body
      axes RFU, float64.  ``N`` is trimmed to a multiple of ``config.decimation``.
    - ``dt_s``: the IMU sample interval (s).
    - ``initial``: the :class:`NavState` at the start of the first sample.
    - ``gyro_bias_rad_per_s``, ``accel_bias_m_per_s2``: bias compensation (shape (3,), body axes),
      subtracted from every sample as ``b * dt``; differentiable.
    - ``config``: :class:`StrapdownConfig`.
    - ``prev_increments``: ``(dtheta, dv)`` of the sample before the first (for coning/sculling);
      default: the first sample itself.

    **Returns:** ``(final_state, history)`` where ``history`` has one row per navigation update
    (``N / decimation`` rows) -- see :class:`NavHistory`.
    """
    dtheta, dv, n = _check_inputs(dtheta_rad, dv_m_per_s, config.decimation)
    d = config.decimation
    zeros = jnp.zeros(3)
    bg = zeros if gyro_bias_rad_per_s is None else jnp.asarray(gyro_bias_rad_per_s)
    ba = zeros if accel_bias_m_per_s2 is None else jnp.asarray(accel_bias_m_per_s2)
    T = dt_s * d
    start_en = initial.offset_en_m()

    def output(new):
        pos = new.offset_en_m() - start_en
        return (pos, new.vel_enu_m_per_s, new.C_bn if config.record_attitude else None)

    if d > 1:
        # several samples a step: preintegrated exactly (kfjax.nav.preintegrate), the bias applied
        # through the increments' Jacobians
        pre = preintegrate(dtheta[: n * d], dv[: n * d], dt_s, d, prev_increments,
                           config.coning_sculling)
        bias = jnp.concatenate([bg, ba])

        def step(state, pre_k):
            rot, dv_sf = increments_at(pre_k, bias)
            new = strapdown_update(state, None, dv_sf, T, config, body_rotation=rot)
            return new, output(new)

        final, (pos, vel, att) = checkpointed_scan(
            step, initial, pre, chunk=config.checkpoint, unroll=config.unroll
        )
    else:
        dtheta = dtheta[:n] - bg * dt_s
        dv = dv[:n] - ba * dt_s
        if prev_increments is None:
            prev = (dtheta[0], dv[0])
        else:
            prev = (jnp.asarray(prev_increments[0]) - bg * dt_s,
                    jnp.asarray(prev_increments[1]) - ba * dt_s)

        def step(carry, sample):
            state, (pa, pv) = carry
            th, dvk = sample
            phi, dv_sf = accumulate_increments(th[None], dvk[None], pa, pv,
                                               config.coning_sculling)
            new = strapdown_update(state, phi, dv_sf, T, config)
            return (new, (th, dvk)), output(new)

        (final, _), (pos, vel, att) = checkpointed_scan(
            step, (initial, prev), (dtheta, dv), chunk=config.checkpoint, unroll=config.unroll
        )
    t = T * jnp.arange(1, n + 1, dtype=jnp.float64)
    return final, NavHistory(t_s=t, pos_en_m=pos, vel_enu_m_per_s=vel, C_bn=att)


def history_lat_lon(initial: NavState, history: NavHistory):
    """Absolute ``(lat_rad, lon_rad)`` per update, undoing :meth:`NavState.offset_en_m` exactly."""
    r_m, r_n = earth.radii(initial.lat0_rad)
    h = initial.height_m
    pos = history.pos_en_m + initial.offset_en_m()
    lat = initial.lat0_rad + pos[:, 1] / (r_m + h)
    lon = initial.lon0_rad + pos[:, 0] / ((r_n + h) * jnp.cos(initial.lat0_rad))
    return lat, lon


def horizontal_rmse_m(pos_en_m) -> jax.Array:
    """``sqrt(mean_k |r_k|^2)`` of horizontal position errors ``r_k = [east, north]`` (m)."""
    return jnp.sqrt(jnp.mean(jnp.sum(pos_en_m**2, axis=-1)))


navigate_jit = eqx.filter_jit(navigate)
