"""Loaded by each worker of the one-machine Dask cluster (`--local-cluster`) as a Dask preload.

Those workers are children of the sweep, in its process group, so a Ctrl-C in the terminal
reaches them too; they ignore it and the sweep stops them itself (closing the cluster), as the
local pool's processes do. Without this each worker prints a KeyboardInterrupt traceback.
"""

from __future__ import annotations

import signal
from typing import Any


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, called in the worker process's main thread at start-up."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
