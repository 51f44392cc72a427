"""Batch parameter sweeps: a grid of config overrides -> design (+ verify) per point.

Each point is a resolved config (base config + dotted overrides such as
``design.R_c=2``). Points run in parallel processes (or on a Dask cluster); a failed
point (bad input, inadmissible alpha, non-positive Q_c, unstable verification) is
recorded with its reason and does not stop the sweep. Every finished point is written
at once to ``points/<config hash>.json``, so an interrupted sweep resumes: a re-run
skips points whose result exists for the same resolved config hash (``force`` redoes
them).

Ctrl-C (SIGINT) stops the sweep at once (:mod:`phsdesign.batch.executor`: pending points
cancelled, running workers terminated): sweep.csv and sweep.json are written with the
points that finished (one whose row had not reached this process yet is read back from
``points/``: those the executor had started, and any other this run wrote), and only
those, with ``"complete": false`` in sweep.json (no heat
maps; stale ones are removed), and the KeyboardInterrupt goes on (the CLI exits 130).
A re-run resumes from ``points/``.
"""

from __future__ import annotations

import csv
import io as _io
import itertools
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..errors import AssumptionError, ConfigError, SolverError
from ..paths import check_path
from ..spec import config as config_mod
from .executor import (
    Interrupted,
    is_current,
    point_stamp,
    recovered,
    run_tasks,
    snapshot,
    written_since,
)

SWEEP_FILE_KEYS = ("config", "grid", "verify_nc", "name")
CSV_FIELDS = ("status", "reason", "alpha", "riccati_residual", "min_eig_Qc", "abscissa_A_BK",
              "abscissa_A_LC", "observer_decay_rate", "verify_nc", "verdict", "stable",
              "closed_loop_max_real", "noise_floor", "margin", "wall_time_s", "config_hash")


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep: a base config file, grids of values per dotted key, verify size."""

    config: Path
    grid: dict  # dotted key -> list of values (ordered)
    verify_nc: int | None = None
    name: str | None = None

    @property
    def keys(self) -> list[str]:
        return list(self.grid)

    def points(self) -> list[dict]:
        """The Cartesian product of the grids, in order (first key slowest)."""
        vals = [self.grid[k] for k in self.keys]
        return [dict(zip(self.keys, combo, strict=True)) for combo in itertools.product(*vals)]


def parse_grid(items) -> dict:
    """``["design.R_c=0.5,1,2", ...]`` -> {"design.R_c": [0.5, 1, 2]} (values as YAML)."""
    grid = {}
    for it in items:
        if "=" not in it:
            raise ConfigError(f"--grid {it!r}", "KEY=V1,V2,... with a dotted config key", it)
        key, _, raw = it.partition("=")
        key = key.strip()
        vals = []
        for v in raw.split(","):
            v = v.strip()
            if not v:
                raise ConfigError(f"--grid {key}", "a comma-separated list of values", raw)
            try:
                vals.append(config_mod.safe_load(v))
            except yaml.YAMLError as exc:
                raise ConfigError(f"--grid {key}", "YAML values", f"{v[:40]!r}: "
                                  f"{str(exc).splitlines()[0]}") from None
        if key in grid:
            raise ConfigError(f"--grid {key}", "each key once", "a repeated key")
        grid[key] = vals
    return grid


def is_sweep_file(path) -> bool:
    """A YAML whose top level is a sweep description (has ``grid`` and ``config``)."""
    try:
        data = config_mod.read_yaml(path)
    except ConfigError:
        return False
    return "grid" in data and "config" in data


def load_sweep_file(path) -> SweepSpec:
    """configs/sweeps/*.yaml: {config: ../beam.yaml, grid: {key: [values]}, verify_nc: N}."""
    path = Path(path)
    data = config_mod.read_yaml(path)
    for k in data:
        if k not in SWEEP_FILE_KEYS:
            raise ConfigError(f"{path}: {k}", f"one of the sweep keys {list(SWEEP_FILE_KEYS)}",
                              f"unknown key {k!r}", hint=config_mod._suggest(k, SWEEP_FILE_KEYS))
    if "config" not in data:
        raise ConfigError(f"{path}: config", "the base config file of the sweep", "no key")
    cfg_text = data["config"]
    if not isinstance(cfg_text, str) or not cfg_text.strip():
        raise ConfigError(f"{path}: config", "a path to a config YAML",
                          f"{config_mod._type_name(cfg_text)} {cfg_text!r}")
    # before any file-system call: a component over NAME_MAX is bad input (ENAMETOOLONG)
    check_path(cfg_text, f"{path}: config")
    cfgp = Path(cfg_text)
    if not cfgp.is_absolute():
        cfgp = check_path(path.parent / cfgp, f"{path}: config").resolve()
    grid = data.get("grid")
    if not isinstance(grid, dict) or not grid:
        raise ConfigError(f"{path}: grid", "a mapping {dotted.key: [values]}", repr(grid))
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise ConfigError(f"{path}: grid.{k}", "a non-empty list of values", repr(v))
    vn = data.get("verify_nc")
    if vn is not None and (isinstance(vn, bool) or not isinstance(vn, int) or vn <= 0):
        raise ConfigError(f"{path}: verify_nc", "a positive integer", repr(vn))
    return SweepSpec(config=cfgp, grid=dict(grid), verify_nc=vn, name=data.get("name"))


def validate_grid_keys(spec: SweepSpec):
    """Each grid key must be a valid config path: resolve the first value of every key."""
    for k, vals in spec.grid.items():
        try:
            config_mod.load_config(spec.config, [(k.split("."), vals[0])])
        except ConfigError as exc:
            if "unknown key" in str(exc):
                raise ConfigError(f"--grid {k}", "a valid dotted config key", str(exc)) from None


# ------------------------------------------------------------------ one point
def _point_hash(cfg, verify_nc) -> str:
    return config_mod.config_hash({"cfg": cfg, "verify_nc": verify_nc})


def _read_row(target: Path, errors: bool = False) -> dict | None:
    """The row stored at ``target``, or None: none, unreadable, written by older code
    (:func:`~phsdesign.batch.executor.is_current`), or (unless ``errors``) an unexpected
    error, which a resume redoes (it may be transient: memory, a killed worker; a failed
    assumption or an invalid point is a result and is kept)."""
    import json

    try:
        old = json.loads(target.read_text())
        if is_current(old) and (errors or old.get("status") != "error"):
            return old
    except (OSError, ValueError):
        pass
    return None


def _finished_row(config_path, overrides: dict, verify_nc, points_dir, force: bool,
                  before: dict) -> dict | None:
    """The row of a point a worker finished and stored (read back from ``points_dir``),
    or None. ``before``: the points before the run (:func:`~phsdesign.batch.executor.
    snapshot`). A row this run wrote is listed as it is, an error too; one from before
    is what a resume reads (``skipped``; not with ``force``)."""
    try:
        cfg = config_mod.load_config(config_path, [(k.split("."), v)
                                                   for k, v in overrides.items()])
    except ConfigError:
        return None
    target = Path(points_dir) / f"{_point_hash(cfg, verify_nc)}.json"
    if written_since(target, before):
        return _read_row(target, errors=True)
    if force:
        return None
    row = _read_row(target)
    if row is not None:
        row["skipped"] = True
    return row


def _this_runs_points(rows: list, pts: list, points_dir, before: dict) -> None:
    """Fill ``rows`` (None: not collected) with the points this run wrote to
    ``points_dir`` (new or replaced since ``before``) and that no row holds yet, placed
    by their grid parameters: what the executor's record of the started tasks may
    miss. Reads only this run's files; no config is loaded."""
    have = {r.get("config_hash") for r in rows if r is not None}
    slot = {_params_key(p): i for i, p in enumerate(pts)}
    for name, record in sorted(snapshot(points_dir).items()):
        if not name.endswith(".json") or before.get(name) == record:  # not this run's
            continue
        row = _read_row(Path(points_dir) / name, errors=True)
        if row is None or row.get("config_hash") in have:
            continue
        i = slot.get(_params_key(row.get("params") or {}))
        if i is not None and rows[i] is None:
            rows[i] = row


def _params_key(params: dict) -> str:
    import json

    return json.dumps(params, sort_keys=True, default=str)


def run_point(config_path: str, overrides: dict, verify_nc, points_dir: str,
              force: bool = False) -> dict:
    """Design (and verify) one grid point; never raises for a failed point.

    Returns the row: the parameters, status (``ok``, ``unstable``, ``failed``,
    ``invalid``, ``error``), reason, metrics, wall time, config hash and ``skipped`` when
    the result was read back from ``points_dir``.
    """
    from .. import files as io

    t0 = time.perf_counter()
    row = {"params": dict(overrides)}
    try:
        cfg = config_mod.load_config(config_path, [(k.split("."), v)
                                                   for k, v in overrides.items()])
    except ConfigError as exc:
        row.update(status="invalid", reason=str(exc), wall_time_s=time.perf_counter() - t0)
        return row
    h = _point_hash(cfg, verify_nc)
    target = Path(points_dir) / f"{h}.json"
    if not force and (old := _read_row(target)) is not None:
        old["skipped"] = True
        return old
    row["config_hash"] = h
    try:
        row.update(_evaluate(cfg, verify_nc))
    except (AssumptionError, SolverError) as exc:
        row.update(status="failed", reason=str(exc))
        if "Assumption Rc" in str(exc) or "no positive definite Q_c" in str(exc):
            row["inadmissible_alpha"] = True
    except ConfigError as exc:
        row.update(status="invalid", reason=str(exc))
    except Exception as exc:  # a bug or a numerical library error: record, go on
        row.update(status="error", reason=f"{type(exc).__name__}: {exc}")
    row["wall_time_s"] = time.perf_counter() - t0
    row["skipped"] = False
    row["code"] = point_stamp()
    io.save_point(target.parent.parent, target, row)  # not during a swap of the folder
    return row


def _evaluate(cfg, verify_nc) -> dict:
    from ..synthesis.pipeline import design

    d = design(cfg)
    s = d.summary()
    out = {
        "status": "ok", "reason": "",
        "alpha": d.alpha,
        "riccati_residual": s["riccati"]["relative_residual"],
        "min_eig_Qc": s["riccati"]["min_eig_Qc"],
        "abscissa_A_BK": s["spectral_abscissa"]["A_BK"],
        "abscissa_A_LC": s["spectral_abscissa"]["A_LC"],
        "observer_decay_rate": -s["spectral_abscissa"]["A_LC"],
    }
    if verify_nc:
        out.update(_verify(d, verify_nc))
    return out


def _verify(d, n) -> dict:
    from ..analysis.verify import verify

    r = verify(d, n)
    out = {"verify_nc": n, "verdict": r.verdict, "stable": bool(r.stable),
           "closed_loop_max_real": r.loop.max_real, "noise_floor": r.loop.noise_floor,
           "margin": -r.loop.max_real}
    if not r.stable:
        out.update(status="unstable", reason=f"closed loop unstable at n = {n}: {r.verdict}")
    return out


# ------------------------------------------------------------------ the sweep
@dataclass
class SweepResult:
    spec: SweepSpec
    rows: list = field(default_factory=list)
    wall_time_s: float = 0.0
    #: False after Ctrl-C: ``rows`` are the points that finished, in grid order
    complete: bool = True

    @property
    def counts(self) -> dict:
        c = {}
        for r in self.rows:
            c[r["status"]] = c.get(r["status"], 0) + 1
        c["skipped"] = sum(bool(r.get("skipped")) for r in self.rows)
        return c


def _dense_point(base_cfg: dict, point: dict) -> bool:
    """The point's plant is of a dense family (spectral, consistent mass); a point whose
    overrides do not resolve is judged by the base config (it fails on its own)."""
    keys = [k for k in point if k.startswith("plant.discretization")]
    if not keys:
        return config_mod.dense_discretization(base_cfg["plant"])
    try:
        cfg = config_mod.apply_overrides(base_cfg, [(k.split("."), point[k]) for k in keys])
    except ConfigError:  # the point reports its own error when it runs
        return config_mod.dense_discretization(base_cfg["plant"])
    return config_mod.dense_discretization(cfg["plant"])


def estimate(spec: SweepSpec, jobs: int | None = None):
    """:class:`~phsdesign.limits.Estimate` of the sweep: a design (and a dense or sparse
    verification) per point, ``jobs`` at a time. Refuses more than MAX_POINTS points."""
    from .. import limits
    from ..analysis.verify import DENSE_MAX
    from .executor import check_jobs

    n_points = 1
    for vals in spec.grid.values():
        n_points *= max(len(vals), 1)
    limits.check_count(n_points, limits.MAX_POINTS, "--grid", "grid points")
    base_cfg = config_mod.load_config(spec.config)
    base = base_cfg["plant"]["n_c"]
    if spec.verify_nc:  # a size no point can verify is refused now, not at every point
        config_mod.check_plant_size(base_cfg["plant"], spec.verify_nc, "--verify-nc")
    worst = None
    for p in spec.points():
        n = p.get("plant.n_c", base)
        n = n if isinstance(n, int) and not isinstance(n, bool) and n > 0 else base
        e = limits.design(n)
        if spec.verify_nc:
            N = spec.verify_nc + n
            dense_plant = _dense_point(base_cfg, p)
            e = e + limits.closed_loop(N, dense=dense_plant or N <= DENSE_MAX)
            e = e + limits.plant_assembly(spec.verify_nc, dense_plant)
        worst = e if worst is None or e.seconds > worst.seconds else worst
    return limits.repeat(worst, n_points, check_jobs(jobs))


def run_sweep(spec: SweepSpec, out, jobs: int | None = None, force: bool = False,
              executor: str = "process", scheduler: str | None = None,
              progress=None) -> SweepResult:
    """Run every grid point of ``spec`` and write sweep.csv, sweep.json and plots to ``out``.

    ``executor``: ``process`` (concurrent.futures, ``jobs`` processes, default the number
    of cores) or ``dask`` (an existing cluster at ``scheduler``, or a LocalCluster).
    """
    from .. import files as io

    out = Path(out)
    validate_grid_keys(spec)  # before anything is written
    points_dir = io.make_subfolder(out / "points")
    pts = spec.points()
    args = [(str(spec.config), p, spec.verify_nc, str(points_dir), force) for p in pts]
    t0 = time.perf_counter()
    tick = progress if callable(progress) else None  # tick(number done)
    before = snapshot(points_dir)  # which points this run writes
    try:
        rows = run_tasks(run_point, args, jobs=jobs, executor=executor,
                         scheduler=scheduler, progress=tick)
    except Interrupted as exc:
        # a point a worker finished and stored, whose row had not reached this process
        # yet (its worker then terminated), is read back from points/ (under load that
        # can be every running one); with --force only points this run wrote
        rows = list(exc.partial)
        for i in recovered(exc):
            rows[i] = _finished_row(*args[i], before)
        _this_runs_points(rows, pts, points_dir, before)
        res = SweepResult(spec=spec, rows=[r for r in rows if r is not None],
                          wall_time_s=time.perf_counter() - t0, complete=False)
        write_outputs(res, out, heatmaps=False)
        exc.result = res
        raise
    res = SweepResult(spec=spec, rows=rows, wall_time_s=time.perf_counter() - t0)
    write_outputs(res, out)
    return res


def sweep_identity(base: dict, spec: SweepSpec) -> dict:
    """What sweep.json's ``config_hash`` hashes: the resolved base config, the grid and
    the verify size (each point's own hash is in its row)."""
    return {"cfg": base, "grid": spec.grid, "verify_nc": spec.verify_nc}


def write_outputs(res: SweepResult, out: Path, heatmaps: bool = True):
    """sweep.csv, sweep.json and (``heatmaps``) the heat maps; without them, heat maps of an
    earlier run are removed (they would not match the table)."""
    from .. import files as io

    keys = res.spec.keys
    buf = _io.StringIO()
    w = csv.writer(buf)
    w.writerow(keys + list(CSV_FIELDS))
    for r in res.rows:
        w.writerow([r["params"].get(k) for k in keys] + [_fmt(r.get(f)) for f in CSV_FIELDS])
    base = config_mod.load_config(res.spec.config)
    summary = {"config": str(res.spec.config), "grid": res.spec.grid,
               "verify_nc": res.spec.verify_nc, "complete": res.complete,
               "points_total": len(res.spec.points()), "counts": res.counts,
               "wall_time_s": res.wall_time_s,
               **io.provenance(sweep_identity(base, res.spec),
                               {"sweep": res.wall_time_s}),
               "points": res.rows}
    with io.ResultSet(out) as rs:  # one unit (points/ is kept as it is)
        st = rs.stage
        io.atomic_write_text(st / "sweep.csv", buf.getvalue())
        io.save_json(st / "sweep.json", summary)
        # beside a design's config.yaml (sweep --out <a design>), the sweep's goes to
        # sweep_config.yaml when it differs: the design stays loadable
        io.save_config_beside(st, base, "sweep")
        for metric in ("margin", "observer_decay_rate"):
            (st / f"sweep_{metric}.png").unlink(missing_ok=True)
        if heatmaps and len([k for k in keys if len(res.spec.grid[k]) > 1]) >= 1:
            from .. import plots

            for metric in ("margin", "observer_decay_rate"):
                if metric == "margin" and not res.spec.verify_nc:
                    continue
                fig = plots.sweep_heatmap(res, metric)
                io.save_figure(fig, st / f"sweep_{metric}.png")


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return v
