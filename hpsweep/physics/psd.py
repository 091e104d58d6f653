"""One-sided power spectral density by Welch's method (Hann window, 50 % overlap), numpy only."""

from __future__ import annotations

import numpy as np


def welch_psd(x, fs: float, nperseg: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(f [Hz], PSD [unit²/Hz])`` of a real signal; same scaling as ``scipy.signal.welch``."""
    x = np.asarray(x, dtype=float)
    nperseg = min(nperseg, x.size)
    step = nperseg // 2
    window = np.hanning(nperseg + 1)[:-1]  # periodic Hann, as scipy's default
    scale = 1.0 / (fs * (window**2).sum())
    starts = range(0, x.size - nperseg + 1, step)
    segments = np.stack([x[s : s + nperseg] for s in starts])
    segments = segments - segments.mean(axis=1, keepdims=True)  # scipy's detrend="constant"
    spectrum = np.abs(np.fft.rfft(segments * window, axis=1)) ** 2 * scale
    spectrum[:, 1:] *= 2.0
    if nperseg % 2 == 0:
        spectrum[:, -1] /= 2.0
    return np.fft.rfftfreq(nperseg, 1.0 / fs), spectrum.mean(axis=0)
