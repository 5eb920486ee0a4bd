"""Errors shared by all layers."""

from __future__ import annotations

__all__ = ["ParameterError", "as_float"]


class ParameterError(ValueError):
    """An invalid parameter value: ``key`` names the parameter, ``message`` what is wrong
    and what is allowed.  Higher layers add where the value came from (file and line)."""

    def __init__(self, message: str, key: str | None = None):
        self.message, self.key = message, key
        super().__init__(f"{key}: {message}" if key else message)


def as_float(key: str, value) -> float:
    """``value`` as a float, else a ParameterError naming ``key``."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"expected a number, got {value!r}", key) from None
