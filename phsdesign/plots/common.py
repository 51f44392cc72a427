"""Shared plotting helpers: the Agg backend, eigenvalue scatter on symmetric-log axes,
decade ticks, thinned lines.

matplotlib is imported only in this package (:mod:`phsdesign.plots`), with the Agg
backend; figures are built without pyplot, so no global state and no display is
involved. Plot functions take result objects and return a
:class:`matplotlib.figure.Figure`; saving is :mod:`phsdesign.files`' job.

Eigenvalue plots use symmetric-log axes: for the beam the imaginary parts span
1e3..1e6 rad/s while the real parts are of order 1..1e3, and both must stay readable.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure

STYLES = {
    "A": dict(marker="o", facecolors="none", edgecolors="0.35", s=28, label="λ(A)"),
    "A_BK": dict(marker="x", color="tab:blue", s=26, label="λ(A \u2212 BK)"),
    "A_LC": dict(marker="+", color="tab:red", s=40, label="λ(A \u2212 LC)"),
    "A_h": dict(marker="o", facecolors="none", edgecolors="0.35", s=28,
                label="λ(Aₕ)"),
    "A_cl": dict(marker="x", color="tab:green", s=26, label="λ(A_cl)"),
}


def fixed_margins(fig, left=0.75, right=0.15, bottom=0.5, top=0.35, wgap=0.0,
                  hgap=0.0, nrow=1, ncol=1):
    """Margins and gaps in inches (room for tick labels, axis labels, titles), as
    ``subplots_adjust`` fractions of this figure. Cheaper than a layout engine, which
    draws the figure an extra time to measure every text (a third of a figure's cost)."""
    W, H = fig.get_size_inches()
    aw = (W - left - right - (ncol - 1) * wgap) / ncol
    ah = (H - bottom - top - (nrow - 1) * hgap) / nrow
    fig.subplots_adjust(left=left / W, right=1 - right / W, bottom=bottom / H,
                        top=1 - top / H, wspace=wgap / aw, hspace=hgap / ah)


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
    # plain-text labels throughout: the first mathtext label of a process costs about
    # 0.9 s (building its parser), more than the rest of a design's figure
    _plain_labels(ax.xaxis)
    _plain_labels(ax.yaxis)
    ax.set_xlabel("Re λ [1/s]  (symlog)")
    ax.set_ylabel("Im λ [rad/s]  (symlog)")
    if title:
        ax.set_title(title, fontsize=10)
    # lower left: the eigenvalues of these systems lie at Re < 0 in a band about the
    # real axis and at large |Im|; "best" would search the data for a place (slow)
    ax.legend(loc="center left", fontsize=8, framealpha=0.9)
    return ax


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
        return m if int(e) == 0 else f"{m}e{int(e)}"

    axis.set_major_formatter(FuncFormatter(fmt))


_SUP = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076"
                                    "\u2077\u2078\u2079")


def log_labels(*axes):
    """Decade labels of log axes as plain text, "10\u00b3" (Unicode superscripts): the
    default labels are mathtext, whose parser costs about 1 s the first time in a
    process. Non-decade ticks stay unlabelled, as by default."""
    from matplotlib.ticker import FuncFormatter

    def fmt(v, _):
        if v <= 0:
            return ""
        k = np.log10(v)
        if abs(k - round(k)) > 1e-9:
            return ""
        return "10" + str(round(k)).translate(_SUP)

    for axis in axes:
        axis.set_major_formatter(FuncFormatter(fmt))
        axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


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


def eigenvalue_panels(panels, suptitle: str | None = None) -> Figure:
    """Several eigenvalue plots side by side, two per row: the paper's (a)/(b) figures.

    ``panels``: list of (title, {style key: eigenvalues}) (style keys of STYLES).
    """
    ncol = 2 if len(panels) > 1 else 1
    nrow = int(np.ceil(len(panels) / ncol))
    fig = Figure(figsize=(6.4 * ncol, 4.9 * nrow))
    fixed_margins(fig, left=0.8, right=0.15, bottom=0.55, top=0.6 + (0.3 if suptitle else 0),
                  wgap=0.9, hgap=1.2, nrow=nrow, ncol=ncol)
    axs = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, (title, sets) in zip(axs, panels, strict=False):  # spare axes hidden below
        eigenvalue_axes(ax, sets, title=title)
    for ax in axs[len(panels):]:
        ax.set_visible(False)
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    return fig
