"""``kfjax loss``: the KF-based function F at a bias vector x and its autodiff gradient."""

from __future__ import annotations

import time

HELP = """Evaluate the paper's KF-based function F (horizontal position RMSE of the navigation log,
m) at the bias vector x = eps_x,eps_y,eps_z (deg/h), nab_x,nab_y,nab_z (micro-g): a calibration
pass over CAL started from x (the 12-state KF), then navigation over NAV compensated by the
calibrated biases. --direct skips the calibration pass (compensate with x itself). Prints F and its
gradient (jax.grad, per scaled unit)."""


def register(sub) -> None:
    from kfjax._commands._calib_common import (
        add_align_option,
        add_F_options,
        add_init_option,
        add_noise_options,
    )

    p = sub.add_parser("loss", help="the KF-based loss F(x) and its gradient", description=HELP)
    p.add_argument("cal", metavar="CAL.mcap")
    p.add_argument("nav", metavar="NAV.mcap")
    p.add_argument("--x", required=True, metavar="g1,g2,g3,a1,a2,a3",
                   help="bias vector: gyro deg/h, accelerometer micro-g (body axes)")
    add_init_option(p, "initial attitude (default truth for simulated data, else fine, as in "
                       "navigate and calibrate)")
    add_F_options(p)
    add_align_option(p)
    add_noise_options(p)
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(func=run)


def run(args) -> int:
    import jax.numpy as jnp

    from kfjax._commands._calib_common import F_VEL_NOISE_DEFAULT, noise_from_args
    from kfjax._commands._common import load_input, parse_floats, write_json
    from kfjax.filter.align import default_init
    from kfjax.objective.loss import build_loss_data, evaluate

    t0 = time.perf_counter()
    x = parse_floats(args.x, 6, "--x")
    cal, nav = load_input(args.cal, args), load_input(args.nav, args)
    init = args.init or default_init(cal, nav)
    noise, noise_info = noise_from_args(args, cal, vel_noise_default=F_VEL_NOISE_DEFAULT)
    data, cfg = build_loss_data(cal, nav, init=init, noise=noise, kf_rate_hz=args.kf_rate_hz,
                                measurements=args.measurements,
                                nav_rate_hz=args.nav_rate_hz, align_window_s=args.align_s, direct=args.direct)
    val, g = evaluate(jnp.asarray(x, jnp.float64), data, cfg)
    out = {"loss_m": val, "gradient": g.tolist(), "x": x, "init": init,
           "direct": bool(args.direct), "noise": noise_info,
           "wall_time_s": time.perf_counter() - t0}
    print(f"F = {val:.6f} m; gradient [{', '.join(f'{v:.6g}' for v in g)}] "
          "(m per deg/h, m per micro-g)")
    if args.json:
        write_json(args.json, out)
    return 0
