"""Observability of the calibration filter's 12 states over a sequence of static positions: the
piece-wise constant system (PWCS) analysis and the SVD degree of observability of the paper's
Section 2.

**The model.**  In static position ``j`` (body-to-navigation attitude ``C_j``, latitude ``L``) the
error dynamics of :mod:`kfjax.filter.kalman` are constant::

    F_j = [ -(w_ie x)  0  -C_j  0  ]        w_ie = Omega [0, cos L, sin L],  f^n = [0, 0, g]
          [  (f^n x)   0   0   C_j ]
          [           0_{6x12}     ]

with the measurement ``H`` of the filter: the zero velocity (``H_v = [0 I 0 0]``, the paper's
eq. 10) and, with ``measurements="velocity+earth-rate"``, the static gyro output against the known
Earth rate (``H_w = [C_j^T (w_ie x), 0, I, 0]``, :mod:`kfjax.filter.kalman`).

**PWCS** (Goshen-Meskin and Bar-Itzhack, IEEE T-AES 1992).  Position ``j`` alone has the
observability matrix ``O_j = [H; H F_j; ...; H F_j^11]``; the sequence has the stripped
observability matrix ``Q_s = [O_1; O_2; ...]``, whose rank equals that of the total one when the
null space of each ``O_j`` lies in the null space of ``F_j`` (true of this model: an unobservable
state of a static position does not move the velocity).

**Against the paper.**  It gives rank 7 for one position (eps_E, eps_N, eps_U, nab_E, nab_N not
separated from the attitude) and 11 for two, "except eps_U".  The exact ranks here
(``tests/test_observability.py``): one position 7 with the horizontal velocity measured (the
classic static-alignment model, ``measurements="horizontal-velocity"``) and 9 with the filter's
full zero-velocity update (dv_U and nab_U added), the same five states of degree 0; two positions
turned about the vertical 12, eps_z observable only through the Earth rate's slow rotation of the
attitude error and the weakest gyro bias by its degree.  The paper's two figures do not come
from one model.

**Numerics.**  The powers of ``F_j`` mix g ~ 10 m/s^2 with the Earth rate ~7e-5 rad/s, so the
rows of ``O_j`` span dozens of orders of magnitude and a plain SVD of ``Q_s`` cannot tell a weak
direction from rounding.  The rank is computed instead from the Krylov subspaces that ``O_j``
spans, ``span{H^T, F^T H^T, ...}``, built with orthonormal bases (each new direction kept when its
part outside the basis is above ``RANK_TOL`` of its length).  The SVD degree of observability is
then computed on a scaled matrix: states in units of their prior 1-sigma (``state_sigma``),
measurements in units of their noise 1-sigma and time in units of ``time_unit_s``, each block
``H F_j^k`` normalised, so each row block weighs alike.

**Degree of observability of a state** ``k`` (0 to 1): with ``Q_s = U S V^T`` (scaled, rank ``r``),
``d_k = s_1^{-1} / sqrt(sum_{i <= r} V_ki^2 / s_i^2)`` if ``e_k`` lies in the row space of ``Q_s``
(its part outside below ``RANK_TOL``), else 0.  It is ``s_i / s_1`` when ``e_k`` is the singular
vector ``v_i`` (the usual reading of the SVD method: the state the singular value belongs to) and
is defined for any ``e_k`` (a state that several singular vectors share gets the harmonic blend).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError
from kfjax.core.rotation import skew_batch

#: The filter's state names, in order.
STATE_NAMES = ("phi_E", "phi_N", "phi_U", "dv_E", "dv_N", "dv_U",
               "eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")
#: The measurement sets of the calibration filter.
MEASUREMENTS = ("velocity", "velocity+earth-rate")
#: ... and of the analysis, which also has the classic static-alignment model of the horizontal
#: velocity only (its one-position rank 7 is the paper's figure).
ANALYSIS_MEASUREMENTS = MEASUREMENTS + ("horizontal-velocity",)
#: A direction counts as independent when its part outside the span of the others is above this
#: fraction of its length.
RANK_TOL = 1e-9
N = 12


def check_measurements(measurements: str) -> str:
    if measurements not in ANALYSIS_MEASUREMENTS:
        raise ConfigError(f"measurements must be one of {', '.join(ANALYSIS_MEASUREMENTS)}; got "
                          f"{measurements!r}")
    return measurements


def static_model(C_bn, lat_rad: float, height_m: float = 0.0,
                 measurements: str = "velocity") -> tuple[np.ndarray, np.ndarray]:
    """``(F, H)`` of one static position: ``C_bn`` (3, 3) body to navigation (ENU), latitude (rad),
    height (m).  ``F`` (12, 12) per second; ``H`` (3, 12) or (6, 12): velocity, then Earth rate."""
    check_measurements(measurements)
    C = np.asarray(C_bn, np.float64)
    w = np.asarray(earth.earth_rate_n(lat_rad), np.float64)
    f = -np.asarray(earth.gravity_n(lat_rad, height_m), np.float64)
    F = np.zeros((N, N))
    F[0:3, 0:3] = -skew_batch(w)
    F[0:3, 6:9] = -C
    F[3:6, 0:3] = skew_batch(f)
    F[3:6, 9:12] = C
    H = np.zeros((3, N))
    H[:, 3:6] = np.eye(3)
    if measurements == "horizontal-velocity":
        H = H[:2]
    if measurements == "velocity+earth-rate":
        Hw = np.zeros((3, N))
        Hw[:, 0:3] = C.T @ skew_batch(w)
        Hw[:, 6:9] = np.eye(3)
        H = np.vstack([H, Hw])
    return F, H


def observability_matrix(F, H) -> np.ndarray:
    """``O = [H; H F; ...; H F^(n-1)]`` (n = 12) of one constant system."""
    blocks, M = [], np.asarray(H, np.float64)
    for _ in range(N):
        blocks.append(M)
        M = M @ F
    return np.vstack(blocks)


def _krylov_basis(pairs) -> np.ndarray:
    """An orthonormal basis (rows) of the span of the rows of ``H F^k`` over all ``(F, H)`` pairs
    and k = 0..11: each candidate row normalised, its part in the basis removed twice
    (Gram-Schmidt with reorthogonalisation), kept when what is left is above ``RANK_TOL``."""
    basis: list[np.ndarray] = []

    def add(v):
        n0 = np.linalg.norm(v)
        if n0 == 0.0:
            return False
        v = v / n0
        for _ in range(2):
            for b in basis:
                v = v - (b @ v) * b
        r = np.linalg.norm(v)
        if r > RANK_TOL:
            basis.append(v / r)
            return True
        return False

    for F, H in pairs:
        rows = [np.asarray(h, np.float64) for h in H]
        for _ in range(N):
            new = []
            for h in rows:
                add(h)
                new.append(h @ F)
            rows = new
    return np.array(basis) if basis else np.zeros((0, N))


def rank_of(pairs) -> int:
    """The rank of the stripped observability matrix of the ``(F, H)`` pairs."""
    return int(_krylov_basis(pairs).shape[0])


def _scaled_som(pairs, state_sigma, time_unit_s, meas_sigma) -> np.ndarray:
    S = np.diag(state_sigma)
    blocks = []
    for F, H in pairs:
        Fs = np.linalg.solve(S, F @ S) * time_unit_s  # states in prior sigmas, time in units
        w = np.array([meas_sigma[0]] * 3 + [meas_sigma[1]] * 3)[: H.shape[0]]
        M = (np.asarray(H, np.float64) / w[:, None]) @ S  # measurements in their noise sigma
        for _ in range(N):
            nrm = np.linalg.norm(M)
            blocks.append(M / nrm if nrm > 0 else M)
            M = M @ Fs
    return np.vstack(blocks)


#: A state counts as observable when its unit vector (in prior-sigma units) lies this close to the
#: observable subspace.  Not a rounding tolerance: a position's attitude measured from data is
#: tilted by its accelerometer bias (1e-4 rad for 100 micro-g), which mixes the vertical
#: accelerometer with the unobservable horizontal ones by as much; exactly level, the distance
#: is 0 or of order 1.
IN_ROW_SPACE_TOL = 1e-2


def degree_of_observability(pairs, state_sigma, time_unit_s: float = 1.0,
                            meas_sigma=None) -> tuple[np.ndarray, np.ndarray]:
    """``(degree (12,), singular values)`` of the scaled stripped observability matrix (module
    docstring); ``meas_sigma``: the (velocity m/s, gyro rad/s) measurement 1-sigma over the time
    unit (default :data:`DEFAULT_MEASUREMENT_DENSITY` over ``time_unit_s``)."""
    if meas_sigma is None:
        meas_sigma = DEFAULT_MEASUREMENT_DENSITY / np.sqrt(time_unit_s)
    Q = _scaled_som(pairs, np.asarray(state_sigma, np.float64), time_unit_s, meas_sigma)
    _, s, Vt = np.linalg.svd(Q, full_matrices=False)
    # the row space from the well-conditioned Krylov basis (scaled the same way)
    S = np.diag(state_sigma)
    B = _krylov_basis([(np.linalg.solve(S, F @ S), H @ S) for F, H in pairs])
    r = B.shape[0]
    deg = np.zeros(N)
    for k in range(N):
        e = np.zeros(N)
        e[k] = 1.0
        outside = np.linalg.norm(e - B.T @ (B @ e)) if r else 1.0
        if outside > IN_ROW_SPACE_TOL:
            continue
        w = np.sum(Vt[:r, k] ** 2 / s[:r] ** 2)
        deg[k] = (1.0 / s[0]) / np.sqrt(w) if w > 0 else 0.0
    return deg, s


@dataclasses.dataclass(frozen=True)
class ObservabilityResult:
    """The PWCS analysis of a sequence of static positions.

    - ``rank``: rank of the whole sequence's stripped observability matrix (of 12).
    - ``rank_per_position``: the rank of each position alone.
    - ``degree_of_observability``: state name -> degree (0 unobservable, 1 the best observed).
    - ``unobservable``: the state names of degree 0.
    - ``singular_values``: of the scaled matrix, largest first.
    - ``measurements``, ``n_positions``, ``latitude_deg``.
    """

    rank: int
    rank_per_position: list
    degree_of_observability: dict
    unobservable: list
    singular_values: list
    measurements: str
    n_positions: int
    latitude_deg: float

    def to_dict(self) -> dict:
        return {
            "rank": self.rank,
            "rank_per_position": list(self.rank_per_position),
            "degree_of_observability": dict(self.degree_of_observability),
            "unobservable": list(self.unobservable),
            "singular_values": list(self.singular_values),
            "measurements": self.measurements,
            "n_positions": self.n_positions,
            "n_states": N,
            "state_names": list(STATE_NAMES),
            "latitude_deg": self.latitude_deg,
            "method": "piece-wise constant system (PWCS) stripped observability matrix over the "
                      "static positions; rank from orthonormal Krylov bases; degree of "
                      "observability from its SVD with states in prior 1-sigma units",
        }


#: Default state scale of the SVD: the filter's default prior 1-sigma (attitude 1 deg, velocity
#: 0.1 m/s, gyro 0.1 deg/h, accelerometer 1000 micro-g), SI.
DEFAULT_STATE_SIGMA = np.array([np.deg2rad(1.0)] * 3 + [0.1] * 3
                               + [np.deg2rad(0.1) / 3600.0] * 3 + [1000e-6 * 9.80665] * 3)


#: Default measurement noise densities of the SVD's scaling: the filter's default zero-velocity
#: noise (0.01 m/s at 100 Hz: 1e-3 m/s sqrt(s)) and gyro white noise (ARW 1e-4 deg/sqrt(h)).
DEFAULT_MEASUREMENT_DENSITY = np.array([1e-3, np.deg2rad(1e-4) / 60.0])


def analyse_positions(attitudes, lat_rad: float, height_m: float = 0.0,
                      measurements: str = "velocity", state_sigma=None,
                      time_unit_s: float = 100.0) -> ObservabilityResult:
    """The PWCS analysis of static positions with body-to-navigation attitudes ``attitudes``
    (a list of (3, 3)), at latitude ``lat_rad`` (rad) and ``height_m`` (m).

    ``state_sigma`` (12,): the state scale of the SVD degree (default
    :data:`DEFAULT_STATE_SIGMA`); ``time_unit_s``: the time unit of the scaled powers of ``F``.
    The ranks do not depend on either."""
    check_measurements(measurements)
    Cs = [np.asarray(C, np.float64) for C in attitudes]
    if not Cs:
        raise ConfigError("observability needs at least one static position")
    pairs = [static_model(C, lat_rad, height_m, measurements) for C in Cs]
    sig = DEFAULT_STATE_SIGMA if state_sigma is None else np.asarray(state_sigma, np.float64)
    deg, s = degree_of_observability(pairs, sig, time_unit_s)
    degree = {name: float(v) for name, v in zip(STATE_NAMES, deg, strict=True)}
    return ObservabilityResult(
        rank=rank_of(pairs),
        rank_per_position=[rank_of([p]) for p in pairs],
        degree_of_observability=degree,
        unobservable=[n for n, v in degree.items() if v == 0.0],
        singular_values=[float(v) for v in s],
        measurements=measurements,
        n_positions=len(Cs),
        latitude_deg=float(np.rad2deg(lat_rad)),
    )


def _level_attitude(log, seg) -> np.ndarray:
    """The attitude of a static stretch from its data when its metadata has none: roll and pitch
    from the mean specific force, the heading from Earth rate where it is usable (else 0: the
    ranks and degrees depend on it only weakly)."""
    from kfjax.core.rotation import dcm_from_euler_np
    from kfjax.noise.static_detect import segment_attitude

    sl = log if seg is None else log.slice_time(seg.start_s, seg.end_s)
    w, f = sl.rates()
    w, f = np.asarray(w, np.float64), np.asarray(f, np.float64)
    roll, pitch, heading, _, _ = segment_attitude(f.mean(0), w.mean(0), log.latitude_rad,
                                                  w.shape[0], float(np.std(w, axis=0).max()))
    return dcm_from_euler_np(np.deg2rad(roll), np.deg2rad(pitch), np.deg2rad(heading or 0.0))


def log_positions(logs, rotations=None) -> list[np.ndarray]:
    """The body-to-navigation attitude (3, 3) of each static position of calibration data (one
    log with static segments, detected when its metadata names fewer than two, or separate static
    logs linked by ``rotations``), as the calibration uses them; a log with one static stretch
    gives one position."""
    from kfjax.core.errors import DataError
    from kfjax.filter.cal_data import _segment_dcm
    from kfjax.filter.two_position import _as_list, _positions_from_data, static_positions

    logs = _positions_from_data(_as_list(logs))
    try:
        positions = static_positions(logs, rotations)
    except DataError:
        if len(logs) != 1:
            raise
        statics = [s for s in logs[0].segments if s.kind == "static"]
        positions = [(logs[0], statics[0] if statics else None, np.eye(3))]
    lg1, seg1, _ = positions[0]
    C1 = _segment_dcm(seg1)
    if C1 is None:
        C1 = _level_attitude(lg1, seg1)
    return [C1 @ R for _, _, R in positions]


def analyse_logs(logs, rotations=None, measurements: str = "velocity",
                 state_sigma=None) -> ObservabilityResult:
    """:func:`analyse_positions` of the static positions of calibration data (see
    :func:`log_positions`), at the first log's site."""
    from kfjax.filter.two_position import _as_list

    first = _as_list(logs)[0]
    Cs = log_positions(logs, rotations)
    return analyse_positions(Cs, first.latitude_rad, first.height_m, measurements, state_sigma)
