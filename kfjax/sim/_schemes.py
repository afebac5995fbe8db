"""IMU simulator, part 4: rotation schemes (multi-position and turntable sequences), simulated
exactly.

**A scheme is data** (:class:`RotationScheme`): a name, an initial attitude (roll, pitch, heading
in degrees, the :mod:`kfjax.core.rotation` convention), an initial static dwell, and a list of
steps (:class:`RotationStep`), each a smooth turn followed by a static dwell:

- ``axis``: ``"x"``, ``"y"``, ``"z"`` (optionally signed, ``"-x"``) or a 3-vector;
- ``frame``: ``"body"`` (the axis is fixed in the body, as a turntable's gimbal or a hand turning
  the IMU about one of its own axes; PSINS ``attrottt``) or ``"nav"`` (a local-level ENU axis,
  x = East, y = North, z = Up, fixed to the Earth);
- ``angle_deg``: the turn (right-handed about the axis), ``turn_s``: its duration, ``dwell_s``:
  the static dwell after it.

**Exact simulation.**  A rotation about an axis fixed in the Earth-fixed local-level frame, or
about one fixed in the body, is the same motion: ``C_bn(t) = C_k exp(theta(t) [a x])`` with
``a`` in body axes (for a NAV axis ``a = C_k^T a_n``, ``C_k`` the attitude at the start of the
turn, since ``exp(theta [a_n x]) C_k = C_k exp(theta [(C_k^T a_n) x])``).  So every turn of a
scheme is a single-axis turntable turn, and :func:`simulate_scheme` generates it as the
two-position simulator does (:mod:`kfjax.sim._error_model`): the angle profile
:func:`~kfjax.sim.smooth_rotation_angle` (zero rate and acceleration at both ends, peak rate
``2 angle / turn_s``), the interval integrals of ``w_ib^b = C_bn(t)^T w_ie^n + theta'(t) a`` and
``f^b = C_bn(t)^T [0, 0, g]`` by 6-node Gauss-Legendre quadrature (the table rate in closed form),
then the error model of :mod:`kfjax.sim._error_model` (scale factors and misalignments, biases,
noise).  This is the physics of a turntable on the Earth, independent of any navigation
algorithm: the alternative, an attitude history through the inverse strapdown of
:mod:`kfjax.sim._trajectory`, is exact for kfjax's own mechanisation by construction, so it would
hide the mechanisation's coning/sculling error from a test instead of measuring it.  Checked in
``tests/test_schemes.py``: ``kfjax.nav.strapdown.navigate`` at full rate on a noise-free scheme
log returns each dwell's nominal attitude to < 1e-9 rad and stays at rest.

Nominal attitudes are composed exactly: turns by multiples of 90 deg use exact cosines and sines
(0, +-1), so the six-face poses are exactly axis-aligned.  Their Euler angles are extracted
without the gimbal-lock loss of ``asin`` (pitch = atan2; at pitch +-90 deg, where roll and heading
are one angle, roll is 0 and the heading carries it), so the segment attitudes rebuild ``C_bn`` to
rounding also for the "y up" and "y down" poses.

**The log** (:class:`~kfjax.io.data.ImuLog`): segments ``position1, rotation1, position2, ...``:
each dwell a static segment with its nominal attitude, each turn a rotation segment with its
axis in body axes (``"x"``, ``"y"``, ``"z"`` with a signed angle when the body axis is a
coordinate axis, else the unit 3-vector), as a two-position log carries them; the truth as in
every simulated log; ``extra["scheme"]`` is the scheme as a dict (:meth:`RotationScheme.to_dict`).

**Scheme files** (:func:`load_scheme`, ``kfjax simulate multi-position --set scheme_file=PATH``):
JSON, one object::

    {
      "name": "my-scheme",
      "initial_attitude_deg": [0, 0, 0],
      "initial_dwell_s": 60,
      "turn_s": 10, "dwell_s": 30,
      "steps": [
        {"axis": "z", "angle_deg": 180},
        {"axis": "-x", "frame": "body", "angle_deg": 90, "turn_s": 9, "dwell_s": 20},
        {"axis": [0, 0, 1], "frame": "nav", "angle_deg": -90}
      ],
      "description": "optional text"
    }

``initial_attitude_deg`` is (roll, pitch, heading) in degrees; ``turn_s`` and ``dwell_s`` at the
top are the defaults of the steps that do not give their own; ``frame`` defaults to ``"body"``.
Durations in seconds (each a whole number of samples at the simulated rate), angles in degrees.
Unknown keys are an error (a misspelt key would otherwise be silently ignored).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.units import DEG
from kfjax.io.data import ImuLog, Segment, Truth
from kfjax.sim._error_model import (
    _AXIS_TERMS,
    _GL_NODES,
    _GL_WEIGHTS,
    ImuErrorModel,
    _measured_increments,
)
from kfjax.sim._static import (
    _CAL_STREAM,
    PSINS_SITE,
    _check_rate,
    _check_site,
    _n_samples,
    _scenario_streams,
    _x64,
    smooth_rotation_angle,
)

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: The frames a step's axis can be given in.
FRAMES = ("body", "nav")
#: The largest scheme file read (bytes).
MAX_SCHEME_FILE_BYTES = 1_000_000
#: The most steps a scheme may have.
MAX_STEPS = 10_000


# ------------------------------------------------------------------------------------------------
# The data
# ------------------------------------------------------------------------------------------------


def _finite(where: str, value: Any, *, positive=False, non_negative=False) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        f = float("nan")
    if isinstance(value, bool) or not math.isfinite(f):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    if positive and not f > 0:
        raise ConfigError(f"{where}: must be > 0 (s), got {value!r}")
    if non_negative and f < 0:
        raise ConfigError(f"{where}: must be >= 0 (s), got {value!r}")
    return f


def _axis_vector(where: str, axis: Any) -> np.ndarray:
    """Unit vector of "x", "-y", ... or a non-zero 3-vector."""
    if isinstance(axis, str):
        s = axis.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        key = s.lstrip("+-")
        if key in _AXES and len(s) - len(key) <= 1:
            return sign * np.array(_AXES[key])
        raise ConfigError(f"{where}: expected x, y, z (optionally signed, -x) or 3 numbers, "
                          f"got {axis!r}")
    try:
        vec = np.asarray(axis, dtype=np.float64)
    except (TypeError, ValueError):
        vec = np.zeros(0)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or not np.any(vec):
        raise ConfigError(f"{where}: expected x, y, z (optionally signed) or a finite non-zero "
                          f"3-vector, got {axis!r}")
    return vec / np.linalg.norm(vec)


@dataclasses.dataclass(frozen=True)
class RotationStep:
    """One step of a scheme: a smooth turn, then a static dwell.

    ``axis``: ``"x"``, ``"y"``, ``"z"`` (optionally signed) or a 3-vector (normalised);
    ``angle_deg``: deg, right-handed about the axis; ``frame``: ``"body"`` (an axis fixed in the
    body, at the attitude where the turn starts) or ``"nav"`` (local-level ENU: x East, y North,
    z Up); ``turn_s``: the turn's duration (s, > 0; mean rate ``angle / turn_s``, peak twice it);
    ``dwell_s``: the static dwell after the turn (s, >= 0).
    """

    axis: Any
    angle_deg: float
    frame: str = "body"
    turn_s: float = 10.0
    dwell_s: float = 30.0

    def __post_init__(self):
        self.validate("step")

    def validate(self, where: str) -> None:
        """Check and normalise the fields (a :class:`ConfigError` naming ``where.field``)."""
        axis = self.axis
        if isinstance(axis, str):
            _axis_vector(f"{where}.axis", axis)
            object.__setattr__(self, "axis", axis.strip().lower())
        else:
            _axis_vector(f"{where}.axis", axis)
            object.__setattr__(self, "axis", tuple(float(v) for v in axis))
        if self.frame not in FRAMES:
            raise ConfigError(f"{where}.frame: expected 'body' or 'nav', got {self.frame!r}")
        object.__setattr__(self, "angle_deg", _finite(f"{where}.angle_deg", self.angle_deg))
        object.__setattr__(self, "turn_s", _finite(f"{where}.turn_s", self.turn_s, positive=True))
        object.__setattr__(self, "dwell_s",
                           _finite(f"{where}.dwell_s", self.dwell_s, non_negative=True))

    @property
    def axis_vector(self) -> np.ndarray:
        """The unit axis (3,), in the step's frame."""
        return _axis_vector("axis", self.axis)

    def to_dict(self) -> dict:
        """The step as a JSON-able dict (a step of the scheme-file format)."""
        return {"axis": self.axis if isinstance(self.axis, str) else list(self.axis),
                "frame": self.frame, "angle_deg": self.angle_deg, "turn_s": self.turn_s,
                "dwell_s": self.dwell_s}


@dataclasses.dataclass(frozen=True)
class RotationScheme:
    """A calibration scheme: ``name``, ``initial_attitude_deg`` (roll, pitch, heading, deg),
    ``initial_dwell_s`` (s, the first static position), ``steps`` (:class:`RotationStep`, each a
    turn then a dwell) and a ``description``.  It has ``1 + len(steps)`` static positions when
    every dwell is positive.  :meth:`to_dict` / :meth:`from_dict` are the scheme-file format (see
    the module docstring)."""

    name: str
    initial_attitude_deg: tuple[float, float, float]
    initial_dwell_s: float
    steps: tuple[RotationStep, ...]
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError(f"name: expected a non-empty string, got {self.name!r}")
        att = self.initial_attitude_deg
        if isinstance(att, (str, bytes)) or np.shape(att) != (3,):
            raise ConfigError(f"initial_attitude_deg: expected 3 numbers (roll, pitch, heading "
                              f"deg), got {att!r}")
        object.__setattr__(self, "initial_attitude_deg", tuple(
            _finite(f"initial_attitude_deg[{i}]", v) for i, v in enumerate(att)))
        object.__setattr__(self, "initial_dwell_s", _finite(
            "initial_dwell_s", self.initial_dwell_s, non_negative=True))
        steps = tuple(self.steps)
        if not steps:
            raise ConfigError("steps: a scheme needs at least one step (a turn and a dwell)")
        if len(steps) > MAX_STEPS:
            raise ConfigError(f"steps: {len(steps)} steps, at most {MAX_STEPS}")
        for i, s in enumerate(steps):
            if not isinstance(s, RotationStep):
                raise ConfigError(f"steps[{i}]: expected a RotationStep, got {type(s).__name__}")
        object.__setattr__(self, "steps", steps)
        if not isinstance(self.description, str):
            raise ConfigError("description: expected a string")

    # -- views ------------------------------------------------------------------------------
    @property
    def n_positions(self) -> int:
        """Static positions (dwells longer than 0)."""
        return int(self.initial_dwell_s > 0) + sum(s.dwell_s > 0 for s in self.steps)

    @property
    def duration_s(self) -> float:
        """Total duration (s)."""
        return self.initial_dwell_s + sum(s.turn_s + s.dwell_s for s in self.steps)

    def attitudes(self) -> list[np.ndarray]:
        """The nominal ``C_bn`` (3, 3) of every position: the initial one, then after each step
        (``1 + len(steps)`` matrices, whatever the dwells)."""
        c = _dcm_from_euler_deg(*self.initial_attitude_deg)
        out = [c]
        for step in self.steps:
            a = _body_axis(step, c)
            c = c @ _rotation(a, step.angle_deg)
            out.append(c)
        return out

    def up_axes(self) -> list[str]:
        """The body axis nearest to up at each position, e.g. ``["+z", "-z", "+x", ...]``, with
        ``"~"`` in front when it is more than 1 deg off vertical (a tilted pose)."""
        out = []
        for c in self.attitudes():
            u = c[2]  # C_bn^T [0, 0, 1]: the up direction in body axes
            i = int(np.argmax(np.abs(u)))
            tilted = abs(u[i]) < math.cos(1.0 * DEG)
            out.append(("~" if tilted else "") + ("+" if u[i] > 0 else "-") + "xyz"[i])
        return out

    def with_times(self, *, dwell_s: float | None = None, turn_s: float | None = None,
                   initial_dwell_s: float | None = None) -> RotationScheme:
        """A copy with every step's ``dwell_s`` / ``turn_s`` and the ``initial_dwell_s`` replaced
        (None keeps them): the same poses in a shorter or longer log."""
        steps = tuple(dataclasses.replace(
            s, **({} if dwell_s is None else {"dwell_s": dwell_s}),
            **({} if turn_s is None else {"turn_s": turn_s})) for s in self.steps)
        return dataclasses.replace(
            self, steps=steps,
            initial_dwell_s=self.initial_dwell_s if initial_dwell_s is None else initial_dwell_s)

    # -- the file format --------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The scheme as a JSON-able dict (the scheme-file format)."""
        return {"name": self.name, "initial_attitude_deg": list(self.initial_attitude_deg),
                "initial_dwell_s": self.initial_dwell_s,
                "steps": [s.to_dict() for s in self.steps], "description": self.description}

    @classmethod
    def from_dict(cls, d: Any, where: str = "scheme") -> RotationScheme:
        """Inverse of :meth:`to_dict` (the scheme-file format, with the top-level ``turn_s`` and
        ``dwell_s`` defaults); a :class:`ConfigError` names the field on bad input."""
        if not isinstance(d, dict):
            raise ConfigError(f"{where}: expected a JSON object, got {type(d).__name__}")
        top = {"name", "initial_attitude_deg", "initial_dwell_s", "steps", "description",
               "turn_s", "dwell_s"}
        unknown = sorted(set(d) - top)
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: "
                              f"{', '.join(sorted(top))}")
        for key in ("name", "initial_attitude_deg", "steps"):
            if key not in d:
                raise ConfigError(f"{where}: missing key '{key}'")
        defaults = {}
        for key in ("turn_s", "dwell_s"):
            if key in d:
                defaults[key] = _finite(f"{where}: {key}", d[key], positive=key == "turn_s",
                                        non_negative=True)
        steps_in = d["steps"]
        if not isinstance(steps_in, list) or not steps_in:
            raise ConfigError(f"{where}: steps: expected a non-empty list of steps")
        if len(steps_in) > MAX_STEPS:
            raise ConfigError(f"{where}: steps: {len(steps_in)} steps, at most {MAX_STEPS}")
        step_keys = {"axis", "frame", "angle_deg", "turn_s", "dwell_s"}
        steps = []
        for i, s in enumerate(steps_in):
            w = f"{where}: steps[{i}]"
            if not isinstance(s, dict):
                raise ConfigError(f"{w}: expected an object with axis, angle_deg (and frame, "
                                  f"turn_s, dwell_s), got {type(s).__name__}")
            unknown = sorted(set(s) - step_keys)
            if unknown:
                raise ConfigError(f"{w}: unknown key(s) {', '.join(unknown)}; valid: "
                                  f"{', '.join(sorted(step_keys))}")
            for key in ("axis", "angle_deg"):
                if key not in s:
                    raise ConfigError(f"{w}: missing key '{key}'")
            kw = {**defaults, **s}
            try:
                steps.append(RotationStep(**kw))
            except ConfigError as exc:
                raise ConfigError(f"{w}.{str(exc).removeprefix('step.')}") from None
        try:
            return cls(name=d["name"], initial_attitude_deg=d["initial_attitude_deg"],
                       initial_dwell_s=d.get("initial_dwell_s", defaults.get("dwell_s", 30.0)),
                       steps=tuple(steps), description=d.get("description", ""))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None


# ------------------------------------------------------------------------------------------------
# Geometry (NumPy float64)
# ------------------------------------------------------------------------------------------------


def _cos_sin_deg(angle_deg: float) -> tuple[float, float]:
    """cos and sin of an angle in degrees, exact (0, +-1) for multiples of 90 deg."""
    q = angle_deg / 90.0
    if q == round(q):
        return {0: (1.0, 0.0), 1: (0.0, 1.0), 2: (-1.0, 0.0), 3: (0.0, -1.0)}[int(round(q)) % 4]
    a = angle_deg * DEG
    return math.cos(a), math.sin(a)


def _rotation(axis: np.ndarray, angle_deg: float) -> np.ndarray:
    """``exp(angle [a x])`` (Rodrigues) for a unit axis."""
    c, s = _cos_sin_deg(angle_deg)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return c * np.eye(3) + s * k + (1.0 - c) * np.outer(axis, axis)


def _dcm_from_euler_deg(roll_deg, pitch_deg, heading_deg) -> np.ndarray:
    """``C_bn = Rz(-heading) Rx(pitch) Ry(roll)`` (exact for multiples of 90 deg)."""
    cr, sr = _cos_sin_deg(roll_deg)
    cp, sp = _cos_sin_deg(pitch_deg)
    ch, sh = _cos_sin_deg(-heading_deg)
    rz = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    ry = np.array([[cr, 0.0, sr], [0.0, 1.0, 0.0], [-sr, 0.0, cr]])
    return rz @ rx @ ry


def euler_deg_from_dcm(c) -> tuple[float, float, float]:
    """``(roll, pitch, heading)`` in degrees of ``C_bn`` (heading in [0, 360)), accurate at any
    pitch: pitch by atan2 (not asin, which loses half the digits near +-90 deg); at the gimbal lock
    (pitch +-90 deg, where only a combination of roll and heading is defined) roll is 0; the
    heading is then taken from ``C_bn Ry(roll)^T Rx(pitch)^T = Rz(-heading)``, so the three angles
    rebuild ``C_bn`` to rounding whatever the pitch."""
    c = np.asarray(c, np.float64)
    hyp = math.hypot(c[2, 0], c[2, 2])
    pitch = math.atan2(c[2, 1], hyp)
    roll = math.atan2(-c[2, 0], c[2, 2]) if hyp > 1e-12 else 0.0
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    m = np.array([[cr, 0.0, sr], [sp * sr, cp, -sp * cr], [-cp * sr, sp, cp * cr]])
    n = c @ m.T
    heading = math.atan2(n[0, 1], n[0, 0])
    h = math.degrees(heading) % 360.0
    return math.degrees(roll) + 0.0, math.degrees(pitch) + 0.0, (0.0 if h == 360.0 else h + 0.0)


def _body_axis(step: RotationStep, c_start: np.ndarray) -> np.ndarray:
    """The step's axis in body axes at the start of its turn (a NAV axis is ``C_k^T a_n``)."""
    a = step.axis_vector
    if step.frame == "nav":
        a = c_start.T @ a
        a = a / np.linalg.norm(a)
    return a


def _axis_label(a: np.ndarray, angle_deg: float) -> tuple[Any, float]:
    """The rotation segment's ``(axis, angle_deg)``: ``"x"``/``"y"``/``"z"`` with a signed angle
    when ``a`` is within 1e-12 of a signed coordinate axis, else the unit vector (a list)."""
    i = int(np.argmax(np.abs(a)))
    if abs(abs(a[i]) - 1.0) < 1e-12 and np.all(np.abs(np.delete(a, i)) < 1e-12):
        return "xyz"[i], (angle_deg if a[i] > 0 else -angle_deg)
    return [float(v) for v in a], angle_deg


def _turn_rates(c0, axis, angle_rad, n_rot, dt, w_ie_n, f_n):
    """Interval-mean true rates (n_rot, 3) of a smooth turn ``C(t) = c0 exp(theta(t) [a x])``
    (the formulas of :func:`kfjax.sim._static._generate`)."""
    rot_time = n_rot * dt
    s0 = np.arange(n_rot) * dt
    s1 = np.arange(1, n_rot + 1) * dt
    nodes = 0.5 * (s0 + s1)[:, None] + 0.5 * dt * _GL_NODES[None, :]
    th = smooth_rotation_angle(nodes, rot_time, angle_rad)
    wq = 0.5 * _GL_WEIGHTS[None, :]
    mean_cos = np.sum(wq * np.cos(th), axis=1)[:, None]
    mean_sin = np.sum(wq * np.sin(th), axis=1)[:, None]
    mean_1mc = np.sum(wq * 2.0 * np.sin(0.5 * th) ** 2, axis=1)[:, None]
    dth = (smooth_rotation_angle(s1, rot_time, angle_rad)
           - smooth_rotation_angle(s0, rot_time, angle_rad))[:, None]
    u_g = c0.T @ w_ie_n
    u_a = c0.T @ f_n
    rate_g = (u_g * mean_cos - np.cross(axis, u_g) * mean_sin
              + np.dot(axis, u_g) * axis * mean_1mc + axis * (dth / dt))
    rate_a = (u_a * mean_cos - np.cross(axis, u_a) * mean_sin
              + np.dot(axis, u_a) * axis * mean_1mc)
    return rate_g, rate_a


# ------------------------------------------------------------------------------------------------
# The schemes
# ------------------------------------------------------------------------------------------------


def _steps(rows, turn_s_per_90: float, dwell_s: float, frame: str = "body"):
    """Steps from ``(axis, angle_deg)`` rows; the turn time proportional to the angle
    (``turn_s_per_90`` per 90 deg; a smaller turn takes the same time as a 90 deg one)."""
    return tuple(RotationStep(axis=a, angle_deg=float(ang), frame=frame,
                              turn_s=turn_s_per_90 * max(1.0, abs(ang) / 90.0), dwell_s=dwell_s)
                 for a, ang in rows)


def _builtin() -> dict[str, RotationScheme]:
    schemes = [
        RotationScheme(
            name="two-position",
            initial_attitude_deg=(0.0, 0.0, 0.0),
            initial_dwell_s=140.0,
            steps=(RotationStep("z", 180.0, "body", turn_s=20.0, dwell_s=140.0),),
            description=(
                "The paper's and PSINS test_align_two_position's scheme as a scheme: level, "
                "heading 0, 140 s; a 180 deg turn about body z (up) in 20 s; 140 s. Two "
                "positions; resolves no scale factor (the paper's Section 2.2)."),
        ),
        RotationScheme(
            name="turntable-3axis",
            initial_attitude_deg=(0.0, 0.0, 0.0),
            initial_dwell_s=60.0,
            steps=_steps([("z", 180), ("x", 90), ("y", -180), ("x", 90), ("z", 180), ("x", 90),
                          ("y", -180), ("z", 90), ("x", 180), ("y", 180), ("x", -180)],
                         turn_s_per_90=9.0, dwell_s=60.0),
            description=(
                "A three-axis turntable sequence at the paper's table rate (90 deg in 9 s, 180 deg "
                "in 18 s: peak 20 deg/s): from level, heading 0, each body axis up and down, each "
                "at two headings 180 deg apart (12 positions, up axis +z +z +y +y -z -z -y -y -x "
                "-x +x +x): a 180 deg turn about the vertical body axis (z, y, z, y, x, x, in "
                "both senses) alternating with a 90 or 180 deg tilt about a horizontal one; 60 s "
                "at each position; about 15 min. kfjax's design (the paper names a three-axis "
                "turntable but gives no sequence beyond its two positions)."),
        ),
        RotationScheme(
            name="nineteen-position",
            initial_attitude_deg=(-90.0, 0.0, 90.0),
            initial_dwell_s=20.0,
            steps=_steps([("y", 90)] * 3 + [("y", -90)] * 3 + [("z", 90)] + [("x", 90)] * 3
                         + [("x", -90)] * 3 + [("z", 90)] * 2 + [("z", -90)] * 3,
                         turn_s_per_90=9.0, dwell_s=20.0),
            description=(
                "The 19-position systematic-calibration scheme of Xie Bo et al., 'Multiposition "
                "calibration method of laser gyro SINS' (J. Chinese Inertial Technology, 2011), as "
                "PSINS' demo of sysclbt runs it (attrottt): initial attitude PSINS att0 = "
                "[pitch 0, roll -90, yaw -90] deg (kfjax roll -90, pitch 0, heading 90), 18 turns "
                "of 90 deg in 9 s about BODY axes: +y x3, -y x3, +z, +x x3, -x x3, +z x2, -z x3; "
                "a 20 s dwell at each of the 19 positions (PSINS' default dwells are 10 s before "
                "and 10 s after each turn, i.e. 20 s between turns); about 9 min."),
        ),
        RotationScheme(
            name="six-position",
            initial_attitude_deg=(0.0, 0.0, 0.0),
            initial_dwell_s=30.0,
            steps=_steps([("y", 90), ("z", 90), ("x", 90), ("y", 90), ("z", 90)],
                         turn_s_per_90=2.0, dwell_s=4.0),
            description=(
                "Hand-held six-position scheme (imucal's Ferraris layout, imu_tk's poses): each "
                "body axis up and down (up axis +z -x +y -z +x -y), by 90 deg turns about body y, "
                "z, x, y, z. Dwell times of imu_tk's defaults: the first static interval 30 s "
                "(init_interval_duration), then 4 s per pose (imu_tk needs >= 100 samples a "
                "pose; Tedaldi et al. 2014 advise 1-4 s); turns of a hand, 2 s per 90 deg. "
                "About 1 min."),
        ),
        RotationScheme(
            name="twelve-position",
            initial_attitude_deg=(0.0, 0.0, 0.0),
            initial_dwell_s=30.0,
            steps=_steps([("x", 45)] * 4 + [("y", 45)] * 2 + [("z", 45)] * 4 + [("y", 45)],
                         turn_s_per_90=2.0, dwell_s=4.0),
            description=(
                "Hand-held twelve-position scheme (imu_tk's minimum of 12 static intervals): the "
                "six faces and six edge poses 45 deg between two faces, alternating, by 45 deg "
                "turns about horizontal body axes (x x x x y y z z z z y): up +z, (y+z), +y, "
                "(y-z), -z, (x-z), +x, (x-y), -y, (-x-y), -x, (-x-z); every pair of axes shares "
                "an edge pose. Dwells as six-position: 30 s first, 4 s per pose; "
                "2 s per turn. About 1.6 min."),
        ),
    ]
    return {s.name: s for s in schemes}


_BUILTIN = _builtin()
#: Names of the built-in schemes (:func:`scheme`).
SCHEMES: tuple[str, ...] = tuple(_BUILTIN)


def scheme(name: str) -> RotationScheme:
    """The built-in scheme ``name`` (one of :data:`SCHEMES`); see each one's ``description``."""
    return _by_name(name)


def _by_name(name: str) -> RotationScheme:
    if not isinstance(name, str) or name not in _BUILTIN:
        raise ConfigError(f"scheme: unknown scheme {name!r}; valid: {', '.join(SCHEMES)}")
    return _BUILTIN[name]


def load_scheme(path) -> RotationScheme:
    """A scheme from a JSON file (the format in the module docstring); :class:`ConfigError`
    naming the file and the field on bad input."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError:
        raise ConfigError(f"scheme file {path}: no such file") from None
    if size > MAX_SCHEME_FILE_BYTES:
        raise ConfigError(f"scheme file {path}: {size} bytes, more than a scheme "
                          f"({MAX_SCHEME_FILE_BYTES} bytes at most)")
    try:
        obj = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"scheme file {path}: not a JSON file ({exc})") from None
    return RotationScheme.from_dict(obj, where=f"scheme file {path}")


# ------------------------------------------------------------------------------------------------
# Simulation
# ------------------------------------------------------------------------------------------------


def simulate_scheme(
    scheme: RotationScheme | str,
    *,
    errors: ImuErrorModel,
    seed: int = 0,
    rate_hz: float = 100.0,
    latitude_deg: float = PSINS_SITE[0],
    longitude_deg: float = PSINS_SITE[1],
    height_m: float = PSINS_SITE[2],
    sample_kind: str = "increment",
    truth_rate_hz: float = 10.0,
) -> ImuLog:
    """One continuous log of a rotation scheme on an Earth-fixed turntable (or hand).

    **Arguments:** ``scheme`` (a :class:`RotationScheme` or a built-in name, :data:`SCHEMES`),
    ``errors`` (:class:`ImuErrorModel`; ``ImuErrorModel.none()`` for a perfect IMU), ``seed``
    (int >= 0; the noise is the seed's first-log stream, as :func:`simulate_two_position`),
    ``rate_hz`` (Hz; every duration of the scheme must be a whole number of samples), the site
    (deg, deg, m; default PSINS' 34 N, 116 E, 480 m), ``sample_kind`` ("increment" or "rate"),
    ``truth_rate_hz``.

    **Returns:** an :class:`ImuLog` with segments ``position1, rotation1, position2, ...`` (static
    positions with nominal attitudes, rotations with body axis and angle), the truth, and
    ``extra = {"scenario": "multi-position", "scheme": scheme.to_dict(), "seed": seed}``.  See the
    module docstring for the physics.
    """
    from kfjax.core.earth import OMEGA_IE_RAD_PER_S, normal_gravity
    from kfjax.sim._static import _seed_sequence
    from kfjax.sim._trajectory import _quat_from_dcm_batch

    if isinstance(scheme, str):
        scheme = _by_name(scheme)
    if not isinstance(scheme, RotationScheme):
        raise ConfigError(f"scheme: expected a RotationScheme or a name, got "
                          f"{type(scheme).__name__}")
    if not isinstance(errors, ImuErrorModel):
        raise ConfigError(f"errors: expected an ImuErrorModel, got {type(errors).__name__}")
    if sample_kind not in ("increment", "rate"):
        raise ConfigError(f"sample_kind: expected 'increment' or 'rate', got {sample_kind!r}")
    _seed_sequence(seed)
    rate = _check_rate(rate_hz)
    tr = _check_rate(truth_rate_hz)
    lat_deg, lon_deg, h = _check_site(latitude_deg, longitude_deg, height_m)
    dt = 1.0 / rate
    lat = lat_deg * DEG
    g = float(_x64(normal_gravity, lat, h))
    w_ie_n = np.array([0.0, OMEGA_IE_RAD_PER_S * math.cos(lat), OMEGA_IE_RAD_PER_S * math.sin(lat)])
    f_n = np.array([0.0, 0.0, g])

    # pieces: ("static", n, C) and ("turn", n, C_start, body axis, angle_deg)
    c = _dcm_from_euler_deg(*scheme.initial_attitude_deg)
    pieces: list[tuple] = [("static", _n_samples("initial_dwell_s", scheme.initial_dwell_s, rate,
                                                allow_zero=True), c)]
    for i, step in enumerate(scheme.steps):
        a = _body_axis(step, c)
        n_rot = _n_samples(f"steps[{i}].turn_s", step.turn_s, rate, allow_zero=False)
        pieces.append(("turn", n_rot, c, a, step.angle_deg))
        c = c @ _rotation(a, step.angle_deg)
        pieces.append(("static", _n_samples(f"steps[{i}].dwell_s", step.dwell_s, rate,
                                            allow_zero=True), c))
    n = sum(p[1] for p in pieces)

    rate_g = np.empty((n, 3))
    rate_a = np.empty((n, 3))
    segs: list[Segment] = []
    k = 0
    n_pos = n_rot_seg = 0
    for p in pieces:
        m = p[1]
        sl = slice(k, k + m)
        t0, t1 = k * dt, (k + m) * dt
        if p[0] == "static":
            if m:
                rate_g[sl] = p[2].T @ w_ie_n
                rate_a[sl] = p[2].T @ f_n
                n_pos += 1
                r, pi, hd = euler_deg_from_dcm(p[2])
                segs.append(Segment(f"position{n_pos}", "static", t0, t1, r, pi, hd))
        else:
            _, _, c0, a, ang = p
            rate_g[sl], rate_a[sl] = _turn_rates(c0, a, ang * DEG, m, dt, w_ie_n, f_n)
            n_rot_seg += 1
            label, seg_angle = _axis_label(a, ang)
            segs.append(Segment(f"rotation{n_rot_seg}", "rotation", t0, t1, axis=label,
                                angle_deg=seg_angle))
        k += m

    ss = _scenario_streams(seed)[_CAL_STREAM]
    gyro, accel, bg, ba = _measured_increments(rate_g * dt, rate_a * dt, errors, dt, ss)
    error_free = (not any(np.any(errors.vector_si(x)) for x in _AXIS_TERMS)
                  and not errors.has_scale_or_misalignment)
    if sample_kind == "rate":
        gyro, accel = (rate_g, rate_a) if error_free else (gyro / dt, accel / dt)
    t_s = np.arange(1, n + 1, dtype=np.float64) / rate

    # truth series at the sample-end times, ~truth_rate_hz
    decim = max(1, int(round(rate / tr)))
    idx = np.arange(decim - 1, n, decim)
    c_series = np.empty((idx.size, 3, 3))
    k = 0
    for p in pieces:
        m = p[1]
        sel = (idx >= k) & (idx < k + m)
        if np.any(sel):
            if p[0] == "static":
                c_series[sel] = p[2]
            else:
                _, _, c0, a, ang = p
                theta = smooth_rotation_angle((idx[sel] + 1 - k) * dt, m * dt, ang * DEG)
                ct, st = np.cos(theta)[:, None, None], np.sin(theta)[:, None, None]
                kx = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
                rot = ct * np.eye(3) + st * kx + (1.0 - ct) * np.outer(a, a)
                c_series[sel] = c0 @ rot
        k += m
    truth = Truth(
        gyro_bias_rad_per_s=errors.gyro_bias_rad_per_s.copy(),
        accel_bias_m_per_s2=errors.accel_bias_m_per_s2.copy(),
        noise=errors.to_dict(),
        initial_roll_pitch_heading_deg=tuple(float(v) for v in scheme.initial_attitude_deg),
        series_t_s=t_s[idx],
        series_quat_bn=_quat_from_dcm_batch(c_series),
        series_gyro_bias_rad_per_s=np.ascontiguousarray(bg[idx]),
        series_accel_bias_m_per_s2=np.ascontiguousarray(ba[idx]),
    )
    return ImuLog(
        t_s=t_s,
        gyro=np.ascontiguousarray(gyro, dtype=np.float64),
        accel=np.ascontiguousarray(accel, dtype=np.float64),
        kind=sample_kind,  # type: ignore[arg-type]
        rate_hz=rate,
        latitude_rad=lat,
        longitude_rad=lon_deg * DEG,
        height_m=float(h),
        segments=tuple(segs),
        truth=truth,
        source="<simulated>",
        extra={"scenario": "multi-position", "scheme": scheme.to_dict(), "seed": int(seed)},
    )
