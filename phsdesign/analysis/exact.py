"""Verification against the PDE itself (``phsdesign exact``).

A refined discretization shares the scheme's dispersion error, so it is not the real
beam. Here the plant is the exact frequency-domain model of
:mod:`phsdesign.plant.exact`, and:

- **open-loop spectrum**: the zeros of chi(s), for every boundary of
  ``plant.boundary`` (held, free, driven, rigid bodies, at either end). Lossless plants:
  chi(jw) is real
  (:meth:`~phsdesign.plant.exact.ExactPlant.char_normalized`), its sign changes on a grid
  are refined by the Illinois method to 1e-14 relative. Damped plants: the lossless roots
  followed by Muller's method while the damping grows from 0 to its value (a homotopy
  in 8 steps). Either way the argument principle on rectangles along the band proves that
  no zero is missing (:mod:`phsdesign.analysis.pde_spectrum`). Eigenvalues at s = 0
  (rigid-body modes of free ends, or static strains locked in by held ones) come first,
  as frequency 0 (``zero_roots`` in the summary); they have no relative error and the
  comparisons below leave them out.
- **convergence**: the discretized plant's eigenvalues at several sizes against the exact
  ones, with the observed order (2 for the staggered grid).
- **validity range**: the relative error of the design model's G(s) against the exact
  one along the line s = w (j + zeta_line) (zeta_line = 0.05 by default: on the imaginary
  axis itself both have poles, and an error of dw in a resonance frequency reads as
  dw / (zeta_line w)); the range [w_min, w_max] from the lowest frequency up to where it
  first exceeds the tolerance (1 %).
- **closed loop with the PDE** (given a controller): the zeros of chi_cl(s), started from
  the closed-loop eigenvalues of refined discretizations, from the open-loop exact
  spectrum and from the controller's poles, refined by Muller's method to 1e-13 and
  certified by the argument principle on rectangles covering Im in [0, band].
- **decay law**: the damping of the closed-loop PDE poles above the design model's
  frequencies, |Re lambda| ~ c w^-p, fitted to the envelope (the largest |Re| in each
  of 8 logarithmic bins) and to all poles; and the refined discretizations' abscissae
  against the PDE loop's own abscissa below the frequency where their spectra end.
- **frequency-domain passivity**: lambda_min(G_c(jw) + G_c(jw)^H) of the controller, and
  |G(jw) + G(jw)^H| / |G(jw)| of the exact plant (0 for a lossless plant: a check of the
  port definitions).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controller import Controller
from ..errors import ConfigError
from ..numerics import EPS, FrequencyResponse
from ..plant.exact import ExactPlant
from ..threads import blas_threads
from .pde_spectrum import (
    ZeroSet,
    abscissa_bound,
    controller_eig,
    controller_response,
    pde_loop,
    plant_spectrum,
)
from .spectrum_cost import (
    BAND_FACTOR,
    MAX_RESPONSE_SEGMENTS,
    check_frequencies,
    estimate_seconds,
    response_segments,
)

DEFAULT_TOL = 0.01
DEFAULT_LINE = 0.05
#: --line: the comparison line s = w (j + LINE) lies between these: closer to the axis
#: the poles of both transfer matrices amplify round-off (by about 1 / LINE) past the
#: validity table's tolerance of 1e-6; LINE = 1 is the 45 degree diagonal.
LINE_RANGE = (1e-6, 1.0)
#: Refined sizes whose closed loops seed the search and are compared with the PDE.
REFINED = (100, 200, 400)


def refined_sizes(cfg: dict, sizes=REFINED) -> list[int]:
    """``sizes`` rounded up to what the plant's discretization admits (fem elements of
    degree p: multiples of p x the number of variables; 100 -> 104 for the beam at p = 2)."""
    from ..spec import config as config_mod

    plant = cfg["plant"]
    step = config_mod.plant_size_step(plant)
    return [int(-(-int(n) // step) * step) for n in sizes]


# ------------------------------------------------------------------ inputs
def parse_omega(text: str) -> np.ndarray:
    """``lo:hi:n`` -> n log-spaced frequencies [rad/s]."""
    try:
        lo, hi, n = text.split(":")
        lo, hi, n = float(lo), float(hi), int(n)
    except ValueError:
        raise ConfigError("--omega", "lo:hi:n (rad/s, log-spaced), e.g. 1e2:1e6:2000",
                          repr(text)) from None
    if not (0 < lo < hi and np.isfinite(hi) and 2 <= n <= 1_000_000):
        raise ConfigError("--omega", "0 < lo < hi and 2 <= n <= 1e6", repr(text))
    return np.logspace(np.log10(lo), np.log10(hi), n)


def check_work(P: ExactPlant, cfg: dict, band: float, w_design: float, omega, line: float,
               ctrl: Controller | None, sizes=None, refined=REFINED,
               force: bool = False) -> dict:
    """Estimate every part of ``exact`` before it starts and refuse (limits.check) what
    exceeds the limits, naming the option of the part that costs most: the PDE's
    spectra (--band), the frequency response (--omega), the convergence table's
    discretized plants (plant.n_c: n_c to 8 n_c states), and with a controller the
    refined closed loops and its eigenvalues (CONTROLLER: their size grows with its
    order). Returns the PDE estimate (:func:`estimate_seconds`) for the result."""
    from .. import limits
    from ..spec import config as config_mod

    # a part beyond what the exact plant can compute has no finite time (its bound is
    # refused after the estimates, with or without --force)
    inf = float("inf")
    w_top = float(np.max(omega))
    band_ok = bool(response_segments(P, band * (-0.01 + 1j))[0] <= MAX_RESPONSE_SEGMENTS)
    tops = [w_top * (1j + line)] + ([1j * w_top] if P.lossless else [])
    resp_ok = bool(np.all(response_segments(P, np.array(tops)) <= MAX_RESPONSE_SEGMENTS))
    cl = ctrl is not None
    pde = {"seconds": inf, "steps": None}
    if band_ok and resp_ok:
        pde = estimate_seconds(P, band, omega, line, closed_loop=cl)
        fr = float(pde.get("response_seconds") or 0.0)
        spectra = pde["seconds"] - fr
    elif band_ok:
        spectra, fr = estimate_seconds(P, band, None, line, closed_loop=cl)["seconds"], inf
    else:  # Weyl's count still says what the band asks for (constant coefficients)
        spectra = (estimate_seconds(P, band, None, line, closed_loop=cl)["seconds"]
                   if P.constant else inf)
        fr = 0.0
    parts = {"--band": limits.Estimate(f"the exact spectra up to {band:.3g} rad/s", 200e6,
                                       spectra),
             "--omega": limits.Estimate(f"the exact frequency response at {omega.size} "
                                        f"frequencies up to {float(omega.max()):.3g} rad/s",
                                        200e6, fr)}
    dense = config_mod.dense_discretization(cfg["plant"])
    n0 = int(cfg["plant"]["n_c"])
    conv = None
    for n in (sizes if sizes is not None else [n0, 2 * n0, 4 * n0, 8 * n0]):
        e = limits.plant_assembly(int(n), dense) + limits.closed_loop(int(n), True)
        conv = e if conv is None else conv + e
    if conv is not None:
        parts["plant.n_c"] = conv
    if ctrl is not None:
        c = limits.closed_loop(ctrl.n, True) + limits.closed_loop(n0 + ctrl.n, True)
        for n in refined_sizes(cfg, refined):
            c = c + limits.plant_assembly(n, dense) + limits.closed_loop(n + ctrl.n, True)
        parts["CONTROLLER"] = c
    key = max(parts, key=lambda k: parts[k].seconds)
    what = "exact's work (" + ", ".join(f"{k}: {limits._fmt_time(e.seconds)}"
                                         for k, e in parts.items()) + ")"
    limits.check(limits.Estimate(what, max(e.bytes for e in parts.values()),
                                 sum(e.seconds for e in parts.values())), key, force,
                 hint="--force runs it anyway" + ("" if band_ok and resp_ok else
                                                  ", within the bounds of --band and "
                                                  "--omega"))
    return pde


# ------------------------------------------------------------------ comparisons
def branch_ends(P: ExactPlant, h: float) -> np.ndarray:
    """The frequencies 2 c / h where the staggered grid's dispersion relation
    w = (2 c / h) sin(k h / 2) ends, one per wave speed c = sqrt(L_q L_p) of each
    (strain, momentum) pair (at the domain's midpoint): the discrete modes there have
    zero group velocity and are the least damped of a refined loop."""
    zm = np.array([0.5 * (P.a + P.b)])
    return np.sort([2.0 * float(np.sqrt(P.pde.L_at(q, zm)[0] * P.pde.L_at(p, zm)[0])) / h
                    for q, p in P.pde.pairs])


def match(ref: np.ndarray, approx: np.ndarray) -> np.ndarray:
    """For each reference value, the nearest of ``approx``."""
    approx = np.asarray(approx)
    return np.array([approx[np.argmin(np.abs(approx - z))] for z in ref])


def convergence_table(cfg: dict, exact: np.ndarray, sizes, modes: int = 5,
                      lossless: bool = True) -> dict:
    """The discretized plant's lowest eigenvalues at ``sizes`` against the exact ones:
    relative errors and the observed order log(e_i / e_i+1) / log(h_i / h_i+1). The
    eigenvalues at s = 0 (rigid-body modes, static strains) have no relative error:
    the table compares the lowest nonzero ones.

    Each row has the first-order round-off bound of each mode, ``noise_floor`` =
    eps rho(A) / |lambda| (rho(A) = ||A||_2 for a normal A: the lossless Galerkin
    models, A = J, and the Kelvin-Voigt ones nearly): an error below it cannot be told
    from round-off, so an order is observed only between two errors above their
    bounds. A spectral model is at round-off from its smallest size, and its errors
    then grow with n like the bound; with Kelvin-Voigt damping the overdamped real
    branch (growing like n^4) sets rho(A), and the finest sizes' errors are at
    round-off. ``at_roundoff``: every error is within its bound."""
    from ..spec import config as config_mod

    exact = np.asarray(exact)
    ref = exact[exact != 0][:modes]
    rows, hs = [], []
    for n in sizes:
        Ph = config_mod.build_plant(cfg, n)
        ev = np.linalg.eigvals(Ph.A)
        floor = EPS * float(np.abs(ev).max(initial=0.0)) / np.abs(ref)
        ev = ev[ev.imag >= 0]  # with the real ones (a damped rigid mode, s = -c/rho)
        got = match(ref, ev)
        err = np.abs(got - ref) / np.abs(ref)
        hs.append(Ph.h)
        rows.append({"n_c": int(n), "h": Ph.h,
                     "eigenfrequencies" if lossless else "eigenvalues":
                     got.imag.tolist() if lossless else [[z.real, z.imag] for z in got],
                     "relative_error": err.tolist(), "noise_floor": floor.tolist()})
    orders = []
    for a, b, ha, hb in zip(rows[:-1], rows[1:], hs[:-1], hs[1:], strict=False):
        ea, eb = np.array(a["relative_error"]), np.array(b["relative_error"])
        with np.errstate(all="ignore"):
            o = np.log(ea / eb) / np.log(ha / hb)
        o[(ea <= np.array(a["noise_floor"])) | (eb <= np.array(b["noise_floor"]))] = np.nan
        orders.append(o.tolist())
    table = np.array(orders, float)
    at_roundoff = bool(ref.size) and all(
        np.all(np.array(r["relative_error"]) <= np.array(r["noise_floor"])) for r in rows)
    return {"modes": int(ref.size), "exact": ref.imag.tolist() if lossless else
            [[z.real, z.imag] for z in ref], "rows": rows, "order": orders,
            "observed_order": (float(np.nanmedian(table))
                               if np.isfinite(table).any() else float("nan"))
            if orders and ref.size else None, "at_roundoff": at_roundoff}


def validity_range(omega, err, tol: float) -> list | None:
    """[w_min, w_max]: from the lowest frequency up to the last one before the error
    first exceeds ``tol`` (None when it exceeds it at the lowest)."""
    bad = np.flatnonzero(~(err <= tol))
    if bad.size and bad[0] == 0:
        return None
    last = omega.size - 1 if not bad.size else bad[0] - 1
    return [float(omega[0]), float(omega[last])]


#: Tolerances of the validity table in exact.json.
VALIDITY_TABLE = (1e-6, 1e-4, 0.01, 0.02, 0.05, 0.1, 0.2)


def controller_passivity(ctrl: Controller, omega, eig=None) -> np.ndarray:
    """lambda_min(G_c(jw) + G_c(jw)^H) at ``omega``."""
    fr = controller_response(ctrl, [1j * omega[0], 1j * omega[-1]], eig)
    G = fr(1j * np.asarray(omega))
    H = G + np.conj(np.swapaxes(G, 1, 2))
    return np.linalg.eigvalsh(H)[:, 0]


# ------------------------------------------------------------------ result
@dataclass(frozen=True)
class ExactResult:
    name: str
    model: str
    config: dict
    source: Path | None
    folder: Path | None
    lossless: bool
    omega: np.ndarray
    G_exact: np.ndarray
    G_model: np.ndarray
    G_error_estimate: np.ndarray
    error: np.ndarray
    line: float
    tol: float
    validity: list | None
    port_check: float | None          # max |G + G^H| / |G| (lossless plants)
    port_curve: np.ndarray | None
    design_w_max: float
    open_loop: ZeroSet
    convergence: dict
    controller: Controller | None = None
    closed_loop: ZeroSet | None = None
    decay: dict | None = None
    refined: list = field(default_factory=list)
    closed_convergence: dict | None = None
    controller_pr: np.ndarray | None = None
    design_loop: dict | None = None
    timings: dict = field(default_factory=dict)
    #: the estimate made before the work and the work done
    #: (:func:`phsdesign.analysis.spectrum_cost.estimate_seconds`)
    work: dict = field(default_factory=dict)

    @property
    def certified(self) -> bool:
        return self.open_loop.certified and (self.closed_loop is None
                                             or self.closed_loop.certified)

    @property
    def stable_in_band(self) -> bool | None:
        """Every closed-loop PDE pole in the band certified and left of the axis by more
        than its error estimate (:func:`phsdesign.analysis.pde_spectrum.abscissa_bound`)."""
        if self.closed_loop is None:
            return None
        return bool(self.closed_loop.certified and abscissa_bound(self.closed_loop) < 0)

    @property
    def exit_status(self) -> int:
        """0: every spectrum certified (and, with a controller, no closed-loop PDE pole
        with Re >= 0 in the band); 1 otherwise."""
        if not self.certified:
            return 1
        return 0 if self.stable_in_band in (None, True) else 1

    def arrays(self) -> dict:
        out = {"omega": self.omega, "G_exact": self.G_exact, "G_model": self.G_model,
               "G_error_estimate": self.G_error_estimate, "relative_error": self.error,
               "line_damping": np.float64(self.line),
               "open_loop_eigenvalues": self.open_loop.roots}
        for row in self.convergence["rows"]:
            out[f"convergence_n{row['n_c']}"] = np.asarray(row["relative_error"])
        if self.closed_loop is not None:
            out["closed_loop_poles"] = self.closed_loop.roots
            out["controller_min_eig_G_plus_GH"] = self.controller_pr
        if self.port_curve is not None:
            out["plant_G_plus_GH_relative"] = self.port_curve
            for r in self.refined:
                out[f"refined_n{r['n_c']}_eigenvalues"] = r["eigenvalues"]
        return out

    def summary(self) -> dict:
        ol = self.open_loop.roots
        out = {"name": self.name, "model": self.model,
               "source": None if self.source is None else str(self.source),
               "plant": "lossless" if self.lossless else "damped",
               "exit_status": self.exit_status, "certified": self.certified,
               "band": self.open_loop.w_max,
               "design_model_max_frequency": self.design_w_max,
               "open_loop": self.open_loop.summary(),
               "convergence": self.convergence,
               "frequency_response": {"omega": [float(self.omega[0]), float(self.omega[-1]),
                                                int(self.omega.size)],
                                      "line_damping": self.line, "tolerance": self.tol,
                                      "max_relative_error": float(np.nanmax(self.error)),
                                      "max_error_estimate": float(self.G_error_estimate.max()),
                                      "port_check": self.port_check},
               "validity_range": self.validity,
               "validity_table": [{"tolerance": tl, "range": validity_range(
                   self.omega, self.error, tl)} for tl in VALIDITY_TABLE],
               "lowest_frequency_error": float(self.error[0]),
               "estimate": dict(self.work)}
        if self.lossless:
            out["eigenfrequencies"] = ol.imag.tolist()
        else:
            out["eigenvalues"] = [[z.real, z.imag] for z in ol]
        if self.open_loop.error_estimate is not None:
            out["eigenvalue_error_estimate"] = self.open_loop.error_estimate.tolist()
            out["eigenvalue_max_error_estimate"] = float(np.max(
                self.open_loop.error_estimate, initial=0.0))
        if self.closed_loop is not None:
            cl = self.closed_loop
            out.update({
                "controller": self.controller.summary(),
                "closed_loop_poles": [[z.real, z.imag] for z in cl.roots],
                "closed_loop": cl.summary(),
                "closed_loop_pole_error_estimate": (cl.error_estimate.tolist()
                                                    if cl.error_estimate is not None else None),
                "closed_loop_abscissa": float(cl.roots.real.max()) if cl.roots.size else None,
                "closed_loop_abscissa_bound": abscissa_bound(cl) if cl.roots.size else None,
                "stable_in_band": self.stable_in_band,
                "decay_law": self.decay,
                "refined": [{k: v for k, v in r.items() if k != "eigenvalues"}
                            for r in self.refined],
                "closed_loop_convergence": self.closed_convergence,
                "design_loop_vs_pde": self.design_loop,
                "controller_passivity": {
                    "min_eig_G_plus_GH": float(np.min(self.controller_pr)),
                    "at": float(self.omega[int(np.argmin(self.controller_pr))])},
            })
        return out


def _load(target, config=None, overrides=()):
    """(cfg, controller source or None) of a config path, or a design/controller."""
    from ..files import as_source
    from ..spec import config as config_mod
    from .verify import plant_config

    if isinstance(target, dict) or (isinstance(target, (str, Path)) and
                                    Path(target).suffix in (".yaml", ".yml")):
        if config is not None:
            raise ConfigError("--config", "no --config when the target is itself a config",
                              str(config))
        cfg = target if isinstance(target, dict) else \
            config_mod.load_config(target, list(overrides))
        if isinstance(target, dict) and overrides:
            cfg = config_mod.apply_overrides(cfg, overrides)
        return cfg, None
    src = as_source(target)
    return plant_config(src, config, overrides), src


def exact(target, config=None, overrides=(), omega=None, band: float | None = None,
          tol: float = DEFAULT_TOL, line: float = DEFAULT_LINE, sizes=None,
          refined=REFINED, force: bool = False) -> ExactResult:
    """``phsdesign exact``: the open-loop results for a config; with a design or a
    controller, also the closed loop with the PDE (module docstring)."""
    from ..controller import check_ports
    from ..plant.discretize import eigenfrequencies
    from ..plant.exact import exact_plant
    from ..spec import config as config_mod
    from .verify import design_model, verify_pair

    t, t0 = {}, time.perf_counter()
    cfg, src = _load(target, config, overrides)
    if not (np.isfinite(tol) and tol > 0):
        raise ConfigError("--tol", "a positive tolerance", repr(tol))
    lo_l, hi_l = LINE_RANGE
    if not (np.isfinite(line) and lo_l <= line <= hi_l):
        raise ConfigError("--line", f"a damping ratio of the comparison line s = w (j + "
                          f"LINE) in [{lo_l:g}, {hi_l:g}] (below, the poles of both G "
                          "amplify round-off past 1e-6; 1 is the 45 degree diagonal)",
                          repr(line))
    ctrl = None if src is None else src.controller
    if ctrl is not None and ctrl.discrete:
        raise ConfigError(str(src.path) if src.path is not None else "TARGET",
                          "a config, a design or a continuous controller (dt = 0): the "
                          "closed loop with the PDE is continuous-time (a sampled-data "
                          "controller is verified on discretized plants: phsdesign verify)",
                          f"a discrete controller with dt = {ctrl.dt:g} s")
    if ctrl is not None:
        check_ports(ctrl, config_mod.plant_ports(cfg["plant"]),
                    "--config" if config is not None else "plant")
    P = exact_plant(cfg)
    model = design_model(src, cfg, config, overrides)
    w_model = eigenfrequencies(model)
    w_design = float(w_model.max())
    if band is None:
        band = BAND_FACTOR * w_design
    if not (np.isfinite(band) and band > 0):
        raise ConfigError("--band", "a positive frequency [rad/s]", repr(band))
    default_omega = omega is None
    if omega is None:  # a decade below the lowest mode up to the band
        omega = np.geomspace(0.1 * float(w_model.min()), band, 2000)
    omega = np.asarray(omega, float)
    w_pos = w_model[w_model > 0]
    # the time first (what --force lifts), then the bounds that hold with --force too
    estimate = check_work(P, cfg, band, w_design, omega, line, ctrl, sizes, refined,
                          force)
    check_frequencies(P, omega, line, band, float(w_pos.min()) if w_pos.size else None,
                      "--band (the default --omega ends at the band)" if default_omega
                      else "--omega")
    P.work[0] = 0
    for sing in P.singularities():
        if abs(sing) < 2 * band:
            raise ConfigError("plant.damping", "Kelvin-Voigt times tau with 1/tau above "
                              "twice the band (chi has a singularity at s = -1/tau)",
                              f"-1/tau = {sing:.4g} with band {band:.4g} rad/s")
    t["setup"] = time.perf_counter() - t0
    with blas_threads(1):
        t0 = time.perf_counter()
        s = omega * (1j + line)
        Ge, est = P.transfer(s, rtol=1e-8)
        fr = FrequencyResponse(model.A, model.B, model.C, np.zeros((model.m, model.m)),
                               probe=s[[0, -1]])
        Gm = fr(s)
        nrm = np.linalg.norm(Ge, 2, axis=(1, 2))
        err = np.linalg.norm(Gm - Ge, 2, axis=(1, 2)) / nrm
        port = port_curve = None
        if P.lossless:
            # the port check tests structure (signs and pairing of the ports), not the
            # truncation: the Magnus exponentials of a lossless plant on the axis stay
            # in its group at any step, so G + G^H = 0 holds for each Magnus product
            # to round-off, and one product (each point at its base segments, no
            # Richardson levels) checks it as the extrapolated G would
            Gj = P.transfer_product(1j * omega)
            H = Gj + np.conj(np.swapaxes(Gj, 1, 2))
            port_curve = (np.linalg.norm(H, 2, axis=(1, 2))
                          / np.linalg.norm(Gj, 2, axis=(1, 2)))
            port = float(port_curve.max())
        t["frequency_response"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        ol = plant_spectrum(P, band)
        t["open_loop"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        n0 = cfg["plant"]["n_c"]
        sizes = list(sizes) if sizes is not None else [n0, 2 * n0, 4 * n0, 8 * n0]
        conv = convergence_table(cfg, ol.roots, sizes, lossless=P.lossless)
        t["convergence"] = time.perf_counter() - t0
        cl = decay = conv_cl = pr = dl = None
        ref = []
        if ctrl is not None:
            t0 = time.perf_counter()
            seeds = []
            for n in refined_sizes(cfg, refined):
                Ph = config_mod.build_plant(cfg, n)
                # as verify judges it: balanced eigenvalues with their noise floor, and
                # the certificate where the controller has a port-Hamiltonian form
                lp = verify_pair(Ph, ctrl, "dense", label=f"refined n = {n}")
                ev = lp.spectrum.eig
                w_end = float(eigenfrequencies(Ph).max())
                wa = float(abs(ev[np.argmax(ev.real)].imag))
                # the dispersion branch ends 2c/h are the staggered grid's
                ends = branch_ends(P, Ph.h) if Ph.basis is None else np.zeros(0)
                near = float(ends[np.argmin(np.abs(ends - wa))]) if ends.size else None
                cert = lp.certificate
                ref.append({"n_c": int(n), "w_end": w_end, "eigenvalues": ev,
                            "abscissa": float(ev.real.max()), "abscissa_frequency": wa,
                            "noise_floor": lp.noise_floor, "verdict": lp.verdict,
                            "certificate_holds": None if cert is None else
                            bool(cert["holds"]),
                            "certificate_bound": None if cert is None else
                            float(cert["abscissa_bound"]),
                            "branch_ends": ends.tolist(),
                            "abscissa_over_nearest_branch_end":
                            None if near is None else wa / near})
                seeds.append(ev)
            t["refined"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            ceig = controller_eig(ctrl)
            cl, decay = pde_loop(P, ctrl, band, w_design, np.concatenate(seeds), ol.roots,
                                 ceig)
            t["closed_loop"] = time.perf_counter() - t0
            for r in ref:
                below = cl.roots[cl.roots.imag <= r["w_end"]]
                r["pde_abscissa_below_w_end"] = (float(below.real.max())
                                                 if r["w_end"] <= band and below.size else None)
                if decay is not None and decay["meaningful"]:
                    r["decay_law_at_w_end"] = -decay["c"] * r["w_end"] ** (-decay["p"])
            conv_cl = _closed_convergence(cl.roots, ref)
            dl = design_loop_distance(cl.roots, model, ctrl)
            pr = controller_passivity(ctrl, omega, ceig)
    name = ctrl.name if ctrl is not None else cfg.get("name", "plant")
    return ExactResult(
        name=name, model=cfg["plant"]["model"], config=cfg,
        source=None if src is None else src.path, folder=None if src is None else src.folder,
        lossless=P.lossless, omega=omega, G_exact=Ge, G_model=Gm, G_error_estimate=est,
        error=err, line=line, tol=tol, validity=validity_range(omega, err, tol),
        port_check=port, port_curve=port_curve, design_w_max=w_design, open_loop=ol,
        convergence=conv,
        controller=ctrl, closed_loop=cl, decay=decay, refined=ref,
        closed_convergence=conv_cl, controller_pr=pr, design_loop=dl, timings=t,
        work={"estimated_seconds": estimate["seconds"],
              "magnus_steps_estimated": estimate["steps"],
              "magnus_steps": None if P.constant else int(P.work[0]),
              "seconds": float(sum(v for k, v in t.items() if k != "setup"))})


#: Closed-loop poles compared between the design loop and the PDE loop.
DESIGN_LOOP_POLES = 8


def design_loop_distance(poles, model, ctrl, modes: int = DESIGN_LOOP_POLES) -> dict | None:
    """What the designer sees against what the beam does: the ``modes`` lowest
    closed-loop poles of the PDE (Im >= 0) against the nearest eigenvalues of the design
    model's closed loop with the same controller (relative distances)."""
    from .loop import closed_loop

    if poles.size == 0 or model is None or model.m != ctrl.m or ctrl.discrete:
        return None
    up = poles[(poles.imag >= 0) & (poles != 0)]
    if up.size == 0:
        return None
    ref = up[np.argsort(np.abs(up))][:modes]
    ev = np.linalg.eigvals(closed_loop(model, ctrl)[0])
    got = match(ref, ev)
    rel = np.abs(got - ref) / np.abs(ref)
    return {"modes": int(ref.size), "pde_poles": [[z.real, z.imag] for z in ref],
            "design_loop_poles": [[z.real, z.imag] for z in got],
            "relative_distance": rel.tolist(), "max_relative_distance": float(rel.max())}


def _closed_convergence(poles, refined, modes: int = 4) -> dict | None:
    """The lowest closed-loop PDE poles against the refined discretizations' nearest
    eigenvalues: relative errors and observed order (the sizes double)."""
    poles = poles[poles != 0]
    if poles.size == 0 or not refined:
        return None
    ref = poles[np.argsort(np.abs(poles))][:modes]
    ref = ref[np.argsort(ref.imag)]
    rows = []
    for r in refined:
        got = match(ref, r["eigenvalues"])
        rows.append({"n_c": r["n_c"], "relative_error": (np.abs(got - ref)
                                                         / np.abs(ref)).tolist()})
    orders = []
    for a, b in itertools.pairwise(rows):
        with np.errstate(all="ignore"):
            orders.append((np.log2(np.array(a["relative_error"])
                                   / np.array(b["relative_error"]))
                           / np.log2(b["n_c"] / a["n_c"])).tolist())
    return {"poles": [[z.real, z.imag] for z in ref], "rows": rows, "order": orders}


def write_result(res: ExactResult, out, plot: bool = True) -> dict:
    """exact.json, exact.npz and the figures into ``out``."""
    from .. import files as io

    def figures():
        from .. import plots

        return plots.exact_figures(res)

    with io.ResultSet(out) as rs:  # one unit
        files = {"npz": io.save_npz(rs.stage / "exact.npz", res.arrays())}
        files = io.write_result_set(rs.stage, "exact", res.config, res.summary(),
                                    res.timings, files, figures if plot else None)
    return rs.final(files)
