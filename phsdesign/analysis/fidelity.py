"""Which discretization a user should pick: method x n_c against the PDE.

For each discretization (``plant.discretization``) and size, :func:`compare` designs the
controller on that model and measures what the issue of the model family asks:

- the relative error of the model's G(s) against the PDE's own transfer matrix
  (:mod:`phsdesign.plant.exact`) on s = w (j + 0.05), and the frequency up to which it
  stays within 1 % and within 1e-6 (:mod:`phsdesign.plant.fidelity`);
- the largest relative distance of the 8 lowest closed-loop poles of the design loop
  (model + its controller) from those of the PDE loop (the PDE with the same
  controller, its certified characteristic function): what the designer sees against
  what the beam does;
- the design time.

``benchmarks/bench_fidelity.py`` prints the table and draws the README figure.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..plant.fidelity import LINE, model_error, valid_up_to

#: Closed-loop poles compared (the issue's figure of merit).
POLES = 8


@dataclass
class FidelityRow:
    """One (method, n_c) of :func:`compare`."""

    method: str
    n_c: int
    alpha: float
    design_seconds: float
    error_below: dict
    valid_1pct: float | None
    valid_1e6: float | None
    pole_distance: float | None
    omega: np.ndarray = field(repr=False)
    error: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        return {"method": self.method, "n_c": self.n_c, "alpha": self.alpha,
                "design_seconds": self.design_seconds, "error_below": self.error_below,
                "valid_up_to_1pct": self.valid_1pct, "valid_up_to_1e-6": self.valid_1e6,
                "pole_distance": self.pole_distance}


def label(disc) -> str:
    """'staggered', 'spectral', 'fem p=2' for a discretization value."""
    from ..spec.config import resolve_discretization

    d = resolve_discretization(disc)
    return d["method"] + (f" p={d['degree']}" if "degree" in d else "")


def compare(cfg: dict, methods, sizes, omega=None, poles: int = POLES,
            overrides=()) -> list[FidelityRow]:
    """Design on every (method, n_c) and measure it against the PDE (module docstring).

    ``cfg``: a resolved config (its design section is used as it is: give
    ``design.R_c=auto`` in ``overrides`` to let every size choose its own alpha).
    ``omega``: the frequencies of the G comparison (default 1e2..1e6 rad/s, 300 points).
    """
    from ..plant.exact import ExactPlant
    from ..spec import config as config_mod
    from ..synthesis.pipeline import design
    from .exact import design_loop_distance
    from .loop import closed_loop
    from .pde_spectrum import closed_loop_poles

    omega = np.geomspace(1e2, 1e6, 300) if omega is None else np.asarray(omega, float)
    P = None
    rows = []
    for disc in methods:
        for n in sizes:
            c = config_mod.apply_overrides(cfg, [*overrides,
                                                 ("plant.discretization".split("."), disc),
                                                 (["plant", "n_c"], int(n))])
            t0 = time.perf_counter()
            d = design(c)
            secs = time.perf_counter() - t0
            if P is None:
                P = ExactPlant(d.plant.pde)
            err, _ = model_error(d.plant, omega, LINE, P, rtol=1e-10)
            ctrl = d.controller()
            ev = np.linalg.eigvals(closed_loop(d.plant, ctrl)[0])
            up = np.sort(np.abs(ev[ev.imag > 0].imag))
            band = 1.3 * float(up[min(poles + 2, up.size - 1)])
            cl = closed_loop_poles(P, ctrl, band, ev[np.abs(ev.imag) <= 1.5 * band])
            dist = design_loop_distance(cl.roots, d.plant, ctrl, poles)
            rows.append(FidelityRow(
                method=label(disc), n_c=int(n), alpha=float(d.alpha), design_seconds=secs,
                error_below={f"{w:g}": float(err[omega <= w].max()) for w in (1e3, 1e4, 1e5)},
                valid_1pct=valid_up_to(omega, err, 1e-2),
                valid_1e6=valid_up_to(omega, err, 1e-6),
                pole_distance=None if dist is None else dist["max_relative_distance"],
                omega=omega, error=err))
    return rows


def table(rows) -> str:
    """The rows as a Markdown table."""
    def f(v):
        return "nowhere" if v is None else f"{v:.2g}"

    out = ["| design model | n_c | G error to 1e3 | to 1e4 | to 1e5 rad/s | within 1 % "
           "up to | within 1e-6 up to | 8 lowest loop poles vs PDE loop | alpha (auto) "
           "| design s |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        e = r.error_below
        out.append(f"| {r.method} | {r.n_c} | {e['1000']:.1e} | {e['10000']:.1e} | "
                   f"{e['100000']:.1e} | {f(r.valid_1pct)} | {f(r.valid_1e6)} | "
                   f"{'-' if r.pole_distance is None else f'{r.pole_distance:.1e}'} | "
                   f"{r.alpha:.3g} | {r.design_seconds:.2f} |")
    return "\n".join(out)
