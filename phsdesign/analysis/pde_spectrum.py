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

Long searches report their progress (:func:`progress`); :func:`estimate_seconds` says
beforehand what they will cost (:func:`work_model`, :func:`speed_for`).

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

#: Roots per counting rectangle (rectangles split the band; a miss is localized).
CHUNK = 24
#: Varying coefficients: the search over the band (the grid of sign changes, the
#: damping homotopy) runs on this many times fewer Magnus segments than the pass at K
#: that refines its roots (:func:`coarse_segments`). At K / 4 the steps span up to 4
#: radians of the waves' phase, and a root moves by up to 2 % of the spacing (the
#: tapered beam at 3.2e6 rad/s, measured; 0.4 % at 1e6), inside its bracket, which
#: reaches to its neighbours' midpoints (:func:`axis_roots_near`). Two roots of a near
#: crossing closer than that may go missing there: the count finds them (2 of 196 on
#: that beam).
COARSE = 4
#: Muller tolerance (relative step).
ROOT_RTOL = 1e-13
#: :func:`axis_roots`: grid points below its first step (geometric), points of each
#: finer pass about a suspicious minimum of |chi(jw)| and the passes.
LOW_POINTS = 40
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
    segment steps done (``ExactPlant.work``) over those :func:`work_model` predicts;
    the stage in parentheses is what the search does now (:func:`_stage`)."""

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
    with progress("exact open loop", P, lambda: _open_loop_work(P, w_max).steps()):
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


def coarse_segments(P, K: int) -> int:
    """The Magnus segments of the coarse search before the passes at K and 2K
    (:func:`_plant_roots`): K / COARSE, at least the plant's least."""
    return int(max(P.segments, np.ceil(K / COARSE)))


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
        work = _closed_loop_work(P, w_max, R)
        return work.steps() + (0.0 if open_loop is not None else
                               _open_loop_work(P, 1.1 * w_max).steps())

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


# ------------------------------------------------------------------ cost of the spectra
# (here, below both exact and verify, which refuse a band by it: exact imports verify)
#: Default band: this many times the design model's largest eigenfrequency.
BAND_FACTOR = 5.0


def weyl_count(pde, band: float) -> float:
    """Modes of the PDE below ``band`` by Weyl's law: w l / (pi c) per (strain, momentum)
    pair, c = sqrt(L_q L_p) at the domain's midpoint (181 for the beam at 2.8e6 rad/s).
    The estimates count with :func:`root_count` (any coefficients, any branch law)."""
    a, b = pde.domain
    zm = np.array([0.5 * (a + b)])
    return float(sum(band * (b - a) / (np.pi * np.sqrt(pde.L_at(q, zm)[0] * pde.L_at(p, zm)[0]))
                     for q, p in pde.pairs))


#: Most segments the exact plant may need at one frequency (a response point, or the
#: top of a band): round-off grows like segments x eps (2e-9 here), and beyond the
#: counts overflow. It bounds --omega, --line and --band (:func:`max_frequency`).
MAX_RESPONSE_SEGMENTS = 1e7

# The work model of estimate_seconds (its docstring): what each phase evaluates, counted
# as the code does it, in calls of ExactPlant.propagate with k points and K segments.
# Counts per root and per call measured on the shipped configs (wave, beam, general
# string, both ends, tip body, Euler-Bernoulli, a tapered and a piecewise beam):
#: Richardson levels of the frequency response (K, 2K, 4K, ...): 3 to 5 measured per
#: group of points (the group stops when its worst point meets 1e-8); the model
#: averages 4 and 5 (and stops at ExactPlant.transfer's max_segments as it does).
RESPONSE_LEVELS = (4, 5)
RESPONSE_MAX_SEGMENTS = 4096
#: Points of the response whose segments the model computes (the others scaled).
RESPONSE_SAMPLE = 32
#: Illinois on the sign changes of chi(jw): points per root and calls, per pass
#: (measured 5-7 and 12-19).
ILLINOIS_PER_ROOT = 7.0
ILLINOIS_CALLS = 14
#: :func:`axis_roots_near` (varying coefficients, lossless): its points per root, and
#: Illinois from its brackets, points per root and calls (measured 4-5 and 8-10).
NEAR_POINTS = 3.0
NEAR_ILLINOIS_PER_ROOT = 5.0
NEAR_ILLINOIS_CALLS = 10
#: The damping homotopy (damped plants): HOMOTOPY_STEPS Muller runs from the lossless
#: roots, each about MULLER_PER_ROOT points per root in MULLER_CALLS calls (measured
#: 6 and 7 on the general string; the same once more from the roots at K at 2K).
HOMOTOPY_STEPS = 8
MULLER_PER_ROOT = 6.0
MULLER_CALLS = 7
#: The argument-principle counts (:func:`certify`): samples per unit of the phase-rate
#: bound's integral over the band (two vertical edges, two passes), per root (the
#: roots' own rate near the edges) and per rectangle (the horizontal edges' first
#: samples), and calls per rectangle (two passes of four edges and their
#: refinements); measured 8-11 calls.
COUNT_EDGES = 4.4
COUNT_PER_ROOT = 60.0
COUNT_PER_RECTANGLE = 600.0
COUNT_CALLS = 10
#: Rectangles whose segments the model computes (more stand in proportion).
COUNT_SAMPLES = 24
#: Closed loop: Muller from the seeds (refined closed loops, the open-loop roots, the
#: controller's poles), points per closed-loop root and calls (measured 28-40 and
#: 12-63).
SEEDS_PER_ROOT = 35.0
SEED_CALLS = 40
#: The round-off estimate of each root (constant coefficients, or the closed loop):
#: Muller again with twice the segments (measured 4-5 points per root, 4-8 calls).
ROUNDOFF_PER_ROOT = 5.0
ROUNDOFF_CALLS = 6
#: What the spectra do besides propagating (Muller's and the counts' own arithmetic,
#: the determinants): measured 5-10 % of their time.
OTHER_WORK = 1.1
#: Seconds of every spectrum's fixed work (zero orders, segment counts, setup).
FIXED_SECONDS = 0.05
#: Memory: the process itself (interpreter, numpy, scipy, the design model), and
#: complex arrays of the largest call's size alive at once: the Magnus blocks (about
#: 2 MAGNUS_BLOCK_ENTRIES entries, or two per point and matrix entry for larger
#: stacks) and the constant path's stacks (one per point and matrix entry, twice on
#: the general path). Measured 91-106 MB (wave, beam), 260-300 MB (general string,
#: tapered beam, Euler-Bernoulli, both ends).
BASE_BYTES = 90e6
MAGNUS_ARRAYS = 6.0
CONSTANT_ARRAYS = 8.0
#: Seconds per closed-loop point for the controller's response and its poles' factor
#: (modal, an order-80 controller; measured 4-10 us).
CONTROLLER_POINT_SECONDS = 5e-6


def root_count(P, w: float) -> float:
    """The roots of chi with Im in [0, w] (the PDE's modes below w): the waves' phase,
    (1 / 2 pi) int_a^b sum_i |Im mu_i(jw, z)| dz over the eigenvalues mu_i of M (each
    propagating wave appears as a pair +-mu; Weyl's law w l / (pi c) for the string,
    k l / pi with k ~ sqrt(w) for Euler-Bernoulli's bending wave; evanescent waves do
    not count). Midpoint rule on 8 cells per piece of piecewise coefficients."""
    zs = np.concatenate([pa + (pb - pa) * (np.arange(8) + 0.5) / 8
                         for pa, pb, _ in _pieces(P)])
    dz = np.concatenate([np.full(8, (pb - pa) / 8) for pa, pb, _ in _pieces(P)])
    with np.errstate(all="ignore"):
        M = P.M(np.array([1j * float(w)]), zs)[0]
        if not np.all(np.isfinite(M)):
            return float("inf")
        mu = np.linalg.eigvals(M)
    im = np.abs(mu.imag).sum(axis=-1)
    return float(np.sum(im * dz) / (2 * np.pi))


def _pieces(P) -> list:
    """(start, end, constant) of each piece the plant propagates on its own (one for
    smooth coefficients; the breaks of piecewise ones)."""
    pieces = getattr(P, "_pieces", None)
    return list(pieces) if pieces else [(P.a, P.b, bool(P.constant))]


def _growth_segments(P, s) -> np.ndarray:
    """Segments per point of the constant pieces (the growth rule, times the split),
    as ExactPlant.work counts them; 0 where every piece varies."""
    from ..plant.exact import GROWTH

    s = np.atleast_1d(np.asarray(s, complex))
    out = np.zeros(s.size)
    for pa, pb, const in _pieces(P):
        if const:
            with np.errstate(all="ignore"):
                Ms = P.M(s, [0.5 * (pa + pb)])[:, 0]
                Ms = np.where(np.isfinite(Ms), Ms, 0.0)
                kappa = np.abs(np.linalg.eigvals(Ms).real).max(axis=-1)
            out += np.maximum(1.0, np.ceil(kappa * (pb - pa) / np.log(GROWTH))) * P.split
    return out


def _magnus_segments(P, K0) -> float:
    """Magnus segments per point of the varying pieces at K0 (each piece its share)."""
    pieces = _pieces(P)
    var = [(pa, pb) for pa, pb, const in pieces if not const]
    if not var:
        return 0.0
    if len(pieces) == 1:
        return float(K0)
    return float(sum(max(1.0, np.ceil(K0 * (pb - pa) / P.length)) for pa, pb in var))


@dataclass
class Work:
    """Predicted calls of ExactPlant.propagate: rows (phase, calls, points per call,
    segment steps per point, segments the call loops over)."""

    rows: list

    def add(self, phase, calls, points, per_point, loop):
        if calls > 0 and points > 0:
            self.rows.append((phase, float(calls), float(points), float(per_point),
                              float(loop)))

    def steps(self, phase=None) -> float:
        """Segment steps (points x segments, ExactPlant.work's unit)."""
        return float(sum(c * k * s for p, c, k, s, _ in self.rows
                         if phase is None or p.startswith(phase)))

    def seconds(self, speed: Speed, phase=None) -> float:
        """Seconds at ``speed`` (closed-loop points also evaluate the controller:
        CONTROLLER_POINT_SECONDS each)."""
        ctrl = CONTROLLER_POINT_SECONDS * speed.scale
        return float(sum(c * (speed.call + speed.point * k + speed.segment * lp
                              + speed.step * k * s
                              + (ctrl * k if p.startswith("closed loop") else 0.0))
                         for p, c, k, s, lp in self.rows
                         if phase is None or p.startswith(phase)))


def _response_work(P, work: Work, s, phase: str, levels: bool = True):
    """The frequency response at the points ``s`` (ExactPlant.transfer): constant
    coefficients one propagation of all points; varying ones per group of points with
    the same base segments (a power of 2 times the least), the Richardson levels
    K, 2K, 4K, ... (RESPONSE_LEVELS, capped like transfer's loop); without ``levels``
    the first only (ExactPlant.transfer_product, the port check)."""
    from ..plant.exact import MAX_SEGMENTS

    s = np.atleast_1d(np.asarray(s, complex))
    # a thinned set of points, scaled to all of them (segments_each costs an
    # eigenvalue problem per point and sample)
    idx = np.unique(np.linspace(0, s.size - 1, min(s.size, RESPONSE_SAMPLE)).round().astype(int))
    scale = s.size / idx.size
    grow = _growth_segments(P, s[idx])
    if P.constant:
        work.add(phase, 1, s.size, float(grow.mean()), float(grow.max()))
        # G from the propagated bases (rows, solves): about a propagation's cost per
        # point again (measured)
        work.add(phase + " transfer", 1, s.size, 0.0, 0.0)
        return
    K_each = P.segments_each(s[idx])
    level = np.ceil(np.log2(np.maximum(K_each, 1) / P.segments)).clip(0)
    for lv in np.unique(level):
        sel = level == lv
        K = int(min(P.segments * 2 ** int(lv), MAX_SEGMENTS))
        n = float(sel.sum()) * scale
        g = float(grow[sel].mean()) if grow.any() else 0.0
        for weight, nlev in (((0.5, RESPONSE_LEVELS[0]), (0.5, RESPONSE_LEVELS[1]))
                             if levels else ((1.0, 1),)):
            Ks = [K, 2 * K][:nlev]
            while len(Ks) < nlev and 2 * Ks[-2] <= RESPONSE_MAX_SEGMENTS:
                Ks.append(2 * Ks[-1])
            for Kc in Ks:
                m = _magnus_segments(P, Kc)
                work.add(phase, weight, n, m + g, m + float(grow[sel].max(initial=0.0)))


def _band_segments(P, w_max: float, K):
    """(mean, top) segment steps per point of a search over Im in [0, w_max] at the
    Magnus segments K (None: constant coefficients, the growth segments along the
    band)."""
    if K is None:
        g = _growth_segments(P, np.linspace(0.02, 1.0, 32) * w_max * (1j - 0.005))
        return float(g.mean()), float(g.max())
    g = _growth_segments(P, np.array([1j * w_max]))
    m = _magnus_segments(P, K) + float(g[0])
    return m, m


def _spectrum_work(P, work: Work, w_max: float, R: float, phase: str, K=None,
                   roots: str = "axis", count: bool = True, roundoff: bool = False):
    """One pass of a root search on Im in [0, w_max] with about R roots, at the Magnus
    segments K (None: constant coefficients, the growth segments). ``roots``: how the
    roots are found, ``axis`` (lossless: the grid of :func:`axis_roots` and Illinois),
    ``homotopy`` (damped: the lossless roots on 1.1 w_max, then HOMOTOPY_STEPS Muller
    runs), ``near`` (lossless: :func:`axis_roots_near` next to the roots of the pass
    before), ``refine`` (Muller from the roots of the pass before) or ``seeds``
    (Muller from the closed loop's seeds). With K (varying coefficients) ``axis`` and
    ``homotopy`` search at :func:`coarse_segments` and refine at K (the last homotopy
    step; ``near`` on the axis), as :func:`_plant_roots` does. With ``count`` the
    argument principle of :func:`certify` on rectangles of CHUNK roots, each at the
    segments its top needs (:func:`_segments_for`): the first samples follow the
    phase-rate bound along the edges (its integral over the band, divided by MAX_STEP,
    per vertical edge and pass) plus the roots' own 1 / |s - r| near the edges
    (COUNT_PER_ROOT) and a minimum per rectangle. With ``roundoff`` the round-off
    estimate of each root."""
    mean, top = _band_segments(P, w_max, K)
    if roots in ("axis", "homotopy"):
        lossless = roots == "axis"
        w_axis = w_max if lossless else 1.1 * w_max
        L = P if lossless else P.scaled(0.0)
        # varying coefficients: the search runs at the coarse segments
        # (coarse_segments), then its roots are refined at K (_plant_roots)
        cm = ct = mean
        if K is not None:
            cm = ct = _band_segments(P, w_max, coarse_segments(P, K))[0]
        else:
            ct = top
        rate = float(L.phase_rate(np.array([1j * w_axis]))[0]) * w_axis
        grid = min(max(2000.0, 8 * rate), 400_000.0) + LOW_POINTS - 1
        work.add(phase + " grid", 1, grid, cm, ct)
        Ra = R * (w_axis / w_max)
        work.add(phase + " roots", ILLINOIS_CALLS, ILLINOIS_PER_ROOT * Ra / ILLINOIS_CALLS,
                 cm, ct)
        if not lossless:
            last = 1 if K is not None else 0
            work.add(phase + " roots", (HOMOTOPY_STEPS - last) * MULLER_CALLS,
                     MULLER_PER_ROOT * Ra / MULLER_CALLS, cm, ct)
            if last:
                work.add(phase + " roots", MULLER_CALLS, MULLER_PER_ROOT * Ra / MULLER_CALLS,
                         mean, top)
        elif K is not None:
            _near_work(work, phase, R, mean, top)
    elif roots == "near":
        _near_work(work, phase, R, mean, top)
    elif roots == "refine":
        work.add(phase + " roots", MULLER_CALLS, MULLER_PER_ROOT * R / MULLER_CALLS,
                 mean, top)
    else:
        work.add(phase + " roots", SEED_CALLS, SEEDS_PER_ROOT * R / SEED_CALLS, mean, top)
    if count:
        from . import zeros as Zm

        rects = max(1.0, float(np.ceil(R / CHUNK)))
        y = (np.arange(32) + 0.5) / 32 * w_max   # the rate is smooth in w
        edge = float(np.sum(P.phase_rate(1j * y)) * (y[1] - y[0])) / Zm.MAX_STEP
        pts = (COUNT_EDGES * edge + COUNT_PER_ROOT * R) / rects + COUNT_PER_RECTANGLE
        top_need = None if K is None else P.band_segments(w_max)
        # each rectangle at its own segments: up to COUNT_SAMPLES of them, each
        # standing for its share of all
        n = int(min(rects, COUNT_SAMPLES))
        for i in range(n):
            lo, hi = i / n * w_max, (i + 1.0) / n * w_max
            if K is None:
                g = _growth_segments(P, 1j * np.linspace(lo, hi, 9))
                m, lp = float(g.mean()), float(g.max())
            else:
                need = P.base_segments(np.array([1j * hi, -0.01 * w_max + 1j * hi]))
                Kr = int(min(K, max(1, np.ceil(K * need / top_need))))
                m = lp = _band_segments(P, hi, Kr)[0]
            work.add(phase + " count", COUNT_CALLS * rects / n, pts / COUNT_CALLS, m, lp)
    if roundoff:
        if K is None:
            m2, t2 = _band_segments(P.with_split(2), w_max, None)
        else:
            m2 = t2 = _band_segments(P, w_max, 2 * K)[0]
        work.add(phase + " round-off", ROUNDOFF_CALLS, ROUNDOFF_PER_ROOT * R / ROUNDOFF_CALLS,
                 m2, t2)


def _near_work(work: Work, phase: str, R: float, mean: float, top: float):
    """:func:`axis_roots_near`: NEAR_POINTS points per root, then Illinois."""
    work.add(phase + " roots", 1, NEAR_POINTS * R, mean, top)
    work.add(phase + " roots", NEAR_ILLINOIS_CALLS,
             NEAR_ILLINOIS_PER_ROOT * R / NEAR_ILLINOIS_CALLS, mean, top)


def _open_loop_work(P, band: float, work: Work | None = None) -> Work:
    """:func:`plant_spectrum`'s calls (:func:`work_model`)."""
    work = Work([]) if work is None else work
    R = root_count(P, band)
    how = "axis" if P.lossless else "homotopy"
    if P.constant:
        _spectrum_work(P, work, band, R, "open loop", None, how, roundoff=True)
    else:  # the roots at K (counted) and at 2K (refined from them), extrapolated
        K = P.band_segments(band)
        _spectrum_work(P, work, band, R, "open loop", K, how)
        _spectrum_work(P, work, band, R, "open loop", 2 * K,
                       "near" if P.lossless else "refine", count=False)
    return work


def _closed_loop_work(P, band: float, roots: float, work: Work | None = None) -> Work:
    """:func:`closed_loop_poles`'s calls for about ``roots`` poles (:func:`work_model`)."""
    work = Work([]) if work is None else work
    Kc = None if P.constant else 2 * P.base_segments(np.array([1j * band]))
    _spectrum_work(P, work, band, roots, "closed loop", Kc, "seeds", roundoff=True)
    return work


def work_model(P, band: float, omega=None, line: float = 0.05, closed_loop: bool = False,
               controller_poles: float | None = None) -> Work:
    """The calls of ExactPlant.propagate that ``exact`` makes (:func:`estimate_seconds`):
    the frequency response along s = w (j + line) (and on the axis for a lossless
    plant), the open-loop spectrum (:func:`plant_spectrum`) and with ``closed_loop``
    the closed loop's (:func:`closed_loop_poles`) with ``controller_poles`` more roots
    than the open loop (default a quarter of them plus 10: the shipped designs add
    20-40)."""
    work = Work([])
    if omega is not None:
        w = np.asarray(omega, float)
        _response_work(P, work, w * (1j + line), "response")
        if P.lossless and P.constant:  # the port check on the axis: the same work
            work.rows += [r for r in work.rows if r[0].startswith("response")]
        elif P.lossless:  # varying: one Magnus product (ExactPlant.transfer_product)
            _response_work(P, work, w * 1j, "response port check", levels=False)
    _open_loop_work(P, band, work)
    if closed_loop:
        R = root_count(P, band)
        extra = 0.25 * R + 10 if controller_poles is None else float(controller_poles)
        _closed_loop_work(P, band, R + extra, work)
    return work


# ------------------------------------------------------------------ this machine's speed
#: The timer of the calibration (a test slows it down).
_clock = time.perf_counter
#: The calibration's propagations (:func:`calibrate`), (points, segments): for each
#: coefficient one where it dominates (a call; the loop over the segments; the points;
#: the point-segments). Constant coefficients: the plant split into that many segments.
CALIBRATION_MAGNUS = ((1, 4), (1, 48), (16, 4), (16, 32))
CALIBRATION_CONSTANT = ((1, 1), (1, 32), (128, 1), (128, 16))
#: Each propagation is timed twice, up to CALIBRATION_ROUNDS times while shorter than
#: CALIBRATION_REPEAT_BELOW; the best counts.
CALIBRATION_REPEAT_BELOW = 2e-3
CALIBRATION_ROUNDS = 3
#: :func:`kernel_seconds`: its runs, and its time on the machine where SPEED_TABLE was
#: measured. There (a shared 2-core machine) the kernel takes 2.1 or 3.5 ms depending on
#: the moment, while a run of seconds averages the two: the reference is their
#: geometric mean, so that one measurement errs by at most 1.3x either way.
KERNEL_ROUNDS = 5
KERNEL_REFERENCE_SECONDS = 2.7e-3
_SPEEDS: dict = {}


@dataclass(frozen=True)
class Speed:
    """Seconds of one :meth:`~phsdesign.plant.exact.ExactPlant.propagate` on this
    machine, for this kind of plant: ``call + point k + segment S + step k S`` for k
    points of S segment steps each (the loop over the segments costs ``segment`` per
    segment whatever the points, each point-segment ``step``); ``scale`` is the
    machine's :func:`machine_factor`, which also scales FIXED_SECONDS and
    CONTROLLER_POINT_SECONDS."""

    call: float
    point: float
    segment: float
    step: float
    scale: float = 1.0
    #: what measuring it took
    seconds: float = 0.0

    def summary(self) -> dict:
        return {"call_s": self.call, "point_s": self.point, "segment_s": self.segment,
                "step_s": self.step, "machine_factor": self.scale,
                "calibration_s": self.seconds}


def _kernel_once() -> None:
    """A few milliseconds of the propagations' own work: a batched expm of 4 x 4
    Magnus steps and the closed form of 2 x 2 ones, then a loop over segments
    advancing a stack of bases and orthonormalizing them column by column (small
    arrays: as much interpreter as arithmetic, like the segment loops)."""
    from ..numerics import expm_2x2, expm_stack

    rng = np.random.default_rng(0)
    A = 0.3 * (rng.standard_normal((64, 4, 4)) + 1j * rng.standard_normal((64, 4, 4)))
    Phi = expm_stack(A)
    expm_2x2(A[:, :2, :2])
    X = np.ascontiguousarray(rng.standard_normal((256, 4, 2)) + 0j)
    idx = np.arange(256) % 64
    ld = np.zeros(256)
    for _ in range(24):
        Y = Phi[idx] @ X
        y1 = Y[..., 0]
        r1 = np.sqrt((y1.real ** 2 + y1.imag ** 2).sum(axis=-1))
        q1 = y1 / r1[:, None]
        y2 = Y[..., 1] - q1 * np.einsum("ki,ki->k", q1.conj(), Y[..., 1])[:, None]
        r2 = np.sqrt((y2.real ** 2 + y2.imag ** 2).sum(axis=-1))
        X = np.stack([q1, y2 / r2[:, None]], axis=-1)
        ld = ld + np.log(r1) + np.log(r2)


def kernel_seconds(rounds: int = KERNEL_ROUNDS) -> float:
    """The best of ``rounds`` runs of :func:`_kernel_once` (timed by :data:`_clock`)."""
    best = np.inf
    for _ in range(rounds):
        t0 = _clock()
        _kernel_once()
        best = min(best, _clock() - t0)
    return float(best)


def machine_factor(refresh: bool = False) -> float:
    """This machine's time of the kernel over its time where SPEED_TABLE was measured
    (KERNEL_REFERENCE_SECONDS): 2 on a machine twice as slow. Measured once per
    process (a few ms)."""
    if refresh or "factor" not in _SPEEDS:
        t0 = _clock()
        _SPEEDS["factor"] = kernel_seconds() / KERNEL_REFERENCE_SECONDS
        _SPEEDS["kernel_s"] = _clock() - t0
    return _SPEEDS["factor"]


#: What one propagation costs, by kind of plant (constant coefficients, n, pairs,
#: fast path): seconds per call, per point, per segment of its loop and per
#: point-segment (:class:`Speed`), on the machine where KERNEL_REFERENCE_SECONDS was
#: measured. The first three from timed propagations of the shipped plants
#: (:func:`calibrate`), the last fitted to whole runs of ``exact`` on them (the
#: general string; the tapered and tip-segment beams; wave, piecewise wave,
#: transmission line, free wave; beam, design 2, tip body, Euler-Bernoulli, spectral;
#: both ends, hub), where large stacks and partly active loops cost more per step than
#: the small ones of a calibration. Other kinds are calibrated on the plant itself.
SPEED_TABLE = {
    (False, 2, 1, True): (3.5e-4, 0.0, 1.0e-6, 2.0e-7),
    (False, 4, 2, True): (4.5e-4, 0.0, 2.7e-5, 1.6e-6),
    (True, 2, 1, True): (3.0e-4, 2.0e-6, 1.2e-5, 9.3e-7),
    (True, 4, 2, True): (4.5e-4, 1.2e-5, 3.0e-5, 3.3e-7),
    (True, 4, 2, False): (5.0e-4, 1.5e-5, 1.0e-4, 5.4e-7),
}


def speed_for(P) -> Speed:
    """The :class:`Speed` of ``P`` on this machine: SPEED_TABLE's row for its kind
    times :func:`machine_factor`, or for a kind not in the table :func:`calibrate`
    on the plant itself."""
    key = (bool(P.constant), int(P.n), int(P.ns), bool(P.fast))
    if key not in SPEED_TABLE:
        return calibrate(P)
    f = machine_factor()
    return Speed(*(f * c for c in SPEED_TABLE[key]), scale=f,
                 seconds=_SPEEDS.get("kernel_s", 0.0))


def _speed_key(P) -> tuple:
    """What the cost of a propagation depends on besides its sizes (one calibration
    per kind of plant and process)."""
    return (type(P).__name__, P.n, P.ns, bool(P.fast), P.m, bool(P.constant),
            tuple(bool(c) for *_, c in _pieces(P)), bool(np.any(P.Rb1)))


def _frequencies_for(P, needs) -> np.ndarray:
    """Frequencies w at which max |mu(jw)| (b - a), the Magnus segments a point needs,
    is about each of ``needs`` (the lowest one tried when all need more)."""
    w = np.logspace(-6, 14, 81)
    with np.errstate(all="ignore"):
        M = P.M(1j * w, [P.a + 0.5 * P.length])[:, 0]
        M = np.where(np.isfinite(M), M, 0.0)
        q = np.abs(np.linalg.eigvals(M)).max(axis=-1) * P.length
    out = []
    for need in np.atleast_1d(needs):
        ok = np.flatnonzero(q >= need)
        out.append(w[ok[0]] if ok.size else w[-1])
    return np.array(out, float)


def _calibration_runs(P) -> list:
    """(k, K, plant, segments, points) of each calibration propagation: varying
    coefficients K Magnus segments at a frequency where h |mu| is about 1 (as the
    segment rule makes it); constant ones the plant split into K, the points spread
    over frequencies where the growth rule asks for 1, 2, 3 and 4 segments per piece
    (where it does: the loop then runs mostly over partly active points, as along a
    band)."""
    runs = CALIBRATION_CONSTANT if P.constant else CALIBRATION_MAGNUS
    if P.constant:
        lo = float(_frequencies_for(P, [1.0])[0])
        w = np.geomspace(lo, 1e6 * lo, 61)
        g = _growth_segments(P, 1j * w) / P.split
        base = np.array([w[np.flatnonzero(g >= m)[0]] if np.any(g >= m) else lo
                         for m in (1, 2, 3, 4)])
        bases = [base] * len(runs)
    else:
        bases = [np.array([w]) for w in _frequencies_for(P, [K for _, K in runs])]
    out = []
    for (k, K), base in zip(runs, bases, strict=True):
        s = np.resize(base, k) * np.linspace(1.0, 1.02, k) * (1j + 0.05)
        out.append((k, K, P.with_split(K) if P.constant else P,
                    None if P.constant else K, s))
    return out


def calibrate(P, refresh: bool = False) -> Speed:
    """:class:`Speed` of ``P`` itself on this machine: the propagations of
    CALIBRATION_MAGNUS (varying coefficients) or CALIBRATION_CONSTANT timed
    (:func:`_calibration_runs`; each the best of two or more), and
    the four coefficients fitted to them (non-negative least squares, relative). About
    10-50 ms, once per kind of plant (:func:`_speed_key`) and process (:data:`_clock` is
    its timer); ``P.work`` is left as it was. Noisier than the table (the steps' cost
    is a difference of timings), so only for kinds the table does not have."""
    from scipy.optimize import nnls

    key = _speed_key(P)
    if not refresh and key in _SPEEDS:
        return _SPEEDS[key]
    start = _clock()
    work0 = P.work[0]
    rows, times = [], []
    try:
        with np.errstate(all="ignore"):
            for k, K, Q, seg, s in _calibration_runs(P):
                per = _growth_segments(Q, s) + (0.0 if seg is None else
                                                _magnus_segments(P, K))
                rows.append([1.0, float(k), float(per.max()), float(per.sum())])
                best = np.inf
                for r in range(CALIBRATION_ROUNDS):
                    t0 = _clock()
                    Q.propagate(s, seg)
                    best = min(best, _clock() - t0)
                    if r and best > CALIBRATION_REPEAT_BELOW:
                        break
                times.append(best)
    finally:
        P.work[0] = work0
    A, t = np.array(rows), np.array(times)
    wgt = 1.0 / np.maximum(t, 1e-9)
    coef, _ = nnls(A * wgt[:, None], t * wgt)
    if not coef[3] > 0:  # the steps' cost hidden in the noise: all of it per step
        coef = np.array([0.0, 0.0, 0.0, float(t.max() / A[np.argmax(t), 3])])
    f = machine_factor()
    speed = Speed(*(float(c) for c in coef), scale=f, seconds=_clock() - start)
    _SPEEDS[key] = speed
    return speed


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


def estimate_seconds(P, band: float, omega=None, line: float = 0.05,
                     closed_loop: bool = False, controller_poles: float | None = None,
                     speed: Speed | None = None) -> dict:
    """Time and memory of ``exact``'s PDE computations: the work they do, counted as
    the code does it (:func:`work_model`), times what that work costs on this machine
    (:func:`speed_for`).

    The work is calls of :meth:`~phsdesign.plant.exact.ExactPlant.propagate`, each k
    points of S segment steps (the growth segments of constant pieces, the Magnus
    segments of varying ones): seconds ``call + point k + segment S + step k S``.

    - Frequency response (:func:`_response_work`): constant coefficients one call with
      every point (and as much again for G from the bases); varying ones per group of
      points with the same base segments K (a power of 2 times the least, as
      ExactPlant.transfer groups them) the Richardson levels K, 2K, 4K, ...
      (RESPONSE_LEVELS, capped like transfer's loop). Along s = w (j + line), and on
      the axis for a lossless plant.
    - Open-loop spectrum (:func:`_spectrum_work`) of :func:`root_count` roots: the grid
      of :func:`axis_roots` (its own rule for the points) and Illinois (lossless), or
      the damping homotopy; the counts of :func:`certify` on rectangles of CHUNK roots
      (samples from the integral of the phase-rate bound, per root and per rectangle),
      each at the segments its top needs; the round-off estimate (constant
      coefficients). Varying coefficients: the search at K / COARSE (the grid or the
      homotopy but its last step), a pass at K = band_segments(band) next to its roots
      with the counts, and one at 2K next to those without them (the Richardson pair;
      :func:`axis_roots_near` for a lossless plant, Muller for a damped one).
    - Closed loop: Muller from its seeds, the counts and the round-off estimate, for
      the open loop's roots plus ``controller_poles`` (default: a quarter more plus
      10), each point also evaluating the controller (CONTROLLER_POINT_SECONDS).
    - The spectra times OTHER_WORK (their own arithmetic besides propagating), plus
      FIXED_SECONDS each.

    The costs: SPEED_TABLE's row for the kind of plant (fitted to whole runs here)
    scaled by :func:`machine_factor`, a kernel of the same small-matrix work timed once
    per process (about 10 ms), so that a machine twice as slow gets estimates twice as
    long; a kind not in the table is timed on the plant itself (:func:`calibrate`).
    Measured on the shipped configs, three of their designs, a tapered beam, one with
    a constant tip segment and a piecewise string (bands up to 3.3e6 rad/s, 0.2 to
    120 s): the estimate within 0.55 to 1.9 of the PDE computations' time (the
    kernel's own noise included), and the predicted Magnus steps within 0.84 to 1.2 of
    ``ExactPlant.work``. (``exact``'s other parts, the convergence table and the
    refined closed loops, are estimated by :mod:`phsdesign.limits`.)

    Returns ``seconds``, ``response_seconds`` (the frequency response's part),
    ``steps`` (segment steps, ExactPlant.work's unit; None for constant coefficients,
    as ``exact`` reports the steps done only for Magnus products), ``work_steps``
    (always), ``bytes`` (:func:`estimate_bytes`), ``phases`` (seconds per phase) and
    ``calibration`` (:meth:`Speed.summary`).
    """
    work = work_model(P, band, omega, line, closed_loop, controller_poles)
    speed = speed_for(P) if speed is None else speed
    resp = work.seconds(speed, "response")
    phases = {}
    for name in ("open loop", "closed loop"):
        sec = work.seconds(speed, name)
        if sec:
            phases[name] = OTHER_WORK * sec + FIXED_SECONDS * speed.scale
    if resp:
        phases["response"] = resp
    steps = work.steps()
    return {"seconds": float(sum(phases.values())), "response_seconds": float(resp),
            "steps": None if P.constant else steps, "work_steps": steps,
            "bytes": estimate_bytes(P, work), "phases": phases,
            "calibration": speed.summary()}


def estimate_bytes(P, work: Work) -> float:
    """Peak memory of the work (BASE_BYTES and the arrays of its largest call)."""
    from ..plant.exact import MAGNUS_BLOCK_ENTRIES

    k = max((r[2] for r in work.rows), default=1.0)
    nn = float(P.n * P.n) * (1.0 if P.fast else 2.0)
    if P.constant:
        return float(BASE_BYTES + CONSTANT_ARRAYS * 16.0 * k * nn)
    return float(BASE_BYTES + MAGNUS_ARRAYS * 16.0 * max(2.0 * MAGNUS_BLOCK_ENTRIES,
                                                         2.0 * k * nn))


def check_band(band: float, w_design: float, key: str, force: bool = False,
               plant=None, omega=None, closed_loop: bool = True):
    """Refuse a band whose certified spectra would take too long (limits.check), by
    :func:`estimate_seconds` on the exact ``plant``, else from the band relative to the
    default. Returns the estimate."""
    from .. import limits

    est = ({"seconds": 5.0 * band / (BAND_FACTOR * w_design), "steps": None}
           if plant is None else estimate_seconds(plant, band, omega, closed_loop=closed_loop))
    limits.check(limits.Estimate(f"the exact spectra up to {band:.3g} rad/s",
                                 est.get("bytes", 200e6), est["seconds"]), key, force)
    return est
