"""Command-line interface (typer). Thin: parse options, call the library, print a summary.

Exit status: 0 success, 1 verification found the loop unstable, 2 bad input
(ConfigError), 3 a mathematical assumption or a solver failed (AssumptionError,
SolverError). Errors print one line on stderr; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import functools
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer

from . import __version__
from .errors import AssumptionError, ConfigError, SolverError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Observer-based boundary control of distributed port-Hamiltonian "
                       "systems: discretize, design, verify, simulate.")
_state = {"debug": False}


def _version(value: bool):
    if value:
        typer.echo(f"phsdesign {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks on errors."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
):
    _state["debug"] = debug


def handle_errors(fn):
    """Turn domain errors into one line on stderr and an exit status."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except ConfigError as exc:
            if _state["debug"]:
                raise
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2)
        except (AssumptionError, SolverError) as exc:
            if _state["debug"]:
                raise
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(3)
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(130)
        except Exception as exc:  # an unexpected failure: still one line without --debug
            if _state["debug"]:
                raise
            typer.echo(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug "
                       "for the traceback)", err=True)
            raise typer.Exit(4)

    return wrapper


SetOpt = typer.Option(None, "--set", help="Override a config key: --set plant.n_c=160 "
                      "(repeatable).")


def _load(config: Path, overrides):
    from .config import load_config

    return load_config(config, overrides or ())


@app.command()
@handle_errors
def discretize(
    config: Path = typer.Argument(..., help="YAML config file."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder "
                                       "[default: results/<name>]."),
    nc: Optional[int] = typer.Option(None, "--nc", help="State dimension (overrides plant.n_c)."),
    set_: Optional[List[str]] = SetOpt,
):
    """Discretize the plant (staggered grids) and write plant.npz."""
    from . import io
    from .config import build_plant
    from .discretize import plant_summary

    cfg = _load(config, set_)
    P = build_plant(cfg, nc)
    outdir = Path(out) if out else io.default_design_dir(cfg)
    io.save_config(outdir / "config.yaml", cfg)
    path = io.save_npz(outdir / "plant.npz", P.arrays())
    s = plant_summary(P)
    typer.echo(f"{cfg['name']}: model {cfg['plant']['model']}, n_c = {P.n} "
               f"({P.N} elements x {P.pde.n} variables), h = {P.h:.6g}, inputs "
               f"{', '.join(P.input_names)}")
    e = s["structure_errors"]
    typer.echo(f"structure: ||J+J^T||/||J|| = {e['J_skew']:.1e}, min eig Q = "
               f"{e['Q_min_eig']:.3e}, min eig R = {e['R_min_eig']:.1e}")
    typer.echo("lowest eigenfrequencies [rad/s]: "
               + ", ".join(f"{w:.6g}" for w in s["lowest_frequencies"]))
    typer.echo(f"wrote {path}")


@app.command()
@handle_errors
def design(
    config: Path = typer.Argument(..., help="YAML config file."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder "
                                       "[default: results/<name>]."),
    mat: bool = typer.Option(False, "--mat", help="Also write design.mat for MATLAB."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip eigenvalues.png."),
    set_: Optional[List[str]] = SetOpt,
):
    """Design the observer-based SPR-PH controller (LQR, Riccati, Prop:Main)."""
    from . import io
    from .pipeline import design as run_design

    t0 = time.perf_counter()
    cfg = _load(config, set_)
    d = run_design(cfg)
    files = io.write_design(d, out, mat=mat, plot=not no_plot)
    s = d.summary()
    r = s["riccati"]
    sa = s["spectral_abscissa"]
    typer.echo(f"{cfg['name']}: n_c = {s['n_c']}, inputs = {s['n_inputs']}, "
               f"R_c = {d.alpha:.4g} I ({s['R_c_mode']})")
    typer.echo(f"spectral abscissa: A {sa['A']:.3e}, A-BK {sa['A_BK']:.4g}, "
               f"A-LC {sa['A_LC']:.4g}")
    cc = r["cross_check"]
    typer.echo(f"Riccati ({r['method']}): relative residual {r['relative_residual']:.2e}, "
               f"min eig Qc {r['min_eig_Qc']:.4g}, cond {r['cond_Qc']:.3g}"
               + (f"; cross-check {cc['method']} differs by {cc['relative_difference']:.1e}"
                  if cc else ""))
    typer.echo(f"SPR (KYP, P = Qc): epsilon = {s['kyp_certificate']['epsilon']:.4g}, "
               f"matching error {s['matching_errors']['Ac']:.1e}")
    typer.echo(f"wrote {Path(files['npz']).parent}/ ({', '.join(Path(p).name for p in files.values())})"
               f" in {time.perf_counter() - t0:.2f} s")


# -- further commands are added below this line -------------------------------------


def main():
    """Entry point of the ``phsdesign`` script."""
    try:
        app()
    except SystemExit:
        raise
    sys.exit(0)


if __name__ == "__main__":
    main()
