"""Certified spectra of the PDE itself: the open-loop eigenvalues of
:class:`~phsdesign.plant.exact.ExactPlant` and the closed-loop poles with a controller.

- Open loop. Lossless plants: chi(jw) is real
  (:meth:`~phsdesign.plant.exact.ExactPlant.char_normalized`), and its sign changes on a
  grid are refined by the Illinois method to 1e-14 relative. Damped plants: the lossless
  roots are followed by Muller's method while the damping grows from 0 to its value (a
  homotopy in 8 steps). Varying coefficients: roots at K and 2K Magnus segments,
  extrapolated.
- Closed loop: the zeros of chi_cl(s), started from given seeds (refined closed loops),
  from the open-loop exact spectrum and from the controller's poles, refined by Muller's
  method to 1e-13.
- Either way the argument principle on rectangles along the band proves that no zero is
  missing (:func:`certify`); where a count exceeds the zeros found, a deflated Muller
  search finds the missing ones. :func:`decay_law` fits the damping of the closed-loop
  poles at high frequency.
- Zeros at s = 0 (rigid-body modes of free ends; static strains that ends holding a
  flow lock in): their number comes from the plant at s = 0 exactly
  (:meth:`~phsdesign.plant.exact.ExactPlant.zero_order`); they are not searched (no
  sign change on w > 0, no relative convergence of Muller at 0) but listed first among
  the roots, each as often as its multiplicity, with a zero error estimate, and counted
  by the first rectangle, whose lower edge passes below s = 0: the count confirms the
  multiplicity. Root searches near 0 work on chi(s) / s^k (deflated).

:mod:`phsdesign.analysis.exact` (the ``exact`` command) and ``verify --exact`` use this.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from ..controller import Controller
from ..errors import ConfigError
from ..numerics import FrequencyResponse
from ..plant.exact import RICHARDSON, ExactPlant
from . import zeros as Z

#: Roots per counting rectangle (rectangles split the band; a miss is localized).
CHUNK = 24
#: Muller tolerance (relative step).
ROOT_RTOL = 1e-13
#: :func:`axis_roots`: grid points below its first step (geometric), points of each
#: finer pass about a suspicious minimum of |chi(jw)| and the passes.
LOW_POINTS = 40
PAIR_POINTS = 64
PAIR_DEPTH = 3


@dataclass(frozen=True)
class ZeroSet:
    """Zeros of a characteristic function in the upper band Im in [0, w_max], certified
    by argument-principle counts on ``counts`` (rectangles along the band)."""

    roots: np.ndarray            # ascending Im, Im >= 0
    counts: list                 # of zeros.Count
    found: list                  # roots found in each rectangle (incl. conjugates)
    w_max: float
    method: str
    #: per root: the round-off level (constant coefficients: the root again with twice
    #: the segments) or the Richardson estimate (varying coefficients)
    error_estimate: np.ndarray | None = None
    seconds: float = 0.0
    #: how many of ``roots`` are exactly 0 (listed first): :meth:`~phsdesign.plant.
    #: exact.ExactPlant.zero_order`
    zeros: int = 0

    @property
    def certified(self) -> bool:
        return bool(self.counts) and all(
            c.certified and c.count == f for c, f in zip(self.counts, self.found, strict=False))

    @property
    def region(self) -> list:
        """[re_lo, re_hi, 0, w_max]: where the set is complete when certified."""
        if not self.counts:
            return []
        return [min(c.rect[0] for c in self.counts), max(c.rect[1] for c in self.counts),
                0.0, self.w_max]

    def summary(self) -> dict:
        return {"method": self.method, "w_max": self.w_max, "count": int(self.roots.size),
                "certified": self.certified, "region": self.region,
                "rectangles": [{**c.summary(), "found": f}
                               for c, f in zip(self.counts, self.found, strict=False)],
                "zero_roots": int(self.zeros), "seconds": self.seconds}


def _rectangles(roots, w_max, re_lo, re_hi):
    """Rectangles along the band with about CHUNK roots each; horizontal edges in the
    middle of gaps between roots (never through one)."""
    im = np.sort(roots.imag[roots.imag >= 0])
    cuts = [0.0]
    k = CHUNK
    while k < im.size:
        lo, hi = max(k - 4, 1), min(k + 4, im.size - 1)
        gaps = np.diff(im[lo - 1:hi + 1])
        j = lo - 1 + int(np.argmax(gaps))
        cut = 0.5 * (im[j] + im[j + 1])
        if cut > cuts[-1] and cut < w_max:
            cuts.append(cut)
        k = j + 1 + CHUNK
    cuts.append(w_max)
    # the lowest edge just below the real axis: real zeros are inside, conjugate pairs
    # with 0 < Im < eta are counted twice (found counts them so)
    pos = im[im > 1e-9 * max(w_max, 1.0)]
    eta = 0.5 * float(pos.min()) if pos.size else 1e-3 * w_max
    eta = min(eta, 1e-3 * w_max)
    rects = []
    for i in range(len(cuts) - 1):
        lo = -eta if i == 0 else cuts[i]
        rects.append((re_lo, re_hi, lo, cuts[i + 1]))
    return rects, eta


def _found_in(roots, rect, eta):
    x0, x1, y0, y1 = rect
    inside = (roots.real > x0) & (roots.real < x1) & (roots.imag >= max(y0, 0.0)) & \
        (roots.imag < y1)
    n = int(inside.sum())
    if y0 < 0:  # conjugates of roots with 0 < Im < eta
        n += int((inside & (roots.imag > 1e-12 * np.abs(roots)) & (roots.imag < -y0)).sum())
    return n


def _edge_clear(roots, x, scale, side):
    """Move a vertical edge at Re = x away from roots (to a tenth of the scale)."""
    for _ in range(50):
        if not np.any(np.abs(roots.real - x) < 0.02 * scale):
            return x
        x += side * 0.05 * scale
    return x


def deflated_search(logf, rect, known, w_max, k: int = 9):
    """New zeros in ``rect``: Muller on f(s) / prod (s - r) over the ``known`` zeros
    (deflation: the iteration cannot return to them) from a grid of starting points,
    then polished on f itself."""
    known = np.asarray(known, complex)

    def logd(s):
        s = np.atleast_1d(s)
        out = logf(s)
        if known.size:
            out = out - np.log(s[:, None] - known[None, :]).sum(axis=1)
        return out

    m = Z.muller(logd, _grid_seeds(rect, k), rtol=1e-10)
    cand = m.roots[m.converged & np.isfinite(m.roots)]
    if cand.size == 0:
        return cand
    if known.size:
        cand = cand[np.abs(cand[:, None] - known[None, :]).min(axis=1)
                    > 1e-6 * np.abs(cand)]
    return _refine(logf, cand, w_max) if cand.size else cand


def certify(logf, roots, w_max, rate=None, reseed=True, re_lo=None, re_hi=None,
            rounds: int = 3, logf_for=None, zeros: int = 0):
    """Counts on rectangles along the band; where a count exceeds the roots found, a
    deflated Muller search (:func:`deflated_search`) looks for the missing ones.

    ``logf_for(rect)``, when given, is the function counted on that rectangle (varying
    coefficients: the Magnus product with the segments its highest frequency needs,
    not those of the top of the band; an entire function of s like the other, within
    the Magnus error of it, and the rectangles' edges keep clear of the roots).

    ``zeros``: the multiplicity of the zero at s = 0 (module docstring): that many
    zeros are counted as found in the first rectangle and deflated in the searches, and
    lead the returned roots (``roots`` itself holds the others)."""
    roots = np.asarray(roots, complex)
    roots = roots[roots != 0]
    at0 = np.zeros(int(zeros), complex)

    def with0(r):
        return np.concatenate([at0, r]) if at0.size else r

    band = roots[(roots.imag >= 0) & (roots.imag <= w_max)]
    scale = max(w_max, 1.0)
    if re_lo is None:
        mn = float(band.real.min()) if band.size else -1.0
        re_lo = 1.3 * min(mn, 0.0) - 0.005 * scale
    if re_hi is None:
        re_hi = 0.005 * scale
    re_lo = _edge_clear(band, re_lo, abs(re_lo) + 0.005 * scale, -1.0)
    for _ in range(rounds + 1):
        band = with0(roots[(roots.imag >= 0) & (roots.imag <= w_max)])
        rects, eta = _rectangles(band, w_max, re_lo, re_hi)
        counts = [Z.argument_count(logf if logf_for is None else logf_for(r), r,
                                   rate=_near_roots_rate(rate, with0(roots), r))
                  for r in rects]
        found = [_found_in(with0(roots), r, eta) for r in rects]
        short = [r for r, c, f in zip(rects, counts, found, strict=True)
                 if c.certified and c.count > f]
        if not short or not reseed:
            break
        allr = with0(roots)
        new = np.concatenate([deflated_search(
            logf, r, allr[(allr.real > r[0]) & (allr.real < r[1])
                          & (allr.imag > r[2] - 0.1 * (r[3] - r[2]))
                          & (allr.imag < r[3] + 0.1 * (r[3] - r[2]))], w_max)
            for r in short])
        roots = Z.dedupe(np.concatenate([roots, new[new != 0]]))
    band = roots[(roots.imag >= 0) & (roots.imag <= w_max)]
    band = with0(band[np.argsort(band.imag, kind="stable")])
    return band, counts, found


def _near_roots_rate(rate, roots, rect):
    """``rate`` plus sum 1 / |s - r| over the known roots r in and near ``rect``: the
    part of |d log f / ds| = |sum 1 / (s - r) + ...| that the plant's bound (an average
    over the waves) does not see where an edge passes close to roots. Without it two
    roots a little apart near an edge (two branches' modes, a lossless strip a quarter
    of the smallest spacing wide) turn arg f by 2 pi between two first samples, which
    the unwrapping takes for 0 (the refined second pass then disagrees: uncertified)."""
    x0, x1, y0, y1 = rect
    pad = 0.1 * (y1 - y0)
    near = roots[(roots.real > x0 - pad) & (roots.real < x1 + pad)
                 & (roots.imag > y0 - pad) & (roots.imag < y1 + pad)]
    if near.size == 0:
        return rate
    # conjugates of roots just above the real axis count too (the first rectangle)
    near = np.concatenate([near, np.conj(near[(near.imag > 0) & (near.imag < pad)])])

    def out(s):
        s = np.atleast_1d(np.asarray(s, complex))
        extra = (1.0 / np.maximum(np.abs(s[:, None] - near[None, :]), 1e-300)).sum(axis=1)
        return extra if rate is None else np.asarray(rate(s), float) + extra

    return out


def roundoff(logf_other, roots) -> np.ndarray:
    """|r' - r| with r' the root of the same function evaluated another way (more
    segments): the round-off level of each root."""
    if roots.size == 0:
        return np.zeros(0)
    m = Z.muller(logf_other, roots, rtol=ROOT_RTOL, spread=1e-8, maxiter=20)
    return np.where(m.converged, np.abs(m.roots - roots), np.inf)


def _grid_seeds(rect, k: int = 7):
    x0, x1, y0, y1 = rect
    xs = np.linspace(x0, x1, k + 2)[1:-1]
    ys = np.linspace(max(y0, 0.0), y1, 3 * k + 2)[1:-1]
    return (xs[None, :] + 1j * ys[:, None]).ravel()


def _refine(logf, seeds, w_max):
    seeds = np.asarray(seeds, complex)
    seeds = seeds[seeds != 0]  # Muller's relative steps do not start at 0 (zeros there:
    if seeds.size == 0:        # zero_order, module docstring)
        return seeds
    m = Z.muller(logf, seeds, rtol=ROOT_RTOL)
    r = m.roots[m.converged & np.isfinite(m.roots)]
    r = np.where(np.abs(r.imag) < 1e-12 * np.abs(r), r.real + 0j, r)
    r = np.where(r.imag < 0, np.conj(r), r)
    r = Z.dedupe(r[(r.imag <= 1.05 * w_max)])
    return r


def axis_roots(P: ExactPlant, w_max: float, segments=None, points: int | None = None):
    """Lossless plant: the zeros of chi(jw) in (0, w_max] by sign changes of the real
    function chi(jw) / prod |det R_k| and the Illinois method (w > 0: the zeros at s = 0
    are :meth:`~phsdesign.plant.exact.ExactPlant.zero_order`'s). The grid: uniform with
    about 8 points per turn of the phase bound, geometric below its first step, and
    refined about each minimum of |chi| that may hide two close zeros
    (:func:`~phsdesign.analysis.zeros.hidden_pairs`)."""
    def g(w):
        return P.char_normalized(1j * np.atleast_1d(w), segments).real

    rate = float(P.phase_rate(np.array([1j * w_max]))[0]) * w_max
    n = points or int(min(max(2000, 8 * rate), 400_000))
    # below the first step, geometric down to a thousandth of it: a heavy end body
    # pulls the lowest mode far below the spacing of the others
    grid = np.concatenate([np.geomspace(1e-3 * w_max / n, w_max / n, LOW_POINTS)[:-1],
                           np.linspace(w_max / n, w_max, n)])
    v = g(grid)
    # two zeros closer than the step (the modes of two branches, or of a body and the
    # beam, nearly crossing) give no sign change: the cells about each suspicious
    # minimum of |chi| are sampled again, finer, a few levels deep
    for _ in range(PAIR_DEPTH):
        idx = Z.hidden_pairs(grid, v)
        if idx.size == 0:
            break
        fine = np.concatenate([np.linspace(grid[i - 1], grid[i + 1], PAIR_POINTS + 2)[1:-1]
                               for i in idx])
        fine = np.setdiff1d(fine, grid)
        grid = np.concatenate([grid, fine])
        v = np.concatenate([v, g(fine)])
        order = np.argsort(grid, kind="stable")
        grid, v = grid[order], v[order]
    return Z.bracket_real(g, grid, values=v)


def _axis_real(P: ExactPlant, w_max: float) -> bool:
    """chi(jw) real on the imaginary axis up to w_max (the sign-change route applies)."""
    if not P.lossless:
        return False
    w = np.geomspace(1e-3 * w_max, w_max, 7)
    v = P.char_normalized(1j * w)
    return bool(np.all(np.abs(v.imag) <= 1e-9 * np.maximum(np.abs(v), 1e-300)))


def plant_spectrum(P: ExactPlant, w_max: float, seeds=None, steps: int = 8) -> ZeroSet:
    """The exact open-loop eigenvalues with Im in [0, w_max], certified (module
    docstring). For varying coefficients the roots at K and 2K segments are
    extrapolated (16 l_2K - l_K) / 15 with the estimate |l_2K - l_K| / 15."""
    t0 = time.perf_counter()
    k0 = P.zero_order()
    if P.constant:
        roots, counts, found, method = _plant_roots(P, w_max, None, seeds, steps)
        P2 = P.with_split(2)
        est = np.zeros(roots.size)
        nz = roots != 0
        est[nz] = roundoff(lambda s: P2.log_char(s), roots[nz])
    else:
        K = P.band_segments(w_max)
        # the roots at K only serve the extrapolation: the count is made once, at 2K
        r1, *_ = _plant_roots(P, w_max, K, seeds, steps, count=False)
        r2, counts, found, method = _plant_roots(P, w_max, 2 * K, r1, steps)
        at0, r2 = r2[r2 == 0], r2[r2 != 0]
        # a root the count added at 2K gets its K partner from itself
        near = np.array([np.abs(r1 - z).min() if r1.size else np.inf for z in r2])
        lone = r2[near > 1e-6 * np.maximum(np.abs(r2), 1.0)]
        if lone.size:
            extra = _refine(_deflated(lambda s: P.log_char(s, K), k0), lone, 1.1 * w_max)
            r1 = np.concatenate([r1, extra])
        r1m = np.array([r1[np.argmin(np.abs(r1 - z))] if r1.size else np.nan for z in r2])
        roots = np.concatenate([at0, (RICHARDSON * r2 - r1m) / (RICHARDSON - 1.0)])
        est = np.concatenate([np.zeros(at0.size), np.abs(r2 - r1m) / (RICHARDSON - 1.0)])
        method += f", Magnus K = {K} and {2 * K} + Richardson"
    return ZeroSet(roots, counts, found, w_max, method, est, time.perf_counter() - t0,
                   zeros=int(np.count_nonzero(roots == 0)))


def _deflated(logf, k0: int):
    """log (f(s) / s^k0): the function without its zeros at s = 0 (root searches)."""
    if not k0:
        return logf
    return lambda s: logf(s) - k0 * np.log(np.atleast_1d(np.asarray(s, complex)))


def _with_zeros(rate, k0: int):
    """A phase-rate bound with the zeros at 0 added (|d log s^k0 / ds| = k0 / |s|)."""
    if not k0:
        return rate
    return lambda s: rate(s) + k0 / np.maximum(np.abs(np.atleast_1d(s)), 1e-300)


def _plant_roots(P, w_max, segments, seeds, steps, count: bool = True):
    """Roots with Im in [0, w_max] at ``segments`` (None: constant coefficients); with
    ``count``, certified by :func:`certify` (which may add roots; the zeros at s = 0
    lead the roots it returns). Without ``count``: the roots other than 0."""
    k0 = P.zero_order()

    def logf(s):
        return P.log_char(s, segments)

    rate = _with_zeros(P.phase_rate, k0)

    if _axis_real(P, w_max):
        roots = 1j * axis_roots(P, w_max, segments)
        method = "sign changes of chi(jw) (Illinois)"
        # the roots lie on the axis: a strip a quarter of their smallest spacing wide
        im = np.sort(roots.imag)
        gap = float(np.diff(np.concatenate([[0.0], im])).min()) if im.size else w_max
        re_lo, re_hi = -0.25 * gap, 0.25 * gap
    else:
        method = "Muller (damping homotopy from the lossless roots)"
        if seeds is None:
            L = P.scaled(0.0)
            if _axis_real(L, w_max):
                roots = 1j * axis_roots(L, 1.1 * w_max, segments)
            else:
                roots = np.asarray(_discrete_seeds(P, w_max), complex)
                roots = roots[np.abs(roots) > 1e-9 * w_max]
            # zeros at 0 of the lossless plant that damping moves (a viscous force on a
            # rigid motion): seeded just left of 0, on chi / s^k deflated by the rest
            moved = max(L.zero_order() - k0, 0)
            roots = np.concatenate([roots, -1e-3 * w_max * (1.0 + np.arange(moved))
                                    + 1e-6j * w_max])
            for a in np.linspace(0.0, 1.0, steps + 1)[1:]:
                Pa = P.scaled(a)
                roots = _refine(_deflated(lambda s, Pa=Pa: Pa.log_char(s, segments),
                                          Pa.zero_order()), roots, 1.1 * w_max)
        else:
            roots = _refine(_deflated(logf, k0), np.asarray(seeds, complex), 1.1 * w_max)
        re_lo = re_hi = None

    if not count:
        return roots, None, None, method
    roots, counts, found = certify(logf, roots, w_max, rate=rate, re_lo=re_lo, re_hi=re_hi,
                                   logf_for=_segments_for(P, w_max, segments,
                                                          lambda K: (lambda s: P.log_char(s, K))),
                                   zeros=k0)
    return roots, counts, found, method


def _segments_for(P: ExactPlant, w_max: float, segments, make):
    """For :func:`certify`'s ``logf_for``: ``make(K)`` with the Magnus segments of a
    rectangle, ``segments`` scaled by the segments its top edge needs over those of the
    band's top (never more than ``segments``); None for constant coefficients."""
    if segments is None or P.constant:
        return None
    top = P.band_segments(w_max)

    def logf_for(rect):
        x0, x1, _, y1 = rect
        need = P.base_segments(np.array([x0 + 1j * y1, x1 + 1j * y1]))
        K = int(min(segments, max(1, np.ceil(segments * need / top))))
        return make(K)

    return logf_for


def _discrete_seeds(P: ExactPlant, w_max: float):
    """Eigenvalues of a discretization fine enough at w_max (k h <= 0.5): the staggered
    grid for the paper's boundary, linear finite elements for the others."""
    from ..plant import galerkin
    from ..plant.discretize import discretize

    k = np.abs(np.linalg.eigvals(P.M(np.array([1j * w_max]), [0.5 * (P.a + P.b)])[0, 0]).imag)
    N = int(min(max(20, np.ceil(k.max() * P.length / 0.5)), 600))
    pde = P.source_pde
    if pde.name == "euler_bernoulli":
        from ..plant import hermite

        A = hermite.discretize(pde, 2 * ((N + 1) // 2), method="fem", degree=2).A
    else:
        A = (discretize(pde, N) if pde.paper_boundary else
             galerkin.discretize(pde, N, method="fem", degree=1)).A
    ev = np.linalg.eigvals(A.toarray() if hasattr(A, "toarray") else A)
    return ev[(ev.imag >= 0) & (ev.imag <= 1.1 * w_max)]


def controller_eig(ctrl: Controller):
    """(eigenvalues, eigenvectors) of A_c: the controller's poles and the modal basis of
    its frequency response, computed once per controller."""
    if ctrl.n == 0:
        return np.zeros(0, complex), np.zeros((0, 0), complex)
    return np.linalg.eig(ctrl.Ac)


def controller_response(ctrl: Controller, probe, eig=None) -> FrequencyResponse:
    """G_c(s) = C_c (sI - A_c)^-1 B_y + D_c (modal, checked at ``probe``)."""
    lam, V = controller_eig(ctrl) if eig is None else eig
    return FrequencyResponse(ctrl.Ac, ctrl.By, ctrl.Cc, ctrl.Dc, probe=probe,
                             lam=lam if ctrl.n else None, V=V if ctrl.n else None)


def closed_loop_poles(P: ExactPlant, ctrl: Controller, w_max: float, seeds=(),
                      open_loop: np.ndarray | None = None, eig=None) -> ZeroSet:
    """The closed-loop poles of the PDE with ``ctrl`` with Im in [0, w_max], certified.
    Seeds: ``seeds`` (refined closed loops), the exact open-loop spectrum (``open_loop``,
    computed when not given) and the controller's poles. ``eig``: the controller's
    :func:`controller_eig`, when known."""
    t0 = time.perf_counter()
    if ctrl.discrete:
        raise ConfigError("controller", "a continuous controller (the exact loop is "
                          "continuous-time; for sampled data use phsdesign digital)",
                          f"dt = {ctrl.dt}")
    eig = controller_eig(ctrl) if eig is None else eig
    lam_c = eig[0]
    fr = controller_response(ctrl, [1j * w_max * 1e-3, 1j * w_max,
                                    -0.01 * w_max + 0.5j * w_max], eig)
    seg = None if P.constant else 2 * P.base_segments(np.array([1j * w_max]))
    k0 = closed_zero_order(P, ctrl, fr, lam_c)

    def logf(s):
        return P.log_char_closed(s, fr, lam_c, seg)

    def rate(s):
        s = np.atleast_1d(s)
        r = P.phase_rate(s)
        if lam_c.size:
            r = r + (1.0 / np.maximum(np.abs(s[:, None] - lam_c[None, :]), 1e-300)).sum(1)
        return r

    ol = plant_spectrum(P, 1.1 * w_max).roots if open_loop is None else open_loop
    sd = [np.asarray(seeds, complex).ravel(), ol, lam_c * (1 + 1e-7) + 1e-7j * np.abs(lam_c)]
    sd = np.concatenate(sd)
    sd = sd[(sd.imag >= -1e-9 * np.abs(sd)) & (sd.imag <= 1.1 * w_max)]
    if np.any(ol == 0):  # the open loop's zeros at 0 (rigid motions): just left of 0
        sd = np.concatenate([sd, -1e-3 * w_max * (1.0 + np.arange(int(np.sum(ol == 0))))
                             + 1e-6j * w_max])
    roots = _refine(_deflated(logf, k0), sd, w_max)
    roots, counts, found = certify(logf, roots, w_max, rate=_with_zeros(rate, k0),
                                   logf_for=_segments_for(
        P, w_max, seg, lambda K: (lambda s: P.log_char_closed(s, fr, lam_c, K))), zeros=k0)
    method = "Muller from refined closed loops, exact open-loop roots and controller poles"
    P2 = P.with_split(2)
    est = np.zeros(roots.size)
    nz = roots != 0
    est[nz] = roundoff(lambda s: P2.log_char_closed(s, fr, lam_c,
                                                    None if seg is None else 2 * seg),
                       roots[nz])
    return ZeroSet(roots, counts, found, w_max, method, est, time.perf_counter() - t0,
                   zeros=int(np.count_nonzero(roots == 0)))


def closed_zero_order(P: ExactPlant, ctrl: Controller, fr, lam_c) -> int:
    """The closed loop's eigenvalues at s = 0 (say a rigid motion the controller leaves
    alone): :meth:`~phsdesign.plant.exact.ExactPlant.zero_order` with the rows
    B + E G_c(0) C. 0 when the controller itself has a pole at 0 (G_c(0) is infinite;
    a closed-loop zero there is then left to the counts, which find it missing)."""
    if lam_c.size and np.min(np.abs(lam_c)) == 0:
        return 0
    with np.errstate(all="ignore"):
        Gc0 = np.asarray(fr(np.zeros(1, complex)))[0]
    if not np.all(np.isfinite(Gc0)):
        return 0
    return P.zero_order(Gc0)


#: A decay law is a fit that means something only on this many poles at least, over a
#: frequency range of at least DECAY_MIN_RATIO (a power law over fewer, or over less than
#: an octave, is any curve).
DECAY_MIN_POLES = 20
DECAY_MIN_RATIO = 2.0


def decay_law(poles: np.ndarray, w_lo: float, bins: int = 8, lossless: bool = True
              ) -> dict | None:
    """Fit |Re lambda| = c w^-p to the closed-loop poles with Im >= w_lo: to the envelope
    (largest |Re| per logarithmic bin) and to all of them (least squares in log-log).

    ``meaningful`` says whether the fit is a decay law at all, ``reason`` why not: it
    needs DECAY_MIN_POLES poles over DECAY_MIN_RATIO in frequency, a positive p (the
    damping decays), and a lossless plant (a damped plant's poles have a damping floor
    of their own, whatever the controller does)."""
    p = poles[(poles.imag >= w_lo) & (poles.real < 0)]
    if p.size < 4:
        return None
    w, d = p.imag, -p.real
    edges = np.geomspace(w.min(), w.max() * (1 + 1e-12), bins + 1)
    env_w, env_d = [], []
    for lo, hi in itertools.pairwise(edges):
        k = (w >= lo) & (w < hi)
        if k.any():
            j = np.argmax(np.where(k, d, -np.inf))
            env_w.append(w[j])
            env_d.append(d[j])

    def fit(x, y):
        A = np.column_stack([np.ones(len(x)), -np.log(x)])
        coef, *_ = np.linalg.lstsq(A, np.log(y), rcond=None)
        res = np.log(y) - A @ coef
        return {"c": float(np.exp(coef[0])), "p": float(coef[1]),
                "spread_decades": float(np.std(res) / np.log(10)), "points": len(x)}

    out = {"w_range": [float(w.min()), float(w.max())], "all": fit(w, d)}
    if len(env_w) >= 3:
        out["envelope"] = fit(np.array(env_w), np.array(env_d))
        out["envelope_points"] = [[float(a), float(b)] for a, b in zip(env_w, env_d, strict=False)]
    out.update({k: v for k, v in (out.get("envelope") or out["all"]).items()
                if k in ("c", "p")})
    out["least_damped"] = {"real": float(p[np.argmin(d)].real),
                           "imag": float(p[np.argmin(d)].imag)}
    why = []
    if len(w) < DECAY_MIN_POLES or w.max() < DECAY_MIN_RATIO * w.min():
        why.append(f"{len(w)} poles over {w.min():.3g}..{w.max():.3g} rad/s (a fit needs "
                   f"{DECAY_MIN_POLES} over a factor {DECAY_MIN_RATIO:g})")
    if out["p"] <= 0:
        why.append(f"|Re lambda| does not decay (exponent {-out['p']:+.2f})")
    if not lossless:
        why.append("the plant is damped: its poles have a damping floor of their own")
    out["meaningful"] = not why
    out["reason"] = "; ".join(why) or None
    return out


def pde_loop(P: ExactPlant, ctrl: Controller, band: float, w_design: float, seeds=(),
             open_loop=None, eig=None):
    """The certified closed-loop PDE poles below ``band`` and their decay law, fitted
    above 1.25 times the larger of the design model's and the controller's largest
    frequency (or on the upper half of the band when that leaves too little)."""
    eig = controller_eig(ctrl) if eig is None else eig
    cl = closed_loop_poles(P, ctrl, band, seeds, open_loop, eig)
    w_ctrl = float(np.abs(eig[0].imag).max(initial=0.0))
    w_fit = 1.25 * max(w_design, w_ctrl)
    return cl, decay_law(cl.roots, w_fit if band > 1.5 * w_fit else band / 2,
                         lossless=bool(getattr(P, "lossless", True)))


def abscissa_bound(cl: ZeroSet) -> float:
    """max (Re lambda + its error estimate) over the zeros of ``cl``: the abscissa in
    the band that the roots prove (inf where a root has no finite estimate; -inf for
    no roots). A verdict "stable in the band" needs it below 0."""
    r = cl.roots
    if r.size == 0:
        return float("-inf")
    est = (np.zeros(r.size) if cl.error_estimate is None
           else np.asarray(cl.error_estimate, float))
    est = np.where(np.isfinite(est), est, np.inf)
    return float(np.max(r.real + est))


def pde_loop_summary(cl: ZeroSet, decay: dict | None, lowest: int = 10) -> dict:
    """The part of a verify result that ``verify --exact`` adds."""
    r = cl.roots
    low = r[np.argsort(r.imag)][:lowest]
    j = int(np.argmax(r.real)) if r.size else None
    est = None if j is None or cl.error_estimate is None else float(cl.error_estimate[j])
    return {"band": cl.w_max, "certified": cl.certified, "region": cl.region,
            "count": int(r.size), "lowest_poles": [[z.real, z.imag] for z in low],
            "abscissa_in_band": float(r.real.max()) if r.size else None,
            "abscissa_error_estimate": est,
            "abscissa_bound": abscissa_bound(cl) if r.size else None,
            "stable_in_band": bool(cl.certified and abscissa_bound(cl) < 0),
            "decay_law": decay, "seconds": cl.seconds}


# ------------------------------------------------------------------ cost of the spectra
# (here, below both exact and verify, which refuse a band by it: exact imports verify)
#: Default band: this many times the design model's largest eigenfrequency.
BAND_FACTOR = 5.0
#: Seconds per PDE root of the certified spectra (design 1: 181 open-loop and 221
#: closed-loop roots in 4.4 s).
SECONDS_PER_ROOT = 0.012


def weyl_count(pde, band: float) -> float:
    """Modes of the PDE below ``band`` by Weyl's law: w l / (pi c) per (strain, momentum)
    pair, c = sqrt(L_q L_p) at the domain's midpoint (181 for the beam at 2.8e6 rad/s)."""
    a, b = pde.domain
    zm = np.array([0.5 * (a + b)])
    return float(sum(band * (b - a) / (np.pi * np.sqrt(pde.L_at(q, zm)[0] * pde.L_at(p, zm)[0]))
                     for q, p in pde.pairs))


#: Varying coefficients: seconds per Magnus step (one point, one segment: its
#: exponential, product and re-orthonormalization), by the size n of M; measured with
#: ``ExactPlant.work`` (2.0e-6 s on the general string, 1.3e-5 s on a tapered beam).
#: Other sizes scale as n^3 from n = 4.
SECONDS_PER_STEP = {2: 2.2e-6, 4: 1.4e-5}
#: Magnus steps of one certified spectrum: K (the segments at the band's top) times
#: STEPS_PER_ROOT per root plus STEPS_MIN (the counts' minimum samples), measured 200-300
#: per root on the general string (bands 100-500 rad/s) and 6e5 at 15 roots, K = 49, on
#: the tapered beam.
STEPS_PER_ROOT = 300
STEPS_MIN = 5000
#: Magnus steps of the frequency response per point and per segment it needs (the
#: Richardson levels K, 2K, 4K, ...): measured 15 (general string) to 30 (tapered beam).
FREQUENCY_STEPS = 25
#: Constant coefficients: the frequency response propagates each point over its growth
#: segments (exp(kappa h) <= e^2, kappa the largest |Re| of M's eigenvalues: about
#: LINE w l / c along s = w (j + LINE)), all points in step, so it costs a per-step
#: overhead times the most segments any point needs plus a cost per point-segment, by
#: the size n of M (measured: the string, n = 2, 3e-5 and 1.3e-7 s, 2.4 s for 2000
#: points with up to 25000 segments; the beam, n = 4, 4e-5 and 3.5e-7 s, 19 s for 2000
#: points with up to 65000).
RESPONSE_SECONDS = {2: (3e-5, 1.3e-7), 4: (4e-5, 3.5e-7)}
#: Most segments the exact plant may need at one frequency (a response point, or the
#: top of a band): round-off grows like segments x eps (2e-9 here), and beyond the
#: counts overflow. It bounds --omega, --line and --band (:func:`max_frequency`).
MAX_RESPONSE_SEGMENTS = 1e7


def response_segments(P, s) -> np.ndarray:
    """Segments the exact plant needs at the points ``s`` (float, not capped: inf where
    M overflows): the growth rule exp(kappa h) <= GROWTH and, for varying coefficients,
    the Magnus step's |mu| h <= 1 (:meth:`~phsdesign.plant.exact.ExactPlant.
    segments_each` before its cap)."""
    from ..plant.exact import GROWTH

    s = np.atleast_1d(np.asarray(s, complex))
    zs = [0.5 * (P.a + P.b)] if P.constant else np.linspace(P.a, P.b, 17)
    with np.errstate(all="ignore"):
        M = P.M(s, zs)
        bad = ~np.all(np.isfinite(M), axis=(1, 2, 3))
        M = np.where(np.isfinite(M), M, 0.0)
        mu = np.linalg.eigvals(M).reshape(s.size, -1)
        K = np.maximum(1.0, np.ceil(np.abs(mu.real).max(axis=1) * P.length / np.log(GROWTH)))
        if P.constant:
            K = K * P.split
        else:
            K = np.maximum(K, np.ceil(np.abs(mu).max(axis=1) * P.length))
    return np.where(bad | ~np.isfinite(K), np.inf, K)


def max_frequency(P, direction: complex, cap: float = MAX_RESPONSE_SEGMENTS) -> float:
    """The largest w for which the point w * ``direction`` needs at most ``cap``
    segments (:func:`response_segments`; they grow with w), by bisection in log w."""
    lo, hi = -300.0, 300.0
    if response_segments(P, 10.0 ** hi * direction)[0] <= cap:
        return 10.0 ** hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if response_segments(P, 10.0 ** mid * direction)[0] <= cap:
            lo = mid
        else:
            hi = mid
    return float(10.0 ** lo)


def check_band_segments(P, band: float, key: str):
    """Refuse (ConfigError naming ``key``) a band whose top, the corner -0.01 w + j w of
    its last rectangle, needs more than MAX_RESPONSE_SEGMENTS segments of the exact
    plant (applies with --force too: beyond it the numbers are round-off)."""
    d = -0.01 + 1j
    if not response_segments(P, band * d)[0] <= MAX_RESPONSE_SEGMENTS:
        raise ConfigError(key, f"a band up to {max_frequency(P, d):.4g} rad/s (above, "
                          f"the exact plant needs more than {MAX_RESPONSE_SEGMENTS:.0e} "
                          "segments at its top: round-off past 2e-9, counts that "
                          "overflow)", f"{band:.4g} rad/s")


#: --omega starts at most this factor below the design model's lowest mode: below it
#: G(s) is its static limit to (w / w_1)^2 < 1e-12, and its magnitude underflows
#: (relative errors of 1e289 at 1e-300 rad/s).
OMEGA_FLOOR = 1e-6


def check_frequencies(P, omega, line: float, band: float, w_lowest: float | None = None,
                      omega_key: str = "--omega"):
    """Refuse (ConfigError) a frequency response or a band whose top needs more than
    MAX_RESPONSE_SEGMENTS segments of the exact plant: --band at its corner
    -0.01 w + j w, --omega along s = w (j + line) (and on the axis for a lossless
    plant's port check), and an --omega that starts more than 1 / OMEGA_FLOOR below
    the lowest mode ``w_lowest``. The message gives the admissible frequencies.
    ``omega_key``: the option to name for the response (the band's, when --omega is
    its default)."""
    check_band_segments(P, band, "--band")
    w_top, w_bottom = float(np.max(omega)), float(np.min(omega))
    dirs = [(1j + line, f"along s = w (j + {line:g})")]
    if P.lossless:
        dirs.append((1j, "on the imaginary axis (the port check)"))
    for d, where in dirs:
        if not response_segments(P, w_top * d)[0] <= MAX_RESPONSE_SEGMENTS:
            w_max = max_frequency(P, d)
            raise ConfigError(omega_key, f"frequencies up to {w_max:.6g} rad/s {where}: "
                              f"above, the exact plant needs more than "
                              f"{MAX_RESPONSE_SEGMENTS:.0e} segments at a point (its "
                              "round-off, segments x eps, passes 2e-9, and the counts "
                              "overflow)", f"a top frequency of {w_top:.4g} rad/s"
                              + (f" with --line {line:g}" if d != 1j else ""))
    if w_lowest is not None and w_lowest > 0 and w_bottom < OMEGA_FLOOR * w_lowest:
        raise ConfigError(omega_key, f"frequencies from {OMEGA_FLOOR * w_lowest:.4g} rad/s "
                          f"({OMEGA_FLOOR:g} times the lowest mode, {w_lowest:.4g} rad/s: "
                          "below, G is its static limit to 1e-12 and its magnitude "
                          "underflows)", f"a lowest frequency of {w_bottom:.4g} rad/s")


def response_seconds(P, s) -> float:
    """Seconds of the constant-coefficient frequency response at the points ``s``
    (:data:`RESPONSE_SECONDS`)."""
    s = np.atleast_1d(np.asarray(s, complex))
    idx = np.unique(np.linspace(0, s.size - 1, min(s.size, 200)).round().astype(int))
    K = response_segments(P, s[idx])
    if not np.all(np.isfinite(K)):
        return float("inf")
    a, b = RESPONSE_SECONDS.get(P.n, tuple(c * (P.n / 4.0) ** 3
                                           for c in RESPONSE_SECONDS[4]))
    return float(a * K.max() + b * K.mean() * s.size)


def estimate_seconds(P, band: float, omega=None, line: float = 0.05,
                     closed_loop: bool = False) -> dict:
    """Time of ``exact``'s PDE computations from the model of the work they do.

    Constant coefficients: Weyl's count of the roots of each spectrum (measured:
    design 1's default band, 181 open-loop and 221 closed-loop roots, 4.4 s), and the
    frequency response's growth segments (:func:`response_seconds`: along the line and,
    for a lossless plant, on the axis). Varying coefficients: the Magnus steps of the
    spectra (K segments at the band's top, :data:`STEPS_PER_ROOT` per root,
    :data:`STEPS_MIN`) and of the frequency response (each point's segments times
    :data:`FREQUENCY_STEPS`), times :data:`SECONDS_PER_STEP`. Returns seconds (with the
    frequency response's part, ``response_seconds``) and, for varying coefficients, the
    predicted steps (``exact`` reports the steps it did).
    """
    roots = weyl_count(P.pde, band)
    loops = 2.0 if closed_loop else 1.0
    if P.constant:
        fr = 0.0
        if omega is not None:
            w = np.asarray(omega, float)
            fr = response_seconds(P, w * (1j + line))
            if P.lossless:
                fr += response_seconds(P, 1j * w)
        return {"seconds": 1.0 + SECONDS_PER_ROOT * loops * roots + fr, "steps": None,
                "response_seconds": fr}
    K = P.band_segments(band)
    steps = loops * K * (STEPS_PER_ROOT * roots + STEPS_MIN)
    fr_steps = 0.0
    if omega is not None:
        w = np.asarray(omega, float)
        # the segments of a thinned set of points, scaled to all of them
        idx = np.unique(np.linspace(0, w.size - 1, min(w.size, 200)).round().astype(int))
        fr_steps = FREQUENCY_STEPS * float(P.segments_each(w[idx] * (1j + line)).mean()) \
            * w.size
    per = SECONDS_PER_STEP.get(P.n, SECONDS_PER_STEP[4] * (P.n / 4.0) ** 3)
    return {"seconds": 1.0 + per * (steps + fr_steps), "steps": float(steps + fr_steps),
            "response_seconds": per * fr_steps}


def check_band(band: float, w_design: float, key: str, force: bool = False,
               plant=None, omega=None, closed_loop: bool = True):
    """Refuse a band whose certified spectra would take too long (limits.check), by
    :func:`estimate_seconds` on the exact ``plant``, else from the band relative to the
    default. Returns the estimate."""
    from .. import limits

    est = ({"seconds": 5.0 * band / (BAND_FACTOR * w_design), "steps": None}
           if plant is None else estimate_seconds(plant, band, omega, closed_loop=closed_loop))
    limits.check(limits.Estimate(f"the exact spectra up to {band:.3g} rad/s", 200e6,
                                 est["seconds"]), key, force)
    return est
