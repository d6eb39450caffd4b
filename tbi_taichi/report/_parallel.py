"""Split a report's independent pieces of work (the figures, the checks per speed) between this
process and one forked from it, where the machine has a second core free.

The solver is done when a report is written, so its second core would otherwise idle. A forked
process starts at once with everything already imported and computed (a spawned one would
import numpy, xarray and matplotlib again); it only computes and returns picklable values, and
leaves by ``os._exit`` without running this process's exit handlers. Results are the same as
computed here: the same function on the same data.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["split_map", "can_fork"]

#: ``TBI_REPORT_PROCESSES=1`` keeps every piece of a report in this process
ENV = "TBI_REPORT_PROCESSES"

#: least time the forked half may take after this half is done before it is given up on
#: (killed) and computed here
CHILD_PATIENCE_S = 30.0


def _free_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def can_fork() -> bool:
    """Linux (fork is safe there for a process that only computes), two cores or more, not a
    daemonic multiprocessing worker (which may not have children), not turned off by ``ENV``."""
    if not sys.platform.startswith("linux") or os.environ.get(ENV, "").strip() == "1":
        return False
    import multiprocessing

    return _free_cores() >= 2 and not multiprocessing.current_process().daemon


def _apply(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    return [fn(x) for x in items]


# The work of the forked process, set before it forks: it reads its own copy of the function and
# its items (nothing is pickled to it, however large the data a function refers to).
_PENDING: tuple[Callable[[Any], Any], list[Any]] | None = None


def _run_pending() -> list[Any]:
    fn, items = _PENDING
    return _apply(fn, items)


def split_map(fn: Callable[[Any], Any], items: Sequence[Any], *, parallel: bool | None = None,
              min_items: int = 4) -> list[Any]:
    """``[fn(x) for x in items]``, every other item computed in a forked process.

    ``parallel``: default :func:`can_fork` and at least ``min_items`` items. ``fn`` and the
    items reach the forked process by the fork, not by pickling (only the results are pickled
    back); one call at a time (not from several threads). An exception of ``fn`` in the other
    process is raised here; where that process cannot start or dies, its items are computed
    here.
    """
    global _PENDING
    items = list(items)
    if parallel is None:
        parallel = len(items) >= min_items and can_fork()
    if not parallel or len(items) < 2:
        return _apply(fn, items)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    theirs, mine = items[1::2], items[0::2]
    for stream in (sys.stdout, sys.stderr):  # the child flushes its copies of them on exit
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    out_theirs = None
    _PENDING = (fn, theirs)
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"))
    try:
        try:
            future = pool.submit(_run_pending)  # the worker forks here, _PENDING set
        except (BrokenProcessPool, OSError):
            future = None
        start = time.perf_counter()
        out_mine = _apply(fn, mine)
        if future is not None:
            # the other half is as much work as this one: a child still busy long after is
            # stuck (a lock a thread of this process held when it forked), not slow
            patience = max(CHILD_PATIENCE_S, 3.0 * (time.perf_counter() - start))
            try:
                out_theirs = future.result(timeout=patience)
            except (BrokenProcessPool, TimeoutError):
                out_theirs = None
    finally:
        _PENDING = None
        if out_theirs is None:
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.kill()
        pool.shutdown(wait=out_theirs is not None, cancel_futures=True)
    if out_theirs is None:
        out_theirs = _apply(fn, theirs)
    out: list[Any] = [None] * len(items)
    out[0::2], out[1::2] = out_mine, out_theirs
    return out
