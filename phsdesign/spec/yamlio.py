"""Reading and writing config YAML: the YAML 1.2 core schema, no duplicate keys, and
the limits a config may ask of the loader.

:func:`safe_load` reads text, :func:`read_yaml` a file (ConfigError naming it),
:func:`dump_yaml` writes a config that reads back identically under YAML 1.1 and 1.2.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from ..errors import ConfigError

#: Limits of what a config may ask of the loader (issue 14: a 377-byte alias bomb
#: expanded to a 16 MB design.json; /dev/zero was read until the OOM killer came).
MAX_CONFIG_BYTES = 1 << 20
MAX_CONFIG_VALUES = 100_000   # scalars and containers, aliases counted as expanded
MAX_CONFIG_DEPTH = 32
MAX_OVERRIDE_CHARS = 100_000

_INT, _FLOAT, _BOOL = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
                       "tag:yaml.org,2002:bool")


class YAMLLimitError(yaml.YAMLError):
    """A YAML document the loader refuses (duplicate key, too large, too deep)."""


class _SafeLoader(yaml.SafeLoader):
    """yaml.SafeLoader (plain data only, no Python objects) with the YAML 1.2 core
    schema for numbers and booleans, and no duplicate keys.

    PyYAML follows YAML 1.1: ``0120`` is an octal 80, ``1:20`` a base-60 80, ``yes`` a
    boolean, and ``1e-5`` (no dot) a string. YAML 1.2, and every other reader of the
    config, reads 120, the string '1:20', the string 'yes' and the float 1e-5. A key
    given twice is an error naming both lines (YAML 1.1 keeps the last silently).
    """

    def compose_node(self, parent, index):
        """The depth limit while the document is composed: one nested deeper than
        MAX_CONFIG_DEPTH is refused at that level, before PyYAML's scanner (its cost is
        quadratic in flow depth: 2 s for a list 1000 levels deep) reads the rest. The
        same levels as :func:`_check_size`'s (the root is level 1); aliases are counted
        there, as expanded."""
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_CONFIG_DEPTH:
                raise YAMLLimitError(f"nesting deeper than {MAX_CONFIG_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: SafeConstructor names it
                break
            if first is not None:
                where = f"lines {first} and {line}" if first != line else f"line {line}"
                raise YAMLLimitError(f"duplicate key {str(key)[:80]!r} at {where}")
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


_SafeLoader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in res if tag not in (_INT, _FLOAT, _BOOL)]
    for ch, res in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_SafeLoader.add_implicit_resolver(_BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                  list("tTfF"))
_SafeLoader.add_implicit_resolver(
    _INT, re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$"), list("-+0123456789"))
_SafeLoader.add_implicit_resolver(
    _FLOAT, re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                       r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."))


def _construct_int(loader, node):
    v = loader.construct_scalar(node)
    if v.startswith("0o"):
        return int(v[2:], 8)
    if v.startswith("0x"):
        return int(v[2:], 16)
    return int(v, 10)  # 0120 is 120 (YAML 1.2: no octal without 0o)


def _construct_bool(loader, node):
    v = loader.construct_scalar(node)
    if v.lower() not in ("true", "false"):  # an explicit !!bool on another word
        raise ValueError(f"not a YAML 1.2 boolean: {v[:20]!r}")
    return v.lower() == "true"


_SafeLoader.add_constructor(_INT, _construct_int)
_SafeLoader.add_constructor(_BOOL, _construct_bool)


def _check_size(data):
    """Count the values of ``data`` as expanded (aliases too) and its depth; raise
    YAMLLimitError past MAX_CONFIG_VALUES or MAX_CONFIG_DEPTH."""
    count = 0
    stack = [(data, 1)]
    while stack:
        v, depth = stack.pop()
        count += 1
        if count > MAX_CONFIG_VALUES:
            raise YAMLLimitError(f"more than {MAX_CONFIG_VALUES} values (aliases "
                                 "counted as expanded)")
        if depth > MAX_CONFIG_DEPTH:
            raise YAMLLimitError(f"nesting deeper than {MAX_CONFIG_DEPTH} levels")
        if isinstance(v, dict):
            stack.extend((x, depth + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, depth + 1) for x in v)


def safe_load(text):
    """``yaml.safe_load`` with the YAML 1.2 core schema, no duplicate keys and the size
    limits above (see :class:`_SafeLoader`). Raises yaml.YAMLError."""
    if len(text) > MAX_CONFIG_BYTES:
        raise YAMLLimitError(f"a document of {len(text)} characters (at most "
                             f"{MAX_CONFIG_BYTES})")
    try:
        data = yaml.load(text, Loader=_SafeLoader)  # a SafeLoader subclass: no code runs
    except RecursionError:
        raise YAMLLimitError("nesting too deep for the parser") from None
    except yaml.YAMLError:
        raise
    except (ValueError, TypeError, AttributeError, OverflowError) as exc:
        # a value the constructors cannot build: an integer of over 4300 digits (Python's
        # limit), an explicit tag on a wrong value (!!int foo, !!timestamp foo)
        raise YAMLLimitError(f"a value that cannot be read ({type(exc).__name__}: "
                             f"{str(exc)[:80]})") from None
    _check_size(data)
    return data


def read_yaml(path) -> dict:
    """Read a YAML mapping with :func:`safe_load`; ConfigError for missing/bad files."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(str(p), "an existing config file", "no such file")
    if p.is_dir():
        raise ConfigError(str(p), "a YAML file", "a directory")
    if not p.is_file():
        raise ConfigError(str(p), "a regular YAML file", "a device, pipe or socket")
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(str(p), "a readable file", exc.strerror or str(exc)) from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(str(p), f"a config of at most {MAX_CONFIG_BYTES >> 10} KiB",
                          "a larger file")
    try:
        data = safe_load(raw.decode("utf-8"))
    except YAMLLimitError as exc:
        raise ConfigError(str(p), "valid YAML within the limits", str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(str(p), "valid YAML", f"a syntax error{where}: {problem}") from None
    except UnicodeDecodeError:
        raise ConfigError(str(p), "a UTF-8 text file", "binary data") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(str(p), "a YAML mapping at top level", type(data).__name__)
    return data


class _SafeDumper(yaml.SafeDumper):
    """PyYAML's dumper quotes a string only when YAML 1.1 would read it as something
    else; a config.yaml must also read back as written under YAML 1.2 (the loader
    above), where '1E0' is a float. It knows both schemas' resolvers, so it quotes what
    either would take for a number or a boolean."""


for _ch, _res in _SafeLoader.yaml_implicit_resolvers.items():
    for _tag, _rx in _res:
        _SafeDumper.add_implicit_resolver(_tag, _rx, [_ch])


def dump_yaml(cfg: dict) -> str:
    return yaml.dump(cfg, Dumper=_SafeDumper, sort_keys=False, default_flow_style=None)
