"""ESPRIT: frequencies and damping ratios of a sum of damped sinusoids from the signal subspace of
a Hankel matrix (refines spectral peaks on records only a few periods long).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg as sp_linalg

from beltid.signal.spectrum import TWO_PI, _one_blas_thread


def _signal():
    """scipy.signal, imported on first use: it costs 1.1 s to import on the reference machine,
    and every fit imports this package (mode numbering) without ever filtering a record."""
    import scipy.signal

    return scipy.signal


# ---------------------------------------------------------------------------------------------------
# ESPRIT


@dataclass
class EspritResult:
    """Poles of a sum of damped exponentials, by ESPRIT.

    ``poles`` s_k (1/s, complex: x(t) = sum_k h_k exp(s_k t)); for the oscillating ones (Im s > 0)
    ``frequencies_Hz`` = |s|/(2 pi) (undamped natural), ``damped_frequencies_Hz`` = Im s/(2 pi),
    ``damping_ratios`` = -Re s/|s|, sorted by frequency. ``singular_values`` of the Hankel matrix,
    ``order`` the number of exponentials used (two per real mode, one per real pole such as an offset),
    ``fs_Hz`` and ``decimation`` of the data actually analysed.
    """

    frequencies_Hz: np.ndarray
    damped_frequencies_Hz: np.ndarray
    damping_ratios: np.ndarray
    poles: np.ndarray
    singular_values: np.ndarray
    order: int
    fs_Hz: float
    decimation: int


def model_order(singular_values, *, noise_sigma=None, shape=None, max_order=None):
    """Number of exponentials from the singular values of a data Hankel matrix.

    With ``noise_sigma`` (std of white noise in the data) and the Hankel ``shape`` (L, M): the count of
    singular values above 1.2 sigma (sqrt(L) + sqrt(M)), a little above the largest singular value of
    an L x M matrix of such noise. Otherwise: where log singular value drops most (largest gap)
    among the first ``max_order`` + 1.
    """
    sv = np.asarray(singular_values, dtype=float)
    cap = sv.size - 1 if max_order is None else min(int(max_order), sv.size - 1)
    if noise_sigma is not None and shape is not None:
        thr = 1.2 * noise_sigma * (np.sqrt(shape[0]) + np.sqrt(shape[1]))
        return int(np.clip(np.sum(sv > thr), 1, cap))
    s = np.log(np.maximum(sv[: cap + 1], np.finfo(float).tiny * 1e10))
    if s.size < 2:
        return 1
    return int(np.argmax(s[:-1] - s[1:]) + 1)


def _decimate(y, fs, q):
    """Low-pass (linear-phase FIR, 'valid' part only: no edge transients) and keep every q-th sample."""
    if q <= 1:
        return y, fs
    taps = _signal().firwin(16 * q + 1, 0.8 / q)
    yf = _signal().oaconvolve(y, taps, mode="valid")
    return yf[::q], fs / q


@_one_blas_thread
def esprit(y, fs, order=None, *, fmax=None, n_max=1536, noise_sigma=None, max_order=40):
    """ESPRIT estimate of the poles of a sum of damped exponentials in the uniformly sampled ``y``.

    ``fs`` in Hz. Records longer than ``n_max`` samples are first decimated (when ``fmax``, the highest
    frequency of interest in Hz, allows: down to about 4 fmax) and then cut to their first ``n_max``
    samples, where a free decay is strongest; the poles do not depend on where the record starts.
    The Hankel matrix has L = min(n/3, max(4 order, 128)) rows; its ``order`` leading left singular
    vectors span the signal
    subspace, and the poles are the eigenvalues of the least-squares shift-invariance matrix.
    ``order=None`` picks it by :func:`model_order`. A real mode needs two exponentials and an offset one.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    q = 1
    if fmax is not None and n > n_max:
        q = int(max(1, min(np.floor(fs / (4.0 * fmax)), np.ceil(n / n_max))))
    yd, fsd = _decimate(y, fs, q)
    if noise_sigma is not None and q > 1:
        noise_sigma = noise_sigma * np.sqrt(0.8 / q)  # the FIR keeps 0.8/q of the white-noise band
    yd = yd[:n_max]
    nd = yd.size
    # Hankel rows: n/3 is best for accuracy, but the SVD costs L^2 M; a few times the order is
    # plenty for start values and keeps this fast
    L = max(2, min(nd // 3, max(4 * (order or max_order), 128)))
    H = np.lib.stride_tricks.sliding_window_view(yd, nd - L + 1)  # L x M Hankel (a view)
    # left singular vectors of H = those of R^T, H^T = Q R: as accurate as an SVD of H (no squared
    # condition number as with H H^T) and several times faster for a wide H
    R = sp_linalg.qr(H.T, mode="r", check_finite=False)[0][: H.shape[0]]
    U, sv, _ = sp_linalg.svd(R.T, check_finite=False)
    if order is None:
        order = model_order(sv, noise_sigma=noise_sigma, shape=H.shape, max_order=max_order)
    order = int(np.clip(order, 1, L - 1))
    Us = U[:, :order]
    phi, *_ = np.linalg.lstsq(Us[:-1], Us[1:], rcond=None)
    z = np.linalg.eigvals(phi)
    z = z[np.abs(z) > 0]
    s = np.log(z) * fsd
    osc = s.imag > 0
    so = s[osc]
    wn = np.abs(so)
    order_f = np.argsort(wn)
    so, wn = so[order_f], wn[order_f]
    return EspritResult(
        frequencies_Hz=wn / TWO_PI,
        damped_frequencies_Hz=so.imag / TWO_PI,
        damping_ratios=-so.real / wn,
        poles=s,
        singular_values=sv,
        order=order,
        fs_Hz=fsd,
        decimation=q,
    )
