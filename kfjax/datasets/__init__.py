"""Real IMU data sets shipped with kfjax, each with its licence and provenance beside the file.

=============================  ======================================================  ============
name                           what                                                    licence
=============================  ======================================================  ============
``psins-lasergyro``            PSINS ring-laser-gyro SIMU, 30.8 min quasi-static on a  BSD-2-Clause
                               vehicle, Xi'an, 100 Hz increments (PSINS ``.imu``)
``imucal-ferraris``            imucal's example Ferraris session: 6 static poses + 3   MIT
                               turns, MEMS, 102.4 Hz, deg/s and m/s^2
``imucal-ferraris-annotated``  imucal's annotated Ferraris session, raw counts,        MIT
                               204.8 Hz (imucal's regression test of its calibration)
=============================  ======================================================  ============

From Python: :func:`psins_lasergyro`, :func:`imucal_ferraris` (one call, an :class:`ImuLog`),
:func:`list_datasets` (the table above as dicts).  Everywhere a command or :func:`kfjax.load_log`
takes a file, the name works too (``kfjax allan psins-lasergyro``): :func:`dataset_path` maps it
to the shipped file.  Each folder holds ``LICENSE`` and ``PROVENANCE.md`` (source commit, format,
units, parse check).  The PSINS text and imucal's CSVs are shipped gzip-compressed, byte for byte;
the imucal sessions are also shipped as native MCAP (converted by :func:`kfjax.import_imucal`;
regenerate with ``python -m kfjax.datasets --regenerate``).

imucal records no site: the loaders use the MaD Lab's in Erlangen (:data:`IMUCAL_SITE`, an
assumption; for a MEMS sensor it only sets gravity, 9.8097 m/s^2, and an Earth rate far below
its bias).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: Assumed site of imucal's sessions (MaD Lab, FAU Erlangen): latitude, longitude (deg), height (m).
IMUCAL_SITE = (49.58, 11.03, 280.0)
#: Nominal scales of imucal's raw annotated session (module :mod:`kfjax.io.imucal`): 2048 counts/g
#: with imucal's g = 9.81 m/s^2, and -16.4 counts per deg/s (sign as imucal's R_g ~ -I).
IMUCAL_ANNOTATED_ACCEL_COUNTS_PER_M_S2 = 2048.0 / 9.81
IMUCAL_ANNOTATED_GYRO_COUNTS_PER_DEG_S = -16.4
IMUCAL_EXAMPLE_RATE_HZ = 102.4
IMUCAL_ANNOTATED_RATE_HZ = 204.8


@dataclasses.dataclass(frozen=True)
class Dataset:
    """One shipped data set: ``file`` (what :func:`dataset_path` returns, relative to this
    package), ``folder`` (with LICENSE and PROVENANCE.md), licence, one-line description."""

    name: str
    file: str
    folder: str
    licence: str
    description: str
    loader: str

    @property
    def path(self) -> Path:
        return HERE / self.file

    def to_dict(self) -> dict:
        return {"name": self.name, "licence": self.licence, "description": self.description,
                "file": str(self.path), "licence_file": str(HERE / self.folder / "LICENSE"),
                "provenance_file": str(HERE / self.folder / "PROVENANCE.md"),
                "loader": f"kfjax.datasets.{self.loader}"}


DATASETS: dict[str, Dataset] = {
    d.name: d
    for d in (
        Dataset("psins-lasergyro", "psins_lasergyro/lasergyro.imu.gz", "psins_lasergyro",
                "BSD-2-Clause (PSINS toolbox, Gongmin Yan)",
                "ring-laser-gyro strapdown IMU, 30.8 min quasi-static on a vehicle (Xi'an, "
                "34.246 N), 100 Hz angle/velocity increments; header heading -90.6 deg yaw "
                "(PSINS, counter-clockwise) = 90.6 deg clockwise from north",
                "psins_lasergyro()"),
        Dataset("imucal-ferraris", "imucal_ferraris/example_ferraris_session.mcap",
                "imucal_ferraris", "MIT (mad-lab-fau/imucal)",
                "MEMS Ferraris calibration session: 6 static poses (each axis up and down) and "
                "3 turns of -360 deg, 102.4 Hz, 101 s, deg/s and m/s^2 (imucal's example)",
                "imucal_ferraris(session='example')"),
        Dataset("imucal-ferraris-annotated", "imucal_ferraris/annotated_session.mcap",
                "imucal_ferraris", "MIT (mad-lab-fau/imucal)",
                "MEMS Ferraris session with every row labelled, raw counts scaled by nominal "
                "2048 counts/g and -16.4 counts per deg/s, 204.8 Hz, 46 s (imucal's regression "
                "test; its published result is in kfjax's tests/snapshots/example_cal.json)",
                "imucal_ferraris(session='annotated')"),
    )
}


def _key(name: str) -> str:
    return str(name).strip().lower().replace("_", "-")


def dataset_path(name: str) -> Path | None:
    """The file of the shipped data set ``name``, or None when no data set has that name.

    Names are case-insensitive and ``_`` equals ``-`` (``psins-lasergyro``,
    ``imucal-ferraris``, ``imucal-ferraris-annotated``).  The file is one that
    :func:`kfjax.load_log` reads (``.imu.gz`` or native ``.mcap``).
    """
    d = DATASETS.get(_key(name))
    return None if d is None else d.path


def list_datasets() -> list[dict]:
    """The shipped data sets: name, licence, description, file, licence and provenance files,
    loader, one dict each."""
    return [d.to_dict() for d in DATASETS.values()]


def psins_lasergyro():
    """The PSINS laser-gyro log (BSD-2-Clause) as an increment :class:`~kfjax.ImuLog`: 184,718
    samples at 100 Hz, RFU, site 34.246048 N 108.909664 E 380 m, one static segment with the
    header's coarse attitude (heading 90.6 deg clockwise from north = PSINS yaw -90.6 deg).
    The first ~300 s carry the most vehicle disturbance."""
    from kfjax.io.load import load_log

    return load_log(DATASETS["psins-lasergyro"].path)


def imucal_ferraris(session: str = "example", *, from_csv: bool = False):
    """An imucal Ferraris session (MIT) as a rate :class:`~kfjax.ImuLog` with its six static
    poses (``x_p`` ... ``z_a``, nominal roll/pitch, heading unknown) and three turns (``x_rot``
    ... about the body axis, nominal -360 deg) as segments.

    ``session="example"``: imucal's ``example_ferraris_session.csv`` (deg/s, m/s^2, 102.4 Hz,
    sections from ``example_ferraris_session_list.json``).  ``session="annotated"``: imucal's
    ``annotated_session.csv`` (raw counts, 204.8 Hz) scaled by the nominal
    :data:`IMUCAL_ANNOTATED_ACCEL_COUNTS_PER_M_S2` and
    :data:`IMUCAL_ANNOTATED_GYRO_COUNTS_PER_DEG_S`.
    ``from_csv=True`` imports the shipped CSV afresh instead of reading the shipped MCAP (the two
    are equal, tested).  Site: :data:`IMUCAL_SITE` (assumed).
    """
    from kfjax.core.errors import ConfigError

    if session not in ("example", "annotated"):
        raise ConfigError(f"imucal session {session!r}: use 'example' or 'annotated'")
    if not from_csv:
        from kfjax.io.load import load_log

        name = "imucal-ferraris" if session == "example" else "imucal-ferraris-annotated"
        return load_log(DATASETS[name].path)
    return _import_imucal_csv(session)


def _import_imucal_csv(session: str):
    from kfjax.io.imucal import import_imucal

    lat, lon, h = IMUCAL_SITE
    folder = HERE / "imucal_ferraris"
    if session == "example":
        return import_imucal(folder / "example_ferraris_session.csv.gz",
                             session_list=folder / "example_ferraris_session_list.json",
                             rate_hz=IMUCAL_EXAMPLE_RATE_HZ, latitude_deg=lat, longitude_deg=lon,
                             height_m=h)
    return import_imucal(folder / "annotated_session.csv.gz", rate_hz=IMUCAL_ANNOTATED_RATE_HZ,
                         latitude_deg=lat, longitude_deg=lon, height_m=h,
                         gyro_counts_per_deg_s=IMUCAL_ANNOTATED_GYRO_COUNTS_PER_DEG_S,
                         accel_counts_per_m_s2=IMUCAL_ANNOTATED_ACCEL_COUNTS_PER_M_S2)


def regenerate() -> list[Path]:
    """Rewrite the shipped MCAP files of the imucal sessions from their CSV files (atomically);
    returns the paths written."""
    from kfjax.io.load import save_log

    written = []
    for session, name in (("example", "imucal-ferraris"),
                          ("annotated", "imucal-ferraris-annotated")):
        log = _import_imucal_csv(session)
        save_log(DATASETS[name].path, log)
        written.append(DATASETS[name].path)
    return written
