"""The fourth-order Magnus steps of :class:`~phsdesign.plant.exact.ExactPlant` for
coefficients that vary along zeta, batched over frequencies and segments.

On a segment of length h with Gauss points z1, z2 the step is

    Omega = h/2 (A1 + A2) + sqrt(3)/12 h^2 [A2, A1],   A_i = M(s, z_i).

Without Kelvin-Voigt damping M is affine in s, M(s, z) = s N(z) + C(z) (every other
coefficient, a full L and viscous damping included, is independent of s), so

    Omega(s) = s^2 W2 + s W1 + W0,
    W2 = c [N2, N1],  W1 = h/2 (N1 + N2) + c ([N2, C1] + [C2, N1]),
    W0 = h/2 (C1 + C2) + c [C2, C1],   c = sqrt(3)/12 h^2:

three matrices per segment, computed once per piece and segment count
(:func:`step_polynomial`), and each frequency's exponents are two products and two
sums of them (:func:`exponents`) instead of the coefficients, M and two matrix products
per frequency and segment. It is the same Omega, reassociated (checked against the
direct formula in tests/test_exact_speed.py). With Kelvin-Voigt damping
(L (1 + tau s): M is rational in s) the direct formula is used.

The exponentials of the 4 x 4 steps use :func:`expm_taylor18`, the degree-18 Taylor
approximant of Bader, Blanes and Casas (Mathematics 7 (2019) 1174), evaluated with 5
matrix products and no linear solve, with scaling and squaring to a 1-norm below 1.09
(its double-precision bound); the Magnus steps have norms of 1 to 2, so one squaring.
It replaces the Pade approximant of degree 9 (5 products and a batched LU solve, which
loops over the stack in LAPACK: 1.5 us per 4 x 4 matrix here).
"""

from __future__ import annotations

import numpy as np

from ..numerics import square_stack

#: Matrix entries per call of the exponentials (:func:`exponentials`): 1024 4 x 4
#: matrices, whose temporaries stay in the cache (a million entries per call cost
#: twice to three times as much per matrix, measured).
EXPM_CHUNK_ENTRIES = 16384
#: sqrt(3)/12, the commutator's weight.
_C3 = np.sqrt(3.0) / 12.0
#: Half the distance of the two Gauss points from the middle, over h.
GAUSS = np.sqrt(3.0) / 6.0
#: T18's double-precision bound of the 1-norm (Bader, Blanes, Casas 2019, Table 1).
THETA18 = 1.090863719290036
#: T18's coefficients: rows B1..B5 over the powers [I, A, A^2, A^3, A^6];
#: A9 = B1 B5 + B4, T18 = B2 + (B3 + A9) A9.
_B18 = np.array([
    [0.0, -1.00365581030144618291e-01, -8.02924648241156932449e-03,
     -8.92138498045729985177e-04, 0.0],
    [0.0, 3.97849749499645077844e-01, 1.36783778460411720168e+00,
     4.98289622525382669416e-01, -6.37898194594723280150e-04],
    [-1.09676396052962061844e+01, 1.68015813878906206114e+00, 5.71779846478865511061e-02,
     -6.98210122488052056106e-03, 3.34975017086070470649e-05],
    [-9.04316832390810593223e-02, -6.76404519071381882256e-02, 6.75961301770459654925e-02,
     2.95552570429315521194e-02, -1.39180257516060693404e-05],
    [0.0, 0.0, -9.23364619367118555360e-02, -1.69364939002081722752e-02,
     -1.40086798182036094347e-05],
])


def gauss_points(pa: float, pb: float, K: int) -> np.ndarray:
    """The two Gauss points of each of K equal segments of [pa, pb], (2K,) in order."""
    h = (pb - pa) / K
    j = np.arange(K)
    return np.column_stack([pa + (j + 0.5 - GAUSS) * h, pa + (j + 0.5 + GAUSS) * h]).ravel()


def _comm(X, Y):
    return X @ Y - Y @ X


def step_polynomial(P, pa: float, pb: float, K: int, bal) -> tuple | None:
    """(W0, W1, W2), each (K, n, n) in the balanced coordinates (``bal`` = d_j / d_i),
    with Omega(s) = s^2 W2 + s W1 + W0 on the K segments of [pa, pb]; None when M is
    not affine in s (Kelvin-Voigt damping)."""
    lin, tau, c = P._coefficients(gauss_points(pa, pb, K))
    if np.any(tau):
        return None
    M = P._M_from(np.array([0.0, 1.0], complex), lin, tau, c)      # (2, 2K, n, n)
    C, N = M[0], M[1] - M[0]
    C1, C2, N1, N2 = C[0::2], C[1::2], N[0::2], N[1::2]
    h = (pb - pa) / K
    ch = _C3 * h * h
    W2 = ch * _comm(N2, N1)
    W1 = 0.5 * h * (N1 + N2) + ch * (_comm(N2, C1) + _comm(C2, N1))
    W0 = 0.5 * h * (C1 + C2) + ch * _comm(C2, C1)
    return W0 * bal, W1 * bal, W2 * bal


def exponents(s, W, j0: int, j1: int) -> np.ndarray:
    """Omega at the points ``s`` on segments j0..j1-1, (k, j1 - j0, n, n)."""
    W0, W1, W2 = (w[j0:j1][None] for w in W)
    sb = np.asarray(s, complex)[:, None, None, None]
    return (sb * sb) * W2 + sb * W1 + W0


def direct_exponents(P, s, lin, tau, c, h: float, bal) -> np.ndarray:
    """Omega from M at the Gauss points (``lin``, ``tau``, ``c`` at the 2B points of B
    segments, in order), (k, B, n, n): any damping."""
    A = P._M_from(s, lin, tau, c) * bal
    A1, A2 = A[:, 0::2], A[:, 1::2]
    return 0.5 * h * (A1 + A2) + _C3 * h * h * (apply(A2, A1) - apply(A1, A2))


def expm_taylor18(A: np.ndarray) -> np.ndarray:
    """exp of every matrix of a stack (..., n, n): the degree-18 Taylor approximant
    (module docstring) after scaling each matrix by its own 2^-q, q the least with its
    1-norm at most THETA18, then q squarings of that matrix. (One q for the whole
    stack would overscale its small matrices: each squaring doubles the rounding of
    exp(A 2^-q) ~ I, so a matrix of norm 1e-2 beside one of 1e6 lost 1e-10.)"""
    A, shape, nrm = square_stack(A)
    if A.shape[0] == 0:
        return A.reshape(shape)
    n = shape[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.ceil(np.log2(nrm / THETA18))
    q = np.where(np.isfinite(q), np.maximum(q, 0.0), 0.0).astype(int)
    qmax = int(q.max())
    if qmax:
        A = A * np.exp2(-q).astype(A.real.dtype)[:, None, None]
    A2 = A @ A
    A3 = A2 @ A
    A6 = A3 @ A3
    powers = np.stack([np.broadcast_to(np.eye(n, dtype=A.dtype), A.shape), A, A2, A3, A6])
    # the five linear combinations as one real product (coefficients real)
    pv = powers.reshape(5, -1).view(float) if np.iscomplexobj(powers) else \
        powers.reshape(5, -1)
    Bv = _B18 @ pv
    B = (Bv.view(complex) if np.iscomplexobj(powers) else Bv).reshape(5, *A.shape)
    A9 = B[0] @ B[4] + B[3]
    R = B[1] + (B[2] + A9) @ A9
    for j in range(qmax):
        m = q > j
        if m.all():
            R = R @ R
        else:
            R[m] = R[m] @ R[m]
    return R.reshape(shape)


def exponentials(Om: np.ndarray) -> np.ndarray:
    """exp of every step of a stack (..., n, n): the closed form for 2 x 2
    (:func:`phsdesign.numerics.expm_2x2`), :func:`expm_taylor18` otherwise, in chunks
    of EXPM_CHUNK_ENTRIES entries."""
    from ..numerics import expm_2x2

    n = Om.shape[-1]
    f = expm_2x2 if n == 2 else expm_taylor18
    flat = Om.reshape(-1, n, n)
    step = max(1, EXPM_CHUNK_ENTRIES // (n * n))
    if flat.shape[0] <= step:
        return f(Om)
    out = np.empty(flat.shape, dtype=np.result_type(flat.dtype, complex))
    for j in range(0, flat.shape[0], step):
        out[j:j + step] = f(flat[j:j + step])
    return out.reshape(Om.shape)


def apply(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """P @ X for stacks of small matrices (..., n, n) @ (..., n, m). For n <= 2 as n
    broadcast products (5x faster than numpy's batched matmul at 1000 matrices);
    otherwise matmul, which wins from n = 4."""
    n = P.shape[-1]
    if n > 2:
        return P @ X
    Y = P[..., :, 0, None] * X[..., None, 0, :]
    for j in range(1, n):
        Y = Y + P[..., :, j, None] * X[..., None, j, :]
    return Y
