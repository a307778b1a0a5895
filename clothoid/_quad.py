"""Fixed-node Gauss-Legendre quadrature of the moments M_k = int_0^1 t^k e^{i phi(t)} dt.

Used inside the Newton iterations of the G1 and G2 fits.  For phi(t) = c + b t + a t^2/2 the
integrand is entire, and n nodes integrate M_0, M_1, M_2 to < 5e-13 while the phase slope
max |phi'(t)| = max(|b|, |a + b|) stays within the bound in ``GL_TABLE``, whatever the
curvature a within that slope (|a| up to twice the bound: the worst case is a phase slope
running from +bound to -bound).  The bounds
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
_CACHE: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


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


_NODES_OF = np.append(GL_NODES, GL_NODES[-1])  # by searchsorted's index: beyond the table, its last row


def nodes_each(slope: np.ndarray) -> np.ndarray:
    """Node count per problem for an array of phase slopes (the last row's count beyond the table)."""
    return _NODES_OF[np.searchsorted(GL_SLOPES, slope)]
