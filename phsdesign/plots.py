"""All plotting (matplotlib, Agg backend; the only module that imports matplotlib).

Plot functions take result objects and return a :class:`matplotlib.figure.Figure`;
saving is :mod:`phsdesign.io`'s job. Figures are built without pyplot, so no global
state and no display is involved.

Eigenvalue plots use symmetric-log axes: for the beam the imaginary parts span
1e3..1e6 rad/s while the real parts are of order 1..1e3, and both must stay readable.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure

STYLES = {
    "A": dict(marker="o", facecolors="none", edgecolors="0.35", s=28, label=r"$\lambda(A)$"),
    "A_BK": dict(marker="x", color="tab:blue", s=26, label=r"$\lambda(A-BK)$"),
    "A_LC": dict(marker="+", color="tab:red", s=40, label=r"$\lambda(A-LC)$"),
    "A_h": dict(marker="o", facecolors="none", edgecolors="0.35", s=28,
                label=r"$\lambda(A_h)$"),
    "A_cl": dict(marker="x", color="tab:green", s=26, label=r"$\lambda(A_{cl})$"),
}


def _linthresh(vals, floor, pct=5.0):
    """Linear range of a symlog axis: the decade below the ``pct`` percentile of the
    non-negligible magnitudes (values below 1e-6 of the largest count as zero)."""
    v = np.abs(np.asarray(vals))
    v = v[v > 1e-6 * v.max()] if v.size and v.max() > 0 else v[:0]
    if v.size == 0:
        return floor
    return max(floor, 10 ** np.floor(np.log10(np.percentile(v, pct))))


def eigenvalue_axes(ax, sets: dict, title: str | None = None, labels: dict | None = None):
    """Scatter eigenvalue sets {style key: array} on symlog axes."""
    allv = np.concatenate([np.asarray(v).ravel() for v in sets.values()])
    for key, ev in sets.items():
        st = dict(STYLES.get(key, dict(marker=".", s=12)))
        if labels and key in labels:
            st["label"] = labels[key]
        ev = np.asarray(ev)
        ax.scatter(ev.real, ev.imag, linewidths=1.0, zorder=3, **st)
    ax.set_xscale("symlog", linthresh=_linthresh(allv.real, 1e-12, pct=0.0))
    ax.set_yscale("symlog", linthresh=_linthresh(allv.imag, 1.0))
    ax.axvline(0.0, color="k", lw=0.8, zorder=1)
    ax.grid(True, which="major", alpha=0.3)
    ax.set_xlabel(r"Re $\lambda$ [1/s]  (symlog)")
    ax.set_ylabel(r"Im $\lambda$ [rad/s]  (symlog)")
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    return ax


def design_eigenvalues(d) -> Figure:
    """Paper figures (a): lambda(A), lambda(A - BK), lambda(A - LC) of a Design."""
    P = d.plant
    A, B, C = P.A, P.B, P.C
    sets = {"A": np.linalg.eigvals(A), "A_BK": np.linalg.eigvals(A - B @ d.K),
            "A_LC": np.linalg.eigvals(A - d.L @ C)}
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    ax = fig.add_subplot()
    sa = d.diagnostics["spectral_abscissa"]
    eigenvalue_axes(ax, sets, title=(
        f"{d.config['name']}: n_c = {P.n}, R_c = {d.alpha:g} I\n"
        f"max Re: A-BK {sa['A_BK']:.3g}, A-LC {sa['A_LC']:.3g}"))
    return fig


# == sweep plots ==
def sweep_heatmap(res, metric: str) -> Figure:
    """Heat map of a sweep metric over the first two swept parameters.

    ``metric``: ``margin`` (closed-loop margin -max Re lambda(A_cl) on the refined plant)
    or ``observer_decay_rate`` (-max Re lambda(A - LC)). Failed points are hatched:
    an inadmissible alpha (Assump:Rc or Q_c > 0 fails) with ``x``, other failures with
    ``//``; the value is drawn on a log colour scale. Further swept parameters give one
    panel per value combination.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    keys = [k for k in res.spec.keys if len(res.spec.grid[k]) > 1]
    if len(keys) == 1:
        xk, yk, rest = keys[0], None, []
    else:
        xk, yk, rest = keys[0], keys[1], keys[2:]
    xs = res.spec.grid[xk]
    ys = res.spec.grid[yk] if yk else [None]
    import itertools

    combos = list(itertools.product(*[res.spec.grid[k] for k in rest])) or [()]
    fixed = {k: res.spec.grid[k][0] for k in res.spec.keys if k not in keys}
    ncol = min(len(combos), 3)
    nrow = int(np.ceil(len(combos) / ncol))
    fig = Figure(figsize=(4.6 * ncol + 0.8, 3.8 * nrow + 0.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    vals_all = [r.get(metric) for r in res.rows if r.get(metric) is not None]
    pos = [v for v in vals_all if v > 0]
    norm = LogNorm(vmin=min(pos), vmax=max(pos)) if len(pos) >= 1 else None
    im = None
    for ax, combo in zip(axes, combos, strict=False):  # the grid may have spare axes
        sel = dict(zip(rest, combo, strict=True))
        Z = np.full((len(ys), len(xs)), np.nan)
        status = np.full((len(ys), len(xs)), "", dtype=object)
        for r in res.rows:
            p = r["params"]
            if any(p.get(k) != v for k, v in {**sel, **fixed}.items()):
                continue
            i = ys.index(p.get(yk)) if yk else 0
            j = xs.index(p[xk])
            v = r.get(metric)
            if r["status"] in ("ok", "unstable") and v is not None and v > 0:
                Z[i, j] = v
            status[i, j] = ("inadmissible" if r.get("inadmissible_alpha")
                            else r["status"])
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad="white")
        im = ax.imshow(np.ma.masked_invalid(Z), origin="lower", aspect="auto", cmap=cmap,
                       norm=norm, extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5))
        for i in range(len(ys)):
            for j in range(len(xs)):
                st = status[i, j]
                if st in ("", "ok"):
                    if np.isfinite(Z[i, j]):
                        light = norm is not None and norm(Z[i, j]) > 0.6
                        ax.text(j, i, f"{Z[i, j]:.2g}", ha="center", va="center", fontsize=7,
                                color="k" if light else "w")
                    continue
                hatch = "xx" if st == "inadmissible" else "//"
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch=hatch,
                                       edgecolor="tab:red", lw=0))
                ax.text(j, i, {"inadmissible": "alpha\ninadm.", "unstable": "unstable"}.get(
                    st, st), ha="center", va="center", fontsize=6, color="tab:red",
                    bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.0))
        ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v)
                                       for v in xs])
        ax.set_xlabel(xk)
        if yk:
            ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v)
                                           for v in ys])
            ax.set_ylabel(yk)
        else:
            ax.set_yticks([])
        if sel:
            ax.set_title(", ".join(f"{k} = {v}" for k, v in sel.items()), fontsize=9)
    for ax in axes[len(combos):]:
        ax.set_visible(False)
    label = {"margin": r"closed-loop margin $-\max\,\mathrm{Re}\,\lambda(A_{cl})$ [1/s]",
             "observer_decay_rate": r"observer decay rate $-\max\,\mathrm{Re}\,\lambda(A-LC)$ "
                                    "[1/s]"}.get(metric, metric)
    if im is not None and norm is not None:
        fig.colorbar(im, ax=axes[:len(combos)].tolist(), label=label, shrink=0.9)
    title = f"sweep of {res.spec.config.name}"
    if res.spec.verify_nc and metric == "margin":
        title += f", verified at n = {res.spec.verify_nc}"
    fig.suptitle(title, fontsize=10)
    return fig


# == simulate plots ==
# Figures of the paper's Section 4.3 from :class:`phsdesign.simulate.Simulation` results
# (duck-typed: t, r, ports, plant / model loops, approximation_error, scenario).

def _length_unit(*arrays):
    """(factor, unit) for displacements: mm below 0.1 m (the beam's tip moves by a few
    mm), m above (the string of configs/wave.yaml moves by about 1 m)."""
    top = max(float(np.abs(a).max()) for a in arrays)
    return (1.0, "m") if top >= 0.1 else (1e3, "mm")


def _thin(t, y, buckets: int = 1500):
    """Min and max of ``y`` in each of ``buckets`` time windows, in time order.

    A line through these points covers the same pixels as the full signal at the
    figure's resolution (a few thousand pixels), but draws 10x faster for 40001
    samples. Signals shorter than 4 * buckets are returned unchanged.
    """
    y = np.asarray(y)
    if len(y) < 4 * buckets:
        return t, y
    k = len(y) // buckets
    m = k * buckets
    Y = y[:m].reshape(buckets, k)
    T = t[:m].reshape(buckets, k)
    i_min, i_max = Y.argmin(axis=1), Y.argmax(axis=1)
    first = np.minimum(i_min, i_max)
    second = np.maximum(i_min, i_max)
    rows = np.arange(buckets)
    tt = np.column_stack([T[rows, first], T[rows, second]]).ravel()
    yy = np.column_stack([Y[rows, first], Y[rows, second]]).ravel()
    return np.r_[tt, t[m:]], np.r_[yy, y[m:]]


def _as_list(sims):
    return list(sims) if isinstance(sims, (list, tuple)) else [sims]


def _unit(port):
    return "N m" if port == "torque" else "N"


def _mark_steps(ax, sim, label: bool = True):
    """Dotted vertical lines at the reference switches, labelled with r."""
    sc = sim.scenario
    for k, port, value in sc.reference:
        if 0 < k < sc.n_steps:
            t = k * sc.dt
            ax.axvline(t, color="0.5", ls=":", lw=1.0, zorder=1)
            if not label:
                continue
            ax.annotate(f"r: {port} {value:g} {_unit(port)}", (t, 1.0),
                        xycoords=("data", "axes fraction"),
                        xytext=(3, -3), textcoords="offset points", va="top", fontsize=7,
                        color="0.35")


def _design_label(sim, i, many):
    return f"design {i + 1}: {sim.name}" if many else sim.name


def tip_displacement(sims) -> Figure:
    """Paper figure DifferentDesign: w_i(b, t) on the refined plant, one line per design.

    Thin dashed lines: the same controller on its design model (w^P); dotted: the
    closed loop's steady state for the final reference.
    """
    sims = _as_list(sims)
    many = len(sims) > 1
    scale, unit = _length_unit(*(s.plant.w_tip[0] for s in sims))
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for i, s in enumerate(sims):
        col = f"C{i}"
        lab = f"$w_{{{i + 1}}}(b,t)$" if many else "$w(b,t)$"
        ax.plot(*_thin(s.t, scale * s.plant.w_tip[0]), color=col, lw=1.0,
                label=f"{lab} {_design_label(s, i, many)} on $P_o$ (n = {s.plant.plant_n})")
        ax.plot(*_thin(s.t, scale * s.model.w_tip[0]), color=col, lw=0.8, ls="--", alpha=0.7,
                label=f"on its design model $P$ (n = {s.model.plant_n})")
        ax.axhline(scale * s.plant.w_tip_steady, color=col, lw=0.6, ls=":")
    _mark_steps(ax, sims[0])
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"tip displacement w(b, t) [{unit}]")
    ax.set_xlim(sims[0].t[0], sims[0].t[-1])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left")
    ax.set_title("End-tip displacement (figure DifferentDesign)", fontsize=10)
    return fig


def _envelope(t, y, windows: int = 400):
    """(window centres, max |y| per window): the envelope of an oscillating signal,
    readable on a log scale where |y| itself dips to zero twice per period."""
    k = max(1, len(y) // windows)
    m = (len(y) // k) * k
    a = np.abs(y[:m]).reshape(-1, k).max(axis=1)
    return t[:m].reshape(-1, k).mean(axis=1), a


def observer_error(sims) -> Figure:
    """Paper figure ObserverDesign: w_i(b, t) - w_hat_i(b, t) on the refined plant.

    Top: linear scale. Bottom: its envelope (max |error| over short windows) on a log
    scale, on the refined plant (solid) and on the design model (dashed), where the
    error obeys the autonomous A - L C dynamics (paper eq. (AugmentedSys3)).
    """
    sims = _as_list(sims)
    many = len(sims) > 1
    scale, unit = _length_unit(*(s.plant.observer_error[0] for s in sims))
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    ax, axl = fig.subplots(2, 1, sharex=True)
    for i, s in enumerate(sims):
        e = s.plant.observer_error[0]
        lab = (f"$\\tilde w_{{{i + 1}}}(b,t)$ " if many else r"$\tilde w(b,t)$ ") \
            + _design_label(s, i, many)
        ax.plot(*_thin(s.t, scale * e), color=f"C{i}", lw=0.9, label=lab)
        axl.semilogy(*_envelope(s.t, scale * e), color=f"C{i}", lw=1.0,
                     label=f"{s.name} on $P_o$ (n = {s.plant.plant_n})")
        te, em = _envelope(s.t, scale * s.model.observer_error[0])
        axl.semilogy(te, em + 1e-300, color=f"C{i}", lw=1.0, ls="--",
                     label=f"{s.name} on $P$ (n = {s.model.plant_n})")
    for a in (ax, axl):
        _mark_steps(a, sims[0])
        a.grid(True, alpha=0.3)
    ax.set_ylabel(rf"$w - \hat w$ at $\zeta = b$ [{unit}]")
    axl.set_ylabel(rf"envelope of $|w - \hat w|$ [{unit}]")
    top = max(np.abs(s.plant.observer_error[0]).max() for s in sims) * scale
    axl.set_ylim(top * 1e-10, top * 30)
    axl.set_xlabel("t [s]")
    axl.set_xlim(sims[0].t[0], sims[0].t[-1])
    ax.legend(fontsize=7, loc="upper right")
    axl.legend(fontsize=7, ncol=2, loc="lower left")
    ax.set_title("Observer error of the end-tip displacement (figure ObserverDesign)",
                 fontsize=10)
    return fig


def approximation_error(sims) -> Figure:
    """Paper figure RealVsDiscretized: e_i(b, t) = w_i^Po(b, t) - w_i^P(b, t)."""
    sims = _as_list(sims)
    many = len(sims) > 1
    scale, unit = _length_unit(*(s.approximation_error[0] for s in sims))
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for i, s in enumerate(sims):
        lab = (f"$e_{{{i + 1}}}(b,t)$ " if many else "$e(b,t)$ ") + _design_label(s, i, many)
        ax.plot(*_thin(s.t, scale * s.approximation_error[0]), color=f"C{i}", lw=0.8, label=lab)
    _mark_steps(ax, sims[0])
    s0 = sims[0]
    ax.set_xlabel("t [s]")
    ax.set_ylabel(rf"$w^{{P_o}}(b,t) - w^{{P}}(b,t)$ [{unit}]")
    ax.set_xlim(s0.t[0], s0.t[-1])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Approximation error: refined plant $P_o$ (n = {s0.plant.plant_n}) vs "
                 f"design model $P$ (n = {s0.model.plant_n})", fontsize=10)
    return fig


def _ic_labels(sim):
    return [f"tip force {f:g} N" + (f", torque {tq:g} N m" if tq else "")
            for f, tq in sim.scenario.initial]


def error_norm(sim) -> Figure:
    """Paper figure ErrorNorm: ||x(t) - x_hat(t)||_2 on the design model, one curve per
    initial condition (``simulate.initial`` and ``extra_initial``)."""
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    en = sim.model.error_norm
    for j, lab in enumerate(_ic_labels(sim)):
        ax.semilogy(*_thin(sim.t, en[j] + 1e-300), color=f"C{j}", lw=0.9, label=f"$x(0)$: {lab}")
    _mark_steps(ax, sim)
    ax.set_ylim(bottom=max(en.max() * 1e-14, 1e-300))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\|x(t) - \hat x(t)\|_2$")
    ax.set_xlim(sim.t[0], sim.t[-1])
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title=r"$\hat x(0) = 0$", title_fontsize=8)
    ax.set_title(f"{sim.name}: observer error on the design model (n = {sim.model.plant_n}), "
                 "figure ErrorNorm", fontsize=10)
    return fig


def energies(sim) -> Figure:
    """Paper figure EstimatedEnergies: plant energy 1/2 x^T Q x (solid) and observer
    energy 1/2 x_hat^T Q x_hat (dashed, Q of the design model), one colour per initial
    condition; left the controller on the refined plant P_o, right on the design model P.
    """
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(9.6, 4.0), layout="constrained")
    axs = fig.subplots(1, 2, sharey=True)
    labels = _ic_labels(sim)
    for ax, lr, what in ((axs[0], sim.plant, "$P_o$"), (axs[1], sim.model, "$P$")):
        for j in range(len(labels)):
            ax.semilogy(*_thin(sim.t, lr.energy[j]), color=f"C{j}", lw=0.9)
            ax.semilogy(*_thin(sim.t, lr.energy_hat[j] + 1e-300), color=f"C{j}", lw=0.9, ls="--")
        _mark_steps(ax, sim)
        ax.set_xlabel("t [s]")
        ax.set_xlim(sim.t[0], sim.t[-1])
        ax.grid(True, which="major", alpha=0.3)
        ax.set_title(f"controller on {what} (n = {lr.plant_n})", fontsize=10)
    top = max(sim.plant.energy.max(), sim.model.energy.max())
    axs[0].set_ylim(top * 1e-8, top * 30)
    axs[0].set_ylabel("energy [J]")
    handles = [Line2D([], [], color="k", lw=0.9, label=r"plant $\frac{1}{2}x^TQx$"),
               Line2D([], [], color="k", lw=0.9, ls="--",
                      label=r"observer $\frac{1}{2}\hat x^TQ\hat x$")]
    handles += [Line2D([], [], color=f"C{j}", lw=2, label=f"$x(0)$: {lab}")
                for j, lab in enumerate(labels)]
    axs[0].legend(handles=handles, fontsize=7, loc="upper left")
    fig.suptitle(f"{sim.name}: plant and observer energies (figure EstimatedEnergies)",
                 fontsize=10)
    return fig


def deformation(sim, max_times: int = 400) -> Figure:
    """Paper figure Deformation: the displacement w(zeta, t) of the refined plant.

    Top: the surface over (t, zeta), as in the paper; bottom: the same field as a colour
    map, where the oscillations in time stay visible. Time is thinned to ``max_times``
    samples for drawing (several per period of the lowest mode at the default dt).
    """
    t, z, W = sim.t, sim.plant.zeta, sim.plant.w_field
    step = max(1, int(np.ceil(len(t) / max_times)))
    tt, WW = t[::step], W[::step]
    if tt[-1] != t[-1]:
        tt, WW = np.r_[tt, t[-1]], np.vstack([WW, W[-1:]])
    scale, unit = _length_unit(W)
    zs = max(1, len(z) // 26)  # the field is smooth in space: fewer facets draw faster
    T, Z = np.meshgrid(tt, z[::zs], indexing="ij")
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(7.0, 8.0), layout="constrained")
    gs = fig.add_gridspec(2, 1, height_ratios=[1.5, 1.0])
    ax = fig.add_subplot(gs[0], projection="3d")
    ax.plot_surface(T, Z, scale * WW[:, ::zs], cmap="viridis", rstride=1, cstride=1, linewidth=0,
                    antialiased=False)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\zeta$ [m]")
    ax.set_zlabel(f"w [{unit}]")
    ax.view_init(elev=28, azim=-58)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    sc = sim.scenario
    steps = ", ".join(f"{p} {v:g} {_unit(p)} at t = {k * sc.dt:g} s"
                      for k, p, v in sc.reference)
    ax.set_title(f"{sim.name}: displacement w($\\zeta$, t) on $P_o$ "
                 f"(n = {sim.plant.plant_n})" + (f"\nreference: {steps}" if steps else ""),
                 fontsize=10)
    ax2 = fig.add_subplot(gs[1])
    lim = scale * np.abs(WW).max()
    mesh = ax2.pcolormesh(tt, z, scale * WW.T, cmap="RdBu_r", vmin=-lim, vmax=lim,
                          shading="nearest", rasterized=True)
    fig.colorbar(mesh, ax=ax2, label=f"w [{unit}]")
    _mark_steps(ax2, sim, label=False)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel(r"$\zeta$ [m]")
    return fig


# == verify plots ==
def _decade_below(x, floor=1e-300):
    x = max(abs(float(x)), floor)
    return 10.0 ** np.floor(np.log10(x))


def _symlog_ticks(ax, lo, hi, linthresh, max_ticks: int = 9, axis: str = "x"):
    """At most ``max_ticks`` decade ticks on a symlog axis spanning many decades."""
    kmin = int(np.floor(np.log10(linthresh)))
    neg = int(np.ceil(np.log10(-lo))) if lo < -linthresh else kmin
    pos = int(np.ceil(np.log10(hi))) if hi > linthresh else kmin
    span = max(neg, pos) - kmin + 1
    step = max(1, int(np.ceil(2 * span / max_ticks)))
    ks = list(range(kmin, max(neg, pos) + 1, step))
    ticks = [-(10.0 ** k) for k in ks if k <= neg and -(10.0 ** k) >= lo] + [0.0] + \
        [10.0 ** k for k in ks if k <= pos and 10.0 ** k <= hi]
    (ax.set_xticks if axis == "x" else ax.set_yticks)(sorted(ticks))
    _plain_labels(ax.xaxis if axis == "x" else ax.yaxis)


def _plain_labels(axis):
    """Plain-text decade labels ("-1e-5"): laying out the mathtext of the default
    symlog labels costs about 10 ms per distinct label, a third of a `verify` run."""
    from matplotlib.ticker import FuncFormatter

    def fmt(v, _):
        if v == 0:
            return "0"
        m, e = f"{v:.0e}".split("e")
        return f"{m}e{int(e)}"

    axis.set_major_formatter(FuncFormatter(fmt))


def _zoom_axes(ax, res, loop, n_show: int = 24):
    """Zoom near the imaginary axis: the ``n_show`` rightmost closed-loop eigenvalues
    (upper half-plane), the plant's on the axis, the noise band and the margin."""
    s = loop.spectrum
    ev = s.eig[s.eig.imag >= 0]
    order = np.argsort(-ev.real)
    ev = ev[order[:n_show]]
    plant = res.eig_plant[res.eig_plant.imag >= 0]
    ymax = ev.imag.max() * 1.05 if ev.size else 1.0
    plant = plant[plant.imag <= ymax]
    eigenvalue_axes(ax, {"A_h": plant, "A_cl": ev}, title=None,
                    labels={"A_cl": rf"$\lambda(A_{{cl}})$, {ev.size} rightmost"})
    noise = max(loop.noise_floor, 1e-300)
    a = loop.max_real
    lo = min(ev.real.min() * 1.6, -10 * noise) if ev.size else -10 * noise
    hi = max(a * 1.6 if a > 0 else 0.0, 10 * noise)
    lt = _decade_below(noise)
    ax.set_xscale("symlog", linthresh=lt)
    ax.set_xlim(lo, hi)
    _symlog_ticks(ax, lo, hi, lt)
    ax.set_yscale("linear")
    ax.set_ylim(0, ymax)
    ax.axvspan(-noise, noise, color="0.6", alpha=0.35, lw=0, zorder=0,
               label=f"noise floor $\\pm${noise:.1e}")
    ax.axvspan(max(noise, 0.0), hi, color="tab:red", alpha=0.06, lw=0, zorder=0)
    j = int(np.argmax(s.eig.real))
    ax.scatter([s.eig[j].real], [abs(s.eig[j].imag)], s=140, facecolors="none",
               edgecolors="k", lw=1.2, zorder=4, label=f"max Re $\\lambda$ = {a:.3g}")
    ax.set_ylabel(r"Im $\lambda$ [rad/s]")
    ax.set_xlabel(r"Re $\lambda$ [1/s]  (symlog, linear within the noise floor)")
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    ax.set_title(f"zoom near the imaginary axis: {loop.verdict}", fontsize=9)


def verify_eigenvalues(res) -> Figure:
    """Paper figures EigenvaluesAllAREDesign1/2 (b) and ClosedLoopEigenvalues2 (b):
    lambda(A_h) of the refined plant and lambda(A_cl) of the closed loop (top), and a
    zoom on the region near the imaginary axis where the margin is visible (bottom).
    With a baseline, its loop is shown beside the SPR design."""
    loops = [res.spr] + ([res.baseline] if res.baseline is not None else [])
    ncol = len(loops)
    fig = Figure(figsize=(6.4 * ncol, 9.0), layout="constrained")
    axs = fig.subplots(2, ncol, squeeze=False)
    for c, loop in enumerate(loops):
        s = loop.spectrum
        band = "" if s.band is None else (f", band Im $\\lambda$ $\\leq$ {s.band[1]:.3g} "
                                          "rad/s")
        eigenvalue_axes(axs[0, c], {"A_h": res.eig_plant, "A_cl": s.eig}, title=(
            f"{res.name}: {loop.label}, controller n_c = {res.design_n_c} on plant "
            f"n = {res.n_c}\nmax Re $\\lambda(A_{{cl}})$ = {loop.max_real:.3g} "
            f"(noise floor {loop.noise_floor:.1e}){band}"))
        _plain_labels(axs[0, c].xaxis)
        _plain_labels(axs[0, c].yaxis)
        _zoom_axes(axs[1, c], res, loop)
    return fig


def abscissa_sweep(results) -> Figure:
    """Spectral abscissa max Re lambda(A_cl) against the refined size n, for the SPR
    design and (when verified) the baseline, with the SPR loop's noise floor."""
    n = np.array([r.n_c for r in results])
    spr = np.array([r.spr.max_real for r in results])
    nf = np.array([r.spr.noise_floor for r in results])
    fig = Figure(figsize=(8.4, 4.8), layout="constrained")
    ax = fig.add_subplot()
    vals = [spr, nf]
    ax.fill_between(n, -nf, nf, color="0.6", alpha=0.4, lw=0, label="SPR noise floor")
    ax.plot(n, spr, "x-", color="tab:green", ms=5, lw=1, label="SPR-PH (Prop:Main)")
    if results[0].baseline is not None:
        bl = np.array([r.baseline.max_real for r in results])
        bnf = np.array([r.baseline.noise_floor for r in results])
        vals += [bl, bnf]
        ax.plot(n, bl, "+-", color="tab:red", ms=6, lw=1, label="LQG baseline")
        bad = np.array([r.baseline.verdict == "unstable" for r in results])
        if bad.any():
            ax.scatter(n[bad], bl[bad], s=36, facecolors="none", edgecolors="tab:red",
                       zorder=4, label="baseline unstable")
    allv = np.concatenate(vals)
    mag = np.abs(allv[allv != 0])
    lt = _decade_below(mag.min() if mag.size else 1e-12)
    ax.set_yscale("symlog", linthresh=lt)
    lo, hi = min(allv.min(), -lt) * 2, max(allv.max(), lt) * 2
    ax.set_ylim(lo, hi)
    _symlog_ticks(ax, lo, hi, lt, max_ticks=14, axis="y")
    ax.axhline(0.0, color="k", lw=0.8)
    d = results[0].design_n_c
    ax.axvline(d, color="0.3", ls=":", lw=1, label=f"design size n_c = {d}")
    ax.set_xlabel("refined plant size n")
    ax.set_ylabel(r"max Re $\lambda(A_{cl})$ [1/s]  (symlog)")
    ax.grid(True, which="major", alpha=0.3)
    ax.set_title(f"{results[0].name}: spectral abscissa on refined plants "
                 f"(controller n_c = {d})", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    return fig


# == paper plots ==
def eigenvalue_panels(panels, suptitle: str | None = None) -> Figure:
    """Several eigenvalue plots side by side, two per row: the paper's (a)/(b) figures.

    ``panels``: list of (title, {style key: eigenvalues}) (style keys of STYLES).
    """
    ncol = 2 if len(panels) > 1 else 1
    nrow = int(np.ceil(len(panels) / ncol))
    fig = Figure(figsize=(6.4 * ncol, 4.9 * nrow), layout="constrained")
    axs = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, (title, sets) in zip(axs, panels, strict=False):  # spare axes hidden below
        eigenvalue_axes(ax, sets, title=title)
    for ax in axs[len(panels):]:
        ax.set_visible(False)
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    return fig
