"""The viewer's flags, shared by `pursuit view`, `up --view` and `replay --view`, and the
recorder writing the scene by default."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

import services.view
from pursuit_msgs.errors import PursuitError
from services.transport import recorder
from services.view import command
from services.view.options import address_from_args, view_argv


def parse(configure: object, *argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    configure(parser)  # type: ignore[operator]
    return parser.parse_args(list(argv))


def test_view_binds_loopback_on_the_documented_ports_by_default() -> None:
    args = parse(command.configure)
    address = address_from_args(args, resolve_zero=False)
    assert (address.host, address.http_port, address.foxglove_port) == ("127.0.0.1", 8080, 8765)
    assert address.page_url == "http://127.0.0.1:8080/"


def test_a_launcher_resolves_port_zero_to_a_free_port() -> None:
    args = parse(command.configure, "--http-port", "0", "--foxglove-port", "0")
    address = address_from_args(args, resolve_zero=True)
    assert address.http_port > 0 and address.foxglove_port > 0
    argv = view_argv(address, world="w1", connect="tcp/127.0.0.1:5000")
    flags = dict(zip(argv[4::2], argv[5::2], strict=False))  # after `python -m services.cli view`
    assert flags["--http-port"] == str(address.http_port)
    assert flags["--foxglove-port"] == str(address.foxglove_port)
    assert flags["--connect"] == "tcp/127.0.0.1:5000" and flags["--world"] == "w1"


@pytest.mark.parametrize(
    "argv", [["--http-port", "70000"], ["--fps", "0"], ["--world", "a/b"], ["--max-viewers", "0"]]
)
def test_bad_flags_are_one_clear_error(argv: list[str]) -> None:
    with pytest.raises(PursuitError):
        command._options(parse(command.configure, *argv))


def test_the_recorder_writes_the_scene_unless_told_not_to() -> None:
    assert parse(recorder.configure, "--out", "x.mcap").scene is True
    assert parse(recorder.configure, "--out", "x.mcap", "--no-scene").scene is False


def test_the_viewer_never_publishes_on_zenoh() -> None:
    """Read-only by construction: nothing in services/view declares a publisher or a
    queryable, or puts, deletes or answers on a session."""
    calls = re.compile(r"declare_publisher|declare_queryable|\.put\(|\.delete\(|\.reply\(")
    for path in Path(services.view.__file__).parent.rglob("*.py"):
        assert not calls.search(path.read_text()), path
