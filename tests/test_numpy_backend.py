"""The numpy twin's passes against the Taichi kernels, pass by pass, on the same arrays.

The vehicle pass of the numpy twin runs a linear car as a diagonal filter of its whole input
history, the modal integration as one complex first-order filter a mode: the same recurrences
as the kernels' step-by-step ones, so the two agree to round-off (1e-9 of each history's
peak), instance by instance, whatever the speeds (the 3D cars differ with speed), lengths of
the crossings and active instances. The bridge's modal history is a smooth made-up one: a
pass does not care where it comes from.
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from tbi_taichi.assessment import build_bridge
from tbi_taichi.config import load_config
from tbi_taichi.excitation.irregularity import generate_profiles
from tbi_taichi.solver import numpy_kernels
from tbi_taichi.solver.crossing import plan_crossing
from tbi_taichi.solver.interhistory import _speed_groups
from tbi_taichi.solver.packing import pack_bridge, pack_profiles, pack_train, sdof_recurrence
from tbi_taichi.vehicle.library import library_train
from tbi_taichi.vehicle.model import train_from_cars

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "crh380bl-10x32m.toml"
DT = 2e-3
SPEEDS_KMH = (250.0, 330.0, 290.0, 380.0)  # the third instance inactive
APPROACH = 30.0


@pytest.fixture(scope="module")
def bridge():
    raw = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    raw["analysis"].update(speeds_kmh=[300.0], codes=[], vehicle_model="2d", backend="cpu")
    raw["bridge"]["span_lengths"] = [31.5] * 2
    raw["bridge"].pop("piers", None)
    raw["bridge"].pop("foundation", None)
    raw["bridge"]["track"].update(offsets=[2.5], loaded=[1])  # off the girder axis: every mode moves the rails
    raw["outputs"] = {"points": [{"span": 1, "position": 0.5}]}
    raw.pop("assessment", None)
    raw["irregularity"].update(samples=1)
    return build_bridge(load_config(raw))


def _pass_arrays(train, bridge, dt=DT, speeds_kmh=SPEEDS_KMH):
    """The vehicle pass's arguments as :func:`.interhistory.solve_batch` builds them, with a
    smooth modal history and NaN in every output, so that what a pass leaves alone shows."""
    speeds = np.asarray(speeds_kmh) / 3.6
    trains, group_of = _speed_groups(train, speeds)
    packed = pack_train(trains, dt)
    nc = packed.rail_inputs
    pb = pack_bridge(bridge, 0, nc)
    x0, x1 = bridge.x_extent
    profiles = generate_profiles("german-low", x0 - 100.0, x1 + 200.0, 0.25, 1.0, 80.0,
                                 [np.random.SeedSequence(s) for s in (3, 4)])  # fmt: skip
    pp = pack_profiles(profiles, nc)
    crossings = [plan_crossing(v, dt, train.length_over_axles, bridge.x_extent, APPROACH) for v in speeds]
    n_steps = np.array([c.n_steps for c in crossings], dtype=np.int32)
    n, n_max, n_modes = speeds.size, int(n_steps.max()), pb.n_modes
    t = dt * np.arange(n_max)[None, :, None]
    rng = np.random.default_rng(11)
    w = rng.uniform(8.0, 60.0, n_modes)
    amp = 1e-3 * rng.uniform(0.2, 1.0, (n, 1, n_modes))
    ph = rng.uniform(0.0, 2 * np.pi, (n, 1, n_modes))
    slot = np.full(packed.n_cars, -1, dtype=np.int32)
    slot[[0, packed.n_cars - 1]] = [0, 1]
    active = np.ones(n, dtype=np.int32)
    active[2] = 0
    return dict(
        active=active, speed=speeds, n_steps=n_steps, profile_of=np.array([0, 1, 0, 1], dtype=np.int32),
        group_of=group_of, irr=pp.irr, irr_x0=pp.x0, irr_dx=pp.dx,
        seg_x0=pb.seg_x0, seg_x1=pb.seg_x1, seg_mode=pb.seg_mode, seg_coef=pb.seg_coef,
        q=amp * np.sin(w * t + ph), qd=amp * w * np.cos(w * t + ph), qdd=-amp * w**2 * np.sin(w * t + ph),
        car_op=packed.car_op, car_wheel0=packed.car_wheel0, wheel_offset=packed.wheel_offset, nwheel=packed.nwheel,
        mats=packed.mats, rail_inputs=nc, max_wheels=int(packed.nwheel.max()), in_registers=packed.in_registers,
        x_front0=crossings[0].x_front0, dt=dt, force=np.full((n, n_max, packed.n_inputs), np.nan),
        body_hist_slot=slot, body_hist=np.full((n, 2, n_max, 6), np.nan), body_max=np.full((n, packed.n_cars, 6), np.nan),
        flange_par=np.zeros((1, 3)),
        flange_dof=np.zeros((1, 1), dtype=np.int32), flange_hist=np.zeros((1, 1, 1)), has_flange=False,
    )  # fmt: skip


def _run(kernels, args):
    out = {k: (v.copy() if k in ("force", "body_hist", "body_max") else v) for k, v in args.items()}
    kernels.vehicle_pass(**out)
    return out


def _assert_passes_agree(a, b, args, body_rows=6):
    """Rail loads and car-body histories within 1e-9 of their peaks below each instance's
    n_steps; the same steps (none past n_steps, none of an inactive instance) written."""
    n_max = args["force"].shape[1]
    for name in ("force", "body_hist", "body_max"):
        x, y = a[name], b[name]
        if name != "force":
            x, y = x[..., :body_rows], y[..., :body_rows]
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        scale = np.nanmax(np.abs(x))
        assert scale > 0.0, name
        assert np.nanmax(np.abs(x - y)) <= 1e-9 * scale, name
    live = np.arange(n_max)[None, :] < (args["n_steps"] * args["active"])[:, None]
    assert not np.isnan(b["force"][live]).any() and np.isnan(b["force"][~live]).all()
    assert np.isnan(b["body_max"][args["active"] == 0]).all()


@pytest.fixture(scope="module")
def train_3d():
    return train_from_cars("CRH380BL, first cars", list(library_train("CRH380BL").cars)[:4], model="3d")


#: the numpy pass's rail motion takes its modal sums as one matrix product over every mode
#: (where segments have many active modes: the case study) or a wheel at a time over each
#: segment's active modes (this short bridge's few): both forms against the kernel
RAIL_SUMS = pytest.mark.parametrize("product_modes", [1, 1 << 30], ids=["modal-product", "per-wheel"])


@RAIL_SUMS
def test_3d_vehicle_pass_equals_the_kernel(taichi_cpu, bridge, train_3d, product_modes, monkeypatch):
    from tbi_taichi.solver import kernels

    monkeypatch.setattr(numpy_kernels, "_PRODUCT_MODES", product_modes)
    args = _pass_arrays(train_3d, bridge)
    assert args["rail_inputs"] == 4 and len(np.unique(args["n_steps"])) == 4
    taichi = _run(kernels, args)
    numpy_ = _run(numpy_kernels, args)
    _assert_passes_agree(taichi, numpy_, args)
    # the lateral channels are there: rail roll moments and lateral loads, lateral car-body rows
    assert np.nanmax(np.abs(numpy_["force"][:, :, 2::4])) > 1e3 and np.nanmax(numpy_["body_max"][..., 3:]) > 0.0


@RAIL_SUMS
def test_2d_vehicle_pass_equals_the_kernel(taichi_cpu, bridge, product_modes, monkeypatch):
    from tbi_taichi.solver import kernels

    monkeypatch.setattr(numpy_kernels, "_PRODUCT_MODES", product_modes)

    train = train_from_cars("CRH380BL, 2D", list(library_train("CRH380BL").cars)[:4])
    args = _pass_arrays(train, bridge)
    assert args["rail_inputs"] == 1 and args["in_registers"]  # the kernels' register form
    numpy_ = _run(numpy_kernels, args)
    # the register form writes the vertical car-body rows only; the twin's lateral ones are zero
    _assert_passes_agree(_run(kernels, args), numpy_, args, body_rows=3)
    live = args["active"] == 1
    assert not numpy_["body_max"][live, :, 3:].any()


def test_an_ill_conditioned_car_type_is_stepped(taichi_cpu, bridge, train_3d, monkeypatch):
    # no type passes a condition limit of zero: every instance takes the step-by-step path,
    # with the same result
    from tbi_taichi.solver import kernels

    monkeypatch.setattr(numpy_kernels, "_MAX_EIGVEC_COND", 0.0)
    monkeypatch.setattr(numpy_kernels, "_filters_cache", {})
    args = _pass_arrays(train_3d, bridge, speeds_kmh=(250.0, 330.0, 290.0, 380.0))
    args["n_steps"] = np.minimum(args["n_steps"], 400)  # the stepped path is slow: a short stretch
    assert not numpy_kernels._car_filters(args["mats"], DT, 4, None, None, False)["ok"].any()
    _assert_passes_agree(_run(kernels, args), _run(numpy_kernels, args), args)


def test_modal_load_equals_the_kernel(taichi_cpu, bridge, train_3d):
    from tbi_taichi.solver import kernels

    args = _pass_arrays(train_3d, bridge)
    numpy_kernels.vehicle_pass(**args)
    force = np.nan_to_num(args["force"])
    loads = []
    for k in (kernels, numpy_kernels):
        load = np.full(args["q"].shape, np.nan)
        k.modal_load(args["active"], args["speed"], args["n_steps"], args["seg_x0"], args["seg_x1"], args["seg_mode"],
                     args["seg_coef"], args["wheel_offset"], args["x_front0"], DT, force, load, 4)  # fmt: skip
        loads.append(load)
    np.testing.assert_array_equal(np.isnan(loads[0]), np.isnan(loads[1]))
    scale = np.nanmax(np.abs(loads[0]))
    assert scale > 0.0 and np.nanmax(np.abs(loads[0] - loads[1])) <= 1e-12 * scale


def test_modal_integration_is_the_exact_recurrence():
    # the recurrence q_{n+1} = A q + B q' + C F_n + D F_{n+1} (and q'), stepped here one step at
    # a time, against the numpy twin's filters; instances of different lengths, one inactive
    rng = np.random.default_rng(5)
    omega = np.array([7.3, 21.0, 55.0, 140.0, 900.0])
    zeta = np.array([0.02, 0.005, 0.05, 0.01, 0.3])
    dt, n_inst, n_max = 2e-3, 4, 1500
    rec = sdof_recurrence(omega, zeta, dt)
    load = np.cumsum(rng.normal(size=(n_inst, n_max, omega.size)), axis=1)  # a wandering load
    n_steps = np.array([n_max, 900, 1200, 40], dtype=np.int32)
    active = np.array([1, 1, 0, 1], dtype=np.int32)
    q, qd, qdd = (np.full(load.shape, np.nan) for _ in range(3))
    numpy_kernels.modal_integrate(active, n_steps, rec, 2 * zeta * omega, omega**2, load, q, qd, qdd)
    A, B, C, D, Ap, Bp, Cp, Dp = rec.T
    for i in range(n_inst):
        n = n_steps[i]
        if not active[i]:
            assert np.isnan(q[i]).all()
            continue
        x, v = np.zeros((n, omega.size)), np.zeros((n, omega.size))
        for k in range(1, n):
            x[k] = A * x[k - 1] + B * v[k - 1] + C * load[i, k - 1] + D * load[i, k]
            v[k] = Ap * x[k - 1] + Bp * v[k - 1] + Cp * load[i, k - 1] + Dp * load[i, k]
        a = load[i, :n] - 2 * zeta * omega * v - omega**2 * x
        for name, got, want in (("q", q, x), ("qd", qd, v), ("qdd", qdd, a)):
            peak = np.abs(want).max(axis=0)
            assert np.all(np.abs(got[i, :n] - want).max(axis=0) <= 1e-10 * peak), name
            assert np.isnan(got[i, n:]).all(), name  # nothing past n_steps


@pytest.mark.parametrize("model", ["3d", "2d"])
def test_a_pass_resumed_where_the_cars_reach_the_bridge_equals_one_from_rest(taichi_cpu, bridge, train_3d, model):
    """The Taichi pass with ``resume``: the first pass (mode 1) saves each car's state at its
    wheelsets' first rail-motion window step; a later pass (mode 2) on a different bridge
    motion resumes there. Against passes from rest on the same arrays, bit for bit: before the
    start step the bridge moves no wheelset (the table is zero there), so the earlier steps
    are the same ones, and a resumed pass must carry the state, the car-body peaks and, in
    3D, the last rail inputs that the next step reads, exactly."""
    from tbi_taichi.solver import kernels
    from tbi_taichi.solver.packing import rail_windows

    cars = list(library_train("CRH380BL").cars)[:4]
    train = train_3d if model == "3d" else train_from_cars("CRH380BL, first cars", cars, model="2d")
    args = _pass_arrays(train, bridge)
    first, n_window = rail_windows(args["speed"], args["n_steps"], float(args["seg_x0"][0]), float(args["seg_x1"][-1]),
                                   args["wheel_offset"], args["x_front0"], args["dt"])  # fmt: skip
    start = np.minimum.reduceat(first, args["car_wheel0"], axis=1).astype(np.int32)
    assert start.min() > 0  # every car starts on the approach: the resumed passes skip steps
    saved = np.zeros(start.shape + (kernels.car_state_size(args["mats"], args["in_registers"]),))
    nc = args["rail_inputs"]
    coef = kernels.mode_table(args["seg_mode"], args["seg_coef"], args["q"].shape[2])

    def table(scale):
        out = np.zeros((args["force"].shape[0], args["wheel_offset"].size, n_window, 3 * nc))
        kernels.rail_motion(args["active"], args["speed"], args["n_steps"], args["seg_x0"], args["seg_x1"], coef,
                            args["wheel_offset"], args["x_front0"], args["dt"], scale * args["q"], scale * args["qd"],
                            scale * args["qdd"], first, out, nc, 0)  # fmt: skip
        return out

    rigid, moving = table(0.0), table(1.0)
    assert np.abs(moving).max() > 0.0
    from_rest = {}
    for name, tab in (("rigid", rigid), ("moving", moving)):
        from_rest[name] = _run(kernels, dict(args, rail=(first, tab)))
    saving = _run(kernels, dict(args, rail=(first, rigid), resume=(start, saved, 1)))
    for name in ("force", "body_hist", "body_max"):
        np.testing.assert_array_equal(saving[name], from_rest["rigid"][name], err_msg=name)
    # the resumed pass writes from the start steps on; the saving pass's earlier steps stand
    resumed_all = {k: saving[k].copy() for k in ("force", "body_hist", "body_max")}
    resumed = _run(kernels, dict(args, rail=(first, moving), resume=(start, saved, 2), **resumed_all))
    for name in ("force", "body_hist", "body_max"):
        np.testing.assert_array_equal(resumed[name], from_rest["moving"][name], err_msg=name)
    assert not np.array_equal(from_rest["moving"]["force"], from_rest["rigid"]["force"])


@pytest.mark.parametrize("block", [4, None], ids=["blocks-of-4-modes", "one-block"])
def test_modal_load_in_blocks_and_with_the_vertical_modes_apart_equals_the_twin(taichi_cpu, bridge, train_3d, block):
    """The Taichi modal loads summed a block of modes a thread (several blocks here: the
    bridge's modes in blocks of 4, a block boundary inside the vertical-only modes or not) and
    with the modes that move the rail in z alone taking their z cubic only, against the numpy
    twin's products over every component of every mode: to round-off."""
    from tbi_taichi.solver import kernels

    args = _pass_arrays(train_3d, bridge)
    pb = pack_bridge(bridge, 0, 4)
    n_modes = args["q"].shape[2]
    assert 0 < pb.n_vertical < n_modes and n_modes > 4  # both kinds of mode, several blocks of 4
    numpy_kernels.vehicle_pass(**args)
    force = np.nan_to_num(args["force"])
    twin = np.full(args["q"].shape, np.nan)
    numpy_kernels.modal_load(args["active"], args["speed"], args["n_steps"], args["seg_x0"], args["seg_x1"],
                             args["seg_mode"], args["seg_coef"], args["wheel_offset"], args["x_front0"], DT, force,
                             twin, 4)  # fmt: skip
    load = np.full(args["q"].shape, np.nan)
    coef = kernels.mode_table(args["seg_mode"], args["seg_coef"], n_modes)
    kernels._modal_load(args["active"], args["speed"], args["n_steps"], args["seg_x0"], args["seg_x1"], coef,
                        args["wheel_offset"], args["x_front0"], DT, force, load, 4, pb.n_vertical,
                        block or kernels.mode_block(n_modes))  # fmt: skip
    np.testing.assert_array_equal(np.isnan(load), np.isnan(twin))
    scale = np.nanmax(np.abs(twin))
    assert scale > 0.0 and np.nanmax(np.abs(load - twin)) <= 1e-12 * scale
