"""The schemas behind the yaml files, and the checks of a composed config that a type cannot express.

Every yaml file in conf/ starts from a schema (a dataclass stored in Hydra's ConfigStore by `register_schemas`,
which runs when this module is imported), named in its defaults list as `/schema/<group>/<name>@_here_`: the
train config's top level, each task (`Task.Config`, defined by the task module), the variant, the robot, PPO,
the logger and the evaluate config. A key that a schema does not declare, in a yaml file or on the command line,
is an error naming it; the values and their documentation stay in the yaml files.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from blinddex.envs.registry import all_tasks, get_task
from blinddex.errors import ConfigError
from blinddex.slurm import register_resolvers

register_resolvers()  # the Slurm launcher's sizing (${blinddex_gpus:...}, ...)


# ---------------------------------------------------------------------------- schemas (values live in conf/)
@dataclass
class WarpCfg:
    device: str = MISSING
    nconmax: Optional[int] = MISSING
    njmax: Optional[int] = MISSING


@dataclass
class EnvCfg:
    num_envs: int = MISSING
    nthread: int = MISSING
    backend: str = MISSING
    warp: WarpCfg = field(default_factory=WarpCfg)


@dataclass
class TrainLoopCfg:
    iterations: int = MISSING
    checkpoint_every: int = MISSING
    torch_threads: int = MISSING
    max_diverged_frac: float = MISSING
    precision: str = MISSING
    video_every: int = MISSING
    video_seconds: float = MISSING


@dataclass
class CurriculumCfg:
    push_ramp_iterations: Optional[List[int]] = MISSING
    spawn_ramp_iterations: Optional[List[int]] = MISSING
    soft_terminations: Any = MISSING  # null or name -> entry (envs/soft_terminations.py)


@dataclass
class EstimatorCfg:
    hidden: List[int] = MISSING
    input_eps: float = MISSING
    target_eps: float = MISSING


@dataclass
class EvalCfg:
    enabled: bool = MISSING
    episodes: int = MISSING
    seed: int = MISSING
    max_envs: int = MISSING


@dataclass
class DaggerCfg:
    lr: float = 5e-4
    num_epochs: int = 5
    num_minibatches: int = 4
    max_grad_norm: float = 1.0
    beta_start: float = 1.0
    beta_decay_iterations: int = 50


@dataclass
class VariantCfg:
    name: str = MISSING
    label: str = MISSING  # the paper's name of the row (plots)
    policy_terms: List[str] = MISSING
    history: int = MISSING
    se_feedback: bool = MISSING
    learner: str = MISSING
    teacher_variant: Optional[str] = None
    dagger: Optional[DaggerCfg] = None
    variable_stiffness: bool = False
    stiffness_logit_init: float = 2.0  # +VS: the actor's initial mean gain logit (alpha = sigmoid(2) = 0.88)


@dataclass
class RobotCfg:
    name: str = MISSING
    mjcf: Optional[str] = None
    action_scale: float = 0.25
    decimation: int = 4
    self_collision: bool = True
    option: Dict[str, Any] = field(default_factory=dict)  # MuJoCo <option> attributes (checked by robot.py)
    floor_friction: float = 1.0
    max_qvel: float = 1000.0
    joints: List[Any] = MISSING
    default_pose: Dict[str, Any] = field(default_factory=dict)
    feet: List[str] = field(default_factory=list)
    fall_bodies: List[str] = field(default_factory=list)


@dataclass
class PpoCfg:
    name: str = MISSING
    steps_per_env: int = MISSING
    num_epochs: int = MISSING
    num_minibatches: int = MISSING
    gamma: float = MISSING
    lam: float = MISSING
    clip: float = MISSING
    entropy_coef: float = MISSING
    value_coef: float = MISSING
    max_grad_norm: float = MISSING
    lr: float = MISSING
    schedule: str = MISSING
    desired_kl: float = MISSING
    adaptive_from: int = MISSING
    min_lr: float = MISSING
    init_noise_std: Any = MISSING  # a number, or {body group or joint-name regex: std} (algos/ppo.py)
    critic_warmup_iterations: int = MISSING
    actor_hidden: List[int] = MISSING
    critic_hidden: List[int] = MISSING
    normalizer_eps: float = MISSING


@dataclass
class LoggerCfg:
    name: str = MISSING
    mode: Optional[str] = None
    project: Optional[str] = None
    entity: Optional[str] = None


@dataclass
class TrainCfg:
    seed: int = MISSING
    runs_root: str = MISSING
    run_dir: str = MISSING
    force: bool = MISSING
    teacher: Optional[str] = MISSING
    init_from: Optional[str] = MISSING  # warm start (algos/warmstart.py): run dir, checkpoint, prior file or prior
    init_from_parts: List[str] = MISSING
    device: str = MISSING
    env: EnvCfg = field(default_factory=EnvCfg)
    train: TrainLoopCfg = field(default_factory=TrainLoopCfg)
    curriculum: CurriculumCfg = field(default_factory=CurriculumCfg)
    estimator: EstimatorCfg = field(default_factory=EstimatorCfg)
    eval: EvalCfg = field(default_factory=EvalCfg)
    task: Any = None  # each group brings its own schema
    variant: Any = None
    robot: Any = None
    algo: Any = None
    logger: Any = None


@dataclass
class EvaluateCfg:
    run: str = MISSING
    checkpoint: Optional[str] = MISSING
    episodes: int = MISSING
    seed: int = MISSING
    max_envs: int = MISSING
    nthread: int = MISSING
    out: Optional[str] = MISSING


@cache
def register_schemas() -> None:
    """Store every schema in Hydra's ConfigStore (the yaml files name them in their defaults lists)."""
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainCfg)
    cs.store(name="evaluate_schema", node=EvaluateCfg)
    cs.store(group="schema/variant", name="variant", node=VariantCfg)
    cs.store(group="schema/robot", name="robot", node=RobotCfg)
    cs.store(group="schema/algo", name="ppo", node=PpoCfg)
    cs.store(group="schema/logger", name="logger", node=LoggerCfg)
    for name, task in all_tasks().items():
        cs.store(group="schema/task", name=name, node=task.Config)


register_schemas()


# ---------------------------------------------------------------------------- values a type cannot check
COUNTS = ("env.num_envs", "train.iterations", "train.checkpoint_every", "eval.episodes", "eval.max_envs",
          "algo.steps_per_env", "algo.num_epochs", "algo.num_minibatches", "algo.adaptive_from")
NON_NEGATIVE = ("seed", "env.nthread", "train.torch_threads", "eval.seed", "train.video_every",
                "algo.critic_warmup_iterations")
FRACTIONS = ("train.max_diverged_frac",)
EVALUATE_COUNTS, EVALUATE_NON_NEGATIVE = ("episodes", "max_envs"), ("seed", "nthread")


def _get(cfg: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        cfg = cfg[part]
    return cfg


def check_schema(cfg: dict[str, Any]) -> None:
    """Every key of a composed train config is declared by its schema (keys added with `+key=value` on the
    command line included, which Hydra lets through), and every value has the declared type."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    parts = {"task": get_task(cfg["task"]["name"]).Config, "variant": VariantCfg, "robot": RobotCfg,
             "algo": PpoCfg, "logger": LoggerCfg}
    checks = [("", TrainCfg, {k: v for k, v in cfg.items() if k not in parts})]
    checks += [(f"{key}.", schema, cfg[key]) for key, schema in parts.items()]
    for prefix, schema, values in checks:
        try:
            OmegaConf.merge(OmegaConf.structured(schema), values)
        except OmegaConfBaseException as exc:
            raise ConfigError(" ".join(config_error_line(exc, prefix).split())) from None


def check_ranges(cfg: dict[str, Any], counts=(), non_negative=(), fractions=()) -> None:
    """Counts >= 1, seeds and thread counts >= 0, fractions in [0, 1]: one error naming the key otherwise."""
    for key in counts:
        if _get(cfg, key) < 1:
            raise ConfigError(f"{key}={_get(cfg, key)} is not allowed: it counts, so it must be >= 1")
    for key in non_negative:
        if _get(cfg, key) < 0:
            raise ConfigError(f"{key}={_get(cfg, key)} is not allowed: it must be >= 0")
    for key in fractions:
        if not 0.0 <= _get(cfg, key) <= 1.0:
            raise ConfigError(f"{key}={_get(cfg, key)} is not allowed: it is a fraction, in [0, 1]")


def validated(cfg: dict[str, Any]) -> dict[str, Any]:
    """The composed train config, if every key is declared (`check_schema`), its values are in range
    (`check_ranges`) and the task supports the variant."""
    from blinddex.envs.registry import check_task_variant

    check_schema(cfg)
    check_ranges(cfg, COUNTS, NON_NEGATIVE, FRACTIONS)
    from blinddex.algos.precision import PRECISIONS
    from blinddex.envs.backends import BACKENDS

    std = cfg["algo"].get("init_noise_std")
    if isinstance(std, bool) or not isinstance(std, (int, float, dict)):
        raise ConfigError(f"algo.init_noise_std={std} is not allowed: a number, or a mapping of body group (legs, "
                          f"waist, arms) or joint-name regex to std")
    if cfg["env"]["backend"] not in BACKENDS:
        raise ConfigError(f"env.backend={cfg['env']['backend']} is not allowed: one of {', '.join(BACKENDS)}")
    if cfg["train"]["precision"] not in PRECISIONS:
        raise ConfigError(f"train.precision={cfg['train']['precision']} is not allowed: one of {', '.join(PRECISIONS)}")
    from blinddex.algos.device import resolve_device

    # a GPU asked for where there is none is refused by the run itself, before it writes anything (on a cluster
    # the login node that submits has no GPU: only the name is checked here)
    resolve_device(cfg["device"], require_present=False)
    check_task_variant(cfg["task"]["name"], cfg["variant"]["name"])
    from blinddex.envs.terms import check_task_terms

    check_task_terms(get_task(cfg["task"]["name"]), cfg["task"])
    return cfg


def validated_evaluate(cfg: dict[str, Any]) -> dict[str, Any]:
    """The composed evaluate config, if its counts are >= 1 and its seed and thread count >= 0."""
    check_ranges(cfg, EVALUATE_COUNTS, EVALUATE_NON_NEGATIVE)
    return cfg


def check_writable_dir(path: str | Path, key: str) -> None:
    """`path` is a directory this process can write in, or one it can create (its nearest existing ancestor is
    a writable directory); one error naming the key otherwise."""
    p = Path(path).expanduser().absolute()
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        what = "is a file" if probe == p else f"cannot be created ({probe} is a file)"
        raise ConfigError(f"{key}={path} is not allowed: it {what}; it must be a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}={path} is not allowed: {probe} is not writable")


def config_error_line(exc: BaseException, key_prefix: str = "") -> str:
    """Hydra's / OmegaConf's composition error as one line naming the key (and the file, when it is in one)."""
    from omegaconf.errors import OmegaConfBaseException

    chain, e = [], exc
    while e is not None and e not in chain:
        chain.append(e)
        e = e.__cause__ or e.__context__
    where = ""
    for e in chain:
        m = re.search(r"Error merging '([^']+)'", str(e))
        if m:
            where = f"conf/{m.group(1)}.yaml: "
    for e in reversed(chain):
        if isinstance(e, OmegaConfBaseException) and getattr(e, "msg", None):
            key = getattr(e, "full_key", None)
            msg = str(e.msg).splitlines()[0]
            return f"{where}invalid config{f' key {key_prefix}{key}' if key else ''}: {msg}"
    return where + str(exc).strip().splitlines()[0]
