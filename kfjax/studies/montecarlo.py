"""Monte-Carlo of the two-position calibration KF against simulated truth (a consistency check).

:func:`montecarlo_kf` simulates ``n_seeds`` logs with kfjax's simulator (each seed draws its own
biases and noise), runs :func:`kfjax.kalman_filter` on all of them batched
(:class:`~kfjax.filter.kalman.CalData` and :class:`~kfjax.filter.kalman.KalmanNoise` stacked;
chunks run by :func:`kfjax.studies.sweep.batched_map` with the execution of
:mod:`kfjax.studies.execution`, across ``jax.distributed`` processes by
:mod:`kfjax.studies.distributed`) with the truth's white noise
(:func:`kfjax.filter.kf_noise.choose_kalman_noise` with ``use_truth=True``) and the truth's initial
attitude, and compares the calibrated biases with the simulated ones:

- **observable** components: posterior sigma at most ``OBSERVABLE_SIGMA_RATIO`` (0.25) of the
  prior, as :func:`kfjax.calibrate_kf` decides (with a turn about z, eps_z stays unobservable);
- ``within_3sigma``: fraction of the observable (seed, component) pairs with
  ``|estimate - truth| <= 3 sigma`` (a consistent Gaussian filter: 0.9973);
- NEES of the observable biases, ``e^T P_oo^-1 e`` with ``P_oo`` the final covariance's block of the
  observable bias states: its mean over seeds, the number of degrees of freedom (its expected
  value) and the two-sided 95 % chi-square bounds of that mean (``chi2(N k) / N``);
- ``nonfinite``: seeds with a non-finite state, covariance or bias (or a KF step flagged bad);
- ``non_psd``: seeds whose symmetrised final covariance has an eigenvalue below ``-1e-12`` times its
  largest eigenvalue magnitude;
- per component: the mean and standard deviation of the error and the mean sigma (deg/h, micro-g).

The logs are generated seed by seed in each chunk (about 15 ms per PSINS log of 30 000 samples, so
generation is not the bottleneck; only one chunk of logs is held at once).
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.kalman import BIAS_NAMES

#: Scenarios: name -> a function ``(seed, **kw) -> calibration ImuLog``.
SCENARIOS = ("psins", "paper", "two-position")
COMPONENTS = BIAS_NAMES  # (kept: an older name of the same tuple)
#: Relative eigenvalue threshold of the non-PSD count.
PSD_TOL = 1e-12


def simulate_scenario(scenario: str, seed: int, **kw):
    """The calibration log of ``seed``: ``"psins"`` (:func:`kfjax.simulate_psins_two_position`),
    ``"paper"`` (the calibration log of :func:`kfjax.simulate_paper`), ``"two-position"``
    (:func:`kfjax.simulate_two_position` with :func:`kfjax.sim.paper_error_model` of the
    seed unless ``errors`` is given)."""
    import kfjax.sim as sim

    if scenario == "psins":
        return sim.simulate_psins_two_position(seed, **kw)
    if scenario == "paper":
        kw.setdefault("navigation_duration_s", 1.0)
        return sim.simulate_paper(seed, **kw)[0]
    if scenario == "two-position":
        kw.setdefault("errors", sim.paper_error_model(seed))
        return sim.simulate_two_position(seed=seed, **kw)
    raise ConfigError(f"scenario {scenario!r}: expected one of {SCENARIOS}")


@dataclasses.dataclass
class MonteCarloResult:
    """Summary of :func:`montecarlo_kf` (see the module docstring); per-seed arrays in human units
    (deg/h for 0-2, micro-g for 3-5): ``error`` (n, 6), ``sigma`` (n, 6), ``observable`` (n, 6),
    ``nees`` (n,)."""

    n_seeds: int
    scenario: str
    within_3sigma: float
    nees_mean: float
    nees_dof: int
    nees_bounds: tuple[float, float]
    nonfinite: int
    non_psd: int
    observable: np.ndarray
    error: np.ndarray
    sigma: np.ndarray
    nees: np.ndarray
    kf_rate_hz: float
    noise: dict
    timing_s: dict
    #: How the KF batch ran (:mod:`kfjax.studies.execution`) and over how many processes.
    execution: str = "vmap"
    n_processes: int = 1

    def per_component(self) -> dict:
        """``{name: {observable, error_mean, error_std, sigma_mean, std_over_sigma, unit}}``."""
        out = {}
        for j, name in enumerate(COMPONENTS):
            e, s = self.error[:, j], self.sigma[:, j]
            std = float(np.std(e, ddof=1)) if e.size > 1 else float("nan")
            out[name] = {
                "unit": "deg/h" if j < 3 else "micro-g",
                "observable": bool(np.all(self.observable[:, j])),
                "error_mean": float(np.mean(e)),
                "error_std": std,
                "sigma_mean": float(np.mean(s)),
                "std_over_sigma": std / float(np.mean(s)) if np.mean(s) > 0 else float("nan"),
            }
        return out

    @property
    def nees_verdict(self) -> str:
        """The mean NEES against its two-sided 95 % bounds: ``"consistent"`` inside them,
        ``"conservative"`` below (the sigma are larger than the errors: upper bounds, not a
        filter that fits), ``"optimistic"`` above (the sigma are too small), ``"undetermined"``
        without a finite NEES."""
        lo, hi = self.nees_bounds
        if not np.isfinite(self.nees_mean):
            return "undetermined"
        return ("conservative" if self.nees_mean < lo else
                "optimistic" if self.nees_mean > hi else "consistent")

    def to_dict(self) -> dict:
        return {
            "n_seeds": self.n_seeds, "scenario": self.scenario,
            "within_3sigma": self.within_3sigma, "nees_mean": self.nees_mean,
            "nees_dof": self.nees_dof, "nees_bounds_95": list(self.nees_bounds),
            "nees_within_bounds": bool(self.nees_bounds[0] <= self.nees_mean
                                       <= self.nees_bounds[1]),
            "nees_verdict": self.nees_verdict,
            "nonfinite": self.nonfinite, "non_psd": self.non_psd,
            "per_component": self.per_component(), "kf_rate_hz": self.kf_rate_hz,
            "noise": self.noise, "timing_s": self.timing_s,
            "execution": self.execution, "n_processes": self.n_processes,
        }


def _kf_outputs(cfg):
    from kfjax.filter.kalman import kalman_filter

    def f(batch):
        data, noise = batch
        r = kalman_filter(data, noise, cfg)
        return (jnp.concatenate([r.gyro_bias_rad_per_s, r.accel_bias_m_per_s2]), r.P, r.x,
                r.bad_step)

    return f


def montecarlo_kf(n_seeds: int, scenario: str = "psins", *, seed0: int = 0,
                  kf_rate_hz: float | None = 10.0, chunk: int = 50, devices=None,
                  progress: bool = True, vel_noise_m_per_s="auto", execution: str = "auto",
                  relinearisations: int = 1, **scenario_kw) -> MonteCarloResult:
    """Monte-Carlo of the two-position KF over seeds ``seed0 .. seed0 + n_seeds - 1``.

    **Arguments:** ``n_seeds``; ``scenario`` ("psins", "paper", "two-position",
    :func:`simulate_scenario`; ``scenario_kw`` go to the simulator, e.g. ``rate_hz``,
    ``static1_s``); ``kf_rate_hz`` (KF rate, Hz); ``chunk`` seeds per batched call (memory: one
    chunk of logs); ``devices`` the local devices to use (default all of this process's);
    ``progress`` a bar on a terminal; ``vel_noise_m_per_s``, the zero-velocity measurement noise
    (default ``"auto"``, as ``calibrate``: :func:`kfjax.filter.kf_noise.choose_kalman_noise`; or
    m/s at 100 Hz, e.g. PSINS' 0.01);
    ``execution`` of the KF batch: ``"auto"`` (the measured rule,
    :func:`kfjax.studies.execution.choose_execution` with ``workload="kf"``), ``"vmap"``,
    ``"devices"``, ``"lax-map"`` or ``"loop"`` (the same numbers whichever runs);
    ``relinearisations``, the filter's further passes (default 1, as ``calibrate``: each seed's
    result is what :func:`kfjax.calibrate_kf` gives on its log; 0 is the paper's single pass,
    :class:`~kfjax.filter.kalman.KalmanConfig`).  Under
    ``jax.distributed`` with several processes each simulates and filters its contiguous share
    of the seeds and the per-seed results are gathered, so every process returns the whole
    result (:mod:`kfjax.studies.distributed`; ``timing_s`` is this process's).
    **Returns:** :class:`MonteCarloResult` (``execution`` and ``n_processes`` say how it ran).
    """
    from kfjax.filter.align import initial_attitude
    from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for, rate_used_hz
    from kfjax.filter.kalman import KalmanConfig
    from kfjax.filter.kf_noise import choose_kalman_noise
    from kfjax.optimise._base import _progress
    from kfjax.studies import distributed
    from kfjax.studies.execution import check_execution, choose_execution, local_mesh
    from kfjax.studies.sweep import batched_map, stack_trees

    if not (isinstance(n_seeds, int) and n_seeds >= 1):
        raise ConfigError(f"n_seeds must be a positive int, got {n_seeds!r}")
    if scenario not in SCENARIOS:
        raise ConfigError(f"scenario {scenario!r}: expected one of {SCENARIOS}")
    check_execution(execution)
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
        raise ConfigError(f"chunk must be a positive int, got {chunk!r}")
    n_proc, pid = jax.process_count(), jax.process_index()
    lo, hi, m_share = distributed.share(n_seeds, n_proc, pid)
    all_seeds = list(range(seed0, seed0 + n_seeds))
    seeds = all_seeds[lo:hi] or all_seeds[-1:]  # an empty share computes one padding seed
    mesh = local_mesh(devices)
    if execution == "auto":
        execution = choose_execution(min(chunk, m_share), n_devices=mesh.devices.size,
                                     workload="kf")
    t_sim = t_kf = 0.0
    est, truth, P, xs, bad, prior = [], [], [], [], [], []
    cfg = None
    info0 = None
    chunk = min(int(chunk), len(seeds))
    bar = _progress(len(seeds), f"Monte-Carlo {scenario}", None if progress else False)
    try:
        with jax.enable_x64(True):
            if seeds[0] != seed0:  # the noise summary is seed0's on every process
                log = simulate_scenario(scenario, seed0, **scenario_kw)
                _, info = choose_kalman_noise(log, use_truth=True, kf_rate_hz=kf_rate_hz,
                                              vel_noise_m_per_s=vel_noise_m_per_s)
                d = kf_decimation_for(log.rate_hz, kf_rate_hz)
                info0 = dict(info, kf_rate_hz=rate_used_hz(log.rate_hz, d))
            for c in range(0, len(seeds), chunk):
                t = time.perf_counter()
                datas, noises = [], []
                for s in seeds[c:c + chunk]:
                    log = simulate_scenario(scenario, s, **scenario_kw)
                    noise, info = choose_kalman_noise(log, use_truth=True, kf_rate_hz=kf_rate_hz,
                                                      vel_noise_m_per_s=vel_noise_m_per_s)
                    d = kf_decimation_for(log.rate_hz, kf_rate_hz)
                    if cfg is None:
                        cfg = KalmanConfig(kf_decimation=d,
                                           relinearisations=int(relinearisations))
                    if info0 is None:
                        info0 = dict(info, kf_rate_hz=rate_used_hz(log.rate_hz, d))
                    C0 = initial_attitude(log, "truth", noise=noise)
                    datas.append(cal_data_from_logs([log], d, C0))
                    noises.append(noise)
                    truth.append(np.concatenate([log.truth.gyro_bias_rad_per_s,
                                                 log.truth.accel_bias_m_per_s2]))
                    prior.append(np.concatenate([np.asarray(noise.gyro_bias0_sigma_rad_per_s),
                                                 np.asarray(noise.accel_bias0_sigma_m_per_s2)]))
                m = len(datas)
                if execution != "loop":  # pad the last chunk (one compiled shape), drop it below
                    datas += [datas[-1]] * (chunk - m)
                    noises += [noises[-1]] * (chunk - m)
                batch = (stack_trees(datas), stack_trees(noises))
                t_sim += time.perf_counter() - t
                t = time.perf_counter()
                e, p, x, b = (v[:m] for v in batched_map(
                    _kf_outputs(cfg), batch, (), chunk=chunk, devices=devices, progress=False,
                    desc="KF", execution=execution, workload="kf", distribute=False))
                t_kf += time.perf_counter() - t
                est.append(e)
                P.append(p)
                xs.append(x)
                bad.append(b)
                if bar is not None:
                    bar.update(m)
    finally:
        if bar is not None:
            bar.close()
    per_seed = [np.concatenate(v) for v in (est, P, xs, bad)] + [np.asarray(truth),
                                                                  np.asarray(prior)]
    if n_proc > 1:  # every process's share, padded to m_share rows, gathered in process order
        per_seed = distributed.gather_shares(
            [np.concatenate([v, np.repeat(v[-1:], m_share - v.shape[0], 0)]) for v in per_seed],
            n_seeds)
    est, P, xs, bad, truth, prior = per_seed
    st = summarise(est, truth, P, xs, bad, prior)
    return MonteCarloResult(n_seeds=n_seeds, scenario=scenario, **st,
                            kf_rate_hz=float(info0["kf_rate_hz"]), noise=info0,
                            timing_s={"simulate": t_sim, "kf": t_kf, "total": t_sim + t_kf},
                            execution=execution, n_processes=n_proc)


def summarise(est, truth, P, x, bad, prior) -> dict:
    """The statistics of :class:`MonteCarloResult` from per-seed KF outputs (SI): calibrated biases
    ``est`` (n, 6), ``truth`` (n, 6), final covariances ``P`` (n, 12, 12), remaining states ``x``
    (n, 12), ``bad`` (n,) the first bad KF step (-1 none), ``prior`` (n, 6) prior sigmas."""
    from scipy.stats import chi2

    from kfjax.filter.two_position import OBSERVABLE_SIGMA_RATIO

    n_seeds = est.shape[0]
    xs = x
    scale = np.array([DEG_PER_H] * 3 + [UG] * 3)

    finite = (np.all(np.isfinite(est), 1) & np.all(np.isfinite(P), (1, 2))
              & np.all(np.isfinite(xs), 1) & (bad < 0))
    nonfinite = int(np.sum(~finite))
    Ps = 0.5 * (P + np.swapaxes(P, 1, 2))
    Ps_f = np.where(finite[:, None, None], Ps, np.eye(P.shape[1]))
    eig = np.linalg.eigvalsh(Ps_f)
    non_psd = int(np.sum(finite & (eig[:, 0] < -PSD_TOL * np.max(np.abs(eig), 1))))

    Pb = Ps_f[:, 6:, 6:]
    sig = np.sqrt(np.abs(np.diagonal(Pb, axis1=1, axis2=2)))
    err = est - truth
    obs = sig <= OBSERVABLE_SIGMA_RATIO * prior
    ok = finite[:, None] & obs
    within = float(np.mean((np.abs(err) <= 3.0 * sig)[ok])) if np.any(ok) else float("nan")
    nees = np.full(n_seeds, np.nan)
    dofs = obs.sum(1)
    for i in range(n_seeds):
        m = obs[i]
        if finite[i] and m.any():
            e = err[i, m]
            nees[i] = float(e @ np.linalg.solve(Pb[i][np.ix_(m, m)], e))
    good = np.isfinite(nees)
    k = int(np.round(np.mean(dofs[good]))) if good.any() else 0
    nn = int(good.sum())
    ksum = int(dofs[good].sum())  # the sum of nn NEES values is chi2(ksum) for a consistent KF
    bounds = ((float(chi2.ppf(0.025, ksum) / nn), float(chi2.ppf(0.975, ksum) / nn))
              if nn and ksum else (float("nan"), float("nan")))
    return dict(
        within_3sigma=within, nees_mean=float(np.mean(nees[good])) if nn else float("nan"),
        nees_dof=k, nees_bounds=bounds, nonfinite=nonfinite, non_psd=non_psd, observable=obs,
        error=err / scale, sigma=sig / scale, nees=nees)
