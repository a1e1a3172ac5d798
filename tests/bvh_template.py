"""A small valid BVH file for the dialect and malformed-file tests, as a list of lines."""

from __future__ import annotations

import numpy as np

TEMPLATE = """\
HIERARCHY
ROOT Hips
{
\tOFFSET 1.5 90 -2
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 10 0.25
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT Head
\t\t{
\t\t\tOFFSET 0 5 0
\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 3 1
\t\t\t}
\t\t}
\t}
\tJOINT LeftLeg
\t{
\t\tOFFSET 3 -10 0
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -8 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
1.0 90.5 -3.25 10 -20 30 5 6 -7 80 -9 100 -11 12 170
2.0 91.5 -3.5 -170 25.5 -35 5.5 6.5 -7.5 89 -10 110 -12 13 -175
3.0 92.5 -3.75 15 -30 40 6 7 -8 90 -11 120 -13 14 185
"""

LINES = TEMPLATE.splitlines()
N_CHANNELS = 15
VALUES = np.array([[float(x) for x in line.split()] for line in LINES[-3:]])
#: 1-based line numbers of landmarks in TEMPLATE
LINE = {name: LINES.index(text) + 1 for name, text in [
    ("ROOT", "ROOT Hips"),
    ("root_channels", "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"),
    ("chest_offset", "\t\tOFFSET 0 10 0.25"),
    ("JOINT Head", "\t\tJOINT Head"),
    ("head_channels", "\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation"),
    ("end_site", "\t\t\tEnd Site"),
    ("MOTION", "MOTION"),
    ("Frames", "Frames: 3"),
    ("Frame Time", "Frame Time: 0.0333333"),
]}
LINE["frame0"] = LINE["Frame Time"] + 1
LINE["frame1"] = LINE["Frame Time"] + 2
LINE["frame2"] = LINE["Frame Time"] + 3


def text(lines, ending: str = "\n") -> str:
    return ending.join(lines) + ending


def replace_line(number: int, new: str | None, lines=LINES) -> list[str]:
    """The lines with 1-based line ``number`` replaced (or removed, for None)."""
    out = list(lines)
    if new is None:
        del out[number - 1]
    else:
        out[number - 1] = new
    return out
