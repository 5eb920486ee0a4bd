"""Scenario values: the error that names file, line and key, and the checks of numbers and
vectors that every table uses."""

from __future__ import annotations

import math
from numbers import Real

from ..errors import ParameterError

__all__ = ["ScenarioError", "number", "vector"]


class ScenarioError(ParameterError):
    """An invalid scenario value: names the file, line and key path where known."""

    def __init__(self, message: str, key: str | None = None, file=None, line: int | None = None):
        self.message, self.key, self.file, self.line = message, key, file, line
        ValueError.__init__(self, str(self))

    def __str__(self) -> str:
        where = ""
        if self.file is not None:
            where = f"{self.file}:{self.line}: " if self.line else f"{self.file}: "
        key = f"{self.key}: " if self.key else ""
        return f"{where}{key}{self.message}"

    def within(self, prefix: str) -> ScenarioError:
        """The same error with ``prefix`` put before its key path."""
        if not self.key:
            key = prefix
        else:
            key = prefix + ("" if self.key.startswith("[") else ".") + self.key
        return ScenarioError(self.message, key, self.file, self.line)


def number(key: str, value, unit: str = "", *, positive: bool = False) -> float:
    """``value`` as a finite float, else a ScenarioError naming ``key``."""
    what = "a positive number" if positive else "a finite number"
    suffix = f" ({unit})" if unit else ""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ScenarioError(f"expected {what}{suffix}, got {type(value).__name__} {value!r}", key)
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"expected {what}{suffix}, got {value!r}", key)
    if positive and value <= 0:
        raise ScenarioError(f"must be > 0{suffix}, got {value!r}", key)
    return value


def vector(key: str, value, length: int, names: str) -> tuple[float, ...]:
    """``value`` as a tuple of ``length`` finite floats, else a ScenarioError."""
    if isinstance(value, str) or not hasattr(value, "__len__") or len(value) != length:
        got = f"{len(value)} values" if hasattr(value, "__len__") and not isinstance(
            value, str) else f"{type(value).__name__} {value!r}"
        raise ScenarioError(f"expected [{names}] ({length} numbers), got {got}", key)
    try:
        return tuple(number(f"{key}[{i}]", v) for i, v in enumerate(value))
    except ScenarioError as err:
        raise ScenarioError(f"{err.message}; expected [{names}], {length} finite numbers",
                            err.key) from None
