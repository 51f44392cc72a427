"""Paths given on the command line, checked before the file system sees them.

A path with a component longer than the file system allows (``NAME_MAX``, 255 bytes on
Linux) or longer as a whole than ``PATH_MAX`` (4096 bytes with its terminating NUL) makes
every system call on it fail with ENAMETOOLONG, an ``OSError`` that ``Path.exists`` and
``Path.is_dir`` do not swallow: without this check it surfaced as an internal error.
:func:`check_path` turns it into bad input (exit status 2) naming the option and the
bound; every command calls it on its input paths (configs, controllers, designs) before
it opens them.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ConfigError

#: Longest path component in bytes where ``os.pathconf`` cannot tell (Linux, macOS).
NAME_MAX = 255
#: Longest path in bytes (with its terminating NUL) where ``os.pathconf`` cannot tell.
PATH_MAX = 4096


def _limit(path: Path, name: str, default: int) -> int:
    """``os.pathconf`` of the nearest existing folder on the way to ``path`` (the limits
    are those of its file system), else ``default``."""
    if not hasattr(os, "pathconf"):
        return default
    here = path if path.is_absolute() else Path.cwd() / path
    for folder in (here.parent, *here.parent.parents):
        try:
            if folder.is_dir():
                return int(os.pathconf(folder, name))
        except (OSError, ValueError):
            continue
    return default


def check_path(path, key: str):
    """``path`` (str or Path; None passes) if the file system can take it, else
    ConfigError naming ``key``: no NUL byte, no component over NAME_MAX bytes
    (``os.pathconf(..., "PC_NAME_MAX")`` of its file system where available) and at most
    PATH_MAX - 1 bytes as a whole."""
    if path is None:
        return None
    text = os.fspath(path)
    if "\0" in text:
        raise ConfigError(key, "a path without NUL bytes", repr(text))
    p = Path(text)
    name_max = None
    for part in p.parts:
        size = len(os.fsencode(part))
        if size <= NAME_MAX // 2:  # every file system takes that: no pathconf needed
            continue
        if name_max is None:
            name_max = _limit(p, "PC_NAME_MAX", NAME_MAX)
        if size > name_max:
            raise ConfigError(key, f"path components of at most {name_max} bytes (the "
                              "file system's NAME_MAX)",
                              f"a component of {size} bytes ({part[:40]}...)")
    size = len(os.fsencode(text))
    if size >= PATH_MAX // 2:
        path_max = _limit(p, "PC_PATH_MAX", PATH_MAX)
        if size > path_max - 1:
            raise ConfigError(key, f"a path of at most {path_max - 1} bytes (the file "
                              "system's PATH_MAX)", f"a path of {size} bytes")
    return path


def check_source(path, key: str = "CONTROLLER"):
    """:func:`check_path` of a controller argument; for None (the latest design) of the
    path that ``results/.latest_design`` names, when it names one."""
    if path is not None:
        return check_path(path, key)
    from . import files

    try:
        latest = files.latest_design()
    except ConfigError:
        return None  # no latest design: load_source says so
    check_path(latest, str(files.LATEST_POINTER))
    return None
