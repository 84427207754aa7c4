"""Evaluate a trained policy: deterministic (mean) actions, N independent episodes, `<run>/eval.json`.

    python -m blinddex.evaluate run=runs/<task>/<variant>/seed0 episodes=4096

Each environment contributes exactly one episode per round (the first it finishes); rounds of at most
`max_envs` environments run until `episodes` episodes are counted.

eval.json records which checkpoint it evaluates (`iteration`), the run's `iterations`, whether the training had
reached them (`run_finished`) and who wrote it (`written_by`: train, the run's own final evaluation, or
evaluate). An evaluation of an unfinished run says so and does not finish it (`runs.run_finished`).
"""

from __future__ import annotations

import logging
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from blinddex.envs.registry import get_task
from blinddex.errors import CheckpointError, ConfigError, exit_on_user_error
from blinddex.algos.policy import acting_policy
from blinddex.checkpoint import Checkpoint
from blinddex.envs import make_env
from blinddex.runs import (RUN_SECTIONS, RunLock, atomic_write_bytes, atomic_write_json, check_writable,
                           hold_interrupts, mujoco_log, read_run_config)

log = logging.getLogger(__name__)


def task_metrics(task: str, episodes: Mapping[str, torch.Tensor]) -> dict[str, float]:
    """The evaluation metrics from per-episode values: the generic ones, then the task's own
    (`Task.eval_metrics`, e.g. the paper's survival or success).

    Generic: `mean_return`, `mean_episode_length`, `termination_pct`, `diverged_pct` (episodes whose simulation
    failed, see `BlindDexEnv._step_physics`), `estimator_err` (MSE over standardized
    target dimensions) and `estimator_err_<group>` (mean Euclidean error of each target group, in its units).
    """
    out = {
        "mean_return": float(episodes["return"].mean()),
        "mean_episode_length": float(episodes["length"].mean()),
        "termination_pct": 100.0 * float(1.0 - episodes["survived"].mean()),
    }
    if "diverged" in episodes:  # simulations that failed (counted as terminations, never as successes)
        out["diverged_pct"] = 100.0 * float(episodes["diverged"].mean())
    out.update(get_task(task).eval_metrics(episodes))
    if "estimator_err" in episodes:
        out["estimator_err"] = float(episodes["estimator_err"].mean())
    for key, value in episodes.items():
        if key.startswith("est_err/"):
            out[f"estimator_err_{key[len('est_err/'):]}"] = float(value.mean())
    return out


@torch.no_grad()
def run_episodes(env, actor, episodes: int, estimator=None, record_steps: bool = False,
                 progress: Callable[[int, int], None] | None = None, progress_every: int = 100,
                 ) -> tuple[dict[str, torch.Tensor], dict[str, np.ndarray] | None]:
    """Run `actor` deterministically until every environment of `env` has finished one episode.

    Returns per-episode tensors (return, length, survived, task metrics) of the first `episodes` envs; with
    an `estimator`, also `estimator_err` (the episode's mean over steps of the squared estimation error,
    averaged over the standardized target dimensions) and `est_err/<group>` (the episode's mean Euclidean
    error of each target group, in its units). `progress(step, finished)` is called every `progress_every`
    control steps with the number of environments that have finished their episode.

    With `record_steps` and an estimator, also a per-step record of those episodes (see `STEP_RECORD`): the
    time in the episode, the time relative to the robot's first touch of the task's object, and each group's
    error.
    """
    n = env.num_envs
    counted = torch.zeros(n, dtype=torch.bool)
    collected: dict[str, torch.Tensor] = {}
    groups = getattr(env, "estimator_error_groups", {})
    err_sum, err_steps = torch.zeros(n), torch.zeros(n)
    group_sum: dict[str, torch.Tensor] = {}
    contact_key = env.task.object_contact_key
    record: dict[str, list[torch.Tensor]] = {}
    env.pop_episode_stats()
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for step in range(env.max_episode_steps + 1):
            if progress is not None and step and step % progress_every == 0:
                progress(step, int(counted.sum()))
            if estimator is not None:
                active = ~counted
                policy, target = td["policy"], td["estimator_target"]
                sq = (estimator(policy) - estimator.standardize(target)).pow(2).mean(-1)
                err_sum += sq * active
                err_steps += active.float()
                est = estimator.estimate(policy)
                group_err = {g: scale * (est[:, sl] - target[:, sl]).norm(dim=-1) for g, (sl, scale) in groups.items()}
                group_err.update(env.task.extra_estimate_errors(est, target, env.estimator_target_layout))
                for g, e in group_err.items():
                    group_sum[g] = group_sum.get(g, torch.zeros(n)) + e * active
                if record_steps:
                    t = env.state().step.float() * env.dt
                    touching = (getattr(env.state().task_state, contact_key) if contact_key is not None
                                else torch.zeros(n, dtype=torch.bool))
                    rows = active.nonzero().squeeze(-1)
                    record.setdefault("episode", []).append(rows.to(torch.int32))
                    record.setdefault("t", []).append(t[rows])
                    record.setdefault("contact", []).append(touching[rows])
                    for g, e in group_err.items():
                        record.setdefault(f"err_{g}", []).append(e[rows])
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
        steps = err_steps.clamp_min(1)
        collected["estimator_err"] = err_sum / steps
        for g, v in group_sum.items():
            collected[f"est_err/{g}"] = v / steps
    steps_out = None
    if record:
        cat = {k: torch.cat(v) for k, v in record.items()}
        cat["since_contact"] = time_since_first_contact(cat["episode"], cat["t"], cat.pop("contact"), n)
        keep = cat["episode"] < episodes
        steps_out = {k: v[keep].numpy().astype(np.int32 if k == "episode" else np.float16) for k, v in cat.items()}
    return {k: v[:episodes] for k, v in collected.items()}, steps_out


def time_since_first_contact(episode: torch.Tensor, t: torch.Tensor, contact: torch.Tensor, n: int) -> torch.Tensor:
    """Per recorded step, t minus the first time its episode (0..n-1) had contact; NaN for episodes without any."""
    ep = episode.long()
    first = torch.full((n,), float("inf")).scatter_reduce(0, ep[contact], t[contact], reduce="amin")
    return t - torch.where(first.isinf(), torch.nan, first)[ep]


def format_metrics(metrics: Mapping[str, float | None]) -> str:
    """One line of `name value` pairs (a metric without data prints as n/a)."""
    return ", ".join(f"{k} {'n/a' if v is None else format(v, '.4g')}" for k, v in metrics.items())


STEP_RECORD = """eval_steps.npz: one row per evaluated step (steps of the counted episodes only), float16 unless noted:
episode (int32, the episode's index), t (s since the episode started), since_contact (t minus the time of the
robot's first touch of the object in that episode: negative before it, NaN in episodes without a touch),
err_<group> (the estimator's Euclidean error of that target group, in the group's units, e.g. err_ball_pos_cm)."""


def load_policy(cfg: Mapping[str, Any], ckpt: Checkpoint, env) -> tuple[Any, Any]:
    """The deterministic-ready acting policy of a checkpoint for `env` (+SE: with its estimator, see
    `algos.policy.acting_policy`), and its estimator."""
    actor = ckpt.networks(cfg["algo"]).actor
    estimator = ckpt.estimator(cfg["estimator"])
    return acting_policy(env, actor, estimator), estimator


def check_output(out_path: Path, run_dir: Path) -> None:
    """eval.json can be written where it is asked for: its directory exists and takes a new file, and the path is
    not a directory. Checked before the evaluation runs (which can take minutes); one error otherwise."""
    if out_path.is_dir():
        raise ConfigError(f"out={out_path} is a directory; name the file to write (e.g. {out_path / 'eval.json'})")
    parent = out_path.parent
    if not parent.is_dir():
        raise ConfigError(f"out={out_path}: its directory {parent} does not exist; create it first, or choose "
                          f"another out=")
    in_run = parent.resolve() == run_dir.resolve()
    check_writable(parent, "run directory" if in_run else f"out={out_path}: its directory")


def evaluate_run(
    run_dir: Path,
    episodes: int,
    seed: int,
    max_envs: int = 4096,
    nthread: int = 0,
    checkpoint: Path | None = None,
    out: Path | None = None,
    say: Callable[[str], None] | None = None,
    progress_every: int = 100,
    final: bool = False,
) -> dict[str, Any]:
    """Evaluate the run's checkpoint and write eval.json (and, for tasks with an object, eval_steps.npz beside
    it: see `STEP_RECORD`); returns eval.json's content. `say` receives a progress line every `progress_every`
    control steps (round, step, finished episodes, env steps/s, elapsed, ETA). `final`: the training's own final
    evaluation (`written_by: train`).

    Everything that can be checked is checked before the work and before the run's lock file is touched: the
    run's config, where the result goes, the checkpoint. A refused or interrupted evaluation leaves no `.lock`
    it created; eval.json and eval_steps.npz are written together or not at all."""
    run_dir = Path(run_dir)
    cfg = read_run_config(run_dir, needs=RUN_SECTIONS[:6])
    out_path = Path(out) if out else run_dir / "eval.json"
    check_output(out_path, run_dir)
    own = run_dir / "checkpoint.pt"
    ckpt_path = Path(checkpoint) if checkpoint else own
    ckpt = Checkpoint.load(ckpt_path)
    ckpt.check_run(cfg["task"]["name"], cfg["variant"]["name"], ckpt_path)
    if out_path.resolve().parent != run_dir.resolve():
        return _evaluate(run_dir, cfg, ckpt, ckpt_path.resolve() == own.resolve(), episodes, seed, max_envs,
                         nthread, out_path, say, progress_every, final)
    # writing into the run directory: hold its lock (training holds it already; another process is refused)
    lock = RunLock.acquire(run_dir)
    try:
        return _evaluate(run_dir, cfg, ckpt, ckpt_path.resolve() == own.resolve(), episodes, seed, max_envs,
                         nthread, out_path, say, progress_every, final)
    except BaseException:
        lock.discard_if_created()
        raise
    finally:
        lock.release()


def _make_env(cfg: dict[str, Any], run_dir: Path, **kwargs):
    """The run's environment; a config.yaml whose values cannot build one (`episode_s: abc`, a key missing) is
    one error naming the file."""
    try:
        return make_env(cfg, **kwargs)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        what = f"no key {exc}" if isinstance(exc, KeyError) else " ".join(str(exc).split())[:200]
        raise ConfigError(f"run config {run_dir / 'config.yaml'} does not describe an environment "
                          f"({type(exc).__name__}: {what}); restore it from the run's record") from None


def _evaluate(run_dir: Path, cfg: dict[str, Any], ckpt: Checkpoint, own_checkpoint: bool, episodes: int,
              seed: int, max_envs: int, nthread: int, out_path: Path, say: Callable[[str], None] | None = None,
              progress_every: int = 100, final: bool = False) -> dict[str, Any]:
    from blinddex.runs import format_duration

    t0 = time.monotonic()
    per_ep: dict[str, list[torch.Tensor]] = {}
    per_step: dict[str, list[np.ndarray]] = {}
    rounds = math.ceil(episodes / max_envs)
    for r in range(rounds):
        k = min(max_envs, episodes - r * max_envs)
        env = _make_env(cfg, run_dir, num_envs=k, seed=seed + r, nthread=nthread)
        dims = ckpt.dims
        if env.observation_spec["policy"].shape[-1] != dims["policy"]:
            raise CheckpointError(f"checkpoint observation layout ({dims['policy']} policy dims) does not match "
                                  f"the environment ({env.observation_spec['policy'].shape[-1]})")
        policy, estimator = load_policy(cfg, ckpt, env)
        report = None
        if say is not None:
            horizon = env.max_episode_steps + 1  # the most steps a round takes

            round_t0 = time.monotonic()

            def report(step: int, finished: int, r=r, k=k, horizon=horizon, round_t0=round_t0) -> None:
                # ETA from the steps still to run (every round can last the full horizon), at the pace so far
                now = time.monotonic()
                done = r * horizon + step
                eta = (now - t0) / done * (rounds * horizon - done)
                rate = k * step / max(now - round_t0, 1e-9)  # env steps/s in this round
                say(f"evaluation round {r + 1}/{rounds} | step {step}/{horizon} | finished {finished}/{k} | "
                    f"{rate:,.0f} env steps/s | elapsed {format_duration(now - t0)} | ETA {format_duration(eta)}")
        res, steps = run_episodes(env, policy, k, estimator, record_steps=env.task.object_contact_key is not None,
                                  progress=report, progress_every=progress_every)
        for key, v in res.items():
            per_ep.setdefault(key, []).append(v)
        if steps is not None:
            steps["episode"] = steps["episode"] + r * max_envs
            for key, v in steps.items():
                per_step.setdefault(key, []).append(v)
        env.close()
    episodes_t = {k: torch.cat(v) for k, v in per_ep.items()}
    try:
        iterations: int | None = int(cfg["train"]["iterations"])
    except (KeyError, TypeError, ValueError):  # a config that does not say: its checkpoint is all there is
        iterations = None
    result = {
        "task": cfg["task"]["name"],
        "variant": cfg["variant"]["name"],
        "seed": cfg["seed"],
        "episodes": int(episodes_t["return"].numel()),
        "iteration": ckpt.iteration,  # the checkpoint evaluated
        "iterations": iterations,  # the run's train.iterations
        # the training had reached its iterations at this (the run's own) checkpoint: see runs.run_finished
        "run_finished": bool(own_checkpoint and (iterations is None or ckpt.iteration >= iterations)),
        "written_by": "train" if final else "evaluate",
        "eval_seed": seed,
        "metrics": {k: (v if math.isfinite(v) else None)  # JSON has no NaN: a metric with no data is null
                    for k, v in task_metrics(cfg["task"]["name"], episodes_t).items()},
        "seconds": round(time.monotonic() - t0, 2),
        # why the episodes ended: % of episodes per termination term (several can end one; the rest timed out)
        "ended_by_pct": {k[len("ended_by/"):]: round(100.0 * float(v.mean()), 3)
                         for k, v in episodes_t.items() if k.startswith("ended_by/")},
    }
    faded = [k for k, e in (cfg["task"].get("rewards") or {}).items()
             if isinstance(e, dict) and e.get("fade_iterations") is not None and e.get("weight")]
    if faded:  # training-only shaping (`fade_iterations`): paid 0 here, so mean_return leaves it out
        result["faded_rewards"] = faded
    try:
        with hold_interrupts():  # both files, or (a Ctrl-C before them) neither
            if per_step:
                import io

                buf = io.BytesIO()
                np.savez_compressed(buf, **{k: np.concatenate(v) for k, v in per_step.items()})
                steps_path = out_path.with_name(out_path.stem + "_steps.npz")
                atomic_write_bytes(steps_path, buf.getvalue())
                result["steps_file"] = steps_path.name
            atomic_write_json(out_path, result)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(f"Ctrl-C came while {out_path} was written: it was written completely") from None
    return result


def unfinished_note(result: Mapping[str, Any], run: Path) -> str | None:
    """The line an evaluation of an unfinished run prints (None for a finished one)."""
    if result.get("run_finished", True):
        return None
    return (f"note: run {run} is not finished (its checkpoint is at iteration {result['iteration']} of "
            f"{result['iterations']}): eval.json says \"run_finished\": false, tables leaves it out, and train with "
            f"the same config resumes it to {result['iterations']} and writes the final evaluation")


def _interrupted(exc: BaseException, out: str | None) -> None:
    """Ctrl-C during an evaluation: one line on stderr, exit status 130."""
    if str(exc):
        line = f"interrupted: {exc}"
    elif out is None:
        line = "interrupted (Ctrl-C): stopped before the evaluation started; nothing was written"
    else:
        line = f"interrupted (Ctrl-C): the evaluation stopped before writing anything; {out} is as it was"
    print(line, file=sys.stderr, flush=True)
    sys.exit(130)


@exit_on_user_error
def _main(cfg) -> None:
    from omegaconf import OmegaConf

    if OmegaConf.is_missing(cfg, "run") or cfg.run in ("", "?"):
        raise ConfigError("evaluate needs the run to evaluate: python -m blinddex.evaluate run=<run dir>")
    out = cfg.out or str(Path(cfg.run) / "eval.json")
    try:
        with mujoco_log(Path(out).parent / "mujoco.log"):
            result = evaluate_run(
                Path(cfg.run), int(cfg.episodes), int(cfg.seed), int(cfg.max_envs), int(cfg.nthread),
                Path(cfg.checkpoint) if cfg.checkpoint else None, Path(cfg.out) if cfg.out else None,
                say=lambda line: print(line, file=sys.stderr, flush=True),
            )
    except KeyboardInterrupt as exc:
        _interrupted(exc, out)
    print(f"evaluated {result['episodes']} episodes in {result['seconds']} s -> {out}")
    print("  " + format_metrics(result["metrics"]))
    note = unfinished_note(result, Path(cfg.run))
    if note:
        print(note)


@exit_on_user_error
def main() -> None:
    import hydra

    from blinddex.config import CONF_DIR, prepare_argv

    try:
        sys.argv[1:] = prepare_argv(sys.argv[1:], "evaluate")
        hydra.main(config_path=str(CONF_DIR), config_name="evaluate", version_base="1.3")(_main)()
    except KeyboardInterrupt as exc:
        _interrupted(exc, None)


if __name__ == "__main__":
    main()
