"""Learning a style from clips, and a learned style to and from named arrays.

``learn_style`` fits the feature layout (:mod:`.features`) and one of the models
(:mod:`.sgplvm`, :mod:`.pca`, :mod:`.gmm`) on the frames of the training clips and
records the provenance a style file carries (options, hyperparameters, sources,
learning curve).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError
from mocapcli.ops.style.features import ROTATION_KINDS, SCALINGS, FeatureLayout, fit_layout
from mocapcli.ops.style.gmm import DEFAULT_COMPONENTS, GMMModel, learn_gmm
from mocapcli.ops.style.pca import PCAModel, learn_pca
from mocapcli.ops.style.sgplvm import (
    DEFAULT_ACTIVE,
    DEFAULT_LATENT_DIM,
    DEFAULT_LEARN_ITERATIONS,
    MIN_FRAMES,
    SGPLVM,
    learn_sgplvm,
)
from mocapcli.ops.style.styleik import Style

__all__ = ["MODELS", "LearnedStyle", "learn_style", "style_from_arrays"]

#: The pose models ``style learn --model`` offers.
MODELS = ("sgplvm", "pca", "gmm")
_CLASSES: dict[str, Any] = {"sgplvm": SGPLVM, "pca": PCAModel, "gmm": GMMModel}


@dataclass(frozen=True, eq=False)
class LearnedStyle:
    """A model, its layout and the header of its file."""

    model: Any
    layout: FeatureLayout
    header: dict = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        return {**self.layout.to_arrays(), **self.model.to_arrays()}

    def style(self, weight: float = 1.0, name: str = "style") -> Style:
        return Style(self.model, self.layout, weight, name)


def learn_style(motions: Sequence[Motion], *, model: str = "sgplvm",
                latent_dim: int = DEFAULT_LATENT_DIM, active: int = DEFAULT_ACTIVE,
                components: int = DEFAULT_COMPONENTS,
                iterations: int = DEFAULT_LEARN_ITERATIONS, rotation: str = "expmap",
                scaling: str = "dimension", velocities: bool = False, up: str = "y",
                sources: Sequence[dict] = ()) -> LearnedStyle:
    """Learn a pose model from the frames of ``motions``.

    Parameters
    ----------
    motions : sequence of Motion
        Training clips on one skeleton.
    model : {"sgplvm", "pca", "gmm"}
    latent_dim : int
        Latent dimension (SGPLVM, PCA), below the feature dimension.
    active : int
        SGPLVM active-set size.
    components : int
        GMM components.
    iterations : int
        SGPLVM L-BFGS iterations.
    rotation, scaling, velocities, up
        Feature options (:func:`.features.fit_layout`).
    sources : sequence of dict
        Provenance of each clip (path, sha256), written to the header as given.

    Returns
    -------
    LearnedStyle
    """
    if model not in MODELS:
        raise MotionError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    if rotation not in ROTATION_KINDS or scaling not in SCALINGS:
        raise MotionError("unknown feature rotation or scaling")
    frames = sum(m.n_frames for m in motions)
    if frames < MIN_FRAMES:
        raise MotionError(f"too few frames to learn a style from: {frames} "
                          f"(at least {MIN_FRAMES})")
    layout = fit_layout(motions, up=up, rotation=rotation, velocities=velocities,
                        scaling=scaling)
    Y = np.concatenate([layout.encode(m) for m in motions])
    if model == "sgplvm":
        learned: Any = learn_sgplvm(Y, latent_dim=latent_dim, active=active,
                                    iterations=iterations)
    elif model == "pca":
        learned = learn_pca(Y, latent_dim=latent_dim)
    else:
        learned = learn_gmm(Y, components=components)
    header = {"model": model, "frames": int(frames), "feature_dim": layout.dim,
              "options": {"latent_dim": latent_dim, "active": active, "components": components,
                          "iterations": iterations, "rotation": rotation, "scaling": scaling,
                          "velocities": velocities, "up": up},
              "hyperparameters": {k: v for k, v in learned.describe().items()
                                  if k != "learning_curve"},
              "learning_curve": learned.describe().get("learning_curve", []),
              "skeleton": {"joints": len(layout.joint_names), "root": layout.joint_names[0],
                           "names": list(layout.joint_names)},
              "layout": layout.describe(),
              "sources": [dict(s) for s in sources]}
    return LearnedStyle(learned, layout, header)


def style_from_arrays(arrays, header: dict) -> LearnedStyle:
    """The learned style stored as ``arrays`` with ``header`` (a style file's fields)."""
    kind = header.get("model")
    if kind not in _CLASSES:
        raise MotionError(f"unknown style model {kind!r}")
    try:
        layout = FeatureLayout.from_arrays(arrays)
        model = _CLASSES[kind].from_arrays(arrays)
    except (KeyError, ValueError, TypeError) as err:
        raise MotionError(f"inconsistent style file: {err}") from None
    return LearnedStyle(model, layout, header)
