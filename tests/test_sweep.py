"""Sweeps of F (kfjax.studies.sweep, ``kfjax sweep``): grids, chunk padding, equality with a loop of
:func:`kfjax.loss`, and sharding over 4 CPU host devices (in a subprocess: the device count is
fixed when JAX initialises) equal to the unsharded result to 1e-12."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from kfjax.core.errors import ConfigError
from kfjax.studies.sweep import batched_map, bias_grid, stack_trees

REPO = Path(__file__).resolve().parents[1]


def test_bias_grid_1d_and_2d():
    c = np.array([0.01, -0.02, 0.0, 10.0, 20.0, -30.0])
    xs, axes = bias_grid(c, {1: (-0.5, 0.5)}, 5)
    assert xs.shape == (5, 6)
    np.testing.assert_allclose(axes[0], -0.02 + np.array([-0.5, -0.25, 0, 0.25, 0.5]))
    np.testing.assert_allclose(xs[:, 1], axes[0])
    np.testing.assert_array_equal(np.delete(xs, 1, axis=1), np.tile(np.delete(c, 1), (5, 1)))
    xs, axes = bias_grid(c, {0: (-1, 1), 4: (-100, 100)}, (3, 2))
    assert xs.shape == (6, 6) and [a.size for a in axes] == [3, 2]
    # C order: the first coordinate slowest, so F.reshape(3, 2)[i, j] is at (axes0[i], axes1[j])
    grid = xs.reshape(3, 2, 6)
    for i in range(3):
        for j in range(2):
            assert grid[i, j, 0] == axes[0][i] and grid[i, j, 4] == axes[1][j]
            np.testing.assert_array_equal(grid[i, j, [1, 2, 3, 5]], c[[1, 2, 3, 5]])
    for bad in ({}, {0: (0, 1), 1: (0, 1), 2: (0, 1)}, {6: (0, 1)}, {0: (1, 0)}):
        with pytest.raises(ConfigError):
            bias_grid(c, bad, 3)
    with pytest.raises(ConfigError):
        bias_grid(c[:5], {0: (0, 1)}, 3)


def test_batched_map_pads_chunks_and_keeps_order():
    xs = np.arange(7.0 * 2).reshape(7, 2)
    w = np.array([1.0, -2.0])
    out = batched_map(lambda x, v: (x @ v, x * 2), xs, (w,), chunk=3, progress=False)
    np.testing.assert_array_equal(out[0], xs @ w)
    np.testing.assert_array_equal(out[1], xs * 2)
    t = stack_trees([{"a": np.ones(2) * k, "b": np.float64(k)} for k in range(3)])
    assert t["a"].shape == (3, 2) and list(np.asarray(t["b"])) == [0, 1, 2]
    with pytest.raises(ConfigError, match="equal lengths"):
        stack_trees([np.ones(2), np.ones(3)])


SCRIPT = textwrap.dedent("""
    import json, os, sys
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import kfjax
    from kfjax.studies.sweep import sweep_loss, bias_grid, stack_loss_data
    from kfjax.cli import main
    assert len(jax.devices()) == 4, jax.devices()
    out = {}
    logs = [kfjax.simulate_paper(s, rate_hz=10.0, static1_s=40, rotation_s=10, static2_s=40,
                                 navigation_duration_s=60) for s in (1, 2)]
    noise = kfjax.KalmanNoise.from_human()
    built = [kfjax.build_loss_data(c, n, init="truth", kf_rate_hz=5.0, nav_rate_hz=5.0,
                                   noise=noise) for c, n in logs]
    data, cfg = built[0]
    xs, _ = bias_grid(np.zeros(6), {0: (-0.05, 0.05), 4: (-100, 100)}, (3, 2))  # 6 points
    f4 = sweep_loss(xs, data, cfg, chunk=4)          # 2 chunks over 4 devices, 2 padded rows
    loss = jax.jit(lambda x, d: kfjax.loss(x, d, cfg))  # the plain F, one point at a time
    ref = np.array([float(loss(x, data)) for x in xs])
    out["sharded_vs_unsharded"] = float(np.max(np.abs(f4 - ref)))
    out["spread"] = float(np.ptp(ref))
    out["executions"] = {}
    for ex in ("vmap", "devices", "lax-map", "loop", "auto"):
        f = sweep_loss(xs, data, cfg, chunk=4, execution=ex)
        out["executions"][ex] = [f.execution, float(np.max(np.abs(f - ref) / np.abs(ref)))]
    stacked = stack_loss_data([d for d, _ in built])
    x = np.array([0.01, 0, 0, 0, 50.0, 0])
    g4 = sweep_loss(x, stacked, cfg, data_batched=True)
    gref = np.array([float(loss(x, d)) for d, _ in built])
    out["data_vs_loop"] = float(np.max(np.abs(g4 - gref)))
    out["data_spread"] = float(np.ptp(gref))
    d = sys.argv[1]
    kfjax.save_log(os.path.join(d, "cal.mcap"), logs[0][0])
    kfjax.save_log(os.path.join(d, "nav.mcap"), logs[0][1])
    rc = main(["sweep", os.path.join(d, "cal.mcap"), os.path.join(d, "nav.mcap"), "--axis", "0",
               "--span=-0.05,0.05", "--n", "3", "--axis2", "4", "--span2=-100,100", "--n2", "2",
               "--kf-rate-hz", "5", "--nav-rate-hz", "5", "--init", "truth", "--arw", "1e-4",
               "--vrw", "1", "--chunk", "4", "--json", os.path.join(d, "s.json"), "--plot",
               os.path.join(d, "s.png")])
    out["rc"] = rc
    out["cli_f"] = ref.tolist()
    print("RESULT" + json.dumps(out))
""")


def test_sharded_sweep_equals_unsharded_and_cli(tmp_path):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               JAX_PLATFORMS="cpu")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    line = [s for s in p.stdout.splitlines() if s.startswith("RESULT")][-1]
    r = json.loads(line[len("RESULT"):])
    assert r["spread"] > 1e-4  # the six points differ: the comparisons below can fail
    assert r["sharded_vs_unsharded"] <= 1e-12
    # every execution gives the plain loop's F: lax.map, the map over devices and the loop
    # bitwise (measured 0); vmap of the whole-loop-compiled F rounds differently (measured up to
    # 1.4e-12 relative, 1.7e-14 m, on this 0.012 m F; 0 without whole-loop compilation)
    ex = r["executions"]
    assert {k: v[0] for k, v in ex.items()} == {"vmap": "vmap", "devices": "devices",
                                                 "lax-map": "lax-map", "loop": "loop",
                                                 "auto": "lax-map"}  # the CPU, whole loop
    for k, (_, rel) in ex.items():
        assert rel <= (1e-11 if k == "vmap" else 1e-12), (k, rel)
    assert r["data_spread"] > 1e-4 and r["data_vs_loop"] <= 1e-12
    assert r["rc"] == 0
    s = json.loads((tmp_path / "s.json").read_text())
    assert [a["index"] for a in s["axes"]] == [0, 4] and s["n_devices"] == 4
    assert s["execution"] == "lax-map" and s["n_processes"] == 1
    assert np.asarray(s["loss_m"]).shape == (3, 2)
    np.testing.assert_allclose(s["axes"][1]["values"], [-100, 100])
    assert (tmp_path / "s.png").stat().st_size > 1000
    assert s["min_loss_m"] == pytest.approx(float(np.min(s["loss_m"])))
    # the same grid, noise and data as the library sweep above: the same F
    np.testing.assert_allclose(np.ravel(s["loss_m"]), r["cli_f"], rtol=0, atol=1e-12)


def test_execution_rule_and_bad_options():
    from kfjax.studies.execution import choose_execution
    from kfjax.studies.sweep import sweep_loss

    # benchmarks/results/sweep_execution.json: lax.map of the whole-loop F is the fastest on the
    # CPU whatever the host device count, vmap without whole-loop compilation
    for w in ("F", "kf"):
        for ndev in (1, 2):
            assert choose_execution(32, backend="cpu", n_devices=ndev, whole_loop=True,
                                    workload=w) == "lax-map"
            assert choose_execution(32, backend="cpu", n_devices=ndev, whole_loop=False,
                                    workload=w) == "vmap"
    assert choose_execution(1, backend="cpu", n_devices=2, whole_loop=True) == "loop"
    assert choose_execution(32, backend="gpu", n_devices=1, whole_loop=True) == "vmap"
    with pytest.raises(ConfigError, match="execution 'fast'"):
        sweep_loss(np.zeros((2, 6)), None, None, execution="fast")
    with pytest.raises(ConfigError, match="execution"):
        batched_map(lambda x: x, np.ones((2, 1)), execution="gpu")
    out = batched_map(lambda x, v: x @ v, np.eye(3), (np.arange(3.0),), chunk=2,
                      execution="loop")
    np.testing.assert_array_equal(out, np.arange(3.0))
    out = batched_map(lambda x, v: x @ v, np.eye(3), (np.arange(3.0),), chunk=2,
                      execution="lax-map")
    np.testing.assert_array_equal(out, np.arange(3.0))


def test_cli_rejects_bad_spans(tmp_path, capsys):
    from kfjax.cli import main

    for argv in (["--axis", "6", "--span=-1,1"], ["--axis", "0", "--span=1,-1"],
                 ["--axis", "0", "--span=-1,1", "--axis2", "0", "--span2=-1,1"],
                 ["--axis", "0", "--span=-1,1", "--span2=-1,1"]):
        rc = main(["sweep", str(tmp_path / "no.mcap"), str(tmp_path / "no.mcap"), *argv])
        assert rc == 2
        assert "kfjax:" in capsys.readouterr().err
