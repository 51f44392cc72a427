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


#: States a shipped config's plant has beyond plant.n_c (README, "Boundaries"): a pair
#: whose H1 variable has no essential end has N + 1 functions, a rigid body one state.
#: Derived by hand from each config's boundary, not from the code.
EXTRA_STATES = {
    "beam_tip_body": 4,     # both pairs flow-natural (clamped, body): +1 each; 2 bodies
    "beam_both_ends": 2,    # both pairs effort-natural, nothing held: +1 each
    "beam_hub": 1,          # w held at the hub (0), rotation free at the tip (0); 1 body
    "wave_free": 1,         # free-free string: +1
    "transmission_line": 1,  # V = 0 at 0 and V driven at 1: effort-natural, +1
    # translation: pinned (held w) and the payload's mass, flow-natural: +1, 1 body;
    # rotation: torque against the payload's inertia, effort-natural with the inertia
    # merged into the tip node: +1, no state
    "beam_arm_payload": 3,
    # Euler-Bernoulli: the velocity's C1 space has N + 2 functions (value and slope at
    # both ends) against N curvatures; the pinned hub holds w_t (-1); the payload's
    # mass and inertia merge into the tip's value and slope functions (no states): +1
    "eb_arm_payload": 1,
}


def plant_states(path, cfg) -> int:
    """The state dimension of a shipped config's design model."""
    from pathlib import Path

    return cfg["plant"]["n_c"] + EXTRA_STATES.get(Path(path).stem, 0)
