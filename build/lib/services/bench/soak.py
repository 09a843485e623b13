"""Soak run: a real-time world with many agent processes, some killed and restarted at random,
for N minutes; prints each process's memory growth, the recorder's drops and the world's
tick overruns.

    .venv/bin/python -m services.bench.soak --minutes 10 --agents 50
    .venv/bin/python -m services.bench.soak --minutes 1 --agents 20 --kill-every 5

The goal runs straight away from robots slower than it, so the run never ends by a capture
and every process lives the whole time (but the killed ones). Everything runs on 127.0.0.1
with multicast off, as the project's processes always do; every child is stopped at the end,
also on Ctrl-C or an error.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from services.bench.process_stats import rss_kib  # noqa: E402
from services.runtime.children import Child, Children, pursuit_argv  # noqa: E402
from services.runtime.zenoh_config import free_tcp_port, loopback_endpoint  # noqa: E402
from sim_world.scenario import load_scenario  # noqa: E402

WARM_UP_S = 10.0
"""wall s before the first memory sample (imports, first allocations)"""


def scenario_text(agents: int, seed: int) -> str:
    return f"""# soak: a goal running away from {agents} slower robots: no capture, ever
name: soak
dt: 0.01
capture_radius: 0.5
seed: {seed}
end: {{on: first_capture, max_time: 1000000}}
goal:
  start: [0, 0]
  motion: {{kind: straight, speed: 1.0, heading: 1.5707963}}
swarm:
  - {{count: {agents}, placement: {{kind: ring, center: [0, -30], radius: 20}}, speed: 0.8,
     law: vpgl, id_prefix: s}}
sensing: {{range: 10, noise_std: 0.0}}
"""


class Soak:
    def __init__(self, args: argparse.Namespace, children: Children, work: Path) -> None:
        self.args = args
        self.children = children
        self.work = work
        self.endpoint = loopback_endpoint(free_tcp_port())
        self.rng = random.Random(args.seed)
        scenario = work / "soak.yaml"
        scenario.write_text(scenario_text(args.agents, args.seed))
        self.scenario = scenario
        self.ids = [r.id for r in load_scenario(scenario).robots]
        k = args.per_process
        self.groups = [self.ids[i : i + k] for i in range(0, len(self.ids), k)]
        self.agents: dict[int, Child] = {}
        self.kills = 0
        self.first_rss: dict[str, int] = {}
        self.killed_groups: set[int] = set()

    def start(self, name: str, *argv: str, stop_signal: int = signal.SIGTERM) -> Child:
        log = (self.work / f"{name}.log").open("ab")
        try:
            return self.children.start(name, pursuit_argv(*argv), stdout=log, stderr=log,
                                       cwd=REPO, stop_signal=stop_signal)  # fmt: skip
        finally:
            log.close()

    def start_agent(self, g: int) -> None:
        group = self.groups[g]
        common = ("--connect", self.endpoint, "--quiet")
        if len(group) == 1:
            child = self.start(f"agent-{g}", "agent", "--robot", group[0], *common)
        else:
            child = self.start(f"agent-{g}", "agents", "--robots", ",".join(group), *common)
        self.agents[g] = child

    def run(self) -> dict[str, object]:
        args, work, scenario = self.args, self.work, self.scenario
        duration = args.minutes * 60.0
        world = self.start(
            "world", "world", str(scenario), "--mode", "realtime", "--rate", str(args.rate),
            "--listen", self.endpoint, "--wait-agents", "120", "--expect", "recorder",
            "--duration", str(duration), "--summary", str(work / "world.json"),
            stop_signal=signal.SIGINT,
        )  # fmt: skip
        recorder = self.start("recorder", "record", "--out", str(work / "soak.mcap"),
                              "--connect", self.endpoint, "--world", "default",
                              stop_signal=signal.SIGINT)  # fmt: skip
        for g in range(len(self.groups)):
            self.start_agent(g)
        print(f"soak: {args.agents} robots in {len(self.groups)} agent processes, "
              f"{args.minutes} min at {args.rate} Hz; logs in {work}", flush=True)  # fmt: skip
        while world.poll() is None and " tick " not in self.log_of("world"):
            time.sleep(0.2)  # the world waits for every agent before it steps
        started = time.monotonic()
        print(f"soak: stepping; first memory sample in {WARM_UP_S:.0f} s", flush=True)
        next_kill = started + WARM_UP_S + self.rng.expovariate(1.0 / args.kill_every)
        next_sample = started + WARM_UP_S
        last_rss: dict[str, int] = {}
        while world.poll() is None:
            now = time.monotonic()
            if now >= next_sample:
                current = self.sample(world, recorder)
                if not self.first_rss:
                    self.first_rss = current
                last_rss.update(current)  # the newest value of every process still alive
                next_sample = now + 2.0
            if self.first_rss and now >= next_kill:
                self.kill_one()
                next_kill = now + self.rng.expovariate(1.0 / args.kill_every)
            time.sleep(0.1)
        self.children.stop(list(self.agents.values()))
        self.children.stop([recorder], grace=20.0)
        return self.report(last_rss)

    def log_of(self, name: str) -> str:
        path = self.work / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def kill_one(self) -> None:
        g = self.rng.randrange(len(self.groups))
        child = self.agents[g]
        child.signal_group(signal.SIGKILL)
        child.popen.wait(timeout=5)
        self.kills += 1
        self.killed_groups.add(g)
        time.sleep(self.rng.uniform(0.2, 2.0))
        self.start_agent(g)

    def sample(self, world: Child, recorder: Child) -> dict[str, int]:
        out = {}
        for name, child in [("world", world), ("recorder", recorder),
                            *((f"agent-{g}", c) for g, c in self.agents.items())]:  # fmt: skip
            value = rss_kib(child.pid)
            if value is not None:
                out[f"{name}:{child.pid}"] = value
        return out

    def report(self, last: dict[str, int]) -> dict[str, object]:
        growth = {k: last[k] - v for k, v in self.first_rss.items() if k in last}
        spared = {f"agent-{g}" for g in range(len(self.groups)) if g not in self.killed_groups}
        agents = [v for k, v in growth.items() if k.split(":")[0] in spared]
        summary = json.loads((self.work / "world.json").read_text())
        net = summary["network"]
        rec_log = (self.work / "recorder.log").read_text(errors="replace")
        drops = re.findall(r"(\d+) dropped", rec_log)
        messages = re.findall(r"(\d+) messages \(", rec_log)
        return {
            "minutes": self.args.minutes,
            "robots": self.args.agents,
            "agent_processes": len(self.groups),
            "agent_kills": self.kills,
            "rss_growth_kib": {
                "world": next((v for k, v in growth.items() if k.startswith("world:")), None),
                "recorder": next((v for k, v in growth.items() if k.startswith("recorder:")), None),
                "agents_never_killed": {
                    "n": len(agents),
                    "min": min(agents, default=None),
                    "median": statistics.median(agents) if agents else None,
                    "max": max(agents, default=None),
                },
            },
            "rss_kib_at_end": {
                "world": next((v for k, v in last.items() if k.startswith("world:")), None),
                "recorder": next((v for k, v in last.items() if k.startswith("recorder:")), None),
            },
            "recorder_messages": int(messages[-1]) if messages else None,
            "recorder_dropped": int(drops[-1]) if drops else None,
            "world_ticks": net.get("realtime_ticks"),
            "world_ticks_all_in_time": net.get("realtime_ticks_all_in_time"),
            "world_overruns": net.get("realtime_overruns"),
            "agents_lost": net.get("agents_lost"),
            "commands_rejected": net.get("commands_rejected"),
            "loop_latency_ms": net.get("loop_latency_ms"),
            "sim_time": summary.get("sim_time"),
            "wall_time": summary.get("wall_time"),
        }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--agents", type=int, default=50, help="robots, one agent each")
    parser.add_argument("--per-process", type=int, default=1, metavar="K",
                        help="robots per agent process (K > 1: agent hosts)")  # fmt: skip
    parser.add_argument("--rate", type=float, default=20.0, help="control rate, Hz")
    parser.add_argument("--kill-every", type=float, default=10.0, metavar="S",
                        help="mean wall s between two agent kills")  # fmt: skip
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, help="keep logs and the MCAP here")
    args = parser.parse_args(argv)
    work = args.out or Path(tempfile.mkdtemp(prefix="pursuit-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    with Children(grace=5.0) as children:
        try:
            result = Soak(args, children, work).run()
        except KeyboardInterrupt:
            print("soak: interrupted", file=sys.stderr)
            return 130
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
