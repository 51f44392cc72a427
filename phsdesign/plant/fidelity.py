"""How close a design model is to the PDE: the band over which its G(s) is valid.

A model's quality is a frequency band, not a grid size (NUMERICS.md). This module
compares a model's transfer matrix with the PDE's own (:mod:`phsdesign.plant.exact`) on
the line s = w (j + ``line``), which passes the lightly damped poles at a fixed relative
distance, and reports up to which frequency the relative error
|G_model - G_PDE|_2 / |G_PDE|_2 stays within 1 % and within 1e-6. ``design`` prints it,
so that a user sees at design time whether the model covers the band where the
controller acts; ``exact`` reports the same figures on its own frequency grid.
"""

from __future__ import annotations

import numpy as np

from ..numerics import FrequencyResponse

#: The tolerances of the validity band.
TOLERANCES = (1e-2, 1e-6)
#: Damping ratio of the comparison line s = w (j + LINE) (as ``exact --line``).
LINE = 0.05
#: Frequencies of the design-time comparison.
POINTS = 400
#: Frequencies per PDE evaluation when the coefficients vary along zeta.
CHUNK_VARYING = 25
#: Design-time frequencies when the coefficients vary (the PDE's transfer costs more).
POINTS_VARYING = 100
#: The design-time grid runs from w_1 / 10 to this many times the model's largest
#: eigenfrequency (a model is not valid beyond its own spectrum).
TOP_FACTOR = 2.0


def valid_up_to(omega, err, tol: float) -> float | None:
    """The last frequency of ``omega`` before ``err`` first exceeds ``tol`` (None when
    it exceeds it at the lowest)."""
    bad = np.flatnonzero(~(np.asarray(err) <= tol))
    if bad.size and bad[0] == 0:
        return None
    return float(omega[-1] if not bad.size else omega[bad[0] - 1])


def model_error(model, omega, line: float = LINE, exact=None, rtol: float = 1e-10):
    """Relative error of ``model``'s G against the PDE at s = omega (j + line): (err,
    the exact transfer's own error estimate)."""
    from .exact import ExactPlant

    P = exact if exact is not None else ExactPlant(model.pde)
    s = np.asarray(omega, float) * (1j + line)
    Ge, est = P.transfer(s, rtol=rtol)
    A = model.A.toarray() if hasattr(model.A, "toarray") else model.A
    fr = FrequencyResponse(A, model.B, model.C, np.zeros((model.m, model.m)),
                           probe=s[[0, -1]])
    Gm = fr(s)
    err = np.linalg.norm(Gm - Ge, 2, axis=(1, 2)) / np.linalg.norm(Ge, 2, axis=(1, 2))
    return err, est


def model_validity(model, w_low: float, w_high: float, points: int = POINTS,
                   line: float = LINE, exact=None, rtol: float = 1e-8) -> dict:
    """The validity band of ``model`` on w in [w_low, w_high] (log-spaced ``points``).

    Returns ``{"line", "omega": [lo, hi], "valid_up_to": {"0.01": w, "1e-06": w},
    "covers_grid": {...}, "max_error": e, "error_below": {"1000": e, ...},
    "evaluated_up_to", "truncated"}`` (the scan stops at the first chunk beyond 1 %, so
    ``max_error`` and ``error_below`` cover the frequencies evaluated): ``valid_up_to``
    is None when the model is off by more than the tolerance already at ``w_low``
    ("nowhere"), and equal to ``w_high`` with ``covers_grid`` true when it holds on the
    whole grid.
    """
    from .exact import ExactPlant

    P = exact if exact is not None else ExactPlant(model.pde)
    omega = np.geomspace(w_low, w_high, int(points))
    # ascending chunks, stopped once every tolerance has failed: the errors beyond the
    # first failure do not move the band (and the PDE's transfer with varying
    # coefficients costs about 25 ms a frequency)
    chunk = CHUNK_VARYING if not P.constant else int(points)
    errs, ests = [], []
    for k in range(0, len(omega), chunk):
        e, es = model_error(model, omega[k:k + chunk], line, P, rtol=rtol)
        errs.append(e)
        ests.append(es)
        if np.any(~(e <= max(TOLERANCES))):  # every tolerance has failed by now
            break
    err, est = np.concatenate(errs), np.concatenate(ests)
    omega = omega[:err.size]
    # the scan may stop early (beyond 1 %): the figures below hold up to the last
    # frequency evaluated, ``evaluated_up_to``, not to w_high
    out = {"line": line, "omega": [float(w_low), float(w_high)], "points": int(err.size),
           "evaluated_up_to": float(omega[-1]), "truncated": bool(err.size < points),
           "valid_up_to": {}, "covers_grid": {},
           "max_error": float(err.max()), "exact_error_estimate": float(np.max(est))}
    for tol in TOLERANCES:
        w = valid_up_to(omega, err, tol)
        out["valid_up_to"][f"{tol:g}"] = w
        out["covers_grid"][f"{tol:g}"] = bool(err.size == points and np.all(err <= tol))
    out["error_below"] = {f"{w:g}": float(err[omega <= w].max())
                          for w in (1e3, 1e4, 1e5, 1e6)
                          if np.any(omega <= w) and (w <= omega[-1] or err.size == points)}
    return out


def design_validity(model, frequencies=None) -> dict:
    """:func:`model_validity` on the design-time grid: from a tenth of the model's lowest
    eigenfrequency (or 1 rad/s for a model with none) to TOP_FACTOR times its largest."""
    if frequencies is None:
        from .discretize import eigenfrequencies

        frequencies = eigenfrequencies(model)
    w = np.asarray(frequencies, float)
    w = w[w > 0]
    if w.size:
        lo, hi = 0.1 * float(w.min()), TOP_FACTOR * float(w.max())
    else:
        ev = np.linalg.eigvals(model.A)
        lo, hi = 1.0, TOP_FACTOR * max(float(np.abs(ev).max()), 10.0)
    from .exact import ExactPlant

    P = ExactPlant(model.pde)
    return model_validity(model, lo, hi, POINTS if P.constant else POINTS_VARYING, exact=P)


def design_validity_or_reason(model, frequencies=None) -> dict:
    """:func:`design_validity`, or ``{"valid_up_to": None, "reason": ...}`` for a model
    the PDE's transfer matrix does not cover (no PDE, or a plant the exact model
    refuses)."""
    from ..errors import ConfigError

    if getattr(model, "pde", None) is None:
        return {"valid_up_to": None, "reason": "the model has no PDE"}
    try:
        return design_validity(model, frequencies)
    except (ConfigError, np.linalg.LinAlgError) as exc:
        return {"valid_up_to": None, "reason": str(exc)}


def validity_text(v: dict) -> str:
    """One line: 'within 1 % up to 2.0e+05 rad/s, within 1e-6 up to 1.1e+05 rad/s'."""
    parts = []
    for tol, w in v["valid_up_to"].items():
        label = "1 %" if tol == "0.01" else tol
        if w is None:
            parts.append(f"within {label} nowhere (off at {v['omega'][0]:.3g} rad/s)")
        elif v["covers_grid"][tol]:
            parts.append(f"within {label} up to >= {w:.3g} rad/s")
        else:
            parts.append(f"within {label} up to {w:.3g} rad/s")
    return ", ".join(parts)
