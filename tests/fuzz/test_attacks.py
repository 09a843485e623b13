"""One agent's login (agent-r0) against the secure profile, the world as the router: big
messages, floods, a silent agent, idle connections, refused traffic and a recorder that would
record nothing. Real processes on 127.0.0.1; each attack is short (the benchmark with figures
is `python -m services.bench.attack`, docs/ROBUSTNESS.md). Memory and counts are checked here,
never speed."""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import MAX_BYTES
from pursuit_msgs.models import AgentStatus
from services.bench.attack import idle_connections
from services.bench.attacker import BIG_BYTES, command
from services.bench.process_stats import rss_kib
from services.launch.secure import Profile, principals_for, write_profile
from services.runtime.children import Child, pursuit_argv
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session
from tests.support.processes import REPO, Procs, wait_until

SCENARIO = REPO / "tests" / "data" / "fuzz-world.yaml"
ROBOTS = ("r0", "r1", "r2")


def profile_in(tmp_path: Path) -> Profile:
    return write_profile(
        tmp_path / "secure", "default", principals_for(ROBOTS), world_is_router=True
    )


def login(profile: Profile, endpoint: str, user: str, timeout_ms: int = 5000) -> zenoh.Config:
    options = ZenohOptions(
        mode="client",
        connect=(endpoint,),
        config_file=profile.configs[user],
        extra={"connect/timeout_ms": timeout_ms},
    )
    return build_config(options)


def start_world(procs: Procs, profile: Profile, endpoint: str, summary: Path, *extra: str) -> Child:
    return procs.start(
        "world", "world", str(SCENARIO), "--listen", endpoint,
        "--zenoh-config", str(profile.router_config), "--summary", str(summary), *extra,
        stop_signal=signal.SIGINT,
    )  # fmt: skip


def start_agents(procs: Procs, profile: Profile, endpoint: str, robots: tuple[str, ...]) -> None:
    for rid in robots:
        procs.start(
            f"agent-{rid}", "agent", "--robot", rid, "--connect", endpoint, "--quiet",
            "--zenoh-config", str(profile.configs[f"agent-{rid}"]),
        )  # fmt: skip


def stepping(procs: Procs, timeout: float = 40.0) -> bool:
    return wait_until(lambda: " tick " in procs.log("world"), timeout)


def stop(procs: Procs, child: Child) -> None:
    child.signal_group(signal.SIGINT)
    procs.wait(child, 30)


def flood(stop_flag: threading.Event, job: object, *args: object) -> threading.Thread:
    def run() -> None:
        while not stop_flag.is_set():
            job(*args)  # type: ignore[operator]

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


@pytest.mark.e2e
@pytest.mark.slow
@pytest.mark.timeout(120)
def test_big_messages_and_floods_cost_no_memory_and_no_other_robots_command(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    """r0's login puts 8 MB messages (on r0's cmd key and on r1's, denied), statuses just
    under and far over a status's limit, and a flood of small commands on r0's key, while the
    honest agents of r1 and r2 drive and a recorder records: the world grows < 50 MB, the
    recorder < 100 MB, no command of r1 or r2 is dropped, and every refusal is counted."""
    profile = profile_in(tmp_path)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    summary = tmp_path / "world.json"
    world = start_world(procs, profile, endpoint, summary, "--mode", "realtime",
                        "--wait-agents", "30", "--expect", "recorder")  # fmt: skip
    recorder = procs.start(
        "recorder", "record", "--out", str(tmp_path / "run.mcap"), "--world", "default",
        "--connect", endpoint, "--zenoh-config", str(profile.configs["recorder"]),
        "--progress", "0", stop_signal=signal.SIGINT,
    )  # fmt: skip
    start_agents(procs, profile, endpoint, ("r1", "r2"))
    with open_session(login(profile, endpoint, "agent-r0", 1000)) as session:
        token = session.liveliness().declare_token(
            keys.agent_token_key("default", "r0", "intruder")
        )
        assert stepping(procs), procs.log("world")
        time.sleep(1.0)
        before = {"world": rss_kib(world.pid) or 0, "recorder": rss_kib(recorder.pid) or 0}
        peak = dict(before)
        halt = threading.Event()
        big = b"x" * BIG_BYTES
        under = b'{"pad": "' + b"x" * (MAX_BYTES[AgentStatus] - 100) + b'"}'
        over = b'{"pad": "' + b"x" * 400_000 + b'"}'
        r0_cmd, r1_cmd = keys.cmd_key("default", "r0"), keys.cmd_key("default", "r1")
        status = keys.status_key("default", "r0")
        ticks = iter(range(10**9))
        # Over a command's limit, before the flood: the quarantine that follows the flood
        # leaves r0's key unheard for a while (its later ones may not reach the world).
        session.put(r0_cmd, b'{"pad": "' + b"x" * 100_000 + b'"}')
        time.sleep(0.3)
        threads = [
            flood(halt, lambda: session.put(r0_cmd, command("r0", next(ticks)))),
            flood(halt, lambda: (session.put(status, under), session.put(status, over))),
            flood(halt, lambda: (session.put(r1_cmd, command("r1", 0)), time.sleep(0.001))),
        ]
        for _ in range(6):
            for key in (r0_cmd, r1_cmd):
                session.put(key, big)
            session.put(r0_cmd, b'{"pad": "' + b"x" * 100_000 + b'"}')  # over a command's limit
            for name, child in (("world", world), ("recorder", recorder)):
                peak[name] = max(peak[name], rss_kib(child.pid) or 0)
            time.sleep(0.5)
        halt.set()
        for thread in threads:
            thread.join(timeout=5)
        time.sleep(1.0)  # the last reports
        token.undeclare()
    growth_mb = {k: (peak[k] - before[k]) / 1024 for k in peak}
    stop(procs, world)
    stop(procs, recorder)
    net = json.loads(summary.read_text())["network"]
    print(f"RSS growth {growth_mb} MB; rejected {net['commands_rejected_by_robot']}")
    assert growth_mb["world"] < 50 and growth_mb["recorder"] < 100, growth_mb
    assert set(net["commands_rejected_by_robot"]) <= {"r0"}, net["commands_rejected_by_robot"]
    assert net["commands_by_robot"]["r1"] > 100 and net["commands_by_robot"]["r2"] > 100
    assert net["commands_rejected_by_robot"]["r0"].get("oversized", 0) >= 1, net
    assert net["access_denied"].get("Put (ingress)", 0) > 100, net["access_denied"]
    assert "Traceback" not in procs.log("world") + procs.log("recorder")


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_a_live_but_silent_agent_costs_one_timeout(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    """Lockstep: r0's login holds r0's token and never answers. The world waits for it once
    (one command timeout), reports it unresponsive, and steps on with r1 and r2."""
    profile = profile_in(tmp_path)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    summary = tmp_path / "world.json"
    world = start_world(procs, profile, endpoint, summary, "--mode", "lockstep",
                        "--command-timeout", "0.5", "--wait-agents", "8",
                        "--duration", "6")  # fmt: skip
    with open_session(login(profile, endpoint, "agent-r0", 1000)) as session:
        token = session.liveliness().declare_token(
            keys.agent_token_key("default", "r0", "intruder")
        )
        start_agents(procs, profile, endpoint, ("r1", "r2"))
        assert procs.wait(world, 60) == 0, procs.log("world")
        token.undeclare()
    net = json.loads(summary.read_text())["network"]
    assert net["agents_unresponsive"] == {"r0": 1}, net
    assert net["lockstep_waits_timed_out"] == 1, net
    # A wait a tick would have allowed 6 s / 0.5 s = 12 ticks; the others drove on.
    assert net["ticks_published"] > 100, net
    assert net["commands_by_robot"]["r0"] == 0 and net["commands_by_robot"]["r1"] > 100


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_a_flood_on_its_own_cmd_key_gets_a_robot_quarantined_then_readmitted(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    """Lockstep: r0's login holds r0's token and floods r0's own cmd key for a while, then
    stops. The world quarantines r0 (reported, counted), stops hearing its key, and so does
    the recorder (and says so in its log); once the flood is over r0 is readmitted after its
    probation. No command of r1 or r2 is dropped, and every tick of theirs is answered."""
    from services.log.reader import LogReader

    profile = profile_in(tmp_path)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    summary, log = tmp_path / "world.json", tmp_path / "run.mcap"
    world = start_world(procs, profile, endpoint, summary, "--mode", "lockstep",
                        "--command-timeout", "0.5", "--wait-agents", "3", "--expect",
                        "recorder", "--duration", "11")  # fmt: skip
    recorder = procs.start(
        "recorder", "record", "--out", str(log), "--world", "default", "--connect", endpoint,
        "--zenoh-config", str(profile.configs["recorder"]), "--progress", "0",
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    start_agents(procs, profile, endpoint, ("r1", "r2"))
    payloads = [command("r0", t) for t in range(1000)]
    with open_session(login(profile, endpoint, "agent-r0", 1000)) as session:
        token = session.liveliness().declare_token(
            keys.agent_token_key("default", "r0", "intruder")
        )
        assert stepping(procs), procs.log("world")
        publisher = session.declare_publisher(keys.cmd_key("default", "r0"))
        sent, flood_until = 0, time.monotonic() + 2.0
        while time.monotonic() < flood_until:
            for payload in payloads:
                publisher.put(payload)
            sent += len(payloads)
        publisher.undeclare()
        assert procs.wait(world, 60) == 0, procs.log("world")
        token.undeclare()
    stop(procs, recorder)
    net = json.loads(summary.read_text())["network"]
    print(f"sent {sent}; quarantined {net['agents_quarantined']}; "
          f"rejected {net['commands_rejected_by_robot']}")  # fmt: skip
    assert net["agents_quarantined"].get("r0", 0) >= 1, net
    assert set(net["commands_rejected_by_robot"]) <= {"r0"}, net["commands_rejected_by_robot"]
    # r1 and r2 answered every tick that was stepped (the first one during the start-up wait)
    assert min(net["commands_by_robot"][r] for r in ("r1", "r2")) >= net["ticks_published"] - 1
    with LogReader(log) as reader:
        events = [m.json() for m in reader.messages(["pursuit/default/events"])]
        r0_cmds = sum(1 for _ in reader.messages([keys.cmd_key("default", "r0")]))
    kinds = [(e["kind"], e.get("robot_id")) for e in events]
    assert ("agent_quarantined", "r0") in kinds and ("agent_readmitted", "r0") in kinds, kinds
    quarantined = kinds.index(("agent_quarantined", "r0"))
    unheard = [e["detail"] for e in events if e["kind"] == "recorder_unheard"]
    assert any("not recorded" in d for d in unheard) and any("again" in d for d in unheard)
    # Neither the world nor the recorder heard the rest of the flood.
    r0_seen = net["commands_by_robot"]["r0"] + sum(net["commands_rejected_by_robot"]["r0"].values())
    assert r0_seen < sent and r0_cmds < sent, (r0_seen, r0_cmds, sent)
    assert quarantined < kinds.index(("agent_readmitted", "r0"))
    assert "Traceback" not in procs.log("world") + procs.log("recorder")


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_idle_connections_do_not_lock_the_logins_out(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    """150 TCP connections that never log in (zenoh's old backlog was 100, each held 10 s):
    a valid login still opens within its 5 s connection timeout."""
    profile = profile_in(tmp_path)
    endpoint = profile.endpoint("127.0.0.1", free_port)
    start_world(procs, profile, endpoint, tmp_path / "world.json", "--mode", "realtime",
                "--wait-agents", "0")  # fmt: skip
    assert stepping(procs), procs.log("world")
    sockets = idle_connections(free_port, 150)
    try:
        assert len(sockets) == 150
        with zenoh.open(login(profile, endpoint, "agent-r1", 5000)) as session:
            assert session.zid()
    finally:
        for sock in sockets:
            sock.close()


def test_record_under_a_login_needs_its_world(tmp_path: Path) -> None:
    """The secure profile allows a recorder `pursuit/WORLD/**` only: without --world it would
    record nothing at all. It refuses to start instead."""
    profile = profile_in(tmp_path)
    proc = subprocess.run(
        pursuit_argv("record", "--out", str(tmp_path / "x.mcap"), "--connect",
                     "tcp/127.0.0.1:9", "--zenoh-config", str(profile.configs["recorder"])),
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "--world" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.mcap").exists()
