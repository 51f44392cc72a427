"""phsdesign: observer-based boundary control of distributed port-Hamiltonian systems.

The pipeline of Toledo, Wu, Ramirez & Le Gorrec, "Observer-based boundary control of
distributed port-Hamiltonian systems": discretize -> LQR -> SPR Riccati -> controller
-> verify -> simulate. Every CLI command is a function here::

    import phsdesign
    cfg = phsdesign.load_config("configs/beam.yaml")
    d = phsdesign.design(cfg)
    d.controller_ss()
"""

__version__ = "0.1.0"

from .errors import AssumptionError, ConfigError, SolverError

__all__ = [
    "AssumptionError",
    "ConfigError",
    "Design",
    "SolverError",
    "__version__",
    "build_plant",
    "design",
    "exact",
    "load_config",
    "simulate",
    "verify",
]


_LAZY = {"build_plant": ".spec.config", "load_config": ".spec.config",
         "Design": ".synthesis.pipeline", "design": ".synthesis.pipeline"}


def __getattr__(name):
    """Imported on first use: ``phsdesign.design``, ``load_config``, ``build_plant``,
    ``Design``, and the analysis modules ``phsdesign.verify``, ``phsdesign.simulate``,
    ``phsdesign.exact``. ``import phsdesign`` itself stays light, so that the command
    line starts fast and a Ctrl-C during its imports is an ordinary interrupt."""
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    if name in ("verify", "simulate", "exact"):
        return importlib.import_module(f".analysis.{name}", __name__)
    raise AttributeError(f"module 'phsdesign' has no attribute {name!r}")


def main():
    """Entry point of the ``phsdesign`` script: the CLI, with a Ctrl-C during the
    imports turned into exit status 130 and one line, like one during the work."""
    import sys

    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
    try:
        cli_main()
    except KeyboardInterrupt:  # between typer's parsing and the command's own handler
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
