"""Fixed-node Gauss-Legendre quadrature of the moments int_0^1 t^k e^{i phi(t)} dt, k = 0, 1, 2.

Used inside the Newton iterations of the G1 and G2 fits, where only ~1e-12 accuracy is needed
and a batch of moments costs one cos, one sin and one matrix product; the results are then
checked with the closed-form evaluation (clothoid.fresnel).  For phi(t) = c + b t + a t^2/2 the
integrand is entire, and n nodes integrate it to ~1e-12 while the phase slope
max |phi'(t)| = max(|b|, |a + b|) stays below the bound in ``GL_TABLE`` (measured against
mpmath; beyond the last row the closed-form check takes over).
"""
from __future__ import annotations

import numpy as np

# (node count, largest phase slope |phi'(t)| for which the quadrature error of M_0 is < 1e-12)
GL_TABLE = ((6, 1.0), (8, 3.0), (10, 6.0), (12, 10.0), (16, 20.0), (24, 40.0), (32, 64.0), (48, 85.0), (64, 120.0))
GL_NODES = np.array([n for n, _ in GL_TABLE])
GL_SLOPES = np.array([s for _, s in GL_TABLE])
_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def gl(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, W) for n nodes on [0, 1]: T = [1; t; t^2/2] (3, n), W = weights * [1, t, t^2] (n, 3).

    With coef = (c, b, a) the phase at the nodes is coef @ T, and e^{i phase} @ W = (M_0, M_1, M_2).
    """
    if n not in _CACHE:
        x, w = np.polynomial.legendre.leggauss(n)
        t, w = 0.5 * (x + 1.0), 0.5 * w
        _CACHE[n] = (np.stack([np.ones(n), t, 0.5 * t * t]), np.stack([w, w * t, w * t * t], axis=1))
    return _CACHE[n]


def nodes_for(slope: float) -> int:
    """Node count for the largest phase slope (the last row's count beyond the table)."""
    for n, s in GL_TABLE:
        if slope <= s:
            return n
    return GL_TABLE[-1][0]


def nodes_each(slope: np.ndarray) -> np.ndarray:
    """Node count per problem for an array of phase slopes."""
    return GL_NODES[np.minimum(np.searchsorted(GL_SLOPES, slope), len(GL_TABLE) - 1)]
