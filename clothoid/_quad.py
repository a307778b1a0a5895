"""Fixed-node Gauss-Legendre quadrature of the moments M_k = int_0^1 t^k e^{i phi(t)} dt.

Used inside the Newton iterations of the G1 and G2 fits.  For phi(t) = c + b t + a t^2/2 the
integrand is entire, and n nodes integrate M_0, M_1, M_2 to < 5e-13 while the phase slope
max |phi'(t)| = max(|b|, |a + b|) stays within the bound in ``GL_TABLE``, whatever the curvature a within that slope (|a| up to
twice the bound: the worst case is a phase slope running from +bound to -bound).  The bounds
were found by bisection against the closed form (clothoid.fresnel, itself checked against
mpmath); tests/test_clothoid_fit.py checks each row.  The G1 fit checks its result in closed
form; the G2 fit relies on the table for its check, and uses the closed form beyond its last row.
"""
from __future__ import annotations

import numpy as np

#: (node count, largest phase slope max |phi'(t)| for which the error of M_0..M_2 is < 5e-13)
GL_TABLE = ((6, 0.23), (8, 1.3), (10, 3.6), (12, 7.3), (16, 18.0), (20, 31.0), (24, 43.0), (32, 67.0),
            (48, 119.0), (64, 174.0))
QUAD_ERR = 5e-13  #: the bound on each moment's error within the table
GL_NODES = np.array([n for n, _ in GL_TABLE])
GL_SLOPES = np.array([s for _, s in GL_TABLE])
SLOPE_MAX = GL_TABLE[-1][1]  #: beyond this phase slope no node count of the table is enough
#: SLOPE_BOUND[n]: the largest phase slope n nodes integrate to < QUAD_ERR (0 for counts not in the table)
SLOPE_BOUND = np.zeros(GL_TABLE[-1][0] + 1)
SLOPE_BOUND[GL_NODES] = GL_SLOPES
_CACHE: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}


def gl(n: int, nk: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(T, W) for n nodes on [0, 1]: T = [1; t; t^2/2] (3, n), W = weights * [1, t, .., t^(nk-1)] (n, nk).

    With coef = (c, b, a) the phase at the nodes is coef @ T, and e^{i phase} @ W = (M_0, .., M_{nk-1}).
    """
    key = (n, nk)
    if key not in _CACHE:
        x, w = np.polynomial.legendre.leggauss(n)
        t, w = 0.5 * (x + 1.0), 0.5 * w
        _CACHE[key] = (np.stack([np.ones(n), t, 0.5 * t * t]), np.stack([w * t**k for k in range(nk)], axis=1))
    return _CACHE[key]


def pair_rule(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The n-node rule (n even) as n/2 pairs of nodes t = 1/2 -+ tau, for the moments M_0..M_2.

    About the middle, s = t - 1/2, a phase is phi = phi_m + B s + A s^2, and at a pair of nodes
    e^{i phi} = e^{i phi_m} (E +- O) with E = cos(B tau) e^{i A tau^2}, O = i sin(B tau) e^{i A tau^2}.
    The rule's sum of t^k e^{i phi} is then e^{i phi_m} sum over the pairs of W_E[., k] E + W_O[., k] O,
    with (w the Legendre weight of the pair's node 2 tau on [-1, 1])

        W_E = w (1, 1/2, 1/4 + tau^2),        W_O = w (0, tau, tau)        for k = 0, 1, 2.

    Returns (tau (n/2,), tau^2, W): W (re|im, 2 n/2, k) holds, for the pairs' E then O, the weights
    of the real and the imaginary parts of E (cos(B tau) cos, cos(B tau) sin of A tau^2) and of
    O (sin(B tau) sin, sin(B tau) cos of A tau^2: O's real part is minus the first).
    """
    key = (-n, 0)
    if key not in _CACHE:
        x, w = np.polynomial.legendre.leggauss(n)
        h = n // 2
        tau = 0.5 * x[h:]
        wp = 0.5 * (w[h:] + w[h - 1 :: -1])  # the pair's weight (its two nodes' agree to rounding)
        w_e = np.stack([wp, 0.5 * wp, wp * (0.25 + tau * tau)], axis=1)
        w_o = np.stack([0.0 * wp, wp * tau, wp * tau], axis=1)
        weights = np.stack([np.concatenate([w_e, -w_o]), np.concatenate([w_e, w_o])])
        _CACHE[key] = (tau, tau * tau, weights)
    return _CACHE[key]


def nodes_each(slope: np.ndarray) -> np.ndarray:
    """Node count per problem for an array of phase slopes."""
    return GL_NODES[np.minimum(np.searchsorted(GL_SLOPES, slope), len(GL_TABLE) - 1)]
