"""Result files: atomic writes, .npz/.json/.mat/.png, provenance, loading designs.

Every file is written to a temporary file in the target folder and renamed into place
(``os.replace``), so an interrupted run never leaves a half-written result; the writes,
the folders written as one unit and their locks live in :mod:`phsdesign.folders` (its
names are re-exported here, the API of earlier versions). Every result
folder holds the resolved ``config.yaml``, and every JSON summary carries the config
hash, the package versions and the timings.
"""

from __future__ import annotations

import io as _io
import json
import os
import platform
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .folders import (  # noqa: F401
    _LOADED,
    MAX_HELD,
    FolderTransaction,
    ResultSet,
    _identity,
    _remember,
    atomic_write_bytes,
    atomic_write_text,
    check_output_dir,
    check_replaceable_dir,
    folder_kind,
    folder_lock,
    make_subfolder,
    record_writes,
    save_npz,
)

LATEST_POINTER = Path("results") / ".latest_design"
PACKAGES = ("phsdesign", "numpy", "scipy", "control", "pyyaml", "typer", "matplotlib")


def _jsonable(o):
    if isinstance(o, np.ndarray):
        if np.iscomplexobj(o):
            return {"real": o.real.tolist(), "imag": o.imag.tolist()}
        return o.tolist()
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    if isinstance(o, complex):
        return {"real": o.real, "imag": o.imag}
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def save_json(path, obj) -> Path:
    """JSON with numpy scalars/arrays converted; inf/nan written as null."""
    text = json.dumps(_clean_floats(obj), indent=2, default=_jsonable, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def save_point(folder, path, obj, expect=None) -> bool:
    """:func:`save_json` of one point of a batch run into ``folder``'s ``points/`` (robust,
    sweep; in worker processes), under the folder's shared swap lock (no result set is
    swapped in meanwhile), and with ``expect`` (the folder's identity when the command
    loaded it) only while it is still that folder: no point of an old design lands in a
    re-design's folder. Returns whether it was written."""
    import os

    real = Path(os.path.realpath(folder))
    with folder_lock(real, exclusive=False):
        if expect is not None:
            try:
                same = _identity(real) == tuple(expect)
            except OSError:
                same = False
            if not same:
                return False
        save_json(path, obj)
    return True


def _clean_floats(o):
    if isinstance(o, dict):
        return {k: _clean_floats(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean_floats(v) for v in o]
    if isinstance(o, (float, np.floating)) and not np.isfinite(o):
        return None
    return o


def save_mat(path, arrays: dict) -> Path:
    """MATLAB .mat (v5) via scipy.io.savemat, for the MATLAB users of this field."""
    import scipy.io

    buf = _io.BytesIO()
    scipy.io.savemat(buf, {k: np.asarray(v) for k, v in arrays.items()}, oned_as="column")
    return atomic_write_bytes(path, buf.getvalue())


def render_png(fig, dpi: int = 130) -> bytes:
    """A matplotlib Figure drawn (Agg) and encoded as PNG, in memory
    (:func:`phsdesign.plots.render_png`)."""
    from .plots import render_png

    return render_png(fig, dpi)


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Render a matplotlib Figure to PNG in memory, then write atomically."""
    return atomic_write_bytes(path, render_png(fig, dpi))


def save_config_beside(out, cfg: dict, stem: str | None = None) -> Path:
    """Record the resolved config of a result written into folder ``out``.

    A folder without ``config.yaml`` gets one. A folder whose ``config.yaml`` is another
    config (a design verified on another plant, ``--config`` or ``--set``) keeps it,
    and the result's own config goes to ``<stem>_config.yaml``. Returns the path of
    the file that holds ``cfg``.
    """
    from .spec.config import config_hash, read_yaml, resolve

    out = Path(out)
    own = out / "config.yaml"
    if not own.exists():
        return save_config(own, cfg)
    try:
        same = config_hash(resolve(read_yaml(own), check_files=False)) == config_hash(cfg)
    except ConfigError:
        same = False
    if same or stem is None:
        return own
    return save_config(out / f"{stem}_config.yaml", cfg)


def write_result_set(out, stem: str, cfg: dict, summary: dict, timings: dict,
                     files: dict | None = None, figures=None) -> dict:
    """The common tail of every command's writer: the plant's config beside the
    result (:func:`save_config_beside`), the figures, and ``<stem>.json`` with the
    summary, the name of the config file and the provenance (timings included).

    ``files``: what the caller wrote already ({kind: path}). ``figures``: a callable
    returning {file stem: Figure} (called only here, so that matplotlib is imported
    only when figures are wanted), or None. Returns {kind: path}.
    """
    import time

    out = Path(out)
    files = dict(files or {})
    files["config"] = save_config_beside(out, cfg, stem)
    timings = dict(timings)
    if figures is not None:
        t0 = time.perf_counter()
        for name, fig in figures().items():
            files[name if name != stem else "png"] = save_figure(fig, out / f"{name}.png")
        timings["plot"] = time.perf_counter() - t0
    files["json"] = save_json(out / f"{stem}.json",
                              {**summary, "plant_config": files["config"].name,
                               **provenance(cfg, timings)})
    return files


def result_suffix(out, cfg: dict, source=None) -> str:
    """What keeps two results of one size apart in one folder: ``_<controller file
    stem>`` for a controller file other than the folder's design.npz/controller.npz,
    and ``_<config hash>`` when the plant's config is not the folder's config.yaml.
    Empty for the folder's own controller on its own plant."""
    from .spec.config import config_hash, read_yaml, resolve

    out = Path(out)
    suffix = ""
    if source is not None and Path(source).name not in ("design.npz", "controller.npz"):
        suffix += f"_{Path(source).stem}"
    own = out / "config.yaml"
    if own.exists():
        try:
            same = config_hash(resolve(read_yaml(own), check_files=False)) == config_hash(cfg)
        except ConfigError:
            same = False
        if not same:
            suffix += f"_{config_hash(cfg)[:8]}"
    return suffix


def save_config(path, cfg: dict) -> Path:
    from .spec.config import dump_yaml

    return atomic_write_text(path, dump_yaml(cfg))


def package_versions() -> dict:
    """{"python": its version, package: its installed version or None} of PACKAGES."""
    out = {"python": platform.python_version()}
    listings = {}  # one listing of each directory for all of them
    for p in PACKAGES:
        out[p] = installed_version(p, listings)
    return out


def installed_version(name: str, listings: dict | None = None) -> str | None:
    """The version of distribution ``name`` that ``importlib.metadata.version`` gives, or
    None if it is not installed.

    First the ``Version`` field of the first ``<name>-<version>.dist-info`` on
    ``sys.path`` (the one importlib.metadata finds first: it searches the same
    directories in the same order), read directly: importing importlib.metadata (email,
    zipfile, csv) and its lookups cost a command 0.03-0.05 s; scipy imports it anyway,
    the lookups of the 7 packages alone cost 0.01 s. Anything else (an egg, a zip
    archive on the path, no or an unreadable dist-info, a distribution finder on
    ``sys.meta_path`` besides the path finder, which importlib.metadata asks first) is
    left to importlib.metadata. ``listings``: {directory: its entries}, filled and reused by
    the caller's calls."""
    listings = {} if listings is None else listings
    if _other_distribution_finders():
        return _metadata_version(name)
    want = re.sub(r"[-_.]+", "_", name).lower()
    for entry in sys.path:
        root = entry or "."
        if root.lower().endswith(".egg"):  # an unzipped egg: its EGG-INFO is importlib's
            return _metadata_version(name)
        if not os.path.isdir(root):
            if os.path.exists(root):  # a zip archive: importlib.metadata reads those
                return _metadata_version(name)
            continue
        if root not in listings:
            try:
                listings[root] = os.listdir(root)
            except OSError:
                listings[root] = []
        names = listings[root]
        for d in names:
            stem, _, ext = d.rpartition(".")
            if ext.lower() not in ("dist-info", "egg-info"):
                continue
            dist = stem.partition("-")[0]
            if re.sub(r"[-_.]+", "_", dist).lower() != want:
                continue
            if ext.lower() == "dist-info":
                try:
                    with open(os.path.join(root, d, "METADATA"), encoding="utf-8") as f:
                        for line in f:
                            if line.startswith("Version:"):
                                return line.partition(":")[2].strip()
                            if not line.strip():  # the end of the headers
                                break
                except OSError:
                    pass
            return _metadata_version(name)  # the first match is not a plain dist-info
    return _metadata_version(name)


def _other_distribution_finders() -> bool:
    """Whether ``sys.meta_path`` holds a finder of distributions besides the standard
    path finder (a zipapp's or a frozen application's importer, a vendoring shim)."""
    from importlib.machinery import PathFinder

    return any(hasattr(f, "find_distributions") and f is not PathFinder
               for f in sys.meta_path)


def _metadata_version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)
    except Exception:  # not installed, or its metadata unreadable (a dist-info without
        # METADATA: None from the standard library, an error from the backport
        # importlib_metadata once imported, whose finder then comes first)
        return None


def provenance(cfg: dict, timings: dict | None = None) -> dict:
    """The reproducibility block of every JSON summary."""
    from .spec.config import config_hash

    return {"config_hash": config_hash(cfg), "versions": package_versions(),
            "timings_s": dict(timings or {})}


def default_design_dir(cfg: dict) -> Path:
    return Path("results") / cfg["name"]


def write_design(d, out=None, mat: bool = False, plot: bool = True,
                 update_latest: bool = True, transaction: FolderTransaction | None = None,
                 figures=None) -> dict:
    """Write the design contract into ``out`` as one unit (:class:`FolderTransaction`)
    and return {kind: path}.

    ``update_latest`` records ``out`` in ``results/.latest_design`` (relative to the
    working folder), the design that ``verify`` and ``simulate`` use without DESIGN.
    ``transaction``: an open transaction on ``out`` (the CLI opens it before the design
    work, so that a bad output folder fails first); the files go into its staging folder
    and are published when it closes. ``figures``: a
    :class:`~phsdesign.plots.worker.FigureWorker` started before the design work (the
    CLI's: its child has imported matplotlib meanwhile), which draws eigenvalues.png
    while the other files are written; without it, or if it fails, the figure is
    drawn here.
    """
    out = Path(out) if out is not None else default_design_dir(d.config)
    if transaction is None:
        with FolderTransaction(out) as tx:
            files = write_design(d, out, mat=mat, plot=plot, update_latest=False,
                                 transaction=tx, figures=figures)
        if update_latest:
            record_latest(out)
        return files
    files = transaction.final(_write_design_files(d, transaction.stage, mat, plot,
                                                  figures))
    if update_latest:  # once the folder is published, not before
        transaction.after.append(lambda: record_latest(out))
    return files


def record_latest(out):
    try:
        atomic_write_text(LATEST_POINTER, str(Path(out).resolve()) + "\n")
    except OSError:
        pass  # a read-only working folder, or a pointer that is a directory


def _write_design_files(d, out: Path, mat: bool, plot: bool, figures=None) -> dict:
    from .spec.config import config_hash

    if plot and figures is not None:  # first: the child draws while the files are written
        from .plots.design import design_panel

        figures.submit("design_figure", *design_panel(d))
    files = {}
    files["config"] = save_config(out / "config.yaml", d.config)
    arrays = d.arrays()
    files["npz"] = save_npz(out / "design.npz", arrays)
    ctrl = d.controller()
    files["controller"] = save_npz(out / "controller.npz", ctrl.arrays())
    if mat:
        from .controller import mat_arrays

        files["mat"] = save_mat(out / "design.mat", arrays)
        files["controller_mat"] = save_mat(out / "controller.mat", mat_arrays(ctrl))
    timings = dict(d.timings)
    summary = d.summary()
    summary["timings_s"] = timings  # the figure's time added below
    summary["config_hash"] = config_hash(d.config)
    summary["versions"] = package_versions()
    if plot:  # last: the worker's child has had the most time to draw it
        files["png"], timings["plot"] = _save_design_figure(d, out / "eigenvalues.png",
                                                            figures)
    files["json"] = save_json(out / "design.json", summary)
    return files


def _save_design_figure(d, path: Path, figures=None) -> tuple[Path, float]:
    """eigenvalues.png of design ``d``: the PNG the worker ``figures`` drew, or (no
    worker, or it failed) drawn here. Returns (path, seconds the drawing took)."""
    import time

    got = figures.result() if figures is not None else None
    if got is not None:
        png, seconds = got
        return atomic_write_bytes(path, png), seconds
    from . import plots

    t0 = time.perf_counter()
    path = save_figure(plots.design_eigenvalues(d), path)
    return path, time.perf_counter() - t0


MAX_POINTER_BYTES = 4096


def latest_design() -> Path:
    """Folder of the most recent design written by ``phsdesign design`` (from cwd)."""
    ptr = LATEST_POINTER
    if not ptr.exists():
        raise ConfigError("DESIGN", "a design folder or design.npz (no design has been "
                          "written yet: run 'phsdesign design CONFIG' first)", "nothing")
    if not ptr.is_file():
        raise ConfigError(str(ptr), "a file naming the latest design (delete it and give "
                          "DESIGN)", "a directory or device")
    try:
        with open(ptr, "rb") as f:
            raw = f.read(MAX_POINTER_BYTES + 1)
        text = raw.decode("utf-8").strip()
    except (OSError, UnicodeDecodeError):
        text = None
    if not text or len(raw) > MAX_POINTER_BYTES or "\0" in text or "\n" in text:
        raise ConfigError(str(ptr), "the path of a design folder, as 'phsdesign design' "
                          "writes it (delete the file and give DESIGN)", "other content")
    return Path(text)


def resolve_design_path(design=None) -> Path:
    """A design folder (or design.npz, or the latest design) -> the folder."""
    p = latest_design() if design is None else Path(design)
    if p.is_file():
        if p.suffix != ".npz":
            raise ConfigError(str(p), "a design folder or a design.npz file", f"{p.suffix} file")
        p = p.parent
    if not p.is_dir():
        raise ConfigError(str(p), "an existing design folder or design.npz", "no such path")
    for f in ("design.npz", "config.yaml"):
        if not (p / f).exists():
            raise ConfigError(str(p), f"a design folder holding {f}", "no such file")
    return p


def load_design_files(design=None) -> tuple[Path, dict, dict]:
    """(folder, resolved config, arrays) of a written design; ConfigError if corrupt."""
    from .controller import check_npz_declared
    from .spec.config import read_yaml, resolve

    p = resolve_design_path(design)
    for _ in range(5):  # a re-design may swap the folder between the two reads
        ident = _identity(p)
        cfg = resolve(read_yaml(p / "config.yaml"), check_files=False)
        # the sizes its headers declare, before a byte of the data is read: a design.npz
        # of compressed zeros declaring 30000 x 30000 arrays is refused here (exit 2)
        check_npz_declared(p / "design.npz", str(p / "design.npz"), "Ac")
        try:
            with np.load(p / "design.npz", allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as exc:  # zipfile.BadZipFile, ValueError, OSError, EOFError
            raise ConfigError(str(p / "design.npz"), "a readable design.npz",
                              f"a corrupt file ({type(exc).__name__}: {exc})") from None
        if _identity(p) == ident:
            break
    _remember(p, ident)
    return p, cfg, arrays


DESIGN_KEYS = ("J", "R", "Q", "B", "K", "L", "Ac", "Qc", "Jc", "Rc", "Bc", "alpha")
#: A stored design's R_c must equal alpha I to this (the design itself stops above it).
RC_RECOVERY_RTOL = 1e-5


def design_controller(cfg: dict, arrays: dict, where: str):
    """Rebuild the design model from its config and the controller from a stored design.

    The stored plant (J, R, Q, B) must be the plant that ``cfg`` discretizes at its
    n_c (else the design was made from another model); the controller must pass the
    checks of :func:`phsdesign.controller.check` (finite, consistent port-Hamiltonian
    form) and its R_c must be the alpha I of the design. Returns
    ``(P, controller)``: the rebuilt :class:`~phsdesign.plant.discretize.PHSystem`
    and the :class:`~phsdesign.controller.Controller` of Prop:Main. Raises ConfigError
    naming ``where``.
    """
    from .controller import Controller, PHForm, check
    from .spec.config import build_plant

    missing = [k for k in DESIGN_KEYS if k not in arrays]
    if missing:
        raise ConfigError(where, "the design contract keys", f"missing {missing}")
    arr = {}
    for k in DESIGN_KEYS:
        a = np.asarray(arrays[k])
        if a.dtype.kind not in "biuf":
            raise ConfigError(where, f"a numeric array {k}", f"dtype {a.dtype}")
        arr[k] = a.astype(float)
    P = build_plant(cfg)
    model, n, m = cfg["plant"]["model"], P.n, P.m
    for k in ("J", "R", "Q", "B"):
        ref, got = getattr(P, k), arr[k]
        scale = max(float(np.abs(ref).max()), 1e-300)
        if got.shape != ref.shape or not np.allclose(got, ref, rtol=1e-10, atol=1e-12 * scale):
            found = (f"{k} of shape {got.shape}" if got.shape != ref.shape else
                     f"{k} differing by {np.abs(got - ref).max() / scale:.1e} (relative)")
            raise ConfigError(where, f"the plant of its config.yaml (model {model!r}, "
                              f"n_c = {n}, {m} inputs)", f"a design made from another "
                              f"model ({found})")
    shapes = {"K": (m, n), "L": (n, m), "Ac": (n, n), "Qc": (n, n), "Rc": (n, n),
              "Jc": (n, n), "Bc": (n, m), "alpha": ()}
    for k, shp in shapes.items():
        if arr[k].shape != shp:
            raise ConfigError(where, f"{k} of shape {shp}", f"shape {arr[k].shape}")
        if not np.all(np.isfinite(arr[k])):
            raise ConfigError(where, f"finite entries in {k}", "inf or nan")
    ph = PHForm(Jc=arr["Jc"], Rc=arr["Rc"], Qc=arr["Qc"], Bc=arr["Bc"])
    ctrl = Controller(Ac=arr["Ac"], By=arr["L"], Br=P.B, Cc=arr["K"], Dc=np.zeros((m, m)),
                      ph=ph, input_names=P.output_names, output_names=P.input_names,
                      ports=P.input_names, name=cfg["name"], kind="spr-ph",
                      info={"design_n_c": n, "source": where})
    check(ctrl, where)
    alpha = float(arr["alpha"])
    err = float(np.linalg.norm(arr["Rc"] - alpha * np.eye(n)) / (alpha * np.sqrt(n)))
    if not (alpha > 0 and err <= RC_RECOVERY_RTOL):
        raise ConfigError(where, f"Rc = alpha I (alpha = {alpha:g}) to {RC_RECOVERY_RTOL:.0e}, "
                          "as the design wrote it", f"a relative difference of {err:.1e}")
    return P, ctrl


@dataclass(frozen=True)
class ControllerSource:
    """A controller with what came with it.

    ``config``: the plant's config (the design's config.yaml, or a config.yaml beside a
    controller.npz; None for a bare controller). ``design_model``: for a design, the
    n_c model whose state the observer estimates (simulate's observer outputs and the
    LQG baseline need it). ``folder``: where results go by default.
    """

    controller: object
    config: dict | None
    design_model: object | None
    folder: Path | None
    path: Path | None
    kind: str  # "design" | "controller"


def load_source(path=None) -> ControllerSource:
    """A design folder, design.npz, controller.npz (or any .npz in the controller
    contract), a MATLAB .mat controller, or None (the latest design)."""
    from .controller import load

    if path is None:
        return _design_source(resolve_design_path(None))
    p = Path(path)
    if p.is_dir():
        if (p / "design.npz").exists():
            return _design_source(resolve_design_path(p))
        if (p / "controller.npz").exists():
            p = p / "controller.npz"
        else:
            raise ConfigError(str(p), "a design folder (design.npz) or a controller folder "
                              "(controller.npz)", "neither file")
    if not p.exists():
        raise ConfigError(str(p), "an existing design folder, design.npz, controller.npz "
                          "or .mat file", "no such path")
    if p.suffix == ".npz" and p.name == "design.npz":
        return _design_source(resolve_design_path(p))
    ident = _identity(p.parent)
    ctrl = load(p)
    if p.suffix == ".mat":  # a bare controller from MATLAB: no plant, no folder of its own
        return ControllerSource(controller=ctrl, config=None, design_model=None, folder=None,
                                path=p, kind="controller")
    cfg = None
    beside = p.parent / "config.yaml"
    if beside.exists():
        from .spec.config import read_yaml, resolve

        cfg = resolve(read_yaml(beside), check_files=False)
    # results go into this folder only while it is still this controller's (a re-run of
    # reduce replaces it whole)
    _remember(p.parent, ident)
    return ControllerSource(controller=ctrl, config=cfg, design_model=None, folder=p.parent,
                            path=p, kind="controller")


def _design_source(folder: Path) -> ControllerSource:
    folder, cfg, arrays = load_design_files(folder)
    where = str(folder / "design.npz")
    P, ctrl = design_controller(cfg, arrays, where)
    return ControllerSource(controller=ctrl, config=cfg, design_model=P, folder=folder,
                            path=folder / "design.npz", kind="design")


def as_source(obj) -> ControllerSource:
    """A :class:`ControllerSource` from a path (or None: the latest design), a
    :class:`~phsdesign.synthesis.pipeline.Design`, a
    :class:`~phsdesign.controller.Controller` (no plant config) or a source."""
    from .controller import Controller

    if isinstance(obj, ControllerSource):
        return obj
    if isinstance(obj, Controller):
        return ControllerSource(controller=obj, config=None, design_model=None, folder=None,
                                path=None, kind="controller")
    if hasattr(obj, "controller") and hasattr(obj, "plant") and hasattr(obj, "config"):
        return ControllerSource(controller=obj.controller(), config=obj.config,
                                design_model=obj.plant, folder=None, path=None,
                                kind="design")
    return load_source(obj)
