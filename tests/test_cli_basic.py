"""CLI basics: --help, --version, the console script, and `phsdesign discretize`."""

from __future__ import annotations

import itertools
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIGS, ROOT, plant_states

import phsdesign
from phsdesign.cli import app
from phsdesign.spec import config

CONTRACT_KEYS = {"J", "R", "Q", "B", "A", "C"}


def test_help(runner):
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("discretize", "design"):
        assert command in result.stdout
    assert "--version" in result.stdout and "--debug" in result.stdout
    sub = runner.invoke(app, ["discretize", "--help"])
    assert sub.exit_code == 0 and "--out" in sub.stdout and "--nc" in sub.stdout


def _description(text: str) -> list[list[str]]:
    """The paragraphs (lists of lines, stripped) of a command's rendered --help between
    its usage line and its first box."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("Usage:"))
    end = next(i for i, line in enumerate(lines) if line.lstrip().startswith("\u256d"))
    paragraphs, cur = [], []
    for line in lines[start + 1:end]:
        if line.strip():
            cur.append(line.strip())
        elif cur:
            paragraphs.append(cur)
            cur = []
    return paragraphs + ([cur] if cur else [])


def test_every_commands_help_wraps_its_paragraphs(runner):
    """A paragraph of a command's help is wrapped greedily to the terminal: no line ends
    where the next line's first word would still have fitted (the docstrings' own line
    breaks had left a word alone on a line)."""
    import typer.main

    width = 80
    for name in typer.main.get_command(app).commands:
        res = runner.invoke(app, [name, "--help"], env={"COLUMNS": str(width)},
                            terminal_width=width)
        assert res.exit_code == 0, (name, res.output)
        paragraphs = _description(res.stdout)
        assert paragraphs, name
        room = width - 2  # one column of padding either side
        for par in paragraphs:
            for line, nxt in itertools.pairwise(par):
                assert len(line) + 1 + len(nxt.split()[0]) > room, (name, line, nxt)


def test_every_help_shows_its_text_as_written(runner):
    """rich renders markup and emoji codes in help texts (``a:b:n`` became "a", a
    "B" emoji, "n"): every character of every --help beyond ASCII is the boxes'."""
    import typer.main

    for name in [None, *typer.main.get_command(app).commands]:
        res = runner.invoke(app, [*([name] if name else []), "--help"],
                            env={"COLUMNS": "100"}, terminal_width=100)
        assert res.exit_code == 0, (name, res.output)
        odd = {c for c in res.stdout if ord(c) > 127 and not 0x2500 <= ord(c) <= 0x257F}
        assert not odd, (name, odd)


def test_every_option_help_keeps_its_brackets(runner):
    """rich's help formatter takes "[s]", "[rad/s]" or "u[k]" for markup tags and drops
    them: every bracketed part of every option's help text shows in --help."""
    import re

    import typer.main

    for name, cmd in typer.main.get_command(app).commands.items():
        res = runner.invoke(app, [name, "--help"], env={"COLUMNS": "100"},
                            terminal_width=100)
        shown = " ".join(res.stdout.replace("\u2502", " ").split())
        for prm in cmd.params:
            text = (getattr(prm, "help", None) or "").replace("\\[", "[")
            for part in re.findall(r"\[[^\]]*\]", text):
                assert " ".join(part.split()) in shown, (name, prm.name, part)


def test_version(runner):
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == f"phsdesign {phsdesign.__version__}"
    # the package metadata (pyproject.toml) and the module agree
    assert metadata.version("phsdesign") == phsdesign.__version__


@pytest.mark.smoke
def test_console_script():
    """`pip install` puts a `phsdesign` entry point next to the interpreter."""
    exe = Path(sys.executable).parent / "phsdesign"
    assert exe.exists(), "make test installs the package with its entry point"
    out = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60,
                         check=False)
    assert out.returncode == 0
    assert out.stdout.strip() == f"phsdesign {phsdesign.__version__}"


def test_discretize_beam_writes_plant_npz(runner, tmp_path):
    out = tmp_path / "beam"
    result = runner.invoke(app, ["discretize", str(ROOT / "configs" / "beam.yaml"),
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    # short summary: sizes, structure checks, lowest eigenfrequencies, the file written
    assert "n_c = 80" in result.stdout and "20 elements x 4 variables" in result.stdout
    assert "structure:" in result.stdout and "lowest eigenfrequencies" in result.stdout
    assert str(out / "plant.npz") in result.stdout

    # loadable with numpy alone (no pickles, no phsdesign)
    code = ("import numpy as np, sys; d = np.load(sys.argv[1], allow_pickle=False); "
            "print(' '.join(sorted(d.files)))")
    files = subprocess.run([sys.executable, "-I", "-c", code, str(out / "plant.npz")],
                           capture_output=True, text=True, timeout=60, cwd=tmp_path,
                           check=False)
    assert files.returncode == 0, files.stderr
    keys = set(files.stdout.split())
    assert CONTRACT_KEYS <= keys
    assert {"grid_shear_strain", "grid_momentum", "grid_curvature",
            "grid_angular_momentum"} <= keys

    with np.load(out / "plant.npz", allow_pickle=False) as d:
        J, R, Q, B, A, C = (d[k] for k in ("J", "R", "Q", "B", "A", "C"))
        assert J.shape == R.shape == Q.shape == A.shape == (80, 80)
        assert B.shape == (80, 2) and C.shape == (2, 80)
        np.testing.assert_array_equal(A, (J - R) @ Q)
        np.testing.assert_array_equal(C, B.T @ Q)
        h = float(d["h"])
        assert h == pytest.approx(2 * 0.3 / 41, rel=1e-15)
        j = np.arange(1, 21)
        np.testing.assert_allclose(d["grid_shear_strain"], (j - 0.5) * h, rtol=1e-14)
        np.testing.assert_allclose(d["grid_momentum"], j * h, rtol=1e-14)
        # identical to what the library builds from the same config
        P = config.build_plant(config.load_config(ROOT / "configs" / "beam.yaml"))
        for k, v in P.arrays().items():
            np.testing.assert_array_equal(d[k], v)

    # the resolved config is written next to the result and reproduces it
    written = yaml.safe_load((out / "config.yaml").read_text())
    assert written["name"] == "beam-design1"
    cfg = config.resolve(written)
    assert cfg == config.load_config(ROOT / "configs" / "beam.yaml")
    assert not list(out.glob("*.tmp"))  # atomic writes leave no temporaries


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_discretize_every_shipped_config(runner, tmp_path, path):
    result = runner.invoke(app, ["discretize", str(path), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    n_c = plant_states(path, config.load_config(path))
    assert f"n_c = {n_c}" in result.stdout
    with np.load(tmp_path / "plant.npz", allow_pickle=False) as d:
        assert d["J"].shape == (n_c, n_c)


@pytest.mark.parametrize("args", [["--nc", "40"], ["--set", "plant.n_c=40"]])
def test_discretize_size_options(runner, tmp_path, args):
    result = runner.invoke(app, ["discretize", str(ROOT / "configs" / "beam.yaml"),
                                 "--out", str(tmp_path), *args])
    assert result.exit_code == 0, result.output
    assert "n_c = 40" in result.stdout
    with np.load(tmp_path / "plant.npz", allow_pickle=False) as d:
        assert d["A"].shape == (40, 40) and int(d["N"]) == 10


def test_discretize_wave_summary_frequencies(runner, tmp_path):
    """The printed lowest frequencies of the unit string are those of the staggered scheme,
    (2/h) sin(kappa_k h/2) with kappa_k = (k - 1/2) pi (discrete dispersion relation), and
    within (kappa_k h)^2/24 of the continuous (k - 1/2) pi."""
    result = runner.invoke(app, ["discretize", str(ROOT / "configs" / "wave.yaml"),
                                 "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    line = next(ln for ln in result.stdout.splitlines() if "eigenfrequencies" in ln)
    printed = np.array([float(v) for v in line.split(":", 1)[1].split(",")])
    kappa = (np.arange(1, len(printed) + 1) - 0.5) * np.pi
    h = 2.0 / 61  # n_c = 60: N = 30 elements, h = 2 (b - a)/(2N + 1)
    np.testing.assert_allclose(printed, 2 / h * np.sin(kappa * h / 2), rtol=1e-5)  # 6 digits
    assert np.all(np.abs(printed / kappa - 1) <= (kappa * h) ** 2 / 24 + 1e-5)  # + print rounding
