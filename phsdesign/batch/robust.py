"""``phsdesign robust``: Monte-Carlo over uncertain physical parameters, in parallel,
resumable (the sampling and the evaluation of one sample are
:mod:`phsdesign.analysis.robust`).

Every finished sample is stored at once in ``points/<key>.json``, the key a hash of
everything that decides it (the controllers, the plant config, the spread, profile,
seed, sample index, size, damping and simulation flag). A re-run with more samples
reuses the ones already done.

Ctrl-C (SIGINT) stops the run at once (:mod:`phsdesign.batch.executor`: pending samples
cancelled, running workers terminated); the samples that finished are in ``points/``
(each written when it finished; one whose result had not reached this process yet is
read back from there) and, when there is at least one, in robust.csv and
robust.json (``"complete": false``, ``samples_done``; no robust.png, a stale one is
removed); then the KeyboardInterrupt goes on (the CLI exits 130). A re-run resumes.
"""

from __future__ import annotations

import csv
import hashlib
import io as _io
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis import robust as R
from ..errors import ConfigError
from ..spec import config as config_mod
from .executor import (
    Interrupted,
    is_current,
    point_stamp,
    run_tasks,
    snapshot,
    written_since,
)


def _fingerprint(ctrl) -> str:
    h = hashlib.sha256()
    for k in ("Ac", "By", "Br", "Cc", "Dc", "Dr"):
        h.update(np.ascontiguousarray(getattr(ctrl, k)).tobytes())
    h.update(repr(ctrl.dt).encode())
    return h.hexdigest()[:16]


def _key(fprints, cfg, spec: R.RobustSpec, i: int) -> str:
    payload = {"controllers": fprints, "cfg": config_mod.config_hash(cfg),
               **spec.summary(), "samples": None, "sample": int(i)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()
                          ).hexdigest()[:20]


def _task(cfg, spec, i, controllers, design_cfg, points_dir, key, force, expect=None):
    """One sample (a module-level function: it is pickled for the workers). The design
    model, when there is one, is rebuilt from its config (``design_cfg``): plant objects
    hold callables and do not pickle."""
    target = Path(points_dir) / f"{key}.json"
    if not force and (done := _read_point(target)) is not None:
        return done
    from .. import files as io

    sample = R.draw(cfg, spec, i)
    design_model = config_mod.build_plant(design_cfg) if design_cfg is not None else None
    rows = R.evaluate(cfg, sample, controllers, spec, design_model)
    res = {"sample": {k: v for k, v in sample.items() if k != "overrides"}, "rows": rows,
           "code": point_stamp()}
    io.save_point(target.parent.parent, target, res, expect)  # not into a re-design
    return res


def _read_point(target: Path) -> dict | None:
    """The sample stored at ``target``, or None: none, unreadable, or written by older
    code (:func:`~phsdesign.batch.executor.is_current`: a settling time of the old rule,
    say, or max Re z of a sampled-data loop as its abscissa from before rows had a
    domain): redone."""
    try:
        done = json.loads(target.read_text())
        if is_current(done) and isinstance(done["rows"], list):
            return done
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None


@dataclass
class RobustResult:
    spec: R.RobustSpec
    samples: list
    rows: list
    labels: list
    config: dict
    controller: dict
    timings: dict = field(default_factory=dict)
    #: False after Ctrl-C: ``samples`` and ``rows`` are those of the finished samples
    complete: bool = True

    def stats(self, label: str) -> dict:
        rs = [r for r in self.rows if r["controller"] == label]
        if not rs:
            return {}
        a = np.array([r["abscissa"] for r in rs])
        k = int(np.argmax(a))
        out = {"domain": rs[0].get("domain", "continuous"),
               "fraction_stable": float(np.mean([r["stable"] for r in rs])),
               "worst_abscissa": float(a[k]), "worst_sample": int(rs[k]["sample"]),
               "abscissa_quantiles": dict(zip(("q05", "q50", "q95"),
                                              np.quantile(a, [0.05, 0.5, 0.95]).tolist(),
                                              strict=True)),
               "certificate_holds_fraction": None if rs[0]["certificate_holds"] is None
               else float(np.mean([bool(r["certificate_holds"]) for r in rs]))}
        if out["domain"] == "discrete":  # the verdict's own number: the spectral radius
            rho = np.array([r["spectral_radius"] for r in rs], dtype=float)
            out.update({"worst_spectral_radius": float(rho[k]),
                        "spectral_radius_quantiles": dict(zip(
                            ("q05", "q50", "q95"),
                            np.quantile(rho, [0.05, 0.5, 0.95]).tolist(), strict=True))})
        if any("settling_time_2pct" in r for r in rs):  # simulated: the settling
            # quantiles below are over the settled samples; this says how many those are
            out["settled_fraction"] = float(np.mean(
                [r.get("settling_time_2pct") is not None for r in rs]))
        for m in ("final_tip_displacement", "settling_time_2pct", "peak_observer_error"):
            v = np.array([r[m] for r in rs if r.get(m) is not None], dtype=float)
            if v.size:
                out[f"{m}_quantiles"] = dict(zip(("q05", "q50", "q95"),
                                                 np.quantile(v, [0.05, 0.5, 0.95]).tolist(),
                                                 strict=True))
        return out

    def influential(self) -> tuple[str | None, float]:
        label = "lqg" if "lqg" in self.labels else self.labels[0]
        return R.influence(self.rows, self.samples, label)

    def summary(self) -> dict:
        name, score = self.influential()
        return {**self.spec.summary(), "complete": self.complete,
                "samples_done": len(self.samples), "controller": self.controller,
                "controllers": list(self.labels),
                **{lb: self.stats(lb) for lb in self.labels},
                "most_influential_factor": name, "influence_correlation": score,
                "timings_s": dict(self.timings)}


def run_robust(source, spec: R.RobustSpec, out, baseline=None, config=None, overrides=(),
               jobs=None, executor="process", scheduler=None, force=False,
               progress=None) -> RobustResult:
    """Every sample of ``spec`` for the source's controller (and the baseline), with
    resume (:func:`write_robust` writes the result). On Ctrl-C, the samples that finished
    are written at once (module docstring) and the KeyboardInterrupt
    (:class:`~phsdesign.batch.executor.Interrupted`, its ``result`` the partial
    RobustResult) is raised again."""
    from .. import files as io
    from ..analysis.verify import baseline_controller, check_size, plant_config
    from ..controller import check_ports
    from ..files import as_source

    t0 = time.perf_counter()
    src = as_source(source)
    cfg = plant_config(src, config, overrides)
    ctrl = src.controller
    check_ports(ctrl, config_mod.plant_ports(cfg["plant"]), "--config" if config else "plant")
    spec = R.RobustSpec(**{**spec.__dict__, "n_c": check_size(cfg, spec.n_c, "--nc")})
    label = "spr" if ctrl.ph is not None else "controller"
    controllers = {label: ctrl}
    if baseline is not None:
        bl, _ = baseline_controller(src, cfg, baseline)
        controllers["lqg" if bl.kind == "lqg" else "baseline"] = bl
    if spec.damping is not None and spec.damping[1] > config_mod.MAX_PARAMETER:
        raise ConfigError("--damping", f"retardation times at most "
                          f"{config_mod.MAX_PARAMETER:g} s (the bound of "
                          "plant.damping)", f"TAU_HI = {spec.damping[1]:g}")
    R.draw(cfg, spec, 0)  # bad damping/profile input fails here, not in a worker
    out = Path(out)
    points = io.make_subfolder(out / "points")
    fps = {k: _fingerprint(c) for k, c in controllers.items()}
    design_cfg = src.config if src.design_model is not None else None
    # into a design folder this command loaded: points only while it is still that design
    expect = io._LOADED.get(str(out.resolve()), (None, None))[1]
    keys = [_key(fps, cfg, spec, i) for i in range(spec.samples)]
    args = [(cfg, spec, i, controllers, design_cfg, str(points), keys[i], force, expect)
            for i in range(spec.samples)]
    tick = progress if callable(progress) else None  # tick(number done)
    before = snapshot(points)  # which points this run writes (with --force)

    def result(res, complete=True):
        return RobustResult(spec=spec, samples=[r["sample"] for r in res],
                            rows=[row for r in res for row in r["rows"]],
                            labels=list(controllers), config=cfg, controller=ctrl.summary(),
                            timings={"wall": time.perf_counter() - t0}, complete=complete)

    try:
        res = run_tasks(_task, args, jobs=jobs, executor=executor, scheduler=scheduler,
                        progress=tick)
    except Interrupted as exc:
        # a sample a worker finished and stored, whose result had not reached this
        # process yet (its worker then terminated), is read back from its point (under
        # load that can be every running one); with --force only a point this run
        # wrote. Every missing one is looked up (one listing of points/: the keys are
        # known), not only the executor's started ones
        done = list(exc.partial)
        stored = set(snapshot(points))
        for i, r in enumerate(done):
            target = points / f"{keys[i]}.json"
            if r is None and target.name in stored and (
                    not force or written_since(target, before)):
                done[i] = _read_point(target)
        done = [r for r in done if r is not None]
        if done:
            exc.result = result(done, complete=False)
            write_robust(exc.result, out, plot=False)
        raise
    return result(res)


def csv_text(res: RobustResult) -> str:
    names = R.parameter_names(res.config)
    smooth = res.spec.profile == "smooth"
    # smooth profiles perturb the fields' coefficients; rigid bodies get a factor
    fields = R.field_parameters(res.config) if smooth else []
    factors = [nm for nm in names if nm not in fields]
    cols = ["controller", "sample"]
    if smooth:
        K = R.SMOOTH_MODES
        for nm in fields:
            cols += [f"coef_{nm}_a{k}" for k in range(K + 1)]
            cols += [f"coef_{nm}_b{k}" for k in range(1, K + 1)] + [f"coef_{nm}_u"]
    cols += [f"factor_{nm}" for nm in factors]
    taus = sorted({k for s in res.samples for k in s["taus"]})
    cols += [f"tau_{k}" for k in taus]
    discrete = any(r.get("domain") == "discrete" for r in res.rows)
    cols += ["abscissa", "noise_floor"]
    if discrete:  # the verdict's numbers for a sampled-data loop
        cols += ["spectral_radius", "radius_noise_floor"]
    cols += ["verdict", "stable", "certificate_holds"]
    metrics = ["final_tip_displacement", "settling_time_2pct", "peak_observer_error"]
    if res.spec.simulate:
        cols += metrics
    by = {s["sample"]: s for s in res.samples}
    buf = _io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in res.rows:
        s = by[r["sample"]]
        vals = [r["controller"], r["sample"]]
        for nm in fields:
            c = s["coefficients"][nm]
            vals += [f"{v:.6g}" for v in c["a"]] + [f"{v:.6g}" for v in c["b"]]
            vals += [f"{c['u']:.6g}"]
        vals += [f"{s['factors'][nm]:.8g}" for nm in factors]
        vals += [f"{s['taus'][k]:.6g}" for k in taus]
        vals += [f"{r['abscissa']:.6g}", f"{r['noise_floor']:.3g}"]
        if discrete:
            vals += ["" if r.get("spectral_radius") is None else f"{r['spectral_radius']:.10g}",
                     "" if r.get("radius_noise_floor") is None
                     else f"{r['radius_noise_floor']:.3g}"]
        vals += [r["verdict"], r["stable"],
                 "" if r["certificate_holds"] is None else r["certificate_holds"]]
        if res.spec.simulate:
            vals += ["" if r.get(m) is None else f"{r[m]:.6g}" for m in metrics]
        w.writerow(vals)
    return buf.getvalue()


def write_robust(res: RobustResult, out, plot: bool = True) -> dict:
    from .. import files as io

    def figures():
        from .. import plots

        return {"robust": plots.robust_figure(res)}

    with io.ResultSet(Path(out)) as rs:  # one unit (points/ is kept as it is)
        st = rs.stage
        if not res.complete:  # an earlier run's figure would not match the partial table
            (st / "robust.png").unlink(missing_ok=True)
        files = {"csv": io.atomic_write_text(st / "robust.csv", csv_text(res))}
        files = io.write_result_set(st, "robust", res.config, res.summary(), res.timings,
                                    files, figures if plot else None)
    return rs.final(files)
