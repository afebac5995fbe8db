"""``lax.scan`` with nested checkpointing, so reverse-mode memory does not grow with every step.

A scan of ``n`` steps is split into ``n // chunk`` chunks; each chunk's inner scan is wrapped in
``jax.checkpoint``, so the backward pass stores only the carry at chunk boundaries (plus the
outputs) and recomputes the inside of one chunk at a time.  With ``chunk ~ sqrt(n)`` the stored
residuals fall from O(n) to O(sqrt(n)) step-states for roughly one extra forward pass.  Forward
evaluation and forward-mode AD (``jax.jvp``/``jax.jacfwd``) are unaffected.

Each step is also wrapped in ``jax.checkpoint``: the backward pass recomputes one step from its
carry instead of stacking every intermediate of every step.  On the CPU that halves the gradient
time of the strapdown scan (measured 28.5 -> 13.7 us/step, 2-core machine): stacking ~100 small
residual arrays per step costs more than recomputing the step.

The ``n mod chunk`` steps left after the whole chunks run as one more plain scan: padding the last
chunk with masked steps instead (a ``where`` over the whole carry at every step) doubled the time
of the calibration filter's step (measured 8 -> 16 us).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax import lax

#: XLA options for kfjax's own compiled entry points (``jax.jit(..., compiler_options=...)``): on
#: the CPU, XLA hands tiny matrix products to the YNNPACK library, one call each; inside a scan
#: step of 3x3 and 12x12 matrices its per-call overhead outweighs the arithmetic (measured: the
#: landed KF step 11.4 -> 8.3 us, the block-structured one 7.3 -> 5.2 us; benchmarks/bench_speed.py).
#: Per executable, so a user's own ``jax.jit`` and XLA flags are left alone.  Only with a jax whose
#: XLA has the option (checked with 0.10.2; an older XLA refuses an unknown option at compile time).
CPU_COMPILER_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": ""}


def _xla_knows_ynn_option() -> bool:
    try:
        major, minor = (int(p) for p in jax.__version__.split(".")[:2])
    except ValueError:  # pragma: no cover - a development version string
        return False
    return (major, minor) >= (0, 10)

#: Below this many steps ``"auto"`` checkpointing uses a plain scan.
AUTO_CHECKPOINT_MIN_STEPS = 4096


def auto_chunk(n_steps: int) -> int | None:
    """The chunk length ``"auto"`` picks for long scans (None below
    :data:`AUTO_CHECKPOINT_MIN_STEPS`: no checkpointing): the divisor of ``n`` nearest
    ``sqrt(n)`` within a factor of two of it, so that no remainder scan is needed (one step body
    less to compile and differentiate), else ``ceil(sqrt(n))``."""
    if n_steps < AUTO_CHECKPOINT_MIN_STEPS:
        return None
    root = math.sqrt(n_steps)
    lo, hi = max(1, math.ceil(root / 2)), math.floor(2 * root)
    c = int(round(root))
    for off in range(0, max(c - lo, hi - c) + 1):
        for d in (c - off, c + off):
            if lo <= d <= hi and n_steps % d == 0:
                return d
    return int(math.ceil(root))


def _leading_length(xs) -> int:
    leaves = jax.tree_util.tree_leaves(xs)
    if not leaves:
        raise ValueError("checkpointed_scan needs at least one scanned input")
    return int(leaves[0].shape[0])


def checkpointed_scan(
    f: Callable[[Any, Any], tuple[Any, Any]],
    init,
    xs,
    *,
    chunk: int | str | None = "auto",
    unroll: int = 1,
    step_checkpoint: bool = True,
):
    """Like ``lax.scan(f, init, xs)`` but with nested ``sqrt(n)`` checkpointing.

    **Arguments:**

    - ``f``: the step, ``(carry, x) -> (carry, y)``.
    - ``init``: the initial carry (a pytree).
    - ``xs``: the scanned inputs (a pytree of arrays with equal leading length ``n``).
    - ``chunk``: steps per checkpointed chunk; ``"auto"`` (``ceil(sqrt(n))`` when ``n >= 4096``),
      an int, or ``None`` for a plain scan.
    - ``unroll``: passed to the inner ``lax.scan`` (keep <= 4 on the CPU).
    - ``step_checkpoint``: also rematerialise each step in the backward pass (default True).

    **Returns:** ``(final_carry, ys)`` exactly as ``lax.scan``.
    """
    n = _leading_length(xs)
    if step_checkpoint:
        f = jax.checkpoint(f, prevent_cse=False)
    if chunk == "auto":
        chunk = auto_chunk(n)
    if chunk is None or chunk >= n:
        return lax.scan(f, init, xs, unroll=unroll)
    chunk = int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    n_outer, n_rem = divmod(n, chunk)
    n_main = n_outer * chunk

    def inner(carry, xs_chunk):
        return lax.scan(f, carry, xs_chunk, unroll=unroll)

    xs_main = jax.tree_util.tree_map(
        lambda x: x[:n_main].reshape((n_outer, chunk) + x.shape[1:]), xs
    )
    carry, ys = lax.scan(jax.checkpoint(inner, prevent_cse=False), init, xs_main)
    ys = jax.tree_util.tree_map(lambda y: y.reshape((n_main,) + y.shape[2:]), ys)
    if n_rem:
        # the last n_rem < chunk steps: one more plain scan (no padded, masked steps)
        carry, ys_rem = lax.scan(f, carry, jax.tree_util.tree_map(lambda x: x[n_main:], xs),
                                 unroll=unroll)
        ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b], axis=0), ys, ys_rem)
    return carry, ys


def jit_scan_program(fun: Callable, static_argnums=(), *, cache_name: str | None = None,
                     out_structure: Callable | None = None) -> Callable:
    """``jax.jit(fun)`` with :data:`CPU_COMPILER_OPTIONS` (for the package's compiled entry points
    whose bodies are long scans of small-matrix steps).  With ``cache_name`` (and
    ``out_structure``, the output's tree structure from the arguments) the traced program is also
    kept on disk while the compile cache is on (:mod:`kfjax.core.export_cache`)."""
    options = CPU_COMPILER_OPTIONS if _xla_knows_ynn_option() else None
    if cache_name is None:
        return jax.jit(fun, static_argnums=static_argnums, compiler_options=options)
    from kfjax.core.export_cache import ExportCachedProgram

    return ExportCachedProgram(fun, cache_name, static_argnums, out_structure=out_structure,
                               compiler_options=options)
