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

from .config import build_plant, load_config
from .errors import AssumptionError, ConfigError, SolverError
from .pipeline import Design, design

__all__ = [
    "AssumptionError",
    "ConfigError",
    "Design",
    "SolverError",
    "__version__",
    "build_plant",
    "design",
    "load_config",
]
