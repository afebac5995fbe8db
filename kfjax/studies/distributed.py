"""Sweeps and Monte-Carlo across processes and hosts with ``jax.distributed`` (multi-controller).

Every process runs the same program (the same call of :func:`kfjax.sweep_loss`,
:func:`kfjax.batched_map` or :func:`kfjax.montecarlo_kf`); each evaluates its contiguous share of
the batch (of the grid points, of the seeds: :func:`share`) on its own local devices with the
execution of :mod:`kfjax.studies.execution`, and the shares are gathered to every process
(:func:`gather_shares`, ``jax.experimental.multihost_utils.process_allgather``), so every
process returns the whole result, the same numbers as one process (each element is the same
computation; ``tests/test_distributed.py``).

Start-up: :func:`initialize` before any JAX computation, in every process.  It takes the
coordinator ``host:port``, the number of processes and this process's id from its arguments,
else from the environment (:data:`ENV_COORDINATOR`, :data:`ENV_NUM_PROCESSES`,
:data:`ENV_PROCESS_ID`), else leaves them to JAX's own cluster detection (SLURM, Open MPI, ...).
On the CPU the cross-process collectives are gloo's (``jax_cpu_collectives_implementation``),
set here before the backend starts.  ``kfjax sweep --distributed`` calls it; see
``docs/guides/distributed.md`` for a SLURM ``srun`` example.
"""

from __future__ import annotations

import os

import jax
import numpy as np

from kfjax.core.errors import ConfigError

#: The coordinator's ``host:port`` (process 0 listens there).
ENV_COORDINATOR = "KFJAX_COORDINATOR"
#: The number of processes.
ENV_NUM_PROCESSES = "KFJAX_NUM_PROCESSES"
#: This process's id, 0 .. number of processes - 1.
ENV_PROCESS_ID = "KFJAX_PROCESS_ID"


def gloo_available() -> bool:
    """Whether the installed jaxlib has gloo's TCP collectives (cross-process collectives on the
    CPU)."""
    try:
        from jaxlib import _jax
    except ImportError:  # pragma: no cover - an older jaxlib layout
        return False
    return hasattr(_jax, "make_gloo_tcp_collectives")


def _int_env(name: str):
    v = os.environ.get(name, "").strip()
    if not v:
        return None
    try:
        return int(v)
    except ValueError:
        raise ConfigError(f"{name}={v!r}: expected an integer") from None


def _backends_started() -> bool:
    from jax._src import xla_bridge

    return bool(xla_bridge.backends_are_initialized())


def initialize(coordinator: str | None = None, num_processes: int | None = None,
               process_id: int | None = None, *, timeout_s: int = 300) -> dict:
    """Join (or start) a ``jax.distributed`` run; call it in every process before any JAX
    computation.

    **Arguments:** ``coordinator`` ``"host:port"`` of process 0 (default
    :data:`ENV_COORDINATOR`), ``num_processes`` (default :data:`ENV_NUM_PROCESSES`),
    ``process_id`` (default :data:`ENV_PROCESS_ID`); all three unset: JAX's cluster detection
    (e.g. SLURM's ``SLURM_*`` variables under ``srun``); ``timeout_s`` how long to wait for the
    other processes (s).
    **Returns:** :func:`describe` of the run.  A second call in a process that has joined already
    returns the same without starting anything.
    """
    if jax.distributed.is_initialized():
        return describe()
    coordinator = coordinator or os.environ.get(ENV_COORDINATOR, "").strip() or None
    num_processes = num_processes if num_processes is not None else _int_env(ENV_NUM_PROCESSES)
    process_id = process_id if process_id is not None else _int_env(ENV_PROCESS_ID)
    given = [v is not None for v in (coordinator, num_processes, process_id)]
    if any(given) and not all(given):
        raise ConfigError(f"distributed: give the coordinator, the number of processes and the "
                          f"process id together ({ENV_COORDINATOR}, {ENV_NUM_PROCESSES}, "
                          f"{ENV_PROCESS_ID}), or none of them for JAX's cluster detection "
                          f"(SLURM)")
    if all(given):
        host, sep, port = coordinator.rpartition(":")
        if not sep or not host or not port.isdigit():
            raise ConfigError(f"distributed: coordinator {coordinator!r}: expected host:port")
        if num_processes < 1:
            raise ConfigError(f"distributed: {num_processes} processes: expected at least 1")
        if not 0 <= process_id < num_processes:
            raise ConfigError(f"distributed: process id {process_id}: expected 0 .. "
                              f"{num_processes - 1}")
    if _backends_started():
        raise ConfigError("distributed: JAX has computed something in this process already; "
                          "initialize the distributed run first (before any JAX computation)")
    if gloo_available():
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                                   process_id=process_id, initialization_timeout=int(timeout_s))
    except (ValueError, RuntimeError) as e:
        hint = ("" if all(given) else f" (no {ENV_COORDINATOR}/{ENV_NUM_PROCESSES}/"
                f"{ENV_PROCESS_ID} set and JAX found no cluster: set them, or run under srun)")
        raise ConfigError(f"distributed: could not start: {e}{hint}") from e
    return describe()


def describe() -> dict:
    """``{process_index, process_count, local_devices, global_devices, backend}`` of this
    process."""
    return {"process_index": int(jax.process_index()), "process_count": int(jax.process_count()),
            "local_devices": int(jax.local_device_count()),
            "global_devices": int(jax.device_count()), "backend": jax.default_backend()}


def share(n: int, n_processes: int, index: int) -> tuple[int, int, int]:
    """Process ``index``'s share of a batch of ``n``: ``(lo, hi, m)``, rows ``lo:hi`` (empty when
    ``lo >= n``) of contiguous blocks of ``m = ceil(n / n_processes)`` rows (every process
    evaluates ``m`` rows, the last ones padded, so the gathered shapes agree)."""
    m = -(-int(n) // int(n_processes))
    lo = int(index) * m
    return lo, min(int(n), lo + m), m


def gather_shares(tree, n: int):
    """Every process's share (a pytree of arrays with ``m`` leading rows, as :func:`share`
    gives) gathered in process order and cut to the batch's ``n`` rows: the whole result, as
    NumPy arrays, on every process."""
    from jax.experimental import multihost_utils

    if jax.process_count() == 1:
        return jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], tree)
    full = multihost_utils.process_allgather(jax.tree_util.tree_map(np.asarray, tree),
                                             tiled=False)
    return jax.tree_util.tree_map(
        lambda x: np.asarray(x).reshape((-1,) + np.shape(x)[2:])[:n], full)
