"""Argument checking shared by the public functions: real numbers (finite where asked) of
broadcast-compatible shapes, each refusal a ValueError that names the argument."""
from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

TWO_PI = 2.0 * math.pi


def as_real_array(name: str, value) -> np.ndarray:
    """``value`` as a float64 array (a 0-d array for a scalar), refusing what is not a real number.

    Accepted: Python ints and floats, numpy integer, boolean and float scalars and arrays, other
    real numbers (fractions, decimals), and (nested) sequences of them.  Refused, with a ValueError
    naming ``name``: complex numbers (numpy would drop the imaginary part with only a
    ComplexWarning), strings (numpy would parse them), None and other objects, ragged sequences,
    and integers beyond the float range.  Finiteness is not checked here (see
    :func:`check_arrays`).
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged sequences, odd objects
        raise ValueError(f"{name} must be a real number or an array of them ({exc})") from None
    kind = arr.dtype.kind
    if kind in "biuf":
        return arr.astype(np.float64, copy=False)
    if kind == "c":
        raise ValueError(f"{name} must be real, got a complex value")
    if kind in "US":
        raise ValueError(f"{name} must be a real number or an array of them, got a string")
    if kind == "O":  # e.g. a Python int too large for int64, or a mixed sequence
        for v in arr.flat:
            if isinstance(v, (complex, np.complexfloating)):
                raise ValueError(f"{name} must be real, got a complex value")
            if not isinstance(v, numbers.Number):  # None, strings, other objects
                raise ValueError(f"{name} must be a real number or an array of them, got {type(v).__name__}")
        try:
            return arr.astype(np.float64)
        except OverflowError:
            raise ValueError(f"{name} must be finite, got an integer too large for a float") from None
    raise ValueError(f"{name} must be a real number or an array of them, got dtype {arr.dtype}")


def check_arrays(
    names: Sequence[str], values: Sequence, *, allow_nan: bool = False, broadcast: bool = True
) -> tuple[list[np.ndarray], tuple[int, ...]]:
    """Convert to float arrays (:func:`as_real_array`), check finiteness and broadcast them to one shape.

    Raises:
        ValueError: naming the first argument that is not a real number, not finite (``allow_nan``
            lets NaN pass, infinities never) or whose shape does not broadcast with the others'.
    Returns:
        (arrays broadcast to the common shape - or as given if ``broadcast`` is False -, that shape).
    """
    arrs = [as_real_array(name, v) for name, v in zip(names, values)]
    shapes = [a.shape for a in arrs]
    try:
        shape = shapes[0] if all(sh == shapes[0] for sh in shapes) else np.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError(_shape_culprit(names, shapes)) from None
    # one finiteness test on the sum; only if it fails (non-finite input, or overflow) look closer
    total = arrs[0]
    for a in arrs[1:]:
        total = total + a
    if not np.isfinite(total).all():
        for name, a in zip(names, arrs):
            bad = ~np.isfinite(a)
            if allow_nan:
                bad &= ~np.isnan(a)
            if bad.any():
                what = " (or NaN)" if allow_nan else ""
                raise ValueError(f"{name} must be finite{what}; got non-finite values")
    if not broadcast:
        return arrs, shape
    return [a if a.shape == shape else np.broadcast_to(a, shape) for a in arrs], shape


def flat_args(arrs: Sequence[np.ndarray], shape: tuple[int, ...]) -> list[np.ndarray]:
    """1-D views for the batch code: full-shape arrays raveled, single values as shape (1,)."""
    out = []
    for a in arrs:
        if a.shape == shape:
            out.append(a.ravel())
        elif a.size == 1:
            out.append(a.reshape(1))
        else:
            out.append(np.broadcast_to(a, shape).ravel())
    return out


def _shape_culprit(names, shapes) -> str:
    """Message naming the argument whose shape does not fit: the one without which the rest broadcast."""
    for i, name in enumerate(names):
        rest = shapes[:i] + shapes[i + 1 :]
        try:
            common = np.broadcast_shapes(*rest)
        except ValueError:
            continue
        return f"{name} has shape {shapes[i]}, which does not broadcast with the other arguments' shape {common}"
    shape: tuple[int, ...] = ()
    for name, sh in zip(names, shapes):
        try:
            shape = np.broadcast_shapes(shape, sh)
        except ValueError:
            return f"{name} has shape {sh}, which does not broadcast with the shape {shape} of the preceding arguments"
    return "arguments of shapes that do not broadcast"  # pragma: no cover


#: headings beyond this (rad) are refused: 2 pi's three-part split below reduces exactly up to ~1.7e9
MAX_ANGLE = 1e9
# 2 pi = _C1 + _C2 + _C3 (Cody-Waite): _C1 and _C2 carry 25 bits each, so k * _C1 and k * _C2
# are exact for integers |k| < 2^28, and x - k 2 pi is then exact to a few ulps of the result
_C1, _C2, _C3 = 6.283185243606567, 6.357301884918343e-08, 2.4492935982947064e-16


def wrap_angle(x):
    """Angle(s) reduced to (-pi, pi] (radians); floats or arrays.

    Exact to a few ulps for |x| <= MAX_ANGLE (a plain x - 2 pi k would be off by |x| * 1e-16,
    1e-8 rad at |x| = 1e8).
    """
    if isinstance(x, float):
        k = math.ceil((x - math.pi) / TWO_PI)
    else:
        k = np.ceil((x - math.pi) / TWO_PI)
    return ((x - k * _C1) - k * _C2) - k * _C3


def check_angles(names, values) -> None:
    """Refuse headings beyond +-MAX_ANGLE (finite ones: the finiteness check comes first)."""
    for name, v in zip(names, values):
        if np.any(np.abs(v) > MAX_ANGLE):
            raise ValueError(f"{name} must be within +-{MAX_ANGLE:g} rad (reduce it modulo 2 pi); got {np.max(np.abs(v)):g}")
