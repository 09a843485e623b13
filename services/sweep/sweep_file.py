"""Sweep files: which scenario to start from and which parameters to vary (docs/SWEEPS.md).

```yaml
name: paper-claims
scenario: ../scenarios/paper-s2.yaml   # a base scenario (relative to this file), or
generate: {start_distance: 20}         # the generator (services/sweep/generator.py)
set: {max_time: 300}                   # every case
grid: {speed_ratio: [1.25, 1.5, 2.0]}  # every combination of these values
list:                                  # these cases (crossed with the grid)
  - {law: vpgl}
  - {law: dpgl, alpha: 0.2094}
draws:                                 # N seeded random draws (crossed with both)
  count: 100
  seed: 1
  params: {goal_heading: {uniform: [-3.1416, 3.1416]}, goal_motion: {choice: [straight, circle]}}
```

Every value is checked against its parameter (`parameters.py`) when the file is read, and a
broken file raises `SweepError` with one line "<file>: <field>: <problem>".
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pursuit_msgs.errors import NO_SUCH_FILE
from services.sweep.generator import GenerateSpec
from services.sweep.parameters import BY_NAME, GENERATOR_PARAMETERS
from sim_world.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    read_yaml,
    validation_problem,
)

SWEEP_NAME_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"
MAX_CASES = 1_000_000


class SweepError(ScenarioError):
    """A sweep file that cannot be used: one line "<file>: <field>: <problem>"."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Uniform(_Model):
    uniform: tuple[float, float] = Field(description="[low, high)")

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not self.uniform[0] <= self.uniform[1]:
            raise ValueError("uniform: need low <= high")
        return self


class Integers(_Model):
    integers: tuple[int, int] = Field(description="[low, high), integers")

    @model_validator(mode="after")
    def _ordered(self) -> Integers:
        if not self.integers[0] < self.integers[1]:
            raise ValueError("integers: need low < high")
        return self


class Choice(_Model):
    choice: list[Any] = Field(min_length=1)


DrawSpec = Uniform | Integers | Choice


class Draws(_Model):
    count: Annotated[int, Field(ge=1, le=MAX_CASES)]
    seed: Annotated[int, Field(ge=0)] = 0
    params: dict[str, DrawSpec] = Field(min_length=1)


class SweepFile(_Model):
    name: Annotated[str, Field(pattern=SWEEP_NAME_PATTERN)]
    description: str | None = None
    scenario: str | None = Field(None, description="base scenario file, relative to this file")
    generate: GenerateSpec | None = None
    set: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)
    cases: list[dict[str, Any]] = Field(default_factory=list, alias="list")
    draws: Draws | None = None

    @model_validator(mode="after")
    def _one_base(self) -> SweepFile:
        if (self.scenario is None) == (self.generate is None):
            raise ValueError("scenario: give exactly one of scenario: and generate:")
        return self


class Sweep(BaseModel):
    """A checked sweep file, its base scenario loaded (None with the generator)."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    source: str
    spec: SweepFile
    base: Scenario | None


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; raises `SweepError`."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepError(source, "", NO_SUCH_FILE) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(source, "", f"cannot read: {exc}") from None
    try:
        data = read_yaml(text, source)
    except ScenarioError as exc:
        raise SweepError(source, exc.field, exc.problem) from None
    if not isinstance(data, dict):
        raise SweepError(source, "", "top level must be a mapping")
    try:
        spec = SweepFile.model_validate(data)
    except ValidationError as exc:
        field, problem = validation_problem(exc)
        raise SweepError(source, field, problem) from None
    _check_values(spec, source)
    base = None
    if spec.scenario is not None:
        try:
            base = load_scenario(Path(path).parent / spec.scenario)
        except ScenarioError as exc:
            raise SweepError(source, "scenario", str(exc)) from None
    return Sweep(source=source, spec=spec, base=base)


def _check_values(spec: SweepFile, source: str) -> None:
    """Every parameter known, every value valid for it, no parameter varied twice."""

    def known(where: str, name: str) -> None:
        if name not in BY_NAME:
            names = ", ".join(sorted(BY_NAME))
            raise SweepError(source, where, f"unknown parameter {name!r} (known: {names})")
        if name in GENERATOR_PARAMETERS and spec.generate is None:
            raise SweepError(source, where, f"{name} needs generate: instead of scenario:")

    def check(where: str, name: str, value: Any) -> None:
        known(where, name)
        parameter = BY_NAME[name]
        try:
            parameter.values.validate_python(value)
        except ValidationError as exc:
            field, problem = validation_problem(exc)
            sub = "" if field == "(top level)" else f".{field}"
            raise SweepError(source, where + sub, problem) from None

    for name, value in spec.set.items():
        check(f"set.{name}", name, value)
    for name, values in spec.grid.items():
        known(f"grid.{name}", name)
        for k, value in enumerate(values):
            check(f"grid.{name}.{k}", name, value)
    for k, case in enumerate(spec.cases):
        for name, value in case.items():
            check(f"list.{k}.{name}", name, value)
            if name in spec.grid:
                raise SweepError(source, f"list.{k}.{name}", "also varied in grid:")
    if spec.draws is not None:
        for name, draw in spec.draws.params.items():
            where = f"draws.params.{name}"
            known(where, name)
            for value in _draw_examples(draw):
                check(where, name, value)
            if name in spec.grid or any(name in case for case in spec.cases):
                raise SweepError(source, where, "also varied in grid: or list:")
    count = max(1, len(spec.cases)) * (spec.draws.count if spec.draws else 1)
    for values in spec.grid.values():
        count *= len(values)
    if count > MAX_CASES:
        raise SweepError(source, "grid", f"{count} cases (at most {MAX_CASES})")


def _draw_examples(draw: DrawSpec) -> list[Any]:
    """Values that stand for every draw of `draw` when checking it."""
    if isinstance(draw, Uniform):
        return list(draw.uniform)
    if isinstance(draw, Integers):
        return [draw.integers[0], draw.integers[1] - 1]
    return list(draw.choice)
