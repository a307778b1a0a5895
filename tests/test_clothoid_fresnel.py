"""Fresnel integrals and generalized Fresnel integrals against scipy and mpmath."""
from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
import scipy.special as sp

from clothoid import fresnel_aux, fresnel_cs, generalized_fresnel

mp.mp.dps = 20


def _mp_cs(z: float) -> tuple[float, float]:
    return float(mp.fresnelc(z)), float(mp.fresnels(z))


def test_fresnel_vs_scipy_wide_range():
    z = np.concatenate([np.linspace(-12.0, 12.0, 24001), np.geomspace(1e-10, 1e3, 2000), -np.geomspace(1e-10, 1e3, 200)])
    c, s = fresnel_cs(z)
    s_ref, c_ref = sp.fresnel(z)  # scipy returns (S, C)
    # scipy forms pi z^2/2 in floating point, so it drifts ~ eps * z at large z
    tol = 1e-15 + 4e-16 * np.abs(z)
    assert np.all(np.abs(c - c_ref) <= tol)
    assert np.all(np.abs(s - s_ref) <= tol)


@pytest.mark.parametrize(
    "z",
    [0.0, 1e-12, 1e-5, 0.1, 0.3, 0.4999, 0.5, 0.77, 1.0, 1.5, 2.0, 2.2, 3.3, 3.999, 4.0, 5.5, 6.99, 7.0, 7.01,
     9.2, 13.0, 31.7, 100.0, 1234.5, 1e5, 3.3e7],
)
def test_fresnel_vs_mpmath(z):
    c, s = fresnel_cs(z)
    cr, sr = _mp_cs(z)
    assert abs(float(c) - cr) <= 2e-16
    assert abs(float(s) - sr) <= 2e-16
    c, s = fresnel_cs(-z)  # odd functions
    assert abs(float(c) + cr) <= 2e-16 and abs(float(s) + sr) <= 2e-16


def test_fresnel_mpmath_dense_grid():
    z = np.linspace(0.0, 9.0, 451)
    c, s = fresnel_cs(z)
    ref = np.array([_mp_cs(v) for v in z])
    assert np.max(np.abs(c - ref[:, 0])) <= 3e-16
    assert np.max(np.abs(s - ref[:, 1])) <= 3e-16


def test_fresnel_shapes_and_limits():
    c, s = fresnel_cs(0.7)
    assert np.shape(c) == () and np.shape(s) == ()
    c, s = fresnel_cs(np.zeros((3, 4)))
    assert c.shape == (3, 4) and s.shape == (3, 4)
    c, s = fresnel_cs([np.inf, -np.inf])
    assert np.allclose(c, [0.5, -0.5]) and np.allclose(s, [0.5, -0.5])
    # small-argument behaviour keeps relative accuracy: C(z) ~ z, S(z) ~ pi z^3 / 6
    c, s = fresnel_cs(1e-8)
    assert abs(float(c) / 1e-8 - 1.0) < 1e-15
    assert abs(float(s) / (math.pi * 1e-24 / 6) - 1.0) < 1e-12


def test_fresnel_aux_relative_accuracy_large_z():
    for z in [7.5, 20.0, 1e3, 1e8]:
        f, g = fresnel_aux(z)
        zz = mp.mpf(z)
        ph = mp.pi * zz * zz / 2
        c, s = mp.fresnelc(zz), mp.fresnels(zz)
        fr = (mp.mpf(1) / 2 - s) * mp.cos(ph) - (mp.mpf(1) / 2 - c) * mp.sin(ph)
        gr = (mp.mpf(1) / 2 - c) * mp.cos(ph) + (mp.mpf(1) / 2 - s) * mp.sin(ph)
        if z < 1e3:  # beyond, mpmath itself needs more digits for the cancellation
            assert abs(float(f) / float(fr) - 1) < 1e-15
            assert abs(float(g) / float(gr) - 1) < 1e-14
        assert abs(float(f) * math.pi * z - 1) < 1e-2


def _mp_moments(a: float, b: float, c: float) -> list[complex]:
    n = int(abs(a) + abs(b)) // 4 + 2
    pts = mp.linspace(0, 1, n + 1)
    a = mp.mpf(a)
    return [complex(mp.quad(lambda t: t**k * mp.expj(a / 2 * t * t + b * t + c), pts)) for k in range(3)]


def _cases(seed: int, n: int):
    rng = np.random.default_rng(seed)
    out = []
    for a in [0.0, 1e-14, 1e-5, 0.3, 0.5, 0.51, 1.0, 1.01, 7.0, 60.0, -0.3, -5.0]:
        for b in [0.0, 1e-10, 0.4, -1.5, 2.99, -3.01, 6.0, 25.0, -60.0]:
            out.append((a, b, 0.3))
    for _ in range(n):
        out.append(
            (
                rng.choice([-1, 1]) * 10 ** rng.uniform(-10, 2.2),
                rng.choice([-1, 1]) * 10 ** rng.uniform(-10, 2),
                rng.uniform(-7, 7),
            )
        )
    return np.array(out)


def test_generalized_fresnel_vs_mpmath():
    cases = _cases(1, 60)
    x, y = generalized_fresnel(cases[:, 0], cases[:, 1], cases[:, 2], nk=3)
    assert x.shape == (3, len(cases))
    err = np.zeros(3)
    for i, (a, b, c) in enumerate(cases):
        for k, ref in enumerate(_mp_moments(a, b, c)):
            err[k] = max(err[k], abs(x[k, i] - ref.real), abs(y[k, i] - ref.imag))
    assert err[0] <= 1e-15, err  # the clothoid's position: full accuracy
    assert err[1] <= 2e-15, err
    assert err[2] <= 1e-13, err  # M_2 (Jacobians only): the a-recurrence loses a little near a = 1/2


def test_generalized_fresnel_exact_limits():
    # a = 0: circular arcs, M_0 = (e^{i(b+c)} - e^{ic}) / (ib); a = b = 0: straight lines, M_k = e^{ic}/(k+1)
    b = np.array([1e-9, 0.1, 1.0, 2.9, 3.1, 10.0, 200.0, -4.0])
    c = np.linspace(-2, 2, b.size)
    x, y = generalized_fresnel(0.0, b, c)
    ref = 2 * np.sin(b / 2) / b * np.exp(1j * (c + b / 2))  # the same, without cancellation
    assert np.max(np.abs(x[0] - ref.real)) <= 1e-15 and np.max(np.abs(y[0] - ref.imag)) <= 1e-15
    x, y = generalized_fresnel(0.0, 0.0, c, nk=4)
    for k in range(4):
        assert np.max(np.abs(x[k] - np.cos(c) / (k + 1))) <= 1e-16
        assert np.max(np.abs(y[k] - np.sin(c) / (k + 1))) <= 1e-16


def test_generalized_fresnel_at_regime_boundaries():
    # on both sides of where the small-a series and the Fresnel form meet (a = 1/2, 1; |b + a/2| = 3)
    pts = [(0.5 - 1e-13, 0.7), (0.5 + 1e-13, 0.7), (1.0 - 1e-13, 0.7), (1.0 + 1e-13, 0.7),
           (0.5, 2.75 - 1e-13), (0.5, 2.75 + 1e-13), (0.2, -3.1 + 1e-13), (0.2, -3.1 - 1e-13)]
    a, b = np.array(pts).T
    x, y = generalized_fresnel(a, b, 0.2, nk=3)
    for i, (ai, bi) in enumerate(pts):
        for k, ref in enumerate(_mp_moments(ai, bi, 0.2)):
            tol = 1e-15 if k == 0 else 1e-14
            assert abs(x[k, i] - ref.real) <= tol and abs(y[k, i] - ref.imag) <= tol, (k, ai, bi)


def test_generalized_fresnel_symmetry_and_broadcast():
    a, b, c = 2.3, -0.7, 0.4
    x1, y1 = generalized_fresnel(a, b, c, nk=3)
    x2, y2 = generalized_fresnel(-a, -b, -c, nk=3)
    assert np.allclose(x1, x2, atol=1e-16) and np.allclose(y1, -y2, atol=1e-16)
    x, y = generalized_fresnel(np.ones((4, 1)), np.zeros((1, 5)), 0.0)
    assert x.shape == (1, 4, 5)
    with pytest.raises(ValueError):
        generalized_fresnel(1.0, 1.0, 1.0, nk=0)


# ------------------------------------------------------------------------------------------------
# bad input: a named ValueError for each class, never a silent real part or a bare TypeError
# ------------------------------------------------------------------------------------------------
def _calls():
    """(name of the argument, the call with that argument set to a value) for each entry point."""
    return [("t", lambda v: fresnel_cs(v)),
            ("a", lambda v: generalized_fresnel(v, 0.1, 0.2)),
            ("b", lambda v: generalized_fresnel(0.3, v, 0.2)),
            ("c", lambda v: generalized_fresnel(0.3, 0.1, v, nk=2))]


@pytest.mark.parametrize("bad", [1j, 0.5 + 0j, np.complex128(2.0), np.array([1.0, 2.0 + 1e-9j]), [0.1, 1j]])
def test_complex_input_is_refused(bad):
    for name, call in _calls():
        with pytest.raises(ValueError, match=rf"^{name} must be real"):
            call(bad)


@pytest.mark.parametrize("bad", ["0", b"0", np.array(["0.5", "1"]), [0.1, "2"]])
def test_string_input_is_refused(bad):
    for name, call in _calls():
        with pytest.raises(ValueError, match=rf"^{name} must be a real number"):
            call(bad)


def test_integers_beyond_float_range_and_odd_objects_are_refused():
    for name, call in _calls():
        with pytest.raises(ValueError, match=rf"^{name} must be finite, got an integer too large"):
            call(10**400)
        with pytest.raises(ValueError, match=rf"^{name} must be finite, got an integer too large"):
            call([1, 10**400])
        with pytest.raises(ValueError, match=rf"^{name} must be a real number"):
            call([[0.1, 0.2], [0.3]])  # ragged
        with pytest.raises(ValueError, match=rf"^{name} must be a real number"):
            call(object())


def test_real_numbers_of_any_type_give_the_float_answer():
    ref_c, ref_s = fresnel_cs(np.array([0.0, 1.0, 2.0]))
    for v in ([0, 1, 2], np.array([0, 1, 2], np.int64), np.array([0.0, 1.0, 2.0], np.float32),
              [np.float64(0.0), 1, np.int32(2)], np.array([False, True, True]) * np.array([0, 1, 2])):
        c, s = fresnel_cs(v)
        assert np.array_equal(c, ref_c) and np.array_equal(s, ref_s)
    assert fresnel_cs(True)[0] == fresnel_cs(1.0)[0]
    x, y = generalized_fresnel(1, np.int64(2), np.float32(0.5))
    xr, yr = generalized_fresnel(1.0, 2.0, 0.5)
    assert np.array_equal(x, xr) and np.array_equal(y, yr)


def test_m0_each_is_each_call_of_moments_to_the_bit():
    """``m0_each`` (the G2 check's closed form for many problems at once) gives, for each group of
    three phases, the bits of ``moments(1, .)`` called on that group alone: all in the series regime,
    mixed, all in the Fresnel form, negative sharpness, straddling vertices, more groups than one
    chunk of the Fresnel form."""
    from clothoid.fresnel import m0_each, moments

    rng = np.random.default_rng(31)
    g = 400
    scale = rng.choice([0.1, 0.8, 3.0, 30.0, 300.0], (g, 1, 3))  # per phase: series or Fresnel regime
    coef = np.empty((g, 3, 3))
    coef[:, 0] = rng.uniform(-math.pi, math.pi, (g, 3))  # c
    coef[:, 1:] = rng.normal(size=(g, 2, 3)) * scale  # b, a
    coef[:5, 1:] = 0.01  # some all in the series regime
    coef[5:10, 2] = 0.0  # circular arcs
    coef[10:15, 1], coef[10:15, 2] = -40.0, 60.0  # the vertex -b/a inside [0, 1]
    out = m0_each(coef)
    for j in range(g):
        assert np.array_equal(out[j].view(np.uint64), moments(1, coef[j].copy())[0].view(np.uint64)), j
    assert np.array_equal(m0_each(coef[7:8]), out[7:8])
