"""Coefficients of the PDE as functions of zeta: a number, a safe expression of ``z``
(:mod:`phsdesign.spec.expr`), or a piecewise mapping of those
(:mod:`phsdesign.spec.piecewise`). The one compiler of coefficients, for the config
(:mod:`phsdesign.spec.config`) and the general class (:mod:`phsdesign.spec.general`).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .checks import _type_name
from .expr import ExpressionError, compile_expression
from .piecewise import is_piecewise, piecewise_function


def parameter_function(value, key):
    """A parameter as a function of zeta: a number, a safe expression of ``z``, or a
    piecewise mapping of those (:mod:`phsdesign.spec.piecewise`; its callable carries
    its ``breaks``)."""
    if is_piecewise(value):
        return piecewise_function(value, key, parameter_function)
    if isinstance(value, bool):
        raise ConfigError(key, "a number or an expression of z", f"bool {value!r}")
    if isinstance(value, (int, float)):
        try:
            v = float(value)
        except OverflowError:
            raise ConfigError(key, "a number in the float range",
                              f"an integer of {len(str(value))} digits") from None
        return lambda z: np.full(np.shape(z), v)
    if isinstance(value, str):
        try:
            return compile_expression(value)
        except ExpressionError as exc:
            raise ConfigError(key, "a number or an expression of z", str(exc)) from None
    raise ConfigError(key, "a number, an expression of z or {piecewise: {breaks:, "
                      "values:}}", f"{_type_name(value)} {value!r}")
