"""Pure guidance core (standard library and numpy only): the paper's guidance laws, the polar
diagram and obstacle avoidance, a scalar `Pursuer` and a numpy `BatchPursuer`.

Modules: `geometry` (angles, LOS, eq. 11), `laws` (VPGL, DPGL, PN and the registry),
`polar_diagram` (beams, H1, H2, H as exact unions of arcs), `avoidance` (mode decision,
eq. 45, point A), `pursuer` (one robot), `batch` (N robots), `types`, `errors`.

Choices where docs/METHOD.md leaves room:
- λ̇ is wrap(λ_k − λ_{k−1}) / (stamp_k − stamp_{k−1}); on a robot's first step, or when the
  stamp does not advance, eq. 11 with the observed goal velocity and the robot's nominal
  speed and current heading, or 0 when the goal velocity is not observed.
- Heading control w = λ̇ + k_θ wrap(θ* − θ), |w| ≤ w_max, k_θ = 5/s (see `GuidanceParams`).
- PN has no desired heading: its θ* is the current heading, which is what the obstacle
  test checks. VPGL ignores `alpha`; DPGL rejects |α₀| ≥ π/2.
- Obstacles and other robots are enlarged by d_R + `safety_margin`. Only circles whose
  enlarged surface is nearer than the look-ahead L = min(r, sensing range) enter the
  diagram (an obstacle beyond the goal cannot be in the way).
- Pursuit mode while no such beam contains θ*; the polar diagram is built only when some
  circle is within the look-ahead, or a detour is committed.
- The detour side (eq. 45) is kept until θ* is free again. Point A lies `detour_margin` rad
  past the sector edge (at most half the free gap beyond it), at the edge obstacle's
  tangent distance; the robot tracks its direction with the feed-forward rate of the
  tangent direction (eq. 11 for a fixed circle) plus the heading feedback.
- When that direction falls in the escape half: the free direction of H closest to λ on the
  committed side if there is one; else the free direction of H closest to λ, unless turning
  to it would sweep the heading across the blocked sector (through the obstacle being
  rounded), in which case the robot keeps to the edge until λ leaves the sector.
- A large turn goes the longer way round when the shorter one would sweep the heading
  across a nearer obstacle (within twice the distance run during a half turn at w_max).
- Inside an enlarged circle: steer straight away from the centre of the deepest one. When H1
  covers every direction: back away from the nearest obstacle.
- `Decision.blocked` holds the sectors of H, escape half included, as ccw (start, end) pairs.
- The method is reactive: very narrow passages between enlarged circles, or a goal inside an
  enlarged circle, are outside what it promises.
"""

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
