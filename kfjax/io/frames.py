"""Body frames: the signed axis permutations between the body axes a file states ("RFU", "FRD",
"FLU") and kfjax's RFU (x right, y forward, z up), exact in float64 (:func:`to_rfu`,
:func:`from_rfu`).
"""

from __future__ import annotations

import numpy as np

from kfjax.core.errors import ConfigError

#: Rotations from other body frames to RFU: ``v_rfu = M @ v_frame``.
BODY_FRAME_TO_RFU: dict[str, np.ndarray] = {
    "RFU": np.eye(3),
    # FRD: x Forward, y Right, z Down  ->  RFU = (y, x, -z)
    "FRD": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    # FLU: x Forward, y Left, z Up     ->  RFU = (-y, x, z)
    "FLU": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


def body_frame_key(body_frame: str) -> str:
    """``body_frame`` upper-cased, or :class:`ConfigError` when it is not one of
    :data:`BODY_FRAME_TO_RFU`."""
    key = str(body_frame).upper()
    if key not in BODY_FRAME_TO_RFU:
        raise ConfigError(f"unknown body frame {body_frame!r}: use one of "
                          f"{', '.join(BODY_FRAME_TO_RFU)}")
    return key


def to_rfu(vectors: np.ndarray, body_frame: str) -> np.ndarray:
    """Rotate (N, 3) body-axis vectors from ``body_frame`` ("RFU", "FRD", "FLU") to RFU."""
    return _signed_permutation(vectors, BODY_FRAME_TO_RFU[body_frame_key(body_frame)])


def _signed_permutation(vectors: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``vectors @ m.T`` for a signed permutation matrix ``m``, by indexing: exact, and an Inf
    in one axis stays in that axis (a matrix product would spread NaN from ``Inf * 0``)."""
    v = np.asarray(vectors, dtype=np.float64)
    idx = np.argmax(np.abs(m), axis=1)
    sign = m[np.arange(3), idx]
    out = v[..., idx]
    for axis in range(3):
        if sign[axis] < 0:
            out[..., axis] = -out[..., axis]
    return out


def from_rfu(vectors: np.ndarray, body_frame: str) -> np.ndarray:
    """Rotate (N, 3) RFU body-axis vectors into ``body_frame`` (the inverse of :func:`to_rfu`).

    The rotations are axis permutations with signs, so both directions are exact in float64.
    """
    return _signed_permutation(vectors, BODY_FRAME_TO_RFU[body_frame_key(body_frame)].T)
