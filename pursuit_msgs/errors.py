"""The project's one exception base; every layer raises a subclass with its own message.

This module imports nothing beyond the standard library, so the pure guidance core can use it.
"""


class PursuitError(Exception):
    """Base of every error the project raises on purpose."""


class DecodeError(PursuitError):
    """A payload that is not a valid message of the expected type.

    `category` names the rejection reason a receiver counts it under: `invalid` here, a
    narrower one in each subclass. Receivers branch on it, never on the message text."""

    category: str = "invalid"

    def __init__(self, what: str, reason: str) -> None:
        super().__init__(f"invalid {what}: {reason}")
        self.what = what
        self.reason = reason


class NonFiniteError(DecodeError):
    """A payload that would be valid but carries NaN or an infinity (1e999 included)."""

    category = "non_finite"


class OversizedError(DecodeError):
    """A payload larger than its message type's byte limit (pursuit_msgs/codec.py)."""

    category = "oversized"

    def __init__(self, what: str, size: int, limit: int) -> None:
        super().__init__(what, f"payload of {size} bytes is over the limit of {limit}")
        self.size = size
        self.limit = limit


class KeyError_(PursuitError):
    """A key expression or robot id that does not follow docs/INTERFACES.md §1."""


class ConfigError(PursuitError):
    """A scenario, config file or command-line value that cannot be used."""


NO_SUCH_FILE = "no such file"
"""The one wording for a file that is not there: `{path}: no such file`."""


def no_such_file(path: object) -> ConfigError:
    """The error for an input file that is not there (raise it)."""
    return ConfigError(f"{path}: {NO_SUCH_FILE}")


def cannot_write(path: object, reason: str) -> ConfigError:
    """The error for an output file that cannot be written: `{path}: cannot write: {reason}`,
    the reason an OS error's own words (`Not a directory`)."""
    return ConfigError(f"{path}: cannot write: {reason}")
