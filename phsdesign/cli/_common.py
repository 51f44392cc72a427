"""What every command shares: the typer app, error handling and exit statuses, the
output modes (human, ``--json``, ``--quiet``), the progress bar and common options.

Exit status: 0 success, 1 a verdict says unstable / not certified, 2 bad input
(ConfigError), 3 a mathematical assumption or a solver failed (AssumptionError,
SolverError, a LinAlgError of a solver), 4 an internal error (a bug in phsdesign),
130 interrupted (SIGINT), 141 the reader of stdout went away. Errors print one line on
stderr through the ``logging`` module; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import logging
import os
import sys
from pathlib import Path

import typer

from .. import __version__
from ..errors import AssumptionError, ConfigError, SolverError, shorten

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Observer-based boundary control of distributed port-Hamiltonian "
                       "systems: discretize, design, verify, simulate, reduce, digital, "
                       "robust, exact, sweep, paper.")
log = logging.getLogger("phsdesign")
#: An error line is at most this long (the found value is shortened before).
MAX_ERROR_LINE = 1000


class _UI:
    """The output mode of the running command (one per process)."""

    def __init__(self):
        self.debug = False
        self.json = False
        self.quiet = False
        self.command = None
        self.interrupted = False

    def start(self, command: str, json_: bool, quiet: bool):
        self.command, self.json, self.quiet = command, json_, quiet
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        log.handlers[:] = [handler]
        log.propagate = False
        log.setLevel(logging.ERROR if quiet else logging.INFO)

    @property
    def human(self) -> bool:
        return not (self.json or self.quiet)


ui = _UI()


def say(text: str = ""):
    """A line of the human summary on stdout (nothing with --json or --quiet)."""
    if ui.human:
        typer.echo(text)


def _emit_json(payload: dict):
    from ..files import _clean_floats, _jsonable

    typer.echo(json.dumps(_clean_floats(payload), indent=2, default=_jsonable,
                          allow_nan=False))


def _summaries(paths) -> dict:
    """{file stem: content} of the JSON summaries a command wrote."""
    out = {}
    for p in paths:
        p = Path(p)
        if p.suffix == ".json":
            try:
                out[p.stem] = json.loads(p.read_text())
            except (OSError, ValueError):
                pass
    return out


def _error(code: int, text: str, written):
    text = " ".join(text.split())  # one line, whatever a solver's message holds
    text = text if len(text) <= MAX_ERROR_LINE else shorten(text, MAX_ERROR_LINE)
    log.error(text)
    if ui.json:
        _emit_json({"command": ui.command, "exit_status": code, "error": text,
                    "files": [str(p) for p in written]})
    raise typer.Exit(code)


def _on_sigint(signum, frame):
    """Python's own SIGINT handler, and a note that the interrupt came: an extension
    module interrupted while it initializes raises ImportError('initialization
    failed'), not KeyboardInterrupt, and that is still an interrupt (exit 130)."""
    ui.interrupted = True
    raise KeyboardInterrupt


def _run(fn, args, kwargs):
    """Run a command body; map its outcome to an exit status (module docstring)."""
    import signal

    from ..files import record_writes

    ui.interrupted = False
    try:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:  # not the main thread
        pass
    with record_writes() as written:
        try:
            try:
                fn(*args, **kwargs)
                code = 0
            except typer.Exit as exc:
                code = exc.exit_code
            if ui.json:
                _emit_json({"command": ui.command, "exit_status": code,
                            "files": [str(p) for p in written],
                            "summaries": _summaries(written)})
            return code
        except BrokenPipeError:  # the reader went away (phsdesign verify | head)
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            raise typer.Exit(141) from None
        except (KeyboardInterrupt, Exception) as exc:
            code, text = _classify(exc)
            if ui.debug and code != 130:
                raise
            _error(code, text, written)


def _classify(exc: BaseException) -> tuple[int, str]:
    """(exit status, error line) of an exception that ended a command."""
    import numpy as np

    from ..batch.executor import Interrupted

    if isinstance(exc, Interrupted):  # a batch run: what finished is written
        if sys.stderr.isatty():
            sys.stderr.write("\n")  # end a progress bar's line
        return 130, f"{exc}; the finished ones are written (a re-run resumes)"
    if isinstance(exc, KeyboardInterrupt) or ui.interrupted:
        # ui.interrupted: another exception on the way out of an interrupt (_on_sigint)
        return 130, "interrupted"
    if isinstance(exc, ConfigError):
        return 2, f"error: {exc}"
    if isinstance(exc, (AssumptionError, SolverError)):
        return 3, f"error: {exc}"
    if isinstance(exc, np.linalg.LinAlgError):  # a LAPACK solver gave no answer
        return 3, f"error: a linear-algebra solver failed ({exc})"
    return 4, (f"internal error: {type(exc).__name__}: {exc} (a bug in phsdesign; rerun "
               "with --debug for the traceback)")


JsonOpt = typer.Option(False, "--json", help="Print the machine-readable summary (the "
                       "JSON files written, and the exit status) on stdout instead of "
                       "the human one.")
QuietOpt = typer.Option(False, "--quiet", "-q", help="Print only errors.")


def command(name: str | None = None):
    """``@app.command`` with the shared options ``--json`` and ``--quiet`` and the
    error handling of :func:`_run`."""

    def deco(fn):
        cname = name or fn.__name__

        @functools.wraps(fn)
        def wrapper(*args, json_: bool = False, quiet: bool = False, **kwargs):
            ui.start(cname, json_, quiet)
            code = _run(fn, args, kwargs)
            raise typer.Exit(code)

        sig = inspect.signature(fn)
        extra = [inspect.Parameter("json_", inspect.Parameter.KEYWORD_ONLY, default=JsonOpt,
                                   annotation="bool"),
                 inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, default=QuietOpt,
                                   annotation="bool")]
        params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) if p.kind in (
            p.POSITIONAL_OR_KEYWORD, p.POSITIONAL_ONLY) else p for p in sig.parameters.values()]
        wrapper.__signature__ = sig.replace(parameters=[*params, *extra])
        wrapper.__annotations__ = {**fn.__annotations__, "json_": "bool", "quiet": "bool"}
        return app.command(cname)(wrapper)

    return deco


@contextlib.contextmanager
def progress(label: str):
    """A progress callback ``tick(fraction)``: rich's bar on stderr when stderr is a
    terminal (and not --quiet), a no-op otherwise."""
    if not sys.stderr.isatty() or ui.quiet:
        yield lambda fraction: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn(),
                  console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=1.0)
        yield lambda fraction: bar.update(task, completed=min(max(fraction, 0.0), 1.0))


def _version(value: bool):
    if value:
        typer.echo(f"phsdesign {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks on errors, and "
                               "Python's warnings."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
):
    ui.debug = debug
    if not debug:  # numerical warnings would break the one-line error contract
        import warnings

        warnings.simplefilter("ignore")


SetOpt = typer.Option(None, "--set", help="Override a config key: --set plant.n_c=160 "
                      "(repeatable).")
ConfigOpt = typer.Option(None, "--config", help="The plant's config (default: the "
                         "design's own; required for a bare controller.npz or .mat).")
PlantSetOpt = typer.Option(None, "--set", help="Override a key of the plant's config: "
                           "--set plant.parameters.T=3e5 (repeatable).")
DiscretizationOpt = typer.Option(None, "--discretization", help="The plant's "
                                 "discretization: staggered, spectral, fem or a YAML "
                                 "mapping '{method: fem, degree: 3}' (default: the "
                                 "config's plant.discretization); short for --set "
                                 "plant.discretization=...")


def with_discretization(set_, disc):
    """The ``--set`` list with ``--discretization`` appended as an override."""
    out = list(set_ or ())
    if disc is not None:
        out.append(f"plant.discretization={disc}")
    return out


ForceOpt = typer.Option(False, "--force", help="Run even when the estimated memory or "
                        "time exceeds this machine's limits.")


def default_out(src, out):
    if out is not None:
        return Path(out)
    if src.folder is not None:
        return src.folder
    return Path("results") / src.controller.name
