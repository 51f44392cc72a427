"""Closed-loop simulation of the paper's scenarios (Section 4.3), for any plant, by exact
discretization.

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
:func:`phsdesign.plant.reconstruct.static_tip_load`; the observer at x_hat = 0. That
equilibrium exists only with the left end held (clamped/fixed); every other plant (a
free or driven left end, the general class) starts at rest, the config's default
there (:func:`phsdesign.spec.config.resolve`).

Any plant. Every loop records its port signals, u(t_k) and y(t_k) = C_h x(t_k) per
port (``plant.input_names``, ``plant.output_names``), the energy H = x^T Q x / 2, the
supplied work int_0^t y^T u and the dissipation int_0^t x^T Q R Q x, and the residual
of the energy balance H(t) - H(0) - int y^T u + int x^T Q R Q x. The integrals are
exact too: over one step, z = [x; x_c; r] follows z' = F z (the sampled-data loop:
z = [x; u], u held), so int y^T u = z_k^T G z_k with G = int_0^dt e^(F^T s) M e^(F s)
ds (:func:`step_gramians`), one more quadratic form per sample (primary initial
condition). The residual is then round-off, at any dt: it checks the port-Hamiltonian
structure of the plant (A = (J - R) Q, C = B^T Q), not a quadrature.

Displacement (timoshenko, wave: the tip, the field, settling, the observer error of w)
comes from the strains (:mod:`phsdesign.plant.reconstruct`), relative to the left end.
A left end that is not held moves: its displacement w(a, t) (and rotation phi(a, t))
are the time integrals of its velocities, which are linear in the state and the
input (:func:`phsdesign.plant.reconstruct.left_motion`). The loop's state is grown
by them, rho' = V [x; x_c] + V_r r, and the grown system is sampled like the rest, so
that w(a, t_k) is exact (not a trapezoidal sum of sampled velocities, which would add
an O(dt^2) drift and need every sample); the same for the observer's estimate from
x_hat. With the left end held nothing is grown and the numbers are the paper's.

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
import scipy.linalg as sla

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
    ports = config_mod.plant_ports(cfg["plant"])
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

    Arrays have one row per initial condition (primary first) unless noted; the port
    signals and the energy balance are for the primary initial condition.

    Attributes
    ----------
    plant_n : int
        State dimension of the plant of this loop.
    energy : ndarray (n_ic, n_t)
        H = 1/2 x^T Q_h x [J].
    energy_hat : ndarray (n_ic, n_t) or None
        1/2 x_hat^T Q x_hat (Q of the design model) [J]; None for a controller without a
        design model.
    error_norm : ndarray (n_ic, n_t) or None
        ||x - x_hat||_2, only when the plant is the design model.
    inputs, outputs : tuple of str
        The plant's port names (``plant.input_names``) and their collocated outputs
        (``plant.output_names``).
    u, y : ndarray (n_t, m)
        Plant inputs u(t_k) (the value held from t_k on: the sampled-data loop's held
        input, or the continuous loop's u just after a switch of r) and outputs
        y(t_k) = C_h x(t_k), one column per port.
    supplied, dissipated : ndarray (n_t,) or None
        int_0^t y^T u dt and int_0^t x^T Q R Q x dt [J], each step's integral exact
        (:func:`step_gramians`); None when the balance was not asked for.
    w_tip : ndarray (n_ic, n_t) or None
        Tip displacement w(b, t) [m]; None for a model without a displacement (the
        general class).
    w_tip_hat : ndarray (n_ic, n_t) or None
        Its estimate from x_hat (with the design model's tip operator); None for a
        controller without a design model, or without a displacement.
    w_field : ndarray (n_t, n_z) or None
        w(zeta, t) at ``zeta`` (primary initial condition) [m].
    zeta : ndarray (n_z,) or None
    x_steady : ndarray
        Steady state [x; x_c] for the final reference.
    w_tip_steady : float or None
        w(b) at that steady state (nan: none, e.g. a drifting free end).
    left_motion : tuple of str
        The rigid coordinates of a left end that is not held (``"w"``, ``"phi"``),
        integrated exactly with the loop (:func:`phsdesign.plant.reconstruct.left_motion`).
    """

    plant_n: int
    energy: np.ndarray
    x_steady: np.ndarray
    inputs: tuple = ()
    outputs: tuple = ()
    u: np.ndarray | None = None
    y: np.ndarray | None = None
    supplied: np.ndarray | None = None
    dissipated: np.ndarray | None = None
    energy_hat: np.ndarray | None = None
    error_norm: np.ndarray | None = None
    w_tip: np.ndarray | None = None
    w_tip_hat: np.ndarray | None = None
    w_field: np.ndarray | None = None
    zeta: np.ndarray | None = None
    w_tip_steady: float | None = None
    left_motion: tuple = ()

    @property
    def displacement(self) -> bool:
        """The model defines a displacement (timoshenko, wave)."""
        return self.w_tip is not None

    @property
    def observer_error(self) -> np.ndarray | None:
        """w(b, t) - w_hat(b, t)."""
        return None if self.w_tip_hat is None else self.w_tip - self.w_tip_hat

    @property
    def balance_residual(self) -> np.ndarray | None:
        """H(t) - H(0) - int y^T u dt + int x^T Q R Q x dt (primary initial condition):
        zero for a port-Hamiltonian plant, to round-off here."""
        if self.supplied is None:
            return None
        H = self.energy[0]
        return H - H[0] - self.supplied + self.dissipated

    def balance_summary(self) -> dict:
        """Port and energy figures of the summary."""
        d = {"inputs": list(self.inputs), "outputs": list(self.outputs),
             "energy_initial": float(self.energy[0, 0]),
             "energy_end": float(self.energy[0, -1])}
        if self.u is not None:
            d["ports"] = {
                name: {"output": out, "input_end": float(self.u[-1, i]),
                       "output_end": float(self.y[-1, i]),
                       "input_peak": float(np.abs(self.u[:, i]).max()),
                       "output_peak": float(np.abs(self.y[:, i]).max())}
                for i, (name, out) in enumerate(zip(self.inputs, self.outputs,
                                                    strict=True))}
        res = self.balance_residual
        if res is not None:
            scale = max(float(np.abs(self.energy[0]).max()),
                        float(np.abs(self.supplied).max()),
                        float(np.abs(self.dissipated).max()), 1e-300)
            d.update({"supplied_work_end": float(self.supplied[-1]),
                      "dissipated_energy_end": float(self.dissipated[-1]),
                      "energy_balance_residual_max": float(np.abs(res).max()),
                      "energy_balance_residual_relative": float(np.abs(res).max() / scale)})
        return d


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
        """The controller's state estimates a design model (energy_hat exists; w_hat
        where the model has a displacement)."""
        return self.plant.energy_hat is not None

    @property
    def displacement(self) -> bool:
        """The plant defines a displacement (timoshenko, wave)."""
        return self.plant.displacement

    @property
    def approximation_error(self) -> np.ndarray | None:
        """e(b, t) = w^Po(b, t) - w^P(b, t) (figure RealVsDiscretized), (n_ic, n_t)."""
        if self.model is None or not self.displacement:
            return None
        return self.plant.w_tip - self.model.w_tip

    @property
    def step_time(self) -> float:
        """Time of the last change of r within the horizon (0 if none)."""
        sw = self.scenario.switch_steps()
        return float(sw[-1] * self.scenario.dt) if sw else 0.0

    def arrays(self) -> dict:
        """The ``simulation_nc<N>.npz`` contract (primary initial condition, 1-D in t),
        plus ``*_family`` arrays (n_ic, n_t) over all initial conditions. The keys of
        the observer estimate and of the design-model loop exist only when the
        controller has them, the displacement keys only for a model with a
        displacement. Port signals (``u``, ``y``: (n_t, m), columns ``input_names``,
        ``output_names``) and the energy balance (``supplied_work``,
        ``dissipated_energy``, ``energy_balance_residual``) are written for every plant,
        with ``_design_model`` twins for the loop on the design model."""
        p, m = self.plant, self.model
        out = {"t": self.t, "r": self.r, "ports": np.array(self.ports)}
        if p.displacement:
            out.update({"w_tip": p.w_tip[0]})
        out["energy"] = p.energy[0]
        if p.displacement:
            out.update({"w_field": p.w_field, "zeta": p.zeta,
                        "w_tip_steady": np.float64(p.w_tip_steady)})
        out.update({
            "initial_tip_force": np.array([f for f, _ in self.scenario.initial]),
            "initial_tip_torque": np.array([tq for _, tq in self.scenario.initial]),
            "energy_family": p.energy,
            "plant_n_c": np.int64(p.plant_n),
            "design_n_c": np.int64(-1 if self.design_n_c is None else self.design_n_c),
            "dt": np.float64(self.scenario.dt),
        })
        if self.observer:
            if p.w_tip_hat is not None:
                out.update({"w_tip_hat": p.w_tip_hat[0],
                            "observer_error": p.observer_error[0]})
            out.update({"energy_hat": p.energy_hat[0], "energy_hat_family": p.energy_hat})
        if m is not None:
            if m.displacement:
                out["w_tip_design_model"] = m.w_tip[0]
                if m.w_tip_hat is not None:
                    out.update({"w_tip_hat_design_model": m.w_tip_hat[0],
                                "observer_error_design_model": m.observer_error[0]})
                out["approximation_error"] = self.approximation_error[0]
            out.update({
                "energy_design_model": m.energy[0], "energy_hat_design_model": m.energy_hat[0],
                "error_norm": m.error_norm[0]})
            if m.displacement:
                out["w_tip_steady_design_model"] = np.float64(m.w_tip_steady)
            out.update({
                "energy_design_model_family": m.energy,
                "energy_hat_design_model_family": m.energy_hat,
                "error_norm_family": m.error_norm})
        for lr, tail in ((p, ""), (m, "_design_model")):
            if lr is None or lr.u is None:
                continue
            out.update({f"input_names{tail}": np.array(lr.inputs),
                        f"output_names{tail}": np.array(lr.outputs),
                        f"u{tail}": lr.u, f"y{tail}": lr.y})
            if lr.supplied is not None:
                out.update({f"supplied_work{tail}": lr.supplied,
                            f"dissipated_energy{tail}": lr.dissipated,
                            f"energy_balance_residual{tail}": lr.balance_residual})
        return out

    def summary(self) -> dict:
        """The ``simulation_nc<N>.json`` summary (primary initial condition)."""
        t_s = self.step_time

        def loop(lr: LoopSignals) -> dict:
            d = {"plant_n_c": lr.plant_n}
            if lr.displacement:
                st = settling_time(self.t, lr.w_tip[0], lr.w_tip_steady, t_s)
                d.update({"final_tip_displacement": float(lr.w_tip[0, -1]),
                          "steady_state_tip_displacement": lr.w_tip_steady,
                          "settling_time_2pct": st,
                          "settled": st is not None})
            d.update(lr.balance_summary())
            if lr.left_motion:
                d["left_end_motion"] = list(lr.left_motion)
            if lr.w_tip_hat is not None:
                d.update({"peak_observer_error": float(np.abs(lr.observer_error[0]).max()),
                          "final_observer_error": float(lr.observer_error[0, -1])})
            if lr.energy_hat is not None:
                d["energy_hat_end"] = float(lr.energy_hat[0, -1])
            if lr.error_norm is not None:
                d["error_norm_initial"] = float(lr.error_norm[0, 0])
                d["error_norm_end"] = float(lr.error_norm[0, -1])
            return d

        ae = self.approximation_error
        out = {"name": self.name, "design_n_c": self.design_n_c,
               "controller": dict(self.controller),
               "scenario": self.scenario.summary(), "step_time": t_s,
               "settling_band": SETTLING_BAND,
               "plant": loop(self.plant),
               "design_model": None if self.model is None else loop(self.model),
               "max_approximation_error": None if ae is None else
               float(np.abs(ae[0]).max()),
               "method": "exact zero-order-hold discretization: expm of "
                         "[[A_cl, B_cl], [0, 0]] dt, x_{k+1} = Phi x_k + Gamma r_k",
               "timings_s": dict(self.timings)}
        if self.controller.get("dt"):
            out["method"] = ("sampled-data loop at the controller's sample time: the plant "
                             "sampled exactly (zero-order hold), x_{k+1} = Phi_cl x_k + "
                             "Gamma_cl r_k")
        if self.plant.supplied is not None:
            out["energy_balance_method"] = (
                "H(t) - H(0) - int y^T u dt + int x^T Q R Q x dt, each step's integral "
                "the exact quadratic form z_k^T G z_k, z = [state; r], G = int_0^dt "
                "e^(F^T s) M e^(F s) ds")
        if self.plant.left_motion:
            out["displacement_method"] = (
                "the left end is not held: its displacement (and rotation) w(a, t) = "
                "int_0^t v(a) dt, integrated exactly by augmenting the loop's state "
                "(zero-order hold of the augmented system); w(zeta, t) = w(a, t) + "
                "(zeta - a) phi(a, t) + the strains' integral")
        return out

    def report_lines(self) -> list[str]:
        """The lines ``phsdesign simulate`` prints for this simulation."""
        sm = self.summary()
        p = sm["plant"]
        sc = self.scenario
        lines = [f"{self.name}: P_o n = {p['plant_n_c']}"
                 + (f", P n = {sm['design_model']['plant_n_c']}" if self.model is not None
                    else "") + f", {sc.n_steps + 1} samples, dt = {sc.dt:g} s"]
        if self.displacement:
            st = p["settling_time_2pct"]
            ss = p["steady_state_tip_displacement"]
            lines.append(f"  tip w(b, t_end) = {p['final_tip_displacement']:.6g} m ("
                         + (f"steady state {ss:.6g} m" if ss is not None and np.isfinite(ss)
                            else "no steady state: the loop drifts under this reference")
                         + "), 2% settling "
                         + (f"{st:.4g} s after t = {sm['step_time']:g} s" if st is not None
                            else "not shown by t_end"))
        line = f"  energy at t_end {p['energy_end']:.4g} J"
        if self.observer:
            line = ((f"  peak observer error {p['peak_observer_error']:.3e} m, "
                     if "peak_observer_error" in p else "  ")
                    + (f"max |e(b,t)| {sm['max_approximation_error']:.3e} m, "
                       if sm["max_approximation_error"] is not None else "")
                    + f"energy at t_end {p['energy_end']:.4g} J (observer "
                    f"{p['energy_hat_end']:.4g} J)")
        lines.append(line)
        if "supplied_work_end" in p:
            lines.append(f"  supplied work {p['supplied_work_end']:.4g} J, dissipated "
                         f"{p['dissipated_energy_end']:.4g} J, energy balance residual "
                         f"{p['energy_balance_residual_relative']:.1e} (relative)")
        if not (np.any(self.plant.energy) or np.any(self.plant.u)):
            lines.append("  the plant stays at rest: zero initial state and no reference "
                         f"step within t_end = {sc.t_end:g} s")
        return lines


def response_signal(loop) -> np.ndarray:
    """The scalar response a comparison follows: the tip displacement w(b, t) where the
    model has one, else the first port's output y_1(t) (the general class)."""
    if loop.w_tip is not None:
        return loop.w_tip[0]
    return loop.y[:, 0]


def settling_time(t, w, w_final, t_step, band=SETTLING_BAND):
    """Time after ``t_step`` from which |w - w_final| stays within ``band`` times the
    size of the step |w_final - w(t_step)|; None if the signal has not settled by the
    end of the horizon (or has no finite steady state, or diverged).

    Staying is shown, not assumed from the last sample. A residual d = w - w_final that
    swings about the steady state (it crosses from above half the band to below minus
    half the band, or back, at least twice: :func:`_swings`) counts as settled only if
    it stays in the band for at least the longest time it took, after the step, to go
    from one side to the other (its slowest half swing): otherwise the run may have
    ended on the way through zero of a swing still larger than the band. The half
    band's hysteresis keeps ripple smaller than that, and a tail that rounds to
    w_final, from counting as swings. A residual that crosses at most once (an
    overdamped approach, a single overshoot) settles when it enters the band."""
    if w_final is None or not (np.isfinite(w_final) and np.all(np.isfinite(w))):
        return None
    k0 = int(np.argmin(np.abs(t - t_step)))
    ww, tt = w[k0:], t[k0:]
    size = abs(w_final - ww[0])
    if size == 0:
        return 0.0
    d = ww - w_final
    out = np.nonzero(np.abs(d) > band * size)[0]
    if out.size == 0:
        return 0.0
    k = out[-1] + 1
    if k >= ww.size:
        return None
    flips = _swings(d, 0.5 * band * size)
    if flips.size >= 2 and tt[-1] - tt[k] < np.max(np.diff(tt[flips])):
        return None
    return float(tt[k] - tt[0])


def _swings(d: np.ndarray, h: float) -> np.ndarray:
    """Indices where residual ``d`` reaches the other side of the dead band [-h, h]
    from the side it was on last (a Schmitt trigger: what stays within the band, ripple
    or round-off, flips nothing)."""
    side = np.where(d > h, 1, np.where(d < -h, -1, 0))
    idx = np.nonzero(side)[0]
    return idx[1:][side[idx[1:]] != side[idx[:-1]]]


# ------------------------------------------------------------------- energy balance
#: A step is cut into 2^k sub-steps of norm ||F tau||_1 <= this before doubling.
GRAMIAN_SHORT = 0.125


def step_gramians(F: np.ndarray, Ms, h: float) -> list[np.ndarray]:
    """G = int_0^h e^(F^T s) M e^(F s) ds for each M of ``Ms``: the exact integral over
    one step of z(s)^T M z(s) along z' = F z, as z(0)^T G z(0).

    Computed by doubling, G(2 tau) = G(tau) + e^(F^T tau) G(tau) e^(F tau), from a short
    sub-step tau = h / 2^k (||F tau||_1 <= 1/8) where the Taylor series
    G(tau) = sum_j tau^(j+1) / (j+1)! L^j(M), L(X) = F^T X + X F, converges to round-off
    in about 13 terms. Unlike Van Loan's expm([[-F^T, M], [0, F]] h), which forms
    e^(-F^T h) (about e^(|Re lambda| h): overflow for stiff damped modes), every term
    stays of the size of the result.
    """
    F = np.asarray(F, dtype=float)
    nrm = float(np.abs(F).sum(axis=0).max()) * h
    k = 0 if nrm <= GRAMIAN_SHORT else int(np.ceil(np.log2(nrm / GRAMIAN_SHORT)))
    tau = h / 2.0**k
    E = sla.expm(F * tau)
    out = []
    for M in Ms:
        M = np.asarray(M, dtype=float)
        Y, G = M, M.copy()
        for j in range(1, 40):
            Y = (tau / j) * (F.T @ Y + Y @ F)
            G += Y / (j + 1)
            if np.abs(Y).max() <= 1e-17 * np.abs(G).max():
                break
        G *= tau
        out.append(G)
    for _ in range(k):
        out = [G + E.T @ G @ E for G in out]
        E = E @ E
    return [0.5 * (G + G.T) for G in out]


def _balance(plant: PHSystem, ctrl: Controller, A_cl, B_cl, dt: float):
    """Per-step quadratic forms of the supplied work int y^T u and the dissipation
    int x^T Q R Q x over z = [x; x_c; r]: {name: G} (dissipation only if R != 0)."""
    n, nc, m = plant.n, ctrl.n, plant.m
    Cy = plant.C
    Cu = np.hstack([-ctrl.Dc @ Cy, -ctrl.Cc])
    Du = np.eye(m) - (ctrl.Dr if ctrl.Dr is not None else 0.0)
    Qm = plant.Q.toarray() if hasattr(plant.Q, "toarray") else np.asarray(plant.Q)
    Rm = plant.R.toarray() if hasattr(plant.R, "toarray") else np.asarray(plant.R)
    lossless = not np.any(Rm)
    S = None if lossless else Qm @ Rm @ Qm
    if ctrl.discrete:
        # the plant between samples, u held: xi = [x; u], xi = T z
        A = plant.A.toarray() if hasattr(plant.A, "toarray") else np.asarray(plant.A)
        F = np.zeros((n + m, n + m))
        F[:n, :n], F[:n, n:] = A, plant.B
        Yx = np.hstack([Cy, np.zeros((m, m))])
        Ux = np.hstack([np.zeros((m, n)), np.eye(m)])
        T = np.zeros((n + m, n + nc + m))
        T[:n, :n] = np.eye(n)
        T[n:, :n + nc], T[n:, n + nc:] = Cu, Du
    else:
        Acl = A_cl.toarray() if hasattr(A_cl, "toarray") else np.asarray(A_cl)
        N = n + nc
        F = np.zeros((N + m, N + m))
        F[:N, :N], F[:N, N:] = Acl, B_cl
        Yx = np.hstack([Cy, np.zeros((m, nc + m))])
        Ux = np.hstack([Cu, Du])
        T = None
    Ms = [0.5 * (Yx.T @ Ux + Ux.T @ Yx)]
    if S is not None:
        Md = np.zeros_like(F)
        Md[:n, :n] = S
        Ms.append(Md)
    Gs = step_gramians(F, Ms, dt)
    if T is not None:
        Gs = [T.T @ G @ T for G in Gs]
    out = {"supplied": Gs[0]}
    if S is not None:
        out["dissipated"] = Gs[1]
    return out


def _cumulative(inc: np.ndarray) -> np.ndarray:
    """[0, inc_0, inc_0 + inc_1, ...]: the integral up to each sample."""
    out = np.empty(inc.size + 1)
    out[0] = 0.0
    np.cumsum(inc, out=out[1:])
    return out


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


def _augment(plant: PHSystem, ctrl: Controller, rows, A_cl, B_cl, dt: float):
    """(Phi, Gamma) of the continuous loop with the state [x; x_c] grown by rigid
    coordinates rho' = V [x; x_c] + V_r r of the left end (``rows``: (V, V_r)), sampled
    exactly (zero-order hold of the grown system: rho is the exact time integral)."""
    V, Vr = rows
    N, k = plant.n + ctrl.n, V.shape[0]
    Acl = A_cl.toarray() if hasattr(A_cl, "toarray") else np.asarray(A_cl)
    A = np.zeros((N + k, N + k))
    A[:N, :N], A[N:, :N] = Acl, V
    return zoh(A, np.vstack([B_cl, Vr]), dt)


def _loop(plant: PHSystem, ctrl: Controller, model: PHSystem | None, scen: Scenario,
          pieces, *, chunk, progress, timings, tag, balance: bool = True) -> LoopSignals:
    t0 = time.perf_counter()
    n, nc, m = plant.n, ctrl.n, plant.m
    N0 = n + nc
    disp = rc.has_displacement(plant)
    Cy = plant.C
    Cu = np.hstack([-ctrl.Dc @ Cy, -ctrl.Cc])
    Du = np.eye(m) - (ctrl.Dr if ctrl.Dr is not None else 0.0)
    # rigid coordinates of a left end that is not held, and of the estimate's
    motion = rc.left_motion(plant) if disp else []
    motion_hat = []
    if disp and model is not None and not ctrl.discrete:
        motion_hat = rc.left_motion(model)
    rows, rows_r = [], []
    for mo in motion:
        rows.append(np.r_[mo["x"], np.zeros(nc)] + mo["u"] @ Cu)
        rows_r.append(mo["u"] @ Du)
    for mo in motion_hat:
        rows.append(np.r_[np.zeros(n), mo["x"]] + mo["u"] @ Cu)
        rows_r.append(mo["u"] @ Du)
    k_aug = len(rows)
    ntot = N0 + k_aug
    A_cl = B_cl = None
    if ctrl.discrete:
        if motion:
            # the plant grown by rho' = v(a) = V_x x + V_u u (u held), sampled exactly
            Vx = np.array([mo["x"] for mo in motion])
            Vu = np.array([mo["u"] for mo in motion])
            A = plant.A.toarray() if hasattr(plant.A, "toarray") else np.asarray(plant.A)
            Ap = np.zeros((n + k_aug, n + k_aug))
            Ap[:n, :n], Ap[n:, :n] = A, Vx
            Pp, Gp = zoh(Ap, np.vstack([plant.B, Vu]), scen.dt)
            Phi0, Gamma0 = discrete_loop(plant, ctrl, sampled=(Pp[:n, :n], Gp[:n]))
            Phi = np.zeros((ntot, ntot))
            Phi[:N0, :N0] = Phi0
            Phi[N0:, :n] = Pp[n:, :n]
            Phi[N0:, :N0] += Gp[n:] @ Cu
            Phi[N0:, N0:] = np.eye(k_aug)
            Gamma = np.vstack([Gamma0, Gp[n:] @ Du])
        else:
            Phi, Gamma = discrete_loop(plant, ctrl)
    else:
        A_cl, B_cl = closed_loop(plant, ctrl)
        if k_aug:
            Phi, Gamma = _augment(plant, ctrl, (np.array(rows), np.array(rows_r)), A_cl,
                                  B_cl, scen.dt)
        else:
            Phi, Gamma = zoh(A_cl, B_cl, scen.dt)
    timings[f"expm_{tag}"] = time.perf_counter() - t0
    x0 = np.zeros((ntot, len(scen.initial)))
    x0[:n] = _initial_states(plant, scen.initial)
    outputs = {"energy": Output("energy", plant.q, slice(0, n))}
    if disp:
        Wh = rc.displacement_operators(plant)["w"]
        c_h = Wh[-1]
        tips = np.zeros((1 if model is None else 2, ntot))
        tips[0, :n] = c_h
        if k_aug:
            Wf = np.zeros((Wh.shape[0], ntot))
            Wf[:, :n] = Wh
            for j, mo in enumerate(motion):
                Wf[:, N0 + j] = mo["lever"]["w"]
                tips[0, N0 + j] = mo["lever"]["w"][-1]
            outputs["field"] = Output("linear", Wf, primary_only=True)
        else:
            outputs["field"] = Output("linear", Wh, slice(0, n), primary_only=True)
        if model is not None:
            tips[1, n:N0] = rc.tip_displacement_operator(model)
            for j, mo in enumerate(motion_hat):
                tips[1, N0 + len(motion) + j] = mo["lever"]["w"][-1]
        outputs["tips"] = Output("linear", tips)
    if model is not None:
        outputs["energy_hat"] = Output("energy", model.q, slice(n, N0))
    if plant is model:
        outputs["error_norm"] = Output("difference_norm", None, (slice(0, n), slice(n, 2 * n)))
    # port signals and the energy balance (primary initial condition)
    grams = {}
    if balance:
        t1 = time.perf_counter()
        grams = _balance(plant, ctrl, A_cl, B_cl, scen.dt)
        timings[f"balance_{tag}"] = time.perf_counter() - t1
    lin = [np.hstack([Cy, np.zeros((m, nc))]), Cu]
    for name, G in grams.items():
        outputs[name] = Output("energy", 2.0 * G[:N0, :N0], slice(0, N0), primary_only=True)
        lin.append(2.0 * G[N0:, :N0])
    L = np.zeros((len(lin) * m, ntot))
    L[:, :N0] = np.vstack(lin)
    outputs["ports"] = Output("linear", L, primary_only=True)
    t0 = time.perf_counter()
    res = propagate(Phi, Gamma, x0, pieces, outputs, chunk=chunk, progress=progress)
    timings[f"propagate_{tag}"] = time.perf_counter() - t0
    R = scen.reference_samples(plant.input_names)
    P = res["ports"][0]
    sig = {"y": P[:, :m], "u": P[:, m:2 * m] + R @ Du.T}
    for j, (name, G) in enumerate(grams.items()):
        lin_r = P[:-1, (2 + j) * m:(3 + j) * m]
        Rk = R[:-1]
        inc = (res[name][0, :-1] + np.einsum("ki,ki->k", lin_r, Rk)
               + np.einsum("ki,ij,kj->k", Rk, G[N0:, N0:], Rk))
        sig[name] = _cumulative(inc)
    if grams and "dissipated" not in sig:
        sig["dissipated"] = np.zeros(scen.n_steps + 1)
    # the steady state of the final reference
    r_final = pieces[-1][2]
    try:
        if not np.any(r_final):
            x_ss = np.zeros(N0)
        elif ctrl.discrete:
            x_ss = np.linalg.solve(np.eye(N0) - Phi[:N0, :N0], Gamma[:N0] @ r_final)
        else:
            x_ss = np.linalg.solve(A_cl, -B_cl @ r_final)
    except np.linalg.LinAlgError:  # an eigenvalue at 0 (1): no unique steady state
        x_ss = np.full(N0, np.nan)
    out = {"plant_n": n, "energy": res["energy"], "x_steady": x_ss,
           "inputs": tuple(plant.input_names), "outputs": tuple(plant.output_names),
           "u": sig["u"], "y": sig["y"], "supplied": sig.get("supplied"),
           "dissipated": sig.get("dissipated"), "energy_hat": res.get("energy_hat"),
           "error_norm": res.get("error_norm"),
           "left_motion": tuple(mo["name"] for mo in motion)}
    if disp:
        w_ss = float(c_h @ x_ss[:n])
        if k_aug:
            w_ss = float(tips[0] @ _steady_rigid(Phi, Gamma, x0[:, 0], pieces, x_ss, N0))
        out.update({"w_tip": res["tips"][..., 0],
                    "w_tip_hat": None if model is None or (ctrl.discrete and motion)
                    else res["tips"][..., 1],
                    "w_field": res["field"][0], "zeta": rc.nodes(plant),
                    "w_tip_steady": w_ss})
    return LoopSignals(**out)


def _steady_rigid(Phi, Gamma, s0, pieces, x_ss, N0) -> np.ndarray:
    """The grown state [x_ss; rho_inf] of a loop whose rigid coordinates rho (rows N0:)
    integrate the left end's velocities: rho_inf = rho(t_s) + sum_j (rho_{j+1} - rho_j)
    after the last switch t_s, = rho(t_s) + Phi_rs (I - Phi_ss)^-1 (s(t_s) - x_ss) when
    the steady state does not drift (Phi_rs x_ss + Gamma_r r = 0); nan otherwise."""
    nan = np.full(Phi.shape[0], np.nan)
    if not np.all(np.isfinite(x_ss)):
        return nan
    powers = _Powers(Phi, Gamma)
    s = np.asarray(s0, dtype=float)
    for k0, k1, r in pieces[:-1]:
        Pj, Gj = powers(k1 - k0)
        s = Pj @ s + Gj @ r
    r = pieces[-1][2]
    Prs, Gr = Phi[N0:, :N0], Gamma[N0:]
    drift = Prs @ x_ss + Gr @ r
    size = np.abs(Prs) @ np.abs(x_ss) + np.abs(Gr) @ np.abs(r)
    if np.any(np.abs(drift) > 1e-8 * size + 1e-300):
        return nan
    try:
        tail = Prs @ np.linalg.solve(np.eye(N0) - Phi[:N0, :N0], s[:N0] - x_ss)
    except np.linalg.LinAlgError:
        return nan
    return np.r_[x_ss, s[N0:] + tail]


def _size(P: PHSystem) -> int:
    """The size n_c = N x (number of variables) a model was built for (its state has
    one more or one less per variable with a free or doubly held end, and the bodies'
    momenta on top)."""
    return P.N * P.pde.n


def plant_for(cfg: dict, scen: Scenario, source=None, own: bool = True) -> PHSystem:
    """The plant P_o of a scenario: ``cfg``'s plant at ``scen.plant_n_c`` states (the
    source design's own model object when ``own`` and the sizes agree, so that the
    loop on it also reports the observer error norm)."""
    n = config_mod.check_plant_size(cfg["plant"], scen.plant_n_c,
                                    "simulate.plant_n_c (--nc)")
    model = getattr(source, "design_model", None)
    if own and model is not None and _size(model) == n:
        return model
    return config_mod.build_plant(cfg, n)


def simulate(source, scen: Scenario, *, plant: PHSystem | None = None, config=None,
             design_model: PHSystem | None = None, chunk: int | None = None,
             threads: int | None = 1,
             progress: Callable[[float], None] | None = None,
             energy_balance: bool = True) -> Simulation:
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
    energy_balance : bool
        Record the supplied work, the dissipation and the energy balance residual
        (default). Each costs one quadratic form of the loop's state per sample
        (primary initial condition only): callers that need only the tip response
        (robust, reduce) may skip them; u and y are recorded either way.

    Any plant: the port signals u, y (``plant.input_names``, ``plant.output_names``),
    the energy H = x^T Q x / 2 and its balance are recorded for every model; the
    displacement outputs (tip, field, settling, observer error of w) only for models
    with one (timoshenko, wave). A left end that is not held moves: its rigid
    displacement (and rotation) are integrated exactly with the loop (the state grown
    by them, :func:`phsdesign.plant.reconstruct.left_motion`).

    A discrete controller runs at its own sample time, which must then be the
    scenario's dt; the samples are those of the sampled-data loop (plant sampled
    exactly). Initial state: each plant at the static equilibrium under the tip loads
    of ``scen.initial`` (:func:`phsdesign.plant.reconstruct.static_tip_load`; rest for
    zero loads, the only choice for a plant without a held left end), the controller
    at 0.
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
    check_pair(plant, ctrl, "simulate")
    if ctrl.discrete and not abs(scen.dt - ctrl.dt) <= 1e-9 * ctrl.dt:
        raise ConfigError("simulate.dt (--dt)", f"the controller's sample time {ctrl.dt:g} s "
                          "(a discrete controller is simulated at its own rate)",
                          f"{scen.dt:g} s", hint=f"use --dt {ctrl.dt:g}")
    n_ic = len(scen.initial)
    n_field = plant.N + scen.plant_n_c if rc.has_displacement(plant) else 0
    bytes_out = 8 * (scen.n_steps + 1) * (n_ic * 12 + n_field + 4 * plant.m + 6)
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
                   timings=timings, tag="plant", balance=energy_balance)
        lm = None
        if model is not None:
            lm = _loop(model, ctrl, model, scen, pieces, chunk=chunk, progress=p2,
                       timings=timings, tag="design_model", balance=energy_balance)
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
           "energies", "deformation", "port_signals")
#: Figures that need the observer estimate / the loop on the design model / a model
#: with a displacement (timoshenko, wave).
NEEDS_OBSERVER = ("observer_error",)
NEEDS_MODEL = ("approximation_error", "error_norm")
NEEDS_DISPLACEMENT = ("tip_displacement", "observer_error", "approximation_error",
                      "deformation")


def figure_names(sim: Simulation) -> list[str]:
    """The figures :func:`write_simulation` draws for ``sim``: :data:`FIGURES` that
    its loops support (only ``deformation`` for the deformation scenario)."""
    names = FIGURES if sim.scenario.label == "paper" else ("deformation",)
    return [k for k in names
            if (k not in NEEDS_OBSERVER or sim.plant.w_tip_hat is not None)
            and (k not in NEEDS_MODEL or sim.model is not None)
            and (k not in NEEDS_DISPLACEMENT or sim.displacement)
            and (k != "port_signals" or sim.plant.u is not None)]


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
    PNGs of :func:`figure_names` (only ``deformation.png`` for the deformation scenario;
    ``port_signals.png`` for every plant, the displacement figures where the model has a
    displacement).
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
            from ..plots import simulate as plots

            t0 = time.perf_counter()
            for name in figure_names(s0):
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
