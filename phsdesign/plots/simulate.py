"""Figures of ``phsdesign simulate``: the paper's Section 4.3."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import _length_unit, _thin, fixed_margins, log_labels

_SUB = str.maketrans("0123456789", "\u2080\u2081\u2082\u2083\u2084\u2085\u2086\u2087\u2088\u2089")


def _sub(i) -> str:
    """Subscript digits (plain text: no mathtext, whose parser costs about 1 s)."""
    return str(i).translate(_SUB)

# Figures of the paper's Section 4.3 from :class:`phsdesign.analysis.simulate.Simulation` results
# (duck-typed: t, r, ports, plant / model loops, approximation_error, scenario).

def _as_list(sims):
    return list(sims) if isinstance(sims, (list, tuple)) else [sims]


#: Units of the named port variables (the general class has none).
UNITS = {"force": "N", "torque": "N m", "velocity": "m/s", "angular_velocity": "rad/s"}


def _unit(port):
    """Unit of a port variable ("left.force": of "force"); "" when unknown."""
    return UNITS.get(str(port).rsplit(".", 1)[-1], "")


def _with_unit(value, port) -> str:
    u = _unit(port)
    return f"{value:g} {u}" if u else f"{value:g}"


def _mark_steps(ax, sim, label: bool = True):
    """Dotted vertical lines at the reference switches, labelled with r (each label a
    line lower than the one before: close switches would write over each other)."""
    sc = sim.scenario
    shown = 0
    for k, port, value in sc.reference:
        if 0 < k < sc.n_steps:
            t = k * sc.dt
            ax.axvline(t, color="0.5", ls=":", lw=1.0, zorder=1)
            if not label:
                continue
            ax.annotate(f"r: {port} {_with_unit(value, port)}", (t, 1.0),
                        xycoords=("data", "axes fraction"),
                        xytext=(3, -3 - 9 * shown), textcoords="offset points", va="top",
                        fontsize=7, color="0.35")
            shown += 1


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
    fig = Figure(figsize=(6.4, 4.0))
    fixed_margins(fig)
    ax = fig.add_subplot()
    for i, s in enumerate(sims):
        col = f"C{i}"
        lab = f"w{_sub(i + 1)}(b,t)" if many else "w(b,t)"
        ax.plot(*_thin(s.t, scale * s.plant.w_tip[0]), color=col, lw=1.0,
                label=f"{lab} {_design_label(s, i, many)} on P\u2092 (n = {s.plant.plant_n})")
        if s.model is not None:
            ax.plot(*_thin(s.t, scale * s.model.w_tip[0]), color=col, lw=0.8, ls="--",
                    alpha=0.7, label=f"on its design model P (n = {s.model.plant_n})")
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
    sims = [s for s in _as_list(sims) if s.plant.w_tip_hat is not None]
    many = len(sims) > 1
    scale, unit = _length_unit(*(s.plant.observer_error[0] for s in sims))
    fig = Figure(figsize=(6.4, 5.6))
    fixed_margins(fig, left=0.8, hgap=0.12, nrow=2)
    ax, axl = fig.subplots(2, 1, sharex=True)
    for i, s in enumerate(sims):
        e = s.plant.observer_error[0]
        lab = (f"w\u0303{_sub(i + 1)}(b,t) " if many else "w\u0303(b,t) ") \
            + _design_label(s, i, many)
        ax.plot(*_thin(s.t, scale * e), color=f"C{i}", lw=0.9, label=lab)
        axl.semilogy(*_envelope(s.t, scale * e), color=f"C{i}", lw=1.0,
                     label=f"{s.name} on P\u2092 (n = {s.plant.plant_n})")
        if s.model is not None:
            te, em = _envelope(s.t, scale * s.model.observer_error[0])
            axl.semilogy(te, em + 1e-300, color=f"C{i}", lw=1.0, ls="--",
                         label=f"{s.name} on P (n = {s.model.plant_n})")
    for a in (ax, axl):
        _mark_steps(a, sims[0])
        a.grid(True, alpha=0.3)
    ax.set_ylabel(f"w \u2212 \u0175 at \u03b6 = b [{unit}]")
    axl.set_ylabel(f"envelope of |w \u2212 \u0175| [{unit}]")
    top = max(np.abs(s.plant.observer_error[0]).max() for s in sims) * scale
    axl.set_ylim(top * 1e-10, top * 30)
    log_labels(axl.yaxis)
    axl.set_xlabel("t [s]")
    axl.set_xlim(sims[0].t[0], sims[0].t[-1])
    ax.legend(fontsize=7, loc="upper right")
    axl.legend(fontsize=7, ncol=2, loc="lower left")
    ax.set_title("Observer error of the end-tip displacement (figure ObserverDesign)",
                 fontsize=10)
    return fig


def approximation_error(sims) -> Figure:
    """Paper figure RealVsDiscretized: e_i(b, t) = w_i^Po(b, t) - w_i^P(b, t)."""
    sims = [s for s in _as_list(sims) if s.model is not None]
    many = len(sims) > 1
    scale, unit = _length_unit(*(s.approximation_error[0] for s in sims))
    fig = Figure(figsize=(6.4, 4.0))
    fixed_margins(fig)
    ax = fig.add_subplot()
    for i, s in enumerate(sims):
        lab = (f"e{_sub(i + 1)}(b,t) " if many else "e(b,t) ") + _design_label(s, i, many)
        ax.plot(*_thin(s.t, scale * s.approximation_error[0]), color=f"C{i}", lw=0.8, label=lab)
    _mark_steps(ax, sims[0])
    s0 = sims[0]
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"w(b,t) on P\u2092 \u2212 w(b,t) on P [{unit}]")
    ax.set_xlim(s0.t[0], s0.t[-1])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Approximation error: refined plant P\u2092 (n = {s0.plant.plant_n}) vs "
                 f"design model P (n = {s0.model.plant_n})", fontsize=10)
    return fig


def _ic_labels(sim):
    return [("rest" if not (f or tq) else f"tip force {f:g} N"
             + (f", torque {tq:g} N m" if tq else "")) for f, tq in sim.scenario.initial]


def error_norm(sim) -> Figure:
    """Paper figure ErrorNorm: ||x(t) - x_hat(t)||_2 on the design model, one curve per
    initial condition (``simulate.initial`` and ``extra_initial``)."""
    fig = Figure(figsize=(6.4, 4.0))
    fixed_margins(fig)
    ax = fig.add_subplot()
    en = sim.model.error_norm
    for j, lab in enumerate(_ic_labels(sim)):
        ax.semilogy(*_thin(sim.t, en[j] + 1e-300), color=f"C{j}", lw=0.9, label=f"x(0): {lab}")
    _mark_steps(ax, sim)
    ax.set_ylim(bottom=max(en.max() * 1e-14, 1e-300))
    log_labels(ax.yaxis)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("\u2016x(t) \u2212 x\u0302(t)\u2016\u2082")
    ax.set_xlim(sim.t[0], sim.t[-1])
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title="x\u0302(0) = 0", title_fontsize=8)
    ax.set_title(f"{sim.name}: observer error on the design model (n = {sim.model.plant_n}), "
                 "figure ErrorNorm", fontsize=10)
    return fig


def energies(sim) -> Figure:
    """Paper figure EstimatedEnergies: plant energy 1/2 x^T Q x (solid) and observer
    energy 1/2 x_hat^T Q x_hat (dashed, Q of the design model), one colour per initial
    condition; left the controller on the refined plant P_o, right on the design model P.
    """
    from matplotlib.lines import Line2D

    loops = [(sim.plant, "P\u2092")] + ([(sim.model, "P")] if sim.model is not None else [])
    fig = Figure(figsize=(4.8 * len(loops) + 0.0, 4.0))
    fixed_margins(fig, top=0.6, wgap=0.35, ncol=len(loops))
    axs = np.atleast_1d(fig.subplots(1, len(loops), sharey=True))
    labels = _ic_labels(sim)
    for ax, (lr, what) in zip(axs, loops, strict=True):
        for j in range(len(labels)):
            ax.semilogy(*_thin(sim.t, lr.energy[j]), color=f"C{j}", lw=0.9)
            if lr.energy_hat is not None:
                ax.semilogy(*_thin(sim.t, lr.energy_hat[j] + 1e-300), color=f"C{j}", lw=0.9,
                            ls="--")
        _mark_steps(ax, sim)
        ax.set_xlabel("t [s]")
        ax.set_xlim(sim.t[0], sim.t[-1])
        ax.grid(True, which="major", alpha=0.3)
        ax.set_title(f"controller on {what} (n = {lr.plant_n})", fontsize=10)
    top = max(lr.energy.max() for lr, _ in loops)
    if top > 0:
        axs[0].set_ylim(top * 1e-8, top * 30)
    else:  # at rest throughout (zero initial state, no reference step in the horizon)
        axs[0].set_ylim(1e-8, 30)
        for ax in axs:
            ax.text(0.5, 0.5, _REST, transform=ax.transAxes, ha="center", fontsize=8,
                    color="0.35")
    log_labels(*(a.yaxis for a in axs))
    axs[0].set_ylabel("energy [J]")
    handles = [Line2D([], [], color="k", lw=0.9, label="plant \u00bd x\u1d40Qx")]
    if sim.observer:
        handles.append(Line2D([], [], color="k", lw=0.9, ls="--",
                              label="observer \u00bd x\u0302\u1d40Qx\u0302"))
    handles += [Line2D([], [], color=f"C{j}", lw=2, label=f"x(0): {lab}")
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

    fig = Figure(figsize=(7.0, 8.0))
    gs = fig.add_gridspec(2, 1, height_ratios=[1.5, 1.0], left=0.1, right=0.97,
                          bottom=0.065, top=0.95, hspace=0.12)
    ax = fig.add_subplot(gs[0], projection="3d")
    ax.plot_surface(T, Z, scale * WW[:, ::zs], cmap="viridis", rstride=1, cstride=1, linewidth=0,
                    antialiased=False)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("\u03b6 [m]")
    ax.set_zlabel(f"w [{unit}]")
    ax.view_init(elev=28, azim=-58)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    sc = sim.scenario
    steps = ", ".join(f"{p} {_with_unit(v, p)} at t = {k * sc.dt:g} s"
                      for k, p, v in sc.reference)
    ax.set_title(f"{sim.name}: displacement w(\u03b6, t) on P\u2092 "
                 f"(n = {sim.plant.plant_n})" + (f"\nreference: {steps}" if steps else ""),
                 fontsize=10)
    ax2 = fig.add_subplot(gs[1])
    lim = scale * np.abs(WW).max()
    mesh = ax2.pcolormesh(tt, z, scale * WW.T, cmap="RdBu_r", vmin=-lim, vmax=lim,
                          shading="nearest", rasterized=True)
    fig.colorbar(mesh, ax=ax2, label=f"w [{unit}]")
    _mark_steps(ax2, sim, label=False)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("\u03b6 [m]")
    return fig


_REST = "at rest throughout (x(0) = 0, no reference step in the horizon)"


def _energy_unit(sim) -> str:
    """J for the named models (SI parameters), none for the general class."""
    return " [J]" if sim.displacement else ""


def port_signals(sim) -> Figure:
    """Port signals and the energy balance of any plant.

    Top rows, one column per port: the input u_i(t) and its collocated output y_i(t)
    on the refined plant P_o (solid) and on the design model P (dashed). Below: the
    plant energy H(t) = 1/2 x^T Q x, the supplied work int y^T u dt, the dissipated
    energy int x^T Q R Q x dt and H(0) + supplied - dissipated (dotted over H), and the
    residual of the energy balance |H(t) - H(0) - int y^T u + int x^T Q R Q x| on a
    log scale (round-off: each step's integrals are exact).
    """
    loops = [(sim.plant, "P\u2092", "-")] + (
        [(sim.model, "P", "--")] if sim.model is not None and sim.model.u is not None
        else [])
    p = sim.plant
    m = len(p.inputs)
    ncol = max(1, m)
    fig = Figure(figsize=(max(6.4, 4.0 * ncol), 9.6))
    gs = fig.add_gridspec(4, ncol, left=0.75 / max(6.4, 4.0 * ncol) * 1.3,
                          right=0.97, bottom=0.06, top=0.93, hspace=0.42, wspace=0.32,
                          height_ratios=[1.0, 1.0, 1.25, 0.9])
    t = sim.t
    ax0 = None
    for i in range(m):
        for row, (key, names) in enumerate((("u", p.inputs), ("y", p.outputs))):
            ax = fig.add_subplot(gs[row, i], sharex=ax0)
            ax0 = ax0 or ax
            for lr, what, ls in loops:
                sig = getattr(lr, key)[:, i]
                col = ("C0" if row == 0 else "C1") if ls == "-" else "k"
                ax.plot(*_thin(t, sig), color=col, ls=ls, lw=0.9 if ls == "-" else 0.7,
                        alpha=1.0 if ls == "-" else 0.6,
                        label=f"on {what} (n = {lr.plant_n})")
            _mark_steps(ax, sim, label=False)
            unit = _unit(names[i])
            sym = "u" if row == 0 else "y"
            ax.set_ylabel(f"{sym}{_sub(i + 1)}: {names[i]}" + (f" [{unit}]" if unit else ""),
                          fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=7)
            if row == 0:
                ax.set_title(f"port {names[i]} \u2192 output {p.outputs[i]}", fontsize=9)
                ax.tick_params(labelbottom=False)
            if i == 0 and row == 0 and len(loops) > 1:
                ax.legend(fontsize=7, loc="best")
    axe = fig.add_subplot(gs[2, :], sharex=ax0)
    axr = fig.add_subplot(gs[3, :], sharex=ax0)
    eu = _energy_unit(sim)
    H = p.energy[0]
    axe.plot(*_thin(t, H), color="k", lw=1.1, label="H(t) = \u00bd x\u1d40Qx")
    if p.supplied is not None:
        axe.plot(*_thin(t, p.supplied), color="C2", lw=0.9,
                 label="supplied \u222b y\u1d40u dt")
        if np.any(p.dissipated):
            axe.plot(*_thin(t, p.dissipated), color="C3", lw=0.9,
                     label="dissipated \u222b x\u1d40QRQx dt")
        axe.plot(*_thin(t, H[0] + p.supplied - p.dissipated), color="C1", lw=1.4, ls=":",
                 label="H(0) + supplied \u2212 dissipated")
        for lr, what, ls in loops[1:]:
            axr.semilogy(*_thin(t, np.abs(lr.balance_residual) + 1e-300), color="C4",
                         lw=0.8, ls=ls, label=f"on {what} (n = {lr.plant_n})")
        res = np.abs(p.balance_residual)
        axr.semilogy(*_thin(t, res + 1e-300), color="C0", lw=0.9,
                     label=f"on P\u2092 (n = {p.plant_n})")
        scale = max(np.abs(H).max(), np.abs(p.supplied).max(), np.abs(p.dissipated).max())
        if scale > 0:
            axr.axhline(scale * np.finfo(float).eps, color="0.5", lw=0.8, ls="--",
                        label="\u03b5 \u00d7 max energy")
            top = max(res.max(), scale * np.finfo(float).eps)
            axr.set_ylim(scale * 1e-18, max(top * 100, scale * 1e-12))
        else:
            axr.set_ylim(1e-18, 1.0)
            axe.text(0.5, 0.5, _REST, transform=axe.transAxes, ha="center", fontsize=8,
                     color="0.35")
        log_labels(axr.yaxis)
        axr.legend(fontsize=7, loc="upper left", ncol=3)
        axr.set_title("energy balance residual |H(t) \u2212 H(0) \u2212 \u222by\u1d40u dt"
                      " + \u222bx\u1d40QRQx dt|", fontsize=9)
    axr.set_ylabel(f"residual{eu}", fontsize=8)
    axe.set_ylabel(f"energy{eu}", fontsize=8)
    axe.legend(fontsize=7, loc="best")
    for a in (axe, axr):
        _mark_steps(a, sim, label=a is axe)
        a.grid(True, alpha=0.3)
        a.tick_params(labelsize=7)
    axr.set_xlabel("t [s]")
    axr.set_xlim(t[0], t[-1])
    fig.suptitle(f"{sim.name}: port signals and energy of P\u2092 "
                 f"({', '.join(p.inputs)}; n = {p.plant_n})", fontsize=10)
    return fig
