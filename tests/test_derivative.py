"""The O(n) Savitzky–Golay derivative equals the exact Savitzky–Golay filter (mode="interp").

References: weights solved in rational arithmetic (interior), a QR least squares (edges), and
scipy.signal.savgol_filter where its weights are accurate (polyorder <= 2).
Histories are SYNTHETIC (seeded random walks on a ramp, and pure noise).
"""

from __future__ import annotations

import functools
from fractions import Fraction

import numpy as np
import pytest
from scipy.signal import savgol_filter

from ligfit.models.loading import smooth_derivative
from ligfit.properties.derivative import savgol_derivative, savgol_weights


def _histories(seed: int, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    ramp = np.linspace(0.0, 15.0, n)
    walk = np.cumsum(rng.normal(0.0, 0.01, n))
    return [ramp + walk + rng.normal(0.0, 0.005, n),  # ramp with drift and noise (mm)
            rng.normal(0.0, 1.0, n),  # pure noise
            1e3 + 50.0 * np.sin(np.linspace(0, 20, n)) + rng.normal(0, 0.1, n)]  # offset wave


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# The reference of the interior is exact: the Savitzky–Golay weights solved in rational
# arithmetic (fractions.Fraction: the normal equations of the window's offsets have integer
# entries), convolved directly in float64.  Its only error is the convolution's rounding,
# about eps · max|y| · sum|c| / max|y'| relative (the "rounding bound" below, 1e-15–4e-13 for
# these histories).  scipy's savgol_coeffs is not that reference at polyorder 3: it solves a
# Vandermonde least squares whose digits depend on the LAPACK build (measured against the exact
# weights: 5e-10 at window 2001 with scipy 1.17.1 here, 8e-8 on another build), so it is
# compared only where it is accurate (polyorder <= 2, below).  The edges (mode="interp": the
# order-p fit of the first and last window) are checked against an independent QR solution on
# offsets scaled to [-1, 1] (condition number < 10 for p <= 3), accurate to a few eps.
# Tolerance: 50 times the rounding bound, and never below 1e-12 (measured worst: 6e-14).
CASES = ([(w, p) for p in (1, 2) for w in (7, 21, 63, 65, 101, 501, 2001, 9999)]
         + [(3, 1), (5, 2), (101, 3), (2001, 3)])


@functools.cache
def _exact_weights(window: int, polyorder: int) -> tuple[float, ...]:
    """c_k (k = -m..m, unit spacing) with sum_k c_k y(k) = d/dk of the least-squares
    polynomial at k = 0, solved exactly in rationals."""
    m = window // 2
    ks = range(-m, m + 1)
    n = polyorder + 1
    a = [[sum(Fraction(k) ** (i + j) for k in ks) for j in range(n)]
         + [Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    for c in range(n):  # Gauss-Jordan; the Gram matrix is positive definite (no pivoting)
        pv = a[c][c]
        a[c] = [x / pv for x in a[c]]
        for r in range(n):
            if r != c and a[r][c] != 0:
                f = a[r][c]
                a[r] = [x - f * y for x, y in zip(a[r], a[c], strict=True)]
    row = [a[1][n + j] for j in range(n)]  # second row of the inverse: the slope's weights
    return tuple(float(sum(row[j] * Fraction(k) ** j for j in range(n))) for k in ks)


def _qr_edge(y: np.ndarray, window: int, polyorder: int, h: float) -> np.ndarray:
    """d/dt of the order-p least-squares fit through y[:window] at samples 0..window//2-1."""
    half = window // 2
    u = (np.arange(window) - half) / max(half, 1)
    q, r = np.linalg.qr(np.vander(u, polyorder + 1, increasing=True))
    coef = np.linalg.solve(r, q.T @ y[:window])
    j = np.arange(1, polyorder + 1)
    uu = u[:half, np.newaxis]
    return (uu ** (j - 1) * j) @ coef[1:] / (max(half, 1) * h)


@pytest.mark.parametrize(("window", "polyorder"), CASES)
def test_fft_savgol_derivative_equals_exact_weights_interior_and_edges(window: int,
                                                                       polyorder: int) -> None:
    n, h = 20_000, 0.01
    half = window // 2
    c = np.asarray(_exact_weights(window, polyorder)) / h
    for y in _histories(window + polyorder, n):
        got = savgol_derivative(y, window, polyorder, h)
        interior = np.convolve(y, c[::-1], mode="valid")
        bound = np.finfo(float).eps * np.max(np.abs(y)) * np.sum(np.abs(c)) / np.max(
            np.abs(interior))
        tol = max(1e-12, 50 * bound)
        assert _rel_err(got[half:-half], interior) < tol  # interior
        assert _rel_err(got[:half], _qr_edge(y, window, polyorder, h)) < tol  # leading edge
        tail = -_qr_edge(y[::-1], window, polyorder, h)[::-1]
        assert _rel_err(got[-half:], tail) < tol  # trailing edge
        if polyorder <= 2:  # and scipy itself, where its weights are accurate (see above)
            ref = savgol_filter(y, window, polyorder, deriv=1, delta=h, mode="interp")
            assert _rel_err(got, ref) < 1e-9


def test_window_spanning_the_whole_record_equals_scipy() -> None:
    y = _histories(1, 401)[0]
    ref = savgol_filter(y, 401, 2, deriv=1, delta=0.1, mode="interp")
    assert _rel_err(savgol_derivative(y, 401, 2, 0.1), ref) < 1e-9


def test_smooth_derivative_default_window_equals_scipy() -> None:
    # 100 000 uniform samples: the default 5 % window is 5001 samples (FFT path).
    n = 100_000
    t = np.arange(n) * 0.01
    y = _histories(7, n)[0]
    w = int(round(0.05 * (t[-1] - t[0]) / 0.01)) | 1
    ref = savgol_filter(y, w, 2, deriv=1, delta=0.01, mode="interp")
    assert _rel_err(smooth_derivative(t, y), ref) < 1e-9


def test_smooth_derivative_non_uniform_time_goes_through_the_uniform_grid() -> None:
    rng = np.random.default_rng(3)
    n = 20_000
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) * 0.01
    y = 0.8 * t + 0.5 * np.sin(t / 20)
    tu = np.linspace(t[0], t[-1], n)
    h = tu[1] - tu[0]
    w = int(round(0.05 * (tu[-1] - tu[0]) / h)) | 1
    ref = np.interp(t, tu, savgol_filter(np.interp(tu, t, y), w, 2, deriv=1, delta=h,
                                         mode="interp"))
    got = smooth_derivative(t, y)
    assert _rel_err(got, ref) < 1e-9
    # and the closed form dy/dt = 0.8 + 0.025 cos(t/20), within the smoothing of a 5 % window
    inner = slice(n // 10, -n // 10)
    assert np.max(np.abs(got[inner] - (0.8 + 0.025 * np.cos(t[inner] / 20)))) < 1e-3


def test_savgol_derivative_refuses_bad_windows() -> None:
    y = np.zeros(100)
    for w, p in [(100, 2), (3, 3), (201, 2), (101, 0)]:
        with pytest.raises(ValueError):
            savgol_derivative(y, w, p, 1.0)


@pytest.mark.parametrize(("window", "polyorder"),
                         [(3, 1), (5, 2), (7, 2), (21, 2), (63, 2), (101, 3), (501, 2)])
def test_savgol_weights_equal_scipy_savgol_coeffs(window: int, polyorder: int) -> None:
    from scipy.signal import savgol_coeffs

    ref = savgol_coeffs(window, polyorder, deriv=1, delta=0.02)
    assert _rel_err(savgol_weights(window, polyorder, 0.02), ref) < 1e-11


def test_records_over_a_million_samples_take_scipys_convolution_and_agree() -> None:
    # n > NUMPY_FFT_MAX_SAMPLES: scipy's overlap-add path (the others: direct, numpy FFT)
    from ligfit.properties.derivative import NUMPY_FFT_MAX_SAMPLES

    n = NUMPY_FFT_MAX_SAMPLES + 200_001
    y = _histories(3, n)[0]
    ref = savgol_filter(y, 65, 2, deriv=1, delta=0.001, mode="interp")
    assert _rel_err(savgol_derivative(y, 65, 2, 0.001), ref) < 1e-9


@pytest.mark.slow
def test_a_long_window_on_over_a_million_samples_takes_one_fft_and_agrees_with_scipy() -> None:
    # n > NUMPY_FFT_MAX_SAMPLES with the default 5 % window: numpy's whole-record FFT; the
    # interior against scipy.signal.fftconvolve with scipy's own Savitzky-Golay weights
    # (savgol_filter itself would convolve directly: minutes), the edges against
    # savgol_filter's polynomial fit on the first and last windows
    from scipy.signal import fftconvolve, savgol_coeffs

    from ligfit.properties.derivative import NUMPY_FFT_MAX_SAMPLES

    n = NUMPY_FFT_MAX_SAMPLES + 200_001
    window = (n // 20) | 1
    y = _histories(3, n)[1]
    d = savgol_derivative(y, window, 2, 0.001)
    half = window // 2
    interior = fftconvolve(y, savgol_coeffs(window, 2, deriv=1, delta=0.001, use="conv"),
                           mode="valid")
    assert _rel_err(d[half: n - half], interior) < 1e-9
    k = 3 * window
    ref_head = savgol_filter(y[:k], window, 2, deriv=1, delta=0.001, mode="interp")
    ref_tail = savgol_filter(y[-k:], window, 2, deriv=1, delta=0.001, mode="interp")
    assert _rel_err(d[:half], ref_head[:half]) < 1e-9
    assert _rel_err(d[n - half:], ref_tail[k - half:]) < 1e-9


def test_fft_size_is_the_smallest_5_smooth_length_at_least_n() -> None:
    # a hand check against a brute-force search: numpy's FFT is fast for these lengths
    from ligfit.properties.derivative import fft_size

    def smooth(m: int) -> bool:
        for p in (2, 3, 5):
            while m % p == 0:
                m //= p
        return m == 1

    for n in [1, 2, 7, 11, 97, 1000, 1023, 1025, 4097, 50_001, 1_050_000, 2**20 + 1]:
        assert fft_size(n) == next(m for m in range(n, 2 * n + 2) if smooth(m)), n
    assert fft_size(1_050_000) == 1_062_882  # 2·3^12, not 2^21 = 2 097 152


def test_the_derivative_at_a_few_samples_of_a_long_record_equals_the_whole_records() -> None:
    # a fit uses ~500 samples of a record: there, each is one window-long dot product
    # instead of a whole-record FFT; same numbers (interior, both edges, any order), on a
    # uniform record and through the uniform grid of a non-uniform one
    from ligfit.properties.derivative import derivative_work

    n, window = 300_001, 15_001
    assert derivative_work(n, window) == "fft"
    assert derivative_work(n, window, 500) == "pointwise"
    assert derivative_work(10_000, 501, 500) == "direct"  # a short record: as before
    rng = np.random.default_rng(5)
    at = np.concatenate([[0, 1, window // 2 - 1, window // 2, n - 1 - window // 2,
                          n - window // 2, n - 1], rng.integers(0, n, 400)])
    for y in _histories(11, n):
        whole = savgol_derivative(y, window, 2, 0.01)
        assert _rel_err(savgol_derivative(y, window, 2, 0.01, at=at), whole[at]) < 1e-12
    t = np.cumsum(rng.uniform(0.5, 1.5, n))  # non-uniform time
    y = _histories(12, n)[0]
    whole = smooth_derivative(t, y)
    assert _rel_err(smooth_derivative(t, y, at=at), whole[at]) < 1e-9
