"""A self-contained HTML player for one or more motions.

:func:`render_html` turns motions into one HTML page that needs nothing else: no
network, no CDN, no side files. The page draws the skeletons on a 2-D canvas with a
perspective camera (orbit, zoom, pan, follow, and the presets of
:mod:`mocapcli.viz.cameras` on number keys), a ground grid, shadows and root trails,
and plays them with play/pause, a frame slider, speed and loop controls. Several motions
are overlaid in distinct colours or drawn side by side in linked viewports; foot
contacts, when given as per-joint masks (the caller detects them, e.g. with
:func:`mocapcli.ops.contacts.detect`; this module only draws), are drawn as markers on
the ground and as a timeline.

The frame data is embedded as world joint positions in metres, Y up (Z-up files are
turned upright with a proper rotation), as little-endian float32 in base64: about
4 bytes x 4/3 per coordinate, decoded in one pass by the browser, so a 10,000-frame
clip opens in a fraction of a second. A Content-Security-Policy with the hashes of the
page's own script and style forbids every fetch, so the page provably loads nothing.

The output is deterministic: the same motions and options give the same bytes.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from collections.abc import Mapping, Sequence
from importlib import resources

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.naming import side_of
from mocapcli.core.rig import Rig
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import Units, body_joints, resolve_units
from mocapcli.errors import MotionError
from mocapcli.viz.cameras import CAMERA_NAMES, camera_table

__all__ = ["render_html", "LAYOUTS", "PALETTE", "display_positions", "default_labels",
           "facing_pair"]

LAYOUTS = ("overlay", "side")

#: Okabe & Ito's colour-blind safe palette (2008), yellow last: it is the hardest to
#: see on the page's light background.
PALETTE = ("#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#000000",
           "#f0e442")

#: Version of the embedded data layout, read by player.js.
DATA_VERSION = 1

def _template(name: str) -> str:
    return resources.files("mocapcli.viz").joinpath(name).read_text(encoding="utf-8")


def default_labels(paths: Sequence[str]) -> list[str]:
    """Short unique labels for input files: the file names, or the paths where two
    file names are the same."""
    names = [str(p).replace("\\", "/").rsplit("/", 1)[-1] for p in paths]
    stems = [n[:-4] if n.lower().endswith(".bvh") else n for n in names]
    if len(set(stems)) == len(stems):
        return stems
    return [str(p) for p in paths]


def display_positions(motion: Motion, units: Units) -> NDArray[np.float64]:
    """(T, J, 3) world joint positions in metres with Y up.

    A Z-up clip is rotated by -90 degrees about X, ``(x, y, z) -> (x, z, -y)``, a proper
    rotation, so the character stands upright and keeps its handedness.
    """
    pos = world_positions(motion) * units.metres_per_unit
    if units.up == "z":
        pos = np.stack([pos[..., 0], pos[..., 2], -pos[..., 1]], axis=-1)
    return pos


#: Left/right joint pairs whose horizontal line gives the character's facing, best first:
#: the hips turn least with the arms' swing.
_FACING_ROLES = (("LeftUpperLeg", "RightUpperLeg"), ("LeftUpperArm", "RightUpperArm"),
                 ("LeftShoulder", "RightShoulder"))


def facing_pair(skeleton: Skeleton) -> list[int] | None:
    """``[left, right]`` joints whose horizontal perpendicular is the character's facing
    (the camera presets are placed from it; see :mod:`mocapcli.viz.cameras`), or None
    when the rig has no such pair."""
    roles = Rig.from_skeleton(skeleton).roles
    for left, right in _FACING_ROLES:
        if left in roles and right in roles:
            return [int(roles[left]), int(roles[right])]
    return None


def _side_codes(names: Sequence[str]) -> str:
    """One letter per joint: ``l``, ``r`` or ``c`` (centre), for left/right tints."""
    return "".join({"left": "l", "right": "r"}.get(side_of(n) or "", "c") for n in names)


def _b64_f32(a: ArrayLike) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``(start, stop)`` of every run of True in a (T,) mask, ``stop`` exclusive, in
    order: the contact phases the page draws (as :func:`mocapcli.ops.contacts.runs`;
    viz draws what it is given and does not import ops)."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _contact_payload(masks: Mapping[str, ArrayLike], motion: Motion) -> list[dict]:
    sk = motion.skeleton
    out = []
    for name, mask in masks.items():
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape != (motion.n_frames,):
            raise MotionError(f"contact mask for joint {name!r} has {mask.size} frames, "
                              f"the motion has {motion.n_frames}")
        out.append({"joint": sk.joint_index(name),
                    "runs": [list(r) for r in _runs(mask)]})
    return out


def render_html(motions: Sequence[Motion], labels: Sequence[str] | None = None, *,
                layout: str = "overlay",
                contacts: Sequence[Mapping[str, ArrayLike] | None] | None = None,
                units: str | float = "auto", up: str = "auto",
                title: str | None = None, camera: str | None = None) -> str:
    """A self-contained HTML page that plays ``motions``.

    Parameters
    ----------
    motions : sequence of Motion
        One or more clips; they may differ in skeleton, frame rate, length and units.
        Playback runs on a shared clock, so clips at different rates stay in time.
    labels : sequence of str, optional
        One label per motion (default ``"motion 1"``, ...), shown in the legend and on
        hover.
    layout : {"overlay", "side"}
        Initial layout: all skeletons in one view in distinct colours, or one linked
        viewport per motion. The page can switch between them.
    contacts : sequence of mappings, optional
        Foot contacts to draw: per motion, a mapping ``joint name -> (T,) bool`` of the
        frames each joint is planted (or None for none), e.g. the columns of
        :func:`mocapcli.ops.contacts.detect`'s mask. Given, the page shows the contact
        markers and timeline; None (the default) leaves them out.
    units, up : str
        Length unit and up axis of the clips (``"auto"`` guesses each clip's; see
        :func:`mocapcli.core.units.resolve_units`). The page shows metres, Y up.
    title : str, optional
        Page title (default: the labels joined).
    camera : str, optional
        The camera preset the page opens with (a name in
        :data:`mocapcli.viz.cameras.CAMERA_NAMES`); None (the default) frames the
        first clip from the side of its travel, a little from above.

    Returns
    -------
    str
        The HTML document.
    """
    motions = list(motions)
    if not motions:
        raise MotionError("nothing to view: give at least one motion")
    if layout not in LAYOUTS:
        raise MotionError(f"unknown layout {layout!r}: use {' or '.join(LAYOUTS)}")
    if camera is not None and camera not in CAMERA_NAMES:
        raise MotionError(f"unknown camera {camera!r}: use {', '.join(CAMERA_NAMES)}")
    if labels is None:
        labels = [f"motion {i + 1}" for i in range(len(motions))]
    labels = [str(x) for x in labels]
    if len(labels) != len(motions):
        raise MotionError(f"{len(labels)} labels for {len(motions)} motions")
    given: list[Mapping[str, ArrayLike] | None] = (
        [None] * len(motions) if contacts is None else list(contacts))
    if len(given) != len(motions):
        raise MotionError(f"{len(given)} contact sets for {len(motions)} motions")

    entries = []
    for i, (motion, label) in enumerate(zip(motions, labels, strict=True)):
        if motion.n_frames == 0:
            raise MotionError(f"{label}: the motion has no frames")
        u = resolve_units(motion, units, up)
        pos = display_positions(motion, u)
        sk = motion.skeleton
        # A reference root that only carries the body (it may stay at the origin) is
        # neither drawn nor followed: its bone to the hips would cross the scene.
        body = body_joints(sk)
        given_masks = given[i]
        masks: Mapping[str, ArrayLike] = given_masks if given_masks is not None else {}
        entries.append({
            "label": label,
            "color": PALETTE[i % len(PALETTE)],
            "frameTime": motion.frame_time,
            "frames": motion.n_frames,
            "names": list(sk.names),
            "parents": [int(p) for p in sk.parents],
            "endSites": "".join("1" if e else "0" for e in sk.end_sites),
            "sides": _side_codes(sk.names),
            "units": f"{u.unit}, {u.up.upper()} up",
            "centre": int(body[0]),
            "facing": facing_pair(sk),
            "hidden": [int(j) for j in np.setdiff1d(np.arange(sk.n_joints), body)
                       if not sk.end_sites[j]],
            "positions": _b64_f32(pos),
            "contacts": _contact_payload(masks, motion),
        })
    data = {
        "version": DATA_VERSION,
        "layout": layout,
        "showContacts": contacts is not None,
        "camera": camera,
        "cameras": camera_table(),
        "motions": entries,
    }
    # "<" only occurs inside JSON strings, where \u003c is the same character; escaping
    # it means no label can close the script element.
    data_json = json.dumps(data, ensure_ascii=True, separators=(",", ":"),
                           allow_nan=False).replace("<", "\\u003c")
    script = _template("player.js")
    page = _template("player.html")
    # The style sheet lives in the template; its hash goes into the policy too.
    style = page.split("<style>", 1)[1].split("</style>", 1)[0]
    csp = ("default-src 'none'; img-src data:; "
           f"script-src '{_csp_hash(script)}'; style-src '{_csp_hash(style)}'")
    page_title = title if title is not None else " vs ".join(labels)
    values = {"TITLE": html.escape(page_title), "CSP": html.escape(csp),
              "DATA": data_json, "SCRIPT": script}
    # One pass: text put in (a label, the data, the script) is never scanned again.
    return _PLACEHOLDER.sub(lambda m: values[m.group(1)], page)


_PLACEHOLDER = re.compile(r"\{\{([A-Z]+)\}\}")


def _csp_hash(text: str) -> str:
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return "sha256-" + base64.b64encode(digest).decode("ascii")
