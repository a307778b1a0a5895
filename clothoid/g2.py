"""G2 Hermite interpolation with three clothoid arcs (Bertolazzi & Frego 2018).

E. Bertolazzi, M. Frego, "On the G2 Hermite interpolation problem with clothoids",
J. Comput. Appl. Math. 341 (2018) 99-116 (below "B&F 2018"); the moments and their derivatives
are those of E. Bertolazzi, M. Frego, "G1 fitting with clothoids", Math. Methods Appl. Sci. 38
(2015) 881-897 ("B&F 2015").

Problem: join (x0, y0, theta0, kappa0) to (x1, y1, theta1, kappa1) by three clothoids
S0, SM, S1 (lengths s0, sM, s1) so that position, heading and curvature match at both ends
and at the two joints (G2).  The plan is B&F 2018's: three arcs, the outer lengths fixed from a
G1 fit, and Newton's method on the two equations that remain; the derivation below is ours.

Normalization.  Map the chord to [-1, 1] on the x axis: lambda = |P1 - P0| / 2, phi = chord
angle; th0 = theta0 - phi, th1 = theta1 - phi reduced to (-pi, pi]; K0 = kappa0 lambda,
K1 = kappa1 lambda.  Lengths scale by 1/lambda, curvatures by lambda, sharpness by lambda^2.

Unknowns.  Six (s0, sM, s1 and three sharpnesses) for four end conditions (x, y, theta, kappa
at P1; curvature continuity at the joints is built in).  As in B&F 2018, s0 and s1 are fixed
from a G1 fit (its length L split in thirds, shortened where K0 or K1 differ much from the G1
curvature, so that the outer arcs stay gentle: the paper's Dmax and dmax), which leaves two
unknowns.  We take the middle length sM and the curvature u at the first joint (the paper uses
sM and a middle heading; the two are related by a smooth one-to-one change of variable).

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

solved by Newton's method (B&F 2018 solve their pair of equations the same way), started from
sM = L - s0 - s1 and the u that gives the three arcs the G1 curve's mean heading (the
small-deflection linearization, see ``_initial_guess``).  Where Newton fails from there it is
restarted from the G1 curve cut at s0 and L - s1.  With q in {sM, u},
d M_0 / dq = i (c_q M_0 + b_q M_1 + a_q M_2 / 2) (B&F 2015, Eq. 14), c_q, b_q, a_q from the table
above with dv/du = -(s0 + sM)/(s1 + sM) and dv/dsM = -(u + v)/(s1 + sM) (see ``_jacobian``).

Evaluation.  Newton's iterations use fixed-node Gauss-Legendre quadrature of the moments
(clothoid/_quad.py), each arc with the node count its start phase slope max(|b|, |a + b|)
needs for an error below 5e-13 in M_0..M_2 (``GL_TABLE``, checked against the closed form in the
tests); e^{i phase} at the nodes comes from :func:`clothoid.trig.cis_steps` (within an ulp of
cos + i sin).  A problem stops iterating on an evaluation with |F| <= NEWTON_TOL.

The check.  At the returned point F is taken from that last evaluation where its node counts
are valid for the final arcs, and re-evaluated where they are not: with more nodes, or in
closed form (clothoid.fresnel) beyond the table or for a curve longer than ``QUAD_LENGTH_MAX``;
|F| <= CHECK_TOL must hold.  Where it fails although Newton nearly converged (|F| <= NEAR_TOL),
Newton goes on with the closed-form residual.  A solution is reported ok only when the end
point is within ``POS_TOL`` * chord of P1, heading and curvature match there, and all lengths
are positive and at most ``MAX_LENGTH_RATIO`` chords in total.

One problem, any batch.  A single problem is a batch of one, and a problem's answer does not
depend on the batch around it, to the last bit: every choice (node counts, when to stop, when
to restart) is made per problem; the arithmetic is elementwise; the quadrature sums each arc's
nodes in a fixed order (no matrix product, whose rounding can depend on the number of rows);
and the closed form, whose series lengths follow the largest argument of a call, gives each
problem what a call on that problem alone gives (``clothoid.fresnel.m0_each``).  Buffers for the
large temporaries are kept per thread from one fit to the next (``_Scratch``); they hold no state
that a result depends on.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from clothoid._args import MAX_ANGLE, as_real_array, check_angles, check_arrays, flat_args, wrap_angle
from clothoid._quad import GL_TABLE, QUAD_ERR, SLOPE_BOUND, SLOPE_MAX, gl, nodes_each
from clothoid.curve import Clothoid
from clothoid.fresnel import m0_each
from clothoid.g1 import guess_a
from clothoid.trig import STEPS_PER_RADIAN, Y_MAX, cis_steps, cis_work

__all__ = ["fit_g2", "G2Result"]

MAX_LENGTH_RATIO = 1e3  #: a solution longer than this many chords is treated as no solution
POS_TOL = 1e-10  #: end-point tolerance, relative to the chord
NEWTON_TOL = 1e-10  #: Newton's stopping tolerance on |F| (normalized units: the chord is 2)
CHECK_TOL = 1e-10  #: the check on |F| at the returned point (its end error is <= CHECK_TOL * chord / 2)
#: the quadrature's error in F is at most QUAD_ERR per unit length (normalized: the chord is 2);
#: beyond this total length it could reach CHECK_TOL / 10, and the check uses the closed form
QUAD_LENGTH_MAX = 0.1 * CHECK_TOL / QUAD_ERR
MAX_ITER = 40  #: quadrature Newton evaluations from one start, at most
NEAR_TOL = 1e-3  #: |F| from which the closed-form fallback is tried when the check fails
CLOSED_ITER = 6  #: evaluations of the closed-form fallback
FALLBACK_AT = 8  #: after this many evaluations a problem still iterating also runs from the fallback start
D_MAX = math.pi  # outer-arc limits (the paper's Dmax, dmax): total turning,
D_MIN = math.pi / 8  # and turning caused by the curvature mismatch with the G1 guess
# Evaluation strategy only (no effect on any result): finished runs stay in the arrays, stepping
# unused, until there are COMPACT_MIN of them and they are a quarter of the runs or more (in a
# small batch a step costs about the same whatever its size, and dropping runs means rebuilding
# the buffers and node groups, which costs more than a few dead runs do).  The arcs are integrated about
# CHUNK_NODES node evaluations a call: all in one pass where they fit (with that rule if all have
# one node count; else each padded to the largest count, if that adds at most PAD_WASTE node
# evaluations), else grouped by node count.
COMPACT_MIN = 32
PAD_WASTE = 1024
CHUNK_NODES = 1 << 16

_G1_T, _G1_W = gl(6, 1)[0][1], gl(6, 1)[1][:, 0]  # the fixed 6-node rule of the start's X_0

# --------------------------------------------------------------------------------------------
# Gauss-Legendre moments M_0..M_2 of the arcs (clothoid/_quad.py), each arc its own node count
# --------------------------------------------------------------------------------------------

# The arcs' phase coefficients are one float array coef (3, 3, M): coef[q, i, j] is coefficient
# q (c|b|a) of arc i (S0, SM, S1) of problem j.
#
# The rules of GL_TABLE padded to its largest node count (node 0, weight 0 beyond a rule's own
# nodes): column r holds GL_TABLE row r, _ROW[n] is the row of node count n.  The weights come
# twice (the last axis), once for the real and once for the imaginary part of e^{i phase}.
_ROW = np.zeros(GL_TABLE[-1][0] + 1, np.intp)
_PAD_T = np.zeros((GL_TABLE[-1][0], len(GL_TABLE)))  # nodes t
_PAD_T2 = np.zeros_like(_PAD_T)  # t^2 / 2
_PAD_W = np.zeros((GL_TABLE[-1][0], 3, len(GL_TABLE), 2))  # weights times t^k, k = 0, 1, 2
for _r, (_n, _) in enumerate(GL_TABLE):
    _ROW[_n] = _r
    _PAD_T[:_n, _r], _PAD_T2[:_n, _r] = gl(_n)[0][1:]
    _PAD_W[:_n, :, _r] = gl(_n)[1][:, :, None]


def _rule(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The n-node rule shaped for ``_gl_phase`` and ``_gl_sum``: t (n, 1), t^2/2 (n, 1), weights (n, 3, 1, 1)."""
    (_, t, t2h), w = gl(n)
    return t[:, None], t2h[:, None], w[:, :, None, None]


class _Nodes:
    """The quadrature node count of each arc of each problem, and how the arcs are integrated.

    ``count`` (arc, M) int.  The 3M arcs are handled flat (arc-major: index arc * M + problem).
    Where all arcs fit one call (CHUNK_NODES) and have one count, or padding costs little
    (PAD_WASTE), they are integrated in one pass (``padded``: that rule, or each arc padded to the
    largest count, its nodes, t^2/2 and weights from the padded tables); else they are sorted by
    node count (``order``, and back: ``inverse``), so that each count's arcs form one slice
    (``groups``: [(n, lo, hi)] in the sorted order).
    """

    __slots__ = ("count", "padded", "order", "inverse", "groups", "bufs")

    def __init__(self, count: np.ndarray) -> None:
        self.count, self.bufs = count, None
        flat = count.ravel()
        nmax = int(flat.max()) if flat.size else GL_TABLE[0][0]
        waste = nmax * flat.size - int(flat.sum())
        one_pass = nmax * flat.size <= CHUNK_NODES
        if not waste and one_pass:  # one count: its rule
            self.padded = _rule(nmax)
            return
        if waste <= PAD_WASTE and one_pass:
            rows = _ROW[flat]
            self.padded = (_PAD_T[:nmax].take(rows, axis=1), _PAD_T2[:nmax].take(rows, axis=1),
                           _PAD_W[:nmax].take(rows, axis=2))  # (C-ordered, unlike fancy indexing's result)
            return
        rows = _ROW[flat].astype(np.int8)
        self.padded, self.order = None, np.argsort(rows, kind="stable")  # (a radix sort, 8-bit keys)
        self.inverse = np.empty_like(self.order)  # sorted -> original order (a take is much faster
        self.inverse[self.order] = np.arange(self.order.size)  # than the scatter res[:, order] = ...)
        ends = np.cumsum(np.bincount(rows, minlength=len(GL_TABLE))).tolist()
        self.groups = [(n, lo, hi) for (n, _), lo, hi in zip(GL_TABLE, [0] + ends[:-1], ends) if hi > lo]

    def pass_buffers(self, scratch: "_Scratch", nk: int) -> tuple:
        """For the one pass: (its weights for nk moments, its buffers: ``_gl_buffers``, the result
        (nk, 3M) complex and its floats), in ``scratch``, made once for these arcs."""
        if self.bufs is None or self.bufs[0] is not scratch or self.bufs[1] != nk:
            t, _, w = self.padded
            n, size = t.shape[0], self.count.size
            res = scratch.get("res", (nk, size), complex)
            self.bufs = (scratch, nk, w[:, :nk], _gl_buffers(scratch, n, nk, size), res,
                         res.view(float).reshape(nk, size, 2))
        return self.bufs[2:]


class _Scratch:
    """Buffers reused from one evaluation to the next (an evaluation's large temporaries would
    otherwise go back to the allocator, and come back as fresh pages, every time)."""

    __slots__ = ("bufs",)
    KEEP = 1 << 23  #: bytes: a larger buffer is dropped after the fit that needed it (``trim``)

    def __init__(self) -> None:
        self.bufs: dict = {}

    def trim(self) -> None:
        """Drop the buffers larger than KEEP bytes (a huge batch's, not worth holding)."""
        for key in [k for k, b in self.bufs.items() if b.nbytes > self.KEEP]:
            del self.bufs[key]

    def get(self, key: str, shape: tuple, dtype=float) -> np.ndarray:
        """A C-ordered array of that shape (its contents undefined), the buffer ``key``'s."""
        size = math.prod(shape)
        buf = self.bufs.get(key)
        if buf is None or buf.size < size:
            buf = self.bufs[key] = np.empty(size, dtype)
        return buf[:size].reshape(shape)


_LOCAL = threading.local()


def _scratch() -> _Scratch:
    """This thread's ``_Scratch`` for ``_newton`` (kept from one fit to the next: a fit's buffers
    would otherwise be fresh pages each time)."""
    scratch = getattr(_LOCAL, "scratch", None)
    if scratch is None:
        scratch = _LOCAL.scratch = _Scratch()
    return scratch


def _quad_moments(coef: np.ndarray, nodes: _Nodes, nk: int = 3, scratch: _Scratch | None = None) -> np.ndarray:
    """Gauss-Legendre moments M_0..M_{nk-1} (nk <= 3) of the arcs coef (3, 3, M): complex (arc, k, M).

    The padded pass adds, after an arc's own terms, terms of weight 0, which leave its sums
    unchanged: every pass gives the same bits, and an arc's moments depend on nothing but its own
    phase and node count.  With ``scratch`` the result lives in its buffers (until its next use).
    """
    scratch = _Scratch() if scratch is None else scratch
    size = coef.shape[2]
    flat = coef.reshape(3, 3 * size)  # (c|b|a, arc-major arcs)
    if nodes.padded is not None:  # one pass
        t, t2h, _ = nodes.padded
        w, (phase, tmp, steps, cis, work, e, prod), res, out = nodes.pass_buffers(scratch, nk)
        _gl_phase(np.multiply(flat, STEPS_PER_RADIAN, out=steps), t, t2h, phase, tmp)
        cis_steps(phase, cis, work, _bounded(steps, scratch))
        np.add.reduce(np.multiply(e, w, out=prod), axis=0, out=out)  # (as _gl_sum)
        return res.reshape(nk, 3, size).transpose(1, 0, 2)
    # by node count, in sorted order, a chunk of arcs at a time; the phases of several chunks
    # (up to CHUNK_NODES node evaluations) go to cis_steps together
    res = scratch.get("res", (nk, 3 * size), complex)
    steps = np.take(flat, nodes.order, axis=1, out=scratch.get("flat", (3, 3 * size)), mode="clip")
    steps *= STEPS_PER_RADIAN
    bounded = _bounded(steps, scratch)
    res_sorted = scratch.get("sorted", (nk, 3 * size), complex)
    out = res_sorted.view(float).reshape(nk, 3 * size, 2)
    phase, tmp = scratch.get("phase", (CHUNK_NODES,)), scratch.get("tmp", (CHUNK_NODES,))
    cis = scratch.get("cis", (CHUNK_NODES,), complex)
    pending: list = []  # (offset, n, start, stop, w) of the chunks whose phases wait in ``phase``
    used = 0

    def flush() -> None:
        cis_steps(phase[:used], cis[:used], cis_work(used, scratch.get), bounded)
        for off, n, start, stop, w in pending:
            k = stop - start
            _gl_sum(cis[off:off + n * k].reshape(n, k), w, out[:, start:stop], scratch.get("prod", (n, nk, k, 2)))
        pending.clear()

    for n, lo, hi in nodes.groups:
        t, t2h, w = _rule(n)
        chunk = CHUNK_NODES // n
        for start in range(lo, hi, chunk):
            stop = min(start + chunk, hi)
            m = n * (stop - start)
            if used + m > CHUNK_NODES:
                flush()
                used = 0
            _gl_phase(steps[:, start:stop], t, t2h, phase[used:used + m].reshape(n, stop - start),
                      tmp[:m].reshape(n, stop - start))
            pending.append((used, n, start, stop, w[:, :nk]))
            used += m
    flush()
    np.take(res_sorted, nodes.inverse, axis=1, out=res, mode="clip")
    return res.reshape(nk, 3, size).transpose(1, 0, 2)


def _gl_buffers(scratch: _Scratch, n: int, nk: int, size: int) -> tuple:
    """The one pass's temporaries for n nodes, nk moments and size arcs, in ``scratch``: (phase,
    tmp, steps, cis, ``cis_work``, cis as floats (n, 1, size, 2) for ``_gl_sum``, prod)."""
    cis = scratch.get("cis", (n, size), complex)
    return (scratch.get("phase", (n, size)), scratch.get("tmp", (n, size)), scratch.get("steps", (3, size)),
            cis, cis_work(n * size, scratch.get), cis.view(float).reshape(n, 1, size, 2),
            scratch.get("prod", (n, nk, size, 2)))


def _bounded(steps: np.ndarray, scratch: _Scratch) -> bool:
    """Whether every phase of the arcs steps = (c|b|a, K) (table steps) is below ``Y_MAX``: on
    t in [0, 1], |c + b t + a t^2/2| <= |c| + |b| + |a|/2 <= 2.5 max|coefficient| (False for a NaN
    or inf), so ``cis_steps`` can skip its check of every node (a pass over 3K, not nK, numbers)."""
    return bool(np.maximum.reduce(np.abs(steps, out=scratch.get("bound", steps.shape)), axis=None, initial=0.0) < Y_MAX / 4.0)


def _gl_phase(steps: np.ndarray, t: np.ndarray, t2h: np.ndarray, phase: np.ndarray, tmp: np.ndarray) -> None:
    """phase[n, j] = c + b t_n + a t_n^2/2 of the arcs steps = (c|b|a, K), in the table steps of
    :func:`clothoid.trig.cis_steps` (the coefficients already scaled by 1/h): (n, K), in place.

    t, t2h: the nodes and their t^2/2, (n, K) or (n, 1).  (e^{i phase} then comes from
    ``cis_steps``, cheaper than ``np.cos`` and ``np.sin`` on a large batch.)
    """
    c, b, a = steps
    np.multiply(t, b, out=phase)  # (node, arc)
    phase += c
    phase += np.multiply(t2h, a, out=tmp)


def _gl_sum(cis: np.ndarray, w: np.ndarray, out: np.ndarray, prod: np.ndarray) -> None:
    """out[k, j] = sum_n w[n, k] cis[n, j], in place: cis complex (n, K) = e^{i phase}.

    w: weights times t^k, (n, k, K, 2) or (n, k, 1, 1); out: float (k, K, 2), the real and
    imaginary parts (a complex array's floats).  The sum over the nodes runs along the leading
    axis: sequentially, in the order of the nodes, for every arc alike.
    """
    e = cis.view(float).reshape(*cis.shape, 2)[:, None]  # (node, 1, arc, cos|sin)
    np.add.reduce(np.multiply(e, w, out=prod), axis=0, out=out)


def _closed_m0(coef: np.ndarray) -> np.ndarray:
    """M_0 of the three arcs coef (3, 3, M) in closed form (clothoid.fresnel): complex (arc, M).

    As one call per problem: the closed form's series lengths follow the largest argument of a
    call, so a batched call would make a problem's last bits depend on the others
    (``clothoid.fresnel.m0_each``).
    """
    return m0_each(np.ascontiguousarray(coef.transpose(2, 0, 1))).T


# --------------------------------------------------------------------------------------------
# The normalized problem, the residual and Newton's step
# --------------------------------------------------------------------------------------------

_FIELDS = ("th0", "th1", "k0", "k1", "s0", "s1", "h0", "q0", "q1", "h1", "dd2", "e0", "f1", "s0k0", "s1k1")


class _Problem:
    """Normalized data of M problems and the constants of the Newton iteration (s0, s1 fixed).

    Fields are rows of one float array ``rows`` (field, M), so that taking problems is one index:
    th0, th1 (rad), k0, k1 (the curvatures times lambda), s0, s1 (the outer lengths, normalized),
    and products of them used in every step; ``cx``: s0, s1, h0, q0, q1 as complex rows (5, M),
    the factors of the complex products.
    """

    __slots__ = ("rows", "cx") + _FIELDS

    def __init__(self, rows: np.ndarray) -> None:
        self.rows = rows
        (self.th0, self.th1, self.k0, self.k1, self.s0, self.s1, self.h0, self.q0, self.q1, self.h1,
         self.dd2, self.e0, self.f1, self.s0k0, self.s1k1) = rows
        self.cx = rows[4:9].astype(complex)

    @classmethod
    def new(cls, th0, th1, k0, k1, s0, s1) -> "_Problem":
        rows = np.empty((len(_FIELDS), s0.size))
        r_th0, r_th1, r_k0, r_k1, r_s0, r_s1, h0, q0, q1, h1, dd2, e0, f1, s0k0, s1k1 = rows
        r_th0[:], r_th1[:], r_k0[:], r_k1[:], r_s0[:], r_s1[:] = th0, th1, k0, k1, s0, s1
        np.multiply(0.5, s0, out=h0)
        np.multiply(0.5, s1, out=h1)
        np.multiply(h0, s0, out=q0)  # s0^2 / 2
        np.multiply(s1, s1, out=q1)
        np.multiply(s0, k0, out=s0k0)
        np.multiply(s1, k1, out=s1k1)
        np.subtract(th1, th0, out=dd2)
        dd2 *= 2.0
        dd2 -= s0k0 + s1k1  # 2 D
        np.multiply(h0, k0, out=e0)
        e0 += th0  # thA = e0 + h0 u
        np.multiply(h1, k1, out=f1)
        np.subtract(th1, f1, out=f1)  # thB = f1 - h1 v
        return cls(rows)

    def take(self, idx: np.ndarray) -> "_Problem":
        """The problems idx (an index array)."""
        return _Problem(self.rows[:, idx])

    def join(self, other: "_Problem") -> "_Problem":
        """These problems followed by ``other``'s."""
        return _Problem(np.concatenate([self.rows, other.rows], axis=1))


def _arc_buffer(p: _Problem, coef: np.ndarray | None = None) -> tuple[np.ndarray, list]:
    """An array (``coef``, or a new one) for the arcs' coefficients of p's problems, its S0 c and b
    rows (th0, s0 K0) set, and its rows [c0, c1, c2, b0, b1, b2, a0, a1, a2] (views)."""
    coef = np.empty((3, 3, p.rows.shape[1])) if coef is None else coef
    coef[0, 0], coef[1, 0] = p.th0, p.s0k0
    return coef, [coef[q, i] for q in range(3) for i in range(3)]


def _arcs(p: _Problem, sm: np.ndarray, u: np.ndarray, buf: tuple | None = None) -> tuple[np.ndarray, tuple]:
    """v from the heading balance (1) and the arcs' phase coefficients coef (c|b|a, arc, M).

    ``buf``: an ``_arc_buffer`` to fill.  Returns (coef, (s1 + sM, v, s0 + sM)), the latter reused
    by the Jacobian.
    """
    s0m, den = p.rows[4:6] + sm  # s0 + sM, s1 + sM
    v = (p.dd2 - s0m * u) / den
    coef, (_, c1, c2, _, b1, b2, a0, a1, a2) = _arc_buffer(p) if buf is None else buf
    # S0: (th0, s0 K0, s0 u - s0 K0)
    np.multiply(p.s0, u, out=a0)
    a0 -= p.s0k0
    # SM, starting at thA: (e0 + h0 u, sM u, sM v - sM u)
    np.multiply(p.h0, u, out=c1)
    c1 += p.e0
    np.multiply(sm, u, out=b1)
    np.multiply(sm, v, out=a1)
    a1 -= b1
    # S1, starting at thB: (f1 - h1 v, s1 v, s1 K1 - s1 v)
    np.multiply(p.h1, v, out=c2)
    np.subtract(p.f1, c2, out=c2)
    np.multiply(p.s1, v, out=b2)
    np.subtract(p.s1k1, b2, out=a2)
    return coef, (den, v, s0m)


def _arc_slopes(coef: np.ndarray) -> np.ndarray:
    """Largest phase slope max |phi'(t)| = max(|b|, |a + b|) of each arc: (arc, M)."""
    return np.maximum(np.abs(coef[1]), np.abs(coef[2] + coef[1]))


def _lengths(s0: np.ndarray, sm: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """The arcs' lengths as complex rows (3, M), the factors of ``_residual``."""
    lc = np.empty((3, sm.size), complex)
    lc[0], lc[1], lc[2] = s0, sm, s1
    return lc


def _residual(lc: np.ndarray, m0: np.ndarray) -> np.ndarray:
    """F = s0 M_0(S0) + sM M_0(SM) + s1 M_0(S1) - 2 (complex; zero when the arcs reach P1), from
    the lengths lc (``_lengths``) and M_0 (arc, M); the three terms summed in that order."""
    f = np.add.reduce(lc * m0, axis=0)
    f -= 2.0
    return f


def _jacobian(p: _Problem, sm: np.ndarray, u: np.ndarray, aux: tuple, m: np.ndarray,
              smc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dF/dsM and dF/du from the quadrature moments m[arc][k], as (js, su): dF/dsM = js, dF/du = i su.

    Summing d(L M_0)/dq = L i (c_q M_0 + b_q M_1 + a_q M_2/2) + L_q M_0 (B&F 2015, Eq. 14) over
    the three arcs with g = dv/du = -(s0 + sM)/(s1 + sM), v_s = dv/dsM = -(u + v)/(s1 + sM) and
    W1 = s1^2 (M_1 - (M_0 + M_2)/2)(S1):

        dF/du  = i [s0^2/2 M_2(S0) + sM (s0/2 M_0 + sM (M_1 + (g - 1)/2 M_2))(SM) + g W1]
        dF/dsM = M_0(SM) + i [sM (u M_1 + (v - u + sM v_s)/2 M_2)(SM) + v_s W1]

    ``smc``: sM as complex (the factor of the complex products).  Returns complex (2, M): rows
    js, su.
    """
    den, v, s0m = aux
    ma, mm, mb = m
    _, _, h0, q0, q1 = p.cx
    g = -s0m / den
    v_s = -(u + v) / den
    w1 = q1 * (mb[1] - 0.5 * (mb[0] + mb[2]))
    jac = np.empty((2, sm.size), complex)
    np.add(q0 * ma[2] + smc * (h0 * mm[0] + smc * (mm[1] + (0.5 * g - 0.5) * mm[2])), g * w1, out=jac[1])  # su
    ss = smc * (u * mm[1] + (0.5 * (v - u + sm * v_s)) * mm[2]) + v_s * w1
    np.add(mm[0], 1j * ss, out=jac[0])  # js
    return jac


def _solve_2x2(jac: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The real (ds, du) with ds js + du (i su) = -r (r complex: two real equations), jac = (js, su).

    Cross with conj(i su) and conj(js), using Im(i z) = Re(z): with D = Re(conj(js) su),
    ds = -Re(conj(su) r) / D = Re(conj(su) r) / (-D) and du = Im(conj(js) r) / (-D).
    """
    cj = jac.conjugate()
    mdet = -(cj[0] * jac[1]).real
    cr = cj[::-1] * r  # conj(su) r, conj(js) r
    return cr[0].real / mdet, cr[1].imag / mdet


def _step(p: _Problem, sm: np.ndarray, u: np.ndarray, aux: tuple, m: np.ndarray,
          f: np.ndarray, smc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One safeguarded Newton step, J d = -F: sM at most halves, and u moves the joint heading by
    at most ~pi/4."""
    ds, du = _solve_2x2(_jacobian(p, sm, u, aux, m, smc), f)
    du_max = np.divide(0.5 * math.pi, aux[2])  # / (s0 + sM)
    ds += sm
    np.maximum(ds, 0.5 * sm, out=ds)
    np.maximum(du, -du_max, out=du)  # (np.clip's wrapper costs more than these two calls)
    np.minimum(du, du_max, out=du)
    du += u
    return ds, du


# --------------------------------------------------------------------------------------------
# Newton's method from both starts, the check, the closed-form fallback
# --------------------------------------------------------------------------------------------


class _Work:
    """The buffers of ``_newton`` for a set of runs (in ``scratch``): the arcs' coefficients (their
    constant S0 c and b rows set; or ``arcs``), the lengths as complex rows (s0, s1 set:
    ``_lengths``), the node counts."""

    __slots__ = ("arcs", "lc", "nodes")

    def __init__(self, p: _Problem, count: np.ndarray, scratch: _Scratch, arcs: tuple | None = None) -> None:
        size = count.shape[1]
        self.arcs = _arc_buffer(p, scratch.get("coef", (3, 3, size))) if arcs is None else arcs
        self.lc = scratch.get("lc", (3, size), complex)
        self.lc[0], self.lc[2] = p.cx[:2]
        self.nodes = _Nodes(count)


def _counts(p: _Problem, sm: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The node counts (arc, M) of the arcs at (sM, u)."""
    return nodes_each(_arc_slopes(_arcs(p, sm, u)[0]))


def _newton(p: _Problem, sm: np.ndarray, u: np.ndarray, count: np.ndarray, launch: tuple | None = None,
            first: tuple | None = None) -> tuple:
    """Newton on (sM, u) by quadrature, each arc with its own node count ``count`` (arc, M).

    A run is one problem iterated from one start.  Each iteration evaluates F at the current
    point and then steps; a run stops on an evaluation with |F| <= NEWTON_TOL (or a non-finite
    F: it never recovers), or after MAX_ITER evaluations, so F and M_0 returned belong to the
    returned point.  ``launch`` = (at, fallback start: ``_Fallback``): each run still iterating after
    its evaluation ``at`` gets a companion run, the same problem from the fallback start, which
    then iterates alongside (runs do not interact: see ``_newton_both``).  ``first``: the arcs at
    the start already made, (``_arc_buffer``, aux).  A finished run may stay in the arrays and go
    on stepping; nothing of it is used.

    Returns, per run (0..M-1 from the start, M + j the fallback run of problem j where launched),
    sM, u, F, M_0 (arc, runs) and the evaluation count, which problems got a fallback run, and
    the runs' arcs (3, 3, runs).
    """
    size = sm.size
    runs = 2 * size if launch is not None else size
    # (every run is recorded when it stops; the fallback slots of problems never launched stay unset)
    out_sm, out_u, out_f = np.empty(runs), np.empty(runs), np.empty(runs, complex)
    out_m0, out_it = np.empty((3, runs), complex), np.empty(runs, np.intp)
    out_coef = np.empty((3, 3, runs))
    launched = np.zeros(size, bool)
    run = np.arange(size)  # each run's id
    born = np.zeros(size, np.intp)  # the iteration after which it started (its evaluations: it - born)
    live = np.empty(size, bool)  # not finished
    live.fill(True)
    nlive = size
    scratch = _scratch()
    work = _Work(p, count, scratch, None if first is None else first[0])
    for it in range(1, 2 * MAX_ITER + 1):
        if first is not None:
            coef, aux = first[0][0], first[1]
            first = None
        else:
            coef, aux = _arcs(p, sm, u, work.arcs)
        m = _quad_moments(coef, work.nodes, 3, scratch)
        lc = work.lc
        lc[1] = sm
        f = _residual(lc, m[:, 0])
        going = np.abs(f) > NEWTON_TOL
        if it >= MAX_ITER:
            going &= it - born < MAX_ITER
        done = live > going  # live and not going on
        if done.any():
            fin = np.flatnonzero(done)
            if fin.size == live.size:  # all the runs here
                out_sm[run], out_u[run], out_f[run], out_m0[:, run], out_it[run] = sm, u, f, m[:, 0], it - born
                out_coef[:, :, run] = coef
            else:
                r = run[fin]
                out_sm[r], out_u[r], out_f[r], out_m0[:, r], out_it[r] = sm[fin], u[fin], f[fin], m[:, 0, fin], it - born[fin]
                out_coef[:, :, r] = coef[:, :, fin]
            live &= going
            nlive -= fin.size
            if not nlive:
                break
        sm, u = _step(p, sm, u, aux, m, f, lc[1])
        if launch is not None and it == launch[0]:  # companion runs from the fallback start
            loc = np.flatnonzero(live)
            j = run[loc]  # their problems (all runs are still from the start)
            launched[j] = True
            pj = p.take(loc)
            smj, uj = launch[1].at(j)
            p = p.join(pj)
            count = np.concatenate([count, _counts(pj, smj, uj)], axis=1)
            sm, u = np.concatenate([sm, smj]), np.concatenate([u, uj])
            run, born = np.concatenate([run, size + j]), np.concatenate([born, np.full(j.size, it)])
            live = np.concatenate([live, np.ones(j.size, bool)])
            nlive += j.size
            work = _Work(p, count, scratch)
        dead = live.size - nlive
        if dead >= COMPACT_MIN and 4 * dead >= live.size:  # drop the finished runs
            keep = np.flatnonzero(live)
            p, sm, u, count = p.take(keep), sm[keep], u[keep], count[:, keep]
            run, born, live = run[keep], born[keep], live[keep]
            work = _Work(p, count, scratch)
    scratch.trim()
    return out_sm, out_u, out_f, out_m0, out_it, launched, out_coef


def _newton_closed(p: _Problem, sm: np.ndarray, u: np.ndarray, max_iter: int) -> tuple:
    """The fallback: Newton with the closed-form residual (the Jacobian still by quadrature), for
    the few problems whose quadrature residual fails the check.  A problem stops on an evaluation
    with |F| <= CHECK_TOL.  Returns (sM, u, F, M_0 (arc, M), evaluations per problem)."""
    done = np.zeros(sm.size, bool)
    evals = np.zeros(sm.size, np.intp)
    f = m0 = None
    for it in range(1, max_iter + 1):
        coef, aux = _arcs(p, sm, u)
        m0_new = _closed_m0(coef)
        lc = _lengths(p.s0, sm, p.s1)
        f_new = _residual(lc, m0_new)
        if f is None:
            f, m0 = f_new, m0_new
        else:  # the finished problems keep their last evaluation
            f, m0 = np.where(done, f, f_new), np.where(done, m0, m0_new)
        evals[~done] = it
        done = done | (np.abs(f) <= CHECK_TOL)
        if it == max_iter or done.all():
            break
        m = _quad_moments(coef, _Nodes(nodes_each(_arc_slopes(coef))))
        step_sm, step_u = _step(p, sm, u, aux, m, f, lc[1])
        sm, u = np.where(done, sm, step_sm), np.where(done, u, step_u)
    return sm, u, f, m0, evals


def _check(p: _Problem, sm: np.ndarray, u: np.ndarray, f: np.ndarray, m0: np.ndarray,
           count: np.ndarray, coef: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The check after Newton (each run with its node counts ``count`` and its arcs ``coef`` at
    (sM, u)), in place: F by rules valid for the final arcs (GL_TABLE), the closed form beyond
    them, and, where |F| then misses CHECK_TOL although it is within NEAR_TOL, Newton on the
    closed-form residual.

    Returns (converged, extra evaluations) per run, and the arcs at the returned (sM, u) (None
    where the closed-form fallback moved some); sm, u, f and m0 are updated in place.
    """
    slopes = _arc_slopes(coef)
    too_long = p.s0 + sm + p.s1 > QUAD_LENGTH_MAX
    redo = np.isfinite(f) & (too_long | (slopes > SLOPE_BOUND[count]).any(axis=0))
    if redo.any():
        closed = redo & (too_long | (slopes > SLOPE_MAX).any(axis=0))
        quad = np.flatnonzero(redo & ~closed)
        if quad.size:  # more nodes
            m0[:, quad] = _quad_moments(coef[:, :, quad], _Nodes(nodes_each(slopes[:, quad])), 1)[:, 0]
        closed = np.flatnonzero(closed)
        if closed.size:  # beyond the table, or too long for the quadrature's error bound
            m0[:, closed] = _closed_m0(coef[:, :, closed])
        redo = np.flatnonzero(redo)
        f[redo] = _residual(_lengths(p.s0[redo], sm[redo], p.s1[redo]), m0[:, redo])
    af = np.abs(f)
    conv = af <= CHECK_TOL
    extra = np.zeros(sm.size, np.intp)
    if conv.all():
        return conv, extra, coef
    near = np.flatnonzero(~conv & (af <= NEAR_TOL))
    if near.size:  # nearly there: Newton on the closed-form residual, on those runs only
        smn, un, fn, m0n, itn = _newton_closed(p.take(near), sm[near], u[near], CLOSED_ITER)
        sm[near], u[near], f[near], m0[:, near], extra[near] = smn, un, fn, m0n, itn
        conv[near] = np.abs(fn) <= CHECK_TOL
        coef = None
    return conv, extra, coef


def _newton_both(p: _Problem, start: tuple, fallback: tuple) -> tuple:
    """Newton (with the check) from the start and, where that fails, from the fallback start.

    The result is that of running the two one after the other.  So that a few slow problems do
    not iterate alone twice in a row, a problem still iterating after FALLBACK_AT evaluations
    gets its fallback run at once, beside the first (``_newton``'s launch); the other failures
    get theirs afterwards.  Returns (sM, u, converged, M_0 (arc, M), evaluations per problem:
    both runs' where the fallback's result is used, the arcs at the returned (sM, u) or None).
    """
    size = p.th0.size
    buf = _arc_buffer(p)
    aux = _arcs(p, *start, buf)[1]
    count = nodes_each(_arc_slopes(buf[0]))
    sm, u, f, m0, evals, launched, arcs = _newton(p, *start, count, (FALLBACK_AT, fallback), (buf, aux))
    sm_s, u_s, f_s, m0_s, ev_s = sm[:size], u[:size], f[:size], m0[:, :size], evals[:size]  # (views)
    conv, extra, coef = _check(p, sm_s, u_s, f_s, m0_s, count, arcs[:, :, :size])
    ev_s += extra
    if conv.all():
        return sm_s, u_s, conv, m0_s, ev_s, coef
    j = np.flatnonzero(~conv & launched)  # the launched fallback runs' results where the start's failed
    if j.size:
        r = size + j
        pj = p.take(j)
        smj, uj, fj, m0j = sm[r], u[r], f[r], m0[:, r]
        convj, extraj, _ = _check(pj, smj, uj, fj, m0j, _counts(pj, *fallback.at(j)), arcs[:, :, r])
        sm_s[j], u_s[j], conv[j], m0_s[:, j] = smj, uj, convj, m0j
        ev_s[j] += evals[r] + extraj
        coef = None
    late = np.flatnonzero(~conv & ~launched)  # failures without a fallback run yet: theirs now
    if late.size:
        pl = p.take(late)
        sml, ul = fallback.at(late)
        count_l = _counts(pl, sml, ul)
        sml, ul, fl, m0l, evl, _, arcs_l = _newton(pl, sml, ul, count_l)
        convl, extral, _ = _check(pl, sml, ul, fl, m0l, count_l, arcs_l)
        sm_s[late], u_s[late], conv[late], m0_s[:, late] = sml, ul, convl, m0l
        ev_s[late] += evl + extral
        coef = None
    return sm_s, u_s, conv, m0_s, ev_s, coef


class _Fallback:
    """The fallback start (sM, u) of ``_initial_guess``, made for the problems that need it: the G1
    curve cut at s0 and L - s1, u the G1 curvature at s0."""

    __slots__ = ("sm", "ka", "kb", "s0", "length")

    def __init__(self, sm, ka, kb, s0, length) -> None:
        self.sm, self.ka, self.kb, self.s0, self.length = sm, ka, kb, s0, length

    def at(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sM, u) of the problems idx."""
        ka = self.ka[idx]
        return self.sm[idx], ka + (self.kb[idx] - ka) * (self.s0[idx] / self.length[idx])


def _initial_guess(th0: np.ndarray, th1: np.ndarray, k0: np.ndarray, k1: np.ndarray) -> tuple:
    """The start of Newton's method -> (s0, s1, start (sM, u), fallback start: ``_Fallback``).

    1. G1 guess: B&F 2015's A(th0, th1) (``clothoid.g1.guess_a``, no Newton step), the phase
       th0 + (delta - A) t + A t^2 (t in [0, 1]), and its length L = 2 / X_0 with X_0 by a
       6-node Gauss-Legendre sum (a fixed rule: the start depends smoothly on the problem).
    2. The outer lengths s0, s1 (B&F 2018's rule with Dmax, dmax: ``outer``) from the G1 end
       curvatures ka, kb.
    3. The start: sM = L - s0 - s1 and the u that gives the three arcs the G1 curve's mean
       heading (below).  The fallback start: the G1 curve cut at s0 and L - s1 (u = the G1
       curvature at s0).
    """
    delta = th1 - th0
    a = guess_a(th0, th1)
    kab = np.empty((2, delta.size))  # delta -+ A, then the G1 curvature at the start and at the end
    np.subtract(delta, a, out=kab[0])
    np.add(delta, a, out=kab[1])
    phase = th0[:, None] + _G1_T * (kab[0][:, None] + _G1_T * a[:, None])
    x0 = np.multiply(np.cos(phase), _G1_W, order="C").sum(axis=-1)  # (each row by itself)
    length = 2.0 / np.maximum(x0, 1e-3)  # chord 2
    kab /= length
    ka, kb = kab
    l3 = length / 3.0
    # the outer lengths s0, s1 by the paper's limits: turning by the curvature mismatch <= D_MIN,
    # total <= D_MAX (both ends in one pass)
    k_end = np.array((k0, k1))
    s01 = np.minimum(l3, 2.0 * D_MIN / np.maximum(np.abs(k_end - kab), 1e-300))
    s0, s1 = np.minimum(s01, 2.0 * D_MAX / np.maximum(np.abs(k_end) + np.abs(kab), 1e-300))
    sm = length - s0 - s1
    # u from the small-deflection linearization about the G1 curve: with the same length and a
    # heading error dth(s) = th_3arc(s) - th_G1(s) that varies slowly against the heading
    # itself, F ~ i e^{i th_mean} int dth ds, so ask for the same mean heading,
    # int th_3arc ds = int th_G1 ds.  Each arc contributes L_i (c + b/2 + a/6), the G1 curve
    # L (th0 + delta/2 - A/6); with thA, thB and v from the heading balance (1) the condition is
    # linear in u, and solving it (th0 drops out) gives
    #   u = [delta (3 s0 + sM - s1) - L A - s0 K0 (L + s0 + sM) + s1 K1 (s1 + sM)] / ((s0 + sM) L).
    u = delta * (3.0 * s0 + sm - s1) - length * a - s0 * k0 * (length + s0 + sm) + s1 * k1 * (s1 + sm)
    return s0, s1, (sm, u / ((s0 + sm) * length)), _Fallback(sm, ka, kb, s0, length)


def _solve(x0: np.ndarray, y0: np.ndarray, t0: np.ndarray, k0: np.ndarray,
           x1: np.ndarray, y1: np.ndarray, t1: np.ndarray, k1: np.ndarray,
           theta_max: tuple[float, float] | None = None) -> tuple:
    """The algorithm on 1-D arrays (each of length M, or 1 for a value shared by all problems):
    normalize, start, Newton from both starts with the check, the world frame.  ``theta_max``:
    max |t0| and max |t1| where the caller has them.

    Returns (ok (M,), fields (19, M): the segments' (x0, y0, theta0, kappa0, dkappa, length) * 3
    and the total length, evaluations per problem (M,)).
    """
    dx, dy = x1 - x0, y1 - y0
    d = np.hypot(dx, dy)
    phi = np.arctan2(dy, dx)
    # a large heading is reduced first, so that t - phi loses nothing
    t0_max, t1_max = (np.abs(t0).max(), np.abs(t1).max()) if theta_max is None else theta_max
    if t0_max > 64.0:
        t0 = np.where(np.abs(t0) > 64.0, wrap_angle(t0), t0)
    if t1_max > 64.0:
        t1 = np.where(np.abs(t1) > 64.0, wrap_angle(t1), t1)
    size = max(v.size for v in (x0, y0, t0, k0, x1, y1, t1, k1))
    th = np.empty((2, size))
    np.subtract(t0, phi, out=th[0])
    np.subtract(t1, phi, out=th[1])
    th0, th1 = th = wrap_angle(th)
    k0, k1, d = (v if v.size == size else np.broadcast_to(v, (size,)) for v in (k0, k1, d))
    scale = np.maximum(np.maximum(np.abs(x0), np.abs(y0)), np.maximum(np.abs(x1), np.abs(y1)))
    valid = d > 64.0 * 2.2e-16 * scale
    # both headings straight back along the chord: ill-posed (the solutions on either side of
    # this configuration differ: an S-curve, or ever larger loops), reported as no solution
    ahead = np.abs(th) < math.pi - 1e-12
    valid = valid & (ahead[0] | ahead[1])
    lam = 0.5 * d
    kk0, kk1 = k0 * lam, k1 * lam
    if not valid.all():  # replace invalid problems by a harmless one (finite iterations)
        lam = np.where(valid, lam, 1.0)
        th0, th1 = np.where(valid, th0, 0.0), np.where(valid, th1, 0.0)
        kk0, kk1 = np.where(valid, kk0, 0.0), np.where(valid, kk1, 0.0)

    s0, s1, start, fallback = _initial_guess(th0, th1, kk0, kk1)
    p = _Problem.new(th0, th1, kk0, kk1, s0, s1)
    sm, u, conv, m0, evals, coef = _newton_both(p, start, fallback)

    # world-frame segments: lengths scale by lambda, curvature by 1/lambda, sharpness 1/lambda^2
    if coef is None:
        coef = _arcs(p, sm, u)[0]
    fields = np.empty((19, size))
    seg = fields[:18].reshape(3, 6, size)  # (arc, x0|y0|theta0|kappa0|dkappa|length, problem)
    lengths = np.array((s0, sm, s1))
    big = np.multiply(lam, lengths, out=seg[:, 5])
    np.add(coef[0], phi, out=seg[:, 2])
    np.divide(coef[1], big, out=seg[:, 3])
    np.divide(coef[2], big * big, out=seg[:, 4])
    rot = lam * (np.cos(phi) + 1j * np.sin(phi))  # normalized -> world displacement
    pos = np.empty((4, size), complex)  # the arcs' start points, and the end
    pos[0] = x0 + 1j * y0  # (a shared start state broadcasts)
    np.multiply(rot, lengths * m0, out=pos[1:])
    np.add.accumulate(pos, axis=0, out=pos)  # (each point from the one before)
    seg[:, 0], seg[:, 1] = pos[:3].real, pos[:3].imag
    pos = pos[3]
    # end conditions, re-checked in the world frame (position from the checked M_0)
    c2, kap2, dk2, l2 = fields[14:18]
    th_end = c2 + l2 * (kap2 + 0.5 * dk2 * l2)
    k_end = kap2 + dk2 * l2
    ok = valid & conv
    ok &= np.abs(pos - (x1 + 1j * y1)) <= POS_TOL * d + 16 * 2.2e-16 * scale
    ok &= np.abs(wrap_angle(th_end - t1)) <= 1e-9
    ok &= np.abs(k_end - k1) * d <= 1e-9 * (1.0 + np.abs(k1) * d)
    total = s0 + sm + s1
    ok &= np.minimum.reduce(lengths, axis=0) > 0.0  # every arc's length (a NaN fails it)
    ok &= total <= 2.0 * MAX_LENGTH_RATIO
    np.multiply(lam, total, out=fields[18])
    return ok, fields, evals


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
        iterations: residual evaluations of the problem that needed the most (Newton's from
            both starts and the closed-form fallback's).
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

    def evaluate(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, theta, kappa) at arc length s (m) along the whole curve S0 + SM + S1.

        s broadcasts against the batch shape like :meth:`Clothoid.evaluate`; s < 0 extrapolates
        S0, s > length extrapolates S1.
        """
        s = as_real_array("s", s)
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
        x1, y1, theta1, kappa1: end point, heading, curvature.  Real numbers or arrays of them;
            all eight broadcast to one batch shape B (e.g. a shared start state against N end
            points).
    Returns:
        :class:`G2Result` of shape B (for eight scalars: ``ok`` a bool, the fields floats).
        ``ok`` is False, with NaN fields, where there is no valid solution: coincident end points,
        both headings pointing straight back along the chord, Newton not converged, a length over
        ``MAX_LENGTH_RATIO`` chords, or end conditions not met at the check (see the module
        docstring).  Every one reported ok meets the end conditions.  A problem's result is the
        same, to the last bit, alone or in any batch.  Headings in the result are reduced to
        one turn.
    Raises:
        ValueError: an argument that is not a real number or array of them (complex numbers and
            strings included), a non-finite argument, a heading beyond +-``MAX_ANGLE`` rad (1e9),
            or shapes that do not broadcast (the message names the argument).
    """
    arrs, shape = check_arrays(_NAMES, (x0, y0, theta0, kappa0, x1, y1, theta1, kappa1), broadcast=False)
    theta_max = (np.abs(arrs[2]).max(initial=0.0), np.abs(arrs[6]).max(initial=0.0))
    if max(theta_max) > MAX_ANGLE:
        check_angles(("theta0", "theta1"), (arrs[2], arrs[6]))
    if math.prod(shape) == 0:
        nan = np.full(shape, np.nan)
        seg = Clothoid._unchecked(*(nan.copy() for _ in range(6)))
        return G2Result((seg, seg, seg), np.zeros(shape, bool), nan, 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok, fields, evals = _solve(*flat_args(arrs, shape), theta_max)  # fields: 3 x 6 segment fields, total length
        ok &= np.isfinite(fields).all(axis=0)
    if not ok.all():
        fields[:, ~ok] = np.nan
    iterations = int(evals.max())
    if shape == ():  # eight scalars: Python floats and a bool
        vals = fields[:, 0].tolist()
        out = tuple(Clothoid._unchecked(*vals[6 * i : 6 * i + 6]) for i in range(3))
        return G2Result(out, bool(ok[0]), vals[18], iterations)
    fields = fields.reshape((19,) + shape)
    fields.flags.writeable = False  # and with it every row handed out below
    out = tuple(Clothoid._unchecked(*fields[6 * i : 6 * i + 6], readonly=True) for i in range(3))
    return G2Result(out, ok.reshape(shape), fields[18], iterations)
