"""G1 Hermite interpolation with one clothoid (Bertolazzi & Frego 2015).

E. Bertolazzi, M. Frego, "G1 fitting with clothoids", Math. Methods Appl. Sci. 38 (2015) 881-897.

Problem: find the clothoid from (x0, y0) with heading theta0 to (x1, y1) with heading theta1.

Normalization (B&F 2015, Sec. 3): with the chord dx + i dy = r e^{i phi}, the angles relative to the
chord are phi0 = theta0 - phi and phi1 = theta1 - phi, reduced to (-pi, pi].  Writing the unknown
clothoid in the curve parameter t = s/L in [0, 1], its heading is the quadratic

    theta(t) = phi0 + (delta - A) t + A t^2,        delta = phi1 - phi0,

which meets both headings for every A (Eq. 5-6).  The end point lies on the chord iff

    g(A) = Y_0(2A, delta - A, phi0) = int_0^1 sin(theta(t)) dt = 0          (Eq. 7)

and then the length and the curvature follow in closed form (Eq. 8):

    L = r / X_0(2A, delta - A, phi0),   kappa0 = (delta - A) / L,   dkappa = 2A / L^2.

g is solved by Newton's method with g'(A) = X_2 - X_1 (from dY_0/da = X_2/2, dY_0/db = X_1),
started from a guess of the form B&F 2015 propose (Sec. 3.2; constants fitted here, see ``guess_a``)

    A0 = (phi0 + phi1) (c1 + c2 phi0 phi1 + c3 (phi0^2 + phi1^2)),

which puts Newton within a few iterations of the root for all (phi0, phi1) in (-pi, pi]^2.

The Newton iterations evaluate the moments by Gauss-Legendre quadrature (clothoid/_quad.py,
one matrix product per iteration for the whole batch); at the end g and X_0 are re-evaluated in
closed form (clothoid.fresnel), and Newton continues with closed-form moments where |g| is not
yet below the tolerance.
"""
from __future__ import annotations

import math

import numpy as np

from clothoid._args import check_angles, check_arrays, wrap_angle
from clothoid._quad import gl, nodes_each
from clothoid.curve import Clothoid
from clothoid.fresnel import generalized_fresnel

__all__ = ["fit_g1", "guess_a"]

# Least-squares fit of the exact root over a 61 x 61 grid of (phi0, phi1) in (-pi, pi)^2 (made
# here); with it Newton reaches |g| < 1e-13 in at most 3 iterations on that grid.
_C1, _C2, _C3 = 3.026663, 0.093028, -0.063954

MAX_LENGTH_RATIO = 1e3  #: a fit longer than this many chords is treated as no solution


def guess_a(phi0, phi1):
    """Initial guess for the G1 unknown A (rad) from the chord-relative angles (rad)."""
    return (phi0 + phi1) * (_C1 + _C2 * phi0 * phi1 + _C3 * (phi0 * phi0 + phi1 * phi1))


def _newton_closed(phi0, delta, a, tol: float, max_iter: int):
    """Newton on g(A) with closed-form moments (accurate for any phase).  Returns (A, X_0, ok)."""
    conv = np.zeros(a.shape, dtype=bool)
    x0 = np.full(a.shape, np.nan)
    for _ in range(max_iter + 1):
        xs, ys = generalized_fresnel(2.0 * a, delta - a, phi0, nk=3)
        g = ys[0]
        conv = np.abs(g) <= tol
        x0 = xs[0]
        if conv.all():
            break
        dg = xs[2] - xs[1]  # g'(A)
        step = g / np.where(dg != 0.0, dg, 1.0)
        # keep the iterate from flying off to another branch of roots
        a = np.where(conv, a, a - np.clip(step, -math.pi, math.pi))
    return a, x0, conv


def _newton_quadrature(phi0, delta, a, n: int, max_iter: int):
    """Newton on g(A) with n-node Gauss-Legendre moments (clothoid/_quad.py)."""
    tt, ww = gl(n)
    for _ in range(max_iter):
        coef = np.stack([phi0, delta - a, 2.0 * a], axis=-1)  # (c, b, a) of the phase, (M, 3)
        ph = coef @ tt
        y0 = np.sin(ph) @ ww[:, 0]
        x12 = np.cos(ph) @ ww[:, 1:]
        step = np.clip(y0 / (x12[:, 1] - x12[:, 0]), -math.pi, math.pi)  # g / g', g' = X_2 - X_1
        a = a - step
        if np.all(np.abs(step) <= 1e-9):  # quadratic convergence: |g| ~ 1e-18 after this step
            break
    return a


def _solve_a(phi0: np.ndarray, phi1: np.ndarray, tol: float, max_iter: int):
    """Root A of g(A) = Y_0(2A, delta - A, phi0) (Eq. 7).  Returns (A, X_0 at A, converged).

    Newton by quadrature first (grouped by the node count the phase needs), then the closed-form
    check of g; where that fails, Newton goes on with the closed-form moments.
    """
    delta = phi1 - phi0
    a = guess_a(phi0, phi1)
    # phase slope of theta(t) = phi0 + (delta - A) t + A t^2 at t = 0 and 1: |delta - A|, |delta + A|
    slope = np.maximum(np.abs(delta - a), np.abs(delta + a)) + 1.0  # margin: A moves a little
    nodes = nodes_each(slope)
    if nodes.size < 256:
        nodes = np.full(nodes.shape, nodes.max(initial=6))
    for n in np.unique(nodes):
        idx = nodes == n
        if idx.all():
            a = _newton_quadrature(phi0, delta, a, int(n), max_iter)
        else:
            a = a.copy()
            a[idx] = _newton_quadrature(phi0[idx], delta[idx], a[idx], int(n), max_iter)
    xs, ys = generalized_fresnel(2.0 * a, delta - a, phi0, nk=1)
    x0, conv = xs[0], np.abs(ys[0]) <= tol
    if not conv.all():
        bad = np.flatnonzero(~conv)
        ab, xb, cb = _newton_closed(phi0[bad], delta[bad], a[bad], tol, max_iter)
        a, x0 = a.copy(), x0.copy()
        a[bad], x0[bad], conv[bad] = ab, xb, cb
    return a, x0, conv


def fit_g1(x0, y0, theta0, x1, y1, theta1, *, tol: float = 1e-12, max_iter: int = 20) -> Clothoid:
    """Clothoid from (x0, y0, theta0) to (x1, y1, theta1), batched (B&F 2015).

    Args:
        x0, y0, theta0: start point (m) and heading (rad); floats or arrays.
        x1, y1, theta1: end point (m) and heading (rad).  All six broadcast to one shape B.
        tol: tolerance on the closed-form g(A) (the end point's offset from the chord, in chords).
        max_iter: Newton iteration cap.
    Returns:
        A :class:`Clothoid` of shape B.  Its ``ok`` is False (and its fields NaN) where there is no
        valid solution: coincident end points, both headings pointing straight back along the
        chord (phi0 = phi1 = pi: no solution, B&F 2015 Sec. 3), Newton not converged, a length over
        ``MAX_LENGTH_RATIO`` chords, or end conditions not met on re-evaluation.
    Raises:
        ValueError: non-finite argument, a heading beyond +-1e9 rad, or shapes that do not
            broadcast (the message names it).
    """
    names = ("x0", "y0", "theta0", "x1", "y1", "theta1")
    (x0, y0, theta0, x1, y1, theta1), shape = check_arrays(names, (x0, y0, theta0, x1, y1, theta1))
    check_angles(("theta0", "theta1"), (theta0, theta1))
    x0, y0, theta0, x1, y1, theta1 = (np.ravel(v) for v in (x0, y0, theta0, x1, y1, theta1))
    if x0.size == 0:
        e = np.zeros(shape)
        return Clothoid._unchecked(e, e.copy(), e.copy(), e.copy(), e.copy(), e.copy())
    dx, dy = x1 - x0, y1 - y0
    r = np.hypot(dx, dy)
    phi = np.arctan2(dy, dx)
    if np.abs(theta0).max() > 64.0 or np.abs(theta1).max() > 64.0:
        theta0, theta1 = wrap_angle(theta0), wrap_angle(theta1)  # first: theta - phi loses nothing
    phi0 = wrap_angle(theta0 - phi)
    phi1 = wrap_angle(theta1 - phi)
    scale = np.maximum.reduce([np.abs(x0), np.abs(y0), np.abs(x1), np.abs(y1)])
    valid = r > 64.0 * np.finfo(float).eps * scale
    # both headings straight back along the chord: no clothoid joins them
    valid &= ~((np.abs(phi0) >= math.pi - 1e-12) & (np.abs(phi1) >= math.pi - 1e-12))

    a, xint, conv = _solve_a(phi0, phi1, tol, max_iter)
    delta = phi1 - phi0
    with np.errstate(divide="ignore", invalid="ignore"):
        length = r / xint
        kappa0 = (delta - a) / length
        dkappa = 2.0 * a / (length * length)
    valid &= conv & (xint > 0.0) & (length <= MAX_LENGTH_RATIO * r)

    # re-evaluate the end point in closed form and check it (never report ok otherwise)
    c = Clothoid._unchecked(x0, y0, theta0, kappa0, dkappa, length)
    with np.errstate(invalid="ignore"):
        xe, ye, te, _ = c.evaluate(np.where(valid, length, 0.0))
        pos_err = np.hypot(xe - x1, ye - y1)
        ang_err = np.abs(wrap_angle(te - theta1))
        valid &= (pos_err <= 1e-10 * r + 16 * np.finfo(float).eps * scale) & (ang_err <= 1e-10)
    out = []
    for v in (x0, y0, theta0, kappa0, dkappa, length):
        v = np.where(valid, v, np.nan).reshape(shape)
        out.append(float(v) if shape == () else v)
    return Clothoid._unchecked(*out)
