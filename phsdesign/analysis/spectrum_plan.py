"""How the PDE's spectra are searched: the parameters that the search
(:mod:`phsdesign.analysis.pde_spectrum`) and its cost model
(:mod:`phsdesign.analysis.spectrum_cost`) share, below both (the search imports its
cost model, to report its progress).
"""

from __future__ import annotations

import numpy as np

#: Roots per counting rectangle (rectangles split the band; a miss is localized).
CHUNK = 24
#: Varying coefficients: the search over the band (the grid of sign changes, the
#: damping homotopy) runs on this many times fewer Magnus segments than the pass at K
#: that refines its roots (:func:`coarse_segments`). At K / 4 the steps span up to 4
#: radians of the waves' phase, and a root moves by up to 2 % of the spacing (the
#: tapered beam at 3.2e6 rad/s, measured; 0.4 % at 1e6), inside its bracket, which
#: reaches to its neighbours' midpoints (:func:`~.pde_spectrum.axis_roots_near`). Two
#: roots of a near crossing closer than that may go missing there: the count finds them
#: (2 of 196 on that beam).
COARSE = 4
#: :func:`~.pde_spectrum.axis_roots`: grid points below its first step (geometric).
LOW_POINTS = 40


def coarse_segments(P, K: int) -> int:
    """The Magnus segments of the coarse search before the passes at K and 2K
    (pde_spectrum's ``_plant_roots``): K / COARSE, at least the plant's least."""
    return int(max(P.segments, np.ceil(K / COARSE)))
