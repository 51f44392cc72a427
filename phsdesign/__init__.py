"""phsdesign: observer-based boundary control of distributed port-Hamiltonian systems.

The pipeline of Toledo, Wu, Ramirez & Le Gorrec, "Observer-based boundary control of
distributed port-Hamiltonian systems": discretize -> LQR -> SPR Riccati -> controller
-> verify -> simulate. Every CLI command is a function here::

    import phsdesign
    cfg = phsdesign.load_config("configs/beam.yaml")
    d = phsdesign.design(cfg)
    d.controller_ss()
"""

__version__ = "0.1.0"

from .errors import AssumptionError, ConfigError, SolverError

__all__ = [
    "AssumptionError",
    "ConfigError",
    "Design",
    "SolverError",
    "__version__",
    "build_plant",
    "design",
    "exact",
    "load_config",
    "simulate",
    "verify",
]


_LAZY = {"build_plant": ".spec.config", "load_config": ".spec.config",
         "Design": ".synthesis.pipeline", "design": ".synthesis.pipeline"}


def __getattr__(name):
    """Imported on first use: ``phsdesign.design``, ``load_config``, ``build_plant``,
    ``Design``, and the analysis modules ``phsdesign.verify``, ``phsdesign.simulate``,
    ``phsdesign.exact``. ``import phsdesign`` itself stays light, so that the command
    line starts fast and a Ctrl-C during its imports is an ordinary interrupt."""
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    if name in ("verify", "simulate", "exact"):
        return importlib.import_module(f".analysis.{name}", __name__)
    raise AttributeError(f"module 'phsdesign' has no attribute {name!r}")


#: The commands of the CLI (known here without importing it, for an interrupt during
#: its imports; tests/test_hardening_json.py checks them against the app).
_COMMANDS = ("discretize", "design", "verify", "simulate", "reduce", "digital", "robust",
             "exact", "sweep", "paper")


class _Process:
    """What the command line's one ending needs to know (stdlib only, so that it works
    before and during the heavy imports). ``interrupted``: a SIGINT came (since the
    current command started); ``ended``: the ending (the error line, the JSON document)
    is written and nothing more may be; ``entry``: running as the ``phsdesign`` script,
    so the ending is final (a later SIGINT is ignored until the process exits)."""

    interrupted = False
    ended = False
    entry = False


_process = _Process()


def _on_sigint(signum, frame):
    """Python's own SIGINT handler, and a note that the interrupt came: an extension
    module interrupted while it initializes raises ImportError('initialization
    failed'), not KeyboardInterrupt, and that is still an interrupt (exit 130)."""
    _process.interrupted = True
    raise KeyboardInterrupt


def _after_the_end(signum, frame):
    """SIGINT while or after the ending is written: the outcome is already decided."""
    _process.interrupted = True


def _wants_json(args) -> bool:
    """``--json`` among the arguments (before a ``--``), parsed or not."""
    for a in args:
        if a == "--":
            return False
        if a == "--json" or a.startswith("--json="):
            return True
    return False


def _command_of(args):
    """The command the arguments name (the first one that is not an option), or None."""
    for a in args:
        if not a.startswith("-"):
            return a if a in _COMMANDS else None
    return None


def _write_ending(line, doc) -> int | None:
    """Write the ending of a command: ``line`` (one line) on stderr, then ``doc`` (the
    JSON document, None without --json) on stdout, at most once per command. SIGINT
    cannot break it (a handler that only takes note is installed first). Returns 141
    when the reader of stdout went away, else None."""
    import json
    import os
    import signal
    import sys

    try:
        previous = signal.signal(signal.SIGINT, _after_the_end)
    except (ValueError, TypeError, OSError):  # not the main thread
        previous = None
    try:
        if _process.ended:
            return None
        _process.ended = True
        text = None
        if doc is not None:
            try:
                text = json.dumps(_finite(doc), indent=2, allow_nan=False, default=str)
            except ValueError:  # a circular structure: a bug, but still one document
                text = json.dumps({k: doc[k] for k in ("command", "exit_status", "error")
                                   if k in doc})
        if line:
            try:
                sys.stderr.write(line + "\n")
                sys.stderr.flush()
            except (OSError, ValueError):
                pass
        if text is not None:
            try:
                sys.stdout.write(text + "\n")
                sys.stdout.flush()
            except BrokenPipeError:  # phsdesign ... --json | head
                try:
                    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                except (OSError, ValueError):
                    pass
                return 141
        return None
    finally:
        if previous is not None and not _process.entry:
            signal.signal(signal.SIGINT, previous)


def _finite(o):
    """``o`` with every non-finite float as None (JSON has no NaN)."""
    import math

    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _ending_doc(command, code, error=None, files=(), summaries=None) -> dict:
    """The JSON document of a command's ending (README, "Every command takes")."""
    doc = {"command": command, "exit_status": code}
    if error is not None:
        doc["error"] = error
    doc["files"] = [str(p) for p in files]
    if summaries is not None:
        doc["summaries"] = summaries
    return doc


def main():
    """Entry point of the ``phsdesign`` script (and ``python -m phsdesign``): the CLI,
    with one ending whatever happens and whenever: a Ctrl-C during the imports, the
    argument parsing, the work or the writing of the output ends with exit status 130,
    the line "interrupted" and (with --json) one JSON document; a usage error with
    exit status 2 and one line. The ending is written once; a SIGINT after it is
    ignored."""
    import signal
    import sys

    args = sys.argv[1:]
    _process.entry = True
    try:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _on_sigint)
    except (ValueError, OSError):  # not the main thread
        pass
    try:
        try:
            worker = None
            try:
                if _command_of(args) == "design":
                    # its figure worker, forked now: before the command line's imports,
                    # which its child need not share (phsdesign.plots.worker)
                    from .plots import worker

                    worker.prestart(args)
                from .cli import run

                code = run(args)
            finally:
                if worker is not None:
                    worker.discard()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException as exc:  # an interrupt during the imports, or a bug
            if not (isinstance(exc, KeyboardInterrupt) or _process.interrupted):
                if "--debug" in args:
                    raise
                code = 4
                text = (f"internal error: {type(exc).__name__}: {exc} (a bug in "
                        "phsdesign; rerun with --debug for the traceback)")
            else:
                code, text = 130, "interrupted"
            text = " ".join(text.split())[:1000]
            doc = _ending_doc(_command_of(args), code, text) if _wants_json(args) else None
            code = _write_ending(text, doc) or code
    except KeyboardInterrupt:  # a second Ctrl-C while the first one's ending was due
        code = 130
        doc = _ending_doc(_command_of(args), code, "interrupted") if _wants_json(args) \
            else None
        _write_ending("interrupted", doc)
    try:  # the outcome is written: a SIGINT from now on (the interpreter's shut-down,
        # which restores the default handler) must not turn it into another one
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):
        pass
    # the process ends here. The interpreter's shut-down would walk every object in one
    # last collection (0.03 s with numpy, scipy and typer loaded) only to free what the
    # exit frees anyway; frozen, they are left out of it. That collection would also run
    # the __del__ of garbage caught in reference cycles, which nothing here relies on:
    # every result is written, closed and renamed by now (phsdesign.folders: mkstemp
    # and mkdtemp, removed explicitly), and atexit handlers and weakref.finalize
    # callbacks run as before. A command that leaves such an object has to close it.
    import gc

    gc.freeze()
    raise SystemExit(code)
