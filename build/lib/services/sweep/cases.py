"""From a sweep file to its cases: every draw × every grid combination × every list entry,
each turned into one exact, validated scenario.

A case's `run_id` is a hash of what defines it (the base scenario or the generator's settings,
and its parameter values), so it names the same run in every expansion of the same file: that
is what `--resume` matches. Its scenario is kept as the YAML text `pursuit sim` reads.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from services.sweep.generator import generate
from services.sweep.parameters import ParameterError, apply_parameters
from services.sweep.sweep_file import Choice, Draws, Integers, Sweep, SweepError, Uniform
from sim_world.scenario import Scenario, ScenarioError, Waypoints, parse_scenario

RUN_ID_LENGTH = 12
"""Hex digits of the run id: 48 bits, no collision to expect below millions of runs."""


@dataclass(frozen=True)
class Case:
    """One run of a sweep. `columns` describe its scenario for the results table."""

    run_id: str
    index: int
    draw: int | None
    sweep: str
    params: dict[str, Any]
    scenario_yaml: str
    columns: dict[str, Any]


def expand(sweep: Sweep) -> list[Case]:
    """Every case of `sweep`, in a fixed order; raises `SweepError` for a case whose scenario
    is invalid (naming the case and the scenario's field) or for two identical cases."""
    spec = sweep.spec
    draws = _draw_values(spec.draws) if spec.draws is not None else [None]
    names = list(spec.grid)
    grid = [
        dict(zip(names, combo, strict=True)) for combo in itertools.product(*spec.grid.values())
    ]
    listed = spec.cases or [{}]
    origin = (
        {"scenario": sweep.base.model_dump(mode="json", by_alias=True)}
        if sweep.base is not None
        else {"generate": spec.generate.model_dump() if spec.generate else None}
    )
    cases: list[Case] = []
    seen: dict[str, int] = {}
    for d, drawn in enumerate(draws):
        for combo in grid:
            for entry in listed:
                params = {**spec.set, **(drawn or {}), **combo, **entry}
                index = len(cases)
                run_id = _run_id(origin, params)
                if run_id in seen:
                    raise SweepError(
                        sweep.source, f"case {index}", f"the same case as case {seen[run_id]}"
                    )
                seen[run_id] = index
                scenario = _scenario(sweep, params, f"{spec.name}-{run_id}", index)
                cases.append(
                    Case(
                        run_id=run_id,
                        index=index,
                        draw=d if drawn is not None else None,
                        sweep=spec.name,
                        params=params,
                        scenario_yaml=scenario_yaml(scenario),
                        columns=describe(scenario),
                    )
                )
    return cases


def _draw_values(draws: Draws) -> list[dict[str, Any]]:
    rng = np.random.default_rng(draws.seed)
    out = []
    for _ in range(draws.count):
        values: dict[str, Any] = {}
        for name, spec in draws.params.items():
            if isinstance(spec, Uniform):
                values[name] = float(rng.uniform(*spec.uniform))
            elif isinstance(spec, Integers):
                values[name] = int(rng.integers(*spec.integers))
            elif isinstance(spec, Choice):
                values[name] = spec.choice[int(rng.integers(len(spec.choice)))]
        out.append(values)
    return out


def _run_id(origin: dict[str, Any], params: dict[str, Any]) -> str:
    text = json.dumps({**origin, "params": params}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]


def _scenario(sweep: Sweep, params: dict[str, Any], name: str, index: int) -> Scenario:
    where = f"case {index} ({_short(params)})"
    try:
        if sweep.spec.generate is not None:
            doc = generate(sweep.spec.generate, params, name)
        elif sweep.base is not None:
            doc = sweep.base.model_dump(mode="json", by_alias=True, exclude_none=True)
            doc["name"] = name
        else:
            raise SweepError(sweep.source, "scenario", "no base scenario and no generate:")
        apply_parameters(doc, params)
        return parse_scenario(doc, where)
    except ParameterError as exc:
        raise SweepError(sweep.source, where, str(exc)) from None
    except ScenarioError as exc:
        raise SweepError(sweep.source, f"{where}: {exc.field}", exc.problem) from None


def _short(params: dict[str, Any]) -> str:
    def show(v: Any) -> str:
        return (
            f"{v:.4g}" if isinstance(v, float) else json.dumps(v) if isinstance(v, dict) else str(v)
        )

    return ", ".join(f"{k}={show(v)}" for k, v in params.items())


def scenario_yaml(scenario: Scenario) -> str:
    """The scenario as a YAML file that `pursuit sim` reads back to the same scenario (PyYAML
    writes floats exactly: repr, with a '.0' where YAML needs one)."""
    doc = scenario.model_dump(mode="json", by_alias=True, exclude_none=True)
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


def describe(scenario: Scenario) -> dict[str, Any]:
    """The columns that say what a run was: its law and α₀ (None when the robots differ), speeds
    (m/s), the goal's motion, counts, the first robot's start range (m) and whether its α₀ leads
    the goal."""
    robots = scenario.robots
    laws = {r.law for r in robots}
    alphas = {r.alpha for r in robots}
    motion = scenario.goal.motion
    v_goal = float(motion.speed)
    v_robot = float(robots[0].speed)
    gx, gy = scenario.goal.start
    rx, ry = robots[0].xy
    return {
        "law": laws.pop() if len(laws) == 1 else "mixed",
        "alpha": alphas.pop() if len(alphas) == 1 else None,
        "robot_speed": v_robot,
        "goal_speed": v_goal,
        "speed_ratio": v_robot / v_goal if v_goal > 0.0 else None,
        "goal_motion": motion.kind,
        "alpha_lead": alpha_lead(scenario),
        "n_robots": len(robots),
        "n_obstacles": len(scenario.obstacles),
        "start_range": math.hypot(gx - rx, gy - ry),
        "seed": scenario.seed,
    }


def alpha_lead(scenario: Scenario) -> str | None:
    """'lead' when the first robot's α₀ turns it towards the side the goal is moving to, 'lag'
    when away, None without a deviation or a moving goal.

    With λ₀ the initial line of sight and θ_G the goal's heading, the goal crosses the line of
    sight counter-clockwise when sin(θ_G − λ₀) > 0 (eq. 11: r λ̇ = v_G sin α_G at the start);
    α₀ > 0 turns the robot counter-clockwise from the line of sight, so it leads the goal when
    α₀ and sin(θ_G − λ₀) have the same sign. In the paper's scenario 2 from (−50, −50) this is
    +π/15, from (5, 5) in scenario 1 it is −π/15: the faster ones in both."""
    robot = scenario.robots[0]
    motion = scenario.goal.motion
    if robot.law != "dpgl" or robot.alpha == 0.0 or motion.speed <= 0.0:
        return None
    if isinstance(motion, Waypoints):
        return None
    gx, gy = scenario.goal.start
    los = math.atan2(gy - robot.xy[1], gx - robot.xy[0])
    crossing = math.sin(motion.heading - los)
    if crossing == 0.0:
        return None
    return "lead" if (robot.alpha > 0.0) == (crossing > 0.0) else "lag"
