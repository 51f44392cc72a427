"""phsdesign verify."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..errors import ConfigError
from ._common import (
    ConfigOpt,
    DiscretizationOpt,
    ForceOpt,
    PlantSetOpt,
    command,
    default_out,
    say,
    with_discretization,
)


def _passivity_line(p, what="controller") -> str:
    if p is None:
        return ""
    kind = ("strictly positive real" if p.strictly_positive_real else
            "positive real, not strictly" if p.positive_real else "not positive real")
    wf = "infinity" if p.worst_frequency == float("inf") else f"{p.worst_frequency:.4g} rad/s"
    why = f" ({p.reasons[0]})" if p.reasons and not p.strictly_positive_real else ""
    return f"  {what}: {kind}, margin {p.margin:.3g} at {wf} [{p.method}]{why}"


def _exact_abscissa_text(e: dict) -> str:
    """The PDE loop's abscissa in the band with its error estimate and the bound the
    roots prove (max of Re + estimate over the poles), and what that says."""
    a = e.get("abscissa_in_band")
    if a is None:
        return "no pole in the band"
    est, bound = e.get("abscissa_error_estimate"), e.get("abscissa_bound")
    text = f"max Re in band {a:+.4e}"
    text += (", no error estimate" if est is None else f", error estimate {est:.1e}")
    if bound is not None:
        text += f", every pole's Re + estimate <= {bound:+.3e}"
    verdict = ("stable in the band" if e.get("stable_in_band") else
               "not certified" if not e.get("certified") else
               "NOT stable in the band" if a - (est or 0.0) > 0 else
               "undetermined (a pole within its error estimate of the axis)")
    return f"{text} ({verdict})"


def _verify_lines(r):
    """Summary lines of one verification (the controller and, if asked, the baseline)."""
    s = r.loop
    if r.design_n_c is None:
        where = f"controller order {r.controller_order}"
    elif r.refinement == "same":
        where = f"the design size, controller order {r.controller_order}"
    else:
        where = (f"{r.refinement} than the design size {r.design_n_c}, controller order "
                 f"{r.controller_order}")
    size = f"n = {r.n}" + (f" (n_c = {r.n_c})" if r.n != r.n_c else "")
    out = [f"{size} ({where}): {r.verdict}"]
    if r.refinement == "coarser" and r.design_n_c is not None:
        out.append(f"  note: n = {r.n} is coarser than the design model: a consistency "
                   "check of the certificate, not a refinement")
    sp = s.spectrum
    where = "" if sp.method == "dense" else (f" in band Im <= {sp.band[1]:.3g} rad/s "
                                             f"(depth {sp.band_depth:.2g}, {sp.n_shifts} shifts)")
    if s.discrete:
        out.append(f"  {s.label}: spectral radius {s.spectral_radius:.8f} (sampled-data loop,"
                   f" dt = {r.controller['dt']:g} s), noise floor {s.noise_floor:.1e}")
    else:
        out.append(f"  {s.label}: max Re lambda = {s.max_real:+.4e}{where}, noise floor "
                   f"{s.noise_floor:.1e}")
        if r.low_band is not None:
            out.append(f"  low band (the {r.low_band['modes']} modes below "
                       f"{r.low_band['w_max']:.3g} rad/s, the design model's band): "
                       f"max Re lambda = {r.low_band['max_real']:+.4e}")
    if r.exact is not None:
        e = r.exact
        lo = ", ".join(f"{a:.4g}{b:+.6g}j" for a, b in e["lowest_poles"][:2])
        d = e["decay_law"]
        out.append(f"  PDE (exact): {e['count']} closed-loop poles with Im <= {e['band']:.3g} "
                   f"rad/s, {'certified' if e['certified'] else 'NOT certified'}; lowest "
                   f"{lo}; {_exact_abscissa_text(e)}"
                   + (f"; decay |Re| ~ {d['c']:.3g} w^({-d['p']:.2f})" if d else ""))
    c = s.certificate
    if c is not None:
        out.append(f"  certificate ({'holds' if c['holds'] else 'FAILS'}): residual "
                   f"{c['relative_residual']:.1e}, lambda_max {c['lambda_max_sym']:.1e} <= "
                   f"{c['lambda_max_tolerance']:.1e}, proves max Re <= "
                   f"{c['abscissa_bound']:.1e}; power balance error "
                   f"{s.power_balance['max_relative_error']:.1e}")
    else:
        out.append("  certificate: none (the controller has no port-Hamiltonian form"
                   + (" or is discrete)" if s.discrete else ")"))
    if r.passivity is not None:
        out.append(_passivity_line(r.passivity))
    if r.baseline is not None:
        b = r.baseline
        out.append(f"  {b.label}: max Re lambda = {b.max_real:+.4e}, noise floor "
                   f"{b.noise_floor:.1e}: {b.verdict}")
        if r.baseline_passivity is not None:
            out.append(_passivity_line(r.baseline_passivity, "baseline"))
    return out



@command("verify")
def verify_cmd(
    controller: Path | None = typer.Argument(None, help="Design folder, design.npz, "
                                            "controller.npz or MATLAB .mat (variables A B "
                                            "C D [Ts]); default: the latest design."),
    nc: list[int] | None = typer.Option(None, "--nc", help="Plant state dimension N, "
                                           "a multiple of the variable count; repeatable "
                                           "(default: verify.n_c of the plant's config)."),
    config: Path | None = ConfigOpt,
    set_: list[str] | None = PlantSetOpt,
    discretization: str | None = DiscretizationOpt,
    baseline: str | None = typer.Option(None, "--baseline", help="Also verify the "
                                           "standard observer design 'lqg' (same K, L "
                                           "from the dual LQR)."),
    sweep_: str | None = typer.Option(None, "--sweep", help="Verify the sizes "
                                         "start:stop:step (stop included) and plot the "
                                         "spectral abscissa against n."),
    out: Path | None = typer.Option(None, "--out", help="Output folder "
                                       "(default: the design's or controller's folder)."),
    method: str = typer.Option("auto", "--method", help="auto (dense up to 3000 "
                               "closed-loop states), dense or sparse."),
    band: float | None = typer.Option(None, "--band", help="Sparse mode: upper end of "
                                         "the frequency band in rad/s (default: twice "
                                         "the design model's largest frequency)."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip the PNG figures."),
    exact: bool = typer.Option(False, "--exact", help="Also compute the closed-loop poles "
                               "of the PDE itself (phsdesign exact), certified up to "
                               "--exact-band."),
    exact_band: float | None = typer.Option(None, "--exact-band", help="Band of --exact "
                                            "[rad/s] (default: 5 times the design model's "
                                            "largest frequency)."),
    force: bool = ForceOpt,
):
    """Verify a controller on a plant: eigenvalues, certificate, passivity, verdict.

    Exit status 0 when the loop is stable at every size, 1 when not.
    """
    from .. import files
    from ..analysis import verify as V
    from ..paths import check_path, check_source

    t0 = time.perf_counter()
    check_source(controller)
    check_path(config, "--config")
    if exact_band is not None and not exact:
        raise ConfigError("--exact-band", "only with --exact (the band of the PDE loop's "
                          "poles)", f"--exact-band {exact_band:g} without --exact")
    if exact_band is not None:
        V.check_exact_band(exact_band)
    set_ = with_discretization(set_, discretization)
    src = files.load_source(controller)
    say(f"controller: {src.path} ({src.controller.kind}, order {src.controller.n}"
        + (f", dt = {src.controller.dt:g} s" if src.controller.discrete else "")
        + ")" + (" (the latest design)" if controller is None else ""))
    cfg = V.plant_config(src, config, set_ or ())
    if config is not None or set_:
        say(f"plant: {config if config is not None else 'the design config'}"
            + (f" with {', '.join(set_)}" if set_ else ""))
    sizes = list(nc) if nc else None
    size_key = "--nc"
    if sizes is None and sweep_ is None:
        v = cfg["verify"]["n_c"]
        sizes = list(v) if isinstance(v, list) else [v]
        size_key = "verify.n_c"
    for n in sizes or []:
        V.check_size(cfg, n, key=size_key)
    swept = V.parse_sweep(sweep_) if sweep_ is not None else []
    for n in swept:
        V.check_size(cfg, n, key="--sweep")
    from .. import limits

    ctrl = src.controller
    every = [*(sizes or []), *swept]
    if exact and ctrl.discrete:
        V.check_exact_option(True, ctrl, 1.0, src)
    picked = {V.pick_method(method, n + ctrl.n, ctrl.discrete, ctrl.n, cfg) for n in every}
    if band is not None and "sparse" not in picked:
        raise ConfigError("--band", "only where the sparse route runs (--method sparse, "
                          f"or auto beyond {V.DENSE_MAX} closed-loop states when it is "
                          "the faster): dense eigenvalues are the whole spectrum",
                          f"--band {band:g} with dense eigenvalues at every size")
    bl_order = None
    if baseline is not None:
        bl_order = (src.design_model.n if src.design_model is not None
                    else cfg["plant"]["n_c"])
    est = V.estimate(ctrl, every, method, cfg, baseline_order=bl_order)
    limits.check(est, "--sweep" if swept else "--nc", force)
    if method == "sparse" and every:
        dense_s = V.estimate(ctrl, every, "dense", cfg, baseline_order=bl_order,
                             passivity_test=False).seconds
        if max(n + ctrl.n for n in every) <= V.DENSE_HARD_MAX and \
                est.seconds > 2.0 * dense_s:
            say(f"note: --method sparse is estimated at {limits._fmt_time(est.seconds)} "
                f"here, dense at {limits._fmt_time(dense_s)} (and dense eigenvalues are "
                "the whole spectrum); --method auto picks the faster")
    bnd = None if band is None else (0.0, band)
    outdir = files.check_output_dir(default_out(src, out))
    status = 0
    pas = bpas = None
    bl = V.baseline_controller(src, cfg, baseline)[0] if baseline is not None else None
    for n in sizes or []:
        # the config and overrides as given: verify.design_model decides whether the
        # design's own model still stands (an override of the discretization alone)
        r = V.verify(src, n, baseline=bl, method=method, band=bnd, config=config,
                     overrides=set_,
                     with_passivity=pas if pas is not None else True,
                     baseline_passivity=bpas,
                     exact=(exact_band if exact_band is not None else True) if exact
                     else False, force=force)
        pas, bpas = r.passivity, r.baseline_passivity
        files_ = V.write_result(r, outdir, plot=not no_plot)
        for line in _verify_lines(r):
            say(line)
        stem = Path(files_["npz"]).with_suffix("")
        say(f"  wrote {stem}.{{{','.join(sorted(k for k in files_ if k != 'config'))}}}")
        status = max(status, r.exit_status)
    if swept:
        rs = V.sweep(src, swept, baseline=bl, method=method, band=bnd, config=config,
                     overrides=set_)
        files_ = V.write_sweep(rs, outdir, plot=not no_plot)
        bad = [r.n_c for r in rs if not r.stable]
        what, vals = (("spectral radius", [r.loop.spectral_radius for r in rs])
                      if rs[0].loop.discrete else
                      ("max Re lambda", [r.loop.max_real for r in rs]))
        say(f"sweep n = {swept[0]}..{swept[-1]} ({len(rs)} sizes): "
            + ("stable at every size" if not bad else f"NOT stable at n = {bad}")
            + f", {what} from {min(vals):.6g} to {max(vals):.6g}")
        if baseline is not None:
            ub = [r.n_c for r in rs if r.baseline.verdict == V.VERDICT_UNSTABLE]
            say(f"  baseline unstable at {len(ub)} of {len(rs)} sizes"
                + (f" (first n = {ub[0]})" if ub else ""))
        stem = Path(files_["npz"]).with_suffix("")
        say(f"  wrote {stem}.{{{','.join(sorted(k for k in files_ if k != 'config'))}}}")
        status = max(status, max(r.exit_status for r in rs))
    say(f"done in {time.perf_counter() - t0:.2f} s")
    raise typer.Exit(status)
