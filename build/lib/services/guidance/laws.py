"""Guidance laws behind one interface, picked by name from `LAWS` (docs/METHOD.md §2).

A law maps the LOS angle λ, its rate λ̇ and the robot heading θ to a desired heading θ* and
an unsaturated turn rate w. Each law has `reset()`, `compute()` on Python floats (the scalar
hot path) and `compute_array()` on numpy rows with per-row parameters (the batch path); both
evaluate the same expressions in the same order so that they agree to rounding.
"""

from __future__ import annotations

import math
from typing import ClassVar, Protocol

import numpy as np

from services.guidance.errors import InvalidDeviationError, UnknownLawError
from services.guidance.geometry import FloatArray, wrap_angle


def heading_tracking(
    theta_star: float, heading: float, feedforward: float, heading_gain: float
) -> float:
    """w = λ̇ + k_θ · wrap(θ* − θ): the paper's w = λ̇ (eqs. 16, 29) plus heading feedback."""
    return feedforward + heading_gain * wrap_angle(theta_star - heading)


def saturate(w: float, max_turn_rate: float) -> float:
    """Clamp a turn rate to |w| ≤ w_max."""
    return max(-max_turn_rate, min(max_turn_rate, w))


def check_deviation(alpha: float) -> float:
    """Return α₀ if −π/2 < α₀ < π/2, else raise `InvalidDeviationError` (docs/METHOD.md §2)."""
    if not (math.isfinite(alpha) and abs(alpha) < 0.5 * math.pi):
        raise InvalidDeviationError(alpha)
    return alpha


class GuidanceLaw(Protocol):
    """What the pursuers need from a law."""

    name: ClassVar[str]

    def reset(self) -> None:
        """Forget any internal state (the built-in laws are stateless)."""

    def compute(
        self, los: float, los_rate: float, heading: float, heading_gain: float
    ) -> tuple[float, float]:
        """(θ*, unsaturated w) for one robot."""
        ...


class DeviatedPursuit:
    """DPGL: θ* = λ + α₀ (docs/METHOD.md §2), w = λ̇ + k_θ wrap(θ* − θ) (eq. 29 plus feedback)."""

    name: ClassVar[str] = "dpgl"

    def __init__(self, alpha: float = 0.0, pn_gain: float = 3.0) -> None:
        self.alpha = check_deviation(alpha)

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def compute(
        self, los: float, los_rate: float, heading: float, heading_gain: float
    ) -> tuple[float, float]:
        theta_star = wrap_angle(los + self.alpha)
        return theta_star, los_rate + heading_gain * wrap_angle(theta_star - heading)

    @staticmethod
    def compute_array(
        los: FloatArray,
        los_rate: FloatArray,
        heading: FloatArray,
        heading_gain: float,
        alpha: FloatArray,
        pn_gain: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        theta_star = wrap_angle(los + alpha)
        return theta_star, los_rate + heading_gain * wrap_angle(theta_star - heading)


class VelocityPursuit(DeviatedPursuit):
    """VPGL: θ* = λ (docs/METHOD.md §2), w = λ̇ + k_θ wrap(θ* − θ) (eq. 16 plus feedback); α is
    ignored."""

    name: ClassVar[str] = "vpgl"

    def __init__(self, alpha: float = 0.0, pn_gain: float = 3.0) -> None:
        self.alpha = 0.0

    @staticmethod
    def compute_array(
        los: FloatArray,
        los_rate: FloatArray,
        heading: FloatArray,
        heading_gain: float,
        alpha: FloatArray,
        pn_gain: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        # DPGL's expression with α₀ = 0, so it rounds exactly like `compute`.
        zero = np.zeros_like(los)
        return DeviatedPursuit.compute_array(los, los_rate, heading, heading_gain, zero, pn_gain)


class ProportionalNavigation:
    """PN: w = N λ̇ (beyond the paper). It has no desired heading, so θ* is the current heading:
    that is the direction the obstacle check tests."""

    name: ClassVar[str] = "pn"

    def __init__(self, alpha: float = 0.0, pn_gain: float = 3.0) -> None:
        self.pn_gain = pn_gain

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def compute(
        self, los: float, los_rate: float, heading: float, heading_gain: float
    ) -> tuple[float, float]:
        return heading, self.pn_gain * los_rate

    @staticmethod
    def compute_array(
        los: FloatArray,
        los_rate: FloatArray,
        heading: FloatArray,
        heading_gain: float,
        alpha: FloatArray,
        pn_gain: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        return np.array(heading, dtype=np.float64), pn_gain * los_rate


LawClass = type[VelocityPursuit] | type[DeviatedPursuit] | type[ProportionalNavigation]

#: The registry: law name -> class.
LAWS: dict[str, LawClass] = {
    VelocityPursuit.name: VelocityPursuit,
    DeviatedPursuit.name: DeviatedPursuit,
    ProportionalNavigation.name: ProportionalNavigation,
}


def law_class(name: str) -> LawClass:
    """The registered class of law `name`, or `UnknownLawError` naming the valid ones."""
    try:
        return LAWS[name]
    except KeyError:
        raise UnknownLawError(name, LAWS) from None


def make_law(
    name: str, alpha: float = 0.0, pn_gain: float = 3.0
) -> VelocityPursuit | DeviatedPursuit | ProportionalNavigation:
    """A law instance by name; DPGL checks |α₀| < π/2."""
    return law_class(name)(alpha=alpha, pn_gain=pn_gain)
