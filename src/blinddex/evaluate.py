"""Evaluate a trained policy: deterministic (mean) actions, N independent episodes, `<run>/eval.json`.

    python -m blinddex.evaluate run=runs/locomotion/imu_pe/seed0 episodes=4096

Each environment contributes exactly one episode per round (the first it finishes); rounds of at most
`max_envs` environments run until `episodes` episodes are counted.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import torch
import yaml
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from blinddex.errors import BlindDexError, CheckpointError
from blinddex.runs import atomic_write_json, load_checkpoint

log = logging.getLogger(__name__)


def task_metrics(task: str, episodes: Mapping[str, torch.Tensor]) -> dict[str, float]:
    """The paper's metrics from per-episode values. Walking: survival % and mean lin-vel error (m/s)."""
    out = {
        "mean_return": float(episodes["return"].mean()),
        "mean_episode_length": float(episodes["length"].mean()),
    }
    if task == "locomotion":
        out["survival_pct"] = 100.0 * float(episodes["survived"].mean())
        out["lin_vel_err"] = float(episodes["lin_vel_err"].mean())
    if "estimator_err" in episodes:
        out["estimator_err"] = float(episodes["estimator_err"].mean())
    return out


@torch.no_grad()
def run_episodes(env, actor, episodes: int, estimator=None) -> dict[str, torch.Tensor]:
    """Run `actor` deterministically until every environment of `env` has finished one episode.

    Returns per-episode tensors (return, length, survived, task metrics) of the first `episodes` envs; with
    an `estimator`, also `estimator_err`: the episode's mean over steps of the squared estimation error,
    averaged over the standardized target dimensions.
    """
    n = env.num_envs
    counted = torch.zeros(n, dtype=torch.bool)
    collected: dict[str, torch.Tensor] = {}
    err_sum, err_steps = torch.zeros(n), torch.zeros(n)
    env.pop_episode_stats()
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(env.max_episode_steps + 1):
            if estimator is not None:
                sq = (estimator(td["policy"]) - estimator.standardize(td["estimator_target"])).pow(2).mean(-1)
                err_sum += sq * ~counted
                err_steps += (~counted).float()
            td = actor(td)
            td, td_next = env.step_and_maybe_reset(td)
            done = td["next", "done"].reshape(-1)
            stats = env.pop_episode_stats()
            if done.any():
                rows = done.nonzero().squeeze(-1)
                new = ~counted[rows]
                for key, value in stats.items():
                    if isinstance(value, torch.Tensor):
                        # pop() lists this step's finished episodes in the order of their rows
                        collected.setdefault(key, torch.full((n,), float("nan")))[rows[new]] = value[new]
                counted[rows] = True
            if counted.all():
                break
            td = td_next
    if not counted.all():
        raise RuntimeError("evaluation ended before every environment finished an episode")
    if estimator is not None:
        collected["estimator_err"] = err_sum / err_steps.clamp_min(1)
    return {k: v[:episodes] for k, v in collected.items()}


def evaluate_run(
    run_dir: Path,
    episodes: int,
    seed: int,
    max_envs: int = 4096,
    nthread: int = 0,
    checkpoint: Path | None = None,
    out: Path | None = None,
) -> dict[str, Any]:
    """Evaluate the run's checkpoint and write eval.json; returns its content."""
    from blinddex.algos.ppo import make_networks
    from blinddex.envs import make_env

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.yaml"
    if not cfg_path.is_file():
        raise BlindDexError(f"{run_dir} is not a blinddex run directory (no config.yaml)")
    cfg = yaml.safe_load(cfg_path.read_text())
    ckpt = load_checkpoint(checkpoint or run_dir / "checkpoint.pt")
    if ckpt.get("task") != cfg["task"]["name"] or ckpt.get("variant") != cfg["variant"]["name"]:
        raise CheckpointError(f"checkpoint {checkpoint or run_dir / 'checkpoint.pt'} was trained on "
                              f"{ckpt.get('task')}/{ckpt.get('variant')}, not {cfg['task']['name']}/{cfg['variant']['name']}")
    t0 = time.monotonic()
    per_ep: dict[str, list[torch.Tensor]] = {}
    rounds = math.ceil(episodes / max_envs)
    for r in range(rounds):
        k = min(max_envs, episodes - r * max_envs)
        env = make_env(cfg, num_envs=k, seed=seed + r, nthread=nthread)
        dims = ckpt["dims"]
        if env.observation_spec["policy"].shape[-1] != dims["policy"]:
            raise CheckpointError(f"checkpoint observation layout ({dims['policy']} policy dims) does not match "
                                  f"the environment ({env.observation_spec['policy'].shape[-1]})")
        nets = make_networks(dims["policy"], dims["critic"], dims["action"], cfg["algo"])
        try:
            nets.actor.load_state_dict(ckpt["ppo"]["actor"])
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(f"checkpoint does not fit the configured networks: {exc}") from None
        nets.actor.eval()
        estimator = None
        if "estimator" in ckpt:
            from blinddex.algos.estimator import Estimator

            ecfg = cfg["estimator"]
            estimator = Estimator(dims["policy"], dims["estimator_target"], list(ecfg["hidden"]),
                                  float(ecfg["input_eps"]), float(ecfg["target_eps"]))
            try:
                estimator.load_state_dict(ckpt["estimator"]["estimator"])
            except (RuntimeError, KeyError) as exc:
                raise CheckpointError(f"checkpoint's estimator does not fit the configuration: {exc}") from None
            estimator.eval()
        policy = nets.actor
        if env.se_feedback:
            if estimator is None:
                raise CheckpointError("a +SE variant's checkpoint must hold its estimator")
            from tensordict.nn import TensorDictModule, TensorDictSequential

            env.se_initial = estimator.target_norm.mean.clone()
            policy = TensorDictSequential(nets.actor, TensorDictModule(estimator.estimate, in_keys=["policy"],
                                                                       out_keys=["estimate"]))
        res = run_episodes(env, policy, k, estimator)
        for key, v in res.items():
            per_ep.setdefault(key, []).append(v)
        env.close()
    episodes_t = {k: torch.cat(v) for k, v in per_ep.items()}
    result = {
        "task": cfg["task"]["name"],
        "variant": cfg["variant"]["name"],
        "seed": cfg["seed"],
        "episodes": int(episodes_t["return"].numel()),
        "iteration": ckpt.get("iteration"),
        "eval_seed": seed,
        "metrics": task_metrics(cfg["task"]["name"], episodes_t),
        "seconds": round(time.monotonic() - t0, 2),
    }
    atomic_write_json(Path(out) if out else run_dir / "eval.json", result)
    return result


def _main(cfg) -> None:
    try:
        result = evaluate_run(
            Path(cfg.run), int(cfg.episodes), int(cfg.seed), int(cfg.max_envs), int(cfg.nthread),
            Path(cfg.checkpoint) if cfg.checkpoint else None, Path(cfg.out) if cfg.out else None,
        )
    except BlindDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    out = cfg.out or str(Path(cfg.run) / "eval.json")
    print(f"evaluated {result['episodes']} episodes in {result['seconds']} s -> {out}")
    print("  " + ", ".join(f"{k} {v:.4g}" for k, v in result["metrics"].items()))


def main() -> None:
    import hydra

    from blinddex.config import CONF_DIR

    hydra.main(config_path=str(CONF_DIR), config_name="evaluate", version_base="1.3")(_main)()


if __name__ == "__main__":
    main()
