"""phsdesign digital."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer

from ..errors import ConfigError
from ._common import ConfigOpt, ForceOpt, PlantSetOpt, command, default_out, say


@command()
def digital(
    controller: Path | None = typer.Argument(None, help="Design folder, design.npz, "
                                             "controller.npz or .mat of a continuous "
                                             "controller (default: the latest design)."),
    dt: float = typer.Option(..., "--dt", help="Sample time of the digital controller [s]."),
    method: str = typer.Option("tustin", "--method", help="zoh, tustin, tustin-prewarp, or "
                               "all (the verdict follows the best)."),
    delay: int = typer.Option(0, "--delay", help="Computation delay in samples: 0, or 1 "
                              "(u[k] computed from y[k-1])."),
    prewarp: float | None = typer.Option(None, "--prewarp", help="Prewarp frequency of "
                                         "tustin-prewarp [rad/s] (default: the "
                                         "controller's dominant frequency)."),
    nc: int | None = typer.Option(None, "--nc", help="Plant size (default: verify.n_c, "
                                  "200)."),
    config: Path | None = ConfigOpt,
    set_: list[str] | None = PlantSetOpt,
    sweep_dt: str | None = typer.Option(None, "--sweep-dt", help="lo:hi:n log-spaced sample "
                                        "times: spectral radius against dt and the largest "
                                        "stable dt (bisection to 1 %)."),
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: the "
                                    "design's or controller's folder)."),
    mat: bool = typer.Option(False, "--mat", help="Also write controller_dt.mat (A B C D "
                             "Ts)."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip digital.png."),
    force: bool = ForceOpt,
):
    """Discretize a controller (ZOH, Tustin) and judge the sampled-data loop with the
    plant sampled exactly: spectral radius, admissible sample times, passivity.

    Exit status 0 when the requested method (with 'all', the best) is stable, 1 when
    not.
    """
    from .. import files
    from ..analysis import digital as D
    from ..paths import check_path, check_source
    from ..synthesis.digital import METHODS

    t0 = time.perf_counter()
    check_source(controller)
    check_path(config, "--config")
    methods = list(METHODS) if method == "all" else [method]
    if method != "all" and method not in METHODS:
        raise ConfigError("--method", f"one of {list(METHODS)} or 'all'", repr(method))
    dts = D.parse_dt_sweep(sweep_dt) if sweep_dt is not None else None
    src = files.load_source(controller)
    from .. import limits
    from ..analysis.verify import plant_config

    cfg = plant_config(src, config, set_ or ())
    limits.check(D.estimate(src.controller, cfg, nc, methods, delay, dts),
                 "--nc" if dts is None else "--sweep-dt", force)
    outdir = files.check_output_dir(default_out(src, out))
    res = D.digital(src, dt, methods, delay=delay, n_c=nc, config=config,
                    overrides=set_ or (), prewarp=prewarp, sweep=dts)
    from ..analysis.verify import verdict_text

    say(f"controller: {src.path} ({src.controller.kind}, order {src.controller.n});"
        f" plant n = {res.plant_n_c} ({'lossless' if res.lossless else 'damped'})")
    say(f"  continuous loop: {verdict_text(res.continuous)}")
    lo, hi = res.dt_bounds[:2]
    say(f"dt = {dt:g} s (Nyquist {np.pi / dt:.4g} rad/s; sample times in [{lo:.3g}, "
        f"{hi:.3g}] s resolve this loop), delay {delay}:")
    for lp in res.loops:
        p = lp.passivity
        pr = ("SPR" if p.strictly_positive_real else "PR, not strictly" if p.positive_real
              else "not PR")
        line = (f"  {lp.method:15s} spectral radius {lp.radius:.8f} (noise floor "
                f"{lp.noise_floor:.1e}): {lp.verdict}; controller {pr}")
        u = lp.unstable_mode
        if u and "frequency" in u:
            line += (f"; unstable mode at {u['frequency']:.4g} rad/s ("
                     + ("above" if u["above_nyquist"] else "below")
                     + " the Nyquist frequency)")
        say(line)
        if lp.passivity_note:
            say(f"    note: {lp.passivity_note}")
    if res.sweep is not None:
        for m, v in res.sweep["max_dt"].items():
            say(f"  {m:15s} " + (f"stable for every dt <= {v:.4g} s on the grid "
                                        f"({res.sweep['max_dt_bound'][m]})" if v is not None
                                        else "no stable dt on the grid"))
    msg = res.message()
    if msg:
        say(f"  note: {msg}")
    written = D.write_digital(res, outdir, plot=not no_plot, mat=mat)
    say(f"wrote {outdir}/ ({', '.join(Path(p).name for p in written.values())}) in "
        f"{time.perf_counter() - t0:.2f} s")
    raise typer.Exit(res.exit_status)
