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
        f = float(v)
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
        except (TypeError, ValueError) as exc:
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


def wrap_angle(x):
    """Angle(s) reduced to (-pi, pi]  (radians); works on floats and arrays."""
    if isinstance(x, float):
        return x - TWO_PI * math.ceil((x - math.pi) / TWO_PI)
    return x - TWO_PI * np.ceil((x - math.pi) / TWO_PI)
