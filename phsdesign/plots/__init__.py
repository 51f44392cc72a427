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

__all__ = sorted([*_NAMES, "render_png"])

#: zlib level of the PNG files: 1 encodes a figure in 2/3 of the time of Pillow's
#: default 6 (21 ms against 29 ms for eigenvalues.png) for a file 10 % larger
PNG_COMPRESS_LEVEL = 1


def render_png(fig, dpi: int = 130) -> bytes:
    """A matplotlib Figure drawn and encoded as PNG, in memory (its own canvas: a
    caller's figure keeps its backend, and nothing here selects one)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return buf.getvalue()


def __getattr__(name):
    if name in _NAMES:
        importlib.import_module(".common", __name__)  # the Agg backend, before any figure
        return getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_NAMES))
