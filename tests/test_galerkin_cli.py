"""Every command takes every discretization (plant.discretization), from the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

from phsdesign.cli import app

WAVE = ROOT / "configs" / "wave.yaml"
SCENARIO = ["--set", "simulate.reference=[{time: 0.5, port: force, value: 1.0}]",
            "--t-end", "1", "--dt", "1e-2"]


def ok(res, codes=(0,)):
    assert res.exit_code in codes, res.stdout + res.stderr
    return res


@pytest.mark.parametrize("disc", ["spectral", "{method: fem, degree: 2}"])
def test_every_command_on_a_galerkin_design(runner, tmp_path, monkeypatch, disc):
    monkeypatch.chdir(tmp_path)
    d = str(tmp_path / "w")
    res = ok(runner.invoke(app, ["design", str(WAVE), "--set", f"plant.discretization={disc}",
                                 "--set", "plant.n_c=20", "--set", "design.R_c=0.5", "--out", d,
                                 "--no-plot"]))
    assert "design model (" in res.stdout and "of the PDE's" in res.stdout
    s = json.loads((tmp_path / "w" / "design.json").read_text())
    method = "spectral" if disc == "spectral" else "fem"
    assert s["discretization"]["method"] == method
    assert s["model_validity"]["valid_up_to"]["0.01"] > 1.0
    with np.load(tmp_path / "w" / "design.npz", allow_pickle=False) as z:
        assert str(z["discretization"]) == method and np.allclose(z["Q"], np.eye(20))

    # refined plants of the design's own family, and of another one
    v = ok(runner.invoke(app, ["verify", d, "--nc", "40", "--no-plot"]))
    assert ": stable" in v.stdout
    v2 = ok(runner.invoke(app, ["verify", d, "--nc", "40", "--discretization", "staggered",
                                "--no-plot"]))
    assert ": stable" in v2.stdout
    ok(runner.invoke(app, ["simulate", d, "--nc", "40", "--no-plot", *SCENARIO]))
    sim = json.loads(next((tmp_path / "w").glob("simulation_nc40*.json")).read_text())
    assert np.isfinite(sim["plant"]["final_tip_displacement"])
    assert sim["plant"]["energy_end"] > 0 and sim["max_approximation_error"] < 0.1
    ok(runner.invoke(app, ["exact", d, "--band", "60", "--no-plot"]))
    ex = json.loads((tmp_path / "w" / "exact.json").read_text())
    # 10 functions per variable: spectral to 1e-5, 5 elements of degree 2 to 1.4 %
    assert ex["stable_in_band"]
    assert ex["design_loop_vs_pde"]["max_relative_distance"] < (
        1e-4 if method == "spectral" else 5e-2)
    ok(runner.invoke(app, ["reduce", d, "--order", "4", "--nc", "40", "--no-plot",
                           "--out", str(tmp_path / "r")]))
    red = json.loads((tmp_path / "r" / "reduce.json").read_text())
    assert red["structure"]["Jr_skew"] < 1e-12 and red["strictly_positive_real"]
    assert red["stable"]
    # a lossless plant has no stable sample time (exit 1), but the command runs through
    ok(runner.invoke(app, ["digital", d, "--dt", "1e-3", "--nc", "40", "--no-plot"]),
       codes=(0, 1))
    ok(runner.invoke(app, ["robust", d, "--samples", "2", "--nc", "40", "--no-plot",
                           "--out", str(tmp_path / "rb")]))
    rb = json.loads((tmp_path / "rb" / "robust.json").read_text())
    assert rb["spr"]["fraction_stable"] == 1.0


def test_sweep_over_discretizations(runner, tmp_path):
    out = tmp_path / "sw"
    ok(runner.invoke(app, ["sweep", str(WAVE), "--grid",
                           "plant.discretization=staggered,spectral", "--grid",
                           "design.R_c=0.5", "--out", str(out)]))
    import csv

    rows = {r["plant.discretization"]: r for r in csv.DictReader((out / "sweep.csv").open())}
    assert set(rows) == {"staggered", "spectral"}
    assert all(r["status"] == "ok" for r in rows.values())
    # two different design models: the observer decay rates differ (energy coordinates)
    assert rows["staggered"]["abscissa_A_LC"] != rows["spectral"]["abscissa_A_LC"]


def test_bad_discretization_is_one_line(runner, tmp_path):
    res = runner.invoke(app, ["design", str(WAVE), "--set", "plant.discretization=galerkin",
                              "--out", str(tmp_path / "x")])
    assert res.exit_code == 2
    assert res.stderr.count("\n") == 1 and "plant.discretization" in res.stderr
    assert "staggered" in res.stderr  # the valid choices are named


def test_exact_on_a_beam_fem_design(runner, tmp_path):
    """The refined loops of exact fit the family (beam, degree 2: 100 -> 104 states)."""
    d = str(tmp_path / "b")
    ok(runner.invoke(app, ["design", str(ROOT / "configs" / "beam.yaml"), "--set",
                           "plant.discretization={method: fem, degree: 2}", "--set",
                           "plant.n_c=40", "--set", "design.R_c=auto", "--out", d,
                           "--no-plot"]))
    ok(runner.invoke(app, ["exact", d, "--band", "5e3", "--no-plot"]))
    ex = json.loads((tmp_path / "b" / "exact.json").read_text())
    assert [r["n_c"] for r in ex["refined"]] == [104, 200, 400]
    assert ex["stable_in_band"]
