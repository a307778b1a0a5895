"""G2 Hermite interpolation with three clothoid arcs (Bertolazzi & Frego 2018).

E. Bertolazzi, M. Frego, "On the G2 Hermite interpolation problem with clothoids",
J. Comput. Appl. Math. 341 (2018) 99-116.

Problem: join (x0, y0, theta0, kappa0) to (x1, y1, theta1, kappa1) by three clothoids
S0, SM, S1 (lengths s0, sM, s1) so that position, heading and curvature match at both ends
and at the two joints (G2).  The derivation below is ours, following the paper's plan.

Normalization.  Map the chord to [-1, 1] on the x axis: lambda = |P1 - P0| / 2, phi = chord
angle; th0 = theta0 - phi, th1 = theta1 - phi reduced to (-pi, pi]; K0 = kappa0 lambda,
K1 = kappa1 lambda.  Lengths scale by 1/lambda, curvatures by lambda, sharpness by lambda^2.

Unknowns.  Six (s0, sM, s1 and three sharpnesses) for four end conditions (x, y, theta, kappa
at P1; curvature continuity at the joints is built in).  As in the paper, s0 and s1 are fixed
from a G1 fit (its length L split in thirds, shortened where K0 or K1 differ much from the G1
curvature, so that the outer arcs stay gentle), which leaves two unknowns.  We take the middle
length sM and the curvature u at the first joint (the paper uses sM and a middle heading; the
two are related by a smooth one-to-one change of variable).

Heading balance.  Call u, v the curvatures at the joints S0|SM and SM|S1.  For an arc with
linear curvature the heading change is length * mean curvature, so

    heading at joint 1:   thA = th0 + s0 (K0 + u) / 2
    heading at joint 2:   thB = th1 - s1 (K1 + v) / 2
    along SM:             thB - thA = sM (u + v) / 2                                   (1)

and (1) gives v in terms of the unknowns:

    v = (2D - (s0 + sM) u) / (s1 + sM),    D = th1 - th0 - (s0 K0 + s1 K1) / 2.

Each arc in its own parameter t = s / L_i in [0, 1] has the quadratic phase c + b t + a t^2/2
(a = sharpness L^2, b = start curvature L, c = start heading):

    S0: (c, b, a) = (th0, s0 K0, s0 (u - K0))
    SM: (c, b, a) = (thA, sM u,  sM (v - u))
    S1: (c, b, a) = (thB, s1 v,  s1 (K1 - v))

and its displacement is L_i M_0(a, b, c) (generalized Fresnel integral, B&F 2015 Eq. 9).
Heading and curvature at P1 and at both joints now hold by construction.

Equations.  The two remaining conditions say the arcs reach P1:

    F(sM, u) = s0 M_0(S0) + sM M_0(SM) + s1 M_0(S1) - 2 = 0         (complex: x and y)

solved by Newton's method, started from sM = L - s0 - s1 and the u that gives the three arcs
the G1 curve's mean heading (the small-deflection linearization, see ``_initial_guess``).  Where
Newton fails from there it is restarted from the G1 curve cut at s0 and L - s1; in a batch, the
few problems that still fail get one more try as a single problem would (``FLOAT_RETRY``).

With q in {sM, u}, d M_0 / dq = i (c_q M_0 + b_q M_1 + a_q M_2 / 2) (B&F 2015, Eq. 14), c_q,
b_q, a_q from the table above with dv/du = -(s0 + sM)/(s1 + sM) and dv/dsM = -(u + v)/(s1 + sM)
(see ``_jacobian``).  Each step is Chebyshev's (Newton's plus the second-order correction
-J^-1 F''[d, d] / 2, from M_0..M_4: ``_second_derivative``), which converges cubically, while
|F| > CHEB_MIN; nearer the root, and in small batches, the steps are Newton's.  Typically three
or four evaluations.

Evaluation.  Newton's iterations use fixed-node Gauss-Legendre quadrature of the moments
(clothoid/_quad.py: for a batch, one cos, one sin and one matrix product for all arcs; for one
problem, one cos and two small real products).  The node count follows the largest phase slope
max(|b|, |a + b|) so that each moment's error is below 5e-13 (``GL_TABLE``, checked against
the closed form in the tests); batches of >= GROUP_MIN problems are split by node count, only the
problems not yet converged go on iterating, and the last few go on one by one on floats.
Newton stops on an evaluation with |F| <= NEWTON_TOL.

The check.  At the returned point F is taken from that last evaluation where its node count is
valid for the final arcs, and re-evaluated with enough nodes where it is not (in closed form,
clothoid.fresnel, beyond the table or for a curve longer than ``QUAD_LENGTH_MAX``); |F| <=
CHECK_TOL must hold.  Where it fails although Newton nearly converged (|F| <= NEAR_TOL), Newton
goes on with the closed-form residual.  A solution is reported ok only when the end point is
within ``POS_TOL`` * chord of P1, heading and curvature match there, and all lengths are
positive and at most ``MAX_LENGTH_RATIO`` chords in total.

The batch path runs on numpy arrays, through a small ``ops`` namespace (``_ARRAY``) that also
has float versions (``_SCALAR``) for the few shared steps; for one problem on Python floats the
hot steps are written out (``_solve_floats``, ``_initial_guess_floats``, ``_newton_floats``):
the same arithmetic in the same order, tested to give the same iterates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clothoid._args import (MAX_ANGLE, TWO_PI, all_python_scalars, check_angles, check_arrays, check_scalars,
                            flat_args, wrap_angle)
from clothoid.curve import Clothoid
from clothoid.fresnel import moments as _moments
from clothoid._quad import gl as _gl
from clothoid._quad import gl_three_arcs as _gl_three_arcs
from clothoid._quad import nodes_each as _nodes_each
from clothoid._quad import nodes_for as _nodes_for
from clothoid._quad import SLOPE_BOUND as _SLOPES
from clothoid._quad import SLOPE_MAX
from clothoid._quad import QUAD_ERR as _QUAD_ERR
from clothoid.g1 import guess_a

__all__ = ["fit_g2", "G2Result"]

_SLOPE_LIST = _SLOPES.tolist()

MAX_LENGTH_RATIO = 1e3  #: a solution longer than this many chords is treated as no solution
POS_TOL = 1e-10  #: end-point tolerance, relative to the chord
NEWTON_TOL = 1e-10  #: Newton's stopping tolerance on |F| (normalized units: the chord is 2; typically
#: the last step lands far below: from |F| ~ 1e-6, Newton's quadratic step gives ~1e-12)
CHECK_TOL = 1e-10  #: the check on |F| at the returned point (its end error is <= CHECK_TOL * chord / 2)
#: the quadrature's error in F is at most QUAD_ERR per unit length (normalized: the chord is 2);
#: beyond this total length it could reach CHECK_TOL / 10, and the check uses the closed form
QUAD_LENGTH_MAX = 0.1 * CHECK_TOL / _QUAD_ERR
MAX_ITER = 40  #: quadrature Newton evaluations from one start (typically 3-4)
SCALAR_MAX = 4  # batch path: this few unconverged problems go on one by one on floats
FLOAT_RETRY = 64  # batch path: at most this many failures get a last try on floats (as one problem would)
NEAR_TOL = 1e-3  #: |F| from which the closed-form fallback is tried when the check fails
CHEB_MIN = 1e-5  #: |F| below which the Chebyshev correction is skipped (Newton: |F|^2 < NEWTON_TOL)
GROUP_MIN = 256  # batch path: from this size on, problems are grouped by quadrature node count
#: batch path: below this size, plain Newton steps; from it on (and for one problem on floats)
#: Chebyshev's.  On small arrays each numpy operation costs more than the evaluation it saves;
#: on large ones and on floats the reverse.
SMALL_BATCH = 256
D_MAX = math.pi  # outer-arc limits (the paper's Dmax, dmax): total turning,
D_MIN = math.pi / 8  # and turning caused by the curvature mismatch with the G1 guess

# --------------------------------------------------------------------------------------------
# Gauss-Legendre moments (clothoid/_quad.py) behind a small ops namespace
# --------------------------------------------------------------------------------------------

_G1_RULE = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(6))
_G1_NODES = tuple(zip(*(v.tolist() for v in _G1_RULE)))


class _ArrayOps:
    """numpy versions of the few operations the shared algorithm needs (a batch of M problems)."""

    cos, sin, sqrt, abs = (staticmethod(f) for f in (np.cos, np.sin, np.sqrt, np.abs))
    where, minimum, maximum = (staticmethod(f) for f in (np.where, np.minimum, np.maximum))
    hypot, atan2 = staticmethod(np.hypot), staticmethod(np.arctan2)

    @staticmethod
    def all(x) -> bool:
        return bool(x.all()) if isinstance(x, np.ndarray) else bool(x)

    @staticmethod
    def largest(x) -> float:
        return float(x.max())

    @staticmethod
    def clip(x, lim):
        return np.minimum(np.maximum(x, -lim), lim)

    @staticmethod
    def max_abs(*xs):
        out = np.abs(xs[0])
        for x in xs[1:]:
            out = np.maximum(out, np.abs(x))
        return out

    @staticmethod
    def any(x) -> bool:
        return bool(np.any(x))

    @staticmethod
    def slope(arcs):
        """Largest phase slope max |phi'(t)| = max(|b|, |a + b|) over the arcs, per problem."""
        return np.maximum.reduce([np.maximum(np.abs(b), np.abs(a + b)) for _, b, a in arcs])

    @staticmethod
    def nodes(arcs) -> int:
        """Gauss-Legendre node count for the largest phase slope max |phi'(t)| of the batch."""
        slope = [(b, a + b) for _, b, a in arcs]
        return _nodes_for(float(np.abs(np.array(slope)).max()))

    @staticmethod
    def gl_moments(arcs, n: int, nk: int = 3):
        """arcs: [(c, b, a)] per arc, arrays (M,) -> complex moments m[arc][k] (M,), k < nk."""
        coef = np.array(arcs)  # (arc, 3, M)
        tt, ww = _gl(n, nk)
        ph = np.matmul(coef.transpose(0, 2, 1), tt)  # phase at the nodes (arc, M, n)
        e = np.empty(ph.shape, complex)
        np.cos(ph, out=e.real)
        np.sin(ph, out=e.imag)
        return np.matmul(e, ww).transpose(0, 2, 1)  # (arc, k, M)

    @staticmethod
    def newton(p, start, fallback):
        return _newton_array(p, start, fallback)

    @staticmethod
    def x0_g1(c, b, a):
        """X_0 of the G1 phase c + b t + a t^2 by the fixed 6-node rule (the start only)."""
        t, w = _G1_RULE
        return np.cos(c[..., None] + t * (b[..., None] + t * a[..., None])) @ w

    @staticmethod
    def closed_m0(arcs):
        """Closed-form M_0 of each arc (complex, (arc, M))."""
        coef = np.array(list(zip(*arcs))).reshape(3, -1)  # (c|b|a, arc * M)
        return _moments(1, coef).reshape(len(arcs), -1)


class _ScalarOps:
    """The same operations on Python floats (one problem; avoids numpy's per-call overhead)."""

    cos, sin, sqrt, abs = (staticmethod(f) for f in (math.cos, math.sin, math.sqrt, abs))
    minimum, maximum = staticmethod(min), staticmethod(max)
    hypot, atan2 = staticmethod(math.hypot), staticmethod(math.atan2)

    @staticmethod
    def where(cond, a, b):
        return a if cond else b

    @staticmethod
    def all(x) -> bool:
        return bool(x)

    @staticmethod
    def largest(x) -> float:
        return x

    @staticmethod
    def clip(x, lim):
        return -lim if x < -lim else (lim if x > lim else x)

    @staticmethod
    def any(x) -> bool:
        return bool(x)

    @staticmethod
    def nodes(arcs) -> int:
        (_, b0, a0), (_, b1, a1), (_, b2, a2) = arcs
        return _nodes_for(max(abs(b0), abs(a0 + b0), abs(b1), abs(a1 + b1), abs(b2), abs(a2 + b2)))

    @staticmethod
    def gl_moments(arcs, n: int, nk: int = 3):
        t_big, w_big = _gl_three_arcs(n, nk)
        (c0, b0, a0), (c1, b1, a1), (c2, b2, a2) = arcs
        x = np.array((c0, b0, a0, c1, b1, a1, c2, b2, a2, 1.0))
        r = np.dot(np.cos(np.dot(x, t_big)), w_big).view(complex).tolist()
        return r[:nk], r[nk : 2 * nk], r[2 * nk :]  # [arc][k] complex

    @staticmethod
    def x0_g1(c, b, a):
        cos = math.cos
        return sum(w * cos(c + t * (b + t * a)) for t, w in _G1_NODES)

    @staticmethod
    def closed_m0(arcs):
        return _moments(1, np.array(arcs).T)[0].tolist()


_ARRAY, _SCALAR = _ArrayOps(), _ScalarOps()

# --------------------------------------------------------------------------------------------
# The algorithm (shared by both paths)
# --------------------------------------------------------------------------------------------


class _Problem:
    """Normalized data and the constants of the Newton iteration (s0, s1 fixed); 1-D or floats."""

    _FIELDS = ("th0", "th1", "k0", "k1", "s0", "s1")
    __slots__ = _FIELDS + ("h0", "h1", "dd2", "e0", "f1", "s0k0", "s1k1", "q0", "q1")

    def __init__(self, th0, th1, k0, k1, s0, s1):
        self.th0, self.th1, self.k0, self.k1, self.s0, self.s1 = th0, th1, k0, k1, s0, s1
        self.h0, self.h1 = 0.5 * s0, 0.5 * s1
        self.dd2 = 2.0 * (th1 - th0) - (s0 * k0 + s1 * k1)  # 2 D
        self.e0 = th0 + self.h0 * k0  # thA = e0 + h0 u
        self.f1 = th1 - self.h1 * k1  # thB = f1 - h1 v
        self.s0k0, self.s1k1 = s0 * k0, s1 * k1
        self.q0, self.q1 = 0.5 * s0 * s0, s1 * s1

    def take(self, idx) -> "_Problem":
        """The sub-batch idx (array path)."""
        return _Problem(*(getattr(self, f)[idx] for f in self._FIELDS))


def _arcs(p: _Problem, sm, u):
    """v from the heading balance (1) and the arcs' phase coefficients (c, b, a)."""
    den = p.s1 + sm
    s0m = p.s0 + sm
    v = (p.dd2 - s0m * u) / den
    smu = sm * u
    s1v = p.s1 * v
    arcs = [
        (p.th0, p.s0k0, p.s0 * u - p.s0k0),  # S0
        (p.e0 + p.h0 * u, smu, sm * v - smu),  # SM, starting at thA
        (p.f1 - p.h1 * v, s1v, p.s1k1 - s1v),  # S1, starting at thB
    ]
    return arcs, (den, v, s0m)


def _residual(p: _Problem, sm, m0):
    """F = s0 M_0(S0) + sM M_0(SM) + s1 M_0(S1) - 2 (complex; zero when the arcs reach P1)."""
    return p.s0 * m0[0] + sm * m0[1] + p.s1 * m0[2] - 2.0


def _jacobian(p: _Problem, sm, u, aux, m):
    """dF/dsM and dF/du from the quadrature moments m[arc][k], as (js, su): dF/dsM = js, dF/du = i su.

    Summing d(L M_0)/dq = L i (c_q M_0 + b_q M_1 + a_q M_2/2) + L_q M_0 over the three arcs with
    g = dv/du = -(s0 + sM)/(s1 + sM), v_s = dv/dsM = -(u + v)/(s1 + sM) and
    W1 = s1^2 (M_1 - (M_0 + M_2)/2)(S1):

        dF/du  = i [s0^2/2 M_2(S0) + sM (s0/2 M_0 + sM (M_1 + (g - 1)/2 M_2))(SM) + g W1]
        dF/dsM = M_0(SM) + i [sM (u M_1 + (v - u + sM v_s)/2 M_2)(SM) + v_s W1]
    """
    den, v, s0m = aux
    ma, mm, mb = m
    g = -s0m / den
    v_s = -(u + v) / den
    w1 = p.q1 * (mb[1] - 0.5 * (mb[0] + mb[2]))
    su = p.q0 * ma[2] + sm * (p.h0 * mm[0] + sm * (mm[1] + (0.5 * g - 0.5) * mm[2])) + g * w1
    ss = sm * (u * mm[1] + (0.5 * (v - u + sm * v_s)) * mm[2]) + v_s * w1
    return mm[0] + 1j * ss, su


def _solve_2x2(js, su, r):
    """The real (ds, du) with ds js + du (i su) = -r (r complex: two real equations).

    Cross with conj(i su) and conj(js), using Im(i z) = Re(z): with D = Re(conj(js) su),
    ds = -Re(conj(su) r) / D and du = -Im(conj(js) r) / D.
    """
    det = (js.conjugate() * su).real
    return -(su.conjugate() * r).real / det, -(js.conjugate() * r).imag / det


def _second_derivative(p: _Problem, sm, u, aux, m, ds, du):
    """F'' = d^2/dt^2 F(sM + t ds, u + t du) at t = 0, from the moments M_0..M_4.

    For an arc of length L(t) and phase phi = c(t) + b(t) tau + a(t) tau^2/2, with
    P1 = c' + b' tau + a' tau^2/2 and P2 = c'' + b'' tau + a'' tau^2/2 (t-derivatives),

        d^2/dt^2 [L M_0] = L'' M_0 + 2 L' i int P1 e^{i phi} + L int (i P2 - P1^2) e^{i phi},

    where int tau^k e^{i phi} = M_k.  Along the line, v(t) = N / (s1 + sM) with
    N = 2D - (s0 + sM) u gives v' = (N' - v ds) / (s1 + sM), v'' = (N'' - 2 v' ds) / (s1 + sM);
    the arcs' (c, b, a) are those of ``_arcs`` (only L = sM varies, linearly).
    """
    den, v, s0m = aux
    ma, mm, mb = m
    v1 = (-(ds * u + s0m * du) - v * ds) / den
    v2 = (-2.0 * ds * du - 2.0 * v1 * ds) / den
    # S0: only a = s0 (u - K0) varies, a' = s0 du, a'' = 0; P1 = a' tau^2/2: -s0 (a'^2 / 4) M_4
    f2 = (-0.5 * p.q0 * du * du * p.s0) * ma[4]
    # SM: c = thA = e0 + h0 u, b = sM u, a = sM (v - u), L = sM
    c1 = p.h0 * du
    b1 = ds * u + sm * du
    a1 = ds * (v - u) + sm * (v1 - du)
    a2 = 2.0 * ds * (v1 - du) + sm * v2
    p1 = c1 * mm[0] + b1 * mm[1] + 0.5 * a1 * mm[2]
    p2 = 2.0 * ds * du * mm[1] + 0.5 * a2 * mm[2]
    p1sq = (c1 * c1 * mm[0] + 2.0 * c1 * b1 * mm[1] + (b1 * b1 + c1 * a1) * mm[2] + a1 * b1 * mm[3]
            + 0.25 * a1 * a1 * mm[4])
    f2 = f2 + 2j * ds * p1 + sm * (1j * p2 - p1sq)
    # S1: (c, b, a)' = v' Q, (c, b, a)'' = v'' Q with Q = (-s1/2, s1, -s1): phi_t = v' Q(tau),
    # Q(tau) = s1 (tau - (1 + tau^2)/2), Q^2 = s1^2 (1/4 - tau + 3/2 tau^2 - tau^3 + tau^4/4)
    q = mb[1] - 0.5 * (mb[0] + mb[2])  # int Q e^{i phi} / s1
    qq = 0.25 * (mb[0] + mb[4]) - mb[1] - mb[3] + 1.5 * mb[2]  # int Q^2 e^{i phi} / s1^2
    return f2 + p.q1 * (1j * v2 * q - (v1 * v1 * p.s1) * qq)


def _update(ops, p: _Problem, sm, u, aux, m, f, cheb: bool = True):
    """One safeguarded step of Chebyshev's method (Newton plus a second-order correction).

    Newton: J d = -F.  Chebyshev: q+ = q + d + c with J c = -F''[d, d] / 2 (cubic convergence);
    the correction is taken only where it is small against d (near the root; elsewhere plain
    Newton).  Safeguards: sM at most halves per step; u moves the joint heading by <= ~pi/4.
    """
    js, su = _jacobian(p, sm, u, aux, m)
    ds, du = _solve_2x2(js, su, f)
    s0m = aux[2]
    far = abs(f) > CHEB_MIN  # nearer, Newton's step alone reaches NEWTON_TOL
    if cheb and ops.any(far):
        cs, cu = _solve_2x2(js, su, 0.5 * _second_derivative(p, sm, u, aux, m, ds, du))
        near = far & (ops.abs(cs) / sm + ops.abs(cu) * s0m <= 0.5 * (ops.abs(ds) / sm + ops.abs(du) * s0m))
        ds = ds + ops.where(near, cs, 0.0)
        du = du + ops.where(near, cu, 0.0)
    du_max = (0.5 * math.pi) / s0m  # / (s0 + sM)
    return ops.maximum(sm + ds, 0.5 * sm), u + ops.clip(du, du_max)


def _newton(ops, p: _Problem, sm, u, n: int | None, max_iter: int):
    """Newton on (sM, u) with n-node quadrature moments (n None: from the first iterate's arcs).

    Each iteration evaluates F at the current point and then steps; the loop stops on an
    evaluation (once every |F| <= NEWTON_TOL, or after max_iter evaluations), so the F and M_0
    returned belong to the returned point.  Returns (sM, u, F, M_0 per arc, evaluations, n,
    the arcs' (c, b, a) there).
    """
    for it in range(1, max_iter + 1):
        arcs, aux = _arcs(p, sm, u)
        if n is None:
            n = ops.nodes(arcs)
        m = ops.gl_moments(arcs, n, 5)
        m0 = (m[0][0], m[1][0], m[2][0])
        f = _residual(p, sm, m0)
        if it == max_iter or ops.largest(abs(f)) <= NEWTON_TOL:  # NaN: not converged
            break
        sm, u = _update(ops, p, sm, u, aux, m, f)
    return sm, u, f, m0, it, n, arcs


def _newton_floats(p: _Problem, sm: float, u: float, n: int | None, max_iter: int):
    """``_newton`` for one problem on floats, with ``_arcs``, ``_residual``, ``_jacobian``,
    ``_solve_2x2`` and ``_update`` written out in one loop (the same arithmetic in the same
    order: ``_newton`` on ``_SCALAR`` gives the same iterates; tested)."""
    th0, s0, s1, h0, h1, dd2, e0, f1 = p.th0, p.s0, p.s1, p.h0, p.h1, p.dd2, p.e0, p.f1
    s0k0, s1k1, q0, q1 = p.s0k0, p.s1k1, p.q0, p.q1
    dot, cos, array = np.dot, np.cos, np.array
    t_big = w_big = None
    for it in range(1, max_iter + 1):
        # _arcs: (c, b, a) of S0 (th0, s0k0, A0), SM (C1, smu, A1), S1 (C2, s1v, A2)
        den = s1 + sm
        s0m = s0 + sm
        v = (dd2 - s0m * u) / den
        smu = sm * u
        s1v = s1 * v
        A0, C1, A1, C2, A2 = s0 * u - s0k0, e0 + h0 * u, sm * v - smu, f1 - h1 * v, s1k1 - s1v
        if t_big is None:
            if n is None:  # _SCALAR.nodes
                n = _nodes_for(max(abs(s0k0), abs(A0 + s0k0), abs(smu), abs(A1 + smu), abs(s1v), abs(A2 + s1v)))
            t_big, w_big = _gl_three_arcs(n, 5)
        # _ScalarOps.gl_moments
        r = dot(cos(dot(array((th0, s0k0, A0, C1, smu, A1, C2, s1v, A2, 1.0)), t_big)), w_big).view(complex).tolist()
        f = s0 * r[0] + sm * r[5] + s1 * r[10] - 2.0  # M_0 of the arcs: r[0], r[5], r[10]
        af = abs(f)
        if it == max_iter or af <= NEWTON_TOL:  # NaN: not converged
            break
        ma, mm, mb = r[:5], r[5:10], r[10:]
        # _jacobian, _solve_2x2
        g = -s0m / den
        v_s = -(u + v) / den
        w1 = q1 * (mb[1] - 0.5 * (mb[0] + mb[2]))
        su = q0 * ma[2] + sm * (h0 * mm[0] + sm * (mm[1] + (0.5 * g - 0.5) * mm[2])) + g * w1
        js = mm[0] + 1j * (sm * (u * mm[1] + (0.5 * (v - u + sm * v_s)) * mm[2]) + v_s * w1)
        jc, sc = js.conjugate(), su.conjugate()
        det = (jc * su).real
        ds, du = -(sc * f).real / det, -(jc * f).imag / det
        if af > CHEB_MIN:  # the Chebyshev correction
            f2 = 0.5 * _second_derivative(p, sm, u, (den, v, s0m), (ma, mm, mb), ds, du)
            cs, cu = -(sc * f2).real / det, -(jc * f2).imag / det
            if abs(cs) / sm + abs(cu) * s0m <= 0.5 * (abs(ds) / sm + abs(du) * s0m):
                ds = ds + cs
                du = du + cu
        du_max = (0.5 * math.pi) / s0m
        sm = max(sm + ds, 0.5 * sm)
        u = u + (-du_max if du < -du_max else (du_max if du > du_max else du))
    return sm, u, f, (r[0], r[5], r[10]), it, n, ((th0, s0k0, A0), (C1, smu, A1), (C2, s1v, A2))


def _newton_closed(ops, p: _Problem, sm, u, max_iter: int):
    """The fallback: Newton with the closed-form residual (clothoid.fresnel; the Jacobian still
    by quadrature), for the few problems whose quadrature residual fails the check.  Stops on an
    evaluation, once every |F| <= CHECK_TOL.  Returns (sM, u, F, M_0 per arc, evaluations)."""
    for it in range(1, max_iter + 1):
        arcs, aux = _arcs(p, sm, u)
        m0 = ops.closed_m0(arcs)
        f = _residual(p, sm, m0)
        if it == max_iter or ops.all(abs(f) <= CHECK_TOL):
            break
        m = ops.gl_moments(arcs, ops.nodes(arcs), 5)
        sm, u = _update(ops, p, sm, u, aux, m, f)
    return sm, u, f, m0, it


def _initial_guess(ops, th0, th1, k0, k1):
    """The start of Newton's method -> (s0, s1, start (sM, u), fallback start (sM, u)).

    1. G1 guess: B&F 2015's A(th0, th1) (``clothoid.g1.guess_a``, no Newton step), the phase
       th0 + (delta - A) t + A t^2 (t in [0, 1]), and its length L = 2 / X_0 with X_0 by a
       6-node Gauss-Legendre sum (a fixed rule: the start depends smoothly on the problem).
    2. The outer lengths s0, s1 (the paper's rule, ``outer``) from the G1 end curvatures ka, kb.
    3. The start: sM = L - s0 - s1 and the u that gives the three arcs the G1 curve's mean
       heading (below).  The fallback start: the G1 curve cut at s0 and L - s1 (u = the G1
       curvature at s0).
    """
    delta = th1 - th0
    a = guess_a(th0, th1)
    length = 2.0 / ops.maximum(ops.x0_g1(th0, delta - a, a), 1e-3)  # chord 2
    ka = (delta - a) / length  # G1 curvature at the start and at the end
    kb = (delta + a) / length
    l3 = length / 3.0

    def outer(k_end, k_g1):
        # the paper's limits: turning by the curvature mismatch <= D_MIN, total <= D_MAX
        s = ops.minimum(l3, 2.0 * D_MIN / ops.maximum(ops.abs(k_end - k_g1), 1e-300))
        return ops.minimum(s, 2.0 * D_MAX / ops.maximum(ops.abs(k_end) + ops.abs(k_g1), 1e-300))

    s0 = outer(k0, ka)
    s1 = outer(k1, kb)
    sm = length - s0 - s1
    u0 = ka + (kb - ka) * (s0 / length)  # the G1 curvature where S0 ends
    # u from the small-deflection linearization about the G1 curve: with the same length and a
    # heading error dth(s) = th_3arc(s) - th_G1(s) that varies slowly against the heading
    # itself, F ~ i e^{i th_mean} int dth ds, so ask for the same mean heading,
    # int th_3arc ds = int th_G1 ds.  Each arc contributes L_i (c + b/2 + a/6), the G1 curve
    # L (th0 + delta/2 - A/6); with thA, thB and v from the heading balance (1) the condition is
    # linear in u, and solving it (th0 drops out) gives
    #   u = [delta (3 s0 + sM - s1) - L A - s0 K0 (L + s0 + sM) + s1 K1 (s1 + sM)] / ((s0 + sM) L).
    u = delta * (3.0 * s0 + sm - s1) - length * a - s0 * k0 * (length + s0 + sm) + s1 * k1 * (s1 + sm)
    return s0, s1, (sm, u / ((s0 + sm) * length)), (sm, u0)


def _initial_guess_floats(th0: float, th1: float, k0: float, k1: float):
    """``_initial_guess`` for one problem on floats, written out (same arithmetic, same order)."""
    delta = th1 - th0
    a = guess_a(th0, th1)
    b = delta - a
    cos = math.cos
    x0 = 0.0
    for t, w in _G1_NODES:  # _ScalarOps.x0_g1
        x0 += w * cos(th0 + t * (b + t * a))
    length = 2.0 / max(x0, 1e-3)
    ka = b / length
    kb = (delta + a) / length
    l3 = length / 3.0
    s0 = min(min(l3, 2.0 * D_MIN / max(abs(k0 - ka), 1e-300)), 2.0 * D_MAX / max(abs(k0) + abs(ka), 1e-300))
    s1 = min(min(l3, 2.0 * D_MIN / max(abs(k1 - kb), 1e-300)), 2.0 * D_MAX / max(abs(k1) + abs(kb), 1e-300))
    sm = length - s0 - s1
    u0 = ka + (kb - ka) * (s0 / length)
    u = delta * (3.0 * s0 + sm - s1) - length * a - s0 * k0 * (length + s0 + sm) + s1 * k1 * (s1 + sm)
    return s0, s1, (sm, u / ((s0 + sm) * length)), (sm, u0)


def _newton_scalar(p, start, fallback):
    """Newton from start (sM, u); where it fails, again from fallback (one problem).
    Returns (sM, u, converged, M_0 per arc, evaluations, the arcs' (c, b, a))."""
    out = _newton_scalar_from(p, *start)
    if not out[2]:
        again = _newton_scalar_from(p, *fallback)
        out = again[:4] + (out[4] + again[4], again[5])
    return out


def _newton_scalar_from(p, sm, u):
    """Quadrature Newton, the check at the returned point, the closed-form fallback (one problem)."""
    ops = _SCALAR
    sm, u, f, m0, it, n, arcs = _newton_floats(p, sm, u, None, MAX_ITER)
    if not math.isfinite(abs(f)):
        return sm, u, False, m0, it, arcs
    # the check: F by a rule valid for the final arcs (GL_TABLE), the closed form beyond it
    (_, b0, a0), (_, b1, a1), (_, b2, a2) = arcs
    slope = max(abs(b0), abs(a0 + b0), abs(b1), abs(a1 + b1), abs(b2), abs(a2 + b2))
    if p.s0 + sm + p.s1 > QUAD_LENGTH_MAX:
        slope = math.inf  # too long for the quadrature's error bound: the closed form
    if slope > _SLOPE_LIST[n]:
        m0 = _m0_valid(ops, arcs, slope)
        f = _residual(p, sm, m0)
    if NEAR_TOL >= abs(f) > CHECK_TOL:  # nearly there: the closed-form fallback
        sm, u, f, m0, it2 = _newton_closed(ops, p, sm, u, 6)
        it += it2
        arcs = _arcs(p, sm, u)[0]
    return sm, u, abs(f) <= CHECK_TOL, m0, it, arcs


def _m0_valid(ops, arcs, slope):
    """M_0 of the arcs by enough quadrature nodes for the phase slope, or in closed form (a
    slope beyond the table, or inf: a curve too long for the quadrature's error bound)."""
    if ops.largest(slope) > SLOPE_MAX:
        return ops.closed_m0(arcs)
    m = ops.gl_moments(arcs, _nodes_for(ops.largest(slope)))
    return (m[0][0], m[1][0], m[2][0])


def _newton_array(p, start, fallback):
    """Newton from start (sM, u); where it fails, again from fallback (a batch)."""
    sm_n, u_n, conv, m0, iters = _newton_array_from(p, *start)
    if not conv.all():
        bad = np.flatnonzero(~conv)
        smb, ub, cb, m0b, itb = _newton_array_from(p.take(bad), fallback[0][bad], fallback[1][bad])
        sm_n, u_n, conv, m0 = sm_n.copy(), u_n.copy(), conv.copy(), np.array(m0)
        sm_n[bad], u_n[bad], conv[bad], m0[:, bad] = smb, ub, cb, m0b
        iters += itb
    still = np.flatnonzero(~conv) if not conv.all() else ()
    if 0 < len(still) <= FLOAT_RETRY:  # a last try on floats, as one problem: its own node count, Chebyshev
        for j in still.tolist():
            pj = _Problem(*(float(getattr(p, name)[j]) for name in _Problem._FIELDS))
            if not math.isfinite(pj.th0 + pj.th1 + pj.k0 + pj.k1 + pj.s0 + pj.s1):
                continue
            start_j, fallback_j = _initial_guess_floats(pj.th0, pj.th1, pj.k0, pj.k1)[2:]
            smj, uj, cj, m0j, itj, _ = _newton_scalar(pj, start_j, fallback_j)
            if cj:
                sm_n[j], u_n[j], conv[j], m0[:, j] = smj, uj, True, m0j
            iters = max(iters, itj)
    return sm_n, u_n, conv, m0, iters


def _newton_active(p, sm, u, n: int | None, max_iter: int):
    """``_newton`` on a batch, iterating only on the problems not yet converged.

    A problem leaves the active set once |F| <= NEWTON_TOL (or F is not finite: it never
    recovers); the arrays are compacted when the active set has shrunk by a quarter, so that a
    few slow problems do not keep the whole batch iterating.  Returns (sM, u, F, M_0 (3, M),
    largest evaluation count, n).
    """
    ops = _ARRAY
    cheb = sm.size >= SMALL_BATCH  # Chebyshev's correction: see SMALL_BATCH
    nk = 5 if cheb else 3
    out_sm, out_u = np.array(sm, dtype=float), np.array(u, dtype=float)
    out_f = np.empty(out_sm.shape, complex)
    out_m0 = np.empty((3,) + out_sm.shape, complex)
    idx = np.arange(out_sm.size)  # the active problems' places in the output
    it = it_all = 0
    for it in range(1, max_iter + 1):
        arcs, aux = _arcs(p, sm, u)
        if n is None:
            n = ops.nodes(arcs)
        m = ops.gl_moments(arcs, n, nk)
        f = _residual(p, sm, m[:, 0])
        done = ~(np.abs(f) > NEWTON_TOL)  # converged, or not finite
        if it == max_iter or done.all():
            out_sm[idx], out_u[idx], out_f[idx], out_m0[:, idx] = sm, u, f, m[:, 0]
            break
        if idx.size - done.sum() <= SCALAR_MAX:  # a few stragglers: one by one, on floats
            out_sm[idx], out_u[idx], out_f[idx], out_m0[:, idx] = sm, u, f, m[:, 0]
            steps = _update(ops, p, sm, u, aux, m, f, cheb)
            for j in np.flatnonzero(~done).tolist():
                pj = _Problem(*(float(getattr(p, name)[j]) for name in _Problem._FIELDS))
                smj, uj, fj, m0j, itj, _, _ = _newton_floats(pj, float(steps[0][j]), float(steps[1][j]), n,
                                                   max_iter - it)
                k = idx[j]
                out_sm[k], out_u[k], out_f[k], out_m0[:, k] = smj, uj, fj, m0j
                it_all = max(it_all, it + itj)
            return out_sm, out_u, out_f, out_m0, it_all, n
        if done.sum() * 4 >= idx.size:  # compact: drop the finished problems
            fin = np.flatnonzero(done)
            out_sm[idx[fin]], out_u[idx[fin]], out_f[idx[fin]], out_m0[:, idx[fin]] = sm[fin], u[fin], f[fin], m[:, 0, fin]
            keep = np.flatnonzero(~done)
            idx, p, sm, u, f, m = idx[keep], p.take(keep), sm[keep], u[keep], f[keep], m[:, :, keep]
            aux = tuple(x[keep] for x in aux)
        elif done.any():  # keep the finished ones where they are (no step)
            step_sm, step_u = _update(ops, p, sm, u, aux, m, f, cheb)
            sm, u = np.where(done, sm, step_sm), np.where(done, u, step_u)
            continue
        sm, u = _update(ops, p, sm, u, aux, m, f, cheb)
    return out_sm, out_u, out_f, out_m0, it, n


def _newton_array_from(p, sm, u):
    """Quadrature Newton on a batch, then the check and the closed-form fallback.

    From ``GROUP_MIN`` problems on, the batch is split by quadrature node count (so that a few
    wild problems do not set the node count of all).
    """
    ops = _ARRAY
    if sm.size < GROUP_MIN:  # small batch: one node count
        sm, u, f, m0, iters, n = _newton_active(p, sm, u, None, MAX_ITER)
        used = np.full(sm.shape, n)
    else:
        slope = ops.slope(_arcs(p, sm, u)[0])
        nodes = _nodes_each(slope)
        groups = np.unique(nodes)
        if groups.size == 1:
            sm, u, f, m0, iters, _ = _newton_active(p, sm, u, int(groups[0]), MAX_ITER)
        else:
            f = np.empty(sm.shape, complex)
            m0 = np.empty((3,) + sm.shape, complex)
            sm, u = sm.copy(), u.copy()
            iters = 0
            for n in groups.tolist():
                idx = np.flatnonzero(nodes == n)
                sm[idx], u[idx], f[idx], m0[:, idx], it, _ = _newton_active(p.take(idx), sm[idx], u[idx], n, MAX_ITER)
                iters = max(iters, it)
        used = nodes
    # the check: F by a rule valid for the final arcs (GL_TABLE), the closed form beyond it
    slope = ops.slope(_arcs(p, sm, u)[0])
    slope = np.where(p.s0 + sm + p.s1 > QUAD_LENGTH_MAX, np.inf, slope)  # too long: the closed form
    redo = np.flatnonzero(np.isfinite(f) & (slope > _SLOPES[used]))
    if redo.size:
        pr = p.take(redo)
        m0r = np.empty((3, redo.size), complex)
        for n in np.unique(_nodes_each(slope[redo])).tolist():
            sub = np.flatnonzero(_nodes_each(slope[redo]) == n)
            arcs_s = _arcs(pr.take(sub), sm[redo][sub], u[redo][sub])[0]
            m0r[:, sub] = np.array(_m0_valid(ops, arcs_s, slope[redo][sub]))
        f = f.copy()
        f[redo] = _residual(pr, sm[redo], m0r)
        m0[:, redo] = m0r
    conv = np.abs(f) <= CHECK_TOL
    bad = np.flatnonzero(~conv & (np.abs(f) <= NEAR_TOL))
    if bad.size:  # the closed-form fallback, on those problems only
        smb, ub, fb, m0b, itb = _newton_closed(ops, p.take(bad), sm[bad], u[bad], 6)
        sm, u = sm.copy(), u.copy()
        sm[bad], u[bad], conv[bad], m0[:, bad] = smb, ub, np.abs(fb) <= CHECK_TOL, np.array(m0b)
        iters += itb
    return sm, u, conv, m0, iters


def _solve(ops, x0, y0, t0, k0, x1, y1, t1, k1, reduce_first: bool = False):
    """The batch algorithm: normalize, start, Newton, check, world-frame segments (1-D arrays;
    ``reduce_first``: some heading is large, reduce the headings before subtracting the chord's).

    Returns (ok, segments [(x0, y0, theta0, kappa0, dkappa, length)] * 3, total length, iters).
    """
    dx, dy = x1 - x0, y1 - y0
    d = ops.hypot(dx, dy)
    phi = ops.atan2(dy, dx)
    if reduce_first:
        t0, t1 = wrap_angle(t0), wrap_angle(t1)  # first, so that t - phi loses nothing
    th0 = wrap_angle(t0 - phi)
    th1 = wrap_angle(t1 - phi)
    size = max(th0.size, th1.size, k0.size, k1.size, d.size)
    if th0.size != size or th1.size != size or k0.size != size or k1.size != size:  # one per problem
        th0, th1, k0, k1 = (np.broadcast_to(v, (size,)) for v in (th0, th1, k0, k1))
    scale = ops.max_abs(x0, y0, x1, y1)
    valid = d > 64.0 * 2.2e-16 * scale
    # both headings straight back along the chord: ill-posed (the solutions on either side of
    # this configuration differ: an S-curve, or ever larger loops), reported as no solution
    valid = valid & ((ops.abs(th0) < math.pi - 1e-12) | (ops.abs(th1) < math.pi - 1e-12))
    lam = 0.5 * d
    kk0, kk1 = k0 * lam, k1 * lam
    if not ops.all(valid):  # replace invalid problems by a harmless one (finite iterations)
        lam = ops.where(valid, lam, 1.0)
        th0 = ops.where(valid, th0, 0.0)
        th1 = ops.where(valid, th1, 0.0)
        kk0 = ops.where(valid, kk0, 0.0)
        kk1 = ops.where(valid, kk1, 0.0)

    s0, s1, start, fallback = _initial_guess(ops, th0, th1, kk0, kk1)
    p = _Problem(th0, th1, kk0, kk1, s0, s1)
    # Newton by quadrature, then the check (the closed-form fallback where needed)
    sm, u, conv, m0, iters = ops.newton(p, start, fallback)

    # world-frame segments: lengths scale by lambda, curvature by 1/lambda, sharpness 1/lambda^2
    arcs, _ = _arcs(p, sm, u)
    rot = lam * (ops.cos(phi) + 1j * ops.sin(phi))  # normalized -> world displacement
    pos = x0 + 1j * y0
    segs = []
    for (c, b, a), ln, mi in zip(arcs, (s0, sm, s1), m0):
        big = lam * ln
        segs.append((pos.real, pos.imag, c + phi, b / big, a / (big * big), big))
        pos = pos + rot * (ln * mi)
    # end conditions, re-checked in the world frame (position by the closed-form evaluation)
    _, _, c2, kap2, dk2, l2 = segs[2]
    th_end = c2 + l2 * (kap2 + 0.5 * dk2 * l2)
    k_end = kap2 + dk2 * l2
    ok = valid & conv & (abs(pos - (x1 + 1j * y1)) <= POS_TOL * d + 16 * 2.2e-16 * scale)
    ok = ok & (ops.abs(wrap_angle(th_end - t1)) <= 1e-9)
    ok = ok & (ops.abs(k_end - k1) * d <= 1e-9 * (1.0 + ops.abs(k1) * d))
    total = s0 + sm + s1
    ok = ok & (s0 > 0.0) & (sm > 0.0) & (s1 > 0.0) & (total <= 2.0 * MAX_LENGTH_RATIO)
    return ok, segs, lam * total, iters


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class G2Result:
    """Result of :func:`fit_g2`: three clothoids S0, SM, S1 in order along the curve.

    Attributes:
        segments: (S0, SM, S1), each a :class:`Clothoid` of the batch shape.
        ok: bool (array) - True where a verified solution was found; elsewhere all fields are NaN.
        length: total length (m), NaN where not ok.
        iterations: Newton iterations used (the batch's maximum).
    """

    segments: tuple[Clothoid, Clothoid, Clothoid]
    ok: bool | np.ndarray
    length: float | np.ndarray
    iterations: int = 0

    @classmethod
    def _unchecked(cls, segments, ok, length, iterations) -> "G2Result":
        """Build without the dataclass's frozen __init__ (internal; the single-problem path)."""
        obj = object.__new__(cls)
        obj.__dict__.update(segments=segments, ok=ok, length=length, iterations=iterations)
        return obj

    @property
    def shape(self) -> tuple[int, ...]:
        return np.shape(self.ok)

    def __getitem__(self, index) -> "G2Result":
        """Index the batch: ``r[3]``, ``r[mask]``."""
        segs = tuple(s[index] for s in self.segments)
        ok = np.asarray(self.ok)[index]
        length = np.asarray(self.length)[index]
        if np.ndim(ok) == 0:
            ok, length = bool(ok), float(length)
        return G2Result(segs, ok, length, self.iterations)

    def evaluate(self, s):
        """(x, y, theta, kappa) at arc length s (m) along the whole curve S0 + SM + S1.

        s broadcasts against the batch shape like :meth:`Clothoid.evaluate`; s < 0 extrapolates
        S0, s > length extrapolates S1.
        """
        s = np.asarray(s, dtype=float)
        s0, sm, s1 = self.segments
        l0 = np.asarray(s0.length)
        l01 = l0 + np.asarray(sm.length)
        p0 = s0.evaluate(s)
        pm = sm.evaluate(s - l0)
        p1 = s1.evaluate(s - l01)
        in0 = s < l0
        in1 = s < l01
        return tuple(np.where(in0, a, np.where(in1, b, c)) for a, b, c in zip(p0, pm, p1))


_NAMES = ("x0", "y0", "theta0", "kappa0", "x1", "y1", "theta1", "kappa1")


def fit_g2(x0, y0, theta0, kappa0, x1, y1, theta1, kappa1) -> G2Result:
    """Three-arc G2 Hermite interpolation (Bertolazzi & Frego 2018), batched.

    Args:
        x0, y0, theta0, kappa0: start point (m), heading (rad), curvature (1/m).
        x1, y1, theta1, kappa1: end point, heading, curvature.  Floats or arrays; all eight
            broadcast to one batch shape B (e.g. a shared start state against N end points).
    Returns:
        :class:`G2Result` of shape B.  ``ok`` is False, with NaN fields, where there is no valid
        solution: coincident end points, both headings pointing straight back along the chord,
        Newton not converged, a length over ``MAX_LENGTH_RATIO`` chords, or end conditions not
        met at the check (see the module docstring).
        Where several G2 curves fit (near-reversed headings, curvatures that make the curve loop),
        which one is found can depend on the path taken: one problem on floats, a batch of fewer
        than ``SMALL_BATCH`` problems, or a larger one.  Every one reported ok meets the end
        conditions.  Headings in the result are reduced to one turn.
    Raises:
        ValueError: a non-finite argument, a heading beyond +-``MAX_ANGLE`` rad (1e9), or shapes
            that do not broadcast (the message names the argument).
    """
    args = (x0, y0, theta0, kappa0, x1, y1, theta1, kappa1)
    if (type(x0) is float and type(y0) is float and type(theta0) is float and type(kappa0) is float
            and type(x1) is float and type(y1) is float and type(theta1) is float and type(kappa1) is float):
        s = x0 + y0 + theta0 + kappa0 + x1 + y1 + theta1 + kappa1
        fl = args if s - s == 0.0 else check_scalars(_NAMES, args)  # NaN, inf: named (overflow: passes)
        if abs(theta0) > MAX_ANGLE or abs(theta1) > MAX_ANGLE:
            check_angles(("theta0", "theta1"), (theta0, theta1))
        return _fit_g2_scalar(*fl)
    if all_python_scalars(args) or all(np.ndim(v) == 0 and not isinstance(v, (str, bytes)) for v in args):
        try:  # ints, numpy scalars, 0-d arrays: as floats
            fl = [float(v) for v in args]
            s = sum(fl)  # inf or NaN if any is (or on overflow: then check_scalars passes them)
        except (TypeError, ValueError, OverflowError):
            fl, s = None, math.nan
        if not s - s == 0.0:  # NaN, inf, overflow, not a number: named
            fl = check_scalars(_NAMES, args)
        if abs(fl[2]) > MAX_ANGLE or abs(fl[6]) > MAX_ANGLE:
            check_angles(("theta0", "theta1"), (fl[2], fl[6]))
        return _fit_g2_scalar(*fl)
    arrs, shape = check_arrays(_NAMES, args, broadcast=False)
    big_angle = max(np.abs(arrs[2]).max(initial=0.0), np.abs(arrs[6]).max(initial=0.0))
    if big_angle > MAX_ANGLE:
        check_angles(("theta0", "theta1"), (arrs[2], arrs[6]))
    flat = flat_args(arrs, shape)
    if math.prod(shape) == 0:
        nan = np.full(shape, np.nan)
        seg = Clothoid._unchecked(*(nan.copy() for _ in range(6)))
        return G2Result((seg, seg, seg), np.zeros(shape, bool), nan, 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok, segs, total, iters = _solve(_ARRAY, *flat, reduce_first=big_angle > 64.0)
        fields = np.empty((19, ok.size))  # 3 x 6 segment fields, total length
        for i, f in enumerate([f for sg in segs for f in sg] + [total]):
            fields[i] = f  # (a shared start state broadcasts)
        ok = ok & np.isfinite(fields).all(axis=0)
    fields[:, ~ok] = np.nan
    fields = fields.reshape((19,) + shape)
    fields.flags.writeable = False  # and with it every row handed out below
    out = tuple(Clothoid._unchecked(*fields[6 * i : 6 * i + 6], readonly=True) for i in range(3))
    return G2Result(out, ok.reshape(shape), fields[18], iters)


def _fit_g2_scalar(x0, y0, t0, k0, x1, y1, t1, k1) -> G2Result:
    """One problem on Python floats (the guess, Newton and check of the batch path on
    ``_SCALAR`` operations)."""
    try:
        ok, segs, total, iters = _solve_floats(x0, y0, t0, k0, x1, y1, t1, k1)
        ok = ok and math.isfinite(sum(segs[0]) + sum(segs[1]) + sum(segs[2]))  # NaN or inf: not ok
    except (ZeroDivisionError, OverflowError, ValueError):
        ok, iters = False, 0
    if not ok:
        nan = math.nan
        seg = Clothoid._unchecked(nan, nan, nan, nan, nan, nan)
        return G2Result((seg, seg, seg), False, nan, iters)
    make = Clothoid._floats
    return G2Result._unchecked((make(*segs[0]), make(*segs[1]), make(*segs[2])), True, total, iters)


def _solve_floats(x0, y0, t0, k0, x1, y1, t1, k1):
    """``_solve`` for one problem, its normalization and world-frame steps written out for
    floats (through ``ops`` they would cost as much as a Newton iteration)."""
    dx, dy = x1 - x0, y1 - y0
    d = math.hypot(dx, dy)
    scale = max(abs(x0), abs(y0), abs(x1), abs(y1))
    phi = math.atan2(dy, dx)
    if abs(t0) > 64.0 or abs(t1) > 64.0:  # reduced first, so that t - phi loses nothing
        t0, t1 = wrap_angle(t0), wrap_angle(t1)
    th0 = t0 - phi
    th0 -= TWO_PI * math.ceil((th0 - math.pi) / TWO_PI)  # (-pi, pi]
    th1 = t1 - phi
    th1 -= TWO_PI * math.ceil((th1 - math.pi) / TWO_PI)
    if not d > 64.0 * 2.2e-16 * scale or (abs(th0) >= math.pi - 1e-12 and abs(th1) >= math.pi - 1e-12):
        return False, None, math.nan, 0  # coincident points, or both headings straight back
    lam = 0.5 * d
    kk0, kk1 = k0 * lam, k1 * lam
    s0, s1, start, fallback = _initial_guess_floats(th0, th1, kk0, kk1)
    p = _Problem(th0, th1, kk0, kk1, s0, s1)
    sm, u, conv, m0, iters, arcs = _newton_scalar(p, start, fallback)
    if not conv:
        return False, None, math.nan, iters
    # world-frame segments: lengths scale by lambda, curvature by 1/lambda, sharpness 1/lambda^2
    rot = complex(lam * math.cos(phi), lam * math.sin(phi))  # normalized -> world displacement
    (c0, b0, a0), (c1, b1, a1), (c2, b2, a2) = arcs
    l0, lm, l2 = lam * s0, lam * sm, lam * s1
    pos1 = complex(x0, y0) + rot * (s0 * m0[0])
    pos2 = pos1 + rot * (sm * m0[1])
    pos = pos2 + rot * (s1 * m0[2])
    kap2, dk2 = b2 / l2, a2 / (l2 * l2)
    segs = ((x0, y0, c0 + phi, b0 / l0, a0 / (l0 * l0), l0), (pos1.real, pos1.imag, c1 + phi, b1 / lm, a1 / (lm * lm), lm),
            (pos2.real, pos2.imag, c2 + phi, kap2, dk2, l2))
    # end conditions, re-checked in the world frame
    th_err = c2 + phi + l2 * (kap2 + 0.5 * dk2 * l2) - t1
    th_err -= TWO_PI * math.ceil((th_err - math.pi) / TWO_PI)
    total = s0 + sm + s1
    ok = (abs(pos - complex(x1, y1)) <= POS_TOL * d + 16 * 2.2e-16 * scale and abs(th_err) <= 1e-9
          and abs(kap2 + dk2 * l2 - k1) * d <= 1e-9 * (1.0 + abs(k1) * d)
          and s0 > 0.0 and sm > 0.0 and s1 > 0.0 and total <= 2.0 * MAX_LENGTH_RATIO)
    return ok, segs, lam * total, iters
