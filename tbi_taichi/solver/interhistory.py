"""Inter-history iteration over a batch of instances (paper §2.4, Fig. 4; method.md §5).

1. every car of every instance crosses the rigid bridge over its irregularity → wheel forces;
2. the bridge modes are stepped under those force histories → deck motion under the wheels;
3. the cars cross again on the moving deck → new forces;
4. an instance has converged when the last iteration changed nothing the checks read by more
   than the tolerance (:mod:`.convergence`: the dynamic rail loads by group, the deck
   histories at the output points); converged instances stop while the others go on, and the
   deck outputs are computed from each instance's final loads.

The bridge's input for step 2 of the next iteration is the last pass's modal loads (the
paper's update, ``acceleration = "none"``) or those plus the impedance step
(:func:`.kernels.impedance_update`), which reaches the same fixed point in fewer iterations.

The passes run as Taichi kernels (:mod:`.kernels`) or in the numpy backend
(:mod:`.numpy_kernels`): the same arrays, the same algorithm, results equal to round-off."""

from __future__ import annotations

import mmap
from dataclasses import dataclass, field

import numpy as np

from ..bridge.modal import ModalBridge
from ..vehicle.model import Train
from .backend import Backend
from .convergence import RESIDUAL_NAMES, channel_group, deck_residuals, load_residuals, residuals
from .crossing import plan_crossing
from .external import ExternalLoads, check_shapes
from .packing import pack_bridge, pack_profiles, pack_train, rail_windows, sdof_recurrence


@dataclass
class BatchRequest:
    """Instances of one train over one bridge variant: speeds[i] with profiles[profile_of[i]]."""

    train: Train
    bridge: ModalBridge
    profiles: list  # TrackProfile objects on one grid
    speeds: np.ndarray  # (n_inst,) m/s
    profile_of: np.ndarray  # (n_inst,) int
    time_step: float
    approach_length: float
    tolerance: float = 3e-3  # as [analysis] tolerance (solver/convergence.py)
    max_iterations: int = 30
    relaxation: float = 1.0  # ω of the paper's update (acceleration "none")
    acceleration: str = "impedance"  # the impedance step (kernels.impedance_update); "none": the paper's update
    rail_index: int = 0
    history_cars: list[int] = field(default_factory=list)  # car indices from 0
    history_wheelsets: list[int] = field(default_factory=list)  # wheelset indices from 0
    keep_histories: bool = True
    # the deck displacements with the static correction for the modes left out (mode
    # acceleration, :mod:`tbi_taichi.bridge.residual`); [analysis] static_correction
    static_correction: bool = False
    # excitations other than the track (:mod:`.external`); None: none
    external: ExternalLoads | None = None
    # the run's slowest speed [m/s]: the Taichi batch's time axes and rail-motion window are
    # sized for its crossing, so that every chunk of the run fits the arrays of the one before
    # (the :class:`ArrayPool` that solve_batch is given); None, or no pool: sized for this
    # batch's own crossings
    slowest_speed: float | None = None
    # (n_inst, n_wheelsets, 2) first and last step (inclusive) of each wheelset's passage over
    # the bridge (:func:`tbi_taichi.results.wheelset_passage_steps`): the wheel maxima over
    # them come back as ``BatchResult.wheel_passage_max``, without the wheel-force histories
    # of the whole train; None: not computed
    wheel_windows: np.ndarray | None = None


@dataclass
class BatchResult:
    """Per-instance maxima and (optionally) histories, arrays over the instance axis first.

    Wheel forces are per wheel (P: vertical, z down; Q: lateral, right positive), from the
    rail loads by :func:`tbi_taichi.contact.wheel_forces`. The lateral maxima are NaN for the
    vertical models (``lateral`` False), which have no lateral dynamics.
    """

    n_steps: np.ndarray  # (n_inst,)
    time_step: float
    iterations: np.ndarray  # (n_inst,)
    residual: np.ndarray  # (n_inst,) the largest of ``residual_parts``
    wheel_force_max: np.ndarray  # (n_inst,) max P over wheels [N]
    wheel_force_min: np.ndarray  # (n_inst,) min P over wheels [N]
    unloading_max: np.ndarray  # (n_inst,) max (P̄ − P)/P̄ over wheels
    carbody_acc_max: np.ndarray  # (n_inst, n_cars, 6) max |a|: z at centre, bogie 1, bogie 2, then y
    deck_peak: np.ndarray  # (n_inst, n_points, 2 dirs, 2 [disp, acc])
    lateral_force_max: np.ndarray | None = None  # (n_inst,) max |Q| over wheels [N]
    derailment_max: np.ndarray | None = None  # (n_inst,) max |Q|/P over wheels (inf where P ≤ 0)
    wheelset_lateral_max: np.ndarray | None = None  # (n_inst,) max |H| over wheelsets [N]
    flange_force_max: np.ndarray | None = None  # (n_inst,) max |F| of the flange contact [N]; None: no cars have it
    # (n_inst, n_wheelsets, 2 [left, right]) time [s] with P < 0 (contact = "track"); None: corresponding
    contact_loss_time: np.ndarray | None = None
    contact_force_min: np.ndarray | None = None  # (n_inst, n_wheelsets, 2) min P of each wheel [N] (contact = "track")
    contact_force_max: np.ndarray | None = None  # the same, max
    deck_disp: np.ndarray | None = None  # (n_inst, n_max, n_points, 2)
    deck_acc: np.ndarray | None = None
    wheel_force: np.ndarray | None = None  # (n_inst, n_max, n_hist_wheelsets, 2 [P, Q], 2 [left, right])
    carbody_acc: np.ndarray | None = None  # (n_inst, n_hist_cars, n_max, 6)
    n_modes_used: int = 0
    lateral: bool = False  # the model has lateral dynamics (3D)
    converged: np.ndarray | None = None  # (n_inst,) bool: met the tolerance within max_iterations
    residual_parts: np.ndarray | None = None  # (n_inst, 5) last change by :data:`.convergence.RESIDUAL_NAMES`
    structure_disp_max: np.ndarray | None = None  # (n_inst, n_extra) max |u| at ExternalLoads' structure points [m]
    excitation_results: dict | None = None  # ExternalLoads.results of the chunk: name → ((n_inst,), attrs)
    # (n_inst, 6) the maxima of ``wheel_force_max`` … ``wheelset_lateral_max`` in that order,
    # over each wheelset's passage (BatchRequest.wheel_windows); NaN where no wheelset is on it
    wheel_passage_max: np.ndarray | None = None


class ArrayPool:
    """The batch arrays of the last batch solved with this pool, handed to the next where dtype
    and shape fit. Whoever solves the chunks of a run one after another owns one (the runner:
    one a run in the process, one a worker process on a cluster), passes it to every
    :func:`solve_batch` of the run and clears it once the last chunk is solved.

    On a VM that gives freed memory back to its host (this project's 2-core machine and CI),
    the first touch of fresh memory costs about 8 s of system time a GB (docs/performance.md,
    "Memory touched fresh"): a chunk of the case study that allocates 2 GB of batch arrays
    pays 16 s before its first kernel. The batch pads its time axes to the run's slowest
    speed (:attr:`BatchRequest.slowest_speed`), so every chunk of a run but a smaller last
    one fits the arrays of the one before. An array is filled with zeros again when reused
    (over the part the batch uses, :meth:`_Arrays.zeros`), as a new one is. Arrays of the
    last batch that the next one does not take are freed at its end; a miss of a large array
    frees them at once (the batch is of another shape: kept, they would only add to its
    peak)."""

    #: a miss of an array this large (bytes) frees the arrays the batch has not taken
    LARGE = 1 << 20

    def __init__(self):
        self.backend = None
        self.free: dict[tuple, list] = {}

    def take(self, backend: Backend, key: tuple):
        """A free array of ``key`` (kind, shape), or None."""
        if self.backend is not backend:  # another runtime: its arrays are gone with it
            self.backend, self.free = backend, {}
        found = self.free.get(key)
        if found:
            return found.pop()
        if int(np.prod(key[1])) * 8 >= self.LARGE:
            self.free = {}
        return None

    def give_back(self, backend: Backend, arrays: list[tuple[tuple, object]]) -> None:
        """The (key, array) of a finished batch, kept for the next (those of the last are freed)."""
        self.backend, self.free = backend, {}
        for key, a in arrays:
            self.free.setdefault(key, []).append(a)

    def clear(self) -> None:
        """Free the arrays kept for the next batch (a run's last chunk is solved)."""
        self.free = {}


class _Arrays:
    """Array factory for the kernels: plain numpy arrays for the numpy backend (not pooled:
    it hands its arrays to the results); for Taichi on a device, ndarrays in device memory;
    for Taichi on the CPU, numpy arrays too, which the kernels read and write in place (an
    external array on the CPU is passed by its pointer, as an ndarray is; the same compiled
    kernels): no copy to put an input or to read an output back, and no second zero fill.
    The Taichi arrays come from ``pool`` (an :class:`ArrayPool`) and go back to it for the
    next batch; None: new ones, freed with the batch."""

    def __init__(self, backend: Backend, pool: ArrayPool | None = None):
        self.backend = backend
        self.taichi = backend.name == "taichi"
        self.pool = pool if self.taichi else None  # the numpy backend's arrays go to the results
        # Taichi kernels on arrays in host memory (numpy), or on ndarrays (device memory)
        self.on_host = not self.taichi or not backend.is_gpu
        self.fdtype = np.float64 if backend.precision == "f64" else np.float32
        self.taken: list = []
        if self.taichi and not self.on_host:
            import taichi as ti

            self.ti = ti
            self.tfloat = ti.f64 if backend.precision == "f64" else ti.f32

    def _array(self, integer: bool, shape: tuple):
        """A pooled array of ``shape``, and whether it is new (then zero: an ndarray is filled
        with zeros when made, a new numpy array comes from pages the system gives zeroed)."""
        key = (integer, shape)
        arr = self.pool.take(self.backend, key) if self.pool is not None else None
        new = arr is None
        if new and self.on_host:
            arr = _host_zeros(shape, np.int32 if integer else self.fdtype)
        elif new:
            arr = self.ti.ndarray(self.ti.i32 if integer else self.tfloat, shape=shape)
        self.taken.append((key, arr))
        return arr, new

    def zeros(self, shape, integer=False, used=None):
        """An array of zeros; ``used`` (an index, e.g. ``np.s_[:, :n_max]``): the part the batch
        reads, all the kernels may read (they stop at each instance's n_steps), where the time
        axis is padded for the pool. An array in host memory is filled over that part only, so
        that the padding of the first chunks, whose crossings are the shortest, is never
        touched (each page touched costs its first touch). A new one too, though its pages
        come zeroed: touched first inside the parallel kernels, they cost more system and
        wall time than touched here (docs/performance.md, "Batch arrays in host memory")."""
        if not self.taichi:
            return np.zeros(shape, dtype=np.int32 if integer else self.fdtype)
        arr, new = self._array(integer, tuple(int(s) for s in shape))
        if self.on_host:
            arr[() if used is None else used] = 0
        elif not new:  # a new ndarray is filled with zeros when made
            arr.fill(0)
        return arr

    def put(self, a, integer=False):
        a = np.ascontiguousarray(a, dtype=np.int32 if integer else self.fdtype)
        if not self.taichi:
            return a
        arr, _ = self._array(integer, tuple(int(s) for s in a.shape))
        if self.on_host:
            np.copyto(arr, a)  # the kernels may not write into the caller's array
        else:
            arr.from_numpy(a)
        return arr

    def get(self, arr) -> np.ndarray:
        """The array on the host, to read at once (on the CPU the batch's own array)."""
        return arr if self.on_host else arr.to_numpy()

    def scratch(self, arr) -> np.ndarray:
        """``get`` into a host array kept for the next batch (the pool), for what is read
        within this batch only (it is overwritten by the next)."""
        if self.on_host:
            return arr
        key = ("host", tuple(int(s) for s in arr.shape))
        buf = self.pool.take(self.backend, key) if self.pool is not None else None
        if buf is None:
            buf = np.empty(key[1], dtype=self.fdtype)
        self.taken.append((key, buf))
        try:  # what Ndarray.to_numpy calls, here into ``buf``
            from taichi._kernels import ndarray_to_ext_arr
        except ImportError:  # another Taichi: a new array
            return arr.to_numpy()
        ndarray_to_ext_arr(arr, buf)
        self.ti.sync()
        return buf

    def host(self, arr, index=()) -> np.ndarray:
        """``arr[index]`` for the results, as floats of the host (f64), in memory of its own
        (the batch's arrays go back to the pool): copied once, only the part cut out."""
        if not self.taichi:
            return np.asarray(arr[index], dtype=float)
        if self.on_host:
            return np.array(arr[index], dtype=float)
        return np.asarray(arr.to_numpy()[index], dtype=float)

    def release(self) -> None:
        """The batch is done: its arrays go to the pool for the next batch."""
        if self.pool is not None:
            self.pool.give_back(self.backend, self.taken)
        self.taken = []


def _host_zeros(shape: tuple, dtype) -> np.ndarray:
    """Zeros in pages of 4 KB: a large array in an anonymous mapping of its own, without the
    transparent huge pages numpy asks for (``madvise``) on large arrays. On this project's VM
    a huge page's first touch costs more system time than the same bytes in small pages
    (docs/performance.md, "Batch arrays in host memory": 5.0 s against 1.9 s at 4 speeds),
    and the kernels run no slower. Freed with the array (the mapping is its buffer). Private:
    ``mmap``'s default on Unix is a shared mapping, which is shared memory (tmpfs pages)."""
    dtype = np.dtype(dtype)
    n = int(np.prod(shape))
    if n * dtype.itemsize < _OWN_MAPPING:
        return np.zeros(shape, dtype)
    private = {"flags": mmap.MAP_PRIVATE} if hasattr(mmap, "MAP_PRIVATE") else {}  # Windows: anonymous, this process's own
    return np.frombuffer(mmap.mmap(-1, n * dtype.itemsize, **private), dtype=dtype, count=n).reshape(shape)


#: bytes from which a host batch array gets a mapping of its own (numpy asks for huge pages
#: from 4 MB)
_OWN_MAPPING = 1 << 22


#: steps over which the impedance step holds the train's feed-through onto the modes: the
#: wheels cross a rail segment (a few metres) in tens of steps, and the value only shapes the
#: path to the fixed point
IMPEDANCE_STRIDE = 8

#: steps a thread of :func:`.kernels.force_change` sums (rows of every rail-load channel)
FORCE_BLOCK = 64


def _kernels(backend: Backend):
    if backend.name == "taichi":
        from . import kernels

        return kernels
    from . import numpy_kernels

    return numpy_kernels


def bytes_per_instance(n_steps: int, n_modes: int, n_wheels: int, n_cars: int, n_points: int, keep: bool,
                       flange: bool = False, n_wheelsets: int = 0, n_window: int | None = None,
                       external_per_step: int = 0) -> int:
    """Memory one instance needs in the batch arrays (8-byte floats): modal histories (q, q',
    q'', the bridge input and the newest modal loads, and the impedance step's feed-through,
    held over :data:`IMPEDANCE_STRIDE` steps), two rail-load histories (``n_wheels``: rail-load
    channels, n_wheelsets · rail_inputs), the bridge's rail motion under the wheels (u, u', u''
    of every rail-load channel over ``n_window`` steps around each wheelset's time on the
    bridge, :func:`.packing.rail_windows`; the whole crossing where not given), the deck
    histories at the output points (the convergence test compares them between iterations,
    kept or not), the flange-force history (``flange``; counted one a channel, an
    overestimate: it is one a wheelset) and, kept, car-body histories (6 channels a kept car)
    and wheel-force histories (P and Q of both wheels of ``n_wheelsets`` kept wheelsets), and the
    external excitations' histories (``external_per_step`` floats a step,
    :func:`.external.floats_per_step`). The numpy backend's temporaries come on top, and with
    the static correction on Taichi a host copy of the rail loads (:func:`_correct_deck`)."""
    kept = 6 * n_cars + 4 * n_wheelsets if keep else 0
    per_step = 5 * n_modes + 3 * n_modes / IMPEDANCE_STRIDE + 2 * n_wheels + 4 * n_points + kept + external_per_step
    per_step += n_wheels if flange else 0
    return int(8 * (n_steps * per_step + 3 * n_wheels * (n_steps if n_window is None else n_window)))


def _speed_groups(train: Train, speeds: np.ndarray) -> tuple[list[Train], np.ndarray]:
    """One train per distinct speed where the cars depend on speed (3D), else one for all."""
    if train.model != "3d":
        return [train], np.zeros(speeds.size, dtype=np.int32)
    unique, group_of = np.unique(speeds, return_inverse=True)
    return [train.at_speed(float(v)) for v in unique], group_of.astype(np.int32)


def solve_batch(req: BatchRequest, backend: Backend, progress=None, pool: ArrayPool | None = None) -> BatchResult:
    """Run the inter-history iteration for every instance of the request (one chunk).

    ``pool``: the Taichi batch arrays are taken from it and kept in it for the next batch of
    the run (:class:`ArrayPool`), their time axes padded to ``req.slowest_speed``'s crossing;
    None: new arrays of the batch's own size, freed with it."""
    if req.acceleration not in ("impedance", "none"):
        raise ValueError(f"acceleration must be 'impedance' or 'none', got {req.acceleration!r}")
    if req.static_correction:
        req.bridge.residual_of(req.rail_index)  # refused before the solve where there is none
    K = _kernels(backend)
    arr = _Arrays(backend, pool)
    dt = float(req.time_step)
    speeds = np.asarray(req.speeds, float)
    trains, group_of = _speed_groups(req.train, speeds)
    train = pack_train(trains, dt)
    nc = train.rail_inputs
    ext = req.external if req.external is not None and not req.external.empty else None
    bridge = pack_bridge(req.bridge, req.rail_index, nc, extra_modes=_external_modes(ext))
    # only the samples this chunk reads (a Monte Carlo run has hundreds, a chunk a few)
    used, profile_of = np.unique(np.asarray(req.profile_of), return_inverse=True)
    profiles = pack_profiles([req.profiles[int(p)] for p in used], nc)
    n_inst = speeds.size
    crossings = [plan_crossing(v, dt, req.train.length_over_axles, req.bridge.x_extent, req.approach_length) for v in speeds]
    n_steps = np.array([c.n_steps for c in crossings], dtype=np.int32)
    x_front0 = crossings[0].x_front0
    n_max = int(n_steps.max())
    n_alloc = _padded_steps(req, arr, n_max)  # the time axis of the batch arrays
    n_modes = max(bridge.n_modes, 1)
    n_points = bridge.point_shapes.shape[0]
    if ext is not None:
        check_shapes(ext, n_inst, n_max, req.bridge.n_modes, train.n_wheels, nc, train.n_cars, n_points)
    ext_dev = _external_arrays(ext, arr, bridge)
    hist_cars = np.array(req.history_cars if req.keep_histories else [], dtype=np.int32)
    hist_wheels = np.array(req.history_wheelsets if req.keep_histories else [], dtype=np.int32)
    slot = -np.ones(train.n_cars, dtype=np.int32)
    slot[hist_cars] = np.arange(hist_cars.size, dtype=np.int32)

    # ---- device arrays
    active_np = np.ones(n_inst, dtype=np.int32)
    active = arr.put(active_np, integer=True)
    d_speed = arr.put(speeds)
    d_nsteps = arr.put(n_steps, integer=True)
    d_prof = arr.put(profile_of.astype(np.int32), integer=True)
    d_group = arr.put(group_of, integer=True)
    d_irr = arr.put(profiles.irr)
    seg = dict(
        seg_x0=arr.put(bridge.seg_x0), seg_x1=arr.put(bridge.seg_x1),
        seg_mode=arr.put(bridge.seg_mode, integer=True), seg_coef=arr.put(bridge.seg_coef),
    )
    steps = np.s_[:, :n_max]  # the part of a time axis the batch uses (zeros' ``used``)
    q = arr.zeros((n_inst, n_alloc, n_modes), used=steps)
    qd = arr.zeros((n_inst, n_alloc, n_modes), used=steps)
    qdd = arr.zeros((n_inst, n_alloc, n_modes), used=steps)
    load = arr.zeros((n_inst, n_alloc, n_modes), used=steps)  # the bridge pass's input
    load_new = arr.zeros((n_inst, n_alloc, n_modes), used=steps)  # Φᵀ N of the newest vehicle pass
    force = arr.zeros((n_inst, n_alloc, train.n_inputs), used=steps)
    # the Taichi vehicle pass's bridge motion under the wheelsets (kernels.rail_motion; zero on
    # the rigid bridge), and the rail table by mode (kernels.mode_table) that it and the modal
    # loads read; the numpy backend builds the motion block by block inside its pass
    if arr.taichi:
        first, n_window = rail_windows(speeds, n_steps, float(bridge.seg_x0[0]), float(bridge.seg_x1[-1]),
                                         train.wheel_offset, x_front0, dt)  # fmt: skip
        if n_alloc > n_max:  # the window of the run's slowest crossing (the longest)
            n_window = max(n_window, rail_windows([req.slowest_speed], [n_alloc], float(bridge.seg_x0[0]),
                                                  float(bridge.seg_x1[-1]), train.wheel_offset, x_front0, dt)[1])
        # refilled whole: the passes read and write every step of the window that the
        # crossing reaches, off the bridge too, and the rigid pass reads it as zeros
        d_rail = (arr.put(first, integer=True), arr.zeros((n_inst, train.n_wheels, n_window, 3 * nc)))
        # each car's first step in its wheelsets' windows: the passes after the first resume there
        car_start = np.minimum.reduceat(first, train.car_wheel0, axis=1).astype(np.int32)
        d_resume = (arr.put(car_start, integer=True),
                    arr.zeros((n_inst, train.n_cars, K.car_state_size(train.mats, train.in_registers))))
        by_mode = dict(coef=arr.put(K.mode_table(bridge.seg_mode, bridge.seg_coef, n_modes)),
                       n_vertical=bridge.n_vertical)
    else:
        by_mode = {}
    force_prev = arr.zeros((n_inst, n_alloc, train.n_inputs), used=steps)
    body_hist = arr.zeros((n_inst, max(hist_cars.size, 1), n_alloc if hist_cars.size else 1, 6),
                          used=np.s_[:, :, :n_max])
    body_max = arr.zeros((n_inst, train.n_cars, 6))
    # flange forces of every wheelset (3D cars with flange contact), read by the wheel summaries
    has_flange = train.flange
    flange_hist = arr.zeros((n_inst, n_alloc, train.n_wheels) if has_flange else (1, 1, 1), used=steps)
    flange_par = arr.put(train.flange_par if has_flange else np.zeros((1, 3)))
    flange_dof = arr.put(train.flange_dof if has_flange else np.zeros((1, 1)), integer=True)
    in_registers = train.in_registers
    # the operators this backend's vehicle pass reads, no more
    mats = {k: arr.put(train.mats[k], integer=np.issubdtype(train.mats[k].dtype, np.integer))
            for k in K.operators(in_registers)}  # fmt: skip
    car = dict(
        car_op=arr.put(train.car_op, integer=True), car_wheel0=arr.put(train.car_wheel0, integer=True),
        wheel_offset=arr.put(train.wheel_offset),
        nwheel=arr.put(train.nwheel, integer=True),
    )
    omega = bridge.omega if bridge.n_modes else np.ones(1)
    zeta = bridge.zeta if bridge.n_modes else np.zeros(1)
    rec = arr.put(sdof_recurrence(omega, zeta, dt))
    tzo = arr.put(2.0 * zeta * omega)
    om2 = arr.put(omega**2)
    d_slot = arr.put(slot, integer=True)
    d_static = arr.put(req.train.static_loads)
    load_sums = arr.zeros((n_inst, 3, 2))
    # force_change's partial sums a block of FORCE_BLOCK steps, added in block order; as many
    # blocks as the batch's own crossings need (their sum is regrouped with their count)
    load_partial = arr.zeros((n_inst, (n_max + FORCE_BLOCK - 1) // FORCE_BLOCK, 3, 2))
    d_channel_group = arr.put(channel_group(nc, train.n_inputs), integer=True)
    shapes = arr.put(bridge.point_shapes if bridge.n_modes else np.zeros((n_points, 2, 1)))
    # the deck at the output points, this iteration's against the last (kept or not, the
    # convergence test reads the whole histories)
    disp = arr.zeros((n_inst, n_alloc, n_points, 2), used=steps)
    acc = arr.zeros((n_inst, n_alloc, n_points, 2), used=steps)
    deck_delta = arr.zeros((n_inst, n_points, 2, 2))
    peak = arr.zeros((n_inst, n_points, 2, 2))

    def vehicle(rigid: bool = False):
        rail = {}
        if arr.taichi:
            if not rigid:
                K.rail_motion(active, d_speed, d_nsteps, seg["seg_x0"], seg["seg_x1"], by_mode["coef"],
                              car["wheel_offset"], x_front0, dt, q, qd, qdd, *d_rail, nc, by_mode["n_vertical"])
            rail = dict(rail=d_rail, resume=(*d_resume, 1 if rigid else 2))
        K.vehicle_pass(
            active, d_speed, d_nsteps, d_prof, d_group, d_irr, profiles.x0, profiles.dx,
            seg["seg_x0"], seg["seg_x1"], seg["seg_mode"], seg["seg_coef"],
            q, qd, qdd,
            car["car_op"], car["car_wheel0"], car["wheel_offset"], car["nwheel"],
            mats, nc, int(train.nwheel.max()), in_registers,
            x_front0, dt, force, d_slot, body_hist, body_max,
            flange_par, flange_dof, flange_hist, has_flange, **rail, row_patterns=train.row_patterns,
            **{k: ext_dev[k] for k in ("ext_rail", "car_force") if k in ext_dev},
        )

    def modal_loads(target):
        """Φᵀ N of the newest rail loads, plus the external modal forces, into ``target``
        (so that the bridge input and the newest loads both hold them: the update's fixed
        point is unchanged)."""
        K.modal_load(active, d_speed, d_nsteps, seg["seg_x0"], seg["seg_x1"], seg["seg_mode"], seg["seg_coef"],
                     car["wheel_offset"], x_front0, dt, force, target, nc, **by_mode)
        if "modal_force" in ext_dev:
            K.add_history(active, d_nsteps, target, ext_dev["modal_force"])

    def bridge_pass(source):
        """The modes under ``source`` and the deck's histories at the output points from them,
        with their change from the last deck pass (``deck_delta``, ``peak``)."""
        K.modal_integrate(active, d_nsteps, rec, tzo, om2, source, q, qd, qdd)
        K.deck_change(active, d_nsteps, q, qdd, shapes, disp, acc, deck_delta, peak)

    def load_step() -> np.ndarray:
        K.force_change(active, d_nsteps, force, force_prev, d_static, d_channel_group, load_sums, load_partial,
                       FORCE_BLOCK)
        return load_residuals(arr.get(load_sums), req.train.static_loads, n_steps, nc)

    iterations = np.zeros(n_inst, dtype=np.int64)
    residual = np.zeros((n_inst, len(RESIDUAL_NAMES)))
    # step 1: rigid bridge (q = 0)
    vehicle(rigid=True)
    load_step()  # force_prev <- force
    converged = np.ones(n_inst, dtype=bool)
    if bridge.n_modes:
        converged[:] = False
        modal_loads(load)
        # the deck under the rigid pass's loads (the first bridge input): what the first
        # iteration's deck change is measured from, and the modes the first vehicle pass reads
        bridge_pass(load)
        if req.acceleration == "impedance":
            impedance = arr.zeros((n_inst, (n_alloc + IMPEDANCE_STRIDE - 1) // IMPEDANCE_STRIDE, n_modes, 3),
                                  used=np.s_[:, : (n_max + IMPEDANCE_STRIDE - 1) // IMPEDANCE_STRIDE])
            K.rail_impedance(active, d_speed, d_nsteps, d_group, seg["seg_x0"], seg["seg_x1"], seg["seg_mode"],
                             seg["seg_coef"], car["wheel_offset"], x_front0, dt, arr.put(train.feedthrough()),
                             impedance, IMPEDANCE_STRIDE, nc)

        def update():
            if req.acceleration == "impedance":
                K.impedance_update(active, d_nsteps, rec, tzo, om2, impedance, IMPEDANCE_STRIDE, load, load_new)
            else:
                K.relaxed_update(active, d_nsteps, req.relaxation, load, load_new)
        # Each iteration: the cars over the bridge moving under its input x (the modes of x
        # in q), their modal loads g, and the deck under g, whose change from the last
        # iteration's is tested with the rail loads' own. The deck outputs are those of the
        # final loads g, so the test measures the very histories the checks read, in the
        # iteration that produced them (measured on the deck under x, as before, it reported
        # each change one vehicle pass late).
        for k in range(1, req.max_iterations + 1):
            if k > 1:  # the modes under this iteration's input (the first's: the rigid pass's loads)
                K.modal_integrate(active, d_nsteps, rec, tzo, om2, load, q, qd, qdd)
            vehicle()
            r_load = load_step()
            modal_loads(load_new)
            bridge_pass(load_new)
            r = residuals(r_load, deck_residuals(arr.get(deck_delta), arr.get(peak)))
            running = active_np.astype(bool)
            iterations[running] = k
            residual[running] = r[running]
            done = running & (r.max(axis=1) < req.tolerance)
            converged |= done
            active_np = np.where(done, 0, active_np).astype(np.int32)
            if progress is not None:
                progress(k, int(active_np.sum()))
            if not active_np.any():
                break
            # the next bridge input from this pass's modal loads (and, accelerated, the last ones)
            active = arr.put(active_np, integer=True)
            update()
        # the deck outputs are the last deck pass's: the final loads' of every instance
    else:
        K.deck_change(active, d_nsteps, q, qdd, shapes, disp, acc, deck_delta, peak)
    if "deck_motion" in ext_dev:
        K.deck_add(d_nsteps, disp, acc, ext_dev["deck_motion"], peak)
    structure_max = None
    if ext is not None and ext.n_structure:
        smax = arr.zeros((n_inst, ext.n_structure))
        has_shapes = ext.structure_shapes is not None and bridge.n_modes > 0
        K.structure_peak(d_nsteps, q, ext_dev.get("structure_shapes", arr.zeros((1, 1))),
                         ext_dev.get("structure_motion", arr.zeros((1, 1, 1))), smax, has_shapes,
                         ext.structure_motion is not None)  # fmt: skip
        structure_max = arr.host(smax)
    keep = int(req.keep_histories)
    deck_peak = arr.host(peak)
    deck_disp = arr.host(disp, np.s_[:, :n_max]) if keep or req.static_correction else None
    if req.static_correction:
        _correct_deck(req, crossings, train, arr.scratch(force), deck_disp, deck_peak)
    summ = arr.zeros((n_inst, 6))
    d_span = arr.put(train.semi_span)
    K.wheel_summary(d_nsteps, force, flange_hist, arr.put(train.static_wheel), d_span, summ, nc, has_flange)
    s = arr.host(summ)
    lateral = nc == 4
    out = BatchResult(
        n_steps=n_steps, time_step=dt, iterations=iterations, residual=residual.max(axis=1),
        converged=converged, residual_parts=residual,
        wheel_force_max=s[:, 0], wheel_force_min=s[:, 1], unloading_max=s[:, 2],
        lateral_force_max=s[:, 3] if lateral else None, derailment_max=s[:, 4] if lateral else None,
        wheelset_lateral_max=s[:, 5] if lateral else None,
        carbody_acc_max=arr.host(body_max), deck_peak=deck_peak,
        n_modes_used=bridge.n_modes, lateral=lateral, structure_disp_max=structure_max,
    )
    if req.wheel_windows is not None:
        windows = np.asarray(req.wheel_windows, dtype=np.int32)
        ws = arr.zeros((n_inst, train.n_wheels, 9))
        K.wheel_passage_summary(d_nsteps, force, flange_hist, d_span, arr.put(windows, integer=True), ws, nc,
                                has_flange)
        out.wheel_passage_max = wheel_passage_maxima(arr.host(ws), windows, n_steps, req.train.static_wheel_loads)
    if has_flange:
        out.flange_force_max = np.abs(arr.get(flange_hist)[:, :n_max]).max(axis=(1, 2)).astype(float)
    if req.train.track is not None:  # the linearised contact's tensile time, per wheel
        loss = arr.zeros((n_inst, train.n_wheels, 2, 3))
        K.wheel_loss_time(d_nsteps, force, flange_hist, d_span, dt, loss, nc, has_flange)
        loss = arr.host(loss)
        out.contact_loss_time, out.contact_force_min, out.contact_force_max = loss[..., 0], loss[..., 1], loss[..., 2]
    if keep:
        out.deck_disp = deck_disp
        out.deck_acc = arr.host(acc, np.s_[:, :n_max])
        if hist_wheels.size:
            wf = arr.zeros((n_inst, n_alloc, hist_wheels.size, 2, 2), used=steps)
            K.wheel_history(d_nsteps, force, flange_hist, d_span, arr.put(hist_wheels, integer=True), wf, nc, has_flange)
            out.wheel_force = arr.host(wf, np.s_[:, :n_max])
        if hist_cars.size:
            out.carbody_acc = arr.host(body_hist, np.s_[:, :, :n_max])
    arr.release()
    return out


def wheel_passage_maxima(summary: np.ndarray, windows: np.ndarray, n_steps: np.ndarray,
                         static_wheel_loads: np.ndarray) -> np.ndarray:
    """The columns of ``BatchResult.wheel_passage_max`` from the per-wheelset extremes of
    :func:`.kernels.wheel_passage_summary` (``summary`` (n_inst, W, 9)) over the wheelsets
    on the bridge at some step of ``windows``. The unloading rate (P̄ − P)/P̄ of a wheel is
    largest at its smallest P (for P̄ > 0 it falls as P rises, rounded too), so it is taken
    from the smallest P: the same number as the largest over its steps."""
    static = np.asarray(static_wheel_loads, float).reshape(-1, 2)
    out = np.full((summary.shape[0], 6), np.nan)
    for i in range(summary.shape[0]):
        on = np.maximum(windows[i, :, 0], 0) <= np.minimum(windows[i, :, 1], int(n_steps[i]) - 1)
        if not on.any():
            continue
        s = summary[i, on]
        out[i, 0] = s[:, 0:2].max()
        out[i, 1] = s[:, 2:4].min()
        out[i, 2] = ((static[on] - s[:, 2:4]) / static[on]).max()
        out[i, 3] = s[:, 4:6].max()
        out[i, 4] = s[:, 6:8].max()
        out[i, 5] = s[:, 8].max()
    return out


def _padded_steps(req: BatchRequest, arr: _Arrays, n_max: int) -> int:
    """The time axis of the batch arrays: the crossing of the run's slowest speed where the
    request names it and the arrays are Taichi's, pooled, else the batch's longest."""
    if arr.pool is None or req.slowest_speed is None:
        return n_max
    slowest = plan_crossing(float(req.slowest_speed), float(req.time_step), req.train.length_over_axles,
                            req.bridge.x_extent, req.approach_length)
    return max(n_max, slowest.n_steps)


def _correct_deck(req: BatchRequest, crossings, train, force: np.ndarray, deck_disp: np.ndarray,
                  deck_peak: np.ndarray) -> None:
    """Add the static correction for the modes left out to the deck displacement histories and
    their peaks, in place, from the final rail loads ``force`` of every wheelset (numpy, after
    the iteration, whatever the backend). The deck accelerations are not corrected (the modes
    left out respond quasi-statically: :mod:`tbi_taichi.bridge.residual`), nor is the rail
    motion under the wheels that the vehicle passes read (the kernels' modal rail tables)."""
    table = req.bridge.residual_of(req.rail_index)
    for i, crossing in enumerate(crossings):
        n = crossing.n_steps
        wheel_x = crossing.wheel_x(train.wheel_offset, np.arange(n))
        deck_disp[i, :n] += table.correction(wheel_x, force[i, :n], train.rail_inputs)
        deck_peak[i, :, :, 0] = np.abs(deck_disp[i, :n]).max(axis=0, initial=0.0)


def _external_modes(ext: ExternalLoads | None) -> np.ndarray | None:
    """The modes an external excitation reaches (a nonzero modal force or structure shape):
    kept with the modes the train excites, though the rail may not move in them (a pier's
    sway under a collision still moves the pier top and, through the piers, the deck)."""
    if ext is None:
        return None
    reach = []
    if ext.modal_force is not None:
        reach.append(np.flatnonzero(np.any(ext.modal_force != 0.0, axis=(0, 1))))
    if ext.structure_shapes is not None:
        reach.append(np.flatnonzero(np.any(ext.structure_shapes != 0.0, axis=0)))
    return np.unique(np.concatenate(reach)) if reach else None


def _external_arrays(ext: ExternalLoads | None, arr: _Arrays, bridge) -> dict:
    """The external fields on the device, the modal ones cut to the kept modes; only those
    present (the kernels compile the absent ones out)."""
    if ext is None:
        return {}
    out = {}
    kept = bridge.kept_modes
    if ext.modal_force is not None and bridge.n_modes:
        out["modal_force"] = arr.put(ext.modal_force[:, :, kept])
    if ext.rail_motion is not None:
        out["ext_rail"] = arr.put(ext.rail_motion)
    if ext.car_force is not None:
        out["car_force"] = arr.put(ext.car_force)
    if ext.deck_motion is not None:
        out["deck_motion"] = arr.put(ext.deck_motion)
    if ext.structure_shapes is not None and bridge.n_modes:
        out["structure_shapes"] = arr.put(ext.structure_shapes[:, kept])
    if ext.structure_motion is not None:
        out["structure_motion"] = arr.put(ext.structure_motion)
    return out
