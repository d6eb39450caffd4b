"""Response quantities from histories: filters, sliding means, percentiles, Sperling, EN 12299.

Pure functions on 1-D numpy signals sampled at a uniform rate. They take every number a code
fixes (cut-off frequencies, window lengths, weighting factors) as an argument: the numbers
live in the code files under ``codes/`` with their clauses, and ``tbi_taichi.checks`` passes
them in. SI units throughout (m/s², N, s, m, Hz).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import lru_cache

import numpy as np

__all__ = [
    "lowpass_sos",
    "bandpass_sos",
    "apply_sos",
    "zero_phase_edges",
    "zero_phase_lowpass_sos",
    "zero_phase_bandpass_sos",
    "apply_sos_zero_phase",
    "butterworth_magnitude",
    "zero_phase_butterworth_magnitude",
    "window_samples",
    "sliding_mean",
    "sliding_rms",
    "resample_every",
    "window_peaks",
    "two_sided_percentile",
    "mean_plus_k_sigma",
    "sperling_weighting",
    "sperling_index",
    "sperling_of_record",
    "sperling_of_records",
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


def zero_phase_butterworth_magnitude(
    f: np.ndarray, order: int, low_hz: float | None = None, high_hz: float | None = None
) -> np.ndarray:
    """Analytic magnitude of the forward-backward Butterworth of :func:`zero_phase_edges`:
    ``1/(1 + (√2 − 1) x^{2n})`` with ``x`` the prototype variable of the prescribed edges
    (as in :func:`butterworth_magnitude`), so that it is 1/√2 at each prescribed edge."""
    h = butterworth_magnitude(f, order, low_hz, high_hz)
    x2n = 1.0 / h**2 - 1.0
    return 1.0 / (1.0 + _TWO_PASS * x2n)


def apply_sos(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Filter a signal causally (as a measuring chain does), starting from rest."""
    return _sps().sosfilt(sos, np.asarray(x, dtype=float))


# A forward-backward pass squares the magnitude of the filter it runs twice: an order-n
# Butterworth at f_c would give |H|² = 1/2 (-6 dB) there and a steeper skirt. The single pass
# is therefore designed on wider edges so that the two passes together are -3 dB at the
# prescribed cut-off, as the code's "20 Hz low-pass" means (Winter's cut-off correction for
# multi-pass Butterworth filters): |H_1|² = 1/(1 + (x/c)^{2n}), c = (√2 − 1)^{1/(2n)}.
_TWO_PASS = np.sqrt(2.0) - 1.0


def _warp(f: float, fs: float) -> float:
    """Analogue frequency of the bilinear transform's prototype for digital f."""
    return fs / np.pi * np.tan(np.pi * f / fs)


def _unwarp(fa: float, fs: float) -> float:
    return fs / np.pi * np.arctan(np.pi * fa / fs)


def zero_phase_edges(order: int, low_hz: float | None = None, high_hz: float | None = None,
                     fs: float | None = None) -> tuple[float | None, float | None]:
    """Edges of the single pass whose forward-backward run is -3 dB at ``low_hz``/``high_hz``.

    In the analogue prototype (digital edges pre-warped where ``fs`` is given) the low-pass
    edge moves up by ``1/c``, the high-pass edge down by ``c``, and a band-pass keeps its
    centre ``√(f_l f_h)`` while its bandwidth grows by ``1/c``, with ``c = (√2 − 1)^{1/(2n)}``.

    References
    ----------
    D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley 2009,
    §3.4.4.3 (cut-off correction of a filter run forward and backward).
    """
    c = _TWO_PASS ** (1.0 / (2 * order))
    warp = (lambda f: _warp(f, fs)) if fs else (lambda f: f)
    unwarp = (lambda f: _unwarp(f, fs)) if fs else (lambda f: f)
    if low_hz is not None and high_hz is not None:
        fl, fh = warp(low_hz), warp(high_hz)
        band = (fh - fl) / c
        fl2 = (-band + np.sqrt(band**2 + 4 * fl * fh)) / 2
        return unwarp(fl2), unwarp(fl2 + band)
    if high_hz is not None:
        return None, unwarp(warp(high_hz) / c)
    if low_hz is not None:
        return unwarp(warp(low_hz) * c), None
    raise ValueError("give low_hz, high_hz or both")


def zero_phase_lowpass_sos(cutoff_hz: float, fs: float, order: int) -> np.ndarray:
    """Single pass of a zero-phase Butterworth low-pass: run with :func:`apply_sos_zero_phase`,
    the two passes give ``1/(1 + (√2 − 1)(f/f_c)^{2n})``, -3 dB at ``cutoff_hz``."""
    _check_rate(fs, cutoff_hz)
    _, edge = zero_phase_edges(order, high_hz=cutoff_hz, fs=fs)
    return lowpass_sos(edge, fs, order)


def zero_phase_bandpass_sos(low_hz: float, high_hz: float, fs: float, order: int) -> np.ndarray:
    """Single pass of a zero-phase Butterworth band-pass (order per edge), -3 dB at both
    prescribed edges after the forward and backward passes."""
    _check_rate(fs, low_hz, high_hz)
    if not low_hz < high_hz:
        raise ValueError(f"band-pass edges must rise, got {low_hz} Hz to {high_hz} Hz")
    lo, hi = zero_phase_edges(order, low_hz, high_hz, fs)
    return bandpass_sos(lo, hi, fs, order)


def apply_sos_zero_phase(sos: np.ndarray, x: np.ndarray, blocks_dc: bool = False) -> np.ndarray:
    """Filter forward and backward (``scipy.signal.sosfiltfilt``): no phase shift, so a peak
    stays where it was, as in the offline evaluation of a measured or computed record.

    The record is extended at both ends over six time constants of the filter's slowest pole,
    so that the start-up transient of each pass has died out before it reaches the record
    (scipy's default pad, 3·(2·sections + 1) samples, is far shorter than a 20 Hz low-pass's
    memory at 1 kHz), and over the whole record where the record is shorter. A low-pass
    extends it by odd reflection (value and slope continue; the level it doubles passes at
    unit gain). A filter that blocks the mean (``blocks_dc``: band- or high-pass) extends it
    by even reflection instead: odd reflection about an end value away from the local mean
    is a step in that mean, and the high-pass edge (0.4 Hz) would answer it with a transient
    larger than the record's own peaks (seen on the bundled example's car-body records).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1] if x.ndim else x.size
    if n < 2:
        return x.copy()
    sos = np.atleast_2d(sos)
    radius = max(float(np.max(np.abs(np.roots(section[3:])), initial=0.0)) for section in sos)
    memory = 6.0 / -np.log(radius) if 0.0 < radius < 1.0 else 0.0
    padlen = min(max(3 * (2 * sos.shape[0] + 1), int(np.ceil(memory))), n - 1)
    # rows of a 2-D x (records of one length) are filtered each as alone, in one call
    return _sps().sosfiltfilt(sos, x, padtype="even" if blocks_dc else "odd", padlen=padlen, axis=-1)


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
    # only NaN is padding: an infinite sample is a value (Q/P of a wheel without load)
    present = np.flatnonzero(~np.isnan(x))
    if present.size == 0:
        return x[:0]
    x = x[: present[-1] + 1]
    if np.isnan(x).any():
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

    def window_sums(v: np.ndarray) -> np.ndarray:
        c = np.concatenate(([0.0], np.cumsum(v)))
        return c[n:] - c[:-n]

    # A running sum cannot carry ±inf (inf − inf = NaN in every later window): the finite part
    # is summed and a window holding an infinite sample takes its sign (Q/P of a lifted wheel).
    if np.isfinite(x).all():
        return window_sums(x) / n
    out = window_sums(np.where(np.isinf(x), 0.0, x)) / n
    up = window_sums((x == np.inf).astype(float)) > 0
    down = window_sums((x == -np.inf).astype(float)) > 0
    out[up] = np.inf
    out[down] = -np.inf
    out[up & down] = np.nan
    return out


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
    xs = np.sort(x)
    hi, lo = _linear_percentile(xs, q), _linear_percentile(xs, 100.0 - q)
    return float(max(abs(hi), abs(lo)))


def _linear_percentile(xs: np.ndarray, q: float) -> float:
    """numpy's default ("linear", Hyndman & Fan type 7) percentile of sorted ``xs``, written
    out so that an infinite sample next to the percentile gives ±inf, not inf − inf = NaN."""
    pos = q / 100.0 * (xs.size - 1)
    lo = int(np.floor(pos))
    hi = min(lo + 1, xs.size - 1)
    t = pos - lo
    a, b = xs[lo], xs[hi]
    if t == 0.0 or a == b:
        return float(a)
    return float(a + (b - a) * t)


def mean_plus_k_sigma(x: np.ndarray, k: float) -> float:
    """``mean + k·σ`` (population σ) of a sample, e.g. of window peaks."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan")
    if np.isposinf(x).any():  # a peak without bound (Q/P of a lifted wheel) stays one
        return float("inf")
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


def sperling_of_record(acc: np.ndarray, fs: float, definition: Mapping, part: slice | None = None) -> np.ndarray:
    """W of each full window of a car-body record as a code's Sperling definition asks: the
    record band-limited first where the definition gives ``bandpass_hz`` (with its
    ``filter_order`` and ``phase``), then :func:`sperling_index` over ``part`` of it (the
    windows' span, e.g. the car's passage; default the whole record).

    The band-pass acts on the whole record, before it is cut into windows, so that no window
    starts a filter from rest.
    """
    acc = _sperling_band_limited(np.asarray(acc, dtype=float), fs, definition)
    if part is not None:
        acc = acc[part]
    return sperling_index(acc, fs, definition["segments"], definition["constant"], definition["window_s"])


def sperling_of_records(records: Sequence[np.ndarray], fs: float, definition: Mapping,
                        parts: Sequence[slice | None]) -> list[np.ndarray]:
    """:func:`sperling_of_record` of each record with its ``part``, the same values: the records
    of one length (the cars of one crossing) are band-limited in one call of the filter, row
    by row as each alone, rather than in a call each (a run has one record per car and
    instance, 1312 at 41 speeds)."""
    records = [np.asarray(r, dtype=float) for r in records]
    out: list[np.ndarray] = [np.empty(0)] * len(records)
    by_length: dict[int, list[int]] = {}
    for k, r in enumerate(records):
        by_length.setdefault(r.size, []).append(k)
    for group in by_length.values():
        rows = _sperling_band_limited(np.stack([records[k] for k in group]), fs, definition)
        for k, row in zip(group, rows, strict=True):
            part = parts[k]
            out[k] = sperling_index(row if part is None else row[part], fs, definition["segments"],
                                    definition["constant"], definition["window_s"])
    return out


def _sperling_band_limited(acc: np.ndarray, fs: float, definition: Mapping) -> np.ndarray:
    """A record (or records of one length, over the last axis) band-limited as a Sperling
    definition asks, where it gives ``bandpass_hz``."""
    band = definition.get("bandpass_hz")
    if band is None or not acc.shape[-1]:
        return acc
    low, high = band
    sos = _sperling_band(float(low), float(high), float(fs), int(definition["filter_order"]), definition["phase"])
    if definition["phase"] == "zero":
        return apply_sos_zero_phase(sos, acc, blocks_dc=True)
    return apply_sos(sos, acc)


@lru_cache(maxsize=32)
def _sperling_band(low_hz: float, high_hz: float, fs: float, order: int, phase: str) -> np.ndarray:
    """The band-pass of a Sperling definition, designed once per edges, rate, order and phase:
    a run asks for it for every car of every instance (1312 times at 41 speeds, about 1 ms a
    design). Every caller shares the array: it is read, never written (scipy's filters take no
    read-only array, so it is not marked so)."""
    if phase == "zero":
        return zero_phase_bandpass_sos(low_hz, high_hz, fs, order)
    return bandpass_sos(low_hz, high_hz, fs, order)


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
