"""The values live in conf/, the schemas only declare: every schema field that each yaml file of its group sets
is MISSING in the schema (so a value is never written twice, and a key the yaml forgets is an error, not a
silent default)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import yaml

from blinddex.config import CONF_DIR

# dataclasses that code also builds directly from a subset of the yaml (they keep their defaults)
BUILT_DIRECTLY = {"BoardCfg"}


def _yaml(path: Path) -> dict:
    data = yaml.safe_load(path.read_text()) or {}
    data.pop("defaults", None)
    return data


def _inherited(schema, skip: tuple[type, ...]) -> set[str]:
    """Field names `schema` takes from a base in `skip` or from a class built directly (judged there)."""
    names: set[str] = set()
    for base in schema.__mro__[1:]:
        if dataclasses.is_dataclass(base) and (base in skip or base.__name__ in BUILT_DIRECTLY):
            names |= {f.name for f in dataclasses.fields(base)}
    return names


def set_twice(schema, docs: list[dict], prefix: str = "", skip: tuple[type, ...] = ()) -> list[str]:
    """Fields of `schema` with a default although every one of `docs` sets them (nested dataclasses followed);
    fields inherited from a class in `skip` are left to that class's own check."""
    out = []
    inherited = _inherited(schema, skip)
    for f in dataclasses.fields(schema):
        if f.name in inherited:
            continue
        values = [d.get(f.name, KeyError) if isinstance(d, dict) else KeyError for d in docs]
        if f.default_factory is not dataclasses.MISSING:
            made = f.default_factory()
            if dataclasses.is_dataclass(made):
                if all(v is not KeyError for v in values) and type(made).__name__ not in BUILT_DIRECTLY:
                    out += set_twice(type(made), values, f"{prefix}{f.name}.")
                continue
        if all(v is not KeyError for v in values) and f.default != "???":
            out.append(f"{schema.__name__}.{prefix}{f.name}")
    return out


def test_no_schema_default_repeats_a_value_every_yaml_of_its_group_sets():
    import blinddex.config.schema as s
    from blinddex.envs.registry import all_tasks

    groups = {s.TrainCfg: [CONF_DIR / "train.yaml"], s.EvaluateCfg: [CONF_DIR / "evaluate.yaml"]}
    for schema, group in ((s.VariantCfg, "variant"), (s.RobotCfg, "robot"), (s.PpoCfg, "algo"), (s.LoggerCfg, "logger")):
        groups[schema] = sorted((CONF_DIR / group).glob("*.yaml"))
    from blinddex.envs.task import TaskCfg

    tasks = all_tasks()
    groups[TaskCfg] = [CONF_DIR / "task" / f"{name}.yaml" for name in tasks]  # what every task's yaml sets
    for name, task in tasks.items():
        groups[task.Config] = [CONF_DIR / "task" / f"{name}.yaml"]
    found = [f for schema, files in groups.items()
             for f in set_twice(schema, [_yaml(p) for p in files], skip=(TaskCfg,) if schema is not TaskCfg else ())]
    assert not found, f"set in the yaml files and defaulted in the schema (make them MISSING): {found}"


def test_the_check_sees_a_default_that_repeats_the_yaml():
    @dataclasses.dataclass
    class Inner:
        a: int = 1

    @dataclasses.dataclass
    class Outer:
        b: str = "???"
        inner: Inner = dataclasses.field(default_factory=Inner)

    assert set_twice(Outer, [{"b": "x", "inner": {"a": 2}}]) == ["Inner.inner.a"]
    assert set_twice(Outer, [{"b": "x"}]) == []
