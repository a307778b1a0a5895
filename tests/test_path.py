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
