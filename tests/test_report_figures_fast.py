"""The report's figures drawn fast but the same: min-max decimation of long histories keeps
every series' extremes and ends exactly, a figure drawn once on the Agg canvas gives the bytes
``savefig`` gives, and drawing in two processes gives the bytes of drawing in one."""

import io

import numpy as np
import pytest

from tbi_taichi.report import figures as F
from tbi_taichi.report.context import Figure, Series


def _history(n, seed=0, series=1, dt=1e-3):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    ss = []
    for k in range(series):
        # broadband noise with spikes: extremes anywhere, repeated values (ties) too
        y = np.round(np.cumsum(rng.normal(size=n)) * 0.1 + rng.normal(size=n), 2)
        y[rng.integers(0, n, 5)] = 40.0 + k  # a repeated global maximum
        ss.append(Series(f"wheel {k}", tuple(map(float, t)), tuple(map(float, y)), "line"))
    return Figure(id=f"history-test-{n}-{series}", kind="history", title="Deck acceleration, span 1 @ 0.50, 300 km/h",
                  caption="c", xlabel="time [s]", ylabel="acc [m/s²]", series=tuple(ss))


def _maxima():
    return Figure(id="maxima-test", kind="maxima", title="Deck acceleration against speed — limit NOT CONFIRMED",
                  caption="c", xlabel="speed [km/h]", ylabel="deck_acc_z [m/s²]",
                  series=(Series("deck acc", (200.0, 250.0, 300.0), (1.0, 2.5, 1.7), "line"),
                          Series("limit (unconfirmed)", (200.0, 250.0, 300.0), (3.5, 3.5, 3.5), "limit")),
                  unconfirmed=True)


def _exceedance():
    return Figure(id="exceedance-test", kind="exceedance", title="Deck acceleration: exceedance", caption="c",
                  xlabel="deck_acc_z [m/s²]", ylabel="exceedance probability",
                  series=(Series("3 samples at 300 km/h", (1.0, 1.2, 1.5), (0.75, 0.5, 0.25), "step"),
                          Series("limit", (3.5, 3.5), (0.0, 1.0), "limit")))


@pytest.mark.parametrize("n, columns", [(100_000, 2100), (50_001, 1000), (9_000, 1000), (4_001, 1000), (12, 2)])
def test_decimation_keeps_each_series_min_max_first_and_last_exactly(n, columns):
    s = _history(n).series[0]
    x, y = np.asarray(s.x), np.asarray(s.y)
    xd, yd = F.decimate_minmax(s.x, s.y, columns)
    assert yd.max() == y.max() and yd.min() == y.min()
    assert (xd[0], yd[0]) == (x[0], y[0]) and (xd[-1], yd[-1]) == (x[-1], y[-1])
    # points of the line, in their order
    idx = np.searchsorted(x, xd)
    assert np.all(np.diff(idx) > 0) and np.array_equal(x[idx], xd) and np.array_equal(y[idx], yd)
    # every column keeps its own extremes, entry and exit, and at most four points
    col = np.minimum(((x - x[0]) * (columns / (x[-1] - x[0]))).astype(int), columns - 1)
    cold = col[idx]
    for c in np.unique(col)[:: max(1, columns // 50)]:
        inside = y[col == c]
        kept = yd[cold == c]
        assert kept.max() == inside.max() and kept.min() == inside.min()
        assert kept[0] == inside[0] and kept[-1] == inside[-1]
        assert kept.size <= 4
    if n > 4 * columns:
        assert xd.size <= 4 * columns < n


def test_decimation_leaves_short_and_irregular_lines_as_they_are():
    x = np.arange(10.0)
    assert F.decimate_minmax(x, x**2, 3)[0].size == 10  # not more than four points a column
    xx = np.r_[np.arange(100.0), 50.0]  # not increasing
    assert F.decimate_minmax(xx, xx, 5)[0].size == xx.size
    yy = np.r_[np.arange(100.0), np.nan]
    assert F.decimate_minmax(np.arange(101.0), yy, 5)[0].size == 101


def test_only_long_single_histories_are_decimated_and_peaks_stay():
    long_one = _history(F.DECIMATE_FACTOR * F.DECIMATE_COLUMNS + 1)
    x, y = F._line_data(long_one, long_one.series[0])
    assert x.size < len(long_one.series[0].x)
    assert y.max() == max(long_one.series[0].y) and y.min() == min(long_one.series[0].y)
    short = _history(F.DECIMATE_FACTOR * F.DECIMATE_COLUMNS)
    assert len(F._line_data(short, short.series[0])[0]) == len(short.series[0].x)
    # a figure with a legend placed by loc="best" (which counts the points) is drawn in full
    two = _history(F.DECIMATE_FACTOR * F.DECIMATE_COLUMNS + 1, series=2)
    assert len(F._line_data(two, two.series[0])[0]) == len(two.series[0].x)


def _savefig_png(fig):
    """The figure as the report drew it before: Figure.savefig (two draw passes)."""
    buf = io.BytesIO()
    F._draw(fig).savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


@pytest.mark.parametrize("make", [_maxima, _exceedance, lambda: _history(5000, series=2), lambda: _history(3000)])
def test_one_draw_on_the_agg_canvas_gives_the_bytes_of_savefig(make):
    fig = make()
    png = F.render_png(fig)
    assert png == _savefig_png(fig)
    assert png == F.render_png(fig)  # no timestamp: same data, same bytes


def test_drawing_in_two_processes_gives_the_bytes_of_one():
    figures = [_maxima(), _exceedance(), _history(3000), _history(4000, series=2), _history(2000, seed=3)]
    serial = F.render_pngs(figures, parallel=False)
    parallel = F.render_pngs(figures, parallel=True)
    assert list(parallel) == [f.id for f in figures]
    assert parallel == serial


def test_an_error_while_drawing_in_the_other_process_is_raised_here():
    bad = Figure(id="bad", kind="maxima", title="t", caption="c", xlabel="x", ylabel="y",
                 series=(Series("s", (1.0, 2.0), (1.0,), "line"),))  # x and y of different lengths
    with pytest.raises(ValueError):
        F.render_pngs([_maxima(), bad, _exceedance(), _history(100)], parallel=True)
