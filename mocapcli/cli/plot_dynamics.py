"""``plot dynamics``: the inverse dynamics of a clip drawn to an image.

The ``plot`` group (:mod:`mocapcli.cli.view`) adds this command as ``dynamics``. It runs
the ``dynamics`` operation (:func:`mocapcli.ops.dynamics.inverse_dynamics`, with the
same options, made from its declaration) and hands the torques, ground reaction,
centre of pressure and joint powers to :func:`mocapcli.viz.plot.plot_dynamics`, which
only draws.
"""

from __future__ import annotations

from collections.abc import Sequence

import click
import numpy as np

from mocapcli.cli.common import check_outputs, nonroot_option
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.core.rig import Rig
from mocapcli.errors import MotionError
from mocapcli.ops.dynamics import DynamicsResult
from mocapcli.ops.registry import operation

__all__ = ["COMMAND", "dynamics_curves", "default_joints", "LEG_ROLES"]

DYNAMICS = operation("dynamics")
#: Joints drawn without ``--joint``: hip, knee and ankle of each leg (the rig's roles),
#: the joints that carry walking and running.
LEG_ROLES = tuple(f"{side}{part}" for side in ("Left", "Right")
                  for part in ("UpperLeg", "LowerLeg", "Foot"))
#: Most ``--joint`` panels: beyond this the figure grows past what a page shows.
MAX_JOINTS = 12


def default_joints(result: DynamicsResult) -> list[int]:
    """The legs' joints (:data:`LEG_ROLES`) that have a torque column; failing that
    (no legs found by the rig), the joints with the largest peak torque."""
    rig = Rig.from_skeleton(result.motion.skeleton)
    with_torque = set(result.joints)
    found = [rig.roles[r] for r in LEG_ROLES if rig.roles.get(r) in with_torque]
    if found:
        return found
    peak = {j: float(np.linalg.norm(result.torque[:, j], axis=1).max()) for j in result.joints}
    return sorted(peak, key=lambda j: -peak[j])[:len(LEG_ROLES)]


def dynamics_curves(result: DynamicsResult, joints: Sequence[str] = (), title: str = ""):
    """The :class:`~mocapcli.viz.plot.DynamicsCurves` of an inverse-dynamics result for
    the named joints (default: :func:`default_joints`)."""
    from mocapcli.viz.plot import DynamicsCurves  # noqa: PLC0415

    sk = result.motion.skeleton
    with_torque = set(result.joints)
    index = []
    for name in joints:
        j = sk.joint_index(name)
        if j not in with_torque:
            raise MotionError(f"--joint {name}: no torque there (the root and End Sites "
                              "have none)")
        index.append(j)
    index = index or default_joints(result)
    names = [sk.names[j] for j in index]
    ground = result.ground
    return DynamicsCurves(
        times=result.motion.times,
        torques={n: result.torque[:, j] for n, j in zip(names, index, strict=True)},
        ground_force=ground.force,
        foot_force={f: ground.foot_force[:, k] for k, f in enumerate(result.feet)},
        cop=ground.cop, power=result.power.sum(axis=1),
        joint_power={n: result.power[:, j] for n, j in zip(names, index, strict=True)},
        weight=result.weight, up=result.units.up_index, title=title)


@click.command("dynamics")
@operation_options(DYNAMICS)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Image to write: .png, .svg or .pdf.")
@click.option("--joint", "joints", multiple=True, metavar="NAME",
              help="Joint whose torque and power to draw (repeatable) [default: hip, knee "
                   "and ankle of each leg].")
@click.option("--dpi", type=click.FloatRange(min=10, max=1200), default=100,
              show_default=True, help="Resolution of PNG output.")
@nonroot_option
def dynamics(output, joints, dpi, nonroot_positions, **params):
    """Inverse dynamics of IN drawn against time: joint torques (each joint's own frame),
    the vertical and horizontal ground reaction (total and per foot, in body weights),
    the centre of pressure, and joint power (all joints and the chosen ones).

    The same computation and options as `mocapcli dynamics` (docs/dynamics.md).

    \b
    Example:
      mocapcli plot dynamics walk.bvh -o walk_dynamics.png
      mocapcli plot dynamics run.bvh --joint LeftUpLeg --joint LeftLeg --mass 75 -o run.svg
    """
    from mocapcli.viz.plot import format_for, plot_dynamics, require_matplotlib  # noqa: PLC0415

    check_outputs(output)
    format_for(output)
    require_matplotlib()
    if len(joints) > MAX_JOINTS:
        raise click.UsageError(f"--joint given {len(joints)} times; at most {MAX_JOINTS}")
    kwargs = collect_kwargs(DYNAMICS, params, nonroot_positions=nonroot_positions,
                            min_frames=4)
    result = run_operation(DYNAMICS, kwargs, label="inverse dynamics")
    curves = dynamics_curves(result.raw, joints, title=str(params["motion"]))
    plot_dynamics(curves, out=output, dpi=dpi)


COMMAND = dynamics
