"""Verification of any plant and controller pair: the closed loop, its spectrum, its
certificate, the controller's passivity.

A controller (:class:`~phsdesign.controller.Controller`: the observer-based design of
Prop:Main, the LQG baseline, a reduced, discretized or external one) is closed,
unchanged, around a plant discretized from any config at N states (state x_h, the
same boundary ports): the loop of :mod:`phsdesign.analysis.loop`, which for the
observer-based design is paper eq. (AugmentedSys) with the refined plant in place of
(A, B, C). The plant config defaults to the design's own; another config verifies the
controller on another beam (other parameters, damping). For each N this module gives

- the closed-loop eigenvalues, their spectral abscissa and its numerical noise floor
  (first-order bounds eps ||A_bal||_F kappa_i from the eigenvalue condition numbers
  kappa_i of the balanced matrix); for a discrete controller the spectral radius of
  the sampled-data loop and its noise floor;
- for a controller with a port-Hamiltonian form, the structural certificate of
  Theo:AE_FiniteInterc: with P = blkdiag(Q_h, Q_c), A_cl^T P + P A_cl =
  -blkdiag(2 Q_h R_h Q_h, 2 Q_c R_c Q_c) =: -D, whatever N is. Its relative residual,
  the largest eigenvalue of its left side (<= 0 up to the residual) and the abscissa
  bound it proves, max Re lambda <= 1/2 ||P^-1/2 E P^-1/2||_F with E = A_cl^T P +
  P A_cl + D; and the power balance of the interconnection (Eq:Interconnection,
  u_c = y, u = -y_c) on random states;
- the controller's passivity (:mod:`phsdesign.analysis.passivity`): positive real,
  strictly positive real, margin and worst frequency;
- optionally the same for a baseline controller (``baseline="lqg"``: the same K, L
  from the dual LQR, :mod:`phsdesign.synthesis.lqg`).

Verdicts (``LoopResult.verdict``, :data:`VERDICTS`):

- ``stable``: the certificate holds and the abscissa is below minus its noise floor;
- ``stable (certificate; eigenvalues at noise level)``: only the certificate decides;
- ``unstable``: an eigenvalue lies in the right half-plane (outside the unit circle
  for a discrete loop) by more than its bound;
- without a certificate (no port-Hamiltonian form, or a discrete controller):
  ``stable (eigenvalues; no certificate)``, or ``undetermined (no certificate;
  eigenvalues at noise level)`` (``... eigenvalues only in a band)`` in sparse mode
  when the band is clear but the rest of the spectrum was not computed);
- with a certificate that fails (a port-Hamiltonian controller whose Lyapunov
  inequality is violated beyond its tolerance: a controller file from elsewhere, or a
  plant it does not suit): ``stable (eigenvalues; the certificate fails)`` or
  ``undetermined (the certificate fails; eigenvalues at noise level)``.

The exit status (:attr:`VerifyResult.exit_status`) is 0 when the controller's verdict
starts with ``stable`` and 1 otherwise; the baseline never changes it (it is expected
to fail on refined plants).

Scale: dense LAPACK eigenvalues up to ``DENSE_MAX`` closed-loop states, and beyond
wherever their estimate is the smaller (up to ``DENSE_HARD_MAX``: a dense controller
block, such as an external controller of order 3000, makes every shift of the sparse
route a dense LU; :func:`pick_method`). Otherwise the plant is assembled sparse (it
is banded, the coupling to the controller has rank <= 2m), the certificate is
evaluated blockwise and exactly, and only the closed-loop eigenvalues near the
imaginary axis in a frequency band are computed (shift-invert Arnoldi,
scipy.sparse.linalg.eigs, with left eigenvectors for the condition numbers).
In that mode the spectrum is never complete, so ``stable`` rests on the certificate:
the best verdict is ``stable (certificate; eigenvalues at noise level)``, and the
least damped modes of the SPR loop (at the top of the refined spectrum, |Re| far
below eps ||A_cl||) are indeed at noise level there. Discrete loops are dense only.

A refined size N smaller than the design size is allowed: the certificate does not
depend on N (any port-Hamiltonian plant with the same ports), so a coarser plant is a
valid consistency check; the result records ``refinement: "coarser"``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controller import Controller, check_ports
from ..errors import ConfigError
from ..files import ControllerSource, as_source
from ..limits import MAX_SIZES, check_count
from ..plant.discretize import PHSystem
from ..spec import config as config_mod
from .certificate import certificate, energy_max_real, power_balance
from .loop import DENSE_HARD_MAX, closed_loop, discrete_loop
from .passivity import PassivityResult, passivity
from .sampling import check_sample_time
from .spectrum import EPS, Spectrum, band_spectrum, dense_spectrum, plant_spectrum

#: Dense eigenvalues up to this many closed-loop states (n_h + n_c), sparse beyond.
DENSE_MAX = 3000
BASELINES = ("lqg",)
METHODS = ("auto", "dense", "sparse")

VERDICT_STABLE = "stable"
VERDICT_CERT_ONLY = "stable (certificate; eigenvalues at noise level)"
VERDICT_UNSTABLE = "unstable"
VERDICT_EIG_ONLY = "stable (eigenvalues; no certificate)"
VERDICT_UNDETERMINED = "undetermined (no certificate; eigenvalues at noise level)"
VERDICT_UNDETERMINED_BAND = "undetermined (no certificate; eigenvalues only in a band)"
VERDICT_EIG_CERT_FAILS = "stable (eigenvalues; the certificate fails)"
VERDICT_UNDETERMINED_CERT_FAILS = "undetermined (the certificate fails; eigenvalues at " \
    "noise level)"
VERDICTS = (VERDICT_STABLE, VERDICT_CERT_ONLY, VERDICT_UNSTABLE, VERDICT_EIG_ONLY,
            VERDICT_UNDETERMINED, VERDICT_UNDETERMINED_BAND, VERDICT_EIG_CERT_FAILS,
            VERDICT_UNDETERMINED_CERT_FAILS)


def check_size(cfg, n_c, key="n_c (--nc)") -> int:
    """A plant size must be a positive multiple of the number of state variables (and,
    for fem elements of degree p, of p times that number)."""
    return config_mod.check_plant_size(cfg["plant"], n_c, key)


# ------------------------------------------------------------------ one pair
@dataclass(frozen=True)
class LoopResult:
    """Verification of one closed loop (one plant, one controller)."""

    label: str
    spectrum: Spectrum
    certificate: dict | None
    power_balance: dict | None
    energy_max_real: float | None
    verdict: str

    @property
    def stable(self) -> bool:
        return self.verdict.startswith("stable")

    @property
    def discrete(self) -> bool:
        return self.spectrum.discrete

    @property
    def max_real(self) -> float:
        """Spectral abscissa (continuous loops; for a discrete loop of its eigenvalues)."""
        return self.spectrum.max_real

    @property
    def noise_floor(self) -> float:
        """Noise floor of the abscissa (continuous) or of the spectral radius (discrete)."""
        s = self.spectrum
        return s.radius_noise_floor if s.discrete else s.noise_floor

    @property
    def spectral_radius(self) -> float:
        return self.spectrum.radius

    @property
    def certificate_residual(self) -> float:
        return float("nan") if self.certificate is None else \
            self.certificate["relative_residual"]

    def summary(self) -> dict:
        s = self.spectrum
        key = np.abs(s.eig) if s.discrete else s.eig.real
        top = np.argsort(-key)[:10]
        j = int(np.argmax(key))
        out = {
            "label": self.label,
            "stable": self.stable,
            "verdict": self.verdict,
            "domain": "discrete" if s.discrete else "continuous",
            "max_real": None if s.discrete else s.max_real,
            "noise_floor": self.noise_floor,
            "max_real_interval": None if s.discrete else [s.lower, s.upper],
            "spectral_radius": s.radius if s.discrete else None,
            "spectral_radius_interval": [s.radius_lower, s.radius_upper] if s.discrete
            else None,
            "eps_norm_floor": EPS * s.norm_bal,
            "norm_balanced": s.norm_bal,
            "abscissa_eigenvalue": {"real": float(s.eig[j].real),
                                    "imag": float(s.eig[j].imag),
                                    "error_bound": float(s.bounds[j])},
            "rightmost": [{"real": float(s.eig[i].real), "imag": float(s.eig[i].imag),
                           "error_bound": float(s.bounds[i])} for i in top],
            "eigenvalues": {"method": s.method, "count": int(s.eig.size)},
            "certificate": self.certificate,
            "certificate_residual": None if self.certificate is None else
            self.certificate["relative_residual"],
            "power_balance": self.power_balance,
            "energy_max_real": self.energy_max_real,
        }
        if s.method == "sparse":
            out["eigenvalues"].update({"band_rad_s": list(s.band), "band_depth": s.band_depth,
                                       "shifts": s.n_shifts})
        return out


def verdict_text(loop: LoopResult, dt: float | None = None) -> str:
    """One line of a loop's eigenvalue verdict, as ``verify`` prints it: the spectral
    abscissa (a discrete loop: the spectral radius) with its noise floor, the verdict,
    and the certificate's bound where there is one."""
    s = loop.spectrum
    if loop.discrete:
        head = (f"spectral radius {s.radius:.8f}" + (f" (dt = {dt:g} s)" if dt else "")
                + f", noise floor {loop.noise_floor:.1e}")
    else:
        head = f"max Re lambda = {s.max_real:+.4e}, noise floor {loop.noise_floor:.1e}"
    c = loop.certificate
    if c is None:
        cert = "no certificate (no port-Hamiltonian form" + (
            " or a discrete controller)" if loop.discrete else ")")
    else:
        cert = (f"certificate ({'holds' if c['holds'] else 'FAILS'}: residual "
                f"{c['relative_residual']:.1e}, lambda_max {c['lambda_max_sym']:.1e} <= "
                f"{c['lambda_max_tolerance']:.1e}) proves max Re <= "
                f"{c['abscissa_bound']:.1e}")
    return f"{head}: {loop.verdict}; {cert}"


def decide(spec: Spectrum, cert: dict | None) -> str:
    """The verdict rules of the module docstring."""
    if spec.discrete:
        if spec.radius_lower > 1.0:
            return VERDICT_UNSTABLE
        return VERDICT_EIG_ONLY if spec.radius_upper < 1.0 else VERDICT_UNDETERMINED
    if spec.lower > 0:
        return VERDICT_UNSTABLE
    eig_stable = spec.upper < 0 and spec.method == "dense"
    if cert is not None and cert["holds"]:
        return VERDICT_STABLE if eig_stable else VERDICT_CERT_ONLY
    if cert is not None:  # a certificate was computed and fails
        return VERDICT_EIG_CERT_FAILS if eig_stable else VERDICT_UNDETERMINED_CERT_FAILS
    if eig_stable:
        return VERDICT_EIG_ONLY
    return VERDICT_UNDETERMINED_BAND if spec.method == "sparse" and spec.upper < 0 \
        else VERDICT_UNDETERMINED


def band_modes(n_total: int, controller_order: int = 0, cfg: dict | None = None) -> float:
    """Closed-loop eigenvalues (upper half plane) that the sparse band search meets in
    its default band, twice the design model's largest frequency: every mode of the
    controller (order / 2, at most) and about as many plant modes as the design model
    has states (plant.n_c of ``cfg``), at most half the plant's states."""
    n = n_total - controller_order
    n0 = cfg["plant"]["n_c"] if cfg is not None else n / 2
    return controller_order / 2.0 + min(n / 2.0, float(n0))


def loop_estimate(n_total: int, dense: bool, controller_order: int = 0,
                  cfg: dict | None = None, dense_plant: bool = False):
    """:func:`phsdesign.limits.closed_loop` of one verification: the controller's dense
    block (and a dense plant family's whole plant) in the sparse route."""
    from .. import limits

    block = controller_order + (n_total - controller_order if dense_plant else 0)
    return limits.closed_loop(n_total, dense, block,
                              band_modes(n_total, controller_order, cfg))


def pick_method(method: str, n_total: int, discrete: bool = False,
                controller_order: int = 0, cfg: dict | None = None) -> str:
    """``auto``: dense up to DENSE_MAX closed-loop states; beyond, the faster of the two
    by their estimates (:func:`loop_estimate`: a controller of order 3000 makes the
    sparse route's LU dense at every shift, and the dense route is then ten times
    faster), sparse when dense is not possible (above DENSE_HARD_MAX). Discrete loops:
    dense always."""
    if method not in METHODS:
        raise ConfigError("method (--method)", f"one of {list(METHODS)}", repr(method))
    if discrete:
        if method == "sparse":
            raise ConfigError("method (--method)", "'dense' or 'auto' for a discrete "
                              "controller (the sampled plant is a dense matrix)", "'sparse'")
        method = "dense"
    if method == "auto":
        if n_total <= DENSE_MAX:
            return "dense"
        if n_total > DENSE_HARD_MAX:
            return "sparse"
        dense_plant = cfg is not None and config_mod.dense_discretization(cfg["plant"])
        d = loop_estimate(n_total, True, controller_order, cfg).seconds
        sp = loop_estimate(n_total, False, controller_order, cfg, dense_plant).seconds
        return "dense" if d <= sp else "sparse"
    if method == "dense" and n_total > DENSE_HARD_MAX:
        raise ConfigError("method (--method)", f"'sparse' or 'auto' for more than "
                          f"{DENSE_HARD_MAX} closed-loop states", f"'dense' with {n_total}")
    return method


def estimate(ctrl: Controller, sizes, method: str = "auto", cfg: dict | None = None,
             baseline_order: int | None = None, passivity_test: bool = True):
    """:class:`~phsdesign.limits.Estimate` of verifying ``ctrl`` on plants of ``sizes``:
    the closed loops, dense or sparse as :func:`pick_method` picks them, with the
    controller's order in both (:func:`loop_estimate`: its dense block makes every
    shift of the sparse route cost a dense LU), the baseline's loops (a controller of
    ``baseline_order``), the plants' assembly and the passivity tests. With the plant's
    ``cfg``, a dense discretization (spectral, consistent mass) enters the sparse route
    as a dense block too: its sparse route holds dense matrices."""
    from .. import limits

    dense_plant = cfg is not None and config_mod.dense_discretization(cfg["plant"])
    orders = [ctrl.n] + ([int(baseline_order)] if baseline_order is not None else [])
    total = None
    for n in sizes:
        for order in orders:
            N = int(n) + order
            dense = pick_method(method, N, ctrl.discrete, order, cfg) == "dense"
            e = loop_estimate(N, dense, order, cfg, dense_plant)
            total = e if total is None else total + e
        total = total + limits.plant_assembly(int(n), dense_plant)
    if passivity_test:
        for order in orders:
            e = limits.passivity(order)
            total = e if total is None else total + e
    return total


def verify_pair(plant: PHSystem, ctrl: Controller, method: str = "dense",
                band: tuple | None = None, label: str | None = None) -> LoopResult:
    """The closed loop of ``plant`` and ``ctrl``: spectrum, noise floor, certificate and
    power balance (with a port-Hamiltonian form), verdict. The one verification of
    every pair: designs, baselines, reduced, discrete and external controllers."""
    label = label or f"{ctrl.name} ({ctrl.kind})"
    if ctrl.discrete:
        check_sample_time(ctrl.dt, plant, None,
                          f"{ctrl.info.get('source', 'controller ' + repr(ctrl.name))} (dt)")
        Acl, _ = discrete_loop(plant, ctrl)
        spec = dense_spectrum(Acl, discrete=True)
        return LoopResult(label, spec, None, None, None, decide(spec, None))
    Acl, _ = closed_loop(plant, ctrl)
    spec = dense_spectrum(Acl) if method == "dense" else band_spectrum(Acl, band)
    cert = pb = emr = None
    if ctrl.ph is not None:
        cert = certificate(plant, ctrl)
        pb = power_balance(plant, ctrl)
        emr = energy_max_real(spec, plant, ctrl)
    return LoopResult(label, spec, cert, pb, emr, decide(spec, cert))


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class VerifyResult:
    """Verification of a controller on the plant of size ``n_c`` built from ``config``."""

    name: str
    model: str
    source: Path | None
    design_n_c: int | None
    controller_order: int
    n_c: int
    eig_plant: np.ndarray
    loop: LoopResult
    passivity: PassivityResult | None
    baseline: LoopResult | None
    baseline_passivity: PassivityResult | None
    baseline_info: dict | None
    controller: dict
    config: dict
    folder: Path | None
    timings: dict
    #: max Re lambda over the closed-loop modes below the design model's largest
    #: frequency: {"w_max", "max_real", "modes"} (continuous loops)
    low_band: dict | None = None
    #: ``verify --exact``: the closed-loop poles of the PDE itself
    #: (:func:`phsdesign.analysis.exact.pde_loop_summary`)
    exact: dict | None = None
    #: The refined plant's state dimension: n_c, or a few states more or fewer with
    #: other boundaries (rigid bodies, Casimirs of held ends; spec.boundary)
    plant_n: int | None = None

    @property
    def n(self) -> int:
        return self.n_c if self.plant_n is None else self.plant_n

    @property
    def stable(self) -> bool:
        return self.loop.stable

    @property
    def verdict(self) -> str:
        return self.loop.verdict

    @property
    def exit_status(self) -> int:
        """0 when the controller is verified stable, 1 otherwise (the baseline is a
        comparison and does not count)."""
        return 0 if self.stable else 1

    @property
    def refinement(self) -> str:
        """The plant size against the design model's (or the config's plant.n_c)."""
        ref = self.design_n_c if self.design_n_c is not None else \
            self.config["plant"]["n_c"]
        return ("finer" if self.n > ref else "same" if self.n == ref else "coarser")

    def arrays(self) -> dict:
        """The verify_nc<N>.npz contract."""
        out = {"n_c": np.int64(self.n_c), "plant_n": np.int64(self.n),
               "design_n_c": np.int64(-1 if self.design_n_c is None else self.design_n_c),
               "controller_order": np.int64(self.controller_order),
               "eig_plant": self.eig_plant}
        loops = [("", self.loop)] + ([("baseline_", self.baseline)] if self.baseline else [])
        for pre, lr in loops:
            out.update({f"{pre}eig_closed_loop": lr.spectrum.eig,
                        f"{pre}eig_error_bound": lr.spectrum.bounds,
                        f"{pre}max_real": np.float64(np.nan if lr.discrete
                                                      else lr.max_real),
                        f"{pre}noise_floor": np.float64(lr.noise_floor),
                        f"{pre}certificate_residual": np.float64(lr.certificate_residual),
                        f"{pre}stable": np.bool_(lr.stable)})
            if lr.discrete:
                out[f"{pre}spectral_radius"] = np.float64(lr.spectral_radius)
        return out

    def summary(self) -> dict:
        """The verify_nc<N>.json summary (provenance is added by the writer)."""
        s = self.loop.summary()
        out = {
            "name": self.name, "model": self.model,
            "controller_source": None if self.source is None else str(self.source),
            "controller": self.controller,
            "design_n_c": self.design_n_c, "controller_order": self.controller_order,
            "n_c": self.n_c, "plant_n": self.n, "refinement": self.refinement,
            "stable": self.stable, "verdict": self.verdict, "exit_status": self.exit_status,
            "max_real": s["max_real"], "spectral_radius": s["spectral_radius"],
            "noise_floor": s["noise_floor"],
            "certificate_residual": s["certificate_residual"],
            "passivity": None if self.passivity is None else self.passivity.summary(),
            "low_band": self.low_band,
            "exact": self.exact,
            "loop": s,
        }
        if self.baseline is not None:
            b = self.baseline.summary()
            out.update({"baseline_stable": b["stable"], "baseline_verdict": b["verdict"],
                        "baseline_max_real": b["max_real"],
                        "baseline_noise_floor": b["noise_floor"],
                        "baseline_certificate_residual": b["certificate_residual"],
                        "baseline_passivity": None if self.baseline_passivity is None
                        else self.baseline_passivity.summary(),
                        "baseline": {**b, **(self.baseline_info or {})}})
        else:
            out["baseline"] = None
        return out


# ------------------------------------------------------------------ driver
def design_model(src: ControllerSource, cfg: dict, config=None, overrides=()) -> PHSystem:
    """The model the controller was designed on: the source's own when the plant is its
    design config unchanged (or changed only in plant.discretization: the same design
    verified on another family), else the plant of ``cfg`` at plant.n_c."""
    def disc_only(ov):
        keys = config_mod.parse_override(ov)[0] if isinstance(ov, str) else list(ov[0])
        return keys[:2] == ["plant", "discretization"]

    if config is None and src is not None and src.design_model is not None and \
            all(disc_only(ov) for ov in overrides):
        return src.design_model
    return config_mod.build_plant(cfg)


def design_frequency(model: PHSystem) -> float:
    """max |Im lambda(A)| of the design model: the top of the band it resolves."""
    return float(np.abs(np.linalg.eigvals(model.A).imag).max())


def default_band(cfg: dict, model: PHSystem | None = None) -> tuple[float, float]:
    """[0, 2 max |Im lambda(A)|] of the design model (``model``, or the config's plant at
    plant.n_c): the frequencies the design model resolves (where spillover appears),
    with a margin."""
    return (0.0, 2.0 * design_frequency(model if model is not None
                                        else config_mod.build_plant(cfg)))


def plant_config(src: ControllerSource, config=None, overrides=()) -> dict:
    """The config the plant is built from: ``config`` (a path or a resolved dict), else
    the source's own; with dotted ``overrides`` (``plant.parameters.T=3e5``)."""
    if config is not None:
        cfg = config_mod.load_config(config, list(overrides)) if not isinstance(config, dict) \
            else config
        if overrides and isinstance(config, dict):
            cfg = config_mod.apply_overrides(config, overrides)
    elif src.config is not None:
        cfg = config_mod.apply_overrides(src.config, overrides) if overrides else src.config
    else:
        raise ConfigError("--config", "a plant config for a controller without one (a "
                          "bare controller.npz or .mat has no plant of its own)", "none")
    return cfg


def baseline_controller(src: ControllerSource, cfg: dict, baseline):
    """The baseline as a controller: ``"lqg"`` builds the standard observer design (the
    source design's K and design model, or for a bare controller an LQR design on the
    plant config's design model); a Controller is used as it is."""
    if baseline is None or isinstance(baseline, Controller):
        return baseline, None
    if baseline not in BASELINES:
        raise ConfigError("baseline (--baseline)", f"one of {list(BASELINES)}", repr(baseline))
    from ..synthesis.lqg import lqg_controller

    if src.design_model is not None:  # the weights of the plant's (overridden) config
        return lqg_controller(cfg, src.design_model, src.controller.Cc)
    from ..synthesis.pipeline import state_feedback

    model = config_mod.build_plant(cfg)
    return lqg_controller(cfg, model, state_feedback(cfg, model))


def low_band_frequency(model: PHSystem, w_design: float) -> float:
    """The top of the band a design model resolves, for the low-band decay rate: its
    largest frequency on the staggered grid (the paper's reading); for a Galerkin model
    the top of its 1 % band against the PDE (:mod:`phsdesign.plant.fidelity`), because
    its largest eigenvalues are spectral outliers (3.9e6 rad/s for the spectral beam at
    n_c = 80, valid to 1 % up to 2e5 rad/s)."""
    if model.basis is None:
        return w_design
    from ..plant.fidelity import design_validity_or_reason

    w = (design_validity_or_reason(model)["valid_up_to"] or {}).get("0.01")
    return w_design if w is None else min(float(w), w_design)


def low_band_decay(loop: LoopResult, w_max: float) -> dict | None:
    """The decay rate of the modes below ``w_max`` (the design model's largest
    frequency): for a lossless plant and a strictly proper controller the abscissa tends
    to 0 as n grows (the top of the refined spectrum is barely damped), while this
    figure says how well the controller damps the modes it was designed for."""
    s = loop.spectrum
    if s.discrete:
        return None
    ev = s.eig[np.abs(s.eig.imag) <= w_max]
    if ev.size == 0:
        return None
    return {"w_max": float(w_max), "max_real": float(ev.real.max()), "modes": int(ev.size)}


def verify(source, n_c: int, baseline=None, method: str = "auto", band: tuple | None = None,
           config=None, overrides=(), with_passivity=True,
           baseline_passivity: PassivityResult | None = None,
           exact: bool | float = False, force: bool = False) -> VerifyResult:
    """Verify a controller on the plant of total state dimension ``n_c``.

    Parameters
    ----------
    source
        A design folder, design.npz, controller.npz or .mat path, None (the latest
        design), a :class:`~phsdesign.synthesis.pipeline.Design`, a
        :class:`~phsdesign.controller.Controller` (then ``config`` is needed) or a
        :class:`~phsdesign.files.ControllerSource`.
    n_c : int
        Plant state dimension (a positive multiple of the number of state variables;
        smaller than the design size is allowed, see the module docstring).
    baseline : {None, "lqg"} or Controller
        Also verify a baseline controller through the same path.
    method : {"auto", "dense", "sparse"}
        ``auto``: dense up to ``DENSE_MAX`` closed-loop states.
    band : (lo, hi), optional
        Frequency band [rad/s] of the sparse eigenvalue search; default
        :func:`default_band`.
    config, overrides
        The plant's config (path or resolved dict; default: the source's own) and
        dotted overrides of it.
    with_passivity : bool or PassivityResult
        Run the passivity test of the controller (or use the given result).
    baseline_passivity : PassivityResult, optional
        The baseline's passivity result, when already known (sweeps).
    exact : bool or float
        Also compute the closed-loop poles of the PDE itself
        (:mod:`phsdesign.analysis.exact`) up to this frequency [rad/s] (True: the
        default band of ``phsdesign exact``), started from this loop's eigenvalues.
    """
    t = {}
    t0 = time.perf_counter()
    src = as_source(source)
    cfg = plant_config(src, config, overrides)
    ctrl = src.controller
    check_ports(ctrl, config_mod.plant_ports(cfg["plant"]), "--config" if config is not None
                else "plant")
    t["load"] = time.perf_counter() - t0
    n_c = check_size(cfg, n_c)
    meth = pick_method(method, n_c + ctrl.n, ctrl.discrete, ctrl.n, cfg)
    dmodel = design_model(src, cfg, config, overrides)
    w_design = design_frequency(dmodel)
    wb = check_exact_option(exact, ctrl, w_design, src)
    Pe = None
    if wb is not None:  # refused or accepted before the work, not after the loops
        from ..plant.exact import exact_plant
        from .spectrum_cost import check_band, check_band_segments

        Pe = exact_plant(cfg)
        key = "--exact-band" if exact is not True else "--exact"
        check_band(wb, w_design, key, force, plant=Pe)
        check_band_segments(Pe, wb, key)
    if band is not None:
        band = tuple(float(b) for b in band)
        if not (len(band) == 2 and 0 <= band[0] < band[1] and np.isfinite(band[1])):
            raise ConfigError("band (--band)", "0 <= lo < hi (rad/s)", repr(band))
    if meth == "sparse" and band is None:
        band = (0.0, 2.0 * w_design)
    bl_ctrl, info = baseline_controller(src, cfg, baseline)
    if bl_ctrl is not None and info is None:
        info = bl_ctrl.info.get("lqg")
    t0 = time.perf_counter()
    Ph = config_mod.build_plant(cfg, n_c, sparse=(meth == "sparse"))
    t["plant"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    eig_plant = plant_spectrum(Ph, band)
    t["plant_eigenvalues"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    label = ("SPR-PH (Prop:Main)" if ctrl.kind == "spr-ph" and ctrl.ph is not None
             else f"{ctrl.name} ({ctrl.kind})")
    loop = verify_pair(Ph, ctrl, meth, band, label)
    t["loop"] = time.perf_counter() - t0
    pas = None
    if isinstance(with_passivity, PassivityResult):
        pas = with_passivity
    elif with_passivity:
        t0 = time.perf_counter()
        pas = passivity(ctrl)
        t["passivity"] = time.perf_counter() - t0
    bl = bpas = None
    if bl_ctrl is not None:
        t0 = time.perf_counter()
        blabel = ("LQG (dual LQR observer)" if bl_ctrl.kind == "lqg"
                  else f"{bl_ctrl.name} ({bl_ctrl.kind})")
        bl = verify_pair(Ph, bl_ctrl, pick_method(method, n_c + bl_ctrl.n, bl_ctrl.discrete,
                                                  bl_ctrl.n, cfg), band, blabel)
        t["baseline"] = time.perf_counter() - t0
        if baseline_passivity is not None:
            bpas = baseline_passivity
        elif with_passivity:
            bpas = passivity(bl_ctrl)
    design_n = src.design_model.n if src.design_model is not None else \
        ctrl.info.get("design_n_c")
    low = low_band_decay(loop, low_band_frequency(dmodel, w_design))
    ex = None
    if wb is not None:
        from .pde_spectrum import pde_loop, pde_loop_summary

        t0 = time.perf_counter()
        ex = pde_loop_summary(*pde_loop(Pe, ctrl, wb, w_design, loop.spectrum.eig))
        t["exact"] = time.perf_counter() - t0
    return VerifyResult(name=ctrl.name, model=cfg["plant"]["model"], source=src.path,
                        design_n_c=design_n, controller_order=ctrl.n, n_c=n_c,
                        eig_plant=eig_plant, loop=loop, passivity=pas, baseline=bl,
                        baseline_passivity=bpas, baseline_info=info,
                        controller=ctrl.summary(), config=cfg, folder=src.folder,
                        timings=t, low_band=low, exact=ex, plant_n=Ph.n)


def check_exact_band(value) -> float:
    """The band of ``--exact-band``: a finite number > 0 [rad/s] (0 is refused, not
    read as "no exact part")."""
    try:
        wb = float(value)
    except (TypeError, ValueError):
        wb = float("nan")
    if isinstance(value, bool) or not (np.isfinite(wb) and wb > 0):
        raise ConfigError("--exact-band", "a band > 0 [rad/s] (finite)", repr(value))
    return wb


def check_exact_option(exact, ctrl: Controller, w_design: float, src=None) -> float | None:
    """The band of ``verify --exact`` [rad/s], or None without it: ``exact`` is False or
    None (no exact part), True (the default band, BAND_FACTOR times the design model's
    largest frequency ``w_design``) or a band > 0. A band of 0 is refused, not read as
    "no exact part"; so is a discrete controller (the PDE loop is continuous-time)."""
    from .spectrum_cost import BAND_FACTOR

    if exact is None or exact is False:
        return None
    wb = BAND_FACTOR * w_design if exact is True else check_exact_band(exact)
    if ctrl.discrete:
        where = f" ({src.path})" if src is not None and src.path is not None else ""
        raise ConfigError("--exact", "a continuous controller (dt = 0): the closed loop "
                          "with the PDE is continuous-time; a sampled-data controller is "
                          "verified on discretized plants (without --exact)",
                          f"a discrete controller{where} with dt = {ctrl.dt:g} s")
    return wb


def parse_sweep(text: str) -> list[int]:
    """``start:stop:step`` (stop included) -> sizes; ConfigError on bad text."""
    parts = str(text).split(":")
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        vals = None
    if vals is None or len(vals) != 3 or vals[0] <= 0 or vals[2] <= 0 or vals[1] < vals[0]:
        raise ConfigError("--sweep", "start:stop:step with positive integers and "
                          "stop >= start (e.g. 80:400:4)", repr(text))
    check_count((vals[1] - vals[0]) // vals[2] + 1, MAX_SIZES, "--sweep", "sizes")
    return list(range(vals[0], vals[1] + 1, vals[2]))


def sweep(source, sizes, baseline=None, method: str = "auto", band: tuple | None = None,
          config=None, overrides=(), progress=None) -> list[VerifyResult]:
    """:func:`verify` for each plant size (the controller is loaded and its passivity
    tested once)."""
    src = as_source(source)
    cfg = plant_config(src, config, overrides)
    for n in sizes:
        check_size(cfg, n, key="--sweep")
    bl_ctrl, _ = baseline_controller(src, cfg, baseline)
    pas = passivity(src.controller)
    bpas = passivity(bl_ctrl) if bl_ctrl is not None else None
    out = []
    for n in sizes:
        out.append(verify(src, n, baseline=bl_ctrl, method=method, band=band, config=config,
                          overrides=overrides, with_passivity=pas, baseline_passivity=bpas))
        if progress is not None:
            progress(out[-1])
    return out


def sweep_arrays(results) -> dict:
    """The verify_sweep.npz contract: one entry per plant size."""
    out = {"n_c": np.array([r.n_c for r in results], dtype=np.int64),
           # a sampled-data loop has no abscissa (its verdict is on the spectral radius)
           "max_real": np.array([np.nan if r.loop.discrete else r.loop.max_real
                                 for r in results]),
           "noise_floor": np.array([r.loop.noise_floor for r in results]),
           "certificate_residual": np.array([r.loop.certificate_residual for r in results]),
           "stable": np.array([r.stable for r in results])}
    if results and results[0].loop.discrete:
        out["spectral_radius"] = np.array([r.loop.spectral_radius for r in results])
    if results and results[0].baseline is not None:
        out.update({
            "baseline_max_real": np.array([r.baseline.max_real for r in results]),
            "baseline_noise_floor": np.array([r.baseline.noise_floor for r in results]),
            "baseline_stable": np.array([r.baseline.stable for r in results])})
    return out


def sweep_summary(results) -> dict:
    rows = []
    for r in results:
        row = {"n_c": r.n_c, "verdict": r.verdict,
               "domain": "discrete" if r.loop.discrete else "continuous",
               "max_real": None if r.loop.discrete else r.loop.max_real,
               "spectral_radius": r.loop.spectral_radius if r.loop.discrete else None,
               "noise_floor": r.loop.noise_floor,
               "certificate_residual": r.loop.certificate_residual}
        if r.baseline is not None:
            row.update({"baseline_verdict": r.baseline.verdict,
                        "baseline_max_real": r.baseline.max_real,
                        "baseline_noise_floor": r.baseline.noise_floor})
        rows.append(row)
    r0 = results[0]
    return {"name": r0.name, "model": r0.model,
            "controller_source": None if r0.source is None else str(r0.source),
            "controller": r0.controller,
            "design_n_c": r0.design_n_c, "sizes": [r.n_c for r in results],
            "stable": all(r.stable for r in results),
            "verdicts": {str(r.n_c): r.verdict for r in results}, "results": rows,
            "passivity": None if r0.passivity is None else r0.passivity.summary(),
            "baseline_passivity": None if r0.baseline_passivity is None else
            r0.baseline_passivity.summary(),
            "baseline_info": r0.baseline_info}


# ------------------------------------------------------------------ files
def write_result(res: VerifyResult, out=None, plot: bool = True) -> dict:
    """Write verify_nc<N>.npz/.json/.png (atomically) into ``out`` (default: the
    design's folder); return {kind: path}."""
    from .. import files as io

    out = Path(out) if out is not None else res.folder
    if out is None:
        raise ConfigError("--out", "an output folder (the controller has no folder)",
                          "nothing")
    stem = f"verify_nc{res.n_c}{io.result_suffix(out, res.config, res.source)}"

    def figures():
        from .. import plots

        return {stem: plots.verify_eigenvalues(res)}

    with io.ResultSet(out) as rs:  # one unit: npz, json, png and the config beside
        files = {"npz": io.save_npz(rs.stage / f"{stem}.npz", res.arrays())}
        files = io.write_result_set(rs.stage, stem, res.config, res.summary(), res.timings,
                                    files, figures if plot else None)
    return rs.final(files)


def write_sweep(results, out=None, plot: bool = True) -> dict:
    """Write verify_sweep.npz/.json/.png (the spectral abscissa against n)."""
    from .. import files as io

    r0 = results[0]
    out = Path(out) if out is not None else r0.folder
    if out is None:
        raise ConfigError("--out", "an output folder (the controller has no folder)",
                          "nothing")
    stem = f"verify_sweep{io.result_suffix(out, r0.config, r0.source)}"
    timings = {"verify": float(sum(sum(r.timings.values()) for r in results))}

    def figures():
        from .. import plots

        return {stem: plots.abscissa_sweep(results)}

    with io.ResultSet(out) as rs:
        files = {"npz": io.save_npz(rs.stage / f"{stem}.npz", sweep_arrays(results))}
        files = io.write_result_set(rs.stage, stem, r0.config, sweep_summary(results),
                                    timings, files, figures if plot else None)
    return rs.final(files)
