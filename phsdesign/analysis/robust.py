"""Robustness, measured: the controller on plants with perturbed physical parameters.

Each sample i is a plant built from the config with its physical parameters (beam: T,
rho, EI, I_rho; string: T, rho; general: the entries of L) multiplied by random factors
drawn from ``numpy.random.default_rng([seed, i])``, so that sample i is the same
whatever the number of samples, the jobs or the executor:

- ``constant``: each parameter times an independent factor, log-uniform in
  [1/(1+spread), 1+spread];
- ``smooth``: each parameter times a positive profile along the domain,
  exp(u L g(xi) / max|g|) with xi = (z - a)/(b - a), L = log(1+spread), u uniform in
  [0, 1] and g(xi) = a_0 + sum_k (a_k cos(k pi xi) + b_k sin(k pi xi)), k = 1..K, with
  coefficients uniform in [-1, 1]: the same range as ``constant``, now varying along z
  (through the config's support for parameters that are expressions of z).

With ``damping`` = (tau_lo, tau_hi) the Kelvin-Voigt retardation times of every strain
variable are drawn too, log-uniform in that range.

Every loop gets the verdict of :func:`phsdesign.analysis.verify.verify_pair`: abscissa,
noise floor, certificate where the controller has a port-Hamiltonian form. An SPR
controller is stable with every passive plant, whatever its parameters, so any
unstable sample of it is a bug; a standard observer design is tuned to one model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controller import Controller
from ..errors import ConfigError
from ..spec import config as config_mod
from ..spec.piecewise import is_piecewise, scale_piecewise
from .verify import verify_pair

PROFILES = ("constant", "smooth")
#: Fourier modes of a smooth profile (cosines 0..K, sines 1..K).
SMOOTH_MODES = 3
#: Points at which a smooth profile's maximum is taken for its scaling.
PROFILE_POINTS = 401
#: Samples of the tip response kept per sample (for the quantile band).
TIP_POINTS = 800


@dataclass(frozen=True)
class RobustSpec:
    samples: int
    spread: float
    profile: str = "constant"
    seed: int = 0
    n_c: int = 200
    damping: tuple | None = None
    simulate: bool = False

    def __post_init__(self):
        if isinstance(self.samples, bool) or int(self.samples) != self.samples or \
                not 1 <= self.samples <= 100_000:
            raise ConfigError("--samples", "a number of samples between 1 and 100000",
                              repr(self.samples))
        if isinstance(self.spread, bool) or not (np.isfinite(self.spread)
                                                 and 0 <= self.spread <= 10):
            raise ConfigError("--spread", "a relative spread in [0, 10] (0.3: factors in "
                              "[1/1.3, 1.3])", repr(self.spread))
        if self.profile not in PROFILES:
            raise ConfigError("--profile", f"one of {list(PROFILES)}", repr(self.profile))
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ConfigError("--seed", "a non-negative integer", repr(self.seed))
        if self.damping is not None:
            lo, hi = self.damping
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
                raise ConfigError("--damping", "TAU_LO:TAU_HI retardation times with "
                                  "0 < TAU_LO <= TAU_HI [s], e.g. 1e-8:1e-6",
                                  repr(self.damping))

    def summary(self) -> dict:
        return {"samples": self.samples, "spread": self.spread, "profile": self.profile,
                "seed": self.seed, "n_c": self.n_c,
                "damping": None if self.damping is None else list(self.damping),
                "simulate": self.simulate}


def parse_damping(text: str | None) -> tuple | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in str(text).split(":"))
    except ValueError:
        raise ConfigError("--damping", "TAU_LO:TAU_HI, e.g. 1e-8:1e-6", repr(text)) from None
    return (lo, hi)


def parameter_names(cfg: dict) -> list[str]:
    """The physical parameters a sample perturbs."""
    return field_parameters(cfg) + [f"{end}.body.{k}" for end, k, _ in body_parameters(cfg)]


def field_parameters(cfg: dict) -> list[str]:
    """The coefficients of the PDE a sample perturbs (beam: T, rho, EI, I_rho)."""
    p = cfg["plant"]
    if p["model"] == "general":
        return [f"L{i + 1}" for i in range(len(p["L"]))]
    return list(p["parameters"])


def body_parameters(cfg: dict) -> list[tuple[str, str, float]]:
    """(end, key, value) of each rigid body's mass and inertia (plant.boundary)."""
    out = []
    for end in ("left", "right"):
        spec = cfg["plant"]["boundary"][end]
        if isinstance(spec, dict):
            out += [(end, k, float(v)) for k, v in (spec.get("body") or {}).items()]
    return out


def _scaled(value, factor_expr: str):
    if is_piecewise(value):  # each segment's value scaled
        return scale_piecewise(value, lambda v: _scaled(v, factor_expr))
    base = f"({value})" if isinstance(value, str) else repr(float(value))
    return f"{base}*{factor_expr}"


def draw(cfg: dict, spec: RobustSpec, i: int) -> dict:
    """Sample ``i``: its factors (constant) or profile coefficients (smooth), damping
    times, and the dotted config overrides that build its plant."""
    rng = np.random.default_rng([int(spec.seed), int(i)])
    lg = float(np.log1p(spec.spread))
    p = cfg["plant"]
    a, b = p["domain"]
    names = field_parameters(cfg)
    full = p["model"] == "general" and config_mod.is_full_L(p["L"])
    if full:   # a full L: its diagonal's factors f_i scale L_ij by sqrt(f_i f_j)
        values = [p["L"][k][k] for k in range(len(p["L"]))]
    else:
        values = list(p["L"]) if p["model"] == "general" else \
            [p["parameters"][k] for k in names]
    out = {"sample": int(i), "factors": {}, "coefficients": {}, "taus": {}, "overrides": []}
    new = []
    multipliers = []   # per diagonal entry: the factor (a number or an expression)
    for name, v in zip(names, values, strict=True):
        if spec.profile == "constant":
            f = float(np.exp(rng.uniform(-lg, lg))) if lg > 0 else 1.0
            out["factors"][name] = f
            new.append(v * f if isinstance(v, (int, float)) else _scaled(v, repr(f)))
            multipliers.append(f)
            continue
        K = SMOOTH_MODES
        ca = rng.uniform(-1.0, 1.0, K + 1)
        cb = rng.uniform(-1.0, 1.0, K)
        u = float(rng.uniform(0.0, 1.0))
        xi = np.linspace(0.0, 1.0, PROFILE_POINTS)
        g = ca[0] + sum(ca[k] * np.cos(k * np.pi * xi) + cb[k - 1] * np.sin(k * np.pi * xi)
                        for k in range(1, K + 1))
        scale = lg * u / max(float(np.abs(g).max()), 1e-300)
        out["coefficients"][name] = {"a": ca.tolist(), "b": cb.tolist(), "u": u,
                                     "scale": scale}
        x = f"((z - {a!r})/{(b - a)!r})"
        terms = [repr(float(ca[0]))] + [
            f"{float(ca[k])!r}*cos({k}*pi*{x}) + {float(cb[k - 1])!r}*sin({k}*pi*{x})"
            for k in range(1, K + 1)]
        expr = f"exp({scale!r}*({' + '.join(terms)}))"
        new.append(_scaled(v, expr) if scale != 0 else v)
        multipliers.append(expr if scale != 0 else 1.0)
        out["factors"][name] = None
    if full:
        n = len(p["L"])
        new = [[p["L"][r][c] if r != c else new[r] for c in range(n)] for r in range(n)]
        for r in range(n):
            for c in range(n):
                if r == c:
                    continue
                fr, fc = multipliers[min(r, c)], multipliers[max(r, c)]  # symmetric text
                v = p["L"][r][c]
                if isinstance(fr, float) and isinstance(fc, float):
                    g = float(np.sqrt(fr * fc))
                    new[r][c] = v * g if isinstance(v, (int, float)) else _scaled(v, repr(g))
                else:
                    new[r][c] = _scaled(v, f"sqrt(({fr})*({fc}))")
    if p["model"] == "general":
        out["overrides"].append((["plant", "L"], new))
    else:
        for name, v in zip(names, new, strict=True):
            out["overrides"].append((["plant", "parameters", name], v))
    for end, key, v in body_parameters(cfg):
        # a rigid body's mass and inertia: one factor each, whatever the profile
        f = float(np.exp(rng.uniform(-lg, lg))) if lg > 0 else 1.0
        out["factors"][f"{end}.body.{key}"] = f
        out["overrides"].append((["plant", "boundary", end, "body", key], v * f))
    if spec.damping is not None:
        keys = config_mod.DAMPING_KEYS.get(p["model"], {}).get("kelvin_voigt", ())
        if not keys:
            raise ConfigError("--damping", "a model with Kelvin-Voigt damping (timoshenko, "
                              "wave, euler_bernoulli)", repr(p["model"]))
        lo, hi = np.log(spec.damping[0]), np.log(spec.damping[1])
        for k in keys:
            tau = float(np.exp(rng.uniform(lo, hi))) if hi > lo else float(np.exp(lo))
            out["taus"][k] = tau
            out["overrides"].append((["plant", "damping", "kelvin_voigt", k], tau))
    return out


def sample_config(cfg: dict, sample: dict) -> dict:
    return config_mod.apply_overrides(cfg, sample["overrides"]) if sample["overrides"] \
        else cfg


def evaluate(cfg: dict, sample: dict, controllers: dict, spec: RobustSpec,
             design_model=None) -> list[dict]:
    """One row per controller (``controllers``: label -> Controller) for one sample."""
    from ..threads import blas_threads

    scfg = sample_config(cfg, sample)
    plant = config_mod.build_plant(scfg, spec.n_c)
    rows = []
    for label, ctrl in controllers.items():
        with blas_threads(plant.n + ctrl.n):
            loop = verify_pair(plant, ctrl)
        row = {"controller": label, "sample": sample["sample"], **loop_measures(loop, ctrl),
               "verdict": loop.verdict, "stable": loop.stable,
               "certificate_holds": None if loop.certificate is None else
               bool(loop.certificate["holds"])}
        if spec.simulate:
            row.update(_simulate(scfg, plant, ctrl, design_model if label != "controller"
                                 else None))
        rows.append(row)
    return rows


def loop_measures(loop, ctrl: Controller) -> dict:
    """What a sample's row says about its loop. A continuous loop: its spectral
    abscissa (max Re lambda) and noise floor. A sampled-data loop is judged on its
    spectral radius rho (``spectral_radius``, ``radius_noise_floor``: the verdict's
    numbers); its ``abscissa`` is then that of the continuous-time equivalent,
    max Re log(z) / dt = ln(rho) / dt [1/s] (exactly Re lambda for z = e^(lambda dt)),
    with the radius' noise floor carried over (noise / (rho dt)), so that one column
    has one unit and one sign rule (stable below 0) for every controller."""
    if not loop.discrete:
        return {"domain": "continuous", "abscissa": loop.max_real,
                "noise_floor": loop.noise_floor, "spectral_radius": None,
                "radius_noise_floor": None}
    rho, dt = loop.spectral_radius, ctrl.dt
    with np.errstate(divide="ignore"):
        a = float(np.log(rho) / dt) if rho > 0 else float("-inf")
    return {"domain": "discrete", "abscissa": a,
            "noise_floor": float(loop.noise_floor / (rho * dt)) if rho > 0 else 0.0,
            "spectral_radius": rho, "radius_noise_floor": loop.noise_floor}


def _simulate(cfg, plant, ctrl: Controller, model) -> dict:
    from .simulate import response_signal, scenario, settling_time, simulate

    scen = scenario(cfg, plant_n_c=plant.n)
    if model is not None and model.n != ctrl.n:
        model = None
    s = simulate(ctrl, scen, plant=plant, design_model=model, energy_balance=False)
    w = response_signal(s.plant)
    st = settling_time(s.t, w, s.plant.w_tip_steady, s.step_time) \
        if s.plant.w_tip is not None else None
    k = max(1, len(w) // TIP_POINTS)
    out = {"final_tip_displacement": float(w[-1]), "settling_time_2pct": st,
           "peak_observer_error": None if s.plant.observer_error is None else
           float(np.abs(s.plant.observer_error[0]).max()),
           "_t": s.t[::k].tolist(), "_w_tip": w[::k].tolist()}
    return out


def influence(rows: list[dict], samples: list[dict], label: str) -> tuple[str | None, float]:
    """The parameter whose log factor correlates most (|Pearson|) with the abscissa of
    controller ``label`` (constant profile only)."""
    by = {r["sample"]: r["abscissa"] for r in rows if r["controller"] == label}
    names = [k for k, v in samples[0]["factors"].items() if v is not None] if samples else []
    best, score = None, 0.0
    for nm in names:
        x = np.array([np.log(s["factors"][nm]) for s in samples if s["sample"] in by])
        y = np.array([by[s["sample"]] for s in samples if s["sample"] in by])
        if x.size < 3 or np.std(x) == 0 or np.std(y) == 0:
            continue
        c = abs(float(np.corrcoef(x, y)[0, 1]))
        if c > score:
            best, score = nm, c
    return best, score
