"""File access: decoding, errors, atomic writes that never leave partial output."""

from __future__ import annotations

import errno
import os
import re
import stat
import subprocess
import sys
import time

import pytest
from fault_support import FullDisk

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
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(files.os, "replace", broken_replace)
    with pytest.raises(MocapError, match="input/output error") as info:
        files.write_bytes(target, b"new contents")
    assert info.value.path == str(target)
    assert target.read_text() == "original"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]


def test_full_disk_names_the_output_and_leaves_nothing(tmp_path, monkeypatch):
    # Injected ENOSPC: the write of the temporary file fails as on a full disk.
    target = tmp_path / "out.bvh"
    target.write_text("original")
    monkeypatch.setattr(files.os, "fdopen", lambda fd, mode: FullDisk(fd))
    with pytest.raises(MocapError) as info:
        files.write_bytes(target, b"new contents")
    assert str(info.value) == f"{target}: cannot write: no space left on device"
    assert target.read_text() == "original"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]


def test_standard_output_that_cannot_be_written(monkeypatch):
    class Full:
        def write(self, data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def flush(self):
            pass

    monkeypatch.setattr(files.sys, "stdout", type("S", (), {"buffer": Full()})())
    with pytest.raises(MocapError, match="^cannot write standard output: no space left"):
        files.write_bytes("-", b"data")


@pytest.mark.parametrize("name, message", [
    ("a" * 300 + ".bvh", "file name too long (304 bytes; at most 255)"),
    ("x\0y.bvh", "the path contains a NUL byte"),
    ("d/" * 2100 + "m.bvh", "path too long (more than 4096 bytes)"),
])
def test_paths_no_file_system_can_hold(tmp_path, name, message):
    with pytest.raises(MocapError, match=re.escape(message)):
        files.check_writable(tmp_path / name)
    with pytest.raises(MocapError, match=re.escape(message)):
        files.write_bytes(tmp_path / name, b"x")
    assert list(tmp_path.iterdir()) == []


def test_a_long_but_valid_name_is_written(tmp_path):
    # The temporary file's name must not be longer than the output's.
    target = tmp_path / ("a" * 250 + ".bvh")
    files.write_bytes(target, b"x")
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_fifo_output_is_refused(tmp_path):
    fifo = tmp_path / "out.bvh"
    os.mkfifo(fifo)
    with pytest.raises(MocapError, match="exists and is a FIFO, not a regular file"):
        files.check_writable(fifo)
    with pytest.raises(MocapError, match="use -o - to write standard output"):
        files.write_bytes(fifo, b"x")
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]


def test_symlink_to_a_device_is_refused(tmp_path):
    link = tmp_path / "out.bvh"
    link.symlink_to(os.devnull)
    with pytest.raises(MocapError, match="is a character device"):
        files.write_bytes(link, b"x")
    assert link.is_symlink()


def test_temporaries_of_dead_writers_are_removed(tmp_path):
    dead = _dead_pid()
    debris = tmp_path / f".out.bvh.mocapcli-{dead}-abc123_x.tmp"
    debris.write_bytes(b"half")
    alive = tmp_path / f".out.bvh.mocapcli-{os.getppid()}-abc123_y.tmp"
    alive.write_bytes(b"in progress")
    unrelated = tmp_path / ".notes.tmp"
    unrelated.write_bytes(b"mine")
    files.write_bytes(tmp_path / "other.bvh", b"x")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [alive.name, unrelated.name, "other.bvh"])
    old = time.time() - files.STALE_AGE_SECONDS - 60
    os.utime(alive, (old, old))
    assert files.remove_stale_temporaries(tmp_path) == [alive.name]


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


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


def test_a_zombie_process_is_not_alive():
    # A killed worker stays a zombie until its parent reaps it: its debris is stale then.
    from pathlib import Path

    child = subprocess.Popen(["sleep", "0"])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and \
            Path(f"/proc/{child.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
        time.sleep(0.01)
    try:
        assert not files.pid_alive(child.pid)
    finally:
        child.wait()
    assert files.pid_alive(os.getpid())
