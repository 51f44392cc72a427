"""Issue 21, "--json is always one document": every ending of every command (a usage
error that click finds before the command runs, bad input, an interrupt at any moment,
success) is one JSON object on stdout with --json, at most one line on stderr, and the
exit status the document states. Without --json a usage error is one line too.

The usage errors run in this process through the app (the same group ``main`` as the
script), a few through the real ``phsdesign`` script. The interrupts run the script on
a design and freeze it (SIGSTOP) at a moment seen from outside (numpy's or scipy's
library mapped, the result file written, some time after the imports began), then send
SIGINT and let it go on (SIGCONT): what it may answer follows from what was done at
the moment it was frozen, not from how long anything took.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT

from phsdesign.cli import app

BEAM = ROOT / "configs" / "beam.yaml"
WAVE = ROOT / "configs" / "wave.yaml"
SCRIPT = Path(sys.executable).with_name("phsdesign")
#: A run that hangs fails after this long (a safety net only: nothing is judged by it).
HANG_S = 600


def _doc(stdout: str) -> dict:
    """stdout is exactly one JSON object (json.loads refuses trailing data)."""
    doc = json.loads(stdout)
    assert isinstance(doc, dict), stdout
    return doc


def _lines(stderr: str) -> list[str]:
    return stderr.splitlines()


def check_ending(status, stdout, stderr, command, expect, *fragments):
    """The one ending: exit ``expect``; one JSON document stating it, whose error is
    the one line on stderr, holding ``fragments``."""
    assert status == expect, (status, stdout, stderr)
    doc = _doc(stdout)
    lines = _lines(stderr)
    assert len(lines) <= 1, stderr
    assert doc["command"] == command and doc["exit_status"] == status, doc
    assert isinstance(doc["files"], list)
    if expect != 0:
        assert lines == [doc["error"]], (lines, doc)
        for f in fragments:
            assert f in doc["error"], (f, doc["error"])
    return doc


# ---------------------------------------------------------------- usage errors
#: an option of each command that takes a number
NUMBER_OPT = {"discretize": "--nc", "verify": "--nc", "simulate": "--t-end",
              "reduce": "--order", "digital": "--dt", "robust": "--samples",
              "exact": "--band", "sweep": "--verify-nc", "paper": "--jobs"}
#: the required argument of the commands that have one
ARGUMENT = {"discretize": "CONFIG", "design": "CONFIG", "exact": "TARGET",
            "sweep": "CONFIG"}
COMMANDS = ("discretize", "design", "verify", "simulate", "reduce", "digital", "robust",
            "exact", "sweep", "paper")


def _cases():
    """(command, case, arguments, fragments the error line must hold)."""
    for cmd in COMMANDS:
        # the required argument given, so that only the case's own error is there
        base = [cmd, "given.yaml"] if cmd in ARGUMENT else [cmd]
        if cmd == "digital":
            base += ["--dt", "1e-4"]
        if cmd in NUMBER_OPT:
            opt = NUMBER_OPT[cmd]
            yield cmd, "bad type", [*base, opt, "abc"], (opt, "'abc'", "expected")
            yield cmd, "bad type after =", [*base, f"{opt}=1.5e"], (opt, "'1.5e'")
        yield cmd, "unknown option", [*base, "--bogus"], ("--bogus",)
        yield cmd, "extra argument", [*base, "a1", "a2", "a3"], ("a3", "expected")
        yield cmd, "option without its value", [*base, "--out"], ("--out", "nothing")
        yield cmd, "flag with a value", [*base, "--quiet=yes"], ("--quiet",)
        if cmd in ARGUMENT:
            yield cmd, "missing argument", [cmd], (ARGUMENT[cmd], "required", "nothing")
    yield "digital", "missing option", ["digital"], ("--dt", "required", "nothing")
    yield None, "unknown command", ["bogus"], ("COMMAND", "'bogus'", "verify")


CASES = list(_cases())
IDS = [f"{c[0]}-{c[1]}" for c in CASES]


@pytest.mark.parametrize("cmd, case, args, fragments", CASES, ids=IDS)
def test_usage_error_is_one_document(runner, cmd, case, args, fragments):
    # --json right after the command: at the end it would be the value of a bare --out
    args = [args[0], "--json", *args[1:]] if cmd else [*args, "--json"]
    r = runner.invoke(app, args)
    check_ending(r.exit_code, r.stdout, r.stderr, cmd, 2, *fragments)
    assert r.stderr.startswith("error: ")


def test_json_before_the_command(runner):
    r = runner.invoke(app, ["--json", "verify"])
    check_ending(r.exit_code, r.stdout, r.stderr, "verify", 2, "--json", "after the command")


@pytest.mark.parametrize("cmd, case, args, fragments", [
    *CASES, (None, "no command", ["--debug"], ("COMMAND", "nothing")),
    (None, "--quiet before the command", ["--quiet", "verify"], ("--quiet", "after"))],
    ids=[*IDS, "no command", "--quiet before the command"])
def test_usage_error_without_json_is_one_line(runner, cmd, case, args, fragments):
    r = runner.invoke(app, args)
    assert r.exit_code == 2, (r.exit_code, r.stdout, r.stderr)
    assert r.stdout == ""
    lines = _lines(r.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Usage:" not in r.stderr and "\u256d" not in r.stderr  # no click box
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def test_commands_known_before_the_imports_are_the_apps():
    """phsdesign.main names the command of an interrupted run before the CLI is
    imported; its list is the app's."""
    from typer.main import get_command

    import phsdesign

    assert set(phsdesign._COMMANDS) == set(get_command(app).commands) == set(COMMANDS)


def _script(args, **kw):
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "phsdesign"]
    return subprocess.run([*exe, *map(str, args)], capture_output=True, text=True,
                          timeout=HANG_S, **kw)


@pytest.mark.parametrize("args, cmd, fragments", [
    (["verify", "--nc", "abc"], "verify", ("--nc", "'abc'")),
    (["digital"], "digital", ("--dt",)),
    (["robust", "--samples", "x"], "robust", ("--samples", "'x'")),
])
def test_usage_errors_of_the_issue_through_the_script(tmp_path, args, cmd, fragments):
    r = _script([*args, "--json"], cwd=tmp_path)
    check_ending(r.returncode, r.stdout, r.stderr, cmd, 2, *fragments)
    r = _script(args, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == "" and len(_lines(r.stderr)) == 1, r.stderr


def test_bad_input_and_success_are_one_document(runner, tmp_path):
    r = runner.invoke(app, ["discretize", str(tmp_path / "missing.yaml"), "--json"])
    check_ending(r.exit_code, r.stdout, r.stderr, "discretize", 2, "missing.yaml")
    r = runner.invoke(app, ["discretize", str(WAVE), "--out", str(tmp_path / "p"),
                            "--json"])
    doc = check_ending(r.exit_code, r.stdout, r.stderr, "discretize", 0)
    assert r.stderr == "" and "error" not in doc and doc["files"]


# ---------------------------------------------------------------- interrupts, in process
def invoke(runner, args):
    try:
        return runner.invoke(app, args)
    except KeyboardInterrupt:
        pytest.fail(f"a KeyboardInterrupt escaped phsdesign {' '.join(args)}")


def test_interrupt_while_parsing_is_one_document(runner, monkeypatch):
    """A Ctrl-C while click parses the arguments (typer made it exit status 130 with
    no word at all)."""
    from typer.core import TyperCommand

    def interrupted(self, ctx, args):
        raise KeyboardInterrupt

    monkeypatch.setattr(TyperCommand, "parse_args", interrupted)
    r = runner.invoke(app, ["verify", "--json"])
    check_ending(r.exit_code, r.stdout, r.stderr, "verify", 130, "interrupted")
    r = runner.invoke(app, ["verify"])
    assert (r.exit_code, r.stdout, r.stderr) == (130, "", "interrupted\n")


@pytest.fixture
def python_sigint():
    """SIGINT handled by Python here (a background job may have it ignored); the
    handler of before is put back. :func:`invoke` turns an escaping interrupt into a
    failure of the test (not of the session)."""
    before = signal.getsignal(signal.SIGINT)
    if not callable(before):  # SIG_IGN, SIG_DFL, or a handler not set from Python
        pytest.skip("SIGINT is not handled by Python in this process")
    yield
    signal.signal(signal.SIGINT, before)


def test_sigint_just_before_the_ending(runner, tmp_path, monkeypatch, python_sigint):
    """The command's work is done, its summary not written yet: exit 130, and the
    document lists what was written."""
    from phsdesign.cli import _common

    real = _common._summaries

    def summaries(paths):
        os.kill(os.getpid(), signal.SIGINT)
        return real(paths)

    monkeypatch.setattr(_common, "_summaries", summaries)
    r = invoke(runner, ["discretize", str(WAVE), "--out", str(tmp_path / "p"), "--json"])
    doc = check_ending(r.exit_code, r.stdout, r.stderr, "discretize", 130, "interrupted")
    assert any(f.endswith("plant.npz") for f in doc["files"]), doc


def test_sigint_while_the_document_is_written(runner, tmp_path, monkeypatch,
                                              python_sigint):
    """A SIGINT that comes while the ending is written cannot break it: the document
    is whole and the outcome the one it states."""
    import phsdesign

    real = phsdesign._finite
    seen = []

    def finite(o):
        if not seen:
            seen.append(True)
            os.kill(os.getpid(), signal.SIGINT)  # handled at the next bytecode
        return real(o)

    monkeypatch.setattr(phsdesign, "_finite", finite)
    r = invoke(runner, ["discretize", str(WAVE), "--out", str(tmp_path / "p"), "--json"])
    assert seen
    doc = check_ending(r.exit_code, r.stdout, r.stderr, "discretize", 0)
    assert r.stderr == "" and doc["files"]
    assert phsdesign._process.interrupted  # the signal came, and was only noted


@pytest.mark.parametrize("command", ["design", "verify"])
def test_sigint_swallowed_by_an_optional_import_still_ends_in_130(runner, tmp_path,
                                                                  monkeypatch, command,
                                                                  design_dir):
    """A SIGINT while an extension module initializes makes its import raise ImportError
    (phsdesign._on_sigint notes that the interrupt came), and an optional import took
    that for "not installed" and went on: the LQR by scipy, the design to its end, exit
    0 and the interrupt lost (the flaky "0.3 s after numpy" case). Imitated here: the
    import of slycot interrupted."""
    import builtins

    import phsdesign

    real = builtins.__import__

    def interrupted_import(name, *args, **kwargs):
        if name == "slycot" or name.startswith("slycot."):
            phsdesign._process.interrupted = True  # what _on_sigint does first
            raise ImportError("initialization failed")
        return real(name, *args, **kwargs)

    monkeypatch.chdir(tmp_path)  # results/.latest_design is written here, if at all
    monkeypatch.setattr(builtins, "__import__", interrupted_import)
    args = {"design": ["design", str(ROOT / "configs" / "beam.yaml"), "--set",
                       "plant.n_c=16", "--no-plot", "--out", str(tmp_path / "d")],
            # verify ends by its status (typer.Exit), not by returning
            "verify": ["verify", str(design_dir), "--nc", "40", "--no-plot", "--out",
                       str(tmp_path / "v")]}[command]
    r = invoke(runner, [*args, "--json"])
    check_ending(r.exit_code, r.stdout, r.stderr, command, 130, "interrupted")


# ---------------------------------------------------------------- interrupts, the script
@pytest.fixture(scope="module")
def design_dir(tmp_path_factory, beam1):
    from phsdesign import files

    d = tmp_path_factory.mktemp("design") / "d"
    files.write_design(beam1, d, plot=False, update_latest=False)
    return d


def _maps(pid) -> str:
    try:
        return Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return ""


def _state(pid) -> str:
    text = Path(f"/proc/{pid}/stat").read_text()
    return text[text.rindex(")") + 2]


def _poll(cond, proc, what):
    """Wait for ``cond`` (an event); None if the run ended first."""
    t_end = time.monotonic() + HANG_S
    while not cond():
        if proc.poll() is not None:
            return None
        assert time.monotonic() < t_end, f"hung: no {what}"
        time.sleep(0.001)
    return True


#: the moments: an event seen from outside, then (optionally) a pause after it
MOMENTS = [
    ("numpy's library mapped (the CLI's imports)", "_multiarray_umath", 0),
    ("scipy's linear algebra mapped", "scipy/linalg/", 0),
    ("0.05 s after numpy", "_multiarray_umath", 0.05),
    ("0.3 s after numpy", "_multiarray_umath", 0.3),
    ("0.8 s after numpy", "_multiarray_umath", 0.8),
    ("1.5 s after numpy", "_multiarray_umath", 1.5),
    ("the result file written", "result", 0),
    ("the document written", "document", 0),  # then the SIGINT must change nothing
]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("what, event, pause", MOMENTS, ids=[m[0] for m in MOMENTS])
def test_sigint_at_any_moment_of_verify_json(tmp_path, design_dir, what, event, pause):
    out = tmp_path / "v"
    result = out / "verify_nc200.json"
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "phsdesign"]
    with open(tmp_path / "out", "w") as o, open(tmp_path / "err", "w") as e:
        # SIGINT at its default in the child (a background job may ignore it)
        proc = subprocess.Popen(
            [*exe, "verify", str(design_dir), "--nc", "200", "--no-plot", "--out",
             str(out), "--json"], stdout=o, stderr=e, cwd=tmp_path,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        if event == "result":
            seen = _poll(result.exists, proc, "result file")
        elif event == "document":
            seen = _poll(lambda: (tmp_path / "out").stat().st_size > 0, proc, "document")
        else:
            seen = _poll(lambda: event in _maps(proc.pid), proc, event)
        if seen and pause:
            time.sleep(pause)  # some moment after the event: any one will do
        frozen = proc.poll() is None
        if frozen:
            proc.send_signal(signal.SIGSTOP)  # unreaped: the pid is still the child's
            _poll(lambda: _state(proc.pid) == "T", proc, "stop")
        # what was done at the moment it stopped
        finished = (tmp_path / "out").read_text() != ""  # the document is written
        stored = result.exists()
        if frozen:
            proc.send_signal(signal.SIGINT)
            proc.send_signal(signal.SIGCONT)
        rc = proc.wait(HANG_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    stdout, stderr = (tmp_path / "out").read_text(), (tmp_path / "err").read_text()
    print(f"{what}: exit {rc}; at the stop: running {frozen}, result stored {stored}, "
          f"document written {finished}")
    if not frozen or finished:  # it had ended: the signal changes nothing
        check_ending(rc, stdout, stderr, "verify", 0)
        return
    if not stored:  # the work was not done: an interrupt, whatever the moment
        assert rc == 130, (what, rc, stdout, stderr)
    doc = check_ending(rc, stdout, stderr, "verify", rc, "interrupted" if rc else "")
    assert rc in (0, 130), (what, rc, stderr)
    if rc == 130:
        assert stderr == "interrupted\n" and "Traceback" not in stderr
    else:
        assert doc["summaries"]["verify_nc200"], doc
