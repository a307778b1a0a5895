"""cos and sin of a float64 array together, as e^{i phi}: a table and a short Taylor series.

NumPy evaluates float64 ``cos`` and ``sin`` one element at a time through the C library (on
x86-64 without AVX-512), and the G2 fit's quadrature (:mod:`clothoid.g2`) spent most of its
time there.  This is the classical table-driven method (P. T. P. Tang, "Table-driven
implementation of the exponential function in IEEE floating-point arithmetic", ACM TOMS 15
(1989) 144-157; J.-M. Muller, "Elementary Functions: Algorithms and Implementation", 3rd ed.,
Birkhauser 2016, on table-based methods and range reduction), written as a dozen whole-array
NumPy operations, so that it pays where an array has more than about a thousand elements
(``docs/benchmarks.md`` has the figures).

The phase is given in table steps, y = phi / h with h = 2 pi / N (N = :data:`TABLE_SIZE`), so the
caller folds 1/h into its own coefficients and the reduction below is exact:

    j = rint(y),   r = y - j  (exact: Sterbenz),   |r| <= 1/2,   d = h r  (radians, |d| <= pi/N)

    e^{i phi} = e^{i h j} e^{i d} = T_j (1 + z),   T_j = cos(h j) + i sin(h j)  (the table),
    z = (cos d - 1) + i sin d,
    cos d - 1 = d^2 (d^2/24 - 1/2)        (Taylor; the first term left out, d^6/720 < 1.2e-18)
    sin d     = d + d d^2 (d^2/120 - 1/6)  (relative error of the truncation d^6/5040 < 2e-19)

(evaluated in r, with the powers of h folded into the coefficients), and the result is
T_j + T_j z, a small correction (|z| < 5e-3) added to a correctly rounded table entry: its error
is within about one unit in the last place (tested against mpmath).

``rint`` and ``j mod N`` come from one addition: for |y| < 2^51, y + 1.5 * 2^52 rounds (to
nearest even) to 1.5 * 2^52 + j exactly, whose significand bits are 2^51 + j, so
``view(int64) & (N - 1)`` is the table index (N is a power of two, so 2^51 is 0 mod N).  That needs |y| < :data:`Y_MAX`; an element beyond
it (|phi| > about 6.9e12 rad) is computed by ``np.cos`` / ``np.sin`` of h y instead.  NaN and
+-inf give NaN.  Each element's result depends on its own y only, whatever the array around it.

The table (``clothoid/_trig_table.py``) holds cos(2 pi j / N) for j = 0..N/4, made with mpmath
by ``python -m clothoid._make_tables``; the full cos and sin tables follow by the exact
symmetries cos(pi - x) = -cos x, cos(2 pi - x) = cos x and sin x = cos(x - pi/2).
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from clothoid._trig_table import QUARTER_COS, TABLE_SIZE

#: radians per table step, h = 2 pi / N
STEP = 2.0 * math.pi / TABLE_SIZE
#: table steps per radian, 1 / h (what a caller multiplies its phase coefficients by)
STEPS_PER_RADIAN = TABLE_SIZE / (2.0 * math.pi)
#: |y| below which the one-addition reduction is exact (2^50 leaves a margin below 2^51)
Y_MAX = 2.0**50
_BIAS = 1.5 * 2.0**52
#: the Taylor coefficients in table steps (d = h r), cos d - 1 (real) and sin d (imaginary):
#: cos d - 1 = r^2 (h^4/24 r^2 - h^2/2),  sin d = r (h + r^2 (h^5/120 r^2 - h^3/6))
_P1 = complex(STEP**2 / 2.0, STEP**3 / 6.0)
_P2 = complex(STEP**4 / 24.0, STEP**5 / 120.0)


def _table() -> np.ndarray:
    """T_j = cos(h j) + i sin(h j), j = 0..N-1 (complex), from the quarter-wave cosines."""
    n, q = TABLE_SIZE, TABLE_SIZE // 4
    quarter = np.array(QUARTER_COS, dtype=float)  # cos(h j), j = 0..N/4
    half = np.concatenate([quarter, -quarter[-2::-1]])  # j = 0..N/2: cos(pi - x) = -cos x
    cos = np.concatenate([half, half[-2:0:-1]])  # j = 0..N-1: cos(2 pi - x) = cos x
    sin = np.roll(cos, q)  # sin(h j) = cos(h (j - N/4))
    return cos + 1j * sin


TABLE = _table()
assert TABLE.shape == (TABLE_SIZE,)


def _allocate(key: str, shape: tuple, dtype=float) -> np.ndarray:
    return np.empty(shape, dtype)


def cis_work(n: int, buffer: Callable[[str, tuple, type], np.ndarray] = _allocate) -> tuple:
    """The temporaries of :func:`cis_steps` for n elements: views into one float array of 6n
    entries, ``buffer("cis_steps", (6 n,), float)`` (``clothoid.g2`` passes its reusable scratch
    space and keeps the views while the size stays; by default the array is allocated)."""
    work = buffer("cis_steps", (6 * n,), float)
    j, r, r2 = work[:n], work[n:2 * n], work[2 * n:3 * n]
    z = work[4 * n:].view(complex)
    return j, j.view(np.int64), r, r2, work[3 * n:4 * n].view(np.int64), z, z.imag


def cis_steps(y: np.ndarray, out: Optional[np.ndarray] = None, work: Optional[tuple] = None,
              bounded: bool = False) -> np.ndarray:
    """e^{i h y} = cos(h y) + i sin(h y), h = :data:`STEP` rad, for a float64 array ``y`` (any shape).

    ``out``: a complex128 C-ordered array of y's shape (made when None).  ``work``: the
    temporaries, :func:`cis_work` of y's size (made when None).  ``bounded``: the caller has made
    sure that no element is beyond :data:`Y_MAX` in magnitude or infinite (NaN may be), which
    skips the check for them (``clothoid.g2`` bounds its phases by their coefficients).
    Returns ``out``.
    """
    y = np.asarray(y, dtype=float)
    if out is None:
        out = np.empty(y.shape, complex)
    n = y.size
    flat, res = y.reshape(n), out.reshape(n)
    j, jbits, r, r2, idx, z, im = cis_work(n) if work is None else work
    np.add(flat, _BIAS, out=j)  # rint(y) in the low bits
    np.bitwise_and(jbits, TABLE_SIZE - 1, out=idx)  # j mod N
    j -= _BIAS  # rint(y)
    np.subtract(flat, j, out=r)  # r = y - j, exact; d = h r
    TABLE.take(idx, out=res, mode="clip")  # T_j (idx is in range: clip only skips the bounds check)
    np.multiply(r, r, out=r2)
    np.multiply(r2, _P2, out=z)  # z = r^2 (P2 r^2 - P1): re = cos d - 1, im = r^2 (h^5/120 r^2 - h^3/6)
    z -= _P1
    z *= r2
    im += STEP
    im *= r  # sin d = r (h + r^2 (h^5/120 r^2 - h^3/6))
    z *= res  # T_j z
    res += z  # T_j + T_j z
    # all |y| < Y_MAX?  (not np.dot: a threaded BLAS call stalls when the other cores are busy)
    if not bounded and not np.maximum.reduce(np.abs(flat, out=r), initial=0.0) < Y_MAX:  # (a NaN also fails it)
        far = r >= Y_MAX  # (NaN compares False: it is NaN already)
        phi = flat[far] * STEP
        res[far] = np.cos(phi) + 1j * np.sin(phi)
    return out
