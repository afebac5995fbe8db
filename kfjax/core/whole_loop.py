"""Whole-loop compilation on the CPU: each ``lax.scan`` of the pipeline compiled as one kernel.

Why.  On the CPU, XLA runs a ``while`` loop (what ``lax.scan`` lowers to) as a series of thunks,
one per kernel of the loop body, so a filter or navigation step costs its kernel count (about
60-100 ns a kernel; the KF step has about 65, the navigation step about 36) rather than its
arithmetic.  XLA's CPU backend has a pass that compiles a small ``while`` loop as one kernel instead
(``xla_cpu_small_while_loop_byte_threshold``: loops whose state is below that many bytes are
hoisted).  Raising the threshold hoists every loop of kfjax: F on the quick workload runs about 3x
faster, the navigation step about 5x, with the same values to rounding (tested to 1e-11 relative in
``tests/test_whole_loop.py``; ``benchmarks/run.py`` measures both settings side by side).

Limits.  XLA reads the option once, when its CPU backend starts (the first computation of the
process), and only from the ``XLA_FLAGS`` environment variable: ``jax.jit(compiler_options=...)``
refuses it.  So it is process-wide, and kfjax sets it at import when it still can:

- ``import kfjax`` (and hence the ``kfjax`` command) adds the option to ``XLA_FLAGS`` if jax's
  backends have not started yet and the variable does not set the threshold already (a user's own
  value wins);
- if jax has already computed something in this process, the option cannot take effect; kfjax then
  prints one line to stderr saying how to set it (import kfjax first, or export ``XLA_FLAGS``);
- ``KFJAX_WHOLE_LOOP=0`` (or ``off``/``false``/``no``) leaves ``XLA_FLAGS`` alone.

A hoisted loop runs on one core, and loops holding custom calls, sorts, scatters or large dots are
not hoisted (XLA's own rule); batched evaluation (``vmap``) of a hoisted loop can cost more per
evaluation than a plain loop of single evaluations.
"""

from __future__ import annotations

import os
import sys

#: Environment variable: ``0``/``off``/``false``/``no`` keeps kfjax from setting the option.
ENV = "KFJAX_WHOLE_LOOP"
#: The XLA CPU option (bytes of loop state below which a while loop is compiled as one kernel).
OPTION = "xla_cpu_small_while_loop_byte_threshold"
#: Its value: every loop of kfjax is hoisted.
THRESHOLD_BYTES = 1_000_000_000
_EXTRA = "--xla_backend_extra_options="
_OFF = ("0", "off", "false", "no")


def _backends_started() -> bool:
    """Whether jax has created a backend in this process (after which XLA_FLAGS is not read)."""
    jax_module = sys.modules.get("jax")
    if jax_module is None:
        return False
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except Exception:  # pragma: no cover - a jax without the private helper: assume started
        return True


def with_option(xla_flags: str) -> str:
    """``xla_flags`` (the ``XLA_FLAGS`` string) with the hoisting option added: merged into an
    existing ``--xla_backend_extra_options=`` list, else appended as one.  A string that names the
    option already is returned unchanged."""
    if OPTION in xla_flags:
        return xla_flags
    entry = f"{OPTION}={THRESHOLD_BYTES}"
    parts = xla_flags.split()
    for i, part in enumerate(parts):
        if part.startswith(_EXTRA):
            rest = part[len(_EXTRA):]
            parts[i] = _EXTRA + (f"{rest},{entry}" if rest else entry)
            return " ".join(parts)
    return " ".join(parts + [_EXTRA + entry])


def without_option(xla_flags: str) -> str:
    """``xla_flags`` with the hoisting option taken out (the rest kept), for a process that is to
    run without it."""
    parts = []
    for part in xla_flags.split():
        if part.startswith(_EXTRA):
            kept = [e for e in part[len(_EXTRA):].split(",") if e and not e.startswith(OPTION)]
            if not kept:
                continue
            part = _EXTRA + ",".join(kept)
        parts.append(part)
    return " ".join(parts)


def requested() -> bool:
    """Whether the option is in this process's ``XLA_FLAGS`` (by kfjax or by the user)."""
    return OPTION in os.environ.get("XLA_FLAGS", "")


def configure(stream=None) -> str:
    """Set the option for this process if it still can; returns what happened: ``"set"`` (added
    to ``XLA_FLAGS`` now), ``"given"`` (``XLA_FLAGS`` names it already), ``"disabled"``
    (``KFJAX_WHOLE_LOOP=0``) or ``"too-late"`` (jax's backend has started without it; one line is
    written to ``stream``, default stderr)."""
    if os.environ.get(ENV, "").strip().lower() in _OFF:
        return "disabled"
    flags = os.environ.get("XLA_FLAGS", "")
    if OPTION in flags:
        return "given"
    if _backends_started():
        print(f"kfjax: jax started before kfjax was imported, so loops are not compiled whole "
              f"(slower on the CPU); import kfjax first, or export XLA_FLAGS="
              f"'{with_option(flags)}' (set {ENV}=0 to silence this)",
              file=stream or sys.stderr)
        return "too-late"
    os.environ["XLA_FLAGS"] = with_option(flags)
    return "set"


#: What :func:`configure` did when this module was first imported (by ``import kfjax``, first of
#: all): ``"set"``, ``"given"``, ``"disabled"`` or ``"too-late"``.
STATUS: str = configure()
