"""The clothoid (Euler spiral) value type.

A clothoid is the curve whose curvature varies linearly with arc length (the paper's Eq. 1):

    theta(s) = theta0 + kappa0 s + dkappa s^2 / 2,        kappa(s) = kappa0 + dkappa s,
    x(s) = x0 + int_0^s cos(theta(tau)) dtau,           y(s) = y0 + int_0^s sin(theta(tau)) dtau.

Substituting tau = s t turns the integrals into generalized Fresnel integrals
(Bertolazzi & Frego 2015, Eq. 9-11):

    x(s) + i y(s) = x0 + i y0 + s * M_0(dkappa s^2, kappa0 s, theta0),

evaluated in closed form by :func:`clothoid.fresnel.generalized_fresnel` (exact for arcs and lines).
Units: lengths in metres (or any unit, consistently), angles in radians, curvature in 1/m,
sharpness dkappa in 1/m^2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clothoid._args import as_real_array, check_arrays
from clothoid.fresnel import generalized_fresnel

__all__ = ["Clothoid"]

_FIELDS = ("x0", "y0", "theta0", "kappa0", "dkappa", "length")


@dataclass(frozen=True, eq=False)
class Clothoid:
    """One clothoid arc, or a batch of them (fields are floats or read-only arrays of one shape).

    Attributes:
        x0, y0: start point (m).
        theta0: start heading (rad).
        kappa0: start curvature (1/m).
        dkappa: curvature rate kappa' (1/m^2).
        length: arc length (m), >= 0.
    NaN fields mark "no curve" (a failed fit); :attr:`ok` is False there.
    """

    x0: float | np.ndarray
    y0: float | np.ndarray
    theta0: float | np.ndarray
    kappa0: float | np.ndarray
    dkappa: float | np.ndarray
    length: float | np.ndarray

    def __post_init__(self) -> None:
        values = [getattr(self, n) for n in _FIELDS]
        arrs, shape = check_arrays(_FIELDS, values, allow_nan=True)
        if np.any(arrs[5] < 0):
            raise ValueError("length must be >= 0")
        for name, a in zip(_FIELDS, arrs):
            if shape == ():
                object.__setattr__(self, name, float(a))
            else:
                a = np.array(a)  # own, contiguous copy
                a.flags.writeable = False
                object.__setattr__(self, name, a)

    @classmethod
    def _unchecked(cls, x0, y0, theta0, kappa0, dkappa, length, *, readonly: bool = False) -> "Clothoid":
        """Build without conversion or checks (internal; fields already of one shape).

        readonly=True: array fields are already read-only (e.g. views of a read-only array).
        """
        obj = object.__new__(cls)
        values = (x0, y0, theta0, kappa0, dkappa, length)
        if not readonly:
            for v in values:
                if isinstance(v, np.ndarray):
                    v.flags.writeable = False
        obj.__dict__.update(zip(_FIELDS, values))
        return obj

    # -- batch helpers ---------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape (() for a single clothoid)."""
        return np.shape(self.x0)

    @property
    def ok(self) -> bool | np.ndarray:
        """True where the clothoid is defined (all fields finite)."""
        v = np.isfinite(self.x0) & np.isfinite(self.y0) & np.isfinite(self.theta0)
        v = v & np.isfinite(self.kappa0) & np.isfinite(self.dkappa) & np.isfinite(self.length)
        return bool(v) if np.ndim(v) == 0 else v

    def __len__(self) -> int:
        if self.shape == ():
            raise TypeError("a single Clothoid has no len()")
        return self.shape[0]

    def __getitem__(self, index) -> "Clothoid":
        """Index the batch like a numpy array: ``c[3]``, ``c[mask]``, ``c[:, 0]``."""
        vals = [np.asarray(getattr(self, n))[index] for n in _FIELDS]
        if np.ndim(vals[0]) == 0:
            vals = [float(v) for v in vals]
        else:
            vals = [np.array(v) for v in vals]
        return Clothoid._unchecked(*vals)

    # -- geometry ----------------------------------------------------------------------------
    def evaluate(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pose and curvature at arc length s (m), broadcast against the fields by numpy's rules.

        An s of the batch's shape gives one point per clothoid; ``s[:, None]`` against fields of
        shape (N, 1) gives an (M, N) grid.  s may lie outside [0, length] (extrapolation).

        Returns:
            (x, y, theta, kappa): arrays of the broadcast shape (m, m, rad, 1/m).
        Raises:
            ValueError: s is not a real number or array of them (complex numbers and strings
                included).
        """
        s = as_real_array("s", s)
        k0, dk = self.kappa0, self.dkappa
        # theta(s) = theta0 + kappa0 s + dkappa s^2/2; position from M_0(dkappa s^2, kappa0 s, theta0)
        x_int, y_int = generalized_fresnel(dk * s * s, k0 * s, self.theta0, nk=1)
        x = self.x0 + s * x_int[0]
        y = self.y0 + s * y_int[0]
        theta = self.theta0 + s * (k0 + 0.5 * dk * s)
        kappa = k0 + dk * s
        return x, y, np.asarray(theta), np.asarray(kappa)

    def end_point(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, theta, kappa) at s = length."""
        return self.evaluate(self.length)

    def sample(self, n: int = 50) -> tuple[np.ndarray, np.ndarray]:
        """n points (x, y) evenly spaced in arc length; arrays of shape (n, *batch shape)."""
        t = np.linspace(0.0, 1.0, n).reshape((n,) + (1,) * len(self.shape))
        x, y, _, _ = self.evaluate(t * np.asarray(self.length))
        return x, y
