"""The flood quarantine: the budget rule, its back-off, the key expressions that leave a robot's
cmd key unheard, and the lockstep loop over a fake port with one agent flooding."""

from __future__ import annotations

import time
from pathlib import Path

import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_msgs import keys
from services.runtime.signals import StopFlag
from services.world.quarantine import EARLY, PER_OBSERVATION, SLACK, WINDOW_S, Quarantine
from sim_world.scenario import load_scenario
from sim_world.world import World
from tests.support.world_port import FakePort, runner_for

DATA = Path(__file__).resolve().parents[2] / "data"
W = keys.DEFAULT_WORLD

ids = st.text(alphabet="abr019_-", min_size=1, max_size=4)


@settings(max_examples=200, deadline=None)
@given(st.sets(ids, min_size=1, max_size=30), st.data())
def test_the_key_expressions_hear_every_robot_but_the_quarantined_ones(
    robots: set[str], data: st.DataObject
) -> None:
    excluded = data.draw(st.sets(st.sampled_from(sorted(robots)), max_size=len(robots)))
    exprs = [zenoh.KeyExpr(e) for e in keys.cmd_keys_except(W, robots, excluded)]
    for rid in robots:
        key = zenoh.KeyExpr(keys.cmd_key(W, rid))
        heard = any(e.intersects(key) for e in exprs)
        assert heard == (rid not in excluded), (rid, excluded, [str(e) for e in exprs])
    for e in exprs:  # none reaches beyond the cmd keys
        assert not e.intersects(zenoh.KeyExpr(keys.obs_key(W, "r1")))


def test_a_thousand_robots_with_one_quarantined_take_a_few_subscribers() -> None:
    robots = [f"d{i}" for i in range(1000)]
    assert len(keys.cmd_keys_except(W, robots, {"d5"})) == 19
    assert keys.cmd_keys_except(W, robots, set()) == [keys.all_cmd_keys(W)]


def test_the_recorders_key_expressions_leave_out_only_what_the_quarantined_agent_puts() -> None:
    exprs = [zenoh.KeyExpr(e) for e in keys.everything_except_robots(W, ["r0", "r1"], {"r0"})]

    def heard(key: str) -> bool:
        return any(e.intersects(zenoh.KeyExpr(key)) for e in exprs)

    assert not heard(keys.cmd_key(W, "r0")) and not heard(keys.status_key(W, "r0"))
    for key in (
        keys.cmd_key(W, "r1"),
        keys.status_key(W, "r1"),
        keys.obs_key(W, "r0"),
        keys.map_key(W),
        keys.state_key(W),
        keys.events_key(W),
        keys.scene_key(W),
        keys.agent_token_key(W, "r0", "x"),
        keys.alive_key(W, "recorder", "x"),
    ):
        assert heard(key), key


def test_over_budget_is_quarantined_with_a_doubling_probation_and_readmitted_after() -> None:
    q = Quarantine(["a", "b"], window_s=1.0, probation_s=2.0)
    obs = {"a": 0, "b": 0}
    cmds = {"a": 0, "b": 0}
    assert q.judge(cmds, obs, 0.0) == ([], [])
    # Half a window: a over its budget so far (4 x 50 + 25) but under twice it: not yet.
    assert q.judge({"a": 400, "b": 50}, {"a": 50, "b": 50}, 0.5) == ([], [])
    # One second: 100 observations each; b answers each once, a sends 5000.
    obs = {"a": 100, "b": 100}
    cmds = {"a": 5000, "b": 100}
    verdicts, back = q.judge(cmds, obs, 1.0)
    assert [v.robot_id for v in verdicts] == ["a"] and back == []
    assert verdicts[0].budget == PER_OBSERVATION * 100 + SLACK
    assert verdicts[0].probation_s == 2.0 and "flood" in verdicts[0].detail()
    assert q.quarantined == {"a"}
    assert q.probes_due(2.9) == []
    assert q.probes_due(3.0) == ["a"] and q.quarantined == frozenset()
    # The probe: a floods again within the window, so it is back, for twice as long.
    obs = {"a": 300, "b": 300}
    cmds = {"a": 9000, "b": 300}
    verdicts, back = q.judge(cmds, obs, 3.1)
    assert [(v.robot_id, v.probation_s) for v in verdicts] == [("a", 4.0)] and back == []
    assert q.probes_due(7.1) == ["a"]
    # The next probe: a sends what it may; readmitted at the end of the window.
    obs = {"a": 500, "b": 500}
    cmds = {"a": 9100, "b": 500}
    assert q.judge(cmds, obs, 8.2) == ([], ["a"])
    assert q.times == {"a": 2}


def test_a_flood_is_quarantined_before_its_window_ends() -> None:
    q = Quarantine(["a", "b"], window_s=1.0, probation_s=2.0)
    q.judge({"a": 0, "b": 0}, {"a": 0, "b": 0}, 0.0)
    # A quarter of a window: 25 observations each; a has sent 20 000/s, b one per observation.
    verdicts, back = q.judge({"a": 5000, "b": 25}, {"a": 25, "b": 25}, 0.25)
    assert [v.robot_id for v in verdicts] == ["a"] and back == []
    assert verdicts[0].early and verdicts[0].budget == PER_OBSERVATION * 25 + SLACK
    assert f"over {EARLY:g} x budget 125 so far" in verdicts[0].detail()
    assert q.quarantined == {"a"}
    # The window goes on to its end: b within its budget, a not judged twice.
    assert q.judge({"a": 9000, "b": 100}, {"a": 100, "b": 100}, 1.0) == ([], [])
    assert q.times == {"a": 1} and q.probes_due(2.25) == ["a"]


def test_a_burst_of_late_answers_early_in_a_window_is_not_a_flood() -> None:
    """An honest agent's answers that queued in a stall arrive at once: what the end of the
    window allows, the early verdict allows too."""
    q = Quarantine(["a"], window_s=1.0)
    q.judge({"a": 0}, {"a": 0}, 0.0)
    burst = int(EARLY * SLACK)  # answers to observations put before the window, and one
    assert q.judge({"a": burst}, {"a": 1}, 0.1) == ([], [])
    assert q.judge({"a": burst + 10}, {"a": 11}, 1.0) == ([], [])
    assert q.quarantined == frozenset()


def test_honest_answers_to_every_observation_and_resend_stay_within_budget() -> None:
    q = Quarantine(["a"])
    q.judge({"a": 0}, {"a": 0}, 0.0)
    # one per observation, every observation answered twice (a re-sent one), and a burst
    assert q.judge({"a": 2 * 10 + SLACK}, {"a": 10}, 1.0) == ([], [])
    assert q.quarantined == frozenset()


def test_a_robot_that_starts_flooding_later_is_caught_and_windows_end_on_time() -> None:
    """Only robots heard on their own keys are looked at: one first heard in a later window
    is held against the observations put to it in that window."""
    q = Quarantine(["a", "b"])
    assert q.window_over(0.0)  # nothing judged yet
    q.judge({}, {"a": 0, "b": 0}, 0.0)
    assert not q.window_over(0.2) and q.window_over(WINDOW_S)
    assert q.judge({}, {"a": 10, "b": 10}, WINDOW_S) == ([], [])
    over = int(PER_OBSERVATION * 10) + SLACK + 1  # 10 observations put to b in the window
    verdicts, _ = q.judge({"b": over}, {"a": 20, "b": 20}, 2 * WINDOW_S)
    assert [v.robot_id for v in verdicts] == ["b"] and q.quarantined == frozenset({"b"})


def test_lockstep_with_one_agent_flooding_quarantines_it_and_no_other_command_is_lost() -> None:
    world = World(load_scenario(DATA / "e2e-small.yaml"))
    port = FakePort(world, [], hostile_at=-1)
    runner = runner_for(world, port, timeout=0.5)
    flooder = world.robot_ids[0]
    port.floods[flooder] = 500
    runner.wait_for_agents(StopFlag())
    started = time.monotonic()
    while time.monotonic() - started < 1.6 and not world.done:
        runner.publish_tick()
        while runner.unanswered():
            runner.take_inputs(0.05, len(runner.unanswered()))
        v, w, notices = runner.gate.velocities(time.monotonic(), require_tick=world.tick)
        runner.notices(notices)
        runner._step(v, w)
    kinds = [(e.kind, e.robot_id) for e in port.events]
    assert ("agent_quarantined", flooder) in kinds, kinds
    assert port.unheard == {flooder}
    assert runner.quarantine.times == {flooder: 1}
    stopped = [e for e in port.events if e.kind == "robot_stopped" and e.robot_id == flooder]
    assert stopped and "quarantined" in stopped[-1].detail
    assert world.robot_velocities()[0].tolist() == [0.0, 0.0]
    rejected = runner.gate.rejected_by_robot()
    assert set(rejected) <= {flooder}, rejected
    summary = runner.network_summary()
    assert summary["agents_quarantined"] == {flooder: 1}
    # Every observation of the others was answered and taken (none of theirs dropped).
    published = summary["ticks_published"]
    for i, rid in enumerate(world.robot_ids[1:], start=1):
        assert runner.gate.accepted_by_robot[i] >= published - 1, (rid, published)
