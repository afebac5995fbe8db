"""The malformed-input corpus (tests/corpus/, made by tests/corpus/make_corpus.py): every file is
refused by the CLI with exit 2 and exactly one line ``kfjax: ...`` on stderr naming the cause."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from kfjax.cli import main

CORPUS = Path(__file__).resolve().parent / "corpus"


def _load_cases():
    spec = importlib.util.spec_from_file_location("make_corpus", CORPUS / "make_corpus.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_corpus"] = mod  # dataclasses need the module registered
    spec.loader.exec_module(mod)
    return mod


MC = _load_cases()
CASES = {c.name: c for c in MC.CASES}


def _run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_corpus_is_complete_and_small():
    on_disk = {p.name for p in CORPUS.glob("*.mcap")}
    assert on_disk == set(CASES) | {"valid.mcap"}, "regenerate: python tests/corpus/make_corpus.py"
    assert len(CASES) >= 20
    for name in on_disk:
        assert (CORPUS / name).stat().st_size < 64_000, name


def test_valid_file_is_accepted(capsys):
    rc, out, err = _run(["inspect", str(CORPUS / "valid.mcap")], capsys)
    assert rc == 0 and err == ""
    assert "240 rate samples" in out


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("command", [["inspect"], ["import", "mcap"]])
def test_malformed_file_is_refused_with_one_line(name, command, capsys):
    case = CASES[name]
    path = CORPUS / name
    rc, out, err = _run([*command, str(path)], capsys)
    assert rc == 2, (name, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("kfjax: "), err
    assert "Traceback" not in err and out == ""
    assert str(path) in lines[0]
    assert case.keyword.lower() in lines[0].lower(), (case.keyword, lines[0])


@pytest.mark.parametrize("name, kept", [("truncated_in_chunk_3.mcap", 120),
                                        ("truncated_at_chunk_end.mcap", 200),
                                        ("bitflip_chunk_payload.mcap", 80),
                                        ("truncated_in_summary.mcap", 240),
                                        ("truncated_in_magic.mcap", 240)])
def test_recover_keeps_the_whole_chunks_before_the_damage(name, kept, capsys):
    path = CORPUS / name
    rc, out, err = _run(["inspect", str(path), "--recover"], capsys)
    assert rc == 0, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("kfjax: warning: "), err
    assert f"recovered {kept} samples ({kept / 20:.1f} s" in lines[0]
    assert f"{240 - kept} samples ({(240 - kept) / 20:.1f} s at 20 Hz) lost" in lines[0]
    assert f"{kept} rate samples" in out
    # without --recover the error names the same number of samples
    rc, _out, err = _run(["import", "mcap", str(path)], capsys)
    assert rc == 2 and f"--recover to keep the {kept} samples" in err


@pytest.mark.parametrize("name", ["truncated_in_header.mcap", "truncated_in_metadata.mcap",
                                  "truncated_in_first_chunk.mcap", "bitflip_metadata.mcap",
                                  "hostile_chunk_size.mcap"])
def test_recover_refuses_what_cannot_be_recovered(name, capsys):
    rc, out, err = _run(["inspect", str(CORPUS / name), "--recover"], capsys)
    assert rc == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("kfjax: ")


def test_real_entry_point_one_line(tmp_path):
    """The installed console script path (python -m kfjax.cli), no traceback."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-m", "kfjax.cli", "inspect",
                           str(CORPUS / "bitflip_chunk_payload.mcap")], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("kfjax: ")
    assert "CRC" in proc.stderr


def test_corpus_regenerates_identically(tmp_path):
    """The committed files are what the committed script makes (from the current writer)."""
    MC.make_corpus(tmp_path)
    for p in sorted(CORPUS.glob("*.mcap")):
        assert (tmp_path / p.name).read_bytes() == p.read_bytes(), (
            f"{p.name} differs: regenerate with python tests/corpus/make_corpus.py")


def test_import_mcap_recover_writes_a_clean_file(tmp_path, capsys):
    out = tmp_path / "fixed.mcap"
    rc, stdout, err = _run(["import", "mcap", str(CORPUS / "truncated_in_chunk_3.mcap"),
                            "--out", str(out), "--recover"], capsys)
    assert rc == 0 and err.startswith("kfjax: warning: ")
    assert err.count("\n") == 1 and "recovered 120 samples" in err
    rc, stdout, err = _run(["import", "mcap", str(out)], capsys)
    assert rc == 0 and err == "" and "120 samples" in stdout
