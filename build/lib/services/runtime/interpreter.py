"""Interpreter settings for the long-running zenoh processes' loops.

A tick allocates many short-lived objects (messages, arrays) that reference counting frees;
the cyclic collector still walks every tracked object now and then, and in a process holding
the imported modules, a zenoh session and a scenario, a full collection takes 15-20 ms: a
stall in a loop whose whole budget is a few milliseconds. So once a process has started,
everything alive is frozen out of the collector's reach (`gc.freeze`) and collections run less
often; the collector stays on for any cycles the loop itself makes.
"""

from __future__ import annotations

import gc

GEN0_THRESHOLD = 20_000
"""allocations between young-generation collections (Python's default is 700)"""


def settle() -> None:
    """Call once, after start-up and before the loop."""
    gc.collect()
    gc.freeze()
    _, gen1, gen2 = gc.get_threshold()
    gc.set_threshold(GEN0_THRESHOLD, gen1, gen2)
