"""Mixed Galerkin port-Hamiltonian discretizations: finite elements and one spectral element.

The plant of eq. (Sys:Plant), dz/dt = P1 (L z)' + (P0 - G0) L z, with its energy
variables in conjugate (strain, momentum) pairs, is discretized by the partitioned
finite element method (Cardoso-Ribeiro, Matignon & Lefevre 2021): strains in V_s
(polynomials of degree p - 1 on each element, discontinuous), momenta in V_m
(continuous polynomials of degree p that vanish at the clamped end zeta = a). Per
variable both spaces have N = E p functions on E elements, so n_c = N x (number of
variables) keeps its meaning. ``spectral`` is one element of degree N (strains in
P_{N-1}, momenta in P_N): spectral accuracy for smooth coefficients.

Weak forms, with test functions phi in V_s and psi in V_m and the co-energies
e_i = L_i z_i replaced by their L2 projections e^_i onto the space of z_i:

    strain q:    int phi dz_q/dt = sigma int phi (e^_p)'  + sum_c P0[q,c] int phi e^_c
    momentum p:  int psi dz_p/dt = sigma psi(b) u_q - sigma int psi' e^_q + ...

(sigma = P1[q, p]). The momentum equations are integrated by parts, so the boundary
effort u_q at zeta = b (a force, a torque) enters weakly and an un-actuated effort
vanishes there naturally (free end); psi(a) = 0 is the clamped end. With mass matrices
M, the energy matrix K (int phi L phi^T) and D (the P1 and P0 terms, skew by
construction) this is

    x^' = M^-1 (D - R_G) e^ + M^-1 Bu u,   e^ = M^-1 K x^,

a port-Hamiltonian system with Q = K, J = M^-1 D M^-1, R = M^-1 R_G M^-1 and output
y = Bu^T e^ = sigma e^_p(b): the exact boundary velocity (for a constant L_p) at b,
the collocated output of the PDE with its sign (as :mod:`phsdesign.plant.exact`).

Coordinates. The state of a :class:`PHSystem` built here is in energy coordinates:
x = C^T x^ with K = C C^T, so that Q = I and H = |x|^2 / 2. The weights the designer
gives (Q_LQR = w I, R_c = alpha I) then mean the same thing for every n_c, element
degree and basis (Q_LQR = w I penalizes 2 w H). In raw coefficients Q spans ten
orders of magnitude at n_c = 80 and R_c = alpha I would be admissible only for alpha
below 1e-35 (NUMERICS.md).

Mass. ``lumped`` (the default of ``fem``) integrates strain products on the p Gauss
points and momentum products on the p + 1 Gauss-Lobatto points of each element, the
nodes of the bases: M, K and the damping are diagonal and J, R are sparse (banded),
so refined plants of 1e5 states fit. Degree 1 is then the lowest-order PFEM with a
trapezoidal mass, a staggered scheme in its own right. ``consistent`` (the default of
``spectral``) integrates exactly for constant coefficients (p + 2 Gauss points, 2p + 2
when a coefficient varies); J is then dense.

Damping. Viscous damping c on a momentum is an R_G block int psi c psi^T. Kelvin-Voigt
damping tau on a strain s adds tau L_s ds/dt to its stress; as on the staggered grid
(:mod:`phsdesign.plant.damping`) this gives R = J S C_tau S^T J^T >= 0 with
C_tau = int phi tau L_s phi^T, because J has no strain-strain block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from ..errors import ConfigError
from .models import PortHamiltonianPDE
from .quadrature import gauss, lagrange, lagrange_dx, lobatto

#: Sample points at which a coefficient is tested for being constant.
_SAMPLES = 101


def _is_constant(fn, a, b) -> bool:
    z = np.linspace(a, b, _SAMPLES)
    v = np.broadcast_to(np.asarray(fn(z), float), z.shape)
    return bool(np.ptp(v) <= 1e-14 * max(np.abs(v).max(), 1e-300))


@dataclass(frozen=True)
class GalerkinBasis:
    """The basis of a mixed Galerkin model: what consumers ask to reconstruct fields.

    Attributes
    ----------
    method : str
        ``"fem"`` or ``"spectral"``.
    edges : ndarray (E + 1,)
        Element boundaries.
    degree : int
        p: strains of degree p - 1, momenta of degree p on each element.
    mass : str
        ``"lumped"`` or ``"consistent"``.
    kinds : tuple of str
        ``"strain"`` or ``"momentum"`` per variable.
    T : tuple
        Per variable, x^_i = T_i x_i maps the energy coordinates of the state to the
        coefficients of the nodal basis (a vector: diagonal; or a matrix).
    rules : dict
        The quadrature rule (nodes, weights on [-1, 1]) of each pair of kinds.
    """

    method: str
    edges: np.ndarray
    degree: int
    mass: str
    kinds: tuple
    T: tuple
    rules: dict

    @property
    def n_elements(self) -> int:
        return len(self.edges) - 1

    @property
    def N(self) -> int:
        return self.n_elements * self.degree

    def local_nodes(self, kind: str) -> np.ndarray:
        return gauss(self.degree)[0] if kind == "strain" else lobatto(self.degree + 1)[0]

    def _dofs(self, kind: str) -> np.ndarray:
        return dof_map(kind, self.n_elements, self.degree)

    def node_positions(self, kind: str) -> np.ndarray:
        """Physical positions of the N nodal functions of a variable of ``kind``."""
        t = self.local_nodes(kind)
        x0, he = self.edges[:-1], np.diff(self.edges)
        z = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        dofs = self._dofs(kind)
        out = np.empty(self.N)
        keep = dofs >= 0
        out[dofs[keep]] = z[keep]
        return out

    def _to_state(self, i: int, M: np.ndarray) -> np.ndarray:
        """Columns over nodal coefficients of variable i -> columns over its energy
        coordinates (right-multiply by T_i)."""
        T = self.T[i]
        return M * T[None, :] if T.ndim == 1 else M @ T

    def values(self, i: int, z) -> np.ndarray:
        """(len(z), N): the value of energy variable ``i`` at ``z`` from its block of
        the state."""
        z = np.atleast_1d(np.asarray(z, float))
        kind = self.kinds[i]
        e = np.clip(np.searchsorted(self.edges, z, side="right") - 1, 0, self.n_elements - 1)
        x0, he = self.edges[e], self.edges[e + 1] - self.edges[e]
        t = 2.0 * (z - x0) / he - 1.0
        Phi = lagrange(self.local_nodes(kind), t)
        dofs = self._dofs(kind)[e]
        out = np.zeros((len(z), self.N))
        rows = np.repeat(np.arange(len(z)), Phi.shape[1])
        cols = dofs.ravel()
        keep = cols >= 0
        np.add.at(out, (rows[keep], cols[keep]), Phi.ravel()[keep])
        return self._to_state(i, out)

    def integral(self, i: int, z, order: int = 1) -> np.ndarray:
        """(len(z), N): int_a^z (z - t)^(order-1) / (order-1)! z_i(t) dt, exactly
        (Gauss quadrature of degree enough for the polynomial integrand). order 2 is
        the double integral (Cauchy's formula), e.g. w = int (z1 + int z3)."""
        z = np.atleast_1d(np.asarray(z, float))
        kind = self.kinds[i]
        tq, wq = gauss(self.degree + order + 1)
        nodes = self.local_nodes(kind)
        dofs = self._dofs(kind)
        out = np.zeros((len(z), self.N))
        fact = float(np.prod(np.arange(1, order)))
        for e in range(self.n_elements):
            lo = self.edges[e]
            hi = np.minimum(z, self.edges[e + 1])
            act = np.flatnonzero(hi > lo)
            if not len(act):
                continue
            he = self.edges[e + 1] - lo
            width = hi[act] - lo                                   # (k,)
            tt = lo + (tq[None, :] + 1.0) * width[:, None] / 2     # (k, nq) physical
            ww = wq[None, :] * width[:, None] / 2
            ker = ww * (z[act, None] - tt) ** (order - 1) / fact
            Phi = lagrange(nodes, (2.0 * (tt.ravel() - lo) / he - 1.0))
            Phi = Phi.reshape(len(act), len(tq), -1)
            loc = np.einsum("kq,kqj->kj", ker, Phi)
            for j, d in enumerate(dofs[e]):
                if d >= 0:
                    out[act, d] += loc[:, j]
        return self._to_state(i, out)

    def load(self, i: int, fn) -> np.ndarray:
        """State block of variable ``i`` whose projected co-energy e^_i is the L2
        projection of ``fn`` (a callable of zeta): x_i = T_i^T int phi fn, by the
        quadrature of the mass matrix. Used for static equilibria: with the exact
        stresses projected, J e + B u = 0 holds for the discrete model."""
        kind = self.kinds[i]
        t, w = self.rules[(kind, kind)]
        nodes = self.local_nodes(kind)
        Phi = lagrange(nodes, t)
        x0, he = self.edges[:-1], np.diff(self.edges)
        zq = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        f = np.broadcast_to(np.asarray(fn(zq), float), zq.shape)
        loc = np.einsum("eq,qj->ej", f * w[None, :] * he[:, None] / 2, Phi)
        b = np.zeros(self.N)
        dofs = self._dofs(kind)
        keep = dofs >= 0
        np.add.at(b, dofs[keep], loc[keep])
        T = self.T[i]
        return T * b if T.ndim == 1 else T.T @ b


def dof_map(kind: str, E: int, p: int) -> np.ndarray:
    """(E, nloc) global index of each local function of E elements of degree p: strains
    element by element, momenta continuous across elements (shared end nodes); -1 where
    clamped (psi(a) = 0)."""
    if kind == "strain":
        return np.arange(E * p).reshape(E, p)
    return (np.arange(E)[:, None] * p + np.arange(p + 1)[None, :]) - 1


def mesh_for(N: int, method: str, degree: int | None, domain) -> tuple[np.ndarray, int]:
    """Element boundaries and degree for N functions per variable."""
    a, b = domain
    if method == "spectral":
        return np.array([a, b], float), int(N)
    p = int(degree)
    if N % p:
        raise ConfigError("plant.n_c", f"a multiple of (number of variables) x degree "
                          f"{p} (fem elements of degree {p} have {p} functions per "
                          "variable each)", f"{N} functions per variable")
    return np.linspace(a, b, N // p + 1), p


def _rules(p: int, mass: str, varying: bool) -> dict:
    if mass == "lumped":
        return {("strain", "strain"): gauss(p), ("momentum", "momentum"): lobatto(p + 1),
                ("strain", "momentum"): gauss(p + 1), ("momentum", "strain"): gauss(p + 1)}
    nq = p + 2 + (p if varying else 0)
    r = gauss(nq)
    return {(k1, k2): r for k1 in ("strain", "momentum") for k2 in ("strain", "momentum")}


def discretize(pde: PortHamiltonianPDE, N: int, method: str = "fem", degree: int | None = 1,
               mass: str | None = None, sparse: bool = False, symmetrize: bool = True):
    """The mixed Galerkin model of ``pde`` with N functions per variable.

    Returns a :class:`~phsdesign.plant.discretize.PHSystem` in energy coordinates
    (Q = I) whose ``basis`` is a :class:`GalerkinBasis`. ``method``: ``fem`` (elements
    of ``degree`` p) or ``spectral`` (one element of degree N). ``mass``: ``lumped``
    or ``consistent`` (defaults: lumped for fem, consistent for spectral). ``sparse``
    returns CSR matrices (dense content for a consistent mass). ``symmetrize=False``
    returns J and R as assembled, before their round-off asymmetry is removed (the
    tests check that assembly, not the symmetrization).
    """
    from .discretize import PHSystem

    if int(N) != N or N < 1:
        raise ConfigError("plant.n_c", "a positive multiple of the number of variables",
                          f"{N} functions per variable")
    N = int(N)
    mass = mass or ("consistent" if method == "spectral" else "lumped")
    a, b = pde.domain
    edges, p = mesh_for(N, method, degree, pde.domain)
    E = len(edges) - 1
    n, kinds = pde.n, pde.kinds
    damp = getattr(pde, "damping", None) or {}
    kv, visc = damp.get("kelvin_voigt") or {}, damp.get("viscous") or {}
    coeffs = list(pde.L_diag) + list(kv.values()) + list(visc.values())
    varying = not all(_is_constant(f, a, b) for f in coeffs)
    rules = _rules(p, mass, varying)
    nodes = {"strain": gauss(p)[0], "momentum": lobatto(p + 1)[0]}
    x0, he = edges[:-1], np.diff(edges)
    dofs = {k: dof_map(k, E, p) for k in ("strain", "momentum")}

    def form(kr, kc, coef=None, deriv=False):
        """Global N x N matrix of int phi_r coef phi_c (phi_c' with ``deriv``), CSR."""
        t, w = rules[(kr, kc)]
        Pr = lagrange(nodes[kr], t)
        Pc = lagrange_dx(nodes[kc], t) if deriv else lagrange(nodes[kc], t)
        zq = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        wq = w[None, :] * he[:, None] / 2
        if coef is not None:
            wq = wq * np.broadcast_to(np.asarray(coef(zq), float), zq.shape)
        if deriv:
            wq = wq * (2.0 / he)[:, None]
        loc = np.einsum("qi,eq,qj->eij", Pr, wq, Pc)
        rows = np.broadcast_to(dofs[kr][:, :, None], loc.shape).ravel()
        cols = np.broadcast_to(dofs[kc][:, None, :], loc.shape).ravel()
        keep = (rows >= 0) & (cols >= 0)
        M = sps.coo_matrix((loc.ravel()[keep], (rows[keep], cols[keep])), shape=(N, N))
        M = M.tocsr()
        M.eliminate_zeros()
        return M

    lumped = mass == "lumped"
    # per variable: mass M_i, energy K_i, and Y_i = M_i^-1 C_i, T_i = C_i^-T (K = C C^T)
    Ys, Ts = [], []
    for i, k in enumerate(kinds):
        M = form(k, k)
        K = form(k, k, pde.L_diag[i])
        if lumped:
            m, kd = M.diagonal(), K.diagonal()
            if not np.all(np.isfinite(kd)) or kd.min() <= 0:
                raise ConfigError("plant.parameters", "L(zeta) > 0 at every node",
                                  f"min {kd.min():.4g}")
            c = np.sqrt(kd)
            Ys.append(c / m)
            Ts.append(1.0 / c)
        else:
            Md, Kd = M.toarray(), K.toarray()
            try:
                Cl = np.linalg.cholesky(0.5 * (Kd + Kd.T))
            except np.linalg.LinAlgError:
                raise ConfigError("plant.parameters", "L(zeta) > 0 on the domain (a "
                                  "positive definite energy matrix)", "an indefinite one") \
                    from None
            Ys.append(sla.cho_solve(sla.cho_factor(Md), Cl))
            Ts.append(sla.solve_triangular(Cl, np.eye(N), lower=True).T)  # C^-T

    def congruence(X, r, c):
        """Y_r^T X Y_c (the blocks of J, R in energy coordinates)."""
        Yr, Yc = Ys[r], Ys[c]
        if lumped:
            return sps.diags(Yr) @ X @ sps.diags(Yc)
        return Yr.T @ (X @ Yc)

    Jb = [[None] * n for _ in range(n)]
    Rb = [[None] * n for _ in range(n)]

    def add(blocks, r, c, X):
        blocks[r][c] = X if blocks[r][c] is None else blocks[r][c] + X

    for q, pm in pde.pairs:
        s = pde.P1[q, pm]
        G = form("strain", "momentum", deriv=True)           # int phi_q psi_p'
        add(Jb, q, pm, congruence(s * G, q, pm))
        add(Jb, pm, q, congruence(-s * G.T, pm, q))
    P0 = 0.5 * (pde.P0 - pde.P0.T)
    for r in range(n):
        for c in range(n):
            if r != c and P0[r, c] != 0:
                add(Jb, r, c, congruence(P0[r, c] * form(kinds[r], kinds[c]), r, c))
    G0 = 0.5 * (pde.G0 + pde.G0.T)
    for r in range(n):
        for c in range(n):
            if G0[r, c] != 0:
                add(Rb, r, c, congruence(G0[r, c] * form(kinds[r], kinds[c]), r, c))
    for pm, cfn in visc.items():
        add(Rb, pm, pm, congruence(form("momentum", "momentum", cfn), pm, pm))

    def assemble(blocks):
        Z = sps.csr_matrix((N, N))
        if lumped:
            return sps.bmat([[X if X is not None else Z for X in row] for row in blocks],
                            format="csr")
        return np.block([[np.asarray(X.toarray() if sps.issparse(X) else X)
                          if X is not None else np.zeros((N, N)) for X in row]
                         for row in blocks])

    J = assemble(Jb)
    R = assemble(Rb)
    if symmetrize:
        J = 0.5 * (J - J.T)
        R = 0.5 * (R + R.T)

    nc = n * N
    Bcols = []
    last = N - 1  # the momentum function of the node at b
    for qi in pde.ports.values():
        col = np.zeros(nc)
        for q, pm in pde.pairs:
            if q == qi:
                col[pm * N + last] += pde.P1[qi, pm]
        Bcols.append(col)
    Bu = np.column_stack(Bcols) if Bcols else np.zeros((nc, 0))
    B = np.zeros_like(Bu)
    for i in range(n):
        blk = slice(i * N, (i + 1) * N)
        B[blk] = (Ys[i][:, None] * Bu[blk]) if lumped else Ys[i].T @ Bu[blk]

    if kv:
        strains = sorted(kv)
        for s1 in strains:
            for s2 in range(n):
                if kinds[s2] == "strain" and Jb[s1][s2] is not None:
                    raise ConfigError("plant.damping.kelvin_voigt", "damped strains that "
                                      "J does not couple to another strain",
                                      f"a P0 coupling of strains {s1} and {s2}")
        cols, mids = [], []
        for s in strains:
            Ct = form("strain", "strain",
                      lambda z, s=s: np.asarray(kv[s](z), float) * pde.L_diag[s](z))
            T = Ts[s]
            mids.append(sps.diags(T * Ct.diagonal() * T) if lumped
                        else T.T @ Ct.toarray() @ T)
            cols.append(np.arange(s * N, (s + 1) * N))
        idx = np.concatenate(cols)
        JS = J[:, idx]
        Cm = sps.block_diag(mids, format="csr") if lumped else sla.block_diag(*mids)
        Rk = JS @ Cm @ JS.T
        R = R + (0.5 * (Rk + Rk.T) if symmetrize else Rk)

    if lumped and not sparse:
        J, R = J.toarray(), R.toarray()
    elif not lumped and sparse:
        J, R = sps.csr_matrix(J), sps.csr_matrix(R)
    if sparse:
        J, R = sps.csr_matrix(J), sps.csr_matrix(R)
        Q = sps.identity(nc, format="csr")
    else:
        Q = np.eye(nc)
    basis = GalerkinBasis(method, edges, p, mass, tuple(kinds), tuple(Ts), rules)
    grid = {name: basis.node_positions(kinds[i]) for i, name in enumerate(pde.variables)}
    # h: the element length of fem; for the one spectral element the mean spacing of its
    # N functions, so that orders fitted against h (exact's convergence table) see N grow
    h = float((b - a) / (N if method == "spectral" else E))
    return PHSystem(J=J, R=R, Q=Q, B=B, grid=grid, h=h, N=N, pde=pde,
                    input_names=tuple(pde.ports),
                    output_names=tuple(pde.output_names.get(p_, p_) for p_ in pde.ports),
                    basis=basis)
