"""How a batch of independent evaluations runs: the execution of sweeps and Monte-Carlo.

:func:`kfjax.sweep_loss` and :func:`kfjax.montecarlo_kf` evaluate one pure function (F, or the
calibration KF) on every element of a batch.  Four executions give the same numbers (each element
is the same computation: ``"devices"``, ``"lax-map"`` and ``"loop"`` bitwise, ``"vmap"`` to
rounding, 1.4e-12 relative on the tiny problem of ``tests/test_sweep.py`` and 2.2e-11 on the
benchmark's) at different speeds:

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
in its docstring and kept in :data:`MEASURED`): on the CPU ``"lax-map"`` with whole-loop
compilation (the default), ``"vmap"`` without it; ``"vmap"`` on an accelerator.
"""

from __future__ import annotations

import functools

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
    ``n_devices`` the local devices the batch may use (not used by the measured CPU rule),
    ``whole_loop`` whether scans are whole-loop compiled (default :func:`whole_loop_on`),
    ``workload`` ``"F"`` (the loss: calibration KF + navigation) or ``"kf"`` (the calibration KF
    alone, Monte-Carlo).
    **Returns:** ``"vmap"``, ``"devices"``, ``"lax-map"`` or ``"loop"``.

    The rule, from ``python benchmarks/bench_sweep.py``
    (``benchmarks/results/sweep_execution.json``: 2-core AMD EPYC shared with other work, load
    average 6-9, float64, jax 0.10.2; batch 32; each configuration in its own process, run twice
    in turn, the candidates timed interleaved; medians; time per evaluation as a fraction of one
    call of the jitted function, and in ms;
    F on the quick workload, 120 s calibration + 300 s navigation with the KF and the navigation
    at 200 Hz; kf the Monte-Carlo's KF on 140 s PSINS logs at 10 Hz):

    - not the CPU (GPU, TPU): ``"vmap"`` (the batch axis is what an accelerator parallelises;
      not measured here);
    - one element: ``"loop"`` (nothing to batch);
    - CPU with whole-loop compilation (the default): ``"lax-map"``.  F: lax-map 0.119 F per
      evaluation (5.9 ms), vmap 0.353 (17.5 ms), loop 1.20 (59.5 ms); kf: lax-map 0.60
      (15.6 ms), vmap 1.33, loop 0.78.  With 2 host devices the map over them ties with lax-map
      (F: devices 0.158, lax-map 0.136; kf: 0.378 and 0.406): on a machine without an idle core
      the second device adds no parallelism, so the device count does not enter the rule
      (``"devices"`` is there to force on a many-core node);
    - CPU without whole-loop compilation (``KFJAX_WHOLE_LOOP=0``): ``"vmap"``.  F: vmap 0.082 F
      per evaluation (17.3 ms), lax-map 0.19 (40 ms), loop 1.04 (219 ms); kf: vmap 0.50, lax-map
      0.69, loop 0.72 (2 host devices: vmap 0.148 and 0.62, the best again).

    The batch size does not change the choice: at batch 8
    (``benchmarks/results/sweep_execution_batch8.json``, one round) lax-map 0.23 F per evaluation
    against vmap 0.33 and a loop 0.98 with whole-loop compilation, vmap 0.19 against lax-map 0.24
    without; at batch 128 (``benchmarks/run.py --quick --parts F,batch``, W2) ``sweep_loss``'s
    lax-map 0.135 F against vmap 0.377.

    A fraction below 1 for a batch of 32 is the work that does not depend on the element (in
    F, the data's preprocessing) done once a batch.  The fastest sweep measured is lax.map of
    the whole-loop-compiled F: 5.9 ms an evaluation against 17.3 ms for vmap without it.
    """
    backend = backend or jax.default_backend()
    del n_devices  # measured: no effect on the CPU (below); kept for the rule's signature
    whole_loop = whole_loop_on() if whole_loop is None else bool(whole_loop)
    if workload not in ("F", "kf"):
        raise ConfigError(f"workload {workload!r}: expected 'F' or 'kf'")
    if backend != "cpu":
        return "vmap"
    if n <= 1:
        return "loop"
    return "lax-map" if whole_loop else "vmap"


#: The figures behind :func:`choose_execution` (``benchmarks/results/sweep_execution.json``):
#: ``{configuration: {workload: {execution: time per evaluation / one jitted call}}}``.
MEASURED: dict = {
    "whole_loop_on_devices_1": {"F": {"vmap": 0.353, "lax-map": 0.119, "loop": 1.197},
                                "kf": {"vmap": 1.328, "lax-map": 0.603, "loop": 0.780}},
    "whole_loop_on_devices_2": {"F": {"vmap": 0.336, "devices": 0.158, "lax-map": 0.136,
                                      "loop": 0.967},
                                "kf": {"vmap": 0.747, "devices": 0.378, "lax-map": 0.406,
                                       "loop": 0.529}},
    "whole_loop_off_devices_1": {"F": {"vmap": 0.082, "lax-map": 0.190, "loop": 1.038},
                                 "kf": {"vmap": 0.500, "lax-map": 0.685, "loop": 0.722}},
    "whole_loop_off_devices_2": {"F": {"vmap": 0.148, "devices": 0.179, "lax-map": 0.155,
                                       "loop": 1.112},
                                 "kf": {"vmap": 0.619, "devices": 0.686, "lax-map": 0.677,
                                        "loop": 0.957}},
}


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
