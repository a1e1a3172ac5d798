"""The style machine's HMM: forward-backward and Viterbi against brute-force enumeration
of every state path of a tiny model; EM's likelihood never decreases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mocapcli.ops.style.machine.em import fit_em
from mocapcli.ops.style.machine.hmm import forward_backward, gaussian_log_density, viterbi
from mocapcli.ops.style.machine.model import (
    StyleVectorError,
    parse_style_vector,
    ring_mask,
)

#: Sums of a few hundred exponentials agree to rounding.
EXACT = 1e-10
#: EM's log-likelihood may "decrease" by floating-point noise only (nats, per sequence).
EM_NOISE = 1e-8


def _tiny(seed: int, K: int = 3, T: int = 5):
    rng = np.random.default_rng(seed)
    start = rng.dirichlet(np.ones(K))
    trans = rng.dirichlet(np.ones(K), size=K)
    out = rng.dirichlet(np.ones(K), size=T)     # any positive "densities"
    return np.log(start), np.log(trans), np.log(out)


def _brute(ls, lt, lo):
    T, K = lo.shape
    joint = {}
    for path in itertools.product(range(K), repeat=T):
        lp = ls[path[0]] + lo[0, path[0]]
        for t in range(1, T):
            lp += lt[path[t - 1], path[t]] + lo[t, path[t]]
        joint[path] = np.exp(lp)
    return joint


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_backward_equals_enumeration(seed):
    ls, lt, lo = _tiny(seed)
    T, K = lo.shape
    joint = _brute(ls, lt, lo)
    total = sum(joint.values())
    gamma = np.zeros((T, K))
    xi = np.zeros((K, K))
    for path, p in joint.items():
        for t in range(T):
            gamma[t, path[t]] += p / total
        for t in range(T - 1):
            xi[path[t], path[t + 1]] += p / total
    post = forward_backward(ls, lt, lo)
    assert abs(post.log_likelihood - np.log(total)) < EXACT
    np.testing.assert_allclose(post.gamma, gamma, atol=EXACT)
    np.testing.assert_allclose(post.xi, xi, atol=EXACT)
    best = max(joint, key=joint.get)
    path, lp = viterbi(ls, lt, lo)
    assert tuple(path) == best
    assert abs(lp - np.log(joint[best])) < EXACT


def test_forward_backward_with_forbidden_transitions_and_tiny_densities():
    # A ring with zero transitions, densities far below float range in linear space.
    K, T = 4, 6
    trans = np.where(ring_mask(K), 0.5, 0.0)
    with np.errstate(divide="ignore"):
        lt = np.log(trans)
    ls = np.log(np.full(K, 1 / K))
    rng = np.random.default_rng(3)
    lo = np.log(rng.dirichlet(np.ones(K), size=T)) - 2000.0
    joint = _brute(ls, lt, lo + 2000.0)
    post = forward_backward(ls, lt, lo)
    assert abs(post.log_likelihood + 2000.0 * T - np.log(sum(joint.values()))) < 1e-9
    assert np.all(post.xi[~ring_mask(K)] == 0.0)


def _synthetic_styles(seed: int):
    """Two styles of a noisy 2-D cycle (different radii and speeds), 3 clips."""
    rng = np.random.default_rng(seed)
    xs, styles, phases = [], [], []
    for radius, period, s in ((1.0, 20, 0), (1.6, 28, 1), (1.0, 21, 0)):
        T = 90
        ph = (np.arange(T) / period + rng.random()) % 1.0
        pose = radius * np.stack([np.cos(2 * np.pi * ph), np.sin(2 * np.pi * ph)], axis=1)
        vel = np.gradient(pose, axis=0)
        xs.append(np.concatenate([pose, vel], axis=1) + 0.05 * rng.standard_normal((T, 4)))
        styles.append(np.eye(2)[s])
        # A deliberately rough start: the phase with noise, so EM has work to do.
        phases.append(((ph + 0.1 * rng.standard_normal(T)) % 1.0 * 6).astype(np.intp) % 6)
    return xs, np.array(styles), phases


@pytest.mark.parametrize("seed", [0, 1])
def test_em_likelihood_never_decreases(seed):
    xs, styles, init = _synthetic_styles(seed)
    fit = fit_em(xs, styles, init, 6, iterations=25, tolerance=0.0)
    curve = np.array(fit.curve)
    assert len(curve) == 25
    assert np.all(np.diff(curve) >= -EM_NOISE * len(xs)), np.diff(curve)
    assert curve[-1] > curve[0] + 1.0     # it learned something
    # The two styles' means differ where the radii do (state means at 1.0 vs 1.6).
    r = [np.linalg.norm((fit.mean_base + fit.mean_style @ np.eye(2)[s])[:, :2], axis=1)
         for s in range(2)]
    assert np.all(r[1] > r[0])


def test_gaussian_log_density_matches_formula():
    x = np.array([[0.5, -1.0]])
    mu = np.array([[0.0, 0.0]])
    var = np.array([[2.0, 0.5]])
    want = sum(-0.5 * (xi - m) ** 2 / v - 0.5 * np.log(2 * np.pi * v)
               for xi, m, v in zip(x[0], mu[0], var[0]))
    assert abs(gaussian_log_density(x, mu, var)[0, 0] - want) < EXACT


def test_style_vectors():
    names = ("normal", "tired", "happy")
    assert parse_style_vector("0.5,0.5,0", names).tolist() == [0.5, 0.5, 0.0]
    assert parse_style_vector({"happy": 1}, names).tolist() == [0.0, 0.0, 1.0]
    for bad in ("0.5,0.5", "sad:1", "x,y,z", "normal:1,0"):
        with pytest.raises(StyleVectorError):
            parse_style_vector(bad, names)
