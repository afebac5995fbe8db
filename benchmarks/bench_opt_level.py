"""XLA's CPU optimisation level against compile and run time of F and its gradient (W1).

Issue 16 item 2 asks to compile with the cheapest optimisation level that keeps the run time.
``--xla_backend_optimization_level`` (an ``XLA_FLAGS`` option, process-wide like the whole-loop
option) is set per child process; each level runs ``benchmarks/run.py``'s ``F`` and ``grad``
parts on W1 (20 min calibration + 1 h navigation at 200 Hz, the KF and navigation at 200 Hz)
into an empty persistent cache, the levels interleaved over ``--rounds`` so that the shared
machine's load drifts over all of them alike.  Reported per level: the median over rounds of the
compile time (first call minus a later one) and the run time, with F's value (it must not
change).  The default level (no option) is XLA's own (2 on the CPU).

    python benchmarks/bench_opt_level.py [--levels default,1,0] [--rounds 2] [--json OUT]

(default ``benchmarks/results/bench_opt_level.json``; about 2.5 min a level a round on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", default="default,1,0",
                    help="comma-separated levels; 'default' sets no option (default default,1,0)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_opt_level.json"))
    args = ap.parse_args(argv)
    levels = [None if v == "default" else int(v) for v in args.levels.split(",")]

    import run
    from _machine import load_average, machine_info

    import kfjax

    machine = machine_info()
    rows: dict[str, dict[str, list]] = {}
    with tempfile.TemporaryDirectory(prefix="kfjax-optlevel-") as tmp:
        cal, nav = kfjax.simulate_paper(0, rate_hz=200.0)
        cp, npth = os.path.join(tmp, "cal.mcap"), os.path.join(tmp, "nav.mcap")
        kfjax.save_log(cp, cal)
        kfjax.save_log(npth, nav)
        for r in range(args.rounds):
            for lv in levels:
                name = "default" if lv is None else str(lv)
                for prog in ("F", "grad"):
                    spec = {"cal": cp, "nav": npth, "workload": "W1", "repeat": 2,
                            "cache_dir": os.path.join(tmp, f"cache-{name}-{prog}-{r}"),
                            "xla_optimization_level": lv}
                    res = run._run_child(prog, spec, 3600)
                    if res.get("error"):
                        print(f"level {name} {prog}: {res['error'][:300]}", file=sys.stderr)
                        continue
                    d = rows.setdefault(name, {}).setdefault(prog, [])
                    d.append({"compile_s": res["compile_s"], "time_s": res["time_s"],
                              "value": res.get("F_m", (res.get("grad") or [None])[0])})
                    print(f"round {r} level {name:>7} {prog:<4}: compile {res['compile_s']:.2f} "
                          f"s, run {res['time_s']:.3f} s", flush=True)
    summary = {}
    for name, progs in rows.items():
        summary[name] = {prog: {"compile_s": statistics.median(x["compile_s"] for x in v),
                                "time_s": statistics.median(x["time_s"] for x in v),
                                "value": v[0]["value"], "rounds": len(v)}
                         for prog, v in progs.items()}
    report = {"benchmark": "bench_opt_level", "machine": machine,
              "load_average_end": load_average(), "workload": "W1 (benchmarks/run.py)",
              "rounds": args.rounds, "levels": summary, "per_round": rows}
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    nan = float("nan")
    print(f"\n{'level':>8} {'compile F s':>12} {'F s':>8} {'compile grad s':>15} {'grad s':>8}")
    for name, d in summary.items():
        f, g = d.get("F", {}), d.get("grad", {})
        print(f"{name:>8} {f.get('compile_s', nan):>12.2f} {f.get('time_s', nan):>8.3f} "
              f"{g.get('compile_s', nan):>15.2f} {g.get('time_s', nan):>8.3f}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
