"""The one controller object of phsdesign and its file contract, ``controller.npz``.

A controller is an LTI system fed by the plant's collocated outputs y and a reference r:

    x_c' = A_c x_c + B_y y + B_r r,    y_c = C_c x_c + D_c y + D_r r,    u = r - y_c,

with x_c' meaning x_c[k+1] when the controller is discrete (``dt`` > 0). Optionally it
carries a port-Hamiltonian form (J_c, R_c, Q_c, B_c) with

    A_c = (J_c - R_c) Q_c,   B_y = B_c,   C_c = B_c^T Q_c,   D_c = 0,

J_c = -J_c^T, R_c = R_c^T >= 0, Q_c = Q_c^T > 0 (paper eq. Sys:Controller). Then the
interconnection u_c = y, u = r - y_c is power preserving (Eq:Interconnection) and the
structural certificate of Theo:AE_FiniteInterc applies with any passive plant.

The observer-based design of Prop:Main is one such controller: A_c = A - BK - LC,
B_y = L = B_c, B_r = B, C_c = K, D_c = 0. So is the LQG baseline (without a
port-Hamiltonian form), a reduced-order or a discretized controller, or one a user
brings from MATLAB (``.mat`` with variables A B C D and optionally Ts, Br) or from
python-control.

``controller.npz`` (numpy.load with allow_pickle=False) holds the keys of
:data:`REQUIRED`, optionally all of :data:`PH_KEYS`, and the names of
:data:`NAME_KEYS`. :func:`load` checks everything a reader relies on and raises a
:class:`~phsdesign.errors.ConfigError` naming the file and the check that failed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ConfigError

REQUIRED = ("Ac", "By", "Br", "Cc", "Dc", "dt")
PH_KEYS = ("Jc", "Rc", "Qc", "Bc")
NAME_KEYS = ("input_names", "output_names", "ports", "name", "kind")
#: Optional: D_r, a feedthrough from the reference (0 when absent; a Tustin
#: discretization of the observer design has one).
OPTIONAL = ("Dr",)
KEYS = REQUIRED + OPTIONAL + PH_KEYS + NAME_KEYS
#: Relative tolerance of the structural identities of a stored port-Hamiltonian form
#: (A_c = (J_c - R_c) Q_c, B_y = B_c, C_c = B_c^T Q_c). The designs written by
#: ``phsdesign design`` meet them to 1e-15..1e-11 (cond(Q_c) times round-off).
CONSISTENCY_RTOL = 1e-8
#: Symmetry (and skew-symmetry) tolerance of J_c, R_c, Q_c, relative to their norm.
SYMMETRY_RTOL = 1e-10


@dataclass(frozen=True)
class PHForm:
    """Port-Hamiltonian realization (J_c, R_c, Q_c, B_c) of a controller, paper eq.
    (Sys:Controller): x_c' = (J_c - R_c) Q_c x_c + B_c u_c, y_c = B_c^T Q_c x_c.

    It is strictly positive real when J_c = -J_c^T, R_c > 0 and Q_c > 0
    (Corollary:PH_SPR with P = Q_c).
    """

    Jc: np.ndarray
    Rc: np.ndarray
    Qc: np.ndarray
    Bc: np.ndarray

    @property
    def L(self) -> np.ndarray:
        """The observer gain L = B_c of Prop:Main."""
        return self.Bc

    @property
    def Ac(self) -> np.ndarray:
        """(J_c - R_c) Q_c."""
        return (self.Jc - self.Rc) @ self.Qc

    def arrays(self) -> dict:
        return {"Jc": self.Jc, "Rc": self.Rc, "Qc": self.Qc, "Bc": self.Bc}


@dataclass(frozen=True)
class Controller:
    """An LTI controller in the contract of the module docstring.

    Attributes
    ----------
    Ac, By, Br, Cc, Dc : ndarray
        (n, n), (n, m), (n, m), (m, n), (m, m).
    Dr : ndarray, optional
        (m, m) feedthrough from the reference r to y_c (default 0).
    dt : float
        0 for continuous time, else the sample time [s].
    ph : PHForm or None
        The port-Hamiltonian form, when the controller has one.
    input_names : tuple of str
        The plant outputs it reads (y), e.g. ("velocity", "angular_velocity").
    output_names : tuple of str
        Its outputs y_c, one per actuated port of the plant.
    ports : tuple of str
        The actuated ports of the plant it was made for (empty: unknown, e.g. a
        controller from MATLAB; then only the sizes are checked).
    name, kind : str
        ``kind``: "spr-ph" (Prop:Main), "lqg" (standard observer), "external", ...
    info : dict
        Provenance for the summaries (source file, design size, ...); not stored.
    """

    Ac: np.ndarray
    By: np.ndarray
    Br: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    dt: float = 0.0
    ph: PHForm | None = None
    Dr: np.ndarray | None = None
    input_names: tuple = ()
    output_names: tuple = ()
    ports: tuple = ()
    name: str = "controller"
    kind: str = "external"
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        for k in ("Ac", "By", "Br", "Cc", "Dc"):
            object.__setattr__(self, k, np.asarray(getattr(self, k), dtype=float))
        m0 = self.Cc.shape[0]
        object.__setattr__(self, "Dr", np.zeros((m0, m0)) if self.Dr is None
                           else np.asarray(self.Dr, dtype=float))
        object.__setattr__(self, "dt", float(self.dt))
        for k in ("input_names", "output_names", "ports"):
            object.__setattr__(self, k, tuple(str(v) for v in getattr(self, k)))
        n, m = self.n, self.m
        for k, shp in (("Ac", (n, n)), ("By", (n, m)), ("Br", (n, m)), ("Cc", (m, n)),
                       ("Dc", (m, m)), ("Dr", (m, m))):
            if getattr(self, k).shape != shp:
                raise ConfigError(f"controller {self.name!r}: {k}", f"shape {shp}",
                                  f"shape {getattr(self, k).shape}")

    @property
    def n(self) -> int:
        """Controller order (number of states)."""
        return self.Ac.shape[0]

    @property
    def m(self) -> int:
        """Number of ports (inputs y = outputs y_c)."""
        return self.Cc.shape[0]

    @property
    def discrete(self) -> bool:
        return self.dt > 0

    @property
    def strictly_proper(self) -> bool:
        return not np.any(self.Dc)

    def feedback_ss(self):
        """G_c: y -> y_c as a ``control.StateSpace`` (the part the passivity test and the
        loop see; dt = 0 continuous, else discrete)."""
        import control

        return control.ss(self.Ac, self.By, self.Cc, self.Dc, self.dt or 0,
                          inputs=self._y_labels(), outputs=self._yc_labels(),
                          name=self.name)

    def ss(self):
        """The controller as a ``control.StateSpace`` with inputs [y, r] and output y_c
        (the plant input is u = r - y_c)."""
        import control

        m = self.m
        B = np.hstack([self.By, self.Br])
        D = np.hstack([self.Dc, self.Dr])
        return control.ss(self.Ac, B, self.Cc, D, self.dt or 0,
                          inputs=self._y_labels() + [f"r[{i}]" for i in range(m)],
                          outputs=self._yc_labels(), name=f"{self.name}-controller")

    #: The name the issue and earlier versions used (``Design.controller_ss()``).
    controller_ss = ss

    def _y_labels(self):
        return [f"y[{i}]" for i in range(self.m)]

    def _yc_labels(self):
        return [f"yc[{i}]" for i in range(self.m)]

    def transfer(self, s) -> np.ndarray:
        """G_c(s) = C_c (s I - A_c)^-1 B_y + D_c at one complex point (z for a discrete
        controller), by a linear solve."""
        M = s * np.eye(self.n) - self.Ac
        return self.Cc @ np.linalg.solve(M, self.By) + self.Dc

    def arrays(self) -> dict:
        """The controller.npz contract."""
        out = {"Ac": self.Ac, "By": self.By, "Br": self.Br, "Cc": self.Cc, "Dc": self.Dc,
               "dt": np.float64(self.dt), "name": np.str_(self.name),
               "kind": np.str_(self.kind),
               "input_names": np.array(self.input_names, dtype=str),
               "output_names": np.array(self.output_names, dtype=str),
               "ports": np.array(self.ports, dtype=str)}
        if np.any(self.Dr):
            out["Dr"] = self.Dr
        if self.ph is not None:
            out.update(self.ph.arrays())
        return out

    def summary(self) -> dict:
        return {"name": self.name, "kind": self.kind, "order": self.n, "ports": self.m,
                "dt": self.dt, "port_hamiltonian": self.ph is not None,
                "port_names": list(self.ports), **self.info}


# ------------------------------------------------------------------ checks
def _rel(X, Y) -> float:
    return float(np.linalg.norm(X - Y) / max(np.linalg.norm(Y), 1e-300))


#: Largest entry a controller file may hold: products of two such entries (A_c x,
#: (J_c - R_c) Q_c) must stay finite, and LAPACK's eigensolvers fail to converge on
#: matrices near the float range (found by the fuzz suite with 1e308 on a diagonal).
MAX_ENTRY = 1e150


def _check_entries(X, k: str, where: str):
    if not np.all(np.isfinite(X)):
        raise ConfigError(where, f"finite entries in {k}", "inf or nan")
    if X.size and float(np.abs(X).max()) > MAX_ENTRY:
        raise ConfigError(where, f"entries of {k} of magnitude at most {MAX_ENTRY:g}",
                          f"{float(np.abs(X).max()):.3g}")


def check(ctrl: Controller, where: str) -> Controller:
    """The consistency checks a reader relies on; ConfigError naming ``where`` and the
    failed check. Finite entries and dt >= 0 always; for a port-Hamiltonian form also
    J_c skew, R_c symmetric >= 0, Q_c symmetric > 0, A_c = (J_c - R_c) Q_c, B_y = B_c,
    C_c = B_c^T Q_c and D_c = 0."""
    for k in ("Ac", "By", "Br", "Cc", "Dc", "Dr"):
        _check_entries(getattr(ctrl, k), k, where)
    if not (np.isfinite(ctrl.dt) and ctrl.dt >= 0):
        raise ConfigError(where, "dt = 0 (continuous) or a sample time > 0", repr(ctrl.dt))
    ph = ctrl.ph
    if ph is None:
        return ctrl
    n, m = ctrl.n, ctrl.m
    for k, shp in (("Jc", (n, n)), ("Rc", (n, n)), ("Qc", (n, n)), ("Bc", (n, m))):
        X = getattr(ph, k)
        if X.shape != shp:
            raise ConfigError(where, f"{k} of shape {shp} (the controller order and "
                              f"ports)", f"shape {X.shape}")
        _check_entries(X, k, where)
    if ctrl.discrete:
        raise ConfigError(where, "a port-Hamiltonian form only for a continuous "
                          "controller (dt = 0)", f"dt = {ctrl.dt:g} with Jc, Rc, Qc, Bc")
    nrm = lambda X: max(float(np.linalg.norm(X)), 1e-300)  # noqa: E731
    if np.linalg.norm(ph.Jc + ph.Jc.T) > SYMMETRY_RTOL * nrm(ph.Jc):
        raise ConfigError(where, "Jc skew-symmetric (Jc = -Jc^T)",
                          f"||Jc + Jc^T|| / ||Jc|| = "
                          f"{np.linalg.norm(ph.Jc + ph.Jc.T) / nrm(ph.Jc):.1e}")
    for k in ("Rc", "Qc"):
        X = getattr(ph, k)
        if np.linalg.norm(X - X.T) > SYMMETRY_RTOL * nrm(X):
            raise ConfigError(where, f"{k} symmetric", f"||{k} - {k}^T|| / ||{k}|| = "
                              f"{np.linalg.norm(X - X.T) / nrm(X):.1e}")
    try:
        np.linalg.cholesky(0.5 * (ph.Qc + ph.Qc.T))
    except np.linalg.LinAlgError:
        w = float(np.linalg.eigvalsh(0.5 * (ph.Qc + ph.Qc.T)).min())
        raise ConfigError(where, "Qc positive definite", f"min eigenvalue {w:.3e}") from None
    wr = float(np.linalg.eigvalsh(0.5 * (ph.Rc + ph.Rc.T)).min())
    if wr < -SYMMETRY_RTOL * nrm(ph.Rc):
        raise ConfigError(where, "Rc positive semidefinite", f"min eigenvalue {wr:.3e}")
    for what, got, ref in (("Ac = (Jc - Rc) Qc", ctrl.Ac, ph.Ac), ("By = Bc", ctrl.By, ph.Bc),
                           ("Cc = Bc^T Qc", ctrl.Cc, ph.Bc.T @ ph.Qc)):
        e = _rel(got, ref)
        if not e <= CONSISTENCY_RTOL:
            raise ConfigError(where, f"{what} (port-Hamiltonian form) to "
                              f"{CONSISTENCY_RTOL:.0e}", f"a relative error of {e:.1e}")
    if np.any(ctrl.Dc):
        raise ConfigError(where, "Dc = 0 with a port-Hamiltonian form",
                          f"max |Dc| = {np.abs(ctrl.Dc).max():.3e}")
    return ctrl


def check_ports(ctrl: Controller, ports, where: str = "--config"):
    """The controller must fit the plant: as many ports, and the same port names when
    the controller records them. ConfigError naming both sizes (or name lists)."""
    ports = tuple(ports)
    if ctrl.m != len(ports):
        raise ConfigError(where, f"a plant with {ctrl.m} actuated port(s), the size of "
                          f"controller {ctrl.name!r} ({ctrl.m} inputs y, {ctrl.m} outputs "
                          f"y_c)", f"a plant with {len(ports)} port(s) {list(ports)}")
    if ctrl.ports and tuple(ctrl.ports) != ports:
        raise ConfigError(where, f"the ports {list(ctrl.ports)} that controller "
                          f"{ctrl.name!r} was made for", f"ports {list(ports)}")


# ------------------------------------------------------------------ files
def _array(z, k, where):
    try:
        a = np.asarray(z[k])
    except ValueError as exc:  # object arrays need allow_pickle
        raise ConfigError(where, f"a numeric array {k}", f"{exc}") from None
    if a.dtype.kind not in "iuf":
        raise ConfigError(where, f"a real numeric array {k}", f"dtype {a.dtype}")
    return a.astype(float)


def _names(z, k, where, size):
    if k not in z:
        return ()
    a = np.asarray(z[k])
    if a.ndim == 1 and a.size == 0:
        return ()  # names not recorded
    if a.dtype.kind != "U" or a.ndim != 1 or (size is not None and a.size != size):
        raise ConfigError(where, f"{k}: a list of {size} names (or none)",
                          f"{a.dtype} array of shape {a.shape}")
    return tuple(a.tolist())


def _string(z, k, where, default):
    if k not in z:
        return default
    a = np.asarray(z[k])
    if a.dtype.kind != "U" or a.ndim != 0:
        raise ConfigError(where, f"{k}: a string", f"{a.dtype} array of shape {a.shape}")
    return str(a)


def from_arrays(z, where: str, info: dict | None = None) -> Controller:
    """A checked :class:`Controller` from the arrays of a controller.npz (a mapping)."""
    keys = list(z.keys())
    unknown = [k for k in keys if k not in KEYS]
    if unknown:
        raise ConfigError(where, f"only the controller contract keys {list(KEYS)}",
                          f"unknown keys {unknown}")
    missing = [k for k in REQUIRED if k not in keys]
    if missing:
        raise ConfigError(where, f"the controller contract keys {list(REQUIRED)}",
                          f"missing {missing}")
    arr = {k: _array(z, k, where) for k in REQUIRED}
    for k in ("Ac", "By", "Br", "Cc", "Dc"):
        if arr[k].ndim != 2:
            raise ConfigError(where, f"{k}: a matrix", f"an array of shape {arr[k].shape}")
    if arr["dt"].shape != ():
        raise ConfigError(where, "dt: a scalar", f"an array of shape {arr['dt'].shape}")
    n = arr["Ac"].shape[0]
    m = arr["Cc"].shape[0]
    shapes = {"Ac": (n, n), "By": (n, m), "Br": (n, m), "Cc": (m, n), "Dc": (m, m)}
    for k, shp in shapes.items():
        if arr[k].shape != shp:
            raise ConfigError(where, f"{k} of shape {shp} (order {n} from Ac, {m} ports "
                              f"from Cc)", f"shape {arr[k].shape}")
    have = [k for k in PH_KEYS if k in keys]
    ph = None
    if have:
        if len(have) != len(PH_KEYS):
            raise ConfigError(where, f"all of {list(PH_KEYS)} (the port-Hamiltonian form) "
                              "or none", f"only {have}")
        p = {k: _array(z, k, where) for k in PH_KEYS}
        ph = PHForm(**p)
    name = _string(z, "name", where, Path(where).stem)
    kind = _string(z, "kind", where, "external")
    Dr = None
    if "Dr" in keys:
        Dr = _array(z, "Dr", where)
        if Dr.shape != (m, m):
            raise ConfigError(where, f"Dr of shape {(m, m)}", f"shape {Dr.shape}")
    ctrl = Controller(Ac=arr["Ac"], By=arr["By"], Br=arr["Br"], Cc=arr["Cc"], Dc=arr["Dc"],
                      Dr=Dr,
                      dt=float(arr["dt"]), ph=ph,
                      input_names=_names(z, "input_names", where, m),
                      output_names=_names(z, "output_names", where, m),
                      ports=_names(z, "ports", where, m), name=name, kind=kind,
                      info=dict(info or {}))
    return check(ctrl, where)


class MatReaderCrash(RuntimeError):
    pass


def _isolated(fn, path):
    """``fn(path)`` in a forked child process. scipy's MAT reader (C code) crashes
    with a segmentation fault on some corrupt headers (found by the fuzz suite: single
    bytes changed in a controller.mat); in a child, a crash is an error, not the end of
    phsdesign. The child sends the result back pickled (our own serialization of what
    it read, never bytes from the file). Without fork: in this process."""
    import pickle

    if not hasattr(os, "fork"):
        return fn(path)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: read, send, exit without running any cleanup of the parent
        code = 0
        try:
            os.close(r)
            try:
                payload = ("ok", fn(path))
            except Exception as exc:
                payload = ("error", f"{type(exc).__name__}: {exc}")
            with os.fdopen(w, "wb") as f:
                f.write(pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        data = f.read()
    _, status = os.waitpid(pid, 0)
    if not data:
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        raise MatReaderCrash("the MAT reader crashed on this file"
                             + (f" (signal {sig})" if sig else ""))
    kind, value = pickle.loads(data)  # written by our own child above
    if kind == "error":
        raise ValueError(value)
    return value


def _loadmat_isolated(path, loadmat) -> dict:
    """``loadmat(path)`` (its variables, without the ``__`` header entries) in a forked
    child process (:func:`_isolated`)."""
    return _isolated(lambda p: {k: v for k, v in loadmat(p).items()
                                if not k.startswith("__")}, path)


#: The variables of a MATLAB controller file that are read (others are not loaded).
MAT_VARIABLES = ("A", "B", "C", "D", "Ts", "Br")


def check_declared(shapes: dict, where: str, order_key: str):
    """Refuse, before a byte of the data is read, a file whose arrays declare more than
    this machine can hold (ConfigError naming ``where``): ``shapes`` {name: shape} as
    the file's headers declare them (a sparse 1e6 x 1e6 matrix is an 8 MB .mat file
    and 7 TiB dense; a compressed zero matrix is as small). The estimate
    (:func:`phsdesign.limits.controller_file`) is the dense arrays while they are read
    and checked, and the dense closed loop every command builds with a controller of
    that order (``shapes[order_key][0]``)."""
    from . import limits

    entries = 0.0
    for shape in shapes.values():
        entries += float(np.prod([float(d) for d in shape])) if len(shape) else 1.0
    order = shapes.get(order_key, ())
    n = int(order[0]) if len(order) >= 1 else 0
    limits.check(limits.controller_file(n, entries), where,
                 hint="the sizes the file declares, checked before it is read; "
                      "--force does not apply to memory that is not there")


def _npz_shapes(path) -> dict:
    """{key: shape} of the arrays of an .npz file, from the .npy headers in its zip
    archive (no array data is read or decompressed beyond the headers), in entries of 8
    bytes: an array of a wider dtype (a '<U200000000' string) counts its bytes / 8 in
    its last axis. A member that is not an .npy array (``np.load`` hands it out as its
    raw bytes), or whose header cannot be read, counts its uncompressed size."""
    import zipfile

    from numpy.lib import format as npformat

    out = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            raw = (max(1, -(-int(info.file_size) // 8)),)  # what reading it whole costs
            try:
                with zf.open(info) as f:
                    version = npformat.read_magic(f)
                    read = (npformat.read_array_header_1_0 if version == (1, 0) else
                            npformat.read_array_header_2_0)
                    shape, _, dtype = read(f)
            except Exception:  # not an array: its bytes
                out[name] = raw
                continue
            shape = tuple(int(d) for d in shape)
            wide = max(1.0, float(np.dtype(dtype).itemsize) / 8.0)
            if wide > 1.0:
                shape = (*shape[:-1], int(np.ceil((shape[-1] if shape else 1) * wide)))
            out[name] = shape
    return out


def check_npz_declared(path, where: str | None = None, order_key: str = "Ac"):
    """:func:`check_declared` for the arrays an .npz file declares (controller.npz,
    design.npz)."""
    import zipfile

    where = str(path) if where is None else where
    try:
        shapes = _npz_shapes(path)
    except (OSError, zipfile.BadZipFile, ValueError):
        return  # unreadable: the loader names the file
    check_declared(shapes, where, order_key)


def from_mat(path) -> Controller:
    """A controller from a MATLAB .mat file holding the variables A B C D (G_c: y -> y_c,
    so that u = r - G_c y) and optionally Ts (sample time; 0 or absent: continuous) and
    Br (reference input). B may also hold [B_y, B_r] (2m columns) with D = [D_c, 0], the
    layout of :meth:`Controller.ss` and of python-control's ``ss`` saved by hand."""
    import scipy.io

    where = str(path)
    bad = "a MATLAB .mat file (v5/v7; save('k.mat','A','B','C','D'))"
    try:  # the declared sizes first: nothing is read that would not fit
        listing = _isolated(scipy.io.whosmat, path)
        declared = {str(v[0]): tuple(int(d) for d in v[1]) for v in listing}
    except Exception as exc:  # scipy raises ValueError, TypeError, MatReadError
        raise ConfigError(where, bad, f"an unreadable file ({type(exc).__name__}: "
                          f"{exc})") from None
    check_declared({k: v for k, v in declared.items() if k in MAT_VARIABLES}, where, "A")
    wanted = [k for k in MAT_VARIABLES if k in declared]
    try:
        z = _loadmat_isolated(path, lambda p: scipy.io.loadmat(p, variable_names=wanted)) \
            if wanted else {}
    except Exception as exc:  # scipy raises ValueError, TypeError, MatReadError
        raise ConfigError(where, bad,
                          f"an unreadable file ({type(exc).__name__}: {exc})") from None
    names = [k for k in declared if not k.startswith("__")]
    missing = [k for k in ("A", "B", "C", "D") if k not in z]
    if missing:
        raise ConfigError(where, "the variables A B C D (and optionally Ts, Br)",
                          f"variables {names} (missing {missing}); in MATLAB: "
                          "[A,B,C,D] = ssdata(K); save('k.mat','A','B','C','D','Ts')")
    arr = {}
    for k in ("A", "B", "C", "D", "Ts", "Br"):
        if k in z:
            a = z[k].toarray() if hasattr(z[k], "toarray") else np.asarray(z[k])  # sparse
            if a.dtype.kind not in "iuf":
                raise ConfigError(where, f"{k}: a real numeric matrix", f"dtype {a.dtype}")
            arr[k] = a.astype(float)
    A, B, C, D = arr["A"], arr["B"], arr["C"], arr["D"]
    n, m = A.shape[0], C.shape[0]
    if A.shape != (n, n):
        raise ConfigError(where, "A: a square matrix", f"shape {A.shape}")
    if C.shape != (m, n):
        raise ConfigError(where, f"C of shape (outputs, {n})", f"shape {C.shape}")
    if B.shape == (n, 2 * m) and "Br" not in arr:
        By, Br = B[:, :m], B[:, m:]
        if D.shape != (m, 2 * m):
            raise ConfigError(where, f"D of shape ({m}, {2 * m}) with B = [B_y, B_r]",
                              f"shape {D.shape}")
        Dc, Dr = D[:, :m], D[:, m:]
    elif B.shape == (n, m):
        Dr = None
        By = B
        Br = arr.get("Br", np.zeros((n, m)))
        if Br.shape != (n, m):
            raise ConfigError(where, f"Br of shape ({n}, {m})", f"shape {Br.shape}")
        if D.shape != (m, m):
            raise ConfigError(where, f"D of shape ({m}, {m}) (square: u = r - y_c with "
                              "collocated y)", f"shape {D.shape}")
        Dc = D
    else:
        raise ConfigError(where, f"B of shape ({n}, {m}) (G_c: y -> y_c, square) or "
                          f"({n}, {2 * m}) ([B_y, B_r])", f"shape {B.shape}")
    dt = 0.0
    if "Ts" in arr:
        if arr["Ts"].size != 1:
            raise ConfigError(where, "Ts: a scalar", f"shape {arr['Ts'].shape}")
        dt = float(arr["Ts"].ravel()[0])
        if not (np.isfinite(dt) and dt >= 0):
            raise ConfigError(where, "Ts = 0 (continuous) or a sample time > 0 (MATLAB's "
                              "-1, 'unspecified', is not allowed)", repr(dt))
    ctrl = Controller(Ac=A, By=By, Br=Br, Cc=C, Dc=Dc, Dr=Dr, dt=dt, name=Path(path).stem,
                      kind="external", info={"source": where})
    return check(ctrl, where)


def load(path) -> Controller:
    """A checked controller from ``controller.npz`` (or any .npz in the contract) or a
    MATLAB ``.mat`` file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "an existing controller file (.npz or .mat)",
                          "a directory" if p.is_dir() else "no such file")
    if p.suffix == ".mat":
        return from_mat(p)
    if p.suffix != ".npz":
        raise ConfigError(str(p), "a controller file (.npz or .mat)", f"a {p.suffix or 'plain'}"
                          " file")
    import zipfile

    if not zipfile.is_zipfile(p):
        raise ConfigError(str(p), "a readable .npz file (a zip archive of .npy arrays)",
                          "a corrupt or non-zip file")
    check_npz_declared(p)
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except ValueError as exc:
        raise ConfigError(str(p), "arrays without Python objects (allow_pickle=False)",
                          str(exc)) from None
    except Exception as exc:  # zipfile.BadZipFile, OSError, EOFError
        raise ConfigError(str(p), "a readable .npz file",
                          f"a corrupt file ({type(exc).__name__}: {exc})") from None
    return from_arrays(data, str(p), info={"source": str(p)})


def save(ctrl: Controller, path) -> Path:
    """Write ``controller.npz`` atomically (:func:`phsdesign.folders.save_npz`)."""
    from .folders import save_npz

    return save_npz(path, ctrl.arrays())


def mat_arrays(ctrl: Controller) -> dict:
    """MATLAB variables of a controller: A B C D (G_c: y -> y_c), Br, Ts."""
    out = {"A": ctrl.Ac, "B": ctrl.By, "C": ctrl.Cc, "D": ctrl.Dc, "Br": ctrl.Br,
           "Ts": np.float64(ctrl.dt)}
    if np.any(ctrl.Dr):  # the [B_y, B_r], [D_c, D_r] layout keeps the reference feedthrough
        out = {"A": ctrl.Ac, "B": np.hstack([ctrl.By, ctrl.Br]), "C": ctrl.Cc,
               "D": np.hstack([ctrl.Dc, ctrl.Dr]), "Ts": np.float64(ctrl.dt)}
    return out
