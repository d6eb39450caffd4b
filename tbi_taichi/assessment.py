"""``run()``: config → models → batch plan → solver → results (the one-way data flow)."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import xarray as xr

from . import __version__
from .batch import (
    CPU_CHUNK_BYTES,
    CPU_MAX_CHUNK,
    GPU_MAX_CHUNK,
    Instance,
    chunk_instances,
    expand_instances,
    memory_budget_bytes,
    sample_seeds,
)
from .bridge.modal import ModalBridge
from .results import car_passage
from .solver.backend import Backend
from .solver.backend import init as init_backend
from .solver.crossing import InstanceResponse
from .solver.interhistory import ArrayPool, BatchRequest, BatchResult, solve_batch
from .vehicle.model import Train, train_as_moving_forces, train_from_axles, train_from_cars

PROFILE_STEP = 0.05  # m; grid of the irregularity samples (20 points on the shortest 1 m wave)


@dataclass
class Models:
    """What the solver needs of a config: the train, every bridge variant, and the recipe of
    the irregularity samples (each generated when a chunk needs it: a worker of a Monte Carlo
    run holds the few samples of its chunk, not all of them)."""

    train: Train
    bridge: ModalBridge
    profiles_for: Callable[[list[int]], list]  # sample indices → their TrackProfiles
    speeds_ms: list[float]
    n_samples: int = 1
    # every bridge variant (scour levels), the first is ``bridge``; empty means [bridge]
    variants: list[ModalBridge] = field(default_factory=list)
    # earthquake records × arrival times (the ``record`` dimension); 1 without [earthquake]
    n_records: int = 1

    @property
    def bridges(self) -> list[ModalBridge]:
        return self.variants or [self.bridge]

    @property
    def profiles(self) -> list:
        """Every sample's profile (all ``n_samples`` of them: for scripts that need them all)."""
        return self.profiles_for(list(range(self.n_samples)))


def build_train(cfg) -> Train:
    """The train of the config in the vehicle model it asks for.

    A 3D train is built at the first speed of the run (its linear form depends on the speed:
    the solvers rebuild it with :meth:`Train.at_speed`). A library or file train lacking a 3D
    key of the car format fails with a :class:`~tbi_taichi.config.ConfigError` naming the file
    and the key (inline cars are checked when the config loads).
    """
    from .config import ConfigError, check_3d_cars
    from .vehicle.library import library_train, load_train_file

    t = cfg.train
    where = cfg.source_name
    try:
        if t.name is not None:
            where = f"train library '{t.name}'"
            spec = library_train(t.name)
            name, cars, axles = spec.name, spec.cars, spec.axles
        elif t.file is not None:
            where = str(t.file)
            spec = load_train_file(t.file)
            name, cars, axles = spec.name, spec.cars, spec.axles
        else:
            name, cars, axles = "inline train", t.cars, t.axles
    except ValueError as err:
        raise ConfigError(cfg.source_name, "train.name" if t.name is not None else "train.file", str(err)) from None
    model = cfg.analysis.vehicle_model
    if cars is not None:
        if model == "3d":
            if t.cars is None:
                check_3d_cars(list(cars), where)
            try:
                train = train_from_cars(name, list(cars), model="3d", speed=min(cfg.analysis.speeds_ms))
            except ValueError as err:  # car3d names the car and key; any other 3D input error
                raise ConfigError(where, "train", str(err)) from None
            _check_flange_steps(train, list(cars), cfg, where, "train.cars" if t.cars is not None else "cars")
            return _on_track(train, cfg, where)
        train = train_from_cars(name, list(cars))
        return train_as_moving_forces(train) if model == "moving-force" else _on_track(train, cfg, where)
    return train_from_axles(name, list(axles), "sprung-mass" if model == "sprung-mass" else "moving-force")


def _on_track(train: Train, cfg, where: str) -> Train:
    """The train on the effective track where ``[analysis] contact`` is "track" or "hertz"
    (vehicle/track.py; "hertz": the reference solver replaces the linearised springs)."""
    if cfg.analysis.contact == "corresponding":
        return train
    from .config import ConfigError
    from .vehicle.track import train_on_track

    try:
        return train_on_track(train, cfg.track.type, cfg.track.wheel_profile)
    except ValueError as err:
        raise ConfigError(where, "analysis.contact", str(err)) from None


def build_profiles(cfg, bridge: ModalBridge, train: Train, samples: list[int] | None = None) -> list:
    """The irregularity profile (plus structure deformation) of each of ``samples`` (sample
    indices from 0; default every sample of the config), on one grid. A sample's profile is
    the same whichever other samples are asked for (its own seed,
    :func:`~tbi_taichi.batch.irregularity_seed`)."""
    from .excitation.deformation import deformation_profile
    from .excitation.irregularity import (
        COMPONENTS,
        add_profiles,
        fade_in,
        generate_profiles,
        zero_profile,
    )

    a = cfg.analysis
    x_min = bridge.x_extent[0] - a.approach_length - train.length_over_axles - 1.0
    x_max = bridge.x_extent[1] + a.approach_length + train.length_over_axles + 1.0
    irr = cfg.irregularity
    samples = list(range(irr.samples)) if samples is None else [int(k) for k in samples]
    n = len(samples)
    if irr.profile is not None:
        base = [_measured_profile(cfg, x_min, x_max)] * n
    elif irr.spectrum == "none":
        base = [zero_profile(x_min, x_max, PROFILE_STEP)] * n
    else:
        # the vertical models read the vertical profile only; the 3D cars all four components
        # (each component has its own seed, so the vertical sample is the same either way)
        components = COMPONENTS if train.rail_inputs == 4 else ("vertical",)
        f_min, f_max = profile_frame(bridge.x_extent[0], x_min, x_max)
        base = [crop_profile(p, x_min, x_max)
                for p in generate_profiles(irr.spectrum, f_min, f_max, PROFILE_STEP, *irr.wavelength_band,
                                           sample_seeds(irr.seed, samples), components=components)]
    # the front wheelset starts at x_extent[0] − approach_length and the rest of the train
    # behind it: fade the irregularity in over the first half of the approach, so that the
    # train starts at rest on a straight track and the bridge sees the full irregularity
    x_front0, fade = fade_in_range(cfg, bridge)
    base = [fade_in(p, x_front0, fade) for p in base]
    d = cfg.deformation
    if d.creep_camber or d.settlements:
        spans = np.asarray(bridge.span_bearings)
        overhang = _common_overhang(cfg)
        extra = deformation_profile(x_min, x_max, PROFILE_STEP, spans, d.creep_camber,
                                    [(s.pier, s.value) for s in d.settlements], overhang)
        base = [add_profiles(p, extra) for p in base]
    return base


# The random irregularity is a sum of harmonics of the period it is generated over (Ω_k = k·2π/
# period, phases from the seed): generated over the run's own range, a longer approach_length
# gave another period, hence another track over the bridge (the car-body lateral peak over the
# passage of three 31.5 m spans moved between 0.89 and 1.09 m/s² for approaches of 20–300 m;
# 0.63-0.64 on this frame: results.VEHICLE_WINDOW). The frame below
# starts a fixed distance before the bridge and has a length of 4096 m doubled as needed, so
# that the same seed gives the same track over the bridge for any approach that fits.
PROFILE_FRAME_M = 4096.0


def profile_frame(bridge_start: float, x_min: float, x_max: float) -> tuple[float, float]:
    """The x range [m] a random profile is generated over: from half a frame before the bridge,
    a frame of :data:`PROFILE_FRAME_M` doubled until it covers ``x_min``..``x_max``."""
    length = PROFILE_FRAME_M
    while bridge_start - 0.5 * length > x_min or bridge_start + 0.5 * length < x_max:
        length *= 2.0
    start = bridge_start - 0.5 * PROFILE_FRAME_M * (length / PROFILE_FRAME_M)
    return start, start + length


def crop_profile(profile, x_min: float, x_max: float):
    """The part of ``profile`` over ``x_min``..``x_max`` (grid points kept as they are)."""
    from .excitation.irregularity import TrackProfile

    i0 = max(0, int(np.floor((x_min - profile.x0) / profile.dx)))
    i1 = min(profile.values.shape[2], int(np.ceil((x_max - profile.x0) / profile.dx)) + 1)
    return TrackProfile(profile.x0 + i0 * profile.dx, profile.dx, profile.values[:, :, i0:i1])


def _measured_profile(cfg, x_min: float, x_max: float):
    """The measured profile of ``irregularity.profile``; a fault of the CSV is bad input that
    names the key, the CSV file and its line."""
    from .config import ConfigError
    from .excitation.irregularity import read_measured_profile

    try:
        return read_measured_profile(cfg.irregularity.profile, x_min, x_max, PROFILE_STEP)
    except ValueError as err:
        raise ConfigError(cfg.source_name, "irregularity.profile", str(err)) from None


def fade_in_range(cfg, bridge: ModalBridge) -> tuple[float, float]:
    """Where the irregularity fades in (:func:`~tbi_taichi.excitation.irregularity.fade_in`):
    from the front wheelset's start, over half the approach [m]."""
    a = cfg.analysis
    return float(bridge.x_extent[0] - a.approach_length), 0.5 * float(a.approach_length)


def _common_overhang(cfg) -> float:
    """The girder overhang past the bearings, which the deformation profile takes as one value."""
    overhangs = cfg.bridge.overhangs
    if max(overhangs) - min(overhangs) > 1e-9:
        from .config import ConfigError

        raise ConfigError(cfg.source_name, "deformation", "creep camber and settlement need girders of one "
                          "overhang ((beam_length - span)/2 equal on every span); not supported yet otherwise")
    return float(overhangs[0])


def build_bridge(cfg) -> ModalBridge:
    """The first bridge variant (the only one without ``[bridge.scour]``)."""
    from .bridge.variants import variants_from_config

    return variants_from_config(cfg, first_only=True)[0]


def build_bridge_variants(cfg) -> list[ModalBridge]:
    """Every bridge variant, one per ``[bridge.scour]`` level (one without scour)."""
    from .bridge.variants import variants_from_config

    return variants_from_config(cfg)


def _check_flange_steps(train: Train, cars: list, cfg, where: str, prefix: str) -> None:
    """The explicit flange force needs a time step the flange spring allows: bad input, named
    by the car's flange key, otherwise."""
    from .config import ConfigError

    for spec, car in zip(train.specs, train.cars, strict=True):
        try:
            car.check_flange_step(cfg.analysis.time_step)
        except ValueError as err:
            k = next(i for i, c in enumerate(cars, start=1) if c == spec)
            raise ConfigError(where, f"{prefix}[{k}].wheelset.flange_stiffness", str(err)) from None


def build_models(cfg) -> Models:
    train = build_train(cfg)
    from .config import validate_against_train

    validate_against_train(cfg, train.n_cars, train.n_wheelsets)
    variants = build_bridge_variants(cfg)
    bridge = variants[0]
    n_records = 1
    if cfg.earthquake is not None:
        from .excitation.earthquake import earthquake_records

        n_records = len(earthquake_records(cfg))  # read (and checked) once, before the solve
    return Models(train=train, bridge=bridge, profiles_for=partial(build_profiles, cfg, bridge, train),
                  speeds_ms=list(cfg.analysis.speeds_ms), n_samples=cfg.irregularity.samples, variants=variants,
                  n_records=n_records)


def _wheelset_semi_spans(train: Train) -> np.ndarray:
    """b0 of every wheelset of the train (its car's contact semi-span) [m]."""
    return np.concatenate([np.full(c.n_wheels, c.contact_semi_span) for c in train.cars])


def _response_to_batch(responses: list[InstanceResponse], train: Train, cars: list[int], wheelsets: list[int], dt: float,
                       off_rail: bool = False, wheel_windows: np.ndarray | None = None) -> BatchResult:
    """Reference-solver histories in the batch layout, maxima as :class:`BatchResult` defines them.

    P and Q per wheel from the rail loads (:func:`tbi_taichi.contact.wheel_forces`); the
    lateral maxima only for a model with lateral dynamics (four rail inputs a wheelset);
    the maxima over each wheelset's passage where ``wheel_windows`` are given
    (:attr:`~.solver.interhistory.BatchRequest.wheel_windows`).
    """
    from .contact import derailment_ratio, wheel_forces

    n_steps = np.array([r.time.size for r in responses])
    n_max = int(n_steps.max())
    static = train.static_wheel_loads  # (n_wheelsets, 2)
    lateral = train.rail_inputs == 4
    b0 = _wheelset_semi_spans(train)

    def pad(a, axis):
        width = [(0, 0)] * a.ndim
        width[axis] = (0, n_max - a.shape[axis])
        return np.pad(a, width)

    # flange contact (where a car has it): the flanging wheel takes the flange force
    forces = [wheel_forces(r.rail_load, train.rail_inputs, b0, flange=r.flange_force) for r in responses]  # P, Q: (n, W, 2)
    out = BatchResult(
        n_steps=n_steps, time_step=dt,
        iterations=np.array([r.iterations for r in responses]), residual=np.array([r.residual for r in responses]),
        converged=np.ones(len(responses), dtype=bool),  # direct coupled: nothing to iterate
        wheel_force_max=np.array([P.max() for P, _ in forces]),
        wheel_force_min=np.array([P.min() for P, _ in forces]),
        unloading_max=np.array([((static[None] - P) / static[None]).max() for P, _ in forces]),
        carbody_acc_max=np.stack([np.abs(r.carbody_acc).max(axis=0) for r in responses]),
        deck_peak=np.stack([np.stack([np.abs(r.deck_disp).max(axis=0), np.abs(r.deck_acc).max(axis=0)], axis=-1) for r in responses]),
        deck_disp=np.stack([pad(r.deck_disp, 0) for r in responses]),
        deck_acc=np.stack([pad(r.deck_acc, 0) for r in responses]),
        wheel_force=np.stack([pad(np.stack([P[:, wheelsets], Q[:, wheelsets]], axis=2), 0) for P, Q in forces]) if wheelsets else None,
        carbody_acc=np.stack([pad(r.carbody_acc[:, cars], 0).transpose(1, 0, 2) for r in responses]) if cars else None,
        lateral=lateral,
    )
    if train.track is not None:  # the linearised contact's tensile time, per wheel
        # the Hertz law (off_rail): the time off the rail, where the contact force is zero
        # (to the round-off of the static load it cancels)
        lost = (lambda P: P <= 1e-9 * static[None]) if off_rail else (lambda P: P < 0.0)  # noqa: E731
        out.contact_loss_time = np.stack([lost(P).sum(axis=0) * dt for P, _ in forces])
        out.contact_force_min = np.stack([P.min(axis=0) for P, _ in forces])
        out.contact_force_max = np.stack([P.max(axis=0) for P, _ in forces])
    if lateral:
        out.lateral_force_max = np.array([np.abs(Q).max() for _, Q in forces])
        with np.errstate(divide="ignore", invalid="ignore"):
            out.derailment_max = np.array([derailment_ratio(P, Q).max() for P, Q in forces])
        # H, the wheelset's whole lateral force on the rails (Q_L + Q_R, flange included)
        out.wheelset_lateral_max = np.array([np.abs(r.rail_load[:, 2::4]).max() for r in responses])
        flanges = [getattr(r, "flange_force", None) for r in responses]
        if any(f is not None for f in flanges):
            out.flange_force_max = np.array([0.0 if f is None else float(np.abs(f).max()) for f in flanges])
    if any(r.structure_disp is not None for r in responses):
        out.structure_disp_max = np.stack([np.abs(r.structure_disp).max(axis=0) for r in responses])
    if wheel_windows is not None:
        from .solver.interhistory import wheel_passage_maxima
        from .solver.numpy_kernels import passage_extremes

        summary = np.stack([passage_extremes(P, Q, wheel_windows[k]) for k, (P, Q) in enumerate(forces)])
        out.wheel_passage_max = wheel_passage_maxima(summary, wheel_windows, n_steps, static)
    return out


def plan_chunks(cfg, models: Models, backend: Backend | None, instances: list[Instance], *, keep: bool,
                cars: list[int], wheelsets: list[int], max_chunk: int | None = None,
                budget_bytes: int | None = None) -> list[list[Instance]]:
    """The chunks ``instances`` are solved in: each of one bridge variant (the kernels take one
    modal table), sized to the memory budget (:func:`~tbi_taichi.batch.chunk_instances`) and to
    at most ``max_chunk`` instances; one instance a chunk for the reference solver, which
    solves one at a time anyway (each finished instance is then kept).

    ``cars``/``wheelsets``: those (from 0) whose histories are kept where ``keep``."""
    a = cfg.analysis
    if a.solver == "reference":
        return [[inst] for inst in instances]
    from .excitation.loads import external_floats_per_step
    from .solver.packing import pack_bridge

    on_gpu = backend is not None and backend.is_gpu
    if max_chunk is None:
        max_chunk = GPU_MAX_CHUNK if on_gpu else CPU_MAX_CHUNK
    if budget_bytes is None and not on_gpu:
        budget_bytes = min(memory_budget_bytes(), CPU_CHUNK_BYTES)
    limit = {"max_chunk": int(max_chunk)}
    chunks: list[list[Instance]] = []
    groups = [(v, r) for v in range(len(models.bridges)) for r in range(models.n_records)]
    for v, r in groups:
        bridge = models.bridges[v]
        # one variant and one record a chunk: the results' grid of a chunk is (speed, sample)
        mine = [i for i in instances if i.variant_index == v and i.record_index == r]
        if not mine:
            continue
        chunks += chunk_instances(
            mine, time_step=a.time_step,
            train_length=models.train.length_over_axles, bridge_extent=bridge.x_extent,
            approach_length=a.approach_length, n_modes=pack_bridge(bridge, 0, models.train.rail_inputs).n_modes,
            # rail loads: n_wheelsets · rail_inputs channels; car-body histories (6 channels a car)
            # of the kept cars only (bytes_per_instance counts the channels)
            n_wheels=models.train.n_wheelsets * models.train.rail_inputs, n_cars=len(cars) if keep else 0,
            n_points=len(bridge.points),
            keep_histories=keep, flange=any(c.flange is not None for c in models.train.cars), backend=backend,
            n_wheelsets=len(wheelsets) if keep else 0, budget_bytes=budget_bytes,
            external_per_step=external_floats_per_step(cfg, bridge, models.train), **limit,
            slowest_speed=_slowest_speed(cfg, models),
        )
    return chunks


def solve_chunk(cfg, models: Models, chunk: list[Instance], backend: Backend | None, *, keep: bool,
                cars: list[int], wheelsets: list[int], wheel_passage: bool = False,
                pool: ArrayPool | None = None) -> BatchResult:
    """Solve the instances of one chunk (one bridge variant) with the config's solver.

    Only the irregularity samples the chunk crosses are generated (``models.profiles_for``).
    ``wheel_passage``: the wheel maxima over each wheelset's passage too
    (``BatchResult.wheel_passage_max``, :attr:`~tbi_taichi.runner.HistoryPlan.wheel_passage`).
    ``pool``: the batch arrays of the run's chunk before, for this one
    (:class:`~.solver.interhistory.ArrayPool`, the runner's); None: new arrays.
    """
    a = cfg.analysis
    bridge = models.bridges[chunk[0].variant_index]
    windows = _wheel_windows(cfg, models, chunk) if wheel_passage else None
    used = sorted({inst.sample_index for inst in chunk})
    profiles = dict(zip(used, models.profiles_for(used), strict=True))
    external = chunk_external_loads(cfg, models, bridge, chunk)
    if a.solver == "reference":
        from .solver.reference import solve_reference

        # a 3D car's creep damping depends on the speed: its linear form belongs to one speed
        law = "hertz" if a.contact == "hertz" else "linear"
        responses = [solve_reference(models.train.at_speed(inst.speed), bridge, profiles[inst.sample_index],
                                     inst.speed, a.time_step, a.approach_length,
                                     static_correction=a.static_correction, contact_law=law,
                                     external=None if external is None else external.instance(k))
                     for k, inst in enumerate(chunk)]  # fmt: skip
        out = _response_to_batch(responses, models.train, cars if keep else [], wheelsets if keep else [],
                                 a.time_step, off_rail=law == "hertz", wheel_windows=windows)
        out.excitation_results = None if external is None else external.results or None
        return out
    local = {s: k for k, s in enumerate(used)}
    req = BatchRequest(
        train=models.train, bridge=bridge, profiles=[profiles[s] for s in used],
        speeds=np.array([i.speed for i in chunk]), profile_of=np.array([local[i.sample_index] for i in chunk]),
        time_step=a.time_step, approach_length=a.approach_length, tolerance=a.tolerance,
        max_iterations=a.max_iterations, acceleration=a.acceleration, history_cars=cars,
        history_wheelsets=wheelsets, keep_histories=keep, static_correction=a.static_correction,
        external=external, slowest_speed=_slowest_speed(cfg, models), wheel_windows=windows,
    )
    out = solve_batch(req, backend, pool=pool)
    out.excitation_results = None if external is None else external.results or None
    return out


def _wheel_windows(cfg, models: Models, chunk: list[Instance]) -> np.ndarray:
    """(n_inst, n_wheelsets, 2) the steps of each wheelset's passage over the bridge in each
    instance's crossing (:func:`tbi_taichi.results.wheelset_passage_steps`, from the results'
    attributes: the same steps the maxima from the histories take)."""
    from .results import wheelset_passage_steps
    from .solver.crossing import plan_crossing

    a = cfg.analysis
    attrs = run_attrs(cfg, models)
    bridge = models.bridges[chunk[0].variant_index]
    return np.stack([wheelset_passage_steps(attrs, inst.speed, plan_crossing(
        inst.speed, a.time_step, models.train.length_over_axles, bridge.x_extent, a.approach_length).n_steps,
        a.time_step, models.train.n_wheelsets) for inst in chunk])


def _slowest_speed(cfg, models: Models) -> float | None:
    """The run's slowest speed [m/s], for which the Taichi batch sizes its arrays (every chunk
    of the run then reuses the arrays of the one before: :class:`~.solver.interhistory.ArrayPool`);
    None for the numpy backend, whose arrays are not reused."""
    return None if cfg.analysis.backend == "numpy" else float(min(models.speeds_ms))


def chunk_external_loads(cfg, models: Models, bridge: ModalBridge, chunk: list[Instance]):
    """The excitations other than the track of a chunk's instances (:mod:`.excitation.loads`),
    on the solver's time grid; None where the config has none."""
    from .excitation.loads import external_loads
    from .solver.crossing import plan_crossing

    a = cfg.analysis
    crossings = [plan_crossing(inst.speed, a.time_step, models.train.length_over_axles, bridge.x_extent,
                               a.approach_length) for inst in chunk]  # fmt: skip
    n_max = max(c.n_steps for c in crossings)
    return external_loads(cfg, bridge, models.train, chunk, crossings, a.time_step, n_max)


def sperling_definitions(codes: list[str]) -> dict[str, tuple[str, dict]]:
    """Axis (``"z"``, ``"y"``) → (``"CODE/definition"``, definition table) of the Sperling
    clauses of ``codes`` (the first clause of an axis; another code's other definition is
    computed by the checks from the kept histories)."""
    if not codes:
        return {}
    from .checks.schema import load_code, resolve_definition

    out: dict[str, tuple[str, dict]] = {}
    for name in codes:
        code = load_code(name)
        for check in code.checks:
            ref = check.processing.definition
            if check.quantity in ("sperling_z", "sperling_y") and ref:
                d, where = resolve_definition(code, ref)
                out.setdefault(check.quantity[-1], (f"{where}/{ref.split('/')[-1]}", d))
    return out


# How the Sperling windows are laid (written with the result): each car's windows end where
# its last wheelset leaves the bridge and reach back over its whole passage, so that every car,
# front or rear, is judged on the same part of its own crossing; a passage shorter than one
# window takes the window's remainder from the approach before it (the record end is not a
# car's end: windows counted from t = 0 dropped the rear cars' bridge in a partial last window)
SPERLING_PLACEMENT = ("windows end-aligned to each car's exit from the bridge and covering its passage "
                      "(a passage shorter than a window reaches back onto the approach)")


def passage_slice(n_record: int, n_window: int, passage: tuple[int, int] | None) -> slice:
    """The samples of a record of ``n_record`` that whole windows of ``n_window`` cover,
    end-aligned to the passage's end (sample indices ``passage``) and as many as the passage
    needs, within the record; the whole record from its start where ``passage`` is None."""
    fit = n_record // n_window
    if passage is None or fit == 0:
        return slice(0, fit * n_window)
    start, end = passage
    k = min(fit, max(1, int(np.ceil((end - start) / n_window))))
    stop = min(n_record, max(end, k * n_window))
    return slice(stop - k * n_window, stop)


def sperling_per_car(acc: xr.DataArray, definition: dict, time_step: float, attrs: dict | None = None) -> xr.DataArray:
    """Sperling index of every car-body acceleration history (worst window of each), without
    ``time``; NaN where a record is shorter than one window (:func:`responses.sperling_index`).
    With the passage attributes (:func:`car_passage`) the windows are laid over each car's
    passage (:data:`SPERLING_PLACEMENT`), else from the record's start."""
    from . import responses as rs

    others = [d for d in acc.dims if d != "time"]
    acc = acc.transpose(*others, "time")
    fs = 1.0 / time_step
    n_window = int(round(definition["window_s"] * fs))
    template = acc.isel(time=0, drop=True)
    out = np.full(template.shape, np.nan)
    values = acc.values
    labels = {d: template[d].values for d in template.dims if d in template.coords}
    indices = list(np.ndindex(template.shape))
    rows, parts = [], []
    for index in indices:
        row = rs.trim_nan_tail(values[index])
        at = {d: labels[d][i] for d, i in zip(template.dims, index, strict=True) if d in labels}
        passage = None
        if attrs is not None and "car" in at and "speed" in at:
            times = car_passage(attrs, int(at["car"]), float(at["speed"]) / 3.6)
            passage = None if times is None else (int(round(times[0] * fs)), int(round(times[1] * fs)))
        rows.append(row)
        parts.append(passage_slice(row.size, n_window, passage))
    for index, w in zip(indices, rs.sperling_of_records(rows, fs, definition, parts), strict=True):
        out[index] = float(w.max()) if w.size else np.nan
    return xr.DataArray(out, dims=template.dims, coords=template.coords)


def add_sperling(ds: xr.Dataset, definitions: dict[str, tuple[str, dict]]) -> xr.Dataset:
    """``sperling_z``/``sperling_y`` (worst car) and ``*_per_car`` (``car_all``) from the
    car-body histories of every car in ``ds`` (axes without a history are left out). An
    instance where a car has no index (its record shorter than one window) has none for the
    worst car either: the worst of the others would pass it silently."""
    ds = ds.copy()
    dt = float(ds["time"].values[1] - ds["time"].values[0])
    placement = SPERLING_PLACEMENT if car_passage(ds.attrs, 1, 1.0) is not None else "windows from the record's start"
    for axis, (ident, d) in definitions.items():
        name = f"carbody_acc_{axis}"
        if name not in ds:
            continue
        per_car = sperling_per_car(ds[name], d, dt, ds.attrs).rename(car="car_all")
        attrs = {"units": "1", "definition": ident, "window_s": float(d["window_s"]), "window_placement": placement}
        ds[f"sperling_{axis}_per_car"] = per_car.assign_attrs(attrs, long_name=f"Sperling index W{axis}, worst window, per car")
        worst = per_car.max("car_all", skipna=False)
        ds[f"sperling_{axis}"] = worst.assign_attrs(attrs, long_name=f"Sperling index W{axis}, worst car")
    return ds


def _keep_cars(ds: xr.Dataset, cars: list[int]) -> xr.Dataset:
    """Only the car-body histories of ``cars`` (numbers from 1); none for an empty list."""
    if "car" not in ds.dims:
        return ds
    if cars:
        return ds.sel(car=cars)
    return ds.drop_vars([n for n in ds.variables if "car" in ds[n].dims])


def _keep_wheelsets(ds: xr.Dataset, wheelsets: list[int]) -> xr.Dataset:
    """Only the wheel-force histories (and static loads) of ``wheelsets`` (numbers from 1); none
    for an empty list."""
    if "wheelset" not in ds.dims:
        return ds
    if wheelsets:
        return ds.sel(wheelset=wheelsets)
    return ds.drop_vars([n for n in ds.variables if "wheelset" in ds[n].dims])


def passage_histories_for_checks(cfg) -> set[str]:
    """Histories of every car and wheelset that the maxima over each one's passage need for
    the clauses of the config's codes (:func:`tbi_taichi.checks.passage_histories`)."""
    if not cfg.analysis.codes:
        return set()
    from .checks import passage_histories

    return set(passage_histories(list(cfg.analysis.codes), cfg.assessment.inputs()))


def histories_for_checks(cfg) -> set[str]:
    """History variables the clauses of the config's codes need (filters, windows, Sperling)."""
    if not cfg.analysis.codes:
        return set()
    from .checks import required_histories

    return set(required_histories(list(cfg.analysis.codes), cfg.assessment.inputs()))


def _config_text(cfg) -> dict[str, str]:
    """The input as given, so that a results file documents (and rebuilds) its run."""
    import json

    if cfg.source_path is not None and not cfg.overrides:
        return {"config_toml": cfg.source_path.read_text(encoding="utf-8")}
    return {"config_json": json.dumps(cfg.raw, sort_keys=True, default=str)}


def run_attrs(cfg, models: Models) -> dict:
    """The results' attributes that the config and the models decide (those of the solved
    chunks, ``backend``, ``n_modes_used`` and ``converged``, are added by :func:`run`)."""
    import json

    a = cfg.analysis
    b = models.bridge
    kinds = list(b.kinds)
    freq = np.asarray(b.frequencies_hz, float)
    attrs = {
        "title": getattr(cfg, "title", None) or "",
        "config_sha256": cfg.sha256,
        "tbi_taichi_version": __version__,
        "backend": "",
        "precision": a.precision if a.solver != "reference" else "f64",
        "solver": a.solver,
        "vehicle_model": a.vehicle_model,
        "train": models.train.name,
        "time_step": a.time_step,
        "tolerance": a.tolerance,
        "max_iterations": a.max_iterations,
        "acceleration": a.acceleration if a.solver != "reference" else "none",
        "approach_length": a.approach_length,
        # deck displacements with the static correction for the modes left out (bridge/residual.py)
        "static_correction": bool(a.static_correction),
        # the irregularity fades in over this range of x (m) on the approach (build_profiles)
        "irregularity_fade_in_m": [fade_in_range(cfg, b)[0], sum(fade_in_range(cfg, b))],
        # where each car is on the bridge (car_passage): the bridge's x range, the first
        # wheelset's x at t = 0, and each car's first and last wheelset behind it
        "bridge_x_extent_m": [float(b.x_extent[0]), float(b.x_extent[1])],
        "train_front_x0_m": float(b.x_extent[0] - a.approach_length),
        "car_front_wheelset_offset_m": [float(off + car.wheel_x[0]) for off, car in
                                        zip(models.train.car_offsets, models.train.cars, strict=True)],
        "car_rear_wheelset_offset_m": [float(off + car.wheel_x[-1]) for off, car in
                                       zip(models.train.car_offsets, models.train.cars, strict=True)],
        # every wheelset behind the first (wheelset_passage: the wheel maxima over its passage)
        "wheelset_offset_m": [float(x) for x in models.train.wheel_positions],
        "mode_frequencies_hz": freq.tolist(),
        "mode_kinds": kinds,
        "max_frequency_hz": cfg.bridge.max_frequency_hz,
        "span_lengths_m": list(map(float, cfg.bridge.span_lengths)),
        "continuity": cfg.bridge.continuity,
        "n_modes_used": 0,
        "static_axle_load_max_n": float(models.train.static_wheel_loads.sum(axis=1).max()),
        "irregularity": cfg.irregularity.spectrum if cfg.irregularity.profile is None else str(cfg.irregularity.profile),
        "converged": 0,
        "codes": list(a.codes),
        "assessment_inputs": json.dumps(cfg.assessment.inputs(), sort_keys=True),
        **_config_text(cfg),
    }
    for kind in ("vertical", "lateral", "torsional"):
        f = next((float(f) for f, k in zip(freq, kinds, strict=False) if k == kind), None)
        if f is not None:
            attrs[f"first_{kind}_frequency_hz"] = f
    if cfg.overrides:
        # what the command line changed of the file; config_sha256 is the hash of the run's input
        attrs["config_overrides"] = json.dumps(cfg.overrides, sort_keys=True)
    attrs["seed"] = cfg.irregularity.seed
    if a.contact != "corresponding":  # absent: the corresponding assumption (the results of before)
        attrs["contact_model"] = a.contact
        attrs["track_structure"] = cfg.track.type  # not "track": the assessment input of that name
        attrs["hertz_wheel_profile"] = cfg.track.wheel_profile
    return attrs


def _backend_name(backend: Backend | None) -> str:
    return backend.describe() if backend else "reference (numpy, direct coupled Newmark)"


def chunk_dataset(cfg, models: Models, chunk: list[Instance], result: BatchResult, plan, backend) -> xr.Dataset:
    """One chunk's results as a Dataset of the contract over the chunk's own speeds and
    samples (:func:`tbi_taichi.results.build_dataset`; cells of that grid the chunk did not
    solve are NaN), with the run's attributes and the chunk's ``backend``/``n_modes_used``."""
    from dataclasses import replace

    from .results import build_dataset, merge_chunks

    a = cfg.analysis
    speeds = sorted({i.speed_index for i in chunk})
    samples = sorted({i.sample_index for i in chunk})
    at_speed, at_sample = {v: k for k, v in enumerate(speeds)}, {m: k for k, m in enumerate(samples)}
    local = [replace(i, speed_index=at_speed[i.speed_index], sample_index=at_sample[i.sample_index]) for i in chunk]
    instances, merged = merge_chunks([(local, result)], reuse=True)  # the result is read here only
    bridge = models.bridges[chunk[0].variant_index]
    attrs = run_attrs(cfg, models)
    attrs.update(backend=_backend_name(backend), n_modes_used=int(merged["n_modes_used"]),
                 converged=int(np.all(merged["converged"])))
    ds = build_dataset(
        instances=instances, merged=merged, speeds_kmh=[a.speeds_kmh[k] for k in speeds], n_samples=len(samples),
        sample_labels=samples, point_labels=[p.label for p in bridge.points], history_cars=plan.cars,
        history_wheelsets=plan.wheelsets, static_wheel_loads=models.train.static_wheel_loads, attrs=attrs,
        modes={"frequency_hz": np.asarray(bridge.frequencies_hz, float), "kind": list(bridge.kinds)},
        n_piers=int(bridge.info.get("piers", 0)) if cfg.earthquake is not None else 0,
    ).assign_attrs(variant=chunk[0].variant_index + 1, record=chunk[0].record_index + 1)
    if cfg.earthquake is not None and "time" in ds.dims:
        ds = _with_ground_acceleration(ds, cfg, local, merged["n_steps"])
    return ds


def _with_ground_acceleration(ds: xr.Dataset, cfg, instances: list[Instance], n_steps) -> xr.Dataset:
    """``ground_acc``: the ground acceleration at the first support on each instance's time
    grid (the excitation beside the response in the report), NaN past its crossing's end."""
    from .excitation.earthquake import earthquake_records, strong_motion_start

    records = earthquake_records(cfg)
    t = ds["time"].values
    out = np.full((ds.sizes["speed"], ds.sizes["sample"], t.size), np.nan)
    for inst, n in zip(instances, n_steps, strict=True):
        record = records[inst.record_index]
        start = strong_motion_start(cfg.analysis.approach_length, inst.speed, record.arrival_time)
        out[inst.speed_index, inst.sample_index, : int(n)] = record.at(t[: int(n)] - start)[2]
    ds["ground_acc"] = (("speed", "sample", "time"), out,
                        {"units": "m/s2", "long_name": f"ground acceleration at the first support ({cfg.earthquake.direction})"})
    return ds


def results_from_chunks(cfg, models: Models, chunks: list[xr.Dataset], keys: list[list[tuple[int, int, int, int]]]) -> xr.Dataset:
    """The run's results from its reduced chunk Datasets (``keys``: each chunk's instances
    as (variant, speed, sample, record) indices), in any order: the contract's Dataset, with a
    ``variant`` dimension where the bridge has ``[bridge.scour]`` and a ``record`` dimension
    where the config has ``[earthquake]``."""
    from .results import combine_chunks, concat_records, concat_variants

    a = cfg.analysis
    per_variant = []
    for v in range(len(models.bridges)):
        per_record = []
        for r in range(models.n_records):
            mine = [(ds, [(s, m) for _, s, m, _ in k]) for ds, k in zip(chunks, keys, strict=True)
                    if k[0][0] == v and k[0][3] == r]
            per_record.append(combine_chunks([ds for ds, _ in mine], [k for _, k in mine], list(a.speeds_kmh),
                                             cfg.irregularity.samples))
        if cfg.earthquake is None:
            per_variant.append(per_record[0])
        else:
            from .excitation.earthquake import earthquake_records

            per_variant.append(concat_records(per_record, earthquake_records(cfg)))
    if cfg.bridge.scour is None:
        ds = per_variant[0]
    else:
        ds = concat_variants(per_variant, [float(v.info["variant"]) for v in models.bridges],
                             [np.asarray(v.frequencies_hz, float) for v in models.bridges],
                             [list(v.kinds) for v in models.bridges])
    attrs = run_attrs(cfg, models)
    backends = list(dict.fromkeys(c.attrs["backend"] for c in chunks))
    first = next(c for c, k in zip(chunks, keys, strict=True) if k[0][0] == 0)
    attrs.update(backend="; ".join(backends), n_modes_used=int(first.attrs["n_modes_used"]),
                 converged=int(bool(ds["converged"].all())))
    if "clause_meta" in first:
        # the clauses' values per instance of a Monte Carlo run (runner.reduce_chunk): one
        # meta of every chunk's notes, and the inputs they were computed with
        from .checks.montecarlo import merge_clause_meta

        ds["clause_meta"] = ("clause", _with_run_dims(merge_clause_meta(chunks), ds))
        attrs["clause_inputs"] = first.attrs["clause_inputs"]
    ds.attrs = attrs
    return ds


def _with_run_dims(meta: np.ndarray, ds: xr.Dataset) -> np.ndarray:
    """The clause metas of chunks, which each hold one record (and one bridge variant), with
    the run's ``record`` (and ``variant``) dimension added to the dimensions each clause varies
    over: the clause values were concatenated along them, and a clause read over its meta's
    dimensions only would see the first record's values."""
    import json

    dims = [d for d in ds["clause_utilisation"].dims if d in ("variant", "record")]
    out = []
    for m in meta:
        m = json.loads(str(m))
        m["dims"] = [d for d in dims if d not in m["dims"]] + list(m["dims"])
        out.append(json.dumps(m, ensure_ascii=False))
    return np.array(out, dtype=object)


def run(path_or_config, *, base_dir=None, progress: Callable | None = None, samples: int | None = None,
        chunk_dir=None, resume: bool = False, workers: int | None = None, scheduler: str | None = None,
        max_chunk: int | None = None) -> xr.Dataset:
    """Run the assessment a bridge.toml (path or dict of the same shape) describes.

    Parameters
    ----------
    path_or_config
        Path of a bridge.toml, a dict of the same shape, or a loaded ``Config``.
    base_dir
        Folder against which relative paths inside a dict resolve (``train.file``,
        ``irregularity.profile`` …); default the current directory (for a path: its folder).
    progress
        Called with a :class:`~tbi_taichi.runner.ChunkProgress` after each finished chunk.
    samples
        Overrides ``[irregularity] samples`` (recorded in ``config_overrides`` and the hash).
    chunk_dir
        The chunk store (:class:`~tbi_taichi.runner.ChunkStore`): every finished chunk is
        written there as it finishes; ``resume`` continues from the chunks found there (an
        earlier run's chunks are refused otherwise).
    workers, scheduler
        Solve the chunks on a ``LocalCluster`` of ``workers`` processes, or on the dask
        scheduler at ``scheduler`` (default ``[analysis] scheduler``); in this process where
        neither is given.
    max_chunk
        The most instances in one chunk (default: as many as the memory budget allows, 256).

    Returns
    -------
    xarray.Dataset
        The results of the contract (README "Results"): maxima per instance over ``speed``,
        ``sample`` (and ``variant``) for every output point, car, wheelset and wheel;
        histories where ``outputs.histories`` asks and those the checked codes need (for
        instance the low-passed deck acceleration), for the points, cars and wheelsets of
        ``[outputs]``; ``iterations``, ``residual`` and ``converged`` of the inter-history
        iteration; the config hash, package version, backend and bridge modes in the
        attributes. Save with :func:`tbi_taichi.results.save_dataset`; check with
        :func:`tbi_taichi.checks.evaluate`.
    """
    from .config import load_config, with_overrides
    from .preflight import check_config, check_memory, check_models, emit
    from .runner import ChunkStore, history_plan

    cfg = path_or_config if hasattr(path_or_config, "analysis") else load_config(path_or_config, base_dir=base_dir)
    if samples is not None:
        cfg = with_overrides(cfg, {("irregularity", "samples"): samples}, "--samples")
    a = cfg.analysis
    # every input check before the solve; the warnings only once all have passed, so that a
    # refused input says one line
    found = check_config(cfg)
    models = build_models(cfg)
    found += check_models(cfg, models)
    if workers is None and (scheduler or a.scheduler) is None:
        backend = local_backend(cfg)  # gpu without a GPU: bad input, before the solve
        if backend is not None and backend.is_gpu:
            check_memory(cfg, models, backend=backend)  # the device's memory, not the host's
    emit(found)
    plan = history_plan(cfg, models)
    store = ChunkStore(chunk_dir) if chunk_dir is not None else None
    finished = store.finished(cfg, resume) if store is not None else []
    solved = {key for _, _, keys in finished for key in keys}
    instances = expand_instances(models.speeds_ms, cfg.irregularity.samples, len(models.bridges), models.n_records)
    todo = [i for i in instances if i.key not in solved]
    chunks, new = _solve_remaining(cfg, models, plan, todo, store=store, progress=progress, max_chunk=max_chunk,
                                   workers=workers, scheduler=scheduler or a.scheduler,
                                   done=(len(finished), len(solved)), n_instances=len(instances))
    datasets = [ds for _, ds, _ in finished] + new
    keys = [k for _, _, k in finished] + [[i.key for i in chunk] for chunk in chunks]
    ds = results_from_chunks(cfg, models, datasets, keys)
    if cfg.irregularity.samples > 1:
        ds = add_sample_statistics(ds, cfg)
    return ds


def add_sample_statistics(ds: xr.Dataset, cfg) -> xr.Dataset:
    """The Monte Carlo statistics of the contract (bridge-toml.md §Statistics), where the run
    has more than one sample: ``X_max_stats``, the clauses' values per instance and their
    exceedance probabilities (:func:`tbi_taichi.checks.add_monte_carlo`), computed from the
    results as returned (the same the verdicts read); attributes ``seed`` and
    ``assessment_samples`` (the ``[assessment]`` sample settings, as JSON, so that
    ``tbi-check report`` checks on the same statistic)."""
    import json

    from .checks.montecarlo import add_monte_carlo

    a = cfg.assessment
    ds = add_monte_carlo(ds, list(cfg.analysis.codes), a.inputs(), fractiles=a.fractiles, seed=cfg.irregularity.seed)
    ds.attrs["assessment_samples"] = json.dumps({**a.sample_settings(), "fractiles": list(a.fractiles)}, sort_keys=True)
    return ds


def _solve_remaining(cfg, models: Models, plan, todo: list[Instance], *, store, progress, max_chunk, workers,
                     scheduler, done: tuple[int, int], n_instances: int) -> tuple[list[list[Instance]], list]:
    """Chunk and solve the instances ``todo`` (in this process, or on a LocalCluster of
    ``workers`` or the cluster of ``scheduler``): the chunks and their reduced Datasets."""
    from .batch import memory_budget_bytes
    from .preflight import check_worker_memory
    from .runner import Cluster, chunk_limit, run_chunks

    if not todo:
        return [], []
    common = dict(keep=plan.keep, cars=plan.cars, wheelsets=plan.wheelsets)
    if workers is None and scheduler is None:
        backend = local_backend(cfg)
        chunks = plan_chunks(cfg, models, backend, todo, max_chunk=max_chunk, **common)
        return chunks, run_chunks(cfg, models, plan, chunks, backend=backend, store=store, progress=progress,
                                  done=done, total=(done[0] + len(chunks), n_instances))
    with Cluster(cfg, workers=workers, address=scheduler) as cluster:
        n = cluster.n_workers()
        per_worker = cluster.memory_per_worker()
        # a worker's share of memory: its own limit, or this machine's split between the workers
        budget = int(0.4 * per_worker) if per_worker else memory_budget_bytes() // n
        option = "--workers" if workers is not None else (
            "--scheduler" if scheduler != cfg.analysis.scheduler else "analysis.scheduler")
        per = check_worker_memory(cfg, models, per_worker or memory_budget_bytes(fraction=1.0) // n, option)
        limit = chunk_limit(len(todo), n, max_chunk)
        _say_memory_split(limit, budget, per, per_worker, option)
        chunks = plan_chunks(cfg, models, None, todo, max_chunk=limit, budget_bytes=budget, **common)
        return chunks, run_chunks(cfg, models, plan, chunks, store=store, client=cluster.client, progress=progress,
                                  done=done, total=(done[0] + len(chunks), n_instances))


def _say_memory_split(limit: int | None, budget: int, per: int, per_worker: int | None, option: str) -> None:
    """A warning line where a worker's memory makes the chunks smaller than they would be
    (``--chunk-size``, or two chunks a worker): about how many instances of the slowest speed
    fit, and why (:func:`~tbi_taichi.batch.chunk_instances` sizes them)."""
    fit = max(1, budget // max(per, 1))
    if limit is None or fit >= limit:
        return
    import warnings

    from .preflight import InputWarning

    where = (f"a worker's memory limit of {per_worker / 1e9:.3g} GB" if per_worker
             else f"this machine's memory shared by the workers ({budget / 0.4 / 1e9:.3g} GB each)")
    warnings.warn(f"{option}: chunks split to about {fit} instance(s) of the slowest speed instead of {limit}: one "
                  f"crossing needs up to {per / 1e9:.3g} GB in the batch and a chunk may take 40 % of {where}",
                  InputWarning, stacklevel=2)


def local_backend(cfg) -> Backend | None:
    """The backend of a solve in this process (None for the reference solver); a backend the
    machine cannot give (``gpu`` without a GPU) is bad input naming ``analysis.backend``."""
    from .config import ConfigError
    from .native_log import quiet_taichi_start
    from .solver.backend import BackendError

    a = cfg.analysis
    if a.solver == "reference":
        return None
    try:
        with quiet_taichi_start():  # Taichi's C++ start-up lines (libcuda not found …) off stderr
            return init_backend(a.backend, a.precision)
    except BackendError as err:
        raise ConfigError(cfg.source_name, "analysis.backend", f"{err} (got {a.backend!r})") from None


def config_digest(raw: dict) -> str:
    import json

    return hashlib.sha256(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()
