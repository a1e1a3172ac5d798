"""A summary of a motion clip (the ``info`` command)."""

from __future__ import annotations

from collections import Counter

from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units

__all__ = ["summarize"]


def summarize(motion: Motion, *, units: str = "auto", up: str = "auto") -> dict:
    """Skeleton, channel layout, timing and unit/up-axis guess as a JSON-able dict."""
    sk = motion.skeleton
    real = [j for j in range(sk.n_joints) if not sk.end_sites[j]]
    orders = Counter(sk.rotation_order(j) or "none" for j in real)
    layouts = Counter(" ".join(sk.channels[j]) for j in real)
    nonroot_pos = [sk.names[j] for j in real[1:] if sk.position_axes(j)]
    out = {
        "joints": len(real),
        "end_sites": int(sk.end_sites.sum()),
        "root": sk.names[0],
        "channels": sk.n_channels,
        "rotation_orders": dict(sorted(orders.items())),
        "channel_layouts": dict(sorted(layouts.items(), key=lambda kv: -kv[1])),
        "nonroot_position_joints": nonroot_pos,
        "frames": motion.n_frames,
        "frame_time": motion.frame_time,
        "fps": motion.fps,
        "duration_s": motion.duration,
        "names": [sk.names[j] for j in real],
        "parents": [sk.names[sk.parents[j]] if sk.parents[j] >= 0 else None for j in real],
    }
    if motion.n_frames:
        u = resolve_units(motion, units, up)
        out["units"] = u.to_dict()
        out["height_m"] = u.height * u.metres_per_unit
    return out
