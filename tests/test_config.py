"""Configuration: validation through the CLI, the safe evaluator, shipped configs, defaults.

Every bad input must end in exit status 2 and one line on stderr that names the key (or
the file), with no traceback; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import CONFIGS, plant_states, write_config

from phsdesign.cli import app
from phsdesign.errors import ConfigError
from phsdesign.spec import config
from phsdesign.spec.expr import CONSTANTS, FUNCTIONS, ExpressionError, compile_expression

# An 8x8 matrix that is not symmetric (entry (0, 1) without (1, 0)), for design.lqr.Q at
# n_c = 8 (two elements of the beam), so that the YAML stays short.
_NONSYM = np.eye(8)
_NONSYM[0, 1] = 2.0
NONSYM_Q = yaml.safe_dump(_NONSYM.tolist(), default_flow_style=True).strip()

# (id, command, YAML text, key the message must name, further text it must contain)
BAD_INPUTS = [
    # unknown keys, with the closest valid key suggested
    ("unknown-top", "discretize", "plantt: {model: wave}", "plantt", "did you mean 'plant'"),
    ("unknown-plant", "discretize", "plant: {paramters: {T: 1.0}}", "plant.paramters",
     "did you mean 'parameters'"),
    ("unknown-parameter", "discretize", "plant: {parameters: {E_I: 37.0}}",
     "plant.parameters.E_I", "did you mean 'EI'"),
    ("wave-has-no-I_rho", "discretize", "plant: {model: wave, parameters: {I_rho: 1.0}}",
     "plant.parameters.I_rho", "unknown key"),
    ("unknown-design", "design", "design: {Rc: 3.0}", "design.Rc", "did you mean 'R_c'"),
    ("unknown-lqr", "design", "design: {lqr: {QQ: 1.0}}", "design.lqr.QQ", "did you mean 'Q'"),
    # wrong types
    ("type-n_c", "discretize", "plant: {n_c: eighty}", "plant.n_c", "'eighty'"),
    ("type-n_c-float", "discretize", "plant: {n_c: 80.5}", "plant.n_c", "80.5"),
    ("type-plant", "discretize", "plant: [timoshenko]", "plant", "a mapping"),
    ("type-domain", "discretize", "plant: {domain: 0.3}", "plant.domain", "[a, b]"),
    ("type-domain-entry", "discretize", "plant: {domain: [0, end]}", "plant.domain[1]",
     "'end'"),
    ("type-parameter", "discretize", "plant: {parameters: {T: [1, 2]}}", "plant.parameters.T",
     "list"),
    ("type-parameter-bool", "discretize", "plant: {parameters: {rho: true}}",
     "plant.parameters.rho", "bool"),
    ("type-R_c", "design", "design: {R_c: ten}", "design.R_c", "'ten'"),
    ("type-lqr-N", "design", "design: {lqr: {N: abc}}", "design.lqr.N", "'abc'"),
    ("type-lqr-R-strings", "design", "design: {lqr: {R: [a, b]}}", "design.lqr.R", "numbers"),
    ("type-t_end", "discretize", "simulate: {t_end: long}", "simulate.t_end", "'long'"),
    ("type-extra-initial", "discretize", "simulate: {extra_initial: 5}",
     "simulate.extra_initial", "a list"),
    ("type-name", "discretize", "name: [1]", "name", "a string"),
    ("bad-port", "discretize", "plant: {boundary: {right: [force, thrust]}}",
     "plant.boundary.right", "'thrust'"),
    ("bad-left-end", "discretize", "plant: {boundary: {left: free}}", "plant.boundary.left",
     "'free'"),
    # expressions the safe evaluator refuses, and expressions with no finite value
    ("expr-import", "discretize", "plant: {parameters: {T: \"__import__('os').getcwd()\"}}",
     "plant.parameters.T", "not allowed"),
    ("expr-unknown-name", "discretize", "plant: {parameters: {T: \"3.4e5*x\"}}",
     "plant.parameters.T", "unknown name 'x'"),
    ("expr-overflow", "discretize", "plant: {parameters: {T: \"1e5*10**400\"}}",
     "plant.parameters.T", "finite"),
    ("expr-division-by-zero", "discretize", "plant: {parameters: {EI: \"37/(z - z)\"}}",
     "plant.parameters.EI", "finite"),
    ("expr-arity", "discretize", "plant: {parameters: {EI: \"37*exp(z, z)\"}}",
     "plant.parameters.EI", "takes 1 argument"),
    # empty or reversed domain
    ("empty-domain", "discretize", "plant: {domain: [0.3, 0.3]}", "plant.domain", "empty"),
    ("reversed-domain", "discretize", "plant: {domain: [0.3, 0.0]}", "plant.domain",
     "reversed"),
    ("infinite-domain", "discretize", "plant: {domain: [0.0, .inf]}", "plant.domain[1]",
     "finite"),
    # n_c not a positive multiple of the number of state variables
    ("n_c-not-multiple", "discretize", "plant: {n_c: 81}", "plant.n_c", "multiple of 4"),
    ("n_c-zero", "discretize", "plant: {n_c: 0}", "plant.n_c", "positive multiple"),
    ("n_c-negative", "discretize", "plant: {n_c: -8}", "plant.n_c", "positive multiple"),
    ("n_c-wave-odd", "discretize", "plant: {model: wave, n_c: 59}", "plant.n_c",
     "multiple of 2"),
    ("verify-n_c", "design", "verify: {n_c: 202}", "verify.n_c", "multiple of 4"),
    ("simulate-n_c", "discretize", "simulate: {plant_n_c: 198}", "simulate.plant_n_c",
     "multiple of 4"),
    # matrices of the wrong shape, non-symmetric or indefinite weights (n_c = 8, m = 2)
    ("Q-shape", "design", "plant: {n_c: 8}\ndesign: {lqr: {Q: [[1, 0], [0, 1]]}}",
     "design.lqr.Q", "8x8"),
    ("Q-diagonal-length", "design", "plant: {n_c: 8}\ndesign: {lqr: {Q: [1, 1, 1]}}",
     "design.lqr.Q", "3 entries"),
    ("Q-nonsymmetric", "design", f"plant: {{n_c: 8}}\ndesign: {{lqr: {{Q: {NONSYM_Q}}}}}",
     "design.lqr.Q", "symmetric"),
    ("Q-indefinite", "design", "plant: {n_c: 8}\ndesign: {lqr: {Q: [1, 1, 1, 1, 1, 1, 1, -1]}}",
     "design.lqr.Q", "semidefinite"),
    ("R-shape", "design", "plant: {n_c: 8}\ndesign: {lqr: {R: [1, 1, 1]}}", "design.lqr.R",
     "2x2"),
    ("R-nonsymmetric", "design", "plant: {n_c: 8}\ndesign: {lqr: {R: [[1, 0.5], [0, 1]]}}",
     "design.lqr.R", "symmetric"),
    ("R-indefinite", "design", "plant: {n_c: 8}\ndesign: {lqr: {R: [1, -1]}}", "design.lqr.R",
     "positive definite"),
    ("R-singular", "design", "plant: {n_c: 8}\ndesign: {lqr: {R: 0}}", "design.lqr.R",
     "positive definite"),
    ("N-shape", "design", "plant: {n_c: 8}\ndesign: {lqr: {N: [[1, 2]]}}", "design.lqr.N",
     "shape (1, 2)"),
    ("R_c-negative", "design", "design: {R_c: -1.0}", "design.R_c", "positive"),
    # unknown model name
    ("unknown-model", "discretize", "plant: {model: timoshenk}", "plant.model",
     "did you mean 'timoshenko'"),
    ("model-not-a-string", "discretize", "plant: {model: 5}", "plant.model", "5"),
]


def assert_one_line_error(result, key, *fragments, status=2):
    """Exit status 2, exactly one line on stderr naming ``key``, nothing else, no traceback."""
    assert result.exit_code == status, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert key in lines[0]
    for frag in fragments:
        assert frag in lines[0]
    assert "Traceback" not in result.output
    assert result.stdout == ""


@pytest.mark.smoke
@pytest.mark.parametrize("command, text, key, fragment",
                         [c[1:] for c in BAD_INPUTS], ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_gives_one_line_and_status_2(runner, tmp_path, command, text, key, fragment):
    path = write_config(tmp_path, text + "\n")
    result = runner.invoke(app, [command, str(path), "--out", str(tmp_path / "out")])
    assert_one_line_error(result, key, "expected", fragment)
    assert not (tmp_path / "out").exists()  # nothing written on bad input


@pytest.mark.parametrize("parameter", ["T", "rho", "EI", "I_rho"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_parameter(runner, tmp_path, parameter, value):
    path = write_config(tmp_path, f"plant: {{parameters: {{{parameter}: {value}}}}}\n")
    result = runner.invoke(app, ["discretize", str(path), "--out", str(tmp_path / "out")])
    assert_one_line_error(result, f"plant.parameters.{parameter}", "positive")


@pytest.mark.parametrize("model, parameter, expression, where", [
    # negative only for z > 0.25 on [0, 0.3]
    ("timoshenko", "EI", "37.0116*(1 - 4*z)", "z = 0.3"),
    # negative only for z < 0.1
    ("timoshenko", "rho", "0.0643*(z - 0.1)", "z = 0"),
    # cos(10 z) < 0 for z > pi/20 = 0.157
    ("timoshenko", "I_rho", "2.1485e-6*cos(10*z)", "z = 0.3"),
    # zero only at the right end z = 0.3
    ("timoshenko", "T", "3.4531e5*(0.3 - z)", "z = 0.3"),
    ("wave", "T", "1 - 2*z", "z = 1"),
])
def test_parameter_negative_on_part_of_the_domain(runner, tmp_path, model, parameter,
                                                  expression, where):
    path = write_config(tmp_path, f"plant: {{model: {model}, parameters: "
                                  f"{{{parameter}: '{expression}'}}}}\n")
    result = runner.invoke(app, ["discretize", str(path), "--out", str(tmp_path / "out")])
    assert_one_line_error(result, f"plant.parameters.{parameter}", "positive", where)


def test_yaml_syntax_error(runner, tmp_path):
    path = write_config(tmp_path, "plant: {model: timoshenko\nname: x\n", name="broken.yaml")
    result = runner.invoke(app, ["discretize", str(path)])
    assert_one_line_error(result, "broken.yaml", "valid YAML", "syntax error", "line")


def test_top_level_not_a_mapping(runner, tmp_path):
    path = write_config(tmp_path, "- plant\n- design\n")
    result = runner.invoke(app, ["design", str(path)])
    assert_one_line_error(result, "config.yaml", "mapping")


@pytest.mark.parametrize("command", ["discretize", "design"])
def test_missing_file(runner, tmp_path, command):
    result = runner.invoke(app, [command, str(tmp_path / "nowhere.yaml")])
    assert_one_line_error(result, "nowhere.yaml", "no such file")


def test_directory_instead_of_file(runner, tmp_path):
    result = runner.invoke(app, ["discretize", str(tmp_path)])
    assert_one_line_error(result, str(tmp_path), "a directory")


@pytest.mark.parametrize("args, key", [
    (["--nc", "81"], "n_c"),
    (["--set", "plant.n_c=81"], "plant.n_c"),
    (["--set", "plant.nc=80"], "plant.nc"),
    (["--set", "plant.n_c"], "plant.n_c"),
])
def test_bad_command_line_overrides(runner, tmp_path, args, key):
    path = write_config(tmp_path, "plant: {model: timoshenko}\n")
    result = runner.invoke(app, ["discretize", str(path), "--out", str(tmp_path / "o"), *args])
    assert_one_line_error(result, key)


def test_debug_shows_the_traceback(runner, tmp_path):
    """Without --debug one line and status 2; with --debug the exception propagates.

    Run as a subprocess too, to see what a user sees on the terminal.
    """
    missing = str(tmp_path / "missing.yaml")
    result = runner.invoke(app, ["--debug", "discretize", missing])
    assert isinstance(result.exception, ConfigError)
    assert result.exit_code != 0
    # the flag does not stick: the next run is back to one line
    assert_one_line_error(runner.invoke(app, ["discretize", missing]), "missing.yaml")

    cmd = [sys.executable, "-m", "phsdesign.cli"]
    plain = subprocess.run([*cmd, "discretize", missing], capture_output=True, text=True,
                           timeout=60, check=False)
    assert plain.returncode == 2
    assert "Traceback" not in plain.stderr + plain.stdout
    assert plain.stderr.strip().count("\n") == 0 and "missing.yaml" in plain.stderr
    debug = subprocess.run([*cmd, "--debug", "discretize", missing], capture_output=True,
                           text=True, timeout=60, check=False)
    assert debug.returncode != 0
    assert "Traceback" in debug.stderr
    assert "ConfigError" in debug.stderr


# ---------------------------------------------------------------------- safe evaluator
@pytest.mark.parametrize("text", [
    "z.__class__",                       # attribute access
    "np.sin(z)",
    "__import__('os')",                  # import
    "__import__('os').system('true')",
    "lambda: 1",                         # lambdas
    "(lambda z: z)(z)",
    "x",                                 # unknown names
    "zeta + 1",
    "open('f')",                         # unknown functions
    "eval('1')",
    "getattr(z, 'real')",
    "foo(z)",
    "z[0]",                              # subscripts, containers, comparisons, strings
    "[z, z]",
    "z if z > 0 else 1",
    "z > 1",
    "'abc'",
    "True",
    "z % 2",                             # operators outside + - * / **
    "z // 2",
    "z @ z",
    "sin(x=z)",                          # keyword arguments
    "sin(z, z)",                         # a ufunc's second positional argument is `out`
    "minimum(z)",
    "",                                  # syntax errors
    "3 +",
    "1" * 400,                           # an integer too large for a float
])
def test_evaluator_rejects(text):
    with pytest.raises(ExpressionError):
        compile_expression(text)


def test_evaluator_never_runs_code(tmp_path):
    marker = tmp_path / "pwned"
    with pytest.raises(ExpressionError):
        compile_expression(f"__import__('pathlib').Path({str(marker)!r}).touch()")
    assert not marker.exists()


def test_evaluator_accepts_the_whitelist():
    z = np.linspace(0.1, 0.9, 7)  # inside the domain of log, arcsin, arccos
    for name, fn in FUNCTIONS.items():
        if name in ("minimum", "maximum"):
            np.testing.assert_array_equal(compile_expression(f"{name}(z, 0.5)")(z), fn(z, 0.5))
        else:
            np.testing.assert_allclose(compile_expression(f"{name}(z)")(z), fn(z), rtol=1e-15)
    assert set(CONSTANTS) == {"pi", "e"}
    np.testing.assert_allclose(compile_expression("pi*e")(z), np.pi * np.e, rtol=1e-15)
    cases = {
        "3.4531e5*(1 + 0.2*z)": 3.4531e5 * (1 + 0.2 * z),
        "-z**2 + +z - 1/2": -(z**2) + z - 0.5,
        "2**-1 * z": 0.5 * z,
        "sqrt(abs(sin(pi*z)))/(1 + exp(-z))": np.sqrt(np.abs(np.sin(np.pi * z))) / (1 + np.exp(-z)),
        "maximum(1 - z, 0.25)": np.maximum(1 - z, 0.25),
        "7": np.full_like(z, 7.0),
    }
    for text, expected in cases.items():
        np.testing.assert_allclose(compile_expression(text)(z), expected, rtol=1e-14)
    out = compile_expression("2*z")(z.copy())
    assert out.shape == z.shape
    # a scalar argument gives a 0-d result of the same shape
    assert compile_expression("7")(0.3).shape == ()


def test_evaluator_does_not_modify_its_argument():
    z = np.linspace(0.0, 1.0, 5)
    before = z.copy()
    compile_expression("sin(z)*cos(z) + exp(z)")(z)
    np.testing.assert_array_equal(z, before)


# ------------------------------------------------------------------ shipped configs
@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_shipped_config_loads(path):
    """Every configs/*.yaml resolves, builds its plant at plant.n_c, and the resolved config
    (as written next to results) resolves again to itself."""
    cfg = config.load_config(path)
    assert set(cfg) == {"name", "plant", "design", "verify", "simulate"}
    P = config.build_plant(cfg)
    assert P.n == plant_states(path, cfg)
    again = config.resolve(config.safe_load(config.dump_yaml(cfg)))
    assert again == cfg
    assert config.config_hash(again) == config.config_hash(cfg)


def test_shipped_configs_exist():
    assert {p.name for p in CONFIGS} >= {"beam.yaml", "beam_design2.yaml", "wave.yaml"}


def test_paper_settings_of_the_beam_config():
    """configs/beam.yaml is the paper's design 1 (Section 4.2)."""
    cfg = config.load_config(CONFIGS[[p.name for p in CONFIGS].index("beam.yaml")])
    p = cfg["plant"]
    assert p["model"] == "timoshenko" and p["domain"] == [0.0, 0.3] and p["n_c"] == 80
    assert p["parameters"] == {"T": 3.4531e5, "rho": 0.0643, "EI": 37.0116, "I_rho": 2.1485e-6}
    assert p["boundary"] == {"left": "clamped", "right": ["force", "torque"]}
    assert cfg["design"]["lqr"]["Q"] == 0.8 and cfg["design"]["lqr"]["R"] == 10.0
    assert cfg["design"]["R_c"] == 10.0


# ------------------------------------------------------------------ defaults, overrides
def test_defaults_are_filled_in():
    cfg = config.resolve({"plant": {"model": "wave"}})
    assert cfg["plant"]["n_c"] == 60 and cfg["plant"]["domain"] == [0.0, 1.0]
    assert cfg["plant"]["parameters"] == {"T": 1.0, "rho": 1.0}
    assert cfg["plant"]["boundary"] == {"left": "fixed", "right": ["force"]}
    assert cfg["design"]["lqr"] == config.DEFAULTS["design"]["lqr"]
    beam = config.resolve({})
    assert beam["plant"]["model"] == "timoshenko"
    assert beam["plant"] == {**config.MODEL_DEFAULTS["timoshenko"], "model": "timoshenko"}
    # a partial parameter set keeps the other defaults
    part = config.resolve({"plant": {"parameters": {"EI": 40.0}}})
    assert part["plant"]["parameters"]["EI"] == 40.0
    assert part["plant"]["parameters"]["T"] == 3.4531e5


def test_default_reference_follows_the_actuated_port():
    """The packaged default step is on port 'force'; a plant without that port gets it on
    its own first port instead of failing validation of a key the user never wrote."""
    cfg = config.resolve({"plant": {"boundary": {"right": ["torque"]}}})
    assert [r["port"] for r in cfg["simulate"]["reference"]] == ["torque"]
    general = config.resolve({"plant": {
        "model": "general", "variables": ["q", "p"], "kinds": ["strain", "momentum"],
        "P1": [[0, 1], [1, 0]], "P0": [[0, 0], [0, 0]], "G0": [[0, 0], [0, 0]],
        "L": [1.0, 1.0], "boundary": {"left": "fixed", "right": ["q"]}, "n_c": 10}})
    assert general["simulate"]["reference"][0]["port"] == "q"
    with pytest.raises(ConfigError, match=r"simulate\.reference\[0\]\.port"):
        config.resolve({"plant": {"boundary": {"right": ["torque"]}},
                        "simulate": {"reference": [{"time": 0.1, "port": "force", "value": 1}]}})


def test_yaml_floats_without_dot_or_exponent_sign(tmp_path):
    """``dt: 1e-5`` and ``T: 3.4531e5`` are numbers (YAML 1.2), not strings as in YAML 1.1."""
    path = write_config(tmp_path, "plant: {parameters: {T: 3.4531e5}}\n"
                                  "design: {R_c: 1e1}\nsimulate: {dt: 1e-5}\n")
    cfg = config.load_config(path)
    assert cfg["plant"]["parameters"]["T"] == 3.4531e5
    assert cfg["design"]["R_c"] == 10.0 and cfg["simulate"]["dt"] == 1e-5
    # quoted, it stays a string (here: an expression of z, still valid)
    assert config.safe_load("a: '1e5'") == {"a": "1e5"}


def test_overrides(tmp_path):
    path = write_config(tmp_path, "plant: {model: timoshenko}\n")
    cfg = config.load_config(path, ["plant.n_c=160", "design.lqr.Q=2.5"])
    assert cfg["plant"]["n_c"] == 160 and cfg["design"]["lqr"]["Q"] == 2.5
    assert cfg["name"] == "config"  # default name: the file's stem
    cfg = config.load_config(path, [(["plant", "parameters", "EI"], "37*(1 + z)")])
    assert cfg["plant"]["parameters"]["EI"] == "37*(1 + z)"
    with pytest.raises(ConfigError, match=r"plant.n_c"):
        config.load_config(path, ["plant.n_c"])


def test_build_plant_rejects_bad_n_c():
    cfg = config.resolve({})
    for bad in (0, 81, -4, 8.5, True):
        with pytest.raises(ConfigError, match="n_c"):
            config.build_plant(cfg, bad)


@pytest.mark.parametrize("value, n, expected", [
    (0.8, 3, 0.8 * np.eye(3)),
    ([1, 2, 3], 3, np.diag([1.0, 2.0, 3.0])),
    ([[2, 1], [1, 2]], 2, np.array([[2.0, 1.0], [1.0, 2.0]])),
    (0, 2, np.zeros((2, 2))),  # semidefinite is enough for a state weight
])
def test_weight_matrix_forms(value, n, expected):
    np.testing.assert_array_equal(config.weight_matrix(value, n, "k"), expected)


@pytest.mark.parametrize("value, definite, fragment", [
    ([[1, 2], [0, 1]], False, "symmetric"),
    ([[1, 2], [2, 1]], False, "semidefinite"),   # eigenvalues 3 and -1
    (0, True, "positive definite"),
    ([1, float("nan")], False, "finite"),
    ([[[1]]], False, "shape"),
    ("1", False, "a number"),
    (None, False, "null"),
])
def test_weight_matrix_rejects(value, definite, fragment):
    with pytest.raises(ConfigError) as exc:
        config.weight_matrix(value, 2, "design.lqr.Q", definite=definite)
    assert str(exc.value).startswith("design.lqr.Q: ")
    assert fragment in str(exc.value)


@pytest.mark.smoke
@pytest.mark.parametrize("text", ["z\x00", "\x00", "1 + z\x00 * 2"])
def test_expression_with_a_nul_byte_is_bad_input_on_every_python(text):
    """ast.parse raises ValueError for a NUL byte on Python 3.11.2 (Debian's python3)
    and SyntaxError from 3.11.7 on; either way it is an ExpressionError, and as a config
    value a one-line ConfigError naming the key (issue 21, the suite on every Python)."""
    from phsdesign.spec.expr import ExpressionError, compile_expression

    with pytest.raises(ExpressionError, match="NUL"):
        compile_expression(text)
    from conftest import ROOT

    cfg = yaml.safe_load((ROOT / "configs" / "beam.yaml").read_text())
    cfg["plant"]["parameters"]["EI"] = text
    with pytest.raises(ConfigError, match=r"plant\.parameters\.EI"):
        config.resolve(cfg)
