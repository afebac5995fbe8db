"""The paper's field study (Section 4.2, Tables 5-9), simulated: one IMU per seed, calibrated on its
static logs by each method, then navigated on the three field drives against their reference.

Per seed: the paper's IMU (:func:`kfjax.paper_error_model`, biases drawn from the seed); the
calibration problem of :func:`kfjax.simulate_study_data` (two-position calibration log + static
navigation log at ``scale``); each method's bias estimate (``kf``: the two-position calibration KF
alone, the paper's "Two-Position"; ``line-search``; ``adagrad-fd``, the paper's "KF-based
AdaGrad"; the autodiff solvers; ``map``; plus ``none`` (no compensation) and ``true`` (the true
biases: what the noise alone gives)); then the field drives of
:func:`kfjax.sim.simulate_field`
with the same biases and independent noise, aligned (``init="fine"``) over their static lead-in on
the compensated data, navigated, and compared with the reference
(:func:`kfjax.nav.reference.reference_errors`).

The tables report, per scenario and method, the mean over seeds of the RMS and of the absolute
signed maximum of [east, north] velocity (m/s) and position (m) errors.
"""

from __future__ import annotations

import time

import jax.numpy as jnp
import numpy as np

from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.align import white_noise_human
from kfjax.filter.navigation import BiasCompensation, navigate_log
from kfjax.nav.reference import reference_errors, reference_from_log
from kfjax.objective.loss import calibrated_biases
from kfjax.optimise import METHODS, minimise_loss
from kfjax.optimise._minimise import calibrated_x
from kfjax.sim import FIELD_SCENARIOS, simulate_field
from kfjax.studies.study import IMUS, QUICK_SCALE, TABLE3_METHODS, _Seed

#: The columns of the paper's field-test tables: Line Search, Two-Position (the KF), KF-Based
#: AdaGrad.
PAPER_COLUMNS = ("line-search", "kf", "adagrad-fd")
#: The paper's field-test tables (Wen et al. 2021), columns :data:`PAPER_COLUMNS`; rows dv_E,
#: dv_N (m/s), dp_E, dp_N (m).  Table 5/6: test 1 RMS / maximum; Table 7/8: test 2 RMS /
#: maximum; Table 9: test 3 position RMS.
PAPER_TABLES = {
    "table5": {"scenario": "field-straight", "stat": "rms",
               "dv_e": (0.005982, 0.002265, 0.001276), "dv_n": (0.01055, 0.008769, 0.005989),
               "dp_e": (26.6124, 11.4123, 5.1241), "dp_n": (32.9655, 27.5421, 21.4231)},
    "table6": {"scenario": "field-straight", "stat": "max",
               "dv_e": (-0.0389, -0.0178, 0.0132), "dv_n": (-0.0613, -0.0489, -0.0311),
               "dp_e": (-71.6436, -31.2141, 8.7231), "dp_n": (-108.0921, -81.9215, -58.9249)},
    "table7": {"scenario": "field-turns", "stat": "rms",
               "dv_e": (0.03982, 0.04123, 0.01076), "dv_n": (0.01255, 0.01476, 0.010989),
               "dp_e": (35.2412, 38.5124, 11.5613), "dp_n": (16.6278, 21.0138, 13.4163)},
    "table8": {"scenario": "field-turns", "stat": "max",
               "dv_e": (-0.0613, -0.0809, 0.0169), "dv_n": (-0.0378, -0.0276, 0.0165),
               "dp_e": (-127.2532, -97.5235, 23.9873), "dp_n": (-33.8349, -53.6821, 31.3452)},
    "table9": {"scenario": "field-long", "stat": "rms",
               "dp_e": (1789.5758, 1745.7639, 1714.8437), "dp_n": (987.0832, 956.8051, 914.5033)},
}
DEFAULT_METHODS = ("none", "kf", "line-search", "adagrad-fd", "adagrad", "gauss-newton",
                   "levenberg-marquardt", "map", "true")
_KEYS = {"rms": ("rms_velocity_error_m_per_s", "rms_position_error_m"),
         "max": ("max_velocity_error_m_per_s", "max_position_error_m")}


#: SI -> human units of the six biases (deg/h x3, micro-g x3).
_HUMAN = np.array([DEG_PER_H] * 3 + [UG] * 3)


def _estimate(method, sd, max_steps, ls_max_steps):
    if method == "none":
        return np.zeros(6)
    if method == "true":
        return np.asarray(sd.x_true)
    if method == "kf":
        return np.asarray(calibrated_x(jnp.zeros(6), sd.data, sd.cfg))
    if method in METHODS:
        steps = max_steps if method in TABLE3_METHODS else ls_max_steps
        r = minimise_loss(sd.data, sd.cfg, method, max_steps=steps, diagnose=False)
        return np.asarray(r.extra["calibrated_x"])
    raise ValueError(f"unknown method {method!r}")


def field_study(seeds, *, methods=DEFAULT_METHODS, scenarios=FIELD_SCENARIOS, imu: str = "paper",
                scale: dict | None = None, field_scale: float = 1.0, field_rate_hz: float = 20.0,
                max_steps: int = 200, ls_max_steps: int = 30, init: str = "fine",
                progress=None) -> dict:
    """Run the study (module docstring).  ``scale``: the calibration data scale of
    :mod:`kfjax.studies.study` (default its quick scale); ``field_scale``/``field_rate_hz``: the field
    drives' :func:`simulate_field` ``scale`` and sample rate (20 Hz default: the exact inverse
    makes the rate a matter of run time, not accuracy); ``init``: the alignment on the static
    lead-in (``"fine"``, ``"coarse"``, or ``"truth"`` for no alignment error).  Returns a JSON-ready dict with
    ``per_seed`` results, ``tables`` (ours beside the paper's) and the settings."""
    import jax

    with jax.enable_x64(True):
        return _field_study(seeds, methods, scenarios, imu, scale, field_scale, field_rate_hz,
                            max_steps, ls_max_steps, init, progress)


def _field_study(seeds, methods, scenarios, imu, scale, field_scale, field_rate_hz, max_steps,
                 ls_max_steps, init, progress):
    scale = dict(QUICK_SCALE if scale is None else scale)
    per_seed = []
    for seed in seeds:
        sd = _Seed(seed, imu, scale, "spec")
        errors = IMUS[imu](seed)
        # a fine alignment on compensated data holds the biases at the calibration's posterior
        # 1-sigma (as F does), not at the wide default prior
        _, _, sig = calibrated_biases(jnp.zeros(6), sd.data, sd.cfg, with_sigma=True)
        held_sigma = tuple(float(v) for v in np.asarray(sig) / _HUMAN)
        white = white_noise_human(sd.data.noise)  # and aligns with the calibration's white noise
        est, walls = {}, {}
        for m in methods:
            t0 = time.perf_counter()
            est[m] = _estimate(m, sd, max_steps, ls_max_steps)
            walls[m] = time.perf_counter() - t0
        row = {"seed": int(seed), "x_true": np.asarray(sd.x_true).tolist(),
               "align_held_sigma": list(held_sigma),
               "estimates": {m: v.tolist() for m, v in est.items()}, "calibration_s": walls,
               "field": {}}
        for name in scenarios:
            log = simulate_field(name, errors=errors, seed=seed + 200_003, scale=field_scale,
                                 rate_hz=field_rate_hz)
            ref = reference_from_log(log)
            static_s = log.segments[0].end_s
            row["field"][name] = {}
            for m in methods:
                b = est[m]
                comp = BiasCompensation(tuple(map(float, b[:3])), tuple(map(float, b[3:])),
                                        sigma=held_sigma, white_noise=white)
                hist, summ = navigate_log(log, init=init, biases=comp, align_window_s=static_s)
                r = reference_errors(log, hist, summ.nav_start_s, ref)
                row["field"][name][m] = {k: v for k, v in r.items() if k != "series"}
            if progress:
                progress(f"seed {seed} {name} done")
        per_seed.append(row)
    return {"imu": imu, "seeds": [int(s) for s in seeds], "methods": list(methods),
            "scenarios": list(scenarios), "calibration_scale": scale,
            "field_scale": field_scale, "field_rate_hz": field_rate_hz, "init": init,
            "per_seed": per_seed, "tables": field_tables(per_seed, methods),
            "units": "velocity m/s, position m; [east, north]; max = signed value of largest "
                     "magnitude per run, tables: mean over seeds of |max|"}


def field_tables(per_seed, methods) -> dict:
    """The paper's Tables 5-9 with ours beside: per table, row (dv_e ...) -> {method: our mean
    over seeds, "paper": {paper column: value}}."""
    out = {}
    for tname, spec in PAPER_TABLES.items():
        name, stat = spec["scenario"], spec["stat"]
        if not all(name in r["field"] for r in per_seed):
            continue
        vkey, pkey = _KEYS[stat]
        tab = {}
        for row, key, j in (("dv_e", vkey, 0), ("dv_n", vkey, 1), ("dp_e", pkey, 0),
                            ("dp_n", pkey, 1)):
            if row not in spec:
                continue
            ours = {m: float(np.mean([abs(r["field"][name][m][key][j]) for r in per_seed]))
                    for m in methods}
            tab[row] = {"ours": ours, "paper": dict(zip(PAPER_COLUMNS, spec[row]))}
        out[tname] = {"scenario": name, "stat": stat, "rows": tab}
    return out


def format_tables(tables: dict) -> str:
    """Plain-text layout of :func:`field_tables` (paper values in brackets)."""
    lines = []
    for tname, t in tables.items():
        lines.append(f"{tname} ({t['scenario']}, {t['stat']}; mean over seeds, paper in [ ])")
        for row, d in t["rows"].items():
            cells = []
            for m, v in d["ours"].items():
                p = d["paper"].get(m)
                cells.append(f"{m} {v:.4g}" + (f" [{abs(p):.4g}]" if p is not None else ""))
            lines.append(f"  {row}: " + "; ".join(cells))
    return "\n".join(lines)
