"""Numerical rules shared by design and analysis: eigenvalue condition numbers and the
imaginary-axis test.

An eigenvalue lambda of a matrix H counts as imaginary when |Re lambda| is within
``noise_factor`` times its own round-off uncertainty eps ||H||_F kappa(lambda), kappa
the eigenvalue condition number ||x|| ||y|| / |y^H x| from the left and right
eigenvectors. A test relative to ||H|| alone fails on this project's problems: ||H||
grows like 1/h^2 under refinement while the lightly damped high-frequency eigenvalues
stay close to the axis (NUMERICS.md). Design uses the rule for Assump:Rc (H_M of eq.
HamiltonianMatrix); the passivity test uses it for the Hamiltonian of the
positive-real lemma.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

EPS = float(np.finfo(float).eps)
#: |Re lambda| within this many times eps ||H||_F kappa(lambda) means "on the axis".
NOISE_FACTOR = 100.0
#: Eigenvalues with |Re| above this fraction of ||H||_F are off the axis whatever their
#: condition number (kappa would have to exceed 1e10); only the others need eigenvectors.
CANDIDATE_RTOL = 1e-6


def condition_numbers(vl: np.ndarray, vr: np.ndarray) -> np.ndarray:
    """kappa_i = ||y_i|| ||x_i|| / |y_i^H x_i| from left (``vl``) and right (``vr``)
    eigenvectors in columns; inf where y^H x vanishes."""
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    with np.errstate(divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1e-300), np.inf)


@dataclass(frozen=True)
class AxisTest:
    """Eigenvalues of H and their distance to the imaginary axis in round-off units.

    ``ratio[i]`` = |Re lambda_i| / (eps ||H||_F kappa_i), inf for eigenvalues too far
    from the axis to need a condition number; ``imaginary`` marks ratio <= noise_factor.
    """

    eigenvalues: np.ndarray
    ratio: np.ndarray
    norm: float
    noise_factor: float

    @property
    def imaginary(self) -> np.ndarray:
        return self.ratio <= self.noise_factor

    @property
    def min_ratio(self) -> float:
        return float(self.ratio.min()) if self.ratio.size else float("inf")

    @property
    def n_rhp(self) -> int:
        """Eigenvalues with positive real part (those on the axis included by sign)."""
        return int(np.sum(self.eigenvalues.real > 0))


def imaginary_axis_test(H: np.ndarray, noise_factor: float = NOISE_FACTOR,
                        candidate_rtol: float = CANDIDATE_RTOL, balance: bool = False,
                        vectors: bool = False) -> AxisTest:
    """Eigenvalues of ``H`` with the imaginary-axis rule of the module docstring.

    The eigenvectors (for the condition numbers) are computed only when some
    eigenvalue has |Re lambda| < candidate_rtol ||H||_F, or always with ``vectors``
    (saves the first pass when candidates are expected). ``balance``: apply the rule
    to the diagonally balanced matrix D^-1 H D (same eigenvalues; its norm and
    condition numbers are those that bound LAPACK's error, which balances too). Design
    keeps the unbalanced, more cautious rule for Assump:Rc.
    """
    if balance:
        H = sla.matrix_balance(H, permute=False)[0]
    nH = float(np.linalg.norm(H))
    ev = np.zeros(0, complex) if vectors else np.linalg.eigvals(H)
    ratio = np.full(ev.shape, np.inf)
    if vectors or (ev.size and np.any(np.abs(ev.real) < candidate_rtol * nH)):
        w, vl, vr = sla.eig(H, left=True, right=True)
        kappa = condition_numbers(vl, vr)
        ev = w
        ratio = np.abs(w.real) / (EPS * max(nH, 1e-300) * kappa)
    return AxisTest(eigenvalues=ev, ratio=ratio, norm=nH, noise_factor=noise_factor)


def axis_test_from_schur(T: np.ndarray, eigenvalues: np.ndarray, norm: float,
                         noise_factor: float = NOISE_FACTOR,
                         candidate_rtol: float = CANDIDATE_RTOL) -> AxisTest:
    """The rule of :func:`imaginary_axis_test` from a real Schur form ``T`` of H (whose
    eigenvalues are ``eigenvalues``, from the same decomposition) and ||H||_F = ``norm``.

    The condition numbers are those of T (invariant under the orthogonal similarity to
    H), and T's eigenvectors are cheap: on the complex Schur form (``rsf2csf``) LAPACK's
    balancing isolates every eigenvalue, so ``eig`` does no Hessenberg reduction and no
    QR sweep, only the triangular back substitutions (0.46 s against 1.7 s for ``eig``
    of H at 640 x 640). As in :func:`imaginary_axis_test`, they are computed only when
    some eigenvalue has |Re lambda| < candidate_rtol ||H||_F.
    """
    ev = np.asarray(eigenvalues, complex)
    ratio = np.full(ev.shape, np.inf)
    if ev.size and np.any(np.abs(ev.real) < candidate_rtol * norm):
        Tc, _ = sla.rsf2csf(T, np.eye(T.shape[0]))
        ev, vl, vr = sla.eig(Tc, left=True, right=True)
        kappa = condition_numbers(vl, vr)
        ratio = np.abs(ev.real) / (EPS * max(norm, 1e-300) * kappa)
    return AxisTest(eigenvalues=ev, ratio=ratio, norm=float(norm), noise_factor=noise_factor)


class FrequencyResponse:
    """G(s) = C (sI - A)^-1 B + D at many points.

    The modal form (C V) diag(1/(s - lambda)) (V^-1 B) + D costs O(n m^2) per point
    after one eigendecomposition; it is checked against linear solves at the ``probe``
    points (error ``rtol`` relative to the largest gain there), and linear solves are used
    when the check fails
    (a defective or badly conditioned eigenvector basis). ``direct(s)`` is always the
    linear solve.
    """

    def __init__(self, A, B, C, D, probe=(), lam=None, V=None, rtol: float = 1e-8):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.modal = False
        if A.shape[0] == 0:
            return
        if lam is None or V is None:
            lam, V = np.linalg.eig(A)
        try:
            self.VB = np.linalg.solve(V, B.astype(complex))
        except np.linalg.LinAlgError:
            return
        self.lam, self.CV = lam, C @ V
        self.modal = True
        probe = np.atleast_1d(np.asarray(probe, dtype=complex))
        if probe.size:
            # errors relative to the largest gain at the probes: G may vanish at one of
            # them (a Tustin controller at z = -1) without the modal form being wrong
            Gm = self._modal(probe)
            try:
                Gd = np.array([self.direct(sk) for sk in probe])
            except np.linalg.LinAlgError:
                return
            scale = max(float(np.abs(Gd).max()), 1e-300)
            if not np.all(np.isfinite(Gm)) or np.abs(Gm - Gd).max() > rtol * scale:
                self.modal = False

    def _modal(self, s):
        R = 1.0 / (s[:, None] - self.lam[None, :])
        return np.einsum("in,kn,nj->kij", self.CV, R, self.VB) + self.D

    def direct(self, s) -> np.ndarray:
        """G(s) by one complex linear solve."""
        n = self.A.shape[0]
        if n == 0:
            return self.D.astype(complex)
        return self.C @ np.linalg.solve(s * np.eye(n) - self.A, self.B) + self.D

    def __call__(self, s) -> np.ndarray:
        """G at the points ``s``, shape (k, p, m)."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        if self.modal:
            return self._modal(s)
        return np.array([self.direct(sk) for sk in s])


#: Pade(13) coefficients and the scaling threshold theta_13 (Higham 2005, as in scipy).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
           1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
           33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152
#: The lower-degree approximants of Higham (2005), Table 2.3 (degree: 1-norm bound,
#: coefficients b_0..b_m): used for a whole stack when all its norms are below theta_m.
_PADE_LOW = {
    3: (1.495585217958292e-002, (120.0, 60.0, 12.0, 1.0)),
    5: (2.539398330063230e-001, (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0)),
    7: (9.504178996162932e-001, (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0,
                                 1512.0, 56.0, 1.0)),
    9: (2.097847961257068e+000, (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0,
                                 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0)),
}


def expm_2x2(A: np.ndarray) -> np.ndarray:
    """exp of every 2 x 2 matrix of a stack (..., 2, 2) in closed form:
    exp(A) = e^m (cosh(d) I + sinh(d)/d (A - m I)), m = tr(A)/2, d^2 = m^2 - det(A)
    (the eigenvalues are m +- d; cosh d and sinh(d)/d are even in d, so the branch of
    the root does not matter). Elementwise over the stack: no matrix products."""
    A = np.asarray(A)
    a, b, c, d_ = A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1]
    m = 0.5 * (a + d_)
    h = 0.5 * (a - d_)
    dl = np.sqrt(h * h + b * c + 0j)
    small = np.abs(dl) < 1e-3
    d2 = dl * dl
    with np.errstate(invalid="ignore", divide="ignore"):
        shc = np.where(small, 1.0 + d2 / 6.0 * (1.0 + d2 / 20.0 * (1.0 + d2 / 42.0)),
                       np.sinh(dl) / np.where(small, 1.0, dl))
    ch = np.cosh(dl)
    e = np.exp(m)
    out = np.empty(A.shape, dtype=np.result_type(A.dtype, complex))
    out[..., 0, 0] = e * (ch + shc * h)
    out[..., 1, 1] = e * (ch - shc * h)
    out[..., 0, 1] = e * shc * b
    out[..., 1, 0] = e * shc * c
    return out


def square_stack(A) -> tuple[np.ndarray, tuple, np.ndarray]:
    """(A as a stack of shape (k, n, n), its own shape, the 1-norm of each matrix): the
    start of the stacked exponentials (:func:`expm_stack`,
    :func:`phsdesign.plant.magnus.expm_taylor18`)."""
    A = np.asarray(A)
    shape = A.shape
    A = A.reshape(-1, shape[-1], shape[-1])
    return A, shape, np.abs(A).sum(axis=-2).max(axis=-1)


def expm_stack(A: np.ndarray) -> np.ndarray:
    """exp of every matrix of a stack (..., n, n): scaling and squaring with Pade
    approximants (Higham 2005), vectorized over the stack.

    scipy.linalg.expm accepts stacks but loops over them in Python (about 25 us per
    4 x 4 matrix); this costs a few batched matrix products per stack. When every
    matrix's 1-norm is below theta_m of a lower degree m (3, 5, 7, 9) that approximant
    is used for the whole stack (Higham's choice, made once per stack: the Magnus
    steps of :mod:`phsdesign.plant.exact` have norms of order one); otherwise degree 13,
    each matrix scaled by its own 2^-s (1-norm below theta_13) and squared s times.
    """
    A, shape, norm = square_stack(A)
    if A.shape[0] == 0:
        return A.reshape(shape)
    n = shape[-1]
    top = float(norm.max())
    ident = np.broadcast_to(np.eye(n, dtype=A.dtype), A.shape)
    for m, (theta, c) in _PADE_LOW.items():
        if top <= theta:
            A2 = A @ A
            P = [ident, A2]
            for _ in range(2, m // 2 + 1):
                P.append(P[-1] @ A2)
            U = A @ sum(c[2 * j + 1] * P[j] for j in range(m // 2 + 1))
            V = sum(c[2 * j] * P[j] for j in range(m // 2 + 1))
            return np.linalg.solve(V - U, V + U).reshape(shape)
    with np.errstate(divide="ignore"):
        s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / _THETA13))).astype(int)
    A = A / (2.0 ** s)[:, None, None]
    b = _PADE13
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2)
             + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * ident)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 \
        + b[0] * ident
    R = np.linalg.solve(V - U, V + U)
    for j in range(int(s.max(initial=0))):
        m = j < s
        R[m] = R[m] @ R[m]
    return R.reshape(shape)


def golden_section(f, a: float, b: float, iters: int = 60, xtol: float = 0.0
                   ) -> tuple[float, float]:
    """(x, f(x)) at a minimum of f on [a, b] by golden-section search: at most ``iters``
    steps, until the interval is below ``xtol`` or 1e-12 of its ends (a local minimum
    when f is not unimodal there)."""
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
        if b - a <= max(xtol, 1e-12 * max(abs(a), abs(b), 1e-300)):
            break
    return (c, fc) if fc < fd else (d, fd)
