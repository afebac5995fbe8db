"""Traced programs kept on disk, so a rerun neither traces nor compiles F's gradient again.

JAX's persistent compilation cache (:mod:`kfjax.core.compile_cache`) keeps XLA's executables, but
its key is the lowered program: every process still traces the Python function to a jaxpr and
lowers it before it can look the executable up.  For F's gradient that is most of a warm start
(W1, 2-core CPU: tracing 1.86 s and lowering 0.62 s of the 3.1 s first call; the reverse pass of
two checkpointed scans is traced, transposed and re-traced by JAX's autodiff).

With the compile cache on, the package's own compiled entry points (``loss_jit``,
``loss_and_grad_jit`` of :mod:`kfjax.objective.loss`) also keep the traced and lowered program,
serialised with :mod:`jax.export` (StableHLO, versioned by JAX for exactly this), in a subfolder
``kfjax-export`` of the compile-cache folder.  A later process with the same program deserialises
it (milliseconds), and XLA's compile of it is a hit of the compile cache: the first call of F's
gradient at W1 3.1 -> 0.7 s of compile time (``benchmarks/run.py``, ``compile_grad_cached_s``).
The numbers are the same bit for bit (the same StableHLO, compiled with the same options).

**The key** of a program: its name, the package's own source (a hash of every ``.py`` file of
kfjax, so an edit of the code never reuses a stale program), the static arguments' ``repr``, the
structure, shapes and dtypes of the array arguments, jax and jaxlib's versions, the backend and
its device kind, ``jax_enable_x64`` and ``XLA_FLAGS`` (the whole-loop option among them).  A
static argument whose ``repr`` names a memory address, an argument that is not an array, a call
under another transformation (``vmap``, ``grad``, an outer ``jit``), or a missing ``flatbuffers``
(JAX's serialisation needs it) skip the cache: the plain ``jax.jit`` runs.  A file that cannot be
read or deserialised is replaced.

``KFJAX_EXPORT_CACHE=0`` (or ``off``/``false``) turns it off; it is off whenever JAX's compile
cache is (``KFJAX_COMPILE_CACHE=0``, or no ``jax_compilation_cache_dir``).  JAX's cache eviction
leaves the subfolder alone; delete it to clear it.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp

#: Environment variable: ``0``/``off``/``false``/``no`` turns the export cache off.
ENV = "KFJAX_EXPORT_CACHE"
#: The subfolder of the compile-cache folder that holds the serialised programs.
SUBFOLDER = "kfjax-export"

_SOURCE_HASH: str | None = None


def export_cache_dir() -> Path | None:
    """The folder of serialised programs, or None when the cache is off (see the module
    docstring)."""
    if os.environ.get(ENV, "").strip().lower() in ("0", "off", "false", "no"):
        return None
    base = jax.config.jax_compilation_cache_dir
    if not base:
        return None
    try:
        import flatbuffers  # noqa: F401 - jax.export's serialisation needs it
    except ImportError:
        return None
    return Path(base) / SUBFOLDER


def source_hash() -> str:
    """SHA-256 of the package's Python sources (paths and contents, sorted), computed once."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for p in sorted(root.rglob("*.py")):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


def _environment() -> str:
    import jaxlib

    dev = jax.devices()[0]
    return "|".join([jax.__version__, jaxlib.__version__, jax.default_backend(),
                     getattr(dev, "device_kind", "?"), str(bool(jax.config.jax_enable_x64)),
                     os.environ.get("XLA_FLAGS", "")])


class ExportCachedProgram:
    """``jax.jit(fun, static_argnums, compiler_options)`` whose traced program is kept on disk
    (module docstring).  ``out_structure(*args)`` gives the tree structure of ``fun``'s output
    from its arguments (so a deserialised program needs no tracing to rebuild it).  Other
    attributes (``lower``, ``trace``, ...) are the plain jitted function's."""

    def __init__(self, fun: Callable, name: str, static_argnums=(), *,
                 out_structure: Callable, compiler_options=None):
        self._fun = fun
        self._name = name
        self._static = tuple(static_argnums) if isinstance(static_argnums, (tuple, list)) \
            else (static_argnums,)
        self._out_structure = out_structure
        self._options = compiler_options
        self._jit = jax.jit(fun, static_argnums=static_argnums, compiler_options=compiler_options)
        self._programs: dict[str, Callable] = {}

    def __getattr__(self, item):
        return getattr(self._jit, item)

    def __call__(self, *args):
        folder = export_cache_dir()
        if folder is None:
            return self._jit(*args)
        static = tuple(args[i] for i in self._static)
        dynamic = tuple(a for i, a in enumerate(args) if i not in self._static)
        leaves, treedef = jax.tree_util.tree_flatten(dynamic)
        if not all(isinstance(x, (jax.Array, float, int)) or hasattr(x, "__array__")
                   for x in leaves) or any(isinstance(x, jax.core.Tracer) for x in leaves):
            return self._jit(*args)
        static_repr = repr(static)
        if " at 0x" in static_repr:  # an object identity: not a key across processes
            return self._jit(*args)
        leaves = [jnp.asarray(x) for x in leaves]
        sig = ";".join(f"{x.shape}:{x.dtype.str}:{int(getattr(x, 'weak_type', False))}"
                       for x in leaves)
        key = hashlib.sha256("\n".join([self._name, source_hash(), _environment(), static_repr,
                                        str(treedef), sig]).encode()).hexdigest()[:40]
        prog = self._programs.get(key)
        if prog is None:
            prog = self._load_or_export(folder / f"{self._name}-{key}.jaxexport", static,
                                        treedef, leaves)
            self._programs[key] = prog
        out = prog(*leaves)
        return jax.tree_util.tree_unflatten(self._out_structure(*args), out)

    def _load_or_export(self, path: Path, static, treedef, leaves) -> Callable:
        from jax import export

        exp = None
        if path.is_file():
            try:
                exp = export.deserialize(bytearray(path.read_bytes()))
            except Exception:  # noqa: BLE001 - a truncated or foreign file: export it again
                exp = None
        if exp is None:
            static_pos = self._static
            fun = self._fun

            n_args = len(static) + len(jax.tree_util.tree_unflatten(treedef, leaves))

            def flat(*xs):
                dyn = iter(jax.tree_util.tree_unflatten(treedef, xs))
                fixed = iter(static)
                args = [next(fixed) if i in static_pos else next(dyn) for i in range(n_args)]
                return jax.tree_util.tree_leaves(fun(*args))

            avals = [jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=getattr(x, "weak_type",
                                                                             False))
                     for x in leaves]
            exp = export.export(jax.jit(flat))(*avals)
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
                tmp.write_bytes(exp.serialize())
                os.replace(tmp, path)
            except OSError as e:  # a read-only cache folder: the program still runs
                warnings.warn(f"kfjax: could not write {path}: {e}", RuntimeWarning,
                              stacklevel=3)
        return jax.jit(exp.call, compiler_options=self._options)
