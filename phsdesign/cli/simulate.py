"""phsdesign simulate."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..errors import ConfigError
from ._common import (
    ConfigOpt,
    DiscretizationOpt,
    ForceOpt,
    command,
    default_out,
    progress,
    say,
    with_discretization,
)


@command()
def simulate(
    controller: Path | None = typer.Argument(None, help="Design folder, design.npz, "
                                         "controller.npz or MATLAB .mat (default: the "
                                         "latest design)."),
    nc: int | None = typer.Option(None, "--nc", help="States of the plant P_o "
                                  "(default: simulate.plant_n_c, 200)."),
    t_end: float | None = typer.Option(None, "--t-end", help="Horizon in s "
                                       "(default: simulate.t_end, 0.4)."),
    dt: float | None = typer.Option(None, "--dt", help="Sampling step in s; reference "
                                    "times must be multiples of it (default: "
                                    "simulate.dt, 1e-5; a discrete controller's own "
                                    "sample time)."),
    config: Path | None = ConfigOpt,
    compare: Path | None = typer.Option(None, "--compare", help="A second design or "
                                        "controller, simulated on the same plant and "
                                        "scenario and drawn in the same figures (figure "
                                        "DifferentDesign)."),
    deformation: bool = typer.Option(False, "--deformation", help="The paper's second "
                                     "scenario (simulate.deformation: t in 0..0.2 s, step "
                                     "at 0.1 s): writes simulation_nc<N>_deformation.* "
                                     "and deformation.png."),
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: the "
                                    "design's or controller's folder)."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip the PNG figures."),
    set_: list[str] | None = typer.Option(None, "--set", help="Override a plant.* or "
                                          "simulate.* key of the plant's config: --set "
                                          "simulate.extra_initial='[{tip_force: 5}]' "
                                          "(repeatable)."),
    discretization: str | None = DiscretizationOpt,
    dt_controller: float | None = typer.Option(None, "--dt-controller", help="Also run "
                                               "the controller discretized at this sample "
                                               "time (the sampled-data loop, at its rate), "
                                               "beside the continuous one."),
    method: str = typer.Option("tustin", "--method", help="Discretization for "
                               "--dt-controller: zoh, tustin or tustin-prewarp."),
    force: bool = ForceOpt,
):
    """Simulate a controller on the plant P_o and, for a design, on its design model P
    (Section 4.3)."""
    from .. import files
    from ..analysis import simulate as sim_mod
    from ..analysis.verify import plant_config
    from ..paths import check_path, check_source
    from ..spec.config import parse_override

    t0 = time.perf_counter()
    check_source(controller)
    check_path(config, "--config")
    check_path(compare, "--compare")
    set_ = with_discretization(set_, discretization)
    src = files.load_source(controller)
    if controller is None:
        say(f"design: {src.folder} (latest)")
    for ov in set_ or ():
        keys, _ = parse_override(ov)
        if keys[0] not in ("simulate", "plant"):
            raise ConfigError(f"--set {ov}", "a plant.* or simulate.* key (the controller "
                              "is fixed)", ".".join(keys))
    cfg = plant_config(src, config, set_ or ())
    ctrl = src.controller
    if dt_controller is not None:
        if compare is not None:
            raise ConfigError("--dt-controller", "no --compare with it (the discretized "
                              "controller is the comparison)", "both")
        if dt is not None and abs(dt - dt_controller) > 1e-9 * dt_controller:
            raise ConfigError("--dt", f"the controller's sample time {dt_controller:g} s "
                              "(with --dt-controller the loops are sampled at its rate)",
                              f"{dt:g}")
        dt = dt_controller
    if ctrl.discrete and dt is None and not any(
            parse_override(ov)[0] == ["simulate", "dt"] for ov in set_ or ()):
        dt = ctrl.dt
    scen = sim_mod.scenario(cfg, t_end=t_end, dt=dt, plant_n_c=nc, deformation=deformation)
    sources = [src]
    if dt_controller is not None:
        from ..synthesis.digital import discretize as c2d

        cd = c2d(ctrl, dt_controller, method)
        sources.append(files.ControllerSource(controller=cd, config=src.config,
                                              design_model=None, folder=src.folder,
                                              path=src.path, kind="controller"))
    if compare is not None:
        other = files.load_source(compare)
        sim_mod.same_plant(src.config or cfg, other.config, f"--compare {compare}")
        sources.append(other)
    from .. import limits

    est = None
    for sc in sources:
        model_n = sc.design_model.n if sc.design_model is not None else 0
        e = limits.simulation(scen.plant_n_c + sc.controller.n + model_n, scen.n_steps)
        est = e if est is None else est + e
    limits.check(est, "--nc / --t-end / --dt", force)
    outdir = files.check_output_dir(default_out(src, out))
    plant = sim_mod.plant_for(cfg, scen, src, own=(config is None and not set_))
    sims = []
    for sc in sources:
        with progress(f"simulate {sc.controller.name}") as bar:
            sims.append(sim_mod.simulate(sc, scen, plant=plant, progress=bar))
    extra = {"controller_source": str(src.path)}
    if compare is not None:
        extra["compare_source"] = str(sources[1].path)
    files_ = sim_mod.write_simulation(sims, outdir, cfg, plot=not no_plot, extra=extra,
                                      source=src.path)
    for s in sims:
        for line in s.report_lines():
            say(line)
    tsim = sum(v for k, v in sims[0].timings.items())
    say(f"wrote {outdir}/ ({', '.join(Path(p).name for p in files_.values())}) in "
        f"{time.perf_counter() - t0:.2f} s (simulation {tsim:.2f} s)")
