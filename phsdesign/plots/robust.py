"""Figures of ``phsdesign robust``."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import _decade_below, _length_unit, _symlog_ticks

COLORS = {"spr": "tab:green", "controller": "tab:green", "lqg": "tab:red",
          "baseline": "tab:red"}


def abscissa_label(rows, short: bool = False) -> str:
    """What the rows' ``abscissa`` is: a continuous loop's max Re lambda(A_cl); for a
    sampled-data loop ln(rho)/dt, its spectral radius rho as a continuous-time rate
    (:func:`phsdesign.analysis.robust.loop_measures`). ``short``: without saying what
    rho is."""
    domains = {r.get("domain", "continuous") for r in rows}
    cont, disc = r"max Re $\lambda(A_{cl})$", r"$\ln\rho\,/\,dt$"
    if "discrete" not in domains:
        return cont
    what = "" if short else r" ($\rho$: spectral radius of the sampled loop)"
    if domains == {"discrete"}:
        return disc + what
    return f"{cont} or {disc}" + what


def robust_figure(res) -> Figure:
    """Histograms of the closed-loop abscissa for each controller (symlog, 0 marked); the
    abscissa against the most influential parameter factor; with simulations, the band
    of tip responses (5/50/95 % quantiles) over the samples."""
    sim = res.spec.simulate
    nrow = 3 if sim else 2
    fig = Figure(figsize=(7.2, 4.0 * nrow), layout="constrained")
    axs = fig.subplots(nrow, 1)
    allv = np.array([r["abscissa"] for r in res.rows], dtype=float)
    mag = np.abs(allv[allv != 0])
    lt = _decade_below(mag.min()) if mag.size else 1e-9
    lo, hi = min(allv.min(), -lt) * 1.5, max(allv.max(), lt) * 1.5
    # symlog-spaced bins: linear inside [-lt, lt], log outside
    def edges(a, b):
        neg = -np.geomspace(max(-a, lt), lt, 25) if a < -lt else np.zeros(0)
        pos = np.geomspace(lt, max(b, lt), 25) if b > lt else np.zeros(0)
        return np.unique(np.r_[neg, np.linspace(-lt, lt, 5), pos])

    bins = edges(lo, hi)
    ax = axs[0]
    for lb in res.labels:
        a = np.array([r["abscissa"] for r in res.rows if r["controller"] == lb])
        st = res.stats(lb)
        worst = f"{st['worst_abscissa']:+.3g} (sample {st['worst_sample']})"
        if st.get("domain") == "discrete":
            worst = (f"$\\rho$ {st['worst_spectral_radius']:.8f} "
                     f"($\\ln\\rho/dt$ {st['worst_abscissa']:+.3g}, sample {st['worst_sample']})")
        ax.hist(a, bins=bins, color=COLORS.get(lb, "0.4"), alpha=0.35, histtype="stepfilled",
                edgecolor=COLORS.get(lb, "0.4"), lw=1.2,
                label=f"{lb}: {100 * st['fraction_stable']:.0f} % stable, worst "
                      f"{worst}")
    ax.set_xscale("symlog", linthresh=lt)
    ax.set_xlim(lo, hi)
    _symlog_ticks(ax, lo, hi, lt)
    ax.axvline(0.0, color="k", lw=1.0)
    noise = max(float(r["noise_floor"]) for r in res.rows)
    ax.axvspan(-noise, noise, color="0.6", alpha=0.35, lw=0,
               label=f"largest noise floor $\\pm${noise:.1e}")
    quantity = abscissa_label(res.rows)
    ax.set_xlabel(f"{quantity} [1/s]  (symlog)")
    ax.set_ylabel("samples")
    ax.legend(fontsize=8)
    sp = res.spec
    ax.set_title(f"{res.controller['name']}: {sp.samples} plants, spread {sp.spread:g} "
                 f"({sp.profile}), n = {sp.n_c}, seed {sp.seed}", fontsize=10)
    ax = axs[1]
    name, score = res.influential()
    by = {s["sample"]: s for s in res.samples}
    if name is not None:
        for lb in res.labels:
            rs = [r for r in res.rows if r["controller"] == lb]
            x = [by[r["sample"]]["factors"][name] for r in rs]
            ax.scatter(x, [r["abscissa"] for r in rs], s=14, color=COLORS.get(lb, "0.4"),
                       label=lb, alpha=0.8)
        ax.set_xlabel(f"factor on {name} (the most influential: |corr| = {score:.2f})")
    else:
        for lb in res.labels:
            rs = [r for r in res.rows if r["controller"] == lb]
            ax.scatter([r["sample"] for r in rs], [r["abscissa"] for r in rs], s=14,
                       color=COLORS.get(lb, "0.4"), label=lb)
        ax.set_xlabel("sample")
    ax.set_yscale("symlog", linthresh=lt)
    ax.set_ylim(lo, hi)
    _symlog_ticks(ax, lo, hi, lt, axis="y")
    ax.axhline(0.0, color="k", lw=1.0)
    ax.axhspan(-noise, noise, color="0.6", alpha=0.35, lw=0)
    ax.set_ylabel(f"{abscissa_label(res.rows, short=True)} [1/s]  (symlog)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if sim:
        ax = axs[2]
        for lb in res.labels:
            rs = [r for r in res.rows if r["controller"] == lb and r.get("_w_tip")]
            if not rs:
                continue
            t = np.asarray(rs[0]["_t"])
            W = np.array([r["_w_tip"] for r in rs], dtype=float)
            W = W[np.all(np.isfinite(W), axis=1)]
            if not W.size:
                continue
            scale, unit = _length_unit(W)
            q = np.quantile(W, [0.05, 0.5, 0.95], axis=0)
            c = COLORS.get(lb, "0.4")
            ax.fill_between(t, scale * q[0], scale * q[2], color=c, alpha=0.25,
                            label=f"{lb}: 5-95 % of {W.shape[0]} samples")
            ax.plot(t, scale * q[1], color=c, lw=1.0, label=f"{lb}: median")
            ax.set_ylabel(f"w(b, t) [{unit}]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return fig
