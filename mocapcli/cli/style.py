"""``style``: learned pose styles (``style learn``, ``style info``) and ``style-ik``.

``style learn`` fits a pose model (SGPLVM, PCA or a mixture of Gaussians) to clips and
writes a style file (:mod:`mocapcli.io.stylefile`); ``style-ik`` poses keyed frames under
one or more styles (Grochow et al. 2004; :mod:`mocapcli.ops.style`). Style machines
(``style machine learn/synth``) live in :mod:`mocapcli.cli.style_machine` and are added
through :data:`SUBCOMMAND_MODULES`.
"""

from __future__ import annotations

import hashlib

import click

from mocapcli.cli.common import (
    check_outputs,
    echo_json,
    format_option,
    json_option,
    lazy_group,
    nonroot_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.errors import MocapError
from mocapcli.io import formats
from mocapcli.io.files import read_bytes
from mocapcli.ops.style.gmm import DEFAULT_COMPONENTS
from mocapcli.ops.style.learn import MODELS, learn_style
from mocapcli.ops.style.sgplvm import DEFAULT_ACTIVE, DEFAULT_LATENT_DIM, DEFAULT_LEARN_ITERATIONS
from mocapcli.ops.style.styleik import OPERATIONS as STYLE_IK_OPERATIONS
from mocapcli.pipeline.styles import read_learned_style, write_learned_style

__all__ = ["COMMANDS", "SUBCOMMAND_MODULES", "style", "style_ik", "parse_style_option"]

STYLE_IK = STYLE_IK_OPERATIONS[0]

#: Subcommands of ``style`` defined in other modules of this package: name -> module,
#: whose ``COMMAND`` is the click command (or group). Style machines go here:
#: ``"machine": "style_machine"`` (mocapcli/cli/style_machine.py, ``COMMAND = machine``).
SUBCOMMAND_MODULES: dict[str, str] = {"machine": "style_machine"}



@click.group("style", cls=lazy_group(SUBCOMMAND_MODULES))
def style():
    """Learned pose styles: learn one from clips, inspect a style file.

    A style is a probability distribution over poses learned from example clips
    (Grochow, Martin, Hertzmann & Popovic 2004); `mocapcli style-ik` poses a clip's keyed
    frames with it.

    \b
    Example:
      mocapcli style learn walk.bvh -o walk_style.npz
      mocapcli style info walk_style.npz
      mocapcli style-ik walk.bvh --style walk_style.npz --key 'Hand_R@40:move=0,30,0' -o out.bvh
    """


@style.command("learn")
@click.argument("clips", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The style file to write (.npz).")
@click.option("--model", type=click.Choice(MODELS), default="sgplvm", show_default=True,
              help="Pose model: scaled GPLVM, probabilistic PCA or a mixture of Gaussians.")
@click.option("--latent-dim", type=click.IntRange(min=1), default=DEFAULT_LATENT_DIM,
              show_default=True, help="Latent dimension (sgplvm, pca); below the feature "
              "dimension.")
@click.option("--active", type=click.IntRange(min=1), default=DEFAULT_ACTIVE, show_default=True,
              help="Largest SGPLVM active set (frames chosen greedily).")
@click.option("--components", type=click.IntRange(min=1), default=DEFAULT_COMPONENTS,
              show_default=True, help="Mixture components (gmm).")
@click.option("--iterations", type=click.IntRange(min=1), default=DEFAULT_LEARN_ITERATIONS,
              show_default=True, help="SGPLVM L-BFGS iterations.")
@click.option("--rotation", type=click.Choice(("expmap", "6d")), default="expmap",
              show_default=True, help="Joint rotation features.")
@click.option("--up", type=click.Choice(("y", "z")), default="y", show_default=True,
              help="Up axis of the clips.")
@json_option
@nonroot_option
def learn(clips, output, model, latent_dim, active, components, iterations, rotation, up,
          as_json, nonroot_positions):
    """Learn a pose style from CLIPS (any motion format, one skeleton) and write it to a .npz file.

    \b
    Example:
      mocapcli style learn walk.bvh -o walk_style.npz
      mocapcli style learn walk.bvh -o walk_pca.npz --model pca --latent-dim 3
    """
    check_outputs(output)
    if not output.lower().endswith(".npz"):
        raise MocapError("a style is written as .npz", path=output)
    motions, sources = [], []
    for f in clips:
        data = read_bytes(f)
        # Any readable format, as every command reads its clips.
        m = formats.parse_motion(data, f, options=formats.ReadOptions(
            nonroot_positions=nonroot_positions), path=f)
        motions.append(m)
        sources.append({"path": f, "sha256": hashlib.sha256(data).hexdigest(),
                        "frames": m.n_frames})
    try:
        learned = learn_style(motions, model=model, latent_dim=latent_dim, active=active,
                              components=components, iterations=iterations, rotation=rotation,
                              up=up, sources=sources)
    except MocapError as err:
        raise err.located(clips[0] if len(clips) == 1 else None) from None
    write_learned_style(output, learned)
    h = learned.header
    if as_json:
        echo_json({"output": output, **h})
        return
    click.echo(f"style: {model}, {h['frames']} frames, {h['feature_dim']} features -> {output}",
               err=True)


@style.command("info")
@click.argument("style_file", metavar="STYLE", type=click.Path(dir_okay=False))
@json_option
def info(style_file, as_json):
    """Print a style file's model, skeleton, feature layout, hyperparameters, sources and
    learning curve.

    \b
    Example:
      mocapcli style info walk_style.npz
    """
    h = read_learned_style(style_file).header
    if as_json:
        echo_json({"style": style_file, **h})
        return
    hp = h["hyperparameters"]
    lay = h["layout"]
    params = ", ".join(f"{k}={v}" for k, v in hp.items() if k != "model")
    lines = [f"model: {h['model']}  ({params})",
             f"skeleton: {h['skeleton']['joints']} joints, root {h['skeleton']['root']}",
             f"features: {h['feature_dim']} ({lay['rotation']}, {len(lay['joints'])} joints, "
             f"velocities {'on' if lay['velocities'] else 'off'}, up {lay['up']})",
             f"trained on: {h['frames']} frames"]
    for s in h["sources"]:
        lines.append(f"  {s['path']}  {s['frames']} frames  sha256 {s['sha256'][:16]}")
    curve = h.get("learning_curve") or []
    if curve:
        marks = sorted({0, len(curve) // 4, len(curve) // 2, 3 * len(curve) // 4, len(curve) - 1})
        lines.append("learning curve: " + "  ".join(f"{i + 1}:{curve[i]:.4g}" for i in marks))
    click.echo("\n".join(lines))


def parse_style_option(text: str) -> tuple[str, float]:
    """``PATH[:WEIGHT]`` -> (path, weight); a trailing ``:number`` is the weight."""
    path, sep, tail = text.rpartition(":")
    if sep:
        try:
            weight = float(tail)
        except ValueError:
            return text, 1.0
        if not weight > 0:
            raise click.BadParameter(f"the weight of {path!r} must be positive, got {tail}",
                                     param_hint="--style")
        return path, weight
    return text, 1.0


@click.command("style-ik")
@operation_options(STYLE_IK)
@click.option("--style", "styles", multiple=True, required=True, metavar="STYLE.npz[:WEIGHT]",
              help="A learned style (mocapcli style learn); repeat with weights to "
                   "interpolate styles (the weighted sum of their L_IK).")
@output_option()
@json_option
@format_option
@precision_option
@nonroot_option
def style_ik(styles, output, as_json, fmt, precision, nonroot_positions, **params):
    """Pose keyed frames of a clip under learned styles (style-based IK).

    Every keyed frame meets its world-position keys (within --tolerance) in the pose the
    styles find most likely (Grochow et al. 2004: the SGPLVM's L_IK, or the PCA/GMM
    negative log-likelihood, minimized jointly over the pose and the latent point).
    Frames without keys are written as they are.

    \b
    Example:
      mocapcli style-ik walk.bvh --style walk_style.npz --key 'Hand_R@40:move=0,30,0' -o out.bvh
      mocapcli style-ik walk.bvh --style normal.npz:0.3 --style tired.npz:0.7 \\
          --keys path.yaml --warm-start previous -o out.bvh
    """
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    from mocapcli.ops.style.styleik import Style
    loaded = []
    for text in styles:
        path, weight = parse_style_option(text)
        learned = read_learned_style(path)
        loaded.append(Style(learned.model, learned.layout, weight, path))
    kwargs = collect_kwargs(STYLE_IK, params, nonroot_positions=nonroot_positions)
    motion = kwargs["motion"]
    for s in loaded:
        try:
            s.layout.check_skeleton(motion.skeleton, f"style {s.name}")
        except MocapError as err:
            raise err.located(params["motion"]) from None
    result = run_operation(STYLE_IK, {**kwargs, "styles": loaded})
    assert result.motion is not None
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    report = result.report
    if as_json:
        echo_json({"input": params["motion"], "output": output, **report})
        return
    click.echo(f"style-ik: posed {report['frames_posed']} frames; keys met within "
               f"{report['max_position_error_m'] * 1000:.3g} mm -> {output}", err=True)


COMMANDS = (style, style_ik)
