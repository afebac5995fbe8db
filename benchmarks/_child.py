"""The one harness of the benchmarks that measure in fresh subprocesses (so compiled code, caches
and peak memory do not mix): the parent runs ``python SCRIPT ARGS...`` with :func:`run_child`; the
child prints its result as one tagged JSON line with :func:`emit`."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

#: The prefix of the child's result line on its stdout.
TAG = "KFJAX_BENCH_RESULT "


def emit(result) -> None:
    """Print ``result`` (JSON-serialisable) as the child's result line."""
    print(TAG + json.dumps(result), flush=True)


def run_child(script, args, *, env=None, timeout_s: float = 3600.0) -> dict:
    """Run ``python script *args`` and return the dict its :func:`emit` printed, with
    ``part_wall_s`` (the subprocess's wall time, s) added; ``{"error": ...}`` (the exit status and
    the end of stderr, or the timeout) when it printed none."""
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, str(Path(script).resolve()), *map(str, args)],
                              capture_output=True, text=True, env=env, timeout=timeout_s,
                              check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout_s:g} s"}
    wall = time.perf_counter() - t0
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(TAG):
            res = json.loads(line[len(TAG):])
            if isinstance(res, dict):
                res["part_wall_s"] = wall
            return res
    return {"error": f"exit {proc.returncode}: {(proc.stderr or proc.stdout)[-1500:]}",
            "part_wall_s": wall}
