"""Train a policy with PPO (and its evaluation at the end): a Hydra app.

    python -m blinddex.train task=locomotion variant=imu_pe seed=0            # paper scale
    python -m blinddex.train task=locomotion variant=noimu_pe scale=quick     # ~10 min on 2 CPU cores
    python -m blinddex.train -m task=locomotion variant=imu_pe,noimu_pe seed=0,1,2
    python -m blinddex.train --help                                           # every option and group

The run directory (`run_dir`, default runs/<task>/<variant>/seed<seed>) holds config.yaml, git.txt,
metrics.jsonl, train.log, checkpoint.pt, wandb/ and, after the final evaluation, eval.json.
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from blinddex.config import CONF_DIR, expand_ranges, precheck_group_overrides
from blinddex.envs.registry import check_task_variant
from blinddex.errors import BlindDexError, CheckpointError
from blinddex.runs import MetricsLog, Progress, load_checkpoint, save_checkpoint, truncate_metrics, write_run_files

log = logging.getLogger("blinddex.train")


# config keys that may differ when an unfinished run is started again (they do not change what is trained)
RESUME_MAY_DIFFER = ("force", "teacher", "env.nthread", "train.torch_threads", "train.checkpoint_every",
                     "train.iterations", "eval.", "logger.")


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return out


def config_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Keys whose values differ between two resolved configs, ignoring `RESUME_MAY_DIFFER`."""
    a, b = _flat(old), _flat(new)
    keys = sorted(set(a) | set(b))
    return [k for k in keys if a.get(k) != b.get(k) and not any(k == p or k.startswith(p) for p in RESUME_MAY_DIFFER)]


def prepare_run_dir(run_dir: Path, force: bool, cfg: dict[str, Any] | None = None) -> str:
    """What to do with `run_dir`: "new" (start), "resume" (continue an unfinished run of the same config from
    its files) or "skip" (it finished: eval.json is present).

    Nothing is deleted: with force=true an existing run is renamed to <dir>.old-<time> first. An unfinished
    run of a different config is an error (its differences are listed).
    """
    import yaml

    if not run_dir.exists() or not any(run_dir.iterdir()):
        return "new"
    if force:
        backup = run_dir.with_name(f"{run_dir.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        run_dir.rename(backup)
        print(f"force=true: moved the existing run to {backup}")
        return "new"
    if (run_dir / "eval.json").exists():
        print(f"run {run_dir} already finished (eval.json present); skipping it (force=true retrains)")
        return "skip"
    if (run_dir / "checkpoint.pt").exists() or (run_dir / "metrics.jsonl").exists():
        cfg_path = run_dir / "config.yaml"
        if cfg is None or not cfg_path.is_file():
            raise BlindDexError(
                f"run directory {run_dir} holds an unfinished run without its config.yaml; pass force=true to move "
                f"it aside and start over, or choose another seed / runs_root")
        diff = config_differences(yaml.safe_load(cfg_path.read_text()), cfg)
        if diff:
            raise BlindDexError(
                f"run directory {run_dir} holds an unfinished run of another config (differs in {', '.join(diff[:6])}"
                f"{' ...' if len(diff) > 6 else ''}); pass force=true to move it aside, or choose another runs_root")
        return "resume"
    return "new"


# Slurm sends SIGTERM on preemption and the `--signal` of the job before its time limit: submitit asks for
# SIGUSR2 by default, other set-ups use SIGUSR1. Each one checkpoints at the end of the current iteration; the
# handler that was installed before (submitit's requeue) then runs.
PREEMPT_SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)


class _Preempted(Exception):
    """A preemption signal arrived: the run checkpointed at the end of its iteration and stops."""

    def __init__(self, signum: int, previous: Any):
        super().__init__(signum)
        self.signum, self.previous = signum, previous


class _WandbLogger:
    def __init__(self, cfg: dict[str, Any], run_dir: Path):
        self.run = None
        lcfg = cfg["logger"]
        if lcfg["name"] != "wandb":
            return
        try:
            import wandb

            self.run = wandb.init(
                project=lcfg["project"], entity=lcfg.get("entity"), mode=lcfg["mode"], dir=str(run_dir),
                name=f"{cfg['task']['name']}-{cfg['variant']['name']}-s{cfg['seed']}", config=cfg,
                settings=wandb.Settings(console="off", silent=True),
            )
        except Exception as exc:  # a logger must never stop training
            log.warning("wandb could not start (%s); continuing with metrics.jsonl only", exc)

    def log(self, row: dict[str, Any], step: int) -> None:
        if self.run is not None:
            self.run.log(row, step=step)

    def finish(self) -> None:
        if self.run is not None:
            self.run.finish()


def _episode_summary(ep: dict[str, Any]) -> dict[str, float | None]:
    out: dict[str, float | None] = {"episodes": int(ep["return"].numel()) if "return" in ep else 0}
    for key, value in ep.items():
        if isinstance(value, torch.Tensor) and value.numel():
            mean = float(value.float().nanmean())  # NaN marks "did not happen" (e.g. no contact): skipped
            out[f"episode/{key}"] = mean if math.isfinite(mean) else None
    out["sim_failures"] = ep.get("sim_failures", 0)
    return out


def train(cfg: DictConfig) -> Path | None:
    """Train one run as configured; returns its directory (None if skipped because it had finished)."""
    from torchrl.collectors import Collector

    from blinddex.algos.estimator import EstimatorLearner
    from blinddex.algos.ppo import PPO, make_networks
    from blinddex.envs import make_env
    from blinddex.evaluate import evaluate_run, format_metrics

    plain: dict[str, Any] = OmegaConf.to_container(cfg, resolve=True)  # type: ignore[assignment]
    check_task_variant(plain["task"]["name"], plain["variant"]["name"])
    learner = plain["variant"].get("learner", "ppo")
    if learner not in ("ppo", "dagger"):
        raise BlindDexError(f"variant {plain['variant']['name']!r} names an unknown learner {learner!r} (ppo, dagger)")
    run_dir = Path(plain["run_dir"])
    if (run_dir / "eval.json").exists() and not plain["force"]:
        prepare_run_dir(run_dir, False)  # says it is skipped
        return None
    teacher = None
    if learner == "dagger":  # fail before anything is written when there is no usable teacher
        from blinddex.algos.dagger import load_teacher

        teacher = load_teacher(plain)
    mode = prepare_run_dir(run_dir, bool(plain["force"]), plain)
    if mode == "skip":
        return None
    if plain["train"]["torch_threads"]:
        torch.set_num_threads(int(plain["train"]["torch_threads"]))
    seed = int(plain["seed"])
    torch.manual_seed(seed)
    n, steps = int(plain["env"]["num_envs"]), int(plain["algo"]["steps_per_env"])
    iterations = int(plain["train"]["iterations"])

    env = make_env(plain, num_envs=n, seed=seed, nthread=int(plain["env"]["nthread"]),  # may raise AssetError
                   teacher_variant=teacher[0]["variant"] if teacher else None)
    dims = {
        "policy": env.observation_spec["policy"].shape[-1],
        "critic": env.observation_spec["critic"].shape[-1],
        "action": env.action_spec.shape[-1],
    }
    dims["estimator_target"] = env.observation_spec["estimator_target"].shape[-1]
    nets = make_networks(dims["policy"], dims["critic"], dims["action"], plain["algo"])
    update_gen = torch.Generator().manual_seed(seed + 1)
    if teacher is None:
        algo = PPO(nets, plain["algo"])
    else:
        algo = _make_dagger(plain, env, nets, teacher, iterations, torch.Generator().manual_seed(seed + 2))
    est = EstimatorLearner(dims["policy"], dims["estimator_target"], plain["estimator"], plain["algo"],
                           groups=env.estimator_error_groups)

    start_it, frames = 0, 0
    if mode == "resume" and (run_dir / "checkpoint.pt").exists():
        ckpt = load_checkpoint(run_dir / "checkpoint.pt")
        try:
            algo.load_state_dict(ckpt["ppo" if teacher is None else "dagger"])
            est.load_state_dict(ckpt["estimator"])
        except (KeyError, RuntimeError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {run_dir / 'checkpoint.pt'} does not fit this run: {exc}") from None
        torch.set_rng_state(ckpt["torch_rng"])
        env.generator.set_state(ckpt["env_rng"])
        update_gen.set_state(ckpt["update_rng"])
        if teacher is not None and "mixture_rng" in ckpt:
            algo.policy.module.generator.set_state(ckpt["mixture_rng"])
        start_it, frames = int(ckpt["iteration"]), int(ckpt.get("frames", 0))
        env.se_initial = est.estimator.target_norm.mean.clone()
    if mode == "resume":
        kept = truncate_metrics(run_dir / "metrics.jsonl", start_it)
        print(f"resuming {run_dir} from iteration {start_it} (metrics.jsonl keeps {kept} rows)")
    else:
        write_run_files(run_dir, plain)
    file_log = logging.FileHandler(run_dir / "train.log")
    file_log.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.getLogger().addHandler(file_log)
    log.info("run %s: task=%s variant=%s seed=%d envs=%d iterations=%d, policy %d / critic %d dims",
             run_dir, plain["task"]["name"], plain["variant"]["name"], seed, n, iterations, dims["policy"], dims["critic"])
    metrics = MetricsLog(run_dir / "metrics.jsonl")
    wandb_log = _WandbLogger(plain, run_dir)
    progress = Progress(iterations, first=start_it + 1)

    def checkpoint(it: int) -> None:
        save_checkpoint(run_dir / "checkpoint.pt", {
            "iteration": it, "frames": frames,
            **({"mixture_rng": algo.policy.module.generator.get_state()} if teacher is not None else {}), "task": plain["task"]["name"], "variant": plain["variant"]["name"],
            "robot": plain["robot"]["name"], "dims": dims, "policy_layout": {k: [s.start, s.stop] for k, s in env.policy_layout.items()},
            "learner": learner, "teacher": str(teacher[2]) if teacher else None,
            ("ppo" if teacher is None else "dagger"): algo.state_dict(), "estimator": est.state_dict(), "lr": algo.lr, "torch_rng": torch.get_rng_state(),
            "env_rng": env.generator.get_state(), "update_rng": update_gen.get_state(),
        })

    if teacher is not None:
        algo.set_iteration(start_it + 1)
    collect_policy = nets.actor if teacher is None else algo.policy
    if env.se_feedback:  # +SE: the collector's policy also estimates, and the env feeds z_hat(t-1) back
        from tensordict.nn import TensorDictSequential

        collect_policy = TensorDictSequential(collect_policy, est.module)
    remaining = iterations - start_it
    collector = Collector(
        env, collect_policy, frames_per_batch=n * steps, total_frames=n * steps * max(remaining, 1),
        auto_register_policy_transforms=False,
    ) if remaining > 0 else None
    stop: dict[str, Any] = {}

    def on_signal(signum, frame):  # SIGTERM / SIGUSR1 / SIGUSR2 (preemption, time-out): stop after this iteration
        stop["signum"] = signum

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in PREEMPT_SIGNALS:
            previous[sig] = signal.signal(sig, on_signal)
    t_last = time.monotonic()
    try:
        for it, batch in enumerate(collector if collector is not None else [], start=start_it + 1):
            t_collected = time.monotonic()
            stats = algo.update(batch, generator=update_gen)
            stats.update(est.update(batch, lr=algo.lr, generator=update_gen))  # separate net, the learner's lr
            env.se_initial = est.estimator.target_norm.mean.clone()  # +SE episode start: the targets' mean
            t_updated = time.monotonic()
            frames += batch.numel()
            ep = _episode_summary(env.pop_episode_stats())
            row = {
                "iteration": it, "frames": frames, "fps": batch.numel() / (t_updated - t_last),
                "collect_s": t_collected - t_last, "update_s": t_updated - t_collected,
                "mean_reward": float(batch["next", "reward"].mean()), **ep, **stats,
            }
            t_last = t_updated
            metrics.write(row)
            wandb_log.log(row, step=it)
            progress.line(it, row["fps"], {
                "reward": row["mean_reward"], "ep_len": row.get("episode/length"),
                "survival": row.get("episode/survived"), "lin_vel_err": row.get("episode/lin_vel_err"),
                "success": row.get("episode/success"), "contact_s": row.get("episode/contact_time"),
                "lr": stats.get("lr_mean", stats["lr"]), "kl": stats.get("kl"),
                "imitation": stats.get("dagger/action_err"), "beta": stats.get("dagger/beta"),
                "est_err": stats["estimator/err"],
            })
            if teacher is not None:
                algo.set_iteration(it + 1)  # beta of the next batch
            if it % int(plain["train"]["checkpoint_every"]) == 0 or it == iterations or stop:
                checkpoint(it)
            if stop:
                log.warning("signal %d: checkpointed iteration %d; stopping (start again to resume)", stop["signum"], it)
                raise _Preempted(stop["signum"], previous.get(stop["signum"]))
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if collector is not None:
            collector.shutdown()
        metrics.close()
        wandb_log.finish()
    log.info("training finished: %d iterations, %d frames; checkpoint %s", iterations, frames, run_dir / "checkpoint.pt")
    env.close()

    if plain["eval"]["enabled"]:
        ev = plain["eval"]
        result = evaluate_run(run_dir, int(ev["episodes"]), int(ev["seed"]), int(ev["max_envs"]),
                              int(plain["env"]["nthread"]))
        print(f"evaluation ({result['episodes']} episodes): " + format_metrics(result["metrics"]))
    print(f"results in {run_dir}: metrics.jsonl, checkpoint.pt" + (", eval.json" if plain["eval"]["enabled"] else ""))
    logging.getLogger().removeHandler(file_log)
    return run_dir


def _make_dagger(plain, env, nets, teacher, iterations: int, generator: torch.Generator):
    """The DAgger learner for a distilled run: the teacher's actor restored from its checkpoint, checked against
    the environment's `teacher_policy` layout."""
    from blinddex.algos.dagger import DAgger
    from blinddex.algos.ppo import make_networks
    from blinddex.errors import CheckpointError

    teacher_cfg, ckpt, path = teacher
    tdim = env.observation_spec["teacher_policy"].shape[-1]
    layout = {k: [s.start, s.stop] for k, s in env.teacher_layout.items()}
    if ckpt["dims"]["policy"] != tdim or ckpt.get("policy_layout") != layout or ckpt["dims"]["action"] != env.action_spec.shape[-1]:
        raise CheckpointError(f"teacher {path}: its observation layout ({ckpt['dims']['policy']} dims) does not "
                              f"match this environment's teacher input ({tdim} dims)")
    d = ckpt["dims"]
    tnets = make_networks(d["policy"], d["critic"], d["action"], teacher_cfg["algo"])
    try:
        tnets.actor.load_state_dict(ckpt["ppo"]["actor"])
        tnets.critic.load_state_dict(ckpt["ppo"]["critic"])
    except (RuntimeError, KeyError) as exc:
        raise CheckpointError(f"teacher {path} does not fit its configured networks: {exc}") from None
    log.info("DAgger teacher: %s (iteration %s)", path, ckpt.get("iteration"))
    return DAgger(nets, tnets, plain["variant"]["dagger"], iterations, generator)


def _main(cfg: DictConfig) -> None:
    try:
        train(cfg)
    except BlindDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except _Preempted as exc:
        if callable(exc.previous):  # e.g. submitit's handler: requeue this job
            exc.previous(exc.signum, None)
        sys.exit(128 + exc.signum)


def main() -> None:
    import hydra

    if not CONF_DIR.is_dir():
        print(f"error: blinddex configs not found at {CONF_DIR}; install blinddex editable (pip install -e .)",
              file=sys.stderr)
        sys.exit(2)
    try:
        sys.argv[1:] = expand_ranges(sys.argv[1:])  # seed=0-4 -> seed=0,1,2,3,4 (before Hydra parses it)
        precheck_group_overrides(sys.argv[1:])
    except BlindDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    hydra.main(config_path=str(CONF_DIR), config_name="train", version_base="1.3")(_main)()


if __name__ == "__main__":
    main()
