"""The executor layer of the batch commands (``sweep``, ``robust``): run independent
tasks in parallel processes or on a Dask cluster, in the caller's order.

``run_tasks(func, args, jobs, executor, scheduler, progress)`` calls ``func(*a)`` for
each ``a`` in ``args`` and returns the results in the order of ``args``, whatever order
they finish in. ``func`` must be a module-level function (it is pickled).

- ``process``: ``jobs`` worker processes (concurrent.futures, fork on Linux); with
  ``jobs == 1`` the tasks run in this process.
- ``dask``: an existing cluster at ``scheduler`` (tcp://host:8786), or a LocalCluster of
  ``jobs`` single-threaded worker processes.

Every task runs with one BLAS thread: the workers are the parallelism. Measured on the
robustness run (200 loops of 280 states): with OpenBLAS's default two threads per
process, the idle threads spin and steal the other worker's core, and two jobs were
only 1.3x faster than one; with one thread each, 1.9x.

Interrupts. Ctrl-C (SIGINT, a KeyboardInterrupt in this process) stops the run at once:
the pending tasks are cancelled, the running worker processes are terminated (SIGTERM,
then SIGKILL after :data:`KILL_AFTER_S`), and :class:`Interrupted` (a KeyboardInterrupt)
is raised; its ``partial`` is the list of results in the order of ``args``, None for
every task that did not finish (``finished``: the indices that did). A caller keeps
what finished and re-raises it, so the CLI still exits 130. The workers ignore SIGINT
(a terminal's Ctrl-C reaches the whole process group): only this process decides.
With ``jobs == 1`` the running task is interrupted where it is; with ``dask`` the
futures are cancelled and the cluster closed as usual (not covered by the tests).

Orphans. A worker must not outlive this process (``kill -9``, an OOM kill): the worker
initializer asks Linux for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``,
which fires on the exit of the forking *thread*, here the main thread), and starts a
daemon thread that exits the worker when ``os.getppid()`` changes (polled every
:data:`WATCHDOG_POLL_S`; it covers other systems and a parent thread's exit, but waits
for a task holding the GIL). Measured (2 cores): SIGINT to exit 0.2-0.4 s; SIGKILL of
the parent to the last worker gone < 0.1 s (tests/test_interrupt.py).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

from ..errors import ConfigError

EXECUTORS = ("process", "dask")
#: More workers than this many per core only adds start-up cost.
MAX_JOBS_PER_CORE = 4
#: How often a worker checks that its parent is alive (seconds).
WATCHDOG_POLL_S = 0.5
#: A terminated worker still alive after this long is killed (seconds).
KILL_AFTER_S = 2.0
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_tasks`. ``partial``: the results in the order of the
    tasks, None where a task did not finish; ``finished``: the indices that did;
    ``started``: the indices of the tasks that were running (in a worker, or in this
    process) and whose results did not arrive: one of them may have finished its work,
    and stored it, just before the end (None: not known, any task may have)."""

    def __init__(self, partial, finished, started=None):
        self.partial = list(partial)
        self.finished = sorted(finished)
        self.started = None if started is None else sorted(started)
        super().__init__(f"interrupted after {len(self.finished)} of "
                         f"{len(self.partial)} tasks")


def check_jobs(jobs) -> int:
    """``--jobs``: a positive integer (default: the number of cores)."""
    cores = os.cpu_count() or 1
    if jobs is None:
        return cores
    if isinstance(jobs, bool) or int(jobs) != jobs or jobs < 1:
        raise ConfigError("--jobs", "a positive number of workers", repr(jobs))
    if jobs > MAX_JOBS_PER_CORE * cores:
        raise ConfigError("--jobs", f"at most {MAX_JOBS_PER_CORE * cores} workers "
                          f"({MAX_JOBS_PER_CORE} per core on this machine's {cores})",
                          repr(jobs))
    return int(jobs)


def _one_thread(func, *a):
    """``func(*a)`` with one BLAS thread (a module-level function: it is pickled)."""
    from ..threads import blas_threads

    with blas_threads(limit=1):
        return func(*a)


def run_tasks(func, args, jobs: int | None = None, executor: str = "process",
              scheduler: str | None = None, progress=None) -> list:
    """Results of ``func(*a)`` for each ``a`` in ``args``, in order (module docstring);
    on Ctrl-C, :class:`Interrupted` with the results of the tasks that finished."""
    args = list(args)
    tick = progress or (lambda done: None)
    if executor not in EXECUTORS:
        raise ConfigError("--executor", f"one of {list(EXECUTORS)}", repr(executor))
    jobs = check_jobs(jobs)
    out = [None] * len(args)
    if executor == "dask":
        return _run_dask(func, args, jobs, scheduler, tick)
    if jobs == 1 or len(args) <= 1:
        n = 0
        try:
            for i, a in enumerate(args):
                out[i] = _one_thread(func, *a)
                n = i + 1
                tick(n)
        except KeyboardInterrupt:
            raise Interrupted(out, range(n), [n] if n < len(args) else []) from None
        return out
    return _run_pool(func, args, jobs, tick)


def _worker_init(parent_pid: int):
    """Initializer of every worker process: ignore SIGINT, die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # what _stop_pool sends
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(ctypes.c_int(_PR_SET_PDEATHSIG), ctypes.c_ulong(signal.SIGKILL),
                       ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
        except (OSError, AttributeError):  # no libc or no prctl: the watchdog remains
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog():
        while True:
            time.sleep(WATCHDOG_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watchdog, name="parent-watchdog", daemon=True).start()


def _run_pool(func, args, jobs, tick) -> list:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn" if sys.platform == "darwin" else "fork")
    out = [None] * len(args)
    done = set()
    futs = {}
    ex = ProcessPoolExecutor(max_workers=min(jobs, len(args)), mp_context=ctx,
                             initializer=_worker_init, initargs=(os.getpid(),))
    try:
        for i, a in enumerate(args):
            futs[ex.submit(_one_thread, func, *a)] = i
        for f in as_completed(futs):
            out[futs[f]] = f.result()
            done.add(futs[f])
            tick(len(done))
    except KeyboardInterrupt:
        _stop_pool(ex)
        for f, i in futs.items():  # finished, but not collected yet
            if i not in done and f.done() and not f.cancelled() and f.exception() is None:
                out[i] = f.result()
                done.add(i)
        # the ones a worker had taken (not cancelled): at most a few per worker
        started = [i for f, i in futs.items() if i not in done and not f.cancelled()]
        raise Interrupted(out, done, started) from None
    except BaseException:
        _stop_pool(ex)
        raise
    ex.shutdown(wait=True)
    return out


def _stop_pool(ex):
    """Cancel the pending tasks of ``ex`` and end its workers now: shutdown() alone
    waits for the running tasks (cancel_futures cancels only the queued ones)."""
    from multiprocessing.connection import wait

    procs = list((getattr(ex, "_processes", None) or {}).values())
    manager = getattr(ex, "_executor_manager_thread", None)
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()  # SIGTERM: the workers leave it at its default (exit)
    alive, t_end = procs, time.monotonic() + KILL_AFTER_S
    while alive and (left := t_end - time.monotonic()) > 0:
        try:
            ready = wait([p.sentinel for p in alive], timeout=left)
        except (OSError, ValueError):  # a sentinel closed: that worker was reaped
            break
        alive = [p for p in alive if p.sentinel not in ready]
    for p in alive:
        p.kill()
    # the executor's manager thread sees the dead workers, fails the running futures
    # (BrokenProcessPool) and reaps the processes; join it, then reap what it left
    if manager is not None:
        manager.join(KILL_AFTER_S)
    for p in procs:
        p.join(KILL_AFTER_S)


#: What the numbers of a stored point mean (robust's samples and sweep's rows in
#: ``points/``). Bump it with any change of phsdesign that changes a stored number's
#: definition: 2 since the settling rule by the residual's own swings (2026-12-20). A
#: resume reuses only points of the same stamp (:func:`is_current`); those of older code
#: are redone, never listed beside new ones.
POINT_FORMAT = 2


def point_stamp() -> dict:
    """The ``code`` entry of a stored point: phsdesign's version and :data:`POINT_FORMAT`."""
    from .. import __version__

    return {"phsdesign": __version__, "point_format": POINT_FORMAT}


def is_current(point) -> bool:
    """Whether a stored point (its JSON) was written by code whose numbers mean what this
    code's do (:func:`point_stamp`); a point of an older phsdesign, or without a stamp
    (before 2026-12-25), is not."""
    return isinstance(point, dict) and point.get("code") == point_stamp()


def snapshot(folder) -> dict:
    """{file name: (inode, mtime_ns)} of the files in ``folder`` now ({} if none): a
    batch run's points before it starts (:func:`written_since`)."""
    try:
        with os.scandir(folder) as it:
            return {e.name: (e.inode(), e.stat().st_mtime_ns) for e in it if e.is_file()}
    except OSError:
        return {}


def written_since(path, before: dict) -> bool:
    """Whether the file ``path`` was written after ``before`` (:func:`snapshot` of its
    folder) was taken: new, or replaced (the atomic writes give a new inode). Compares
    the file system's own records, not clocks (coarse or remote timestamps)."""
    from pathlib import Path

    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return False
    return before.get(p.name) != (st.st_ino, st.st_mtime_ns)


def recovered(exc: Interrupted) -> list[int]:
    """The indices whose stored results a batch command reads back after ``exc``: those
    started but not collected (all the uncollected ones when that is not known)."""
    if exc.started is not None:
        return [i for i in exc.started if exc.partial[i] is None]
    return [i for i, r in enumerate(exc.partial) if r is None]


def _run_dask(func, args, jobs, scheduler, tick):
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("--executor dask", "the optional extra "
                          "(pip install 'phsdesign[distributed]')", "dask not installed") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futs = [client.submit(_one_thread, func, *a, pure=False) for a in args]
        index = {f.key: i for i, f in enumerate(futs)}
        rows = [None] * len(args)
        done = set()
        try:
            for f in as_completed(futs):
                rows[index[f.key]] = f.result()
                done.add(index[f.key])
                tick(len(done))
        except KeyboardInterrupt:
            client.cancel(futs)
            raise Interrupted(rows, done) from None
        return rows
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
