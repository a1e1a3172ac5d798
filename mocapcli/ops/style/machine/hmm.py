"""Hidden Markov model machinery in log space: Gaussian log densities, forward-backward,
Viterbi.

The classic recursions (L. R. Rabiner, "A tutorial on hidden Markov models and selected
applications in speech recognition", Proc. IEEE 77(2), 1989), run on log probabilities
with log-sum-exp, so sequences of thousands of frames with densities of 1e-300 neither
underflow nor need Rabiner's per-frame scaling. Everything is plain arrays: ``K``
states, ``T`` frames, ``D`` output dimensions.

The style machine (:mod:`.model`) supplies per-frame output log-likelihoods (its means
depend on each clip's style vector) and a shared transition matrix; this module does
not know about styles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Posterior", "logsumexp", "gaussian_log_density", "forward_backward", "viterbi"]

Array = NDArray[np.float64]
#: log(0): a forbidden transition. A finite stand-in keeps ``-inf - -inf`` (nan) out of
#: the recursions; exp of it is exactly 0.0.
LOG_ZERO = -1e300


def logsumexp(a: Array, axis: int) -> Array:
    """``log(sum(exp(a), axis))`` without overflow or underflow."""
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    out = np.log(np.sum(np.exp(a - m), axis=axis)) + np.squeeze(m, axis=axis)
    return out


def gaussian_log_density(x: Array, means: Array, variances: Array) -> Array:
    """Log densities of diagonal Gaussians.

    Parameters
    ----------
    x : (T, D) array
        Observations.
    means : (T, K, D) or (K, D) array
        Per-frame (or fixed) means of each state.
    variances : (K, D) array
        Per-state diagonal variances (positive).

    Returns
    -------
    (T, K) array
        ``log N(x_t; mean_k, diag(var_k))``.
    """
    diff = x[:, None, :] - means
    return -0.5 * (np.sum(diff * diff / variances, axis=-1)
                   + np.sum(np.log(2.0 * np.pi * variances), axis=-1))


@dataclass(frozen=True)
class Posterior:
    """What the E-step needs of one sequence.

    Attributes
    ----------
    gamma : (T, K) array
        State occupancy probabilities ``P(s_t = k | x)``.
    xi : (K, K) array
        Expected transition counts ``sum_t P(s_t = i, s_{t+1} = j | x)``.
    log_likelihood : float
        ``log P(x)``.
    """

    gamma: Array
    xi: Array
    log_likelihood: float


def forward_backward(log_start: Array, log_trans: Array, log_out: Array) -> Posterior:
    """Posterior state probabilities of one sequence (forward-backward in log space).

    Parameters
    ----------
    log_start : (K,) array
        Log initial state probabilities.
    log_trans : (K, K) array
        Log transition probabilities, ``[i, j] = log P(s_{t+1} = j | s_t = i)``.
    log_out : (T, K) array
        Log output densities ``log p(x_t | s_t = k)``.

    Returns
    -------
    Posterior

    Examples
    --------
    >>> import numpy as np
    >>> p = forward_backward(np.log([0.5, 0.5]), np.log([[0.9, 0.1], [0.1, 0.9]]),
    ...                      np.log([[0.8, 0.2], [0.8, 0.2]]))
    >>> bool(np.allclose(p.gamma.sum(axis=1), 1.0))
    True
    """
    T, K = log_out.shape
    lt = np.maximum(log_trans, LOG_ZERO)
    alpha = np.empty((T, K))
    beta = np.zeros((T, K))
    alpha[0] = np.maximum(log_start, LOG_ZERO) + log_out[0]
    for t in range(1, T):
        alpha[t] = logsumexp(alpha[t - 1][:, None] + lt, axis=0) + log_out[t]
    for t in range(T - 2, -1, -1):
        beta[t] = logsumexp(lt + (log_out[t + 1] + beta[t + 1])[None, :], axis=1)
    loglik = float(logsumexp(alpha[-1], axis=0))
    gamma = np.exp(alpha + beta - loglik)
    if T > 1:
        # log xi_t(i, j) = alpha_t(i) + A(i, j) + b_{t+1}(j) + beta_{t+1}(j) - log P(x).
        lx = (alpha[:-1, :, None] + lt[None] + (log_out[1:] + beta[1:])[:, None, :]
              - loglik)
        xi = np.exp(logsumexp(lx, axis=0))
    else:
        xi = np.zeros((K, K))
    return Posterior(gamma, xi, loglik)


def viterbi(log_start: Array, log_trans: Array, log_out: Array) -> tuple[NDArray[np.intp],
                                                                         float]:
    """The most likely state sequence and its log probability.

    Parameters
    ----------
    log_start : (K,) array
    log_trans : (K, K) array
    log_out : (T, K) array
        As :func:`forward_backward`.

    Returns
    -------
    path : (T,) int array
    log_probability : float
        ``log P(x, path)``.
    """
    T, K = log_out.shape
    lt = np.maximum(log_trans, LOG_ZERO)
    delta = np.maximum(log_start, LOG_ZERO) + log_out[0]
    back = np.zeros((T, K), dtype=np.intp)
    for t in range(1, T):
        scores = delta[:, None] + lt
        back[t] = np.argmax(scores, axis=0)
        delta = scores[back[t], np.arange(K)] + log_out[t]
    path = np.empty(T, dtype=np.intp)
    path[-1] = int(np.argmax(delta))
    for t in range(T - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path, float(delta[path[-1]])
