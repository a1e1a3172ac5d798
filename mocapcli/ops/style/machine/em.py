"""EM for the stylistic HMM with the styles as labels.

Brand and Hertzmann ("Style machines", SIGGRAPH 2000, sec. 4) learn the style
variables together with the model; here every training sequence's style vector ``v_c``
is given (one-hot over the style names), so EM (Baum-Welch) learns the rest:

* **E-step.** Forward-backward (:func:`.hmm.forward_backward`) on each sequence with its
  own means ``mu_k(v_c) = M_k v_c + mu_k0``: occupancies ``gamma_tk`` and expected
  transition counts ``xi_ij``.
* **M-step**, each the exact maximiser of the expected complete log-likelihood, so the
  likelihood never decreases (Dempster, Laird & Rubin 1977):

  - start and transition probabilities: normalised expected counts, on the fixed ring
    (:func:`.model.ring_mask`);
  - means: per state, the weighted least-squares fit of ``x_t`` on ``u_t = [v_c; 1]``,
    ``[M_k mu_k0] = (sum_t gamma_tk x_t u_t^T)(sum_t gamma_tk u_t u_t^T)^+``. One-hot
    styles with an intercept make the normal equations singular (the weights sum to 1);
    the pseudo-inverse picks the minimum-norm solution among the equally likely ones,
    which puts ``mu_k0`` at the average of the styles' means;
  - variances: the weighted mean squared residual, shared by all styles, floored at
    ``variance_floor`` (the constrained maximiser: each dimension's objective is
    unimodal in its variance).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.ops.style.machine.hmm import Posterior, forward_backward, gaussian_log_density
from mocapcli.ops.style.machine.model import ring_mask

__all__ = ["EMFit", "fit_em", "m_step_outputs", "DEFAULT_ITERATIONS", "DEFAULT_TOLERANCE"]

Array = NDArray[np.float64]
#: EM iterations at most.
DEFAULT_ITERATIONS = 30
#: EM stops when the log-likelihood per frame gains less than this (nats).
DEFAULT_TOLERANCE = 1e-4


@dataclass(frozen=True)
class EMFit:
    """The learned parameters and how learning went.

    ``curve`` is the log-likelihood (nats, all sequences) before each M-step, so it is
    the likelihood of the parameters of the previous iteration: non-decreasing.
    ``posteriors`` are those of the last E-step.
    """

    log_start: Array
    transitions: Array
    mean_base: Array
    mean_style: Array
    variances: Array
    curve: tuple[float, ...]
    posteriors: tuple[Posterior, ...]


def m_step_outputs(xs: Sequence[Array], styles: Array, gammas: Sequence[Array],
                   variance_floor: Array | float) -> tuple[Array, Array, Array]:
    """Means linear in the style and shared variances from occupancies.

    Parameters
    ----------
    xs : sequence of (T_c, D) arrays
    styles : (C, S) array
        Each sequence's style vector.
    gammas : sequence of (T_c, K) arrays
    variance_floor : float or (D,) array

    Returns
    -------
    mean_base : (K, D)
    mean_style : (K, D, S)
    variances : (K, D)
    """
    K = gammas[0].shape[1]
    D = xs[0].shape[1]
    S = styles.shape[1]
    G = np.zeros((K, S + 1, S + 1))
    R = np.zeros((K, D, S + 1))
    for x, v, g in zip(xs, styles, gammas):
        u = np.append(v, 1.0)
        occ = g.sum(axis=0)                       # (K,)
        G += occ[:, None, None] * np.outer(u, u)[None]
        R += (g.T @ x)[:, :, None] * u[None, None, :]
    W = np.einsum("kdu,kuv->kdv", R, np.linalg.pinv(G))
    mean_style, mean_base = W[:, :, :S], W[:, :, S]
    num = np.zeros((K, D))
    den = np.zeros(K)
    for x, v, g in zip(xs, styles, gammas):
        mu = mean_base + mean_style @ v          # (K, D)
        diff = x[:, None, :] - mu[None]
        num += np.einsum("tk,tkd->kd", g, diff * diff)
        den += g.sum(axis=0)
    variances = np.maximum(num / np.maximum(den, 1e-300)[:, None], variance_floor)
    return mean_base, mean_style, variances


def _hard(states: NDArray[np.intp], K: int) -> Array:
    g = np.zeros((len(states), K))
    g[np.arange(len(states)), states] = 1.0
    return g


def fit_em(xs: Sequence[Array], styles: Array, init_states: Sequence[NDArray[np.intp]],
           n_states: int, *, iterations: int = DEFAULT_ITERATIONS,
           tolerance: float = DEFAULT_TOLERANCE, variance_floor: Array | float = 1e-6,
           stay: float = 0.5) -> EMFit:
    """Learn a stylistic HMM on the ring topology.

    Parameters
    ----------
    xs : sequence of (T_c, D) arrays
        The training sequences' outputs.
    styles : (C, S) array
        Their style vectors.
    init_states : sequence of (T_c,) int arrays
        A first state for every frame (the gait phase, for locomotion): the first
        M-step starts from these hard assignments.
    n_states : int
        ``K``.
    iterations, tolerance : int, float
        EM stops after ``iterations`` or when the log-likelihood per frame gains less
        than ``tolerance``.
    variance_floor : float or (D,) array
    stay : float
        First probability of staying in a state.

    Returns
    -------
    EMFit
    """
    K = n_states
    mask = ring_mask(K)
    styles = np.asarray(styles, dtype=np.float64)
    frames = sum(len(x) for x in xs)
    gammas = [_hard(np.asarray(s), K) for s in init_states]
    trans = np.where(mask, 1.0 - stay, 0.0)
    trans[np.arange(K), np.arange(K)] = stay
    log_start = np.full(K, -np.log(K))
    mean_base, mean_style, variances = m_step_outputs(xs, styles, gammas, variance_floor)
    curve: list[float] = []
    posts: list[Posterior] = []
    with np.errstate(divide="ignore"):
        for _ in range(max(iterations, 1)):
            log_trans = np.log(trans)
            posts = []
            for x, v in zip(xs, styles):
                lo = gaussian_log_density(x, mean_base + mean_style @ v, variances)
                posts.append(forward_backward(log_start, log_trans, lo))
            total = float(sum(p.log_likelihood for p in posts))
            converged = bool(curve) and (total - curve[-1]) < tolerance * frames
            curve.append(total)
            if converged:
                break
            gammas = [p.gamma for p in posts]
            start = np.sum([p.gamma[0] for p in posts], axis=0)
            log_start = np.log(start / start.sum())
            xi = np.sum([p.xi for p in posts], axis=0) * mask
            rows = xi.sum(axis=1, keepdims=True)
            trans = np.where(rows > 0, xi / np.where(rows > 0, rows, 1.0), trans)
            mean_base, mean_style, variances = m_step_outputs(xs, styles, gammas,
                                                              variance_floor)
    return EMFit(log_start, trans, mean_base, mean_style, variances, tuple(curve),
                 tuple(posts))
