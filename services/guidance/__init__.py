"""Pure guidance core (standard library and numpy only): the paper's guidance laws, the polar
diagram and obstacle avoidance, a scalar `Pursuer` and a numpy `BatchPursuer`."""

from services.guidance.batch import BatchDecision, BatchPursuer
from services.guidance.errors import (
    GuidanceError,
    InvalidDeviationError,
    InvalidParameterError,
    InvalidPerceptionError,
    UnknownLawError,
)
from services.guidance.geometry import los_angle, range_and_los, relative_rates, wrap_angle
from services.guidance.laws import LAWS, make_law
from services.guidance.polar_diagram import PolarDiagram
from services.guidance.pursuer import Pursuer, empty_circles
from services.guidance.types import (
    MODES,
    Decision,
    GuidanceParams,
    Perception,
    RobotSpec,
)

__all__ = [
    "LAWS",
    "MODES",
    "BatchDecision",
    "BatchPursuer",
    "Decision",
    "GuidanceError",
    "GuidanceParams",
    "InvalidDeviationError",
    "InvalidParameterError",
    "InvalidPerceptionError",
    "Perception",
    "PolarDiagram",
    "Pursuer",
    "RobotSpec",
    "UnknownLawError",
    "empty_circles",
    "los_angle",
    "make_law",
    "range_and_los",
    "relative_rates",
    "wrap_angle",
]
