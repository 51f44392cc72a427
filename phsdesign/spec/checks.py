"""The small validators every config section uses: unknown keys (with the closest
valid one suggested), numbers, type names. Kept apart so that the spec modules above
them (config, discretization) import them without importing each other."""

from __future__ import annotations

import difflib

import numpy as np

from ..errors import ConfigError, shorten


def _suggest(key, valid):
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    return f"did you mean {close[0]!r}?" if close else f"valid keys: {', '.join(valid)}"


def _check_keys(d, valid, where):
    for k in d:
        if k not in valid:
            path = f"{where}.{k}" if where else str(k)
            raise ConfigError(path, f"one of the keys {list(valid)}", f"unknown key {k!r}",
                              hint=_suggest(k, valid))


def _type_name(v):
    return type(v).__name__ if v is not None else "null"


def _number(v, key, positive=False, integer=False, allow_none=False):
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(key, "an integer" if integer else "a number",
                          f"{_type_name(v)} {v!r}")
    if integer and int(v) != v:
        raise ConfigError(key, "an integer", repr(v))
    try:
        finite = np.isfinite(float(v))
    except OverflowError:  # an int beyond the float range
        finite = False
    if not finite:
        raise ConfigError(key, "a finite number", shorten(repr(v), 40))
    if positive and v <= 0:
        raise ConfigError(key, "a positive number", repr(v))
    return int(v) if integer else float(v)
