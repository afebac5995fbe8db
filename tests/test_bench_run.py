"""benchmarks/run.py and its NumPy peer: the peer's F equals kfjax's F; the JSON's structure.

The NumPy per-sample loop (benchmarks/peers/numpy_f.py) is an independent re-implementation of
F from the module documentation and code of kfjax/_loss.py, _kalman.py, _strapdown.py (coning and
sculling, closed-loop feedback, second-order Phi, Joseph update, nominal linearisation with held
attitude): it must give the same F to 1 micrometre, with decimation in both passes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import kfjax

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "benchmarks"
sys.path.insert(0, str(BENCH))

from peers.numpy_f import numpy_loss  # noqa: E402
from run import TARGETS, headline, targets_table  # noqa: E402


@pytest.fixture(scope="module")
def tiny():
    cal, nav = kfjax.simulate_paper(3, rate_hz=50.0, static1_s=12.0, rotation_s=4.0,
                                    static2_s=12.0, navigation_duration_s=20.0)
    noise = kfjax.KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    # KF at 12.5 Hz (4 samples a step), navigation at 25 Hz (2 samples a step)
    return kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=12.5, nav_rate_hz=25.0,
                                 noise=noise)


def test_numpy_peer_equals_kfjax_F(tiny):
    data, cfg = tiny
    assert cfg.kalman.kf_decimation == 4 and cfg.nav.decimation == 2
    x = np.array([0.02, -0.01, 0.03, 40.0, -25.0, 60.0])
    f_jax = float(kfjax.loss(jnp.asarray(x), data, cfg))
    rec = {}
    f_np = numpy_loss(x, data, cfg, rec)
    assert f_jax > 0
    # several samples a step: kfjax applies the running bias through the preintegrated
    # increments' Jacobians, the peer subtracts it from every sample (their second-order cross
    # term: 3.5e-8 m here, 9e-6 relative; at one sample a step the two agree to 4e-13)
    assert abs(f_np - f_jax) < 1e-6
    # the recorded linear model has one Phi, Q, z per KF step
    n_kf = data.cal.hold.shape[0]
    assert rec["Phis"].shape == (n_kf, 12, 12) and rec["zs"].shape == (n_kf, 3)
    # a different x gives a different F in both (the comparison is not vacuous)
    f2 = numpy_loss(np.zeros(6), data, cfg)
    assert abs(f2 - f_np) / f_np > 1e-6


def test_headline_names_and_targets():
    parts = {
        "F_W1": {"time_s": 2.0, "F_m": 1.0, "peak_rss_mib": 400.0, "compile_s": 3.0},
        "grad_W1": {"time_s": 10.0, "peak_rss_mib": 800.0, "compile_s": 5.0},
        "F_W1_cached": {"time_s": 2.0, "peak_rss_mib": 300.0, "compile_s": 0.5},
        "grad_W1_cached": {"time_s": 10.0, "peak_rss_mib": 420.0, "compile_s": 1.5},
        # kfjax's entry points (loss_jit / loss_and_grad_jit: the traced program kept on disk)
        "F_W1_entry_cached": {"time_s": 2.0, "compile_s": 0.25},
        "grad_W1_entry_cached": {"time_s": 10.0, "compile_s": 0.75},
        "F_W2": {"time_s": 0.5, "F_m": 1.01},
        "numpy_W1": {"time_s": 100.0, "F_m": 1.0 + 1e-12},
        "batch_W1": {"time_s": 5.0},
        "batch_W2": {"per_eval_s": 0.04},
        "kf_peers": {"kfjax": {"time_s": 1.0}, "dynamax": {"skipped": "not installed"},
                     "filterpy": {"time_s": 6.0}},
        "passes_W1": {"navigate_s": 1.0, "kalman_filter_s": 2.0},
        "pyins": {"end_to_end_s": 4.0, "kernel_s": 0.5},
        "montecarlo": {"skipped": "no montecarlo_kf"},
    }
    h, notes = headline(parts)
    assert h["speedup_F_vs_numpy"] == 50.0 and h["grad_over_F_W1"] == 5.0
    assert h["grad_peak_rss_over_forward"] == 1.4 and h["grad_over_fd_vmap"] == 2.0
    assert h["grad_peak_rss_over_forward_with_compile"] == 2.0
    assert h["compile_grad_s"] == 5.0 and h["compile_grad_cached_s"] == 0.75
    assert h["compile_F_cached_s"] == 0.25 and h["compile_grad_cached_plain_jit_s"] == 1.5
    assert h["vmap128_per_eval_over_F"] == pytest.approx(0.08)
    assert h["speedup_nav_vs_pyins"] == 4.0 and h["speedup_nav_vs_pyins_kernel"] == 0.5
    assert h["speedup_kf_vs_dynamax"] is None and notes["speedup_kf_vs_dynamax"] == "not installed"
    assert h["montecarlo_nonfinite"] is None and "montecarlo" in notes["montecarlo_nonfinite"]
    rows = {r["name"]: r for r in targets_table(h)}
    assert list(rows) == [t[0] for t in TARGETS]
    assert rows["F_W1_s"]["met"] is False and rows["vmap128_per_eval_over_F"]["met"] is True
    assert rows["speedup_nav_vs_pyins"]["met"] is True
    assert rows["speedup_nav_vs_pyins_kernel"]["met"] is False
    assert rows["montecarlo_within_3sigma"]["met"] is None


def test_run_py_quick_json(tmp_path):
    """A real ``run.py --quick`` on a tiny log with no part run (every part compiles F or spends
    seconds importing JAX in a subprocess): the JSON, the table, nulls with notes."""
    out = tmp_path / "run.json"
    proc = subprocess.run(
        [sys.executable, str(BENCH / "run.py"), "--quick", "--cal-s", "30", "--nav-s", "10",
         "--parts", "none", "--json", str(out)],
        capture_output=True, text=True, timeout=300, check=False, cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rep = json.loads(out.read_text())
    for key in ("platform", "cpu_model", "cpu_count", "python", "jax", "numpy", "date_utc",
                "load_average_1_5_15min"):
        assert key in rep["machine"]
    assert rep["quick"] is True and rep["workloads"]["W1"]["navigation_s"] == pytest.approx(10.0)
    assert [r["name"] for r in rep["targets"]] == [t[0] for t in TARGETS]
    assert set(rep["figures"]) >= {t[0] for t in TARGETS}
    assert rep["parts"] == {}
    # F was not run: every figure that needs it is null with a note, never a crash
    assert rep["figures"]["F_W1_s"] is None and "F_W1_s" in rep["notes"]
    assert "speedup_F_vs_numpy" in proc.stdout  # the printed table


def test_rebuild_recomputes_a_report_from_its_parts(tmp_path, capsys):
    """``run.py --rebuild REPORT.json`` derives figures, targets and limits from the report's own
    parts again (no measurement): a stale figure is replaced, the rest of the report is kept."""
    from run import main as run_main

    parts = {"F_W1": {"time_s": 2.0, "F_m": 1.0}, "numpy_W1": {"time_s": 100.0, "F_m": 1.0}}
    machine = {"cpu_model": "cpu", "cpu_count": 2, "python": "3.11", "jax": "0", "numpy": "2",
               "load_average_1_5_15min": [0.0, 0.0, 0.0]}
    report = {"benchmark": "run.py (issue 9)", "quick": False, "machine": machine,
              "load_average_end": [0.0, 0.0, 0.0], "run_s": 1.0, "parts": parts,
              "figures": {"F_W1_s": 99.0, "speedup_F_vs_numpy": 1.0}, "targets": [],
              "limits": {}}
    path = tmp_path / "run.json"
    path.write_text(json.dumps(report))
    assert run_main(["--rebuild", str(path)]) == 0
    out = json.loads(path.read_text())
    assert out["figures"]["F_W1_s"] == 2.0 and out["figures"]["speedup_F_vs_numpy"] == 50.0
    assert out["machine"] == machine and out["parts"] == parts
    rows = {r["name"]: r for r in out["targets"]}
    assert rows["F_W1_s"]["met"] is False and rows["speedup_F_vs_numpy"]["met"] is False
    assert "rebuilt" in capsys.readouterr().out
