"""Allan variance family and the IMU noise fit (``kfjax.noise.allan``, ``kfjax.noise.imu_noise``,
``kfjax allan``).

External facts checked: the NBS14 10-point deviations (Stable32 / NIST SP1065, as in allantools'
own tests), agreement with allantools on a random series, the textbook Allan variance of white
noise, a simulate -> fit round trip against the simulator's known noise terms, and the PSINS
laser-gyro log against a direct NumPy computation.
"""

from __future__ import annotations

import json
import math

import allantools
import numpy as np
import pytest

from kfjax import DataError
from kfjax.core.units import DEG_PER_H, UG
from kfjax.io.data import ImuLog
from kfjax.noise import allan as A
from kfjax.noise import imu_noise as N

PSINS_IMU = "psins-lasergyro"  # the shipped data set, by name (kfjax.datasets)

# NBS14 10-point set (frequency data, 9 points) and its deviations at tau = 1, 2 (allantools
# tests/nbs14/test_nbs14_10point.py, from Riley / NIST SP1065 p. 107, Stable32 values).
NBS14_F = [892.0, 809.0, 823.0, 798.0, 671.0, 644.0, 883.0, 903.0, 677.0]
NBS14_DEVS = {
    "adev": (91.22945, 115.8082),
    "oadev": (91.22945, 85.95287),
    "mdev": (91.22945, 74.78849),
    "hdev": (70.80607, 85.61487),  # overlapping Hadamard (allantools ohdev)
}


@pytest.mark.parametrize("kind", sorted(NBS14_DEVS))
@pytest.mark.parametrize("input_kind", ["rate", "increment"])
def test_nbs14_10_point(kind, input_kind):
    data = np.array(NBS14_F) if input_kind == "rate" else np.array(NBS14_F) * 1.0  # tau0 = 1 s
    c = A.allan_deviation(data, 1.0, input=input_kind, kind=kind, taus=[1.0, 2.0])
    np.testing.assert_allclose(c.dev[0], NBS14_DEVS[kind], rtol=1e-4)
    assert np.all(c.dev_lo[0] < c.dev[0]) and np.all(c.dev[0] < c.dev_hi[0])


@pytest.mark.parametrize("kind,func", [("oadev", allantools.oadev), ("mdev", allantools.mdev),
                                       ("hdev", allantools.ohdev)])
def test_agrees_with_allantools_on_random_series(kind, func):
    rng = np.random.default_rng(7)
    y = np.cumsum(rng.standard_normal(100_000)) * 1e-3 + rng.standard_normal(100_000)
    c = A.allan_deviation(y, 50.0, kind=kind, per_decade=5)
    t_ref, d_ref, _, _ = func(y, rate=50.0, data_type="freq", taus=c.tau_s)
    np.testing.assert_allclose(t_ref, c.tau_s)
    np.testing.assert_allclose(c.dev[0], d_ref, rtol=1e-9)


def test_white_noise_textbook_and_confidence():
    """White rate noise of density N: AVAR = N^2 / tau exactly (IEEE 952); the 68 % interval
    covers the truth at most taus."""
    rng = np.random.default_rng(3)
    rate, n_density = 100.0, 0.02
    y = n_density * math.sqrt(rate) * rng.standard_normal((200_000, 3))
    c = A.allan_deviation(y, rate)
    truth = n_density / np.sqrt(c.tau_s)
    assert np.all(np.abs(c.dev[:, :5] / truth[:5] - 1) < 0.02)
    covered = (c.dev_lo <= truth) & (truth <= c.dev_hi)
    assert 0.5 < covered.mean() < 0.9, covered.mean()  # nominal 0.683, correlated points
    fit = A.fit_noise_terms(c.tau_s, c.dev, edf=c.edf)
    np.testing.assert_allclose(fit.white, n_density, rtol=0.03)
    # tau grid: log-spaced, finer than an octave, from tau0 to a tenth of the record
    assert c.tau_s[0] == pytest.approx(1 / rate) and c.tau_s[-1] == pytest.approx(200.0)
    assert np.all(np.diff(np.log10(c.tau_s)) <= math.log10(2) + 1e-12)


def test_slope_rule_on_separated_terms():
    """Pure power laws: the slope readings are exact (tangent lines of IEEE 952)."""
    tau = np.logspace(-3, 5, 81)
    q, n, k = 0.01, 0.1, 0.001  # well-separated, AVAR-additive
    dev = np.sqrt(3 * q**2 / tau**2 + n**2 / tau + k**2 * tau / 3)
    t = A.fit_noise_terms(tau, dev, method="slope")
    np.testing.assert_allclose([t.quantization[0], t.white[0], t.rrw[0]], [q, n, k], rtol=0.15)
    t2 = A.fit_noise_terms(tau, dev, method="nnls")
    np.testing.assert_allclose([t2.quantization[0], t2.white[0], t2.rrw[0]], [q, n, k], rtol=1e-6)
    assert t2.bias_instability[0] < 1e-6 * n


# -- simulate -> fit round trip ---------------------------------------------------------------

ROUND_TRIP = dict(
    arw_deg_per_sqrt_h=1.0 / 60.0,  # 1 deg/h sqrt(s): sigma(1 s) = 1 deg/h
    gyro_bias_instability_deg_per_h=1.0,  # floor 0.664 deg/h
    gyro_rrw_deg_per_h_per_sqrt_h=18.0,  # 0.3 deg/h/sqrt(s): crosses the floor at ~15 s
    vrw_ug_per_sqrt_hz=100.0,
    accel_bias_instability_ug=100.0,
    accel_rrw_ug_per_sqrt_s=30.0,
    bias_instability_tau_range_s=(1.0, 1.0e4),
)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_round_trip_simulator(seed):
    """ARW, VRW, RRW within 10 % and bias instability within 20 % (mean of the 3 axes, each axis
    within 15 % / 25 %) from a 6e4 s log at 10 Hz of the simulator (flicker BI as a GM sum)."""
    from kfjax.sim import ImuErrorModel, simulate_static

    model = ImuErrorModel(**ROUND_TRIP)
    log = simulate_static(duration_s=6.0e4, rate_hz=10.0, errors=model, seed=seed)
    rep = N.analyse_log(log)
    errs = {}
    for key, tol in (("arw_deg_per_sqrt_h", 0.10), ("vrw_ug_per_sqrt_hz", 0.10),
                     ("gyro_rrw_deg_per_h_per_sqrt_h", 0.10), ("accel_rrw_ug_per_sqrt_s", 0.10),
                     ("gyro_bias_instability_deg_per_h", 0.20), ("accel_bias_instability_ug", 0.20)):
        rel = np.asarray(rep.fit[key]) / ROUND_TRIP[key] - 1.0
        errs[key] = np.round(rel, 3).tolist()
        assert abs(rel.mean()) < tol, (key, rel)
        assert np.all(np.abs(rel) < tol + 0.05), (key, rel)
    print(f"seed {seed} relative errors: {errs}")
    # the digital twin: the simulator's model built from the fit
    twin = ImuErrorModel.from_allan_fit(rep.fit)
    assert twin.arw_deg_per_sqrt_h == pytest.approx(tuple(rep.fit["arw_deg_per_sqrt_h"]))
    kf = N.noise_for_kf(rep.fit)
    assert kf["arw_deg_per_sqrt_h"] == pytest.approx(ROUND_TRIP["arw_deg_per_sqrt_h"], rel=0.1)
    assert len(N.noise_for_kf({"fit": rep.fit}, per_axis=True)["vrw_ug_per_sqrt_hz"]) == 3


def test_one_million_samples():
    """10^6 samples x 6 channels of unit white noise at 100 Hz (its time lives in the benchmarks):
    the overlapping Allan deviation is 1 / sqrt(m) at tau = m / 100 s."""
    y = np.random.default_rng(0).standard_normal((1_000_000, 6))
    c = A.allan_deviation(y, 100.0)
    A.fit_noise_terms(c.tau_s, c.dev, edf=c.edf)
    m = np.asarray(c.tau_s) * 100.0
    for k in (0, int(np.argmin(np.abs(m - 10.0)))):
        np.testing.assert_allclose(np.asarray(c.dev)[:, k], 1.0 / np.sqrt(m[k]), rtol=0.02)


# -- bad input --------------------------------------------------------------------------------


def _static_log(n=2000, rate=100.0, **kw):
    rng = np.random.default_rng(0)
    t = (np.arange(n) + 1) / rate
    g = 1e-5 * rng.standard_normal((n, 3))
    a = 1e-3 * rng.standard_normal((n, 3)) + np.array([0, 0, 9.8])
    args = dict(t_s=t, gyro=g, accel=a, kind="rate", rate_hz=rate, latitude_rad=0.6,
                longitude_rad=2.0, height_m=0.0, source="test.mcap")
    args.update(kw)
    return ImuLog(**args)


def test_bad_input():
    log = _static_log()
    with pytest.raises(DataError, match="too short for tau = 100 s"):
        N.imu_allan(log, max_tau_s=100.0)
    with pytest.raises(DataError, match="too short"):
        A.allan_deviation(np.arange(5.0), 1.0, taus=[3.0])
    t = log.t_s.copy()
    t[1000:] += 0.5
    with pytest.raises(DataError, match="gap of 0.51 s at sample 1000"):
        N.imu_allan(_static_log(t_s=t))
    g = log.gyro.copy()
    g[:, 1] = 7.0e-5
    with pytest.raises(DataError, match="gyro y is constant"):
        N.imu_allan(_static_log(gyro=g))
    a = log.accel.copy()
    a[123, 2] = np.nan
    with pytest.raises(DataError, match="accel z: non-finite value nan at sample 123"):
        N.imu_allan(_static_log(accel=a))
    with pytest.raises(DataError, match="too short"):
        A.allan_deviation([1.0, 2.0], 1.0)


def test_cli_bad_input_one_line(tmp_path, capsys):
    from kfjax.cli import main

    assert main(["allan", str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("kfjax: ") and "\n" not in err


# -- the PSINS laser-gyro log through the CLI -------------------------------------------------


def test_psins_lasergyro_cli(tmp_path, capsys):
    from kfjax.cli import main
    from kfjax.io.load import load_log

    out_json, out_png = tmp_path / "fit.json", tmp_path / "allan.png"
    assert main(["allan", str(PSINS_IMU), "--json", str(out_json), "--plot", str(out_png)]) == 0
    table = capsys.readouterr().out
    assert "arw_deg_per_sqrt_h" in table
    j = json.loads(out_json.read_text())
    for key in ("tau_s", "gyro_adev_deg_per_h", "accel_adev_ug", "fit"):
        assert key in j
    for key in ("arw_deg_per_sqrt_h", "gyro_bias_instability_deg_per_h",
                "gyro_rrw_deg_per_h_per_sqrt_h", "vrw_ug_per_sqrt_hz", "accel_bias_instability_ug"):
        assert len(j["fit"][key]) == 3 and all(math.isfinite(v) and v >= 0 for v in j["fit"][key])
    tau = np.array(j["tau_s"])
    gyro = np.array(j["gyro_adev_deg_per_h"])
    assert gyro.shape == (3, tau.size) and np.array(j["accel_adev_ug"]).shape == (3, tau.size)
    assert out_png.stat().st_size > 10_000 and out_png.read_bytes()[:4] == b"\x89PNG"

    # Independent check of the units: at tau = one sample the OADEV of a rate series is
    # sqrt(mean(diff(y)^2) / 2) (its definition), computed here directly with NumPy.
    log = load_log(PSINS_IMU)
    w, f = log.rates()
    direct_g = np.sqrt(np.mean(np.diff(w, axis=0) ** 2, axis=0) / 2) / DEG_PER_H
    direct_a = np.sqrt(np.mean(np.diff(f, axis=0) ** 2, axis=0) / 2) / UG
    assert tau[0] == pytest.approx(0.01)
    np.testing.assert_allclose(gyro[:, 0], direct_g, rtol=1e-3)
    np.testing.assert_allclose(np.array(j["accel_adev_ug"])[:, 0], direct_a, rtol=1e-3)

    arw = np.array(j["fit"]["arw_deg_per_sqrt_h"])
    bi = np.array(j["fit"]["gyro_bias_instability_deg_per_h"])
    print(f"PSINS laser gyro: ARW {arw} deg/sqrt(h), bias instability {bi} deg/h")
    # The log was taken on a vehicle "with some disturbance" (PROVENANCE.md): real motion
    # dominates the gyro curves over the whole 30 min (a hump near 0.15 s, no flat floor), which
    # the five noise terms do not describe.  Every term adds to AVAR, so none may alone exceed the
    # curve: each fitted term stays within the 3-sigma upper confidence limit of every point (the
    # unbounded fit put ARW 0.082 deg/sqrt(h) on x, above the curve at tau = 147-185 s).
    from kfjax.core.units import FLICKER_AVAR_COEFF
    from kfjax.noise.allan import CAP_CI, chi2_interval

    hi = chi2_interval(gyro, np.array(j["edf_gyro"]), CAP_CI)[1]  # deg/h
    white = (60.0 * arw[:, None]) ** 2 / tau[None, :]  # (deg/h)^2: N in deg/h sqrt(s)
    floor = FLICKER_AVAR_COEFF * bi[:, None] ** 2 * np.ones_like(tau)[None, :]
    assert np.all(white <= hi**2 * (1 + 1e-9)) and np.all(floor <= hi**2 * (1 + 1e-9))
    # the white term bounds the ARW the KF may take from this log: at most the curve at 185 s
    assert np.all(60.0 * arw / np.sqrt(tau[-1]) <= hi[:, -1])
