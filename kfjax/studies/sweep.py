"""Sweeps of the KF-based loss F: batched with ``jax.vmap``, chunked, sharded across devices.

- :func:`sweep_loss` evaluates F (and optionally its gradient) over a batch of bias vectors
  ``xs`` (n, 6) (scaled units: deg/h, micro-g), over a batch of data sets (a stacked
  :class:`~kfjax.objective.loss.LossData`, :func:`stack_loss_data`, e.g. simulated seeds), or both.
- :func:`bias_grid` builds 1-D and 2-D loss-landscape slices around a centre.
- :func:`batched_map` is the engine: the batch is cut into chunks of equal size (the last one padded
  by repeating its final element, so every chunk has the same shape and the function compiles
  once), each chunk is placed on a 1-D :class:`jax.sharding.Mesh` of the devices with its batch
  axis split (:class:`~jax.sharding.NamedSharding`, ``PartitionSpec("batch")``; the chunk size is
  rounded up to a multiple of the device count), the broadcast arguments are replicated, and the
  results come back to the host as NumPy arrays.  Memory is bounded by one chunk.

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
from jax.sharding import Mesh, NamedSharding, PartitionSpec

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
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise ConfigError("devices: an empty list")
    return Mesh(np.array(devs), ("batch",))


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


def batched_map(fn: Callable, batched, broadcast=(), *, chunk: int = DEFAULT_CHUNK, devices=None,
                progress: bool = True, desc: str = "sweep"):
    """``[fn(b_i, *broadcast) for b_i in batched]`` as NumPy arrays, with ``jax.vmap`` over chunks
    of ``batched`` (a pytree whose leaves share a leading batch axis) sharded across ``devices``
    (default ``jax.devices()``); ``broadcast`` (a tuple of pytrees) is replicated.  ``fn`` must be
    pure and jit-able; its outputs (a pytree of arrays) get a leading batch axis."""
    mesh = _mesh(devices)
    ndev = mesh.devices.size
    n = _batch_size(batched)
    if n == 0:
        raise ConfigError("batched_map: an empty batch")
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ConfigError(f"chunk must be a positive int, got {chunk!r}")
    size = min(chunk, n)
    size = -(-size // ndev) * ndev  # a multiple of the device count
    split = NamedSharding(mesh, PartitionSpec("batch"))
    repl = NamedSharding(mesh, PartitionSpec())
    vfn = _vmapped(fn, len(broadcast), split)
    bc = jax.device_put(broadcast, repl)
    from kfjax.optimise._base import _progress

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


def _vmapped_uncached(fn, n_broadcast: int, split):
    return jax.jit(jax.vmap(fn, in_axes=(0,) + (None,) * n_broadcast), out_shardings=split)


@functools.lru_cache(maxsize=32)
def _vmapped_cached(fn, n_broadcast: int, split):
    return _vmapped_uncached(fn, n_broadcast, split)


def _vmapped(fn, n_broadcast: int, split):
    """The jitted vmap of ``fn``, reused across calls (no retracing for the same shapes)."""
    try:
        return _vmapped_cached(fn, n_broadcast, split)
    except TypeError:  # an unhashable function
        return _vmapped_uncached(fn, n_broadcast, split)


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
               chunk: int = DEFAULT_CHUNK, devices=None, progress: bool = True):
    """F (m) over a batch: the :func:`kfjax.loss` of every bias vector and/or data set.

    **Arguments:** ``xs`` bias vectors (n, 6) in scaled units (deg/h, micro-g), or one (6,) with
    ``data_batched``; ``data`` a :class:`LossData` (broadcast to every x) or, with
    ``data_batched=True``, a stacked one (:func:`stack_loss_data`, leading axis n: with ``xs``
    (n, 6) the pairs ``(xs[i], data[i])``, with ``xs`` (6,) the same x on every data set);
    ``cfg`` the :class:`LossConfig`; ``grad`` also return dF/dx (m per scaled unit);
    ``chunk`` the batch elements per compiled call (memory), ``devices`` the devices to shard the
    batch over (default all), ``progress`` a bar on a terminal.
    **Returns:** ``F`` (n,) NumPy, or ``(F (n,), dF/dx (n, 6))`` with ``grad``.
    """
    from kfjax.nav.strapdown import require_float64

    xs = jnp.asarray(xs, jnp.float64)
    require_float64(xs, what="sweep bias vectors")
    if not data_batched:
        if xs.ndim != 2 or xs.shape[1] != 6:
            raise ConfigError(f"xs: expected bias vectors of shape (n, 6), got {xs.shape}")
        return batched_map(_loss_fn(cfg, grad, "x"), xs, (data,), chunk=chunk, devices=devices,
                           progress=progress, desc="F sweep")
    if xs.shape == (6,):
        return batched_map(_loss_fn(cfg, grad, "data"), data, (xs,), chunk=chunk,
                           devices=devices, progress=progress, desc="F over data sets")
    if xs.ndim != 2 or xs.shape[1] != 6:
        raise ConfigError(f"xs: expected (6,) or (n, 6) with batched data, got {xs.shape}")
    return batched_map(_loss_fn(cfg, grad, "both"), (xs, data), (), chunk=chunk, devices=devices,
                       progress=progress, desc="F over data sets")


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
