"""Sweeps of the KF-based loss F: batched with ``jax.vmap``, chunked, sharded across devices.

- :func:`sweep_loss` evaluates F (and optionally its gradient) over a batch of bias vectors
  ``xs`` (n, 6) (scaled units: deg/h, micro-g), over a batch of data sets (a stacked
  :class:`~kfjax.objective.loss.LossData`, :func:`stack_loss_data`, e.g. simulated seeds), or both.
- :func:`bias_grid` builds 1-D and 2-D loss-landscape slices around a centre.
- :func:`batched_map` is the engine: the batch is cut into chunks of equal size (the last one padded
  by repeating its final element, so every chunk has the same shape and the function compiles
  once) and each chunk runs with one of the executions of :mod:`kfjax.studies.execution`
  (``"vmap"`` sharded over a 1-D :class:`jax.sharding.Mesh` of the local devices, ``"devices"``,
  ``"lax-map"``, ``"loop"``; ``"auto"`` picks by a measured rule); the broadcast arguments are
  replicated, and the results come back to the host as NumPy arrays.  Memory is bounded by one
  chunk.  Under ``jax.distributed`` each process evaluates its share of the batch and the shares
  are gathered (:mod:`kfjax.studies.distributed`).

A progress bar (tqdm, on stderr) is shown only on a terminal (not under pytest or in a pipe).
On the CPU several host devices need ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` set
before JAX initialises.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from kfjax.core.errors import ConfigError

#: Default chunk (batch elements per compiled call).
DEFAULT_CHUNK = 32


def _show_progress(progress: bool) -> bool | None:
    # True: a bar on a terminal only (the optimisers' rule); False: never
    return None if progress else False


def stack_trees(trees: Sequence):
    """Stack equal-shaped pytrees (e.g. :class:`LossData` of simulated seeds) along a new leading
    batch axis: the ``in_axes=0`` form :func:`jax.vmap` reads."""
    trees = list(trees)
    if not trees:
        raise ConfigError("stack_trees: nothing to stack (an empty list of data sets)")
    shapes = [[np.shape(x) for x in jax.tree_util.tree_leaves(t)] for t in trees]
    for k, s in enumerate(shapes[1:], 1):
        if s != shapes[0]:
            raise ConfigError(f"stack_trees: data set {k} has array shapes {s}, data set 0 has "
                              f"{shapes[0]}: batched data sets need equal lengths (trim the logs)")
    return jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)


#: :func:`stack_trees` for :class:`~kfjax.objective.loss.LossData`: equal-shaped data sets (e.g.
#: simulated seeds) stacked along a new leading axis, for ``sweep_loss(..., data_batched=True)``.
stack_loss_data = stack_trees


def _mesh(devices):
    from kfjax.studies.execution import local_mesh

    return local_mesh(devices)


def _batch_size(tree) -> int:
    sizes = {int(np.shape(x)[0]) for x in jax.tree_util.tree_leaves(tree)}
    if len(sizes) != 1:
        raise ConfigError(f"batched arguments disagree on the batch size: {sorted(sizes)}")
    return sizes.pop()


def _take(tree, lo: int, hi: int, size: int):
    """Rows lo:hi of every leaf, padded to ``size`` rows by repeating the last row."""

    def f(x):
        x = np.asarray(x)[lo:hi]
        if x.shape[0] < size:
            x = np.concatenate([x, np.repeat(x[-1:], size - x.shape[0], axis=0)])
        return x

    return jax.tree_util.tree_map(f, tree)


class SweepValues(np.ndarray):
    """A NumPy array of per-element results (what :func:`sweep_loss` returns) with how they were
    computed: ``execution`` (``"vmap"``, ``"devices"``, ``"lax-map"`` or ``"loop"``, see
    :mod:`kfjax.studies.execution`) and ``n_processes`` (1, or the ``jax.distributed`` processes
    that shared the batch)."""

    execution: str | None
    n_processes: int

    def __new__(cls, values, execution=None, n_processes=1):
        obj = np.asarray(values).view(cls)
        obj.execution, obj.n_processes = execution, int(n_processes)
        return obj

    def __array_finalize__(self, obj):
        self.execution = getattr(obj, "execution", None)
        self.n_processes = getattr(obj, "n_processes", 1)


def batched_map(fn: Callable, batched, broadcast=(), *, chunk: int = DEFAULT_CHUNK, devices=None,
                progress: bool = True, desc: str = "sweep", execution: str = "auto",
                workload: str = "F", distribute: bool = True):
    """``[fn(b_i, *broadcast) for b_i in batched]`` as NumPy arrays; ``batched`` is a pytree
    whose leaves share a leading batch axis, ``broadcast`` (a tuple of pytrees) is the same for
    every element.  ``fn`` must be pure and jit-able; its outputs (a pytree of arrays) get a
    leading batch axis.

    ``execution`` (``"auto"``, ``"vmap"``, ``"devices"``, ``"lax-map"``, ``"loop"``; see
    :mod:`kfjax.studies.execution`; ``"auto"`` applies
    :func:`~kfjax.studies.execution.choose_execution` with ``workload``) over chunks of ``chunk``
    elements on ``devices`` (default this process's local devices).  Under ``jax.distributed``
    with several processes (and ``distribute``), each process evaluates its contiguous share of
    the batch and the shares are gathered, so every process returns the whole result
    (:mod:`kfjax.studies.distributed`).  The execution used: :func:`batched_map_info`."""
    return _map(fn, batched, broadcast, chunk=chunk, devices=devices, progress=progress,
                desc=desc, execution=execution, workload=workload, distribute=distribute)[0]


def batched_map_info(fn: Callable, batched, broadcast=(), **kw):
    """:func:`batched_map` and what ran it: ``(outputs, {"execution", "n_processes",
    "n_devices"})``."""
    return _map(fn, batched, broadcast, **kw)


def _map(fn, batched, broadcast=(), *, chunk=DEFAULT_CHUNK, devices=None, progress=True,
         desc="sweep", execution="auto", workload="F", distribute=True):
    from kfjax.studies import distributed
    from kfjax.studies.execution import check_execution, choose_execution

    check_execution(execution)
    n = _batch_size(batched)
    if n == 0:
        raise ConfigError("batched_map: an empty batch")
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
        raise ConfigError(f"chunk must be a positive int, got {chunk!r}")
    mesh = _mesh(devices)
    n_proc = jax.process_count() if distribute else 1
    lo, hi, share = distributed.share(n, n_proc, jax.process_index() if n_proc > 1 else 0)
    if execution == "auto":
        execution = choose_execution(share, n_devices=mesh.devices.size, workload=workload)
    info = {"execution": execution, "n_processes": n_proc, "n_devices": int(mesh.devices.size)}
    part = batched if n_proc == 1 else _take(batched, min(lo, n - 1), max(hi, min(lo, n - 1) + 1),
                                             share)
    outs = _local_map(fn, part, broadcast, execution=execution, chunk=chunk, mesh=mesh,
                      progress=progress, desc=desc)
    if n_proc > 1:
        outs = distributed.gather_shares(outs, n)
    return outs, info


def _local_map(fn, batched, broadcast, *, execution, chunk, mesh, progress, desc):
    """The batch on this process's devices with one execution (see :func:`batched_map`)."""
    from kfjax.optimise._base import _progress
    from kfjax.studies import execution as ex

    n = _batch_size(batched)
    ndev = mesh.devices.size
    if execution == "loop":
        f = ex.jitted(fn)
        dev = mesh.devices.flat[0]
        bc = jax.device_put(broadcast, dev)
        host = jax.tree_util.tree_map(np.asarray, batched)  # once, not once an element
        bar = _progress(n, desc, _show_progress(progress))
        outs = []
        try:
            for i in range(n):
                el = jax.tree_util.tree_map(lambda x, i=i: x[i], host)
                res = f(jax.device_put(el, dev), *bc)
                outs.append(jax.tree_util.tree_map(np.asarray, res))
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return jax.tree_util.tree_map(lambda *rs: np.stack(rs), *outs)
    size = min(chunk, n)
    if execution in ("vmap", "devices"):
        size = -(-size // ndev) * ndev  # a multiple of the device count
    if execution == "vmap":
        split = NamedSharding(mesh, PartitionSpec("batch"))
        vfn = ex.vmapped(fn, len(broadcast), split)
        bc = jax.device_put(broadcast, NamedSharding(mesh, PartitionSpec()))
    elif execution == "devices":
        split = NamedSharding(mesh, PartitionSpec("batch"))
        vfn = ex.device_mapped(fn, len(broadcast), mesh)
        bc = jax.device_put(broadcast, NamedSharding(mesh, PartitionSpec()))
    else:  # lax-map, on the first device
        split = mesh.devices.flat[0]
        vfn = ex.lax_mapped(fn, len(broadcast))
        bc = jax.device_put(broadcast, split)
    n_chunks = -(-n // size)
    bar = _progress(n_chunks, desc, _show_progress(progress))
    outs = []
    try:
        for c in range(n_chunks):
            lo, hi = c * size, min(n, (c + 1) * size)
            part = jax.device_put(_take(batched, lo, hi, size), split)
            res = vfn(part, *bc)
            outs.append(jax.tree_util.tree_map(lambda r, m=hi - lo: np.asarray(r)[:m], res))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return jax.tree_util.tree_map(lambda *rs: np.concatenate(rs), *outs)


def _loss_fn(cfg, grad: bool, order: str):
    try:
        return _loss_fn_cached(cfg, grad, order)
    except TypeError:  # an unhashable configuration
        return _loss_fn_uncached(cfg, grad, order)


@functools.lru_cache(maxsize=16)
def _loss_fn_cached(cfg, grad: bool, order: str):
    return _loss_fn_uncached(cfg, grad, order)


def _loss_fn_uncached(cfg, grad: bool, order: str):
    from kfjax.objective.loss import loss

    def f(x, d):
        return loss(x, d, cfg)

    if grad:
        f = jax.value_and_grad(f)
    if order == "data":  # batched data first
        return lambda d, x: f(x, d)
    if order == "both":
        return lambda xd: f(*xd)
    return f


def sweep_loss(xs, data, cfg, *, grad: bool = False, data_batched: bool = False,
               chunk: int = DEFAULT_CHUNK, devices=None, progress: bool = True,
               execution: str = "auto"):
    """F (m) over a batch: the :func:`kfjax.loss` of every bias vector and/or data set.

    **Arguments:** ``xs`` bias vectors (n, 6) in scaled units (deg/h, micro-g), or one (6,) with
    ``data_batched``; ``data`` a :class:`LossData` (broadcast to every x) or, with
    ``data_batched=True``, a stacked one (:func:`stack_loss_data`, leading axis n: with ``xs``
    (n, 6) the pairs ``(xs[i], data[i])``, with ``xs`` (6,) the same x on every data set);
    ``cfg`` the :class:`LossConfig`; ``grad`` also return dF/dx (m per scaled unit);
    ``chunk`` the batch elements per compiled call (memory), ``devices`` the local devices to
    use (default all of this process's), ``progress`` a bar on a terminal; ``execution``
    ``"auto"`` (the measured rule, :func:`kfjax.studies.execution.choose_execution`), ``"vmap"``,
    ``"devices"``, ``"lax-map"`` or ``"loop"`` (:mod:`kfjax.studies.execution`; the same numbers
    whichever runs).  Under ``jax.distributed`` with several processes each evaluates its share
    and every process gets the whole result (:mod:`kfjax.studies.distributed`).
    **Returns:** ``F`` (n,), or ``(F (n,), dF/dx (n, 6))`` with ``grad``: :class:`SweepValues`
    (NumPy arrays) whose ``execution`` and ``n_processes`` say how they were computed.
    """
    from kfjax.nav.strapdown import require_float64

    xs = jnp.asarray(xs, jnp.float64)
    require_float64(xs, what="sweep bias vectors")
    kw = dict(chunk=chunk, devices=devices, progress=progress, execution=execution,
              workload="F")
    if not data_batched:
        if xs.ndim != 2 or xs.shape[1] != 6:
            raise ConfigError(f"xs: expected bias vectors of shape (n, 6), got {xs.shape}")
        out, info = _map(_loss_fn(cfg, grad, "x"), xs, (data,), desc="F sweep", **kw)
    elif xs.shape == (6,):
        out, info = _map(_loss_fn(cfg, grad, "data"), data, (xs,), desc="F over data sets", **kw)
    elif xs.ndim != 2 or xs.shape[1] != 6:
        raise ConfigError(f"xs: expected (6,) or (n, 6) with batched data, got {xs.shape}")
    else:
        out, info = _map(_loss_fn(cfg, grad, "both"), (xs, data), (), desc="F over data sets",
                         **kw)

    def wrap(a):
        return SweepValues(a, info["execution"], info["n_processes"])

    return (wrap(out[0]), wrap(out[1])) if grad else wrap(out)


def bias_grid(center, spans, n):
    """Bias vectors of a 1-D or 2-D slice through ``center`` (6,) (scaled units).

    **Arguments:** ``spans`` a mapping ``{index: (lo, hi)}`` of one or two coordinates (0-2 the gyro
    biases, deg/h; 3-5 the accelerometer biases, micro-g) to offsets from the centre (the slice
    runs over ``center[index] + linspace(lo, hi, n)``); ``n`` points per coordinate (an int, or
    one per coordinate).
    **Returns:** ``(xs, axes)``: ``xs`` (prod(n), 6) in C order (the first coordinate slowest:
    ``F.reshape(n1, n2)`` gives ``[i1, i2]``), ``axes`` a list of the absolute coordinate values
    (one array (n_k,) per swept coordinate).
    """
    c = np.asarray(center, np.float64).reshape(-1)
    if c.shape != (6,):
        raise ConfigError(f"bias_grid: center must have 6 values, got {c.shape[0]}")
    items = list(dict(spans).items())
    if len(items) not in (1, 2):
        raise ConfigError(f"bias_grid: give one or two coordinates to sweep, got {len(items)}")
    ns = [int(n)] * len(items) if np.ndim(n) == 0 else [int(v) for v in n]
    if len(ns) != len(items) or min(ns) < 1:
        raise ConfigError(f"bias_grid: n must be a positive int (or one per coordinate), got {n!r}")
    idx = [int(k) for k, _ in items]
    if any(not 0 <= k < 6 for k in idx) or len(set(idx)) != len(idx):
        raise ConfigError(f"bias_grid: coordinates must be distinct indices 0-5, got {idx}")
    axes = []
    for (k, (lo, hi)), m in zip(items, ns, strict=True):
        lo, hi = float(lo), float(hi)
        if not (np.isfinite(lo) and np.isfinite(hi)) or (hi <= lo and m > 1):
            raise ConfigError(f"bias_grid: span of coordinate {k} must be finite with lo < hi, "
                              f"got ({lo}, {hi})")
        axes.append(c[int(k)] + np.linspace(lo, hi, m))
    mesh = np.meshgrid(*axes, indexing="ij")
    xs = np.repeat(c[None, :], mesh[0].size, axis=0)
    for k, m in zip(idx, mesh, strict=True):
        xs[:, k] = m.reshape(-1)
    return xs, axes
