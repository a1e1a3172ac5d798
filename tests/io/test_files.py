"""File access: decoding, errors, atomic writes that never leave partial output."""

from __future__ import annotations

import os

import pytest

from mocapcli.errors import MocapError
from mocapcli.io import files


def test_read_text_utf8_and_latin1(tmp_path):
    p = tmp_path / "a.txt"
    p.write_bytes("caf\u00e9".encode())
    assert files.read_text(p) == "caf\u00e9"
    p.write_bytes("caf\u00e9".encode("latin-1"))
    assert files.read_text(p) == "caf\u00e9"


def test_read_errors(tmp_path):
    with pytest.raises(MocapError, match="no such file") as info:
        files.read_text(tmp_path / "missing.bvh")
    assert info.value.path == str(tmp_path / "missing.bvh")
    with pytest.raises(MocapError, match="is a directory"):
        files.read_bytes(tmp_path)


def test_write_is_atomic_and_leaves_no_temp_files(tmp_path):
    target = tmp_path / "out.bvh"
    files.write_text(target, "one\n")
    files.write_text(target, "two\n")
    assert target.read_text() == "two\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]
    mode = target.stat().st_mode & 0o777
    assert mode == 0o666 & ~_umask()


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_failed_write_leaves_existing_file_untouched(tmp_path, monkeypatch):
    target = tmp_path / "out.bvh"
    target.write_text("original")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        files.write_bytes(target, b"new contents")
    assert target.read_text() == "original"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]


def test_write_into_missing_folder(tmp_path):
    with pytest.raises(MocapError, match="output folder does not exist"):
        files.write_text(tmp_path / "nope" / "out.bvh", "x")
    assert list(tmp_path.iterdir()) == []


def test_write_to_a_relative_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    files.write_text("rel.bvh", "x")
    assert (tmp_path / "rel.bvh").read_text() == "x"


def test_stdio(capsysbinary):
    files.write_bytes("-", b"to stdout")
    assert capsysbinary.readouterr().out == b"to stdout"
