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
from typing import NamedTuple, Optional, Union

import numpy as np

from clothoid import wrap_angle

ArrayLike = Union[float, np.ndarray]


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
        arrays = [np.asarray(a, dtype=np.float64).reshape(-1) for a in (s, x, y, heading, curvature)]
        n = arrays[0].size
        for label, a in zip(("s", "x", "y", "heading", "curvature"), arrays):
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

        Steps: drop repeated points; parametrise by chord length; fit a cubic smoothing spline to
        x(t) and y(t) (scipy's ``make_smoothing_spline``; its penalty ``lam`` is chosen by
        generalised cross-validation unless ``smoothing`` is given; ``smoothing=0`` interpolates);
        resample at uniform arc length ``spacing``; heading and curvature
        ``kappa = (x'y'' - y'x'') / |r'|^3`` come from the spline's analytic derivatives, which is
        robust where finite differences of noisy points are not. A cubic spline's curvature rings
        (Gibbs-like overshoot) next to curvature steps such as straight-to-arc joints, on the scale
        of the point spacing; the curvature is therefore averaged with a Gaussian of standard
        deviation ``curvature_smoothing_m`` (default: the median waypoint spacing), a positive
        kernel that cannot overshoot. On the ``"paper"`` road sampled every 0.25-1 m this recovers
        the 0.168 1/m turn peak; on the 5 m OSM circuits it gives values close to the
        finite-difference estimates of ``shared/tracks/README.md``.

        ``closed=True``: the points are one lap whose last point need not repeat the first; the
        fit wraps around (no kink at the seam) and the path runs one full lap from the first
        point back to it.

        Raises:
            ValueError: not an (N, 2) array, NaN/inf, or fewer than 2 distinct points.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"waypoints must be an (N, 2) array, got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("waypoints contain NaN or inf")
        if not (spacing > 0 and math.isfinite(spacing)):
            raise ValueError(f"spacing must be a positive finite length, got {spacing!r}")
        if smoothing is not None and not (smoothing >= 0 and math.isfinite(smoothing)):
            raise ValueError(f"smoothing must be None or a finite value >= 0, got {smoothing!r}")
        # drop consecutive repeats (and, for a lap, a last point that repeats the first)
        keep = np.ones(len(pts), dtype=bool)
        if len(pts) > 1:
            keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-9
        pts = pts[keep]
        if closed and len(pts) > 2 and math.hypot(*(pts[-1] - pts[0])) <= 1e-9:
            pts = pts[:-1]
        if len(pts) < 2:
            raise ValueError(f"waypoints need at least 2 distinct points, got {len(pts)}")
        closed = bool(closed and len(pts) >= 3)
        if curvature_smoothing_m is not None and not (curvature_smoothing_m >= 0 and math.isfinite(curvature_smoothing_m)):
            raise ValueError(f"curvature_smoothing_m must be None or a finite length >= 0, got {curvature_smoothing_m!r}")

        seg = np.hypot(*np.diff(pts, axis=0).T)
        sigma_m = float(np.median(seg)) if curvature_smoothing_m is None else float(curvature_smoothing_m)
        t = np.concatenate([[0.0], np.cumsum(seg)])
        if closed:
            t_end = t[-1] + math.hypot(*(pts[0] - pts[-1]))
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
        n = max(1, int(math.ceil(total / spacing - 1e-9)))
        s = np.linspace(0.0, total, n + 1)
        ts = np.interp(s, sf, tf)
        p, d1, d2 = spl(ts), spl(ts, 1), spl(ts, 2)
        if closed:
            p[-1] = p[0]
        heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
        sigma = sigma_m / (total / n)
        if sigma > 0.05 and n >= 2:
            from scipy.ndimage import gaussian_filter1d
            if closed:
                kappa[:-1] = gaussian_filter1d(kappa[:-1], sigma, mode="wrap")
                kappa[-1] = kappa[0]
            else:
                kappa = gaussian_filter1d(kappa, sigma, mode="nearest")
        return cls(s, p[:, 0], p[:, 1], heading, kappa, name=name, loop=closed)

    @classmethod
    def _straight(cls, p0, p1, spacing: float, name: str) -> "ReferencePath":
        total = float(math.hypot(*(np.asarray(p1) - np.asarray(p0))))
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
        if not np.all(np.isfinite(sa)):
            raise ValueError("interpolate: s contains NaN or inf")
        shape = sa.shape
        sv = sa.reshape(-1)
        laps = None
        if self.loop and (np.any(sv < 0.0) or np.any(sv > self.length)):
            laps = np.floor(sv / self.length)
            sv = np.clip(sv - laps * self.length, 0.0, self.length)
        n = self._n
        if self._uniform:
            i = np.clip(np.floor(sv / self._ds).astype(np.int64), 0, n - 2)
        else:
            i = np.clip(np.searchsorted(self.s, sv, side="right") - 1, 0, n - 2)
        s0, s1 = self.s[i], self.s[i + 1]
        h = s1 - s0
        u = np.clip((sv - s0) / h, 0.0, 1.0)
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
        before, after = sv < 0.0, sv > self.length
        if np.any(before):
            d = sv[before]
            x[before] = self.x[0] + d * math.cos(self.heading[0])
            y[before] = self.y[0] + d * math.sin(self.heading[0])
            th[before] = self.heading[0]
            k[before] = 0.0
        if np.any(after):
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


def _fit_spline(t: np.ndarray, pts: np.ndarray, smoothing: Optional[float]):
    """A C2 spline r(t) = (x(t), y(t)) through / near the points; callable as spl(t, nu)."""
    from scipy.interpolate import make_interp_spline, make_smoothing_spline

    if smoothing == 0.0 or len(t) < 5:
        k = min(3, len(t) - 1)
        return make_interp_spline(t, pts, k=k, axis=0)
    lam = None if smoothing is None else float(smoothing)
    sx = make_smoothing_spline(t, pts[:, 0], lam=lam)
    sy = make_smoothing_spline(t, pts[:, 1], lam=lam)

    def spl(tt, nu=0):
        return np.stack([sx(tt, nu), sy(tt, nu)], axis=-1)

    return spl
