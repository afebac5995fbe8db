"""A persistent cache of compiled programs, so a rerun does not compile F and its gradient again.

Compiling F's gradient takes seconds (its two long scans, each differentiated and checkpointed);
a notebook restarted, a second ``kfjax calibrate`` run or a benchmark rerun compiles the very same
program again.  JAX can keep compiled executables on disk (``jax_compilation_cache_dir``); a later
process with the same program, jax and machine then loads it instead of compiling (measured on
the quick W1 workload, 2-core CPU: the first call of F 2.0 -> 0.45 s, of its gradient 11.0 ->
4.0 s; what is left is tracing and lowering, which the cache key needs, and the call itself).

The ``kfjax`` command enables it for itself; a library user opts in with
:func:`enable_compile_cache` (kfjax does not change JAX's global configuration on import).
Programs that compile in under a second are not written (JAX's
``jax_persistent_cache_min_compile_time_secs``).  Where the ``filelock`` package is installed
(JAX's eviction needs it) the folder is capped at :data:`DEFAULT_MAX_BYTES`, least recently used
entries going first, unless a cap is set already; without it the folder is not capped (a program
of F is a few hundred kB; delete the folder to clear it).  While it is on, kfjax's own entry
points also keep their traced programs in its subfolder ``kfjax-export``
(:mod:`kfjax.core.export_cache`), so a rerun does not trace them either.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Environment variable: ``0``/``off``/``false`` disables the cache, any other value is its folder.
ENV = "KFJAX_COMPILE_CACHE"
#: Size cap of the cache folder (bytes) when JAX has none set.
DEFAULT_MAX_BYTES = 2 * 2**30


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/kfjax/jax`` (``~/.cache/kfjax/jax`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "kfjax" / "jax"


def enable_compile_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Keep compiled programs on disk and reuse them in later processes; returns the folder.

    **Arguments:** ``path`` (the folder; default: the ``KFJAX_COMPILE_CACHE`` environment
    variable, else :func:`default_cache_dir`).  A cache folder already configured in JAX (by the
    user, ``jax.config`` or ``JAX_COMPILATION_CACHE_DIR``) is kept and returned as it is.
    ``KFJAX_COMPILE_CACHE=0`` (or ``off``/``false``) disables it: returns None and changes
    nothing.  Any cached program is the one JAX would compile (same jax, same machine, same
    program and options), so results do not change.  A folder that cannot be created leaves the
    cache off (returns None).
    """
    import jax

    env = os.environ.get(ENV, "").strip()
    if env.lower() in ("0", "off", "false", "no"):
        return None
    current = jax.config.jax_compilation_cache_dir
    if current:
        return Path(current)
    folder = Path(path) if path is not None else (Path(env) if env else default_cache_dir())
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    if jax.config.jax_compilation_cache_max_size == -1 and _have_filelock():
        # JAX's size cap needs the filelock package (its eviction locks the folder)
        jax.config.update("jax_compilation_cache_max_size", DEFAULT_MAX_BYTES)
    return folder


def _have_filelock() -> bool:
    try:
        import filelock  # noqa: F401
    except ImportError:
        return False
    return True
