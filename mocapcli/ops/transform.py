"""Whole-clip transforms: scale, rotation-order change, mirroring.

The Examples sections run as doctests (``tests/test_doctests.py``). They use the
synthetic normal walk of :mod:`mocapcli.samples` (331 frames at 60 fps, centimetres,
Y up, every rotation channel in ZXY order); ``+ 0.0`` turns a rounded ``-0.`` into
``0.``.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.naming import mirror_pairs
from mocapcli.core.units import AXIS_NAMES
from mocapcli.core.values import MAX_FPS, MAX_LENGTH_SCALE, FrameRange, parse_frame_range
from mocapcli.errors import MotionError
from mocapcli.ops import timing
from mocapcli.ops.params import Operation, Param, motion_param

__all__ = ["scale", "rotation_order", "mirror", "convert", "OPERATIONS", "MIRROR_AXES"]

#: Normals of the mirror planes ``mirror`` takes.
MIRROR_AXES = AXIS_NAMES


def scale(motion: Motion, factor: float) -> Motion:
    """Multiply every length (offsets and translations) by ``factor``; rotations unchanged.

    Examples
    --------
    Centimetres to metres:

    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.ops.transform import scale
    >>> from mocapcli.samples import walk
    >>> clip = walk()
    >>> metres = scale(clip, 0.01)
    >>> print(np.round(clip.root_positions[0], 1) + 0.0)
    [ 0.  93.2  0. ]
    >>> print(np.round(metres.root_positions[0], 3) + 0.0)
    [0.    0.932 0.   ]
    >>> bool(np.allclose(world_positions(metres), world_positions(clip) * 0.01))
    True
    >>> bool(np.array_equal(metres.rotations, clip.rotations))
    True
    """
    factor = float(factor)
    if not (np.isfinite(factor) and factor > 0):
        raise MotionError(f"scale factor must be a positive number, got {factor}")
    sk = motion.skeleton.with_offsets(motion.skeleton.offsets * factor)
    return Motion(sk, motion.rotations, motion.translations * factor, motion.frame_time)


def rotation_order(motion: Motion, order: str) -> Motion:
    """Re-express every joint's rotation channels in intrinsic ``order`` (e.g. ``"ZXY"``).

    Only the channel layout changes; the rotations are the same. Joints with fewer than
    three rotation channels get all three (their rotations stay exact). Position
    channels keep their place before the rotations.

    Examples
    --------
    >>> from mocapcli.ops.transform import rotation_order
    >>> from mocapcli.samples import walk
    >>> clip = walk()
    >>> clip.skeleton.channels[0]
    ('Xposition', 'Yposition', 'Zposition', 'Zrotation', 'Xrotation', 'Yrotation')
    >>> xyz = rotation_order(clip, "XYZ")
    >>> xyz.skeleton.channels[0]
    ('Xposition', 'Yposition', 'Zposition', 'Xrotation', 'Yrotation', 'Zrotation')
    >>> sorted(set(xyz.skeleton.rotation_orders) - {""})    # End Sites have no channels
    ['XYZ']
    >>> bool(np.array_equal(xyz.rotations, clip.rotations))   # the same rotations
    True
    """
    order = order.upper()
    if order not in quat.EULER_ORDERS or order[0] == order[2]:
        raise MotionError(f"rotation order must be a Tait-Bryan order such as ZXY or ZYX, "
                          f"got {order!r}")
    sk = motion.skeleton
    channels = []
    for j, chans in enumerate(sk.channels):
        if sk.end_sites[j] or not sk.rotation_order(j):
            channels.append(chans)
            continue
        pos = [c for c in chans if c.lower().endswith("position")]
        channels.append(tuple(pos) + tuple(f"{a}rotation" for a in order))
    return Motion(sk.with_channels(tuple(channels)), motion.rotations, motion.translations,
                  motion.frame_time)


def mirror(motion: Motion, axis: str = "x") -> Motion:
    """Mirror the motion across the plane normal to ``axis`` and swap left and right.

    Left/right joints are paired by name (Left/Right, L/R prefixes and suffixes, the
    ``lThigh``/``rThigh`` style). World positions become ``M p`` with ``M`` the
    reflection; every joint's world rotation ``R`` becomes ``M R M`` on its counterpart.
    The skeleton keeps its names and channels; offsets are mirrored and swapped, so an
    asymmetric skeleton swaps its left and right bone lengths.

    Examples
    --------
    Mirrored across the plane ``x = 0``, the left hand goes where the right hand was,
    with its ``x`` negated:

    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.ops.transform import mirror
    >>> from mocapcli.samples import walk
    >>> clip = walk()
    >>> left, right = (clip.skeleton.joint_index(n) for n in ("LeftHand", "RightHand"))
    >>> before = world_positions(clip)
    >>> after = world_positions(mirror(clip, "x"))
    >>> print(np.round(before[0, right], 1), np.round(after[0, left], 1))
    [-24.2  90.9  29.8] [24.2 90.9 29.8]
    >>> bool(np.allclose(after[:, left], before[:, right] * [-1, 1, 1]))
    True
    >>> bool(np.allclose(world_positions(mirror(mirror(clip))), before))   # an involution
    True
    """
    axes = {"x": 0, "y": 1, "z": 2}
    if axis.lower() not in axes:
        raise MotionError(f"mirror axis must be x, y or z, got {axis!r}")
    a = axes[axis.lower()]
    pairs = np.asarray(mirror_pairs(motion.skeleton))
    sk = motion.skeleton
    # The parent of the counterpart must be the counterpart of the parent.
    for j in range(1, sk.n_joints):
        if sk.parents[pairs[j]] != pairs[sk.parents[j]]:
            raise MotionError(f"cannot mirror: {sk.names[j]!r} and {sk.names[pairs[j]]!r} "
                              "are paired but their parents are not")
    flip = np.ones(3)
    flip[a] = -1.0
    offsets = sk.offsets[pairs] * flip
    # Reflecting a rotation: M R M keeps the component along the mirror axis and negates
    # the other two vector components (for quaternions: w, and the axis-a part stay).
    qflip = np.concatenate([[1.0], -flip])
    rot = motion.rotations[:, pairs] * qflip
    tr = motion.translations[:, pairs] * flip
    fixed = ~sk.animated_translation
    new_sk = sk.with_offsets(offsets)
    tr[:, fixed] = new_sk.offsets[fixed]
    moving = sk.animated_translation[pairs] != sk.animated_translation
    if moving.any():
        bad = [sk.names[j] for j in np.flatnonzero(moving.any(axis=1))]
        raise MotionError("cannot mirror: paired joints have different position channels: "
                          + ", ".join(bad))
    return Motion(new_sk, rot, tr, motion.frame_time)


def convert(motion: Motion, *, trim: FrameRange | None = None, fps: float | None = None,
            scale_factor: float | None = None, mirror_axis: str | None = None,
            order: str | None = None) -> Motion:
    """The ``convert`` edits, applied in this order: trim (a frame range), resample to
    ``fps``, scale, mirror, re-express rotation channels in ``order``.

    Examples
    --------
    The first second of the walk, at 30 fps, in metres, with XYZ channels:

    >>> from mocapcli.core.values import parse_frame_range
    >>> from mocapcli.ops.transform import convert
    >>> from mocapcli.samples import walk
    >>> clip = walk()
    >>> out = convert(clip, trim=parse_frame_range("0:61"), fps=30, scale_factor=0.01,
    ...               order="XYZ")
    >>> out.n_frames, round(out.fps, 6), round(out.duration, 6)
    (31, 30.0, 1.0)
    >>> print(np.round(out.root_positions[-1], 3) + 0.0)     # metres
    [-0.009  0.948  1.271]
    >>> out.skeleton.rotation_orders[0]
    'XYZ'
    >>> convert(clip) is clip                   # no edits: the same motion
    True
    """
    if trim is not None:
        motion = timing.trim(motion, *trim.resolve(motion.n_frames))
    if fps is not None:
        motion = timing.resample(motion, fps)
    if scale_factor is not None:
        motion = scale(motion, scale_factor)
    if mirror_axis is not None:
        motion = mirror(motion, mirror_axis)
    if order is not None:
        motion = rotation_order(motion, order)
    return motion


_ORDER_HELP = "intrinsic Euler order of every joint's rotation channels"
_MIRROR_HELP = "normal of the mirror plane"

OPERATIONS = (
    Operation("rotation-order", rotation_order, (
        motion_param(), Param("order", "choice", help=_ORDER_HELP,
                              choices=quat.TAIT_BRYAN_ORDERS)),
        "Re-express every joint's rotation channels in one order (`convert --rotation-order`).",
        example="mocapcli rotation-order walk.bvh -o walk_xyz.bvh --order XYZ"),
    Operation("scale", scale, (
        motion_param(), Param("factor", "float", help="length multiplier", minimum=1e-12,
                              maximum=MAX_LENGTH_SCALE)),
        "Scale all lengths (offsets and translations) (`convert --scale`).",
        example="mocapcli scale walk.bvh -o walk_m.bvh --factor 0.01"),
    Operation("mirror", mirror, (
        motion_param(), Param("axis", "choice", "x", _MIRROR_HELP, choices=MIRROR_AXES)),
        "Mirror across a plane and swap left and right joints (`convert --mirror`).",
        example="mocapcli mirror walk.bvh -o walk_mirrored.bvh --axis x"),
    Operation("convert", convert, (
        motion_param(),
        Param("trim", "data", None, "keep frames START..END-1 (either side optional; negative "
              "counts from the end)", parse=parse_frame_range, metavar="START:END"),
        Param("fps", "float", None, "resample to this frame rate (slerp between frames)",
              unit="frames/s", minimum=0, open_minimum=True, maximum=MAX_FPS),
        Param("scale_factor", "float", None, "multiply all lengths by this factor (e.g. 0.01 "
              "for cm -> m)", minimum=0, open_minimum=True, maximum=MAX_LENGTH_SCALE,
              flag="--scale"),
        Param("mirror_axis", "choice", None, _MIRROR_HELP, choices=MIRROR_AXES,
              flag="--mirror"),
        Param("order", "choice", None, _ORDER_HELP, choices=quat.TAIT_BRYAN_ORDERS,
              flag="--rotation-order")),
        "The `convert` command's edits in one step: trim, fps, scale, mirror, rotation order."),
)
