"""Camera presets of the HTML player: defined once, here, for the page and the CLI.

The player (``player.js``) reads this table from the page's embedded data
(:func:`mocapcli.viz.html.render_html` puts :func:`camera_table` there): its number
keys, its help overlay and the ``#camera=NAME`` link fragment come from it, and
``mocapcli view --camera`` takes its names. Nothing else lists the presets.

A preset is placed relative to the character, not to the world, so ``front`` looks at
the face whichever way the clip walks. The character's facing at the frame shown is the
horizontal perpendicular of the line from its right hip to its left hip (the rig's
``RightUpperLeg`` and ``LeftUpperLeg``, else the upper arms or shoulders), averaged over
a second around that frame so the pelvis's sway in each stride (a few degrees either
way) does not turn the camera. Clips without such joints face their direction of
travel, else +Z (the BVH convention).

Angles are degrees; lengths are in body heights (the page's: the largest height from a
frame's lowest joint to its highest, over every clip), so a preset frames a child and an
adult alike.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["CameraPreset", "CAMERAS", "CAMERA_NAMES", "camera_table", "camera_preset"]


@dataclass(frozen=True)
class CameraPreset:
    """Where a preset puts the camera, relative to the character at the frame shown.

    Attributes
    ----------
    name : str
        The name ``--camera`` and ``#camera=`` take.
    key : str
        The key that selects it in the page (one character).
    yaw : float
        Degrees about the up axis from the character's facing to the camera: 0 looks at
        its front, -90 at its right side, 180 at its back.
    pitch : float
        Degrees of the camera above the horizontal (the page caps it just short of 90).
    distance : float
        Camera to target, in body heights.
    height : float
        Height of the target (the point looked at) above the floor, in body heights;
        the target is above the character's root, so it follows the character.
    help : str
        What the preset is for, shown in the page's help and in ``--help``.
    """

    name: str
    key: str
    yaw: float
    pitch: float
    distance: float
    height: float
    help: str


CAMERAS: tuple[CameraPreset, ...] = (
    CameraPreset("front", "1", yaw=0.0, pitch=6.0, distance=2.0, height=0.5,
                 help="facing the character: shoulder line and left/right symmetry"),
    # The right side, like the page's default view of a walk, but at eye level and
    # closer: posture, lean and stride length.
    CameraPreset("side", "2", yaw=-90.0, pitch=3.0, distance=2.0, height=0.5,
                 help="the character's right side, at eye level: posture and stride"),
    # Facing up the screen: from above, screen-up is the camera's horizontal forward,
    # which is the character's forward when the camera sits behind it (yaw 180).
    CameraPreset("top", "3", yaw=180.0, pitch=85.0, distance=1.8, height=0.3,
                 help="from above, facing up the screen: path, turns, foot placement"),
    # Low and close, from the front-right three-quarter: both feet are seen (from
    # straight on the side one hides the other), toes against the floor line.
    CameraPreset("feet", "4", yaw=-60.0, pitch=10.0, distance=1.0, height=0.12,
                 help="low and close on the feet: toe angles, sliding, floor contact"),
)

CAMERA_NAMES: tuple[str, ...] = tuple(c.name for c in CAMERAS)


def camera_preset(name: str) -> CameraPreset:
    """The preset called ``name``; a ValueError names the choices."""
    for preset in CAMERAS:
        if preset.name == name:
            return preset
    raise ValueError(f"unknown camera {name!r}: use {', '.join(CAMERA_NAMES)}")


def camera_table() -> list[dict[str, object]]:
    """The presets as JSON-ready dicts, in key order, for the page's data."""
    return [asdict(c) for c in CAMERAS]
