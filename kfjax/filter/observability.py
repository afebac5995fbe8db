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
from kfjax.filter.kalman import MEASUREMENTS, STATE_NAMES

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


def _degree_per_state(B, s, Vt) -> np.ndarray:
    """The SVD degree of observability of each state (n,): 0 for a state outside the observable
    row space ``B`` (r, n; orthonormal rows, within :data:`IN_ROW_SPACE_TOL`), else
    ``(1 / s_0) / sqrt(sum_i Vt[i, k]^2 / s_i^2)`` over the ``r`` nonzero singular values
    ``s`` of the observability matrix (rows ``Vt``)."""
    r, n = B.shape[0], Vt.shape[1]
    deg = np.zeros(n)
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        outside = np.linalg.norm(e - B.T @ (B @ e)) if r else 1.0
        if outside > IN_ROW_SPACE_TOL:
            continue
        w = np.sum(Vt[:r, k] ** 2 / s[:r] ** 2)
        deg[k] = (1.0 / s[0]) / np.sqrt(w) if w > 0 else 0.0
    return deg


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
    return _degree_per_state(B, s, Vt), s


@dataclasses.dataclass(frozen=True)
class ObservabilityResult:
    """The PWCS analysis of a sequence of static positions.

    - ``rank``: rank of the whole sequence's stripped observability matrix (of 12).
    - ``rank_per_position``: the rank of each position alone.
    - ``degree_of_observability``: state name -> degree (0 unobservable, 1 the best observed).
    - ``unobservable``: the state names of degree 0.
    - ``singular_values``: of the scaled matrix, largest first.
    - ``measurements``, ``n_positions``, ``latitude_deg``.
    - ``model``: the filter's state model (``biases``: the 12 states; ``accel``, ``full``,
      ``full30``: :mod:`kfjax.filter.systematic`) and its ``state_names``.
    """

    rank: int
    rank_per_position: list
    degree_of_observability: dict
    unobservable: list
    singular_values: list
    measurements: str
    n_positions: int
    latitude_deg: float
    model: str = "biases"
    state_names: tuple = STATE_NAMES

    def to_dict(self) -> dict:
        return {
            "rank": self.rank,
            "rank_per_position": list(self.rank_per_position),
            "degree_of_observability": dict(self.degree_of_observability),
            "unobservable": list(self.unobservable),
            "singular_values": list(self.singular_values),
            "measurements": self.measurements,
            "n_positions": self.n_positions,
            "n_states": len(self.state_names),
            "state_names": list(self.state_names),
            "model": self.model,
            "latitude_deg": self.latitude_deg,
            "method": ("piece-wise constant system (PWCS) stripped observability matrix over the "
                       "static positions; rank from orthonormal Krylov bases; degree of "
                       "observability from its SVD with states in prior 1-sigma units"
                       if self.model == "biases" else
                       "total observability matrix over the static positions and the turns "
                       "between them (each turn an exact instantaneous jump of the attitude "
                       "error by the gyro errors its rate drives); rank from orthonormal Krylov "
                       "bases; degree of observability from its SVD with states in prior "
                       "1-sigma units"),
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
    from kfjax.filter.positions import as_log_list, positions_from_data, static_positions

    logs = positions_from_data(as_log_list(logs))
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
                 state_sigma=None, model: str = "biases") -> ObservabilityResult:
    """:func:`analyse_positions` of the static positions of calibration data (see
    :func:`log_positions`), at the first log's site; for a systematic-calibration ``model``
    (``accel``, ``full``, ``full30``: :mod:`kfjax.filter.systematic`) :func:`analyse_sequence` of
    the positions and the turns between them (a continuous log's turns; separate logs are joined
    by jumps the gyros do not see)."""
    from kfjax.filter.positions import as_log_list

    first = as_log_list(logs)[0]
    Cs = log_positions(logs, rotations)
    if model == "biases":
        return analyse_positions(Cs, first.latitude_rad, first.height_m, measurements,
                                 state_sigma)
    return analyse_sequence(Cs, first.latitude_rad, first.height_m, model,
                            measurements=measurements, state_sigma=state_sigma,
                            continuous=len(as_log_list(logs)) == 1)


# --------------------------------------------------------------------------------------------
# the systematic-calibration models: positions and the turns between them

#: Dwell (s) of a static position in the transition between pieces (the rank does not depend on
#: it; the degree only weakly).
DEFAULT_DWELL_S = 60.0


def systematic_model(model: str, C_bn, lat_rad: float, height_m: float = 0.0, w_b=None,
                     measurements: str = "velocity") -> tuple[np.ndarray, np.ndarray]:
    """``(F, H)`` of a piece of constant attitude ``C_bn`` for a systematic-calibration model
    (:mod:`kfjax.filter.systematic`): body rate ``w_b`` (rad/s, (3,), default the Earth rate
    alone, a static position), specific force ``-g^n``; ``F`` (n, n) per second, ``H`` the
    zero velocity (3, n) (the Earth-rate measurement is not modelled here)."""
    from kfjax.filter.systematic_model import error_rows, n_states

    check_measurements(measurements)
    if measurements != "velocity":
        raise ConfigError("the systematic-calibration models are analysed with the velocity "
                          f"measurement only, got {measurements!r}")
    n = n_states(model)
    C = np.asarray(C_bn, np.float64)
    w = np.asarray(earth.earth_rate_n(lat_rad), np.float64)
    f = -np.asarray(earth.gravity_n(lat_rad, height_m), np.float64)
    wb = C.T @ w if w_b is None else np.asarray(w_b, np.float64)
    F11, F12 = error_rows(model, C, f, w, wb, C.T @ f)
    F = np.zeros((n, n))
    F[:6, :6] = np.asarray(F11)
    F[:6, 6:] = np.asarray(F12)
    H = np.zeros((3, n))
    H[:, 3:6] = np.eye(3)
    return F, H


def turn_jump(model: str, C_start, rotvec) -> np.ndarray:
    """The transition (n, n) of the error state over a turn of the body by ``rotvec`` (rad, in
    the body at the turn's start, attitude ``C_start``), taken as instantaneous: only what the
    turn's rate drives acts, the gyro's ``dK_g w`` on the attitude,

        phi <- phi - C_start Gamma(theta) J_g(a) theta_g,
        Gamma(theta) = int_0^theta exp(s [a x]) ds
                     = theta I + (1 - cos theta) [a x] + (theta - sin theta) [a x]^2,

    (``a`` the unit axis, ``theta`` the angle, ``J_g(a)`` the gyro terms' Jacobian at ``a``),
    exact for any rate profile about a fixed axis.  The bias, Earth-rate and specific-force
    terms over the turn vanish with its duration; they only add to what the static positions
    show.  It keeps the symmetry of ``full30`` exact: ``phi = C delta``, ``M_g = M_a = [delta x]``
    is unobservable (``exp(theta [a x]) = I + Gamma(theta) [a x]``)."""
    from kfjax.filter.systematic_model import model_terms, n_states, term_jacobian

    n = n_states(model)
    gt, _ = model_terms(model)
    Jm = np.eye(n)
    rv = np.asarray(rotvec, np.float64)
    th = float(np.linalg.norm(rv))
    if th == 0.0 or not gt:
        return Jm
    a = rv / th
    K = skew_batch(a)
    G = th * np.eye(3) + (1.0 - np.cos(th)) * K + (th - np.sin(th)) * (K @ K)
    Jm[0:3, 12:12 + len(gt)] = -np.asarray(C_start, np.float64) @ G @ term_jacobian(gt, a)
    return Jm


def sequence_pieces(attitudes, lat_rad: float, height_m: float, model: str,
                    dwell_s: float = DEFAULT_DWELL_S, continuous: bool = True):
    """The total observability matrix of a rotation sequence as ``(Phi, F, H)`` triples, whose
    rows are ``H F^k Phi`` (k = 0..n-1; ``Phi`` the transition from the start to the piece):
    each static position ``j`` (constant ``F_j``; then ``Phi <- exp(F_j dwell_s) Phi``) and,
    between consecutive positions of a continuous log, the turn from one to the next
    (:func:`turn_jump`, ``Phi <- J Phi``).  Separate logs (``continuous=False``) are joined by
    jumps the gyros do not see (``Phi`` unchanged)."""
    from scipy.linalg import expm
    from scipy.spatial.transform import Rotation

    Cs = [np.asarray(C, np.float64) for C in attitudes]
    out = []
    Phi = None
    for j, C in enumerate(Cs):
        F, H = systematic_model(model, C, lat_rad, height_m)
        Phi = np.eye(F.shape[0]) if Phi is None else Phi
        out.append((Phi, F, H))
        Phi = expm(F * dwell_s) @ Phi
        if j + 1 < len(Cs) and continuous:
            rv = Rotation.from_matrix(C.T @ Cs[j + 1]).as_rotvec()
            Phi = turn_jump(model, C, rv) @ Phi
    return out


def _krylov_rows(triples, n: int, tol: float = RANK_TOL) -> np.ndarray:
    """An orthonormal basis (rows) of the span of the rows of ``H F^k Phi`` (k = 0..n-1) over
    ``(Phi, F, H)`` triples (:func:`_krylov_basis` with a transition on the right)."""
    basis: list[np.ndarray] = []

    def add(v):
        n0 = np.linalg.norm(v)
        if n0 == 0.0:
            return
        v = v / n0
        for _ in range(2):
            for b in basis:
                v = v - (b @ v) * b
        r = np.linalg.norm(v)
        if r > tol:
            basis.append(v / r)

    for Phi, F, H in triples:
        rows = [np.asarray(h, np.float64) for h in H]
        for _ in range(n):
            new = []
            for h in rows:
                add(h @ Phi)
                new.append(h @ F)
            rows = new
    return np.array(basis) if basis else np.zeros((0, n))


def sequence_state_sigma(model: str, prior=None) -> np.ndarray:
    """The state scale of a systematic model's SVD degree: :data:`DEFAULT_STATE_SIGMA` and the
    new states' prior 1-sigma (:class:`~kfjax.filter.systematic.SystematicPrior`)."""
    from kfjax.filter.systematic_model import SystematicPrior

    prior = SystematicPrior() if prior is None else prior
    return np.concatenate([DEFAULT_STATE_SIGMA, prior.state_sigma(model)])


def analyse_sequence(attitudes, lat_rad: float, height_m: float = 0.0, model: str = "accel",
                     measurements: str = "velocity", state_sigma=None,
                     continuous: bool = True, time_unit_s: float = 100.0) -> ObservabilityResult:
    """Observability of a systematic-calibration model (:mod:`kfjax.filter.systematic`) over a
    rotation sequence: static positions (body-to-navigation attitudes ``attitudes``) joined by
    turns (:func:`turn_jump`; ``continuous=False``: separate logs, joined by jumps).

    The turns make the system time-varying, so the analysis is of the *total* observability
    matrix (:func:`sequence_pieces`): the rows ``H F_j^k Phi(t_j)`` of every static position,
    ``Phi`` the transition from the start through the dwells and turns (not the stripped matrix:
    what a turn's gyro errors do to the attitude shows only in the positions after it).
    Rank from orthonormal Krylov bases; the degree of each state as
    :func:`degree_of_observability` on the same rows, the states in prior 1-sigma units
    (``state_sigma``, default :func:`sequence_state_sigma`), each block normalised.  The
    ``rank_per_position`` lists the static positions' own ranks."""
    from kfjax.filter.systematic_model import state_names

    check_measurements(measurements)
    Cs = [np.asarray(C, np.float64) for C in attitudes]
    if not Cs:
        raise ConfigError("observability needs at least one static position")
    names = state_names(model)
    n = len(names)
    triples = sequence_pieces(Cs, lat_rad, height_m, model, continuous=continuous)
    rank = _krylov_rows(triples, n).shape[0]
    per_pos = [_krylov_rows([(np.eye(n), *systematic_model(model, C, lat_rad, height_m))],
                            n).shape[0] for C in Cs]
    sig = sequence_state_sigma(model) if state_sigma is None else np.asarray(state_sigma)
    S = np.diag(sig)
    Si = np.diag(1.0 / sig)
    scaled = [(Si @ Phi @ S, Si @ F @ S * time_unit_s, H @ S) for Phi, F, H in triples]
    B = _krylov_rows(scaled, n)
    blocks = []
    for Phi, F, H in scaled:
        M = H / DEFAULT_MEASUREMENT_DENSITY[0] * np.sqrt(time_unit_s)
        for _ in range(n):
            row = M @ Phi
            nrm = np.linalg.norm(row)
            blocks.append(row / nrm if nrm > 0 else row)
            M = M @ F
    Q = np.vstack(blocks)
    _, s, Vt = np.linalg.svd(Q, full_matrices=False)
    deg = _degree_per_state(B, s, Vt)
    degree = {nm: float(v) for nm, v in zip(names, deg, strict=True)}
    return ObservabilityResult(
        rank=int(rank), rank_per_position=per_pos, degree_of_observability=degree,
        unobservable=[nm for nm, v in degree.items() if v == 0.0],
        singular_values=[float(v) for v in s], measurements=measurements,
        n_positions=len(Cs), latitude_deg=float(np.rad2deg(lat_rad)), model=model,
        state_names=names)
