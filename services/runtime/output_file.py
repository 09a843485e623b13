"""Output files checked before the work that fills them: a run that ends with writing its
summary or its figure learns at the start, not after minutes of work, that the file cannot be
written."""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pursuit_msgs.errors import cannot_write


@contextmanager
def writing(path: Path) -> Iterator[None]:
    """An OSError inside (making `path`'s folders, writing it) as `ConfigError`
    `{path}: cannot write: {reason}`, the reason in the OS's words."""
    try:
        yield
    except FileExistsError:  # a file where a folder should be: what open() would say of it
        raise cannot_write(path, os.strerror(errno.ENOTDIR)) from None
    except OSError as exc:
        raise cannot_write(path, exc.strerror or str(exc)) from None


def check_writable(*paths: Path | None) -> None:
    """Create the folder of each of `paths` (None: no such output) and check that it can be
    opened for writing; an existing file is left as it was, and one this check creates is
    removed again (a run stopped before its end leaves no empty output behind). Raises
    `ConfigError` `{path}: cannot write: {reason}` for the first that cannot."""
    for path in paths:
        if path is None:
            continue
        existed = path.exists()
        with writing(path):
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "ab"):  # appending neither truncates nor changes an existing file
                pass
        if not existed:
            path.unlink(missing_ok=True)
