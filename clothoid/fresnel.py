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

   Three regimes, chosen per element (always a >= 0 after the symmetry
   M_k(a, b, c) = conj(M_k(-a, -b, -c))):

   * a >= A_SMALL (large a): complete the square and use Fresnel integrals (B&F 2015, Eq. 12).
     To keep full accuracy when the vertex of the parabola t* = -b/a lies far outside [0, 1]
     (large z below), M_0 is written with the auxiliary functions, which removes the large,
     cancelling phase b^2/(2a) (see ``_m0_fresnel``).  M_1, M_2, ... follow from the
     integration-by-parts recurrence (B&F 2015, Eq. 13)

         a M_{k+1} = -i (e^{i phi(1)} - [k = 0] e^{i phi(0)}) + i k M_{k-1} - b M_k.

   * a < A_SMALL and |b| < B_SMALL: the double Taylor series in a and b

         M_k e^{-ic} = sum_{n, p} (i a/2)^n (i b)^p / (n! p! (k + 2n + p + 1)),

     one matrix product; exact (to rounding) at a = 0, including b = 0 (a straight line).

   * a < A_SMALL and |b| >= B_SMALL: M_0 by the Fresnel form above (accurate for any
     a >= 0 there, a = 0 included, because the vertex is far away); for k >= 1 the
     small-a series of B&F 2015 (Sec. 4, "asymptotic expansion for small a")

         M_k(a, b, c) = e^{ic} sum_n (i a/2)^n / n! * m_{k+2n}(b),  m_j(b) = int_0^1 t^j e^{ibt} dt,

     with m_j from the upward recurrence m_j = (e^{ib} - j m_{j-1}) / (ib), which is stable
     enough here because |b| >= B_SMALL and the terms carry the small weights (a/2)^n / n!.

Accuracy (tests/test_clothoid_fresnel.py, against mpmath): C, S to ~1e-16 absolute for
|z| <~ 1e3 (beyond, the limit is the conditioning of the input: dC/dz = cos(pi z^2/2));
M_0 to ~1e-15 absolute; M_1, M_2 to ~1e-14 absolute for |a|, |b| <= 100.
"""
from __future__ import annotations

import math

import numpy as np

from clothoid import _fresnel_tables as _tab

__all__ = ["fresnel_cs", "fresnel_aux", "generalized_fresnel"]

# ---------------------------------------------------------------------------------------------
# Normalized Fresnel integrals
# ---------------------------------------------------------------------------------------------

_W = _tab.PIECE_WIDTH
_ZA = _tab.Z_ASYMPTOTIC
_NPIECE = int(round(_ZA / _W))
_DEG = max(len(_tab.PIECE_F[0]), len(_tab.ASYM_P)) - 1


def _table(pieces, asym) -> np.ndarray:
    out = np.zeros((len(pieces) + 1, _DEG + 1))
    for i, row in enumerate(pieces):
        out[i, : len(row)] = row
    out[-1, : len(asym)] = asym
    return out


_F_TAB = _table(_tab.PIECE_F, _tab.ASYM_P)  # (9, 17): rows 0..7 pieces of [0, 4), row 8 z >= 4
_G_TAB = _table(_tab.PIECE_G, _tab.ASYM_Q)
_CENTRE = np.append((np.arange(_NPIECE) + 0.5) * _W, 0.0)
_POWERS = np.arange(_DEG + 1)


def fresnel_aux(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Auxiliary Fresnel functions f(z), g(z) for z >= 0 (A&S 7.3.5-7.3.6), ~2e-16 relative.

    Args:
        z: float array, z >= 0 (not checked), any shape; ``inf`` gives 0.
    Returns:
        (f, g), arrays of z's shape.  f(0) = g(0) = 1/2; f ~ 1/(pi z), g ~ 1/(pi^2 z^3).
    """
    z = np.asarray(z, dtype=float)
    asym = z >= _ZA
    idx = (np.fmin(z, _ZA) * (1.0 / _W)).astype(np.intp)  # piece index; 8 = asymptotic (z >= 4)
    za = np.where(asym, z, _ZA)
    v = 1.0 / (za * za)
    u = np.where(asym, (2.0 * _ZA * _ZA) * v - 1.0, (z - _CENTRE[idx]) * (2.0 / _W))
    upow = u[..., None] ** _POWERS  # (..., 17): local variable in [-1, 1], well conditioned
    f = np.einsum("...k,...k->...", _F_TAB[idx], upow)
    g = np.einsum("...k,...k->...", _G_TAB[idx], upow)
    f = np.where(asym, f / (math.pi * za), f)
    g = np.where(asym, g * (v / (math.pi**2 * za)), g)
    return f, g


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
    """
    t = np.asarray(t, dtype=float)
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

A_SMALL = 0.5  #: below this |a|, the small-a expansions are used
B_SMALL = 3.0  #: below this |b| (and |a| < A_SMALL), the double Taylor series is used
_NA = 13  # terms in a: (A_SMALL/2)^12 / 12! ~ 1e-16
_NB = 31  # terms in b: B_SMALL^30 / 30! ~ 8e-19
_SQRT_PI = math.sqrt(math.pi)


def _m0_fresnel(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """M_0(a, b, c) = int_0^1 exp(i(a/2 t^2 + b t + c)) dt for a >= 0 via Fresnel integrals.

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
    b^2/(2a) <= a/2 is harmless, so the first form is used.
    """
    a_safe = np.maximum(a, 1e-300)
    ra = np.sqrt(a_safe / math.pi)  # sqrt(a/pi)
    z0 = b / (_SQRT_PI * np.sqrt(a_safe))
    z1 = z0 + ra
    phi0 = c
    phi1 = 0.5 * a + b + c
    f, g = fresnel_aux(np.abs(np.stack([z0, z1])))
    scale = 1.0 / ra  # sqrt(pi/a)
    sgn = np.where(z0 >= 0.0, 1.0, -1.0)
    e0 = np.exp(1j * phi0)
    e1 = np.exp(1j * phi1)
    same = sgn * scale * ((g[0] + 1j * f[0]) * e0 - (g[1] + 1j * f[1]) * e1)
    straddle = (z0 < 0.0) & (z1 > 0.0)
    if np.any(straddle):
        # F(z1) - F(z0) with z0 < 0 < z1: F(z) = sign(z) ((1+i)/2 - (g + i f) e^{i pi z^2/2}).
        ez0 = np.exp(0.5j * math.pi * z0 * z0)
        ez1 = np.exp(0.5j * math.pi * z1 * z1)
        dF = (1 + 1j) - (g[1] + 1j * f[1]) * ez1 - (g[0] + 1j * f[0]) * ez0
        vert = scale * np.exp(1j * (c - b * b / (2.0 * a_safe))) * dF
        same = np.where(straddle, vert, same)
    return same


def _taylor_ab(nk: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """M_k e^{-ic} for k < nk by the double series sum (ia/2)^n (ib)^p / (n! p! (k+2n+p+1)).

    Returns a complex array of shape (nk, *a.shape).
    """
    pa = np.cumprod(np.concatenate([np.ones((1,) + a.shape), (0.5j * a) / _INV_N_A], axis=0), axis=0)
    pb = np.cumprod(np.concatenate([np.ones((1,) + b.shape), (1j * b) / _INV_N_B], axis=0), axis=0)
    # (nk, NA, NB) x (NB, ...) -> (nk, NA, ...)
    hb = np.tensordot(_HILB[:nk], pb, axes=([2], [0]))
    return np.einsum("kn...,n...->k...", hb, pa)


_INV_N_A = np.arange(1, _NA).reshape(-1, 1)
_INV_N_B = np.arange(1, _NB).reshape(-1, 1)
_KMAX = 8
_HILB = 1.0 / (
    np.arange(_KMAX)[:, None, None] + 2 * np.arange(_NA)[None, :, None] + np.arange(_NB)[None, None, :] + 1.0
)


def _series_a(nk: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """M_k e^{-ic}, k < nk, by the small-a series with upward-recurrence m_j(b); |b| >= B_SMALL."""
    jmax = nk - 1 + 2 * (_NA - 1)
    eib = np.exp(1j * b)
    ib = 1j * b
    m = [(eib - 1.0) / ib]
    for j in range(1, jmax + 1):
        m.append((eib - j * m[-1]) / ib)
    m = np.stack(m)  # (jmax+1, ...)
    wa = np.cumprod(np.concatenate([np.ones((1,) + a.shape), (0.5j * a) / _INV_N_A], axis=0), axis=0)
    out = [np.sum(wa * m[k : k + 2 * _NA : 2], axis=0) for k in range(nk)]
    return np.stack(out)


def generalized_fresnel(a, b, c, nk: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Generalized Fresnel integrals X_k, Y_k(a, b, c) = int_0^1 t^k cos|sin(a/2 t^2 + b t + c) dt.

    (Bertolazzi & Frego 2015, Eq. 9.)  For a clothoid arc of length L, a = dkappa L^2,
    b = kappa0 L, c = theta0 (all dimensionless / radians).

    Args:
        a, b, c: real scalars or arrays, broadcast together (shape ``B``).
        nk: number of moments, k = 0 .. nk-1 (1 <= nk <= 8).
    Returns:
        (X, Y): float arrays of shape (nk, *B).
    """
    if not 1 <= nk <= _KMAX:
        raise ValueError(f"nk must be in 1..{_KMAX}, got {nk}")
    a, b, c = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c)))
    neg = a < 0.0
    # M_k(a, b, c) = conj(M_k(-a, -b, -c)): work with a >= 0.
    a = np.where(neg, -a, a)
    b = np.where(neg, -b, b)
    c = np.where(neg, -c, c)
    m = _moments_nonneg(nk, a, b, c)
    x = m.real
    y = np.where(neg, -m.imag, m.imag)
    return x, y


def _moments_nonneg(nk: int, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Complex moments M_k(a, b, c), k < nk, for a >= 0; shape (nk, *a.shape)."""
    small_a = a < A_SMALL
    taylor = small_a & (np.abs(b) < B_SMALL)
    out = np.empty((nk,) + a.shape, dtype=complex)
    eic = np.exp(1j * c)
    rest = ~taylor
    if np.any(taylor):
        out[:, taylor] = _taylor_ab(nk, a[taylor], b[taylor]) * eic[taylor]
    if np.any(rest):
        ar, br, cr = a[rest], b[rest], c[rest]
        m0 = _m0_fresnel(ar, br, cr)
        out[0, rest] = m0
        if nk > 1:
            # large a: the recurrence a M_{k+1} = -i(t^k e^{i phi})|_0^1 + i k M_{k-1} - b M_k
            e1 = np.exp(1j * (0.5 * ar + br + cr))
            e0 = eic[rest]
            mk = [m0]
            big = ~small_a[rest]
            a_safe = np.where(big, ar, 1.0)
            for k in range(nk - 1):
                bnd = e1 - (e0 if k == 0 else 0.0)
                prev = mk[k - 1] if k >= 1 else 0.0
                mk.append((-1j * bnd + 1j * k * prev - br * mk[k]) / a_safe)
            rec = np.stack(mk[1:])
            sm = ~big
            if np.any(sm):
                ser = _series_a(nk, ar[sm], br[sm]) * np.exp(1j * cr[sm])
                rec[:, sm] = ser[1:]
            out[1:, rest] = rec
    return out
