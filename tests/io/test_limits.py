"""Hostile headers and files: time and memory are bounded by what the file holds.

Each test here failed on the code before issue 14 (item 6, 7 and the frame-time part of
8): a quadratic duplicate-name check, a ``Frames:`` count that was allocated before the
data was read, unbounded reads of devices and pipes, values that overflowed to ``inf``
in the output, and frame times no clip can have.
"""

from __future__ import annotations

import os
import threading
import time

import pytest
from click.testing import CliRunner

from mocapcli.cli import main
from mocapcli.errors import BvhError
from mocapcli.io import files
from mocapcli.io.bvh import parse_bvh

#: Seconds a 20,000-joint header may take to parse. Linear work takes well under a
#: second on the 2-core test machine; the pairwise check took 44 s.
MANY_JOINTS_SECONDS = 5.0
MANY_JOINTS = 20_000


def flat_header(n_joints: int, names=None) -> str:
    """A root with ``n_joints - 1`` channel-less children, one frame of 3 values."""
    names = names or [f"j{k}" for k in range(1, n_joints)]
    joints = "".join(f"JOINT {name}\n{{\nOFFSET 0 1 0\n}}\n" for name in names)
    return ("HIERARCHY\nROOT root\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"
            f"{joints}}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")


def test_many_joints_parse_in_linear_time():
    start = time.perf_counter()
    motion = parse_bvh(flat_header(MANY_JOINTS))
    assert time.perf_counter() - start < MANY_JOINTS_SECONDS
    assert motion.skeleton.n_joints == MANY_JOINTS


def test_a_repeated_name_among_many_is_found_at_its_line():
    names = [f"j{k}" for k in range(1, MANY_JOINTS)]
    names[-1] = "j7"
    text = flat_header(MANY_JOINTS, names)
    start = time.perf_counter()
    with pytest.raises(BvhError, match="joint name 'j7' used twice") as info:
        parse_bvh(text, source="many.bvh")
    assert time.perf_counter() - start < MANY_JOINTS_SECONDS
    lines = text.splitlines()
    second = max(k for k, line in enumerate(lines) if line == "JOINT j7")
    assert info.value.line == second + 1


def run_cli(*args: str):
    return CliRunner().invoke(main, list(args))


def test_skeleton_reports_duplicates_in_linear_time():
    import numpy as np

    from mocapcli.core.skeleton import Skeleton
    from mocapcli.errors import MotionError

    n = 4 * MANY_JOINTS
    names = ["root"] + [f"j{k % (n // 2)}" for k in range(1, n)]
    start = time.perf_counter()
    with pytest.raises(MotionError, match="duplicate joint names: j1, j10"):
        Skeleton(names, np.r_[-1, np.zeros(n - 1, dtype=int)], np.zeros((n, 3)), [()] * n)
    assert time.perf_counter() - start < MANY_JOINTS_SECONDS


FRAME_TIME_FILE = ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n}\nMOTION\n"
                   "Frames: 2\nFrame Time: {}\n0\n1\n")
FRAME_TIME_LINE = 9


@pytest.mark.parametrize("stated", ["1e-320", "1e-7", "5e-324", "3600.5", "1e308"])
def test_frame_times_no_clip_has_are_refused_at_their_line(tmp_path, stated):
    path = tmp_path / "clip.bvh"
    path.write_text(FRAME_TIME_FILE.replace("{}", stated))
    out = tmp_path / "out.bvh"
    for args in (["info", str(path)], ["convert", str(path), "-o", str(out)]):
        result = run_cli(*args)
        assert result.exit_code == 2, result.output
        assert result.stderr.startswith(f"error: {path}:{FRAME_TIME_LINE}: frame time {stated} s"
                                        " is outside 1e-06 s to 3600 s"), result.stderr
        assert "Traceback" not in result.output
    assert not out.exists()


@pytest.mark.parametrize("stated", ["1e-6", "0.0083333", "3600"])
def test_frame_times_at_and_inside_the_limits_are_read(stated):
    assert parse_bvh(FRAME_TIME_FILE.replace("{}", stated)).frame_time == float(stated)


#: Seconds ``info /dev/zero`` may take: it reads one chunk before it stops (it read
#: until memory ran out, 5 GB, before).
DEVICE_SECONDS = 5.0


def test_info_of_dev_zero_stops_at_once():
    start = time.perf_counter()
    result = run_cli("info", "/dev/zero")
    assert time.perf_counter() - start < DEVICE_SECONDS
    assert result.exit_code == 2
    assert result.stderr == "error: /dev/zero:1: binary data, not a BVH text file\n"


def _feed_fifo(path, payload: bytes, repeat: int) -> threading.Thread:
    """A thread writing ``payload`` ``repeat`` times into the FIFO at ``path``; a reader
    that stops early closes the pipe, which ends the writer."""
    def write():
        try:
            with open(path, "wb") as fh:
                for _ in range(repeat):
                    fh.write(payload)
        except BrokenPipeError:
            pass

    thread = threading.Thread(target=write, daemon=True)
    thread.start()
    return thread


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_an_endless_fifo_is_cut_off_at_the_stream_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "MAX_STREAM_BYTES", 1 << 20)
    fifo = tmp_path / "endless.bvh"
    os.mkfifo(fifo)
    writer = _feed_fifo(fifo, b"HIERARCHY\n" * 1024, repeat=10_000)  # 100 MiB if read
    result = run_cli("info", str(fifo))
    writer.join(DEVICE_SECONDS)
    assert result.exit_code == 2
    assert result.stderr == (f"error: {fifo}: not a regular file, and longer than 1 MiB; "
                             "a stream this long is refused\n")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_clip_through_a_fifo_is_read(tmp_path):
    fifo = tmp_path / "clip.bvh"
    os.mkfifo(fifo)
    writer = _feed_fifo(fifo, FRAME_TIME_FILE.replace("{}", "0.5").encode(), repeat=1)
    result = run_cli("info", "--json", str(fifo))
    writer.join(DEVICE_SECONDS)
    assert result.exit_code == 0, result.output
    assert '"frames": 2' in result.stdout
