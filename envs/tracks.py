"""Tracks: named analytic roads, waypoint arrays and circuit CSV files, all as :class:`ReferencePath`.

``make_track(spec, seed=None)`` accepts

* a registered name (:func:`available_tracks`; :func:`register_track` adds one):

  - ``"paper"`` (default): a park test road like the paper's Fig. 7 (Section 4): 40 m straight;
    right-angle right turn of peak curvature 0.168 1/m (R = 1/0.168 = 5.95 m, the value the paper
    reports for its first turn); 40 m straight; the same right turn; 30 m straight; an S-curve of
    two opposite R = 40 m arcs of 25 deg; 30 m straight; a 3.5 m cosine lane change over 30 m;
    40 m straight (263.9 m). Built exactly from its curvature profile.
  - ``"double-lane-change"``: ISO 3888-1 geometry: 15 m entry, 30 m transition, 25 m offset lane,
    25 m transition, 15 m exit, 3.5 m lateral offset (cosine transitions), with 30 m lead-in and
    lead-out straights.
  - ``"straight"``: 300 m along +x.
  - ``"random"``: a seeded procedural road (straights, arcs, S-bends, lane changes), about
    200-300 m, different for each ``seed`` (the env draws a new seed at each reset). Its arcs have
    radii drawn uniformly from [``min_radius_m``, ``max_radius_m``] (default 8-60 m; the env's
    ``random_min_radius_m`` / ``random_max_radius_m``); with ``bends=False`` (the env's
    ``random_bends``) only straights and arcs. With ``survey_noise_m`` > 0 (the env's
    ``random_survey_noise_m``) the road is the one a survey would give: its centre line sampled every
    :data:`SURVEY_SPACING_M`, each point moved by Gaussian noise of that standard deviation, and the
    points smoothed by the waypoint spline, as a circuit's file is (:func:`random_track`).
  - ``"corners"``: a seeded procedural road of right-angle turns (left or right; R drawn from the same
    ``min_radius_m`` / ``max_radius_m``) 25-45 m apart, redrawn like ``"random"``
    (:func:`corners_track`): ``"paper"``'s turn as a family, at the radii one chooses. ``bends`` does
    not apply; ``survey_noise_m`` does.
  - ``"Norisring"``, ``"BrandsHatch"``, ``"Zandvoort"``: real circuits, one closed lap each, shipped
    as package data in ``envs/data/tracks`` (TUMFTM racetrack database, LGPL-3.0; see its README).

* an (N, 2) array of waypoints in metres (an open path, smoothed and resampled; real numbers only:
  complex numbers, strings, booleans and object arrays are refused);
* a CSV file path in the format of ``envs/data/tracks/``: first two columns ``x_m, y_m``, ``#``
  comment lines (and one non-numeric header line) and further columns ignored. A file of 10 or more points whose last
  point lies within two (median) point spacings of its first is a closed lap and becomes one full lap.
* a :class:`ReferencePath` (returned as is).

Waypoint tracks (arrays, CSV files, the circuits) are smoothed by a cubic smoothing spline whose
penalty generalised cross-validation chooses; ``make_track(spec, smoothing=...)`` sets it instead
(``0`` interpolates the points), and the env takes the path so built as its ``config["track"]``. A
path that passes farther than ``envs.path.WAYPOINT_TOLERANCE_M`` from a waypoint warns
(:class:`~envs.path.WaypointDeviationWarning`).

Bad input raises ``ValueError`` naming the problem.
"""
from __future__ import annotations

import functools
import io
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Union

import numpy as np

from envs.path import ReferencePath, WaypointDeviationWarning, _real_scalar, as_waypoints

#: Peak curvature of the paper's right-angle turns (1/m), as reported in its Section 4.
PAPER_TURN_CURVATURE = 0.168
#: Lateral offset of the lane changes (m).
LANE_CHANGE_OFFSET_M = 3.5

_DENSE_STEP_M = 0.005      # sampling of the analytic segments before uniform resampling
_SPACING_M = ReferencePath.DEFAULT_SPACING_M

TrackSpec = Union[str, os.PathLike, np.ndarray, Sequence[Sequence[float]], ReferencePath, None]


# ----------------------------------------------------------------------------------------------
# analytic segments: each returns dense local arrays (s, x, y, heading, curvature) from the origin
# with heading 0
# ----------------------------------------------------------------------------------------------
def _arc(length: float, kappa: float):
    """Straight (kappa = 0) or circular arc of the given length (m) and curvature (1/m)."""
    n = max(2, int(math.ceil(length / _DENSE_STEP_M)) + 1)
    s = np.linspace(0.0, length, n)
    if kappa == 0.0:
        x, y = s.copy(), np.zeros_like(s)
    else:
        x = np.sin(kappa * s) / kappa
        y = (1.0 - np.cos(kappa * s)) / kappa
    return s, x, y, kappa * s, np.full_like(s, kappa)


def _turn(angle_rad: float, kappa: float):
    """Arc turning by ``angle_rad`` (signed: right turns negative) at |curvature| ``kappa``."""
    return _arc(abs(angle_rad) / kappa, math.copysign(kappa, angle_rad))


def _lane_change(offset: float, length: float):
    """Cosine lane change: y(x) = offset/2 * (1 - cos(pi x / length)), 0 <= x <= length."""
    n = max(2, int(math.ceil(length / (_DENSE_STEP_M / 4))) + 1)
    x = np.linspace(0.0, length, n)
    w = math.pi / length
    y = 0.5 * offset * (1.0 - np.cos(w * x))
    dy = 0.5 * offset * w * np.sin(w * x)
    d2y = 0.5 * offset * w * w * np.cos(w * x)
    ds = np.sqrt(1.0 + dy * dy)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(x))])
    return s, x, y, np.arctan(dy), d2y / ds ** 3


def _compose(segments: List[tuple], name: str, spacing: float = _SPACING_M) -> ReferencePath:
    """Chain local segments pose-to-pose and resample at uniform arc length."""
    S, X, Y, H, K = [], [], [], [], []
    x0 = y0 = th0 = s0 = 0.0
    for k, (s, x, y, h, kap) in enumerate(segments):
        c, sn = math.cos(th0), math.sin(th0)
        gx, gy = x0 + c * x - sn * y, y0 + sn * x + c * y
        sl = slice(0, None) if k == 0 else slice(1, None)
        S.append(s0 + s[sl]); X.append(gx[sl]); Y.append(gy[sl]); H.append(th0 + h[sl]); K.append(kap[sl])
        x0, y0, th0, s0 = float(gx[-1]), float(gy[-1]), th0 + float(h[-1]), s0 + float(s[-1])
    s, x, y, h, kap = (np.concatenate(a) for a in (S, X, Y, H, K))
    n = max(1, int(math.ceil(s[-1] / spacing - 1e-9)))
    su = np.linspace(0.0, s[-1], n + 1)
    # the dense samples are 5 mm apart, so linear interpolation is exact to ~1e-6 m; a curvature
    # step at a segment joint lands between two stations (one intermediate value)
    return ReferencePath.from_arrays(su, np.interp(su, s, x), np.interp(su, s, y), np.interp(su, s, h),
                                     np.interp(su, s, kap), name=name)


@functools.lru_cache(maxsize=4)
def paper_track() -> ReferencePath:
    """The ``"paper"`` park road (see module docstring); peak |curvature| 0.168 1/m on both right turns."""
    k = PAPER_TURN_CURVATURE
    s_curve = math.radians(25.0)
    return _compose([
        _arc(40.0, 0.0),
        _turn(-math.pi / 2, k),
        _arc(40.0, 0.0),
        _turn(-math.pi / 2, k),
        _arc(30.0, 0.0),
        _turn(+s_curve, 1.0 / 40.0),
        _turn(-s_curve, 1.0 / 40.0),
        _arc(30.0, 0.0),
        _lane_change(LANE_CHANGE_OFFSET_M, 30.0),
        _arc(40.0, 0.0),
    ], name="paper")


@functools.lru_cache(maxsize=4)
def double_lane_change_track(lead_m: float = 30.0) -> ReferencePath:
    """ISO 3888-1 double lane change centre line (15/30/25/25/15 m, 3.5 m offset) with lead-in/out."""
    a = LANE_CHANGE_OFFSET_M
    return _compose([
        _arc(lead_m + 15.0, 0.0),
        _lane_change(a, 30.0),
        _arc(25.0, 0.0),
        _lane_change(-a, 25.0),
        _arc(15.0 + lead_m, 0.0),
    ], name="double-lane-change")


@functools.lru_cache(maxsize=2)
def straight_track(length_m: float = 300.0) -> ReferencePath:
    """A straight road along +x."""
    return _compose([_arc(length_m, 0.0)], name="straight")


#: Default radius range (m) of the ``"random"`` road's arcs.
RANDOM_MIN_RADIUS_M = 8.0
RANDOM_MAX_RADIUS_M = 60.0
#: The largest arc radius (m) of a procedural road: a right-angle turn of it is 15.7 km, sampled every
#: 5 mm while it is built, so that no radius makes a road take unbounded time or memory.
MAX_ARC_RADIUS_M = 1e4
#: The smallest: four stations of the path's 0.25 m spacing per radian of turn, so that the stored
#: curvature (one value per station) still holds each arc; below it the path's samples cut the turns.
MIN_ARC_RADIUS_M = 1.0
#: Point spacing (m) of a surveyed ``"random"`` road (``survey_noise_m`` > 0): 1 m keeps 10 degrees of
#: heading between points on the car's tightest (5.6 m) arcs, where the circuits' 5 m would cut them.
SURVEY_SPACING_M = 1.0
#: The largest survey noise (m, standard deviation per coordinate): ten times a survey-grade (RTK GNSS)
#: 1-2 cm; beyond it the smoothing, not the road, would decide the curvature.
MAX_SURVEY_NOISE_M = 0.1


def random_track(seed: Optional[int] = None, *, min_length_m: float = 200.0,
                 min_radius_m: float = RANDOM_MIN_RADIUS_M, max_radius_m: float = RANDOM_MAX_RADIUS_M,
                 bends: bool = True, survey_noise_m: float = 0.0) -> ReferencePath:
    """A procedural road from ``seed``: straights, arcs (R uniform in [min_radius_m, max_radius_m]), S-bends
    (R 15-60 m) and lane changes. The defaults give the same road for a seed as before the radius arguments.
    ``bends=False`` draws straights and arcs only (a circuit's make-up: no S-bends or lane changes).

    ``survey_noise_m`` > 0 gives the road as measured, not as designed: the exact road of ``seed`` is
    sampled every :data:`SURVEY_SPACING_M` of arc length, each point's x and y move by independent
    N(0, survey_noise_m^2) draws (from the same seeded stream, after the road's), and
    :meth:`ReferencePath.from_waypoints` smooths the points with its GCV-chosen spline, the way
    the circuits' measured centre lines are read. Its curvature then varies by small amounts
    everywhere, as a measured road's does, where the designed road's is piecewise: constant on each
    arc and straight (docs/design.md). 0 (default): the designed road, exactly.
    """
    _check_procedural("random", min_length_m, min_radius_m, max_radius_m, survey_noise_m)
    _check_seed("random", seed)
    rng = np.random.default_rng(seed)
    segs = [_arc(float(rng.uniform(20.0, 30.0)), 0.0)]
    total = segs[0][0][-1]
    while total < min_length_m:
        kind = rng.choice(4, p=[0.25, 0.35, 0.2, 0.2]) if bends else rng.choice(2, p=[0.4, 0.6])
        sign = 1.0 if rng.random() < 0.5 else -1.0
        if kind == 0:
            new = [_arc(float(rng.uniform(8.0, 35.0)), 0.0)]
        elif kind == 1:
            radius = float(rng.uniform(min_radius_m, max_radius_m))
            new = [_turn(sign * math.radians(rng.uniform(20.0, 100.0)), 1.0 / radius), _arc(float(rng.uniform(5.0, 20.0)), 0.0)]
        elif kind == 2:
            radius = float(rng.uniform(15.0, 60.0))
            ang = math.radians(rng.uniform(10.0, 35.0))
            new = [_turn(sign * ang, 1.0 / radius), _turn(-sign * ang, 1.0 / radius), _arc(float(rng.uniform(5.0, 20.0)), 0.0)]
        else:
            new = [_lane_change(sign * float(rng.uniform(2.0, 4.0)), float(rng.uniform(20.0, 40.0))),
                   _arc(float(rng.uniform(5.0, 20.0)), 0.0)]
        segs += new
        total += sum(seg[0][-1] for seg in new)
    segs.append(_arc(30.0, 0.0))
    return _surveyed(_compose(segs, name=f"random-{seed}" if seed is not None else "random"), rng, survey_noise_m)


def _check_procedural(what: str, min_length_m: float, min_radius_m: float, max_radius_m: float,
                      survey_noise_m: float) -> None:
    """``ValueError`` naming the argument of a procedural road (``random``, ``corners``) that is out of range."""
    if not 0.0 <= survey_noise_m <= MAX_SURVEY_NOISE_M:
        raise ValueError(f"{what} track survey_noise_m must be in [0, {MAX_SURVEY_NOISE_M:g}] m, "
                         f"got {survey_noise_m!r}")
    if not MIN_ARC_RADIUS_M <= min_radius_m <= max_radius_m <= MAX_ARC_RADIUS_M:
        raise ValueError(f"{what} track radii must satisfy {MIN_ARC_RADIUS_M:g} <= min_radius_m <= max_radius_m <= "
                         f"{MAX_ARC_RADIUS_M:g} m, got {min_radius_m!r}, {max_radius_m!r}")
    if not 0.0 < min_length_m <= 1e5:
        raise ValueError(f"{what} track min_length_m must be in (0, 1e5] m, got {min_length_m!r}")


def _check_seed(what: str, seed) -> None:
    """``ValueError`` naming the seed of a procedural road unless it is None or an integer >= 0."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0):
        raise ValueError(f"{what} track seed must be None or an integer >= 0, got {seed!r:.80}")


def _surveyed(road: ReferencePath, rng: np.random.Generator, survey_noise_m: float) -> ReferencePath:
    """``road`` as a survey gives it (:func:`random_track`'s ``survey_noise_m``); ``road`` itself for 0."""
    if survey_noise_m == 0.0:
        return road
    n = max(2, int(math.ceil(road.length / SURVEY_SPACING_M)) + 1)
    s = np.linspace(0.0, road.length, n)
    points = np.column_stack([np.interp(s, road.s, road.x), np.interp(s, road.s, road.y)])
    points += rng.normal(0.0, survey_noise_m, points.shape)
    return ReferencePath.from_waypoints(points, name=f"{road.name}-surveyed")


#: Length range (m) of the straights between the ``"corners"`` road's right-angle turns: long enough
#: for the car to reach its speed limit again and settle before the next turn, as it does in the 40 m
#: between the two turns of ``"paper"``.
CORNERS_STRAIGHT_M = (25.0, 45.0)


def corners_track(seed: Optional[int] = None, *, min_length_m: float = 200.0,
                  min_radius_m: float = RANDOM_MIN_RADIUS_M, max_radius_m: float = RANDOM_MAX_RADIUS_M,
                  survey_noise_m: float = 0.0) -> ReferencePath:
    """A procedural road of right-angle turns from ``seed``: a 20-40 m straight, then right-angle turns
    (left or right with equal odds, R uniform in [min_radius_m, max_radius_m]) each followed by a
    straight of :data:`CORNERS_STRAIGHT_M`, until ``min_length_m``, then 30 m of straight.

    The turn of ``"paper"`` (R = 5.95 m after 40 m of straight) as a family: with radii near the
    car's limit (5.6 m) each turn is taken at the edge of what the steering can do, arriving at full
    speed. ``"random"``'s arcs (20-100 degrees, 5-20 m apart) rarely make such a run. Three turns
    the same way bring the road back across itself (at R 6-6.5 m about one road in four passes
    within 4 m of its own earlier part); the env follows the path from the car's last station, so
    a crossing changes nothing for the car, but a rendering shows both parts.
    ``survey_noise_m`` as for :func:`random_track`.
    """
    _check_procedural("corners", min_length_m, min_radius_m, max_radius_m, survey_noise_m)
    _check_seed("corners", seed)
    rng = np.random.default_rng(seed)
    segs = [_arc(float(rng.uniform(20.0, 40.0)), 0.0)]
    total = segs[0][0][-1]
    while total < min_length_m:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        radius = float(rng.uniform(min_radius_m, max_radius_m))
        new = [_turn(sign * math.pi / 2, 1.0 / radius), _arc(float(rng.uniform(*CORNERS_STRAIGHT_M)), 0.0)]
        segs += new
        total += sum(seg[0][-1] for seg in new)
    segs.append(_arc(30.0, 0.0))
    return _surveyed(_compose(segs, name=f"corners-{seed}" if seed is not None else "corners"), rng, survey_noise_m)


# ----------------------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------------------
#: The largest track CSV read (bytes): room for more points than a path may hold
#: (:data:`envs.path.MAX_PATH_SAMPLES`) at any sane precision, so that no file makes a load take
#: unbounded time or memory.
MAX_TRACK_FILE_BYTES = 128 * 1024 * 1024


def read_track_csv(path: Union[str, os.PathLike]) -> np.ndarray:
    """The (N, 2) ``x_m, y_m`` points of a track CSV (``#`` comments and extra columns ignored);
    ``ValueError`` for a file that cannot be read, is not text, is over :data:`MAX_TRACK_FILE_BYTES`
    or holds no points."""
    path = os.fspath(path)
    try:
        with open(path, "r", encoding="utf-8") as fh:
            too_big = ValueError(f"track file {path!r} is over {MAX_TRACK_FILE_BYTES:,} bytes (MAX_TRACK_FILE_BYTES)")
            if os.fstat(fh.fileno()).st_size > MAX_TRACK_FILE_BYTES:
                raise too_big
            text = fh.read(MAX_TRACK_FILE_BYTES + 1)  # characters, each at least a byte: a file that grew
            if len(text) > MAX_TRACK_FILE_BYTES:
                raise too_big
            lines = io.StringIO(text).readlines()  # split as readlines splits
    except OSError as exc:
        raise ValueError(f"track file {path!r} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"track file {path!r} is not a text CSV file") from None
    pts = _read_fast(lines)
    if pts is not None:
        return pts
    rows = []
    header_seen = False
    for lineno, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        cols = [c.strip() for c in text.replace(";", ",").split(",")]
        if len(cols) < 2:
            raise ValueError(f"track file {path!r} line {lineno}: expected at least two columns x_m,y_m, got {text!r}")
        try:
            rows.append((float(cols[0]), float(cols[1])))
        except ValueError:
            if not rows and not header_seen:
                header_seen = True  # one non-numeric header line such as "x_m,y_m"
                continue
            raise ValueError(f"track file {path!r} line {lineno}: x_m,y_m are not numbers: {text!r}") from None
    if not rows:
        raise ValueError(f"track file {path!r} contains no x_m,y_m points")
    pts = np.asarray(rows, dtype=float)
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"track file {path!r} contains NaN or inf coordinates")
    return pts


def _read_fast(lines: List[str]) -> Optional[np.ndarray]:
    """The points of a well-formed track file by numpy's C parser (no Python work per line), or None.

    None where the parser refuses something (the line-by-line reader then names the line) or
    finds no points; it accepts a subset of what the line-by-line reader does, with the same values.
    """
    import warnings

    skip = 0
    for lineno, line in enumerate(lines, 1):  # one non-numeric header line before the first point
        text = line.split("#", 1)[0].strip()
        if text:
            cols = text.replace(";", ",").split(",")
            if len(cols) < 2:
                return None
            try:
                float(cols[0]), float(cols[1])
            except ValueError:
                skip = lineno
            break
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": the slow reader says so
            pts = np.loadtxt(io.StringIO("".join(lines[skip:]).replace(";", ",")), delimiter=",", comments="#",
                             usecols=(0, 1), ndmin=2, dtype=np.float64)
    except ValueError:
        return None
    if pts.shape[0] == 0 or not np.all(np.isfinite(pts)):
        return None
    return pts


@functools.lru_cache(maxsize=16)
def _csv_track(path: str, mtime: float, smoothing: Optional[float] = None) -> ReferencePath:
    pts = read_track_csv(path)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-9
    p = pts[keep]
    closed = False
    if len(p) >= 10:
        spacing = float(np.median(np.hypot(*np.diff(p, axis=0).T)))
        closed = math.hypot(*(p[-1] - p[0])) <= 2.0 * spacing
    try:
        return ReferencePath.from_waypoints(pts, name=os.path.splitext(os.path.basename(path))[0], closed=closed,
                                            smoothing=smoothing)
    except ValueError as exc:
        raise ValueError(f"track file {path!r}: {exc}") from None


# ----------------------------------------------------------------------------------------------
# the registry
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackEntry:
    """A named track: how to build it, one line of doc, and whether the env redraws it each reset.

    ``build(seed, **options)`` returns the :class:`ReferencePath`; a ``redrawn`` track's builder is
    called at every reset with the reset's seed and the env's ``min_radius_m`` / ``max_radius_m`` / ``bends`` /
    ``survey_noise_m`` (from ``random_min_radius_m`` / ``random_max_radius_m`` / ``random_bends`` /
    ``random_survey_noise_m``); the others are built once, ``seed=None``.
    ``source``: the CSV file of a waypoint track (the circuits), which ``make_track(name,
    smoothing=...)`` smooths as asked; None for a track built exactly.
    """

    name: str
    build: Callable[..., ReferencePath]
    doc: str
    redrawn: bool = False
    source: Optional[str] = None


_TRACKS: Dict[str, TrackEntry] = {}

#: The real circuits shipped with the package (``envs/data/tracks``, LGPL-3.0, see its README).
CIRCUITS_DIR = Path(__file__).resolve().parent / "data" / "tracks"


def register_track(name: str, build: Callable[..., ReferencePath], doc: str, redrawn: bool = False, *,
                   source: Optional[str] = None) -> None:
    """Make ``build`` available as ``make_track(name)`` and as the env's ``config["track"] = name``.

    ``source``: the CSV file the track's waypoints come from, if any (see :class:`TrackEntry`).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"a track name must be a non-empty string, got {name!r}")
    _TRACKS[name] = TrackEntry(name, build, doc, redrawn, source)


def available_tracks() -> List[str]:
    """The registered track names, in registration order."""
    return list(_TRACKS)


def track_entry(name: str) -> TrackEntry:
    """The registry entry of ``name``; ``ValueError`` listing the names if it is unknown."""
    try:
        return _TRACKS[name]
    except KeyError:
        raise ValueError(f"unknown track {name!r}; valid names: {', '.join(_TRACKS)} "
                         "(or an (N, 2) waypoint array or a CSV file path)") from None


def tracks_help() -> str:
    """One line per registered track: ``name: doc`` (for command-line help)."""
    return "; ".join(f"{e.name} ({e.doc})" for e in _TRACKS.values())


register_track("paper", lambda seed=None: paper_track(),
               "a park road like the paper's Fig. 7, 264 m, two R = 5.95 m right-angle turns")
register_track("double-lane-change", lambda seed=None: double_lane_change_track(),
               "ISO 3888-1 double lane change, 3.5 m offset")
register_track("random", lambda seed=None, **options: random_track(seed, **options),
               "a seeded procedural road, redrawn at each reset", redrawn=True)
register_track("corners", lambda seed=None, bends=True, **options: corners_track(seed, **options),
               "a seeded procedural road of right-angle turns 25-45 m apart, redrawn at each reset "
               "(random_bends does not apply)", redrawn=True)
register_track("straight", lambda seed=None: straight_track(), "a 300 m straight (the recovery scenarios' road)")
for _csv in sorted(CIRCUITS_DIR.glob("*.csv")):
    register_track(_csv.stem, lambda seed=None, _p=str(_csv): _csv_track(_p, os.path.getmtime(_p)),
                   f"real circuit, one closed lap ({_csv.name}, TUMFTM racetrack database)", source=str(_csv))


# ----------------------------------------------------------------------------------------------
def make_track(spec: TrackSpec = "paper", seed: Optional[int] = None, *,
               smoothing: Optional[float] = None) -> ReferencePath:
    """A :class:`ReferencePath` from a track name, waypoint array, CSV path or path.

    Args:
        spec: see the module docstring; ``None`` means ``"paper"``.
        seed: seeds a redrawn track such as ``"random"`` (ignored by the others).
        smoothing: the smoothing penalty of a waypoint track (an array, a CSV file or a shipped
            circuit), as :meth:`ReferencePath.from_waypoints` takes it (m^3; ``0`` interpolates the
            waypoints; None: chosen by generalised cross-validation). The env takes the path
            built here as ``config["track"]``.

    Warns:
        WaypointDeviationWarning: the smoothed path strays from its waypoints (see
            :meth:`ReferencePath.from_waypoints`).

    Raises:
        ValueError: unknown name (lists :func:`available_tracks`), unreadable/unparsable file, NaN,
            complex numbers, strings or objects as coordinates, fewer than 2 distinct points, a
            path too long for its spacing, or ``smoothing`` for a track that is built exactly.
    """
    if smoothing is not None:
        smoothing = _real_scalar("smoothing", smoothing)
    if spec is None:
        spec = "paper"
    if isinstance(spec, ReferencePath):
        if smoothing is not None:
            raise ValueError("smoothing applies to waypoint tracks; a ReferencePath is taken as it is")
        return spec
    if isinstance(spec, (str, os.PathLike)):
        text = os.fspath(spec)
        if isinstance(spec, str) and text in _TRACKS:
            entry = _TRACKS[text]
            if smoothing is None:
                return entry.build(seed)
            if entry.source is None:
                raise ValueError(f"track {text!r} is built exactly; smoothing applies to waypoint tracks "
                                 "(arrays, CSV files and the shipped circuits)")
            return _csv_track(entry.source, os.path.getmtime(entry.source), smoothing)
        if os.path.isfile(text):
            return _csv_track(os.path.abspath(text), os.path.getmtime(text), smoothing)
        if text.lower().endswith(".csv") or os.sep in text:
            raise ValueError(f"track file {text!r} does not exist")
        track_entry(text)  # raises, listing the names
    try:
        pts = as_waypoints(spec, "track waypoints")
    except ValueError:
        if isinstance(spec, (np.ndarray, Sequence)) or hasattr(spec, "__array__"):
            raise
        raise ValueError(f"track must be a name ({', '.join(_TRACKS)}), an (N, 2) array or a CSV path; "
                         f"got {type(spec).__name__}") from None
    return ReferencePath.from_waypoints(pts, name="waypoints", smoothing=smoothing)


__all__ = ["CORNERS_STRAIGHT_M", "MAX_ARC_RADIUS_M", "MAX_SURVEY_NOISE_M", "MIN_ARC_RADIUS_M", "MAX_TRACK_FILE_BYTES",
           "PAPER_TURN_CURVATURE",
           "RANDOM_MIN_RADIUS_M",
           "RANDOM_MAX_RADIUS_M", "SURVEY_SPACING_M", "TrackEntry",
           "WaypointDeviationWarning", "available_tracks", "make_track", "paper_track", "double_lane_change_track",
           "corners_track", "random_track", "read_track_csv", "register_track", "track_entry", "tracks_help"]
