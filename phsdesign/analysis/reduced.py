"""How good is a reduced controller? The measures of ``phsdesign reduce``.

For a reduced controller G_r against the full one G (both y -> y_c):

- the passivity test (:mod:`phsdesign.analysis.passivity`): SPR, margin;
- the relative H-infinity error over the plant's band,
  max_w ||G(jw) - G_r(jw)||_2 / max_w ||G(jw)||_2 for w in [w_1 / 10, w_max] (w_1,
  w_max the lowest and highest eigenfrequencies of the plant), with the worst frequency;
- the closed loop with the plant (:func:`phsdesign.analysis.verify.verify_pair`):
  verdict, spectral abscissa, noise floor, certificate;
- the paper's scenario on the plant: the largest deviation of the tip displacement from
  the full controller's, relative to the full controller's peak |w(b, t)|, and the final
  value w(b, t_end).
"""

from __future__ import annotations

import csv
import io as _io
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controller import Controller
from ..errors import AssumptionError, ConfigError, SolverError
from ..limits import MAX_SIZES, check_count
from ..numerics import FrequencyResponse
from ..plant.discretize import PHSystem
from ..synthesis.reduce import DEFAULT_METHOD, METHODS, Reduction, balred_anchor, reduce
from ..threads import blas_threads
from .passivity import passivity
from .simulate import Scenario, response_signal, simulate
from .verify import VERDICT_UNSTABLE, verdict_text, verify_pair

#: Frequencies of the H-infinity error grid.
HINF_POINTS = 800
#: ``accurate_below``: the reduced gain matches the full one to this (pointwise relative
#: error ||G - G_r|| / ||G||) at every frequency below it.
ACCURACY_RTOL = 0.1
SWEEP_FIELDS = ("method", "order", "positive_real", "strictly_positive_real", "margin",
                "hinf_relative_error", "hinf_worst_frequency", "accurate_below", "verdict",
                "stable",
                "abscissa", "noise_floor", "tip_deviation", "final_tip_displacement",
                "time_s")


@dataclass(frozen=True)
class Reference:
    """What every reduced controller is compared with: the full controller, the plant,
    the scenario and the full controller's response on them."""

    full: Controller
    plant: PHSystem
    scenario: Scenario
    w_tip: np.ndarray
    band: tuple
    freq: np.ndarray
    G: np.ndarray
    config: dict
    timings: dict = field(default_factory=dict)

    @property
    def peak(self) -> float:
        return float(np.abs(self.w_tip).max())


def plant_band(plant: PHSystem) -> tuple[float, float]:
    """[w_1 / 10, w_max] from the plant's eigenfrequencies (rad/s)."""
    from .spectrum import plant_spectrum

    w = np.abs(plant_spectrum(plant).imag)
    w = w[w > 1e-9 * max(w.max(), 1.0)]
    return float(w.min() / 10.0), float(w.max())


def reference(full: Controller, plant: PHSystem, scen: Scenario, config: dict) -> Reference:
    """Simulate the full controller once and evaluate its frequency response."""
    t0 = time.perf_counter()
    s = simulate(full, scen, plant=plant, energy_balance=False)
    band = plant_band(plant)
    freq = np.geomspace(band[0], band[1], HINF_POINTS)
    G = FrequencyResponse(full.Ac, full.By, full.Cc, full.Dc, 1j * freq[::200])(1j * freq)
    return Reference(full=full, plant=plant, scenario=scen, w_tip=response_signal(s.plant),
                     band=band, freq=freq, G=G, config=config,
                     timings={"reference": time.perf_counter() - t0})


def hinf_error(ref: Reference, c: Controller) -> tuple[float, float, float, np.ndarray]:
    """(relative H-infinity error over the band, worst frequency, the frequency below
    which the pointwise relative error stays under ACCURACY_RTOL, ||G_r(jw)||_2 on the
    band's grid)."""
    Gr = FrequencyResponse(c.Ac, c.By, c.Cc, c.Dc, 1j * ref.freq[::200])(1j * ref.freq)
    err = np.linalg.norm(ref.G - Gr, ord=2, axis=(1, 2))
    gain = np.linalg.norm(ref.G, ord=2, axis=(1, 2))
    k = int(np.argmax(err))
    bad = np.flatnonzero(err > ACCURACY_RTOL * gain)
    below = float(ref.freq[bad[0]]) if bad.size else float(ref.freq[-1])
    return (float(err[k] / gain.max()), float(ref.freq[k]), below,
            np.linalg.norm(Gr, ord=2, axis=(1, 2)))


def evaluate(ref: Reference, c: Controller, method: str) -> dict:
    """Every measure of the module docstring for one reduced (or anchor) controller.

    An unstable loop is not simulated: its response diverges, and its tip deviation is
    recorded as infinite (the final value as nan).
    """
    t0 = time.perf_counter()
    with blas_threads(ref.plant.n + c.n):
        p = passivity(c)
        e, wf, below, sigma = hinf_error(ref, c)
        loop = verify_pair(ref.plant, c)
        if loop.verdict == VERDICT_UNSTABLE:
            w = np.full_like(ref.w_tip, np.nan)
            dev = float("inf")
        else:
            s = simulate(c, ref.scenario, plant=ref.plant, energy_balance=False)
            w = response_signal(s.plant)
            dev = float(np.abs(w - ref.w_tip).max() / ref.peak) if np.all(np.isfinite(w)) \
                else float("inf")
    return {"method": method, "order": c.n, "positive_real": p.positive_real,
            "strictly_positive_real": p.strictly_positive_real, "margin": p.margin,
            "passivity": p.summary(),
            "hinf_relative_error": e, "hinf_worst_frequency": wf, "band": list(ref.band),
            "accurate_below": below, "accuracy_rtol": ACCURACY_RTOL,
            "verdict": loop.verdict, "stable": loop.stable, "abscissa": loop.max_real,
            "noise_floor": loop.noise_floor,
            "certificate_holds": None if loop.certificate is None else
            loop.certificate["holds"],
            "certificate_abscissa_bound": None if loop.certificate is None else
            float(loop.certificate["abscissa_bound"]),
            # the printed verdict line, as verify prints it (noise floor, certificate)
            "_verdict_text": verdict_text(loop),
            "tip_deviation": dev, "final_tip_displacement": float(w[-1]),
            "final_tip_displacement_full": float(ref.w_tip[-1]),
            "peak_tip_displacement_full": ref.peak, "plant_n_c": ref.plant.n,
            "time_s": time.perf_counter() - t0, "_w_tip": w, "_sigma": sigma}


@dataclass(frozen=True)
class ReduceResult:
    reduction: Reduction
    measures: dict
    reference: Reference
    search: list = field(default_factory=list)

    def summary(self) -> dict:
        m = {k: v for k, v in self.measures.items() if not k.startswith("_")}
        return {"controller": self.reduction.controller.summary(),
                **self.reduction.summary(), **m,
                "tolerance_search": [{k: v for k, v in r.items() if not k.startswith("_")
                                      and k != "passivity"} for r in self.search]}


def reduce_to(ref: Reference, order: int, method: str = DEFAULT_METHOD) -> ReduceResult:
    red = reduce(ref.full, order, method)
    return ReduceResult(red, evaluate(ref, red.controller, method), ref)


def smallest_order(ref: Reference, tolerance: float, method: str = DEFAULT_METHOD,
                   max_order: int | None = None) -> ReduceResult:
    """The smallest order whose tip deviation is at most ``tolerance`` (and that is
    SPR and stable on the plant); orders are tried from the number of ports upward."""
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ConfigError("--tolerance", "a positive relative tip deviation (e.g. 0.01)",
                          repr(tolerance))
    top = min(ref.full.n, max_order or ref.full.n)
    tried = []
    for r in range(ref.full.m, top + 1):
        res = reduce_to(ref, r, method)
        m = res.measures
        tried.append(m)
        if m["tip_deviation"] <= tolerance and m["strictly_positive_real"] and m["stable"]:
            return ReduceResult(res.reduction, m, ref, tried)
    raise AssumptionError(f"no order up to {top} keeps the tip deviation within "
                          f"{tolerance:g} (best {min(t['tip_deviation'] for t in tried):.3g} "
                          f"at order {min(tried, key=lambda t: t['tip_deviation'])['order']})")


def parse_orders(text: str) -> list[int]:
    """``a:b:step`` (b included) -> orders."""
    parts = str(text).split(":")
    try:
        a, b, st = (int(p) for p in parts)
    except ValueError:
        a = b = st = None
    if a is None or a < 1 or st < 1 or b < a:
        raise ConfigError("--sweep", "start:stop:step orders with 1 <= start <= stop, e.g. "
                          "2:40:2", repr(text))
    check_count((b - a) // st + 1, MAX_SIZES, "--sweep", "orders")
    return list(range(a, b + 1, st))


def sweep(ref: Reference, orders, methods=(DEFAULT_METHOD,), anchor: bool = True,
          progress=None) -> list[dict]:
    """The measures at every order for each method, and for ``control.balred``."""
    rows = []
    for r in orders:
        if not ref.full.m <= r <= ref.full.n:
            raise ConfigError("--sweep", f"orders between the number of ports "
                              f"{ref.full.m} and the controller's {ref.full.n}", f"{r}")
    for method in methods:
        if method not in METHODS:
            raise ConfigError("--method", f"one of {list(METHODS)} or 'all'", repr(method))
        for r in orders:
            try:
                rows.append(reduce_to(ref, r, method).measures)
            except SolverError as exc:
                rows.append({"method": method, "order": r, "verdict": f"failed: {exc}"})
            if progress:
                progress(len(rows))
    if anchor:
        for r in orders:
            try:
                rows.append(evaluate(ref, balred_anchor(ref.full, r), "balred"))
            except Exception as exc:  # python-control/slycot failing at an order
                rows.append({"method": "balred", "order": r,
                             "verdict": f"failed: {type(exc).__name__}: {exc}"})
            if progress:
                progress(len(rows))
    return rows


# ------------------------------------------------------------------ files
def write_reduction(res: ReduceResult, out, plot: bool = True, mat: bool = False) -> dict:
    """A controller folder: controller.npz (the contract), reduce.json, reduce.png and
    the plant's config.yaml (so that verify and simulate find the plant)."""
    from .. import files as io
    from ..controller import mat_arrays

    c = res.reduction.controller
    timings = {"evaluate": res.measures["time_s"], **res.reference.timings}

    def figures():
        from .. import plots

        return {"reduce": plots.reduce_figure(res)}

    # one unit, as a design folder: a re-run replaces the folder whole
    with io.FolderTransaction(out, kind="reduce") as tx:
        st = tx.stage
        files = {"controller": io.save_npz(st / "controller.npz", c.arrays())}
        if mat:
            files["mat"] = io.save_mat(st / "controller.mat", mat_arrays(c))
        files = io.write_result_set(st, "reduce", res.reference.config, res.summary(),
                                    timings, files, figures if plot else None)
    return tx.final(files)


def sweep_csv(rows) -> str:
    buf = _io.StringIO()
    w = csv.writer(buf)
    w.writerow(SWEEP_FIELDS)
    for r in rows:
        w.writerow(["" if r.get(k) is None else (f"{r[k]:.6g}" if isinstance(r.get(k), float)
                                                 else r[k]) for k in SWEEP_FIELDS])
    return buf.getvalue()


def write_sweep(rows, ref: Reference, out, plot: bool = True, timings=None) -> dict:
    from .. import files as io

    clean = [{k: v for k, v in r.items() if not k.startswith("_") and k != "passivity"}
             for r in rows]
    summary = {"controller": ref.full.summary(), "plant_n_c": ref.plant.n,
               "band": list(ref.band), "rows": clean}

    def figures():
        from .. import plots

        return {"reduce_sweep": plots.reduce_sweep_figure(rows, ref)}

    with io.ResultSet(Path(out)) as rs:  # one unit
        files = {"csv": io.atomic_write_text(rs.stage / "reduce_sweep.csv", sweep_csv(rows))}
        files = io.write_result_set(rs.stage, "reduce_sweep", ref.config, summary,
                                    timings or {}, files, figures if plot else None)
    return rs.final(files)
