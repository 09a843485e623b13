"""Which guidance engine steers the robots of a run: one scalar `Pursuer` each, or
`BatchPursuer` rows. The headless simulator, the agent hosts and the single agents choose by
this one rule, from the run's robot count, so that a networked lockstep run computes the same
floats as the headless one however its robots are split into processes: the two engines give
the same commands only to rounding (tested close, not bit-identical), while `BatchPursuer`
gives the same floats for a row whichever rows share its call (tested)."""

from __future__ import annotations

BATCH_FROM = 64
"""With the choice 'auto', runs of this many robots or more go through `BatchPursuer`: below
it numpy's per-call cost outweighs its gain on a few rows."""

CHOICES: tuple[str, ...] = ("auto", "scalar", "batch")


def uses_batch(choice: str, robots: int) -> bool:
    """Whether the robots of a run of `robots` robots (all of the world's, not the share of
    one process) with the engine `choice` ('auto' | 'scalar' | 'batch') go through
    `BatchPursuer`."""
    return choice == "batch" or (choice == "auto" and robots >= BATCH_FROM)
