"""Quadrature rules and Lagrange bases on the reference element [-1, 1].

The mixed Galerkin discretizations (:mod:`phsdesign.plant.galerkin`) use nodal bases:
strains on the p Gauss-Legendre points (degree p - 1, discontinuous across elements),
momenta on the p + 1 Gauss-Lobatto-Legendre points (degree p, continuous). Evaluating
the basis through the barycentric formula keeps it accurate at high degree (the
spectral method runs one element of degree 100 and more).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as leg


@lru_cache(maxsize=256)
def gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss-Legendre rule on [-1, 1] (exact for degree 2n - 1)."""
    x, w = leg.leggauss(int(n))
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


@lru_cache(maxsize=256)
def lobatto(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss-Lobatto-Legendre rule on [-1, 1], n >= 2 (exact for degree 2n - 3).

    Interior nodes are the roots of P'_{n-1} (by numpy's companion matrix, then two
    Newton steps); weights 2 / (n (n - 1) P_{n-1}(x)^2).
    """
    n = int(n)
    if n < 2:
        raise ValueError("a Lobatto rule needs at least 2 points")
    c = np.zeros(n)
    c[-1] = 1.0  # P_{n-1}
    dc = leg.legder(c)
    xi = np.sort(leg.legroots(dc).real) if n > 2 else np.zeros(0)
    d2 = leg.legder(dc)
    for _ in range(2):
        xi = xi - leg.legval(xi, dc) / leg.legval(xi, d2)
    x = np.concatenate([[-1.0], xi, [1.0]])
    w = 2.0 / (n * (n - 1) * leg.legval(x, c) ** 2)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _bary_weights(nodes: np.ndarray) -> np.ndarray:
    d = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(d, 1.0)
    # scaled by the largest factor, which cancels in the barycentric quotient
    logw = -np.sum(np.log(np.abs(d)), axis=1)
    sign = np.prod(np.sign(d), axis=1)
    return sign * np.exp(logw - logw.max())


def lagrange(nodes, x) -> np.ndarray:
    """Values of the Lagrange basis of ``nodes`` at ``x``: (len(x), len(nodes))."""
    nodes = np.asarray(nodes, float)
    x = np.atleast_1d(np.asarray(x, float))
    if len(nodes) == 1:
        return np.ones((len(x), 1))
    w = _bary_weights(nodes)
    diff = x[:, None] - nodes[None, :]
    exact = np.isclose(diff, 0.0, rtol=0.0, atol=1e-15)
    diff[exact] = 1.0
    t = w[None, :] / diff
    out = t / t.sum(axis=1, keepdims=True)
    rows = np.flatnonzero(exact.any(axis=1))
    if len(rows):
        out[rows] = exact[rows].astype(float)
    return out


def lagrange_derivative(nodes) -> np.ndarray:
    """Differentiation matrix of the Lagrange basis at its own nodes:
    D[i, j] = l_j'(nodes_i)."""
    nodes = np.asarray(nodes, float)
    n = len(nodes)
    if n == 1:
        return np.zeros((1, 1))
    w = _bary_weights(nodes)
    d = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(d, 1.0)
    D = (w[None, :] / w[:, None]) / d
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -D.sum(axis=1))
    return D


def lagrange_dx(nodes, x) -> np.ndarray:
    """Derivatives of the Lagrange basis of ``nodes`` at ``x``: (len(x), len(nodes))."""
    # l_j' is a polynomial of the same degree space: interpolate it from its nodal values
    return lagrange(nodes, x) @ lagrange_derivative(nodes)
