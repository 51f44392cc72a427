"""A figure drawn in a forked child process while the caller computes what it shows.

Importing matplotlib's figure machinery and the Agg backend costs a design about as
much as its computation (0.15-0.3 s), on one core. :class:`FigureWorker` forks a
child that does that importing on the other core while the parent computes; the
parent then sends the data of one figure (:meth:`FigureWorker.submit`), the child
draws it into PNG bytes and sends them back (:meth:`FigureWorker.result`), and the
parent writes the file itself (atomically, into its own staging folder, listed among
its writes). This module imports no matplotlib: only the child does.

The child

- is forked before the caller takes any lock (the command forks it first), and
  closes every inherited file descriptor but its two pipes (its stdin, stdout and
  stderr become /dev/null): it holds no copy of a lock, and no reader of the parent's
  output waits for it;
- ignores SIGINT (a terminal's Ctrl-C reaches the whole process group: the parent
  alone decides; one that comes while the parent forks is held until the child is
  recorded, then raised, and the child ended) and dies with the parent (Linux:
  ``prctl(PR_SET_PDEATHSIG)``; elsewhere it ends at the end of file on its request
  pipe, when the parent is gone);
- always leaves by ``os._exit``: none of the parent's atexit handlers runs and none of
  its stdio buffers is flushed a second time.

Whatever goes wrong in the child (a failed fork, an exception, a killed child, no
answer, or a request not read, within :attr:`FigureWorker.timeout`),
:meth:`~FigureWorker.result` returns None and the caller draws the figure in its own
process, as without a worker (which raises the error the figure has, if any).
Leaving the ``with`` block kills a child still running and reaps it. Where there is no
fork (Windows) or fork is unsafe (macOS system libraries), no child is started.

The garbage collector: the objects that exist at the fork are frozen (``gc.freeze``,
the pattern Python's documentation gives for a fork without exec) until the worker
closes, and the child runs without it. A collection in either process would otherwise
walk every inherited object, which writes to its page and so copies it (copy on
write): a full collection in the child, while it imports matplotlib, touched the whole
heap of the parent.

**Started at the process's entry** (:func:`prestart`): ``phsdesign design`` without
``--no-plot`` forks its worker in :func:`phsdesign.main`, as soon as numpy is imported
(which parent and child share), before the command line's own imports (typer, the
commands, scipy); the ``design`` command then takes it (:func:`take`), and
:func:`discard` ends one that no command took (a usage error, say). This starts the
child's imports 0.05-0.1 s earlier than a fork in the command: on two cores they take
longer than the parent's path to the figure's data.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import sys
import threading
import time

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: Where a worker may fork: not on macOS (its system frameworks do not survive a fork
#: of a process that used them), nowhere without os.fork.
CAN_FORK = hasattr(os, "fork") and sys.platform != "darwin"


class FigureWorker:
    """``with FigureWorker() as w:`` a child importing matplotlib from the start of the
    block; ``w.submit(name, *args)`` has it draw ``phsdesign.plots.<name>(*args)``;
    ``w.result()`` is ``(png bytes, seconds the drawing took)`` or None (module
    docstring). ``enabled=False`` (no figure wanted) starts no child."""

    #: Seconds the parent waits for the figure before it kills the child and draws
    #: it itself (the child takes 0.1-0.5 s; more means it hangs).
    timeout = 60.0

    def __init__(self, enabled: bool = True, dpi: int = 130):
        self.enabled, self.dpi = enabled and CAN_FORK, dpi
        self.pid: int | None = None
        self._req: int | None = None
        self._resp: int | None = None
        self._submitted = False
        self._started = False  # entered once (the pre-started worker is entered twice)
        self._froze = False  # this worker froze the collector's objects (gc.freeze)
        self._closed = False

    def __enter__(self):
        if self.enabled and not self._started:
            self._started = True
            try:
                self._start()
            except BaseException:  # a Ctrl-C held during the fork, raised at its end:
                self.close()  # no __exit__ will run, so the child is ended here
                raise
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _start(self):
        import warnings

        req_r, req_w = os.pipe()
        resp_r, resp_w = os.pipe()
        parent = os.getpid()
        # no KeyboardInterrupt between the fork and the bookkeeping (an unrecorded
        # child would wait for a request until the parent's exit). Blocking SIGINT in
        # this thread is not enough where the process has other threads (OpenBLAS's
        # pool, a library caller's): the kernel hands the signal to one of them and
        # Python raises it here all the same. So a Ctrl-C meanwhile is also held by
        # the handler (Python runs handlers in the main thread only) and raised once
        # the child is recorded; __enter__ then ends the child. The mask stays for
        # the child, which ignores SIGINT before it unblocks it.
        held = []
        old_handler = (signal.getsignal(signal.SIGINT)
                       if threading.current_thread() is threading.main_thread() else None)
        if old_handler is not None:  # None: not a Python handler, not restorable
            signal.signal(signal.SIGINT, lambda *a: held.append(a))
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            try:
                with warnings.catch_warnings():
                    # Python 3.12+ warns about forking a process that has threads
                    # (here OpenBLAS's idle pool, which its at-fork handler shuts
                    # down): the child runs only this module's code, in one thread,
                    # and leaves by os._exit
                    warnings.simplefilter("ignore", DeprecationWarning)
                    if gc.get_freeze_count() == 0:  # not a caller's own frozen objects
                        gc.freeze()
                        self._froze = True
                    pid = os.fork()
            except OSError:  # no memory or no process slot: draw in-process
                for fd in (req_r, req_w, resp_r, resp_w):
                    os.close(fd)
                self._unfreeze()
            else:
                if pid == 0:  # the child: never returns
                    _child(req_r, resp_w, parent, self.dpi)
                os.close(req_r)
                os.close(resp_w)
                self.pid, self._req, self._resp = pid, req_w, resp_r
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)  # a held one runs now
            if old_handler is not None:
                signal.signal(signal.SIGINT, old_handler)
        if held:  # the Ctrl-C, as the caller's handler takes it
            if callable(old_handler):
                old_handler(*held[0])
            elif old_handler == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)

    def submit(self, name: str, *args) -> bool:
        """Have the child draw ``phsdesign.plots.<name>(*args)`` (picklable ``args``;
        up to the pipe's 64 kB, n_c < 1365 for the design's figure, the pipe takes them
        without waiting for the child; more waits for the child to read them, at most
        :attr:`timeout`, after which a child that reads nothing is killed). Returns
        whether the child took the request."""
        if self.pid is None or self._submitted:
            return False
        self._submitted = True
        try:
            os.set_blocking(self._req, False)
            done = _write_all(self._req, pickle.dumps((name, args), pickle.HIGHEST_PROTOCOL),
                              deadline=time.monotonic() + self.timeout)
        except OSError:  # the child is gone (BrokenPipeError)
            done = False
        finally:
            os.close(self._req)  # the end of the request
            self._req = None
        if not done:  # a child that does not read (hung, or gone): no answer will come
            self._reap(kill=True)
        return done

    def result(self) -> tuple[bytes, float] | None:
        """The PNG of the submitted figure and the seconds it took to draw, once the
        child has sent it; None when the child failed (the caller draws it)."""
        if self.pid is None or not self._submitted or self._resp is None:
            return None
        try:
            data = _read_all(self._resp, deadline=time.monotonic() + self.timeout)
        finally:
            os.close(self._resp)
            self._resp = None
        self._reap(kill=data is None)
        if data is None:  # a hung child: killed, and the figure drawn in-process
            return None
        try:
            status, png, seconds = pickle.loads(data)
        except Exception:  # killed mid-message, or nothing sent
            return None
        return (png, seconds) if status == "ok" else None

    def close(self):
        """Kill the child if it still runs, reap it, close the pipes (again: nothing)."""
        self._closed = True
        for name in ("_req", "_resp"):
            fd = getattr(self, name)
            if fd is not None:
                os.close(fd)
                setattr(self, name, None)
        self._reap(kill=True)
        self._unfreeze()

    def _unfreeze(self):
        if self._froze:
            self._froze = False
            gc.unfreeze()

    def _reap(self, kill: bool):
        if self.pid is None:
            return
        if kill:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:  # reaped already (SIGCHLD ignored)
            pass
        self.pid = None  # only now: interrupted before, close() kills it


def _child(req: int, resp: int, parent: int, dpi: int):
    """The child's whole life (module docstring): imports, one figure, os._exit."""
    code = 1
    try:
        gc.disable()  # a short life, and no page of the parent's heap touched (docstring)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        _die_with_parent(parent)
        null = os.open(os.devnull, os.O_RDWR)
        for fd in (0, 1, 2):
            os.dup2(null, fd)
        _close_inherited(keep={0, 1, 2, req, resp})
        from matplotlib.backends import backend_agg  # noqa: F401 (what savefig draws with)

        from .. import plots
        from . import common  # noqa: F401 (matplotlib's figure machinery, the Agg backend)

        data = _read_all(req)
        os.close(req)
        if data:
            name, args = pickle.loads(data)
            t0 = time.perf_counter()
            try:
                png = plots.render_png(getattr(plots, name)(*args), dpi=dpi)
                msg = ("ok", png, time.perf_counter() - t0)
            except Exception as exc:  # the parent draws it and sees it
                msg = ("error", f"{type(exc).__name__}: {exc}", 0.0)
            _write_all(resp, pickle.dumps(msg, pickle.HIGHEST_PROTOCOL))
        code = 0
    except BaseException:  # nothing may reach the parent's frames
        pass
    finally:
        os._exit(code)


def _die_with_parent(parent: int):
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(ctypes.c_int(_PR_SET_PDEATHSIG), ctypes.c_ulong(signal.SIGKILL),
                       ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
        except (OSError, AttributeError):  # then the end of file on the request pipe
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _close_inherited(keep: set):
    """Close every file descriptor but ``keep`` (a lock's among them, in a library
    caller that holds one)."""
    try:
        fds = [int(f) for f in os.listdir("/proc/self/fd")]  # the listing's own fd too
    except OSError:
        fds = range(1024)  # without /proc: the usual limit (closerange up to a
        # SC_OPEN_MAX of 1e6 would take longer than the figure)
    for fd in fds:
        if fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass


def _write_all(fd: int, data: bytes, deadline: float | None = None) -> bool:
    """Write all of ``data``; False if ``deadline`` (time.monotonic()) passes first
    (``fd`` non-blocking then, so that no write waits past it)."""
    import select

    view = memoryview(data)
    while view:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([], [fd], [], left)[1]:
                return False
        try:
            view = view[os.write(fd, view):]
        except BlockingIOError:  # writable for select, but not for this many bytes
            continue
    return True


def _read_all(fd: int, deadline: float | None = None) -> bytes | None:
    """Everything until the end of file; None if ``deadline`` (time.monotonic())
    passes first."""
    import select

    chunks = []
    while True:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                return None
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


#: The worker :func:`prestart` started, until a command takes it or :func:`discard`.
_prestarted: FigureWorker | None = None


def wants_figure(args) -> bool:
    """Whether the command line ``args`` is ``phsdesign design`` with its figure (no
    ``--no-plot``, no help): the one command whose worker :func:`prestart` starts."""
    words = [a for a in args if not a.startswith("-")]
    return (words[:1] == ["design"] and "--no-plot" not in args
            and not {"--help", "-h", "--version"} & set(args))


def prestart(args) -> None:
    """Start the figure worker of the command line ``args`` now, if it has one
    (:func:`wants_figure`): called by :func:`phsdesign.main` at the process's entry,
    before any lock. A Ctrl-C meanwhile propagates, with the child ended."""
    global _prestarted
    if not (CAN_FORK and _prestarted is None and wants_figure(args)):
        return
    import numpy  # noqa: F401 (shared by parent and child: imported once, before the fork)

    w = _prestarted = FigureWorker()  # registered first: discard() ends it on every path
    w.__enter__()


def take(enabled: bool = True) -> FigureWorker:
    """The worker :func:`prestart` started, if any and not closed (ended, and a new
    disabled one returned, when ``enabled`` is False), else a new
    ``FigureWorker(enabled)``. Use it as ``with take(...) as w:``; the block's end
    closes it either way. The pre-started one stays registered, so that :func:`discard`
    (in :func:`phsdesign.main`'s ``finally``) ends it also when a Ctrl-C comes between
    this return and the ``with`` block's entry (from Python 3.11 on, a signal can be
    raised there, before ``__enter__``'s body)."""
    w = _prestarted
    if w is not None and enabled and not w._closed:
        return w
    discard()
    return FigureWorker(enabled=enabled)


def discard() -> None:
    """End the pre-started worker: the one no command took, or a taken one that a
    Ctrl-C kept from its ``with`` block (closing a closed worker does nothing)."""
    global _prestarted
    w, _prestarted = _prestarted, None
    if w is not None:
        w.close()
