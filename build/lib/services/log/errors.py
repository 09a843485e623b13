"""The errors of the log room: a log that cannot be written or read as asked."""

from __future__ import annotations

from pursuit_msgs.errors import PursuitError


class LogError(PursuitError):
    """A log that cannot be written or read as asked."""


class NotALog(LogError):
    """A file that does not start with the MCAP magic."""

    def __init__(self, name: str, magic: bytes) -> None:
        super().__init__(f"{name}: not an MCAP file (starts with {magic!r})")
