"""Figure of the model family: which discretization covers which band (README)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

COLORS = {"staggered": "tab:red", "spectral": "tab:blue"}


def _color(method: str, k: int):
    return COLORS.get(method, ("tab:green", "tab:orange", "tab:purple", "tab:brown")[k % 4])


def fidelity_figure(rows, n_c: int = 80) -> Figure:
    """(a) |G_model - G_PDE| / |G_PDE| against frequency at ``n_c`` for every method;
    (b) the frequency up to which each model is within 1e-6 (filled) and 1 % (open)
    of the PDE against n_c. ``rows``: :class:`phsdesign.analysis.fidelity.FidelityRow`."""
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax, bx = fig.subplots(1, 2)
    methods = list(dict.fromkeys(r.method for r in rows))
    for k, m in enumerate(methods):
        col = _color(m, k)
        at = [r for r in rows if r.method == m and r.n_c == n_c]
        for r in at:
            ax.loglog(r.omega, np.maximum(r.error, 1e-16), color=col, lw=1.4, label=m)
        mine = sorted((r for r in rows if r.method == m), key=lambda r: r.n_c)
        ns = np.array([r.n_c for r in mine])
        for attr, style in (("valid_1e6", dict(marker="o")),
                            ("valid_1pct", dict(marker="o", mfc="none", ls="--"))):
            v = np.array([np.nan if getattr(r, attr) is None else getattr(r, attr)
                          for r in mine])
            bx.loglog(ns, v, color=col, lw=1.2, ms=6, **style,
                      label=f"{m}, within {'1e-6' if attr == 'valid_1e6' else '1 %'}")
    for tol, txt in ((1e-2, "1 %"), (1e-6, "1e-6")):
        ax.axhline(tol, color="0.4", lw=0.8, ls=":")
        ax.text(rows[0].omega[0] * 1.1, tol * 1.4, txt, fontsize=8, color="0.3")
    ax.set_xlabel(r"$\omega$ [rad/s]  (s = $\omega$ (j + 0.05))")
    ax.set_ylabel(r"$|G_{model} - G_{PDE}|_2 / |G_{PDE}|_2$")
    ax.set_title(f"(a) design models with n_c = {n_c} against the PDE", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    never = [m for m in methods
             if all(r.valid_1pct is None for r in rows if r.method == m)]
    if never:
        bx.text(0.98, 0.03, f"{', '.join(never)}: within 1 % nowhere, at every n_c",
                transform=bx.transAxes, ha="right", va="bottom", fontsize=8, color="0.25")
    sizes = sorted({r.n_c for r in rows})
    bx.set_xticks(sizes)
    bx.set_xticks([], minor=True)
    bx.set_xticklabels([str(n) for n in sizes])
    bx.set_xlabel("n_c (states of the design model)")
    bx.set_ylabel("valid up to [rad/s]  (missing: nowhere)")
    bx.set_title("(b) band of validity against the model size", fontsize=10)
    bx.grid(True, which="both", alpha=0.3)
    bx.legend(fontsize=7, loc="best", ncol=2)
    return fig
