"""Which guidance engine steers a group of robots: one scalar `Pursuer` each, or one
`BatchPursuer` for all. The headless simulator and the agent host choose by this one rule."""

from __future__ import annotations

BATCH_FROM = 64
"""With the choice 'auto', this many robots or more go through `BatchPursuer`: below it
numpy's per-call cost outweighs its gain on a few rows, and the scalar `Pursuer` is what a
networked agent runs (a lockstep run then reproduces the headless one exactly)."""

CHOICES: tuple[str, ...] = ("auto", "scalar", "batch")


def uses_batch(choice: str, robots: int) -> bool:
    """Whether `robots` robots with the engine `choice` ('auto' | 'scalar' | 'batch') go
    through `BatchPursuer`."""
    return choice == "batch" or (choice == "auto" and robots >= BATCH_FROM)
