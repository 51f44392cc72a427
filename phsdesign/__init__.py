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

from .config import build_plant, load_config  # noqa: E402
from .errors import AssumptionError, ConfigError, SolverError  # noqa: E402
from .pipeline import Design, design  # noqa: E402

__all__ = ["__version__", "load_config", "build_plant", "design", "Design",
           "ConfigError", "AssumptionError", "SolverError"]
