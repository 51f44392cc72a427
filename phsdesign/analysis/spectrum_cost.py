"""What the PDE's spectra and responses cost, said before they are computed: the work
:mod:`phsdesign.analysis.pde_spectrum` and the exact plant's frequency response do,
counted as the code does it (:func:`work_model`), times what that work costs on this
machine (:func:`speed_for`, :func:`machine_factor`, :func:`calibrate`), into seconds and
bytes (:func:`estimate_seconds`, :func:`estimate_bytes`); and the limits that refuse a
band or frequencies whose cost or round-off would be too large (:func:`check_band`,
:func:`check_band_segments`, :func:`check_frequencies`, :func:`max_frequency`).

This module sits below :mod:`phsdesign.analysis.pde_spectrum` (whose searches report
their progress against its work model), :mod:`phsdesign.analysis.exact` and
:mod:`phsdesign.analysis.verify` (exact imports verify); the search's parameters that it
models (CHUNK, LOW_POINTS, :func:`~.spectrum_plan.coarse_segments`) are in
:mod:`phsdesign.analysis.spectrum_plan`, below both.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .spectrum_plan import CHUNK, LOW_POINTS, coarse_segments

# ------------------------------------------------------------------ cost of the spectra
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
#: :func:`~.pde_spectrum.axis_roots_near` (varying coefficients, lossless): its points per root, and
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
#: The argument-principle counts (:func:`~.pde_spectrum.certify`): samples per unit of
#: the phase-rate bound's integral over the band (two vertical edges, two passes), per root (the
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
    roots are found, ``axis`` (lossless: the grid of :func:`~.pde_spectrum.axis_roots`
    and Illinois), ``homotopy`` (damped: the lossless roots on 1.1 w_max, then
    HOMOTOPY_STEPS Muller runs), ``near`` (lossless:
    :func:`~.pde_spectrum.axis_roots_near` next to the roots of the pass before),
    ``refine`` (Muller from the roots of the pass before) or ``seeds`` (Muller from the
    closed loop's seeds). With K (varying coefficients) ``axis`` and ``homotopy`` search
    at :func:`~.spectrum_plan.coarse_segments` and refine at K (the last homotopy step;
    ``near`` on the axis), as pde_spectrum's ``_plant_roots`` does. With ``count`` the
    argument principle of :func:`~.pde_spectrum.certify` on rectangles of CHUNK roots,
    each at the segments its top needs (pde_spectrum's ``_segments_for``): the first
    samples follow the phase-rate bound along the edges (its integral over the band,
    divided by MAX_STEP, per vertical edge and pass) plus the roots' own 1 / |s - r|
    near the edges (COUNT_PER_ROOT) and a minimum per rectangle. With ``roundoff`` the
    round-off estimate of each root."""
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
    """:func:`~.pde_spectrum.axis_roots_near`: NEAR_POINTS points per root, then Illinois."""
    work.add(phase + " roots", 1, NEAR_POINTS * R, mean, top)
    work.add(phase + " roots", NEAR_ILLINOIS_CALLS,
             NEAR_ILLINOIS_PER_ROOT * R / NEAR_ILLINOIS_CALLS, mean, top)


def open_loop_work(P, band: float, work: Work | None = None) -> Work:
    """:func:`~.pde_spectrum.plant_spectrum`'s calls (:func:`work_model`)."""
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


def closed_loop_work(P, band: float, roots: float, work: Work | None = None) -> Work:
    """:func:`~.pde_spectrum.closed_loop_poles`'s calls for about ``roots`` poles
    (:func:`work_model`)."""
    work = Work([]) if work is None else work
    Kc = None if P.constant else 2 * P.base_segments(np.array([1j * band]))
    _spectrum_work(P, work, band, roots, "closed loop", Kc, "seeds", roundoff=True)
    return work


def work_model(P, band: float, omega=None, line: float = 0.05, closed_loop: bool = False,
               controller_poles: float | None = None) -> Work:
    """The calls of ExactPlant.propagate that ``exact`` makes (:func:`estimate_seconds`):
    the frequency response along s = w (j + line) (and on the axis for a lossless
    plant), the open-loop spectrum (:func:`~.pde_spectrum.plant_spectrum`) and with
    ``closed_loop`` the closed loop's (:func:`~.pde_spectrum.closed_loop_poles`) with
    ``controller_poles`` more roots than the open loop (default a quarter of them plus
    10: the shipped designs add 20-40)."""
    work = Work([])
    if omega is not None:
        w = np.asarray(omega, float)
        _response_work(P, work, w * (1j + line), "response")
        if P.lossless and P.constant:  # the port check on the axis: the same work
            work.rows += [r for r in work.rows if r[0].startswith("response")]
        elif P.lossless:  # varying: one Magnus product (ExactPlant.transfer_product)
            _response_work(P, work, w * 1j, "response port check", levels=False)
    open_loop_work(P, band, work)
    if closed_loop:
        R = root_count(P, band)
        extra = 0.25 * R + 10 if controller_poles is None else float(controller_poles)
        closed_loop_work(P, band, R + extra, work)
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
      of :func:`~.pde_spectrum.axis_roots` (its own rule for the points) and Illinois
      (lossless), or the damping homotopy; the counts of
      :func:`~.pde_spectrum.certify` on rectangles of CHUNK roots (samples from the
      integral of the phase-rate bound, per root and per rectangle), each at the
      segments its top needs; the round-off estimate (constant coefficients). Varying
      coefficients: the search at K / COARSE (the grid or the homotopy but its last
      step), a pass at K = band_segments(band) next to its roots with the counts, and
      one at 2K next to those without them (the Richardson pair;
      :func:`~.pde_spectrum.axis_roots_near` for a lossless plant, Muller for a damped
      one).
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
