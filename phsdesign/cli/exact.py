"""phsdesign exact."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer

from ._common import ConfigOpt, ForceOpt, PlantSetOpt, command, say


@command("exact")
def exact_cmd(
    target: Path = typer.Argument(..., help="A config (.yaml: the open-loop results), or "
                                  "a design folder, design.npz, controller.npz or .mat "
                                  "(also the closed loop with the PDE)."),
    config: Path | None = ConfigOpt,
    set_: list[str] | None = PlantSetOpt,
    omega: str | None = typer.Option(None, "--omega", help="lo:hi:n log-spaced "
                                     "frequencies of the frequency response [rad/s] "
                                     "(default: a decade below the lowest mode up to the "
                                     "band, 2000 points)."),
    band: float | None = typer.Option(None, "--band", help="Spectra are computed and "
                                      "certified for Im lambda in [0, BAND] rad/s "
                                      "(default: 5 times the design model's largest "
                                      "frequency)."),
    tol: float = typer.Option(0.01, "--tol", help="Relative error of the design model's "
                              "G that bounds the range of validity."),
    line: float = typer.Option(0.05, "--line", help="G is compared along s = w (j + LINE) "
                               "(on the axis itself both have poles)."),
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: the "
                                    "design's or controller's folder; for a config "
                                    "results/<name>)."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Skip the figures."),
    force: bool = ForceOpt,
):
    """Verify against the PDE itself: exact transfer matrix, exact spectrum with a
    certificate that no eigenvalue is missing, convergence of the discretization, range
    of validity of the design model, and (given a controller) the closed-loop poles of
    the PDE with the controller and their decay law.

    Exit status 0 when every spectrum is certified and no closed-loop PDE pole in the
    band has Re >= 0; 1 otherwise.
    """
    from ..analysis import exact as X
    from ..paths import check_path

    t0 = time.perf_counter()
    check_path(target, "TARGET")
    check_path(config, "--config")
    is_cfg = target.suffix in (".yaml", ".yml")
    src = None
    if not is_cfg:
        from .. import files

        src = files.load_source(target)
    from .. import files as _files

    if out is not None:
        _files.check_output_dir(out)
    else:  # the default folder, known before the work too
        if src is not None:
            default = (src.folder if src.folder is not None else
                       Path("results") / src.controller.name)
        else:
            from ..spec.config import load_config

            default = Path("results") / load_config(target, set_ or ()).get("name", "plant")
        _files.check_output_dir(default, "the default output folder")
    res = X.exact(target if is_cfg else src, config=config, overrides=set_ or (),
                  omega=None if omega is None else X.parse_omega(omega), band=band,
                  tol=tol, line=line, force=force)
    ol = res.open_loop
    say(f"{res.name}: exact {res.model} plant ({'lossless' if res.lossless else 'damped'}"
        f"), band Im <= {ol.w_max:.4g} rad/s")
    low = ", ".join(f"{abs(z.imag):.6g}" if res.lossless else f"{z.real:.4g}{z.imag:+.6g}j"
                    for z in ol.roots[:4])
    say(f"  open loop: {ol.roots.size} eigenvalues ({ol.method}), "
        f"{'certified' if ol.certified else 'NOT certified'} by the argument principle"
        f" on {len(ol.counts)} rectangles; lowest {low}")
    c = res.convergence
    if c["observed_order"] is not None:
        e = [r["relative_error"][0] for r in c["rows"]]
        order = c["observed_order"]
        say(f"  discretization: lowest mode error {e[0]:.2e} at n_c = "
            f"{c['rows'][0]['n_c']} .. {e[-1]:.2e} at n_c = {c['rows'][-1]['n_c']}, "
            + ("at round-off (no order to observe)" if c.get("at_roundoff")
               or max(e) <= 1e-12 else
               f"observed order {order:.3f}" if np.isfinite(order) else
               "observed order undefined"))
    v = res.validity
    say(f"  design model G: error {res.error[0]:.2e} at {res.omega[0]:.3g} rad/s; "
        + (f"valid ({tol:g}) on {v[0]:.4g} .. {v[1]:.4g} rad/s" if v else
                  f"above the tolerance {tol:g} already at the lowest frequency")
        + ("" if res.port_check is None else
                  f"; exact |G + G^H| / |G| <= {res.port_check:.1e} (lossless)"))
    v6 = X.validity_range(res.omega, res.error, 1e-6)
    say("  design model G within 1e-6 " + (f"on {v6[0]:.4g} .. {v6[1]:.4g} rad/s" if v6
                                          else "nowhere (already off at the lowest "
                                          "frequency)"))
    if res.closed_loop is not None:
        cl = res.closed_loop
        lo = ", ".join(f"{z.real:.4g}{z.imag:+.6g}j" for z in cl.roots[:3])
        say(f"  closed loop with the PDE: {cl.roots.size} poles, "
            f"{'certified' if cl.certified else 'NOT certified'}; lowest {lo}")
        from ..analysis.pde_spectrum import abscissa_bound

        j = int(np.argmax(cl.roots.real))
        est = None if cl.error_estimate is None else float(cl.error_estimate[j])
        bound = abscissa_bound(cl)
        say(f"    max Re in the band {cl.roots.real.max():+.4e}"
            + (f" (error estimate {est:.1e}; every pole's Re + estimate <= {bound:+.3e})"
               if est is not None else "") + ": "
            + ("stable in the band" if res.stable_in_band else
               "not certified" if not cl.certified else
               "NOT stable in the band" if (cl.roots.real - (
                   0.0 if cl.error_estimate is None else cl.error_estimate)).max() > 0 else
               "undetermined (a pole within its error estimate of the axis)"))
        dl = res.design_loop
        if dl is not None:
            say(f"    design loop (model + controller): its {dl['modes']} lowest poles "
                f"within {dl['max_relative_distance']:.1e} (relative) of the PDE loop's")
        d = res.decay
        if d is not None and not d.get("meaningful", True):
            say(f"    no decay law above {d['w_range'][0]:.3g} rad/s: {d['reason']}")
        elif d is not None:
            say(f"    decay law |Re lambda| ~ {d['c']:.3g} w^({-d['p']:.3f}) above "
                f"{d['w_range'][0]:.3g} rad/s (envelope; all poles: p = "
                f"{d['all']['p']:.2f}, spread {d['all']['spread_decades']:.2f} "
                "decades)")
        for r in res.refined:
            pde = r.get("pde_abscissa_below_w_end")
            be = r.get("abscissa_over_nearest_branch_end")
            cert = ("" if r.get("certificate_bound") is None else
                    f"; certificate {'holds' if r['certificate_holds'] else 'FAILS'}, "
                    f"proves <= {r['certificate_bound']:.1e}")
            say(f"    refined n = {r['n_c']}: abscissa {r['abscissa']:+.3e} (noise floor "
                f"{r['noise_floor']:.1e}{cert}: {r['verdict']}) at "
                f"{r['abscissa_frequency']:.4g} rad/s"
                + (f" ({be:.3f} x a branch end 2c/h of its grid)"
                          if be and abs(be - 1) < 0.1 else "")
                + f"; spectrum ends at {r['w_end']:.3g} rad/s"
                + (f"; PDE loop below that: {pde:+.3e}" if pde is not None else ""))
    if out is None:
        out = (src.folder if src is not None and src.folder is not None else
               Path("results") / (res.name if src is None else src.controller.name))
    written = X.write_result(res, out, plot=not no_plot)
    say(f"wrote {out}/ ({', '.join(Path(p).name for p in written.values())}) in "
        f"{time.perf_counter() - t0:.2f} s")
    raise typer.Exit(res.exit_status)
