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

# set when MUJOCO_GL held a value MuJoCo refuses at import (`MUJOCO_GL=bogus`): the value, for the one line that a
# request to render gives (blinddex.render.check_gl); children (the render subprocess) inherit it
INVALID_MUJOCO_GL = "BLINDDEX_INVALID_MUJOCO_GL"


def _disable_an_invalid_mujoco_gl() -> None:
    """MuJoCo raises at import on an unknown MUJOCO_GL, and torchrl imports it: a training without videos would
    end in a traceback. An unknown value is replaced by `disable` (MuJoCo without OpenGL), and remembered in
    `INVALID_MUJOCO_GL`, so that only rendering refuses it. The values are MuJoCo's (rendering/classic)."""
    import os
    import platform

    value = os.environ.get("MUJOCO_GL")
    if value is None:
        return
    valid = {"disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1", "glfw", ""}
    valid |= {"Linux": {"glx", "egl", "osmesa"}, "Windows": {"wgl"}, "Darwin": {"cgl"}}.get(platform.system(), set())
    if value.lower().strip() not in valid:
        os.environ[INVALID_MUJOCO_GL] = value
        os.environ["MUJOCO_GL"] = "disable"


_disable_an_invalid_mujoco_gl()  # before anything imports mujoco: every entry point imports this package first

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
