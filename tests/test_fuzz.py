"""Fuzz suite (issue 14): every input either loads or raises ConfigError (exit status 2).

Covers the config loader (read_yaml, resolve, load_config, parse_override,
apply_overrides), the expression evaluator (compile_expression and the functions it
returns) and the design-file loader (files.load_source, controller.load) on a real
design with mutated arrays, corrupt bytes and garbage config.yaml files.

The contract: for any input the library returns or raises
:class:`phsdesign.errors.ConfigError`. Any other exception (RecursionError,
MemoryError, ZeroDivisionError, LinAlgError, TypeError, KeyError, IndexError,
OverflowError, ...) is a bug; nothing here catches it.

Example counts: ``make test`` (profile ``phsdesign-ci``) runs a bounded number of
examples per test with a fixed seed (``derandomize``), so the run is reproducible and
short; ``make fuzz`` (``PHSDESIGN_FUZZ=1``, profile ``phsdesign-fuzz``) runs 50 times
as many, randomly seeded, and keeps failing examples in ``.hypothesis/``.
"""

from __future__ import annotations

import copy
import math
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import traceback
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import ROOT
from hypothesis import HealthCheck, currently_in_test_context, event, given, reject, settings
from hypothesis import strategies as st

from phsdesign import controller as controller_mod
from phsdesign import files
from phsdesign.errors import ConfigError
from phsdesign.spec import config
from phsdesign.spec.expr import BINARY_FUNCTIONS, FUNCTIONS, ExpressionError, compile_expression

# --------------------------------------------------------------------------- profiles
_SUPPRESS = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much,
             HealthCheck.large_base_example]
settings.register_profile("phsdesign-ci", max_examples=40, derandomize=True, deadline=None,
                          database=None, suppress_health_check=_SUPPRESS, print_blob=True)
settings.register_profile("phsdesign-fuzz", max_examples=2000, derandomize=False,
                          deadline=None, suppress_health_check=_SUPPRESS, print_blob=True)
FUZZ = os.environ.get("PHSDESIGN_FUZZ", "").strip().lower() not in ("", "0", "false", "no")
PROFILE = settings.get_profile("phsdesign-fuzz" if FUZZ else "phsdesign-ci")
FUZZ_FACTOR = 50


def fuzz(n: int = 40) -> settings:
    """``n`` examples under ``make test``, FUZZ_FACTOR * n under ``make fuzz``. Applied
    per test (not ``settings.load_profile``), so other modules keep their settings."""
    return settings(PROFILE, max_examples=n * FUZZ_FACTOR if FUZZ else n)


def _event(text):
    """hypothesis.event (statistics: --hypothesis-show-statistics) inside a test only."""
    if currently_in_test_context():
        event(text)


def loads_or_config_error(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, or None when it raises ConfigError; anything else
    fails the test."""
    recursion = None
    try:
        out = fn(*args, **kwargs)
    except ConfigError:
        _event(f"{fn.__name__}: ConfigError")
        return None
    except RecursionError as exc:
        frames = [f for f in traceback.extract_tb(exc.__traceback__)
                  if "phsdesign" in f.filename]
        recursion = "; ".join(dict.fromkeys(
            f"{f.name} ({Path(f.filename).name}:{f.lineno})" for f in frames[-3:]))
    if recursion is not None:
        # still a failure, raised outside the handler from one fixed line: the depth
        # at which the stack runs out varies from run to run, and hypothesis would
        # report a FlakyFailure instead of shrinking to a minimal example
        raise AssertionError(f"RecursionError in {fn.__name__}; innermost library "
                             f"frames: {recursion or '?'}")
    _event(f"{fn.__name__}: loads")
    return out


ZS = np.linspace(0.0, 1.0, 11)

# --------------------------------------------------------------------------- base configs
BASE_TEXTS = {p.name: p.read_text() for p in sorted((ROOT / "configs").glob("*.yaml"))}
BASE_DOCS = {k: config.safe_load(v) for k, v in BASE_TEXTS.items()}


def _all_keys():
    keys = set()

    def walk(d):
        if isinstance(d, dict):
            for k, v in d.items():
                keys.add(k)
                walk(v)
        elif isinstance(d, list):
            for v in d:
                walk(v)

    for d in (config.DEFAULTS, config.MODEL_DEFAULTS, *BASE_DOCS.values()):
        walk(d)
    keys.update(config.PLANT_KEYS)
    for sect in config.DAMPING_KEYS.values():
        keys.update(sect)
        for names in sect.values():
            keys.update(names)
    return sorted(k for k in keys if isinstance(k, str))


ALL_KEYS = _all_keys()
WORDS = sorted({*config.MODELS, "clamped", "fixed", "free", "force", "torque", "thrust",
                "strain", "momentum", "q", "p", "auto", "schur", "scipy", "lanzon", "bogus",
                "", " ", "~", "null", "true", "yes", "no", "on", "nan", ".nan", "inf", ".inf",
                "-.inf", "1e-5", "1e309", "1e-320", "0x1F", "0o17", "017", "1:20", "1_000",
                "z", "-z", "1/z", "z - 0.5", "sin(z)", "1 + 0.5*z", "exp(1000*z)", "log(z)",
                "sqrt(-1)", "z**-1", "0*z", "__import__('os')", "../x", "a/b"})
HUGE_INTS = [2**31, 2**31 - 4, 2**32, 2**53, 2**63 - 1, 2**63, 2**64, -(2**63), 10**30,
             10**400, 4 * 10**6, 1 << 40]
EDGE_FLOATS = [0.0, -0.0, 1e-300, 5e-324, -1e-300, 1e300, 1.7976931348623157e308, -1e308,
               math.nan, math.inf, -math.inf, 1e-9, 1e9, 1e30, 1e-30, 0.5, 1.0, -1.0]

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-1000, 1000),
    st.sampled_from(HUGE_INTS),
    st.floats(),
    st.sampled_from(EDGE_FLOATS),
    st.sampled_from(WORDS),
    st.text(max_size=12),
)
KEYS = st.one_of(st.sampled_from(ALL_KEYS), st.text(max_size=8), st.integers(-3, 3),
                 st.none(), st.booleans())
VALUES = st.recursive(
    SCALARS,
    lambda ch: st.lists(ch, max_size=5) | st.dictionaries(KEYS, ch, max_size=5),
    max_leaves=25,
)
# numeric matrices and lists that look like weights, domains or state sizes
NUMERIC_LISTS = st.one_of(
    st.lists(st.sampled_from(EDGE_FLOATS) | st.integers(-10, 10), max_size=5),
    st.integers(0, 5).flatmap(lambda n: st.lists(
        st.lists(st.floats(-1e3, 1e3) | st.sampled_from(EDGE_FLOATS), min_size=n, max_size=n),
        min_size=n, max_size=n)),
)
LEAVES = st.one_of(VALUES, NUMERIC_LISTS)


def _paths(doc, prefix=()):
    """Every path (tuple of keys/indices) into ``doc``, containers included."""
    out = []
    if isinstance(doc, dict):
        items = doc.items()
    elif isinstance(doc, list):
        items = enumerate(doc)
    else:
        return out
    for k, v in items:
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


def _containers(doc, prefix=()):
    """Paths of the dicts in ``doc`` (() is the document itself)."""
    out = [prefix] if isinstance(doc, dict) else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.extend(_containers(v, (*prefix, k)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.extend(_containers(v, (*prefix, i)))
    return out


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = (_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict)
                  else copy.deepcopy(v))
    return out


@st.composite
def mutated_configs(draw, docs=None):
    """A shipped config (configs/*.yaml, optionally with the packaged defaults filled
    in, or one of ``docs``) with 1-5 mutations: a value (leaf or section) replaced by a
    random one, a key deleted, a key added."""
    doc = copy.deepcopy(draw(st.sampled_from(docs or [BASE_DOCS[k] for k in
                                                      sorted(BASE_DOCS)])))
    if draw(st.booleans()):  # make the defaults visible to the mutations too
        doc = _with_defaults(doc)
    for _ in range(draw(st.integers(1, 5))):
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        paths = _paths(doc)
        if op in ("replace", "delete") and paths:
            path = draw(st.sampled_from(paths))
            parent = _get(doc, path[:-1])
            if op == "delete":
                del parent[path[-1]]
            else:
                parent[path[-1]] = draw(LEAVES)
        else:
            where = _get(doc, draw(st.sampled_from(_containers(doc))))
            where[draw(KEYS)] = draw(LEAVES)
    return doc


def _with_defaults(doc):
    """``doc`` with the packaged defaults filled in (as data, not resolved), so that
    every key a config may hold is a path into it."""
    doc = _merge({k: v for k, v in config.DEFAULTS.items() if k != "plant"}, doc)
    plant = doc.get("plant") if isinstance(doc.get("plant"), dict) else {}
    model = plant.get("model", "timoshenko")
    if model in config.MODEL_DEFAULTS:
        doc["plant"] = _merge(config.MODEL_DEFAULTS[model], plant)
        if model == "general":
            doc["plant"].pop("parameters", None)
        else:
            for kind, names in config.DAMPING_KEYS[model].items():
                doc["plant"]["damping"][kind] = dict.fromkeys(names, 0.0)
    return doc


FULL_DOCS = {k: _with_defaults(v) for k, v in BASE_DOCS.items()}
LEAF_PATHS = sorted({(name, p) for name, doc in FULL_DOCS.items() for p in _paths(doc)},
                    key=repr)
EDGE_VALUES = [*HUGE_INTS, *EDGE_FLOATS, None, True, False, "", "auto", "z", "1/z", "-z",
               "nan", "1e-5", "1e309", "0o17", [], {}, [1.0], [1.0, 2.0], [[1.0]],
               [[1e308, 0.0], [0.0, 1e308]], [10**400, 1], {"x": 1}, -1, 0, 1, 2, 3, 7,
               "x" * 500]


def _write(tmp: Path, text: str | bytes, name="config.yaml") -> Path:
    p = Path(tmp) / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8", errors="surrogatepass")
    return p


def _dump(doc) -> str:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


def _check_loaded(cfg):
    """What a loaded config promises: a dict, a hashable and re-loadable one."""
    assert isinstance(cfg, dict)
    config.config_hash(cfg)
    config.dump_yaml(cfg)


# --------------------------------------------------------------------------- config loader
@fuzz(60)
@given(text=st.one_of(st.text(max_size=300),
                      st.text(alphabet=st.sampled_from(list("{}[]:,-?&*!|>'\"#%@` \n\t.az01e+=_"))
                              , max_size=300),
                      st.binary(max_size=300).map(lambda b: b.decode("latin-1"))))
def test_yaml_text_loads_or_config_error(text):
    """Raw text as config.yaml: read_yaml then resolve, and load_config."""
    with tempfile.TemporaryDirectory() as tmp:
        p = _write(tmp, text)
        raw = loads_or_config_error(config.read_yaml, p)
        if raw is not None:
            assert isinstance(raw, dict)
            cfg = loads_or_config_error(config.resolve, raw, check_files=False)
            if cfg is not None:
                _check_loaded(cfg)
        cfg = loads_or_config_error(config.load_config, p)
        if cfg is not None:
            _check_loaded(cfg)


@fuzz(40)
@given(data=st.binary(max_size=400))
def test_binary_config_file_loads_or_config_error(data):
    """Arbitrary bytes (not UTF-8, NUL bytes, BOMs) as config.yaml."""
    with tempfile.TemporaryDirectory() as tmp:
        p = _write(tmp, data)
        cfg = loads_or_config_error(config.load_config, p)
        if cfg is not None:
            _check_loaded(cfg)


@fuzz(60)
@given(doc=st.dictionaries(st.sampled_from(list(config.DEFAULTS)) | KEYS, VALUES, max_size=6))
def test_random_yaml_documents(doc):
    """Random YAML mappings (top-level keys mostly valid, values random)."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg = loads_or_config_error(config.load_config, _write(tmp, _dump(doc)))
        if cfg is not None:
            _check_loaded(cfg)
    cfg = loads_or_config_error(config.resolve, copy.deepcopy(doc), check_files=False)
    if cfg is not None:
        _check_loaded(cfg)


@fuzz(80)
@given(doc=mutated_configs())
def test_mutated_shipped_configs(doc):
    """configs/*.yaml with random leaves replaced, keys deleted and keys added, through
    the file loader and through resolve on the data."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg = loads_or_config_error(config.load_config, _write(tmp, _dump(doc)))
        if cfg is not None:
            _check_loaded(cfg)
    cfg = loads_or_config_error(config.resolve, copy.deepcopy(doc), check_files=False)
    if cfg is not None:
        _check_loaded(cfg)


@fuzz(100)
@given(where=st.sampled_from(LEAF_PATHS), value=st.sampled_from(EDGE_VALUES))
def test_one_value_at_a_time(where, value):
    """Each key of the shipped configs (defaults filled in) set to each edge value
    (huge and big integers, 1e308, subnormals, nan, inf, strings, lists, mappings)."""
    name, path = where
    doc = copy.deepcopy(FULL_DOCS[name])
    _get(doc, path[:-1])[path[-1]] = copy.deepcopy(value)
    cfg = loads_or_config_error(config.resolve, doc, check_files=False)
    if cfg is not None:
        _check_loaded(cfg)


@fuzz(40)
@given(doc=mutated_configs())
def test_loaded_config_round_trips(doc):
    """A config that loads is written as config.yaml beside every design and read back
    by the design loader (resolve(read_yaml(...), check_files=False)): that must give
    the same config again, not an error."""
    cfg = loads_or_config_error(config.resolve, copy.deepcopy(doc), check_files=False)
    if cfg is None:
        return
    with tempfile.TemporaryDirectory() as tmp:
        p = _write(tmp, config.dump_yaml(cfg))
        again = config.resolve(config.read_yaml(p), check_files=False)
    assert again == cfg


@fuzz(60)
@given(value=st.sampled_from(WORDS) | st.text(max_size=12) | st.sampled_from(
           ["1e5", "1e-5", "0o17", "0x1F", "1_000", "017", ".5", "+1", "-.inf", "1:20",
            "yes", "off", "~", "NULL", "3.4531e5", "1E3", "0.5e1"]),
       key=st.sampled_from(["name", "plant.parameters.T", "plant.damping.viscous.momentum"]))
def test_strings_round_trip(value, key):
    """A string value that loads (a name, an expression) must come back as the same
    string from the config.yaml written beside a design: the writer's YAML (PyYAML,
    YAML 1.1) must quote what the reader (YAML 1.2 numbers) would take as a number."""
    doc = {}
    config.set_dotted(doc, key.split("."), value)
    cfg = loads_or_config_error(config.resolve, doc, check_files=False)
    if cfg is None:
        return
    with tempfile.TemporaryDirectory() as tmp:
        p = _write(tmp, config.dump_yaml(cfg))
        again = config.resolve(config.read_yaml(p), check_files=False)
    assert again == cfg


@fuzz(40)
@given(doc=mutated_configs())
def test_loaded_plant_discretizes(doc):
    """A config that loads gives a plant (build_plant) with finite matrices, or a
    ConfigError: loading promises the numbers are usable."""
    cfg = loads_or_config_error(config.resolve, copy.deepcopy(doc), check_files=False)
    if cfg is None:
        return
    if cfg["plant"]["n_c"] > 400:
        return  # a valid but large model: slow, not a loader question
    P = loads_or_config_error(config.build_plant, cfg)
    if P is not None:
        for k in ("J", "R", "Q", "B"):
            assert np.all(np.isfinite(np.asarray(getattr(P, k)))), k


DOMAINS = st.tuples(st.floats() | st.sampled_from(EDGE_FLOATS) | st.integers(-10, 10),
                    st.floats() | st.sampled_from(EDGE_FLOATS) | st.integers(-10, 10))


@fuzz(60)
@given(domain=DOMAINS | st.sampled_from([(0.0, 0.3), (0.0, 1.0), (0.0, 1e-9), (0.0, 1e9)]),
       model=st.sampled_from(["timoshenko", "wave"]),
       scale=st.sampled_from([None, 1e-300, 1e-30, 1e-10, 1e10, 1e30, 1e300]),
       damping=st.sampled_from([None, 0.0, 5e-324, 1e-300, 1.0, 1e30, 1e200, 1e300, 1e308]),
       kind=st.sampled_from(["viscous", "kelvin_voigt"]))
def test_domains_and_parameter_scales(domain, model, scale, damping, kind):
    """plant.domain [a, b] over the whole float range (tiny, huge, subnormal, reversed,
    nan), with the parameters and a damping coefficient optionally scaled: loads and
    discretizes to finite matrices, or ConfigError."""
    plant = {"model": model, "domain": list(domain), "n_c": 8 if model == "timoshenko" else 4}
    if scale is not None:
        plant["parameters"] = {k: v * scale for k, v in
                               config.MODEL_DEFAULTS[model]["parameters"].items()}
    if damping is not None:
        plant["damping"] = {kind: {config.DAMPING_KEYS[model][kind][0]: damping}}
    cfg = loads_or_config_error(config.resolve, {"plant": plant, "verify": {"n_c": 200},
                                                 "simulate": {"plant_n_c": 200}})
    if cfg is None:
        return
    P = loads_or_config_error(config.build_plant, cfg)
    if P is not None:
        for k in ("J", "R", "Q", "B"):
            assert np.all(np.isfinite(np.asarray(getattr(P, k)))), k


def _nested(kind: str, depth: int, leaf="1") -> str:
    if kind.startswith("block"):
        depth = min(depth, 1500)  # the indentation grows as depth**2
    if kind == "flow-list":
        return "[" * depth + leaf + "]" * depth
    if kind == "flow-map":
        return "{a: " * depth + leaf + "}" * depth
    if kind == "block-list":
        return "".join("  " * i + "-\n" for i in range(depth)) + "  " * depth + leaf + "\n"
    if kind == "block-map":
        return "".join("  " * i + "a:\n" for i in range(depth)) + "  " * depth + leaf + "\n"
    return "- " * depth + leaf  # compact block list


# PyYAML's scanner is quadratic in flow depth (a depth of 3000 takes ~1.2 s to refuse):
# the deepest documents only under make fuzz
DEPTHS = st.integers(1, 120) | st.sampled_from([200, 330, 500, 990, 1000]
                                               + ([1500, 3000, 10000] if FUZZ else []))
NEST_KINDS = st.sampled_from(["flow-list", "flow-map", "block-list", "block-map", "compact"])


@fuzz(20)
@given(kind=NEST_KINDS, depth=DEPTHS,
       key=st.sampled_from(["", "name", "plant", "plant.domain", "plant.parameters.T",
                            "plant.damping", "plant.damping.viscous", "design.lqr.Q",
                            "design.riccati", "verify.n_c", "simulate.reference",
                            "simulate.extra_initial", "simulate.initial"]))
def test_deep_nesting(kind, depth, key):
    """Deeply nested lists/maps as the whole document or as the value of a key."""
    value = _nested(kind, depth)
    with tempfile.TemporaryDirectory() as tmp:
        if not key:
            text = value if kind.startswith("flow") else "x:\n" + textwrap.indent(value, "  ")
        else:
            parts = key.split(".")
            text = "".join("  " * i + f"{k}:\n" for i, k in enumerate(parts))
            text += textwrap.indent(value, "  " * len(parts))
        loads_or_config_error(config.load_config, _write(tmp, text))
    base = config.load_config(ROOT / "configs" / "beam.yaml")
    if key:
        loads_or_config_error(config.apply_overrides, base, [f"{key}={_flow(kind, depth)}"])


def _flow(kind, depth):
    return _nested("flow-map" if kind.endswith("map") else "flow-list", depth)


@fuzz(40)
@given(prefix=st.sampled_from(["name", "plant", "plant.domain", "plant.parameters",
                               "plant.parameters.T", "plant.boundary", "plant.damping",
                               "plant.damping.viscous", "design", "design.lqr",
                               "design.riccati", "verify", "verify.baseline", "simulate",
                               "simulate.initial", "simulate.deformation"]),
       depth=DEPTHS, through=st.sampled_from(["apply_overrides", "load_config"]))
def test_deep_override_paths(prefix, depth, through):
    """--set with a long dotted key (plant.damping.x.x.x...=1): set_dotted nests one
    mapping per component, so the key's length is the value's depth."""
    text = prefix + ".x" * depth + "=1"
    beam = ROOT / "configs" / "beam.yaml"
    if through == "apply_overrides":
        loads_or_config_error(config.apply_overrides, config.load_config(beam), [text])
    else:
        loads_or_config_error(config.load_config, beam, [text])


OVERRIDE_KEYS = st.one_of(
    st.sampled_from([".".join(map(str, p)) for p in _paths(BASE_DOCS["beam.yaml"])]),
    st.sampled_from(ALL_KEYS),
    st.text(alphabet=st.sampled_from(list("abn_cdQRT.")), max_size=20),
    st.integers(1, 3000).map(lambda n: "plant.damping.viscous" + ".x" * n),
)


@fuzz(60)
@given(key=OVERRIDE_KEYS, value=st.text(max_size=40) | VALUES.map(
    lambda v: yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()),
    sep=st.sampled_from(["=", "=", " = ", ":", "=="]))
def test_overrides(key, value, sep):
    """--set KEY=VALUE: parse_override, apply_overrides on a resolved config and
    load_config(path, overrides)."""
    text = f"{key}{sep}{value}"
    loads_or_config_error(config.parse_override, text)
    base = config.load_config(ROOT / "configs" / "beam.yaml")
    cfg = loads_or_config_error(config.apply_overrides, base, [text])
    if cfg is not None:
        _check_loaded(cfg)
    cfg = loads_or_config_error(config.load_config, ROOT / "configs" / "beam.yaml", [text])
    if cfg is not None:
        _check_loaded(cfg)


@fuzz(30)
@given(path=st.lists(KEYS.filter(lambda k: k is not None), min_size=1, max_size=5),
       value=VALUES)
def test_override_pairs(path, value):
    """(path, value) pairs, as the sweep runner passes them."""
    base = config.load_config(ROOT / "configs" / "beam.yaml")
    cfg = loads_or_config_error(config.apply_overrides, base, [(path, value)])
    if cfg is not None:
        _check_loaded(cfg)


def test_alias_bombs_are_bounded():
    """YAML aliases that expand to 10^12 values, in a subprocess with a time limit: a
    ConfigError, not a hang or MemoryError."""
    script = textwrap.dedent(r"""
        import sys, tempfile, pathlib
        from phsdesign.errors import ConfigError
        from phsdesign.spec import config
        for key in ("name", "plant.domain", "design.lqr.Q", "simulate.extra_initial",
                    "simulate.reference"):
            lines = ["a0: &a0 [1.0]"] + [
                f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 13)]
            *head, last = key.split(".")
            text = "\n".join(lines) + "\n"
            text += "".join("  " * i + f"{k}:\n" for i, k in enumerate(head))
            text += "  " * len(head) + f"{last}: *a12\n"
            p = pathlib.Path(tempfile.mkdtemp()) / "c.yaml"
            p.write_text(text)
            try:
                config.load_config(p)
            except ConfigError:
                pass
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_large_state_sizes_are_bounded():
    """plant.n_c of 4e4 .. 2^40 in a subprocess with 4 GB of address space: ConfigError,
    not MemoryError, ValueError or the OOM killer (np.eye(n_c) is 12.8 GB at 4e4)."""
    script = textwrap.dedent(r"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
        from phsdesign.errors import ConfigError
        from phsdesign.spec import config
        bad = []
        for n in (40_000, 400_000, 4_000_000, 2**31 - 4, 1 << 40, 10**30):
            for key in ("plant.n_c", "verify.n_c", "simulate.plant_n_c"):
                sect, k = key.split(".")
                try:
                    config.resolve({sect: {k: n}})
                except ConfigError:
                    continue
                except BaseException as exc:
                    bad.append(f"{key}={n}: {type(exc).__name__}: {str(exc)[:80]}")
        print("\n".join(bad) or "ok")
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=300, env={**os.environ, "OPENBLAS_NUM_THREADS": "1",
                                         "OMP_NUM_THREADS": "1"})
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stdout + r.stderr[-2000:]


# --------------------------------------------------------------------------- expressions
NUMBERS = st.one_of(
    st.integers(0, 10**6).map(str),
    st.floats(min_value=0, allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(["0", "0.0", "1", "2", "1e308", "1e309", "1e-320", "5e-324", "1e999",
                     "9" * 400, "1" + "0" * 5000, "0x10", "0o17", "0b1", "1_000", "1j", "2.5e-324",
                     ".5", "5.", "1e-400", "00", "1e+308"]),
)
ATOMS = st.one_of(
    NUMBERS, NUMBERS, st.just("z"), st.just("z"), st.sampled_from(["pi", "e"]),
    st.sampled_from(["x", "nan", "inf", "True", "None", "'a'", '"s"', "b'x'", "...",
                     "np", "__builtins__", "Z", "zeta", "[]", "()", "{}", "f'{z}'"]),
)
FUNCS = st.sampled_from(["sin", "cos", "tan", "exp", "log", "log10", "sqrt", "abs", "tanh",
                         "sinh", "cosh", "arctan", "arcsin", "arccos", "minimum", "maximum",
                         "eval", "exec", "__import__", "open", "print", "getattr", "max",
                         "np.sin", "numpy.exp", "z", "pi"])
BINOPS = st.sampled_from(["+", "-", "*", "/", "**", "+", "-", "*", "/", "**", "//", "%",
                          "@", "<<", ">>", "&", "|", "^", "<", "==", " and ", " or ", " if "])
UNOPS = st.sampled_from(["-", "-", "+", "~", "not ", "--", "- -"])


def _paren(s, wrap):
    return f"({s})" if wrap else s


def _allowed(ch):
    """What the evaluator accepts: + - * / **, unary - +, whitelisted functions with
    their arity (any numbers, z, pi, e inside)."""
    return st.one_of(
        st.tuples(ch, st.sampled_from(["+", "-", "*", "/", "**"]), ch, st.booleans()).map(
            lambda t: _paren(f"{t[0]} {t[1]} {t[2]}", t[3])),
        st.tuples(st.sampled_from(["-", "+", "--", "- -"]), ch).map(lambda t: f"{t[0]}{t[1]}"),
        st.tuples(st.sampled_from(sorted(set(FUNCTIONS) - set(BINARY_FUNCTIONS))), ch).map(
            lambda t: f"{t[0]}({t[1]})"),
        st.tuples(st.sampled_from(BINARY_FUNCTIONS), ch, ch).map(
            lambda t: f"{t[0]}({t[1]}, {t[2]})"),
    )


def _extend(ch):
    return st.one_of(
        _allowed(ch), _allowed(ch), _allowed(ch),
        st.tuples(ch, BINOPS, ch, st.booleans()).map(
            lambda t: _paren(f"{t[0]}{t[1]}{t[2]}" + (" else z" if t[1] == " if " else ""),
                             t[3])),
        st.tuples(UNOPS, ch).map(lambda t: f"{t[0]}{t[1]}"),
        st.tuples(FUNCS, st.lists(ch, max_size=3)).map(lambda t: f"{t[0]}({', '.join(t[1])})"),
        st.tuples(FUNCS, ch).map(lambda t: f"{t[0]}(x={t[1]})"),
        st.tuples(ch, st.sampled_from(["real", "imag", "T", "__class__", "shape"])).map(
            lambda t: f"({t[0]}).{t[1]}"),
        ch.map(lambda s: f"(lambda z: {s})(z)"),
        ch.map(lambda s: f"({s})[0]"),
        st.tuples(ch, ch).map(lambda t: f"[{t[0]}, {t[1]}]"),
        st.tuples(ch, ch).map(lambda t: f"({t[0]}, {t[1]})"),
        ch.map(lambda s: f"{s} for z in z"),
        ch.map(lambda s: f"(y := {s})"),
    )


VALID_ATOMS = st.one_of(NUMBERS, st.just("z"), st.just("z"), st.sampled_from(["pi", "e"]))
#: expressions the evaluator accepts (values anything: negative, inf, nan)
VALID_EXPRESSIONS = st.recursive(VALID_ATOMS, _allowed, max_leaves=15)
#: positive on most domains: what a parameter looks like, to reach the discretization
POSITIVE_EXPRESSIONS = st.one_of(
    VALID_EXPRESSIONS.map(lambda s: f"1 + ({s})**2"),
    VALID_EXPRESSIONS.map(lambda s: f"exp({s})"),
    VALID_EXPRESSIONS.map(lambda s: f"abs({s})"),
    st.tuples(st.sampled_from(["1e-30", "1e-20", "1", "1e20", "1e30", "1e300"]),
              VALID_EXPRESSIONS).map(lambda t: f"{t[0]} * (2 + sin({t[1]}))"),
)
#: the whole grammar, disallowed constructs included
EXPRESSIONS = st.one_of(VALID_EXPRESSIONS, st.recursive(ATOMS, _extend, max_leaves=20))


def _evaluates(text, zs=ZS):
    """compile_expression(text): ExpressionError, or a function that maps the grid to
    a float array of its shape (values may be inf/nan: the caller checks those)."""
    try:
        f = compile_expression(text)
    except ExpressionError:
        return None
    out = f(zs)
    assert isinstance(out, np.ndarray) and out.shape == np.shape(zs), (text, out)
    assert out.dtype == float, (text, out.dtype)
    return out


@fuzz(150)
@given(text=EXPRESSIONS)
def test_expression_grammar(text):
    """Random expressions from a grammar: numbers (huge, tiny, hex, complex), z, pi, e,
    + - * / ** and operators that are not allowed, unary chains, whitelisted functions
    with any number of arguments, attribute access, lambdas, names, strings."""
    _evaluates(text)


@fuzz(60)
@given(text=st.text(max_size=80) | st.text(alphabet=st.sampled_from(
    list("z()+-*/.e0123456789 sincoexplgqrtabmx,_")), max_size=80))
def test_expression_random_text(text):
    _evaluates(text)


LONG_PATTERNS = {
    "sum": lambda n: "z+" * n + "z",
    "product": lambda n: "z" + "*z" * n,
    "power": lambda n: "z**" * n + "z",
    "unary": lambda n: "-" * n + "z",
    "parens": lambda n: "(" * n + "z" + ")" * n,
    "calls": lambda n: "sin(" * n + "z" + ")" * n,
    "binary-calls": lambda n: "minimum(z, " * n + "z" + ")" * n,
    "digits": lambda n: "1" * n,
    "spaces": lambda n: " " * n + "z",
    "names": lambda n: "z" * n,
}


@fuzz(60)
@given(pattern=st.sampled_from(sorted(LONG_PATTERNS)),
       n=st.integers(1, 1200) | st.sampled_from([99, 100, 199, 200, 332, 333, 499, 500, 998,
                                                 999, 1000, 1001, 4300, 5000, 100_000]))
def test_long_expressions(pattern, n):
    """Very long and very deep expressions, directly and as plant.parameters.T (on a
    domain where z > 0, so that the sums and products are positive)."""
    text = LONG_PATTERNS[pattern](n)
    _evaluates(text)
    loads_or_config_error(config.resolve, {"plant": {"domain": [1.0, 2.0],
                                                     "parameters": {"T": text}}})


@fuzz(60)
@given(text=st.one_of(POSITIVE_EXPRESSIONS, POSITIVE_EXPRESSIONS, EXPRESSIONS),
       where=st.sampled_from(["T", "rho", "EI", "I_rho", "damping", "general-L", "wave-T"]),
       domain=st.sampled_from([[0.0, 1.0], [0.0, 0.3], [-1.0, 1.0], [0.0, 1e-300],
                               [1e300, 1.1e300], [0.0, 1e-9], [-5e-324, 5e-324], [2.0, 3.0]]))
def test_expressions_in_configs(text, where, domain):
    """An expression as a plant parameter, a damping coefficient or a general L: loads
    or ConfigError (ExpressionError must become ConfigError)."""
    if where == "damping":
        plant = {"damping": {"viscous": {"momentum": text}}}
    elif where == "general-L":
        plant = copy.deepcopy(BASE_DOCS["general_string.yaml"]["plant"])
        plant["L"] = [text, 1.0]
    elif where == "wave-T":
        plant = {"model": "wave", "parameters": {"T": text}}
    else:
        plant = {"parameters": {where: text}}
    plant["domain"] = domain
    plant["n_c"] = 4 if where in ("general-L", "wave-T") else 8
    cfg = loads_or_config_error(config.resolve, {"plant": plant, "verify": {"n_c": 200},
                                                 "simulate": {"plant_n_c": 200}})
    if cfg is None:
        return
    _check_loaded(cfg)
    P = loads_or_config_error(config.build_plant, cfg)
    if P is not None:
        for k in ("J", "R", "Q", "B"):
            assert np.all(np.isfinite(np.asarray(getattr(P, k)))), (k, text)


# --------------------------------------------------------------------------- design files
@pytest.fixture(scope="module")
def design_folder(beam1, tmp_path_factory):
    """Design 1 written once: (folder, design.npz arrays, controller.npz arrays)."""
    folder = tmp_path_factory.mktemp("fuzz_design") / "d"
    files.write_design(beam1, out=folder, plot=False, update_latest=False)
    files.save_mat(folder / "controller.mat", controller_mod.mat_arrays(beam1.controller()))
    with np.load(folder / "design.npz") as z:
        design = {k: z[k] for k in z.files}
    with np.load(folder / "controller.npz") as z:
        ctrl = {k: z[k] for k in z.files}
    return folder, design, ctrl


def _write_npz(path: Path, arrays: dict):
    """An .npz written member by member (any key, object arrays pickled)."""
    with zipfile.ZipFile(path, "w") as zf:
        for k, a in arrays.items():
            with zf.open(f"{k}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=True)


def _copy(folder: Path, tmp: str) -> Path:
    out = Path(tmp) / "d"
    shutil.copytree(folder, out)
    return out


NPZ_KEY = st.text(alphabet=st.sampled_from(list("abcJQRKLBcAdtx_0")), min_size=1, max_size=6)
MUTATIONS = ["nan", "inf", "-inf", "scale", "negate", "asym", "transpose", "flatten",
             "drop-row", "drop-col", "add-row", "empty", "scalar", "3d", "str", "bytes",
             "object", "object-ragged", "complex", "bool", "int", "float16", "float32",
             "datetime", "structured", "zeros", "delete", "swap", "rename", "extra", "huge",
             "tiny", "identity", "random"]


def _mutate_array(data, a, kind):
    a = np.asarray(a)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # the test's own casts, not the library's
        try:
            return _mutate_array_(data, a.copy(), kind)
        except (TypeError, ValueError):
            return a  # not applicable (a ragged object array cast to str, -bool, ...)


def _mutate_array_(data, a, kind):
    if kind in ("nan", "inf", "-inf", "huge", "tiny"):
        if a.dtype.kind != "f":
            a = a.astype(float) if a.dtype.kind in "biu" else np.array(1.0)
        a = np.array(a, dtype=float)
        if a.size:
            i = data.draw(st.integers(0, a.size - 1))
            a.flat[i] = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf, "huge": 1e308,
                         "tiny": 5e-324}[kind]
        return a
    if kind == "scale":
        if a.dtype.kind not in "biuf":
            return a
        return a * data.draw(st.sampled_from([-1.0, 0.0, 1e-300, 1e300, 1 + 1e-9, 2.0]))
    if kind == "negate":
        return -a if a.dtype.kind in "biuf" else a
    if kind == "asym":
        if a.ndim != 2 or not a.size or a.dtype.kind not in "biuf":
            return a
        a = a.astype(float)
        i = data.draw(st.integers(0, a.shape[0] - 1))
        j = data.draw(st.integers(0, a.shape[1] - 1))
        a[i, j] += data.draw(st.sampled_from([1e-14, 1e-9, 1e-6, 1.0, 1e6]))
        return a
    if kind == "transpose":
        return a.T
    if kind == "flatten":
        return a.ravel()
    if kind == "drop-row":
        return a[:-1] if a.ndim else a
    if kind == "drop-col":
        return a[:, :-1] if a.ndim >= 2 else a
    if kind == "add-row":
        return np.concatenate([a, a[:1]]) if a.ndim and a.shape[0] else a
    if kind == "empty":
        return np.zeros(data.draw(st.sampled_from([(0,), (0, 0), (0, 2), (80, 0)])))
    if kind == "scalar":
        return np.float64(data.draw(st.sampled_from([0.0, 1.0, -1.0, np.nan])))
    if kind == "3d":
        return a[None]
    if kind == "str":
        return a.astype(str)
    if kind == "bytes":
        return a.astype(bytes)
    if kind == "object":
        return a.astype(object)
    if kind == "object-ragged":
        return np.array([np.zeros(2), np.zeros(3), "x", None], dtype=object)
    if kind == "complex":
        return a.astype(complex) + 1j if a.dtype.kind in "biufc" else a
    if kind == "bool":
        return a.astype(bool) if a.dtype.kind in "biuf" else a
    if kind == "int":
        return np.nan_to_num(a).astype(np.int64) if a.dtype.kind in "biuf" else a
    if kind == "float16":
        return a.astype(np.float16) if a.dtype.kind in "biuf" else a
    if kind == "float32":
        return a.astype(np.float32) if a.dtype.kind in "biuf" else a
    if kind == "datetime":
        return np.zeros(a.shape, dtype="datetime64[s]")
    if kind == "structured":
        return np.zeros(a.shape, dtype=[("x", float), ("y", int)])
    if kind == "zeros":
        return np.zeros_like(a)
    if kind == "identity":
        return np.eye(a.shape[0]) if a.ndim == 2 else a
    if kind == "random":
        if a.dtype.kind not in "biuf":
            return a
        rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
        return rng.standard_normal(a.shape)
    raise AssertionError(kind)


def _mutate_arrays(data, arrays: dict, n_max=3) -> dict:
    arrays = dict(arrays)
    for _ in range(data.draw(st.integers(1, n_max), label="n_mutations")):
        kind = data.draw(st.sampled_from(MUTATIONS), label="mutation")
        keys = sorted(arrays)
        if kind == "extra" or not keys:
            arrays[data.draw(NPZ_KEY, label="new key")] = np.zeros(
                data.draw(st.sampled_from([(), (2,), (80, 80)])))
            continue
        k = data.draw(st.sampled_from(keys), label="key")
        if kind == "delete":
            del arrays[k]
        elif kind == "swap":
            k2 = data.draw(st.sampled_from(keys), label="swap with")
            arrays[k], arrays[k2] = arrays[k2], arrays[k]
        elif kind == "rename":
            arrays[data.draw(NPZ_KEY, label="renamed to")] = arrays.pop(k)
        else:
            arrays[k] = _mutate_array(data, arrays[k], kind)
    return arrays


def _loaded_source(src):
    assert isinstance(src, files.ControllerSource)
    c = src.controller
    for k in ("Ac", "By", "Br", "Cc", "Dc"):
        assert np.all(np.isfinite(getattr(c, k))), k


@fuzz(60)
@given(data=st.data(), target=st.sampled_from(["folder", "design.npz"]))
def test_mutated_design_npz(design_folder, data, target):
    """design.npz with arrays mutated (NaN/inf entries, wrong shapes and dtypes, strings
    and object arrays, negative-definite Qc, non-skew Jc, swapped/missing/extra keys)."""
    folder, design, _ = design_folder
    arrays = _mutate_arrays(data, design)
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy(folder, tmp)
        _write_npz(d / "design.npz", arrays)
        src = loads_or_config_error(files.load_source, d if target == "folder"
                                    else d / "design.npz")
        if src is not None:
            _loaded_source(src)


# the mutations that matter most, one key at a time: each of the checked keys
@fuzz(60)
@given(data=st.data(), key=st.sampled_from(list(files.DESIGN_KEYS)),
       kind=st.sampled_from([m for m in MUTATIONS if m not in ("extra", "swap", "rename")]))
def test_design_npz_one_key(design_folder, data, key, kind):
    folder, design, _ = design_folder
    arrays = dict(design)
    if kind == "delete":
        del arrays[key]
    else:
        arrays[key] = _mutate_array(data, arrays[key], kind)
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy(folder, tmp)
        _write_npz(d / "design.npz", arrays)
        src = loads_or_config_error(files.load_source, d)
        if src is not None:
            _loaded_source(src)


def _at_diagonal(value):
    def f(a):
        a = np.array(a, dtype=float)
        if a.ndim == 2 and min(a.shape):
            a[-1, -1] = value
        elif a.size:
            a.flat[-1] = value
        else:
            a = np.array(value)
        return a
    return f


FIXED_MUTATIONS = {
    "nan": _at_diagonal(np.nan),
    "inf": _at_diagonal(np.inf),
    "1e308-diagonal": _at_diagonal(1e308),
    "-1e308-diagonal": _at_diagonal(-1e308),
    "5e-324-diagonal": _at_diagonal(5e-324),
    "negated": lambda a: -np.asarray(a, dtype=float),
    "asymmetric": lambda a: (np.asarray(a, dtype=float) + np.eye(*np.shape(a)[:2], k=1)
                             if np.ndim(a) == 2 else a),
    "transposed": lambda a: np.asarray(a).T,
    "zeros": lambda a: np.zeros_like(a, dtype=float),
    "empty": lambda a: np.zeros((0, 0)),
    "scalar": lambda a: np.float64(1.0),
    "strings": lambda a: np.asarray(a).astype(str),
    "objects": lambda a: np.asarray(a).astype(object),
    "complex": lambda a: np.asarray(a, dtype=complex) + 1j,
    "deleted": None,
}


@pytest.mark.parametrize("which,key", [
    *(("design.npz", k) for k in files.DESIGN_KEYS),
    *(("controller.npz", k) for k in (*controller_mod.REQUIRED, *controller_mod.PH_KEYS))])
def test_each_key_fixed_mutations(design_folder, which, key):
    """Each checked key of design.npz and controller.npz, with each of FIXED_MUTATIONS
    (deterministic: NaN, inf, +-1e308 on the diagonal, negated, asymmetric, transposed,
    zero, empty, scalar, strings, objects, complex, deleted)."""
    folder, design, ctrl = design_folder
    base = design if which == "design.npz" else ctrl
    bad = []
    for name, mutate in FIXED_MUTATIONS.items():
        arrays = dict(base)
        if mutate is None:
            del arrays[key]
        else:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                arrays[key] = mutate(arrays[key])
        with tempfile.TemporaryDirectory() as tmp:
            d = _copy(folder, tmp)
            if which == "controller.npz":
                (d / "design.npz").unlink()
            _write_npz(d / which, arrays)
            try:
                src = loads_or_config_error(files.load_source, d)
                if src is not None:
                    _loaded_source(src)
            except Exception as exc:
                bad.append(f"{key} {name}: {type(exc).__name__}: {exc}")
    assert not bad, f"{which}: " + "; ".join(bad)


@fuzz(60)
@given(data=st.data(), beside=st.booleans())
def test_mutated_controller_npz(design_folder, data, beside):
    """controller.npz with mutated arrays (names and strings too), alone or with the
    design's config.yaml beside it; controller.load and files.load_source."""
    folder, _, ctrl = design_folder
    arrays = _mutate_arrays(data, ctrl)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "c"
        d.mkdir()
        if beside:
            shutil.copy(folder / "config.yaml", d / "config.yaml")
        _write_npz(d / "controller.npz", arrays)
        c = loads_or_config_error(controller_mod.load, d / "controller.npz")
        if c is not None:
            assert isinstance(c, controller_mod.Controller)
        src = loads_or_config_error(files.load_source, d)
        if src is not None:
            _loaded_source(src)


@st.composite
def corrupt_bytes(draw, original: bytes):
    kind = draw(st.sampled_from(["truncate", "flip", "insert", "garbage", "empty", "zip-junk"]))
    if kind == "truncate":
        return original[:draw(st.integers(0, len(original) - 1))]
    if kind == "flip":
        b = bytearray(original)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(b) - 1))
            b[i] = draw(st.integers(0, 255))
        return bytes(b)
    if kind == "insert":
        i = draw(st.integers(0, len(original)))
        return original[:i] + draw(st.binary(min_size=1, max_size=64)) + original[i:]
    if kind == "empty":
        return b""
    if kind == "zip-junk":  # a valid zip whose members are not .npy files
        import io

        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # duplicate member names are wanted here
            for name in draw(st.lists(NPZ_KEY, min_size=1, max_size=3)):
                zf.writestr(name + draw(st.sampled_from([".npy", "", ".txt"])),
                            draw(st.binary(max_size=200)))
        return buf.getvalue()
    return draw(st.binary(max_size=500))


_WORKER = r"""
import resource, sys, warnings
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
warnings.simplefilter("ignore")
import numpy as np
from phsdesign import controller, files
from phsdesign.errors import ConfigError
for line in sys.stdin:
    fn, path = line.rstrip("\n").split("\t")
    try:
        if fn == "load":
            controller.load(path)
        else:
            c = files.load_source(path).controller
            assert all(np.all(np.isfinite(getattr(c, k))) for k in ("Ac", "By", "Br", "Cc",
                                                                   "Dc")), "non-finite"
        res = "loads"
    except ConfigError:
        res = "ConfigError"
    except BaseException as exc:
        res = f"{type(exc).__name__}: {exc}"[:300]
    sys.stdout.write(res.replace("\n", " ") + "\n")
    sys.stdout.flush()
"""


class LoaderWorker:
    """controller.load / files.load_source in a child process with 3 GB of address
    space, for corrupt files: a loader that segfaults (scipy's .mat reader) or
    allocates what a corrupt header declares must fail the test, not kill pytest or
    wake the OOM killer. The child is restarted after a crash."""

    LIMIT = 3 << 30

    def __init__(self):
        self.proc = None

    def _start(self):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER, str(self.LIMIT)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, env=env, cwd=tempfile.gettempdir())

    def __call__(self, fn: str, path) -> str:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.proc.stdin.write(f"{fn}\t{path}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            rc = self.proc.wait(timeout=60)
            self.proc = None
            how = f"signal {-rc}" if rc < 0 else f"exit status {rc}"
            return f"crash: the loader process died ({how})"
        return line.strip()

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=60)


@pytest.fixture(scope="module")
def loader():
    w = LoaderWorker()
    yield w
    w.close()


@fuzz(60)
@given(data=st.data(), which=st.sampled_from(["design.npz", "controller.npz",
                                              "controller.mat"]))
def test_corrupt_file_bytes(design_folder, loader, data, which):
    """Truncated, bit-flipped, padded or garbage bytes of design.npz, controller.npz and
    controller.mat (the npz members are stored uncompressed, so flips reach the arrays),
    loaded in a child process (:class:`LoaderWorker`)."""
    folder, _, _ = design_folder
    original = (folder / which).read_bytes()
    blob = data.draw(corrupt_bytes(original), label="bytes")
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy(folder, tmp)
        (d / which).write_bytes(blob)
        calls = ([("load_source", d)] if which == "design.npz" else
                 [("load", d / which), ("load_source", d / which)])
        for fn, path in calls:
            res = loader(fn, path)
            _event(f"{fn}: {res.split(':')[0]}")
            assert res in ("loads", "ConfigError"), f"{fn}({which}): {res}"


@pytest.mark.parametrize("which,span", [("controller.mat", range(128, 256)),
                                         ("controller.npz", range(0, 192))])
def test_header_bytes_one_at_a_time(design_folder, loader, which, span):
    """Every byte of the first element of controller.mat (its tag, array flags,
    dimensions, name and the data tag of A) and of the zip/.npy headers of
    controller.npz set to 0x00 and to 0xFF, one at a time, loaded in the child process."""
    folder, _, _ = design_folder
    original = (folder / which).read_bytes()
    bad = []
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy(folder, tmp)
        for pos in span:
            for val in (0x00, 0xFF):
                b = bytearray(original)
                if b[pos] == val:
                    continue
                b[pos] = val
                (d / which).write_bytes(bytes(b))
                res = loader("load", d / which)
                if res not in ("loads", "ConfigError"):
                    bad.append(f"byte {pos} = {val:#04x}: {res}")
    assert not bad, f"{which}: " + "; ".join(bad)


@fuzz(30)
@given(data=st.data(), kind=st.sampled_from(["text", "binary", "mutated", "mutated",
                                             "empty", "missing", "directory", "deep"]))
def test_garbage_design_config(design_folder, data, kind):
    """A design folder whose config.yaml is garbage, binary, missing, a directory, too
    deep, or the design's resolved config with random mutations."""
    folder, _, _ = design_folder
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy(folder, tmp)
        p = d / "config.yaml"
        if kind == "text":
            p.write_text(data.draw(st.text(max_size=300)), encoding="utf-8",
                         errors="surrogatepass")
        elif kind == "binary":
            p.write_bytes(data.draw(st.binary(max_size=300)))
        elif kind == "empty":
            p.write_text("")
        elif kind == "missing":
            p.unlink()
        elif kind == "directory":
            p.unlink()
            p.mkdir()
        elif kind == "deep":
            p.write_text(_nested(data.draw(NEST_KINDS), data.draw(DEPTHS)))
        else:
            own = config.safe_load((folder / "config.yaml").read_text())
            doc = data.draw(mutated_configs(docs=[own]))
            p.write_text(_dump(doc), encoding="utf-8", errors="surrogatepass")
        src = loads_or_config_error(files.load_source, d)
        if src is not None:
            _loaded_source(src)
        # and beside a controller.npz
        (d / "design.npz").unlink()
        src = loads_or_config_error(files.load_source, d)
        if src is not None:
            _loaded_source(src)


MAT_VALUES = st.one_of(
    st.tuples(st.integers(0, 4), st.integers(0, 4)).map(lambda s: np.zeros(s)),
    st.tuples(st.integers(1, 4), st.integers(1, 4), st.integers(0, 2**32 - 1)).map(
        lambda t: np.random.default_rng(t[2]).standard_normal(t[:2])),
    st.sampled_from([np.nan, np.inf, -1.0, 0.0, 1e-3, 1e308]).map(np.float64),
    st.just(np.array([[np.nan, 1.0], [0.0, np.inf]])),
    st.just(np.ones((2, 2), dtype=complex)),
    st.just(np.ones((2, 2), dtype=bool)),
    st.just(np.ones((2, 2), dtype=np.int8)),
    st.just(np.ones((2, 2, 2))),
    st.sampled_from(["abc", "", "1.0"]).map(np.str_),
    st.just(np.array([np.zeros(2), "x"], dtype=object)),  # a cell array
    st.just({"a": 1.0}),  # a struct
)


@fuzz(30)
@given(data=st.data())
def test_mutated_mat(design_folder, data):
    """A MATLAB .mat controller (A B C D Ts Br) with variables replaced by matrices of
    other sizes and types, NaN/inf, cells, structs, sparse matrices, or missing."""
    import scipy.io
    import scipy.sparse

    folder, _, _ = design_folder
    mats = {k: v for k, v in scipy.io.loadmat(folder / "controller.mat").items()
            if not k.startswith("__")}
    for _ in range(data.draw(st.integers(1, 3))):
        k = data.draw(st.sampled_from(["A", "B", "C", "D", "Ts", "Br", "X"]))
        op = data.draw(st.sampled_from(["replace", "mutate", "delete", "sparse"]))
        if op == "delete":
            mats.pop(k, None)
        elif (op == "sparse" and isinstance(mats.get(k), np.ndarray) and mats[k].ndim == 2
              and mats[k].dtype.kind in "biuf"):
            mats[k] = scipy.sparse.csc_matrix(mats[k].astype(float))
        elif op == "mutate" and isinstance(mats.get(k), np.ndarray):
            mats[k] = _mutate_array(data, mats[k], data.draw(st.sampled_from(
                [m for m in MUTATIONS if m not in ("extra", "swap", "rename", "delete",
                                                   "datetime", "structured", "float16")])))
        else:
            mats[k] = data.draw(MAT_VALUES)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "k.mat"
        try:
            scipy.io.savemat(p, mats, oned_as="column")
        except Exception:
            reject()  # scipy cannot write it: not a loader question
        c = loads_or_config_error(controller_mod.load, p)
        if c is not None:
            assert isinstance(c, controller_mod.Controller)
        src = loads_or_config_error(files.load_source, p)
        if src is not None:
            _loaded_source(src)
