"""Result folders on disk: atomic file writes, folders written as one unit, locks.

- :func:`atomic_write_bytes`: a temporary file in the target folder, fsync, rename; into
  a design folder this process loaded, only while it is still that folder.
- :class:`FolderTransaction`: a whole folder staged beside its target and swapped in
  with one atomic exchange (renameat2), under the folder's lock.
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
    st = os.stat(folder)
    return (st.st_dev, st.st_ino)


def _remember(folder: Path, ident=None):
    """Record ``folder`` as loaded (or written) by this process. An open handle on it
    is kept: while it is open the file system cannot give the folder's inode number to
    a new folder (ext4 does reuse the numbers of deleted folders, so after two
    re-designs a bare number could match again)."""
    key = str(Path(folder).resolve())
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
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
    """Create ``folder`` and a file in it now, before the work (ConfigError if not)."""
    for anc in (folder, *folder.parents):
        if anc.exists():
            if not anc.is_dir():
                raise ConfigError(key, "a folder path", f"{str(folder)!r}, where "
                                  f"{str(anc)!r} is a file")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".probe.")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise ConfigError(key, "a folder phsdesign can write", f"{str(folder)!r} "
                          f"({exc.strerror or exc})") from None


def check_output_dir(out, key: str = "--out") -> Path:
    """The output folder of a command that adds results to it: creatable and
    writable, checked before the work starts."""
    out = Path(out)
    _probe_writable(out, key)
    return out


#: Files whose presence marks a folder as phsdesign's own, which a re-design may replace
#: (MARKER: written into every folder a FolderTransaction publishes).
MARKER = ".phsdesign"
DESIGN_MARKERS = (MARKER, "design.npz", "plant.npz", "controller.npz")
#: What phsdesign writes into a result folder. A folder holding anything else (a
#: subfolder, a thesis.tex) is not replaced: a re-design would delete it.
RESULT_SUFFIXES = (".npz", ".json", ".png", ".yaml", ".mat", ".csv")


def _check_replaceable(folder: Path, key: str, shown: Path):
    entries = list(folder.iterdir())
    if not entries:
        return
    names = {e.name for e in entries}
    foreign = sorted(e.name for e in entries
                     if e.name != MARKER and not e.name.startswith(".probe.")
                     and (e.is_dir() or e.suffix not in RESULT_SUFFIXES))
    if not any(m in names for m in DESIGN_MARKERS) or foreign:
        what = foreign[0] if foreign else sorted(names)[0]
        raise ConfigError(key, "an empty folder or a phsdesign result folder (a design "
                          "replaces the whole folder)", f"{str(shown)!r} holding other "
                          f"files ({what!r}, ...)")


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

    Entering checks ``out`` (a folder path that is empty or phsdesign's own, and
    writable: before the work) and takes the folder's exclusive lock; a second writer
    fails at once, naming the folder. Leaving with an exception discards the staging
    folder and keeps ``out`` as it was.
    """

    def __init__(self, out, key: str = "--out"):
        self.out, self.key = Path(out), key
        # every file-system operation on the resolved folder: '--out .' has no name,
        # and a symlink is followed (its target is the folder that gets replaced)
        self.real = Path(os.path.realpath(self.out))
        self.stage: Path | None = None
        self._lock = None
        self.after: list = []  # called once the folder is published

    def __enter__(self):
        out = self.real
        if out.exists():
            if not out.is_dir():
                raise ConfigError(self.key, "a folder for the design", f"a file {str(self.out)!r}")
            _check_replaceable(out, self.key, self.out)
        if out.parent == out:
            raise ConfigError(self.key, "a folder below the file system's root", repr(str(out)))
        cwd = Path(os.path.realpath(os.getcwd()))
        if cwd == out or out in cwd.parents:
            raise ConfigError(self.key, "a folder that is not the working folder or one of "
                              "its parents (a design replaces its whole folder)",
                              repr(str(self.out)))
        _probe_writable(out.parent, self.key)
        self._lock = folder_lock(out, exclusive=True, wait=0.0, kind="lock")
        self._lock.__enter__()
        try:
            stem = glob.escape(f".{out.name}.")
            for pattern in (stem + "staging-*", stem + "old-*"):
                for old in out.parent.glob(pattern):
                    _rmtree(old)  # left by a killed writer: we hold the lock, none is live
            self.stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
            os.chmod(self.stage, 0o777 & ~_UMASK)
            atomic_write_text(self.stage / MARKER, "a folder written by phsdesign as one unit\n")
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, et, ev, tb):
        try:
            if et is None:
                self._publish()
            elif self.stage is not None:
                _rmtree(self.stage)
                for rec in _RECORDERS:  # --json lists no file that was never published
                    rec[:] = [p for p in rec if not _under(p, self.stage)]
        finally:
            self._lock.__exit__(None, None, None)
        if et is None:
            for fn in self.after:
                fn()
        return False

    def _publish(self):
        with folder_lock(self.real, exclusive=True):
            try:
                self._swap()
            except OSError as exc:
                _rmtree(self.stage)
                raise ConfigError(self.key, "a folder phsdesign can replace in one rename "
                                  "(not a mount point)", f"{str(self.out)!r} "
                                  f"({exc.strerror or exc})") from None

    def _swap(self):
        out, stage = self.real, self.stage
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
        _remember(out)
        for rec in _RECORDERS:
            rec[:] = [self.out / Path(p).relative_to(stage) if _under(p, stage) else p
                      for p in rec]

    def final(self, files: dict) -> dict:
        """{kind: path in the staging folder} -> {kind: path once published}."""
        return {k: self.out / Path(p).relative_to(self.stage) for k, p in files.items()}


def _under(p, folder) -> bool:
    try:
        Path(p).relative_to(folder)
        return True
    except ValueError:
        return False


def _rmtree(p: Path):
    import shutil

    shutil.rmtree(p, ignore_errors=True)
