"""`pursuit`: one entry point; each subcommand lives in its own module.

A subcommand module exposes `configure(parser)` (adds its arguments) and `run(args) -> int`
(the exit status). Modules are imported only when their subcommand runs, so `pursuit sim`
never loads zenoh and `pursuit --help` is quick.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import os
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from types import ModuleType
from typing import NoReturn

from pursuit_msgs.errors import PursuitError

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("services.sim.command", "run a scenario headless in one process"),
    "world": ("services.world.command", "world server: physics, observations, events"),
    "agent": ("services.agent.command", "one pursuer agent process"),
    "agents": ("services.agent.host", "agent host: many pursuers in one process"),
    "router": ("services.launch.router", "standalone zenoh router"),
    "up": ("services.launch.up", "start world, agents and recorder as processes"),
    "record": ("services.transport.recorder", "record pursuit/** to MCAP"),
    "replay": ("services.transport.replay", "re-publish an MCAP log on zenoh"),
    "log": ("services.log.command", "inspect, recover and verify MCAP logs"),
    "view": ("services.view.command", "watch a world live: a Foxglove server and a web page"),
    "plot": ("services.plot.command", "draw trajectories, ranges and polar diagrams from a log"),
    "sweep": ("services.sweep.command", "many headless runs on local cores or a Dask cluster"),
    "bench": ("services.bench.command", "benchmarks that print their figures"),
    "secure": (
        "services.launch.secure",
        "write logins, access control and TLS files for a deployment",
    ),
}

EXIT_USAGE = 2
EXIT_PIPE = 128 + 13
"""128 + SIGPIPE, as a shell reports a process that wrote into a closed pipe"""


class OneLineParser(argparse.ArgumentParser):
    """An argument error is one line on stderr (docs/INTERFACES.md §4), not the usage block,
    with the closest option for a mistyped one (`--robt`: did you mean --robot?)."""

    _given: Sequence[str] = ()

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        self._given = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> NoReturn:
        if message.startswith("the following arguments are required"):
            message += suggestion(self, self._given, named=True)
        self.exit(EXIT_USAGE, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser(
    argv: Sequence[str],
) -> tuple[argparse.ArgumentParser, ModuleType | None, argparse.ArgumentParser | None]:
    """The parser, the module of the command `argv` names and that command's parser (None,
    None without a command)."""
    parser = OneLineParser(
        prog="pursuit",
        description="Networked multi-robot pursuit of a moving goal over Eclipse Zenoh.",
    )
    parser.add_argument("--version", action="version", version=f"pursuit {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = next((a for a in argv if not a.startswith("-")), None)
    if wanted is not None and wanted not in COMMANDS:
        close = difflib.get_close_matches(wanted, list(COMMANDS), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]}?" if close else f"; the commands: {', '.join(COMMANDS)}"
        parser.error(f"no command {wanted}{hint}")
    module = command = None
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:
            module = importlib.import_module(module_name)
            module.configure(p)
            command = p
    return parser, module, command


def unrecognized(parser: argparse.ArgumentParser, extra: Sequence[str]) -> NoReturn:
    """An error for arguments `parser` (a command's own, so its message names the command)
    does not take, with the closest option it has for a mistyped one."""
    parser.error(f"unrecognized arguments: {' '.join(extra)}{suggestion(parser, extra)}")


def suggestion(
    parser: argparse.ArgumentParser, given: Sequence[str], *, named: bool = False
) -> str:
    """`; did you mean --robot?` (`named`: `; --robt: did you mean --robot?`) for the first
    of the `given` arguments that looks like an option `parser` does not have and is close to
    one it has; empty if none is."""
    options = [o for action in parser._actions for o in action.option_strings]
    for arg in given:
        if arg == "--":
            break
        name = arg.partition("=")[0]
        # argparse takes an option's unambiguous start (`--rob` for --robot) as the option
        taken = any(o.startswith(name) for o in options if o.startswith("--"))
        if arg.startswith("-") and name not in options and not taken:
            close = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
            if close:
                return f"; {name + ': ' if named else ''}did you mean {close[0]}?"
    return ""


def package_version() -> str:
    try:
        return version("pursuit")
    except PackageNotFoundError:
        return "(not installed)"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser, module, command = build_parser(argv)
        args, extra = parser.parse_known_args(argv)
        if extra:
            unrecognized(command or parser, extra)
        if module is None:
            parser.print_help()
            return EXIT_USAGE
        try:
            return int(module.run(args))
        except PursuitError as exc:
            print(f"pursuit {args.command}: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt as exc:
            print(f"pursuit {args.command}: interrupted", file=sys.stderr)
            # SIGTERM while waiting for a router: 143, as after the same signal later on
            signum = getattr(exc, "signum", None)
            return 128 + signum if signum else 130
    except BrokenPipeError:
        return closed_pipe()
    except KeyboardInterrupt:  # while starting (imports, arguments): nothing ran yet
        print("pursuit: interrupted", file=sys.stderr)
        return 130


def closed_pipe() -> int:
    """The reader of our output went away (`pursuit log info F | head`): end quietly, with
    the status of a process ended by SIGPIPE."""
    # Further writes (the interpreter's own flush at exit included) go nowhere instead of
    # raising again.
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass  # a stdout without a file descriptor (a test's capture): nothing flushes there
    finally:
        os.close(devnull)
    return EXIT_PIPE


if __name__ == "__main__":
    sys.exit(main())
