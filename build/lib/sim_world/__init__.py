"""The simulated world (no networking): scenario files, goal maneuvers, the pymunk world.

- `sim_world.scenario`: `load_scenario(path, seed=None)`, `parse_scenario(data, source)`,
  the frozen pydantic `Scenario` (its `robots` resolved, swarm expanded), `ScenarioError`.
- `sim_world.maneuvers`: the goal's motion models, `make_maneuver(motion, rng, bounds)`.
- `sim_world.world`: `World(scenario, seed=None)`, stepped with exact unicycle kinematics.

Import the submodules directly; this package module stays light (no pymunk import).
"""
