"""Shared test helpers: a CLI runner fixture and a config-file writer.

Usage in a test module::

    from conftest import CONFIGS, ROOT, write_config

    def test_x(runner, tmp_path):
        cfg = write_config(tmp_path, "plant: {model: wave, n_c: 20}")
        result = runner.invoke(app, ["discretize", str(cfg), "--out", str(tmp_path / "out")])
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


@pytest.fixture(autouse=True, scope="session")
def _one_blas_thread():
    """One BLAS thread for the whole suite: the 80..600-state dense problems here run
    2-3x faster that way on 2 cores (phsdesign/threads.py), and CI shares the cores."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="session")
def beam1():
    """The paper's design 1 (configs/beam.yaml), designed once for the whole suite."""
    import phsdesign

    return phsdesign.design(phsdesign.load_config(ROOT / "configs" / "beam.yaml"))


@pytest.fixture(scope="session")
def wave():
    """The paper's Example 1 (configs/wave.yaml), designed once for the whole suite."""
    import phsdesign

    return phsdesign.design(phsdesign.load_config(ROOT / "configs" / "wave.yaml"))


@pytest.fixture
def runner() -> CliRunner:
    """typer's CliRunner; ``result.stdout`` and ``result.stderr`` are kept apart."""
    return CliRunner()


def write_config(tmp_path: Path, text: str, name: str = "config.yaml") -> Path:
    """Write ``text`` (dedented) to ``tmp_path / name`` and return the path."""
    path = Path(tmp_path) / name
    path.write_text(textwrap.dedent(text))
    return path


def one_line(result, status, *fragments):
    """Exit ``status``, one line on stderr holding ``fragments``, no traceback, and no
    'internal error' (exit 4 is a bug)."""
    assert result.exit_code == status, (result.exit_code, result.stderr, result.stdout)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert "internal error" not in lines[0] and "Traceback" not in result.output
    for f in fragments:
        assert f in lines[0], lines[0]
    assert len(lines[0]) <= 1000
    return lines[0]
