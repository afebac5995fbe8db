"""In-memory IMU data set: samples, metadata and (for simulated data) the truth.

:class:`ImuLog` is what every loader returns (native MCAP, PSINS ``.imu``, CSV) and what the
simulator produces; every command works on it.  It is plain NumPy (float64), validated on
construction by :func:`kfjax.io.validate.validate_log` in the loaders.

Sample layout: ``t_s[k]`` is the time (s) at the *end* of sample interval k; for increment data
``gyro[k]`` is the angle increment (rad) and ``accel[k]`` the velocity increment (m/s) over
``(t_s[k] - dt, t_s[k]]``; for rate data they are angular rate (rad/s) and specific force (m/s^2).
Axes are body axes x Right, y Forward, z Up (RFU).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np

from kfjax.core.units import DEG

SampleKind = Literal["rate", "increment"]


@dataclasses.dataclass(frozen=True)
class Segment:
    """A stretch of a log: ``kind`` is ``"static"`` or ``"rotation"``.

    Static segments carry their nominal attitude (roll, pitch, heading in degrees, the
    :mod:`kfjax.rotation` convention).  Rotation segments carry the nominal rotation
    (``axis`` in body axes, "x"/"y"/"z" or a 3-vector, ``angle_deg``).
    """

    name: str
    kind: Literal["static", "rotation"]
    start_s: float
    end_s: float
    roll_deg: float | None = None
    pitch_deg: float | None = None
    heading_deg: float | None = None
    axis: Any = None
    angle_deg: float | None = None

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if isinstance(d["axis"], np.ndarray):
            d["axis"] = d["axis"].tolist()
        return {k: v for k, v in d.items() if v is not None}

    @classmethod
    def from_dict(cls, d: dict) -> Segment:
        fields = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in fields})


@dataclasses.dataclass(frozen=True)
class Truth:
    """What a simulator knows: constant biases (SI, body axes), noise parameters, attitude.

    ``gyro_bias_rad_per_s`` / ``accel_bias_m_per_s2``: the constant (turn-on) bias part.
    ``noise``: the error-model parameters in human units (the simulator's ``ImuErrorModel`` as a
    dict).  ``initial_roll_pitch_heading_deg``: attitude at ``t_s[0] - dt``.
    ``series_t_s`` / ``series_quat_bn`` / ``series_gyro_bias_rad_per_s`` /
    ``series_accel_bias_m_per_s2``: optional decimated truth series (attitude quaternion
    scalar-first b->n, total bias including drift).  Moving (trajectory) logs also carry
    ``series_position_llh`` (N, 3: latitude rad, longitude rad, height m) and
    ``series_vel_enu_m_per_s`` (N, 3): the reference trajectory at ``series_t_s``.
    """

    gyro_bias_rad_per_s: np.ndarray
    accel_bias_m_per_s2: np.ndarray
    noise: dict
    initial_roll_pitch_heading_deg: tuple[float, float, float]
    series_t_s: np.ndarray | None = None
    series_quat_bn: np.ndarray | None = None
    series_gyro_bias_rad_per_s: np.ndarray | None = None
    series_accel_bias_m_per_s2: np.ndarray | None = None
    series_position_llh: np.ndarray | None = None
    series_vel_enu_m_per_s: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class ImuLog:
    """An IMU log: float64 samples in SI units, body axes RFU, plus metadata.

    ``rate_hz`` is the nominal sample rate; ``latitude_rad``/``longitude_rad``/``height_m`` the
    (static) site; ``segments`` describes static positions and rotations; ``truth`` is set for
    simulated data; ``source`` names where the data came from (file path) for error messages.
    """

    t_s: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    kind: SampleKind
    rate_hz: float
    latitude_rad: float
    longitude_rad: float
    height_m: float
    segments: tuple[Segment, ...] = ()
    truth: Truth | None = None
    source: str = "<memory>"
    body_frame: str = "RFU"
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.dt_s

    def increments(self) -> tuple[np.ndarray, np.ndarray]:
        """``(dtheta_rad, dv_m_per_s)`` per sample, shape (N, 3) each.

        Rate samples are instantaneous values at ``t_s[k]``; the increment over the interval ending
        there is the trapezoid :func:`increments_from_rates`.
        """
        if self.kind == "increment":
            return self.gyro, self.accel
        return increments_from_rates(self.gyro, self.dt_s), increments_from_rates(self.accel, self.dt_s)

    def rates(self) -> tuple[np.ndarray, np.ndarray]:
        """``(omega_rad_per_s, f_m_per_s2)`` per sample, shape (N, 3) each."""
        if self.kind == "rate":
            return self.gyro, self.accel
        return self.gyro / self.dt_s, self.accel / self.dt_s

    def slice_time(self, start_s: float, end_s: float) -> ImuLog:
        """Samples with ``start_s < t <= end_s`` (times as in ``t_s``)."""
        m = (self.t_s > start_s) & (self.t_s <= end_s)
        return dataclasses.replace(self, t_s=self.t_s[m], gyro=self.gyro[m], accel=self.accel[m])

    def metadata(self) -> dict:
        """The dataset metadata as a JSON-able dict (what the native MCAP file stores)."""
        return {
            "latitude_deg": self.latitude_rad / DEG,
            "longitude_deg": self.longitude_rad / DEG,
            "height_m": self.height_m,
            "rate_hz": self.rate_hz,
            "sample_kind": self.kind,
            "body_frame": self.body_frame,
            "segments": [s.to_dict() for s in self.segments],
            **({"extra": self.extra} if self.extra else {}),
        }

    def static_segments(self) -> list[Segment]:
        return [s for s in self.segments if s.kind == "static"]


def increments_from_rates(rate: np.ndarray, dt_s: float) -> np.ndarray:
    """Trapezoidal increments ``(r[k-1] + r[k]) dt / 2`` of instantaneous rate samples (N, 3).

    The first sample has no predecessor and gets ``r[0] dt``.  This is the linear-rate model pyins
    uses; coning/sculling then act in the navigation through the previous increment.
    """
    rate = np.asarray(rate, dtype=np.float64)
    inc = np.empty_like(rate)
    inc[0] = rate[0] * dt_s
    inc[1:] = 0.5 * (rate[1:] + rate[:-1]) * dt_s
    return inc
