"""Interrupts (issue 14): Ctrl-C stops a batch run promptly and keeps what finished; no
worker process outlives the main process, whether it is interrupted or killed.

Each test starts the real command (the ``phsdesign`` script) in a subprocess, waits
until at least one result file exists (the run is then in its worker pool), signals
the main process and checks, through /proc, that every worker seen before the signal
is gone within a few seconds. The points are slow enough (a refined verification of
about 1 s each, eight of them on two workers) that the run is still going when the
signal arrives; the assertions say so when it was not.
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


def _wait_for(cond, timeout, what, run=None):
    t_end = time.monotonic() + timeout
    while not cond():
        if run is not None and run.poll() is not None:
            pytest.fail(f"the run ended (status {run.poll()}) before {what}:\n"
                        f"{run.stderr}")
        if time.monotonic() > t_end:
            pytest.fail(f"no {what} within {timeout} s")
        time.sleep(0.02)


def _until_running(run, points, min_workers=2):
    """Wait for a finished point and the worker processes; return the workers."""
    _wait_for(lambda: any(points.glob("*.json")), 60, "finished point", run)
    _wait_for(lambda: len(_children(run.pid)) >= min_workers, 10, "workers", run)
    run.kids = _children(run.pid)
    return run.kids


def _gone_within(kids, timeout):
    """Seconds until the last of ``kids`` is gone (fails after ``timeout``)."""
    t0 = time.monotonic()
    _wait_for(lambda: not any(_alive(p, s) for p, s in kids.items()), timeout,
              "end of the workers " + str(sorted(p for p, s in kids.items() if _alive(p, s))))
    return time.monotonic() - t0


def _sigint(run, timeout=5):
    """Seconds from SIGINT to the exit of the main process, and its stderr."""
    t0 = time.monotonic()
    os.kill(run.pid, signal.SIGINT)
    try:
        run.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"still running {timeout} s after SIGINT:\n{run.stderr}")
    return time.monotonic() - t0, run.stderr


def test_sigint_stops_sweep_and_keeps_finished_points(tmp_path, start):
    out = tmp_path / "sw"
    run = start([*SWEEP, "--out", str(out)], tmp_path)
    kids = _until_running(run, out / "points")
    dt, err = _sigint(run)
    assert run.poll() == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert dt < 3, f"{dt:.1f} s from SIGINT to exit"
    _gone_within(kids, 3)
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
    run.proc.kill()
    run.proc.wait(5)
    # the workers were busy (a point takes about 1 s): they must not finish it
    dt = _gone_within(kids, 3)
    assert dt < 3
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
    dt, err = _sigint(run)
    assert run.poll() == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert dt < 3, f"{dt:.1f} s from SIGINT to exit"
    _gone_within(kids, 3)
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
