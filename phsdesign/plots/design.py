"""Figures of ``phsdesign design``.

:func:`design_panel` needs numpy only: the figure worker's parent
(:mod:`phsdesign.plots.worker`) computes the panel without importing matplotlib, and
its child draws it with :func:`design_figure`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def design_panel(d) -> tuple[str, dict]:
    """(title, {style key: eigenvalues}) of :func:`design_eigenvalues` for a Design."""
    P = d.plant
    sets = dict(getattr(d, "eigenvalues", None) or {})  # those the design computed
    if set(sets) != {"A", "A_BK", "A_LC"}:
        A, B, C = P.A, P.B, P.C
        sets = {"A": np.linalg.eigvals(A), "A_BK": np.linalg.eigvals(A - B @ d.K),
                "A_LC": np.linalg.eigvals(A - d.L @ C)}
    return loop_panel(d.config, P, d.alpha, sets, d.diagnostics["spectral_abscissa"])


def loop_panel(cfg, P, alpha, sets, abscissae) -> tuple[str, dict]:
    """:func:`design_panel` from the parts the pipeline hands its ``on_loop`` hook
    (:func:`phsdesign.synthesis.pipeline.design`)."""
    title = (f"{cfg['name']}: n_c = {P.n}, R_c = {alpha:g} I\n"
             f"max Re: A-BK {abscissae['A_BK']:.3g}, A-LC {abscissae['A_LC']:.3g}")
    return title, dict(sets)


def design_figure(title: str, sets: dict) -> Figure:
    """The figure of :func:`design_eigenvalues` from its panel."""
    from matplotlib.figure import Figure

    from .common import eigenvalue_axes

    # fixed margins (room for the two-line title and the tick labels): the constrained
    # layout engine would draw the figure once more to measure it, a third of the cost
    fig = Figure(figsize=(6.4, 4.8))
    fig.subplots_adjust(left=0.12, right=0.975, bottom=0.105, top=0.895)
    ax = eigenvalue_axes(fig.add_subplot(), sets)
    # at its default place, given: found by matplotlib, every draw would measure the
    # tick labels for any that reach above the axes (there are none)
    ax.set_title(title, fontsize=10, y=1.0)
    return fig


def design_eigenvalues(d) -> Figure:
    """Paper figures (a): lambda(A), lambda(A - BK), lambda(A - LC) of a Design."""
    return design_figure(*design_panel(d))
