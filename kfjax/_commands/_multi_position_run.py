"""``kfjax calibrate POSES.mcap --method multi-position``: the run (kept out of calibrate.py).

Multi-position analytic calibration (:func:`kfjax.filter.multi_position.calibrate_multi_position`) of
the static poses in the logs' segments; local normal gravity; JSON as
:meth:`MultiPositionResult.to_dict` (``gyro_bias_deg_per_h`` and ``accel_bias_ug`` are what
``kfjax navigate --biases`` reads).
"""

from __future__ import annotations

import time

import numpy as np


def run_multi_position(args, t0: float | None = None) -> int:
    from kfjax._commands._common import load_input, write_json
    from kfjax.filter.multi_position import calibrate_multi_position

    t0 = time.perf_counter() if t0 is None else t0
    unused = [o for o in ("nav", "holdout", "rotation", "plot") if getattr(args, o, None)]
    if unused:
        from kfjax.core.errors import ConfigError

        raise ConfigError(f"--method multi-position takes the static poses from the logs' "
                          f"segments; --{', --'.join(unused)} do not apply to it")
    logs = [load_input(p, args) for p in args.cal]
    res = calibrate_multi_position(logs)
    out = res.to_dict()
    out["wall_time_s"] = time.perf_counter() - t0
    s = np.asarray(out["accel_scale_factor"])
    print(f"multi-position ({len(res.poses)} poses, Earth rate rule {res.earth_rate_rule}): "
          f"gyro bias [{', '.join(f'{v:.4f}' for v in out['gyro_bias_deg_per_s'])}] deg/s, "
          f"accel bias [{', '.join(f'{v:.5f}' for v in out['accel_bias_m_per_s2'])}] m/s^2, "
          f"accel scale [{', '.join(f'{v:.6f}' for v in s)}], residual "
          f"{out['accel_residual_rms_m_per_s2']:.3g} m/s^2 rms")
    if args.json:
        write_json(args.json, out)
    return 0
