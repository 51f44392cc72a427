"""Reproduce every figure of the paper's Sections 3-4 (``make paper``, ``phsdesign paper``).

Everything is recomputed from the shipped configs (configs/wave.yaml,
configs/beam.yaml, configs/beam_design2.yaml); nothing is read from a stored result.
Written into ``out`` (default ``results/paper/``):

- ``ClosedLoopEigenvalues2.png``: the wave equation's spillover (Example 1). The
  paper's sizes are n_c = 59 (design) and 67 (refined); the staggered grid of a
  2-variable system needs an even n_c, so 60 and 68 are used.
- ``EigenvaluesAllAREDesign1.png``, ``EigenvaluesAllAREDesign2.png``: (a) lambda(A),
  lambda(A - BK), lambda(A - LC) at n_c = 80 and (b) lambda(A_h), lambda(A_cl) at
  n = 200.
- ``DifferentDesign.png``, ``ObserverDesign.png``, ``RealVsDiscretized.png``,
  ``ErrorNorm.png``, ``EstimatedEnergies.png``, ``Deformation.png``: the simulations of
  Section 4.3.
- ``summary.md``: the paper's stated settings beside what was computed, figures linked.
- ``design1/``, ``design2/``, ``wave/``: the design, verify and simulate results
  (matrices, JSON, configs). Their figures would repeat the panels above, so they are
  not drawn again: each loop's eigenvalues are computed once and serve its panel.

``fast=True`` (``PAPER_FAST=1``) samples the simulations at dt = 1e-4 instead of 1e-5;
the method is exact at any step, so only the plots' time resolution changes.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from . import files as io
from .spec import config as config_mod

ROOT = Path(__file__).resolve().parent.parent
#: The paper's stated settings (Section 4.2; Example 1 for the wave).
PAPER = {
    "design1": {"config": "beam.yaml", "n_c": 80, "h": 0.0146, "Q_LQR": 0.8, "R_LQR": 10.0,
                "R_c": 10.0, "method": "lanzon"},
    "design2": {"config": "beam_design2.yaml", "n_c": 80, "h": 0.0146, "Q_LQR": 0.8,
                "R_LQR": 1.33, "R_c": 4.0, "method": "lanzon"},
}
WAVE = {"config": "wave.yaml", "paper_n_c": 59, "paper_refined": 67, "n_c": 60,
        "refined": 68}
VERIFY_N = 200
FAST_DT = 1e-4


def _configs_dir(configs=None) -> Path:
    return Path(configs) if configs is not None else ROOT / "configs"


def _design(cfg_path, out, overrides=()):
    from .synthesis.pipeline import design

    cfg = config_mod.load_config(cfg_path, list(overrides))
    d = design(cfg)
    io.write_design(d, out, plot=False, update_latest=False)  # its figure: panel (a)
    return d


def _wave_task(out: Path, cdir: Path) -> dict:
    """Example 1: design, verify against the LQG baseline, its figure; returns the
    summary's values (plain data: the task may run in a worker process)."""
    from . import plots
    from .analysis import verify
    from .synthesis.lqg import lqg_controller

    t0 = time.perf_counter()
    dw = _design(cdir / WAVE["config"], out / "wave",
                 [f"plant.n_c={WAVE['n_c']}", "design.riccati.method=schur"])
    vw = verify.verify(dw, WAVE["refined"], baseline="lqg")
    verify.write_result(vw, out / "wave", plot=False)  # its figure: panel (b)
    lqg, _ = lqg_controller(dw.config, dw.plant, dw.K)
    L_lqg = lqg.By
    P = dw.plant
    eA, eAK = dw.eigenvalues["A"], dw.eigenvalues["A_BK"]  # computed by the design
    panels = [
        (f"(a) LQG observer design, n_c = {P.n}",
         {"A": eA, "A_BK": eAK, "A_LC": np.linalg.eigvals(P.A - L_lqg @ P.C)}),
        (f"(b) LQG on the refined model n = {vw.n_c}: {vw.baseline.verdict}\n"
         f"max Re = {vw.baseline.max_real:.3g}",
         {"A_h": vw.eig_plant, "A_cl": vw.baseline.spectrum.eig}),
        (f"(a) SPR-PH design (Prop:Main), n_c = {P.n}, R_c = {dw.alpha:g} I",
         {"A": eA, "A_BK": eAK, "A_LC": dw.eigenvalues["A_LC"]}),
        (f"(b) SPR-PH on the refined model n = {vw.n_c}: {vw.verdict}\n"
         f"max Re = {vw.loop.max_real:.3g}",
         {"A_h": vw.eig_plant, "A_cl": vw.loop.spectrum.eig}),
    ]
    fig = io.save_figure(plots.eigenvalue_panels(
        panels, "Wave equation (Example 1): spillover of the LQG design, cured by the "
                "SPR-PH design"), out / "ClosedLoopEigenvalues2.png")
    lq = dw.config["design"]["lqr"]
    values = {"n_c": dw.plant.n, "refined": vw.n_c, "alpha": dw.alpha, "Q": lq["Q"],
              "R": lq["R"], "verdict": vw.verdict, "max_real": vw.loop.max_real,
              "baseline_verdict": vw.baseline.verdict,
              "baseline_max_real": vw.baseline.max_real}
    return {"key": "wave", "values": values, "figures": {"ClosedLoopEigenvalues2": fig},
            "sim": None, "seconds": time.perf_counter() - t0,
            "config_hash": config_mod.config_hash(dw.config)}


def _beam_task(key: str, out: Path, cdir: Path, fast: bool) -> dict:
    """One beam design of Section 4.2: design, verify, its eigenvalue figure, the
    simulation of Section 4.3 (and for design 2 the deformation run and figure; for
    design 1 the figures of its simulation alone). Returns the summary's cells, the
    figures and the simulation (for the figures that compare both designs)."""
    from . import plots
    from .analysis import simulate as sim
    from .analysis import verify

    t0 = time.perf_counter()
    ps = PAPER[key]
    d = _design(cdir / ps["config"], out / key,
                [f"design.riccati.method={ps['method']}", "design.riccati.cross_check=schur"])
    v = verify.verify(d, VERIFY_N, baseline="lqg")
    verify.write_result(v, out / key, plot=False)  # its figure: panel (b)
    P = d.plant
    num = key[-1]
    panels = [
        (f"(a) design {num}: n_c = {P.n}, R_LQR = {ps['R_LQR']:g} I, R_c = {d.alpha:g} I",
         d.eigenvalues),
        (f"(b) closed loop on n = {v.n_c}: {v.verdict}, max Re = {v.loop.max_real:.3g}",
         {"A_h": v.eig_plant, "A_cl": v.loop.spectrum.eig}),
    ]
    figs = {}
    name = f"EigenvaluesAllAREDesign{num}"
    figs[name] = io.save_figure(plots.eigenvalue_panels(
        panels, f"Timoshenko beam, design {num}"), out / f"{name}.png")
    dt = FAST_DT if fast else None
    s = sim.simulate(d, sim.scenario(d.config, dt=dt), energy_balance=False)
    sim.write_simulation(s, out / key, d.config, plot=False)
    if key == "design1":
        figs["ErrorNorm"] = io.save_figure(plots.error_norm(s), out / "ErrorNorm.png")
        figs["EstimatedEnergies"] = io.save_figure(plots.energies(s),
                                                   out / "EstimatedEnergies.png")
    if key == "design2":
        s_def = sim.simulate(d, sim.scenario(d.config, deformation=True, dt=dt),
                             energy_balance=False)
        sim.write_simulation(s_def, out / key, d.config, plot=False)
        figs["Deformation"] = io.save_figure(plots.deformation(s_def),
                                             out / "Deformation.png")
    return {"key": key, "values": _beam_cells(d, v, s), "figures": figs, "sim": s,
            "seconds": time.perf_counter() - t0,
            "config_hash": config_mod.config_hash(d.config)}


def _task(kind: str, *a):
    """Module-level entry of the worker processes (it is pickled by name)."""
    return _wave_task(*a) if kind == "wave" else _beam_task(kind, *a)


#: Figure order of the summary and of the log.
FIGURES = ("ClosedLoopEigenvalues2", "EigenvaluesAllAREDesign1", "EigenvaluesAllAREDesign2",
           "DifferentDesign", "ObserverDesign", "RealVsDiscretized", "ErrorNorm",
           "EstimatedEnergies", "Deformation")


def reproduce(out="results/paper", fast: bool = False, configs=None, log=print,
              jobs: int | None = None) -> dict:
    """Regenerate every figure and ``summary.md``; return {figure name: path}.

    The three loops (the wave's, designs 1 and 2) are independent: they run in ``jobs``
    worker processes (default: 2 where there are 2 cores or more; 1 runs them here), each
    with one BLAS thread (:func:`phsdesign.batch.executor.run_tasks`). Each computes its
    eigenvalues, verification and simulation once, and draws every figure that needs
    only its own results; the three figures that compare the designs are drawn here.
    ``jobs`` changes no design, controller, simulation or printed number; the verified
    eigenvalue arrays agree within their error bounds (LAPACK's eigenvalues move in the
    last bits with the BLAS thread count and a process's memory layout;
    tests/test_paper.py). Measured here (2 cores, ``make bench``): 17 s with 2
    workers, 24 s with 1, 35 s before the figures were drawn without mathtext and
    layout engine.
    """
    from . import plots
    from .batch.executor import run_tasks

    out = Path(out)
    cdir = _configs_dir(configs)
    t_all = time.perf_counter()
    if jobs is None:
        jobs = 2 if (os.cpu_count() or 1) >= 2 else 1
    # one unit: the whole folder is replaced, and only a paper folder (the loops'
    # designs are written into the staging folder by the workers)
    with io.FolderTransaction(out, kind="paper") as tx:
        st = tx.stage
        # the longest first: design 2 carries the deformation run
        tasks = [("design2", st, cdir, fast), ("design1", st, cdir, fast),
                 ("wave", st, cdir)]
        res = {r["key"]: r for r in run_tasks(_task, tasks, jobs=jobs)}
        figs = {}
        for r in res.values():
            figs.update(r["figures"])
        timings = {k: res[k]["seconds"] for k in ("wave", "design1", "design2")}

        t0 = time.perf_counter()
        both = [res["design1"]["sim"], res["design2"]["sim"]]
        figs["DifferentDesign"] = io.save_figure(plots.tip_displacement(both),
                                                 st / "DifferentDesign.png")
        figs["ObserverDesign"] = io.save_figure(plots.observer_error(both),
                                                st / "ObserverDesign.png")
        figs["RealVsDiscretized"] = io.save_figure(plots.approximation_error(both),
                                                   st / "RealVsDiscretized.png")
        timings["comparison_figures"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_all
        figs = {k: figs[k] for k in FIGURES}

        values = {k: r["values"] for k, r in res.items()}
        summary = summary_markdown(values, figs, st, fast, timings)
        io.atomic_write_text(st / "summary.md", summary)
        figs["summary"] = st / "summary.md"
        figs = tx.final(figs)
        # the three loops' resolved configs, each hashed as its design.json has it
        hashes = {k: res[k]["config_hash"] for k in ("wave", "design1", "design2")}
        io.save_json(st / "paper.json", {"fast": fast, "jobs": jobs,
                                         **io.provenance(hashes, timings),
                                         "config_hashes": hashes,
                                         "figures": {k: str(v) for k, v in figs.items()}})
    for k, p in figs.items():
        log(f"{k:>24}: {p}")
    return figs


def _g(x, fmt=".3g"):
    return "n/a" if x is None else format(x, fmt)


def _beam_cells(d, v, s) -> dict:
    """The computed column of the summary table for one beam design."""
    ric = d.diagnostics["riccati"]
    sa = d.diagnostics["spectral_abscissa"]
    lq = d.config["design"]["lqr"]
    sp = s.summary()["plant"]
    return {
        "n_c": str(d.plant.n), "h [m]": f"{d.plant.h:.4f}",
        "Q_LQR": f"{lq['Q']:g} I", "R_LQR": f"{lq['R']:g} I", "R_c": f"{d.alpha:g} I",
        "Riccati method": ric["method"],
        "relative residual (after Newton refinement)": _g(ric["relative_residual"], ".1e"),
        "Newton refinement steps": str(ric["refinement_steps"]),
        "iterations": str(ric["iterations"]),
        "cross-check (schur) difference": _g(ric["cross_check"]["relative_difference"],
                                             ".1e") if ric["cross_check"] else "n/a",
        "min eig(Q_c)": _g(ric["min_eig_Qc"], ".4g"),
        "cond(Q_c)": _g(ric["cond_Qc"], ".3g"),
        "max Re lambda(A - BK)": _g(sa["A_BK"], ".4g"),
        "max Re lambda(A - LC)": _g(sa["A_LC"], ".4g"),
        f"max Re lambda(A_cl), n = {v.n_c}": f"{v.loop.max_real:.3g} "
                                              f"(noise floor {v.loop.noise_floor:.1e})",
        f"verdict, n = {v.n_c}": v.verdict,
        f"LQG baseline, n = {v.n_c}": f"{v.baseline.verdict} "
                                     f"(max Re {v.baseline.max_real:.3g})",
        "final tip displacement w(b, 0.4) [mm]": f"{1e3 * sp['final_tip_displacement']:.3f}",
        "2 % settling time after the step [s]": _g(sp["settling_time_2pct"], ".3f"),
    }


def summary_markdown(values, figs, out, fast, timings) -> str:
    """The summary table: the paper's settings beside the computed figures
    (``values``: each task's plain values, :func:`_beam_cells` for the beams)."""
    lines = ["# Reproduction of the paper's results", "",
             "Toledo, Wu, Ramirez, Le Gorrec: *Observer-based boundary control of distributed "
             "port-Hamiltonian systems*, Sections 3-4. Every number below was recomputed by "
             "`phsdesign paper`" + (" in fast mode (simulations sampled at dt = 1e-4 s)"
                                    if fast else "") + ".", "",
             "## Beam designs (Section 4.2)", "",
             "| | paper: design 1 | computed: design 1 | paper: design 2 | computed: design 2 |",
             "|---|---|---|---|---|"]

    def cell(key, what):
        return values[key][what]

    def stated(key):
        ps = PAPER[key]
        return {"n_c": str(ps["n_c"]), "h [m]": f"{ps['h']:g}", "Q_LQR": f"{ps['Q_LQR']:g} I",
                "R_LQR": f"{ps['R_LQR']:g} I", "R_c": f"{ps['R_c']:g} I",
                "Riccati method": "Lanzon et al. 2008",
                f"verdict, n = {VERIFY_N}":
                    f"stable (Fig. EigenvaluesAllAREDesign{key[-1]} (b))"}

    paper1, paper2 = stated("design1"), stated("design2")
    keys = ["n_c", "h [m]", "Q_LQR", "R_LQR", "R_c", "Riccati method",
            "relative residual (after Newton refinement)", "Newton refinement steps",
            "iterations", "cross-check (schur) difference", "min eig(Q_c)", "cond(Q_c)",
            "max Re lambda(A - BK)", "max Re lambda(A - LC)",
            f"max Re lambda(A_cl), n = {VERIFY_N}", f"verdict, n = {VERIFY_N}",
            f"LQG baseline, n = {VERIFY_N}", "final tip displacement w(b, 0.4) [mm]",
            "2 % settling time after the step [s]"]
    for k in keys:
        p1, p2 = paper1.get(k, "not stated"), paper2.get(k, "not stated")
        lines.append(f"| {k} | {p1} | {cell('design1', k)} | {p2} | {cell('design2', k)} |")
    w = values["wave"]
    lines += ["", "## Wave equation spillover (Example 1)", "",
              "| | paper | computed |", "|---|---|---|",
              f"| design size n_c | {WAVE['paper_n_c']} | {w['n_c']} (the staggered grid "
              "needs an even n_c) |",
              f"| refined size | {WAVE['paper_refined']} | {w['refined']} |",
              f"| LQG design on the refined model | unstable | {w['baseline_verdict']} "
              f"(max Re {w['baseline_max_real']:.3g}) |",
              f"| SPR-PH design on the refined model | stable (Prop:Main) | {w['verdict']} "
              f"(max Re {w['max_real']:.3g}) |",
              f"| weights | LQR, not stated | Q_LQR = {w['Q']:g} I, "
              f"R_LQR = {w['R']:g}, R_c = {w['alpha']:g} I |",
              "", "## Figures", ""]
    for k, p in figs.items():
        lines.append(f"- {k}: [{Path(p).name}]({Path(p).relative_to(out)})")
    lines += ["", f"Wall time: {timings['total']:.1f} s "
              f"({', '.join(f'{k} {v:.1f} s' for k, v in timings.items() if k != 'total')}).",
              ""]
    return "\n".join(lines)
