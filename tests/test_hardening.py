"""Issue 14 regression tests: every example of the hostile-input report, and what the
same classes turned up when every place where input enters was read.

Each bad input must give exit status 2 (3 for a failed mathematical assumption) and
one error line that names the key or the file; exit status 4 means a bug and no input
may reach it. The references are the issue's own examples, the YAML 1.2 specification
(integers, booleans) and the file contracts.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, one_line, write_config

from phsdesign import files, folders
from phsdesign.cli import app
from phsdesign.errors import ConfigError
from phsdesign.spec.config import load_config, safe_load
from phsdesign.spec.expr import compile_expression

BEAM = ROOT / "configs" / "beam.yaml"


def design_cli(runner, cfg, out, *extra):
    return runner.invoke(app, ["design", str(cfg), "--out", str(out), "--no-plot", *extra])


# ---------------------------------------------------------------- 1. never exit 4
def test_deeply_nested_yaml(runner, tmp_path):
    deep = "a:\n" + "".join(" " * i + "b:\n" for i in range(1, 400))
    cfg = write_config(tmp_path, deep)
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, str(cfg), "nest")
    flow = write_config(tmp_path, "plant: " + "[" * 5000 + "]" * 5000, "flow.yaml")
    one_line(design_cli(runner, flow, tmp_path / "o"), 2, "flow.yaml")


def test_the_depth_limit_stops_the_parser_at_its_level():
    """A document nested past the limit is refused at the limit's level, before the
    parser reads the rest: a list 2000 levels deep that is never closed (a syntax error
    at its end) is refused for its depth, not for its syntax. The limit's own levels:
    32 nested lists hold a scalar at level 33 (the root is level 1)."""
    import yaml

    from phsdesign.spec.yamlio import MAX_CONFIG_DEPTH

    with pytest.raises(yaml.YAMLError, match=f"nesting deeper than {MAX_CONFIG_DEPTH}"):
        safe_load("[" * 2000 + "1" + "]" * 10)
    d = MAX_CONFIG_DEPTH - 1
    v = safe_load("[" * d + "1" + "]" * d)   # 31 lists and the scalar at level 32
    for _ in range(d):
        (v,) = v
    assert v == 1
    for text in ("[" * (d + 1) + "1" + "]" * (d + 1), "a: " + "[" * d + "1" + "]" * d):
        with pytest.raises(yaml.YAMLError, match="nesting deeper"):
            safe_load(text)
    with pytest.raises(yaml.YAMLError) as exc:  # a syntax error within the limit
        safe_load("[" * 5 + "1" + "]" * 4)
    assert "nesting" not in str(exc.value)


@pytest.mark.parametrize("expr", ["-" * 990 + "1", " + ".join(["z"] * 100_000),
                                  "z" + "**z" * 80, "(" * 300 + "z" + ")" * 300])
def test_huge_expressions_name_the_key(runner, tmp_path, expr):
    cfg = write_config(tmp_path, f'plant:\n  parameters:\n    T: "{expr}"\n')
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "plant.parameters.T")


def test_expression_limits_direct():
    with pytest.raises(ValueError, match="characters"):
        compile_expression("z+" * 600 + "z")
    with pytest.raises(ValueError, match="nesting"):
        compile_expression("-" * 990 + "1")
    f = compile_expression("(((((z)))))*2")  # parentheses are not nodes: allowed
    assert f(np.array([1.5]))[0] == 3.0


@pytest.mark.parametrize("dom, frag", [("[0, 1e-300]", "length"), ("[0, 1e300]", "length"),
                                       ("[1e12, 1.0000000000001e12]", "length")])
def test_degenerate_domains(runner, tmp_path, dom, frag):
    cfg = write_config(tmp_path, f"plant:\n  domain: {dom}\n")
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "plant.domain", frag)


def test_extreme_parameter_values(runner, tmp_path):
    cfg = write_config(tmp_path, "plant:\n  parameters: {T: 1e300, rho: 1e-300}\n")
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "plant.parameters")


def test_nan_in_design_K(runner, tmp_path):
    np.save(tmp_path / "K.npy", np.full((2, 80), np.nan))
    cfg = write_config(tmp_path, "design:\n  K: K.npy\n")
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "design.K", "finite")
    np.save(tmp_path / "K.npy", np.array(["a"] * 160).reshape(2, 80))
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "design.K", "numeric")
    (tmp_path / "K.npy").write_bytes(b"\x93NUMPY garbage")
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "design.K")


@pytest.fixture
def written(tmp_path, beam1):
    folder = tmp_path / "d"
    files.write_design(beam1, folder, plot=False, update_latest=False)
    return folder


def _tamper(folder, fn):
    z = dict(np.load(folder / "design.npz"))
    fn(z)
    np.savez(folder / "design.npz", **z)


@pytest.mark.parametrize("what, fn, frag", [
    ("Qc negative definite", lambda z: z.__setitem__("Qc", -z["Qc"]), "Qc"),
    ("Qc strings", lambda z: z.__setitem__("Qc", np.full(z["Qc"].shape, "a")), "Qc"),
    ("NaN in Jc", lambda z: z["Jc"].__setitem__((0, 1), np.nan), "Jc"),
    ("NaN in Bc", lambda z: z["Bc"].__setitem__((0, 0), np.nan), "Bc"),
    ("Jc not skew", lambda z: z["Jc"].__setitem__((0, 1), z["Jc"][0, 1] + 1.0), "J"),
    ("Rc tampered", lambda z: z.__setitem__("Rc", 1.5 * z["Rc"]), "R"),
    ("Qc tampered", lambda z: z.__setitem__("Qc", 2.0 * z["Qc"]), ""),
    ("object array", lambda z: z.__setitem__("alpha", np.array([None], dtype=object)), ""),
])
def test_tampered_design_files_exit_2(runner, written, what, fn, frag):
    """A loaded design passes the checks that ``design`` applies before it writes one:
    finite entries, Ac = (Jc - Rc) Qc, Jc skew, Rc and Qc positive definite, R_c =
    alpha I. verify and simulate exit 2 naming the check."""
    _tamper(written, fn)
    for cmd in (["verify", str(written), "--no-plot"],
                ["simulate", str(written), "--no-plot", "--t-end", "0.001"]):
        one_line(runner.invoke(app, cmd), 2, "design.npz", frag)


@pytest.mark.parametrize("content", [b"\x00\x01\xff\xfe", b"", b"a\nb\n", b"x" * 5000])
def test_latest_pointer_junk(runner, tmp_path, monkeypatch, content):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / ".latest_design").write_bytes(content)
    one_line(runner.invoke(app, ["verify"]), 2, ".latest_design")


def test_latest_pointer_directory(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results" / ".latest_design").mkdir(parents=True)
    one_line(runner.invoke(app, ["verify"]), 2, ".latest_design")
    one_line(runner.invoke(app, ["simulate"]), 2, ".latest_design")


@pytest.mark.parametrize("jobs", ["-1", "0", "100000"])
def test_sweep_jobs(runner, tmp_path, jobs):
    r = runner.invoke(app, ["sweep", str(BEAM), "--grid", "design.R_c=1,2", "--jobs", jobs,
                            "--out", str(tmp_path / "s")])
    one_line(r, 2, "--jobs")


# ---------------------------------------------------------------- output location
def test_output_is_a_file_before_the_work(runner, tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep me")
    one_line(design_cli(runner, BEAM, f), 2, "--out", "file")
    one_line(design_cli(runner, BEAM, f / "sub"), 2, "--out", "file")
    assert f.read_text() == "keep me"


def test_unwritable_output_before_the_work(runner, tmp_path):
    # /proc refuses new entries even to root, so the probe fails for every user
    r = design_cli(runner, BEAM, "/proc/phsdesign-test/out")
    one_line(r, 2, "--out")
    r = runner.invoke(app, ["discretize", str(BEAM), "--out", "/proc/phsdesign-test"])
    one_line(r, 2, "--out")


def test_design_refuses_a_foreign_folder(runner, tmp_path):
    """A re-design replaces the whole folder, so a folder with files that are not a
    phsdesign result is refused, not emptied."""
    own = tmp_path / "mine"
    own.mkdir()
    (own / "thesis.tex").write_text("precious")
    one_line(design_cli(runner, BEAM, own), 2, "--out", "thesis.tex")
    assert (own / "thesis.tex").read_text() == "precious"


# ---------------------------------------------------------------- 2. silent acceptance
def test_duplicate_keys_name_both_lines(runner, tmp_path):
    cfg = write_config(tmp_path, "plant:\n  n_c: 80\n  model: timoshenko\n  n_c: 40\n")
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "duplicate key 'n_c'",
             "lines 2 and 4")
    with pytest.raises(Exception, match="duplicate"):
        safe_load("a: 1\nb: {c: 1, c: 2}\n")


def test_merge_keys_are_not_duplicates():
    data = safe_load("base: &b {x: 1, y: 2}\nother:\n  <<: *b\n  y: 3\n")
    assert data["other"] == {"x": 1, "y": 3}


@pytest.mark.smoke
@pytest.mark.parametrize("text, value", [
    ("0120", 120), ("1:20", "1:20"), ("0o17", 15), ("0x1F", 31), ("-7", -7),
    ("1e-5", 1e-5), ("3.", 3.0), (".5", 0.5), ("-1.5E3", -1500.0), ("yes", "yes"),
    ("on", "on"), ("True", True), ("false", False), ("1_000", "1_000"), ("~", None),
])
def test_yaml_12_core_schema(text, value):
    """YAML 1.2 core schema (spec section 10.3.2): no sexagesimal, no 0-prefixed octal,
    only true/false as booleans."""
    got = safe_load(f"a: {text}")["a"]
    assert got == value and type(got) is type(value)


def test_octal_looking_n_c_is_decimal(tmp_path):
    cfg = write_config(tmp_path, "plant:\n  n_c: 0120\n")
    assert load_config(cfg)["plant"]["n_c"] == 120
    cfg = write_config(tmp_path, "plant:\n  n_c: 1:20\n")
    with pytest.raises(ConfigError, match=r"plant\.n_c"):
        load_config(cfg)


def test_empty_verify_list(runner, tmp_path):
    cfg = write_config(tmp_path, "verify:\n  n_c: []\n")
    one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "verify.n_c")


def test_general_model_rejects_parameters(tmp_path):
    text = (ROOT / "configs" / "general_string.yaml").read_text()
    data = safe_load(text)
    data["plant"]["parameters"] = {"T": 1.0}
    import yaml

    cfg = write_config(tmp_path, yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"plant\.parameters"):
        load_config(cfg)
    load_config(ROOT / "configs" / "general_string.yaml")  # the shipped one still loads


@pytest.mark.parametrize("body, key", [
    ("design:\n  K: K.npy\n  lqr: {R: 'x'}\n", "design.lqr.R"),
    ("design:\n  K: K.npy\n  lqr: {R: -1}\n", "design.lqr.R"),
    ("design:\n  K: K.npy\n  lqr: {R: .nan}\n", "design.lqr.R"),
    ("design:\n  K: K.npy\n  lqr: {N: [[1, 2]]}\n", "design.lqr.N"),
])
def test_lqr_weights_checked_with_K(tmp_path, body, key):
    np.save(tmp_path / "K.npy", np.zeros((2, 80)))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(write_config(tmp_path, body))


def test_float_n_c_names_the_type(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_config(write_config(tmp_path, "plant:\n  n_c: 1e2\n"))
    msg = str(e.value)
    assert "integer" in msg and "float" in msg and "multiple of 4, found" not in msg


def test_no_warnings_on_stderr():
    """A run whose numerics overflow (RuntimeWarning inside numpy) still prints one line:
    a subprocess, so that the interpreter's own warning machinery is what a user sees."""
    cfg = ROOT / "configs" / "beam.yaml"
    r = subprocess.run([sys.executable, "-m", "phsdesign", "design", str(cfg), "--set",
                        "plant.parameters.T=10**400", "--out", "/tmp/phs-never"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Warning" not in r.stderr, r.stderr


# ---------------------------------------------------------------- 5. resource limits
def test_huge_n_c_is_refused_with_an_estimate(runner, tmp_path):
    for n in (100_000, 20_000):
        cfg = write_config(tmp_path, f"plant:\n  n_c: {n}\n")
        line = one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "plant.n_c", "GiB",
                        "--force")
        assert "estimated" in line
    assert not (tmp_path / "o").exists()


def test_verify_sweep_size_cap(runner, written):
    r = runner.invoke(app, ["verify", str(written), "--sweep", "4:1000000000:4"])
    one_line(r, 2, "--sweep", "1000")


def test_verify_huge_nc_is_refused(runner, written):
    r = runner.invoke(app, ["verify", str(written), "--nc", "4000000"])
    one_line(r, 2, "--nc", "GiB")


def test_time_limit_from_the_environment(runner, written, monkeypatch):
    """PHSDESIGN_MAX_SECONDS lowers the time limit; --force lifts it."""
    monkeypatch.setenv("PHSDESIGN_MAX_SECONDS", "1e-6")
    one_line(runner.invoke(app, ["verify", str(written), "--no-plot"]), 2, "--nc")
    r = runner.invoke(app, ["verify", str(written), "--no-plot", "--force"])
    assert r.exit_code == 0, r.stderr


def test_alias_bomb(runner, tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    cfg = write_config(tmp_path, "\n".join(lines) + "\n")
    assert cfg.stat().st_size < 1000
    line = one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "values")
    assert len(line) < 400


def test_dev_zero_and_large_files(runner, tmp_path):
    one_line(design_cli(runner, "/dev/zero", tmp_path / "o"), 2, "/dev/zero")
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * (2 << 20) + "\n")
    one_line(design_cli(runner, big, tmp_path / "o"), 2, "big.yaml", "KiB")


def test_long_error_lines_are_cut(runner, tmp_path):
    cfg = write_config(tmp_path, "plant:\n  model: " + "m" * 100_000 + "\n")
    line = one_line(design_cli(runner, cfg, tmp_path / "o"), 2, "plant.model")
    assert len(line) < 1000


# ---------------------------------------------------------------- 6. names
@pytest.mark.parametrize("name", ["../../x", "/tmp/x", "a/b", "..", ".hidden", "x" * 65,
                                  "a\\b", "tab\tname"])
def test_name_is_a_name(runner, tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    cfg = write_config(tmp_path, f"name: {json.dumps(name)}\n")
    one_line(runner.invoke(app, ["design", str(cfg), "--no-plot"]), 2, "name")
    assert not (tmp_path / "results").exists() or not any(
        p.name == "design.npz" for p in tmp_path.rglob("*"))


# ---------------------------------------------------------------- 7. scriptable CLI
def test_json_on_every_command(runner, tmp_path, written):
    """--json prints one JSON document on stdout: the command, its exit status, the
    files written and the JSON summaries among them."""
    out = tmp_path / "j"
    cases = [
        ["discretize", str(BEAM), "--out", str(tmp_path / "p")],
        ["design", str(BEAM), "--out", str(out), "--no-plot"],
        ["verify", str(written), "--no-plot"],
        ["simulate", str(written), "--no-plot", "--t-end", "0.002", "--nc", "80"],
        ["reduce", str(written), "--order", "8", "--nc", "80", "--no-plot", "--out",
         str(tmp_path / "r")],
        ["digital", str(written), "--dt", "1e-5", "--nc", "80", "--no-plot"],
    ]
    for cmd in cases:
        r = runner.invoke(app, [*cmd, "--json"])
        doc = json.loads(r.stdout)
        assert doc["command"] == cmd[0] and doc["exit_status"] == r.exit_code
        assert r.exit_code in (0, 1)
        assert all(isinstance(p, str) for p in doc["files"])
        if cmd[0] != "discretize":
            assert doc["summaries"], cmd
    doc = json.loads(runner.invoke(app, ["design", str(BEAM), "--out", str(out), "--json",
                                         "--no-plot"]).stdout)
    assert doc["summaries"]["design"]["n_c"] == 80
    assert str(out / "design.npz") in doc["files"]  # the published path, not the staging one


@pytest.mark.smoke
def test_json_error(runner, tmp_path):
    cfg = write_config(tmp_path, "plant:\n  n_c: 81\n")
    r = runner.invoke(app, ["design", str(cfg), "--out", str(tmp_path / "o"), "--json"])
    assert r.exit_code == 2
    doc = json.loads(r.stdout)
    assert doc["exit_status"] == 2 and "plant.n_c" in doc["error"]


def test_quiet_prints_only_errors(runner, tmp_path, written):
    r = runner.invoke(app, ["verify", str(written), "--no-plot", "--quiet"])
    assert r.exit_code == 0 and r.stdout == "" and r.stderr == ""
    cfg = write_config(tmp_path, "plant:\n  n_c: 81\n")
    one_line(runner.invoke(app, ["design", str(cfg), "--quiet"]), 2, "plant.n_c")


def test_every_command_has_json_and_quiet(runner):
    for cmd in ("discretize", "design", "verify", "simulate", "reduce", "digital", "exact",
                "robust", "sweep", "paper"):
        r = runner.invoke(app, [cmd, "--help"])
        assert "--json" in r.stdout and "--quiet" in r.stdout, cmd


def test_a_failing_certificate_has_its_own_verdict(beam1, monkeypatch):
    """A port-Hamiltonian controller whose certificate fails is not reported as having
    none ('stable (eigenvalues; no certificate)' was printed before)."""
    from phsdesign.analysis import verify as V

    real = V.certificate

    def failing(plant, ctrl):
        c = dict(real(plant, ctrl))
        c["holds"] = False
        return c

    monkeypatch.setattr(V, "certificate", failing)
    r = V.verify(beam1, 120, with_passivity=False)
    assert r.verdict == V.VERDICT_EIG_CERT_FAILS and r.exit_status == 0
    assert r.verdict in V.VERDICTS


@pytest.mark.parametrize("band", ["nan", "-5", "inf"])
def test_verify_band_checked_in_dense_mode_too(runner, written, band):
    r = runner.invoke(app, ["verify", str(written), "--band", band, "--no-plot"])
    one_line(r, 2, "--band")


def test_exact_band_beyond_the_limits(runner, written):
    """A band of 1e30 rad/s asks for ~1e24 certified roots: refused with the estimate,
    in exact and in verify --exact."""
    one_line(runner.invoke(app, ["exact", str(written), "--band", "1e30", "--no-plot"]), 2,
             "--band", "estimated")
    r = runner.invoke(app, ["verify", str(written), "--exact", "--exact-band", "1e30",
                            "--no-plot"])
    one_line(r, 2, "--exact-band", "estimated")


@pytest.mark.parametrize("weights", ["design.lqr.Q=1e300", "design.lqr.R=1e-300"])
def test_lqr_solver_failure_is_exit_3_on_one_line(runner, tmp_path, weights):
    """slycot's SlycotArithmeticError (a multi-line message) reached exit 4."""
    r = runner.invoke(app, ["design", str(BEAM), "--set", weights, "--out",
                            str(tmp_path / "o"), "--no-plot"])
    one_line(r, 3, "LQR")


@pytest.mark.parametrize("override", ["=5", "a..b=1", "plant.=3"])
def test_override_with_empty_key_parts(runner, tmp_path, override):
    r = runner.invoke(app, ["design", str(BEAM), "--set", override, "--out",
                            str(tmp_path / "o")])
    one_line(r, 2, "override")


def test_json_on_the_batch_and_exact_commands(runner, tmp_path, written):
    cases = [
        ["robust", str(written), "--samples", "2", "--nc", "80", "--jobs", "1", "--no-plot",
         "--out", str(tmp_path / "rb")],
        ["sweep", str(BEAM), "--grid", "design.R_c=10", "--jobs", "1", "--out",
         str(tmp_path / "sw")],
        ["exact", str(ROOT / "configs" / "wave.yaml"), "--no-plot", "--out",
         str(tmp_path / "ex")],
    ]
    for cmd in cases:
        r = runner.invoke(app, [*cmd, "--json"])
        doc = json.loads(r.stdout)
        assert doc["command"] == cmd[0] and doc["exit_status"] == r.exit_code == 0, r.stderr
        assert doc["summaries"], cmd


def test_progress_bar_only_on_a_terminal(monkeypatch):
    """rich's bar is drawn on a terminal, and nothing at all on a pipe or with --quiet."""
    import io

    from phsdesign.cli import _common

    class Tty(io.StringIO):
        def isatty(self):
            return True

    for tty, quiet, drawn in ((True, False, True), (False, False, False), (True, True, False)):
        buf = Tty() if tty else io.StringIO()
        monkeypatch.setattr(sys, "stderr", buf)
        _common.ui.quiet = quiet
        with _common.progress("simulate x") as tick:
            for k in range(5):
                tick(k / 4)
        assert ("simulate x" in buf.getvalue()) == drawn, (tty, quiet, buf.getvalue())
    _common.ui.quiet = False


# ---------------------------------------------------------------- found by the fuzz suite
@pytest.mark.parametrize("doc", [
    {"design": {"riccati": {"rtol": 2 ** 64}}},
    {"plant": {"parameters": {"T": 10 ** 400}}},
    {"design": {"lqr": {"Q": 10 ** 400}}},
    {"design": {"lqr": {"R": [10 ** 400, 1]}}},
    {"plant": {"damping": {"kelvin_voigt": {"shear": 1e300}}}},
    {"plant": {"damping": {"viscous": {"momentum": 10 ** 400}}}},
])
def test_big_integers_and_huge_values(doc):
    from phsdesign.spec.config import resolve

    with pytest.raises(ConfigError):
        resolve(doc)


def test_deep_dotted_override():
    from phsdesign.spec.config import apply_overrides

    cfg = load_config(BEAM)
    for key in ("plant.damping" + ".x" * 500, "name" + ".x" * 1000):
        with pytest.raises(ConfigError, match="parts"):
            apply_overrides(cfg, [f"{key}=1"])


@pytest.mark.parametrize("name", ["1E0", "0E0", "1e-5", "0o17", "0120", "yes", "3.", "true"])
def test_names_that_look_like_numbers_round_trip(tmp_path, name):
    """config.yaml is read back under YAML 1.2: the writer must quote what either YAML
    1.1 or 1.2 would take for a number (a design named 1e-5 could not be loaded again)."""
    from phsdesign.spec.config import dump_yaml, read_yaml, resolve

    cfg = resolve({"name": name})
    p = tmp_path / "c.yaml"
    p.write_text(dump_yaml(cfg))
    assert resolve(read_yaml(p), check_files=False) == cfg


@pytest.mark.parametrize("key, value", [("Rc", 1e308), ("Rc", -1e308), ("Qc", -1e308)])
def test_huge_entries_in_a_design_file(runner, written, key, value):
    """LAPACK's eigensolvers did not converge on these (LinAlgError, exit 4)."""
    _tamper(written, lambda z: z[key].__setitem__((-1, -1), value))
    one_line(runner.invoke(app, ["verify", str(written), "--no-plot"]), 2, key)


def test_corrupt_mat_file_does_not_crash(runner, tmp_path):
    """scipy's MAT reader dies with SIGSEGV on this one-byte corruption; the reader runs
    in a forked child, so phsdesign exits 2."""
    import scipy.io

    p = tmp_path / "k.mat"
    scipy.io.savemat(p, {"A": np.ones((1, 1)), "B": np.ones((1, 1)), "C": np.ones((1, 1)),
                         "D": np.zeros((1, 1))})
    data = bytearray(p.read_bytes())
    data[176] = 0xFF
    p.write_bytes(bytes(data))
    r = subprocess.run([sys.executable, "-m", "phsdesign", "verify", str(p), "--config",
                        str(ROOT / "configs" / "wave.yaml")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.count("\n") == 1 and "k.mat" in r.stderr


def test_an_import_broken_by_ctrl_c_is_an_interrupt():
    """An extension module interrupted while it initializes raises ImportError
    ('initialization failed'), not KeyboardInterrupt (seen once in the design signal
    tests, as exit 4). After a SIGINT, any exception means exit 130."""
    import typer

    from phsdesign.cli import _common

    def body():
        _common.ui.interrupted = True  # what _on_sigint records
        raise ImportError("initialization failed")

    _common.ui.start("design", False, True)
    with pytest.raises(typer.Exit) as e:
        _common._run(lambda: body(), (), {})
    assert e.value.exit_code == 130
    assert _common._run(lambda: None, (), {}) == 0  # the flag is reset per command


# ---------------------------------------------------------------- found by the review
def test_design_keeps_a_user_folder_that_discretize_wrote_into(runner, tmp_path):
    """discretize's plant.npz made any folder look like phsdesign's own, and the
    design that followed deleted the user's files with the old folder. Now a result
    set is published by replacing the folder, so discretize refuses a folder holding
    other files, as design does."""
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "thesis.tex").write_text("precious")
    wave = ROOT / "configs" / "wave.yaml"
    one_line(runner.invoke(app, ["discretize", str(wave), "--out", str(proj)]), 2,
             "thesis.tex")
    one_line(design_cli(runner, wave, proj), 2, "thesis.tex")
    assert sorted(p.name for p in proj.iterdir()) == ["thesis.tex"]
    assert (proj / "thesis.tex").read_text() == "precious"


def test_design_into_the_working_folder_is_refused(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line(design_cli(runner, ROOT / "configs" / "wave.yaml", "."), 2, "--out",
             "working folder")


def test_design_through_a_symlink_replaces_the_target(runner, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    r = design_cli(runner, ROOT / "configs" / "wave.yaml", tmp_path / "link")
    assert r.exit_code == 0, r.stderr
    assert (tmp_path / "link").is_symlink() and (real / "design.npz").exists()
    assert not list(tmp_path.glob(".*staging*"))


@pytest.mark.parametrize("text", [
    "plant: {n_c: " + "1" * 5000 + "}", "plant: {n_c: !!int foo}", "name: !!timestamp foo",
    "design: {riccati: {refine: !!bool yes}}"])
def test_values_the_yaml_constructors_cannot_build(tmp_path, text):
    with pytest.raises(ConfigError):
        load_config(write_config(tmp_path, text + "\n"))


def test_loaded_folders_hold_a_bounded_number_of_handles(tmp_path, beam1):
    for i in range(files.MAX_HELD + 8):
        files.write_design(beam1, tmp_path / f"d{i}", plot=False, update_latest=False)
    held = [k for k, v in files._LOADED.items() if v[0] is not None]
    assert len(held) <= files.MAX_HELD


# ======================================================= issue 21: results never destroyed
def _tree(folder):
    """{relative path: bytes} of every file below ``folder`` (hidden ones included)."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _reduced(runner, src, out):
    r = runner.invoke(app, ["reduce", str(src), "--order", "8", "--out", str(out),
                            "--no-plot"])
    assert r.exit_code == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def _kinds_once(tmp_path_factory, beam1):
    from typer.testing import CliRunner

    base = tmp_path_factory.mktemp("kinds")
    files.write_design(beam1, base / "design", plot=False, update_latest=False)
    runner = CliRunner()
    _reduced(runner, base / "design", base / "reduce")
    r = runner.invoke(app, ["verify", str(base / "design"), "--nc", "40", "--no-plot",
                            "--out", str(base / "results")])
    assert r.exit_code == 0, r.stderr
    (base / "user").mkdir()
    (base / "user" / "thesis.tex").write_text("precious")
    return base


@pytest.fixture
def kinds(tmp_path, _kinds_once):
    """One folder of each kind phsdesign writes: a design, a reduced controller, a
    folder of results (verify --out into a new folder), and a user's own folder (copies
    of folders made once per module)."""
    import shutil

    out = {}
    for k in ("design", "reduce", "results", "user"):
        shutil.copytree(_kinds_once / k, tmp_path / k)
        out[k] = tmp_path / k
    return out


# a command that replaces a whole folder, and the kinds of folder it must refuse
@pytest.mark.parametrize("command, target", [
    ("reduce", "design"), ("reduce", "results"), ("reduce", "user"), ("reduce", "self"),
    ("design", "reduce"), ("design", "results"), ("design", "user"),
    ("paper", "design"), ("paper", "reduce"), ("paper", "user")])
def test_a_command_replaces_only_a_folder_of_its_own_kind(runner, kinds, command, target,
                                                          monkeypatch):
    """reduce --out <a design> deleted the design, reduce X --out X its own source. A
    command may replace only a folder it wrote, of its kind: anything else is exit 2
    before the work (the work is made to fail loudly if it starts) and every file of
    the folder stays as it was."""
    from phsdesign import paper
    from phsdesign.analysis import reduced
    from phsdesign.synthesis import pipeline

    def no_work(*a, **k):
        raise AssertionError("the work started before the output was checked")

    monkeypatch.setattr(reduced, "reference", no_work)
    monkeypatch.setattr(pipeline, "design", no_work)
    monkeypatch.setattr(paper, "run_tasks", no_work, raising=False)
    folder = kinds["reduce"] if target == "self" else kinds[target]
    before = _tree(folder)
    if command == "reduce":
        src = kinds["reduce"] if target == "self" else kinds["design"]
        r = runner.invoke(app, ["reduce", str(src), "--order", "6", "--out", str(folder)])
    elif command == "design":
        r = design_cli(runner, BEAM, folder)
    else:
        r = runner.invoke(app, ["paper", "--out", str(folder)])
    one_line(r, 2, "--out")
    assert _tree(folder) == before


def test_a_redesign_replaces_its_own_folder_after_every_other_command(runner, tmp_path,
                                                                      written):
    """robust's points/ made a later design into that folder refuse its own tool's
    output: every subfolder phsdesign writes is marked as its own."""
    for cmd in (["robust", str(written), "--samples", "2", "--nc", "40", "--jobs", "1",
                 "--no-plot", "--out", str(written)],
                ["verify", str(written), "--nc", "40", "--no-plot"],
                ["discretize", str(BEAM), "--out", str(written)]):
        r = runner.invoke(app, cmd)
        assert r.exit_code == 0, (cmd, r.stderr)
    assert (written / "points").is_dir()
    r = design_cli(runner, BEAM, written)
    assert r.exit_code == 0, r.stderr
    assert not (written / "points").exists()  # the old design's results went with it


def _set(folder, stem, payload):
    """A result set of two files that must stay together."""
    with files.ResultSet(folder) as rs:
        files.atomic_write_text(rs.stage / f"{stem}.json", payload)
        files.atomic_write_text(rs.stage / f"{stem}.csv", payload)
    return rs


def test_result_sets_published_meanwhile_are_kept(tmp_path, written):
    """Two commands adding their sets to one folder: each publishes the folder as it
    is then, plus its own set. Neither set is lost, and each is whole."""
    before = _tree(written)
    with files.ResultSet(written) as outer:
        files.atomic_write_text(outer.stage / "a.json", "outer")
        _set(written, "b", "inner")  # another command's set, published meanwhile
        files.atomic_write_text(outer.stage / "b.json", "outer")  # the same name: last wins
    after = _tree(written)
    assert after["a.json"] == b"outer" and after["b.json"] == b"outer"
    assert after["b.csv"] == b"inner"
    assert {k: v for k, v in after.items() if k in before} == before
    assert not list(tmp_path.glob(".*staging-*"))


def test_a_set_is_not_published_into_a_folder_replaced_meanwhile(tmp_path, runner, written):
    """digital on a reduced controller while reduce re-ran into its folder: the new
    controller must not get the old one's controller_dt.npz. The guard that kept a
    design's results out of a re-design's folder now holds for controller folders and
    for every result set."""
    red = _reduced(runner, written, tmp_path / "red")
    src = files.load_source(red)  # what digital loads
    cli = [sys.executable, "-m", "phsdesign"]
    subprocess.run([*cli, "reduce", str(written), "--order", "6", "--out", str(red),
                    "--no-plot"], check=True, capture_output=True)  # another process
    before = _tree(red)
    with pytest.raises(ConfigError, match="replaced"):
        _set(src.folder, "digital", "old controller's")
    assert _tree(red) == before
    # and for a design folder loaded by verify, replaced by a re-design
    _, _, _ = files.load_design_files(written)
    subprocess.run([*cli, "design", str(BEAM), "--out", str(written), "--no-plot"],
                   check=True, capture_output=True)
    with pytest.raises(ConfigError, match="replaced"):
        _set(written, "verify_nc200", "old design's")
    assert not (written / "verify_nc200.json").exists()


def test_an_interrupted_set_leaves_the_folder_as_it_was(tmp_path, written):
    before = _tree(written)
    with pytest.raises(KeyboardInterrupt), files.ResultSet(written) as rs:
        files.atomic_write_text(rs.stage / "digital.json", "half")
        raise KeyboardInterrupt
    assert _tree(written) == before
    assert not list(tmp_path.glob(".*staging-*"))


_KILL_DIGITAL = """
import os, sys
from pathlib import Path
from phsdesign import files
folder, payload = Path(sys.argv[1]), sys.argv[2]
while True:  # result sets until killed: each is two files that must agree
    with files.ResultSet(folder) as rs:
        files.atomic_write_text(rs.stage / "controller_dt.npz", payload)
        print("staged", flush=True)
        files.atomic_write_text(rs.stage / "digital.json", payload)
"""


def test_two_writers_and_sigkill_leave_whole_sets(tmp_path, written):
    """Two `digital` runs into one folder left digital.json of one and
    controller_dt.npz of the other; SIGKILL left a new controller_dt.npz beside an old
    digital.json. Two processes publish sets into one folder, both are killed at some
    moment: the two files always come from one run."""
    import signal

    script = tmp_path / "w.py"
    script.write_text(_KILL_DIGITAL)
    for rnd in range(3):
        procs = [subprocess.Popen([sys.executable, str(script), str(written), f"{who}{rnd}"],
                                  stdout=subprocess.PIPE, text=True) for who in "ab"]
        for p in procs:  # each has staged at least one set
            assert p.stdout.readline().strip() == "staged"
        for _ in range(rnd * 3):
            procs[rnd % 2].stdout.readline()
        for p in procs:
            p.send_signal(signal.SIGKILL)
            p.wait()
        a, b = written / "controller_dt.npz", written / "digital.json"
        if a.exists() or b.exists():
            assert a.read_text() == b.read_text()
        assert "design.npz" in _tree(written)


# ======================================================= issue 21: refused writes nothing
@pytest.mark.parametrize("args", [
    ["exact", str(BEAM), "--band", "0"],
    ["verify", "{design}", "--config", str(ROOT / "configs" / "wave.yaml")],
    ["robust", "{design}", "--nc", "81", "--samples", "2"],
    ["robust", "{design}", "--damping", "1e-7:1e300", "--samples", "2", "--jobs", "1"],
    ["sweep", str(BEAM), "--grid", "design.no_such_key=1,2"],
    ["sweep", str(BEAM), "--grid", "design.R_c=1,2", "--verify-nc", "7"],
    ["simulate", "{design}", "--t-end", "-1"],
    ["digital", "{design}", "--dt", "-1"],
    ["reduce", "{design}", "--order", "0"],
    ["discretize", str(BEAM), "--nc", "7"],
])
def test_a_refused_command_writes_nothing(runner, tmp_path, written, args, monkeypatch):
    """exact --band 0 --out X (and its siblings) created an empty X; robust --damping
    1e-7:1e300 left points/; a sweep with an unknown key created its folder, and
    --verify-nc 7 ran the whole grid before marking every point invalid. A refused
    command is exit 2 before the work and leaves nothing behind."""
    from phsdesign.batch import executor, robust, sweep

    for mod in (executor, robust, sweep):
        monkeypatch.setattr(mod, "run_tasks", lambda *a, **k: pytest.fail("work started"))
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "new" / "X"
    args = [a.replace("{design}", str(written)) for a in args]
    before = sorted(p.name for p in tmp_path.iterdir())
    one_line(runner.invoke(app, [*args, "--out", str(out)]), 2)
    assert not out.parent.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_duplicate_variable_names_are_named(tmp_path):
    cfg = write_config(tmp_path, """
        name: g
        plant:
          model: general
          variables: [q, q]
          kinds: [strain, momentum]
          P1: [[0, 1], [1, 0]]
          P0: [[0, 0], [0, 0]]
          G0: [[0, 0], [0, 0]]
          L: [1, 1]
          boundary: {left: fixed, right: [q]}
        """)
    with pytest.raises(ConfigError, match=r"plant\.variables.*duplicate|duplicate.*'q'"):
        load_config(cfg)


# ------------------------------------------- issue 21: found by the review of the change
def test_a_design_starting_beside_a_live_result_set_keeps_both(tmp_path, written):
    """A design that started (and failed) while a result set was being written removed
    the set's staging folder as a killed writer's, and the set's publication then
    emptied the folder."""
    before = _tree(written)
    with files.ResultSet(written) as rs:
        files.atomic_write_text(rs.stage / "verify_new.json", "{}")
        with pytest.raises(RuntimeError), files.FolderTransaction(written):
            raise RuntimeError("the design failed")
        assert rs.stage.is_dir()
    after = _tree(written)
    assert {k: v for k, v in after.items() if k in before} == before
    assert after["verify_new.json"] == b"{}"


def test_a_file_put_into_the_folder_during_a_design_stays(tmp_path, written):
    """The kind and contents of the folder were checked only before the work: a file
    the user copied in meanwhile went with the old folder."""
    with pytest.raises(ConfigError, match=r"thesis\.tex"), files.record_writes() as rec, \
            files.FolderTransaction(written) as tx:
        files.atomic_write_text(tx.stage / "design.json", "{}")
        (written / "thesis.tex").write_text("precious")
    assert (written / "thesis.tex").read_text() == "precious"
    assert (written / "design.npz").exists()
    assert not list(tmp_path.glob(".*staging-*")) and not rec  # nothing left, none listed


def test_json_lists_only_published_files(tmp_path):
    with files.record_writes() as rec:
        with files.ResultSet(tmp_path / "new") as rs:
            files.atomic_write_text(rs.stage / "a.json", "{}")
    assert rec and all(Path(p).exists() for p in rec), rec
    assert not list(tmp_path.glob(".*-*"))


def test_an_old_design_folder_keeps_its_kind(tmp_path, written, beam1):
    """A result set into a design folder of an earlier version (no marker) marked it
    as a folder of results, and a re-design then refused it."""
    (written / folders.MARKER).unlink()
    files.load_design_files(written)  # what verify does
    _set(written, "verify_nc200", "{}")
    assert files.folder_kind(written) == "design"
    files.write_design(beam1, written, plot=False, update_latest=False)


def test_hidden_user_files_and_folders_of_folders(runner, tmp_path, written):
    """Hidden files that only look like phsdesign's locks are the user's (they were
    dropped by every publication): the folder is then not phsdesign's own, and both a
    result set and a re-design refuse it. A folder of result folders (results/,
    results/sweeps/) takes no result set: its publication would relink and swap every
    folder in it."""
    (written / ".notes.lock").write_text("my notes")
    with pytest.raises(ConfigError, match=r"notes\.lock"):
        _set(written, "verify_nc200", "{}")
    one_line(design_cli(runner, BEAM, written), 2, ".notes.lock")
    assert (written / ".notes.lock").read_text() == "my notes"
    (written / ".notes.lock").unlink()
    many = tmp_path / "many"
    many.mkdir()
    import shutil

    shutil.copytree(written, many / "d1")
    before = _tree(many)
    one_line(runner.invoke(app, ["verify", str(many / "d1"), "--nc", "40", "--no-plot",
                                 "--out", str(many)]), 2, "--out", "d1")
    assert _tree(many) == before


def test_an_npz_declaring_wide_strings_is_refused(tmp_path):
    """The declared-size check counted entries, not bytes: a '<U200000000' array of 40
    entries (32 GB) passed; and members that are not .npy arrays were not counted."""
    import io
    import zipfile

    from numpy.lib import format as npf

    from phsdesign import controller

    p = tmp_path / "controller.npz"
    with zipfile.ZipFile(p, "w") as zf:
        h = io.BytesIO()
        npf.write_array_header_1_0(h, {"descr": "<U200000000", "fortran_order": False,
                                       "shape": (40,)})
        zf.writestr("name.npy", h.getvalue())
    with pytest.raises(ConfigError, match="GiB"):
        controller.check_npz_declared(p)
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("Ac", b"")  # a raw member, declared 40 GB by its zip entry
    sizes = controller._npz_shapes(p)
    assert sizes == {"Ac": (1,)}


def test_sweep_into_a_design_folder_keeps_its_config(runner, tmp_path):
    d = tmp_path / "d"
    assert design_cli(runner, BEAM, d, "--set", "design.R_c=2").exit_code == 0
    before = (d / "config.yaml").read_bytes()
    r = runner.invoke(app, ["sweep", str(BEAM), "--grid", "design.R_c=1", "--jobs", "1",
                            "--out", str(d)])
    assert r.exit_code == 0, r.stderr
    assert (d / "config.yaml").read_bytes() == before and (d / "sweep_config.yaml").exists()
    files.load_source(d)  # the design still loads


def test_a_published_folder_keeps_its_permissions(tmp_path, written, beam1):
    import stat

    written.chmod(0o2750)
    _set(written, "verify_nc200", "{}")
    assert stat.S_IMODE(written.stat().st_mode) == 0o2750
    files.write_design(beam1, written, plot=False, update_latest=False)
    assert stat.S_IMODE(written.stat().st_mode) == 0o2750


def test_a_point_is_not_written_into_a_re_designed_folder(tmp_path, written, beam1):
    """robust --out <a loaded design> wrote its points/ without the loaded-folder guard:
    after a re-design elsewhere, the old design's points landed in the new folder."""
    files.load_design_files(written)
    expect = files._LOADED[str(written.resolve())][1]
    points = files.make_subfolder(written / "points")
    assert files.save_point(written, points / "a.json", {"x": 1}, expect)
    subprocess.run([sys.executable, "-m", "phsdesign", "design", str(BEAM), "--out",
                    str(written), "--no-plot"], check=True, capture_output=True)
    assert not files.save_point(written, written / "points" / "b.json", {"x": 2}, expect)
    assert not (written / "points").exists()  # the re-design replaced the folder whole
