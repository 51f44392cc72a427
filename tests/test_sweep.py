"""Sweeps (issue 6): rows, failure recording, resume, and executor agreement.

References: the admissible-alpha bound computed independently by
:func:`phsdesign.synthesis.pipeline.admissible_alpha_bound` decides which grid points must fail;
the same points designed one by one with :func:`phsdesign.design` give the metrics the
sweep must report.
"""

import csv
import json
import os

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

import phsdesign
from phsdesign.batch import sweep as sweep_mod
from phsdesign.cli import app
from phsdesign.synthesis.pipeline import admissible_alpha_bound, state_feedback

CONFIGS = ROOT / "configs"
BEAM = CONFIGS / "beam.yaml"
NC = 16


def _alpha_bound(R):
    cfg = phsdesign.load_config(BEAM, [f"plant.n_c={NC}", f"design.lqr.R={R}"])
    P = phsdesign.build_plant(cfg)
    K = state_feedback(cfg, P)
    A_K = P.A - P.B @ K
    C_K = -(K.T @ P.C + P.C.T @ K)
    return admissible_alpha_bound(A_K, C_K)


@pytest.fixture(scope="module")
def bounds():
    return {R: _alpha_bound(R) for R in (1, 10)}


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_2x2_sweep_rows_failures_and_resume(tmp_path, bounds):
    # alpha = 1 is admissible for both R; alpha = 80 lies above the bound for R = 1 and
    # below it for R = 10 (checked here, not assumed)
    assert bounds[1][0] > 1 and bounds[10][0] > 1
    assert bounds[1][1] < 80 < bounds[10][0]
    runner = CliRunner()
    out = tmp_path / "sw"
    # the base size is set through a small derived config
    cfg_text = BEAM.read_text().replace("n_c: 80", f"n_c: {NC}")
    base = tmp_path / "beam_small.yaml"
    base.write_text(cfg_text)
    args = ["sweep", str(base), "--grid", "design.R_c=1,80", "--grid", "design.lqr.R=1,10",
            "--out", str(out), "--jobs", "2", "--verify-nc", "24"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    rows = _read_csv(out / "sweep.csv")
    assert len(rows) == 4
    assert [(float(x["design.R_c"]), float(x["design.lqr.R"])) for x in rows] == [
        (1, 1), (1, 10), (80, 1), (80, 10)]
    status = {(float(x["design.R_c"]), float(x["design.lqr.R"])): x for x in rows}
    bad = status[(80, 1)]
    assert bad["status"] == "failed"
    assert "admissible alpha <" in bad["reason"]
    for key in [(1, 1), (1, 10), (80, 10)]:
        assert status[key]["status"] == "ok", status[key]["reason"]
        # each admissible point was verified on the refined plant n = 24
        assert status[key]["verify_nc"] == "24"
        assert status[key]["verdict"].startswith("stable")
        assert float(status[key]["margin"]) == pytest.approx(
            -float(status[key]["closed_loop_max_real"]))
    # the sweep's metrics equal a direct design of the same point
    d = phsdesign.design(phsdesign.load_config(base, ["design.R_c=80", "design.lqr.R=10"]))
    got = status[(80, 10)]
    assert float(got["abscissa_A_LC"]) == pytest.approx(
        d.diagnostics["spectral_abscissa"]["A_LC"], rel=1e-5)
    assert float(got["min_eig_Qc"]) == pytest.approx(d.riccati.min_eig, rel=1e-5)
    js = json.loads((out / "sweep.json").read_text())
    assert js["counts"]["ok"] == 3 and js["counts"]["failed"] == 1
    # the provenance block of every JSON summary: the hash of what was swept (the
    # resolved base config, the grid, the verify size), the versions and the timings
    from phsdesign.spec.config import config_hash
    assert js["config_hash"] == config_hash(
        {"cfg": phsdesign.load_config(base), "verify_nc": 24,
         "grid": {"design.R_c": [1, 80], "design.lqr.R": [1, 10]}})
    assert set(js["versions"]) >= {"phsdesign", "numpy", "scipy"}
    assert js["timings_s"]["sweep"] == js["wall_time_s"] > 0
    assert (out / "sweep_observer_decay_rate.png").stat().st_size > 1000
    assert (out / "sweep_margin.png").stat().st_size > 1000

    # a second run skips every point and reproduces the same table
    r2 = runner.invoke(app, args)
    assert r2.exit_code == 0, r2.output
    js2 = json.loads((out / "sweep.json").read_text())
    assert js2["counts"]["skipped"] == 4
    assert js2["config_hash"] == js["config_hash"]  # the same sweep
    rows2 = _read_csv(out / "sweep.csv")
    strip = [{k: v for k, v in x.items() if k != "wall_time_s"} for x in rows]
    strip2 = [{k: v for k, v in x.items() if k != "wall_time_s"} for x in rows2]
    assert strip == strip2
    # --force redoes them
    r3 = runner.invoke(app, [*args, "--force"])
    assert r3.exit_code == 0
    assert json.loads((out / "sweep.json").read_text())["counts"]["skipped"] == 0


def test_interrupted_sweep_resumes(tmp_path):
    """Points already on disk are not recomputed; the missing ones are."""
    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    spec = sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0, 2.0, 4.0]})
    out = tmp_path / "o"
    first = sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0, 2.0]})
    sweep_mod.run_sweep(first, out, jobs=1, progress=False)
    res = sweep_mod.run_sweep(spec, out, jobs=1, progress=False)
    assert [r["skipped"] for r in res.rows] == [True, True, False]
    assert all(r["status"] == "ok" for r in res.rows)


def test_a_resume_redoes_the_points_of_older_code(tmp_path, monkeypatch):
    """A stored point is reused only when the code that wrote it is this code (its stamp):
    a point without one (before the stamp) or of another point format is redone, and
    what is redone is what a fresh run gives; a new format redoes every point."""
    from phsdesign.batch import executor

    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    spec = sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0, 2.0, 4.0]})
    out = tmp_path / "o"
    first = sweep_mod.run_sweep(spec, out, jobs=1, progress=False)
    stored = {r["config_hash"]: out / "points" / f"{r['config_hash']}.json"
              for r in first.rows}
    assert all(json.loads(f.read_text())["code"] == executor.point_stamp()
               for f in stored.values())
    h0, h1, _ = (r["config_hash"] for r in first.rows)
    old = json.loads(stored[h0].read_text())
    del old["code"]  # as stored before the stamp
    old["alpha"] = -1.0  # a number the current code would not give
    stored[h0].write_text(json.dumps(old))
    other = json.loads(stored[h1].read_text())
    other["code"] = {**other["code"], "point_format": executor.POINT_FORMAT - 1}
    stored[h1].write_text(json.dumps(other))
    again = sweep_mod.run_sweep(spec, out, jobs=1, progress=False)
    assert [r["skipped"] for r in again.rows] == [False, False, True]
    assert again.rows[0]["alpha"] == first.rows[0]["alpha"] == 1.0
    for a, b in zip(first.rows, again.rows, strict=True):
        assert a["min_eig_Qc"] == b["min_eig_Qc"]
    monkeypatch.setattr(executor, "POINT_FORMAT", executor.POINT_FORMAT + 1)
    bumped = sweep_mod.run_sweep(spec, out, jobs=1, progress=False)
    assert not any(r["skipped"] for r in bumped.rows)
    assert all(json.loads(f.read_text())["code"]["point_format"] == executor.POINT_FORMAT
               for f in stored.values())


def test_bad_point_does_not_lose_others(tmp_path):
    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    # n_c = 10 is not a multiple of 4: that point is invalid, the other is designed
    spec = sweep_mod.SweepSpec(config=base, grid={"plant.n_c": [10, 16]})
    res = sweep_mod.run_sweep(spec, tmp_path / "o", jobs=1, progress=False)
    assert res.rows[0]["status"] == "invalid" and "plant.n_c" in res.rows[0]["reason"]
    assert res.rows[1]["status"] == "ok"


def test_unknown_grid_key_is_bad_input(tmp_path):
    r = CliRunner().invoke(app, ["sweep", str(BEAM), "--grid", "design.R_cc=1,2",
                                 "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "design.R_cc" in r.output and "Traceback" not in r.output


def test_sweep_file_loads():
    spec = sweep_mod.load_sweep_file(CONFIGS / "sweeps" / "beam_rc.yaml")
    assert spec.config == (CONFIGS / "beam.yaml").resolve()
    assert len(spec.points()) == np.prod([len(v) for v in spec.grid.values()])


def test_dask_executor_matches_process(tmp_path):
    import dask.distributed  # noqa: F401  (in the test extra: a missing one must fail)
    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    spec = sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0, 80.0],
                                                  "design.lqr.R": [10.0]})
    a = sweep_mod.run_sweep(spec, tmp_path / "p", jobs=2, progress=False)
    b = sweep_mod.run_sweep(spec, tmp_path / "d", jobs=2, executor="dask", progress=False)
    keys = ["status", "alpha", "min_eig_Qc", "abscissa_A_LC", "riccati_residual"]
    for ra, rb in zip(a.rows, b.rows, strict=True):
        assert ra["params"] == rb["params"]
        for k in keys:
            assert ra.get(k) == rb.get(k), k


def test_grid_values_read_as_yaml_1_2_numbers():
    grid = sweep_mod.parse_grid(["design.R_c=1e-1,2.0e-1,auto", "plant.n_c=40,80"])
    assert grid == {"design.R_c": [0.1, 0.2, "auto"], "plant.n_c": [40, 80]}


def test_results_outside_the_design_folder_get_its_config(tmp_path):
    """verify --out elsewhere writes the resolved config next to its results."""
    from phsdesign import files as io
    from phsdesign.analysis import verify as V

    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    cfg = phsdesign.load_config(base)
    d = phsdesign.design(cfg)
    io.write_design(d, tmp_path / "d", plot=False, update_latest=False)
    V.write_result(V.verify(tmp_path / "d", 24), tmp_path / "v", plot=False)
    assert phsdesign.load_config(tmp_path / "v" / "config.yaml") == phsdesign.load_config(
        tmp_path / "d" / "config.yaml")


def _lost_results(n_done, started=None):
    """A run_tasks whose first ``n_done`` tasks finish (each stores its point, as in a
    worker) but whose results never reach the caller before the Ctrl-C: what happens
    under load when the workers are terminated before the parent collected them.
    ``started``: the executor's record of the running tasks ([]: it lost them)."""
    from phsdesign.batch.executor import Interrupted

    def run_tasks(func, args, **kw):
        for a in args[:n_done]:
            func(*a)
        raise Interrupted([None] * len(args), [], started)
    return run_tasks


@pytest.mark.parametrize("force, started", [(False, None), (True, None), (False, [])])
def test_interrupted_sweep_lists_points_stored_but_not_collected(tmp_path, monkeypatch,
                                                                  force, started):
    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    out = tmp_path / "o"
    spec = sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0, 2.0, 4.0]})
    if force:  # stale points of an earlier run of all three: not this run's results
        sweep_mod.run_sweep(spec, out, jobs=1, progress=False)
        for p in (out / "points").glob("*.json"):
            os.utime(p, (1e9, 1e9))
    monkeypatch.setattr(sweep_mod, "run_tasks", _lost_results(2, started))
    with pytest.raises(KeyboardInterrupt):
        sweep_mod.run_sweep(spec, out, jobs=1, progress=False, force=force)
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    js = json.loads((out / "sweep.json").read_text())
    assert js["complete"] is False
    assert [float(r["design.R_c"]) for r in rows] == [1.0, 2.0]  # the two that ran
    assert [p["skipped"] for p in js["points"]] == [False, False]
    assert all(r["status"] == "ok" for r in rows)


def test_interrupted_sweep_keeps_this_runs_errors_and_marks_resumed_points(tmp_path,
                                                                           monkeypatch):
    """Read back after a Ctrl-C: a point that this run recorded as an error is listed
    as the collected row would be; a point stored by an earlier run (what a resume
    reads) is listed as skipped."""
    base = tmp_path / "b.yaml"
    base.write_text(BEAM.read_text().replace("n_c: 80", f"n_c: {NC}"))
    out = tmp_path / "o"
    sweep_mod.run_sweep(sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0]}),
                        out, jobs=1, progress=False)
    real = sweep_mod._evaluate

    def evaluate(cfg, verify_nc):
        if cfg["design"]["R_c"] == 2.0:
            raise RuntimeError("a numerical library failed")
        return real(cfg, verify_nc)

    monkeypatch.setattr(sweep_mod, "_evaluate", evaluate)
    monkeypatch.setattr(sweep_mod, "run_tasks", _lost_results(2))
    spec = sweep_mod.SweepSpec(config=base, grid={"design.R_c": [1.0, 2.0, 4.0]})
    with pytest.raises(KeyboardInterrupt):
        sweep_mod.run_sweep(spec, out, jobs=1, progress=False)
    js = json.loads((out / "sweep.json").read_text())
    assert [p["params"]["design.R_c"] for p in js["points"]] == [1.0, 2.0]
    assert [p["status"] for p in js["points"]] == ["ok", "error"]
    assert [p["skipped"] for p in js["points"]] == [True, False]


def test_written_since_compares_the_file_systems_records_not_clocks(tmp_path):
    from phsdesign.batch.executor import snapshot, written_since
    from phsdesign.files import save_json

    old, kept = tmp_path / "old.json", tmp_path / "kept.json"
    save_json(old, {"a": 1})
    save_json(kept, {"b": 1})
    st = old.stat()
    before = snapshot(tmp_path)
    save_json(old, {"a": 2})  # an atomic rewrite: a new inode
    os.utime(old, ns=(st.st_atime_ns, st.st_mtime_ns))  # a clock that did not move
    new = tmp_path / "new.json"
    save_json(new, {"c": 1})
    os.utime(new, (1e9, 1e9))  # a clock far behind
    assert written_since(old, before) and written_since(new, before)
    assert not written_since(kept, before)
    assert not written_since(tmp_path / "absent.json", before)


def test_only_the_started_tasks_are_read_back():
    from phsdesign.batch.executor import Interrupted, recovered

    assert recovered(Interrupted([1, None, None, None], [0], started=[1, 2])) == [1, 2]
    assert recovered(Interrupted([1, None, 3, None], [0, 2], started=None)) == [1, 3]
    assert recovered(Interrupted([1, 2, None], [0, 1], started=[1])) == []
