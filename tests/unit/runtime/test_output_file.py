"""Output files checked before a run: the folder is made, nothing is left behind or changed,
and a path that cannot be written is one line naming it and the OS's reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from pursuit_msgs.errors import ConfigError
from services.runtime.output_file import check_writable


def test_a_writable_path_gets_its_folder_and_no_file(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "s.json"
    check_writable(out)
    assert out.parent.is_dir() and not out.exists()


def test_an_existing_file_is_left_as_it_was(tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    out.write_text("kept")
    check_writable(out)
    assert out.read_text() == "kept"


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("afile/x.png", "Not a directory"),  # a file where the folder should be
        ("afile/sub/x.png", "Not a directory"),
        ("adir", "Is a directory"),
    ],
)
def test_a_path_that_cannot_be_written_is_refused(tmp_path: Path, name: str, reason: str) -> None:
    (tmp_path / "afile").touch()
    (tmp_path / "adir").mkdir()
    out = tmp_path / name
    with pytest.raises(ConfigError) as refused:
        check_writable(out)
    assert str(refused.value) == f"{out}: cannot write: {reason}"
