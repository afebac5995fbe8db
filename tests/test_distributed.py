"""Sweeps and Monte-Carlo across 2 local ``jax.distributed`` processes (kfjax.studies.distributed):
each process evaluates its share, every process returns the whole result, equal to the
single-process one (1e-12 relative), through the library and ``kfjax sweep --distributed``.
The sweep is of the navigation pass alone (``direct``) and the Monte-Carlo of the calibration KF,
so each process compiles each half of F once (the suite's time on 2 cores)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import kfjax
from kfjax.core.errors import ConfigError
from kfjax.studies import distributed

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 150
MC = dict(static1_s=30.0, rotation_s=10.0, static2_s=30.0)

CHILD = textwrap.dedent("""
    import json, os, sys
    import kfjax
    from kfjax.studies.distributed import initialize
    info = initialize(timeout_s=60)  # from KFJAX_COORDINATOR, KFJAX_NUM_PROCESSES, KFJAX_PROCESS_ID
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    from kfjax.cli import main
    d = sys.argv[1]
    cal = kfjax.load_log(os.path.join(d, "cal.mcap"))
    nav = kfjax.load_log(os.path.join(d, "nav.mcap"))
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=5.0, nav_rate_hz=5.0,
                                      noise=kfjax.KalmanNoise.from_human(), direct=True)
    xs, _ = kfjax.bias_grid(np.zeros(6), {0: (-0.05, 0.05)}, 5)
    F = kfjax.sweep_loss(xs, data, cfg, chunk=2)
    mc = kfjax.montecarlo_kf(3, "psins", progress=False, chunk=2, **json.loads(sys.argv[2]))
    rc = main(["sweep", os.path.join(d, "cal.mcap"), os.path.join(d, "nav.mcap"), "--axis", "0",
               "--span=-0.05,0.05", "--n", "5", "--kf-rate-hz", "5", "--nav-rate-hz", "5",
               "--init", "truth", "--arw", "1e-4", "--vrw", "1", "--chunk", "2", "--direct",
               "--distributed", "--json", os.path.join(d, "sweep.json")])
    print("RESULT" + json.dumps({"info": info, "F": F.tolist(), "execution": F.execution,
                                 "n_processes": F.n_processes, "mc_error": mc.error.tolist(),
                                 "mc_sigma": mc.sigma.tolist(), "mc_nees": mc.nees.tolist(),
                                 "mc_n_processes": mc.n_processes, "rc": rc}))
""")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not distributed.gloo_available(),
                    reason="the installed jaxlib has no gloo collectives (CPU cross-process)")
def test_two_processes_equal_one(tmp_path):
    cal, nav = kfjax.simulate_paper(1, rate_hz=10.0, static1_s=40, rotation_s=10, static2_s=40,
                                    navigation_duration_s=60)
    kfjax.save_log(tmp_path / "cal.mcap", cal)
    kfjax.save_log(tmp_path / "nav.mcap", nav)
    port = _free_port()
    procs = []
    for i in range(2):
        env = dict(os.environ, KFJAX_COORDINATOR=f"127.0.0.1:{port}", KFJAX_NUM_PROCESSES="2",
                   KFJAX_PROCESS_ID=str(i), JAX_PLATFORMS="cpu",
                   PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        procs.append(subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path),
                                       json.dumps(MC)], env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    # the single-process reference meanwhile: a plain loop of the jitted F, and the KF
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=5.0, nav_rate_hz=5.0,
                                      noise=kfjax.KalmanNoise.from_human(), direct=True)
    xs, _ = kfjax.bias_grid(np.zeros(6), {0: (-0.05, 0.05)}, 5)
    ref = kfjax.sweep_loss(xs, data, cfg, execution="loop", progress=False)
    mc = kfjax.montecarlo_kf(3, "psins", progress=False, execution="loop", **MC)
    out = []
    try:
        for p in procs:
            o, e = p.communicate(timeout=TIMEOUT_S)
            assert p.returncode == 0, e[-3000:]
            out.append(json.loads([s for s in o.splitlines() if s.startswith("RESULT")][-1][6:]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert ref.n_processes == 1 and mc.n_processes == 1
    assert np.ptp(ref) > 1e-4 * np.max(ref)  # the points differ: the comparison can fail
    for i, r in enumerate(out):
        assert r["info"]["process_count"] == 2 and r["info"]["process_index"] == i
        assert r["info"]["global_devices"] == 2
        assert r["n_processes"] == 2 and r["mc_n_processes"] == 2 and r["rc"] == 0
        np.testing.assert_allclose(r["F"], ref, rtol=1e-12, atol=0)
        np.testing.assert_allclose(r["mc_error"], mc.error, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(r["mc_sigma"], mc.sigma, rtol=1e-12, atol=0)
        np.testing.assert_allclose(r["mc_nees"], mc.nees, rtol=1e-12, atol=0)
    s = json.loads((tmp_path / "sweep.json").read_text())  # written by process 0 alone
    assert s["n_processes"] == 2 and s["execution"] == out[0]["execution"]
    np.testing.assert_allclose(s["loss_m"], ref, rtol=1e-12, atol=0)


def test_shares_and_bad_settings(monkeypatch):
    assert [distributed.share(5, 2, i) for i in range(2)] == [(0, 3, 3), (3, 5, 3)]
    assert distributed.share(1, 2, 1) == (1, 1, 1)  # an empty share (padded by one row)
    assert [distributed.share(4, 4, i)[:2] for i in range(4)] == [(0, 1), (1, 2), (2, 3), (3, 4)]
    monkeypatch.setenv(distributed.ENV_COORDINATOR, "127.0.0.1:1234")
    monkeypatch.delenv(distributed.ENV_NUM_PROCESSES, raising=False)
    with pytest.raises(ConfigError, match="together"):
        distributed.initialize()
    monkeypatch.setenv(distributed.ENV_NUM_PROCESSES, "two")
    with pytest.raises(ConfigError, match="integer"):
        distributed.initialize()
    monkeypatch.setenv(distributed.ENV_NUM_PROCESSES, "2")
    monkeypatch.setenv(distributed.ENV_PROCESS_ID, "2")
    with pytest.raises(ConfigError, match="process id"):
        distributed.initialize()
    monkeypatch.setenv(distributed.ENV_COORDINATOR, "nohost")
    with pytest.raises(ConfigError, match="host:port"):
        distributed.initialize()
