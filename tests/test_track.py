"""The track between wheel and deck (vehicle/track.py, issue 13 item 1) against closed forms.

* Hertz: Zhai's G for a conical tread against Hertz theory for a cone on the 0.3 m rail crown
  (contact ellipse of :func:`tbi_taichi.contact.hertz_ellipse`, approach δ = p0 b K(e)/E*,
  Johnson 1985 §4.2); the linearised spring is the slope of δ = G P^(2/3).
* Receptance: the lumped track (one mass-spring-damper) against the rail as an Euler beam on
  the smeared supports (Hetényi), of which it is the low-frequency limit, and both against
  the rail on its discrete supports (finite elements); the car's assembled matrices against
  the closed form of a wheel on Hertz spring and track.
* Jenkins et al. (1974): the P2 force of a wheelset over a dipped joint of total angle 2α,
  stepped by the solvers' own Newmark operators (packing.pack_train: W, Z), against
  P2 = P0 + 2αV √(Mu/(Mu+Mt)) (1 − Ct π / (4√(Kt (Mu+Mt)))) √(Kt Mu).
* The rail as a beam on its discrete supports (vehicle/rail_beam.py) with a wheel rolling over
  the joint through the Hertz law: P1 = P0 + 2αV √(k_H m_e/(1 + m_e/m_u)), m_e that of the
  continuously supported rail (closed form), and P2 from the same model.
"""

import math

import numpy as np
import pytest
from helpers import icelike_car

from tbi_taichi.vehicle.model import train_from_cars
from tbi_taichi.vehicle.track import (
    car_on_track,
    discrete_support_receptance,
    effective_track,
    hertz_compression,
    hertz_constant,
    hertz_stiffness,
    track_sets,
    train_on_track,
    winkler_receptance,
)
from tbi_taichi.verification.track_builders import (
    dip_history,
    dip_reference,
    hertz_dip,
    hertz_slope,
    hertz_theory_g,
    p2_forces,
)
from tbi_taichi.verification.track_builders import wheelset as _wheelset


@pytest.mark.parametrize("radius", [0.43, 0.46, 0.5])
def test_hertz_constant_of_conical_tread_against_hertz_theory(radius):
    """Zhai's empirical G = 4.57e-8 R^-0.149 against Hertz theory for the same contact: 6 %
    apart (5.18e-8 against 4.89e-8 at R = 0.43 m), within 8 %: his fit is over a range of
    rail-head shapes, ours the single 0.3 m crown of contact.py."""
    g_zhai = hertz_constant(radius, "conical")
    for load in (50e3, 70e3, 100e3):  # Hertz theory's G does not depend on the load
        g = hertz_theory_g(radius, load)
        assert g_zhai == pytest.approx(g, rel=0.08)
    assert hertz_theory_g(radius, 50e3) == pytest.approx(hertz_theory_g(radius, 100e3), rel=1e-9)


def test_linearised_contact_spring_is_the_slope_of_the_hertz_law():
    g = hertz_constant(0.46)
    for load in (40e3, 70e3, 90e3):
        assert hertz_stiffness(load, g) == pytest.approx(hertz_slope(load, g), rel=1e-6)
    # the static compression δ = G P^(2/3) at 70 kN: 0.072 mm for the worn tread of R = 0.46 m
    assert hertz_compression(70e3, g) == pytest.approx(g * 70e3 ** (2 / 3), rel=1e-15)


@pytest.mark.parametrize("name", track_sets())
def test_lumped_track_receptance_against_the_beam_on_supports(name):
    """The lumped track is the first-order expansion in ω of the Winkler beam's receptance:
    exact at ω = 0, within 1.2 % in modulus up to 60 Hz (the P2 band of a wheelset, 50 Hz
    here; measured 0.96 % slab, 0.42 % ballasted) and 2.5 % up to 80 Hz (1.9 %, 0.8 %). It
    does not hold near its own resonance (200-230 Hz; 12-14 % off at 150 Hz): the P1 force
    of a one-mass track, near 1 kHz, is 55-71 % too high (test_the_lumped_track_overestimates_p1)."""
    track = effective_track(name, 0.46)
    assert track.receptance(0.0).real == pytest.approx(winkler_receptance(name, 0.0).real, rel=1e-12)
    for f_max, tol in ((60.0, 0.012), (80.0, 0.025)):
        omega = 2 * math.pi * np.linspace(0.0, f_max, 61)
        lumped, beam = track.receptance(omega), winkler_receptance(name, omega)
        np.testing.assert_allclose(np.abs(lumped), np.abs(beam), rtol=tol)


@pytest.mark.parametrize("name", track_sets())
@pytest.mark.parametrize("over_support", [True, False])
def test_rail_on_discrete_supports_against_the_smeared_beam_and_the_lumped_track(name, over_support):
    """The rail as a beam on its discrete supports (finite elements, 60 bays; the mesh
    converged: 16 elements a bay change nothing to 1e-4) against the Winkler beam on the
    smeared supports: within 2 % up to 80 Hz, above a support and mid-bay (measured 0.6 %
    and 1.1 % slab; 0.4 % and 1.5 % ballasted, whose sleepers on the ballast then start to
    move on their own: 12 % at 150 Hz). And the lumped track the vehicle model uses against
    the discrete one: within 2.5 % up to 60 Hz, the wheelset's P2 band (measured 1.5 %, 0.8 %)."""
    omega = 2 * math.pi * np.linspace(0.0, 80.0, 9)
    discrete = discrete_support_receptance(name, omega, over_support)
    np.testing.assert_allclose(np.abs(discrete), np.abs(winkler_receptance(name, omega)), rtol=0.02)
    low = omega <= 2 * math.pi * 60.0
    lumped = effective_track(name, 0.46).receptance(omega[low])
    np.testing.assert_allclose(np.abs(lumped), np.abs(discrete[low]), rtol=0.025)


def test_assembled_wheel_receptance_against_closed_form():
    """The car's assembled matrices: a force on the wheel of a wheelset on the track moves it
    by 1/(−Mu ω² + 1/(1/k_H + α_t)), α_t the track's receptance (both wheels in parallel)."""
    mass, load = 2400.0, 140e3
    track = effective_track("ballasted", 0.46)
    car = car_on_track(_wheelset(mass, load), track)
    kh = 2 * track.contact_stiffness(load / 2)
    for f in (0.0, 10.0, 50.0, 200.0, 800.0):
        w = 2 * math.pi * f
        H = np.linalg.inv(car.K - w**2 * car.M + 1j * w * car.C)
        alpha_t = track.receptance(w) / 2.0
        expected = 1.0 / (-mass * w**2 + 1.0 / (1.0 / kh + alpha_t))
        assert H[0, 0] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("name", ["ballastless-slab", "ballasted"])
@pytest.mark.parametrize("speed", [30.0, 70.0])
def test_p2_force_over_a_dipped_joint_against_jenkins(name, speed):
    """P2 within 5 % of Jenkins et al.'s formula (measured: 0.7 % slab, 0.5 % ballasted).

    The formula is the closed form of the momentum exchange at the joint (the wheel's vertical
    velocity reverses by 2αV; wheelset and track mass then move together on K_t, C_t, the
    damping to first order): its force is that of the track spring, K_t t at the P2 peak. The
    wheel–rail force of the same motion is Mu/(Mu+Mt) of it (the track mass's inertia takes
    the rest); the two coincide where Mt ≪ Mu, as in Jenkins' use. Both are checked, the
    contact force after averaging out the P1 ringing over one period of the contact mode
    (which lowers the P2 peak by sinc(π T1/T2) ≈ 0.7 %); measured 2.3 % (slab), 0.4 %.
    """
    f = p2_forces(dip_history(name, speed), speed)
    assert abs(f.static_spring) < 1e-3 * f.p2  # on the slope: the entry transient has died out
    assert f.spring_peak == pytest.approx(f.p2, rel=0.05)
    assert f.contact_peak == pytest.approx(f.p2 * f.contact_share, rel=0.05)
    # the P1 force comes first, within the first quarter period of the P2 motion
    assert f.p1_time < 0.25 * f.t2


def test_corresponding_train_unchanged_and_track_train_rigid_body():
    """contact = "corresponding" leaves the cars as they were (the transform is not applied);
    a track car moved rigidly with its rails (u = 1 everywhere) puts no load on them, its
    feed-through for the impedance step is its rigid car's."""
    spec = icelike_car(2).model_copy(update={"wheelset": icelike_car().wheelset.model_copy(update={"radius": 0.46})})
    train = train_from_cars("t", [spec])
    on = train_on_track(train, "ballastless-slab")
    assert on.track == ("ballastless-slab", "worn") and train.track is None
    for rigid, car in zip(train.cars, on.cars, strict=True):
        assert car.n_free == rigid.n_free + 2 * rigid.n_wheels
        u = np.ones(car.n_inputs)
        x = np.linalg.solve(car.K, car.Kp @ u)
        assert np.abs(car.Dk @ x + car.Ek @ u).max() < 1e-6 * np.abs(car.static_load).max()
        np.testing.assert_array_equal(car.feedthrough_diag, rigid.feedthrough_diag)
        np.testing.assert_array_equal(rigid.feedthrough_diag[:, 0], np.diagonal(rigid.Ek))
        np.testing.assert_array_equal(car.static_load, rigid.static_load)


def _config(**analysis):
    from test_interhistory_vs_reference import three_span_config

    raw = three_span_config("inter-history")
    raw["analysis"].update(analysis)
    raw["train"] = {"name": "CRH380BL"}
    return raw


def test_config_contact_and_track_keys():
    from tbi_taichi.assessment import build_train
    from tbi_taichi.config import ConfigError, load_config

    assert load_config(_config()).analysis.contact == "corresponding"
    cfg = load_config({**_config(contact="track"), "track": {"type": "ballasted", "wheel_profile": "conical"}})
    train = build_train(cfg)
    assert train.track == ("ballasted", "conical")
    assert "track1.z" in train.cars[0].free_dofs
    assert build_train(load_config(_config())).track is None
    with pytest.raises(ConfigError, match=r"analysis\.contact: needs vehicle_model '2d' or '3d'"):
        load_config(_config(contact="track", vehicle_model="moving-force"))
    with pytest.raises(ConfigError, match=r"track: is read only with \[analysis\] contact = 'track'"):
        load_config({**_config(), "track": {"type": "ballasted"}})
    with pytest.raises(ConfigError, match=r"track\.type: must name a track set .*ballastless-slab, ballasted"):
        load_config({**_config(contact="track"), "track": {"type": "slab"}})
    with pytest.raises(ConfigError, match=r"analysis\.contact"):
        load_config(_config(contact="hertz"))


def test_corresponding_by_name_is_the_default_bit_for_bit(taichi_cpu):
    """contact = "corresponding" named gives the results of a config without the key, bit for
    bit (and those of the code before the track existed: checked against the main branch's
    code on 2D and 3D runs of both backends when the option came in, every variable equal)."""
    import tbi_taichi

    def small(**kw):
        raw = _config(speeds_kmh=[300.0], tolerance=3e-3, time_step=0.001, backend="cpu", **kw)
        raw["bridge"]["span_lengths"] = [31.5]
        raw["outputs"]["points"] = [{"span": 1, "position": 0.5}]
        return raw

    a, b = tbi_taichi.run(small()), tbi_taichi.run(small(contact="corresponding"))
    assert set(a.data_vars) == set(b.data_vars) and "wheel_contact_loss_time" not in a
    for name in a.data_vars:
        assert np.array_equal(a[name].values, b[name].values), name


# --------------------------------------------------------------------------------------------
# The nonlinear Hertz law of the reference solver: where the linearised contact holds

@pytest.mark.parametrize("alpha", [0.0025, 0.006])
def test_reference_hertz_law_against_an_independent_integration(alpha):
    """The reference solver's Hertz law (Newton in each Newmark step, 5e-5 s) against scipy's
    adaptive integration of the same wheelset and track over the first 0.1 s after a dipped
    joint. 2α = 5 mrad at 30 m/s keeps the wheel on the rail; 12 mrad lifts it after the P1
    impact. The peak force within 0.5 % (measured 0.2 %, 0.3 %), the time off the rail within
    3 steps (measured equal, 6.3 ms), the force after the P1 ringing (10 ms on) within 2.5 % of
    P0 (measured 0.7 %, 1.8 %). What differs is Newmark's period error on the 800 Hz ringing,
    second order: at 2.5e-5 s the largest difference falls from 2.0 % to 0.5 % (5 mrad) and
    from 6.3 % to 1.6 % of P0 (12 mrad)."""
    r = hertz_dip(alpha)
    assert r.reference.max() == pytest.approx(r.ivp.max(), rel=0.005)
    assert np.abs(r.reference - r.ivp)[r.late].max() < 0.025 * r.load
    assert abs(r.off_reference - r.off_ivp) <= 3 * r.dt
    if alpha > 0.005:
        assert r.off_reference > 20 * r.dt  # the wheel does leave the rail
    else:
        assert r.off_reference == 0.0


def test_where_the_linearised_contact_holds():
    """Linear against Hertz contact in the reference solver, a wheelset over dipped joints at
    30 m/s. 2α = 2 mrad (P1 1.36 P0): within 5 % of P0 throughout and 2 % after the P1 ringing
    (measured 4.1 %, 1.5 %). 5 mrad (P1 1.9 P0): the P1 peak within 3 % (1.90 against 1.94 P0)
    but the ringing after it 6 % of P0 apart (the Hertz spring stiffens under load, softens
    unloaded). 12 mrad: the linear force falls to −0.39 P0 where the Hertz wheel is off the
    rail (force 0), the linear tensile time 4.9 ms against 6.3 ms off the rail: the linear
    indicator says that a wheel lifts and roughly for how long, not the impact when it lands."""
    def both(alpha):
        _, _, load, t, lin = dip_reference(alpha, "linear")
        _, _, _, _, hertz = dip_reference(alpha, "hertz")
        window = (t > 0.0) & (t < 0.1)
        return load, t[window], lin[window], hertz[window]

    load, t, lin, hertz = both(0.001)
    assert np.abs(lin - hertz).max() < 0.05 * load
    assert np.abs(lin - hertz)[t > 0.01].max() < 0.02 * load
    load, t, lin, hertz = both(0.0025)
    assert lin.max() == pytest.approx(hertz.max(), rel=0.03)
    load, t, lin, hertz = both(0.006)
    dt = t[1] - t[0]
    assert lin.min() < -0.3 * load and hertz.min() >= -1e-6 * load
    tensile, off = (lin < 0).sum() * dt, (hertz <= 1e-6 * load).sum() * dt
    assert 0.5 * off < tensile < off


def test_run_on_the_track_writes_the_contact_results_and_checks_read_them(taichi_cpu):
    """A run with contact = "track": the contact-loss variables and the attributes that name
    the model, and the checks evaluate it (no attribute of the track may shadow an assessment
    input: "track" is the [assessment] one)."""
    from tbi_taichi.checks import evaluate

    import tbi_taichi
    from tbi_taichi.config import load_config

    raw = _config(speeds_kmh=[350.0], tolerance=3e-3, time_step=0.0005, backend="cpu", contact="track")
    raw["bridge"]["span_lengths"] = [31.5]
    raw["outputs"]["points"] = [{"span": 1, "position": 0.5}]
    raw["analysis"]["codes"] = ["TB10621-2014"]
    raw["assessment"] = {"design_speed_kmh": 350, "track": "ballastless"}
    cfg = load_config(raw)
    ds = tbi_taichi.run(cfg)
    loss = ds["wheel_contact_loss_time"]
    assert loss.dims == ("speed", "sample", "wheelset_all", "wheel") and loss.sizes["wheelset_all"] == 64
    assert float(ds["wheel_contact_loss_time_max"].max()) == float(loss.max())
    # P < 0 somewhere exactly where a wheel's time with P < 0 is positive: both over the whole
    # record (the checks' wheel_force_z_min covers each wheelset's passage over the bridge only)
    assert loss.attrs["window"] == ds["wheel_force_z_min_record"].attrs["window"]
    assert (float(ds["wheel_force_z_min_record"].min()) < 0) == (float(loss.max()) > 0)
    assert ds.attrs["contact_model"] == "track" and ds.attrs["track_structure"] == "ballastless-slab"
    assert float(ds["wheel_contact_force_min"].min()) == float(ds["wheel_force_z_min_record"].min())
    assert float(ds["wheel_contact_force_max"].max()) == float(ds["wheel_force_z_max_record"].max())
    assert ds["wheel_contact_force_min"].dims == loss.dims
    evaluate(ds, list(cfg.analysis.codes), inputs=cfg.assessment.inputs())


def _two_cars(**analysis):
    from tbi_taichi.vehicle.library import library_train

    raw = _config(speeds_kmh=[350.0], tolerance=3e-3, time_step=0.0005, backend="cpu", **analysis)
    raw["bridge"]["span_lengths"] = [31.5]
    raw["outputs"] = {"points": [{"span": 1, "position": 0.5}], "cars": [1], "wheelsets": [1]}
    cars = library_train("CRH380BL").cars[:2]
    raw["train"] = {"cars": [{k: v for k, v in c.model_dump(exclude_none=True).items() if k != "name"} for c in cars]}
    return raw


def test_hertz_law_through_the_reference_solver_of_a_run():
    """contact = "hertz" (reference solver only): the track with the Hertz law. Two CRH380BL
    cars (2D) over a 31.5 m span at 350 km/h on the German sample, where a wheel lifts: the
    Hertz wheel's force is never tensile, its unloading rate stops at 1 (off the rail 4.0 ms,
    the linear contact tensile 3.5 ms, its ΔP/P̄ 1.14); the largest wheel force, the car-body
    and deck accelerations within 3 % of the linearised contact's (measured 0.3 %, 0.02 %,
    0.2 %): a short lift changes little else."""
    import tbi_taichi
    from tbi_taichi.config import ConfigError, load_config

    with pytest.raises(ConfigError, match=r"analysis\.contact: needs solver = 'reference'"):
        load_config(_two_cars(contact="hertz"))
    hertz = tbi_taichi.run(_two_cars(contact="hertz", solver="reference"))
    linear = tbi_taichi.run(_two_cars(contact="track", solver="reference"))
    static = float(hertz["static_wheel_load"].min())
    assert float(hertz["wheel_force_z_min"].min()) > -1e-6 * static
    assert float(hertz["wheel_unloading_rate_max"].max()) == pytest.approx(1.0, abs=1e-6)
    assert float(linear["wheel_force_z_min"].min()) < 0
    assert hertz.attrs["contact_model"] == "hertz"
    lost_linear = float(linear["wheel_contact_loss_time_max"].max())
    lost_hertz = float(hertz["wheel_contact_loss_time_max"].max())
    assert 0 < lost_linear <= lost_hertz < 2 * lost_linear
    for name in ("wheel_force_z_max", "carbody_acc_z_max", "deck_acc_z_max"):
        assert float(hertz[name].max()) == pytest.approx(float(linear[name].max()), rel=0.03), name


# --------------------------------------------------------------------------------------------
# The rail as a beam on its discrete supports: P1 and P2 against Jenkins et al. (1974)


def test_continuous_rail_receptance_against_the_smeared_beam_and_its_euler_limit():
    """The continuously supported rail of the P1 reference: without sleepers it is the
    Winkler beam (the same closed form); with them it is the Winkler beam up to 60 Hz within
    2 % (measured 0.6 %: the sleeper moves with the rail there) and apart above, where the pads
    isolate the sleepers. Its Timoshenko form gives the Euler one when shear is stiff and
    rotary inertia nil (1e-6), and statically the finite-element shear-flexible beam
    (Przemieniecki's exact element, 1 cm elements) on the smeared springs (1e-4)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    import tbi_taichi.vehicle.rail_beam as rb

    omega = 2 * math.pi * np.linspace(0.0, 60.0, 13)
    np.testing.assert_allclose(rb.continuous_receptance("ballastless-slab", omega),
                               winkler_receptance("ballastless-slab", omega), rtol=1e-12)
    np.testing.assert_allclose(np.abs(rb.continuous_receptance("ballasted", omega)),
                               np.abs(winkler_receptance("ballasted", omega)), rtol=0.02)
    s, rail = rb._rail("ballastless-slab")
    stiff = dict(rail, shear_stiffness=1e16, second_moment=1e-12)
    w = 2 * math.pi * np.array([0.0, 100.0, 1000.0, 1500.0])
    np.testing.assert_allclose(rb._continuous(s, stiff, w, "timoshenko"), rb._continuous(s, stiff, w, "euler"),
                               rtol=1e-6)
    ei, sg, le, half = float(rail["bending_stiffness"]), float(rail["shear_stiffness"]), 0.01, 10.0
    phi = 12 * ei / (sg * le**2)
    ke = ei / (le**3 * (1 + phi)) * np.array([[12, 6 * le, -12, 6 * le],
                                              [6 * le, (4 + phi) * le**2, -6 * le, (2 - phi) * le**2],
                                              [-12, -6 * le, 12, -6 * le],
                                              [6 * le, (2 - phi) * le**2, -6 * le, (4 + phi) * le**2]])
    ne = int(2 * half / le)
    K = sp.lil_matrix((2 * ne + 2, 2 * ne + 2))
    for e in range(ne):
        K[2 * e:2 * e + 4, 2 * e:2 * e + 4] += ke
    kf = float(s["pad_stiffness"]) / float(s["support_spacing"])
    for j in range(ne + 1):
        K[2 * j, 2 * j] += kf * le * (0.5 if j in (0, ne) else 1.0)
    f = np.zeros(2 * ne + 2)
    f[ne] = 1.0  # the middle node's w (ne even)
    static = spsolve(K.tocsc(), f)[ne]
    assert static == pytest.approx(rb.continuous_receptance("ballastless-slab", [0.0], "timoshenko")[0].real, rel=1e-4)


def test_rail_beam_is_the_discrete_support_rail():
    """The rail of the time-domain model (sparse, vehicle/rail_beam.py) and the frequency-domain
    one of track.discrete_support_receptance (dense) are the same beam: equal receptances."""
    from tbi_taichi.vehicle.rail_beam import point_receptance, rail_beam

    omega = 2 * math.pi * np.array([0.0, 50.0, 900.0])
    for name in track_sets():
        beam = rail_beam(name, bays=20, elements_per_bay=4)
        for over in (True, False):
            x = (10 + (0 if over else 0.5)) * beam.spacing
            np.testing.assert_allclose(point_receptance(beam, x, omega),
                                       discrete_support_receptance(name, omega, over, bays=20, elements_per_bay=4),
                                       rtol=1e-9)


#: coarse but converged (the verify case shows it): 20 µs, 4 elements a bay change P1 by ≤ 0.1 %
_COARSE = dict(dt=2e-5, elements_per_bay=4)


def test_timoshenko_rail_beam_against_the_continuous_timoshenko_rail():
    """The Timoshenko rail on its discrete supports (Przemieniecki's element, the masses of its
    own shape functions) against the continuously supported Timoshenko rail (closed form):
    within 4.5 % up to 100 Hz above a support and mid-bay (measured −2.4 % and +3.9 %: shear
    makes the supports' discreteness show more than on the Euler rail's ±1.2 %), and the
    mesh converged at 1 kHz, at the pinned-pinned resonance (16 against 32 elements a bay,
    within 3 %; measured 2.2 %). A load inside an element adds the element's local compliance
    (its nodes held; mostly the shear's kink under the load), which makes the static
    receptance there exact: mid-element of a mesh equal to a node of one twice as fine (1e-10)."""
    from tbi_taichi.vehicle.rail_beam import continuous_receptance, point_receptance, rail_beam

    omega = 2 * math.pi * np.array([0.0, 100.0])
    for name in track_sets():
        ref = np.abs(continuous_receptance(name, omega, "timoshenko"))
        beam = rail_beam(name, bays=40, elements_per_bay=16, theory="timoshenko")
        for bay in (20.0, 20.5):
            np.testing.assert_allclose(np.abs(point_receptance(beam, bay * beam.spacing, omega)), ref, rtol=0.045)
        fine = rail_beam(name, bays=40, elements_per_bay=32, theory="timoshenko")
        w = 2 * math.pi * np.array([1000.0])
        assert abs(point_receptance(beam, 20.5 * beam.spacing, w)[0]) == pytest.approx(
            abs(point_receptance(fine, 20.5 * fine.spacing, w)[0]), rel=0.03)
        coarse, twice = (rail_beam(name, bays=40, elements_per_bay=n, theory="timoshenko") for n in (8, 16))
        x = (20.25 + 1 / 16) * coarse.spacing  # mid-element with 8 elements a bay, a node with 16
        static = point_receptance(coarse, x, [0.0])[0].real
        assert static == pytest.approx(point_receptance(twice, x, [0.0])[0].real, rel=1e-10)
        # without it the wheel would feel the rail 1 % stiffer mid-element than at a node
        assert static - coarse.local_compliance(x) < 0.995 * static


@pytest.mark.parametrize("name", ["ballastless-slab", "ballasted"])
@pytest.mark.parametrize("speed", [30.0, 70.0])
def test_p1_on_the_rail_beam_against_jenkins(name, speed):
    """P1 − P0 of a wheel (1.2 t, 70 kN) over a dipped joint (2α = 5 mrad) on the rail on its
    discrete supports, against Jenkins' P1 − P0 = 2αV √(k_H m_e/(1 + m_e/m_u)), m_e = 33 kg,
    the mass with which the formula gives the continuously supported rail's P1 (closed form).

    Linear contact (the formula's law) within 5 %, the joint mid-bay (measured −4.3 to −4.5 %)
    and above a support (+4.0 to +4.4 %): the discrete supports, near their pinned-pinned
    resonance at P1, against the smeared ones. The Hertz law stiffens under the P1 load (+3 %
    at 30 m/s, +6 % at 70 m/s, P1 1.5 and 2.1 P0): mid-bay within 5 % (measured −1.8 to
    +1.4 %, the two effects opposite), above a support within 12 % (+7.3 to +11.0 %, both the
    same way). The P1 peak comes 0.25-0.3 ms after the joint."""
    from tbi_taichi.verification.track_builders import beam_dip, beam_jenkins_p1

    p1 = beam_jenkins_p1(name, speed)
    for law, over, tol in (("linear", False, 0.05), ("linear", True, 0.05), ("hertz", False, 0.05),
                           ("hertz", True, 0.12)):
        r = beam_dip(name, speed, law, over, **_COARSE)
        assert r.p1 == pytest.approx(p1, rel=tol), (law, over)
        assert 0.2e-3 < r.p1_time < 0.4e-3


@pytest.mark.parametrize("name", ["ballastless-slab", "ballasted"])
def test_p1_on_the_timoshenko_rail_against_jenkins(name):
    """The Timoshenko rail (κGA = 245 MN): its P1 at 70 m/s, linear contact, against Jenkins'
    formula with the continuously supported Timoshenko rail's m_e (23 kg, against 33 kg for
    the Euler rail): within 8 % (measured −4.2 % mid-bay slab, −5.8 % ballasted; +7.1 %, +6.7 %
    above a support: the Timoshenko rail's pinned-pinned resonance, ≈1 kHz, lies in the P1
    band). Shear and rotary inertia lower the rail's P1 by 15-20 % against the Euler rail's."""
    from tbi_taichi.verification.track_builders import beam_dip, beam_jenkins_p1

    speed = 70.0
    p1 = beam_jenkins_p1(name, speed, theory="timoshenko")
    for over in (False, True):
        r = beam_dip(name, speed, "linear", over, dt=2e-5, elements_per_bay=8, theory="timoshenko")
        assert r.p1 == pytest.approx(p1, rel=0.08), over
        euler = beam_dip(name, speed, "linear", over, **_COARSE)
        assert 0.78 < r.p1 / euler.p1 < 0.9, over


@pytest.mark.parametrize("name", ["ballastless-slab", "ballasted"])
def test_p2_on_the_rail_beam_against_jenkins_and_the_lumped_track(name):
    """P2 from the same beam model, 70 m/s: the contact force averaged over a period of the
    contact mode, within half a P2 period, against Jenkins' P2 (with the lumped track's M_t,
    K_t, C_t) times m_u/(m_u + M_t), within 5 % with the linear contact (measured 4.6 % slab,
    0.9 % ballasted; the joint mid-bay); with the Hertz law against the wheel on the lumped
    track (the solver's model) within 3 % (measured 2.7 %, 1.7 %)."""
    from tbi_taichi.verification.track_builders import (
        JOINT_ALPHA,
        WHEEL_MASS,
        WHEEL_RADIUS,
        beam_dip,
        jenkins_p2,
    )

    speed = 70.0
    track = effective_track(name, WHEEL_RADIUS)
    p2, t2 = jenkins_p2(track, 2 * WHEEL_MASS, JOINT_ALPHA, speed)
    p2 /= 2  # one wheel
    share = WHEEL_MASS / (WHEEL_MASS + track.mass)
    assert beam_dip(name, speed, "linear", after=0.6 * t2, **_COARSE).p2 == pytest.approx(p2 * share, rel=0.05)
    lumped = p2_forces(dip_history(name, speed), speed).contact_peak / 2
    assert beam_dip(name, speed, "hertz", after=0.6 * t2, **_COARSE).p2 == pytest.approx(lumped, rel=0.03)


def test_the_lumped_track_overestimates_p1():
    """What ``contact = "track"`` gets wrong: the one-mass track's P1 (its mass M_t 67 kg
    slab, 88 kg ballasted a wheel, the low-frequency limit; the rail presents 33 kg at P1) against the beam's, linear contact both: 55 % too high
    on the slab, 71 % on the ballasted track (30 m/s; P2 it gets within 3 %, above)."""
    from tbi_taichi.verification.track_builders import beam_dip, lumped_p1

    for name, low, high in (("ballastless-slab", 1.45, 1.65), ("ballasted", 1.6, 1.8)):
        ratio = lumped_p1(name, 30.0) / beam_dip(name, 30.0, "linear", **_COARSE).p1
        assert low < ratio < high, (name, ratio)
