"""Closed-loop spectra with error bounds: dense LAPACK eigenvalues, sparse band search.

Every eigenvalue comes with a first-order error bound eps ||A_bal||_F kappa_i (kappa_i
its condition number in the balanced matrix A_bal), so that a spectral abscissa can be
told apart from its numerical noise floor. Dense: LAPACK with balancing. Sparse: the
eigenvalues near the imaginary axis in a frequency band by shift-invert Arnoldi.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import SolverError
from ..numerics import EPS, condition_numbers

#: Eigenvalues computed per shift in the sparse band search.
BAND_K = 40
#: Relative accuracy asked of ARPACK (eigs tol); the backward errors enter the bounds.
ARNOLDI_TOL = 1e-12
#: Band search gives up after this many shifts.
BAND_MAX_SHIFTS = 400
#: Right eigenvectors are kept for this many rightmost eigenvalues.
N_RIGHTMOST = 20


@dataclass(frozen=True)
class Spectrum:
    """Closed-loop eigenvalues with first-order error bounds.

    ``bounds[i] = max(eps, backward error) * ||A_bal||_F * kappa_i``, kappa_i the
    condition number of eigenvalue i of the balanced matrix A_bal (dense: LAPACK
    balancing, sparse: :func:`_balance_sparse`). ``vectors`` holds right eigenvectors
    (original coordinates) of the ``N_RIGHTMOST`` rightmost eigenvalues, in the order of
    ``rightmost``.

    ``discrete``: the eigenvalues are those of a sampled-data loop (stability: spectral
    radius below 1, :attr:`radius`, :attr:`radius_upper`); otherwise of a continuous
    one (spectral abscissa below 0, :attr:`max_real`, :attr:`upper`).
    """

    eig: np.ndarray
    bounds: np.ndarray
    norm_bal: float
    method: str
    rightmost: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    vectors: np.ndarray | None = None
    band: tuple | None = None
    band_depth: float | None = None
    n_shifts: int = 0
    discrete: bool = False

    @property
    def radius(self) -> float:
        """Spectral radius max |lambda|."""
        return float(np.abs(self.eig).max())

    @property
    def radius_upper(self) -> float:
        """Upper end of the spectral radius' error interval."""
        return float(np.max(np.abs(self.eig) + self.bounds))

    @property
    def radius_lower(self) -> float:
        return float(np.max(np.abs(self.eig) - self.bounds))

    @property
    def radius_noise_floor(self) -> float:
        """Stable by eigenvalues iff radius < 1 - radius_noise_floor."""
        return self.radius_upper - self.radius

    @property
    def max_real(self) -> float:
        return float(self.eig.real.max())

    @property
    def upper(self) -> float:
        """Upper end of the abscissa's error interval."""
        return float(np.max(self.eig.real + self.bounds))

    @property
    def lower(self) -> float:
        return float(np.max(self.eig.real - self.bounds))

    @property
    def noise_floor(self) -> float:
        """How far the abscissa may lie above its computed value: stable by eigenvalues
        iff max_real < -noise_floor."""
        return self.upper - self.max_real


def dense_spectrum(Acl: np.ndarray, discrete: bool = False) -> Spectrum:
    """All eigenvalues by LAPACK (balanced, with left and right eigenvectors).

    ``discrete``: eigenvalues of a sampled-data loop; the kept eigenvectors are those of
    the largest |lambda| + bound instead of the largest Re lambda + bound.
    """
    Ab, (scale, _) = sla.matrix_balance(Acl, permute=False, separate=True)
    w, vl, vr = sla.eig(Ab, left=True, right=True)
    kappa = condition_numbers(vl, vr)
    nrm = float(np.linalg.norm(Ab))
    bounds = EPS * nrm * kappa
    key = np.abs(w) + bounds if discrete else w.real + bounds
    top = np.argsort(-key)[:N_RIGHTMOST]
    vec = scale[:, None] * vr[:, top]          # A = T A_bal T^-1, T = diag(scale)
    return Spectrum(w, bounds, nrm, "dense", top, vec, discrete=discrete)


def _balance_sparse(A, iters: int = 50, rtol: float = 1e-6) -> np.ndarray:
    """Diagonal scaling T (powers of 2) minimizing ||T^-1 A T||_F over the off-diagonal
    entries (Osborne's balancing problem), by Newton's method in l = log T.

    log sum_ij a_ij^2 exp(2 (l_j - l_i)) is convex in l; its Hessian is a weighted graph
    Laplacian (sparse), so each step is one sparse solve. Osborne's own sweeps move
    information one grid point per sweep along the chain-like plant and stall on it;
    Newton converges in about a dozen steps (to a norm at or below LAPACK's balancing
    on sizes both can handle).
    """
    import scipy.sparse.linalg as spla  # when used: 15 ms of every import
    A = sp.coo_matrix(A)
    n = A.shape[0]
    off = (A.row != A.col) & (A.data != 0)
    i, j = A.row[off], A.col[off]
    la = np.log(A.data[off] ** 2)
    la -= la.max()
    lt = np.zeros(n)

    def logf(x):
        e = la + 2.0 * (x[j] - x[i])
        mx = e.max()
        return mx + np.log(np.exp(e - mx).sum()), e

    F, e = logf(lt)
    for _ in range(iters):
        w = np.exp(e - F)                      # normalized weights, sum 1
        g = 2.0 * (np.bincount(j, w, n) - np.bincount(i, w, n))
        W = sp.coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
        W = W + W.T
        deg = np.asarray(W.sum(axis=1)).ravel()
        # Hessian of f / f (>= that of log f): a Laplacian, regularized on its null space
        H = 4.0 * (sp.diags(deg) - W) + sp.identity(n) * (1e-10 * max(deg.max(), 1e-300))
        dl = -spla.spsolve(H.tocsc(), g)
        step = 1.0
        while True:
            Fn, en = logf(lt + step * dl)
            if Fn <= F + 1e-4 * step * (g @ dl) or step < 1e-8:
                break
            step *= 0.5
        lt = lt + step * dl
        dec = F - Fn
        F, e = Fn, en
        if dec < rtol:
            break
    return 2.0 ** np.round(lt / np.log(2.0))


def band_spectrum(Acl, band: tuple, k: int = BAND_K) -> Spectrum:
    """Closed-loop eigenvalues near the imaginary axis with 0 <= Im lambda <= band[1]
    (and their conjugates), by shift-invert Arnoldi at shifts i omega_j.

    Each shift returns the ``k`` eigenvalues nearest to i omega_j, so every eigenvalue
    in the disc of radius r_j (distance of the farthest one) is found; the next shift
    sits at omega_j + r_j. ``band_depth`` is the guaranteed depth delta: every
    eigenvalue with |Re lambda| <= delta and Im lambda in the band is listed. Left
    eigenvectors (Arnoldi on the adjoint with the same LU factors) give the condition
    numbers.
    """
    import scipy.sparse.linalg as spla  # when used: 15 ms of every import
    lo, hi = float(band[0]), float(band[1])
    n = Acl.shape[0]
    k = int(min(k, n - 2))
    t = _balance_sparse(Acl)
    Ab = (sp.diags(1.0 / t) @ Acl @ sp.diags(t)).tocsc().astype(complex)
    nrm = float(spla.norm(Ab))
    eye = sp.identity(n, format="csc", dtype=complex)
    vals, bnds, vecs, centers, radii = [], [], [], [], []
    omega = lo
    rng = np.random.default_rng(0)
    v0 = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    while True:
        sigma = 1j * omega
        lu = spla.splu((Ab - sigma * eye).tocsc())
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=complex)
        opH = spla.LinearOperator((n, n), matvec=functools.partial(lu.solve, trans="H"),
                                  dtype=complex)
        # eigenvalues theta of (A - sigma)^-1: lambda = sigma + 1/theta
        th, X = spla.eigs(op, k=k, which="LM", v0=v0, tol=ARNOLDI_TOL)
        thl, Y = spla.eigs(opH, k=min(k + 4, n - 2), which="LM", v0=v0,
                           tol=ARNOLDI_TOL)
        lam = sigma + 1.0 / th
        laml = np.conj(np.conj(sigma) + 1.0 / thl)   # (A - sigma)^-H has conj(theta)
        r = float(np.max(np.abs(lam - sigma)))
        for i in range(len(lam)):
            j = int(np.argmin(np.abs(laml - lam[i])))
            x = X[:, i]
            res = np.linalg.norm(Ab @ x - lam[i] * x) / (nrm * np.linalg.norm(x))
            if abs(laml[j] - lam[i]) <= 1e-6 * max(abs(lam[i]), 1.0):
                y = Y[:, j]
                kap = np.linalg.norm(x) * np.linalg.norm(y) / max(abs(np.vdot(y, x)), 1e-300)
            else:  # no partner among the left eigenvectors: no bound can be given
                kap = np.inf
            vals.append(lam[i])
            bnds.append(max(EPS, res) * nrm * kap)
            vecs.append(t * x)
        centers.append(omega)
        radii.append(r)
        if omega >= hi:
            break
        if len(centers) >= BAND_MAX_SHIFTS:
            raise SolverError(f"band eigenvalues: {BAND_MAX_SHIFTS} shifts did not cover "
                              f"[{lo:.3g}, {hi:.3g}] rad/s (reached {omega:.3g})")
        omega = omega + r
    vals = np.array(vals)
    bnds = np.array(bnds)
    V = np.column_stack(vecs)
    # keep the upper half-plane, drop eigenvalues found by two shifts
    keep = vals.imag >= -1e-12 * np.abs(vals)
    vals, bnds, V = vals[keep], bnds[keep], V[:, keep]
    order = np.argsort(vals.imag)
    vals, bnds, V = vals[order], bnds[order], V[:, order]
    uniq = []
    for i in range(len(vals)):
        if uniq and abs(vals[i] - vals[uniq[-1]]) <= 1e-9 * max(abs(vals[i]), 1.0):
            if bnds[i] < bnds[uniq[-1]]:
                uniq[-1] = i
            continue
        uniq.append(i)
    vals, bnds, V = vals[uniq], bnds[uniq], V[:, uniq]
    inband = (vals.imag >= lo - 1e-12 * hi) & (vals.imag <= hi)
    vals, bnds, V = vals[inband], bnds[inband], V[:, inband]
    # conjugates complete the real spectrum
    cpl = vals.imag > 1e-12 * np.maximum(np.abs(vals), 1.0)
    eig = np.concatenate([vals, np.conj(vals[cpl])])
    bounds = np.concatenate([bnds, bnds[cpl]])
    # guaranteed depth of the union of discs over the band
    ys = np.linspace(lo, hi, 2001)
    c = np.array(centers)[:, None]
    rr = np.array(radii)[:, None]
    depth = float(np.min(np.max(np.sqrt(np.maximum(rr**2 - (ys[None, :] - c)**2, 0)),
                                axis=0)))
    top = np.argsort(-(vals.real + bnds))[:N_RIGHTMOST]
    return Spectrum(eig, bounds, nrm, "sparse", top, V[:, top], band=(lo, hi),
                    band_depth=depth, n_shifts=len(centers))


def plant_spectrum(Ph, band=None) -> np.ndarray:  # Ph: PHSystem
    """Eigenvalues of the refined open-loop plant A_h. Dense and lossless: those of
    the skew-symmetric Q_h^1/2 J_h Q_h^1/2 (exactly imaginary, by a Hermitian solver).
    Sparse: the band, by shift-invert (the plant has no dissipation to balance)."""
    import scipy.sparse.linalg as spla  # when used: 15 ms of every import
    if not Ph.sparse:
        if Ph.lossless:
            sq = np.sqrt(Ph.q)
            S = sq[:, None] * Ph.J * sq[None, :]
            mu = np.linalg.eigvalsh(1j * S)
            return -1j * mu
        return np.linalg.eigvals(Ph.A)
    lo, hi = band
    A = Ph.A.tocsc().astype(complex)
    n = A.shape[0]
    k = int(min(BAND_K, n - 2))
    eye = sp.identity(n, format="csc", dtype=complex)
    out = []
    omega = lo
    scale = max(hi, 1.0)
    while True:
        # off the axis: the lossless plant's eigenvalues lie on it
        sigma = 1e-6 * scale + 1j * omega
        lu = spla.splu((A - sigma * eye).tocsc())
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=complex)
        th = spla.eigs(op, k=k, which="LM", return_eigenvectors=False, tol=ARNOLDI_TOL)
        lam = sigma + 1.0 / th
        out.append(lam)
        r = float(np.max(np.abs(lam - sigma)))
        if omega >= hi or len(out) >= BAND_MAX_SHIFTS:
            break
        omega += r
    v = np.concatenate(out)
    v = v[(v.imag >= -1e-12 * np.abs(v)) & (v.imag <= hi)]
    v = v[np.argsort(v.imag)]
    keep = np.r_[True, np.abs(np.diff(v)) > 1e-9 * np.maximum(np.abs(v[1:]), 1.0)]
    v = v[keep]
    cpl = v.imag > 1e-12 * np.maximum(np.abs(v), 1.0)
    return np.concatenate([v, np.conj(v[cpl])])


