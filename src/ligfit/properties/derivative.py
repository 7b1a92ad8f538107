"""Savitzky–Golay derivative of a uniformly sampled record in O(n) time.

:func:`scipy.signal.savgol_filter` convolves directly, which costs O(n·w) for a
window of w samples; with ligfit's default window (5 % of the record) that is
O(n²) and takes minutes on a 10 M-sample test record.  :func:`savgol_derivative`
computes the same numbers with an FFT convolution (overlap-add for short
windows, O(n log w)):

* **interior** (samples ``w//2 … n-1-w//2``): the record convolved with the
  Savitzky–Golay derivative weights (:func:`savgol_weights`, the same numbers as
  :func:`scipy.signal.savgol_coeffs`) — the local least-squares polynomial of
  order ``polyorder`` through the w samples centred on each point,
  differentiated at its centre; directly for windows up to
  :data:`DIRECT_MAX_WINDOW` samples or records of up to :data:`DIRECT_MAX_WORK`
  samples × window, by FFT above (numpy's, for the whole record; scipy's
  overlap-add for a window under 2 % of a record over :data:`NUMPY_FFT_MAX_SAMPLES`);
* **edges** (the first and last ``w//2`` samples): one least-squares polynomial
  of order ``polyorder`` fitted to the first (last) w samples, differentiated at
  each edge sample.  This is exactly ``savgol_filter(..., mode="interp")``.

Before convolving, the straight line through the first and last samples is
subtracted (its derivative, the constant slope, is added back).  Every
Savitzky–Golay derivative of order ≥ 1 differentiates a straight line exactly,
so the result is unchanged in exact arithmetic, while the FFT round-off, which
scales with the magnitude of the signal, shrinks to that of the deviation from
a ramp.  Agreement with ``savgol_filter(deriv=1, mode="interp")`` is checked to
1e-9 of the derivative's magnitude in ``tests/test_derivative.py``.

Only a short window on a record of over a million samples needs :mod:`scipy.signal`: its
import loads :mod:`scipy.stats` too, 0.4 s, a tenth of ``ligfit demo``.

References
----------
Savitzky A., Golay M. J. E. (1964), Smoothing and differentiation of data by
simplified least squares procedures, Anal. Chem. 36(8):1627-1639.
"""

from __future__ import annotations

import numpy as np

#: Up to this window length a direct convolution is faster than an FFT.
DIRECT_MAX_WINDOW = 64
#: ... and up to this many multiply-adds (samples × window) it takes at most 2-3 ms
#: (measured: 1.9 ms at 20 000 × 1 001, FFT 1.0 ms), less than importing scipy.signal.
DIRECT_MAX_WORK = 20_000_000
#: Longer records up to this length: one whole-record FFT of numpy's (no scipy.signal
#: import); beyond, the same for a window of 2 % of the record or more, else scipy's
#: overlap-add, faster for short windows.
NUMPY_FFT_MAX_SAMPLES = 1_000_000


def savgol_weights(window: int, polyorder: int, delta: float) -> np.ndarray:
    """Convolution weights of the Savitzky–Golay first derivative at the window's centre.

    ``np.convolve(y, weights, "valid")`` is dy/dt of the order-``polyorder`` least-squares
    polynomial through each run of ``window`` samples, at its middle sample (the weights of
    ``scipy.signal.savgol_coeffs(window, polyorder, deriv=1, delta=delta)``).  They are the
    minimum-norm solution of A c = e₁/δ, A the Vandermonde matrix of the sample offsets:
    the offsets are scaled to [−1, 1] first, which leaves that solution unchanged and keeps
    A well conditioned for wide windows.
    """
    half = window // 2
    u = np.arange(half, -half - 1, -1, dtype=float) / max(half, 1)  # reversed: convolution
    A = u[np.newaxis, :] ** np.arange(polyorder + 1)[:, np.newaxis]
    rhs = np.zeros(polyorder + 1)
    rhs[1] = 1.0 / (delta * max(half, 1))  # d/dx = (1/half) d/du
    weights: np.ndarray = np.linalg.lstsq(A, rhs, rcond=None)[0]
    return weights


def _edge_derivative(y: np.ndarray, w: int, polyorder: int, h: float) -> np.ndarray:
    """d/dt of the order-``polyorder`` least-squares polynomial through ``y[:w]``, at 0…w//2-1."""
    k = np.arange(w, dtype=float)
    c = 0.5 * (w - 1)  # centred abscissa: a well-conditioned fit even for wide windows
    coef = np.polynomial.polynomial.polyfit(k - c, y[:w], polyorder)
    dcoef = np.polynomial.polynomial.polyder(coef)
    return np.polynomial.polynomial.polyval(k[: w // 2] - c, dcoef) / h


def derivative_work(n: int, window: int, points: int | None = None) -> str:
    """How :func:`savgol_derivative` computes a record of ``n`` samples: ``direct``
    convolution, one numpy ``fft``, scipy's overlap-add (``oaconvolve``), or, for ``points``
    samples only, ``pointwise`` (one window-long dot product each: chosen when the whole
    record would take an FFT and the dot products number at most 100 n multiply-adds;
    measured: 1 000 windows of 500 001 samples 0.33 s, the FFT of 10 M samples 1.6 s)."""
    if window <= DIRECT_MAX_WINDOW or n * window <= DIRECT_MAX_WORK:
        return "direct"
    if points is not None and points * window <= 100 * n:
        return "pointwise"
    if n <= NUMPY_FFT_MAX_SAMPLES or window * 50 >= n:
        return "fft"
    return "oaconvolve"


def fft_size(n: int) -> int:
    """The smallest 2^a·3^b·5^c ≥ ``n``: a length numpy's FFT transforms fast, at most 1.25
    times ``n`` (a power of two can be twice it: 0.09 s → 0.05 s for 1 M samples)."""
    best = 1 << max(n - 1, 0).bit_length()
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35 * (1 << max(-(-n // p35) - 1, 0).bit_length())
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def savgol_derivative(y: np.ndarray, window: int, polyorder: int, delta: float,
                      at: np.ndarray | None = None) -> np.ndarray:
    """First derivative by a Savitzky–Golay filter, ``mode="interp"``, in O(n log w) time.

    Parameters
    ----------
    y : ndarray
        Uniformly sampled record (any unit, e.g. mm).
    window : int
        Odd window length in samples, ``polyorder < window <= len(y)``.
    polyorder : int
        Order of the local polynomial (≥ 1).
    delta : float
        Sample spacing (e.g. s); the result is in units of y per unit of delta.
    at : array of int, optional
        Only these samples' derivatives (in this order): a fit uses a few hundred samples
        of a record of millions, whose whole-record FFT would cost more than a dot product
        of the window at each (see :func:`derivative_work`).

    Returns
    -------
    ndarray
        dy/dt, equal to ``scipy.signal.savgol_filter(y, window, polyorder, deriv=1,
        delta=delta, mode="interp")`` to round-off (at ``at``, if given).
    """
    y = np.asarray(y, dtype=float)
    n = len(y)
    if window % 2 == 0 or not polyorder < window <= n or polyorder < 1:
        raise ValueError(f"need an odd window with polyorder < window <= n; found "
                         f"window={window}, polyorder={polyorder}, n={n}")
    slope = (y[-1] - y[0]) / (n - 1)  # per sample
    r = y - (y[0] + slope * np.arange(n))
    half = window // 2
    coeffs = savgol_weights(window, polyorder, delta)
    idx = None if at is None else np.asarray(at, dtype=np.intp)
    if idx is not None and len(idx) and (idx.min() < 0 or idx.max() >= n):
        raise IndexError(f"sample indices must lie in 0..{n - 1}")
    head = _edge_derivative(r, window, polyorder, delta)
    tail = -_edge_derivative(r[::-1], window, polyorder, delta)[::-1]
    how = derivative_work(n, window, None if idx is None else len(idx))
    if how == "pointwise":
        assert idx is not None
        out = np.empty(len(idx))
        inner = (idx >= half) & (idx < n - half)
        rev = coeffs[::-1].copy()  # the convolution at sample i: its window times these
        out[inner] = np.fromiter((r[i - half: i + half + 1] @ rev for i in idx[inner]),
                                 float, int(inner.sum()))
        first, last = idx < half, idx >= n - half
        out[first] = head[idx[first]]
        out[last] = tail[idx[last] - (n - half)]
        out += slope / delta
        return out
    out = np.empty(n)
    if how == "direct":
        out[half: n - half] = np.convolve(r, coeffs, mode="valid")
    elif how == "fft":
        # one whole-record FFT, at a length numpy transforms fast (the same numbers as
        # scipy.signal.fftconvolve, without importing it)
        size = fft_size(n + window - 1)  # ≥ the full convolution's length
        full = np.fft.irfft(np.fft.rfft(r, size) * np.fft.rfft(coeffs, size), size)
        out[half: n - half] = full[window - 1: n]
    else:
        from scipy.signal import oaconvolve

        # a short kernel on a long record: overlap-add (measured 0.6 s against 1.1 s for a
        # whole-record FFT at w = 50 001, n = 10 M)
        out[half: n - half] = oaconvolve(r, coeffs, mode="valid")
    out[:half] = head
    out[n - half:] = tail
    out += slope / delta
    return out if idx is None else out[idx]
