"""phsdesign robust, phsdesign sweep."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..errors import ConfigError
from ._common import ConfigOpt, PlantSetOpt, command, progress, say


@command()
def robust(
    controller: Path | None = typer.Argument(None, help="Design folder, design.npz, "
                                             "controller.npz or .mat (default: the latest "
                                             "design)."),
    samples: int = typer.Option(200, "--samples", help="Number of perturbed plants."),
    spread: float = typer.Option(0.3, "--spread", help="Factors log-uniform in "
                                 "[1/(1+spread), 1+spread]."),
    profile: str = typer.Option("constant", "--profile", help="constant (one factor per "
                                "parameter) or smooth (a random profile along z)."),
    nc: int = typer.Option(200, "--nc", help="Plant size."),
    baseline: str | None = typer.Option(None, "--baseline", help="Also the LQG baseline "
                                        "('lqg')."),
    damping: str | None = typer.Option(None, "--damping", help="TAU_LO:TAU_HI: draw "
                                       "Kelvin-Voigt retardation times too, log-uniform."),
    simulate_: bool = typer.Option(False, "--simulate", help="Also the paper-scenario "
                                   "metrics of every sample."),
    seed: int = typer.Option(0, "--seed", help="Random seed (sample i uses [seed, i])."),
    jobs: int | None = typer.Option(None, "--jobs", "-j", help="Parallel workers "
                                    "(default: number of cores)."),
    executor: str = typer.Option("process", "--executor", help="process or dask."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Dask scheduler "
                                         "address; default: a local cluster."),
    config: Path | None = ConfigOpt,
    set_: list[str] | None = PlantSetOpt,
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: "
                                    "results/<name>-robust)."),
    force: bool = typer.Option(False, "--force", help="Redo samples already stored, and run even "
                               "when the estimated memory or time exceeds the limits."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip robust.png."),
):
    """Monte-Carlo over uncertain physical parameters: the controller (and the LQG
    baseline) on every perturbed plant, with the usual verdicts."""
    from .. import files
    from ..analysis.robust import RobustSpec, parse_damping
    from ..batch.robust import run_robust, write_robust
    from ..paths import check_path, check_source

    t0 = time.perf_counter()
    check_source(controller)
    check_path(config, "--config")
    spec = RobustSpec(samples=samples, spread=spread, profile=profile, seed=seed, n_c=nc,
                      damping=parse_damping(damping), simulate=simulate_)
    src = files.load_source(controller)
    from .. import limits
    from ..batch.executor import check_jobs

    per = limits.closed_loop(spec.n_c + src.controller.n, dense=True)
    limits.check(limits.repeat(per, spec.samples * (2 if baseline else 1), check_jobs(jobs)),
                 "--samples / --nc", force)
    outdir = files.check_output_dir(Path(out) if out else
                                    Path("results") / f"{src.controller.name}-robust")
    with progress("robust") as bar:
        res = run_robust(src, spec, outdir, baseline=baseline, config=config,
                         overrides=set_ or (), jobs=jobs, executor=executor,
                         scheduler=scheduler, force=force,
                         progress=lambda k: bar(k / spec.samples))
    written = write_robust(res, outdir, plot=not no_plot)
    say(f"{spec.samples} plants (spread {spread:g}, {profile}, n = {res.spec.n_c}, "
        f"seed {seed}) in {res.timings['wall']:.1f} s:")
    for lb in res.labels:
        st = res.stats(lb)
        cert = st.get("certificate_holds_fraction")
        say(f"  {lb:10s} stable in {100 * st['fraction_stable']:.1f} % of the "
            f"samples, {_worst_text(res, lb, st)}"
            + (f", certificate holds in {100 * cert:.1f} %" if cert is not None else ""))
    name, score = res.influential()
    if name:
        say(f"  most influential parameter: {name} (|corr| = {score:.2f})")
    say(f"wrote {outdir}/ ({', '.join(Path(p).name for p in written.values())}) in "
        f"{time.perf_counter() - t0:.1f} s")


def _worst_text(res, label: str, st: dict) -> str:
    """The worst sample's eigenvalue number with its noise floor: a continuous loop's
    max Re lambda; a sampled-data loop's spectral radius (its verdict's number), with
    the continuous-time equivalent ln(rho) / dt that the abscissa column holds."""
    row = next(r for r in res.rows
               if r["controller"] == label and r["sample"] == st["worst_sample"])
    if st.get("domain") == "discrete":
        return (f"worst spectral radius {st['worst_spectral_radius']:.8f}, noise floor "
                f"{row['radius_noise_floor']:.1e} (ln(rho)/dt {st['worst_abscissa']:+.4g}"
                f" 1/s; sample {st['worst_sample']})")
    return (f"worst max Re lambda {st['worst_abscissa']:+.4g}, noise floor "
            f"{row['noise_floor']:.1e} (sample {st['worst_sample']})")


@command()
def sweep(
    config: Path = typer.Argument(..., help="A config YAML (with --grid) or a sweep file "
                                  "(configs/sweeps/*.yaml: config, grid, verify_nc)."),
    grid: list[str] | None = typer.Option(None, "--grid", help="KEY=V1,V2,... with a "
                                             "dotted config key (repeatable)."),
    verify_nc: int | None = typer.Option(None, "--verify-nc", help="Verify every point "
                                            "on a refined plant of this size."),
    jobs: int | None = typer.Option(None, "--jobs", "-j", help="Parallel workers "
                                       "(default: number of cores)."),
    out: Path | None = typer.Option(None, "--out", help="Output folder "
                                       "(default: results/sweeps/<name>)."),
    force: bool = typer.Option(False, "--force", help="Redo points whose result exists, and run "
                               "even when the estimated memory or time exceeds the limits."),
    executor: str = typer.Option("process", "--executor", help="process or dask."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Dask scheduler "
                                            "address (tcp://host:8786); default: a local "
                                            "cluster."),
):
    """Sweep config keys over a grid: design (+ verify) every point, in parallel."""
    from ..batch import sweep as sweep_mod
    from ..paths import check_path

    check_path(config, "CONFIG")
    if sweep_mod.is_sweep_file(config):
        spec = sweep_mod.load_sweep_file(config)
        if grid:
            spec = sweep_mod.SweepSpec(config=spec.config,
                                       grid={**spec.grid, **sweep_mod.parse_grid(grid)},
                                       verify_nc=spec.verify_nc, name=spec.name)
        if verify_nc is not None:
            spec = sweep_mod.SweepSpec(config=spec.config, grid=spec.grid,
                                       verify_nc=verify_nc, name=spec.name)
        name = spec.name or Path(config).stem
    else:
        if not grid:
            raise ConfigError("--grid", "at least one KEY=V1,V2,... (or a sweep file)",
                              "none")
        spec = sweep_mod.SweepSpec(config=Path(config), grid=sweep_mod.parse_grid(grid),
                                   verify_nc=verify_nc)
        name = Path(config).stem
    from .. import files, limits
    from ..spec.config import check_name

    name = check_name(name, "sweep name")
    limits.check(sweep_mod.estimate(spec, jobs), "--grid", force)
    outdir = files.check_output_dir(Path(out) if out else Path("results") / "sweeps" / name)
    n_points = len(spec.points())
    with progress("sweep") as bar:
        res = sweep_mod.run_sweep(spec, outdir, jobs=jobs, force=force, executor=executor,
                                  scheduler=scheduler, progress=lambda k: bar(k / n_points))
    c = res.counts
    say(f"{len(res.rows)} points ({', '.join(f'{k} {v}' for k, v in c.items())}) "
        f"in {res.wall_time_s:.1f} s")
    say(f"wrote {outdir}/sweep.csv, sweep.json and plots")
