"""Every key expression of docs/INTERFACES.md §1, built here and nowhere else."""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import NamedTuple

from pursuit_msgs.errors import KeyError_

PREFIX = "pursuit"
DEFAULT_WORLD = "default"
_CHUNK = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
ROLES = ("world", "agent", "agents", "recorder", "replay", "router", "viewer")


def check_chunk(value: str, what: str) -> str:
    """Return `value` if it can stand as one key-expression chunk, else raise KeyError_."""
    if not isinstance(value, str) or not _CHUNK.match(value):
        raise KeyError_(f"{what} {value!r} must be 1-64 characters of letters, digits, '_' or '-'")
    return value


def _base(world: str) -> str:
    return f"{PREFIX}/{check_chunk(world, 'world name')}"


def map_key(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/map"


def state_key(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/state"


def events_key(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/events"


NOTICE_KINDS = frozenset(("end", "agent_refused"))
"""The Event kinds an agent acts on: the world puts them on `notices_key` too."""


def notices_key(world: str = DEFAULT_WORLD) -> str:
    """The events of `NOTICE_KINDS`, again: agents hear this key, not every event (a capture
    or a robot stopping would wake every agent process)."""
    return f"{_base(world)}/notices"


def obs_key(world: str, robot_id: str) -> str:
    return f"{_base(world)}/robot/{check_chunk(robot_id, 'robot id')}/obs"


def cmd_key(world: str, robot_id: str) -> str:
    return f"{_base(world)}/robot/{check_chunk(robot_id, 'robot id')}/cmd"


def status_key(world: str, robot_id: str) -> str:
    return f"{_base(world)}/robot/{check_chunk(robot_id, 'robot id')}/status"


def host_obs_key(world: str, host: str) -> str:
    """The HostObservation of agent host `host`: its robots' observations of one tick."""
    return f"{_base(world)}/host/{check_chunk(host, 'host id')}/obs"


def host_cmd_key(world: str, host: str) -> str:
    """The CommandBatch of agent host `host`: its robots' commands of one round."""
    return f"{_base(world)}/host/{check_chunk(host, 'host id')}/cmd"


def all_host_cmd_keys(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/host/*/cmd"


def all_host_obs_keys(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/host/*/obs"


def host_of(key: str) -> str | None:
    """The host id inside `pursuit/{w}/host/{id}/...`, or None for any other key."""
    parts = str(key).split("/")
    if len(parts) == 5 and parts[0] == PREFIX and parts[2] == "host":
        return parts[3]
    return None


def scene_key(world: str = DEFAULT_WORLD) -> str:
    """Foxglove `foxglove.SceneUpdate` channel (JSON)."""
    return f"{_base(world)}/scene"


def alive_key(world: str, role: str, ident: str) -> str:
    return f"{_base(world)}/alive/{check_chunk(role, 'role')}/{check_chunk(ident, 'id')}"


def world_token_key(world: str, run_id: str) -> str:
    """The token of the world's run `run_id`: a new run declares a new one."""
    return alive_key(world, "world", run_id)


def all_world_tokens(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/alive/world/*"


def agent_token_key(world: str, robot_id: str, holder: str) -> str:
    """`alive/agent/{robot}/{holder}`: the claim of process `holder` to drive `robot_id`.

    The holder in the key makes every claim a token of its own, so two processes claiming one
    robot are two tokens (zenoh merges tokens of one key), and a withdrawn second claim does
    not hide the first."""
    return f"{alive_key(world, 'agent', robot_id)}/{check_chunk(holder, 'holder id')}"


def all_agent_tokens(world: str, robot_id: str = "*") -> str:
    return f"{_base(world)}/alive/agent/{robot_id}/*"


def all_cmd_keys(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/robot/*/cmd"


def all_status_keys(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/robot/*/status"


def all_obs_keys(world: str = DEFAULT_WORLD) -> str:
    return f"{_base(world)}/robot/*/obs"


def all_alive_keys(world: str = DEFAULT_WORLD, role: str = "*") -> str:
    return f"{_base(world)}/alive/{role}/*"


def alive_tree(world: str = DEFAULT_WORLD) -> str:
    """Every liveliness token of one world, whatever its role."""
    return f"{_base(world)}/alive/**"


def map_pattern(world: str = "*") -> str:
    """The map key of `world`, which may be `*` (the map of every world)."""
    return f"{PREFIX}/{world}/map"


def everything(world: str = "*") -> str:
    return f"{PREFIX}/{world}/**"


def robot_id_of(key: str) -> str | None:
    """The robot id inside `pursuit/{w}/robot/{id}/...`, or None for any other key."""
    parts = str(key).split("/")
    if len(parts) >= 5 and parts[0] == PREFIX and parts[2] == "robot":
        return parts[3]
    return None


class AliveToken(NamedTuple):
    role: str
    ident: str
    holder: str = ""
    """the process behind an agent's claim (`agent_token_key`); "" for other tokens"""


def alive_parts(key: str) -> AliveToken | None:
    """The parts of a liveliness key `pursuit/{w}/alive/{role}/{id}` or
    `pursuit/{w}/alive/agent/{robot}/{holder}`, else None."""
    parts = str(key).split("/")
    if len(parts) < 5 or parts[0] != PREFIX or parts[2] != "alive":
        return None
    if len(parts) == 5:
        return AliveToken(parts[3], parts[4])
    if len(parts) == 6 and parts[3] == "agent":
        return AliveToken(parts[3], parts[4], parts[5])
    return None


def topic_kind(key: str) -> str | None:
    """The message kind a key carries: 'map', 'state', 'events', 'notices', 'scene', 'obs',
    'cmd', 'status', 'host_obs', 'host_cmd' (an agent host's batches), or None for a key
    outside docs/INTERFACES.md §1."""
    parts = str(key).split("/")
    kinds = ("map", "state", "events", "notices", "scene")
    if len(parts) == 3 and parts[0] == PREFIX and parts[2] in kinds:
        return parts[2]
    if len(parts) != 5 or parts[0] != PREFIX:
        return None
    if parts[2] == "robot" and parts[4] in ("obs", "cmd", "status"):
        return parts[4]
    if parts[2] == "host" and parts[4] in ("obs", "cmd"):
        return f"host_{parts[4]}"
    return None


def status_of_every_world() -> str:
    """`pursuit/*/robot/*/status`: every robot's status in every world (a router's filters)."""
    return f"{PREFIX}/*/robot/*/status"


def events_of_every_world() -> str:
    return f"{PREFIX}/*/events"


def notices_of_every_world() -> str:
    return f"{PREFIX}/*/notices"


def chunks_except(ids: Iterable[str], excluded: Iterable[str]) -> list[str]:
    """Key-expression chunks that match every id of `ids` and none of `excluded`: the fewest
    a walk of the ids' prefix tree finds, each an id itself or a prefix followed by `$*`
    (which matches any rest, the empty one too). An id outside `ids` that shares no covered
    prefix is matched by none. With nothing excluded: `*`."""
    out = set(excluded)
    members = sorted(set(ids) | out)
    found: list[str] = []

    def walk(prefix: str, group: list[str]) -> None:
        if not any(m in out for m in group):
            found.append(f"{prefix}$*" if prefix else "*")
            return
        if prefix in group and prefix not in out:
            found.append(prefix)
        longer: dict[str, list[str]] = {}
        for m in group:
            if len(m) > len(prefix):
                longer.setdefault(m[len(prefix)], []).append(m)
        for char, sub in longer.items():
            walk(prefix + char, sub)

    walk("", members)
    return found


def cmd_keys_except(world: str, robot_ids: Iterable[str], excluded: Iterable[str]) -> list[str]:
    """Key expressions of the cmd keys of every robot of `robot_ids` but those `excluded`
    (a subscriber on each hears no excluded robot's commands: zenoh does not route them to
    it, or sends them at all when no one else wants them)."""
    return [f"{_base(world)}/robot/{c}/cmd" for c in chunks_except(robot_ids, excluded)]


def everything_except_robots(
    world: str, robot_ids: Iterable[str], excluded: Iterable[str]
) -> list[str]:
    """`everything(world)` of docs/INTERFACES.md §1 but the cmd and status keys of the
    `excluded` robots (what their agents put): the world's own keys, the liveliness tree,
    every robot's observations, and the cmd and status keys of the others. Keys outside §1
    are not among them."""
    base = _base(world)
    chunks = chunks_except(robot_ids, excluded)
    return [
        f"{base}/*",
        f"{base}/alive/**",
        all_obs_keys(world),
        *(f"{base}/robot/{c}/{kind}" for kind in ("cmd", "status") for c in chunks),
    ]
