"""All plotting (matplotlib, Agg backend): one module per command's figures.

This package is the only place that imports matplotlib. Every function takes result
objects and returns a :class:`matplotlib.figure.Figure`; :mod:`phsdesign.files`
saves it.

The names below are imported on first use (``plots.design_eigenvalues`` imports
:mod:`.design` and matplotlib, not the figures of the other commands), and
:mod:`.worker` imports no matplotlib at all: the figure worker's parent uses it while
its child does the importing.
"""

from __future__ import annotations

import importlib

#: {name: module of this package that defines it}
_NAMES = {
    "abscissa_sweep": "verify",
    "approximation_error": "simulate",
    "deformation": "simulate",
    "design_eigenvalues": "design",
    "design_figure": "design",
    "digital_figure": "digital",
    "eigenvalue_axes": "common",
    "eigenvalue_panels": "common",
    "energies": "simulate",
    "error_norm": "simulate",
    "exact_figures": "exact",
    "fidelity_figure": "fidelity",
    "observer_error": "simulate",
    "reduce_figure": "reduce",
    "reduce_sweep_figure": "reduce",
    "robust_figure": "robust",
    "sweep_heatmap": "sweep",
    "tip_displacement": "simulate",
    "verify_eigenvalues": "verify",
}

__all__ = sorted(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        importlib.import_module(".common", __name__)  # the Agg backend, before any figure
        return getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_NAMES))
