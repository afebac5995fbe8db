"""One interface for every solver, and the loop that drives them.

A solver is a final :class:`equinox.Module` with three pure methods (optimistix's pattern):

- ``init(problem, y0) -> state``; every state has ``y`` (the current iterate), ``counts``
  (int (3,): loss, gradient and Jacobian evaluations so far) and ``code`` (0 while running, else a
  :data:`TERMINATION` key);
- ``step(problem, state) -> (state, y_reported, f_reported)``: one iteration; ``f_reported`` is F
  (m) at ``y_reported``, a point this step evaluated (the iterate it started from for the
  first-order methods, the accepted point for optimistix's solvers);
- ``final_eval``: whether the last iterate still needs one F evaluation after the loop;
- ``return_best``: whether the result is the best iterate seen (optimistix's ``BestSoFar``
  policy, for solvers whose F need not decrease: Gauss-Newton's full steps) instead of the last;
  best by F, so not for a problem whose objective is not F (a prior or a residual weighting, as
  ``map``'s: the iterate of least F there is the start, the KF's estimate);
- ``start_steps``: steps that only evaluate and accept the start (optimistix's first step
  evaluates y0 and moves nowhere), run on top of ``max_steps`` so that ``max_steps`` counts
  iterations (moves from y0) for every solver: ``--max-steps 10`` gives 10 iterations.

:func:`run_solver` runs ``chunk`` iterations at a time inside one jitted ``lax.scan`` (no Python
between iterations; steps after termination are skipped with ``lax.cond``).  The chunk is always
``chunk`` long and ``max_steps`` is a traced value, so one compiled program serves every
``max_steps`` (a rerun with another ``--max-steps`` compiles nothing new; a run shorter than a
chunk skips the rest of it, at about a microsecond a skipped step).  It keeps the loss and
iterate history on the host, stops on the solver's criterion, on ``max_steps`` or on a non-finite
loss (returning the best finite iterate), and shows a progress bar in a terminal.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from kfjax.core.errors import ConfigError
from kfjax.optimise._problem import N_BIAS, Problem

#: Why a solver stopped (``code`` -> message).  0 means still running.
TERMINATION = {
    1: "converged: max |gradient| below the tolerance",
    2: "converged: optimistix tolerance (rtol/atol) met",
    3: "line search found no decrease",
    4: "non-finite loss",
    5: "non-finite gradient",
    6: "max_steps reached",
    7: "solver failure (linear solve or step)",
    8: "reached the target loss",
}
CONVERGED_GRADIENT = 1
CONVERGED_TOLERANCE = 2
LINE_SEARCH_FAILED = 3
NONFINITE_LOSS = 4
NONFINITE_GRADIENT = 5
MAX_STEPS = 6
SOLVER_FAILURE = 7
TARGET = 8


def gradient_code(g, gtol: float) -> jax.Array:
    """The gradient-based stop rule of the first-order solvers: NONFINITE_GRADIENT if ``g`` has a
    non-finite entry, CONVERGED_GRADIENT when ``max |g| < gtol``, else 0 (running)."""
    return jnp.where(~jnp.all(jnp.isfinite(g)), NONFINITE_GRADIENT,
                     jnp.where(jnp.max(jnp.abs(g)) < gtol, CONVERGED_GRADIENT, 0))


def zero_counts() -> jax.Array:
    return jnp.zeros(3, jnp.int64)


def counts_of(loss=0, gradient=0, jacobian=0) -> jax.Array:
    return jnp.array([loss, gradient, jacobian], jnp.int64)


class AbstractSolver(eqx.Module):
    """Base of the solvers (see the module docstring)."""

    #: Whether the final iterate needs one more F evaluation after the loop.
    final_eval: ClassVar[bool] = True
    #: Return the iterate with the lowest reported F rather than the last one.
    return_best: ClassVar[bool] = False
    #: Iterations per jitted chunk (progress granularity).
    chunk: ClassVar[int] = 25
    #: Default iteration limit.
    default_max_steps: ClassVar[int] = 5000
    #: Steps before the first move (module docstring), added to ``max_steps``.
    start_steps: ClassVar[int] = 0

    def init(self, problem: Problem, y0):  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, problem: Problem, state):  # pragma: no cover - abstract
        raise NotImplementedError


@dataclasses.dataclass
class OptimiseResult:
    """What a solver run returns.

    - ``method``; ``y`` the estimate (flat: six biases in deg/h and micro-g, then learned log
      noise); ``x`` its six biases; ``loss_m`` F at the estimate (m);
    - ``loss_history_m``: F after 0, 1, 2, ... iterations (``loss_history_m[0]`` is F(y0) for every
      method); ``y_history`` the matching iterates (k, n);
    - ``iterations`` (``len(loss_history_m) - 1``); ``evaluations`` {``loss``, ``gradient``,
      ``jacobian``} (a value-and-gradient call counts as one gradient; a Jacobian is one
      forward-mode ``jacfwd`` of the residual vector); ``wall_time_s`` (compilation included);
      ``termination`` (a :data:`TERMINATION` message) and ``converged``;
    - ``problem`` the :class:`Problem`; ``extra`` solver-specific details (prior, diagnostics).
    """

    method: str
    y: np.ndarray
    loss_m: float
    loss_history_m: np.ndarray
    y_history: np.ndarray
    evaluations: dict
    wall_time_s: float
    termination: str
    converged: bool
    problem: Problem | None = None
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.y[:N_BIAS])

    @property
    def iterations(self) -> int:
        return len(self.loss_history_m) - 1

    def to_dict(self) -> dict:
        d = {
            "method": self.method,
            "x": self.x.tolist(),
            "loss_m": float(self.loss_m),
            "loss_history_m": np.asarray(self.loss_history_m).tolist(),
            "iterations": self.iterations,
            "evaluations": {k: int(v) for k, v in self.evaluations.items()},
            "termination": self.termination,
            "converged": bool(self.converged),
            "optimise_wall_time_s": float(self.wall_time_s),
        }
        if self.problem is not None and self.problem.noise_fields:
            d["learned_log_noise"] = {k: float(self.y[N_BIAS + i])
                                      for i, k in enumerate(self.problem.noise_fields)}
        return d


def _progress(total: int, desc: str, show: bool | None):
    """A tqdm bar on a terminal's stderr; None under tests, pipes or ``show=False``."""
    if show is None:
        show = sys.stderr.isatty() and "pytest" not in sys.modules
    if not show:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc=desc, unit="it", leave=False, file=sys.stderr)


@eqx.filter_jit
def _run_chunk(solver, problem, state, k, max_steps, target, n: int):
    """``n`` iterations in one scan; steps once ``done`` are skipped.  The state's non-array parts
    (optimistix keeps jaxprs there) stay outside the carry, as in optimistix's own loop."""
    dyn, static = eqx.partition(state, eqx.is_array)

    def body(carry, _):
        dyn, k, done = carry

        def skip(d):
            return d, d.y, jnp.array(jnp.nan), jnp.array(False)

        def do(d):
            new, y_rep, f_rep = solver.step(problem, eqx.combine(d, static))
            return eqx.filter(new, eqx.is_array), y_rep, f_rep, jnp.array(True)

        dyn, y_rep, f_rep, valid = lax.cond(done, skip, do, dyn)
        code = jnp.where(valid & ~jnp.isfinite(f_rep), NONFINITE_LOSS,
                         jnp.where(valid & (f_rep <= target) & (dyn.code == 0), TARGET, dyn.code))
        dyn = eqx.tree_at(lambda s: s.code, dyn, code)
        k = k + valid.astype(k.dtype)
        done = done | (code != 0) | (k >= max_steps)
        return (dyn, k, done), (y_rep, f_rep, valid)

    init_done = (dyn.code != 0) | (k >= max_steps)
    (dyn, k, done), (ys, fs, valid) = lax.scan(body, (dyn, k, init_done), None, length=n)
    return eqx.combine(dyn, static), k, done, ys, fs, valid


_final_loss = eqx.filter_jit(lambda problem, y: problem.loss(y))


def run_solver(solver: AbstractSolver, problem: Problem, y0, *, method: str,
               max_steps: int | None = None, progress: bool | None = None,
               target_m: float | None = None) -> OptimiseResult:
    """Drive ``solver`` from ``y0`` (see the module docstring); returns :class:`OptimiseResult`.

    ``max_steps`` (default the solver's) bounds the iterations (moves from y0; a solver's
    ``start_steps`` run on top of it); ``progress`` None shows a bar only
    on a terminal outside tests; ``target_m`` stops once a reported F is at or below it (the
    iterate that reached it is the result; for time-to-target benchmarks).
    """
    max_steps = solver.default_max_steps if max_steps is None else max_steps
    if not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ConfigError(f"max_steps must be a positive integer, got {max_steps!r}")
    max_steps = int(max_steps)
    step_limit = max_steps + int(solver.start_steps)
    t0 = time.perf_counter()
    target = -np.inf if target_m is None else float(target_m)
    y0 = jnp.asarray(y0, jnp.float64)
    state = eqx.filter_jit(solver.init)(problem, y0)
    n = int(solver.chunk)  # not min(chunk, step_limit): the scan length is a static shape
    k = jnp.array(0, jnp.int64)
    ys_all, fs_all = [], []
    bar = _progress(step_limit, method, progress)
    done = False
    try:
        while not done:
            state, k, done_arr, ys, fs, valid = _run_chunk(
                solver, problem, state, k, jnp.array(step_limit), jnp.array(target), n)
            valid = np.asarray(valid)
            ys_all.append(np.asarray(ys)[valid])
            fs_all.append(np.asarray(fs)[valid])
            done = bool(done_arr)
            if bar is not None:
                bar.update(int(valid.sum()))
                if fs_all[-1].size:
                    bar.set_postfix(F_m=f"{fs_all[-1][-1]:.4g}")
    finally:
        if bar is not None:
            bar.close()
    ys_h = np.concatenate(ys_all) if ys_all else np.zeros((0, problem.size))
    fs_h = np.concatenate(fs_all) if fs_all else np.zeros(0)
    code = int(state.code)
    counts = np.asarray(state.counts).astype(int)
    y_final = np.asarray(state.y)
    finite = np.isfinite(fs_h)
    if code in (NONFINITE_LOSS, NONFINITE_GRADIENT) or not np.all(finite):
        # stop cleanly: the best finite iterate so far
        if finite.any():
            i = int(np.argmin(np.where(finite, fs_h, np.inf)))
            y_final, f_final = ys_h[i], float(fs_h[i])
            ys_h, fs_h = ys_h[finite], fs_h[finite]
        else:
            y_final, f_final = np.asarray(y0), float("nan")
        if code == 0 or code == MAX_STEPS:
            code = NONFINITE_LOSS
    elif code == TARGET:
        y_final, f_final = ys_h[-1], float(fs_h[-1])
    elif solver.final_eval:
        f_final = float(_final_loss(problem, jnp.asarray(y_final)))
        counts[0] += 1
        if np.isfinite(f_final):
            ys_h = np.concatenate([ys_h, y_final[None]])
            fs_h = np.concatenate([fs_h, [f_final]])
        else:
            i = int(np.argmin(fs_h)) if fs_h.size else 0
            y_final, f_final = (ys_h[i], float(fs_h[i])) if fs_h.size else (y_final, f_final)
            code = NONFINITE_LOSS
    elif fs_h.size:
        # the best iterate by F, unless the solver minimises something else than F (a prior, a
        # residual weighting: map), whose optimum F alone would undo
        i = int(np.argmin(fs_h)) if solver.return_best and not problem.weighted else -1
        y_final, f_final = ys_h[i], float(fs_h[i])
    else:
        f_final = float("nan")
    if code == 0:
        code = MAX_STEPS
    return OptimiseResult(
        method=method,
        y=np.asarray(y_final),
        loss_m=f_final,
        loss_history_m=fs_h,
        y_history=ys_h,
        evaluations={"loss": int(counts[0]), "gradient": int(counts[1]),
                     "jacobian": int(counts[2])},
        wall_time_s=time.perf_counter() - t0,
        termination=TERMINATION[code],
        converged=code in (CONVERGED_GRADIENT, CONVERGED_TOLERANCE, TARGET),
        problem=problem,
    )
