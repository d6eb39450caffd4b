"""The chunk runner: every chunk of a run goes solve → chunk Dataset → reduce → store.

A run is cut into chunks (:func:`tbi_taichi.assessment.plan_chunks`); each chunk is solved
(in this process, or as a task on a ``dask.distributed`` cluster), turned into a Dataset over
its own instances, reduced to what the results keep (:func:`reduce_chunk`), and written as
it finishes into the chunk store (:class:`ChunkStore`, ``<outputs directory>/chunks``), so
that a killed run loses only the chunks in flight and ``--resume`` continues from the rest.

Results do not depend on the chunking, the order in which chunks finish, or the workers:
each instance's random stream belongs to its coordinates (:mod:`tbi_taichi.batch`), and the
per-instance arithmetic of the kernels does not depend on which other instances share the
batch.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from . import __version__
from .batch import Instance
from .config import ConfigError

#: name of the chunk store inside the outputs directory
CHUNK_DIR = "chunks"
#: attributes every chunk file carries (besides the run's own)
CHUNK_CONFIG = "chunk_config_sha256"
CHUNK_VERSION = "chunk_tbi_taichi_version"
CHUNK_INSTANCES = "chunk_instances"
#: attempts of a chunk before the run names it as failed (dask: ``retries=1``)
ATTEMPTS = 2

#: test-only failure injection (never set outside the test suite): a chunk that crosses this
#: sample raises; with TEST_FAIL_ONCE_DIR set, only its first attempt does (a marker file
#: per chunk in that folder remembers the attempt across worker processes)
TEST_FAIL_SAMPLE = "TBI_TAICHI_TEST_FAIL_SAMPLE"
TEST_FAIL_ONCE_DIR = "TBI_TAICHI_TEST_FAIL_ONCE_DIR"


class ChunkStoreError(ConfigError):
    """A chunk store that cannot be continued: a chunk of another config or version, an
    unreadable chunk file, or an earlier run's chunks where no ``--resume`` was asked."""

    def __init__(self, path: Path, message: str) -> None:
        super().__init__(str(path), None, message)

    def __reduce__(self):
        return (ChunkStoreError, (self.file, self.message))


class ChunksFailed(RuntimeError):
    """Chunks that failed on every attempt; every other chunk is in the store."""

    def __init__(self, failures: list[tuple[list[Instance], str]], store: ChunkStore | None, kept: int):
        self.failures = failures
        lines = [f"{chunk_label(chunk)}: {error}" for chunk, error in failures]
        where = (f"{kept} finished chunk(s) are kept in {store.folder}; fix the cause and continue with --resume"
                 if store is not None else "no chunk store was asked for: nothing was kept")
        super().__init__(f"{len(failures)} chunk(s) failed after {ATTEMPTS} attempts: " + "; ".join(lines)
                         + f". {where}")


class InjectedFailure(RuntimeError):
    """The test suite's injected chunk failure (:data:`TEST_FAIL_SAMPLE`)."""


def chunk_label(chunk: list[Instance]) -> str:
    """The instances of a chunk by the results' coordinates (variant from 1, speed in km/h,
    sample from 0)."""
    speeds = sorted({round(i.speed * 3.6, 6) for i in chunk})
    samples = sorted({i.sample_index for i in chunk})
    variants = sorted({i.variant_index + 1 for i in chunk})
    records = sorted({i.record_index + 1 for i in chunk})
    record = f", record {_span(records)}" if records != [1] else ""
    return (f"chunk of {len(chunk)} instance(s) (variant {_span(variants)}{record}, speed {_span(speeds)} km/h, "
            f"sample {_span(samples)})")


def _span(values: list) -> str:
    return f"{values[0]:g}" if len(values) == 1 else f"{values[0]:g}..{values[-1]:g} ({len(values)})"


def results_sha256(cfg) -> str:
    """The hash of what decides a chunk's numbers: the config less the keys that only say
    where it runs (``analysis.scheduler``), so a run can be continued on another cluster."""
    raw = json.loads(json.dumps(cfg.raw, default=str))
    raw.get("analysis", {}).pop("scheduler", None)
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# --------------------------------------------------------------------------- one chunk


@dataclass(frozen=True)
class HistoryPlan:
    """Which histories the solver keeps: ``keep`` at all, of ``cars`` and ``wheelsets``
    (from 0); ``wheel_passage``: the solver also gives the wheel maxima over each wheelset's
    passage (which need no wheel-force history of the whole train)."""

    keep: bool
    cars: list[int]
    wheelsets: list[int]
    wheel_passage: bool = False


CARBODY_HISTORIES = frozenset({"carbody_acc_y", "carbody_acc_z"})
WHEEL_FORCE_HISTORIES = frozenset({"wheel_force_y", "wheel_force_z"})


def history_plan(cfg, models) -> HistoryPlan:
    """Histories where ``outputs.histories`` asks and those the checks read; Sperling is the
    worst car of the train (contract), so every car's car-body history is kept while solving
    where a code has a Sperling clause (moving forces have no car body). A clause that filters
    or windows the car-body accelerations or the wheel forces reads them for every car and
    every wheelset of the train: a filtered peak is not the filtered value of the peak, so the
    maxima over the train cannot stand in for the cars and wheelsets not kept. A clause on a
    car-body or wheel quantity is judged over each car's or wheelset's passage over the bridge
    (:func:`passage_histories`): every car's history is kept while solving for those maxima
    too, and dropped once they are taken (:func:`reduce_chunk`); the wheel maxima over the
    passages the solver takes itself (``wheel_passage``), from every wheelset's forces, so
    that only the wheelsets of ``[outputs]`` keep their histories (the whole train's are
    the largest arrays of a run)."""
    from .assessment import histories_for_checks, passage_histories_for_checks, sperling_definitions

    a = cfg.analysis
    needed = histories_for_checks(cfg)
    passage = passage_histories_for_checks(cfg)
    sperling = sperling_definitions(list(a.codes)) if a.vehicle_model != "moving-force" else {}
    every_car = bool(sperling) or (a.vehicle_model != "moving-force" and bool((needed | passage) & CARBODY_HISTORIES))
    cars = list(range(models.train.n_cars)) if every_car else [c - 1 for c in cfg.outputs.cars]
    wheelsets = (list(range(models.train.n_wheelsets)) if needed & WHEEL_FORCE_HISTORIES
                 else [w - 1 for w in cfg.outputs.wheelsets])
    keep = bool(cfg.outputs.histories or needed or sperling or passage)
    return HistoryPlan(keep=keep, cars=cars, wheelsets=wheelsets,
                       wheel_passage=bool((needed | passage) & WHEEL_FORCE_HISTORIES))


def results_plan(cfg, plan: HistoryPlan) -> HistoryPlan:
    """What the results keep of the histories ``plan`` solves with (:func:`reduce_chunk`): the
    cars and wheelsets of ``[outputs]`` where no clause reads every one's history, none where a
    Monte Carlo run keeps no histories (``outputs.histories = false``)."""
    from .assessment import histories_for_checks

    needed = histories_for_checks(cfg)
    cars = plan.cars if needed & CARBODY_HISTORIES else [c - 1 for c in cfg.outputs.cars]
    wheelsets = plan.wheelsets if needed & WHEEL_FORCE_HISTORIES else [w - 1 for w in cfg.outputs.wheelsets]
    keep = plan.keep and not (cfg.irregularity.samples > 1 and cfg.analysis.codes and not cfg.outputs.histories)
    return HistoryPlan(keep=keep, cars=cars, wheelsets=wheelsets, wheel_passage=plan.wheel_passage)


def reduce_chunk(ds: xr.Dataset, cfg) -> xr.Dataset:
    """What the results keep of one chunk's Dataset: the Sperling indices from the car-body
    histories of every car, then the histories of ``outputs.cars`` only (of every car where a
    clause filters the car-body accelerations), and, where
    ``outputs.histories`` is false, only the histories a clause reads.

    The one reduction of the run, per chunk, so that a Monte Carlo run never holds every
    instance's histories: with more than one sample the chunk also gets every checked clause's
    value per instance (:func:`tbi_taichi.checks.clause_instance_values`), which the verdicts
    and the exceedance statistics read; where ``outputs.histories`` is false no history is
    kept then.
    """
    from .assessment import (
        _keep_cars,
        _keep_wheelsets,
        add_sperling,
        histories_for_checks,
        sperling_definitions,
    )

    a = cfg.analysis
    sperling = sperling_definitions(list(a.codes)) if a.vehicle_model != "moving-force" else {}
    if sperling:
        ds = add_sperling(ds, sperling)
    needed = histories_for_checks(cfg)
    if not needed & CARBODY_HISTORIES:
        # every car's history served the Sperling indices and the maxima over each car's
        # passage only; a clause that filters the car-body accelerations reads them all
        ds = _keep_cars(ds, list(cfg.outputs.cars))
    if not needed & WHEEL_FORCE_HISTORIES:
        # only the wheelsets of [outputs] (the solver takes the passage maxima itself)
        ds = _keep_wheelsets(ds, list(cfg.outputs.wheelsets))
    if cfg.irregularity.samples > 1 and a.codes:
        # Monte Carlo: every clause's value per instance, from the chunk's histories, so that
        # the verdicts and the exceedance statistics need no history of the whole run
        from .checks import clause_instance_values

        values = clause_instance_values(ds, list(a.codes), cfg.assessment.inputs())
        ds = ds.merge(values, combine_attrs="override")
        ds.attrs["clause_inputs"] = values.attrs["clause_inputs"]
        if not cfg.outputs.histories:
            return ds.drop_dims("time", errors="ignore")
    if not cfg.outputs.histories:
        # kept only for the checks: drop the histories no clause reads
        needed = histories_for_checks(cfg)
        ds = ds.drop_vars([name for name in ds.data_vars if "time" in ds[name].dims and name not in needed])
    return ds


def _inject_test_failure(chunk: list[Instance]) -> None:
    """The test suite's hook (:data:`TEST_FAIL_SAMPLE`); a no-op unless that variable is set."""
    sample = os.environ.get(TEST_FAIL_SAMPLE)
    if sample is None or int(sample) not in {i.sample_index for i in chunk}:
        return
    once = os.environ.get(TEST_FAIL_ONCE_DIR)
    if once:
        marker = Path(once) / f"{chunk_id(chunk)}.failed"
        if marker.exists():
            return
        marker.touch()
    raise InjectedFailure(f"injected test failure (sample {sample})")


def chunk_result(cfg, models, plan: HistoryPlan, backend, chunk: list[Instance], pool=None,
                 last: bool = False) -> xr.Dataset:
    """One chunk through solve → chunk Dataset → reduce (not yet stored). ``pool``: the batch
    arrays of the chunk before (:class:`~.solver.interhistory.ArrayPool`), kept in it for the
    next; ``last``: no chunk follows with this pool (its arrays are freed once it is solved,
    before the chunk's Dataset is built)."""
    from .assessment import chunk_dataset, solve_chunk

    _inject_test_failure(chunk)
    result = solve_chunk(cfg, models, chunk, backend, keep=plan.keep, cars=plan.cars, wheelsets=plan.wheelsets,
                         wheel_passage=plan.wheel_passage, pool=pool)
    if last and pool is not None:
        pool.clear()
    ds = chunk_dataset(cfg, models, chunk, result, plan, backend)
    ds = reduce_chunk(ds, cfg)
    ds.attrs.update({CHUNK_CONFIG: results_sha256(cfg), CHUNK_VERSION: __version__,
                     CHUNK_INSTANCES: instances_json(chunk, cfg)})
    return ds


def chunk_id(chunk: list[Instance]) -> str:
    """A name for a chunk from its instances' coordinates (the same chunk, the same name)."""
    keys = sorted(i.key for i in chunk)
    return hashlib.sha1(json.dumps(keys).encode()).hexdigest()[:16]


def instances_json(chunk: list[Instance], cfg) -> str:
    """The chunk's instances as ``[[variant (from 1), speed km/h, sample (from 0)], ...]``,
    the coordinates of the results file, with the record (from 1) as a fourth entry where the
    run has earthquake records."""
    speeds = list(cfg.analysis.speeds_kmh)
    records = cfg.earthquake is not None
    return json.dumps([[i.variant_index + 1, float(speeds[i.speed_index]), i.sample_index]
                       + ([i.record_index + 1] if records else [])
                       for i in sorted(chunk, key=lambda i: i.key)])


# --------------------------------------------------------------------------- chunk store


class ChunkStore:
    """The finished chunks of a run, one netCDF file each, in ``folder``.

    netCDF (through xarray) rather than ``.npz``: a chunk is an xarray Dataset already, and
    netCDF keeps its dimensions, coordinates, dtypes and attributes, f64 to the last bit, with
    the library that reads results.nc; an ``.npz`` would need a hand-written encoding of all
    of that. Files are written atomically (a temporary file in the same folder, fsync,
    ``os.replace``), so a chunk file is whole or absent: a killed writer leaves at most a
    ``.tmp`` file, which is never read and is removed on resume.
    """

    PATTERN = "chunk-*.nc"

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def files(self) -> list[Path]:
        return sorted(self.folder.glob(self.PATTERN)) if self.folder.is_dir() else []

    def write(self, ds: xr.Dataset, chunk: list[Instance]) -> Path:
        from .results import save_dataset

        self.folder.mkdir(parents=True, exist_ok=True)
        final = self.folder / f"chunk-{chunk_id(chunk)}.nc"
        save_dataset(ds, final)  # atomic: ".chunk-….nc.<pid>.tmp", fsync, rename
        _fsync_folder(self.folder)
        return final

    def finished(self, cfg, resume: bool) -> list[tuple[Path, xr.Dataset, list[tuple[int, int, int, int]]]]:
        """The chunks a run of ``cfg`` starts from: those of the store where it ``resume``s
        (:meth:`load`), none otherwise; an earlier run's chunks are not silently discarded."""
        self.remove_partial()
        if resume:
            return self.load(cfg)
        if self.files():
            raise ChunkStoreError(self.folder, f"holds {len(self.files())} finished chunk(s) of an earlier run: "
                                  "continue it with --resume, or delete the folder to start afresh")
        return []

    def remove_partial(self) -> None:
        """Temporary files of a writer that was killed before its ``os.replace``."""
        for tmp in self.folder.glob(".chunk-*.tmp") if self.folder.is_dir() else []:
            tmp.unlink(missing_ok=True)

    def load(self, cfg) -> list[tuple[Path, xr.Dataset, list[tuple[int, int, int, int]]]]:
        """Every finished chunk (file, Dataset, instance keys), refused with
        :class:`ChunkStoreError` naming the file where it was written for another config or
        tbi-taichi version, cannot be read, or repeats an instance of another chunk."""
        want = results_sha256(cfg)
        out = []
        seen: dict[tuple[int, int, int, int], Path] = {}
        for path in self.files():
            ds = _read_chunk(path)
            got = ds.attrs.get(CHUNK_CONFIG)
            if got != want:
                raise ChunkStoreError(path, f"chunk written for another config (sha256 {str(got)[:12]}…, this "
                                      f"config's is {want[:12]}…): it cannot be resumed with this config; "
                                      f"delete {self.folder} to start afresh")
            version = ds.attrs.get(CHUNK_VERSION)
            if version != __version__:
                raise ChunkStoreError(path, f"chunk written by tbi-taichi {version}, this is {__version__}: "
                                      f"delete {self.folder} to start afresh")
            keys = _instance_keys(path, ds, cfg)
            for key in keys:
                if key in seen:
                    raise ChunkStoreError(path, f"instance {key} is also in {seen[key].name}: the store is not "
                                          f"one run's; delete {self.folder} to start afresh")
                seen[key] = path
            out.append((path, ds, keys))
        return out

    def clear(self) -> None:
        """Remove the store once the run's results are saved (they hold everything)."""
        for path in self.files():
            path.unlink()
        self.remove_partial()
        if self.folder.is_dir() and not any(self.folder.iterdir()):
            self.folder.rmdir()


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable (POSIX: fsync the directory)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _read_chunk(path: Path) -> xr.Dataset:
    from .results import load_dataset

    try:
        ds = load_dataset(path)
    except (OSError, ValueError, RuntimeError) as exc:
        raise ChunkStoreError(path, f"cannot be read as a chunk ({exc}); delete it to solve its instances "
                              "again") from None
    for var in ds.variables.values():
        var.encoding = {}  # as solved, not as last written: the chunk is written again nowhere
    return ds


def _instance_keys(path: Path, ds: xr.Dataset, cfg) -> list[tuple[int, int, int, int]]:
    speeds = [float(v) for v in cfg.analysis.speeds_kmh]
    try:
        rows = json.loads(ds.attrs[CHUNK_INSTANCES])
        return [(int(row[0]) - 1, speeds.index(float(row[1])), int(row[2]), int(row[3]) - 1 if len(row) > 3 else 0)
                for row in rows]
    except (KeyError, ValueError, TypeError) as exc:
        raise ChunkStoreError(path, f"no readable {CHUNK_INSTANCES} attribute ({exc}); delete it to solve its "
                              "instances again") from None


# --------------------------------------------------------------------------- executing chunks


@dataclass
class ChunkProgress:
    """What a progress callback is told after each finished chunk."""

    chunks_done: int
    chunks_total: int
    instances_done: int
    instances_total: int


def run_chunks(cfg, models, plan: HistoryPlan, chunks: list[list[Instance]], *, backend=None,
               store: ChunkStore | None = None, client=None, progress: Callable | None = None,
               done: tuple[int, int] = (0, 0), total: tuple[int, int] | None = None) -> list[xr.Dataset]:
    """Solve ``chunks`` (in this process, or on the dask ``client``'s cluster), each written
    to ``store`` as it finishes; returns the reduced chunk Datasets in the order of
    ``chunks``. A chunk is tried :data:`ATTEMPTS` times; those that fail every time are
    raised together (:class:`ChunksFailed`) once every other chunk has finished and is stored.

    ``done``/``total``: (chunks, instances) finished before (a resumed run) and in all, for
    ``progress(ChunkProgress)``."""
    total = total or (len(chunks), sum(len(c) for c in chunks))
    state = {"chunks": done[0], "instances": done[1]}
    if progress is not None:  # the totals, before the first chunk (compiling) takes its time
        progress(ChunkProgress(done[0], total[0], done[1], total[1]))

    def finished(chunk, ds):
        if store is not None:
            store.write(ds, chunk)
        state["chunks"] += 1
        state["instances"] += len(chunk)
        if progress is not None:
            progress(ChunkProgress(state["chunks"], total[0], state["instances"], total[1]))

    if client is None:
        results, failures = _run_in_process(cfg, models, plan, chunks, backend, finished)
    else:
        results, failures = _run_on_cluster(cfg, chunks, client, finished)
    if failures:
        raise ChunksFailed(failures, store, len(store.files()) if store is not None else 0)
    return [results[k] for k in range(len(chunks))]


def _run_in_process(cfg, models, plan, chunks, backend, finished):
    from .solver.interhistory import ArrayPool

    results, failures = {}, []
    pool = ArrayPool()  # the run's batch arrays, from one chunk to the next
    for k, chunk in enumerate(chunks):
        for attempt in range(ATTEMPTS):
            try:
                results[k] = chunk_result(cfg, models, plan, backend, chunk, pool, last=k == len(chunks) - 1)
                break
            except ConfigError:
                raise  # bad input is no chunk's failure: it fails every chunk alike
            except Exception as exc:  # noqa: BLE001 - named with its chunk below, the rest go on
                if attempt + 1 == ATTEMPTS:
                    failures.append((chunk, f"{type(exc).__name__}: {exc}"))
        if k in results:
            finished(chunk, results[k])
    pool.clear()  # the last chunk failed: its arrays are freed too
    return results, failures


def _run_on_cluster(cfg, chunks, client, finished):
    import dask
    from distributed import as_completed

    with dask.annotate(executor=SOLVER_EXECUTOR):
        futures = {client.submit(solve_chunk_task, cfg, chunk, key=f"tbi-chunk-{chunk_id(chunk)}-{time.time_ns()}",
                                 retries=ATTEMPTS - 1, pure=False): k for k, chunk in enumerate(chunks)}
    results, failures = {}, []
    for future in as_completed(futures):
        k = futures[future]
        try:
            results[k] = future.result()
        except Exception as exc:  # noqa: BLE001 - named with its chunk, the rest go on
            if isinstance(exc, ConfigError):
                raise
            failures.append((chunks[k], f"{type(exc).__name__}: {exc}"))
            continue
        finished(chunks[k], results[k])
    return results, failures


# --------------------------------------------------------------------------- on a worker

#: models built on this worker, by config hash: a worker builds the FE bridge, its modes and
#: the train once per config and process, rather than receiving the arrays with every chunk
_WORKER_MODELS: dict[str, tuple] = {}
#: the batch arrays this worker keeps from one chunk task for the next, made on first use
#: (:class:`~.solver.interhistory.ArrayPool`; a worker does not know which task is its last)
_WORKER_POOL: list = []
#: the worker executor that runs the chunks: one thread, the one that initialised Taichi
#: (Taichi's runtime is one per process, not thread-safe, and asserts that its LLVM work runs
#: on the thread of ``ti.init``), whatever number of threads the worker has
SOLVER_EXECUTOR = "tbi-solver"


def worker_models(cfg):
    """(Models, HistoryPlan) of ``cfg`` in this process, built on first use."""
    from .assessment import build_models

    key = cfg.sha256
    if key not in _WORKER_MODELS:
        if len(_WORKER_MODELS) >= 4:  # a long-lived worker serving many configs
            _WORKER_MODELS.clear()
        models = build_models(cfg)
        _WORKER_MODELS[key] = (models, history_plan(cfg, models))
    return _WORKER_MODELS[key]


def solve_chunk_task(cfg, chunk: list[Instance]) -> xr.Dataset:
    """A chunk as a dask task (on :data:`SOLVER_EXECUTOR`): the reduced chunk Dataset."""
    import threading

    from .solver.backend import init

    if not threading.current_thread().name.startswith(SOLVER_EXECUTOR):
        raise RuntimeError(f"a chunk task ran outside the worker's {SOLVER_EXECUTOR} executor (thread "
                           f"{threading.current_thread().name}): its dask annotation was lost")
    a = cfg.analysis
    # initialised already by the worker plugin, on this thread (init is idempotent)
    backend = None if a.solver == "reference" else init(a.backend, a.precision)
    models, plan = worker_models(cfg)
    if not _WORKER_POOL:
        from .solver.interhistory import ArrayPool

        _WORKER_POOL.append(ArrayPool())
    return chunk_result(cfg, models, plan, backend, chunk, _WORKER_POOL[0])


def _quiet_init(init, backend: str, precision: str, cpu_threads: int | None):
    """Taichi started on a worker without its C++ start-up lines on the worker's stderr, which
    a local cluster's workers share with the command's (:mod:`tbi_taichi.native_log`)."""
    from .native_log import quiet_taichi_start

    with quiet_taichi_start():
        return init(backend, precision, cpu_threads=cpu_threads)


def _solver_worker_plugin(backend: str | None, precision: str, cpu_threads: int | None):
    from distributed import WorkerPlugin

    class SolverWorkerPlugin(WorkerPlugin):
        """Gives every worker process the one-thread :data:`SOLVER_EXECUTOR` and initialises
        Taichi on its thread, once, with the config's backend and precision and the worker's
        share of the machine's CPU threads (``backend`` None: the reference solver, no Taichi)."""

        name = "tbi-taichi-solver"

        def __init__(self):
            self.backend, self.precision, self.cpu_threads = backend, precision, cpu_threads

        async def setup(self, worker):
            import asyncio

            from distributed.threadpoolexecutor import ThreadPoolExecutor

            from .solver.backend import init

            pool = ThreadPoolExecutor(1, thread_name_prefix=SOLVER_EXECUTOR)
            worker.executors[SOLVER_EXECUTOR] = pool
            if self.backend is not None:
                await asyncio.wrap_future(pool.submit(_quiet_init, init, self.backend, self.precision,
                                                      self.cpu_threads))

    return SolverWorkerPlugin()


class Cluster:
    """A dask client to a ``LocalCluster`` of ``workers`` spawned processes (one thread each)
    or to the scheduler at ``address``, with Taichi initialised on every worker; a context
    manager that closes what it started."""

    def __init__(self, cfg, *, workers: int | None = None, address: str | None = None):
        self.cfg, self.workers, self.address = cfg, workers, address
        self.cluster = self.client = self._spawn = None

    def __enter__(self):
        import logging

        import dask
        from distributed import Client, LocalCluster

        a = self.cfg.analysis
        # forked workers hang in Taichi (architecture.md): spawn them (for this cluster only)
        self._spawn = dask.config.set({"distributed.worker.multiprocessing-method": "spawn"})
        if self.address is None:
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            threads = max(1, (os.cpu_count() or 1) // self.workers)
        else:
            try:
                self.client = Client(self.address, timeout="20s")
            except (OSError, TimeoutError) as exc:
                self.__exit__(None, None, None)
                raise ConfigError("--scheduler / analysis.scheduler", None,
                                  f"no dask scheduler answers at {self.address} ({exc})") from None
            threads = None  # each worker's machine: all of its cores
        taichi = a.solver != "reference"
        self.client.register_plugin(_solver_worker_plugin(a.backend if taichi else None, a.precision, threads))
        return self

    def n_workers(self) -> int:
        return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def memory_per_worker(self) -> int | None:
        """The smallest worker memory limit (bytes), None where the workers have none."""
        limits = [w.get("memory_limit") or 0 for w in self.client.scheduler_info(n_workers=-1)["workers"].values()]
        return min(limits) if limits and min(limits) > 0 else None

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self._spawn is not None:
            self._spawn.__exit__(None, None, None)
        return False


def chunk_limit(n_instances: int, workers: int, asked: int | None) -> int | None:
    """The largest chunk: the user's ``--chunk-size``, and on a cluster (``workers`` > 0) no
    more than gives every worker two chunks (a chunk is the unit of work handed out)."""
    if not workers:
        return asked
    share = max(1, int(np.ceil(n_instances / (2 * workers))))
    return share if asked is None else min(asked, share)
