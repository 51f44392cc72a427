"""Figures of ``phsdesign design``."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import eigenvalue_axes


def design_eigenvalues(d) -> Figure:
    """Paper figures (a): lambda(A), lambda(A - BK), lambda(A - LC) of a Design."""
    P = d.plant
    A, B, C = P.A, P.B, P.C
    sets = dict(getattr(d, "eigenvalues", None) or {})  # those the design computed
    if set(sets) != {"A", "A_BK", "A_LC"}:
        sets = {"A": np.linalg.eigvals(A), "A_BK": np.linalg.eigvals(A - B @ d.K),
                "A_LC": np.linalg.eigvals(A - d.L @ C)}
    # fixed margins (room for the two-line title and the tick labels): the constrained
    # layout engine would draw the figure once more to measure it, a third of the cost
    fig = Figure(figsize=(6.4, 4.8))
    fig.subplots_adjust(left=0.12, right=0.975, bottom=0.105, top=0.895)
    ax = fig.add_subplot()
    sa = d.diagnostics["spectral_abscissa"]
    eigenvalue_axes(ax, sets, title=(
        f"{d.config['name']}: n_c = {P.n}, R_c = {d.alpha:g} I\n"
        f"max Re: A-BK {sa['A_BK']:.3g}, A-LC {sa['A_LC']:.3g}"))
    return fig
