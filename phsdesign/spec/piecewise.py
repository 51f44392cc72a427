"""Piecewise coefficients: ``{piecewise: {breaks: [z1, ...], values: [v0, v1, ...]}}``.

Any parameter (a plant parameter, ``plant.L``, a damping coefficient) may be given
piecewise: ``values[k]`` (a number or an expression of z) holds on the k-th segment
between consecutive breaks, the first from a to z1, the last from the last break to b.
On a break itself the value of the segment to its right holds (the discretizations
never evaluate a coefficient there: their quadrature points lie inside elements, and
their element boundaries lie on the breaks, :func:`phsdesign.plant.galerkin.mesh_for`).
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from ..errors import ConfigError
from .checks import _check_keys, _type_name


def is_piecewise(value) -> bool:
    return isinstance(value, dict) and "piecewise" in value


def resolve_piecewise(value, key: str, domain=None) -> dict:
    """Check a piecewise mapping and return it normalized (floats for numbers)."""
    if not isinstance(value, dict):
        raise ConfigError(key, "{piecewise: {breaks: [...], values: [...]}}", repr(value))
    _check_keys(value, ["piecewise"], key)
    spec = value["piecewise"]
    k = f"{key}.piecewise"
    if not isinstance(spec, dict):
        raise ConfigError(k, "a mapping {breaks: [...], values: [...]}",
                          f"{_type_name(spec)} {spec!r}")
    _check_keys(spec, ["breaks", "values"], k)
    for part in ("breaks", "values"):
        if part not in spec:
            raise ConfigError(f"{k}.{part}", "a list", "nothing")
    br, vals = spec["breaks"], spec["values"]
    if not isinstance(br, list) or not br or any(
            isinstance(b, bool) or not isinstance(b, (int, float)) for b in br):
        raise ConfigError(f"{k}.breaks", "a non-empty list of numbers", repr(br))
    br = [float(b) for b in br]
    if any(not np.isfinite(b) for b in br) or any(b1 <= b0 for b0, b1 in pairwise(br)):
        raise ConfigError(f"{k}.breaks", "finite numbers in increasing order", repr(br))
    if domain is not None:
        a, b = domain
        inside = [z for z in br if not a < z < b]
        if inside:
            raise ConfigError(f"{k}.breaks", f"points inside the domain ({a:g}, {b:g})",
                              repr(inside[0]))
    if not isinstance(vals, list) or len(vals) != len(br) + 1:
        raise ConfigError(f"{k}.values", f"a list of {len(br) + 1} values (one per "
                          f"segment: {len(br)} breaks)", repr(vals))
    out = []
    for i, v in enumerate(vals):
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise ConfigError(f"{k}.values[{i}]", "a number or an expression of z", repr(v))
        out.append(float(v) if isinstance(v, (int, float)) else v)
    return {"piecewise": {"breaks": br, "values": out}}


def piecewise_function(value, key: str, scalar_function):
    """The callable of a piecewise mapping; ``scalar_function(v, key)`` compiles one
    segment's value."""
    spec = resolve_piecewise(value, key)["piecewise"]
    br = np.asarray(spec["breaks"], float)
    fns = [scalar_function(v, f"{key}.piecewise.values[{i}]")
           for i, v in enumerate(spec["values"])]

    def f(z):
        z = np.asarray(z, float)
        seg = np.searchsorted(br, z, side="right")
        out = np.empty(z.shape)
        for i, fn in enumerate(fns):
            mask = seg == i
            if np.any(mask):
                out[mask] = np.broadcast_to(np.asarray(fn(z[mask]), float), z[mask].shape)
        return out

    f.breaks = tuple(float(b) for b in br)
    return f


def breaks_in(values) -> tuple:
    """The sorted breaks of the piecewise ones among config values (what
    :attr:`~phsdesign.plant.models.PortHamiltonianPDE.breaks` gives for their plant)."""
    return tuple(sorted({float(b) for v in values if is_piecewise(v)
                         for b in v["piecewise"]["breaks"]}))


def breaks_of(fn) -> tuple:
    """The breaks of a coefficient callable (empty for a smooth one)."""
    return tuple(getattr(fn, "breaks", ()))


def scale_piecewise(value: dict, scale) -> dict:
    """The piecewise mapping with every value multiplied: ``scale(v)`` per value (the
    robust samples' factors)."""
    spec = value["piecewise"]
    return {"piecewise": {"breaks": list(spec["breaks"]),
                          "values": [scale(v) for v in spec["values"]]}}
