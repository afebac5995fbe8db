"""Exact multi-sample increments: the IMU samples of one filter or navigation step preintegrated
into the body rotation and velocity increment over the step, with their first-order dependence on
the bias compensation.

Why.  Summing ``N`` increments and mechanising them as one sample (or Savage's recursive coning and
sculling sums, which are first order in the rotation over the interval) is exact only while the body
does not turn: the velocity rotation term ``1/2 alpha x v`` drops ``alpha^2 / 6`` of the specific
force, and during a turn with gravity off the rotation axis that is a systematic velocity error
(a 180 deg turn about a horizontal axis at up to 18 deg/s, 10 IMU samples a step at 100 Hz: 0.0125 m/s
in the vertical, 100 times the per-sample error).  A turn about the vertical keeps gravity on the
rotation axis and hides it.

What.  For the samples ``i = 1..N`` of a step, with compensated increments
``dtheta_i = dtheta~_i - b_g dt`` and ``dv_i = dv~_i - b_a dt``, the per-sample two-sample
terms (the same as a one-sample navigation update, :func:`kfjax.nav.strapdown.accumulate_increments`)::

    phi_i  = dtheta_i + dtheta_{i-1} x dtheta_i / 12
    u_i    = dv_i + 1/2 dtheta_i x dv_i + 1/6 dtheta_i x (dtheta_i x dv_i)
                  + (dtheta_{i-1} x dv_i + dv_{i-1} x dtheta_i) / 12

(``u_i`` is ``J_l(dtheta_i) dv_i``, the integral of a constant specific force over a sample at a
constant rate, to third order, plus the two-sample sculling terms of a linearly changing rate;
without the ``1/6`` term the same turn leaves 1.25e-4 m/s at the IMU rate, with it 4e-8 m/s)

are composed in the body frame at the start of the step::

    R_i = R_{i-1} exp([phi_i x]),  R_0 = I          (body attitude at sample i relative to the start)
    dV  = sum_i R_{i-1} u_i                          (velocity increment in the start body frame)

so a step of ``N`` samples mechanises what ``N`` one-sample updates would, except for the rotation
of the navigation frame inside the step (Earth and transport rate, ``~7e-6 rad`` at 10 Hz), which the
update applies once over the step (exactly for the attitude: the two rotations act on different
sides of ``C_bn``).

The bias.  The filter changes its bias compensation at every update, so the increments cannot be
compensated once for all.  As in IMU preintegration (Lupton and Sukkarieh, IEEE T-RO 2012; Forster
et al., IEEE T-RO 2017) the increments are computed once from the raw samples at zero bias, with the
exact Jacobians of the discrete recursion (propagated with it, :func:`_compose`; the right Jacobian
of SO(3) carries a rotation-vector perturbation through each sample), and the step applies the
bias through them::

    R(b)  = R(0) exp([J_R b_g x])
    dV(b) = dV(0) + J_vg b_g + J_va b_a

``dV`` is exactly linear in ``b_a`` for a given rotation; what is left is second order in the bias
and vanishes without rotation: at most ``|b_g T|^2 |phi|`` rad a step (1000 deg/h at a 1 Hz step
during a 20 deg/s turn: ~1e-5 rad), below 1e-14 for a navigation-grade bias.  Without coning and
sculling the same composition uses the plain increments (``phi_i = dtheta_i``, ``u_i = dv_i``).

The increments depend on the data only, so under ``jax.grad`` with respect to a bias applied
through them nothing of the preintegration is stored, and under ``jax.vmap`` over such biases it
is not batched.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from kfjax.core.rotation import rodrigues, skew, small_matmul


class Preintegrated(eqx.Module):
    """The increments of ``n`` steps of ``N`` samples each (body frame at each step's start, SI).

    - ``rot``: (n, 3, 3) body attitude at the end of the step relative to its start, ``R(0)``.
    - ``dv_m_per_s``: (n, 3) velocity increment ``dV(0)`` (m/s), rotation and sculling compensated.
    - ``rot_jac_gyro_s``: (n, 3, 3) ``J_R`` (rad per rad/s): ``R(b) = R(0) exp([J_R b_g x])``.
    - ``dv_jac_gyro_m``: (n, 3, 3) ``J_vg`` (m/s per rad/s).
    - ``dv_jac_accel_s``: (n, 3, 3) ``J_va`` (m/s per m/s^2).
    """

    rot: jax.Array
    dv_m_per_s: jax.Array
    rot_jac_gyro_s: jax.Array
    dv_jac_gyro_m: jax.Array
    dv_jac_accel_s: jax.Array


def cross(a, b):
    """``a x b`` over the last axis, written out (one fused elementwise kernel, not a gather)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return jnp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def two_sample_terms(dtheta, dv, prev_dtheta, prev_dv, coning_sculling: bool = True):
    """``(phi_i, u_i)`` of compensated increments ``dtheta``/``dv`` (..., 3) given the sample
    before each, ``prev_dtheta``/``prev_dv`` (same shape); see the module docstring."""
    if not coning_sculling:
        return dtheta, dv
    phi = dtheta + cross(prev_dtheta, dtheta) / 12.0
    half = 0.5 * cross(dtheta, dv)
    u = dv + half + cross(dtheta, half) / 3.0 + (cross(prev_dtheta, dv)
                                                 + cross(prev_dv, dtheta)) / 12.0
    return phi, u


def right_jacobian(phi):
    """The right Jacobian of SO(3), ``J_r(phi) = I - (1 - cos a)/a^2 [phi x] + (a - sin a)/a^3
    [phi x]^2`` (``a = |phi|``), with ``Exp(phi + d) = Exp(phi) Exp(J_r(phi) d)`` to first order;
    ``phi`` (3,).  Series below ``a^2 = 1e-6``."""
    a2 = jnp.sum(phi * phi, axis=-1)
    small = a2 < 1e-6
    a = jnp.sqrt(jnp.where(small, 1.0, a2))
    c1 = jnp.where(small, 0.5 - a2 / 24.0 + a2**2 / 720.0, (1.0 - jnp.cos(a)) / (a * a))
    c2 = jnp.where(small, 1.0 / 6.0 - a2 / 120.0 + a2**2 / 5040.0,
                   (a - jnp.sin(a)) / (a * a * a))
    K = skew(phi)
    eye = jnp.eye(3, dtype=phi.dtype)
    return eye - c1[..., None, None] * K + c2[..., None, None] * small_matmul(K, K)


def _sample_jacobians(th, v, pth, pv, dt, coning_sculling: bool):
    """``(dphi/db_g, du/db_g, du/db_a)`` (3, 3) of the per-sample terms (module docstring)
    with respect to the bias (rad/s, m/s^2), at the raw increments ``th``/``v`` and the sample
    before, ``pth``/``pv`` (every increment shifted by ``-b dt``)."""
    eye = jnp.eye(3, dtype=th.dtype)
    if not coning_sculling:
        zero = jnp.zeros(th.shape + (3,), th.dtype)
        return -dt * eye + zero, zero, -dt * eye + zero
    Kt, Kp, Kv, Kvp = skew(th), skew(pth), skew(v), skew(pv)
    Kh = skew(0.5 * cross(th, v))
    KtKt = small_matmul(Kt, Kt)
    dphi_g = dt * (-eye + (Kt - Kp) / 12.0)
    du_g = dt * (0.5 * Kv + (Kh + 0.5 * small_matmul(Kt, Kv)) / 3.0 + (Kv - Kvp) / 12.0)
    du_a = -dt * (eye + 0.5 * Kt + KtKt / 6.0 + (Kp - Kt) / 12.0)
    return dphi_g, du_g, du_a


def _compose(dtheta, dv, prev_dtheta, prev_dv, dt, n_steps: int, decimation: int,
             coning_sculling: bool):
    """``(R, dV, J_R, J_vg, J_va)`` per step (leading axis ``n_steps``) from the raw increments
    (n_steps * decimation, 3) and their predecessors (same shape): the recursion over the samples
    of each step, its Jacobians with it::

        d_i   = E_i^T d_{i-1} + J_r(phi_i) dphi_i/db_g     (R(b) = R Exp(d b_g), E_i = Exp(phi_i))
        J_vg += -R_{i-1} [u_i x] d_{i-1} + R_{i-1} du_i/db_g,     J_va += R_{i-1} du_i/db_a

    A scan over the steps, each a scan over its samples: both loops small enough to be compiled
    whole on the CPU (:mod:`kfjax.core.whole_loop`; 0.36 us a sample measured, against 1.5 us for
    the same recursion batched over the steps and 3.4 us for forward-mode autodiff of it).
    """
    xs = tuple(x.reshape(n_steps, decimation, 3) for x in (dtheta, dv, prev_dtheta, prev_dv))

    def sample(carry, inp):
        R, V, JR, Jg, Ja = carry
        th, v, pth, pv = inp
        phi, u = two_sample_terms(th, v, pth, pv, coning_sculling)
        dphi_g, du_g, du_a = _sample_jacobians(th, v, pth, pv, dt, coning_sculling)
        E = rodrigues(phi)
        Jg = Jg + small_matmul(R, du_g - small_matmul(skew(u), JR))
        Ja = Ja + small_matmul(R, du_a)
        V = V + small_matmul(R, u)
        JR = small_matmul(E.T, JR) + small_matmul(right_jacobian(phi), dphi_g)
        R = small_matmul(R, E)
        return (R, V, JR, Jg, Ja), None

    eye = jnp.eye(3, dtype=dtheta.dtype)
    zero = jnp.zeros((3, 3), dtheta.dtype)
    start = (eye, jnp.zeros(3, dtheta.dtype), zero, zero, zero)

    def step(_, samples):
        out, _ = jax.lax.scan(sample, start, samples)
        return None, out

    _, (R, V, JR, Jg, Ja) = jax.lax.scan(step, None, xs)
    return R, V, JR, Jg, Ja


def preintegrate(dtheta_rad, dv_m_per_s, dt_s, decimation: int, prev_increments=None,
                 coning_sculling: bool = True) -> Preintegrated:
    """Preintegrate raw increments (N, 3) into steps of ``decimation`` samples (``N`` a multiple).

    ``prev_increments``: the raw ``(dtheta, dv)`` of the sample before the first (for the two-sample
    terms); default the first sample itself.  ``dt_s``: the IMU sample interval (s), with which a bias
    (rad/s, m/s^2) becomes a per-sample increment.  Returns :class:`Preintegrated` (differentiable
    with respect to the samples, for callers that compensate them before).
    """
    dtheta = jnp.asarray(dtheta_rad)
    dv = jnp.asarray(dv_m_per_s)
    d = int(decimation)
    n = dtheta.shape[0] // d
    dtheta, dv = dtheta[: n * d], dv[: n * d]
    if prev_increments is None:
        p_th, p_dv = dtheta[0], dv[0]
    else:
        p_th = jnp.asarray(prev_increments[0])
        p_dv = jnp.asarray(prev_increments[1])
    dt = jnp.asarray(dt_s, dtheta.dtype)
    pa = jnp.concatenate([p_th[None], dtheta[:-1]], axis=0)
    pv = jnp.concatenate([p_dv[None], dv[:-1]], axis=0)
    R, V, JR, Jg, Ja = _compose(dtheta, dv, pa, pv, dt, n, d, coning_sculling)
    return Preintegrated(rot=R, dv_m_per_s=V, rot_jac_gyro_s=JR, dv_jac_gyro_m=Jg,
                         dv_jac_accel_s=Ja)


def increments_at(pre: Preintegrated, bias):
    """``(R, dV)`` of one step (the fields of ``pre`` without their step axis) at the bias
    compensation ``bias`` (6,) = ``[b_g (rad/s), b_a (m/s^2)]``."""
    bg, ba = bias[:3], bias[3:]
    R = small_matmul(pre.rot, rodrigues(small_matmul(pre.rot_jac_gyro_s, bg)))
    V = (pre.dv_m_per_s + small_matmul(pre.dv_jac_gyro_m, bg)
         + small_matmul(pre.dv_jac_accel_s, ba))
    return R, V
