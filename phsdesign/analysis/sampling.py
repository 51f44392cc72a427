"""Sample times at which a sampled loop can be judged at all.

Every eigenvalue lambda of the sampled plant and of the discretized controller must keep
dt |lambda| within [DT_RESOLUTION, 1 / DT_RESOLUTION]; beyond, round-off decides the
verdict (:data:`DT_RESOLUTION`). Here, below both :mod:`phsdesign.analysis.digital`
(``digital --dt``, ``--sweep-dt``) and :mod:`phsdesign.analysis.verify` (a discrete
controller file's dt), which use it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..controller import Controller
from ..errors import ConfigError
from ..plant.discretize import PHSystem
from .spectrum import EPS, plant_spectrum

#: dt |lambda| of every eigenvalue of the sampled plant and the discretized controller
#: stays in [DT_RESOLUTION, 1 / DT_RESOLUTION]: there e^(lambda dt) (ZOH) and the
#: bilinear map (1 + lambda dt / 2) / (1 - lambda dt / 2) (Tustin) keep 8 digits of their
#: distance to 1 (slowest mode) and to the circle's far side (fastest mode). Beyond,
#: round-off decides (design 1, n = 80): at 1e-18 s the discretized controller's poles
#: land on the unit circle, at 1e-20 s Tustin is "not PR", at 1e3 s too (its Phi(-1) = 0
#: by round-off), at 1e10 s expm gives a radius of 3.8, and at 1e15 s LAPACK gets
#: infinities.
DT_RESOLUTION = float(np.sqrt(EPS))


def loop_frequencies(plant: PHSystem, ctrl: Controller | None = None) -> tuple:
    """(smallest, largest) |lambda| [rad/s] of the plant's eigenvalues and, for a
    continuous controller, of A_c's (zero eigenvalues, below eps times the largest, are
    left out of the smallest)."""
    if plant.lossless:
        lam = plant_spectrum(plant)
    else:  # balanced first (the plain eigenvalues of a damped plant can be far off)
        A = plant.A.toarray() if hasattr(plant.A, "toarray") else np.asarray(plant.A)
        lam = sla.eigvals(sla.matrix_balance(A, permute=False)[0])
    mags = [np.abs(lam)]
    if ctrl is not None and not ctrl.discrete and ctrl.n:
        mags.append(np.abs(np.linalg.eigvals(ctrl.Ac)))
    m = np.concatenate(mags)
    m = m[np.isfinite(m)]
    hi = float(m.max()) if m.size else 0.0
    # eigenvalues at round-off from 0 (rigid modes, Casimirs: e^(0 dt) = 1 for every dt)
    # bound no sample time
    nz = m[m > np.sqrt(EPS) * hi]
    return (float(nz.min()) if nz.size else 0.0), hi


def sample_time_bounds(plant: PHSystem, ctrl: Controller | None = None) -> tuple:
    """(dt_min, dt_max, w_lo, w_hi): the sample times for which every eigenvalue of the
    plant (and of a continuous controller ``ctrl``) has DT_RESOLUTION <= dt |lambda| <=
    1 / DT_RESOLUTION (:data:`DT_RESOLUTION`). For design 1 on the beam at n = 200:
    1.6e-11 s to 118 s."""
    w_lo, w_hi = loop_frequencies(plant, ctrl)
    dt_min = DT_RESOLUTION / w_lo if w_lo > 0 else float(np.finfo(float).tiny)
    dt_max = 1.0 / (DT_RESOLUTION * w_hi) if w_hi > 0 else float("inf")
    return dt_min, dt_max, w_lo, w_hi


def check_sample_time(dt, plant: PHSystem, ctrl: Controller | None, key: str,
                      bounds: tuple | None = None) -> float:
    """``dt`` (a sample time > 0) within :func:`sample_time_bounds` of this plant and
    controller; ConfigError naming ``key`` and the bounds otherwise."""
    dt = check_dt(dt, key)
    dt_min, dt_max, w_lo, w_hi = bounds if bounds is not None else \
        sample_time_bounds(plant, ctrl)
    if not dt_min <= dt <= dt_max:
        raise ConfigError(key, f"a sample time in [{dt_min:.3g}, {dt_max:.3g}] s for "
                          f"this loop (its eigenvalues have |lambda| from {w_lo:.4g} to "
                          f"{w_hi:.4g} rad/s; dt |lambda| must stay within "
                          f"[{DT_RESOLUTION:.1e}, {1 / DT_RESOLUTION:.1e}], where "
                          "e^(lambda dt) and the bilinear map keep 8 digits, beyond "
                          "which round-off decides the verdict)", f"{dt:g} s")
    return dt


def check_dt(dt, key="--dt", t_end: float | None = None) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (np.isfinite(dt)
                                                                       and dt > 0):
        raise ConfigError(key, "a sample time > 0 in seconds", repr(dt))
    if t_end is not None and dt > t_end:
        raise ConfigError(key, f"a sample time at most simulate.t_end = {t_end:g} s",
                          f"{dt:g}")
    return float(dt)
