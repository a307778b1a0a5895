"""clothoid.trig.cis_steps: e^{i h y} by a table and a short series, against mpmath."""
import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clothoid import _trig_table, trig
from clothoid.trig import STEP, STEPS_PER_RADIAN, TABLE, TABLE_SIZE, Y_MAX, cis_steps, cis_work


def _exact(y: np.ndarray) -> np.ndarray:
    """cos(h y) + i sin(h y) of each float y, correctly rounded (h = 2 pi / N in full precision)."""
    with mp.workdps(50):
        h = 2 * mp.pi / TABLE_SIZE
        return np.array([complex(mp.cos(mp.mpf(float(v)) * h), mp.sin(mp.mpf(float(v)) * h)) for v in y])


def test_the_table_is_cos_and_sin_of_its_steps_correctly_rounded():
    with mp.workdps(50):
        exact = [complex(mp.cospi(mp.mpf(2 * j) / TABLE_SIZE), mp.sinpi(mp.mpf(2 * j) / TABLE_SIZE))
                 for j in range(TABLE_SIZE)]
    assert np.array_equal(TABLE, np.array(exact))
    assert len(_trig_table.QUARTER_COS) == TABLE_SIZE // 4 + 1 and _trig_table.QUARTER_COS[-1] == 0.0
    assert STEP * STEPS_PER_RADIAN == pytest.approx(1.0, rel=1e-15)


@pytest.mark.parametrize("scale", [1e-3, 1.0, 60.0, 1e4, 1e7])
def test_within_one_unit_in_the_last_place(scale):
    rng = np.random.default_rng(7)
    phi = rng.uniform(-scale, scale, 1500)  # radians
    y = phi * STEPS_PER_RADIAN
    got = cis_steps(y)
    ref = _exact(y)
    for part in ("real", "imag"):
        g, r = getattr(got, part), getattr(ref, part)
        # one ulp of the result, or of 2^-53 near a zero of cos/sin (the series adds to a table entry of size <= 1)
        tol = np.maximum(np.spacing(np.abs(r)), 2.0**-54)
        assert np.all(np.abs(g - r) <= tol), part


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=-1e12, max_value=1e12, allow_nan=False), min_size=1, max_size=40))
def test_agrees_with_numpy_cos_and_sin(phis):
    """Any finite phases (radians, up to 1e12): within an ulp of the exact value, and beside NumPy's."""
    y = np.array(phis) * STEPS_PER_RADIAN
    got = cis_steps(y)
    phi = y * STEP  # the float the library sees (itself within an ulp of h y)
    exact = _exact(y)
    for part, ref in (("real", exact.real), ("imag", exact.imag)):
        assert np.all(np.abs(getattr(got, part) - ref) <= np.maximum(np.spacing(np.abs(ref)), 2.0**-54)), part
    assert np.all(np.abs(got) <= 1.0 + 4e-16) and np.all(np.isfinite(got))
    # NumPy's cos(fl(h y)): fl(h y) is within an ulp of h y, so its cos within that much more
    near = 2.0 * np.spacing(np.abs(phi)) + 4e-16
    assert np.all(np.abs(got - (np.cos(phi) + 1j * np.sin(phi))) <= near)


def test_shape_out_and_work_buffers():
    y = np.linspace(-500.0, 500.0, 24).reshape(2, 3, 4)
    out = np.empty(y.shape, complex)
    assert cis_steps(y, out) is out
    assert np.array_equal(out, cis_steps(y, work=cis_work(y.size)))
    assert out.shape == (2, 3, 4)
    np.testing.assert_allclose(out, np.exp(1j * y * STEP), rtol=0, atol=4e-16)
    assert cis_steps(np.array([]), ).shape == (0,)


def test_each_element_is_independent_of_the_others():
    rng = np.random.default_rng(3)
    y = rng.uniform(-1e5, 1e5, 1000)
    whole = cis_steps(y)
    for lo, hi in ((0, 1), (5, 6), (17, 600), (999, 1000)):
        assert np.array_equal(cis_steps(y[lo:hi].copy()), whole[lo:hi])


def test_non_finite_and_huge_phases():
    big = np.array([Y_MAX * 1.5, -3.0e17, 1e300])
    with np.errstate(invalid="ignore"):  # (NumPy's own warning for cos(inf))
        got = cis_steps(np.concatenate([[np.nan, np.inf, -np.inf, 3.0], big]))
    assert np.all(np.isnan(got[:3]))  # NaN and +-inf give NaN, not a number
    assert got[3] == cis_steps(np.array([3.0]))[0]  # the others are untouched
    phi = big * STEP  # beyond Y_MAX, the library's cos and sin of h y
    np.testing.assert_array_equal(got[4:], np.cos(phi) + 1j * np.sin(phi))


def test_the_fit_uses_it():
    """The G2 quadrature goes through cis_steps (the speed of ``bench clothoid`` depends on it)."""
    import clothoid.g2 as g2
    assert g2.cis_steps is trig.cis_steps
