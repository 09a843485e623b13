"""The secure profile: zenoh user/password authentication, access control, optionally TLS.

Every process logs in to the router with its own user name and a random password (zenoh's
`usrpwd` authentication against a dictionary file that only the router reads). The router's
access control (`access_control`, default deny) then lets each user do exactly what its role
needs, on the keys of docs/INTERFACES.md §1:

- `world`: puts the map, the state, the events and notices, every robot's obs and every agent host's
  HostObservation, answers map queries, holds its token; hears every robot's cmd, every agent
  host's CommandBatch and every liveliness token.
- `agent-{id}` (a single agent): puts its robot's cmd and status and holds its claim; hears
  its robot's obs, the map, the notices (the events it acts on) and the world's token;
  queries the map.
- `agents-{n}` (an agent host): the same with its host keys: puts `host/{n}/cmd` and its
  robots' status, holds `alive/agents/{n}` and its robots' claims with itself as the holder
  (`alive/agent/{robot}/{n}`), so that the world routes only its own robots to it; hears
  `host/{n}/obs`. It can neither put nor hear another host's keys or any robot's obs and cmd
  keys; a CommandBatch naming a robot it does not drive is rejected by the world, command by
  command (services/world/command_gate.py).
- `recorder`: hears `pursuit/{w}/**`, queries the map, puts events (its drop reports), holds
  its token.

Rules name both directions: `ingress` is what a user sends into the router, `egress` what the
router forwards to it, so an agent neither puts another robot's commands nor hears another
robot's observations. An agent's own `observation_rejected` reports are not allowed on the
events key (only the world speaks there): they stay in its log.

An agent also hears of no subscriber but those on the keys it may put on. zenoh's access
control lets a declaration through only to a user allowed its whole key expression, so the
world's and the recorder's wildcard subscribers (`robot/*/cmd`, `pursuit/{w}/**`) are hidden
from it, and the world declares a *beacon* on each key an agent puts on (a subscriber that keeps
nothing, services/world/link.py). A client's publisher sends only to a key it knows a
subscriber for: an agent's publisher on another robot's key then sends nothing, instead of
costing the router a read, a refusal and a log line a message. (zenoh-python's `session.put`
without a publisher on its key is sent anyway, and refused by the router: docs/ROBUSTNESS.md.)

With `tls`, every link is TLS (`tls/HOST:PORT`, plain TCP refused) with a certificate from a
throw-away CA (services/launch/certs.py) that every client trusts. The files are written 0600 in a
0700 folder; `pursuit up --secure` makes them in a temporary folder and removes it at the end,
and `pursuit secure` writes them for a deployment (deploy/secure/README.md).
"""

from __future__ import annotations

import argparse
import json
import secrets
import shutil
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from services.launch.private_files import write_private
from services.runtime.zenoh_config import limits_tree, merged

Rule = dict[str, Any]


@dataclass(frozen=True)
class Principal:
    """One zenoh user: a process's role and the robots it drives."""

    user: str
    role: str
    """'world' | 'agent' | 'recorder'"""
    robots: tuple[str, ...] = ()
    host: str | None = None
    """an agent host's id (its token `alive/agents/{host}`)"""


def principals_for(robot_ids: Sequence[str], per_process: int = 1) -> list[Principal]:
    """The world, the recorder and one agent user per process: `agent-{id}` for a single
    robot, `agents-{n}` for an agent host of `per_process` robots."""
    out = [Principal("world", "world"), Principal("recorder", "recorder")]
    ids = list(robot_ids)
    if per_process <= 1:
        out += [Principal(f"agent-{rid}", "agent", (rid,)) for rid in ids]
    else:
        for n, i in enumerate(range(0, len(ids), per_process)):
            name = f"agents-{n}"
            out.append(Principal(name, "agent", tuple(ids[i : i + per_process]), host=name))
    for p in out:  # the dictionary file is `user:password` lines
        if ":" in p.user or not p.user.isprintable():
            raise ConfigError(f"user name {p.user!r} cannot stand in a usrpwd dictionary")
    return out


def _rule(rid: str, flow: str, messages: list[str], exprs: list[str]) -> Rule:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": messages,
            "key_exprs": exprs}  # fmt: skip


def _grants(world: str, p: Principal) -> list[tuple[str, list[str], list[str]]]:
    """(flow, messages, key expressions) that principal `p` is allowed."""
    map_key, state, events = keys.map_key(world), keys.state_key(world), keys.events_key(world)
    notices = keys.notices_key(world)
    world_token = keys.all_world_tokens(world)
    alive = keys.alive_tree(world)
    if p.role == "world":
        mine = [map_key, state, events, notices]
        mine += [keys.all_obs_keys(world), keys.all_host_obs_keys(world)]
        cmds = [keys.all_cmd_keys(world), keys.all_host_cmd_keys(world)]
        return [
            ("ingress", ["put", "declare_subscriber"], [*mine, *cmds]),
            ("ingress", ["declare_queryable", "reply"], [map_key]),
            ("ingress", ["liveliness_token"], [world_token]),
            ("ingress", ["declare_liveliness_subscriber", "liveliness_query"], [alive]),
            ("egress", ["put"], cmds),
            ("egress", ["query"], [map_key]),
            ("egress", ["liveliness_token"], [alive]),
        ]
    if p.role == "recorder":
        everything = keys.everything(world)
        token = keys.all_alive_keys(world, "recorder")
        return [
            ("ingress", ["declare_subscriber"], [everything]),
            ("ingress", ["put"], [events]),
            ("ingress", ["query"], [map_key]),
            ("ingress", ["liveliness_token"], [token]),
            ("egress", ["put"], [everything]),
            ("egress", ["reply"], [map_key]),
        ]
    if p.role == "agent":
        statuses = [keys.status_key(world, r) for r in p.robots]
        if p.host is None:
            out_keys = [keys.cmd_key(world, r) for r in p.robots] + statuses
            in_keys = [keys.obs_key(world, r) for r in p.robots] + [map_key, notices]
            tokens = [keys.all_agent_tokens(world, r) for r in p.robots]
        else:
            out_keys = [keys.host_cmd_key(world, p.host), *statuses]
            in_keys = [keys.host_obs_key(world, p.host), map_key, notices]
            tokens = [keys.agent_token_key(world, r, p.host) for r in p.robots]
            tokens.append(keys.alive_key(world, "agents", p.host))
        return [
            ("ingress", ["put"], out_keys),
            # It hears of the subscribers on its own keys only (the world's beacons,
            # services/world/link.py): its publishers send nothing on another robot's keys.
            ("egress", ["declare_subscriber"], out_keys),
            ("egress", ["declare_queryable"], [map_key]),
            ("ingress", ["declare_subscriber"], in_keys),
            ("ingress", ["query"], [map_key]),
            ("ingress", ["liveliness_token"], tokens),
            ("ingress", ["declare_liveliness_subscriber", "liveliness_query"], [world_token]),
            ("egress", ["put"], in_keys),
            ("egress", ["reply"], [map_key]),
            ("egress", ["liveliness_token"], [world_token]),
        ]
    raise ConfigError(f"unknown role {p.role!r} for user {p.user!r}")


def access_control(world: str, principals: Sequence[Principal]) -> dict[str, Any]:
    """zenoh's `access_control` section: default deny, one subject and policy per user."""
    # The world and the recorder hear of everyone's subscribers and queryables (declarations,
    # no data): a client's publisher sends only when it knows of a matching subscriber. An
    # agent hears of those on its own keys only (`_grants`).
    declarations = _rule("declarations", "egress", ["declare_subscriber", "declare_queryable"],
                         [keys.everything(world)])  # fmt: skip
    rules: list[Rule] = [declarations]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for p in principals:
        ids = [] if p.role == "agent" else [declarations["id"]]
        for n, (flow, messages, exprs) in enumerate(_grants(world, p)):
            ids.append(f"{p.user}-{n}")
            rules.append(_rule(ids[-1], flow, messages, exprs))
        subjects.append({"id": p.user, "usernames": [p.user]})
        policies.append({"id": p.user, "rules": ids, "subjects": [p.user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


NO_MULTICAST = {"multicast": {"enabled": False}}


@dataclass(frozen=True)
class Profile:
    """The files of one secure setup."""

    directory: Path
    tls: bool
    router_config: Path
    """the config of the process everyone connects to (the world in `pursuit up`)"""
    configs: dict[str, Path]
    """user -> its client config"""

    @property
    def scheme(self) -> str:
        return "tls" if self.tls else "tcp"

    def endpoint(self, host: str, port: int) -> str:
        return f"{self.scheme}/{host}:{port}"


def _write_json5(path: Path, comment: str, data: dict[str, Any]) -> Path:
    text = f"// {comment}\n{json.dumps(data, indent=2)}\n"
    write_private(path, text.encode())
    return path


def write_profile(
    directory: Path,
    world: str,
    principals: Sequence[Principal],
    *,
    tls: bool = False,
    hosts: Sequence[str] = ("127.0.0.1", "localhost"),
    world_is_router: bool = False,
) -> Profile:
    """Passwords, the dictionary, the ACL, TLS material and one JSON5 config per process in
    `directory` (created 0700). With `world_is_router` the world's config is the router's
    (`pursuit up`: the world's session is the router); else the world logs in as a client."""
    keys.check_chunk(world, "world name")
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    directory.chmod(0o700)
    passwords = {p.user: secrets.token_urlsafe(24) for p in principals}
    dictionary = directory / "users.txt"
    write_private(dictionary, "".join(f"{u}:{pw}\n" for u, pw in passwords.items()).encode())
    link: dict[str, Any] = {}
    client_link: dict[str, Any] = {}
    if tls:
        from services.launch.certs import make_tls_files  # `cryptography` is loaded only for TLS

        files = make_tls_files(directory, list(hosts))
        link = {
            "protocols": ["tls"],
            "tls": {
                "listen_certificate": str(files.certificate),
                "listen_private_key": str(files.private_key),
                "root_ca_certificate": str(files.ca_certificate),
            },
        }
        client_link = {
            "protocols": ["tls"],
            "tls": {"root_ca_certificate": str(files.ca_certificate)},
        }
    router = merged(
        {
            "mode": "router",
            "scouting": NO_MULTICAST,
            "transport": {"auth": {"usrpwd": {"dictionary_file": str(dictionary)}}, "link": link},
            "access_control": access_control(world, principals),
        },
        limits_tree(router=True),
    )
    router_path = _write_json5(
        directory / "router.json5", "pursuit router: logins and access control", router
    )
    configs: dict[str, Path] = {}
    for p in principals:
        if p.role == "world" and world_is_router:
            configs[p.user] = router_path
            continue
        client = merged(
            {
                "mode": "client",
                "scouting": NO_MULTICAST,
                "transport": {
                    "auth": {"usrpwd": {"user": p.user, "password": passwords[p.user]}},
                    "link": client_link,
                },
            },
            limits_tree(router=False),
        )
        configs[p.user] = _write_json5(
            directory / f"{p.user}.json5", f"pursuit {p.role} {p.user}: login", client
        )
    return Profile(directory, tls, router_path, configs)


@contextmanager
def temporary_profile(
    world: str, principals: Sequence[Principal], *, tls: bool = False
) -> Iterator[Profile]:
    """A profile for one run on this machine, in a temporary folder removed at the end."""
    directory = Path(tempfile.mkdtemp(prefix="pursuit-secure-"))
    try:
        yield write_profile(directory, world, principals, tls=tls, world_is_router=True)
    finally:
        shutil.rmtree(directory, ignore_errors=True)


# -- `pursuit secure`: a profile for a deployment ----------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file (for the robot ids)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the files (0700)")
    parser.add_argument("--tls", action="store_true", help="TLS links with a new CA")
    parser.add_argument(
        "--host",
        action="append",
        default=None,
        metavar="NAME",
        help="the router's host name or address in its certificate (repeatable)",
    )
    parser.add_argument("--agents-per-process", type=int, default=1, metavar="K")
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name in the keys")


def run(args: argparse.Namespace) -> int:
    from sim_world.scenario import load_scenario

    if args.agents_per_process < 1:
        raise ConfigError("--agents-per-process must be at least 1")
    robots = [r.id for r in load_scenario(args.scenario).robots]
    people = principals_for(robots, args.agents_per_process)
    hosts = args.host or ["127.0.0.1", "localhost"]
    profile = write_profile(args.out, args.world, people, tls=args.tls, hosts=hosts)
    for p in people:
        what = f"robots {','.join(p.robots)}" if p.robots else p.role
        print(f"{profile.configs[p.user]}  ({what})")
    print(f"{profile.router_config}  (router)", file=sys.stdout)
    return 0
