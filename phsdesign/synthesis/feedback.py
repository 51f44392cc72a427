"""State feedback K (Assump:A_BK) and the PBH controllability/observability tests.

K comes from an LQR (cost x^T Q x + u^T R u + 2 x^T N u), or from a user's file:
Assump:A_BK only asks that A - B K be Hurwitz, whatever made it. The LQR calls SLICOT
(slycot) directly, exactly as python-control's ``lqr`` does when slycot is installed
(sb02mt + sb02md, or sg02ad with a cross term), so K is the same to the last bit
(tested) without importing python-control, whose import took 1.2-1.8 s of every design;
without slycot it falls back to scipy's ``solve_continuous_are``, as python-control
does.
"""

from __future__ import annotations

import numpy as np

from ..errors import AssumptionError, ConfigError, SolverError


def spectral_abscissa(M: np.ndarray, eigenvalues=None) -> float:
    """max Re lambda(M) (from ``eigenvalues`` when they are known already)."""
    ev = np.linalg.eigvals(M) if eigenvalues is None else eigenvalues
    return float(np.asarray(ev).real.max())


def _lqr_gain(A, B, Q, R, N):
    """K of python-control's ``lqr``: its SLICOT route when slycot is installed, else its
    scipy route, formula for formula (so that K is the same to the last bit either way)."""
    n, m = B.shape
    try:
        import slycot
    except ImportError:
        import scipy.linalg as sla

        if N is None:
            X = sla.solve_continuous_are(A, B, Q, R)
            return np.linalg.solve(R, B.T @ X)
        E = np.eye(n)
        X = sla.solve_continuous_are(A, B, Q, R, s=N, e=E)
        return np.linalg.solve(R, B.T @ X @ E + N.T)
    import warnings

    import scipy.linalg as sla

    if N is None:
        G = slycot.sb02mt(n, m, B, R)[-1]                 # G = B R^-1 B^T
        X = slycot.sb02md(n, A, G, Q, "C", sort="S")[0]
        return sla.solve(R, B.T) @ X
    E = np.eye(n)
    with warnings.catch_warnings():
        # as python-control: an inaccurate solution (iwarn = 1) is a failure
        warnings.simplefilter("error", category=slycot.exceptions.SlycotResultWarning)
        X = slycot.sg02ad("C", "B", "N", "U", "N", "N", "S", "R", n, m, 0, A, E, B, Q, R,
                          N)[1]
    return sla.solve(R, B.T @ X @ E + N.T)


def lqr_gain(A, B, Q, R, N=None) -> np.ndarray:
    """LQR gain K = R^-1 (B^T X + N^T), X the stabilizing Riccati solution (the
    computation of python-control's ``lqr``, module docstring). Q and R are used
    symmetrized (a symmetric input is unchanged, bit for bit)."""
    A = np.array(A, ndmin=2, dtype=float)
    B = np.array(B, ndmin=2, dtype=float)
    Q = np.array(Q, ndmin=2, dtype=float)
    R = np.array(R, ndmin=2, dtype=float)
    n = A.shape[0]
    m = B.shape[1] if B.ndim == 2 else 0
    N = None if N is None else np.array(N, ndmin=2, dtype=float)
    for name, M, shape in (("A", A, (n, n)), ("B", B, (n, m)), ("Q", Q, (n, n)),
                           ("R", R, (m, m)), ("N", N, (n, m))):
        if M is not None and M.shape != shape:
            raise ValueError(f"lqr: expected {name} of shape {shape}, found {M.shape}")
    Q, R = 0.5 * (Q + Q.T), 0.5 * (R + R.T)
    try:
        K = _lqr_gain(A, B, Q, R, N)
    except (ArithmeticError, np.linalg.LinAlgError, ValueError, UserWarning) as exc:
        # slycot's SlycotArithmeticError (an ArithmeticError), its result warning, or
        # scipy's failure: the weights give a Riccati equation the solver cannot order
        # or solve
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise SolverError(f"LQR found no stabilizing solution for the weights "
                          f"design.lqr: {msg}") from None
    K = np.asarray(K, dtype=float)
    if not np.all(np.isfinite(K)):
        raise SolverError("LQR returned a gain with inf or nan entries for the weights "
                          "design.lqr")
    return K


#: A matrix counts as Hurwitz only when its spectral abscissa is below
#: -HURWITZ_NOISE_FACTOR * eps * ||M||_F. The computed eigenvalues of a lossless A (exactly
#: on iR) have real parts of either sign at up to about 0.1 eps ||A||_F (measured on the
#: beam and the string): with a bare "< 0" a K = 0 could pass Assump:A_BK by round-off.
HURWITZ_NOISE_FACTOR = 100.0


def check_hurwitz(M: np.ndarray, what: str, assumption: str,
                  noise_factor: float = HURWITZ_NOISE_FACTOR, eigenvalues=None,
                  pbh=None) -> float:
    """Spectral abscissa of ``M`` (its ``eigenvalues`` when known); raise AssumptionError
    unless it is clearly negative (below -noise_factor * eps * ||M||_F, the round-off
    level of the eigenvalues). The message names the failing mode; with ``pbh = (A, B)``
    (M = A - B K) it also says whether that mode is uncontrollable (:func:`pbh_test`)."""
    a = spectral_abscissa(M, eigenvalues)
    floor = noise_factor * np.finfo(float).eps * float(np.linalg.norm(M))
    if not a < -floor:
        ev = np.linalg.eigvals(M) if eigenvalues is None else np.asarray(eigenvalues)
        mu = complex(ev[np.argmax(ev.real)])
        mode = (f"the mode lambda = {mu.real:.4g}{mu.imag:+.6g}j "
                f"({abs(mu.imag):.6g} rad/s)")
        if pbh is not None:
            sigma, uncontrollable = pbh_test(*pbh, mu)
            mode += (f", uncontrollable from the inputs (PBH: sigma_min[A - lambda I, B] "
                     f"= {sigma:.1e} relative, round-off level): no K moves it"
                     if uncontrollable else
                     f", controllable (PBH: sigma_min[A - lambda I, B] = {sigma:.2g} "
                     "relative): this K does not stabilize it (the LQR weights, or the "
                     "given design.K)")
        raise AssumptionError(f"Assumption {assumption} fails: {what} is not Hurwitz "
                              f"(spectral abscissa {a:.3e}, not below -{floor:.1e}, its "
                              f"round-off level); {mode}")
    return a


#: sigma_min [A - lambda I, B] / ||[A, B]|| below this (about sqrt(eps)): the mode is
#: uncontrollable to working precision. lambda is computed from A - B K, so it carries
#: that matrix's round-off (eps ||A - B K|| times the mode's condition number); a mode
#: this weakly controllable needs gains beyond 1/sqrt(eps) to move.
PBH_TOL = 1e-8


def pbh_test(A: np.ndarray, B: np.ndarray, mu: complex) -> tuple[float, bool]:
    """The Popov-Belevitch-Hautus test at ``mu``: (sigma_min [A - mu I, B] relative to
    ||[A, B]||_2, uncontrollable). The mode mu of A is uncontrollable iff [A - mu I, B]
    loses rank; its eigenvalue then stays one of A - B K for every K."""
    n = A.shape[0]
    MB = np.hstack([A - mu * np.eye(n), B.astype(complex)])
    scale = max(float(np.linalg.norm(np.hstack([A, B]), 2)), 1e-300)
    sigma = float(np.linalg.svd(MB, compute_uv=False)[-1]) / scale
    return sigma, sigma < PBH_TOL


def load_gain(path, shape, key="design.K") -> np.ndarray:
    """Load a user-supplied K (.npy, or .npz with key 'K'), checked for shape."""
    try:
        obj = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ConfigError(key, "an existing .npy or .npz file",
                          f"no file {str(path)!r}") from None
    except (OSError, ValueError, EOFError, MemoryError) as exc:
        raise ConfigError(key, "a readable .npy or .npz file", f"{path}: {exc}") from None
    if isinstance(obj, np.lib.npyio.NpzFile):
        if "K" not in obj.files:
            raise ConfigError(key, "an .npz file holding an array 'K'", f"keys {obj.files}")
        try:
            obj = obj["K"]
        except Exception as exc:  # BadZipFile, ValueError, MemoryError of a bad header
            raise ConfigError(key, "a readable .npz file", f"{path}: {type(exc).__name__}: "
                              f"{exc}") from None
    if np.asarray(obj).dtype.kind not in "biuf":
        raise ConfigError(key, "a numeric array", f"dtype {np.asarray(obj).dtype}")
    K = np.asarray(obj, dtype=float)
    if K.shape != tuple(shape):
        raise ConfigError(key, f"an array of shape {tuple(shape)}", f"shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ConfigError(key, "finite entries", f"{int(np.sum(~np.isfinite(K)))} inf or nan")
    return K


def pbh_uncontrollable(A, B, rtol=1e-8) -> list[complex]:
    """Eigenvalues of A for which the PBH test fails: rank [A - lambda I, B] < n.

    Uses the eigen-decomposition instead of the Kalman matrix [B, AB, ..., A^(n-1) B],
    whose powers of A (entries ~1e6 raised to n_c) overflow for these plants. A mode
    lambda with left eigenvector w is uncontrollable when ||w^H B|| <= rtol ||B|| (w
    normalized). For repeated eigenvalues the rank of the block of left eigenvectors is
    checked. Returns the list of failing eigenvalues (empty: controllable).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    w, VL = np.linalg.eig(A.T)  # columns: left eigenvectors of A
    VL = VL / np.linalg.norm(VL, axis=0)
    nB = max(np.linalg.norm(B, 2), 1e-300)
    scale = max(np.abs(w).max(), 1.0)
    bad = []
    used = np.zeros(len(w), bool)
    for i in range(len(w)):
        if used[i]:
            continue
        cluster = np.flatnonzero(np.abs(w - w[i]) <= 1e-8 * scale)
        used[cluster] = True
        W = VL[:, cluster]
        # the cluster's modes are controllable when W^H B has rank len(cluster)
        s = np.linalg.svd(W.conj().T @ B, compute_uv=False)
        s = np.r_[s, np.zeros(max(0, len(cluster) - len(s)))]
        if s[len(cluster) - 1] <= rtol * nB:
            bad.append(complex(w[i]))
    return bad


def pbh_unobservable(A, C, rtol=1e-8) -> list[complex]:
    """Eigenvalues failing the PBH observability test (dual of :func:`pbh_uncontrollable`)."""
    return pbh_uncontrollable(np.asarray(A).T, np.asarray(C).T, rtol)
