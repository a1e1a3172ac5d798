"""Skeleton editing: each edit its own operation, and ``skeleton``, which applies the
selected ones in one fixed order.

(The package is ``skeleton_edit``, not ``skeleton``: :mod:`mocapcli.core.skeleton` is
the :class:`~mocapcli.core.skeleton.Skeleton` type these edits rebuild, and
:mod:`mocapcli.core.rig` the humanoid roles a T-pose is built from, so neither name
was free for the edits.)

The edits, each a registered operation with its own command and pipeline step:

* ``remove-joints`` / ``keep-joints`` (:mod:`.remove`): fewer joints, each removed one
  collapsed into its parent so that every kept joint's world position is unchanged;
* ``reroot`` (:mod:`.reroot`): another root, where that is well defined;
* ``rest-pose`` (:mod:`.restpose`): a T-pose, a frame or another file's rest pose,
  the animation unchanged (and the bone roll made the world's);
* ``rename-joints`` (:mod:`.rename`);
* ``add-end-sites`` (:mod:`.endsites`);
* ``unify`` (:mod:`.unify`): onto a reference clip's skeleton and frame time.

``skeleton`` is one more operation, made from their declarations by the table
:data:`STAGES` with the mechanism ``clean`` uses (:mod:`mocapcli.ops.compose`): an
edit with a selector becomes the option named after it (``--remove``, ``--keep-only``,
``--reroot``, ``--rest-pose``, ``--rename``, ``--like``), one without a flag
(``--add-end-sites``), and its other options come along prefixed
(``--add-end-sites-length``, ``--rest-pose-like``, ``--like-contacts``).

The order is fixed, whatever order the options were given in: joints are removed
first (``--remove``, then ``--keep-only``), then the root is changed, then the rest
pose (so a T-pose is built on the final tree and a removed joint's turn is not part of
it), then joints are renamed (every edit before names joints as the input file does;
the T-pose finds the body by the input's names), then End Sites are added (named after
the final names), and the clip is put on a reference skeleton last (``--like``: the
reference is taken as it is; ``mocapcli skeleton --unify`` applies the other edits to
the reference first).
"""

from __future__ import annotations

from typing import Any

from mocapcli.core.motion import Motion
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.compose import Stage, composed_params, run_stages, sign
from mocapcli.ops.params import Operation, Param, motion_param, units_param, up_param

__all__ = ["STAGES", "SHARED_PARAMS", "skeleton", "skeleton_params", "OPERATIONS"]

#: Parameters every edit that declares them shares in ``skeleton``: one value each.
SHARED_PARAMS = ("units", "up")

#: The edits of ``skeleton``, in the order they run.
STAGES = (
    Stage("remove-joints", select="joints", name="remove"),
    Stage("keep-joints", select="joints", name="keep-only"),
    Stage("reroot", select="joint"),
    Stage("rest-pose", select="pose"),
    Stage("rename-joints", select="names", name="rename"),
    Stage("add-end-sites"),
    Stage("unify", select="like", name="like"),
)


def skeleton_params() -> tuple[Param, ...]:
    """skeleton's declaration: the motion, every edit's parameters, the shared ones."""
    return composed_params("skeleton", STAGES, [motion_param()],
                           [units_param(), up_param()], references=True)


def skeleton(motion: Motion, **options: Any) -> Filtered:
    """Apply the selected skeleton edits in the fixed order of :data:`STAGES`.

    Parameters
    ----------
    motion : Motion
    **options
        ``skeleton``'s parameters (:func:`skeleton_params`): each edit's selector (a
        typed value, or True for a flag) and its prefixed options; ``units`` and ``up``.

    Returns
    -------
    Filtered
        The edited motion; the report lists the edits that ran, in order, with each
        one's own report.

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit import skeleton
    >>> from mocapcli.samples import walk
    >>> out = skeleton(walk(), rename={"Hips": "pelvis"}, remove=["Spine"], rest_pose="tpose")
    >>> out.report["order"]
    ['remove-joints', 'rest-pose', 'rename-joints']
    >>> out.motion.skeleton.names[:3]
    ('pelvis', 'Chest', 'Neck')
    """
    motion, order, reports = run_stages("skeleton", STAGES, motion, options,
                                        skeleton_params(), SHARED_PARAMS)
    return Filtered(motion, {"order": order,
                             "edits": [{"edit": name, **report}
                                       for name, report in zip(order, reports, strict=True)],
                             "joints": motion.n_joints, "frames": motion.n_frames})


_SKELETON_PARAMS = skeleton_params()
sign(skeleton, _SKELETON_PARAMS, Filtered)

OPERATIONS = (
    Operation("skeleton", skeleton, _SKELETON_PARAMS,
              "Edit the skeleton with the selected edits, always in this order: "
              f"{', '.join(s.op for s in STAGES)} (each is also its own command and step); "
              "world positions of kept joints do not change.",
              example="mocapcli skeleton 12_01.bvh -o edited.bvh --remove LHipJoint "
                      "--remove RHipJoint --rest-pose tpose\n"
                      "mocapcli skeleton --unify clips/ -o unified/ --like 12_01.bvh"),
)
