"""Figures of ``phsdesign exact``: the design model against the PDE."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import fixed_margins, log_labels


def frequency_response(res) -> Figure:
    """|G(s)| (largest singular value) of the exact plant and of the design model along
    s = w (j + zeta_line), the phase of each port's collocated G_ii, and their relative
    error with the tolerance and the range of validity."""
    fig = Figure(figsize=(8.4, 8.6))
    fixed_margins(fig, left=0.85, hgap=0.12, nrow=3)
    ax, axp, ax2 = fig.subplots(3, 1, sharex=True, height_ratios=[3, 2, 2])
    w = res.omega
    ge = np.linalg.norm(res.G_exact, 2, axis=(1, 2))
    gm = np.linalg.norm(res.G_model, 2, axis=(1, 2))
    ax.loglog(w, ge, color="k", lw=1.3, label="exact PDE")
    ax.loglog(w, gm, color="tab:orange", lw=1.0, ls="--",
              label=f"design model (n_c = {res.config['plant']['n_c']})")
    ax.axvline(res.design_w_max, color="0.4", ls=":", lw=1,
               label=f"design model's largest frequency {res.design_w_max:.3g} rad/s")
    ax.set_ylabel("\u2016G(s)\u2016\u2082")
    ax.set_title(f"{res.name}: transfer matrix along s = w (j + {res.line:g}), "
                 f"{res.G_exact.shape[1]} port(s)", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    colors = ("k", "tab:blue", "tab:green", "tab:purple")
    for i in range(res.G_exact.shape[1]):
        c = colors[i % len(colors)]
        for G, ls, who in ((res.G_exact, "-", "exact"), (res.G_model, "--", "model")):
            axp.semilogx(w, np.degrees(np.unwrap(np.angle(G[:, i, i]))), color=c, ls=ls,
                         lw=1.1 if ls == "-" else 0.9,
                         label=f"∠G{i + 1}{i + 1} {who}")
    axp.set_ylabel("phase [°]")
    axp.grid(True, which="major", alpha=0.3)
    axp.legend(fontsize=7, loc="lower left", ncol=2)
    ax2.loglog(w, np.maximum(res.error, 1e-17), color="tab:red", lw=1.0,
               label="relative error of the design model")
    if res.G_error_estimate.max() > 0:
        ax2.loglog(w, np.maximum(res.G_error_estimate / np.linalg.norm(
            res.G_exact, 2, axis=(1, 2)), 1e-17), color="0.5", lw=0.8,
            label="error estimate of the exact G (Richardson)")
    ax2.axhline(res.tol, color="k", ls="--", lw=0.8, label=f"tolerance {res.tol:g}")
    if res.validity is not None:
        ax2.axvspan(*res.validity, color="tab:green", alpha=0.12, lw=0,
                    label=f"valid: {res.validity[0]:.3g} .. {res.validity[1]:.3g} rad/s")
    ax2.set_xlabel("\u03c9 [rad/s]")
    ax2.set_ylabel("relative error")
    log_labels(ax.yaxis, ax2.xaxis, ax2.yaxis)
    ax2.grid(True, which="major", alpha=0.3)
    ax2.legend(fontsize=8, loc="upper left")
    return fig


def spectrum_convergence(res) -> Figure:
    """Relative error of the discretized eigenvalues against the exact ones, against h,
    with a slope-2 reference."""
    conv = res.convergence
    fig = Figure(figsize=(7.2, 4.8))
    fixed_margins(fig, left=0.85)
    ax = fig.add_subplot()
    h = np.array([r["h"] for r in conv["rows"]])
    E = np.array([r["relative_error"] for r in conv["rows"]])
    ex = conv["exact"]
    if E.ndim != 2 or not E.shape[1]:   # only rigid modes (s = 0) in the band
        ax.text(0.5, 0.5, "no nonzero mode in the band: nothing to converge",
                transform=ax.transAxes, ha="center", va="center")
        ax.set_title(f"{res.name}: discretized vs exact open-loop spectrum", fontsize=10)
        return fig
    for i in range(E.shape[1]):
        v = ex[i] if res.lossless else complex(*ex[i])
        lab = f"{abs(v):.6g} rad/s" if res.lossless else f"{v.real:.3g}{v.imag:+.6g}j"
        ax.loglog(h, np.maximum(E[:, i], 1e-17), "o-", ms=4, lw=1, label=f"mode {i + 1}: {lab}")
    floor = np.array([r.get("noise_floor", [np.nan])[0] for r in conv["rows"]], float)
    if np.isfinite(floor).all():
        ax.loglog(h, floor, color="0.5", ls="--", lw=1,
                  label="round-off bound of mode 1 (eps rho(A) / |lambda|)")
    roundoff = bool(conv.get("at_roundoff"))
    order = conv.get("observed_order")
    observed = order is not None and bool(np.isfinite(order))
    if not roundoff:  # a reference line of the observed order (2, the staggered grid's,
        # when none is observed)
        slope = float(order) if observed else 2.0
        ref = E[0, 0] * (h / h[0]) ** slope
        ax.loglog(h, ref, "k:", lw=1,
                  label=f"slope {slope:.2f} (observed)" if observed else "slope 2")
    n = [r["n_c"] for r in conv["rows"]]
    ax.set_xlabel("grid step h [m]  (n_c = " + ", ".join(map(str, n)) + ")")
    ax.set_ylabel("relative error of the eigenvalue")
    ax.set_title(f"{res.name}: discretized vs exact open-loop spectrum"
                 + (", at round-off (no order to observe)" if roundoff else
                    f", observed order {order:.2f}" if observed else ""), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    log_labels(ax.xaxis, ax.yaxis)
    return fig


def closed_loop_pde_poles(res) -> Figure:
    """|Re lambda| against Im lambda: the closed-loop PDE poles, the refined
    discretizations' closed-loop eigenvalues, the fitted decay law, and each refined
    loop's abscissa at the frequency where it is attained."""
    fig = Figure(figsize=(8.8, 5.6))
    fixed_margins(fig, left=0.85)
    ax = fig.add_subplot()
    cl = res.closed_loop
    band = cl.w_max
    colors = ["tab:blue", "tab:orange", "tab:purple", "tab:brown"]
    shown = 0
    for r, c in zip(res.refined, colors, strict=False):
        ev = r["eigenvalues"]
        ev = ev[(ev.imag > 0) & (ev.imag <= band) & (ev.real < 0)]
        shown += ev.size
        ax.scatter(ev.imag, -ev.real, s=10, marker="+", color=c, lw=0.7, alpha=0.7,
                   label=f"refined n = {r['n_c']} (spectrum ends at {r['w_end']:.2g} rad/s)")
        if r["abscissa"] < 0 and r["abscissa_frequency"] <= band:
            ax.scatter([r["abscissa_frequency"]], [-r["abscissa"]], s=90, facecolors="none",
                       edgecolors=c, lw=1.3)
    p = cl.roots[(cl.roots.imag > 0) & (cl.roots.real < 0)]
    shown += p.size
    if not shown:   # only real poles in the band (a log-log plot of nothing)
        ax.text(0.5, 0.5, "no complex pole in the band", transform=ax.transAxes,
                ha="center", va="center")
        ax.set_ylim(1e-6, 1.0)
        ax.set_xlim(max(band, 1e-6) / 100, max(band, 1e-6) * 10)
    ax.scatter(p.imag, -p.real, s=16, marker="o", facecolors="none", edgecolors="k",
               lw=0.9, label=f"PDE closed loop ({cl.roots.size} poles, "
               + ("certified" if cl.certified else "NOT certified") + ")")
    d = res.decay
    if d is not None and d.get("meaningful", True):  # a fit that is no decay law: none
        w = np.geomspace(d["w_range"][0], d["w_range"][1], 50)
        ax.loglog(w, d["c"] * w ** (-d["p"]), "g-", lw=1.4,
                  label=(f"decay law |Re \u03bb| \u2248 {d['c']:.3g} "
                         f"\u03c9^-{d['p']:.2f} (envelope)"))
        if "envelope_points" in d:
            e = np.array(d["envelope_points"])
            ax.scatter(e[:, 0], e[:, 1], s=40, marker="s", facecolors="none",
                       edgecolors="g", lw=1.0)
    ax.axvline(res.design_w_max, color="0.4", ls=":", lw=1,
               label=f"design model's largest frequency {res.design_w_max:.3g} rad/s")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Im \u03bb [rad/s]")
    ax.set_ylabel("\u2212Re \u03bb [1/s]  (damping)")
    log_labels(ax.xaxis, ax.yaxis)
    ax.set_title(f"{res.name}: closed-loop poles of the PDE with the controller "
                 f"(circled: the refined loops' abscissae)", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    return fig


def controller_passivity(res) -> Figure:
    """lambda_min(G_c + G_c^H)(jw) of the controller (symlog) and, for a lossless plant,
    the exact plant's |G + G^H| / |G| level."""
    fig = Figure(figsize=(8.0, 4.6))
    fixed_margins(fig, left=0.85)
    ax = fig.add_subplot()
    w = res.omega
    v = res.controller_pr
    allv = np.concatenate([v, res.port_curve if res.port_curve is not None else []])
    lt = max(float(np.abs(allv[allv != 0]).min()) if np.any(allv != 0) else 1e-12, 1e-300)
    lt = 10.0 ** np.floor(np.log10(lt))
    ax.semilogx(w, v, color="tab:green", lw=1.2,
                label="controller: \u03bb_min(G_c(j\u03c9) + G_c(j\u03c9)\u1d34)")
    ax.set_yscale("symlog", linthresh=lt)
    ax.axhline(0.0, color="k", lw=0.8)
    if res.port_curve is not None:
        ax.semilogx(w, res.port_curve, color="0.45", lw=0.9,
                    label="exact plant: \u2016G + G\u1d34\u2016 / \u2016G\u2016 (lossless: 0; "
                          "round-off)")
    ax.set_xlabel("\u03c9 [rad/s]")
    ax.set_ylabel("(symlog)")
    log_labels(ax.xaxis)
    from .common import _plain_labels

    _plain_labels(ax.yaxis)
    ax.set_title(f"{res.name}: frequency-domain passivity", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def exact_figures(res) -> dict:
    """{file stem: Figure} of the exact command."""
    out = {"frequency_response": frequency_response(res),
           "spectrum_convergence": spectrum_convergence(res)}
    if res.closed_loop is not None:
        out["closed_loop_pde_poles"] = closed_loop_pde_poles(res)
        out["controller_passivity"] = controller_passivity(res)
    return out
