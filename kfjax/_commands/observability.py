"""``kfjax observability LOG|SCENARIO``: which of the calibration filter's 12 states the static
positions of a data set make observable (the paper's PWCS rank and SVD degree of observability,
:mod:`kfjax.filter.observability`)."""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = (
    "The piece-wise constant system (PWCS) observability analysis of the paper's Section 2 for "
    "calibration data: the rank of the observability matrix of each static position and of the "
    "whole sequence (of 12 states), and the SVD degree of observability of each state (0: not "
    "observable; 1: the best observed). The input is a log (or several separate static logs, "
    "linked by --rotation) or a simulator scenario (with --set/--seed, as 'kfjax simulate'; "
    "'paper' analyses its calibration log). The ranks are exact (structural): with the full "
    "zero-velocity measurement one static position has rank 9 (the paper's 7 counts the "
    "horizontal velocity only: --measurements horizontal-velocity) and two positions about the "
    "vertical rank 12, eps_z observable only through the Earth rate's slow coupling (its degree "
    "is the smallest)."
)


def register(subparsers) -> None:
    from kfjax.filter.observability import ANALYSIS_MEASUREMENTS

    p = subparsers.add_parser(
        "observability", help="PWCS rank and SVD degree of observability of the KF's states",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", metavar="LOG|SCENARIO",
                   help="calibration log(s) (MCAP, CSV, ...) or one simulator scenario name")
    p.add_argument("--measurements", default="velocity", choices=ANALYSIS_MEASUREMENTS,
                   help="the filter's measurements (default velocity: the paper's zero-velocity "
                        "update; velocity+earth-rate adds the static gyro output against the "
                        "known Earth rate; horizontal-velocity: the classic alignment model)")
    p.add_argument("--rotation", action="append", default=None, metavar="AXIS,ANGLE_DEG",
                   help="relative rotation between consecutive separate logs (as calibrate)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario setting, as 'kfjax simulate --set' (a scenario input only)")
    p.add_argument("--seed", type=int, default=0, help="scenario seed (default 0)")
    p.add_argument("--json", metavar="OUT.json", help="write the result as JSON")
    from kfjax._commands._calib_common import add_model_option

    add_model_option(p, analysis=True)
    p.set_defaults(func=run)


def _scenario_logs(name: str, args):
    from kfjax._commands.simulate import _SCENARIO_KEYS, build, simulate_from_cli

    if name not in _SCENARIO_KEYS:
        return None
    params, errors = build(name, args.seed, args.sets)
    return [log for _, log in simulate_from_cli(name, args.seed, params, errors)][:1]


def run(args) -> int:
    from kfjax._commands._calib_common import parse_rotation
    from kfjax._commands._common import load_input, write_json
    from kfjax.core.errors import ConfigError
    from kfjax.filter.observability import analyse_logs

    logs = None
    if len(args.inputs) == 1 and not Path(args.inputs[0]).exists():
        logs = _scenario_logs(args.inputs[0], args)
    if logs is None:
        if args.sets:
            raise ConfigError("--set applies to a scenario input, not to log files")
        logs = [load_input(p, args) for p in args.inputs]
    rotations = None if args.rotation is None else [parse_rotation(r) for r in args.rotation]
    res = analyse_logs(logs, rotations, args.measurements, model=args.model)
    print(f"observability ({res.measurements}; model {res.model}; {res.n_positions} static "
          f"position(s), latitude {res.latitude_deg:.4f} deg): rank {res.rank} of "
          f"{len(res.state_names)} (per position: "
          f"{', '.join(str(r) for r in res.rank_per_position)})")
    w = max(8, *(len(n) + 1 for n in res.state_names))
    print(f"  {'state':<{w}}{'degree':>10}")
    for name, v in res.degree_of_observability.items():
        print(f"  {name:<{w}}{v:>10.4g}{'   not observable' if v == 0.0 else ''}")
    if args.json:
        write_json(args.json, res.to_dict())
        print(f"wrote {args.json}")
    return 0
