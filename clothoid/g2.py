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
the G1 curve's mean heading (the small-deflection linearization, see ``_initial_guess``);
where Newton fails from there it is restarted from u = the G1 curvature at the joint.

With q in {sM, u}, d M_0 / dq = i (c_q M_0 + b_q M_1 + a_q M_2 / 2) (B&F 2015, Eq. 14), c_q,
b_q, a_q from the table above with dv/du = -(s0 + sM)/(s1 + sM) and dv/dsM = -(u + v)/(s1 + sM)
(see ``_newton_step``).

Evaluation.  The Newton iterations use fixed-node Gauss-Legendre quadrature of M_0, M_1, M_2
(clothoid/_quad.py: one cos, one sin and one matrix product for all arcs of the batch; the node
count follows the largest phase slope max(|b|, |a + b|) so that the quadrature error is < 1e-12;
batches of >= GROUP_MIN problems are split by node count, and problems still unconverged after
FIRST_PASS iterations go on alone).  Once |F| <= SWITCH_TOL, one more step is taken (quadratic
convergence puts |F| near 1e-12) and the residual is re-evaluated with the closed-form Fresnel
evaluation (clothoid.fresnel); where it exceeds CHECK_TOL, Newton continues with the closed-form
residual (on those problems only).  A solution is reported ok only when the closed-form end
point is within ``POS_TOL`` * chord of P1, heading and curvature match there, and all lengths
are positive and at most ``MAX_LENGTH_RATIO`` chords in total.

The same algorithm runs on numpy arrays (a batch) or on Python floats (one problem): the
arithmetic below is written once against a small ``ops`` namespace (``_ARRAY`` / ``_SCALAR``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clothoid._args import all_python_scalars, check_arrays, check_scalars, flat_args, wrap_angle
from clothoid.curve import Clothoid
from clothoid.fresnel import moments as _moments
from clothoid._quad import gl as _gl
from clothoid._quad import nodes_each as _nodes_each
from clothoid._quad import nodes_for as _nodes_for
from clothoid.g1 import guess_a

__all__ = ["fit_g2", "G2Result"]

MAX_LENGTH_RATIO = 1e3  #: a solution longer than this many chords is treated as no solution
POS_TOL = 1e-10  #: end-point tolerance, relative to the chord
NEWTON_TOL = 1e-13  #: Newton tolerance on |F| (normalized units: the chord is 2), quadrature residual
SWITCH_TOL = 1e-5  #: quadrature residual after which one more step precedes the closed-form check
CHECK_TOL = 1e-10  #: the same for the closed-form residual (the check; its end error is <= CHECK_TOL * chord / 2)
MAX_ITER = 30
GROUP_MIN = 256  # batch path: from this size on, problems are grouped by quadrature node count
FIRST_PASS = 8  # batch path: iterations on the whole batch before the stragglers go on alone
D_MAX = math.pi  # outer-arc limits (the paper's Dmax, dmax): total turning,
D_MIN = math.pi / 8  # and turning caused by the curvature mismatch with the G1 guess

# --------------------------------------------------------------------------------------------
# Gauss-Legendre moments (clothoid/_quad.py) behind a small ops namespace
# --------------------------------------------------------------------------------------------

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
    def nodes(arcs) -> int:
        """Gauss-Legendre node count for the largest phase slope max |phi'(t)| of the batch."""
        slope = [(b, a + b) for _, b, a in arcs]
        return _nodes_for(float(np.abs(np.array(slope)).max()))

    @staticmethod
    def nodes_max(slope) -> int:
        return _nodes_for(float(slope.max()))

    @staticmethod
    def gl_moments(arcs, n: int):
        """arcs: [(c, b, a)] per arc, arrays (M,) -> complex moments m[arc][k] (M,), k = 0..2."""
        coef = np.array(arcs)  # (arc, 3, M)
        tt, ww = _gl(n)
        ph = np.matmul(coef.transpose(0, 2, 1), tt)  # phase at the nodes (arc, M, n)
        e = np.empty(ph.shape, complex)
        np.cos(ph, out=e.real)
        np.sin(ph, out=e.imag)
        return np.matmul(e, ww).transpose(0, 2, 1)  # (arc, k, M)

    @staticmethod
    def newton(p, sm, u, u_g1):
        return _newton_array(p, sm, u, u_g1)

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
    def nodes(arcs) -> int:
        return _nodes_for(max(max(abs(b), abs(a + b)) for _, b, a in arcs))

    nodes_max = staticmethod(_nodes_for)

    @staticmethod
    def gl_moments(arcs, n: int):
        tt, ww = _gl(n)
        return (np.exp(1j * (np.array(arcs) @ tt)) @ ww).tolist()  # [arc][k] complex

    @staticmethod
    def newton(p, sm, u, u_g1):
        return _newton_scalar(p, sm, u, u_g1)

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


def _newton_step(p: _Problem, sm, u, aux, m, f):
    """Newton correction (dsM, du) from F and the quadrature moments m[arc][k].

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
    # dF/du = i su, dF/dsM = M_0(SM) + i ss
    su = p.q0 * ma[2] + sm * (p.h0 * mm[0] + sm * (mm[1] + (0.5 * g - 0.5) * mm[2])) + g * w1
    ss = sm * (u * mm[1] + (0.5 * (v - u + sm * v_s)) * mm[2]) + v_s * w1
    js = mm[0] + 1j * ss
    # real (ds, du) with ds js + du (i su) = -F: cross with conj(i su) and conj(js), using
    # Im(i z) = Re(z): D = Im(conj(js) i su) = Re(conj(js) su), ds = -Re(conj(su) F) / D
    det = (js.conjugate() * su).real
    return -(su.conjugate() * f).real / det, -(js.conjugate() * f).imag / det


def _newton(ops, p: _Problem, sm, u, n: int | None, closed: bool, max_iter: int):
    """Newton on (sM, u) with n-node quadrature moments (n None: from the first iterate's arcs).

    closed=False: the residual by quadrature; stops once every |F| <= SWITCH_TOL, after that
    step (quadratic convergence takes it far below, and the closed-form pass checks it).
    closed=True: the residual in closed form (the check), the Jacobian still by quadrature; the
    last evaluation is then at the returned point.
    Returns (sM, u, converged (closed=True: per problem, else: all), closed-form M_0 at the
    returned point or None, iterations, n).
    """
    conv, it, m0 = False, 0, None
    for it in range(1, max_iter + 1):
        arcs, aux = _arcs(p, sm, u)
        if n is None:
            n = ops.nodes(arcs)
        if closed:
            m0 = ops.closed_m0(arcs)
            f = _residual(p, sm, m0)
            conv = abs(f) <= CHECK_TOL
            if ops.all(conv) or it == max_iter:
                break
            m = ops.gl_moments(arcs, n)
        else:
            m = ops.gl_moments(arcs, n)
            f = _residual(p, sm, [m[0][0], m[1][0], m[2][0]])
            res = ops.largest(abs(f))  # NaN if any is
            conv = res <= NEWTON_TOL
            if conv:
                break
        ds, du = _newton_step(p, sm, u, aux, m, f)
        # safeguards: sM at most halves per step; u moves the joint heading by at most ~pi/4
        du_max = (0.5 * math.pi) / aux[2]  # / (s0 + sM)
        sm = ops.maximum(sm + ds, 0.5 * sm)
        u = u + ops.clip(du, du_max)
        if not closed and res <= SWITCH_TOL:
            break
    return sm, u, conv, (m0 if closed else None), it, n


def _initial_guess(ops, th0, th1, k0, k1):
    """G1 guess (B&F 2015 A(phi0, phi1), one Newton step by quadrature) -> s0, s1, sM, u, u_g1.

    u: the first-joint curvature that gives the three arcs the G1 curve's mean heading (it
    saves about one Newton iteration); u_g1: the G1 curvature at the first joint, the fallback
    start for problems on which Newton from u fails.
    """
    delta = th1 - th0
    a = guess_a(th0, th1)
    arc = [(th0, delta - a, 2.0 * a)]
    slope = ops.maximum(ops.abs(delta - a), ops.abs(delta + a))  # |theta'| at both ends
    m = ops.gl_moments(arc, ops.nodes_max(slope + 1.0))[0]
    dg = (m[2] - m[1]).real  # g'(A) = X_2 - X_1, g = Y_0
    step = m[0].imag / ops.where(ops.abs(dg) > 1e-12, dg, 1.0)
    step = ops.maximum(-1.0, ops.minimum(1.0, step))
    a = a - step
    xint = m[0].real - step * (m[1] - m[2]).imag  # X_0 at the new A, to first order
    length = 2.0 / ops.maximum(xint, 1e-3)  # chord 2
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
    u_g1 = ka + (kb - ka) * (s0 / length)  # the G1 curvature where S0 ends
    # u from the small-deflection linearization about the G1 curve: with the same length
    # (sM = L - s0 - s1) and a heading error dth(s) = th_3arc(s) - th_G1(s) that varies slowly
    # against the heading itself, F ~ i e^{i th_mean} int dth ds, so ask for the same mean
    # heading, int th_3arc ds = int th_G1 ds.  Each arc contributes L_i (c + b/2 + a/6), the G1
    # curve L (th0 + delta/2 - A/6); with thA, thB and v = (2D - (s0 + sM) u) / (s1 + sM) from
    # (1) the condition is linear in u, and solving it (th0 drops out) gives
    #   u = [delta (3 s0 + sM - s1) - L A - s0 K0 (L + s0 + sM) + s1 K1 (s1 + sM)] / ((s0 + sM) L).
    u = delta * (3.0 * s0 + sm - s1) - length * a - s0 * k0 * (length + s0 + sm) + s1 * k1 * (s1 + sm)
    u = u / ((s0 + sm) * length)
    return s0, s1, sm, u, u_g1


def _newton_scalar(p, sm, u, u_g1):
    """Newton from (sM, u); where it fails, again from (sM, u_g1) (one problem)."""
    out = _newton_scalar_from(p, sm, u)
    if not out[2]:
        again = _newton_scalar_from(p, sm, u_g1)
        out = again[:4] + (out[4] + again[4],)
    return out


def _newton_scalar_from(p, sm, u):
    """Quadrature Newton, then the closed-form check (one problem)."""
    ops = _SCALAR
    sm, u, _, _, it1, n = _newton(ops, p, sm, u, None, closed=False, max_iter=MAX_ITER)
    sm, u, conv, m0, it2, _ = _newton(ops, p, sm, u, n, closed=True, max_iter=6)
    return sm, u, conv, m0, it1 + it2


def _newton_array(p, sm, u, u_g1):
    """Newton from (sM, u); where it fails, again from (sM, u_g1) (a batch)."""
    sm_n, u_n, conv, m0, iters = _newton_array_from(p, sm, u)
    if not conv.all():
        bad = np.flatnonzero(~conv)
        smb, ub, cb, m0b, itb = _newton_array_from(p.take(bad), sm[bad], u_g1[bad])
        sm_n, u_n, conv, m0 = sm_n.copy(), u_n.copy(), conv.copy(), np.array(m0)
        sm_n[bad], u_n[bad], conv[bad], m0[:, bad] = smb, ub, cb, m0b
        iters += itb
    return sm_n, u_n, conv, m0, iters


def _newton_array_from(p, sm, u):
    """Newton on a batch, split by quadrature node count (so that a few wild problems do not
    set the node count of all), and with a second pass on the problems still unconverged after
    ``FIRST_PASS`` iterations (so that they do not keep the whole batch iterating)."""
    ops = _ARRAY
    if sm.size < GROUP_MIN:  # small batch: one node count, one pass
        sm, u, _, _, it1, n = _newton(ops, p, sm, u, None, closed=False, max_iter=MAX_ITER)
        sm, u, conv, m0, it2, _ = _newton(ops, p, sm, u, n, closed=True, max_iter=6)
        return sm, u, conv, m0, it1 + it2
    arcs = np.array(_arcs(p, sm, u)[0])  # (arc, 3, M)
    slope = np.maximum(np.abs(arcs[:, 1]), np.abs(arcs[:, 1] + arcs[:, 2])).max(axis=0)
    nodes = _nodes_each(slope)
    groups = np.unique(nodes)
    conv = np.zeros(sm.shape, bool)
    m0 = np.empty((3,) + sm.shape, complex)
    iters = 0
    for n in groups:
        idx = slice(None) if groups.size == 1 else np.flatnonzero(nodes == n)
        pg = p if groups.size == 1 else p.take(idx)
        smg, ug = sm[idx], u[idx]
        smg, ug, _, _, it1, _ = _newton(ops, pg, smg, ug, int(n), closed=False, max_iter=FIRST_PASS)
        arcs_g, _ = _arcs(pg, smg, ug)
        fg = np.abs(_residual(pg, smg, ops.gl_moments(arcs_g, int(n))[:, 0])) if it1 == FIRST_PASS else None
        if fg is not None and not np.all(fg <= SWITCH_TOL):
            # second pass on the stragglers only
            late = np.flatnonzero(fg > SWITCH_TOL)
            pl = pg.take(late)
            sml, ul, _, _, it3, _ = _newton(ops, pl, smg[late], ug[late], int(n), closed=False, max_iter=MAX_ITER)
            smg, ug = smg.copy(), ug.copy()
            smg[late], ug[late] = sml, ul
            it1 += it3
        smg, ug, cg, m0g, it2 = _check_array(pg, smg, ug, int(n))
        if groups.size == 1:
            sm, u, conv, m0 = smg, ug, cg, np.asarray(m0g)
        else:
            sm, u = sm.copy(), u.copy()
            sm[idx], u[idx], conv[idx], m0[:, idx] = smg, ug, cg, m0g
        iters = max(iters, it1 + it2)
    return sm, u, conv, m0, iters


def _check_array(p, sm, u, n: int):
    """The closed-form check on a batch; Newton with the closed-form residual then goes on
    for the problems that fail it only (not the whole batch)."""
    sm, u, conv, m0, it, _ = _newton(_ARRAY, p, sm, u, n, closed=True, max_iter=1)
    if not conv.all():
        bad = np.flatnonzero(~conv)
        smb, ub, cb, m0b, itb, _ = _newton(_ARRAY, p.take(bad), sm[bad], u[bad], n, closed=True, max_iter=6)
        sm, u, conv, m0 = sm.copy(), u.copy(), conv.copy(), np.array(m0)
        sm[bad], u[bad], conv[bad], m0[:, bad] = smb, ub, cb, m0b
        it += itb - 1  # its first evaluation repeats the check
    return sm, u, conv, m0, it


def _solve(ops, x0, y0, t0, k0, x1, y1, t1, k1):
    """The shared algorithm: normalize, guess, Newton, closed-form check, world-frame segments.

    Returns (ok, segments [(x0, y0, theta0, kappa0, dkappa, length)] * 3, total length, iters).
    """
    dx, dy = x1 - x0, y1 - y0
    d = ops.hypot(dx, dy)
    phi = ops.atan2(dy, dx)
    th0 = wrap_angle(t0 - phi)
    th1 = wrap_angle(t1 - phi)
    scale = ops.maximum(ops.maximum(ops.abs(x0), ops.abs(y0)), ops.maximum(ops.abs(x1), ops.abs(y1)))
    scale = ops.maximum(scale, 1.0)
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

    s0, s1, sm, u, u_g1 = _initial_guess(ops, th0, th1, kk0, kk1)
    p = _Problem(th0, th1, kk0, kk1, s0, s1)
    # Newton by quadrature, then the closed-form check (continuing Newton where needed)
    sm, u, conv, m0, iters = ops.newton(p, sm, u, u_g1)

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
        met on closed-form re-evaluation.
    Raises:
        ValueError: a non-finite argument or shapes that do not broadcast (the message names it).
    """
    args = (x0, y0, theta0, kappa0, x1, y1, theta1, kappa1)
    if all_python_scalars(args):
        return _fit_g2_scalar(*check_scalars(_NAMES, args))
    arrs, shape = check_arrays(_NAMES, args, broadcast=False)
    flat = flat_args(arrs, shape)
    if math.prod(shape) == 0:
        nan = np.full(shape, np.nan)
        seg = Clothoid._unchecked(*(nan.copy() for _ in range(6)))
        return G2Result((seg, seg, seg), np.zeros(shape, bool), nan, 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok, segs, total, iters = _solve(_ARRAY, *flat)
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
    """One problem on Python floats: the same algorithm with ``_SCALAR`` operations."""
    try:
        ok, segs, total, iters = _solve(_SCALAR, x0, y0, t0, k0, x1, y1, t1, k1)
        ok = ok and all(map(math.isfinite, [f for sg in segs for f in sg]))
    except (ZeroDivisionError, OverflowError, ValueError):
        ok, iters = False, 0
    if not ok:
        nan = math.nan
        seg = Clothoid._unchecked(nan, nan, nan, nan, nan, nan)
        return G2Result((seg, seg, seg), False, nan, iters)
    out = tuple(Clothoid._unchecked(*map(float, fields)) for fields in segs)
    return G2Result(out, True, float(total), iters)
