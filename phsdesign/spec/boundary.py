"""``plant.boundary``: what holds each end of the plant, as config.

Each end (``left`` at zeta = a, ``right`` at zeta = b) is one of

- a condition: ``clamped``, ``free``, ``pinned``, ``sliding`` (beam), ``fixed``,
  ``free`` (wave, general);
- a list of ports: ``[force, torque]`` (force-driven: the input is an effort, the
  output the collocated velocity) or ``[velocity, angular_velocity]`` (velocity-driven:
  the input is a velocity, the output the force); the components not listed are free;
- a mapping ``{condition:, zero:, ports:, body:}``: ``condition`` (or ``zero``, the list
  of co-energies that vanish) holds the components that no port and no body takes;
  ``body: {mass:, inertia:}`` is a rigid body at the end (its momentum is a state).

An end resolves to the shortest of these forms that says the same, so the configs of
earlier versions (``{left: clamped, right: [force, torque]}``) resolve, and hash, as
before. :func:`terminations` turns a resolved boundary into what the discretizations
use: per end and per conjugate pair, the co-energy the end gives (``effort`` or
``flow``), the port that drives it and the body that holds it.

Signs. For a conjugate pair (q, p) with sigma = P1[q, p], co-energies e_q (the effort:
a force, a torque, a voltage) and e_p (the flow: a velocity), the port variables are
physical at both ends (a force in the direction of positive displacement, the
velocity of the end):

=================  ==========================  ==========================
end                right, zeta = b             left, zeta = a
=================  ==========================  ==========================
force-driven       u = e_q(b),  y = s e_p(b)    u = -e_q(a), y = s e_p(a)
velocity-driven    u = s e_p(b), y = e_q(b)     u = s e_p(a), y = -e_q(a)
held (clamped)     e_p(b) = 0                   e_p(a) = 0
free               e_q(b) = 0                   e_q(a) = 0
body, inertia m    m dv/dt = u - e_q(b)         m dv/dt = u + e_q(a)
                   v = s e_p(b), y = v          v = s e_p(a), y = v
=================  ==========================  ==========================

(s = sigma; u = 0 at a body without a port.) With them
dH/dt = [1/2 e^T P1 e]_a^b - dissipation = y^T u - dissipation, H including the
bodies' kinetic energies m v^2 / 2.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from .checks import _check_keys, _number, _suggest, _type_name

ENDS = ("left", "right")
#: Per model: per conjugate pair (effort name, flow name, body key). ``general`` builds
#: its own from the variable names (:func:`components`).
COMPONENTS = {
    "timoshenko": (("force", "velocity", "mass"), ("torque", "angular_velocity", "inertia")),
    "wave": (("force", "velocity", "mass"),),
    "euler_bernoulli": (("force", "velocity", "mass"),
                        ("torque", "angular_velocity", "inertia")),
}
#: Per model: condition -> per pair the co-energy that vanishes (``flow``: a velocity,
#: held; ``effort``: a force, free). ``fixed`` and ``clamped`` mean the same everywhere.
CONDITIONS = {
    "timoshenko": {"clamped": ("flow", "flow"), "fixed": ("flow", "flow"),
                   "free": ("effort", "effort"), "pinned": ("flow", "effort"),
                   "sliding": ("effort", "flow")},
    "wave": {"fixed": ("flow",), "clamped": ("flow",), "free": ("effort",)},
}
CONDITIONS["euler_bernoulli"] = CONDITIONS["timoshenko"]
END_KEYS = ("condition", "zero", "ports", "body")


@dataclass(frozen=True)
class Port:
    """One input of the plant and its collocated output.

    ``given``: ``effort`` (force-driven: input the effort, output the velocity),
    ``flow`` (velocity-driven: input the velocity, output the force) or ``body`` (the
    external effort on a rigid body at the end, output the body's velocity).
    """

    name: str
    output: str
    end: str
    pair: int
    given: str


@dataclass(frozen=True)
class Termination:
    """What holds one conjugate pair at one end: the co-energy the end gives
    (``effort`` or ``flow``), the index of the port that drives it (None: held at 0)
    and the inertia of a rigid body (then ``given`` is ``flow``: the body's velocity;
    the port, if any, is the external effort on the body)."""

    given: str
    port: int | None = None
    body: float | None = None


def components(model: str, variables=(), kinds=(), P1=None) -> tuple:
    """Per conjugate pair (effort name, flow name, body key), in the order of the pairs
    (:attr:`~phsdesign.plant.models.PortHamiltonianPDE.pairs`)."""
    if model in COMPONENTS:
        return COMPONENTS[model]
    out = []
    for i, k in enumerate(kinds):
        if k != "strain":
            continue
        row = [j for j in range(len(variables)) if P1 is not None and P1[i][j] != 0
               and kinds[j] == "momentum"]
        if len(row) != 1:
            raise ConfigError("plant.P1", "one off-diagonal entry per row pairing a strain "
                              "with a momentum", f"row {i} = {list(P1[i])}")
        out.append((variables[i], variables[row[0]], variables[row[0]]))
    return tuple(out)


def conditions(model: str, comps) -> dict:
    """Condition name -> per pair the co-energy that vanishes."""
    if model in CONDITIONS:
        return CONDITIONS[model]
    n = len(comps)
    return {"fixed": ("flow",) * n, "clamped": ("flow",) * n, "free": ("effort",) * n}


def _key(end: str) -> str:
    return f"plant.boundary.{end}"


def resolve_end(value, end: str, model: str, comps) -> object:
    """One end of ``plant.boundary`` -> its resolved (shortest) form."""
    key = _key(end)
    conds = conditions(model, comps)
    if isinstance(value, str):
        if value not in conds:
            raise ConfigError(key, f"a condition from {sorted(set(conds))}, a list of "
                              "ports or a mapping {condition:, ports:, body:}", repr(value),
                              hint=_suggest(value, list(conds)))
        return value
    listform = isinstance(value, list)
    if listform:
        value = {"ports": value}
    if not isinstance(value, dict):
        raise ConfigError(key, "a condition, a list of ports or a mapping {condition:, "
                          "ports:, body:}", f"{_type_name(value)} {value!r}")
    _check_keys(value, list(END_KEYS), key)
    out = {}
    if "condition" in value and "zero" in value:
        raise ConfigError(key, "either condition or zero", "both")
    if "condition" in value:
        c = value["condition"]
        if not isinstance(c, str) or c not in conds:
            raise ConfigError(f"{key}.condition", f"one of {sorted(set(conds))}", repr(c),
                              hint=_suggest(c, list(conds)) if isinstance(c, str) else None)
        out["condition"] = c
    if "zero" in value:
        z = value["zero"]
        if isinstance(z, str):
            z = [z]
        names = [n for c in comps for n in c[:2]]
        if not isinstance(z, list) or not all(isinstance(v, str) for v in z):
            raise ConfigError(f"{key}.zero", f"a list of co-energies from {names}", repr(z))
        for v in z:
            if v not in names:
                raise ConfigError(f"{key}.zero", f"co-energies from {names}", repr(v),
                                  hint=_suggest(v, names))
        for c in comps:
            if c[0] in z and c[1] in z:
                raise ConfigError(f"{key}.zero", f"one of {c[0]!r} and {c[1]!r} per pair "
                                  "(they are conjugate: one end condition each)", repr(z))
            given = [p for p in (value.get("ports") or []) if p in c[:2]]
            if given and (c[0] in z or c[1] in z):
                raise ConfigError(f"{key}.zero", f"no condition on {c[0]!r}/{c[1]!r}: the "
                                  f"port {given[0]!r} drives that pair", repr(z))
        out["zero"] = list(z)
    ports = value.get("ports", [])
    if isinstance(ports, str):
        ports = [ports]
    if not isinstance(ports, list):
        raise ConfigError(f"{key}.ports", "a list of ports", repr(ports))
    valid = [n for c in comps for n in c[:2]]
    seen = set()
    for p in ports:
        if not isinstance(p, str) or p not in valid:
            raise ConfigError(key if listform else f"{key}.ports", f"ports from {valid}",
                              repr(p), hint=_suggest(p, valid) if isinstance(p, str) else None)
        pair = next(i for i, c in enumerate(comps) if p in c[:2])
        if pair in seen:
            raise ConfigError(key if listform else f"{key}.ports", "one port per "
                              "component (a force or a velocity, not both)", repr(ports))
        seen.add(pair)
    if ports:
        out["ports"] = list(ports)
    if "body" in value:
        out["body"] = _resolve_body(value["body"], f"{key}.body", comps, ports)
    if listform and not ports:
        return "free"
    if list(out) == ["ports"]:
        return list(ports)
    if list(out) == ["condition"]:
        return out["condition"]
    if not out:
        raise ConfigError(key, "a condition, ports or a body", "an empty mapping")
    return out


def _resolve_body(body, key, comps, ports) -> dict:
    if not isinstance(body, dict) or not body:
        raise ConfigError(key, f"a mapping of inertias {{{', '.join(c[2] for c in comps)}}}",
                          repr(body))
    _check_keys(body, [c[2] for c in comps], key)
    out = {}
    for c in comps:
        if c[2] not in body:
            continue
        v = _number(body[c[2]], f"{key}.{c[2]}", positive=True)
        if not 1e-30 <= v <= 1e30:
            raise ConfigError(f"{key}.{c[2]}", "an inertia between 1e-30 and 1e30 (choose "
                              "units)", repr(v))
        if c[1] in ports:
            raise ConfigError(f"{key}.{c[2]}", f"a body driven by a force ({c[0]!r}): a "
                              f"velocity-driven port ({c[1]!r}) sets the velocity the body "
                              "would carry", repr(ports))
        out[c[2]] = float(v)
    return out


def resolve_boundary(bnd: dict, model: str, comps, defaults: dict) -> dict:
    """``plant.boundary`` -> {left: ..., right: ...} resolved; checks that the plant
    has at least one input."""
    if not isinstance(bnd, dict):
        raise ConfigError("plant.boundary", "a mapping {left: ..., right: ...}", repr(bnd))
    _check_keys(bnd, list(ENDS), "plant.boundary")
    bnd = {**defaults, **bnd}
    out = {end: resolve_end(bnd[end], end, model, comps) for end in ENDS}
    if not any(_ports_of(out[end]) or _body_of(out[end]) for end in ENDS):
        raise ConfigError("plant.boundary", "at least one port (an input for the "
                          "controller) at the left or the right end", repr(bnd))
    if not any(_ports_of(out[end]) for end in ENDS):
        raise ConfigError("plant.boundary", "at least one port (an input for the "
                          "controller) at the left or the right end", repr(bnd))
    return out


def _ports_of(end) -> list:
    if isinstance(end, list):
        return end
    if isinstance(end, dict):
        return end.get("ports", [])
    return []


def _body_of(end) -> dict:
    return end.get("body", {}) if isinstance(end, dict) else {}


def port_list(bnd: dict, comps) -> tuple:
    """The plant's ports in order (left end first, then right; in each the order the
    config lists them). Names carry the end (``left.force``) when both ends have ports."""
    both = all(_ports_of(bnd[end]) for end in ENDS)
    out = []
    for end in ENDS:
        body = _body_of(bnd[end])
        for p in _ports_of(bnd[end]):
            pair = next(i for i, c in enumerate(comps) if p in c[:2])
            c = comps[pair]
            given = "effort" if p == c[0] else "flow"
            if given == "effort" and c[2] in body:
                given = "body"
            outname = c[1] if given in ("effort", "body") else c[0]
            pre = f"{end}." if both else ""
            out.append(Port(f"{pre}{p}", f"{pre}{outname}", end, pair, given))
    return tuple(out)


def port_names(bnd: dict, comps) -> list:
    """The input names of the plant (:func:`port_list`)."""
    return [p.name for p in port_list(bnd, comps)]


def terminations(bnd: dict, model: str, comps) -> dict:
    """{end: tuple of :class:`Termination` per pair}: what the discretizations use."""
    conds = conditions(model, comps)
    ports = port_list(bnd, comps)
    out = {}
    for end in ENDS:
        spec = bnd[end]
        if isinstance(spec, str):
            spec = {"condition": spec}
        elif isinstance(spec, list):
            spec = {"ports": spec}
        if "condition" in spec:
            zero = conds[spec["condition"]]
        else:
            names = spec.get("zero", [])
            zero = tuple("flow" if c[1] in names else "effort" for c in comps)
        body = spec.get("body", {})
        terms = []
        for k, c in enumerate(comps):
            pidx = next((i for i, p in enumerate(ports) if p.end == end and p.pair == k),
                        None)
            if c[2] in body:
                terms.append(Termination("flow", pidx, body[c[2]]))
            elif pidx is not None:
                terms.append(Termination(ports[pidx].given, pidx))
            else:
                terms.append(Termination(zero[k]))
        out[end] = tuple(terms)
    return out


def is_paper_boundary(terms: dict) -> bool:
    """The boundary of the paper's scheme: every pair held (flow 0) at the left end, and
    at the right free or force-driven, no bodies (what the staggered grid represents)."""
    return (all(t.given == "flow" and t.port is None and t.body is None
                for t in terms["left"])
            and all(t.given == "effort" and t.body is None for t in terms["right"]))
