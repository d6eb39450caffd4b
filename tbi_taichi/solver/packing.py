"""Flatten trains, rail tables, profiles and modes into the padded arrays the passes read.

Shared by the Taichi kernels and their numpy twin (both read the same arrays), not by the
reference solver, which works on the model objects directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bridge.modal import ModalBridge
from ..vehicle.model import LinearCar, Train

#: largest car (free DOF, rail inputs) stepped with its operators in registers; bigger cars
#: (the 3D car) read their operators from memory (:mod:`.kernels`)
REGISTER_LIMIT = (8, 8)


@dataclass
class PackedTrain:
    """The cars of one train at every speed group, as operators indexed by car type.

    ``car_op[g, c]`` is the operator set of car c at speed group g (3D cars depend on speed;
    the vertical models have one group). Rail loads are stored per rail input:
    ``rail_inputs`` entries a wheelset, wheelset-major.
    """

    car_op: np.ndarray  # (n_groups, n_cars) int32
    car_wheel0: np.ndarray  # (n_cars,) int32 first global wheelset of each car
    wheel_offset: np.ndarray  # (n_wheels,) m behind the first wheelset
    nwheel: np.ndarray  # (n_types,) int32
    rail_inputs: int
    mats: dict  # name -> (n_types, ...) padded arrays
    static_wheel: np.ndarray  # (n_wheels, 2) P̄ of the left and right wheel [N]
    semi_span: np.ndarray  # (n_wheels,) b0 [m] (0 in the vertical models)
    # flange contact (:class:`~tbi_taichi.vehicle.model.FlangeContact`), where any car has it:
    # per type (k_f, δ, r0), k_f = 0 for a type without; the y DOF of each of its wheelsets
    flange_par: np.ndarray | None = None  # (n_types, 3)
    flange_dof: np.ndarray | None = None  # (n_types, max wheelsets) int32
    # "R", "Z" → the row pattern of ``mats[name + "_ptr"]``, ``mats[name + "_col"]`` that every
    # car type shares (:func:`row_pattern`): the Taichi memory kernel's compile-time constants,
    # taken here from the host's operators, not read back from the device on every pass
    row_patterns: dict | None = None

    @property
    def flange(self) -> bool:
        """Whether any car has flange contact (the solvers then carry the flange forces)."""
        return self.flange_par is not None

    @property
    def n_cars(self) -> int:
        return int(self.car_op.shape[1])

    def feedthrough(self) -> np.ndarray:
        """(n_groups, n_wheels, rail_inputs, 3): the diagonals of Ek, Ec and Ea of every
        wheelset's rail inputs at every speed group: the load a unit rail displacement,
        velocity or acceleration puts straight back on the same input (the inter-history
        iteration's impedance step, :func:`.kernels.impedance_update`)."""
        nc = self.rail_inputs
        out = np.zeros((self.car_op.shape[0], self.n_wheels, nc, 3))
        for g in range(self.car_op.shape[0]):
            for c in range(self.n_cars):
                t = self.car_op[g, c]
                k = self.nwheel[t] * nc
                w0 = self.car_wheel0[c]
                out[g, w0 : w0 + self.nwheel[t]] = self.mats["feed"][t, :k].reshape(-1, nc, 3)
        if nc == 4:
            # the creep damping of the lateral and yaw inputs is no feed-through at the bridge's
            # frequencies: the wheelset's own lateral and yaw motion follows the rail through
            # those very creep forces (c/(m ω) ≫ 1), so the bridge does not feel them as a
            # damper; counted, they over-correct the lateral modes (case study: contraction
            # 0.6 a pass instead of 0.2)
            out[:, :, 2:, 1] = 0.0
        return out

    @property
    def n_wheels(self) -> int:
        return int(self.wheel_offset.shape[0])

    @property
    def n_inputs(self) -> int:
        return self.n_wheels * self.rail_inputs

    @property
    def in_registers(self) -> bool:
        nf, nu = self.mats["A"].shape[1], self.mats["Kp"].shape[2]
        # the register kernel reads one vertical input a wheelset and skips Da (inertial coupling
        # to the wheelsets) and the lateral car-body rows: the lateral inputs, flange forces and
        # any car with those terms go to the memory kernel
        vertical_only = not self.mats["Da"].any() and not self.mats["body_acc"][:, 3:].any()
        return (nf <= REGISTER_LIMIT[0] and nu <= REGISTER_LIMIT[1] and self.rail_inputs == 1 and not self.flange
                and vertical_only)


def _car_key(car: LinearCar) -> bytes:
    parts = [car.M, car.C, car.K, car.Kp, car.Cp, car.Mp, car.Dk, car.Dc, car.Da, car.Ek, car.Ec, car.Ea,
             car.static_load, car.body_rows, np.array([car.rail_inputs, car.contact_semi_span]), car.feedthrough_diag]
    if car.flange is not None:
        fc = car.flange
        parts.append(np.array([fc.clearance, fc.stiffness, fc.radius, *fc.y_dofs]))
    return b"|".join(np.ascontiguousarray(p, dtype=float).tobytes() + str(p.shape).encode() for p in parts)


def newmark_operators(car: LinearCar, dt: float) -> dict:
    """Constant operators of Newmark's average-acceleration scheme for a linear car.

    A = (K + 2/dt C + 4/dt² M)⁻¹, AM = A M, AC = A C, Minv = M⁻¹ (for the initial acceleration).
    """
    nf = car.n_free
    if nf == 0:
        z = np.zeros((0, 0))
        return dict(A=z, AM=z, AC=z, Minv=z)
    A = np.linalg.inv(car.K + (2.0 / dt) * car.C + (4.0 / dt**2) * car.M)
    return dict(A=A, AM=A @ car.M, AC=A @ car.C, Minv=np.linalg.inv(car.M))


def stacked_operators(mats: dict, dt: float) -> dict:
    """The step as two matrix products on the stacked state s = [x, x', x'', u, u', u'']:

    x_{n+1} = W s (with s holding x_n, x'_n, x''_n and the rail inputs of step n+1),
    N = N̄ + Z s (s at step n+1), x''_0 = Y [u, u', u''] at rest;
    W = [a0 AM + a1 AC, a2 AM + AC, AM, A Kp, A Cp, A Mp], Z = [Dk, Dc, Da, Ek, Ec, Ea],
    Y = M⁻¹ [Kp, Cp, Mp] (a0 = 4/dt², a1 = 2/dt, a2 = 4/dt: Newmark's average acceleration).
    The padded rows and columns stay zero.

    The Taichi kernel steps the same x_{n+1} in effective-load form, W s = A R s', on the state
    s' = [x, x', x'', u, u', u'', w, z] with w = a0 x + a2 x' + x'' and z = a1 x + x':
    R = [0, 0, 0, Kp, Cp, Mp, M, C], its rows in the order ``A_perm`` of
    :func:`decoupled_blocks`, and A's two diagonal blocks in that order, ``A_b0`` and ``A_b1``
    (a zero 1 × 1 where there is one block). The numpy backend reads W (dense).
    """
    a0, a1, a2 = 4.0 / dt**2, 2.0 / dt, 4.0 / dt
    A, AM, AC = mats["A"], mats["AM"], mats["AC"]
    mm = lambda a, b: np.einsum("tab,tbc->tac", a, b)  # noqa: E731
    W = np.concatenate([a0 * AM + a1 * AC, a2 * AM + AC, AM, mm(A, mats["Kp"]), mm(A, mats["Cp"]), mm(A, mats["Mp"])], axis=2)
    Z = np.concatenate([mats[k] for k in ("Dk", "Dc", "Da", "Ek", "Ec", "Ea")], axis=2)
    Y = np.concatenate([mm(mats["Minv"], mats[k]) for k in ("Kp", "Cp", "Mp")], axis=2)
    M, C = mats["M"], mats["C"]
    R = np.concatenate([np.zeros_like(M), np.zeros_like(M), np.zeros_like(M), mats["Kp"], mats["Cp"], mats["Mp"], M, C],
                       axis=2)
    perm, n0 = decoupled_blocks(A)
    n1 = A.shape[1] - n0
    Ap = A[:, perm][:, :, perm]
    return dict(W=W, Z=Z, Y=Y, R=R[:, perm], A_perm=np.tile(perm.astype(np.int32), (A.shape[0], 1)),
                A_b0=Ap[:, :n0, :n0].copy(), A_b1=Ap[:, n0:, n0:].copy() if n1 else np.zeros((A.shape[0], 1, 1)))


def decoupled_blocks(A: np.ndarray) -> tuple[np.ndarray, int]:
    """A DOF order that makes every type's A = (K + 2/dt C + 4/dt² M)⁻¹ two diagonal blocks,
    and the size of the first: the smallest set of DOF that no type's A couples to the rest
    (the 3D car: its 6 vertical DOF of the 17 lateral), the others in the second block; one
    block (size nf) where A couples them all. Exact zeros only, so the blocked product is the
    dense one to round-off."""
    nf = A.shape[1]
    coupled = np.any(A != 0.0, axis=0) | np.any(A != 0.0, axis=0).T | np.eye(nf, dtype=bool)
    label = -np.ones(nf, dtype=int)
    for d in range(nf):  # connected components of the coupling pattern
        if label[d] < 0:
            stack, label[d] = [d], d
            while stack:
                for e in np.flatnonzero(coupled[stack.pop()] & (label < 0)):
                    label[e] = d
                    stack.append(e)
    used = np.any(A != 0.0, axis=(0, 2))  # padded DOF (zero rows) belong to no block of their own
    sizes = {lab: int(np.sum((label == lab) & used)) for lab in np.unique(label[used])}
    if len(sizes) < 2:
        return np.arange(nf), nf
    first = min(sizes, key=lambda lab: (sizes[lab], lab))
    in0 = (label == first) & used
    return np.concatenate([np.flatnonzero(in0), np.flatnonzero(~in0)]), int(in0.sum())


def sparse_rows(M: np.ndarray, union: bool = False) -> dict:
    """Row-compressed nonzeros of a stack of matrices (n_types, rows, cols), padded to the
    largest count over the types: ``ptr`` (n_types, rows + 1), ``col`` and ``val``
    (n_types, max nonzeros).

    The 3D car's operators are mostly structural zeros (the vertical and lateral cars decouple
    exactly, the car body reaches the rails through the bogies only, no term multiplies the
    yaw input's rate): of the stacked W 1363 of 2691 entries are nonzero, of R 160, of Z
    140 of 1872.
    Exact zeros only, so the sparse product is the dense one to round-off. ``union``: every
    type gets the union of the types' patterns, its own zeros in it stored (the Taichi kernel
    unrolls R and Z on that one pattern at compile time).
    """
    T, R, _ = M.shape
    nz = M != 0.0
    if union:  # every type on the union of the types' patterns (its own zeros stored)
        nz = np.broadcast_to(nz.any(axis=0), nz.shape)
    counts = nz.sum(axis=2)  # (T, R)
    ptr = np.zeros((T, R + 1), dtype=np.int32)
    ptr[:, 1:] = np.cumsum(counts, axis=1)
    width = max(1, int(ptr[:, -1].max()))
    col = np.zeros((T, width), dtype=np.int32)
    val = np.zeros((T, width))
    for t in range(T):
        r, c = np.nonzero(nz[t])  # row-major order: rows ascending, columns ascending
        col[t, : r.size] = c
        val[t, : r.size] = M[t, r, c]
    return dict(ptr=ptr, col=col, val=val)


def row_pattern(ptr: np.ndarray, col: np.ndarray) -> tuple:
    """The row-compressed pattern that every car type shares (:func:`sparse_rows` with
    ``union``), as (first nonzero, columns) a row: compile-time constants of the Taichi
    kernel (:func:`.kernels.vehicle_pass`)."""
    ptr, col = np.asarray(ptr), np.asarray(col)
    return tuple((int(ptr[0, r]), tuple(int(k) for k in col[0, ptr[0, r]:ptr[0, r + 1]])) for r in range(ptr.shape[1] - 1))


def _check_yaw_rates(car: LinearCar) -> None:
    """The rail's yaw input is the slope of the alignment: its rate is carried (the stored
    second derivative), its second rate is not (the third derivative is not stored), so no
    term may multiply it; the 3D car has none (its creep acts on the yaw angle only)."""
    if car.rail_inputs != 4:
        return
    yaw = slice(3, None, 4)
    for name in ("Mp", "Ea"):
        if np.any(getattr(car, name)[:, yaw]):
            raise ValueError(f"car {car.name!r}: {name} multiplies the rail's yaw acceleration, which the "
                             "solvers do not carry (the alignment's third derivative is not stored)")


def pack_train(trains: list[Train] | Train, dt: float) -> PackedTrain:
    """Operators of every car of ``trains`` (one train per speed group, same geometry)."""
    if isinstance(trains, Train):
        trains = [trains]
    first = trains[0]
    types: dict[bytes, int] = {}
    reps: list[LinearCar] = []
    car_op = np.zeros((len(trains), first.n_cars), dtype=np.int32)
    for g, train in enumerate(trains):
        if train.n_cars != first.n_cars or train.rail_inputs != first.rail_inputs:
            raise ValueError("pack_train: the trains of a batch must have the same cars")
        for c, car in enumerate(train.cars):
            key = _car_key(car)
            if key not in types:
                _check_yaw_rates(car)
                types[key] = len(reps)
                reps.append(car)
            car_op[g, c] = types[key]
    nf = max(1, max(c.n_free for c in reps))
    nu = max(c.n_inputs for c in reps)
    T = len(reps)
    shapes = dict(
        A=(nf, nf), AM=(nf, nf), AC=(nf, nf), Minv=(nf, nf),
        M=(nf, nf), C=(nf, nf), Kp=(nf, nu), Cp=(nf, nu), Mp=(nf, nu), Dk=(nu, nf), Dc=(nu, nf), Da=(nu, nf),
        Ek=(nu, nu), Ec=(nu, nu), Ea=(nu, nu), static_load=(nu,), body_acc=(6, nf), feed=(nu, 3),
    )
    mats = {k: np.zeros((T,) + s) for k, s in shapes.items()}
    for t, car in enumerate(reps):
        ops = newmark_operators(car, dt)
        f, u = car.n_free, car.n_inputs
        for k in ("A", "AM", "AC", "Minv"):
            mats[k][t, :f, :f] = ops[k]
        mats["M"][t, :f, :f], mats["C"][t, :f, :f] = car.M, car.C
        for k in ("Kp", "Cp", "Mp"):
            mats[k][t, :f, :u] = getattr(car, k)
        for k in ("Dk", "Dc", "Da"):
            mats[k][t, :u, :f] = getattr(car, k)
        for k in ("Ek", "Ec", "Ea"):
            mats[k][t, :u, :u] = getattr(car, k)
        mats["static_load"][t, :u] = car.static_load
        mats["feed"][t, :u] = car.feedthrough_diag
        mats["body_acc"][t, :, :f] = car.body_rows
    mats.update(stacked_operators(mats, dt))
    # a force on the car body at its CG ([F_z, F_y, M_x], :attr:`LinearCar.body_force_rows`):
    # its Newmark column A B (x_{n+1} gains A B f_{n+1}) and M⁻¹ B for the state at rest of step 0
    body_force = np.zeros((T, nf, 3))
    for t, car in enumerate(reps):
        body_force[t, : car.n_free] = car.body_force_rows
    mm = lambda a, b: np.einsum("tab,tbc->tac", a, b)  # noqa: E731
    mats["Fa"], mats["Fy"] = mm(mats["A"], body_force), mm(mats["Minv"], body_force)
    # row-compressed where the Taichi memory kernel reads them so (W, dense, only the numpy
    # backend reads: the kernel takes R and A's blocks instead)
    for name in ("R", "Z", "body_acc", "Fa"):
        mats.update({f"{name}_{k}": v for k, v in sparse_rows(mats[name], union=name in ("R", "Z")).items()})
    mats["roll_scale"] = np.array([0.5 / c.contact_semi_span if c.rail_inputs == 4 else 0.0 for c in reps])
    flange_par, flange_dof = _flange_arrays(reps, dt)
    wheel0 = np.cumsum([0] + [c.n_wheels for c in first.cars])[:-1]
    return PackedTrain(
        car_op=car_op,
        car_wheel0=wheel0.astype(np.int32),
        wheel_offset=first.wheel_positions.astype(float),
        nwheel=np.array([c.n_wheels for c in reps], dtype=np.int32),
        rail_inputs=int(first.rail_inputs),
        mats=mats,
        static_wheel=first.static_wheel_loads.astype(float),
        semi_span=np.concatenate([np.full(c.n_wheels, c.contact_semi_span) for c in first.cars]).astype(float),
        flange_par=flange_par,
        flange_dof=flange_dof,
        row_patterns={name: row_pattern(mats[f"{name}_ptr"], mats[f"{name}_col"]) for name in ("R", "Z")},
    )


def _flange_arrays(reps: list[LinearCar], dt: float):
    """Flange parameters (k_f, δ, r0) and y DOF of every car type; None, None without any."""
    if all(c.flange is None for c in reps):
        return None, None
    par = np.zeros((len(reps), 3))
    dof = np.zeros((len(reps), max(c.n_wheels for c in reps)), dtype=np.int32)
    for t, car in enumerate(reps):
        fc = car.flange
        if fc is None:
            continue
        if car.rail_inputs != 4:
            raise ValueError(f"car {car.name!r}: flange contact needs the 3D model (lateral rail inputs)")
        car.check_flange_step(dt)
        par[t] = fc.stiffness, fc.clearance, fc.radius
        dof[t, : len(fc.y_dofs)] = fc.y_dofs
    return par, dof


@dataclass
class PackedBridge:
    seg_x0: np.ndarray
    seg_x1: np.ndarray
    seg_mode: np.ndarray  # (n_seg, k) int32 into the kept modes, -1 padded
    seg_coef: np.ndarray  # (n_seg, k, n_components, 4) rail shape cubics: z, or z, y, rx
    kept_modes: np.ndarray  # indices into bridge modes
    n_vertical: int  # the kept modes that move the rail in z alone come first: this many
    omega: np.ndarray
    zeta: np.ndarray
    point_shapes: np.ndarray  # (n_points, 2, n_kept)

    @property
    def n_modes(self) -> int:
        return int(self.kept_modes.shape[0])


def pack_bridge(bridge: ModalBridge, rail_index: int = 0, rail_inputs: int = 1,
                extra_modes: np.ndarray | None = None) -> PackedBridge:
    """Rail table of one loaded track, keeping only the modes the train can excite (and
    ``extra_modes``, indices into the bridge's modes that an external excitation reaches).

    Vertical models (``rail_inputs`` 1) take the z component alone: a mode with no vertical
    shape anywhere on the rail gets no load from vertical wheel forces and gives no rail
    motion, so it drops out exactly. The 3D model takes z, y and rx and keeps every mode that
    moves the rail in any of them.
    """
    rail = bridge.rails[rail_index]
    coef = rail.coef[:1] if rail_inputs == 1 else rail.coef  # (n_comp, n_seg, k, 4)
    coef = np.moveaxis(coef, 0, 2)  # (n_seg, k, n_comp, 4)
    idx = rail.mode_index
    if idx.shape[1] == 0:  # a table with no mode columns (rigid track): one empty column
        idx = -np.ones((idx.shape[0], 1), dtype=int)
        coef = np.zeros((coef.shape[0], 1) + coef.shape[2:])
    nonzero = np.abs(coef).max(axis=(2, 3), initial=0.0) > 0.0
    used = np.unique(idx[(idx >= 0) & nonzero])
    if extra_modes is not None:
        used = np.union1d(used, np.asarray(extra_modes, dtype=int))
    if used.size == 0:
        used = np.zeros(0, dtype=int)
    used, n_vertical = _vertical_first(used, coef, idx)
    remap = -np.ones(max(bridge.n_modes, 1), dtype=np.int64)
    remap[used] = np.arange(used.size)
    seg_mode = np.where((idx >= 0) & nonzero, remap[np.clip(idx, 0, None)], -1)
    # compact the k axis
    k_max = max(1, int((seg_mode >= 0).sum(axis=1).max(initial=0)))
    order = np.argsort(seg_mode < 0, axis=1, kind="stable")
    seg_mode_c = np.take_along_axis(seg_mode, order, axis=1)[:, :k_max]
    coef_c = np.take_along_axis(coef, order[:, :, None, None], axis=1)[:, :k_max]
    coef_c = np.where(seg_mode_c[:, :, None, None] >= 0, coef_c, 0.0)
    return PackedBridge(
        seg_x0=rail.x_start.astype(float),
        seg_x1=rail.x_end.astype(float),
        seg_mode=seg_mode_c.astype(np.int32),
        seg_coef=np.ascontiguousarray(coef_c, dtype=float),
        kept_modes=used,
        n_vertical=n_vertical,
        omega=bridge.omega[used],
        zeta=bridge.damping_ratios[used],
        point_shapes=np.ascontiguousarray(bridge.point_shapes[:, :, used], dtype=float),
    )


def _vertical_first(used: np.ndarray, coef: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, int]:
    """The kept modes reordered so that those whose rail shape has no y and no rx anywhere
    come first, and their count. On a straight girder symmetric about its vertical plane the
    modes split exactly into vertical bending (and longitudinal sway), which move the rail in
    z alone, and lateral-torsional modes (the case study: 43 and 37 of 80); the rail kernels
    then sum one component of the first group instead of three. ``coef`` (n_seg, k,
    n_comp, 4), ``idx`` (n_seg, k) the bridge mode of each column (-1: none)."""
    if coef.shape[2] == 1 or used.size == 0:
        return used, int(used.size)
    lateral = np.zeros(int(max(idx.max(initial=0), used.max())) + 1, dtype=bool)
    moves = np.abs(coef[:, :, 1:]).max(axis=(2, 3)) > 0.0
    lateral[idx[(idx >= 0) & moves]] = True
    vertical = ~lateral[used]
    return np.concatenate([used[vertical], used[~vertical]]), int(vertical.sum())


def sdof_recurrence(omega: np.ndarray, zeta: np.ndarray, dt: float) -> np.ndarray:
    """Coefficients A, B, C, D, A', B', C', D' of the exact piecewise-linear-load recurrence.

    Unit mass, k = ω². Valid for 0 ≤ ζ < 1.

    References
    ----------
    Chopra A. K., *Dynamics of Structures*, 4th ed., §5.2, Table 5.2.1.
    """
    w = np.asarray(omega, float)
    z = np.asarray(zeta, float)
    k = w**2
    wd = w * np.sqrt(1.0 - z**2)
    e = np.exp(-z * w * dt)
    s = np.sin(wd * dt)
    c = np.cos(wd * dt)
    r = z / np.sqrt(1.0 - z**2)
    wdt = w * dt
    A = e * (r * s + c)
    B = e * s / wd
    C = (2 * z / wdt + e * (((1 - 2 * z**2) / (wd * dt) - r) * s - (1 + 2 * z / wdt) * c)) / k
    D = (1 - 2 * z / wdt + e * ((2 * z**2 - 1) / (wd * dt) * s + 2 * z / wdt * c)) / k
    Ap = -e * (w / np.sqrt(1 - z**2)) * s
    Bp = e * (c - r * s)
    Cp = (-1 / dt + e * ((w / np.sqrt(1 - z**2) + z / (dt * np.sqrt(1 - z**2))) * s + c / dt)) / k
    Dp = (1 - e * (r * s + c)) / (k * dt)
    return np.stack([A, B, C, D, Ap, Bp, Cp, Dp], axis=1)


@dataclass
class PackedProfiles:
    irr: np.ndarray  # (n_profiles, n_channels, 3, n_x): rail-input channels, derivative orders 0..2
    x0: float
    dx: float


def irregularity_channels(values: np.ndarray, rail_inputs: int) -> np.ndarray:
    """A profile's components (4, 3, n_x) as the channels of the rail inputs, (rail_inputs, 3, n_x).

    Vertical models: the vertical profile. 3D: vertical (z); cross-level (roll, before the
    kernels divide it by 2 b0 of each car); alignment (y); alignment slope (yaw: its derivative
    orders 1 and 2, then zero where the third would be, which no car term multiplies).
    """
    vertical, alignment, cross_level = values[0], values[1], values[2]
    if rail_inputs == 1:
        return vertical[None]
    slope = np.stack([alignment[1], alignment[2], np.zeros_like(alignment[0])])
    return np.stack([vertical, cross_level, alignment, slope])


def pack_profiles(profiles: list, rail_inputs: int = 1) -> PackedProfiles:
    """Stack the rail-input channels of profiles that share one grid."""
    first = profiles[0]
    for p in profiles[1:]:
        if p.x0 != first.x0 or p.dx != first.dx or p.values.shape != first.values.shape:
            raise ValueError("all profiles of a batch must share one grid")
    irr = np.stack([irregularity_channels(p.values, rail_inputs) for p in profiles]).astype(float)
    return PackedProfiles(irr=np.ascontiguousarray(irr), x0=float(first.x0), dx=float(first.dx))


#: steps of a wheelset's rail-motion window beyond the ends of its time on the bridge, so that
#: a step the kernels' rounding puts on the bridge is never outside it
WINDOW_MARGIN = 2


def rail_windows(speed, n_steps, x_lo: float, x_hi: float, wheel_offset, x_front0: float, dt: float):
    """Each wheelset's window of steps in :func:`.kernels.rail_motion`'s table: ``first`` (n_inst,
    n_wheels; int32), the step its window starts at, and the window's length in steps (the
    longest over the batch). A wheelset is on the rail table (x_lo ≤ x ≤ x_hi) from
    (x_lo − x_front0 + offset) / (V dt) to (x_hi − x_front0 + offset) / (V dt);
    :data:`WINDOW_MARGIN` steps more on each side (numpy arrays or ndarrays)."""
    speed, n_steps, wheel_offset = (a.to_numpy() if hasattr(a, "to_numpy") else np.asarray(a)
                                    for a in (speed, n_steps, wheel_offset))  # fmt: skip
    step = (np.asarray(speed, float) * dt)[:, None]
    lo = np.floor((x_lo - x_front0 + wheel_offset[None, :]) / step) - WINDOW_MARGIN
    hi = np.ceil((x_hi - x_front0 + wheel_offset[None, :]) / step) + WINDOW_MARGIN
    last = np.asarray(n_steps)[:, None] - 1
    first = np.clip(lo, 0, last)
    length = int(max(1, (np.clip(hi, 0, last) - first + 1).max()))
    return first.astype(np.int32), length
