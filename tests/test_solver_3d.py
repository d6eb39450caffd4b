"""The batch solver with 3D cars: Taichi against its numpy twin, static loads, symmetry.

The 3D train is two cars of the CRH380BL library set (23 free DOF each, four rail inputs a
wheelset); the bridge three of the example's 31.5 m FE girders on rigid bearings, the track
2.5 m off the girder axis with its rails 1.64 m above the shear centre, so that the deck's
vertical, lateral and torsional modes all move the rails.
"""

import numpy as np
import pytest

from tbi_taichi.bridge.modal import DeckPoint, ModalBridge
from tbi_taichi.bridge.rail import RailTable
from tbi_taichi.excitation.irregularity import TrackProfile
from tbi_taichi.solver.backend import init
from tbi_taichi.solver.interhistory import BatchRequest, solve_batch
from tbi_taichi.vehicle.library import library_train
from tbi_taichi.vehicle.model import train_from_cars
from tbi_taichi.verification.builders import crh380bl_3d as _train  # noqa: F401
from tbi_taichi.verification.builders import example_girders_3d as _bridge
from tbi_taichi.verification.builders import german_low_profiles as _profiles

SPEEDS_KMH = (250.0, 350.0)


def _request(train, bridge, profiles, speeds_kmh=SPEEDS_KMH, dt=1e-3, **kw):
    speeds = np.asarray(speeds_kmh, float) / 3.6
    return BatchRequest(train=train, bridge=bridge, profiles=profiles, speeds=speeds,
                        profile_of=np.zeros(speeds.size, int), time_step=dt, approach_length=30.0,
                        tolerance=kw.pop("tolerance", 1e-8), max_iterations=40, history_cars=[0, 1],
                        history_wheelsets=[0, 5], **kw)


@pytest.fixture(scope="module")
def offset_bridge():
    return _bridge(2.5)


FIELDS = ("wheel_force_max", "wheel_force_min", "unloading_max", "lateral_force_max", "derailment_max",
          "wheelset_lateral_max", "carbody_acc_max", "deck_peak", "deck_disp", "deck_acc", "wheel_force",
          "carbody_acc")


def test_taichi_equals_numpy_twin_in_3d(taichi_cpu, offset_bridge):
    # the same arithmetic on two code paths (Taichi kernels, numpy vectorised): equal up to
    # round-off propagated through the iteration, 1e-9 of each quantity's peak
    req = _request(_train(), offset_bridge, _profiles(offset_bridge), dt=2e-3)
    a = solve_batch(req, taichi_cpu)
    b = solve_batch(req, init("numpy"))
    assert a.lateral and b.lateral
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert np.all(np.isfinite(y)), name
        assert np.abs(x - y).max() <= 1e-9 * np.abs(y).max(), name
    np.testing.assert_array_equal(a.iterations, b.iterations)
    # the lateral results are there and of a sensible size for German low irregularity
    assert np.all(a.lateral_force_max > 1e3) and np.all(a.derailment_max < 0.8)
    assert np.all(a.deck_peak[:, 0, 1, 1] > 0.0)  # lateral deck acceleration


def test_smooth_rigid_track_carries_the_static_loads(taichi_cpu):
    # no bridge modes, no irregularity, 5 m/s: every wheel carries its static load (issue:
    # within 0.1 %; the linear model keeps it to round-off), Q/P and ΔP/P̄ vanish
    train = _train(cars=2)
    rails = (RailTable(np.array([0.0]), np.array([31.5]), -np.ones((1, 1), int), np.zeros((3, 1, 1, 4))),)
    point = DeckPoint("span 1 @ 0.50", 1, 0.5, 15.75, 0.0)
    bridge = ModalBridge(np.zeros(0), np.zeros(0), (), rails, (point,), np.zeros((1, 2, 0)), np.array([[0.0, 31.5]]),
                         (0.0, 31.5))
    flat = TrackProfile(-200.0, 1.0, np.zeros((4, 3, 400)))
    r = solve_batch(_request(train, bridge, [flat], speeds_kmh=[18.0], dt=5e-3), taichi_cpu)
    static = train.static_wheel_loads
    assert abs(r.wheel_force_max[0] / static.max() - 1) < 1e-9
    assert abs(r.wheel_force_min[0] / static.min() - 1) < 1e-9
    assert abs(r.unloading_max[0]) < 1e-9
    assert r.derailment_max[0] < 1e-9 and r.wheelset_lateral_max[0] < 1e-9 * static.max()
    np.testing.assert_allclose(r.wheel_force[0, : r.n_steps[0], :, 0], np.broadcast_to(static[[0, 5]], (r.n_steps[0], 2, 2)),
                               rtol=1e-9)


def test_vertical_excitation_of_a_symmetric_bridge_gives_no_lateral_response(taichi_cpu):
    # track on the girder axis, vertical irregularity only: the system is symmetric about the
    # vertical plane, so every lateral response is round-off: below 1e-9 of its vertical peer
    bridge = _bridge(0.0)
    r = solve_batch(_request(_train(), bridge, _profiles(bridge, components=("vertical",))), taichi_cpu)
    vertical_force = r.wheel_force_max.max()
    assert r.lateral_force_max.max() < 1e-9 * vertical_force
    assert r.wheelset_lateral_max.max() < 1e-9 * vertical_force
    assert r.carbody_acc_max[..., 3:].max() < 1e-9 * r.carbody_acc_max[..., :3].max()
    assert r.deck_peak[:, :, 1].max() < 1e-9 * r.deck_peak[:, :, 0].max(axis=(0, 1)).min()
    P = r.wheel_force[:, :, :, 0]
    assert np.abs(P[..., 0] - P[..., 1]).max() < 1e-9 * vertical_force  # left and right wheels alike


def test_instances_at_one_speed_share_their_cars(taichi_cpu, offset_bridge):
    # 3D cars are rebuilt per distinct speed; an instance in a batch with a repeated speed and
    # another speed equals the same instance alone
    train, profiles = _train(), _profiles(offset_bridge)
    both = solve_batch(_request(train, offset_bridge, profiles, speeds_kmh=[250.0, 300.0, 250.0]), taichi_cpu)
    alone = solve_batch(_request(train, offset_bridge, profiles, speeds_kmh=[300.0]), taichi_cpu)
    for name in ("wheel_force_max", "derailment_max", "carbody_acc_max", "deck_peak"):
        np.testing.assert_allclose(getattr(both, name)[1], getattr(alone, name)[0], rtol=1e-10)
        np.testing.assert_allclose(getattr(both, name)[0], getattr(both, name)[2], rtol=1e-12)


def test_a_2d_train_ignores_the_lateral_modes(taichi_cpu, offset_bridge):
    # the vertical model packs the z component only and reports no lateral maxima
    train = train_from_cars("2d", list(library_train("CRH380BL").cars)[:2])
    r = solve_batch(_request(train, offset_bridge, _profiles(offset_bridge)), taichi_cpu)
    assert not r.lateral and r.lateral_force_max is None and r.derailment_max is None
    assert r.carbody_acc_max[..., 3:].max() == 0.0


def test_windowed_wheel_maxima_equal_those_of_every_wheelsets_history(taichi_cpu, offset_bridge):
    """``wheel_passage_max`` (the kernel's extremes over each wheelset's window of steps, no
    histories kept) is bit for bit the same maxima taken in numpy from every wheelset's
    P and Q history over the same steps: maxima and minima are exact, and each step's value
    is the same arithmetic (``_wheel_pq``); the unloading rate from the smallest P is the
    largest over the steps (monotone in P). The numpy twin agrees to 1e-9 of each maximum."""
    from tbi_taichi.contact import derailment_ratio

    train = _train()
    W = train.n_wheelsets
    req = _request(train, offset_bridge, _profiles(offset_bridge), dt=2e-3, tolerance=3e-3)
    req.history_wheelsets = list(range(W))
    # staggered windows; the first wheelset's empty, one past the shorter crossing's end
    windows = np.stack([np.array([[60 * w, 60 * w + 400] for w in range(W)]) for _ in range(2)]).astype(np.int32)
    windows[:, 0] = (0, -1)
    windows[:, -1] = (1000, 10**6)
    req.wheel_windows = windows
    a = solve_batch(req, taichi_cpu)
    static = train.static_wheel_loads.reshape(-1, 2)
    for i in range(2):
        n = a.n_steps[i]
        rows = [(w, slice(max(lo, 0), min(hi + 1, n))) for w, (lo, hi) in enumerate(windows[i])
                if max(lo, 0) < min(hi + 1, n)]
        P = np.concatenate([a.wheel_force[i, s, w, 0] for w, s in rows])  # (steps, wheel)
        Q = np.concatenate([a.wheel_force[i, s, w, 1] for w, s in rows])
        S = np.concatenate([np.broadcast_to(static[w], (s.stop - s.start, 2)) for w, s in rows])
        want = [P.max(), P.min(), ((S - P) / S).max(), np.abs(Q).max(), derailment_ratio(P, Q).max(),
                np.abs(Q.sum(axis=-1)).max()]
        np.testing.assert_array_equal(a.wheel_passage_max[i], want)
    b = solve_batch(req, init("numpy"))
    assert np.abs(a.wheel_passage_max - b.wheel_passage_max).max() <= 1e-9 * np.abs(a.wheel_passage_max).max()


def test_pooled_and_padded_batch_arrays_change_no_number(taichi_cpu, offset_bridge):
    """The batch's arrays sized for a slower crossing (``slowest_speed``) and handed from one
    batch to the next (``ArrayPool``): every number bit for bit that of fresh arrays of the
    batch's own size (the kernels stop at each instance's own n_steps). The last batch takes
    the arrays of a slower one, whose longer crossings wrote past its own steps (a reused
    array is refilled over the batch's steps only)."""
    from tbi_taichi.solver.interhistory import ArrayPool

    fields = FIELDS + ("iterations", "residual", "residual_parts", "converged")
    req = _request(_train(), offset_bridge, _profiles(offset_bridge), dt=2e-3, tolerance=3e-3)
    fresh = solve_batch(req, taichi_cpu)
    req.slowest_speed = 150.0 / 3.6
    pool = ArrayPool()
    padded = solve_batch(req, taichi_cpu, pool=pool)
    padded_steps = max(k[1][1] for k in pool.free if len(k[1]) > 1)  # the slowest crossing's
    kept = {id(a) for arrays in pool.free.values() for a in arrays}
    again = solve_batch(req, taichi_cpu, pool=pool)  # the arrays of the last batch, refilled
    assert kept and kept == {id(a) for arrays in pool.free.values() for a in arrays}
    slower = _request(_train(), offset_bridge, _profiles(offset_bridge), speeds_kmh=np.full(len(SPEEDS_KMH), 150.0),
                      dt=2e-3, tolerance=3e-3, slowest_speed=150.0 / 3.6)  # fmt: skip
    solve_batch(slower, taichi_cpu, pool=pool)
    after_slower = solve_batch(req, taichi_cpu, pool=pool)
    # the time histories are the same arrays throughout (smaller ones sized by the batch's own
    # crossings are not)
    histories = {k: {id(a) for a in arrays} for k, arrays in pool.free.items() if k[1][1:2] == (padded_steps,)}
    assert sum(map(len, histories.values())) >= 10 and all(kept >= ids for ids in histories.values())
    assert padded.deck_disp.shape == fresh.deck_disp.shape
    for name in fields:
        np.testing.assert_array_equal(getattr(padded, name), getattr(fresh, name), err_msg=name)
        np.testing.assert_array_equal(getattr(again, name), getattr(fresh, name), err_msg=name)
        np.testing.assert_array_equal(getattr(after_slower, name), getattr(fresh, name), err_msg=name)
    pool.clear()
    assert not pool.free
