"""Figures of ``phsdesign verify``."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import _decade_below, _plain_labels, _symlog_ticks, eigenvalue_axes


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
                    labels={"A_cl": f"\u03bb(A_cl), {ev.size} rightmost"})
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
               label=f"noise floor \u00b1{noise:.1e}")
    ax.axvspan(max(noise, 0.0), hi, color="tab:red", alpha=0.06, lw=0, zorder=0)
    j = int(np.argmax(s.eig.real))
    ax.scatter([s.eig[j].real], [abs(s.eig[j].imag)], s=140, facecolors="none",
               edgecolors="k", lw=1.2, zorder=4, label=f"max Re \u03bb = {a:.3g}")
    ax.set_ylabel("Im \u03bb [rad/s]")
    ax.set_xlabel("Re \u03bb [1/s]  (symlog, linear within the noise floor)")
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    ax.set_title(f"zoom near the imaginary axis: {loop.verdict}", fontsize=9)


def verify_eigenvalues(res) -> Figure:
    """Paper figures EigenvaluesAllAREDesign1/2 (b) and ClosedLoopEigenvalues2 (b):
    lambda(A_h) of the refined plant and lambda(A_cl) of the closed loop (top), and a
    zoom on the region near the imaginary axis where the margin is visible (bottom).
    With a baseline, its loop is shown beside the SPR design."""
    loops = [res.loop] + ([res.baseline] if res.baseline is not None else [])
    ncol = len(loops)
    # fixed margins, no layout engine: constrained layout measures every tick label
    # once more and costs half of the command's drawing time
    fig = Figure(figsize=(6.4 * ncol, 9.0))
    fig.subplots_adjust(left=0.13 / ncol, right=1 - 0.06 / ncol, bottom=0.06, top=0.93,
                        hspace=0.28, wspace=0.3)
    axs = fig.subplots(2, ncol, squeeze=False)
    for c, loop in enumerate(loops):
        s = loop.spectrum
        if s.discrete:
            _discrete_axes(axs[0, c], axs[1, c], res, loop)
            continue
        band = "" if s.band is None else (f", band Im \u03bb \u2264 {s.band[1]:.3g} "
                                          "rad/s")
        eigenvalue_axes(axs[0, c], {"A_h": res.eig_plant, "A_cl": s.eig}, title=(
            f"{res.name}: {loop.label}, controller order {res.controller_order} on plant "
            f"n = {res.n_c}\nmax Re \u03bb(A_cl) = {loop.max_real:.3g} "
            f"(noise floor {loop.noise_floor:.1e}){band}"))
        _plain_labels(axs[0, c].xaxis)
        _plain_labels(axs[0, c].yaxis)
        _zoom_axes(axs[1, c], res, loop)
    return fig


def abscissa_sweep(results) -> Figure:
    """Spectral abscissa max Re lambda(A_cl) against the refined size n, for the SPR
    design and (when verified) the baseline, with the SPR loop's noise floor. For a
    discrete controller: the spectral radius minus 1."""
    n = np.array([r.n_c for r in results])
    discrete = results[0].loop.discrete
    spr = np.array([r.loop.spectral_radius - 1.0 if discrete else r.loop.max_real
                    for r in results])
    nf = np.array([r.loop.noise_floor for r in results])
    fig = Figure(figsize=(8.4, 4.8), layout="constrained")
    ax = fig.add_subplot()
    vals = [spr, nf]
    label = results[0].loop.label
    ax.fill_between(n, -nf, nf, color="0.6", alpha=0.4, lw=0, label="noise floor")
    ax.plot(n, spr, "x-", color="tab:green", ms=5, lw=1, label=label)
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
    if d is not None:
        ax.axvline(d, color="0.3", ls=":", lw=1, label=f"design size n_c = {d}")
    ax.set_xlabel("refined plant size n")
    ax.set_ylabel("spectral radius \u2212 1  (symlog)" if discrete else
                  "max Re \u03bb(A_cl) [1/s]  (symlog)")
    ax.grid(True, which="major", alpha=0.3)
    ax.set_title(f"{results[0].name}: spectral abscissa on refined plants "
                 f"(controller order {results[0].controller_order})", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    return fig


def _discrete_axes(ax, ax2, res, loop):
    """A sampled-data loop: its eigenvalues z in the unit disc (top) and, against the
    frequency angle(z) / dt, the distance |z| - 1 to the unit circle (bottom)."""
    s = loop.spectrum
    dt = res.controller["dt"]
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="k", lw=0.8)
    ax.scatter(s.eig.real, s.eig.imag, marker="x", color="tab:green", s=20, lw=1,
               label="\u03bb(\u03a6_cl)")
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(f"{res.name}: {loop.label}, dt = {dt:g} s, on plant n = {res.n_c}\n"
                 f"spectral radius {loop.spectral_radius:.6f} (noise floor "
                 f"{loop.noise_floor:.1e}): {loop.verdict}", fontsize=10)
    ax.legend(loc="lower left", fontsize=8)
    up = s.eig.imag >= 0
    d = np.abs(s.eig[up]) - 1.0
    f = np.angle(s.eig[up]) / dt
    noise = max(loop.noise_floor, 1e-300)
    lt = _decade_below(noise)
    ax2.scatter(f, d, marker="x", color="tab:green", s=20, lw=1)
    ax2.axhspan(-noise, noise, color="0.6", alpha=0.35, lw=0,
                label=f"noise floor \u00b1{noise:.1e}")
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.axvline(np.pi / dt, color="tab:red", ls=":", lw=1, label="Nyquist frequency")
    ax2.set_yscale("symlog", linthresh=lt)
    lo, hi = min(float(d.min()), -10 * noise), max(float(d.max()), 10 * noise)
    _symlog_ticks(ax2, lo * 1.2, hi * 1.2, lt, axis="y")
    ax2.set_ylim(lo * 1.2, hi * 1.2)
    ax2.set_xlabel("angle(z) / dt [rad/s]")
    ax2.set_ylabel("|z| - 1  (symlog)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="lower left", fontsize=7)
