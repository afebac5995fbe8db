"""Diagnostics a user can act on: each verdict printed once, the noise's source named as it is, the
likely cause of an untrusted run chosen from the evidence, short console lines with the details in
the JSON, errors in the user's terms, and defaults chosen per log.

Small simulated logs (the default 140 + 20 + 140 s at 100 Hz, all of one shape so the filter
compiles once in this module), judged against their simulated truth.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kfjax
from kfjax import ImuErrorModel, KfjaxWarning
from kfjax.cli import main
from kfjax.core.units import UG
from kfjax.filter.align import default_init
from kfjax.filter.cal_data import static_bias_lower_bounds
from kfjax.filter.consistency import assess
from kfjax.noise.static_detect import with_detected_segments

NOISY = dict(arw_deg_per_sqrt_h=0.01, vrw_ug_per_sqrt_hz=100.0)


def _log(seed=0, axis="z", **biases):
    b = dict(gyro_bias_deg_per_h=(0.01, -0.02, 0.015), accel_bias_ug=(100.0, -50.0, 80.0))
    b.update(biases)
    return kfjax.simulate_two_position(errors=ImuErrorModel(**b, **NOISY), seed=seed,
                                       rotation_axis=axis)


@pytest.fixture(scope="module")
def far_bias_path(tmp_path_factory):
    """A z-turn log whose vertical accelerometer bias (20000 micro-g) is 20 prior sigma out."""
    p = tmp_path_factory.mktemp("diag") / "far.mcap"
    kfjax.save_log(p, _log(accel_bias_ug=(100.0, -50.0, 20000.0)))
    return str(p)


def test_the_likely_cause_follows_the_evidence():
    prior, zero = np.ones(6), np.zeros(6)
    hot = 400.0 * 1000  # mean NIS 400: far above its bounds
    given = assess(hot, 1000, zero, zero, prior, noise_source="options")
    data = assess(hot, 1000, zero, zero, prior, noise_source="data")
    assert given.verdict == data.verdict == "inconsistent"
    assert "raise --arw/--vrw" in given.message
    # noise measured from the data is not the user's to omit: the advice is the base and segments
    assert "omit" not in data.message and "--vel-noise" in data.message
    assert "kfjax inspect" in data.message
    # evidence of biases beyond the prior comes first, whatever the NIS
    beyond = assess(hot, 1000, zero, zero, prior, noise_source="data",
                    beyond_prior="the static data put an accelerometer bias at >= 9 micro-g")
    assert "biases beyond the prior" in beyond.message and "--bias-prior" in beyond.message
    assert "--vel-noise" not in beyond.message
    # innovations within their bounds and an estimate far out: the prior, not the noise
    far = assess(3.0 * 1000, 1000, np.array([0, 0, 0, 0, 0, 20.0]), zero, prior,
                 noise_source="data")
    assert far.verdict == "diverged" and "--bias-prior" in far.message
    assert "--arw" not in far.message


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_static_lower_bounds_never_exceed_the_true_bias(axis):
    """The bounds are lower bounds over seeds and turn axes, and tight for a bias along gravity."""
    for seed in range(3):
        log = _log(seed=seed, axis=axis, gyro_bias_deg_per_h=(0.3, -0.2, 0.4),
                   accel_bias_ug=(300.0, -500.0, 900.0))
        g, a = static_bias_lower_bounds(log)
        assert g <= np.linalg.norm(log.truth.gyro_bias_rad_per_s)
        assert a <= np.linalg.norm(log.truth.accel_bias_m_per_s2)
    if axis == "z":  # z up in both positions: tight up to the noise margin (5 x 8.5 x sqrt 3)
        big = _log(accel_bias_ug=(0.0, 0.0, 20000.0))
        assert 20000.0 - 80.0 < static_bias_lower_bounds(big)[1] / UG <= 20000.0


def test_a_diverged_run_prints_its_verdict_once_with_the_cause_in_the_data(far_bias_path,
                                                                           capsys):
    status = main(["calibrate", far_bias_path, "--method", "kf"])
    out, err = capsys.readouterr()
    assert status == 0
    warned = [ln for ln in err.splitlines() if ln.startswith("kfjax: warning:")]
    verdicts = [ln for ln in warned if "diverged" in ln]
    assert len(verdicts) == 1, err
    assert "consistency:" not in out  # the verdict is the warning, not a second result line
    # the noise came from the data: named so, and no advice to omit options never given
    assert "(from the data)" in verdicts[0] and "(given)" not in verdicts[0]
    assert "omit" not in verdicts[0]
    assert "biases beyond the prior" in verdicts[0] and "--bias-prior" in verdicts[0]
    # --strict refuses the same run
    assert main(["calibrate", far_bias_path, "--method", "kf", "--strict"]) == 2
    # widening the prior as advised resolves the bias, within 3 sigma of the truth
    js = far_bias_path.replace(".mcap", ".json")
    assert main(["calibrate", far_bias_path, "--method", "kf", "--bias-prior", "0.1,50000",
                 "--json", js]) == 0
    res = json.loads(Path(js).read_text())
    assert res["consistency"]["verdict"] in ("consistent", "conservative")
    assert abs(res["accel_bias_ug"][2] - 20000.0) < 3 * res["accel_bias_sigma_ug"][2]


def test_a_trusted_run_prints_its_verdict_once(tmp_path, capsys):
    p = tmp_path / "ok.mcap"
    kfjax.save_log(p, _log(seed=1))
    assert main(["calibrate", str(p), "--method", "kf"]) == 0
    out, err = capsys.readouterr()
    assert out.count("consistency:") == 1 and "kfjax: warning:" not in err


def test_rotation_on_one_continuous_log_says_to_omit_it(far_bias_path, capsys):
    assert main(["calibrate", far_bias_path, "--method", "kf", "--rotation", "y,180"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "one continuous log" in err and "omit --rotation" in err
    assert "need 0" not in err


def test_a_log_without_truth_never_gets_init_truth_by_default():
    sim = _log()
    user = dataclasses.replace(sim, truth=None)
    assert default_init(sim) == default_init(sim, sim) == "truth"
    assert default_init(sim, user) == default_init(user, sim) == "fine"
    assert default_init(user) == "fine"
    # F on a simulated calibration log and a stripped navigation log builds with that default
    _, cfg = kfjax.build_loss_data(sim, user, kf_rate_hz=10.0, nav_rate_hz=10.0)
    assert cfg.init == "fine"


def test_the_segment_warning_is_one_short_line_and_the_json_holds_every_segment():
    """The shipped laser-gyro log: 42 static stretches found in the data."""
    from kfjax.datasets import psins_lasergyro

    log, msg = with_detected_segments(psins_lasergyro())
    statics = [s for s in log.segments if s.kind == "static"]
    assert len(statics) > 10
    assert len(msg) < 400 and f"{len(statics)} found" in msg
    assert "detected_segments" in msg


def test_detected_segments_reach_the_result(tmp_path):
    """A continuous log whose metadata names no segment: what the data show is in the JSON."""
    sim = _log(seed=2)
    stripped = dataclasses.replace(sim, segments=(), truth=None)
    with pytest.warns(KfjaxWarning, match="found in the data"):
        est = kfjax.calibrate_kf(stripped, init="fine")
    d = est.to_dict()
    assert [s["kind"] for s in d["detected_segments"]] == ["static", "rotation", "static"]
    for found, true in zip(d["detected_segments"][::2], sim.segments[::2], strict=True):
        assert abs(found["start_s"] - true.start_s) < 2.0 and abs(found["end_s"] - true.end_s) < 2.0
    json.dumps(d["detected_segments"])
    assert "detected_segments" not in kfjax.calibrate_kf(sim, init="fine").to_dict()


def test_the_library_calibrates_in_float64_with_x64_off():
    """A notebook's first call, before anyone enables x64 (this suite enables it, so a fresh
    process): the KF noise built outside ``jax.enable_x64`` was float32 and the filter's scan
    refused its own carry (a TypeError)."""
    code = ("import jax, kfjax, numpy as np\n"
            "assert not jax.config.jax_enable_x64\n"
            "log = kfjax.simulate_two_position(static1_s=30.0, rotation_s=10.0, static2_s=30.0,"
            " errors=kfjax.ImuErrorModel(arw_deg_per_sqrt_h=2e-3, vrw_ug_per_sqrt_hz=10.0))\n"
            "est = kfjax.calibrate_kf(log)\n"
            "assert est.gyro_bias_deg_per_h.dtype == np.float64\n"
            "assert np.all(np.isfinite(est.accel_bias_sigma_ug)), est.accel_bias_sigma_ug\n"
            "print('ok')\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "JAX_ENABLE_X64": "0"})
    assert run.returncode == 0 and run.stdout.strip().endswith("ok"), run.stderr[-2000:]
