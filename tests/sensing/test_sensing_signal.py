"""Signal helpers against MATLAB's documented behaviour (VERIFICATION.md #12, #14)."""

import numpy as np
import pytest

from shellgrip.sensing.reference import ReferenceCurve, monotone_table
from shellgrip.sensing.signal import (
    LinearInterpolator,
    movmean,
    movmedian,
    window_bounds,
    window_slope,
)


def test_movmean_matlab_documentation_example():
    # VERIFICATION.md #12 (MATLAB movmean documentation example, k = 4, even window)
    x = [4, 8, 6, -1, -2, -3, -1, 3, 4, 5]
    expected = [6, 6, 4.25, 2.75, 0, -1.75, -0.75, 0.75, 2.75, 4]
    np.testing.assert_allclose(movmean(x, 4), expected, rtol=0, atol=1e-13)


def test_movmean_k30_is_15_back_14_forward_and_matches_pandas_convention():
    # VERIFICATION.md #12: k = 30 -> 15 samples back, 14 forward; shrinking ends
    a, b = window_bounds(100, 30)
    assert (a[50], b[50] - 1) == (35, 64)
    assert (a[0], b[0]) == (0, 15) and (a[99], b[99]) == (84, 100)
    rng = np.random.default_rng(3)
    x = rng.normal(size=200)
    brute = np.array([x[max(i - 15, 0): min(i + 15, 200)].mean() for i in range(200)])
    np.testing.assert_allclose(movmean(x, 30), brute, rtol=0, atol=1e-12)
    # odd windows are symmetric
    brute5 = np.array([x[max(i - 2, 0): i + 3].mean() for i in range(200)])
    np.testing.assert_allclose(movmean(x, 5), brute5, atol=1e-12)


def test_movmean_differs_from_padding_filter():
    # VERIFICATION.md #12: scipy's uniform_filter1d pads, so it is NOT MATLAB's movmean
    from scipy.ndimage import uniform_filter1d

    x = np.array([4, 8, 6, -1, -2, -3, -1, 3, 4, 5], float)
    assert not np.allclose(uniform_filter1d(x, 4), movmean(x, 4))


def test_window_slope_equals_polyfit_per_window():
    # VERIFICATION.md #14: polyfit(x, y, 1)[0] is the slope
    rng = np.random.default_rng(1)
    n = 120
    x = np.cumsum(rng.uniform(0.1, 1.0, n)) + 1e3  # offset tests the cancellation guard
    y = 0.3 * x + rng.normal(size=n)
    got = window_slope(y, 30, x)
    a, b = window_bounds(n, 30)
    ref = np.array([np.polyfit(x[i:j], y[i:j], 1)[0] for i, j in zip(a, b, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=1e-8)
    got_idx = window_slope(y, 7)
    ref_idx = np.array([np.polyfit(np.arange(i, j), y[i:j], 1)[0]
                        for i, j in zip(*window_bounds(n, 7), strict=True)])
    np.testing.assert_allclose(got_idx, ref_idx, rtol=1e-9)
    assert np.isnan(window_slope(y, 1)).all()


def test_movmedian_shrinking_ends():
    x = np.array([4, 8, 6, -1, -2, -3, -1, 3, 4, 5], float)
    a, b = window_bounds(x.size, 4)
    ref = [np.median(x[i:j]) for i, j in zip(a, b, strict=True)]
    np.testing.assert_array_equal(movmedian(x, 4), ref)
    rng = np.random.default_rng(2)
    y = rng.normal(size=300)
    a, b = window_bounds(300, 51)
    np.testing.assert_array_equal(movmedian(y, 51),
                                  [np.median(y[i:j]) for i, j in zip(a, b, strict=True)])


def test_helpers_reject_nonfinite_and_bad_windows():
    with pytest.raises(ValueError, match="non-finite"):
        movmean([1.0, np.nan], 2)
    with pytest.raises(ValueError, match="positive integer"):
        movmean([1.0, 2.0], 0)
    with pytest.raises(ValueError, match="positive integer"):
        movmean([1.0, 2.0], 2.5)


def test_interpolator_matches_numpy_and_scalar_path_is_bit_identical():
    rng = np.random.default_rng(4)
    xp = np.sort(rng.uniform(0, 10, 50))
    fp = rng.normal(size=50)
    f = LinearInterpolator(xp, fp)
    x = rng.uniform(-1, 11, 500)
    np.testing.assert_allclose(f(x), np.interp(x, xp, fp), atol=1e-12)
    vec = f(x)
    sca = np.array([f.scalar(float(v)) for v in x])
    assert np.array_equal(vec, sca)  # exactly, not approximately


def test_reference_alignment_by_volume_per_phase():
    # a reference sampled at different volumes than the trial: aligning by volume recovers
    # the reference pressure at the trial's volumes (exact for a piecewise-linear curve)
    dv = np.linspace(0, 20e-6, 201)
    curve = lambda v: 40e6 * v + 1e12 * v**2 / 10  # noqa: E731
    rng = np.random.default_rng(0)
    noisy_axis = dv + rng.normal(0, 1e-8, dv.size)  # non-monotone recorded volumes
    xs, ps = monotone_table(noisy_axis, curve(noisy_axis))
    assert np.all(np.diff(xs) > 0)
    ref = ReferenceCurve(noisy_axis, curve(noisy_axis), inflate_dV=dv[::-1],
                         inflate_p=0.5 * curve(dv[::-1]))
    q = np.linspace(1e-6, 19e-6, 37)
    np.testing.assert_allclose(ref.pressure("deflate", q), curve(q), rtol=2e-3)
    np.testing.assert_allclose(ref.pressure("inflate", q), 0.5 * curve(q), rtol=2e-3)
    assert ref.stroke == pytest.approx(noisy_axis.max())
    # duplicate volumes are averaged, not dropped
    x2, p2 = monotone_table([1.0, 1.0, 2.0], [3.0, 5.0, 7.0])
    np.testing.assert_array_equal(x2, [1.0, 2.0])
    np.testing.assert_array_equal(p2, [4.0, 7.0])
