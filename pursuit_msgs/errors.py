"""The project's one exception base; every layer raises a subclass with its own message.

This module imports nothing beyond the standard library, so the pure guidance core can use it.
"""


class PursuitError(Exception):
    """Base of every error the project raises on purpose."""


class DecodeError(PursuitError):
    """A payload that is not a valid message of the expected type."""

    def __init__(self, what: str, reason: str) -> None:
        super().__init__(f"invalid {what}: {reason}")
        self.what = what
        self.reason = reason


class KeyError_(PursuitError):
    """A key expression or robot id that does not follow docs/INTERFACES.md §1."""


class ConfigError(PursuitError):
    """A scenario, config file or command-line value that cannot be used."""


NO_SUCH_FILE = "no such file"
"""The one wording for a file that is not there: `{path}: no such file`."""


def no_such_file(path: object) -> ConfigError:
    """The error for an input file that is not there (raise it)."""
    return ConfigError(f"{path}: {NO_SUCH_FILE}")
