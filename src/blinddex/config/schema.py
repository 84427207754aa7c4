"""The schemas behind the yaml files, and the checks of a composed config that a type cannot express.

Every yaml file in conf/ starts from a schema (a dataclass stored in Hydra's ConfigStore by `register_schemas`,
which runs when this module is imported), named in its defaults list as `/schema/<group>/<name>@_here_`: the
train config's top level, each task (`Task.Config`, defined by the task module), the variant, the robot, PPO,
the logger and the evaluate config. A key that a schema does not declare, in a yaml file or on the command line,
is an error naming it; the values and their documentation stay in the yaml files.
"""

from __future__ import annotations

import math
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


# ---------------------------------------------------------------------------- what a value may be, declared once
@dataclass(frozen=True)
class Range:
    """The interval a number must lie in (`lo`/`hi` None: unbounded; `open_lo`/`open_hi`: the bound excluded),
    and why, in a few words, for the error (`it counts`)."""

    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    open_hi: bool = False
    why: str = ""

    def text(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"in {'(' if self.open_lo else '['}{self.lo:g}, {self.hi:g}{')' if self.open_hi else ']'}"
        if self.lo is not None:
            return f"{'>' if self.open_lo else '>='} {self.lo:g}"
        return f"{'<' if self.open_hi else '<='} {self.hi:g}"

    def problem(self, value: Any) -> str | None:
        """Why `value` is refused (None: it is allowed)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"it must be a number {self.text()}"
        below = self.lo is not None and (value <= self.lo if self.open_lo else value < self.lo)
        above = self.hi is not None and (value >= self.hi if self.open_hi else value > self.hi)
        if below or above or math.isnan(value):  # NaN is in no range
            return f"{self.why}, so it must be {self.text()}" if self.why else f"it must be {self.text()}"
        return None


@dataclass(frozen=True)
class OneOf:
    """A value that is one of a few names."""

    choices: tuple[Any, ...]

    def problem(self, value: Any) -> str | None:
        return None if value in self.choices else f"one of {', '.join(map(str, self.choices))}"


@dataclass(frozen=True)
class Each:
    """Every item of a list passes `check`, and the list has at least `min_items` items."""

    check: Any
    min_items: int = 0

    def problem(self, value: Any) -> str | None:
        if value is None:
            return None
        if len(value) < self.min_items:
            return f"it needs at least {self.min_items} item{'s' if self.min_items > 1 else ''}"
        for item in value:
            why = self.check.problem(item)
            if why:
                return f"every item: {why} (got {item})"
        return None


@dataclass(frozen=True)
class Keys:
    """Entries of a mapping that, when present, pass their check (other entries are judged elsewhere)."""

    checks: Dict[str, Any]


COUNT = Range(1, why="it counts")
AT_LEAST_0 = Range(0)
POSITIVE = Range(0, open_lo=True)
FRACTION = Range(0, 1, why="it is a fraction")


def declared(check: Any, default: Any = MISSING, factory: Any = None) -> Any:
    """A schema field whose values `check` judges (a `Range`, `OneOf`, `Each` or `Keys`): `check_declared` reads
    it from the field's metadata. `default` / `factory` as dataclasses.field's."""
    if factory is not None:
        return field(default_factory=factory, metadata={"check": check})
    return field(default=default, metadata={"check": check})


# ---------------------------------------------------------------------------- schemas (values live in conf/)
@dataclass
class WarpCfg:
    device: str = MISSING
    nconmax: Optional[int] = MISSING
    njmax: Optional[int] = MISSING


@dataclass
class EnvCfg:
    num_envs: int = declared(COUNT)
    nthread: int = declared(AT_LEAST_0)  # 0: one thread per CPU core
    backend: str = MISSING
    warp: WarpCfg = field(default_factory=WarpCfg)


@dataclass
class TrainLoopCfg:
    iterations: int = declared(COUNT)
    checkpoint_every: int = declared(COUNT)
    torch_threads: int = declared(AT_LEAST_0)
    max_diverged_frac: float = declared(FRACTION)
    precision: str = MISSING
    video_every: int = declared(AT_LEAST_0)  # 0: no videos
    video_seconds: float = declared(POSITIVE)


@dataclass
class CurriculumCfg:
    push_ramp_iterations: Optional[List[int]] = MISSING
    spawn_ramp_iterations: Optional[List[int]] = MISSING
    soft_terminations: Any = MISSING  # null or name -> entry (envs/soft_terminations.py)
    start_on_object: Any = MISSING  # null or {share, ramp_iterations} (football: the right foot on the ball)
    object_damping: Any = MISSING  # null or {start_value, ramp_iterations} (football: a slow ball)
    balance_assist: Any = MISSING  # null or {tilt_stiffness, height_stiffness, ramp_iterations} (envs/assist.py)


@dataclass
class EstimatorCfg:
    hidden: List[int] = declared(Each(COUNT))
    input_eps: float = declared(AT_LEAST_0)
    target_eps: float = declared(AT_LEAST_0)


@dataclass
class EvalCfg:
    enabled: bool = MISSING
    episodes: int = declared(COUNT)
    seed: int = declared(AT_LEAST_0)
    max_envs: int = declared(COUNT)


@dataclass
class DaggerCfg:
    lr: float = declared(POSITIVE, 5e-4)
    num_epochs: int = declared(COUNT, 5)
    num_minibatches: int = declared(COUNT, 4)
    max_grad_norm: float = declared(POSITIVE, 1.0)
    beta_start: float = declared(FRACTION, 1.0)
    beta_decay_iterations: int = declared(AT_LEAST_0, 50)


@dataclass
class VariantCfg:
    name: str = MISSING
    label: str = MISSING  # the paper's name of the row (plots)
    policy_terms: List[str] = MISSING
    history: int = declared(COUNT)
    se_feedback: bool = MISSING
    learner: str = MISSING
    teacher_variant: Optional[str] = None
    dagger: Optional[DaggerCfg] = field(default=None, metadata={"schema": DaggerCfg})  # its values checked too
    variable_stiffness: bool = False
    stiffness_logit_init: float = 2.0  # +VS: the actor's initial mean gain logit (alpha = sigmoid(2) = 0.88)


@dataclass
class RobotCfg:
    name: str = MISSING
    mjcf: Optional[str] = None
    action_scale: float = declared(POSITIVE, 0.25)  # q_des = q_default + action_scale * a
    decimation: int = declared(COUNT, 4)  # physics steps per control step
    self_collision: bool = True
    # MuJoCo <option> attributes: names, types and enum values checked by robot.check_option; these ranges here
    option: Dict[str, Any] = declared(Keys({"timestep": POSITIVE, "iterations": COUNT, "ls_iterations": COUNT,
                                            "tolerance": AT_LEAST_0, "impratio": POSITIVE}), factory=dict)
    floor_friction: float = declared(AT_LEAST_0, 1.0)
    max_qvel: float = declared(POSITIVE, 1000.0)  # a faster simulation has diverged
    joints: List[Any] = MISSING
    default_pose: Dict[str, Any] = field(default_factory=dict)
    feet: List[str] = field(default_factory=list)
    fall_bodies: List[str] = field(default_factory=list)


@dataclass
class PpoCfg:
    name: str = MISSING
    steps_per_env: int = declared(COUNT)
    num_epochs: int = declared(COUNT)
    num_minibatches: int = declared(COUNT)  # at most num_envs x steps_per_env (checked in `validated`)
    gamma: float = declared(FRACTION)
    lam: float = declared(FRACTION)
    clip: float = declared(POSITIVE)
    entropy_coef: float = declared(AT_LEAST_0)
    value_coef: float = declared(AT_LEAST_0)
    max_grad_norm: float = declared(POSITIVE)
    lr: float = declared(AT_LEAST_0)  # 0 freezes the actor and critic (a test of what a warm start carries over)
    schedule: str = declared(OneOf(("adaptive", "fixed")))  # the ones algos/ppo.py knows
    desired_kl: float = declared(POSITIVE)
    adaptive_from: int = declared(COUNT)
    min_lr: float = declared(POSITIVE)
    init_noise_std: Any = MISSING  # a number > 0, or {body group or joint-name regex: std} (checked in `validated`)
    init_action_mean: Any = MISSING  # null or {body group or joint-name regex: mean action} (checked in `validated`)
    kickstart: Any = MISSING  # null or {coef: >= 0, ramp_iterations: [start, full]} (checked in `validated`)
    critic_warmup_iterations: int = declared(AT_LEAST_0)
    actor_hidden: List[int] = declared(Each(COUNT, min_items=1))
    critic_hidden: List[int] = declared(Each(COUNT, min_items=1))
    normalizer_eps: float = declared(AT_LEAST_0)


@dataclass
class LoggerCfg:
    name: str = MISSING
    mode: Optional[str] = None
    project: Optional[str] = None
    entity: Optional[str] = None


@dataclass
class TrainCfg:
    seed: int = declared(AT_LEAST_0)
    runs_root: str = MISSING
    run_dir: str = MISSING
    force: bool = MISSING
    teacher: Optional[str] = MISSING
    init_from: Optional[str] = MISSING  # warm start (algos/warmstart.py): run dir, checkpoint, prior file or prior
    init_from_parts: List[str] = MISSING
    fork_from: Optional[str] = MISSING  # start from another run's checkpoint (runs.fork_source)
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
    episodes: int = declared(COUNT)
    seed: int = declared(AT_LEAST_0)
    max_envs: int = declared(COUNT)
    nthread: int = declared(AT_LEAST_0)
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
# the keys every task's schema (blinddex.envs.task.TaskCfg) has, with their ranges; the episode's lower bound is
# in control steps (`MIN_EPISODE_STEPS`), so it is checked in `validated`, where the control step is known
TASK_CHECKS = {"iterations": COUNT, "soft_joint_limit": Range(0, 1, open_lo=True, why="it is a fraction of each "
                                                                                      "joint's range")}
# an episode shorter than this many control steps measures nothing (a 1-step episode "survives" 100 %)
MIN_EPISODE_STEPS = 10


def _get(cfg: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        cfg = cfg[part]
    return cfg


def check_schema(cfg: dict[str, Any]) -> None:
    """Every key of a composed train config is declared by its schema (keys added with `+key=value` on the
    command line included, which Hydra lets through), and every value has the declared type."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    for prefix, schema, values in _parts(cfg):
        try:
            OmegaConf.merge(OmegaConf.structured(schema), values)
        except OmegaConfBaseException as exc:
            raise ConfigError(" ".join(config_error_line(exc, prefix).split())) from None


def _parts(cfg: dict[str, Any]) -> list[tuple[str, type, dict[str, Any]]]:
    """(key prefix, schema, values) of each part of a train config: the top level and each group."""
    parts = {"task": get_task(cfg["task"]["name"]).Config, "variant": VariantCfg, "robot": RobotCfg,
             "algo": PpoCfg, "logger": LoggerCfg}
    return [("", TrainCfg, {k: v for k, v in cfg.items() if k not in parts}),
            *((f"{key}.", schema, cfg[key]) for key, schema in parts.items())]


def _refuse(key: str, value: Any, why: str) -> None:
    raise ConfigError(f"{key}={value} is not allowed: {why}")


def check_declared(schema: type, values: dict[str, Any], prefix: str = "") -> None:
    """Every value of `values` that `schema` declares a check for (`declared`: a `Range`, `OneOf`, `Each` or
    `Keys` in the field's metadata) passes it, nested schemas followed; one error naming the key and what it
    may be otherwise. Values a schema declares no check for are left alone (their type is `check_schema`'s)."""
    import dataclasses

    for f in dataclasses.fields(schema):
        if f.name not in values:
            continue
        value, key = values[f.name], f"{prefix}{f.name}"
        nested = f.metadata.get("schema")
        if nested is None and f.default_factory is not dataclasses.MISSING:
            made = f.default_factory()
            nested = type(made) if dataclasses.is_dataclass(made) else None
        if nested is not None and isinstance(value, dict):
            check_declared(nested, value, f"{key}.")
        check = f.metadata.get("check")
        if check is None or value is None:
            continue
        if isinstance(check, Keys):
            for name, sub in check.checks.items():
                if isinstance(value, dict) and name in value:
                    why = sub.problem(value[name])
                    if why:
                        _refuse(f"{key}.{name}", value[name], why)
            continue
        why = check.problem(value)
        if why:
            _refuse(key, value, why)


def check_task_values(cfg: dict[str, Any]) -> None:
    """The task's base keys (`TASK_CHECKS`) and its episode lengths: at least `MIN_EPISODE_STEPS` control steps
    (robot.option.timestep x robot.decimation each)."""
    task = cfg["task"]
    for name, check in TASK_CHECKS.items():
        why = check.problem(task.get(name)) if name in task else None
        if why:
            _refuse(f"task.{name}", task[name], why)
    dt = float(cfg["robot"]["option"].get("timestep", 0.002)) * int(cfg["robot"]["decimation"])  # MuJoCo's default
    shortest = Range(MIN_EPISODE_STEPS * dt, why=f"an episode needs at least {MIN_EPISODE_STEPS} control steps of "
                                               f"{dt:g} s (robot.option.timestep x robot.decimation)")
    for name in ("episode_s", "train_episode_s"):
        if task.get(name) is not None:
            why = shortest.problem(task[name])
            if why:
                _refuse(f"task.{name}", task[name], why)


def check_init_noise_std(std: Any) -> None:
    """`algo.init_noise_std`: a number > 0, or a mapping of body group or joint-name regex to such a number
    (which joints the keys match is checked where the joint names are known, algos/ppo.py)."""
    values = std.values() if isinstance(std, dict) else [std]
    if isinstance(std, bool) or not isinstance(std, (int, float, dict)) or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 for v in values):
        _refuse("algo.init_noise_std", std, "an action std: a number > 0, or a mapping of body group (legs, "
                                            "waist, arms) or joint-name regex to a number > 0")


def check_init_action_mean(mean: Any) -> None:
    """`algo.init_action_mean`: null, or a mapping of body group or joint-name regex to a finite number (which
    joints the keys match is checked where the joint names are known, algos/ppo.py)."""
    if mean is None:
        return
    if not isinstance(mean, dict) or not mean or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in mean.values()):
        _refuse("algo.init_action_mean", mean, "null, or a mapping of body group (legs, waist, arms) or joint-name "
                                              "regex to a mean action (a number, in action units)")


def check_minibatches(cfg: dict[str, Any]) -> None:
    """A learner's minibatches each get at least one sample of the num_envs x steps_per_env it collects."""
    samples = int(cfg["env"]["num_envs"]) * int(cfg["algo"]["steps_per_env"])
    learners = [("algo.num_minibatches", cfg["algo"]["num_minibatches"])]
    if cfg["variant"].get("dagger"):
        learners.append(("variant.dagger.num_minibatches", cfg["variant"]["dagger"]["num_minibatches"]))
    for key, n in learners:
        if n > samples:
            _refuse(key, n, f"an iteration collects env.num_envs x algo.steps_per_env = {samples} samples, so it "
                            f"must be in [1, {samples}]")


def validated(cfg: dict[str, Any]) -> dict[str, Any]:
    """The composed train config, if every key is declared (`check_schema`), its values are in the ranges the
    schemas declare (`check_declared`, `check_task_values`), MuJoCo takes its options, and the task supports the
    variant. It runs before any run directory exists."""
    from blinddex.algos.ppo import parse_kickstart
    from blinddex.envs.registry import check_task_variant

    check_schema(cfg)
    for prefix, schema, values in _parts(cfg):
        check_declared(schema, values, prefix)
    check_task_values(cfg)
    check_init_noise_std(cfg["algo"].get("init_noise_std"))
    check_init_action_mean(cfg["algo"].get("init_action_mean"))
    parse_kickstart(cfg["algo"].get("kickstart"))
    check_minibatches(cfg)
    from blinddex.robot import check_option  # MuJoCo's own names, types and enum values

    check_option(cfg["robot"]["option"])
    from blinddex.algos.precision import PRECISIONS
    from blinddex.envs.backends import BACKENDS

    warp_device = str(cfg["env"]["warp"]["device"])
    if not re.fullmatch(r"cpu|cuda(:\d+)?", warp_device):
        _refuse("env.warp.device", warp_device, "one of cpu, cuda, cuda:N (Warp's devices)")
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
    get_task(cfg["task"]["name"]).check_curricula(cfg["curriculum"])
    return cfg


def check_devices_present(cfg: dict[str, Any]) -> None:
    """The GPU a config asks for is on this machine (checked where the jobs run here; a cluster's login node
    only checks the names, in `validated`): `env.backend=warp` with `env.warp.device=cuda[:N]` needs a CUDA GPU.
    (The learner's `device` is checked by the run before it writes anything.)"""
    device = str(cfg["env"]["warp"]["device"])
    if cfg["env"]["backend"] == "warp" and device.startswith("cuda"):
        import torch

        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(device[5:]) if ":" in device else 0
        if index >= count:
            have = f"{count} CUDA GPU(s)" if count else "no CUDA GPU (PyTorch sees none)"
            raise ConfigError(f"env.warp.device={device}: this machine has {have}; use env.warp.device=cpu or "
                              f"env.backend=batch")


def validated_evaluate(cfg: dict[str, Any]) -> dict[str, Any]:
    """The composed evaluate config, if its values are in the ranges `EvaluateCfg` declares."""
    check_declared(EvaluateCfg, cfg)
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
