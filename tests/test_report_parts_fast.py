"""The report's per-speed verdicts evaluated fast but the same: only the clauses the figures
read, half of the speeds in a second process, and the results' histories merged with one copy.

The run is test_report's small case (two 2D cars, 2 speeds x 3 samples); merge_chunks is fed
synthetic chunks of different record lengths.
"""

from __future__ import annotations

import numpy as np
import pytest

from tbi_taichi.report import _parallel


@pytest.fixture(scope="module")
def case(small_report_run):
    return small_report_run


def test_only_the_figures_clauses_are_evaluated_per_part_and_they_are_the_same(case):
    from tbi_taichi.report.figure_data import _has_value, _keyed, _PartVerdicts

    ds, verdicts, inputs = case
    codes = list(dict.fromkeys(v.code for v in verdicts))
    valued = [k for k, v in _keyed(verdicts).items() if _has_value(v)]
    assert valued
    every = _PartVerdicts(ds, codes, inputs)  # evaluate() of every clause on each part
    some = _PartVerdicts(ds, codes, inputs, keys=valued)
    some.prefetch([{"speed": i} for i in range(ds.sizes["speed"])], parallel=True)
    some.prefetch([{"speed": 1, "sample": j} for j in range(3)], parallel=True)
    for index in [{"speed": i} for i in range(ds.sizes["speed"])] + [{"speed": 1, "sample": j} for j in range(3)]:
        a, b = every.at(**index), some.at(**index)
        assert set(b) == set(valued)
        assert {k: a[k] for k in valued} == b


def test_a_context_built_in_two_processes_is_the_one_built_in_one(case, monkeypatch):
    from tbi_taichi.report import build_report_context, figure_data

    ds, verdicts, inputs = case
    one_process = build_report_context(ds, verdicts, inputs=inputs)  # 2 speeds: too few to split
    prefetch = figure_data._PartVerdicts.prefetch
    monkeypatch.setattr(figure_data._PartVerdicts, "prefetch", lambda self, idx, parallel=None: prefetch(self, idx, parallel=True))
    assert build_report_context(ds, verdicts, inputs=inputs) == one_process


def test_the_environment_keeps_a_report_in_one_process(monkeypatch):
    monkeypatch.setenv(_parallel.ENV, "1")
    assert not _parallel.can_fork()


def _square(x):
    if x == 7:
        raise KeyError("seven")
    return x * x


def test_split_map_keeps_the_order_and_raises_the_other_process_error():
    assert _parallel.split_map(_square, range(6), parallel=True) == [x * x for x in range(6)]
    assert _parallel.split_map(_square, [3], parallel=True) == [9]
    with pytest.raises(KeyError, match="seven"):
        _parallel.split_map(_square, [1, 7, 2, 3], parallel=True)  # 7 goes to the other process


# --------------------------------------------------------------------------- merge_chunks


def _chunk(n_steps, length, seed, dtype=float):
    from tbi_taichi.solver.interhistory import BatchResult

    rng = np.random.default_rng(seed)
    n = len(n_steps)
    b = BatchResult(
        n_steps=np.array(n_steps), time_step=0.01, iterations=np.ones(n, int), residual=np.zeros(n),
        wheel_force_max=rng.uniform(size=n), wheel_force_min=rng.uniform(size=n), unloading_max=rng.uniform(size=n),
        carbody_acc_max=rng.uniform(size=(n, 3, 6)), deck_peak=rng.uniform(size=(n, 2, 2, 2)),
        deck_disp=rng.normal(size=(n, length, 2, 2)).astype(dtype), deck_acc=rng.normal(size=(n, length, 2, 2)).astype(dtype),
        wheel_force=rng.normal(size=(n, length, 2, 2, 2)).astype(dtype),
        carbody_acc=rng.normal(size=(n, 2, length, 6)).astype(dtype), n_modes_used=4, lateral=False,
    )
    return b


def _padded_reference(parts, name, time_axis):
    """The merge as it was: copy each chunk, blank after each instance's end, pad, concatenate."""
    n_max = max(int(r.n_steps.max()) for _, r in parts)
    padded = []
    for _, r in parts:
        a = getattr(r, name).copy()
        for k, n in enumerate(r.n_steps):
            idx = [k] + [slice(None)] * (a.ndim - 1)
            idx[time_axis] = slice(int(n), None)
            a[tuple(idx)] = np.nan
        pad = [(0, 0)] * a.ndim
        pad[time_axis] = (0, n_max - a.shape[time_axis])
        padded.append(np.pad(a, pad, constant_values=np.nan))
    return np.concatenate(padded)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_merged_histories_are_nan_after_each_instance_end_as_before(dtype):
    from tbi_taichi.batch import expand_instances
    from tbi_taichi.results import merge_chunks

    inst = expand_instances([50.0, 60.0, 70.0, 80.0, 90.0], 1)
    # chunks of different record lengths, instances ending before their chunk's record does
    parts = [(inst[:2], _chunk([30, 41], 41, 0, dtype)), (inst[2:4], _chunk([55, 20], 55, 1, dtype)),
             (inst[4:], _chunk([12], 12, 2, dtype))]
    _, merged = merge_chunks(parts)
    for name, axis in (("deck_disp", 1), ("deck_acc", 1), ("wheel_force", 1), ("carbody_acc", 2)):
        want = _padded_reference(parts, name, axis)
        got = merged[name]
        assert got.dtype == want.dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)  # NaN where NaN, every other value exact
    assert merged["deck_disp"].shape[1] == 55


def test_part_verdicts_from_the_clause_values_of_the_whole_are_those_of_the_part_itself(case):
    # _PartVerdicts computes every clause's values per instance once over the whole results
    # and reads a part's verdicts from them: what the figures and their tables show of each
    # (value, limit, utilisation, status, where it governs) must be the verdict evaluated on the
    # part's own histories, as before, for speeds and for (speed, sample) parts
    from tbi_taichi.checks import evaluate

    from tbi_taichi.report.figure_data import _keyed, _PartVerdicts

    ds, verdicts, inputs = case
    ds = ds.drop_vars([n for n in ds.variables if str(n).startswith("clause_")])  # as a one-sample run's
    ds.attrs.pop("clause_inputs", None)
    codes = list(dict.fromkeys(v.code for v in verdicts))
    parts = _PartVerdicts(ds, codes, inputs)
    assert "clause_utilisation" in parts.ds and "time" not in parts.ds.dims
    fields = ("status", "value", "limit", "utilisation", "governing")
    for index in [{"speed": i} for i in range(ds.sizes["speed"])] + [{"speed": 1, "sample": j} for j in range(3)]:
        own = _keyed(evaluate(ds.isel({d: [i] for d, i in index.items()}), codes, inputs=inputs, **parts.settings))
        got = parts.at(**index)
        assert set(got) == set(own)
        for key, v in own.items():
            assert {f: getattr(got[key], f) for f in fields} == {f: getattr(v, f) for f in fields}, (index, key)
