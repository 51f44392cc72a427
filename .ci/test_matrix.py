#!/usr/bin/env python3
"""The test suite on every supported Python found on this machine (issue 21).

    python3 .ci/test_matrix.py [--smoke] [--python PATH ...] [-- PYTEST ARGS]
    make test-matrix [SMOKE=1] [PYTHONS="PATH ..."]

Interpreters: pyenv's ``$PYENV_ROOT/versions/3.1*/bin/python`` (default root
``~/.pyenv``), ``/usr/bin/python3``, every ``python3.1x`` on PATH, and those given with
``--python`` (or ``PYTHONS``), deduplicated by their version (the first path of a
version is used). One older than pyproject's requires-python (3.10), or one that does
not run (a pyenv shim of an inactive version), is skipped and said why.

For each one: a virtual environment ``.venv-matrix/<version>/`` made once (stamped;
made again when pyproject.toml is newer than the stamp) with ``pip install -e
'.[test]'``, then ``python -m pytest -q`` (the fast suite: pyproject's addopts
deselect ``slow``) or with ``--smoke`` only ``-m smoke`` (a marker given on the
command line replaces addopts' ``-m``). Each run's output goes to the terminal and to
``.venv-matrix/<version>/pytest.log``. At the end one line per interpreter (version,
passed or failed, pytest's closing counts, the times) and the skipped ones with why.
Exit status 0 when every run passed, 1 otherwise (also when no interpreter is found).
Standard library only; runs on any Python 3.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENVS = ROOT / ".venv-matrix"
MIN_VERSION = (3, 10)  # pyproject.toml: requires-python = ">=3.10"
PROBE = "import platform, sys; print(platform.python_version()); print(sys.executable)"


def candidates(extra):
    """Interpreter paths to try, in order (duplicates removed later by version)."""
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))
    found = sorted(glob.glob(str(pyenv / "versions" / "3.1*" / "bin" / "python")),
                   key=_version_key)
    found.append("/usr/bin/python3")
    for d in os.environ.get("PATH", "").split(os.pathsep):
        try:
            names = sorted(os.listdir(d or "."))
        except OSError:
            continue
        found += [os.path.join(d, n) for n in names if re.fullmatch(r"python3\.1\d+", n)]
    found += list(extra)
    out = []
    for p in found:
        if p not in out:
            out.append(p)
    return out


def _version_key(path):
    m = re.search(r"/(\d+)\.(\d+)\.(\d+)[^/]*/bin/", path)
    return tuple(int(x) for x in m.groups()) if m else (0,)


def probe(path):
    """(version string, None) of an interpreter, or (None, why it cannot be used)."""
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        return None, "not found"
    try:
        r = subprocess.run([path, "-c", PROBE], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"does not run ({exc})"
    if r.returncode != 0:
        why = (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[0]
        return None, f"does not run: {why}"
    return r.stdout.split()[0], None


def _parse(version):
    return tuple(int(x) for x in re.findall(r"\d+", version)[:3])


def select(paths):
    """([(version, path)], [(path, why)]): the interpreters to run, and the skipped."""
    chosen, skipped, seen = [], [], {}
    for p in paths:
        version, why = probe(p)
        if why:
            skipped.append((p, why))
        elif _parse(version)[:2] < MIN_VERSION:
            skipped.append((p, f"Python {version} < {'.'.join(map(str, MIN_VERSION))} "
                               "(pyproject's requires-python)"))
        elif version in seen:
            skipped.append((p, f"Python {version} again (runs as {seen[version]})"))
        else:
            seen[version] = p
            chosen.append((version, p))
    chosen.sort(key=lambda vp: _parse(vp[0]))
    return chosen, skipped


def _run(cmd, log, echo=True, **kw):
    """Run ``cmd``; its output to ``log`` (and to the terminal with ``echo``); the exit
    status."""
    print("+", shlex.join(map(str, cmd)), flush=True)
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, bufsize=1, **kw) as proc:
        for line in proc.stdout:
            log.write(line)
            if echo:
                sys.stdout.write(line)
        return proc.wait()


def ensure_venv(version, python):
    """The venv's python, made and installed once; (path, seconds, None) or (None,
    seconds, why it failed)."""
    t0 = time.monotonic()
    venv = VENVS / version
    stamp = venv / ".installed"
    vpy = venv / "bin" / "python"
    if stamp.exists() and vpy.exists() and \
            stamp.stat().st_mtime >= (ROOT / "pyproject.toml").stat().st_mtime:
        return vpy, 0.0, None
    VENVS.mkdir(exist_ok=True)
    (VENVS / ".gitignore").write_text("# made by .ci/test_matrix.py\n*\n")
    if venv.exists():
        shutil.rmtree(venv)
    log_path = VENVS / f"install-{version}.log"  # pip's output: only its end on a failure
    with open(log_path, "w") as log:
        # the venv's own pip (23 on these interpreters) takes an editable pyproject
        # install; no byte-compiling of scipy and matplotlib at install time (a third of
        # the install, measured: 30 s against 45 s; modules compile when imported)
        steps = [[python, "-m", "venv", str(venv)],
                 [str(vpy), "-m", "pip", "install", "--quiet", "--no-compile", "-e",
                  ".[test]"]]
        for cmd in steps:
            if _run(cmd, log, echo=False, cwd=ROOT) != 0:
                log.flush()
                sys.stdout.write("".join(log_path.read_text().splitlines(True)[-15:]))
                return None, time.monotonic() - t0, (
                    f"'{' '.join(map(str, cmd[1:4]))}' failed (see "
                    f"{log_path.relative_to(ROOT)})")
    stamp.touch()
    return vpy, time.monotonic() - t0, None


def closing_line(text):
    """pytest's closing counts ('69 passed, 827 deselected in 9.24s'), or ''."""
    for line in reversed(text.splitlines()):
        s = line.strip("= \n")
        if re.search(r"\b(passed|failed|error|errors|no tests ran)\b", s) and " in " in s:
            return s
    return ""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--smoke", action="store_true",
                    help="run only the smoke subset (-m smoke) on each interpreter")
    ap.add_argument("--python", action="append", default=[], metavar="PATH",
                    help="one more interpreter to try (repeatable)")
    ap.add_argument("--skip-venv", metavar="PYTHON",
                    help="skip the version of this interpreter (CI: .venv/bin/python, "
                         "which `make test` ran the whole fast suite on)")
    ap.add_argument("pytest_args", nargs="*", help="more pytest arguments (after --)")
    args = ap.parse_args(argv)
    extra = args.python + os.environ.get("PYTHONS", "").split()

    chosen, skipped = select(candidates(extra))
    if args.skip_venv:
        done = probe(args.skip_venv)[0]
        skipped += [(p, f"Python {v}: the whole fast suite ran on it ({args.skip_venv})")
                    for v, p in chosen if v == done]
        chosen = [(v, p) for v, p in chosen if v != done]
    marker = ["-m", "smoke and not slow"] if args.smoke else []
    results = []
    for version, python in chosen:
        print(f"\n==== Python {version} ({python})", flush=True)
        vpy, t_install, why = ensure_venv(version, python)
        if why:
            results.append((version, python, "failed", f"install: {why}", t_install, 0.0))
            continue
        t0 = time.monotonic()
        log_path = VENVS / version / "pytest.log"
        with open(log_path, "w") as log:
            rc = _run([str(vpy), "-m", "pytest", "-q", "-p", "no:cacheprovider", *marker,
                       *args.pytest_args], log, cwd=ROOT)
        t_test = time.monotonic() - t0
        counts = closing_line(log_path.read_text()) or f"pytest exit status {rc}"
        results.append((version, python, "passed" if rc == 0 else "failed", counts,
                        t_install, t_test))

    print(f"\n==== test matrix ({'smoke: -m smoke' if args.smoke else 'fast suite'})")
    for version, python, verdict, counts, t_install, t_test in results:
        install = f"install {t_install:.0f} s" if t_install else "venv ready"
        print(f"{version:<9} {verdict:<6}  {counts}  ({install}, tests {t_test:.0f} s; "
              f"{python})")
    if not results:
        print("no interpreter >= 3.10 found" + (" besides the one skipped" if args.skip_venv
                                                else ""))
    for path, why in skipped:
        print(f"skipped   {path}: {why}")
    if not results:  # CI on a machine with one Python (--skip-venv): nothing more to run
        return 0 if args.skip_venv else 1
    return 0 if all(r[2] == "passed" for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
