"""The processing of the code files (issue 13, item 3) against independent references.

References: Butterworth magnitude |H| = 1/sqrt(1 + x^(2n)) (Oppenheim & Schafer, 3rd ed.,
§7.1-7.2); a forward-backward run squares it, and the single pass is designed on edges that
put the two passes at -3 dB on the prescribed edges: |H|² = 1/(1 + (√2 − 1) x^(2n)) (Winter,
Biomechanics and Motor Control of Human Movement, 4th ed., §3.4.4.3); the bilinear transform
maps digital f onto f_a = fs/pi tan(pi f/fs). The sliding mean of a step over a window of
n samples is a ramp of n samples (EN 14363 2 m sliding mean: a ramp 2 m long at the run's
speed). Sperling single harmonic W = 3.57 [(A³/f) F(f)]^(1/10) (GB/T 5599-2019 Annex E).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr
from scipy import signal as sps
from tbi_taichi.checks import clause_instance_values, evaluate, load_code
from tbi_taichi.checks.quantities import QUANTITIES, Context

from tbi_taichi import responses as rs
from tbi_taichi.runner import history_plan

FS = 1000.0  # Hz: the bundled example's 0.001 s time step
ROOT2M1 = math.sqrt(2.0) - 1.0


def _warped(f, fs=FS):
    return fs / np.pi * np.tan(np.pi * np.asarray(f, float) / fs)


def _two_pass_gain(sos, f, fs=FS):
    _, h = sps.sosfreqz(sos, worN=np.asarray(f, float), fs=fs)
    return np.abs(h) ** 2


# Only rounding is left between the design and the closed form (observed < 1e-10): 1e-6.
@pytest.mark.parametrize("order", [2, 4])
def test_zero_phase_lowpass_is_minus_3_db_at_the_cut_off(order):
    fc = 20.0
    f = np.array([2.0, 10.0, 20.0, 25.0, 40.0, 80.0])
    got = _two_pass_gain(rs.zero_phase_lowpass_sos(fc, FS, order), f)
    closed = 1.0 / (1.0 + ROOT2M1 * (_warped(f) / _warped(fc)) ** (2 * order))
    np.testing.assert_allclose(got, closed, rtol=1e-6)
    np.testing.assert_allclose(rs.zero_phase_butterworth_magnitude(_warped(f), order, high_hz=_warped(fc)), closed,
                               rtol=1e-12)
    assert got[2] == pytest.approx(1 / math.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("low, high", [(0.4, 10.0), (0.4, 40.0)])
def test_zero_phase_bandpass_is_minus_3_db_at_both_edges(low, high):
    order = 4
    f = np.array([0.1, low, 1.0, 5.0, high, 2 * high, 100.0])
    got = _two_pass_gain(rs.zero_phase_bandpass_sos(low, high, FS, order), f)
    wl, wh, fa = _warped(low), _warped(high), _warped(f)
    x = np.abs(fa**2 - wl * wh) / (fa * (wh - wl))  # low-pass prototype variable
    closed = 1.0 / (1.0 + ROOT2M1 * x ** (2 * order))
    np.testing.assert_allclose(got, closed, rtol=1e-6)
    np.testing.assert_allclose(got[[1, 4]], 1 / math.sqrt(2), rtol=1e-6)


def test_zero_phase_filter_keeps_a_tone_in_place():
    # A 10 Hz tone through the 20 Hz zero-phase low-pass keeps its phase (peak at the same
    # sample) and takes the two-pass gain; the causal filter of the same order lags it.
    t = np.arange(int(4 * FS)) / FS
    x = np.sin(2 * np.pi * 10.0 * t)
    y = rs.apply_sos_zero_phase(rs.zero_phase_lowpass_sos(20.0, FS, 4), x)
    mid = slice(1000, 3000)  # away from the record's ends
    gain = 1.0 / (1.0 + ROOT2M1 * (_warped(10.0) / _warped(20.0)) ** 8)
    assert np.max(np.abs(y[mid])) == pytest.approx(gain, rel=1e-3)
    lag = np.argmax(np.correlate(y[mid], x[mid], mode="full")) - (mid.stop - mid.start - 1)
    assert lag == 0
    causal = rs.apply_sos(rs.lowpass_sos(20.0, FS, 4), x)
    assert np.argmax(np.correlate(causal[mid], x[mid], mode="full")) - (mid.stop - mid.start - 1) > 5


def test_sliding_mean_of_a_step_is_a_ramp_two_metres_long():
    # Y/Q steps from 0.2 to 0.6 at x = 50 m; at 300 km/h and dt = 1 ms the 2 m sliding mean
    # climbs over n = round(2 / (83.33 · 0.001)) = 24 samples, i.e. 2.0 m of track (± one
    # sample, 0.083 m).
    v, dt = 300 / 3.6, 1e-3
    x = np.arange(int(100 / (v * dt))) * v * dt
    yq = np.where(x < 50.0, 0.2, 0.6)
    n = rs.window_samples(2.0, v, dt)
    assert n == 24
    m = rs.sliding_mean(yq, n)
    rising = np.flatnonzero((m > 0.2 + 1e-12) & (m < 0.6 - 1e-12))
    assert (rising.size + 1) * v * dt == pytest.approx(2.0, abs=v * dt)
    # hand computation: k samples of the window on the high side give 0.2 + 0.4 k/n
    first = rising[0]
    np.testing.assert_allclose(m[first:first + n - 1], 0.2 + 0.4 * np.arange(1, n) / n, rtol=1e-12)


def test_sliding_mean_keeps_an_infinite_quotient():
    m = rs.sliding_mean(np.array([0.1, 0.2, np.inf, 0.2, 0.1, 0.1]), 2)
    assert list(np.isinf(m)) == [False, True, True, False, False]
    assert m[-1] == pytest.approx(0.1)
    assert rs.two_sided_percentile(np.r_[np.ones(100), np.full(3, np.inf)], 99.85) == math.inf


# ----------------------------------------------------------------- a clause on known signals

P0 = 70e3  # N, static wheel load
SPEED = 300.0  # km/h


def _wheel_results(duration=6.0, dt=1.0 / FS):
    """One speed, two wheelsets: Y = P0 (0.4 + 0.3 sin 2π·1 Hz t), Q = P0 (1 + 0.5 sin 2π·80 Hz t).

    The 20 Hz low-pass takes the 80 Hz part out of Q; the 2 m sliding mean (0.024 s) barely
    touches the 1 Hz Y. Raw Y/Q reaches 0.7/0.5 = 1.4, EN 14363's (Y/Q)2m ≈ 0.7.
    """
    t = np.arange(int(duration / dt)) * dt
    y = P0 * (0.4 + 0.3 * np.sin(2 * np.pi * 1.0 * t))
    # the 80 Hz part fades in and out over 0.5 s, as a run fades its irregularity in on the
    # approach: the odd reflection at the record's ends is then free of a curvature jump
    # that the low-pass would pass as an end transient
    fade = np.clip(np.minimum(t, t[-1] - t) / 0.5, 0.0, 1.0)
    q = P0 * (1.0 + 0.5 * fade * np.sin(2 * np.pi * 80.0 * t))
    shape = (1, 1, 2, 2, t.size)
    wy = np.broadcast_to(y, shape).copy()
    wz = np.broadcast_to(q, shape).copy()
    dims = ("speed", "sample", "wheelset", "wheel", "time")
    ds = xr.Dataset(
        {
            "wheel_force_y": (dims, wy),
            "wheel_force_z": (dims, wz),
            "wheel_force_z_max": (("speed", "sample"), wz.max(axis=(2, 3, 4))),
            "derailment_coefficient_max": (("speed", "sample"), (np.abs(wy) / wz).max(axis=(2, 3, 4))),
            "wheel_unloading_rate_max": (("speed", "sample"), ((P0 - wz) / P0).max(axis=(2, 3, 4))),
            "wheelset_lateral_force_max": (("speed", "sample"), np.abs(wy.sum(axis=3)).max(axis=(2, 3))),
            "static_wheel_load": (("wheelset",), np.full(2, P0)),
        },
        coords={"speed": ("speed", [SPEED], {"units": "km/h"}), "sample": [0], "wheelset": [1, 2],
                "wheel": ["left", "right"], "time": t},
        attrs={"time_step": dt, "vehicle_model": "3d", "max_frequency_hz": 30.0, "span_lengths_m": [32.0]},
    )
    return ds


INPUTS = {"curve_radius_m": math.inf, "vehicle_class": "passenger", "design_speed_kmh": 350.0,
          "track": "ballastless", "sperling_grade": "excellent", "comfort_target": "comfortable"}


def _quantity(ds, code_id, check_id):
    code = load_code(code_id)
    check = next(c for c in code.checks if c.id == check_id)
    return QUANTITIES[check.quantity](ds, check, Context(code, INPUTS), INPUTS.__getitem__)


def _expected_yq():
    # 99.85 % value of 0.4 + 0.3 g sin over whole periods: the quantile of a sine is
    # sin(π (q − 1/2)); g = sinc of the 2 m window (24 samples at 1 kHz) at 1 Hz
    n = rs.window_samples(2.0, SPEED / 3.6, 1.0 / FS)
    g = np.sinc(1.0 * n / FS)
    return 0.4 + 0.3 * g * math.sin(math.pi * (0.9985 - 0.5))


def test_en14363_derailment_quotient_on_known_signals():
    # 0.2 % covers the ends of the record (the sliding mean has no partial windows; the
    # filter's ends are odd-reflected) and the sampling of the sine's crest.
    q = _quantity(_wheel_results(), "EN14363", "derailment-quotient")
    np.testing.assert_allclose(q.values.values, _expected_yq(), rtol=2e-3)
    assert "zero-phase" in q.notes[0] and "2 m sliding mean" in q.notes[0]


def test_en14363_track_shift_force_and_wheel_force_on_known_signals():
    ds = _wheel_results()
    sy = _quantity(ds, "EN14363", "track-shift-force")
    np.testing.assert_allclose(sy.values.values, 2 * P0 * _expected_yq(), rtol=2e-3)
    qz = _quantity(ds, "EN14363", "vertical-wheel-force")
    # the 80 Hz part passes the zero-phase 20 Hz low-pass with |H|² ≈ 3e-5: Q → P0
    np.testing.assert_allclose(qz.values.values, P0, rtol=1e-3)


def test_clauses_without_processing_read_the_maximum_unchanged():
    ds = _wheel_results()
    by = {(v.code, v.check_id): v for v in evaluate(ds, ["TB10621-2014"], inputs=INPUTS)}
    for check_id, name in (("derailment-coefficient", "derailment_coefficient_max"),
                           ("wheel-unloading-rate", "wheel_unloading_rate_max")):
        check = next(c for c in load_code("TB10621-2014").checks if c.id == check_id)
        assert check.processing.lowpass_hz is None and check.processing.sliding_mean_m is None
        assert by[("TB10621-2014", check_id)].value == pytest.approx(float(ds[name].max()), rel=1e-12)


def test_monte_carlo_clause_values_go_through_the_same_processing():
    values = clause_instance_values(_wheel_results(), ["EN14363"], INPUTS)
    i = list(values["clause_check"].values).index("derailment-quotient")
    np.testing.assert_allclose(values["clause_value"].isel(clause=i).values.ravel(), _expected_yq(), rtol=2e-3)


# ----------------------------------------------------------------- Sperling band of GB/T 5599


def test_gbt5599_sperling_ignores_content_above_its_40_hz_band():
    # A 2 Hz vertical tone of 0.3 m/s² plus a 60 Hz tone of 1 m/s² (wheelset-borne): the
    # definition's 0.4-40 Hz band and F = 0 above 40 Hz leave W of the 2 Hz tone alone.
    code = load_code("GBT5599-2019")
    d = code.definitions["sperling_vertical"]
    t = np.arange(int(10 * FS) + 1) / FS  # both tones end on a zero: no end transient
    acc = 0.3 * np.sin(2 * np.pi * 2.0 * t) + 1.0 * np.sin(2 * np.pi * 60.0 * t)
    w = rs.sperling_of_record(acc, FS, d)
    closed = 3.57 * (0.3**3 / 2.0 * 0.325 * 2.0**2) ** 0.1
    # 1 %: the band-pass passes 2 Hz with |H|² > 0.9999; window ends of the 5 s frames
    np.testing.assert_allclose(w, closed, rtol=0.01)
    unbanded = rs.sperling_index(acc, FS, [dict(s, f_max=math.inf) if s["f_min"] == 20.0 else s
                                          for s in d["segments"]], d["constant"], d["window_s"])
    # what the 60 Hz tone added before: W_60 = 3.57 (1³/60 · 1)^(1/10), summed to the tenth power
    with_60 = (closed**10 + (3.57 * (1.0 / 60.0) ** 0.1) ** 10) ** 0.1
    np.testing.assert_allclose(unbanded, with_60, rtol=0.01)


# ----------------------------------------------------------------- histories kept


def _plan(codes, cars=(1,), wheelsets=(1,)):
    cfg = SimpleNamespace(
        analysis=SimpleNamespace(codes=list(codes), vehicle_model="3d"),
        outputs=SimpleNamespace(cars=list(cars), wheelsets=list(wheelsets), histories=False),
        assessment=SimpleNamespace(inputs=lambda: dict(INPUTS)),
    )
    models = SimpleNamespace(train=SimpleNamespace(n_cars=3, n_wheelsets=12))
    return history_plan(cfg, models)


def test_clauses_that_filter_wheel_forces_keep_every_wheelset():
    assert _plan(["EN14363"]).wheelsets == list(range(12))
    assert _plan(["GBT5599-2019"]).wheelsets == list(range(12))  # 2 m window peaks
    assert _plan(["EN1990-A2"]).wheelsets == [0]  # no wheel-force clause
    assert _plan(["EN14363"]).cars == [0, 1, 2]  # band-passed car-body accelerations


def test_vehicle_clauses_keep_every_car_and_wheelset_while_solving_for_the_passage_maxima():
    """A clause on a wheel or car-body quantity, processed or not, is judged over each
    vehicle's passage: every wheelset's (car's) history is solved for, the results keep those
    of [outputs] only where no clause reads the histories themselves."""
    from tbi_taichi.runner import results_plan

    tb = _plan(["TB10621-2014"])  # unprocessed Q/P, ΔP/P̄, H and car-body peaks
    # the wheel maxima over each wheelset's passage come from the solver (wheel_passage), so
    # only the wheelsets of [outputs] keep their histories
    assert (tb.keep, tb.wheelsets, tb.cars, tb.wheel_passage) == (True, [0], [0, 1, 2], True)
    en1990 = _plan(["EN1990-A2"])  # car-body b_v, no wheel clause
    assert (en1990.wheelsets, en1990.cars, en1990.wheel_passage) == ([0], [0, 1, 2], False)
    assert _plan(["GBT5599-2019"]).wheel_passage  # its window peaks: every wheelset's history too
    cfg = SimpleNamespace(analysis=SimpleNamespace(codes=["TB10621-2014"], vehicle_model="3d"),
                          outputs=SimpleNamespace(cars=[1], wheelsets=[1], histories=True),
                          irregularity=SimpleNamespace(samples=1), assessment=SimpleNamespace(inputs=lambda: dict(INPUTS)))
    kept = results_plan(cfg, tb)
    # the wheelsets of [outputs]; every car, whose band-passed Sperling histories are read
    assert (kept.cars, kept.wheelsets) == ([0, 1, 2], [0])
    cfg.analysis.codes = ["EN1990-A2"]
    assert results_plan(cfg, en1990).cars == [0]
    cfg.analysis.codes = ["GBT5599-2019"]  # its window peaks read every wheelset's history
    assert results_plan(cfg, _plan(["GBT5599-2019"])).wheelsets == list(range(12))


def test_sperling_of_records_is_sperling_of_each_record_bit_for_bit():
    # The run's path (assessment.sperling_per_car) band-limits the records of one length
    # together; each record's W must be the one-record path's to the last bit (the filter runs
    # row by row), for records of several lengths, with and without a part, and empty.
    d = load_code("GBT5599-2019").definitions["sperling_vertical"]
    rng = np.random.default_rng(5)
    records = [rng.standard_normal(n) for n in (6000, 6000, 4100, 6000, 0, 4100)]
    parts = [slice(500, 5500), None, slice(0, 2500), slice(1000, 6000), None, None]
    got = rs.sperling_of_records(records, FS, d, parts)
    for r, part, w in zip(records, parts, got, strict=True):
        want = rs.sperling_of_record(r, FS, d, part=part)
        assert w.shape == want.shape and w.tobytes() == want.tobytes()
    # designed once: the same array each time, the one zero_phase_bandpass_sos designs
    key = (*map(float, d["bandpass_hz"]), FS, int(d["filter_order"]), d["phase"])
    assert rs._sperling_band(*key) is rs._sperling_band(*key)
    np.testing.assert_array_equal(rs._sperling_band(*key), rs.zero_phase_bandpass_sos(*key[:2], FS, key[3]))
