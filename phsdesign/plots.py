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

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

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
