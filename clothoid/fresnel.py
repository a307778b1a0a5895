"""Fresnel integrals and the generalized Fresnel integrals of a clothoid arc, in numpy.

Two families of functions live here.

1. The normalized Fresnel integrals (Abramowitz & Stegun 7.3.1-7.3.2, DLMF 7.2.7)

       C(z) = int_0^z cos(pi/2 u^2) du,        S(z) = int_0^z sin(pi/2 u^2) du,

   computed through the auxiliary functions f, g (A&S 7.3.5-7.3.6), which are smooth and
   do not oscillate, so a few polynomial pieces represent them to double precision
   (see ``_make_tables.py`` for how the pieces were made):

       C(z) = 1/2 + f(z) sin(pi z^2/2) - g(z) cos(pi z^2/2)
       S(z) = 1/2 - f(z) cos(pi z^2/2) - g(z) sin(pi z^2/2)          (z >= 0; C, S are odd)

2. The generalized Fresnel integrals of Bertolazzi & Frego, "G1 fitting with clothoids",
   Math. Methods Appl. Sci. 38 (2015), Eq. (9):

       X_k(a, b, c) = int_0^1 t^k cos(a/2 t^2 + b t + c) dt
       Y_k(a, b, c) = int_0^1 t^k sin(a/2 t^2 + b t + c) dt

   With M_k = X_k + i Y_k, a clothoid of length L starting at (x0, y0) with heading theta0,
   curvature kappa0 and sharpness dkappa (the paper's Eq. 1) ends at

       x(L) + i y(L) = x0 + i y0 + L * M_0(dkappa L^2, kappa0 L, theta0).

   Three regimes, chosen per element (a >= 0 after the symmetry M_k(a, b, c) =
   conj(M_k(-a, -b, -c)); the series of the first regime needs no symmetry, and a call whose
   elements are all in that regime is one pass of a few array operations):

   * a < A_TAYLOR (= 1) and |b + a/2| < B_SMALL (= 3), i.e. short arcs and gentle turns: the
     double Taylor series in a and b about the middle of [0, 1] (``_taylor_ab``; odd terms vanish
     there and the terms shrink like (a/8)^n/n! (b/2)^p/p!), one matrix product; exact (to
     rounding) at a = 0 and b = 0 (a straight line), and smooth as a -> 0.

   * otherwise M_0 by completing the square, via Fresnel integrals (B&F 2015, Eq. 12).  To keep
     full accuracy when the vertex of the parabola t* = -b/a lies far outside [0, 1], M_0 is
     written with the auxiliary functions, which removes the large, cancelling phase b^2/(2a)
     (``_m0_fresnel``); this form is accurate for any a >= 0 there, a = 0 (circular arcs)
     included.  For k >= 1:

     - a >= A_SMALL (= 1/2): the integration-by-parts recurrence (B&F 2015, Eq. 13)

           a M_{k+1} = -i (e^{i phi(1)} - [k = 0] e^{i phi(0)}) + i k M_{k-1} - b M_k;

     - a < A_SMALL (then |b| >= ~2.5): the small-a series of B&F 2015 (Sec. 4)

           M_k(a, b, c) = e^{ic} sum_n (i a/2)^n / n! m_{k+2n}(b),  m_j(b) = int_0^1 t^j e^{ibt} dt,

       with m_j from the upward recurrence m_j = (e^{ib} - j m_{j-1}) / (ib), stable enough
       here because |b| is not small and the terms carry the small weights (a/2)^n / n!.

Accuracy (tests/test_clothoid_fresnel.py, against mpmath): C, S to ~1e-16 absolute for
|z| <~ 1e3 (beyond, the limit is the conditioning of the input: dC/dz = cos(pi z^2/2));
M_0 and M_1 to ~1e-15 absolute; M_2 to ~5e-14 (worst near a = 1/2 with large |b|).
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from clothoid import _fresnel_tables as _tab
from clothoid._args import as_real_array

__all__ = ["fresnel_cs", "fresnel_aux", "generalized_fresnel", "moments"]

# ---------------------------------------------------------------------------------------------
# Normalized Fresnel integrals
# ---------------------------------------------------------------------------------------------

_W = _tab.PIECE_WIDTH
_ZA = _tab.Z_ASYMPTOTIC
_NPIECE = int(round(_ZA / _W))
_NCOEF = len(_tab.PIECE_F[0])
# (piece, f|g, coefficient): rows 0.._NPIECE-1 are the pieces of [0, Z_A), the last row z >= Z_A
_TAB = np.array(
    [[pf, pg] for pf, pg in zip(_tab.PIECE_F, _tab.PIECE_G)] + [[_tab.ASYM_P, _tab.ASYM_Q]], dtype=float
)
_CENTRE = np.append((np.arange(_NPIECE) + 0.5) * _W, 0.0)


def _pow_rows(u: np.ndarray, n: int) -> np.ndarray:
    """u^0 .. u^(n-1) stacked on a new first axis, by doubling: u^(k+j) = u^j u^k (log2 n calls).

    (For a few values a running product, one call, is cheaper than the doubling's log2 n calls.)
    """
    p = np.empty((n,) + u.shape)
    p[0] = 1.0
    if u.size * n <= 512:
        p[1:] = u
        return np.multiply.accumulate(p, axis=0, out=p)
    p[1] = u
    k = 2  # rows 0..k-1 hold u^0..u^(k-1)
    while k < n:
        m = min(k - 1, n - k)
        np.multiply(p[1 : 1 + m], p[k - 1], out=p[k : k + m])
        k += m
    return p


def fresnel_aux(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Auxiliary Fresnel functions f(z), g(z) for z >= 0 (A&S 7.3.5-7.3.6), ~3e-16 relative.

    Args:
        z: float array, z >= 0 (not checked), any shape; ``inf`` gives 0.
    Returns:
        (f, g), arrays of z's shape.  f(0) = g(0) = 1/2; f ~ 1/(pi z), g ~ 1/(pi^2 z^3).
    """
    z = np.asarray(z, dtype=float)
    shape = z.shape
    z = z.ravel()
    asym = z >= _ZA
    idx = (np.fmin(z, _ZA) * (1.0 / _W)).astype(np.intp)  # piece index; the last = asymptotic
    za = np.where(asym, z, _ZA)
    v = 1.0 / (za * za)
    u = np.where(asym, (2.0 * _ZA * _ZA) * v - 1.0, (z - _CENTRE[idx]) * (2.0 / _W))  # in [-1, 1]
    fg = np.einsum("njk,kn->jn", _TAB[idx], _pow_rows(u, _NCOEF))  # (f|g, n)
    f = np.where(asym, fg[0] / (math.pi * za), fg[0])
    g = np.where(asym, fg[1] * (v / (math.pi**2 * za)), fg[1])
    return f.reshape(shape), g.reshape(shape)


# Maclaurin series for |z| < 0.5 (relative accuracy near 0):
#   C(z) = sum_n (-1)^n (pi/2)^{2n} z^{4n+1} / ((2n)! (4n+1)),
#   S(z) = sum_n (-1)^n (pi/2)^{2n+1} z^{4n+3} / ((2n+1)! (4n+3))       (A&S 7.3.11-7.3.13)
_NSER = 8
_SER_C = np.array([(-1) ** n * (math.pi / 2) ** (2 * n) / (math.factorial(2 * n) * (4 * n + 1)) for n in range(_NSER)])
_SER_S = np.array(
    [(-1) ** n * (math.pi / 2) ** (2 * n + 1) / (math.factorial(2 * n + 1) * (4 * n + 3)) for n in range(_NSER)]
)


def _half_pi_z2_mod(z: np.ndarray) -> np.ndarray:
    """pi/2 * z^2 reduced modulo 2*pi without the rounding error of forming z^2 (z >= 0).

    z is split as zh + zl with zh carrying 26 bits (Dekker 1971), so zh^2 and 2 zh zl are
    exact; each is reduced modulo 4 exactly (fmod is exact) before multiplying by pi/2.
    """
    zc = np.minimum(z, 1e15)  # beyond, f, g < 3e-16: the phase no longer matters
    big = zc * 134217729.0  # 2^27 + 1
    zh = big - (big - zc)
    zl = zc - zh
    r = np.fmod(zh * zh, 4.0) + np.fmod(2.0 * zh * zl, 4.0) + zl * zl
    return (0.5 * math.pi) * r


def fresnel_cs(t) -> tuple[np.ndarray, np.ndarray]:
    """Normalized Fresnel integrals C(t) = int_0^t cos(pi/2 u^2) du and S(t) (same with sin).

    Note the order: (C, S), unlike ``scipy.special.fresnel`` which returns (S, C).

    Args:
        t: real scalar or array of any shape (dimensionless).  +-inf gives +-1/2, nan gives nan.
    Returns:
        (C, S): float arrays of t's shape (0-d for a scalar), ~1e-16 absolute error.
    Raises:
        ValueError: t is not a real number or array of them (complex numbers and strings
            included), or is an integer beyond the float range (the message names t).
    """
    t = as_real_array("t", t)
    z = np.abs(t)
    f, g = fresnel_aux(z)
    ph = _half_pi_z2_mod(z)
    cph, sph = np.cos(ph), np.sin(ph)
    c = 0.5 + f * sph - g * cph
    s = 0.5 - f * cph - g * sph
    small = z < 0.5
    if np.any(small):
        z4 = z * z * z * z
        zp = z4[..., None] ** np.arange(_NSER)
        c = np.where(small, z * (zp @ _SER_C), c)
        s = np.where(small, z * z * z * (zp @ _SER_S), s)
    inf = np.isinf(z)
    if np.any(inf):
        c = np.where(inf, 0.5, c)
        s = np.where(inf, 0.5, s)
    sign = np.sign(t)
    return sign * c, sign * s


# ---------------------------------------------------------------------------------------------
# Generalized Fresnel integrals
# ---------------------------------------------------------------------------------------------

A_SMALL = 0.5  #: below this |a| (and |b| >= B_SMALL), the small-a series gives M_1, M_2, ...
A_TAYLOR = 1.0  #: below this |a| and ...
B_SMALL = 3.0  #: ... below this |b|, the double Taylor series is used
_NA = 18  # terms in a: (A_TAYLOR/2)^17 / 17! ~ 2e-18
_NB = 31  # terms in b: B_SMALL^30 / 30! ~ 8e-19
_KMAX = 8
_SQRT_PI = math.sqrt(math.pi)

# Double Taylor series about the middle of the arc.  With t = 1/2 + tau the phase is
#   phi = phi_m + b_m tau + a tau^2 / 2,   phi_m = c + b/2 + a/8,   b_m = b + a/2,
# and I_j = int_{-1/2}^{1/2} tau^j e^{i(b_m tau + a tau^2/2)} dtau
#         = sum_{n,p} (i a/2)^n (i b_m)^p / (n! p!) mu_{j+2n+p},   mu_m = int tau^m = (1/2)^m/(m+1), m even
# (0 for odd m), so the terms shrink like (a/8)^n/n! (b_m/2)^p/p!: few terms for |a| < 1, |b_m| < 3.
# Then M_k = e^{i phi_m} sum_j C(k, j) (1/2)^(k-j) I_j.  The powers of i go into two real tables.
_IPOW_RE = np.array([1.0, 0.0, -1.0, 0.0])
_IPOW_IM = np.array([0.0, 1.0, 0.0, -1.0])
_J = np.arange(_KMAX)[:, None, None] + 2 * np.arange(_NA)[None, :, None] + np.arange(_NB)  # j + 2n + p
_MU = np.where(_J % 2 == 0, 0.5**_J / (_J + 1.0), 0.0)
_NP = (np.arange(_NA)[:, None] + np.arange(_NB)) % 4
_HRE = _MU * _IPOW_RE[_NP]  # (j, n, p)
_HIM = _MU * _IPOW_IM[_NP]
_BINOM = np.array([[math.comb(k, j) * 0.5 ** (k - j) if j <= k else 0.0 for j in range(_KMAX)] for k in range(_KMAX)])
_FAC_A = np.array([0.5**n / math.factorial(n) for n in range(_NA)])[:, None]  # (1/2)^n / n!
_FAC_B = np.array([1.0 / math.factorial(p) for p in range(_NB)])[:, None]  # 1 / p!

# Truncation: with N terms the first omitted term of sum_n x^n / n! is x^N / N!; the largest x
# for which that is below 2^-56 (~1.4e-17), for N = 0, 1, ... (the batch's max picks N).
_TRUNC = np.array([math.exp((math.lgamma(n + 1) - 56 * math.log(2.0)) / n) if n else 0.0 for n in range(40)])


_TRUNC_LIST = _TRUNC.tolist()
# (a, b_m, phi_m) = _MID @ (c, b, a): the sharpness, and the phase slope and phase at t = 1/2
_MID = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.5], [1.0, 0.5, 0.125]])
_ONE_I = np.array([[1.0], [1j]])
# with the factorials folded in: sum_{n,p} a^n b_m^p H2[., j, n, p] = (Re, Im) I_j
_H2 = np.stack([_HRE, _HIM]) * _FAC_A[:, :1] * _FAC_B[:, 0]  # (re/im, j, n, p)


def _terms(xmax: float, nmax: int) -> int:
    return min(nmax, max(2, bisect.bisect_left(_TRUNC_LIST, xmax)))


def _taylor_ab(nk: int, mid: np.ndarray, amax: float, bmax: float) -> np.ndarray:
    """M_k = X_k + i Y_k, k < nk, by the double series about the arc's middle; (nk, n) complex.

    mid: rows (a, b_m, phi_m), (3, n); amax, bmax: the largest |a|, |b_m| (they set the number
    of terms).  Any sign of a (the series does not need a >= 0).
    """
    na = _terms(0.125 * amax, _NA)
    nb = _terms(0.5 * bmax, _NB)
    pw = _pow_rows(mid[:2], max(na, nb))  # (N, 2, n): a^n and b_m^p
    q = np.matmul(_H2[:, :nk, :na, :nb], pw[:nb, 1])  # (re/im, j, n, elements)
    rot = np.exp(1j * mid[2]) * _ONE_I  # e^{i phi_m}, i e^{i phi_m}
    ri = np.einsum("rjnm,nm->rjm", q, pw[:na, 0])  # (re/im, j, elements): I_j
    m = np.einsum("rjm,rm->jm", ri, rot)  # e^{i phi_m} I_j
    return _BINOM[:nk, :nk] @ m if nk > 1 else m


def _m0_fresnel(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X_0, Y_0)(a, b, c) for a >= 0 via Fresnel integrals (1-D arrays).

    Completing the square, a/2 t^2 + b t = pi/2 z(t)^2 - b^2/(2a) with z(t) = (a t + b)/sqrt(pi a),
    so (B&F 2015, Eq. 12)

        M_0 = sqrt(pi/a) e^{i(c - b^2/(2a))} [F(z1) - F(z0)],   F = C + iS,
        z0 = b / sqrt(pi a),   z1 = (a + b) / sqrt(pi a).

    For z >= 0, F(z) = (1+i)/2 - (g(z) + i f(z)) e^{i pi z^2/2} (A&S 7.3.9-7.3.10), and
    pi z(t)^2/2 + c - b^2/(2a) = phi(t) = a/2 t^2 + b t + c, hence when z0, z1 have the same
    sign s (the vertex t* = -b/a is outside [0, 1])

        M_0 = s sqrt(pi/a) [(g(|z0|) + i f(|z0|)) e^{i phi(0)} - (g(|z1|) + i f(|z1|)) e^{i phi(1)}],

    free of the large phase b^2/(2a) and accurate even as a -> 0 (then it tends to
    (e^{i(b+c)} - e^{ic}) / (ib)).  When the vertex is inside [0, 1], |b| <= a and the phase
    b^2/(2a) <= a/2 is harmless, so the first form is used there.
    """
    sa = np.sqrt(np.maximum(a, 1e-300))
    z0 = b / (_SQRT_PI * sa)
    z1 = z0 + sa * (1.0 / _SQRT_PI)
    n = a.size
    f, g = fresnel_aux(np.abs(np.concatenate([z0, z1])))
    ph = np.concatenate([c, 0.5 * a + b + c])  # phi(0), phi(1)
    cp, sp = np.cos(ph), np.sin(ph)
    scale = np.where(z0 >= 0.0, _SQRT_PI, -_SQRT_PI) / sa  # s sqrt(pi/a)
    # (g + i f) e^{i phi} = (g cos - f sin) + i (g sin + f cos)
    re = g * cp - f * sp
    im = g * sp + f * cp
    x = scale * (re[:n] - re[n:])
    y = scale * (im[:n] - im[n:])
    straddle = (z0 < 0.0) & (z1 > 0.0)
    if straddle.any():
        # z0 < 0 < z1: F(z1) - F(z0) = (1+i) - (g1 + i f1) e^{i pi z1^2/2} - (g0 + i f0) e^{i pi z0^2/2}
        i = np.flatnonzero(straddle)
        q0, q1 = 0.5 * math.pi * z0[i] ** 2, 0.5 * math.pi * z1[i] ** 2
        f0, g0, f1, g1 = f[i], g[i], f[n + i], g[n + i]
        dre = 1.0 - (g1 * np.cos(q1) - f1 * np.sin(q1)) - (g0 * np.cos(q0) - f0 * np.sin(q0))
        dim = 1.0 - (g1 * np.sin(q1) + f1 * np.cos(q1)) - (g0 * np.sin(q0) + f0 * np.cos(q0))
        ps = c[i] - b[i] ** 2 / (2.0 * a[i])
        sc = _SQRT_PI / sa[i]
        x[i] = sc * (dre * np.cos(ps) - dim * np.sin(ps))
        y[i] = sc * (dre * np.sin(ps) + dim * np.cos(ps))
    return x, y


def _series_a(nk: int, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X_k, Y_k), k < nk, by the small-a series with upward-recurrence m_j(b); |b| >= B_SMALL."""
    na = _terms(0.5 * float(a.max()), _NA)
    jmax = nk - 1 + 2 * (na - 1)
    eib = np.exp(1j * b)
    ib = 1j * b
    m = [(eib - 1.0) / ib]
    for j in range(1, jmax + 1):
        m.append((eib - j * m[-1]) / ib)
    m = np.stack(m)  # (jmax+1, n)
    wa = _pow_rows(a, na) * (_FAC_A[:na] * (1j ** np.arange(na))[:, None])  # (i a/2)^n / n!
    out = np.stack([np.sum(wa * m[k : k + 2 * na : 2], axis=0) for k in range(nk)]) * np.exp(1j * c)
    return out.real, out.imag


def _recurrence(nk: int, a, b, c, x0, y0):
    """M_1.. from M_0 by a M_{k+1} = -i (t^k e^{i phi})|_0^1 + i k M_{k-1} - b M_k (a > 0)."""
    m0 = x0 + 1j * y0
    e1 = np.exp(1j * (0.5 * a + b + c))
    e0 = np.exp(1j * c)
    mk = [m0]
    for k in range(nk - 1):
        bnd = e1 - e0 if k == 0 else e1
        prev = mk[k - 1] if k >= 1 else 0.0
        mk.append((-1j * bnd + 1j * k * prev - b * mk[k]) / a)
    out = np.stack(mk)
    return out.real, out.imag


def generalized_fresnel(a, b, c, nk: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Generalized Fresnel integrals X_k, Y_k(a, b, c) = int_0^1 t^k cos|sin(a/2 t^2 + b t + c) dt.

    (Bertolazzi & Frego 2015, Eq. 9.)  For a clothoid arc of length L, a = dkappa L^2,
    b = kappa0 L, c = theta0 (all dimensionless / radians).

    Args:
        a, b, c: real scalars or arrays, broadcast together (shape ``B``); NaN gives NaN.
        nk: number of moments, k = 0 .. nk-1 (1 <= nk <= 8).
    Returns:
        (X, Y): float arrays of shape (nk, *B).
    Raises:
        ValueError: nk out of range, or a, b or c not a real number or array of them (complex
            numbers and strings included; the message names the argument).
    """
    if not 1 <= nk <= _KMAX:
        raise ValueError(f"nk must be in 1..{_KMAX}, got {nk}")
    a, b, c = (as_real_array(name, v) for name, v in (("a", a), ("b", b), ("c", c)))
    shape = a.shape
    if b.shape != shape or c.shape != shape:
        shape = np.broadcast_shapes(a.shape, b.shape, c.shape)
        a, b, c = (np.broadcast_to(v, shape) for v in (a, b, c))
    m = moments(nk, np.array([c.ravel(), b.ravel(), a.ravel()])).reshape((nk,) + shape)
    return m.real.copy(), m.imag.copy()


def moments(nk: int, coef: np.ndarray) -> np.ndarray:
    """M_k = X_k + i Y_k, k < nk, of the phases c + b t + a t^2/2: (nk, n) complex.

    coef: float array (3, n), rows (c, b, a).  The engine behind :func:`generalized_fresnel`,
    without its conversions and checks (for the fits, which call it on arrays they built).
    """
    if coef.shape[1] == 0:
        return np.empty((nk, 0), complex)
    mid = _MID @ coef
    amax, bmax = np.abs(mid[:2]).max(axis=1).tolist()
    if amax < A_TAYLOR and bmax < B_SMALL:  # all in the series regime (short arcs, gentle turns)
        return _taylor_ab(nk, mid, amax, bmax)
    c, b, a = coef
    # M_k(a, b, c) = conj(M_k(-a, -b, -c)): work with a >= 0
    neg = a < 0.0
    anyneg = bool(neg.any())
    if anyneg:
        sgn = np.where(neg, -1.0, 1.0)
        a, b, c = a * sgn, b * sgn, c * sgn
        mid = mid * sgn
    small_a = a < A_SMALL
    taylor = (a < A_TAYLOR) & (np.abs(mid[1]) < B_SMALL)
    x = np.empty((nk, a.size))
    y = np.empty((nk, a.size))
    rest = slice(None)
    if taylor.any():
        it = np.flatnonzero(taylor)
        midt = mid[:, it]
        mt = _taylor_ab(nk, midt, *np.abs(midt[:2]).max(axis=1).tolist())
        x[:, it], y[:, it] = mt.real, mt.imag
        rest = np.flatnonzero(~taylor)
    ar, br, cr = a[rest], b[rest], c[rest]
    x0, y0 = _m0_fresnel(ar, br, cr)
    x[0, rest], y[0, rest] = x0, y0
    if nk > 1:
        big = ~small_a[rest]
        xs = np.empty((nk - 1, ar.size))
        ys = np.empty((nk - 1, ar.size))
        if big.any():
            ib = np.flatnonzero(big)
            xr, yr = _recurrence(nk, ar[ib], br[ib], cr[ib], x0[ib], y0[ib])
            xs[:, ib], ys[:, ib] = xr[1:], yr[1:]
        if not big.all():
            ism = np.flatnonzero(~big)
            xr, yr = _series_a(nk, ar[ism], br[ism], cr[ism])
            xs[:, ism], ys[:, ism] = xr[1:], yr[1:]
        if isinstance(rest, slice):
            x[1:], y[1:] = xs, ys
        else:
            x[1:, rest], y[1:, rest] = xs, ys
    if anyneg:
        y *= sgn
    return x + 1j * y


#: arcs per call of ``_m0_fresnel`` in ``m0_each``: its 2 z values per arc times _NCOEF within
#: _pow_rows' running-product size (the path a single call of ``moments`` takes)
_EACH_CHUNK = 512 // (2 * _NCOEF)


def m0_each(coef: np.ndarray) -> np.ndarray:
    """M_0 of G separate calls of :func:`moments` at once: ``m0_each(coef)[g]`` is
    ``moments(1, coef[g])[0]`` to the last bit; coef (G, 3, n) (rows c, b, a), complex (G, n).

    For a caller whose results must not depend on the batch around a problem (the G2 fit's check,
    one call per problem): each call's regimes and series lengths are its own, as in ``moments``;
    the elements of every call that take the Fresnel form go through it together (elementwise, in
    chunks small enough that its powers are running products, as for one call's few elements),
    and the series regime is evaluated call by call.
    """
    g_size, _, n = coef.shape
    mid = _MID @ coef  # (G, 3, n): each call's own product
    am = np.abs(mid[:, :2]).max(axis=2)  # (G, 2): each call's largest |a|, |b_m|
    out = np.empty((g_size, n), complex)
    series = (am[:, 0] < A_TAYLOR) & (am[:, 1] < B_SMALL)  # all in the series regime
    for g in np.flatnonzero(series):
        out[g] = _taylor_ab(1, mid[g], *am[g].tolist())[0]
    rest = np.flatnonzero(~series)
    if not rest.size:
        return out
    c, b, a = coef[rest].transpose(1, 0, 2)  # (G', n) each
    sgn = np.where(a < 0.0, -1.0, 1.0)  # (a call without a < 0 is unchanged: x * 1 = x)
    a, b, c = a * sgn, b * sgn, c * sgn
    mid = mid[rest] * sgn[:, None, :]
    taylor = (a < A_TAYLOR) & (np.abs(mid[:, 1]) < B_SMALL)
    x = np.empty(a.shape)
    y = np.empty(a.shape)
    for i in np.flatnonzero(taylor.any(axis=1)):
        it = np.flatnonzero(taylor[i])
        midt = mid[i][:, it]
        mt = _taylor_ab(1, midt, *np.abs(midt[:2]).max(axis=1).tolist())
        x[i, it], y[i, it] = mt.real[0], mt.imag[0]
    fres = np.flatnonzero(~taylor)  # (flat indices into (G', n))
    ar, br, cr = a.ravel()[fres], b.ravel()[fres], c.ravel()[fres]
    xf, yf = x.reshape(-1), y.reshape(-1)  # (views)
    for lo in range(0, fres.size, _EACH_CHUNK):
        part = slice(lo, lo + _EACH_CHUNK)
        xf[fres[part]], yf[fres[part]] = _m0_fresnel(ar[part], br[part], cr[part])
    y *= sgn
    out[rest] = x + 1j * y
    return out
