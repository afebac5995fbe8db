"""kfjax.core.export_cache: the traced program of F and its gradient kept on disk by a first
process and loaded by a later one, with the same numbers bit for bit, in subprocesses with their
own cache folder (the suite itself runs with a session cache of its own, tests/conftest.py)."""

import json
import os
import subprocess
import sys

SCRIPT = r"""
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import kfjax
from kfjax.core import export_cache
from kfjax.objective.loss import loss, loss_and_grad_jit, loss_jit
kfjax.enable_compile_cache(sys.argv[1])
exported = []
real_export = jax.export.export
def counting_export(*a, **k):
    exported.append(1)
    return real_export(*a, **k)
jax.export.export = counting_export
cal, nav = kfjax.simulate_paper(0, rate_hz=10.0, calibration_duration_s=120.0,
                                navigation_duration_s=60.0)
data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=10.0, nav_rate_hz=10.0)
x = jnp.asarray([0.01, -0.02, 0.005, 30.0, -20.0, 10.0])
F = loss_jit(x, data, cfg)
val, g = loss_and_grad_jit(x, data, cfg)
pval, pg = jax.jit(jax.value_and_grad(loss), static_argnums=2)(x, data, cfg)
# under another transformation the plain jit runs (no export of a batched program)
Fv = jax.vmap(loss_jit, in_axes=(0, None, None))(jnp.stack([x, x]), data, cfg)
folder = export_cache.export_cache_dir()
files = sorted(os.listdir(folder)) if folder is not None and folder.is_dir() else []
print(json.dumps({"F": float(F).hex(), "val": float(val).hex(),
                  "g": [float(v).hex() for v in g], "plain_val": float(pval).hex(),
                  "plain_g": [float(v).hex() for v in pg], "Fv": [float(v).hex() for v in Fv],
                  "files": files, "exports": len(exported),
                  "folder": None if folder is None else str(folder),
                  "mtimes": [os.stat(os.path.join(folder, f)).st_mtime_ns for f in files]}))
"""


def _run(folder, **env_extra):
    env = dict(os.environ, JAX_PLATFORMS="cpu", **env_extra)
    env.pop("KFJAX_COMPILE_CACHE", None)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)  # the suite's own session cache (conftest.py)
    if "KFJAX_EXPORT_CACHE" not in env_extra:
        env.pop("KFJAX_EXPORT_CACHE", None)
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(folder)], capture_output=True,
                       text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_later_process_loads_the_traced_program_with_the_same_numbers(tmp_path):
    folder = tmp_path / "cache"
    first = _run(folder)
    assert first["folder"] == str(folder / "kfjax-export")
    assert first["exports"] == 2 and len(first["files"]) == 2, first["files"]
    assert {f.split("-")[0] for f in first["files"]} == {"loss", "loss_and_grad"}
    # the exported program gives what the plain jit gives, bit for bit
    assert first["val"] == first["plain_val"] == first["F"]
    assert first["g"] == first["plain_g"]
    # (a batched program reassociates: equal to 1e-10 of this small F, 0.018 m)
    assert all(abs(float.fromhex(v) / float.fromhex(first["F"]) - 1.0) < 1e-10
               for v in first["Fv"])
    second = _run(folder)
    assert second["exports"] == 0  # nothing traced again: both programs came from the folder
    assert second["files"] == first["files"] and second["mtimes"] == first["mtimes"]
    for k in ("F", "val", "g", "plain_g", "Fv"):
        assert second[k] == first[k], k
    # a damaged file is exported again and replaced
    damaged = folder / "kfjax-export" / first["files"][1]
    damaged.write_bytes(b"not a program")
    third = _run(folder)
    assert third["exports"] == 1 and third["g"] == first["g"]
    assert damaged.stat().st_size > 1000


def test_off_with_the_environment_variable(tmp_path):
    out = _run(tmp_path / "cache", KFJAX_EXPORT_CACHE="0")
    assert out["folder"] is None and out["exports"] == 0
    assert out["val"] == out["plain_val"] and out["g"] == out["plain_g"]
    assert not (tmp_path / "cache" / "kfjax-export").exists()
