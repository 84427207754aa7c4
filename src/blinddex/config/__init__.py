"""Configuration: where the yaml files live, their schemas, and the command line of the Hydra entry points.

- `blinddex.config.schema`     the dataclasses behind conf/ (stored in Hydra's ConfigStore on import) and the
                                checks of a composed config (`validated`);
- `blinddex.config.overrides`  the train / evaluate command line checked before Hydra starts (`prepare_argv`);
- `blinddex.cli`               the argument parser of the other entry points.

This package imports neither of its modules until one of their names is asked for (`from blinddex.config import
validated`): the commands that only read run directories (tables, plot, sweep, figures) start without the
simulator and the learner, which the schemas pull in through the task registry.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

CONF_DIR = Path(__file__).resolve().parents[3] / "conf"

_SCHEMA = ("WarpCfg", "EnvCfg", "TrainLoopCfg", "CurriculumCfg", "EstimatorCfg", "EvalCfg", "DaggerCfg", "VariantCfg",
           "RobotCfg", "PpoCfg", "LoggerCfg", "TrainCfg", "EvaluateCfg", "register_schemas", "check_schema",
           "check_declared", "validated", "validated_evaluate", "check_writable_dir", "config_error_line", "Range",
           "OneOf", "Each", "Keys", "declared", "TASK_CHECKS", "MIN_EPISODE_STEPS")
_OVERRIDES = ("group_options", "GROUPS", "precheck_group_overrides", "expand_ranges",
              "job_overrides", "compose_config", "prepare_argv", "check_options", "INSPECT_FLAGS", "VALUE_FLAGS",
              "SWITCHES")
_HOME = {**{n: "schema" for n in _SCHEMA}, **{n: "overrides" for n in _OVERRIDES}}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CONF_DIR", *_HOME]
