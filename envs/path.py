"""The one reference-path type shared by the env, the controllers and the evaluation.

A :class:`ReferencePath` is an immutable, arc-length-parametrised planar curve sampled at (by
default uniformly spaced) stations ``s`` with position ``x, y``, heading (rad, counter-clockwise
from +x, unwrapped so it is continuous) and signed curvature (1/m, left turns positive).

Build one from waypoints (resampled, smoothed, with curvature from the smoothing spline's
derivatives, so noisy or coarse points still give a sensible curvature) or exactly from arrays
(analytic tracks, see :mod:`envs.tracks`)::

    path = ReferencePath.from_waypoints(points, name="lap", closed=True)
    x, y, heading, kappa = path.interpolate(12.5)
    proj = path.project(vx, vy, vheading, s_hint=proj.s)   # local, O(window) per call

Sign conventions: lateral error is positive when the vehicle is LEFT of the path; yaw error is
vehicle heading minus path heading, wrapped to (-pi, pi]. Beyond either end the path continues
as its tangent straight line with zero curvature.
"""
from __future__ import annotations

import math
import warnings
from typing import List, NamedTuple, Optional, Tuple, Union

import numpy as np

from clothoid import wrap_angle

ArrayLike = Union[float, np.ndarray]


#: The most samples a resampled path may have (about 200 bytes each): 500 km at the default
#: 0.25 m spacing. A longer path is refused before anything is allocated.
MAX_PATH_SAMPLES = 2_000_000
#: The shortest path waypoints may make (m): shorter is a unit mistake (millimetres for metres),
#: and below it the spline fit is ill-posed.
MIN_PATH_LENGTH_M = 1.0
#: The largest resampling ``spacing`` (m). With MAX_PATH_SAMPLES it bounds a path's length (2e9 m),
#: and so the numbers in its spline fit.
MAX_SPACING_M = 1000.0
#: The widest Gaussian kernel (radius in samples) that the curvature filter applies directly; a
#: wider one goes by FFT (see ``_gaussian_filter``).
GAUSS_DIRECT_RADIUS = 128
#: ``from_waypoints`` warns (:class:`WaypointDeviationWarning`) when its path passes farther
#: than this from a waypoint (m).
WAYPOINT_TOLERANCE_M = 0.5


class WaypointDeviationWarning(UserWarning):
    """The smoothed path of :meth:`ReferencePath.from_waypoints` strays from its waypoints.

    Attributes:
        deviation_m: the largest distance from a waypoint to the path (m), more than
            :data:`WAYPOINT_TOLERANCE_M`.
        index: that waypoint's index in the points given.
    """

    def __init__(self, message: str, deviation_m: float = math.nan, index: int = -1) -> None:
        super().__init__(message)
        self.deviation_m = deviation_m
        self.index = index


def as_waypoints(points, what: str = "waypoints") -> np.ndarray:
    """``points`` as a finite float64 (N, 2) array (m), refusing what is not real coordinates.

    Integer and float arrays (and nested sequences of them) are converted. Refused with a
    ValueError naming the problem: complex numbers (numpy would keep only their real part),
    strings, booleans, object arrays (None, mixed types, integers beyond int64), ragged
    sequences, a shape other than (N, 2), NaN and infinity.
    """
    try:
        arr = np.asarray(points)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged sequences, odd objects
        raise ValueError(f"{what} must be an (N, 2) array of real numbers, got {type(points).__name__} "
                         f"({exc})") from None
    kind = arr.dtype.kind
    if kind == "c":
        raise ValueError(f"{what} must be real x, y coordinates (m), got complex numbers (dtype {arr.dtype})")
    if kind in "US":
        raise ValueError(f"{what} must be real x, y coordinates (m), got strings (dtype {arr.dtype}); parse them first")
    if kind == "O":
        raise ValueError(f"{what} must be real x, y coordinates (m), got an object array (None, mixed types or "
                         "integers too large for int64?)")
    if kind not in "iuf":
        raise ValueError(f"{what} must be real x, y coordinates (m), got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{what} must be an (N, 2) array, got shape {arr.shape}")
    pts = arr.astype(np.float64)
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{what} contain NaN or inf")
    return pts


def _real_scalar(name: str, value, *, positive: bool = False, hi: float = math.inf) -> float:
    """``value`` as a finite float, >= 0 (> 0 if ``positive``) and <= ``hi``; else a ValueError naming ``name``."""
    bound = ("> 0" if positive else ">= 0") + (f" and <= {hi:g}" if hi < math.inf else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite real number {bound}, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and (v > 0.0 if positive else v >= 0.0) and v <= hi):
        raise ValueError(f"{name} must be a finite real number {bound}, got {value!r}")
    return v


def _check_samples(length: float, spacing: float, what: str) -> None:
    """Refuse a path of ``length`` (m) that would take more than MAX_PATH_SAMPLES samples at ``spacing``."""
    length = float(length)
    if not (math.isfinite(length) and length / spacing <= MAX_PATH_SAMPLES - 1):
        raise ValueError(f"the path is too long for the point spacing: {what} measure {length:.4g} m, which at "
                         f"spacing {spacing:g} m takes {length / spacing + 1:.4g} samples, more than "
                         f"MAX_PATH_SAMPLES = {MAX_PATH_SAMPLES:,}; give a shorter path or a larger spacing")


def _waypoint_deviation(spl: "_Spline", t: np.ndarray, pts: np.ndarray,
                        domain: Tuple[float, float]) -> Tuple[float, int]:
    """The largest distance (m) from a waypoint ``pts`` (N, 2) to the curve ``spl``, and its index.

    The distance from p_i to its fitted point r(t_i) bounds its distance to the curve from above.
    Where that bound exceeds WAYPOINT_TOLERANCE_M, the foot point is refined from t_i by three
    safeguarded Newton steps on |r(t) - p_i|^2 (a step is kept only where it brings the curve
    closer; t stays within ``domain``), so the figure stays an upper bound and is the distance
    once the steps converge.
    """
    diff = spl(t) - pts
    dist2 = np.einsum("ij,ij->i", diff, diff)
    far = np.flatnonzero(dist2 > WAYPOINT_TOLERANCE_M ** 2)
    if far.size:
        tt, p, d, best = t[far], pts[far], diff[far], dist2[far]
        for _ in range(3):
            d1, d2 = spl(tt, 1), spl(tt, 2)
            grad = np.einsum("ij,ij->i", d, d1)
            hess = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", d, d2)
            step = -grad / np.where(hess > 0.0, hess, np.inf)
            tn = np.clip(tt + step, domain[0], domain[1])
            dn = spl(tn) - p
            dn2 = np.einsum("ij,ij->i", dn, dn)
            better = dn2 < best
            tt, d, best = np.where(better, tn, tt), np.where(better[:, None], dn, d), np.where(better, dn2, best)
        dist2[far] = best
    i = int(np.argmax(dist2))
    return math.sqrt(float(dist2[i])), i


def _warn_if_far(spl: "_Spline", t: np.ndarray, pts: np.ndarray, index: np.ndarray, domain: Tuple[float, float],
                 smoothing: Optional[float], name: str) -> None:
    """Warn (WaypointDeviationWarning) when the curve passes farther than the tolerance from a waypoint.

    ``index`` (N,) maps the (de-duplicated) ``pts`` to the indices of the points given.
    """
    dev, i = _waypoint_deviation(spl, t, pts, domain)
    if dev <= WAYPOINT_TOLERANCE_M:
        return
    if smoothing is not None:
        how = f"smoothing={smoothing:g}"
    elif spl.lam[0] is not None:
        how = f"smoothing=None, GCV chose lam = {spl.lam[0]:.3g} (x), {spl.lam[1]:.3g} (y) m^3"
    else:
        how = "smoothing=None, chosen by GCV"
    label = f"track {name!r}: " if name else ""
    warnings.warn(WaypointDeviationWarning(
        f"{label}the smoothed path passes {dev:.3g} m from waypoint {int(index[i])} at ({pts[i, 0]:.6g}, "
        f"{pts[i, 1]:.6g}), more than WAYPOINT_TOLERANCE_M = {WAYPOINT_TOLERANCE_M:g} m ({how}); pass "
        "smoothing=0 to interpolate the waypoints, or a smaller smoothing", dev, int(index[i])), stacklevel=3)


class Projection(NamedTuple):
    """Result of :meth:`ReferencePath.project`.

    Attributes:
        s: arc length of the foot point on the path (m); below 0 / above ``length`` when the
            pose lies before the start / beyond the end (on the tangent extension).
        lateral_error: signed distance to the path, positive to the left of it (m).
        yaw_error: vehicle heading minus path heading, wrapped to (-pi, pi] (rad); 0.0 without heading.
        curvature: path curvature at the foot point (1/m); 0 on the extensions.
        index: index of the path sample nearest the foot point.
    """

    s: float
    lateral_error: float
    yaw_error: float
    curvature: float
    index: int


def _real_samples(label: str, a) -> np.ndarray:
    """``a`` flattened to float64 (N,); a ValueError for complex numbers, strings, booleans or objects."""
    arr = a if isinstance(a, np.ndarray) else np.asarray(a)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"ReferencePath: {label} must be real numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64, copy=False).reshape(-1)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


class ReferencePath:
    """An immutable reference path: stations ``s`` with ``x, y, heading, curvature`` (float64, read-only).

    Attributes:
        s, x, y, heading, curvature: sample arrays of shape (N,), N >= 2, ``s[0] == 0``.
        length: total arc length (m), ``s[-1]``.
        name: a label (track name or file).
        loop: True when the path is one closed lap (its end meets its start); the path itself is
            still open (it runs start -> end once).
    """

    __slots__ = ("s", "x", "y", "heading", "curvature", "length", "name", "loop",
                 "_ds", "_uniform", "_xl", "_yl", "_hl", "_kl", "_sl", "_n", "_frozen")

    DEFAULT_SPACING_M = 0.25
    DEFAULT_WINDOW_M = 10.0

    def __init__(self, s, x, y, heading, curvature, *, name: str = "", loop: bool = False) -> None:
        labels = ("s", "x", "y", "heading", "curvature")
        arrays = [_real_samples(label, a) for label, a in zip(labels, (s, x, y, heading, curvature))]
        n = arrays[0].size
        for label, a in zip(labels, arrays):
            if a.size != n:
                raise ValueError(f"ReferencePath: {label} has {a.size} samples, s has {n}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"ReferencePath: {label} contains NaN or inf")
        if n < 2:
            raise ValueError(f"ReferencePath needs at least 2 samples, got {n}")
        s_arr = arrays[0] - arrays[0][0]
        ds = np.diff(s_arr)
        if not np.all(ds > 0):
            raise ValueError("ReferencePath: s must be strictly increasing")
        heading = np.unwrap(arrays[3])
        set_ = object.__setattr__
        set_(self, "s", _readonly(s_arr))
        set_(self, "x", _readonly(arrays[1]))
        set_(self, "y", _readonly(arrays[2]))
        set_(self, "heading", _readonly(heading))
        set_(self, "curvature", _readonly(arrays[4]))
        set_(self, "length", float(s_arr[-1]))
        set_(self, "name", str(name))
        set_(self, "loop", bool(loop))
        mean_ds = float(s_arr[-1] / (n - 1))
        set_(self, "_ds", mean_ds)
        set_(self, "_uniform", bool(np.max(np.abs(ds - mean_ds)) <= 1e-9 * max(1.0, mean_ds)))
        # Python lists for the scalar fast paths (indexing numpy arrays from Python is slow).
        set_(self, "_sl", s_arr.tolist())
        set_(self, "_xl", arrays[1].tolist())
        set_(self, "_yl", arrays[2].tolist())
        set_(self, "_hl", heading.tolist())
        set_(self, "_kl", arrays[4].tolist())
        set_(self, "_n", n)
        set_(self, "_frozen", True)

    def __setattr__(self, key, value):
        raise AttributeError("ReferencePath is immutable")

    def __delattr__(self, key):
        raise AttributeError("ReferencePath is immutable")

    def __reduce__(self):  # pickling (subprocess vector envs)
        return (_rebuild, (np.asarray(self.s), np.asarray(self.x), np.asarray(self.y),
                           np.asarray(self.heading), np.asarray(self.curvature), self.name, self.loop))

    def __len__(self) -> int:
        return self._n

    def __repr__(self) -> str:
        return (f"ReferencePath(name={self.name!r}, length={self.length:.2f} m, samples={self._n}, "
                f"max|curvature|={float(np.max(np.abs(self.curvature))):.4f} 1/m)")

    # ------------------------------------------------------------------------------------------
    # constructors
    # ------------------------------------------------------------------------------------------
    @classmethod
    def from_arrays(cls, s, x, y, heading, curvature, *, name: str = "", loop: bool = False) -> "ReferencePath":
        """Exact constructor: take the samples as given (no resampling, no smoothing).

        ``s`` must be strictly increasing (it is shifted to start at 0); ``heading`` is unwrapped.
        Use it for analytic tracks whose heading and curvature are known in closed form.
        """
        return cls(s, x, y, heading, curvature, name=name, loop=loop)

    @classmethod
    def from_waypoints(cls, points, *, name: str = "", closed: bool = False,
                       spacing: float = DEFAULT_SPACING_M, smoothing: Optional[float] = None,
                       curvature_smoothing_m: Optional[float] = None) -> "ReferencePath":
        """Build a path from an (N, 2) array of waypoints (m).

        Steps: drop repeated points; parametrise by chord length t (m); fit a cubic smoothing
        spline to x(t) and y(t), minimising sum_i |p_i - r(t_i)|^2 + lam int |r''(t)|^2 dt per
        coordinate; resample at uniform arc length ``spacing``; heading and curvature
        ``kappa = (x'y'' - y'x'') / |r'|^3`` come from the spline's analytic derivatives, which is
        robust where finite differences of noisy points are not. A cubic spline's curvature rings
        (Gibbs-like overshoot) next to curvature steps such as straight-to-arc joints, on the scale
        of the point spacing; the curvature is therefore averaged with a Gaussian of standard
        deviation ``curvature_smoothing_m`` (default: the median waypoint spacing), a positive
        kernel that cannot overshoot. On the ``"paper"`` road sampled every 0.25-1 m this recovers
        the 0.168 1/m turn peak; on the 5 m OSM circuits it gives values close to the
        finite-difference estimates of ``shared/tracks/README.md``.

        The penalty ``lam`` (m^3) is ``smoothing`` if given (``0`` interpolates the points), else
        chosen by generalised cross-validation (GCV). Up to :data:`EXACT_GCV_MAX_POINTS` fitted
        points the spline is scipy's ``make_smoothing_spline`` with its GCV over all points; above
        it the same spline is solved in O(N) (Reinsch's algorithm) and its GCV penalty is chosen
        on a bounded subsample of windows, in time that does not grow with N (``docs/design.md``
        gives the method, its bounds and how far it moves a path).

        ``closed=True``: the points are one lap whose last point need not repeat the first; the
        fit wraps around (no kink at the seam) and the path runs one full lap from the first
        point back to it.

        Warns:
            WaypointDeviationWarning: the path passes farther than :data:`WAYPOINT_TOLERANCE_M`
                from a waypoint (the smoothing took it away; ``smoothing=0`` interpolates).

        Raises:
            ValueError: not an (N, 2) array of real numbers (complex numbers, strings, booleans
                and object arrays are refused), NaN/inf, fewer than 2 distinct points, chords shorter
                than :data:`MIN_PATH_LENGTH_M` in all, a bad
                ``spacing``, ``smoothing`` or ``curvature_smoothing_m``, or a path too long for
                the spacing (more than :data:`MAX_PATH_SAMPLES` samples).
        """
        pts = as_waypoints(points)
        spacing = _real_scalar("spacing", spacing, positive=True, hi=MAX_SPACING_M)
        if smoothing is not None:
            smoothing = _real_scalar("smoothing", smoothing)
        if curvature_smoothing_m is not None:
            curvature_smoothing_m = _real_scalar("curvature_smoothing_m", curvature_smoothing_m)
        # drop consecutive repeats (and, for a lap, a last point that repeats the first)
        with np.errstate(over="ignore", invalid="ignore"):
            keep = np.ones(len(pts), dtype=bool)
            if len(pts) > 1:
                keep[1:] = ~(np.hypot(*np.diff(pts, axis=0).T) <= 1e-9)
            pts, index = pts[keep], np.flatnonzero(keep)
            if closed and len(pts) > 2 and math.hypot(*(pts[-1] - pts[0])) <= 1e-9:
                pts, index = pts[:-1], index[:-1]
            if len(pts) < 2:
                raise ValueError(f"waypoints need at least 2 distinct points, got {len(pts)}")
            closed = bool(closed and len(pts) >= 3)
            seg = np.hypot(*np.diff(pts, axis=0).T)
            t = np.concatenate([[0.0], np.cumsum(seg)])
            t_end = t[-1] + math.hypot(*(pts[0] - pts[-1])) if closed else t[-1]
        if not t_end >= MIN_PATH_LENGTH_M:
            raise ValueError(f"the waypoints span {t_end:.3g} m along their chords; a path must be at least "
                             f"{MIN_PATH_LENGTH_M:g} m long (waypoints are in metres)")
        _check_samples(t_end, spacing, "the waypoints' chords")
        sigma_m = float(np.median(seg)) if curvature_smoothing_m is None else curvature_smoothing_m
        if closed:
            pad = min(len(pts), 60)  # wrap the fit around the seam
            fit_pts = np.concatenate([pts[-pad:], pts, pts[:pad]])
            fit_t = np.concatenate([t[-pad:] - t_end, t, t[:pad] + t_end])
            t_lo, t_hi = 0.0, t_end
        else:
            fit_pts, fit_t = pts, t
            t_lo, t_hi = 0.0, t[-1]

        if len(fit_pts) == 2:
            return cls._straight(pts[0], pts[1], spacing, name)
        spl = _fit_spline(fit_t, fit_pts, smoothing)

        # arc length of the fitted curve on a fine grid, then uniform resampling in s
        n_fine = int(min(2_000_000, max(200, 8 * (t_hi - t_lo) / spacing)))
        tf = np.linspace(t_lo, t_hi, n_fine + 1)
        speed = np.hypot(*spl(tf, 1).T)
        if not np.all(speed > 1e-9):
            raise ValueError("waypoints give a degenerate curve (the fit stops somewhere); check the points")
        sf = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(tf))])
        total = float(sf[-1])
        _check_samples(total, spacing, "the fitted curve")
        n = max(1, int(math.ceil(total / spacing - 1e-9)))
        s = np.linspace(0.0, total, n + 1)
        ts = np.interp(s, sf, tf)
        p, d1, d2 = spl(ts), spl(ts, 1), spl(ts, 2)
        if closed:
            p[-1] = p[0]
        heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
        sigma = min(sigma_m / (total / n), float(n))  # (samples) at most the path's length
        if sigma > 0.05 and n >= 2:
            if closed:
                kappa[:-1] = _gaussian_filter(kappa[:-1], sigma, "wrap")
                kappa[-1] = kappa[0]
            else:
                kappa = _gaussian_filter(kappa, sigma, "nearest")
        _warn_if_far(spl, t, pts, index, (fit_t[0], fit_t[-1]), smoothing, name)
        return cls(s, p[:, 0], p[:, 1], heading, kappa, name=name, loop=closed)

    @classmethod
    def _straight(cls, p0, p1, spacing: float, name: str) -> "ReferencePath":
        total = float(math.hypot(*(np.asarray(p1) - np.asarray(p0))))
        _check_samples(total, spacing, "the waypoints' chord")
        n = max(1, int(math.ceil(total / spacing - 1e-9)))
        s = np.linspace(0.0, total, n + 1)
        h = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
        return cls(s, p0[0] + s * math.cos(h), p0[1] + s * math.sin(h), np.full_like(s, h),
                   np.zeros_like(s), name=name)

    # ------------------------------------------------------------------------------------------
    # queries
    # ------------------------------------------------------------------------------------------
    @property
    def points(self) -> np.ndarray:
        """The samples as an (N, 2) array (a copy)."""
        return np.column_stack([self.x, self.y])

    def interpolate(self, s: ArrayLike):
        """``(x, y, heading, curvature)`` at arc length(s) ``s`` (float -> floats, array -> arrays of its shape).

        Between samples: cubic Hermite in position (with the sample tangents), linear in heading
        and curvature. Outside [0, length] an open path continues as the tangent line, curvature
        0; a closed lap (``loop``) goes round again, its heading carried on continuously (plus
        one lap's turning, +-2 pi, per lap).
        """
        if np.ndim(s) == 0 and not isinstance(s, np.ndarray):
            s = float(s)
            if self.loop and not 0.0 <= s <= self.length and math.isfinite(s):
                laps = math.floor(s / self.length)
                x, y, h, k = self._interp_scalar(s - laps * self.length)
                return x, y, h + laps * (self._hl[-1] - self._hl[0]), k
            return self._interp_scalar(s)
        sa = np.asarray(s, dtype=float)
        if not np.isfinite(sa).all():
            raise ValueError("interpolate: s contains NaN or inf")
        shape = sa.shape
        sv = sa.reshape(-1)
        laps = None
        before, after = sv < 0.0, sv > self.length
        if self.loop and (before.any() or after.any()):
            laps = np.floor(sv / self.length)
            sv = np.minimum(np.maximum(sv - laps * self.length, 0.0), self.length)
            before, after = sv < 0.0, sv > self.length
        n = self._n
        if self._uniform:
            i = np.floor(sv / self._ds).astype(np.int64)
        else:
            i = np.searchsorted(self.s, sv, side="right") - 1
        i = np.minimum(np.maximum(i, 0), n - 2)  # (np.clip, without its overhead)
        s0, s1 = self.s[i], self.s[i + 1]
        h = s1 - s0
        u = np.minimum(np.maximum((sv - s0) / h, 0.0), 1.0)
        th0, th1 = self.heading[i], self.heading[i + 1]
        u2, u3 = u * u, u * u * u
        h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
        x = h00 * self.x[i] + h10 * h * np.cos(th0) + h01 * self.x[i + 1] + h11 * h * np.cos(th1)
        y = h00 * self.y[i] + h10 * h * np.sin(th0) + h01 * self.y[i + 1] + h11 * h * np.sin(th1)
        th = th0 + u * (th1 - th0)
        k = self.curvature[i] + u * (self.curvature[i + 1] - self.curvature[i])
        if laps is not None:  # a closed lap, gone round: the heading goes on
            th = th + laps * (self.heading[-1] - self.heading[0])
        # tangent extensions (an open path)
        if before.any():
            d = sv[before]
            x[before] = self.x[0] + d * math.cos(self.heading[0])
            y[before] = self.y[0] + d * math.sin(self.heading[0])
            th[before] = self.heading[0]
            k[before] = 0.0
        if after.any():
            d = sv[after] - self.length
            x[after] = self.x[-1] + d * math.cos(self.heading[-1])
            y[after] = self.y[-1] + d * math.sin(self.heading[-1])
            th[after] = self.heading[-1]
            k[after] = 0.0
        return x.reshape(shape), y.reshape(shape), th.reshape(shape), k.reshape(shape)

    def _interp_scalar(self, s: float):
        if not math.isfinite(s):
            raise ValueError(f"interpolate: s must be finite, got {s!r}")
        if s < 0.0:
            h = self._hl[0]
            return self._xl[0] + s * math.cos(h), self._yl[0] + s * math.sin(h), h, 0.0
        if s > self.length:
            h = self._hl[-1]
            d = s - self.length
            return self._xl[-1] + d * math.cos(h), self._yl[-1] + d * math.sin(h), h, 0.0
        i = self._index_below(s)
        sl = self._sl
        hseg = sl[i + 1] - sl[i]
        u = (s - sl[i]) / hseg
        th0, th1 = self._hl[i], self._hl[i + 1]
        u2 = u * u
        u3 = u2 * u
        h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
        x = h00 * self._xl[i] + h10 * hseg * math.cos(th0) + h01 * self._xl[i + 1] + h11 * hseg * math.cos(th1)
        y = h00 * self._yl[i] + h10 * hseg * math.sin(th0) + h01 * self._yl[i + 1] + h11 * hseg * math.sin(th1)
        k0 = self._kl[i]
        return x, y, th0 + u * (th1 - th0), k0 + u * (self._kl[i + 1] - k0)

    def _index_below(self, s: float) -> int:
        """Index i with s[i] <= s < s[i+1], clipped to [0, N-2]."""
        n = self._n
        if self._uniform:
            i = int(s / self._ds)
        else:
            i = int(np.searchsorted(self.s, s, side="right")) - 1
        return 0 if i < 0 else (n - 2 if i > n - 2 else i)

    def max_abs_curvature_within(self, half_width_m: float) -> np.ndarray:
        """Per sample i, the largest |curvature| of the samples within ``half_width_m`` of arc
        length (1/m, shape (N,)): max |k_j| over |s_j - s_i| <= w. A closed lap (``loop``) wraps
        round (its end sample and its start, one point, count as one: the larger of their two
        curvatures); an open path's window stops at its ends. O(N log N): a range-maximum query by
        doubling (the window's max is that of two overlapping spans of 2^j samples), one level at
        a time, so memory stays O(N).
        """
        w = float(half_width_m)
        if not (math.isfinite(w) and w >= 0.0):
            raise ValueError(f"max_abs_curvature_within: half_width_m must be finite and >= 0, got {half_width_m!r}")
        k = np.abs(np.asarray(self.curvature))
        s = np.asarray(self.s)
        n = self._n
        if self.loop and 2.0 * w >= self.length:
            return np.full(n, float(k.max()))
        if self.loop:  # the lap before and after this one (the end sample is the start's twin)
            k[0] = k[-1] = max(k[0], k[-1])
            s_all = np.concatenate([s[:-1] - self.length, s, s[1:] + self.length])
            k_all = np.concatenate([k[:-1], k, k[1:]])
        else:
            s_all, k_all = s, k
        lo = np.searchsorted(s_all, s - w, side="left")
        hi = np.searchsorted(s_all, s + w, side="right") - 1  # inclusive; sample i itself is inside
        span = hi - lo + 1
        level = np.floor(np.log2(span)).astype(np.int64)
        out = np.empty(n)
        cur = k_all.copy()  # cur[i] = max of k_all[i : i + 2^j]
        j = 0
        while True:
            sel = np.flatnonzero(level == j)
            if sel.size:
                out[sel] = np.maximum(cur[lo[sel]], cur[hi[sel] - (1 << j) + 1])
            if j >= int(level.max()):
                return out
            step = 1 << j
            cur = np.maximum(cur[:-step], cur[step:]) if cur.size > step else cur
            j += 1

    def project(self, x: float, y: float, heading: Optional[float] = None, *,
                s_hint: Optional[float] = None, window: float = DEFAULT_WINDOW_M) -> Projection:
        """Project a pose onto the path: nearest point, signed lateral error, yaw error, curvature.

        Without ``s_hint`` the nearest sample over the whole path is taken (O(N), vectorised).
        With ``s_hint`` (e.g. the previous step's ``s``) the search starts at the hint and walks
        downhill in distance, never further than ``window`` metres from it, so it stays on the
        local part of a path that passes near itself and costs O(distance moved) per call. The
        foot point is then refined on the neighbouring segments and by one Newton step on the
        interpolated curve.

        Raises:
            ValueError: non-finite x, y, heading or s_hint.
        """
        x = float(x)
        y = float(y)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"project: position must be finite, got ({x!r}, {y!r})")
        xl, yl = self._xl, self._yl
        n = self._n
        if s_hint is None:
            d2 = (self.x - x) ** 2 + (self.y - y) ** 2
            i = int(np.argmin(d2))
        else:
            s_hint = float(s_hint)
            if not math.isfinite(s_hint):
                raise ValueError(f"project: s_hint must be finite, got {s_hint!r}")
            i = self._index_below(min(max(s_hint, 0.0), self.length))
            if i < n - 1 and s_hint - self._sl[i] > 0.5 * (self._sl[i + 1] - self._sl[i]):
                i += 1
            lo_s, hi_s = s_hint - window, s_hint + window
            sl = self._sl
            best = (xl[i] - x) ** 2 + (yl[i] - y) ** 2
            moved = False
            while i + 1 < n and sl[i + 1] <= hi_s:
                d = (xl[i + 1] - x) ** 2 + (yl[i + 1] - y) ** 2
                if d < best:
                    best, i, moved = d, i + 1, True
                else:
                    break
            if not moved:
                while i > 0 and sl[i - 1] >= lo_s:
                    d = (xl[i - 1] - x) ** 2 + (yl[i - 1] - y) ** 2
                    if d < best:
                        best, i = d, i - 1
                    else:
                        break
        s = self._foot_on_segments(i, x, y)
        # one Newton step on the smooth (Hermite) curve: f(s) = (p - P(s)) . T(s) = 0
        px, py, ph, pk = self._interp_scalar(s)
        c, sn = math.cos(ph), math.sin(ph)
        dx, dy = x - px, y - py
        along = dx * c + dy * sn
        lat = -dx * sn + dy * c
        denom = 1.0 - pk * lat
        if denom > 0.2 and abs(along) < 2.0 * self._ds:
            s += along / denom
            px, py, ph, pk = self._interp_scalar(s)
            c, sn = math.cos(ph), math.sin(ph)
            dx, dy = x - px, y - py
            lat = -dx * sn + dy * c
        if heading is None:
            yaw = 0.0
        else:
            heading = float(heading)
            if not math.isfinite(heading):
                raise ValueError(f"project: heading must be finite, got {heading!r}")
            yaw = wrap_angle(heading - ph)
        idx = self._index_below(min(max(s, 0.0), self.length))
        if idx + 1 < n and s - self._sl[idx] > 0.5 * (self._sl[idx + 1] - self._sl[idx]):
            idx += 1
        return Projection(s, lat, yaw, pk, idx)

    def _foot_on_segments(self, i: int, x: float, y: float) -> float:
        """Arc length of the foot point on the chords next to sample i (extended beyond the ends)."""
        xl, yl, sl, n = self._xl, self._yl, self._sl, self._n
        best_d, best_s = math.inf, sl[i]
        for j in (i - 1, i):
            if j < 0 or j + 1 >= n:
                continue
            ax, ay = xl[j], yl[j]
            ex, ey = xl[j + 1] - ax, yl[j + 1] - ay
            l2 = ex * ex + ey * ey
            t = ((x - ax) * ex + (y - ay) * ey) / l2
            if t < 0.0 and j > 0:
                t = 0.0
            elif t > 1.0 and j + 2 < n:
                t = 1.0
            fx, fy = ax + t * ex - x, ay + t * ey - y
            d = fx * fx + fy * fy
            if d < best_d:
                best_d, best_s = d, sl[j] + t * (sl[j + 1] - sl[j])
        return best_s


def _rebuild(s, x, y, heading, curvature, name, loop):
    return ReferencePath(s, x, y, heading, curvature, name=name, loop=loop)


# ----------------------------------------------------------------------------------------------
# the smoothing spline of the waypoints
# ----------------------------------------------------------------------------------------------
#: Fits of at most this many points (a closed lap's included) use scipy's ``make_smoothing_spline``
#: with its own GCV search over all points, as before.
EXACT_GCV_MAX_POINTS = 2000
#: Larger fits choose the penalty by GCV on at most this many windows ...
GCV_WINDOWS = 16
#: ... of this many consecutive points each ...
GCV_WINDOW_POINTS = 1024
#: ... whose residuals and leverages are counted only this many points away from a cut end.
GCV_WINDOW_MARGIN = 128
#: The GCV search range of log10(lam / h^3), h the median point spacing: from interpolation up to a
#: spline whose influence reaches about GCV_WINDOW_MARGIN / 8 points either side.
GCV_LOG10_RANGE = (-8.0, 4.0 * math.log10(GCV_WINDOW_MARGIN / 8))


class _Spline:
    """A planar C2 curve r(t) = (x(t), y(t)), callable as ``spl(t, nu)`` -> (..., 2) (m, m/m, 1/m).

    ``parts``: one callable giving both coordinates, or one per coordinate; ``lam``: the penalty
    of each coordinate (m^3; 0 for interpolation, None where scipy's GCV chose it unseen).
    """

    def __init__(self, parts: list, lam: Tuple[Optional[float], Optional[float]]) -> None:
        self._parts = parts
        self.lam = lam

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        if len(self._parts) == 1:
            return self._parts[0](t, nu)
        return np.stack([p(t, nu) for p in self._parts], axis=-1)


def _gaussian_filter(v: np.ndarray, sigma: float, mode: str) -> np.ndarray:
    """scipy's ``gaussian_filter1d(v, sigma, mode=mode)`` (``mode`` "wrap" or "nearest"), in bounded time.

    ``sigma`` in samples. A kernel of radius ``int(4 sigma + 0.5)`` up to :data:`GAUSS_DIRECT_RADIUS`
    samples is scipy's own filter; a wider one is the same kernel applied by FFT, in
    O(n log n + radius) rather than O(n radius): for "wrap" the kernel folded onto the period, for
    "nearest" the kernel within the samples plus the kernel's tail masses times the end values.
    """
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal import fftconvolve

    radius = int(4.0 * sigma + 0.5)
    if radius <= GAUSS_DIRECT_RADIUS:
        return gaussian_filter1d(v, sigma, mode=mode)
    n = len(v)
    offsets = np.arange(-radius, radius + 1)
    kernel = np.exp(-0.5 / (sigma * sigma) * offsets.astype(float) ** 2)
    kernel /= kernel.sum()
    if mode == "wrap":
        folded = np.bincount(offsets % n, weights=kernel, minlength=n)
        return np.fft.irfft(np.fft.rfft(v) * np.fft.rfft(folded), n)
    m = min(radius, n - 1)
    inner = fftconvolve(v, kernel[radius - m:radius + m + 1])[m:m + n]
    below = np.concatenate([[0.0], np.cumsum(kernel[:radius])])   # below[j]: mass of offsets < j - radius
    i = np.arange(n)
    left = below[np.clip(radius - i, 0, radius)]                   # mass of offsets <= -i - 1
    right = below[np.clip(radius - (n - 1 - i), 0, radius)]        # mass of offsets >= n - i
    return inner + v[0] * left + v[-1] * right


def _fit_spline(t: np.ndarray, pts: np.ndarray, smoothing: Optional[float]) -> _Spline:
    """A C2 spline r(t) = (x(t), y(t)) through / near the points ``pts`` (N, 2) at parameters ``t`` (N,).

    ``smoothing == 0`` or fewer than 5 points: the interpolating cubic (not-a-knot). Otherwise the
    cubic smoothing spline of each coordinate, minimising sum (y_i - f(t_i))^2 + lam int f''(t)^2 dt
    (lam in m^3 when t and y are in m): up to :data:`EXACT_GCV_MAX_POINTS` points with scipy's
    ``make_smoothing_spline`` (lam = ``smoothing``, or its GCV choice over all points), above it
    with :func:`_reinsch_spline` (lam = ``smoothing``, or :func:`_gcv_lam`'s windowed GCV choice).
    """
    from scipy.interpolate import make_interp_spline, make_smoothing_spline

    if smoothing == 0.0 or len(t) < 5:
        k = min(3, len(t) - 1)
        return _Spline([make_interp_spline(t, pts, k=k, axis=0)], (0.0, 0.0))
    if len(t) <= EXACT_GCV_MAX_POINTS:
        lam = None if smoothing is None else float(smoothing)
        return _Spline([make_smoothing_spline(t, pts[:, 0], lam=lam),
                        make_smoothing_spline(t, pts[:, 1], lam=lam)], (lam, lam))
    lams = _gcv_lam(t, pts) if smoothing is None else (float(smoothing), float(smoothing))
    return _Spline([_reinsch_spline(t, pts, lams)], lams)


def _second_differences(h: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three diagonals of Green & Silverman's Q (n, n-2) from the spacings ``h`` (..., n-1).

    Column a of Q holds q0[a], q1[a], q2[a] in rows a, a+1, a+2, so that (Q^T y)[a] =
    (y[a+2] - y[a+1]) / h[a+1] - (y[a+1] - y[a]) / h[a].
    """
    q0 = 1.0 / h[..., :-1]
    q2 = 1.0 / h[..., 1:]
    return q0, -q0 - q2, q2


def _reinsch_bands(h: np.ndarray, q: Tuple[np.ndarray, np.ndarray, np.ndarray]) -> Tuple[np.ndarray, ...]:
    """The bands of R and Q^T Q, each (..., n-2), from the spacings ``h`` (..., n-1) and Q's diagonals.

    Returns (r0, r1, qq0, qq1, qq2): R's diagonal and first superdiagonal, and Q^T Q's diagonal,
    first and second superdiagonal, the superdiagonals zero-padded at the end; M = R + lam Q^T Q
    is the matrix of Reinsch's system.
    """
    q0, q1, q2 = q
    n2 = q0.shape[-1]
    r0 = (h[..., :-1] + h[..., 1:]) / 3.0
    r1 = np.zeros_like(r0)
    r1[..., :-1] = h[..., 1:-1] / 6.0
    qq0 = q0 * q0 + q1 * q1 + q2 * q2
    qq1 = np.zeros_like(r0)
    qq1[..., :-1] = q1[..., :-1] * q0[..., 1:] + q2[..., :-1] * q1[..., 1:]
    qq2 = np.zeros_like(r0)
    if n2 > 2:
        qq2[..., :-2] = q2[..., :-2] * q0[..., 2:]
    return r0, r1, qq0, qq1, qq2


def _q_times(q: Tuple[np.ndarray, np.ndarray, np.ndarray], g: np.ndarray) -> np.ndarray:
    """Q g for g (n-2, ...) -> (n, ...)."""
    q0, q1, q2 = (a.reshape(a.shape + (1,) * (g.ndim - 1)) for a in q)
    out = np.zeros((g.shape[0] + 2,) + g.shape[1:])
    out[:-2] += q0 * g
    out[1:-1] += q1 * g
    out[2:] += q2 * g
    return out


def _reinsch_spline(t: np.ndarray, pts: np.ndarray, lams: Tuple[float, float]) -> "scipy.interpolate.PPoly":
    """The cubic smoothing splines of the columns of ``pts`` (n, 2) at ``t`` (n,), penalties ``lams``.

    Reinsch's algorithm (Green & Silverman 1994, Section 2.3.3): the second derivatives gamma at
    the inner knots solve (R + lam Q^T Q) gamma = Q^T y, a banded SPD system (one O(n) LAPACK
    solve), the fitted values are g = y - lam Q gamma, and the spline is the natural cubic
    through (t, g) with second derivatives (0, gamma, 0).  The same minimiser as scipy's
    ``make_smoothing_spline(t, y, lam=lam)``.
    """
    from scipy.interpolate import PPoly
    from scipy.linalg import solveh_banded

    h = np.diff(t)
    q = _second_differences(h)
    r0, r1, qq0, qq1, qq2 = _reinsch_bands(h, q)
    qty = q[0][:, None] * pts[:-2] + q[1][:, None] * pts[1:-1] + q[2][:, None] * pts[2:]
    g = np.empty_like(pts)
    gamma = np.zeros_like(pts)
    for j, lam in enumerate(lams):
        ab = np.zeros((3, len(r0)))
        ab[0, 2:] = lam * qq2[:-2]
        ab[1, 1:] = r1[:-1] + lam * qq1[:-1]
        ab[2] = r0 + lam * qq0
        gamma[1:-1, j] = solveh_banded(ab, qty[:, j], check_finite=False)
        g[:, j] = pts[:, j] - lam * _q_times(q, gamma[1:-1, j])
    hh = h[:, None]
    c = np.empty((4, len(h), 2))
    c[0] = (gamma[1:] - gamma[:-1]) / (6.0 * hh)
    c[1] = gamma[:-1] / 2.0
    c[2] = (g[1:] - g[:-1]) / hh - hh * (2.0 * gamma[:-1] + gamma[1:]) / 6.0
    c[3] = g[:-1]
    return PPoly(c, t, extrapolate=True)


def _gcv_windows(n: int) -> List[Tuple[int, int, int]]:
    """The GCV windows on n points: (first point, first counted point, end of the counted points).

    Windows of ``GCV_WINDOW_POINTS`` consecutive points, at most ``GCV_WINDOWS`` of them, spread
    evenly from the first point to the last. A window counts its points from ``GCV_WINDOW_MARGIN``
    points inside a cut end (at a true end of the data, from that end); where two windows overlap
    by more than that, each counts up to the middle of the overlap, so that points up to
    ``GCV_WINDOWS * (GCV_WINDOW_POINTS - 2 * GCV_WINDOW_MARGIN)`` are all counted once.
    """
    m, g = GCV_WINDOW_POINTS, GCV_WINDOW_MARGIN
    if n <= m:
        return [(0, 0, n)]
    k = max(2, min(GCV_WINDOWS, math.ceil((n - 2 * g) / (m - 2 * g))))
    starts = [round(i * (n - m) / (k - 1)) for i in range(k)]
    windows = []
    for i, s in enumerate(starts):
        lo = s + g if s > 0 else 0
        hi = s + m - g if s + m < n else n
        if i > 0:
            lo = max(lo, (starts[i - 1] + m + s + 1) // 2)
        if i + 1 < k:
            hi = min(hi, (s + m + starts[i + 1] + 1) // 2)
        windows.append((s, lo, hi))
    return windows


def _window_gcv(t: np.ndarray, pts: np.ndarray, windows: List[Tuple[int, int, int]],
                lams: np.ndarray) -> np.ndarray:
    """The generalised cross-validation score of each penalty in ``lams`` (L,), for x and y: (L, 2).

    V(lam) = mean((y_i - f(t_i))^2) / mean(1 - A_ii)^2 (Craven & Wahba 1979), A the smoother's
    influence matrix, both means over the counted points of the ``windows``
    (:func:`_gcv_windows`), each window smoothed on its own. Per window and penalty:
    M = R + lam Q^T Q = L D L^T (banded, no fill-in), gamma = M^-1 Q^T y, the residuals
    y - f = lam Q gamma, and 1 - A_ii = lam (Q M^-1 Q^T)_ii from the five central bands of
    M^-1 by Hutchinson & de Hoog's (1985) recursion. The recursions run along the window, all
    windows and penalties at once: O(GCV_WINDOW_POINTS) numpy steps on (windows, penalties) arrays.
    """
    m = min(GCV_WINDOW_POINTS, len(t))
    nn = m - 2
    starts = np.array([w[0] for w in windows])
    idx = starts[:, None] + np.arange(m)
    tw, yw = t[idx], pts[idx]                                     # (K, m), (K, m, 2)
    h = np.diff(tw, axis=1)
    q = _second_differences(h)                                    # 3 x (K, nn)
    r0, r1, qq0, qq1, qq2 = _reinsch_bands(h, q)
    lam = np.asarray(lams, dtype=float)[None, None, :]            # (1, 1, L)
    d = r0.T[:, :, None] + lam * qq0.T[:, :, None]                # (nn, K, L)
    e = r1.T[:, :, None] + lam * qq1.T[:, :, None]
    f = lam * qq2.T[:, :, None]
    qty = (q[0][..., None] * yw[:, :-2] + q[1][..., None] * yw[:, 1:-1]
           + q[2][..., None] * yw[:, 2:]).transpose(1, 0, 2)[:, :, None, :]   # (nn, K, 1, 2)
    shape = d.shape
    D, l1, l2 = np.empty(shape), np.empty(shape), np.empty(shape)
    u = np.empty(shape + (2,))
    for i in range(nn):  # L D L^T and the forward substitution L u = Q^T y
        di, ei, ui = d[i], e[i], qty[i]
        if i >= 1:
            di = di - D[i - 1] * l1[i - 1] ** 2
            ei = ei - D[i - 1] * l1[i - 1] * l2[i - 1]
            ui = ui - l1[i - 1][..., None] * u[i - 1]
        if i >= 2:
            di = di - D[i - 2] * l2[i - 2] ** 2
            ui = ui - l2[i - 2][..., None] * u[i - 2]
        D[i], l1[i], l2[i], u[i] = di, ei / di, f[i] / di, ui
    u /= D[..., None]
    gam = np.empty_like(u)
    s0, s1, s2 = np.empty(shape), np.zeros(shape), np.zeros(shape)
    for i in range(nn - 1, -1, -1):  # L^T gamma = D^-1 u, and the bands S0, S1, S2 of M^-1
        gi = u[i]
        b1 = b2 = 0.0
        if i + 1 < nn:
            gi = gi - l1[i][..., None] * gam[i + 1]
            b1, b2 = -l1[i] * s0[i + 1], -l1[i] * s1[i + 1]
        if i + 2 < nn:
            gi = gi - l2[i][..., None] * gam[i + 2]
            b1, b2 = b1 - l2[i] * s1[i + 1], b2 - l2[i] * s0[i + 2]
        gam[i], s1[i], s2[i] = gi, b1, b2
        s0[i] = 1.0 / D[i] - l1[i] * b1 - l2[i] * b2
    # column a of Q holds q0[a], q1[a], q2[a] in rows a, a+1, a+2
    q0, q1, q2 = (qj.T[:, :, None] for qj in q)                   # (nn, K, 1)
    lev = np.zeros((m,) + shape[1:])                              # (Q M^-1 Q^T)_rr
    lev[:-2] += q0 * q0 * s0
    lev[1:-1] += q1 * q1 * s0
    lev[2:] += q2 * q2 * s0
    lev[1:-2] += 2.0 * q1[:-1] * q0[1:] * s1[:-1]                 # columns a, a+1 share rows a+1, a+2
    lev[2:-1] += 2.0 * q2[:-1] * q1[1:] * s1[:-1]
    lev[2:-2] += 2.0 * q2[:-2] * q0[2:] * s2[:-2]                 # columns a, a+2 share row a+2
    lev *= lam                                                    # 1 - A_rr: (m, K, L)
    res = np.zeros((m,) + shape[1:] + (2,))                       # Q gamma, then y - f = lam Q gamma
    res[:-2] += q0[..., None] * gam
    res[1:-1] += q1[..., None] * gam
    res[2:] += q2[..., None] * gam
    res *= lam[..., None]                                         # (m, K, L, 2)
    rows = starts[None, :] + np.arange(m)[:, None]
    counted = np.zeros((m, len(windows)), dtype=bool)
    for k, (_, lo, hi) in enumerate(windows):
        counted[:, k] = (rows[:, k] >= lo) & (rows[:, k] < hi)
    w = counted[..., None].astype(float)
    n_counted = float(counted.sum())
    rss = np.einsum("rkl,rklc->lc", w, res * res)
    trace = np.einsum("rkl,rkl->l", w, lev)
    return n_counted * rss / (trace ** 2)[:, None]


def _gcv_lam(t: np.ndarray, pts: np.ndarray) -> Tuple[float, float]:
    """The penalties (lam_x, lam_y) that minimise :func:`_window_gcv` over ``GCV_LOG10_RANGE``.

    A grid search in log10(lam / h^3) (h the median spacing of ``t``): steps of 0.25 over the
    range, then 0.05 and 0.01 around the best so far (+-5 steps each); three batched evaluations,
    so the time is bounded whatever the number of points.
    """
    scale = float(np.median(np.diff(t))) ** 3
    windows = _gcv_windows(len(t))
    lo, hi = GCV_LOG10_RANGE
    grid = np.linspace(lo, hi, int(round((hi - lo) / 0.25)) + 1)
    score = _window_gcv(t, pts, windows, scale * 10.0 ** grid)
    best = grid[np.nanargmin(score, axis=0)]                      # (2,)
    for step in (0.05, 0.01):
        cand = np.clip(best[:, None] + step * np.arange(-5, 6), lo, hi)   # (2, 11)
        score = _window_gcv(t, pts, windows, scale * 10.0 ** cand.reshape(-1))
        best = np.array([cand[0, np.nanargmin(score[:11, 0])], cand[1, np.nanargmin(score[11:, 1])]])
    return float(scale * 10.0 ** best[0]), float(scale * 10.0 ** best[1])
