"""Whole-loop compilation (kfjax.core.whole_loop): the XLA_FLAGS handling, and F, its gradient
and a vmap of F equal with and without the option, each computed in its own process (XLA reads
the option once, when its backend starts)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kfjax.core import whole_loop


def compute() -> dict:
    """F, grad F and vmap F on a small paper-geometry log with fine alignment (the KF at 2 Hz on
    10 Hz data: preintegrated steps; the navigation at 10 Hz: one-sample steps), with the option's
    state; run here and, without the option, in a subprocess."""
    import jax
    import jax.numpy as jnp

    from kfjax.objective.loss import build_loss_data, loss
    from kfjax.sim import ImuErrorModel, simulate_paper

    jax.config.update("jax_enable_x64", True)
    err = ImuErrorModel(gyro_bias_deg_per_h=(0.01, -0.02, 0.03), accel_bias_ug=(50, -40, 30),
                        arw_deg_per_sqrt_h=0.003, vrw_ug_per_sqrt_hz=20.0)
    cal, nav = simulate_paper(3, errors=err, rate_hz=10.0, static1_s=60.0, rotation_s=18.0,
                              static2_s=60.0, navigation_duration_s=120.0)
    data, cfg = build_loss_data(cal, nav, init="fine", kf_rate_hz=2.0, nav_rate_hz=10.0,
                                align_window_s=30.0)
    x = jnp.array([0.005, -0.01, 0.02, 30.0, -20.0, 10.0])
    f, g = jax.jit(jax.value_and_grad(loss), static_argnums=2)(x, data, cfg)
    xs = x[None] * jnp.linspace(0.0, 2.0, 4)[:, None]
    v = jax.jit(jax.vmap(loss, in_axes=(0, None, None)), static_argnums=2)(xs, data, cfg)
    return {"status": whole_loop.STATUS, "flags": os.environ.get("XLA_FLAGS", ""),
            "fine": {"F": float(f), "grad": [float(a) for a in g], "vmap": [float(a) for a in v]}}


SCRIPT = f"""
import json, sys
import kfjax
sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
from test_whole_loop import compute
print("RESULT " + json.dumps(compute()))
"""


def _start(env_extra):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", whole_loop.ENV)}
    env.update(env_extra)
    return subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _result(proc):
    out, err = proc.communicate(timeout=500)
    assert proc.returncode == 0, err[-3000:]
    line = [ln for ln in out.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


@pytest.mark.slow
def test_same_values_with_and_without_whole_loop_compilation():
    """The suite's own process has the option (kfjax was imported before jax computed); a
    subprocess with ``KFJAX_WHOLE_LOOP=0`` runs without it, at the same time."""
    proc = _start({whole_loop.ENV: "0"})
    on = compute()
    off = _result(proc)
    assert on["status"] in ("set", "given") and whole_loop.OPTION in on["flags"]
    assert off["status"] == "disabled" and whole_loop.OPTION not in off["flags"]
    for key in ("F", "grad", "vmap"):
        a, b = np.asarray(on["fine"][key]), np.asarray(off["fine"][key])
        # F and each F of the vmap relative to itself; the gradient relative to its largest
        # component (a component 1e-5 of the largest carries the rounding of the larger terms).
        # The two programs round differently and the closed-loop filter carries rounding along
        # its steps: measured 1.6e-13 (F), 1.8e-13 (grad) and up to 2.0e-12 (the vmap, batched
        # differently again); with the noise from the data's motion-aware estimator (a slightly
        # different Q, so other roundings) 3.4e-13 (F) and 1.4e-11 (grad).  The bound is 1e-10:
        # a difference in what is computed shows at 1e-6 and beyond
        scale = np.max(np.abs(b)) if key == "grad" else np.abs(b)
        rel = np.max(np.abs(a - b) / scale)
        print(f"{key}: {a}, relative difference {rel:.1e}")
        assert np.all(np.isfinite(a)) and np.all(a != 0.0)
        assert rel <= 1e-10


def test_flag_string_handling():
    entry = f"{whole_loop.OPTION}={whole_loop.THRESHOLD_BYTES}"
    assert whole_loop.with_option("") == f"--xla_backend_extra_options={entry}"
    assert (whole_loop.with_option("--xla_dump_to=/tmp/x")
            == f"--xla_dump_to=/tmp/x --xla_backend_extra_options={entry}")
    assert (whole_loop.with_option("--xla_backend_extra_options=a=1 --b")
            == f"--xla_backend_extra_options=a=1,{entry} --b")
    given = f"--xla_backend_extra_options={whole_loop.OPTION}=5"
    assert whole_loop.with_option(given) == given  # the user's own value wins
    for flags in ("", "--xla_dump_to=/tmp/x", "--xla_backend_extra_options=a=1 --b"):
        assert whole_loop.without_option(whole_loop.with_option(flags)) == flags


def test_too_late_is_said_once_and_the_user_value_kept(monkeypatch, capsys):
    """The suite's own process: kfjax was imported before any computation, so the option is on;
    once jax has started, configure() cannot set it and says how, in one line."""
    assert whole_loop.STATUS in ("set", "given")
    assert whole_loop.requested()
    monkeypatch.setenv("XLA_FLAGS", "")
    monkeypatch.delenv(whole_loop.ENV, raising=False)
    import jax.numpy as jnp

    float(jnp.ones(1)[0])  # the backend has started
    assert whole_loop.configure() == "too-late"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "XLA_FLAGS=" in err[0] and whole_loop.ENV in err[0]
    monkeypatch.setenv(whole_loop.ENV, "off")
    assert whole_loop.configure() == "disabled"
    monkeypatch.delenv(whole_loop.ENV)
    monkeypatch.setenv("XLA_FLAGS", f"--xla_backend_extra_options={whole_loop.OPTION}=7")
    assert whole_loop.configure() == "given"
