"""Helpers of the tilt fit (:mod:`vdga.geometry._tilt`): low-pass, knot basis, sparse solve.

The fit's low-pass ``L`` (a stride mean, then a Gaussian), evaluated whole-series or window by
window; the piecewise-linear (hat) knot basis and its filtered, sparse form; the local stride
period that sets the stride mean's width; and the solve of the fit's sparse normal equations.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import oaconvolve
from scipy.spatial.transform import Rotation

_KNOT_BLOCK = 8  # knots per block when filtering the basis (bounded memory)


def _gaussian_kernel(sigma_samples: float, truncate: float = 4.0) -> np.ndarray:
    """The normalised kernel ``gaussian_filter1d`` uses (radius ``truncate * sigma``)."""
    r = int(truncate * float(sigma_samples) + 0.5)
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / float(sigma_samples)) ** 2)
    return w / w.sum()


def _lowpass(x: np.ndarray, sigma_samples: float) -> np.ndarray:
    """Gaussian low-pass along axis 0, normalised at the ends (no zero padding bias).

    Same result as ``gaussian_filter1d(..., mode="constant")``, by overlap-add FFT
    convolution: with a 2 s sigma at 100 Hz the kernel has 1,601 taps and the direct
    correlation over the (N, knots) basis took most of the fit's time.
    """
    w = _gaussian_kernel(sigma_samples)
    if w.size >= 64 and x.shape[0] >= w.size:
        wk = w.reshape((-1,) + (1,) * (x.ndim - 1))
        y = oaconvolve(x, wk, mode="same", axes=0)
        n = oaconvolve(np.ones(x.shape[0]), w, mode="same")
    else:
        y = gaussian_filter1d(x, sigma_samples, axis=0, mode="constant")
        n = gaussian_filter1d(np.ones(x.shape[0]), sigma_samples, mode="constant")
    return y / n.reshape((-1,) + (1,) * (x.ndim - 1))


def stride_period_s(
    t_s: np.ndarray, accel_m_s2: np.ndarray, fs_hz: float, lo_s=0.55, hi_s=1.8, half_window_s=3.0
) -> np.ndarray:
    """Local stride period per sample from the autocorrelation of ``|a_S|``, seconds (N,).

    The autocorrelation is computed in windows of ``2 half_window_s`` centred every second
    (cumulative sums per lag, so the cost is O(N) per lag); its maximum over lags in
    ``[lo_s, hi_s]`` is the period, linearly interpolated between window centres.
    """
    x = np.linalg.norm(accel_m_s2, axis=1)
    x = x - _lowpass(x, fs_hz)  # remove the slowly varying mean before correlating
    n = x.size
    lags = np.arange(max(1, int(lo_s * fs_hz)), min(n - 1, int(hi_s * fs_hz)) + 1)
    if lags.size == 0:
        return np.full(n, 1.0)
    centres = np.arange(t_s[0], t_s[-1] + 1e-9, 1.0)
    ci = np.clip(np.searchsorted(t_s, centres), 0, n - 1)
    h = int(half_window_s * fs_hz)
    i0, i1 = np.clip(ci - h, 0, n), np.clip(ci + h, 0, n)
    e = np.concatenate([[0.0], np.cumsum(x * x)])
    energy = np.maximum(e[i1] - e[i0], 1e-12)
    r = np.empty((lags.size, ci.size))
    for k, lag in enumerate(lags):  # one vector op per lag (~120 lags)
        c = np.concatenate([[0.0], np.cumsum(x[:-lag] * x[lag:])])
        j1 = np.clip(i1 - lag, 0, n - lag)
        r[k] = (c[j1] - c[np.minimum(i0, j1)]) / energy
    period = lags[np.argmax(r, axis=0)] / fs_hz
    return np.interp(t_s, centres, period)


def _stride_mean(x: np.ndarray, half_len: np.ndarray) -> np.ndarray:
    """Moving mean over a window of ``2 half_len`` samples (fractional, per sample) centred
    on each sample, along axis 0; cumulative sums interpolated at fractional bounds, windows
    clipped at the ends."""
    n = x.shape[0]
    C = np.concatenate([np.zeros((1, *x.shape[1:])), np.cumsum(x, axis=0)], axis=0)
    idx = np.arange(n, dtype=float) + 0.5
    lo = np.clip(idx - half_len, 0.0, n)
    hi = np.clip(idx + half_len, 0.0, n)

    def at(u):
        j = np.clip(np.floor(u).astype(int), 0, n - 1)
        f = (u - j).reshape((-1,) + (1,) * (x.ndim - 1))
        return C[j] * (1 - f) + C[j + 1] * f

    return (at(hi) - at(lo)) / np.maximum(hi - lo, 1e-9).reshape((-1,) + (1,) * (x.ndim - 1))


def _hat_basis(t_s: np.ndarray, knots_s: np.ndarray, cols: slice = slice(None)) -> np.ndarray:
    """Piecewise-linear (hat) basis, shape (N, K): theta(t) = B @ coefficients.

    ``cols`` selects a block of columns (knots), so that callers can work block by block
    with memory independent of the series' length times its number of knots.
    """
    k = knots_s.size
    c0, c1, _ = cols.indices(k)
    j = np.clip(np.searchsorted(knots_s, t_s, side="right") - 1, 0, k - 2)
    u = np.clip((t_s - knots_s[j]) / (knots_s[j + 1] - knots_s[j]), 0.0, 1.0)
    B = np.zeros((t_s.size, c1 - c0))
    rows = np.arange(t_s.size)
    for col, val in ((j, 1.0 - u), (j + 1, u)):
        inside = (col >= c0) & (col < c1)
        B[rows[inside], col[inside] - c0] = val[inside]
    return B


def _piecewise_linear(t_s: np.ndarray, knots_s: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``_hat_basis(t_s, knots_s) @ theta`` without the (N, K) matrix: (N, 2)."""
    return np.column_stack([np.interp(t_s, knots_s, theta[:, k]) for k in range(theta.shape[1])])


class _WindowedLowpass:
    """The fit's low-pass ``L`` (stride mean, then Gaussian) of a series, evaluated on windows.

    ``L(x)[w0:w1]`` is computed from ``x[w0:w1]`` alone: rows farther than :attr:`margin`
    samples from the window's ends (or at the series' own ends) get the whole-series values
    (the same cumulative-sum formula and end normalisation; rounding aside), so a caller
    working block by block with that margin needs memory independent of the series' length.
    Indices that fall outside the window clip to its ends, which is exact for a series that
    is zero outside the window (a knot's hat).
    """

    def __init__(self, n: int, half: np.ndarray | None, sigma: float, step: int = 1) -> None:
        self.n, self.sigma = n, sigma
        self.kernel = _gaussian_kernel(sigma)
        radius = (self.kernel.size - 1) // 2
        self.fft = self.kernel.size >= 64 and n >= self.kernel.size  # as _lowpass
        ones = np.ones(n)
        self.norm = (
            oaconvolve(ones, self.kernel, mode="same")
            if self.fft
            else gaussian_filter1d(ones, sigma, mode="constant")
        )
        self.margin = radius + 3 + step + (int(np.ceil(np.max(half))) if half is not None else 0)
        self.half = half

    def __call__(self, x: np.ndarray, w0: int, w1: int, stride: bool = True) -> np.ndarray:
        """``L(x_series)[w0:w1]`` from ``x = x_series[w0:w1]`` (rows along axis 0);
        ``stride=False`` applies the Gaussian only."""
        col = (-1,) + (1,) * (x.ndim - 1)
        if stride and self.half is not None:
            # _stride_mean on the window (cumulative sums of the window only).
            m = w1 - w0
            C = np.concatenate([np.zeros((1, *x.shape[1:])), np.cumsum(x, axis=0)], axis=0)

            def at(j, f):
                f = f.reshape(col)
                return C[np.clip(j - w0, 0, m)] * (1 - f) + C[np.clip(j + 1 - w0, 0, m)] * f

            # The window's bounds as in _stride_mean (series indices, clipped to the series).
            n = self.n
            idx = np.arange(w0, w1, dtype=float) + 0.5
            lo = np.clip(idx - self.half[w0:w1], 0.0, n)
            hi = np.clip(idx + self.half[w0:w1], 0.0, n)
            j_lo = np.clip(np.floor(lo).astype(int), 0, n - 1)
            j_hi = np.clip(np.floor(hi).astype(int), 0, n - 1)
            width = np.maximum(hi - lo, 1e-9).reshape(col)
            x = (at(j_hi, hi - j_hi) - at(j_lo, lo - j_lo)) / width
        if self.kernel.size >= 64 and x.shape[0] >= self.kernel.size:
            y = oaconvolve(x, self.kernel.reshape(col), mode="same", axes=0)
        else:
            y = gaussian_filter1d(x, self.sigma, axis=0, mode="constant")
        return y / self.norm[w0:w1].reshape(col)


def _filtered_hat_basis(
    t_s: np.ndarray, knots_s: np.ndarray, half: np.ndarray | None, sigma: float, step: int
):
    """``L(_hat_basis(t_s, knots_s))[::step]`` as a sparse (CSC) matrix of shape (N/step, K).

    ``L`` is the fit's low-pass: ``_lowpass(_stride_mean(x, half), sigma)``, or
    ``_lowpass(x, sigma)`` when ``half`` is None. A knot's hat is zero outside its two
    intervals, the stride mean widens that by at most ``max(half) + 1`` samples and the
    Gaussian by its radius, so each block of ``_KNOT_BLOCK`` knots is filtered on that window
    only: the values inside are those of the whole-series filter (the same cumulative sums,
    the whole series' end normalisation; the FFT's rounding aside) and those outside are
    zero. Memory and time are linear in the series' length.
    """
    from scipy import sparse

    n, nk = t_s.size, knots_s.size
    L = _WindowedLowpass(n, half, sigma, step)
    # Built as CSC directly: each block's columns share one contiguous run of rows, so a
    # column is (its rows, its values) and the columns come in order (no COO triplets and
    # conversion, which took ~3x the matrix).
    indices, data, col_len = [], [], []
    for c0 in range(0, nk, _KNOT_BLOCK):
        c1 = min(nk, c0 + _KNOT_BLOCK)
        # Samples where the block's hats are nonzero, widened by the filter's reach.
        i0 = int(np.searchsorted(t_s, knots_s[max(c0 - 1, 0)], side="left"))
        i1 = int(np.searchsorted(t_s, knots_s[min(c1, nk - 1)], side="right"))
        w0, w1 = max(i0 - L.margin, 0), min(i1 + L.margin, n)
        w0 = -(-w0 // step) * step  # first decimated row at or after w0
        y = L(_hat_basis(t_s[w0:w1], knots_s, slice(c0, c1)), w0, w1)[::step]
        r = np.arange(w0 // step, w0 // step + y.shape[0], dtype=np.int32)
        indices.append(np.tile(r, c1 - c0))
        data.append(y.T.reshape(-1))
        col_len.extend([r.size] * (c1 - c0))
    nz = len(range(0, n, step))
    indptr = np.concatenate([[0], np.cumsum(col_len)]).astype(np.int64)
    return sparse.csc_matrix(
        (np.concatenate(data), np.concatenate(indices), indptr), shape=(nz, nk)
    )


def _solve_normal(G, rhs: np.ndarray) -> np.ndarray:
    """Solve the fit's sparse normal equations ``G x = rhs``.

    A sparse LU (memory linear in the number of knots); when ``G`` is singular (no usable
    equation near some knots and no prior pinning them) the minimum-norm least-squares
    solution instead, as numpy's ``lstsq`` gives.
    """
    import warnings

    from scipy.sparse.linalg import MatrixRankWarning, spsolve

    with warnings.catch_warnings():
        warnings.simplefilter("error", MatrixRankWarning)
        try:
            x = spsolve(G, rhs)
        except (MatrixRankWarning, RuntimeError):
            x = None
    if x is None or not np.all(np.isfinite(x)):
        x = np.linalg.lstsq(G.toarray(), rhs, rcond=None)[0]
    return x


def _tilt_rotation(theta_xy: np.ndarray) -> Rotation:
    return Rotation.from_rotvec(np.column_stack([theta_xy, np.zeros(len(theta_xy))]))
