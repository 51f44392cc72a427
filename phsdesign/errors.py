"""Domain errors. The CLI turns each into one line and an exit status.

``ConfigError`` (bad input, exit 2) subclasses ValueError; ``AssumptionError`` (a
mathematical assumption of the paper fails, exit 3) and ``SolverError`` (a solver gives
no acceptable answer, exit 3) subclass RuntimeError.
"""

from __future__ import annotations

#: Longest part of an error line: a found value is shortened to this many characters,
#: so that an error stays one readable line whatever the input (issue 14: a 3 MB line).
MAX_PART = 300


def shorten(text, limit: int = MAX_PART) -> str:
    """``text`` cut to ``limit`` characters, marking the cut."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit - 40]}... ({len(text)} characters)"


class ConfigError(ValueError):
    """Bad input: names the key (or file), what was expected and what was found."""

    exit_code = 2

    def __init__(self, key: str, expected: str | None = None, found: str | None = None,
                 hint: str | None = None):
        key = shorten(key, 200)
        found = None if found is None else shorten(found)
        self.key, self.expected, self.found, self.hint = key, expected, found, hint
        if expected is None:
            msg = key
        else:
            msg = f"{key}: expected {expected}, found {found}"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)


class AssumptionError(RuntimeError):
    """A mathematical assumption of the paper does not hold (Assump:A_BK, Assump:Rc...)."""

    exit_code = 3


class SolverError(RuntimeError):
    """A numerical solver returned no acceptable answer (residual, definiteness)."""

    exit_code = 3
