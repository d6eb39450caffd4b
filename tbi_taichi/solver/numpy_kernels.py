"""The passes of :mod:`.kernels` vectorised in numpy (``backend = "numpy"``).

Same arrays, same recurrences to round-off, without Taichi. Given the whole input history of
the inter-history iteration, a linear car is a linear time-invariant filter: the vehicle pass
runs each car as a diagonal (modal) filter, its rail inputs built for every (instance, car)
lane and a block of steps at once, matrix products into and out of the modal coordinates and
their first-order recurrences along time; cars that cannot be filtered (flange contact
reached, an ill-conditioned car type) keep the step-by-step form of the memory kernel,
vectorised over instances and cars. The bridge's side of a pass is matrix products over
blocks of steps: the rail motion under the wheels sums the rail cubics over the modes as one
product (instance, step, q/q'/q'') x (segment, component, coefficient) over the segments the
block's wheels occupy, and the modal load sums the wheels' loads onto those cubics first and
then takes one product with the rail table (:func:`_by_mode`). The modal integration is one
filter a mode along whole histories.
"""

from __future__ import annotations

import hashlib
import threading

import numpy as np
import scipy.linalg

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


def _by_mode(seg_mode, seg_coef, n_modes):
    """The rail table by mode as rows of cubic coefficients, C[s, 4 comp + j, m] (zero where
    mode m misses segment s): the modal sums of a block of steps over the segments its wheels
    occupy are then one matrix product with C's rows of those segments."""
    n_seg, _, n_comp, _ = seg_coef.shape
    C = np.zeros((n_seg, n_comp, 4, n_modes))
    s, k = np.nonzero(seg_mode >= 0)
    C[s, :, :, seg_mode[s, k]] = seg_coef[s, k]
    return C.reshape(n_seg, n_comp * 4, n_modes)


# ---- the linear vehicle pass: each car a diagonal filter of its whole input history

#: lanes (instance, car) x steps of one time block of the linear pass: its stacked matrix
#: products stay BLAS-sized (a block of a car type's lanes times the block's steps rows)
_BLOCK_LANE_STEPS = 1 << 15
#: wheel positions of one rail-input sub-block: its temporaries stay in cache
_RAIL_POSITIONS = 1 << 14
#: active modes a rail segment (the packed table's k) from which the rail motion's modal sums
#: are one matrix product over the modes a sub-block (:func:`_bridge`): the case study's 80
#: take 6 times less time so; the short benchmark bridge's 4 of 12 are cheaper a wheel at a time
_PRODUCT_MODES = 16
#: a car type whose (balanced) eigenvector basis is worse conditioned than this would lose
#: more than ~1e-10 of its response to round-off: it is stepped instead
_MAX_EIGVEC_COND = 1e6
#: eigenvalues below this are the Newmark step's exact zeros (see :func:`_car_filter`)
_ZERO_EIGENVALUE = 1e-10
#: the filters of the last few operator sets: every iteration of a solve passes the same ones
_filters_cache: dict = {}
#: floats of one buffer of :func:`force_change`'s blocks of steps (2 MB)
_CHANGE_FLOATS = 1 << 18
#: buffers kept between calls (:func:`_scratch`), a set a thread (a solve runs on one)
_scratch_arrays = threading.local()


def _scratch(name, shape):
    """A float array of ``shape`` kept between calls under ``name`` (its content is left
    over): a pass that builds its temporaries in the same memory every time does not touch
    fresh memory, which costs ~8 s of system time a GB on this project's machines
    (docs/performance.md). Grown where a call needs more; one array a name."""
    size = int(np.prod(shape))
    kept = _scratch_arrays.__dict__
    buf = kept.get(name)
    if buf is None or buf.size < size:
        buf = kept[name] = np.empty(size)
    return buf[:size].reshape(shape)


def _rail_channels(mats, nc):
    """(channel, derivative order) of the rail inputs some car type reads (a nonzero weight in
    W, Z or Y), plus in 3D the lateral channel's three orders, which the flange predictor
    reads: kept with or without flange contact, so that a clearance never reached gives the
    linear result bit for bit."""
    nf, nu = mats["W"].shape[1], mats["Z"].shape[1]
    weight = (np.abs(mats["W"][:, :, 3 * nf :]).sum(axis=(0, 1)) + np.abs(mats["Z"][:, :, 3 * nf :]).sum(axis=(0, 1))
              + np.abs(mats["Y"]).sum(axis=(0, 1)))  # fmt: skip
    used = (weight.reshape(3, nu // nc, nc) != 0.0).any(axis=1)  # (d, ch)
    if nc == 4:
        used[:, 2] = True
    return [(ch, d) for ch in range(nc) for d in range(3) if used[d, ch]]


def _output_rows(Z, B, nf):
    """The outputs of a car type on its state z = [x, x', x''] (3 nf) and on its rail inputs
    [u, u', u''] (3 nu): the rail loads less the static ones, then the six car-body
    accelerations."""
    nu = Z.shape[0]
    Cz = np.concatenate([Z[:, : 3 * nf], np.zeros((6, 3 * nf))])
    Cz[nu:, 2 * nf :] = B
    Dw = np.concatenate([Z[:, 3 * nf :], np.zeros((6, Z.shape[1] - 3 * nf))])
    return Cz, Dw


def _flange_rows(nf, nu, nc, y_dofs, dt):
    """The flange predictor of each wheelset as an output, d = (y − u_y) + dt (y' − u_y')
    + dt²/4 (y'' − u_y''): the displacement the next step's contact force is set from."""
    C = np.zeros((len(y_dofs), 3 * nf))
    D = np.zeros((len(y_dofs), 3 * nu))
    for j, a in enumerate(y_dofs):
        for o, w in enumerate((1.0, dt, 0.25 * dt * dt)):
            C[j, o * nf + a] = w
            D[j, o * nu + j * nc + 2] = -w
    return C, D


def _car_filter(W, Y, outputs, flange, cols, dt, force=None):
    """A car type as a diagonal filter of its rail inputs (columns ``cols`` of [u, u', u'']),
    or None where ill-conditioned. ``force`` = (A B, M⁻¹ B): a force on the car body
    ([F_z, F_y, M_x], :func:`.packing.pack_train`) as three more inputs after the rail's, which
    move the state only (the rail loads take no force directly).

    The Newmark step on z = [x, x', x''] under the rail inputs w of the new step,
    z_{n+1} = Φ z_n + Γ w_{n+1}, is diagonalised, Φ = V Λ V⁻¹ (after balancing, which takes out
    the scales of x, x', x'' that differ by 1/dt²): every modal coordinate is then a first-order
    recurrence. The basis is real: (Re v, Im v) of a complex pair λ = λr + iλi carries
    coordinates (a, b) with a' = λr a + λi b, b' = −λi a + λr b, i.e. a + ib times conj(λ); a
    real eigenvalue's coordinate is a complex one whose imaginary part stays zero. Newmark's
    step has nf exact zero eigenvalues (the new accelerations follow from the new displacements
    and velocities): those coordinates are the input itself and join the feedthrough.

    Returns the recurrences' factors ``lam`` (r,), the maps of the inputs to the coordinates'
    interleaved (re, im) floats (``project``; ``project0`` for the state at rest of step 0,
    x''_0 = Y w_0) and of the coordinates and inputs to the outputs (``out``, ``feed``;
    ``feed0`` at step 0); with ``flange`` (its rows on z and on the inputs) the flange
    predictor's maps apart (``fl_*``), so that the other outputs are the linear car's bit for
    bit.
    """
    nf = W.shape[0]
    free = np.flatnonzero(np.any(W != 0.0, axis=1))  # a padded DOF has a zero row
    m = free.size
    a0, a2 = 4.0 / dt**2, 4.0 / dt
    state = np.concatenate([free, nf + free, 2 * nf + free])
    n_force = 0 if force is None else force[0].shape[1]
    n_in = cols.size + n_force
    with_force = lambda M, extra: M if force is None else np.concatenate([M, extra], axis=1)  # noqa: E731
    z0 = np.concatenate([np.zeros((2 * m, n_in)), with_force(Y[free][:, cols], None if force is None else force[1][free])])
    rows = [("", outputs[0][:, state], with_force(outputs[1][:, cols], np.zeros((outputs[1].shape[0], n_force))))]
    if flange is not None:
        rows.append(("fl_", flange[0][:, state], with_force(flange[1][:, cols], np.zeros((flange[1].shape[0], n_force)))))
    if m == 0:  # a car type without free DOFs: feedthrough only
        none = np.zeros((n_in, 0))
        f = dict(lam=np.zeros(0, complex), project=none, project0=none)
        for pre, C, D in rows:
            f.update({pre + "out": np.zeros((0, C.shape[0])), pre + "feed": D.T, pre + "feed0": (C @ z0 + D).T})
        return f
    Wx, Wv, Wa = (W[np.ix_(free, k * nf + free)] for k in range(3))
    Wu = with_force(W[free][:, 3 * nf + cols], None if force is None else force[0][free])
    eye = np.eye(m)
    Phi = np.block([
        [Wx, Wv, Wa],
        [0.5 * dt * a0 * (Wx - eye), eye + 0.5 * dt * (a0 * Wv - a2 * eye), 0.5 * dt * a0 * Wa],
        [a0 * (Wx - eye), a0 * Wv - a2 * eye, a0 * Wa - eye],
    ])  # fmt: skip
    Gam = np.concatenate([Wu, 0.5 * dt * a0 * Wu, a0 * Wu])
    Pb, T = scipy.linalg.matrix_balance(Phi, permute=False)
    lam, Vc = np.linalg.eig(Pb)
    zero = np.abs(lam) <= _ZERO_EIGENVALUE
    pair = ~zero & (lam.imag > 0.0)
    k = np.flatnonzero(~zero & (lam.imag >= 0.0))  # the stepped coordinates
    # the zeros' eigenvectors (a cluster: possibly pairs of round-off size) span the rest
    zr, zp = zero & (lam.imag == 0.0), zero & (lam.imag > 0.0)
    Vb = np.concatenate([Vc[:, k].real, Vc[:, pair].imag, Vc[:, zr].real, Vc[:, zp].real, Vc[:, zp].imag], axis=1)
    Vb_inv = np.linalg.inv(Vb)
    if np.linalg.norm(Vb, 1) * np.linalg.norm(Vb_inv, 1) > _MAX_EIGVEC_COND:
        return None
    s = np.diag(T)
    V, Vinv = s[:, None] * Vb, Vb_inv / s[None, :]
    G, G0 = Vinv @ Gam, Vinv @ z0
    nk, npair = k.size, int(pair.sum())
    rest = slice(nk + npair, None)
    im = np.full(nk, -1)
    im[pair[k]] = nk + np.arange(npair)  # the basis row of each stepped coordinate's imaginary part

    def slots(M):
        """Rows (re, im) of every stepped coordinate, interleaved as a complex array's floats."""
        out = np.zeros((2 * nk,) + M.shape[1:])
        out[0::2] = M[:nk]
        out[1::2][im >= 0] = M[im[im >= 0]]
        return out

    f = dict(lam=np.conj(lam[k]), project=slots(G).T, project0=slots(G0).T)
    for pre, C, D in rows:
        CV = C @ V
        f.update({pre + "out": slots(CV.T), pre + "feed": (D + CV[:, rest] @ G[rest]).T,
                  pre + "feed0": (C @ z0 + D).T})  # fmt: skip
    return f


def _car_filters(mats, dt, nc, flange_par, flange_dof, has_flange, car_force=False):
    """The diagonal filters of every car type (:func:`_car_filter`), padded to one size: per
    type ``lam`` (T, r), ``project`` (T, inputs, 2 r), ``out`` (T, 2 r, outputs), ...; ``ok``
    (T,) False for a type too ill-conditioned to filter; ``chd`` the rail-input channels of
    the input columns (wheelset-major)."""
    h = hashlib.blake2b(digest_size=16)
    for a in (mats["W"], mats["Z"], mats["Y"], mats["body_acc"], [dt, nc, has_flange, car_force]):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    if has_flange:
        h.update(np.ascontiguousarray(flange_par, float).tobytes() + np.ascontiguousarray(flange_dof, float).tobytes())
    key = h.digest()
    if key in _filters_cache:
        return _filters_cache[key]
    W, Z, Y, B = (np.asarray(mats[k], dtype=float) for k in ("W", "Z", "Y", "body_acc"))
    T, nf = W.shape[:2]
    nu = Z.shape[1]
    nw = nu // nc
    chd = _rail_channels(mats, nc)
    # the input columns (wheelset-major, as the rail inputs are built) in [u, u', u'']
    cols = np.array([d * nu + j * nc + ch for j in range(nw) for ch, d in chd], dtype=np.int64)
    per = []
    for t in range(T):
        fl = None
        if has_flange and flange_par[t, 0] > 0.0:
            fl = _flange_rows(nf, nu, nc, flange_dof[t, :nw], dt)
        force = (np.asarray(mats["Fa"][t], float), np.asarray(mats["Fy"][t], float)) if car_force else None
        per.append(_car_filter(W[t], Y[t], _output_rows(Z[t], B[t], nf), fl, cols, dt, force))
    r = max([p["lam"].size for p in per if p is not None], default=0)
    n_out = nu + 6
    n_in = cols.size + (3 if car_force else 0)
    shapes = dict(project=(n_in, 2 * r), project0=(n_in, 2 * r), out=(2 * r, n_out),
                  feed=(n_in, n_out), feed0=(n_in, n_out))
    if has_flange:
        shapes.update(fl_out=(2 * r, nw), fl_feed=(n_in, nw), fl_feed0=(n_in, nw))
    F = dict(ok=np.array([p is not None for p in per]), chd=chd, n_out=n_out, lam=np.zeros((T, r), complex),
             n_force=3 if car_force else 0)
    F.update({k: np.zeros((T,) + s) for k, s in shapes.items()})
    for t, p in enumerate(per):
        if p is None:
            continue
        F["lam"][t, : p["lam"].size] = p["lam"]
        for k in shapes:
            if k in p:  # a type without flange contact has no predictor (zero)
                F[k][t][tuple(slice(0, n) for n in p[k].shape)] = p[k]
    if len(_filters_cache) >= 4:
        _filters_cache.pop(next(iter(_filters_cache)))
    _filters_cache[key] = F
    return F


def _lane_classes(inst, car_op, group_of, speed, roll_scale, F, nw, nc):
    """The (instance, car) lanes of a linear pass in blocks of one car type and speed, whose
    operators carry the irregularity's factors V^d (and the car's roll scale for the
    cross-level) on their input rows; blocks of one size side by side, so that one stacked
    matrix product serves every block of a size (``classes``: first lane, blocks, lanes a
    block, the blocks' operators)."""
    chd = F["chd"]
    ncar = car_op.shape[1]
    pos = np.repeat(np.arange(inst.size), ncar)
    car = np.tile(np.arange(ncar), inst.size)
    t = car_op[group_of[inst[pos]], car]
    V = speed[inst[pos]]
    _, block, size = np.unique(np.stack([t.astype(float), V], axis=1), axis=0, return_inverse=True,
                               return_counts=True)  # fmt: skip
    block = block.reshape(-1)
    order = np.lexsort((V, t, size[block]))
    pos, car, t, V, block = pos[order], car[order], t[order], V[order], block[order]
    starts = np.flatnonzero(np.r_[True, block[1:] != block[:-1]])
    sizes = np.diff(np.r_[starts, t.size])
    d = np.array([o for _, o in chd], dtype=float)
    roll = np.array([ch == 1 and nc == 4 for ch, _ in chd])
    scale = V[starts][:, None] ** d[None, :]
    scale = np.where(roll[None, :], scale * roll_scale[t[starts]][:, None], scale)  # (blocks, n_cd)
    # a zero factor could not be taken back out of the bridge's part of the inputs: the
    # factors then multiply the irregularity itself
    fold = bool(np.all(scale > 0.0))
    keys = [k for k in ("project", "project0", "feed", "feed0", "fl_feed", "fl_feed0") if k in F]
    classes = []
    for sz in np.unique(sizes):
        b = np.flatnonzero(sizes == sz)
        tb = t[starts[b]]
        s = np.tile(scale[b] if fold else np.ones((b.size, len(chd))), (1, nw))
        # the car-body force's inputs carry no factor
        s = np.concatenate([s, np.ones((b.size, F["n_force"]))], axis=1)[:, :, None]  # (blocks, inputs, 1)
        ops = {k: s * F[k][tb] for k in keys}
        ops.update({k: F[k][tb] for k in ("out", "fl_out") if k in F})
        classes.append((int(starts[b[0]]), int(b.size), int(sz), ops))
    return dict(pos=pos, car=car, t=t, V=V, unsort=np.argsort(order), classes=classes, fold=fold,
                lane_scale=np.repeat(scale, sizes, axis=0))


def _profile_table(irr, profiles, chd, k_lo, k_hi):
    """The profile channels ``chd`` at grid points k_lo .. k_hi of each profile, one row a
    point, so that a wheel's interpolation gathers two contiguous rows."""
    ch = np.array([c for c, _ in chd], dtype=np.int64)
    d = np.array([o for _, o in chd], dtype=np.int64)
    T = np.moveaxis(irr[profiles[:, None], ch, d, k_lo : k_hi + 1], 1, 2)  # (profiles, points, n_cd)
    return np.ascontiguousarray(T).reshape(T.shape[0] * T.shape[1], len(chd))


def _irregularity(out, x, table, k_lo, n_rows, lane_row, irr_x0, irr_dx, nx, on_grid):
    """The irregularity channels at wheel positions x (lanes, L, nw) into ``out`` (lanes, L, nw,
    n_cd), interpolated linearly, before their factors V^d (and roll scale); zero off the
    profile's grid (``on_grid``: no wheel leaves it)."""
    f = (x - irr_x0) / irr_dx
    kf = np.floor(f)
    np.clip(kf, k_lo, k_lo + n_rows - 2, out=kf)
    a = f - kf
    k = kf.astype(np.int64)
    k += lane_row
    np.take(table, k, axis=0, mode="clip", out=out)
    k += 1
    hi = np.take(table, k, axis=0, mode="clip")
    hi -= out
    hi *= a[..., None]
    out += hi
    if not on_grid:
        out[(f < 0.0) | (f > nx - 1)] = 0.0


def _bridge(out, x, lane_pos, V, unscale, seg_x0, seg_x1, seg_mode, coef_t, H, nc, chd):
    """Add the bridge modes to the rail inputs ``out`` (lanes, L, nw, n_cd) of the wheels on the
    deck, u^(d) = Σ_e C(d, e) V^(d−e) Σ_k φ_k^(d−e)(x) q_k^(e) (d/dt = ∂/∂t + V ∂/∂x): the rail
    cubics are contracted with the modal state first, then evaluated. ``H`` (the lanes'
    instances, L, 3, modes): q, q', q'' of the sub-block. ``seg_mode`` None: ``coef_t`` is the
    table by mode (segments, components x 4, modes; :func:`_by_mode`) and the contraction one
    matrix product over the sub-block's occupied segments; else ``coef_t`` (segments,
    components x 4, k) holds the cubics of each segment's active modes ``seg_mode``, contracted
    a wheel at a time (cheaper where a segment has few of the modes). ``unscale`` (lanes,
    n_cd): the inverse of the irregularity's factors, which the operators carry."""
    on = np.flatnonzero((x >= seg_x0[0]) & (x <= seg_x1[-1]))
    if on.size == 0:
        return
    xo = x.reshape(-1)[on]
    s = np.searchsorted(seg_x0, xo, side="right") - 1
    lane, step, wheel = np.unravel_index(on, x.shape)
    xl = xo - seg_x0[s]
    L, M = H.shape[1], H.shape[3]
    row = lane_pos[lane] * L + step
    if seg_mode is None:
        # the cubics of every occupied segment summed over the modes, for every instance and
        # step of the sub-block at once: one product (instance, step, kind) x (segment,
        # component, j)
        U, slot = np.unique(s, return_inverse=True)
        nq = coef_t.shape[1]
        T = np.matmul(H.reshape(-1, M), coef_t[U].reshape(-1, M).T,
                      out=_scratch("bridge_sums", (H.size // M, U.size * nq)))
        A = T.reshape(-1, 3, U.size, nq)[row, :, slot, :].transpose(0, 2, 1)  # (P, components x 4, 3)
    else:
        # a padded mode slot has zero cubics: its (clipped) mode index reads a finite q, times zero
        idx = (row * M)[:, None] + np.maximum(seg_mode[s], 0)
        h = np.take(np.ascontiguousarray(H.transpose(0, 1, 3, 2)).reshape(-1, 3), idx, axis=0)  # (P, k, 3)
        A = np.matmul(np.take(coef_t, s, axis=0), h)  # (P, components x 4, 3)
    n_comp = A.shape[1] // 4
    c0, c1, c2, c3 = np.ascontiguousarray(A.reshape(-1, n_comp, 4, 3).transpose(2, 1, 3, 0))  # (comp, e, P)
    # φ, φ', φ'' contracted with q, q', q'': a rail input reads the orders o + e ≤ 2 (the yaw,
    # y's slope, its value only: packing rejects a car reading its rates' rate)
    S = [
        c0 + xl * (c1 + xl * (c2 + xl * c3)),
        c1[:, :2] + xl * (2.0 * c2[:, :2] + 3.0 * xl * c3[:, :2]),
        2.0 * c2[:, :1] + 6.0 * xl * c3[:, :1],
    ]  # fmt: skip
    Vp = V[lane]
    # channels: z; or z, roll (deck rx), y, yaw (slope of y: y's shapes one order up)
    comp = ((0, 0),) if nc == 1 else ((0, 0), (2, 0), (1, 0), (1, 1))
    U = np.empty((len(chd), on.size))
    for col, (ch, d) in enumerate(chd):
        e, o = comp[ch]
        if d == 0:
            U[col] = S[o][e, 0]
        elif d == 1:
            U[col] = S[o][e, 1] + Vp * S[o + 1][e, 0]
        else:
            U[col] = S[o][e, 2] + 2.0 * Vp * S[o + 1][e, 1] + Vp * Vp * S[o + 2][e, 0]
    U = U.T
    if unscale is not None:
        U *= unscale[lane]
    out[lane, step, wheel] += U  # out may be a view of a longer block


def _add_external_rail(out, ext_rail, lane_inst, m0, m1, lane_wheel, unscale, chd):
    """Add the external rail motion (:attr:`.external.ExternalLoads.rail_motion`, (instance,
    step, wheelset, order, channel)) of steps m0 .. m1 − 1 to the lanes' rail inputs ``out``
    (lanes, L, nw, n_cd), divided by the irregularity's factors where the operators carry them
    (``unscale``)."""
    E = ext_rail[lane_inst[:, None, None], np.arange(m0, m1)[None, :, None], lane_wheel[:, None, :]]
    d = np.array([o for _, o in chd], dtype=np.int64)
    ch = np.array([c for c, _ in chd], dtype=np.int64)
    E = E[..., d, ch]  # (lanes, L, nw, n_cd)
    if unscale is not None:
        E = E * unscale[:, None, None, :]
    out += E


def _filter_block(R, classes, lam, carry, first, n_out, flange):
    """Every lane's filter over one time block of rail inputs R (lanes, L, inputs): returns the
    outputs (lanes, L, n_out) and, with ``flange``, the flange predictor (lanes, L, wheelsets).
    ``carry`` (lanes, r): the last modal coordinates of the previous block (updated);
    ``first``: the block starts at rest (step 0)."""
    n_lanes, Lb, nin = R.shape
    r2 = 2 * lam.shape[1]
    g = _scratch("filter_coordinates", (n_lanes, Lb, r2))
    y = _scratch("filter_outputs", (n_lanes, Lb, n_out))  # read by _Outputs.write before the next block
    stack = [(slice(a, a + nb * sz), (nb, sz * Lb), ops) for a, nb, sz, ops in classes]
    for lanes, shape, ops in stack:
        Rc = R[lanes].reshape(shape + (nin,))
        np.matmul(Rc, ops["feed"], out=y[lanes].reshape(shape + (n_out,)))
        if r2:
            np.matmul(Rc, ops["project"], out=g[lanes].reshape(shape + (r2,)))
            if first:
                # at rest: the initial state from the equations of motion
                g[lanes, 0] = np.matmul(Rc[:, ::Lb], ops["project0"]).reshape(lanes.stop - lanes.start, r2)
    if r2:
        xi = g.view(complex)  # (lanes, L, r)
        tmp = np.empty_like(carry)
        if not first:
            np.multiply(lam, carry, out=tmp)
            xi[:, 0] += tmp
        for n in range(1, Lb):
            np.multiply(lam, xi[:, n - 1], out=tmp)
            np.add(xi[:, n], tmp, out=xi[:, n])
        carry[:] = xi[:, Lb - 1]
    D = np.empty((n_lanes, Lb, classes[0][3]["fl_out"].shape[2])) if flange else None
    for lanes, shape, ops in stack:
        gc = g[lanes].reshape(shape + (r2,))
        yc = y[lanes].reshape(shape + (n_out,))
        yc += np.matmul(gc, ops["out"])
        Rc = R[lanes].reshape(shape + (nin,))
        if first:
            y[lanes, 0] = np.matmul(Rc[:, ::Lb], ops["feed0"]).reshape(lanes.stop - lanes.start, n_out)
        if flange:
            d = D[lanes].reshape(shape + (-1,))
            np.matmul(gc, ops["fl_out"], out=d)
            d += np.matmul(Rc, ops["fl_feed"])
            if first:
                D[lanes, 0] = np.matmul(Rc[:, ::Lb], ops["fl_feed0"]).reshape(-1, D.shape[2])
    return y, D


class _Outputs:
    """Where the linear pass's outputs go, block by block: the rail loads into the force
    history, the car-body accelerations' peaks and kept histories and, with flange contact,
    whether some wheelset reaches its clearance; only steps below each instance's n_steps."""

    def __init__(self, inst, types, n_steps, car_wheel0, nwheel, static_load, nc, force, hist_slot, body_hist,
                 flange_par):  # fmt: skip
        ni, ncar = types.shape
        nu = static_load.shape[1]
        self.inst, self.force, self.body_hist, self.nu = inst, force, body_hist, nu
        self.n_end = n_steps[inst]
        self.P0 = static_load[types]  # (ni, ncar, nu)
        nwh = nwheel[types[0]]  # a car's wheelsets do not depend on its speed group
        self.valid = np.repeat(np.arange(nu // nc)[None, :] < nwh[:, None], nc, axis=1).reshape(-1)
        self.cols = (car_wheel0[:, None] * nc + np.arange(nu)[None, :]).reshape(-1)[self.valid]
        self.contiguous = bool(self.valid.all()) and np.array_equal(self.cols, np.arange(ncar * nu))
        self.hist_car = np.flatnonzero(hist_slot >= 0)
        self.hist_slot = hist_slot[self.hist_car]
        self.body_max = np.zeros((ni, ncar, 6))
        self.gap = None
        if flange_par is not None:
            self.gap = np.where(flange_par[types, 0] > 0.0, flange_par[types, 1], np.inf)[:, :, None, None]
            self.reached = np.zeros(ni, bool)

    def write(self, n0, y, D, unsort):
        """The outputs y (lanes, L, n_out) and flange predictor D of the steps n0 .. n0 + L − 1;
        ``unsort``: the lane of each (instance, car)."""
        ni, ncar, nu = self.P0.shape
        Lb = y.shape[1]
        lane = unsort.reshape(ni, ncar)
        steps = n0 + np.arange(Lb)
        full = bool(np.all(self.n_end >= n0 + Lb))
        live = (steps[None, :] < self.n_end[:, None])[:, :, None]  # (ni, L, 1)
        # the lanes back to (instance, step, car) in one gather: a step's row of the force
        # history is its cars' loads
        N = y[lane[:, None, :], np.arange(Lb)[None, :, None], :nu]  # (ni, L, ncar, nu)
        N += self.P0[:, None]
        N = N.reshape(ni, Lb, ncar * nu)
        if self.contiguous and full:
            self.force[self.inst, n0 : n0 + Lb] = N
        else:
            idx = (self.inst[:, None, None], steps[None, :, None], self.cols[None, None, :])
            N = N[:, :, self.valid]
            self.force[idx] = N if full else np.where(live, N, self.force[idx])
        body = y[lane, :, nu : nu + 6]  # (ni, ncar, L, 6)
        peak = np.abs(body) if full else np.where(live[:, None], np.abs(body), 0.0)
        np.maximum(self.body_max, peak.max(axis=2), out=self.body_max)
        if self.hist_car.size:
            idx = (self.inst[:, None], self.hist_slot[None, :], slice(n0, n0 + Lb))
            kept = body[:, self.hist_car]
            self.body_hist[idx] = kept if full else np.where(live[:, None], kept, self.body_hist[idx])
        if D is not None:
            # the predictor of step n sets the contact force of step n + 1 (none past n_steps)
            D = D[lane]  # (ni, ncar, L, wheelsets)
            pred = (steps[None, :] < (self.n_end - 1)[:, None])[:, None, :, None]
            self.reached |= ((np.abs(D) > self.gap) & pred).any(axis=(1, 2, 3))

    def engaged(self):
        """The instances where some wheelset reaches its flange clearance."""
        return self.inst[self.reached] if self.gap is not None else self.inst[:0]


def _linear_pass(inst, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx, seg_x0, seg_x1, seg_mode, seg_coef,
                 q, qd, qdd, car_op, car_wheel0, wheel_offset, nwheel, mats, nc, x_front0, dt, force, body_hist_slot,
                 body_hist, body_max, F, flange_par, ext_rail=None, car_force=None):  # fmt: skip
    """The vehicle pass of linear cars (instances ``inst``), each car a diagonal filter of its
    whole input history (:func:`_car_filter`): the rail inputs of a time block for every lane
    at once, one stacked matrix product into the modal coordinates, their first-order
    recurrences along time, one product back to rail loads and car-body accelerations.

    With flange contact (the filters carry its predictor) returns the instances where a
    wheelset reaches its clearance: their linear result is not theirs."""
    nu = mats["Z"].shape[1]
    nw = nu // nc
    chd = F["chd"]
    ln = _lane_classes(inst, car_op, group_of, speed, mats["roll_scale"], F, nw, nc)
    lane_pos, lane_car, t, V = ln["pos"], ln["car"], ln["t"], ln["V"]
    n_lanes = t.size
    unscale = 1.0 / ln["lane_scale"] if ln["fold"] else None
    slots = np.arange(nw)
    wmask = slots[None, :] < nwheel[t][:, None]  # padded wheelset slots read no rail
    lane_wheel = np.where(wmask, car_wheel0[lane_car][:, None] + slots, 0)
    offs = wheel_offset[lane_wheel]
    lam = F["lam"][t]
    n_out = F["n_out"]
    n_end = n_steps[inst]
    n_max = int(n_end.max())
    L = int(max(16, min(n_max, _BLOCK_LANE_STEPS // n_lanes)))
    Ls = int(max(1, min(L, _RAIL_POSITIONS // (n_lanes * nw))))
    # the profiles the lanes read, over the stretch their wheels cross (a lane runs on past its
    # instance's n_steps to the block's end: those steps read clipped rows of its own profile
    # and are never written)
    nx = irr.shape[3]
    x_lo, x_hi = x_front0 - offs.max(), x_front0 + (speed[inst] * n_end).max() * dt
    k_lo = int(np.clip(np.floor((x_lo - irr_x0) / irr_dx) - 1, 0, nx - 2))
    k_hi = int(np.clip(np.floor((x_hi - irr_x0) / irr_dx) + 2, k_lo + 1, nx - 1))
    on_grid = (x_lo - irr_x0) / irr_dx >= 0.0 and (x_hi - irr_x0) / irr_dx <= nx - 1
    used, lane_prof = np.unique(profile_of[inst[lane_pos]], return_inverse=True)
    table = _profile_table(irr, used, chd, k_lo, k_hi)
    lane_row = (lane_prof * (k_hi - k_lo + 1) - k_lo)[:, None, None]
    # the contraction with the modal state as one product over the modes where segments have
    # many of them (the case study: 80 modes under every wheel), a wheel at a time where few
    if seg_coef.shape[1] >= _PRODUCT_MODES:
        bridge_modes, coef_t = None, _by_mode(seg_mode, seg_coef, q.shape[2])
    else:
        bridge_modes = seg_mode
        coef_t = np.ascontiguousarray(np.moveaxis(seg_coef, 1, -1)).reshape(seg_coef.shape[0], -1, seg_coef.shape[1])
    out = _Outputs(inst, car_op[group_of[inst]], n_steps, car_wheel0, nwheel, mats["static_load"], nc, force,
                   body_hist_slot, body_hist, flange_par if "fl_out" in F else None)
    carry = np.zeros((n_lanes, lam.shape[1]), complex)
    for n0 in range(0, n_max, L):
        Lb = min(L, n_max - n0)
        R = _scratch("rail_inputs", (n_lanes, Lb, nw, len(chd)))
        for m0 in range(n0, n0 + Lb, Ls):
            m1 = min(m0 + Ls, n0 + Lb)
            n = np.arange(m0, m1, dtype=float)
            # the kernels' floating-point order: a wheel exactly at the end of the deck must be
            # on (or off) the bridge in both
            x = (x_front0 + V[:, None] * n[None, :] * dt)[:, :, None] - offs[:, None, :]  # (lanes, Ls, nw)
            Rs = R[:, m0 - n0 : m1 - n0]
            _irregularity(Rs, x, table, k_lo, k_hi - k_lo + 1, lane_row, irr_x0, irr_dx, nx, on_grid)
            if not ln["fold"]:
                Rs *= ln["lane_scale"][:, None, None, :]
            H = np.stack([h[inst, m0:m1] for h in (q, qd, qdd)], axis=2)
            _bridge(Rs, x, lane_pos, V, unscale, seg_x0, seg_x1, bridge_modes, coef_t, H, nc, chd)
            if ext_rail is not None:
                _add_external_rail(Rs, ext_rail, inst[lane_pos], m0, m1, lane_wheel, unscale, chd)
        if not wmask.all():
            R *= wmask[:, None, :, None]
        R = R.reshape(n_lanes, Lb, nw * len(chd))
        if car_force is not None:
            # the car-body forces of the block, the filters' last inputs
            R = np.concatenate([R, car_force[inst[lane_pos], n0 : n0 + Lb][np.arange(n_lanes), :, lane_car]], axis=2)
        y, D = _filter_block(R, ln["classes"], lam, carry, n0 == 0, n_out, out.gap is not None)
        out.write(n0, y, D, ln["unsort"])
    body_max[inst] = out.body_max
    return out.engaged()


def _stepped_pass(
    inst, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx,
    seg_x0, seg_x1, seg_mode, seg_coef, q, qd, qdd,
    car_op, car_wheel0, wheel_offset, nwheel, mats, rail_inputs,
    x_front0, dt, force, body_hist_slot, body_hist, body_max,
    flange_par, flange_dof, flange_hist, has_flange, ext_rail=None, car_force=None,
):  # fmt: skip
    """The stacked-state step of :func:`.kernels._vehicle_pass_memory` for every car of the
    instances ``inst`` at once (the register form of the kernels is the same arithmetic
    regrouped), flange forces included: the path of the cars that cannot be filtered."""
    nc = int(rail_inputs)
    a0, a2 = 4.0 / dt**2, 4.0 / dt
    t = car_op[group_of[inst]]  # (I, C)
    W, Z, Y = mats["W"][t], mats["Z"][t], mats["Y"][t]  # (I, C, ...)
    Fa, Fy = mats["Fa"][t], mats["Fy"][t]  # the car-body force's columns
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
        if ext_rail is not None:
            rail += np.swapaxes(ext_rail[ii[..., 0], n, widx], -1, -2)  # (I, C, nw, nc, 3)
        rail = np.where(wmask[..., None, None], rail, 0.0)
        u = np.moveaxis(rail, -1, 2).reshape(ni, ncar, 3 * nu)  # [u, u', u''], each wheelset-major
        if n == 0:
            # at rest (x = x' = 0): initial accelerations from the equations of motion
            acc_new = np.einsum("icak,ick->ica", Y, u)
            if car_force is not None:
                acc_new = acc_new + np.einsum("icak,ick->ica", Fy, car_force[inst, n])
            x_new, v_new = x, v
        else:
            x_new = np.einsum("icak,ick->ica", W, np.concatenate([x, v, acc, u], axis=-1))
            if car_force is not None:
                x_new = x_new + np.einsum("icak,ick->ica", Fa, car_force[inst, n])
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


#: the operators of :attr:`.packing.PackedTrain.mats` that :func:`vehicle_pass` reads: the
#: stacked W, Z and Y dense, the car-body rows and force columns, A for the flange forces
OPERATORS = ("W", "Z", "Y", "body_acc", "Fa", "Fy", "static_load", "roll_scale", "A")


def operators(in_registers: bool) -> tuple[str, ...]:
    """The names of the operators :func:`vehicle_pass` reads (one set, whatever the car)."""
    del in_registers
    return OPERATORS


def vehicle_pass(
    active, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx,
    seg_x0, seg_x1, seg_mode, seg_coef, q, qd, qdd,
    car_op, car_wheel0, wheel_offset, nwheel, mats, rail_inputs, max_wheels, in_registers,
    x_front0, dt, force, body_hist_slot, body_hist, body_max,
    flange_par, flange_dof, flange_hist, has_flange, ext_rail=None, car_force=None, row_patterns=None,
):  # fmt: skip
    """The vehicle pass of :mod:`.kernels` for every active instance, the same recurrences to
    round-off.

    External rail motion (``ext_rail``) joins the filters' rail inputs, a force on the car
    bodies (``car_force``) three inputs more of each car's filter.

    Given the whole input history, a linear car is a linear time-invariant filter: it is run as
    one (:func:`_linear_pass`). The step-by-step path (:func:`_stepped_pass`) takes the instances
    with a car type too ill-conditioned to filter and, with flange contact, those where a
    wheelset reaches its clearance: elsewhere the contact force is zero throughout and the
    linear result is the exact one."""
    del in_registers, max_wheels, row_patterns  # the Taichi kernels' compile-time choices
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    nc = int(rail_inputs)
    F = _car_filters(mats, dt, nc, flange_par, flange_dof, bool(has_flange), car_force is not None)
    ok = F["ok"][car_op[group_of[inst]]].all(axis=1)
    stepped = inst[~ok]
    if ok.any():
        linear = inst[ok]
        engaged = _linear_pass(
            linear, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx, seg_x0, seg_x1, seg_mode, seg_coef,
            q, qd, qdd, car_op, car_wheel0, wheel_offset, nwheel, mats, nc, x_front0, dt, force, body_hist_slot,
            body_hist, body_max, F, flange_par, ext_rail, car_force,
        )  # fmt: skip
        if has_flange:
            flange_hist[linear] = 0.0
            stepped = np.union1d(stepped, engaged)
    if stepped.size:
        _stepped_pass(
            stepped, speed, n_steps, profile_of, group_of, irr, irr_x0, irr_dx, seg_x0, seg_x1, seg_mode, seg_coef,
            q, qd, qdd, car_op, car_wheel0, wheel_offset, nwheel, mats, nc, x_front0, dt, force, body_hist_slot,
            body_hist, body_max, flange_par, flange_dof, flange_hist, has_flange, ext_rail, car_force,
        )  # fmt: skip


#: instances x steps x wheels of one block of the modal load
_LOAD_POSITIONS = 1 << 15


def modal_load(active, speed, n_steps, seg_x0, seg_x1, seg_mode, seg_coef, wheel_offset, x_front0, dt, force, load,
               rail_inputs):  # fmt: skip
    """The generalised modal forces of :func:`.kernels.modal_load`, F[i, n, m] = Σ_w Σ_r
    φ_{m,r}(x_w) N_{w,r} (virtual work), over blocks of steps: the loads of the wheels on the
    deck summed onto the cubics' coefficients of their segments, G[(i, n), (s, comp, j)], then
    F = G · C over the block's occupied segments (one matrix product, :func:`_by_mode`)."""
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    nc = int(rail_inputs)
    ni, n_modes, nw = inst.size, load.shape[2], wheel_offset.size
    n_end = n_steps[inst]
    n_max = int(n_end.max())
    V = speed[inst]
    C = _by_mode(seg_mode, seg_coef, n_modes)
    nq = C.shape[1]
    L = int(max(1, min(n_max, _LOAD_POSITIONS // (ni * nw))))
    for n0 in range(0, n_max, L):
        Lb = min(L, n_max - n0)
        n = np.arange(n0, n0 + Lb)
        # the kernels' floating-point order (a wheel exactly at the end of the deck)
        x = (x_front0 + V[:, None] * n[None, :].astype(float) * dt)[:, :, None] - wheel_offset[None, None, :]
        live = n[None, :] < n_end[:, None]  # (ni, L)
        on = np.flatnonzero((x >= seg_x0[0]) & (x <= seg_x1[-1]) & live[:, :, None])
        if on.size:
            i, step, w = np.unravel_index(on, x.shape)
            xo = x.reshape(-1)[on]
            s = np.searchsorted(seg_x0, xo, side="right") - 1
            xl = xo - seg_x0[s]
            N = force[inst[i][:, None], (n0 + step)[:, None], w[:, None] * nc + np.arange(nc)]  # (P, nc)
            # the loads on the cubics' coefficients: a wheel's share Σ_r φ_r(x) N_r, z taking the
            # vertical load; in 3D the deck's rx the roll moment, y the lateral load, and y's
            # slope the yaw moment
            powers = np.stack([np.ones_like(xl), xl, xl * xl, xl * xl * xl], axis=1)  # (P, 4)
            on_comp = N[:, :1] if nc == 1 else N[:, [0, 2, 1]]  # (P, components): z; z, y, rx
            wgt = on_comp[:, :, None] * powers[:, None, :]  # (P, components, 4)
            if nc == 4:
                wgt[:, 1, 1:] += N[:, 3:4] * np.stack([np.ones_like(xl), 2.0 * xl, 3.0 * xl * xl], axis=1)
            # summed per (instance, step, segment) in wheel order, as the kernel sums them
            U, slot = np.unique(s, return_inverse=True)
            cell = ((i * Lb + step) * U.size + slot) * nq
            G = np.bincount((cell[:, None] + np.arange(nq)).ravel(), weights=wgt.reshape(on.size, nq).ravel(),
                            minlength=ni * Lb * U.size * nq)  # fmt: skip
            F = np.matmul(G.reshape(ni * Lb, U.size * nq), C[U].reshape(U.size * nq, n_modes))
        else:
            F = np.zeros((ni * Lb, n_modes))
        F = F.reshape(ni, Lb, n_modes)
        if live.all():
            load[inst, n0 : n0 + Lb] = F
        else:
            load[inst, n0 : n0 + Lb] = np.where(live[:, :, None], F, load[inst, n0 : n0 + Lb])


def _sdof_modal(rec, omega):
    """Each mode's exact recurrence (:func:`.packing.sdof_recurrence`) on its complex modal
    coordinate: z_n = Φ z_{n−1} + b1 F_n + b0 F_{n−1} on z = (ω q, q') (the scaling makes the
    2 x 2 eigenvector basis well conditioned) is ζ_n = μ ζ_{n−1} + g1 F_n + g0 F_{n−1} with
    (ω q, q') = 2 Re(v ζ). Returns μ, g1, g0, v (modes, 2); None for a mode whose step has
    real eigenvalues (ω_d dt a multiple of π), which is then stepped."""
    out = []
    for m in range(rec.shape[0]):
        A, B, C, D, Ap, Bp, Cp, Dp = rec[m]
        w = omega[m]
        Phi = np.array([[A, w * B], [Ap / w, Bp]])
        lam, vec = np.linalg.eig(Phi)
        if lam[0].imag == 0.0 or not np.isfinite(lam).all():
            out.append(None)
            continue
        k = 0 if lam[0].imag > 0.0 else 1
        inv = np.linalg.inv(vec)
        g1, g0 = inv[k] @ np.array([w * D, Dp]), inv[k] @ np.array([w * C, Cp])
        out.append((lam[k], g1, g0, vec[:, k]))
    return out


def modal_integrate(active, n_steps, rec, two_zeta_omega, omega2, load, q, qd, qdd):
    """The exact piecewise-linear-load recurrence of :func:`.kernels.modal_integrate` along whole
    histories: one first-order complex filter a mode (:func:`_sdof_modal`) over (instances,
    time), the same recurrence to round-off. A mode at a time, written into q, q', q'': no
    temporary of all the modes' histories (fresh memory every pass, docs/performance.md)."""
    from scipy.signal import lfilter  # its import (~0.8 s) paid only where a history is filtered

    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    n_end = n_steps[inst]
    n_max = int(n_end.max())
    omega = np.sqrt(omega2)
    live = np.arange(n_max)[None, :] < n_end[:, None]  # (ni, n)
    full = bool(live.all())
    for m, form in enumerate(_sdof_modal(rec, omega)):
        f = load[inst, :n_max, m]  # (ni, n)
        if form is None:
            qn, vn = _sdof_stepped(rec[m], f)
        else:
            mu, g1, g0, v = form
            # at rest at step 0: the initial condition cancels the filter's first output
            zeta = lfilter([g1, g0], [1.0, -mu], f, axis=1, zi=-g1 * f[:, :1])[0]
            qn = 2.0 * (v[0] * zeta).real / omega[m]
            vn = 2.0 * (v[1] * zeta).real
        qn[:, 0], vn[:, 0] = 0.0, 0.0
        an = f - two_zeta_omega[m] * vn - omega2[m] * qn
        for h, new in ((q, qn), (qd, vn), (qdd, an)):
            # only up to each instance's n_steps
            h[inst, :n_max, m] = new if full else np.where(live, new, h[inst, :n_max, m])


def _sdof_stepped(rec, f):
    """One mode's recurrence stepped along time, vectorised over instances: f (instances, n)."""
    A, B, C, D, Ap, Bp, Cp, Dp = rec
    q, v = np.zeros_like(f), np.zeros_like(f)
    for n in range(1, f.shape[1]):
        q[:, n] = A * q[:, n - 1] + B * v[:, n - 1] + C * f[:, n - 1] + D * f[:, n]
        v[:, n] = Ap * q[:, n - 1] + Bp * v[:, n - 1] + Cp * f[:, n - 1] + Dp * f[:, n]
    return q, v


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


def wheel_passage_summary(n_steps, force, flange, semi_span, window, out, rail_inputs, has_flange):
    for i in range(force.shape[0]):
        n = n_steps[i]
        P, Q = wheel_forces(force[i, :n], int(rail_inputs), semi_span, flange[i, :n] if has_flange else None)
        out[i] = passage_extremes(P, Q, window[i])


def passage_extremes(P: np.ndarray, Q: np.ndarray, window: np.ndarray) -> np.ndarray:
    """(W, 9) of :func:`.kernels.wheel_passage_summary` from one crossing's P and Q (n, W, 2)
    over each wheelset's steps ``window[w, 0]`` to ``window[w, 1]``."""
    out = np.tile(np.array([-1e300, -1e300, 1e300, 1e300, 0.0, 0.0, 0.0, 0.0, 0.0]), (P.shape[1], 1))
    for w in range(P.shape[1]):
        lo, hi = max(int(window[w, 0]), 0), min(int(window[w, 1]) + 1, P.shape[0])
        if hi > lo:
            p, q = P[lo:hi, w], Q[lo:hi, w]
            out[w, 0:2], out[w, 2:4] = p.max(axis=0), p.min(axis=0)
            out[w, 4:6] = np.abs(q).max(axis=0)
            out[w, 6:8] = derailment_ratio(p, q).max(axis=0)
            out[w, 8] = np.abs(q.sum(axis=-1)).max()
    return out


def wheel_loss_time(n_steps, force, flange, semi_span, dt, out, rail_inputs, has_flange):
    for i in range(force.shape[0]):
        F = flange[i, : n_steps[i]] if has_flange else None
        P, _ = wheel_forces(force[i, : n_steps[i]], int(rail_inputs), semi_span, F)
        out[i, ..., 0] = (P < 0.0).sum(axis=0) * dt
        out[i, ..., 1] = P.min(axis=0)
        out[i, ..., 2] = P.max(axis=0)


def wheel_history(n_steps, force, flange, semi_span, wheelsets, out, rail_inputs, has_flange):
    for i in range(force.shape[0]):
        n = n_steps[i]
        P, Q = wheel_forces(force[i, :n], int(rail_inputs), semi_span, flange[i, :n] if has_flange else None)
        out[i, :n, :, 0] = P[:, wheelsets]
        out[i, :n, :, 1] = Q[:, wheelsets]


# ---- convergence of the inter-history iteration (the twins of kernels.force_change and
# kernels.deck_change): whole histories at once, a loop over instances only where their
# lengths differ


def force_change(active, n_steps, force, force_prev, static_load, channel_group, sums, partial, block):
    """The sums over time of :func:`.kernels.force_change` in blocks of steps, into buffers
    kept between calls (:func:`_scratch`): whole-history temporaries would be fresh memory
    every pass (docs/performance.md). Each block is added onto the running sums as the block's
    first row, so that every sum still runs in step order (numpy reduces an axis that is not
    the last one row after row): the sums of the whole histories bit for bit."""
    del partial, block
    inst = np.flatnonzero(active)
    if inst.size == 0:
        return
    ni, (n_inst, n_all, nch) = inst.size, force.shape
    n_end = n_steps[inst]
    L = int(max(1, min(n_all, _CHANGE_FLOATS // (ni * nch))))
    buf = _scratch("force_change", (2, ni, L + 1, nch))
    gather = _scratch("force_change_gather", (2, ni * L * nch)) if ni < n_inst else None
    d_sum, e_sum = np.zeros((ni, nch)), np.zeros((ni, nch))
    for n0 in range(0, n_all, L):
        Lb = min(L, n_all - n0)
        d, e = (b[:, : Lb + 1] for b in buf)
        if gather is None:  # every instance: views
            F, P = force[:, n0 : n0 + Lb], force_prev[:, n0 : n0 + Lb]
        else:
            F, P = (g[: ni * Lb * nch].reshape(ni, Lb, nch) for g in gather)
            np.take(force[:, n0 : n0 + Lb], inst, axis=0, out=F, mode="clip")
            np.take(force_prev[:, n0 : n0 + Lb], inst, axis=0, out=P, mode="clip")
        np.subtract(F, P, out=d[:, 1:])  # zero past n_steps in both
        np.square(d[:, 1:], out=d[:, 1:])
        np.subtract(F, static_load, out=e[:, 1:])
        np.square(e[:, 1:], out=e[:, 1:])
        for j in np.flatnonzero(n_end < n0 + Lb):  # past n_steps: no load
            e[j, 1 + max(int(n_end[j]) - n0, 0) :] = 0.0
        d[:, 0], e[:, 0] = d_sum, e_sum
        d.sum(axis=1, out=d_sum)
        e.sum(axis=1, out=e_sum)
        if gather is None:
            P[...] = F
        else:
            force_prev[inst, n0 : n0 + Lb] = F
    onehot = (channel_group[:, None] == np.arange(3)[None, :]).astype(float)  # (C, 3)
    sums[inst, :, 0] = d_sum @ onehot
    sums[inst, :, 1] = e_sum @ onehot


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


#: instances x coarse steps x wheels of one block of the rail impedance (the shapes of every
#: mode at the wheels on the deck: 8 kB a wheel on the case study; a block's temporaries stay
#: below the 32 MB from which the C library maps every allocation afresh)
_IMPEDANCE_POSITIONS = 1 << 10


def rail_impedance(active, speed, n_steps, group_of, seg_x0, seg_x1, seg_mode, seg_coef, wheel_offset, x_front0,
                   dt, feedthrough, impedance, stride, rail_inputs):  # fmt: skip
    """:func:`.kernels.rail_impedance` over blocks of coarse steps: the shapes at the wheels on
    the deck, their squares times the feed-through summed into the modes (in wheel order)."""
    inst = np.flatnonzero(active)
    nc = int(rail_inputs)
    impedance[inst] = 0.0
    if inst.size == 0:
        return
    ni, n_coarse, n_modes, nw = inst.size, impedance.shape[1], impedance.shape[2], wheel_offset.size
    V, n_end = speed[inst], n_steps[inst]
    J = int(max(1, min(n_coarse, _IMPEDANCE_POSITIONS // (ni * nw))))
    for j0 in range(0, n_coarse, J):
        Jb = min(J, n_coarse - j0)
        n = np.arange(j0, j0 + Jb) * stride
        # the kernels' floating-point order (a wheel exactly at the end of the deck)
        x = (x_front0 + V[:, None] * n[None, :] * dt)[:, :, None] - wheel_offset[None, None, :]  # (ni, Jb, nw)
        live = n[None, :] < n_end[:, None]
        on = np.flatnonzero((x >= seg_x0[0]) & (x <= seg_x1[-1]) & live[:, :, None])
        if on.size == 0:
            continue
        i, jj, w = np.unravel_index(on, x.shape)
        modes, shapes = _rail_bridge(seg_x0, seg_x1, seg_mode, seg_coef, x.reshape(-1)[on])  # (P, K), (P, K, comp, 4)
        phi = _channel_shapes(shapes, nc)[..., 0]  # (P, K, nc)
        contrib = np.einsum("pkr,pre->pke", phi**2, feedthrough[group_of[inst[i]], w])  # (P, K, 3)
        cell = (((i * Jb + jj) * n_modes)[:, None] + modes).ravel()
        out = np.stack([np.bincount(cell, weights=contrib[..., e].ravel(), minlength=ni * Jb * n_modes)
                        for e in range(3)], axis=-1)  # fmt: skip
        impedance[inst, j0 : j0 + Jb] = out.reshape(ni, Jb, n_modes, 3)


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


# ---- external excitations (the twins of kernels.add_history, deck_add, structure_peak)


def add_history(active, n_steps, target, extra):
    for i in np.flatnonzero(active):
        n = n_steps[i]
        target[i, :n] += extra[i, :n]


def deck_add(n_steps, disp, acc, motion, peak):
    for i in range(disp.shape[0]):
        n = n_steps[i]
        disp[i, :n] += motion[i, :n, :, :, 0]
        acc[i, :n] += motion[i, :n, :, :, 1]
        peak[i, :, :, 0] = np.abs(disp[i, :n]).max(axis=0, initial=0.0)
        peak[i, :, :, 1] = np.abs(acc[i, :n]).max(axis=0, initial=0.0)


def structure_peak(n_steps, q, shapes, motion, out, has_shapes, has_motion):
    for i in range(out.shape[0]):
        n = n_steps[i]
        u = np.zeros((n, out.shape[1]))
        if has_shapes:
            u = u + q[i, :n] @ shapes.T
        if has_motion:
            u = u + motion[i, :n]
        out[i] = np.abs(u).max(axis=0, initial=0.0)
