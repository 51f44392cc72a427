"""What every command shares: the typer app, error handling and exit statuses, the
output modes (human, ``--json``, ``--quiet``), the progress bar and common options.

Exit status: 0 success, 1 a verdict says unstable / not certified, 2 bad input
(ConfigError), 3 a mathematical assumption or a solver failed (AssumptionError,
SolverError, a LinAlgError of a solver), 4 an internal error (a bug in phsdesign),
130 interrupted (SIGINT), 141 the reader of stdout went away. Errors print one line on
stderr; ``--debug`` shows the traceback.

One ending (issue 21). Whatever ends a command (its verdict, an error, a usage error
that click finds before the command runs, a Ctrl-C at any moment), it ends with at
most one line on stderr and, with ``--json``, exactly one JSON document on stdout
(:func:`phsdesign._write_ending`, which a SIGINT cannot break). The group's ``main``
(:class:`_Group`) runs click without its standalone mode and turns its exceptions into
that ending; :func:`phsdesign.main` covers the imports before it.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import logging
import os
import re
import sys
from pathlib import Path

import typer
from typer.core import TyperGroup

from .. import (
    _COMMANDS,
    __version__,
    _command_of,
    _ending_doc,
    _on_sigint,
    _process,
    _wants_json,
    _write_ending,
)
from ..errors import AssumptionError, ConfigError, SolverError, shorten


class _Group(TyperGroup):
    """typer's group with one ending for every outcome (module docstring)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        code = _cli_main(super().main, args, prog_name, complete_var, extra)
        if standalone_mode:
            sys.exit(code)
        return code


app = typer.Typer(cls=_Group, add_completion=False, no_args_is_help=True,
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

    @property
    def interrupted(self) -> bool:
        """A SIGINT came since the command started (:func:`phsdesign._on_sigint`)."""
        return _process.interrupted

    @interrupted.setter
    def interrupted(self, value: bool):
        _process.interrupted = value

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


def _end(code: int, text: str | None = None, written=(), summaries=None) -> int:
    """The ending of the running command: ``text`` (the error line, if any) on stderr,
    the JSON document with --json; once. Returns the exit status (141 when the reader
    of stdout went away)."""
    if text is not None:
        text = " ".join(text.split())  # one line, whatever a solver's message holds
        text = text if len(text) <= MAX_ERROR_LINE else shorten(text, MAX_ERROR_LINE)
    doc = _ending_doc(ui.command, code, text, written, summaries) if ui.json else None
    return _write_ending(text, doc) or code


def _error(code: int, text: str, written):
    raise typer.Exit(_end(code, text, written))


def _run(fn, args, kwargs):
    """Run a command body; map its outcome to an exit status (module docstring)."""
    import signal

    from ..files import record_writes

    # the phsdesign script runs one command: an interrupt that came before it (one that
    # a library's import swallowed) still ends it; in-process runs start afresh
    pending = _process.entry and _process.interrupted
    _process.interrupted = pending
    _process.ended = False
    try:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:  # not the main thread
        pass
    with record_writes() as written:
        try:
            try:
                if pending:
                    raise KeyboardInterrupt
                fn(*args, **kwargs)
                code = 0
            except typer.Exit as exc:
                code = exc.exit_code
            if _process.interrupted:
                # a SIGINT that the work swallowed, whether the command returned or
                # ended with its status (verify, exact, digital): an extension module
                # interrupted while it initializes raises ImportError, and an optional
                # import (slycot's) took that for "not installed" and went on
                raise KeyboardInterrupt
            return _end(code, None, written, _summaries(written) if ui.json else None)
        except BrokenPipeError:  # the reader went away (phsdesign verify | head)
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            raise typer.Exit(141) from None
        except (KeyboardInterrupt, Exception) as exc:
            code, text = _classify(exc)
            if ui.debug and code != 130:
                raise
            _error(code, text, written)


def _classify(exc: BaseException) -> tuple[int, str]:
    """(exit status, error line) of an exception that ended a command. Imports nothing:
    after an interrupt during an import, numpy may be half initialized."""
    executor = sys.modules.get("phsdesign.batch.executor")
    if executor is not None and isinstance(exc, executor.Interrupted):
        # a batch run: what finished is written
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
    linalg_error = getattr(getattr(sys.modules.get("numpy"), "linalg", None),
                           "LinAlgError", ())
    if isinstance(exc, linalg_error):  # a LAPACK solver gave no answer
        return 3, f"error: a linear-algebra solver failed ({exc})"
    return 4, _internal(exc)


def _internal(exc: BaseException) -> str:
    return (f"internal error: {type(exc).__name__}: {exc} (a bug in phsdesign; rerun "
            "with --debug for the traceback)")


# ---------------------------------------------------------------- the group's ending
def _cli_main(group_main, args, prog_name, complete_var, extra) -> int:
    """Run click (not standalone) on ``args``; the exit status, its ending written."""
    args = list(sys.argv[1:] if args is None else args)
    _process.ended = False
    if not _process.entry:
        _process.interrupted = False
    # what the ending of an error before the command's own start needs (the option may
    # not have been parsed): the command's start sets the parsed values
    ui.json, ui.command = _wants_json(args), _command_of(args)
    exc_mod = sys.modules[typer.BadParameter.__module__]  # click's, or typer's own copy
    try:
        rv = group_main(args=args, prog_name=prog_name, complete_var=complete_var,
                        standalone_mode=False, **extra)
        code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
    except exc_mod.UsageError as exc:
        code = exc.exit_code
        if not isinstance(exc, getattr(exc_mod, "NoArgsIsHelpError", ())):  # help shown
            code = _end(code, _usage_line(exc, exc_mod, args))
    except exc_mod.ClickException as exc:
        code = _end(exc.exit_code, f"error: {exc.format_message()}")
    except typer.Abort as exc:  # click's answer to a Ctrl-C or an end of input
        code = 130 if ui.interrupted or isinstance(exc.__context__, KeyboardInterrupt) else 1
        if code == 1:
            code = _end(1, "error: aborted (end of input)")
    except KeyboardInterrupt:
        code = 130
    except Exception as exc:
        if ui.debug or "--debug" in args:
            raise
        code = _end(4, _internal(exc))
    if not _process.ended and (code == 130 or ui.interrupted):
        # a Ctrl-C while click parsed the arguments (typer makes it exit status 130
        # without a word), or one that something swallowed
        code = _end(130, "interrupted")
    return code


_TYPES = {"int": "an integer", "integer": "an integer", "float": "a number",
          "bool": "no value (a flag)", "boolean": "no value (a flag)", "Path": "a path",
          "path": "a path", "str": "a string", "text": "a string"}


def _type_words(param) -> str:
    """What ``param`` takes, in words: 'an integer', 'one of a, b'."""
    import enum
    import typing

    if getattr(param, "is_flag", False):
        return "no value (a flag)"
    ann = getattr(getattr(param, "type_descriptor", None), "annotation", None)
    if ann is None:  # click's own parameter types
        ptype = getattr(param, "type", None)
        choices = getattr(ptype, "choices", None)
        if choices:
            return "one of " + ", ".join(map(str, choices))
        return _TYPES.get(getattr(ptype, "name", ""), "a value")
    while typing.get_args(ann):  # list[int], Optional[Path], Literal['a', 'b']
        if typing.get_origin(ann) is typing.Literal:
            return "one of " + ", ".join(map(str, typing.get_args(ann)))
        ann = next(a for a in typing.get_args(ann) if a is not type(None))
    if isinstance(ann, type) and issubclass(ann, enum.Enum):
        return "one of " + ", ".join(str(e.value) for e in ann)
    return _TYPES.get(getattr(ann, "__name__", ""), "a value")


def _param_key(param) -> str:
    """The name a user knows a parameter by: its long option, or its metavar."""
    opts = list(getattr(param, "opts", None) or ())
    if getattr(param, "param_type_name", "") == "argument" or not opts:
        return str(getattr(param, "name", None) or "argument").upper()
    return max(opts, key=len)


def _given(exc, param, args):
    """The value the user gave ``param`` (repr), or None when it is not known."""
    errors = getattr(exc.__cause__, "errors", None)  # typer's pydantic validation
    if callable(errors):
        try:
            return repr(errors()[0]["input"])
        except (LookupError, TypeError, ValueError):
            pass
    found = None
    for opt in getattr(param, "opts", None) or ():
        if not opt.startswith("-"):
            continue
        for i, a in enumerate(args):
            if a == opt and i + 1 < len(args):
                found = repr(args[i + 1])
            elif a.startswith(opt + "="):
                found = repr(a[len(opt) + 1:])
    return found


def _usage_line(exc, exc_mod, args) -> str:
    """The one error line of a click usage error: the option (or argument, command),
    what it expects and what it found (as a ConfigError says it)."""
    ctx = getattr(exc, "ctx", None)
    if ctx is not None and ctx.parent is not None:
        ui.command = ctx.info_name
    # the command (a parser error may come without its context: then the one named)
    sub = ui.command if ctx is None or ctx.parent is not None else None
    where = f"phsdesign {sub}" if sub else "phsdesign"
    see = f"see '{where} --help'"
    message = " ".join(str(exc.format_message()).split())
    param = getattr(exc, "param", None)
    if isinstance(exc, exc_mod.NoSuchOption):
        near = [p for p in (getattr(exc, "possibilities", None) or ()) if p]
        hint = (f"did you mean {' or '.join(near[:3])}? " if near else "") + see
        if not sub and exc.option_name in ("--json", "--quiet", "-q"):
            hint = f"it goes after the command: phsdesign COMMAND {exc.option_name}"
        err = ConfigError(exc.option_name, f"an option of '{where}'", exc.option_name, hint)
    elif isinstance(exc, exc_mod.MissingParameter) and param is not None:
        kind = "argument" if getattr(param, "param_type_name", "") == "argument" else "option"
        err = ConfigError(_param_key(param), f"{_type_words(param)} (a required {kind})",
                          "nothing", see)
    elif isinstance(exc, exc_mod.BadParameter) and param is not None:
        found = _given(exc, param, args)
        err = ConfigError(_param_key(param), _type_words(param),
                          message if found is None else found)
    elif isinstance(exc, exc_mod.BadOptionUsage):
        option = getattr(exc, "option_name", None) or where
        if "does not take a value" in message:
            err = ConfigError(option, "no value (a flag)", "a value", see)
        elif "requires" in message:
            err = ConfigError(option, "a value after it", "nothing", see)
        else:
            err = ConfigError(option, "its usage in --help", message, see)
    elif not sub and ("command" in message.lower()):  # no such command, missing command
        m = re.search(r"No such command '(.*?)'", message)
        err = ConfigError("COMMAND", "one of " + ", ".join(_COMMANDS),
                          repr(m.group(1)) if m else "nothing", "see 'phsdesign --help'")
    elif "extra argument" in message:
        m = re.search(r"\(([^()]*)\)$", message)
        names = [_param_key(p) for p in ctx.command.params
                 if getattr(p, "param_type_name", "") == "argument"] if ctx else []
        extra = m.group(1) if m else message
        if names:
            err = ConfigError(where, f"at most {len(names)} argument"
                              f"{'' if len(names) == 1 else 's'} ({', '.join(names)})",
                              f"also {extra}", see)
        else:
            err = ConfigError(where, "no arguments", extra, see)
    else:
        err = ConfigError(where, "the arguments of its usage", message, see)
    return f"error: {err}"


JsonOpt = typer.Option(False, "--json", help="Print the machine-readable summary (the "
                       "JSON files written, and the exit status) on stdout instead of "
                       "the human one.")
QuietOpt = typer.Option(False, "--quiet", "-q", help="Print only errors.")


#: What rich's help formatter takes for a markup tag (rich.markup.escape's pattern):
#: "[s]", "[rad/s]" or "u[k]" in a help text would vanish.
_MARKUP_TAG = re.compile(r"(\\*)(\[[a-z#/@][^[]*?])")


def _as_written(text):
    """A help text escaped for rich's markup, so that --help shows it as written."""
    if not isinstance(text, str):
        return text
    return _MARKUP_TAG.sub(lambda m: f"{m.group(1) * 2}\\{m.group(2)}", text)


def _help_paragraphs(doc: str | None) -> str | None:
    """A command's docstring as its ``--help`` shows it: each paragraph on one line, so
    that the help's formatter wraps it to the terminal (typer's rich help keeps the
    line breaks of every paragraph after the first, which left a word or two alone on
    a line)."""
    if not doc:
        return doc
    paragraphs = inspect.cleandoc(doc).split("\n\n")
    return _as_written("\n\n".join(" ".join(line.strip() for line in p.splitlines())
                                    for p in paragraphs))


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
        for prm in sig.parameters.values():  # typer's OptionInfo / ArgumentInfo, some
            info = prm.default  # shared by several commands: escaped once
            if hasattr(info, "help") and not getattr(info, "_phs_as_written", False):
                info.help = _as_written(info.help)
                info._phs_as_written = True
        extra = [inspect.Parameter("json_", inspect.Parameter.KEYWORD_ONLY, default=JsonOpt,
                                   annotation="bool"),
                 inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, default=QuietOpt,
                                   annotation="bool")]
        params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) if p.kind in (
            p.POSITIONAL_OR_KEYWORD, p.POSITIONAL_ONLY) else p for p in sig.parameters.values()]
        wrapper.__signature__ = sig.replace(parameters=[*params, *extra])
        wrapper.__annotations__ = {**fn.__annotations__, "json_": "bool", "quiet": "bool"}
        wrapper.__doc__ = _help_paragraphs(fn.__doc__)
        return app.command(cname)(wrapper)

    return deco


#: Seconds between two progress lines when stderr is not a terminal, and before the
#: first (a run that ends sooner prints none: an error stays the only line).
PROGRESS_SECONDS = 5.0


def progress_line(label: str, fraction: float, elapsed: float,
                  detail: str | None = None) -> str:
    """``robust: 40 % (16 of 40 samples), 35 s elapsed, about 50 s left``."""
    f = min(max(float(fraction), 0.0), 1.0)
    text = f"{label}: {100 * f:.0f} %" + (f" ({detail})" if detail else "")
    text += f", {elapsed:.0f} s elapsed"
    if 0 < f < 1:
        text += f", about {elapsed * (1 - f) / f:.0f} s left"
    return text


class _Lines:
    """Progress as plain lines on stderr (not a terminal: a log, a pipe, CI): a
    background thread writes the latest state every PROGRESS_SECONDS."""

    def __init__(self, label: str):
        import threading
        import time

        self.label, self.fraction, self.detail = label, 0.0, None
        self._clock = time.monotonic
        self.t0 = self._clock()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="phsdesign-progress",
                                        daemon=True)

    def tick(self, fraction: float, detail: str | None = None):
        self.fraction = min(max(float(fraction), 0.0), 1.0)
        if detail is not None:
            self.detail = str(detail)

    def line(self) -> str:
        return progress_line(self.label, self.fraction, self._clock() - self.t0,
                             self.detail)

    def _run(self):
        while not self._stop.wait(PROGRESS_SECONDS):
            with self._lock:
                if self._stop.is_set():
                    return
                try:
                    sys.stderr.write(self.line() + "\n")
                    sys.stderr.flush()
                except (OSError, ValueError):  # stderr closed: no more lines
                    return

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        # no line after this (one being written finishes first): the ending of the
        # command, written next, stays the last line
        self._stop.set()
        with self._lock:
            pass
        return False


@contextlib.contextmanager
def progress(label: str):
    """A progress callback ``tick(fraction, detail=None)`` on stderr, nothing with
    --quiet: rich's bar on a terminal; otherwise (a log, a pipe) a plain line every
    PROGRESS_SECONDS (:func:`progress_line`), the first after that long. With --json
    too: stdout keeps its one document. Library searches that run long report the
    same way through the ``phsdesign`` logger
    (:func:`phsdesign.analysis.pde_spectrum.progress`)."""
    if ui.quiet:
        yield lambda fraction, detail=None: None
        return
    if not sys.stderr.isatty():
        with _Lines(label) as lines:
            yield lines.tick
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn(),
                  console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=1.0)

        def tick(fraction, detail=None):
            bar.update(task, completed=min(max(fraction, 0.0), 1.0),
                       **({} if detail is None else {"description": f"{label} ({detail})"}))

        yield tick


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
