"""Errors of the guidance core; each builds its own message (base: `PursuitError`)."""

from __future__ import annotations

import math
from collections.abc import Iterable

from pursuit_msgs.errors import PursuitError


class GuidanceError(PursuitError):
    """Base of the errors the guidance core raises."""


class InvalidDeviationError(GuidanceError):
    """A DPGL deviation α₀ outside (−π/2, π/2) (docs/METHOD.md §2)."""

    def __init__(self, alpha: float) -> None:
        super().__init__(
            f"DPGL deviation alpha={alpha!r} rad is outside (-pi/2, pi/2) "
            f"(|alpha| must be < {math.pi / 2:.6f}): beyond it the law is a deviated escape"
        )
        self.alpha = alpha


class UnknownLawError(GuidanceError):
    """A guidance-law name that is not in the registry."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        names = ", ".join(sorted(valid))
        super().__init__(f"unknown guidance law {name!r}; valid laws: {names}")
        self.name = name


class InvalidParameterError(GuidanceError):
    """A robot spec or guidance parameter that cannot be used."""

    def __init__(self, field: str, value: object, requirement: str) -> None:
        super().__init__(f"{field}={value!r}: must be {requirement}")
        self.field = field
        self.value = value


class InvalidPerceptionError(GuidanceError):
    """A perception (pose, goal, circles) that guidance cannot act on."""

    def __init__(self, what: str, reason: str) -> None:
        super().__init__(f"invalid perception {what}: {reason}")
        self.what = what
        self.reason = reason
