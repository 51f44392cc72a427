"""The Euler-Bernoulli beam by a mixed Galerkin method with a C1 space.

The port-Hamiltonian Euler-Bernoulli beam has the momentum z1 = rho w_t and the
curvature z2 = w_zz, co-energies e1 = w_t (velocity) and e2 = EI w_zz (bending moment
M), and the second-order operator

    z1' = -(e2)'',   z2' = (e1)''        (J = [[0, -d2/dz2], [d2/dz2, 0]]).

dH/dt = [-e1 e2' + e1' e2]_a^b: the ports are the force F = -M'(b) and the torque
M(b) at b (F = M'(a), torque -M(a) at a), collocated with the velocity and the angular
velocity w_zt. One equation is integrated by parts twice, so its test functions are
C1 (H2): value and slope continuous.

- ``A`` (force and torque ports, every condition): the momentum equation. The
  velocity e1 lies in the C1 space (its co-energy is discretized: the mass
  int psi rho psi), the curvature in discontinuous polynomials. Forces and torques enter
  naturally (psi(b) F + psi'(b) torque); a held velocity (v = 0) or angular velocity
  (v' = 0) drops the value or slope function at that end.
- ``B`` (velocity-driven ports, rigid bodies): the curvature equation. The moment e2 is
  C1 (mass int phi EI^-1 phi), the momentum discontinuous. Velocities enter naturally
  (phi(b) w_zt - phi'(b) w_t); a free end (M = 0, M' = 0) drops the value or slope
  function.
- Rigid bodies with force or torque ports (a payload at the tip of an arm driven by a
  torque at its hub): ``A``, each body merged into the end's C1 functions as a tip mass
  joins a finite element model. Rigidly attached, the body moves with the end (its
  velocity w_t(end), its angular velocity w_zt(end)), so its m w_t(end)^2 / 2 (or
  J w_zt(end)^2 / 2) joins the co-energy mass at the end's value (slope) function, and
  it has no state of its own; a port on it is the end's force (torque) port
  (:func:`merged_bodies`). Velocity ports and force or torque ports on one beam are
  not built (they need a domain split).

The C1 space of degree q = p + 1 on each element: the four Hermite cubics (value and
slope at both ends) and the bubbles int int P_k (k = 2 .. q - 2: value and slope 0 at
both ends, second derivative the Legendre polynomial P_k). Its partner: discontinuous
polynomials of degree p - 1 (Lagrange at the p Gauss points). Per variable and per
element p functions, so N = E p as for the first-order family; ``spectral`` is one
element per segment (degree N + 1). The mass is consistent (no lumped C1 mass).
The state is in energy coordinates (Q = I) as in :mod:`phsdesign.plant.galerkin`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
from numpy.polynomial import legendre as leg

from ..errors import ConfigError
from ..spec.boundary import COMPONENTS
from .galerkin import ElementBasis, _is_constant, mesh_for, segment_weights
from .models import PortHamiltonianPDE
from .quadrature import gauss, lagrange, lagrange_dx


@lru_cache(maxsize=64)
def c1_local(q: int) -> tuple:
    """Legendre series (rows) of the q + 1 local C1 functions of degree q on [-1, 1]:
    value at -1, slope (d/dt) at -1, value at +1, slope at +1, then the bubbles."""
    P = np.polynomial.Polynomial
    herm = [P([2, -3, 0, 1]) / 4, P([1, -1, -1, 1]) / 4, P([2, 3, 0, -1]) / 4,
            P([-1, -1, 1, 1]) / 4]
    rows = [leg.poly2leg(h.coef) for h in herm]
    for k in range(2, q - 1):
        c = np.zeros(k + 1)
        c[k] = 1.0
        r = leg.legint(c, m=2, lbnd=-1)
        # scaled to a largest value 1 on [-1, 1] (the bubbles shrink like 1/k^2: unscaled,
        # the mass matrix's condition grows with the degree)
        t = np.linspace(-1.0, 1.0, 4 * q + 1)
        rows.append(r / np.abs(leg.legval(t, r)).max())
    out = np.zeros((len(rows), q + 1))
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    out.setflags(write=False)
    return (out,)


def _c1_eval(q: int, t, d: int = 0) -> np.ndarray:
    """(len(t), q + 1): the local C1 functions (d-th derivative in t) at t."""
    (C,) = c1_local(q)
    out = np.empty((len(t), C.shape[0]))
    for i, c in enumerate(C):
        out[:, i] = leg.legval(t, leg.legder(c, d) if d else c)
    return out


@dataclass(frozen=True)
class EBBasis(ElementBasis):
    """The basis of an Euler-Bernoulli model: what consumers ask to reconstruct fields
    (the same interface as :class:`~phsdesign.plant.galerkin.GalerkinBasis`)."""

    method: str
    edges: np.ndarray
    degree: int
    mass: str
    kinds: tuple
    T: tuple
    scheme: str
    dofs: tuple          # per variable (E, nloc) global index, -1 where dropped
    sizes: tuple
    inverse_L: tuple     # per variable None or 1/L (co-energy variable)
    #: (end, component) of the rigid bodies merged into the end's C1 functions
    #: (:func:`merged_bodies`): no states of their own.
    merged_bodies: tuple = ()

    def c1(self, i) -> bool:
        """Variable i lies in the C1 space."""
        i = self._index(i)
        return (i == 0) == (self.scheme == "A")

    def size(self, i) -> int:
        return self.sizes[self._index(i)]

    def _element_dofs(self, i) -> np.ndarray:
        return self.dofs[self._index(i)]

    def _inv(self, i):
        return self.inverse_L[self._index(i)]

    def _shape(self, i, t, he) -> np.ndarray:
        """Its local functions, the slope functions scaled to physical slopes."""
        return self._local(i, t) * self._scale(i, he)

    def _integral_points(self, order: int) -> int:
        return self.degree + order + 3

    def _local(self, i, t, d=0):
        """Local functions of variable i at reference points t (d-th derivative in t)."""
        if self.c1(i):
            return _c1_eval(self.degree + 1, t, d)
        nodes = gauss(self.degree)[0]
        if d:
            raise ValueError("derivatives of the discontinuous space are not used")
        return lagrange(nodes, t)

    def _scale(self, i, he):
        """Per element, the factor of each local function that makes the global slope
        dofs physical derivatives (slope functions times h_e / 2)."""
        n = self.dofs[self._index(i)].shape[1]
        s = np.ones((len(he), n))
        if self.c1(i):
            s[:, 1] = s[:, 3] = he / 2
        return s

    def node_positions(self, i) -> np.ndarray:
        """Positions of the functions of variable i (C1: a slope shares its node's
        position, a bubble sits at its element's middle)."""
        i = self._index(i)
        x0, he = self.edges[:-1], np.diff(self.edges)
        dofs = self.dofs[i]
        if self.c1(i):
            q = self.degree + 1
            t = np.r_[-1.0, -1.0, 1.0, 1.0, np.linspace(-1, 1, q - 1)[1:-1]] \
                if q > 3 else np.array([-1.0, -1.0, 1.0, 1.0])
        else:
            t = gauss(self.degree)[0]
        z = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        out = np.empty(self.size(i))
        keep = dofs >= 0
        out[dofs[keep]] = z[keep]
        return out

    def _to_state(self, i, M):
        T = self.T[self._index(i)]
        return M @ T

    def values(self, i, z) -> np.ndarray:
        """(len(z), size): energy variable i at z from its block of the state."""
        return self._to_state(i, self._raw_values(i, z))

    def end_value(self, i, end: str, derivative: int = 0, L=None) -> np.ndarray:
        """Row r (size(i),) with r @ x_i = the co-energy of variable i (derivative 0) or
        its z-derivative (1) at the end: a C1 co-energy's end dofs are exactly these;
        a discontinuous field's is L(end) times its energy variable's end polynomial
        (``L``: the value of L_i there; its derivative taken as 0)."""
        i = self._index(i)
        e = 0 if end == "left" else self.n_elements - 1
        t = np.array([-1.0 if end == "left" else 1.0])
        he = self.edges[e + 1] - self.edges[e]
        if self.c1(i):
            Phi = _c1_eval(self.degree + 1, t, derivative)[0] * self._scale(
                i, np.array([he]))[0] * (2.0 / he) ** derivative
        else:
            nodes = gauss(self.degree)[0]
            Phi = (lagrange_dx(nodes, t) * (2.0 / he) if derivative else
                   lagrange(nodes, t))[0]
        row = np.zeros(self.size(i))
        for j, d in enumerate(self.dofs[i][e]):
            if d >= 0:
                row[d] += Phi[j]
        out = row @ self.T[i]
        return out if self.c1(i) else float(L) * out

    def load(self, i, fn) -> np.ndarray:
        """State block of variable i whose co-energy is the (weighted) L2 projection of
        ``fn``: x_i = T_i^T int phi fn (/ L for a co-energy variable)."""
        i = self._index(i)
        tq, wq = gauss(self.degree + 6)
        x0, he = self.edges[:-1], np.diff(self.edges)
        zq = x0[:, None] + (tq[None, :] + 1.0) * he[:, None] / 2
        f = np.broadcast_to(np.asarray(fn(zq), float), zq.shape)
        inv = self.inverse_L[i]
        if inv is not None:
            f = f * np.broadcast_to(np.asarray(inv(zq), float), zq.shape)
        Phi = self._local(i, tq)
        loc = np.einsum("eq,qj->ej", f * wq[None, :] * he[:, None] / 2, Phi)
        loc = loc * self._scale(i, he)
        b = np.zeros(self.size(i))
        dofs = self.dofs[i]
        keep = dofs >= 0
        np.add.at(b, dofs[keep], loc[keep])
        return self.T[i].T @ b


def _c1_dofs(E: int, q: int, drop: dict) -> tuple[np.ndarray, int]:
    """(E, q + 1) global indices of the local C1 functions (value, slope at the left
    node, value, slope at the right node, bubbles) and their count; ``drop``:
    {("left"|"right", "value"|"slope")} set of dropped end functions."""
    nb = q - 3
    raw = np.zeros((E, q + 1), int)
    for e in range(E):
        base = e * (2 + nb)
        raw[e, :4] = [base, base + 1, base + 2 + nb, base + 3 + nb]
        raw[e, 4:] = base + 2 + np.arange(nb)
    total = E * (2 + nb) + 2
    dead = set()
    if ("left", "value") in drop:
        dead.add(0)
    if ("left", "slope") in drop:
        dead.add(1)
    if ("right", "value") in drop:
        dead.add(total - 2)
    if ("right", "slope") in drop:
        dead.add(total - 1)
    keep = np.array([k not in dead for k in range(total)])
    new = np.cumsum(keep) - 1
    out = np.where(keep[raw], new[raw], -1)
    return out, int(keep.sum())


def scheme(pde: PortHamiltonianPDE) -> str:
    """``A`` (force and torque ports, with any bodies merged into the end functions) or
    ``B`` (velocity ports, or bodies without force or torque ports); ConfigError for
    velocity ports beside force or torque ports."""
    comps = COMPONENTS["euler_bernoulli"]  # (effort, flow, body key) per pair
    kind_a, kind_b, bodies = [], [], []
    for end in ("left", "right"):
        for t, (effort, flow, body) in zip(pde.terminations[end], comps, strict=True):
            if t.given == "effort" and t.port is not None:
                kind_a.append(f"a {effort} port at the {end} end")
            elif t.given == "flow" and t.body is not None:
                bodies.append(f"a body's {body} at the {end} end")
            elif t.given == "flow" and t.port is not None:
                kind_b.append(f"{'an' if flow[0] in 'aeiou' else 'a'} {flow} port at the "
                              f"{end} end")
    if kind_a and kind_b:
        raise ConfigError("plant.boundary", "ports of one causality on the Euler-Bernoulli "
                          "beam (force and torque ports, with or without bodies; or "
                          "velocity ports)", f"{kind_a[0]} and {kind_b[0]}")
    return "A" if kind_a else ("B" if kind_b or bodies else "A")


def merged_bodies(pde: PortHamiltonianPDE, sch: str | None = None) -> tuple:
    """(end, component) of the rigid bodies of a beam integrated by scheme ``A`` (force
    or torque ports): merged into the end's value (mass) or slope (inertia) function,
    no states (module docstring). Under ``B`` the bodies are states."""
    sch = scheme(pde) if sch is None else sch
    return tuple((end, k) for end, k, _, _ in pde.bodies) if sch == "A" else ()


def discretize(pde: PortHamiltonianPDE, N: int, method: str = "fem", degree: int | None = 2,
               mass: str | None = None, sparse: bool = False, symmetrize: bool = True):
    """The mixed Galerkin model of the Euler-Bernoulli ``pde`` with N functions per
    variable (module docstring); a :class:`~phsdesign.plant.discretize.PHSystem` in
    energy coordinates whose ``basis`` is an :class:`EBBasis`."""
    from .discretize import PHSystem

    if int(N) != N or N < 1:
        raise ConfigError("plant.n_c", "a positive multiple of the number of variables",
                          f"{N} functions per variable")
    N = int(N)
    if mass not in (None, "consistent"):
        raise ConfigError("plant.discretization.mass", "consistent for the Euler-Bernoulli "
                          "beam (its C1 space has no lumped mass)", repr(mass))
    if method == "fem" and int(degree) < 2:
        raise ConfigError("plant.discretization.degree", "a degree >= 2 for the "
                          "Euler-Bernoulli beam (C1 cubics and linear curvatures)",
                          repr(degree))
    a, b = pde.domain
    breaks = pde.breaks
    edges, p = mesh_for(N, method, degree, pde.domain, breaks,
                        segment_weights(pde) if breaks else None)
    if p < 2:
        raise ConfigError("plant.n_c", "at least 2 functions per variable and element (the "
                          "C1 space starts at the cubics)", f"{N} per variable")
    E = len(edges) - 1
    q = p + 1
    sch = scheme(pde)
    damp = pde.damping or {}
    kv, visc = damp.get("kelvin_voigt") or {}, damp.get("viscous") or {}
    if kv and sch == "B":
        raise ConfigError("plant.damping.kelvin_voigt", "no Kelvin-Voigt damping with "
                          "velocity ports or bodies (not built)", repr(sorted(kv)))
    coeffs = list(pde.L_diag) + list(kv.values()) + list(visc.values())
    varying = not all(_is_constant(f, a, b) for f in coeffs)
    # end functions dropped: A holds velocities (value: w_t, slope: w_zt), B frees
    # moments (value: M = 0 for the rotation, slope: M' = 0 for the translation)
    drop = set()
    for end in ("left", "right"):
        tr, rot = pde.terminations[end]
        if sch == "A":  # a merged body's end moves
            if tr.given == "flow" and tr.port is None and tr.body is None:
                drop.add((end, "value"))
            if rot.given == "flow" and rot.port is None and rot.body is None:
                drop.add((end, "slope"))
        else:
            if tr.given == "effort" and tr.port is None:
                drop.add((end, "slope"))
            if rot.given == "effort" and rot.port is None:
                drop.add((end, "value"))
    c1v = 0 if sch == "A" else 1          # the C1 variable (momentum in A, curvature in B)
    l2v = 1 - c1v
    c1dofs, nc1 = _c1_dofs(E, q, drop)
    l2dofs = np.arange(E * p).reshape(E, p)
    dofs = [None, None]
    dofs[c1v], dofs[l2v] = c1dofs, l2dofs
    sizes = [0, 0]
    sizes[c1v], sizes[l2v] = nc1, E * p
    x0, he = edges[:-1], np.diff(edges)
    nq = q + 2 + (q if varying else 0)
    tq, wq = gauss(nq)
    tc = np.clip(tq, -1 + 1e-13, 1 - 1e-13)
    zq = x0[:, None] + (tc[None, :] + 1.0) * he[:, None] / 2
    W = wq[None, :] * he[:, None] / 2                    # (E, nq) physical weights
    scale = np.ones((E, q + 1))
    scale[:, 1] = scale[:, 3] = he / 2

    def local(v, d=0):
        """(E, nq, nloc): variable v's local functions (d-th physical derivative)."""
        if v == c1v:
            F = _c1_eval(q, tq, d)[None, :, :] * scale[:, None, :]
            return F * ((2.0 / he) ** d)[:, None, None]
        return np.broadcast_to(lagrange(gauss(p)[0], tq)[None], (E, nq, p))

    def form(r, c, coef=None, dr=0, dc=0):
        wq_ = W if coef is None else W * np.broadcast_to(np.asarray(coef(zq), float),
                                                           zq.shape)
        loc = np.einsum("eqi,eq,eqj->eij", local(r, dr), wq_, local(c, dc))
        rows = np.broadcast_to(dofs[r][:, :, None], loc.shape).ravel()
        cols = np.broadcast_to(dofs[c][:, None, :], loc.shape).ravel()
        keep = (rows >= 0) & (cols >= 0)
        M = sps.coo_matrix((loc.ravel()[keep], (rows[keep], cols[keep])),
                           shape=(sizes[r], sizes[c])).toarray()
        return M

    def end_dof(k, end):
        """Global C1 index of component k (0 translation, 1 rotation) at ``end``: the
        end's value function for the translation under A (w_t) and for the rotation
        under B (M), the slope function otherwise; -1 where the end holds it."""
        which = ("value" if k == 0 else "slope") if sch == "A" else \
            ("slope" if k == 0 else "value")
        e_loc = (0 if which == "value" else 1) if end == "left" else \
            (2 if which == "value" else 3)
        return c1dofs[0 if end == "left" else E - 1, e_loc]

    inv_L = [None, None]
    inv_L[c1v] = (lambda z, f=pde.L_diag[c1v]: 1.0 / np.asarray(f(z), float))
    merged = merged_bodies(pde, sch)
    Ys, Ts = [None, None], [None, None]
    for v in (0, 1):
        if v == c1v:
            Mc = form(v, v, inv_L[v])
            for end, k in merged:  # the body's m w_t(end)^2 (J w_zt(end)^2) / 2
                g = end_dof(k, end)
                Mc[g, g] += float(pde.terminations[end][k].body)
            Cl = np.linalg.cholesky(0.5 * (Mc + Mc.T))
            Ti = sla.solve_triangular(Cl, np.eye(sizes[v]), lower=True).T
            Ys[v] = Ts[v] = Ti
        else:
            M = form(v, v)
            K = form(v, v, pde.L_diag[v])
            try:
                Cl = np.linalg.cholesky(0.5 * (K + K.T))
            except np.linalg.LinAlgError:
                raise ConfigError("plant.parameters", "EI, rho > 0 on the domain",
                                  "an indefinite energy matrix") from None
            Ys[v] = sla.cho_solve(sla.cho_factor(M), Cl)
            Ts[v] = sla.solve_triangular(Cl, np.eye(sizes[v]), lower=True).T
    # D: z2' = (e1)'' and z1' = -(e2)''; the C1 variable carries the second derivative
    if sch == "A":
        G = form(1, 0, dc=2)                 # int phi psi''   (curvature rows)
        D10, D01 = G, -G.T
    else:
        G = form(0, 1, dc=2)                 # int psi phi''   (momentum rows)
        D01, D10 = -G, G.T
    J01 = Ys[0].T @ D01 @ Ys[1]
    J10 = Ys[1].T @ D10 @ Ys[0]
    Z00, Z11 = np.zeros((sizes[0], sizes[0])), np.zeros((sizes[1], sizes[1]))
    J = np.block([[Z00, J01], [J10, Z11]])
    R = np.zeros_like(J)
    for cfn in visc.values():                # viscous damping on the momentum
        R[:sizes[0], :sizes[0]] += Ys[0].T @ form(0, 0, cfn) @ Ys[0]
    if symmetrize:
        J = 0.5 * (J - J.T)
        R = 0.5 * (R + R.T)
    off = [0, sizes[0], sizes[0] + sizes[1]]
    nf = off[2]

    def end_column(k, end):
        """Raw column of component k (0 translation, 1 rotation) at ``end``."""
        col = np.zeros(sizes[c1v])
        g = end_dof(k, end)
        if g < 0:
            raise ConfigError("plant.boundary", "a port on a component that is not held",
                              f"{end} component {k}")
        if sch == "A":
            sign = 1.0
        else:
            sign = (-1.0 if end == "right" else 1.0) if k == 0 else \
                (1.0 if end == "right" else -1.0)
        col[g] = sign
        full = np.zeros(nf)
        full[off[c1v]:off[c1v + 1]] = Ys[c1v].T @ col
        return full

    plist = pde.port_list
    bodies = [bd for bd in pde.bodies if (bd[0], bd[1]) not in merged]
    nb = len(bodies)
    n = nf + nb
    B = np.zeros((n, len(plist)))
    for j, port in enumerate(plist):
        if port.given != "body" or (port.end, port.pair) in merged:
            B[:nf, j] = end_column(port.pair, port.end)  # a merged body's: the end's
    if nb:
        Cb = np.zeros((nf, nb))
        for j, (end, k, m_, pidx) in enumerate(bodies):
            Cb[:, j] = end_column(k, end) / np.sqrt(m_)
            if pidx is not None:
                B[nf + j, pidx] = 1.0 / np.sqrt(m_)
        J = np.block([[J, Cb], [-Cb.T, np.zeros((nb, nb))]])
        R = np.block([[R, np.zeros((nf, nb))], [np.zeros((nb, nf)), np.zeros((nb, nb))]])
    if kv:                                   # Kelvin-Voigt on the bending stress
        tau = next(iter(kv.values()))
        Ct = form(1, 1, lambda z: np.asarray(tau(z), float) * pde.L_diag[1](z))
        T1 = Ts[1]
        JS = J[:, off[1]:off[2]]
        Rk = JS @ (T1.T @ Ct @ T1) @ JS.T
        R = R + (0.5 * (Rk + Rk.T) if symmetrize else Rk)
    if sparse:
        J, R = sps.csr_matrix(J), sps.csr_matrix(R)
        Q = sps.identity(n, format="csr")
    else:
        Q = np.eye(n)
    basis = EBBasis(method, edges, p, "consistent", tuple(pde.kinds), tuple(Ts), sch,
                    tuple(dofs), tuple(sizes), tuple(inv_L), merged)
    grid = {name: basis.node_positions(i) for i, name in enumerate(pde.variables)}
    h = float((b - a) / (N if method == "spectral" else E))
    return PHSystem(J=J, R=R, Q=Q, B=B, grid=grid, h=h, N=N, pde=pde,
                    input_names=pde.input_names, output_names=pde.output_list,
                    basis=basis, offsets=tuple(off))
