"""Batched MuJoCo environments of the G1 and the tasks built on them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

from omegaconf import DictConfig, OmegaConf

if TYPE_CHECKING:
    from blinddex.envs.core import BlindDexEnv


def __getattr__(name: str) -> Any:
    # `BlindDexEnv` (torchrl, tensordict) is imported on first use: the task registry, the config schema and the
    # command lines that only read configs or run directories (tables, plot, sweep) start without it
    if name == "BlindDexEnv":
        from blinddex.envs.core import BlindDexEnv

        return BlindDexEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _plain(cfg: Any) -> Any:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg


def make_env(cfg: Mapping[str, Any], num_envs: int, seed: int, nthread: int = 0, visual: bool = False,
             teacher_variant: Mapping[str, Any] | None = None, backend: str | None = None) -> BlindDexEnv:
    """The environment of a composed train config (its `task`, `robot` and `variant` groups, and `env.backend`
    / `env.warp` unless `backend` names the physics backend); with `teacher_variant`, it also emits that variant's
    actor input as `teacher_policy` (DAgger, kickstarting)."""
    from blinddex.envs.core import BlindDexEnv
    from blinddex.envs.registry import check_task_variant, get_task

    task_cfg, variant_cfg = _plain(cfg["task"]), _plain(cfg["variant"])
    check_task_variant(task_cfg["name"], variant_cfg["name"])
    env_cfg = _plain(cfg.get("env")) or {}
    return BlindDexEnv(
        get_task(task_cfg["name"]), task_cfg, _plain(cfg["robot"]), variant_cfg, num_envs=num_envs, nthread=nthread,
        seed=seed, visual=visual, teacher_variant_cfg=_plain(teacher_variant),
        backend=backend or env_cfg.get("backend", "batch"), warp_cfg=env_cfg.get("warp"),
    )
