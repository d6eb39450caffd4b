"""Batch properties of the inter-history solver: invariance, time-step order, backends agree."""

import numpy as np
import pytest
from helpers import harmonic_profile, icelike_car

from tbi_taichi.bridge.analytic import simply_supported_beam
from tbi_taichi.solver.backend import init
from tbi_taichi.solver.interhistory import BatchRequest, solve_batch
from tbi_taichi.vehicle.model import train_from_cars

SPAN = 31.5


def _bridge():
    return simply_supported_beam(SPAN, 3.55e10 * 11.0, 3.3e4, n_modes=4, damping_ratio=0.02, n_segments=32)


def _profiles(n):
    rng = np.random.default_rng(7)
    return [harmonic_profile(-260.0, 260.0, 0.05, [(lam, 1e-3 * rng.uniform(0.5, 1.5), rng.uniform(0, 6.3))
                                                   for lam in (3.1, 7.7, 19.0)]) for _ in range(n)]


def _request(speeds, profile_of, profiles, dt=1e-3, tol=1e-8, cars=2):
    return BatchRequest(train=train_from_cars("t", [icelike_car(cars)]), bridge=_bridge(), profiles=profiles,
                        speeds=np.asarray(speeds, float), profile_of=np.asarray(profile_of), time_step=dt,
                        approach_length=30.0, tolerance=tol, max_iterations=40, history_cars=[0], history_wheelsets=[0])


def test_instance_alone_equals_instance_in_batch_of_64(taichi_cpu):
    profiles = _profiles(8)
    rng = np.random.default_rng(3)
    speeds = rng.uniform(55.0, 110.0, 64)
    which = rng.integers(0, 8, 64)
    k = 37
    batch = solve_batch(_request(speeds, which, profiles), taichi_cpu)
    alone = solve_batch(_request(speeds[k:k + 1], which[k:k + 1], profiles), taichi_cpu)
    n = alone.n_steps[0]
    for name in ("wheel_force_max", "unloading_max", "carbody_acc_max", "deck_peak", "residual"):
        a, b = getattr(alone, name)[0], getattr(batch, name)[k]
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=0)
    np.testing.assert_allclose(batch.deck_disp[k, :n], alone.deck_disp[0, :n], rtol=1e-10, atol=1e-18)
    np.testing.assert_allclose(batch.wheel_force[k, :n], alone.wheel_force[0, :n], rtol=1e-10)
    assert batch.iterations[k] == alone.iterations[0]


def test_time_step_convergence_is_second_order(taichi_cpu):
    """Halving dt: errors against a fine solution fall as dt² (Newmark + exact modal recurrence)."""
    profiles = _profiles(1)
    dts = [4e-3, 2e-3, 1e-3]
    fine_dt = 1.25e-4
    fine = solve_batch(_request([80.0], [0], profiles, dt=fine_dt, tol=1e-12), taichi_cpu)
    errors = []
    for dt in dts:
        r = solve_batch(_request([80.0], [0], profiles, dt=dt, tol=1e-12), taichi_cpu)
        stride = int(round(dt / fine_dt))
        n = r.n_steps[0]
        ref = fine.deck_disp[0, : (n - 1) * stride + 1 : stride, 0, 0]
        m = min(n, ref.size)
        errors.append(np.abs(r.deck_disp[0, :m, 0, 0] - ref[:m]).max())
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.25), (errors, slope)


@pytest.mark.parametrize("acceleration", ["impedance", "none"])
def test_numpy_backend_agrees_with_taichi(taichi_cpu, acceleration):
    profiles = _profiles(2)
    req = _request([70.0, 95.0], [0, 1], profiles, cars=1)
    req.acceleration = acceleration
    req.tolerance = 3e-3  # a few iterations: the two must take the same ones
    a = solve_batch(req, taichi_cpu)
    b = solve_batch(req, init("numpy"))
    for name in ("wheel_force_max", "unloading_max", "carbody_acc_max", "deck_peak", "deck_disp", "wheel_force", "carbody_acc"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= 1e-9 * np.abs(x).max(), name
    np.testing.assert_array_equal(a.iterations, b.iterations)
