"""Rotation helpers: conventions against pyins, round trips, grad-safety at zero angle."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pyins.transform import mat_from_rph

from kfjax.core import rotation as rot

# NED <-> ENU and FRD <-> RFU are the same axis swap.
SWAP = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])


@pytest.mark.parametrize("rph", [(-5, 10, 110), (30, -60, 250), (0, 0, 0), (179, 5, 359)])
def test_euler_matches_pyins(rph):
    c = np.asarray(rot.dcm_from_euler(*np.deg2rad(rph)))
    ref = SWAP @ mat_from_rph(np.asarray(rph, dtype=float)) @ SWAP
    np.testing.assert_allclose(c, ref, atol=1e-14)
    r, p, h = rot.euler_from_dcm(c)
    back = np.rad2deg([float(r), float(p), float(h)])
    np.testing.assert_allclose((back - np.asarray(rph) + 180) % 360 - 180, 0, atol=1e-9)


def test_heading_is_clockwise_from_north():
    # heading 90 deg: body forward (y) points east.
    c = np.asarray(rot.dcm_from_euler(0.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(c @ [0, 1, 0], [1, 0, 0], atol=1e-15)


def test_rotvec_quat_dcm_round_trip():
    rng = np.random.default_rng(1)
    for v in rng.normal(size=(20, 3)):
        c = rot.dcm_from_rotvec(v)
        np.testing.assert_allclose(np.asarray(c.T @ c), np.eye(3), atol=1e-14)
        np.testing.assert_allclose(np.asarray(rot.quat_to_dcm(rot.quat_from_rotvec(v))), c, atol=1e-14)
        if np.linalg.norm(v) < np.pi:
            np.testing.assert_allclose(np.asarray(rot.rotvec_from_dcm(c)), v, atol=1e-12)


def test_small_angle_branch_is_continuous():
    u = np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    for theta in [1e-3 * (1 - 1e-9), 1e-3 * (1 + 1e-9)]:  # either side of the branch switch
        c = np.asarray(rot.dcm_from_rotvec(theta * u))
        k = np.asarray(rot.skew(theta * u))
        exact = np.eye(3) + np.sin(theta) / theta * k + (1 - np.cos(theta)) / theta**2 * k @ k
        np.testing.assert_allclose(c, exact, atol=1e-17)


def test_grad_and_vmap_finite_at_zero():
    f = lambda v: jnp.sum(rot.dcm_from_rotvec(v) @ jnp.array([1.0, 2.0, 3.0]))
    g = jax.grad(f)(jnp.zeros(3))
    assert np.all(np.isfinite(g))
    # d/dv (I + [v x]) a = -[a x] summed: compare with finite differences at 0.
    eps = 1e-7
    fd = [(f(eps * e) - f(-eps * e)) / (2 * eps) for e in np.eye(3)]
    np.testing.assert_allclose(g, fd, atol=1e-8)
    gq = jax.vmap(jax.grad(lambda v: jnp.sum(rot.quat_from_rotvec(v))))(jnp.zeros((4, 3)))
    assert np.all(np.isfinite(gq))
    jq = jax.jacfwd(rot.quat_from_rotvec)(jnp.zeros(3))
    np.testing.assert_allclose(jq, np.vstack([np.zeros(3), 0.5 * np.eye(3)]), atol=1e-15)
