"""The results contract from batch results: per-wheel forces, the lateral variables of the 3D
model (and their absence for the vertical ones), chunk merging, the reference solver's
histories in the batch layout, and the Sperling index of the worst car.

Synthetic ``BatchResult`` / ``InstanceResponse`` inputs with known values: each variable must
be the field it is defined from (exact, tolerance 0), and the derived ones (P and Q per wheel,
Sperling) must match their hand formulas.
"""

import numpy as np
import pytest
from helpers import box_girder

from tbi_taichi.batch import expand_instances
from tbi_taichi.results import build_dataset, merge_chunks
from tbi_taichi.solver.interhistory import BatchResult

LATERAL_VARIABLES = ("deck_disp_y_max", "deck_acc_y_max", "wheel_force_y_max", "derailment_coefficient_max",
                     "wheelset_lateral_force_max", "carbody_acc_y_max", "deck_disp_y", "deck_acc_y",
                     "wheel_force_y", "carbody_acc_y")


def batch(n_inst=2, n_steps=(50, 40), lateral=True, seed=0, n_cars=3, hist_cars=2, hist_ws=2, points=1):
    """A BatchResult of known random values in the layout interhistory.py documents."""
    rng = np.random.default_rng(seed)
    n_max = max(n_steps)
    out = BatchResult(
        n_steps=np.array(n_steps[:n_inst]), time_step=0.01,
        iterations=np.arange(1, n_inst + 1), residual=rng.uniform(0, 1e-5, n_inst),
        wheel_force_max=rng.uniform(8e4, 9e4, n_inst), wheel_force_min=rng.uniform(6e4, 7e4, n_inst),
        unloading_max=rng.uniform(0, 0.2, n_inst),
        carbody_acc_max=rng.uniform(0, 1, (n_inst, n_cars, 6)),
        deck_peak=rng.uniform(0, 1, (n_inst, points, 2, 2)),
        deck_disp=rng.normal(size=(n_inst, n_max, points, 2)),
        deck_acc=rng.normal(size=(n_inst, n_max, points, 2)),
        wheel_force=rng.normal(size=(n_inst, n_max, hist_ws, 2, 2)),
        carbody_acc=rng.normal(size=(n_inst, hist_cars, n_max, 6)),
        n_modes_used=4, lateral=lateral,
    )
    if lateral:
        out.lateral_force_max = rng.uniform(1e3, 5e3, n_inst)
        out.derailment_max = rng.uniform(0, 0.1, n_inst)
        out.wheelset_lateral_max = rng.uniform(2e3, 1e4, n_inst)
    return out


def dataset(parts, speeds=(200.0, 250.0), hist_cars=(0, 2), hist_ws=(0, 3), static=None):
    instances, merged = merge_chunks(parts)
    static = np.arange(1, 9, dtype=float).reshape(4, 2) * 1e4 if static is None else static
    return build_dataset(
        instances=instances, merged=merged, speeds_kmh=list(speeds), n_samples=1, point_labels=["span 1 @ 0.50"],
        history_cars=list(hist_cars), history_wheelsets=list(hist_ws), static_wheel_loads=static,
        attrs={"vehicle_model": "3d", "time_step": 0.01, "max_frequency_hz": 30.0, "span_lengths_m": [31.5]},
        modes={"frequency_hz": np.array([6.4]), "kind": ["vertical"]},
    )


def one_chunk(b):
    return [(expand_instances([200 / 3.6, 250 / 3.6][: b.n_steps.size], 1), b)]


def test_vertical_model_forces_per_wheel_and_no_lateral_variables():
    """Per-wheel P as the solver gives it (no ×0.5 share any more); P̄ per (wheelset, wheel);
    nothing lateral written, so a lateral clause is 'not computed', never passed on zeros."""
    from tbi_taichi.checks import evaluate

    b = batch(lateral=False)
    ds = dataset(one_chunk(b))
    np.testing.assert_array_equal(ds["wheel_force_z_max"].values[:, 0], b.wheel_force_max)
    np.testing.assert_array_equal(ds["wheel_force_z_min"].values[:, 0], b.wheel_force_min)
    assert ds["static_wheel_load"].dims == ("wheelset", "wheel")
    np.testing.assert_array_equal(ds["static_wheel_load"].values, [[1e4, 2e4], [7e4, 8e4]])
    np.testing.assert_array_equal(ds["wheel_force_z"].values[0, 0, 1, :, 5], b.wheel_force[0, 5, 1, 0, :])
    for name in LATERAL_VARIABLES:
        assert name not in ds, name
    ds.attrs["vehicle_model"] = "2d"
    verdicts = {v.check_id: v for v in evaluate(ds, ["TB10621-2014"], inputs={"track": "ballastless"})}
    for clause in ("derailment-coefficient", "wheelset-lateral-force", "carbody-acc-y", "deck-disp-y"):
        assert verdicts[clause].status == "not computed", clause
        assert "gives no lateral responses" in verdicts[clause].reason, verdicts[clause].reason


def test_lateral_model_writes_each_lateral_variable_from_its_field():
    b = batch(lateral=True)
    ds = dataset(one_chunk(b))
    pairs = {
        "deck_disp_y_max": b.deck_peak[:, 0, 1, 0], "deck_acc_y_max": b.deck_peak[:, 0, 1, 1],
        "deck_disp_z_max": b.deck_peak[:, 0, 0, 0], "wheel_force_y_max": b.lateral_force_max,
        "derailment_coefficient_max": b.derailment_max, "wheelset_lateral_force_max": b.wheelset_lateral_max,
        "carbody_acc_y_max": b.carbody_acc_max[..., 3:].max(axis=(1, 2)),
        "carbody_acc_z_max": b.carbody_acc_max[..., :3].max(axis=(1, 2)),
    }
    for name, want in pairs.items():
        np.testing.assert_array_equal(ds[name].values.reshape(2), want, err_msg=name)
    np.testing.assert_array_equal(ds["carbody_acc_y_max_per_car"].values[:, 0], b.carbody_acc_max[..., 3:].max(axis=2))
    # histories: Q is [..., 1, wheel] of the wheel-force block, y at the car centre is channel 3
    n = 30
    assert ds["wheel_force_y"].dims == ("speed", "sample", "wheelset", "wheel", "time")
    np.testing.assert_array_equal(ds["wheel_force_y"].values[1, 0, :, :, n], b.wheel_force[1, n, :, 1, :])
    np.testing.assert_array_equal(ds["wheel_force_z"].values[1, 0, :, :, n], b.wheel_force[1, n, :, 0, :])
    np.testing.assert_array_equal(ds["carbody_acc_y"].values[0, 0, :, n], b.carbody_acc[0, :, n, 3])
    np.testing.assert_array_equal(ds["carbody_acc_z"].values[0, 0, :, n], b.carbody_acc[0, :, n, 0])
    np.testing.assert_array_equal(ds["deck_acc_y"].values[0, 0, 0, n], b.deck_acc[0, n, 0, 1])
    assert list(ds["car"].values) == [1, 3] and list(ds["wheelset"].values) == [1, 4]
    # past each instance's own end the histories are NaN, not the solver's padding
    assert np.isnan(ds["wheel_force_y"].values[1, 0, :, :, 40:]).all()
    assert np.isfinite(ds["wheel_force_y"].values[1, 0, :, :, :40]).all()
    # the derived histories of the contract (the maxima's names without _max)
    from tbi_taichi.contact import derailment_ratio

    # |Q|/P, inf where P <= 0 (which the random P here can be)
    P, Q = b.wheel_force[1, n, :, 0, :], b.wheel_force[1, n, :, 1, :]
    np.testing.assert_allclose(ds["derailment_coefficient"].values[1, 0, :, :, n], derailment_ratio(P, Q), rtol=1e-15)
    np.testing.assert_allclose(ds["wheelset_lateral_force"].values[1, 0, :, n], Q.sum(axis=-1), rtol=1e-15)
    assert ds["wheelset_lateral_force"].dims == ("speed", "sample", "wheelset", "time")
    assert np.isnan(ds["derailment_coefficient"].values[1, 0, :, :, 40:]).all()


def test_merge_chunks_concatenates_the_optional_lateral_fields():
    a, b = batch(n_inst=1, n_steps=(50,), seed=1), batch(n_inst=1, n_steps=(70,), seed=2)
    inst = expand_instances([200 / 3.6, 250 / 3.6], 1)
    instances, merged = merge_chunks([([inst[0]], a), ([inst[1]], b)])
    np.testing.assert_array_equal(merged["derailment_max"], [a.derailment_max[0], b.derailment_max[0]])
    np.testing.assert_array_equal(merged["wheelset_lateral_max"], [a.wheelset_lateral_max[0], b.wheelset_lateral_max[0]])
    assert merged["lateral"] is True and merged["wheel_force"].shape == (2, 70, 2, 2, 2)
    assert np.isnan(merged["wheel_force"][0, 50:]).all()
    _, vertical = merge_chunks([([inst[0]], batch(n_inst=1, n_steps=(50,), lateral=False))])
    assert vertical["lateral"] is False and vertical["derailment_max"] is None
    with pytest.raises(ValueError, match="lateral and vertical"):
        merge_chunks([([inst[0]], a), ([inst[1]], batch(n_inst=1, n_steps=(50,), lateral=False))])


def _train_3d():
    from tbi_taichi.vehicle.model import train_from_cars
    from tbi_taichi.vehicle.spec import CarSpec

    car = CarSpec(
        length=24.825, bogie_spacing=17.375, wheelbase=2.5, count=2,
        carbody=dict(mass=45977.6, pitch_inertia=2.7e6, roll_inertia=1.15e5, yaw_inertia=2.7e6, cg_height=1.51),
        bogie=dict(mass=3200.0, pitch_inertia=7200.0, roll_inertia=3200.0, yaw_inertia=6800.0, cg_height=0.41),
        wheelset=dict(mass=2400.0, roll_inertia=1200.0, yaw_inertia=1200.0, radius=0.46, contact_semi_span=0.75,
                      conicity=0.05),
        primary=dict(kx=1.468e7, ky=3.0e6, kz=1.04e6, cz=3.0e4, semi_span=1.0),
        secondary=dict(kx=1.6e5, ky=4.8e5, kz=4.0e5, cy=3.0e4, cz=4.5e4, semi_span=0.95, height=0.71),
    )
    return train_from_cars("two 3D cars", [car], model="3d", speed=250 / 3.6)


def test_reference_histories_give_per_wheel_P_Q_and_the_lateral_maxima():
    """From rail loads (N, M, H, Mz) a wheelset: P_L,R = N/2 ∓ M/2b0, Q_L = Q_R = H/2 (contact.py),
    ΔP/P̄ against each wheel's static load, Q/P and H maxima, by hand on known loads."""
    from tbi_taichi.assessment import _response_to_batch
    from tbi_taichi.solver.crossing import InstanceResponse

    train = _train_3d()
    W, n = train.n_wheelsets, 20
    rng = np.random.default_rng(3)
    base = train.static_loads.reshape(W, 4)
    load = np.broadcast_to(base, (n, W, 4)).copy()
    load[..., 0] += rng.normal(0, 1e4, (n, W))
    load[..., 1] += rng.normal(0, 1e3, (n, W))
    load[..., 2] += rng.normal(0, 5e3, (n, W))
    resp = InstanceResponse(
        time=np.arange(n) * 0.01, rail_load=load.reshape(n, 4 * W),
        deck_disp=rng.normal(size=(n, 1, 2)), deck_acc=rng.normal(size=(n, 1, 2)),
        carbody_acc=rng.normal(size=(n, train.n_cars, 6)), iterations=1, residual=0.0,
    )
    out = _response_to_batch([resp], train, cars=[1], wheelsets=[0, 5], dt=0.01)
    b0 = 0.75
    P = np.stack([0.5 * load[..., 0] - load[..., 1] / (2 * b0), 0.5 * load[..., 0] + load[..., 1] / (2 * b0)], axis=-1)
    Q = np.stack([0.5 * load[..., 2]] * 2, axis=-1)
    P_bar = train.static_wheel_loads
    np.testing.assert_allclose(P_bar.sum(axis=1), base[:, 0], rtol=1e-12)
    assert out.lateral
    np.testing.assert_allclose(out.wheel_force_max, [P.max()], rtol=1e-12)
    np.testing.assert_allclose(out.wheel_force_min, [P.min()], rtol=1e-12)
    np.testing.assert_allclose(out.unloading_max, [((P_bar - P) / P_bar).max()], rtol=1e-12)
    np.testing.assert_allclose(out.lateral_force_max, [np.abs(Q).max()], rtol=1e-12)
    np.testing.assert_allclose(out.derailment_max, [(np.abs(Q) / P).max()], rtol=1e-12)
    np.testing.assert_allclose(out.wheelset_lateral_max, [np.abs(load[..., 2]).max()], rtol=1e-12)
    np.testing.assert_allclose(out.wheel_force[0, :, 1, 0, :], P[:, 5], rtol=1e-12)
    np.testing.assert_allclose(out.wheel_force[0, :, 0, 1, :], Q[:, 0], rtol=1e-12)
    np.testing.assert_array_equal(out.carbody_acc[0, 0], resp.carbody_acc[:, 1])
    np.testing.assert_array_equal(out.carbody_acc_max[0], np.abs(resp.carbody_acc).max(axis=0))


def _sine_dataset(amplitudes, f_hz, seconds=10.0, dt=0.005):
    import xarray as xr

    t = np.arange(int(round(seconds / dt))) * dt
    acc = np.array([a * np.sin(2 * np.pi * f_hz * t) for a in amplitudes])[None, None]  # (speed, sample, car, time)
    ds = xr.Dataset(coords={"speed": [250.0], "sample": [0], "car": np.arange(1, len(amplitudes) + 1), "time": t})
    ds["carbody_acc_z"] = (("speed", "sample", "car", "time"), acc)
    ds.attrs.update({"time_step": dt, "vehicle_model": "3d"})
    return ds


def test_sperling_of_the_worst_car_matches_the_closed_form_for_a_sine():
    """A sine of amplitude A at f (whole periods in each 5 s window) has one spectral line:
    W = 3.57 (A³ F(f)/f)^0.1 with F = 0.325 f² below 5.9 Hz (GB/T 5599-2019 Annex E, vertical).
    The FFT of whole periods is exact, so without the definition's band-pass the tolerance is
    rounding (1e-9). With GB/T 5599's 0.4-40 Hz zero-phase band-pass first, the 2 Hz line
    passes at |H|² = 1 − 2e-7, but the record's ends (even reflection, within about 1/0.4 Hz
    of each end) take a little off the windows' amplitude: 0.5 % (observed 0.12 %)."""
    from tbi_taichi.assessment import add_sperling, sperling_definitions

    defs = sperling_definitions(["GBT5599-2019"])
    assert set(defs) == {"z", "y"} and defs["z"][0] == "GBT5599-2019/sperling_vertical"
    assert defs["z"][1]["bandpass_hz"] == [0.4, 40.0]
    f, amps = 2.0, [0.2, 0.5, 0.3]
    want = [3.57 * (a**3 * 0.325 * f**2 / f) ** 0.1 for a in amps]
    unbanded = {axis: (ident, {k: v for k, v in d.items() if k not in ("bandpass_hz", "filter_order", "phase")})
                for axis, (ident, d) in defs.items()}
    exact = add_sperling(_sine_dataset(amps, f), unbanded)
    np.testing.assert_allclose(exact["sperling_z_per_car"].values[0, 0], want, rtol=1e-9)
    ds = add_sperling(_sine_dataset(amps, f), defs)
    np.testing.assert_allclose(ds["sperling_z_per_car"].values[0, 0], want, rtol=5e-3)
    np.testing.assert_allclose(float(ds["sperling_z"].values[0, 0]), max(ds["sperling_z_per_car"].values[0, 0]),
                               rtol=1e-12)
    assert ds["sperling_z"].attrs["definition"] == "GBT5599-2019/sperling_vertical"
    assert "sperling_y" not in ds  # no lateral history: not computed, not zero


def test_sperling_clause_reads_the_worst_car_not_only_the_kept_histories():
    """The clause takes `sperling_z` (every car) over the kept history of car 1 alone."""
    from tbi_taichi.checks import evaluate

    from tbi_taichi.assessment import _keep_cars, add_sperling, sperling_definitions

    ds = add_sperling(_sine_dataset([0.2, 0.5, 0.3], 2.0), sperling_definitions(["GBT5599-2019"]))
    kept = _keep_cars(ds, [1])
    assert list(kept["car"].values) == [1] and kept.sizes["car_all"] == 3
    v = {x.check_id: x for x in evaluate(kept, ["GBT5599-2019"], inputs={"sperling_grade": "excellent"})}["sperling-z"]
    assert v.value == pytest.approx(float(ds["sperling_z"].values[0, 0]), rel=1e-12)
    assert any("worst car of the train" in note for note in v.notes)


def test_chunk_estimate_counts_the_3d_rail_inputs_and_every_car_kept_for_sperling(monkeypatch):
    """The memory plan of a 3D run: 4 rail loads a wheelset, and (Sperling in the codes) the
    car-body histories of every car of the train, which run() keeps while solving."""
    from pathlib import Path

    import tbi_taichi.assessment as A
    from tbi_taichi.config import load_config

    here = Path(__file__).parent
    raw = {
        "analysis": {"speeds_kmh": [300], "vehicle_model": "3d", "backend": "numpy", "codes": ["TB10621-2014"]},
        "bridge": {"span_lengths": [31.5], "girder": {"youngs_modulus": 3.45e10, "area": 8.9, "inertia_vertical": 10.9,
                   "inertia_lateral": 85.0, "torsion_constant": 22.6, "mass_per_length": 2.3e4,
                   "polar_mass_per_length": 2.3e5}, "track": {"offsets": [0.0], "loaded": [1], "rail_height": 1.2}},
        "train": {"file": str(here / "data" / "config" / "trains" / "two-cars-3d.toml")},
        "outputs": {"cars": [1], "histories": False},
        "assessment": {"track": "ballastless", "design_speed_kmh": 300},
    }
    seen = {}

    class Planned(Exception):
        pass

    def capture(instances, **kwargs):
        seen.update(kwargs)
        raise Planned

    monkeypatch.setattr(A, "chunk_instances", capture)
    with pytest.raises(Planned):
        A.run(load_config(raw))
    assert seen["n_wheels"] == 8 * 4  # two cars of four wheelsets, four rail loads each
    assert seen["n_cars"] == 2 and seen["keep_histories"]  # both cars, though outputs.cars = [1]


def test_wheel_lift_gives_an_infinite_q_over_p_that_fails_as_infinite():
    """P ≤ 0 at a wheel (ΔP/P̄ > 1): the solver's Q/P is inf; the clause fails with utilisation
    inf (not the largest float, which the verdict table printed as 309 digits) and says why."""
    from tbi_taichi.checks import evaluate

    b = batch(lateral=True)
    b.derailment_max[1] = np.inf
    v = {x.check_id: x for x in evaluate(dataset(one_chunk(b)), ["TB10621-2014"], inputs={"track": "ballastless"})}
    d = v["derailment-coefficient"]
    assert d.status == "fail" and d.utilisation == np.inf and d.governing["speed_kmh"] == 250.0
    assert d.value == np.inf  # shown as "inf", not as a missing value
    assert any("Q/P infinite at 1 instance" in note for note in d.notes)


def test_3d_run_gives_the_same_lateral_results_from_both_solvers(taichi_cpu):
    """run() in 3D with the batch solver and with the reference solver: the lateral variables
    come from two paths (BatchResult of the kernels, and the reference's rail loads through
    contact.wheel_forces here), so they check each other's wiring. The schemes differ by their
    O(dt²) truncation: at 0.5 ms the solver comparison (test_interhistory_vs_reference_3d)
    sees 2.5e-3 at most; 1 % is the issue's tolerance."""
    from pathlib import Path

    import tbi_taichi
    from tbi_taichi.config import load_config

    here = Path(__file__).parent
    raw = {
        "analysis": {"speeds_kmh": [280], "vehicle_model": "3d", "backend": "cpu", "codes": [], "time_step": 5e-4,
                     "tolerance": 1e-7, "max_iterations": 50, "approach_length": 20.0},
        "bridge": {"span_lengths": [31.5], "beam_length": 32.6, "max_frequency_hz": 30.0,
                   "girder": box_girder(),
                   "track": {"offsets": [-2.5, 2.5], "loaded": [1], "rail_height": 1.64}},
        "train": {"file": str(here / "data" / "config" / "trains" / "two-cars-3d.toml")},
        "irregularity": {"spectrum": "german-low", "seed": 5},
        "outputs": {"points": [{"span": 1, "position": 0.5}], "cars": [1, 2], "wheelsets": [1], "histories": True},
    }
    batch = tbi_taichi.run(load_config(raw))
    raw["analysis"]["solver"] = "reference"
    ref = tbi_taichi.run(load_config(raw))
    for name in ("wheel_force_y_max", "derailment_coefficient_max", "wheelset_lateral_force_max",
                 "carbody_acc_y_max", "deck_disp_y_max", "deck_acc_y_max", "wheel_force_z_max",
                 "wheel_unloading_rate_max"):
        a, b = batch[name].values, ref[name].values
        assert np.all(np.isfinite(a)) and np.all(b > 0), name
        np.testing.assert_allclose(a, b, rtol=0.01, err_msg=name)
    q_a, q_b = batch["wheel_force_y"].values, ref["wheel_force_y"].values
    ok = np.isfinite(q_a) & np.isfinite(q_b)
    assert np.abs(q_a[ok] - q_b[ok]).max() < 0.01 * np.abs(q_b[ok]).max()


def test_flange_force_maximum_is_carried_where_a_chunk_has_flange_contact():
    a, b = batch(n_inst=1, n_steps=(50,), seed=1), batch(n_inst=1, n_steps=(70,), seed=2)
    b.flange_force_max = np.array([3.5e4])
    inst = expand_instances([200 / 3.6, 250 / 3.6], 1)
    ds = dataset([([inst[0]], a), ([inst[1]], b)])
    np.testing.assert_array_equal(ds["flange_force_max"].values[:, 0], [0.0, 3.5e4])
    assert "flange_force_max" not in dataset(one_chunk(batch()))


def test_reference_path_puts_the_flange_force_on_the_flanging_wheel():
    """With flange contact the reference's flange force F (of the rails on the wheelset) goes
    to the flanging wheel: Q = (H + F)/2 − max(F, 0) left, (H + F)/2 − min(F, 0) right
    (contact.wheel_forces), so Q_L + Q_R = H still; flange_force_max is max |F|."""
    from tbi_taichi.assessment import _response_to_batch
    from tbi_taichi.solver.crossing import InstanceResponse

    train = _train_3d()
    W, n = train.n_wheelsets, 10
    rng = np.random.default_rng(4)
    load = np.broadcast_to(train.static_loads.reshape(W, 4), (n, W, 4)).copy()
    load[..., 2] += rng.normal(0, 5e3, (n, W))
    F = rng.normal(0, 2e4, (n, W))
    resp = InstanceResponse(time=np.arange(n) * 0.01, rail_load=load.reshape(n, 4 * W),
                            deck_disp=np.zeros((n, 1, 2)), deck_acc=np.zeros((n, 1, 2)),
                            carbody_acc=np.zeros((n, train.n_cars, 6)), flange_force=F)
    out = _response_to_batch([resp], train, cars=[], wheelsets=[2], dt=0.01)
    H = load[..., 2]
    q_left = 0.5 * (H + F) - np.maximum(F, 0.0)
    q_right = 0.5 * (H + F) - np.minimum(F, 0.0)
    np.testing.assert_allclose(out.wheel_force[0, :, 0, 1], np.stack([q_left, q_right], -1)[:, 2], rtol=1e-12)
    np.testing.assert_allclose(out.wheel_force[0, :, 0, 1].sum(axis=-1), H[:, 2], rtol=1e-12)
    np.testing.assert_allclose(out.lateral_force_max, [max(np.abs(q_left).max(), np.abs(q_right).max())], rtol=1e-12)
    np.testing.assert_allclose(out.wheelset_lateral_max, [np.abs(H).max()], rtol=1e-12)
    np.testing.assert_allclose(out.flange_force_max, [np.abs(F).max()], rtol=1e-12)


def test_train_starts_at_rest_on_a_straight_track(taichi_cpu):
    """run() fades the irregularity in over the first half of the approach
    (assessment.build_profiles): at t = 0 every wheel is on a straight track and the train at
    rest, so there is no start jolt; the rail forces grow from their static values as the front
    wheelset runs into the ramp."""
    from pathlib import Path

    import tbi_taichi
    from tbi_taichi.config import load_config

    here = Path(__file__).parent
    raw = {
        "analysis": {"speeds_kmh": [300], "vehicle_model": "3d", "backend": "cpu", "codes": [], "time_step": 1e-3,
                     "approach_length": 60.0},
        "bridge": {"span_lengths": [31.5], "beam_length": 32.6, "max_frequency_hz": 30.0,
                   "girder": box_girder(),
                   "track": {"offsets": [2.5], "loaded": [1], "rail_height": 1.64}},
        "train": {"file": str(here / "data" / "config" / "trains" / "two-cars-3d.toml")},
        "irregularity": {"spectrum": "german-low", "seed": 5},
        "outputs": {"points": [{"span": 1, "position": 0.5}], "cars": [1], "wheelsets": [1, 8], "histories": True},
    }
    ds = tbi_taichi.run(load_config(raw))
    assert ds.attrs["irregularity_fade_in_m"] == pytest.approx([-60.55, -30.55])
    Q = ds["wheel_force_y"].isel(speed=0, sample=0).values  # (wheelset, wheel, time)
    P = ds["wheel_force_z"].isel(speed=0, sample=0).values
    static = ds["static_wheel_load"].values
    # the first step: static loads exactly, no lateral force
    np.testing.assert_allclose(P[..., 0], static, rtol=1e-12)
    assert np.abs(Q[..., 0]).max() < 1e-9 * static.max()
    # the first 0.1 s (the front wheelset 8 m into the 30 m ramp): a small fraction of the run's peak
    early = slice(0, 100)
    assert np.abs(Q[..., early]).max() < 0.2 * np.nanmax(np.abs(Q))


def test_sperling_windows_cover_each_cars_own_passage_front_and_rear_alike():
    """Issue 14: windows counted from t = 0 dropped the rear cars' bridge passage in a partial
    last window (car 16 Wy 1.47 against car 2's 2.52 at 350 km/h). Each car here vibrates only
    while it is on the bridge, the same for every car: its windows follow its own passage, so
    front and rear cars get the same index, and the result says how the windows were laid."""
    from tbi_taichi.assessment import (
        SPERLING_PLACEMENT,
        add_sperling,
        car_passage,
        sperling_definitions,
    )

    dt, speed_kmh, f = 0.005, 216.0, 2.0  # 60 m/s
    ds = _sine_dataset([0.0, 0.0], f, seconds=14.0, dt=dt)
    ds = ds.assign_coords(speed=[speed_kmh])
    # a 120 m bridge; car 2's first wheelset 300 m behind car 1's: on the bridge 5 s later
    ds.attrs.update({"bridge_x_extent_m": [0.0, 120.0], "train_front_x0_m": -60.0,
                     "car_front_wheelset_offset_m": [0.0, 300.0], "car_rear_wheelset_offset_m": [20.0, 320.0]})
    t = ds["time"].values
    acc = np.zeros((1, 1, 2, t.size))
    for car in (1, 2):
        t0, t1 = car_passage(ds.attrs, car, speed_kmh / 3.6)
        on = (t >= t0) & (t < t1)
        acc[0, 0, car - 1, on] = 0.4 * np.sin(2 * np.pi * f * (t[on] - t0))
    ds["carbody_acc_z"] = (("speed", "sample", "car", "time"), acc)
    assert car_passage(ds.attrs, 2, 60.0) == pytest.approx((6.0, 8.33333), rel=1e-4)
    defs = sperling_definitions(["GBT5599-2019"])
    w = add_sperling(ds, defs)["sperling_z_per_car"].values[0, 0]
    # GB/T 5599 band-limits the whole record (0.4-40 Hz, zero phase) before the windows: the
    # filter's start and end transients reach the two passages differently, by 2e-4 here
    assert w[0] > 0 and w[1] == pytest.approx(w[0], rel=1e-3)
    assert add_sperling(ds, defs)["sperling_z"].attrs["window_placement"] == SPERLING_PLACEMENT
    # a record ending at 9 s: counted from t = 0, the rear car's passage (6.0-8.3 s) falls in
    # the partial second window, which was dropped
    cut = ds.isel(time=slice(0, int(9.0 / dt)))
    plain = cut.copy()
    plain.attrs = {k: v for k, v in cut.attrs.items() if not k.startswith(("bridge", "train", "car_"))}
    plain = add_sperling(plain, defs)
    assert plain["sperling_z"].attrs["window_placement"] == "windows from the record's start"
    placed = add_sperling(cut, defs)["sperling_z_per_car"].values[0, 0]
    # lost but for the band-pass's non-causal ringing into the first window: the old behaviour
    assert plain["sperling_z_per_car"].values[0, 0, 1] < 0.3 * placed[0]
    assert placed[1] == pytest.approx(placed[0], rel=1e-3)  # kept: end-aligned to its exit


def test_passage_slice_keeps_whole_windows_within_the_record():
    from tbi_taichi.assessment import passage_slice

    assert passage_slice(1000, 300, None) == slice(0, 900)
    assert passage_slice(1000, 300, (700, 950)) == slice(650, 950)  # one window ending at the exit
    assert passage_slice(1000, 300, (100, 200)) == slice(0, 300)  # reaches back, not before 0
    assert passage_slice(1000, 300, (100, 900)) == slice(0, 900)  # three windows over the passage
    assert passage_slice(200, 300, (0, 100)) == slice(0, 0)  # shorter than one window: nothing


def _copied_dataset(parts, **kw):
    """The dataset of the copying paths (merge into new arrays, scatter onto a new grid)."""
    import tbi_taichi.results as results

    grid_order = results._grid_order
    results._grid_order = lambda *a: None
    try:
        return dataset(parts, **kw)
    finally:
        results._grid_order = grid_order


def test_a_chunk_taken_without_copies_gives_the_same_dataset_bit_for_bit():
    # chunk_dataset merges its one chunk with reuse (NaN written past each end in place) and the
    # grid is a view where the instances fill it in order, ascending or descending (plan_chunks
    # orders a chunk fastest first): every variable the same, bit for bit, as through copies
    from tbi_taichi.results import _grid_order

    inst = expand_instances([200 / 3.6, 250 / 3.6], 1)
    for order in (inst, inst[::-1]):
        copied = _copied_dataset([(order, batch(seed=3))])
        b = batch(seed=3)
        instances, merged = merge_chunks([(order, b)], reuse=True)
        assert merged["carbody_acc"].base is b.carbody_acc  # no copy: NaN past its end in place
        assert np.isnan(b.carbody_acc[1, :, 40:]).all() and np.isfinite(b.carbody_acc[0]).all()
        assert _grid_order(instances, 2, 1) == ((1, 1) if order is inst else (-1, 1))
        reused = build_dataset(
            instances=instances, merged=merged, speeds_kmh=[200.0, 250.0], n_samples=1,
            point_labels=["span 1 @ 0.50"], history_cars=[0, 2], history_wheelsets=[0, 3],
            static_wheel_loads=np.arange(1, 9, dtype=float).reshape(4, 2) * 1e4,
            attrs={"vehicle_model": "3d", "time_step": 0.01, "max_frequency_hz": 30.0, "span_lengths_m": [31.5]},
            modes={"frequency_hz": np.array([6.4]), "kind": ["vertical"]})
        assert list(reused.data_vars) == list(copied.data_vars)
        for name in copied.variables:
            x, y = reused[name], copied[name]
            assert x.dims == y.dims and x.dtype == y.dtype, name
            assert np.ascontiguousarray(x.values).tobytes() == np.ascontiguousarray(y.values).tobytes(), name
    # two speeds of two samples each, speeds descending, samples ascending; a gap: no order
    grid = expand_instances([200 / 3.6, 250 / 3.6], 2)
    assert _grid_order(sorted(grid, key=lambda i: (-i.speed, i.index)), 2, 2) == (-1, 1)
    assert _grid_order(grid[:3], 2, 2) is None


def test_the_checksum_hashed_in_blocks_is_that_of_the_whole_bytes():
    # data_checksum feeds the values in blocks (no whole-variable copy): the digest must be the
    # one of the variable's C-order bytes with every NaN the one NaN, as written before
    import hashlib

    import xarray as xr

    from tbi_taichi import results

    rng = np.random.default_rng(4)
    big = rng.normal(size=(3, 2, results.HASH_BLOCK + 7))
    big[1, 0, 5] = -np.nan  # another NaN's bits
    ds = xr.Dataset({
        "big": (("a", "b", "t"), big),
        "strided": (("t2", "a"), big[0, 0, ::3][:, None].repeat(3, axis=1)[:, ::-1]),  # not contiguous
        "f32": (("a",), np.array([1.5, np.nan, 2.0], np.float32)),
        "flag": (("a",), np.array([True, False, True])),
        "count": (("a",), np.array([1, 2, 3])),
        "kind": (("a",), np.array(["vertical", "lateral", "torsional"])),
        "scalar": ((), 2.5),
    })
    h = hashlib.sha256()
    for name in sorted(map(str, ds.variables)):
        da = ds[name]
        h.update(f"{name}|{','.join(map(str, da.dims))}|{da.shape}|".encode())
        values = np.asarray(da.values)
        if values.dtype.kind in "OUS":
            h.update("\x1f".join(map(str, values.ravel())).encode("utf-8"))
            continue
        if values.dtype.kind == "b":
            values = values.astype(np.uint8)
        if values.dtype.kind == "f":
            values = np.where(np.isnan(values), np.nan, values)
        h.update(np.ascontiguousarray(values).tobytes())
    assert results.data_checksum(ds) == h.hexdigest()
