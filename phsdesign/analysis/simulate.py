"""Closed-loop simulation of the paper's scenarios (Section 4.3) by exact discretization.

Any controller (:class:`~phsdesign.controller.Controller`) closes the loop of
:mod:`phsdesign.analysis.loop` around a plant x' = A_h x + B_h u, y = C_h x. For the
observer-based controller of paper eqs. (ControlLaw), (LuenbergerObserver),

    u = r - K x_hat,   x_hat' = A_c x_hat + L y + B r,   A_c = A - B K - L C,

this is the augmented system of paper eq. (AugmentedSys)

    d/dt [x; x_hat] = [[A_h, -B_h K], [L C_h, A_c]] [x; x_hat] + [B_h; B] r.

The controller runs on the plant P_o (``simulate.plant_n_c`` states, the "real" beam,
from any config). A design's controller also runs on its own design model P
(``plant.n_c`` states), and its state is the estimate x_hat of P's state: the
observer outputs (w_hat, the observer energy) and the design-model loop exist for
designs only. For the design model the observer error x - x_hat obeys the autonomous
(A - L C) dynamics of paper eq. (AugmentedSys3). A discrete controller is simulated as
a sampled-data loop at its own sample time.

Method
------
The loop is linear time-invariant and r(t) is piecewise constant, so the sampled
trajectory is known exactly (zero-order hold, no integration error):

    x_{k+1} = Phi x_k + Gamma r_k,   [[Phi, Gamma], [0, I]] = expm([[A_cl, B_cl], [0, 0]] dt).

No ODE integrator is involved: the dynamics are stiff and oscillatory (|Im lambda| up to
about 1e6 rad/s at n = 200), where solve_ivp needs about a million steps.

Reference switching times must fall on the sample grid t_k = k dt: a time that is not
a multiple of dt (to 1e-6 of a step) is a :class:`ConfigError`, not silently rounded,
because rounding would move the step by up to dt/2 and break the exactness claim (on
the paper's beam, moving the 100 N step by one 1e-5 s sample changes w(b, t) by up to
0.25 mm, 1 % of the final deflection). Switches after t_end are never reached.

Initial state: each plant at the static equilibrium under the tip loads of
``simulate.initial`` (and ``extra_initial``), generated from the physics by
:func:`phsdesign.plant.reconstruct.static_tip_load`; the observer at x_hat = 0.

The recursion is evaluated "parallel in time": the horizon is cut into chunks of p
steps (aligned with the reference switches), the chunk start states follow from a
coarse recursion with (Phi^p, Gamma_p) obtained by repeated squaring
(Gamma_{a+b} = Phi^b Gamma_a + Gamma_b), and then all chunks (and all initial
conditions) advance together, one matrix-matrix product per step. This is the same
recursion up to round-off, but runs at BLAS-3 instead of BLAS-2 speed, and the
outputs are projected block-wise by one GEMM per block instead of per sample.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..controller import Controller
from ..errors import ConfigError
from ..plant import reconstruct as rc
from ..plant.discretize import PHSystem
from ..spec import config as config_mod
from ..threads import blas_threads
from .loop import check_pair, closed_loop, discrete_loop, zoh

#: A reference time counts as on the sample grid when it is within this fraction of a
#: step of a sample (float representation of t / dt, e.g. 0.2 / 1e-5).
GRID_TOL = 1e-6
#: Settling band (2 %) of the settling times in the summary.
SETTLING_BAND = 0.02
#: Upper bound of the output memory (bytes) before a ConfigError suggests a larger dt.
MAX_OUTPUT_BYTES = 4e9
#: Rows (chunks x initial conditions) advanced together by the parallel-in-time
#: recursion; measured on the paper's scenario, the GEMM rate saturates near this.
TARGET_ROWS = 128
#: Bytes of states buffered between two output projections.
BLOCK_BYTES = 4e6


# ----------------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class Scenario:
    """A simulation scenario: horizon, sampling, initial conditions, reference.

    Attributes
    ----------
    t_end, dt : float
        Horizon [s] and sampling step [s]; t_end = n_steps dt.
    n_steps : int
    initial : tuple of (float, float)
        (tip force [N], tip torque [N m]) of each initial static equilibrium; the first
        is the primary one, the others come from ``simulate.extra_initial``.
    reference : tuple of (int, str, float)
        (sample index, port, value): from that sample on, r[port] = value.
    plant_n_c : int
        State dimension of the refined plant P_o.
    label : str
        ``"paper"`` (the ``simulate`` section) or ``"deformation"`` (the paper's second
        scenario, ``simulate.deformation``).
    """

    t_end: float
    dt: float
    n_steps: int
    initial: tuple
    reference: tuple
    plant_n_c: int
    label: str = "paper"

    @property
    def t(self) -> np.ndarray:
        """Sample times t_k = k dt, k = 0..n_steps."""
        return self.dt * np.arange(self.n_steps + 1)

    def switch_steps(self) -> list[int]:
        """Sample indices (0 < k < n_steps) where r changes."""
        return sorted({k for k, _, _ in self.reference if 0 < k < self.n_steps})

    def pieces(self, ports) -> list[tuple[int, int, np.ndarray]]:
        """Constant pieces (k0, k1, r) of r(t): r_k = r for k0 <= k < k1."""
        idx = {p: i for i, p in enumerate(ports)}
        bounds = [0, *self.switch_steps(), self.n_steps]
        out = []
        for k0, k1 in itertools.pairwise(bounds):
            r = np.zeros(len(ports))
            for k, port, value in sorted(self.reference, key=lambda e: e[0]):
                if k <= k0:
                    r[idx[port]] = value
            out.append((k0, k1, r))
        return out

    def reference_samples(self, ports) -> np.ndarray:
        """r(t_k) at every sample, shape (n_steps + 1, m) (the value held after t_k)."""
        R = np.zeros((self.n_steps + 1, len(ports)))
        for k0, k1, r in self.pieces(ports):
            R[k0:k1 + 1] = r
        return R

    def summary(self) -> dict:
        return {"label": self.label, "t_end": self.t_end, "dt": self.dt,
                "n_samples": self.n_steps + 1, "plant_n_c": self.plant_n_c,
                "initial": [{"tip_force": f, "tip_torque": m} for f, m in self.initial],
                "reference": [{"time": k * self.dt, "step": k, "port": p, "value": v}
                              for k, p, v in self.reference]}


def _on_grid(t: float, dt: float, key: str) -> int:
    n = t / dt
    k = round(n)
    if abs(n - k) > GRID_TOL:
        good = t / math.ceil(n) if n > 0 else dt
        raise ConfigError(key, f"a multiple of the sampling step dt = {dt:g} (the exact "
                          "zero-order-hold discretization switches the reference on "
                          "samples)", f"{t:g} = {n:.6g} dt",
                          hint=f"use dt = {good:.6g} or move the time onto the grid")
    return int(k)


def scenario(cfg: dict, *, t_end: float | None = None, dt: float | None = None,
             plant_n_c: int | None = None, deformation: bool = False) -> Scenario:
    """The scenario of a resolved config's ``simulate`` section, with overrides.

    ``deformation=True`` selects the paper's second scenario (figure Deformation):
    t_end = ``simulate.deformation.t_end`` and the reference times shifted so that the
    first switch happens at ``simulate.deformation.step_time``. Explicit ``t_end`` /
    ``dt`` / ``plant_n_c`` override the config.

    Raises
    ------
    ConfigError
        A reference time or t_end not on the sample grid, negative times, two
        switches of one port at the same time, bad plant_n_c.
    """
    s = cfg["simulate"]
    ports = cfg["plant"]["boundary"]["right"]
    refs = [(float(r["time"]), r["port"], float(r["value"]), i)
            for i, r in enumerate(s["reference"])]
    label = "paper"
    T = float(s["t_end"])
    if deformation:
        label = "deformation"
        T = float(s["deformation"]["t_end"])
        if refs:
            shift = float(s["deformation"]["step_time"]) - min(r[0] for r in refs)
            refs = [(tt + shift, p, v, i) for tt, p, v, i in refs]
    T = float(t_end) if t_end is not None else T
    h = float(dt) if dt is not None else float(s["dt"])
    if not (np.isfinite(T) and T > 0):
        raise ConfigError("simulate.t_end", "a positive number", repr(T))
    if not (np.isfinite(h) and 0 < h <= T):
        raise ConfigError("simulate.dt", f"a step in (0, t_end = {T:g}]", repr(h))
    n_steps = _on_grid(T, h, "simulate.t_end")
    events, seen = [], set()
    for tt, port, value, i in refs:
        key = f"simulate.reference[{i}].time"
        if tt < 0:
            raise ConfigError(key, "a time >= 0", f"{tt:g}")
        if port not in ports:
            raise ConfigError(f"simulate.reference[{i}].port",
                              f"one of the actuated ports {ports}", repr(port))
        if tt > T:
            continue  # never reached within the horizon
        k = _on_grid(tt, h, key)
        if (k, port) in seen:
            raise ConfigError(key, f"one switch per port and time ({port!r} switches "
                              f"twice at t = {tt:g})", "a duplicate")
        seen.add((k, port))
        events.append((k, port, value))
    inits = [s["initial"], *(s["extra_initial"] or [])]
    initial = tuple((float(d.get("tip_force", 0.0)), float(d.get("tip_torque", 0.0)))
                    for d in inits)
    pn = s["plant_n_c"] if plant_n_c is None else plant_n_c
    if isinstance(pn, bool) or int(pn) != pn or pn <= 0:
        raise ConfigError("simulate.plant_n_c", "a positive integer", repr(pn))
    return Scenario(t_end=n_steps * h, dt=h, n_steps=n_steps, initial=initial,
                    reference=tuple(sorted(events, key=lambda e: e[0])),
                    plant_n_c=int(pn), label=label)


# --------------------------------------------------------------------------- recursion
class Output(NamedTuple):
    """One sampled output of the closed-loop state s.

    kind ``"linear"``: ``matrix @ s[rows]`` (q values); ``"energy"``:
    1/2 s[rows]^T W s[rows] with ``matrix`` the diagonal of W (1-D) or W (2-D);
    ``"difference_norm"``: ||s[rows[0]] - s[rows[1]]||_2 (``matrix`` unused).
    ``primary_only``: only for the first initial condition.
    """

    kind: str
    matrix: np.ndarray | None
    rows: slice | tuple = slice(None)
    primary_only: bool = False


def _evaluate(out: Output, S: np.ndarray) -> np.ndarray:
    """Evaluate ``out`` on states S (one per row) by one product per call."""
    if out.kind == "linear":
        Y, M = S[:, out.rows], out.matrix
        # few outputs: M @ Y^T keeps the long dimension in the GEMM's columns
        return (M @ Y.T).T if M.shape[0] < 8 else Y @ M.T
    if out.kind == "energy":
        Y, W = S[:, out.rows], out.matrix
        if W.ndim == 1:
            return 0.5 * np.einsum("ij,ij,j->i", Y, Y, W)
        return 0.5 * np.einsum("ij,ij->i", Y @ W, Y)
    if out.kind == "difference_norm":
        D = S[:, out.rows[0]] - S[:, out.rows[1]]
        return np.sqrt(np.einsum("ij,ij->i", D, D))
    raise ValueError(f"unknown output kind {out.kind!r}")


class _Powers:
    """(Phi^j, Gamma_j) with x_{k+j} = Phi^j x_k + Gamma_j r for constant r, from the
    binary expansion of j over repeated squares (Gamma_{a+b} = Phi^b Gamma_a + Gamma_b)."""

    def __init__(self, Phi, Gamma):
        self.sq = [(Phi, Gamma)]
        self.cache = {}

    def __call__(self, j: int):
        if j in self.cache:
            return self.cache[j]
        while (1 << len(self.sq)) <= j:
            P, G = self.sq[-1]
            self.sq.append((P @ P, P @ G + G))
        n, m = self.sq[0][1].shape
        Pa, Ga = np.eye(n), np.zeros((n, m))
        for i, (P, G) in enumerate(self.sq):
            if j >> i & 1:
                Pa, Ga = P @ Pa, P @ Ga + G
        self.cache[j] = (Pa, Ga)
        return Pa, Ga


def propagate(Phi: np.ndarray, Gamma: np.ndarray, x0: np.ndarray, pieces, outputs: dict,
              *, chunk: int | None = None,
              progress: Callable[[float], None] | None = None) -> dict:
    """Sampled outputs of x_{k+1} = Phi x_k + Gamma r_k for several initial states.

    Parameters
    ----------
    Phi, Gamma : ndarray (n, n), (n, m)
        From :func:`exact_discretization`.
    x0 : ndarray (n,) or (n, n_ic)
        Initial states, one column per initial condition.
    pieces : list of (k0, k1, r)
        r_k = r for k0 <= k < k1, covering 0..n_steps (:meth:`Scenario.pieces`).
    outputs : dict of str -> :class:`Output`
    chunk : int, optional
        Steps per chunk of the parallel-in-time recursion (default: about n_steps
        n_ic / TARGET_ROWS); ``chunk >= n_steps`` is the plain sequential recursion.
    progress : callable, optional
        Called with the fraction done (0..1).

    Returns
    -------
    dict of str -> ndarray (n_ic, n_steps + 1) for scalar outputs, (n_ic, n_steps + 1, q)
    for linear ones (n_ic = 1 when ``primary_only``).
    """
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim == 1:
        x0 = x0[:, None]
    n, n_ic = x0.shape
    n_steps = pieces[-1][1]
    if chunk is None:
        chunk = max(1, math.ceil(n_steps * n_ic / TARGET_ROWS))
    chunk = max(1, min(int(chunk), n_steps))
    starts, lens, rs = [], [], []
    for k0, k1, r in pieces:
        for s in range(k0, k1, chunk):
            starts.append(s)
            lens.append(min(chunk, k1 - s))
            rs.append(np.asarray(r, dtype=float))
    M = len(starts)
    # coarse pass: the chunk start states, all initial conditions at once
    powers = _Powers(Phi, Gamma)
    X = np.empty((n_ic, M, n))
    x = x0.T.copy()
    for j in range(M):
        X[:, j] = x
        Pj, Gj = powers(lens[j])
        x = x @ Pj.T + Gj @ rs[j]
    X = X.reshape(n_ic * M, n)
    F = np.tile(np.array(rs) @ Gamma.T, (n_ic, 1))  # Gamma r of each row
    PhiT = np.ascontiguousarray(Phi.T)
    n_rows = n_ic * M
    n_loc = max(lens) + 1  # local samples 0..len of each chunk
    b = int(max(1, min(n_loc, BLOCK_BYTES // (8 * n_rows * n))))
    loc = {}
    for name, o in outputs.items():
        rows = M if o.primary_only else n_rows
        q = () if o.kind != "linear" else (o.matrix.shape[0],)
        loc[name] = np.empty((n_loc, rows, *q))
    buf = np.empty((b, n_rows, n))
    nxt = np.empty((n_rows, n))
    buf[0] = X
    i0, filled = 0, 1  # buf[:filled] holds the local samples i0 .. i0 + filled - 1
    while True:
        if filled == b or i0 + filled == n_loc:
            S = buf[:filled]
            for name, o in outputs.items():
                rows = M if o.primary_only else n_rows
                Y = _evaluate(o, S[:, :rows].reshape(filled * rows, n))
                loc[name][i0:i0 + filled] = Y.reshape((filled, rows, *Y.shape[1:]))
            if progress is not None:
                progress((i0 + filled) / n_loc)
            i0 += filled
            if i0 == n_loc:
                break
            np.matmul(buf[filled - 1], PhiT, out=nxt)
            np.add(nxt, F, out=buf[0])
            filled = 1
        else:
            np.matmul(buf[filled - 1], PhiT, out=buf[filled])
            buf[filled] += F
            filled += 1
    result = {}
    for name, o in outputs.items():
        ics = 1 if o.primary_only else n_ic
        arr = loc[name]
        full = np.empty((ics, n_steps + 1, *arr.shape[2:]))
        for ic in range(ics):
            for j in range(M):
                full[ic, starts[j]:starts[j] + lens[j] + 1] = arr[:lens[j] + 1, ic * M + j]
        result[name] = full
    return result


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True)
class LoopSignals:
    """Sampled signals of one closed loop (the controller on one plant).

    Arrays have one row per initial condition (primary first) unless noted.

    Attributes
    ----------
    plant_n : int
        State dimension of the plant of this loop.
    w_tip : ndarray (n_ic, n_t)
        Tip displacement w(b, t) = c_h x [m], c_h the tip operator of this plant.
    w_tip_hat : ndarray (n_ic, n_t) or None
        Its estimate w_hat(b, t) = c x_hat, c the tip operator of the design model whose
        state the observer estimates; None for a controller without one.
    energy : ndarray (n_ic, n_t)
        1/2 x^T Q_h x [J].
    energy_hat : ndarray (n_ic, n_t) or None
        1/2 x_hat^T Q x_hat (Q of the design model) [J]; None as ``w_tip_hat``.
    error_norm : ndarray (n_ic, n_t) or None
        ||x - x_hat||_2, only when the plant is the design model.
    w_field : ndarray (n_t, n_z)
        w(zeta, t) at ``zeta`` (primary initial condition) [m].
    zeta : ndarray (n_z,)
    x_steady : ndarray
        Steady state [x; x_c] for the final reference.
    w_tip_steady : float
        c_h x of that steady state.
    """

    plant_n: int
    w_tip: np.ndarray
    w_tip_hat: np.ndarray | None
    energy: np.ndarray
    energy_hat: np.ndarray | None
    error_norm: np.ndarray | None
    w_field: np.ndarray
    zeta: np.ndarray
    x_steady: np.ndarray
    w_tip_steady: float

    @property
    def observer_error(self) -> np.ndarray | None:
        """w(b, t) - w_hat(b, t)."""
        return None if self.w_tip_hat is None else self.w_tip - self.w_tip_hat


@dataclass(frozen=True)
class Simulation:
    """The loops of one controller on one scenario.

    ``plant`` is the loop on the plant P_o, ``model`` the loop on the design model P
    (None for a controller without a design model); ``r`` is the reference at the
    samples, ``ports`` its components.
    """

    name: str
    scenario: Scenario
    t: np.ndarray
    r: np.ndarray
    ports: tuple
    plant: LoopSignals
    model: LoopSignals | None
    design_n_c: int | None
    controller: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def observer(self) -> bool:
        """The controller's state estimates a design model (w_hat, energy_hat exist)."""
        return self.plant.w_tip_hat is not None

    @property
    def approximation_error(self) -> np.ndarray | None:
        """e(b, t) = w^Po(b, t) - w^P(b, t) (figure RealVsDiscretized), (n_ic, n_t)."""
        return None if self.model is None else self.plant.w_tip - self.model.w_tip

    @property
    def step_time(self) -> float:
        """Time of the last change of r within the horizon (0 if none)."""
        sw = self.scenario.switch_steps()
        return float(sw[-1] * self.scenario.dt) if sw else 0.0

    def arrays(self) -> dict:
        """The ``simulation_nc<N>.npz`` contract (primary initial condition, 1-D in t),
        plus ``*_family`` arrays (n_ic, n_t) over all initial conditions. The keys of
        the observer estimate and of the design-model loop exist only when the
        controller has them."""
        p, m = self.plant, self.model
        out = {
            "t": self.t, "r": self.r, "ports": np.array(self.ports),
            "w_tip": p.w_tip[0], "energy": p.energy[0],
            "w_field": p.w_field, "zeta": p.zeta,
            "w_tip_steady": np.float64(p.w_tip_steady),
            "initial_tip_force": np.array([f for f, _ in self.scenario.initial]),
            "initial_tip_torque": np.array([tq for _, tq in self.scenario.initial]),
            "energy_family": p.energy,
            "plant_n_c": np.int64(p.plant_n),
            "design_n_c": np.int64(-1 if self.design_n_c is None else self.design_n_c),
            "dt": np.float64(self.scenario.dt),
        }
        if self.observer:
            out.update({"w_tip_hat": p.w_tip_hat[0], "observer_error": p.observer_error[0],
                        "energy_hat": p.energy_hat[0], "energy_hat_family": p.energy_hat})
        if m is not None:
            out.update({
                "w_tip_design_model": m.w_tip[0], "w_tip_hat_design_model": m.w_tip_hat[0],
                "observer_error_design_model": m.observer_error[0],
                "approximation_error": self.approximation_error[0],
                "energy_design_model": m.energy[0], "energy_hat_design_model": m.energy_hat[0],
                "error_norm": m.error_norm[0],
                "w_tip_steady_design_model": np.float64(m.w_tip_steady),
                "energy_design_model_family": m.energy,
                "energy_hat_design_model_family": m.energy_hat,
                "error_norm_family": m.error_norm})
        return out

    def summary(self) -> dict:
        """The ``simulation_nc<N>.json`` summary (primary initial condition)."""
        t_s = self.step_time

        def loop(lr: LoopSignals) -> dict:
            st = settling_time(self.t, lr.w_tip[0], lr.w_tip_steady, t_s)
            d = {"plant_n_c": lr.plant_n,
                 "final_tip_displacement": float(lr.w_tip[0, -1]),
                 "steady_state_tip_displacement": lr.w_tip_steady,
                 "settling_time_2pct": st,
                 "settled": st is not None,
                 "energy_end": float(lr.energy[0, -1])}
            if lr.w_tip_hat is not None:
                d.update({"peak_observer_error": float(np.abs(lr.observer_error[0]).max()),
                          "final_observer_error": float(lr.observer_error[0, -1]),
                          "energy_hat_end": float(lr.energy_hat[0, -1])})
            if lr.error_norm is not None:
                d["error_norm_initial"] = float(lr.error_norm[0, 0])
                d["error_norm_end"] = float(lr.error_norm[0, -1])
            return d

        out = {"name": self.name, "design_n_c": self.design_n_c,
               "controller": dict(self.controller),
               "scenario": self.scenario.summary(), "step_time": t_s,
               "settling_band": SETTLING_BAND,
               "plant": loop(self.plant),
               "design_model": None if self.model is None else loop(self.model),
               "max_approximation_error": None if self.model is None else
               float(np.abs(self.approximation_error[0]).max()),
               "method": "exact zero-order-hold discretization: expm of "
                         "[[A_cl, B_cl], [0, 0]] dt, x_{k+1} = Phi x_k + Gamma r_k",
               "timings_s": dict(self.timings)}
        if self.controller.get("dt"):
            out["method"] = ("sampled-data loop at the controller's sample time: the plant "
                             "sampled exactly (zero-order hold), x_{k+1} = Phi_cl x_k + "
                             "Gamma_cl r_k")
        return out


def settling_time(t, w, w_final, t_step, band=SETTLING_BAND):
    """Time after ``t_step`` from which |w - w_final| stays within ``band`` times the
    size of the step |w_final - w(t_step)|; None if the signal has not settled by the
    end of the horizon (or has no finite steady state, or diverged)."""
    if not (np.isfinite(w_final) and np.all(np.isfinite(w))):
        return None
    k0 = int(np.argmin(np.abs(t - t_step)))
    ww = w[k0:]
    size = abs(w_final - ww[0])
    if size == 0:
        return 0.0
    out = np.nonzero(np.abs(ww - w_final) > band * size)[0]
    if out.size == 0:
        return 0.0
    k = out[-1] + 1
    if k >= ww.size:
        return None
    return float(t[k0 + k] - t[k0])


# --------------------------------------------------------------------------- simulate
def _initial_states(P: PHSystem, initial) -> np.ndarray:
    cols = []
    for i, (f, tq) in enumerate(initial):
        try:
            cols.append(rc.static_tip_load(P, f, tq))
        except ValueError as exc:
            key = "simulate.initial" if i == 0 else f"simulate.extra_initial[{i - 1}]"
            raise ConfigError(key, "a tip load the model supports", str(exc)) from None
    return np.column_stack(cols)


def _loop(plant: PHSystem, ctrl: Controller, model: PHSystem | None, scen: Scenario,
          pieces, *, chunk, progress, timings, tag) -> LoopSignals:
    t0 = time.perf_counter()
    n, nc = plant.n, ctrl.n
    if ctrl.discrete:
        Phi, Gamma = discrete_loop(plant, ctrl)
    else:
        A_cl, B_cl = closed_loop(plant, ctrl)
        Phi, Gamma = zoh(A_cl, B_cl, scen.dt)
    timings[f"expm_{tag}"] = time.perf_counter() - t0
    x0 = np.zeros((n + nc, len(scen.initial)))
    x0[:n] = _initial_states(plant, scen.initial)
    Wh = rc.displacement_operators(plant)["w"]
    c_h = Wh[-1]
    tips = np.zeros((1 if model is None else 2, n + nc))
    tips[0, :n] = c_h
    outputs = {"energy": Output("energy", plant.q, slice(0, n)),
               "field": Output("linear", Wh, slice(0, n), primary_only=True)}
    if model is not None:
        tips[1, n:] = rc.tip_displacement_operator(model)
        outputs["energy_hat"] = Output("energy", model.q, slice(n, n + nc))
    outputs["tips"] = Output("linear", tips)
    if plant is model:
        outputs["error_norm"] = Output("difference_norm", None, (slice(0, n), slice(n, 2 * n)))
    t0 = time.perf_counter()
    res = propagate(Phi, Gamma, x0, pieces, outputs, chunk=chunk, progress=progress)
    timings[f"propagate_{tag}"] = time.perf_counter() - t0
    r_final = pieces[-1][2]
    try:
        if not np.any(r_final):
            x_ss = np.zeros(n + nc)
        elif ctrl.discrete:
            x_ss = np.linalg.solve(np.eye(n + nc) - Phi, Gamma @ r_final)
        else:
            x_ss = np.linalg.solve(A_cl, -B_cl @ r_final)
    except np.linalg.LinAlgError:  # an eigenvalue at 0 (1): no unique steady state
        x_ss = np.full(n + nc, np.nan)
    return LoopSignals(plant_n=n, w_tip=res["tips"][..., 0],
                       w_tip_hat=None if model is None else res["tips"][..., 1],
                       energy=res["energy"], energy_hat=res.get("energy_hat"),
                       error_norm=res.get("error_norm"), w_field=res["field"][0],
                       zeta=rc.nodes(plant), x_steady=x_ss,
                       w_tip_steady=float(c_h @ x_ss[:n]))


def plant_for(cfg: dict, scen: Scenario, source=None, own: bool = True) -> PHSystem:
    """The plant P_o of a scenario: ``cfg``'s plant at ``scen.plant_n_c`` states (the
    source design's own model object when ``own`` and the sizes agree, so that the
    loop on it also reports the observer error norm)."""
    n = config_mod.check_plant_size(cfg["plant"], scen.plant_n_c,
                                    "simulate.plant_n_c (--nc)")
    model = getattr(source, "design_model", None)
    if own and model is not None and model.n == n:
        return model
    return config_mod.build_plant(cfg, n)


def simulate(source, scen: Scenario, *, plant: PHSystem | None = None, config=None,
             design_model: PHSystem | None = None, chunk: int | None = None,
             threads: int | None = 1,
             progress: Callable[[float], None] | None = None) -> Simulation:
    """Simulate a controller on the plant P_o and, for a design, on its design model P.

    Parameters
    ----------
    source
        A :class:`~phsdesign.synthesis.pipeline.Design`, a
        :class:`~phsdesign.controller.Controller`, a
        :class:`~phsdesign.files.ControllerSource` or a path (design folder,
        controller.npz, .mat).
    scen : Scenario
        From :func:`scenario`.
    plant : PHSystem, optional
        The plant P_o (default: ``config``'s plant, or the source's, at
        ``scen.plant_n_c``).
    config : dict or path, optional
        The plant's config when ``plant`` is not given and the source has none.
    design_model : PHSystem, optional
        The model whose state the controller estimates (default: the source design's);
        it adds the observer outputs (w_hat, observer energy) and the loop on P.
    chunk : int, optional
        See :func:`propagate`.
    threads : int or None
        BLAS threads during the recursion (:func:`phsdesign.threads.blas_threads`).
        1 by default: on the paper's scenario two threads speed the chunk products up
        by at most 1.7x on an idle 2-core machine, but made the whole run 4-13x slower
        when other processes shared the cores (benchmarks/bench_simulate.py); None
        leaves the BLAS default.
    progress : callable, optional
        Called with the fraction done (0..1).

    A discrete controller runs at its own sample time, which must then be the
    scenario's dt; the samples are those of the sampled-data loop (plant sampled
    exactly). Initial state: each plant at the static equilibrium under the tip loads
    of ``scen.initial`` (:func:`phsdesign.plant.reconstruct.static_tip_load`), the
    controller at 0.
    """
    from ..files import as_source
    from .verify import plant_config

    src = as_source(source)
    ctrl = src.controller
    model = design_model if design_model is not None else src.design_model
    if model is not None and model.n != ctrl.n:
        raise ConfigError("design model", f"a model of the controller's order {ctrl.n}",
                          f"{model.n} states")
    timings = {}
    t0 = time.perf_counter()
    if plant is None:
        plant = plant_for(plant_config(src, config), scen, src, own=config is None)
    timings["discretize"] = time.perf_counter() - t0
    if plant.pde.name not in ("timoshenko", "wave"):
        raise ConfigError("plant.model", "timoshenko or wave (the simulation reconstructs "
                          "the displacement w)", repr(plant.pde.name))
    check_pair(plant, ctrl, "simulate")
    if ctrl.discrete and not abs(scen.dt - ctrl.dt) <= 1e-9 * ctrl.dt:
        raise ConfigError("simulate.dt (--dt)", f"the controller's sample time {ctrl.dt:g} s "
                          "(a discrete controller is simulated at its own rate)",
                          f"{scen.dt:g} s", hint=f"use --dt {ctrl.dt:g}")
    n_ic = len(scen.initial)
    bytes_out = 8 * (scen.n_steps + 1) * (n_ic * 12 + plant.N + scen.plant_n_c)
    if bytes_out > MAX_OUTPUT_BYTES:
        raise ConfigError("simulate.dt", f"at most {MAX_OUTPUT_BYTES / 1e9:g} GB of "
                          "sampled outputs", f"{bytes_out / 1e9:.3g} GB for "
                          f"{scen.n_steps + 1} samples", hint="use a larger dt")
    ports = tuple(plant.input_names)
    pieces = scen.pieces(ports)
    # weights of the progress bar: the flops of each loop's recursion
    w1 = (plant.n + ctrl.n) ** 2
    w2 = 0 if model is None else (2 * ctrl.n) ** 2
    f1 = w1 / (w1 + w2)
    p1 = None if progress is None else (lambda f: progress(f1 * f))
    p2 = None if progress is None else (lambda f: progress(f1 + (1 - f1) * f))

    def run():
        lp = _loop(plant, ctrl, model, scen, pieces, chunk=chunk, progress=p1,
                   timings=timings, tag="plant")
        lm = None
        if model is not None:
            lm = _loop(model, ctrl, model, scen, pieces, chunk=chunk, progress=p2,
                       timings=timings, tag="design_model")
        return lp, lm

    if threads is None:
        lp, lm = run()
    else:
        with blas_threads(limit=threads):
            lp, lm = run()
    return Simulation(name=ctrl.name, scenario=scen, t=scen.t,
                      r=scen.reference_samples(ports), ports=ports, plant=lp, model=lm,
                      design_n_c=None if model is None else model.n,
                      controller=ctrl.summary(), timings=timings)


# ----------------------------------------------------------------------------- files
FIGURES = ("tip_displacement", "observer_error", "approximation_error", "error_norm",
           "energies", "deformation")
#: Figures that need the observer estimate / the loop on the design model.
NEEDS_OBSERVER = ("observer_error",)
NEEDS_MODEL = ("approximation_error", "error_norm")


def output_stem(scen: Scenario) -> str:
    """``simulation_nc<N>`` (``simulation_nc<N>_deformation`` for that scenario)."""
    stem = f"simulation_nc{scen.plant_n_c}"
    return stem if scen.label == "paper" else f"{stem}_{scen.label}"


def write_simulation(sims, out, cfg: dict, plot: bool = True, extra: dict | None = None,
                     source=None):
    """Write the simulation contract into folder ``out``; return {kind: path}.

    ``sims``: one :class:`Simulation` or a list (primary first, then ``--compare``
    designs, drawn together in the figures of both designs). Files:
    ``<stem>.npz`` (:meth:`Simulation.arrays` of the primary), ``<stem>.json``
    (:meth:`Simulation.summary` of each, with :func:`phsdesign.files.provenance`), and the
    PNGs of :data:`FIGURES` (only ``deformation.png`` for the deformation scenario).
    The names carry :func:`phsdesign.files.result_suffix` of ``source`` (the controller
    file) and ``cfg`` (the plant), so that other controllers and plants in one folder do
    not overwrite each other's results.
    """
    from pathlib import Path

    from .. import files as io

    sims = sims if isinstance(sims, (list, tuple)) else [sims]
    s0 = sims[0]
    out = Path(out)
    suffix = io.result_suffix(out, cfg, source)
    stem = output_stem(s0.scenario) + suffix
    with io.ResultSet(out) as rs:  # one unit: npz, json, figures, config
        st = rs.stage
        files = {"npz": io.save_npz(st / f"{stem}.npz", s0.arrays())}
        cfg_path = io.save_config_beside(st, cfg, stem)
        timings = dict(s0.timings)
        if plot:
            from .. import plots

            t0 = time.perf_counter()
            names = FIGURES if s0.scenario.label == "paper" else ("deformation",)
            names = [k for k in names if (k not in NEEDS_OBSERVER or s0.observer)
                     and (k not in NEEDS_MODEL or s0.model is not None)]
            for name in names:
                fn = getattr(plots, name)
                fig = fn(sims) if name in ("tip_displacement", "observer_error",
                                           "approximation_error") else fn(s0)
                files[name] = io.save_figure(fig, st / f"{name}{suffix}.png")
            timings["plot"] = time.perf_counter() - t0
        summary = s0.summary()
        summary["timings_s"] = timings
        if len(sims) > 1:
            summary["compare"] = [s.summary() for s in sims[1:]]
        summary.update(extra or {})
        summary["plant_config"] = cfg_path.name
        prov = io.provenance(cfg, timings)
        summary.update({"config_hash": prov["config_hash"], "versions": prov["versions"]})
        files["json"] = io.save_json(st / f"{stem}.json", summary)
    return rs.final(files)


def same_plant(cfg: dict, other: dict | None, where: str) -> None:
    """A ``--compare`` controller must have been made for the same plant: equal
    ``plant`` sections of the configs apart from the design size (ConfigError)."""
    if other is None:
        return
    # the design size and the family of the design model are the designer's choices,
    # not the plant's
    strip = lambda c: {k: v for k, v in c["plant"].items()  # noqa: E731
                       if k not in ("n_c", "discretization")}
    if strip(cfg) != strip(other):
        raise ConfigError(where, "a controller of the same plant (model, domain, "
                          "parameters, ports)", "a different plant")
