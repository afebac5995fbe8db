"""kfjax.enable_compile_cache: compiled programs written to a folder and loaded by a later
process (in subprocesses with their own environment: the suite itself runs with a temporary session
cache of its own, tests/conftest.py)."""

import json
import os
import subprocess
import sys

SCRIPT = r"""
import json, os, sys
import jax
import kfjax
out = {}
events = []
jax.monitoring.register_event_listener(lambda name, **kw: events.append(name))
os.environ["KFJAX_COMPILE_CACHE"] = "off"
out["off"] = kfjax.enable_compile_cache()
os.environ["KFJAX_COMPILE_CACHE"] = sys.argv[1]
out["dir"] = str(kfjax.enable_compile_cache())
out["again"] = str(kfjax.enable_compile_cache("/elsewhere"))  # a configured folder is kept
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
from jax.experimental.compilation_cache import compilation_cache as cc
cc.reset_cache()
f = jax.jit(lambda x: jax.numpy.sin(x) * 3.0 + 1.0)
out["value"] = float(f(0.5))
out["files"] = sorted(os.listdir(sys.argv[1]))
out["hits"] = sum(1 for e in events if e.endswith("compilation_cache/cache_hits"))
print(json.dumps(out))
"""


def _run(folder):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("KFJAX_COMPILE_CACHE", None)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)  # the suite's own session cache (conftest.py)
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(folder)], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_programs_are_written_and_a_configured_folder_is_kept(tmp_path):
    folder = tmp_path / "cache"
    first = _run(folder)
    assert first["off"] is None
    assert first["dir"] == str(folder) and first["again"] == str(folder)
    entries = [f for f in first["files"] if f.endswith("-cache")]
    assert any(f.startswith("jit__lambda") for f in entries), first["files"]
    assert first["hits"] == 0
    second = _run(folder)  # the same program loaded from the folder: same value, no new entry
    assert second["hits"] >= 1
    assert second["value"] == first["value"]
    assert [f for f in second["files"] if f.endswith("-cache")] == entries
