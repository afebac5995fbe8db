"""Navigation against a reference trajectory (the paper's field tests: Section 4.2, Tables 5-9).

The reference is the truth series of a log (``Truth.series_t_s`` with ``series_position_llh`` and
``series_vel_enu_m_per_s``: what :func:`kfjax.sim.simulate_field` stores; a DGPS/INS
reference can be stored the same way in a native MCAP file).  :func:`reference_errors` samples the
navigation at the reference times inside the navigated span and reports, per axis [east, north],
the RMS and the *signed* maximum (the value of largest magnitude, as the paper's Tables 6 and 8
print it) of the velocity error (m/s) and the position error (m):
``dp_E = (lon - lon_ref) (R_N + h) cos(lat_ref)``, ``dp_N = (lat - lat_ref) (R_M + h)``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from kfjax.core.errors import ConfigError, DataError
from kfjax.io.data import ImuLog
from kfjax.io.load import load_log


@dataclasses.dataclass(frozen=True)
class Reference:
    """A reference trajectory: sample-end times ``t_s`` (s, the log's time base), ``lat_rad``,
    ``lon_rad``, ``height_m`` and ENU velocity ``vel_enu_m_per_s`` (N, 3); ``source`` for
    messages."""

    t_s: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    height_m: np.ndarray
    vel_enu_m_per_s: np.ndarray
    source: str = "truth"


def reference_from_log(log: ImuLog, what: str = "truth") -> Reference:
    """The reference trajectory kept in ``log``'s truth; a :class:`ConfigError` if it has none."""
    tr = log.truth
    if tr is None or tr.series_position_llh is None or tr.series_vel_enu_m_per_s is None:
        raise ConfigError(f"{log.source}: --reference {what}: the log has no reference trajectory "
                          "(truth series lat_rad/lon_rad/height_m, vel_e/vel_n/vel_u); simulate a "
                          "field scenario ('kfjax simulate field-straight') or give REF.mcap")
    llh = np.asarray(tr.series_position_llh, np.float64)
    return Reference(np.asarray(tr.series_t_s, np.float64), llh[:, 0], llh[:, 1], llh[:, 2],
                     np.asarray(tr.series_vel_enu_m_per_s, np.float64), what)


def load_reference(spec: str, log: ImuLog, recover: bool = False) -> Reference:
    """``"truth"``: the log's own truth; otherwise a native MCAP file whose truth series holds the
    reference (``recover``: keep the whole MCAP chunks before any damage, as ``--recover``)."""
    if spec == "truth":
        return reference_from_log(log, "truth")
    if not Path(spec).exists():
        raise ConfigError(f"--reference {spec}: no such file; give 'truth' or a native .mcap "
                          "whose truth series carries the reference trajectory")
    return reference_from_log(load_log(spec, recover=recover), spec)


def _signed_max(x: np.ndarray) -> np.ndarray:
    i = np.argmax(np.abs(x), axis=0)
    return x[i, np.arange(x.shape[1])]


def reference_errors(log: ImuLog, hist, nav_start_s: float, ref: Reference) -> dict:
    """East/north velocity and position errors of a navigation ``hist`` (a
    :class:`~kfjax.nav.strapdown.NavHistory` of :func:`kfjax.filter.navigation.navigate_log` with the
    vertical channel held, started at rest at the log's site ``nav_start_s`` after the log's
    start) against ``ref``.

    **Returns** a dict: ``rms_velocity_error_m_per_s`` [E, N], ``max_velocity_error_m_per_s``
    [E, N] (signed), ``rms_position_error_m`` [E, N], ``max_position_error_m`` [E, N] (signed),
    ``n_reference_samples``, and ``series`` (``t_s``, ``dv_e``, ``dv_n``, ``dp_e``, ``dp_n``:
    numpy arrays at the reference times, for plots).
    """
    from kfjax.core.earth import radii

    t0 = float(log.t_s[0]) - log.dt_s + float(nav_start_s)
    t_nav = t0 + np.asarray(hist.t_s, np.float64)
    pos = np.asarray(hist.pos_en_m, np.float64)
    vel = np.asarray(hist.vel_enu_m_per_s, np.float64)
    tol = 1e-6 * log.dt_s
    m = (ref.t_s >= t_nav[0] - tol) & (ref.t_s <= t_nav[-1] + tol)
    if not np.any(m):
        raise DataError(f"{log.source}: the reference ({ref.source}) has no sample inside the "
                        f"navigated span {t_nav[0]:g} .. {t_nav[-1]:g} s; give a reference on the "
                        "log's time base")
    tr = ref.t_s[m]
    e = np.interp(tr, t_nav, pos[:, 0])
    n = np.interp(tr, t_nav, pos[:, 1])
    ve = np.interp(tr, t_nav, vel[:, 0])
    vn = np.interp(tr, t_nav, vel[:, 1])
    lat0, lon0, h0 = log.latitude_rad, log.longitude_rad, log.height_m
    r_m0, r_n0 = (float(x) for x in radii(lat0))
    lat = lat0 + n / (r_m0 + h0)
    lon = lon0 + e / ((r_n0 + h0) * np.cos(lat0))
    lat_r, lon_r, h_r = ref.lat_rad[m], ref.lon_rad[m], ref.height_m[m]
    r_m, r_n = (np.asarray(x, np.float64) for x in radii(lat_r))
    dp = np.stack([(lon - lon_r) * (r_n + h_r) * np.cos(lat_r), (lat - lat_r) * (r_m + h_r)], 1)
    dv = np.stack([ve - ref.vel_enu_m_per_s[m, 0], vn - ref.vel_enu_m_per_s[m, 1]], 1)
    rms = lambda x: np.sqrt(np.mean(x**2, axis=0)).tolist()  # noqa: E731
    return {
        "rms_velocity_error_m_per_s": rms(dv),
        "max_velocity_error_m_per_s": _signed_max(dv).tolist(),
        "rms_position_error_m": rms(dp),
        "max_position_error_m": _signed_max(dp).tolist(),
        "n_reference_samples": int(tr.size),
        "series": {"t_s": tr, "dv_e": dv[:, 0], "dv_n": dv[:, 1], "dp_e": dp[:, 0],
                   "dp_n": dp[:, 1]},
    }


def plot_reference_errors(results: dict[str, dict], title: str):
    """The paper's Figures 17-26 in one figure: east/north velocity error (m/s) and east/north
    position error (m) against time, one line per entry of ``results`` (name -> the dict of
    :func:`reference_errors`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    panels = (("dv_e", "east velocity error (m/s)"), ("dv_n", "north velocity error (m/s)"),
              ("dp_e", "east position error (m)"), ("dp_n", "north position error (m)"))
    for ax, (key, label) in zip(axes.ravel(), panels):
        for name, res in results.items():
            s = res["series"]
            ax.plot(s["t_s"], s[key], lw=0.9, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
