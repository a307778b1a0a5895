"""Argument checking shared by the public functions: finite reals of broadcast-compatible shapes."""
from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def all_python_scalars(values) -> bool:
    """True when every value is a plain real Python/numpy scalar (the single-problem fast path)."""
    for v in values:
        if type(v) not in (float, int, np.float64):
            return False
    return True


def check_scalars(names, values) -> list[float]:
    """Float-convert scalars and reject non-finite ones, naming the argument."""
    out = []
    for name, v in zip(names, values):
        try:
            f = float(v)
        except OverflowError:
            raise ValueError(f"{name} must be finite, got an integer too large for a float") from None
        if not math.isfinite(f):
            raise ValueError(f"{name} must be finite, got {f!r}")
        out.append(f)
    return out


def check_arrays(
    names, values, *, allow_nan: bool = False, broadcast: bool = True
) -> tuple[list[np.ndarray], tuple[int, ...]]:
    """Convert to float arrays, check finiteness and broadcast them to one shape.

    Raises:
        ValueError: naming the first argument that is not finite (``allow_nan`` lets NaN pass,
            infinities never) or whose shape does not broadcast with the preceding ones.
    Returns:
        (arrays broadcast to the common shape - or as given if ``broadcast`` is False -, that shape).
    """
    arrs = []
    for name, v in zip(names, values):
        if type(v) is np.ndarray and v.dtype == np.float64:
            arrs.append(v)
            continue
        try:
            arrs.append(np.asarray(v, dtype=float))
        except (TypeError, ValueError, OverflowError) as exc:
            raise ValueError(f"{name} must be a real number or array of them ({exc})") from None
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


def flat_args(arrs, shape) -> list[np.ndarray]:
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
