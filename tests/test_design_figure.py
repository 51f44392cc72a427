"""eigenvalues.png drawn by the figure worker (phsdesign/plots/worker.py): the forked
child draws the figure the parent would draw, a failing child falls back to drawing
in-process, and no child outlives its design, whether the design ends, is interrupted
or is killed, nor holds a copy of the folder's lock.

The runs that signal a design use the real ``phsdesign`` script at n_c = 320 (a few
seconds of computation, during which the child has imported matplotlib and waits for
its data: it is alive when the signal comes). Nothing is judged by the clock: every
wait is for an event; :data:`HANG_S` only stops a hung run from hanging the suite.
"""

from __future__ import annotations

import gc
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from PIL import Image
from typer.testing import CliRunner

import phsdesign
from phsdesign import files
from phsdesign.cli import app
from phsdesign.plots import design as design_plots
from phsdesign.plots import worker
from phsdesign.plots.design import design_panel

BEAM = ROOT / "configs" / "beam.yaml"
SMALL = ["plant.n_c=40", "design.R_c=5"]
SCRIPT = Path(sys.executable).with_name("phsdesign")
HANG_S = 600
linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
needs_fork = pytest.mark.skipif(not worker.CAN_FORK, reason="no fork: no worker")


@pytest.fixture(scope="module")
def small():
    return phsdesign.design(phsdesign.load_config(BEAM, SMALL))


def _png(data: bytes) -> Image.Image:
    img = Image.open(io.BytesIO(data))
    img.load()  # decodes the whole image
    return img


def _in_process(d) -> bytes:
    return files.render_png(design_plots.design_eigenvalues(d))


def _alive(pid) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rindex(")") + 2] not in "ZX"


def _children(pid) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                text = (d / "stat").read_text()
            except OSError:
                continue
            if int(text[text.rindex(")") + 2:].split()[1]) == pid and _alive(d.name):
                kids.append(int(d.name))
    return kids


def _wait_for(cond, what):
    t_end = time.monotonic() + HANG_S
    while not cond():
        if time.monotonic() > t_end:
            pytest.fail(f"hung: no {what} after {HANG_S} s")
        time.sleep(0.01)


# ------------------------------------------------------------------ the library
@needs_fork
def test_worker_draws_the_figure_of_the_parent(small):
    with worker.FigureWorker() as w:
        pid = w.pid
        assert pid is not None
        assert w.submit("design_figure", *design_panel(small))
        png, seconds = w.result()
        assert w.pid is None  # reaped
    assert seconds > 0
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)
    img = _png(png)
    assert img.size == (832, 624)  # 6.4 x 4.8 in at 130 dpi
    # the same figure, pixel for pixel, as the parent draws it
    ref = _png(_in_process(small))
    np.testing.assert_array_equal(np.asarray(img), np.asarray(ref))


@pytest.mark.parametrize("how", ["dies", "raises"])
def test_a_failing_child_falls_back_to_drawing_in_process(small, tmp_path, monkeypatch,
                                                          how):
    parent = os.getpid()
    real = design_plots.design_figure

    def broken(*args):
        if os.getpid() != parent:  # only in the child
            if how == "dies":
                os._exit(3)
            raise RuntimeError("the child's figure failed")
        return real(*args)

    monkeypatch.setattr(design_plots, "design_figure", broken)
    with worker.FigureWorker() as w:
        got = files.write_design(small, tmp_path / "d", update_latest=False, figures=w)
        assert w.pid is None  # the child was reaped once its answer (none) came
    png = (tmp_path / "d" / "eigenvalues.png").read_bytes()
    assert got["png"] == tmp_path / "d" / "eigenvalues.png"
    np.testing.assert_array_equal(np.asarray(_png(png)), np.asarray(_png(_in_process(small))))
    timings = json.loads((tmp_path / "d" / "design.json").read_text())["timings_s"]
    assert timings["plot"] > 0


def test_the_error_of_the_figure_is_the_in_process_one(small, tmp_path, monkeypatch):
    def broken(*args):
        raise ValueError("no figure for these eigenvalues")

    monkeypatch.setattr(design_plots, "design_figure", broken)
    with worker.FigureWorker() as w, pytest.raises(ValueError, match="no figure for"):
        files.write_design(small, tmp_path / "d", update_latest=False, figures=w)
    assert not (tmp_path / "d").exists()  # the transaction published nothing


def test_without_fork_the_figure_is_drawn_in_process(small, tmp_path, monkeypatch):
    monkeypatch.setattr(worker, "CAN_FORK", False)
    with worker.FigureWorker() as w:
        assert w.pid is None
        assert not w.submit("design_figure", *design_panel(small))
        assert w.result() is None
        files.write_design(small, tmp_path / "d", update_latest=False, figures=w)
    _png((tmp_path / "d" / "eigenvalues.png").read_bytes())
    with worker.FigureWorker(enabled=False) as w:  # --no-plot starts no child
        assert w.pid is None


@needs_fork
def test_a_worker_left_unused_is_killed_and_reaped():
    with worker.FigureWorker() as w:
        pid = w.pid
    assert w.pid is None
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)


@linux
@needs_fork
def test_prestart_take_discard_leave_no_child_and_no_frozen_objects():
    """The worker phsdesign.main starts at the entry: taken by the command and closed by
    its block, or never taken (a usage error), or hit by a Ctrl-C between take() and
    the block's __enter__ (where Python 3.11+ can raise a signal: imitated here by a
    trace function raising at that call). Each time no child is left, and the objects
    frozen at the fork are unfrozen."""
    assert gc.get_freeze_count() == 0
    enter = worker.FigureWorker.__enter__.__code__

    def ctrl_c_at_enter(frame, event, arg):
        if event == "call" and frame.f_code is enter:
            raise KeyboardInterrupt
        return None

    for case in ("taken", "not taken", "Ctrl-C before the block"):
        worker.prestart(["design", "configs/beam.yaml"])
        pid = worker._prestarted.pid
        assert _alive(pid) and gc.get_freeze_count() > 0
        try:
            if case == "taken":
                with worker.take() as w:
                    assert w.pid == pid
            elif case == "Ctrl-C before the block":
                with pytest.raises(KeyboardInterrupt):
                    sys.settrace(ctrl_c_at_enter)
                    try:
                        with worker.take():
                            pass
                    finally:
                        sys.settrace(None)
        finally:
            worker.discard()
        assert not _alive(pid), case
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, 0)
        assert gc.get_freeze_count() == 0, case
    assert worker.take(enabled=False).pid is None  # --no-plot, nothing pre-started


def test_wants_figure_only_for_design_with_its_figure():
    assert worker.wants_figure(["design", "c.yaml"])
    assert worker.wants_figure(["--debug", "design", "c.yaml", "--out", "d"])
    for args in (["design", "c.yaml", "--no-plot"], ["verify", "--nc", "200"],
                 ["design", "--help"], ["--version"], []):
        assert not worker.wants_figure(args), args


@needs_fork
def test_the_child_runs_no_atexit_handler_and_flushes_no_buffer(tmp_path):
    """The child leaves by os._exit: the parent's atexit handler runs once (in the
    parent), and what the parent had buffered on stdout appears once."""
    log = tmp_path / "atexit.txt"
    code = textwrap.dedent(f"""
        import atexit, os, sys
        import phsdesign
        from phsdesign.plots import worker
        from phsdesign.plots.design import design_panel
        atexit.register(lambda: open({str(log)!r}, "a").write(f"{{os.getpid()}}\\n"))
        sys.stdout.write("buffered before the fork;")  # a pipe: block-buffered
        d = phsdesign.design(phsdesign.load_config({str(BEAM)!r}, {SMALL!r}))
        with worker.FigureWorker() as w:
            w.submit("design_figure", *design_panel(d))
            png, _ = w.result()
        sys.stdout.write(f"png {{len(png)}} bytes; pid {{os.getpid()}}")
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=HANG_S)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("buffered before the fork;") == 1, res.stdout
    assert "png " in res.stdout
    assert log.read_text().split() == [res.stdout.rsplit("pid ", 1)[1]]


# ------------------------------------------------------------------ the command
def test_design_lists_and_publishes_the_worker_png(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "d"
    res = CliRunner().invoke(app, ["design", str(BEAM), "--out", str(out), "--json",
                                   *[a for s in SMALL for a in ("--set", s)]])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert str(out / "eigenvalues.png") in doc["files"]
    img = _png((out / "eigenvalues.png").read_bytes())
    assert img.size == (832, 624)
    assert not list(tmp_path.glob(".d.staging-*"))


def _start(tmp_path, out):
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "phsdesign"]
    return subprocess.Popen(
        [*exe, "design", str(BEAM), "--out", str(out), "--set", "plant.n_c=320",
         "--set", "design.R_c=0.04"], cwd=tmp_path, stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "stderr.txt", "w"), start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _the_child(proc):
    """The figure worker of design process ``proc``, once it has closed what it
    inherited (it then holds its two pipes and /dev/null only)."""
    found = []

    def ready():
        found[:] = [k for k in _children(proc.pid) if _only_pipes(k)]
        return bool(found) or proc.poll() is not None

    _wait_for(ready, "figure worker")
    assert proc.poll() is None, "the design ended before its figure worker was seen"
    return found[0]


def _only_pipes(pid) -> bool:
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
        targets = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in fds]
    except OSError:
        return False
    return all(t.startswith("pipe:") or t == os.devnull for t in targets)


def _held_here(pid, folder: Path) -> list[str] | None:
    """The files under ``folder`` (the design's lock, its staging folder, the parent's
    stderr) that process ``pid`` holds open; None if it is gone. The child opens files
    of its own while it imports matplotlib (modules, its font cache): those are not
    inherited copies, and may be open at any moment, so they are not counted."""
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
        targets = []
        for fd in fds:
            try:
                targets.append(os.readlink(f"/proc/{pid}/fd/{fd}"))
            except FileNotFoundError:  # closed between the listing and the read
                pass
    except OSError:
        return None
    inside = str(folder.resolve()) + os.sep
    return [t for t in targets if t.startswith(inside)]


@linux
@needs_fork
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_an_interrupted_design_leaves_no_child(tmp_path, sig):
    out = tmp_path / "d"
    proc = _start(tmp_path, out)
    try:
        child = _the_child(proc)
        # the design holds its folder's lock by now, or will: the child holds no copy
        _wait_for(lambda: (tmp_path / ".d.lock").exists() or proc.poll() is not None,
                  "the folder's lock")
        assert _held_here(child, tmp_path) == []
        if sig == signal.SIGINT:  # a terminal's Ctrl-C: the whole process group
            os.killpg(proc.pid, sig)
        else:
            proc.kill()
        rc = proc.wait(HANG_S)
        _wait_for(lambda: not _alive(child), "end of the figure worker")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = (tmp_path / "stderr.txt").read_text()
    if sig == signal.SIGINT:
        assert rc == 130, err
        assert err.strip().splitlines()[-1] == "interrupted" and "Traceback" not in err
        assert not list(tmp_path.glob(".d.staging-*"))
    else:
        assert rc == -signal.SIGKILL
    assert not out.exists()  # nothing published


@needs_fork
def test_a_hung_child_is_killed_and_the_figure_drawn_in_process(small, tmp_path,
                                                                 monkeypatch):
    parent = os.getpid()
    real = design_plots.design_figure

    def hangs(*args):
        if os.getpid() != parent:
            signal.pause()  # SIGINT is ignored in the child: only a kill ends this
        return real(*args)

    monkeypatch.setattr(design_plots, "design_figure", hangs)
    monkeypatch.setattr(worker.FigureWorker, "timeout", 1.0)  # an event, not a limit:
    # the child never answers, whatever the load
    with worker.FigureWorker() as w:
        pid = w.pid
        files.write_design(small, tmp_path / "d", update_latest=False, figures=w)
        assert w.pid is None
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)
    np.testing.assert_array_equal(np.asarray(_png((tmp_path / "d" / "eigenvalues.png")
                                                  .read_bytes())),
                                  np.asarray(_png(_in_process(small))))


@linux
@needs_fork
def test_ctrl_c_during_the_fork_leaves_no_child(monkeypatch):
    """A Ctrl-C that arrives while the worker forks is held (SIGINT blocked) and raised
    once the child is recorded, out of ``__enter__``: the ``with`` block never runs its
    ``__exit__``, so the worker itself must kill and reap the child it started."""
    real_fork = os.fork
    pids = []

    def fork_with_ctrl_c():
        # a Ctrl-C in the middle of the fork (to this thread: SIGINT is blocked in
        # it, so the signal is pending until the worker unblocks it)
        signal.raise_signal(signal.SIGINT)
        pid = real_fork()
        if pid:
            pids.append(pid)
        return pid

    monkeypatch.setattr(os, "fork", fork_with_ctrl_c)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with worker.FigureWorker():
                pytest.fail("the block ran")
    finally:
        signal.signal(signal.SIGINT, old)
        monkeypatch.setattr(os, "fork", real_fork)
        leftover = [p for p in pids if p in _children(os.getpid())]
        for p in leftover:
            os.kill(p, signal.SIGKILL)
            os.waitpid(p, 0)
    assert len(pids) == 1
    assert not leftover  # the child was not left running
    with pytest.raises(ChildProcessError):  # and it was reaped
        os.waitpid(pids[0], os.WNOHANG)


@needs_fork
def test_a_child_that_reads_no_request_does_not_hang_submit(monkeypatch):
    """A request larger than the pipe holds (the design's figure beyond n_c ~ 1365)
    waits for the child to read it: a child hung before it reads is killed after
    ``timeout`` and submit says it was not taken, so the caller draws the figure
    itself; without a deadline on the write, submit would wait forever."""
    import threading

    parent = os.getpid()
    real = worker._close_inherited

    def hangs(keep):
        if os.getpid() != parent:
            signal.pause()  # before the child reads its request
        return real(keep)

    monkeypatch.setattr(worker, "_close_inherited", hangs)
    monkeypatch.setattr(worker.FigureWorker, "timeout", 1.0)  # the child never reads
    big = {k: np.zeros(3000, complex) for k in ("A", "A_BK", "A_LC")}  # 144 kB
    got = []
    with worker.FigureWorker() as w:
        pid = w.pid
        t = threading.Thread(target=lambda: got.append(w.submit("design_figure", "t", big)),
                             daemon=True)
        t.start()
        t.join(HANG_S)
        if t.is_alive():  # unblock the write before failing
            os.kill(pid, signal.SIGKILL)
            t.join()
            pytest.fail(f"submit hung on a child that reads nothing ({HANG_S} s)")
        assert got == [False]
        assert w.pid is None and w.result() is None
    with pytest.raises(ChildProcessError):  # killed and reaped
        os.waitpid(pid, os.WNOHANG)
