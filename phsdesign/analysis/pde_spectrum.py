"""Certified spectra of the PDE itself: the open-loop eigenvalues of
:class:`~phsdesign.plant.exact.ExactPlant` and the closed-loop poles with a controller.

- Open loop. Lossless plants: chi(jw) is real
  (:meth:`~phsdesign.plant.exact.ExactPlant.char_normalized`), and its sign changes on a
  grid are refined by the Illinois method to 1e-14 relative. Damped plants: the lossless
  roots are followed by Muller's method while the damping grows from 0 to its value (a
  homotopy in 8 steps). Varying coefficients: roots at K and 2K Magnus segments,
  extrapolated; the search over the band runs once, at K / COARSE, its roots are
  refined at K (where they are counted) and those at 2K next to them.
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

Long searches report their progress (:func:`progress`);
:func:`phsdesign.analysis.spectrum_cost.estimate_seconds` says beforehand what they will
cost.

:mod:`phsdesign.analysis.exact` (the ``exact`` command) and ``verify --exact`` use this.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..controller import Controller
from ..errors import ConfigError
from ..numerics import FrequencyResponse
from ..plant.exact import RICHARDSON, ExactPlant
from . import zeros as Z
from .spectrum_cost import closed_loop_work, open_loop_work, root_count
from .spectrum_plan import CHUNK, COARSE, LOW_POINTS, coarse_segments

#: Muller tolerance (relative step).
ROOT_RTOL = 1e-13
#: :func:`axis_roots`: points of each finer pass about a suspicious minimum of
#: |chi(jw)| and the passes.
PAIR_POINTS = 64
PAIR_DEPTH = 3


# ------------------------------------------------------------------ progress of a search
#: Seconds between two progress lines of a long search, and before the first (a
#: search that ends sooner prints none).
PROGRESS_SECONDS = 5.0
_progress_log = logging.getLogger("phsdesign.progress")
#: The running search's :class:`Heartbeat` (None: none, or nobody listens).
_beat = None


class Heartbeat:
    """Progress of a long search: from a background thread, every PROGRESS_SECONDS a
    line ``exact open loop: 40 % (counting: rectangle 3 of 9), 35 s elapsed, about
    50 s left`` through the ``phsdesign.progress`` logger (the CLI's handler prints its
    INFO lines on stderr, terminal or not, with --json too, and none with --quiet; a
    library caller sees them only if it configures logging). The fraction is the
    segment steps done (``ExactPlant.work``) over those
    :func:`~phsdesign.analysis.spectrum_cost.work_model` predicts; the stage in
    parentheses is what the search does now (:func:`_stage`)."""

    def __init__(self, label: str, P, total: float):
        self.label, self.P = label, P
        self.total = max(float(total), 1.0) if np.isfinite(total) else None
        self.stage = "starting"
        self.prefix = ""
        self.w0 = P.work[0]
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._lock = threading.Lock()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        head = f"{self.label}: "
        tail = f", {elapsed:.0f} s elapsed"
        if self.total is None:
            return head + self.stage + tail
        f = (self.P.work[0] - self.w0) / self.total
        if f >= 1.0:
            return head + f"past its estimate ({self.stage})" + tail
        left = elapsed * (1.0 - f) / f if f > 0 else None
        return (head + f"{100 * f:.0f} % ({self.stage})" + tail
                + (f", about {left:.0f} s left" if left is not None else ""))

    def _run(self):
        while not self._stop.wait(PROGRESS_SECONDS):
            with self._lock:
                if self._stop.is_set():
                    return
                _progress_log.info(self.line())

    def stop(self):
        """No line after this returns (one being written finishes first)."""
        self._stop.set()
        with self._lock:
            pass


@contextlib.contextmanager
def progress(label: str, P, total):
    """A :class:`Heartbeat` for the search in the block, ``total`` its predicted
    segment steps (or a callable giving them: only called when someone listens).
    Inside another search's block it only lends that one its stages."""
    global _beat
    if _beat is not None or not _progress_log.isEnabledFor(logging.INFO):
        yield
        return
    try:
        total = float(total() if callable(total) else total)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        total = float("nan")  # no prediction: the lines say what is done, not how much
    beat = Heartbeat(label, P, total)
    _beat = beat
    threading.Thread(target=beat._run, name="phsdesign-progress", daemon=True).start()
    try:
        yield
    finally:
        _beat = None
        beat.stop()


def _stage(text: str, prefix: str | None = None):
    """What the running search does now (the parentheses of its progress lines), and
    with ``prefix`` what it does it with (kept until the next prefix)."""
    if _beat is not None:
        if prefix is not None:
            _beat.prefix = prefix
        _beat.stage = f"{_beat.prefix}: {text}" if _beat.prefix else text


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
    #: the left end of the region (:func:`analytic_left`), or None; how many roots the
    #: search found left of it, beyond the region, and left out
    re_min: float | None = None
    left_out: int = 0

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
                "zero_roots": int(self.zeros), "seconds": self.seconds,
                **({"left_of_region": {"re_min": self.re_min, "roots": self.left_out}}
                   if self.re_min is not None else {})}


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


def axis_strip(im):
    """For :func:`certify`'s ``strip``, roots on the imaginary axis at ``im`` (sorted):
    a rectangle's half-width is a quarter of the smallest spacing of the roots in it
    and of its neighbours on either side (the first one's: also its distance to 0).
    The vertical edges pass each root at that distance, and a root turns arg f by
    about pi along an edge within a few times that distance of it, which the first
    samples resolve in proportion to log(height / distance): a strip as wide as the
    spacing where the rectangle is, rather than the band's smallest one, halves the
    samples of a band whose roots are far apart but for a few (the tapered beam's
    lowest mode, a quarter of the spacing from 0)."""
    im = np.asarray(im, float)

    def out(y0, y1):
        lo = int(np.searchsorted(im, max(y0, 0.0)))
        hi = int(np.searchsorted(im, y1))
        pts = im[max(lo - 1, 0):hi + 1]
        if y0 <= 0.0:
            pts = np.concatenate([[0.0], pts])
        gap = float(np.diff(pts).min()) if pts.size > 1 else float(y1 - max(y0, 0.0))
        return -0.25 * gap, 0.25 * gap

    return out


def certify(logf, roots, w_max, rate=None, reseed=True, re_lo=None, re_hi=None,
            rounds: int = 3, logf_for=None, zeros: int = 0, strip=None, re_min=None):
    """Counts on rectangles along the band; where a count exceeds the roots found, a
    deflated Muller search (:func:`deflated_search`) looks for the missing ones.

    ``logf_for(rect)``, when given, is the function counted on that rectangle (varying
    coefficients: the Magnus product with the segments its highest frequency needs,
    not those of the top of the band; an entire function of s like the other, within
    the Magnus error of it, and the rectangles' edges keep clear of the roots).

    ``zeros``: the multiplicity of the zero at s = 0 (module docstring): that many
    zeros are counted as found in the first rectangle and deflated in the searches, and
    lead the returned roots (``roots`` itself holds the others).

    ``strip(y0, y1)``, when given, is the (re_lo, re_hi) of the rectangle from Im y0 to
    y1 instead of the common ones (roots on the axis: :func:`axis_strip`).

    ``re_min``, when given, is the left end of the region where ``logf`` is analytic
    (:func:`analytic_left`: a Kelvin-Voigt plant's chi has a pole at s = -1/tau): no
    rectangle reaches past it, and roots left of it are left out of the result (Muller
    seeded by a refined model's overdamped modes lands there, at -8e8 for a tapered
    beam with tau = 1e-7 s: a rectangle out to there crossed the pole, and its 1e9-long
    edges took 1e5 samples each). :func:`left_of` counts them."""
    roots = np.asarray(roots, complex)
    roots = roots[roots != 0]
    if re_min is not None:
        roots = roots[roots.real > re_min]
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
    if re_min is not None and re_lo < re_min:  # clear of the roots towards the right
        re_lo = _edge_clear(band, re_min, 0.1 * abs(re_min), 1.0)
        roots = roots[roots.real > re_lo]  # those it passed are outside the region too
    else:
        re_lo = _edge_clear(band, re_lo, abs(re_lo) + 0.005 * scale, -1.0)
    for again in range(rounds + 1):
        band = with0(roots[(roots.imag >= 0) & (roots.imag <= w_max)])
        rects, eta = _rectangles(band, w_max, re_lo, re_hi)
        if strip is not None:
            rects = [(*strip(y0, y1), y0, y1) for _, _, y0, y1 in rects]
        counts = []
        for i, r in enumerate(rects):
            _stage(f"counting{' again' if again else ''}: rectangle {i + 1} of "
                   f"{len(rects)}")
            counts.append(Z.argument_count(logf if logf_for is None else logf_for(r), r,
                                           rate=_near_roots_rate(rate, with0(roots), r)))
        found = [_found_in(with0(roots), r, eta) for r in rects]
        short = [r for r, c, f in zip(rects, counts, found, strict=True)
                 if c.certified and c.count > f]
        if not short or not reseed:
            break
        _stage(f"searching {len(short)} rectangle{'s' if len(short) > 1 else ''} for "
               "missing roots")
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


def analytic_left(P) -> float | None:
    """Half way from 0 to the nearest Kelvin-Voigt singularity s = -1/tau of ``P``
    (``exact`` requires 1/tau above twice the band), or None without one: the left end
    of the counting rectangles (:func:`certify`)."""
    sing = P.singularities()
    return 0.5 * max(sing) if sing else None


def left_of(roots, re_min, w_max) -> int:
    """How many of ``roots`` in the band lie left of ``re_min`` (left out by
    :func:`certify`)."""
    if re_min is None:
        return 0
    r = np.asarray(roots, complex)
    return int(np.sum((r.real <= re_min) & (r.imag >= 0) & (r.imag <= w_max)))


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
    _stage(f"sign changes of chi(jw) on {grid.size} points")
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
    _stage("Illinois on the sign changes")
    return Z.bracket_real(g, grid, values=v)


def axis_roots_near(P: ExactPlant, w_max: float, near, segments=None):
    """Lossless plant: the zeros of chi(jw) in (0, w_max] at ``segments`` next to the
    zeros ``near`` of the same plant at other segments (Magnus products of the same
    function, whose zeros differ by their truncation errors: 1e-9 to 1e-5 of the
    spacing). The sign changes are sought on 3 points per zero, the zero +- 1e-3 of its
    distance to its neighbours and the midpoints between neighbours, then refined by
    the Illinois method as :func:`axis_roots` does: 3 points per zero instead of that
    grid's 50 or more. A zero that this misses (two of them moved past one another, or
    one that ``near`` lacks) is missing from the count that follows, which finds it
    (:func:`certify`)."""
    r = np.sort(np.asarray(near, complex).imag)
    r = r[(r > 0) & (r <= w_max)]
    if r.size == 0:
        return r

    def g(w):
        return P.char_normalized(1j * np.atleast_1d(w), segments).real

    nb = np.concatenate([[0.0], r, [w_max]])
    gap = np.minimum(r - nb[:-2], np.where(nb[2:] > r, nb[2:] - r, np.inf))
    pts = np.unique(np.concatenate([0.5 * (nb[1:] + nb[:-1]), r - 1e-3 * gap,
                                    np.minimum(r + 1e-3 * gap, w_max), [w_max]]))
    pts = pts[pts > 0]
    _stage(f"sign changes of chi(jw) next to {r.size} roots")
    v = g(pts)
    _stage("Illinois on the sign changes")
    return Z.bracket_real(g, pts, values=v)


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
    extrapolated (16 l_2K - l_K) / 15 with the estimate |l_2K - l_K| / 15. A long one
    reports its progress (:func:`progress`)."""
    with progress("exact open loop", P, lambda: open_loop_work(P, w_max).steps()):
        return _plant_spectrum(P, w_max, seeds, steps)


def _plant_spectrum(P: ExactPlant, w_max: float, seeds, steps: int) -> ZeroSet:
    t0 = time.perf_counter()
    k0 = P.zero_order()
    if P.constant:
        _stage("roots", prefix="")
        roots, counts, found, method = _plant_roots(P, w_max, None, seeds, steps)
        _stage("round-off estimate")
        P2 = P.with_split(2)
        est = np.zeros(roots.size)
        nz = roots != 0
        est[nz] = roundoff(lambda s: P2.log_char(s), roots[nz])
    else:
        K = P.band_segments(w_max)
        # the search over the band (the grid of sign changes, or the damping homotopy)
        # runs once, on a coarser product (COARSE); its roots are refined at K, where
        # the count certifies them, and those at K refined at 2K, one partner each
        # (next to them on the axis, or Muller): the Richardson pairs. When a root at
        # K finds no partner of its own at 2K, the count is made again at 2K (and a
        # root that it adds there gets its K partner from itself)
        _stage("roots", prefix=f"K = {K} Magnus segments")
        spill = []
        r1, counts, found, method = _plant_roots(P, w_max, K, seeds, steps,
                                                 coarse=coarse_segments(P, K), spill=spill)
        at0, r1 = r1[r1 == 0], r1[r1 != 0]
        _stage("roots", prefix=f"2K = {2 * K} Magnus segments")
        # the roots at K just above the band are followed to 2K as well, and only the
        # partners in the band are kept: a root that enters the band at 2K (or leaves
        # it) breaks the pairing, and the count is made again at 2K (the axis search
        # next to r1 sees such a root itself, through its point at w_max)
        edge = np.concatenate(spill) if spill else np.zeros(0, complex)
        r2, *_ = _plant_roots(P, w_max, 2 * K, np.concatenate([r1, edge]), steps,
                              count=False, near=True)
        r2 = r2[r2.imag <= w_max]
        counted = f"counted at K = {K}"
        if not one_to_one(r1, r2):
            r2, counts, found, method = _plant_roots(P, w_max, 2 * K, r2, steps, near=True)
            at0, r2 = r2[r2 == 0], r2[r2 != 0]
            counted = f"counted at 2K = {2 * K}"
            # a root the count added at 2K gets its K partner from itself
            near = np.array([np.abs(r1 - z).min() if r1.size else np.inf for z in r2])
            lone = r2[near > 1e-6 * np.maximum(np.abs(r2), 1.0)]
            if lone.size:
                extra = _refine(_deflated(lambda s: P.log_char(s, K), k0), lone,
                                1.1 * w_max)
                r1 = np.concatenate([r1, extra])
        r1m = np.array([r1[np.argmin(np.abs(r1 - z))] if r1.size else np.nan for z in r2])
        roots = np.concatenate([at0, (RICHARDSON * r2 - r1m) / (RICHARDSON - 1.0)])
        est = np.concatenate([np.zeros(at0.size), np.abs(r2 - r1m) / (RICHARDSON - 1.0)])
        method += f", Magnus K = {K} and {2 * K} + Richardson ({counted})"
    return ZeroSet(roots, counts, found, w_max, method, est, time.perf_counter() - t0,
                   zeros=int(np.count_nonzero(roots == 0)))


def one_to_one(r1, r2, share: float = 0.05) -> bool:
    """The roots ``r1`` and ``r2`` of two Magnus products pair up: as many of each, and
    each root's nearest in the other set has it as its own nearest, at a distance
    below ``share`` of the root's distance to its next neighbour in its own set (the
    Richardson partners of :func:`plant_spectrum`: their distance is the products'
    truncation error, 1e-9 to 1e-5 of the spacing)."""
    r1, r2 = np.asarray(r1, complex), np.asarray(r2, complex)
    if r1.size != r2.size:
        return False
    if r1.size < 2:
        return r1.size == 0 or bool(np.abs(r1[0] - r2[0]) <= share * max(abs(r1[0]), 1.0))
    d = np.abs(r1[:, None] - r2[None, :])
    j = np.argmin(d, axis=1)
    if not np.array_equal(np.argmin(d, axis=0)[j], np.arange(r1.size)):
        return False
    own = np.abs(r1[:, None] - r1[None, :])
    np.fill_diagonal(own, np.inf)
    return bool(np.all(d[np.arange(r1.size), j] <= share * own.min(axis=1)))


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


def _plant_roots(P, w_max, segments, seeds, steps, count: bool = True,
                 coarse: int | None = None, near: bool = False, spill=None):
    """Roots with Im in [0, w_max] at ``segments`` (None: constant coefficients); with
    ``count``, certified by :func:`certify` (which may add roots; the zeros at s = 0
    lead the roots it returns). Without ``count``: the roots other than 0.

    ``coarse`` (varying coefficients): the search over the band (the grid of sign
    changes, or the lossless roots and the damping homotopy but its last step) is made
    at these segments, and its roots are then refined at ``segments`` (next to them on
    the axis, :func:`axis_roots_near`, or the last homotopy step). ``near``: ``seeds``
    are the roots of the same plant at other segments (lossless: refined next to them
    on the axis instead of the grid). ``spill`` (a list), with ``count``: the roots
    found above the band, Im in (w_max, 1.01 w_max], are appended to it (the count
    leaves them out; :func:`plant_spectrum` follows them to 2K)."""
    k0 = P.zero_order()

    def logf(s):
        return P.log_char(s, segments)

    rate = _with_zeros(P.phase_rate, k0)

    if _axis_real(P, w_max):
        if near and seeds is not None:
            roots = 1j * axis_roots_near(P, w_max, seeds, segments)
        elif coarse is not None:
            _stage("roots", prefix=f"K / {COARSE} = {coarse} Magnus segments")
            r0 = axis_roots(P, w_max, coarse)
            _stage("roots", prefix=f"K = {segments} Magnus segments")
            roots = 1j * axis_roots_near(P, w_max, 1j * r0, segments)
        else:
            roots = 1j * axis_roots(P, w_max, segments)
        method = "sign changes of chi(jw) (Illinois)"
        # the roots lie on the axis: strips a quarter of their smallest spacing wide,
        # each rectangle's own (axis_strip)
        im = np.sort(roots.imag)
        gap = float(np.diff(np.concatenate([[0.0], im])).min()) if im.size else w_max
        re_lo, re_hi = -0.25 * gap, 0.25 * gap
        strip = axis_strip(im)
    else:
        strip = None
        method = "Muller (damping homotopy from the lossless roots)"
        if seeds is None:
            L = P.scaled(0.0)
            hs = segments if coarse is None else coarse
            if _axis_real(L, w_max):
                roots = 1j * axis_roots(L, 1.1 * w_max, hs)
            else:
                roots = np.asarray(_discrete_seeds(P, w_max), complex)
                roots = roots[np.abs(roots) > 1e-9 * w_max]
            # zeros at 0 of the lossless plant that damping moves (a viscous force on a
            # rigid motion): seeded just left of 0, on chi / s^k deflated by the rest
            moved = max(L.zero_order() - k0, 0)
            roots = np.concatenate([roots, -1e-3 * w_max * (1.0 + np.arange(moved))
                                    + 1e-6j * w_max])
            for i, a in enumerate(np.linspace(0.0, 1.0, steps + 1)[1:]):
                _stage(f"damping homotopy, step {i + 1} of {steps}")
                Pa = P.scaled(a)
                # the steps before the last follow the roots on the coarse product;
                # the last one lands on the roots at ``segments``
                Ka = segments if i == steps - 1 else hs
                roots = _refine(_deflated(lambda s, Pa=Pa, Ka=Ka: Pa.log_char(s, Ka),
                                          Pa.zero_order()), roots, 1.1 * w_max)
        else:
            _stage(f"Muller from {np.size(seeds)} roots")
            roots = _refine(_deflated(logf, k0), np.asarray(seeds, complex), 1.1 * w_max)
        re_lo = re_hi = None

    if not count:
        return roots, None, None, method
    if spill is not None:
        roots = np.asarray(roots, complex)
        spill.append(roots[(roots.imag > w_max) & (roots.imag <= 1.01 * w_max)])
    roots, counts, found = certify(logf, roots, w_max, rate=rate, re_lo=re_lo, re_hi=re_hi,
                                   strip=strip,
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
    :func:`controller_eig`, when known. A long one reports its progress
    (:func:`progress`)."""
    if ctrl.discrete:
        raise ConfigError("controller", "a continuous controller (the exact loop is "
                          "continuous-time; for sampled data use phsdesign digital)",
                          f"dt = {ctrl.dt}")
    eig = controller_eig(ctrl) if eig is None else eig

    def total():
        lam = np.asarray(eig[0])
        R = root_count(P, w_max) + float(np.sum((lam.imag >= 0) & (lam.imag <= w_max)))
        work = closed_loop_work(P, w_max, R)
        return work.steps() + (0.0 if open_loop is not None else
                               open_loop_work(P, 1.1 * w_max).steps())

    with progress("exact closed loop", P, total):
        return _closed_loop_poles(P, ctrl, w_max, seeds, open_loop, eig)


def _closed_loop_poles(P, ctrl, w_max, seeds, open_loop, eig) -> ZeroSet:
    t0 = time.perf_counter()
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
    _stage(f"Muller from {sd.size} seeds", prefix="")
    if np.any(ol == 0):  # the open loop's zeros at 0 (rigid motions): just left of 0
        sd = np.concatenate([sd, -1e-3 * w_max * (1.0 + np.arange(int(np.sum(ol == 0))))
                             + 1e-6j * w_max])
    re_min = analytic_left(P)
    if re_min is not None:  # seeds past the Kelvin-Voigt pole: overdamped model modes
        sd = sd[sd.real > re_min]
    searched = _refine(_deflated(logf, k0), sd, w_max)
    roots, counts, found = certify(logf, searched, w_max, rate=_with_zeros(rate, k0),
                                   logf_for=_segments_for(
        P, w_max, seg, lambda K: (lambda s: P.log_char_closed(s, fr, lam_c, K))), zeros=k0,
                                   re_min=re_min)
    # found by the search, left of the region's left edge, and so left out
    outside = left_of(searched, min(c.rect[0] for c in counts) if counts else re_min,
                      w_max) if re_min is not None else 0
    method = "Muller from refined closed loops, exact open-loop roots and controller poles"
    _stage("round-off estimate")
    P2 = P.with_split(2)
    est = np.zeros(roots.size)
    nz = roots != 0
    est[nz] = roundoff(lambda s: P2.log_char_closed(s, fr, lam_c,
                                                    None if seg is None else 2 * seg),
                       roots[nz])
    return ZeroSet(roots, counts, found, w_max, method, est, time.perf_counter() - t0,
                   zeros=int(np.count_nonzero(roots == 0)), re_min=re_min,
                   left_out=outside)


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
            "decay_law": decay, "seconds": cl.seconds,
            **({"left_of_region": {"re_min": cl.re_min, "roots": cl.left_out}}
               if cl.re_min is not None else {})}
