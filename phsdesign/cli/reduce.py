"""phsdesign reduce."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..errors import ConfigError
from ._common import ConfigOpt, ForceOpt, PlantSetOpt, command, progress, say


def _check_target(outdir: Path, src, key: str):
    """A reduction's folder: new, empty or a reduced controller's (it is replaced
    whole), and not the folder of its own source."""
    from .. import files

    if src.folder is not None and outdir.resolve() == Path(src.folder).resolve():
        raise ConfigError(key, "a folder other than the controller's own (the reduction "
                          "would replace its own source)", repr(str(outdir)))
    files.check_replaceable_dir(outdir, "reduce", key)


@command()
def reduce(
    controller: Path | None = typer.Argument(None, help="Design folder, design.npz or "
                                             "controller.npz with a port-Hamiltonian form "
                                             "(default: the latest design)."),
    order: int | None = typer.Option(None, "--order", "-r", help="Reduced order."),
    tolerance: float | None = typer.Option(None, "--tolerance", help="Pick the smallest "
                                           "order whose tip deviation in the paper's "
                                           "scenario is at most this fraction of the full "
                                           "controller's peak (e.g. 0.01)."),
    sweep_: str | None = typer.Option(None, "--sweep", help="Orders start:stop:step (stop "
                                      "included): reduce_sweep.csv and a plot, with "
                                      "control.balred at the same orders."),
    method: str = typer.Option("modal", "--method", help="modal (lowest-frequency "
                               "modes), balanced, balph, or all (with --sweep)."),
    nc: int | None = typer.Option(None, "--nc", help="Plant size for the verdict and the "
                                  "scenario (default: simulate.plant_n_c, 200)."),
    config: Path | None = ConfigOpt,
    set_: list[str] | None = PlantSetOpt,
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: "
                                    "results/<name>-<method>-r<order>, or "
                                    "results/<name>-reduce for a sweep)."),
    mat: bool = typer.Option(False, "--mat", help="Also write controller.mat."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip the PNG figures."),
    force: bool = ForceOpt,
):
    """Reduce a port-Hamiltonian controller by a structure-preserving projection: the
    reduced controller stays SPR, so its loop with any passive plant stays stable."""
    from .. import files
    from ..analysis import reduced as R
    from ..analysis import simulate as sim_mod
    from ..analysis.verify import plant_config
    from ..controller import check_ports
    from ..paths import check_path, check_source
    from ..spec.config import plant_ports
    from ..synthesis.reduce import METHODS, check_reducible

    t0 = time.perf_counter()
    check_source(controller)
    check_path(config, "--config")
    chosen = [k for k, v in (("--order", order), ("--tolerance", tolerance),
                             ("--sweep", sweep_)) if v is not None]
    if len(chosen) != 1:
        raise ConfigError("--order / --tolerance / --sweep", "exactly one of them",
                          ", ".join(chosen) if chosen else "none")
    methods = list(METHODS) if method == "all" else [method]
    if method == "all" and sweep_ is None:
        raise ConfigError("--method", "one of " + str(list(METHODS)) + " ('all' only "
                          "with --sweep)", "'all'")
    if method != "all" and method not in METHODS:
        raise ConfigError("--method", f"one of {list(METHODS)} (or 'all' with --sweep)",
                          repr(method))
    if out is not None:  # before the work; a reduction writes a whole folder of its own
        (files.check_output_dir(out) if sweep_ is not None else
         files.check_replaceable_dir(out, "reduce"))
    src = files.load_source(controller)
    ctrl = src.controller
    if sweep_ is not None:  # a sweep adds its result set to its folder: checked now
        files.check_output_dir(Path(out) if out else Path("results") / f"{ctrl.name}-reduce",
                               "--out" if out else "the default output folder")
    if sweep_ is None and (out is not None or order is not None):
        _check_target(Path(out) if out is not None else
                      Path("results") / f"{ctrl.name}-{method}-r{order}", src,
                      "--out" if out is not None else "the default output folder")
    check_reducible(ctrl, order if order is not None else ctrl.m)
    orders = R.parse_orders(sweep_) if sweep_ is not None else []
    cfg = plant_config(src, config, set_ or ())
    check_ports(ctrl, plant_ports(cfg["plant"]), "--config" if config else "plant")
    scen = sim_mod.scenario(cfg, plant_n_c=nc)
    from .. import limits

    runs = 1 + (len(orders) * (len(methods) + 1) if sweep_ is not None else
                ctrl.n if tolerance is not None else 1)
    limits.check(limits.repeat(limits.simulation(scen.plant_n_c + ctrl.n, scen.n_steps),
                               runs), "--nc" if sweep_ is None else "--sweep", force)
    plant = sim_mod.plant_for(cfg, scen, src, own=False)
    say(f"controller: {src.path} ({ctrl.kind}, order {ctrl.n}); plant n = "
        f"{plant.n}, paper scenario t = 0..{scen.t_end:g} s")
    ref = R.reference(ctrl, plant, scen, cfg)
    name = ctrl.name
    if sweep_ is not None:
        total = len(orders) * (len(methods) + 1)
        with progress("reduce sweep") as bar:
            rows = R.sweep(ref, orders, methods, progress=lambda k: bar(k / total))
        outdir = files.check_output_dir(Path(out) if out else
                                        Path("results") / f"{name}-reduce")
        written = R.write_sweep(rows, ref, outdir, plot=not no_plot,
                                timings={"sweep": time.perf_counter() - t0})
        for meth in [*methods, "balred"]:
            rs = [r for r in rows if r["method"] == meth and "tip_deviation" in r]
            spr = sum(bool(r["strictly_positive_real"]) for r in rs)
            st = sum(bool(r["stable"]) for r in rs)
            best = min(rs, key=lambda r: r["tip_deviation"]) if rs else None
            say(f"  {meth:9s}: SPR at {spr}/{len(rs)} orders, stable on n = "
                f"{plant.n} at {st}/{len(rs)}"
                + (f", smallest tip deviation {100 * best['tip_deviation']:.3g} % "
                          f"(order {best['order']})" if best else ""))
        say(f"wrote {outdir}/ ({', '.join(Path(p).name for p in written.values())})"
            f" in {time.perf_counter() - t0:.1f} s")
        return
    if tolerance is not None:
        res = R.smallest_order(ref, tolerance, method)
    else:
        res = R.reduce_to(ref, order, method)
    m = res.measures
    r = res.reduction.order
    outdir = Path(out) if out else Path("results") / f"{name}-{method}-r{r}"
    if out is None and order is None:  # --tolerance: the order, and the name, are known now
        _check_target(outdir, src, "the default output folder")
    written = R.write_reduction(res, outdir, plot=not no_plot, mat=mat)
    if tolerance is not None:
        say(f"smallest order within {tolerance:g}: {r} (tried {len(res.search)})")
    st = res.reduction.structure
    say(f"order {r} ({method}): Jr skew {st['Jr_skew']:.1e}, min eig Rr "
        f"{st['min_eig_Rr']:.3g}, min eig Qr {st['min_eig_Qr']:.3g}; "
        + ("strictly positive real" if m["strictly_positive_real"] else
                  "NOT strictly positive real") + f", margin {m['margin']:.3g}")
    say(f"  relative H-inf error {m['hinf_relative_error']:.3g} (worst at "
        f"{m['hinf_worst_frequency']:.4g} rad/s, band {ref.band[0]:.3g}.."
        f"{ref.band[1]:.3g} rad/s); gain within {100 * m['accuracy_rtol']:g} % "
        f"below {m['accurate_below']:.4g} rad/s")
    say(f"  plant n = {plant.n}: " + (m.get("_verdict_text") or (
        f"max Re lambda = {m['abscissa']:+.4e}, noise floor {m['noise_floor']:.1e}: "
        f"{m['verdict']}")))
    from ..plant.reconstruct import has_displacement

    if has_displacement(plant):
        say(f"  paper scenario: tip deviation {100 * m['tip_deviation']:.3g} % of the "
            f"full peak, w(b, t_end) = {1e3 * m['final_tip_displacement']:.4f} mm (full "
            f"{1e3 * m['final_tip_displacement_full']:.4f} mm)")
    else:
        say(f"  scenario: deviation of the first output {100 * m['tip_deviation']:.3g} % "
            f"of the full peak, y_1(t_end) = {m['final_tip_displacement']:.6g} (full "
            f"{m['final_tip_displacement_full']:.6g})")
    say(f"wrote {outdir}/ ({', '.join(Path(p).name for p in written.values())}) in "
        f"{time.perf_counter() - t0:.2f} s")
