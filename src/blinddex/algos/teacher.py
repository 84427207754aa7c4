"""A frozen teacher policy for the learners that learn from one: DAgger's labels (the distilled variant) and PPO's
kickstarting term (`algo.kickstart`). Where its checkpoint is, the checks before a run starts, and its restored,
frozen actor beside the environment's `teacher_policy` input (built from the teacher's own variant config)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from tensordict.nn import TensorDictModule
from torch import nn

from blinddex.errors import CheckpointError, ConfigError
from blinddex.runs import read_run_config

if TYPE_CHECKING:  # checkpoint.py builds networks with algos/ppo.py, which kickstarts from a teacher: imported late
    from blinddex.checkpoint import Checkpoint

log = logging.getLogger(__name__)

# the teacher a learner looks for when `teacher` is null: the same task and seed's run of this variant
DEFAULT_TEACHER_VARIANT = "privileged"


def mean_network(nets) -> nn.Module:
    """The actor's input normalizer + MLP: observation tensor in, mean action out (ProbabilisticActor -> (loc net,
    scale) -> loc net -> its module)."""
    return nets.actor.module[0].module[0].module


def mean_action_module(nets, in_key: str, out_key: str) -> TensorDictModule:
    """The actor's deterministic (mean) action as a module reading `in_key` (shares the actor's parameters)."""
    return TensorDictModule(mean_network(nets), in_keys=[in_key], out_keys=[out_key])


def frozen(module: nn.Module) -> nn.Module:
    for p in module.parameters():
        p.requires_grad_(False)
    return module.eval()


def wanted_variant(cfg: Mapping[str, Any]) -> str:
    """The variant of the default teacher: the run's `variant.teacher_variant` (DAgger), else privileged."""
    return cfg["variant"].get("teacher_variant") or DEFAULT_TEACHER_VARIANT


def teacher_location(cfg: Mapping[str, Any]) -> Path:
    """Where the teacher's checkpoint is: `teacher` (a run directory or a checkpoint file) or, by default, the
    same task and seed's `wanted_variant` run under the same runs root."""
    given = cfg.get("teacher")
    if given:
        path = Path(given)
        return path / "checkpoint.pt" if path.is_dir() else path
    return (Path(cfg["runs_root"]) / cfg["task"]["name"] / wanted_variant(cfg) / f"seed{cfg['seed']}"
            / "checkpoint.pt")


def load_teacher(cfg: Mapping[str, Any], learners: tuple[str, ...] = ("ppo",),
                 who: str | None = None) -> tuple[dict[str, Any], Checkpoint, Path]:
    """The teacher's run config and checkpoint for run `cfg`; one clear error if there is none, it was trained
    on another task or robot, on another variant than `variant.teacher_variant` (where the run's variant names
    one), or by a learner not in `learners`. `who` names the setting that asks for a teacher (errors)."""
    from blinddex.checkpoint import Checkpoint

    path = teacher_location(cfg)
    task, want = cfg["task"]["name"], wanted_variant(cfg)
    pinned = cfg["variant"].get("teacher_variant")
    who = who or f"variant {cfg['variant']['name']!r} distills a {want!r} teacher"
    run_dir = cfg.get("run_dir")
    if run_dir and path.parent.resolve() == Path(run_dir).resolve():
        raise ConfigError(f"{who}, but the teacher it finds, {path}, is this run's own checkpoint; pass "
                          f"teacher=<another run dir or checkpoint>")
    if not path.is_file():
        raise ConfigError(
            f"{who}, but there is no teacher checkpoint at {path}; train it first (python -m blinddex.train "
            f"task={task} variant={want} seed={cfg['seed']}) or pass teacher=<run dir or checkpoint>")
    if not (path.parent / "config.yaml").is_file():
        raise CheckpointError(f"teacher checkpoint {path} has no config.yaml beside it (not a blinddex run)")
    teacher_cfg = read_run_config(path.parent)
    ckpt = Checkpoint.load(path)
    got = (ckpt.task, ckpt.variant, ckpt.robot)
    expected = (task, pinned if pinned else ckpt.variant, cfg["robot"]["name"])
    if got != expected:
        raise CheckpointError(
            f"teacher {path} was trained on task/variant/robot {'/'.join(map(str, got))}, not "
            f"{'/'.join(map(str, expected))}")
    if ckpt.learner not in learners:
        raise CheckpointError(f"teacher {path} holds no {' or '.join(learners)} actor (learner {ckpt.learner})")
    if teacher_cfg["variant"].get("se_feedback"):  # its input would need its own estimator's output
        raise ConfigError(f"teacher {path} is a +SE policy (variant {ckpt.variant}): a teacher must not use "
                          f"state-estimate feedback; pass a run without it (privileged, distilled, blind_nose)")
    return teacher_cfg, ckpt, path


def restore_teacher(prepared: tuple[dict[str, Any], Checkpoint, Path], env, device) -> Any:
    """The teacher's networks (frozen, on `device`), checked against the environment's `teacher_policy` layout."""
    from blinddex.checkpoint import layout_record

    teacher_cfg, ckpt, path = prepared
    tdim, adim = env.observation_spec["teacher_policy"].shape[-1], env.action_spec.shape[-1]
    if ckpt.dims["policy"] != tdim or ckpt.policy_layout != layout_record(env.teacher_layout):
        raise CheckpointError(f"teacher {path}: its observation layout ({ckpt.dims['policy']} dims) does not "
                              f"match this environment's teacher input ({tdim} dims)")
    if ckpt.dims["action"] != adim:  # e.g. a +VS teacher (joint gains among its actions) for a fixed-gain run
        raise CheckpointError(f"teacher {path} has {ckpt.dims['action']} actions, this run {adim} (a variable-"
                              f"stiffness run needs a variable-stiffness teacher, and a fixed-gain one a fixed-gain)")
    teacher = ckpt.networks(teacher_cfg["algo"]).to(device)  # the actor is what a teacher gives
    for net in (teacher.actor, teacher.critic):
        frozen(net)
    log.info("teacher: %s (iteration %s)", path, ckpt.iteration)
    return teacher
