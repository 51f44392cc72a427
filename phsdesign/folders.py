"""Result folders on disk: atomic file writes, folders written as one unit, locks.

- :func:`atomic_write_bytes`: a temporary file in the target folder, fsync, rename; into
  a design folder this process loaded, only while it is still that folder.
- :class:`FolderTransaction`: a whole folder staged beside its target and swapped in
  with one atomic exchange (renameat2), under the folder's lock: a command that makes
  a folder of its own (design, reduce, paper) and replaces only a folder of its kind.
- :class:`ResultSet`: the files a command adds to a folder (verify_*, simulation_*,
  digital.*, ...) published as one unit the same way: the folder's other files are
  linked into the staging folder, the set is written beside them, one exchange.
- :func:`record_writes`: the paths written in a block (the CLI's ``--json``).

:mod:`phsdesign.files` builds the result formats (npz, json, mat, png) on these.
"""

from __future__ import annotations

import contextlib
import glob
import os
import tempfile
from pathlib import Path

from .errors import ConfigError

_UMASK = os.umask(0)
os.umask(_UMASK)

_RECORDERS: list[list] = []


@contextlib.contextmanager
def record_writes():
    """Collect the paths of every file this process writes in the block (the CLI's
    ``--json`` lists them and prints the JSON summaries among them)."""
    paths: list = []
    _RECORDERS.append(paths)
    try:
        yield paths
    finally:
        _RECORDERS.remove(paths)


def _record(path: Path):
    for rec in _RECORDERS:
        if path not in rec:
            rec.append(path)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename.

    Into a design folder that this process loaded, the file is written under the
    folder's shared lock, and only if the folder is still the one loaded (a re-design
    replaces it: results of the old design must not land beside the new one).
    """
    path = Path(path)
    key = str(path.parent.resolve())
    if key in _LOADED:
        with folder_lock(Path(key), exclusive=False):
            try:
                same = _identity(path.parent) == _LOADED[key][1]
            except OSError:
                same = False
            if not same:
                raise ConfigError(str(path.parent), "the design folder this command "
                                  "loaded", "a folder replaced by a re-design meanwhile "
                                  f"({path.name} not written)")
            return _atomic_write(path, data)
    return _atomic_write(path, data)


def save_npz(path, arrays: dict) -> Path:
    """``numpy.savez`` into memory, then an atomic write (loadable with numpy.load).
    Here, below both :mod:`phsdesign.files` and :mod:`phsdesign.controller`, which
    write with it (files re-exports it)."""
    import io

    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return atomic_write_bytes(path, buf.getvalue())


def _atomic_write(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; results are ordinary files
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _record(path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


# --------------------------------------------------------------------------- folders
#: How long a writer waits for another process's lock on a folder before it fails.
LOCK_WAIT_S = 10.0
#: Identity (device, inode) of the design folders this process loaded: a result is
#: not written into a folder that a re-design replaced meanwhile.
_LOADED: dict[str, tuple] = {}
#: Open handles kept at most (a script handling many designs must not run out of fds).
MAX_HELD = 32


def _identity(folder: Path):
    """What a folder is, for the loaded-folder guard: the (device, inode) of its
    marker file, which a result set's swap links into the new folder (same inode) and
    a re-design writes anew; of the folder itself where there is no marker."""
    folder = Path(folder)
    try:
        st = os.stat(folder / MARKER)
    except OSError:
        st = os.stat(folder)
    return (st.st_dev, st.st_ino)


def _remember(folder: Path, ident=None):
    """Record ``folder`` as loaded (or written) by this process. An open handle on it
    is kept: while it is open the file system cannot give the folder's inode number to
    a new folder (ext4 does reuse the numbers of deleted folders, so after two
    re-designs a bare number could match again). The handle is on the folder's marker
    file where it has one (what :func:`_identity` compares)."""
    key = str(Path(folder).resolve())
    try:
        marker = Path(folder) / MARKER
        fd = (os.open(marker, os.O_RDONLY) if marker.is_file() else
              os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)))
    except OSError:
        return
    st = os.fstat(fd)
    if ident is not None and ident != (st.st_dev, st.st_ino):
        os.close(fd)  # replaced since it was read: the next write will be refused
        fd = None
    old = _LOADED.pop(key, None)
    if old is not None and old[0] is not None:
        os.close(old[0])
    _LOADED[key] = (fd, ident if ident is not None else (st.st_dev, st.st_ino))
    held = [k for k, v in _LOADED.items() if v[0] is not None]
    for k in held[:max(0, len(held) - MAX_HELD)]:  # the oldest: keep the number only
        os.close(_LOADED[k][0])
        _LOADED[k] = (None, _LOADED[k][1])


def _lock_path(out: Path, kind: str) -> Path:
    # beside the folder, not in it: the folder itself is swapped by a re-design
    return out.parent / f".{out.name}.{kind}"


@contextlib.contextmanager
def folder_lock(out, exclusive: bool, wait: float = LOCK_WAIT_S, kind: str = "swap"):
    """An advisory lock (flock) on result folder ``out``. Two kinds: ``lock``, held
    exclusively by a design for its whole run (a second design into the same folder
    fails at once); ``swap``, held exclusively while a design swaps the folder in and
    shared by a command adding a result to it (a few milliseconds each). Waits up to
    ``wait`` s, then raises ConfigError naming the folder."""
    import fcntl
    import time

    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(_lock_path(out, kind), os.O_RDWR | os.O_CREAT, 0o666 & ~_UMASK)
    except OSError as exc:
        if not exclusive:  # a writable folder under a read-only parent: the identity
            yield          # check of the loaded folder still guards the write
            return
        raise ConfigError(str(out), "a folder whose parent phsdesign can write (for its "
                          "lock file)", exc.strerror or str(exc)) from None
    try:
        t0 = time.monotonic()
        while True:
            try:
                fcntl.flock(fd, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() - t0 >= wait:
                    try:
                        who = os.pread(fd, 32, 0).decode(errors="replace").strip()
                    except OSError:
                        who = ""
                    raise ConfigError(str(out), "a result folder no other phsdesign "
                                      "process is writing", "a folder locked by another "
                                      f"process{f' (pid {who})' if who.isdigit() else ''}"
                                      + (f" for {wait:g} s" if wait > 0 else "")) from None
                time.sleep(0.05)
        if exclusive:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def _probe_writable(folder: Path, key: str):
    """Check, before the work, that ``folder`` can be published, creating nothing:
    the nearest existing ancestor of its parent (where the staging folder and, for a
    new folder, its missing parents are made) is a folder in which phsdesign can make
    a folder (a probe, removed at once). A refused command leaves no empty folder."""
    for anc in (folder, *folder.parents):
        if anc.exists():
            if not anc.is_dir():
                raise ConfigError(key, "a folder path", f"{str(folder)!r}, where "
                                  f"{str(anc)!r} is a file")
            break
    for anc in folder.parents:
        if anc.is_dir():
            break
    try:
        os.rmdir(tempfile.mkdtemp(dir=anc, prefix=".probe."))
    except OSError as exc:
        raise ConfigError(key, "a folder phsdesign can write", f"{str(folder)!r} "
                          f"({exc.strerror or exc})") from None


#: The file that marks a folder as phsdesign's own and says its kind: written into every
#: folder a FolderTransaction or a ResultSet publishes.
MARKER = ".phsdesign"
#: What phsdesign writes into a result folder. A folder holding anything else (a
#: subfolder of its own, a thesis.tex) is not replaced: a re-design would delete it.
RESULT_SUFFIXES = (".npz", ".json", ".png", ".yaml", ".mat", ".csv", ".md")
#: Folder kinds. A command that makes whole folders replaces only a folder of its kind
#: ("design": design and discretize; "reduce": a reduced controller; "paper");
#: "results" is a folder made by a command that adds results (verify --out, ...).
KINDS = ("design", "reduce", "paper", "results")
MARKER_TEXT = "a folder written by phsdesign as one unit\nkind: {kind}\n"


#: The hidden folders a write makes beside its target ``.<name>.<tag>-XXXX``: a
#: FolderTransaction's staging folder, a ResultSet's, the fresh folder it publishes,
#: the old folder of the two-rename fallback.
_TEMP_TAGS = ("staging-", "set-", "fresh-", "old-")


def _is_temp_dir(entry: Path) -> bool:
    n = entry.name
    return (n.startswith(".") and any(f".{t}" in n for t in _TEMP_TAGS)
            and entry.is_dir() and not entry.is_symlink())


def _is_lock_file(entry: Path) -> bool:
    """A lock file of :func:`folder_lock` (``.<name>.lock`` or ``.swap``): empty or a
    pid. A user's ``.notes.lock`` is not one."""
    n = entry.name
    if not (n.startswith(".") and n.endswith((".lock", ".swap")) and entry.is_file()
            and not entry.is_symlink()):
        return False
    try:
        if entry.stat().st_size > 32:
            return False
        return entry.read_bytes().strip().isdigit() or entry.stat().st_size == 0
    except OSError:
        return False


def _ours(entry: Path) -> bool:
    """A hidden entry phsdesign makes in or beside a folder it writes: the marker, a
    lock file, a staging, fresh or old folder of a swap, a probe."""
    return (entry.name == MARKER or entry.name.startswith(".probe.")
            or _is_temp_dir(entry) or _is_lock_file(entry))


def _foreign(folder: Path) -> str | None:
    """The first entry of ``folder`` that phsdesign did not write, or None: a file
    whose suffix is not a result's, or a subfolder without a marker (its own
    subfolders, a paper's loops, a robust run's points/, have one; they are checked
    the same way). A legacy ``points/`` without a marker may hold .json files."""
    for e in sorted(folder.iterdir()):
        if _ours(e):
            continue
        if e.is_symlink():
            return e.name
        if e.is_dir():
            if (e / MARKER).is_file():
                inner = _foreign(e)
                if inner is not None:
                    return f"{e.name}/{inner}"
            elif not (e.name == "points" and all(f.is_file() and f.suffix == ".json"
                                                 for f in e.iterdir())):
                return e.name + "/"
        elif e.suffix not in RESULT_SUFFIXES:
            return e.name
    return None


def folder_kind(folder) -> str | None:
    """The kind of a phsdesign folder (:data:`KINDS`); None for a missing or empty
    folder; ``"foreign"`` for one holding anything phsdesign did not write. Folders of
    earlier versions carry no kind: it is read off their files."""
    folder = Path(folder)
    if not folder.is_dir() or not any(e for e in folder.iterdir() if not _ours(e)
                                      or e.name == MARKER):
        return None
    if _foreign(folder) is not None:
        return "foreign"
    try:
        text = (folder / MARKER).read_text(errors="replace")[:4096]
    except OSError:
        text = ""
    for line in text.splitlines():
        if line.startswith("kind:"):
            kind = line[5:].strip()
            return kind if kind in KINDS else "foreign"
    names = {e.name for e in folder.iterdir()}
    if names & {"design.npz", "plant.npz"}:
        return "design"
    if "reduce.json" in names and "controller.npz" in names:
        return "reduce"
    if "paper.json" in names:
        return "paper"
    return "results"


_WHAT = {"design": "a design folder", "reduce": "a reduced controller's folder",
         "paper": "a paper reproduction folder", "results": "a folder of results",
         "foreign": "a folder holding files phsdesign did not write"}


def _check_not_cwd(out: Path, key: str, shown):
    if out.parent == out:
        raise ConfigError(key, "a folder below the file system's root", repr(str(out)))
    cwd = Path(os.path.realpath(os.getcwd()))
    if cwd == out or out in cwd.parents:
        raise ConfigError(key, "a folder that is not the working folder or one of its "
                          "parents (a result folder is replaced whole when it is "
                          "written)", repr(str(shown)))


def _check_folder(out, key: str, kind: str | None) -> Path:
    """``out`` (a path) as the output of a command, before the work, creating
    nothing: a folder path (not a file), not the working folder, writable; and, when
    it exists, one phsdesign may write into: for ``kind`` (a command that replaces
    the whole folder) a folder of that kind, else (a command adding a result set)
    any folder of phsdesign's own. Returns the resolved folder."""
    from .paths import check_path

    shown = Path(check_path(out, key))  # a component over 255 bytes: ENAMETOOLONG
    real = Path(os.path.realpath(shown))
    if real.exists() and not real.is_dir():
        raise ConfigError(key, "a folder for the results", f"a file {str(shown)!r}")
    _check_not_cwd(real, key, shown)
    _probe_writable(real, key)
    found = folder_kind(real)
    if found is None:
        return real
    if found == "foreign":
        raise ConfigError(key, "a new or empty folder or a phsdesign result folder "
                          "(results are published by replacing the folder whole)",
                          f"{str(shown)!r} holding other files ({_foreign(real)!r}, ...)")
    if kind is not None and found != kind:
        raise ConfigError(key, f"a new or empty folder or {_WHAT[kind]} (this command "
                          "replaces the whole folder, and only one it wrote itself)",
                          f"{str(shown)!r}, {_WHAT[found]}")
    # a folder of result folders (results/, results/sweeps/) is no result folder: a
    # set published into it would relink and swap every folder in it
    allowed = ("design", "results") if kind == "paper" else ("results",)
    for e in sorted(real.iterdir()):
        if e.is_dir() and not _is_temp_dir(e) and (e / MARKER).is_file():
            sub = folder_kind(e)
            if sub not in allowed:
                raise ConfigError(key, "a result folder, not a folder that holds other "
                                  "result folders", f"{str(shown)!r} holding "
                                  f"{_WHAT.get(sub, 'a folder')} {e.name!r}")
    return real


def check_output_dir(out, key: str = "--out") -> Path:
    """The output folder of a command that adds a result set to it (verify, simulate,
    digital, exact, robust, sweep, discretize): a new or empty folder or one of
    phsdesign's own, writable, not the working folder. Checked before the work, and
    nothing is created (:class:`ResultSet` makes the folder when it publishes)."""
    _check_folder(out, key, None)
    return Path(out)


def check_replaceable_dir(out, kind: str, key: str = "--out") -> Path:
    """The output folder of a command that writes the whole folder (``kind``: design,
    reduce, paper): new, empty, or a folder of that kind; checked before the work."""
    _check_folder(out, key, kind)
    return Path(out)


def _renameat2_exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where the
    call or the file system does not support it."""
    import ctypes
    import errno

    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


class FolderTransaction:
    """Write a result folder as one unit: every file goes into a staging folder beside
    ``out``, which then replaces ``out`` in one atomic exchange (renameat2 on Linux;
    elsewhere two renames). Readers see the old complete folder or the new one, never
    a mix, also after SIGINT or SIGKILL. Results that other commands wrote into the
    old folder (verify_*, simulation_*, ...) belonged to the old design and go with it.

    Entering checks ``out`` (a folder path that is new, empty or a folder of this
    ``kind`` that phsdesign wrote, and writable: before the work) and takes the
    folder's exclusive lock; a second writer fails at once, naming the folder. Leaving
    with an exception discards the staging folder and keeps ``out`` as it was.
    """

    def __init__(self, out, key: str = "--out", kind: str = "design"):
        self.out, self.key, self.kind = Path(out), key, kind
        # every file-system operation on the resolved folder: '--out .' has no name,
        # and a symlink is followed (its target is the folder that gets replaced)
        self.real = Path(os.path.realpath(self.out))
        self.stage: Path | None = None
        self._lock = None
        self.after: list = []  # called once the folder is published

    def __enter__(self):
        out = self.real
        _check_folder(self.out, self.key, self.kind)
        out.parent.mkdir(parents=True, exist_ok=True)
        self._lock = folder_lock(out, exclusive=True, wait=0.0, kind="lock")
        self._lock.__enter__()
        try:
            stem = glob.escape(f".{out.name}.")
            for old in out.parent.glob(stem + "staging-*"):
                _rmtree(old)  # a killed design's: we hold the lock, none is live
            with folder_lock(out, exclusive=True):  # the two-rename fallback's old-*
                for old in out.parent.glob(stem + "old-*"):
                    if not out.exists() and (old / "x").is_dir():
                        os.rename(old / "x", out)  # killed between its two renames
                    _rmtree(old)
            self.stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
            os.chmod(self.stage, _mode_of(out))
            _write_unrecorded(self.stage / MARKER, MARKER_TEXT.format(kind=self.kind))
        except BaseException:
            if self.stage is not None:  # a Ctrl-C while the staging folder was made
                _rmtree(self.stage)
            self._lock.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, et, ev, tb):
        try:
            if et is None:
                self._publish()
        except BaseException:
            et = True  # a refused or interrupted publication: discarded below
            raise
        finally:
            if et is not None and self.stage is not None:
                _rmtree(self.stage)
                _drop_records(self.stage)
            self._lock.__exit__(None, None, None)
        if et is None:
            for fn in self.after:
                fn()
        return False

    def _publish(self):
        with folder_lock(self.real, exclusive=True):
            # again, under the lock: a file the user put into the folder while the
            # design ran, or another kind of folder made at the path meanwhile, stays
            found = folder_kind(self.real)
            if found not in (None, self.kind):
                what = (f"{_foreign(self.real)!r} put into it meanwhile"
                        if found == "foreign" else f"{_WHAT[found]} made there meanwhile")
                raise ConfigError(self.key, f"{_WHAT[self.kind]} to replace",
                                  f"{str(self.out)!r} with {what} (nothing replaced)")
            try:
                self._swap()
            except OSError as exc:
                raise _not_replaceable(self.key, self.out, exc) from None

    def _swap(self):
        _exchange(self.stage, self.real)
        _remember(self.real)
        _map_records(self.stage, self.out)

    def final(self, files: dict) -> dict:
        """{kind: path in the staging folder} -> {kind: path once published}."""
        return {k: self.out / Path(p).relative_to(self.stage) for k, p in files.items()}


def _not_replaceable(key: str, shown: Path, exc: OSError) -> ConfigError:
    """The error of a swap the file system refused (a mount point, a read-only parent)."""
    return ConfigError(key, "a folder phsdesign can replace in one rename (not a mount "
                       "point)", f"{str(shown)!r} ({exc.strerror or exc})")


def _exchange(stage: Path, out: Path):
    """Put the folder ``stage`` at ``out`` in one step: an atomic exchange with the old
    folder (then removed), two renames where the system has no exchange."""
    if out.exists():
        if _renameat2_exchange(stage, out):
            _rmtree(stage)  # now the old folder
        else:
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            os.rename(out, old / "x")
            os.rename(stage, out)
            _rmtree(old)
    else:
        os.rename(stage, out)


def _map_records(stage: Path, out: Path):
    """The paths written into ``stage``, as --json lists them, once it is ``out``."""
    for rec in _RECORDERS:
        rec[:] = [out / Path(p).relative_to(stage) if _under(p, stage) else p for p in rec]


def _drop_records(stage: Path):
    for rec in _RECORDERS:  # --json lists no file that was never published
        rec[:] = [p for p in rec if not _under(p, stage)]


def _link_tree(src: Path, dst: Path):
    """Hard links in ``dst`` (an existing folder) to every file below ``src``, the
    same subfolders made (copies where the file system has no hard links). Probes and
    the temporary folders of writes in progress are left out."""
    import shutil

    for e in src.iterdir():
        if e.name.startswith(".probe.") or _is_temp_dir(e):
            continue  # lock files are linked: the same inode, the same flock
        t = dst / e.name
        if e.is_symlink():
            os.symlink(os.readlink(e), t)
        elif e.is_dir():
            t.mkdir()
            _link_tree(e, t)
        else:
            try:
                os.link(e, t)
            except OSError:
                shutil.copy2(e, t)


def make_subfolder(folder) -> Path:
    """A subfolder phsdesign fills file by file (a robust run's or a sweep's points/,
    kept when the run is interrupted), marked as phsdesign's own."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / MARKER).exists():
        atomic_write_text(folder / MARKER, MARKER_TEXT.format(kind="results"))
    return folder


def _inodes(folder: Path) -> dict:
    """{relative path: (device, inode)} of every file below ``folder``."""
    out = {}
    for root, _dirs, names in os.walk(folder):
        for n in names:
            p = Path(root) / n
            st = os.lstat(p)
            out[p.relative_to(folder)] = (st.st_dev, st.st_ino)
    return out


class ResultSet:
    """The files one command adds to a result folder (verify_nc200.*, digital.json with
    controller_dt.npz, ...), published as one unit, as a design folder is.

    Entering checks ``out`` (:func:`check_output_dir`), then makes a staging folder
    ``.<name>.set-*`` beside it (held with a flock on the folder itself, so that no
    other writer takes it for a killed one's) holding hard links to the folder's files,
    so that the writer reads the folder (its config.yaml) where it writes. Leaving,
    under the folder's exclusive swap lock: a fresh folder ``.<name>.fresh-*`` linked
    from the folder as it is then (another command may have added its own set
    meanwhile), the files the writer wrote (and without those it removed) moved in,
    and one atomic exchange. Readers see the folder before or after the whole set,
    never a part, also after SIGINT or SIGKILL; two runs into one folder leave the
    complete set of one of them. Into a folder this process loaded (a design, a
    controller), the set is published only while the folder is still that one (a
    re-design meanwhile: the set is discarded, ConfigError). A new folder gets the
    marker of ``kind``; an existing one without a marker (an earlier version's) the
    kind read off its files.
    """

    def __init__(self, out, key: str = "--out", kind: str = "results"):
        self.out, self.key, self.kind = Path(out), key, kind
        self.real = Path(os.path.realpath(self.out))
        self.stage: Path | None = None
        self._fd = None

    def __enter__(self):
        out = self.real
        _check_folder(self.out, self.key, None)
        self.expect = _LOADED.get(str(out), (None, None))[1]
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            # under the shared swap lock: a publisher's _clean_stale (which holds it
            # exclusively) never sees this stage made but not yet held, and no set is
            # swapped in while the folder is linked
            with folder_lock(out, exclusive=False):
                self.stage = Path(tempfile.mkdtemp(dir=out.parent,
                                                   prefix=f".{out.name}.set-"))
                self._fd = _hold(self.stage)
                self._ino = os.stat(self.stage).st_ino
                os.chmod(self.stage, _mode_of(out))
                if out.is_dir():
                    _link_tree(out, self.stage)
            self._marker(self.stage)
            self._snapshot = _inodes(self.stage)
        except BaseException as exc:
            self._discard()
            if isinstance(exc, OSError):
                raise ConfigError(self.key, "a folder phsdesign can read and link",
                                  f"{str(self.out)!r} ({exc.strerror or exc})") from None
            raise
        return self

    def _marker(self, folder: Path):
        if not (folder / MARKER).exists():
            kind = folder_kind(self.real) if self.real.is_dir() else None
            kind = kind if kind in KINDS else self.kind
            _write_unrecorded(folder / MARKER, MARKER_TEXT.format(kind=kind))

    def _discard(self):
        if self.stage is not None:
            _rmtree(self.stage)
            _drop_records(self.stage)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __exit__(self, et, ev, tb):
        try:
            if et is None:
                self._publish()
        finally:
            self._discard()
        return False

    def _publish(self):
        out, stage = self.real, self.stage
        try:
            intact = os.stat(stage).st_ino == self._ino
        except OSError:
            intact = False
        if not intact:  # never infer removals from a staging folder that is gone
            raise ConfigError(self.key, "a result folder whose staging folder stays in "
                              "place", f"{str(stage)!r} removed meanwhile (nothing written)")
        now = _inodes(stage)
        written = [rel for rel, ino in now.items() if self._snapshot.get(rel) != ino]
        removed = [rel for rel in self._snapshot if rel not in now]
        with folder_lock(out, exclusive=True):
            if self.expect is not None:
                try:
                    same = _identity(out) == self.expect
                except OSError:
                    same = False
                if not same:
                    raise ConfigError(str(self.out), "the design folder this command "
                                      "loaded", "a folder replaced by a re-design "
                                      "meanwhile (its results not written)")
            _clean_stale(out)
            fresh = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.fresh-"))
            try:
                os.chmod(fresh, _mode_of(out))
                if out.is_dir():  # as it is now: with sets other commands added meanwhile
                    _link_tree(out, fresh)
                self._marker(fresh)
                for rel in removed:  # the writer removed a file of its own set
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(fresh / rel)
                for rel in written:
                    t = fresh / rel
                    t.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(stage / rel, t)
                _exchange(fresh, out)
            except OSError as exc:
                _rmtree(fresh)
                raise _not_replaceable(self.key, self.out, exc) from None
            except BaseException:
                _rmtree(fresh)
                raise
            if self.expect is not None:  # under the lock: no re-design in between
                _remember(out)
        _map_records(stage, self.out)

    def final(self, files: dict) -> dict:
        """{kind: path in the staging folder} -> {kind: path once published}."""
        return {k: self.out / Path(p).relative_to(self.stage) for k, p in files.items()}


def _mode_of(out: Path) -> int:
    """The permission bits the folder that replaces ``out`` gets: ``out``'s own (its
    mode, a setgid bit), or those of a new folder."""
    import stat

    try:
        return stat.S_IMODE(os.stat(out).st_mode) | stat.S_IRWXU  # writable by its writer
    except OSError:
        return 0o777 & ~_UMASK


def _hold(folder: Path) -> int:
    """An open handle on ``folder`` with a shared flock: a live writer's staging folder
    (:func:`_clean_stale` removes only those nobody holds)."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    fcntl.flock(fd, fcntl.LOCK_SH)
    return fd


def _clean_stale(out: Path):
    """Remove the ``.<name>.set-*`` folders beside ``out`` that no live writer holds
    (left by a killed one), and ``.<name>.fresh-*`` (made and consumed under the
    folder's exclusive swap lock, which the caller holds)."""
    import fcntl

    stem = glob.escape(f".{out.name}.")
    for old in out.parent.glob(stem + "fresh-*"):
        _rmtree(old)
    for old in out.parent.glob(stem + "set-*"):
        try:
            fd = os.open(old, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue  # a live writer's
        _rmtree(old)
        os.close(fd)


def _write_unrecorded(path: Path, text: str):
    """A marker: written atomically, not listed among a command's files (--json)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def result_set(out, key: str = "--out", kind: str = "results"):
    """``with result_set(out) as rs:`` write into ``rs.stage``, return
    ``rs.final(files)`` after the block (:class:`ResultSet`)."""
    with ResultSet(out, key, kind) as rs:
        yield rs


def _under(p, folder) -> bool:
    try:
        Path(p).relative_to(folder)
        return True
    except ValueError:
        return False


def _rmtree(p: Path):
    import shutil

    shutil.rmtree(p, ignore_errors=True)
