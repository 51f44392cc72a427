"""Structure-preserving finite differences on staggered grids (paper Section 4.1).

With N elements per state variable, h = 2 (b - a) / (2N + 1). Strain variables live at
a + (j - 1/2) h, momentum variables at a + j h, j = 1..N; the last strain point is h
from b, so the boundary effort at b = a + (N + 1/2) h enters as an input. The blocks
are exactly those printed in the paper: D carries 1/h^2, F carries 1/(2h), Q carries h,
so that D h and F h are the first-order difference and the two-point average.

The result is a :class:`PHSystem` (J = -J^T, R = R^T >= 0, Q = Q^T > 0, B) whose energy
H = 1/2 x^T Q x obeys dH/dt = y^T u - x^T Q R Q x exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .damping import damping_matrix
from .models import PortHamiltonianPDE


@dataclass(frozen=True)
class PHSystem:
    """Finite-dimensional port-Hamiltonian system, paper eq. (Sys:DiscretizedPlant).

    x' = (J - R) Q x + B u,  y = B^T Q x.

    The one plant object of phsdesign: design models, refined plants and perturbed or
    damped plants are all of this type. Large refined plants (``sparse``) hold J, R
    and Q as scipy.sparse CSR matrices; the staggered-grid Q is diagonal (:attr:`q`).

    Attributes
    ----------
    J, R, Q : ndarray or scipy.sparse matrix
    B : ndarray
    grid : dict
        Variable name -> coordinates of its N grid points (Galerkin: the nodes of its
        nodal basis functions).
    h : float
        Grid step (fem: element length; spectral: (b - a) / N).
    N : int
        Functions per state variable; n_c = N * (number of variables).
    pde : PortHamiltonianPDE
        The plant this model discretizes (used by the reconstruction helpers).
    input_names, output_names : tuple of str
    basis : GalerkinBasis or None
        The basis of a mixed Galerkin model (:mod:`phsdesign.plant.galerkin`), whose
        state is in energy coordinates (Q = I); None for the staggered grid, whose
        state holds the grid values of the energy variables.
    """

    J: np.ndarray
    R: np.ndarray
    Q: np.ndarray
    B: np.ndarray
    grid: dict
    h: float
    N: int
    pde: PortHamiltonianPDE = field(repr=False)
    input_names: tuple = ()
    output_names: tuple = ()
    basis: object = field(default=None, repr=False)
    #: Start of each variable's block (and the end of the fields) when the variables
    #: have different sizes or rigid bodies follow the fields (their states come after
    #: offsets[-1]); None: every variable has N entries.
    offsets: tuple | None = None

    @property
    def method(self) -> str:
        """The discretization: ``staggered``, ``fem`` or ``spectral``."""
        return "staggered" if self.basis is None else self.basis.method

    @property
    def sparse(self) -> bool:
        """J, R and Q are scipy.sparse matrices."""
        import scipy.sparse as sps

        return sps.issparse(self.J)

    @property
    def q(self) -> np.ndarray:
        """The diagonal of Q."""
        return np.asarray(self.Q.diagonal()).ravel().copy()

    @property
    def A(self):
        """A = (J - R) Q (CSR when sparse)."""
        if self.sparse:
            return ((self.J - self.R) @ self.Q).tocsr()
        return (self.J - self.R) @ self.Q

    @property
    def C(self) -> np.ndarray:
        """C = B^T Q (collocated output)."""
        return np.asarray(self.B.T @ self.Q)

    @property
    def lossless(self) -> bool:
        """R = 0."""
        if self.sparse:
            return self.R.nnz == 0 or abs(self.R).max() == 0
        return not np.any(self.R)

    @property
    def n(self) -> int:
        """State dimension n_c."""
        return self.J.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    def block(self, i: int) -> slice:
        """Slice of the state vector holding variable ``i``."""
        if self.offsets is not None:
            return slice(self.offsets[i], self.offsets[i + 1])
        return slice(i * self.N, (i + 1) * self.N)

    @property
    def body_states(self) -> slice:
        """Slice of the rigid bodies' states (x = momentum / sqrt(m)); empty if none."""
        end = self.offsets[-1] if self.offsets is not None else self.pde.n * self.N
        return slice(end, self.n)

    def energy(self, x: np.ndarray) -> np.ndarray:
        """H = 1/2 x^T Q x; ``x`` may be (n,) or (n, k) (one column per sample)."""
        return 0.5 * np.einsum("i...,i,i...->...", x, self.q, x)

    def structure_errors(self) -> dict:
        """Round-off checks of J = -J^T, R = R^T >= 0, Q = Q^T > 0 (relative)."""
        nJ = max(np.linalg.norm(self.J), 1e-300)
        nR = max(np.linalg.norm(self.R), 1.0)
        nQ = max(np.linalg.norm(self.Q), 1e-300)
        return {
            "J_skew": float(np.linalg.norm(self.J + self.J.T) / nJ),
            "R_sym": float(np.linalg.norm(self.R - self.R.T) / nR),
            "R_min_eig": float(np.linalg.eigvalsh(0.5 * (self.R + self.R.T)).min()),
            "Q_sym": float(np.linalg.norm(self.Q - self.Q.T) / nQ),
            "Q_min_eig": float(np.linalg.eigvalsh(0.5 * (self.Q + self.Q.T)).min()),
        }

    def arrays(self) -> dict:
        """The contract arrays: J R Q B A C and the grid (``grid_<variable>``), h, N."""
        out = {"J": self.J, "R": self.R, "Q": self.Q, "B": self.B, "A": self.A, "C": self.C,
               "h": np.float64(self.h), "N": np.int64(self.N)}
        for name, pts in self.grid.items():
            out[f"grid_{name}"] = pts
        out["discretization"] = np.str_(self.method)
        if self.basis is not None:
            out["degree"] = np.int64(self.basis.degree)
            out["element_edges"] = self.basis.edges
        return out


def grid_step(domain, N: int) -> float:
    """h = 2 (b - a) / (2N + 1) (paper Section 4.1)."""
    a, b = domain
    return 2.0 * (b - a) / (2 * N + 1)


def assemble(pde: PortHamiltonianPDE, N: int, sparse: bool = False):
    """J, R, diag(Q), B and the grid points of the staggered-grid scheme.

    The one implementation of the scheme's rules: P1 pairs give +-D blocks, P0
    couplings I/h (same grid), F or F^T (across grids), G0 gives R blocks I/h, Q =
    h L(zeta_j), and B comes from the last grid point. ``pde.damping`` adds its R
    (:mod:`phsdesign.plant.damping`). With ``sparse`` J and R are CSR matrices (the
    plant is banded: refined plants of 1e4..1e5 states do not fit dense).
    """
    import scipy.sparse as sps

    if int(N) != N or N < 1:
        raise ConfigError("plant.n_c", "a positive multiple of the number of variables",
                          f"{N} elements")
    N = int(N)
    n = pde.n
    a, _ = pde.domain
    h = grid_step(pde.domain, N)
    j = np.arange(1, N + 1)
    half, full = a + (j - 0.5) * h, a + j * h
    pts = [half if k == "strain" else full for k in pde.kinds]
    Id = sps.identity(N, format="csr")
    E = sps.eye(N, k=-1, format="csr")
    D = (Id - E) / h**2  # the paper's D (1/h^2, lower bidiagonal 1, -1)
    F = (Id + E) / (2.0 * h)  # the paper's F (1/(2h), lower bidiagonal 1, 1)
    strain = [k == "strain" for k in pde.kinds]
    Jb = [[None] * n for _ in range(n)]
    Rb = [[None] * n for _ in range(n)]

    def add(blocks, r, c, X):
        blocks[r][c] = X if blocks[r][c] is None else blocks[r][c] + X

    for q, p in pde.pairs:
        s = pde.P1[q, p]
        add(Jb, q, p, s * D)
        add(Jb, p, q, -s * D.T)
    for r in range(n):
        for c in range(n):
            v = pde.P0[r, c]
            if v == 0 or r == c:
                continue
            if strain[r] == strain[c]:
                add(Jb, r, c, v * Id / h)
            elif strain[r]:
                add(Jb, r, c, v * F)
            else:
                add(Jb, r, c, v * F.T)
    for r in range(n):
        for c in range(n):
            g = pde.G0[r, c]
            if g == 0:
                continue
            if strain[r] != strain[c]:
                raise ConfigError("plant.G0", "dissipation coupling variables on the same "
                                  "grid (strain-strain or momentum-momentum)",
                                  f"G0[{r},{c}] = {g} couples a strain and a momentum")
            add(Rb, r, c, g * Id / h)
    Z = sps.csr_matrix((N, N))
    J = sps.bmat([[b if b is not None else Z for b in row] for row in Jb], format="csr")
    R = sps.bmat([[b if b is not None else Z for b in row] for row in Rb], format="csr")

    q = np.concatenate([h * pde.L_at(i, pts[i]) for i in range(n)])
    if not np.all(np.isfinite(q)) or q.min() <= 0:
        raise ConfigError("plant.parameters", "L(zeta) > 0 at every grid point",
                          f"min {q.min():.4g}")

    nc = n * N
    cols = []
    for qi in pde.ports.values():
        col = np.zeros(nc)
        for qq, p in pde.pairs:
            if qq == qi:
                col[p * N + N - 1] += pde.P1[qi, p] / h
        for r in range(n):
            v = pde.P0[r, qi]
            if v == 0 or r == qi:
                continue
            if strain[r]:
                # a strain row coupled to a strain effort at b: not on the grid of x_r
                raise ConfigError("plant.P0", "no strain-strain coupling to an actuated port",
                                  f"P0[{r},{qi}] = {v}")
            col[r * N + N - 1] += v / 2.0
        cols.append(col)
    B = np.column_stack(cols) if cols else np.zeros((nc, 0))
    Rd = damping_matrix(pde, N, h, pts, J, q)  # structural damping (plant.damping)
    if Rd is not None:
        R = (R + sps.csr_matrix(Rd)).tocsr()
    if not sparse:
        J, R = J.toarray(), R.toarray()
    return J, R, q, B, pts


def discretize(pde: PortHamiltonianPDE, N: int, sparse: bool = False) -> PHSystem:
    """Staggered-grid finite differences of ``pde`` with ``N`` elements per variable.

    Left end (zeta = a): the momentum co-energies vanish (clamped / fixed end).
    Right end (zeta = b): the efforts of the ports in ``pde.ports`` are the inputs;
    un-actuated strain efforts vanish (free end).

    For the Timoshenko beam this reproduces the J, Q and B of the paper's Section 4.1
    (with the zero columns of the clamped end removed from B). See :func:`assemble`;
    ``sparse`` gives CSR matrices (refined plants of 1e4..1e5 states).
    """
    if getattr(pde, "coupled", False):
        raise ConfigError("plant.L", "a diagonal L for the staggered grid (a full L, or a "
                          "P1 coupling a strain with several momenta, needs "
                          "plant.discretization fem or spectral)", "a coupled plant")
    if not pde.paper_boundary:
        raise ConfigError("plant.boundary", "the paper's boundary for the staggered grid "
                          "(held at the left end, free or force-driven at the right, no "
                          "bodies): other boundaries need plant.discretization fem or "
                          "spectral", _describe(pde))
    J, R, q, B, pts = assemble(pde, N, sparse=sparse)
    grid = {name: pts[i] for i, name in enumerate(pde.variables)}
    if sparse:
        import scipy.sparse as sps

        Q = sps.diags(q, format="csr")
    else:
        Q = np.diag(q)
    return PHSystem(J=J, R=R, Q=Q, B=B, grid=grid, h=grid_step(pde.domain, int(N)),
                    N=int(N), pde=pde, input_names=tuple(pde.ports),
                    output_names=tuple(pde.output_names.get(p, p) for p in pde.ports))


def _describe(pde: PortHamiltonianPDE) -> str:
    parts = []
    for end in ("left", "right"):
        ts = pde.terminations[end]
        parts.append(f"{end}: " + ", ".join(
            ("body" if t.body is not None else "") +
            (f"{t.given} port" if t.port is not None and t.body is None else
             "" if t.body is not None else ("held" if t.given == "flow" else "free"))
            for t in ts))
    return "; ".join(parts)


def eigenfrequencies(P: PHSystem, k: int | None = None, eigenvalues=None) -> np.ndarray:
    """Positive imaginary parts of lambda(A), ascending (rad/s): the open-loop
    eigenfrequencies of a lossless plant. ``k`` limits the count; ``eigenvalues`` of A,
    when known already, are used instead of computing them."""
    ev = np.linalg.eigvals(P.A) if eigenvalues is None else np.asarray(eigenvalues)
    w = np.sort(ev.imag[ev.imag > 1e-9 * max(np.abs(ev).max(), 1.0)])
    return w if k is None else w[:k]


def plant_summary(P: PHSystem, k: int = 5) -> dict:
    """Sizes, structure checks and the lowest eigenfrequencies."""
    return {"n_c": P.n, "N": P.N, "h": P.h, "inputs": list(P.input_names),
            "structure_errors": P.structure_errors(),
            "lowest_frequencies": eigenfrequencies(P, k).tolist()}
