"""Atomic writes: the target is complete or untouched, no temporary file is left behind."""

import os

import pytest

from topovln.io import atomic_path, atomic_write_bytes, atomic_write_text


def test_atomic_write_creates_folders_and_replaces(tmp_path):
    path = tmp_path / "a" / "b" / "x.txt"
    atomic_write_text(path, "one")
    atomic_write_text(path, "twö")
    assert path.read_text(encoding="utf-8") == "twö"
    atomic_write_bytes(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert os.listdir(path.parent) == ["x.txt"]


def test_failed_write_leaves_target_untouched(tmp_path):
    path = tmp_path / "model.pt"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        assert tmp.suffix == ".pt" and tmp.parent == tmp_path
        tmp.write_text("half")
        raise RuntimeError("crash while writing")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["model.pt"]


def test_written_file_has_default_permissions(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    path = tmp_path / "summary.json"
    atomic_write_text(path, "{}")
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
