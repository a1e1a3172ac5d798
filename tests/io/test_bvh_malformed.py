"""A corpus of malformed BVH files: each gives exit 2 and one ``error: PATH:LINE: ...``
line naming the right line, no traceback, and no output file.

The files are made from the valid template in ``bvh_template.py``, one defect each.
"""

from __future__ import annotations

import re

import pytest
from bvh_template import LINE, LINES, TEMPLATE, replace_line, text
from click.testing import CliRunner

from mocapcli.cli import main
from mocapcli.errors import BvhError
from mocapcli.io.bvh import parse_bvh

FRAMES_AT = LINE["Frame Time"] + 1  # first frame line


def _cut(n_lines: int) -> str:
    """The template truncated after its first ``n_lines`` lines (no final newline)."""
    return "\n".join(LINES[:n_lines])


def _insert(after: int, new: str) -> str:
    return text(LINES[:after] + [new] + LINES[after:])


# name -> (file bytes or text, expected 1-based line, message pattern)
CASES = {
    # truncated
    "truncated_in_hierarchy": (_cut(LINE["JOINT Head"] + 2), LINE["JOINT Head"] + 2,
                               "file ends inside the hierarchy: Head"),
    "truncated_after_hierarchy_keyword": (_cut(1), 1, "file ends before the MOTION section"),
    "truncated_at_motion": (_cut(LINE["MOTION"]), LINE["MOTION"],
                            "expected 'Frames: N' after MOTION"),
    "truncated_mid_frame_line": (_cut(LINE["frame2"]) [:-12], LINE["frame2"],
                                 "expected 15 values in frame 2, found 12"),
    "truncated_frames": (_cut(LINE["frame1"]), LINE["Frames"],
                         "'Frames: 3' but the file has 2 frame lines"),
    # values in frame lines
    "missing_value": (text(replace_line(LINE["frame1"],
                                        LINES[LINE["frame1"] - 1].rsplit(" ", 1)[0])),
                      LINE["frame1"], "expected 15 values in frame 1, found 14"),
    "extra_value": (text(replace_line(LINE["frame0"], LINES[LINE["frame0"] - 1] + " 7")),
                    LINE["frame0"], "expected 15 values in frame 0, found 16"),
    "bad_number": (text(replace_line(LINE["frame2"], LINES[LINE["frame2"] - 1].replace(
        "92.5", "92.5.1"))), LINE["frame2"],
        r"bad number '92\.5\.1' in frame 2 \(Hips\.Yposition\)"),
    "word_in_frame": (text(replace_line(LINE["frame0"], LINES[LINE["frame0"] - 1].replace(
        "170", "abc"))), LINE["frame0"], r"bad number 'abc' in frame 0 \(LeftLeg\.Zrotation\)"),
    "comma_decimal": (text(replace_line(LINE["frame1"], LINES[LINE["frame1"] - 1].replace(
        "25.5", "25,5"))), LINE["frame1"], "bad number '25,5'"),
    "nan_in_frame": (text(replace_line(LINE["frame1"], LINES[LINE["frame1"] - 1].replace(
        "6.5", "nan"))), LINE["frame1"], r"non-finite value 'nan' in frame 1 \(Chest\.Xrotation\)"),
    "NaN_in_frame": (text(replace_line(LINE["frame0"], LINES[LINE["frame0"] - 1].replace(
        "1.0 ", "NaN ", 1))), LINE["frame0"], "non-finite value 'NaN'"),
    "inf_in_frame": (text(replace_line(LINE["frame2"], LINES[LINE["frame2"] - 1].replace(
        "185", "inf"))), LINE["frame2"], "non-finite value 'inf'"),
    "minus_inf_in_frame": (text(replace_line(LINE["frame2"], LINES[LINE["frame2"] - 1].replace(
        "-8", "-Infinity"))), LINE["frame2"], "non-finite value '-Infinity'"),
    "huge_number": (text(replace_line(LINE["frame0"], LINES[LINE["frame0"] - 1].replace(
        "80", "1e999"))), LINE["frame0"], "non-finite value '1e999'"),
    "nan_in_offset": (text(replace_line(LINE["chest_offset"], "\t\tOFFSET 0 nan 0.25")),
                      LINE["chest_offset"], "non-finite number 'nan' in OFFSET"),
    "bad_offset": (text(replace_line(LINE["chest_offset"], "\t\tOFFSET 0 1O 0.25")),
                   LINE["chest_offset"], "bad number '1O' in OFFSET"),
    "short_offset": (text(replace_line(LINE["chest_offset"], "\t\tOFFSET 0 10")),
                     LINE["chest_offset"], "OFFSET needs 3 numbers, found 2"),
    "empty_line_in_frames": (_insert(LINE["frame0"], ""), LINE["frame1"],
                             "empty line inside the frame data"),
    # channels
    "unknown_channel": (text(replace_line(LINE["head_channels"],
                                          "\t\t\tCHANNELS 3 Zrotation Yrotation Wrotation")),
                        LINE["head_channels"], "unknown channel 'Wrotation' for Head"),
    "channels_count_too_big": (text(replace_line(LINE["head_channels"],
                                                 "\t\t\tCHANNELS 4 Zrotation Yrotation Xrotation")),
                               LINE["head_channels"], "CHANNELS says 4 but lists 3"),
    "channels_count_too_small": (text(replace_line(
        LINE["head_channels"], "\t\t\tCHANNELS 2 Zrotation Yrotation Xrotation")),
                                 LINE["head_channels"], "unexpected 'Xrotation'"),
    "channels_count_not_a_number": (text(replace_line(LINE["head_channels"],
                                                      "\t\t\tCHANNELS three Zrotation")),
                                    LINE["head_channels"], "bad channel count 'three'"),
    "channel_repeated": (text(replace_line(LINE["head_channels"],
                                           "\t\t\tCHANNELS 3 Zrotation Yrotation zrotation")),
                         LINE["head_channels"], "channel 'zrotation' repeated for Head"),
    "channels_in_end_site": (_insert(LINE["end_site"] + 1, "\t\t\t\tCHANNELS 1 Xrotation"),
                             LINE["end_site"] + 2, "End Site cannot have CHANNELS"),
    # structure
    "missing_close_brace": (text(replace_line(LINE["end_site"] + 3, None)), LINE["ROOT"],
                            "missing '}' for 'Hips' before MOTION"),
    "extra_close_brace_at_end": (_insert(LINE["MOTION"] - 1, "}"), LINE["MOTION"],
                                 "unbalanced '}'"),
    "extra_close_brace_inside": (_insert(LINE["end_site"] + 4, "\t\t}"),
                                 LINE["end_site"] + 7, "JOINT outside of a ROOT block"),
    "missing_open_brace": (text(replace_line(LINE["ROOT"] + 1, None)), LINE["ROOT"] + 1,
                           "expected '{' after 'Hips'"),
    "no_hierarchy_keyword": (text(replace_line(1, "HIERARCH")), 1, "expected HIERARCHY"),
    "second_root": (text(LINES[:LINE["MOTION"] - 1] + LINES[1:LINE["MOTION"] - 1]
                         + LINES[LINE["MOTION"] - 1:]), LINE["MOTION"],
                    "several ROOT hierarchies"),
    "duplicate_joint_name": (TEMPLATE.replace("JOINT LeftLeg", "JOINT Chest"),
                             LINE["end_site"] + 6, "joint name 'Chest' used twice"),
    "joint_without_name": (TEMPLATE.replace("JOINT Head", "JOINT"), LINE["JOINT Head"],
                           "JOINT without a name"),
    "end_without_site": (TEMPLATE.replace("End Site", "End", 1), LINE["end_site"],
                         "expected 'End Site'"),
    "unknown_keyword": (_insert(LINE["chest_offset"], "\t\tSCALE 1 1 1"),
                        LINE["chest_offset"] + 1, "unexpected 'SCALE' in the hierarchy"),
    # motion header
    "missing_motion": (text(replace_line(LINE["MOTION"], None)), LINE["MOTION"],
                       "unexpected 'Frames:' in the hierarchy"),
    "missing_frame_time": (text(replace_line(LINE["Frame Time"], None)), LINE["Frame Time"],
                           "expected 'Frame Time: SECONDS' after Frames"),
    "missing_frames": (text(replace_line(LINE["Frames"], None)), LINE["Frames"],
                       "expected 'Frames: N' after MOTION"),
    "frames_too_many_lines": (text(replace_line(LINE["Frames"], "Frames: 2")), LINE["Frames"],
                              "'Frames: 2' but the file has 3 frame lines"),
    "frames_too_few_lines": (text(replace_line(LINE["Frames"], "Frames: 5")), LINE["Frames"],
                             "'Frames: 5' but the file has 3 frame lines"),
    "frames_not_a_number": (text(replace_line(LINE["Frames"], "Frames: 3.0")), LINE["Frames"],
                            "bad frame count '3.0'"),
    "frames_negative": (text(replace_line(LINE["Frames"], "Frames: -3")), LINE["Frames"],
                        "negative frame count -3"),
    "frame_time_zero": (text(replace_line(LINE["Frame Time"], "Frame Time: 0")),
                        LINE["Frame Time"], "frame time must be positive"),
    "frame_time_negative": (text(replace_line(LINE["Frame Time"], "Frame Time: -0.01")),
                            LINE["Frame Time"], "frame time must be positive"),
    "frame_time_word": (text(replace_line(LINE["Frame Time"], "Frame Time: fast")),
                        LINE["Frame Time"], "bad number 'fast' in Frame Time"),
    "frame_time_nan": (text(replace_line(LINE["Frame Time"], "Frame Time: nan")),
                       LINE["Frame Time"], "non-finite number 'nan' in Frame Time"),
    "values_on_channel_less_skeleton": (
        "HIERARCHY\nROOT a\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n}\nMOTION\nFrames: 2\n"
        "Frame Time: 0.1\n\n1 2\n", 11, "expected 0 values in frame 1, found 2"),
    # not BVH at all
    "empty_file": ("", 1, "empty file"),
    "blank_file": ("\n  \n\t\n", 1, "empty file"),
    "binary_garbage": (bytes(range(256)) * 8, 1, "binary data, not a BVH text file"),
    "nul_in_frames": (TEMPLATE.replace("5.5 6.5", "5.5\x006.5"), LINE["frame1"], "binary data"),
    "high_bytes": (b"\xff\xd8\xff\xe0 JFIF garbage\nmore", 1, "expected HIERARCHY"),
    "utf16_text": (TEMPLATE.encode("utf-16"), 1, "binary data"),
}


def as_bytes(content) -> bytes:
    return content if isinstance(content, bytes) else content.encode("utf-8")


def test_cases_are_distinct_and_the_template_is_valid():
    assert parse_bvh(TEMPLATE).n_frames == 3
    contents = [as_bytes(c) for c, _, _ in CASES.values()]
    assert len(set(contents)) == len(contents)
    assert all(c != TEMPLATE.encode() for c in contents)


@pytest.mark.parametrize("name", sorted(CASES))
def test_parser_names_the_line(name):
    content, line, pattern = CASES[name]
    data = as_bytes(content)
    try:
        src = data.decode("utf-8")
    except UnicodeDecodeError:
        src = data.decode("latin-1")
    with pytest.raises(BvhError) as info:
        parse_bvh(src, source="bad.bvh")
    err = info.value
    assert (err.path, err.line) == ("bad.bvh", line), str(err)
    assert re.search(pattern, err.message), err.message
    assert "\n" not in str(err)


def _check_cli_error(result, path, line, pattern):
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert result.stdout == ""
    err_lines = result.stderr.splitlines()
    assert len(err_lines) == 1, result.stderr
    prefix = f"error: {path}:{line}: "
    assert err_lines[0].startswith(prefix), err_lines[0]
    assert re.search(pattern, err_lines[0][len(prefix):]), err_lines[0]
    assert "Traceback" not in result.stderr
    assert result.exception is None or isinstance(result.exception, SystemExit)


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_info_and_convert_fail_cleanly(tmp_path, name):
    content, line, pattern = CASES[name]
    path = tmp_path / f"{name}.bvh"
    path.write_bytes(as_bytes(content))
    runner = CliRunner()
    _check_cli_error(runner.invoke(main, ["info", str(path)]), path, line, pattern)
    _check_cli_error(runner.invoke(main, ["info", "--json", str(path)]), path, line, pattern)
    for out_name in ("out.bvh", "out.npz", "out.csv", "out.json"):
        out = tmp_path / out_name
        _check_cli_error(runner.invoke(main, ["convert", str(path), "-o", str(out)]),
                         path, line, pattern)
        assert not out.exists()
    # an existing output is left untouched
    out = tmp_path / "existing.bvh"
    out.write_bytes(b"keep me")
    _check_cli_error(runner.invoke(main, ["convert", str(path), "-o", str(out)]),
                     path, line, pattern)
    assert out.read_bytes() == b"keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["existing.bvh", path.name])


@pytest.mark.parametrize("name", ["truncated_mid_frame_line", "unknown_channel", "empty_file"])
def test_cli_error_from_stdin(name):
    content, line, pattern = CASES[name]
    result = CliRunner().invoke(main, ["info", "-"], input=as_bytes(content))
    _check_cli_error(result, "<stdin>", line, pattern)
