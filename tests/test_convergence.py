"""When the inter-history iteration stops, and what its result is worth.

References: the same run converged to 1e-10 (every contract maximum, the deck's lateral
included, must be within 0.1 % of it at the default tolerance: the issue's target; the old
criterion, one norm over all rail loads with the static loads in it, left the deck's lateral
acceleration 2.4 % off at its default); the plain iteration of the paper (the impedance step
must reach the same fixed point); exact algebra for the residual measures and for the
impedance step's scalar equation.
"""

import numpy as np
import pytest
from test_solver_3d import _bridge, _profiles, _train

from tbi_taichi.config import AnalysisConfig
from tbi_taichi.solver.convergence import channel_group, deck_residuals, load_residuals
from tbi_taichi.solver.interhistory import BatchRequest, solve_batch
from tbi_taichi.solver.packing import sdof_recurrence, sparse_rows

DEFAULT_TOLERANCE = AnalysisConfig.model_fields["tolerance"].default
SPEEDS_KMH = (250.0, 350.0)


def _maxima(res):
    return {
        "wheel_force_max": res.wheel_force_max,
        "unloading_max": res.unloading_max,
        "lateral_force_max": res.lateral_force_max,
        "wheelset_lateral_max": res.wheelset_lateral_max,
        "carbody_z": res.carbody_acc_max[:, :, :3].max(axis=(1, 2)),
        "carbody_y": res.carbody_acc_max[:, :, 3:].max(axis=(1, 2)),
        "deck_disp_z": res.deck_peak[:, :, 0, 0].max(axis=1),
        "deck_disp_y": res.deck_peak[:, :, 1, 0].max(axis=1),
        "deck_acc_z": res.deck_peak[:, :, 0, 1].max(axis=1),
        "deck_acc_y": res.deck_peak[:, :, 1, 1].max(axis=1),
    }


@pytest.fixture(scope="module")
def runs(taichi_cpu):
    """Four 3D cars over three spans, the track 2.5 m off the girder axis (the deck's lateral
    and torsional modes move the rails), German low in all four components."""
    bridge = _bridge(2.5)
    train = _train(cars=4)
    profiles = _profiles(bridge, seed=11)
    speeds = np.asarray(SPEEDS_KMH) / 3.6

    def run(tolerance, acceleration, max_iterations=30):
        return solve_batch(BatchRequest(
            train=train, bridge=bridge, profiles=profiles, speeds=speeds, profile_of=np.zeros(speeds.size, int),
            time_step=1e-3, approach_length=30.0, tolerance=tolerance, max_iterations=max_iterations,
            acceleration=acceleration, keep_histories=False), taichi_cpu)

    return {
        "converged": run(1e-10, "none", 80),
        "impedance": run(DEFAULT_TOLERANCE, "impedance"),
        "none": run(DEFAULT_TOLERANCE, "none"),
        "impedance_tight": run(1e-10, "impedance", 80),
        "one_iteration": run(DEFAULT_TOLERANCE, "impedance", 1),
    }


@pytest.mark.parametrize("acceleration", ["impedance", "none"])
def test_default_tolerance_keeps_every_maximum_within_a_tenth_of_a_percent(runs, acceleration):
    ref = _maxima(runs["converged"])
    got = _maxima(runs[acceleration])
    assert runs[acceleration].converged.all()
    for name, r in ref.items():
        assert np.all(np.abs(r) > 0), name
        np.testing.assert_allclose(got[name], r, rtol=1e-3, err_msg=name)


def test_impedance_step_reaches_the_plain_iterations_fixed_point_in_fewer_iterations(runs):
    a, b = _maxima(runs["impedance_tight"]), _maxima(runs["converged"])
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-8, err_msg=name)
    assert runs["impedance"].iterations.sum() < runs["none"].iterations.sum()


def test_an_instance_that_runs_out_of_iterations_is_flagged(runs):
    res = runs["one_iteration"]
    assert not res.converged.any()
    assert np.all(res.iterations == 1)
    assert np.all(res.residual > DEFAULT_TOLERANCE)
    # every part is reported; the first iteration's deck change is measured from the deck
    # under the rigid pass's loads (a real change, not 1: the change from rest)
    assert res.residual_parts.shape == (len(SPEEDS_KMH), 5)
    assert np.all(res.residual_parts[:, 3:] > 0.0) and np.all(res.residual_parts[:, 3:] < 1.0)


def test_static_load_does_not_dilute_the_force_residual():
    """A dynamic change of 1e-3 of the dynamic part reads 1e-3, however large the static load."""
    rng = np.random.default_rng(0)
    n, nw = 500, 2
    static = np.tile([1e5, 0.0, 0.0, 0.0], nw)
    dyn = rng.normal(size=(n, 4 * nw)) * np.tile([1e3, 10.0, 1e2, 5.0], nw)
    change = 1e-3 * dyn
    group = channel_group(4, 4 * nw)
    sums = np.zeros((1, 3, 2))
    for g in range(3):
        sums[0, g] = (change[:, group == g] ** 2).sum(), (dyn[:, group == g] ** 2).sum()
    r = load_residuals(sums, static, np.array([n]), 4)
    np.testing.assert_allclose(r, 1e-3, rtol=1e-12)


def test_an_absent_response_cannot_hold_an_instance_back():
    """Round-off in a lateral response that is not there (track on the axis, vertical
    irregularity only) is measured against the floor, not against itself."""
    static = np.tile([1e5, 0.0, 0.0, 0.0], 2)
    sums = np.array([[[1e-20, 1e4], [1e-30, 1e-30], [1e-30, 1e-30]]])
    r = load_residuals(sums, static, np.array([100]), 4)
    assert r[0, 0] == pytest.approx(1e-12)
    assert np.all(r[0, 1:] < 1e-12)
    change = np.zeros((1, 1, 2, 2))
    peak = np.zeros((1, 1, 2, 2))
    peak[0, 0, 0] = [1e-3, 1.0]  # vertical
    peak[0, 0, 1] = [1e-19, 1e-16]  # lateral: round-off
    change[0, 0, 1] = [1e-19, 1e-16]
    assert np.all(deck_residuals(change, peak) < 1e-6)


def test_vertical_model_has_one_group():
    assert np.all(channel_group(1, 5) == 0)
    assert list(channel_group(4, 8)) == [0, 2, 1, 2, 0, 2, 1, 2]


def test_sparse_rows_give_the_dense_product():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(3, 7, 11)) * (rng.random((3, 7, 11)) < 0.3)
    sp = sparse_rows(M)
    s = rng.normal(size=11)
    for t in range(3):
        for r in range(7):
            k = slice(sp["ptr"][t, r], sp["ptr"][t, r + 1])
            assert sp["val"][t, k] @ s[sp["col"][t, k]] == pytest.approx(M[t, r] @ s, abs=1e-14)
    assert sp["ptr"][:, -1].tolist() == [int((M[t] != 0).sum()) for t in range(3)]


def test_impedance_step_solves_its_scalar_equation(taichi_cpu):
    """δ − Δk q(δ) − Δc q'(δ) − Δm q''(δ) = g − x step by step, q(δ) the modal recurrence's
    response to δ from rest; and g = x gives δ = 0 (a fixed point stays one)."""
    from tbi_taichi.solver import kernels as K

    rng = np.random.default_rng(2)
    n, modes, stride = 400, 3, 8
    omega, zeta, dt = np.array([20.0, 60.0, 110.0]), np.array([0.02, 0.02, 0.05]), 1e-3
    rec = sdof_recurrence(omega, zeta, dt)
    imp = np.stack([rng.uniform(-5, 30, (1, n // stride, modes)), rng.uniform(0, 3, (1, n // stride, modes)),
                    rng.uniform(-0.03, 0.03, (1, n // stride, modes))], axis=-1)
    x = rng.normal(size=(1, n, modes))
    g = x + rng.normal(size=(1, n, modes))
    active, steps = np.ones(1, np.int32), np.array([n], np.int32)
    new = x.copy()
    K.impedance_update(active, steps, rec, 2 * zeta * omega, omega**2, imp, stride, new, g)
    delta = new - x
    q, qd, qdd = (np.zeros((1, n, modes)) for _ in range(3))
    K.modal_integrate(active, steps, rec, 2 * zeta * omega, omega**2, np.ascontiguousarray(delta), q, qd, qdd)
    h = imp[0, np.arange(n) // stride]
    lhs = delta[0] - h[..., 0] * q[0] - h[..., 1] * qd[0] - h[..., 2] * qdd[0]
    np.testing.assert_allclose(lhs, (g - x)[0], atol=1e-10 * np.abs(g - x).max())
    same = x.copy()
    K.impedance_update(active, steps, rec, 2 * zeta * omega, omega**2, imp, stride, same, x.copy())
    np.testing.assert_array_equal(same, x)


def test_an_unconverged_instance_is_named_in_the_warning_and_the_verdicts(small_report_run):
    """The results' ``converged`` reaches the terminal warning and the notes of every verdict
    that reads the instance (the run itself converged; one instance is marked as not)."""
    from tbi_taichi.checks import evaluate, unconverged_instances

    from tbi_taichi.cli import unconverged_lines

    ds, verdicts, inputs = small_report_run
    assert unconverged_instances(ds) == [] and unconverged_lines(ds) == []
    assert not any("NOT CONVERGED" in v.reason for v in verdicts)
    bad = ds.copy()
    conv = bad["converged"].values.copy()
    conv[1, 2] = False
    bad["converged"] = (bad["converged"].dims, conv)
    speed = float(bad["speed"].values[1])
    (only,) = unconverged_instances(bad)
    assert only["where"] == {"speed_kmh": speed, "sample": 2}
    (line,) = unconverged_lines(bad)
    assert f"speed_kmh {speed:g}, sample 2: not converged after" in line
    flagged = [v for v in evaluate(bad, list(bad.attrs["codes"]), inputs=inputs) if "NOT CONVERGED" in v.reason]
    assert flagged, "no verdict names the unconverged instance"
    assert all(f"speed_kmh = {speed:g}, sample = 2" in v.reason for v in flagged)
