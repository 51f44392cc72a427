"""All plotting (matplotlib, Agg backend): one module per command's figures.

This package is the only place that imports matplotlib. Every function takes result
objects and returns a :class:`matplotlib.figure.Figure`; :mod:`phsdesign.files`
saves it.
"""

from .common import eigenvalue_axes, eigenvalue_panels
from .design import design_eigenvalues
from .digital import digital_figure
from .exact import exact_figures
from .fidelity import fidelity_figure
from .reduce import reduce_figure, reduce_sweep_figure
from .robust import robust_figure
from .simulate import (
    approximation_error,
    deformation,
    energies,
    error_norm,
    observer_error,
    tip_displacement,
)
from .sweep import sweep_heatmap
from .verify import abscissa_sweep, verify_eigenvalues

__all__ = [
    "abscissa_sweep",
    "approximation_error",
    "deformation",
    "design_eigenvalues",
    "digital_figure",
    "eigenvalue_axes",
    "eigenvalue_panels",
    "energies",
    "error_norm",
    "exact_figures",
    "fidelity_figure",
    "observer_error",
    "reduce_figure",
    "reduce_sweep_figure",
    "robust_figure",
    "sweep_heatmap",
    "tip_displacement",
    "verify_eigenvalues",
]
