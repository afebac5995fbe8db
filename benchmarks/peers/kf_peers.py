"""The 12-state time-varying linear KF (``H = [0 I 0 0]``) in filterpy's loop and in dynamax.

The model -- ``Phi_k``, ``Q_k`` (n, 12, 12), ``z_k`` (n, 3), ``R`` (3, 3), ``x0``, ``P0`` -- is the
calibration pass's own (recorded by :func:`peers.numpy_f.kalman_pass`: nominal linearisation,
second-order ``Phi``; ``z_k`` the mechanised velocity).  Each filter predicts then updates per
step, as :func:`kfjax.linear_filter` does; dynamax's prior is the first predicted state (its
convention: the initial distribution is that of the first state).

- :func:`run_filterpy`: ``filterpy.kalman.KalmanFilter``, ``predict(F=Phi_k, Q=Q_k)``,
  ``update(z_k)`` per step (Joseph-form covariance update, like kfjax's);
- :func:`run_dynamax`: ``dynamax.linear_gaussian_ssm.lgssm_filter`` (jit) with time-varying
  dynamics weights and covariance (``(n, 12, 12)`` arrays);
- :func:`run_kfjax`: ``kfjax.linear_filter`` (jit) on the same arrays.

Each returns a dict with the median time and the final state, or ``None`` with a note.
"""

from __future__ import annotations

import sys
import time
import types

import numpy as np


def _median_time(fn, repeat):
    out = fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, float(np.median(ts))


def run_kfjax(m, repeat=3) -> dict:
    import jax
    import jax.numpy as jnp

    import kfjax

    n = m["Phis"].shape[0]
    args = tuple(jnp.asarray(a) for a in (m["Phis"], m["Qks"], m["zs"],
                                          np.broadcast_to(m["R"], (n, 3, 3)), m["x0"], m["P0"]))
    f = jax.jit(kfjax.linear_filter)
    t0 = time.perf_counter()
    jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    (xs, Ps), t = _median_time(lambda: jax.block_until_ready(f(*args)), repeat)
    return {"time_s": t, "first_call_s": first, "us_per_step": 1e6 * t / n,
            "x_final": np.asarray(xs[-1]).tolist(), "P_final_diag": np.diag(Ps[-1]).tolist()}


def run_filterpy(m, repeat=1) -> dict | None:
    try:
        from filterpy.kalman import KalmanFilter
    except Exception as e:  # noqa: BLE001
        return {"skipped": f"filterpy not importable: {type(e).__name__}: {e}"}
    n = m["Phis"].shape[0]
    H = np.zeros((3, 12))
    H[:, 3:6] = np.eye(3)

    def go():
        kf = KalmanFilter(dim_x=12, dim_z=3)
        kf.x = m["x0"].copy()
        kf.P = m["P0"].copy()
        kf.H = H
        kf.R = m["R"].copy()
        Phis, Qks, zs = m["Phis"], m["Qks"], m["zs"]
        for k in range(n):
            kf.predict(F=Phis[k], Q=Qks[k])
            kf.update(zs[k])
        return kf

    kf, t = _median_time(go, repeat) if repeat > 1 else (None, None)
    if kf is None:
        t0 = time.perf_counter()
        kf = go()
        t = time.perf_counter() - t0
    return {"time_s": t, "us_per_step": 1e6 * t / n, "x_final": np.ravel(kf.x).tolist(),
            "P_final_diag": np.diag(kf.P).tolist()}


def _import_dynamax(extra_path=None):
    if extra_path and extra_path not in sys.path:
        sys.path.append(extra_path)  # appended: the project's own jax stays first
    try:
        import fastprogress.fastprogress  # noqa: F401
    except Exception:  # noqa: BLE001
        # dynamax imports fastprogress (progress bars of its EM fitting, not used by the filter);
        # a stand-in keeps its import from failing where fastprogress' web stack is absent
        fp = types.ModuleType("fastprogress")
        fpf = types.ModuleType("fastprogress.fastprogress")
        fpf.progress_bar = lambda it, *a, **k: it
        fp.fastprogress = fpf
        sys.modules.setdefault("fastprogress", fp)
        sys.modules.setdefault("fastprogress.fastprogress", fpf)
    from dynamax.linear_gaussian_ssm import (
        ParamsLGSSM,
        ParamsLGSSMDynamics,
        ParamsLGSSMEmissions,
        ParamsLGSSMInitial,
        lgssm_filter,
    )

    return ParamsLGSSM, ParamsLGSSMDynamics, ParamsLGSSMEmissions, ParamsLGSSMInitial, lgssm_filter


def run_dynamax(m, repeat=3, extra_path=None) -> dict:
    try:
        PL, PD, PE, PI, lgssm_filter = _import_dynamax(extra_path)
    except Exception as e:  # noqa: BLE001
        return {"skipped": f"dynamax not importable: {type(e).__name__}: {e}"}
    import jax
    import jax.numpy as jnp

    if not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)
    n = m["Phis"].shape[0]
    Phis, Qks = jnp.asarray(m["Phis"]), jnp.asarray(m["Qks"])
    x1 = Phis[0] @ m["x0"]
    P1 = Phis[0] @ m["P0"] @ Phis[0].T + Qks[0]
    H = np.zeros((3, 12))
    H[:, 3:6] = np.eye(3)
    params = PL(
        initial=PI(mean=x1, cov=P1),
        dynamics=PD(weights=Phis, bias=jnp.zeros(12), input_weights=jnp.zeros((12, 0)), cov=Qks),
        emissions=PE(weights=jnp.asarray(H), bias=jnp.zeros(3), input_weights=jnp.zeros((3, 0)),
                     cov=jnp.asarray(m["R"])),
    )
    zs = jnp.asarray(m["zs"])
    f = jax.jit(lgssm_filter)
    t0 = time.perf_counter()
    jax.block_until_ready(f(params, zs))
    first = time.perf_counter() - t0
    post, t = _median_time(lambda: jax.block_until_ready(f(params, zs)), repeat)
    import dynamax

    return {"time_s": t, "first_call_s": first, "us_per_step": 1e6 * t / n,
            "version": getattr(dynamax, "__version__", None),
            "x_final": np.asarray(post.filtered_means[-1]).tolist(),
            "P_final_diag": np.diag(np.asarray(post.filtered_covariances[-1])).tolist()}


def relative_difference(a, b) -> float:
    """max |a - b| / max |a| over the final state (agreement of two filters)."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))
