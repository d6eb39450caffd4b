"""Response quantities from histories: filters, sliding means, percentiles, Sperling, EN 12299.

Pure functions on 1-D numpy signals sampled at a uniform rate. They take every number a code
fixes (cut-off frequencies, window lengths, weighting factors) as an argument: the numbers
live in the code files under ``codes/`` with their clauses, and ``tbi_taichi.checks`` passes
them in. SI units throughout (m/s², N, s, m, Hz).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = [
    "lowpass_sos",
    "bandpass_sos",
    "apply_sos",
    "butterworth_magnitude",
    "window_samples",
    "sliding_mean",
    "sliding_rms",
    "resample_every",
    "window_peaks",
    "two_sided_percentile",
    "mean_plus_k_sigma",
    "sperling_weighting",
    "sperling_index",
    "en12299_analog",
    "en12299_sos",
    "analog_magnitude",
    "comfort_nmv",
    "trim_nan_tail",
]


# --------------------------------------------------------------------------- filters


def _sps():
    """``scipy.signal``, imported where a filter is first designed or applied: its import
    (about 0.8 s, scipy.stats and scipy.interpolate with it) is paid only by a run or a command
    that filters a signal."""
    from scipy import signal

    return signal


def _check_rate(fs: float, *frequencies: float) -> None:
    if not fs > 0:
        raise ValueError(f"sampling rate must be positive, got {fs} Hz")
    for f in frequencies:
        if not 0 < f < fs / 2:
            raise ValueError(
                f"filter frequency {f} Hz must lie between 0 and the Nyquist frequency {fs / 2} Hz"
            )


def lowpass_sos(cutoff_hz: float, fs: float, order: int) -> np.ndarray:
    """Digital Butterworth low-pass filter as second-order sections.

    The analogue prototype is mapped by the bilinear transform with the cut-off pre-warped
    (scipy's ``butter``), so the -3 dB point is exact and other frequencies are warped by
    ``f_a = fs/π tan(π f / fs)``.

    References
    ----------
    S. Butterworth, "On the theory of filter amplifiers", Wireless Engineer 7 (1930) 536-541.
    """
    _check_rate(fs, cutoff_hz)
    return _sps().butter(order, cutoff_hz, btype="lowpass", fs=fs, output="sos")


def bandpass_sos(low_hz: float, high_hz: float, fs: float, order: int) -> np.ndarray:
    """Digital Butterworth band-pass filter (order per edge) as second-order sections."""
    _check_rate(fs, low_hz, high_hz)
    if not low_hz < high_hz:
        raise ValueError(f"band-pass edges must rise, got {low_hz} Hz to {high_hz} Hz")
    return _sps().butter(order, [low_hz, high_hz], btype="bandpass", fs=fs, output="sos")


def butterworth_magnitude(
    f: np.ndarray, order: int, low_hz: float | None = None, high_hz: float | None = None
) -> np.ndarray:
    """Analytic magnitude of an analogue Butterworth low-, high- or band-pass filter.

    Low-pass ``|H| = 1/√(1 + (f/f_c)^{2n})``; the band-pass is the low-pass prototype under
    ``s → (s² + ω₀²)/(s B)`` with ``ω₀² = ω_l ω_h`` and ``B = ω_h − ω_l``.

    References
    ----------
    A. V. Oppenheim, R. W. Schafer, *Discrete-Time Signal Processing*, 3rd ed., §7.1-7.2.
    """
    f = np.asarray(f, dtype=float)
    if low_hz is None and high_hz is not None:
        x = f / high_hz
    elif low_hz is not None and high_hz is None:
        x = low_hz / np.maximum(f, np.finfo(float).tiny)
    elif low_hz is not None and high_hz is not None:
        w0sq = low_hz * high_hz
        x = np.abs(f**2 - w0sq) / (np.maximum(f, np.finfo(float).tiny) * (high_hz - low_hz))
    else:
        raise ValueError("give low_hz, high_hz or both")
    return 1.0 / np.sqrt(1.0 + x ** (2 * order))


def apply_sos(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Filter a signal causally (as a measuring chain does), starting from rest."""
    return _sps().sosfilt(sos, np.asarray(x, dtype=float))


def analog_magnitude(b: np.ndarray, a: np.ndarray, f: np.ndarray) -> np.ndarray:
    """|H(j2πf)| of an analogue transfer function given by polynomial coefficients in s."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    return np.abs(np.polyval(b, s) / np.polyval(a, s))


def en12299_analog(params: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Analogue EN 12299 / ISO 2631 frequency weighting (Wb, Wd, Wc, Wp) as (b, a) in s.

    ``H = H_h · H_l · H_t · H_s`` with band limiting high-pass ``H_h = s²/(s² + ω₁s/Q₁ + ω₁²)``,
    low-pass ``H_l = ω₂²/(s² + ω₂s/Q₁ + ω₂²)``, acceleration-velocity transition
    ``H_t = (ω₄²/ω₃ s + ω₄²)/(s² + ω₄s/Q₄ + ω₄²)`` and upward step
    ``H_s = K (s²/ω₅² + s/(Q₅ω₅) + 1)/(s²/ω₆² + s/(Q₆ω₆) + 1)``; ω = 2πf.

    Parameters
    ----------
    params
        ``f1, f2, q1, f3, f4, q4`` and, for the upward step, ``f5, q5, f6, q6``; ``k`` (gain).
        ``f1 = 0`` drops the high-pass (Wp).

    References
    ----------
    EN 12299:2009, Annex A (weighting filters); ISO 2631-1:1997, Annex A, Table A.2.
    """
    w = {key: 2 * np.pi * params[key] for key in ("f1", "f2", "f3", "f4") if key in params}
    q1 = params["q1"]
    q4 = params["q4"]
    b = np.array([1.0])
    a = np.array([1.0])
    if params["f1"] > 0:
        b = np.polymul(b, [1.0, 0.0, 0.0])
        a = np.polymul(a, [1.0, w["f1"] / q1, w["f1"] ** 2])
    b = np.polymul(b, [w["f2"] ** 2])
    a = np.polymul(a, [1.0, w["f2"] / q1, w["f2"] ** 2])
    b = np.polymul(b, [w["f4"] ** 2 / w["f3"], w["f4"] ** 2])
    a = np.polymul(a, [1.0, w["f4"] / q4, w["f4"] ** 2])
    if "f5" in params:
        w5 = 2 * np.pi * params["f5"]
        w6 = 2 * np.pi * params["f6"]
        b = np.polymul(b, [1.0 / w5**2, 1.0 / (params["q5"] * w5), 1.0])
        a = np.polymul(a, [1.0 / w6**2, 1.0 / (params["q6"] * w6), 1.0])
    b = params.get("k", 1.0) * b
    return b, a


def en12299_sos(params: Mapping[str, float], fs: float) -> np.ndarray:
    """Digital EN 12299 weighting: :func:`en12299_analog` through the bilinear transform.

    No pre-warping: at the sampling rates of a TBI run (≥ 500 Hz) the warping at the
    comfort band (≤ 20 Hz) is far below 1 %.

    References
    ----------
    EN 12299:2009, Annex A; scipy.signal.bilinear (Tustin's method).
    """
    _check_rate(fs, params["f2"])
    b, a = en12299_analog(params)
    sps = _sps()
    bz, az = sps.bilinear(b, a, fs=fs)
    return sps.tf2sos(bz, az)


# --------------------------------------------------------------------------- windows and statistics


def trim_nan_tail(x: np.ndarray) -> np.ndarray:
    """The signal up to its last finite sample (results are NaN-padded after a run ends)."""
    x = np.asarray(x, dtype=float)
    finite = np.flatnonzero(np.isfinite(x))
    if finite.size == 0:
        return x[:0]
    x = x[: finite[-1] + 1]
    if not np.all(np.isfinite(x)):
        raise ValueError("signal has NaN samples inside its record, not only after its end")
    return x


def window_samples(length_m: float, speed_ms: float, time_step: float) -> int:
    """Number of samples that cover ``length_m`` of track at ``speed_ms`` (at least 1)."""
    if not (speed_ms > 0 and time_step > 0 and length_m > 0):
        raise ValueError(
            f"window needs positive length, speed and time step, got {length_m} m, "
            f"{speed_ms} m/s, {time_step} s"
        )
    return max(1, int(round(length_m / (speed_ms * time_step))))


def sliding_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Mean over every run of ``n`` consecutive samples (only full windows: length − n + 1).

    References
    ----------
    EN 14363:2016, §7.5 (sliding mean over 2 m of track for (ΣY)₂ₘ and (Y/Q)₂ₘ).
    """
    x = np.asarray(x, dtype=float)
    if n < 1:
        raise ValueError(f"window must hold at least one sample, got {n}")
    if x.size < n:
        return x[:0]
    c = np.concatenate(([0.0], np.cumsum(x)))
    return (c[n:] - c[:-n]) / n


def sliding_rms(x: np.ndarray, n: int) -> np.ndarray:
    """Root mean square over every run of ``n`` consecutive samples (full windows only)."""
    return np.sqrt(np.maximum(sliding_mean(np.asarray(x, dtype=float) ** 2, n), 0.0))


def resample_every(x: np.ndarray, step: int) -> np.ndarray:
    """Every ``step``-th sample, from the first (a sliding mean evaluated every 0.5 m, say)."""
    if step < 1:
        raise ValueError(f"resampling step must be at least one sample, got {step}")
    return np.asarray(x)[::step]


def window_peaks(x: np.ndarray, n: int) -> np.ndarray:
    """Absolute peak of each consecutive, non-overlapping window of ``n`` samples (full only)."""
    x = np.asarray(x, dtype=float)
    m = x.size // n
    if n < 1 or m == 0:
        return x[:0]
    return np.max(np.abs(x[: m * n].reshape(m, n)), axis=1)


def two_sided_percentile(x: np.ndarray, q: float) -> float:
    """Larger magnitude of the ``q`` and ``100 − q`` percentiles (linear interpolation).

    A code's 99.85 % value of a signed signal is read with its 0.15 % twin; for a signal
    that does not change sign the lower one never governs.

    References
    ----------
    EN 14363:2016, §7.5.3 (percentiles 0.15 % / 99.85 %); UIC 518:2009, §5.
    """
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan")
    if not 50.0 <= q <= 100.0:
        raise ValueError(f"percentile must lie between 50 and 100, got {q}")
    hi, lo = np.percentile(x, [q, 100.0 - q])
    return float(max(abs(hi), abs(lo)))


def mean_plus_k_sigma(x: np.ndarray, k: float) -> float:
    """``mean + k·σ`` (population σ) of a sample, e.g. of window peaks."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan")
    return float(np.mean(x) + k * np.std(x))


# --------------------------------------------------------------------------- Sperling


def sperling_weighting(f: np.ndarray, segments: Sequence[Mapping[str, float]]) -> np.ndarray:
    """Sperling frequency correction F(f) from piecewise power laws ``a·f^p``.

    Each segment is ``{f_min, f_max, a, p}``: F = a f^p for f_min ≤ f < f_max. Outside every
    segment F = 0 (the codes define F from 0.5 Hz up; lower bins carry no comfort weight).

    References
    ----------
    GB/T 5599-2019, Annex E (F(f) for vertical and lateral vibration).
    """
    f = np.asarray(f, dtype=float)
    out = np.zeros_like(f)
    for seg in segments:
        inside = (f >= seg["f_min"]) & (f < seg["f_max"])
        out[inside] = seg["a"] * f[inside] ** seg["p"]
    return out


def sperling_index(
    acc: np.ndarray,
    fs: float,
    segments: Sequence[Mapping[str, float]],
    constant: float,
    window_s: float,
) -> np.ndarray:
    """Sperling ride index of each consecutive full window of an acceleration signal [m/s²].

    Per window, the amplitude spectrum ``A_i`` (one-sided FFT, rectangular window) gives
    ``W_i = c·[(A_i³/f_i)·F(f_i)]^{1/10}`` and ``W = (Σ W_i¹⁰)^{1/10}``.

    Parameters
    ----------
    acc
        car-body acceleration history [m/s²] (trailing NaN already trimmed).
    fs
        sampling rate [Hz].
    segments
        F(f) as for :func:`sperling_weighting`.
    constant
        c for A in m/s² (3.57 in GB/T 5599-2019).
    window_s
        window length [s] (5 s in GB/T 5599-2019).

    Returns
    -------
    numpy.ndarray
        W of each full window, in order; empty when the record is shorter than one window.

    References
    ----------
    GB/T 5599-2019, Annex E; E. Sperling, H. Betzhold, "Beitrag zur Beurteilung des
    Fahrkomforts in Schienenfahrzeugen", Glasers Annalen 80 (1956) 314-320.
    """
    acc = np.asarray(acc, dtype=float)
    n = int(round(window_s * fs))
    if n < 2:
        raise ValueError(f"Sperling window of {window_s} s holds fewer than 2 samples at {fs} Hz")
    m = acc.size // n
    if m == 0:
        return np.empty(0)
    frames = acc[: m * n].reshape(m, n)
    spec = np.fft.rfft(frames, axis=1)
    f = np.fft.rfftfreq(n, d=1.0 / fs)
    amp = 2.0 * np.abs(spec) / n
    amp[:, 0] = 0.0  # the mean is no vibration
    if n % 2 == 0:
        amp[:, -1] /= 2.0  # Nyquist bin is not doubled
    weight = np.zeros_like(f)
    weight[1:] = sperling_weighting(f[1:], segments) / f[1:]
    return constant * np.sum(amp**3 * weight, axis=1) ** 0.1


# --------------------------------------------------------------------------- EN 12299 comfort


def comfort_nmv(
    weighted: Mapping[str, np.ndarray],
    fs: float,
    rms_window_s: float,
    percentile: float,
    factor: float,
) -> float:
    """Mean comfort, standard method: ``N_MV = factor·√(Σ_axis (a_P95)²)``.

    ``a_P95`` is the ``percentile`` of the consecutive ``rms_window_s`` r.m.s. values of the
    already weighted acceleration of each axis (Wd for x and y, Wb for z).

    References
    ----------
    EN 12299:2009, §6.2 (mean comfort N_MV, 5 s r.m.s., 95th percentile, factor 6).
    """
    n = int(round(rms_window_s * fs))
    total = 0.0
    for axis, a in weighted.items():
        a = np.asarray(a, dtype=float)
        m = a.size // n
        if m == 0:
            raise ValueError(
                f"axis {axis}: record of {a.size / fs:.2f} s is shorter than one "
                f"{rms_window_s} s window"
            )
        rms = np.sqrt(np.mean(a[: m * n].reshape(m, n) ** 2, axis=1))
        total += float(np.percentile(rms, percentile)) ** 2
    return factor * np.sqrt(total)
