"""The results contract: an ``xarray.Dataset`` of maxima per instance and chosen histories.

Names, dimensions and units follow ``bridge-toml.md`` (results.nc). Vertical quantities are
downward positive, lateral ones positive to the right in the running direction; maxima are of
absolute values. Wheel forces are per wheel as the solver gives them (in the vertical models
the two wheels of a wheelset share its force equally). The lateral variables (``*_y``, Q/P,
H) are written only for a model with lateral dynamics (3D): the vertical models have none, and
a zero would read as a computed value, so the checks say "not computed" instead.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from .contact import derailment_ratio

if TYPE_CHECKING:  # annotations only: reading a results file imports no solver
    from .batch import Instance
    from .solver.interhistory import BatchResult

WHEELS = ("left", "right")

#: optional per-instance maxima of the lateral models (BatchResult fields), None otherwise
LATERAL_MAXIMA = ("lateral_force_max", "derailment_max", "wheelset_lateral_max")


def _grid(values: np.ndarray, instances: list[Instance], n_speeds: int, n_samples: int,
          order: tuple[int, int] | None = None) -> np.ndarray:
    """Scatter per-instance values (first axis) onto a (speed, sample, ...) grid of floats, NaN
    where no instance is. ``order`` (:func:`_grid_order`): the instances are every cell of the
    grid in that order, so that the grid is a view of the values reshaped, float values not
    copied (a copy of a chunk's histories is fresh memory: seconds of system time at 41 speeds)."""
    if order is not None and values.shape[0] == n_speeds * n_samples:
        grid = values.astype(float, copy=False).reshape((n_speeds, n_samples) + values.shape[1:])
        return grid[::order[0], ::order[1]]
    out = np.full((n_speeds, n_samples) + values.shape[1:], np.nan)
    for inst, v in zip(instances, values, strict=False):
        out[inst.speed_index, inst.sample_index] = v
    return out


def _nan_past_ends(a: np.ndarray, n_steps: np.ndarray, time_axis: int, n_max: int) -> np.ndarray:
    """``a`` (instances first) up to ``n_max`` steps on ``time_axis``, NaN written in place past
    each instance's own ``n_steps``: the view :func:`merge_chunks` copies, without the copy."""
    index = [slice(None)] * a.ndim
    index[time_axis] = slice(0, n_max)
    out = a[tuple(index)]
    for k, n in enumerate(n_steps):
        tail = [k] + [slice(None)] * (a.ndim - 1)
        tail[time_axis] = slice(int(n), n_max)
        out[tuple(tail)] = np.nan
    return out


def _grid_order(instances: list[Instance], n_speeds: int, n_samples: int) -> tuple[int, int] | None:
    """(1 or -1, 1 or -1) where the instances are every cell of the (speed, sample) grid,
    speed-major, speeds and samples each ascending (1) or descending (-1), as a chunk's are
    (:func:`~tbi_taichi.assessment.plan_chunks` orders them fastest first); else ``None``."""
    if len(instances) != n_speeds * n_samples:
        return None
    speed = np.array([inst.speed_index for inst in instances]).reshape(n_speeds, n_samples)
    sample = np.array([inst.sample_index for inst in instances]).reshape(n_speeds, n_samples)
    for s in (1, -1):
        for m in (1, -1):
            if (speed == np.arange(n_speeds)[::s, None]).all() and (sample == np.arange(n_samples)[None, ::m]).all():
                return s, m
    return None


def merge_chunks(parts: list[tuple[list[Instance], BatchResult]], *, reuse: bool = False) -> tuple[list[Instance], dict]:
    """Concatenate chunk results along the instance axis (histories padded with NaN).

    ``reuse``: the histories of a single part are this call's to change (the solver's result of
    one chunk, which nothing reads after, as :func:`~tbi_taichi.assessment.chunk_dataset` has
    it): they are NaN-filled past each instance's end in place and taken as they are, not
    copied into new arrays (fresh memory, about 8 s of system time a GB on this project's VMs).
    """
    instances = [inst for chunk, _ in parts for inst in chunk]
    n_max = max(int(r.n_steps.max()) for _, r in parts)
    merged: dict = {}
    for name in ("n_steps", "iterations", "residual", "wheel_force_max", "wheel_force_min", "unloading_max",
                 "carbody_acc_max", "deck_peak"):
        merged[name] = np.concatenate([getattr(r, name) for _, r in parts])
    merged["converged"] = np.concatenate([np.ones(r.n_steps.size, dtype=bool) if r.converged is None else r.converged
                                          for _, r in parts])
    lateral = [bool(r.lateral) for _, r in parts]
    if len(set(lateral)) > 1:
        raise ValueError("merge_chunks: chunks of lateral and vertical models cannot be merged")
    merged["lateral"] = lateral[0]
    for name in LATERAL_MAXIMA:
        arrays = [getattr(r, name) for _, r in parts]
        # absent (None) in the vertical models: stays None, never zeros
        merged[name] = np.concatenate(arrays) if merged["lateral"] and all(a is not None for a in arrays) else None
    # flange contact is optional per car: a chunk without it has no flange force (0)
    flange = [getattr(r, "flange_force_max", None) for _, r in parts]
    for name in ("contact_loss_time", "contact_force_min", "contact_force_max"):  # contact = "track" only
        per_wheel = [getattr(r, name, None) for _, r in parts]
        merged[name] = None if any(x is None for x in per_wheel) else np.concatenate(per_wheel)
    merged["flange_force_max"] = None if all(f is None for f in flange) else np.concatenate(
        [np.zeros(r.n_steps.size) if f is None else f for f, (_, r) in zip(flange, parts, strict=True)])
    # the excitations' own results (wind_speed_max, ...): NaN for a chunk without them
    # (n_inst,) maxima, or (n_inst, n_steps) histories padded with NaN to the longest crossing
    extra = [getattr(r, "excitation_results", None) or {} for _, r in parts]

    def _padded(values, n_inst, ndim):
        v = np.full((n_inst,) + ((n_max,) if ndim == 2 else ()), np.nan)
        if values is not None:
            a = np.asarray(values, float)
            v[(slice(None), slice(0, a.shape[1])) if ndim == 2 else slice(None)] = a
        return v

    merged["excitation_results"] = {}
    for name in dict.fromkeys(k for e in extra for k in e):
        ndim = next(np.ndim(e[name][0]) for e in extra if name in e)
        merged["excitation_results"][name] = (
            np.concatenate([_padded(e[name][0] if name in e else None, r.n_steps.size, ndim)
                            for e, (_, r) in zip(extra, parts, strict=True)]),
            next(e[name][1] for e in extra if name in e))  # fmt: skip
    for name, time_axis in (("deck_disp", 1), ("deck_acc", 1), ("wheel_force", 1), ("carbody_acc", 2)):
        arrays = [getattr(r, name) for _, r in parts]
        if any(a is None for a in arrays):
            merged[name] = None
            continue
        if reuse and len(arrays) == 1 and arrays[0].shape[time_axis] >= n_max and arrays[0].flags.writeable:
            merged[name] = _nan_past_ends(arrays[0], parts[0][1].n_steps, time_axis, n_max)
            continue
        # one array for every chunk, NaN after each instance's own end: each instance's record
        # is copied once into it (not copied, padded and concatenated: three copies of the
        # largest arrays of the run)
        shape = list(arrays[0].shape)
        shape[0] = sum(a.shape[0] for a in arrays)
        shape[time_axis] = n_max
        out = np.full(shape, np.nan, dtype=np.result_type(*arrays))
        row = 0
        for (_chunk, r), a in zip(parts, arrays, strict=False):
            if a.shape[time_axis] > n_max or a.shape[1:time_axis] + a.shape[time_axis + 1:] != tuple(
                    shape[1:time_axis] + shape[time_axis + 1:]):
                raise ValueError(f"merge_chunks: {name} of shape {a.shape} does not fit {tuple(shape)}")
            for k, n in enumerate(r.n_steps):
                idx = [k] + [slice(None)] * (a.ndim - 1)
                idx[time_axis] = slice(0, int(n))
                out[(row + k,) + tuple(idx[1:])] = a[tuple(idx)]
            row += a.shape[0]
        merged[name] = out
    # the external loads' structure points (pier tops under an earthquake), where solved
    structure = [getattr(r, "structure_disp_max", None) for _, r in parts]
    merged["structure_disp_max"] = None if any(a is None for a in structure) else np.concatenate(structure)
    passage = [getattr(r, "wheel_passage_max", None) for _, r in parts]
    merged["wheel_passage_max"] = None if any(a is None for a in passage) else np.concatenate(passage)
    merged["time_step"] = parts[0][1].time_step
    merged["n_modes_used"] = parts[0][1].n_modes_used
    return instances, merged


def car_passage(attrs: dict, car: int, speed_ms: float) -> tuple[float, float] | None:
    """Times [s] at which car ``car`` (numbered from 1) is on the bridge: from its first
    wheelset onto the first bearing's x to its last wheelset past the last one; ``None`` for
    results written before these attributes (:func:`run_attrs`)."""
    keys = ("bridge_x_extent_m", "train_front_x0_m", "car_front_wheelset_offset_m", "car_rear_wheelset_offset_m")
    if any(k not in attrs for k in keys):
        return None
    x0, x1 = np.atleast_1d(attrs["bridge_x_extent_m"]).astype(float)
    front = float(attrs["train_front_x0_m"])
    first = float(np.atleast_1d(attrs["car_front_wheelset_offset_m"])[car - 1])
    last = float(np.atleast_1d(attrs["car_rear_wheelset_offset_m"])[car - 1])
    return (x0 - front + first) / speed_ms, (x1 - front + last) / speed_ms



def wheelset_passage(attrs: dict, wheelset: int, speed_ms: float) -> tuple[float, float] | None:
    """Times [s] at which wheelset ``wheelset`` (numbered from 1 along the train) is on the
    bridge: from the first bearing's x to the last one's; ``None`` for results written before
    the attributes (``wheelset_offset_m``: each wheelset behind the train's first)."""
    keys = ("bridge_x_extent_m", "train_front_x0_m", "wheelset_offset_m")
    if any(k not in attrs for k in keys):
        return None
    x0, x1 = np.atleast_1d(attrs["bridge_x_extent_m"]).astype(float)
    front = float(attrs["train_front_x0_m"])
    off = float(np.atleast_1d(attrs["wheelset_offset_m"])[wheelset - 1])
    return (x0 - front + off) / speed_ms, (x1 - front + off) / speed_ms


def wheelset_passage_steps(attrs: dict, speed_ms: float, n_steps: int, time_step: float,
                           n_wheelsets: int) -> np.ndarray:
    """(n_wheelsets, 2) the first and last step (inclusive) of each wheelset's passage
    (:func:`wheelset_passage`) within a crossing of ``n_steps``; (0, -1) where it has none:
    the steps :func:`_wheel_passage_maxima` takes, for the solvers' windowed maxima."""
    t = np.arange(int(n_steps)) * time_step
    out = np.tile(np.array([0, -1], dtype=np.int32), (n_wheelsets, 1))
    for w in range(n_wheelsets):
        t0, t1 = wheelset_passage(attrs, w + 1, speed_ms)
        on = np.flatnonzero((t >= t0) & (t <= t1))
        if on.size:
            out[w] = on[0], on[-1]
    return out


# What the wheel maxima cover (their ``window`` attribute) where the solver took them over the
# passages (BatchResult.wheel_passage_max) or every wheelset's history is kept: a wheelset's
# forces count while it is on the bridge, as a car's accelerations do (VEHICLE_WINDOW); over
# the whole record they also held the rigid, irregular approaches, whose length is a modelling
# choice (the maxima of the record are kept as ``*_record``).
WHEEL_WINDOW = "each wheelset's passage over the bridge (onto the first bearing to off the last)"

#: the wheel maxima of the results, (name, long name): over wheels, or wheelsets for H
WHEEL_MAXIMA = ("wheel_force_z_max", "wheel_force_z_min", "wheel_unloading_rate_max", "wheel_force_y_max",
                "derailment_coefficient_max", "wheelset_lateral_force_max")


def _wheel_passage_maxima(wf: np.ndarray, instances: list[Instance], static: np.ndarray, attrs: dict,
                          time_step: float, lateral: bool) -> dict[str, np.ndarray] | None:
    """The wheel maxima of :data:`WHEEL_MAXIMA` of each instance over each wheelset's passage
    (:func:`wheelset_passage`) from the wheel-force histories ``wf`` (n_inst, T, W, [P, Q],
    wheel) of every wheelset of the train, by the solvers' definitions: P max and min,
    (P̄ − P)/P̄ max over wheels, max |Q|, Q/P by :func:`~tbi_taichi.contact.derailment_ratio`,
    max |Q_L + Q_R| over wheelsets. (n_inst,) each; ``None`` without the attributes. One
    instance at a time: a chunk's histories of every wheelset are large."""
    if wheelset_passage(attrs, 1, 1.0) is None:
        return None
    names = WHEEL_MAXIMA if lateral else WHEEL_MAXIMA[:3]
    out = {name: np.full(len(instances), np.nan) for name in names}
    T, W = wf.shape[1], wf.shape[2]
    t = np.arange(T) * time_step
    for k, inst in enumerate(instances):
        P, Q = wf[k, :, :, 0, :], wf[k, :, :, 1, :]  # (T, W, wheel)
        on = np.zeros((T, W), dtype=bool)
        for w in range(W):
            t0, t1 = wheelset_passage(attrs, w + 1, inst.speed)
            on[:, w] = (t >= t0) & (t <= t1)
        on &= ~np.isnan(P).any(axis=-1)  # past the instance's end
        if not on.any():
            continue
        p = P[on]  # (n, wheel): every wheel on the bridge at every step
        out["wheel_force_z_max"][k] = p.max()
        out["wheel_force_z_min"][k] = p.min()
        out["wheel_unloading_rate_max"][k] = ((static[None] - P) / static[None])[on].max()
        if lateral:
            q = Q[on]
            out["wheel_force_y_max"][k] = np.abs(q).max()
            out["derailment_coefficient_max"][k] = derailment_ratio(p, q).max()
            out["wheelset_lateral_force_max"][k] = np.abs(q.sum(axis=-1)).max()
    return out


# What the car-body maxima cover (their ``window`` attribute): a car's accelerations count while
# it is on the bridge, from its first wheelset onto the first bearing to its last wheelset past
# the last one. Over the whole record they also held the run on the rigid, irregular approaches
# before and after the bridge, whose length is a modelling choice. Measured on three 31.5 m spans
# at 300 km/h (two 3D cars, German low, seed 7, the same track over the bridge for every approach:
# assessment.profile_frame): the car-body lateral peak over the record 0.844, 0.848, 0.850 and
# 1.094 m/s² for approaches of 20, 50, 100 and 300 m (the last 300 m past the bridge), over the
# passage 0.634, 0.626, 0.635 and 0.638; vertical over the passage 0.506-0.519.
VEHICLE_WINDOW = "each car's passage over the bridge (first wheelset onto the bridge to last wheelset off it)"
RECORD_WINDOW = "the whole record (approaches included)"


def _passage_maxima(ca: np.ndarray, attrs: dict, speeds_kmh: list[float], time_step: float) -> np.ndarray | None:
    """Max |a| of the car-body histories ``ca`` (S, M, C, T, points) of every car over each
    car's passage (:func:`car_passage`): (S, M, C, points); ``None`` without the attributes."""
    if car_passage(attrs, 1, 1.0) is None:
        return None
    t = np.arange(ca.shape[3]) * time_step
    out = np.full(ca.shape[:3] + ca.shape[4:], np.nan)
    for i, v in enumerate(speeds_kmh):
        for c in range(ca.shape[2]):
            t0, t1 = car_passage(attrs, c + 1, float(v) / 3.6)
            on = np.flatnonzero((t >= t0) & (t <= t1))  # one run of steps: t increases
            if on.size:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN: instances absent from a chunk's grid
                    # the passage's slice, not a masked copy of every history (seconds at 41 speeds)
                    out[i, :, c] = np.nanmax(np.abs(ca[i, :, c, on[0] : on[-1] + 1]), axis=1)
    return out


#: the car-body points the maxima cover, in the solvers' order (``carbody_acc_*_max_point``)
FLOOR_POINTS = ("car centre", "above bogie 1", "above bogie 2")
FLOOR_POINT_ATTRS = {
    "long_name": "car-body point of each car's maximum (its history is kept at the car centre only)",
    "flag_values": [0, 1, 2], "flag_meanings": "car_centre above_bogie_1 above_bogie_2",  # -1: not known
}


def governing_floor_point(points: np.ndarray) -> np.ndarray:
    """Index into :data:`FLOOR_POINTS` of the largest of each car's maxima at the car centre and
    above its bogies (last axis), -1 where none is known (an instance a chunk did not solve)."""
    points = np.asarray(points, float)
    unknown = np.isnan(points).all(axis=-1)
    out = np.where(np.isnan(points), -np.inf, points).argmax(axis=-1).astype(np.int8)
    out[unknown] = -1
    return out


def build_dataset(
    *,
    instances: list[Instance],
    merged: dict,
    speeds_kmh: list[float],
    n_samples: int,
    point_labels: list[str],
    history_cars: list[int],
    history_wheelsets: list[int],
    static_wheel_loads: np.ndarray,
    attrs: dict,
    modes: dict,
    variants: list[dict] | None = None,
    sample_labels: list[int] | None = None,
    n_piers: int = 0,
) -> xr.Dataset:
    """Assemble the contract's Dataset from merged batch results (car/wheelset numbers from 1).

    ``static_wheel_loads``: (n_wheelsets, 2) static P̄ of the left and right wheel of every
    wheelset of the train (``Train.static_wheel_loads``); ``merged["lateral"]`` adds the
    lateral variables.

    ``variants`` (one dict a bridge variant: ``scour_level``, ``frequency_hz``, ``kind``), given
    where the bridge has ``[bridge.scour]``: the per-instance variables get a leading
    ``variant`` dimension (see :func:`concat_variants`); ``modes`` is then not read.

    ``sample_labels``: the ``sample`` coordinate (default ``0..n_samples-1``) where the grid is
    a part of the run's (one chunk's samples; ``Instance.sample_index`` is then the position
    in this list, as ``speed_index`` is in ``speeds_kmh``).

    ``n_piers``: where the first 2·n_piers structure points of ``merged["structure_disp_max"]``
    are the pier tops' lateral then longitudinal displacement (an earthquake's,
    :mod:`tbi_taichi.excitation.earthquake`), ``pier_disp_y_max`` and ``pier_disp_x_max`` over
    ``pier`` (numbered from 1).
    """
    if variants is not None:
        parts = []
        for v, modes_v in enumerate(variants):
            mask = np.array([inst.variant_index == v for inst in instances])
            parts.append(build_dataset(
                instances=[inst for inst, m in zip(instances, mask, strict=True) if m],
                merged=_select_instances(merged, mask), speeds_kmh=speeds_kmh, n_samples=n_samples,
                point_labels=point_labels, history_cars=history_cars, history_wheelsets=history_wheelsets,
                static_wheel_loads=static_wheel_loads, attrs=attrs, modes=modes_v,
            ))
        return concat_variants(parts, [float(v["scour_level"]) for v in variants],
                               [v["frequency_hz"] for v in variants], [v["kind"] for v in variants])
    S, M = len(speeds_kmh), n_samples
    order = _grid_order(instances, S, M)
    g = lambda a: _grid(np.asarray(a), instances, S, M, order)  # noqa: E731
    coords = {
        "speed": ("speed", np.asarray(speeds_kmh, float), {"units": "km/h", "long_name": "train speed"}),
        "sample": ("sample", np.arange(M) if sample_labels is None else np.asarray(sample_labels, np.int64),
                   {"long_name": "irregularity sample"}),
        "point": ("point", list(point_labels)),
        "wheel": ("wheel", list(WHEELS)),
    }
    peak = g(merged["deck_peak"])  # (S, M, P, dir, [disp, acc])
    body = g(merged["carbody_acc_max"])  # (S, M, cars, 6): z at centre, bogie 1, bogie 2, then y
    body_record, window = body, RECORD_WINDOW
    if merged.get("carbody_acc") is not None and list(history_cars) == list(range(body.shape[2])):
        # every car's history (kept for a Sperling clause): the maxima over each car's passage
        over = _passage_maxima(g(merged["carbody_acc"]), attrs, speeds_kmh, merged["time_step"])
        if over is not None:
            body, window = over, VEHICLE_WINDOW
    lateral = bool(merged.get("lateral", False))
    static = np.asarray(static_wheel_loads, float).reshape(-1, 2)
    wheel_window, wheel_over = RECORD_WINDOW, None
    if merged.get("wheel_passage_max") is not None:
        # the solver's maxima over each wheelset's passage (BatchRequest.wheel_windows)
        wheel_over = {name: merged["wheel_passage_max"][:, k] for k, name in enumerate(WHEEL_MAXIMA)}
        wheel_window = WHEEL_WINDOW
    elif merged.get("wheel_force") is not None and list(history_wheelsets) == list(range(static.shape[0])):
        # every wheelset's history (kept while a wheel clause is checked): the maxima over each
        # wheelset's passage, the solvers' own maxima of the record kept as *_record
        wheel_over = _wheel_passage_maxima(merged["wheel_force"], instances, static, attrs, merged["time_step"], lateral)
        wheel_window = RECORD_WINDOW if wheel_over is None else WHEEL_WINDOW
    data = {
        "deck_disp_z_max": (("speed", "sample", "point"), peak[..., 0, 0], {"units": "m", "long_name": "deck vertical displacement, max |.|"}),
        "deck_acc_z_max": (("speed", "sample", "point"), peak[..., 0, 1], {"units": "m/s2", "long_name": "deck vertical acceleration, max |.| (modes up to max_frequency_hz)"}),
        "wheel_force_z_max": (("speed", "sample"), g(merged["wheel_force_max"]), {"units": "N", "long_name": "vertical wheel/rail force P, max over wheels"}),
        "wheel_force_z_min": (("speed", "sample"), g(merged["wheel_force_min"]), {"units": "N", "long_name": "vertical wheel/rail force P, min over wheels"}),
        "wheel_unloading_rate_max": (("speed", "sample"), g(merged["unloading_max"]), {"units": "1", "long_name": "wheel unloading rate (P_static - P)/P_static, max over wheels"}),
        "carbody_acc_z_max": (("speed", "sample"), body[..., :3].max(axis=(2, 3)), {"units": "m/s2", "long_name": "car-body vertical acceleration, max over cars and the points above the car centre and bogie centres"}),
        "carbody_acc_z_max_per_car": (("speed", "sample", "car_all"), body[..., :3].max(axis=3), {"units": "m/s2"}),
        "carbody_acc_z_max_record": (("speed", "sample"), body_record[..., :3].max(axis=(2, 3)), {"units": "m/s2", "window": RECORD_WINDOW}),
        "carbody_acc_z_max_point": (("speed", "sample", "car_all"), governing_floor_point(body[..., :3]), FLOOR_POINT_ATTRS),
        "iterations": (("speed", "sample"), g(merged["iterations"]), {"units": "1", "long_name": "inter-history iterations"}),
        "residual": (("speed", "sample"), g(merged["residual"]), {"units": "1", "long_name": "change in the last inter-history iteration, the largest of the dynamic rail loads (vertical, lateral, moments) and the deck histories at the output points"}),
        "converged": (("speed", "sample"), g(merged["converged"]).astype(bool), {"long_name": "met the tolerance within max_iterations"}),
        "n_steps": (("speed", "sample"), g(merged["n_steps"]), {"units": "1"}),
        "static_wheel_load": (("wheelset", "wheel"), static[history_wheelsets], {"units": "N", "long_name": "static vertical wheel load P_static"}),
        # the whole train's lightest axle: a limit that grows with the axle load (H <= 10 + P0/3)
        # is checked against the maximum over every wheelset, so it takes the smallest P0
        "static_axle_load_min": ((), float(static.sum(axis=1).min()), {"units": "N", "long_name": "smallest static axle load of the train"}),
    }
    if lateral:
        data.update({
            "deck_disp_y_max": (("speed", "sample", "point"), peak[..., 1, 0], {"units": "m", "long_name": "deck lateral displacement, max |.|"}),
            "deck_acc_y_max": (("speed", "sample", "point"), peak[..., 1, 1], {"units": "m/s2", "long_name": "deck lateral acceleration, max |.| (modes up to max_frequency_hz)"}),
            "wheel_force_y_max": (("speed", "sample"), g(merged["lateral_force_max"]), {"units": "N", "long_name": "lateral wheel/rail force Q, max |.| over wheels"}),
            "derailment_coefficient_max": (("speed", "sample"), g(merged["derailment_max"]), {"units": "1", "long_name": "derailment coefficient |Q|/P, max over wheels"}),
            "wheelset_lateral_force_max": (("speed", "sample"), g(merged["wheelset_lateral_max"]), {"units": "N", "long_name": "wheelset lateral force H, max |.| over wheelsets"}),
            "carbody_acc_y_max": (("speed", "sample"), body[..., 3:].max(axis=(2, 3)), {"units": "m/s2", "long_name": "car-body lateral acceleration, max over cars and the points above the car centre and bogie centres (on the floor where carbody.floor_height is given, else at the car-body CG height)"}),
            "carbody_acc_y_max_per_car": (("speed", "sample", "car_all"), body[..., 3:].max(axis=3), {"units": "m/s2"}),
            "carbody_acc_y_max_record": (("speed", "sample"), body_record[..., 3:].max(axis=(2, 3)), {"units": "m/s2", "window": RECORD_WINDOW}),
            "carbody_acc_y_max_point": (("speed", "sample", "car_all"), governing_floor_point(body[..., 3:]), FLOOR_POINT_ATTRS),
        })
    for name in ("carbody_acc_z_max", "carbody_acc_z_max_per_car", "carbody_acc_y_max", "carbody_acc_y_max_per_car"):
        if name in data:
            data[name][2]["window"] = window
        if merged.get("flange_force_max") is not None:
            data["flange_force_max"] = (("speed", "sample"), g(merged["flange_force_max"]), {"units": "N", "long_name": "flange contact force of the rails on a wheelset, max |.| (0: no flange contact)"})
    if n_piers and merged.get("structure_disp_max") is not None:
        tops = g(merged["structure_disp_max"])  # (S, M, n_extra)
        coords["pier"] = ("pier", np.arange(1, n_piers + 1))
        for name, rows, what in (("pier_disp_y_max", slice(0, n_piers), "lateral"),
                                 ("pier_disp_x_max", slice(n_piers, 2 * n_piers), "longitudinal")):
            data[name] = (("speed", "sample", "pier"), tops[..., rows],
                          {"units": "m", "long_name": f"pier-top {what} displacement relative to the ground at the "
                                                      "pier's base, max |.| over the crossing"})
    for name, (values, meta) in (merged.get("excitation_results") or {}).items():
        if values.ndim == 1:
            data[name] = (("speed", "sample"), g(values), dict(meta))
    for name in WHEEL_MAXIMA:
        if name not in data:
            continue
        dims, record, attrs_ = data[name]
        attrs_["window"] = wheel_window
        if wheel_over is not None:
            data[name] = (dims, g(wheel_over[name]), attrs_)
            data[f"{name}_record"] = (dims, record, {"units": attrs_["units"], "window": RECORD_WINDOW})
    if merged.get("contact_loss_time") is not None:  # contact = "track" (vehicle/track.py)
        loss = g(merged["contact_loss_time"])  # (S, M, wheelsets, 2)
        data["wheel_contact_loss_time"] = (("speed", "sample", "wheelset_all", "wheel"), loss, {
            "units": "s", "long_name": "time with a tensile force of the linearised wheel-rail contact (P < 0): "
            "the linear model's indicator of a wheel lifting, not a computed separation", "window": RECORD_WINDOW})
        data["wheel_contact_loss_time_max"] = (("speed", "sample"), loss.max(axis=(2, 3)), {
            "units": "s", "long_name": "wheel_contact_loss_time, max over wheels", "window": RECORD_WINDOW})
        for name, word in (("min", "smallest"), ("max", "largest")):
            data[f"wheel_contact_force_{name}"] = (("speed", "sample", "wheelset_all", "wheel"),
                                                   g(merged[f"contact_force_{name}"]), {
                "units": "N", "long_name": f"{word} vertical wheel-rail contact force P of each wheel",
                "window": RECORD_WINDOW})
        coords["wheelset_all"] = ("wheelset_all", np.arange(1, loss.shape[2] + 1))
    coords["car_all"] = ("car_all", np.arange(1, body.shape[2] + 1))
    coords["wheelset"] = ("wheelset", np.asarray(history_wheelsets, int) + 1)
    n_max = None
    if merged.get("deck_disp") is not None:
        dd = g(merged["deck_disp"])  # (S, M, T, P, 2)
        da = g(merged["deck_acc"])
        n_max = dd.shape[2]
        data["deck_disp_z"] = (("speed", "sample", "time", "point"), dd[..., 0], {"units": "m"})
        data["deck_acc_z"] = (("speed", "sample", "time", "point"), da[..., 0], {"units": "m/s2"})
        if lateral:
            data["deck_disp_y"] = (("speed", "sample", "time", "point"), dd[..., 1], {"units": "m"})
            data["deck_acc_y"] = (("speed", "sample", "time", "point"), da[..., 1], {"units": "m/s2"})
    if merged.get("wheel_force") is not None:
        wf = g(merged["wheel_force"])  # (S, M, T, W, [P, Q], wheel)
        n_max = wf.shape[2]
        dims = ("speed", "sample", "time", "wheelset", "wheel")
        data["wheel_force_z"] = (dims, wf[..., 0, :], {"units": "N", "long_name": "vertical wheel/rail force P"})
        if lateral:
            P, Q = wf[..., 0, :], wf[..., 1, :]
            data["wheel_force_y"] = (dims, Q, {"units": "N", "long_name": "lateral wheel/rail force Q"})
            # the contract's histories of the derived running-safety quantities (the maxima's
            # names without _max), by the solvers' rule for a lifted wheel
            data["derailment_coefficient"] = (dims, np.where(np.isnan(P) | np.isnan(Q), np.nan, derailment_ratio(P, Q)),
                                              {"units": "1", "long_name": "derailment coefficient |Q|/P"})
            data["wheelset_lateral_force"] = (dims[:-1], Q.sum(axis=-1), {"units": "N", "long_name": "wheelset lateral force H = Q_L + Q_R"})
    if merged.get("carbody_acc") is not None:
        ca = g(merged["carbody_acc"])  # (S, M, C, T, 6)
        n_max = ca.shape[3]
        data["carbody_acc_z"] = (("speed", "sample", "car", "time"), ca[..., 0], {"units": "m/s2", "long_name": "car-body vertical acceleration at the car centre"})
        if lateral:
            data["carbody_acc_y"] = (("speed", "sample", "car", "time"), ca[..., 3], {"units": "m/s2", "long_name": "car-body lateral acceleration at the car centre"})
        coords["car"] = ("car", np.asarray(history_cars, int) + 1)
    if n_max is not None:
        coords["time"] = ("time", np.arange(n_max) * merged["time_step"], {"units": "s"})
        # the excitations' histories, where the run keeps histories
        for name, (values, meta) in (merged.get("excitation_results") or {}).items():
            if values.ndim == 2 and values.shape[1] == n_max:
                data[name] = (("speed", "sample", "time"), g(values), dict(meta))
    data["mode_frequency_hz"] = (("variant", "mode"), modes["frequency_hz"][None, :], {"units": "Hz"})
    data["mode_kind"] = (("variant", "mode"), np.asarray(modes["kind"], dtype=object)[None, :])
    ds = xr.Dataset(
        {k: (v[0], v[1], v[2]) if len(v) == 3 else v for k, v in data.items()},
        coords={k: v for k, v in coords.items()},
        attrs=attrs,
    )
    # dimension order of the contract: instance dims first, then point/car/wheel…, then time
    for name in ("deck_disp_z", "deck_acc_z", "deck_disp_y", "deck_acc_y"):
        if name in ds:
            ds[name] = ds[name].transpose("speed", "sample", "point", "time")
    for name in ("wheel_force_z", "wheel_force_y", "derailment_coefficient"):
        if name in ds:
            ds[name] = ds[name].transpose("speed", "sample", "wheelset", "wheel", "time")
    if "wheelset_lateral_force" in ds:
        ds["wheelset_lateral_force"] = ds["wheelset_lateral_force"].transpose("speed", "sample", "wheelset", "time")
    return ds


def combine_chunks(parts: list[xr.Dataset], keys: list[list[tuple[int, int]]], speeds_kmh: list[float],
                   n_samples: int) -> xr.Dataset:
    """The Datasets of the chunks of one bridge variant (:func:`build_dataset` over each
    chunk's own speeds and samples) as one over every speed and sample of the run.

    ``keys``: the (speed index, sample) of every instance each chunk solved, whose values are
    taken from it (a chunk's grid may hold cells it did not solve, NaN). Histories are padded
    with NaN past each chunk's longest crossing (the time coordinate is one grid, so chunks
    align on it). Values are copied, never recomputed: the result is the same bit for bit
    however the run was chunked.
    """
    speeds = np.asarray(speeds_kmh, float)
    first = parts[0]
    per_instance = [n for n in first.data_vars if "speed" in first[n].dims]
    # the longest chunk's time coordinate (every chunk's is arange(n) · dt: the others are its start)
    times = [p["time"] for p in parts if "time" in p.coords]
    time = max(times, key=lambda t: t.size) if times else None
    # each variable's grid allocated once and every chunk's instances copied into it: the
    # run's largest arrays (the histories) are not stacked, concatenated, unstacked and
    # reindexed (copies of fresh memory, seconds of system time at 41 speeds)
    sizes = {**first.sizes, "speed": speeds.size, "sample": n_samples}
    if time is not None:
        sizes["time"] = time.size
    grids, filled = {}, {}
    for name in per_instance:
        da = first[name]
        kind = np.dtype(da.dtype).kind
        grids[name] = np.full([sizes[d] for d in da.dims], np.nan if kind in "fc" else 0, dtype=da.dtype)
        filled[name] = np.zeros((speeds.size, n_samples), dtype=bool)
    speed_at = {float(v): i for i, v in enumerate(speeds)}
    for ds, chunk_keys in zip(parts, keys, strict=True):
        s_of = {speed_at[float(v)]: k for k, v in enumerate(ds["speed"].values)}
        m_of = {int(m): k for k, m in enumerate(ds["sample"].values)}
        for name in per_instance:
            da = ds[name]
            dims = da.dims
            src = da.values
            for i, m in chunk_keys:
                at = {"speed": i, "sample": int(m)}
                from_ = {"speed": s_of[i], "sample": m_of[int(m)]}
                dst_index = tuple(at.get(d, slice(0, src.shape[k]) if d == "time" else slice(None))
                                  for k, d in enumerate(dims))
                src_index = tuple(from_.get(d, slice(None)) for d in dims)
                grids[name][dst_index] = src[src_index]
                filled[name][i, int(m)] = True
    out = first.drop_vars(per_instance).drop_dims([d for d in ("speed", "sample") if d in first.dims],
                                                   errors="ignore")
    if time is not None:
        out = out.drop_dims("time", errors="ignore")
    coords = {"speed": ("speed", speeds, first["speed"].attrs),
              "sample": ("sample", np.arange(n_samples), first["sample"].attrs)}
    if time is not None:
        coords["time"] = ("time", time.values, time.attrs)
    for name in per_instance:
        values = grids[name]
        if not filled[name].all() and values.dtype.kind not in "fc":
            # a cell no chunk solved: NaN, as a reindex gives it
            values = np.where(_cells(filled[name], first[name].dims), values, np.nan)
        out[name] = xr.Variable(first[name].dims, values, first[name].attrs)
    out = out.assign_coords({k: v for k, v in coords.items()})
    for name, coord in first.coords.items():
        if name not in out.coords and name not in ("speed", "sample", "time"):
            out = out.assign_coords({name: coord})
    # the variables in the order build_dataset gives them, every coordinate kept
    return out[list(first.data_vars)].assign_coords({k: v for k, v in out.coords.items()})


def _cells(filled: np.ndarray, dims: tuple) -> np.ndarray:
    """``filled`` (speed, sample) broadcast over a variable of ``dims`` (speed and sample first)."""
    return filled.reshape(filled.shape + (1,) * (len(dims) - 2))


def _select_instances(merged: dict, mask: np.ndarray) -> dict:
    """The merged results of the instances where ``mask`` holds (scalars kept)."""
    n = mask.size
    out = {}
    for name, value in merged.items():
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n:
            out[name] = value[mask]
        else:
            out[name] = value
    return out


def concat_variants(parts: list[xr.Dataset], scour_levels: list[float], frequencies: list, kinds: list) -> xr.Dataset:
    """One Dataset per bridge variant → one with a ``variant`` dimension (numbered from 1,
    coordinate ``scour_level``) on every per-instance variable, and every variant's modes as
    ``mode_frequency_hz`` / ``mode_kind`` over (variant, mode), padded with NaN / "" where a
    variant has fewer modes. Attributes are the first variant's."""
    out = _concat_per_instance([ds.drop_vars(["mode_frequency_hz", "mode_kind"]) for ds in parts], "variant")
    n_modes = max(len(k) for k in kinds)
    freq = np.full((len(parts), n_modes), np.nan)
    kind = np.full((len(parts), n_modes), "", dtype=object)
    for v, (f, k) in enumerate(zip(frequencies, kinds, strict=True)):
        freq[v, : len(f)] = f
        kind[v, : len(k)] = list(k)
    out["mode_frequency_hz"] = (("variant", "mode"), freq, {"units": "Hz"})
    out["mode_kind"] = (("variant", "mode"), kind)
    return out.assign_coords(
        variant=("variant", np.arange(1, len(parts) + 1), {"long_name": "bridge variant"}),
        scour_level=("variant", np.asarray(scour_levels, float),
                     {"units": "1", "long_name": "fraction of the foundation's lateral stiffness lost"}),
    )



def _concat_per_instance(parts: list[xr.Dataset], dim: str) -> xr.Dataset:
    """``parts`` along a new leading ``dim`` on every per-instance variable (those over
    ``speed``); the run's other variables and the attributes are the first part's."""
    per_instance = []
    for ds in parts:
        for name in list(ds.data_vars):
            if "speed" in ds[name].dims:
                ds[name] = ds[name].expand_dims(dim)
        per_instance.append(ds)
    return xr.concat(per_instance, dim=dim, data_vars="minimal", coords="minimal", compat="override",
                     join="outer", combine_attrs="override")

def concat_records(parts: list[xr.Dataset], records: list) -> xr.Dataset:
    """One Dataset per earthquake record (a record at one arrival time) → one with a leading
    ``record`` dimension (numbered from 1) on every per-instance variable, and the
    coordinates ``record_name``, ``arrival_time`` [s] and ``record_pga`` [m/s²] over it
    (``records``: :class:`~tbi_taichi.excitation.earthquake.SupportRecord` each). Attributes
    are the first record's."""
    out = _concat_per_instance(parts, "record")
    return out.assign_coords(
        record=("record", np.arange(1, len(parts) + 1), {"long_name": "earthquake record at one arrival time"}),
        record_name=("record", [r.motion.name for r in records]),
        arrival_time=("record", np.array([r.arrival_time for r in records], float),
                      {"units": "s", "long_name": "strong motion's start after the first axle reaches the bridge"}),
        record_pga=("record", np.array([r.motion.pga for r in records], float),
                    {"units": "m/s2", "long_name": "peak ground acceleration of the record as run"}),
    )


CHECKSUM_ATTR = "data_sha256"


class DamagedResults(ValueError):
    """A results file whose data do not match the checksum written with them."""


#: elements of a variable hashed at a time (1 MiB of f64): a variable is never copied whole
HASH_BLOCK = 1 << 17


def _c_order_blocks(values: np.ndarray, size: int):
    """Consecutive parts of ``values`` whose C-order bytes, one after the other, are those of
    ``values``: along the leading axes until a part holds at most ``size`` elements (a row
    longer than that in pieces)."""
    if values.ndim == 0 or values.size <= size:
        yield values
    elif values.ndim == 1:
        for start in range(0, values.size, size):
            yield values[start:start + size]
    else:
        for part in values:
            yield from _c_order_blocks(part, size)


def _hash_variable(h, da: xr.DataArray) -> None:
    """Feed the values of a variable to ``h`` as hashed: strings joined, booleans as bytes,
    every NaN the one NaN (NetCDF's fill value reads back as NaN whatever NaN was written).
    Numbers go in blocks of :data:`HASH_BLOCK` elements, the bytes of the whole in C order:
    whole-variable copies (NaN replaced, made contiguous, as bytes) of a run's histories are
    fresh memory, seconds of system time at 41 speeds."""
    values = np.asarray(da.values)
    if values.dtype.kind in "OUS":
        h.update("\x1f".join(map(str, values.ravel())).encode("utf-8"))
        return
    for block in _c_order_blocks(values, HASH_BLOCK):
        if block.dtype.kind == "b":
            block = block.astype(np.uint8)
        elif block.dtype.kind == "f":
            block = np.where(np.isnan(block), np.nan, block)
        h.update(np.ascontiguousarray(block).data)


def data_checksum(ds: xr.Dataset) -> str:
    """SHA-256 over every variable (data and coordinates, by name): name, dimensions and
    values, so that a changed value, a lost variable or a flipped bit shows on load."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(map(str, ds.variables)):
        da = ds[name]
        h.update(f"{name}|{','.join(map(str, da.dims))}|{da.shape}|".encode())
        _hash_variable(h, da)
    return h.hexdigest()


def save_dataset(ds: xr.Dataset, path) -> None:
    """Write NetCDF; attributes that NetCDF cannot hold (lists of str, bools) are encoded,
    and the checksum of the data (:func:`data_checksum`) is written with them.

    Atomically: the file is written beside ``path`` under a temporary name, synced and renamed
    onto it, so that ``path`` is a whole results file or is not there (a run interrupted or
    killed while saving leaves no half-written file under the results' name; the temporary
    one is removed where the process lives to do it)."""
    out = ds.copy()
    for k, v in list(out.attrs.items()):
        if isinstance(v, bool):
            out.attrs[k] = int(v)
        elif isinstance(v, (list, tuple)) and v and isinstance(v[0], str):
            out.attrs[k] = " ".join(v)
        elif v is None:
            del out.attrs[k]
    for name in out.data_vars:
        if out[name].dtype == object:
            out[name] = out[name].astype(str)
    out.attrs[CHECKSUM_ATTR] = data_checksum(out)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        out.to_netcdf(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # KeyboardInterrupt too: no temporary file left behind
        tmp.unlink(missing_ok=True)
        raise


def load_dataset(path) -> xr.Dataset:
    """Read a results file, checking its data against the checksum written with them
    (:class:`DamagedResults` naming the file where they differ; files written before the
    checksum are read as they are)."""
    with xr.open_dataset(path) as opened:  # closed again: a file left open is one HDF5 handle more
        ds = opened.load()
    want = ds.attrs.pop(CHECKSUM_ATTR, None)
    if want is not None and data_checksum(ds) != want:
        raise DamagedResults(f"{path}: the results file is damaged: its data do not match the checksum "
                             f"written with them ({CHECKSUM_ATTR}); solve again or restore the file")
    if isinstance(ds.attrs.get("mode_kinds"), str):
        ds.attrs["mode_kinds"] = ds.attrs["mode_kinds"].split()
    return ds
