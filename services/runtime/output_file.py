"""Output files checked before the work that fills them: a run that ends with writing its
summary or its figure learns at the start, not after minutes of work, that the file cannot be
written."""

from __future__ import annotations

import errno
import os
from pathlib import Path

from pursuit_msgs.errors import cannot_write


def check_writable(path: Path) -> None:
    """Create the folder of `path` and check that `path` can be opened for writing; an existing
    file is left as it was, and one this check creates is removed again (a run stopped before
    its end leaves no empty output behind). Raises `ConfigError` `{path}: cannot write: {reason}`.
    """
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:  # a file where the folder should be: what open() would say of it
        raise cannot_write(path, os.strerror(errno.ENOTDIR)) from None
    except OSError as exc:
        raise cannot_write(path, exc.strerror or str(exc)) from None
    try:
        with open(path, "ab"):  # appending neither truncates nor changes an existing file
            pass
    except OSError as exc:
        raise cannot_write(path, exc.strerror or str(exc)) from None
    if not existed:
        path.unlink(missing_ok=True)
