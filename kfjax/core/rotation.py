"""Rotations in JAX: skew matrices, DCMs, quaternions, rotation vectors, Euler angles.

Conventions (kfjax-wide):

* ``C_bn`` is the direction cosine matrix that takes a vector from the body frame b (x Right,
  y Forward, z Up) to the navigation frame n (East, North, Up): ``v_n = C_bn @ v_b``.
* Quaternions are scalar-first ``[w, x, y, z]``, Hamilton product, and ``q_bn`` rotates b to n
  exactly as ``C_bn`` does.
* Euler angles are ``(roll, pitch, heading)`` in radians with
  ``C_bn = Rz(-heading) @ Rx(pitch) @ Ry(roll)`` -- the PSINS ``a2mat`` convention
  (``att = [pitch, roll, yaw]`` with ``yaw = -heading``).  Heading is measured clockwise from north
  (the compass / pyins convention), pitch is nose up positive (about body x), roll is right side down
  positive (about body y).  ``Rk(a)`` is the frame-to-frame rotation matrix of a positive
  right-handed rotation by ``a`` about axis k (``Rz(a) @ [1, 0, 0] = [cos a, sin a, 0]``).  These
  angles equal pyins' roll/pitch/heading for NED/FRD.

The rotation-vector functions use a double-``where`` small-angle branch, so values, ``jax.grad`` and
``jax.vmap`` stay finite at zero angle.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

# Below this squared angle (rad^2) the Taylor series are used; their truncation error is < 1e-20.
_SMALL_ANGLE2 = 1e-6


def skew(v):
    """Skew-symmetric matrix ``[v x]`` with ``skew(a) @ b == cross(a, b)``; ``v`` shape (..., 3)."""
    v = jnp.asarray(v)
    z = jnp.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return jnp.stack(
        [
            jnp.stack([z, -w, y], axis=-1),
            jnp.stack([w, z, -x], axis=-1),
            jnp.stack([-y, x, z], axis=-1),
        ],
        axis=-2,
    )


def _safe_angle(rotvec):
    theta2 = jnp.sum(rotvec * rotvec, axis=-1)
    small = theta2 < _SMALL_ANGLE2
    theta = jnp.sqrt(jnp.where(small, 1.0, theta2))
    return theta2, small, theta


def dcm_from_rotvec(rotvec):
    """Rodrigues' formula ``exp([phi x])`` for rotation vectors of shape (..., 3)."""
    rotvec = jnp.asarray(rotvec)
    theta2, small, theta = _safe_angle(rotvec)
    a = jnp.where(small, 1.0 - theta2 / 6.0 + theta2**2 / 120.0, jnp.sin(theta) / theta)
    half = jnp.sin(0.5 * theta) / theta
    b = jnp.where(small, 0.5 - theta2 / 24.0 + theta2**2 / 720.0, 2.0 * half * half)
    k = skew(rotvec)
    eye = jnp.eye(3, dtype=k.dtype)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def small_matmul(a, b):
    """``a @ b`` of small matrices ((m, k) @ (k, n) or (m, k) @ (k,)) as a product and a sum, which
    XLA fuses with its neighbours: on the CPU a ``dot`` of a tiny matrix is a library call of its
    own (measured: two 12x12 products a scan step, 1.33 us with ``dot``, 0.37 us fused; 3x faster
    also with 128 of them batched by ``vmap``)."""
    if b.ndim == 1:
        return jnp.sum(a * b[None, :], axis=1)
    return jnp.sum(a[:, :, None] * b[None, :, :], axis=1)


def rodrigues(v):
    """:func:`dcm_from_rotvec` of one rotation vector with ``[v x]^2`` written as
    ``v v^T - |v|^2 I`` (no matrix product; same small-angle branch)."""
    t2 = jnp.sum(v * v)
    small = t2 < 1e-6
    t = jnp.sqrt(jnp.where(small, 1.0, t2))
    a = jnp.where(small, 1.0 - t2 / 6.0 + t2**2 / 120.0, jnp.sin(t) / t)
    half = jnp.sin(0.5 * t) / t
    b = jnp.where(small, 0.5 - t2 / 24.0 + t2**2 / 720.0, 2.0 * half * half)
    x, y, z = v[0], v[1], v[2]
    o = 1.0 - b * t2
    return jnp.stack([
        jnp.stack([o + b * x * x, -a * z + b * x * y, a * y + b * x * z]),
        jnp.stack([a * z + b * x * y, o + b * y * y, -a * x + b * y * z]),
        jnp.stack([-a * y + b * x * z, a * x + b * y * z, o + b * z * z]),
    ])


def dcm_first_order(rotvec):
    """The paper's first-order update ``I + [phi x]`` (not orthonormal; kept for fidelity)."""
    k = skew(rotvec)
    return jnp.eye(3, dtype=k.dtype) + k


def quat_from_rotvec(rotvec):
    """Quaternion ``[cos(t/2), sin(t/2) u]`` of the rotation vector ``t u``, shape (..., 4)."""
    rotvec = jnp.asarray(rotvec)
    theta2, small, theta = _safe_angle(rotvec)
    w = jnp.where(small, 1.0 - theta2 / 8.0 + theta2**2 / 384.0, jnp.cos(0.5 * theta))
    s = jnp.where(small, 0.5 - theta2 / 48.0 + theta2**2 / 3840.0, jnp.sin(0.5 * theta) / theta)
    return jnp.concatenate([w[..., None], s[..., None] * rotvec], axis=-1)


def quat_mul(p, q):
    """Hamilton product ``p (x) q`` of scalar-first quaternions (..., 4).

    NumPy in, NumPy out (float64, for the simulator's long series); anything else goes through JAX.
    """
    xp = np if isinstance(p, np.ndarray) and isinstance(q, np.ndarray) else jnp
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return xp.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_to_dcm(q):
    """DCM of a unit quaternion (``q_bn -> C_bn``)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def dcm_to_quat(c):
    """Unit quaternion (w >= 0) of a single DCM (Shepperd's method; not batched)."""
    c = jnp.asarray(c)
    tr = jnp.trace(c)
    cands = jnp.stack(
        [
            jnp.array([1.0 + tr, c[2, 1] - c[1, 2], c[0, 2] - c[2, 0], c[1, 0] - c[0, 1]]),
            jnp.array([c[2, 1] - c[1, 2], 1.0 + 2 * c[0, 0] - tr, c[0, 1] + c[1, 0],
                       c[0, 2] + c[2, 0]]),
            jnp.array([c[0, 2] - c[2, 0], c[0, 1] + c[1, 0], 1.0 + 2 * c[1, 1] - tr,
                       c[1, 2] + c[2, 1]]),
            jnp.array([c[1, 0] - c[0, 1], c[0, 2] + c[2, 0], c[1, 2] + c[2, 1],
                       1.0 + 2 * c[2, 2] - tr]),
        ]
    )
    diag = jnp.array([tr, c[0, 0], c[1, 1], c[2, 2]])
    q = cands[jnp.argmax(diag)]
    q = q / jnp.linalg.norm(q)
    return jnp.where(q[0] < 0, -q, q)


def rotvec_from_dcm(c):
    """Rotation vector of a single DCM (angle < pi), finite at the identity."""
    q = dcm_to_quat(c)
    v = q[1:]
    s2 = jnp.sum(v * v)
    small = s2 < 1e-12
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    scale = jnp.where(small, 2.0 / q[0], 2.0 * jnp.arctan2(s, q[0]) / s)
    return scale * v


def _rx(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([o, z, z], -1), jnp.stack([z, c, -s], -1),
                      jnp.stack([z, s, c], -1)], -2)


def _ry(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, z, s], -1), jnp.stack([z, o, z], -1),
                      jnp.stack([-s, z, c], -1)], -2)


def _rz(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1),
                      jnp.stack([z, z, o], -1)], -2)


def dcm_from_euler(roll_rad, pitch_rad, heading_rad):
    """``C_bn = Rz(-heading) Rx(pitch) Ry(roll)`` (ENU / RFU; see the module docstring)."""
    roll, pitch, heading = (jnp.asarray(a, dtype=float) for a in (roll_rad, pitch_rad, heading_rad))
    return _rz(-heading) @ _rx(pitch) @ _ry(roll)


def dcm_from_euler_np(roll_rad, pitch_rad, heading_rad) -> np.ndarray:
    """:func:`dcm_from_euler` as a NumPy float64 array, whatever ``jax_enable_x64`` is."""
    import jax

    with jax.enable_x64(True):
        return np.asarray(dcm_from_euler(roll_rad, pitch_rad, heading_rad), np.float64)


def euler_from_dcm(c):
    """``(roll, pitch, heading)`` in radians from ``C_bn``; heading in [0, 2 pi), pitch in [-pi/2, pi/2].

    Inverse of :func:`dcm_from_euler`: ``C[2,1] = sin(pitch)``, ``C[2,0] = -cos(pitch) sin(roll)``,
    ``C[2,2] = cos(pitch) cos(roll)``, ``C[0,1] = sin(heading) cos(pitch)``,
    ``C[1,1] = cos(heading) cos(pitch)``.
    """
    c = jnp.asarray(c)
    pitch = jnp.arcsin(jnp.clip(c[..., 2, 1], -1.0, 1.0))
    roll = jnp.arctan2(-c[..., 2, 0], c[..., 2, 2])
    heading = jnp.mod(jnp.arctan2(c[..., 0, 1], c[..., 1, 1]), 2 * jnp.pi)
    return roll, pitch, heading


def dcm_orthonormalize(c):
    """Nearest rotation by one symmetric step ``C (3 I - C^T C) / 2`` (for slightly perturbed DCMs)."""
    return 0.5 * c @ (3.0 * jnp.eye(3, dtype=c.dtype) - jnp.swapaxes(c, -1, -2) @ c)


# NumPy, batched (the simulator's trajectories, the turn between detected positions)


def skew_batch(v):
    """``[v x]`` for (..., 3) (NumPy)."""
    z = np.zeros_like(v[..., 0])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def dcm_from_rotvec_batch(r):
    """Rodrigues ``exp([r x])`` for (..., 3), with the small-angle series of kfjax.core.rotation."""
    t2 = np.sum(r * r, axis=-1)
    small = t2 < 1e-8
    t = np.sqrt(np.where(small, 1.0, t2))
    a = np.where(small, 1.0 - t2 / 6.0 + t2**2 / 120.0, np.sin(t) / t)
    half = np.sin(0.5 * t) / t
    b = np.where(small, 0.5 - t2 / 24.0 + t2**2 / 720.0, 2.0 * half * half)
    k = skew_batch(r)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)
