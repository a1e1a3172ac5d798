"""Every real recording in $MOCAPCLI_REAL_DATA: read, FK, write, read back.

The reader is checked against an independent reading written here (a plain line
parser, scipy ``Rotation.from_euler`` per joint and the textbook FK loop of
``strategies.reference_fk``); the writer against the reader. Each test visits all 90
files and reports every failing file at once.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from conftest import N_REAL_FILES, all_real_files, real_file
from scipy.spatial.transform import Rotation
from strategies import read_cached, reference_fk

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.io.bvh import channel_values, format_bvh, parse_bvh

#: Decimals for the round trip: %.10f degrees rounds by at most 5e-11 deg = 8.7e-13 rad
#: per channel (%.6f alone would allow 8.7e-9 rad, above the 1e-9 target).
PRECISION = 10
#: The issue's round-trip targets.
ROT_TOL_RAD = 1e-9
POS_TOL_OF_HEIGHT = 1e-6
#: The reader against the independent reading: both are float64 evaluations of the
#: same rotations (matrix entries) and FK, so they agree to rounding (positions scaled
#: by the clip's coordinates).
READER_ROT_TOL = 1e-12
READER_POS_RTOL = 1e-11



def independent_parse(text: str) -> dict:
    """A deliberately simple BVH reader: line by line, no shared code with mocapcli."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    names, parents, offsets, channels, end_site = [], [], [], [], []
    stack: list[int] = []
    i = 0
    while lines[i].strip().upper() != "MOTION":
        words = lines[i].split()
        i += 1
        if not words:
            continue
        key = words[0].upper()
        if key in ("ROOT", "JOINT", "END"):
            is_end = key == "END"
            names.append(None if is_end else " ".join(w for w in words[1:] if w != "{"))
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append(())
            end_site.append(is_end)
            stack.append(len(names) - 1)
        elif key == "OFFSET":
            offsets[stack[-1]] = [float(x) for x in words[1:4]]
        elif key == "CHANNELS":
            channels[stack[-1]] = tuple(words[2:2 + int(words[1])])
        elif key == "}":
            stack.pop()
    frames = int(lines[i + 1].split(":")[1])
    frame_time = float(lines[i + 2].split(":")[1])
    numbers = np.array(" ".join(lines[i + 3:]).split(), dtype=float)
    n_ch = sum(len(c) for c in channels)
    return dict(names=names, parents=np.array(parents), offsets=np.array(offsets),
                channels=tuple(channels), end_site=np.array(end_site), frames=frames,
                frame_time=frame_time, values=numbers.reshape(frames, n_ch))


def independent_local(ref: dict, nonroot: str) -> tuple[np.ndarray, np.ndarray]:
    """Local rotation matrices and translations from the raw channel values.

    Each rotation is the product of its channels' elemental rotations in file order
    (``Zrotation Xrotation Yrotation`` is ``Rz @ Rx @ Ry``), the elementals from scipy.
    """
    T, J = ref["frames"], len(ref["names"])
    rot = np.tile(np.eye(3), (T, J, 1, 1))
    tr = np.tile(ref["offsets"], (T, 1, 1))
    col = 0
    for j, chans in enumerate(ref["channels"]):
        for k, c in enumerate(chans):
            v = ref["values"][:, col + k]
            if c.lower().endswith("rotation"):
                elemental = Rotation.from_euler(c[0].upper(), v[:, None], degrees=True)
                rot[:, j] = rot[:, j] @ elemental.as_matrix()
            else:
                axis = "xyz".index(c[0].lower())
                tr[:, j, axis] = ref["offsets"][j, axis] + v if (j and nonroot == "add") else v
        col += len(chans)
    return rot, tr


@functools.cache
def independent_reading(path: Path) -> dict:
    return independent_parse(path.read_bytes().decode("latin-1"))


def height_of(motion) -> float:
    return resolve_units(motion).height


def rel(path: Path, real_data: Path) -> str:
    return path.relative_to(real_data).as_posix()


def test_corpus_is_complete(real_data):
    assert len(all_real_files(real_data)) == N_REAL_FILES


def test_reader_matches_an_independent_reading(real_data):
    bad = []
    for path in all_real_files(real_data):
        ref = independent_reading(path)
        for mode in ("replace", "add") if "bandai" in path.parts[-3] else ("replace",):
            m = read_cached(path, mode)
            sk = m.skeleton
            real = ~sk.end_sites
            problems = []
            # The reader skips Motion's copy and checks (it builds valid arrays itself):
            # the full validation must accept what it built.
            try:
                Motion(sk, m.rotations, m.translations, m.frame_time)
            except MotionError as err:
                problems.append(f"invalid motion: {err}")
            if m.rotations.flags.writeable or m.translations.flags.writeable:
                problems.append("writeable arrays")
            if [n for n in ref["names"] if n is not None] != [sk.names[j] for j in
                                                               np.flatnonzero(real)]:
                problems.append("names")
            if not (np.array_equal(sk.parents, ref["parents"])
                    and np.array_equal(sk.end_sites, ref["end_site"])
                    and np.array_equal(sk.offsets, ref["offsets"])
                    and sk.channels == ref["channels"]):
                problems.append("hierarchy")
            if m.frame_time != ref["frame_time"] or m.n_frames != ref["frames"]:
                problems.append("timing")
            rot, tr = independent_local(ref, mode)
            if np.abs(quat.to_matrix(m.rotations) - rot).max(initial=0) > READER_ROT_TOL:
                problems.append("rotations")
            if not np.allclose(m.translations, tr, rtol=0, atol=1e-12 * np.abs(tr).max()):
                problems.append("translations")
            # FK: mocapcli's against the textbook loop on the independent reading
            ref_pos, ref_mat = reference_fk(sk, rot, tr)
            pos = world_positions(m)
            scale = np.abs(ref_pos).max()
            if np.abs(pos - ref_pos).max(initial=0) > READER_POS_RTOL * scale:
                problems.append(f"FK {np.abs(pos - ref_pos).max():.3g}")
            if problems:
                bad.append(f"{rel(path, real_data)} [{mode}]: {', '.join(problems)}")
    assert not bad, "\n".join(bad)


def test_write_and_read_back_every_file(real_data):
    bad = []
    for path in all_real_files(real_data):
        m = read_cached(path)
        text = format_bvh(m, precision=PRECISION)
        back = parse_bvh(text)
        a, b = m.skeleton, back.skeleton
        problems = []
        if a.names != b.names or not np.array_equal(a.parents, b.parents) \
                or not np.array_equal(a.end_sites, b.end_sites):
            problems.append("names/tree")
        if a.channels != b.channels:
            problems.append("channel layout")
        if not np.array_equal(a.offsets, b.offsets):  # End Sites included, bit for bit
            problems.append("offsets")
        if back.frame_time != m.frame_time or back.n_frames != m.n_frames:
            problems.append("timing")
        err = quat.angle(m.rotations, back.rotations).max(initial=0)
        if err > ROT_TOL_RAD:
            problems.append(f"rotation error {err:.3g} rad")
        perr = np.abs(world_positions(m) - world_positions(back)).max(initial=0)
        if perr > POS_TOL_OF_HEIGHT * height_of(m):
            problems.append(f"position error {perr:.3g}")
        if problems:
            bad.append(f"{rel(path, real_data)}: {', '.join(problems)}")
    assert not bad, "\n".join(bad)


def _rotation_columns(skeleton):
    col, groups = 0, []
    for chans in skeleton.channels:
        rc = [col + k for k, c in enumerate(chans) if c.lower().endswith("rotation")]
        if rc:
            groups.append(rc)
        col += len(chans)
    return groups


def test_written_euler_curves_are_continuous(real_data):
    """No written channel jumps by more than 180 degrees between frames, and no joint's
    written angles step further than the input's own once its 360-degree wraps are
    removed: the writer only drops wraps and flips, it never adds them."""
    bad = []
    wraps_seen = 0
    for path in all_real_files(real_data):
        m = read_cached(path)
        raw = independent_reading(path)["values"]
        out = channel_values(m)
        for cols in _rotation_columns(m.skeleton):
            d_out = np.diff(out[:, cols], axis=0)
            d_in = np.diff(raw[:, cols], axis=0)
            wraps_seen += int((np.abs(d_in) > 300).any())
            d_in -= 360.0 * np.round(d_in / 360.0)
            if np.abs(d_out).max(initial=0) > 180.0:
                bad.append(f"{rel(path, real_data)}: a step of {np.abs(d_out).max():.1f} deg")
            excess = np.linalg.norm(d_out, axis=1) - np.linalg.norm(d_in, axis=1)
            if excess.max(initial=0) > 1e-8:
                bad.append(f"{rel(path, real_data)}: steps {excess.max():.3g} deg more than input")
    assert not bad, "\n".join(bad[:20])
    assert wraps_seen > 20  # the corpus does contain the wraps this test is about


def test_bandai_wraps_and_xia_flip_are_removed(real_data):
    for name in ("bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh",
                 "bandai-namco/dataset-2/dataset-2_run_normal_001.bvh"):
        path = real_file(real_data, name)
        raw = independent_reading(path)["values"]
        assert np.abs(np.diff(raw, axis=0)).max() > 350  # a +-360 wrap in the input
        m = read_cached(path)
        for cols in _rotation_columns(m.skeleton):
            assert np.abs(np.diff(channel_values(m)[:, cols], axis=0)).max() < 90
    # sexy_01_001 flips by 180 degrees in its Euler channels between frames 0 and 1, and
    # really turns by almost 180 degrees there (a recording glitch): the output may not
    # jump further than the rotation does
    path = real_file(real_data, "deep-motion-editing-xia/sexy_01_001.bvh")
    m = read_cached(path)
    raw = independent_reading(path)["values"]
    assert np.abs(np.diff(raw[:2], axis=0)).max() > 179
    out = channel_values(m)
    assert np.abs(np.diff(out, axis=0)[:, 3:]).max() <= 180.0
    assert np.degrees(quat.angle(m.rotations[0], m.rotations[1])).max() > 170


def test_nonroot_position_modes_round_trip(real_data):
    files = [p for p in all_real_files(real_data)
             if "bandai" in p.parts[-3] or p.name == "Geno_bind.bvh"]
    assert len(files) >= 40
    bad = []
    for path in files:
        for mode in ("replace", "add"):
            m = read_cached(path, mode)
            back = parse_bvh(format_bvh(m, precision=PRECISION, nonroot_positions=mode),
                             nonroot_positions=mode)
            if quat.angle(m.rotations, back.rotations).max() > ROT_TOL_RAD or not np.allclose(
                    m.translations, back.translations, rtol=0, atol=1e-9):
                bad.append(f"{rel(path, real_data)} [{mode}]")
            # the written channel values are the file's own, whichever mode is used
            ref = independent_reading(path)["values"]
            pos_cols = [k for k, c in enumerate(
                c for chans in m.skeleton.channels for c in chans) if c.endswith("position")]
            if not np.allclose(channel_values(m, nonroot_positions=mode)[:, pos_cols],
                               ref[:, pos_cols], rtol=0, atol=1e-9):
                bad.append(f"{rel(path, real_data)} [{mode}] channels")
    assert not bad, "\n".join(bad)


def test_add_mode_differs_from_replace_on_bandai(real_data):
    path = real_file(real_data, "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh")
    rep, add = read_cached(path, "replace"), read_cached(path, "add")
    sk = rep.skeleton
    assert rep.skeleton.n_channels == 6 * int((~sk.end_sites).sum())
    # add = replace + OFFSET on every non-root joint's translation
    assert np.allclose(add.translations[:, 1:] - rep.translations[:, 1:], sk.offsets[1:],
                       atol=1e-12)
    d = np.abs(world_positions(add) - world_positions(rep)).max()
    assert d > 0.1 * height_of(rep)
    np.testing.assert_array_equal(add.rotations, rep.rotations)
