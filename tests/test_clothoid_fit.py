"""Clothoid evaluation, G1 and G2 fitting: properties (hypothesis), pyclothoids cross-checks, bad input."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pyclothoids
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from clothoid import Clothoid, G2Result, fit_g1, fit_g2

TOL = 1e-9  # end conditions, relative to the chord
SETTINGS = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------------------------------------
# problems
# ------------------------------------------------------------------------------------------------
@st.composite
def g2_problems(draw):
    """Well-posed problems: headings within 0.8 pi of the chord, |kappa| * chord / 2 <= 2."""
    x0 = draw(st.floats(-1e3, 1e3))
    y0 = draw(st.floats(-1e3, 1e3))
    d = draw(st.floats(0.05, 200.0))
    ang = draw(st.floats(-math.pi, math.pi))
    rel0 = draw(st.floats(-0.8 * math.pi, 0.8 * math.pi))
    rel1 = draw(st.floats(-0.8 * math.pi, 0.8 * math.pi))
    kk0 = draw(st.floats(-2.0, 2.0))
    kk1 = draw(st.floats(-2.0, 2.0))
    x1, y1 = x0 + d * math.cos(ang), y0 + d * math.sin(ang)
    return x0, y0, ang + rel0, kk0 / (d / 2), x1, y1, ang + rel1, kk1 / (d / 2)


def random_problems(n: int, seed: int = 0, spread: float = 0.8):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 50.0, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    x0, y0 = rng.uniform(-100, 100, (2, n))
    t0 = ang + rng.uniform(-spread, spread, n) * math.pi
    t1 = ang + rng.uniform(-spread, spread, n) * math.pi
    k0, k1 = rng.uniform(-2, 2, (2, n)) / (d / 2)
    return x0, y0, t0, k0, x0 + d * np.cos(ang), y0 + d * np.sin(ang), t1, k1


def ang_err(a, b):
    return np.abs((np.asarray(a) - b + math.pi) % (2 * math.pi) - math.pi)


# ------------------------------------------------------------------------------------------------
# Clothoid
# ------------------------------------------------------------------------------------------------
def test_evaluate_matches_quadrature_of_eq1():
    c = Clothoid(1.0, -2.0, 0.3, 0.2, -0.05, 12.0)
    for s in [0.0, 0.7, 5.0, 12.0, -3.0]:
        th = lambda t: 0.3 + 0.2 * t - 0.025 * t * t  # noqa: E731
        xr = 1.0 + quad(lambda t: math.cos(th(t)), 0, s, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        yr = -2.0 + quad(lambda t: math.sin(th(t)), 0, s, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        x, y, theta, kappa = c.evaluate(s)
        assert abs(x - xr) < 1e-12 and abs(y - yr) < 1e-12
        assert abs(theta - th(s)) < 1e-15 and abs(kappa - (0.2 - 0.05 * s)) < 1e-15


def test_evaluate_lines_and_arcs_exactly():
    x, y, th, k = Clothoid(0.0, 0.0, 0.5, 0.0, 0.0, 3.0).evaluate(np.array([0.0, 1.0, 3.0]))
    assert np.allclose(x, np.cos(0.5) * np.array([0, 1, 3]), atol=1e-15, rtol=0)
    assert np.allclose(y, np.sin(0.5) * np.array([0, 1, 3]), atol=1e-15, rtol=0)
    r = 2.0  # full circle of radius 2 returns to the start
    x, y, th, k = Clothoid(1.0, 1.0, 0.0, 1 / r, 0.0, 2 * math.pi * r).end_point()
    assert abs(x - 1.0) < 1e-14 and abs(y - 1.0) < 1e-14 and abs(th - 2 * math.pi) < 1e-14


def test_evaluate_broadcasting():
    n = 4
    c = Clothoid(np.zeros(n), np.zeros(n), np.linspace(0, 1, n), np.full(n, 0.1), np.full(n, 0.01), np.full(n, 5.0))
    x, y, th, k = c.evaluate(np.full(n, 2.0))  # one point per clothoid
    assert x.shape == (n,)
    x, y, th, k = c.evaluate(2.0)  # scalar s against the batch
    assert x.shape == (n,)
    s = np.linspace(0, 5, 7)
    grid = c.evaluate(s[:, None])  # (7, 4) grid
    assert grid[0].shape == (7, n)
    cg = Clothoid(*(np.asarray(getattr(c, f))[:, None] for f in ("x0", "y0", "theta0", "kappa0", "dkappa", "length")))
    g2 = cg.evaluate(s[None, :])  # fields (4, 1) against s (1, 7)
    assert g2[0].shape == (n, 7)
    assert np.allclose(g2[0], grid[0].T, atol=1e-15)
    for j in range(n):  # same numbers as the single clothoid
        xj, yj, _, _ = c[j].evaluate(s)
        assert np.allclose(xj, grid[0][:, j], atol=1e-15, rtol=0) and np.allclose(yj, grid[1][:, j], atol=1e-15, rtol=0)


def test_clothoid_is_immutable_and_checked():
    c = Clothoid(0.0, 0.0, 0.0, 0.1, 0.0, np.array([1.0, 2.0]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.x0 = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        c.length[0] = 5.0  # read-only array
    assert c.shape == (2,) and len(c) == 2 and c.ok.all()
    assert isinstance(c[1].length, float) and c[1].length == 2.0
    with pytest.raises(ValueError, match="length"):
        Clothoid(0.0, 0.0, 0.0, 0.0, 0.0, -1.0)
    with pytest.raises(ValueError, match="kappa0"):
        Clothoid(0.0, 0.0, 0.0, np.inf, 0.0, 1.0)
    with pytest.raises(ValueError, match="dkappa"):
        Clothoid(np.zeros(3), np.zeros(3), 0.0, 0.0, np.zeros(2), 1.0)


# ------------------------------------------------------------------------------------------------
# G1
# ------------------------------------------------------------------------------------------------
def check_g1(c: Clothoid, x0, y0, t0, x1, y1, t1):
    d = np.hypot(np.subtract(x1, x0), np.subtract(y1, y0))
    x, y, th, _ = c.evaluate(0.0)
    assert np.all(np.hypot(x - x0, y - y0) <= TOL * d) and np.all(ang_err(th, t0) <= TOL)
    x, y, th, _ = c.end_point()
    assert np.all(np.hypot(x - x1, y - y1) <= TOL * d), np.max(np.hypot(x - x1, y - y1) / d)
    assert np.all(ang_err(th, t1) <= TOL)


@SETTINGS
@given(g2_problems())
def test_g1_meets_end_conditions(p):
    x0, y0, t0, _, x1, y1, t1, _ = p
    c = fit_g1(x0, y0, t0, x1, y1, t1)
    assert c.ok
    check_g1(c, x0, y0, t0, x1, y1, t1)


def test_g1_batch_matches_pyclothoids():
    x0, y0, t0, _, x1, y1, t1, _ = random_problems(400, seed=1, spread=0.95)
    c = fit_g1(x0, y0, t0, x1, y1, t1)
    assert c.ok.all()
    check_g1(c, x0, y0, t0, x1, y1, t1)
    ref = [pyclothoids.Clothoid.G1Hermite(*map(float, v)) for v in zip(x0, y0, t0, x1, y1, t1)]
    length = np.array([r.length for r in ref])
    k0 = np.array([r.KappaStart for r in ref])
    dk = np.array([r.dk for r in ref])
    d = np.hypot(x1 - x0, y1 - y0)
    # the same solution (the C++ library stops at a looser tolerance, ~1e-10 relative)
    assert np.max(np.abs(c.length - length) / d) < 1e-8
    assert np.max(np.abs(c.kappa0 - k0) * d) < 1e-8
    assert np.max(np.abs(c.dkappa - dk) * d * d) < 1e-8


def test_g1_special_cases():
    c = fit_g1(0.0, 0.0, 0.0, 3.0, 0.0, 0.0)  # straight line
    assert c.ok and abs(c.length - 3.0) < 1e-15 and c.kappa0 == 0.0 and c.dkappa == 0.0
    c = fit_g1(0.0, 0.0, 0.4, 2.0, 0.0, -0.4)  # circular arc
    assert c.ok and abs(c.dkappa) < 1e-14 and abs(c.kappa0 + math.sin(0.4)) < 1e-14
    assert not fit_g1(1.0, 1.0, 0.0, 1.0, 1.0, 0.0).ok  # coincident points
    bad = fit_g1(0.0, 0.0, math.pi, 10.0, 0.0, math.pi)  # both headings straight back
    assert not bad.ok and math.isnan(bad.length) and math.isnan(bad.kappa0)
    batch = fit_g1(0.0, 0.0, np.array([0.0, math.pi, 0.2]), np.array([1.0, 10.0, 0.0]), 0.0, np.array([0.0, math.pi, 0.2]))
    assert batch.ok.tolist() == [True, False, False]
    assert np.isnan(batch.x0[1:]).all() and np.isfinite(batch.x0[0])


# ------------------------------------------------------------------------------------------------
# G2
# ------------------------------------------------------------------------------------------------
def check_g2(r: G2Result, x0, y0, t0, k0, x1, y1, t1, k1):
    d = np.hypot(np.subtract(x1, x0), np.subtract(y1, y0))
    s0, sm, s1 = r.segments
    for seg in r.segments:
        assert np.all(seg.length > 0)
    assert np.all(np.abs(s0.x0 - x0) <= TOL * d) and np.all(np.abs(s0.y0 - y0) <= TOL * d)
    assert np.all(ang_err(s0.theta0, t0) <= TOL) and np.all(np.abs(s0.kappa0 - k0) * d <= TOL)
    # the joints meet: position, heading and curvature continuous (G2)
    for a, b in ((s0, sm), (sm, s1)):
        xe, ye, te, ke = a.end_point()
        assert np.all(np.hypot(xe - b.x0, ye - b.y0) <= TOL * d)
        assert np.all(ang_err(te, b.theta0) <= TOL)
        assert np.all(np.abs(ke - b.kappa0) * d <= TOL)
    xe, ye, te, ke = s1.end_point()
    assert np.all(np.hypot(xe - x1, ye - y1) <= TOL * d)
    assert np.all(ang_err(te, t1) <= TOL) and np.all(np.abs(ke - k1) * d <= TOL)
    total = s0.length + sm.length + s1.length
    assert np.allclose(r.length, total, rtol=1e-14, atol=0)


@SETTINGS
@given(g2_problems())
def test_g2_meets_end_conditions_and_joints(p):
    r = fit_g2(*p)  # eight floats: a batch of one, with Python floats out
    assert r.ok and isinstance(r.ok, bool) and isinstance(r.length, float)
    check_g2(r, *p)
    rb = fit_g2(*(np.array([v]) for v in p))  # the same problem as arrays
    assert rb.ok.shape == (1,) and rb.ok[0]
    assert rb.length[0] == r.length


def test_g2_batch_and_pyclothoids_meet_same_conditions():
    p = random_problems(300, seed=2)
    r = fit_g2(*p)
    assert r.ok.all()
    check_g2(r, *p)
    x0, y0, t0, k0, x1, y1, t1, k1 = p
    d = np.hypot(x1 - x0, y1 - y0)
    for i in range(0, 300, 3):
        segs = pyclothoids.SolveG2(*(float(v[i]) for v in p))
        end = segs[2]
        xe, ye = end.XEnd, end.YEnd
        assert math.hypot(xe - x1[i], ye - y1[i]) <= 1e-6 * d[i]  # the reference meets them too
        assert abs(end.KappaEnd - k1[i]) * d[i] <= 1e-6
        assert abs(sum(s.length for s in segs) - r.length[i]) < 10 * d[i]  # and is of the same kind


def test_g2_evaluate_along_the_whole_curve():
    r = fit_g2(0.0, 0.0, 0.1, 0.05, 12.0, 3.0, 0.6, -0.1)
    s0, sm, s1 = r.segments
    s = np.array([0.0, 0.5 * s0.length, s0.length + 0.3 * sm.length, r.length - 1e-9, r.length])
    x, y, th, k = r.evaluate(s)
    assert np.allclose([x[0], y[0], th[0], k[0]], [0.0, 0.0, 0.1, 0.05], atol=1e-15)
    assert np.allclose(np.array(sm.evaluate(0.3 * sm.length)), [x[2], y[2], th[2], k[2]], atol=1e-13)
    assert abs(x[-1] - 12.0) < 1e-9 and abs(y[-1] - 3.0) < 1e-9 and abs(k[-1] + 0.1) < 1e-12
    # curvature is continuous along the composite curve
    ss = np.linspace(0, r.length, 2001)
    kk = r.evaluate(ss)[3]
    assert np.max(np.abs(np.diff(kk))) < 1e-2
    # batch: s of the batch's shape, and a grid
    p = random_problems(5, seed=3)
    rb = fit_g2(*p)
    assert rb.evaluate(0.5 * rb.length)[0].shape == (5,)
    assert rb.evaluate(np.linspace(0, 1, 7)[:, None] * rb.length)[0].shape == (7, 5)


def test_g2_shapes_and_broadcast_start():
    end = np.linspace(4.0, 12.0, 6).reshape(2, 3)
    r = fit_g2(0.0, 0.0, 0.0, 0.0, end, 1.0, 0.2, 0.01)  # shared start state
    assert r.ok.shape == (2, 3) and r.ok.all() and r.length.shape == (2, 3)
    assert r.segments[0].x0.shape == (2, 3)
    one = fit_g2(0.0, 0.0, 0.0, 0.0, float(end[1, 2]), 1.0, 0.2, 0.01)
    assert isinstance(one.ok, bool) and isinstance(one.length, float)
    assert abs(one.length - r.length[1, 2]) < 1e-9 * one.length
    assert r[1, 2].ok and abs(r[1, 2].length - one.length) < 1e-9 * one.length
    empty = fit_g2(np.zeros(0), 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
    assert empty.ok.shape == (0,)


def test_g2_degenerate_cases():
    rev = fit_g2(0.0, 0.0, math.pi, 0.0, 10.0, 0.0, math.pi, 0.0)  # both headings straight back
    assert not rev.ok and math.isnan(rev.length)
    assert all(math.isnan(s.length) and math.isnan(s.x0) for s in rev.segments)
    assert not fit_g2(1.0, 2.0, 0.3, 0.1, 1.0, 2.0, 0.3, 0.1).ok  # coincident points
    assert not fit_g2(5.0, 5.0, 0.0, 0.0, 5.0 + 1e-300, 5.0, 0.0, 0.0).ok
    line = fit_g2(0.0, 0.0, 0.0, 0.0, 7.0, 0.0, 0.0, 0.0)
    assert line.ok and abs(line.length - 7.0) < 1e-12
    arc = fit_g2(0.0, 0.0, 0.5, -1 / (7.0 / 2 / math.sin(0.5)), 7.0, 0.0, -0.5, -1 / (7.0 / 2 / math.sin(0.5)))
    assert arc.ok and all(abs(s.dkappa) < 1e-9 for s in arc.segments)
    # a batch mixing good and bad problems: bad ones NaN, good ones unaffected
    x1 = np.array([10.0, 0.0, 10.0])
    t = np.array([math.pi, 0.0, 0.2])
    r = fit_g2(0.0, 0.0, t, 0.0, x1, 0.0, t, 0.0)
    assert r.ok.tolist() == [False, False, True]
    assert np.isnan(r.length[:2]).all() and np.isnan(r.segments[1].kappa0[:2]).all()
    good = fit_g2(0.0, 0.0, 0.2, 0.0, 10.0, 0.0, 0.2, 0.0)
    assert abs(r.length[2] - good.length) < 1e-12 * good.length


def test_g2_near_reversed_and_wild_inputs_never_crash():
    rng = np.random.default_rng(4)
    n = 400
    p = list(random_problems(n, seed=5, spread=1.0))
    p[2] = p[2] + rng.choice([0.0, 1e-13, 1e-6], n)
    p[3] = p[3] * rng.choice([1.0, 1e3, 1e-3], n)
    r = fit_g2(*p)
    ok = r.ok
    assert ok.mean() > 0.9
    if ok.any():
        check_g2(r[ok], *(v[ok] for v in p))
    assert np.isnan(r.length[~ok]).all()
    big = fit_g2(0.0, 0.0, 0.0, 1e6, 1.0, 0.0, 0.0, -1e6)  # absurd curvatures
    assert isinstance(big.ok, bool)
    if big.ok:
        check_g2(big, 0.0, 0.0, 0.0, 1e6, 1.0, 0.0, 0.0, -1e6)


@pytest.mark.parametrize("fit", ["g1", "g2"])
def test_bad_input_names_the_argument(fit):
    if fit == "g1":
        names = ["x0", "y0", "theta0", "x1", "y1", "theta1"]
        call = fit_g1
    else:
        names = ["x0", "y0", "theta0", "kappa0", "x1", "y1", "theta1", "kappa1"]
        call = fit_g2
    good = [0.0, 0.0, 0.1, 0.0, 5.0, 1.0, 0.2, 0.0][: len(names)] if fit == "g2" else [0.0, 0.0, 0.1, 5.0, 1.0, 0.2]
    for i, name in enumerate(names):
        for bad in (math.nan, math.inf, np.array([1.0, np.nan])):
            args = list(good)
            args[i] = bad
            with pytest.raises(ValueError, match=rf"\b{name}\b"):
                call(*args)
        args = [np.zeros(3)] * len(names)
        args[i] = np.zeros(4)
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            call(*args)
    with pytest.raises(ValueError, match="x0"):
        call("a", *good[1:])


# ------------------------------------------------------------------------------------------------
# the machinery behind G2: the quadrature table, one path for every batch, the fallback
# ------------------------------------------------------------------------------------------------
def test_quadrature_table_meets_its_error_bound():
    """Each GL_TABLE row integrates M_0..M_2 to < 1e-12 up to its phase slope (the check relies on it),
    as the G2 fit evaluates them (pairs of nodes about the middle, clothoid.g2._quad_moments), grouped
    by node count or padded, with M_0 alone (the check's) the same bits as with M_1, M_2."""
    from clothoid import g2
    from clothoid._quad import GL_TABLE
    from clothoid.fresnel import moments

    rng = np.random.default_rng(11)
    m = 1200
    for n, slope in GL_TABLE:
        # phases c + b t + a t^2/2 with max(|b|, |a + b|) <= slope, the bound itself included
        b = rng.uniform(-slope, slope, 3 * m)
        e = rng.uniform(-slope, slope, 3 * m)  # the slope at t = 1
        b[:4], e[:4] = [slope, -slope, slope, 0.0], [slope, slope, -slope, slope]
        a, c = e - b, rng.uniform(-math.pi, math.pi, 3 * m)
        arcs = np.array([c, b, a]).reshape(3, m, 3).transpose(0, 2, 1).copy()  # (c|b|a, arc, problem)
        quad = g2._quad_moments(arcs, g2._Nodes(np.full((3, m), n)))  # (arc, k, problem)
        exact = moments(3, np.array([c, b, a])).reshape(3, m, 3).transpose(2, 0, 1)
        assert np.abs(quad - exact).max() < 1e-12, (n, slope)
        assert np.array_equal(g2._quad_moments(arcs, g2._Nodes(np.full((3, m), n)), 1)[:, 0], quad[:, 0])
        few = arcs[:, :, :5].copy()  # the padded pass (5 problems, counts 6 and n)
        count = np.full((3, 5), n)
        count[0] = 6
        padded = g2._quad_moments(few, g2._Nodes(count))
        assert g2._Nodes(count).padded is not None
        assert np.array_equal(padded[1:], quad[1:, :, :5])


def _bits(r: G2Result) -> np.ndarray:
    """Every float field of a G2 result (segments' six, the length) as raw bits, one column a problem."""
    fields = [np.ravel(getattr(seg, f)) for seg in r.segments for f in ("x0", "y0", "theta0", "kappa0", "dkappa", "length")]
    return np.array(fields + [np.ravel(r.length)]).view(np.uint64)


def _mixed_problems(n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Well-posed, general and near-reversed problems (a third each): most converge in three or four
    evaluations, some wander for tens (and get the fallback start beside them), some fail from both
    starts, and some are loops long enough for the closed-form check."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 30.0, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    x0, y0 = rng.uniform(-100, 100, (2, n))
    kind = rng.integers(0, 3, n)
    spread = np.where(kind == 0, 0.5, 1.0) * math.pi
    rel0, rel1 = rng.uniform(-1, 1, (2, n)) * spread
    rev = kind == 2
    rel0 = np.where(rev, math.pi - rng.uniform(0, 0.5, n) * rng.choice([-1, 1], n), rel0)
    rel1 = np.where(rev, -math.pi + rng.uniform(0, 0.5, n) * rng.choice([-1, 1], n), rel1)
    k0, k1 = rng.uniform(-0.3, 0.3, (2, n))
    return x0, y0, ang + rel0, k0, x0 + d * np.cos(ang), y0 + d * np.sin(ang), ang + rel1, k1


@pytest.mark.parametrize("closed_fallback", [False, True])
def test_g2_same_bits_alone_and_in_any_batch(closed_fallback, monkeypatch):
    """A problem solved alone (eight floats), as an array of one, and inside batches of several sizes
    and neighbours gives bit-identical results: one path, and nothing in it depends on the batch.
    (With ``closed_fallback`` Newton stops early, so that the closed-form fallback finishes.)"""
    from clothoid import g2

    p = _mixed_problems(300 if not closed_fallback else 90, seed=21)
    if closed_fallback:
        monkeypatch.setattr(g2, "NEWTON_TOL", 1e-4)
    size = p[0].size
    whole = fit_g2(*p)
    assert 0.9 < whole.ok.mean() < 1.0 and whole.iterations > 2 * g2.FALLBACK_AT  # slow and failing ones too
    ref = _bits(whole)
    for i in range(0, size, 3):  # alone
        one = fit_g2(*(float(v[i]) for v in p))
        assert np.array_equal(_bits(one)[:, 0], ref[:, i]) and one.ok == whole.ok[i], i
        arr = fit_g2(*(v[i : i + 1] for v in p))
        assert np.array_equal(_bits(arr)[:, 0], ref[:, i])
    rng = np.random.default_rng(22)
    for batch in [b for b in (2, 3, 7, 30, 64, 65, 128, 257) if b < size]:  # consecutive slices, random draws
        for lo in range(0, size - batch + 1, max(batch, size // 4)):
            r = fit_g2(*(v[lo : lo + batch] for v in p))
            assert np.array_equal(_bits(r), ref[:, lo : lo + batch]) and np.array_equal(r.ok, whole.ok[lo : lo + batch])
        pick = rng.choice(size, batch, replace=False)
        r = fit_g2(*(v[pick] for v in p))
        assert np.array_equal(_bits(r), ref[:, pick]), batch
    # a shared start state broadcast against the end points, as the controller calls it
    ends = tuple(v[:40] for v in p[4:])
    shared = fit_g2(p[0][0], p[1][0], p[2][0], p[3][0], *ends)
    for j in range(0, 40, 7):
        one = fit_g2(p[0][0], p[1][0], p[2][0], p[3][0], *(float(v[j]) for v in ends))
        assert np.array_equal(_bits(one)[:, 0], _bits(shared)[:, j])


def test_g2_closed_form_fallback_still_meets_the_conditions(monkeypatch):
    """Where Newton stops short of CHECK_TOL, the closed-form fallback finishes the job."""
    from clothoid import g2

    p = random_problems(300, seed=9)
    monkeypatch.setattr(g2, "NEWTON_TOL", 1e-4)  # stop early: the check fails, the fallback runs
    calls = []
    real = g2._newton_closed
    monkeypatch.setattr(g2, "_newton_closed", lambda *a: calls.append(1) or real(*a))
    r = fit_g2(*p)
    assert calls and r.ok.all()
    check_g2(r, *p)
    one = fit_g2(*(float(v[0]) for v in p))
    assert one.ok
    check_g2(one, *(float(v[0]) for v in p))


def test_g2_shared_positions_with_varying_headings_or_curvatures():
    """Scalar end points against arrays of headings or curvatures (this used to crash)."""
    rng = np.random.default_rng(12)
    cases = [(0.0, 0.0, 0.0, 0.0, 10.0, 0.0, np.array([0.1, 0.2]), 0.0),
             (0.0, 0.0, 0.0, np.array([0.0, 0.1]), 10.0, 0.0, 0.0, 0.0),
             (0.0, 0.0, np.array([0.1, 0.2]), 0.0, 10.0, 0.0, 0.0, 0.0),
             (0.0, 0.0, rng.uniform(-3, 3, 400), 0.0, 10.0, 0.0, 0.5, 0.0)]
    for args in cases:
        r = fit_g2(*args)
        assert r.ok.all()
        check_g2(r, *args)
        for i in (0, r.ok.size - 1):
            one = fit_g2(*(float(np.broadcast_to(v, r.ok.shape)[i]) for v in args))
            assert abs(one.length - r.length[i]) <= 1e-9 * one.length


def test_large_headings_are_reduced_exactly_and_absurd_ones_refused():
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.prec = 200

    def err(a, b):  # |a - b| modulo 2 pi, exactly
        x = mpmath.mpf(a) - mpmath.mpf(b)
        return float(abs(x - 2 * mpmath.pi * mpmath.floor((x + mpmath.pi) / (2 * mpmath.pi))))

    for big in (1e4, 1e8, 9.9e8):
        t0, t1 = big + 0.3, big - 0.2
        for r in (fit_g2(0.0, 0.0, t0, 0.0, 1.0, 0.0, t1, 0.0), fit_g2(np.zeros(1), 0.0, t0, 0.0, 1.0, 0.0, t1, 0.0)):
            start = float(np.ravel(r.segments[0].theta0)[0])
            end = float(np.ravel(r.segments[2].end_point()[2])[0])
            assert err(start, t0) < 1e-14 and err(end, t1) < 1e-12
        g = fit_g1(0.0, 0.0, t0, 1.0, 0.0, t1)
        assert g.ok and err(g.theta0, t0) < 1e-14
    with pytest.raises(ValueError, match="theta0"):
        fit_g2(0.0, 0.0, 2e9, 0.0, 1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="theta1"):
        fit_g2(np.zeros(2), 0.0, 0.0, 0.0, 1.0, 0.0, 3e9, 0.0)
    with pytest.raises(ValueError, match="theta1"):
        fit_g1(0.0, 0.0, 0.0, 1.0, 0.0, -5e9)


def test_g2_odd_scalars_and_scales():
    with pytest.raises(ValueError, match="x1"):
        fit_g2(0.0, 0.0, 0.0, 0.0, 10**400, 0.0, 0.0, 0.0)  # a Python int too large for a float
    with pytest.raises(ValueError, match="x1"):
        fit_g2(np.zeros(2), 0, 0, 0, 10**400, 0, 0, 0)
    p = (0.0, 0.0, 0.1, 0.02, 5.0, 1.0, 0.2, -0.01)
    ref = fit_g2(*p)
    for conv in (np.float64, np.float32, np.array, int):  # numpy scalars, 0-d arrays, ints: as floats
        vals = [conv(v) if conv is not int else (int(v) if v == int(v) else v) for v in p]
        r = fit_g2(*vals)
        assert isinstance(r.ok, bool) and isinstance(r.length, float) and isinstance(r.segments[0].x0, float)
        assert r.ok and abs(r.length - ref.length) <= (1e-7 if conv is np.float32 else 1e-12) * ref.length
    # the same shape at any scale: no absolute floor on what counts as coincident
    for scale in (1e-15, 1e-6, 1e6):
        r = fit_g2(*(v * scale if i in (0, 1, 4, 5) else (v / scale if i in (3, 7) else v) for i, v in enumerate(p)))
        assert r.ok and abs(r.length / scale - ref.length) <= 1e-9 * ref.length


# ------------------------------------------------------------------------------------------------
# bad input: one class of value a test, through every entry point, each a ValueError naming the argument
# ------------------------------------------------------------------------------------------------
_GOOD_G1 = (0.0, 0.0, 0.1, 5.0, 1.0, 0.2)
_GOOD_G2 = (0.0, 0.0, 0.1, 0.0, 5.0, 1.0, 0.2, 0.0)


def _entry_points():
    """(argument name, call with that argument replaced) for every argument of every entry point."""
    out = []
    for i, name in enumerate(("x0", "y0", "theta0", "x1", "y1", "theta1")):
        out.append((name, lambda v, i=i: fit_g1(*_GOOD_G1[:i], v, *_GOOD_G1[i + 1 :])))
    for i, name in enumerate(("x0", "y0", "theta0", "kappa0", "x1", "y1", "theta1", "kappa1")):
        out.append((name, lambda v, i=i: fit_g2(*_GOOD_G2[:i], v, *_GOOD_G2[i + 1 :])))
        out.append((name, lambda v, i=i: fit_g2(*(np.full(3, g) for g in _GOOD_G2[:i]), v, *_GOOD_G2[i + 1 :])))
    good_c = (0.0, 0.0, 0.1, 0.05, 0.01, 3.0)
    for i, name in enumerate(("x0", "y0", "theta0", "kappa0", "dkappa", "length")):
        out.append((name, lambda v, i=i: Clothoid(*good_c[:i], v, *good_c[i + 1 :])))
    out.append(("s", lambda v: Clothoid(*good_c).evaluate(v)))
    out.append(("s", lambda v: fit_g2(*_GOOD_G2).evaluate(v)))
    return out


@pytest.mark.parametrize("bad", [1j, 0.5 + 0j, np.complex64(1.0), np.array([1.0, 2.0 + 1e-9j]), [0.1, 1j]])
def test_complex_input_is_refused_everywhere(bad):
    for name, call in _entry_points():
        with pytest.raises(ValueError, match=rf"^{name} must be real"):
            call(bad)


@pytest.mark.parametrize("bad", ["0", "0.5", b"1", np.array(["0.5", "1"]), ["0.1", 2.0]])
def test_string_input_is_refused_everywhere(bad):
    for name, call in _entry_points():
        with pytest.raises(ValueError, match=rf"^{name} must be a real number"):
            call(bad)


def test_huge_integers_and_odd_objects_are_refused_everywhere():
    for name, call in _entry_points():
        with pytest.raises(ValueError, match=rf"^{name} must be finite, got an integer too large"):
            call(10**400)
        with pytest.raises(ValueError, match=rf"^{name} must be a real number"):
            call([[1.0, 2.0], [3.0]])  # ragged
        with pytest.raises(ValueError, match=rf"^{name} must be a real number"):
            call(None)


def test_numeric_types_are_accepted_as_floats():
    ref1, ref2 = fit_g1(*_GOOD_G1), fit_g2(*_GOOD_G2)
    for conv in (lambda v: v, np.float64, np.array, lambda v: np.array([v])):
        g1, g2 = fit_g1(*map(conv, _GOOD_G1)), fit_g2(*map(conv, _GOOD_G2))
        assert np.ravel(g1.length)[0] == ref1.length and np.ravel(g2.length)[0] == ref2.length
    ints = (0, 0, 1, 0, 5, 1, 1, 0)
    assert fit_g2(*ints).length == fit_g2(*map(float, ints)).length
    assert fit_g2(*map(np.int64, ints)).length == fit_g2(*map(float, ints)).length
    assert fit_g1(0, 0, 0, 5, np.int32(1), 0).length == fit_g1(0.0, 0.0, 0.0, 5.0, 1.0, 0.0).length
