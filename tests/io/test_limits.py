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
import tracemalloc

import pytest
from click.testing import CliRunner
from conftest import SAMPLES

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


#: Bytes a small hostile file may make the reader allocate (tracemalloc peak): the
#: parse itself needs well under a megabyte here.
SMALL_FILE_PEAK_BYTES = 16 << 20


def traced_peak(fn):
    """``(result or raised exception, peak bytes allocated)`` of calling ``fn()``."""
    tracemalloc.start()
    try:
        try:
            out = fn()
        except Exception as err:  # noqa: BLE001 - returned for the test to check
            out = err
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


LYING_CHANNEL_LESS = ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\n"
                      "Frames: 10000000\nFrame Time: 0.1\n\n\n")


def test_a_lying_frame_count_allocates_nothing_and_names_its_line():
    # 78 bytes that said 100,000,000 frames allocated 3.2 GB before: channel-less
    # frames were taken from the header, not from the file's lines.
    err, peak = traced_peak(lambda: parse_bvh(LYING_CHANNEL_LESS, source="lie.bvh"))
    assert isinstance(err, BvhError), err
    assert str(err) == "lie.bvh:8: 'Frames: 10000000' but the file has 2 frame lines"
    assert peak < SMALL_FILE_PEAK_BYTES


def test_a_lying_frame_count_with_channels_names_its_line(tmp_path):
    path = tmp_path / "lie.bvh"
    path.write_text(FRAME_TIME_FILE.replace("{}", "0.1").replace("Frames: 2",
                                                                   "Frames: 100000000"))
    result = run_cli("info", str(path))
    assert result.exit_code == 2
    assert result.stderr == (f"error: {path}:8: 'Frames: 100000000' but the file has 2 "
                             "frame lines\n")


def test_frames_of_joints_the_data_does_not_pay_for_are_refused():
    # 4,000 channel-less joints over 100,000 one-value frames: 22 GB as a Motion from
    # a 300 kB file.
    joints = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\n}}\n" for k in range(4000))
    text = ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n" + joints +
            "}\nMOTION\nFrames: 100000\nFrame Time: 0.1\n" + "0\n" * 100_000)
    err, peak = traced_peak(lambda: parse_bvh(text, source="wide.bvh"))
    assert isinstance(err, BvhError), err
    assert err.line == 4 * 4000 + 8
    assert "100000 frames of 4001 joints would take 20.9 GiB" in err.message
    assert peak < SMALL_FILE_PEAK_BYTES


@pytest.mark.parametrize("value", ["1e303", "-1e10", "1.7976931348623157e308"])
def test_values_no_recording_has_are_refused_at_read_naming_the_channel(tmp_path, value):
    # 1e303 was read, and written back as inf (BVH) or Infinity (JSON), exit 0.
    path = tmp_path / "huge.bvh"
    path.write_text(FRAME_TIME_FILE.replace("{}", "0.1").replace("\n1\n", f"\n{value}\n"))
    for out_name in ("out.bvh", "out.json", "out.csv", "out.npz"):
        out = tmp_path / out_name
        result = run_cli("convert", str(path), "-o", str(out))
        assert result.exit_code == 2, result.output
        assert result.stderr == (f"error: {path}:11: value {value} in frame 1 (a.Xposition) "
                                 "is beyond +-1e+09\n")
        assert not out.exists()
    assert run_cli("info", str(path)).exit_code == 2


def test_offsets_no_skeleton_has_are_refused_at_their_line():
    text = FRAME_TIME_FILE.replace("{}", "0.1").replace("OFFSET 0 0 0", "OFFSET 0 1e303 0")
    with pytest.raises(BvhError, match=r"OFFSET 0 1e303 0 is beyond \+-1e\+09") as info:
        parse_bvh(text)
    assert info.value.line == 4


def test_motion_from_channels_names_the_channel_out_of_range():
    import numpy as np

    from mocapcli.errors import MotionError
    from mocapcli.io.bvh import motion_from_channels

    skeleton = parse_bvh(FRAME_TIME_FILE.replace("{}", "0.1")).skeleton
    with pytest.raises(MotionError, match=r"within \+-1e\+09: a.Xposition is 1e\+303 in frame 2"):
        motion_from_channels(skeleton, np.array([[0.0], [1.0], [1e303]]), 0.1)


@pytest.mark.parametrize("suffix", ["bvh", "csv", "json", "npz"])
def test_convert_refuses_to_write_values_no_reader_takes(tmp_path, suffix):
    # --scale 1e300 wrote inf to BVH and CSV and Infinity to JSON, exit 0. The option is
    # now bounded (at most 1e6, refused naming it), so scale a clip whose values are
    # already large: 5000 x 1e6 is past what any reader takes.
    src = tmp_path / "far.bvh"
    src.write_text(FRAME_TIME_FILE.replace("{}", "0.1").replace("0\n1\n", "0\n5000\n"))
    out = tmp_path / f"huge.{suffix}"
    result = run_cli("convert", str(src), "-o", str(out), "--scale", "1e6")
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"error: {out}: cannot write "), result.stderr
    assert "within +-1e+09" in result.stderr and result.stderr.count("\n") == 1
    assert not out.exists()


def test_the_writer_names_the_channel_and_frame_it_cannot_write():
    import numpy as np

    from mocapcli.errors import MocapError
    from mocapcli.io.bvh import bvh_bytes

    motion = parse_bvh(FRAME_TIME_FILE.replace("{}", "0.1"))
    tr = motion.translations.copy()
    tr[1, 0, 0] = 1e303
    with pytest.raises(MocapError, match=r"cannot write a.Xposition = 1e\+303 in frame 1"):
        bvh_bytes(motion.replace(translations=tr))
    with pytest.raises(MocapError, match="cannot write a frame time of 1e-07 s"):
        bvh_bytes(motion.replace(frame_time=1e-7))
    assert np.isfinite(tr).all()


# ------------------------------------------------------------------ memory

#: Peak memory of `info` and `convert` (bytes allocated, tracemalloc) over the input
#: file's size. The issue's bound; before it was 7.5 (info) and 9.7 (convert).
PEAK_OVER_FILE = 4.0
#: Frames of the tiled clip: about 8 MB, large enough that the fixed costs (imports,
#: the CLI) are small beside it, small enough to run in a few seconds.
TILED_FRAMES = 12_000


def tiled_clip(folder, n_frames: int = TILED_FRAMES):
    """data-samples/walk.bvh (6 decimals, 26 joints) with its frames repeated."""
    lines = (SAMPLES / "walk.bvh").read_text().split("\n")
    at = next(i for i, line in enumerate(lines) if line.lower().startswith("frame time"))
    frames = [line for line in lines[at + 1:] if line.strip()]
    body = [frames[k % len(frames)] for k in range(n_frames)]
    path = folder / "tiled.bvh"
    path.write_text("\n".join(lines[:at - 1] + [f"Frames: {n_frames}", lines[at]] + body) + "\n")
    return path


@pytest.mark.parametrize("command", ["info", "convert"])
def test_peak_memory_is_at_most_four_times_the_file(tmp_path, command):
    path = tiled_clip(tmp_path)
    args = ["info", str(path)] if command == "info" else \
        ["convert", str(path), "-o", str(tmp_path / "out.bvh")]
    # The same command on a tiny clip first, so that the modules it imports (several
    # MB of code objects, once per process) are not counted against the file.
    small = tmp_path / "small.bvh"
    small.write_text(FRAME_TIME_FILE.replace("{}", "0.1"))
    warm = [small if a == str(path) else a for a in args]
    assert run_cli(*map(str, warm)).exit_code == 0
    result, peak = traced_peak(lambda: run_cli(*args))
    assert result.exit_code == 0, result.output
    assert peak <= PEAK_OVER_FILE * path.stat().st_size, peak / path.stat().st_size


def _reference_euler(q, order):
    """The whole-clip computation of euler_channels before it was blocked (issue 14)."""
    import numpy as np

    from mocapcli.core import quat

    two_pi = 2.0 * np.pi

    def unwrap(x):
        x = x - two_pi * np.round(x[:1] / two_pi)
        if x.shape[0] > 1:
            x[1:] -= two_pi * np.cumsum(np.round(np.diff(x, axis=0) / two_pi), axis=0)
        return x

    if len(order) == 1:
        axis = "XYZ".index(order)
        return unwrap(2.0 * np.arctan2(q[..., 1 + axis], q[..., 0]))[..., None]
    full = order if len(order) == 3 else order + next(c for c in "XYZ" if c not in order)
    e1 = quat.to_euler(q, full)
    e2 = np.stack([e1[..., 0] + np.pi, np.pi - e1[..., 1], e1[..., 2] + np.pi], axis=-1)
    if len(order) == 2:
        use_e2 = np.abs(quat.wrap_angle(e2[..., 2])) < np.abs(quat.wrap_angle(e1[..., 2]))
        return unwrap(np.where(use_e2[..., None], e2, e1)[..., :2])
    same = np.sum(quat.wrap_angle(e1[1:] - e1[:-1]) ** 2, axis=-1)
    other = np.sum(quat.wrap_angle(e2[1:] - e1[:-1]) ** 2, axis=-1)
    parity = np.zeros(e1.shape[:-1], dtype=bool)
    parity[1:] = (np.cumsum(other < same - 1e-12, axis=0) % 2).astype(bool)
    return unwrap(np.where(parity[..., None], e2, e1))[..., :len(order)]


def test_blocked_channel_values_equal_the_whole_clip_computation_bit_for_bit():
    import numpy as np

    from mocapcli.core import quat
    from mocapcli.io.bvh import channel_values, motion_from_channels

    text = ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
            "JOINT a\n{\nOFFSET 0 1 0\nCHANNELS 2 Xrotation Yrotation\n"
            "JOINT b\n{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n}\n}\n}\n"
            "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0\n")
    skeleton = parse_bvh(text).skeleton
    rng = np.random.default_rng(14)
    # 3,500 frames (four blocks) of spinning, gimbal-crossing angles with jumps.
    steps = rng.normal(0.0, 20.0, (3500, 6))
    steps[rng.random(3500) < 0.01] += 170.0
    values = np.cumsum(steps, axis=0)
    motion = motion_from_channels(skeleton, values, 0.1)
    got = channel_values(motion)
    want = np.concatenate([
        np.degrees(_reference_euler(motion.rotations[:, [0]], "ZXY"))[:, 0],
        np.degrees(_reference_euler(motion.rotations[:, [1]], "XY"))[:, 0],
        np.degrees(_reference_euler(motion.rotations[:, [2]], "Z"))[:, 0]], axis=1)
    assert np.array_equal(got, want)
    assert np.abs(got[:, 0]).max() > 720.0   # the unwrapping carried over blocks
    assert quat.to_euler(motion.rotations[:1, 0], "ZXY").shape == (1, 3)
