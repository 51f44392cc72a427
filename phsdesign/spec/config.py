"""YAML configuration: load, validate, fill defaults, hash.

Layers (as pyro2 does): packaged defaults, then the user's file, then overrides given as
dotted paths (``plant.n_c=160``). Unknown keys are rejected with the closest valid key
suggested. The resolved configuration is a plain nested dict, written next to every
result (``config.yaml``) with its SHA-256 hash.

The YAML itself (1.2 core schema, duplicate keys, size limits, the writer) is read and
written by :mod:`phsdesign.spec.yamlio`.

Every error is a :class:`~phsdesign.errors.ConfigError` whose message names the key,
what was expected and what was found.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path

import numpy as np
import yaml

from ..errors import ConfigError, shorten
from ..limits import MAX_SIZES
from ..paths import check_path
from .boundary import components, port_names, resolve_boundary
from .checks import _check_keys, _number, _suggest, _type_name
from .coefficients import parameter_function as parameter_function  # re-exported
from .discretization import (  # re-exported: the family's spec (plant.discretization)
    DISCRETIZATIONS as DISCRETIZATIONS,
)
from .discretization import check_discretization_size as check_discretization_size
from .discretization import dense_discretization as dense_discretization
from .discretization import resolve_discretization as resolve_discretization
from .discretization import size_step as size_step
from .general import GENERAL_ONLY as GENERAL_ONLY
from .general import _resolve_general
from .general import is_full_L as is_full_L
from .piecewise import breaks_in, is_piecewise, resolve_piecewise
from .yamlio import MAX_CONFIG_DEPTH, MAX_OVERRIDE_CHARS, YAMLLimitError, read_yaml, safe_load
from .yamlio import dump_yaml as dump_yaml  # re-exported: the config's writer

MODELS = ("timoshenko", "wave", "euler_bernoulli", "general")

MODEL_DEFAULTS = {
    "timoshenko": {
        "domain": [0.0, 0.3],
        "parameters": {"T": 3.4531e5, "rho": 0.0643, "EI": 37.0116, "I_rho": 2.1485e-6},
        "boundary": {"left": "clamped", "right": ["force", "torque"]},
        "n_c": 80,
        "damping": {"kelvin_voigt": {}, "viscous": {}},
        "discretization": {"method": "staggered"},
    },
    "wave": {
        "domain": [0.0, 1.0],
        "parameters": {"T": 1.0, "rho": 1.0},
        "boundary": {"left": "fixed", "right": ["force"]},
        "n_c": 60,
        "damping": {"kelvin_voigt": {}, "viscous": {}},
        "discretization": {"method": "staggered"},
    },
    "euler_bernoulli": {
        "domain": [0.0, 0.3],
        "parameters": {"rho": 0.0643, "EI": 37.0116},
        "boundary": {"left": "clamped", "right": ["force", "torque"]},
        "n_c": 80,
        "damping": {"kelvin_voigt": {}, "viscous": {}},
        "discretization": {"method": "spectral", "mass": "consistent"},
    },
    "general": {
        "domain": [0.0, 1.0],
        "parameters": {},
        "boundary": {"left": "clamped", "right": []},
        "n_c": None,
        "damping": {},
        "discretization": {"method": "staggered"},
    },
}
MODEL_PORTS = {"timoshenko": ("force", "torque"), "wave": ("force",),
               "euler_bernoulli": ("force", "torque")}
N_VARIABLES = {"timoshenko": 4, "wave": 2, "euler_bernoulli": 2}
#: design.riccati.method's values: the solvers of phsdesign.synthesis.riccati (which
#: takes this tuple from here: imports point down, spec below synthesis).
RICCATI_METHODS = ("schur", "scipy", "lanzon")

DEFAULTS = {
    "name": None,
    "plant": {"model": "timoshenko"},
    "design": {
        "lqr": {"Q": 0.8, "R": 10.0, "N": None},
        "K": None,
        "R_c": 10.0,
        "R_c_auto": {"safety": 0.5},
        "riccati": {"method": "schur", "cross_check": None, "rtol": 1e-8, "refine": True},
    },
    "verify": {"n_c": 200, "baseline": {"Q": None, "R": None}},
    "simulate": {
        "t_end": 0.4,
        "dt": 1.0e-5,
        "initial": {"tip_force": 10.0, "tip_torque": 0.0},
        "reference": [{"time": 0.2, "port": "force", "value": 100.0}],
        "plant_n_c": 200,
        "extra_initial": [],
        "deformation": {"t_end": 0.2, "step_time": 0.1},
    },
}

PLANT_KEYS = ("model", "domain", "parameters", "boundary", "n_c", "damping",
              "discretization", "variables", "kinds", "P1", "P0", "G0", "L")
#: Structural damping (plant.damping) per model: Kelvin-Voigt retardation times of the
#: strain variables [s], and viscous coefficients per unit length on the velocities.
DAMPING_KEYS = {
    "timoshenko": {"kelvin_voigt": ("shear", "bending"),
                   "viscous": ("momentum", "angular_momentum")},
    "wave": {"kelvin_voigt": ("strain",), "viscous": ("momentum",)},
    "euler_bernoulli": {"kelvin_voigt": ("bending",), "viscous": ("momentum",)},
}
#: Sizes the discretization handles in floating point: a domain length and parameter
#: values outside these ranges overflow h, 1/h or the energy matrix (issue 14: a
#: domain [0, 1e-300] divided by zero). Rescale the units instead.
MIN_LENGTH, MAX_LENGTH = 1e-9, 1e9
MIN_PARAMETER, MAX_PARAMETER = 1e-30, 1e30


# --------------------------------------------------------------------------- helpers
def _merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def weight_matrix(value, n, key, definite=False, allow_none=False, build=True,
                  energy=None):
    """A weight: scalar (times I), list of n diagonal entries, or an n x n matrix; for a
    state weight also ``{energy: w}``, meaning w Q (x^T w Q x = 2 w H, the same weight
    on the plant's energy for every discretization, coordinates and n_c). ``energy`` is
    then the plant's Q (dense or sparse).

    Checked for shape, symmetry and (semi)definiteness. ``build=False`` checks a
    scalar or diagonal weight without forming the n x n matrix (the config is checked
    before the resource limits: n may be far too large for it) and returns None.
    """
    if value is None:
        if allow_none:
            return None
        raise ConfigError(key, "a number, a diagonal list or a matrix", "null")
    if isinstance(value, dict) and energy is not False:
        _check_keys(value, ["energy"], key)
        if "energy" not in value:
            raise ConfigError(f"{key}.energy", "a number w (the weight w Q on the energy)",
                              "nothing")
        w = _number(value["energy"], f"{key}.energy")
        if w < 0 or (definite and w == 0):
            raise ConfigError(f"{key}.energy", "a positive number" if definite else
                              "a non-negative number", repr(w))
        if not build:
            return None
        if energy is None:
            raise ConfigError(key, "a number, a diagonal list or a matrix (no plant energy "
                              "matrix here)", repr(value))
        Qp = energy.toarray() if hasattr(energy, "toarray") else np.asarray(energy)
        return w * 0.5 * (Qp + Qp.T)
    if isinstance(value, (bool, str, dict)):
        raise ConfigError(key, "a number, a diagonal list or a matrix",
                          f"{_type_name(value)} {value!r}")
    try:
        M = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(key, "a number, a list or a matrix of numbers",
                          f"{value!r}") from None
    if M.ndim <= 1:
        if M.ndim == 1 and M.shape != (n,):
            raise ConfigError(key, f"a scalar, {n} diagonal entries or a {n}x{n} matrix",
                              f"a list of {M.shape[0]} entries")
        if not np.all(np.isfinite(M)):
            raise ConfigError(key, "finite entries", "inf or nan")
        w = float(M.min())
        tol = 1e-12 * max(float(np.abs(M).max()), 1e-300)
        if definite and w <= tol:
            raise ConfigError(key, "a positive definite matrix", f"min eigenvalue {w:.4g}")
        if not definite and w < -tol:
            raise ConfigError(key, "a positive semidefinite matrix",
                              f"min eigenvalue {w:.4g}")
        if not build:
            return None
        return float(M) * np.eye(n) if M.ndim == 0 else np.diag(M)
    if M.shape != (n, n):
        raise ConfigError(key, f"a scalar, {n} diagonal entries or a {n}x{n} matrix",
                          f"a {M.shape[0]}x{M.shape[1]} matrix" if M.ndim == 2
                          else f"an array of shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ConfigError(key, "finite entries", "inf or nan")
    if not np.allclose(M, M.T, rtol=1e-12, atol=1e-14 * max(np.abs(M).max(), 1)):
        raise ConfigError(key, "a symmetric matrix", "a non-symmetric one")
    w = np.linalg.eigvalsh(0.5 * (M + M.T)).min()
    tol = 1e-12 * max(np.abs(M).max(), 1e-300)
    if definite and w <= tol:
        raise ConfigError(key, "a positive definite matrix", f"min eigenvalue {w:.4g}")
    if not definite and w < -tol:
        raise ConfigError(key, "a positive semidefinite matrix", f"min eigenvalue {w:.4g}")
    return M


# --------------------------------------------------------------------------- overrides
def parse_override(text: str):
    """``a.b.c=value`` -> (['a','b','c'], value), with value parsed as YAML."""
    if "=" not in text:
        raise ConfigError(f"override {text!r}", "KEY=VALUE with a dotted key", text)
    key, _, raw = text.partition("=")
    if key.count(".") >= MAX_CONFIG_DEPTH:
        raise ConfigError(f"override {shorten(text, 60)!r}", f"a dotted key of at most "
                          f"{MAX_CONFIG_DEPTH} parts", f"{key.count('.') + 1} parts")
    if any(not part.strip() for part in key.split(".")):
        raise ConfigError(f"override {shorten(text, 60)!r}", "KEY=VALUE with a dotted key "
                          "of non-empty names (plant.n_c=160)", repr(key))
    if len(text) > MAX_OVERRIDE_CHARS:
        raise ConfigError(f"override {text[:40]}...", f"at most {MAX_OVERRIDE_CHARS} "
                          "characters", f"{len(text)}")
    try:
        val = safe_load(raw)
    except YAMLLimitError as exc:
        raise ConfigError(f"override {key.strip()}", "a YAML value within the limits",
                          str(exc)) from None
    except yaml.YAMLError:
        val = raw
    return key.strip().split("."), val


def set_dotted(d: dict, path, value):
    """Set ``d[path[0]][path[1]]... = value``, creating dicts on the way."""
    cur = d
    for k in path[:-1]:
        if not isinstance(cur.get(k), dict):
            cur[k] = {}
        cur = cur[k]
    cur[path[-1]] = value


def _set_override(raw: dict, keys, value):
    """:func:`set_dotted`, except that a key below a discretization given by its name
    (``plant.discretization: spectral``, then ``plant.discretization.mass=lumped``)
    keeps the name as the method instead of replacing it."""
    keys = list(keys)
    plant = raw.get("plant")
    if len(keys) > 2 and keys[:2] == ["plant", "discretization"] and \
            isinstance(plant, dict) and isinstance(plant.get("discretization"), str):
        plant["discretization"] = {"method": plant["discretization"]}
    if keys[:2] == ["plant", "L"] and isinstance(plant, dict) and \
            plant.get("model") == "general":
        plant.pop("parameters", None)   # a resolved config's copy of the old L
    set_dotted(raw, keys, value)


def apply_overrides(cfg: dict, overrides) -> dict:
    """A resolved config with dotted overrides (``['plant.parameters.T=3e5', ...]`` or
    (path, value) pairs) applied and resolved again (files are not re-checked)."""
    raw = copy.deepcopy(cfg)
    for ov in overrides:
        keys, val = parse_override(ov) if isinstance(ov, str) else ov
        _set_override(raw, keys, val)
    return resolve(raw, check_files=False)


def load_config(path, overrides=()) -> dict:
    """Load, override (``['plant.n_c=160', ...]`` or (path, value) pairs) and resolve."""
    raw = read_yaml(path)
    for ov in overrides:
        keys, val = parse_override(ov) if isinstance(ov, str) else ov
        _set_override(raw, keys, val)
    if raw.get("name") is None:
        raw["name"] = Path(path).stem
    return resolve(raw, base_dir=Path(path).resolve().parent)


def resolve(raw: dict, base_dir=None, check_files: bool = True) -> dict:
    """Validate ``raw`` and return the resolved configuration (defaults filled in).

    ``base_dir`` resolves relative file paths (design.K) against the config's folder.
    ``check_files=False`` skips the existence check of design.K: the config of a
    written design, whose K is stored in design.npz, stays loadable after K.npy moves.
    """
    if not isinstance(raw, dict):
        raise ConfigError("config", "a mapping", _type_name(raw))
    _check_keys(raw, list(DEFAULTS), "")
    for sect in ("plant", "design", "verify", "simulate"):
        if sect in raw and not isinstance(raw[sect], dict):
            raise ConfigError(sect, "a mapping", f"{_type_name(raw[sect])} {raw[sect]!r}")
    cfg = {"name": check_name(raw.get("name") or "design")}
    cfg["plant"] = _resolve_plant(raw.get("plant", {}))
    nc = cfg["plant"]["n_c"]
    cfg["design"] = _resolve_design(raw.get("design", {}), nc, base_dir, check_files)
    cfg["verify"] = _resolve_verify(raw.get("verify", {}), cfg["plant"], nc)
    cfg["simulate"] = _resolve_simulate(raw.get("simulate", {}), cfg["plant"])
    return cfg


MAX_NAME_CHARS = 64


def check_name(name, key: str = "name") -> str:
    """A result name: it names the folder results/<name>, so it is a name, not a path
    (no separators, no leading dot, no control characters, at most MAX_NAME_CHARS)."""
    if not isinstance(name, str):
        raise ConfigError(key, "a string", f"{_type_name(name)} {name!r}")
    bad = [c for c in name if c in '/\\:*?"<>|' or ord(c) < 32 or ord(c) == 127]
    if bad:
        raise ConfigError(key, "a name without path separators or special characters",
                          f"{name!r} (contains {bad[0]!r})")
    if name.startswith(".") or name != name.strip() or not name:
        raise ConfigError(key, "a name that does not start with a dot or a space",
                          repr(name))
    if len(name) > MAX_NAME_CHARS:
        raise ConfigError(key, f"a name of at most {MAX_NAME_CHARS} characters",
                          f"{len(name)} characters")
    return name


def n_variables(plant: dict) -> int:
    if plant["model"] == "general":
        return len(plant["variables"])
    return N_VARIABLES[plant["model"]]


def check_state_size(value, nv: int, model: str, key: str, integral_float=False) -> int:
    """A state dimension: a positive multiple of ``nv``, the number of state variables
    of ``model`` (``integral_float`` also accepts 200.0). ConfigError naming ``key``."""
    ok_type = isinstance(value, (int, np.integer)) or (
        integral_float and isinstance(value, float) and float(value).is_integer())
    if isinstance(value, bool) or not ok_type:
        raise ConfigError(key, f"an integer (a positive multiple of {nv}, the number of "
                          f"state variables of model {model!r})",
                          f"{_type_name(value)} {value!r}"
                          + (" (write it without a decimal point or exponent)"
                             if isinstance(value, float) and float(value).is_integer()
                             else ""))
    if value <= 0 or int(value) % nv:
        raise ConfigError(key, f"a positive multiple of {nv} (the number of state "
                          f"variables of model {model!r})", repr(value))
    return int(value)


def check_plant_size(plant: dict, n_c, key: str, integral_float=False) -> int:
    """A size of a resolved ``plant``: a positive multiple of its number of variables
    and, for fem elements of degree p, of p times that (:func:`size_step`).
    ConfigError naming ``key``."""
    nv = n_variables(plant)
    n = check_state_size(n_c, nv, plant["model"], key, integral_float=integral_float)
    n = check_discretization_size(n, nv, resolve_discretization(
        plant.get("discretization")), key)
    step = plant_size_step(plant)
    if n % step:
        raise ConfigError(key, f"a multiple of {step} (one spectral element per segment of "
                          f"the piecewise coefficients, {step // nv} segments x {nv} "
                          "variables)", f"{n}", hint=f"use {step * max(1, round(n / step))}")
    return n


def _resolve_plant(raw):
    if not isinstance(raw, dict):
        raise ConfigError("plant", "a mapping", _type_name(raw))
    _check_keys(raw, PLANT_KEYS, "plant")
    model = raw.get("model", "timoshenko")
    if not isinstance(model, str) or model not in MODELS:
        raise ConfigError("plant.model", f"one of {list(MODELS)}", repr(model),
                          hint=_suggest(model, MODELS) if isinstance(model, str) else None)
    if model != "general":
        for k in GENERAL_ONLY:
            if k in raw:
                raise ConfigError(f"plant.{k}", f"no key {k!r} for model {model!r} "
                                  "(it belongs to model 'general')", "the key")
    d = _merge(MODEL_DEFAULTS[model], {k: v for k, v in raw.items() if k != "parameters"})
    d["model"] = model

    dom = d["domain"]
    if not isinstance(dom, (list, tuple)) or len(dom) != 2:
        raise ConfigError("plant.domain", "a list [a, b]", repr(dom))
    a = _number(dom[0], "plant.domain[0]")
    b = _number(dom[1], "plant.domain[1]")
    if not b > a:
        raise ConfigError("plant.domain", "a non-empty interval [a, b] with b > a",
                          f"[{a}, {b}]" + (" (reversed)" if b < a else " (empty)"))
    length = b - a
    if not (MIN_LENGTH <= length <= MAX_LENGTH
            and length >= 1e-9 * max(abs(a), abs(b))):
        raise ConfigError("plant.domain", f"a length b - a between {MIN_LENGTH:g} and "
                          f"{MAX_LENGTH:g} (and at least 1e-9 times |a|, |b|)",
                          f"[{a:g}, {b:g}], length {length:g}")
    d["domain"] = [a, b]

    if model == "general":
        _resolve_general(raw, d)
    params = raw.get("parameters", {})
    if not isinstance(params, dict):
        raise ConfigError("plant.parameters", "a mapping", _type_name(params))
    valid_params = list(MODEL_DEFAULTS[model]["parameters"])
    if model == "general" and params and params != d["parameters"]:
        # a resolved config repeats plant.L as parameters L1, L2, ...: that is fine
        raise ConfigError("plant.parameters", "no parameters for model 'general' (its "
                          "coefficients are plant.L, P1, P0 and G0)",
                          f"keys {list(params)[:5]}")
    if model != "general":
        _check_keys(params, valid_params, "plant.parameters")
        d["parameters"] = {**MODEL_DEFAULTS[model]["parameters"], **params}
    zs = np.linspace(a, b, 2001)
    for k, v in d["parameters"].items():
        # the key the user wrote: plant.L[i] for the general class
        key = (f"plant.L[{int(k[1:]) - 1}]" if model == "general"
               else f"plant.parameters.{k}")
        if is_piecewise(v):
            v = d["parameters"][k] = resolve_piecewise(v, key, (a, b))
        f = parameter_function(v, key)
        vals = f(zs)
        if not np.all(np.isfinite(vals)):
            raise ConfigError(key, "finite values on the domain",
                              "inf or nan")
        if vals.min() <= 0:
            i = int(np.argmin(vals))
            raise ConfigError(key, "a positive value everywhere on "
                              f"[{a}, {b}]", f"{vals[i]:.4g} at z = {zs[i]:.4g}")
        if not (MIN_PARAMETER <= vals.min() and vals.max() <= MAX_PARAMETER):
            i = int(np.argmin(vals) if vals.min() < MIN_PARAMETER else np.argmax(vals))
            raise ConfigError(key, f"values between {MIN_PARAMETER:g} "
                              f"and {MAX_PARAMETER:g} (choose units in that range)",
                              f"{vals[i]:.4g} at z = {zs[i]:.4g}")
        if isinstance(v, (int, float)):
            d["parameters"][k] = float(v)
    if model == "general" and not is_full_L(d["L"]):
        d["L"] = [d["parameters"][f"L{i + 1}"] for i in range(len(d["L"]))]

    d["boundary"] = resolve_boundary(d["boundary"], model, plant_components(d),
                                     MODEL_DEFAULTS[model]["boundary"])
    d["damping"] = _resolve_damping(raw.get("damping"), model, zs)
    d["discretization"] = resolve_discretization(
        raw.get("discretization", MODEL_DEFAULTS[model]["discretization"]))
    rd = raw.get("discretization")
    if model == "euler_bernoulli" and not (isinstance(rd, dict) and "mass" in rd):
        d["discretization"]["mass"] = "consistent"   # its C1 space has no lumped mass
    if d["discretization"]["method"] == "staggered":
        if model == "euler_bernoulli":
            raise ConfigError("plant.discretization", "fem or spectral for the "
                              "Euler-Bernoulli beam (the staggered grid is the paper's "
                              "scheme for first-order operators; this one is second "
                              "order)", "'staggered'")
        check_staggered_boundary(d)
        if model == "general" and _coupling_P1(d):
            raise ConfigError("plant.P1", "a P1 pairing each strain with one momentum for "
                              "the staggered grid (a coupling P1 needs "
                              "plant.discretization fem or spectral)", "a coupling P1")
        if model == "general" and is_full_L(d.get("L")):
            raise ConfigError("plant.L", "a diagonal L for the staggered grid (its "
                              "scheme pairs each grid variable with one energy; a full L "
                              "needs plant.discretization fem or spectral)", "a matrix")

    nv = n_variables(d)
    nc = d["n_c"]
    if nc is None:
        raise ConfigError("plant.n_c", f"a positive multiple of {nv}", "nothing")
    check_state_size(nc, nv, model, "plant.n_c")
    # the fem degree against plant.n_c is checked when the design model is built
    # (build_plant): `verify --discretization` on a design of another family never
    # builds a model of plant.n_c states
    return d


def _resolve_damping(raw, model, zs):
    """plant.damping: {kelvin_voigt: {variable: tau}, viscous: {variable: c}}, each a
    number or an expression of z, >= 0 on the domain; none for model 'general' (its
    dissipation is G0)."""
    empty = {"kelvin_voigt": {}, "viscous": {}}
    if raw is None or (isinstance(raw, dict) and not any(raw.values())):
        return empty if model in DAMPING_KEYS else {}
    if model not in DAMPING_KEYS:
        raise ConfigError("plant.damping", f"no damping section for model {model!r} (its "
                          "dissipation is plant.G0)", "a damping section")
    if not isinstance(raw, dict):
        raise ConfigError("plant.damping", "a mapping {kelvin_voigt: {...}, viscous: "
                          "{...}}", repr(raw))
    _check_keys(raw, list(DAMPING_KEYS[model]), "plant.damping")
    out = {}
    for kind, names in DAMPING_KEYS[model].items():
        sect = raw.get(kind) or {}
        if not isinstance(sect, dict):
            raise ConfigError(f"plant.damping.{kind}", f"a mapping with keys from "
                              f"{list(names)}", repr(sect))
        _check_keys(sect, list(names), f"plant.damping.{kind}")
        out[kind] = {}
        for k, v in sect.items():
            key = f"plant.damping.{kind}.{k}"
            if is_piecewise(v):
                v = resolve_piecewise(v, key, (zs[0], zs[-1]))
            f = parameter_function(v, key)
            vals = f(zs)
            if not np.all(np.isfinite(vals)):
                raise ConfigError(key, "finite values on the domain", "inf or nan")
            if vals.min() < 0:
                i = int(np.argmin(vals))
                raise ConfigError(key, "a value >= 0 everywhere on the domain",
                                  f"{vals[i]:.4g} at z = {zs[i]:.4g}")
            if vals.max() > MAX_PARAMETER:
                i = int(np.argmax(vals))
                raise ConfigError(key, f"values at most {MAX_PARAMETER:g} (choose units)",
                                  f"{vals[i]:.4g} at z = {zs[i]:.4g}")
            out[kind][k] = float(v) if isinstance(v, (int, float)) else v
    return out


def _resolve_design(raw, nc, base_dir, check_files=True):
    if not isinstance(raw, dict):
        raise ConfigError("design", "a mapping", _type_name(raw))
    _check_keys(raw, list(DEFAULTS["design"]), "design")
    d = _merge(DEFAULTS["design"], raw)
    lqr = d["lqr"]
    if not isinstance(lqr, dict):
        raise ConfigError("design.lqr", "a mapping {Q:, R:, N:}", repr(lqr))
    _check_keys(lqr, ["Q", "R", "N"], "design.lqr")
    weight_matrix(lqr["Q"], nc, "design.lqr.Q", build=False)
    # R's size is known only once the plant is built (number of ports); a scalar or
    # diagonal is checked there. Type errors are caught here, also when design.K is
    # given (the weights are then unused, but a config holding them must be valid).
    _weight_type(lqr["R"], "design.lqr.R", definite=True)
    if lqr["N"] is not None:
        # the column count (number of inputs) is checked once the plant is built
        Nx = _weight_type(lqr["N"], "design.lqr.N")
        if Nx.ndim != 2 or Nx.shape[0] != nc:
            raise ConfigError("design.lqr.N", f"a {nc} x (number of inputs) matrix",
                              f"an array of shape {Nx.shape}")
    if d["K"] is not None:
        if not isinstance(d["K"], str):
            raise ConfigError("design.K", "a path to a .npy/.npz file", repr(d["K"]))
        check_path(d["K"], "design.K")  # ENAMETOOLONG is bad input, not a bug
        p = Path(d["K"])
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
            check_path(p, "design.K")  # the config's folder and K: PATH_MAX as a whole
        if check_files and not p.exists():
            raise ConfigError("design.K", "an existing .npy or .npz file", f"no file {str(p)!r}")
        d["K"] = str(p)
    rc = d["R_c"]
    if rc != "auto":
        if isinstance(rc, str):
            raise ConfigError("design.R_c", "a positive number (alpha in R_c = alpha I) or "
                              "'auto'", repr(rc), hint=_suggest(rc, ["auto"]))
        _number(rc, "design.R_c", positive=True)
        d["R_c"] = float(rc)
    auto = d["R_c_auto"]
    if not isinstance(auto, dict):
        raise ConfigError("design.R_c_auto", "a mapping {safety: ...}", repr(auto))
    _check_keys(auto, ["safety"], "design.R_c_auto")
    s = _number(auto["safety"], "design.R_c_auto.safety", positive=True)
    if not s < 1:
        raise ConfigError("design.R_c_auto.safety", "a number in (0, 1)", repr(s))
    ric = d["riccati"]
    if not isinstance(ric, dict):
        raise ConfigError("design.riccati", "a mapping {method:, cross_check:, rtol:}", repr(ric))
    _check_keys(ric, ["method", "cross_check", "rtol", "refine"], "design.riccati")
    if not isinstance(ric["refine"], bool):
        raise ConfigError("design.riccati.refine", "true or false", repr(ric["refine"]))
    METHODS = RICCATI_METHODS
    if ric["method"] not in METHODS:
        raise ConfigError("design.riccati.method", f"one of {list(METHODS)}",
                          repr(ric["method"]), hint=_suggest(ric["method"], METHODS))
    cc = ric["cross_check"]
    if cc is not None and cc is not False and cc not in (*METHODS, "newton"):
        raise ConfigError("design.riccati.cross_check", f"null (automatic), false, "
                          f"'newton' or one of {list(METHODS)}", repr(cc))
    if cc is not None and cc is not False and cc == ric["method"]:
        raise ConfigError("design.riccati.cross_check", "a method other than "
                          f"design.riccati.method ({ric['method']!r}), null or false",
                          repr(cc))
    rt = _number(ric["rtol"], "design.riccati.rtol", positive=True)
    if rt > 1e-8:
        raise ConfigError("design.riccati.rtol", "a relative residual bound <= 1e-8 (the "
                          "largest the design accepts)", repr(rt))
    return d


def _weight_type(v, key, definite=False):
    """Type check of a weight whose size is known only later: numbers, at most 2-D."""
    if v is None or isinstance(v, (bool, str, dict)):
        raise ConfigError(key, "a number, a diagonal list or a matrix",
                          f"{_type_name(v)} {v!r}")
    try:
        M = np.asarray(v, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(key, "a number, a list or a matrix of numbers", repr(v)) from None
    if M.ndim > 2:
        raise ConfigError(key, "a number, a diagonal list or a matrix",
                          f"an array of shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ConfigError(key, "finite entries", "inf or nan")
    if definite:
        if M.ndim < 2 and not np.all(M > 0):
            raise ConfigError(key, "positive entries (a positive definite weight)",
                              repr(v))
        if M.ndim == 2:
            if M.shape[0] != M.shape[1]:
                raise ConfigError(key, "a square matrix", f"shape {M.shape}")
            weight_matrix(M, M.shape[0], key, definite=True)
    return M


def _resolve_verify(raw, plant, nc):
    if not isinstance(raw, dict):
        raise ConfigError("verify", "a mapping", _type_name(raw))
    _check_keys(raw, list(DEFAULTS["verify"]), "verify")
    d = _merge(DEFAULTS["verify"], raw)
    nv = n_variables(plant)
    vals = d["n_c"] if isinstance(d["n_c"], list) else [d["n_c"]]
    if not vals or len(vals) > MAX_SIZES:
        raise ConfigError("verify.n_c", f"a size or a list of 1 to {MAX_SIZES} sizes",
                          f"a list of {len(vals)}")
    for v in vals:
        # (the fem degree is checked where a size is built, analysis.verify.check_size:
        # a design verified on another family keeps its own sizes)
        check_state_size(v, nv, plant["model"], "verify.n_c")
    bl = d["baseline"]
    if not isinstance(bl, dict):
        raise ConfigError("verify.baseline", "a mapping {Q:, R:}", repr(bl))
    _check_keys(bl, ["Q", "R"], "verify.baseline")
    weight_matrix(bl["Q"], nc, "verify.baseline.Q", allow_none=True, build=False)
    if bl["R"] is not None:
        _weight_type(bl["R"], "verify.baseline.R", definite=True)
    return d


def _resolve_simulate(raw, plant):
    if not isinstance(raw, dict):
        raise ConfigError("simulate", "a mapping", _type_name(raw))
    _check_keys(raw, list(DEFAULTS["simulate"]), "simulate")
    d = _merge(DEFAULTS["simulate"], raw)
    t_end = _number(d["t_end"], "simulate.t_end", positive=True)
    dt = _number(d["dt"], "simulate.dt", positive=True)
    if dt > t_end:
        raise ConfigError("simulate.dt", f"a step <= t_end = {t_end}", repr(dt))
    d["t_end"], d["dt"] = t_end, dt
    ports = plant_ports(plant)
    init_keys = ["tip_force", "tip_torque"]
    if not isinstance(d["extra_initial"], list):
        raise ConfigError("simulate.extra_initial", "a list of initial conditions",
                          repr(d["extra_initial"]))
    for where, items in (("simulate.initial", [d["initial"]]),
                         *((f"simulate.extra_initial[{i}]", [it])
                           for i, it in enumerate(d["extra_initial"] or []))):
        for it in items:
            if not isinstance(it, dict):
                raise ConfigError(where, "a mapping {tip_force:, tip_torque:}", repr(it))
            _check_keys(it, init_keys, where)
            for k, v in it.items():
                _number(v, f"{where}.{k}")
    # a static equilibrium under tip loads exists only for a model with a displacement
    # and its left end held (clamped/fixed; bodies at the right rest in statics): other
    # plants start at rest, and a nonzero tip load on them is an error
    from .boundary import terminations

    held = plant["model"] in MODEL_PORTS and all(
        t.given == "flow" and t.port is None and t.body is None
        for t in terminations(plant["boundary"], plant["model"],
                              plant_components(plant))["left"])
    if not held:
        rest = dict.fromkeys(init_keys, 0.0)
        d["initial"] = {**rest, **(raw.get("initial") or {})}
        left = shorten(repr(plant["boundary"]["left"]), 80)
        why = (f"model {plant['model']!r} has no tip load" if plant["model"] not in
               MODEL_PORTS else f"left end {left} is not held")
        for where, it in (("simulate.initial", d["initial"]),
                          *((f"simulate.extra_initial[{i}]", e)
                            for i, e in enumerate(d["extra_initial"]))):
            for k, v in it.items():
                if float(v) != 0:
                    raise ConfigError(f"{where}.{k}", "0, rest (a static equilibrium "
                                      "under a tip load needs a held, clamped or fixed, "
                                      f"left end; the {why})", repr(v))
        d["initial"] = {k: float(v) for k, v in d["initial"].items()}
    refs = d["reference"]
    if "reference" not in raw:
        # the packaged default steps port 'force'; a plant whose ports have other names
        # (model 'general') gets the same step on its first actuated port
        refs = d["reference"] = [{**r, "port": ports[0]} for r in refs]
    if not isinstance(refs, list):
        raise ConfigError("simulate.reference", "a list of {time:, port:, value:}", repr(refs))
    for i, r in enumerate(refs):
        key = f"simulate.reference[{i}]"
        if not isinstance(r, dict):
            raise ConfigError(key, "a mapping {time:, port:, value:}", repr(r))
        _check_keys(r, ["time", "port", "value"], key)
        for k in ("time", "port", "value"):
            if k not in r:
                raise ConfigError(f"{key}.{k}", "a value", "nothing")
        _number(r["time"], f"{key}.time")
        _number(r["value"], f"{key}.value")
        if r["port"] not in ports:
            raise ConfigError(f"{key}.port", f"one of the actuated ports {ports}",
                              repr(r["port"]))
    pn = d["plant_n_c"]
    nv = n_variables(plant)
    check_state_size(pn, nv, plant["model"], "simulate.plant_n_c")
    df = d["deformation"]
    if not isinstance(df, dict):
        raise ConfigError("simulate.deformation", "a mapping {t_end:, step_time:}", repr(df))
    _check_keys(df, ["t_end", "step_time"], "simulate.deformation")
    _number(df["t_end"], "simulate.deformation.t_end", positive=True)
    _number(df["step_time"], "simulate.deformation.step_time")
    return d


# --------------------------------------------------------------------------- use
def config_hash(cfg: dict) -> str:
    """SHA-256 of the canonical JSON of the resolved config (first 16 hex digits)."""
    text = json.dumps(cfg, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_pde(plant: dict):
    """The :class:`~phsdesign.plant.models.PortHamiltonianPDE` of a resolved ``plant`` section."""
    from ..plant import models

    fns = {k: parameter_function(v, f"plant.parameters.{k}")
           for k, v in plant["parameters"].items()}
    damping = {kind: {k: parameter_function(v, f"plant.damping.{kind}.{k}")
                      for k, v in sect.items()}
               for kind, sect in (plant.get("damping") or {}).items()}
    bnd = plant["boundary"]
    if plant["model"] == "timoshenko":
        return models.timoshenko(domain=plant["domain"], damping=damping, boundary=bnd,
                                 **fns)
    if plant["model"] == "wave":
        return models.wave(domain=plant["domain"], damping=damping, boundary=bnd, **fns)
    if plant["model"] == "euler_bernoulli":
        return models.euler_bernoulli(domain=plant["domain"], damping=damping,
                                      boundary=bnd, **fns)
    n = len(plant["variables"])
    L = ([[parameter_function(plant["L"][i][j], f"plant.L[{i}][{j}]") for j in range(n)]
          for i in range(n)] if is_full_L(plant["L"]) else
         [fns[f"L{i + 1}"] for i in range(n)])
    return models.general(
        plant["variables"], plant["kinds"], plant["P1"], plant["P0"], plant["G0"],
        L, plant["domain"], {}, boundary=bnd)


def _coupling_P1(plant: dict) -> bool:
    """A general plant whose P1 couples a strain with several momenta."""
    from ..plant.models import pair_transform

    return pair_transform(plant["kinds"], np.asarray(plant["P1"], float)) is not None


def plant_size_step(plant: dict) -> int:
    """Sizes of this plant's models are multiples of this: :func:`size_step`, times the
    number of segments of piecewise coefficients for the spectral method (one element
    per segment)."""
    disc = resolve_discretization(plant.get("discretization"))
    step = size_step(n_variables(plant), disc)
    if disc["method"] == "spectral":
        coeffs = list(plant["parameters"].values())
        for sect in (plant.get("damping") or {}).values():
            coeffs += list(sect.values())
        step *= len(breaks_in(coeffs)) + 1
    return step


def check_staggered_boundary(plant: dict) -> None:
    """The staggered grid represents the paper's boundary only (held at the left end,
    free or force-driven at the right, no bodies): otherwise a ConfigError naming the
    end and the discretizations that can."""
    from .boundary import terminations

    terms = terminations(plant["boundary"], plant["model"], plant_components(plant))
    left_ok = all(t.given == "flow" and t.port is None and t.body is None
                  for t in terms["left"])
    end = "left" if not left_ok else "right"
    if left_ok and all(t.given == "effort" and t.body is None for t in terms["right"]):
        return
    want = "held (clamped, fixed)" if end == "left" else "free or force-driven, no body"
    raise ConfigError(f"plant.boundary.{end}", f"{want} on the staggered grid (the "
                      "paper's scheme); other ends need plant.discretization fem or "
                      "spectral", shorten(repr(plant["boundary"][end]), 80))


def plant_components(plant: dict) -> tuple:
    """Per conjugate pair (effort name, flow name, body key) of a (partly) resolved
    ``plant`` section (:func:`phsdesign.spec.boundary.components`; a general plant whose
    P1 couples a strain with several momenta: per strain, its ``<strain>_flow``)."""
    if plant["model"] == "general":
        from ..plant.models import general_components_of

        return general_components_of(plant["variables"], plant["kinds"], plant["P1"])
    return components(plant["model"], plant.get("variables", ()), plant.get("kinds", ()),
                      plant.get("P1"))


def plant_ports(plant: dict) -> list:
    """The input names of a resolved ``plant`` section, in order (left end first)."""
    return port_names(plant["boundary"], plant_components(plant))


def build_plant(cfg: dict, n_c: int | None = None, sparse: bool = False):
    """Discretize the config's plant at total state dimension ``n_c`` (default:
    plant.n_c) by ``plant.discretization``; ``sparse`` assembles CSR matrices (large
    refined plants)."""
    from ..plant import galerkin
    from ..plant.discretize import discretize

    plant = cfg["plant"]
    nv = n_variables(plant)
    key = "plant.n_c" if n_c is None else "n_c"
    n_c = check_plant_size(plant, plant["n_c"] if n_c is None else n_c, key,
                           integral_float=True)
    disc = resolve_discretization(plant.get("discretization"))
    if plant["model"] == "euler_bernoulli":
        from ..plant import hermite

        P = hermite.discretize(build_pde(plant), n_c // nv, method=disc["method"],
                               degree=disc.get("degree"), mass=disc.get("mass"),
                               sparse=sparse)
    elif disc["method"] == "staggered":
        P = discretize(build_pde(plant), n_c // nv, sparse=sparse)
    else:
        P = galerkin.discretize(build_pde(plant), n_c // nv, method=disc["method"],
                                degree=disc.get("degree"), mass=disc["mass"], sparse=sparse)
    for k in ("J", "R", "Q", "B"):
        M = getattr(P, k)
        data = M.data if hasattr(M, "data") and not isinstance(M, np.ndarray) else M
        if not np.all(np.isfinite(data)):
            raise ConfigError("plant", "parameters whose discretization is finite (choose "
                              "units nearer 1)", f"inf or nan in {k} at n_c = {n_c}")
    return P
