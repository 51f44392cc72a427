"""The general class of the paper's eq. (Sys:Plant) as config: ``plant.variables``,
``kinds``, ``P1``, ``P0``, ``G0`` and ``L`` (its diagonal, or a full symmetric positive
definite matrix), each checked with a one-line error naming the key the user wrote.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .coefficients import parameter_function
from .piecewise import is_piecewise

#: The keys only the general class has (and needs).
GENERAL_ONLY = ("variables", "kinds", "P1", "P0", "G0", "L")


def _resolve_general(raw, d):
    for k in GENERAL_ONLY:
        if k not in raw:
            raise ConfigError(f"plant.{k}", "a value (required for model 'general')",
                              "nothing")
    vars_ = raw["variables"]
    if not isinstance(vars_, list) or not vars_ or not all(isinstance(v, str) for v in vars_):
        raise ConfigError("plant.variables", "a list of variable names", repr(vars_))
    dup = sorted({v for v in vars_ if vars_.count(v) > 1})
    if dup:
        raise ConfigError("plant.variables", "distinct variable names (ports and "
                          "boundary conditions refer to them by name)",
                          f"duplicate {dup[0]!r} in {vars_!r}")
    n = len(vars_)
    kinds = raw["kinds"]
    if not isinstance(kinds, list) or len(kinds) != n or any(
            k not in ("strain", "momentum") for k in kinds):
        raise ConfigError("plant.kinds", f"a list of {n} entries 'strain' or 'momentum'",
                          repr(kinds))
    for k in ("P1", "P0", "G0"):
        try:
            M = np.asarray(raw[k], dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"plant.{k}", f"a {n}x{n} matrix of numbers", repr(raw[k])) from None
        if M.shape != (n, n):
            raise ConfigError(f"plant.{k}", f"a {n}x{n} matrix", f"shape {M.shape}")
        d[k] = M.tolist()
    L = raw["L"]
    if not isinstance(L, list) or len(L) != n:
        raise ConfigError("plant.L", f"a list of {n} diagonal entries of L(z), or an "
                          f"{n}x{n} symmetric positive definite matrix", repr(L))
    if any(isinstance(row, list) for row in L):
        L = _resolve_full_L(L, n, d["domain"])
        d["parameters"] = {f"L{i + 1}": L[i][i] for i in range(n)}
    else:
        d["parameters"] = {f"L{i + 1}": v for i, v in enumerate(L)}
    d["variables"], d["kinds"], d["L"] = list(vars_), list(kinds), list(L)


def is_full_L(L) -> bool:
    """``plant.L`` is given as a matrix (not its diagonal)."""
    return isinstance(L, list) and any(isinstance(row, list) for row in L)


def _resolve_full_L(L, n, domain) -> list:
    """plant.L as an n x n matrix of numbers or expressions of z: symmetric, and
    positive definite at 2001 points of the domain (one-line errors naming
    plant.L[i][j])."""
    if not all(isinstance(row, list) and len(row) == n for row in L):
        raise ConfigError("plant.L", f"{n} rows of {n} entries (a matrix) or a list of {n} "
                          "diagonal entries", repr(L))
    a, b = domain
    zs = np.linspace(a, b, 2001)
    vals = np.empty((zs.size, n, n))
    out = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            v = L[i][j]
            key = f"plant.L[{i}][{j}]"
            if is_piecewise(v):
                raise ConfigError(key, "a number or an expression of z (piecewise entries "
                                  "of a full L: not built)", "a piecewise mapping")
            f = parameter_function(v, key)
            vals[:, i, j] = np.broadcast_to(np.asarray(f(zs), float), zs.shape)
            if not np.all(np.isfinite(vals[:, i, j])):
                raise ConfigError(key, "finite values on the domain", "inf or nan")
            out[i][j] = float(v) if isinstance(v, (int, float)) else v
    for i in range(n):
        for j in range(i + 1, n):
            gap = np.abs(vals[:, i, j] - vals[:, j, i])
            if gap.max() > 1e-12 * max(np.abs(vals[:, i, j]).max(), 1e-300):
                k = int(np.argmax(gap))
                raise ConfigError(f"plant.L[{j}][{i}]", f"the value of plant.L[{i}][{j}] "
                                  "(L symmetric)", f"{vals[k, j, i]:.6g} against "
                                  f"{vals[k, i, j]:.6g} at z = {zs[k]:.4g}")
    lam = np.linalg.eigvalsh(0.5 * (vals + vals.transpose(0, 2, 1)))[:, 0]
    k = int(np.argmin(lam))
    if lam[k] <= 0:
        raise ConfigError("plant.L", "a positive definite matrix at every z of the domain",
                          f"smallest eigenvalue {lam[k]:.4g} at z = {zs[k]:.4g}")
    return out
