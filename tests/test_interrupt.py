"""Interrupts (issue 14): Ctrl-C stops a batch run promptly and keeps what finished; no
worker process outlives the main process, whether it is interrupted or killed.

Each test starts the real command (the ``phsdesign`` script) in a subprocess, waits
until at least one result file exists (the run is then in its worker pool), freezes
the workers (SIGSTOP) so that the results stored at that moment are all there will
ever be unless the run goes on, signals the main process, lets the workers go on
once the main process has terminated them (SIGTERM pending), and checks, through
/proc, that every worker is gone and no task finished after the signal.

Nothing is judged by the clock (issue 21: a 5 s limit from SIGINT to exit failed on a
loaded machine): every wait is for an event (a file, a process state, a pending
signal, an exit); :data:`HANG_S` only stops a hung run from hanging the suite.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads /proc; the worker clean-up is for Linux")

SCRIPT = Path(sys.executable).with_name("phsdesign")
BEAM = ROOT / "configs" / "beam.yaml"
#: eight points of about 1 s each (the verification at n = 800 dominates)
SWEEP = ["sweep", str(BEAM), "--grid", "design.R_c=1,2,3,4,5,6,7,8", "--verify-nc", "800",
         "--jobs", "2"]


def _cmd(args):
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-c",
                                                 "from phsdesign.cli import main; main()"]
    return exe + args


class Run:
    """The command in a subprocess; output to files (a surviving worker holding a pipe
    would make reading it hang); whatever is left is killed at the end of the test."""

    def __init__(self, args, cwd):
        self.log = Path(cwd) / "stderr.txt"
        with open(self.log, "w") as err:
            # SIGINT back to its default in the child: a shell's background job (or a CI
            # runner) may ignore it, and Python then installs no KeyboardInterrupt handler
            self.proc = subprocess.Popen(
                _cmd(args), cwd=cwd, stdout=subprocess.DEVNULL, stderr=err,
                start_new_session=True,
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        self.pid = self.proc.pid
        self.kids = {}

    @property
    def stderr(self):
        return self.log.read_text()

    def poll(self):
        return self.proc.poll()

    def cleanup(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for p, s in self.kids.items():
            if _alive(p, s):
                os.kill(p, signal.SIGKILL)


@pytest.fixture
def start():
    runs = []

    def _start(args, cwd):
        runs.append(Run(args, cwd))
        return runs[-1]

    yield _start
    for r in runs:
        r.cleanup()


def _stat(pid):
    """(ppid, state, start time) of a process from /proc/<pid>/stat, or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    f = text[text.rindex(")") + 2:].split()
    return int(f[1]), f[0], int(f[19])


def _children(pid):
    """{child pid: start time} (the start time tells a reused pid apart)."""
    kids = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(d.name)) and st[0] == pid:
            kids[int(d.name)] = st[2]
    return kids


def _alive(pid, start):
    st = _stat(pid)
    return st is not None and st[2] == start and st[1] not in "ZX"


#: A wait that has seen no event for this long fails: a safety net for a hung run,
#: never the verdict of a test (the runs take seconds).
HANG_S = 600


def _wait_for(cond, what, run=None):
    """Wait for the event ``cond``; fail if ``run`` ends first."""
    t_end = time.monotonic() + HANG_S
    while not cond():
        if run is not None and run.poll() is not None:
            pytest.fail(f"the run ended (status {run.poll()}) before {what}:\n"
                        f"{run.stderr}")
        if time.monotonic() > t_end:
            pytest.fail(f"hung: no {what} after {HANG_S} s")
        time.sleep(0.02)


def _cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return None


def _until_running(run, points, min_workers=2):
    """Wait for a finished point and the worker processes; return the workers (the
    forked children: same command line as the main process)."""
    _wait_for(lambda: any(points.glob("*.json")), "finished point", run)
    me = _cmdline(run.pid)

    def workers():
        return {p: s for p, s in _children(run.pid).items() if _cmdline(p) == me}

    _wait_for(lambda: len(workers()) >= min_workers, "workers", run)
    run.kids = workers()
    return run.kids


def _signal_alive(kids, sig):
    for p, s in kids.items():
        if _alive(p, s):
            try:
                os.kill(p, sig)
            except ProcessLookupError:
                pass


def _state(pid):
    st = _stat(pid)
    return st[1] if st else "X"


def _pending(pid, sig) -> bool:
    """``sig`` is pending for process ``pid`` (/proc/<pid>/status SigPnd, ShdPnd)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    masks = [int(ln.split()[1], 16) for ln in text.splitlines()
             if ln.startswith(("SigPnd:", "ShdPnd:"))]
    return any(m >> (sig - 1) & 1 for m in masks)


def _freeze(kids):
    """SIGSTOP the workers and wait until each is stopped (or gone)."""
    _signal_alive(kids, signal.SIGSTOP)
    _wait_for(lambda: all(not _alive(p, s) or _state(p) == "T" for p, s in kids.items()),
              "stopped workers")


def _stored(points):
    return {p.name for p in points.glob("*.json")}


def _gone(kids):
    """Wait until every one of ``kids`` is gone (exited, or a zombie)."""
    _wait_for(lambda: not any(_alive(p, s) for p, s in kids.items()),
              "end of the workers " + str(sorted(p for p, s in kids.items() if _alive(p, s))))


def _sigint(run, kids, points):
    """SIGINT to the main process while its workers are frozen: wait until it has
    terminated them (SIGTERM pending, or killed), let them go on (they die of the
    SIGTERM), wait for its exit. Returns (status, stderr, results stored at the
    signal, seconds from the signal to the exit (for the record only))."""
    at_signal = _stored(points)
    t0 = time.monotonic()
    os.kill(run.pid, signal.SIGINT)
    _wait_for(lambda: all(not _alive(p, s) or _pending(p, signal.SIGTERM)
                          for p, s in kids.items()), "SIGTERM to the workers", run)
    _signal_alive(kids, signal.SIGCONT)
    _wait_for(lambda: run.poll() is not None, "exit after SIGINT")
    return run.poll(), run.stderr, at_signal, time.monotonic() - t0


def test_sigint_stops_sweep_and_keeps_finished_points(tmp_path, start):
    out = tmp_path / "sw"
    run = start([*SWEEP, "--out", str(out)], tmp_path)
    kids = _until_running(run, out / "points")
    _freeze(kids)
    rc, err, at_signal, dt = _sigint(run, kids, out / "points")
    print(f"SIGINT to exit: {dt:.2f} s")
    assert rc == 130, err
    assert "interrupted" in err and "Traceback" not in err
    _gone(kids)
    # stopped at once: no task finished after the signal (the running ones were
    # terminated, the queued ones never started)
    assert _stored(out / "points") == at_signal
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    js = json.loads((out / "sweep.json").read_text())
    assert js["complete"] is False and js["points_total"] == 8
    # stopped early: some points never ran (with no interrupt all eight would be here)
    assert 1 <= len(rows) < 8, len(rows)
    assert len(js["points"]) == len(rows)
    done = {p.stem for p in (out / "points").glob("*.json")}
    assert len(done) < 8
    for r, p in zip(rows, js["points"], strict=True):
        assert r["status"] == "ok", r["reason"]
        assert r["config_hash"] in done  # every listed point finished and was stored
        assert float(r["design.R_c"]) == p["params"]["design.R_c"]
    # grid order is kept
    assert [float(r["design.R_c"]) for r in rows] == sorted(float(r["design.R_c"])
                                                            for r in rows)
    assert not list(out.glob("sweep_*.png"))


def test_sigkill_of_sweep_leaves_no_workers(tmp_path, start):
    out = tmp_path / "sw"
    run = start([*SWEEP, "--out", str(out)], tmp_path)
    kids = _until_running(run, out / "points")
    _freeze(kids)
    at_kill = _stored(out / "points")
    run.proc.kill()
    run.proc.wait()
    # the workers were busy: they die with the main process (PR_SET_PDEATHSIG kills
    # even a stopped one), or at the latest by their watchdog once they go on
    _signal_alive(kids, signal.SIGCONT)
    _gone(kids)
    assert _stored(out / "points") == at_kill  # none finished its task
    assert not (out / "sweep.csv").exists()


@pytest.fixture(scope="module")
def design_dir(tmp_path_factory):
    from phsdesign import design, files, load_config

    d = tmp_path_factory.mktemp("design") / "d"
    files.write_design(design(load_config(BEAM)), d, plot=False, update_latest=False)
    return d


def test_sigint_stops_robust_and_keeps_finished_samples(tmp_path, design_dir, start):
    out = tmp_path / "r"
    run = start(["robust", str(design_dir), "--samples", "40", "--nc", "600",
                   "--baseline", "lqg", "--jobs", "2", "--out", str(out)], tmp_path)
    kids = _until_running(run, out / "points")
    _freeze(kids)
    rc, err, at_signal, dt = _sigint(run, kids, out / "points")
    print(f"SIGINT to exit: {dt:.2f} s")
    assert rc == 130, err
    assert "interrupted" in err and "Traceback" not in err
    _gone(kids)
    assert _stored(out / "points") == at_signal  # stopped at once
    stored = list((out / "points").glob("*.json"))
    assert 1 <= len(stored) < 40
    js = json.loads((out / "robust.json").read_text())
    assert js["complete"] is False and js["samples"] == 40
    rows = list(csv.DictReader((out / "robust.csv").open()))
    samples = {int(r["sample"]) for r in rows}
    assert len(samples) == js["samples_done"] <= len(stored)
    assert {r["controller"] for r in rows} == {"spr", "lqg"}
    assert len(rows) == 2 * len(samples)
    stored_samples = {json.loads(p.read_text())["sample"]["sample"] for p in stored}
    assert samples <= stored_samples
    assert not (out / "robust.png").exists()
