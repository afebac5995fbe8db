"""The single loading path: :func:`load_log` (every command uses it) and :func:`save_log`.

``.mcap`` -> :func:`kfjax.io.mcap.read_log`; ``.imu`` (or gzip-compressed ``.imu.gz``) ->
:func:`kfjax.io.importers.import_psins`;
``.csv`` -> :func:`kfjax.io.importers.import_csv` only when CSV options are given (otherwise an error
tells the user to convert it once with ``kfjax import csv``).  A file with another suffix is read
as MCAP when it starts with the MCAP magic.  Every path ends in
:func:`kfjax.io.validate.validate_log`; input files are never modified.
"""

from __future__ import annotations

import os
from pathlib import Path

from kfjax.core.errors import FormatError
from kfjax.io.data import ImuLog
from kfjax.io.importers import import_csv, import_psins
from kfjax.io.mcap import read_log, write_log
from kfjax.io.mcap_scan import MCAP_MAGIC
from kfjax.io.validate import validate_log


def load_log(path: str | os.PathLike, *, recover: bool = False, **csv_options) -> ImuLog:
    """Load and validate an IMU log from ``path`` (``.mcap``, ``.imu`` or, with options, ``.csv``).

    ``path`` may also name a data set shipped with kfjax (``psins-lasergyro``, ... : see
    :mod:`kfjax.datasets`) when no file of that name exists.  ``recover=True`` keeps the whole
    MCAP chunks before a damaged part of a truncated or corrupted file (the loss is reported as a
    warning) instead of refusing it.

    ``csv_options`` are the keyword arguments of :func:`kfjax.io.importers.import_csv`
    (``gyro_unit``, ``accel_unit``, ``latitude_deg``, ...); they are only accepted for ``.csv``.
    Raises :class:`FormatError` / :class:`DataError` with a one-line message on bad input.
    """
    path = Path(path)
    if not path.exists():
        from kfjax.datasets import dataset_path

        shipped = dataset_path(str(path))
        if shipped is not None:
            path = shipped
    src = str(path)
    if not path.exists():
        raise FormatError(f"{src}: no such file")
    if path.is_dir():
        raise FormatError(f"{src}: is a folder, not an IMU log file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        if not csv_options:
            raise FormatError(
                f"{src}: CSV needs its columns, units and site stated once: run `kfjax import "
                f"csv {src} --out {path.with_suffix('.mcap')} --gyro-columns a,b,c "
                "--accel-columns d,e,f --gyro-unit U --accel-unit U --kind rate|increment "
                "--latitude-deg L [--rate-hz R | --time-column t]` and use the .mcap file")
        return validate_log(import_csv(path, **csv_options))
    if csv_options:
        raise FormatError(f"{src}: CSV options {sorted(csv_options)} given for a "
                          f"{suffix or 'suffix-less'} file; they apply to .csv files only")
    if suffix == ".mcap":
        return validate_log(read_log(path, recover=recover))
    if suffix == ".imu":
        return validate_log(import_psins(path))
    if path.name.lower().endswith(".imu.gz"):
        return validate_log(_import_psins_gz(path))
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head == MCAP_MAGIC:
        return validate_log(read_log(path, recover=recover))
    raise FormatError(f"{src}: unknown file type {suffix or '(no suffix)'!r}: kfjax reads native "
                      ".mcap and PSINS .imu; convert CSV with `kfjax import csv ... --out X.mcap`")


def _import_psins_gz(path: Path) -> ImuLog:
    """A gzip-compressed PSINS ``.imu`` file (how kfjax ships ``psins-lasergyro``).

    Added for the shipped data sets: the text is decompressed into a temporary ``.imu`` file that
    :func:`import_psins` reads; the log (and any error message) names the ``.gz`` file.
    """
    import dataclasses
    import gzip
    import tempfile

    from kfjax.core.errors import KfjaxError

    src = str(path)
    try:
        text = gzip.decompress(path.read_bytes())
    except (OSError, EOFError) as exc:
        raise FormatError(f"{src}: damaged gzip file ({exc}); get a fresh copy") from None
    with tempfile.TemporaryDirectory(prefix="kfjax-psins-") as tmp:
        inner = Path(tmp) / path.name[: -len(".gz")]
        inner.write_bytes(text)
        try:
            log = import_psins(inner)
        except KfjaxError as exc:
            raise type(exc)(str(exc).replace(str(inner), src)) from None
    extra = {**log.extra, "source_file": path.name}
    return dataclasses.replace(log, source=src, extra=extra)


def save_log(path: str | os.PathLike, log: ImuLog, *, samples_per_message: int = 1000) -> None:
    """Write ``log`` as a native kfjax MCAP file, atomically (see :func:`kfjax.io.mcap.write_log`)."""
    write_log(path, log, samples_per_message=samples_per_message)
