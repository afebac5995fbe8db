"""How a batch of independent evaluations runs: the execution of sweeps and Monte-Carlo.

:func:`kfjax.sweep_loss` and :func:`kfjax.montecarlo_kf` evaluate one pure function (F, or the
calibration KF) on every element of a batch.  Four executions give the same numbers (each element
is the same computation; tested to 1e-12 relative in ``tests/test_sweep.py``) at different speeds:

- ``"vmap"``: ``jax.jit(jax.vmap(fn))`` over chunks of ``chunk`` elements, each chunk sharded over
  the local devices (``NamedSharding``, ``PartitionSpec("batch")``);
- ``"devices"``: the same chunks split over the local devices with :func:`jax.shard_map`, each
  device running ``lax.map`` over its share: one unbatched evaluation at a time per device, so a
  whole-loop-compiled (hoisted) scan stays one kernel and the devices (CPU host devices: one core
  each) run side by side;
- ``"lax-map"``: ``jax.jit(lax.map(fn))`` over each chunk on one device (one compiled call a
  chunk, the elements in turn);
- ``"loop"``: a Python loop of ``jax.jit(fn)``, one element a call, on one device.

``"auto"`` (the default) picks one by :func:`choose_execution`, the rule measured by
``benchmarks/bench_sweep.py`` (``benchmarks/results/sweep_execution.json``; the figures are cited
in its docstring).
"""

from __future__ import annotations

import functools
import os

import jax
import numpy as np

from kfjax.core.errors import ConfigError

#: The executions a user may force; ``"auto"`` applies :func:`choose_execution`.
EXECUTIONS = ("auto", "vmap", "loop", "lax-map", "devices")


def check_execution(execution) -> str:
    """``execution`` if it is one of :data:`EXECUTIONS`, else a :class:`ConfigError`."""
    if execution not in EXECUTIONS:
        raise ConfigError(f"execution {execution!r}: expected one of {', '.join(EXECUTIONS)}")
    return execution


def whole_loop_on() -> bool:
    """Whether this process runs with whole-loop compilation (:mod:`kfjax.core.whole_loop`: the
    option in ``XLA_FLAGS``, read when the CPU backend started)."""
    from kfjax.core import whole_loop

    return whole_loop.requested() and whole_loop.STATUS != "too-late"


def choose_execution(n: int, *, backend: str | None = None, n_devices: int | None = None,
                     whole_loop: bool | None = None, workload: str = "F") -> str:
    """The execution ``"auto"`` uses for a batch of ``n`` elements: the measured rule.

    **Arguments:** ``n`` the batch size; ``backend`` (default ``jax.default_backend()``),
    ``n_devices`` the local devices the batch may use (default ``jax.local_device_count()``),
    ``whole_loop`` whether scans are whole-loop compiled (default :func:`whole_loop_on`),
    ``workload`` ``"F"`` (the loss: calibration KF + navigation) or ``"kf"`` (the calibration KF
    alone, Monte-Carlo).
    **Returns:** ``"vmap"``, ``"devices"``, ``"lax-map"`` or ``"loop"``.

    The rule (``benchmarks/bench_sweep.py``, 2-core CPU, float64, jax 0.10.2, quick workload;
    medians of interleaved repeats on a shared machine; ``benchmarks/results/sweep_execution.json``;
    time per evaluation over one jitted F):

    - not the CPU (GPU, TPU): ``"vmap"`` (the batch axis is what an accelerator parallelises;
      not measured here);
    - one element: ``"loop"`` (nothing to batch);
    - CPU without whole-loop compilation: ``"vmap"``, sharded over the devices (the step cost is
      kernel launches, which vmap shares among the batch: vmap of 128 0.43-0.82 F per
      evaluation on one device, issue 16; this benchmark: see :data:`MEASURED`);
    - CPU with whole-loop compilation and several local devices: ``"devices"`` (each device a
      hoisted F at a time: about 1/n_devices F per evaluation on idle cores, where vmap of the
      hoisted loop costs 1.4-1.5 F, more than a loop);
    - CPU with whole-loop compilation on one device: ``"lax-map"`` (one call a chunk; the
      same per evaluation as the loop within noise, without a dispatch per point).
    """
    backend = backend or jax.default_backend()
    n_devices = jax.local_device_count() if n_devices is None else int(n_devices)
    whole_loop = whole_loop_on() if whole_loop is None else bool(whole_loop)
    if workload not in ("F", "kf"):
        raise ConfigError(f"workload {workload!r}: expected 'F' or 'kf'")
    if backend != "cpu":
        return "vmap"
    if n <= 1:
        return "loop"
    if not whole_loop:
        return "vmap"
    if n_devices > 1:
        return "devices"
    return "lax-map"


#: The benchmark's figures behind :func:`choose_execution` (filled in from
#: ``benchmarks/results/sweep_execution.json``; per evaluation over one jitted F).
MEASURED: dict = {}


def local_mesh(devices=None):
    """A 1-D mesh (axis ``"batch"``) of ``devices`` (default this process's local devices)."""
    from jax.sharding import Mesh

    devs = list(jax.local_devices() if devices is None else devices)
    if not devs:
        raise ConfigError("devices: an empty list")
    return Mesh(np.array(devs), ("batch",))


def _cached(builder):
    """``builder(fn, ...)`` memoised on its (hashable) arguments, built afresh when unhashable."""
    cached = functools.lru_cache(maxsize=32)(builder)

    @functools.wraps(builder)
    def get(*args):
        try:
            return cached(*args)
        except TypeError:  # an unhashable function or argument
            return builder(*args)

    return get


@_cached
def vmapped(fn, n_broadcast: int, split):
    """``jit(vmap(fn))`` with the batch axis sharded as ``split``."""
    return jax.jit(jax.vmap(fn, in_axes=(0,) + (None,) * n_broadcast), out_shardings=split)


@_cached
def lax_mapped(fn, n_broadcast: int):
    """``jit(lax.map(fn))`` over the leading axis of the first argument."""

    def run(batch, *bc):
        return jax.lax.map(lambda b: fn(b, *bc), batch)

    return jax.jit(run)


@_cached
def device_mapped(fn, n_broadcast: int, mesh):
    """``shard_map`` over ``mesh``'s ``"batch"`` axis of ``lax.map(fn)``: each device maps its
    share of the batch, one element at a time."""
    from jax.sharding import PartitionSpec as P

    def run(batch, *bc):
        return jax.lax.map(lambda b: fn(b, *bc), batch)

    sm = jax.shard_map(run, mesh=mesh, in_specs=(P("batch"),) + (P(),) * n_broadcast,
                       out_specs=P("batch"), check_vma=False)
    return jax.jit(sm)


@_cached
def jitted(fn):
    """``jax.jit(fn)`` (one element a call)."""
    return jax.jit(fn)


def host_device_flag(xla_flags: str, count: int | None = None) -> str:
    """``xla_flags`` with ``--xla_force_host_platform_device_count`` (default the CPU count)
    added, unless it names a count already (the user's value wins): several CPU host devices, for
    ``"devices"`` and a sharded ``"vmap"``.  Only effective before jax's CPU backend starts."""
    if "xla_force_host_platform_device_count" in xla_flags:
        return xla_flags
    count = int(count or os.cpu_count() or 1)
    return f"{xla_flags} --xla_force_host_platform_device_count={count}".strip()
