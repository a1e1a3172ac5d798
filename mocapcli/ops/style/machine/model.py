"""The stylistic HMM of a style machine, as plain data.

After M. Brand and A. Hertzmann, "Style machines", SIGGRAPH 2000. A style machine is a
family of HMMs that share one state structure (which states follow which) while each
state's output distribution moves with a style vector ``v``:

    p(x_t | s_t = k, v) = N(x_t; M_k v + mu_k0, diag(sigma_k^2))

``x_t`` is a frame's output: its pose in a PCA space of the pose features and that
pose's velocity, ``[z_t, dz_t/dt]``. The means are linear in the style; the variances
and the transitions are shared by every style. A style vector is a weight per learned
style (a training clip of style ``s`` has the one-hot vector ``e_s``), so
``mu_k(e_s)`` is state ``k``'s mean in style ``s`` and a mixture of styles moves it
linearly between them.

The topology is a ring: state ``k`` stays or moves on to ``k + 1`` (mod ``K``). A
locomotion cycle goes round it once. How long a style dwells in each state is the
other thing that distinguishes styles (a tired walk is slower): the expected dwell of
state ``k`` (frames) is linear in ``v`` too, ``d_k(v) = D_k . v + d_k0``, fitted from
each training clip's expected occupancy and exits (:mod:`.learn`).

Everything here is arrays and pure functions of them; :mod:`mocapcli.io.stylemachine`
writes and reads them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError

__all__ = ["StyleMachine", "ring_mask", "parse_style_vector", "StyleVectorError",
           "MIN_DWELL"]

Array = NDArray[np.float64]
#: The shortest dwell (frames) a state may be given at synthesis: a state is visited at
#: least once per cycle.
MIN_DWELL = 1.0


class StyleVectorError(MotionError):
    """A style vector that does not fit the model (wrong length, unknown style name)."""


def ring_mask(K: int) -> NDArray[np.bool_]:
    """(K, K) allowed transitions of the ring: stay, or go on to the next state."""
    mask = np.eye(K, dtype=bool)
    mask[np.arange(K), (np.arange(K) + 1) % K] = True
    return mask


@dataclass(frozen=True, eq=False)
class StyleMachine:
    """A learned style machine.

    Attributes
    ----------
    style_names : tuple of str
        The learned styles (``S``); a style vector has one weight per name.
    log_start : (K,) array
        Log initial state probabilities.
    transitions : (K, K) array
        Shared transition probabilities (zero off the ring).
    mean_base : (K, D) array
        ``mu_k0``.
    mean_style : (K, D, S) array
        ``M_k``.
    variances : (K, D) array
        Shared diagonal output variances.
    dwell_base : (K,) array
        ``d_k0`` (frames).
    dwell_style : (K, S) array
        ``D_k`` (frames per unit weight).
    pca_mean : (F,) array
        Mean of the scaled feature vectors.
    pca_components : (P, F) array
        Orthonormal rows: a pose's PCA coordinates are ``(f - pca_mean) @
        pca_components.T``. A frame's coordinates ``z`` are those and ``R`` root-motion
        numbers (heading-frame velocity and turning rate): ``D = 2 (P + R)``.
    frame_time : float
        Seconds per frame of the training clips.
    template : Motion
        One frame on the training skeleton (the first clip's first frame): what a
        synthesized pose is built on (joints that are not features keep its rotations).
    arrays : dict
        What the features need to turn ``f`` back into a motion (the pose layout, the
        root feature scales, the skeleton): opaque here, used by :mod:`.synth`.
    info : dict
        JSON-able provenance: the clips, their styles and hashes, the parameters, the
        learning curve.
    """

    style_names: tuple[str, ...]
    log_start: Array
    transitions: Array
    mean_base: Array
    mean_style: Array
    variances: Array
    dwell_base: Array
    dwell_style: Array
    pca_mean: Array
    pca_components: Array
    frame_time: float
    template: Motion
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        K, D, S = self.mean_style.shape
        P, F = self.pca_components.shape
        shapes = {"log_start": (K,), "transitions": (K, K), "mean_base": (K, D),
                  "variances": (K, D), "dwell_base": (K,), "dwell_style": (K, S),
                  "pca_mean": (F,)}
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise MotionError(f"style machine: {name} has shape "
                                  f"{np.shape(getattr(self, name))}, expected {shape}")
        if len(self.style_names) != S or D % 2 or D < 2 * P:
            raise MotionError("style machine: style names or output size do not match")

    @property
    def n_states(self) -> int:
        return self.mean_base.shape[0]

    @property
    def n_styles(self) -> int:
        return len(self.style_names)

    @property
    def coordinate_dim(self) -> int:
        """``P + R``: a frame's coordinates (outputs are twice that: with velocities)."""
        return self.mean_base.shape[1] // 2

    def means(self, v: Array) -> Array:
        """(K, D) output means at style vector ``v`` (S,)."""
        return self.mean_base + self.mean_style @ np.asarray(v, dtype=np.float64)

    def dwell(self, v: Array) -> Array:
        """(K,) expected dwell (frames) of each state at style ``v``, at least
        :data:`MIN_DWELL`."""
        return np.maximum(self.dwell_base + self.dwell_style @ np.asarray(v, dtype=np.float64),
                          MIN_DWELL)

    def style_vector(self, text: str | Sequence[float] | dict) -> Array:
        """A style vector from what a user gives: ``0.5,0.5,0`` (one weight per style,
        in :attr:`style_names` order), ``normal:0.5,tired:0.5`` (unnamed styles weigh
        0), a sequence of numbers or a ``{name: weight}`` mapping."""
        return parse_style_vector(text, self.style_names)


def parse_style_vector(value: str | Sequence[float] | dict,
                       names: Sequence[str]) -> Array:
    """See :meth:`StyleMachine.style_vector`; :class:`StyleVectorError` when it does not
    fit ``names``.

    Examples
    --------
    >>> parse_style_vector("tired:0.25,normal:0.75", ("normal", "tired", "happy")).tolist()
    [0.75, 0.25, 0.0]
    """
    S = len(names)
    known = ", ".join(names)
    weights_given: Sequence[Any] = ()
    pairs: list[tuple[str, Any]]
    if isinstance(value, dict):
        pairs = [(str(k), v) for k, v in value.items()]
    elif isinstance(value, str):
        items = [w.strip() for w in value.split(",") if w.strip()]
        if not items:
            raise StyleVectorError(f"style vector: empty; give {S} weights ({known}) or "
                                   "NAME:WEIGHT pairs")
        if all(":" in w for w in items):
            pairs = [(w.split(":", 1)[0], w.split(":", 1)[1]) for w in items]
        elif any(":" in w for w in items):
            raise StyleVectorError("style vector: give either weights or NAME:WEIGHT pairs, "
                                   "not both")
        else:
            pairs = []
            weights_given = items
    else:
        pairs = []
        weights_given = value
    if pairs:
        v = np.zeros(S)
        for name, w in pairs:
            name = name.strip()
            if name not in names:
                raise StyleVectorError(f"style vector: unknown style {name!r}; the model's "
                                       f"styles: {known}")
            v[list(names).index(name)] = _weight(w)
        return v
    weights = [_weight(w) for w in weights_given]
    if len(weights) != S:
        raise StyleVectorError(f"style vector has {len(weights)} weights but the model has "
                               f"{S} styles ({known})")
    return np.asarray(weights, dtype=np.float64)


def _weight(w: Any) -> float:
    try:
        x = float(w.strip() if isinstance(w, str) else w)
    except (TypeError, ValueError):
        raise StyleVectorError(f"style vector: {w!r} is not a number") from None
    if not np.isfinite(x):
        raise StyleVectorError(f"style vector: {w!r} is not a finite number")
    return x
