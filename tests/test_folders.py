"""Design folders as one unit (issue 14): SIGINT and SIGKILL at random moments of a
design, two writers into one folder, a verify racing a re-design.

Every test starts the real ``phsdesign`` script in subprocesses (output to files, SIGINT
back to its default in the child, a session of its own, so that every process it starts
can be found and killed). The folder is judged against the files a normal run of each
design writes: after anything, ``DIR`` holds exactly the old complete set (byte for byte
as before) or the new complete set (loadable, its config.yaml, design.npz, design.json,
controller.npz and design.mat of one design), never a mix.

The two designs: OLD = R_c 5 with ``--mat`` and the plot (7 files), NEW = R_c 10 with
``--no-plot`` (4 files), so a stale design.mat, controller.mat or eigenvalues.png of
OLD beside NEW is caught, and so is any file of the other design (R_c differs).
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="renameat2, /proc and signals as on Linux")

SCRIPT = Path(sys.executable).with_name("phsdesign")
BEAM = ROOT / "configs" / "beam.yaml"
#: the two designs of the module docstring, and their R_c
ARGS = {"old": ["--set", "design.R_c=5", "--mat"],
        "new": ["--set", "design.R_c=10", "--no-plot"]}
R_C = {"old": 5.0, "new": 10.0}
#: a third design (n_c = 160 admits R_c < 0.226 only)
OTHER = ["--set", "plant.n_c=160", "--set", "design.R_c=0.2", "--no-plot"]
#: a cheap pair (n_c = 40, about 1 s each, mostly start-up), distinguishable by --mat
CHEAP = {"x": ["--set", "plant.n_c=40", "--set", "design.R_c=5", "--mat", "--no-plot"],
         "y": ["--set", "plant.n_c=40", "--set", "design.R_c=10", "--no-plot"]}
R_C_CHEAP = {"x": 5.0, "y": 10.0}


def _cmd(args):
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-c",
                                                 "from phsdesign.cli import main; main()"]
    return exe + [str(a) for a in args]


def _design(out, extra):
    return ["design", BEAM, "--out", out, *extra]


def _sigint_default():
    # a background job (or a CI runner) may ignore SIGINT; Python then installs no
    # KeyboardInterrupt handler
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Proc:
    """A command in a subprocess of its own session; stdout/stderr to files."""

    count = 0

    def __init__(self, args, cwd):
        Proc.count += 1
        logs = Path(cwd) / "logs"
        logs.mkdir(exist_ok=True)
        self.out_log = logs / f"{Proc.count}.out"
        self.err_log = logs / f"{Proc.count}.err"
        with open(self.out_log, "w") as o, open(self.err_log, "w") as e:
            self.proc = subprocess.Popen(_cmd(args), cwd=cwd, stdout=o, stderr=e,
                                         start_new_session=True,
                                         preexec_fn=_sigint_default,
                                         env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.t0 = time.monotonic()
        self.pid = self.proc.pid
        self.sid = self.pid
        self.ended = None

    @property
    def stdout(self):
        return self.out_log.read_text()

    @property
    def stderr(self):
        return self.err_log.read_text()

    def poll(self):
        rc = self.proc.poll()
        if rc is not None and self.ended is None:
            self.ended = time.monotonic()
        return rc

    def wait(self, timeout=60):
        t_end = time.monotonic() + timeout
        while self.poll() is None:
            if time.monotonic() > t_end:
                pytest.fail(f"{self.proc.args[1:3]} still running after {timeout} s:\n"
                            f"{self.stderr}")
            time.sleep(0.005)
        return self.proc.returncode

    def cleanup(self):
        for pid in _session(self.sid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def start():
    runs = []

    def _start(args, cwd):
        runs.append(Proc(args, cwd))
        return runs[-1]

    yield _start
    for r in runs:
        r.cleanup()


def _session(sid):
    """Live (not zombie) processes of session ``sid`` (every descendant of a
    ``start_new_session`` child, unless it left the session)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            text = (d / "stat").read_text()
        except OSError:
            continue
        f = text[text.rindex(")") + 2:].split()
        if int(f[3]) == sid and f[0] not in "ZX":
            pids.append(int(d.name))
    return pids


def _no_survivors(run, timeout=3.0):
    t_end = time.monotonic() + timeout
    while (left := _session(run.sid)) and time.monotonic() < t_end:
        time.sleep(0.02)
    assert not left, f"processes {left} outlived phsdesign (pid {run.pid})"


def _until(cond, run, timeout, what):
    """Wait for ``cond``; fail if ``run`` ends first or after ``timeout`` s."""
    t_end = time.monotonic() + timeout
    while not cond():
        if run.poll() is not None:
            pytest.fail(f"the run ended (status {run.poll()}) before {what}:\n{run.stderr}")
        if time.monotonic() > t_end:
            pytest.fail(f"no {what} within {timeout} s")
        time.sleep(0.002)
    return time.monotonic()


def _leftovers(out):
    """Staging (and fallback) folders of ``out`` left beside it."""
    return sorted(p.name for p in out.parent.glob(f".{out.name}.*")
                  if p.name.startswith((f".{out.name}.staging-", f".{out.name}.old-")))


def _snapshot(folder):
    """{name: sha256} of the entries of ``folder`` (subfolders marked)."""
    snap = {}
    for p in sorted(folder.iterdir()):
        snap[p.name] = "<dir>" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return snap


def _check_design(out, names, r_c, n_c=80):
    """``out`` holds exactly ``names``, all of one complete design with R_c = ``r_c``."""
    import scipy.io

    from phsdesign import files
    from phsdesign.spec.config import config_hash

    assert sorted(os.listdir(out)) == sorted(names)
    src = files.load_source(out)  # loadable; plant and controller checked against config
    cfg = src.config
    assert cfg["design"]["R_c"] == r_c and cfg["plant"]["n_c"] == n_c
    with np.load(out / "design.npz") as z:
        assert float(z["alpha"]) == r_c
        design_Ac = z["Ac"]
    with np.load(out / "controller.npz") as c:
        np.testing.assert_array_equal(c["Ac"], design_Ac)
    summary = json.loads((out / "design.json").read_text())
    assert summary["alpha"] == r_c and summary["n_c"] == n_c
    assert summary["config_hash"] == config_hash(cfg)
    if "design.mat" in names:
        assert float(scipy.io.loadmat(out / "design.mat")["alpha"].squeeze()) == r_c
        np.testing.assert_array_equal(scipy.io.loadmat(out / "controller.mat")["A"],
                                      design_Ac)
    for p in out.glob("verify_*.json"):  # results in a design folder are of its design
        assert json.loads(p.read_text())["config_hash"] == summary["config_hash"], p.name
    return summary["config_hash"]


@dataclass
class Ref:
    folder: Path
    names: list
    stage_s: float  # from start until the staging folder appeared (the lock is held)
    swap_s: float  # ... until the folder was renamed into place
    total_s: float  # from start until exit


@pytest.fixture(scope="module")
def refs(tmp_path_factory):
    """A normal run of each design: its files, and when its staging folder appeared."""
    base = tmp_path_factory.mktemp("refs")
    out = {}
    for which in ("old", "new"):
        folder = base / which
        run = Proc(_design(folder, ARGS[which]), base)
        t_stage = _until(lambda f=folder: _leftovers(f), run, 60, "staging folder")
        t_swap = _until(folder.exists, run, 60, "swap")  # renamed into place
        assert run.wait() == 0, run.stderr
        names = sorted(os.listdir(folder))
        _check_design(folder, names, R_C[which])
        assert not _leftovers(folder)
        out[which] = Ref(folder, names, t_stage - run.t0, t_swap - run.t0,
                         run.ended - run.t0)
    print("normal runs:", {w: f"staging at {r.stage_s:.2f} s, swap at {r.swap_s:.2f} s, "
                              f"exit at {r.total_s:.2f} s" for w, r in out.items()})
    assert {"design.mat", "controller.mat", "eigenvalues.png"} <= set(out["old"].names)
    assert set(out["new"].names) == {"config.yaml", "design.npz", "controller.npz",
                                     "design.json", ".phsdesign"}
    return out


def _other(which):
    return "new" if which == "old" else "old"


def _kill_trials(tmp_path, refs, start, sig, trials, seed, at_event=0):
    """Designs into a folder holding the other design, each signalled after a seeded
    random delay; after a kill that left a staging folder (and after the last one) a
    design run to its end. Returns the tally of the moments the signals landed.

    The first ``at_event`` trials are signalled at the moment their staging folder is
    seen, so that the design's own window gets signals whatever the load (the random
    delays come from the reference runs' durations, measured under another load)."""
    out = tmp_path / "d"
    shutil.copytree(refs["old"].folder, out)
    cur = "old"
    rng = random.Random(seed)
    tally = Counter()
    for i in range(trials):
        u = (i + rng.random()) / trials  # stratified: every part of the run gets one
        nxt = _other(cur)
        before = _snapshot(out)
        run = start(_design(out, ARGS[nxt]), tmp_path)
        if i < at_event or sig == signal.SIGINT or i % 2:
            # from the moment the command holds the folder (the interpreter's start-up,
            # before phsdesign's handler, is not the command's); for SIGKILL every
            # other trial, so that the design's own window gets signals however short
            # it is against the start-up (it shrank when the LQR stopped importing
            # python-control)
            base = _until(lambda: _leftovers(out), run, 60, "staging folder")
            delay = 0.0 if i < at_event else u * 1.15 * (refs[nxt].total_s - refs[nxt].stage_s)
        else:
            base, delay = run.t0, u * 1.15 * refs[nxt].total_s
        while run.poll() is None and time.monotonic() < base + delay:
            time.sleep(0.002)
        staged = bool(_leftovers(out))
        finished = run.poll() is not None
        if not finished:
            run.proc.send_signal(sig)  # still unreaped: the pid is still the child's
        rc = run.wait(10)
        _no_survivors(run)
        state = cur if _snapshot(out) == before else nxt
        if state == nxt:
            _check_design(out, refs[nxt].names, R_C[nxt])
        where = f"trial {i}: {sig.name} {delay:.2f} s after {'staging' if sig == 2 else 'start'}"
        done = "wrote " in run.stdout  # the command's last line: it had finished
        if rc == 0:  # ended before the signal (or while exiting): the new design is in
            assert state == nxt and done, where
            moment = "after the run"
        elif sig == signal.SIGINT and rc == -signal.SIGINT:
            # the signal came after the command, while the interpreter shut down (its
            # handler is gone then): a shell shows 130 too, and all is written
            assert done and state == nxt and not run.stderr.strip(), f"{where}\n{run.stderr}"
            moment = "while exiting"
        else:
            if sig == signal.SIGINT:
                assert rc == 130, f"{where}: status {rc}\n{run.stderr}"
                assert run.stderr.strip().splitlines()[-1] == "interrupted", run.stderr
                assert "Traceback" not in run.stderr
            else:
                assert rc == -signal.SIGKILL, f"{where}: status {rc}"
            moment = ("after the swap" if state == nxt else
                      "during the design" if staged else "before the transaction")
        assert not finished or moment == "after the run"
        tally[moment] += 1
        cur = state
        if _leftovers(out) or i == trials - 1:
            tally["left staging"] += bool(_leftovers(out))
            # a further design succeeds, removes what the killed one left, replaces all
            cur = _other(state)
            again = start(_design(out, ARGS[cur]), tmp_path)
            assert again.wait() == 0, again.stderr
            assert not _leftovers(out), where
            _check_design(out, refs[cur].names, R_C[cur])
    return tally


def test_sigint_at_random_moments_of_design(tmp_path, refs, start):
    tally = _kill_trials(tmp_path, refs, start, signal.SIGINT, trials=7, seed=0, at_event=3)
    print("SIGINT", dict(tally))
    # the delays cover the design: most signals land while the staging folder is written
    assert tally["during the design"] >= 3, tally


@pytest.mark.slow  # 19 s; the SIGINT variant above stays in the fast suite
def test_sigkill_at_random_moments_of_design(tmp_path, refs, start):
    tally = _kill_trials(tmp_path, refs, start, signal.SIGKILL, trials=7, seed=1, at_event=2)
    print("SIGKILL", dict(tally))
    assert tally["during the design"] >= 2, tally
    # a killed design cannot clean up: its staging folder stays for the next one
    assert tally["left staging"] >= tally["during the design"], tally


def _one_error_line(run, out):
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert str(out) in lines[0], lines[0]
    return lines[0]


def test_second_design_into_a_locked_folder_fails_at_once(tmp_path, refs, start):
    """The first design is held (SIGSTOP) once it has its staging folder, so the two
    overlap for sure; the second fails at once, the first then finishes."""
    out = tmp_path / "d"
    shutil.copytree(refs["old"].folder, out)
    before = _snapshot(out)
    first = start(_design(out, ARGS["new"]), tmp_path)
    _until(lambda: _leftovers(out), first, 60, "staging folder of the first design")
    first.proc.send_signal(signal.SIGSTOP)
    assert (tmp_path / ".d.lock").exists()
    second = start(_design(out, OTHER), tmp_path)
    rc = second.wait(30)
    took = second.ended - second.t0
    assert rc == 2, second.stderr
    line = _one_error_line(second, out)
    assert f"pid {first.pid}" in line, line
    assert _snapshot(out) == before  # the second wrote nothing; the first not yet
    first.proc.send_signal(signal.SIGCONT)
    assert first.wait(60) == 0, first.stderr
    print(f"second design refused {took:.2f} s after its start: {line}")
    _check_design(out, refs["new"].names, R_C["new"])
    assert not _leftovers(out)


def test_two_designs_started_together_leave_one_design(tmp_path, refs, start):
    """The issue's original scenario ("two design runs into the same --out leave a
    folder mixed from both"), six times, both started at once (the lock's refusal
    itself is forced by a held first design in the test above)."""
    out = tmp_path / "d"
    names = {"x": sorted(set(refs["old"].names) - {"eigenvalues.png"}),
             "y": refs["new"].names}
    tally = Counter()
    for i in range(6):
        order = ("x", "y") if i % 2 == 0 else ("y", "x")
        runs = {w: start(_design(out, CHEAP[w]), tmp_path) for w in order}
        rcs = {w: r.wait(60) for w, r in runs.items()}
        for r in runs.values():
            _no_survivors(r)
        ok = [w for w in order if rcs[w] == 0]
        assert len(ok) >= 1 and all(rcs[w] in (0, 2) for w in order), (rcs, {
            w: r.stderr for w, r in runs.items()})
        for w in order:
            if rcs[w] == 2:
                _one_error_line(runs[w], out)
        if len(ok) == 1:
            tally["one refused"] += 1
            winner = ok[0]
        else:  # one after the other: the folder is the last one's
            tally["one after the other"] += 1
            winner = "x" if (out / "design.mat").exists() else "y"
        _check_design(out, names[winner], R_C_CHEAP[winner], n_c=40)
        assert not _leftovers(out)
    print("two designs at once:", dict(tally))
    # started together they overlap: the lock refused the second (without it both
    # would succeed, each in its own staging folder)
    assert tally["one refused"] >= 1, tally


@pytest.mark.slow  # 20 s; test_hardening's replaced-folder case stays in the fast suite
def test_verify_racing_a_redesign_never_writes_beside_the_new_design(tmp_path, refs, start):
    """A verify of the old design and a re-design of its folder, each held (SIGSTOP) at
    the point where the other must run: the result goes into the old folder before the
    swap (and away with it), or verify refuses with exit 2; never beside the new one."""
    # (a) verify has loaded the old design; the re-design swaps before verify writes
    out = tmp_path / "a"
    shutil.copytree(refs["old"].folder, out)
    ver = start(["verify", out, "--nc", "800", "--no-plot"], tmp_path)
    _until(lambda: "controller:" in ver.stdout, ver, 30, "design loaded by verify")
    ver.proc.send_signal(signal.SIGSTOP)
    assert not list(out.glob("verify_*"))
    red = start(_design(out, ARGS["new"]), tmp_path)
    assert red.wait(60) == 0, red.stderr
    ver.proc.send_signal(signal.SIGCONT)
    rc = ver.wait(60)
    assert rc == 2, f"status {rc}\n{ver.stderr}"
    line = _one_error_line(ver, out)
    assert "replaced by a re-design" in line, line
    _check_design(out, refs["new"].names, R_C["new"])  # no verify_* file at all

    # (b) a re-design is under way (staging); verify loads and writes before the swap
    out = tmp_path / "b"
    shutil.copytree(refs["old"].folder, out)
    red = start(_design(out, ARGS["new"]), tmp_path)
    _until(lambda: _leftovers(out), red, 60, "staging folder of the re-design")
    red.proc.send_signal(signal.SIGSTOP)
    ver = start(["verify", out, "--nc", "200", "--no-plot"], tmp_path)
    assert ver.wait(60) == 0, ver.stderr
    assert {"verify_nc200.json", "verify_nc200.npz"} <= set(os.listdir(out))
    _check_design(out, [*refs["old"].names, "verify_nc200.json", "verify_nc200.npz"],
                  R_C["old"])  # the old design's result beside the old design
    red.proc.send_signal(signal.SIGCONT)
    assert red.wait(60) == 0, red.stderr
    # the old design's verify went with the old folder
    _check_design(out, refs["new"].names, R_C["new"])


def test_redesign_removes_files_and_results_of_the_old_design(tmp_path, refs, start):
    out = tmp_path / "d"
    shutil.copytree(refs["old"].folder, out)  # with design.mat, controller.mat, the plot
    ver = start(["verify", out], tmp_path)   # verify.n_c = 200 of beam.yaml
    assert ver.wait(60) == 0, ver.stderr
    assert {f"verify_nc200.{s}" for s in ("json", "npz", "png")} <= set(os.listdir(out))
    red = start(_design(out, ARGS["new"]), tmp_path)
    assert red.wait(60) == 0, red.stderr
    _check_design(out, refs["new"].names, R_C["new"])
    assert not {"design.mat", "controller.mat", "eigenvalues.png"} & set(os.listdir(out))
    assert not list(out.glob("verify_*"))


_REDESIGN = """
import shutil, sys
from pathlib import Path
from phsdesign import files
with files.FolderTransaction(Path(sys.argv[1])) as tx:
    for p in Path(sys.argv[2]).iterdir():
        shutil.copy2(p, tx.stage / p.name)
"""


def test_old_result_refused_after_two_redesigns(tmp_path, refs):
    """A command that loaded a design (as verify does), then two re-designs by other
    processes. ext4 reuses the inode numbers of deleted folders (seen in 19 of 20 tries
    before the fix), so the second re-design's folder could get the loaded folder's
    number back and pass the identity check; the loaded folder's open handle
    (files._remember) keeps its number taken. Every attempt must be refused."""
    from phsdesign import files
    from phsdesign.errors import ConfigError

    out = tmp_path / "d"
    shutil.copytree(refs["old"].folder, out)
    for _ in range(8):
        files.load_design_files(out)
        loaded = files._LOADED[str(out.resolve())][1]
        for _ in range(2):  # re-design NEW twice (a design writes just these files)
            subprocess.run([sys.executable, "-c", _REDESIGN, str(out),
                            str(refs["new"].folder)], check=True)
        assert files._identity(out) != loaded
        assert sorted(os.listdir(out)) == refs["new"].names
        with pytest.raises(ConfigError, match="replaced"):
            files.save_json(out / "verify_nc200.json", {"config_hash": "of the old design"})
        assert "verify_nc200.json" not in os.listdir(out)
