"""Fuzzing the native MCAP reader: truncations, bit flips and random byte runs of a valid file
give either kfjax's own errors or (with ``recover=True``) a bit-exact prefix of the data, never
another exception and never a hang.  Fixed seeds; a few hundred mutations in a few seconds."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from corpus.make_corpus import base_log  # tests/corpus (tests/ is on sys.path)

from kfjax.core.errors import KfjaxError
from kfjax.io.data import Segment, Truth
from kfjax.io.load import load_log
from kfjax.io.mcap import RecoveryWarning, write_log

N = 600


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    log = base_log(n=N, seed=3)
    truth = Truth(np.array([1e-7, -2e-7, 3e-8]), np.array([1e-4, -2e-4, 5e-5]),
                  {"arw_deg_per_sqrt_h": 1e-3}, (0.0, 0.0, 30.0),
                  series_t_s=log.t_s[::10].copy(),
                  series_gyro_bias_rad_per_s=np.zeros((N // 10, 3)))
    log = dataclasses.replace(log, truth=truth, segments=(
        Segment("level", "static", 100.0, 130.0, 0.0, 0.0, 30.0),))
    path = tmp_path_factory.mktemp("fuzz") / "good.mcap"
    write_log(path, log, samples_per_message=25, chunk_bytes=3000)
    return log, path.read_bytes()


def _check(log, data: bytes, path, *, must_fail: bool) -> str:
    """Load the mutated bytes both ways; return how it went."""
    path.write_bytes(data)
    try:
        load_log(path)
    except KfjaxError:
        pass
    else:
        assert not must_fail, "a damaged file was accepted without --recover"
        return "accepted"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            back = load_log(path, recover=True)
        except KfjaxError:
            return "refused"
    assert any(issubclass(w.category, RecoveryWarning) for w in caught)
    n = back.n_samples
    assert 0 < n <= N
    # what is kept is exactly the original's first n samples
    assert back.t_s.tobytes() == log.t_s[:n].tobytes()
    assert back.gyro.tobytes() == log.gyro[:n].tobytes()
    assert back.accel.tobytes() == log.accel[:n].tobytes()
    assert back.latitude_rad == log.latitude_rad and back.rate_hz == log.rate_hz
    return "recovered"


def test_the_original_loads(original, tmp_path):
    log, data = original
    p = tmp_path / "x.mcap"
    assert _check(log, data, p, must_fail=False) == "accepted"


@pytest.mark.timeout(120)
def test_truncation_at_random_offsets(original, tmp_path):
    log, data = original
    rng = np.random.default_rng(11)
    cuts = sorted(set(rng.integers(0, len(data), size=300).tolist()) | {0, 1, 8, len(data) - 1})
    outcomes = {}
    for cut in cuts:
        r = _check(log, data[:cut], tmp_path / "t.mcap", must_fail=True)
        outcomes[r] = outcomes.get(r, 0) + 1
    # cuts past the first chunk keep something
    assert outcomes.get("recovered", 0) > len(cuts) // 2, outcomes


@pytest.mark.timeout(120)
def test_random_bit_flips_are_all_caught(original, tmp_path):
    """With every CRC checked, a single flipped bit anywhere is never accepted silently."""
    log, data = original
    rng = np.random.default_rng(12)
    outcomes = {}
    for _ in range(600):
        b = bytearray(data)
        pos = int(rng.integers(len(b)))
        b[pos] ^= 1 << int(rng.integers(8))
        r = _check(log, bytes(b), tmp_path / "f.mcap", must_fail=True)
        outcomes[r] = outcomes.get(r, 0) + 1
    assert outcomes.get("recovered", 0) > 0 and outcomes.get("refused", 0) > 0, outcomes


@pytest.mark.timeout(120)
def test_random_byte_runs(original, tmp_path):
    log, data = original
    rng = np.random.default_rng(13)
    for _ in range(300):
        b = bytearray(data)
        length = int(rng.integers(1, 64))
        pos = int(rng.integers(len(b) - length))
        run = rng.integers(0, 256, size=length, dtype=np.uint8).tobytes()
        if rng.random() < 0.2:  # runs of 0xff: huge lengths
            run = b"\xff" * length
        b[pos:pos + length] = run
        _check(log, bytes(b), tmp_path / "r.mcap", must_fail=bytes(b) != data)


@pytest.mark.timeout(60)
def test_inserted_and_deleted_bytes(original, tmp_path):
    log, data = original
    rng = np.random.default_rng(14)
    for _ in range(40):
        pos = int(rng.integers(8, len(data)))
        k = int(rng.integers(1, 9))
        if rng.random() < 0.5:
            mutated = data[:pos] + rng.integers(0, 256, size=k, dtype=np.uint8).tobytes() + \
                data[pos:]
        else:
            mutated = data[:pos] + data[pos + k:]
        _check(log, mutated, tmp_path / "i.mcap", must_fail=True)


@pytest.mark.timeout(60)
def test_every_record_framing_field_flipped(original, tmp_path):
    """A flipped bit in each record's opcode or length (the framing a reader trusts most): e.g.
    Chunk 0x06 -> MessageIndex 0x07 hides a chunk that only the data-section CRC notices."""
    from corpus.make_corpus import records

    log, data = original
    rng = np.random.default_rng(15)
    outcomes = {}
    for off, _op, _length in records(data):
        for field, width in ((0, 1), (1, 8)):
            b = bytearray(data)
            b[off + field + int(rng.integers(width if field else 1))] ^= 1 << int(
                rng.integers(8 if field else 4))
            r = _check(log, bytes(b), tmp_path / "o.mcap", must_fail=True)
            outcomes[r] = outcomes.get(r, 0) + 1
    assert outcomes.get("recovered", 0) > 10, outcomes
