"""`with` for the project's own resources: a class with `close()` gets `__enter__`/`__exit__`
from `ClosedOnExit`, so every path out of the block, an exception or a signal included, closes
it (docs/ARCHITECTURE.md: every session, writer and child is closed on every path)."""

from __future__ import annotations

from types import TracebackType
from typing import Self


class ClosedOnExit:
    """Mixin: `with X(...) as x:` calls `x.close()` at the end of the block."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
