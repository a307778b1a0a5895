"""ReferencePath: construction, interpolation, projection (envs/path.py)."""
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from clothoid import wrap_angle
from envs.path import Projection, ReferencePath
from envs.tracks import paper_track


def circle_points(radius=10.0, n=200, noise=0.0, seed=0):
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    pts = radius * np.column_stack([np.cos(a), np.sin(a)])
    return pts + np.random.default_rng(seed).normal(0.0, noise, pts.shape)


def test_straight_two_points():
    p = ReferencePath.from_waypoints([[0.0, 0.0], [10.0, 0.0]], name="line")
    assert p.name == "line"
    assert p.length == pytest.approx(10.0)
    assert np.allclose(p.curvature, 0.0) and np.allclose(p.heading, 0.0)
    x, y, h, k = p.interpolate(4.0)
    assert (x, y, h, k) == pytest.approx((4.0, 0.0, 0.0, 0.0))
    pr = p.project(3.0, 0.5, 0.2)
    assert isinstance(pr, Projection)
    assert pr.s == pytest.approx(3.0) and pr.lateral_error == pytest.approx(0.5)  # left is positive
    assert pr.yaw_error == pytest.approx(0.2)
    assert p.project(3.0, -0.5).lateral_error == pytest.approx(-0.5)
    assert p.project(3.0, -0.5).yaw_error == 0.0


def test_uniform_spacing_and_arrays_readonly():
    p = ReferencePath.from_waypoints(circle_points(), closed=True)
    ds = np.diff(p.s)
    assert np.allclose(ds, ds[0]) and ds[0] <= 0.25 + 1e-12
    for name in ("s", "x", "y", "heading", "curvature"):
        arr = getattr(p, name)
        assert arr.dtype == np.float64 and arr.shape == (len(p),)
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(AttributeError):
        p.length = 3.0


def test_closed_circle_curvature_and_lap():
    p = ReferencePath.from_waypoints(circle_points(10.0, 100), closed=True)
    assert p.loop
    assert p.length == pytest.approx(2 * math.pi * 10.0, rel=2e-3)
    assert np.allclose(p.curvature, 0.1, atol=2e-3)
    assert (p.x[-1], p.y[-1]) == pytest.approx((p.x[0], p.y[0]))
    assert p.heading[-1] - p.heading[0] == pytest.approx(2 * math.pi, abs=1e-6)


def test_noisy_circle_curvature_is_robust():
    p = ReferencePath.from_waypoints(circle_points(20.0, 250, noise=0.03), closed=True)
    assert np.median(p.curvature) == pytest.approx(0.05, rel=0.05)
    assert np.max(np.abs(p.curvature - 0.05)) < 0.02


@pytest.mark.parametrize("step_m", [0.25, 0.5, 1.0])
def test_paper_turn_curvature_from_waypoints(step_m):
    ref = paper_track()
    idx = np.arange(0, len(ref), int(round(step_m / (ref.length / (len(ref) - 1)))))
    p = ReferencePath.from_waypoints(np.column_stack([ref.x[idx], ref.y[idx]]))
    assert np.max(np.abs(p.curvature)) == pytest.approx(0.168, abs=0.004)
    assert p.length == pytest.approx(ref.length, abs=0.1)


def test_interpolate_vectorised_and_extensions():
    p = paper_track()
    s = np.array([[-5.0, 0.0], [100.0, p.length + 3.0]])
    x, y, h, k = p.interpolate(s)
    assert x.shape == s.shape and k.shape == s.shape
    assert (x[0, 0], y[0, 0], k[0, 0]) == pytest.approx((p.x[0] - 5.0 * math.cos(p.heading[0]),
                                                         p.y[0] - 5.0 * math.sin(p.heading[0]), 0.0))
    assert (x[1, 1], y[1, 1], h[1, 1], k[1, 1]) == pytest.approx(
        (p.x[-1] + 3.0 * math.cos(p.heading[-1]), p.y[-1] + 3.0 * math.sin(p.heading[-1]), p.heading[-1], 0.0))
    for si in (0.0, 47.3, 100.0, p.length):
        assert np.allclose(p.interpolate(si), [a.item() for a in p.interpolate(np.array(si))])
    # at the samples interpolation is exact
    assert np.allclose(p.interpolate(p.s)[0], p.x)
    with pytest.raises(ValueError):
        p.interpolate(float("nan"))


def test_interpolation_lies_on_arc():
    p = paper_track()
    s = np.linspace(42.0, 48.0, 97)  # inside the first R = 1/0.168 turn
    x, y, _, k = p.interpolate(s)
    # fit the circle centre from the exact samples
    kk = 0.168
    i = np.searchsorted(p.s, 45.0)
    cx = p.x[i] - math.sin(p.heading[i]) / -kk
    cy = p.y[i] + math.cos(p.heading[i]) / -kk
    assert np.allclose(np.hypot(x - cx, y - cy), 1 / kk, atol=2e-5)
    assert np.allclose(k, -kk)


def test_project_stays_local_on_a_hairpin():
    # out along y = 0, a U-turn, back along y = 3: a path that passes close to itself
    a = np.linspace(-math.pi / 2, math.pi / 2, 40)
    pts = np.concatenate([np.column_stack([np.linspace(0, 20, 81), np.zeros(81)]),
                          np.column_stack([20 + 1.5 * np.cos(a), 1.5 + 1.5 * np.sin(a)])[1:-1],
                          np.column_stack([np.linspace(20, 0, 81), np.full(81, 3.0)])])
    p = ReferencePath.from_waypoints(pts, smoothing=0.0)
    local = p.project(10.0, 1.6, 0.0, s_hint=9.5)
    assert local.s == pytest.approx(10.0, abs=0.02) and local.lateral_error == pytest.approx(1.6, abs=0.01)
    far = p.project(10.0, 1.6, 0.0)  # global: the nearer return leg
    assert far.s > 20.0 and far.lateral_error == pytest.approx(1.4, abs=0.01)
    assert abs(far.yaw_error) == pytest.approx(math.pi, abs=0.01)


def test_project_beyond_ends_uses_tangent():
    p = ReferencePath.from_waypoints([[0.0, 0.0], [10.0, 0.0]])
    assert p.project(-2.0, 1.0).s == pytest.approx(-2.0)
    end = p.project(13.0, -1.0, s_hint=9.9)
    assert end.s == pytest.approx(13.0) and end.lateral_error == pytest.approx(-1.0) and end.curvature == 0.0


@settings(max_examples=60, deadline=None)
@given(s=st.floats(0.5, 263.0), offset=st.floats(-1.5, 1.5), dyaw=st.floats(-3.0, 3.0))
def test_project_inverts_offset(s, offset, dyaw):
    p = paper_track()
    x, y, h, k = p.interpolate(s)
    px, py = x - offset * math.sin(h), y + offset * math.cos(h)
    for hint in (None, s + 0.7):
        pr = p.project(px, py, h + dyaw, s_hint=hint)
        assert pr.lateral_error == pytest.approx(offset, abs=2e-3)
        assert pr.s == pytest.approx(s, abs=0.02)
        assert pr.yaw_error == pytest.approx(wrap_angle(dyaw), abs=2e-3)
        assert 0 <= pr.index < len(p)


def test_wrap_angle_range():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    a = wrap_angle(np.linspace(-10, 10, 101))
    assert np.all(a > -math.pi) and np.all(a <= math.pi)


def test_pickle_and_from_arrays():
    p = paper_track()
    q = pickle.loads(pickle.dumps(p))
    assert q.name == p.name and np.array_equal(q.x, p.x)
    r = ReferencePath.from_arrays(p.s, p.x, p.y, p.heading, p.curvature, name="copy")
    assert r.length == p.length and r.interpolate(10.0) == pytest.approx(p.interpolate(10.0))


@pytest.mark.parametrize("pts, msg", [
    ([[0.0, 0.0]], "at least 2 distinct"),
    ([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]], "at least 2 distinct"),
    ([[0.0, 0.0], [float("nan"), 1.0]], "NaN"),
    (np.zeros((4, 3)), r"\(N, 2\)"),
    (np.c_[np.linspace(0.0, 200.0, 50), np.zeros(50)] * 1e-6, r"span 0.0002 m along their chords; a path must be at "
                                                               r"least 1 m long \(waypoints are in metres\)"),
])
def test_bad_waypoints(pts, msg):
    with pytest.raises(ValueError, match=msg):
        ReferencePath.from_waypoints(pts)


def test_bad_arrays():
    with pytest.raises(ValueError, match="strictly increasing"):
        ReferencePath.from_arrays([0, 1, 1], [0, 1, 2], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="NaN"):
        ReferencePath.from_arrays([0, 1], [0, np.nan], [0, 0], [0, 0], [0, 0])
    p = paper_track()
    with pytest.raises(ValueError, match="finite"):
        p.project(float("nan"), 0.0)


def test_a_closed_lap_goes_round_again_with_continuous_heading():
    """Beyond its length a loop path continues from its start (an open one: its tangent line)."""
    import math

    import numpy as np

    from envs.path import ReferencePath

    t = np.linspace(0.0, 2 * math.pi, 401)
    r = 20.0
    ring = ReferencePath.from_arrays(r * t, r * np.sin(t), r * (1 - np.cos(t)), t, np.full(t.size, 1 / r), loop=True)
    L = ring.length
    for s in (L + 3.0, 2 * L + 0.5, -4.0):
        x, y, h, k = ring.interpolate(s)
        x0, y0, h0, k0 = ring.interpolate(s % L)
        assert math.hypot(x - x0, y - y0) < 1e-9 and abs(k - k0) < 1e-12
        assert abs(h - h0 - math.floor(s / L) * 2 * math.pi) < 1e-12  # one turn more per lap
    sv = np.array([L - 1.0, L + 1.0, L + 10.0, -2.0])
    xa, ya, ha, ka = ring.interpolate(sv)
    for i, s in enumerate(sv):
        assert np.allclose([xa[i], ya[i], ha[i], ka[i]], ring.interpolate(float(s)), atol=1e-12)
    # the heading runs on smoothly across the seam
    hs = ring.interpolate(np.linspace(L - 2.0, L + 2.0, 41))[2]
    assert np.all(np.diff(hs) > 0) and np.max(np.diff(hs)) < 0.02
    # an open path still continues as its tangent line
    line = ReferencePath.from_arrays(r * t, r * np.sin(t), r * (1 - np.cos(t)), t, np.full(t.size, 1 / r))
    x, y, h, k = line.interpolate(L + 3.0)
    assert k == 0.0 and abs(h - 2 * math.pi) < 1e-12 and abs(y - 0.0) < 1e-9 and abs(x - 3.0) < 1e-6


# ----------------------------------------------------------------------------------------------
# hardening: the smoothing spline of large inputs, bounded sizes, warnings and refusals
# ----------------------------------------------------------------------------------------------
import warnings  # noqa: E402

from scipy.interpolate import make_smoothing_spline  # noqa: E402
from scipy.ndimage import gaussian_filter1d  # noqa: E402

from envs import path as path_mod  # noqa: E402
from envs.path import MAX_PATH_SAMPLES, WAYPOINT_TOLERANCE_M, WaypointDeviationWarning  # noqa: E402


def noisy_curve(n=300, noise=0.3, seed=1):
    """Points at uneven chord parameters t (m) along a smooth curve, with noise: (t, pts)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5, 1.5, n))
    t -= t[0]
    pts = np.column_stack([30.0 * np.sin(t / 20.0), 20.0 * np.cos(t / 35.0)]) + rng.normal(0.0, noise, (n, 2))
    return t, pts


def dense_smoother(t, lam):
    """The influence matrix A = (I + lam Q R^-1 Q^T)^-1 of the cubic smoothing spline (Green & Silverman)."""
    n, h = len(t), np.diff(t)
    q, r = np.zeros((n, n - 2)), np.zeros((n - 2, n - 2))
    for a in range(n - 2):
        q[a, a], q[a + 1, a], q[a + 2, a] = 1 / h[a], -1 / h[a] - 1 / h[a + 1], 1 / h[a + 1]
        r[a, a] = (h[a] + h[a + 1]) / 3
        if a + 1 < n - 2:
            r[a, a + 1] = r[a + 1, a] = h[a + 1] / 6
    return np.linalg.inv(np.eye(n) + lam * q @ np.linalg.solve(r, q.T))


@pytest.mark.parametrize("lam", [1e-3, 1.0, 50.0])
def test_the_large_input_spline_is_scipys_smoothing_spline(lam):
    t, pts = noisy_curve()
    ours = path_mod._reinsch_spline(t, pts, (lam, lam))
    tt = np.linspace(t[0], t[-1], 1500)
    for nu in (0, 1, 2):
        ref = np.column_stack([make_smoothing_spline(t, pts[:, j], lam=lam)(tt, nu) for j in range(2)])
        assert np.max(np.abs(ours(tt, nu) - ref)) < 1e-9


def test_the_windowed_gcv_is_the_gcv_of_its_points():
    t, pts = noisy_curve(120)
    lams = np.array([1e-4, 0.1, 3.0, 100.0])
    whole = path_mod._window_gcv(t, pts, [(0, 0, len(t))], lams)
    part = path_mod._window_gcv(t, pts, [(0, 20, 90)], lams)
    for i, lam in enumerate(lams):
        a = dense_smoother(t, lam)
        res = pts - a @ pts
        v = len(t) * np.sum(res ** 2, axis=0) / (len(t) - np.trace(a)) ** 2  # Craven & Wahba's V(lam)
        assert whole[i] == pytest.approx(v, rel=1e-9)
        sl = slice(20, 90)
        v_part = 70 * np.sum(res[sl] ** 2, axis=0) / (70 - np.trace(a[sl, sl])) ** 2
        assert part[i] == pytest.approx(v_part, rel=1e-9)


def test_the_gcv_penalty_is_scipys_where_its_search_is_not_bounded():
    import scipy.interpolate._bsplines as bsplines

    t, pts = noisy_curve()
    chosen = []
    real = bsplines._compute_optimal_gcv_parameter
    try:
        bsplines._compute_optimal_gcv_parameter = lambda *a: chosen.append(real(*a)) or chosen[-1]
        make_smoothing_spline(t, pts[:, 0])
    finally:
        bsplines._compute_optimal_gcv_parameter = real
    assert chosen[0] < 0.5 * len(t)  # inside scipy's search range (0, n)
    assert path_mod._gcv_lam(t, pts)[0] == pytest.approx(chosen[0], rel=0.03)  # our grid: 0.01 decade


def test_gcv_windows_are_bounded_and_count_each_point_once_when_they_cover_all():
    m, g, k = path_mod.GCV_WINDOW_POINTS, path_mod.GCV_WINDOW_MARGIN, path_mod.GCV_WINDOWS
    for n in (m, m + 1, 5_000, k * (m - 2 * g), 10 ** 6):
        windows = path_mod._gcv_windows(n)
        assert len(windows) <= k
        assert windows[0][1] == 0 and windows[-1][2] == n
        assert all(0 <= s <= lo < hi <= s + min(m, n) <= n for s, lo, hi in windows)
        counted = np.zeros(n, dtype=int)
        for _, lo, hi in windows:
            counted[lo:hi] += 1
        assert counted.max() == 1
        if n <= k * (m - 2 * g):
            assert np.count_nonzero(counted == 0) <= len(windows)  # at most one point between two windows


def test_below_the_threshold_the_fit_is_scipys_own():
    t, pts = noisy_curve(200)
    spl = path_mod._fit_spline(t, pts, None)
    tt = np.linspace(t[0], t[-1], 500)
    ref = np.column_stack([make_smoothing_spline(t, pts[:, j])(tt) for j in range(2)])
    assert np.array_equal(spl(tt), ref)


def test_above_the_threshold_the_path_stays_close_to_the_exact_method(monkeypatch):
    a = np.linspace(0.0, 2 * math.pi, 250, endpoint=False)
    pts = 20.0 * np.column_stack([np.cos(a), np.sin(a)]) + np.random.default_rng(0).normal(0.0, 0.03, (250, 2))
    exact = ReferencePath.from_waypoints(pts, closed=True)
    monkeypatch.setattr(path_mod, "EXACT_GCV_MAX_POINTS", 100)
    windowed = ReferencePath.from_waypoints(pts, closed=True)
    x, y, _, k = exact.interpolate(np.minimum(windowed.s, exact.length))
    assert np.max(np.hypot(windowed.x - x, windowed.y - y)) < 1e-3
    assert np.max(np.abs(windowed.curvature - k)) < 1e-3


def test_a_large_track_builds_on_bounded_windows():
    n, noise = 60_000, 0.02
    s = np.arange(n) * 0.25
    pts = np.column_stack([s, 5.0 * np.sin(s / 40.0)]) + np.random.default_rng(2).normal(0.0, noise, (n, 2))
    p = ReferencePath.from_waypoints(pts)
    assert len(path_mod._gcv_windows(n)) == path_mod.GCV_WINDOWS
    # the smoothed path lies nearer the noiseless curve y = 5 sin(x / 40) than the points do
    assert np.sqrt(np.mean((p.y - 5.0 * np.sin(p.x / 40.0)) ** 2)) < 0.25 * noise
    amplitude = 5.0 / 1600.0
    kappa = -amplitude * np.sin(p.x / 40.0) / (1.0 + (np.cos(p.x / 40.0) / 8.0) ** 2) ** 1.5
    assert np.sqrt(np.mean((p.curvature - kappa) ** 2)) < 0.5 * amplitude


@pytest.mark.parametrize("pts", [
    [[0.0, 0.0], [1e308, 0.0]],                     # the length overflows the sample count
    [[0.0, 0.0], [1e200, 0.0]],                     # numpy: "Maximum allowed size exceeded"
    [[-1e308, 0.0], [1e308, 0.0]],                  # the chord itself overflows
    [[0.0, 0.0], [1e200, 0.0], [2e200, 1.0]],       # a fitted (not straight) path
    [[0.0, 0.0], [0.25 * MAX_PATH_SAMPLES, 0.0]],   # just over the bound
])
def test_a_path_too_long_for_its_spacing_is_refused(pts):
    with pytest.raises(ValueError, match="too long for the point spacing.*MAX_PATH_SAMPLES"):
        ReferencePath.from_waypoints(pts)


def test_zigzag_smoothed_away_warns_with_the_deviation():
    pts = np.column_stack([np.arange(30) * 5.0, 3.0 * (-1.0) ** np.arange(30)])
    with pytest.warns(WaypointDeviationWarning, match="m from waypoint") as record:
        p = ReferencePath.from_waypoints(pts, name="zigzag")
    w = record[0].message
    assert isinstance(w, UserWarning) and "zigzag" in str(w)
    # the figure is the distance from that waypoint to the path (checked against its dense samples)
    dist = np.min(np.hypot(pts[:, None, 0] - p.x[None], pts[:, None, 1] - p.y[None]), axis=1)
    assert w.deviation_m > WAYPOINT_TOLERANCE_M
    assert w.deviation_m == pytest.approx(dist.max(), abs=0.01)
    assert dist[w.index] == pytest.approx(dist.max(), abs=0.01)
    with warnings.catch_warnings():  # interpolating the points keeps the path on them: no warning
        warnings.simplefilter("error", WaypointDeviationWarning)
        q = ReferencePath.from_waypoints(pts, smoothing=0.0)
    # on the curve: within half the 0.25 m sample spacing of a sample
    assert np.max(np.min(np.hypot(pts[:, None, 0] - q.x[None], pts[:, None, 1] - q.y[None]), axis=1)) < 0.125


def test_paths_that_follow_their_points_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", WaypointDeviationWarning)
        ReferencePath.from_waypoints(circle_points(20.0, 250, noise=0.03), closed=True)
        ref = paper_track()
        ReferencePath.from_waypoints(np.column_stack([ref.x[::4], ref.y[::4]]))


@pytest.mark.parametrize("pts, msg", [
    (np.array([[0.0, 0.0], [1.0, 1j], [2.0, 0.0]]), "complex"),
    ([[0.0, 0.0], [1.0, 2.0 + 0.5j], [2.0, 0.0]], "complex"),
    (np.array([["0", "0"], ["1", "1"]]), "strings"),
    ([[0, 0], [1, "1"]], "strings"),
    (np.array([[0.0, 0.0], [1.0, 1.0]], dtype=object), "object array"),
    ([[0.0, None], [1.0, 1.0]], "object array"),
    ([[0, 0], [10 ** 30, 1]], "object array"),
    (np.array([[True, False], [False, True]]), "dtype bool"),
    ([[0.0, 0.0], [1.0]], "an \\(N, 2\\) array of real numbers"),
])
def test_waypoints_that_are_not_real_coordinates_are_refused(pts, msg):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: refused before numpy converts
        with pytest.raises(ValueError, match=msg):
            ReferencePath.from_waypoints(pts)


@pytest.mark.parametrize("label", ["s", "x", "y", "heading", "curvature"])
def test_complex_or_string_sample_arrays_are_refused(label):
    good = {"s": [0.0, 1.0, 2.0], "x": [0.0, 1.0, 2.0], "y": [0.0, 0.0, 0.0], "heading": [0.0] * 3,
            "curvature": [0.0] * 3}
    for bad in (np.array([0.0, 1.0, 2.0]) + 1j, ["0", "1", "2"]):
        with pytest.raises(ValueError, match=f"{label} must be real numbers"):
            ReferencePath.from_arrays(**{**good, label: bad})


@pytest.mark.parametrize("kwargs, msg", [
    ({"smoothing": "1"}, "smoothing must be a finite real number"),
    ({"smoothing": 1j}, "smoothing must be a finite real number"),
    ({"smoothing": -1.0}, "smoothing must be a finite real number >= 0"),
    ({"spacing": True}, "spacing must be a finite real number > 0"),
    ({"spacing": 1e4}, "spacing must be a finite real number > 0 and <= 1000"),
    ({"curvature_smoothing_m": float("nan")}, "curvature_smoothing_m must be"),
])
def test_bad_fit_options_are_refused(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        ReferencePath.from_waypoints(circle_points(), **kwargs)


@pytest.mark.parametrize("mode", ["wrap", "nearest"])
def test_the_wide_curvature_filter_is_scipys_gaussian(monkeypatch, mode):
    monkeypatch.setattr(path_mod, "GAUSS_DIRECT_RADIUS", 0)  # every kernel by FFT
    v = np.random.default_rng(3).normal(size=500).cumsum()
    for sigma in (0.7, 5.0, 60.0, 500.0):  # up to a kernel eight times the signal
        ref = gaussian_filter1d(v, sigma, mode=mode)
        assert np.max(np.abs(path_mod._gaussian_filter(v, sigma, mode) - ref)) < 1e-12 * np.max(np.abs(ref))
