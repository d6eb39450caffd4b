"""The passes of :mod:`.kernels` vectorised in numpy (``backend = "numpy"``).

Same arrays, same algorithm, without Taichi: the loop over time stays in Python and each step is
vectorised over instances and cars (vehicle pass, in the stacked-state form of the memory
kernel for every car size), over instances and wheels (modal load) or over instances and modes
(modal integration).
"""

from __future__ import annotations

import numpy as np

from ..contact import derailment_ratio, wheel_forces


def _segments(seg_x0, seg_x1, x):
    s = np.searchsorted(seg_x0, x, side="right") - 1
    on = (x >= seg_x0[0]) & (x <= seg_x1[-1])
    return np.where(on, np.clip(s, 0, seg_x0.size - 1), -1)


def _profile(irr, p, ch, x0, dx, x, d):
    nx = irr.shape[3]
    f = (x - x0) / dx
    inside = (f >= 0.0) & (f <= nx - 1)
    k = np.clip(np.floor(f).astype(np.int64), 0, nx - 2)
    a = f - k
    pp = np.broadcast_to(p.reshape(p.shape + (1,) * (x.ndim - 1)), x.shape)
    v = (1.0 - a) * irr[pp, ch, d, k] + a * irr[pp, ch, d, k + 1]
    return np.where(inside, v, 0.0)


def _rail_bridge(seg_x0, seg_x1, seg_mode, seg_coef, x):
    """Active modes (..., k) and the shapes of every table component with their first three
    x-derivatives (..., k, n_components, 4) at positions x (any shape)."""
    s = _segments(seg_x0, seg_x1, x)
    sc = np.clip(s, 0, None)
    xl = (x - seg_x0[sc])[..., None, None]
    c = seg_coef[sc]  # (..., k, n_comp, 4)
    modes = np.where((s >= 0)[..., None], seg_mode[sc], -1)
    shapes = np.stack([
        c[..., 0] + xl * (c[..., 1] + xl * (c[..., 2] + xl * c[..., 3])),
        c[..., 1] + xl * (2.0 * c[..., 2] + 3.0 * xl * c[..., 3]),
        2.0 * c[..., 2] + 6.0 * xl * c[..., 3],
        6.0 * c[..., 3],
    ], axis=-1)  # fmt: skip
    on = (modes >= 0)[..., None, None]
    return np.clip(modes, 0, None), np.where(on, shapes, 0.0)


def _channel_shapes(shapes, nc):
    """(..., k, nc, 3): the shape and its two x-derivatives of each rail-input channel from the
    table components (z; or z, roll = rx, y, yaw = slope of y)."""
    if nc == 1:
        return shapes[..., :1, :3]
    z, y, rx = shapes[..., 0, :], shapes[..., 1, :], shapes[..., 2, :]
    return np.stack([z[..., :3], rx[..., :3], y[..., :3], y[..., 1:4]], axis=-2)


def vehicle_pass(
    active, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx,
    seg_x0, seg_x1, seg_mode, seg_coef, q, qd, qdd,
    car_op, car_wheel0, wheel_offset, nwheel, mats, rail_inputs, max_wheels, in_registers,
    x_front0, dt, force, body_hist_slot, body_hist, body_max, work,
    flange_par, flange_dof, flange_hist, has_flange,
):  # fmt: skip
    """The stacked-state step of :func:`.kernels._vehicle_pass_memory` for every car at once
    (the register form of the kernels is the same arithmetic regrouped), flange forces included."""
    del in_registers, work, max_wheels
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    nc = int(rail_inputs)
    a0, a2 = 4.0 / dt**2, 4.0 / dt
    t = car_op[group_of[inst]]  # (I, C)
    W, Z, Y = mats["W"][t], mats["Z"][t], mats["Y"][t]  # (I, C, ...)
    B = mats["body_acc"][t]
    P0 = mats["static_load"][t]  # (I, C, U)
    nf, nu = mats["W"].shape[1], mats["Z"].shape[1]
    nw = nu // nc
    roll = mats["roll_scale"][t]  # (I, C)
    slots = np.arange(nw)
    wmask = slots[None, None, :] < nwheel[t][..., None]  # (I, C, nw)
    widx = np.where(wmask, car_wheel0[None, :, None] + slots, 0)
    offs = wheel_offset[widx]  # (I, C, nw)
    V = speed[inst][:, None, None]
    p = profile_of[inst]
    ni, ncar = t.shape
    x = np.zeros((ni, ncar, nf))
    v = np.zeros_like(x)
    acc = np.zeros_like(x)
    bmax = np.zeros((ni, ncar, 6))
    slot = body_hist_slot
    hist_cars = np.flatnonzero(slot >= 0)
    n_end = n_steps[inst]
    ii = inst[:, None, None, None]
    Vb = V[..., None, None]
    if has_flange:
        kf, gap, r0 = (flange_par[t][..., k : k + 1] for k in range(3))  # (I, C, 1)
        ydof = flange_dof[t][..., :nw]  # (I, C, nw)
        Ay = np.take_along_axis(mats["A"][t], ydof[..., None, :], axis=-1)  # (I, C, nf, nw) columns of A
        u = np.zeros((ni, ncar, 3 * nu))
    for n in range(int(n_end.max())):
        live = n < n_end
        if has_flange:
            # the Newmark predictor of d = y - u_y from step n-1 (zero at n = 0: all at rest)
            yr = 2 + nc * slots
            rel = [np.take_along_axis(s, ydof, axis=-1) - u[..., k * nu + yr] for k, s in enumerate((x, v, acc))]
            d = rel[0] + dt * rel[1] + 0.25 * dt * dt * rel[2]
            F = np.where(d > gap, -kf * (d - gap), np.where(d < -gap, -kf * (d + gap), 0.0))
            F = np.where(wmask & (kf > 0.0), F, 0.0)
        # the kernels' floating-point order: a wheel exactly at the end of the deck must be on
        # (or off) the bridge in both
        xw = x_front0 + V * n * dt - offs  # (I, C, nw)
        rail = np.stack([
            np.stack([V**d * _profile(irr, p, ch, irr_x0, irr_dx, xw, d) for d in range(3)], axis=-1)
            for ch in range(nc)
        ], axis=-2)  # (I, C, nw, nc, 3)  # fmt: skip
        if nc == 4:
            rail[..., 1, :] *= roll[..., None, None]  # cross-level → roll of the wheelset
        modes, shapes = _rail_bridge(seg_x0, seg_x1, seg_mode, seg_coef, xw)
        ch = _channel_shapes(shapes, nc)  # (I, C, nw, k, nc, 3)
        nn = min(n, q.shape[1] - 1)
        qm, qdm, qddm = (a[ii, nn, modes][..., None] for a in (q, qd, qdd))  # (I, C, nw, k, 1)
        rail[..., 0] += (ch[..., 0] * qm).sum(-2)
        rail[..., 1] += (ch[..., 0] * qdm + Vb * ch[..., 1] * qm).sum(-2)
        rail[..., 2] += (ch[..., 0] * qddm + 2.0 * Vb * ch[..., 1] * qdm + Vb**2 * ch[..., 2] * qm).sum(-2)
        rail = np.where(wmask[..., None, None], rail, 0.0)
        u = np.moveaxis(rail, -1, 2).reshape(ni, ncar, 3 * nu)  # [u, u', u''], each wheelset-major
        if n == 0:
            # at rest (x = x' = 0): initial accelerations from the equations of motion
            acc_new = np.einsum("icak,ick->ica", Y, u)
            x_new, v_new = x, v
        else:
            x_new = np.einsum("icak,ick->ica", W, np.concatenate([x, v, acc, u], axis=-1))
            if has_flange:
                x_new = x_new + np.einsum("icaw,icw->ica", Ay, F)
            acc_new = a0 * (x_new - x) - a2 * v - acc
            v_new = v + 0.5 * dt * (acc + acc_new)
        keep = live[:, None, None]
        x, v, acc = (np.where(keep, new, old) for new, old in ((x_new, x), (v_new, v), (acc_new, acc)))
        N = P0 + np.einsum("icrk,ick->icr", Z, np.concatenate([x, v, acc, u], axis=-1))
        li = inst[live]
        if has_flange:
            # the rails take -F laterally and its roll moment -r0 F at rail level
            N[..., 1::nc] += -r0 * F
            N[..., 2::nc] += -F
            for c in range(ncar):
                flange_hist[li, n, car_wheel0[c] : car_wheel0[c] + nwheel[t[0, c]]] = F[live, c, : nwheel[t[0, c]]]
        Nl = N[live]
        for c in range(ncar):
            k = nwheel[t[0, c]] * nc
            force[li, n, car_wheel0[c] * nc : car_wheel0[c] * nc + k] = Nl[:, c, :k]
        b = np.einsum("icka,ica->ick", B, acc)
        bmax = np.where(keep, np.maximum(bmax, np.abs(b)), bmax)
        if hist_cars.size:
            body_hist[li[:, None], slot[hist_cars][None, :], n, :] = b[live][:, hist_cars]
    body_max[inst] = bmax


def modal_load(active, speed, n_steps, seg_x0, seg_x1, seg_mode, seg_coef, wheel_offset, x_front0, dt, force, load,
               rail_inputs):  # fmt: skip
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    nc = int(rail_inputs)
    n_modes = load.shape[2]
    nw = wheel_offset.size
    for n in range(int(n_steps[inst].max())):
        live = inst[n < n_steps[inst]]
        Vl = speed[live][:, None]
        xw = x_front0 + Vl * n * dt - wheel_offset[None, :]
        modes, shapes = _rail_bridge(seg_x0, seg_x1, seg_mode, seg_coef, xw)
        phi = _channel_shapes(shapes, nc)[..., 0]  # (I, W, K, nc)
        g = force[live, n, :].reshape(live.size, nw, nc)
        contrib = np.einsum("iwkr,iwr->iwk", phi, g)
        rows = np.repeat(np.arange(live.size), modes.shape[1] * modes.shape[2])
        F = np.zeros((live.size, n_modes))
        np.add.at(F, (rows, modes.reshape(-1)), contrib.reshape(-1))
        load[live, n, :] = F


def modal_integrate(active, n_steps, rec, two_zeta_omega, omega2, load, q, qd, qdd):
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    A, B, C, D, Ap, Bp, Cp, Dp = (rec[:, k] for k in range(8))
    qm = np.zeros((inst.size, q.shape[2]))
    vm = np.zeros_like(qm)
    f0 = load[inst, 0, :].copy()
    q[inst, 0, :] = 0.0
    qd[inst, 0, :] = 0.0
    qdd[inst, 0, :] = f0
    n_end = n_steps[inst]
    for n in range(1, int(n_end.max())):
        live = n < n_end
        f1 = load[inst, n, :]
        qn = A * qm + B * vm + C * f0 + D * f1
        vn = Ap * qm + Bp * vm + Cp * f0 + Dp * f1
        li = inst[live]
        q[li, n, :] = qn[live]
        qd[li, n, :] = vn[live]
        qdd[li, n, :] = (f1 - two_zeta_omega * vn - omega2 * qn)[live]
        qm, vm, f0 = qn, vn, f1.copy()


def wheel_summary(n_steps, force, flange, static_wheel, semi_span, out, rail_inputs, has_flange):
    for i in range(force.shape[0]):
        F = flange[i, : n_steps[i]] if has_flange else None
        P, Q = wheel_forces(force[i, : n_steps[i]], int(rail_inputs), semi_span, F)
        Qa = np.abs(Q)
        out[i, 0] = P.max()
        out[i, 1] = P.min()
        out[i, 2] = ((static_wheel[None] - P) / static_wheel[None]).max()
        out[i, 3] = Qa.max()
        out[i, 4] = derailment_ratio(P, Q).max()
        out[i, 5] = np.abs(Q.sum(axis=-1)).max()


def wheel_history(n_steps, force, flange, semi_span, wheelsets, out, rail_inputs, has_flange):
    for i in range(force.shape[0]):
        n = n_steps[i]
        P, Q = wheel_forces(force[i, :n], int(rail_inputs), semi_span, flange[i, :n] if has_flange else None)
        out[i, :n, :, 0] = P[:, wheelsets]
        out[i, :n, :, 1] = Q[:, wheelsets]


# ---- convergence of the inter-history iteration (the twins of kernels.force_change and
# kernels.deck_change): whole histories at once, a loop over instances only where their
# lengths differ


def force_change(active, n_steps, force, force_prev, static_load, channel_group, sums, block):
    del block
    for i in np.flatnonzero(active):
        n = n_steps[i]
        d = (force[i, :n] - force_prev[i, :n]) ** 2
        e = (force[i, :n] - static_load[None, :]) ** 2
        for g in range(3):
            sel = channel_group == g
            sums[i, g] = d[:, sel].sum(), e[:, sel].sum()
        force_prev[i, :n] = force[i, :n]


def deck_change(active, n_steps, q, qdd, shapes, disp, acc, change, peak):
    for i in np.flatnonzero(active):
        n = n_steps[i]
        u = np.einsum("pdm,nm->npd", shapes, q[i, :n])
        a = np.einsum("pdm,nm->npd", shapes, qdd[i, :n])
        change[i, :, :, 0] = np.abs(u - disp[i, :n]).max(axis=0, initial=0.0)
        change[i, :, :, 1] = np.abs(a - acc[i, :n]).max(axis=0, initial=0.0)
        peak[i, :, :, 0] = np.abs(u).max(axis=0, initial=0.0)
        peak[i, :, :, 1] = np.abs(a).max(axis=0, initial=0.0)
        disp[i, :n] = u
        acc[i, :n] = a


def rail_impedance(active, speed, n_steps, group_of, seg_x0, seg_x1, seg_mode, seg_coef, wheel_offset, x_front0,
                   dt, feedthrough, impedance, stride, rail_inputs):  # fmt: skip
    inst = np.flatnonzero(active)
    nc = int(rail_inputs)
    impedance[inst] = 0.0
    for j in range(impedance.shape[1]):
        n = j * stride
        live = inst[n < n_steps[inst]]
        xw = x_front0 + speed[live][:, None] * n * dt - wheel_offset[None, :]
        modes, shapes = _rail_bridge(seg_x0, seg_x1, seg_mode, seg_coef, xw)
        phi = _channel_shapes(shapes, nc)[..., 0]  # (I, W, K, nc)
        E = feedthrough[group_of[live]]  # (I, W, nc, 3)
        contrib = np.einsum("iwkr,iwre->iwke", phi**2, E)
        rows = np.repeat(np.arange(live.size), modes.shape[1] * modes.shape[2])
        out = np.zeros((live.size, impedance.shape[2], 3))
        np.add.at(out, (rows, modes.reshape(-1)), contrib.reshape(-1, 3))
        impedance[live, j] = out


def impedance_update(active, n_steps, rec, two_zeta_omega, omega2, impedance, stride, load, load_new):
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    A, B, C, D, Ap, Bp, Cp, Dp = (rec[:, k] for k in range(8))
    c2, k2 = two_zeta_omega, omega2
    d_prev = (load_new[inst, 0] - load[inst, 0]) / (1.0 - impedance[inst, 0, :, 2])
    load[inst, 0] += d_prev
    qm = np.zeros_like(d_prev)
    vm = np.zeros_like(d_prev)
    n_end = n_steps[inst]
    for n in range(1, int(n_end.max())):
        live = n < n_end
        dk, dc, dm = (impedance[inst, n // stride, :, e] for e in range(3))
        aq = A * qm + B * vm + C * d_prev
        av = Ap * qm + Bp * vm + Cp * d_prev
        coef = 1.0 - dk * D - dc * Dp - dm * (1.0 - c2 * Dp - k2 * D)
        rhs = load_new[inst, n] - load[inst, n] + dk * aq + dc * av - dm * (c2 * av + k2 * aq)
        d = rhs / coef
        qm, vm, d_prev = aq + D * d, av + Dp * d, d
        load[inst[live], n] += d[live]


def relaxed_update(active, n_steps, relaxation, load, load_new):
    for i in np.flatnonzero(active):
        n = n_steps[i]
        load[i, :n] += relaxation * (load_new[i, :n] - load[i, :n])
