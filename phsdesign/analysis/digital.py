"""Digital implementation: which sample times and discretizations keep the loop stable?

The continuous controller is discretized (:mod:`phsdesign.synthesis.digital`: ZOH,
Tustin, prewarped Tustin) and closed with the plant sampled exactly by a zero-order
hold over dt (:func:`phsdesign.analysis.loop.discrete_loop`, optionally with a one-sample
computation delay). The loop is stable when its spectral radius, with its noise floor
from the eigenvalue condition numbers, is below 1.

On a lossless plant this fails at every dt: the modes above the Nyquist frequency are
damped by the strictly proper controller only like c / w^2, and sampling turns that
vanishing damping into growth (NUMERICS.md; measured here on design 1 at n = 200:
radius 1.00038 for ZOH at dt = 1e-6 s). Structural damping (``plant.damping``) makes some
dt stable. The unstable mode is named by matching the dominant z to the continuous
loop's eigenvalue lambda with e^{lambda dt} nearest to it: its frequency |Im lambda| and
whether it lies above pi / dt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controller import Controller
from ..errors import ConfigError
from ..plant.discretize import PHSystem
from ..synthesis.digital import METHODS, discretize
from ..threads import blas_threads
from .loop import discrete_loop, zoh
from .passivity import PassivityResult, passivity
from .sampling import check_dt, check_sample_time, sample_time_bounds
from .spectrum import Spectrum, dense_spectrum
from .verify import VERDICT_EIG_ONLY, LoopResult, decide, verify_pair

#: Bisection of the largest stable dt stops at this relative bracket width.
BISECT_RTOL = 0.01
LOSSLESS_HINT = ("the plant is lossless (R = 0): sampling turns the vanishing damping of "
                 "its modes above the Nyquist frequency into growth, so no sample time is "
                 "stable; add structural damping, e.g. {example}")
#: The hint's example of structural damping, per plant model.
DAMPING_EXAMPLE = {
    "timoshenko": "--set 'plant.damping={kelvin_voigt: {shear: 1e-7, bending: 1e-7}}'",
    "euler_bernoulli": "--set 'plant.damping={kelvin_voigt: {bending: 1e-7}}'",
    "wave": "--set 'plant.damping={kelvin_voigt: {strain: 1e-4}}'",
    "general": "a nonzero, positive semidefinite plant.G0 (the general class's "
               "dissipation)",
}


def lossless_hint(model: str) -> str:
    """Why no sample time works for a lossless plant, with an example of damping for
    ``model`` (plant.model)."""
    return LOSSLESS_HINT.format(example=DAMPING_EXAMPLE.get(
        model, "plant.damping (README, config reference)"))


@dataclass(frozen=True)
class DigitalLoop:
    """One discretization at one sample time, closed with the sampled plant."""

    method: str
    dt: float
    delay: int
    controller: Controller
    spectrum: Spectrum
    verdict: str
    passivity: PassivityResult | None
    unstable_mode: dict | None
    #: why the passivity verdict is what it is, when round-off decided it
    passivity_note: str | None = None

    @property
    def stable(self) -> bool:
        return self.verdict == VERDICT_EIG_ONLY

    @property
    def radius(self) -> float:
        return self.spectrum.radius

    @property
    def noise_floor(self) -> float:
        return self.spectrum.radius_noise_floor

    def summary(self) -> dict:
        p = self.passivity
        return {"method": self.method, "dt": self.dt, "delay": self.delay,
                "spectral_radius": self.radius, "noise_floor": self.noise_floor,
                "spectral_radius_interval": [self.spectrum.radius_lower,
                                             self.spectrum.radius_upper],
                "verdict": self.verdict, "stable": self.stable,
                "positive_real": None if p is None else p.positive_real,
                "strictly_positive_real": None if p is None else p.strictly_positive_real,
                "passivity": None if p is None else p.summary(),
                "passivity_note": self.passivity_note,
                "unstable_mode": self.unstable_mode,
                "prewarp_frequency": self.controller.info.get("prewarp_frequency")}


def _unstable_mode(spec: Spectrum, dt: float, cont_eigs: np.ndarray | None) -> dict | None:
    z = spec.eig
    i = int(np.argmax(np.abs(z)))
    if not np.abs(z[i]) > 1.0:
        return None
    out = {"z": [float(z[i].real), float(z[i].imag)], "radius": float(abs(z[i])),
           "alias_frequency": float(abs(np.angle(z[i])) / dt), "nyquist": float(np.pi / dt)}
    if cont_eigs is not None and cont_eigs.size:
        k = int(np.argmin(np.abs(np.exp(cont_eigs * dt) - z[i])))
        lam = cont_eigs[k]
        out.update({"continuous_eigenvalue": [float(lam.real), float(lam.imag)],
                    "frequency": float(abs(lam.imag)),
                    "above_nyquist": bool(abs(lam.imag) > np.pi / dt)})
    return out


def digital_loop(plant: PHSystem, ctrl: Controller, dt: float, method: str, delay: int = 0,
                 prewarp: float | None = None, sampled=None, cont_eigs=None,
                 with_passivity: bool = True) -> DigitalLoop:
    """Discretize ``ctrl`` at ``dt`` by ``method`` and judge the sampled-data loop."""
    cd = discretize(ctrl, dt, method, prewarp)
    with blas_threads(plant.n + cd.n + delay * cd.m):
        A, _ = discrete_loop(plant, cd, delay, sampled)
        spec = dense_spectrum(A, discrete=True)
    pas = passivity(cd) if with_passivity else None
    return DigitalLoop(method=method, dt=dt, delay=delay, controller=cd, spectrum=spec,
                       verdict=decide(spec, None), passivity=pas,
                       unstable_mode=_unstable_mode(spec, dt, cont_eigs))


@dataclass(frozen=True)
class DigitalResult:
    """Every requested method at one dt, with the sweep over dt when asked."""

    loops: list
    dt: float
    delay: int
    plant_n_c: int
    lossless: bool
    continuous_abscissa: float
    sweep: dict | None
    config: dict
    controller: Controller
    timings: dict
    #: the continuous loop (plant and the continuous controller) with its noise floor,
    #: verdict and, for a port-Hamiltonian controller, its certificate
    continuous: LoopResult | None = None
    #: (dt_min, dt_max, w_lo, w_hi) of :func:`sample_time_bounds`
    dt_bounds: tuple | None = None

    @property
    def best(self) -> DigitalLoop:
        """The method with the smallest spectral radius."""
        return min(self.loops, key=lambda lp: lp.radius)

    @property
    def stable(self) -> bool:
        return self.best.stable

    @property
    def exit_status(self) -> int:
        return 0 if self.stable else 1

    def message(self) -> str | None:
        """Why no dt works, for a lossless plant that is unstable sampled."""
        if self.lossless and not self.stable:
            return lossless_hint(self.config["plant"]["model"])
        return None

    def summary(self) -> dict:
        b = self.best
        out = {"controller": self.controller.summary(), "dt": self.dt,
               "method": b.method if len(self.loops) > 1 else self.loops[0].method,
               "methods": [lp.method for lp in self.loops], "delay": self.delay,
               "plant_n_c": self.plant_n_c, "plant_lossless": self.lossless,
               "spectral_radius": b.radius, "noise_floor": b.noise_floor,
               "stable": b.stable, "verdict": b.verdict,
               "positive_real": None if b.passivity is None else b.passivity.positive_real,
               "continuous_abscissa": self.continuous_abscissa,
               "continuous_loop": None if self.continuous is None else {
                   k: v for k, v in self.continuous.summary().items()
                   if k in ("verdict", "stable", "max_real", "noise_floor",
                            "max_real_interval", "certificate")},
               "sample_time_bounds": None if self.dt_bounds is None else
               list(self.dt_bounds[:2]),
               "nyquist_frequency": float(np.pi / self.dt),
               "loops": {lp.method: lp.summary() for lp in self.loops},
               "message": self.message()}
        if self.sweep is not None:
            out["sweep"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                            for k, v in self.sweep.items()}
            out["max_dt"] = self.sweep["max_dt"]
        return out


def estimate(ctrl: Controller, cfg: dict, n_c: int | None, methods, delay: int = 0,
             sweep=None):
    """:class:`~phsdesign.limits.Estimate` of :func:`digital`: the plant (its
    assembly, eigenvalues and zero-order hold), the continuous loop as verify judges it,
    each method's sampled loop and passivity test, and with a sweep per sample time the
    hold and every method's loop, plus the bisection of each method's largest stable dt
    (to BISECT_RTOL of the widest grid step)."""
    from .. import limits
    from ..spec import config as config_mod

    if n_c is None:
        v = cfg["verify"]["n_c"]
        n_c = v[0] if isinstance(v, list) else v
    n, nc, m = int(n_c), ctrl.n, ctrl.m
    N = n + nc + (ctrl.m if delay else 0)
    loop = limits.closed_loop(N, True)
    hold = limits.closed_loop(n + m, True)        # expm of [[A, B], [0, 0]] dt
    runs = 3 + len(methods)                       # bounds, continuous loop, its check
    passes = len(methods) + 1                     # each method; the continuous one
    if sweep is not None:
        d = np.asarray(sweep, float)
        step = float(np.max(d[1:] / d[:-1])) if d.size > 1 else 1.0 + BISECT_RTOL
        bis = int(np.ceil(np.log2(max(np.log(step) / np.log1p(BISECT_RTOL), 1.0))))
        runs += len(methods) * (d.size + bis)
        hold_runs = d.size + len(methods) * bis
    else:
        hold_runs = 1
    est = limits.plant_assembly(n, config_mod.dense_discretization(cfg["plant"]))
    est = est + limits.repeat(loop, runs) + limits.repeat(hold, hold_runs)
    return est + limits.repeat(limits.passivity(nc), passes)


def parse_dt_sweep(text: str) -> np.ndarray:
    """``a:b:n`` -> n log-spaced sample times from a to b."""
    parts = str(text).split(":")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        ok = len(parts) == 3 and 0 < a < b and np.isfinite(b) and 2 <= n <= 1000
    except (ValueError, IndexError):
        ok = False
    if not ok:
        raise ConfigError("--sweep-dt", "a:b:n with 0 < a < b (seconds) and 2 <= n <= 1000 "
                          "log-spaced points, e.g. 1e-6:1e-3:30", repr(text))
    return np.geomspace(a, b, n)


def sweep_dt(plant: PHSystem, ctrl: Controller, dts, methods, delay: int = 0,
             cont_eigs=None) -> dict:
    """Spectral radius against dt for each method; the largest dt below which every
    grid point is stable, refined by bisection to BISECT_RTOL (None when the smallest
    dt is already unstable; the largest grid dt, with ``max_dt_bound: "grid end"``, when
    every point is stable)."""
    dts = np.asarray(dts, dtype=float)
    radius = {m: np.zeros(dts.size) for m in methods}
    noise = {m: np.zeros(dts.size) for m in methods}
    stable = {m: np.zeros(dts.size, bool) for m in methods}
    for i, dt in enumerate(dts):
        with blas_threads(plant.n):
            S = zoh(plant.A, plant.B, dt)
        for m in methods:
            lp = digital_loop(plant, ctrl, dt, m, delay, sampled=S, cont_eigs=None,
                              with_passivity=False)
            radius[m][i], noise[m][i], stable[m][i] = lp.radius, lp.noise_floor, lp.stable
    max_dt, bound, bisect_steps = {}, {}, {}
    for m in methods:
        bad = np.flatnonzero(~stable[m])
        if bad.size == 0:
            max_dt[m], bound[m], bisect_steps[m] = float(dts[-1]), "grid end", 0
            continue
        i = int(bad[0])
        if i == 0:
            max_dt[m], bound[m], bisect_steps[m] = None, "none stable", 0
            continue
        lo, hi, steps = float(dts[i - 1]), float(dts[i]), 0
        while hi / lo > 1.0 + BISECT_RTOL:
            mid = float(np.sqrt(lo * hi))
            if digital_loop(plant, ctrl, mid, m, delay, with_passivity=False).stable:
                lo = mid
            else:
                hi = mid
            steps += 1
        max_dt[m], bound[m], bisect_steps[m] = lo, f"bisected to {BISECT_RTOL:.0%}", steps
    return {"dt": dts, "radius": radius, "noise_floor": noise, "stable": stable,
            "max_dt": max_dt, "max_dt_bound": bound, "bisection_steps": bisect_steps}


def digital(source, dt: float, methods=("tustin",), delay: int = 0, n_c: int | None = None,
            config=None, overrides=(), prewarp: float | None = None, sweep=None
            ) -> DigitalResult:
    """The digital check of the module docstring for a controller source (a design,
    controller.npz, .mat, Controller) on the plant of its config (or ``config``)."""
    import time

    from ..controller import check_ports
    from ..files import as_source
    from ..spec import config as config_mod
    from .verify import check_size, plant_config

    t = {}
    t0 = time.perf_counter()
    src = as_source(source)
    cfg = plant_config(src, config, overrides)
    ctrl = src.controller
    if ctrl.discrete:
        raise ConfigError(str(src.path) if src.path is not None else "CONTROLLER",
                          "a continuous controller (dt = 0) to discretize (a sampled-data "
                          "controller is verified or simulated as it is: phsdesign verify, "
                          "phsdesign simulate)", f"a discrete controller with dt = "
                          f"{ctrl.dt:g} s")
    check_ports(ctrl, config_mod.plant_ports(cfg["plant"]), "--config" if config else "plant")
    dt = check_dt(dt)
    for m in methods:
        if m not in METHODS:
            raise ConfigError("--method", f"one of {list(METHODS)} or 'all'", repr(m))
    if prewarp is not None and "tustin-prewarp" not in methods:
        raise ConfigError("--prewarp", "only with --method tustin-prewarp or all (the "
                          "prewarp frequency of the prewarped bilinear map)",
                          f"--prewarp {prewarp:g} with --method {', '.join(methods)}")
    if n_c is None:  # default: the first of verify.n_c (200)
        v = cfg["verify"]["n_c"]
        n_c = v[0] if isinstance(v, list) else v
    n = check_size(cfg, n_c, "--nc")
    plant = config_mod.build_plant(cfg, n)
    t["plant"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with blas_threads(plant.n + ctrl.n):
        bounds = sample_time_bounds(plant, ctrl)
        check_sample_time(dt, plant, ctrl, "--dt", bounds)
        if sweep is not None:
            for end in (float(np.min(sweep)), float(np.max(sweep))):
                check_sample_time(end, plant, ctrl, "--sweep-dt", bounds)
        # the continuous loop as verify judges it: noise floor, certificate, verdict
        cloop = verify_pair(plant, ctrl, "dense", label="continuous loop")
        cont = cloop.spectrum.eig
        S = zoh(plant.A, plant.B, dt)
    loops = [digital_loop(plant, ctrl, dt, m, delay, prewarp, sampled=S, cont_eigs=cont)
             for m in methods]
    loops = _explain_passivity(loops, ctrl)
    t["loops"] = time.perf_counter() - t0
    sw = None
    if sweep is not None:
        t0 = time.perf_counter()
        sw = sweep_dt(plant, ctrl, sweep, methods, delay, cont)
        t["sweep"] = time.perf_counter() - t0
    return DigitalResult(loops=loops, dt=dt, delay=delay, plant_n_c=plant.n,
                         lossless=bool(plant.lossless),
                         continuous_abscissa=cloop.max_real, sweep=sw, config=cfg,
                         controller=ctrl, timings=t, continuous=cloop, dt_bounds=bounds)


def _explain_passivity(loops: list, ctrl: Controller) -> list:
    """A bilinear (Tustin) discretization judged not PR although the map keeps positive
    realness: when the continuous controller is PR (tested here, once), the verdict
    is round-off of the discretization, and the loop says so."""
    import dataclasses

    bad = [i for i, lp in enumerate(loops) if lp.method != "zoh" and lp.passivity is
           not None and not lp.passivity.positive_real]
    if not bad:
        return loops
    pc = passivity(ctrl)
    if not pc.positive_real:
        return loops
    out = list(loops)
    for i in bad:
        p = out[i].passivity
        wf = ("infinity" if p.worst_frequency == float("inf")
              else f"{p.worst_frequency:.4g} rad/s")
        out[i] = dataclasses.replace(out[i], passivity_note=(
            f"round-off: the bilinear map keeps positive realness and the continuous "
            f"controller is PR, so 'not PR' at dt = {out[i].dt:g} s (margin "
            f"{p.margin:.2g} at {wf}) is the rounding of the discretized matrices, not "
            "a property of the map"))
    return out


def write_digital(res: DigitalResult, out, plot: bool = True, mat: bool = False) -> dict:
    """controller_dt.npz (the best requested method), digital.json, digital.png."""
    from pathlib import Path

    from .. import files as io
    from ..controller import mat_arrays

    b = res.best

    def figures():
        from .. import plots

        return {"digital": plots.digital_figure(res)}

    # one unit: controller_dt.npz never beside another run's digital.json
    with io.ResultSet(Path(out)) as rs:
        st = rs.stage
        files = {"controller": io.save_npz(st / "controller_dt.npz", b.controller.arrays())}
        if mat:
            files["mat"] = io.save_mat(st / "controller_dt.mat", mat_arrays(b.controller))
        files = io.write_result_set(st, "digital", res.config, res.summary(), res.timings,
                                    files, figures if plot else None)
    return rs.final(files)
