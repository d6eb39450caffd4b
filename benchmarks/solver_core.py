"""Cost of the solver core: measured rates, counted flops and bytes, end-to-end wall times.

    python benchmarks/solver_core.py [rates] [count] [case-study] [options]

Sections (any of them, in this order; none named: all three):

rates
    Instance-steps per second (an instance-step: one time step of one crossing, all the
    iterations of the inter-history loop included) of the Taichi batch (``init("cpu")``), the
    numpy batch (``init("numpy")``) and the reference solver (one instance, best of three,
    ``OPENBLAS_NUM_THREADS=1``; its rate applies to any batch size) on the 3D 16-car case of
    ``throughput.bridge_config`` (CRH380BL, 3 x 31.5 m spans on rigid bearings) at the batch
    sizes ``--batches``: shared speeds (every instance at 300 km/h, each its own irregularity
    sample) and distinct speeds (linspace 200-400 km/h).
count
    Flops and bytes per car-step of the 3D vehicle pass, counted from the packed operators
    (nonzeros of W, Z and the car-body rows) and the kernels' arithmetic, with the rail's
    active modes and the time the wheelsets spend on the bridge measured from the crossing
    plan; the bridge passes per instance-step; then, from a measured Taichi rate, GFLOP/s and
    GB/s against the machine's peak. For the benchmark case and the case study
    (examples/crh380bl-10x32m.toml: 10 spans on piers, 80 modes, 1 ms).
case-study
    End-to-end wall time of ``tbi-check`` on the bundled example at 41 speeds (200-400 km/h,
    step 5) with this tree; with ``--baseline-4`` also the 4-speed comparison against the
    ``tbi-check`` of another install (``--baseline-cli``: e.g. commit e85b033 installed into
    its own venv with ``pip install .`` from a worktree), run alternately A/B.

``--quick``: a smoke run (batches 1 4, 3 spans, few speeds). Not part of the test suite; the
figures are of one run on one machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# the environment the command-line runs of case-study get: as the user had it, not with the
# single-thread OpenBLAS setting below (the CLI is timed as a user runs it)
_USER_ENV = dict(os.environ)
# the reference's dense solve of a few hundred unknowns a step is fastest on one OpenBLAS
# thread; set before numpy loads (as benchmarks/throughput.py does)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
EXAMPLE = ROOT / "examples" / "crh380bl-10x32m.toml"
sys.path.insert(0, str(HERE))
from throughput import bridge_config  # noqa: E402

CURRENT_CLI = ROOT / ".venv" / "bin" / "tbi-check"
BASELINE_COMMIT = "e85b033"  # what the baseline install is assumed to be (its config differences)
MAXIMA = ("wheel_force_z_max", "wheel_unloading_rate_max", "derailment_coefficient_max", "wheelset_lateral_force_max",
          "carbody_acc_z_max", "carbody_acc_y_max", "deck_disp_z_max", "deck_disp_y_max", "deck_acc_z_max",
          "deck_acc_y_max")

# ---------------------------------------------------------------------------------------------
# arithmetic of the kernels, counted from tbi_taichi/solver/kernels.py (f64 flops: add, sub,
# mul, div each 1, a multiply-add 2; compares, abs, max, floor and integer work not counted).
# Where a kernel computes a component its caller never reads (the compiler drops it), it is
# not counted.

#: wheel position x = x_front0 + V n dt - offset
POSITION_FLOPS = 4
#: _profile: f = (x - x0)/dx (2, shared by the 12 calls), a = f - k (1, shared), then
#: (1 - a) v_k + a v_{k+1} (4) a call; 12 calls a wheelset (4 channels x 3 derivative orders)
PROFILE_SHARED_FLOPS = 3
PROFILE_FLOPS = 4
PROFILES_A_WHEELSET = 12
#: _rail_3d around the interpolations: V * (4 channels), V*V (1) * (4), roll_scale * (3)
RAIL_IRR_SCALE_FLOPS = 4 + 1 + 4 + 3
#: _rail_cubics (rail_motion, once a rail segment and step for the wheelsets on it): a mode of
#: the rail table by mode (kernels.mode_table: every kept mode, zero where it misses the
#: segment), components (3 in 3D, 1 vertical) x 4 coefficients x (q, q', q'') multiply-adds;
#: a mode that moves the rail in z alone (PackedBridge.n_vertical) takes the z component only
CUBICS_MADDS_PER_MODE = {4: 36, 1: 12}
CUBICS_MADDS_PER_VERTICAL_MODE = 12
CUBICS_MODAL_LOADS_PER_MODE = 3  # q, q', q''
#: one cubic c0 + c1 x + c2 x^2 + c3 x^3 at xl: value 6, first derivative 6, second 4, third 1
CUBIC_DERIV_FLOPS = (6, 6, 4, 1)
#: _moving_rail: [a, b + V a', c + 2 V b' + V^2 a''] on top of the cubics it reads: 2 + 6
MOVING_RAIL_COMBINE_FLOPS = 8


def moving_rail_flops(order: int) -> int:
    """_moving_rail of a channel whose shape is the ``order``-th x-derivative: the derivatives
    of the three cubics (of q, q', q'') it reads, and the chain-rule combination."""
    d = CUBIC_DERIV_FLOPS
    a = d[order] + d[order + 1] + d[order + 2]  # cubic of q: value and two derivatives
    b = d[order] + d[order + 1]  # of q'
    c = d[order]  # of q''
    return a + b + c + MOVING_RAIL_COMBINE_FLOPS


#: rail_motion's cubic evaluation a wheelset on the bridge (3D: z, roll, y of order 0, yaw of
#: order 1; vertical: z), with xl = x - x0 (1)
MOVING_RAIL_FLOPS = {4: 3 * moving_rail_flops(0) + moving_rail_flops(1) + 1, 1: moving_rail_flops(0) + 1}
#: Newmark update a free DOF: an = a0 (x_new - x) - a2 x' - x'' (5), x' += 0.5 dt (x'' + an) (3)
NEWMARK_FLOPS = 8
#: flange contact a wheelset (only cars with it): predictor gap d (8), force (2), rail loads (3)
FLANGE_FLOPS = 13
#: modal_load a wheelset on the bridge: its loads onto the segment's cubic coefficients
#: (_moments: xl 1, powers 2, z and rx 8 each, y 16 with the yaw's slope powers 2; vertical: xl
#: 1, powers 2, z 8)
MOMENTS_FLOPS = {4: 1 + 2 + 8 + 8 + 16 + 2, 1: 1 + 2 + 8}
#: modal_load a segment run (the wheelsets on one segment at a step) and mode of the rail table
#: by mode: a component 4 multiplies and 3 additions, one more to add it to the load
SPREAD_FLOPS_PER_MODE = {4: 3 * 8, 1: 8}
SPREAD_FLOPS_PER_VERTICAL_MODE = 8
#: modal_integrate a mode-step: q (7), q' (7), q'' = F - 2 zeta omega q' - omega^2 q (4)
MODAL_INTEGRATE_FLOPS = 18
#: deck_change a point, direction and mode: u += phi q, a += phi q''
DECK_FLOPS_PER_MODE = 4
#: force_change a rail-load channel: d = F - F_prev, e = F - F_static, two multiply-adds
FORCE_CHANGE_FLOPS = 6
#: impedance_update a mode-step: aq 5, av 5, coef 10, rhs 10, d 1, q 2, q' 2, load 1
IMPEDANCE_UPDATE_FLOPS = 36
RELAXED_UPDATE_FLOPS = 3
#: rail_impedance (once a batch, one step in IMPEDANCE_STRIDE) a wheelset and mode: the shapes
#: (24) and the 3 x (3 + 11) feed-through products
RAIL_IMPEDANCE_FLOPS = 24 + 3 * 14

F8, I4 = 8, 4  # bytes of a float64, an int32
#: a stored nonzero of a row-compressed operator: value, column index, the state entry it reads
NNZ_BYTES = (F8 + I4, F8)  # (operator, state)


# ---------------------------------------------------------------------------------------------
# machine


def cpu_info() -> dict:
    """CPU model, usable cores, clock and the f64 flops a cycle a core its flags allow."""
    text = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    model = next(iter(re.findall(r"^model name\s*:\s*(.+)$", text, re.M)), "unknown")
    flags = set(next(iter(re.findall(r"^flags\s*:\s*(.+)$", text, re.M)), "").split())
    mhz, source = None, None
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        m = re.search(r"^CPU max MHz:\s*([\d.]+)", out, re.M)
        if m:
            mhz, source = float(m.group(1)), "lscpu CPU max MHz"
    except (OSError, subprocess.SubprocessError):
        pass
    if mhz is None:
        m = re.search(r"@\s*([\d.]+)\s*GHz", model)
        if m:
            mhz, source = 1e3 * float(m.group(1)), "model name"
    if mhz is None:
        vals = [float(v) for v in re.findall(r"^cpu MHz\s*:\s*([\d.]+)", text, re.M)]
        if vals:
            mhz, source = max(vals), "/proc/cpuinfo cpu MHz (no max MHz reported)"
    if mhz is None:
        mhz, source = float("nan"), "unknown"
    if "avx512f" in flags:
        per_cycle, simd = 32, "AVX-512 (8 f64 lanes), 2 FMA units assumed: 32 f64 flops/cycle"
    elif "avx2" in flags and "fma" in flags:
        per_cycle, simd = 16, "AVX2 with FMA (4 f64 lanes), 2 FMA units assumed: 16 f64 flops/cycle"
    elif "avx" in flags:
        per_cycle, simd = 8, "AVX without FMA: 8 f64 flops/cycle"
    else:
        per_cycle, simd = 4, "SSE2: 4 f64 flops/cycle"
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return dict(model=model, cores=cores, mhz=mhz, mhz_source=source, per_cycle=per_cycle, simd=simd,
                peak=cores * mhz / 1e3 * per_cycle,
                # scalar f64 code (one lane), still two FMA units: 4 flops/cycle
                scalar_peak=cores * mhz / 1e3 * 4)


def memory_bandwidth(nbytes: int = 1 << 30, repeats: int = 3) -> dict:
    """GB/s of a numpy copy of an ``nbytes`` float64 array (read + write counted), on one
    thread and on every usable core (the array cut into one slice a core), best of ``repeats``."""
    n = nbytes // 8
    src = np.ones(n)
    dst = np.empty_like(src)
    np.copyto(dst, src)  # fault the pages in
    one = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        one.append(time.perf_counter() - t0)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    edges = np.linspace(0, n, cores + 1).astype(int)
    parts = [(dst[a:b], src[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    many = []
    with ThreadPoolExecutor(cores) as pool:
        for _ in range(repeats):
            t0 = time.perf_counter()
            list(pool.map(lambda p: np.copyto(*p), parts))
            many.append(time.perf_counter() - t0)
    del src, dst
    gb_one, gb_all = 2 * nbytes / min(one) / 1e9, 2 * nbytes / min(many) / 1e9
    return dict(bytes=nbytes, one=gb_one, all=gb_all, best=max(gb_one, gb_all), cores=cores)


# ---------------------------------------------------------------------------------------------
# cases


def bench_models(args, samples: int):
    from tbi_taichi.assessment import build_models
    from tbi_taichi.config import load_config

    raw = bridge_config(args.spans, args.time_step, args.piers, "3d")
    raw["irregularity"]["samples"] = samples
    cfg = load_config(raw)
    return cfg, build_models(cfg)


def case_study_models():
    from tbi_taichi.assessment import build_models
    from tbi_taichi.config import load_config

    cfg = load_config(EXAMPLE)
    return cfg, build_models(cfg)


def request(cfg, models, speeds, profile_of, *, keep=False, cars=(), wheelsets=(), tolerance=None):
    from tbi_taichi.solver.interhistory import BatchRequest

    a = cfg.analysis
    return BatchRequest(train=models.train, bridge=models.bridge, profiles=models.profiles,
                        speeds=np.asarray(speeds, float), profile_of=np.asarray(profile_of), time_step=a.time_step,
                        approach_length=a.approach_length, tolerance=a.tolerance if tolerance is None else tolerance,
                        max_iterations=a.max_iterations, acceleration=a.acceleration, keep_histories=keep,
                        history_cars=list(cars), history_wheelsets=list(wheelsets))


def timed_solve(req, backend):
    from tbi_taichi.solver.interhistory import solve_batch

    t0 = time.perf_counter()
    res = solve_batch(req, backend)
    wall = time.perf_counter() - t0
    return dict(wall=wall, steps=int(res.n_steps.sum()), rate=res.n_steps.sum() / wall,
                iterations=float(res.iterations.mean()), converged=float(np.mean(res.converged)),
                speeds=np.asarray(req.speeds, float))


def table(header: list[str], rows: list[list], fmt: list[str] | None = None) -> str:
    """A plain text table, right-aligned, first column left-aligned."""
    fmt = fmt or ["{}"] * len(header)
    cells = [[f.format(v) if not (isinstance(v, float) and math.isnan(v)) else "-" for f, v in zip(fmt, r, strict=True)]
             for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(header)]
    out = ["  ".join(h.ljust(w) if i == 0 else h.rjust(w) for i, (h, w) in enumerate(zip(header, widths, strict=True)))]
    out.append("  ".join("-" * w for w in widths))
    for c in cells:
        out.append("  ".join(v.ljust(w) if i == 0 else v.rjust(w) for i, (v, w) in enumerate(zip(c, widths, strict=True))))
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# rates


def run_rates(args) -> dict:
    from tbi_taichi.solver.backend import init
    from tbi_taichi.solver.crossing import plan_crossing
    from tbi_taichi.solver.reference import solve_reference

    n_max = max(args.batches + (args.numpy_batches or []))
    samples = args.samples or n_max
    cfg, models = bench_models(args, samples)
    a = cfg.analysis
    train, bridge, dt = models.train, models.bridge, a.time_step
    shared_v = 300.0 / 3.6

    def speeds_of(kind: str, n: int) -> np.ndarray:
        return np.full(n, shared_v) if kind == "shared" else np.linspace(200.0, 400.0, n) / 3.6

    n300 = plan_crossing(shared_v, dt, train.length_over_axles, bridge.x_extent, a.approach_length).n_steps
    print(f"case: {train.name} ({train.n_cars} cars, {train.n_wheelsets} wheelsets, 3D), {args.spans} x 31.5 m spans"
          f"{' on piers' if args.piers else ' on rigid bearings'}, {bridge.n_modes} modes, dt = {dt} s, "
          f"{n300} steps per crossing at 300 km/h, {samples} irregularity samples; tolerance {a.tolerance:g}, "
          f"acceleration {a.acceleration}, max {a.max_iterations} iterations; {os.cpu_count()} cores")
    print("shared: every instance at 300 km/h, sample i % samples; distinct: linspace 200-400 km/h, sample i % samples")

    results: dict = {"taichi": {}, "numpy": {}, "reference": None, "iter": {}}
    backend = init("cpu", "f64")
    t0 = time.perf_counter()
    timed_solve(request(cfg, models, speeds_of("shared", 1), [0]), backend)  # compile, outside the timing
    print(f"{backend.describe()}: warm-up (compile or load the offline cache) {time.perf_counter() - t0:.1f} s")
    for kind in ("shared", "distinct"):
        for n in args.batches:
            r = timed_solve(request(cfg, models, speeds_of(kind, n), np.arange(n) % samples), backend)
            results["taichi"][kind, n] = r
            print(f"  taichi {kind:8} batch {n:4}: {r['wall']:8.2f} s, {r['rate']:12,.0f} inst-steps/s, "
                  f"{r['iterations']:.2f} iterations", flush=True)
    np_backend = init("numpy", "f64")
    for kind in ("shared", "distinct"):
        for n in args.numpy_batches if args.numpy_batches is not None else args.batches:
            r = timed_solve(request(cfg, models, speeds_of(kind, n), np.arange(n) % samples), np_backend)
            results["numpy"][kind, n] = r
            print(f"  numpy  {kind:8} batch {n:4}: {r['wall']:8.2f} s, {r['rate']:12,.0f} inst-steps/s, "
                  f"{r['iterations']:.2f} iterations", flush=True)
    if not args.skip_reference:
        walls = []
        for _ in range(args.reference_repeats):
            t0 = time.perf_counter()
            solve_reference(train, bridge, models.profiles[0], shared_v, dt, a.approach_length)
            walls.append(time.perf_counter() - t0)
        results["reference"] = n300 / min(walls)
        print(f"  reference (coupled Newmark, one instance, 300 km/h, best of {args.reference_repeats}): "
              f"{min(walls):.2f} s, {results['reference']:,.0f} inst-steps/s "
              f"(OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')})", flush=True)

    ref = results["reference"] or float("nan")
    rows = []
    sizes = sorted(set(args.batches) | set(args.numpy_batches or []))
    for kind in ("shared", "distinct"):
        for n in sizes:
            ti_r = results["taichi"].get((kind, n))
            np_r = results["numpy"].get((kind, n))
            t = ti_r["rate"] if ti_r else float("nan")
            p = np_r["rate"] if np_r else float("nan")
            it = ti_r["iterations"] if ti_r else (np_r["iterations"] if np_r else float("nan"))
            itn = np_r["iterations"] if np_r else float("nan")
            rows.append([kind, n, t, p, ref, it, itn, t / p, t / ref, p / ref])
    print()
    print("instance-steps per second (all iterations included); the reference's rate applies to any batch size")
    print(table(["speeds", "batch", "taichi", "numpy", "reference", "iter ti", "iter np", "ti/np", "ti/ref", "np/ref"], rows,
                ["{}", "{}", "{:,.0f}", "{:,.0f}", "{:,.0f}", "{:.2f}", "{:.2f}", "{:.1f}", "{:.1f}", "{:.1f}"]))
    print()
    return results


# ---------------------------------------------------------------------------------------------
# count


def occupancy(packed_bridge, wheel_offset, car_wheel0, speeds, dt, train_length, extent, approach) -> dict:
    """From the crossing plan: the fraction of wheelset-steps on the bridge (on a rail segment,
    as the kernels' _segment finds it) and the mean number of active modes of the segment under
    an occupied wheelset, weighted by the steps spent there; averaged over ``speeds``."""
    from tbi_taichi.solver.crossing import plan_crossing

    x0, x1 = packed_bridge.seg_x0, packed_bridge.seg_x1
    active = (packed_bridge.seg_mode >= 0).sum(axis=1)
    on_total = steps_total = runs_total = 0
    modes_total = 0.0
    for v in np.unique(np.asarray(speeds, float)):
        c = plan_crossing(float(v), dt, train_length, extent, approach)
        weight = int(np.sum(np.asarray(speeds) == v))
        x = c.x_front0 + v * np.arange(c.n_steps)[:, None] * dt - wheel_offset[None, :]
        on = (x >= x0[0]) & (x <= x1[-1])
        s = np.searchsorted(x0, x[on], side="right") - 1
        on_total += weight * int(on.sum())
        steps_total += weight * x.size
        modes_total += weight * float(active[s].sum())
        # segment runs: wheelsets one after another on one segment share its modal sums
        seg = np.where(on, np.searchsorted(x0, x, side="right") - 1, -1)
        runs_total += weight * int(((seg[:, 1:] != seg[:, :-1]) & (seg[:, 1:] >= 0)).sum() + (seg[:, 0] >= 0).sum())
    n_inst_steps = steps_total / wheel_offset.size
    return dict(on=on_total / steps_total, modes=modes_total / max(on_total, 1), k_max=int(packed_bridge.seg_mode.shape[1]),
                n_seg=int(x0.size), n_modes=packed_bridge.n_modes, n_vertical=packed_bridge.n_vertical,
                runs=runs_total / n_inst_steps, resumed=resumed_fraction(packed_bridge, wheel_offset, car_wheel0, speeds, dt,
                                                                        train_length, extent, approach))


def resumed_fraction(packed_bridge, wheel_offset, car_wheel0, speeds, dt, train_length, extent, approach) -> float:
    """The fraction of its car-steps a vehicle pass after the first runs: every car resumes at
    the first step of its wheelsets' rail-motion windows (kernels.vehicle_pass, ``resume``)."""
    from tbi_taichi.solver.crossing import plan_crossing
    from tbi_taichi.solver.packing import rail_windows

    run = total_steps = 0
    for v in np.asarray(speeds, float):
        c = plan_crossing(float(v), dt, train_length, extent, approach)
        first, _ = rail_windows([v], [c.n_steps], float(packed_bridge.seg_x0[0]), float(packed_bridge.seg_x1[-1]),
                                wheel_offset, c.x_front0, dt)
        start = np.minimum.reduceat(first, car_wheel0, axis=1)
        run += int((c.n_steps - start).sum())
        total_steps += c.n_steps * start.size
    return run / total_steps


def car_step_counts(pt, occ: dict, kept_car_fraction: float) -> dict:
    """Flops and bytes per car-step of the memory kernel (_vehicle_pass_local), averaged over
    the cars of the train at every speed group. Bytes by kind: ``op`` (the tables every
    instance shares: the cars' operators, the rail table's segments, mode rows and
    coefficients), ``state`` (the thread's own stacked state), ``io`` (per instance: its
    irregularity sample, its modal histories, its outputs)."""
    m = pt.mats
    nc = pt.rail_inputs
    nf = m["W"].shape[1]
    types = pt.car_op.ravel()
    nw = pt.nwheel[types].astype(float)
    rows_z = nw * nc
    nnz_r = m["R_ptr"][types, nf].astype(float)
    n0 = m["A_b0"].shape[1]
    blk = float(n0 * n0 + (nf - n0) ** 2)
    nnz_z = m["Z_ptr"][types, (pt.nwheel[types] * nc)].astype(float)
    nnz_b = m["body_acc_ptr"][types, 6].astype(float)
    c: dict = {}

    def add(name, flops, op=0.0, state=0.0, io=0.0):
        c[name] = dict(flops=float(np.mean(flops)), op=float(np.mean(op)), state=float(np.mean(state)), io=float(np.mean(io)))

    # car's sparse step
    # Newmark in effective-load form: w, z (5 flops a DOF), r = R s', x_new = A r by A's blocks
    add("R x s' (effective load)", 2 * nnz_r + 5 * nf, op=nnz_r * NNZ_BYTES[0] + nf * 2 * I4,
        state=nnz_r * NNZ_BYTES[1] + nf * 5 * F8)
    add("A x r (x_new, dense blocks)", np.full_like(nnz_r, 2 * blk), op=np.full_like(nnz_r, blk * F8 + nf * I4),
        state=np.full_like(nnz_r, 2 * nf * F8))
    # Newmark: reads x_new, x, x', x'' and writes x, x', x'' of the thread's state
    add("Newmark update", np.full_like(nnz_r, NEWMARK_FLOPS * nf), state=np.full_like(nnz_r, 7 * F8 * nf))
    add("Z x s + static (rail loads)", 2 * nnz_z + rows_z,
        op=nnz_z * NNZ_BYTES[0] + rows_z * (2 * I4 + F8), state=nnz_z * NNZ_BYTES[1])
    add("car-body rows", 2 * nnz_b, op=nnz_b * NNZ_BYTES[0] + 6 * 2 * I4, state=nnz_b * NNZ_BYTES[1])
    # rail: the irregularity under every wheelset (on the bridge or not)
    irr_flops = POSITION_FLOPS + PROFILE_SHARED_FLOPS + PROFILES_A_WHEELSET * PROFILE_FLOPS + RAIL_IRR_SCALE_FLOPS
    add("rail: irregularity (12 interp.)", nw * irr_flops,
        op=nw * 4 * F8,  # wheel_offset; the segment search's seg_x0[0], seg_x1[-1], seg_x0[k + 1]
        state=nw * 3 * nc * F8,  # the rail inputs written into s
        io=nw * PROFILES_A_WHEELSET * 2 * F8)  # two grid values an interpolation
    # rail: the bridge's part added from rail_motion's table (every wheelset, zero off the bridge)
    add("rail: bridge part (rail_motion's table)", nw * 3 * nc, io=nw * 3 * nc * F8)
    out_io = rows_z * F8 + kept_car_fraction * 6 * F8
    flange = pt.flange
    if flange:
        add("flange contact", nw * (FLANGE_FLOPS + 2 * nf), op=nw * nf * F8, state=nw * 6 * F8)
        out_io = out_io + nw * F8
    add("output writes", np.zeros_like(nw), io=out_io)
    return c


def bridge_step_counts(pt, occ: dict, n_points: int) -> dict:
    """Flops and bytes per instance-step of the passes outside the vehicle pass, each for one
    execution (the caller multiplies by how often an iteration runs it)."""
    nc = pt.rail_inputs
    nwh = pt.n_wheels
    nm = occ["n_modes"]
    nv = occ["n_vertical"] if nc == 4 else 0  # vertical models: every mode is z alone already
    on_w = nwh * occ["on"]
    runs = occ["runs"]
    ncomp = 3 if nc == 4 else 1
    cubics = nv * CUBICS_MADDS_PER_VERTICAL_MODE + (nm - nv) * CUBICS_MADDS_PER_MODE[nc]
    spread = nv * SPREAD_FLOPS_PER_VERTICAL_MODE + (nm - nv) * SPREAD_FLOPS_PER_MODE[nc]
    table = (nv + (nm - nv) * ncomp) * 4 * F8  # the table's coefficients a segment run reads
    search = math.ceil(math.log2(max(occ["n_seg"], 2)))
    c = {
        "rail_motion": dict(flops=nwh * POSITION_FLOPS + runs * 2 * cubics + on_w * MOVING_RAIL_FLOPS[nc],
                            # wheel_offset and the bridge-extent test a wheelset, the binary search and
                            # seg_x0[s] on the bridge; a segment run, the table's coefficients a mode
                            op=nwh * 3 * F8 + on_w * (search + 1) * F8 + runs * table,
                            state=0.0,
                            # q, q', q'' a run and mode; u, u', u'' of every rail input written
                            io=runs * nm * CUBICS_MODAL_LOADS_PER_MODE * F8 + nwh * 3 * nc * F8),
        "modal_load": dict(flops=nwh * POSITION_FLOPS + on_w * MOMENTS_FLOPS[nc] + runs * spread,
                           # wheel_offset and the bridge-extent test a wheelset, the binary search and
                           # seg_x0[s] on the bridge; a segment run, the table's coefficients a mode
                           op=nwh * 3 * F8 + on_w * (search + 1) * F8 + runs * table,
                           # the step's loads summed in the thread's own block of modes
                           state=runs * nm * 2 * F8,
                           # the rail loads of a wheelset on the bridge; the step's loads written once
                           io=on_w * nc * F8 + nm * F8),
        "modal_integrate": dict(flops=nm * MODAL_INTEGRATE_FLOPS, op=nm * 10 * F8, state=0.0, io=nm * 4 * F8),
        "deck_change": dict(flops=n_points * 2 * nm * DECK_FLOPS_PER_MODE, op=n_points * 2 * nm * F8, state=0.0,
                            io=n_points * 2 * (nm * 2 * F8 + 4 * F8)),
        "force_change": dict(flops=pt.n_inputs * FORCE_CHANGE_FLOPS, op=pt.n_inputs * (F8 + I4), state=0.0,
                             io=pt.n_inputs * 3 * F8),
        "impedance_update": dict(flops=nm * IMPEDANCE_UPDATE_FLOPS, op=nm * 10 * F8, state=0.0, io=nm * 4 * F8),
        "relaxed_update": dict(flops=nm * RELAXED_UPDATE_FLOPS, op=0.0, state=0.0, io=nm * 3 * F8),
        "rail_impedance": dict(flops=on_w * occ["modes"] * RAIL_IMPEDANCE_FLOPS / 8,
                               op=on_w * occ["modes"] * 12 * F8 / 8, state=0.0, io=nm * 3 * F8 / 8),
    }
    return c


def passes_per_iteration(k: float, resumed: float = 1.0) -> dict:
    """How many times each pass runs over an instance that takes k iterations
    (interhistory.solve_batch): the rigid-bridge vehicle pass and one a loop iteration, those
    over the fraction ``resumed`` of the steps (each car from where it reaches the bridge); the rail
    motion under the wheelsets before every vehicle pass but the rigid bridge's; the modes
    under the rigid pass's loads, then in every iteration under its vehicle pass's loads (the
    deck's, with its deck change) and, from the second, under its input (2k modal
    integrations, k + 1 deck changes); an update between iterations (the impedance step); the
    rail impedance once a batch."""
    return {"vehicle": 1 + k * resumed, "rail_motion": k, "modal_load": k + 1, "force_change": k + 1, "modal_integrate": 2 * k,
            "deck_change": k + 1, "impedance_update": max(k - 1, 0), "relaxed_update": 0, "rail_impedance": 1}


def total(d: dict) -> dict:
    return {k: sum(v[k] for v in d.values()) for k in ("flops", "op", "state", "io")}


def nbytes(v: dict) -> float:
    return v["op"] + v["state"] + v["io"]


def print_counts(label: str, pt, occ, n_points, kept, rate_src: list[tuple[str, float, float]], machine, bw) -> dict:
    car = car_step_counts(pt, occ, kept)
    br = bridge_step_counts(pt, occ, n_points)
    n_cars = pt.n_cars
    print(f"== {label}")
    print(f"packed: {n_cars} cars of {int(pt.car_op.max()) + 1} operator sets, {pt.mats['W'].shape[1]} free DOF, "
          f"{pt.n_wheels} wheelsets x {pt.rail_inputs} rail inputs; nonzeros a car (mean): "
          f"W {np.mean(np.count_nonzero(pt.mats['W'][pt.car_op.ravel()], axis=(1, 2))):.0f} of {pt.mats['W'].shape[1] * pt.mats['W'].shape[2]}, "
          f"Z {np.mean(pt.mats['Z_ptr'][pt.car_op.ravel(), -1]):.0f} of {pt.mats['Z'].shape[1] * pt.mats['Z'].shape[2]}, "
          f"car-body {np.mean(pt.mats['body_acc_ptr'][pt.car_op.ravel(), -1]):.0f} of {6 * pt.mats['W'].shape[1]}")
    print(f"rail: {occ['n_modes']} kept modes, {occ['n_seg']} segments of up to {occ['k_max']} modes; a wheelset is "
          f"on the bridge {100 * occ['on']:.1f} % of the steps, under it {occ['modes']:.1f} active modes (mean); "
          f"{occ['runs']:.1f} segment runs an instance-step; {n_points} output point(s); {occ['n_vertical']} modes move "
          f"the rail in z alone; a pass after the first runs {100 * occ['resumed']:.1f} % of the car-steps")
    cs = total(car)
    rows = [[k, v["flops"], v["op"], v["state"], v["io"], 100 * v["flops"] / cs["flops"]] for k, v in car.items()]
    rows.append(["car-step total", cs["flops"], cs["op"], cs["state"], cs["io"], 100.0])
    print("per car-step (one car, one time step of the vehicle pass); bytes: shared = the tables every instance reads (the cars' "
          "operators, the rail table), state = the thread's stacked state, io = per-instance data (irregularity, "
          "modal histories, outputs)")
    print(table(["part", "flops", "B shared", "B state", "B io", "% flops"], rows,
                ["{}", "{:,.0f}", "{:,.0f}", "{:,.0f}", "{:,.0f}", "{:.1f}"]))
    veh = {k: v * n_cars for k, v in cs.items()}
    it_rows = [[f"vehicle pass (x {n_cars} cars)", veh["flops"], veh["op"], veh["state"], veh["io"]]]
    it_rows += [[k, v["flops"], v["op"], v["state"], v["io"]] for k, v in br.items()]
    print("per instance-step, one execution of each pass (rail_impedance: once a batch, one step in 8)")
    print(table(["pass", "flops", "B shared", "B state", "B io"], it_rows, ["{}", "{:,.0f}", "{:,.0f}", "{:,.0f}", "{:,.0f}"]))
    # an iteration's vehicle pass resumes every car where it reaches the bridge
    per_iter = {k: occ["resumed"] * veh[k] + br["rail_motion"][k] + br["modal_load"][k] + br["force_change"][k] + 2 * br["modal_integrate"][k]
                + br["deck_change"][k] + br["impedance_update"][k] for k in veh}
    print(f"one iteration (rail motion, vehicle pass, modal loads, force change, bridge pass, update) per instance-step: "
          f"{per_iter['flops']:,.0f} flops, {nbytes(per_iter):,.0f} B ({per_iter['io']:,.0f} B io); "
          f"vehicle pass {100 * occ['resumed'] * veh['flops'] / per_iter['flops']:.1f} % of the flops")
    # where the flops of an iteration go
    sparse = sum(car[k]["flops"] for k in ("R x s' (effective load)", "A x r (x_new, dense blocks)", "Newmark update", "Z x s + static (rail loads)",
                                            "car-body rows")) * n_cars * occ["resumed"]
    rail_modal = br["rail_motion"]["flops"]
    irr = car["rail: irregularity (12 interp.)"]["flops"] * n_cars * occ["resumed"]
    print(f"  an iteration's flops: car's sparse step {100 * sparse / per_iter['flops']:.1f} %, modal rail interpolation "
          f"{100 * rail_modal / per_iter['flops']:.1f} %, irregularity {100 * irr / per_iter['flops']:.1f} %, modal loads "
          f"{100 * br['modal_load']['flops'] / per_iter['flops']:.1f} %, bridge pass + update + force change "
          f"{100 * (br['modal_integrate']['flops'] + br['deck_change']['flops'] + br['impedance_update']['flops'] + br['force_change']['flops']) / per_iter['flops']:.1f} %")
    out_rows = []
    for name, rate, k in rate_src:
        runs = passes_per_iteration(k, occ["resumed"])
        inst = {key: runs["vehicle"] * veh[key] + sum(runs[p] * br[p][key] for p in br) for key in veh}
        gf = inst["flops"] * rate / 1e9
        gb = nbytes(inst) * rate / 1e9
        gio = inst["io"] * rate / 1e9
        out_rows.append([name, k, inst["flops"], nbytes(inst), inst["io"], rate, gf, 100 * gf / machine["peak"],
                         100 * gf / machine["scalar_peak"], gb, gio, 100 * gio / bw["best"]])
    print("per instance-step, all iterations (k: mean iterations of the measured run) and from the measured Taichi rate")
    print(table(["run", "k", "flops", "bytes", "B io", "inst-steps/s", "GFLOP/s", "% peak", "% scalar", "GB/s", "GB/s io",
                 "% bw"], out_rows,
                ["{}", "{:.2f}", "{:,.0f}", "{:,.0f}", "{:,.0f}", "{:,.0f}", "{:.2f}", "{:.2f}", "{:.1f}", "{:.1f}", "{:.2f}",
                 "{:.1f}"]))
    print()
    return dict(car=car, bridge=br, per_iter=per_iter)


def run_count(args, rates: dict | None) -> None:
    from tbi_taichi.solver.backend import init
    from tbi_taichi.solver.packing import pack_bridge, pack_train

    machine = cpu_info()
    print(f"machine: {machine['model']}, {machine['cores']} cores, {machine['mhz']:.0f} MHz ({machine['mhz_source']})")
    print(f"peak f64: {machine['cores']} cores x {machine['mhz'] / 1e3:.2f} GHz x {machine['per_cycle']} flops/cycle = "
          f"{machine['peak']:.1f} GFLOP/s ({machine['simd']}); scalar f64 code with 2 FMA units: 4 flops/cycle = "
          f"{machine['scalar_peak']:.1f} GFLOP/s ('% scalar')")
    bw = memory_bandwidth(args.bw_bytes)
    print(f"memory bandwidth (numpy copy of {bw['bytes'] / 2**30:.2f} GiB, read + write counted, best of 3): "
          f"{bw['one']:.1f} GB/s on 1 thread, {bw['all']:.1f} GB/s on {bw['cores']} threads ('% bw': of the larger, "
          f"{bw['best']:.1f} GB/s)")
    print("bytes are those the kernels touch: the shared tables and the thread's state can stay in cache, the io "
          "bytes are an upper bound of what comes from memory (the cars of an instance read the same modal histories)")
    print()
    backend = init("cpu", "f64")

    # the benchmark case
    samples = args.samples or max(args.batches)
    cfg, models = bench_models(args, samples)
    a = cfg.analysis
    src = []
    if rates and rates["taichi"]:
        for kind in ("shared", "distinct"):
            sizes = [n for (k, n) in rates["taichi"] if k == kind]
            if sizes:
                r = rates["taichi"][kind, max(sizes)]
                src.append((f"taichi {kind} batch {max(sizes)}", r["rate"], r["iterations"], r["speeds"]))
    else:
        n = args.count_batch
        timed_solve(request(cfg, models, [300 / 3.6], [0]), backend)  # compile
        for kind, speeds in (("shared", np.full(n, 300 / 3.6)), ("distinct", np.linspace(200.0, 400.0, n) / 3.6)):
            r = timed_solve(request(cfg, models, speeds, np.arange(n) % samples), backend)
            src.append((f"taichi {kind} batch {n}", r["rate"], r["iterations"], speeds))
    for name, rate, k, speeds in src:
        pt = pack_train([models.train.at_speed(float(v)) for v in np.unique(speeds)], a.time_step)
        pb = pack_bridge(models.bridge, 0, pt.rail_inputs)
        occ = occupancy(pb, pt.wheel_offset, pt.car_wheel0, speeds, a.time_step, models.train.length_over_axles,
                        models.bridge.x_extent, a.approach_length)
        print_counts(f"benchmark case ({args.spans} spans{' on piers' if args.piers else ''}, dt {a.time_step} s): {name}",
                     pt, occ, len(models.bridge.points), 0.0, [(name, rate, k)], machine, bw)

    # the case study: its own settings (tolerance, histories of the kept car and wheelset)
    cfg, models = case_study_models()
    a = cfg.analysis
    n = args.case_batch
    speeds = np.linspace(200.0, 400.0, n) / 3.6 if n > 1 else np.array([300 / 3.6])
    cars = [c - 1 for c in cfg.outputs.cars]
    wheelsets = [w - 1 for w in cfg.outputs.wheelsets]
    keep = bool(cfg.outputs.histories)
    r = timed_solve(request(cfg, models, speeds, np.zeros(n, int), keep=keep, cars=cars, wheelsets=wheelsets), backend)
    pt = pack_train([models.train.at_speed(float(v)) for v in np.unique(speeds)], a.time_step)
    pb = pack_bridge(models.bridge, 0, pt.rail_inputs)
    occ = occupancy(pb, pt.wheel_offset, pt.car_wheel0, speeds, a.time_step, models.train.length_over_axles, models.bridge.x_extent,
                    a.approach_length)
    name = f"taichi batch {n} ({'300' if n == 1 else '200-400'} km/h)"
    print(f"case study timing: {r['wall']:.1f} s for {r['steps']:,} instance-steps, {r['iterations']:.2f} iterations, "
          f"{100 * r['converged']:.0f} % converged")
    print_counts(f"case study ({EXAMPLE.name}: {len(cfg.bridge.span_lengths)} spans on piers, "
                 f"{models.bridge.n_modes} modes, dt {a.time_step} s, tolerance {a.tolerance:g}): {name}",
                 pt, occ, len(models.bridge.points), len(cars) / pt.n_cars if keep else 0.0,
                 [(name, r["rate"], r["iterations"])], machine, bw)


# ---------------------------------------------------------------------------------------------
# case study, end to end


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (str, Path)):
        return json.dumps(str(v))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML for {type(v).__name__}")


def dump_toml(d: dict) -> str:
    """TOML for the config dicts tomllib reads (tables, scalars, lists, inline tables)."""
    lines: list[str] = []

    def emit(prefix: str, t: dict) -> None:
        scalars = {k: v for k, v in t.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in t.items() if isinstance(v, dict)}
        if prefix:
            lines.append(f"\n[{prefix}]")
        lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in tables.items():
            emit(f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k), v)

    emit("", d)
    text = "\n".join(lines) + "\n"
    assert tomllib.loads(text) == json.loads(json.dumps(d, default=str)), "TOML round trip"
    return text


def case_config(speeds, directory: Path, *, baseline: bool, quick: bool, reports: bool) -> dict:
    """The bundled example with ``speeds`` and its outputs in ``directory``; for the baseline
    tree without analysis.acceleration (unknown there) and with the tolerance 1e-4 the example
    had then. ``quick``: 3 spans (the output point on the middle one)."""
    raw = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    raw["analysis"]["speeds_kmh"] = speeds
    raw["outputs"]["directory"] = str(directory)
    if not reports:
        raw["outputs"]["reports"] = []
    if quick:
        raw["bridge"]["span_lengths"] = [31.5] * 3
        raw["outputs"]["points"] = [{"span": 2, "position": 0.5}]
    if baseline:
        raw["analysis"].pop("acceleration", None)
        raw["analysis"]["tolerance"] = 1e-4
    return raw


def run_cli(cli: Path, raw: dict, work: Path, name: str) -> tuple[float, Path]:
    """Write the config, run ``cli`` on it (in ``work``, with the user's environment) and
    return the wall seconds and the output directory. Exit 0 (pass) and 1 (fail) are runs."""
    path = work / f"{name}.toml"
    path.write_text(dump_toml(raw), encoding="utf-8")
    out = Path(raw["outputs"]["directory"])
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    proc = subprocess.run([str(cli), str(path)], cwd=work, env=_USER_ENV, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    (work / f"{name}.log").write_text(proc.stdout + "\n--- stderr\n" + proc.stderr, encoding="utf-8")
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{cli} {path}: exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return wall, out


def which_package(cli: Path, work: Path) -> str:
    """Where the CLI's interpreter finds tbi_taichi (run in ``work``, not the repository)."""
    python = cli.parent / "python"
    proc = subprocess.run([str(python), "-c", "import tbi_taichi; print(tbi_taichi.__file__)"], cwd=work,
                          env=_USER_ENV, capture_output=True, text=True)
    return proc.stdout.strip() or proc.stderr.strip()[-200:]


def read_maxima(directory: Path) -> dict:
    """Per variable, the maxima per speed (over every other dimension) of results.nc."""
    import xarray as xr

    with xr.open_dataset(directory / "results.nc") as ds:
        speeds = ds["speed"].values.astype(float)
        out = {"speed": speeds}
        for v in MAXIMA:
            if v in ds:
                da = ds[v]
                out[v] = da.max(dim=[d for d in da.dims if d != "speed"]).values.astype(float)
            else:
                out[v] = np.full(speeds.size, np.nan)
        conv = ds["converged"].values.astype(bool) if "converged" in ds else None
        out["unconverged"] = None if conv is None else int((~conv).sum())
        out["iterations"] = ds["iterations"].values.astype(float) if "iterations" in ds else None
    return out


def rel_diff(c: float, b: float) -> float:
    """(c - b) / |b|; 0 where both are equal (inf included), NaN where b is 0 or not finite."""
    if c == b:
        return 0.0
    if not (math.isfinite(b) and math.isfinite(c)) or b == 0.0:
        return float("nan")
    return (c - b) / abs(b)


def run_case_study(args) -> None:
    work = Path(tempfile.mkdtemp(prefix="tbi-solver-core-"))
    reports = not args.no_reports
    speeds41 = [250.0, 350.0] if args.quick else {"start": 200, "stop": 400, "step": 5}
    speeds4 = [200.0, 400.0] if args.quick else [200.0, 275.0, 325.0, 400.0]
    warm = [300.0]
    n41 = len(speeds41) if isinstance(speeds41, list) else 41
    print(f"case study: {EXAMPLE.name}{' cut to 3 spans (--quick)' if args.quick else ''}, outputs.reports "
          f"{'as in the example' if reports else '[] (--no-reports)'}; work folder {work}")
    trees = [("current", CURRENT_CLI, False)]
    if args.baseline_4:
        if args.baseline_cli is None:
            raise SystemExit("--baseline-4 needs --baseline-cli PATH: the tbi-check of the baseline install")
        trees.append((f"baseline {BASELINE_COMMIT}", Path(args.baseline_cli), True))
    for label, cli, _ in trees:
        print(f"  {label}: {cli} -> {which_package(cli, work)}")
    if args.baseline_4:
        print(f"  baseline config: analysis.acceleration removed (the key is unknown at {BASELINE_COMMIT}) and "
              f"analysis.tolerance = 1e-4 (the example's value then; the current run keeps 3e-3 and 'impedance'); "
              "the tolerances measure different things (force histories then; dynamic rail loads and deck now)")
    for label, cli, base in trees:
        wall, _ = run_cli(cli, case_config(warm, work / f"warm-{label[:4]}", baseline=base, quick=args.quick,
                                           reports=reports), work, f"warm-{label[:4]}")
        print(f"  warm cache ({label}, 1 speed, untimed in the comparison): {wall:.1f} s")
    print()
    if not args.skip_41:
        walls = []
        for r in range(args.repeats):
            wall, out = run_cli(CURRENT_CLI, case_config(speeds41, work / f"cur41-{r}", baseline=False, quick=args.quick,
                                                         reports=reports), work, f"cur41-{r}")
            walls.append(wall)
            mx = read_maxima(out)
            it = mx["iterations"]
            print(f"  current, {n41} speeds, run {r + 1}: {wall:.1f} s ({wall / n41:.2f} s a speed); iterations "
                  f"{np.mean(it):.2f} mean, {np.max(it):.0f} max; {mx['unconverged']} not converged")
        print(f"current tree, {n41} speeds: best {min(walls):.1f} s of {len(walls)} run(s)")
        print()
    if args.baseline_4:
        rows = []
        walls = {"current": [], "baseline": []}
        maxima = {}
        for r in range(args.repeats):
            for label, cli, base in trees:
                key = "baseline" if base else "current"
                name = f"{key[:4]}4-{r}"
                wall, out = run_cli(cli, case_config(speeds4, work / name, baseline=base, quick=args.quick,
                                                     reports=reports), work, name)
                walls[key].append(wall)
                maxima[key] = read_maxima(out)
                rows.append([f"{r + 1} {'B' if base else 'A'} {label}", wall])
        print(f"{len(speeds4)} speeds {speeds4} km/h, alternately A (current) / B (baseline {BASELINE_COMMIT}), wall seconds:")
        print(table(["run", "wall s"], rows, ["{}", "{:.1f}"]))
        bc, bb = min(walls["current"]), min(walls["baseline"])
        pairs = [b / c for c, b in zip(walls["current"], walls["baseline"], strict=True)]
        print(f"best: current {bc:.1f} s, baseline {bb:.1f} s, baseline/current = {bb / bc:.2f} "
              f"(per pair: {', '.join(f'{p:.2f}' for p in pairs)})")
        for key in ("current", "baseline"):
            it = maxima[key]["iterations"]
            if it is not None:
                unc = maxima[key]["unconverged"]
                print(f"  {key}: iterations {np.mean(it):.2f} mean, {np.max(it):.0f} max; "
                      + ("convergence not recorded in its results" if unc is None else f"{unc} not converged"))
        print()
        cur, base = maxima["current"], maxima["baseline"]
        mrows = []
        for v in MAXIMA:
            for i, s in enumerate(cur["speed"]):
                j = np.flatnonzero(np.isclose(base["speed"], s))
                b = base[v][j[0]] if j.size else np.nan
                c = cur[v][i]
                mrows.append([v, s, c, b, rel_diff(c, b)])
        print("maxima per speed (max over samples, points, cars, wheels), current against baseline; rel. diff = "
              "(current - baseline) / |baseline|")
        print(table(["variable", "km/h", "current", "baseline", "rel. diff"], mrows,
                    ["{}", "{:g}", "{:.5g}", "{:.5g}", "{:+.2e}"]))
        worst = {}
        for v, _, _c, _b, d in mrows:
            if not math.isnan(d):
                worst[v] = max(worst.get(v, 0.0), abs(d))
        print("largest |rel. diff| per variable: " + ", ".join(f"{v} {d:.1e}" for v, d in worst.items()))
        print()
    if not args.keep_work:
        shutil.rmtree(work, ignore_errors=True)
    else:
        print(f"configs, logs and outputs kept in {work}")


# ---------------------------------------------------------------------------------------------


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     epilog="sections: rates, count, case-study (none named: all three)")
    parser.add_argument("sections", nargs="*", metavar="SECTION", help="rates, count, case-study (default: all)")
    parser.add_argument("--quick", action="store_true", help="smoke run: batches 1 4, 3 spans, few speeds")
    parser.add_argument("--spans", type=int, default=3, help="spans of the benchmark case (default 3)")
    parser.add_argument("--time-step", type=float, default=0.002, help="time step of the benchmark case (default 0.002)")
    parser.add_argument("--piers", action="store_true", help="benchmark case on the example's piers and foundation")
    parser.add_argument("--batches", type=int, nargs="+", default=None, help="batch sizes (default 1 16 64 256)")
    parser.add_argument("--numpy-batches", type=int, nargs="+", default=None,
                        help="batch sizes of the numpy backend (default: --batches; it is slow)")
    parser.add_argument("--skip-reference", action="store_true", help="rates: no reference solver")
    parser.add_argument("--reference-repeats", type=int, default=3, help="rates: best of this many reference runs")
    parser.add_argument("--samples", type=int, default=None,
                        help="irregularity samples of the benchmark case (default: the largest batch)")
    parser.add_argument("--count-batch", type=int, default=None,
                        help="count without rates: Taichi batch timed on the benchmark case (default 64; --quick 4)")
    parser.add_argument("--case-batch", type=int, default=None,
                        help="count: Taichi batch of speeds timed on the case study (default 16; --quick 1)")
    parser.add_argument("--bw-bytes", type=int, default=1 << 30, help="count: size of the copied array (default 1 GiB)")
    parser.add_argument("--baseline-4", action="store_true",
                        help=f"case-study: also the 4-speed comparison against {BASELINE_COMMIT} (--baseline-cli)")
    parser.add_argument("--baseline-cli", default=None,
                        help="the tbi-check of the baseline install (e.g. <venv of e85b033>/bin/tbi-check)")
    parser.add_argument("--skip-41", action="store_true", help="case-study: leave out the 41-speed run")
    parser.add_argument("--repeats", type=int, default=1, help="case-study: runs of each tree (A/B alternately)")
    parser.add_argument("--no-reports", action="store_true", help="case-study: outputs.reports = [] for every run")
    parser.add_argument("--keep-work", action="store_true", help="case-study: keep the configs, logs and outputs")
    args = parser.parse_args()
    sections = args.sections or ["rates", "count", "case-study"]
    unknown = [s for s in sections if s not in ("rates", "count", "case-study")]
    if unknown:
        parser.error(f"unknown section(s) {', '.join(unknown)}: choose from rates, count, case-study")
    if args.batches is None:
        args.batches = [1, 4] if args.quick else [1, 16, 64, 256]
    if args.quick and args.numpy_batches is None:
        args.numpy_batches = [1, 4]
    if args.count_batch is None:
        args.count_batch = 4 if args.quick else 64
    if args.case_batch is None:
        args.case_batch = 1 if args.quick else 16
    if args.quick:
        args.spans = 3
    print(f"solver_core.py {' '.join(sys.argv[1:])}: {time.strftime('%Y-%m-%d %H:%M:%S')}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print()
    t0 = time.perf_counter()
    rates = None
    if "rates" in sections:
        print("=== rates")
        rates = run_rates(args)
    if "count" in sections:
        print("=== count")
        run_count(args, rates)
    if "case-study" in sections:
        print("=== case-study")
        run_case_study(args)
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
