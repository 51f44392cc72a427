"""Zeros of analytic functions given by their logarithm, with a count that proves none
is missing.

The characteristic functions of :mod:`phsdesign.plant.exact` overflow double precision
(|chi| grows like exp(kappa (b - a)), and det(sI - A_c) like |s|^n_c), so every routine
here takes ``logf``: a vectorized callable returning log f(s) (complex; the imaginary
part is arg f up to multiples of 2 pi).

- :func:`muller`: Muller's method (order 1.84, no derivative) on many starting points at
  once. It needs only ratios f(x_i) / f(x_2) = exp(log f(x_i) - log f(x_2)), which stay
  finite.
- :func:`bracket_real`: sign changes of a real function on a grid, refined by the
  Illinois variant of regula falsi (vectorized over the brackets);
  :func:`hidden_pairs` refines a grid where two close zeros may hide between samples.
- :func:`argument_count`: the argument principle on a rectangle, N = (1 / 2 pi) times the
  change of arg f along the boundary, with the boundary sampled adaptively until every
  step changes arg f by less than ``MAX_STEP`` (and log |f| by less than one), so that
  the unwrapping cannot skip a turn. The count is trusted only when it is within
  ``INTEGER_TOL`` of an integer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Largest change of arg f between neighbouring boundary samples after refinement.
MAX_STEP = np.pi / 5
#: A winding number is accepted when it is this close to an integer.
INTEGER_TOL = 0.05


def _wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class MullerResult:
    roots: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    last_step: np.ndarray     # |x_{k+1} - x_k| / |x_{k+1}| at the end


def muller(logf, z0, rtol: float = 1e-13, maxiter: int = 60, spread: float = 1e-4):
    """Muller's method from each starting point in ``z0`` (vectorized).

    The three initial points are z0 (1 - spread), z0 (1 + spread i), z0. Converged when
    the step is below ``rtol`` relative to |x|, or when f(x) is exactly zero.
    """
    z0 = np.atleast_1d(np.asarray(z0, complex))
    scale = np.maximum(np.abs(z0), 1e-300)
    x0 = z0 - spread * scale
    x1 = z0 + 1j * spread * scale
    x2 = z0.copy()
    l0, l1, l2 = logf(x0), logf(x1), logf(x2)
    done = np.zeros(z0.size, bool)
    conv = np.zeros(z0.size, bool)
    its = np.zeros(z0.size, int)
    step = np.full(z0.size, np.inf)
    for it in range(maxiter):
        a = ~done
        if not a.any():
            break
        X0, X1, X2 = x0[a], x1[a], x2[a]
        with np.errstate(all="ignore"):
            f0 = np.exp(l0[a] - l2[a])
            f1 = np.exp(l1[a] - l2[a])
            f2 = np.ones_like(f0)
            h1, h2 = X1 - X0, X2 - X1
            d1, d2 = (f1 - f0) / h1, (f2 - f1) / h2
            d = (d2 - d1) / (h2 + h1)
            b = d2 + h2 * d
            D = np.sqrt(b * b - 4.0 * f2 * d)
            E = np.where(np.abs(b - D) > np.abs(b + D), b - D, b + D)
            h = -2.0 * f2 / E
        bad = ~np.isfinite(h)
        if bad.any():  # flat or degenerate: a small kick
            h[bad] = 1e-3 * np.abs(X2[bad]) * np.exp(1j * it)
        # no step longer than the distance of the three points times 10 (keeps seeds
        # near the root they were meant for)
        lim = 10.0 * np.maximum(np.abs(h1), np.abs(h2))
        big = np.abs(h) > lim
        h[big] *= lim[big] / np.abs(h[big])
        X3 = X2 + h
        L3 = logf(X3)
        idx = np.flatnonzero(a)
        x0[idx], x1[idx], x2[idx] = X1, X2, X3
        l0[idx], l1[idx], l2[idx] = l1[a], l2[a], L3
        its[idx] += 1
        st = np.abs(h) / np.maximum(np.abs(X3), 1e-300)
        step[idx] = st
        hit = (st < rtol) | (L3.real == -np.inf)      # converged, or an exact zero
        lost = np.isnan(L3) | (L3.real == np.inf)     # left the region where f is finite
        conv[idx[hit & ~lost]] = True
        done[idx[hit | lost]] = True
    return MullerResult(x2, conv, its, step)


def bracket_real(g, grid, rtol: float = 1e-14, maxiter: int = 200, values=None):
    """The zeros of the real function ``g`` (vectorized) at its sign changes on the
    ascending ``grid``, each refined by the Illinois method to ``rtol`` relative.
    ``values``: g on the grid, when known already."""
    grid = np.asarray(grid, float)
    v = g(grid) if values is None else np.asarray(values, float)
    exact = grid[v == 0.0]
    sc = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    a, b = grid[sc].copy(), grid[sc + 1].copy()
    fa, fb = v[sc].copy(), v[sc + 1].copy()
    for _ in range(maxiter):
        act = np.abs(b - a) > rtol * np.abs(b)
        if not act.any():
            break
        i = np.flatnonzero(act)
        c = b[i] - fb[i] * (b[i] - a[i]) / (fb[i] - fa[i])
        c = np.clip(c, np.minimum(a[i], b[i]), np.maximum(a[i], b[i]))
        fc = g(c)
        zero = fc == 0.0
        same = np.sign(fc) == np.sign(fb[i])
        # c replaces b; when it has b's sign, a stays and (Illinois) f(a) is halved,
        # otherwise the old b becomes a
        na = np.where(same, a[i], b[i])
        nfa = np.where(same, 0.5 * fa[i], fb[i])
        a[i], fa[i], b[i], fb[i] = na, nfa, c, fc
        a[i[zero]] = c[zero]
        b[i[zero]] = c[zero]
    return np.sort(np.concatenate([exact, 0.5 * (a + b)]))


def hidden_pairs(grid, values) -> np.ndarray:
    """Indices i of the grid's interior local minima of |v| with no sign change on
    either side whose parabola through the three samples comes near zero (its vertex
    below a quarter of |v_i|): where two zeros closer than the grid step may hide,
    without a sign change between samples."""
    x, v = np.asarray(grid, float), np.asarray(values, float)
    if x.size < 3:
        return np.zeros(0, int)
    a = np.abs(v)
    i = np.flatnonzero((a[1:-1] < a[:-2]) & (a[1:-1] < a[2:])
                       & (v[:-2] * v[1:-1] > 0) & (v[1:-1] * v[2:] > 0)) + 1
    if i.size == 0:
        return i
    x0, x1, x2 = x[i - 1], x[i], x[i + 1]
    y0, y1, y2 = a[i - 1], a[i], a[i + 1]
    d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    c2 = (d12 - d01) / (x2 - x0)
    slope = d01 + c2 * (x1 - x0)
    with np.errstate(all="ignore"):
        vertex = np.where(c2 > 0, y1 - slope ** 2 / (4.0 * c2), y1)
    return i[vertex < 0.25 * y1]


@dataclass(frozen=True)
class Count:
    """The argument principle on one rectangle."""

    rect: tuple          # (re_lo, re_hi, im_lo, im_hi)
    winding: float       # (1 / 2 pi) * change of arg f along the boundary
    samples: int
    resolved: bool       # every step below MAX_STEP (and |d log|f|| < 1)

    @property
    def count(self) -> int:
        return round(self.winding)

    @property
    def certified(self) -> bool:
        return self.resolved and abs(self.winding - round(self.winding)) < INTEGER_TOL

    def summary(self) -> dict:
        return {"rect": list(self.rect), "winding": self.winding, "count": self.count,
                "samples": self.samples, "certified": self.certified}


def _edge_samples(za, zb, rate, n0: int, pre: int = 2001) -> np.ndarray:
    """Parameters t in [0, 1] of the first samples on the edge za -> zb: uniform in the
    integral of ``rate`` (a bound of |d log f / dz|), so that no step is expected to
    turn arg f by more than MAX_STEP, and at least ``n0`` of them."""
    if rate is None:
        return np.linspace(0.0, 1.0, n0 + 1)
    tp = np.linspace(0.0, 1.0, pre)
    r = np.asarray(rate(za + (zb - za) * tp), float) * abs(zb - za)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(tp))])
    n = int(min(max(n0, np.ceil(cum[-1] / MAX_STEP)), 100_000))
    t = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, tp) if cum[-1] > 0 else \
        np.linspace(0.0, 1.0, n + 1)
    return np.unique(np.concatenate([t, np.linspace(0.0, 1.0, n0 + 1)]))


def _winding(logf, rect, rate, n0, max_samples, previous=None):
    """Winding number along the boundary of ``rect`` with adaptive samples; returns
    (winding, samples, resolved, edges) with ``edges`` the (t, log f) of each edge.
    ``previous``: the edges of an earlier pass, refined here by every midpoint (only the
    midpoints are evaluated)."""
    x0, x1, y0, y1 = (float(v) for v in rect)
    corners = [complex(x0, y0), complex(x1, y0), complex(x1, y1), complex(x0, y1)]
    total, nsamp, ok, edges = 0.0, 0, True, []
    for k in range(4):
        za, zb = corners[k], corners[(k + 1) % 4]
        if previous is None:
            t = _edge_samples(za, zb, rate, n0)
            lf = logf(za + (zb - za) * t)
        else:
            tp, lp = previous[k]
            tm = 0.5 * (tp[1:] + tp[:-1])
            lm = logf(za + (zb - za) * tm)
            t = np.empty(2 * tp.size - 1)
            lf = np.empty(2 * tp.size - 1, complex)
            t[0::2], t[1::2] = tp, tm
            lf[0::2], lf[1::2] = lp, lm
        for _ in range(60):
            dphi = _wrap(np.diff(lf.imag))
            dmag = np.abs(np.diff(lf.real))
            bad = np.flatnonzero((np.abs(dphi) > MAX_STEP) | (dmag > 1.0)
                                 | ~np.isfinite(dphi))
            if bad.size == 0 or t.size + bad.size > max_samples:
                break
            tm = 0.5 * (t[bad] + t[bad + 1])
            lm = logf(za + (zb - za) * tm)
            t = np.insert(t, bad + 1, tm)
            lf = np.insert(lf, bad + 1, lm)
        dphi = _wrap(np.diff(lf.imag))
        ok &= bool(np.all(np.isfinite(dphi)) and np.all(np.abs(dphi) <= MAX_STEP)
                   and np.all(np.abs(np.diff(lf.real)) <= 1.0))
        total += float(dphi.sum())
        nsamp += t.size
        edges.append((t, lf))
    return total / (2 * np.pi), nsamp, ok, edges


def argument_count(logf, rect, rate=None, n0: int = 64,
                   max_samples: int = 200_000) -> Count:
    """Winding number of f along the boundary of ``rect`` = (re_lo, re_hi, im_lo, im_hi),
    counter-clockwise: the number of zeros inside (f analytic on and inside it).

    ``rate(z)``, when given, bounds |d log f / dz| and sets the first samples (an
    unwrapped phase cannot then skip a turn between them; :func:`_edge_samples`). The
    count is computed twice: the second time on the first pass's samples with every
    midpoint added (so every step is halved; only the midpoints are evaluated), refined
    again where needed; it is resolved only when both agree.
    """
    w1, _, ok1, edges = _winding(logf, rect, rate, n0, max_samples)
    w2, n2, ok2, _ = _winding(logf, rect, rate, n0, max_samples, previous=edges)
    ok = ok1 and ok2 and abs(w1 - w2) < INTEGER_TOL
    return Count(rect=tuple(float(v) for v in rect), winding=w2, samples=n2,
                 resolved=ok)


def dedupe(z, rtol: float = 1e-8) -> np.ndarray:
    """Distinct points of ``z`` (points within ``rtol`` relative of one another merge)."""
    z = np.asarray(z, complex)
    z = z[np.argsort(z.imag, kind="stable")]
    out: list[complex] = []
    for v in z:
        if not any(abs(v - w) <= rtol * max(abs(v), abs(w), 1e-300) for w in out):
            out.append(complex(v))
    return np.array(out, complex)
