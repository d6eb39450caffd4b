"""The 3D car's speed-independent frame is built once per car data and reused across speeds.

:func:`tbi_taichi.vehicle.car3d.car3d` splits the build into a cached frame (assembly, Guyan
reduction, static equilibrium, creep coefficients, the suspension part of every matrix) and
the creep terms of one speed. Checked here: a build through a warm cache (filled at another
speed) is bit for bit the build from scratch; nothing a caller does to a returned car reaches
the cache; the frame is built once per car data however many speeds a train is asked for; the
error messages are those of the unsplit build.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tbi_taichi.vehicle import car3d as c3
from tbi_taichi.vehicle.library import library_train
from tbi_taichi.vehicle.model import train_from_cars

SPEEDS = (250 / 3.6, 350 / 3.6)  # m/s
WARM_SPEED = 50.0  # fills the cache before the speeds compared


def _cars():
    bl = library_train("CRH380BL").cars
    return {
        "CRH380BL motor": bl[0],
        "CRH380BL trailer": bl[1],
        "ICE3 head": library_train("ICE3").cars[0],
        "CRH380A motor": library_train("CRH380A").cars[1],
    }


@pytest.fixture(autouse=True)
def _fresh_cache():
    c3.clear_frame_cache()
    yield
    c3.clear_frame_cache()


def _assert_bit_identical(a, b, what: str) -> None:
    """Every field of two dataclasses equal; arrays equal byte for byte (signed zeros too)."""
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        xs = x if isinstance(x, tuple) and x and isinstance(x[0], np.ndarray) else (x,)
        ys = y if isinstance(y, tuple) and y and isinstance(y[0], np.ndarray) else (y,)
        assert len(xs) == len(ys), (what, f.name)
        for u, v in zip(xs, ys, strict=True):
            if isinstance(u, np.ndarray):
                assert isinstance(v, np.ndarray), (what, f.name)
                assert u.dtype == v.dtype and u.shape == v.shape, (what, f.name)
                assert np.array_equal(u, v) and u.tobytes() == v.tobytes(), (what, f.name)
            else:
                assert u == v, (what, f.name)


def _from_scratch(spec, speed):
    """The car built without the cache (a frame of its own)."""
    return c3._assemble(c3._build_frame(spec), spec.name or "car", speed)


@pytest.mark.parametrize("label", list(_cars()))
def test_cached_build_is_bit_identical_to_a_build_from_scratch(label):
    spec = _cars()[label]
    c3.car3d(spec, WARM_SPEED)  # the frame now comes from the cache, filled at another speed
    for v in SPEEDS:
        cached, fresh = c3.car3d(spec, v), _from_scratch(spec, v)
        _assert_bit_identical(cached, fresh, f"{label} at {v} m/s")
        _assert_bit_identical(cached.solver_form(), fresh.solver_form(), f"{label} at {v} m/s, solver form")
        assert cached.speed == v
    # and a cold build (empty cache) is the same again
    c3.clear_frame_cache()
    _assert_bit_identical(c3.car3d(spec, SPEEDS[0]), _from_scratch(spec, SPEEDS[0]), f"{label}, cold")


def test_the_speed_dependent_part_is_only_the_creep_terms():
    spec = _cars()["CRH380BL trailer"]
    a, b = (c3.car3d(spec, v) for v in SPEEDS)
    for name in ("M", "Mp", "Da", "Ea", "static_wheel_force", "body_acc", "wheel_x", "suspension_C", "suspension_K"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.C, b.C)  # creep damping ∝ 1/V
    assert np.allclose((a.C - a.suspension_C) * SPEEDS[0], (b.C - b.suspension_C) * SPEEDS[1], rtol=1e-12, atol=0)


def test_callers_cannot_reach_the_cached_frame():
    spec = _cars()["CRH380BL motor"]
    v = SPEEDS[0]
    reference = _from_scratch(spec, v)
    car = c3.car3d(spec, v)
    form = car.solver_form()
    for obj in (car, form):  # scribble over every array handed out
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            for arr in value if isinstance(value, tuple) else (value,):
                if isinstance(arr, np.ndarray):
                    assert arr.flags.writeable, f.name  # the caller's own arrays
                    arr[...] = 12345.0
    _assert_bit_identical(c3.car3d(spec, v), reference, "after mutating a returned car")
    # the frame itself is read-only
    frame = c3._cached_frame(spec)
    arrays = [getattr(frame, f.name) for f in dataclasses.fields(frame)]
    arrays = [a for a in arrays if isinstance(a, np.ndarray)] + list(frame.react.values())
    assert arrays and not any(a.flags.writeable for a in arrays)
    with pytest.raises(ValueError, match="read-only"):
        frame.Mff[0, 0] = 0.0
    # a train's cars likewise
    train = train_from_cars("CRH380BL", library_train("CRH380BL").cars, "3d")
    t1 = train.at_speed(v)
    t1.cars[0].K[...] = 0.0
    t1.cars[0].Dk[...] = 0.0
    _assert_bit_identical(train.at_speed(v).cars[0], reference.solver_form(), "after mutating a train's car")


def test_the_frame_is_built_once_per_car_data_for_64_speeds(monkeypatch):
    built = []
    original = c3._build_frame

    def spy(spec):
        built.append(c3._frame_key(spec))
        return original(spec)

    monkeypatch.setattr(c3, "_build_frame", spy)
    specs = library_train("CRH380BL").cars
    train = train_from_cars("CRH380BL", specs, "3d")  # builds the train at 100 m/s
    distinct = {c3._frame_key(s) for s in train.specs}
    assert len(built) == len(set(built)) == len(distinct)
    assert len(distinct) < len({s for s in train.specs})  # names alone do not make a new frame
    speeds = np.linspace(200.0, 400.0, 64) / 3.6
    first = [train.at_speed(v) for v in speeds]
    second = [train.at_speed(v) for v in speeds]
    assert len(built) == len(distinct)  # no rebuild for any speed
    for t in (first[7], second[7]):
        assert t.speed == speeds[7]
        assert [c.name for c in t.cars] == [s.name or "car" for s in train.specs]
    for a, b in zip(first[7].cars, second[7].cars, strict=True):
        _assert_bit_identical(a, b, "a speed asked twice")
    # each car of the train is its own car3d at that speed (shared frames, own names)
    for spec, car in zip(train.specs, first[7].cars, strict=True):
        _assert_bit_identical(car, _from_scratch(spec, speeds[7]).solver_form(), spec.name)


def test_error_messages_are_unchanged_and_not_cached():
    spec = _cars()["CRH380BL motor"]
    bad = spec.model_copy(update={"wheelset": spec.wheelset.model_copy(update={"conicity": None})})
    label = spec.name
    with pytest.raises(ValueError) as err:
        c3.car3d(bad, 50.0)
    assert str(err.value) == f"3D car {label!r}: wheelset.conicity: missing; the 3D model needs this key"
    for v in (0.0, -3.0, float("nan"), float("inf")):
        with pytest.raises(ValueError) as err:
            c3.car3d(spec, v)
        assert str(err.value) == f"3D car {label!r}: speed = {v!r} m/s, expected a positive number"
    with pytest.raises(ValueError) as err:
        c3.car3d(spec, 0.0, name="mine")
    assert str(err.value) == "3D car 'mine': speed = 0.0 m/s, expected a positive number"
    assert c3.frames_cached() == 0  # nothing was built for the failed calls
    c3.car3d(spec, 50.0)
    assert c3.frames_cached() == 1


def test_the_cache_is_bounded():
    spec = _cars()["CRH380BL trailer"]
    for k in range(c3.FRAME_CACHE_SIZE + 5):
        variant = spec.model_copy(update={"wheelbase": spec.wheelbase + 1e-3 * k})
        c3.car3d(variant, 80.0)
    assert c3.frames_cached() == c3.FRAME_CACHE_SIZE
