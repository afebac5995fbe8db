"""``kfjax simulate``: write simulated IMU logs (native MCAP) for the calibration scenarios.

::

    kfjax simulate static --out static.mcap --set duration_s=3600 --set heading_deg=30
    kfjax simulate two-position --out cal.mcap --set rotation_axis=y --seed 3
    kfjax simulate paper --out paper_data/            # calibration.mcap + navigation.mcap
    kfjax simulate psins-two-position --out psins.mcap
    kfjax simulate static --out b.mcap --set errors=none --set accel_bias_ug=0,100,0
    kfjax simulate static --out n.mcap --noise allan.json --set gyro_bias_deg_per_h=0.01
    kfjax simulate multi-position --out m.mcap --set scheme=nineteen-position \
        --set gyro_scale_ppm=100,-50,30 --set accel_misalignment_arcsec=10,0,-5,20,0,15
    kfjax simulate multi-position --out mine.mcap --set scheme_file=my_scheme.json

``--set KEY=VALUE`` is applied in order (``errors=none`` clears every error term, later keys set
terms again); ``--noise FIT.json`` (the output of ``kfjax allan --json``, or its ``fit`` object)
replaces the noise terms of the scenario's default model before the ``--set`` keys.  See
:mod:`kfjax.sim` for the physics and the error model.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

# --- the keys -----------------------------------------------------------------------------------

#: Site / attitude / sampling keys common to every scenario: (unit, help).
_COMMON_KEYS = {
    "rate_hz": ("Hz", "sample rate"),
    "latitude_deg": ("deg", "site latitude (north positive)"),
    "longitude_deg": ("deg", "site longitude (east positive)"),
    "height_m": ("m", "site height above the WGS-84 ellipsoid"),
    "roll_deg": ("deg", "initial roll (C_bn = Rz(-heading) Rx(pitch) Ry(roll), kfjax convention)"),
    "pitch_deg": ("deg", "initial pitch"),
    "heading_deg": ("deg", "initial heading (clockwise from north)"),
    "sample_kind": ("", "increment (dtheta rad, dv m/s per sample; default) or rate "
                    "(rad/s, m/s^2)"),
    "truth_rate_hz": ("Hz", "rate of the stored truth series (attitude, total biases), "
                      "default 10"),
}
_TWO_POSITION_KEYS = {
    "static1_s": ("s", "first static position"),
    "rotation_s": ("s", "turntable rotation duration (smooth profile, mean rate angle/duration)"),
    "static2_s": ("s", "second static position"),
    "rotation_axis": ("", "body axis of the turn: x, y, z (optionally -x ...) or a,b,c"),
    "rotation_angle_deg": ("deg", "turn angle (right-handed about the axis)"),
}
_SCENARIO_KEYS = {
    "static": {"duration_s": ("s", "log duration"), **_COMMON_KEYS},
    "two-position": {**_TWO_POSITION_KEYS, **_COMMON_KEYS},
    "paper": {
        **_TWO_POSITION_KEYS,
        "calibration_duration_s": ("s", "sets static1_s = static2_s = (this - rotation_s) / 2"),
        "navigation_duration_s": ("s", "duration of the separate static navigation log"),
        "navigation_roll_deg": ("deg", "navigation-log roll"),
        "navigation_pitch_deg": ("deg", "navigation-log pitch"),
        "navigation_heading_deg": ("deg", "navigation-log heading"),
        **_COMMON_KEYS,
    },
    "psins-two-position": {**_TWO_POSITION_KEYS, **_COMMON_KEYS},
}
#: Field drives (paper Table 4): keys of kfjax.sim.simulate_field.
_FIELD_KEYS = {
    "rate_hz": ("Hz", "sample rate (default 100)"),
    "scale": ("", "shorten durations and distances by this factor in (0, 1] (speeds kept)"),
    "sample_kind": ("", "increment (default) or rate"),
    "truth_rate_hz": ("Hz", "rate of the stored reference trajectory, default 10"),
}
for _name in ("field-straight", "field-turns", "field-long"):
    _SCENARIO_KEYS[_name] = dict(_FIELD_KEYS)
#: Rotation schemes (kfjax.sim.simulate_scheme).
_SCHEME_KEYS = {
    "scheme": ("", "built-in rotation scheme: turntable-3axis (default), nineteen-position, "
               "six-position, twelve-position, two-position"),
    "scheme_file": ("", "a scheme of your own, a JSON file (format: docs, concepts, sensor "
                    "errors; or kfjax.sim.load_scheme)"),
    "dwell_s": ("s", "every dwell after a turn (default: the scheme's)"),
    "turn_s": ("s", "every turn's duration (default: the scheme's)"),
    "initial_dwell_s": ("s", "the first static position (default: the scheme's)"),
}
_SCENARIO_KEYS["multi-position"] = {**_SCHEME_KEYS, **_COMMON_KEYS}
_STRING_KEYS = {"sample_kind", "rotation_axis", "scheme", "scheme_file"}
_FIELD_SCENARIOS = ("field-straight", "field-turns", "field-long")

#: Error-model keys: (number of values accepted, unit, help).
_ERROR_KEYS = {
    "errors": (None, "", "none: an error-free IMU (every term 0); default: the scenario's model"),
    "gyro_bias_deg_per_h": ((1, 3), "deg/h", "constant gyro bias x,y,z (one value: all axes)"),
    "accel_bias_ug": ((1, 3), "micro-g", "constant accelerometer bias x,y,z (g = 9.7803267715)"),
    "arw_deg_per_sqrt_h": ((1, 3), "deg/sqrt(h)", "gyro angle random walk (white rate noise)"),
    "vrw_ug_per_sqrt_hz": ((1, 3), "micro-g/sqrt(Hz)", "accelerometer velocity random walk"),
    "gyro_bias_instability_deg_per_h": ((1, 3), "deg/h", "gyro bias instability B "
                                        "(Allan floor 0.664 B)"),
    "accel_bias_instability_ug": ((1, 3), "micro-g", "accelerometer bias instability B"),
    "bias_instability_tau_range_s": ((2,), "s", "lo,hi: tau band of the flat Allan floor "
                                     "(default 10,10000)"),
    "gyro_rrw_deg_per_h_per_sqrt_h": ((1, 3), "deg/h/sqrt(h)", "gyro rate random walk"),
    "accel_rrw_ug_per_sqrt_s": ((1, 3), "micro-g/sqrt(s)", "accelerometer rate random walk"),
    "gyro_quantization_arcsec": ((1, 3), "arcsec", "gyro quantisation Q (IEEE 952, AVAR 3Q^2/tau^2;"
                                 " quantum sqrt(12) Q)"),
    "accel_quantization_m_per_s": ((1, 3), "m/s", "accelerometer quantisation Q (quantum "
                                   "sqrt(12) Q)"),
    "heavy_tail_dof": (None, "", "none (Gaussian) or nu > 2: unit-variance Student-t white noise"),
    "gyro_gm_sigma_deg_per_h": ((1, 3), "deg/h", "first-order Gauss-Markov gyro bias, stationary "
                                "1-sigma"),
    "accel_gm_sigma_ug": ((1, 3), "micro-g", "first-order Gauss-Markov accelerometer bias, "
                          "stationary 1-sigma"),
    "gm_correlation_time_s": ((1,), "s", "correlation time of the Gauss-Markov biases (default "
                              "100)"),
    "gyro_scale_ppm": ((1, 3), "ppm", "gyro scale-factor errors s x,y,z: y = (I + K) x + b, "
                       "K = diag(s) + M"),
    "accel_scale_ppm": ((1, 3), "ppm", "accelerometer scale-factor errors x,y,z"),
    "gyro_misalignment_arcsec": ((6,), "arcsec", "gyro misalignments xy,xz,yx,yz,zx,zy = M[0,1], "
                                 "M[0,2], M[1,0], M[1,2], M[2,0], M[2,1] (axis i leans towards j)"),
    "accel_misalignment_arcsec": ((6,), "arcsec", "accelerometer misalignments, the same order"),
}

_DEFAULT_MODEL_TEXT = {
    "static": "navigation grade: biases drawn per axis from N(0, 0.01 deg/h), N(0, 50 micro-g); "
              "ARW 0.002 deg/sqrt(h), VRW 5 micro-g/sqrt(Hz)",
    "two-position": "as static",
    "paper": "as static",
    "psins-two-position": "PSINS: biases drawn from N(0, 0.01 deg/h), N(0, 100 micro-g); "
                          "ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)",
    "field-straight": "as paper (the navigation-log noise stream of the seed)",
    "field-turns": "as paper",
    "field-long": "as paper",
    "multi-position": "as static",
}
_DEFAULTS_TEXT = {
    "static": "600 s, 100 Hz, 34 N 116 E 480 m, level, heading 0",
    "two-position": "140 s static, 20 s 180 deg turn about body z, 140 s static; 100 Hz; "
                    "34 N 116 E 480 m",
    "paper": "calibration: 591 s static, 18 s 180 deg turn about z (peak 20 deg/s), 591 s static; "
             "navigation: 3600 s static; 200 Hz; Xi'an 34.25 N 108.95 E 400 m",
    "psins-two-position": "PSINS test_align_two_position: 140 s / 20 s 180 deg yaw / 140 s, "
                          "100 Hz, 34 N 116 E 480 m",
    "field-straight": "paper Table 4 test 1: 300 s static + 651 s straight drive, 3560.52 m, "
                      "max 14.72 m/s; 100 Hz; Xi'an",
    "field-turns": "test 2: 300 s static + 768 s with four 90 deg turns and a sharp 150 deg "
                   "turn, 5870.08 m, max 16.65 m/s",
    "field-long": "test 3: 900 s static + 8 h drive, 267.98 km, max 30.65 m/s (2.97 M samples)",
    "multi-position": "--set scheme=turntable-3axis: 12 positions (each axis up and down, two "
                      "headings), 60 s dwells, 9 s per 90 deg; 100 Hz; 34 N 116 E 480 m; the "
                      "attitude keys override the scheme's initial attitude",
}


def _epilog() -> str:
    lines = ["scenarios (defaults):"]
    for name, text in _DEFAULTS_TEXT.items():
        lines.append(f"  {name:20s} {text}")
        lines.append(f"  {'':20s} IMU: {_DEFAULT_MODEL_TEXT[name]}")
    lines.append("")
    lines.append("scenario keys (--set KEY=VALUE):")
    seen: dict[str, list[str]] = {}
    for scen, keys in _SCENARIO_KEYS.items():
        for k in keys:
            seen.setdefault(k, []).append(scen)
    all_keys = {**_COMMON_KEYS, **_TWO_POSITION_KEYS, **_SCENARIO_KEYS["static"],
                **_SCENARIO_KEYS["paper"], **_FIELD_KEYS, **_SCHEME_KEYS}
    for k, (unit, text) in all_keys.items():
        scen = seen[k]
        where = "" if len(scen) == len(_SCENARIO_KEYS) else f"  [{', '.join(scen)}]"
        u = f" ({unit})" if unit else ""
        lines.append(f"  {k:32s} {text}{u}{where}")
    lines.append("")
    lines.append("error-model keys (every scenario; one value or x,y,z per body axis; "
                 "misalignments six values):")
    for k, (_, unit, text) in _ERROR_KEYS.items():
        u = f" ({unit})" if unit else ""
        lines.append(f"  {k:32s} {text}{u}")
    lines.append("")
    lines.append("--set keys apply in order: '--set errors=none --set accel_bias_ug=0,100,0' is a "
                 "bias-only IMU.")
    lines.append("--noise FIT.json: noise terms from 'kfjax allan --json' (its 'fit' object); "
                 "biases stay the scenario's; --set keys override.")
    lines.append("Bad input exits with status 2 and a one-line 'kfjax: ...' message.")
    return "\n".join(lines)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate IMU logs (static, two-position, paper, psins-two-position, field-straight, "
             "field-turns, field-long, multi-position) as MCAP",
        description="Simulate an IMU log (NumPy float64, reproducible by --seed) and write it as "
        "native kfjax MCAP. 'paper' writes OUT/calibration.mcap and OUT/navigation.mcap (OUT is a "
        "folder); the other scenarios write one .mcap file.",
        epilog=_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", metavar="SCENARIO", choices=list(_SCENARIO_KEYS),
                   help="one of: " + ", ".join(_SCENARIO_KEYS))
    p.add_argument("--out", required=True, metavar="PATH",
                   help="output .mcap file (a folder for 'paper')")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="random seed (int >= 0; drives the bias draw and the noise; default 0)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario or error-model setting (repeatable, applied in order; "
                   "keys below)")
    p.add_argument("--noise", metavar="FIT.json",
                   help="take the noise terms from a 'kfjax allan --json' fit")
    p.set_defaults(func=run)


# --- parsing ------------------------------------------------------------------------------------


def _valid_keys(scenario: str) -> list[str]:
    return list(_SCENARIO_KEYS[scenario]) + list(_ERROR_KEYS)


def _floats(key: str, text: str, counts) -> float | tuple:
    from kfjax.core.errors import ConfigError

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in counts or not all(math.isfinite(v) for v in vals):
        want = " or ".join(str(c) for c in counts)
        raise ConfigError(f"--set {key}={text}: expected {want} finite comma-separated number(s)")
    return vals[0] if len(vals) == 1 else tuple(vals)


def _default_model(scenario: str, seed: int):
    from kfjax import sim as sim

    if scenario == "psins-two-position":
        return sim.psins_error_model(seed)
    if scenario == "paper" or scenario in _FIELD_SCENARIOS:
        return sim.paper_error_model(seed)
    return sim.navigation_grade_error_model(seed)


def _load_fit(path: str) -> dict:
    from kfjax.core.errors import ConfigError

    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError:
        raise ConfigError(f"--noise {path}: no such file") from None
    if size > 10_000_000:
        raise ConfigError(f"--noise {path}: {size} bytes is too large for an Allan fit JSON file")
    try:
        obj = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"--noise {path}: not a JSON file ({exc})") from None
    if isinstance(obj, dict) and isinstance(obj.get("fit"), dict):
        obj = obj["fit"]
    if not isinstance(obj, dict):
        raise ConfigError(f"--noise {path}: expected the JSON object of 'kfjax allan --json'")
    return obj


def build(scenario: str, seed: int, sets: list[str], noise_path: str | None = None):
    """Scenario keyword arguments and the error model after ``--noise`` and the ordered ``--set``s.

    Returns ``(params: dict, errors: ImuErrorModel)``.  Raises :class:`ConfigError` naming the key.
    """
    from kfjax.core.errors import ConfigError
    from kfjax.sim import ImuErrorModel

    if scenario not in _SCENARIO_KEYS:
        raise ConfigError(f"unknown scenario {scenario!r}; valid: {', '.join(_SCENARIO_KEYS)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed: expected an integer >= 0, got {seed!r}")
    model = _default_model(scenario, seed)
    if noise_path is not None:
        fitted = ImuErrorModel.from_allan_fit(_load_fit(noise_path))
        keep = {"gyro_bias_deg_per_h", "accel_bias_ug", "gyro_scale_ppm", "accel_scale_ppm",
                "gyro_misalignment_arcsec", "accel_misalignment_arcsec"}
        model = dataclasses.replace(
            model, **{f: getattr(fitted, f) for f in ImuErrorModel.field_names() if f not in keep}
        )
    params: dict = {}
    scen_keys = _SCENARIO_KEYS[scenario]
    for item in sets:
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
        if key in scen_keys:
            if key in _STRING_KEYS:
                params[key] = value
            else:
                params[key] = _floats(key, value, (1,))
        elif key == "errors":
            if value.lower() == "none":
                model = ImuErrorModel.none()
            elif value.lower() == "default":
                model = _default_model(scenario, seed)
            else:
                raise ConfigError(f"--set errors={value}: expected 'none' or 'default'")
        elif key == "heavy_tail_dof":
            v = None if value.lower() in ("none", "") else _floats(key, value, (1,))
            model = _replace(model, key, v)
        elif key in _ERROR_KEYS:
            model = _replace(model, key, _floats(key, value, _ERROR_KEYS[key][0]))
        else:
            raise ConfigError(
                f"--set {key}: unknown key for scenario {scenario}; valid keys: "
                f"{', '.join(_valid_keys(scenario))}"
            )
    return params, model


def _replace(model, key, value):
    from kfjax.core.errors import ConfigError

    try:
        return dataclasses.replace(model, **{key: value})
    except ConfigError as exc:
        raise ConfigError(f"--set {key}: {exc}") from None


def _summary(path: Path, log) -> str:
    from kfjax.core.units import DEG_PER_H, UG

    gb = log.truth.gyro_bias_rad_per_s / DEG_PER_H
    ab = log.truth.accel_bias_m_per_s2 / UG
    fmt = ", ".join
    return (f"wrote {path}: {log.n_samples} samples, {log.rate_hz:g} Hz, {log.duration_s:g} s, "
            f"{log.kind}; true gyro bias [{fmt(f'{v:.6g}' for v in gb)}] deg/h, "
            f"accel bias [{fmt(f'{v:.6g}' for v in ab)}] micro-g")


def simulate_from_cli(scenario: str, seed: int, params: dict, errors):
    """Run the scenario: a list of ``(file name or None, ImuLog)``."""
    from kfjax import sim as sim

    if scenario == "static":
        return [(None, sim.simulate_static(errors=errors, seed=seed, **params))]
    if scenario == "two-position":
        return [(None, sim.simulate_two_position(errors=errors, seed=seed, **params))]
    if scenario == "psins-two-position":
        return [(None, sim.simulate_psins_two_position(seed, errors=errors, **params))]
    if scenario in _FIELD_SCENARIOS:
        return [(None, sim.simulate_field(scenario, errors=errors, seed=seed, **params))]
    if scenario == "multi-position":
        return [(None, _simulate_multi_position(seed, dict(params), errors))]
    cal, nav = sim.simulate_paper(seed, errors=errors, **params)
    return [("calibration.mcap", cal), ("navigation.mcap", nav)]


def _simulate_multi_position(seed: int, params: dict, errors):
    """``multi-position``: the scheme (``scheme`` or ``scheme_file``, not both), its times and
    initial attitude overridden by the keys given, simulated by
    :func:`kfjax.sim.simulate_scheme`."""
    from kfjax import sim as sim
    from kfjax.core.errors import ConfigError

    name, path = params.pop("scheme", None), params.pop("scheme_file", None)
    if name is not None and path is not None:
        raise ConfigError("--set scheme and --set scheme_file: give one of them")
    key = "scheme_file" if path is not None else "scheme"
    try:
        sch = sim.load_scheme(path) if path is not None else sim.scheme(name or "turntable-3axis")
    except ConfigError as exc:
        raise ConfigError(f"--set {key}: {exc}") from None
    times = {k: params.pop(k) for k in ("dwell_s", "turn_s", "initial_dwell_s") if k in params}
    if times:
        sch = sch.with_times(**times)
    att = [params.pop(k, None) for k in ("roll_deg", "pitch_deg", "heading_deg")]
    if any(v is not None for v in att):
        att = [v if v is not None else d for v, d in zip(att, sch.initial_attitude_deg)]
        sch = dataclasses.replace(sch, initial_attitude_deg=tuple(att))
    return sim.simulate_scheme(sch, errors=errors, seed=seed, **params)


def run(args) -> int:
    from kfjax.core.errors import ConfigError
    from kfjax.io.mcap import write_log

    out = Path(args.out)
    if args.scenario == "paper":
        if out.suffix.lower() == ".mcap" or (out.exists() and not out.is_dir()):
            raise ConfigError(f"--out {args.out}: 'paper' writes two files; give a folder")
    elif out.suffix.lower() != ".mcap":
        raise ConfigError(f"--out {args.out}: the output must be a .mcap file")
    elif out.is_dir():
        raise ConfigError(f"--out {args.out}: is a folder; give a .mcap file name")
    params, errors = build(args.scenario, args.seed, args.sets, args.noise)
    for name, log in simulate_from_cli(args.scenario, args.seed, params, errors):
        path = out / name if name else out
        write_log(path, log)
        print(_summary(path, log))
    return 0
