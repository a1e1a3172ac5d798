"""Headless plots of motions: channel curves, contact timelines, root paths, DTW, and
inverse dynamics (joint torques, ground reaction and centre of pressure, joint power).

Needs matplotlib (the ``mocapcli[plot]`` extra); without it every function raises a
:class:`~mocapcli.errors.MocapError` that names the extra. Figures are drawn with the
Agg canvas and never touch pyplot or the global backend, so the functions are safe in
a notebook or a server. The format follows the output's suffix (``.png``, ``.svg``,
``.pdf``); output is deterministic (no dates, versions or random ids in the file), so
the same inputs give the same bytes.

Rotations are never shown as raw Euler angles unless asked for: the default is the
exponential map (rotation vector ``angle x axis``, degrees), continuous over time
because the quaternion signs are unrolled first.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core import quat
from mocapcli.core.heading import facing
from mocapcli.core.motion import Motion
from mocapcli.core.units import AXIS_NAMES, resolve_units
from mocapcli.errors import MocapError, MotionError
from mocapcli.io.files import write_bytes
from mocapcli.viz.html import PALETTE, display_positions

__all__ = ["plot_curves", "plot_contacts", "plot_trajectory", "plot_dtw", "plot_dynamics",
           "DynamicsCurves", "figure_bytes", "ROTATION_MODES", "FORMATS", "require_matplotlib",
           "format_for"]

ROTATION_MODES = ("expmap", "angle", "euler")
FORMATS = ("png", "svg", "pdf")
_COMPONENT_STYLES = ("-", "--", ":")
#: Salt for the ids matplotlib writes into SVG files; fixed so output is reproducible.
_SVG_SALT = "mocapcli"


def require_matplotlib():
    """The matplotlib module, or a MocapError naming the extra that installs it."""
    try:
        import matplotlib as mpl  # noqa: PLC0415
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401, PLC0415
        from matplotlib.figure import Figure  # noqa: F401, PLC0415
    except ImportError:
        raise MocapError("plotting needs matplotlib: install the plot extra, "
                         "pip install 'mocapcli[plot]'") from None
    return mpl


def format_for(path: str | os.PathLike, fmt: str | None = None) -> str:
    """The image format for an output path (from its suffix unless ``fmt`` is given)."""
    if fmt is None:
        name = str(path).lower()
        fmt = name.rsplit(".", 1)[-1] if "." in name.rsplit("/", 1)[-1] else ""
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise MocapError(f"cannot tell the image format of {path!s}: use a .png, .svg or "
                         ".pdf file name")
    return fmt


@contextmanager
def _figure(width: float, height: float):
    mpl = require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    # Library defaults only (a user's matplotlibrc must not change our files), with a
    # fixed SVG salt and text as paths so SVGs do not depend on installed fonts.
    defaults = {k: v for k, v in mpl.rcParamsDefault.items() if k != "backend"}
    with mpl.rc_context(rc={**defaults, "svg.hashsalt": _SVG_SALT,
                            "svg.fonttype": "path", "font.size": 9, "axes.titlesize": 9,
                            "axes.labelsize": 9, "legend.fontsize": 8,
                            "figure.dpi": 100, "savefig.dpi": 100}):
        fig = Figure(figsize=(width, height), layout="constrained")
        FigureCanvasAgg(fig)
        yield fig


def figure_bytes(fig: Any, fmt: str, *, dpi: float = 100) -> bytes:
    """Render a matplotlib Figure to PNG, SVG or PDF bytes without dates or versions."""
    metadata = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
                "pdf": {"CreationDate": None, "ModDate": None, "Creator": None,
                        "Producer": None}}[fmt]
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, metadata=metadata)
    return buf.getvalue()


def _save(fig: Any, out: str | os.PathLike | None, fmt: str, dpi: float) -> bytes:
    data = figure_bytes(fig, fmt, dpi=dpi)
    if out is not None:
        write_bytes(out, data)
    return data


def _format(out: str | os.PathLike | None, fmt: str | None) -> str:
    if out is None:
        if fmt is None:
            raise MocapError("give an output path or a format (png, svg or pdf)")
        return format_for("figure." + fmt)
    return format_for(out, fmt)


def _labels(motions: Sequence[Motion], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        return [f"motion {i + 1}" for i in range(len(motions))]
    if len(labels) != len(motions):
        raise MotionError(f"{len(labels)} labels for {len(motions)} motions")
    return [str(x) for x in labels]


def _joint(motion: Motion, joint: str | int, label: str) -> int:
    try:
        return motion.skeleton.joint_index(joint)
    except MotionError as err:
        raise MotionError(f"{label}: {err}") from None


def _moves(x: NDArray[np.float64]) -> bool:
    """Whether a (T, 3) translation changes by more than float noise of its size."""
    return len(x) > 1 and float(np.ptp(x, axis=0).max()) > 1e-9 * max(1.0, float(np.abs(x).max()))


def rotation_curves(q: ArrayLike, mode: str) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    """Curves of a rotation time series for plotting.

    Parameters
    ----------
    q : (T, 4) ndarray, w first
    mode : {"expmap", "angle"}
        ``expmap``: rotation vector (degrees) of the sign-unrolled quaternions, so the
        curves stay continuous through 180 degrees; ``angle``: the rotation angle from
        the identity (degrees, 0..180).

    Returns
    -------
    curves : (T, K) ndarray
    names : tuple of K component names
    """
    q = np.asarray(q, dtype=np.float64)
    if mode == "angle":
        return np.degrees(quat.angle(quat.identity(q.shape[:-1]), q))[:, None], ("angle",)
    if mode != "expmap":
        raise MotionError(f"unknown rotation mode {mode!r}: use {', '.join(ROTATION_MODES)}")
    if len(q) and q[0, 0] < 0:
        q = -q
    q = quat.unroll(q, axis=0)
    return np.degrees(2.0 * quat.log(q)), AXIS_NAMES


def plot_curves(motions: Sequence[Motion], labels: Sequence[str] | None = None, *,
                joints: Sequence[str | int] = (), rotation: str = "expmap",
                out: str | os.PathLike | None = None, fmt: str | None = None,
                dpi: float = 100) -> bytes:
    """Channel curves of one or more motions for chosen joints (e.g. before vs after).

    One row of axes per joint (columns: the rotation's components), and a row of
    translations for joints that have position channels, with time in seconds on the
    x axis, so clips at different frame rates line up. Each motion has its own colour.

    Parameters
    ----------
    motions : sequence of Motion
    labels : sequence of str, optional
    joints : sequence of joint names (default: the root)
    rotation : {"expmap", "angle", "euler"}
        How rotations are shown (see :func:`rotation_curves`); ``euler`` gives the BVH
        channel values in each joint's own order, only when asked for.
    out : path, optional
        Output file; the format follows its suffix unless ``fmt`` is given. Without
        it nothing is written and ``fmt`` is required.

    Returns
    -------
    bytes
        The file written.
    """
    from mocapcli.io.bvh import euler_channels  # noqa: PLC0415

    motions = list(motions)
    if not motions:
        raise MotionError("nothing to plot: give at least one motion")
    labels = _labels(motions, labels)
    if rotation not in ROTATION_MODES:
        raise MotionError(f"unknown rotation mode {rotation!r}: use {', '.join(ROTATION_MODES)}")
    if not joints:
        joints = [motions[0].skeleton.names[motions[0].skeleton.body_root]]
    index = [[_joint(m, j, lab) for m, lab in zip(motions, labels, strict=True)] for j in joints]
    rows = []  # (joint name, kind, per-motion index)
    for name, idx in zip(joints, index, strict=True):
        rows.append((str(name), "rotation", idx))
        # Translations only where they move: many rigs give every joint position
        # channels that just repeat the offset.
        if any(_moves(m.translations[:, i]) for m, i in zip(motions, idx, strict=True)):
            rows.append((str(name), "position", idx))
    ncols = 1 if rotation == "angle" else 3
    fmt = _format(out, fmt)
    with _figure(3.4 * ncols + 0.6, 1.9 * len(rows) + 0.7) as fig:
        axes = fig.subplots(len(rows), ncols, squeeze=False, sharex=True)
        for r, (name, kind, idx) in enumerate(rows):
            for k, (m, j, lab) in enumerate(zip(motions, idx, labels, strict=True)):
                color = PALETTE[k % len(PALETTE)]
                comps: tuple[str, ...]
                if kind == "position":
                    curves = m.translations[:, j]
                    comps, unit = AXIS_NAMES, "units"
                elif rotation == "euler":
                    order = m.skeleton.rotation_order(j) or "ZXY"
                    curves = np.degrees(euler_channels(m.rotations[:, j], order))
                    comps, unit = tuple(order), "deg"
                else:
                    curves, comps = rotation_curves(m.rotations[:, j], rotation)
                    unit = "deg"
                t = m.times
                for c in range(min(ncols, curves.shape[1])):
                    ax = axes[r, c]
                    ax.plot(t, curves[:, c], color=color, linewidth=1.2, label=lab)
                    what = {"position": "translation", "rotation": {
                        "expmap": "exp map", "angle": "rotation angle",
                        "euler": "Euler"}[rotation]}[kind]
                    ax.set_title(f"{name} {what} {comps[c]}", loc="left")
                    ax.set_ylabel(unit)
            for c in range(ncols):
                axes[r, c].grid(True, color="#dddddd", linewidth=0.6)
        for c in range(ncols):
            axes[-1, c].set_xlabel("time (s)")
        if len(motions) > 1:
            axes[0, ncols - 1].legend(loc="upper right", frameon=False)
        return _save(fig, out, fmt, dpi)


def plot_contacts(motions: Sequence[Motion], labels: Sequence[str] | None = None, *,
                  contacts: Sequence[Mapping[str, ArrayLike]],
                  out: str | os.PathLike | None = None, fmt: str | None = None,
                  dpi: float = 100) -> bytes:
    """A timeline of foot contacts: one bar row per foot joint and motion.

    ``contacts`` gives per motion a mapping ``joint name -> (T,) bool`` of the frames
    each joint is planted; the caller detects them (e.g. with
    :func:`mocapcli.ops.contacts.detect`), this only draws.
    """
    motions = list(motions)
    if not motions:
        raise MotionError("nothing to plot: give at least one motion")
    labels = _labels(motions, labels)
    if len(contacts) != len(motions):
        raise MotionError(f"{len(contacts)} contact sets for {len(motions)} motions")
    rows = [(k, name, np.asarray(mask, dtype=bool))
            for k, masks in enumerate(contacts) for name, mask in masks.items()]
    if not rows:
        raise MotionError("no foot joints found to show contacts for (names with foot, "
                          "ankle or toe)")
    fmt = _format(out, fmt)
    with _figure(10, 0.9 + 0.32 * len(rows)) as fig:
        ax = fig.subplots()
        ticks, names = [], []
        for r, (k, name, mask) in enumerate(rows):
            m = motions[k]
            y = len(rows) - 1 - r
            edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.view(np.int8), [0]])))
            spans = [(a * m.frame_time, (b - a) * m.frame_time)
                     for a, b in zip(edges[::2], edges[1::2], strict=True)]
            ax.broken_barh(spans, (y - 0.38, 0.76), facecolors=PALETTE[k % len(PALETTE)])
            ticks.append(y)
            names.append(f"{labels[k]}: {name}" if len(motions) > 1 else name)
        ax.set_yticks(ticks, names)
        ax.set_ylim(-0.6, len(rows) - 0.4)
        ax.set_xlim(0, max(max(m.duration for m in motions), 1e-9))
        ax.set_xlabel("time (s)")
        ax.set_title("foot contacts", loc="left")
        ax.grid(True, axis="x", color="#dddddd", linewidth=0.6)
        return _save(fig, out, fmt, dpi)


def plot_trajectory(motions: Sequence[Motion], labels: Sequence[str] | None = None, *,
                    units: str | float = "auto", up: str = "auto",
                    out: str | os.PathLike | None = None, fmt: str | None = None,
                    dpi: float = 100) -> bytes:
    """Top-down path of each motion's body root on the ground, in metres.

    A circle marks the start, a triangle the end; short arrows show the facing
    direction (from the hips) once a second when the skeleton has left/right hips.
    Ground axes: X to the right and Z down the page for Y-up clips (as seen from above),
    after Z-up clips are turned upright.
    """
    motions = list(motions)
    if not motions:
        raise MotionError("nothing to plot: give at least one motion")
    labels = _labels(motions, labels)
    fmt = _format(out, fmt)
    with _figure(7, 6) as fig:
        ax = fig.subplots()
        for k, (m, lab) in enumerate(zip(motions, labels, strict=True)):
            color = PALETTE[k % len(PALETTE)]
            pos = display_positions(m, resolve_units(m, units, up))
            root = pos[:, m.skeleton.body_root]
            ax.plot(root[:, 0], root[:, 2], color=color, linewidth=1.4, label=lab)
            ax.plot(root[:1, 0], root[:1, 2], "o", color=color, markersize=6)
            ax.plot(root[-1:, 0], root[-1:, 2], "^", color=color, markersize=7)
            try:
                fwd = facing(pos, m.skeleton, "y")
            except MotionError:
                continue
            step = max(1, int(round(1.0 / m.frame_time)))
            sel = slice(0, m.n_frames, step)
            ax.quiver(root[sel, 0], root[sel, 2], fwd[sel, 0], fwd[sel, 2], color=color,
                      angles="xy", scale_units="xy", scale=5.0, width=0.0035,
                      headwidth=4.0, headlength=4.5, headaxislength=4.0)
        ax.set_aspect("equal", adjustable="datalim")
        ax.invert_yaxis()
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_title("root trajectory, top view", loc="left")
        ax.grid(True, color="#dddddd", linewidth=0.6)
        if len(motions) > 1:
            ax.legend(frameon=False)
        return _save(fig, out, fmt, dpi)


def plot_dtw(cost: ArrayLike, path: ArrayLike, out: str | os.PathLike | None = None, *,
             labels: tuple[str, str] = ("reference", "motion"), title: str | None = None,
             fmt: str | None = None, dpi: float = 100) -> bytes:
    """The DTW cost matrix with the warping path drawn over it.

    Parameters
    ----------
    cost : (N, M) ndarray
        Local (or accumulated) cost between reference frame i (rows) and motion frame j
        (columns). Non-finite cells (outside a band) are left blank.
    path : (K, 2) int array
        The warping path as (reference frame, motion frame) pairs.
    out : path, optional
        Output file (.png, .svg or .pdf); without it only the bytes are returned.
    labels : (str, str)
        Axis names for the reference and the motion.

    Returns
    -------
    bytes
        The file written.
    """
    cost = np.asarray(cost, dtype=np.float64)
    path = np.asarray(path)
    if cost.ndim != 2 or cost.size == 0:
        raise MotionError(f"DTW cost must be a non-empty 2-D matrix, got shape {cost.shape}")
    if path.ndim != 2 or path.shape[1] != 2:
        raise MotionError(f"DTW path must have shape (K, 2), got {path.shape}")
    if path.size and (path.min() < 0 or np.any(path.max(axis=0) >= cost.shape)):
        raise MotionError(f"DTW path leaves the {cost.shape[0]}x{cost.shape[1]} cost matrix")
    fmt = _format(out, fmt)
    n, m = cost.shape
    aspect = min(max(m / n, 0.5), 2.0)
    with _figure(5.0 * aspect + 1.6, 5.0) as fig:
        ax = fig.subplots()
        shown = np.ma.masked_invalid(cost)
        im = ax.imshow(shown, origin="lower", cmap="viridis", aspect="auto",
                       interpolation="nearest", extent=(-0.5, m - 0.5, -0.5, n - 0.5))
        ax.plot(path[:, 1], path[:, 0], color="#ff3b30", linewidth=1.5, label="warping path")
        ax.set_xlabel(f"{labels[1]} frame")
        ax.set_ylabel(f"{labels[0]} frame")
        ax.set_title(title or "DTW cost and path", loc="left")
        fig.colorbar(im, ax=ax, label="cost", shrink=0.9)
        ax.legend(loc="upper left", frameon=False, labelcolor="white")
        return _save(fig, out, fmt, dpi)


@dataclass(frozen=True)
class DynamicsCurves:
    """What :func:`plot_dynamics` draws, as plain arrays (the caller runs the inverse
    dynamics, :func:`mocapcli.ops.dynamics.inverse_dynamics`; viz only draws).

    Attributes
    ----------
    times : (T,) ndarray
        Seconds.
    torques : mapping of str to (T, 3) ndarray
        Joint name -> torque in the joint's own frame, N m (one panel each, in order).
    ground_force : (T, 3) ndarray
        Total ground reaction force, N, world axes.
    foot_force : mapping of str to (T, 3) ndarray
        Foot name -> its share of the ground reaction force, N, world axes.
    cop : (T, 3) ndarray
        Centre of pressure, m, world axes; NaN where no foot bears.
    power : (T,) ndarray
        Total joint power, W.
    joint_power : mapping of str to (T,) ndarray
        Joint name -> its power, W (drawn beside the total).
    weight : float
        Body weight, N (forces are drawn in body weights).
    up : int
        Index of the up axis; the other two are the ground axes.
    title : str
        Figure title (the clip's name).
    """

    times: NDArray[np.float64]
    torques: Mapping[str, NDArray[np.float64]]
    ground_force: NDArray[np.float64]
    foot_force: Mapping[str, NDArray[np.float64]]
    cop: NDArray[np.float64]
    power: NDArray[np.float64]
    joint_power: Mapping[str, NDArray[np.float64]]
    weight: float
    up: int
    title: str = ""


#: Colour of the whole-body curves (total force, total power): black, so the feet's
#: and joints' shares keep the palette's colours.
_TOTAL_COLOUR = "#000000"


def _check_dynamics(curves: DynamicsCurves) -> int:
    """The frame count, after checking every array's shape against it."""
    T = len(curves.times)
    if T < 2:
        raise MotionError(f"a dynamics plot needs at least 2 frames, got {T}")
    if not (np.isfinite(curves.weight) and curves.weight > 0):
        raise MotionError(f"body weight must be positive, got {curves.weight}")
    if curves.up not in (0, 1, 2):
        raise MotionError(f"up axis index must be 0, 1 or 2, got {curves.up}")
    shaped = [("ground force", curves.ground_force, (T, 3)), ("centre of pressure",
              curves.cop, (T, 3)), ("power", curves.power, (T,))]
    shaped += [(f"torque of {k}", v, (T, 3)) for k, v in curves.torques.items()]
    shaped += [(f"force of {k}", v, (T, 3)) for k, v in curves.foot_force.items()]
    shaped += [(f"power of {k}", v, (T,)) for k, v in curves.joint_power.items()]
    for what, value, shape in shaped:
        if np.shape(value) != shape:
            raise MotionError(f"{what}: expected shape {shape}, got {np.shape(value)}")
    return T


def plot_dynamics(curves: DynamicsCurves, *, out: str | os.PathLike | None = None,
                  fmt: str | None = None, dpi: float = 100) -> bytes:
    """Inverse dynamics of one clip: joint torques, ground reaction, centre of pressure
    and joint power against time.

    Panels, two to a row: one per joint in ``curves.torques`` (its three components in
    the joint's own frame, N m); the vertical ground reaction (total in black, each
    foot's share in its colour) and the horizontal one (the two ground axes), both in
    body weights; the centre of pressure along the two ground axes (m; gaps in flight);
    the total joint power and the chosen joints' powers (W).

    Parameters
    ----------
    curves : DynamicsCurves
    out : path, optional
        Output file (.png, .svg or .pdf); without it nothing is written and ``fmt`` is
        required.

    Returns
    -------
    bytes
        The file written.
    """
    _check_dynamics(curves)
    fmt = _format(out, fmt)
    t = np.asarray(curves.times, dtype=np.float64)
    ground = [a for a in range(3) if a != curves.up]
    n_panels = len(curves.torques) + 4
    ncols = 2
    nrows = -(-n_panels // ncols)
    with _figure(11, 2.2 * nrows + 0.8) as fig:
        axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True).ravel()
        panels = iter(axes)
        for name, torque in curves.torques.items():
            ax = next(panels)
            for c in range(3):
                ax.plot(t, np.asarray(torque)[:, c], color=PALETTE[c],
                        linestyle=_COMPONENT_STYLES[c], linewidth=1.1, label=AXIS_NAMES[c])
            ax.set_title(f"{name} torque (own frame)", loc="left")
            ax.set_ylabel("N m")
            ax.legend(loc="upper right", frameon=False, ncols=3)
        bw = float(curves.weight)
        ax = next(panels)
        ax.plot(t, np.asarray(curves.ground_force)[:, curves.up] / bw, color=_TOTAL_COLOUR,
                linewidth=1.4, label="total")
        for k, (name, force) in enumerate(curves.foot_force.items()):
            ax.plot(t, np.asarray(force)[:, curves.up] / bw, color=PALETTE[k % len(PALETTE)],
                    linewidth=1.1, linestyle="--", label=name)
        ax.set_title(f"vertical ground reaction ({AXIS_NAMES[curves.up]})", loc="left")
        ax.set_ylabel("body weights")
        ax.legend(loc="upper right", frameon=False, ncols=3)
        ax = next(panels)
        for k, a in enumerate(ground):
            ax.plot(t, np.asarray(curves.ground_force)[:, a] / bw, color=PALETTE[k],
                    linestyle=_COMPONENT_STYLES[k], linewidth=1.1, label=AXIS_NAMES[a])
        ax.set_title("horizontal ground reaction", loc="left")
        ax.set_ylabel("body weights")
        ax.legend(loc="upper right", frameon=False)
        ax = next(panels)
        for k, a in enumerate(ground):
            # NaN in flight: matplotlib leaves the gap
            ax.plot(t, np.asarray(curves.cop)[:, a], color=PALETTE[k],
                    linestyle=_COMPONENT_STYLES[k], linewidth=1.1, label=AXIS_NAMES[a])
        ax.set_title("centre of pressure", loc="left")
        ax.set_ylabel("m")
        ax.legend(loc="upper right", frameon=False)
        ax = next(panels)
        ax.plot(t, np.asarray(curves.power), color=_TOTAL_COLOUR, linewidth=1.4,
                label="all joints")
        for k, (name, p) in enumerate(curves.joint_power.items()):
            ax.plot(t, np.asarray(p), color=PALETTE[k % len(PALETTE)], linewidth=1.0,
                    label=name)
        ax.axhline(0.0, color="#999999", linewidth=0.6)
        ax.set_title("joint power (positive: the muscles do work)", loc="left")
        ax.set_ylabel("W")
        ax.legend(loc="upper right", frameon=False, fontsize=7, ncols=4)
        for ax in axes:
            ax.grid(True, color="#dddddd", linewidth=0.6)
        for ax in panels:  # an odd panel count leaves one empty
            ax.set_visible(False)
        for ax in [ax for ax in axes if ax.get_visible()][-ncols:]:
            # the lowest panel of each column (above an empty one, too) shows the time
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel("time (s)")
        if curves.title:
            fig.suptitle(curves.title, x=0.01, ha="left")
        return _save(fig, out, fmt, dpi)
