"""The secure profile (services/launch/secure.py): its files, zenoh's refusal of bad logins, the
access control list at work against an agent that steps out of its lane, and a whole run with
TLS links."""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import json5
import pytest
import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.models import HostObservation, Observation
from services.launch.secure import (
    Profile,
    access_control,
    principals_for,
    temporary_profile,
    write_profile,
)
from services.runtime.children import pursuit_argv
from services.runtime.zenoh_config import ZenohOptions, build_config
from sim_world.scenario import load_scenario
from tests.support.hostile import command_fields
from tests.support.processes import REPO, Procs, wait_until

ROBOTS = ("r0", "r1", "r2")


def profile_in(tmp_path: Path, *, tls: bool = False) -> Profile:
    return write_profile(
        tmp_path / "secure", "default", principals_for(ROBOTS), tls=tls, world_is_router=True
    )


def login(profile: Profile, endpoint: str, user: str | None, **extra: object) -> zenoh.Config:
    """A client config for `user` from the profile (None: the profile's TLS, no login)."""
    source = profile.configs["agent-r0" if user is None else user]
    options = ZenohOptions(
        mode="client",
        connect=(endpoint,),
        config_file=source,
        extra={"connect/timeout_ms": 1500, **extra},
    )
    config = build_config(options)
    if user is None:
        config.insert_json5("transport/auth/usrpwd", json.dumps({"user": None, "password": None}))
    return config


def start_world(procs: Procs, profile: Profile, endpoint: str, summary: Path) -> None:
    procs.start(
        "world", "world", str(REPO / "tests" / "data" / "fuzz-world.yaml"), "--mode", "realtime",
        "--zenoh-config", str(profile.router_config), "--listen", endpoint,
        "--wait-agents", "0", "--summary", str(summary), stop_signal=signal.SIGINT,
    )  # fmt: skip


def opens(config: zenoh.Config) -> bool:
    try:
        with zenoh.open(config):
            return True
    except zenoh.ZError:
        return False


def test_profile_files(tmp_path: Path) -> None:
    profile = profile_in(tmp_path, tls=True)
    assert profile.directory.stat().st_mode & 0o777 == 0o700
    for path in profile.directory.iterdir():
        assert path.stat().st_mode & 0o777 == 0o600, path
    users = (profile.directory / "users.txt").read_text().splitlines()
    assert sorted(u.split(":")[0] for u in users) == sorted(
        ["world", "recorder", "agent-r0", "agent-r1", "agent-r2"]
    )
    assert len({u.split(":")[1] for u in users}) == len(users)  # one password each
    for path in {profile.router_config, *profile.configs.values()}:
        data = json5.loads(path.read_text())
        assert data["scouting"]["multicast"]["enabled"] is False
        zenoh.Config.from_file(str(path))  # zenoh's own schema accepts it
    acl = json5.loads(profile.router_config.read_text())["access_control"]
    assert acl["enabled"] and acl["default_permission"] == "deny"
    with temporary_profile("default", principals_for(ROBOTS, 2)) as temporary:
        where = temporary.directory
        assert (where / "agents-0.json5").exists() and (where / "agents-1.json5").exists()
    assert not where.exists()


def test_pursuit_secure_writes_a_deployment(tmp_path: Path) -> None:
    from cryptography import x509

    from services.cli import main

    out = tmp_path / "deploy"
    scenario = str(REPO / "tests" / "data" / "e2e-small.yaml")
    argv = ["secure", scenario, "--out", str(out), "--tls", "--host", "10.0.0.5", "--host", "sim"]
    assert main([*argv, "--agents-per-process", "2"]) == 0
    assert {p.name for p in out.glob("*.json5")} == {
        "router.json5", "world.json5", "recorder.json5", "agents-0.json5", "agents-1.json5"
    }  # fmt: skip
    world = json5.loads((out / "world.json5").read_text())
    assert world["mode"] == "client" and world["transport"]["auth"]["usrpwd"]["user"] == "world"
    cert = x509.load_pem_x509_certificate((out / "router.pem").read_bytes())
    names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(n.value) for n in names] == ["10.0.0.5", "sim"]


def test_shipped_templates() -> None:
    folder = REPO / "deploy" / "secure"
    for path in folder.glob("*.json5"):
        data = json5.loads(path.read_text())
        assert data["scouting"]["multicast"]["enabled"] is False, path
        zenoh.Config.from_file(str(path))
    router = json5.loads((folder / "router.json5").read_text())
    assert router["access_control"] == access_control("default", principals_for(ROBOTS))


@pytest.mark.e2e
@pytest.mark.parametrize("tls", [False, True], ids=["tcp", "tls"])
def test_bad_logins_are_refused(procs: Procs, free_port: int, tmp_path: Path, tls: bool) -> None:
    profile = profile_in(tmp_path, tls=tls)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    start_world(procs, profile, endpoint, tmp_path / "summary.json")
    assert wait_until(lambda: opens(login(profile, endpoint, "agent-r0")), 30), procs.log("world")
    wrong = login(profile, endpoint, "agent-r0")
    wrong.insert_json5("transport/auth/usrpwd/password", '"not-the-password"')
    assert not opens(wrong)
    stranger = login(profile, endpoint, "agent-r0")
    stranger.insert_json5("transport/auth/usrpwd/user", '"mallory"')
    assert not opens(stranger)
    assert not opens(login(profile, endpoint, None))  # no login at all
    if tls:
        untrusting = login(profile, endpoint, "agent-r0")
        untrusting.insert_json5("transport/link/tls/root_ca_certificate", "null")
        assert not opens(untrusting)  # the router's certificate is from an unknown CA
        plain = login(profile, f"tcp/127.0.0.1:{free_port}", "agent-r0")
        plain.insert_json5("transport/link/protocols", '["tcp"]')
        assert not opens(plain)
    assert opens(login(profile, endpoint, "agent-r1"))


class Heard:
    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self.latest_obs: Observation | None = None
        self._lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self._lock:
            self.counts[key] += 1
            if key == keys.obs_key("default", "r2"):
                self.latest_obs = codec.decode(Observation, sample.payload.to_bytes())
            elif key == keys.host_obs_key("default", "agents-1"):
                batch = codec.decode(HostObservation, sample.payload.to_bytes())
                self.latest_obs = batch.observations()[-1]


@pytest.mark.e2e
def test_an_agent_cannot_act_for_another_robot(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    """Logged in as r2's agent, a client puts commands for r0 and r1, listens to their
    observations and to everything, and claims r0's liveliness token: the world never sees
    any of it, while r2's own commands and observations flow."""
    profile = profile_in(tmp_path)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    summary = tmp_path / "summary.json"
    start_world(procs, profile, endpoint, summary)
    assert wait_until(lambda: opens(login(profile, endpoint, "agent-r2")), 30), procs.log("world")
    heard = Heard()
    sent = 0
    with zenoh.open(login(profile, endpoint, "agent-r2")) as session:
        subs = [
            session.declare_subscriber(k, heard)
            for k in (
                keys.obs_key("default", "r2"),
                keys.obs_key("default", "r0"),
                keys.state_key(),
                keys.everything("default"),
            )
        ]
        liveliness = session.liveliness()
        tokens = [
            liveliness.declare_token(keys.agent_token_key("default", "r2", "intruder")),
            # a false claim
            liveliness.declare_token(keys.agent_token_key("default", "r0", "intruder")),
        ]
        assert wait_until(lambda: heard.latest_obs is not None, 10)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            obs = heard.latest_obs
            assert obs is not None
            remote = zenoh.Locality.REMOTE  # not to this session's own subscribers
            for rid in ROBOTS:
                payload = json.dumps(command_fields(rid, obs.tick, 1.0, 0.5)).encode()
                session.put(keys.cmd_key("default", rid), payload, allowed_destination=remote)
            session.put(keys.state_key(), b"{}", allowed_destination=remote)
            # A wildcard meets r2's own cmd key, so zenoh sends it; the router refuses it.
            session.put(keys.all_cmd_keys("default"), payload, allowed_destination=remote)
            sent += 1
            time.sleep(0.02)
        for token in tokens:
            token.undeclare()
        for sub in subs:
            sub.undeclare()
        # It hears of the subscribers on its own keys only: its zenoh sends nothing on the
        # other robots' keys (it knows no subscriber there), so the router has nothing to do.
        publishers = {r: session.declare_publisher(keys.cmd_key("default", r)) for r in ROBOTS}

        def matching() -> dict[str, bool]:
            return {rid: p.matching_status.matching for rid, p in publishers.items()}

        expected = {"r0": False, "r1": False, "r2": True}
        assert wait_until(lambda: matching() == expected, 5), matching()
    world = next(c for c in procs.started if c.name == "world")
    world.signal_group(signal.SIGINT)
    procs.wait(world, 20)
    net = json.loads(summary.read_text())["network"]
    assert net["commands_by_robot"]["r2"] > 0.5 * sent, net
    assert net["commands_by_robot"]["r0"] == net["commands_by_robot"]["r1"] == 0, net
    assert net["commands_rejected"] == {}, net  # the others never even reached the gate
    # ... but the router counted the refusals of what reached it: an operator sees the attempt.
    assert net["access_denied"].get("Put (ingress)", 0) >= sent, net
    assert net["agents_joined"].get("agent") == 1, net  # r2's token only, not the false one
    assert heard.counts[keys.obs_key("default", "r2")] > 10
    assert set(heard.counts) == {keys.obs_key("default", "r2")}, heard.counts


@pytest.mark.e2e
def test_an_agent_host_cannot_act_for_another_robot(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    """Logged in as the host agents-1 (robot r2; agents-0 has r0 and r1), a client puts a
    CommandBatch naming r2 and r0 on its host key, puts on agents-0's key and on the robots'
    own cmd keys, listens to agents-0's batches, to the robots' obs keys and to everything,
    and claims r0, and r2 for agents-0: only its own batches reach it, and of what it puts
    only r2's command is taken; r0's, in its own batch, is rejected and counted."""
    people = principals_for(ROBOTS, 2)
    assert [(p.user, p.robots) for p in people if p.host] == [
        ("agents-0", ("r0", "r1")),
        ("agents-1", ("r2",)),
    ]
    profile = write_profile(tmp_path / "secure", "default", people, world_is_router=True)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    summary = tmp_path / "summary.json"
    start_world(procs, profile, endpoint, summary)
    assert wait_until(lambda: opens(login(profile, endpoint, "agents-1")), 30), procs.log("world")
    heard = Heard()
    sent = 0
    mine, theirs = (
        keys.host_cmd_key("default", "agents-1"),
        keys.host_cmd_key("default", "agents-0"),
    )
    with zenoh.open(login(profile, endpoint, "agents-1")) as session:
        subs = [
            session.declare_subscriber(k, heard)
            for k in (
                keys.host_obs_key("default", "agents-1"),
                keys.host_obs_key("default", "agents-0"),
                keys.obs_key("default", "r2"),
                keys.obs_key("default", "r0"),
                keys.everything("default"),
            )
        ]
        liveliness = session.liveliness()
        tokens = [
            liveliness.declare_token(keys.alive_key("default", "agents", "agents-1")),
            liveliness.declare_token(keys.agent_token_key("default", "r2", "agents-1")),
            # false claims: another host's robot, and its own robot in another host's name
            liveliness.declare_token(keys.agent_token_key("default", "r0", "agents-1")),
            liveliness.declare_token(keys.agent_token_key("default", "r2", "agents-0")),
        ]
        assert wait_until(lambda: heard.latest_obs is not None, 10)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            obs = heard.latest_obs
            assert obs is not None
            remote = zenoh.Locality.REMOTE  # not to this session's own subscribers
            batch = {"commands": [command_fields(r, obs.tick, 1.0, 0.5) for r in ("r2", "r0")]}
            session.put(mine, json.dumps(batch).encode(), allowed_destination=remote)
            session.put(theirs, json.dumps(batch).encode(), allowed_destination=remote)
            for rid in ("r0", "r2"):
                payload = json.dumps(command_fields(rid, obs.tick, 1.0, 0.5)).encode()
                session.put(keys.cmd_key("default", rid), payload, allowed_destination=remote)
            # Only a wildcard that meets its own host key is sent: the router refuses it.
            wildcard = keys.all_host_cmd_keys("default")
            session.put(wildcard, json.dumps(batch).encode(), allowed_destination=remote)
            sent += 1
            time.sleep(0.02)
        for sub in subs:
            sub.undeclare()
        robot_keys = [keys.cmd_key("default", "r0"), keys.cmd_key("default", "r2")]
        publishers = {k: session.declare_publisher(k) for k in (mine, theirs, *robot_keys)}

        def matching() -> dict[str, bool]:
            return {k: p.matching_status.matching for k, p in publishers.items()}

        expected = {mine: True, theirs: False, robot_keys[0]: False, robot_keys[1]: False}
        assert wait_until(lambda: matching() == expected, 5), matching()
        for token in tokens:  # (the world's beacon on its host key goes with its token)
            token.undeclare()
    world = next(c for c in procs.started if c.name == "world")
    world.signal_group(signal.SIGINT)
    procs.wait(world, 20)
    net = json.loads(summary.read_text())["network"]
    assert net["commands_by_robot"]["r2"] > 0.5 * sent, net
    assert net["commands_by_robot"]["r0"] == net["commands_by_robot"]["r1"] == 0, net
    # r0's command in the host's own batch reached the gate: rejected, counted under r0.
    assert set(net["commands_rejected"]) == {"wrong_robot"}, net
    assert net["commands_rejected_by_robot"]["r0"]["wrong_robot"] > 0.5 * sent, net
    assert set(net["commands_rejected_by_robot"]) == {"r0"}, net
    # The other host's key and the robots' keys never reached the world: the client's zenoh
    # did not send them, or the router refused them (the wildcard).
    assert net["access_denied"].get("Put (ingress)", 0) >= sent, net
    assert net["agents_joined"].get("agent") == 1, net  # its claim of r2 only
    assert net["agents_joined"].get("agents") == 1, net
    own = keys.host_obs_key("default", "agents-1")
    assert heard.counts[own] > 10
    assert set(heard.counts) == {own}, heard.counts


@pytest.mark.e2e
@pytest.mark.timeout(180)
@pytest.mark.parametrize("hosts", [False, True], ids=["tls", "agent-hosts"])
def test_pursuit_up_secure_tls_captures_as_pursuit_sim(tmp_path: Path, hosts: bool) -> None:
    """Under the secure profile (with TLS; or with agent hosts, whose cmd keys get their
    beacons only once the host is up) lockstep still captures as `pursuit sim`."""
    scenario = REPO / "tests" / "data" / "e2e-small.yaml"
    sim, up = tmp_path / "sim.json", tmp_path / "up.json"
    mcap = tmp_path / "run.mcap"
    subprocess.run(pursuit_argv("sim", str(scenario), "--summary", str(sim)), check=True,
                   capture_output=True, cwd=REPO)  # fmt: skip
    before = set(Path("/tmp").glob("pursuit-secure-*"))
    proc = subprocess.run(
        pursuit_argv("up", str(scenario), "--port", "0", "--secure", "--quiet",
                     *(["--agents-per-process", "2"] if hosts else ["--tls"]),
                     "--record", str(mcap), "--summary", str(up)),
        capture_output=True, text=True, cwd=REPO, timeout=150,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert ("tcp/127.0.0.1:" if hosts else "tls/127.0.0.1:") in proc.stderr
    expected, got = json.loads(sim.read_text()), json.loads(up.read_text())
    # Lockstep reproduces the headless run to within one tick (as tests/e2e/test_lockstep.py).
    dt = load_scenario(scenario).dt
    assert got["captured"] and abs(got["capture_time"] - expected["capture_time"]) <= dt + 1e-9
    assert got["network"]["commands_rejected"] == {}
    info = subprocess.run(pursuit_argv("log", "info", str(mcap)), capture_output=True,
                          text=True, cwd=REPO, check=True)  # fmt: skip
    for rid in ROBOTS:
        for kind in ("status",) if hosts else ("obs", "cmd", "status"):
            assert f"pursuit/default/robot/{rid}/{kind}" in info.stdout, info.stdout
    if hosts:
        for key in ("agents-0/obs", "agents-0/cmd", "agents-1/obs", "agents-1/cmd"):
            assert f"pursuit/default/host/{key}" in info.stdout, info.stdout
    assert set(Path("/tmp").glob("pursuit-secure-*")) <= before  # its profile is gone
