"""Does the calibration filter fit the data?  Innovation consistency and the estimate against its
prior, turned into a verdict that every KF run reports.

**NIS.**  Each zero-velocity update has an innovation ``y`` (3,) with predicted covariance ``S``;
for a filter whose Q and R describe the data, ``y^T S^-1 y`` is chi-square with 3 degrees of
freedom, so the mean over ``n`` updates has expectation 3 and (treating the updates as independent)
the two-sided 95 % bounds ``chi2.ppf(0.025 | 0.975, 3 n) / n``.

**Verdicts** (``verdict`` in the JSON):

- ``"consistent"``: the mean NIS lies inside its bounds.
- ``"conservative"``: below the lower bound.  The assumed noise exceeds what the innovations show
  (typical of a zero-velocity filter given a fixed tolerance such as PSINS' 0.01 m/s: the true
  velocity is exactly zero, while R allows millimetres per second; the default ``"auto"`` rule,
  :data:`kfjax.filter.kf_noise.ZUPT_NOISE_FRACTION`, is consistent on simulated logs); the
  reported 1-sigma are upper bounds.  No warning.
- ``"inconsistent"``: above the upper bound: Q or R is too small for the data, the filter trusts
  itself too much.  A warning names the cause and the fix.  The 1-sigma are multiplied by the
  variance factor ``sqrt(mean NIS / 3)`` while the mean NIS stays below
  :data:`SEVERE_NIS_FACTOR` x 3; beyond that the covariance says nothing about the errors (with Q
  10^6 x too small the sigma come out 100 x below the actual spread, more than the factor
  restores), and no sigma is reported (infinite in the library, ``null`` in the JSON).
- ``"diverged"``: a bias estimate lies more than :data:`PRIOR_Z_LIMIT` prior sigma from its prior
  mean (or is not finite): no sigma is reported, and a warning says so.

``prior_z`` is ``(estimate - prior mean) / prior sigma`` per bias component (6,).

**The likely cause** of an untrusted run is chosen from the evidence, in this order:

1. biases beyond the prior, when the static data show it (``beyond_prior``: a component that the
   static means bound from below, see :func:`kfjax.filter.cal_data.static_bias_lower_bounds`, at
   more than :data:`EVIDENCE_PRIOR_SIGMA` prior sigma): widen ``--bias-prior``;
2. the noise, when the mean NIS is above its bound: what to do depends on where the noise came
   from (``noise_source``): noise the user gave (``"options"``, ``"allan-fit"``) is raised or
   omitted; noise measured from the data (``"data"``, ``"truth"``, ``"default"``) is not the user's
   to omit, so the advice is the zero-velocity tolerance (``--vel-noise``: the base moved) and the
   static segments (``kfjax inspect``);
3. otherwise (innovations within their bounds, an estimate far from its prior) biases beyond the
   prior.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kfjax.filter.kalman import BIAS_NAMES

#: Degrees of freedom of one zero-velocity update.
NIS_DOF = 3
#: Two-sided confidence of the NIS bounds.
NIS_CONFIDENCE = 0.95
#: Above this multiple of the expected mean NIS the covariance is not rescaled but dropped.
SEVERE_NIS_FACTOR = 10.0
#: An estimate further than this many prior sigma from the prior mean counts as diverged.
PRIOR_Z_LIMIT = 10.0

VERDICTS = ("consistent", "conservative", "inconsistent", "diverged")

#: A bias component that the static data bound from below at more than this many prior sigma is
#: evidence that the biases lie beyond the prior.
EVIDENCE_PRIOR_SIGMA = 3.0

#: Noise sources (``info["source"]`` of :func:`kfjax.filter.kf_noise.choose_kalman_noise`) that
#: the user chose, and so can raise or omit.
USER_NOISE_SOURCES = ("options", "allan-fit", "given")


def _noise_advice(noise_source: str | None) -> str:
    if noise_source in USER_NOISE_SOURCES or noise_source is None:
        return ("the assumed noise is below the data's: raise --arw/--vrw (or omit --arw/--vrw/"
                "--noise to take the noise from the data)")
    return ("the innovations exceed the noise measured from the data's static stretches: the "
            "base moved during a static stretch or a segment holds motion; raise --vel-noise, or "
            "check the segments with `kfjax inspect`")


def nis_bounds(n_updates: int, dof: int = NIS_DOF, confidence: float = NIS_CONFIDENCE):
    """Two-sided ``confidence`` bounds of the mean NIS over ``n_updates`` updates."""
    from scipy.stats import chi2

    n = max(int(n_updates), 1)
    a = 0.5 * (1.0 - confidence)
    return float(chi2.ppf(a, dof * n) / n), float(chi2.ppf(1.0 - a, dof * n) / n)


@dataclasses.dataclass(frozen=True)
class Consistency:
    """The consistency of one KF run (see the module docstring).  ``sigma_scale`` multiplies the
    filter's 1-sigma (1 when consistent or conservative, ``inf`` when no sigma is reported)."""

    nis_mean: float
    nis_lower: float
    nis_upper: float
    n_updates: int
    prior_z: np.ndarray
    verdict: str
    sigma_scale: float
    message: str

    @property
    def trusted(self) -> bool:
        """True when the run fits its data (consistent or conservative)."""
        return self.verdict in ("consistent", "conservative")

    def to_dict(self) -> dict:
        return {
            "verdict": self.verdict,
            "nis_mean": self.nis_mean,
            "nis_bounds": [self.nis_lower, self.nis_upper],
            "nis_expected": float(NIS_DOF),
            "n_updates": self.n_updates,
            "prior_z": np.asarray(self.prior_z).tolist(),
            "sigma_scale": None if not math.isfinite(self.sigma_scale) else self.sigma_scale,
            "message": self.message,
        }


def assess(nis_sum, n_updates, estimate, prior_mean, prior_sigma, *, noise_note: str = "",
           where: str = "calibration KF", noise_source: str | None = None,
           beyond_prior: str | None = None) -> Consistency:
    """The verdict of a KF run from its summed NIS over ``n_updates`` updates and its bias
    ``estimate`` (6,) against the ``prior_mean`` (6,) and ``prior_sigma`` (6,) (any one unit per
    component).  ``noise_note`` describes the assumed noise for the message (e.g. "ARW 1e-4
    deg/sqrt(h), VRW 1 micro-g/sqrt(Hz) (the defaults)"); ``noise_source`` says where it came from
    (``info["source"]`` of :func:`kfjax.filter.kf_noise.choose_kalman_noise`; None: unknown, taken as
    the caller's); ``beyond_prior`` is the static data's evidence of biases beyond the prior (one
    phrase, None when there is none).  The advice follows the module docstring's order."""
    n = int(n_updates)
    nis_mean = float(nis_sum) / max(n, 1)
    lo, hi = nis_bounds(n)
    est = np.asarray(estimate, np.float64)
    z = (est - np.asarray(prior_mean, np.float64)) / np.asarray(prior_sigma, np.float64)
    names = BIAS_NAMES
    assumed = f" with {noise_note}" if noise_note else ""
    widen = "widen the prior with --bias-prior DEG_PER_H,UG"
    if beyond_prior:
        cause = f"likely cause: biases beyond the prior ({beyond_prior}); {widen}"
    elif nis_mean > hi:
        cause = "likely cause: " + _noise_advice(noise_source)
    else:
        cause = f"likely cause: biases larger than the prior; {widen}"
    if not (np.all(np.isfinite(est)) and math.isfinite(nis_mean)):
        verdict, scale = "diverged", math.inf
        msg = (f"{where}: the estimate is not finite: the filter diverged{assumed}; "
               + (cause if beyond_prior else "check the input with `kfjax inspect`; "
                  + _noise_advice(noise_source)))
    elif np.max(np.abs(z)) > PRIOR_Z_LIMIT:
        k = int(np.argmax(np.abs(z)))
        verdict, scale = "diverged", math.inf
        msg = (f"{where}: diverged: {names[k]} lies {abs(z[k]):.3g} prior sigma from its prior "
               f"(mean NIS {nis_mean:.3g}, 95% bounds {lo:.3g}-{hi:.3g}){assumed}; {cause}; "
               "no 1-sigma is reported")
    elif nis_mean > hi:
        verdict = "inconsistent"
        severe = nis_mean > SEVERE_NIS_FACTOR * NIS_DOF
        scale = math.inf if severe else math.sqrt(nis_mean / NIS_DOF)
        msg = (f"{where}: inconsistent: mean NIS {nis_mean:.3g} above its 95% bound {hi:.3g} "
               f"(expected {NIS_DOF}){assumed}; {cause}; "
               + ("no 1-sigma is reported" if severe else
                  f"the 1-sigma are scaled by {scale:.3g}"))
    elif nis_mean < lo:
        verdict, scale = "conservative", 1.0
        msg = (f"{where}: conservative: mean NIS {nis_mean:.3g} below its 95% bound {lo:.3g}; "
               "the assumed noise exceeds what the innovations show, so the 1-sigma are upper "
               "bounds")
    else:
        verdict, scale = "consistent", 1.0
        msg = f"{where}: consistent: mean NIS {nis_mean:.3g} within {lo:.3g}-{hi:.3g}"
    return Consistency(nis_mean, lo, hi, n, z, verdict, scale, msg)
