"""``kfjax navigate NAV.mcap``: pure-inertial navigation of a static log and its position error."""

from __future__ import annotations

import argparse

import numpy as np

from kfjax._commands._calib_common import add_align_option, add_init_option
from kfjax._commands._common import save_figure, write_json
from kfjax.filter.navigation import (
    BiasCompensation,
    navigate_log,
    plot_navigation,
    series_at,
)
from kfjax.nav.strapdown import StrapdownConfig

HELP = """Navigate a static IMU log pure-inertially from rest at its site and report the horizontal
position error (the site is the truth: the IMU did not move). The vertical channel is held.
JSON keys: horizontal_rmse_m, horizontal_max_m, final_position_error_m [east, north],
max_velocity_error_m_per_s, duration_s, nav_rate_hz, nav_start_s, init, biases; with --series also
series {t_s, east_m, north_m} at >= 1 Hz. With --init fine also alignment {held_bias_sigma,
white_noise, arw_deg_per_sqrt_h, vrw_ug_per_sqrt_hz}: the fine alignment holds the compensated
biases at the result's 1-sigma and assumes the result's white noise (its noise section: the same
IMU), else the filter's navigation-grade defaults.

With --reference truth|REF.mcap (a moving log, e.g. 'kfjax simulate field-straight'): the errors
against the reference trajectory (the log's own truth series, or REF.mcap's) at the reference
times, per axis [east, north]: rms_velocity_error_m_per_s, max_velocity_error_m_per_s,
rms_position_error_m, max_position_error_m (max = the signed value of largest magnitude, as in the
paper's Tables 6 and 8). max_velocity_error_m_per_s is then this [east, north] pair instead of the
static scalar; horizontal_rmse_m/horizontal_max_m/final_position_error_m are then against the
reference too. Align from the static lead-in with --init coarse|fine --align-s S."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("navigate", help="pure-inertial navigation of a static log", description=HELP)
    p.add_argument("nav", metavar="NAV.mcap", help="IMU log (native .mcap or PSINS .imu)")
    p.add_argument("--biases", metavar="RESULT.json",
                   help="compensate with the biases of a 'kfjax calibrate --json' result "
                        "(gyro_bias_deg_per_h, accel_bias_ug)")
    p.add_argument("--apply-all", action="store_true",
                   help="with --biases, also apply the components the result marks as not "
                        "separable, unresolved, diverged or (an optimiser's) uninformed; by "
                        "default they are applied as 0)")
    add_init_option(p, "initial attitude: truth (simulated logs; the default when present), "
                       "coarse (analytic alignment) or fine (the KF with the biases held; the "
                       "default otherwise: on the vibrating PSINS laser-gyro log coarse gives "
                       "43 km, fine 2.6 km); coarse and fine align over --align-s at the start "
                       "and navigate from the end of that window")
    add_align_option(p)
    p.add_argument("--decimation", type=int, default=1,
                   help="IMU samples summed per navigation update (default 1: full rate)")
    p.add_argument("--attitude-update", choices=("exact", "first-order"), default="exact",
                   help="attitude integration: exact rotation vector (default) or the paper's "
                        "first-order I + T w x")
    p.add_argument("--json", metavar="OUT.json", help="write the result as JSON")
    p.add_argument("--series", action="store_true",
                   help="include the east/north error series (>= 1 Hz) in the JSON")
    p.add_argument("--reference", metavar="truth|REF.mcap",
                   help="navigate a moving log against a reference trajectory: 'truth' (the "
                        "log's truth series) or a native MCAP file whose truth holds it")
    p.add_argument("--plot", metavar="OUT.png",
                   help="plot the error, ground track and speed (with --reference: east/north "
                        "velocity and position errors against time)")
    p.set_defaults(func=run)


def _warn_unheld_biases(path, biases: BiasCompensation) -> None:
    """A fine alignment of compensated data holds each applied bias at its 1-sigma from the file;
    where the file gives none it falls back on the filter's wide default prior, and the alignment
    then re-estimates a bias the compensation already removed (on a simulated paper log with the
    true biases: heading error of tenths of a degree, RMSE several times that of coarse)."""
    import inspect
    import warnings

    from kfjax.core.errors import KfjaxWarning
    from kfjax.filter.kalman import BIAS_NAMES, KalmanNoise

    prior = inspect.signature(KalmanNoise.from_human).parameters
    g0 = prior["gyro_bias0_sigma_deg_per_h"].default[0]
    a0 = prior["accel_bias0_sigma_ug"].default[0]
    withheld = {w.split(":")[0] for w in biases.withheld}
    sigma = biases.sigma or (None,) * 6
    bare = [n for n, sg in zip(BIAS_NAMES, sigma, strict=True) if sg is None and n not in withheld]
    if bare:
        warnings.warn(
            f"navigate --init fine: {path} gives no 1-sigma for {', '.join(bare)}; the fine "
            f"alignment holds those compensated biases at the filter's default prior ({g0:g} "
            f"deg/h, {a0:g} micro-g) and re-estimates them, which can cost tenths of a degree of "
            "heading; add gyro_bias_sigma_deg_per_h / accel_bias_sigma_ug to the file (kfjax "
            "calibrate --json writes them) or use --init coarse", KfjaxWarning, stacklevel=2)


def run(args) -> int:
    from kfjax._commands._common import load_input
    from kfjax.filter.align import default_init

    log = load_input(args.nav, args)
    init = args.init or default_init(log)
    biases = (BiasCompensation.from_json_file(args.biases, apply_all=args.apply_all)
              if args.biases else BiasCompensation())
    if biases.withheld:
        print(f"navigate: {args.biases}: not applied (set to 0): {'; '.join(biases.withheld)} "
              "(--apply-all applies them)")
    if biases.from_kf:
        print(f"navigate: {args.biases}: {', '.join(biases.from_kf)}: not informed by the "
              "optimiser; the calibration KF's own estimate applied (its kf_estimate, resolved "
              "there; --apply-all applies the optimiser's)")
    if init == "fine" and args.biases:
        _warn_unheld_biases(args.biases, biases)
    config = StrapdownConfig(decimation=args.decimation, attitude_update=args.attitude_update)
    hist, summary = navigate_log(log, init=init, biases=biases, config=config,
                                 align_window_s=args.align_s)
    result = {**summary.to_dict(), "init": init, "nav": str(args.nav),
              "biases": {"gyro_bias_deg_per_h": list(biases.gyro_bias_deg_per_h),
                         "accel_bias_ug": list(biases.accel_bias_ug),
                         "withheld": list(biases.withheld),
                         "from_kf_estimate": list(biases.from_kf)}}
    if init == "fine":  # what the fine alignment held the biases at and which noise it assumed
        result["alignment"] = {
            "held_bias_sigma": None if biases.sigma is None else list(biases.sigma),
            "white_noise": ("the calibration result's" if biases.white_noise is not None
                            else "the filter's navigation-grade defaults"),
            "arw_deg_per_sqrt_h": None if biases.white_noise is None else biases.white_noise[0],
            "vrw_ug_per_sqrt_hz": None if biases.white_noise is None else biases.white_noise[1]}
    if biases.has_scale_or_misalignment:
        for key in ("gyro_scale_ppm", "accel_scale_ppm", "gyro_misalignment_arcsec",
                    "accel_misalignment_arcsec"):
            result["biases"][key] = list(getattr(biases, key))
        print(f"navigate: {args.biases}: scale factors and misalignments compensated too, "
              "x = (I + K)^-1 (y - b dt)")
    ref_res = None
    if args.reference:
        from kfjax.nav.reference import load_reference, reference_errors

        ref = load_reference(args.reference, log, recover=bool(getattr(args, "recover", False)))
        ref_res = reference_errors(log, hist, summary.nav_start_s, ref)
        dp = np.stack([ref_res["series"]["dp_e"], ref_res["series"]["dp_n"]], 1)
        horiz = np.linalg.norm(dp, axis=1)
        result.update({k: v for k, v in ref_res.items() if k != "series"})
        result.update({"reference": str(args.reference),
                       "horizontal_rmse_m": float(np.sqrt(np.mean(horiz**2))),
                       "horizontal_max_m": float(horiz.max()),
                       "final_position_error_m": dp[-1].tolist()})
    if args.series:
        result["series"] = series_at(hist)
    start = f" from t = {summary.nav_start_s:g} s" if summary.nav_start_s else ""
    print(f"{args.nav}: {summary.duration_s / 60:.1f} min at {summary.nav_rate_hz:g} Hz{start}, "
          f"init {init}")
    if ref_res is None:
        print(f"  horizontal RMSE   {summary.horizontal_rmse_m:12.3f} m")
        print(f"  horizontal max    {summary.horizontal_max_m:12.3f} m")
        e, n = summary.final_position_error_m
        print(f"  final error E, N  {e:12.3f} {n:12.3f} m")
        print(f"  max speed error   {summary.max_velocity_error_m_per_s:12.5f} m/s")
    else:
        print(f"  against reference {args.reference} ({ref_res['n_reference_samples']} samples)"
              "            east        north")
        for key, label, unit, fmt in (
                ("rms_velocity_error_m_per_s", "RMS velocity error", "m/s", ".6f"),
                ("max_velocity_error_m_per_s", "max velocity error", "m/s", ".6f"),
                ("rms_position_error_m", "RMS position error", "m", ".4f"),
                ("max_position_error_m", "max position error", "m", ".4f")):
            e, n = ref_res[key]
            print(f"  {label:22s} {e:14{fmt}} {n:14{fmt}} {unit}")
    if args.json:
        write_json(args.json, result)
    if args.plot and ref_res is not None:
        from kfjax.nav.reference import plot_reference_errors

        fig = plot_reference_errors({"navigation": ref_res},
                                    f"{args.nav} against {args.reference} (init {init})")
        save_figure(fig, args.plot)
    elif args.plot:
        fig = plot_navigation({"navigation": hist}, f"{args.nav} (init {init})")
        save_figure(fig, args.plot)
    return 0
