"""`phsdesign robust`: Monte-Carlo over uncertain physical parameters.

References: with spread 0 every sample is the nominal plant, and the result is that of
verify at the same size; the SPR design must be stable, with its certificate, on every
sample (passivity: any failure is a bug); the LQG baseline's verdicts are checked
against loops assembled by hand from the sampled parameters.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import phsdesign
from phsdesign.analysis import robust as R
from phsdesign.analysis import verify as V
from phsdesign.batch.robust import run_robust
from phsdesign.cli import app
from phsdesign.synthesis.lqg import lqg_controller

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
runner = CliRunner()


def test_spread_zero_is_the_nominal_plant(beam1, tmp_path):
    spec = R.RobustSpec(samples=3, spread=0.0, n_c=120)
    res = run_robust(beam1, spec, tmp_path / "r", baseline="lqg", jobs=1, progress=False)
    ref = V.verify(beam1, 120, baseline="lqg")
    for s in res.samples:
        assert all(f == 1.0 for f in s["factors"].values())
    for r in res.rows:
        want = ref.loop if r["controller"] == "spr" else ref.baseline
        assert r["abscissa"] == want.max_real and r["verdict"] == want.verdict


@pytest.mark.parametrize("profile", ["constant", "smooth"])
def test_spr_stable_with_certificate_on_every_sample(beam1, tmp_path, profile):
    spec = R.RobustSpec(samples=10, spread=0.3, profile=profile, n_c=80, seed=3)
    res = run_robust(beam1, spec, tmp_path / profile, jobs=1, progress=False)
    spr = [r for r in res.rows if r["controller"] == "spr"]
    assert len(spr) == 10
    assert all(r["stable"] and r["certificate_holds"] for r in spr)


def test_smooth_profiles_stay_in_range(beam1):
    cfg = beam1.config
    spec = R.RobustSpec(samples=4, spread=0.3, profile="smooth", seed=1)
    for i in range(4):
        s = R.draw(cfg, spec, i)
        scfg = R.sample_config(cfg, s)
        P0 = phsdesign.build_plant(cfg, 80)
        P = phsdesign.build_plant(scfg, 80)
        ratio = P.q / P0.q  # the factor (or its inverse, for 1/rho and 1/I_rho) per point
        assert np.all(ratio > 1 / 1.3 - 1e-12) and np.all(ratio < 1.3 + 1e-12)
        assert np.ptp(ratio[:P.N]) > 0  # it varies along the beam
        c = s["coefficients"]["T"]
        assert len(c["a"]) == R.SMOOTH_MODES + 1 and 0 <= c["u"] <= 1


def test_lqg_fails_in_some_samples_as_hand_built_loops_say(beam1, tmp_path):
    """Design 1, n = 80, spread 0.3: the LQG baseline is unstable in some samples; for
    three samples the verdict's abscissa is that of the loop built here by hand."""
    spec = R.RobustSpec(samples=16, spread=0.3, n_c=80, seed=0)
    res = run_robust(beam1, spec, tmp_path / "r", baseline="lqg", jobs=1, progress=False)
    lqg = [r for r in res.rows if r["controller"] == "lqg"]
    assert any(not r["stable"] for r in lqg) and any(r["verdict"] == "unstable" for r in lqg)
    b, _ = lqg_controller(beam1.config, beam1.plant, beam1.K)
    for r in lqg[:3]:
        s = R.draw(beam1.config, spec, r["sample"])
        P = phsdesign.build_plant(R.sample_config(beam1.config, s), 80)
        A = np.block([[P.A, -P.B @ b.Cc], [b.By @ P.C, b.Ac]])
        a = np.linalg.eigvals(A).real.max()
        assert abs(a - r["abscissa"]) <= max(r["noise_floor"], 1e-9 * abs(a))
        assert (r["verdict"] == "unstable") == (a > r["noise_floor"])


def test_same_seed_same_results_with_one_and_two_jobs_and_resume(beam1, tmp_path):
    spec = R.RobustSpec(samples=6, spread=0.3, n_c=80, seed=7)
    a = run_robust(beam1, spec, tmp_path / "a", baseline="lqg", jobs=1, progress=False)
    b = run_robust(beam1, spec, tmp_path / "b", baseline="lqg", jobs=2, progress=False)
    assert a.rows == b.rows and a.samples == b.samples
    # more samples reuse the stored ones: the first six are read back unchanged
    files = sorted((tmp_path / "a" / "points").glob("*.json"))
    mtimes = {f: f.stat().st_mtime_ns for f in files}
    more = run_robust(beam1, R.RobustSpec(samples=9, spread=0.3, n_c=80, seed=7),
                      tmp_path / "a", baseline="lqg", jobs=1, progress=False)
    assert more.rows[:12] == a.rows
    assert all(f.stat().st_mtime_ns == t for f, t in mtimes.items())
    assert len(list((tmp_path / "a" / "points").glob("*.json"))) == 9


def test_a_resume_redoes_samples_of_older_code(beam1, tmp_path):
    """robust reuses a stored sample only when this code wrote it (its stamp): one
    without a stamp, or of another phsdesign version, is redone, and gives what the
    first run gave."""
    from phsdesign.batch import executor

    spec = R.RobustSpec(samples=3, spread=0.3, n_c=80, seed=11)
    a = run_robust(beam1, spec, tmp_path / "a", jobs=1, progress=False)
    files = sorted((tmp_path / "a" / "points").glob("*.json"))
    assert len(files) == 3
    stamps = [json.loads(f.read_text()).get("code") for f in files]
    assert stamps == [executor.point_stamp()] * 3
    old = json.loads(files[0].read_text())
    del old["code"]
    old["rows"][0]["abscissa"] = 1e9  # a number the current code would not give
    files[0].write_text(json.dumps(old))
    other = json.loads(files[1].read_text())
    other["code"] = {**other["code"], "phsdesign": "0.0.1"}
    files[1].write_text(json.dumps(other))
    mtime = files[2].stat().st_mtime_ns
    b = run_robust(beam1, spec, tmp_path / "a", jobs=1, progress=False)
    assert b.rows == a.rows and b.samples == a.samples
    assert files[2].stat().st_mtime_ns == mtime  # the current one was read back
    assert all(json.loads(f.read_text()).get("code") == executor.point_stamp()
               for f in files)


def test_damping_draws_retardation_times():
    cfg = phsdesign.load_config(CONFIGS / "wave.yaml")
    spec = R.RobustSpec(samples=2, spread=0.1, damping=(1e-4, 1e-3))
    s = R.draw(cfg, spec, 0)
    assert 1e-4 <= s["taus"]["strain"] <= 1e-3
    P = phsdesign.build_plant(R.sample_config(cfg, s), 20)
    assert np.abs(P.R).max() > 0


def test_cli_contract(beam1, tmp_path, monkeypatch):
    from phsdesign import files

    monkeypatch.chdir(tmp_path)
    files.write_design(beam1, tmp_path / "d", plot=False, update_latest=False)
    res = runner.invoke(app, ["robust", "d", "--samples", "4", "--nc", "80", "--baseline",
                              "lqg", "--out", "r", "--jobs", "1"])
    assert res.exit_code == 0, res.stdout + res.stderr
    rows = list(csv.DictReader((tmp_path / "r" / "robust.csv").open()))
    assert len(rows) == 8 and {r["controller"] for r in rows} == {"spr", "lqg"}
    for k in ("sample", "factor_T", "factor_rho", "factor_EI", "factor_I_rho", "abscissa",
              "noise_floor", "verdict", "stable"):
        assert k in rows[0], k
    js = json.loads((tmp_path / "r" / "robust.json").read_text())
    for k in ("samples", "spread", "profile", "seed"):
        assert k in js
    for lb in ("spr", "lqg"):
        assert {"fraction_stable", "worst_abscissa", "worst_sample"} <= set(js[lb])
    assert js["spr"]["fraction_stable"] == 1.0
    assert (tmp_path / "r" / "robust.png").is_file()


@pytest.mark.parametrize("args, needle", [
    (["--samples", "0"], "--samples"),
    (["--spread", "-0.1"], "--spread"),
    (["--profile", "rough"], "--profile"),
    (["--damping", "1e-6"], "--damping"),
    (["--damping", "1e-6:1e-8"], "--damping"),
    (["--jobs", "0"], "--jobs"),
    (["--jobs", "-1"], "--jobs"),
    (["--nc", "81"], "--nc"),
])
def test_cli_bad_input(beam1, tmp_path, monkeypatch, args, needle):
    from phsdesign import files

    monkeypatch.chdir(tmp_path)
    files.write_design(beam1, tmp_path / "d", plot=False, update_latest=False)
    res = runner.invoke(app, ["robust", "d", "--samples", "2", "--nc", "80", *args,
                              "--no-plot"])
    assert res.exit_code == 2, res.stdout
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0]


def test_interrupted_run_keeps_samples_stored_but_not_collected(beam1, tmp_path,
                                                                monkeypatch):
    """Ctrl-C after workers stored samples whose results had not reached the parent
    (under load: every one): robust.json and robust.csv list them, read back from
    points/, as a finished run would."""
    import phsdesign.batch.robust as B
    from phsdesign.batch.executor import Interrupted

    spec = R.RobustSpec(samples=4, spread=0.2, n_c=60, seed=3)
    whole = run_robust(beam1, spec, tmp_path / "whole", jobs=1, progress=False)

    def lost(func, args, **kw):
        for a in args[:2]:
            func(*a)
        # the executor's record of its running tasks lost them: points/ still tells
        raise Interrupted([None] * len(args), [], started=[])

    monkeypatch.setattr(B, "run_tasks", lost)
    out = tmp_path / "r"
    with pytest.raises(KeyboardInterrupt) as info:
        run_robust(beam1, spec, out, jobs=1, progress=False)
    js = json.loads((out / "robust.json").read_text())
    assert js["complete"] is False and js["samples_done"] == 2
    assert info.value.result.samples == whole.samples[:2]
    rows = list(csv.DictReader((out / "robust.csv").open()))
    assert sorted({int(r["sample"]) for r in rows}) == [0, 1]


def test_settling_quantiles_say_how_many_samples_settled():
    """With --simulate, the settling quantiles are over the samples that settled, and
    ``settled_fraction`` says what share those are (a sample that never settles has no
    settling time: leaving it out silently would make the quantiles look better)."""
    from phsdesign.batch.robust import RobustResult

    times = [0.1, 0.2, None, 0.3, None]
    rows = [{"controller": "spr", "sample": i, "abscissa": -1.0 - i, "stable": True,
             "certificate_holds": None, "final_tip_displacement": 0.024,
             "settling_time_2pct": t, "peak_observer_error": 1e-3}
            for i, t in enumerate(times)]
    res = RobustResult(spec=None, samples=[], rows=rows, labels=["spr"], config={},
                       controller={})
    st = res.stats("spr")
    assert st["settled_fraction"] == pytest.approx(3 / 5)
    assert st["settling_time_2pct_quantiles"]["q50"] == pytest.approx(0.2)
    # without --simulate there is no settling, and no fraction of it
    for r in rows:
        del r["settling_time_2pct"]
    assert "settled_fraction" not in res.stats("spr")
