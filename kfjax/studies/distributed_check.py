"""A self-check of distributed sweeps (:func:`local_check`): local ``jax.distributed`` processes
sweep a tiny problem of F together (:mod:`kfjax.studies.distributed`, :func:`kfjax.sweep_loss`)
and their result is compared with one process's loop of the jitted F."""

from __future__ import annotations

import os

import numpy as np

from kfjax.studies.distributed import (
    ENV_COORDINATOR,
    ENV_NUM_PROCESSES,
    ENV_PROCESS_ID,
    gloo_available,
)
from kfjax.studies.sweep import bias_grid

#: The child of :func:`local_check`: joins the run, sweeps the tiny problem, prints its F.
_CHECK_CHILD = """
import json, sys
import kfjax
from kfjax.studies.distributed import initialize
from kfjax.studies.distributed_check import check_problem
info = initialize(timeout_s=int(sys.argv[1]))
import jax
jax.config.update("jax_enable_x64", True)
xs, data, cfg = check_problem()
F = kfjax.sweep_loss(xs, data, cfg, chunk=2, progress=False)
print("KFJAX_CHECK " + json.dumps({"info": info, "F": F.tolist(), "execution": F.execution,
                                   "n_processes": F.n_processes}))
"""


def check_problem():
    """The tiny problem of :func:`local_check`: 5 points of a 1-D slice of F on a 90 s
    calibration and 60 s navigation at 10 Hz (KF and navigation at 5 Hz)."""
    from kfjax.filter.kalman import KalmanNoise
    from kfjax.objective.loss import build_loss_data
    from kfjax.sim import simulate_paper

    cal, nav = simulate_paper(1, rate_hz=10.0, static1_s=40, rotation_s=10, static2_s=40,
                              navigation_duration_s=60)
    data, cfg = build_loss_data(cal, nav, init="truth", kf_rate_hz=5.0, nav_rate_hz=5.0,
                                noise=KalmanNoise.from_human())
    xs, _ = bias_grid(np.zeros(6), {0: (-0.05, 0.05)}, 5)
    return xs, data, cfg


def local_check(n_processes: int = 2, *, timeout_s: float = 180.0) -> dict:
    """Start ``n_processes`` local ``jax.distributed`` processes (coordinator on 127.0.0.1, a free
    port) that sweep a tiny problem together, and compare their F with this process's plain loop
    of the jitted F.  Call it from a process that may compute with JAX (it does, for the
    reference).

    **Returns:** ``{"equal"`` (every process returned the whole grid, each F within 1e-12
    relative of the reference), ``"max_rel_diff"``, ``"n_processes"``, ``"execution"`` (the
    processes'), ``"wall_s"``, ``"error"`` (None, or why it failed)``}``; ``{"skipped": why}``
    without gloo."""
    import json
    import socket
    import subprocess
    import sys
    import time

    if not gloo_available():
        return {"skipped": "the installed jaxlib has no gloo collectives (CPU cross-process)"}
    t0 = time.perf_counter()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs = []
    for i in range(int(n_processes)):
        env = dict(os.environ, **{ENV_COORDINATOR: f"127.0.0.1:{port}",
                                  ENV_NUM_PROCESSES: str(n_processes), ENV_PROCESS_ID: str(i),
                                  "JAX_PLATFORMS": "cpu"})
        procs.append(subprocess.Popen([sys.executable, "-c", _CHECK_CHILD, str(int(timeout_s))],
                                      env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True))
    from kfjax.studies.sweep import sweep_loss

    xs, data, cfg = check_problem()
    ref = np.asarray(sweep_loss(xs, data, cfg, execution="loop", progress=False))
    results, error = [], None
    try:
        for p in procs:
            out, err = p.communicate(timeout=timeout_s)
            lines = [ln for ln in out.splitlines() if ln.startswith("KFJAX_CHECK ")]
            if p.returncode != 0 or not lines:
                error = f"process exit {p.returncode}: {err[-1000:]}"
                break
            results.append(json.loads(lines[-1][len("KFJAX_CHECK "):]))
    except subprocess.TimeoutExpired:
        error = f"timed out after {timeout_s} s"
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    rel = None
    if error is None:
        rel = max(float(np.max(np.abs(np.asarray(r["F"]) - ref) / np.abs(ref)))
                  for r in results)
    equal = bool(error is None and rel <= 1e-12
                 and all(r["n_processes"] == n_processes for r in results))
    return {"equal": equal, "max_rel_diff": rel, "n_processes": int(n_processes),
            "execution": results[0]["execution"] if results else None,
            "wall_s": time.perf_counter() - t0, "error": error}
