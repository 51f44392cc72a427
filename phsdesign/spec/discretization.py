"""``plant.discretization``: the family of structure-preserving discretizations as
config (:mod:`phsdesign.plant.galerkin` and :mod:`phsdesign.plant.discretize` build them).
"""

from __future__ import annotations

from ..errors import ConfigError
from .checks import _check_keys, _number, _suggest, _type_name

DISCRETIZATIONS = ("staggered", "spectral", "fem")
MASSES = ("lumped", "consistent")
#: Default degree of ``fem`` elements, and the largest accepted.
FEM_DEFAULT_DEGREE, FEM_MAX_DEGREE = 2, 24


def resolve_discretization(value, key: str = "plant.discretization") -> dict:
    """``plant.discretization``: a method name or ``{method:, degree:, mass:}`` ->
    the resolved mapping (``staggered``: the paper's grid; ``spectral``: one Legendre
    element, consistent mass by default; ``fem``: elements of ``degree`` p, lumped mass
    by default; :mod:`phsdesign.plant.galerkin`)."""
    if value is None:
        value = "staggered"
    mkey = key
    if isinstance(value, str):
        value = {"method": value}
    else:
        mkey = f"{key}.method"
    if not isinstance(value, dict):
        raise ConfigError(key, f"one of {list(DISCRETIZATIONS)} or a mapping {{method:, "
                          "degree:, mass:}", f"{_type_name(value)} {value!r}")
    _check_keys(value, ["method", "degree", "mass"], key)
    method = value.get("method")
    if not isinstance(method, str) or method not in DISCRETIZATIONS:
        raise ConfigError(mkey, f"one of {list(DISCRETIZATIONS)}", repr(method),
                          hint=_suggest(method, DISCRETIZATIONS)
                          if isinstance(method, str) else None)
    if method == "staggered":
        for k in ("degree", "mass"):
            if k in value:
                raise ConfigError(f"{key}.{k}", "no such key for the staggered grid (it has "
                                  "one scheme: the paper's Section 4.1)", repr(value[k]))
        return {"method": "staggered"}
    out = {"method": method}
    if method == "fem":
        deg = value.get("degree", FEM_DEFAULT_DEGREE)
        deg = _number(deg, f"{key}.degree", positive=True, integer=True)
        if not 1 <= deg <= FEM_MAX_DEGREE:
            raise ConfigError(f"{key}.degree", f"an element degree from 1 to "
                              f"{FEM_MAX_DEGREE} (higher: use method spectral)", repr(deg))
        out["degree"] = int(deg)
    elif "degree" in value:
        raise ConfigError(f"{key}.degree", "no degree for the spectral method (its degree "
                          "is n_c / (number of variables))", repr(value["degree"]))
    mass = value.get("mass", "consistent" if method == "spectral" else "lumped")
    if mass not in MASSES:
        raise ConfigError(f"{key}.mass", f"one of {list(MASSES)}", repr(mass),
                          hint=_suggest(mass, MASSES) if isinstance(mass, str) else None)
    out["mass"] = mass
    return out


def dense_discretization(plant: dict) -> bool:
    """The plant's discretization gives dense matrices (spectral: one element couples
    every function; fem with a consistent mass: M^-1 is dense)."""
    d = resolve_discretization(plant.get("discretization"))
    return d["method"] == "spectral" or d.get("mass") == "consistent"


def size_step(nv: int, disc: dict) -> int:
    """Plant sizes are multiples of this: the number of variables nv, times the degree p
    for fem (its elements have p functions per variable)."""
    return nv * disc.get("degree", 1) if disc["method"] == "fem" else nv


def check_discretization_size(n_c: int, nv: int, disc: dict, key: str) -> int:
    """``fem`` elements of degree p have p functions per variable: n_c must be a
    multiple of nv p (:func:`size_step`). ConfigError naming ``key``."""
    if n_c % size_step(nv, disc):
        p = disc["degree"]
        raise ConfigError(key, f"a multiple of {nv * p} ({nv} variables x degree {p}: fem "
                          f"elements of degree {p} have {p} functions per variable)",
                          f"{n_c}", hint=f"use {nv * p * max(1, round(n_c / (nv * p)))}")
    return n_c
