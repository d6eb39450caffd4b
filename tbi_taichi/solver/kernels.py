"""Taichi kernels of the inter-history iteration (method.md §5), batched over instances.

Layout: every array is instance-major; histories are contiguous over time. Kernels take
ndarrays, so a new batch size or train does not recompile; dtypes follow the precision chosen
in :mod:`.backend` (one compile per dtype).

Passes of one iteration:
- ``rail_motion`` (before every vehicle pass on the moving bridge): one thread per (instance,
  time step) computes the bridge's motion under every wheelset from the last iteration's
  modal histories (the modal sums, with the chain-rule terms of the corresponding
  assumption), once a rail segment for the wheelsets on it, over the rail table by mode
  (``mode_table``);
- ``vehicle_pass``: one thread per (instance, car) loops over time, reads the rail under each
  of its wheelsets (irregularity + the bridge's part from ``rail_motion``) and steps the car
  with Newmark's average acceleration, storing the history of its loads on the rails. Small cars (the vertical models) keep their state and
  operators in fixed-size register matrices, their sizes the padded DOF counts of the train;
  the 23-DOF 3D car keeps its stacked state in the thread's own local array and steps it in
  effective-load form, the load R s row-compressed and x_{n+1} = A r by A's two decoupled
  dense blocks (:func:`.packing.stacked_operators`, :func:`.packing.sparse_rows`): the
  stacked W = A R would be half structural zeros, and nine tenths of Z are;
- ``modal_load``: one thread per (instance, time step) maps the rail loads onto the modes
  active under the wheelsets (virtual work: the transpose of the rail interpolation), the
  loads of a rail segment's wheelsets first summed onto its cubics' coefficients;
- ``modal_integrate``: one thread per (instance, mode) steps the modal SDOF with the exact
  recurrence for piecewise-linear load;
- ``force_change`` and ``deck_change``: what the last iteration changed, per (instance,
  block of steps) and per (instance, output point, direction) (:mod:`.convergence`);
- ``impedance_update`` (or ``relaxed_update``, the paper's): the next bridge input, one
  thread per (instance, mode); ``rail_impedance`` once a batch.

Rail inputs a wheelset (``NC``): 1 in the vertical models (z), 4 in 3D (z, roll, y, yaw; see
:mod:`tbi_taichi.vehicle.model`), read from the rail table's components (z, y, rx): roll is
the deck's rx, yaw the slope of y.

Only the outermost loop of a Taichi kernel is parallel; the time loops inside are serial by
design (each step needs the previous one). Taichi compiles ``a[k] += x`` on an ndarray to an
atomic add (on the CPU a locked instruction, which also stops the core overlapping the loop's
iterations): where the element is the thread's own, the kernels write ``a[k] = a[k] + x``.
"""

import numpy as np
import taichi as ti

from .packing import rail_windows, row_pattern

nd = ti.types.ndarray()


@ti.func
def _segment(seg_x0: ti.template(), seg_x1: ti.template(), x):
    """Index of the rail segment containing x, or -1 off the bridge (binary search)."""
    n = seg_x0.shape[0]
    s = -1
    if x >= seg_x0[0] and x <= seg_x1[n - 1]:
        lo = 0
        hi = n - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if seg_x0[mid] <= x:
                lo = mid
            else:
                hi = mid - 1
        s = lo
    return s


@ti.func
def _segment_from(seg_x0: ti.template(), seg_x1: ti.template(), x, hint):
    """:func:`_segment` given ``hint``, the segment of a wheelset ahead: where x lies on the
    rail below the hint's next segment, the largest s ≤ hint with seg_x0[s] ≤ x, walked down
    from the hint (a train's wheelsets are a few segments apart, against seven steps of the
    binary search); otherwise, or without a hint (-1), the binary search. The same segment
    as :func:`_segment` for any x and hint."""
    n = seg_x0.shape[0]
    s = -1
    if hint >= 0 and x >= seg_x0[0] and x <= seg_x1[n - 1] and (hint == n - 1 or x < seg_x0[ti.min(hint + 1, n - 1)]):
        s = hint
        while seg_x0[s] > x:
            s -= 1
    else:
        s = _segment(seg_x0, seg_x1, x)
    return s


@ti.func
def _profile(irr: ti.template(), p, ch, x0, dx, x, d: ti.template()):
    """Irregularity channel ``ch`` (derivative order d) at x by linear interpolation; zero off
    the grid."""
    nx = irr.shape[3]
    v = 0.0
    f = (x - x0) / dx
    if f >= 0.0 and f <= nx - 1:
        k = ti.min(ti.cast(ti.floor(f), ti.i32), nx - 2)
        a = f - k
        v = (1.0 - a) * irr[p, ch, d, k] + a * irr[p, ch, d, k + 1]
    return v


#: the operators of :attr:`.packing.PackedTrain.mats` each vehicle kernel reads: the register
#: kernel (small cars, dense) and the memory kernel (row-compressed R, Z, the car-body rows
#: and the car-body force's columns, and A by its blocks; ``A`` itself for the flange forces)
REGISTER_OPERATORS = ("A", "AM", "AC", "Minv", "Kp", "Cp", "Mp", "Dk", "Dc", "Ek", "Ec", "Ea", "static_load",
                      "body_acc", "Fa", "Fy")  # fmt: skip
MEMORY_OPERATORS = ("R_ptr", "R_col", "R_val", "A_perm", "A_b0", "A_b1", "Z_ptr", "Z_col", "Z_val", "body_acc_ptr",
                    "body_acc_col", "body_acc_val", "Y", "static_load", "roll_scale", "A", "Fa_ptr", "Fa_col",
                    "Fa_val", "Fy")  # fmt: skip


def operators(in_registers: bool) -> tuple[str, ...]:
    """The names of the operators :func:`vehicle_pass` reads (those the batch puts on the device)."""
    return REGISTER_OPERATORS if in_registers else MEMORY_OPERATORS


def vehicle_pass(
    active, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx,
    seg_x0, seg_x1, seg_mode, seg_coef, q, qd, qdd,
    car_op, car_wheel0, wheel_offset, nwheel, mats, rail_inputs, max_wheels, in_registers,
    x_front0, dt, force, body_hist_slot, body_hist, body_max,
    flange_par, flange_dof, flange_hist, has_flange, rail=None, ext_rail=None, car_force=None, resume=None,
    row_patterns=None,
):
    """Step every car of every active instance over its whole crossing.

    ``resume`` = (start, saved, mode): until its wheelsets' rail-motion windows begin
    (``start`` (n_inst, n_cars), :func:`.packing.rail_windows`) a car runs on the ground, and
    its steps there are the same in every pass of the iteration (the bridge's rail motion is
    zero off the bridge; irregularity and external inputs do not change between passes). Mode
    1 steps from rest and saves each car's state at its start step into ``saved`` (n_inst,
    n_cars, :func:`car_state_size`); mode 2 resumes every car from there, leaving the earlier
    steps' rail loads and car-body histories as the saving pass wrote them. None (mode 0):
    every step from rest.

    ``ext_rail`` (n_inst, n_max, n_wheelsets, 3, NC): rail motion added to every wheelset's
    inputs (:attr:`.external.ExternalLoads.rail_motion`); ``car_force`` (n_inst, n_max, n_cars,
    3): forces on the car bodies (:attr:`.external.ExternalLoads.car_force`), through the
    operators ``Fa`` = A B (``Fa_*`` row-compressed) and ``Fy`` = M⁻¹ B of
    :func:`.packing.pack_train`. None: compiled out (the kernels without them).
    ``row_patterns``: :attr:`.packing.PackedTrain.row_patterns`; None: taken from ``mats``
    (read back from the device where they are ndarrays).

    The bridge's motion under every wheelset depends on the modal histories and the wheel
    positions only, not on the cars: ``rail`` = (first, table) holds it, from
    :func:`rail_motion` (parallel over instance and step; :func:`.packing.rail_windows`), and the cars'
    serial time loops read a few numbers a wheelset-step from it. Where the caller passes
    none, it is computed here from ``q``, ``qd``, ``qdd`` (the batch computes it itself, and
    not at all on the rigid bridge).

    In registers (``in_registers``) the padded sizes (free DOFs, rail inputs) are compile-time
    constants, so that a car's state and operators live in registers; one compile per vehicle
    model. Otherwise the stacked state lives in each thread's local array. With ``has_flange``
    (3D cars only) the kernel adds the explicit flange forces (:class:`tbi_taichi.vehicle.model.FlangeContact`; per car type ``flange_par`` = k_f, δ, r0
    and ``flange_dof`` the y DOF of each wheelset) and writes them to ``flange_hist``
    (n_inst, n_max, n_wheelsets); without, it compiles to the linear kernel.
    """
    nc = int(rail_inputs)
    if rail is None:
        host = (lambda a: a.to_numpy() if hasattr(a, "to_numpy") else np.asarray(a))  # noqa: E731
        first, n_window = rail_windows(speed, n_steps, float(host(seg_x0)[0]), float(host(seg_x1)[-1]), wheel_offset,
                                       x_front0, dt)  # fmt: skip
        shape = (force.shape[0], wheel_offset.shape[0], n_window, 3 * nc)
        table = np.zeros(shape) if isinstance(q, np.ndarray) else ti.ndarray(q.dtype, shape=shape)
        if not isinstance(q, np.ndarray):
            first_nd = ti.ndarray(ti.i32, shape=first.shape)
            first_nd.from_numpy(first)
            first = first_nd
        rail = (first, table)
        rail_motion(active, speed, n_steps, seg_x0, seg_x1, mode_table(seg_mode, seg_coef, q.shape[2]), wheel_offset,
                    x_front0, dt, q, qd, qdd, first, table, nc, 0)  # fmt: skip
    has_rail, has_force = ext_rail is not None, car_force is not None
    if not has_rail or not has_force:
        dummy = (lambda shape: np.zeros(shape) if isinstance(q, np.ndarray) else ti.ndarray(q.dtype, shape=shape))  # noqa: E731
        ext_rail = dummy((1, 1, 1, 1, 1)) if not has_rail else ext_rail
        car_force = dummy((1, 1, 1, 1)) if not has_force else car_force
    if resume is None:
        start = np.zeros((1, 1), dtype=np.int32) if isinstance(q, np.ndarray) else ti.ndarray(ti.i32, shape=(1, 1))
        saved = np.zeros((1, 1, 1)) if isinstance(q, np.ndarray) else ti.ndarray(q.dtype, shape=(1, 1, 1))
        resume = (start, saved, 0)
    start, saved, mode = resume
    if in_registers:
        _vehicle_pass(
            active, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx, rail[0], rail[1],
            car_op, car_wheel0, wheel_offset, nwheel,
            mats["A"], mats["AM"], mats["AC"], mats["Minv"],
            mats["Kp"], mats["Cp"], mats["Mp"], mats["Dk"], mats["Dc"],
            mats["Ek"], mats["Ec"], mats["Ea"], mats["static_load"], mats["body_acc"],
            x_front0, dt, force, body_hist_slot, body_hist, body_max,
            ext_rail, car_force, mats["Fa"], mats["Fy"], start, saved, int(mode),
            int(mats["A"].shape[1]), int(mats["Kp"].shape[2]), has_rail, has_force,
        )
    else:
        if row_patterns is None:
            host = (lambda a: a.to_numpy() if hasattr(a, "to_numpy") else np.asarray(a))  # noqa: E731
            row_patterns = {name: row_pattern(host(mats[f"{name}_ptr"]), host(mats[f"{name}_col"])) for name in "RZ"}
        _vehicle_pass_local(
            active, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx, rail[0], rail[1],
            car_op, car_wheel0, wheel_offset, nwheel,
            mats["R_ptr"], mats["R_col"], mats["R_val"], mats["A_perm"], mats["A_b0"], mats["A_b1"], mats["Z_ptr"], mats["Z_col"], mats["Z_val"],
            mats["body_acc_ptr"], mats["body_acc_col"], mats["body_acc_val"], mats["Y"], mats["static_load"],
            mats["roll_scale"], x_front0, dt, force, body_hist_slot, body_hist, body_max,
            mats["A"], flange_par, flange_dof, flange_hist,
            ext_rail, car_force, mats["Fa_ptr"], mats["Fa_col"], mats["Fa_val"], mats["Fy"], start, saved, int(mode),
            int(mats["A"].shape[1]), int(mats["static_load"].shape[1]), int(mats["A_b0"].shape[1]), row_patterns["R"], row_patterns["Z"],
            nc, int(max_wheels), bool(has_flange),
            has_rail, has_force,
        )


def car_state_size(mats: dict, in_registers: bool) -> int:
    """The numbers of a car's state that :func:`vehicle_pass` saves to resume from (``resume``):
    in registers x, x', x'' and the car-body peaks (3); otherwise also the rail inputs u, u',
    u'' of the last step (the flange contact's predictor reads them) and 6 peaks."""
    nf = int(mats["A"].shape[1])
    if in_registers:
        return 3 * nf + 3
    return 3 * nf + 3 * int(mats["static_load"].shape[1]) + 6


@ti.func
def _modal_rail(seg_coef: ti.template(), s, k, comp: ti.template(), xl):
    """Shape of one mode on segment s (component comp) and its first two x-derivatives."""
    c0 = seg_coef[s, k, comp, 0]
    c1 = seg_coef[s, k, comp, 1]
    c2 = seg_coef[s, k, comp, 2]
    c3 = seg_coef[s, k, comp, 3]
    phi = c0 + xl * (c1 + xl * (c2 + xl * c3))
    dphi = c1 + xl * (2.0 * c2 + 3.0 * xl * c3)
    ddphi = 2.0 * c2 + 6.0 * xl * c3
    return ti.Vector([phi, dphi, ddphi, 6.0 * c3])


@ti.func
def _channel_shapes(seg_coef: ti.template(), s, k, xl, NC: ti.template()):
    """The shape of table column k of segment s at xl in each rail-input channel: z; in 3D
    also roll (the deck's rx), y and yaw (the slope of y). The loads of the rail inputs do
    virtual work through exactly these (the transpose of the rail interpolation)."""
    out = ti.Vector([0.0, 0.0, 0.0, 0.0])
    out[0] = _modal_rail(seg_coef, s, k, 0, xl)[0]
    if ti.static(NC == 4):
        sy = _modal_rail(seg_coef, s, k, 1, xl)
        out[1] = _modal_rail(seg_coef, s, k, 2, xl)[0]
        out[2] = sy[0]
        out[3] = sy[1]
    return out


@ti.func
def _rail_cubics(coef: ti.template(), q: ti.template(), qd: ti.template(), qdd: ti.template(), i, n, s,
                 n_vertical, NCOMP: ti.template()):
    """The rail's cubic on segment s at step n, summed over the modes before it is evaluated:
    ``S[3 comp + kind, j]`` = Σ_m c_{comp,j,m} (q, q', q'')_m, from the mode-indexed table
    ``coef[s, comp, j, m]`` (:func:`mode_table`). Summing the coefficients first takes 3 ·
    NCOMP · 4 multiply-adds a mode, against evaluating every mode's shape and its derivatives
    at the wheel and then summing. The modes are the table's last, contiguous axis, as in
    the modal histories, and each component is its own loop of twelve sums: the compiler
    vectorises the loop over the modes (about twice the rate of the mode-by-mode loop over
    all 36 sums). The first ``n_vertical`` modes move the rail in z alone
    (:attr:`.packing.PackedBridge.n_vertical`): their y and rx columns are zero, so the y and
    rx loops start after them."""
    S = ti.Matrix([[0.0, 0.0, 0.0, 0.0] for _ in range(3 * NCOMP)])
    for comp in ti.static(range(NCOMP)):
        m0 = 0
        if ti.static(comp > 0):
            m0 = n_vertical
        a = ti.Vector([0.0, 0.0, 0.0, 0.0])
        b = ti.Vector([0.0, 0.0, 0.0, 0.0])
        c = ti.Vector([0.0, 0.0, 0.0, 0.0])
        for m in range(m0, coef.shape[3]):
            qm = q[i, n, m]
            qdm = qd[i, n, m]
            qddm = qdd[i, n, m]
            for j in ti.static(range(4)):
                k = coef[s, comp, j, m]
                a[j] += k * qm
                b[j] += k * qdm
                c[j] += k * qddm
        for j in ti.static(range(4)):
            S[3 * comp, j] = a[j]
            S[3 * comp + 1, j] = b[j]
            S[3 * comp + 2, j] = c[j]
    return S


@ti.func
def _cubic(S: ti.template(), row: ti.template(), xl):
    """Value and first three x-derivatives at xl of the cubic in row ``row`` of S."""
    c0 = S[row, 0]
    c1 = S[row, 1]
    c2 = S[row, 2]
    c3 = S[row, 3]
    return ti.Vector([c0 + xl * (c1 + xl * (c2 + xl * c3)), c1 + xl * (2.0 * c2 + 3.0 * xl * c3),
                      2.0 * c2 + 6.0 * xl * c3, 6.0 * c3])


@ti.func
def _moving_rail(S: ti.template(), comp: ti.template(), order: ti.template(), xl, V):
    """(u, u', u'') of one rail channel from the summed cubic of component comp, whose shape is
    the component's x-derivative of ``order`` (0; 1 for yaw, the slope of y): the chain rule
    of the corresponding assumption, d/dt = ∂/∂t + V ∂/∂x."""
    a = _cubic(S, 3 * comp, xl)  # of q
    b = _cubic(S, 3 * comp + 1, xl)  # of q'
    c = _cubic(S, 3 * comp + 2, xl)  # of q''
    return ti.Vector([
        a[order],
        b[order] + V * a[order + 1],
        c[order] + 2.0 * V * b[order + 1] + V * V * a[order + 2],
    ])


@ti.kernel
def rail_motion(
    active: nd, speed: nd, n_steps: nd, seg_x0: nd, seg_x1: nd, coef: nd, wheel_offset: nd, x_front0: ti.f64, dt: ti.f64,
    q: nd, qd: nd, qdd: nd, first: nd, rail: nd, NC: ti.template(), n_vertical: ti.i32,
):
    """The bridge's part of the rail motion under every wheelset: ``rail[i, w, n − first[i, w],
    d · NC + ch]`` = u, u', u'' (d = 0, 1, 2) of rail-input channel ch (z; in 3D z, roll, y,
    yaw) at wheelset w and step n, with the chain-rule terms of the corresponding assumption
    (d/dt = ∂/∂t + V ∂/∂x); zero off the bridge. The table holds each wheelset's window of
    steps around its time on the bridge (:func:`.packing.rail_windows`), not the whole crossing.

    It depends on the modal histories (the last iteration's) and the wheel positions only, so
    it is one thread per (instance, step), not inside the cars' serial time loops. The modal
    sums of a rail segment (:func:`_rail_cubics`) serve every wheelset on it at that step: the
    wheelsets are in order along the train, so those on one segment come one after another."""
    n_inst = active.shape[0]
    n_max = q.shape[1]
    n_wheels = wheel_offset.shape[0]
    n_window = rail.shape[2]
    NCOMP = ti.static(1 if NC == 1 else 3)
    for i, n in ti.ndrange(n_inst, n_max):
        if active[i] != 0 and n < n_steps[i]:
            V = speed[i]
            s_last = -1
            S = ti.Matrix([[0.0, 0.0, 0.0, 0.0] for _ in range(3 * NCOMP)])
            for w in range(n_wheels):
                k = n - first[i, w]
                if k < 0 or k >= n_window:
                    continue
                x = x_front0 + V * n * dt - wheel_offset[w]
                s = _segment_from(seg_x0, seg_x1, x, s_last)  # s_last: the last wheelset's on the rail
                R = ti.Matrix([[0.0, 0.0, 0.0] for _ in range(NC)])
                if s >= 0:
                    if s != s_last:
                        S = _rail_cubics(coef, q, qd, qdd, i, n, s, n_vertical, NCOMP)
                        s_last = s
                    xl = x - seg_x0[s]
                    if ti.static(NC == 4):
                        # channel ← (table component, derivative order): z (0, 0), roll (rx: 2, 0),
                        # y (1, 0), yaw (1, 1); yaw is the slope of y, so its shape and
                        # x-derivatives are those of y one order up
                        rz = _moving_rail(S, 0, 0, xl, V)
                        rr = _moving_rail(S, 2, 0, xl, V)
                        ry = _moving_rail(S, 1, 0, xl, V)
                        rw = _moving_rail(S, 1, 1, xl, V)
                        for d in ti.static(range(3)):
                            R[0, d] = rz[d]
                            R[1, d] = rr[d]
                            R[2, d] = ry[d]
                            R[3, d] = rw[d]
                    else:
                        r = _moving_rail(S, 0, 0, xl, V)
                        for d in ti.static(range(3)):
                            R[0, d] = r[d]
                for d in ti.static(range(3)):
                    for ch in ti.static(range(NC)):
                        rail[i, w, k, d * NC + ch] = R[ch, d]


@ti.func
def _rail_3d(irr: ti.template(), p, roll_scale, irr_x0, irr_dx, first: ti.template(), rail: ti.template(), i, n, w,
             x, V, ext: ti.template(), RM: ti.template()):
    """Rows z, roll, y, yaw of (u, u', u'') of wheelset w at x: the irregularity plus the
    bridge's part from :func:`rail_motion` (zero outside the wheelset's window)."""
    R = ti.Matrix([[0.0, 0.0, 0.0] for _ in range(4)])
    for ch in ti.static(range(4)):
        R[ch, 0] = _profile(irr, p, ch, irr_x0, irr_dx, x, 0)
        R[ch, 1] = V * _profile(irr, p, ch, irr_x0, irr_dx, x, 1)
        R[ch, 2] = V * V * _profile(irr, p, ch, irr_x0, irr_dx, x, 2)
    for d in ti.static(range(3)):
        R[1, d] *= roll_scale  # cross-level → roll of the wheelset
    k = n - first[i, w]
    if k >= 0 and k < rail.shape[2]:
        for d in ti.static(range(3)):
            for ch in ti.static(range(4)):
                R[ch, d] += rail[i, w, k, d * 4 + ch]
    if ti.static(RM):
        # the external rail motion (ground, quasi-static part), already in roll, not cross-level
        for d in ti.static(range(3)):
            for ch in ti.static(range(4)):
                R[ch, d] += ext[i, n, w, d, ch]
    return R


@ti.func
def _rail_under_wheel(irr: ti.template(), p, irr_x0, irr_dx, first: ti.template(), rail: ti.template(), i, n, w, x,
                      V, ext: ti.template(), RM: ti.template()):
    """u, u', u'' of the rail under wheelset w at x (vertical models): irregularity plus the
    bridge's part from :func:`rail_motion` (zero outside the wheelset's window)."""
    u = _profile(irr, p, 0, irr_x0, irr_dx, x, 0)
    ud = V * _profile(irr, p, 0, irr_x0, irr_dx, x, 1)
    udd = V * V * _profile(irr, p, 0, irr_x0, irr_dx, x, 2)
    k = n - first[i, w]
    if k >= 0 and k < rail.shape[2]:
        u += rail[i, w, k, 0]
        ud += rail[i, w, k, 1]
        udd += rail[i, w, k, 2]
    if ti.static(RM):
        u += ext[i, n, w, 0, 0]
        ud += ext[i, n, w, 1, 0]
        udd += ext[i, n, w, 2, 0]
    return ti.Vector([u, ud, udd])


@ti.kernel
def _vehicle_pass(
    active: nd, speed: nd, n_steps: nd, profile_of: nd, group_of: nd,
    irr: nd, irr_x0: ti.f64, irr_dx: ti.f64, first: nd, rail: nd,
    car_op: nd, car_wheel0: nd, wheel_offset: nd, nwheel: nd,
    A: nd, AM: nd, AC: nd, Minv: nd,
    Kp: nd, Cp: nd, Mp: nd, Dk: nd, Dc: nd, Ek: nd, Ec: nd, Ea: nd,
    static_load: nd, body_acc: nd,
    x_front0: ti.f64, dt: ti.f64,
    force: nd, body_hist_slot: nd, body_hist: nd, body_max: nd,
    ext_rail: nd, car_force: nd, Fa: nd, Fy: nd, start: nd, saved: nd, mode: ti.i32,
    NF: ti.template(), NU: ti.template(), RM: ti.template(), CF: ti.template(),
):
    n_inst = active.shape[0]
    n_cars = car_op.shape[1]
    # Newmark average acceleration: gamma = 1/2, beta = 1/4
    a0 = 4.0 / (dt * dt)
    a1 = 2.0 / dt
    a2 = 4.0 / dt
    for i, c in ti.ndrange(n_inst, n_cars):
        if active[i] != 0:
            t = car_op[group_of[i], c]
            nu = nwheel[t]
            V = speed[i]
            p = profile_of[i]
            hs = body_hist_slot[c]
            w0 = car_wheel0[c]
            # x_{n+1} = A f + AM (a0 x + a2 x' + x'') + AC (a1 x + x'), f = Kp u + Cp u' + Mp u'',
            # regrouped once per car into operators on x, x', x'' and the rail motion
            Am = ti.Matrix([[A[t, a, b] for b in range(NF)] for a in range(NF)])
            AMm = ti.Matrix([[AM[t, a, b] for b in range(NF)] for a in range(NF)])
            ACm = ti.Matrix([[AC[t, a, b] for b in range(NF)] for a in range(NF)])
            Kpm = ti.Matrix([[Kp[t, a, j] for j in range(NU)] for a in range(NF)])
            Cpm = ti.Matrix([[Cp[t, a, j] for j in range(NU)] for a in range(NF)])
            Mpm = ti.Matrix([[Mp[t, a, j] for j in range(NU)] for a in range(NF)])
            Gx = a0 * AMm + a1 * ACm
            Gv = a2 * AMm + ACm
            Hu = Am @ Kpm
            Hv = Am @ Cpm
            Ha = Am @ Mpm
            Dkm = ti.Matrix([[Dk[t, j, a] for a in range(NF)] for j in range(NU)])
            Dcm = ti.Matrix([[Dc[t, j, a] for a in range(NF)] for j in range(NU)])
            Ekm = ti.Matrix([[Ek[t, j, b] for b in range(NU)] for j in range(NU)])
            Ecm = ti.Matrix([[Ec[t, j, b] for b in range(NU)] for j in range(NU)])
            Eam = ti.Matrix([[Ea[t, j, b] for b in range(NU)] for j in range(NU)])
            P0 = ti.Vector([static_load[t, j] for j in range(NU)])
            # the vertical models' rows only (packing sends a car with lateral rows or a nonzero
            # Da to the memory kernel; the lateral entries of body_max / body_hist stay zero)
            Bm = ti.Matrix([[body_acc[t, k, a] for a in range(NF)] for k in range(3)])
            x = ti.Vector([0.0 for _ in range(NF)])
            v = ti.Vector([0.0 for _ in range(NF)])
            acc = ti.Vector([0.0 for _ in range(NF)])
            peak = ti.Vector([0.0 for _ in range(3)])
            n0 = 0
            if mode == 2:  # resume where the car reaches the bridge (vehicle_pass: ``resume``)
                n0 = start[i, c]
                for a in ti.static(range(NF)):
                    x[a] = saved[i, c, a]
                    v[a] = saved[i, c, NF + a]
                    acc[a] = saved[i, c, 2 * NF + a]
                for k in ti.static(range(3)):
                    peak[k] = saved[i, c, 3 * NF + k]
            for n in range(n0, n_steps[i]):
                if mode == 1 and n == start[i, c]:
                    for a in ti.static(range(NF)):
                        saved[i, c, a] = x[a]
                        saved[i, c, NF + a] = v[a]
                        saved[i, c, 2 * NF + a] = acc[a]
                    for k in ti.static(range(3)):
                        saved[i, c, 3 * NF + k] = peak[k]
                U = ti.Vector([0.0 for _ in range(NU)])
                Ud = ti.Vector([0.0 for _ in range(NU)])
                Udd = ti.Vector([0.0 for _ in range(NU)])
                for j in ti.static(range(NU)):
                    if j < nu:
                        xw = x_front0 + V * n * dt - wheel_offset[w0 + j]
                        r = _rail_under_wheel(irr, p, irr_x0, irr_dx, first, rail, i, n, w0 + j, xw, V, ext_rail, RM)
                        U[j] = r[0]
                        Ud[j] = r[1]
                        Udd[j] = r[2]
                if n == 0:
                    # at rest (x = x' = 0): initial accelerations from the equations of motion
                    f = Kpm @ U + Cpm @ Ud + Mpm @ Udd
                    Minvm = ti.Matrix([[Minv[t, a, b] for b in range(NF)] for a in range(NF)])
                    acc = Minvm @ f
                    if ti.static(CF):
                        for a in ti.static(range(NF)):
                            for k in ti.static(range(3)):
                                acc[a] += Fy[t, a, k] * car_force[i, n, c, k]
                else:
                    xn = Gx @ x + Gv @ v + AMm @ acc + Hu @ U + Hv @ Ud + Ha @ Udd
                    if ti.static(CF):
                        for a in ti.static(range(NF)):
                            for k in ti.static(range(3)):
                                xn[a] += Fa[t, a, k] * car_force[i, n, c, k]
                    an = a0 * (xn - x) - a2 * v - acc
                    v = v + 0.5 * dt * (acc + an)
                    x = xn
                    acc = an
                F = P0 + Dkm @ x + Dcm @ v + Ekm @ U + Ecm @ Ud + Eam @ Udd
                for j in ti.static(range(NU)):
                    if j < nu:
                        force[i, n, w0 + j] = F[j]
                body = Bm @ acc
                peak = ti.max(peak, ti.abs(body))
                if hs >= 0:
                    for k in ti.static(range(3)):
                        body_hist[i, hs, n, k] = body[k]
            for k in ti.static(range(3)):
                body_max[i, c, k] = peak[k]


def mode_table(seg_mode, seg_coef, n_modes: int) -> np.ndarray:
    """The rail table by mode, ``coef[s, comp, j, m]`` (n_seg, n_comp, 4, n_modes): segment
    s's cubic of mode m, zero where the mode does not reach the segment (from the packed
    table's active modes ``seg_mode`` and their cubics ``seg_coef``, numpy arrays or
    ndarrays). On the case study the piers put every mode on every segment, so nothing is
    padded; the kernels then index the modal histories directly instead of gathering, with
    the modes last (contiguous) as in the modal histories."""
    seg_mode, seg_coef = (a.to_numpy() if hasattr(a, "to_numpy") else np.asarray(a) for a in (seg_mode, seg_coef))
    out = np.zeros((seg_coef.shape[0], n_modes) + seg_coef.shape[2:], dtype=seg_coef.dtype)
    s, k = np.nonzero(seg_mode >= 0)
    out[s, seg_mode[s, k]] = seg_coef[s, k]
    return np.ascontiguousarray(np.moveaxis(out, 1, -1))


#: the modal loads' block of modes summed in a thread's own registers (:func:`_modal_load`):
#: the mode count rounded up to a multiple of this, up to MODE_BLOCK_MAX modes a block
MODE_BLOCK_STEP = 16
MODE_BLOCK_MAX = 128


def mode_block(n_modes: int) -> int:
    """The compile-time size of :func:`_modal_load`'s block of modes for ``n_modes``: one block
    where the modes fit in MODE_BLOCK_MAX, rounded up so that few sizes compile."""
    return min(-(-max(n_modes, 1) // MODE_BLOCK_STEP) * MODE_BLOCK_STEP, MODE_BLOCK_MAX)


def modal_load(active, speed, n_steps, seg_x0, seg_x1, seg_mode, seg_coef, wheel_offset, x_front0, dt, force, load,
               rail_inputs, coef=None, n_vertical=0):  # fmt: skip
    """Generalised modal forces F[i, n, m] = Σ_w Σ_r φ_{m,r}(x_w) N_{w,r} (virtual work) into
    ``load``: :func:`_modal_load` on the rail table by mode ``coef`` (:func:`mode_table`, built
    from ``seg_mode`` and ``seg_coef`` where the caller passes none; ``n_vertical`` its leading
    modes that move the rail in z alone, :attr:`.packing.PackedBridge.n_vertical`, of the table
    the caller passes: 0 takes every component of every mode)."""
    if coef is None:
        coef = mode_table(seg_mode, seg_coef, load.shape[2])
    _modal_load(active, speed, n_steps, seg_x0, seg_x1, coef, wheel_offset, x_front0, dt, force, load, int(rail_inputs),
                int(n_vertical), mode_block(int(load.shape[2])))


@ti.kernel
def _modal_load(
    active: nd, speed: nd, n_steps: nd, seg_x0: nd, seg_x1: nd, coef: nd, wheel_offset: nd, x_front0: ti.f64, dt: ti.f64,
    force: nd, load: nd, NC: ti.template(), n_vertical: ti.i32, MB: ti.template(),
):
    """Generalised modal forces F[i, n, m] = Σ_w Σ_r φ_{m,r}(x_w) N_{w,r} (virtual work): the
    transpose of the rail interpolation of :func:`rail_motion`.

    The shapes are cubics in the local x of a segment, so the loads of the wheelsets on one
    segment are first summed onto the cubic's coefficients, G[comp, j] = Σ_w Σ_r N_{w,r} ∂^o
    (x_l^j) (z taking the vertical load; in 3D the deck's rx the roll moment, y the lateral load,
    and y's slope, o = 1, the yaw moment), and then each mode takes Σ c_{comp,j,m} G[comp, j]
    once a segment, not once a wheelset (the wheelsets are in order along the train: those
    on one segment come one after another).

    Each thread sums a block of MB modes (:func:`mode_block`; one block on the case study) in
    its own local array and writes the step's loads once: summed in place in ``load`` the
    loop over the modes did not vectorise (the compiler cannot tell the table and the loads
    apart), about 4 times slower. The first ``n_vertical`` modes take their z cubic alone
    (their y and rx columns are zero, :func:`_rail_cubics`)."""
    n_inst = active.shape[0]
    n_max = load.shape[1]
    n_modes = load.shape[2]
    n_wheels = wheel_offset.shape[0]
    n_blocks = (n_modes + MB - 1) // MB
    NCOMP = ti.static(1 if NC == 1 else 3)
    for i, n, b in ti.ndrange(n_inst, n_max, n_blocks):
        if active[i] != 0 and n < n_steps[i]:
            base = b * MB
            top = ti.min(base + MB, n_modes)
            mid = ti.min(ti.max(n_vertical, base), top)  # [base, mid): z alone
            acc = ti.Vector([0.0 for _ in range(MB)])
            V = speed[i]
            s_cur = -1
            hint = -1  # the last segment a wheelset was on
            G = ti.Matrix([[0.0, 0.0, 0.0, 0.0] for _ in range(NCOMP)])
            for w in range(n_wheels + 1):  # the last turn (no wheelset) closes the last segment
                s = -1
                xl = 0.0
                if w < n_wheels:
                    x = x_front0 + V * n * dt - wheel_offset[w]
                    s = _segment_from(seg_x0, seg_x1, x, hint)
                    if s >= 0:
                        xl = x - seg_x0[s]
                        hint = s
                if s != s_cur:
                    if s_cur >= 0:
                        for m in range(base, mid):
                            acc[m - base] += (coef[s_cur, 0, 0, m] * G[0, 0] + coef[s_cur, 0, 1, m] * G[0, 1]) + (
                                coef[s_cur, 0, 2, m] * G[0, 2] + coef[s_cur, 0, 3, m] * G[0, 3])
                        for m in range(mid, top):
                            f = acc[m - base]
                            for comp in ti.static(range(NCOMP)):
                                f += (coef[s_cur, comp, 0, m] * G[comp, 0] + coef[s_cur, comp, 1, m] * G[comp, 1]) + (
                                    coef[s_cur, comp, 2, m] * G[comp, 2] + coef[s_cur, comp, 3, m] * G[comp, 3])
                            acc[m - base] = f
                    G = ti.Matrix([[0.0, 0.0, 0.0, 0.0] for _ in range(NCOMP)])
                    s_cur = s
                if s >= 0:
                    pw = ti.Vector([1.0, xl, xl * xl, xl * xl * xl])
                    for j in ti.static(range(4)):
                        G[0, j] += force[i, n, w * NC] * pw[j]
                    if ti.static(NC == 4):
                        dpw = ti.Vector([0.0, 1.0, 2.0 * xl, 3.0 * xl * xl])
                        for j in ti.static(range(4)):
                            G[2, j] += force[i, n, w * 4 + 1] * pw[j]
                            G[1, j] += force[i, n, w * 4 + 2] * pw[j] + force[i, n, w * 4 + 3] * dpw[j]
            for m in range(base, top):
                load[i, n, m] = acc[m - base]


#: modes stepped together by one thread of :func:`modal_integrate` and :func:`impedance_update`:
#: their recurrences are serial in time, one mode a thread waits on each step's latency
MODE_LANES = 8


@ti.func
def _integrate_modes(rec: ti.template(), two_zeta_omega: ti.template(), omega2: ti.template(), load: ti.template(),
                     q: ti.template(), qd: ti.template(), qdd: ti.template(), i, base, n_steps_i, L: ti.template()):
    """Modes base .. base + L − 1 of instance i over its steps (:func:`modal_integrate`)."""
    R = ti.Matrix([[rec[base + lane, k] for k in range(8)] for lane in range(L)])
    c2 = ti.Vector([two_zeta_omega[base + lane] for lane in range(L)])
    k2 = ti.Vector([omega2[base + lane] for lane in range(L)])
    qm = ti.Vector([0.0 for _ in range(L)])
    vm = ti.Vector([0.0 for _ in range(L)])
    f0 = ti.Vector([load[i, 0, base + lane] for lane in range(L)])
    for lane in ti.static(range(L)):
        q[i, 0, base + lane] = 0.0
        qd[i, 0, base + lane] = 0.0
        qdd[i, 0, base + lane] = f0[lane]
    for n in range(1, n_steps_i):
        f1 = ti.Vector([load[i, n, base + lane] for lane in range(L)])
        for lane in ti.static(range(L)):
            qn = R[lane, 0] * qm[lane] + R[lane, 1] * vm[lane] + R[lane, 2] * f0[lane] + R[lane, 3] * f1[lane]
            vn = R[lane, 4] * qm[lane] + R[lane, 5] * vm[lane] + R[lane, 6] * f0[lane] + R[lane, 7] * f1[lane]
            q[i, n, base + lane] = qn
            qd[i, n, base + lane] = vn
            qdd[i, n, base + lane] = f1[lane] - c2[lane] * vn - k2[lane] * qn
            qm[lane] = qn
            vm[lane] = vn
        f0 = f1


@ti.kernel
def modal_integrate(
    active: nd, n_steps: nd, rec: nd, two_zeta_omega: nd, omega2: nd,
    load: nd, q: nd, qd: nd, qdd: nd,
):
    """Exact recurrence for a mass-normalised SDOF under piecewise-linear load.

    ``rec[m, 0..7]`` = A, B, C, D, A', B', C', D' (Chopra, *Dynamics of Structures*, Table
    5.2.1): q_{n+1} = A q + B q' + C F_n + D F_{n+1}; q'_{n+1} = A' q + B' q' + C' F_n + D' F_{n+1}.
    A thread steps MODE_LANES neighbouring modes together (the rest one by one): their
    recurrences are independent, so the processor overlaps them, and they read and write
    neighbouring numbers of each step (about twice the rate of a mode a thread).
    """
    n_inst = active.shape[0]
    n_modes = q.shape[2]
    for i, b in ti.ndrange(n_inst, (n_modes + MODE_LANES - 1) // MODE_LANES):
        if active[i] != 0:
            base = b * MODE_LANES
            if base + MODE_LANES <= n_modes:
                _integrate_modes(rec, two_zeta_omega, omega2, load, q, qd, qdd, i, base, n_steps[i], MODE_LANES)
            else:
                for m in range(base, n_modes):
                    _integrate_modes(rec, two_zeta_omega, omega2, load, q, qd, qdd, i, m, n_steps[i], 1)


@ti.func
def _wheel_pq(force: ti.template(), flange: ti.template(), i, n, w, semi_span: ti.template(), NC: ti.template(),
              FL: ti.template()):
    """(P_L, P_R, Q_L, Q_R) of wheelset w from its rail loads (:func:`tbi_taichi.contact.wheel_forces`);
    with ``FL`` the flange force F goes all to the flanging wheel, the creep part H + F halves."""
    g0 = force[i, n, w * NC]
    pl = 0.5 * g0
    pr = 0.5 * g0
    qw = 0.0
    if ti.static(NC == 4):
        mr = 0.5 * force[i, n, w * 4 + 1] / semi_span[w]
        pl -= mr
        pr += mr
        qw = 0.5 * force[i, n, w * 4 + 2]
    ql = qw
    qr = qw
    if ti.static(FL):
        F = flange[i, n, w]
        creep = 0.5 * (force[i, n, w * 4 + 2] + F)
        ql = creep - ti.max(F, 0.0)
        qr = creep - ti.min(F, 0.0)
    return ti.Vector([pl, pr, ql, qr])


@ti.kernel
def wheel_summary(n_steps: nd, force: nd, flange: nd, static_wheel: nd, semi_span: nd, out: nd, NC: ti.template(),
                  FL: ti.template()):
    """Per instance, over all wheels: max P, min P, max unloading rate (P̄ − P)/P̄, max |Q|,
    max |Q|/P (inf where a wheel lifts, P ≤ 0, under a lateral force), max |H| of a wheelset.

    One thread per (instance, wheelset), neighbouring lanes reading neighbouring wheelsets of
    one step, its extremes merged atomically."""
    n_inst = force.shape[0]
    n_wheels = static_wheel.shape[0]
    for i in range(n_inst):
        out[i, 0] = -1e300
        out[i, 1] = 1e300
        out[i, 2] = -1e300
        out[i, 3] = 0.0
        out[i, 4] = 0.0
        out[i, 5] = 0.0
    for i, w in ti.ndrange(n_inst, n_wheels):
        pmax = -1e300
        pmin = 1e300
        umax = -1e300
        qmax = 0.0
        qp = 0.0
        hmax = 0.0
        for n in range(n_steps[i]):
            f = _wheel_pq(force, flange, i, n, w, semi_span, NC, FL)
            for side in ti.static(range(2)):
                P = f[side]
                Q = ti.abs(f[2 + side])
                pmax = ti.max(pmax, P)
                pmin = ti.min(pmin, P)
                umax = ti.max(umax, (static_wheel[w, side] - P) / static_wheel[w, side])
                qmax = ti.max(qmax, Q)
                if P > 0.0:
                    qp = ti.max(qp, Q / P)
                elif Q > 0.0:
                    qp = ti.math.inf
            hmax = ti.max(hmax, ti.abs(f[2] + f[3]))
        ti.atomic_max(out[i, 0], pmax)
        ti.atomic_min(out[i, 1], pmin)
        ti.atomic_max(out[i, 2], umax)
        ti.atomic_max(out[i, 3], qmax)
        ti.atomic_max(out[i, 4], qp)
        ti.atomic_max(out[i, 5], hmax)


@ti.kernel
def wheel_passage_summary(n_steps: nd, force: nd, flange: nd, semi_span: nd, window: nd, out: nd,
                          NC: ti.template(), FL: ti.template()):
    """Per instance and wheelset, over the steps ``window[i, w, 0]`` to ``window[i, w, 1]``
    (inclusive; its passage over the bridge, :func:`tbi_taichi.results.wheelset_passage`):
    ``out[i, w]`` = max P left, right; min P left, right; max |Q| left, right; max |Q|/P left,
    right (inf where a wheel lifts under a lateral force); max |Q_L + Q_R|. The windowed
    maxima of the wheel-force histories without the histories (the whole train's are large).
    One thread per (instance, wheelset)."""
    n_inst = force.shape[0]
    n_wheels = out.shape[1]
    for i, w in ti.ndrange(n_inst, n_wheels):
        r = ti.Vector([-1e300, -1e300, 1e300, 1e300, 0.0, 0.0, 0.0, 0.0, 0.0])
        for n in range(ti.max(window[i, w, 0], 0), ti.min(window[i, w, 1] + 1, n_steps[i])):
            f = _wheel_pq(force, flange, i, n, w, semi_span, NC, FL)
            for side in ti.static(range(2)):
                P = f[side]
                Q = ti.abs(f[2 + side])
                r[side] = ti.max(r[side], P)
                r[2 + side] = ti.min(r[2 + side], P)
                r[4 + side] = ti.max(r[4 + side], Q)
                if P > 0.0:
                    r[6 + side] = ti.max(r[6 + side], Q / P)
                elif Q > 0.0:
                    r[6 + side] = ti.math.inf
            r[8] = ti.max(r[8], ti.abs(f[2] + f[3]))
        for k in ti.static(range(9)):
            out[i, w, k] = r[k]


@ti.kernel
def wheel_loss_time(n_steps: nd, force: nd, flange: nd, semi_span: nd, dt: ti.f64, out: nd, NC: ti.template(),
                    FL: ti.template()):
    """out[i, w, side, 0|1|2] = the time [s] the vertical force P of a wheel is negative (a
    tensile force of the linearised contact: :mod:`tbi_taichi.vehicle.track`), its smallest and
    its largest P [N]. One thread per (instance, wheelset)."""
    n_inst = force.shape[0]
    n_wheels = out.shape[1]
    for i, w in ti.ndrange(n_inst, n_wheels):
        for side in ti.static(range(2)):
            out[i, w, side, 0] = 0.0
            out[i, w, side, 1] = 1e300
            out[i, w, side, 2] = -1e300
        for n in range(n_steps[i]):
            f = _wheel_pq(force, flange, i, n, w, semi_span, NC, FL)
            for side in ti.static(range(2)):
                if f[side] < 0.0:
                    out[i, w, side, 0] += dt
                out[i, w, side, 1] = ti.min(out[i, w, side, 1], f[side])
                out[i, w, side, 2] = ti.max(out[i, w, side, 2], f[side])


@ti.kernel
def wheel_history(n_steps: nd, force: nd, flange: nd, semi_span: nd, wheelsets: nd, out: nd, NC: ti.template(),
                  FL: ti.template()):
    """out[i, n, k, 0|1, side] = P | Q of the left/right wheel of wheelset ``wheelsets[k]``."""
    n_inst = force.shape[0]
    n_max = force.shape[1]
    n_cols = wheelsets.shape[0]
    for i, n in ti.ndrange(n_inst, n_max):
        if n < n_steps[i]:
            for k in range(n_cols):
                f = _wheel_pq(force, flange, i, n, wheelsets[k], semi_span, NC, FL)
                for side in ti.static(range(2)):
                    out[i, n, k, 0, side] = f[side]
                    out[i, n, k, 1, side] = f[2 + side]


@ti.func
def _sparse_dot(ptr: ti.template(), col: ti.template(), val: ti.template(), t, r, s: ti.template()):
    """Row r of car type t's row-compressed operator (:func:`.packing.sparse_rows`) times the
    local vector s."""
    acc = 0.0
    for k in range(ptr[t, r], ptr[t, r + 1]):
        acc += val[t, k] * s[col[t, k]]
    return acc


@ti.kernel
def _vehicle_pass_local(
    active: nd, speed: nd, n_steps: nd, profile_of: nd, group_of: nd,
    irr: nd, irr_x0: ti.f64, irr_dx: ti.f64, first: nd, rail: nd,
    car_op: nd, car_wheel0: nd, wheel_offset: nd, nwheel: nd,
    R_ptr: nd, R_col: nd, R_val: nd, A_perm: nd, A_b0: nd, A_b1: nd, Z_ptr: nd, Z_col: nd, Z_val: nd,
    B_ptr: nd, B_col: nd, B_val: nd, Y: nd, static_load: nd, roll_scale: nd,
    x_front0: ti.f64, dt: ti.f64,
    force: nd, body_hist_slot: nd, body_hist: nd, body_max: nd,
    A: nd, flange_par: nd, flange_dof: nd, flange_hist: nd,
    ext_rail: nd, car_force: nd, Fa_ptr: nd, Fa_col: nd, Fa_val: nd, Fy: nd, start: nd, saved: nd, mode: ti.i32,
    NF: ti.template(), NU: ti.template(), N0: ti.template(), RP: ti.template(), ZP: ti.template(),
    NC: ti.template(), NW: ti.template(),
    FL: ti.template(), RM: ti.template(), CF: ti.template(),
):
    """The vehicle pass on the stacked state s = [x, x', x'', u, u', u'', w, z] held by each
    thread (registers or the thread's own stack; on a GPU its local memory, interleaved across
    lanes by the compiler), with the row-compressed operators R, Z and the car-body rows, so
    that the arithmetic skips the structural zeros.

    The step is Newmark's in effective-load form: w = a0 x + a2 x' + x'' and z = a1 x + x'
    (s's last 2 NF entries), the load r = R s = M w + C z + Kp u + Cp u' + Mp u'' (rows in
    ``A_perm``'s order) and x_{n+1} = A r by A's two diagonal blocks (``A_b0``, N0 DOF, and
    ``A_b1``, :func:`.packing.decoupled_blocks`). On the 3D car that is 160 + 325
    multiply-adds for the 1363 of the stacked W = A R. R and Z are unrolled at compile time
    on the pattern that the car types share (``RP``, ``ZP``: :func:`.packing.row_pattern`; one
    compile per pattern), and so are A's blocks: no column index is read, s is addressed at
    constant offsets. Measured on the case study: the pass 0.52 of W's time (docs/performance.md).

    Flange forces (``FL``): from the Newmark predictor of d = y − u_y out of the state and rail
    input of step n−1, still in s when step n begins (zero at n = 0), added to step n through
    the columns of A = (K + 2/dt C + 4/dt² M)⁻¹ at the wheelsets' y DOF."""
    n_inst = active.shape[0]
    n_cars = car_op.shape[1]
    a0 = 4.0 / (dt * dt)
    a1 = 2.0 / dt
    a2 = 4.0 / dt
    for i, c in ti.ndrange(n_inst, n_cars):
        if active[i] != 0:
            t = car_op[group_of[i], c]
            nw = nwheel[t]
            V = speed[i]
            p = profile_of[i]
            hs = body_hist_slot[c]
            w0 = car_wheel0[c]
            rs = roll_scale[t]
            s = ti.Vector([0.0 for _ in range(5 * NF + 3 * NU)])
            xnew = ti.Vector([0.0 for _ in range(NF)])
            rhs = ti.Vector([0.0 for _ in range(NF)])
            peak = ti.Vector([0.0 for _ in range(6)])
            NS = ti.static(3 * NF + 3 * NU)  # x, x', x'' and the last step's u, u', u'' (the flange's predictor)
            n0 = 0
            if mode == 2:  # resume where the car reaches the bridge (vehicle_pass: ``resume``)
                n0 = start[i, c]
                for a in ti.static(range(NS)):
                    s[a] = saved[i, c, a]
                for k in ti.static(range(6)):
                    peak[k] = saved[i, c, NS + k]
            for n in range(n0, n_steps[i]):
                if mode == 1 and n == start[i, c]:
                    for a in ti.static(range(NS)):
                        saved[i, c, a] = s[a]
                    for k in ti.static(range(6)):
                        saved[i, c, NS + k] = peak[k]
                fl = ti.Vector([0.0 for _ in range(NW)])
                if ti.static(FL):
                    kf = flange_par[t, 0]
                    if kf > 0.0:
                        gap = flange_par[t, 1]
                        for j in ti.static(range(NW)):
                            if j < nw:
                                yd = flange_dof[t, j]
                                ur = 3 * NF + j * 4 + 2
                                d = (s[yd] - s[ur]) + dt * (s[NF + yd] - s[ur + NU])
                                d += 0.25 * dt * dt * (s[2 * NF + yd] - s[ur + 2 * NU])
                                if d > gap:
                                    fl[j] = -kf * (d - gap)
                                elif d < -gap:
                                    fl[j] = -kf * (d + gap)
                for j in ti.static(range(NW)):
                    if j < nw:
                        xw = x_front0 + V * n * dt - wheel_offset[w0 + j]
                        if ti.static(NC == 4):
                            R = _rail_3d(irr, p, rs, irr_x0, irr_dx, first, rail, i, n, w0 + j, xw, V, ext_rail, RM)
                            for ch in ti.static(range(4)):
                                for d in ti.static(range(3)):
                                    s[3 * NF + d * NU + j * 4 + ch] = R[ch, d]
                        else:
                            r = _rail_under_wheel(irr, p, irr_x0, irr_dx, first, rail, i, n, w0 + j, xw, V, ext_rail,
                                                  RM)
                            for d in ti.static(range(3)):
                                s[3 * NF + d * NU + j] = r[d]
                fb = ti.Vector([0.0, 0.0, 0.0])
                if ti.static(CF):
                    for k in ti.static(range(3)):
                        fb[k] = car_force[i, n, c, k]
                if n == 0:
                    # at rest (x = x' = 0): initial accelerations from the equations of motion
                    for a in range(NF):
                        acc = 0.0
                        for k in range(3 * NU):
                            acc += Y[t, a, k] * s[3 * NF + k]
                        if ti.static(CF):
                            for k in ti.static(range(3)):
                                acc += Fy[t, a, k] * fb[k]
                        s[2 * NF + a] = acc
                else:
                    for a in ti.static(range(NF)):
                        s[3 * NF + 3 * NU + a] = a0 * s[a] + a2 * s[NF + a] + s[2 * NF + a]
                        s[4 * NF + 3 * NU + a] = a1 * s[a] + s[NF + a]
                    for a in ti.static(range(NF)):
                        acc = 0.0
                        for j in ti.static(range(len(RP[a][1]))):
                            acc += R_val[t, ti.static(RP[a][0] + j)] * s[ti.static(RP[a][1][j])]
                        rhs[a] = acc
                    for a in ti.static(range(N0)):
                        xn = 0.0
                        for b in ti.static(range(N0)):
                            xn += A_b0[t, a, b] * rhs[b]
                        xnew[A_perm[t, a]] = xn
                    for a in ti.static(range(NF - N0)):
                        xn = 0.0
                        for b in ti.static(range(NF - N0)):
                            xn += A_b1[t, a, b] * rhs[N0 + b]
                        xnew[A_perm[t, N0 + a]] = xn
                    for a in range(NF):
                        xn = xnew[a]
                        if ti.static(CF):
                            xn += _sparse_dot(Fa_ptr, Fa_col, Fa_val, t, a, fb)
                        if ti.static(FL):
                            for j in ti.static(range(NW)):
                                if j < nw:
                                    xn += A[t, a, flange_dof[t, j]] * fl[j]
                        xnew[a] = xn
                    for a in ti.static(range(NF)):
                        xo = s[a]
                        vo = s[NF + a]
                        ao = s[2 * NF + a]
                        an = a0 * (xnew[a] - xo) - a2 * vo - ao
                        s[a] = xnew[a]
                        s[NF + a] = vo + 0.5 * dt * (ao + an)
                        s[2 * NF + a] = an
                for r in ti.static(range(NU)):
                    if r < nw * NC:
                        acc = static_load[t, r]
                        for j in ti.static(range(len(ZP[r][1]))):
                            acc += Z_val[t, ti.static(ZP[r][0] + j)] * s[ti.static(ZP[r][1][j])]
                        force[i, n, w0 * NC + r] = acc
                if ti.static(FL):
                    # the rails take -F laterally and its roll moment -r0 F at rail level
                    r0 = flange_par[t, 2]
                    for j in ti.static(range(NW)):
                        if j < nw:
                            # not += (atomic): the channels are this thread's
                            force[i, n, (w0 + j) * NC + 1] = force[i, n, (w0 + j) * NC + 1] - r0 * fl[j]
                            force[i, n, (w0 + j) * NC + 2] = force[i, n, (w0 + j) * NC + 2] - fl[j]
                            flange_hist[i, n, w0 + j] = fl[j]
                for k in ti.static(range(6)):
                    # the car-body rows act on x'' (columns 2 nf … 3 nf − 1 of s)
                    b = 0.0
                    for kk in range(B_ptr[t, k], B_ptr[t, k + 1]):
                        b += B_val[t, kk] * s[2 * NF + B_col[t, kk]]
                    peak[k] = ti.max(peak[k], ti.abs(b))
                    if hs >= 0:
                        body_hist[i, hs, n, k] = b
            for k in ti.static(range(6)):
                body_max[i, c, k] = peak[k]


@ti.kernel
def force_change(active: nd, n_steps: nd, force: nd, force_prev: nd, static_load: nd, channel_group: nd,
                 sums: nd, partial: nd, BLOCK: ti.template()):
    """Per instance and channel group g (``channel_group[w]``: vertical forces, lateral forces,
    moments), over the crossing: ``sums[i, g, 0]`` = Σ (F_k − F_{k−1})² and ``sums[i, g, 1]`` =
    Σ (F_k − F̄)² (F̄ the channel's static load); then F_{k−1} ← F_k.

    One thread per (instance, block of ``BLOCK`` steps), each reading whole rows of channels
    (contiguous) into its block's partial sums (``partial[i, block, g, 0|1]``); then one
    thread per (instance, group) adds the blocks in their order. Not atomically: atomic adds
    sum the blocks in whatever order the threads finish, so the residual (and, at the
    tolerance, the iteration count) would change in the last bits from run to run and with
    the other instances of the batch. The caller compares each group's change with its own
    dynamic part: the static load, which dominates a norm over everything, says nothing
    about whether the dynamic loads have settled. The blocks are those of ``partial``, not
    of the time axis of ``force`` (which may be longer: :class:`.interhistory.ArrayPool`): under
    fast math the sum over the blocks is regrouped with their count."""
    n_inst = active.shape[0]
    n_ch = force.shape[2]
    n_blocks = partial.shape[1]
    for i, nb in ti.ndrange(n_inst, n_blocks):
        if active[i] != 0:
            part = ti.Matrix([[0.0, 0.0] for _ in range(3)])
            for n in range(nb * BLOCK, ti.min((nb + 1) * BLOCK, n_steps[i])):
                for w in range(n_ch):
                    d = force[i, n, w] - force_prev[i, n, w]
                    e = force[i, n, w] - static_load[w]
                    g = channel_group[w]
                    part[g, 0] += d * d
                    part[g, 1] += e * e
                    force_prev[i, n, w] = force[i, n, w]
            for g in ti.static(range(3)):
                partial[i, nb, g, 0] = part[g, 0]
                partial[i, nb, g, 1] = part[g, 1]
    for i, g in ti.ndrange(n_inst, 3):
        if active[i] != 0:
            s0 = 0.0
            s1 = 0.0
            for nb in range(n_blocks):
                s0 += partial[i, nb, g, 0]
                s1 += partial[i, nb, g, 1]
            sums[i, g, 0] = s0
            sums[i, g, 1] = s1


@ti.kernel
def deck_change(active: nd, n_steps: nd, q: nd, qdd: nd, shapes: nd, disp: nd, acc: nd, change: nd, peak: nd):
    """Deck displacement and acceleration at the output points from this iteration's modal
    histories, against the previous iteration's still in ``disp``/``acc`` (overwritten):
    ``change[i, p, d, 0|1]`` = max_n |Δu|, |Δa|; ``peak[i, p, d, 0|1]`` = max_n |u|, |a|.

    One thread per (instance, point, direction); the modal sums are n_modes long, this pass a
    few per cent of an iteration."""
    n_inst = q.shape[0]
    n_modes = q.shape[2]
    n_points = shapes.shape[0]
    for i, p, d in ti.ndrange(n_inst, n_points, 2):
        if active[i] != 0:
            cu = 0.0
            ca = 0.0
            pu = 0.0
            pa = 0.0
            for n in range(n_steps[i]):
                u = 0.0
                a = 0.0
                for m in range(n_modes):
                    u += shapes[p, d, m] * q[i, n, m]
                    a += shapes[p, d, m] * qdd[i, n, m]
                cu = ti.max(cu, ti.abs(u - disp[i, n, p, d]))
                ca = ti.max(ca, ti.abs(a - acc[i, n, p, d]))
                pu = ti.max(pu, ti.abs(u))
                pa = ti.max(pa, ti.abs(a))
                disp[i, n, p, d] = u
                acc[i, n, p, d] = a
            change[i, p, d, 0] = cu
            change[i, p, d, 1] = ca
            peak[i, p, d, 0] = pu
            peak[i, p, d, 1] = pa


@ti.kernel
def rail_impedance(
    active: nd, speed: nd, n_steps: nd, group_of: nd,
    seg_x0: nd, seg_x1: nd, seg_mode: nd, seg_coef: nd,
    wheel_offset: nd, x_front0: ti.f64, dt: ti.f64,
    feedthrough: nd, impedance: nd, stride: ti.i32, NC: ti.template(),
):
    """The train's instantaneous feed-through onto each bridge mode, diagonal part:
    ``impedance[i, j, m, 0|1|2]`` = Σ_w Σ_r E_{w,r} φ_{m,r}(x_w)² at step n = j · ``stride``,
    with E the diagonal of the cars' Ek, Ec, Ea (``feedthrough[g, w, r, 0|1|2]`` at speed
    group g): how much stiffness, damping and mass the wheelsets on the rails add to mode m
    (:func:`impedance_update`, which holds each value over ``stride`` steps: an
    approximation of the Jacobian only, it changes the path to the fixed point, not the
    fixed point)."""
    n_inst = active.shape[0]
    n_coarse = impedance.shape[1]
    n_modes = impedance.shape[2]
    n_wheels = wheel_offset.shape[0]
    kmax = seg_mode.shape[1]
    for i, j in ti.ndrange(n_inst, n_coarse):
        n = j * stride
        if active[i] != 0 and n < n_steps[i]:
            for m, e in ti.ndrange(n_modes, 3):
                impedance[i, j, m, e] = 0.0
            V = speed[i]
            g = group_of[i]
            for w in range(n_wheels):
                x = x_front0 + V * n * dt - wheel_offset[w]
                s = _segment(seg_x0, seg_x1, x)
                if s >= 0:
                    xl = x - seg_x0[s]
                    for k in range(kmax):
                        m = seg_mode[s, k]
                        if m >= 0:
                            phi = _channel_shapes(seg_coef, s, k, xl, NC)
                            for e in ti.static(range(3)):
                                v = 0.0
                                for r in ti.static(range(NC)):
                                    v += feedthrough[g, w, r, e] * phi[r] * phi[r]
                                impedance[i, j, m, e] = impedance[i, j, m, e] + v  # not += (atomic)


@ti.func
def _impedance_modes(rec: ti.template(), two_zeta_omega: ti.template(), omega2: ti.template(),
                     impedance: ti.template(), stride, load: ti.template(), load_new: ti.template(), i, base, n_steps_i,
                     L: ti.template()):
    """Modes base .. base + L − 1 of instance i over its steps (:func:`impedance_update`)."""
    R = ti.Matrix([[rec[base + lane, k] for k in range(8)] for lane in range(L)])
    c2 = ti.Vector([two_zeta_omega[base + lane] for lane in range(L)])
    k2 = ti.Vector([omega2[base + lane] for lane in range(L)])
    qm = ti.Vector([0.0 for _ in range(L)])
    vm = ti.Vector([0.0 for _ in range(L)])
    d_prev = ti.Vector([0.0 for _ in range(L)])
    for lane in ti.static(range(L)):
        m = base + lane
        d_prev[lane] = (load_new[i, 0, m] - load[i, 0, m]) / (1.0 - impedance[i, 0, m, 2])
        load[i, 0, m] = load[i, 0, m] + d_prev[lane]  # not += (atomic)
    for n in range(1, n_steps_i):
        j = n // stride
        for lane in ti.static(range(L)):
            m = base + lane
            dk = impedance[i, j, m, 0]
            dc = impedance[i, j, m, 1]
            dm = impedance[i, j, m, 2]
            aq = R[lane, 0] * qm[lane] + R[lane, 1] * vm[lane] + R[lane, 2] * d_prev[lane]
            av = R[lane, 4] * qm[lane] + R[lane, 5] * vm[lane] + R[lane, 6] * d_prev[lane]
            coef = 1.0 - dk * R[lane, 3] - dc * R[lane, 7] - dm * (1.0 - c2[lane] * R[lane, 7] - k2[lane] * R[lane, 3])
            rhs = load_new[i, n, m] - load[i, n, m] + dk * aq + dc * av - dm * (c2[lane] * av + k2[lane] * aq)
            d = rhs / coef
            qm[lane] = aq + R[lane, 3] * d
            vm[lane] = av + R[lane, 7] * d
            d_prev[lane] = d
            load[i, n, m] = load[i, n, m] + d


@ti.kernel
def impedance_update(active: nd, n_steps: nd, rec: nd, two_zeta_omega: nd, omega2: nd, impedance: nd,
                     stride: ti.i32, load: nd, load_new: nd):
    """x ← x + δ for the bridge input x (``load``) from the modal loads g (``load_new``) that
    the vehicle pass gave back, δ the Newton step of the fixed point x = g(x) with the Jacobian
    approximated by the feed-through impedance (:func:`rail_impedance`):
    δ_n − Δk_n q_n(δ) − Δc_n q'_n(δ) − Δm_n q''_n(δ) = g_n − x_n, q(δ) the response of the mode
    to δ by the recurrence of :func:`modal_integrate` from rest, solved step by step (each
    step is one scalar equation). The fixed point, so the converged result, is the plain
    iteration's; the step only removes the part of the error the iteration would otherwise
    carry from one pass to the next (at 2 % damping, 1–3 % of added mass and the creep damping
    of the wheelsets, a contraction of about 0.4 a pass becomes about 0.13). MODE_LANES modes
    a thread, as in :func:`modal_integrate` (each step's division waits on the last)."""
    n_inst = active.shape[0]
    n_modes = load.shape[2]
    for i, b in ti.ndrange(n_inst, (n_modes + MODE_LANES - 1) // MODE_LANES):
        if active[i] != 0:
            base = b * MODE_LANES
            if base + MODE_LANES <= n_modes:
                _impedance_modes(rec, two_zeta_omega, omega2, impedance, stride, load, load_new, i, base, n_steps[i],
                                 MODE_LANES)
            else:
                for m in range(base, n_modes):
                    _impedance_modes(rec, two_zeta_omega, omega2, impedance, stride, load, load_new, i, m, n_steps[i], 1)


@ti.kernel
def relaxed_update(active: nd, n_steps: nd, relaxation: ti.f64, load: nd, load_new: nd):
    """x ← x + ω (g − x): the paper's inter-history update (ω = 1: x ← g)."""
    n_inst = active.shape[0]
    n_max = load.shape[1]
    n_modes = load.shape[2]
    for i, n in ti.ndrange(n_inst, n_max):
        if active[i] != 0 and n < n_steps[i]:
            for m in range(n_modes):
                load[i, n, m] = load[i, n, m] + relaxation * (load_new[i, n, m] - load[i, n, m])  # not += (atomic)


@ti.kernel
def add_history(active: nd, n_steps: nd, target: nd, extra: nd):
    """target[i, n, m] += extra[i, n, m] over each active instance's steps: the external modal
    forces (:attr:`.external.ExternalLoads.modal_force`) onto the modal loads."""
    n_inst = active.shape[0]
    n_max = target.shape[1]
    n_modes = target.shape[2]
    for i, n in ti.ndrange(n_inst, n_max):
        if active[i] != 0 and n < n_steps[i]:
            for m in range(n_modes):
                target[i, n, m] = target[i, n, m] + extra[i, n, m]  # not += (atomic)


@ti.kernel
def deck_add(n_steps: nd, disp: nd, acc: nd, motion: nd, peak: nd):
    """The external deck motion (:attr:`.external.ExternalLoads.deck_motion`, (i, n, p, d,
    disp|acc)) added to the deck histories at the output points, their peaks taken again."""
    n_inst = disp.shape[0]
    n_points = disp.shape[2]
    for i, p, d in ti.ndrange(n_inst, n_points, 2):
        pu = 0.0
        pa = 0.0
        for n in range(n_steps[i]):
            u = disp[i, n, p, d] + motion[i, n, p, d, 0]
            a = acc[i, n, p, d] + motion[i, n, p, d, 1]
            disp[i, n, p, d] = u
            acc[i, n, p, d] = a
            pu = ti.max(pu, ti.abs(u))
            pa = ti.max(pa, ti.abs(a))
        peak[i, p, d, 0] = pu
        peak[i, p, d, 1] = pa


@ti.kernel
def structure_peak(n_steps: nd, q: nd, shapes: nd, motion: nd, out: nd, SH: ti.template(), MO: ti.template()):
    """out[i, e] = max_n |Σ_m shapes[e, m] q[i, n, m] + motion[i, n, e]| (either part may be
    absent: ``SH``, ``MO``)."""
    n_inst = out.shape[0]
    n_extra = out.shape[1]
    n_modes = q.shape[2]
    for i, e in ti.ndrange(n_inst, n_extra):
        pk = 0.0
        for n in range(n_steps[i]):
            u = 0.0
            if ti.static(SH):
                for m in range(n_modes):
                    u += shapes[e, m] * q[i, n, m]
            if ti.static(MO):
                u += motion[i, n, e]
            pk = ti.max(pk, ti.abs(u))
        out[i, e] = pk
