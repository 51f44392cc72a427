"""phsdesign discretize, phsdesign design."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ._common import ForceOpt, SetOpt, command, say


def _load(config: Path, overrides):
    from ..paths import check_path
    from ..spec.config import load_config

    check_path(config, "CONFIG")
    return load_config(config, overrides or ())


@command()
def discretize(
    config: Path = typer.Argument(..., help="YAML config file."),
    out: Path | None = typer.Option(None, "--out", help="Output folder "
                                       "(default: results/<name>)."),
    nc: int | None = typer.Option(None, "--nc", help="State dimension (overrides plant.n_c)."),
    set_: list[str] | None = SetOpt,
    force: bool = ForceOpt,
):
    """Discretize the plant (plant.discretization) and write plant.npz."""
    from .. import files as io
    from .. import limits
    from ..plant.discretize import plant_summary
    from ..spec.config import build_plant, check_state_size, n_variables

    cfg = _load(config, set_)
    n = check_state_size(nc if nc is not None else cfg["plant"]["n_c"],
                         n_variables(cfg["plant"]), cfg["plant"]["model"],
                         "n_c (--nc)" if nc is not None else "plant.n_c")
    limits.check(limits.closed_loop(n, dense=True), "--nc" if nc else "plant.n_c", force)
    outdir = io.check_output_dir(Path(out) if out else io.default_design_dir(cfg))
    P = build_plant(cfg, n)
    # beside a design, the design's config.yaml stays; this plant's goes to
    # plant_config.yaml when it differs
    with io.ResultSet(outdir, kind="design") as rs:  # a design folder, holding a plant
        io.save_config_beside(rs.stage, cfg, "plant")
        path = rs.final({"npz": io.save_npz(rs.stage / "plant.npz", P.arrays())})["npz"]
    s = plant_summary(P)
    if P.basis is None:
        grid = f"({P.N} elements x {P.pde.n} variables), h = {P.h:.6g}"
    else:
        b = P.basis
        grid = (f"({P.method}: {b.n_elements} element{'s' if b.n_elements > 1 else ''} of "
                f"degree {b.degree}, {P.N} functions x {P.pde.n} variables, {b.mass} mass, "
                "energy coordinates Q = I)")
    say(f"{cfg['name']}: model {cfg['plant']['model']}, n_c = {P.n} {grid}, inputs "
        f"{', '.join(P.input_names)}")
    e = s["structure_errors"]
    say(f"structure: ||J+J^T||/||J|| = {e['J_skew']:.1e}, min eig Q = "
        f"{e['Q_min_eig']:.3e}, min eig R = {e['R_min_eig']:.1e}")
    say("lowest eigenfrequencies [rad/s]: "
        + ", ".join(f"{w:.6g}" for w in s["lowest_frequencies"]))
    say(f"wrote {path}")


@command()
def design(
    config: Path = typer.Argument(..., help="YAML config file."),
    out: Path | None = typer.Option(None, "--out", help="Output folder "
                                       "(default: results/<name>)."),
    mat: bool = typer.Option(False, "--mat", help="Also write design.mat for MATLAB."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip eigenvalues.png."),
    set_: list[str] | None = SetOpt,
    force: bool = ForceOpt,
):
    """Design the observer-based SPR-PH controller (LQR, Riccati, Prop:Main).

    The output folder is written as one unit: a re-design replaces it whole (with the
    results of the old design in it), and an interrupted one leaves it as it was.
    """
    from .. import files as io
    from ..plots import worker

    t0 = time.perf_counter()
    # first, before the imports below and before any lock: its child imports
    # matplotlib on the other core meanwhile, then draws eigenvalues.png (forked at
    # the process's entry by phsdesign.main, or here when called as run([...]))
    with worker.take(enabled=not no_plot) as figures:
        from .. import limits
        from ..plots.design import loop_panel
        from ..synthesis.pipeline import design as run_design

        cfg = _load(config, set_)
        limits.check(limits.design(cfg["plant"]["n_c"]), "plant.n_c", force)
        outdir = Path(out) if out else io.default_design_dir(cfg)
        with io.FolderTransaction(outdir, "--out" if out else "name") as tx:
            d = run_design(cfg, on_loop=(lambda *loop: figures.submit(
                "design_figure", *loop_panel(*loop))) if not no_plot else None)
            files = io.write_design(d, outdir, mat=mat, plot=not no_plot, transaction=tx,
                                    figures=figures)
    from ..plant.fidelity import validity_text

    s = d.summary()
    r = s["riccati"]
    sa = s["spectral_abscissa"]
    say(f"{cfg['name']}: n_c = {s['n_c']}, inputs = {s['n_inputs']}, "
        f"R_c = {d.alpha:.4g} I ({s['R_c_mode']})")
    if s["R_c_mode"] == "auto":
        search = s.get("R_c_auto_search") or {}
        rc_lo, rc_hi = search.get("rc_edge") or [None, None]
        binding = ("Q_c > 0 fails" if rc_hi is not None and s["admissible_alpha_below"] < rc_hi
                   else "Assump:Rc fails")
        say(f"  R_c auto: admissible (Assump:Rc and Q_c > 0) for alpha <= "
            f"{s['admissible_alpha_certified']:.4g} (certified), not at "
            f"{s['admissible_alpha_below']:.4g} ({binding}"
            + (f"; Assump:Rc alone holds up to {rc_lo:.4g}" if binding.startswith("Q_c")
               else "") + f"); chosen {s['R_c_auto_safety']:g} x "
            f"{s['admissible_alpha_certified']:.4g} = {d.alpha:.4g}")
    disc, val = s["discretization"], s["model_validity"]
    say(f"design model ({disc['method']}" + (f" p = {disc['degree']}" if "degree" in disc
                                             else "") + f", {disc['coordinates']}): G "
        + (validity_text(val) if val.get("valid_up_to") is not None
           else f"not compared with the PDE ({val.get('reason')})") + " of the PDE's")
    if val.get("covers_lowest_poles") is not None:
        say(f"  the {val['lowest_poles']} lowest closed-loop poles lie below "
            f"{val['lowest_poles_below']:.3g} rad/s: "
            + ("inside the model's 1 % band" if val["covers_lowest_poles"] else
               "NOT inside the model's 1 % band (what the design shows there is not what "
               "the plant does; plant.discretization: spectral matches the PDE far "
               "beyond)" if disc["method"] != "spectral" else
               "NOT inside the model's 1 % band (raise plant.n_c)"))
    nf = s.get("spectral_abscissa_noise_floor") or {}

    def floor(key):
        return f" (noise floor {nf[key]:.1e})" if nf.get(key) is not None else ""

    say(f"spectral abscissa: A {sa['A']:.3e}{floor('A')}, A-BK {sa['A_BK']:.4g}"
        f"{floor('A_BK')}, A-LC {sa['A_LC']:.4g}{floor('A_LC')}")
    cc = r["cross_check"]
    say(f"Riccati ({r['method']}): relative residual {r['relative_residual']:.2e}, "
        f"min eig Qc {r['min_eig_Qc']:.4g}, cond {r['cond_Qc']:.3g}"
        + ((f"; Newton check: a Newton step moves Q_c by {cc['relative_difference']:.1e}, "
            f"A_K + 2 R_c Q_c anti-Hurwitz (margin {cc['anti_stable_margin']:.1e})"
            if cc["method"] == "newton" else
            f"; cross-check {cc['method']} differs by {cc['relative_difference']:.1e}")
           if cc else ""))
    say(f"SPR (KYP, P = Qc): epsilon = {s['kyp_certificate']['epsilon']:.4g}, "
        f"R_c recovered from Q_c within {s['matching_errors']['Rc']:.1e} of "
        f"{d.alpha:g} I, matching (A_c) round-off {s['matching_errors']['Ac']:.1e}")
    names = ", ".join(Path(p).name for p in files.values())
    say(f"wrote {Path(files['npz']).parent}/ ({names}) in "
        f"{time.perf_counter() - t0:.2f} s")
