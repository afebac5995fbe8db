"""``kfjax sweep``: a 1-D or 2-D slice of the KF-based loss F around x0 (batched, sharded)."""

from __future__ import annotations

import time

HELP = """A 1-D or 2-D slice of the paper's KF-based function F (horizontal position RMSE of the
navigation log NAV, m; a calibration pass over CAL started from x, see 'kfjax loss') around the
bias vector x0 = eps_x,eps_y,eps_z (deg/h), nab_x,nab_y,nab_z (micro-g). --axis INDEX (0-2 gyro,
3-5 accelerometer) is swept over x0[INDEX] + linspace(LO, HI, N) (--span LO,HI in the unit of that
coordinate); --axis2/--span2/--n2 add a second coordinate. The points are evaluated in chunks by
the fastest execution for the machine (--execution auto: vmap, a map over the local devices,
lax.map or a loop of the jitted F, by the measured rule of kfjax.studies.execution; the JSON's
execution says which ran). --distributed shares the points among jax.distributed processes
(KFJAX_COORDINATOR, KFJAX_NUM_PROCESSES, KFJAX_PROCESS_ID, or JAX's cluster detection under
SLURM's srun); every process computes the whole grid's F, process 0 alone prints and writes.
JSON keys: axes [{index, name, unit, values}], loss_m (a list of N values for 1-D, an N x N2 nested
list for 2-D: loss_m[i][j] at axes[0].values[i], axes[1].values[j]), x0, min_loss_m, argmin_x
(the grid point of least F), init, direct, noise, n_devices, chunk, execution, n_processes,
wall_time_s."""

UNITS = ("deg/h",) * 3 + ("micro-g",) * 3


def register(sub) -> None:
    from kfjax._commands._calib_common import (
        add_align_option,
        add_F_options,
        add_init_option,
        add_noise_options,
    )
    from kfjax.studies.execution import EXECUTIONS

    p = sub.add_parser("sweep", help="a 1-D or 2-D slice of the loss F around x0", description=HELP)
    p.add_argument("cal", metavar="CAL.mcap")
    p.add_argument("nav", metavar="NAV.mcap")
    p.add_argument("--axis", type=int, required=True, metavar="INDEX",
                   help="coordinate to sweep: 0-2 gyro bias (deg/h), 3-5 accelerometer (micro-g)")
    p.add_argument("--span", required=True, metavar="LO,HI",
                   help="offsets from x0[INDEX] (the coordinate's unit)")
    p.add_argument("--n", type=int, default=21, metavar="N", help="points (default 21)")
    p.add_argument("--axis2", type=int, default=None, metavar="INDEX",
                   help="a second coordinate (a 2-D slice)")
    p.add_argument("--span2", default=None, metavar="LO,HI")
    p.add_argument("--n2", type=int, default=None, metavar="N2", help="points (default N)")
    p.add_argument("--x0", default="0,0,0,0,0,0", metavar="g1,g2,g3,a1,a2,a3",
                   help="centre of the slice: gyro deg/h, accelerometer micro-g (default 0)")
    add_init_option(p, "initial attitude (default truth for simulated data, else fine)")
    add_F_options(p)
    add_align_option(p)
    p.add_argument("--chunk", type=int, default=32,
                   help="points per compiled batch (bounds memory; default 32)")
    p.add_argument("--execution", choices=EXECUTIONS, default="auto",
                   help="how the points run: auto (default: the measured rule), vmap, devices "
                        "(a map over the local devices), lax-map, loop")
    p.add_argument("--distributed", action="store_true",
                   help="share the points among jax.distributed processes (KFJAX_COORDINATOR, "
                        "KFJAX_NUM_PROCESSES, KFJAX_PROCESS_ID, or SLURM's srun)")
    add_noise_options(p)
    p.add_argument("--json", metavar="OUT.json")
    p.add_argument("--plot", metavar="OUT.png")
    p.set_defaults(func=run)


def _spans(args):
    from kfjax._commands._common import parse_floats
    from kfjax.core.errors import ConfigError

    spans = {}
    ns = []
    for ax, sp, n, opt in ((args.axis, args.span, args.n, "--axis"),
                           (args.axis2, args.span2, args.n2 or args.n, "--axis2")):
        if ax is None:
            if opt == "--axis2" and (args.span2 is not None or args.n2 is not None):
                raise ConfigError("--span2/--n2 need --axis2 INDEX (the second coordinate)")
            continue
        if not 0 <= ax <= 5:
            raise ConfigError(f"{opt} {ax}: the coordinate index must be 0-5 (0-2 gyro, 3-5 "
                              "accelerometer)")
        if sp is None:
            raise ConfigError(f"{opt} {ax} needs its span (--span2 LO,HI)")
        lo, hi = parse_floats(sp, 2, "--span" if opt == "--axis" else "--span2")
        if not lo < hi:
            raise ConfigError(f"span {sp}: LO must be below HI")
        if n < 2:
            raise ConfigError(f"--n/--n2 {n}: a slice needs at least 2 points")
        if ax in spans:
            raise ConfigError(f"--axis2 {ax} is --axis too: give two different coordinates")
        spans[ax] = (lo, hi)
        ns.append(n)
    return spans, ns


def run(args) -> int:
    if args.distributed:  # before any JAX computation
        from kfjax.studies.distributed import initialize

        initialize()
    import jax
    import numpy as np

    from kfjax._commands._calib_common import F_VEL_NOISE_DEFAULT, noise_from_args
    from kfjax._commands._common import load_input, parse_floats, save_figure, write_json
    from kfjax.filter.align import default_init
    from kfjax.filter.kalman import BIAS_NAMES as NAMES
    from kfjax.objective.loss import build_loss_data
    from kfjax.studies.sweep import bias_grid, sweep_loss

    t0 = time.perf_counter()
    x0 = parse_floats(args.x0, 6, "--x0")
    spans, ns = _spans(args)
    if args.chunk < 1:
        from kfjax.core.errors import ConfigError

        raise ConfigError(f"--chunk {args.chunk}: must be a positive number of points")
    cal, nav = load_input(args.cal, args), load_input(args.nav, args)
    init = args.init or default_init(cal, nav)
    noise, noise_info = noise_from_args(args, cal, vel_noise_default=F_VEL_NOISE_DEFAULT)
    data, cfg = build_loss_data(cal, nav, init=init, noise=noise, kf_rate_hz=args.kf_rate_hz,
                                measurements=args.measurements,
                                nav_rate_hz=args.nav_rate_hz, align_window_s=args.align_s,
                                direct=args.direct)
    xs, axes = bias_grid(x0, spans, ns)
    lead = jax.process_index() == 0  # under --distributed, process 0 alone prints and writes
    if lead:
        print(f"sweep: {xs.shape[0]} points on {jax.device_count()} device(s)"
              + (f" in {jax.process_count()} processes" if jax.process_count() > 1 else ""))
    Fv = sweep_loss(xs, data, cfg, chunk=args.chunk, execution=args.execution)
    F = np.asarray(Fv, np.float64)
    k = int(np.nanargmin(F)) if np.any(np.isfinite(F)) else 0
    grid = F.reshape(ns)
    out = {
        "axes": [{"index": int(i), "name": NAMES[i], "unit": UNITS[i], "values": a.tolist()}
                 for i, a in zip(spans, axes, strict=True)],
        "loss_m": [float(v) if np.isfinite(v) else None for v in grid] if grid.ndim == 1 else
                  [[float(v) if np.isfinite(v) else None for v in row] for row in grid],
        "x0": x0, "min_loss_m": float(F[k]), "argmin_x": xs[k].tolist(), "init": init,
        "direct": bool(args.direct), "noise": noise_info, "n_devices": jax.device_count(),
        "chunk": int(args.chunk), "execution": Fv.execution, "n_processes": Fv.n_processes,
        "wall_time_s": time.perf_counter() - t0,
    }
    if not lead:
        return 0
    names = ", ".join(f"{NAMES[i]} = {xs[k][i]:.6g} {UNITS[i]}" for i in spans)
    print(f"F: min {F[k]:.6f} m at {names}; max {np.nanmax(F):.6f} m "
          f"({out['wall_time_s']:.1f} s, {out['execution']})")
    if args.json:
        write_json(args.json, out)
    if args.plot:
        import matplotlib.pyplot as plt

        fig = _figure(out, grid, axes, list(spans))
        save_figure(fig, args.plot)
        plt.close(fig)
    return 0


def _figure(out, grid, axes, idx):
    import matplotlib

    from kfjax.filter.kalman import BIAS_NAMES as NAMES

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    if grid.ndim == 1:
        ax.plot(axes[0], grid, "o-")
        ax.set_xlabel(f"{NAMES[idx[0]]} ({UNITS[idx[0]]})")
        ax.set_ylabel("F (m)")
    else:
        cs = ax.contourf(axes[1], axes[0], grid, levels=20)
        fig.colorbar(cs, ax=ax, label="F (m)")
        ax.set_xlabel(f"{NAMES[idx[1]]} ({UNITS[idx[1]]})")
        ax.set_ylabel(f"{NAMES[idx[0]]} ({UNITS[idx[0]]})")
    ax.set_title("kfjax sweep: F around x0")
    fig.tight_layout()
    return fig
